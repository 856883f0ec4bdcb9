//! `qcar poles --lowest K`, `qcar modes --lowest K`, and the lowest modes and poles that
//! `analyze` shows above the dense limit: the sparse shift-invert solvers of
//! `qcar::analysis::lowest_poles` / `lowest_modes`, on any model size.

use crate::eigen::{modes_csv, modes_json, modes_table, numerical, poles_csv, poles_json};
use crate::emit::{Format, header, pretty, with_header};
use crate::load::load;
use crate::text::{num, table};
use crate::{EigenArgs, Failure};
use qcar::analysis::{self, LowestPoles, Mode};
use qcar::model::Model;
use std::f64::consts::TAU;

/// What the tables say of the method.
const POLES_METHOD: &str = "shift-invert Krylov-Schur (Arnoldi) on a sparse LU of Z(sigma)";
const MODES_METHOD: &str =
    "shift-invert Krylov-Schur (Lanczos) on a sparse Cholesky of K - sigma M";

fn check_count(k: usize) -> Result<(), Failure> {
    if k == 0 {
        return Err(Failure::Usage(
            "--lowest needs a count of at least 1".into(),
        ));
    }
    Ok(())
}

pub fn run_poles(args: &EigenArgs, format: Format, k: usize) -> Result<(), Failure> {
    check_count(k)?;
    let loaded = load(&args.model)?;
    args.out.refuse_inputs(&loaded.sources.paths())?;
    let model = &loaded.model;
    let found = analysis::lowest_poles(model, k).map_err(numerical)?;
    let text = match format {
        Format::Json => {
            let mut doc = with_header(header(model, &args.model.set), poles_json(&found.poles));
            doc["lowest"] = k.into();
            doc["method"] = POLES_METHOD.into();
            pretty(&doc)
        }
        Format::Csv => poles_csv(&found.poles),
        Format::Table => format!(
            "the {} poles of smallest |s| (one of each pair, Im >= 0), by {POLES_METHOD}\n{}",
            found.poles.len(),
            poles_table(model, &found)
        ),
    };
    args.out.write(&loaded.sources.paths(), &text)
}

pub fn run_modes(args: &EigenArgs, format: Format, k: usize) -> Result<(), Failure> {
    check_count(k)?;
    let loaded = load(&args.model)?;
    args.out.refuse_inputs(&loaded.sources.paths())?;
    let model = &loaded.model;
    let modes = analysis::lowest_modes(model, k).map_err(numerical)?;
    let text = match format {
        Format::Json => {
            let mut doc = with_header(header(model, &args.model.set), modes_json(model, &modes));
            doc["lowest"] = k.into();
            doc["method"] = MODES_METHOD.into();
            pretty(&doc)
        }
        Format::Csv => modes_csv(model, &modes),
        Format::Table => format!(
            "the {} lowest undamped modes, by {MODES_METHOD}\n{}",
            modes.len(),
            modes_table(model, &modes)
        ),
    };
    args.out.write(&loaded.sources.paths(), &text)
}

/// As `eigen::poles_table`, with the shapes the sparse solver returned.
fn poles_table(model: &Model, found: &LowestPoles) -> String {
    if found.poles.is_empty() {
        return "  no poles\n".into();
    }
    let rows: Vec<Vec<String>> = found
        .poles
        .iter()
        .zip(&found.shapes)
        .map(|(p, shape)| {
            let dominant = analysis::dominant_mass(model, shape)
                .map_or("-".to_string(), |e| model.elements[e].name.clone());
            let zeta = p.damping_ratio();
            vec![
                num(p.natural_frequency_hz(), 4),
                num(p.damped_frequency_hz(), 4),
                format!("{:.4}", if zeta.abs() < 5e-5 { 0.0 } else { zeta }),
                num(p.lambda.re / TAU, 4),
                dominant,
            ]
        })
        .collect();
    table(
        &["f_n [Hz]", "f_d [Hz]", "zeta", "Re/2pi [Hz]", "dominant"],
        &rows,
        2,
    )
}

/// `analyze`'s poles and modes sections for a model above the dense limit: the lowest
/// `ANALYZE_LOWEST` of each, and a line that says so. Returns the poles.
pub fn analyze_sections(
    model: &Model,
    out: &mut String,
    modes_doc: &mut serde_json::Value,
) -> Result<Vec<analysis::Pole>, analysis::EigenError> {
    let k = analysis::ANALYZE_LOWEST;
    let note = format!(
        "  {} free coordinates is above the dense limit ({}): the lowest {k} only, by a sparse\n  shift-invert solver (as `--lowest {k}`)\n",
        model.n_free,
        analysis::DENSE_EIGEN_LIMIT
    );
    out.push_str("\npoles (one of each pair, Im >= 0)\n");
    out.push_str(&note);
    let poles = analysis::lowest_poles(model, k);
    match &poles {
        Ok(found) => out.push_str(&poles_table(model, found)),
        Err(e) => out.push_str(&format!("  not computed: {e}\n")),
    }
    out.push_str("\nundamped modes\n");
    out.push_str(&note);
    let modes: Result<Vec<Mode>, _> = analysis::lowest_modes(model, k);
    match modes {
        Ok(modes) => {
            out.push_str(&modes_table(model, &modes));
            *modes_doc = modes_json(model, &modes)["modes"].take();
        }
        Err(e) => {
            out.push_str(&format!("  not computed: {e}\n"));
            *modes_doc = serde_json::json!({ "error": e.to_string() });
        }
    }
    poles.map(|found| found.poles)
}
