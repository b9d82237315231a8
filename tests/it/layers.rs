//! The import graph has no circle: each crate's top-level modules form
//! layers, and a module names (`crate::…`) only modules of its own layer or
//! below (ARCHITECTURE.md, "Layers"). A new top-level module must be given
//! a layer here.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use super::common::MANIFEST_DIR;

/// The runtime's layers, lowest first.
const RUNTIME: &[&str] = &[
    "model", "dynamics", "contact", "control", "sim", "plan", "dynamic",
];

/// The top-level crate's layers, lowest first (`models`, `generated_model`
/// and `generated_source` are the generated code at the root).
const CATLAND: &[&str] = &[
    "models|generated_model|generated_source",
    "scenario",
    "experiment",
    "cli",
];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

fn layer(layers: &[&str], module: &str) -> Option<usize> {
    layers
        .iter()
        .position(|l| l.split('|').any(|m| m == module))
}

/// Every `crate::name` in the text, with the line it is on; comments
/// excluded.
fn crate_paths(text: &str) -> BTreeSet<(usize, String)> {
    let mut found = BTreeSet::new();
    for (n, line) in text.lines().enumerate() {
        let code = line.split("//").next().unwrap();
        let mut rest = code;
        while let Some(i) = rest.find("crate::") {
            let before = rest[..i].chars().last();
            rest = &rest[i + "crate::".len()..];
            if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
                continue; // a name ending in `crate`, not the keyword
            }
            let name: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            found.insert((n + 1, name));
        }
        // `use crate::{a, b::c}`
        if let Some(i) = code.find("use crate::{") {
            let group = &code[i + "use crate::{".len()..];
            for part in group.split(',') {
                let name: String = part
                    .trim()
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if !name.is_empty() {
                    found.insert((n + 1, name));
                }
            }
        }
    }
    found
}

/// The violations in one crate: upward imports and unlayered modules.
fn violations(src: &Path, layers: &[&str]) -> Vec<String> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let mut bad = Vec::new();
    for file in files {
        let relative = file.strip_prefix(src).unwrap();
        let first = relative
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy();
        let module = first.trim_end_matches(".rs").to_string();
        if module == "lib" || module == "bin" {
            continue;
        }
        let Some(own) = layer(layers, &module) else {
            bad.push(format!(
                "{}: module `{module}` has no layer",
                file.display()
            ));
            continue;
        };
        let text = std::fs::read_to_string(&file).unwrap();
        for (line, name) in crate_paths(&text) {
            match layer(layers, &name) {
                Some(l) if l > own => bad.push(format!(
                    "{}:{line}: `{module}` (layer {own}) imports `{name}` (layer {l})",
                    file.display()
                )),
                Some(_) => {}
                None if name.is_empty() || name.chars().next().unwrap().is_uppercase() => {}
                None => bad.push(format!(
                    "{}:{line}: `crate::{name}` is not a layered module",
                    file.display()
                )),
            }
        }
    }
    bad
}

#[test]
fn no_module_imports_a_layer_above_its_own() {
    let root = Path::new(MANIFEST_DIR);
    let mut bad = violations(&root.join("runtime/src"), RUNTIME);
    bad.extend(violations(&root.join("src"), CATLAND));
    assert!(bad.is_empty(), "upward imports:\n{}", bad.join("\n"));
}

#[test]
fn the_check_sees_an_upward_import() {
    let text = "use crate::sim::simulate::Simulator;\nfn f() { crate::plan::x(); }\n";
    let paths: Vec<String> = crate_paths(text).into_iter().map(|(_, n)| n).collect();
    assert_eq!(paths, ["sim", "plan"]);
    assert!(layer(RUNTIME, "plan") > layer(RUNTIME, "sim"));
}
