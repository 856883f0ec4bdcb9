//! `qcar analyze`: the main job, a one-screen summary of a model and its responses.

use crate::emit::{Format, header, pretty, with_header};
use crate::load::load;
use crate::peaks::extrema_json;
use crate::peaks::{Digits, extrema_table_with};
use crate::text::num;
use crate::{AnalyzeArgs, Failure, PlotKind, Scale, SweepArgs};
use qcar::analysis::ExtremumKind;
use qcar::analysis::{ChannelRoots, EigenError, SEED_LIMIT, channel_extrema_seeded};
use qcar::model::{CoordKind, Model};
use std::f64::consts::TAU;

pub fn run(args: &AnalyzeArgs) -> Result<(), Failure> {
    let format = args.out.format("analyze", &[Format::Table, Format::Json])?;
    let loaded = load(&args.model)?;
    let model = &loaded.model;
    let inputs = loaded.sources.paths();
    // `--plot` and `-o` must not replace the model or an import (refused before any work).
    if let Some(path) = &args.plot {
        crate::output::refuse_inputs(std::slice::from_ref(path), &inputs)?;
    }
    args.out.refuse_inputs(&inputs)?;
    if let Err(e @ qcar::analysis::EigenError::SingularPencil { .. }) =
        qcar::analysis::check_regular(model)
    {
        return Err(crate::eigen::eigen_failure(
            &loaded,
            args.model.diagnostic_format,
            e,
        ));
    }
    crate::frf::check_reach(model, &model.sweep, &SweepArgs::default())?;
    let (text, doc) = report(model)?;
    match format {
        Format::Json => args.out.write(
            &inputs,
            &pretty(&with_header(header(model, &args.model.set), doc)),
        )?,
        Format::Table | Format::Csv => args.out.write(&inputs, &text)?,
    }
    if let Some(path) = &args.plot {
        // Every channel of the model, one curve each.
        let mut curves = Vec::new();
        for o in 0..model.outputs.len() {
            for i in 0..model.inputs.len() {
                let label = if model.inputs.len() > 1 {
                    format!("{} / {}", model.outputs[o].name, model.inputs[i].name)
                } else {
                    model.outputs[o].name.clone()
                };
                let sweep = SweepArgs::default();
                curves.push(crate::plot::curve(
                    model,
                    label,
                    o,
                    i,
                    &sweep,
                    PlotKind::Transmissibility,
                )?);
            }
        }
        let title = match &model.case {
            Some(case) => format!("{}@{case}", model.name),
            None => model.name.clone(),
        };
        let figure = crate::plot::Figure {
            title,
            kind: PlotKind::Transmissibility,
            scale: Scale::Db,
            y_label: if curves.len() == 1 {
                model.outputs[0].name.clone()
            } else {
                "T".into()
            },
            curves,
            size: (900, 600),
            wrap_phase: false,
        };
        crate::plot::write(&figure, path)?;
        crate::console::err(&format!("wrote {}\n", path.display()));
    }
    Ok(())
}

