//! End-to-end: the built `qcar` binary on every shipped model and example, its JSON, CSV
//! and Matrix Market output, its exit codes, and snapshots of the human-readable reports.

mod cli;

use cli::{qcar, root, stderr, stdout};
use std::path::{Path, PathBuf};

/// Every `.qcar` file under `models/` and `examples/` except deliberately invalid ones.
fn shipped_models() -> Vec<String> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                walk(&path, out);
            } else if path.extension().is_some_and(|e| e == "qcar") {
                out.push(path);
            }
        }
    }
    let mut files = Vec::new();
    walk(&root().join("models"), &mut files);
    walk(&root().join("examples"), &mut files);
    let mut names: Vec<String> = files
        .iter()
        .map(|p| {
            p.strip_prefix(root())
                .unwrap()
                .to_string_lossy()
                .replace('\\', "/")
        })
        .filter(|p| !p.contains("/err/") && !p.contains("/invalid/"))
        .collect();
    names.sort();
    assert!(names.len() >= 6, "{names:?}");
    names
}

fn snapshot_name(model: &str, what: &str) -> String {
    format!(
        "{what}__{}",
        model.trim_end_matches(".qcar").replace('/', "__")
    )
}

#[test]
fn check_and_analyze_every_shipped_model() {
    for model in shipped_models() {
        for what in ["check", "analyze"] {
            let out = qcar(&[what, &model]);
            assert!(
                out.status.success(),
                "qcar {what} {model}: {}",
                stderr(&out)
            );
            insta::with_settings!({ description => format!("qcar {what} {model}"), omit_expression => true }, {
                insta::assert_snapshot!(snapshot_name(&model, what), stdout(&out));
            });
        }
    }
}

#[test]
fn analyze_every_case_of_the_5dof_model() {
    for case in ["fig8", "fig9", "fig10", "fig11"] {
        let model = "models/paper/antiresonant_5dof.qcar";
        let out = qcar(&["analyze", model, "--case", case]);
        assert!(out.status.success(), "{}", stderr(&out));
        insta::with_settings!({ description => format!("qcar analyze {model} --case {case}"), omit_expression => true }, {
            insta::assert_snapshot!(format!("analyze__antiresonant_5dof__{case}"), stdout(&out));
        });
    }
}

