//! Output files are never destroyed (issue 14, "Data loss"): `-o` naming an input of the
//! command is refused by identity; every output is written to a temporary file and
//! renamed into place, so a full disk (RLIMIT_FSIZE) leaves the previous file whole and
//! no temporary behind; the six Matrix Market files appear together or not at all;
//! concurrent writers never interleave; a write error is a sentence with the path and the
//! operating system's reason.

#![cfg(unix)]

mod cli;

use cli::{qcar, root, stderr};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const MODEL: &str = "models/paper/quarter_car_4dof.qcar";

/// A chain of `n` masses on springs and dampers, self-contained.
const CHAIN: &str = "param n = 3\ninput road\nfor i in 1 .. n {\n  mass m[i] = 1 kg\n}\n\
spring s[1] (road, m[1]) k = 10 kN/m, loss = 0.05\nfor i in 2 .. n {\n  \
spring s[i] (m[i - 1], m[i]) k = 10 kN/m\n  damper d[i] (m[i - 1], m[i]) c = 5 N*s/m\n}\n\
output x = m[n]\nsweep 1 Hz .. 100 Hz, 200 points, log\n";

/// A fresh directory for one test, with the chain as `m.qcar`.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("qcar-outputs-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("m.qcar"), CHAIN).unwrap();
    dir
}

/// Runs `qcar ARGS` in `dir` under `sh -c "ulimit -f BLOCKS; exec qcar ..."` (512-byte
/// blocks), or without a limit.
fn qcar_in(dir: &Path, limit_blocks: Option<u32>, args: &[&str]) -> Output {
    let bin = env!("CARGO_BIN_EXE_qcar");
    let mut script = String::new();
    if let Some(blocks) = limit_blocks {
        script.push_str(&format!("ulimit -f {blocks}; "));
    }
    script.push_str("exec \"$0\" \"$@\"");
    Command::new("sh")
        .arg("-c")
        .arg(script)
        .arg(bin)
        .args(args)
        .current_dir(dir)
        .env("NO_COLOR", "1")
        .output()
        .unwrap()
}

/// Files in `dir` that are not in `keep` (temporaries left behind).
fn strays(dir: &Path, keep: &[&str]) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| !keep.contains(&n.as_str()))
        .collect()
}

