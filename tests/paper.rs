//! The paper's models (Yilmaz, Hulbert & Kikuchi 2006) against closed forms and against
//! dense solves of the paper's own equations, written out here by hand.

mod common;

use common::paper::{five_dof_reference, golden_extrema};
use common::*;
use qcar::c64;
use qcar::model::ValueSource;
use std::f64::consts::TAU;

const I: c64 = c64 { re: 0.0, im: 1.0 };

fn c(re: f64) -> c64 {
    c64::new(re, 0.0)
}

/// Lever isolator: T = (1 - w^2/wz^2) / (1 - w^2/wp^2), wz and wp from the paper.
#[test]
fn lever_isolator_matches_its_closed_form() {
    let model = compile_model("models/paper/lever_isolator_sdof.qcar", None, &[]);
    let (m, mu, alpha) = (1.0, 0.001, 11.1);
    let k = m * (TAU * 1.0_f64).powi(2);
    let mis = mu * m;
    let wz2 = k / (mis * alpha * (alpha - 1.0));
    let wp2 = k / (m + mis * alpha * alpha);
    let frf = qcar::frequency_response(&model, &log_grid(0.01, 100.0, 400)).unwrap();
    let t = frf.response("T", "base").unwrap();
    for (f, v) in frf.frequency_hz.iter().zip(&t.values) {
        let w2 = (TAU * f).powi(2);
        let exact = (1.0 - w2 / wz2) / (1.0 - w2 / wp2);
        assert_close(*v, c(exact), 1e-9, 1e-12, &format!("T at {f} Hz"));
    }
    // T(inf) = mu alpha (alpha - 1) / (1 + mu alpha^2): the paper's 0.1 for these values.
    let t_inf = mu * alpha * (alpha - 1.0) / (1.0 + mu * alpha * alpha);
    assert!((t_inf - 0.1).abs() < 2e-3);
    let far = qcar_response(&model, "T", "base", 1e5);
    assert_close(far, c(t_inf), 1e-6, 0.0, "T far above resonance");
}

/// Lever isolator and its plain SDOF twin: the paper's bands 0.97 < r < 4.3 (better) and
/// 1.9 < r < 3.7 (at least twice better), checked at their inside and outside.
#[test]
fn lever_isolator_beats_plain_sdof_in_the_papers_band() {
    let lever = compile_model("models/paper/lever_isolator_sdof.qcar", None, &[]);
    let plain = compile_model("models/paper/sdof.qcar", None, &[]);
    let ratio = |r: f64| {
        let a = qcar_response(&lever, "T", "base", r).norm();
        let b = qcar_response(&plain, "T", "base", r).norm();
        assert_close(
            qcar_response(&plain, "T", "base", r),
            c(1.0 / (1.0 - r * r)),
            1e-10,
            0.0,
            "plain SDOF",
        );
        a / b
    };
    for r in [0.99, 1.5, 2.0, 3.0, 4.2] {
        assert!(ratio(r) < 1.0, "lever isolator should be better at r = {r}");
    }
    for r in [0.9, 4.5, 10.0] {
        assert!(ratio(r) > 1.0, "lever isolator should be worse at r = {r}");
    }
    for r in [2.0, 2.5, 3.0, 3.6] {
        assert!(ratio(r) < 0.5, "at least twice better at r = {r}");
    }
    for r in [1.8, 3.8] {
        assert!(ratio(r) > 0.5, "less than twice better at r = {r}");
    }
}

/// 2-DOF: x2/y from Cramer's rule on the paper's Eq. (1).
#[test]
fn quarter_car_2dof_matches_cramers_rule() {
    let model = compile_model("models/paper/quarter_car_2dof.qcar", None, &[]);
    let (ms, mus, ktr, ks, cs) = (454.0, 45.4, 176e3, 22e3, 2.2e3);
    for f in log_grid(0.1, 1000.0, 300) {
        let w = TAU * f;
        let s = c(ks) + I * (w * cs);
        let z11 = c(ktr - w * w * mus) + s;
        let z22 = s - c(w * w * ms);
        let det = z11 * z22 - s * s;
        let exact = c(ktr) * s / det;
        assert_close(
            qcar_response(&model, "T", "road", f),
            exact,
            1e-9,
            0.0,
            &format!("2-DOF at {f} Hz"),
        );
    }
}

