//! The layer order of this crate, checked on its sources: a module imports
//! only from the layers below it (and from itself), so that the import
//! graph has no circle.
//!
//! Bottom to top, one top-level module each:
//!
//! | rank | module | what |
//! |---|---|---|
//! | 0 | `model` | the trait the generated code implements, `ModelInfo` |
//! | 1 | `numerics` | `Axis`, `Angle`, orthonormal complements, prioritized least squares |
//! | 2 | `dynamics` | one instant: Eq. 1, 3, 4/8, the complementarity solver |
//! | 3 | `contact` | the grounds behind `Surface` (and `Compliant`) |
//! | 4 | `control` | the `Controller` trait the simulator calls, goals, the semi-flat solves |
//! | 5 | `sim` | the event-located hybrid simulator (calls a `Controller`) |
//! | 6 | `plan` | the pre-landing (simulates a horizon, holds a posture) |
//! | 7 | `dynamic` | the size-erased `DynModel` adapters, on top of everything |
//!
//! Inside `control` and `plan` the submodules are ordered too
//! ([`INNER`]). A path counts when it is written `crate::<module>` in code
//! (comments and string literals are skipped); `crate::Model`-style
//! re-exports of the crate root count as the module they come from.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

/// The layers, bottom first.
const LAYERS: &[&str] = &[
    "model", "numerics", "dynamics", "contact", "control", "sim", "plan", "dynamic",
];

/// Layers whose submodules are ordered as well, bottom first.
const INNER: &[(&str, &[&str])] = &[
    ("control", &["controller", "goals", "qp", "semiflat"]),
    ("plan", &["search", "prelanding"]),
];

/// The crate root's re-exports: `crate::<name>` → the module it comes from.
fn root_exports(lib: &str) -> BTreeMap<String, String> {
    let mut map = BTreeMap::new();
    for line in lib.lines() {
        let Some(rest) = line.trim().strip_prefix("pub use ") else {
            continue;
        };
        let rest = rest.trim_end_matches(';');
        let Some((module, names)) = rest.split_once("::") else {
            continue;
        };
        for name in names.trim_matches(|c| c == '{' || c == '}').split(',') {
            let name = name.trim();
            if !name.is_empty() {
                map.insert(name.to_string(), module.to_string());
            }
        }
    }
    map
}

