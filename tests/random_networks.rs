//! Random networks in the core syntax, compiled by qcar and checked against an independent
//! dense computation: the test writes the `.qcar` text and, from the same description,
//! its own dense `M`, `C`, `K`, partitions them itself, and solves with faer's dense LU.
//!
//! The networks mix masses, massless nodes, one or two displacement inputs, a force input,
//! hysteretic springs, dampers, inerters, levers (also with an input as base or load),
//! masses moving with forms, grounded elements, and outputs of every kind. The same
//! networks are also written through the whole language (`common/language.rs`):
//! components, loops, an import, points, params with units, a case and `--set`.

mod common;

use common::assert_close;
use common::language::{LanguageNet, generate_language};
use common::networks::{Net, Rng, dense_matrices, generate, reference_responses};
use proptest::prelude::*;
use qcar::analysis::{Solver, SweepOptions, frequency_response_with};
use qcar::c64;
use qcar::faer::Mat;
use qcar::model::{CompileOptions, Model, Override};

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
    check_against_reference(seed, &net, &model, solver);
}

/// The model's responses at four frequencies against the network's dense reference.
fn check_against_reference(seed: u64, net: &Net, model: &Model, solver: Solver) {
    let mut rng = Rng(seed ^ 0xABCD);
    let freqs: Vec<f64> = (0..4).map(|_| rng.log_uniform(0.02, 30.0)).collect();
    let options = SweepOptions {
        solver,
        ..SweepOptions::default()
    };
    let frf = frequency_response_with(model, &freqs, &options).unwrap();
    assert!(
        frf.singular_hz.is_empty(),
        "seed {seed}: singular at {:?}",
        frf.singular_hz
    );
    let references: Vec<_> = freqs.iter().map(|f| reference_responses(net, *f)).collect();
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

/// The network of `seed` written through the whole language (params with units, lets,
/// a case and `--set`, points, components, loops, an import), compiled as a file next to
/// the paper's models, on both solver paths; and every pole a root of the test's own
/// `det(s^2 M + s C + K)`.
fn check_language_network(seed: u64) {
    let LanguageNet { net, case, set } = generate_language(seed);
    let options = CompileOptions {
        case,
        set: set
            .iter()
            .map(|(name, value)| Override {
                name: name.clone(),
                value: qcar::syntax::parse_expr(value, qcar::FileId::COMMAND_LINE).unwrap(),
            })
            .collect(),
        default_name: None,
    };
    let model = common::compile_text_at("models/paper/generated.qcar", &net.text, &options)
        .unwrap_or_else(|d| {
            panic!(
                "seed {seed}: the generated model does not compile: {d:#?}\n{}\n--set {set:?}",
                net.text
            )
        });
    assert_eq!(model.n_free, net.n_free, "seed {seed}\n{}", net.text);
    check_against_reference(seed, &net, &model, Solver::Banded);
    check_against_reference(seed, &net, &model, Solver::SparseLu);
    let (m, c, k) = dense_matrices(&net);
    let nf = net.n_free;
    let norm = |a: &dyn Fn(usize, usize) -> f64| {
        (0..nf)
            .flat_map(|i| (0..nf).map(move |j| (i, j)))
            .map(|(i, j)| a(i, j).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let (nm, nc, nk) = (
        norm(&|i, j| m[i][j]),
        norm(&|i, j| c[i][j]),
        norm(&|i, j| k[i][j].norm()),
    );
    for pole in qcar::analysis::poles(&model).unwrap() {
        // The smallest singular value of Z(s) against the size of its terms.
        let s = pole.lambda;
        let z = Mat::<c64>::from_fn(nf, nf, |i, j| s * s * m[i][j] + s * c[i][j] + k[i][j]);
        let lo = z
            .singular_values()
            .unwrap()
            .into_iter()
            .fold(f64::INFINITY, f64::min);
        let size = s.norm().powi(2) * nm + s.norm() * nc + nk;
        assert!(
            lo <= 1e-8 * size,
            "seed {seed}: the pole {s} is not a root: smallest singular value {lo:e} of terms {size:e}\n{}",
            net.text
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn random_networks_match_an_independent_dense_solve(seed in any::<u64>()) {
        check_network(seed);
    }

    #[test]
    fn random_networks_in_the_whole_language_match_an_independent_dense_solve(seed in any::<u64>()) {
        check_language_network(seed);
    }
}

/// A few fixed seeds, so a regression names a stable network.
#[test]
fn fixed_seed_networks_match_an_independent_dense_solve() {
    for seed in 0..50 {
        check_network(seed);
    }
}

/// The same in the whole language, for fixed seeds.
#[test]
fn fixed_seed_language_networks_match_an_independent_dense_solve() {
    for seed in 0..100 {
        check_language_network(seed);
    }
}
