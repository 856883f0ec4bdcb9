//! `qcar plot`: figures with plotters, as SVG or PNG. Transmissibility (|T| against a
//! log-frequency axis), Bode (magnitude and phase) and the pole-zero map, one curve or
//! marker set per model, with a legend; the response PSD on a random road (log-log), one
//! curve per model and output. Text uses DejaVu Sans, compiled in, so a PNG renders the
//! same on a machine without fonts.

use crate::frf::{check_outputs, pick_channel, sweep_from_args};
use crate::load::{Project, Setting};
use crate::ride::{RoadCase, output_unit, speed_setting};
use crate::{ChannelArgs, Failure, PlotArgs, PlotKind, Scale, SweepArgs};
use plotters::coord::Shift;
use plotters::prelude::*;
use qcar::analysis::iso2631::Weighting;
use qcar::analysis::ride::{RideError, RidePsd, Road};
use qcar::analysis::{poles, zeros};
use qcar::c64;
use std::f64::consts::TAU;
use std::path::Path;

/// One model's part of a figure.
pub struct Curve {
    pub label: String,
    pub frequency_hz: Vec<f64>,
    pub values: Vec<c64>,
    /// Poles and zeros, in Hz (`s / 2 pi`), for the pole-zero map.
    pub poles_hz: Vec<c64>,
    pub zeros_hz: Vec<c64>,
    /// `--kind psd`: the PSD at each frequency, in `unit`; NaN where the network is
    /// singular (not drawn, nor are zeros on the log axis).
    pub psd: Vec<f64>,
    /// `--kind psd`: the PSD's unit, e.g. `(m/s^2)^2/Hz`.
    pub unit: String,
}

pub struct Figure {
    pub title: String,
    pub kind: PlotKind,
    pub scale: Scale,
    pub y_label: String,
    pub curves: Vec<Curve>,
    pub size: (u32, u32),
}

/// Values of `--param` a plot draws at most: each curve is kept until the figure is
/// drawn, and more than a few dozen are not told apart anyway.
pub const MAX_CURVES_PER_MODEL: usize = 50;