/// 4-DOF: a dense solve of the paper's Eq. (3).
#[test]
fn quarter_car_4dof_matches_dense_solve_of_eq3() {
    let model = compile_model("models/paper/quarter_car_4dof.qcar", None, &[]);
    let (ms, mus, ktr, ks, cs, g) = (454.0, 45.4, 176e3, 22e3, 2.2e3, 0.1);
    let frf = qcar::frequency_response(&model, &log_grid(0.1, 1000.0, 300)).unwrap();
    for (f, v) in frf
        .frequency_hz
        .iter()
        .zip(&frf.response("T", "road").unwrap().values)
    {
        let w = TAU * f;
        let kt = c(3.0 * ktr) * c64::new(1.0, g);
        let s = c(ks) + I * (w * cs);
        // x1, x2 (tread), x3 (wheel), x4 (body)
        let z = vec![
            vec![c(-w * w * 0.02 * mus) + kt * 2.0, -kt, c(0.0), c(0.0)],
            vec![-kt, c(-w * w * 0.02 * mus) + kt * 2.0, -kt, c(0.0)],
            vec![c(0.0), -kt, c(-w * w * 0.96 * mus) + s + kt, -s],
            vec![c(0.0), c(0.0), -s, c(-w * w * ms) + s],
        ];
        let x = dense_solve(&z, &[kt, c(0.0), c(0.0), c(0.0)]);
        assert_close(*v, x[3], 1e-8, 0.0, &format!("4-DOF at {f} Hz"));
    }
}

const CASES: [(&str, f64, f64, f64); 4] = [
    ("fig8", 3.3, 0.5, 100.0),
    ("fig9", 2.17, 0.5, 100.0),
    ("fig10", 1.35, 0.5, 10.0),
    ("fig11", 2.3, 0.05, 4.0),
];

#[test]
fn antiresonant_5dof_matches_dense_solve_of_eq11_in_every_case() {
    for (case, alpha, mis, beta) in CASES {
        let model = compile_model("models/paper/antiresonant_5dof.qcar", Some(case), &[]);
        let frf = qcar::frequency_response(&model, &log_grid(0.1, 1000.0, 200)).unwrap();
        for (f, v) in frf
            .frequency_hz
            .iter()
            .zip(&frf.response("T", "road").unwrap().values)
        {
            let exact = five_dof_reference(alpha, mis, beta, *f);
            assert_close(*v, exact, 1e-7, 1e-14, &format!("{case} at {f} Hz"));
        }
    }
}

/// The body's response vanishes at wz = sqrt(kis / (mis alpha (alpha - 1))), whatever
/// the rest of the car does.
#[test]
fn antiresonant_5dof_has_its_zero_at_the_isolator_antiresonance() {
    for (case, alpha, mis, beta) in CASES {
        let model = compile_model("models/paper/antiresonant_5dof.qcar", Some(case), &[]);
        let kis = (1.0 + beta) * 22e3;
        let fz = (kis / (mis * alpha * (alpha - 1.0))).sqrt() / TAU;
        let at_zero = qcar_response(&model, "T", "road", fz).norm();
        let near = qcar_response(&model, "T", "road", fz * 1.05).norm();
        assert!(
            at_zero < 1e-8 * near,
            "{case}: |T({fz} Hz)| = {at_zero}, nearby {near}"
        );
    }
}

