//! The state a user gives `land dynamics` and `land impact` (`--q`,
//! `--qd`, or one JSON object per line), checked against the model.

use serde::Deserialize;

/// A user's state, checked against the model.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct State {
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum StateError {
    #[error("`{field}` has {got} values; expected {expected} ({names})")]
    Length {
        field: &'static str,
        got: usize,
        expected: usize,
        names: String,
    },
    #[error("`{field}[{index}]` ({name}) is {value}; expected a finite number")]
    NonFinite {
        field: &'static str,
        index: usize,
        name: String,
        value: f64,
    },
}

impl State {
    /// Checks lengths and finiteness against the model's coordinates.
    pub fn check(&self, coordinates: &[String]) -> Result<(), StateError> {
        for (field, v) in [("q", &self.q), ("qd", &self.qd)] {
            if v.len() != coordinates.len() {
                return Err(StateError::Length {
                    field,
                    got: v.len(),
                    expected: coordinates.len(),
                    names: coordinates.join(", "),
                });
            }
            if let Some(index) = v.iter().position(|x| !x.is_finite()) {
                return Err(StateError::NonFinite {
                    field,
                    index,
                    name: coordinates[index].clone(),
                    value: v[index],
                });
            }
        }
        Ok(())
    }
}
