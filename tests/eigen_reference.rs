//! Poles, zeros, modes and the frequency response of the 60-digit reference corpus.
//!
//! `tests/data/eigen/net_*.qcar` are random small networks (1..7 free coordinates) that use
//! every element kind in every position: massless nodes that get inertia only through
//! inerters, levers and `mass ... at`, forms with coefficients, grounded and one-terminal
//! elements, dampers and inerters to inputs, hysteretic springs, force inputs, and outputs
//! of every kind; plus copies with every coefficient scaled by 1e-150..1e150 and copies
//! scaled in time. Next to each one, a JSON of its reference answers, computed by
//! `tests/reference/make_corpus.py` from the script's own assembly of M, C, K in exact
//! rational arithmetic (exact determinants, mpmath roots at 80 digits; see the script).
//!
//! Every model is checked for: the same roots as the reference (none missing, none extra),
//! each to `1e-8 * max(|ref|, 1e-6 * scale)` with `scale` the largest root of the model;
//! the undamped modes to the same tolerance on w^2; the frequency response to 1e-9 relative. The
//! roots that the physical-half convention leaves ambiguous (the recorded margin is below
//! 1e-6 in magnitude) may be reported or not. All failures are collected and reported in
//! one message.

mod common;

use qcar::analysis::{self, EigenError};
use qcar::c64;
use qcar::model::{CompileOptions, Model};
use serde_json::Value;
use std::collections::BTreeMap;
use std::f64::consts::TAU;
use std::path::PathBuf;

const ROOT_TOL: f64 = 1e-8;
const FRF_TOL: f64 = 1e-9;
/// A reference root whose margin is smaller than this may be reported or not.
const AMBIGUOUS: f64 = 1e-6;

struct RefRoot {
    s: c64,
    margin: f64,
}

fn num(v: &Value) -> f64 {
    v.as_str()
        .expect("numbers are strings")
        .parse()
        .expect("a decimal")
}

fn roots(v: &Value) -> Vec<RefRoot> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|r| RefRoot {
            s: c64::new(num(&r[0]), num(&r[1])),
            margin: num(&r[2]),
        })
        .collect()
}

fn corpus() -> Vec<PathBuf> {
    let dir = common::repo_root().join("tests/data/eigen");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.extension().is_some_and(|e| e == "json")
                && p.file_name().unwrap().to_string_lossy().starts_with("net_")
        })
        .collect();
    files.sort();
    files
}

