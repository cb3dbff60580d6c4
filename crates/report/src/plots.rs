use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::{ReportError, RunData};

mod figures;
use figures::*;

/// The figures every run directory gets, as `<name>.png` and `<name>.svg`.
pub const FIGURES: [&str; 8] = [
    "fig7_position_error",
    "fig8_lambda7",
    "fig9_weights",
    "fig10_edges",
    "fig11_positions",
    "fig12_tracking_error",
    "trajectories_top",
    "lambda_gap",
];

const FONT: &str = "sans-serif";

/// Bitmaps need a font; the project embeds DejaVu Sans rather than depend on the machine.
fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
    });
}

#[derive(Clone)]
struct Series {
    label: String,
    points: Vec<(f64, f64)>,
    color: RGBColor,
    width: u32,
    dashed: bool,
}

fn series(label: impl Into<String>, x: &[f64], y: &[f64], color: RGBColor) -> Series {
    Series {
        label: label.into(),
        points: x
            .iter()
            .zip(y)
            .filter(|(a, b)| a.is_finite() && b.is_finite())
            .map(|(a, b)| (*a, *b))
            .collect(),
        color,
        width: 1,
        dashed: false,
    }
}

fn constant(label: impl Into<String>, x: &[f64], value: f64, color: RGBColor) -> Series {
    let ends = [
        x.first().copied().unwrap_or(0.0),
        x.last().copied().unwrap_or(1.0),
    ];
    Series {
        label: label.into(),
        points: ends.iter().map(|&t| (t, value)).collect(),
        color,
        width: 2,
        dashed: true,
    }
}

fn pick(i: usize) -> RGBColor {
    let c = Palette99::pick(i).to_rgba();
    RGBColor(c.0, c.1, c.2)
}

const BLUE: RGBColor = RGBColor(31, 90, 200);
const GREY: RGBColor = RGBColor(90, 90, 90);

/// One panel: title, axis labels, lines, optional obstacle outlines (top view).
struct Panel {
    title: String,
    x_label: String,
    y_label: String,
    lines: Vec<Series>,
    /// Closed outlines drawn filled in grey (top view obstacles).
    shapes: Vec<Vec<(f64, f64)>>,
    equal_aspect: bool,
    /// Fixed y range (lines outside are clipped), instead of one fitted to the lines.
    y_range: Option<(f64, f64)>,
}

impl Panel {
    fn new(title: impl Into<String>, x_label: &str, y_label: &str, lines: Vec<Series>) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.to_owned(),
            y_label: y_label.to_owned(),
            lines,
            shapes: Vec::new(),
            equal_aspect: false,
            y_range: None,
        }
    }

    fn range(&self) -> ((f64, f64), (f64, f64)) {
        let pts = self
            .lines
            .iter()
            .flat_map(|s| s.points.iter())
            .chain(self.shapes.iter().flatten());
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for &(x, y) in pts {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        if !x0.is_finite() {
            return ((0.0, 1.0), (0.0, 1.0));
        }
        let pad = |a: f64, b: f64| {
            let m = ((b - a) * 0.05).max(1e-6);
            (a - m, b + m)
        };
        let (mut xr, mut yr) = (pad(x0, x1), self.y_range.unwrap_or_else(|| pad(y0, y1)));
        if self.equal_aspect {
            let half = 0.5 * (xr.1 - xr.0).max(yr.1 - yr.0);
            let (cx, cy) = (0.5 * (xr.0 + xr.1), 0.5 * (yr.0 + yr.1));
            xr = (cx - half * 1.6, cx + half * 1.6);
            yr = (cy - half, cy + half);
        }
        (xr, yr)
    }

    fn draw<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        legend: bool,
    ) -> Result<(), String> {
        let (xr, yr) = self.range();
        let mut chart = ChartBuilder::on(area)
            .caption(&self.title, (FONT, 16))
            .margin(8)
            .x_label_area_size(34)
            .y_label_area_size(56)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .label_style((FONT, 12))
            .axis_desc_style((FONT, 13))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(|e| e.to_string())?;
        for shape in &self.shapes {
            chart
                .draw_series(std::iter::once(Polygon::new(
                    shape.clone(),
                    RGBColor(150, 150, 150).mix(0.6).filled(),
                )))
                .map_err(|e| e.to_string())?;
        }
        for s in &self.lines {
            let style = ShapeStyle::from(&s.color).stroke_width(s.width);
            let drawn = if s.dashed {
                chart
                    .draw_series(DashedLineSeries::new(s.points.iter().copied(), 8, 5, style))
                    .map_err(|e| e.to_string())?
            } else {
                chart
                    .draw_series(LineSeries::new(s.points.iter().copied(), style))
                    .map_err(|e| e.to_string())?
            };
            if legend && !s.label.is_empty() {
                let color = s.color;
                drawn.label(&s.label).legend(move |(x, y)| {
                    PathElement::new(
                        vec![(x, y), (x + 18, y)],
                        ShapeStyle::from(&color).stroke_width(2),
                    )
                });
            }
        }
        if legend {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font((FONT, 12))
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(|e| e.to_string())?;
        }
        Ok(())
    }
}