/// The source without comments, string and character literals (replaced
/// by spaces, lines kept).
fn code_only(src: &str) -> String {
    let b = src.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    let blank = |c: u8| if c == b'\n' { b'\n' } else { b' ' };
    while i < b.len() {
        if b[i..].starts_with(b"//") {
            while i < b.len() && b[i] != b'\n' {
                out.push(b' ');
                i += 1;
            }
        } else if b[i..].starts_with(b"/*") {
            let mut depth = 0;
            while i < b.len() {
                if b[i..].starts_with(b"/*") {
                    depth += 1;
                    out.extend_from_slice(b"  ");
                    i += 2;
                } else if b[i..].starts_with(b"*/") {
                    depth -= 1;
                    out.extend_from_slice(b"  ");
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    out.push(blank(b[i]));
                    i += 1;
                }
            }
        } else if b[i] == b'"' {
            out.push(b' ');
            i += 1;
            while i < b.len() && b[i] != b'"' {
                if b[i] == b'\\' && i + 1 < b.len() {
                    out.push(b' ');
                    i += 1;
                }
                out.push(blank(b[i]));
                i += 1;
            }
            out.push(b' ');
            i += 1;
        } else if b[i] == b'\'' && i + 2 < b.len() && (b[i + 2] == b'\'' || b[i + 1] == b'\\') {
            // A character literal ('x', '\n'); a lifetime has no closing quote.
            let end = b[i + 2..]
                .iter()
                .position(|&c| c == b'\'')
                .map_or(b.len(), |k| i + 3 + k);
            while i < end.min(b.len()) {
                out.push(blank(b[i]));
                i += 1;
            }
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Every `crate::a::b` path in `code`: (line, a, b).
fn crate_paths(code: &str) -> Vec<(usize, String, Option<String>)> {
    let mut found = Vec::new();
    for (n, line) in code.lines().enumerate() {
        let mut rest = line;
        while let Some(k) = rest.find("crate::") {
            let before = rest[..k].chars().next_back();
            rest = &rest[k + "crate::".len()..];
            if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
                continue; // `catland_runtime::`, `$crate::`
            }
            let ident = |s: &str| -> String {
                s.chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect()
            };
            let first = ident(rest);
            let second = rest[first.len()..]
                .strip_prefix("::")
                .map(ident)
                .filter(|s| !s.is_empty());
            found.push((n + 1, first, second));
        }
    }
    found
}

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in fs::read_dir(dir).expect("readable source folder") {
        let path = entry.expect("entry").path();
        if path.is_dir() {
            sources(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// (top-level module, its submodule) of a source file under `src`.
fn module_of(src: &Path, file: &Path) -> (String, Option<String>) {
    let rel = file.strip_prefix(src).expect("under src");
    let parts: Vec<String> = rel
        .iter()
        .map(|p| p.to_string_lossy().trim_end_matches(".rs").to_string())
        .collect();
    let sub = parts.get(1).filter(|s| *s != "mod").cloned();
    (parts[0].clone(), sub)
}

fn rank(list: &[&str], name: &str) -> Option<usize> {
    list.iter().position(|l| *l == name)
}

#[test]
fn lower_layers_never_import_upper_ones() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let lib = fs::read_to_string(src.join("lib.rs")).expect("lib.rs");
    let exports = root_exports(&lib);
    let mut files = Vec::new();
    sources(&src, &mut files);
    files.sort();
    let mut violations = Vec::new();
    let mut checked = 0;
    for file in &files {
        let (module, sub) = module_of(&src, file);
        if module == "lib" || module == "layers" {
            continue;
        }
        let Some(own) = rank(LAYERS, &module) else {
            violations.push(format!(
                "{}: module `{module}` has no place in LAYERS",
                file.display()
            ));
            continue;
        };
        let code = code_only(&fs::read_to_string(file).expect("readable source"));
        for (line, first, second) in crate_paths(&code) {
            checked += 1;
            let target = exports.get(&first).cloned().unwrap_or(first.clone());
            if target == "nalgebra" {
                continue;
            }
            let Some(theirs) = rank(LAYERS, &target) else {
                violations.push(format!(
                    "{}:{line}: `crate::{first}` is not a layer",
                    file.display()
                ));
                continue;
            };
            if theirs > own {
                violations.push(format!(
                    "{}:{line}: `{module}` (layer {own}) imports `crate::{first}` (layer {theirs})",
                    file.display()
                ));
                continue;
            }
            // Inside an ordered layer: the submodules' order.
            if let (true, Some((_, order)), Some(sub), Some(second)) = (
                theirs == own,
                INNER.iter().find(|(m, _)| *m == module),
                &sub,
                &second,
            ) && let (Some(a), Some(b)) = (rank(order, sub), rank(order, second))
                && b > a
            {
                violations.push(format!(
                    "{}:{line}: `{module}::{sub}` imports `crate::{module}::{second}`, above it",
                    file.display()
                ));
            }
        }
        if let (Some((_, order)), Some(sub)) = (INNER.iter().find(|(m, _)| *m == module), &sub)
            && rank(order, sub).is_none()
        {
            violations.push(format!(
                "{}: `{module}::{sub}` has no place in INNER",
                file.display()
            ));
        }
    }
    assert!(
        checked > 100,
        "only {checked} crate paths found: is the scan broken?"
    );
    assert!(
        violations.is_empty(),
        "upward imports:\n{}",
        violations.join("\n")
    );
}

#[test]
fn the_scan_sees_code_not_comments() {
    let code = code_only("use crate::a::b; // crate::c\n/* crate::d */ let s = \"crate::e\";\n");
    let paths: Vec<String> = crate_paths(&code).into_iter().map(|p| p.1).collect();
    assert_eq!(paths, ["a"]);
    assert_eq!(
        crate_paths("catland_runtime::x; crate::y::z")[0],
        (1, "y".to_string(), Some("z".to_string()))
    );
}
