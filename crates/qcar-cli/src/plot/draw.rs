//! The geometry of `qcar plot`'s panels: axes (linear or logarithmic, with their ticks),
//! curves clipped to the plotting rectangle and drawn with a dash pattern each, markers,
//! and a legend placed where it covers no data.
//!
//! Hand-written because plotters 0.3 neither clips a path to the chart's plotting area
//! (a line to a spike crosses the frame) nor draws dash patterns other than one
//! dash/gap pair (and its legend shows a solid line), nor places a legend by the data.

use plotters::coord::Shift;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// Font sizes in pixels.
const LABEL_FONT: u32 = 14;
const LEGEND_FONT: u32 = 14;
const LEGEND_LINE: i32 = 20;
const SAMPLE_WIDTH: i32 = 32;
/// The gap between the plotting rectangle and an outside legend, and a legend's inset
/// inside it.
const LEGEND_GAP: i32 = 10;

/// One axis, in data units; a logarithmic axis is drawn in log10 of them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Axis {
    pub lo: f64,
    pub hi: f64,
    pub log: bool,
    /// Ticks at multiples of 45 degrees (a phase axis).
    pub degrees: bool,
}

impl Axis {
    pub fn linear(lo: f64, hi: f64) -> Axis {
        Axis {
            lo,
            hi,
            log: false,
            degrees: false,
        }
    }

    pub fn log(lo: f64, hi: f64) -> Axis {
        Axis {
            lo,
            hi,
            log: true,
            degrees: false,
        }
    }

    /// The drawn coordinate of a value: itself, or its log10.
    pub fn t(&self, v: f64) -> f64 {
        if self.log { v.log10() } else { v }
    }

    fn range_t(&self) -> (f64, f64) {
        (self.t(self.lo), self.t(self.hi))
    }

    /// Bold (labelled) and light tick positions, in drawn coordinates.
    pub fn ticks(&self) -> (Vec<f64>, Vec<f64>) {
        let (lo, hi) = self.range_t();
        if self.log {
            log_ticks(lo, hi)
        } else if self.degrees {
            step_ticks(
                lo,
                hi,
                &[15.0, 30.0, 45.0, 90.0, 180.0, 360.0, 720.0, 1440.0],
                9,
            )
        } else {
            let span = hi - lo;
            let scale = 10f64.powf(span.log10().floor() - 1.0);
            let steps: Vec<f64> = [1.0, 2.0, 2.5, 5.0, 10.0, 20.0, 25.0, 50.0, 100.0]
                .iter()
                .map(|m| m * scale)
                .collect();
            step_ticks(lo, hi, &steps, 11)
        }
    }
}

/// A drawn coordinate range with the ticks of an `Axis` (plotters' own key points are
/// neither decades on a log axis drawn in log10 nor multiples of 45 degrees).
#[derive(Clone)]
struct Ticked {
    lo: f64,
    hi: f64,
    bold: Vec<f64>,
    light: Vec<f64>,
}

impl Ranged for Ticked {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        RangedCoordf64::from(self.lo..self.hi).map(value, limit)
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.light.clone()
        } else {
            self.bold.clone()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.lo..self.hi
    }
}

/// Ticks at multiples of the smallest step giving at most `max` labels; light ticks at a
/// fifth (a third for multiples of 45) of it.
fn step_ticks(lo: f64, hi: f64, steps: &[f64], max: usize) -> (Vec<f64>, Vec<f64>) {
    let span = hi - lo;
    let step = steps
        .iter()
        .copied()
        .find(|s| span / s < max as f64)
        .unwrap_or_else(|| {
            steps[steps.len() - 1] * (span / max as f64 / steps[steps.len() - 1]).ceil()
        });
    let at = |step: f64| -> Vec<f64> {
        let first = (lo / step - 1e-9).ceil() as i64;
        let last = (hi / step + 1e-9).floor() as i64;
        (first..=last.max(first - 1))
            .map(|k| k as f64 * step)
            .collect()
    };
    let light_step = if (step / 45.0).fract() == 0.0 {
        step / 3.0
    } else {
        step / 5.0
    };
    (at(step), at(light_step))
}

