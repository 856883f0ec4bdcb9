//! `qcar poles`, `qcar zeros`, `qcar modes`: tables for people (Hz, damping ratio, the
//! dominant mass) and JSON for other tools (rad/s for `re`, `im`; Hz where the key says so).

use crate::diagnostics::print_diagnostics;
use crate::emit::{Format, header, pretty, with_header};
use crate::load::{Loaded, load};
use crate::text::{num, table};
use crate::{DiagnosticFormat, EigenArgs, Failure, ZerosArgs};
use qcar::analysis::{self, Mode, Pole, Zero, ZeroReport};
use qcar::model::Model;
use qcar::syntax::{Diagnostic, name_list};
use std::f64::consts::TAU;

pub fn numerical(e: analysis::EigenError) -> Failure {
    match e {
        analysis::EigenError::UnknownChannel(m) => Failure::Usage(m),
        other => Failure::Numerical(other.to_string()),
    }
}

/// The diagnostic of a singular network, at the line that declared the first coordinate
/// that moves freely.
pub fn singular_diagnostic(model: &Model, coords: &[usize]) -> Option<Diagnostic> {
    let first = *coords.first()?;
    let names = name_list(
        coords
            .iter()
            .map(|&i| format!("`{}`", model.coords[i].name)),
    );
    Some(
        Diagnostic::error(
            model.coords[first].span,
            format!(
                "the network is singular: {names} can move with nothing resisting (no mass, damper or spring acts along that motion), so det(s^2 M + s C + K) vanishes for every s and no pole, zero or response exists",
            ),
        )
        .with_hint(
            "tie the coordinate to the network with a spring (to ground or to another coordinate), give it a mass, or remove it",
        ),
    )
}

/// An eigen-analysis failure: a singular network is the model's fault (exit 2, at the
/// declaring line); the rest are numerical (exit 1).
pub fn eigen_failure(
    loaded: &Loaded,
    format: DiagnosticFormat,
    e: analysis::EigenError,
) -> Failure {
    if let analysis::EigenError::SingularPencil { coords } = &e
        && let Some(d) = singular_diagnostic(&loaded.model, coords)
    {
        print_diagnostics(&loaded.sources, &[d], format);
        return Failure::Invalid;
    }
    numerical(e)
}

fn warn(notes: &[String]) {
    for n in notes {
        crate::console::warn(n);
    }
}

pub fn run_poles(args: &EigenArgs) -> Result<(), Failure> {
    let format = args.out.format("poles", FORMS)?;
    if let Some(k) = args.lowest {
        return crate::lowest::run_poles(args, format, k);
    }
    let loaded = load(&args.model)?;
    args.out.refuse_inputs(&loaded.sources.paths())?;
    let model = &loaded.model;
    let report = analysis::pole_report(model)
        .map_err(|e| eigen_failure(&loaded, args.model.diagnostic_format, e))?;
    warn(&report.notes);
    let poles = report.poles;
    let text = match format {
        Format::Json => pretty(&with_header(
            header(model, &args.model.set),
            poles_json(&poles),
        )),
        Format::Csv => poles_csv(&poles),
        Format::Table => poles_table(model, &poles)?,
    };
    args.out.write(&loaded.sources.paths(), &text)
}

/// The forms of `poles`, `zeros` and `modes`.
pub const FORMS: &[Format] = &[Format::Table, Format::Csv, Format::Json];

/// One row a pole: `re_rad_s,im_rad_s,natural_frequency_hz,damped_frequency_hz,damping_ratio`.
pub fn poles_csv(poles: &[Pole]) -> String {
    let mut out =
        String::from("re_rad_s,im_rad_s,natural_frequency_hz,damped_frequency_hz,damping_ratio\n");
    for p in poles {
        out.push_str(&format!(
            "{:e},{:e},{:e},{:e},{:e}\n",
            p.lambda.re,
            p.lambda.im,
            p.natural_frequency_hz(),
            p.damped_frequency_hz(),
            p.damping_ratio()
        ));
    }
    out
}

/// One row a zero: `output,input,re_rad_s,im_rad_s,frequency_hz`.
fn zeros_csv(output: &str, input: &str, zeros: &[Zero]) -> String {
    let mut out = String::from("output,input,re_rad_s,im_rad_s,frequency_hz\n");
    for z in zeros {
        out.push_str(&format!(
            "{output},{input},{:e},{:e},{:e}\n",
            z.s.re,
            z.s.im,
            z.frequency_hz()
        ));
    }
    out
}

