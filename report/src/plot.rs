//! The one plotting helper over plotters: line series and step histograms drawn to SVG
//! strings, one chart or a titled column of them. The run report and the comparison
//! examples (`report/examples/`) draw with it.

use plotters::coord::Shift;
use plotters::prelude::*;
pub use plotters::style::colors::BLACK;
pub use plotters::style::RGBColor;
use thiserror::Error;

/// Line colours, in order: blue, red, green, purple.
pub const PALETTE: [RGBColor; 4] =
    [RGBColor(31, 119, 180), RGBColor(214, 39, 40), RGBColor(44, 160, 44), RGBColor(148, 103, 189)];
/// cyclictest's line in the report's wake-up latency plot.
pub const ORANGE: RGBColor = RGBColor(255, 127, 14);

/// A plot could not be drawn.
#[derive(Debug, Error)]
#[error("plot {plot}: {reason}")]
pub struct PlotError {
    /// Which plot.
    pub plot: String,
    /// Why.
    pub reason: String,
}

/// One line of a chart.
#[derive(Clone, Debug, PartialEq)]
pub struct Line {
    /// Its legend entry.
    pub label: String,
    /// Its colour.
    pub color: RGBColor,
    /// `(x, y)`, in drawing order.
    pub points: Vec<(f64, f64)>,
}

/// The y axis of a chart.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum YAxis {
    /// Linear from the first value to the second.
    Linear(f64, f64),
    /// Logarithmic from the first value (> 0) to the second, ticks labelled as integers.
    Log(f64, f64),
}

/// Where the legend goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Legend {
    /// Top left.
    UpperLeft,
    /// Top right.
    UpperRight,
}

/// One chart: a caption, axes and lines.
#[derive(Clone, Debug, PartialEq)]
pub struct Chart {
    /// Drawn above the chart.
    pub caption: String,
    /// The x axis' description.
    pub x_desc: String,
    /// The y axis' description.
    pub y_desc: String,
    /// The x range.
    pub x: (f64, f64),
    /// The y axis and its range.
    pub y: YAxis,
    /// The lines, drawn in order.
    pub lines: Vec<Line>,
    /// Where the legend goes.
    pub legend: Legend,
}

/// How charts look.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Style {
    /// Caption font size.
    pub caption_size: u32,
    /// Margin around each chart, px.
    pub margin: u32,
    /// Height of the x labels' area, px.
    pub x_label_area: u32,
    /// Width of the y labels' area, px.
    pub y_label_area: u32,
    /// Stroke width of the lines, px.
    pub line_width: u32,
    /// Length of a legend's line sample, px.
    pub legend_line: i32,
    /// Opacity of the legend's border.
    pub legend_border: f64,
    /// Draw the mesh's light (minor) lines.
    pub light_lines: bool,
}

impl Style {
    /// The run report's plots: one chart of 900 × 340 px, 2 px lines.
    pub const REPORT: Style = Style {
        caption_size: 18,
        margin: 12,
        x_label_area: 40,
        y_label_area: 60,
        line_width: 2,
        legend_line: 20,
        legend_border: 1.0,
        light_lines: true,
    };
    /// The figures of the comparison examples: columns of charts, 1 px lines, no minor lines.
    pub const FIGURE: Style = Style {
        caption_size: 16,
        margin: 8,
        x_label_area: 32,
        y_label_area: 64,
        line_width: 1,
        legend_line: 18,
        legend_border: 0.4,
        light_lines: false,
    };
}

/// The smallest and largest x and y of `lines`' points: `((x0, x1), (y0, y1))`; for no
/// points, `((f64::MAX, f64::MIN), (f64::MAX, f64::MIN))`.
pub fn extent(lines: &[Line]) -> ((f64, f64), (f64, f64)) {
    let (mut x, mut y) = ((f64::MAX, f64::MIN), (f64::MAX, f64::MIN));
    for &(px, py) in lines.iter().flat_map(|l| l.points.iter()) {
        x = (x.0.min(px), x.1.max(px));
        y = (y.0.min(py), y.1.max(py));
    }
    (x, y)
}