/// Decades (every second or third when there are many), and 2x, 5x when the axis spans
/// less than two; light ticks at 2..9 times each decade when they are few.
fn log_ticks(lo: f64, hi: f64) -> (Vec<f64>, Vec<f64>) {
    let (first, last) = ((lo - 1e-9).ceil() as i64, (hi + 1e-9).floor() as i64);
    let decades = (last - first + 1).max(0) as usize;
    let every = decades.div_ceil(9).max(1) as i64;
    let mut bold: Vec<f64> = (first..=last)
        .filter(|d| d.rem_euclid(every) == 0)
        .map(|d| d as f64)
        .collect();
    let mut light = Vec::new();
    let inside = |t: f64| t >= lo - 1e-9 && t <= hi + 1e-9;
    for d in (lo.floor() as i64)..=(hi.ceil() as i64) {
        for m in 2..=9 {
            let t = d as f64 + f64::from(m).log10();
            if inside(t) {
                if decades < 2 && (m == 2 || m == 5) {
                    bold.push(t);
                } else if hi - lo <= 8.0 {
                    light.push(t);
                }
            }
        }
    }
    if every > 1 {
        light = (first..=last).map(|d| d as f64).collect();
    }
    bold.sort_by(f64::total_cmp);
    (bold, light)
}

/// The label of a tick at drawn coordinate `t`.
pub fn tick_label(axis: &Axis, t: f64, format: fn(f64) -> String) -> String {
    if axis.log {
        format(10f64.powf(t))
    } else {
        // A tick at k * step: no -0 nor 1e-17 from the multiplication.
        let v = if t.abs() < 1e-12 * (axis.hi - axis.lo).abs() {
            0.0
        } else {
            t
        };
        format(v)
    }
}

/// The parts of `runs` (in data units) inside the axes' rectangle, in drawn coordinates:
/// each segment cut where it leaves the rectangle (Liang-Barsky), so a line to a point
/// off the axes ends on the frame.
pub fn clip_runs(runs: &[Vec<(f64, f64)>], x: &Axis, y: &Axis) -> Vec<Vec<(f64, f64)>> {
    let (x0, x1) = x.range_t();
    let (y0, y1) = y.range_t();
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    for run in runs {
        let points: Vec<(f64, f64)> = run.iter().map(|&(a, b)| (x.t(a), y.t(b))).collect();
        let mut open = false;
        for w in points.windows(2) {
            let Some((a, b)) = clip_segment(w[0], w[1], (x0, x1), (y0, y1)) else {
                open = false;
                continue;
            };
            if !open || out.last().and_then(|r| r.last()) != Some(&a) {
                out.push(vec![a]);
            }
            out.last_mut().expect("just pushed").push(b);
            // The run goes on only where the segment's end is its own (not cut).
            open = b == w[1];
        }
    }
    out
}

