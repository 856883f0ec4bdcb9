//! Components, loops and imports: a chain written with `component`/`for`/`import` is
//! the same network as the chain written flat, and its physics matches closed forms.

mod common;

use common::{compile_model, compile_text_at};
use qcar::c64;
use qcar::model::{CompileOptions, Model};
use std::f64::consts::{PI, TAU};

/// The quarter car on an `n`-segment tire chain, every statement written out.
fn flat_quarter_car(n: usize) -> String {
    let mut s = String::from(
        "param ms = 454 kg\nparam mus = 45.4 kg\nparam ktr = 176 kN/m\nparam gamma = 0.1\n\
         param ks = 22 kN/m\nparam cs = 2.2 kN*s/m\ninput road\nmass wheel = 0.96 * mus\nmass body = ms\n",
    );
    for i in 1..n {
        s.push_str(&format!("mass t{i} = 0.04 * mus / {}\n", n - 1));
    }
    let node = |i: usize| {
        if i == 0 {
            "road".to_string()
        } else if i == n {
            "wheel".to_string()
        } else {
            format!("t{i}")
        }
    };
    for i in 1..=n {
        s.push_str(&format!(
            "spring k{i} ({}, {}) k = {n} * ktr, loss = gamma\n",
            node(i - 1),
            node(i)
        ));
    }
    s.push_str("spring susp (wheel, body) k = ks\ndamper shock (wheel, body) c = cs\noutput T = body\noutput W = wheel\n");
    s
}

fn with_component(n: usize) -> String {
    format!(
        "import \"../lib/tires.qcar\"\nparam ms = 454 kg\nparam mus = 45.4 kg\nparam ktr = 176 kN/m\nparam gamma = 0.1\n\
         param ks = 22 kN/m\nparam cs = 2.2 kN*s/m\ninput road\nmass wheel = 0.96 * mus\nmass body = ms\n\
         use chain tire (n = {n}, m_total = 0.04 * mus, k_total = ktr, loss = gamma) (road, wheel)\n\
         spring susp (wheel, body) k = ks\ndamper shock (wheel, body) c = cs\noutput T = body\noutput W = wheel\n"
    )
}

fn compile_at(text: &str) -> Model {
    compile_text_at("models/tire/test.qcar", text, &CompileOptions::default())
        .unwrap_or_else(|d| panic!("{d:#?}\n{text}"))
}

/// Sorted dense entries, coordinates named so that the two numberings compare.
fn spectrum(model: &Model) -> Vec<f64> {
    let mut freqs: Vec<f64> = qcar::analysis::modes(model)
        .unwrap()
        .iter()
        .map(|m| m.frequency_hz)
        .collect();
    freqs.sort_by(f64::total_cmp);
    freqs
}

#[test]
fn a_component_chain_is_the_flat_chain() {
    for n in [2, 3, 7, 20] {
        let flat = compile_at(&flat_quarter_car(n));
        let comp = compile_at(&with_component(n));
        assert_eq!(flat.n_free, comp.n_free, "n = {n}");
        assert_eq!(flat.elements.len(), comp.elements.len(), "n = {n}");
        let freqs: Vec<f64> = common::log_grid(0.1, 2000.0, 150);
        let a = qcar::frequency_response(&flat, &freqs).unwrap();
        let b = qcar::frequency_response(&comp, &freqs).unwrap();
        for output in ["T", "W"] {
            let (ra, rb) = (
                a.response(output, "road").unwrap(),
                b.response(output, "road").unwrap(),
            );
            for (k, (x, y)) in ra.values.iter().zip(&rb.values).enumerate() {
                assert!(
                    (x - y).norm() <= 1e-9 * x.norm().max(1e-300),
                    "n = {n}, {output} at {} Hz: {x} vs {y}",
                    freqs[k]
                );
            }
        }
        let (sa, sb) = (spectrum(&flat), spectrum(&comp));
        for (x, y) in sa.iter().zip(&sb) {
            assert!((x - y).abs() <= 1e-9 * x, "n = {n}: modes {x} vs {y}");
        }
    }
}

#[test]
fn the_paper_models_written_with_the_library_are_the_papers_equations() {
    // The 4-DOF model now uses `use chain`; its response is Eq. (3) solved densely.
    let model = compile_model("models/paper/quarter_car_4dof.qcar", None, &[]);
    let flat = compile_at(&flat_quarter_car(3));
    for f in common::log_grid(0.1, 1000.0, 100) {
        let (x, y) = (
            common::qcar_response(&model, "T", "road", f),
            common::qcar_response(&flat, "T", "road", f),
        );
        assert!((x - y).norm() <= 1e-9 * y.norm(), "{f} Hz: {x} vs {y}");
    }
}

/// A chain held at both ends: w_j = 2 sqrt(K/m) sin(j pi / (2 N)), K = N ktr,
/// m = m_t / (N - 1), an independent closed form for every internal resonance.
#[test]
fn a_fixed_chain_has_the_analytic_resonance_family() {
    for n in [3usize, 12, 40] {
        let model = compile_model(
            "models/tire/tire_modes.qcar",
            None,
            &[("N", &n.to_string())],
        );
        let (m_t, ktr) = (1.816, 176e3);
        let (k, m) = (n as f64 * ktr, m_t / (n - 1) as f64);
        let modes = qcar::analysis::modes(&model).unwrap();
        assert_eq!(modes.len(), n - 1);
        for (j, mode) in modes.iter().enumerate() {
            let w = 2.0 * (k / m).sqrt() * ((j + 1) as f64 * PI / (2.0 * n as f64)).sin();
            assert!(
                (mode.frequency_hz - w / TAU).abs() <= 1e-9 * w / TAU,
                "N = {n}, j = {}: {} vs {}",
                j + 1,
                mode.frequency_hz,
                w / TAU
            );
        }
    }
}