/// Draw `charts` as one SVG of `size` px: a lone chart without a title fills it, else the
/// charts share it in a column under `title`.
pub fn svg(size: (u32, u32), title: Option<&str>, style: &Style, charts: &[Chart]) -> Result<String, PlotError> {
    let name = title.or(charts.first().map(|c| c.caption.as_str())).unwrap_or("").to_string();
    let err = |reason: String| PlotError { plot: name.clone(), reason };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        match (title, charts) {
            (None, [chart]) => draw(&root, style, chart).map_err(err)?,
            _ => {
                let area = match title {
                    Some(t) => root.titled(t, ("sans-serif", 20)).map_err(|e| err(e.to_string()))?,
                    None => root.clone(),
                };
                for (area, chart) in area.split_evenly((charts.len().max(1), 1)).iter().zip(charts) {
                    draw(area, style, chart).map_err(err)?;
                }
            }
        }
        root.present().map_err(|e| err(e.to_string()))?;
    }
    Ok(svg)
}

fn draw<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, style: &Style, c: &Chart) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let mut builder = ChartBuilder::on(area);
    builder
        .caption(&c.caption, ("sans-serif", style.caption_size))
        .margin(style.margin)
        .x_label_area_size(style.x_label_area)
        .y_label_area_size(style.y_label_area);
    match c.y {
        YAxis::Linear(y0, y1) => {
            let mut chart = builder.build_cartesian_2d(c.x.0..c.x.1, y0..y1).map_err(e)?;
            let mut mesh = chart.configure_mesh();
            mesh.x_desc(&c.x_desc).y_desc(&c.y_desc);
            if !style.light_lines {
                mesh.light_line_style(WHITE.mix(0.0));
            }
            mesh.draw().map_err(e)?;
            lines(&mut chart, style, c).map_err(e)
        }
        YAxis::Log(y0, y1) => {
            let mut chart = builder.build_cartesian_2d(c.x.0..c.x.1, (y0..y1).log_scale()).map_err(e)?;
            let mut mesh = chart.configure_mesh();
            mesh.x_desc(&c.x_desc).y_desc(&c.y_desc).y_label_formatter(&|v| format!("{v:.0}"));
            if !style.light_lines {
                mesh.light_line_style(WHITE.mix(0.0));
            }
            mesh.draw().map_err(e)?;
            lines(&mut chart, style, c).map_err(e)
        }
    }
}

/// The lines of `c` and their legend.
fn lines<'a, DB, CT>(
    chart: &mut ChartContext<'a, DB, CT>,
    style: &Style,
    c: &Chart,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>>
where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate<From = (f64, f64)>,
{
    let (width, sample) = (style.line_width, style.legend_line);
    for line in &c.lines {
        let color = line.color;
        chart
            .draw_series(LineSeries::new(line.points.iter().copied(), color.stroke_width(width)))?
            .label(line.label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + sample, y)], color.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(match c.legend {
            Legend::UpperLeft => SeriesLabelPosition::UpperLeft,
            Legend::UpperRight => SeriesLabelPosition::UpperRight,
        })
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(style.legend_border))
        .draw()
}

// ---- step histograms -------------------------------------------------------------------

/// Bins of a histogram chart, at most (about 400 are aimed at).
const MAX_BINS: u64 = 2000;

/// One line of a histogram chart: `(value_ns, count)` buckets, increasing.
#[derive(Clone, Debug)]
pub struct HistLine<'a> {
    /// Its legend entry.
    pub label: String,
    /// Its colour.
    pub color: RGBColor,
    /// `(value_ns, count)`.
    pub buckets: &'a [(u64, u64)],
}

