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

use crate::experiment::error::{ProductError, image};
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
) -> Result<usize, ProductError> {
    register_font();
    let end = clips
        .iter()
        .filter_map(|c| c.samples.last().map(|s| s.t))
        .fold(0.0, f64::max);
    let frames = (end / frame + 1e-9).floor() as usize + 1;
    let width = 480 * clips.len().max(1) as u32;
    let height = 420u32;
    let fail = |e: &dyn std::fmt::Display| image(path)(e);
    // Each frame drawn into its own buffer, mapped to a fixed palette and
    // compressed, all frames at once; then written in order. (plotters'
    // GIF backend quantizes every frame with NeuQuant, one after another:
    // 9 s of the 13 s `land` took on 4 clips.)
    let draw = |k: usize| -> Result<Vec<u8>, ProductError> {
        let t = k as f64 * frame;
        let mut rgb = vec![0u8; (width * height * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area();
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
        let pixels: Vec<u8> = rgb
            .chunks_exact(3)
            .map(|c| palette_index(c[0], c[1], c[2]))
            .collect();
        let mut f = gif::Frame::from_indexed_pixels(width as u16, height as u16, pixels, None);
        f.delay = (frame_delay_ms / 10) as u16;
        f.make_lzw_pre_encoded();
        Ok(f.buffer.into_owned())
    };
    use rayon::prelude::*;
    let encoded: Vec<Vec<u8>> = (0..frames)
        .into_par_iter()
        .map(draw)
        .collect::<Result<_, ProductError>>()?;
    let file = std::fs::File::create(path).map_err(crate::experiment::error::file(path))?;
    let mut encoder = gif::Encoder::new(
        std::io::BufWriter::new(file),
        width as u16,
        height as u16,
        &PALETTE,
    )
    .map_err(|e| fail(&e))?;
    encoder
        .set_repeat(gif::Repeat::Infinite)
        .map_err(|e| fail(&e))?;
    for buffer in encoded {
        let mut f = gif::Frame::default();
        (f.width, f.height) = (width as u16, height as u16);
        f.delay = (frame_delay_ms / 10) as u16;
        f.buffer = std::borrow::Cow::Owned(buffer);
        encoder
            .write_lzw_pre_encoded_frame(&f)
            .map_err(|e| fail(&e))?;
    }
    Ok(frames)
}

/// The animation's palette: the 6×6×6 colour cube (indices 0–215) and 40
/// greys (216–255), so that the drawing's colours (white, black, grey, the
/// primaries) and their anti-aliased blends map by arithmetic.
static PALETTE: [u8; 768] = {
    let mut p = [0u8; 768];
    let mut i = 0;
    while i < 216 {
        p[3 * i] = (i / 36 * 51) as u8;
        p[3 * i + 1] = (i / 6 % 6 * 51) as u8;
        p[3 * i + 2] = (i % 6 * 51) as u8;
        i += 1;
    }
    while i < 256 {
        let v = ((i - 216) * 255 / 39) as u8;
        p[3 * i] = v;
        p[3 * i + 1] = v;
        p[3 * i + 2] = v;
        i += 1;
    }
    p
};

/// The nearest entry of [`PALETTE`]: a grey to the grey ramp, any other
/// colour to the cube.
fn palette_index(r: u8, g: u8, b: u8) -> u8 {
    let (hi, lo) = (r.max(g).max(b), r.min(g).min(b));
    if hi - lo <= 8 {
        let v = (r as u32 + g as u32 + b as u32) / 3;
        return (216 + (v * 39 + 127) / 255) as u8;
    }
    let q = |c: u8| (c as u32 * 5 + 127) / 255;
    (36 * q(r) + 6 * q(g) + q(b)) as u8
}