/// Spreading the tire over more segments keeps its total mass and stiffness: the body
/// bounce and wheel hop barely move, the static transmissibility stays 1, and the tire
/// gets N - 1 internal resonances.
#[test]
fn a_finer_tire_keeps_the_car_and_adds_tire_resonances() {
    let reference = compile_model("models/paper/quarter_car_4dof.qcar", None, &[]);
    let bounce = |m: &Model| qcar::analysis::poles(m).unwrap()[0].damped_frequency_hz();
    for n in [10usize, 50] {
        let model = compile_model(
            "models/tire/quarter_car_chain_tire.qcar",
            None,
            &[("N", &n.to_string())],
        );
        assert_eq!(model.n_free, n + 1);
        assert!((bounce(&model) - bounce(&reference)).abs() < 0.01 * bounce(&reference));
        let t0 = common::qcar_response(&model, "T", "road", 1e-3);
        assert!((t0 - c64::new(1.0, 0.0)).norm() < 1e-4, "{t0}");
        let tire_modes = qcar::analysis::modes(&model)
            .unwrap()
            .iter()
            .filter(|m| m.frequency_hz > 50.0)
            .count();
        assert_eq!(tire_modes, n - 1, "N = {n}");
    }
}

/// `--set INSTANCE.PARAM` reaches a component param.
#[test]
fn set_reaches_a_component_param() {
    let text = with_component(3);
    let file = qcar::parse(&text, qcar::FileId::MAIN)
        .into_result()
        .unwrap();
    let options = CompileOptions {
        set: vec![qcar::model::Override {
            name: "tire.n".into(),
            value: qcar::syntax::parse_expr("6", qcar::FileId::COMMAND_LINE).unwrap(),
        }],
        ..CompileOptions::default()
    };
    let mut loader = common::RepoLoader {
        paths: vec![common::repo_root().join("models/tire/test.qcar")],
    };
    let model = qcar::model::compile_with_loader(&file, &options, Some(&mut loader)).unwrap();
    assert_eq!(model.n_free, 2 + 5);
    assert!(model.coord_index("tire.m[5]").is_some());
}

#[test]
fn the_half_car_pitches_and_heaves() {
    let model = compile_model("models/tire/half_car.qcar", None, &[]);
    // In phase, the same road under both wheels: mostly heave, and at low frequency the
    // body follows the road (heave 1, pitch 0).
    let heave_f = common::qcar_response(&model, "heave", "road_f", 1e-3);
    let heave_r = common::qcar_response(&model, "heave", "road_r", 1e-3);
    let pitch_f = common::qcar_response(&model, "pitch", "road_f", 1e-3);
    let pitch_r = common::qcar_response(&model, "pitch", "road_r", 1e-3);
    assert!((heave_f + heave_r - c64::new(1.0, 0.0)).norm() < 1e-4);
    assert!((pitch_f + pitch_r).norm() < 1e-4);
    // Static pitch from lifting the front wheel alone by 1 m: 1 / (a + b) rad.
    assert!(
        (pitch_f - c64::new(1.0 / 2.7, 0.0)).norm() < 1e-4,
        "{pitch_f}"
    );
    // Two body modes (heave and pitch) below 2 Hz.
    let low = qcar::analysis::poles(&model)
        .unwrap()
        .iter()
        .filter(|p| p.natural_frequency_hz() < 2.0)
        .count();
    assert_eq!(low, 2);
}

#[test]
fn component_errors_point_at_the_right_line() {
    let lib = "component pair(k) (a, b) {\n  mass m = 1 kg\n  spring s (a, m) k = k\n  spring t (m, b) k = k\n}\n";
    let cases = [
        (
            "use pear p (k = 1) (road, ground)",
            "unknown component `pear`",
            7,
        ),
        ("use pair p (k = 1) (road)", "has 2 ports", 7),
        ("use pair p (kk = 1) (road, ground)", "has no param `kk`", 7),
        ("use pair p () (road, ground)", "needs a value for `k`", 7),
        (
            "use pair p (k = 1) (road, ground)\noutput x = p.n",
            "unknown name `p.n`",
            8,
        ),
        (
            "for i in 1 .. 3 {\n  mass q[i] = 1 kg\n}\noutput x = q[4]",
            "unknown name `q[4]`",
            10,
        ),
        (
            "for i in 1 .. 2.5 {\n  mass q[i] = 1 kg\n}",
            "whole number",
            7,
        ),
    ];
    for (body, needle, line) in cases {
        let text = format!("{lib}input road\n{body}\n");
        let errors = compile_text_at("models/tire/test.qcar", &text, &CompileOptions::default())
            .expect_err(body);
        let found = errors.iter().any(|d| {
            d.message.contains(needle)
                && d.span
                    .is_some_and(|s| qcar::syntax::line_col(&text, s.start as usize).0 == line)
        });
        assert!(
            found,
            "{body}: expected `{needle}` on line {line}, got {errors:#?}"
        );
    }
}
