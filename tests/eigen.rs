//! Poles, zeros and modes: the paper's numbers, closed forms, consistency with the
//! frequency response, and random networks against independent dense computations
//! (the test's own matrices; companion eigenvalues; Newton on the determinant).

mod common;

use common::networks::{Kind, Net, Output, Rng, dense_matrices, generate_with, max_loss};
use common::{compile_model, qcar_response};
use qcar::analysis::{self, Pole};
use qcar::c64;
use qcar::faer::Mat;
use qcar::model::{CompileOptions, Model};
use std::f64::consts::TAU;

fn poles_hz(model: &Model) -> Vec<Pole> {
    analysis::poles(model).unwrap()
}

#[test]
fn quarter_car_2dof_poles_are_the_papers() {
    let model = compile_model("models/paper/quarter_car_2dof.qcar", None, &[]);
    let poles = poles_hz(&model);
    assert_eq!(poles.len(), 2, "{poles:?}");
    // Paper: lambda / 2pi = -0.316 +/- 1.02i and -3.93 +/- 9.50i (Hz).
    let printed = [(-0.316, 1.02), (-3.93, 9.50)];
    for (p, (re, im)) in poles.iter().zip(printed) {
        assert!((p.lambda.re / TAU - re).abs() < 0.0051, "{p:?}");
        assert!((p.damped_frequency_hz() - im).abs() < 0.0051, "{p:?}");
    }
    let bounce = poles[0].damping_ratio();
    assert!((bounce - 0.3).abs() < 0.01, "bounce damping ratio {bounce}");
    // ... and 0.316 / sqrt(0.316^2 + 1.02^2), the paper's way of writing it.
    assert!((bounce - 0.316 / (0.316_f64.powi(2) + 1.02_f64.powi(2)).sqrt()).abs() < 0.002);
}

#[test]
fn quarter_car_2dof_zero_is_the_suspension_corner() {
    // T = ktr (ks + s cs) / det: one finite zero at s = -ks/cs.
    let model = compile_model("models/paper/quarter_car_2dof.qcar", None, &[]);
    let zeros = analysis::zeros(&model, 0, 0).unwrap();
    assert_eq!(zeros.len(), 1, "{zeros:?}");
    let exact = -22e3 / 2.2e3;
    assert!(
        (zeros[0].s - c64::new(exact, 0.0)).norm() < 1e-9 * exact.abs(),
        "{:?}",
        zeros[0]
    );
}

#[test]
fn lever_isolator_zero_and_pole_are_the_closed_forms() {
    let model = compile_model("models/paper/lever_isolator_sdof.qcar", None, &[]);
    let (m, mu, alpha) = (1.0, 0.001, 11.1);
    let k = m * TAU * TAU;
    let mis = mu * m;
    let wz = (k / (mis * alpha * (alpha - 1.0))).sqrt();
    let wp = (k / (m + mis * alpha * alpha)).sqrt();
    let poles = poles_hz(&model);
    assert_eq!(poles.len(), 1);
    assert!(
        (poles[0].lambda - c64::new(0.0, wp)).norm() < 1e-9 * wp,
        "{poles:?}"
    );
    let zeros = analysis::zeros(&model, 0, 0).unwrap();
    assert_eq!(zeros.len(), 1);
    assert!(
        (zeros[0].s - c64::new(0.0, wz)).norm() < 1e-9 * wz,
        "{zeros:?}"
    );
    let modes = analysis::modes(&model).unwrap();
    assert!((modes[0].frequency_hz - wp / TAU).abs() < 1e-9 * wp);
}

