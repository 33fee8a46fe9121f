//! Plots of the validation report, drawn with plotters into PNG and SVG with an embedded font
//! (DejaVu Sans Mono, `DejaVuSansMono.ttf` beside this file; no system font libraries needed).

use anyhow::{anyhow, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: &[u8] = include_bytes!("DejaVuSansMono.ttf");
static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        for style in [FontStyle::Normal, FontStyle::Bold] {
            let _ = plotters::style::register_font("sans-serif", style, FONT);
        }
    });
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kind {
    Line,
    Points,
    LinePoints,
}

#[derive(Clone, Debug)]
pub struct Series {
    pub name: String,
    pub pts: Vec<(f64, f64)>,
    pub kind: Kind,
}

impl Series {
    pub fn line(name: impl Into<String>, pts: Vec<(f64, f64)>) -> Series {
        Series {
            name: name.into(),
            pts,
            kind: Kind::Line,
        }
    }
    pub fn points(name: impl Into<String>, pts: Vec<(f64, f64)>) -> Series {
        Series {
            name: name.into(),
            pts,
            kind: Kind::Points,
        }
    }
    pub fn line_points(name: impl Into<String>, pts: Vec<(f64, f64)>) -> Series {
        Series {
            name: name.into(),
            pts,
            kind: Kind::LinePoints,
        }
    }
}

#[derive(Clone, Debug, Default)]
pub struct Chart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
}

const COLOURS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

const W: u32 = 720;
const H: u32 = 480;

fn range(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in v.filter(|x| x.is_finite()) {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo <= 1e-300 {
        let pad = if lo.abs() > 0.0 { 0.1 * lo.abs() } else { 1.0 };
        return (lo - pad, hi + pad);
    }
    (lo, hi)
}

fn render<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, c: &Chart) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| anyhow!("{e:?}"))?;
    let all = || c.series.iter().flat_map(|s| s.pts.iter());
    let (x0, x1) = range(all().map(|p| p.0));
    let (y0, y1) = range(all().map(|p| p.1));
    let (y0, y1) = (
        y0.min(0.0).max(y0 - 0.05 * (y1 - y0)),
        y1 + 0.05 * (y1 - y0),
    );
    let mut ch = ChartBuilder::on(&root)
        .caption(&c.title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| anyhow!("{e:?}"))?;
    ch.configure_mesh()
        .x_desc(&c.x_label)
        .y_desc(&c.y_label)
        .label_style(("sans-serif", 13))
        .x_label_formatter(&|v| fmt_tick(*v))
        .y_label_formatter(&|v| fmt_tick(*v))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| anyhow!("{e:?}"))?;
    for (i, s) in c.series.iter().enumerate() {
        let col = COLOURS[i % COLOURS.len()];
        let pts: Vec<(f64, f64)> = s
            .pts
            .iter()
            .copied()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect();
        let style = ShapeStyle::from(&col).stroke_width(2);
        let anno = match s.kind {
            Kind::Line | Kind::LinePoints => {
                if s.kind == Kind::LinePoints {
                    ch.draw_series(pts.iter().map(|p| Circle::new(*p, 3, col.filled())))
                        .map_err(|e| anyhow!("{e:?}"))?;
                }
                ch.draw_series(LineSeries::new(pts.clone(), style))
                    .map_err(|e| anyhow!("{e:?}"))?
            }
            Kind::Points => ch
                .draw_series(pts.iter().map(|p| Circle::new(*p, 4, col.filled())))
                .map_err(|e| anyhow!("{e:?}"))?,
        };
        if !s.name.is_empty() {
            anno.label(s.name.clone()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(2))
            });
        }
    }
    if c.series.iter().any(|s| !s.name.is_empty()) {
        ch.configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 12))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| anyhow!("{e:?}"))?;
    }
    root.present().map_err(|e| anyhow!("{e:?}"))?;
    Ok(())
}

fn fmt_tick(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-3..1e5).contains(&a) {
        format!("{v:.1e}")
    } else if a >= 100.0 {
        format!("{v:.0}")
    } else if a >= 1.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.4}")
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_string()
    }
}

/// `stem.png`, `stem.svg` (appended: a stem may hold dots, e.g. `lambda1.0`).
fn files(stem: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let s = stem.as_os_str().to_string_lossy();
    (format!("{s}.png").into(), format!("{s}.svg").into())
}

/// Writes `stem.png` and `stem.svg`.
pub fn draw(c: &Chart, stem: &Path) -> Result<()> {
    register_font();
    let (png, svg) = files(stem);
    render(BitMapBackend::new(&png, (W, H)).into_drawing_area(), c)?;
    render(SVGBackend::new(&svg, (W, H)).into_drawing_area(), c)?;
    Ok(())
}

/// A damage picture: bond segments (mm) coloured by damage (0–1), on a light outline of the
/// specimen's particles (a subsample is enough to show the shape).
/// A segment (mm) and its damage.
pub type Segment = ((f64, f64), (f64, f64), f64);

pub struct Damage {
    pub title: String,
    pub outline: Vec<(f64, f64)>,
    /// ((x0, y0), (x1, y1), damage).
    pub bonds: Vec<Segment>,
}

fn render_damage<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, d: &Damage) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| anyhow!("{e:?}"))?;
    let (x0, x1) = range(d.outline.iter().map(|p| p.0));
    let (y0, y1) = range(d.outline.iter().map(|p| p.1));
    // Equal scales: pad the shorter side.
    let (w, h) = (x1 - x0, y1 - y0);
    let aspect = W as f64 / (H as f64 - 40.0);
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let (hw, hh) = if w / h > aspect {
        (0.52 * w, 0.52 * w / aspect)
    } else {
        (0.52 * h * aspect, 0.52 * h)
    };
    let mut ch = ChartBuilder::on(&root)
        .caption(&d.title, ("sans-serif", 16))
        .margin(8)
        .build_cartesian_2d(cx - hw..cx + hw, cy - hh..cy + hh)
        .map_err(|e| anyhow!("{e:?}"))?;
    let grey = RGBColor(200, 200, 200);
    ch.draw_series(d.outline.iter().map(|p| Pixel::new(*p, grey)))
        .map_err(|e| anyhow!("{e:?}"))?;
    for (a, b, dm) in &d.bonds {
        let t = dm.clamp(0.0, 1.0);
        let col = RGBColor(
            (255.0 * t.max(0.4)) as u8,
            (120.0 * (1.0 - t)) as u8,
            (40.0 * (1.0 - t)) as u8,
        );
        ch.draw_series(std::iter::once(PathElement::new(
            vec![*a, *b],
            col.stroke_width(2),
        )))
        .map_err(|e| anyhow!("{e:?}"))?;
    }
    root.present().map_err(|e| anyhow!("{e:?}"))?;
    Ok(())
}

pub fn draw_damage(d: &Damage, stem: &Path) -> Result<()> {
    register_font();
    let (png, svg) = files(stem);
    render_damage(BitMapBackend::new(&png, (W, H)).into_drawing_area(), d)?;
    render_damage(SVGBackend::new(&svg, (W, H)).into_drawing_area(), d)?;
    Ok(())
}