/// Matches computed roots against the reference, nearest pairs first. Returns a
/// description of every missing, extra or inaccurate root (empty when all agree).
fn compare_roots(reference: &[RefRoot], computed: &[c64], scale: f64) -> Vec<String> {
    let tol = |r: c64| ROOT_TOL * r.norm().max(1e-6 * scale);
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (i, r) in reference.iter().enumerate() {
        for (j, c) in computed.iter().enumerate() {
            pairs.push(((c - r.s).norm() / tol(r.s), i, j));
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut ref_used = vec![false; reference.len()];
    let mut got_used = vec![false; computed.len()];
    let mut problems = Vec::new();
    for (ratio, i, j) in pairs {
        if ref_used[i] || got_used[j] || ratio > 1.0 {
            continue;
        }
        ref_used[i] = true;
        got_used[j] = true;
    }
    for (i, r) in reference.iter().enumerate() {
        if !ref_used[i] && r.margin.abs() >= AMBIGUOUS {
            // The nearest unmatched computed root, to show how far off it is.
            let near = computed
                .iter()
                .enumerate()
                .filter(|(j, _)| !got_used[*j])
                .min_by(|a, b| (a.1 - r.s).norm().total_cmp(&(b.1 - r.s).norm()));
            problems.push(match near {
                Some((_, c)) => format!(
                    "missing {} (nearest unmatched {}, relative error {:.2e})",
                    r.s,
                    c,
                    (c - r.s).norm() / r.s.norm().max(1e-6 * scale)
                ),
                None => format!("missing {}", r.s),
            });
        }
    }
    for (j, c) in computed.iter().enumerate() {
        if !got_used[j] {
            problems.push(format!("extra {c}"));
        }
    }
    problems
}

fn show(roots: &[c64]) -> String {
    let v: Vec<String> = roots.iter().map(|r| format!("{r}")).collect();
    format!("[{}]", v.join(", "))
}

fn show_ref(roots: &[RefRoot]) -> String {
    show(&roots.iter().map(|r| r.s).collect::<Vec<_>>())
}

#[derive(Default)]
struct Tally {
    models: usize,
    failed: BTreeMap<&'static str, usize>,
    messages: Vec<String>,
}

impl Tally {
    fn fail(&mut self, check: &'static str, model: &str, what: String) {
        self.messages.push(format!("{model}: {check}: {what}"));
    }
}

fn check_model(json_path: &PathBuf, tally: &mut Tally) {
    let reference: Value =
        serde_json::from_str(&std::fs::read_to_string(json_path).unwrap()).unwrap();
    let file = reference["model"].as_str().unwrap().to_string();
    let source = std::fs::read_to_string(json_path.with_file_name(&file)).unwrap();
    let model: Model = match qcar::compile_str(&source, &CompileOptions::default()) {
        Ok(m) => m,
        Err(d) => {
            tally.fail("compile", &file, format!("{d:?}"));
            *tally.failed.entry("compile").or_default() += 1;
            return;
        }
    };
    tally.models += 1;
    let ref_poles = roots(&reference["poles"]);
    let mut scale = ref_poles.iter().map(|r| r.s.norm()).fold(0.0, f64::max);
    for z in reference["zeros"].as_object().unwrap().values() {
        for r in roots(&z["roots"]) {
            scale = scale.max(r.s.norm());
        }
    }
    let mut failed: BTreeMap<&'static str, bool> = BTreeMap::new();

    // poles
    match analysis::poles(&model) {
        Ok(p) => {
            let got: Vec<c64> = p.iter().map(|p| p.lambda).collect();
            let problems = compare_roots(&ref_poles, &got, scale);
            if !problems.is_empty() {
                failed.insert("poles", true);
                tally.fail(
                    "poles",
                    &file,
                    format!(
                        "{}\n    expected {}\n    got      {}",
                        problems.join("; "),
                        show_ref(&ref_poles),
                        show(&got)
                    ),
                );
            }
        }
        Err(e) => {
            failed.insert("poles", true);
            tally.fail("poles", &file, format!("error: {e}"));
        }
    }

    // zeros, every channel
    for (key, z) in reference["zeros"].as_object().unwrap() {
        let (out, inp) = key.split_once('/').unwrap();
        let (o, i) = analysis::channel(&model, out, Some(inp)).unwrap();
        let identically_zero = z["identically_zero"].as_bool().unwrap();
        let ref_zeros = roots(&z["roots"]);
        let scale = ref_zeros.iter().map(|r| r.s.norm()).fold(scale, f64::max);
        match (analysis::zeros(&model, o, i), identically_zero) {
            (Err(EigenError::IdenticallyZero), true) => {}
            (Ok(got), true) => {
                failed.insert("zeros", true);
                tally.fail(
                    "zeros",
                    &file,
                    format!(
                        "{key}: the channel is identically zero, got zeros {}",
                        show(&got.iter().map(|z| z.s).collect::<Vec<_>>())
                    ),
                );
            }
            (Ok(got), false) => {
                let got: Vec<c64> = got.iter().map(|z| z.s).collect();
                let problems = compare_roots(&ref_zeros, &got, scale);
                if !problems.is_empty() {
                    failed.insert("zeros", true);
                    tally.fail(
                        "zeros",
                        &file,
                        format!(
                            "{key}: {}\n    expected {}\n    got      {}",
                            problems.join("; "),
                            show_ref(&ref_zeros),
                            show(&got)
                        ),
                    );
                }
            }
            (Err(e), _) => {
                failed.insert("zeros", true);
                tally.fail(
                    "zeros",
                    &file,
                    format!(
                        "{key}: error: {e} (expected {})",
                        if identically_zero {
                            "identically zero".to_string()
                        } else {
                            show_ref(&ref_zeros)
                        }
                    ),
                );
            }
        }
    }

    // undamped modes
    let ref_modes: Vec<f64> = reference["modes_hz"]
        .as_array()
        .unwrap()
        .iter()
        .map(num)
        .collect();
    match analysis::modes(&model) {
        Ok(m) => {
            let mut got: Vec<f64> = m.iter().map(|m| m.frequency_hz).collect();
            got.sort_by(f64::total_cmp);
            // Compared as eigenvalues w^2 = (2 pi f)^2 of (Re K, M), with the roots' rule:
            // 1e-8 relative (5e-9 in f), and a floor of 1e-6 of the largest for a
            // rigid-body mode, whose f = sqrt(w^2) / 2 pi magnifies rounding.
            let w2 = |f: f64| (TAU * f).powi(2);
            let top = ref_modes.iter().map(|f| w2(*f)).fold(0.0, f64::max);
            let ok = got.len() == ref_modes.len()
                && got
                    .iter()
                    .zip(&ref_modes)
                    .all(|(g, r)| (w2(*g) - w2(*r)).abs() <= ROOT_TOL * w2(*r).max(1e-6 * top));
            if !ok {
                failed.insert("modes", true);
                tally.fail(
                    "modes",
                    &file,
                    format!("expected {ref_modes:?} Hz\n    got      {got:?} Hz"),
                );
            }
        }
        Err(e) => {
            failed.insert("modes", true);
            tally.fail(
                "modes",
                &file,
                format!("error: {e} (expected {ref_modes:?} Hz)"),
            );
        }
    }

    // frequency response
    let frf = reference["frf"].as_array().unwrap();
    let mut freqs: Vec<f64> = frf.iter().map(|e| num(&e["f_hz"])).collect();
    freqs.sort_by(f64::total_cmp);
    freqs.dedup();
    if !freqs.is_empty() {
        match qcar::frequency_response(&model, &freqs) {
            Ok(resp) => {
                for e in frf {
                    let f = num(&e["f_hz"]);
                    let k = freqs.iter().position(|x| *x == f).unwrap();
                    let (out, inp) = e["channel"].as_str().unwrap().split_once('/').unwrap();
                    let want = c64::new(num(&e["re"]), num(&e["im"]));
                    let got = resp.response(out, inp).unwrap().values[k];
                    let err = (got - want).norm() / want.norm();
                    if err.is_nan() || err > FRF_TOL {
                        failed.insert("frf", true);
                        tally.fail(
                            "frf",
                            &file,
                            format!(
                                "{out}/{inp} at {f} Hz (w = {:.6e} rad/s): expected {want}, got {got} \
                                 (relative error {err:.2e})",
                                TAU * f
                            ),
                        );
                    }
                }
            }
            Err(e) => {
                failed.insert("frf", true);
                tally.fail("frf", &file, format!("error: {e:?}"));
            }
        }
    }
    for (check, _) in failed {
        *tally.failed.entry(check).or_default() += 1;
    }
}

#[test]
fn poles_zeros_modes_and_frf_agree_with_the_60_digit_corpus() {
    let files = corpus();
    assert!(files.len() >= 150, "the corpus has {} models", files.len());
    let mut tally = Tally::default();
    for f in &files {
        check_model(f, &mut tally);
    }
    let summary: Vec<String> = ["compile", "poles", "zeros", "modes", "frf"]
        .iter()
        .map(|c| format!("{c}: {} failing", tally.failed.get(c).copied().unwrap_or(0)))
        .collect();
    let summary = format!(
        "{} corpus models checked; {}",
        tally.models,
        summary.join(", ")
    );
    eprintln!("{summary}");
    assert!(
        tally.messages.is_empty(),
        "{summary}\n\n{}\n\n{summary}",
        tally.messages.join("\n")
    );
}