#[test]
fn antiresonant_5dof_zero_is_the_isolators_in_every_case() {
    for (case, alpha, mis, beta) in [
        ("fig8", 3.3_f64, 0.5_f64, 100.0_f64),
        ("fig9", 2.17, 0.5, 100.0),
        ("fig10", 1.35, 0.5, 10.0),
        ("fig11", 2.3, 0.05, 4.0),
    ] {
        let model = compile_model("models/paper/antiresonant_5dof.qcar", Some(case), &[]);
        let kis = (1.0 + beta) * 22e3;
        let wz: f64 = (kis / (mis * alpha * (alpha - 1.0))).sqrt();
        let zeros = analysis::zeros(&model, 0, 0).unwrap();
        let closest = zeros
            .iter()
            .min_by(|a, b| (a.s.im - wz).abs().total_cmp(&(b.s.im - wz).abs()))
            .unwrap();
        assert!(
            (closest.s - c64::new(0.0, wz)).norm() < 1e-7 * wz,
            "{case}: {zeros:?} vs {wz}"
        );
        // The other zero is the suspension's corner -ks/cs, the same for every beta.
        assert_eq!(zeros.len(), 2, "{case}: {zeros:?}");
        assert!((zeros[0].s.re + 10.0).abs() < 1e-8, "{case}: {zeros:?}");
    }
}

#[test]
fn quarter_car_4dof_has_two_tire_resonances_in_the_real_tire_range() {
    let model = compile_model("models/paper/quarter_car_4dof.qcar", None, &[]);
    let poles = poles_hz(&model);
    let tire: Vec<f64> = poles
        .iter()
        .map(|p| p.damped_frequency_hz())
        .filter(|f| *f > 50.0)
        .collect();
    assert_eq!(tire.len(), 2, "{poles:?}");
    assert!(tire.iter().all(|f| (100.0..250.0).contains(f)), "{tire:?}");
    // Structural damping gamma gives each lightly damped mode zeta ~ gamma / 2.
    for p in poles.iter().filter(|p| p.damped_frequency_hz() > 50.0) {
        assert!((p.damping_ratio() - 0.05).abs() < 0.002, "{p:?}");
    }
}

/// |T| vanishes at each zero on the imaginary axis and blows up near each lightly damped
/// pole, through the frequency response.
#[test]
fn zeros_and_poles_are_consistent_with_the_frequency_response() {
    for (file, case) in [
        ("models/paper/lever_isolator_sdof.qcar", None),
        ("models/paper/antiresonant_5dof.qcar", Some("fig8")),
        ("models/paper/antiresonant_5dof.qcar", Some("fig11")),
        ("models/paper/quarter_car_4dof.qcar", None),
    ] {
        let model = compile_model(file, case, &[]);
        let (out, inp) = (&model.outputs[0].name, &model.inputs[0].name);
        for z in analysis::zeros(&model, 0, 0).unwrap() {
            if z.s.re.abs() < 1e-6 * z.s.norm() {
                let f = z.s.im / TAU;
                let at = qcar_response(&model, out, inp, f).norm();
                let off = qcar_response(&model, out, inp, f * 1.01).norm();
                assert!(
                    at < 1e-6 * off,
                    "{file} {case:?}: |T({f} Hz)| = {at} vs {off}"
                );
            }
        }
        // Near a pole |T| grows like 1/distance: a thousand times closer, a thousand
        // times larger (a pole cancelled by a nearby zero, as in fig8, still shows).
        for p in poles_hz(&model) {
            let l = p.lambda;
            let near = analysis::transfer_at(&model, 0, 0, l + c64::new(1e-7 * l.norm(), 0.0))
                .unwrap()
                .norm();
            let far = analysis::transfer_at(&model, 0, 0, l + c64::new(1e-4 * l.norm(), 0.0))
                .unwrap()
                .norm();
            assert!(
                near > 300.0 * far,
                "{file} {case:?}: no pole at {l} ({near} vs {far})"
            );
        }
        // And a lightly damped pole that no zero sits near is a peak of |T(i w)|.
        let zeros = analysis::zeros(&model, 0, 0).unwrap();
        for p in poles_hz(&model).iter().filter(|p| p.damping_ratio() < 0.1) {
            let f = p.damped_frequency_hz();
            if zeros.iter().any(|z| (z.frequency_hz() - f).abs() < 0.2 * f) {
                continue;
            }
            let at = qcar_response(&model, out, inp, f).norm();
            let flanks = qcar_response(&model, out, inp, f / 1.5)
                .norm()
                .min(qcar_response(&model, out, inp, f * 1.5).norm());
            // An undamped pole computed exactly puts the frequency on the singularity
            // itself: a response that is not finite there is the strongest resonance.
            assert!(
                !at.is_finite() || at > 3.0 * flanks,
                "{file} {case:?}: no resonance at {f} Hz ({at} vs {flanks})"
            );
        }
    }
}