pub fn run(args: &PlotArgs) -> Result<(), Failure> {
    let size = parse_size(&args.size)?;
    let road = road_of(args)?;
    if road.is_none() && args.output.len() > 1 {
        return Err(Failure::Usage(format!(
            "--output {}: this kind draws one channel; several outputs are for --kind psd",
            args.output.join(" --output ")
        )));
    }
    let channel = ChannelArgs {
        output: args.output.first().cloned(),
        input: args.input.clone(),
    };
    let set = Setting::parse_all("--set", &args.set)?;
    let study = match &args.param {
        Some(param) => Some(crate::study::parse_values(param)?),
        None => None,
    };
    if let Some(study) = &study
        && study.values.len() > MAX_CURVES_PER_MODEL
    {
        return Err(Failure::Usage(format!(
            "--param {}: {} values; a plot draws at most {MAX_CURVES_PER_MODEL} curves per model (give fewer values, or run `qcar sweep` for a table of many)",
            study.arg,
            study.values.len()
        )));
    }
    if road.is_some()
        && let Some(study) = &study
        && study.name == "speed"
    {
        return Err(Failure::Usage(
            "--param speed: --kind psd takes the speed from --speed; vary another param".into(),
        ));
    }
    // Every model is read and every value checked before any curve is computed, so a
    // value an override refuses is a usage error at its flag before any work.
    let mut loaded = Vec::with_capacity(args.models.len());
    let mut inputs = Vec::new();
    for model_ref in &args.models {
        let project = Project::open(
            model_ref,
            args.case.as_deref(),
            &set,
            args.diagnostic_format,
        )?;
        let read = project.load()?;
        inputs.extend(read.sources.paths());
        let model = read.model;
        // The channel, or for a PSD the outputs with their weightings.
        let (pick, outputs) = match &road {
            None => (pick_channel(&model, &channel)?, Vec::new()),
            Some((case, _, _)) => ((0, 0), psd_outputs(&model, case, &args.output)?),
        };
        // One curve per value of the param, for the models that have it.
        let varied = study
            .as_ref()
            .filter(|study| model.param(&study.name).is_some());
        if let Some(study) = varied {
            study.check(&project)?;
        }
        loaded.push((project, model, pick, outputs, varied));
    }
    crate::output::refuse_inputs(std::slice::from_ref(&args.output_file), &inputs)?;
    let varied_any = loaded.iter().any(|l| l.4.is_some());
    // PSD curves are named by output alone when one model draws them all once.
    let prefixed = args.models.len() > 1 || varied_any;
    let mut curves = Vec::new();
    let mut channel_name = String::new();
    for (project, model, (o, i), outputs, varied) in &loaded {
        let (o, i) = (*o, *i);
        if road.is_none() {
            channel_name = format!("{} / {}", model.outputs[o].name, model.inputs[i].name);
        }
        // The curves of `model` (compiled with `extra` on top of `--set`, for a value of
        // --param) labelled `label`.
        let draw = |compiled: &qcar::Model, label: String| -> Result<Vec<Curve>, Failure> {
            match &road {
                None => Ok(vec![curve(compiled, label, o, i, &args.sweep, args.kind)?]),
                Some((case, v, _)) => {
                    let sweep = sweep_from_args(compiled, &args.sweep)?;
                    let prefix = prefixed.then_some(label.as_str());
                    psd_curves(
                        compiled,
                        prefix,
                        outputs,
                        case.road,
                        *v,
                        &sweep.frequencies_hz(),
                    )
                }
            }
        };
        // The speed sets the model's param `speed`, when it has one.
        let speed = road
            .as_ref()
            .filter(|_| model.param("speed").is_some())
            .map(|(_, v, _)| speed_setting(*v));
        let Some(study) = varied else {
            let at = match &speed {
                Some(setting) => project.compile(std::slice::from_ref(setting), false)?.model,
                None => model.clone(),
            };
            let label = project.label(model);
            curves.extend(draw(&at, label)?);
            continue;
        };
        let name = &study.name;
        for (k, value) in study.values.iter().enumerate() {
            let mut settings = vec![study.setting(k)];
            settings.extend(speed.clone());
            let varied = project.compile(&settings, false)?.model;
            let shown = match (&value.shown, varied.param(name)) {
                (Some(shown), _) => shown.clone(),
                (None, Some(p)) => crate::text::quantity(p.value, p.dim),
                (None, None) => value.text.clone(),
            };
            let label = format!("{} {name}={shown}", project.label(&varied));
            curves.extend(draw(&varied, label)?);
        }
    }
    if let Some(param) = &args.param
        && !varied_any
    {
        let name = param.split('=').next().unwrap_or(param).trim();
        return Err(Failure::Usage(format!(
            "--param {param}: none of the models has a param `{name}`"
        )));
    }
    if road.is_some() {
        // One unit on the axis, or each curve's in the legend.
        let units: Vec<&str> = curves.iter().map(|c| c.unit.as_str()).collect();
        channel_name = if units.iter().all(|u| *u == units[0]) {
            format!("PSD [{}]", units.first().copied().unwrap_or("1/Hz"))
        } else {
            for c in &mut curves {
                c.label = format!("{} [{}]", c.label, c.unit);
            }
            "PSD [unit^2/Hz, see legend]".to_string()
        };
    }
    let title = args.title.clone().unwrap_or_else(|| {
        let mut names: Vec<String> = Vec::new();
        for model_ref in &args.models {
            let (path, case) = crate::load::split_model_ref(model_ref);
            let stem = path
                .file_stem()
                .map_or(String::new(), |s| s.to_string_lossy().into());
            let name = match case.or_else(|| args.case.clone()) {
                Some(case) => format!("{stem}@{case}"),
                None => stem,
            };
            if !names.contains(&name) {
                names.push(name);
            }
        }
        let mut title = names.join(" vs ");
        if let Some(param) = &args.param {
            title.push_str(&format!(", {}", param.replace('=', " = ")));
        }
        if let Some((case, _, shown)) = &road {
            let road = match case.road.class {
                Some(c) => format!("class {c} road"),
                None => format!(
                    "road Gd(n0) = {} m^3",
                    crate::text::num(case.road.gd0_m3, 4)
                ),
            };
            title.push_str(&format!(", {road} at {shown}"));
        }
        title
    });
    let figure = Figure {
        title,
        kind: args.kind,
        scale: args.scale,
        y_label: channel_name,
        curves,
        size,
    };
    write(&figure, &args.output_file)
}

