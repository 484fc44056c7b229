//! SVG plots for report.html, drawn with plotters' SVG backend (text stays `<text>`, no fonts
//! needed): curves over time with an optional limit line, and a two-engine contact strip.

use plotters::prelude::*;

/// One curve: a label, values per frame (NaN = no value, a gap in the line), and a colour.
pub struct Curve<'a> {
    pub label: String,
    pub values: &'a [f64],
    pub color: RGBColor,
}

pub const WIDTH_PX: u32 = 900;
pub const HEIGHT_PX: u32 = 240;

/// Colours for up to eight curves (cycled).
pub const PALETTE: [RGBColor; 8] =
    [RGBColor(31, 119, 180), RGBColor(214, 39, 40), RGBColor(44, 160, 44), RGBColor(255, 127, 14), RGBColor(148, 103, 189), RGBColor(140, 86, 75), RGBColor(227, 119, 194), RGBColor(23, 190, 207)];

/// A line chart of `curves` against time (s) at `fps`, with a dashed red `limit` line when given.
pub fn line_chart(title: &str, y_label: &str, fps: f64, curves: &[Curve], limit: Option<f64>) -> String {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH_PX, HEIGHT_PX)).into_drawing_area();
        let _ = draw_lines(&root, title, y_label, fps, curves, limit);
        let _ = root.present();
    }
    svg
}

fn draw_lines(root: &DrawingArea<SVGBackend, plotters::coord::Shift>, title: &str, y_label: &str, fps: f64, curves: &[Curve], limit: Option<f64>) -> Result<(), Box<dyn std::error::Error>> {
    root.fill(&WHITE)?;
    let n = curves.iter().map(|c| c.values.len()).max().unwrap_or(0).max(2);
    let t_end = (n - 1) as f64 / fps;
    let finite = curves.iter().flat_map(|c| c.values.iter().copied()).filter(|v| v.is_finite());
    let (mut lo, mut hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if let Some(l) = limit {
        lo = lo.min(l);
        hi = hi.max(l);
    }
    if !lo.is_finite() {
        (lo, hi) = (0.0, 1.0);
    }
    let pad = y_pad(lo, hi);
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_end, (lo - pad)..(hi + pad))?;
    chart.configure_mesh().x_desc("time (s)").y_desc(y_label).max_light_lines(1).light_line_style(RGBColor(240, 240, 240)).draw()?;
    for c in curves {
        // one line per run of finite values
        let mut run: Vec<(f64, f64)> = Vec::new();
        let mut first = true;
        let flush = |run: &mut Vec<(f64, f64)>, first: &mut bool, chart: &mut ChartContext<_, _>| -> Result<(), Box<dyn std::error::Error>> {
            if !run.is_empty() {
                let s = chart.draw_series(LineSeries::new(run.drain(..), c.color.stroke_width(1)))?;
                if std::mem::take(first) {
                    let color = c.color;
                    s.label(c.label.clone()).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2)));
                }
            }
            Ok(())
        };
        for (f, v) in c.values.iter().enumerate() {
            if v.is_finite() {
                run.push((f as f64 / fps, *v));
            } else {
                flush(&mut run, &mut first, &mut chart).map_err(|e| e.to_string())?;
            }
        }
        flush(&mut run, &mut first, &mut chart).map_err(|e| e.to_string())?;
    }
    if let Some(l) = limit {
        chart
            .draw_series(DashedLineSeries::new(vec![(0.0, l), (t_end, l)], 6, 4, RED.stroke_width(1)))?
            .label(format!("limit {l}"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], RED.stroke_width(1)));
    }
    chart.configure_series_labels().background_style(WHITE.mix(0.85)).border_style(BLACK.mix(0.3)).position(SeriesLabelPosition::UpperRight).draw()?;
    Ok(())
}

/// Padding around the y range [lo, hi]: 8 % of it, and at least 5 % of the larger magnitude (or
/// 0.05) so that a constant curve still gets ticks that read differently.
fn y_pad(lo: f64, hi: f64) -> f64 {
    ((hi - lo) * 0.08).max(0.05 * lo.abs().max(hi.abs()).max(1.0))
}

