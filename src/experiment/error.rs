//! Why the experiment's products (landing files, figures, the animation,
//! the report, sweep and drop tables) could not be made.

use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum ProductError {
    /// Reading, writing or removing a file or folder.
    #[error("{}: {source}", path.display())]
    File {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Drawing or encoding an image (plotters', png's and gif's errors, as text:
    /// plotters' are generic over its backends).
    #[error("{}: {message}", path.display())]
    Image { path: PathBuf, message: String },
    /// A scenario that cannot be built as changed (at a height, with the
    /// other solve).
    #[error("{name}: `{field}`: {message}")]
    Scenario {
        name: String,
        field: String,
        message: String,
    },
    /// A scenario that cannot be read or built.
    #[error("{0}")]
    Load(Box<crate::scenario::ScenarioError>),
    /// Nothing to run or report.
    #[error("{0}")]
    Nothing(&'static str),
}

/// The error for `path` from an I/O error (for `map_err`).
pub fn file(path: &Path) -> impl FnOnce(std::io::Error) -> ProductError + '_ {
    move |source| ProductError::File {
        path: path.to_path_buf(),
        source,
    }
}

/// The error for `path` from an image library's error (for `map_err`).
pub fn image<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> ProductError + '_ {
    move |e| ProductError::Image {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}