/// The summary as text, and as JSON for `--format json` (the same numbers, full precision).
pub fn report(model: &Model) -> Result<(String, serde_json::Value), Failure> {
    let mut doc = serde_json::Map::new();
    let mut out = String::new();
    out.push_str(&model.name);
    if let Some(d) = &model.description {
        out.push_str(&format!(": {d}"));
    }
    out.push('\n');
    if let Some(case) = &model.case {
        out.push_str(&format!("case {case}\n"));
    }
    let masses = model
        .coords
        .iter()
        .filter(|c| c.kind == CoordKind::Mass)
        .count();
    let nodes = model
        .coords
        .iter()
        .filter(|c| c.kind == CoordKind::Node)
        .count();
    out.push_str(&format!(
        "{} ({}, {}), {} prescribed; {}; {}; {}\n",
        count(model.n_free, "free coordinate"),
        if masses == 1 {
            "1 mass".to_string()
        } else {
            format!("{masses} masses")
        },
        count(nodes, "node"),
        model.n_prescribed(),
        count(model.elements.len(), "element"),
        count(model.inputs.len(), "input"),
        count(model.outputs.len(), "output"),
    ));
    out.push_str(&format!("sweep {}\n", model.sweep));
    doc.insert("description".into(), model.description.clone().into());
    doc.insert(
        "counts".into(),
        serde_json::json!({
            "free": model.n_free,
            "masses": masses,
            "nodes": nodes,
            "prescribed": model.n_prescribed(),
            "elements": model.elements.len(),
            "inputs": model.inputs.len(),
            "outputs": model.outputs.len(),
        }),
    );
    doc.insert("sweep".into(), crate::emit::sweep_json(&model.sweep));

    // A summary shows what it can: an analysis that cannot run says why in its place.
    // One reduction and one eigen-solution serve the poles and every channel's zeros.
    let mut system = qcar::analysis::EigenSystem::new(model);
    let mut modes_doc = serde_json::Value::Null;
    let poles = if model.n_free > qcar::analysis::DENSE_EIGEN_LIMIT {
        crate::lowest::analyze_sections(model, &mut out, &mut modes_doc)
    } else {
        dense_sections(model, &mut system, &mut out, &mut modes_doc)
    };
    doc.insert(
        "poles".into(),
        match &poles {
            Ok(p) => crate::eigen::poles_json(p)["poles"].take(),
            Err(e) => serde_json::json!({ "error": e.to_string() }),
        },
    );
    doc.insert("modes".into(), modes_doc);
    let mut channels = Vec::new();

    let frf = crate::frf::compute(model, &model.sweep)?;
    for r in &frf.responses {
        let mags: Vec<f64> = r.values.iter().map(|v| v.norm()).collect();
        out.push_str(&format!("\n{} / {}\n", r.output, r.input));
        let (o, i) = qcar::analysis::channel(model, &r.output, Some(&r.input))
            .map_err(|e| Failure::Numerical(e.to_string()))?;
        // The poles and zeros seed the peak search, as in `channel_extrema`.
        let mut seeds = ChannelRoots::default();
        let zero_report = match &mut system {
            Ok(sys) => sys.zero_report(o, i),
            Err(e) => Err(e.clone()),
        };
        let notes = zero_report
            .as_ref()
            .map(|r| crate::eigen::zero_notes(r, "  "))
            .unwrap_or_default();
        let zeros = zero_report.map(|r| r.zeros);
        if model.n_free <= SEED_LIMIT {
            seeds.poles = poles
                .as_ref()
                .ok()
                .map(|p| p.iter().map(|p| p.lambda).collect());
            seeds.zeros = match &zeros {
                Ok(z) => Some(z.iter().map(|z| z.s).collect()),
                Err(EigenError::IdenticallyZero) => Some(Vec::new()),
                Err(_) => None,
            };
        }
        let mut channel = serde_json::json!({
            "output": r.output,
            "input": r.input,
            "zeros": match &zeros {
                Ok(z) => crate::eigen::zeros_json("", "", z)["zeros"].take(),
                Err(EigenError::IdenticallyZero) => serde_json::json!([]),
                Err(e) => serde_json::json!({ "error": e.to_string() }),
            },
            "identically_zero": matches!(zeros, Err(EigenError::IdenticallyZero)),
        });
        match zeros {
            Ok(zeros) if zeros.is_empty() => out.push_str("  zeros: none\n"),
            Ok(zeros) => {
                let list: Vec<String> = zeros
                    .iter()
                    .map(|z| {
                        if z.s.norm() == 0.0 {
                            "0 Hz".to_string()
                        } else if z.s.im.abs() < 1e-9 * z.s.norm() {
                            format!("real, Re/2pi = {} Hz", num(z.s.re / TAU, 5))
                        } else {
                            let zeta = -z.s.re / z.s.norm();
                            let zeta = if zeta.abs() < 5e-4 { 0.0 } else { zeta };
                            format!("{} Hz (zeta {zeta:.3})", num(z.frequency_hz(), 5))
                        }
                    })
                    .collect();
                out.push_str(&format!("  zeros: {}\n", list.join(", ")));
            }
            Err(qcar::analysis::EigenError::IdenticallyZero) => {
                out.push_str("  zeros: the output does not respond to this input\n")
            }
            Err(e) => out.push_str(&format!("  zeros: not computed: {e}\n")),
        }
        out.push_str(&notes);
        let extrema = channel_extrema_seeded(model, o, i, &frf.frequency_hz, &seeds)
            .map_err(|e| Failure::Numerical(e.to_string()))?;
        let digits = Digits {
            frequency: 4,
            magnitude: 4,
            db: 1,
        };
        out.push_str(&extrema_table_with(&extrema, 2, digits));
        channel["notes"] = notes.lines().map(|l| l.trim()).collect::<Vec<_>>().into();
        channel["peaks"] = extrema_json(&extrema, ExtremumKind::Peak);
        channel["notches"] = extrema_json(&extrema, ExtremumKind::Notch);
        let end = |k: Option<usize>| match k {
            Some(k) => serde_json::json!({
                "frequency_hz": frf.frequency_hz[k],
                "magnitude": mags[k],
                "db": 20.0 * mags[k].log10(),
            }),
            None => serde_json::Value::Null,
        };
        let last = mags.len().checked_sub(1);
        channel["ends"] = serde_json::json!([end(last.map(|_| 0)), end(last)]);
        channels.push(channel);
        let ends = [
            (frf.frequency_hz.first(), mags.first()),
            (frf.frequency_hz.last(), mags.last()),
        ];
        let ends: Vec<String> = ends
            .into_iter()
            .filter_map(|(f, m)| {
                let (f, m) = (*f?, *m?);
                Some(format!(
                    "{} at {} Hz ({:.1} dB)",
                    num(m, 4),
                    num(f, 4),
                    20.0 * m.log10()
                ))
            })
            .collect();
        out.push_str(&format!("  at the sweep ends: {}\n", ends.join(", ")));
    }
    doc.insert("channels".into(), channels.into());
    Ok((out, serde_json::Value::Object(doc)))
}

