//! The model summary `land check` prints.

use std::fmt::Write;

use catland_codegen::Tmt;
use catland_codegen::model::{Attachment, Model, PointRole, Root};

/// A human-readable summary: bodies, coordinates, mass, operation counts.
pub fn summary(model: &Model) -> String {
    let tmt = Tmt::build(model);
    let mut s = String::new();
    let root = match model.root {
        Root::Floating => "floating planar base".to_string(),
        Root::Fixed { x, y, angle } => format!("fixed to the world at ({x}, {y}), {angle} rad"),
    };
    let _ = writeln!(
        s,
        "model `{}`: {} bodies, {} dof, {root}",
        model.name,
        model.bodies.len(),
        model.dof()
    );
    let _ = writeln!(
        s,
        "total mass {:.4} kg, gravity {} m/s² along -y",
        model.total_mass(),
        model.gravity
    );
    let _ = writeln!(s, "coordinates: {}", model.coordinate_names().join(", "));
    let _ = writeln!(s, "bodies:");
    for b in &model.bodies {
        let how = match b.attachment {
            Attachment::Root => "root".to_string(),
            Attachment::Revolute {
                parent, coordinate, ..
            } => format!(
                "revolute `{}` on `{}`",
                model.coordinate_names()[coordinate],
                model.bodies[parent].name
            ),
            Attachment::Fixed { parent, .. } => {
                format!("welded to `{}`", model.bodies[parent].name)
            }
        };
        let _ = writeln!(
            s,
            "  {:<14} m {:>7.4} kg  I {:>10.3e} kg·m²  {how}",
            b.name, b.mass, b.inertia
        );
    }
    let _ = writeln!(s, "joints (limits in degrees, motor, servo):");
    for j in &model.joints {
        let _ = writeln!(
            s,
            "  {:<6} [{:>7.1}, {:>7.1}]  ±{} rad/s  ±{} N·m  Kp {}  Kd {}",
            j.name,
            j.lower.to_degrees(),
            j.upper.to_degrees(),
            j.max_speed,
            j.max_torque,
            j.kp,
            j.kd
        );
    }
    let _ = writeln!(s, "points:");
    for p in &model.points {
        let role = match p.role {
            PointRole::Tip => "tip",
            PointRole::Protected => "protected",
            PointRole::Marker => "marker",
        };
        let _ = writeln!(
            s,
            "  {:<12} on {:<12} at ({}, {})  {role}",
            p.name, model.bodies[p.body].name, p.at[0], p.at[1]
        );
    }
    let _ = writeln!(s, "generated functions (operations after sharing):");
    let _ = writeln!(
        s,
        "  {:<24} {:>6} {:>6} {:>6} {:>6}",
        "function", "add", "mul", "neg", "trig"
    );
    for f in &tmt.functions {
        let o = tmt.operation_count(f);
        let _ = writeln!(
            s,
            "  {:<24} {:>6} {:>6} {:>6} {:>6}",
            f.name, o.adds, o.muls, o.negs, o.trig
        );
    }
    s
}
