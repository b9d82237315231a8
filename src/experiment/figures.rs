//! Figures like the paper's Figs. 2–6: one panel per quantity, the rigid
//! landing red solid and the deformable one blue dotted on the same axes,
//! written as PNG and SVG with plotters and the bundled DejaVu Sans font
//! (no system libraries).

use std::path::{Path, PathBuf};
use std::sync::Once;

use crate::experiment::error::{ProductError, file, image};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

/// DejaVu Sans (Bitstream Vera licence, `assets/fonts/DejaVuSans-LICENSE.txt`).
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Registers the bundled font as plotters' `sans-serif`, once.
pub fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        for style in [FontStyle::Normal, FontStyle::Bold] {
            plotters::style::register_font("sans-serif", style, FONT)
                .unwrap_or_else(|_| panic!("the bundled font parses"));
        }
    });
}

/// How a line is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LineKind {
    /// Red, solid.
    Rigid,
    /// Blue, dotted.
    Deformable,
    /// Light blue, dash-dotted: a deformable-ground run that does not land
    /// (the 5 m fall, beside the highest fall that lands).
    DeformableNotLanded,
    /// Orange, dash-dotted: the rigid-ground landing in the paper's
    /// touchdown order (rear pair first), beside ours.
    RigidRearFirst,
}

#[derive(Clone, Debug)]
pub struct Line {
    pub label: String,
    pub kind: LineKind,
    /// (t, value)
    pub points: Vec<(f64, f64)>,
}

#[derive(Clone, Debug)]
pub struct Panel {
    pub title: String,
    pub y_label: String,
    pub lines: Vec<Line>,
}

#[derive(Clone, Debug)]
pub struct Figure {
    /// File stem.
    pub name: String,
    pub title: String,
    /// The x axis, shared by every panel.
    pub x_label: String,
    pub panels: Vec<Panel>,
}

/// Pixel size of a figure: two panels per row.
pub fn figure_size(panels: usize) -> (u32, u32) {
    let rows = panels.div_ceil(2).max(1) as u32;
    (1200, 80 + 300 * rows)
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-9 * lo.abs().max(1.0)).max(1e-12);
    (lo - pad, hi + pad)
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, figure: &Figure) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = root
        .titled(&figure.title, ("sans-serif", 26))
        .map_err(|e| e.to_string())?;
    let rows = figure.panels.len().div_ceil(2).max(1);
    let areas = root.split_evenly((rows, 2));
    let t_range = range(
        figure
            .panels
            .iter()
            .flat_map(|p| p.lines.iter().flat_map(|l| l.points.iter().map(|p| p.0))),
    );
    for (panel, area) in figure.panels.iter().zip(areas) {
        let y_range = range(
            panel
                .lines
                .iter()
                .flat_map(|l| l.points.iter().map(|p| p.1)),
        );
        let mut chart = ChartBuilder::on(&area)
            .caption(&panel.title, ("sans-serif", 18))
            .margin(8)
            .x_label_area_size(36)
            .y_label_area_size(64)
            .build_cartesian_2d(t_range.0..t_range.1, y_range.0..y_range.1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(&figure.x_label)
            .y_desc(&panel.y_label)
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|e| e.to_string())?;
        // One-pixel strokes: plotters draws wider strokes as mitred polygons,
        // which spike at the reversals an impact puts into a series.
        for line in &panel.lines {
            let points = line.points.iter().copied().filter(|p| p.1.is_finite());
            match line.kind {
                LineKind::Rigid => chart
                    .draw_series(LineSeries::new(points, RED.stroke_width(1)))
                    .map_err(|e| e.to_string())?
                    .label(&line.label)
                    .legend(|(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2))
                    }),
                LineKind::Deformable => chart
                    .draw_series(DashedLineSeries::new(points, 3, 3, BLUE.stroke_width(1)))
                    .map_err(|e| e.to_string())?
                    .label(&line.label)
                    .legend(|(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2))
                    }),
                LineKind::DeformableNotLanded => chart
                    .draw_series(DashedLineSeries::new(
                        points,
                        6,
                        2,
                        LIGHT_BLUE.stroke_width(1),
                    ))
                    .map_err(|e| e.to_string())?
                    .label(&line.label)
                    .legend(|(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], LIGHT_BLUE.stroke_width(2))
                    }),
                LineKind::RigidRearFirst => {
                    let orange = RGBColor(230, 120, 0);
                    chart
                        .draw_series(DashedLineSeries::new(points, 6, 2, orange.stroke_width(1)))
                        .map_err(|e| e.to_string())?
                        .label(&line.label)
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], orange.stroke_width(2))
                        })
                }
            };
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())
}