#[test]
fn modes_name_body_bounce_and_wheel_hop() {
    let model = compile_model("models/paper/quarter_car_2dof.qcar", None, &[]);
    let modes = analysis::modes(&model).unwrap();
    let name = |m: &analysis::Mode| {
        let (e, share) = m
            .kinetic_energy_fraction
            .iter()
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        (model.elements[*e].name.clone(), *share)
    };
    assert_eq!(name(&modes[0]).0, "body");
    assert_eq!(name(&modes[1]).0, "wheel");
    assert!(name(&modes[0]).1 > 0.99);
    // Undamped 2-DOF frequencies from the characteristic quadratic.
    let (ms, mus, ks, kt): (f64, f64, f64, f64) = (454.0, 45.4, 22e3, 176e3);
    let b = (ks + kt) / mus + ks / ms;
    let c = ks * kt / (ms * mus);
    let w1 = ((b - (b * b - 4.0 * c).sqrt()) / 2.0).sqrt();
    let w2 = ((b + (b * b - 4.0 * c).sqrt()) / 2.0).sqrt();
    assert!((modes[0].frequency_hz - w1 / TAU).abs() < 1e-9 * w1);
    assert!((modes[1].frequency_hz - w2 / TAU).abs() < 1e-9 * w2);
    // Effective masses (participation squared) add up to the total mass for base motion.
    let total: f64 = modes.iter().map(|m| m.participation[0].powi(2)).sum();
    assert!((total - (ms + mus)).abs() < 1e-6 * (ms + mus), "{total}");
}

// ---- random networks against independent dense computations --------------------------

fn to_mat_c(a: &[Vec<c64>], rows: usize) -> Mat<c64> {
    Mat::from_fn(rows, rows, |i, j| a[i][j])
}

/// The test's own `Z(s) = s^2 M + s C + K` over the free coordinates.
fn z_free(net: &Net, s: c64) -> Vec<Vec<c64>> {
    let (m, c, k) = dense_matrices(net);
    let nf = net.n_free;
    (0..nf)
        .map(|i| {
            (0..nf)
                .map(|j| s * s * m[i][j] + s * c[i][j] + k[i][j])
                .collect()
        })
        .collect()
}

/// `d/ds log det P(s) = tr(P^{-1} P'(s))`, by a dense solve.
fn log_det_derivative(p: &[Vec<c64>], dp: &[Vec<c64>]) -> c64 {
    let n = p.len();
    let a = to_mat_c(p, n);
    let b = to_mat_c(dp, n);
    use qcar::faer::linalg::solvers::Solve;
    let x = a.partial_piv_lu().solve(&b);
    (0..n).fold(c64::new(0.0, 0.0), |acc, i| acc + x[(i, i)])
}

/// Newton's method on `det P(s)` from `s0`, with `P` and `P'` given as functions.
fn newton_root(
    p: impl Fn(c64) -> Vec<Vec<c64>>,
    dp: impl Fn(c64) -> Vec<Vec<c64>>,
    s0: c64,
) -> c64 {
    let mut s = s0;
    for _ in 0..30 {
        let g = log_det_derivative(&p(s), &dp(s));
        if !(g.re.is_finite() && g.im.is_finite()) || g.norm() == 0.0 {
            break; // exactly on the root: P(s) is singular
        }
        let step = c64::new(1.0, 0.0) / g;
        s -= step;
        if step.norm() < 1e-15 * s.norm().max(1e-300) {
            break;
        }
    }
    s
}

