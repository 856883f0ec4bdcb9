//! Issue 12, "What is wrong today", the eigen layer: one test (or one group) per bullet,
//! each checking the true answer from a closed form or from an independent reference
//! (`tests/reference/issue12_refs.py`: exact determinants and mpmath roots, or a Sturm
//! bisection at 40 digits), never qcar's own earlier output.

// The references are pasted as the script prints them, 17 significant digits.
#![allow(clippy::excessive_precision)]

mod cli;
mod common;

use cli::{qcar, stderr};
use common::{compile_model, compile_text_at};
use qcar::analysis::{self, Pole, Zero};
use qcar::c64;
use qcar::model::{CompileOptions, Model};
use std::f64::consts::TAU;

const DATA: &str = "tests/data/eigen/issue12";

fn lambdas(poles: &[Pole]) -> Vec<c64> {
    poles.iter().map(|p| p.lambda).collect()
}

fn zs(zeros: &[Zero]) -> Vec<c64> {
    zeros.iter().map(|z| z.s).collect()
}

/// Every expected root is matched by one computed root within `tol * max(|r|, floor)`,
/// and nothing else is computed.
#[track_caller]
fn assert_same_roots(what: &str, expected: &[c64], got: &[c64], tol: f64) {
    let scale = expected.iter().map(|r| r.norm()).fold(0.0, f64::max);
    let mut used = vec![false; got.len()];
    let mut problems = Vec::new();
    for r in expected {
        let best = got
            .iter()
            .enumerate()
            .filter(|(j, _)| !used[*j])
            .min_by(|a, b| (a.1 - r).norm().total_cmp(&(b.1 - r).norm()));
        match best {
            Some((j, c)) if (c - r).norm() <= tol * r.norm().max(1e-6 * scale) => used[j] = true,
            Some((_, c)) => problems.push(format!(
                "missing {r} (nearest {c}, relative error {:.2e})",
                (c - r).norm() / r.norm()
            )),
            None => problems.push(format!("missing {r}")),
        }
    }
    for (j, c) in got.iter().enumerate() {
        if !used[j] {
            problems.push(format!("extra {c}"));
        }
    }
    assert!(
        problems.is_empty(),
        "{what}: {}\n  expected {expected:?}\n  got      {got:?}",
        problems.join("; ")
    );
}

// ---- "Wrong poles on massless coordinates that carry inertia" -------------------------

#[test]
fn massless_coordinates_with_inertia_and_dampers_have_the_true_poles() {
    // 60-digit roots of det(s^2 M + s C + K) (issue12_refs.py): 8 finite roots, f_n
    // 0.33136 Hz (real), 0.79432, 2.16171, 8.91584 Hz (pairs), 239.60 Hz (real).
    let expected = [
        c64::new(-2.0820025623358274, 0.0),
        c64::new(-0.044641526132132994, 4.9906704387932768),
        c64::new(-0.032892256169246188, 13.582412940570375),
        c64::new(-0.8492794585994414, 56.013407091360953),
        c64::new(-1505.4627532608301, 0.0),
    ];
    let model = compile_model(&format!("{DATA}/massless_inertia_6dof.qcar"), None, &[]);
    let poles = analysis::poles(&model).expect("poles");
    assert_same_roots("poles", &expected, &lambdas(&poles), 1e-8);
    let fn_hz: Vec<f64> = poles.iter().map(|p| p.natural_frequency_hz()).collect();
    for (got, want) in fn_hz
        .iter()
        .zip([0.33136, 0.79432, 2.16171, 8.91584, 239.60])
    {
        assert!((got - want).abs() < 1e-5 * want, "{fn_hz:?}");
    }
}

// ---- "Wrong modes at 1,000 DOF" ----------------------------------------------------------

