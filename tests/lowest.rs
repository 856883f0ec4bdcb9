//! The lowest modes and poles by the sparse shift-invert solvers (`lowest_modes`,
//! `lowest_poles`) against the dense solvers on moderate models (chain tires, massless
//! nodes with levers, inerters and `mass ... at`, a floating chain, hysteretic loss), and
//! a 5,000-mass fixed-free chain against its closed form.

mod common;

use common::{compile_model, compile_text_at};
use qcar::analysis::{self, Mode};
use qcar::c64;
use qcar::model::{CompileOptions, Model};
use std::f64::consts::PI;

fn chain_tire(n: usize) -> Model {
    compile_model(
        "models/tire/quarter_car_chain_tire.qcar",
        None,
        &[("N", &n.to_string())],
    )
}

fn compile(source: &str) -> Model {
    compile_text_at(
        "models/tire/generated.qcar",
        source,
        &CompileOptions::default(),
    )
    .unwrap_or_else(|d| panic!("{d:#?}"))
}

/// A chain tire under a quarter car whose suspension has a massless node with a lever, a
/// second node held by a spring and a damper and driven through an inerter, and a mass
/// that moves with a combination of coordinates.
fn levers(n: usize) -> Model {
    compile(&format!(
        r#"model levers "nodes, a lever, an inerter and a mass at a form"
import "../lib/tires.qcar"
input road
mass wheel = 43.6 kg
node base
node hub
mass body = 454 kg
use chain tire (n = {n}, m_total = 1.8 kg, k_total = 176 kN/m, loss = 0.1) (road, wheel)
spring susp (wheel, base) k = 22 kN/m
damper shock (wheel, base) c = 2.2 kN*s/m
spring iso (base, body) k = 2.2 MN/m
lever arm (base, body) ratio = 3.3, mass = 0.5 kg
spring hs (hub, wheel) k = 50 kN/m
damper hd (hub, body) c = 300 N*s/m
inerter hb (hub, road) b = 2 kg
mass ring = 0.3 kg at 0.5*wheel + 0.5*tire.m[3]
output T = body
"#
    ))
}

/// A free chain of `n` masses (a rigid-body mode at 0 Hz), driven by a force.
fn floating(n: usize, damped: bool) -> Model {
    let mut s = String::from("model floating \"a free chain\"\nforce F at x1\n");
    for i in 1..=n {
        s += &format!("mass x{i} = {} kg\n", 1.0 + 0.1 * (i % 3) as f64);
    }
    for i in 1..n {
        s += &format!("spring k{i} (x{i}, x{}) k = {} N/m\n", i + 1, 1000 + 37 * i);
    }
    if damped {
        s += "damper d1 (x3, x7) c = 3 N*s/m\n";
    }
    s += "output A = x1\n";
    compile(&s)
}

/// `|a - b| <= tol |b|`, with a message.
fn close(a: f64, b: f64, tol: f64, what: &str) {
    assert!(
        (a - b).abs() <= tol * b.abs(),
        "{what}: {a} against {b} (relative {:.2e})",
        (a - b).abs() / b.abs()
    );
}

/// The sparse modes against the dense ones: frequencies, modal masses, participations
/// and shapes (the angle between the two unit-modal-mass shapes).
fn check_modes(model: &Model, count: usize) {
    let dense = analysis::modes(model).unwrap();
    let sparse = analysis::lowest_modes(model, count).unwrap();
    assert_eq!(sparse.len(), count.min(dense.len()));
    let scale = dense[count - 1].frequency_hz;
    for (j, (s, d)) in sparse.iter().zip(&dense).enumerate() {
        if d.frequency_hz == 0.0 {
            assert!(
                s.frequency_hz <= 1e-6 * scale,
                "mode {j}: {}",
                s.frequency_hz
            );
            continue;
        }
        close(s.frequency_hz, d.frequency_hz, 1e-9, &format!("mode {j} f"));
        close(
            s.modal_mass,
            d.modal_mass,
            1e-6,
            &format!("mode {j} modal mass"),
        );
        let pmax = d.participation.iter().fold(0.0_f64, |a, p| a.max(p.abs()));
        for (a, b) in s.participation.iter().zip(&d.participation) {
            assert!(
                (a - b).abs() <= 1e-6 * pmax.max(1e-300),
                "mode {j}: {a} vs {b}"
            );
        }
        assert_shapes_parallel(model, s, d, j);
    }
}

