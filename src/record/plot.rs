//! PNG line plots for run folders (plotters, bitmap backend, the embedded DejaVu Sans font, so no
//! system fonts are needed): positions of every UAV against time, like the paper's Figs. 5–10,
//! and the trust weights d_ij. Lines that overlap stay visible: each series is drawn thinner
//! than the one before it (the first is widest, so it shows around the later ones) and carries
//! its own marker shape; reference values (the slots) are dashed lines in the series' colour;
//! events are labelled vertical dashes.

use super::RecordError;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

/// One line on a plot.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// (t_s, value) points in time order.
    pub points: Vec<(f64, f64)>,
}

/// A vertical marker (for example the push) drawn as a dashed line with a label.
#[derive(Debug, Clone)]
pub struct Marker {
    /// Time, s.
    pub t_s: f64,
    /// Label shown next to the line.
    pub label: String,
}

/// What to draw.
#[derive(Debug, Clone)]
pub struct PlotSpec<'a> {
    /// Title above the plot.
    pub title: &'a str,
    /// Y-axis label (with unit).
    pub y_label: &'a str,
    /// The lines.
    pub series: &'a [Series],
    /// Vertical markers.
    pub markers: &'a [Marker],
    /// Horizontal dashed reference lines: (series index for the colour, value).
    pub references: &'a [(usize, f64)],
    /// Fixed y range, or `None` to fit the data.
    pub y_range: Option<(f64, f64)>,
}

const COLORS: [RGBColor; 8] = [
    RGBColor(214, 39, 40),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

static FONT: Once = Once::new();

fn register_font() {
    FONT.call_once(|| {
        // The embedded font is valid; if registration ever failed, text would be missing but the
        // plot would still be drawn.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

/// Draw `spec` into a PNG at `path` (1000×500 px).
pub fn line_plot(path: &Path, spec: &PlotSpec<'_>) -> Result<(), RecordError> {
    register_font();
    draw(path, spec).map_err(|reason| RecordError::Plot {
        path: path.to_path_buf(),
        reason,
    })
}

fn draw(path: &Path, spec: &PlotSpec<'_>) -> Result<(), String> {
    let all = spec.series.iter().flat_map(|s| s.points.iter());
    let (mut t0, mut t1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(t, y) in all {
        if t.is_finite() && y.is_finite() {
            t0 = t0.min(t);
            t1 = t1.max(t);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if t0 > t1 {
        (t0, t1, y0, y1) = (0.0, 1.0, -1.0, 1.0);
    }
    if let Some(r) = spec.y_range {
        (y0, y1) = r;
    } else {
        let pad = ((y1 - y0) * 0.08).max(0.05);
        y0 -= pad;
        y1 += pad;
    }
    if t1 <= t0 {
        t1 = t0 + 1.0;
    }

    let root = BitMapBackend::new(path, (1000, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let mut chart = ChartBuilder::on(&root)
        .caption(spec.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(t0..t1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc(spec.y_label)
        .y_label_formatter(&|v: &f64| {
            // No "-0.0" tick.
            let r = (v * 100.0).round() / 100.0;
            format!("{}", if r == 0.0 { 0.0 } else { r })
        })
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|e| e.to_string())?;
    let n_series = spec.series.len();
    for &(k, v) in spec.references {
        let color = COLORS.get(k % COLORS.len()).copied().unwrap_or(BLACK);
        chart
            .draw_series(DashedLineSeries::new(
                [(t0, v), (t1, v)],
                10,
                6,
                ShapeStyle::from(&color.mix(0.45)).stroke_width(1),
            ))
            .map_err(|e| e.to_string())?;
    }
    for (idx, m) in spec.markers.iter().enumerate() {
        let style = ShapeStyle::from(&BLACK.mix(0.5)).stroke_width(1);
        chart
            .draw_series(DashedLineSeries::new(
                [(m.t_s, y0), (m.t_s, y1)],
                6,
                4,
                style,
            ))
            .map_err(|e| e.to_string())?;
        if !m.label.is_empty() {
            chart
                .draw_series(std::iter::once(Text::new(
                    m.label.clone(),
                    // Staggered down the top so neighbouring labels do not overprint.
                    (m.t_s, y1 - (y1 - y0) * 0.045 * (idx % 4) as f64),
                    ("sans-serif", 13).into_font(),
                )))
                .map_err(|e| e.to_string())?;
        }
    }
    for (k, s) in spec.series.iter().enumerate() {
        let color = COLORS.get(k % COLORS.len()).copied().unwrap_or(BLACK);
        // First drawn widest: a later line on top of it leaves its edges showing.
        let width = (2 + 2 * n_series.saturating_sub(k + 1)).min(8) as u32;
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .copied()
            .filter(|(t, y)| t.is_finite() && y.is_finite())
            .collect();
        chart
            .draw_series(LineSeries::new(
                pts.iter().copied(),
                ShapeStyle::from(&color.mix(0.85)).stroke_width(width),
            ))
            .map_err(|e| e.to_string())?
            .label(s.label.clone())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], color.stroke_width(3)));
        // A marker shape per series every ~1/25 of the points, offset per series.
        let every = (pts.len() / 25).max(1);
        let marks = pts
            .iter()
            .enumerate()
            .filter(|(i, _)| (i + k * every / n_series.max(1)) % every == 0)
            .map(|(_, p)| *p);
        let style = ShapeStyle::from(&color).filled();
        match k % 3 {
            0 => chart
                .draw_series(marks.map(|p| Circle::new(p, 4, style)))
                .map(|_| ()),
            1 => chart
                .draw_series(marks.map(|p| TriangleMarker::new(p, 5, style)))
                .map(|_| ()),
            _ => chart
                .draw_series(
                    marks.map(|p| Cross::new(p, 4, ShapeStyle::from(&color).stroke_width(2))),
                )
                .map(|_| ()),
        }
        .map_err(|e| e.to_string())?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_a_png() {
        let dir = std::env::temp_dir().join(format!("flockd-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("x.png");
        let s = vec![Series {
            label: "UAV 1".into(),
            points: (0..100)
                .map(|k| (k as f64 * 0.1, (k as f64 * 0.1).sin()))
                .collect(),
        }];
        let m = vec![Marker {
            t_s: 5.0,
            label: "push".into(),
        }];
        line_plot(
            &p,
            &PlotSpec {
                title: "test",
                y_label: "x [m]",
                series: &s,
                markers: &m,
                references: &[(0, 0.5)],
                y_range: None,
            },
        )
        .unwrap();
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