#[test]
fn frf_json_has_the_documented_keys_and_the_closed_form_values() {
    let out = qcar(&[
        "frf",
        "models/paper/lever_isolator_sdof.qcar",
        "--from",
        "0.1",
        "--to",
        "10",
        "--points",
        "41",
        "--format",
        "json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let doc: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    assert_eq!(doc["model"], "lever_isolator_sdof");
    assert!(doc["case"].is_null());
    let freqs: Vec<f64> = doc["frequency_hz"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(freqs.len(), 41);
    assert!((freqs[0] - 0.1).abs() < 1e-12 && (freqs[40] - 10.0).abs() < 1e-9);
    let r = &doc["responses"][0];
    assert_eq!(
        (r["output"].as_str(), r["input"].as_str()),
        (Some("T"), Some("base"))
    );
    let (alpha, mu) = (11.1_f64, 0.001_f64);
    let (fz2, fp2) = (
        1.0 / (mu * alpha * (alpha - 1.0)),
        1.0 / (1.0 + mu * alpha * alpha),
    );
    for (k, f) in freqs.iter().enumerate() {
        let re = r["re"][k].as_f64().unwrap();
        let im = r["im"][k].as_f64().unwrap();
        let exact = (1.0 - f * f / fz2) / (1.0 - f * f / fp2);
        assert!(
            (re - exact).abs() <= 1e-9 * exact.abs() && im.abs() < 1e-12,
            "{f} Hz: {re} vs {exact}"
        );
    }
}

#[test]
fn frf_csv_and_table_formats() {
    let out = qcar(&[
        "frf",
        "models/paper/antiresonant_5dof.qcar",
        "--case",
        "fig8",
        "--points",
        "5",
        "--format",
        "csv",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("frequency_hz,T/road_mag,T/road_db,T/road_phase_deg,T/road_re,T/road_im")
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 5);
    for row in &rows {
        let (mag, db, phase, re, im) = (row[1], row[2], row[3], row[4], row[5]);
        assert!((mag - (re * re + im * im).sqrt()).abs() <= 1e-12 * mag);
        assert!((db - 20.0 * mag.log10()).abs() < 1e-9);
        assert!((phase - im.atan2(re).to_degrees()).abs() < 1e-9);
    }
    // Columns are named OUTPUT/INPUT_QUANTITY, whatever the number of inputs.
    let out = qcar(&[
        "frf",
        "examples/machine_mount.qcar",
        "--points",
        "3",
        "--format",
        "csv",
        "--output",
        "F_floor",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        stdout(&out).starts_with("frequency_hz,F_floor/unbalance_mag,"),
        "{}",
        stdout(&out)
    );
    let out = qcar(&[
        "frf",
        "models/paper/sdof.qcar",
        "--points",
        "4",
        "--lin",
        "--from",
        "0",
        "--to",
        "3",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(stdout(&out).lines().count(), 5, "{}", stdout(&out));
}

#[test]
fn frf_writes_to_a_file() {
    let dir = std::env::temp_dir().join(format!("qcar-e2e-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("frf.json");
    let out = qcar(&[
        "frf",
        "models/paper/quarter_car_2dof.qcar",
        "--points",
        "7",
        "--format",
        "json",
        "-o",
        file.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    assert_eq!(doc["frequency_hz"].as_array().unwrap().len(), 7);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn matrices_json_and_matrix_market() {
    let out = qcar(&[
        "matrices",
        "models/paper/antiresonant_5dof.qcar",
        "--case",
        "fig9",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let doc: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    let names: Vec<&str> = doc["coordinates"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        ["wheel", "base", "body", "tire.m[1]", "tire.m[2]", "road"]
    );
    assert_eq!(doc["n_free"], 5);
    let m = |i: usize, j: usize| doc["M"][i][j].as_f64().unwrap();
    let (a, mis) = (2.17, 0.5);
    let (base, body, tread1) = (1, 2, 3);
    assert!((m(body, body) - (454.0 + a * a * mis)).abs() < 1e-9);
    assert!((m(base, body) + a * (a - 1.0) * mis).abs() < 1e-12 && m(base, body) == m(body, base));
    assert!((doc["K_im"][tread1][tread1].as_f64().unwrap() - 2.0 * 3.0 * 176e3 * 0.1).abs() < 1e-6);
    assert_eq!(doc["inputs"][0]["column"][5], 1.0);

    let dir = std::env::temp_dir().join(format!("qcar-mtx-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let prefix = dir.join("car");
    let out = qcar(&[
        "matrices",
        "models/paper/quarter_car_4dof.qcar",
        "--format",
        "mtx",
        "-o",
        prefix.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let k = std::fs::read_to_string(dir.join("car_K.mtx")).unwrap();
    let mut lines = k.lines();
    assert_eq!(
        lines.next(),
        Some("%%MatrixMarket matrix coordinate complex general")
    );
    let header: Vec<usize> = lines
        .next()
        .unwrap()
        .split(' ')
        .map(|x| x.parse().unwrap())
        .collect();
    assert_eq!(&header[..2], &[5, 5]);
    assert_eq!(lines.count(), header[2]);
    for f in [
        "car_M.mtx",
        "car_C.mtx",
        "car_B.mtx",
        "car_coords.txt",
        "car_inputs.txt",
    ] {
        assert!(dir.join(f).exists(), "{f}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn exit_codes_and_one_line_command_line_errors() {
    let model = "models/paper/antiresonant_5dof.qcar";
    let cases: &[(&[&str], &str)] = &[
        (&["check", "models/paper/no_such_file.qcar"], "cannot read"),
        (
            &["analyze", model, "--case", "fig12"],
            "unknown case `fig12`",
        ),
        (&["frf", model, "--set", "alfa=2"], "did you mean `alpha`?"),
        (&["frf", model, "--set", "alpha"], "expected NAME=EXPR"),
        (&["frf", model, "--set", "alpha=2 +"], "--set alpha=2 +"),
        (
            &["frf", model, "--set", "ks=1"],
            "a let is derived from params",
        ),
        (&["frf", model, "--set", "mis=2 N/m"], "`mis` is in kg"),
        (&["frf", model, "--from", "10", "--to", "1"], "bad sweep"),
        (
            &["frf", model, "--from", "0", "--log"],
            "log sweep cannot start at 0 Hz",
        ),
        (&["frf", model, "--points", "0"], "at least one point"),
        (&["frf", model, "--output", "X"], "unknown output `X`"),
    ];
    for (args, needle) in cases {
        let out = qcar(args);
        assert_eq!(
            out.status.code(),
            Some(2),
            "qcar {args:?}: {}",
            stderr(&out)
        );
        let err = stderr(&out);
        assert!(
            err.contains(needle),
            "qcar {args:?}: expected {needle:?} in {err}"
        );
        assert_eq!(err.lines().count(), 1, "qcar {args:?}: one line, got {err}");
    }
    let out = qcar(&["frobnicate"]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn an_invalid_model_exits_2_with_a_located_diagnostic() {
    let out = qcar(&["check", "tests/data/err/damper_in_stiffness_units.qcar"]);
    assert_eq!(out.status.code(), Some(2));
    let err = stderr(&out);
    assert!(
        err.contains("tests/data/err/damper_in_stiffness_units.qcar:5:"),
        "{err}"
    );
    assert!(
        err.contains("a damper's c must be in N*s/m; this is in N/m"),
        "{err}"
    );
    let out = qcar(&[
        "check",
        "tests/data/err/damper_in_stiffness_units.qcar",
        "--diagnostic-format",
        "short",
    ]);
    assert_eq!(
        stderr(&out).trim(),
        "tests/data/err/damper_in_stiffness_units.qcar:5:27: error: a damper's c must be in N*s/m; this is in N/m"
    );
}

#[test]
fn a_resonance_on_the_grid_is_a_warning_not_a_crash() {
    // The undamped SDOF resonates at exactly 1 Hz, which this grid hits.
    let out = qcar(&[
        "frf",
        "models/paper/sdof.qcar",
        "--from",
        "0.5",
        "--to",
        "1.5",
        "--points",
        "3",
        "--lin",
        "--format",
        "json",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("singular at 1 Hz"),
        "{}",
        stderr(&out)
    );
    let doc: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    assert!(
        doc["responses"][0]["re"][1].is_null(),
        "NaN is written as null"
    );
}

#[test]
fn poles_zeros_and_modes_tables_of_every_shipped_model() {
    for model in shipped_models() {
        let mut text = String::new();
        for what in ["poles", "modes"] {
            let out = qcar(&[what, &model]);
            assert!(
                out.status.success(),
                "qcar {what} {model}: {}",
                stderr(&out)
            );
            text.push_str(&format!("$ qcar {what} {model}\n{}\n", stdout(&out)));
        }
        let check = stdout(&qcar(&["matrices", &model]));
        let doc: serde_json::Value = serde_json::from_str(&check).unwrap();
        let inputs: Vec<String> = doc["inputs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|i| i["name"].as_str().unwrap().to_string())
            .collect();
        let frf: serde_json::Value = serde_json::from_str(&stdout(&qcar(&[
            "frf", &model, "--points", "2", "--format", "json",
        ])))
        .unwrap();
        let mut outputs: Vec<String> = frf["responses"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r["output"].as_str().unwrap().to_string())
            .collect();
        outputs.dedup();
        for output in &outputs {
            for input in &inputs {
                let out = qcar(&["zeros", &model, "--output", output, "--input", input]);
                // An input with delayed followers has e^(-sT) terms: its zeros are refused
                // (exit 1, one line naming the followers), and the refusal is snapshotted.
                if stderr(&out).contains("is followed with a delay by") {
                    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
                    text.push_str(&format!(
                        "$ qcar zeros {model} --output {output} --input {input}\n{}\n",
                        stderr(&out)
                    ));
                    continue;
                }
                assert!(
                    out.status.success(),
                    "qcar zeros {model} {output}/{input}: {}",
                    stderr(&out)
                );
                text.push_str(&format!(
                    "$ qcar zeros {model} --output {output} --input {input}\n{}\n",
                    stdout(&out)
                ));
            }
        }
        insta::with_settings!({ description => format!("poles, modes and zeros of {model}"), omit_expression => true }, {
            insta::assert_snapshot!(snapshot_name(&model, "eigen"), text);
        });
    }
}

#[test]
fn poles_zeros_and_modes_json_have_the_documented_keys() {
    let model = "models/paper/quarter_car_2dof.qcar";
    let doc: serde_json::Value =
        serde_json::from_str(&stdout(&qcar(&["poles", model, "--format", "json"]))).unwrap();
    let poles = doc["poles"].as_array().unwrap();
    assert_eq!(poles.len(), 2);
    for key in [
        "re",
        "im",
        "natural_frequency_hz",
        "damped_frequency_hz",
        "damping_ratio",
    ] {
        assert!(poles[0][key].is_f64(), "{key}");
    }
    // re, im in rad/s: the paper's -0.316 +/- 1.02i Hz.
    assert!((poles[0]["re"].as_f64().unwrap() / std::f64::consts::TAU + 0.316).abs() < 0.005);
    assert!((poles[0]["damped_frequency_hz"].as_f64().unwrap() - 1.02).abs() < 0.005);

    let doc: serde_json::Value = serde_json::from_str(&stdout(&qcar(&[
        "zeros", model, "--output", "T", "--format", "json",
    ])))
    .unwrap();
    assert_eq!(
        (doc["output"].as_str(), doc["input"].as_str()),
        (Some("T"), Some("road"))
    );
    let z = &doc["zeros"][0];
    assert!(
        (z["re"].as_f64().unwrap() + 10.0).abs() < 1e-6
            && z["frequency_hz"].as_f64().unwrap() > 1.59
    );

    let doc: serde_json::Value =
        serde_json::from_str(&stdout(&qcar(&["modes", model, "--format", "json"]))).unwrap();
    let mode = &doc["modes"][0];
    assert!(mode["frequency_hz"].is_f64() && mode["modal_mass"].is_f64());
    assert!(mode["shape"]["body"].is_f64() && mode["shape"]["wheel"].is_f64());
    assert!(mode["participation"]["road"].is_f64());
    assert!(mode["kinetic_energy_fraction"]["body"].as_f64().unwrap() > 0.99);

    // A channel that does not exist is a usage error.
    let out = qcar(&["zeros", model, "--output", "X"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
}

#[test]
fn a_singular_pencil_is_refused_at_the_declaring_line() {
    // Today's binary printed three poles at 0 for a lone node, NaN responses for a
    // dangling one, with exit 0.
    for (file, line, what) in [
        ("tests/data/err/lone_node.qcar", 2, "no element acts on `x`"),
        (
            "tests/data/err/dangling_node.qcar",
            4,
            "no element acts on `loose`",
        ),
        (
            "tests/data/err/floating_nodes.qcar",
            6,
            "`a` and `b` can move",
        ),
        (
            "tests/data/err/lever_null_vector.qcar",
            6,
            "`b` and `a` can move",
        ),
    ] {
        for command in ["poles", "frf", "modes"] {
            let out = qcar(&[command, file, "--diagnostic-format", "short"]);
            assert_eq!(out.status.code(), Some(2), "qcar {command} {file}");
            let err = stderr(&out);
            assert!(
                err.contains(&format!("{file}:{line}:6: error: {what}")),
                "qcar {command} {file}: {err}"
            );
            assert!(
                stdout(&out).is_empty(),
                "qcar {command} {file}: {}",
                stdout(&out)
            );
        }
    }
}