/// Smallest over largest singular value of a dense complex matrix.
fn singularity(a: &[Vec<c64>]) -> f64 {
    let sv = to_mat_c(a, a.len()).singular_values().unwrap();
    sv.iter().cloned().fold(f64::INFINITY, f64::min) / sv.iter().cloned().fold(0.0, f64::max)
}

/// The degree of `det P(s)` in `s`, from how `|det|` grows far out.
fn determinant_degree(p: impl Fn(c64) -> Vec<Vec<c64>>, scale: f64) -> i64 {
    let log_abs_det = |s: c64| -> f64 {
        let a = p(s);
        let n = a.len();
        let lu = to_mat_c(&a, n).partial_piv_lu();
        let u = lu.U();
        (0..n).map(|i| u[(i, i)].norm().ln()).sum()
    };
    // The slope of log|det| against log|s| settles on the degree once |s| is beyond
    // every root, and drifts again where round-off takes over: take the first radius
    // at which two successive estimates agree on a whole number.
    let slope_at = |r: f64| {
        let s = c64::new(0.3 * r, 0.9 * r);
        (log_abs_det(s * 2.0) - log_abs_det(s)) / 2f64.ln()
    };
    let slopes: Vec<f64> = (0..16).map(|k| slope_at(scale * 10f64.powi(k))).collect();
    for w in slopes.windows(3) {
        let whole = |x: f64| (x - x.round()).abs() < 0.01;
        if w.iter().all(|x| whole(*x))
            && w[0].round() == w[1].round()
            && w[1].round() == w[2].round()
        {
            return w[0].round() as i64;
        }
    }
    panic!("the degree of det P did not settle")
}

fn typical_root_scale(net: &Net) -> f64 {
    let (m, _, k) = dense_matrices(net);
    let tr_m: f64 = (0..net.n_free).map(|i| m[i][i]).sum();
    let tr_k: f64 = (0..net.n_free).map(|i| k[i][i].re).sum();
    (tr_k / tr_m.max(1e-9)).sqrt()
}

fn check_poles(seed: u64, net: &Net, model: &Model) {
    let (m, c, _) = dense_matrices(net);
    let poles = analysis::poles(model).unwrap();
    let p = |s: c64| z_free(net, s);
    let dp = |s: c64| -> Vec<Vec<c64>> {
        (0..net.n_free)
            .map(|i| {
                (0..net.n_free)
                    .map(|j| s * (2.0 * m[i][j]) + c[i][j])
                    .collect()
            })
            .collect()
    };
    for pole in &poles {
        let refined = newton_root(p, dp, pole.lambda);
        assert!(
            (refined - pole.lambda).norm() <= 1e-6 * pole.lambda.norm().max(1e-6),
            "seed {seed}: pole {} refines to {refined}\n{}",
            pole.lambda,
            net.text
        );
    }
    if max_loss(net) == 0.0 {
        // Real pencil: conjugate pairs are reported once, real roots each.
        let counted: i64 = poles
            .iter()
            .map(|p| if p.lambda.im == 0.0 { 1 } else { 2 })
            .sum();
        let degree = determinant_degree(p, typical_root_scale(net));
        assert_eq!(counted, degree, "seed {seed}: {poles:?}\n{}", net.text);
    }
}

