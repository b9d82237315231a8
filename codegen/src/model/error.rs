//! Model-file errors: what went wrong, and where.

use std::fmt;

use crate::span::Position;

/// What went wrong in a model file.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ErrorKind {
    #[error("{0}")]
    Syntax(String),
    #[error("missing field `{0}`")]
    MissingField(String),
    #[error("unknown field `{found}`; expected one of: {expected}")]
    UnknownField { found: String, expected: String },
    #[error("field `{0}` given twice")]
    DuplicateField(String),
    #[error("cannot read the file: {0}")]
    Io(String),
    #[error("expected a finite number, found {0}")]
    NonFinite(f64),
    #[error("expected a positive number, found {0}")]
    NotPositive(f64),
    #[error("expected a number of magnitude at most 1e12, found {0}")]
    OutOfRange(f64),
    #[error("expected a number ≥ 0, found {0}")]
    Negative(f64),
    #[error("expected a non-zero direction (x, y), found ({0}, {1})")]
    ZeroAxis(f64, f64),
    #[error("the lower limit {lower} rad is above the upper limit {upper} rad")]
    LimitOrder { lower: f64, upper: f64 },
    #[error("unknown body `{0}`; expected the name of a body in `bodies`")]
    UnknownBody(String),
    #[error("duplicate name `{0}`; names of bodies and points, and of joints, must be unique")]
    Duplicate(String),
    #[error("`{0}` is reserved; choose another name")]
    Reserved(String),
    #[error("no root body; expected exactly one body without `joint`")]
    NoRoot,
    #[error("second root body `{0}`; expected exactly one body without `joint` (first: `{1}`)")]
    TwoRoots(String, String),
    #[error("body `{0}` is on a cycle of parents and never reaches the root")]
    Cycle(String),
    #[error("a body cannot be its own parent")]
    OwnParent,
    #[error(
        "the model name `{name}` must equal the file name `{stem}` (it names the generated module)"
    )]
    FileName { name: String, stem: String },
    #[error("the model has no coordinates; a fixed-base model needs at least one revolute joint")]
    NoCoordinates,
    #[error("expected a name made of letters, digits and `_`, starting with a letter, found `{0}`")]
    BadName(String),
    #[error(
        "expected a model name in lower case (letters, digits, `_`), found `{0}`: it names a Rust module"
    )]
    BadModelName(String),
}

/// A model-file error, with where it is.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelError {
    pub file: String,
    pub position: Option<Position>,
    /// The field, as a path such as `bodies[3].mass`.
    pub field: String,
    pub kind: ErrorKind,
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if let Some(p) = self.position {
            write!(f, ":{}:{}", p.line, p.column)?;
        }
        if self.field.is_empty() {
            write!(f, ": {}", self.kind)
        } else {
            write!(f, ": `{}`: {}", self.field, self.kind)
        }
    }
}

impl std::error::Error for ModelError {}