/// The part of segment p-q inside [x0, x1] x [y0, y1], if any.
fn clip_segment(
    p: (f64, f64),
    q: (f64, f64),
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (q.0 - p.0, q.1 - p.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (num, den) in [
        (p.0 - x0, -dx),
        (x1 - p.0, dx),
        (p.1 - y0, -dy),
        (y1 - p.1, dy),
    ] {
        if den == 0.0 {
            if num < 0.0 {
                return None;
            }
        } else {
            let r = num / den;
            if den < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    if t0 > t1 {
        return None;
    }
    let at = |t: f64| {
        if t == 0.0 {
            p
        } else if t == 1.0 {
            q
        } else {
            (p.0 + t * dx, p.1 + t * dy)
        }
    };
    Some((at(t0), at(t1)))
}

/// A line's look: its colour and dash pattern (pixels on, off, ...; empty for solid).
#[derive(Clone, Copy, Debug)]
pub struct Style {
    pub colour: RGBColor,
    pub dash: &'static [f64],
}

/// The colours: black first (the paper's look), then the tab10 palette without its grey.
pub const COLOURS: [RGBColor; 10] = [
    RGBColor(0, 0, 0),
    RGBColor(214, 39, 40),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// The dash patterns: solid, dashed, dotted, dash-dot, long dash, dash-dot-dot, short dash.
pub const DASHES: [&[f64]; 7] = [
    &[],
    &[10.0, 5.0],
    &[2.0, 4.0],
    &[12.0, 4.0, 2.0, 4.0],
    &[20.0, 6.0],
    &[12.0, 4.0, 2.0, 4.0, 2.0, 4.0],
    &[5.0, 4.0],
];

/// Curve k's style: colour k mod 10 and dash k mod 7, so the first 10 curves differ in
/// both and the first 70 in the pair.
pub fn style(k: usize) -> Style {
    Style {
        colour: COLOURS[k % COLOURS.len()],
        dash: DASHES[k % DASHES.len()],
    }
}

/// The "on" pieces of a polyline (pixels) under a dash pattern, which starts afresh on
/// each polyline.
pub fn dashes(line: &[(f64, f64)], pattern: &[f64]) -> Vec<Vec<(f64, f64)>> {
    if line.len() < 2 {
        return Vec::new();
    }
    if pattern.is_empty() {
        return vec![line.to_vec()];
    }
    let mut out = Vec::new();
    let (mut k, mut left, mut on) = (0, pattern[0], true);
    let mut piece = vec![line[0]];
    for w in line.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = (b.0 - a.0).hypot(b.1 - a.1);
        let mut pos = 0.0;
        while len - pos > left {
            pos += left;
            let p = (a.0 + (b.0 - a.0) * pos / len, a.1 + (b.1 - a.1) * pos / len);
            if on {
                piece.push(p);
                out.push(std::mem::take(&mut piece));
            } else {
                piece = vec![p];
            }
            on = !on;
            k = (k + 1) % pattern.len();
            left = pattern[k];
        }
        left -= len - pos;
        if on {
            piece.push(b);
        }
    }
    if on && piece.len() >= 2 {
        out.push(piece);
    }
    out
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MarkerKind {
    Cross,
    Circle,
}

pub struct Marker {
    pub at: (f64, f64),
    pub kind: MarkerKind,
    pub colour: RGBColor,
}

pub enum Sample {
    Line(Style),
    Marker(MarkerKind, RGBColor),
}

/// A curve's unbroken runs of points.
pub type Runs = Vec<Vec<(f64, f64)>>;

/// One panel: its axes and what is drawn in them.
pub struct Panel {
    pub x: Axis,
    pub y: Axis,
    pub x_desc: String,
    pub y_desc: String,
    pub x_format: fn(f64) -> String,
    pub y_format: fn(f64) -> String,
    /// Per curve: its style and its runs in data units (unclipped).
    pub lines: Vec<(Style, Runs)>,
    pub markers: Vec<Marker>,
    /// Legend entries; none drawn when empty.
    pub legend: Vec<(String, Sample)>,
}

const MARKER_RADIUS: i32 = 6;

/// The legend's box size and its font size, shrunk when the entries do not fit `height`.
fn legend_size<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(String, Sample)],
    height: i32,
) -> ((i32, i32), u32, i32) {
    let n = entries.len() as i32;
    let line = LEGEND_LINE.min(((height - 10) / n.max(1)).max(10));
    let font = if line < LEGEND_LINE {
        (LEGEND_FONT * line as u32 / LEGEND_LINE as u32).max(8)
    } else {
        LEGEND_FONT
    };
    let style = TextStyle::from(("sans-serif", font).into_font());
    let text_w = entries
        .iter()
        .map(|(label, _)| {
            area.estimate_text_size(label, &style)
                .map_or(0, |s| s.0 as i32)
        })
        .max()
        .unwrap_or(0);
    (
        (8 + SAMPLE_WIDTH + 8 + text_w + 10, n * line + 10),
        font,
        line,
    )
}

/// How much of the drawn data (pixels, relative to the plotting rectangle) lies in
/// `rect` = (x, y, w, h): line points every 2 pixels and markers.
fn covered(
    lines: &[Vec<Vec<(f64, f64)>>],
    markers: &[(i32, i32)],
    (rx, ry, rw, rh): (i32, i32, i32, i32),
) -> usize {
    let inside = |p: (f64, f64), pad: f64| {
        p.0 >= f64::from(rx) - pad
            && p.0 <= f64::from(rx + rw) + pad
            && p.1 >= f64::from(ry) - pad
            && p.1 <= f64::from(ry + rh) + pad
    };
    let mut count = 0;
    for line in lines.iter().flatten() {
        for w in line.windows(2) {
            let (a, b) = (w[0], w[1]);
            let steps = ((b.0 - a.0).hypot(b.1 - a.1) / 2.0).ceil().max(1.0) as usize;
            for s in 0..=steps {
                let t = s as f64 / steps as f64;
                if inside((a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1)), 2.0) {
                    count += 1;
                }
            }
        }
    }
    for &(x, y) in markers {
        if inside((f64::from(x), f64::from(y)), f64::from(MARKER_RADIUS) + 2.0) {
            count += 1;
        }
    }
    count
}

/// Draws `panel` in `area`; the margins are sized to the tick labels and axis
/// descriptions, and the legend goes in the first corner (upper right, upper left, lower
/// right, lower left, top or bottom middle) that covers no data, or outside on the right.
pub fn panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, panel: &Panel) -> DrawResult<DB> {
    let label_style = TextStyle::from(("sans-serif", LABEL_FONT).into_font());
    let size = |text: &str, style: &TextStyle| -> (i32, i32) {
        area.estimate_text_size(text, style)
            .map_or((0, 0), |(w, h)| (w as i32, h as i32))
    };
    let (x_bold, x_light) = panel.x.ticks();
    let (y_bold, y_light) = panel.y.ticks();
    let x_text: Vec<String> = x_bold
        .iter()
        .map(|&t| tick_label(&panel.x, t, panel.x_format))
        .collect();
    let y_text: Vec<String> = y_bold
        .iter()
        .map(|&t| tick_label(&panel.y, t, panel.y_format))
        .collect();
    let x_label_w = x_text
        .iter()
        .map(|t| size(t, &label_style).0)
        .max()
        .unwrap_or(0);
    let y_label_w = y_text
        .iter()
        .map(|t| size(t, &label_style).0)
        .max()
        .unwrap_or(0);
    let text_h = size("0.1|[", &label_style).1.max(LABEL_FONT as i32);
    let (_, area_h) = area.dim_in_pixel();
    // The y description, smaller when longer than the panel is high.
    let mut desc_font = LABEL_FONT;
    while desc_font > 8
        && size(
            &panel.y_desc,
            &TextStyle::from(("sans-serif", desc_font).into_font()),
        )
        .0 > area_h as i32 - 40
    {
        desc_font -= 1;
    }
    // plotters puts tick labels 10 pixels (twice the tick) from the axis, and the
    // description at the far edge of the label area.
    let y_area = y_label_w + 10 + 8 + desc_font as i32 + 4;
    let x_area = 10
        + text_h
        + if panel.x_desc.is_empty() {
            4
        } else {
            6 + text_h + 4
        };
    let right = (x_label_w / 2 + 6).max(16);

    let x_range = panel.x.range_t();
    let y_range = panel.y.range_t();
    let build = |right: i32| {
        ChartBuilder::on(area)
            .margin_top(12)
            .margin_left(8)
            .margin_bottom(6)
            .margin_right(right)
            .x_label_area_size(x_area)
            .y_label_area_size(y_area)
            .build_cartesian_2d(
                Ticked {
                    lo: x_range.0,
                    hi: x_range.1,
                    bold: x_bold.clone(),
                    light: x_light.clone(),
                },
                Ticked {
                    lo: y_range.0,
                    hi: y_range.1,
                    bold: y_bold.clone(),
                    light: y_light.clone(),
                },
            )
    };
    let clipped: Vec<Vec<Vec<(f64, f64)>>> = panel
        .lines
        .iter()
        .map(|(_, runs)| clip_runs(runs, &panel.x, &panel.y))
        .collect();
    let inside_markers: Vec<&Marker> = panel
        .markers
        .iter()
        .filter(|m| {
            let (x, y) = (panel.x.t(m.at.0), panel.y.t(m.at.1));
            (x_range.0..=x_range.1).contains(&x) && (y_range.0..=y_range.1).contains(&y)
        })
        .collect();
    let mut chart = build(right)?;
    // Data in pixels relative to the plotting rectangle.
    let to_pixels = |chart: &ChartContext<DB, _>| {
        let plot: &DrawingArea<DB, _> = chart.plotting_area();
        let (bx, by) = plot.get_base_pixel();
        let pixel = |p: (f64, f64)| {
            let (x, y) = chart.backend_coord(&p);
            (f64::from(x - bx), f64::from(y - by))
        };
        let lines: Vec<Vec<Vec<(f64, f64)>>> = clipped
            .iter()
            .map(|runs| {
                runs.iter()
                    .map(|run| run.iter().map(|&p| pixel(p)).collect())
                    .collect()
            })
            .collect();
        let markers: Vec<(i32, i32)> = inside_markers
            .iter()
            .map(|m| {
                let (x, y) = pixel((panel.x.t(m.at.0), panel.y.t(m.at.1)));
                (x as i32, y as i32)
            })
            .collect();
        (lines, markers, plot.dim_in_pixel())
    };
    let (mut lines, mut markers, mut dim) = to_pixels(&chart);
    // The legend: (x, y) of its box relative to the plotting rectangle.
    let mut legend = None;
    if !panel.legend.is_empty() {
        let ((w, h), font, line) = legend_size(area, &panel.legend, dim.1 as i32);
        let (pw, ph) = (dim.0 as i32, dim.1 as i32);
        let g = LEGEND_GAP;
        let corners = [
            (pw - w - g, g),
            (g, g),
            (pw - w - g, ph - h - g),
            (g, ph - h - g),
            ((pw - w) / 2, g),
            ((pw - w) / 2, ph - h - g),
        ];
        let free = corners
            .iter()
            .copied()
            .filter(|&(x, y)| x >= 0 && y >= 0)
            .find(|&(x, y)| covered(&lines, &markers, (x, y, w, h)) == 0);
        let at = match free {
            Some(at) => at,
            None => {
                // Clear of the last x tick label, half of which is right of the axes.
                let off = g.max(x_label_w / 2 + 6);
                chart = build(right.max(off + w + 6))?;
                (lines, markers, dim) = to_pixels(&chart);
                (dim.0 as i32 + off, 0)
            }
        };
        legend = Some((at, (w, h), font, line));
    }

    let x_format = panel.x_format;
    let y_format = panel.y_format;
    let (x_axis, y_axis) = (panel.x, panel.y);
    let y_desc_style = TextStyle::from(("sans-serif", desc_font).into_font());
    chart
        .configure_mesh()
        .x_desc(panel.x_desc.as_str())
        .y_desc(panel.y_desc.as_str())
        .x_label_formatter(&|t| tick_label(&x_axis, *t, x_format))
        .y_label_formatter(&|t| tick_label(&y_axis, *t, y_format))
        .label_style(label_style.clone())
        .axis_desc_style(y_desc_style)
        .draw()?;
    let plot = chart.plotting_area().strip_coord_spec();
    let (pw, ph) = (dim.0 as i32, dim.1 as i32);
    for ((style, _), runs) in panel.lines.iter().zip(&lines) {
        draw_line(&plot, runs, *style)?;
    }
    for (m, &(x, y)) in inside_markers.iter().zip(&markers) {
        draw_marker(&plot, (x, y), m.kind, m.colour)?;
    }
    // The frame, over the curves' ends.
    plot.draw(&Rectangle::new(
        [(0, 0), (pw - 1, ph - 1)],
        BLACK.stroke_width(1),
    ))?;
    if let Some(((x, y), (w, h), font, line)) = legend {
        // On the panel's area: the plotting area clips what crosses its edge.
        let (px, py) = plot.get_base_pixel();
        let (ax, ay) = area.get_base_pixel();
        let at = (x + px - ax, y + py - ay);
        draw_legend(area, &panel.legend, at, (w, h), font, line)?;
    }
    Ok(())
}