// More than 60 s in the dev profile, with today's code and with the rewrite of 18:48
// (the test binary is unoptimised): run it with `cargo test --test eigen_issue12 --
// --ignored`, or in release.
#[test]
#[ignore = "slow: 1000 DOF"]
fn chain_tire_at_1000_dof_has_the_true_lowest_modes() {
    // K - w^2 M of the chain is tridiagonal: a Sturm-count bisection at 40 digits
    // (issue12_refs.py) gives 1.0439122213891509 and 10.659812509920658 Hz. (scipy's dense
    // eigh agrees to 2.4e-7 and 3.5e-8: the pencil's stiffness spread of ~1e10 limits
    // any dense double-precision solver to about that on the lowest mode.)
    let model = compile_model(
        "models/tire/quarter_car_chain_tire.qcar",
        None,
        &[("N", "999")],
    );
    assert_eq!(model.n_free, 1000);
    let modes = analysis::modes(&model).expect("modes at 1000 DOF");
    assert_eq!(modes.len(), 1000);
    for (k, want) in [1.0439122213891509, 10.659812509920658]
        .into_iter()
        .enumerate()
    {
        let got = modes[k].frequency_hz;
        assert!(
            (got - want).abs() <= 1e-6 * want,
            "mode {k}: {got} Hz, expected {want} Hz"
        );
    }
}

// ---- "Scale dependence" --------------------------------------------------------------------

/// A base-excited SDOF with m, c, k all times `factor`: T = (k + c s) / (m s^2 + c s + k)
/// does not depend on the factor; its pole is -c/2m + i sqrt(k/m - (c/2m)^2), its zero -k/c.
fn scaled_sdof(factor: f64) -> Model {
    let (m, c, k) = (1.0 * factor, 4.0 * factor, 1e4 * factor);
    let source = format!(
        "input u\nmass x = {m:e}\nspring s (u, x) k = {k:e}\ndamper d (u, x) c = {c:e}\noutput T = x\n"
    );
    qcar::compile_str(&source, &CompileOptions::default()).expect("compiles")
}

fn check_scale(factor: f64) {
    let model = scaled_sdof(factor);
    let (m, c, k) = (1.0, 4.0, 1e4);
    let pole = c64::new(-c / (2.0 * m), (k / m - (c / (2.0 * m)).powi(2)).sqrt());
    let poles = analysis::poles(&model).expect("poles");
    assert_same_roots(
        &format!("poles at scale {factor:e}"),
        &[pole],
        &lambdas(&poles),
        1e-10,
    );
    let zeros = analysis::zeros(&model, 0, 0).expect("zeros");
    assert_same_roots(
        &format!("zeros at scale {factor:e}"),
        &[c64::new(-k / c, 0.0)],
        &zs(&zeros),
        1e-10,
    );
    let modes = analysis::modes(&model).expect("modes");
    assert_eq!(modes.len(), 1);
    let fn_hz = (k / m).sqrt() / TAU;
    assert!(
        (modes[0].frequency_hz - fn_hz).abs() <= 1e-10 * fn_hz,
        "{modes:?}"
    );
    let freqs = [0.5, 5.0, 15.9, 50.0, 400.0];
    let frf = qcar::frequency_response(&model, &freqs).expect("frf");
    for (i, f) in freqs.iter().enumerate() {
        let s = c64::new(0.0, TAU * f);
        let want = (c64::new(k, 0.0) + s * c) / (s * s * m + s * c + k);
        let got = frf.response("T", "u").unwrap().values[i];
        assert!(
            (got - want).norm() <= 1e-10 * want.norm(),
            "T at {f} Hz, scale {factor:e}: {got} vs {want}"
        );
    }
}

#[test]
fn scale_1e12_gives_the_same_poles_zero_and_frf() {
    check_scale(1e12);
}

#[test]
fn scale_1e200_gives_the_same_poles_zero_and_frf() {
    check_scale(1e200);
}

#[test]
fn scale_1e_minus_200_gives_the_same_poles_zero_and_frf() {
    check_scale(1e-200);
}

// ---- "Missed zeros" ------------------------------------------------------------------------