/// Writes `<dir>/<name>.png` and `<dir>/<name>.svg`; returns both paths.
pub fn write_figure(figure: &Figure, dir: &Path) -> Result<[PathBuf; 2], ProductError> {
    register_font();
    let size = figure_size(figure.panels.len());
    let png = dir.join(format!("{}.png", figure.name));
    let svg = dir.join(format!("{}.svg", figure.name));
    let mut rgb = vec![0u8; 3 * size.0 as usize * size.1 as usize];
    draw(
        BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area(),
        figure,
    )
    .map_err(image(&png))?;
    write_png(&png, &rgb, size)?;
    draw(SVGBackend::new(&svg, size).into_drawing_area(), figure).map_err(image(&svg))?;
    Ok([png, svg])
}

/// Writes 8-bit RGB pixels as a PNG: rows unfiltered, compressed by zlib
/// at level 1 (flate2's `Compression::fast()`, the level the png crate's
/// stream writer takes for `Compression::Fast`; its whole-image writer
/// takes `Fast` to mean fdeflate). plotters' own `present` (fdeflate,
/// adaptive filters) made 4.4 MB of `land`'s eight figures, and 6.4 MB of
/// report.html, which embeds them; this makes 1.4 and 2.3 MB of the same
/// pixels, and `land` takes the same time (zlib's default level: 0.63 MB,
/// `land` 1.07× slower; README, *How long `land` takes*). The rows go to
/// zlib in one write and the stream in one IDAT chunk: through png's
/// stream writer each row was two writes, and flate2's miniz_oxide
/// backend zeroes its 32 KiB output buffer on every write — 0.53 G of
/// `land`'s 5.9 G instructions (callgrind), for 16 000 writes.
fn write_png(path: &Path, rgb: &[u8], (width, height): (u32, u32)) -> Result<(), ProductError> {
    let row = 3 * width as usize;
    debug_assert_eq!(rgb.len(), row * height as usize, "RGB rows of the image");
    // Each row behind its filter byte (0: none).
    let mut filtered = Vec::with_capacity(rgb.len() + height as usize);
    for line in rgb.chunks_exact(row) {
        filtered.push(0);
        filtered.extend_from_slice(line);
    }
    let mut zlib = flate2::write::ZlibEncoder::new(
        Vec::with_capacity(rgb.len() / 8),
        flate2::Compression::fast(),
    );
    std::io::Write::write_all(&mut zlib, &filtered).map_err(image(path))?;
    let idat = zlib.finish().map_err(image(path))?;
    // Encoded in memory, then written at once: the I/O error, if any,
    // comes with its path.
    let mut bytes = Vec::with_capacity(idat.len() + 64);
    let mut encoder = png::Encoder::new(&mut bytes, width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(image(path))?;
    writer
        .write_chunk(png::chunk::IDAT, &idat)
        .map_err(image(path))?;
    writer.finish().map_err(image(path))?;
    std::fs::write(path, &bytes).map_err(file(path))
}

/// The colour of [`LineKind::DeformableNotLanded`] (in the figures and the
/// animation's panel).
pub const LIGHT_BLUE: RGBColor = RGBColor(100, 170, 255);

/// One landing's samples, drawn as `kind`, named `label` in the legends
/// (`land`: the scenario and its outcome, so that two runs on one surface
/// are told apart).
pub struct Run<'a> {
    pub kind: LineKind,
    pub label: String,
    pub samples: &'a [catland_runtime::sim::record::Sample],
}

