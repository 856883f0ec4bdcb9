//! The chain sweep at the limit (issue 16): nanoseconds per free coordinate per frequency
//! of qcar's refined tridiagonal sweep against a hand-written Thomas solve of the same
//! chain, on one thread, with the whole sweep's set-up timed apart.
//!
//! `cargo bench -p qcar --bench chain [-- N POINTS REPEATS]` (default 99999 50 7): the
//! quarter car on an N-segment tire chain, `N + 1` free coordinates, a log grid of
//! POINTS frequencies over 0.1 Hz .. 5 kHz. Prints medians.
//!
//! The baseline is the textbook algorithm at its cheapest: no pivoting, no scaling, no
//! refinement, one frequency at a time, `Z(w)`'s three diagonals formed inside the
//! elimination from `M`, `C`, `K` (as qcar does). It is what a user would write by hand
//! for a well-behaved chain; qcar pivots, equilibrates, and refines every frequency
//! against the element forms (bench/README.md).

use qcar::analysis::{SweepOptions, SweepSystem, frequency_response_with};
use qcar::c64;
use qcar::model::CompileOptions;
use std::hint::black_box;
use std::time::Instant;

fn chain_model(n: usize) -> String {
    format!(
        "component chain(n, m_total, k_total, loss = 0) (a, b) {{
    for i in 1 .. n-1 {{
        mass m[i] = m_total / (n - 1)
    }}
    spring s[1] (a, m[1]) k = n * k_total, loss = loss
    for i in 2 .. n-1 {{
        spring s[i] (m[i-1], m[i]) k = n * k_total, loss = loss
    }}
    spring s[n] (m[n-1], b) k = n * k_total, loss = loss
}}
param mus = 45.4 kg
input road
mass wheel = 0.96 * mus
mass body = 454 kg
use chain tire (n = {n}, m_total = 0.04 * mus, k_total = 176 kN/m, loss = 0.1) (road, wheel)
spring susp (wheel, body) k = 22 kN/m
damper shock (wheel, body) c = 2.2 kN*s/m
output T = body
"
    )
}

/// `M`, `C`, `K`'s free-free block as three diagonals in the chain's order, the road's
/// column of each, and the body's row.
struct Tri {
    n: usize,
    /// Per row `i`: `[A[i, i-1], A[i, i], A[i, i+1]]`.
    m: Vec<[f64; 3]>,
    c: Vec<[f64; 3]>,
    k: Vec<[c64; 3]>,
    /// `-(K_fp + i w C_fp - w^2 M_fp)`'s parts, per row.
    mp: Vec<f64>,
    cp: Vec<f64>,
    kp: Vec<c64>,
    out: usize,
}

fn tridiagonal(model: &qcar::Model) -> Tri {
    let nf = model.n_free;
    let mats = &model.matrices;
    // The path: neighbours from K's pattern, walked from an end.
    let mut nb = vec![Vec::new(); nf];
    for t in mats.stiffness.triplet_iter() {
        if t.row < nf && t.col < nf && t.row != t.col && !nb[t.row].contains(&t.col) {
            nb[t.row].push(t.col);
        }
    }
    let end = (0..nf).find(|&v| nb[v].len() == 1).expect("a chain");
    let mut order = vec![end];
    let mut prev = usize::MAX;
    while order.len() < nf {
        let v = *order.last().unwrap();
        let next = *nb[v].iter().find(|&&u| u != prev).unwrap();
        prev = v;
        order.push(next);
    }
    let mut pos = vec![0; nf];
    for (new, &old) in order.iter().enumerate() {
        pos[old] = new;
    }
    let mut tri = Tri {
        n: nf,
        m: vec![[0.0; 3]; nf],
        c: vec![[0.0; 3]; nf],
        k: vec![[c64::new(0.0, 0.0); 3]; nf],
        mp: vec![0.0; nf],
        cp: vec![0.0; nf],
        kp: vec![c64::new(0.0, 0.0); nf],
        out: 0,
    };
    let slot = |r: usize, c: usize| pos[c] + 1 - pos[r];
    for t in mats.mass.triplet_iter() {
        if t.row < nf && t.col < nf {
            tri.m[pos[t.row]][slot(t.row, t.col)] += *t.val;
        } else if t.row < nf {
            tri.mp[pos[t.row]] += *t.val;
        }
    }
    for t in mats.damping.triplet_iter() {
        if t.row < nf && t.col < nf {
            tri.c[pos[t.row]][slot(t.row, t.col)] += *t.val;
        } else if t.row < nf {
            tri.cp[pos[t.row]] += *t.val;
        }
    }
    for t in mats.stiffness.triplet_iter() {
        if t.row < nf && t.col < nf {
            tri.k[pos[t.row]][slot(t.row, t.col)] += *t.val;
        } else if t.row < nf {
            tri.kp[pos[t.row]] += *t.val;
        }
    }
    let body = model.coords.iter().position(|c| c.name == "body").unwrap();
    tri.out = pos[body];
    tri
}

