//! `qcar plot`: figures with plotters, as SVG or PNG. Transmissibility (|T| against the
//! frequency), Bode (magnitude and unwrapped phase) and the pole-zero map, one curve or
//! marker set per model, with a legend; the response PSD on a random road (log-log), one
//! curve per model and output. The frequency axis is linear for a linear sweep, else
//! logarithmic; the panels' geometry (clipping, dashes, legend placement) is in `draw`.
//! Text uses DejaVu Sans, compiled in, so a PNG renders the same on a machine without
//! fonts.

mod draw;

use crate::frf::{check_outputs, pick_channel, sweep_from_args};
use crate::load::{Project, Setting};
use crate::ride::{RoadCase, output_unit, speed_setting};
use crate::{ChannelArgs, Failure, PlotArgs, PlotKind, Scale, SweepArgs};
use draw::{Axis, Marker, MarkerKind, Panel, Sample};
use plotters::coord::Shift;
use plotters::prelude::*;
use qcar::analysis::iso2631::Weighting;
use qcar::analysis::ride::{RideError, RidePsd, Road};
use qcar::analysis::{poles, zeros};
use qcar::c64;
use qcar::model::Spacing;
use std::f64::consts::TAU;
use std::path::Path;

/// One model's part of a figure.
pub struct Curve {
    pub label: String,
    pub frequency_hz: Vec<f64>,
    /// The frequencies are linearly spaced (a `lin` sweep): drawn on a linear axis.
    pub lin: bool,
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
    /// Bode: the phase wrapped into (-180, 180] instead of unwrapped.
    pub wrap_phase: bool,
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
                    let mut curves = psd_curves(
                        compiled,
                        prefix,
                        outputs,
                        case.road,
                        *v,
                        &sweep.frequencies_hz(),
                    )?;
                    for c in &mut curves {
                        c.lin = sweep.spacing == Spacing::Lin;
                    }
                    Ok(curves)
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
        wrap_phase: args.wrap_phase,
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
        lin: sweep.spacing == Spacing::Lin,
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
            lin: false,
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

type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, fig: &Figure) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    // A few pixels clear of the figure's edge, so no text touches it.
    let root = root.margin(6, 4, 4, 4);
    // The title's font, smaller when the title is wider than the figure.
    let width = root.dim_in_pixel().0;
    let mut font = 22;
    while font > 9
        && root
            .estimate_text_size(&fig.title, &("sans-serif", font).into_text_style(&root))
            .is_ok_and(|(w, _)| w + 8 > width)
    {
        font -= 1;
    }
    let root = root.titled(&fig.title, ("sans-serif", font))?;
    match fig.kind {
        PlotKind::Transmissibility => draw::panel(&root, &magnitude_panel(fig, true))?,
        PlotKind::Bode => {
            let (top, bottom) = root.split_vertically(root.dim_in_pixel().1 * 3 / 5);
            draw::panel(&top, &magnitude_panel(fig, false))?;
            draw::panel(&bottom, &phase_panel(fig))?;
        }
        PlotKind::Polezero => draw::panel(&root, &pole_zero_panel(fig))?,
        PlotKind::Psd => draw::panel(&root, &psd_panel(fig))?,
    }
    root.present()
}

/// The frequency axis: linear when every curve's sweep is, else logarithmic (over the
/// positive frequencies).
fn frequency_axis(fig: &Figure) -> Axis {
    let linear = !fig.curves.is_empty() && fig.curves.iter().all(|c| c.lin);
    let usable = |f: f64| f.is_finite() && (linear || f > 0.0);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for f in fig.curves.iter().flat_map(|c| &c.frequency_hz) {
        if usable(*f) {
            (lo, hi) = (lo.min(*f), hi.max(*f));
        }
    }
    if !lo.is_finite() {
        (lo, hi) = (1.0, 10.0);
    }
    if lo >= hi {
        (lo, hi) = if linear {
            (lo - 1.0, hi + 1.0)
        } else {
            (lo * 0.5, lo * 2.0)
        };
    }
    if linear {
        Axis::linear(lo, hi)
    } else {
        Axis::log(lo, hi)
    }
}

