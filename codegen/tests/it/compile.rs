//! `compile_dir`, the build-time entry point: every model file becomes a
//! module, and every broken file is reported (the build fails on them).

use std::path::PathBuf;

use catland_codegen::model::ErrorKind;
use catland_codegen::{Config, compile_dir};

const CAT7: &str = include_str!("../../../models/cat7.ron");
const HOPPER3: &str = include_str!("../../../models/hopper3.ron");

/// A fresh directory under the system temp dir, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> TempDir {
        let dir =
            std::env::temp_dir().join(format!("catland-compile-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }

    fn write(&self, name: &str, text: &str) {
        std::fs::write(self.0.join(name), text).unwrap();
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[test]
fn every_model_file_becomes_a_module() {
    let dir = TempDir::new("good");
    dir.write("cat7.ron", CAT7);
    dir.write("hopper3.ron", HOPPER3);
    dir.write("notes.txt", "not a model");
    let generated = compile_dir(&dir.0, &Config::default()).expect("both models are valid");
    let names: Vec<&str> = generated.models.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["cat7", "hopper3"]);
    assert_eq!(generated.inputs.len(), 2, "only .ron files are inputs");
    let file = syn::parse_file(&generated.code).expect("the generated file parses");
    let modules: Vec<String> = file
        .items
        .iter()
        .filter_map(|i| match i {
            syn::Item::Mod(m) => Some(m.ident.to_string()),
            _ => None,
        })
        .collect();
    assert_eq!(modules, ["cat7", "hopper3"]);
    assert!(
        generated
            .code
            .contains("pub const MODEL_NAMES: &[&str] = &[\"cat7\", \"hopper3\"];")
    );
    assert!(generated.code.contains("pub fn registry()"));
}

#[test]
fn every_broken_file_is_reported_with_its_position() {
    let dir = TempDir::new("broken");
    dir.write(
        "cat7.ron",
        &CAT7.replace("parent: \"hip\"", "parent: \"hipp\""),
    );
    dir.write("hopper3.ron", &HOPPER3.replace("mass: 0.8", "mass: 0.0"));
    let errors = match compile_dir(&dir.0, &Config::default()) {
        Err(errors) => errors,
        Ok(_) => panic!("broken models must not generate"),
    };
    assert_eq!(errors.len(), 2, "{errors:?}");
    let cat = &errors[0];
    assert!(cat.file.ends_with("cat7.ron"), "{cat}");
    assert_eq!(cat.kind, ErrorKind::UnknownBody("hipp".into()));
    // The tail (bodies[3]) is the first body hung from the hip.
    assert_eq!(cat.field, "bodies[3].joint.parent");
    let text = cat.to_string();
    let line = CAT7
        .lines()
        .position(|l| l.contains("parent: \"hip\""))
        .unwrap()
        + 1;
    assert!(text.contains(&format!("cat7.ron:{line}:")), "{text}");
    let hop = &errors[1];
    assert_eq!(hop.kind, ErrorKind::NotPositive(0.0));
    assert_eq!(hop.field, "bodies[1].mass");
}

#[test]
fn a_file_name_must_match_the_model_name() {
    let dir = TempDir::new("named");
    dir.write("cat8.ron", CAT7);
    let errors = compile_dir(&dir.0, &Config::default())
        .err()
        .expect("name mismatch");
    assert_eq!(
        errors[0].kind,
        ErrorKind::FileName {
            name: "cat7".into(),
            stem: "cat8".into()
        }
    );
    let name_line = CAT7
        .lines()
        .position(|l| l.contains("name: \"cat7\""))
        .unwrap()
        + 1;
    assert_eq!(errors[0].position.map(|p| p.line), Some(name_line));
}