/// A panel of `value(sample)` for every run.
fn panel(
    title: String,
    y_label: &str,
    runs: &[Run],
    value: impl Fn(&catland_runtime::sim::record::Sample) -> f64,
) -> Panel {
    Panel {
        title,
        y_label: y_label.to_string(),
        lines: runs
            .iter()
            .map(|r| Line {
                label: r.label.clone(),
                kind: r.kind,
                points: r.samples.iter().map(|s| (s.t, value(s))).collect(),
            })
            .collect(),
    }
}

/// The paper's figures for landings on the given model: joint speeds
/// (Fig. 2), joint angles (Fig. 3), torques and commands (Fig. 4), tip
/// positions and velocities (Fig. 5), contact forces and the COM (Fig. 6).
/// `tips` are the contact tips' names in sample order; `weight` is BW (N).
pub fn landing_figures(
    info: &catland_runtime::ModelInfo,
    tips: &[&str],
    weight: f64,
    runs: &[Run],
) -> Vec<Figure> {
    let joints = info.joints;
    let per_joint =
        |name: &str,
         title: &str,
         unit: &str,
         f: &dyn Fn(&catland_runtime::sim::record::Sample, usize) -> f64| Figure {
            name: name.to_string(),
            title: title.to_string(),
            x_label: "t (s)".into(),
            panels: joints
                .iter()
                .enumerate()
                .map(|(j, joint)| panel(joint.name.to_string(), unit, runs, |s| f(s, j)))
                .collect(),
        };
    let mut figures = vec![
        per_joint("joint_speeds", "Joint speeds", "rad/s", &|s, j| {
            s.qd[joints[j].coordinate]
        }),
        per_joint("joint_angles", "Joint angles", "deg", &|s, j| {
            s.q[joints[j].coordinate].to_degrees()
        }),
        per_joint("torques", "Servo torques", "N·m", &|s, j| s.torque[j]),
        per_joint("commands", "Velocity commands", "rad/s", &|s, j| {
            s.command[j]
        }),
    ];
    let mut tip_panels = Vec::new();
    let mut force_panels = Vec::new();
    for (i, tip) in tips.iter().enumerate() {
        tip_panels.push(panel(format!("{tip} height"), "m", runs, |s| {
            s.tip_position[i][1]
        }));
        tip_panels.push(panel(format!("{tip} x"), "m", runs, |s| {
            s.tip_position[i][0]
        }));
        tip_panels.push(panel(format!("{tip} vy"), "m/s", runs, |s| {
            s.tip_velocity[i][1]
        }));
        tip_panels.push(panel(format!("{tip} vx"), "m/s", runs, |s| {
            s.tip_velocity[i][0]
        }));
        force_panels.push(panel(format!("{tip} normal force"), "BW", runs, |s| {
            s.contact_force[i][1] / weight
        }));
        force_panels.push(panel(format!("{tip} tangential force"), "BW", runs, |s| {
            s.contact_force[i][0] / weight
        }));
    }
    figures.push(Figure {
        name: "tips".into(),
        title: "Tip positions and velocities".into(),
        x_label: "t (s)".into(),
        panels: tip_panels,
    });
    figures.push(Figure {
        name: "contact_forces".into(),
        title: "Contact forces".into(),
        x_label: "t (s)".into(),
        panels: force_panels,
    });
    figures.push(Figure {
        name: "com".into(),
        title: "Centre of mass".into(),
        x_label: "t (s)".into(),
        panels: vec![
            panel("COM speed".into(), "m/s", runs, |s| {
                s.com_velocity[0].hypot(s.com_velocity[1])
            }),
            panel("COM acceleration".into(), "m/s²", runs, |s| {
                s.com_acceleration[0].hypot(s.com_acceleration[1])
            }),
            panel("COM height".into(), "m", runs, |s| s.com_position[1]),
            panel("COM vertical velocity".into(), "m/s", runs, |s| {
                s.com_velocity[1]
            }),
        ],
    });
    figures
}