/// `(frequency, y)` runs without NaN or infinite values, so a singular frequency or an
/// exact zero breaks the line instead of bending it; on a log frequency axis, only
/// positive frequencies.
fn runs(frequency_hz: &[f64], y: &[f64], x: &Axis, y_log: bool) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
    for (&f, &y) in frequency_hz.iter().zip(y) {
        let drawable = y.is_finite() && (!y_log || y > 0.0) && (!x.log || f > 0.0);
        if drawable {
            out.last_mut().expect("never empty").push((f, y));
        } else if !out.last().expect("never empty").is_empty() {
            out.push(Vec::new());
        }
    }
    out.retain(|r| !r.is_empty());
    out
}

/// The largest value a linear magnitude axis must show: every finite value but the core
/// (the maximum and the grid points next to it) of an unresolved peak, a sampled maximum
/// more than 2.5 times the values two grid points either side (or infinite). Near an undamped resonance |T| ~ A / |f - fr|, so
/// its sampled top is at least 3 times those values and depends only on how close a grid
/// point falls; a peak whose half-power width spans a grid point or more is below 2.5
/// times them and sets the axis. `None` when no value is finite.
pub fn linear_top(values: &[f64]) -> Option<f64> {
    let n = values.len();
    let mut excluded = vec![false; n];
    let at = |k: usize| values[k].is_finite().then_some(values[k]);
    for k in 0..n {
        let v = values[k];
        if v.is_nan() {
            continue;
        }
        let below = |j: Option<usize>| {
            j.and_then(|j| values.get(j))
                .is_none_or(|u| u.partial_cmp(&v) != Some(std::cmp::Ordering::Greater))
        };
        if !(below(k.checked_sub(1)) && below(Some(k + 1))) {
            continue;
        }
        let sides: Vec<f64> = [k.checked_sub(2), Some(k + 2)]
            .into_iter()
            .flatten()
            .filter(|&j| j < n)
            .filter_map(at)
            .collect();
        let base = sides.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if v.is_infinite() || (!sides.is_empty() && v > 2.5 * base) {
            for e in excluded
                .iter_mut()
                .take((k + 2).min(n))
                .skip(k.saturating_sub(1))
            {
                *e = true;
            }
        }
    }
    values
        .iter()
        .zip(&excluded)
        .filter(|(v, e)| v.is_finite() && !**e)
        .map(|(v, _)| *v)
        .reduce(f64::max)
}

/// The phase in degrees at each frequency: unwrapped (continuous, as python-control's
/// and MATLAB's `bode`: each step the one of least magnitude modulo 360, across a
/// singular point too), starting from the principal value at the first frequency; or
/// wrapped into (-180, 180]. NaN where the response is not finite or exactly zero.
pub fn phase_degrees(values: &[c64], wrap: bool) -> Vec<f64> {
    let mut out = Vec::with_capacity(values.len());
    let mut last: Option<(f64, f64)> = None; // (principal, unwrapped)
    for v in values {
        if !(v.re.is_finite() && v.im.is_finite()) || (v.re == 0.0 && v.im == 0.0) {
            out.push(f64::NAN);
            continue;
        }
        let principal = v.im.atan2(v.re).to_degrees();
        let shown = match last {
            _ if wrap => principal,
            None => principal,
            Some((p, u)) => {
                // numpy.unwrap: the step taken into [-180, 180), +180 kept for a step of +180.
                let step = principal - p;
                let mut wrapped = (step + 180.0).rem_euclid(360.0) - 180.0;
                if wrapped == -180.0 && step > 0.0 {
                    wrapped = 180.0;
                }
                u + wrapped
            }
        };
        last = Some((principal, shown));
        out.push(shown);
    }
    out
}

