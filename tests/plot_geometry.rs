//! `qcar plot`'s geometry, read back from the SVG (and the PNG) the built binary writes:
//! every curve inside its axes' frame, the legend's dash patterns those of the curves and
//! its box clear of data, a linear frequency axis for a linear sweep, the unwrapped phase
//! continuous and equal to the library's response's, an undamped spike that does not set
//! a linear axis, and no text cut at the figure's edge.

mod cli;

use cli::{qcar, stderr};
use std::collections::BTreeMap;
use std::path::PathBuf;

const SDOF: &str = "models/paper/sdof.qcar";
const LEVER: &str = "models/paper/lever_isolator_sdof.qcar";
const QUARTER: &str = "models/paper/quarter_car_2dof.qcar";
const FOUR: &str = "models/paper/quarter_car_4dof.qcar";
const FIVE: &str = "models/paper/antiresonant_5dof.qcar";
const HALF: &str = "models/ride/half_car_delay.qcar";

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("qcar-plot-geometry-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Draws the figure to `name` (SVG) and returns its text.
fn svg(name: &str, args: &[&str]) -> String {
    let path = tmp(name);
    let mut all = vec!["plot"];
    all.extend_from_slice(args);
    all.extend(["-o", path.to_str().unwrap()]);
    let out = qcar(&all);
    assert!(
        out.status.success(),
        "qcar {}: {}",
        all.join(" "),
        stderr(&out)
    );
    std::fs::read_to_string(path).unwrap()
}

fn attr<'a>(element: &'a str, name: &str) -> Option<&'a str> {
    let start = element.find(&format!(" {name}=\""))? + name.len() + 3;
    element[start..].split('"').next()
}

fn num(element: &str, name: &str) -> f64 {
    attr(element, name).unwrap().parse().unwrap()
}

/// The attributes of each `tag` element, after a space (so ` x="` finds the first).
fn elements(svg: &str, tag: &str) -> Vec<String> {
    svg.split(&format!("<{tag} "))
        .skip(1)
        .map(|s| format!(" {}", s.split('>').next().unwrap()))
        .collect()
}

#[derive(Clone, Copy, Debug)]
struct Rect {
    x: f64,
    y: f64,
    w: f64,
    h: f64,
}

impl Rect {
    fn contains(&self, (x, y): (f64, f64)) -> bool {
        // The frame's stroke is drawn on its last pixel row and column.
        x >= self.x && x <= self.x + self.w + 1.0 && y >= self.y && y <= self.y + self.h + 1.0
    }
    fn strictly_contains(&self, (x, y): (f64, f64)) -> bool {
        x > self.x && x < self.x + self.w && y > self.y && y < self.y + self.h
    }
}

/// The axes' frames and the legend's box (a frame-like rectangle on a white one).
fn frames(svg: &str) -> (Vec<Rect>, Option<Rect>) {
    let rect = |e: &str| Rect {
        x: num(e, "x"),
        y: num(e, "y"),
        w: num(e, "width"),
        h: num(e, "height"),
    };
    let rects = elements(svg, "rect");
    let white: Vec<(f64, f64, f64, f64)> = rects
        .iter()
        .filter(|e| attr(e, "fill") == Some("#FFFFFF"))
        .map(|e| (num(e, "x"), num(e, "y"), num(e, "width"), num(e, "height")))
        .collect();
    let (mut axes, mut legend) = (Vec::new(), None);
    for e in rects
        .iter()
        .filter(|e| attr(e, "fill") == Some("none") && attr(e, "stroke") == Some("#000000"))
    {
        let r = rect(e);
        if white.contains(&(r.x, r.y, r.w, r.h)) {
            legend = Some(r);
        } else {
            axes.push(r);
        }
    }
    (axes, legend)
}

/// The curves' (and the legend samples') polylines, 2 pixels wide: (colour, points).
fn lines(svg: &str) -> Vec<(String, Vec<(f64, f64)>)> {
    elements(svg, "polyline")
        .into_iter()
        .filter(|e| attr(e, "stroke-width") == Some("2"))
        .map(|e| {
            let points = attr(&e, "points")
                .unwrap()
                .split_whitespace()
                .map(|p| {
                    let (x, y) = p.split_once(',').unwrap();
                    (x.parse().unwrap(), y.parse().unwrap())
                })
                .collect();
            (attr(&e, "stroke").unwrap().to_string(), points)
        })
        .collect()
}

