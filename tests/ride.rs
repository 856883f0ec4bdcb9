//! Ride on random roads (`qcar::analysis::ride`) against closed forms and independent
//! integrations.
//!
//! - Waviness 2 makes the road *velocity* white noise: the exact mean square of a stable
//!   output over 0..inf is `S_u / 2 * C P C^T` with `A P + P A^T + B B^T = 0` (the
//!   Lyapunov equation of a state space written here by hand, with the road velocity as
//!   its input). The quarter car's body acceleration, suspension travel and tyre force
//!   are checked with it.
//! - Band-limited values against a composite Simpson rule on a fine log grid of the
//!   response of the same network solved here as a dense complex system.
//! - The half car with `delay`: heave and pitch acceleration against the integral of
//!   `|H_f + H_r e^(-i w L / v)|^2 S(f)` with `H_f`, `H_r` from a hand-built 4-DOF system.

use qcar::analysis::ride::{RideRequest, Road, ride_rms};
use qcar::c64;
use qcar::faer::Mat;
use qcar::faer::linalg::solvers::Solve;
use std::f64::consts::{PI, TAU};

const QUARTER: &str = "
param ms  = 454 kg
param mus = 45.4 kg
param ktr = 176 kN/m
param ks  = 22 kN/m
param cs  = 2.2 kN*s/m
input road
mass  wheel = mus
mass  body  = ms
spring tire  (road, wheel)  k = ktr
spring susp  (wheel, body)  k = ks
damper shock (wheel, body)  c = cs
output body_acc = acc(body)
output travel   = wheel - body
output tyre     = force(tire)
sweep 0.1 Hz .. 100 Hz, 200 points, log
";

const MS: f64 = 454.0;
const MUS: f64 = 45.4;
const KTR: f64 = 176e3;
const KS: f64 = 22e3;
const CS: f64 = 2.2e3;

fn compile(text: &str) -> qcar::Model {
    qcar::compile_str(text, &qcar::CompileOptions::default()).expect("the model compiles")
}

fn rms_of(model: &qcar::Model, road: Road, v: f64, band: (f64, f64)) -> Vec<f64> {
    let request = RideRequest {
        outputs: (0..model.outputs.len()).map(|o| (o, None)).collect(),
    };
    ride_rms(model, road, v, band, &request)
        .expect("the RMS is computed")
        .iter()
        .map(|r| r.rms)
        .collect()
}

/// `X` with `A X + X A^T = -Q`, by the Kronecker form (n^2 unknowns, small n).
fn lyapunov(a: &Mat<f64>, q: &Mat<f64>) -> Mat<f64> {
    let n = a.nrows();
    let big = Mat::from_fn(n * n, n * n, |r, c| {
        // vec(X) column-major: index i + n j.
        let (i, j) = (r % n, r / n);
        let (k, l) = (c % n, c / n);
        let mut v = 0.0;
        if l == j {
            v += a[(i, k)];
        }
        if k == i {
            v += a[(j, l)];
        }
        v
    });
    let rhs = Mat::from_fn(n * n, 1, |r, _| -q[(r % n, r / n)]);
    let x = big.partial_piv_lu().solve(&rhs);
    Mat::from_fn(n, n, |i, j| x[(i + n * j, 0)])
}

/// The exact mean squares over 0..inf of body acceleration, travel and tyre force of the
/// quarter car on a road of waviness 2.
fn quarter_car_exact(road: Road, v: f64) -> [f64; 3] {
    assert_eq!(road.waviness, 2.0);
    // States: y1 = z_w - z_r, y2 = z_b - z_w, v_w, v_b; input u = road velocity.
    let a = Mat::from_fn(4, 4, |i, j| {
        let rows = [
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, -1.0, 1.0],
            [-KTR / MUS, KS / MUS, -CS / MUS, CS / MUS],
            [0.0, -KS / MS, CS / MS, -CS / MS],
        ];
        rows[i][j]
    });
    let b = [-1.0, 0.0, 0.0, 0.0];
    let q = Mat::from_fn(4, 4, |i, j| b[i] * b[j]);
    let p = lyapunov(&a, &q);
    // Road velocity PSD (one-sided, per Hz): (2 pi f)^2 Gd(n0) (f / (v n0))^-2 / v.
    let n0 = 0.1;
    let s_u = 4.0 * PI * PI * road.gd0_m3 * n0 * n0 * v;
    let outputs = [
        [0.0, -KS / MS, CS / MS, -CS / MS], // body acceleration
        [0.0, -1.0, 0.0, 0.0],              // travel = z_w - z_b
        [KTR, 0.0, 0.0, 0.0],               // tyre force (sign irrelevant)
    ];
    outputs.map(|c| {
        let mut cpc = 0.0;
        for i in 0..4 {
            for j in 0..4 {
                cpc += c[i] * p[(i, j)] * c[j];
            }
        }
        s_u / 2.0 * cpc
    })
}