/// The outputs of a PSD (`--output`, default all) with their `--weight`, checked against
/// the model.
fn psd_outputs(
    model: &qcar::Model,
    case: &RoadCase,
    names: &[String],
) -> Result<Vec<(usize, Option<Weighting>)>, Failure> {
    check_outputs(model, names)?;
    for (name, _) in &case.weights {
        check_outputs(model, std::slice::from_ref(name))?;
    }
    if !model
        .inputs
        .iter()
        .any(|i| matches!(i.kind, qcar::model::InputKind::Displacement { .. }))
    {
        return Err(no_road_input(model));
    }
    if model.outputs.is_empty() {
        return Err(Failure::Usage(format!(
            "{} has no outputs: add an `output` line",
            model.name
        )));
    }
    let mut out = Vec::new();
    for (o, output) in model.outputs.iter().enumerate() {
        if names.is_empty() || names.contains(&output.name) {
            out.push((o, case.weighting(model, &output.name)?));
        }
    }
    Ok(out)
}

/// The response of channel (o, i) of `model` on its sweep (or the overridden one), and
/// for a pole-zero map its poles and zeros.
pub fn curve(
    model: &qcar::Model,
    label: String,
    o: usize,
    i: usize,
    sweep: &SweepArgs,
    kind: PlotKind,
) -> Result<Curve, Failure> {
    let sweep = sweep_from_args(model, sweep)?;
    let frequency_hz = sweep.frequencies_hz();
    let frf = qcar::frequency_response(model, &frequency_hz)
        .map_err(|e| Failure::Numerical(e.to_string()))?;
    let values = frf.responses[o * model.inputs.len() + i].values.clone();
    let (mut poles_hz, mut zeros_hz) = (Vec::new(), Vec::new());
    if kind == PlotKind::Polezero {
        let numerical = |e: qcar::analysis::EigenError| Failure::Numerical(e.to_string());
        for p in poles(model).map_err(numerical)? {
            poles_hz.push(p.lambda / TAU);
        }
        match zeros(model, o, i) {
            Ok(z) => zeros_hz.extend(z.iter().map(|z| z.s / TAU)),
            Err(qcar::analysis::EigenError::IdenticallyZero) => {}
            Err(e) => return Err(numerical(e)),
        }
    }
    Ok(Curve {
        label,
        frequency_hz,
        values,
        poles_hz,
        zeros_hz,
        psd: Vec::new(),
        unit: String::new(),
    })
}

