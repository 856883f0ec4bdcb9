//! Sizes, time and memory (issue 14): diagnostics are linear in their number and the rich
//! format shows the first 200; loops are counted before they expand; `plot --param`
//! draws at most 50 curves; small models run in a 1 GiB address space whatever the
//! number of worker threads.

#![cfg(unix)]

mod cli;

use cli::{qcar, root, stderr, stdout};
use std::path::PathBuf;
use std::process::Command;

const MODEL: &str = "models/paper/antiresonant_5dof.qcar";

/// A fresh directory for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("qcar-limits-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A model with `n` uses of unknown names.
fn unknown_names(n: usize) -> String {
    let mut text = String::from("input road\nmass a = 1 kg\nspring s (road, a) k = 1 N/m\n");
    for i in 0..n {
        text.push_str(&format!("spring q{i} (zz{i}, ground) k = 1 N/m\n"));
    }
    text + "output x = a\n"
}

#[test]
fn rich_diagnostics_show_the_first_200_and_count_the_rest() {
    let dir = scratch("rich");
    let model = dir.join("m.qcar");
    std::fs::write(&model, unknown_names(450)).unwrap();
    let out = qcar(&["check", model.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = stderr(&out);
    assert_eq!(err.matches("Error: unknown name").count(), 200, "{err}");
    assert!(
        err.ends_with(
            "and 250 more errors (only the first 200 are shown; `--diagnostic-format short` lists every one)\n"
        ),
        "{}",
        &err[err.len().saturating_sub(300)..]
    );
    // The short format lists every one, a line each.
    let out = qcar(&[
        "check",
        "--diagnostic-format",
        "short",
        model.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = stderr(&out);
    assert_eq!(err.lines().count(), 450, "{err}");
    assert!(
        err.lines()
            .last()
            .unwrap()
            .ends_with(":5:1: error: unknown name `zz449`")
            || err.lines().last().unwrap().contains("unknown name `zz449`"),
        "{err}"
    );
}

#[test]
fn a_thousand_errors_on_one_line_render_quickly() {
    // Each rendering rebuilt the source cache and printed the whole line: 4,000 errors on
    // one line took 19 s. Now the first 200 are shown, from one cache.
    let dir = scratch("oneline");
    let model = dir.join("m.qcar");
    let line: Vec<String> = (0..1000)
        .map(|i| format!("spring q{i} (zz{i}, ground) k = 1 N/m"))
        .collect();
    std::fs::write(
        &model,
        format!("input road\nmass a = 1 kg\n{}\n", line.join("; ")),
    )
    .unwrap();
    let out = qcar(&["check", model.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("and 800 more errors"),
        "{}",
        &stderr(&out)[..300]
    );
}

#[test]
fn nested_loops_are_refused_before_they_expand() {
    let dir = scratch("nested");
    let model = dir.join("m.qcar");
    std::fs::write(
        &model,
        "input road\nmass a = 1 kg\nspring s (road, a) k = 1 N/m\noutput x = a\n\
         for i in 1 .. 100000 {\n  for j in 1 .. 100000 {\n    mass m[100000 * i + j] = 1 kg\n  }\n}\n",
    )
    .unwrap();
    let out = qcar(&[
        "check",
        "--diagnostic-format",
        "short",
        model.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).ends_with(
            ":5:1: error: this loop expands to 10,000,000,000 statements; a model may have at most 12,000,000\n"
        ),
        "{}",
        stderr(&out)
    );
}

#[test]
fn plot_draws_at_most_50_curves() {
    let dir = scratch("plot");
    let svg = dir.join("p.svg");
    let out = qcar(&[
        "plot",
        MODEL,
        "--param",
        "beta=1..100:1000000",
        "-o",
        svg.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(
        stderr(&out),
        "error: --param beta=1..100:1000000: 1000000 values; a plot draws at most 50 curves per model (give fewer values, or run `qcar sweep` for a table of many)\n"
    );
    assert!(!svg.exists());
    let out = qcar(&[
        "plot",
        MODEL,
        "--param",
        "beta=1..100:50",
        "-o",
        svg.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert!(svg.exists());
}

#[test]
fn small_models_run_in_one_gibibyte_of_address_space() {
    // With 64 worker threads (many cores, or RAYON_NUM_THREADS=64) the allocator's
    // reservations did not fit in 1 GiB: poles and peaks died (the thread pool, or
    // SIGABRT). Under a limit the workers are as many as fit.
    let bin = env!("CARGO_BIN_EXE_qcar");
    let runs: [(&str, &[&str], &str); 6] = [
        ("analyze", &[], "peak"),
        ("poles", &[], "Hz"),
        ("peaks", &[], "Hz"),
        ("frf", &["--points", "20"], "Hz"),
        ("modes", &[], "Hz"),
        ("zeros", &["--output", "T"], "Hz"),
    ];
    for (command, extra, expect) in runs {
        let line = format!(
            "ulimit -v 1048576; exec {bin} {command} {MODEL} {}",
            extra.join(" ")
        );
        let out = Command::new("sh")
            .args(["-c", &line])
            .current_dir(root())
            .env("NO_COLOR", "1")
            .env("RAYON_NUM_THREADS", "64")
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(0), "{command}: {}", stderr(&out));
        assert!(stdout(&out).contains(expect), "{command}: {}", stdout(&out));
    }
}

#[test]
fn long_sweeps_are_streamed_not_held_as_text() {
    // A million frequencies in JSON: the text (85 MB) was built whole, as a tree of
    // values and then a string, about 600 MB at its peak; streamed, the process needs
    // its numbers (24 MB) and a buffer. Under a 400 MB address space the old way aborts.
    let dir = scratch("stream");
    let out = dir.join("big.json");
    let status = std::process::Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -v 400000; exec '{}' frf models/paper/quarter_car_2dof.qcar --points 1000000 --format json -o '{}'",
            env!("CARGO_BIN_EXE_qcar"),
            out.display()
        ))
        .current_dir(root())
        .env("NO_COLOR", "1")
        .output()
        .expect("sh runs");
    assert_eq!(status.status.code(), Some(0), "{}", stderr(&status));
    let doc: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&out).unwrap()).expect("whole JSON");
    let f = doc["frequency_hz"].as_array().unwrap();
    assert_eq!(f.len(), 1_000_000);
    let re = doc["responses"][0]["re"].as_array().unwrap();
    assert_eq!(re.len(), 1_000_000);
    // The first point (0.1 Hz) follows the road: T is close to 1.
    assert!((re[0].as_f64().unwrap() - 1.0).abs() < 1e-2);
}