#[test]
fn cases_and_overrides_change_exactly_the_params_they_name() {
    let base = compile_model("models/paper/antiresonant_5dof.qcar", None, &[]);
    let fig10 = compile_model("models/paper/antiresonant_5dof.qcar", Some("fig10"), &[]);
    let set = compile_model(
        "models/paper/antiresonant_5dof.qcar",
        Some("fig10"),
        &[("ms", "500 kg"), ("mis", "50 g")],
    );
    for p in &base.params {
        let in_case = fig10.param(&p.name).unwrap();
        let in_set = set.param(&p.name).unwrap();
        let (case_value, case_source) = match p.name.as_str() {
            "alpha" => (1.35, ValueSource::Case),
            "mis" => (0.5, ValueSource::Case),
            "beta" => (10.0, ValueSource::Case),
            _ => (p.value, ValueSource::Default),
        };
        assert_eq!(
            (in_case.value, in_case.source),
            (case_value, case_source),
            "{}",
            p.name
        );
        let (set_value, set_source) = match p.name.as_str() {
            "ms" => (500.0, ValueSource::CommandLine),
            "mis" => (0.05, ValueSource::CommandLine),
            _ => (case_value, case_source),
        };
        assert!(
            (in_set.value - set_value).abs() < 1e-15,
            "{}: {} vs {set_value}",
            p.name,
            in_set.value
        );
        assert_eq!(in_set.source, set_source, "{}", p.name);
        assert_eq!(in_set.dim, p.dim, "{} keeps its dimension", p.name);
    }
    // The override reaches the matrices: the body's mass entry is the new ms.
    let body = set.coord_index("body").unwrap();
    let m_body: f64 = set
        .matrices
        .mass
        .triplet_iter()
        .filter(|t| t.row == body && t.col == body)
        .map(|t| *t.val)
        .sum();
    assert!(
        (m_body - (500.0 + 1.35 * 1.35 * 0.05)).abs() < 1e-12,
        "{m_body}"
    );
}

/// M, C, K are symmetric, and K times a rigid translation of every coordinate (inputs
/// included) is zero when no spring is grounded, as in every paper model.
#[test]
fn assembled_matrices_are_symmetric_and_rigid_translation_is_free() {
    for file in [
        "models/paper/quarter_car_2dof.qcar",
        "models/paper/quarter_car_4dof.qcar",
        "models/paper/lever_isolator_sdof.qcar",
        "models/paper/sdof.qcar",
        "models/paper/antiresonant_5dof.qcar",
    ] {
        let model = compile_model(file, None, &[]);
        let n = model.n_coords();
        let m = model.matrices.mass.to_dense();
        let cm = model.matrices.damping.to_dense();
        let k = model.matrices.stiffness.to_dense();
        for i in 0..n {
            let mut row_sum = c(0.0);
            for j in 0..n {
                assert_eq!(m[(i, j)], m[(j, i)], "{file}: M symmetric");
                assert_eq!(cm[(i, j)], cm[(j, i)], "{file}: C symmetric");
                assert_eq!(k[(i, j)], k[(j, i)], "{file}: K symmetric");
                row_sum += k[(i, j)];
            }
            assert!(
                row_sum.norm() <= 1e-9 * k[(i, i)].norm(),
                "{file}: (K 1)[{i}] = {row_sum}"
            );
        }
    }
}

/// The lever mass adds mis [a^2, -a(a-1); -a(a-1), (a-1)^2] on (body, base), as the paper
/// derives.
#[test]
fn lever_mass_term_is_the_papers() {
    let model = compile_model("models/paper/antiresonant_5dof.qcar", Some("fig9"), &[]);
    let (a, mis, ms) = (2.17, 0.5, 454.0);
    let (body, base) = (
        model.coord_index("body").unwrap(),
        model.coord_index("base").unwrap(),
    );
    let m = model.matrices.mass.to_dense();
    assert!((m[(body, body)] - (ms + mis * a * a)).abs() < 1e-12);
    assert!((m[(body, base)] + mis * a * (a - 1.0)).abs() < 1e-12);
    assert!((m[(base, base)] - mis * (a - 1.0).powi(2)).abs() < 1e-12);
}

/// Where `|T_lever| = c |T_plain|` for the undamped closed forms, with `x = r^2`:
/// `(1 - x/xz)(1 - x) = +-c (1 - x/xp)`, two quadratics in `x`. Their positive roots,
/// as `r`, sorted.
fn lever_crossings(c: f64) -> Vec<f64> {
    let (mu, alpha) = (0.001, 11.1);
    let xz = 1.0 / (mu * alpha * (alpha - 1.0));
    let xp = 1.0 / (1.0 + mu * alpha * alpha);
    let mut out = Vec::new();
    for sign in [1.0, -1.0] {
        // x^2/xz - x (1 + 1/xz) + 1 = sign c (1 - x/xp)
        let (a, b, c0) = (1.0 / xz, -(1.0 + 1.0 / xz) + sign * c / xp, 1.0 - sign * c);
        let d = b * b - 4.0 * a * c0;
        if d >= 0.0 {
            for x in [(-b - d.sqrt()) / (2.0 * a), (-b + d.sqrt()) / (2.0 * a)] {
                if x > 0.0 {
                    out.push(x.sqrt());
                }
            }
        }
    }
    out.sort_by(f64::total_cmp);
    out
}

