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

/// One clip's panel in pixels.
const PANEL: (usize, usize) = (480, 420);

/// Writes the GIF: one frame every `frame` seconds of simulated time, at
/// `frame_delay_ms` per frame; `force_scale` m of arrow per N. Returns the
/// number of frames.
///
/// A frame is the clips' panels side by side, each drawn from the clip's
/// last sample not after the frame's time ([`draw_panel`]). A panel whose
/// sample is the one of the frame before (its run has ended) is not drawn
/// again, and each frame after the first stores only the rectangle that
/// changed (drawn over the one before: disposal `Keep`), so a panel that is
/// still costs nothing to draw or compress. Frames are drawn and
/// compressed in parallel ([`crate::experiment::lzw`]), four to a task (`encode_batch`), and
/// written in order; each clip's title is drawn once ([`PanelBackground`]).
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
    // Which sample each clip shows in each frame.
    let shown: Vec<Vec<usize>> = (0..frames)
        .map(|k| {
            clips
                .iter()
                .map(|c| sample_at(c, k as f64 * frame))
                .collect()
        })
        .collect();
    use rayon::prelude::*;
    // Each run of `BATCH` frames is one task: its frames depend on nothing
    // drawn by another (a task draws the panels its first frame changes
    // from), so the tasks run on every core without waiting for each other.
    let batches: Vec<std::ops::Range<usize>> = (0..frames)
        .step_by(BATCH)
        .map(|start| start..frames.min(start + BATCH))
        .collect();
    let backgrounds: Vec<PanelBackground> = clips
        .iter()
        .map(|c| PanelBackground::of(c, path))
        .collect::<Result<_, _>>()?;
    let draw =
        |c: usize, i: usize| draw_panel_on(&backgrounds[c], model, &clips[c], i, force_scale, path);
    let encoded: Vec<Vec<gif::Frame<'static>>> = batches
        .into_par_iter()
        .map(|range| encode_batch(range, &shown, &draw, frame_delay_ms))
        .collect::<Result<_, ProductError>>()?;
    for f in encoded.iter().flatten() {
        encoder
            .write_lzw_pre_encoded_frame(f)
            .map_err(|e| fail(&e))?;
    }
    Ok(frames)
}

/// Frames per task of [`write_gif`]: a task draws again the panels its
/// first frame changes from (drawn by the task before), one per clip.
const BATCH: usize = 4;

/// The GIF frames `range` (each but the first frame of the animation only
/// its rectangle that changed, over the frame before), compressed;
/// `shown[k][c]`: the sample of clip `c` in frame `k`, `draw(c, i)` its
/// panel. Each panel needed is drawn once.
fn encode_batch(
    range: std::ops::Range<usize>,
    shown: &[Vec<usize>],
    draw: &(dyn Fn(usize, usize) -> Result<Vec<u8>, ProductError> + Sync),
    frame_delay_ms: u32,
) -> Result<Vec<gif::Frame<'static>>, ProductError> {
    use std::collections::HashMap;
    let clips = shown.first().map_or(0, Vec::len);
    let changed = |k: usize| (0..clips).filter(move |&c| k == 0 || shown[k][c] != shown[k - 1][c]);
    let mut panels: HashMap<(usize, usize), Vec<u8>> = HashMap::new();
    let need = |panels: &mut HashMap<(usize, usize), Vec<u8>>, c: usize, i: usize| {
        if let std::collections::hash_map::Entry::Vacant(e) = panels.entry((c, i)) {
            e.insert(draw(c, i)?);
        }
        Ok::<(), ProductError>(())
    };
    // The panels that change, and what they change from.
    for k in range.clone() {
        for c in changed(k) {
            if k > 0 {
                need(&mut panels, c, shown[k - 1][c])?;
            }
            need(&mut panels, c, shown[k][c])?;
        }
    }
    let rects: Vec<_> = range
        .clone()
        .map(|k| {
            changed_panels_rectangle(changed(k), k == 0, |c| {
                (
                    &panels[&(c, shown[k - 1][c])][..],
                    &panels[&(c, shown[k][c])][..],
                )
            })
        })
        .collect();
    // A rectangle spanning panels that did not change shows them too.
    for (k, &(x0, _, x1, _)) in range.clone().zip(&rects) {
        let spanned = x0 / PANEL.0..=(x1 - 1) / PANEL.0;
        for (c, &i) in shown[k].iter().enumerate() {
            if spanned.contains(&c) {
                need(&mut panels, c, i)?;
            }
        }
    }
    Ok(range
        .zip(rects)
        .map(|(k, rect)| {
            let mut f = indexed_part(rect, |c| &panels[&(c, shown[k][c])][..]);
            f.delay = (frame_delay_ms / 10) as u16;
            f.buffer = std::borrow::Cow::Owned(crate::experiment::lzw::frame_data(&f.buffer));
            f
        })
        .collect())
}

/// The animation's size in pixels: 480 × 420 per clip, side by side.
pub fn frame_size(clips: &[Clip]) -> (u32, u32) {
    ((PANEL.0 * clips.len().max(1)) as u32, PANEL.1 as u32)
}

