//! Adding a model file is enough: every `models/*.ron` on disk is compiled
//! in, and the CLI serves each one (SPEC.md §1, §4).

use std::path::{Path, PathBuf};

use super::common::{MANIFEST_DIR, land};
use catland::models;
use serde_json::Value;

fn model_files() -> Vec<PathBuf> {
    let dir = Path::new(MANIFEST_DIR).join("models");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("read {}: {e}", dir.display()))
        .map(|e| e.expect("directory entry").path())
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "ron"))
        .collect();
    files.sort();
    files
}

/// Sorted stems of `models/*.ron`, read at test time.
fn stems_on_disk() -> Vec<String> {
    let mut stems: Vec<String> = model_files()
        .iter()
        .map(|p| {
            p.file_stem()
                .and_then(|s| s.to_str())
                .expect("UTF-8 file stem")
                .to_string()
        })
        .collect();
    stems.sort();
    stems
}

fn ok(args: &[&str]) -> String {
    let o = land(args);
    let (out, err) = (
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
    );
    assert!(
        o.status.success(),
        "land {args:?} failed ({}):\nstdout:\n{out}\nstderr:\n{err}",
        o.status
    );
    assert!(!err.contains("panicked"), "land {args:?}:\n{err}");
    out.into_owned()
}

#[test]
fn model_names_are_the_sorted_stems_of_the_model_files() {
    let stems = stems_on_disk();
    assert_eq!(
        models::MODEL_NAMES,
        stems,
        "rebuild after adding or removing models/*.ron"
    );
    assert!(
        stems.len() >= 2,
        "at least two models expected, found {stems:?}"
    );
    let registry: Vec<&str> = models::registry().into_iter().map(|(n, _)| n).collect();
    assert_eq!(registry, models::MODEL_NAMES);
    let sources: Vec<&str> = models::MODEL_SOURCES.iter().map(|(n, _)| *n).collect();
    assert_eq!(sources, models::MODEL_NAMES);
}

#[test]
fn compiled_sources_are_the_files_on_disk() {
    // The generated code is as fresh as the files: build.rs reruns when
    // `models/` changes.
    for file in model_files() {
        let stem = file.file_stem().unwrap().to_str().unwrap();
        let on_disk = std::fs::read_to_string(&file).unwrap();
        let compiled = catland::generated_source(stem)
            .unwrap_or_else(|| panic!("`{stem}` is not compiled in"));
        assert_eq!(
            compiled,
            on_disk,
            "{} changed since the build",
            file.display()
        );
    }
}

#[test]
fn land_models_lists_every_model_file() {
    let out = ok(&["models"]);
    let listed: Vec<&str> = out.lines().collect();
    assert_eq!(listed, stems_on_disk());
}

#[test]
fn every_model_checks_evaluates_and_exports() {
    for name in stems_on_disk() {
        let path = format!("models/{name}.ron");
        let summary = ok(&["check", &path]);
        assert!(
            summary.contains(&format!("{path}: ok")),
            "land check {path}:\n{summary}"
        );

        let model = catland::generated_model(&name)
            .unwrap_or_else(|| panic!("`{name}` not in the registry"));
        let coordinates = model.coordinates();
        assert!(
            summary.contains(&coordinates.join(", ")),
            "coordinates of `{name}` missing:\n{summary}"
        );
        assert!(
            summary.contains(&format!("{} dof", coordinates.len())),
            "dof of `{name}` missing:\n{summary}"
        );

        let zeros = vec!["0"; coordinates.len()].join(",");
        let out = ok(&[
            "dynamics",
            "--model",
            &name,
            &format!("--q={zeros}"),
            &format!("--qd={zeros}"),
        ]);
        let lines: Vec<&str> = out.lines().collect();
        assert_eq!(lines.len(), 1, "land dynamics --model {name}:\n{out}");
        let v: Value =
            serde_json::from_str(lines[0]).unwrap_or_else(|e| panic!("{name}: not JSON ({e})"));
        let names: Vec<&str> = v["coordinates"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c.as_str().unwrap())
            .collect();
        assert_eq!(names, coordinates, "{name}");
        assert_eq!(
            v["q"].as_array().unwrap().len(),
            coordinates.len(),
            "{name}"
        );
        assert_eq!(v["kinetic_energy"].as_f64(), Some(0.0), "{name}: at rest");
        let n = coordinates.len();
        let m = v["mass_matrix"].as_array().unwrap();
        assert!(
            m.len() == n && m.iter().all(|r| r.as_array().unwrap().len() == n),
            "{name}: M̄ shape"
        );
        assert!(
            m.iter()
                .enumerate()
                .all(|(i, r)| r[i].as_f64().unwrap() > 0.0),
            "{name}: M̄ diagonal"
        );

        // The interpreter reads the same file without a rebuild.
        let interp = ok(&[
            "dynamics",
            "--file",
            &path,
            "--interpreted",
            &format!("--q={zeros}"),
        ]);
        let iv: Value = serde_json::from_str(interp.trim()).unwrap();
        assert_eq!(iv["coordinates"], v["coordinates"], "{name}");

        let urdf = ok(&["urdf", "--model", &name]);
        assert!(
            urdf.contains(&format!("<robot name=\"{name}\">")),
            "land urdf --model {name}:\n{urdf}"
        );
        // Every coordinate is a URDF joint (the floating base's x, y, theta too).
        for c in &coordinates {
            assert!(
                urdf.contains(&format!("<joint name=\"{c}\"")),
                "{name}: no joint `{c}` in the URDF"
            );
        }
    }
}
