//! The CLI at the edges (issue 14, "Panics and messages"): names of 65,536+ characters,
//! streams that cannot be written, frequencies where the dynamic stiffness overflows,
//! searches across the whole range of f64, and messages that stay short and located.

mod cli;

use cli::{qcar, root, stderr, stdout};
use std::path::PathBuf;
use std::process::{Command, Output, Stdio};

/// A fresh directory for this test's files.
fn scratch(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("qcar-robustness-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn code(out: &Output) -> Option<i32> {
    out.status.code()
}

fn no_panic(out: &Output, what: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        code(out) != Some(101) && !err.contains("panicked"),
        "{what}: {:?}\n{err}",
        out.status
    );
}

/// A 1-DOF model whose mass, input, output and param have names of 70,001 characters.
fn long_names_model(dir: &std::path::Path) -> (PathBuf, [String; 4]) {
    let long = |c: char| format!("{}{}", c.to_ascii_uppercase(), c.to_string().repeat(70_000));
    let (m, i, o, p) = (long('m'), long('i'), long('o'), long('p'));
    let text = format!(
        "model longnames\nparam {p} = 1000 N/m\ninput {i}\nmass {m} = 1 kg\n\
         spring s ({i}, {m}) k = {p}\ndamper d ({i}, {m}) c = 1 N*s/m\noutput {o} = {m}\n\
         sweep 0.1 Hz .. 100 Hz, 20 points, log\n"
    );
    let path = dir.join("long.qcar");
    std::fs::write(&path, text).unwrap();
    (path, [m, i, o, p])
}

#[test]
fn names_of_70000_characters_are_cut_in_tables_and_whole_in_json() {
    let dir = scratch("long");
    let (path, [m, _i, o, p]) = long_names_model(&dir);
    let model = path.to_str().unwrap();
    let cut = |name: &str| format!("{}…", &name[..63]);
    let svg = dir.join("p.svg");
    let runs: Vec<Vec<String>> = [
        vec!["check", model],
        vec!["frf", model],
        vec!["poles", model],
        vec!["poles", model, "--lowest", "1"],
        vec!["modes", model],
        vec!["modes", model, "--lowest", "1"],
        vec!["zeros", model, "--output", &o],
        vec!["peaks", model],
        vec!["analyze", model],
        vec!["compare", model, model],
        vec!["tune", model, "--param", &p, "--pole-at", "6"],
        vec!["tune", model, "--param", &p, "--peak-at", "20"],
        vec!["sweep", model, "--param", &format!("{p}=1kN/m,2kN/m")],
        vec!["plot", model, "-o", svg.to_str().unwrap()],
        vec!["matrices", model],
    ]
    .iter()
    .map(|r| r.iter().map(|s| s.to_string()).collect())
    .collect();
    for run in &runs {
        let args: Vec<&str> = run.iter().map(String::as_str).collect();
        let out = qcar(&args);
        let what = format!("qcar {}", args[0]);
        no_panic(&out, &what);
        assert_eq!(code(&out), Some(0), "{what}: {}", stderr(&out));
    }
    // Tables show the first 63 characters and an ellipsis.
    let check = stdout(&qcar(&["check", model]));
    assert!(
        check.contains(&format!("  {}  mass", cut(&m))),
        "{check:.300}"
    );
    let poles = stdout(&qcar(&["poles", model]));
    assert!(poles.trim_end().ends_with(&cut(&m)), "{poles:.300}");
    let frf = stdout(&qcar(&["frf", model]));
    assert!(
        frf.lines()
            .next()
            .unwrap()
            .contains(&cut(&format!("|{o}|")))
    );
    // CSV and JSON keep every name whole.
    let csv = stdout(&qcar(&["frf", model, "--format", "csv"]));
    assert!(csv.starts_with(&format!("frequency_hz,{o}/")), "{csv}");
    let json: serde_json::Value =
        serde_json::from_str(&stdout(&qcar(&["modes", model, "--format", "json"]))).unwrap();
    assert!(json["modes"][0]["shape"].get(&m).is_some());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `qcar ARGS` with stdout and/or stderr the write end of a pipe whose reader is gone.
#[cfg(unix)]
fn with_closed_pipe(args: &[&str], stdout: bool, stderr: bool) -> Output {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let mut command = Command::new(env!("CARGO_BIN_EXE_qcar"));
    command.args(args).current_dir(root()).env("NO_COLOR", "1");
    command.stdout(if stdout {
        Stdio::from(writer.try_clone().unwrap())
    } else {
        Stdio::piped()
    });
    command.stderr(if stderr {
        Stdio::from(writer)
    } else {
        Stdio::piped()
    });
    command.output().unwrap()
}

#[cfg(unix)]
#[test]
fn a_reader_that_went_away_ends_qcar_as_sigpipe_does() {
    use std::os::unix::process::ExitStatusExt;
    let model = "models/paper/quarter_car_4dof.qcar";
    // stdout closed: the table cannot be written.
    let out = with_closed_pipe(&["frf", model], true, false);
    assert_eq!(out.status.signal(), Some(13), "{:?}", out.status);
    assert_eq!(stderr(&out), "");
    // stderr closed: the diagnostics cannot be written (a panic, exit 101, before).
    let out = with_closed_pipe(
        &["check", "tests/data/err/duplicate_name.qcar"],
        false,
        true,
    );
    assert_eq!(out.status.signal(), Some(13), "{:?}", out.status);
    // Both, as `2>&1 | head -1` leaves them: the warnings come first.
    let warn = "tests/data/warn/floating_coordinate.qcar";
    let out = with_closed_pipe(&["frf", warn], true, true);
    assert_eq!(out.status.signal(), Some(13), "{:?}", out.status);
}

#[cfg(unix)]
#[test]
fn shell_pipes_into_head_end_quietly() {
    // Each qcar's status goes to fd 3 (the test's stderr), as a shell reports it.
    let q = env!("CARGO_BIN_EXE_qcar");
    let out = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "for m in models/paper/quarter_car_4dof.qcar tests/data/warn/floating_coordinate.qcar; do \
               ( '{q}' frf $m --points 20000 2>&1; echo \"qcar: $?\" >&3 ) 3>&2 | head -1; \
             done"
        ))
        .current_dir(root())
        .env("NO_COLOR", "1")
        .output()
        .unwrap();
    assert_eq!(code(&out), Some(0));
    // As SIGPIPE ends any Unix tool: status 128 + 13, and nothing on stderr.
    assert_eq!(stderr(&out), "qcar: 141\nqcar: 141\n");
    let text = stdout(&out);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 2, "{text}");
    assert!(lines[0].starts_with("f [Hz]"), "{text}");
    assert!(
        lines[1].starts_with("Warning: `free` has no spring path"),
        "{text}"
    );
}