fn band_edges(bands: &[qcar::analysis::Band]) -> Vec<f64> {
    bands.iter().flat_map(|b| [b.lo_hz, b.hi_hz]).collect()
}

/// `qcar compare`'s engine on the lever isolator and its plain twin: every band edge is a
/// crossing of the closed forms, to 1e-9, and no crossing is missed.
#[test]
fn compare_finds_the_papers_bands_and_their_exact_edges() {
    use qcar::analysis::{ChannelResponse, compare};
    let lever = compile_model("models/paper/lever_isolator_sdof.qcar", None, &[]);
    let plain = compile_model("models/paper/sdof.qcar", None, &[]);
    let mut a = ChannelResponse::new(&lever, 0, 0).unwrap();
    let mut b = ChannelResponse::new(&plain, 0, 0).unwrap();
    let grid = lever.sweep.frequencies_hz();
    let result = compare(&grid, |f| a.magnitude(f) / b.magnitude(f), 2.0);

    for (edges, c) in [
        (band_edges(&result.better), 1.0),
        (band_edges(&result.factor_bands), 0.5),
    ] {
        let exact = lever_crossings(c);
        assert_eq!(edges.len(), exact.len(), "c = {c}: {edges:?} vs {exact:?}");
        for (e, x) in edges.iter().zip(&exact) {
            assert!(
                (e / x - 1.0).abs() < 1e-9,
                "c = {c}: edge {e} vs closed form {x}"
            );
        }
    }
    // The paper's numbers: better for 0.97 < r < 4.3, twice as good for 1.9 < r < 3.7.
    let better = &result.better;
    assert_eq!(better.len(), 1);
    assert!((better[0].lo_hz - 0.97).abs() < 5e-3, "{better:?}");
    assert!((4.3..4.4).contains(&better[0].hi_hz), "{better:?}");
    // At least twice as good: around the plain SDOF's undamped resonance (r ~ 1), where
    // the paper does not look, and in its band 1.9 .. 3.7.
    let twice = &result.factor_bands;
    assert_eq!(twice.len(), 2, "{twice:?}");
    assert!(twice[0].lo_hz > 0.97 && twice[0].hi_hz < 1.1, "{twice:?}");
    assert!((twice[1].lo_hz - 1.9).abs() < 0.03 && (twice[1].hi_hz - 3.7).abs() < 0.04);
    // On the grid alone, the best ratio is at the lever's zero.
    let wz_hz = (1.0f64 / (0.001 * 11.1 * 10.1)).sqrt();
    let best = result.min_ratio.unwrap();
    assert!((best.frequency_hz / wz_hz - 1.0).abs() < 1e-8, "{best:?}");
    assert!(best.ratio < 1e-6);
    // With the exact poles and zeros, both models being undamped: the ratio is unbounded
    // at the lever's resonance 1 / sqrt(1 + mu alpha^2) Hz and 0 at the plain SDOF's 1 Hz.
    let exact =
        qcar::analysis::compare_channels((&lever, 0, 0), (&plain, 0, 0), &grid, 2.0).unwrap();
    let worst = exact.max_ratio.unwrap();
    let wp_hz = 1.0 / (1.0f64 + 0.001 * 11.1 * 11.1).sqrt();
    assert!(worst.ratio.is_infinite(), "{worst:?}");
    assert!((worst.frequency_hz / wp_hz - 1.0).abs() < 1e-9, "{worst:?}");
    let best = exact.min_ratio.unwrap();
    assert_eq!(best.ratio, 0.0, "{best:?}");
    assert!((best.frequency_hz - 1.0).abs() < 1e-9, "{best:?}");
}