/// `P(s)` of the channel (output `o`, input `i`) as the test builds it.
fn bordered(net: &Net, o: usize, input: usize, s: c64) -> Vec<Vec<c64>> {
    let (m, c, k) = dense_matrices(net);
    let n = net.names.len();
    let nf = net.n_free;
    let z = |i: usize, j: usize| s * s * m[i][j] + s * c[i][j] + k[i][j];
    let n_disp = n - nf;
    let input_coord = (input < n_disp).then_some(nf + input);
    let mut p: Vec<Vec<c64>> = (0..nf)
        .map(|i| {
            let mut row: Vec<c64> = (0..nf).map(|j| z(i, j)).collect();
            row.push(match input_coord {
                Some(col) => z(i, col),
                None => c64::new(-net.force.as_ref().unwrap()[i], 0.0),
            });
            row
        })
        .collect();
    p.push(vec![c64::new(0.0, 0.0); nf + 1]);
    let (row, factor): (Vec<f64>, c64) = match &net.outputs[o].2 {
        Output::Disp(f) => (f.clone(), c64::new(1.0, 0.0)),
        Output::Vel(f) => (f.clone(), s),
        Output::Acc(f) => (f.clone(), s * s),
        Output::Force(e) => {
            let el = &net.elements[*e];
            let (d, _) = common::networks::reference_element(el, 1.0);
            let f = match el.kind {
                Kind::Spring { k, loss } => c64::new(k, k * loss),
                Kind::Damper { c } => s * c,
                Kind::Inerter { b } => s * s * b,
                Kind::Lever { mass, .. } => s * s * mass,
                Kind::MassAt { m } => s * s * m,
            };
            (d, f)
        }
    };
    for j in 0..nf {
        p[nf][j] = factor * row[j];
    }
    if let Some(col) = input_coord {
        p[nf][nf] = factor * row[col];
    }
    p
}

/// `T(s) = P_pp - row . Z_ff^{-1} col`, from the test's own bordered matrix.
fn transfer(net: &Net, o: usize, input: usize, s: c64) -> c64 {
    let p = bordered(net, o, input, s);
    let nf = net.n_free;
    let zff: Vec<Vec<c64>> = (0..nf).map(|i| p[i][..nf].to_vec()).collect();
    let col: Vec<c64> = (0..nf).map(|i| -p[i][nf]).collect();
    let x = common::dense_solve(&zff, &col);
    (0..nf).fold(p[nf][nf], |acc, j| acc + p[nf][j] * x[j])
}

fn check_zeros(seed: u64, net: &Net, model: &Model, rng: &mut Rng) {
    let o = rng.below(net.outputs.len());
    let input = rng.below(model.inputs.len());
    let zeros = match analysis::zeros(model, o, input) {
        Ok(z) => z,
        Err(analysis::EigenError::IdenticallyZero) => return,
        Err(e) => panic!("seed {seed}: {e}"),
    };
    check_zero_count(seed, net, model, o, input, &zeros);
    let p = |s: c64| bordered(net, o, input, s);
    let h = 1e-7;
    for z in &zeros {
        if z.s.norm() < 1e-9 {
            // A zero at s = 0 (a velocity, acceleration or damper-force output).
            let p0 = p(c64::new(0.0, 0.0));
            assert!(
                singularity(&p0) < 1e-9 || p0.iter().all(|r| r.iter().all(|x| x.norm() == 0.0)),
                "seed {seed}: no zero at 0\n{}",
                net.text
            );
            continue;
        }
        let dp = |s: c64| -> Vec<Vec<c64>> {
            let d = c64::new(h * s.norm(), 0.0);
            let (a, b) = (p(s + d), p(s - d));
            a.iter()
                .zip(&b)
                .map(|(ra, rb)| {
                    ra.iter()
                        .zip(rb)
                        .map(|(x, y)| (x - y) / (d * 2.0))
                        .collect()
                })
                .collect()
        };
        let refined = newton_root(p, dp, z.s);
        assert!(
            (refined - z.s).norm() <= 1e-5 * z.s.norm(),
            "seed {seed}: zero {} of {}/{} refines to {refined}\n{}",
            z.s,
            net.outputs[o].0,
            model.inputs[input].name,
            net.text
        );
    }
}

