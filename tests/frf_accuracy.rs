//! Accuracy of the frequency sweep (issue 12):
//!
//! - the responses do not depend on the units a model is written in: every coefficient
//!   times 1e-200 .. 1e200, or the unit of time changed by 1e150 (masses 1e-150 and springs
//!   1e150 of themselves), gives the same transfer functions to 1e-12 relative, on every
//!   solver path (today's code: 0 at 1e200, NaN at 1e-200);
//! - on ill-conditioned networks (stiffness ratios of 1e8, masses spanning 1e-4 .. 1e4,
//!   random networks with both) every response agrees with a dense solve in double-double
//!   arithmetic (about 32 digits, written below) to 1e-12 relative (today's code: 1e-8 ..
//!   1e-7), and the sweep reports no frequency as inaccurate;
//! - where even refinement cannot reach the target (an undamped resonance a few ulps from a
//!   grid frequency) the sweep says so.

mod common;

use common::{compile_model, log_grid};
use qcar::analysis::{ACCURACY_TARGET, Solver, SweepOptions, frequency_response_with};
use qcar::c64;
use qcar::model::{CompileOptions, InputKind, MatrixKind, Model, OutputKind, assemble};
use std::f64::consts::TAU;

fn compile(text: &str) -> Model {
    qcar::compile_str(text, &CompileOptions::default()).unwrap_or_else(|d| panic!("{d:#?}\n{text}"))
}

fn sweep(model: &Model, freqs: &[f64], solver: Solver) -> qcar::FrequencyResponse {
    let options = SweepOptions {
        serial: false,
        solver,
        progress: None,
    };
    frequency_response_with(model, freqs, &options).unwrap()
}

const SOLVERS: [Solver; 3] = [Solver::Auto, Solver::Banded, Solver::SparseLu];

// ---------------------------------------------------------------------------------------
// Scale invariance.

/// The model with its masses (and inerters, levers) times `fm`, dampers times `fc`,
/// springs times `fk`, matrices reassembled.
fn scaled(model: &Model, fm: f64, fc: f64, fk: f64) -> Model {
    let mut m = model.clone();
    for e in &mut m.elements {
        e.coefficient *= match e.kind.matrix() {
            MatrixKind::Mass => fm,
            MatrixKind::Damping => fc,
            MatrixKind::Stiffness => fk,
        };
    }
    m.matrices = assemble(m.n_coords(), &m.elements);
    m
}

/// Compares the sweep of `model` on `freqs` with that of the model scaled uniformly by
/// `s` and in time by `t` (masses `s t^2`, dampers `s t`, springs `s`), on `freqs / t`:
/// a force output scales by `s`, a response to a force by `1 / s`, a velocity by
/// `1 / t`, an acceleration by `1 / t^2`; displacement per displacement not at all.
fn assert_scale_free(what: &str, model: &Model, freqs: &[f64], s: f64, t: f64) {
    let other = scaled(model, s * t * t, s * t, s);
    let freqs_t: Vec<f64> = freqs.iter().map(|f| f / t).collect();
    for solver in SOLVERS {
        let a = sweep(model, freqs, solver);
        let b = sweep(&other, &freqs_t, solver);
        assert!(
            a.singular_hz.is_empty() && b.singular_hz.is_empty(),
            "{what}: singular"
        );
        for (ra, rb) in a.responses.iter().zip(&b.responses) {
            let output = model.output(&ra.output).unwrap();
            let input = model.inputs.iter().find(|i| i.name == ra.input).unwrap();
            let mut factor = match output.kind {
                OutputKind::Force { .. } => s,
                OutputKind::Velocity(_) => 1.0 / t,
                OutputKind::Acceleration(_) => 1.0 / (t * t),
                OutputKind::Displacement(_) => 1.0,
            };
            if let InputKind::Force { .. } = input.kind {
                factor /= s;
            }
            for (k, (&va, &vb)) in ra.values.iter().zip(&rb.values).enumerate() {
                // Compare `vb / factor` with `va` without forming `vb / factor` when it
                // would leave the range: relative to the larger of the two sizes.
                let expect = va * factor;
                if va.norm() < 1e-250 || expect.norm() < 1e-250 {
                    // Below the tridiagonal solver's flush of decaying values (1e-280 of
                    // the equilibrated system's scale): not compared.
                    continue;
                }
                let err = (vb - expect).norm() / expect.norm();
                // Where a sweep says a response is less accurate (an output that is a
                // near-cancellation, like a spring's force at 0.01 Hz on the base),
                // within its estimate.
                let estimate = |r: &qcar::FrequencyResponse, f: f64| {
                    r.inaccurate
                        .iter()
                        .find(|i| i.frequency_hz == f)
                        .map_or(0.0, |i| i.relative_error)
                };
                let tol = 1e-12 + 10.0 * (estimate(&a, freqs[k]) + estimate(&b, freqs_t[k]));
                assert!(
                    err <= tol,
                    "{what}, {solver:?}, scale {s:e}, time {t:e}: {} / {} at {} Hz: {vb} against {expect} (rel. err. {err:e})",
                    ra.output,
                    ra.input,
                    freqs[k]
                );
            }
        }
    }
}