fn assert_shapes_parallel(model: &Model, s: &Mode, d: &Mode, j: usize) {
    // phi_s^T M phi_d = +-1 for two unit-modal-mass shapes of one mode.
    let mut dot = 0.0;
    for t in model.matrices.mass.triplet_iter() {
        if t.row < model.n_free && t.col < model.n_free {
            dot += s.shape[t.row] * t.val * d.shape[t.col];
        }
    }
    assert!(
        (dot.abs() - 1.0).abs() < 1e-7,
        "mode {j}: shapes at angle, {dot}"
    );
}

/// The sparse lowest poles against the first `count` dense ones.
fn check_poles(model: &Model, count: usize) {
    let dense = analysis::poles(model).unwrap();
    let sparse = analysis::lowest_poles(model, count).unwrap();
    assert_eq!(
        sparse.poles.len(),
        count.min(dense.len()),
        "{:?}",
        sparse.poles
    );
    let scale = dense[count - 1].lambda.norm();
    for (j, (s, d)) in sparse.poles.iter().zip(&dense).enumerate() {
        let err = (s.lambda - d.lambda).norm();
        assert!(
            err <= 1e-9 * d.lambda.norm().max(1e-9 * scale),
            "pole {j}: {} against {} (relative {:.2e})",
            s.lambda,
            d.lambda,
            err / d.lambda.norm()
        );
    }
    // Each shape is a null vector of Z(s): |Z(s) x| small against its terms.
    for (p, x) in sparse.poles.iter().zip(&sparse.shapes) {
        let s = p.lambda;
        let n = model.n_free;
        let mut zx = vec![c64::new(0.0, 0.0); n];
        let mut size = vec![0.0; n];
        let mats = &model.matrices;
        let mut add = |row: usize, col: usize, v: c64| {
            if row < n && col < n {
                zx[row] += v * x[col];
                size[row] += (v * x[col]).norm();
            }
        };
        for t in mats.stiffness.triplet_iter() {
            add(t.row, t.col, *t.val);
        }
        for t in mats.damping.triplet_iter() {
            add(t.row, t.col, s * *t.val);
        }
        for t in mats.mass.triplet_iter() {
            add(t.row, t.col, s * s * *t.val);
        }
        let res: f64 = zx.iter().map(|z| z.norm()).fold(0.0, f64::max);
        let big: f64 = size.iter().copied().fold(0.0, f64::max);
        assert!(
            res <= 1e-8 * big,
            "pole {s}: residual {res:.2e} of {big:.2e}"
        );
    }
}

#[test]
fn chain_tire_modes_match_dense() {
    for n in [50, 120, 200] {
        check_modes(&chain_tire(n), 10);
    }
}

#[test]
fn chain_tire_poles_match_dense() {
    for n in [50, 100] {
        check_poles(&chain_tire(n), 8);
    }
}

#[test]
fn nodes_levers_and_inerters_match_dense() {
    let model = levers(40);
    check_modes(&model, 8);
    check_poles(&model, 8);
}

#[test]
fn floating_chain_matches_dense() {
    let model = floating(30, false);
    check_modes(&model, 6);
    check_poles(&model, 6);
    let model = floating(30, true);
    check_modes(&model, 6);
    check_poles(&model, 6);
}