/// `qcar peaks`' engine on the 5-DOF model in every case, against golden-section search on
/// the hand-written Eq. (11) (its own grid, its own solve).
#[test]
fn peaks_agree_with_an_independent_refined_search() {
    use qcar::analysis::{ExtremumKind, channel_extrema};
    for (case, alpha, mis, beta) in CASES {
        let model = compile_model("models/paper/antiresonant_5dof.qcar", Some(case), &[]);
        let grid = model.sweep.frequencies_hz();
        let ours = channel_extrema(&model, 0, 0, &grid).unwrap();
        let reference = golden_extrema(
            |f| five_dof_reference(alpha, mis, beta, f).norm(),
            0.1,
            1000.0,
            3001,
        );
        assert_eq!(
            ours.len(),
            reference.len(),
            "{case}: {ours:?} vs {reference:?}"
        );
        let top = ours.iter().map(|e| e.magnitude).fold(0.0, f64::max);
        for (e, &(f, m, peak)) in ours.iter().zip(&reference) {
            assert_eq!(e.kind == ExtremumKind::Peak, peak, "{case}: {e:?}");
            assert!(
                (e.frequency_hz / f - 1.0).abs() < 1e-6,
                "{case}: {e:?} vs reference {f} Hz"
            );
            assert!(
                (e.magnitude - m).abs() <= 1e-6 * m + 1e-12 * top,
                "{case}: {e:?} vs {m}"
            );
        }
    }
}

/// `qcar tune`'s engine: the lever ratio (and the isolator mass) that put the 5-DOF
/// model's zero on each tire resonance of the 4-DOF car, against the closed form
/// `alpha (alpha - 1) = kis / (mis w^2)`; and a pole of the lever isolator.
#[test]
fn tune_places_zeros_and_poles_at_the_closed_forms() {
    use qcar::analysis::{TuneTarget, poles, tune};
    let four = compile_model("models/paper/quarter_car_4dof.qcar", None, &[]);
    let mut tire: Vec<f64> = poles(&four)
        .unwrap()
        .iter()
        .map(|p| p.natural_frequency_hz())
        .filter(|&f| f > 50.0)
        .collect();
    tire.sort_by(f64::total_cmp);
    assert_eq!(tire.len(), 2, "{tire:?}");
    let path = "models/paper/antiresonant_5dof.qcar";
    let zero = TuneTarget::Zero {
        output: 0,
        input: 0,
    };
    for (case, start, mis, beta, target) in [
        ("fig8", 3.3, 0.5, 100.0, tire[0]),
        ("fig9", 2.17, 0.5, 100.0, tire[1]),
    ] {
        let build = |v: f64| {
            Ok(compile_model(
                path,
                Some(case),
                &[("alpha", &format!("{v:e}"))],
            ))
        };
        let tuned = tune(build, start, None, target, zero).unwrap();
        let kis = (1.0 + beta) * 22e3;
        let q = kis / (mis * (TAU * target).powi(2));
        let exact = 0.5 * (1.0 + (1.0 + 4.0 * q).sqrt());
        assert!(
            (tuned.value / exact - 1.0).abs() < 1e-6,
            "{case}: {tuned:?} vs {exact}"
        );
        assert!((tuned.achieved_hz / target - 1.0).abs() < 1e-9, "{tuned:?}");
    }
    // The isolator mass for a zero at 150 Hz under fig10's lever.
    let build = |v: f64| {
        Ok(compile_model(
            path,
            Some("fig10"),
            &[("mis", &format!("{v:e} kg"))],
        ))
    };
    let tuned = tune(build, 0.5, None, 150.0, zero).unwrap();
    let exact = (1.0 + 10.0) * 22e3 / ((TAU * 150.0).powi(2) * 1.35 * 0.35);
    assert!(
        (tuned.value / exact - 1.0).abs() < 1e-6,
        "{tuned:?} vs {exact}"
    );
    // The lever isolator's pole wp = w0 / sqrt(1 + mu alpha^2) at 0.9 Hz (w0 is 1 Hz).
    let lever = "models/paper/lever_isolator_sdof.qcar";
    let build = |v: f64| Ok(compile_model(lever, None, &[("alpha", &format!("{v:e}"))]));
    let tuned = tune(build, 11.1, Some((1.0, 30.0)), 0.9, TuneTarget::Pole).unwrap();
    let exact = ((1.0 / 0.81 - 1.0) / 0.001f64).sqrt();
    assert!(
        (tuned.value / exact - 1.0).abs() < 1e-6,
        "{tuned:?} vs {exact}"
    );
    // A target no value reaches is an error that says where the roots are.
    let build = |v: f64| Ok(compile_model(lever, None, &[("alpha", &format!("{v:e}"))]));
    let err = tune(build, 11.1, Some((2.0, 30.0)), 5.0, TuneTarget::Pole).unwrap_err();
    assert!(err.to_string().contains("no value"), "{err}");
}