/// The clip's last sample not after `t` (its first before it starts).
fn sample_at(clip: &Clip, t: f64) -> usize {
    clip.samples.partition_point(|s| s.t <= t + 1e-12).max(1) - 1
}

/// One frame at simulated time `t` as RGB pixels: each clip's panel at its
/// last sample not after t, side by side.
pub fn draw_frame(
    model: &dyn DynModel,
    clips: &[Clip],
    t: f64,
    force_scale: f64,
    (width, height): (u32, u32),
    path: &Path,
) -> Result<Vec<u8>, ProductError> {
    let mut rgb = vec![255u8; (width * height * 3) as usize];
    for (c, clip) in clips.iter().enumerate() {
        let panel = draw_panel(model, clip, sample_at(clip, t), force_scale, path)?;
        put_panel(&mut rgb, &panel, c, width as usize);
    }
    Ok(rgb)
}

/// The panel of `clip` at its sample `i` as RGB pixels: the clip's title,
/// the ground, the stick figure, the contact forces, and the time under
/// the robot (where the frame changes anyway).
pub fn draw_panel(
    model: &dyn DynModel,
    clip: &Clip,
    i: usize,
    force_scale: f64,
    path: &Path,
) -> Result<Vec<u8>, ProductError> {
    let background = PanelBackground::of(clip, path)?;
    draw_panel_on(&background, model, clip, i, force_scale, path)
}

/// What every panel of a clip starts from: white with the clip's title
/// (drawn once: its glyphs are most of a panel's text), and the height the
/// title takes from the chart below it.
pub struct PanelBackground {
    rgb: Vec<u8>,
    title_height: i32,
}

/// The panel's margin around its chart, pixels.
const PANEL_MARGIN: i32 = 6;

impl PanelBackground {
    /// The background of `clip`'s panels: its title centred at the top, as
    /// plotters' `ChartBuilder::caption` places it inside the margin.
    pub fn of(clip: &Clip, path: &Path) -> Result<Self, ProductError> {
        let fail = |e: &dyn std::fmt::Display| image(path)(e);
        let (width, height) = (PANEL.0 as u32, PANEL.1 as u32);
        let mut rgb = vec![0u8; PANEL.0 * PANEL.1 * 3];
        let title_height;
        {
            let area = BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area();
            area.fill(&WHITE).map_err(|e| fail(&e))?;
            let inner = area.margin(PANEL_MARGIN, PANEL_MARGIN, PANEL_MARGIN, PANEL_MARGIN);
            let below = inner
                .titled(&clip.title, ("sans-serif", 18))
                .map_err(|e| fail(&e))?;
            title_height = below.get_base_pixel().1 - inner.get_base_pixel().1;
            area.present().map_err(|e| fail(&e))?;
        }
        Ok(PanelBackground { rgb, title_height })
    }
}

/// [`draw_panel`] over the clip's [`PanelBackground`].
pub fn draw_panel_on(
    background: &PanelBackground,
    model: &dyn DynModel,
    clip: &Clip,
    i: usize,
    force_scale: f64,
    path: &Path,
) -> Result<Vec<u8>, ProductError> {
    let fail = |e: &dyn std::fmt::Display| image(path)(e);
    let (width, height) = (PANEL.0 as u32, PANEL.1 as u32);
    let mut rgb = background.rgb.clone();
    {
        let area = BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area();
        let inner = area.margin(PANEL_MARGIN, PANEL_MARGIN, PANEL_MARGIN, PANEL_MARGIN);
        let (_, below) = inner.split_vertically(background.title_height);
        let s = &clip.samples[i];
        let cx = s.com_position[0];
        let x_range = (cx - 0.35)..(cx + 0.35);
        let y_range = (clip.level - 0.05)..(clip.level + 0.55);
        let mut chart = ChartBuilder::on(&below)
            .build_cartesian_2d(x_range.clone(), y_range)
            .map_err(|e| fail(&e))?;
        let ground = [(x_range.start, clip.level), (x_range.end, clip.level)];
        chart
            .draw_series(LineSeries::new(ground, BLACK.stroke_width(2)))
            .map_err(|e| fail(&e))?;
        let time = format!("t = {:.3} s", s.t);
        let style = TextStyle::from(("sans-serif", 16).into_font()).pos(
            plotters::style::text_anchor::Pos::new(
                plotters::style::text_anchor::HPos::Center,
                plotters::style::text_anchor::VPos::Center,
            ),
        );
        chart
            .draw_series([Text::new(time, (cx, clip.level - 0.025), style)])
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
        area.present().map_err(|e| fail(&e))?;
    }
    Ok(rgb)
}