/// The road of `--kind psd` and its one speed (m/s, and as shown); `None` for the other
/// kinds, which refuse the road's flags.
fn road_of(args: &PlotArgs) -> Result<Option<(RoadCase, f64, String)>, Failure> {
    if args.kind != PlotKind::Psd {
        let given = [
            ("--road", args.road.is_some()),
            ("--speed", args.speed.is_some()),
            ("--waviness", args.waviness.is_some()),
            ("--weight", !args.weight.is_empty()),
        ];
        if let Some((flag, _)) = given.iter().find(|(_, on)| *on) {
            return Err(Failure::Usage(format!(
                "{flag}: only `--kind psd` draws a road response (add --kind psd, or drop {flag})"
            )));
        }
        return Ok(None);
    }
    let (Some(road), Some(speed)) = (&args.road, &args.speed) else {
        let missing = if args.road.is_none() {
            "--road"
        } else {
            "--speed"
        };
        return Err(Failure::Usage(format!(
            "--kind psd needs {missing}: the PSD is of a road at a speed, e.g. --road B --speed 20m/s"
        )));
    };
    if let Some(input) = &args.input {
        return Err(Failure::Usage(format!(
            "--input {input}: --kind psd sums over every displacement input the road drives; drop --input"
        )));
    }
    let case = RoadCase::from_args(road, args.waviness, speed, None, &args.weight)?;
    if case.speeds.len() != 1 {
        return Err(Failure::Usage(format!(
            "--speed {speed}: --kind psd draws one speed; give one value, e.g. 20m/s (`qcar ride` takes a list)"
        )));
    }
    let (v, shown) = case.speeds[0].clone();
    Ok(Some((case, v, shown)))
}

/// `m` -> `m^2/Hz`, `m/s^2` -> `(m/s^2)^2/Hz`.
pub fn psd_unit(unit: &str) -> String {
    if unit.contains(['/', '*']) {
        format!("({unit})^2/Hz")
    } else {
        format!("{unit}^2/Hz")
    }
}

/// The response PSDs of `outputs` (indices into `Model::outputs`, each with its optional
/// ISO 2631-1 weighting) of `model` on `road` at `speed_m_s`, on `frequency_hz`: one curve
/// per output, `RidePsd::psd` times `|W(f)|^2` when weighted, NaN where the network is
/// singular. Labels are the output's name (after `prefix` and a space, when given) and
/// the weighting.
pub fn psd_curves(
    model: &qcar::Model,
    prefix: Option<&str>,
    outputs: &[(usize, Option<Weighting>)],
    road: Road,
    speed_m_s: f64,
    frequency_hz: &[f64],
) -> Result<Vec<Curve>, Failure> {
    let ride = RidePsd::new(model, road, speed_m_s).map_err(|e| match e {
        RideError::NoRoadInput => no_road_input(model),
        other => Failure::Numerical(other.to_string()),
    })?;
    let table = ride.psd(frequency_hz);
    let mut curves = Vec::with_capacity(outputs.len());
    for &(o, w) in outputs {
        let output = &model.outputs[o];
        let psd = table
            .iter()
            .zip(frequency_hz)
            .map(|(row, &f)| match row {
                Some(row) => row[o] * w.map_or(1.0, |w| w.gain(f).powi(2)),
                None => f64::NAN,
            })
            .collect();
        let mut label = match prefix {
            Some(prefix) => format!("{prefix} {}", output.name),
            None => output.name.clone(),
        };
        if let Some(w) = w {
            label.push_str(&format!(" ({} weighted)", w.name()));
        }
        curves.push(Curve {
            label,
            frequency_hz: frequency_hz.to_vec(),
            values: Vec::new(),
            poles_hz: Vec::new(),
            zeros_hz: Vec::new(),
            psd,
            unit: psd_unit(&output_unit(model, &output.kind)),
        });
    }
    Ok(curves)
}

fn no_road_input(model: &qcar::Model) -> Failure {
    Failure::Usage(format!(
        "`{}` has no displacement input for the road to drive (a road moves an `input`)",
        model.name
    ))
}