/// `1 input`, `2 inputs`.
fn count(n: usize, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

/// The poles and modes sections by the dense solvers.
fn dense_sections(
    model: &Model,
    system: &mut Result<qcar::analysis::EigenSystem<'_>, qcar::analysis::EigenError>,
    out: &mut String,
    modes_doc: &mut serde_json::Value,
) -> Result<Vec<qcar::analysis::Pole>, qcar::analysis::EigenError> {
    out.push_str("\npoles (one of each pair, Im >= 0)\n");
    let report = match system {
        Ok(sys) => sys.pole_report(),
        Err(e) => Err(e.clone()),
    };
    let poles = report.map(|r| {
        for n in &r.notes {
            out.push_str(&format!("  note: {n}\n"));
        }
        r.poles
    });
    match &poles {
        Ok(poles) => out.push_str(
            &crate::eigen::poles_table(model, poles).unwrap_or_else(|_| "  (no shapes)\n".into()),
        ),
        Err(e) => out.push_str(&format!("  not computed: {e}\n")),
    }
    out.push_str("\nundamped modes\n");
    match qcar::analysis::modes(model) {
        Ok(modes) => {
            out.push_str(&crate::eigen::modes_table(model, &modes));
            *modes_doc = crate::eigen::modes_json(model, &modes)["modes"].take();
        }
        Err(e) => {
            out.push_str(&format!("  not computed: {e}\n"));
            *modes_doc = serde_json::json!({ "error": e.to_string() });
        }
    }
    poles
}