fn damped_sdof() -> Model {
    compile(
        "input base\nmass load = 1 kg\nspring iso (base, load) k = 39.47841760435743 N/m\n\
         damper d (base, load) c = 0.5 N*s/m\nforce push at load\noutput T = load\n\
         output v = vel(load)\noutput a = acc(load)\noutput F = force(iso)\n",
    )
}

/// A uniform hysteretic chain of `n` masses on a moving base (tridiagonal), with a force
/// at its far end.
fn chain(n: usize) -> String {
    let mut text = String::from("input road\n");
    for i in 0..n {
        text.push_str(&format!("mass m{i} = 0.2 kg\n"));
    }
    text.push_str("spring k0 (road, m0) k = 5 kN/m, loss = 0.05\n");
    for i in 1..n {
        text.push_str(&format!(
            "spring k{i} (m{}, m{i}) k = 5 kN/m, loss = 0.05\n",
            i - 1
        ));
    }
    text.push_str(&format!(
        "damper c0 (road, m0) c = 2 N*s/m\nforce push at m{last}\noutput far = m{last}\noutput mid = m{mid}\noutput F = force(k0)\n",
        last = n - 1,
        mid = n / 2
    ));
    text
}

fn scale_cases() -> Vec<(f64, f64)> {
    let mut cases: Vec<(f64, f64)> = [1e-200, 1e-150, 1e-100, 1e100, 1e150, 1e200]
        .iter()
        .map(|&s| (s, 1.0))
        .collect();
    // Masses 1e-150 and springs 1e150 of themselves (dampers unchanged): the unit of time
    // is 1e-150 of a second, every frequency 1e150 times higher; and the reverse.
    cases.push((1e150, 1e-150));
    cases.push((1e-150, 1e150));
    cases
}

#[test]
fn the_damped_sdof_does_not_depend_on_its_units() {
    let model = damped_sdof();
    let freqs = log_grid(0.01, 100.0, 41);
    for (s, t) in scale_cases() {
        assert_scale_free("damped SDOF", &model, &freqs, s, t);
    }
}

#[test]
fn the_5dof_model_does_not_depend_on_its_units() {
    let model = compile_model("models/paper/antiresonant_5dof.qcar", Some("fig8"), &[]);
    let freqs = log_grid(0.1, 1000.0, 61);
    for (s, t) in scale_cases() {
        assert_scale_free("5-DOF", &model, &freqs, s, t);
    }
}

#[test]
fn a_chain_does_not_depend_on_its_units() {
    let model = compile(&chain(300));
    let freqs = log_grid(0.1, 1000.0, 31);
    for (s, t) in scale_cases() {
        assert_scale_free("300-mass chain", &model, &freqs, s, t);
    }
}

