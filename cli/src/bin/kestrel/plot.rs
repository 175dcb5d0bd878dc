//! The log-log plot of error against time, drawn with plotters into a PNG.

use anyhow::{Context, Result};
use kestrel_core::converge::Curve;
use plotters::prelude::*;
use std::path::Path;

/// Fonts looked for, in order, to label the plot; `KESTREL_FONT` names another. The
/// plot is drawn without text if none exists (kestrel ships no font).
const FONT_PATHS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/liberation-sans/LiberationSans-Regular.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
    "/Library/Fonts/Arial.ttf",
    "C:\\Windows\\Fonts\\arial.ttf",
];

/// Register a system font with plotters once; false if there is none.
fn register_font() -> bool {
    static FOUND: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *FOUND.get_or_init(|| {
        let env = std::env::var("KESTREL_FONT").ok();
        for p in env.iter().map(String::as_str).chain(FONT_PATHS.iter().copied()) {
            if let Ok(bytes) = std::fs::read(p) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        false
    })
}

const COLORS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

pub const SIZE: (u32, u32) = (900, 600);

/// Relative MSE against seconds, one curve per integrator and sampler, dashed lines at
/// the target errors.
pub fn error_over_time(path: &Path, title: &str, curves: &[Curve], targets: &[f64]) -> Result<()> {
    let labels = register_font();
    if !labels {
        tracing::warn!("no font found (set KESTREL_FONT to a .ttf): the plot has no text");
    }
    let pts: Vec<(f64, f64)> =
        curves.iter().flat_map(|c| c.error_over_time()).filter(|p| p.0 > 0.0 && p.1 > 0.0).collect();
    let (mut t0, mut t1) = pts.iter().fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let (mut e0, mut e1) = pts
        .iter()
        .chain(targets.iter().map(|t| (1.0, *t)).collect::<Vec<_>>().iter())
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
    if pts.is_empty() {
        (t0, t1, e0, e1) = (0.1, 1.0, 1e-3, 1.0);
    }
    let mut buf = vec![0u8; (SIZE.0 * SIZE.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, SIZE).into_drawing_area();
        root.fill(&WHITE)?;
        let mut builder = ChartBuilder::on(&root);
        builder.margin(20);
        if labels {
            builder.caption(title, ("sans-serif", 20)).x_label_area_size(45).y_label_area_size(70);
        }
        let mut chart =
            builder.build_cartesian_2d((t0 / 1.5..t1 * 1.5).log_scale(), (e0 / 2.0..e1 * 2.0).log_scale())?;
        let mut mesh = chart.configure_mesh();
        if labels {
            mesh.x_desc("render time (s)").y_desc("relative MSE").y_label_formatter(&|v| format!("{v:.0e}"));
        } else {
            mesh.x_labels(0).y_labels(0);
        }
        mesh.draw()?;
        for &t in targets {
            chart.draw_series(DashedLineSeries::new(
                [(t0 / 1.5, t), (t1 * 1.5, t)],
                6,
                4,
                BLACK.mix(0.4).stroke_width(1),
            ))?;
        }
        for (i, c) in curves.iter().enumerate() {
            let color = COLORS[i % COLORS.len()];
            let line: Vec<(f64, f64)> = c.error_over_time().into_iter().filter(|p| p.0 > 0.0 && p.1 > 0.0).collect();
            let series = chart.draw_series(LineSeries::new(line.clone(), color.stroke_width(2)))?;
            if labels {
                series
                    .label(c.label())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
            }
            chart.draw_series(line.iter().map(|&p| Circle::new(p, 3, color.filled())))?;
        }
        if labels {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::LowerLeft)
                .background_style(WHITE.mix(0.9))
                .border_style(BLACK)
                .draw()?;
        }
        root.present()?;
    }
    let img = image::RgbImage::from_raw(SIZE.0, SIZE.1, buf).context("plot buffer")?;
    img.save(path).with_context(|| format!("{}", path.display()))?;
    Ok(())
}
