//! Random networks in the core syntax, compiled by qcar and checked against an independent
//! dense computation: the test writes the `.qcar` text and, from the same description,
//! its own dense `M`, `C`, `K`, partitions them itself, and solves with faer's dense LU.
//!
//! The networks mix masses, massless nodes, one or two displacement inputs, a force input,
//! hysteretic springs, dampers, inerters, levers (also with an input as base or load),
//! masses moving with forms, grounded elements, and outputs of every kind.

mod common;

use common::assert_close;
use common::networks::{Rng, generate, reference_responses};
use proptest::prelude::*;
use qcar::analysis::{Solver, SweepOptions, frequency_response_with};
use qcar::model::CompileOptions;

/// Checks the network of `seed` on the banded and on the sparse-LU path.
fn check_network(seed: u64) {
    check_network_with(seed, Solver::Banded);
    check_network_with(seed, Solver::SparseLu);
}

fn check_network_with(seed: u64, solver: Solver) {
    let net = generate(seed);
    let model = qcar::compile_str(&net.text, &CompileOptions::default()).unwrap_or_else(|d| {
        panic!(
            "seed {seed}: the generated model does not compile: {d:#?}\n{}",
            net.text
        )
    });
    let mut rng = Rng(seed ^ 0xABCD);
    let freqs: Vec<f64> = (0..4).map(|_| rng.log_uniform(0.02, 30.0)).collect();
    let options = SweepOptions {
        solver,
        ..SweepOptions::default()
    };
    let frf = frequency_response_with(&model, &freqs, &options).unwrap();
    assert!(
        frf.singular_hz.is_empty(),
        "seed {seed}: singular at {:?}",
        frf.singular_hz
    );
    let references: Vec<_> = freqs
        .iter()
        .map(|f| reference_responses(&net, *f))
        .collect();
    let expected =
        net.outputs.len() * (net.names.len() - net.n_free + net.force.is_some() as usize);
    assert_eq!(
        frf.responses.len(),
        expected,
        "seed {seed}: number of responses\n{}",
        net.text
    );
    for (k, f) in freqs.iter().enumerate() {
        for (output, input, v, size) in &references[k] {
            // The floor: a value that cancels to below its terms is compared to 1e-11 of
            // their size (round-off in either solve), not to itself.
            let got = frf
                .response(output, input)
                .unwrap_or_else(|| panic!("seed {seed}: no response {output}/{input}"));
            assert_close(
                got.values[k],
                *v,
                1e-6,
                1e-5 * size,
                &format!(
                    "seed {seed} ({solver:?}), {output}/{input} at {f} Hz\n{}",
                    net.text
                ),
            );
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn random_networks_match_an_independent_dense_solve(seed in any::<u64>()) {
        check_network(seed);
    }
}

/// A few fixed seeds, so a regression names a stable network.
#[test]
fn fixed_seed_networks_match_an_independent_dense_solve() {
    for seed in 0..50 {
        check_network(seed);
    }
}
