//! `qcar tune`: the value of one param that puts a zero of a channel (or a pole of the
//! model) at a target frequency, with the channel's peaks before and after.

use crate::emit::{Format, header, pretty, with_header};
use crate::frf::{pick_channel, sweep_from_args};
use crate::load::{Project, Setting};
use crate::peaks::{extrema_json, extrema_table};
use crate::quantity::{self, SiRange};
use crate::study::band_max;
use crate::text::{num, quantity as with_unit};
use crate::{Failure, TuneArgs};
use qcar::analysis::{
    ChannelResponse, Extremum, ExtremumKind, TuneError, TuneTarget, channel_extrema, tune,
    tune_measure,
};
use qcar::model::units::Dim;
use qcar::syntax::{name_list, suggest};

pub fn run(args: &TuneArgs) -> Result<(), Failure> {
    args.out.format("tune", FORMS)?;
    let project = Project::from_args(&args.model)?;
    let loaded = project.load()?;
    args.out.refuse_inputs(&loaded.sources.paths())?;
    let base = loaded.model;
    let (o, i) = pick_channel(&base, &args.channel)?;
    let (target_hz, target, noun) = match (args.zero_at, args.pole_at) {
        (None, None) => return run_peak(args, &project, &base, o, i, &loaded.sources.paths()),
        (Some(f), _) => (
            f,
            TuneTarget::Zero {
                output: o,
                input: i,
            },
            "zero",
        ),
        (None, Some(f)) => (f, TuneTarget::Pole, "pole"),
    };
    let name = args.param.as_str();
    let range = search_range(args, &project)?;
    let (start, dim) = start_value(args, &base, range.as_ref())?;
    let range = range.map(|r| (r.lo, r.hi));
    let build = builder(&project, name, dim);
    let tuned = tune(&build, start, range, target_hz, target).map_err(|e| {
        Failure::Numerical(format!(
            "cannot put a {noun} at {} Hz: {e}",
            num(target_hz, 9)
        ))
    })?;
    let after = build(tuned.value).map_err(Failure::Numerical)?;
    let sweep = sweep_from_args(&base, &args.sweep)?;
    let grid = sweep.frequencies_hz();
    let extrema = |m: &qcar::Model| {
        channel_extrema(m, o, i, &grid).map_err(|e| Failure::Numerical(e.to_string()))
    };
    let (before_x, after_x) = (extrema(&base)?, extrema(&after)?);
    let channel = format!("{} / {}", base.outputs[o].name, base.inputs[i].name);
    let text = match args.out.format("tune", FORMS)? {
        Format::Json => {
            let mut doc = with_header(
                header(&base, &args.model.set),
                serde_json::json!({
                    "param": name,
                    "value": tuned.value,
                    "start": start,
                }),
            );
            doc[format!("{noun}_hz")] = tuned.achieved_hz.into();
            doc["target_hz"] = target_hz.into();
            doc["channel"] = channel.into();
            doc["evaluations"] = tuned.evaluations.into();
            before_after_json(&mut doc, &before_x, &after_x);
            pretty(&doc)
        }
        Format::Table | Format::Csv => {
            let what = match target {
                TuneTarget::Zero { .. } => format!("a zero of {channel}"),
                TuneTarget::Pole => "a pole".to_string(),
            };
            let mut out = format!(
                "{}: {name} puts {what} at {} Hz\n\n",
                project.label(&base),
                num(target_hz, 9)
            );
            out.push_str(&format!(
                "  {name} = {}   (was {})\n",
                quantity_precise(tuned.value, dim),
                with_unit(start, dim)
            ));
            // Below 1e-12 the error is rounding, and differs between machines.
            let error = (tuned.achieved_hz / target_hz - 1.0).abs();
            let error = if error < 1e-12 {
                "< 1e-12".to_string()
            } else {
                format!("{error:.1e}")
            };
            out.push_str(&format!(
                "  {noun} at {} Hz (relative error {error}), {} models solved\n",
                num(tuned.achieved_hz, 10),
                tuned.evaluations
            ));
            out.push_str(&before_after_table(
                name,
                dim,
                start,
                tuned.value,
                &channel,
                &before_x,
                &after_x,
            ));
            out
        }
    };
    args.out.write(&loaded.sources.paths(), &text)
}