#[test]
fn a_rotation_beside_a_translation_does_not_depend_on_the_length_unit() {
    // A bar on two springs (bounce and pitch); measuring the pitch coordinate in other
    // units (`th' = L th`: the forms' lever arms over L, inertia and torsional stiffness
    // over L^2) must not move any response (the pitch output is L times larger).
    let text = |l: f64| {
        format!(
            "input road\nmass z = 100 kg\nmass th = {} kg*m^2\n\
             spring front (z + ({a} m)*th, road) k = 20 kN/m, loss = 0.02\n\
             spring rear (z - ({b} m)*th, road) k = 25 kN/m, loss = 0.02\n\
             damper d (z + ({a} m)*th, road) c = 100 N*s/m\n\
             spring tor (th) k = {} N*m\noutput tip = z + ({a} m)*th\noutput pitch = th\n",
            8.0 / (l * l),
            300.0 / (l * l),
            a = 0.6 / l,
            b = 0.9 / l
        )
    };
    let base = compile(&text(1.0));
    let freqs = log_grid(0.1, 100.0, 41);
    for l in [1e-100, 1e-30, 1e30, 1e100] {
        let other = compile(&text(l));
        for solver in SOLVERS {
            let a = sweep(&base, &freqs, solver);
            let b = sweep(&other, &freqs, solver);
            for (name, factor) in [("tip", 1.0), ("pitch", l)] {
                let (ra, rb) = (
                    a.response(name, "road").unwrap(),
                    b.response(name, "road").unwrap(),
                );
                for (&va, &vb) in ra.values.iter().zip(&rb.values) {
                    let err = (vb / factor - va).norm() / va.norm();
                    assert!(err <= 1e-12, "L {l:e}, {solver:?}, {name}: {vb} vs {va}");
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// Double-double reference.

/// A double-double `hi + lo` (about 32 digits), for the reference solve: enough to make
/// the reference's own error (about 1e-32 times the condition number, at most 1e-16 here)
/// negligible against the 1e-12 asserted.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Dd(f64, f64);

fn two_sum(a: f64, b: f64) -> Dd {
    let s = a + b;
    let bb = s - a;
    Dd(s, (a - (s - bb)) + (b - bb))
}

fn quick(s: f64, e: f64) -> Dd {
    let hi = s + e;
    Dd(hi, e - (hi - s))
}

impl Dd {
    fn from(v: f64) -> Dd {
        Dd(v, 0.0)
    }
    fn add(self, o: Dd) -> Dd {
        let Dd(s, e) = two_sum(self.0, o.0);
        let Dd(t, f) = two_sum(self.1, o.1);
        let Dd(s, e) = quick(s, e + t);
        quick(s, e + f)
    }
    fn neg(self) -> Dd {
        Dd(-self.0, -self.1)
    }
    fn sub(self, o: Dd) -> Dd {
        self.add(o.neg())
    }
    fn mul(self, o: Dd) -> Dd {
        let p = self.0 * o.0;
        let e = self.0.mul_add(o.0, -p);
        quick(p, e + (self.0 * o.1 + self.1 * o.0))
    }
    fn div(self, o: Dd) -> Dd {
        let q1 = self.0 / o.0;
        let r = self.sub(o.mul(Dd::from(q1)));
        let q2 = r.0 / o.0;
        let r = r.sub(o.mul(Dd::from(q2)));
        let q3 = r.0 / o.0;
        quick(q1, q2).add(Dd::from(q3))
    }
    fn f64(self) -> f64 {
        self.0 + self.1
    }
}

#[derive(Debug, Clone, Copy, Default)]
struct Cd {
    re: Dd,
    im: Dd,
}

impl Cd {
    fn real(v: Dd) -> Cd {
        Cd {
            re: v,
            im: Dd::default(),
        }
    }
    fn add(self, o: Cd) -> Cd {
        Cd {
            re: self.re.add(o.re),
            im: self.im.add(o.im),
        }
    }
    fn sub(self, o: Cd) -> Cd {
        Cd {
            re: self.re.sub(o.re),
            im: self.im.sub(o.im),
        }
    }
    fn mul(self, o: Cd) -> Cd {
        Cd {
            re: self.re.mul(o.re).sub(self.im.mul(o.im)),
            im: self.re.mul(o.im).add(self.im.mul(o.re)),
        }
    }
    fn scale(self, v: Dd) -> Cd {
        Cd {
            re: self.re.mul(v),
            im: self.im.mul(v),
        }
    }
    fn div(self, o: Cd) -> Cd {
        let den = o.re.mul(o.re).add(o.im.mul(o.im));
        let num = self.mul(Cd {
            re: o.re,
            im: o.im.neg(),
        });
        Cd {
            re: num.re.div(den),
            im: num.im.div(den),
        }
    }
    fn size(self) -> f64 {
        self.re.f64().abs() + self.im.f64().abs()
    }
    fn c64(self) -> c64 {
        c64::new(self.re.f64(), self.im.f64())
    }
}

/// An element's impedance `z_e(w)` in double-double from its data.
fn impedance(e: &qcar::model::Element, omega: f64) -> Cd {
    let k = Dd::from(e.coefficient);
    match e.kind.matrix() {
        MatrixKind::Stiffness => Cd {
            re: k,
            im: k.mul(Dd::from(e.loss)),
        },
        MatrixKind::Damping => Cd {
            re: Dd::default(),
            im: k.mul(Dd::from(omega)),
        },
        MatrixKind::Mass => Cd::real(k.mul(Dd::from(omega)).mul(Dd::from(omega)).neg()),
    }
}

/// Every response `(output, input, value)` at `freq_hz`, from `Z(w) = sum_e z_e d_e d_e^T`
/// assembled from the element data and solved (dense, partial pivoting) in double-double.
fn reference(model: &Model, freq_hz: f64) -> Vec<(String, String, c64)> {
    let omega = TAU * freq_hz;
    let n = model.n_coords();
    let nf = model.n_free;
    let mut z = vec![vec![Cd::default(); n]; n];
    for e in &model.elements {
        let ze = impedance(e, omega);
        for &(i, ci) in &e.form.terms {
            for &(j, cj) in &e.form.terms {
                z[i][j] = z[i][j].add(ze.scale(Dd::from(ci).mul(Dd::from(cj))));
            }
        }
    }
    let mut out = Vec::new();
    for input in &model.inputs {
        let mut full = vec![Cd::default(); n];
        let mut b = vec![Cd::default(); nf];
        match &input.kind {
            InputKind::Displacement { coord } => {
                full[*coord] = Cd::real(Dd::from(1.0));
                for (i, bi) in b.iter_mut().enumerate() {
                    *bi = Cd::default().sub(z[i][*coord]);
                }
            }
            InputKind::Force { form } => {
                for &(i, c) in &form.terms {
                    b[i] = b[i].add(Cd::real(Dd::from(c)));
                }
            }
        }
        // Gaussian elimination with partial pivoting on [Z_ff | b].
        let mut a: Vec<Vec<Cd>> = (0..nf).map(|i| z[i][..nf].to_vec()).collect();
        for col in 0..nf {
            let p = (col..nf)
                .max_by(|&x, &y| a[x][col].size().total_cmp(&a[y][col].size()))
                .unwrap();
            a.swap(col, p);
            b.swap(col, p);
            for row in col + 1..nf {
                let f = a[row][col].div(a[col][col]);
                if f.size() == 0.0 {
                    continue;
                }
                let pivot_row = a[col].clone();
                for (v, p) in a[row][col..].iter_mut().zip(&pivot_row[col..]) {
                    *v = v.sub(f.mul(*p));
                }
                b[row] = b[row].sub(f.mul(b[col]));
            }
        }
        for row in (0..nf).rev() {
            let mut s = b[row];
            for k in row + 1..nf {
                s = s.sub(a[row][k].mul(full[k]));
            }
            full[row] = s.div(a[row][row]);
        }
        for output in &model.outputs {
            let dot = |terms: &[(usize, f64)]| {
                terms.iter().fold(Cd::default(), |acc, &(i, c)| {
                    acc.add(full[i].scale(Dd::from(c)))
                })
            };
            let iw = Cd {
                re: Dd::default(),
                im: Dd::from(omega),
            };
            let v = match &output.kind {
                OutputKind::Displacement(f) => dot(&f.terms),
                OutputKind::Velocity(f) => dot(&f.terms).mul(iw),
                OutputKind::Acceleration(f) => dot(&f.terms).mul(iw).mul(iw),
                OutputKind::Force { element } => {
                    let e = &model.elements[*element];
                    dot(&e.form.terms).mul(impedance(e, omega))
                }
            };
            out.push((output.name.clone(), input.name.clone(), v.c64()));
        }
    }
    out
}

/// The sweep of `model` on `freqs` against the double-double reference, on every solver
/// path: every response within 1e-12 relative, or its frequency reported inaccurate with
/// an estimate no less than a tenth of the error; with `clean`, no frequency may be
/// reported. Returns the largest relative error and the number of frequencies reported.
fn assert_accurate(what: &str, model: &Model, freqs: &[f64], clean: bool) -> (f64, usize) {
    let mut worst = 0.0f64;
    let mut reported = 0;
    let references: Vec<_> = freqs.iter().map(|&f| reference(model, f)).collect();
    for solver in SOLVERS {
        let frf = sweep(model, freqs, solver);
        assert!(
            frf.singular_hz.is_empty(),
            "{what}: singular {:?}",
            frf.singular_hz
        );
        assert!(
            !clean || frf.inaccurate.is_empty(),
            "{what}, {solver:?}: reported inaccurate at {:?}",
            frf.inaccurate
        );
        reported = reported.max(frf.inaccurate.len());
        for (k, reference) in references.iter().enumerate() {
            let estimate = frf
                .inaccurate
                .iter()
                .find(|i| i.frequency_hz == freqs[k])
                .map_or(0.0, |i| i.relative_error);
            for (output, input, expect) in reference {
                let got = frf.response(output, input).unwrap().values[k];
                let err = (got - expect).norm() / expect.norm();
                worst = worst.max(err);
                assert!(
                    err <= 1e-12 || err <= 10.0 * estimate,
                    "{what}, {solver:?}: {output} / {input} at {} Hz: {got} against {expect} (rel. err. {err:e}, estimate {estimate:e})",
                    freqs[k]
                );
            }
        }
    }
    (worst, reported)
}

/// A deterministic pseudo-random number in [0, 1).
fn uniform(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

/// A chain of `n` masses on a moving base: masses `mass(i)`, springs `k(i)` (the first to
/// the base), hysteretic, a damper at the base, a force at the far end.
fn chain_with(n: usize, mass: impl Fn(usize) -> f64, k: impl Fn(usize) -> f64) -> String {
    let mut text = String::from("input road\n");
    for i in 0..n {
        text.push_str(&format!("mass m{i} = {:e} kg\n", mass(i)));
    }
    for i in 0..n {
        let from = if i == 0 {
            "road".to_string()
        } else {
            format!("m{}", i - 1)
        };
        text.push_str(&format!(
            "spring k{i} ({from}, m{i}) k = {:e} N/m, loss = 0.03\n",
            k(i)
        ));
    }
    text.push_str(&format!(
        "damper c0 (road, m0) c = 5 N*s/m\nforce push at m{last}\noutput far = m{last}\noutput mid = m{mid}\noutput F = force(k1)\n",
        last = n - 1,
        mid = n / 2
    ));
    text
}

#[test]
fn a_chain_with_a_stiffness_ratio_of_1e8_is_accurate() {
    let mut state = 7;
    let r: Vec<f64> = (0..24).map(|_| 0.5 + 1.5 * uniform(&mut state)).collect();
    let model = compile(&chain_with(
        24,
        |_| 1.0,
        |i| if i % 2 == 0 { 1e8 * r[i] } else { 100.0 * r[i] },
    ));
    let (worst, _) = assert_accurate(
        "stiffness ratio 1e8",
        &model,
        &log_grid(0.01, 1e4, 40),
        true,
    );
    eprintln!("stiffness ratio 1e8: worst relative error {worst:e}");
}

#[test]
fn a_chain_with_masses_from_1e_4_to_1e4_is_accurate() {
    let mut state = 11;
    let m: Vec<f64> = (0..24)
        .map(|_| 10f64.powf(-4.0 + 8.0 * uniform(&mut state)))
        .collect();
    let k: Vec<f64> = (0..24)
        .map(|_| 10f64.powf(1.0 + 4.0 * uniform(&mut state)))
        .collect();
    let model = compile(&chain_with(24, |i| m[i], |i| k[i]));
    let (worst, _) = assert_accurate("masses 1e-4..1e4", &model, &log_grid(0.01, 1e4, 40), true);
    eprintln!("masses 1e-4..1e4: worst relative error {worst:e}");
}

/// A random network: `n` masses from 1e-4 to 1e4 kg, springs from 1 to 1e8 N/m between
/// random pairs and to the road, dampers, an inerter and a lever between random pairs, a
/// force and a base motion, every output kind.
fn random_network(seed: u64, n: usize) -> String {
    let mut state = seed;
    let mut u = || uniform(&mut state);
    let mut text = String::from("input road\n");
    for i in 0..n {
        text.push_str(&format!(
            "mass m{i} = {:e} kg\n",
            10f64.powf(-4.0 + 8.0 * u())
        ));
    }
    let pick = |u: &mut dyn FnMut() -> f64| {
        let a = (u() * n as f64) as usize % n;
        let b = (a + 1 + (u() * (n - 1) as f64) as usize) % n;
        (a, b)
    };
    for e in 0..2 * n {
        let (a, b) = pick(&mut u);
        let k = 10f64.powf(8.0 * u());
        text.push_str(&format!(
            "spring s{e} (m{a}, m{b}) k = {k:e} N/m, loss = 0.02\n"
        ));
    }
    for e in 0..3 {
        let a = (u() * n as f64) as usize % n;
        let k = 10f64.powf(8.0 * u());
        text.push_str(&format!("spring g{e} (road, m{a}) k = {k:e} N/m\n"));
    }
    for e in 0..n / 2 {
        let (a, b) = pick(&mut u);
        let c = 10f64.powf(-1.0 + 4.0 * u());
        text.push_str(&format!("damper d{e} (m{a}, m{b}) c = {c:e} N*s/m\n"));
    }
    let (a, b) = pick(&mut u);
    text.push_str(&format!(
        "inerter b0 (m{a}, m{b}) b = {:e} kg\n",
        10f64.powf(-2.0 + 4.0 * u())
    ));
    let (a, b) = pick(&mut u);
    text.push_str(&format!(
        "lever l0 (m{a}, m{b}) ratio = {:.3}, mass = {:e} kg\n",
        1.2 + 3.0 * u(),
        10f64.powf(-3.0 + 4.0 * u())
    ));
    text.push_str(&format!(
        "force push at m{}\noutput x = m{}\noutput v = vel(m{} - m{})\noutput F = force(s0)\n",
        n - 1,
        n / 2,
        1,
        n - 2
    ));
    text
}

#[test]
fn random_ill_conditioned_networks_are_accurate() {
    let mut worst = 0.0f64;
    for seed in 0..6 {
        let text = random_network(seed, 14);
        let model = compile(&text);
        let (w, n) = assert_accurate(
            &format!("random network {seed}"),
            &model,
            &log_grid(0.01, 1e4, 25),
            false,
        );
        worst = worst.max(w);
        // Only the difference output `v` may cancel, at the lowest frequencies.
        assert!(
            n <= 12,
            "random network {seed}: {n} of 25 frequencies reported"
        );
    }
    eprintln!("random networks: worst relative error {worst:e}");
}

#[test]
fn an_ill_conditioned_frequency_is_reported() {
    // Two undamped masses: at a frequency a few ulps from the in-phase resonance, `Z` has a
    // condition number near 1 / eps and the factorisation cannot be refined to 1e-12.
    let model = compile(
        "input road\nmass a = 1 kg\nmass b = 1 kg\nspring k0 (road, a) k = 1 kN/m\n\
         spring k1 (a, b) k = 1 kN/m\noutput x = b\n",
    );
    // w^2 = k (3 - sqrt 5) / 2 m; the grid: a few ulps around it, and half of it.
    let f0 = (1000.0 * (3.0 - 5f64.sqrt()) / 2.0).sqrt() / TAU;
    let mut freqs: Vec<f64> = (-6..=6)
        .map(|k: i32| f0 * (1.0 + k as f64 * f64::EPSILON))
        .collect();
    freqs.push(0.5 * f0);
    for solver in SOLVERS {
        let frf = sweep(&model, &freqs, solver);
        // Some of the near-resonant frequencies are reported (or exactly singular)...
        let near = freqs.len() - 1;
        let flagged = frf.inaccurate.len() + frf.singular_hz.len();
        assert!(
            flagged >= near / 2 && !frf.inaccurate.is_empty(),
            "{solver:?}: {frf:?}"
        );
        for i in &frf.inaccurate {
            assert!(i.relative_error > ACCURACY_TARGET && i.frequency_hz != 0.5 * f0);
        }
        // ... and the one far from it is not.
        assert!(!frf.singular_hz.contains(&(0.5 * f0)));
    }
}

// ---------------------------------------------------------------------------------------
// A channel evaluated many times in one workspace.

/// `ChannelResponse` keeps its workspace from one evaluation to the next (a study
/// evaluates it thousands of times per design point): every value, in any order and
/// after a frequency where the solve fails, is the closed form of the 2-DOF quarter car
/// with a hysteretic tire, `T = kt* (ks + i w cs) / det Z`, solved here by Cramer's rule.
#[test]
fn a_channel_reused_across_frequencies_is_the_closed_form() {
    let (mb, mw, ks, cs, kt, eta) = (400.0, 40.0, 2.0e4, 1.5e3, 2.0e5, 0.05);
    let model = compile(&format!(
        "model qc\ninput road\nmass body = {mb} kg\nmass wheel = {mw} kg\n\
         spring tire (road, wheel) k = {kt} N/m, loss = {eta}\n\
         spring susp (wheel, body) k = {ks} N/m\ndamper shock (wheel, body) c = {cs} N*s/m\n\
         output T = body\n"
    ));
    let exact = |f: f64| {
        let w = TAU * f;
        let kt = c64::new(kt, kt * eta);
        let s = c64::new(ks, w * cs);
        let det = (kt + s - w * w * mw) * (s - w * w * mb) - s * s;
        kt * s / det
    };
    let (o, i) = (0, 0);
    let mut channel = qcar::analysis::ChannelResponse::new(&model, o, i).unwrap();
    let mut freqs = log_grid(0.05, 2000.0, 400);
    // Scrambled, so that each evaluation follows an unrelated one; a NaN frequency (its
    // solve fails) in between.
    freqs.sort_by_key(|f| (f.to_bits().wrapping_mul(0x9E37_79B9_7F4A_7C15)) >> 40);
    freqs.insert(200, f64::NAN);
    let mut worst = 0.0f64;
    for &f in &freqs {
        let v = channel.value(f);
        if f.is_nan() {
            assert!(v.re.is_nan() && v.im.is_nan(), "{v:?} at NaN Hz");
            continue;
        }
        let e = exact(f);
        worst = worst.max((v - e).norm() / e.norm());
    }
    assert!(worst <= 1e-12, "worst relative error {worst:e}");
}

// ---------------------------------------------------------------------------------------
// The unrefined solve's error bound (`SweepSystem::rough_response`), which lets a study
// scan its grid without refinement.

/// A random small chain on a moving base: 2..12 masses from 1e-3 to 1e3 kg, springs from
/// 10 N/m to 1e8 N/m (stiffness ratios up to 1e7 side by side), some hysteretic, some
/// dampers, a force at its far end; outputs of one free term, two free terms (a
/// difference), a velocity, an acceleration and an element's force.
fn random_chain(seed: u64) -> String {
    let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let n = 2 + (uniform(&mut state) * 11.0) as usize;
    let mut text = String::from("input road\n");
    for i in 0..n {
        let m = 10f64.powf(-3.0 + 6.0 * uniform(&mut state));
        text.push_str(&format!("mass m{i} = {m:e} kg\n"));
    }
    for i in 0..n {
        let from = if i == 0 {
            "road".to_string()
        } else {
            format!("m{}", i - 1)
        };
        let k = 10f64.powf(1.0 + 7.0 * uniform(&mut state));
        let loss = if uniform(&mut state) < 0.5 { 0.0 } else { 0.1 };
        text.push_str(&format!(
            "spring k{i} ({from}, m{i}) k = {k:e} N/m, loss = {loss}\n"
        ));
        if uniform(&mut state) < 0.4 {
            let c = 10f64.powf(-1.0 + 3.0 * uniform(&mut state));
            text.push_str(&format!("damper c{i} ({from}, m{i}) c = {c:e} N*s/m\n"));
        }
    }
    text.push_str(&format!(
        "force push at m{last}\noutput far = m{last}\noutput rel = m{last} - m0\n\
         output v = vel(m{mid})\noutput a = acc(m0)\noutput F = force(k{last})\n",
        last = n - 1,
        mid = n / 2
    ));
    text
}

/// Where `rough_response` gives a bound, the unrefined response is within it of the
/// double-double reference, on random small chains (well and badly conditioned, lossless
/// ones included, across their resonances), for every output and both inputs.
#[test]
fn the_unrefined_error_bound_holds_on_random_chains() {
    let (mut bounded, mut tight, mut refused) = (0usize, 0usize, 0usize);
    for seed in 0..60u64 {
        let text = random_chain(seed);
        let model = compile(&text);
        let system = qcar::analysis::SweepSystem::new(&model).unwrap();
        let mut ws = system.workspace();
        for &f in &log_grid(0.01, 1e4, 57) {
            let reference = reference(&model, f);
            for (o, output) in model.outputs.iter().enumerate() {
                for (i, input) in model.inputs.iter().enumerate() {
                    let exact = reference
                        .iter()
                        .find(|r| r.0 == output.name && r.1 == input.name)
                        .unwrap()
                        .2;
                    let Some((t, bound)) = system.rough_response(TAU * f, &mut ws, o, i) else {
                        refused += 1;
                        continue;
                    };
                    bounded += 1;
                    let error = (t - exact).norm() / t.norm();
                    assert!(
                        error <= bound,
                        "seed {seed}, {} / {} at {f} Hz: error {error:e} above the bound \
                         {bound:e}\n{text}",
                        output.name,
                        input.name
                    );
                    if bound <= 1e-8 {
                        tight += 1;
                    }
                }
            }
        }
    }
    // The bound is there (the test can fail) and mostly useful.
    assert!(
        bounded > 10_000 && tight > bounded / 2,
        "{bounded} {tight} {refused}"
    );
}

/// Near an undamped resonance (a few ulps away, condition number ~1 / eps) the unrefined
/// answer is poor, and the bound says so: it covers the error and is far above what a
/// study accepts, so the scan evaluates such a sample refined.
#[test]
fn the_unrefined_error_bound_is_large_where_the_solve_is_ill_conditioned() {
    let model = compile(
        "input road\nmass a = 1 kg\nmass b = 1 kg\nspring k0 (road, a) k = 1 kN/m\n\
         spring k1 (a, b) k = 1 kN/m\noutput x = b\noutput d = b - a\n",
    );
    let f0 = (1000.0 * (3.0 - 5f64.sqrt()) / 2.0).sqrt() / TAU;
    let system = qcar::analysis::SweepSystem::new(&model).unwrap();
    let mut ws = system.workspace();
    let mut checked = 0;
    for k in (-6..=6).filter(|&k: &i32| k != 0) {
        let f = f0 * (1.0 + k as f64 * 4.0 * f64::EPSILON);
        let reference = reference(&model, f);
        for (o, exact) in reference.iter().enumerate() {
            let Some((t, bound)) = system.rough_response(TAU * f, &mut ws, o, 0) else {
                continue;
            };
            let error = (t - exact.2).norm() / t.norm();
            assert!(error <= bound, "{f} Hz: error {error:e}, bound {bound:e}");
            assert!(bound > 1e-6, "{f} Hz: bound {bound:e}");
            checked += 1;
        }
    }
    assert!(checked >= 10, "{checked}");
    // Far from it the bound is small.
    let (_, bound) = system
        .rough_response(TAU * 0.5 * f0, &mut ws, 0, 0)
        .unwrap();
    assert!(bound < 1e-12, "{bound:e}");
}

/// A study's extrema search with the unrefined scan (`ChannelResponse::extrema`) finds
/// exactly the extrema, frequencies and magnitudes bit for bit, of the all-refined scan
/// (`extrema_with_roots` on `ChannelResponse::magnitude`), on the paper's 5-DOF model over
/// beta and on random chains.
#[test]
fn the_unrefined_scan_finds_the_refined_scans_extrema() {
    use qcar::analysis::{ChannelResponse, ChannelRoots, extrema_with_roots};
    let mut models: Vec<Model> = [1.0, 4.0, 37.5, 100.0, 200.0]
        .iter()
        .map(|beta| {
            compile_model(
                "models/paper/antiresonant_5dof.qcar",
                None,
                &[("beta", &format!("{beta}"))],
            )
        })
        .collect();
    models.extend((0..12u64).map(|seed| compile(&random_chain(seed))));
    let grid = log_grid(0.1, 1000.0, 2000);
    let mut found = 0;
    for model in &models {
        for o in 0..model.outputs.len() {
            let roots = ChannelRoots::of(model, o, 0);
            let mut scanned = ChannelResponse::new(model, o, 0).unwrap();
            let mut refined = ChannelResponse::new(model, o, 0).unwrap();
            let fast = scanned.extrema(&grid, &roots);
            let slow = extrema_with_roots(&grid, &roots, |f| refined.magnitude(f));
            assert_eq!(fast, slow, "{} output {o}", model.name);
            found += fast.len();
        }
    }
    assert!(found > 50, "{found}");
}

// ---------------------------------------------------------------------------------------
// Random chains: the tridiagonal engine's one-pass residual.

/// A random chain of `n` masses (1e-3 .. 1e3 kg) on a moving base: between neighbours a
/// hysteretic spring (1 .. 1e8 N/m), written either way round, and now and then a damper,
/// an inerter or a lever of ratio 2 (exact forms, in the chain's residual pass); levers of
/// random ratio at both ends (one on the base: a prescribed term) and a spring to the base
/// in the middle; a force at the far end; the statements shuffled; every output kind.
fn random_long_chain(seed: u64, n: usize) -> String {
    let mut state = seed;
    let mut u = || uniform(&mut state);
    let mut lines = Vec::new();
    for i in 0..n {
        lines.push(format!("mass m{i} = {:e} kg", 10f64.powf(-3.0 + 6.0 * u())));
    }
    for i in 0..n {
        let prev = if i == 0 {
            "road".to_string()
        } else {
            format!("m{}", i - 1)
        };
        let (a, b) = if u() < 0.5 {
            (prev.clone(), format!("m{i}"))
        } else {
            (format!("m{i}"), prev.clone())
        };
        let k = 10f64.powf(8.0 * u());
        let loss = 0.1 * u();
        lines.push(format!(
            "spring s{i} ({a}, {b}) k = {k:e} N/m, loss = {loss:.4}"
        ));
        if i == 0 {
            continue;
        }
        let pick = u();
        if pick < 0.25 {
            let c = 10f64.powf(-1.0 + 4.0 * u());
            lines.push(format!("damper d{i} ({a}, {b}) c = {c:e} N*s/m"));
        } else if pick < 0.4 {
            let m = 10f64.powf(-3.0 + 4.0 * u());
            lines.push(format!("inerter b{i} ({a}, {b}) b = {m:e} kg"));
        } else if pick < 0.5 {
            let m = 10f64.powf(-3.0 + 4.0 * u());
            lines.push(format!(
                "lever l{i} ({prev}, m{i}) ratio = 2, mass = {m:e} kg"
            ));
        }
    }
    lines.push(format!(
        "lever base_arm (road, m0) ratio = {:.4}, mass = {:e} kg",
        1.1 + 3.0 * u(),
        10f64.powf(-2.0 + 2.0 * u())
    ));
    lines.push(format!(
        "lever tip_arm (m{}, m{}) ratio = {:.4}, mass = {:e} kg",
        n - 2,
        n - 1,
        1.1 + 3.0 * u(),
        10f64.powf(-2.0 + 2.0 * u())
    ));
    lines.push(format!(
        "spring g0 (road, m{}) k = {:e} N/m",
        n / 2,
        10f64.powf(6.0 * u())
    ));
    // Shuffled (Fisher-Yates): the chain's order is found, not given.
    for i in (1..lines.len()).rev() {
        let j = (u() * (i + 1) as f64) as usize % (i + 1);
        lines.swap(i, j);
    }
    let mut text = String::from("input road\n");
    for line in lines {
        text.push_str(&line);
        text.push('\n');
    }
    text.push_str(&format!(
        "force push at m{last}\noutput far = m{last}\noutput mid = acc(m{mid})\n\
         output v = vel(m{one})\noutput F = force(s1)\n",
        last = n - 1,
        mid = n / 2,
        one = 1
    ));
    text
}

#[test]
fn random_chains_agree_with_the_double_double_reference() {
    let mut worst = 0.0f64;
    for seed in 0..8 {
        let text = random_long_chain(seed, 12 + 5 * seed as usize);
        let model = compile(&text);
        let system = qcar::analysis::SweepSystem::new(&model).unwrap();
        assert_eq!(
            system.solver(),
            qcar::analysis::SolverKind::Banded { lower: 1, upper: 1 },
            "seed {seed}: not the tridiagonal engine\n{text}"
        );
        // An odd number of frequencies: pairs and a last one alone.
        let freqs = log_grid(0.01, 1e4, 31);
        let (w, _) = assert_accurate(&format!("random chain {seed}"), &model, &freqs, false);
        worst = worst.max(w);
        // Where the difference output `v` cancels (low frequencies) or a response is
        // tiny, a frequency may be reported; the chain's residual reports no more of them
        // than the sparse LU's general one.
        let chain = sweep(&model, &freqs, Solver::Banded).inaccurate.len();
        let general = sweep(&model, &freqs, Solver::SparseLu).inaccurate.len();
        eprintln!("random chain {seed}: {chain} / {general} of 31 frequencies reported");
        assert!(
            chain <= general + 1,
            "random chain {seed}: {chain} frequencies reported, {general} by the sparse LU"
        );
        // A frequency solved alone gives bitwise the sweep's value (solved in a pair).
        let frf = sweep(&model, &freqs, Solver::Auto);
        let mut scratch = Vec::new();
        for (k, &f) in freqs.iter().enumerate() {
            let alone = system.responses_at(TAU * f, &mut scratch).unwrap();
            for (r, value) in alone.iter().enumerate() {
                let paired = frf.responses[r].values[k];
                assert!(
                    value.re.to_bits() == paired.re.to_bits()
                        && value.im.to_bits() == paired.im.to_bits(),
                    "seed {seed} at {f} Hz, response {r}: {value} alone, {paired} in the sweep"
                );
            }
        }
    }
    eprintln!("random chains: worst relative error {worst:e}");
}
