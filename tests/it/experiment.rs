//! `land` with no subcommand: the paper's experiment, from any directory,
//! writes every product and prints the comparison table.

use super::common::land_command;
use base64::Engine as _;

#[test]
fn land_runs_the_experiment_and_writes_every_file() {
    let dir = std::env::temp_dir().join(format!("catland-exp-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // From an unrelated directory: the paper's scenarios are built in.
    let out = land_command()
        .current_dir(&dir)
        .args(["--out", "results"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stdout}\n{stderr}");
    for needle in [
        "single-contact duration, paper_rigid (rigid)",
        "peak normal force",
        "report.html",
        // The main job's landing lands (issue: landings that land).
        "paper_rigid (rigid): landed",
        "paper_rigid_rear_first (rigid)",
        "bound: a fall from 5 m on this ground needs",
        // The deformable run shown is the highest fall that lands.
        "paper_deformable_0.5m (deformable): landed",
        "the highest fall that lands",
    ] {
        assert!(
            stdout.contains(needle),
            "`{needle}` missing from:\n{stdout}"
        );
    }
    let results = dir.join("results");
    for run in [
        "paper_rigid",
        "paper_rigid_rear_first",
        "paper_deformable",
        "paper_deformable_0.5m",
    ] {
        for file in ["timeseries.csv", "events.jsonl", "summary.json"] {
            let path = results.join(run).join(file);
            assert!(path.exists(), "{}", path.display());
        }
        // The deformable scenario starts at contact by a `Drop`, not a
        // pre-landing search.
        let searched = run.starts_with("paper_rigid");
        assert_eq!(results.join(run).join("prelanding.json").exists(), searched);
        let csv = std::fs::read_to_string(results.join(run).join("timeseries.csv")).unwrap();
        let header = csv.lines().next().unwrap();
        for column in [
            "phase",
            "goals_active",
            "goals_dropped",
            "clamped",
            "max_goal_residual",
        ] {
            assert!(header.split(',').any(|c| c == column), "no column {column}");
        }
        assert!(csv.lines().count() > 5);
        let summary: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(results.join(run).join("summary.json")).unwrap(),
        )
        .unwrap();
        let c = &summary["controller_summary"];
        assert!(c["updates"].as_u64().unwrap() >= 1, "{c}");
        for key in [
            "goal_updates_dropped",
            "joint_updates_clamped",
            "phases",
            "max_active_goal_residual",
            "stop_held_updates",
        ] {
            assert!(!c[key].is_null(), "summary lacks controller_summary.{key}");
        }
        // One record per control update, each with the goals' fate.
        let updates = std::fs::read_to_string(results.join(run).join("controller.jsonl")).unwrap();
        assert_eq!(
            updates.lines().count() as u64,
            c["updates"].as_u64().unwrap()
        );
        for line in updates.lines() {
            let r: serde_json::Value = serde_json::from_str(line).unwrap();
            // The deformable bounce holds the posture with the servos alone.
            let holding = r["phase"] == "bounce";
            // A held stop signal is the record of the solve it holds.
            assert!(r["stop_held"] == false || r["stopped"] == true, "{r}");
            assert!(
                r["goals"]
                    .as_array()
                    .is_some_and(|g| holding || !g.is_empty()),
                "{r}"
            );
            assert!(
                r["predicted"].is_boolean() && r["command"].is_array(),
                "{r}"
            );
        }
        assert!(!csv.contains("NaN"));
        assert!(
            summary["outcome"]["kind"].is_string(),
            "{}",
            summary["outcome"]
        );
    }
    let rigid: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(results.join("paper_rigid").join("summary.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(rigid["outcome"]["kind"], "landed", "{}", rigid["outcome"]);
    let soft: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(results.join("paper_deformable_0.5m").join("summary.json"))
            .unwrap(),
    )
    .unwrap();
    assert_eq!(soft["outcome"]["kind"], "landed", "{}", soft["outcome"]);
    for name in [
        "joint_speeds",
        "joint_angles",
        "torques",
        "commands",
        "tips",
        "contact_forces",
        "com",
    ] {
        for ext in ["png", "svg"] {
            let path = results.join("figures").join(format!("{name}.{ext}"));
            assert!(
                std::fs::metadata(&path).unwrap().len() > 1000,
                "{}",
                path.display()
            );
        }
    }
    // The legends tell the runs apart by scenario and outcome, the
    // deformable 5 m crash beside the lower fall that lands (they were
    // both "deformable", in one style).
    let forces =
        std::fs::read_to_string(results.join("figures").join("contact_forces.svg")).unwrap();
    for label in [
        "paper_rigid: landed",
        "paper_deformable: crashed",
        "paper_deformable_0.5m: landed",
    ] {
        assert!(forces.contains(label), "no legend entry `{label}`");
    }
    assert!(
        forces.contains("stroke=\"#64AAFF\""),
        "the deformable run that does not land is drawn light blue"
    );
    let gif = std::fs::read(results.join("landing.gif")).unwrap();
    assert_eq!(&gif[..6], b"GIF89a");
    // The animation runs to the settle: until 0.3 s after the last landing
    // settled (the deformable one, about 2.2 s after its touchdown), one
    // frame every 0.02 s, not to the end of its 3 s run.
    let settled_at = soft["outcome"]["settled_at"].as_f64().unwrap();
    let end = settled_at + catland::experiment::ANIMATED_AFTER_SETTLING;
    let decoder = image::codecs::gif::GifDecoder::new(std::io::Cursor::new(&gif)).unwrap();
    use image::AnimationDecoder;
    assert_eq!(
        decoder.into_frames().count(),
        (end / 0.02 + 1e-9).floor() as usize + 1,
        "settled at {settled_at} s"
    );
    // The report is one self-contained page: no external references, every
    // embedded image decodes to its format's signature.
    let html = std::fs::read_to_string(results.join("report.html")).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>") && html.trim_end().ends_with("</html>"));
    assert!(!html.contains("http://") && !html.contains("https://") && !html.contains("<script"));
    let images: Vec<&str> = html.split("src=\"data:").skip(1).collect();
    assert_eq!(
        images.len(),
        7 + 1 + 1,
        "7 figures, the pre-landing cost curve and the animation"
    );
    for img in images {
        let (mime, rest) = img.split_once(";base64,").unwrap();
        let data = base64::engine::general_purpose::STANDARD
            .decode(rest.split('"').next().unwrap())
            .unwrap();
        match mime {
            "image/png" => assert_eq!(&data[..8], b"\x89PNG\r\n\x1a\n"),
            "image/gif" => assert_eq!(&data[..6], b"GIF89a"),
            other => panic!("unexpected {other}"),
        }
    }
    assert!(
        html.contains("single-contact duration, paper_rigid (rigid)") && html.contains("<table>")
    );
    let _ = std::fs::remove_dir_all(&dir);
}