#[cfg(target_os = "linux")]
#[test]
fn a_full_stream_is_an_error_on_stdout_and_no_panic_on_stderr() {
    let full = || Stdio::from(std::fs::File::create("/dev/full").unwrap());
    let run = |args: &[&str], out: Stdio, err: Stdio| {
        Command::new(env!("CARGO_BIN_EXE_qcar"))
            .args(args)
            .current_dir(root())
            .env("NO_COLOR", "1")
            .stdout(out)
            .stderr(err)
            .output()
            .unwrap()
    };
    // stderr full: the diagnostics are lost, the exit status still says what happened.
    let out = run(
        &["check", "tests/data/err/duplicate_name.qcar"],
        Stdio::piped(),
        full(),
    );
    assert_eq!(code(&out), Some(2), "{:?}", out.status);
    let warn = "tests/data/warn/floating_coordinate.qcar";
    let out = run(&["frf", warn, "--points", "3"], Stdio::piped(), full());
    assert_eq!(code(&out), Some(0), "{:?}", out.status);
    assert!(stdout(&out).starts_with("f [Hz]"));
    // stdout full: a sentence on stderr, exit 2.
    let model = "models/paper/quarter_car_4dof.qcar";
    let out = run(&["frf", model], full(), Stdio::piped());
    assert_eq!(code(&out), Some(2));
    assert_eq!(
        stderr(&out),
        "error: cannot write to stdout: No space left on device (os error 28)\n"
    );
    // clap's help too.
    let out = run(&["--help"], full(), Stdio::piped());
    assert_eq!(code(&out), Some(2));
    assert_eq!(
        stderr(&out),
        "error: cannot write to stdout: No space left on device (os error 28)\n"
    );
    let out = run(&["frf", "--points", "x"], Stdio::piped(), full());
    assert_eq!(code(&out), Some(2));
}

