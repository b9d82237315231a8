//! Figures and the animation: sizes, non-blank pixels, the number of series.

use std::path::Path;

use catland::experiment::animation::{Clip, draw_frame, frame_size, palette_colour, write_gif};
use catland::experiment::figures::{LineKind, Run, figure_size, landing_figures, write_figure};
use catland::scenario::Scenario;
use catland_runtime::sim::record::{Recorder, Sample};

fn run(name: &str, duration: f64) -> (Scenario, Vec<Sample>) {
    let mut s = Scenario::load(Path::new(&format!("scenarios/{name}.ron"))).unwrap();
    s.config.duration = duration;
    let mut rec = Recorder::default();
    let (_, error) = s.run(&mut rec);
    assert!(error.is_none());
    (s, rec.samples)
}

/// The two drops as animation clips, rigid (red) beside deformable (blue).
fn clips<'a>(rigid: &'a [Sample], deformable: &'a [Sample]) -> [Clip<'a>; 2] {
    [
        Clip {
            title: "rigid".into(),
            samples: rigid,
            level: 0.0,
            color: plotters::style::RED,
        },
        Clip {
            title: "deformable".into(),
            samples: deformable,
            level: 0.0,
            color: plotters::style::BLUE,
        },
    ]
}

/// Fraction of pixels that are not white.
fn ink(path: &Path) -> (u32, u32, f64) {
    let img = image::open(path).unwrap().to_rgb8();
    let inked = img.pixels().filter(|p| p.0 != [255, 255, 255]).count();
    (
        img.width(),
        img.height(),
        inked as f64 / (img.width() * img.height()) as f64,
    )
}

#[test]
fn landing_figures_have_both_surfaces_on_every_panel() {
    let (s, rigid) = run("drop_rigid", 0.3);
    let (_, deformable) = run("drop_deformable", 0.3);
    let info = s.model.info();
    let runs = [
        Run {
            kind: LineKind::Rigid,
            label: "drop_rigid: landed".into(),
            samples: &rigid,
        },
        Run {
            kind: LineKind::Deformable,
            label: "drop_deformable: landed".into(),
            samples: &deformable,
        },
    ];
    let figures = landing_figures(info, &["rear_tip", "front_tip"], 2.865 * 9.81, &runs);
    let names: Vec<_> = figures.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "joint_speeds",
            "joint_angles",
            "torques",
            "commands",
            "tips",
            "contact_forces",
            "com"
        ]
    );
    let dir = std::env::temp_dir().join(format!("catland-fig-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for f in &figures {
        assert!(f.panels.iter().all(|p| p.lines.len() == 2), "{}", f.name);
        let [png, svg] = write_figure(f, &dir).unwrap();
        let (w, h, ink) = ink(&png);
        assert_eq!((w, h), figure_size(f.panels.len()));
        assert!(ink > 0.02 && ink < 0.6, "{}: ink {ink}", f.name);
        // Compressed by zlib (plotters' own encoder, fdeflate, left these
        // figures at 2.0 MB of their 3.5 MB raw: this fails with it).
        let bytes = std::fs::metadata(&png).unwrap().len();
        let raw = 3 * u64::from(w) * u64::from(h);
        assert!(12 * bytes < raw, "{}: {bytes} bytes of {raw}", f.name);
        let text = std::fs::read_to_string(&svg).unwrap();
        // Red solid and blue dashed: one of each per panel, plus the legend.
        let red = text.matches("stroke=\"#FF0000\"").count();
        let blue = text.matches("stroke=\"#0000FF\"").count();
        assert!(red >= f.panels.len(), "{}: {red} red elements", f.name);
        assert!(blue >= f.panels.len(), "{}: {blue} blue elements", f.name);
        assert!(text.contains(&f.panels[0].title));
        // Each run is named in the legends by its label.
        assert!(
            text.contains("drop_rigid: landed") && text.contains("drop_deformable: landed"),
            "{}: a run's label is missing",
            f.name
        );
    }
    let gif = dir.join("landing.gif");
    let clips = clips(&rigid, &deformable);
    let frames = write_gif(&gif, s.model.as_ref(), &clips, 0.02, 40, 0.005).unwrap();
    assert_eq!(frames, 16);
    let (w, h, ink) = ink(&gif);
    assert_eq!((w, h), (960, 420));
    assert!(ink > 0.005, "ink {ink}");
    let decoder = image::codecs::gif::GifDecoder::new(std::fs::File::open(&gif).unwrap()).unwrap();
    use image::AnimationDecoder;
    assert_eq!(decoder.into_frames().count(), frames);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Each GIF frame stores only what changed since the one before: decoded
/// (composited over the frames before it), every frame is the full
/// drawing of its time, pixel for pixel. A clip that ends early leaves its
/// panel still, which the frames after it must keep.
#[test]
fn the_animation_frames_composite_to_the_full_drawings() {
    let (s, rigid) = run("drop_rigid", 0.3);
    let (_, deformable) = run("drop_deformable", 0.12);
    let clips = clips(&rigid, &deformable);
    let dir = std::env::temp_dir().join(format!("catland-gif-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let gif = dir.join("landing.gif");
    let frames = write_gif(&gif, s.model.as_ref(), &clips, 0.02, 40, 0.005).unwrap();
    let decoder = image::codecs::gif::GifDecoder::new(std::fs::File::open(&gif).unwrap()).unwrap();
    use image::AnimationDecoder;
    let decoded: Vec<_> = decoder.into_frames().map(|f| f.unwrap()).collect();
    assert_eq!(decoded.len(), frames);
    let size = frame_size(&clips);
    for (k, frame) in decoded.iter().enumerate() {
        let rgb = draw_frame(s.model.as_ref(), &clips, k as f64 * 0.02, 0.005, size, &gif).unwrap();
        let buffer = frame.buffer();
        assert_eq!(buffer.dimensions(), size);
        let wrong = rgb
            .chunks_exact(3)
            .zip(buffer.pixels())
            .filter(|(c, p)| palette_colour(c[0], c[1], c[2]) != [p.0[0], p.0[1], p.0[2]])
            .count();
        assert_eq!(
            wrong, 0,
            "frame {k}: {wrong} pixels differ from its drawing"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
