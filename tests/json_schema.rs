//! Every command's `--format json` against its JSON Schema in docs/schema/ (the schemas
//! forbid undocumented keys, so an output that grows a key without its schema fails), the
//! header every document carries (`model`, `case`, `set`), the numbers' consistency between
//! commands and forms (JSON, CSV, the table), and `-o FILE` choosing the form by extension.

mod cli;

use cli::{qcar, root, stderr, stdout};
use serde_json::Value;

const PAPER: &str = "models/paper/antiresonant_5dof.qcar";
const RIDE: &str = "models/ride/antiresonant_5dof.qcar";
const HALF: &str = "models/ride/half_car_delay.qcar";
const CHAIN: &str = "models/tire/quarter_car_chain_tire.qcar";

fn schema(name: &str) -> jsonschema::Validator {
    let path = root().join(format!("docs/schema/{name}.schema.json"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
    let schema: Value = serde_json::from_str(&text).unwrap();
    jsonschema::draft202012::new(&schema).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// Runs qcar, expects success and JSON on stdout, checks it against `schema_name`.
fn json_of(schema_name: &str, args: &[&str]) -> Value {
    let out = qcar(args);
    assert!(out.status.success(), "qcar {args:?}: {}", stderr(&out));
    let doc: Value = serde_json::from_str(&stdout(&out))
        .unwrap_or_else(|e| panic!("qcar {args:?}: not JSON ({e})"));
    assert_valid(schema_name, &doc, &format!("qcar {args:?}"));
    doc
}

/// Asserts `doc` is valid under `schema_name`, listing every violation with its place.
fn assert_valid(schema_name: &str, doc: &Value, what: &str) {
    let errors: Vec<String> = schema(schema_name)
        .iter_errors(doc)
        .map(|e| format!("{} at {}", e, e.instance_path()))
        .collect();
    assert!(
        errors.is_empty(),
        "{what} against {schema_name}.schema.json:\n{}",
        errors.join("\n")
    );
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("{v} is not a number"))
}

fn close(a: f64, b: f64, rtol: f64) -> bool {
    (a - b).abs() <= rtol * a.abs().max(b.abs()).max(1e-300)
}

#[test]
fn every_command_matches_its_schema() {
    let runs: &[(&str, &[&str])] = &[
        ("check", &["check", PAPER, "--format", "json"]),
        ("check", &["check", HALF, "--format", "json"]),
        ("analyze", &["analyze", PAPER, "--format", "json"]),
        ("analyze", &["analyze", HALF, "--format", "json"]),
        ("frf", &["frf", PAPER, "--points", "5", "--format", "json"]),
        (
            "frf",
            &[
                "frf", PAPER, "--points", "9", "--shard", "2/3", "--format", "json",
            ],
        ),
        ("poles", &["poles", PAPER, "--format", "json"]),
        (
            "poles",
            &["poles", CHAIN, "--lowest", "3", "--format", "json"],
        ),
        (
            "zeros",
            &["zeros", PAPER, "--output", "T", "--format", "json"],
        ),
        ("modes", &["modes", HALF, "--format", "json"]),
        (
            "modes",
            &["modes", CHAIN, "--lowest", "2", "--format", "json"],
        ),
        ("peaks", &["peaks", HALF, "--format", "json"]),
        ("peaks", &["peaks", PAPER, "--format", "json"]),
        (
            "compare",
            &[
                "compare", PAPER, PAPER, "--set-a", "beta=3", "--format", "json",
            ],
        ),
        (
            "compare",
            &[
                "compare", RIDE, RIDE, "--set-b", "beta=3", "--output", "acc", "--road", "C",
                "--speed", "20m/s", "--format", "json",
            ],
        ),
        (
            "tune",
            &[
                "tune",
                PAPER,
                "--param",
                "beta",
                "--zero-at",
                "100",
                "--format",
                "json",
            ],
        ),
        (
            "tune",
            &[
                "tune",
                PAPER,
                "--param",
                "beta",
                "--peak-at",
                "7",
                "--band",
                "0..20Hz",
                "--format",
                "json",
            ],
        ),
        (
            "sweep",
            &["sweep", PAPER, "--param", "beta=2,4", "--format", "json"],
        ),
        (
            "sweep",
            &[
                "sweep",
                RIDE,
                "--param",
                "beta=2..4:3",
                "--metric",
                "max,ride",
                "--output",
                "acc",
                "--road",
                "C",
                "--speed",
                "20m/s",
                "--shard",
                "1/2",
                "--format",
                "json",
            ],
        ),
        (
            "ride",
            &[
                "ride", RIDE, "--road", "C", "--speed", "20m/s", "--format", "json",
            ],
        ),
        (
            "ride",
            &[
                "ride",
                RIDE,
                "--road",
                "C",
                "--speed",
                "10m/s,20m/s",
                "--format",
                "json",
            ],
        ),
        ("matrices", &["matrices", PAPER, "--format", "json"]),
        (
            "state-space",
            &[
                "matrices",
                "models/paper/lever_isolator_sdof.qcar",
                "--format",
                "state-space",
            ],
        ),
    ];
    for (name, args) in runs {
        json_of(name, args);
    }
}

#[test]
fn every_document_says_which_model_case_and_overrides_it_answers() {
    let with = |cmd: &[&str]| {
        let mut args: Vec<String> = cmd.iter().map(|s| s.to_string()).collect();
        args.push(format!("{PAPER}@fig9"));
        for a in [
            "--set",
            "beta=4",
            "--set",
            "mis = 0.6 kg",
            "--format",
            "json",
        ] {
            args.push(a.to_string());
        }
        args
    };
    for (schema_name, cmd) in [
        ("check", vec!["check"]),
        ("analyze", vec!["analyze"]),
        ("frf", vec!["frf", "--points", "3"]),
        ("poles", vec!["poles"]),
        ("zeros", vec!["zeros", "--output", "T"]),
        ("modes", vec!["modes"]),
        ("peaks", vec!["peaks"]),
        ("tune", vec!["tune", "--param", "alpha", "--zero-at", "120"]),
        (
            "sweep",
            vec!["sweep", "--param", "alpha=2,3", "--metric", "max"],
        ),
        ("matrices", vec!["matrices"]),
    ] {
        let args = with(&cmd);
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let doc = json_of(schema_name, &refs);
        assert_eq!(doc["model"], "antiresonant_5dof", "{cmd:?}");
        assert_eq!(doc["case"], "fig9", "{cmd:?}");
        assert_eq!(
            doc["set"],
            serde_json::json!({"beta": "4", "mis": "0.6 kg"}),
            "{cmd:?}"
        );
    }
    // The overrides really were applied: the param listing says so.
    let check = json_of(
        "check",
        &["check", PAPER, "--set", "beta=4", "--format", "json"],
    );
    let beta = check["params"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "beta")
        .unwrap();
    assert_eq!(num(&beta["value"]), 4.0);
    assert_eq!(beta["from"], "set");
    // compare: each side its own.
    let doc = json_of(
        "compare",
        &[
            "compare",
            &format!("{PAPER}@fig8"),
            PAPER,
            "--set",
            "mis=0.4kg",
            "--set-b",
            "beta=3",
            "--format",
            "json",
        ],
    );
    assert_eq!(doc["a"]["case"], "fig8");
    assert_eq!(doc["b"]["case"], Value::Null);
    assert_eq!(doc["a"]["set"], serde_json::json!({"mis": "0.4kg"}));
    assert_eq!(
        doc["b"]["set"],
        serde_json::json!({"mis": "0.4kg", "beta": "3"})
    );
}

#[test]
fn the_numbers_agree_between_commands_and_with_themselves() {
    let poles = json_of("poles", &["poles", PAPER, "--format", "json"]);
    let poles = poles["poles"].as_array().unwrap();
    assert_eq!(poles.len(), 5, "5 free coordinates, 5 oscillatory pairs");
    for p in poles {
        let (re, im) = (num(&p["re"]), num(&p["im"]));
        let wn = re.hypot(im);
        assert!(im >= 0.0);
        assert!(close(
            num(&p["natural_frequency_hz"]),
            wn / std::f64::consts::TAU,
            1e-14
        ));
        assert!(close(
            num(&p["damped_frequency_hz"]),
            im / std::f64::consts::TAU,
            1e-14
        ));
        assert!(close(num(&p["damping_ratio"]), -re / wn, 1e-14));
    }
    // analyze says the same poles, peaks and zeros as the single commands.
    let analyze = json_of("analyze", &["analyze", PAPER, "--format", "json"]);
    assert_eq!(analyze["poles"].as_array().unwrap(), poles);
    assert_eq!(num(&analyze["counts"]["free"]), 5.0);
    let zeros = json_of(
        "zeros",
        &["zeros", PAPER, "--output", "T", "--format", "json"],
    );
    let channel = &analyze["channels"][0];
    assert_eq!(channel["output"], "T");
    assert_eq!(channel["zeros"], zeros["zeros"]);
    let peaks = json_of("peaks", &["peaks", PAPER, "--format", "json"]);
    for key in ["peaks", "notches"] {
        let (a, b) = (
            channel[key].as_array().unwrap(),
            peaks[key].as_array().unwrap(),
        );
        assert_eq!(a.len(), b.len(), "{key}");
        for (x, y) in a.iter().zip(b) {
            assert!(
                close(num(&x["frequency_hz"]), num(&y["frequency_hz"]), 1e-9),
                "{key}"
            );
        }
    }
    // The paper's fig-8 design puts a notch on the first tire resonance (paper.md: ~120 Hz).
    let notches = json_of(
        "peaks",
        &["peaks", &format!("{PAPER}@fig8"), "--format", "json"],
    );
    assert!(
        notches["notches"]
            .as_array()
            .unwrap()
            .iter()
            .any(|n| (100.0..140.0).contains(&num(&n["frequency_hz"]))),
        "{notches}"
    );
    // The CSV of poles holds the JSON's numbers (round-trip formatting).
    let out = qcar(&["poles", PAPER, "--format", "csv"]);
    let text = stdout(&out);
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("re_rad_s,im_rad_s,natural_frequency_hz,damped_frequency_hz,damping_ratio")
    );
    for (line, p) in lines.zip(poles) {
        let cells: Vec<f64> = line.split(',').map(|c| c.parse().unwrap()).collect();
        assert_eq!(cells[0], num(&p["re"]));
        assert_eq!(cells[1], num(&p["im"]));
    }
    // The modes' CSV: one shape column per coordinate, frequencies as in JSON.
    let modes = json_of("modes", &["modes", PAPER, "--format", "json"]);
    let out = stdout(&qcar(&["modes", PAPER, "--format", "csv"]));
    let head = out.lines().next().unwrap();
    assert!(
        head.starts_with("frequency_hz,modal_mass,shape_wheel,"),
        "{head}"
    );
    let f1: f64 = out
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert_eq!(f1, num(&modes["modes"][0]["frequency_hz"]));
    // check: every coordinate listed; the free ones first.
    let check = json_of("check", &["check", PAPER, "--format", "json"]);
    let coords = check["coordinates"].as_array().unwrap();
    let n_free = check["n_free"].as_u64().unwrap() as usize;
    assert_eq!(
        coords.len(),
        n_free + check["n_prescribed"].as_u64().unwrap() as usize
    );
    assert!(coords[..n_free].iter().all(|c| c["free"] == true));
    assert!(coords[n_free..].iter().all(|c| c["free"] == false));
}

#[test]
fn a_snapshot_file_matches_its_schema() {
    let dir = std::env::temp_dir().join(format!("qcar-json-schema-snap-{}", std::process::id()));
    let d = dir.to_str().unwrap();
    let fig8 = format!("{PAPER}@fig8");
    for args in [
        vec![
            "snapshot", &fig8, "--dir", d, "--update", "--set", "ms=450kg",
        ],
        vec!["snapshot", HALF, "--dir", d, "--update"],
    ] {
        let out = qcar(&args);
        assert!(out.status.success(), "{}", stderr(&out));
    }
    for (name, set) in [
        (
            "antiresonant_5dof@fig8.json",
            serde_json::json!({"ms": "450kg"}),
        ),
        ("half_car_delay.json", serde_json::json!({})),
    ] {
        let text = std::fs::read_to_string(dir.join(name)).unwrap();
        let doc: Value = serde_json::from_str(&text).unwrap();
        assert_valid("snapshot", &doc, name);
        assert_eq!(doc["set"], set);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_output_file_extension_picks_the_form() {
    let dir = std::env::temp_dir().join(format!("qcar-json-schema-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let stdout_json = stdout(&qcar(&["poles", PAPER, "--format", "json"]));
    let stdout_csv = stdout(&qcar(&["poles", PAPER, "--format", "csv"]));
    let stdout_table = stdout(&qcar(&["poles", PAPER]));
    for (name, want) in [
        ("p.json", &stdout_json),
        ("p.JSON", &stdout_json),
        ("p.csv", &stdout_csv),
        ("p.txt", &stdout_table),
    ] {
        let path = dir.join(name);
        let out = qcar(&["poles", PAPER, "-o", path.to_str().unwrap()]);
        assert!(out.status.success(), "{}", stderr(&out));
        assert!(stdout(&out).is_empty(), "the answer went to the file");
        assert_eq!(&std::fs::read_to_string(&path).unwrap(), want, "{name}");
    }
    // --format wins over the extension.
    let path = dir.join("q.json");
    let out = qcar(&[
        "zeros",
        PAPER,
        "--output",
        "T",
        "--format",
        "csv",
        "-o",
        path.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        std::fs::read_to_string(&path)
            .unwrap()
            .starts_with("output,input,")
    );
    // Every command with a result takes -o.
    for cmd in [
        vec!["check", PAPER],
        vec!["analyze", PAPER],
        vec!["peaks", PAPER],
        vec!["modes", PAPER],
        vec!["tune", PAPER, "--param", "beta", "--zero-at", "100"],
        vec!["compare", PAPER, PAPER, "--set-a", "beta=3"],
    ] {
        let path = dir.join(format!("{}.json", cmd[0]));
        let mut args = cmd.clone();
        args.extend(["-o", path.to_str().unwrap()]);
        let out = qcar(&args);
        assert!(out.status.success(), "{cmd:?}: {}", stderr(&out));
        let doc: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        schema(cmd[0]).validate(&doc).unwrap();
    }
    // A form the command does not have: exit 2, nothing written, the forms it has named.
    let path = dir.join("t.csv");
    let out = qcar(&[
        "tune",
        PAPER,
        "--param",
        "beta",
        "--zero-at",
        "100",
        "-o",
        path.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("no csv form (it writes table, json)"),
        "{}",
        stderr(&out)
    );
    assert!(!path.exists());
    // The model itself is never the output.
    let out = qcar(&["poles", PAPER, "--format", "json", "-o", PAPER]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        std::fs::read_to_string(root().join(PAPER))
            .unwrap()
            .contains("model")
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