/// Colours of the contact strip's row pairs: the palette without its red, which marks disagreement.
const STRIP_COLORS: [RGBColor; 4] = [PALETTE[0], PALETTE[2], PALETTE[3], PALETTE[4]];

/// Rows of on/off states over frames (e.g. each foot's contact in MuJoCo and in rapier): a
/// filled cell where on; cells where paired rows (0/1, 2/3, …) disagree are marked red below.
pub fn contact_strip(title: &str, fps: f64, rows: &[(String, Vec<bool>)]) -> String {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH_PX, 60 + 28 * rows.len() as u32)).into_drawing_area();
        let _ = draw_strip(&root, title, fps, rows);
        let _ = root.present();
    }
    svg
}

fn draw_strip(root: &DrawingArea<SVGBackend, plotters::coord::Shift>, title: &str, fps: f64, rows: &[(String, Vec<bool>)]) -> Result<(), Box<dyn std::error::Error>> {
    root.fill(&WHITE)?;
    let n = rows.iter().map(|r| r.1.len()).max().unwrap_or(1).max(1);
    let dt = 1.0 / fps;
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(28)
        .y_label_area_size(140)
        .build_cartesian_2d(0.0..(n as f64 * dt), 0.0..rows.len() as f64)?;
    let names: Vec<String> = rows.iter().map(|r| r.0.clone()).collect();
    chart
        .configure_mesh()
        .disable_y_mesh()
        .x_desc("time (s)")
        .y_labels(rows.len() * 2 + 1)
        .y_label_formatter(&|y| {
            let i = (*y - 0.5).round();
            if (*y - 0.5 - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < names.len() { names[names.len() - 1 - i as usize].clone() } else { String::new() }
        })
        .draw()?;
    for (r, (_, on)) in rows.iter().enumerate() {
        let y = (rows.len() - 1 - r) as f64;
        let color = STRIP_COLORS[(r / 2) % STRIP_COLORS.len()];
        chart.draw_series(on.iter().enumerate().filter(|(_, o)| **o).map(|(f, _)| Rectangle::new([(f as f64 * dt, y + 0.15), ((f + 1) as f64 * dt, y + 0.85)], color.filled())))?;
        if r % 2 == 1 {
            let other = &rows[r - 1].1;
            chart.draw_series(on.iter().zip(other).enumerate().filter(|(_, (a, b))| a != b).map(|(f, _)| Rectangle::new([(f as f64 * dt, y), ((f + 1) as f64 * dt, y + 0.12)], RED.filled())))?;
        }
    }
    Ok(())
}

/// A scatter of `points` (grey) with `highlight` drawn over them (blue, joined by a step line
/// when `join` is set: a Pareto front or a best-so-far curve), e.g. every trial of a study.
pub fn scatter_chart(title: &str, x_label: &str, y_label: &str, points: &[(f64, f64)], highlight: &[(f64, f64)], highlight_label: &str, join: bool) -> String {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH_PX, 420)).into_drawing_area();
        let _ = draw_scatter(&root, title, (x_label, y_label), points, highlight, highlight_label, join);
        let _ = root.present();
    }
    svg
}