/// The rectangle of the frame (frame pixels, half-open) that changed from
/// the frame before: all of it for the `first` frame, the union of the
/// `changed` panels' changed rectangles otherwise (`images(c)`: the panel
/// of place `c` before and now), a single pixel when nothing did.
fn changed_panels_rectangle<'a>(
    changed: impl Iterator<Item = usize>,
    first: bool,
    images: impl Fn(usize) -> (&'a [u8], &'a [u8]),
) -> (usize, usize, usize, usize) {
    let mut union: Option<(usize, usize, usize, usize)> = None;
    for c in changed {
        let rect = if first {
            Some((0, 0, PANEL.0, PANEL.1))
        } else {
            let (before, now) = images(c);
            changed_rectangle(before, now, PANEL.0, PANEL.1)
        };
        let Some((x0, y0, x1, y1)) = rect else {
            continue;
        };
        let (x0, x1) = (x0 + c * PANEL.0, x1 + c * PANEL.0);
        union = Some(union.map_or((x0, y0, x1, y1), |(a, b, c, d)| {
            (a.min(x0), b.min(y0), c.max(x1), d.max(y1))
        }));
    }
    union.unwrap_or((0, 0, 1, 1))
}

/// Copies a panel into its place `c` in a frame `width` pixels wide.
fn put_panel(frame: &mut [u8], panel: &[u8], c: usize, width: usize) {
    let row = 3 * PANEL.0;
    for (y, source) in panel.chunks_exact(row).enumerate() {
        let at = 3 * (y * width + c * PANEL.0);
        frame[at..at + row].copy_from_slice(source);
    }
}

/// The GIF frame of the rectangle `(x0, y0, x1, y1)` of the frame whose
/// panel at place `c` is `panel(c)` (RGB), mapped to [`PALETTE`], not yet
/// compressed.
fn indexed_part<'a>(
    (x0, y0, x1, y1): (usize, usize, usize, usize),
    panel: impl Fn(usize) -> &'a [u8],
) -> gif::Frame<'static> {
    let mut pixels = Vec::with_capacity((x1 - x0) * (y1 - y0));
    // Most pixels repeat the one before (the white around the figure):
    // the last colour's index is kept, the colour as one word (compared as
    // a 3-byte slice, this mapping took 0.30 G of `land`'s instructions; as
    // a word 0.24 G).
    let word = |p: &[u8]| u32::from(p[0]) | u32::from(p[1]) << 8 | u32::from(p[2]) << 16;
    let mut last = (word(&[255; 3]), palette_index(255, 255, 255));
    for y in y0..y1 {
        let mut x = x0;
        while x < x1 {
            // The run of the row inside one panel.
            let c = x / PANEL.0;
            let end = x1.min((c + 1) * PANEL.0);
            let at = 3 * (y * PANEL.0 + x - c * PANEL.0);
            let row = &panel(c)[at..at + 3 * (end - x)];
            pixels.extend(row.chunks_exact(3).map(|p| {
                let colour = word(p);
                if colour != last.0 {
                    last = (colour, palette_index(p[0], p[1], p[2]));
                }
                last.1
            }));
            x = end;
        }
    }
    let mut f = gif::Frame::from_indexed_pixels((x1 - x0) as u16, (y1 - y0) as u16, pixels, None);
    (f.left, f.top) = (x0 as u16, y0 as u16);
    f.dispose = gif::DisposalMethod::Keep;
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
    let line = |y: usize| y * row..(y + 1) * row;
    changed_rows_rectangle(|y| &a[line(y)], |y| &b[line(y)], w, h)
}

/// [`changed_rectangle`] of two images given by their rows (`3 w` bytes
/// each).
fn changed_rows_rectangle<'a, 'b>(
    a: impl Fn(usize) -> &'a [u8],
    b: impl Fn(usize) -> &'b [u8],
    w: usize,
    h: usize,
) -> Option<(usize, usize, usize, usize)> {
    let differs = |y: usize| a(y) != b(y);
    let y0 = (0..h).find(|&y| differs(y))?;
    let y1 = (y0..h)
        .rev()
        .find(|&y| differs(y))
        .map_or(y0 + 1, |y| y + 1);
    let (mut x0, mut x1) = (w, 0);
    for y in y0..y1 {
        let (ra, rb) = (a(y), b(y));
        if let Some(i) = first_difference(&ra[..3 * x0], &rb[..3 * x0]) {
            x0 = i / 3;
        }
        if let Some(i) = last_difference(&ra[3 * x1..], &rb[3 * x1..]) {
            x1 = x1 + i / 3 + 1;
        }
    }
    Some((x0, y0, x1.max(x0 + 1), y1))
}

/// Bytes compared at once (as slices, i.e. by `memcmp`) before the byte
/// that differs is looked for.
const BLOCK: usize = 96;

/// The index of the first byte where `a` and `b` differ.
fn first_difference(a: &[u8], b: &[u8]) -> Option<usize> {
    let block = a
        .chunks(BLOCK)
        .zip(b.chunks(BLOCK))
        .position(|(x, y)| x != y)?;
    let at = block * BLOCK;
    (at..a.len()).find(|&i| a[i] != b[i])
}

/// The index of the last byte where `a` and `b` differ.
fn last_difference(a: &[u8], b: &[u8]) -> Option<usize> {
    let block = a
        .rchunks(BLOCK)
        .zip(b.rchunks(BLOCK))
        .position(|(x, y)| x != y)?;
    let end = a.len() - block * BLOCK;
    (0..end).rev().find(|&i| a[i] != b[i])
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

/// The colour a pixel has in the GIF: its `PALETTE` entry.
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