/// The text elements: (anchor, x, y, font size, rotated, text).
fn texts(svg: &str) -> Vec<(String, f64, f64, f64, bool, String)> {
    svg.split("<text ")
        .skip(1)
        .map(|s| {
            let (head, rest) = s.split_once('>').unwrap();
            let head = format!(" {head}");
            let text = rest.split('<').next().unwrap().trim().to_string();
            (
                attr(&head, "text-anchor").unwrap_or("start").to_string(),
                num(&head, "x"),
                num(&head, "y"),
                num(&head, "font-size"),
                attr(&head, "transform").is_some(),
                text,
            )
        })
        .collect()
}

/// The tick labels under `frame` (x) and left of it (y): (pixel, value).
/// (pixel, value) of each tick.
type Ticks = Vec<(f64, f64)>;

fn ticks(svg: &str, frame: &Rect) -> (Ticks, Ticks) {
    let mut x = Vec::new();
    let mut y = Vec::new();
    for (anchor, px, py, _, rotated, text) in texts(svg) {
        let Ok(value) = text.parse::<f64>() else {
            continue;
        };
        if rotated {
            continue;
        }
        if anchor == "middle" && py > frame.y + frame.h && py < frame.y + frame.h + 30.0 {
            x.push((px, value));
        }
        if anchor == "end" && px < frame.x && py >= frame.y - 1.0 && py <= frame.y + frame.h + 1.0 {
            y.push((py, value));
        }
    }
    (x, y)
}

fn length(points: &[(f64, f64)]) -> f64 {
    points
        .windows(2)
        .map(|w| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1))
        .sum()
}

/// The figures of every kind, with undamped spikes, deep notches, several curves and a
/// linear sweep.
fn every_kind() -> Vec<(&'static str, Vec<String>)> {
    let s = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let fig8 = format!("{FIVE}@fig8");
    let fig11 = format!("{FIVE}@fig11");
    vec![
        ("db", s(&[SDOF, LEVER])),
        ("linear", s(&[SDOF, LEVER, "--scale", "linear"])),
        ("log", s(&[SDOF, LEVER, "--scale", "log"])),
        (
            "linsweep",
            s(&[
                SDOF, LEVER, "--scale", "linear", "--lin", "--from", "0", "--to", "5Hz",
                "--points", "501",
            ]),
        ),
        ("bode", s(&[FOUR, &fig8, "--kind", "bode"])),
        (
            "bodewrap",
            s(&[SDOF, LEVER, "--kind", "bode", "--wrap-phase"]),
        ),
        ("polezero", s(&[SDOF, LEVER, "--kind", "polezero"])),
        (
            "psd",
            s(&[
                HALF, QUARTER, "--kind", "psd", "--road", "B", "--speed", "20m/s",
            ]),
        ),
        ("param", s(&[&fig11, "--param", "beta=1..8:6"])),
        (
            "small",
            s(&[FOUR, &fig8, "--kind", "bode", "--size", "400x300"]),
        ),
        ("many", s(&[&fig11, "--param", "beta=1..8:50"])),
    ]
}

/// Reads a PNG: (width, height, RGB pixels).
fn read_png(path: &std::path::Path) -> (u32, u32, Vec<[u8; 3]>) {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let pixels = buf[..info.buffer_size()]
        .chunks(channels)
        .map(|p| [p[0], p[1], p[2]])
        .collect();
    (info.width, info.height, pixels)
}