#[test]
fn fewer_modes_than_asked_when_few_coordinates_carry_mass() {
    // 60 free coordinates of which 3 carry mass: 3 finite modes, whatever is asked.
    let mut s = String::from("model few \"three masses on a chain of nodes\"\ninput base\n");
    for i in 1..=60 {
        if i % 20 == 0 {
            s += &format!("mass x{i} = {} kg\n", i / 20);
        } else {
            s += &format!("node x{i}\n");
        }
    }
    s += "spring k1 (base, x1) k = 1000 N/m\n";
    for i in 2..=60 {
        s += &format!("spring k{i} (x{}, x{i}) k = {} N/m\n", i - 1, 1000 + i);
    }
    s += "output A = x60\n";
    let model = compile(&s);
    let dense = analysis::modes(&model).unwrap();
    assert_eq!(dense.len(), 3);
    let sparse = analysis::lowest_modes(&model, 10).unwrap();
    assert_eq!(
        sparse.len(),
        3,
        "{:?}",
        sparse.iter().map(|m| m.frequency_hz)
    );
    check_modes(&model, 3);
}

/// A uniform fixed-free chain of `n` equal masses `m` on `n` equal springs `k` has
/// `f_j = (1/pi) sqrt(k/m) sin((2j - 1) pi / (2 (2n + 1)))` and shapes
/// `phi_i = sin((2j - 1) i pi / (2n + 1))`.
#[test]
fn fixed_free_chain_of_5000_masses_is_the_closed_form() {
    let n = 5000;
    // The tire chain component between the road and a tip mass of the same size: n - 1
    // tread masses of m_total / (n - 1) and the tip, on n springs of n k_total.
    let model = compile(&format!(
        r#"model chain "fixed-free uniform chain"
import "../lib/tires.qcar"
input road
mass tip = 1 kg
use chain c (n = {n}, m_total = {} kg, k_total = {} N/m) (road, tip)
output T = tip
"#,
        n - 1,
        1000.0 / n as f64
    ));
    assert_eq!(model.n_free, n);
    let (k, m) = (1000.0_f64, 1.0_f64);
    let modes = analysis::lowest_modes(&model, 20).unwrap();
    assert_eq!(modes.len(), 20);
    let index = |name: &str| model.coord_index(name).unwrap();
    let order: Vec<usize> = (1..n)
        .map(|i| index(&format!("c.m[{i}]")))
        .chain([index("tip")])
        .collect();
    for (j, mode) in modes.iter().enumerate() {
        let q = (2 * j + 1) as f64;
        let exact = (k / m).sqrt() / PI * (q * PI / (2.0 * (2 * n + 1) as f64)).sin();
        close(mode.frequency_hz, exact, 1e-9, &format!("mode {j}"));
        // The shape, scaled to unit modal mass, against the sine.
        let sine: Vec<f64> = (1..=n)
            .map(|i| (q * i as f64 * PI / (2 * n + 1) as f64).sin())
            .collect();
        let norm = sine.iter().map(|v| v * v * m).sum::<f64>().sqrt();
        let sign = if mode.shape[order[0]] * sine[0] < 0.0 {
            -1.0
        } else {
            1.0
        };
        let worst = order
            .iter()
            .zip(&sine)
            .map(|(&c, s)| (sign * mode.shape[c] - s / norm).abs())
            .fold(0.0, f64::max);
        assert!(worst <= 1e-7 / norm, "mode {j}: shape off by {worst:.2e}");
    }
}

#[test]
fn lowest_poles_of_the_chain_are_its_damped_modes() {
    // Without damping and loss the poles are +-i w_j of the modes.
    let n = 300;
    let model = compile(&format!(
        r#"model chain "fixed-free uniform chain"
import "../lib/tires.qcar"
input road
mass tip = 1 kg
use chain c (n = {n}, m_total = {} kg, k_total = {} N/m) (road, tip)
output T = tip
"#,
        n - 1,
        1000.0 / n as f64
    ));
    let poles = analysis::lowest_poles(&model, 6).unwrap().poles;
    assert_eq!(poles.len(), 6);
    for (j, p) in poles.iter().enumerate() {
        let q = (2 * j + 1) as f64;
        let exact = 2.0 * 1000f64.sqrt() * (q * PI / (2.0 * (2 * n + 1) as f64)).sin();
        assert!(p.lambda.re.abs() <= 1e-9 * exact, "{p:?}");
        close(p.lambda.im, exact, 1e-9, &format!("pole {j}"));
    }
}