fn legend_lines(fig: &Figure) -> Vec<(String, Sample)> {
    fig.curves
        .iter()
        .enumerate()
        .map(|(k, c)| (c.label.clone(), Sample::Line(draw::style(k))))
        .collect()
}

fn magnitude_panel(fig: &Figure, x_label: bool) -> Panel {
    let x = frequency_axis(fig);
    let magnitude: Vec<Vec<f64>> = fig
        .curves
        .iter()
        .map(|c| {
            c.values
                .iter()
                .map(|v| match fig.scale {
                    Scale::Db => 20.0 * v.norm().log10(),
                    Scale::Linear | Scale::Log => v.norm(),
                })
                .collect()
        })
        .collect();
    let log = fig.scale == Scale::Log;
    let lines: Vec<Vec<Vec<(f64, f64)>>> = fig
        .curves
        .iter()
        .zip(&magnitude)
        .map(|(c, m)| runs(&c.frequency_hz, m, &x, log))
        .collect();
    let (mut lo, mut hi) = lines
        .iter()
        .flatten()
        .flatten()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.1), b.max(p.1))
        });
    if !(lo.is_finite() && hi.is_finite()) {
        (lo, hi) = if log { (0.1, 1.0) } else { (0.0, 1.0) };
    }
    let y = match fig.scale {
        Scale::Log => {
            // Deep notches would squash the rest: keep 14 decades below the top.
            let lo = lo.max(hi * 1e-14);
            Axis::log(lo / 1.5, hi * 1.5)
        }
        Scale::Db => {
            let lo = lo.max(hi - 280.0);
            let pad = 0.05 * (hi - lo).max(1.0);
            Axis::linear(lo - pad, hi + pad)
        }
        Scale::Linear => {
            // An undamped spike does not set the axis (it is cut at the frame).
            let top = magnitude
                .iter()
                .filter_map(|m| linear_top(m))
                .fold(f64::NEG_INFINITY, f64::max);
            let top = if top.is_finite() { top } else { hi };
            let lo = 0.0f64.min(lo);
            Axis::linear(lo, top.max(lo + f64::EPSILON) * 1.05 + f64::EPSILON)
        }
    };
    let y_desc = match fig.scale {
        Scale::Db => format!("|{}| [dB]", fig.y_label),
        _ => format!("|{}|", fig.y_label),
    };
    Panel {
        x,
        y,
        x_desc: if x_label {
            "frequency [Hz]".into()
        } else {
            String::new()
        },
        y_desc,
        x_format: axis_number,
        y_format: if log { exponent } else { axis_number },
        lines: styled(lines),
        markers: Vec::new(),
        legend: legend_lines(fig),
    }
}

/// Each curve's runs with the style of its place (colour and dash).
fn styled<T>(lines: Vec<T>) -> Vec<(draw::Style, T)> {
    lines
        .into_iter()
        .enumerate()
        .map(|(k, runs)| (draw::style(k), runs))
        .collect()
}