#[test]
fn every_curve_is_drawn_inside_its_axes_in_svg_and_png() {
    for (name, args) in every_kind() {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let text = svg(&format!("{name}.svg"), &args);
        let (axes, legend) = frames(&text);
        assert!(!axes.is_empty(), "{name}: no frame");
        let mut drawn = 0;
        for (colour, points) in lines(&text) {
            for &p in &points {
                let inside =
                    axes.iter().any(|f| f.contains(p)) || legend.is_some_and(|l| l.contains(p));
                assert!(
                    inside,
                    "{name}: a {colour} line at {p:?} is outside {axes:?} / {legend:?}"
                );
                drawn += 1;
            }
        }
        for e in elements(&text, "circle") {
            let (x, y, r) = (num(&e, "cx"), num(&e, "cy"), num(&e, "r"));
            let inside = |f: &Rect| f.contains((x - r, y - r)) && f.contains((x + r, y + r));
            assert!(
                axes.iter().any(inside) || legend.as_ref().is_some_and(inside),
                "{name}: a marker at ({x}, {y})"
            );
        }
        let markers = elements(&text, "circle").len();
        if name == "polezero" {
            assert!(markers >= 4, "{name}: {markers} markers");
        } else {
            assert!(drawn > 100, "{name}: {drawn} points");
        }
        // No tick label under the legend (DejaVu Sans digits are 0.64 em wide).
        if let Some(l) = legend {
            for (anchor, x, y, size, rotated, text) in texts(&text) {
                if rotated || text.parse::<f64>().is_err() {
                    continue;
                }
                let w = 0.64 * size * text.len() as f64;
                let (left, right) = match anchor.as_str() {
                    "middle" => (x - w / 2.0, x + w / 2.0),
                    "end" => (x - w, x),
                    _ => (x, x + w),
                };
                let overlaps = right > l.x && left < l.x + l.w && y > l.y && y < l.y + l.h;
                assert!(
                    !overlaps,
                    "{name}: the label {text} at ({x}, {y}) under the legend {l:?}"
                );
            }
        }

        // The PNG, laid out as the SVG: its coloured pixels (the curves' second and
        // third colours, not used by text or grid) are inside the frames or the legend.
        let png = tmp(&format!("{name}.png"));
        let mut all = vec!["plot"];
        all.extend_from_slice(&args);
        all.extend(["-o", png.to_str().unwrap()]);
        assert!(qcar(&all).status.success());
        let (w, h, pixels) = read_png(&png);
        let at = |x: f64, y: f64| pixels[y as usize * w as usize + x as usize];
        for f in &axes {
            assert_eq!(at(f.x, f.y), [0, 0, 0], "{name}: the PNG's frame corner");
        }
        let mut coloured = 0;
        for (k, p) in pixels.iter().enumerate() {
            let red = p[0] > 150 && p[1] < 90 && p[2] < 90;
            let blue = p[0] < 90 && p[1] > 70 && p[1] < 160 && p[2] > 150;
            if red || blue {
                coloured += 1;
                let q = ((k % w as usize) as f64, (k / w as usize) as f64);
                // Anti-aliased ends reach a pixel past the frame's stroke.
                let near = |f: &Rect| {
                    Rect {
                        x: f.x - 1.0,
                        y: f.y - 1.0,
                        w: f.w + 2.0,
                        h: f.h + 2.0,
                    }
                    .contains(q)
                };
                assert!(
                    axes.iter().any(near) || legend.as_ref().is_some_and(near),
                    "{name}: a coloured pixel at {q:?} outside the axes"
                );
            }
        }
        assert!(coloured > 50, "{name}: {coloured} coloured pixels");
        // No text cut at the figure's edge: its outermost rows and columns are white.
        for x in 0..w {
            for y in [0, 1, h - 2, h - 1] {
                assert_eq!(
                    at(f64::from(x), f64::from(y)),
                    [255, 255, 255],
                    "{name}: ink at ({x}, {y})"
                );
            }
        }
        for y in 0..h {
            for x in [0, 1, w - 2, w - 1] {
                assert_eq!(
                    at(f64::from(x), f64::from(y)),
                    [255, 255, 255],
                    "{name}: ink at ({x}, {y})"
                );
            }
        }
    }
}

type Polyline = Vec<(f64, f64)>;

/// The dash pattern of a colour's polylines: the lengths of the pieces, rounded.
fn pieces(points: &[&Vec<(f64, f64)>]) -> Vec<i64> {
    points.iter().map(|p| length(p).round() as i64).collect()
}

