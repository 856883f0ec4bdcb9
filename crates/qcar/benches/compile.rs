//! Compile time of an N-segment tire chain written with `component`/`for` (the flat
//! file is elaborated, compiled and assembled), and the frequency-sweep engine from the
//! 4-DOF car to a 100,000-DOF chain. Run with `cargo bench -p qcar`.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use qcar::analysis::{Solver, SweepOptions, frequency_response_with};
use qcar::model::CompileOptions;
use std::hint::black_box;

/// The chain component inline (no import), and a quarter car on an `n`-segment tire.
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

fn compile(c: &mut Criterion) {
    let mut group = c.benchmark_group("compile_chain");
    group.sample_size(10);
    for n in [1_000, 5_000, 20_000] {
        let text = chain_model(n);
        group.bench_with_input(BenchmarkId::from_parameter(n), &text, |b, text| {
            b.iter(|| qcar::compile_str(black_box(text), &CompileOptions::default()).unwrap())
        });
    }
    group.finish();
}

/// A log grid of `points` frequencies over 0.1 Hz .. 1 kHz.
fn grid(points: usize) -> Vec<f64> {
    (0..points)
        .map(|i| 0.1 * 1e4f64.powf(i as f64 / (points - 1).max(1) as f64))
        .collect()
}

/// The sweep engine on the quarter car with an `n`-segment tire (n + 1 free coordinates;
/// n = 3 is the paper's 4-DOF car): the default path (banded, all cores), serial, and
/// faer's sparse LU for comparison.
fn sweep(c: &mut Criterion) {
    let mut group = c.benchmark_group("frf");
    group.sample_size(10);
    for (n, points) in [(3, 20_000), (1_999, 2_000), (99_999, 50)] {
        let model = qcar::compile_str(&chain_model(n), &CompileOptions::default()).unwrap();
        let freqs = grid(points);
        let id = format!("{}_dof", n + 1);
        for (label, solver, serial) in [
            ("auto", Solver::Auto, false),
            ("auto_serial", Solver::Auto, true),
            ("sparse_lu", Solver::SparseLu, false),
        ] {
            if solver == Solver::SparseLu && n > 10_000 {
                continue;
            }
            let options = SweepOptions {
                serial,
                solver,
                progress: None,
            };
            group.bench_function(BenchmarkId::new(format!("{id}/{points}"), label), |b| {
                b.iter(|| frequency_response_with(black_box(&model), &freqs, &options).unwrap())
            });
        }
    }
    group.finish();
}

criterion_group!(benches, compile, sweep);
criterion_main!(benches);
