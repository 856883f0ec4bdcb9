//! The frequency-sweep engine: the banded LU (after the reverse Cuthill-McKee order), the
//! sparse LU and a dense solve of qcar's own `M`, `C`, `K` agree on chains, levers that
//! couple coordinates far apart in declaration order, grids, force inputs and several
//! inputs; the parallel sweep is bitwise the serial one; singular frequencies are NaN on
//! every path.

mod common;

use common::{assert_close, compile_model, dense_solve};
use qcar::analysis::{Solver, SolverKind, SweepOptions, SweepSystem, frequency_response_with};
use qcar::c64;
use qcar::model::{CompileOptions, InputKind, Model, OutputKind};
use std::f64::consts::TAU;

fn compile(text: &str) -> Model {
    qcar::compile_str(text, &CompileOptions::default()).unwrap_or_else(|d| panic!("{d:#?}\n{text}"))
}

fn sweep(model: &Model, freqs: &[f64], solver: Solver, serial: bool) -> qcar::FrequencyResponse {
    let options = SweepOptions {
        serial,
        solver,
        progress: None,
    };
    frequency_response_with(model, freqs, &options).unwrap()
}

/// Every response at `freq_hz` from a dense LU of qcar's assembled `M`, `C`, `K`,
/// partitioned here: `(output, input, value, size)`, with `size` the largest term.
fn dense_responses(model: &Model, freq_hz: f64) -> Vec<(String, String, c64)> {
    let w = TAU * freq_hz;
    let (m, c, k) = (
        model.matrices.mass.to_dense(),
        model.matrices.damping.to_dense(),
        model.matrices.stiffness.to_dense(),
    );
    let n = model.n_coords();
    let nf = model.n_free;
    let z = |i: usize, j: usize| k[(i, j)] + c64::new(-w * w * m[(i, j)], w * c[(i, j)]);
    let zff: Vec<Vec<c64>> = (0..nf)
        .map(|i| (0..nf).map(|j| z(i, j)).collect())
        .collect();
    let mut out = Vec::new();
    for input in &model.inputs {
        let mut full = vec![c64::new(0.0, 0.0); n];
        let b: Vec<c64> = match &input.kind {
            InputKind::Displacement { coord } => {
                full[*coord] = c64::new(1.0, 0.0);
                (0..nf).map(|i| -z(i, *coord)).collect()
            }
            InputKind::Force { form } => {
                let mut b = vec![c64::new(0.0, 0.0); nf];
                for &(i, coef) in &form.terms {
                    b[i] += c64::new(coef, 0.0);
                }
                b
            }
        };
        let x = dense_solve(&zff, &b);
        full[..nf].copy_from_slice(&x);
        for output in &model.outputs {
            let apply = |terms: &[(usize, f64)]| -> c64 {
                terms.iter().map(|&(i, coef)| full[i] * coef).sum()
            };
            let v = match &output.kind {
                OutputKind::Displacement(f) => apply(&f.terms),
                OutputKind::Velocity(f) => apply(&f.terms) * c64::new(0.0, w),
                OutputKind::Acceleration(f) => apply(&f.terms) * c64::new(-w * w, 0.0),
                OutputKind::Force { element } => {
                    let e = &model.elements[*element];
                    e.impedance(w) * apply(&e.form.terms)
                }
            };
            out.push((output.name.clone(), input.name.clone(), v));
        }
    }
    out
}

/// The banded and the sparse LU agree with each other to `tol`, and, for models small
/// enough, with the dense solve.
fn check_agreement(model: &Model, freqs: &[f64], tol: f64, what: &str) {
    let band = sweep(model, freqs, Solver::Banded, true);
    let sparse = sweep(model, freqs, Solver::SparseLu, true);
    assert!(
        band.singular_hz.is_empty() && sparse.singular_hz.is_empty(),
        "{what}"
    );
    // The supernodal LDL^T against the same sparse LU.
    let ldlt = sweep(model, freqs, Solver::SupernodalLdlt, true);
    assert!(ldlt.singular_hz.is_empty(), "{what}");
    for (rl, rs) in ldlt.responses.iter().zip(&sparse.responses) {
        let size = rs.values.iter().map(|v| v.norm()).fold(0.0, f64::max);
        for (vl, vs) in rl.values.iter().zip(&rs.values) {
            assert_close(*vl, *vs, tol, 1e-9 * size, &format!("{what}: supernodal"));
        }
    }
    assert_eq!(band.responses.len(), sparse.responses.len());
    for (rb, rs) in band.responses.iter().zip(&sparse.responses) {
        assert_eq!((&rb.output, &rb.input), (&rs.output, &rs.input));
        let size = rs.values.iter().map(|v| v.norm()).fold(0.0, f64::max);
        for (k, (vb, vs)) in rb.values.iter().zip(&rs.values).enumerate() {
            assert_close(
                *vb,
                *vs,
                tol,
                1e-9 * size,
                &format!(
                    "{what}: {}/{} at {} Hz, band vs sparse",
                    rb.output, rb.input, freqs[k]
                ),
            );
        }
    }
    if model.n_free <= 300 {
        for (k, f) in freqs.iter().enumerate() {
            for (output, input, v) in dense_responses(model, *f) {
                let got = band.response(&output, &input).unwrap().values[k];
                let size = band
                    .response(&output, &input)
                    .unwrap()
                    .values
                    .iter()
                    .map(|v| v.norm())
                    .fold(0.0, f64::max);
                assert_close(
                    got,
                    v,
                    tol,
                    1e-9 * size,
                    &format!("{what}: {output}/{input} at {f} Hz, band vs dense"),
                );
            }
        }
    }
}