#[test]
fn iso_8608_classes_are_the_geometric_means() {
    let b = Road::class('B').unwrap();
    assert_eq!(b.gd0_m3, 64e-6);
    assert_eq!(Road::class('a').unwrap().gd0_m3, 16e-6);
    assert_eq!(Road::class('H').unwrap().gd0_m3, 16e-6 * 4f64.powi(7));
    assert!(Road::class('I').is_none());
    // Gd(n0) at n0; n^-2 away from it; the temporal PSD at speed v is Gd(f / v) / v.
    assert_eq!(b.spatial_psd(0.1), 64e-6);
    assert!((b.spatial_psd(1.0) - 64e-8).abs() < 1e-20);
    let v = 20.0;
    assert!((b.temporal_psd(2.0, v) - b.spatial_psd(0.1) / v).abs() < 1e-18);
}

#[test]
fn quarter_car_on_white_road_velocity_matches_the_lyapunov_equation() {
    let model = compile(QUARTER);
    for (class, v) in [('B', 20.0), ('C', 10.0), ('A', 40.0)] {
        let road = Road::class(class).unwrap();
        let got = rms_of(&model, road, v, (0.0, f64::INFINITY));
        let exact = quarter_car_exact(road, v).map(f64::sqrt);
        for (name, (g, e)) in ["body_acc", "travel", "tyre"]
            .iter()
            .zip(got.iter().zip(exact))
        {
            let rel = (g - e).abs() / e;
            assert!(
                rel < 1e-8,
                "{name} class {class} at {v} m/s: {g} vs exact {e} ({rel:e})"
            );
        }
    }
}

#[test]
fn scaling_laws_of_the_road() {
    // The mean square is linear in Gd(n0); at waviness 2 also linear in the speed.
    let model = compile(QUARTER);
    let b = rms_of(
        &model,
        Road::class('B').unwrap(),
        20.0,
        (0.0, f64::INFINITY),
    );
    let c = rms_of(
        &model,
        Road::class('C').unwrap(),
        20.0,
        (0.0, f64::INFINITY),
    );
    let b2 = rms_of(
        &model,
        Road::class('B').unwrap(),
        80.0,
        (0.0, f64::INFINITY),
    );
    for k in 0..3 {
        assert!((c[k] / b[k] - 2.0).abs() < 1e-8);
        assert!((b2[k] / b[k] - 2.0).abs() < 1e-8);
    }
}

/// The quarter car's responses to the road at `f` Hz, by a dense 2x2 complex solve:
/// (body acceleration, travel, tyre force).
fn quarter_car_h(f: f64) -> [c64; 3] {
    let w = TAU * f;
    let s = c64::new(0.0, w);
    let z = |k: f64, c: f64| c64::new(k, 0.0) + s * c;
    // [wheel, body]
    let z11 = s * s * MUS + z(KTR + KS, CS);
    let z12 = -z(KS, CS);
    let z22 = s * s * MS + z(KS, CS);
    let (r1, r2) = (c64::new(KTR, 0.0), c64::new(0.0, 0.0));
    let det = z11 * z22 - z12 * z12;
    let xw = (r1 * z22 - z12 * r2) / det;
    let xb = (z11 * r2 - z12 * r1) / det;
    [s * s * xb, xw - xb, (c64::new(1.0, 0.0) - xw) * KTR]
}