/// Writes the figure; the extension picks SVG or PNG.
pub fn write(figure: &Figure, path: &Path) -> Result<(), Failure> {
    register_fonts();
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    // Drawn in memory and written by `output::write` (atomic; errors as sentences).
    let bytes = match ext.as_deref() {
        Some("svg") => {
            let mut svg = String::new();
            draw(
                SVGBackend::with_string(&mut svg, figure.size).into_drawing_area(),
                figure,
            )
            .map_err(|e| cannot_draw(path, e))?;
            svg.into_bytes()
        }
        Some("png") => {
            let (w, h) = figure.size;
            let mut rgb = vec![0u8; w as usize * h as usize * 3];
            draw(
                BitMapBackend::with_buffer(&mut rgb, figure.size).into_drawing_area(),
                figure,
            )
            .map_err(|e| cannot_draw(path, e))?;
            let image = image::RgbImage::from_raw(w, h, rgb).expect("the buffer fits the size");
            let mut png = std::io::Cursor::new(Vec::new());
            image
                .write_to(&mut png, image::ImageFormat::Png)
                .map_err(|e| cannot_draw(path, e))?;
            png.into_inner()
        }
        _ => {
            return Err(Failure::Usage(format!(
                "{}: the figure's file must end in .svg or .png",
                path.display()
            )));
        }
    };
    crate::output::write(path, &bytes)
}

fn cannot_draw(path: &Path, e: impl std::fmt::Display) -> Failure {
    Failure::Usage(format!("cannot draw {}: {e}", path.display()))
}

fn register_fonts() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The bytes are a valid TrueType font, so registration cannot fail.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
        let _ = plotters::style::register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
    });
}

fn parse_size(text: &str) -> Result<(u32, u32), Failure> {
    let bad = || {
        Failure::Usage(format!(
            "--size {text}: expected WIDTHxHEIGHT, e.g. 900x600"
        ))
    };
    let (w, h) = text.split_once('x').ok_or_else(bad)?;
    let (w, h): (u32, u32) = (
        w.trim().parse().map_err(|_| bad())?,
        h.trim().parse().map_err(|_| bad())?,
    );
    if !(200..=8000).contains(&w) || !(150..=8000).contains(&h) {
        return Err(Failure::Usage(format!(
            "--size {text}: width 200..8000 and height 150..8000 pixels"
        )));
    }
    Ok((w, h))
}

/// The paper's look first: a black solid line, then dashed and coloured ones.
fn style(k: usize) -> (RGBColor, bool) {
    const COLOURS: [RGBColor; 6] = [
        RGBColor(0, 0, 0),
        RGBColor(214, 39, 40),
        RGBColor(31, 119, 180),
        RGBColor(44, 160, 44),
        RGBColor(255, 127, 14),
        RGBColor(148, 103, 189),
    ];
    (COLOURS[k % COLOURS.len()], k % 2 == 1)
}

type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, fig: &Figure) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let root = root.titled(&fig.title, ("sans-serif", 22))?;
    match fig.kind {
        PlotKind::Transmissibility => magnitude_panel(&root, fig, true)?,
        PlotKind::Bode => {
            let (top, bottom) = root.split_vertically(root.dim_in_pixel().1 * 3 / 5);
            magnitude_panel(&top, fig, false)?;
            phase_panel(&bottom, fig)?;
        }
        PlotKind::Polezero => pole_zero_panel(&root, fig)?,
        PlotKind::Psd => psd_panel(&root, fig)?,
    }
    root.present()
}

fn frequency_range(fig: &Figure) -> (f64, f64) {
    let lo = fig
        .curves
        .iter()
        .filter_map(|c| c.frequency_hz.first().copied())
        .fold(f64::INFINITY, f64::min);
    let hi = fig
        .curves
        .iter()
        .filter_map(|c| c.frequency_hz.last().copied())
        .fold(f64::NEG_INFINITY, f64::max);
    if lo < hi {
        (lo, hi)
    } else {
        (lo * 0.5, lo * 2.0)
    }
}

/// `(frequency, y)` runs without NaN or infinite values, so a singular frequency or an
/// exact zero breaks the line instead of bending it.
fn runs(c: &Curve, y: impl Fn(c64) -> f64) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
    for (&f, &v) in c.frequency_hz.iter().zip(&c.values) {
        let y = y(v);
        if y.is_finite() {
            out.last_mut().expect("never empty").push((f, y));
        } else if !out.last().expect("never empty").is_empty() {
            out.push(Vec::new());
        }
    }
    out.retain(|r| !r.is_empty());
    out
}