fn log_grid(from: f64, to: f64, n: usize) -> Vec<f64> {
    common::log_grid(from, to, n)
}

/// A chain of `n` masses declared in a scrambled order, fixed to a displacement input at
/// one end, with a force input in the middle and levers from mass `i` to mass `i + span`
/// (for `span > 0`), which couple coordinates far apart.
fn scrambled_chain(n: usize, span: usize) -> String {
    let mut s = String::from("input road\ninput far\n");
    // Declaration order 7 k mod n: neighbours in the chain are far apart in numbering.
    for k in 0..n {
        let i = (7 * k) % n;
        s.push_str(&format!("mass m{i} = {} kg\n", 1.0 + 0.1 * (i % 5) as f64));
    }
    s.push_str("spring s0 (road, m0) k = 2000 N/m, loss = 0.02\n");
    for i in 1..n {
        s.push_str(&format!(
            "spring s{i} (m{}, m{i}) k = {} N/m, loss = 0.05\n",
            i - 1,
            1000.0 + 10.0 * (i % 7) as f64
        ));
        if i % 3 == 0 {
            s.push_str(&format!("damper d{i} (m{}, m{i}) c = 3 N*s/m\n", i - 1));
        }
    }
    s.push_str(&format!("spring tip (m{}, far) k = 500 N/m\n", n - 1));
    if span > 0 {
        for i in (0..n - span).step_by(5) {
            s.push_str(&format!(
                "lever l{i} (m{i}, m{}) ratio = 1.7, mass = 0.2 kg\n",
                i + span
            ));
        }
    }
    s.push_str(&format!("force push at m{}\n", n / 2));
    s.push_str(&format!(
        "output x = m{}\noutput v = vel(m{})\noutput a = acc(m{})\noutput f = force(s{})\n",
        n - 1,
        n / 3,
        n / 2,
        n / 4
    ));
    s
}

#[test]
fn a_scrambled_chain_is_tridiagonal_and_agrees_with_sparse_and_dense() {
    let model = compile(&scrambled_chain(120, 0));
    let system = SweepSystem::new(&model).unwrap();
    assert_eq!(system.solver(), SolverKind::Banded { lower: 1, upper: 1 });
    check_agreement(&model, &log_grid(0.01, 50.0, 40), 1e-8, "scrambled chain");
}

#[test]
fn levers_that_couple_far_coordinates_widen_the_band_and_still_agree() {
    let model = compile(&scrambled_chain(120, 9));
    let SolverKind::Banded { lower, upper } = SweepSystem::new(&model).unwrap().solver() else {
        panic!("a chain with levers is banded");
    };
    assert!(lower > 1 && upper > 1, "({lower}, {upper})");
    check_agreement(&model, &log_grid(0.01, 50.0, 40), 1e-8, "chain with levers");
}

#[test]
fn a_large_tire_chain_is_tridiagonal_and_agrees_with_sparse() {
    let model = compile_model(
        "models/tire/quarter_car_chain_tire.qcar",
        None,
        &[("N", "2000")],
    );
    assert_eq!(
        SweepSystem::new(&model).unwrap().solver(),
        SolverKind::Banded { lower: 1, upper: 1 }
    );
    check_agreement(
        &model,
        &log_grid(0.1, 5000.0, 30),
        1e-7,
        "2000-segment tire",
    );
}

/// An `n x n` grid of masses with springs to the four neighbours, the corner driven.
fn grid(n: usize) -> String {
    let mut s = String::from("input base\n");
    for i in 0..n {
        for j in 0..n {
            s.push_str(&format!("mass g{i}_{j} = 1 kg\n"));
        }
    }
    s.push_str("spring anchor (base, g0_0) k = 100 N/m\n");
    for i in 0..n {
        for j in 0..n {
            if i + 1 < n {
                s.push_str(&format!(
                    "spring v{i}_{j} (g{i}_{j}, g{}_{j}) k = 100 N/m, loss = 0.1\n",
                    i + 1
                ));
            }
            if j + 1 < n {
                s.push_str(&format!(
                    "spring h{i}_{j} (g{i}_{j}, g{i}_{}) k = 100 N/m, loss = 0.1\n",
                    j + 1
                ));
            }
        }
    }
    s.push_str(&format!("output far = g{}_{}\n", n - 1, n - 1));
    s
}

