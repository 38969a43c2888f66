//! PNG figures in the style of the source papers' plots: line charts with limits, several panels
//! stacked. Text is rendered with the embedded DejaVu Sans font (Bitstream Vera licence),
//! so figures look the same on every machine, with or without system fonts.

use plotters::prelude::*;
use plotters::style::FontStyle;
use std::path::Path;
use std::sync::Once;

static FONT: &[u8] = include_bytes!("DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn register() {
    REGISTER.call_once(|| {
        // The embedded font is valid; a failure would only lose the labels.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// A curve of a panel.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Points `(x, y)`.
    pub points: Vec<(f64, f64)>,
    /// Dashed (limits, references) or solid.
    pub dashed: bool,
    /// Palette index.
    pub color: usize,
}

impl Series {
    /// A solid curve.
    pub fn line(label: impl Into<String>, points: Vec<(f64, f64)>, color: usize) -> Self {
        Self { label: label.into(), points, dashed: false, color }
    }

    /// A dashed curve (a limit or a reference).
    pub fn dashed(label: impl Into<String>, points: Vec<(f64, f64)>, color: usize) -> Self {
        Self { label: label.into(), points, dashed: true, color }
    }
}

/// One chart of a figure.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Title above the chart.
    pub title: String,
    /// X axis label.
    pub x_label: String,
    /// Y axis label.
    pub y_label: String,
    /// The curves.
    pub series: Vec<Series>,
}

fn color(i: usize) -> RGBColor {
    const P: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(255, 127, 14),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
    ];
    P[i % P.len()]
}

fn range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-9 * hi.abs().max(1.0));
    (lo - pad, hi + pad)
}

/// The y range of a panel: all values, unless a few outliers (single-cycle spikes) stretch it
/// beyond three times the span of the central 99 % — then that span (the spikes are clipped).
fn robust_range(panel: &Panel) -> (f64, f64) {
    let mut v: Vec<f64> =
        panel.series.iter().flat_map(|s| s.points.iter().map(|p| p.1)).filter(|y| y.is_finite()).collect();
    let full = range(v.iter().copied());
    if v.len() < 200 {
        return full;
    }
    v.sort_by(f64::total_cmp);
    let q = |f: f64| v[((v.len() - 1) as f64 * f).round() as usize];
    let (lo, hi) = (q(0.005), q(0.995));
    let span = (hi - lo).max(1e-12);
    if full.1 - full.0 > 3.0 * span {
        (lo - 0.15 * span, hi + 0.15 * span)
    } else {
        full
    }
}

/// The legend's corner: the one with the fewest points of the panel near it.
fn legend_corner(panel: &Panel, (x0, x1): (f64, f64), (y0, y1): (f64, f64)) -> SeriesLabelPosition {
    let (w, h) = (x1 - x0, y1 - y0);
    let near = |left: bool, top: bool| {
        panel
            .series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|(x, y)| {
                let fx = (x - x0) / w;
                let fy = (y - y0) / h;
                (if left { fx < 0.35 } else { fx > 0.65 }) && (if top { fy > 0.6 } else { fy < 0.4 })
            })
            .count()
    };
    let corners = [
        (near(false, true), SeriesLabelPosition::UpperRight),
        (near(true, true), SeriesLabelPosition::UpperLeft),
        (near(false, false), SeriesLabelPosition::LowerRight),
        (near(true, false), SeriesLabelPosition::LowerLeft),
    ];
    corners.into_iter().min_by_key(|c| c.0).map(|c| c.1).unwrap_or(SeriesLabelPosition::UpperRight)
}

