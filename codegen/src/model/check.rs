//! The checks of single values: numbers, directions, names. A failure is
//! the path of the field and what is wrong with it.

use super::ErrorKind;
use crate::span::Step;

pub(super) type Fail = (Vec<Step>, ErrorKind);

pub(super) fn at(path: &[Step], more: &[Step]) -> Vec<Step> {
    path.iter().chain(more).cloned().collect()
}

/// Largest magnitude accepted for any number in a model file: far beyond
/// any physical robot in SI units, small enough that the products the
/// generator folds (m·g, m·L², Σm) stay finite.
pub const MAX_MAGNITUDE: f64 = 1e12;

pub(super) fn finite(path: Vec<Step>, v: f64) -> Result<f64, Fail> {
    if !v.is_finite() {
        Err((path, ErrorKind::NonFinite(v)))
    } else if v.abs() > MAX_MAGNITUDE {
        Err((path, ErrorKind::OutOfRange(v)))
    } else {
        Ok(v)
    }
}

pub(super) fn positive(path: Vec<Step>, v: f64) -> Result<f64, Fail> {
    let v = finite(path.clone(), v)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err((path, ErrorKind::NotPositive(v)))
    }
}

pub(super) fn non_negative(path: Vec<Step>, v: f64) -> Result<f64, Fail> {
    let v = finite(path.clone(), v)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err((path, ErrorKind::Negative(v)))
    }
}

pub(super) fn pair(path: Vec<Step>, v: (f64, f64)) -> Result<[f64; 2], Fail> {
    Ok([finite(path.clone(), v.0)?, finite(path, v.1)?])
}

/// A direction: finite, non-zero, returned normalised.
pub(super) fn unit(path: Vec<Step>, v: (f64, f64)) -> Result<[f64; 2], Fail> {
    let [x, y] = pair(path.clone(), v)?;
    let norm = x.hypot(y);
    if norm > 0.0 && norm.is_finite() {
        Ok([x / norm, y / norm])
    } else {
        Err((path, ErrorKind::ZeroAxis(x, y)))
    }
}

pub(super) fn identifier(path: Vec<Step>, name: &str) -> Result<(), Fail> {
    let ok = name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        && name.starts_with(|c: char| c.is_ascii_alphabetic());
    if ok {
        Ok(())
    } else {
        Err((path, ErrorKind::BadName(name.to_string())))
    }
}
