//! Parse a model from a string, compile it, sweep it, and compare with the paper's
//! closed form for the lever-type antiresonant isolator:
//! T = (1 - w^2/wz^2) / (1 - w^2/wp^2).
//!
//! Run with `cargo run -p qcar --example sweep_lever_isolator`.

use qcar::{CompileOptions, compile_str, frequency_response};
use std::f64::consts::TAU;

const MODEL: &str = r#"
model lever "SDOF load on a lever-type antiresonant isolator"
param m     = 1 kg
param k     = 39.478 N/m       # w0 = 1 Hz
param alpha = 11.1
param mis   = 1 g
input base
mass  load = m
spring iso (base, load) k = k
lever  arm (base, load) ratio = alpha, mass = mis
output T = load
"#;

/// Returns the largest relative deviation from the closed form over the sweep.
fn run() -> f64 {
    let model = compile_str(MODEL, &CompileOptions::default()).expect("the model compiles");
    let (m, k, alpha, mis): (f64, f64, f64, f64) = (1.0, 39.478, 11.1, 1e-3);
    let fz = (k / (mis * alpha * (alpha - 1.0))).sqrt() / TAU;
    let fp = (k / (m + mis * alpha * alpha)).sqrt() / TAU;
    println!("resonance {fp:.4} Hz, antiresonance {fz:.4} Hz");

    let freqs: Vec<f64> = (0..9).map(|i| 0.25 * 2f64.powi(i)).collect();
    let frf = frequency_response(&model, &freqs).expect("the sweep runs");
    let t = frf.response("T", "base").expect("T/base exists");
    let mut worst: f64 = 0.0;
    println!("{:>8}  {:>12}  {:>12}", "f [Hz]", "|T| qcar", "closed form");
    for (f, v) in freqs.iter().zip(&t.values) {
        let exact = (1.0 - (f / fz).powi(2)) / (1.0 - (f / fp).powi(2));
        worst = worst.max((v.re - exact).abs() / exact.abs());
        println!("{f:>8.3}  {:>12.6e}  {:>12.6e}", v.norm(), exact.abs());
    }
    println!("largest relative deviation: {worst:.2e}");
    worst
}

fn main() {
    run();
}

#[test]
fn matches_closed_form() {
    assert!(run() < 1e-9);
}
