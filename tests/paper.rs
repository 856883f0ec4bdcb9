//! The paper's models (Yilmaz, Hulbert & Kikuchi 2006) against closed forms and against
//! dense solves of the paper's own equations, written out here by hand.

mod common;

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

/// The 5-DOF model's equations (11), written out for one case.
fn five_dof_reference(alpha: f64, mis: f64, beta: f64, f: f64) -> c64 {
    let (ms, mus, ktr, g) = (454.0, 45.4, 176e3, 0.1);
    let ks = (1.0 + 1.0 / beta) * 22e3;
    let kis = (1.0 + beta) * 22e3;
    let cs = (1.0 + 1.0 / beta) * 2.2e3;
    let w = TAU * f;
    let w2 = w * w;
    let kt = c(3.0 * ktr) * c64::new(1.0, g);
    let s = c(ks) + I * (w * cs);
    let a = alpha;
    // x1, x2 (tread), x3 (wheel), x4 (lever base), x5 (body)
    let z = vec![
        vec![c(-w2 * 0.02 * mus) + kt * 2.0, -kt, c(0.0), c(0.0), c(0.0)],
        vec![-kt, c(-w2 * 0.02 * mus) + kt * 2.0, -kt, c(0.0), c(0.0)],
        vec![c(0.0), -kt, c(-w2 * 0.96 * mus) + s + kt, -s, c(0.0)],
        vec![
            c(0.0),
            c(0.0),
            -s,
            c(-w2 * (a - 1.0).powi(2) * mis + kis) + s,
            c(w2 * a * (a - 1.0) * mis - kis),
        ],
        vec![
            c(0.0),
            c(0.0),
            c(0.0),
            c(w2 * a * (a - 1.0) * mis - kis),
            c(-w2 * (ms + a * a * mis) + kis),
        ],
    ];
    dense_solve(&z, &[kt, c(0.0), c(0.0), c(0.0), c(0.0)])[4]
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
        &[("ms", "500"), ("mis", "50 g")],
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
