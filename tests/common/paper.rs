//! The paper's equations written out by hand, and a naive extremum search: references
//! that share no code with qcar.

use super::{dense_solve, log_grid};
use qcar::c64;
use std::f64::consts::TAU;

const I: c64 = c64 { re: 0.0, im: 1.0 };

fn c(re: f64) -> c64 {
    c64::new(re, 0.0)
}

/// The 5-DOF model's equations (11), written out for one case.
pub fn five_dof_reference(alpha: f64, mis: f64, beta: f64, f: f64) -> c64 {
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

/// A naive independent search: local extrema of `t` on a grid of its own, each refined by
/// golden-section search on `ln f`.
pub fn golden_extrema(
    t: impl Fn(f64) -> f64,
    from: f64,
    to: f64,
    n: usize,
) -> Vec<(f64, f64, bool)> {
    let grid = log_grid(from, to, n);
    let m: Vec<f64> = grid.iter().map(|&f| t(f)).collect();
    let mut out = Vec::new();
    for k in 1..n - 1 {
        let peak = m[k] > m[k - 1] && m[k] >= m[k + 1];
        let notch = m[k] < m[k - 1] && m[k] <= m[k + 1];
        if !(peak || notch) {
            continue;
        }
        let sign = if peak { -1.0 } else { 1.0 };
        let g = |x: f64| sign * t(x.exp());
        let (mut a, mut b) = (grid[k - 1].ln(), grid[k + 1].ln());
        let phi = (5f64.sqrt() - 1.0) / 2.0;
        for _ in 0..200 {
            let (x1, x2) = (b - phi * (b - a), a + phi * (b - a));
            if g(x1) < g(x2) {
                b = x2;
            } else {
                a = x1;
            }
        }
        let f = (0.5 * (a + b)).exp();
        out.push((f, t(f), peak));
    }
    out
}