/// Composite Simpson on a log grid of `n` (even) intervals.
fn simpson_log(lo: f64, hi: f64, n: usize, g: impl Fn(f64) -> f64) -> f64 {
    let (a, b) = (lo.ln(), hi.ln());
    let h = (b - a) / n as f64;
    let mut sum = 0.0;
    for k in 0..=n {
        let u = a + h * k as f64;
        let f = u.exp();
        let w = if k == 0 || k == n {
            1.0
        } else if k % 2 == 1 {
            4.0
        } else {
            2.0
        };
        sum += w * g(f) * f;
    }
    sum * h / 3.0
}

#[test]
fn band_limited_rms_matches_a_fine_independent_integration() {
    let model = compile(QUARTER);
    for (class, waviness, v, band) in [
        ('B', 2.0, 20.0, (0.5, 80.0)),
        ('C', 2.5, 15.0, (1.0, 30.0)),
        ('B', 1.5, 30.0, (0.1, 100.0)),
    ] {
        let mut road = Road::class(class).unwrap();
        road.waviness = waviness;
        let got = rms_of(&model, road, v, band);
        for (k, name) in ["body_acc", "travel", "tyre"].iter().enumerate() {
            let reference = simpson_log(band.0, band.1, 400_000, |f| {
                quarter_car_h(f)[k].norm_sqr() * road.temporal_psd(f, v)
            })
            .sqrt();
            let rel = (got[k] - reference).abs() / reference;
            assert!(rel < 1e-8, "{name}: {} vs {reference} ({rel:e})", got[k]);
        }
    }
}

const HALF: &str = "
param m_body = 1200 kg
param I_body = 2100 kg*m^2
param a      = 1.2 m
param b      = 1.5 m
param mw     = 45 kg
param kt     = 176 kN/m
param kf     = 22 kN/m
param kr     = 25 kN/m
param cf     = 2.2 kN*s/m
param cr     = 1.8 kN*s/m
param speed  = 20 m/s
input road_f
input road_r = delay(road_f, (a + b) / speed)
mass  z     = m_body
mass  theta = I_body
point front = z + a * theta
point rear  = z - b * theta
mass wheel_f = mw
mass wheel_r = mw
spring tyre_f (road_f, wheel_f) k = kt
spring tyre_r (road_r, wheel_r) k = kt
spring susp_f  (wheel_f, front) k = kf
damper shock_f (wheel_f, front) c = cf
spring susp_r  (wheel_r, rear)  k = kr
damper shock_r (wheel_r, rear)  c = cr
output heave_acc = acc(z)
output pitch_acc = acc(theta)
";

/// The half car's heave and pitch accelerations per unit front road input, the rear
/// input delayed by `delay` s: `s^2 (X_f + X_r e^(-s T))` from a dense 4x4 solve.
fn half_car_h(f: f64, delay: f64) -> [c64; 2] {
    let (m, i, a, b, mw, kt) = (1200.0, 2100.0, 1.2, 1.5, 45.0, 176e3);
    let (kf, kr, cf, cr) = (22e3, 25e3, 2.2e3, 1.8e3);
    let w = TAU * f;
    let s = c64::new(0.0, w);
    // Coordinates [z, theta, wf, wr]; d_f = z + a theta - wf, d_r = z - b theta - wr.
    let mut zm = Mat::<c64>::zeros(4, 4);
    let mut add = |d: [f64; 4], coef: c64| {
        for p in 0..4 {
            for q in 0..4 {
                zm[(p, q)] += coef * (d[p] * d[q]);
            }
        }
    };
    add([1.0, a, -1.0, 0.0], c64::new(kf, 0.0) + s * cf);
    add([1.0, -b, 0.0, -1.0], c64::new(kr, 0.0) + s * cr);
    add([0.0, 0.0, 1.0, 0.0], c64::new(kt, 0.0));
    add([0.0, 0.0, 0.0, 1.0], c64::new(kt, 0.0));
    for (k, mass) in [m, i, mw, mw].into_iter().enumerate() {
        zm[(k, k)] += s * s * mass;
    }
    let rhs = |front: bool| {
        Mat::from_fn(4, 1, |r, _| match (r, front) {
            (2, true) | (3, false) => c64::new(kt, 0.0),
            _ => c64::new(0.0, 0.0),
        })
    };
    let lu = zm.partial_piv_lu();
    let xf = lu.solve(&rhs(true));
    let xr = lu.solve(&rhs(false));
    let e = c64::new((w * delay).cos(), -(w * delay).sin());
    [0, 1].map(|k| s * s * (xf[(k, 0)] + xr[(k, 0)] * e))
}