/// One row a mode: `frequency_hz,modal_mass` and one `shape_COORD` column a coordinate.
pub fn modes_csv(model: &Model, modes: &[Mode]) -> String {
    let mut out = String::from("frequency_hz,modal_mass");
    let n = modes.first().map_or(0, |m| m.shape.len());
    for c in model.coords.iter().take(n) {
        out.push_str(&format!(",shape_{}", c.name));
    }
    out.push('\n');
    for m in modes {
        out.push_str(&format!("{:e},{:e}", m.frequency_hz, m.modal_mass));
        for v in &m.shape {
            out.push_str(&format!(",{v:e}"));
        }
        out.push('\n');
    }
    out
}

pub fn run_zeros(args: &ZerosArgs) -> Result<(), Failure> {
    let format = args.out.format("zeros", FORMS)?;
    let loaded = load(&args.model)?;
    args.out.refuse_inputs(&loaded.sources.paths())?;
    let model = &loaded.model;
    // An unknown output is a usage error with a hint, before the channel is looked up.
    crate::frf::check_outputs(model, std::slice::from_ref(&args.output))?;
    let (o, i) =
        analysis::channel(model, &args.output, args.input.as_deref()).map_err(numerical)?;
    let (output, input) = (&model.outputs[o].name, &model.inputs[i].name);
    // An output that this input cannot move is an answer, not a failure.
    let (report, identically_zero) = match analysis::zero_report(model, o, i) {
        Ok(report) => (report, false),
        Err(analysis::EigenError::IdenticallyZero) => (ZeroReport::default(), true),
        Err(e) => return Err(eigen_failure(&loaded, args.model.diagnostic_format, e)),
    };
    let zeros = &report.zeros;
    let text = match format {
        Format::Json => {
            let mut doc = with_header(
                header(model, &args.model.set),
                zeros_json(output, input, zeros),
            );
            doc["identically_zero"] = identically_zero.into();
            let pair = |n: &analysis::NearPair| {
                serde_json::json!({
                    "zero": { "re": n.zero.re, "im": n.zero.im, "frequency_hz": n.zero.norm() / TAU },
                    "pole": { "re": n.pole.re, "im": n.pole.im, "frequency_hz": n.pole.norm() / TAU },
                    "separation": n.separation,
                })
            };
            doc["cancelled"] = report.cancelled.iter().map(pair).collect::<Vec<_>>().into();
            doc["near_pole"] = report.near_pole.iter().map(pair).collect::<Vec<_>>().into();
            pretty(&doc)
        }
        Format::Csv => zeros_csv(output, input, zeros),
        Format::Table if identically_zero => format!(
            "{output} does not respond to {input}: the transfer function is identically zero\n"
        ),
        Format::Table => format!(
            "zeros of {output} / {input}\n{}{}",
            zeros_table(zeros),
            zero_notes(&report, "  ")
        ),
    };
    args.out.write(&loaded.sources.paths(), &text)
}

/// Lines on the cancelled and nearly cancelled pole-zero pairs of a channel.
pub fn zero_notes(report: &ZeroReport, indent: &str) -> String {
    let mut out = String::new();
    let mut near = report.near_pole.clone();
    near.sort_by(|a, b| a.zero.norm().total_cmp(&b.zero.norm()));
    for n in &near {
        out.push_str(&format!(
            "{indent}note: the zero at {} Hz and the pole at {} Hz nearly cancel (relative separation {:.1e}): that mode barely shows in this channel, and the zero's place is that sensitive\n",
            num(n.zero.norm() / TAU, 6),
            num(n.pole.norm() / TAU, 6),
            n.separation,
        ));
    }
    if !report.cancelled.is_empty() {
        let list: Vec<String> = report
            .cancelled
            .iter()
            .map(|n| {
                format!(
                    "{} Hz (separation {:.1e})",
                    num(n.zero.norm() / TAU, 5),
                    n.separation
                )
            })
            .collect();
        out.push_str(&format!(
            "{indent}cancelled pole-zero pairs (closer than {:.0e}, relative: a mode this input does not excite or this output does not see, or one coupled so weakly that double precision cannot tell): {}\n",
            analysis::CANCEL_TOL,
            list.join(", ")
        ));
    }
    out
}

pub fn run_modes(args: &EigenArgs) -> Result<(), Failure> {
    let format = args.out.format("modes", FORMS)?;
    if let Some(k) = args.lowest {
        return crate::lowest::run_modes(args, format, k);
    }
    let loaded = load(&args.model)?;
    args.out.refuse_inputs(&loaded.sources.paths())?;
    let model = &loaded.model;
    let modes = analysis::modes(model)
        .map_err(|e| eigen_failure(&loaded, args.model.diagnostic_format, e))?;
    let text = match format {
        Format::Json => pretty(&with_header(
            header(model, &args.model.set),
            modes_json(model, &modes),
        )),
        Format::Csv => modes_csv(model, &modes),
        Format::Table => modes_table(model, &modes),
    };
    args.out.write(&loaded.sources.paths(), &text)
}

