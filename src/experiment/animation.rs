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
/// `frame_delay_ms` per frame; `force_scale` m of arrow per N. Returns the
/// number of frames.
///
/// Each frame after the first stores only the rectangle that changed since
/// the frame before (drawn over it: disposal `Keep`), so a panel whose run
/// has ended, or a cat at rest, costs nothing to compress. Frames are drawn
/// and compressed in parallel, a few at a time.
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
    let size = frame_size(clips);
    let fail = |e: &dyn std::fmt::Display| image(path)(e);
    let file = std::fs::File::create(path).map_err(crate::experiment::error::file(path))?;
    let mut encoder = gif::Encoder::new(
        std::io::BufWriter::new(file),
        size.0 as u16,
        size.1 as u16,
        &PALETTE,
    )
    .map_err(|e| fail(&e))?;
    encoder
        .set_repeat(gif::Repeat::Infinite)
        .map_err(|e| fail(&e))?;
    use rayon::prelude::*;
    // Frames in flight at once: enough for every core, few enough that
    // their RGB buffers (2.4 MB each for four clips) stay small.
    let batch = 2 * rayon::current_num_threads().max(1);
    let mut previous: Option<Vec<u8>> = None;
    for start in (0..frames).step_by(batch) {
        let drawn: Vec<Vec<u8>> = (start..frames.min(start + batch))
            .into_par_iter()
            .map(|k| draw_frame(model, clips, k as f64 * frame, force_scale, size, path))
            .collect::<Result<_, ProductError>>()?;
        let encoded: Vec<gif::Frame<'static>> = (0..drawn.len())
            .into_par_iter()
            .map(|i| {
                let before = if i == 0 {
                    previous.as_deref()
                } else {
                    Some(&drawn[i - 1][..])
                };
                let mut f = changed_part(before, &drawn[i], size);
                f.delay = (frame_delay_ms / 10) as u16;
                f
            })
            .collect();
        for f in &encoded {
            encoder
                .write_lzw_pre_encoded_frame(f)
                .map_err(|e| fail(&e))?;
        }
        previous = drawn.into_iter().last();
    }
    Ok(frames)
}

/// The animation's size in pixels: 480 × 420 per clip, side by side.
pub fn frame_size(clips: &[Clip]) -> (u32, u32) {
    (480 * clips.len().max(1) as u32, 420)
}

/// One frame at simulated time `t` as RGB pixels (each clip at its last
/// sample not after t).
pub fn draw_frame(
    model: &dyn DynModel,
    clips: &[Clip],
    t: f64,
    force_scale: f64,
    (width, height): (u32, u32),
    path: &Path,
) -> Result<Vec<u8>, ProductError> {
    let fail = |e: &dyn std::fmt::Display| image(path)(e);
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
    Ok(rgb)
}

/// The GIF frame of `rgb` over `before`: the smallest rectangle holding
/// every changed pixel (a single pixel when nothing changed), mapped to
/// [`PALETTE`] and compressed; the whole frame when there is no `before`.
fn changed_part(
    before: Option<&[u8]>,
    rgb: &[u8],
    (width, height): (u32, u32),
) -> gif::Frame<'static> {
    let (w, h) = (width as usize, height as usize);
    let (x0, y0, x1, y1) = match before {
        None => (0, 0, w, h),
        Some(before) => changed_rectangle(before, rgb, w, h).unwrap_or((0, 0, 1, 1)),
    };
    let mut pixels = Vec::with_capacity((x1 - x0) * (y1 - y0));
    for row in rgb.chunks_exact(3 * w).take(y1).skip(y0) {
        pixels.extend(
            row[3 * x0..3 * x1]
                .chunks_exact(3)
                .map(|c| palette_index(c[0], c[1], c[2])),
        );
    }
    let mut f = gif::Frame::from_indexed_pixels((x1 - x0) as u16, (y1 - y0) as u16, pixels, None);
    (f.left, f.top) = (x0 as u16, y0 as u16);
    f.dispose = gif::DisposalMethod::Keep;
    f.make_lzw_pre_encoded();
    f
}

/// The half-open pixel rectangle `(x0, y0, x1, y1)` outside which two RGB
/// images of `w × h` agree (`None` when they are equal).
pub fn changed_rectangle(
    a: &[u8],
    b: &[u8],
    w: usize,
    h: usize,
) -> Option<(usize, usize, usize, usize)> {
    let row = 3 * w;
    let differs = |y: usize| a[y * row..(y + 1) * row] != b[y * row..(y + 1) * row];
    let y0 = (0..h).find(|&y| differs(y))?;
    let y1 = (y0..h)
        .rev()
        .find(|&y| differs(y))
        .map_or(y0 + 1, |y| y + 1);
    let (mut x0, mut x1) = (w, 0);
    for y in y0..y1 {
        let (ra, rb) = (&a[y * row..(y + 1) * row], &b[y * row..(y + 1) * row]);
        if let Some(x) = (0..x0).find(|&x| ra[3 * x..3 * x + 3] != rb[3 * x..3 * x + 3]) {
            x0 = x;
        }
        if let Some(x) = (x1..w)
            .rev()
            .find(|&x| ra[3 * x..3 * x + 3] != rb[3 * x..3 * x + 3])
        {
            x1 = x + 1;
        }
    }
    Some((x0, y0, x1.max(x0 + 1), y1))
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

/// The colour a pixel has in the GIF: its [`PALETTE`] entry.
pub fn palette_colour(r: u8, g: u8, b: u8) -> [u8; 3] {
    let i = 3 * palette_index(r, g, b) as usize;
    [PALETTE[i], PALETTE[i + 1], PALETTE[i + 2]]
}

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