#[test]
fn a_grid_takes_the_supernodal_ldlt_and_the_forced_band_agrees() {
    let model = compile(&grid(40));
    assert_eq!(
        SweepSystem::new(&model).unwrap().solver(),
        SolverKind::SupernodalLdlt
    );
    check_agreement(&model, &log_grid(0.05, 3.0, 8), 1e-7, "40x40 grid");
}

#[test]
fn the_parallel_sweep_is_bitwise_the_serial_one() {
    let pool = rayon_pool();
    for (text, solver) in [
        (scrambled_chain(300, 0), Solver::Auto),
        (scrambled_chain(300, 9), Solver::Auto),
        (scrambled_chain(300, 0), Solver::SparseLu),
        (grid(12), Solver::Auto),
    ] {
        let model = compile(&text);
        let freqs = log_grid(0.01, 50.0, 1001);
        let serial = sweep(&model, &freqs, solver, true);
        let parallel = pool.install(|| sweep(&model, &freqs, solver, false));
        assert_eq!(serial.singular_hz, parallel.singular_hz);
        for (a, b) in serial.responses.iter().zip(&parallel.responses) {
            for (x, y) in a.values.iter().zip(&b.values) {
                assert_eq!(
                    (x.re.to_bits(), x.im.to_bits()),
                    (y.re.to_bits(), y.im.to_bits())
                );
            }
        }
    }
}

fn rayon_pool() -> qcar_pool::Pool {
    qcar_pool::Pool::new(4)
}

/// A thread pool of a fixed size, so the parallel path really runs on several threads
/// whatever the machine.
mod qcar_pool {
    #[derive(Debug)]
    pub struct Pool(rayon::ThreadPool);

    impl Pool {
        pub fn new(threads: usize) -> Pool {
            Pool(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap(),
            )
        }

        pub fn install<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
            self.0.install(f)
        }
    }
}

#[test]
fn singular_frequencies_are_nan_on_every_path() {
    // An undamped 1 Hz oscillator (k = (2 pi)^2 m) driven by a force, and a free mass
    // that makes 0 Hz singular.
    let text = "mass a = 1 kg\nmass b = 1 kg\nspring s (a, b) k = 39.47841760435743 N/m\n\
                force push at a\noutput x = b\n";
    let model = compile(text);
    let freqs = [0.0, 0.5, 2.0];
    for solver in [Solver::Auto, Solver::Banded, Solver::SparseLu] {
        for serial in [true, false] {
            let frf = sweep(&model, &freqs, solver, serial);
            assert_eq!(frf.singular_hz, vec![0.0], "{solver:?}");
            let v = frf.response("x", "push").unwrap().values[0];
            assert!(v.re.is_nan() && v.im.is_nan());
            assert!(frf.response("x", "push").unwrap().values[1].re.is_finite());
        }
    }
}

#[test]
fn responses_at_is_the_sweep_at_one_frequency() {
    // A chain (tridiagonal: the sweep solves frequencies in pairs, the odd one alone) and
    // a wider band; each value must be exactly the single-frequency one.
    for (model, solver) in [
        (compile(&scrambled_chain(60, 0)), Solver::Auto),
        (compile(&scrambled_chain(60, 9)), Solver::Banded),
        (compile(&scrambled_chain(60, 9)), Solver::SparseLu),
    ] {
        let freqs = [0.3, 3.0, 7.0];
        let frf = sweep(&model, &freqs, solver, true);
        let system = SweepSystem::with_solver(&model, solver).unwrap();
        let mut scratch = Vec::new();
        for (k, f) in freqs.iter().enumerate() {
            let values = system.responses_at(TAU * f, &mut scratch).unwrap();
            for (r, v) in frf.responses.iter().zip(values) {
                assert_eq!(r.values[k], v);
            }
            let x = system.solve(TAU * f, &mut scratch).unwrap();
            assert_eq!(x.nrows(), model.n_free);
            assert_eq!(x.ncols(), model.inputs.len());
        }
    }
}

#[test]
fn a_model_without_inputs_sweeps_to_no_responses() {
    // Tridiagonal, so frequencies go in pairs with nothing to load.
    let text = "mass a = 1 kg\nmass b = 1 kg\nspring s (a) k = 10 N/m\nspring t (a, b) k = 10 N/m\noutput x = b\n";
    let model = compile(text);
    for serial in [true, false] {
        let frf = sweep(&model, &[1.0, 2.0, 3.0], Solver::Auto, serial);
        assert!(frf.responses.is_empty());
        assert!(frf.singular_hz.is_empty());
    }
}