/// A figure: a title and a grid of panels.
struct Figure {
    title: String,
    rows: usize,
    cols: usize,
    panels: Vec<Panel>,
    legend: bool,
    size: (u32, u32),
}

/// A picture saved as `<name>.png` and `<name>.svg`.
trait Drawing {
    fn size(&self) -> (u32, u32);
    fn title(&self) -> &str;
    /// Everything below the title.
    fn draw_body<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String>;

    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<(), String> {
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let area = root
            .titled(self.title(), (FONT, 20))
            .map_err(|e| e.to_string())?;
        self.draw_body(&area)?;
        area.present().map_err(|e| e.to_string())
    }

    fn save(&self, dir: &Path, name: &str) -> Result<(), ReportError> {
        register_font();
        let png = dir.join(format!("{name}.png"));
        let err = |path: &Path| {
            let path = path.to_owned();
            move |reason: String| ReportError::Plot { path, reason }
        };
        self.draw(BitMapBackend::new(&png, self.size()).into_drawing_area())
            .map_err(err(&png))?;
        let svg = dir.join(format!("{name}.svg"));
        self.draw(SVGBackend::new(&svg, self.size()).into_drawing_area())
            .map_err(err(&svg))
    }
}

impl Drawing for Figure {
    fn size(&self) -> (u32, u32) {
        self.size
    }

    fn title(&self) -> &str {
        &self.title
    }

    fn draw_body<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        for (area, panel) in root
            .split_evenly((self.rows, self.cols))
            .iter()
            .zip(&self.panels)
        {
            panel.draw(area, self.legend)?;
        }
        Ok(())
    }
}

/// Up to this many pairs, fig. 9 has a panel per pair; beyond, one heat map.
const MAX_WEIGHT_PANELS: usize = 15;

/// Time bins of the heat map: its cost does not grow with the length of the run.
const HEAT_MAP_BINS: usize = 300;

/// Rows (pairs) against time, each cell coloured by a value in [0, 1].
struct HeatMap {
    title: String,
    /// Bin edges in time, `HEAT_MAP_BINS + 1` at most.
    edges: Vec<f64>,
    /// Per row: its label and its value per bin.
    rows: Vec<(String, Vec<f64>)>,
    size: (u32, u32),
}

impl HeatMap {
    /// `series` sampled at `times`, averaged into bins of equal length.
    fn binned(title: String, times: &[f64], series: Vec<(String, Vec<f64>)>) -> Self {
        let bins = HEAT_MAP_BINS.min(times.len()).max(1);
        let (t0, t1) = match (times.first(), times.last()) {
            (Some(&a), Some(&b)) if b > a => (a, b),
            (Some(&a), _) => (a, a + 1.0),
            _ => (0.0, 1.0),
        };
        let width = (t1 - t0) / bins as f64;
        let bin_of = |t: f64| (((t - t0) / width) as usize).min(bins - 1);
        let mut counts = vec![0usize; bins];
        for &t in times {
            counts[bin_of(t)] += 1;
        }
        let rows = series
            .into_iter()
            .map(|(label, values)| {
                let mut sums = vec![0.0; bins];
                for (&t, &w) in times.iter().zip(&values) {
                    sums[bin_of(t)] += w;
                }
                let means = sums
                    .iter()
                    .zip(&counts)
                    .map(|(s, &c)| if c > 0 { s / c as f64 } else { 0.0 })
                    .collect();
                (label, means)
            })
            .collect::<Vec<_>>();
        let height = (14 * rows.len() as u32).clamp(400, 2400) + 140;
        Self {
            title,
            edges: (0..=bins).map(|k| t0 + width * k as f64).collect(),
            rows,
            size: (1800, height),
        }
    }
}