/// A polyline clipped to the box `((x0, x1), (y0, y1))` (Liang–Barsky per segment): the pieces
/// inside, split where the line leaves the box.
fn clip_polyline(pts: &[(f64, f64)], ((x0, x1), (y0, y1)): ((f64, f64), (f64, f64))) -> Vec<Vec<(f64, f64)>> {
    let inside = |p: (f64, f64)| p.0 >= x0 && p.0 <= x1 && p.1 >= y0 && p.1 <= y1;
    // The parameters (t0, t1) of the segment a → b inside the box.
    let params = |a: (f64, f64), b: (f64, f64)| {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
        for (p, q) in [(-dx, a.0 - x0), (dx, x1 - a.0), (-dy, a.1 - y0), (dy, y1 - a.1)] {
            if p == 0.0 {
                if q < 0.0 {
                    return None;
                }
            } else if p < 0.0 {
                t0 = t0.max(q / p);
            } else {
                t1 = t1.min(q / p);
            }
        }
        (t0 <= t1).then_some((t0, t1))
    };
    // Each end point from the nearer segment end (a far end, e.g. at 1e300, would cancel).
    let clip = |a: (f64, f64), b: (f64, f64)| {
        let (t0, t1) = params(a, b)?;
        let (u0, u1) = params(b, a)?;
        let at =
            |from: (f64, f64), to: (f64, f64), t: f64| (from.0 + t * (to.0 - from.0), from.1 + t * (to.1 - from.1));
        let entry = if t0 <= 0.5 { at(a, b, t0) } else { at(b, a, u1) };
        let exit = if t1 >= 0.5 { at(b, a, u0) } else { at(a, b, t1) };
        Some((entry, exit))
    };
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    if let (1, Some(&p)) = (pts.len(), pts.first()) {
        if inside(p) {
            cur.push(p);
        }
    }
    for w in pts.windows(2) {
        match clip(w[0], w[1]) {
            Some((a, b)) => {
                if cur.last() != Some(&a) {
                    if !cur.is_empty() {
                        out.push(std::mem::take(&mut cur));
                    }
                    cur.push(a);
                }
                cur.push(b);
            }
            None => {
                if !cur.is_empty() {
                    out.push(std::mem::take(&mut cur));
                }
            }
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// Writes the panels stacked vertically into a PNG of `width` pixels.
///
/// # Errors
/// A message when the file cannot be written.
pub fn write_png(path: &Path, panels: &[Panel], width: u32) -> Result<(), String> {
    write_panels(path, panels, width, 320, false)
}

/// Writes the panels stacked, each with equal scales on both axes (a path in a plane), `width`
/// pixels wide.
///
/// # Errors
/// A message when the file cannot be written.
pub fn write_png_equal(path: &Path, panels: &[Panel], width: u32) -> Result<(), String> {
    write_panels(path, panels, width, width * 4 / 5, true)
}

fn write_panels(path: &Path, panels: &[Panel], width: u32, panel_height: u32, equal: bool) -> Result<(), String> {
    register();
    let height = panel_height * panels.len().max(1) as u32;
    let root = BitMapBackend::new(path, (width, height)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let areas = root.split_evenly((panels.len().max(1), 1));
    for (panel, area) in panels.iter().zip(areas.iter()) {
        let (mut x0, mut x1) = range(panel.series.iter().flat_map(|s| s.points.iter().map(|p| p.0)));
        let (mut y0, mut y1) = if equal {
            range(panel.series.iter().flat_map(|s| s.points.iter().map(|p| p.1)))
        } else {
            robust_range(panel)
        };
        if equal {
            // The plotting area (less captions and label areas): metres per pixel alike.
            let (aw, ah) = area.dim_in_pixel();
            let (pw, ph) = ((aw as f64 - 100.0).max(1.0), (ah as f64 - 90.0).max(1.0));
            let scale = ((x1 - x0) / pw).max((y1 - y0) / ph);
            let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
            (x0, x1) = (cx - 0.5 * scale * pw, cx + 0.5 * scale * pw);
            (y0, y1) = (cy - 0.5 * scale * ph, cy + 0.5 * scale * ph);
        }
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(&panel.x_label)
            .y_desc(&panel.y_label)
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|e| e.to_string())?;
        // Points far outside the (robust) axis range would overflow the backend's pixel
        // coordinates: each line is clipped to the range widened by its own size on every side
        // (off the drawing area), split where it leaves that band.
        let band = ((x0 - (x1 - x0), x1 + (x1 - x0)), (y0 - (y1 - y0), y1 + (y1 - y0)));
        for s in &panel.series {
            let c = color(s.color);
            let pts: Vec<(f64, f64)> =
                s.points.iter().copied().filter(|p| p.0.is_finite() && p.1.is_finite()).collect();
            let mut pieces = clip_polyline(&pts, band);
            if pieces.is_empty() {
                // Wholly off the axes: still in the legend.
                pieces.push(Vec::new());
            }
            for (k, piece) in pieces.into_iter().enumerate() {
                let drawn = if s.dashed {
                    chart.draw_series(DashedLineSeries::new(piece, 6, 4, c.stroke_width(1)))
                } else {
                    chart.draw_series(LineSeries::new(piece, c.stroke_width(2)))
                }
                .map_err(|e| e.to_string())?;
                if k == 0 {
                    drawn
                        .label(&s.label)
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
                }
            }
        }
        chart
            .configure_series_labels()
            .position(legend_corner(panel, (x0, x1), (y0, y1)))
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| format!("{}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::clip_polyline;

    #[test]
    fn lines_are_clipped_to_the_band_and_split_where_they_leave_it() {
        let band = ((0.0, 10.0), (-1.0, 1.0));
        // In, far out (a spike of 1e300), back in: two pieces, each ending on the band's edge.
        let pts = [(0.0, 0.0), (1.0, 0.5), (2.0, 1e300), (3.0, 0.5), (4.0, 0.0)];
        let pieces = clip_polyline(&pts, band);
        assert_eq!(pieces.len(), 2, "{pieces:?}");
        assert_eq!(pieces[0][..2], [(0.0, 0.0), (1.0, 0.5)]);
        let (x, y) = pieces[0][2];
        assert!((y - 1.0).abs() < 1e-12 && (1.0..1.0 + 1e-12).contains(&x), "{x} {y}");
        assert_eq!(pieces[1].last(), Some(&(4.0, 0.0)));
        assert!(pieces.iter().flatten().all(|p| p.1.abs() <= 1.0 && (0.0..=10.0).contains(&p.0)));
        // Wholly outside: nothing; a segment crossing the band: its inner part.
        assert!(clip_polyline(&[(0.0, 5.0), (10.0, 5.0)], band).is_empty());
        assert_eq!(clip_polyline(&[(5.0, -3.0), (5.0, 3.0)], band), vec![vec![(5.0, -1.0), (5.0, 1.0)]]);
    }
}