fn magnitude_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    fig: &Figure,
    x_label: bool,
) -> DrawResult<DB> {
    let (f0, f1) = frequency_range(fig);
    let y = |v: c64| match fig.scale {
        Scale::Db => 20.0 * v.norm().log10(),
        Scale::Linear | Scale::Log => v.norm(),
    };
    let all: Vec<Vec<Vec<(f64, f64)>>> = fig.curves.iter().map(|c| runs(c, y)).collect();
    let values = all.iter().flatten().flatten().map(|p| p.1);
    let (mut lo, mut hi) = values
        .clone()
        .filter(|v| fig.scale != Scale::Log || *v > 0.0)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !(lo.is_finite() && hi.is_finite()) {
        (lo, hi) = (0.0, 1.0);
    }
    let y_desc = match fig.scale {
        Scale::Db => format!("|{}| [dB]", fig.y_label),
        _ => format!("|{}|", fig.y_label),
    };
    let mut chart = ChartBuilder::on(area);
    chart
        .margin(12)
        .x_label_area_size(if x_label { 45 } else { 30 })
        .y_label_area_size(75);
    match fig.scale {
        Scale::Log => {
            // Deep notches would squash the rest: keep 14 decades below the top.
            let lo = lo.max(hi * 1e-14);
            let mut chart =
                chart.build_cartesian_2d((f0..f1).log_scale(), (lo..hi * 1.5).log_scale())?;
            chart
                .configure_mesh()
                .x_desc(if x_label { "frequency [Hz]" } else { "" })
                .y_desc(y_desc)
                .x_label_formatter(&|x| axis_number(*x))
                .y_label_formatter(&|y| format!("{y:.0e}"))
                .label_style(("sans-serif", 14))
                .draw()?;
            curves(&mut chart, fig, &all, true)?;
        }
        Scale::Db | Scale::Linear => {
            let (lo, hi) = if fig.scale == Scale::Db {
                let lo = lo.max(hi - 280.0);
                let pad = 0.05 * (hi - lo).max(1.0);
                (lo - pad, hi + pad)
            } else {
                (0.0f64.min(lo), hi * 1.05 + f64::EPSILON)
            };
            let mut chart = chart.build_cartesian_2d((f0..f1).log_scale(), lo..hi)?;
            chart
                .configure_mesh()
                .x_desc(if x_label { "frequency [Hz]" } else { "" })
                .y_desc(y_desc)
                .x_label_formatter(&|x| axis_number(*x))
                .y_label_formatter(&|y| axis_number(*y))
                .label_style(("sans-serif", 14))
                .draw()?;
            curves(&mut chart, fig, &all, true)?;
        }
    }
    Ok(())
}

/// Draws every curve's runs with its style and one legend entry per curve.
fn curves<'a, DB: DrawingBackend + 'a, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    fig: &Figure,
    all: &[Vec<Vec<(f64, f64)>>],
    legend: bool,
) -> DrawResult<DB>
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    for (k, (c, runs)) in fig.curves.iter().zip(all).enumerate() {
        let (colour, dashed) = style(k);
        let line = colour.stroke_width(2);
        for (r, run) in runs.iter().enumerate() {
            let series = if dashed {
                chart.draw_series(DashedLineSeries::new(run.iter().copied(), 8, 5, line))?
            } else {
                chart.draw_series(LineSeries::new(run.iter().copied(), line))?
            };
            if r == 0 && legend {
                series.label(c.label.clone()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(2))
                });
            }
        }
    }
    if !legend {
        return Ok(());
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()
}