#[test]
fn half_car_with_the_wheelbase_delay_matches_an_independent_integration() {
    let road = Road::class('C').unwrap();
    for v in [10.0, 25.0] {
        let text = HALF.replace("speed  = 20 m/s", &format!("speed  = {v} m/s"));
        let model = compile(&text);
        assert_eq!(
            model.inputs.len(),
            1,
            "a delayed input is not an independent input"
        );
        assert_eq!(model.delayed.len(), 1);
        let band = (0.3, 40.0);
        let got = rms_of(&model, road, v, band);
        let delay = 2.7 / v;
        let mut reference = [0.0; 2];
        let mut in_phase = [0.0; 2];
        for (k, r) in reference.iter_mut().enumerate() {
            *r = simpson_log(band.0, band.1, 100_000, |f| {
                half_car_h(f, delay)[k].norm_sqr() * road.temporal_psd(f, v)
            })
            .sqrt();
            // Without the delay's phase (both wheels in phase) the answer differs: the
            // test can tell.
            in_phase[k] = simpson_log(band.0, band.1, 4_000, |f| {
                half_car_h(f, 0.0)[k].norm_sqr() * road.temporal_psd(f, v)
            })
            .sqrt();
        }
        for (k, name) in ["heave_acc", "pitch_acc"].iter().enumerate() {
            let rel = (got[k] - reference[k]).abs() / reference[k];
            assert!(
                rel < 1e-8,
                "{name} at {v} m/s: {} vs {} ({rel:e})",
                got[k],
                reference[k]
            );
            assert!((in_phase[k] - reference[k]).abs() > 1e-3 * reference[k]);
        }
    }
}

#[test]
fn a_diverging_band_is_refused_not_printed() {
    // Body displacement follows the road at low frequency: with waviness 2 its PSD grows
    // like 1/f^2 towards 0 Hz, and the mean square over 0..inf is infinite.
    let text = QUARTER.replace("output body_acc = acc(body)", "output body_acc = body");
    let model = compile(&text);
    let request = RideRequest {
        outputs: vec![(0, None)],
    };
    let r = ride_rms(
        &model,
        Road::class('B').unwrap(),
        20.0,
        (0.0, f64::INFINITY),
        &request,
    );
    assert!(r.is_err(), "{r:?}");
}

#[test]
fn a_model_in_huge_or_tiny_units_gives_the_same_ride() {
    // Every coefficient times 1e150 (or 1e-150): displacements and accelerations are the
    // same, forces scale with the coefficients; the squares of the forces pass the
    // largest double at 1e150 unless the road's PSD is applied before squaring.
    let model = compile(QUARTER);
    let road = Road::class('B').unwrap();
    let base = rms_of(&model, road, 20.0, (0.1, 100.0));
    for s in [1e150, 1e-150] {
        let text = QUARTER
            .replace("= 454 kg", &format!("= 454 kg * {s:e}"))
            .replace("= 45.4 kg", &format!("= 45.4 kg * {s:e}"))
            .replace("= 176 kN/m", &format!("= 176 kN/m * {s:e}"))
            .replace("= 22 kN/m", &format!("= 22 kN/m * {s:e}"))
            .replace("= 2.2 kN*s/m", &format!("= 2.2 kN*s/m * {s:e}"));
        let scaled = rms_of(&compile(&text), road, 20.0, (0.1, 100.0));
        for k in 0..2 {
            assert!(
                (scaled[k] / base[k] - 1.0).abs() < 1e-8,
                "{s:e} {k}: {scaled:?} {base:?}"
            );
        }
        assert!(
            (scaled[2] / (base[2] * s) - 1.0).abs() < 1e-8,
            "{s:e}: {scaled:?}"
        );
    }
}
