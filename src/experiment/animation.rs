//! An animated GIF of landings side by side: the robot as a stick figure
//! (each body drawn from its joint to its children's joints and its
//! points), the ground, and the contact forces as arrows. A GIF opens in
//! any image viewer and browser and embeds in the report page.

use std::path::Path;

use catland_runtime::DynModel;
use catland_runtime::model::{JointKind, PointRole};
use catland_runtime::sim::record::Sample;
use nalgebra::{Rotation2, Vector2};
use plotters::prelude::*;

use crate::experiment::figures::register_font;

/// One landing to animate.
pub struct Clip<'a> {
    pub title: String,
    pub samples: &'a [Sample],
    /// y of the ground.
    pub level: f64,
    pub color: RGBColor,
}

/// World positions of every body frame origin.
fn body_origins(model: &dyn DynModel, q: &[f64]) -> Vec<Vector2<f64>> {
    let info = model.info();
    model
        .body_poses(q)
        .iter()
        .zip(info.bodies)
        .map(|(pose, body)| {
            let r = Rotation2::new(pose.z);
            Vector2::new(pose.x, pose.y) - r * Vector2::new(body.com[0], body.com[1])
        })
        .collect()
}

/// The stick figure's segments at q.
pub fn segments(model: &dyn DynModel, q: &[f64]) -> Vec<(Vector2<f64>, Vector2<f64>, bool)> {
    let info = model.info();
    let origins = body_origins(model, q);
    let mut out = Vec::new();
    for (b, body) in info.bodies.iter().enumerate() {
        if let (Some(parent), JointKind::Revolute { .. } | JointKind::Fixed { .. }) =
            (body.parent, body.joint)
        {
            out.push((origins[parent], origins[b], false));
        }
    }
    for (i, p) in info.points.iter().enumerate() {
        let at = model.point_position(i, q);
        out.push((origins[p.body], at, p.role == PointRole::Protected));
    }
    out
}

/// Writes the GIF: one frame every `frame` seconds of simulated time, at
/// `frame_delay_ms` per frame; `force_scale` m of arrow per N.
pub fn write_gif(
    path: &Path,
    model: &dyn DynModel,
    clips: &[Clip],
    frame: f64,
    frame_delay_ms: u32,
    force_scale: f64,
) -> Result<usize, String> {
    register_font();
    let end = clips
        .iter()
        .filter_map(|c| c.samples.last().map(|s| s.t))
        .fold(0.0, f64::max);
    let frames = (end / frame + 1e-9).floor() as usize + 1;
    let width = 480 * clips.len().max(1) as u32;
    let root = BitMapBackend::gif(path, (width, 420), frame_delay_ms)
        .map_err(|e| format!("{}: {e}", path.display()))?
        .into_drawing_area();
    let fail = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    for k in 0..frames {
        let t = k as f64 * frame;
        root.fill(&WHITE).map_err(|e| fail(&e))?;
        for (clip, area) in clips.iter().zip(root.split_evenly((1, clips.len().max(1)))) {
            let i = clip.samples.partition_point(|s| s.t <= t + 1e-12).max(1) - 1;
            let s = &clip.samples[i];
            let cx = s.com_position[0];
            let x_range = (cx - 0.35)..(cx + 0.35);
            let y_range = (clip.level - 0.05)..(clip.level + 0.55);
            let mut chart = ChartBuilder::on(&area)
                .caption(
                    format!("{}  t = {:.3} s", clip.title, s.t),
                    ("sans-serif", 18),
                )
                .margin(6)
                .build_cartesian_2d(x_range.clone(), y_range)
                .map_err(|e| fail(&e))?;
            let ground = [(x_range.start, clip.level), (x_range.end, clip.level)];
            chart
                .draw_series(LineSeries::new(ground, BLACK.stroke_width(2)))
                .map_err(|e| fail(&e))?;
            for (a, b, protected) in segments(model, &s.q) {
                let style = if protected {
                    RGBColor(120, 120, 120).stroke_width(2)
                } else {
                    clip.color.stroke_width(4)
                };
                chart
                    .draw_series(LineSeries::new([(a.x, a.y), (b.x, b.y)], style))
                    .map_err(|e| fail(&e))?;
            }
            for (f, p) in s.contact_force.iter().zip(&s.tip_position) {
                if f[0] == 0.0 && f[1] == 0.0 {
                    continue;
                }
                let tip = (p[0] + f[0] * force_scale, p[1] + f[1] * force_scale);
                chart
                    .draw_series(LineSeries::new([(p[0], p[1]), tip], GREEN.stroke_width(3)))
                    .map_err(|e| fail(&e))?;
                chart
                    .draw_series([Circle::new(tip, 3, GREEN.filled())])
                    .map_err(|e| fail(&e))?;
            }
        }
        root.present().map_err(|e| fail(&e))?;
    }
    Ok(frames)
}