#[test]
fn light_lever_isolator_antiresonance_is_reported() {
    // alpha = 1.35, mis = 5 g: the isolator's zero sqrt(kis / (mis alpha (alpha - 1))),
    // 4881 Hz with the default beta = 100 (kis = 101 * 22 kN/m).
    let model = compile_model(
        "models/paper/antiresonant_5dof.qcar",
        None,
        &[("alpha", "1.35"), ("mis", "5 g")],
    );
    let value = |name: &str| {
        model
            .params
            .iter()
            .chain(&model.lets)
            .find(|p| p.name == name)
            .unwrap_or_else(|| panic!("{name}"))
            .value
    };
    let (kis, mis, alpha) = (value("kis"), value("mis"), value("alpha"));
    assert_eq!((mis, alpha), (0.005, 1.35));
    let fz = (kis / (mis * alpha * (alpha - 1.0))).sqrt() / TAU;
    assert!((fz - 4881.0).abs() < 1.0, "{fz}");
    let (o, i) = analysis::channel(&model, "T", Some("road")).unwrap();
    let zeros = analysis::zeros(&model, o, i).expect("zeros");
    assert!(
        zeros
            .iter()
            .any(|z| (z.frequency_hz() - fz).abs() <= 1e-6 * fz),
        "no zero at {fz} Hz among {zeros:?}"
    );
}

#[test]
fn far_real_zeros_inside_the_cutoff_are_reported() {
    // The 2-DOF quarter car's only zero is the suspension corner -ks/cs. With cs made
    // small it lies at R times the network's frequency scale sqrt(|K_ff|_F / |M_ff|_F),
    // R = 1e3, 1e4, 1e5: far, but well inside the documented 1e8 cutoff.
    let (mus, ms, ktr, ks): (f64, f64, f64, f64) = (45.4, 454.0, 176e3, 22e3);
    let k_norm = ((ktr + ks).powi(2) + 3.0 * ks * ks).sqrt();
    let m_norm = (mus * mus + ms * ms).sqrt();
    let gamma = (k_norm / m_norm).sqrt();
    for ratio in [1e3, 1e4, 1e5] {
        let cs = ks / (ratio * gamma);
        let model = compile_model(
            "models/paper/quarter_car_2dof.qcar",
            None,
            &[("cs", &format!("{cs:e} N*s/m"))],
        );
        let zeros = analysis::zeros(&model, 0, 0).expect("zeros");
        assert_same_roots(
            &format!("zeros with the corner at {ratio:e} gamma"),
            &[c64::new(-ks / cs, 0.0)],
            &zs(&zeros),
            1e-8,
        );
    }
}

#[test]
fn zeros_next_to_poles_are_reported_for_every_coupling() {
    // x1/u of two damped oscillators coupled by eps: T = (k1 + c1 s) Z22 / det, so the
    // zeros are -k1/c1 = -200 and the root of Z22 = m2 s^2 + c2 s + k2 + eps, which sits
    // next to x2's resonance (1e-9..1e-15 relative for eps = 1e-2..1e-5). The closed form
    // agrees with the exact pencil's roots (issue12_refs.py) to 1e-80.
    let (m2, c2, k2) = (1.0, 0.01, 300.0);
    for eps in [1e-2, 1e-3, 1e-4, 1e-5] {
        let model = compile_model(
            &format!("{DATA}/coupled_oscillators.qcar"),
            None,
            &[("eps", &format!("{eps:e} N/m"))],
        );
        let zero = c64::new(
            -c2 / (2.0 * m2),
            (4.0 * m2 * (k2 + eps) - c2 * c2).sqrt() / (2.0 * m2),
        );
        let report = analysis::zero_report(&model, 0, 0).expect("zeros");
        // The pair's separation is about 8e-6 eps^2 (relative). Down to 1e-13 a double
        // computation resolves it and the zero must be reported (flagged as a nearly
        // cancelled pair); below, qcar must say it found a pair that cancels to within
        // round-off, at the right place, and not drop it silently.
        let separation = 8.3e-6 * eps * eps;
        if separation >= 1e-13 {
            assert_same_roots(
                &format!("zeros with eps = {eps:e}"),
                &[c64::new(-200.0, 0.0), zero],
                &zs(&report.zeros),
                1e-8,
            );
            assert!(
                report
                    .near_pole
                    .iter()
                    .any(|n| (n.zero - zero).norm() <= 1e-8 * zero.norm()),
                "eps = {eps:e}: the nearly cancelled pair is not flagged: {report:?}"
            );
        } else {
            let listed = report
                .zeros
                .iter()
                .map(|z| z.s)
                .chain(report.cancelled.iter().map(|c| c.zero));
            assert!(
                listed
                    .into_iter()
                    .any(|z| (z - zero).norm() <= 1e-8 * zero.norm()),
                "eps = {eps:e}: the pair at the zero {zero} is neither a zero nor a cancelled pair: {report:?}"
            );
        }
    }
}