/// A cyclictest-style histogram chart of ns buckets: µs on x in bins of a round width (at
/// least `floor_bin_us`, about 400 bins), counts on a log y axis, each line a step outline.
pub fn histogram_chart(title: &str, x_desc: &str, lines: &[HistLine], floor_bin_us: f64) -> Chart {
    let max_ns = lines.iter().filter_map(|l| l.buckets.iter().rev().find(|b| b.1 > 0)).map(|b| b.0).max().unwrap_or(1);
    let width_us = nice_bin_width_us(max_ns as f64 / 1e3, 400.0, floor_bin_us);
    let width_ns = ((width_us * 1e3).round() as u64).max(1);
    // Bounded whatever the values, so a corrupt bucket cannot ask for a huge allocation.
    let bins = (max_ns / width_ns).saturating_add(1).min(MAX_BINS) as usize;
    let binned: Vec<Vec<u64>> = lines.iter().map(|l| rebin(l.buckets.iter().copied(), width_ns, bins)).collect();
    let top = binned.iter().flatten().copied().max().unwrap_or(1).max(1) as f64;
    let base = 0.8;
    Chart {
        caption: format!("{title} (bins of {width_us} µs)"),
        x_desc: x_desc.to_string(),
        y_desc: "count".to_string(),
        x: (0.0, bins as f64 * width_us),
        y: YAxis::Log(base, top * 2.0),
        lines: lines
            .iter()
            .zip(&binned)
            .map(|(l, counts)| Line {
                label: l.label.clone(),
                color: l.color,
                points: step_points(counts, width_us, base),
            })
            .collect(),
        legend: Legend::UpperRight,
    }
}

/// The smallest of 1, 2, 5 × 10^k µs that is at least `span/bins` and `floor`.
fn nice_bin_width_us(span_us: f64, bins: f64, floor_us: f64) -> f64 {
    let want = (span_us / bins).max(floor_us);
    (-3..=17)
        .flat_map(|k| [1.0, 2.0, 5.0].map(|m| m * 10f64.powi(k)))
        .find(|&w| w >= want * (1.0 - 1e-9))
        .unwrap_or(1e17)
}

/// Counts per bin of `width_ns`, from (value_ns, count) pairs.
fn rebin(values_ns: impl Iterator<Item = (u64, u64)>, width_ns: u64, bins: usize) -> Vec<u64> {
    let mut out = vec![0u64; bins];
    for (v, c) in values_ns {
        let k = ((v / width_ns) as usize).min(bins - 1);
        out[k] = out[k].saturating_add(c);
    }
    out
}

/// A histogram's outline as a step line; empty bins drop to `base` (log axes have no 0).
fn step_points(counts: &[u64], width_us: f64, base: f64) -> Vec<(f64, f64)> {
    let mut pts = vec![(0.0, base)];
    for (k, &c) in counts.iter().enumerate() {
        let y = if c == 0 { base } else { c as f64 };
        pts.push((k as f64 * width_us, y));
        pts.push(((k + 1) as f64 * width_us, y));
    }
    pts.push((counts.len() as f64 * width_us, base));
    pts
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bin_widths_are_round_numbers() {
        assert_eq!(nice_bin_width_us(100.0, 400.0, 1.0), 1.0);
        assert_eq!(nice_bin_width_us(100.0, 400.0, 0.0), 0.5);
        assert_eq!(nice_bin_width_us(2100.0, 400.0, 1.0), 10.0);
        assert!((nice_bin_width_us(3.0, 400.0, 0.0) - 0.01).abs() < 1e-12);
    }

    #[test]
    fn rebinning_sums_counts_per_bin() {
        // 1 µs bins: 999 ns -> bin 0, 1000 and 1999 -> bin 1, 5000 -> bin 5.
        assert_eq!(rebin([(999, 1), (1000, 2), (1999, 3), (5000, 4)].into_iter(), 1000, 6), vec![1, 5, 0, 0, 0, 4]);
    }
}