fn draw_line<DB: DrawingBackend>(
    plot: &DrawingArea<DB, Shift>,
    runs: &[Vec<(f64, f64)>],
    style: Style,
) -> DrawResult<DB> {
    let stroke = style.colour.stroke_width(2);
    for run in runs {
        for piece in dashes(run, style.dash) {
            let points: Vec<(i32, i32)> = piece
                .iter()
                .map(|p| (p.0.round() as i32, p.1.round() as i32))
                .collect();
            plot.draw(&PathElement::new(points, stroke))?;
        }
    }
    Ok(())
}

fn draw_marker<DB: DrawingBackend>(
    plot: &DrawingArea<DB, Shift>,
    at: (i32, i32),
    kind: MarkerKind,
    colour: RGBColor,
) -> DrawResult<DB> {
    let stroke = colour.stroke_width(2);
    match kind {
        MarkerKind::Cross => plot.draw(&Cross::new(at, MARKER_RADIUS, stroke)),
        MarkerKind::Circle => plot.draw(&Circle::new(at, MARKER_RADIUS, stroke)),
    }
}

/// The legend box at `at` (relative to the panel's area):
/// each entry's sample drawn as its curve is (colour and dash) or its marker.
fn draw_legend<DB: DrawingBackend>(
    plot: &DrawingArea<DB, Shift>,
    entries: &[(String, Sample)],
    (x, y): (i32, i32),
    (w, h): (i32, i32),
    font: u32,
    line: i32,
) -> DrawResult<DB> {
    plot.draw(&Rectangle::new([(x, y), (x + w, y + h)], WHITE.filled()))?;
    plot.draw(&Rectangle::new(
        [(x, y), (x + w, y + h)],
        BLACK.stroke_width(1),
    ))?;
    let text = TextStyle::from(("sans-serif", font).into_font()).pos(
        plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Left,
            plotters::style::text_anchor::VPos::Center,
        ),
    );
    for (k, (label, sample)) in entries.iter().enumerate() {
        let cy = y + 5 + line * k as i32 + line / 2;
        let x0 = x + 8;
        match sample {
            Sample::Line(style) => {
                let sample = [
                    (f64::from(x0), f64::from(cy)),
                    (f64::from(x0 + SAMPLE_WIDTH), f64::from(cy)),
                ];
                draw_line(plot, &[sample.to_vec()], *style)?;
            }
            Sample::Marker(kind, colour) => {
                draw_marker(plot, (x0 + SAMPLE_WIDTH / 2, cy), *kind, *colour)?;
            }
        }
        plot.draw(&Text::new(
            label.clone(),
            (x0 + SAMPLE_WIDTH + 8, cy),
            text.clone(),
        ))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_segment_leaving_the_rectangle_ends_on_its_edge() {
        let x = Axis::linear(0.0, 10.0);
        let y = Axis::linear(0.0, 1.0);
        // Up to a spike at x = 5 (y = 100) and back down: two pieces, each ending on the
        // top edge where the straight line crosses y = 1.
        let runs = vec![vec![
            (0.0, 0.5),
            (4.0, 0.5),
            (5.0, 100.0),
            (6.0, 0.5),
            (10.0, 0.5),
        ]];
        let clipped = clip_runs(&runs, &x, &y);
        assert_eq!(clipped.len(), 2, "{clipped:?}");
        let t = 0.5 / 99.5;
        assert_eq!(clipped[0][..2], [(0.0, 0.5), (4.0, 0.5)]);
        let top = clipped[0][2];
        assert!((top.0 - (4.0 + t)).abs() < 1e-12 && top.1 == 1.0, "{top:?}");
        let back = clipped[1][0];
        assert!(
            (back.0 - (6.0 - t)).abs() < 1e-12 && back.1 == 1.0,
            "{back:?}"
        );
        assert_eq!(clipped[1][1..], [(6.0, 0.5), (10.0, 0.5)]);
        // A segment wholly outside is not drawn; one crossing the whole box is cut at both.
        let runs = vec![vec![(-5.0, 2.0), (-1.0, 2.0), (11.0, 0.5)]];
        let clipped = clip_runs(&runs, &x, &y);
        assert_eq!(clipped.len(), 1);
        for p in &clipped[0] {
            assert!(
                (0.0..=10.0).contains(&p.0) && (0.0..=1.0).contains(&p.1),
                "{p:?}"
            );
        }
    }

    #[test]
    fn log_axes_clip_in_decades() {
        let x = Axis::log(1.0, 100.0);
        let y = Axis::log(1e-3, 1.0);
        let clipped = clip_runs(&[vec![(0.1, 0.1), (10.0, 0.1), (1000.0, 1e3)]], &x, &y);
        assert_eq!(clipped.len(), 1);
        assert_eq!(clipped[0][0], (0.0, -1.0));
        assert_eq!(clipped[0][1], (1.0, -1.0));
        // From (1, -1) to (3, 3) in decades: leaves at y = 0, x = 1.5.
        let last = clipped[0][2];
        assert!(
            (last.0 - 1.5).abs() < 1e-12 && last.1.abs() < 1e-12,
            "{last:?}"
        );
    }

    #[test]
    fn dashes_follow_the_pattern_along_the_line() {
        let line = [(0.0, 0.0), (30.0, 0.0), (30.0, 30.0)];
        let pieces = dashes(&line, &[10.0, 5.0]);
        let lengths: Vec<f64> = pieces
            .iter()
            .map(|p| {
                p.windows(2)
                    .map(|w| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1))
                    .sum()
            })
            .collect();
        // 60 pixels: on 0-10, 15-25, 30-40 (after the corner), 45-55.
        assert_eq!(lengths.len(), 4, "{pieces:?}");
        for l in &lengths {
            assert!((l - 10.0).abs() < 1e-9, "{lengths:?}");
        }
        assert_eq!(pieces[2], vec![(30.0, 0.0), (30.0, 10.0)]);
        assert_eq!(dashes(&line, &[]), vec![line.to_vec()]);
    }

    #[test]
    fn styles_differ_in_colour_and_dash_and_their_pairs_do_not_repeat() {
        for a in 0..10 {
            for b in 0..a {
                assert_ne!(style(a).colour, style(b).colour, "{a} {b}");
            }
        }
        for a in 0..7 {
            for b in 0..a {
                assert_ne!(style(a).dash, style(b).dash, "{a} {b}");
            }
        }
        for a in 0..70 {
            for b in 0..a {
                let (sa, sb) = (style(a), style(b));
                assert!(sa.colour != sb.colour || sa.dash != sb.dash, "{a} {b}");
            }
        }
    }

    #[test]
    fn linear_ticks_are_evenly_spaced_round_numbers() {
        let (bold, _) = Axis::linear(0.0, 5.0).ticks();
        assert_eq!(
            bold,
            [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0]
        );
        let (bold, _) = Axis::linear(-3.0, 917.0).ticks();
        assert_eq!(
            bold,
            [
                0.0, 100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0, 800.0, 900.0
            ]
        );
        let phase = Axis {
            degrees: true,
            ..Axis::linear(-540.0, 0.0)
        };
        assert_eq!(
            phase.ticks().0,
            [-540.0, -450.0, -360.0, -270.0, -180.0, -90.0, 0.0]
        );
        let (bold, light) = Axis::log(0.01, 100.0).ticks();
        assert_eq!(bold, [-2.0, -1.0, 0.0, 1.0, 2.0]);
        assert_eq!(light.len(), 4 * 8);
        // Less than two decades: 2x and 5x are labelled too.
        let (bold, _) = Axis::log(50.0, 400.0).ticks();
        let values: Vec<f64> = bold.iter().map(|t| 10f64.powf(*t)).collect();
        assert_eq!(values.len(), 3, "{values:?}");
        for (v, e) in values.iter().zip([50.0, 100.0, 200.0]) {
            assert!((v / e - 1.0).abs() < 1e-12, "{values:?}");
        }
    }
}