fn draw_scatter(root: &DrawingArea<SVGBackend, plotters::coord::Shift>, title: &str, labels: (&str, &str), points: &[(f64, f64)], highlight: &[(f64, f64)], highlight_label: &str, join: bool) -> Result<(), Box<dyn std::error::Error>> {
    root.fill(&WHITE)?;
    let all: Vec<(f64, f64)> = points.iter().chain(highlight).copied().filter(|(x, y)| x.is_finite() && y.is_finite()).collect();
    let range = |f: &dyn Fn(&(f64, f64)) -> f64| {
        let (lo, hi) = all.iter().map(f).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
        if lo.is_finite() {
            let pad = ((hi - lo) * 0.08).max(1e-6 * hi.abs().max(1.0));
            (lo - pad)..(hi + pad)
        } else {
            0.0..1.0
        }
    };
    let mut chart = ChartBuilder::on(root).caption(title, ("sans-serif", 16)).margin(8).x_label_area_size(36).y_label_area_size(64).build_cartesian_2d(range(&|p| p.0), range(&|p| p.1))?;
    chart.configure_mesh().x_desc(labels.0).y_desc(labels.1).max_light_lines(1).light_line_style(RGBColor(240, 240, 240)).draw()?;
    let grey = RGBColor(150, 150, 150);
    chart
        .draw_series(points.iter().filter(|(x, y)| x.is_finite() && y.is_finite()).map(|&p| Circle::new(p, 3, grey.filled())))?
        .label("trials")
        .legend(move |(x, y)| Circle::new((x + 8, y), 3, grey.filled()));
    let blue = PALETTE[0];
    if join && highlight.len() > 1 {
        chart.draw_series(LineSeries::new(highlight.iter().copied(), blue.stroke_width(1)))?;
    }
    chart
        .draw_series(highlight.iter().map(|&p| Circle::new(p, 5, blue.filled())))?
        .label(highlight_label)
        .legend(move |(x, y)| Circle::new((x + 8, y), 5, blue.filled()));
    chart.configure_series_labels().background_style(WHITE.mix(0.85)).border_style(BLACK.mix(0.3)).position(SeriesLabelPosition::UpperRight).draw()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_chart_draws_one_path_per_run_of_finite_values_and_the_limit() {
        let v = [1.0, 2.0, f64::NAN, 3.0, 4.0];
        let svg = line_chart("t", "mm", 30.0, &[Curve { label: "left".into(), values: &v, color: PALETTE[0] }], Some(3.5));
        assert!(svg.starts_with("<svg"), "{}", &svg[..60.min(svg.len())]);
        // two polylines in the curve's colour and width for the two runs (the legend's is wider)
        assert_eq!(svg.matches("stroke=\"#1F77B4\" stroke-width=\"1\"").count(), 2, "{svg}");
        assert!(svg.contains("\nlimit 3.5\n") && svg.contains("\nleft\n"));
    }

    #[test]
    fn a_constant_curve_gets_y_ticks_that_read_differently() {
        let v = [1.0; 10];
        let svg = line_chart("p", "p", 30.0, &[Curve { label: "left".into(), values: &v, color: PALETTE[0] }], None);
        let ticks: std::collections::BTreeSet<&str> = svg.split('\n').map(str::trim).filter(|t| t.parse::<f64>().is_ok()).collect();
        // the x axis has its own ticks; the y axis must add at least three distinct values around 1
        let around_one = ticks.iter().filter(|t| (t.parse::<f64>().unwrap() - 1.0).abs() < 0.2).count();
        assert!(around_one >= 3, "{ticks:?}");
    }

    #[test]
    fn a_strip_never_fills_a_contact_cell_in_the_disagreement_red() {
        let rows: Vec<(String, Vec<bool>)> = (0..8).map(|r| (format!("row {r}"), vec![true, true])).collect();
        let svg = contact_strip("contacts", 30.0, &rows);
        assert_eq!(svg.matches("fill=\"#FF0000\"").count(), 0);
        assert_eq!(svg.matches("fill=\"#D62728\"").count(), 0, "a pair's cells drawn in the palette's red");
    }

    #[test]
    fn a_strip_marks_where_the_paired_rows_disagree() {
        let rows = vec![("L mujoco".to_string(), vec![true, true, false, false]), ("L rapier".to_string(), vec![true, false, false, true])];
        let svg = contact_strip("contacts", 30.0, &rows);
        // the background, four filled cells, two disagreements in red
        assert_eq!(svg.matches("<rect").count(), 1 + 4 + 2, "{svg}");
        assert_eq!(svg.matches("fill=\"#FF0000\"").count(), 2);
    }
}
