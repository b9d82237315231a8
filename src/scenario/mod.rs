//! Scenario files (`scenarios/*.ron`): what to simulate, on which ground,
//! with which controller, and every numerical choice of the run.
//!
//! Errors name the file, the line:column, the field and what was expected,
//! as for model files.

pub mod output;
pub mod run;
mod spec;
mod validate;

pub use spec::*;

use std::fmt;
use std::path::{Path, PathBuf};

use catland_codegen::span::{Position, SpanTree, path_string};
use catland_runtime::contact::Surface;
use catland_runtime::control::controller::Controller;
use catland_runtime::control::semiflat::Records;
use catland_runtime::plan::prelanding::PreLandingResult;
use catland_runtime::sim::record::{Observer, Summary};
use catland_runtime::sim::simulate::{SimConfig, SimError};

use validate::validate;

/// A scenario-file error, with where it is.
#[derive(Clone, Debug, PartialEq)]
pub struct ScenarioError {
    pub file: String,
    pub position: Option<Position>,
    pub field: String,
    pub message: String,
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if let Some(p) = self.position {
            write!(f, ":{}:{}", p.line, p.column)?;
        }
        if self.field.is_empty() {
            write!(f, ": {}", self.message)
        } else {
            write!(f, ": `{}`: {}", self.field, self.message)
        }
    }
}

impl std::error::Error for ScenarioError {}

/// A validated scenario, ready to run on its model.
pub struct Scenario {
    pub name: String,
    pub spec: ScenarioSpec,
    /// The generated model it runs on.
    pub model: Box<dyn catland_runtime::DynModel>,
    pub q0: Vec<f64>,
    pub qd0: Vec<f64>,
    pub config: SimConfig,
    pub surface: Option<Box<dyn Surface>>,
    pub controller: Box<dyn Controller>,
    /// The semi-flat controller's per-update records, when it is one.
    pub records: Option<Records>,
    /// The pre-landing optimisation, when the initial state comes from it.
    pub prelanding: Option<PreLandingResult>,
    /// The directory relative file names (command tables) are read from.
    pub base: PathBuf,
}

impl Scenario {
    /// Simulates the scenario from its initial state, reporting to `observer`.
    pub fn run(&mut self, observer: &mut dyn Observer) -> (Summary, Option<SimError>) {
        self.model.simulate(
            &self.q0,
            &self.qd0,
            &self.config,
            self.surface.as_deref(),
            self.controller.as_mut(),
            observer,
        )
    }

    /// The names of the contact tips, in sample order.
    pub fn tip_names(&self) -> Vec<&'static str> {
        let info = self.model.info();
        self.config
            .tips
            .iter()
            .map(|&p| info.points[p].name)
            .collect()
    }

    /// Reads, parses and validates a scenario file against the compiled models.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let (file, text) = read(path)?;
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Scenario::parse(&text, &file, &name, &base)
    }

    /// Validates an already parsed spec (a sweep changes one field of a
    /// loaded scenario and builds it again); errors carry the field path.
    pub fn from_spec(
        spec: ScenarioSpec,
        name: &str,
        base: &Path,
    ) -> Result<Scenario, (String, String)> {
        validate(spec, name, base, None).map_err(|(path, message)| (path_string(&path), message))
    }

    /// [`Scenario::from_spec`] with the pre-landing already solved: `known`
    /// is taken as the solution of the spec's `PreLanding` (for specs that
    /// differ from the one it was solved for only where the search does not
    /// look, e.g. the controller), instead of searching again.
    pub fn from_spec_with_prelanding(
        spec: ScenarioSpec,
        name: &str,
        base: &Path,
        known: Option<PreLandingResult>,
    ) -> Result<Scenario, (String, String)> {
        validate(spec, name, base, known).map_err(|(path, message)| (path_string(&path), message))
    }

    /// Reads and parses a scenario file without validating it (so without
    /// solving its pre-landing): for a command that needs one kind of
    /// scenario and says so before any work.
    pub fn read_spec(path: &Path) -> Result<ScenarioSpec, ScenarioError> {
        let (file, text) = read(path)?;
        parse_spec(&text, &file)
    }

    /// Parses scenario text; `file` names it in errors and `base` is the
    /// directory relative file names (command tables) are read from.
    pub fn parse(
        text: &str,
        file: &str,
        name: &str,
        base: &Path,
    ) -> Result<Scenario, ScenarioError> {
        let spec = parse_spec(text, file)?;
        validate(spec, name, base, None).map_err(|(path, message)| ScenarioError {
            file: file.to_string(),
            position: SpanTree::scan(text).locate(&path),
            field: path_string(&path),
            message,
        })
    }
}

/// The file's name as errors give it, and its text.
fn read(path: &Path) -> Result<(String, String), ScenarioError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| ScenarioError {
        file: file.clone(),
        position: None,
        field: String::new(),
        message: format!("cannot read the file: {e}"),
    })?;
    Ok((file, text))
}

/// Scenario text as a spec, not validated; `file` names it in errors.
fn parse_spec(text: &str, file: &str) -> Result<ScenarioSpec, ScenarioError> {
    let options =
        ron::Options::default().with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
    options.from_str(text).map_err(|e| {
        let position = Position {
            line: e.span.start.line,
            column: e.span.start.col,
        };
        ScenarioError {
            file: file.to_string(),
            position: Some(position),
            field: SpanTree::scan(text).path_at(position),
            message: e.code.to_string(),
        }
    })
}
