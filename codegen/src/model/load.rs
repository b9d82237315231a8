//! Reading and parsing a model file; syntax errors located by field.

use std::path::Path;

use super::{ErrorKind, Model, ModelError, ModelSpec};
use crate::span::{Position, SpanTree, path_string};

impl Model {
    /// Reads, parses and validates a model file.
    pub fn load(path: &Path) -> Result<Model, ModelError> {
        Model::parse(&read_text(path)?, &path.display().to_string())
    }

    /// Parses and validates model text; `file` names it in errors.
    pub fn parse(src: &str, file: &str) -> Result<Model, ModelError> {
        let options = ron::Options::default()
            .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
        let spec: ModelSpec = options
            .from_str(src)
            .map_err(|e| syntax_error(src, file, e))?;
        Model::from_spec(&spec).map_err(|(path, kind)| {
            let position = SpanTree::scan(src).locate(&path);
            ModelError {
                file: file.to_string(),
                position,
                field: path_string(&path),
                kind,
            }
        })
    }
}

/// A deserialization error, with the path of the struct it is about.
fn syntax_error(src: &str, file: &str, e: ron::error::SpannedError) -> ModelError {
    let position = Position {
        line: e.span.start.line,
        column: e.span.start.col,
    };
    let within = SpanTree::scan(src).path_at(position);
    let join = |name: &str| {
        if within.is_empty() {
            name.to_string()
        } else {
            format!("{within}.{name}")
        }
    };
    let (field, kind) = match e.code {
        ron::Error::MissingStructField { field, .. } => {
            (join(field), ErrorKind::MissingField(field.to_string()))
        }
        ron::Error::NoSuchStructField {
            expected, found, ..
        } => {
            let expected = expected
                .iter()
                .map(|f| format!("`{f}`"))
                .collect::<Vec<_>>()
                .join(", ");
            (join(&found), ErrorKind::UnknownField { found, expected })
        }
        ron::Error::DuplicateStructField { field, .. } => {
            (join(field), ErrorKind::DuplicateField(field.to_string()))
        }
        other => (within, ErrorKind::Syntax(other.to_string())),
    };
    ModelError {
        file: file.to_string(),
        position: Some(position),
        field,
        kind,
    }
}

/// The text of a model file, or an error naming it.
pub fn read_text(path: &Path) -> Result<String, ModelError> {
    std::fs::read_to_string(path).map_err(|e| ModelError {
        file: path.display().to_string(),
        position: None,
        field: String::new(),
        kind: ErrorKind::Io(e.to_string()),
    })
}