/// The Thomas algorithm on `Z(w) x = b` at each frequency; returns the body's response.
fn thomas(tri: &Tri, omegas: &[f64], cp: &mut [c64], dp: &mut [c64]) -> Vec<c64> {
    let n = tri.n;
    let loaded: Vec<usize> = (0..n)
        .filter(|&i| tri.mp[i] != 0.0 || tri.cp[i] != 0.0 || tri.kp[i] != c64::new(0.0, 0.0))
        .collect();
    omegas
        .iter()
        .map(|&w| {
            let w2 = w * w;
            let z = |m: f64, c: f64, k: c64| k + c64::new(-w2 * m, w * c);
            // The right-hand side into `dp` (zero but on the few rows the road drives).
            dp.fill(c64::new(0.0, 0.0));
            for &i in &loaded {
                dp[i] = -z(tri.mp[i], tri.cp[i], tri.kp[i]);
            }
            let rhs = |dp: &[c64], i: usize| dp[i];
            let (mut c_prev, mut d_prev) = (c64::new(0.0, 0.0), c64::new(0.0, 0.0));
            for i in 0..n {
                let (m, c, k) = (&tri.m[i], &tri.c[i], &tri.k[i]);
                let a = z(m[0], c[0], k[0]);
                let b = z(m[1], c[1], k[1]);
                let up = z(m[2], c[2], k[2]);
                let denom = 1.0 / (b - a * c_prev);
                c_prev = up * denom;
                d_prev = (rhs(dp, i) - a * d_prev) * denom;
                cp[i] = c_prev;
                dp[i] = d_prev;
            }
            let mut x = dp[n - 1];
            let mut out = if tri.out == n - 1 {
                x
            } else {
                c64::new(0.0, 0.0)
            };
            for i in (0..n - 1).rev() {
                x = dp[i] - cp[i] * x;
                if i == tri.out {
                    out = x;
                }
            }
            out
        })
        .collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    // `cargo bench` passes `--bench`; the numbers are the arguments that parse.
    let args: Vec<usize> = std::env::args().filter_map(|a| a.parse().ok()).collect();
    let n = args.first().copied().unwrap_or(99_999);
    let points = args.get(1).copied().unwrap_or(50);
    let repeats = args.get(2).copied().unwrap_or(7);
    let model = qcar::compile_str(&chain_model(n), &CompileOptions::default()).unwrap();
    let nf = model.n_free;
    let freqs: Vec<f64> = (0..points)
        .map(|i| 0.1 * 5e4f64.powf(i as f64 / (points - 1).max(1) as f64))
        .collect();
    let omegas: Vec<f64> = freqs.iter().map(|f| std::f64::consts::TAU * f).collect();
    let tri = tridiagonal(&model);
    let (mut cp, mut dp) = (vec![c64::new(0.0, 0.0); nf], vec![c64::new(0.0, 0.0); nf]);
    let serial = SweepOptions {
        serial: true,
        ..Default::default()
    };
    let (mut t_thomas, mut t_setup, mut t_sweep) = (Vec::new(), Vec::new(), Vec::new());
    let (mut ours, mut theirs) = (Vec::new(), Vec::new());
    for _ in 0..repeats {
        let t = Instant::now();
        theirs = thomas(black_box(&tri), &omegas, &mut cp, &mut dp);
        t_thomas.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        black_box(SweepSystem::new(black_box(&model)).unwrap());
        t_setup.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        let r = frequency_response_with(black_box(&model), &freqs, &serial).unwrap();
        t_sweep.push(t.elapsed().as_secs_f64());
        ours = r.responses[0].values.clone();
    }
    let per = |t: f64| t / (nf * points) as f64 * 1e9;
    let (thomas_s, setup_s, sweep_s) = (median(t_thomas), median(t_setup), median(t_sweep));
    let solves = sweep_s - setup_s;
    println!("{nf} free coordinates, {points} frequencies, one thread, median of {repeats}");
    println!(
        "Thomas (no pivoting, no refinement)   {:8.2} ms  {:6.2} ns/DOF/freq",
        thomas_s * 1e3,
        per(thomas_s)
    );
    println!(
        "qcar sweep (set-up + refined solves)  {:8.2} ms  {:6.2} ns/DOF/freq  ({:.2}x Thomas)",
        sweep_s * 1e3,
        per(sweep_s),
        sweep_s / thomas_s
    );
    println!(
        "  of which set-up (SweepSystem::new)  {:8.2} ms; solves {:.2} ns/DOF/freq ({:.2}x Thomas)",
        setup_s * 1e3,
        per(solves),
        solves / thomas_s
    );
    // The answers: relative difference where the chain is well conditioned (the body's
    // response is not vanishingly small).
    let worst = ours
        .iter()
        .zip(&theirs)
        .filter(|(a, _)| a.norm() > 1e-6)
        .map(|(a, b)| (a - b).norm() / a.norm())
        .fold(0.0, f64::max);
    println!("largest relative difference qcar / Thomas where |T| > 1e-6: {worst:.1e}");
}