#[test]
fn an_output_that_is_an_input_is_refused_and_the_model_kept() {
    let dir = scratch("input");
    let model = std::fs::read(dir.join("m.qcar")).unwrap();
    std::os::unix::fs::symlink(dir.join("m.qcar"), dir.join("link.csv")).unwrap();
    std::fs::hard_link(dir.join("m.qcar"), dir.join("hard.csv")).unwrap();
    for target in ["m.qcar", "./m.qcar", "link.csv", "hard.csv"] {
        let out = qcar_in(
            &dir,
            None,
            &["frf", "m.qcar", "-o", target, "--format", "csv"],
        );
        assert_eq!(out.status.code(), Some(2), "-o {target}: {}", stderr(&out));
        assert!(
            stderr(&out).contains("is an input of the command"),
            "-o {target}: {}",
            stderr(&out)
        );
        assert_eq!(
            std::fs::read(dir.join("m.qcar")).unwrap(),
            model,
            "-o {target}"
        );
    }
    // matrices: JSON to the model, and an import (the tire library) as an mtx target.
    let out = qcar_in(&dir, None, &["matrices", "m.qcar", "-o", "hard.csv"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let lib = root().join("models/lib/tires.qcar");
    let lib_text = std::fs::read(&lib).unwrap();
    let chain = root().join("models/tire/quarter_car_chain_tire.qcar");
    std::fs::create_dir_all(dir.join("lib")).unwrap();
    std::os::unix::fs::symlink(&lib, dir.join("lib/x_M.mtx")).unwrap();
    let out = qcar_in(
        &dir,
        None,
        &[
            "matrices",
            chain.to_str().unwrap(),
            "--format",
            "mtx",
            "-o",
            "lib/x",
        ],
    );
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert_eq!(std::fs::read(&lib).unwrap(), lib_text);
    assert_eq!(strays(&dir.join("lib"), &["x_M.mtx"]), Vec::<String>::new());
    // plot
    let out = qcar_in(&dir, None, &["plot", "m.qcar", "-o", "hard.csv"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert_eq!(std::fs::read(dir.join("m.qcar")).unwrap(), model);
    // analyze --plot: a model named like a figure used to be replaced by its own plot
    std::fs::write(dir.join("fig.svg"), &model).unwrap();
    std::fs::hard_link(dir.join("m.qcar"), dir.join("hard.svg")).unwrap();
    for (input, target) in [("fig.svg", "fig.svg"), ("m.qcar", "hard.svg")] {
        let out = qcar_in(&dir, None, &["analyze", input, "--plot", target]);
        assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
        assert!(
            stderr(&out).contains(&format!("{target}: this is an input of the command")),
            "{}",
            stderr(&out)
        );
        assert_eq!(std::fs::read(dir.join(input)).unwrap(), model);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_full_disk_keeps_the_previous_file_and_leaves_no_temporary() {
    let dir = scratch("full");
    let old = b"the previous output\n";
    let cases: &[(&str, &[&str])] = &[
        (
            "out.csv",
            &[
                "frf", "m.qcar", "--points", "20000", "--format", "csv", "-o", "out.csv",
            ],
        ),
        (
            "out.json",
            &[
                "frf", "m.qcar", "--points", "20000", "--format", "json", "-o", "out.json",
            ],
        ),
        ("out.svg", &["plot", "m.qcar", "-o", "out.svg"]),
        ("out.png", &["plot", "m.qcar", "-o", "out.png"]),
        (
            "mat.json",
            &["matrices", "m.qcar", "--set", "n=200", "-o", "mat.json"],
        ),
    ];
    for (target, args) in cases {
        std::fs::write(dir.join(target), old).unwrap();
        // 8 blocks of 512 bytes: every one of these outputs is larger.
        let out = qcar_in(&dir, Some(8), args);
        let err = stderr(&out);
        assert_ne!(out.status.code(), Some(0), "{target}: {err}");
        assert!(out.status.code().is_some(), "{target}: killed by a signal");
        assert!(
            err.contains(&format!("cannot write {target}: ")) && err.contains("too large"),
            "{target}: the path and the OS reason: {err}"
        );
        assert!(
            !err.contains("Custom {") && !err.contains("IoError("),
            "{err}"
        );
        assert_eq!(std::fs::read(dir.join(target)).unwrap(), old, "{target}");
        let keep: Vec<&str> = vec![
            "m.qcar", "out.csv", "out.json", "out.svg", "out.png", "mat.json",
        ];
        assert_eq!(strays(&dir, &keep), Vec::<String>::new(), "{target}");
    }
    // Without the limit the same commands replace the file with a whole one.
    let out = qcar_in(&dir, None, cases[0].1);
    assert!(out.status.success(), "{}", stderr(&out));
    let csv = std::fs::read_to_string(dir.join("out.csv")).unwrap();
    assert_eq!(csv.lines().count(), 20_001);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn matrix_market_files_appear_together_or_not_at_all() {
    let dir = scratch("mtx");
    let suffixes = [
        "M.mtx",
        "C.mtx",
        "K.mtx",
        "B.mtx",
        "coords.txt",
        "inputs.txt",
    ];
    for s in suffixes {
        std::fs::write(dir.join(format!("x_{s}")), format!("old {s}\n")).unwrap();
    }
    // A limit the first files fit under and the whole set does not: a chain of 2,000
    // masses writes tens of kilobytes per matrix.
    let args = [
        "matrices", "m.qcar", "--set", "n=2000", "--format", "mtx", "-o", "x",
    ];
    let out = qcar_in(&dir, Some(60), &args);
    assert_ne!(out.status.code(), Some(0), "{}", stderr(&out));
    for s in suffixes {
        assert_eq!(
            std::fs::read_to_string(dir.join(format!("x_{s}"))).unwrap(),
            format!("old {s}\n"),
            "x_{s} was replaced while the set failed"
        );
    }
    let mut keep: Vec<String> = suffixes.iter().map(|s| format!("x_{s}")).collect();
    keep.push("m.qcar".into());
    let keep: Vec<&str> = keep.iter().map(String::as_str).collect();
    assert_eq!(strays(&dir, &keep), Vec::<String>::new());
    let out = qcar_in(&dir, None, &args);
    assert!(out.status.success(), "{}", stderr(&out));
    for s in suffixes {
        let text = std::fs::read_to_string(dir.join(format!("x_{s}"))).unwrap();
        assert!(!text.starts_with("old"), "x_{s} not written");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn concurrent_writers_of_one_output_never_interleave() {
    let dir = scratch("concurrent");
    let bin = env!("CARGO_BIN_EXE_qcar");
    let expected = |points: &str| {
        let out = qcar_in(
            &dir,
            None,
            &["frf", "m.qcar", "--points", points, "--format", "csv"],
        );
        String::from_utf8(out.stdout).unwrap()
    };
    let (a, b) = (expected("3000"), expected("3001"));
    for _ in 0..10 {
        let spawn = |points: &str| {
            Command::new(bin)
                .args([
                    "frf", "m.qcar", "--points", points, "--format", "csv", "-o", "o.csv",
                ])
                .current_dir(&dir)
                .spawn()
                .unwrap()
        };
        let (mut p, mut q) = (spawn("3000"), spawn("3001"));
        assert!(p.wait().unwrap().success() && q.wait().unwrap().success());
        let got = std::fs::read_to_string(dir.join("o.csv")).unwrap();
        assert!(
            got == a || got == b,
            "an interleaved file of {} bytes",
            got.len()
        );
    }
    assert_eq!(strays(&dir, &["m.qcar", "o.csv"]), Vec::<String>::new());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_directory_or_a_fifo_as_output_is_refused_with_a_sentence() {
    let dir = scratch("special");
    std::fs::create_dir(dir.join("d.csv")).unwrap();
    let out = qcar(&["frf", MODEL, "-o", dir.join("d.csv").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("it is a directory"),
        "{}",
        stderr(&out)
    );
    let fifo = dir.join("f.csv");
    assert!(
        Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    let out = qcar(&["frf", MODEL, "-o", fifo.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("not a regular file"),
        "{}",
        stderr(&out)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Runs `qcar ARGS` in `dir`, killed after 20 s (a read that blocks must fail the test,
/// not hang it).
fn qcar_bounded(dir: &Path, args: &[&str]) -> (Option<i32>, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_qcar"))
        .args(args)
        .current_dir(dir)
        .env("NO_COLOR", "1")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > std::time::Duration::from_secs(20) {
            child.kill().unwrap();
            panic!("qcar {} hung", args.join(" "));
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let out = child.wait_with_output().unwrap();
    (out.status.code(), String::from_utf8(out.stderr).unwrap())
}

#[test]
fn only_regular_files_of_bounded_size_are_read_as_models_and_imports() {
    let dir = scratch("inputs");
    assert!(
        Command::new("mkfifo")
            .arg(dir.join("fifo.qcar"))
            .status()
            .unwrap()
            .success()
    );
    std::fs::write(
        dir.join("imports_fifo.qcar"),
        "import \"fifo.qcar\"\ninput road\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("imports_zero.qcar"),
        "import \"/dev/zero\"\ninput road\n",
    )
    .unwrap();
    // A sparse file past the cap: refused from its size, before any byte is read.
    let big = std::fs::File::create(dir.join("big.qcar")).unwrap();
    big.set_len((256 << 20) + 1).unwrap();
    std::fs::create_dir(dir.join("dir.qcar")).unwrap();
    let cases = [
        ("fifo.qcar", "not a regular file"),
        ("imports_fifo.qcar", "not a regular file"),
        ("imports_zero.qcar", "not a regular file"),
        ("big.qcar", "larger than 256 MiB"),
        ("dir.qcar", "it is a directory"),
    ];
    for (file, why) in cases {
        let (code, err) = qcar_bounded(&dir, &["check", file]);
        assert_eq!(code, Some(2), "{file}: {err}");
        assert!(err.contains(why), "{file}: {err}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
