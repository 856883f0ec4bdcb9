//! Fuzz target: parse + compile arbitrary bytes, and run the analyses on whatever
//! compiles. Any panic, crash or hang is a bug.
//!
//! From the repository root, with cargo-fuzz installed (`cargo install cargo-fuzz`) and a
//! nightly toolchain (or `RUSTC_BOOTSTRAP=1` on stable):
//! `cargo fuzz run compile fuzz/corpus fuzz/corpus_seed -- -max_total_time=120`.
//! libFuzzer writes new inputs into the first directory (ignored by git); the second
//! holds the shipped models as seeds.

#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(source) = std::str::from_utf8(data) else { return };
    let Ok(model) = qcar::compile_str(source, &qcar::CompileOptions::default()) else { return };
    if model.n_free > 40 {
        return;
    }
    let _ = qcar::frequency_response(&model, &[0.0, 1.0, 100.0]);
    let _ = qcar::analysis::poles(&model);
    let _ = qcar::analysis::modes(&model);
    if !model.outputs.is_empty() && !model.inputs.is_empty() {
        let _ = qcar::analysis::zeros(&model, 0, 0);
    }
});