#[test]
fn each_curve_has_its_colour_and_dash_and_the_legend_shows_both_clear_of_the_data() {
    for (name, args) in every_kind() {
        // (50 curves share colours and dashes: distinct in the pair, checked in draw.rs.)
        if name == "polezero" || name == "many" {
            continue;
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let text = svg(&format!("dash-{name}.svg"), &args);
        let (axes, legend) = frames(&text);
        let legend = legend.unwrap_or_else(|| panic!("{name}: no legend"));
        // Per colour: the legend sample's pieces and the curve's.
        let mut by_colour: BTreeMap<String, (Vec<Polyline>, Vec<Polyline>)> = BTreeMap::new();
        for (colour, points) in lines(&text) {
            let entry = by_colour.entry(colour).or_default();
            if points.iter().all(|p| legend.strictly_contains(*p)) {
                entry.0.push(points);
            } else {
                // Data: none of it under the legend's box.
                for p in &points {
                    assert!(
                        !legend.strictly_contains(*p),
                        "{name}: data at {p:?} under the legend {legend:?}"
                    );
                }
                entry.1.push(points);
            }
        }
        let mut patterns = Vec::new();
        for (colour, (sample, curve)) in &by_colour {
            assert!(!sample.is_empty(), "{name}: {colour} has no legend sample");
            assert!(
                !curve.is_empty(),
                "{name}: {colour} has a legend sample but no curve"
            );
            let sample_ref: Vec<&Vec<(f64, f64)>> = sample.iter().collect();
            let in_legend = pieces(&sample_ref);
            // The sample is one straight line of dashes on one row.
            assert!(sample.iter().flatten().all(|p| p.1 == sample[0][0].1));
            let curve_ref: Vec<&Vec<(f64, f64)>> = curve.iter().collect();
            let drawn = pieces(&curve_ref);
            if in_legend.len() == 1 {
                // Solid: a long piece in the legend, few long lines in the axes.
                assert!(in_legend[0] >= 30, "{name} {colour}: {in_legend:?}");
                assert!(drawn.len() < 40, "{name} {colour}: {} pieces", drawn.len());
            } else {
                // Dashed: the sample's whole dashes (not the last, cut by its end) are
                // the lengths most drawn on the curve.
                let mut counts: BTreeMap<i64, usize> = BTreeMap::new();
                for d in &drawn {
                    *counts.entry(*d).or_default() += 1;
                }
                for dash in &in_legend[..in_legend.len() - 1] {
                    let near: usize = (dash - 1..=dash + 1)
                        .map(|d| counts.get(&d).copied().unwrap_or(0))
                        .sum();
                    assert!(
                        near * 5 >= drawn.len() / in_legend.len().max(1),
                        "{name} {colour}: dash {dash} of the legend drawn {near} times of {}",
                        drawn.len()
                    );
                }
            }
            patterns.push(in_legend);
        }
        // Every curve's dash differs from the others' (up to 7 curves here).
        for (a, pa) in patterns.iter().enumerate() {
            for pb in &patterns[..a] {
                assert_ne!(pa, pb, "{name}: two curves with one dash");
            }
        }
        assert!(by_colour.len() >= 2, "{name}");
        let _ = axes;
    }
}

#[test]
fn a_linear_sweep_draws_a_linear_frequency_axis() {
    let text = svg(
        "lin.svg",
        &[
            SDOF, "--lin", "--from", "0", "--to", "5Hz", "--points", "501", "--scale", "linear",
        ],
    );
    let (axes, _) = frames(&text);
    let (x, _) = ticks(&text, &axes[0]);
    assert!(x.len() >= 5, "{x:?}");
    // Evenly spaced in value and in pixels (whole pixels: within one).
    let dv = x[1].1 - x[0].1;
    let dp = x[1].0 - x[0].0;
    for w in x.windows(2) {
        assert!((w[1].1 - w[0].1 - dv).abs() < 1e-9 * dv.abs(), "{x:?}");
        assert!((w[1].0 - w[0].0 - dp).abs() <= 1.0, "{x:?}");
    }
    assert_eq!(x[0].1, 0.0, "the axis starts at the sweep's 0 Hz: {x:?}");
    // The undamped resonance at 1 Hz is drawn at 1 Hz of that axis: the curve's highest
    // point (it reaches the frame's top) is at the tick scale's 1 Hz.
    let curve = &lines(&text)[0].1;
    let top = curve.iter().min_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
    let f = x[0].1 + (top.0 - x[0].0) / dp * dv;
    assert!((f - 1.0).abs() < 0.05, "peak drawn at {f} Hz");

    // A log sweep: decades, evenly spaced in pixels.
    let text = svg("log.svg", &[SDOF]);
    let (axes, _) = frames(&text);
    let (x, _) = ticks(&text, &axes[0]);
    let values: Vec<f64> = x.iter().map(|t| t.1).collect();
    assert_eq!(values, [0.01, 0.1, 1.0, 10.0, 100.0]);
    for w in x.windows(3) {
        assert!(
            ((w[2].0 - w[1].0) - (w[1].0 - w[0].0)).abs() <= 1.0,
            "{x:?}"
        );
    }
}

/// The phase the test computes: each step's principal angle difference added up.
fn unwrapped(values: &[qcar::c64]) -> Vec<f64> {
    let mut out = vec![values[0].arg().to_degrees()];
    for w in values.windows(2) {
        let step = (w[1] / w[0]).arg().to_degrees();
        out.push(out.last().unwrap() + step);
    }
    out
}

#[test]
fn the_phase_is_unwrapped_continuous_and_the_libraries_unless_wrapped() {
    let text = svg("phase.svg", &[QUARTER, "--kind", "bode"]);
    let (axes, _) = frames(&text);
    assert_eq!(axes.len(), 2);
    let phase_frame = axes.iter().max_by(|a, b| a.y.total_cmp(&b.y)).unwrap();
    let (x, y) = ticks(&text, phase_frame);
    assert!(text.contains("phase [deg, unwrapped]"));
    // Pixel -> degrees and pixel -> log10 Hz from the ticks.
    // From the outermost ticks: whole pixels, so the scale is good to a fraction of one.
    let (y0, y1) = (y[0], *y.last().unwrap());
    let deg = |py: f64| y0.1 + (py - y0.0) * (y1.1 - y0.1) / (y1.0 - y0.0);
    let (x0, x1) = (x[0], *x.last().unwrap());
    let hz = |px: f64| {
        10f64.powf(x0.1.log10() + (px - x0.0) * (x1.1.log10() - x0.1.log10()) / (x1.0 - x0.0))
    };
    let curve: Vec<(f64, f64)> = lines(&text)
        .into_iter()
        .filter(|(_, p)| p.iter().all(|q| phase_frame.contains(*q)))
        .flat_map(|(_, p)| p)
        .collect();
    assert!(curve.len() > 200);
    for w in curve.windows(2) {
        assert!(
            (deg(w[1].1) - deg(w[0].1)).abs() < 20.0,
            "a jump at {:?}",
            w
        );
    }
    let source = std::fs::read_to_string(cli::root().join(QUARTER)).unwrap();
    let model = qcar::compile_str(&source, &qcar::CompileOptions::default()).unwrap();
    let f = model.sweep.frequencies_hz();
    let values = &qcar::frequency_response(&model, &f).unwrap().responses[0].values;
    let expected = unwrapped(values);
    // 90 - 360 degrees at high frequency: (c s + k) kt over a quartic.
    assert!(
        (expected.last().unwrap() + 270.0).abs() < 5.0,
        "{:?}",
        expected.last()
    );
    let per_pixel = (y1.1 - y0.1).abs() / (y1.0 - y0.0).abs();
    for &(px, py) in curve.iter().step_by(25) {
        let f_drawn = hz(px);
        let k = f
            .iter()
            .enumerate()
            .min_by(|a, b| {
                (a.1.ln() - f_drawn.ln())
                    .abs()
                    .total_cmp(&(b.1.ln() - f_drawn.ln()).abs())
            })
            .unwrap()
            .0;
        // Within 3 pixels (the vertex's and the ticks' rounding), and a grid step of slope.
        let slope = (expected[(k + 1).min(f.len() - 1)] - expected[k.saturating_sub(1)]).abs();
        assert!(
            (deg(py) - expected[k]).abs() <= 3.0 * per_pixel + slope,
            "{f_drawn} Hz: drawn {} deg, expected {}",
            deg(py),
            expected[k]
        );
    }

    // Wrapped: every point in [-180, 180], ticks at the ends, no line across the panel.
    let text = svg("wrapped.svg", &[QUARTER, "--kind", "bode", "--wrap-phase"]);
    let (axes, _) = frames(&text);
    let phase_frame = axes.iter().max_by(|a, b| a.y.total_cmp(&b.y)).unwrap();
    let (_, y) = ticks(&text, phase_frame);
    let values: Vec<f64> = y.iter().map(|t| t.1).collect();
    assert!(
        values.contains(&180.0) && values.contains(&-180.0),
        "{values:?}"
    );
    let deg = |py: f64| y[0].1 + (py - y[0].0) * (y[1].1 - y[0].1) / (y[1].0 - y[0].0);
    let mut pieces = 0;
    for (_, p) in lines(&text)
        .into_iter()
        .filter(|(_, p)| p.iter().all(|q| phase_frame.contains(*q)))
    {
        pieces += 1;
        for w in p.windows(2) {
            assert!(
                (deg(w[1].1) - deg(w[0].1)).abs() < 90.0,
                "a line across the panel at {w:?}"
            );
        }
    }
    assert!(
        pieces >= 2,
        "the wrapped phase is broken where it wraps: {pieces}"
    );
}

#[test]
fn an_undamped_spike_does_not_set_a_linear_axis_but_a_damped_peak_does() {
    let source = std::fs::read_to_string(cli::root().join(SDOF)).unwrap();
    let model = qcar::compile_str(&source, &qcar::CompileOptions::default()).unwrap();
    let f = model.sweep.frequencies_hz();
    let sampled_max = qcar::frequency_response(&model, &f).unwrap().responses[0]
        .values
        .iter()
        .map(|v| v.norm())
        .fold(0.0, f64::max);
    // 1/|1 - r^2| on the grid: the nearest point to r = 1 is a grid step away.
    assert!(sampled_max > 150.0, "{sampled_max}");
    let text = svg("spike.svg", &[SDOF, "--scale", "linear"]);
    let (axes, _) = frames(&text);
    let (_, y) = ticks(&text, &axes[0]);
    let top = y.iter().map(|t| t.1).fold(f64::NEG_INFINITY, f64::max);
    assert!(
        top < sampled_max / 2.0,
        "axis to {top}, spike {sampled_max}"
    );
    // The far field (|T| = 1 at low frequency) is visibly above the axis: more than
    // 1/200 of the height.
    assert!(top < 200.0, "{top}");

    // The damped quarter car's resonances are whole inside the axes: its highest point
    // is below the frame's top.
    let text = svg("damped.svg", &[QUARTER, "--scale", "linear"]);
    let (axes, _) = frames(&text);
    let curve = &lines(&text)[0].1;
    let highest = curve.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
    assert!(
        highest > axes[0].y + 5.0,
        "peak at {highest}, frame at {}",
        axes[0].y
    );
}

/// On a sparse linear grid the line to a point above the axis leaves it where the
/// straight segment between the two grid points crosses the frame, not at the outside
/// point's frequency (as clamping the point onto the frame would draw it).
#[test]
fn a_line_leaves_the_axes_where_its_segment_crosses_the_frame() {
    // sdof: T = 1/(1 - f^2) (f0 = 1 Hz) at 0.1, 0.3, ..., 2.9 Hz.
    let text = svg(
        "sparse.svg",
        &[
            SDOF, "--scale", "linear", "--lin", "--from", "0.1", "--to", "2.9Hz", "--points", "15",
        ],
    );
    let (axes, _) = frames(&text);
    let frame = axes[0];
    let (x, y) = ticks(&text, &frame);
    let (x0, x1) = (x[0], *x.last().unwrap());
    let (y0, y1) = (y[0], *y.last().unwrap());
    let hz = |px: f64| x0.1 + (px - x0.0) * (x1.1 - x0.1) / (x1.0 - x0.0);
    let value = |py: f64| y0.1 + (py - y0.0) * (y1.1 - y0.1) / (y1.0 - y0.0);
    let t = |f: f64| 1.0 / (1.0 - f * f).abs();
    let top = value(frame.y);
    // The spike (5.3 at 0.9 Hz, 4.8 at 1.1 Hz, the grid points next to it left out)
    // sets no axis: the top is the 1.3 Hz value's, 1.45, and 5 %.
    assert!((top / (t(1.3) * 1.05) - 1.0).abs() < 0.02, "top {top}");
    let exit = 0.5 + 0.2 * (top - t(0.5)) / (t(0.7) - t(0.5));
    let entry = 1.1 + 0.2 * (t(1.1) - top) / (t(1.1) - t(1.3));
    let curve: Vec<Vec<(f64, f64)>> = lines(&text)
        .into_iter()
        .filter(|(_, p)| p.iter().all(|q| frame.contains(*q)))
        .map(|(_, p)| p)
        .collect();
    let on_top: Vec<f64> = curve
        .iter()
        .flatten()
        .filter(|p| (p.1 - frame.y).abs() <= 1.0)
        .map(|p| hz(p.0))
        .collect();
    let pixel_hz = (x1.1 - x0.1) / (x1.0 - x0.0);
    assert_eq!(on_top.len(), 2, "{on_top:?}");
    assert!(
        (on_top[0] - exit).abs() < 1.5 * pixel_hz,
        "left at {} Hz, expected {exit}",
        on_top[0]
    );
    assert!(
        (on_top[1] - entry).abs() < 1.5 * pixel_hz,
        "back at {} Hz, expected {entry}",
        on_top[1]
    );
    // Nothing runs along the frame.
    for w in curve.iter().flat_map(|p| p.windows(2)) {
        let along = (w[0].1 - frame.y).abs() <= 1.0 && (w[1].1 - frame.y).abs() <= 1.0;
        assert!(
            !along || (w[1].0 - w[0].0).abs() <= 2.0,
            "along the frame: {w:?}"
        );
    }
}
