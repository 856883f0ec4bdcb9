//! `qcar tune`: the value of one param that puts a zero of a channel (or a pole of the
//! model) at a target frequency, with the channel's peaks before and after.

use crate::frf::{pick_channel, sweep_from_args};
use crate::load::Project;
use crate::peaks::{extrema_json, extrema_table};
use crate::text::{num, quantity};
use crate::{Failure, TableFormat, TuneArgs};
use qcar::analysis::{ExtremumKind, TuneTarget, channel_extrema, tune};
use qcar::model::units::Dim;
use qcar::syntax::suggest;

pub fn run(args: &TuneArgs) -> Result<(), Failure> {
    let project = Project::open(
        &args.model.model,
        args.model.case.as_deref(),
        &args.model.set,
        args.model.diagnostic_format,
    )?;
    let base = project.load()?.model;
    let (o, i) = pick_channel(&base, &args.channel)?;
    let (target_hz, target, noun) = match (args.zero_at, args.pole_at) {
        (Some(f), _) => (
            f,
            TuneTarget::Zero {
                output: o,
                input: i,
            },
            "zero",
        ),
        (None, Some(f)) => (f, TuneTarget::Pole, "pole"),
        (None, None) => unreachable!("clap requires --zero-at or --pole-at"),
    };
    let name = args.param.as_str();
    let range = args.range.as_deref().map(parse_range).transpose()?;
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
                    None => format!("the model's params: {}", names.join(", ")),
                };
                return Err(Failure::Usage(format!("unknown param `{name}` ({hint})")));
            }
            let (lo, hi) = range.expect("checked above");
            (0.5 * (lo + hi), Dim::Free)
        }
    };
    if start == 0.0 && range.is_none() {
        return Err(Failure::Usage(format!(
            "`{name}` is 0, so there is no scale to search from: give --range LO..HI"
        )));
    }
    let build = |value: f64| {
        project
            .compile(&[(name.to_string(), format!("{value:e}"))], false)
            .map(|l| l.model)
            .map_err(|f| match f {
                Failure::Usage(m) | Failure::Numerical(m) => m,
                Failure::Invalid => "the model does not compile".to_string(),
            })
    };
    let tuned = tune(build, start, range, target_hz, target)
        .map_err(|e| Failure::Numerical(format!("cannot put a {noun} at {target_hz} Hz: {e}")))?;
    let after = build(tuned.value).map_err(Failure::Numerical)?;
    let sweep = sweep_from_args(base.sweep, &args.sweep)?;
    let grid = sweep.frequencies_hz();
    let extrema = |m: &qcar::Model| {
        channel_extrema(m, o, i, &grid).map_err(|e| Failure::Numerical(e.to_string()))
    };
    let (before_x, after_x) = (extrema(&base)?, extrema(&after)?);
    let channel = format!("{} / {}", base.outputs[o].name, base.inputs[i].name);
    let text = match args.format {
        TableFormat::Json => {
            let mut doc = serde_json::json!({
                "param": name,
                "value": tuned.value,
                "start": start,
            });
            doc[format!("{noun}_hz")] = tuned.achieved_hz.into();
            doc["target_hz"] = target_hz.into();
            doc["channel"] = channel.into();
            doc["evaluations"] = tuned.evaluations.into();
            for (key, x) in [("before", &before_x), ("after", &after_x)] {
                doc[key] = serde_json::json!({
                    "peaks": extrema_json(x, ExtremumKind::Peak),
                    "notches": extrema_json(x, ExtremumKind::Notch),
                });
            }
            serde_json::to_string_pretty(&doc).expect("JSON values serialise") + "\n"
        }
        TableFormat::Table => {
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
                quantity(start, dim)
            ));
            out.push_str(&format!(
                "  {noun} at {} Hz (relative error {:.1e}), {} models solved\n",
                num(tuned.achieved_hz, 10),
                (tuned.achieved_hz / target_hz - 1.0).abs(),
                tuned.evaluations
            ));
            out.push_str(&format!(
                "\nbefore ({name} = {}), {channel}\n",
                quantity(start, dim)
            ));
            out.push_str(&extrema_table(&before_x, 2));
            out.push_str(&format!(
                "\nafter ({name} = {}), {channel}\n",
                quantity(tuned.value, dim)
            ));
            out.push_str(&extrema_table(&after_x, 2));
            out
        }
    };
    crate::emit(&text)
}

/// A value with ten significant digits, and its unit.
fn quantity_precise(value: f64, dim: Dim) -> String {
    let short = quantity(value, dim);
    let unit = short.split_once(' ').map(|(_, u)| u);
    match unit {
        Some(u) => format!("{} {u}", num(value, 10)),
        None => num(value, 10),
    }
}

/// `LO..HI` in SI values.
fn parse_range(text: &str) -> Result<(f64, f64), Failure> {
    let bad = || {
        Failure::Usage(format!(
            "--range {text}: expected LO..HI with numbers (SI values), e.g. --range 1.5..5"
        ))
    };
    let (lo, hi) = text.split_once("..").ok_or_else(bad)?;
    let lo: f64 = lo.trim().parse().map_err(|_| bad())?;
    let hi: f64 = hi.trim().parse().map_err(|_| bad())?;
    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
        return Err(bad());
    }
    Ok((lo, hi))
}