/// White (0, a lost link) to dark blue (1).
fn weight_color(w: f64) -> RGBColor {
    let w = w.clamp(0.0, 1.0);
    let mix = |white: f64, full: f64| (white + (full - white) * w).round() as u8;
    RGBColor(mix(255.0, 8.0), mix(255.0, 48.0), mix(255.0, 140.0))
}

impl Drawing for HeatMap {
    fn size(&self) -> (u32, u32) {
        self.size
    }

    fn title(&self) -> &str {
        &self.title
    }

    fn draw_body<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (t0, t1) = (self.edges[0], *self.edges.last().expect("one bin at least"));
        let count = self.rows.len().max(1);
        let mut chart = ChartBuilder::on(root)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(64)
            .build_cartesian_2d(t0..t1, 0.0..count as f64)
            .map_err(|e| e.to_string())?;
        let label = |y: &f64| {
            let k = y.floor() as usize;
            match self.rows.get(k) {
                Some((name, _)) if y.fract() == 0.0 => name.clone(),
                _ => String::new(),
            }
        };
        chart
            .configure_mesh()
            .disable_y_mesh()
            .x_desc("time [s]")
            .y_desc("pair u-v")
            .y_labels(count.min(60))
            .y_label_formatter(&label)
            .label_style((FONT, 11))
            .axis_desc_style((FONT, 13))
            .light_line_style(WHITE)
            .draw()
            .map_err(|e| e.to_string())?;
        let cells = self.rows.iter().enumerate().flat_map(|(k, (_, values))| {
            values
                .iter()
                .zip(self.edges.windows(2))
                .filter(|(w, _)| **w > 0.005)
                .map(move |(&w, edge)| {
                    Rectangle::new(
                        [(edge[0], k as f64), (edge[1], k as f64 + 1.0)],
                        weight_color(w).filled(),
                    )
                })
        });
        chart.draw_series(cells).map_err(|e| e.to_string())?;
        Ok(())
    }
}

fn grid(count: usize, cols: usize) -> (usize, usize) {
    (count.div_ceil(cols).max(1), cols.min(count.max(1)))
}

/// Up to this many robots, a per-robot figure has a panel for each.
const MAX_ROBOT_PANELS: usize = 9;

/// Up to this many agents, fig. 8's legend names each estimate.
const MAX_LEGEND_AGENTS: usize = 12;

/// The robots of `candidates` that get their own panel: all of a small team; of a larger
/// one the operated robots, the special agent, then the lowest ids.
fn shown_robots(candidates: &[usize], data: &RunData) -> Vec<usize> {
    if candidates.len() <= MAX_ROBOT_PANELS {
        return candidates.to_vec();
    }
    let s = &data.scenario;
    let mut shown: Vec<usize> = Vec::with_capacity(MAX_ROBOT_PANELS);
    let first = s
        .operators
        .iter()
        .map(|o| o.agent)
        .chain(std::iter::once(s.agents.special))
        .chain(candidates.iter().copied());
    for i in first {
        if shown.len() == MAX_ROBOT_PANELS {
            break;
        }
        if candidates.contains(&i) && !shown.contains(&i) {
            shown.push(i);
        }
    }
    shown.sort_unstable();
    shown
}

/// Draws every figure of [`FIGURES`] into `dir`.
/// What every figure reads: the run's data and the figures of every logged row.
struct Frame<'a> {
    data: &'a RunData,
    n: usize,
    scenario: &'a scenario::Scenario,
    t: Vec<f64>,
    special: usize,
    instants: Vec<(
        crate::data::InstantInputOwned,
        rundir::metrics::InstantFigures,
    )>,
}

/// A column of a table, owned.
fn col(table: &crate::Table, name: &str) -> Result<Vec<f64>, ReportError> {
    table.col(name).map(|c| c.to_vec())
}

/// Draws every figure of [`FIGURES`] into `dir`.
pub fn draw_all(data: &RunData, dir: &Path) -> Result<(), ReportError> {
    let frame = Frame {
        data,
        n: data.n(),
        scenario: &data.scenario,
        t: data.rigidity.time().to_vec(),
        special: data.scenario.agents.special,
        // Every row's figures once, with the recorder's formulas (linear in rows).
        instants: data.instants()?,
    };
    for draw in [
        fig7_position_error,
        fig8_lambda7,
        fig9_weights,
        fig10_edges,
        fig11_positions,
        fig12_tracking_error,
        trajectories_top,
        lambda_gap,
    ] {
        draw(&frame, dir)?;
    }
    Ok(())
}