/// The PSD runs of each curve between `lo` and infinity: a singular point (NaN), a zero
/// and a value below the axis break the line, so nothing is drawn outside the frame.
fn psd_runs(c: &Curve, lo: f64) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
    for (&f, &y) in c.frequency_hz.iter().zip(&c.psd) {
        if f > 0.0 && y.is_finite() && y >= lo {
            out.last_mut().expect("never empty").push((f, y));
        } else if !out.last().expect("never empty").is_empty() {
            out.push(Vec::new());
        }
    }
    out.retain(|r| !r.is_empty());
    out
}

fn psd_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, fig: &Figure) -> DrawResult<DB> {
    let drawn = fig
        .curves
        .iter()
        .flat_map(|c| psd_runs(c, f64::MIN_POSITIVE));
    let (mut f0, mut f1, mut lo, mut hi) = (f64::INFINITY, 0.0f64, f64::INFINITY, 0.0f64);
    for (f, y) in drawn.flatten() {
        (f0, f1, lo, hi) = (f0.min(f), f1.max(f), lo.min(y), hi.max(y));
    }
    if f0 >= f1 {
        (f0, f1) = if f0.is_finite() {
            (f0 * 0.5, f0 * 2.0)
        } else {
            (0.1, 100.0)
        };
    }
    if lo >= hi {
        (lo, hi) = if lo.is_finite() {
            (lo * 0.1, lo * 10.0)
        } else {
            (1e-3, 1.0)
        };
    }
    // Deep notches would squash the rest: keep 14 decades below the top.
    let lo = lo.max(hi * 1e-14) / 1.5;
    let hi = hi * 1.5;
    let all: Vec<Vec<Vec<(f64, f64)>>> = fig.curves.iter().map(|c| psd_runs(c, lo)).collect();
    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(75)
        .build_cartesian_2d((f0..f1).log_scale(), (lo..hi).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("frequency [Hz]")
        .y_desc(fig.y_label.as_str())
        .x_label_formatter(&|x| axis_number(*x))
        .y_label_formatter(&|y| format!("{y:.0e}"))
        .label_style(("sans-serif", 14))
        .draw()?;
    curves(&mut chart, fig, &all, true)
}

fn phase_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, fig: &Figure) -> DrawResult<DB> {
    let (f0, f1) = frequency_range(fig);
    let all: Vec<Vec<Vec<(f64, f64)>>> = fig
        .curves
        .iter()
        .map(|c| runs(c, |v| v.im.atan2(v.re).to_degrees()))
        .collect();
    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(75)
        .build_cartesian_2d((f0..f1).log_scale(), -180.0..180.0)?;
    chart
        .configure_mesh()
        .x_desc("frequency [Hz]")
        .y_desc("phase [deg]")
        .x_label_formatter(&|x| axis_number(*x))
        .y_label_formatter(&|y| axis_number(*y))
        .y_labels(9)
        .label_style(("sans-serif", 14))
        .draw()?;
    curves(&mut chart, fig, &all, false)
}