pub fn poles_json(poles: &[Pole]) -> serde_json::Value {
    let list: Vec<serde_json::Value> = poles
        .iter()
        .map(|p| {
            serde_json::json!({
                "re": p.lambda.re,
                "im": p.lambda.im,
                "natural_frequency_hz": p.natural_frequency_hz(),
                "damped_frequency_hz": p.damped_frequency_hz(),
                "damping_ratio": p.damping_ratio(),
            })
        })
        .collect();
    serde_json::json!({ "poles": list })
}

pub fn zeros_json(output: &str, input: &str, zeros: &[Zero]) -> serde_json::Value {
    let list: Vec<serde_json::Value> = zeros
        .iter()
        .map(
            |z| serde_json::json!({ "re": z.s.re, "im": z.s.im, "frequency_hz": z.frequency_hz() }),
        )
        .collect();
    serde_json::json!({ "output": output, "input": input, "zeros": list })
}

pub fn modes_json(model: &Model, modes: &[Mode]) -> serde_json::Value {
    let list: Vec<serde_json::Value> = modes
        .iter()
        .map(|m| {
            let shape: serde_json::Map<String, serde_json::Value> = m
                .shape
                .iter()
                .enumerate()
                .map(|(i, v)| (model.coords[i].name.clone(), (*v).into()))
                .collect();
            let participation: serde_json::Map<String, serde_json::Value> = m
                .participation
                .iter()
                .zip(&model.inputs)
                .map(|(p, i)| (i.name.clone(), (*p).into()))
                .collect();
            let energy: serde_json::Map<String, serde_json::Value> = m
                .kinetic_energy_fraction
                .iter()
                .map(|(e, f)| (model.elements[*e].name.clone(), (*f).into()))
                .collect();
            serde_json::json!({
                "frequency_hz": m.frequency_hz,
                "shape": shape,
                "modal_mass": m.modal_mass,
                "participation": participation,
                "kinetic_energy_fraction": energy,
            })
        })
        .collect();
    serde_json::json!({ "modes": list })
}

/// `f [Hz]`, damping ratio, `Re/2pi`, `Im/2pi` and the dominant mass of each pole.
pub fn poles_table(model: &Model, poles: &[Pole]) -> Result<String, Failure> {
    let mut rows = Vec::new();
    let shapes = analysis::pole_shapes(model, poles).map_err(numerical)?;
    for (p, shape) in poles.iter().zip(shapes) {
        let dominant = analysis::dominant_mass(model, &shape)
            .map_or("-".to_string(), |e| model.elements[e].name.clone());
        rows.push(vec![
            num(p.natural_frequency_hz(), 4),
            num(p.damped_frequency_hz(), 4),
            format!(
                "{:.4}",
                if p.damping_ratio().abs() < 5e-5 {
                    0.0
                } else {
                    p.damping_ratio()
                }
            ),
            num(p.lambda.re / TAU, 4),
            dominant,
        ]);
    }
    if rows.is_empty() {
        return Ok("  no poles\n".into());
    }
    Ok(table(
        &["f_n [Hz]", "f_d [Hz]", "zeta", "Re/2pi [Hz]", "dominant"],
        &rows,
        2,
    ))
}

pub fn zeros_table(zeros: &[Zero]) -> String {
    if zeros.is_empty() {
        return "  no finite zeros\n".into();
    }
    let rows: Vec<Vec<String>> = zeros
        .iter()
        .map(|z| {
            vec![
                num(z.frequency_hz(), 5),
                num(z.s.re / TAU, 4),
                num(z.s.im / TAU, 5),
            ]
        })
        .collect();
    table(&["f [Hz]", "Re/2pi [Hz]", "Im/2pi [Hz]"], &rows, 2)
}

pub fn modes_table(model: &Model, modes: &[Mode]) -> String {
    if modes.is_empty() {
        return "  no modes\n".into();
    }
    let mut header = vec![
        "f [Hz]".to_string(),
        "modal mass [kg]".to_string(),
        "dominant".to_string(),
        "energy".to_string(),
    ];
    header.extend(
        model
            .inputs
            .iter()
            .map(|i| format!("participation {}", i.name)),
    );
    let rows: Vec<Vec<String>> = modes
        .iter()
        .map(|m| {
            let (dominant, share) = m
                .kinetic_energy_fraction
                .iter()
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .map_or(("-".to_string(), 0.0), |(e, f)| {
                    (model.elements[*e].name.clone(), *f)
                });
            let mut row = vec![
                num(m.frequency_hz, 5),
                num(m.modal_mass, 4),
                dominant,
                format!("{:.0} %", 100.0 * share),
            ];
            row.extend(m.participation.iter().map(|p| num(*p, 4)));
            row
        })
        .collect();
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    table(&header, &rows, 2)
}
