//! The import graph of `src/` has no circle: its top-level modules form
//! layers, and a module names (`crate::…`) only modules of its own layer or
//! below (ARCHITECTURE.md, "Layers"). A new top-level module must be given
//! a layer here; a name the crate root re-exports counts as the module it
//! comes from. The runtime's layers (and its submodules') are checked by
//! its own unit test, `runtime/src/layers.rs`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::common::MANIFEST_DIR;

/// Layers as the runtime has them, lowest first (for the check's own test).
const RUNTIME: &[&str] = &[
    "model", "numerics", "dynamics", "contact", "control", "sim", "plan", "dynamic",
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

/// The text without `//` comments (line lengths kept, so offsets keep
/// their line numbers).
fn without_comments(text: &str) -> String {
    text.lines()
        .map(|l| l.split("//").next().unwrap())
        .collect::<Vec<_>>()
        .join("\n")
}

fn identifier(text: &str) -> String {
    text.trim_start()
        .chars()
        .take_while(|c| c.is_alphanumeric() || *c == '_')
        .collect()
}

/// Every top-level name after `crate::` in the text, with its line: a path
/// `crate::a::b` gives `a`; a group `crate::{a, b::{c, d}}` (over any
/// number of lines) gives `a` and `b`.
fn crate_paths(text: &str) -> Vec<(usize, String)> {
    let code = without_comments(text);
    let line_of = |offset: usize| code[..offset].matches('\n').count() + 1;
    let mut found = Vec::new();
    let mut from = 0;
    while let Some(i) = code[from..].find("crate::") {
        let start = from + i;
        from = start + "crate::".len();
        let before = code[..start].chars().last();
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue; // a name ending in `crate`, not the keyword
        }
        let rest = &code[from..];
        if let Some(group) = rest.strip_prefix('{') {
            // The group's top-level items, up to its closing brace, each
            // with the line it starts on.
            let item = |a: usize, b: usize| {
                let text = &group[a..b];
                let lead = text.len() - text.trim_start().len();
                (line_of(from + 1 + a + lead), identifier(text))
            };
            let (mut depth, mut item_start) = (0, 0);
            for (k, c) in group.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => {
                        found.push(item(item_start, k));
                        break;
                    }
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        found.push(item(item_start, k));
                        item_start = k + 1;
                    }
                    _ => {}
                }
            }
        } else {
            found.push((line_of(start), identifier(rest)));
        }
    }
    found.retain(|(_, name)| !name.is_empty());
    found
}

/// The names `lib.rs` re-exports (`pub use module::{A, B};`), mapped to
/// their module.
fn reexports(lib: &str) -> BTreeMap<String, String> {
    let mut map = BTreeMap::new();
    for line in without_comments(lib).lines() {
        let Some(rest) = line.trim().strip_prefix("pub use ") else {
            continue;
        };
        let module = identifier(rest);
        let names = rest[module.len()..].trim_start_matches("::");
        let names = names
            .trim_end_matches(';')
            .trim_matches(|c| c == '{' || c == '}');
        for name in names.split(',') {
            let name = identifier(name);
            if !name.is_empty() && name != module {
                map.insert(name, module.clone());
            }
        }
    }
    map
}

/// The upward imports of one file of module `module`, and the names it uses
/// that have no layer.
fn file_violations(
    file: &str,
    module: &str,
    text: &str,
    layers: &[&str],
    reexported: &BTreeMap<String, String>,
) -> Vec<String> {
    let Some(own) = layer(layers, module) else {
        return vec![format!("{file}: module `{module}` has no layer")];
    };
    let mut bad = Vec::new();
    for (line, name) in crate_paths(text) {
        let target = reexported.get(&name).cloned().unwrap_or(name.clone());
        match layer(layers, &target) {
            Some(l) if l > own => bad.push(format!(
                "{file}:{line}: `{module}` (layer {own}) names `{name}` of `{target}` (layer {l})"
            )),
            Some(_) => {}
            None => bad.push(format!("{file}:{line}: `crate::{name}` has no layer")),
        }
    }
    bad
}

/// The violations in one crate's `src`.
fn violations(src: &Path, layers: &[&str]) -> Vec<String> {
    let reexported = reexports(&std::fs::read_to_string(src.join("lib.rs")).unwrap());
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
        let module = first.trim_end_matches(".rs");
        if module == "lib" || module == "bin" {
            continue;
        }
        let text = std::fs::read_to_string(&file).unwrap();
        let name = file.display().to_string();
        bad.extend(file_violations(&name, module, &text, layers, &reexported));
    }
    bad
}

#[test]
fn no_module_imports_a_layer_above_its_own() {
    let bad = violations(&Path::new(MANIFEST_DIR).join("src"), CATLAND);
    assert!(bad.is_empty(), "upward imports:\n{}", bad.join("\n"));
}

#[test]
fn the_check_sees_upward_imports_in_every_form() {
    let reexported = reexports("pub use dynamic::{DynModel, Erased};\npub use model::Model;\n");
    assert_eq!(reexported["DynModel"], "dynamic");
    assert_eq!(reexported["Model"], "model");
    let text = "use crate::model::Model; // crate::plan in a comment\n\
                use crate::{\n    contact::Surface,\n    plan::{a, b},\n};\n\
                fn f() { crate::sim::x(); let _: &dyn crate::DynModel; }\n";
    let bad = file_violations("f.rs", "control", text, RUNTIME, &reexported);
    assert_eq!(bad.len(), 3, "{bad:#?}");
    assert!(
        bad[0].starts_with("f.rs:4: `control` (layer 4) names `plan`"),
        "{}",
        bad[0]
    );
    assert!(bad[1].contains("names `sim`") && bad[2].contains("names `DynModel` of `dynamic`"));
    assert!(file_violations("g.rs", "nowhere", "", RUNTIME, &reexported)[0].contains("no layer"));
    assert!(file_violations("h.rs", "plan", text, RUNTIME, &reexported).len() == 1);
}