fn pole_zero_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    fig: &Figure,
) -> DrawResult<DB> {
    let points = fig
        .curves
        .iter()
        .flat_map(|c| c.poles_hz.iter().chain(&c.zeros_hz))
        .filter(|s| s.re.is_finite() && s.im.is_finite());
    let (mut re0, mut re1, mut im1) = (0.0f64, 0.0f64, 0.0f64);
    for s in points {
        re0 = re0.min(s.re);
        re1 = re1.max(s.re);
        im1 = im1.max(s.im.abs());
    }
    let span = (re1 - re0).max(im1).max(1e-3);
    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(75)
        .build_cartesian_2d(
            (re0 - 0.08 * span)..(re1 + 0.08 * span),
            (-1.08 * im1.max(1e-3))..(1.08 * im1.max(1e-3)),
        )?;
    chart
        .configure_mesh()
        .x_desc("Re s / 2pi [Hz]")
        .y_desc("Im s / 2pi [Hz]")
        .x_label_formatter(&|x| axis_number(*x))
        .y_label_formatter(&|y| axis_number(*y))
        .label_style(("sans-serif", 14))
        .draw()?;
    for (k, c) in fig.curves.iter().enumerate() {
        let (colour, _) = style(k);
        let stroke = colour.stroke_width(2);
        // Both roots of each pair: the analyses list the one with Im >= 0.
        let mirror = |list: &[c64]| -> Vec<(f64, f64)> {
            list.iter()
                .flat_map(|s| [(s.re, s.im), (s.re, -s.im)])
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .collect()
        };
        chart
            .draw_series(
                mirror(&c.poles_hz)
                    .into_iter()
                    .map(|p| Cross::new(p, 6, stroke)),
            )?
            .label(format!("{} poles", c.label))
            .legend(move |(x, y)| Cross::new((x + 10, y), 6, stroke));
        chart
            .draw_series(
                mirror(&c.zeros_hz)
                    .into_iter()
                    .map(|p| Circle::new(p, 6, stroke)),
            )?
            .label(format!("{} zeros", c.label))
            .legend(move |(x, y)| Circle::new((x + 10, y), 6, stroke));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()
}

/// Axis numbers as an engineer writes them: 0.1, 1, 10, 100, 1000.
fn axis_number(x: f64) -> String {
    crate::text::num(x, 3)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(path: &str) -> qcar::Model {
        let file = format!("{}/../../{path}", env!("CARGO_MANIFEST_DIR"));
        let source = std::fs::read_to_string(file).unwrap();
        qcar::compile_str(&source, &qcar::CompileOptions::default()).unwrap()
    }

    /// The curves' values are `|H|^2 G(f)` (times `|W|^2` when weighted) from the
    /// frequency response and the road's temporal PSD, computed here independently; the
    /// half car's rear input is the delayed front one, folded into the front's response.
    #[test]
    fn psd_curves_are_the_response_squared_times_the_road() {
        let model = model("models/ride/half_car_delay.qcar");
        let road = Road::class('C').unwrap();
        let v = 20.0;
        let f = [0.3, 1.1, 1.7, 8.0, 12.5, 40.0];
        let heave = model
            .outputs
            .iter()
            .position(|o| o.name == "heave_acc")
            .unwrap();
        let travel = model
            .outputs
            .iter()
            .position(|o| o.name == "travel_r")
            .unwrap();
        let curves = psd_curves(
            &model,
            Some("car"),
            &[(heave, Some(Weighting::Wk)), (travel, None)],
            road,
            v,
            &f,
        )
        .unwrap();
        assert_eq!(curves.len(), 2);
        assert_eq!(curves[0].label, "car heave_acc (Wk weighted)");
        assert_eq!(curves[0].unit, "(m/s^2)^2/Hz");
        assert_eq!(curves[1].label, "car travel_r");
        assert_eq!(curves[1].unit, "m^2/Hz");
        assert_eq!(
            model.inputs.len(),
            1,
            "the rear input is delayed, not independent"
        );
        let frf = qcar::frequency_response(&model, &f).unwrap();
        for (k, &fk) in f.iter().enumerate() {
            let g = road.gd0_m3 * (fk / v / 0.1).powf(-road.waviness) / v;
            let h = |o: usize| frf.responses[o].values[k].norm_sqr();
            let wk = Weighting::Wk.response(fk).norm_sqr();
            let expected = [h(heave) * g * wk, h(travel) * g];
            for (c, e) in curves.iter().zip(expected) {
                assert!(
                    (c.psd[k] / e - 1.0).abs() < 1e-9,
                    "{} at {fk} Hz: {} vs {e}",
                    c.label,
                    c.psd[k]
                );
            }
        }
    }

    #[test]
    fn psd_units_are_squared_per_hertz() {
        assert_eq!(psd_unit("m"), "m^2/Hz");
        assert_eq!(psd_unit("N*m"), "(N*m)^2/Hz");
        assert_eq!(psd_unit("rad/s^2"), "(rad/s^2)^2/Hz");
    }
}