/// `--peak-at DB`: the value that makes the largest |T| in the band equal the level.
fn run_peak(
    args: &TuneArgs,
    project: &Project,
    base: &qcar::Model,
    o: usize,
    i: usize,
    inputs: &[std::path::PathBuf],
) -> Result<(), Failure> {
    let target_db = args.peak_at.expect("clap requires one target");
    let name = args.param.as_str();
    let range = search_range(args, project)?;
    let (start, dim) = start_value(args, base, range.as_ref())?;
    let range = range.map(|r| (r.lo, r.hi));
    let build = builder(project, name, dim);
    let sweep = sweep_from_args(base, &args.sweep)?;
    let grid = sweep.frequencies_hz();
    let band = args.band.unwrap_or((sweep.from_hz, sweep.to_hz));
    if band.0 > sweep.to_hz || band.1 < sweep.from_hz {
        return Err(Failure::Usage(format!(
            "--band {}..{} Hz lies outside the sweep ({sweep}): there is no peak to measure \
             (move the band, or the sweep with --from and --to)",
            num(band.0, 6),
            num(band.1, 6)
        )));
    }
    let peak = |m: &qcar::Model| -> Result<(Vec<Extremum>, Option<Extremum>), String> {
        let x = channel_extrema(m, o, i, &grid).map_err(|e| e.to_string())?;
        let mut ch = ChannelResponse::new(m, o, i).map_err(|e| e.to_string())?;
        let top = band_max(&x, &mut ch, &grid, band);
        Ok((x, top))
    };
    let measure = |value: f64| -> Result<f64, TuneError> {
        let model = build(value).map_err(|message| TuneError::Model { value, message })?;
        let (_, top) = peak(&model).map_err(|message| TuneError::Model { value, message })?;
        // An undamped pole inside the band: the level is unbounded, not what rounding left.
        Ok(top.map_or(
            f64::NAN,
            |e| {
                if e.singular { f64::INFINITY } else { e.db() }
            },
        ))
    };
    let (value, achieved_db, evaluations) = tune_measure(measure, start, range, target_db)
        .map_err(|e| {
            Failure::Numerical(format!(
                "cannot bring the peak in {}..{} Hz to {target_db} dB: {e}",
                num(band.0, 6),
                num(band.1, 6)
            ))
        })?;
    if achieved_db.is_nan() || (achieved_db - target_db).abs() > 1e-6 {
        let peak = if achieved_db.is_finite() {
            format!("the peak at {achieved_db} dB")
        } else {
            "the peak unbounded (an undamped resonance in the band)".to_string()
        };
        return Err(Failure::Numerical(format!(
            "the search for {name} stopped at {value:e} with {peak}, not {target_db} dB"
        )));
    }
    let after = build(value).map_err(Failure::Numerical)?;
    let (before_x, _) = peak(base).map_err(Failure::Numerical)?;
    let (after_x, top) = peak(&after).map_err(Failure::Numerical)?;
    let top = top.expect("the measure was finite");
    let channel = format!("{} / {}", base.outputs[o].name, base.inputs[i].name);
    let text = match args.out.format("tune", FORMS)? {
        Format::Json => {
            let mut doc = with_header(
                header(base, &args.model.set),
                serde_json::json!({
                    "param": name,
                    "value": value,
                    "start": start,
                    "peak_db": achieved_db,
                    "target_db": target_db,
                    "peak_hz": top.frequency_hz,
                    "band_hz": [band.0, band.1],
                    "channel": channel,
                    "evaluations": evaluations,
                }),
            );
            before_after_json(&mut doc, &before_x, &after_x);
            pretty(&doc)
        }
        Format::Table | Format::Csv => {
            let mut out = format!(
                "{}: {name} brings the largest |{channel}| in {}..{} Hz to {target_db} dB\n\n",
                project.label(base),
                num(band.0, 6),
                num(band.1, 6)
            );
            out.push_str(&format!(
                "  {name} = {}   (was {})\n",
                quantity_precise(value, dim),
                with_unit(start, dim)
            ));
            out.push_str(&format!(
                "  peak {:.6} dB at {} Hz, {evaluations} models solved\n",
                achieved_db,
                num(top.frequency_hz, 7)
            ));
            out.push_str(&before_after_table(
                name, dim, start, value, &channel, &before_x, &after_x,
            ));
            out
        }
    };
    args.out.write(inputs, &text)
}

/// `tune` answers with a table or JSON (one result, no rows).
const FORMS: &[Format] = &[Format::Table, Format::Json];