#[test]
fn frequencies_where_the_dynamic_stiffness_overflows_are_refused() {
    let model = "models/paper/quarter_car_4dof.qcar";
    let limit = "above 8.52e74 Hz the dynamic stiffness of quarter_car_4dof overflows double \
                 precision (w^2 M passes 1.3e154, and its responses would be NaN); end the \
                 sweep at 8.52e74 Hz or below\n";
    let out = qcar(&[
        "frf", model, "--from", "1e300", "--to", "1e301", "--points", "3",
    ]);
    assert_eq!(code(&out), Some(2));
    assert_eq!(stderr(&out), format!("error: --to 1e301 Hz: {limit}"));
    // Every command with a grid.
    let sweep = ["--from", "1e300", "--to", "1e301"];
    let with = |args: &[&'static str]| [args, &sweep[..]].concat();
    for args in [
        with(&["peaks", model]),
        with(&["compare", model, model]),
        with(&["sweep", model, "--param", "ks=20kN/m,30kN/m"]),
        with(&["plot", model, "-o", "/nonexistent/never.svg"]),
        with(&["tune", model, "--param", "ks", "--peak-at", "10"]),
    ] {
        let out = qcar(&args);
        assert_eq!(code(&out), Some(2), "{args:?}");
        assert!(stderr(&out).ends_with(limit), "{args:?}: {}", stderr(&out));
    }
    // A single frequency, by --from.
    let out = qcar(&["frf", model, "--from", "1e200", "--points", "1"]);
    assert!(stderr(&out).starts_with("error: --from 1e200 Hz: above 8.52e74 Hz"));
    // A log sweep across the whole range of f64 used to make an infinite grid.
    let out = qcar(&["frf", model, "--from", "1e-300", "--to", "1e300", "--log"]);
    assert!(stderr(&out).starts_with("error: --to 1e300 Hz: above 8.52e74 Hz"));
    // The model's own sweep.
    let dir = scratch("reach");
    let text = std::fs::read_to_string(root().join("models/paper/sdof.qcar")).unwrap();
    let text = text.replace("sweep 0.01 Hz .. 100 Hz", "sweep 1e299 Hz .. 1e300 Hz");
    let path = dir.join("far.qcar");
    std::fs::write(&path, text).unwrap();
    for command in ["frf", "analyze", "peaks"] {
        let out = qcar(&[command, path.to_str().unwrap()]);
        assert_eq!(code(&out), Some(2), "{command}");
        assert!(
            stderr(&out).starts_with("error: the sweep of sdof (up to 1e300 Hz): above 1.81e76 Hz"),
            "{command}: {}",
            stderr(&out)
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
    // Below the limit the answer is what it is: 0, not NaN.
    let out = qcar(&[
        "frf", model, "--from", "1e70", "--to", "1e74", "--points", "3",
    ]);
    assert_eq!(code(&out), Some(0));
    assert!(!stdout(&out).contains("NaN") && stderr(&out).is_empty());
    // Beyond f64 altogether.
    let out = qcar(&["frf", model, "--from", "1e400"]);
    assert_eq!(code(&out), Some(2));
    assert!(stderr(&out).contains("must be finite"), "{}", stderr(&out));
}

#[test]
fn zeros_of_a_model_without_inputs_say_so() {
    let dir = scratch("noinput");
    let path = dir.join("noin.qcar");
    std::fs::write(
        &path,
        "model noin\nmass a = 1 kg\nspring s (ground, a) k = 1000 N/m\noutput x = a\n",
    )
    .unwrap();
    let out = qcar(&["zeros", path.to_str().unwrap(), "--output", "x"]);
    assert_eq!(code(&out), Some(2));
    let err = stderr(&out);
    assert!(
        err.ends_with(
            "error: the model has no inputs, so a channel has nothing to respond to: declare \
             a base motion with `input NAME` or a force with `force NAME at FORM`\n"
        ),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn tune_searches_across_the_whole_range_of_f64() {
    // A dimensionless param: the scan used to reach `inf`, read back as a name.
    let lever = "models/paper/lever_isolator_sdof.qcar";
    let out = qcar(&[
        "tune",
        lever,
        "--param",
        "mu",
        "--zero-at",
        "5",
        "--range",
        "1e-300..1e300",
    ]);
    assert_eq!(code(&out), Some(0), "{}", stderr(&out));
    assert!(stdout(&out).contains("  mu = 0.000356792436   (was 0.001)"));
    // With units; no root crosses 1 Hz: the message says so, in readable numbers.
    let two = "models/paper/quarter_car_2dof.qcar";
    let out = qcar(&[
        "tune",
        two,
        "--param",
        "ks",
        "--pole-at",
        "1",
        "--range",
        "1e-300N/m..1e300N/m",
    ]);
    assert_eq!(code(&out), Some(1));
    let err = stderr(&out);
    assert!(
        err.starts_with(
            "error: cannot put a pole at 1 Hz: no value from 1.0000e-300 to 1.0000e300 moves a \
             root across the target (the roots seen lie between 9.585632 Hz and "
        ),
        "{err}"
    );
    assert!(!err.contains("inf") && err.len() < 300, "{err}");
}

#[test]
fn tune_targets_out_of_reach_are_said_in_readable_numbers() {
    let model = "models/paper/quarter_car_4dof.qcar";
    let out = qcar(&["tune", model, "--param", "ks", "--zero-at", "1e300"]);
    assert_eq!(code(&out), Some(1));
    assert!(
        stderr(&out).starts_with("error: cannot put a zero at 1e300 Hz: no value from"),
        "{}",
        stderr(&out)
    );
    let out = qcar(&[
        "tune",
        model,
        "--param",
        "ks",
        "--peak-at",
        "10",
        "--band",
        "1e300..1e301",
    ]);
    assert_eq!(code(&out), Some(2));
    assert_eq!(
        stderr(&out),
        "error: --band 1e300..1e301 Hz lies outside the sweep (0.1 Hz .. 1000 Hz, 2000 \
         points, log): there is no peak to measure (move the band, or the sweep with --from \
         and --to)\n"
    );
}

#[test]
fn a_pole_search_whose_root_vanishes_says_so_without_nan() {
    let two = "models/paper/quarter_car_2dof.qcar";
    let out = qcar(&["tune", two, "--param", "ks", "--pole-at", "1e6"]);
    assert_eq!(code(&out), Some(1));
    let err = stderr(&out);
    assert!(!err.contains("NaN"), "{err}");
    assert!(
        err.contains("where the root it followed is gone: the number of roots below the target changes there without one crossing it"),
        "{err}"
    );
}

#[test]
fn a_message_lists_ten_names_and_counts_the_rest() {
    let dir = scratch("floating");
    let mut text = String::from("model floaty\ninput base\nmass anchor = 1 kg\n");
    text.push_str("spring s0 (base, anchor) k = 1 N/m\n");
    for k in 0..2000 {
        text.push_str(&format!("mass f{k} = 1 kg\n"));
    }
    text.push_str("output x = anchor\n");
    let path = dir.join("floating.qcar");
    std::fs::write(&path, text).unwrap();
    let out = qcar(&[
        "check",
        path.to_str().unwrap(),
        "--diagnostic-format",
        "short",
    ]);
    let err = stderr(&out);
    let line = err.lines().next().unwrap();
    assert!(
        line.ends_with(
            ":5:6: warning: `f0`, `f1`, `f2`, `f3`, `f4`, `f5`, `f6`, `f7`, `f8`, `f9` and 1990 \
             more have no spring path to ground or an input: rigid-body motion (K is singular \
             at 0 Hz)"
        ),
        "{line:.500}"
    );
    // An unknown output lists the model's outputs the same way.
    let mut text = String::from("model outs\ninput base\nmass a = 1 kg\n");
    text.push_str("spring s (base, a) k = 1 N/m\n");
    for k in 0..50 {
        text.push_str(&format!("output o{k} = a\n"));
    }
    std::fs::write(&path, text).unwrap();
    let out = qcar(&["zeros", path.to_str().unwrap(), "--output", "zzz"]);
    assert_eq!(
        stderr(&out),
        "error: unknown output `zzz` (the model's outputs: o0, o1, o2, o3, o4, o5, o6, o7, o8, \
         o9 and 40 more)\n"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn every_short_diagnostic_starts_with_its_place() {
    let out = qcar(&[
        "check",
        "tests/data/err/not_utf8.qcar",
        "--diagnostic-format",
        "short",
    ]);
    assert_eq!(code(&out), Some(2));
    assert_eq!(
        stderr(&out),
        "tests/data/err/not_utf8.qcar:1:29: error: the file is not valid UTF-8 (byte 28)\n"
    );
    // Rich: the line, with the bad bytes shown as U+FFFD, and the hint.
    let rich = stderr(&qcar(&["check", "tests/data/err/not_utf8.qcar"]));
    assert!(
        rich.contains("# A file that is not UTF-8: \u{FFFD}"),
        "{rich}"
    );
    assert!(rich.contains("save it as UTF-8"), "{rich}");
    // Without a place in a file: one `severity: message` line, also for an unknown case.
    let out = qcar(&[
        "check",
        "models/paper/sdof.qcar@nosuchcase",
        "--diagnostic-format",
        "short",
    ]);
    assert_eq!(code(&out), Some(2));
    let err = stderr(&out);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.starts_with("error: "), "{err}");
}
