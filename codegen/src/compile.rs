//! The build-time entry point: every `models/*.ron` becomes one module.
//!
//! `build.rs` calls [`compile_dir`] and writes the result to OUT_DIR; it stays
//! thin, as prost-build's callers do.

use std::path::{Path, PathBuf};

use proc_macro2::{Ident, Span};
use quote::quote;

use crate::emit::{self, Config};
use crate::model::{ErrorKind, Model, ModelError, read_text};
use crate::span::{SpanTree, Step};
use crate::tmt::Tmt;

/// The generated source and the files it was generated from.
pub struct Generated {
    /// Formatted Rust: one `pub mod NAME` per model, and `registry()`.
    pub code: String,
    /// Every input read, for `cargo::rerun-if-changed`.
    pub inputs: Vec<PathBuf>,
    pub models: Vec<Model>,
}

const KEYWORDS: &[&str] = &[
    "as", "break", "const", "continue", "crate", "else", "enum", "extern", "false", "fn", "for",
    "if", "impl", "in", "let", "loop", "match", "mod", "move", "mut", "pub", "ref", "return",
    "self", "Self", "static", "struct", "super", "trait", "true", "type", "unsafe", "use", "where",
    "while", "async", "await", "dyn", "abstract", "become", "box", "do", "final", "macro",
    "override", "priv", "typeof", "unsized", "virtual", "yield", "try", "gen",
];

/// The model files of `dir`, sorted by name.
pub fn model_files(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "ron"))
        .collect();
    files.sort();
    Ok(files)
}

/// Loads a model file whose stem must equal its `name` (the module name).
pub fn load_for_module(path: &Path) -> Result<Model, ModelError> {
    load_with_source(path).map(|(model, _)| model)
}

/// As [`load_for_module`], also returning the text that was read (once).
fn load_with_source(path: &Path) -> Result<(Model, String), ModelError> {
    let file = path.display().to_string();
    let src = read_text(path)?;
    let model = Model::parse(&src, &file)?;
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or_default();
    let fail = |kind| ModelError {
        file: file.clone(),
        position: SpanTree::scan(&src).locate(&[Step::Field("name")]),
        field: "name".into(),
        kind,
    };
    if model.name != stem {
        return Err(fail(ErrorKind::FileName {
            name: model.name.clone(),
            stem: stem.to_string(),
        }));
    }
    if KEYWORDS.contains(&stem) {
        return Err(fail(ErrorKind::Reserved(stem.to_string())));
    }
    Ok((model, src))
}

/// Generates the code of every model in `dir`. All broken files are reported.
pub fn compile_dir(dir: &Path, config: &Config) -> Result<Generated, Vec<ModelError>> {
    let files = model_files(dir).map_err(|e| {
        vec![ModelError {
            file: dir.display().to_string(),
            position: None,
            field: String::new(),
            kind: ErrorKind::Io(e.to_string()),
        }]
    })?;
    let (mut models, mut sources, mut errors) = (Vec::new(), Vec::new(), Vec::new());
    for f in &files {
        match load_with_source(f) {
            Ok((m, src)) => {
                models.push(m);
                sources.push(src);
            }
            Err(e) => errors.push(e),
        }
    }
    if !errors.is_empty() {
        return Err(errors);
    }
    let rt: proc_macro2::TokenStream = config.runtime_path.parse().expect("runtime path");
    let mut items = Vec::new();
    let mut entries = Vec::new();
    for m in &models {
        let tmt = Tmt::build(m);
        items.push(emit::model_module(m, &tmt, config));
        let module = Ident::new(&m.name, Span::call_site());
        let name = &m.name;
        entries.push(quote! {
            (#name, ::std::boxed::Box::new(#rt::Erased::<self::#module::Model, { self::#module::DOF }>(self::#module::Model)) as ::std::boxed::Box<dyn #rt::DynModel>)
        });
    }
    let names: Vec<&String> = models.iter().map(|m| &m.name).collect();
    let registry: syn::File = syn::parse2(quote! {
        /// Names of the generated models, in file order.
        pub const MODEL_NAMES: &[&str] = &[#(#names),*];

        /// The model files the modules were generated from: (name, RON text).
        pub const MODEL_SOURCES: &[(&str, &str)] = &[#((#names, #sources)),*];

        /// Every generated model, by name, behind the size-erased interface.
        pub fn registry() -> ::std::vec::Vec<(&'static str, ::std::boxed::Box<dyn #rt::DynModel>)> {
            // An array, not `vec![…]`, so that the formatter lays it out.
            ::std::vec::Vec::from([#(#entries),*])
        }
    })
    .expect("registry must parse");
    items.extend(registry.items);
    Ok(Generated {
        code: emit::format(items),
        inputs: files,
        models,
    })
}