fn psd_panel(fig: &Figure) -> Panel {
    let x = frequency_axis(fig);
    let lines: Vec<Vec<Vec<(f64, f64)>>> = fig
        .curves
        .iter()
        .map(|c| runs(&c.frequency_hz, &c.psd, &x, true))
        .collect();
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for (_, y) in lines.iter().flatten().flatten() {
        (lo, hi) = (lo.min(*y), hi.max(*y));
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
    Panel {
        x,
        y: Axis::log(lo, hi * 1.5),
        x_desc: "frequency [Hz]".into(),
        y_desc: fig.y_label.clone(),
        x_format: axis_number,
        y_format: exponent,
        lines: styled(lines),
        markers: Vec::new(),
        legend: legend_lines(fig),
    }
}

fn phase_panel(fig: &Figure) -> Panel {
    let x = frequency_axis(fig);
    let mut lines = Vec::new();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (k, c) in fig.curves.iter().enumerate() {
        let phase = phase_degrees(&c.values, fig.wrap_phase);
        let mut curve = runs(&c.frequency_hz, &phase, &x, false);
        if fig.wrap_phase {
            // No line across the panel where the phase wraps.
            curve = curve
                .into_iter()
                .flat_map(|run| {
                    let mut parts: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
                    for p in run {
                        let last = parts.last_mut().expect("never empty");
                        if last.last().is_some_and(|q| (p.1 - q.1).abs() > 180.0) {
                            parts.push(vec![p]);
                        } else {
                            last.push(p);
                        }
                    }
                    parts
                })
                .collect();
        }
        for (_, y) in curve.iter().flatten() {
            (lo, hi) = (lo.min(*y), hi.max(*y));
        }
        lines.push((draw::style(k), curve));
    }
    let (lo, hi) = if fig.wrap_phase || !lo.is_finite() {
        (-180.0, 180.0)
    } else {
        let (lo, hi) = ((lo / 45.0).floor() * 45.0, (hi / 45.0).ceil() * 45.0);
        if hi - lo < 90.0 {
            (lo - 45.0, hi + 45.0)
        } else {
            (lo, hi)
        }
    };
    // A hair beyond the round ends, so a curve lying on one is inside the frame.
    let pad = 1e-6 * (hi - lo);
    Panel {
        x,
        y: Axis {
            degrees: true,
            ..Axis::linear(lo - pad, hi + pad)
        },
        x_desc: "frequency [Hz]".into(),
        y_desc: if fig.wrap_phase {
            "phase [deg]".into()
        } else {
            "phase [deg, unwrapped]".into()
        },
        x_format: axis_number,
        y_format: axis_number,
        lines,
        markers: Vec::new(),
        legend: Vec::new(),
    }
}

fn pole_zero_panel(fig: &Figure) -> Panel {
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
    let im1 = im1.max(1e-3);
    let mut markers = Vec::new();
    let mut legend = Vec::new();
    for (k, c) in fig.curves.iter().enumerate() {
        let colour = draw::style(k).colour;
        for (list, kind, what) in [
            (&c.poles_hz, MarkerKind::Cross, "poles"),
            (&c.zeros_hz, MarkerKind::Circle, "zeros"),
        ] {
            // Both roots of each pair: the analyses list the one with Im >= 0.
            for s in list.iter().filter(|s| s.re.is_finite() && s.im.is_finite()) {
                for at in [(s.re, s.im), (s.re, -s.im)] {
                    markers.push(Marker { at, kind, colour });
                }
            }
            legend.push((format!("{} {what}", c.label), Sample::Marker(kind, colour)));
        }
    }
    Panel {
        x: Axis::linear(re0 - 0.08 * span, re1 + 0.08 * span),
        y: Axis::linear(-1.08 * im1, 1.08 * im1),
        x_desc: "Re s / 2pi [Hz]".into(),
        y_desc: "Im s / 2pi [Hz]".into(),
        x_format: axis_number,
        y_format: axis_number,
        lines: Vec::new(),
        markers,
        legend,
    }
}

/// Axis numbers as an engineer writes them: 0.1, 1, 10, 100, 1000.
fn axis_number(x: f64) -> String {
    crate::text::num(x, 3)
}

/// A log axis's numbers: 1e-3, 1e0, 1e3.
fn exponent(y: f64) -> String {
    format!("{y:.0e}")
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

    /// |T| = 1/|1 - r^2 + 2 i zeta r| of a base-driven SDOF on a log grid.
    fn sdof(zeta: f64, points: usize) -> (Vec<f64>, Vec<c64>) {
        let r: Vec<f64> = (0..points)
            .map(|k| 10f64.powf(-2.0 + 4.0 * k as f64 / (points - 1) as f64))
            .collect();
        let t = r
            .iter()
            .map(|&r| {
                let num = c64::new(1.0, 2.0 * zeta * r);
                num / c64::new(1.0 - r * r, 2.0 * zeta * r)
            })
            .collect();
        (r, t)
    }

    #[test]
    fn an_undamped_spike_sets_no_linear_axis_a_resolved_peak_does() {
        // Undamped: the sampled top depends on how near a grid point falls to r = 1;
        // the axis is set by the flanks, far below it.
        let (_, t) = sdof(0.0, 2000);
        let m: Vec<f64> = t.iter().map(|v| v.norm()).collect();
        let sampled = m.iter().copied().fold(0.0, f64::max);
        let top = linear_top(&m).unwrap();
        assert!(sampled > 100.0 && top < sampled / 2.5, "{top} of {sampled}");
        // An exact hit (infinite) is no different.
        let mut hit = m.clone();
        let k = hit.iter().position(|v| *v == sampled).unwrap();
        hit[k] = f64::INFINITY;
        assert_eq!(linear_top(&hit), Some(top));
        // Damped (zeta = 0.05, peak ~ 1/(2 zeta) = 10.05, half-power width 0.1 = 20
        // grid steps): the whole peak sets the axis.
        let (_, t) = sdof(0.05, 2000);
        let m: Vec<f64> = t.iter().map(|v| v.norm()).collect();
        let sampled = m.iter().copied().fold(0.0, f64::max);
        assert_eq!(linear_top(&m), Some(sampled));
        assert!(
            (sampled - (1.0f64 + 0.01).sqrt() / 0.1).abs() < 0.05,
            "{sampled}"
        );
        // Nothing finite: nothing to set.
        assert_eq!(linear_top(&[f64::NAN, f64::INFINITY]), None);
    }

    #[test]
    fn the_phase_is_unwrapped_like_numpy_and_wrapped_on_request() {
        // Two SDOF stages in series: phase 0 at low r, -180 per stage above its
        // resonance, each `arg` of the closed form; the product's principal value
        // wraps at -180, the unwrapped phase goes on to about -360 (minus the dampers'
        // lead of their zeros, which tends to +90 per stage: -180 in all at high r).
        let (r, t) = sdof(0.1, 400);
        let two: Vec<c64> = t.iter().map(|v| v * v).collect();
        let phase = phase_degrees(&two, false);
        let expected: Vec<f64> = t.iter().map(|v| 2.0 * v.arg().to_degrees()).collect();
        for ((p, e), r) in phase.iter().zip(&expected).zip(&r) {
            assert!((p - e).abs() < 1e-9, "r {r}: {p} vs {e}");
        }
        assert!(phase.iter().any(|p| *p < -180.0));
        let wrapped = phase_degrees(&two, true);
        for (w, p) in wrapped.iter().zip(&phase) {
            assert!(*w > -180.0 && *w <= 180.0);
            let turns = (p - w) / 360.0;
            assert!((turns - turns.round()).abs() < 1e-9);
        }
        // Across a singular point (NaN) and an exact zero the unwrapping goes on.
        let mut gap = two.clone();
        gap[200] = c64::new(f64::NAN, 0.0);
        gap[201] = c64::new(0.0, 0.0);
        let with_gap = phase_degrees(&gap, false);
        assert!(with_gap[200].is_nan() && with_gap[201].is_nan());
        for k in (0..400).filter(|k| *k < 200 || *k > 201) {
            assert!((with_gap[k] - phase[k]).abs() < 1e-9, "{k}");
        }
    }

    #[test]
    fn psd_units_are_squared_per_hertz() {
        assert_eq!(psd_unit("m"), "m^2/Hz");
        assert_eq!(psd_unit("N*m"), "(N*m)^2/Hz");
        assert_eq!(psd_unit("rad/s^2"), "(rad/s^2)^2/Hz");
    }
}