// ---- "Singular pencils not refused" --------------------------------------------------------

/// The library refuses the model: it does not compile, or its poles are an error.
fn refused_by_the_library(file: &str) {
    let source = common::read_model(file);
    if let Ok(model) = compile_text_at(file, &source, &CompileOptions::default()) {
        let poles = analysis::poles(&model);
        assert!(poles.is_err(), "{file}: poles {poles:?}");
    }
}

/// `qcar ARGS FILE` exits 2 with an error at the line that declares the offending node.
#[track_caller]
fn refused_by_the_cli(args: &[&str], file: &str, line: usize) {
    let mut all = args.to_vec();
    all.push(file);
    all.extend(["--diagnostic-format", "short"]);
    let out = qcar(&all);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "qcar {all:?}: stderr {err}");
    let name = file.rsplit('/').next().unwrap();
    assert!(
        err.lines()
            .any(|l| l.contains(&format!("{name}:{line}:")) && l.contains("error")),
        "qcar {all:?}: no error at {name}:{line}: {err}"
    );
}

#[test]
fn a_lone_node_is_refused() {
    let file = format!("{DATA}/lone_node.qcar");
    refused_by_the_library(&file);
    refused_by_the_cli(&["poles"], &file, 3);
    refused_by_the_cli(&["modes"], &file, 3);
}

#[test]
fn a_dangling_node_is_refused() {
    let file = format!("{DATA}/dangling_node.qcar");
    refused_by_the_library(&file);
    refused_by_the_cli(&["poles"], &file, 5);
    refused_by_the_cli(&["zeros", "--output", "y"], &file, 5);
    refused_by_the_cli(
        &["frf", "--from", "1", "--to", "2", "--points", "2"],
        &file,
        5,
    );
}

// ---- "Passive networks with unstable poles" --------------------------------------------------

#[test]
fn ill_conditioned_passive_networks_have_no_unstable_pole() {
    // Exact-determinant references (issue12_refs.py).
    for (file, expected) in [
        (
            "passive_a.qcar",
            [
                c64::new(-0.00011906324371962038, 3.3076892430102647),
                c64::new(-0.42716796911025373, 19.527497319585158),
                c64::new(-1.2986144235201718e-5, 436.69896656546945),
                c64::new(-0.00067460032093840231, 598.91891673978439),
                c64::new(-2.5587436010812124e-17, 259114.06472160202),
            ],
        ),
        (
            "passive_b.qcar",
            [
                c64::new(-2.342449439739946e-11, 0.13479495860406935),
                c64::new(-0.54828171908601023, 149.82828955719121),
                c64::new(-5.6965395713681094, 14606.174416261333),
                c64::new(-31032.068745853064, 93399.485505859489),
                c64::new(-39.379567054543542, 100575.36605119741),
            ],
        ),
    ] {
        let model = compile_model(&format!("{DATA}/{file}"), None, &[]);
        let poles = analysis::poles(&model).expect("poles");
        let unstable: Vec<&Pole> = poles.iter().filter(|p| p.lambda.re > 0.0).collect();
        assert!(
            unstable.is_empty(),
            "{file}: a passive network with poles in Re s > 0: {unstable:?}"
        );
        assert_same_roots(file, &expected, &lambdas(&poles), 1e-8);
    }
}