/// Real pencils: every finite zero is found (pairs once, real roots each), checked
/// against the degree of the test's own `det P(s)`.
fn check_zero_count(
    seed: u64,
    net: &Net,
    model: &Model,
    o: usize,
    input: usize,
    zeros: &[analysis::Zero],
) {
    if max_loss(net) != 0.0 {
        return;
    }
    // det P = T det Z_ff: a pole at which det P vanishes too is a cancelled pair (a part
    // of the network the input does not excite or the output does not see), not a zero.
    let weight = |l: c64| if l.im == 0.0 { 1 } else { 2 };
    let growth = |l: c64| {
        let near = transfer(net, o, input, l + c64::new(1e-7 * l.norm(), 0.0)).norm();
        let far = transfer(net, o, input, l + c64::new(1e-4 * l.norm(), 0.0)).norm();
        near / far
    };
    let poles = analysis::poles(model).unwrap();
    let near_zero = |l: c64| zeros.iter().any(|z| (z.s - l).norm() < 1e-4 * l.norm());
    // At a cancelled pole T stays finite: it does not grow as s closes in (a zero right
    // next to a pole also looks like that, so those are not counted as cancelled).
    let cancelled: i64 = poles
        .iter()
        .filter(|p| growth(p.lambda) < 10.0 && !near_zero(p.lambda))
        .map(|p| weight(p.lambda))
        .sum();
    // A pole whose growth is neither clean (~1000) nor flat is a nearly cancelled pair,
    // where the zero's position is ill-conditioned: it may or may not be resolved.
    let slack: i64 = poles
        .iter()
        .filter(|p| (10.0..500.0).contains(&growth(p.lambda)))
        .map(|p| weight(p.lambda))
        .sum();
    let counted: i64 = zeros.iter().map(|z| weight(z.s)).sum();
    let degree = determinant_degree(|s| bordered(net, o, input, s), typical_root_scale(net));
    let expected = degree - cancelled;
    assert!(
        counted <= expected && counted >= expected - slack,
        "seed {seed}: zeros of {}/{}: {counted} counted, {expected} expected (slack {slack}): {zeros:?}\n{}",
        net.outputs[o].0,
        model.inputs[input].name,
        net.text
    );
}

fn check_modes(seed: u64, net: &Net, model: &Model) {
    let (m, _, k) = dense_matrices(net);
    let nf = net.n_free;
    let modes = analysis::modes(model).unwrap();
    let mass = Mat::from_fn(nf, nf, |i, j| m[i][j]);
    let stiff = Mat::from_fn(nf, nf, |i, j| k[i][j].re);
    let sv = mass.singular_values().unwrap();
    let rank = sv.iter().filter(|s| **s > 1e-12 * sv[0]).count();
    assert_eq!(
        modes.len(),
        rank,
        "seed {seed}: one mode per mass direction\n{}",
        net.text
    );
    let k_norm = sv_max(&stiff);
    for mode in &modes {
        let w2 = (TAU * mode.frequency_hz).powi(2);
        let phi = Mat::from_fn(nf, 1, |i, _| mode.shape[i]);
        let residual = &stiff * &phi - &mass * &phi * w2;
        let res = (0..nf).map(|i| residual[(i, 0)].abs()).fold(0.0, f64::max);
        let scale = (k_norm + w2 * sv[0]) * (0..nf).map(|i| phi[(i, 0)].abs()).fold(0.0, f64::max);
        assert!(
            res <= 1e-8 * scale,
            "seed {seed}: K phi != w^2 M phi at {} Hz\n{}",
            mode.frequency_hz,
            net.text
        );
        let modal = (phi.transpose() * &mass * &phi)[(0, 0)];
        assert!(
            (modal - 1.0).abs() < 1e-8,
            "seed {seed}: phi^T M phi = {modal}"
        );
        let energy: f64 = mode.kinetic_energy_fraction.iter().map(|(_, f)| f).sum();
        assert!(
            (energy - 1.0).abs() < 1e-9 || energy == 0.0,
            "seed {seed}: energy fractions sum to {energy}"
        );
    }
    if rank == nf {
        // Independent: the standard eigenvalues of M^-1 K.
        use qcar::faer::linalg::solvers::Solve;
        let a = mass.partial_piv_lu().solve(&stiff);
        let mut reference: Vec<f64> = a
            .eigenvalues()
            .unwrap()
            .iter()
            .map(|l| l.re.max(0.0).sqrt() / TAU)
            .collect();
        reference.sort_by(f64::total_cmp);
        for (mode, f) in modes.iter().zip(&reference) {
            assert!(
                (mode.frequency_hz - f).abs() <= 1e-6 * f.max(1e-3),
                "seed {seed}: mode {} Hz vs {f} Hz\n{}",
                mode.frequency_hz,
                net.text
            );
        }
    }
}

