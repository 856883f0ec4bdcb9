//! Fuzz target: parse + compile arbitrary bytes as a model next to the paper's models,
//! check that every diagnostic points inside its file, and run the analyses on whatever
//! compiles. Any panic, crash, hang or `Err` (an out-of-file location) is a bug.
//!
//! The body is `tests/common/fuzz_body.rs`, the one the stable driver `tests/fuzz.rs`
//! runs on every `cargo test`. How to run this target (nightly, cargo-fuzz) and the
//! stable long run: `fuzz/README.md`.

#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "../../tests/common/fuzz_body.rs"]
mod fuzz_body;

fuzz_target!(|data: &[u8]| {
    let source = String::from_utf8_lossy(data);
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/paper/fuzz_input.qcar");
    if let Err(why) = fuzz_body::exercise(&source, &path) {
        panic!("{why}");
    }
});