fn before_after_json(doc: &mut serde_json::Value, before: &[Extremum], after: &[Extremum]) {
    for (key, x) in [("before", before), ("after", after)] {
        doc[key] = serde_json::json!({
            "peaks": extrema_json(x, ExtremumKind::Peak),
            "notches": extrema_json(x, ExtremumKind::Notch),
        });
    }
}

fn before_after_table(
    name: &str,
    dim: Dim,
    start: f64,
    value: f64,
    channel: &str,
    before: &[Extremum],
    after: &[Extremum],
) -> String {
    let mut out = format!("\nbefore ({name} = {}), {channel}\n", with_unit(start, dim));
    out.push_str(&extrema_table(before, 2));
    out.push_str(&format!(
        "\nafter ({name} = {}), {channel}\n",
        with_unit(value, dim)
    ));
    out.push_str(&extrema_table(after, 2));
    out
}

/// Compiles the model with the param at a value, quietly; a failure as one line. The
/// value is passed as its SI value with the SI unit of `dim`, which the language reads
/// back bit-exactly.
fn builder<'p>(
    project: &'p Project,
    name: &'p str,
    dim: Dim,
) -> impl Fn(f64) -> Result<qcar::Model, String> + 'p {
    move |value: f64| {
        // Never through text that cannot hold it (`inf` would read back as a name).
        if !value.is_finite() {
            return Err("the search reached a value beyond the range of double precision".into());
        }
        let setting = Setting::value_of(
            "--param",
            name,
            name,
            quantity::si_text(value, dim),
            with_unit(value, dim),
        );
        project
            .compile(&[setting], false)
            .map(|l| l.model)
            .map_err(|f| match f {
                Failure::Usage(m) | Failure::Numerical(m) => m,
                Failure::Invalid => "the model does not compile".to_string(),
            })
    }
}

/// `--range LO..HI` (quantities: `0.1kg..2kg`, `0.1..2kg`) in SI, with its dimension.
/// Both ends are tried as overrides before the search, so a value the param refuses
/// (a bare number for a param in kg, a length for a mass) is a usage error at `--range`.
fn search_range(args: &TuneArgs, project: &Project) -> Result<Option<SiRange>, Failure> {
    let Some(text) = args.range.as_deref() else {
        return Ok(None);
    };
    let range = quantity::si_range(text).map_err(|why| {
        Failure::Usage(format!(
            "--range {text}: {why} (expected LO..HI, e.g. --range 0.1kg..2kg)"
        ))
    })?;
    let name = args.param.as_str();
    for v in [range.lo, range.hi] {
        let setting = Setting::value_of(
            "--range",
            text,
            name,
            quantity::si_text(v, range.dim),
            with_unit(v, range.dim),
        );
        project.check(&[setting])?;
    }
    Ok(Some(range))
}

/// The param's value in the model (the search's start) and its dimension.
fn start_value(
    args: &TuneArgs,
    base: &qcar::Model,
    range: Option<&SiRange>,
) -> Result<(f64, Dim), Failure> {
    let name = args.param.as_str();
    let (start, dim) = match base.param(name) {
        Some(p) => (p.value, p.dim),
        None => {
            // A component's param (`tire.k`) has no single value to start from.
            if range.is_none() || !name.contains('.') {
                let names: Vec<&str> = base.params.iter().map(|p| p.name.as_str()).collect();
                let hint = match suggest(name, names.iter().copied()) {
                    Some(s) => format!("did you mean `{s}`?"),
                    None if name.contains('.') => {
                        "a component's param needs --range LO..HI to search in".to_string()
                    }
                    None => format!("the model's params: {}", name_list(&names)),
                };
                return Err(Failure::Usage(format!("unknown param `{name}` ({hint})")));
            }
            let r = range.expect("checked above");
            (0.5 * (r.lo + r.hi), r.dim)
        }
    };
    if start == 0.0 && range.is_none() {
        return Err(Failure::Usage(format!(
            "`{name}` is 0, so there is no scale to search from: give --range LO..HI"
        )));
    }
    Ok((start, dim))
}

/// A value with ten significant digits, and its unit.
fn quantity_precise(value: f64, dim: Dim) -> String {
    let short = with_unit(value, dim);
    let unit = short.split_once(' ').map(|(_, u)| u);
    match unit {
        Some(u) => format!("{} {u}", num(value, 10)),
        None => num(value, 10),
    }
}