fn sv_max(a: &Mat<f64>) -> f64 {
    a.singular_values()
        .unwrap()
        .iter()
        .cloned()
        .fold(0.0, f64::max)
}

#[test]
fn random_networks_poles_zeros_and_modes_agree_with_dense_computations() {
    for seed in 0..std::env::var("QCAR_EIGEN_SEEDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(200u64)
    {
        let net = generate_with(seed.wrapping_mul(0x9E37_79B9) ^ 0x5151, seed % 2 == 1);
        let model = qcar::compile_str(&net.text, &CompileOptions::default()).unwrap();
        check_poles(seed, &net, &model);
        let mut rng = Rng(seed);
        check_zeros(seed, &net, &model, &mut rng);
        check_modes(seed, &net, &model);
    }
}

/// An overdamped hysteretic oscillator: both roots of l^2 + 40 l + 100 (1 + 0.1 i) are
/// physical (decaying, first-order), though the loss pushes one below the real axis.
#[test]
fn overdamped_hysteretic_roots_are_both_reported() {
    let source = "input y\nmass m = 1 kg\nspring s (y, m) k = 100 N/m, loss = 0.1\ndamper d (y, m) c = 40 N*s/m\noutput x = m";
    let model = qcar::compile_str(source, &CompileOptions::default()).unwrap();
    let poles = analysis::poles(&model).unwrap();
    let k = c64::new(100.0, 10.0);
    let disc = (c64::new(1600.0, 0.0) - k * 4.0).sqrt();
    let mut exact = [
        (c64::new(-40.0, 0.0) + disc) / 2.0,
        (c64::new(-40.0, 0.0) - disc) / 2.0,
    ];
    exact.sort_by(|a, b| a.norm().total_cmp(&b.norm()));
    assert_eq!(poles.len(), 2, "{poles:?}");
    for (p, e) in poles.iter().zip(exact) {
        assert!((p.lambda - e).norm() < 1e-9 * e.norm(), "{p:?} vs {e}");
    }
    // A lightly damped hysteretic oscillator keeps one root of its pair, the Im > 0 one.
    let source = "input y\nmass m = 1 kg\nspring s (y, m) k = 100 N/m, loss = 0.1\noutput x = m";
    let model = qcar::compile_str(source, &CompileOptions::default()).unwrap();
    let poles = analysis::poles(&model).unwrap();
    let root = (-k).sqrt(); // +/- i 10 sqrt(1 + 0.1 i); the physical one has Im > 0, Re < 0
    let exact = if root.im > 0.0 { root } else { -root };
    assert_eq!(poles.len(), 1, "{poles:?}");
    assert!(
        (poles[0].lambda - exact).norm() < 1e-9 * exact.norm() && exact.im > 0.0 && exact.re < 0.0
    );
}

/// A free-free pair: a double rigid-body root at 0 (counted exactly) and the elastic
/// root i sqrt(k (1/m1 + 1/m2)).
#[test]
fn free_free_network_has_a_double_root_at_the_origin() {
    let source =
        "mass a = 1 kg\nmass b = 2 kg\nspring s (a, b) k = 100\nforce f at a\noutput x = b";
    let model = qcar::compile_str(source, &CompileOptions::default()).unwrap();
    let poles = analysis::poles(&model).unwrap();
    assert_eq!(poles.len(), 3, "{poles:?}");
    assert_eq!(
        (poles[0].lambda, poles[1].lambda),
        (c64::new(0.0, 0.0), c64::new(0.0, 0.0))
    );
    let w = (100.0_f64 * 1.5).sqrt();
    assert!(
        (poles[2].lambda - c64::new(0.0, w)).norm() < 1e-9 * w,
        "{poles:?}"
    );
    // x_b / F_a = k / (s^2 (m1 m2 s^2 + k (m1 + m2))): no finite zeros.
    assert!(analysis::zeros(&model, 0, 0).unwrap().is_empty());
}
