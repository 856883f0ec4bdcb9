//! `qcar ride`, `qcar sweep --metric ride` and `qcar compare --road`, run as the binary:
//! the JSON and CSV shapes, the values against the library's `ride_rms` on the same model,
//! the scale laws of an ISO 8608 road (RMS ~ sqrt(Gd(n0)), RMS ~ sqrt(speed) at waviness 2),
//! the model's param `speed` taking `--speed`, and the usage errors.

mod cli;

use cli::{qcar, root, stderr, stdout};
use qcar::analysis::ride::{RideRequest, Road, ride_rms};
use serde_json::Value;

const HALF: &str = "models/ride/half_car_delay.qcar";
const QUARTER: &str = "models/paper/quarter_car_2dof.qcar";

fn json_of(args: &[&str]) -> Value {
    let out = qcar(args);
    assert!(out.status.success(), "{args:?}: {}", stderr(&out));
    serde_json::from_str(&stdout(&out)).expect("JSON")
}

/// `ride --format json` at one speed: (name, rms) per output.
fn ride_json(args: &[&str]) -> Vec<(String, f64)> {
    let mut all = vec!["ride"];
    all.extend_from_slice(args);
    all.extend(["--format", "json"]);
    let doc = json_of(&all);
    rms_list(&doc["outputs"])
}

fn rms_list(outputs: &Value) -> Vec<(String, f64)> {
    outputs
        .as_array()
        .expect("outputs")
        .iter()
        .map(|o| {
            (
                o["name"].as_str().unwrap().to_string(),
                o["rms"].as_f64().unwrap(),
            )
        })
        .collect()
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs())
}

fn model_text(path: &str) -> String {
    std::fs::read_to_string(root().join(path)).unwrap()
}

fn compile(text: &str) -> qcar::Model {
    qcar::compile_str(text, &qcar::CompileOptions::default()).expect("the model compiles")
}

/// The library's RMS of every output, unweighted, over the model's sweep.
fn library_rms(model: &qcar::Model, road: Road, v: f64) -> Vec<f64> {
    let request = RideRequest {
        outputs: (0..model.outputs.len()).map(|o| (o, None)).collect(),
    };
    let band = (model.sweep.from_hz, model.sweep.to_hz);
    ride_rms(model, road, v, band, &request)
        .unwrap()
        .iter()
        .map(|r| r.rms)
        .collect()
}

/// The half car with its param `speed` written as `v` m/s.
fn half_car_at(v: f64) -> qcar::Model {
    let text = model_text(HALF);
    let line = "param speed  = 20 m/s";
    assert!(text.contains(line), "the model's speed line changed");
    compile(&text.replace(line, &format!("param speed  = {v} m/s")))
}

#[test]
fn json_of_one_speed_has_its_shape_and_the_library_values() {
    let doc = json_of(&[
        "ride", HALF, "--road", "B", "--speed", "20m/s", "--format", "json",
    ]);
    assert_eq!(doc["model"], "half_car_delay");
    assert!(doc.get("case").is_some(), "{doc}");
    assert_eq!(doc["road"]["class"], "B");
    assert_eq!(doc["road"]["gd0_m3"].as_f64(), Some(64e-6));
    assert_eq!(doc["road"]["waviness"].as_f64(), Some(2.0));
    assert_eq!(doc["speed_m_s"].as_f64(), Some(20.0));
    let outputs = doc["outputs"].as_array().unwrap();
    let names: Vec<&str> = outputs
        .iter()
        .map(|o| o["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "heave_acc",
            "pitch_acc",
            "travel_f",
            "travel_r",
            "tyre_f_load",
            "tyre_r_load"
        ]
    );
    let units: Vec<&str> = outputs
        .iter()
        .map(|o| o["unit"].as_str().unwrap())
        .collect();
    assert_eq!(units, ["m/s^2", "rad/s^2", "m", "m", "N", "N"]);
    assert!(outputs.iter().all(|o| o["weighting"].is_null()));
    let lib = library_rms(&half_car_at(20.0), Road::class('B').unwrap(), 20.0);
    for (o, l) in outputs.iter().zip(&lib) {
        let rms = o["rms"].as_f64().unwrap();
        assert!(close(rms, *l, 1e-12), "{}: {rms} vs {l}", o["name"]);
        assert!(rms > 0.0);
    }
}

#[test]
fn a_range_of_speeds_gives_a_list_and_the_speed_param_follows() {
    let doc = json_of(&[
        "ride",
        HALF,
        "--road",
        "B",
        "--speed",
        "10m/s..40m/s:4",
        "--format",
        "json",
    ]);
    let docs = doc.as_array().expect("one document per speed");
    let speeds: Vec<f64> = docs
        .iter()
        .map(|d| d["speed_m_s"].as_f64().unwrap())
        .collect();
    assert_eq!(speeds, [10.0, 20.0, 30.0, 40.0]);
    for d in docs {
        let v = d["speed_m_s"].as_f64().unwrap();
        // The library on the model whose `speed` is written as v: the wheelbase delay.
        let lib = library_rms(&half_car_at(v), Road::class('B').unwrap(), v);
        for ((name, rms), l) in rms_list(&d["outputs"]).iter().zip(&lib) {
            assert!(close(*rms, *l, 1e-12), "{v} m/s {name}: {rms} vs {l}");
        }
    }
}

#[test]
fn the_speed_param_takes_speed_not_its_written_value() {
    // At 10 m/s the delay is (a + b) / 10 s. The model's written 20 m/s would halve it and
    // change the heave and pitch RMS: the check can tell the two apart.
    let cli = ride_json(&[HALF, "--road", "B", "--speed", "10m/s"]);
    let at_10 = library_rms(&half_car_at(10.0), Road::class('B').unwrap(), 10.0);
    let stale = library_rms(&half_car_at(20.0), Road::class('B').unwrap(), 10.0);
    for (k, (name, rms)) in cli.iter().enumerate() {
        assert!(
            close(*rms, at_10[k], 1e-12),
            "{name}: {rms} vs {}",
            at_10[k]
        );
    }
    assert!(
        !close(cli[0].1, stale[0], 1e-2),
        "heave: {} vs {}",
        cli[0].1,
        stale[0]
    );
    assert!(
        !close(cli[1].1, stale[1], 1e-2),
        "pitch: {} vs {}",
        cli[1].1,
        stale[1]
    );
    // A `--set speed=...` beside `--speed` would be silently overridden: refused.
    let out = qcar(&[
        "ride",
        HALF,
        "--set",
        "speed=30m/s",
        "--road",
        "B",
        "--speed",
        "10m/s",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("--set speed=30m/s: the param `speed` takes the value of --speed"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn class_c_is_twice_class_b_and_rms_goes_as_the_root_of_speed() {
    // Gd(n0) of class C is 4 times class B's: the RMS doubles. At waviness 2 the temporal
    // PSD is Gd(n0) n0^2 v / f^2: four times the speed doubles the RMS (the quarter car has
    // no speed-dependent delay).
    let rms =
        |road: &str, speed: &str| ride_json(&[QUARTER, "--road", road, "--speed", speed])[0].1;
    let (b, c) = (rms("B", "20m/s"), rms("C", "20m/s"));
    assert!(close(c / b, 2.0, 1e-9), "C/B = {}", c / b);
    let (slow, fast) = (rms("B", "10m/s"), rms("B", "40m/s"));
    assert!(close(fast / slow, 2.0, 1e-9), "40/10 m/s: {}", fast / slow);
    // Gd(n0) given as a number is the class's.
    assert_eq!(rms("64e-6m^3", "20m/s"), b);
    // Another waviness breaks the square-root law: 3 makes RMS ~ v.
    let w3 = |speed: &str| {
        ride_json(&[QUARTER, "--road", "B", "--waviness", "3", "--speed", speed])[0].1
    };
    assert!(!close(w3("40m/s") / w3("10m/s"), 2.0, 1e-2));
}

#[test]
fn csv_has_a_header_and_one_row_per_speed_and_output() {
    let out = qcar(&[
        "ride",
        HALF,
        "--road",
        "B",
        "--speed",
        "10m/s,20m/s",
        "--output",
        "heave_acc",
        "--output",
        "travel_f",
        "--weight",
        "heave_acc=wk",
        "--format",
        "csv",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "speed_m_s,output,rms,unit,weighting");
    assert_eq!(lines.len(), 5, "{text}");
    let cells: Vec<Vec<&str>> = lines[1..].iter().map(|l| l.split(',').collect()).collect();
    let keys: Vec<(f64, &str, &str, &str)> = cells
        .iter()
        .map(|c| (c[0].parse().unwrap(), c[1], c[3], c[4]))
        .collect();
    assert_eq!(
        keys,
        [
            (10.0, "heave_acc", "m/s^2", "Wk"),
            (10.0, "travel_f", "m", "none"),
            (20.0, "heave_acc", "m/s^2", "Wk"),
            (20.0, "travel_f", "m", "none"),
        ]
    );
    // The unweighted travel at 20 m/s is the JSON's (to the integration's tolerance: the
    // adaptive pieces are shared by the outputs asked together).
    let json = ride_json(&[
        HALF, "--road", "B", "--speed", "20m/s", "--output", "travel_f",
    ]);
    let travel: f64 = cells[3][2].parse().unwrap();
    assert!(close(travel, json[0].1, 1e-9), "{travel} vs {}", json[0].1);
    // Wk lowers the heave acceleration of a car body (it attenuates above ~8 Hz and below
    // ~1 Hz but not in the body's band): it changes the value.
    let raw = ride_json(&[
        HALF,
        "--road",
        "B",
        "--speed",
        "20m/s",
        "--output",
        "heave_acc",
    ]);
    assert_ne!(cells[2][2].parse::<f64>().unwrap(), raw[0].1);
}

fn usage(args: &[&str]) -> String {
    let out = qcar(args);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
    let err = stderr(&out);
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    err
}

#[test]
fn usage_errors_name_the_flag() {
    let base = ["ride", HALF, "--road", "B", "--speed", "20m/s"];
    let with = |extra: &[&str]| {
        let mut a = base.to_vec();
        a.extend_from_slice(extra);
        usage(&a)
    };
    let e = with(&["--weight", "travel_f=wk"]);
    assert!(
        e.contains("--weight travel_f=wk") && e.contains("`travel_f` is in m"),
        "{e}"
    );
    let e = with(&["--output", "heave"]);
    assert!(e.contains("unknown output `heave`"), "{e}");
    let e = with(&["--weight", "heave_acc=wz"]);
    assert!(e.contains("unknown weighting `wz`"), "{e}");
    for road in ["Z", "-1", "1 kg"] {
        let e = usage(&["ride", HALF, "--road", road, "--speed", "20m/s"]);
        assert!(e.contains(&format!("--road {road}")), "{e}");
    }
    let e = usage(&["ride", HALF, "--road", "B", "--speed", "20"]);
    assert!(
        e.contains("--speed 20") && e.contains("unit of speed"),
        "{e}"
    );
    let e = usage(&["ride", HALF, "--road", "B", "--speed", "0m/s"]);
    assert!(e.contains("--speed 0m/s") && e.contains("positive"), "{e}");
}

#[test]
fn a_psd_that_diverges_towards_0_hz_is_a_numerical_failure() {
    // The body displacement follows the road at low frequency, whose displacement PSD at
    // waviness 2 goes as 1/f^2: no finite mean square from 0 Hz.
    let out = qcar(&[
        "ride", QUARTER, "--road", "B", "--speed", "20m/s", "--band", "all",
    ]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let err = stderr(&out);
    assert!(err.contains("does not converge towards 0 Hz"), "{err}");
    assert!(stdout(&out).is_empty());
}

#[test]
fn output_file_is_written_whole() {
    let dir = std::env::temp_dir().join(format!("qcar-ride-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("ride.json");
    let args = [
        "ride", HALF, "--road", "B", "--speed", "20m/s", "--format", "json",
    ];
    let mut with_file = args.to_vec();
    let p = path.to_str().unwrap();
    with_file.extend(["-o", p]);
    let out = qcar(&with_file);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stdout(&out).is_empty());
    let written = std::fs::read_to_string(&path).unwrap();
    assert_eq!(written, stdout(&qcar(&args)));
    // Nothing else (no temporary file) is left in the directory.
    let left: Vec<_> = std::fs::read_dir(&dir).unwrap().collect();
    assert_eq!(left.len(), 1);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `sweep --metric ride --format json`: per row (value, [(name, rms)]).
/// A study's row: the param's SI value, (output, rms) of each output.
type RideRow = (f64, Vec<(String, f64)>);

fn sweep_ride(args: &[&str]) -> (Value, Vec<RideRow>) {
    let mut all = vec!["sweep"];
    all.extend_from_slice(args);
    all.extend(["--metric", "ride", "--format", "json"]);
    let doc = json_of(&all);
    let rows = doc["rows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| (r["value"].as_f64().unwrap(), rms_list(&r["ride"])))
        .collect();
    (doc, rows)
}

#[test]
fn a_study_of_ride_equals_ride_at_each_value() {
    // The half car has a param `speed`: --speed sets it for every value of --param kf.
    let (doc, rows) = sweep_ride(&[
        HALF,
        "--param",
        "kf=15kN/m,22kN/m",
        "--road",
        "B",
        "--speed",
        "10m/s",
    ]);
    assert_eq!(doc["ride"]["speed_m_s"].as_f64(), Some(10.0));
    assert_eq!(doc["ride"]["road"]["class"], "B");
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0].0, 15e3);
    for (value, ride) in &rows {
        let kf = format!("kf={value}N/m");
        let direct = ride_json(&[HALF, "--set", &kf, "--road", "B", "--speed", "10m/s"]);
        assert_eq!(ride, &direct, "{kf}");
    }
    assert_ne!(rows[0].1, rows[1].1);
}

#[test]
fn a_study_of_speed_drives_the_road_at_each_value() {
    let (doc, rows) = sweep_ride(&[
        HALF,
        "--param",
        "speed=10m/s,30m/s",
        "--road",
        "C",
        "--output",
        "heave_acc",
        "--output",
        "pitch_acc",
        "--weight",
        "heave_acc=wk",
    ]);
    assert!(doc["ride"]["speed_m_s"].is_null());
    let direct = json_of(&[
        "ride",
        HALF,
        "--road",
        "C",
        "--speed",
        "10m/s,30m/s",
        "--output",
        "heave_acc",
        "--output",
        "pitch_acc",
        "--weight",
        "heave_acc=wk",
        "--format",
        "json",
    ]);
    let direct = direct.as_array().unwrap();
    for ((value, ride), d) in rows.iter().zip(direct) {
        assert_eq!(Some(*value), d["speed_m_s"].as_f64());
        assert_eq!(ride, &rms_list(&d["outputs"]));
    }
    let e = usage(&[
        "sweep",
        HALF,
        "--param",
        "speed=10m/s,30m/s",
        "--metric",
        "ride",
        "--road",
        "C",
        "--speed",
        "20m/s",
    ]);
    assert!(
        e.contains("--speed 20m/s") && e.contains("param is `speed`"),
        "{e}"
    );
}

#[test]
fn a_study_shows_ride_next_to_the_frf_metrics_in_csv_and_table() {
    let out = qcar(&[
        "sweep",
        QUARTER,
        "--param",
        "cs=1kN*s/m,3kN*s/m",
        "--metric",
        "max,ride",
        "--road",
        "B",
        "--speed",
        "20m/s",
        "--format",
        "csv",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "index,value,max_hz,max_mag,max_db,rms_T");
    let direct =
        |cs: &str| ride_json(&[QUARTER, "--set", cs, "--road", "B", "--speed", "20m/s"])[0].1;
    let last = |l: &str| l.rsplit(',').next().unwrap().parse::<f64>().unwrap();
    for (line, cs) in [(lines[1], "cs=1kN*s/m"), (lines[2], "cs=3kN*s/m")] {
        let (a, b) = (last(line), direct(cs));
        assert!(close(a, b, 1e-12), "{cs}: {a} vs {b}");
    }
    let out = qcar(&[
        "sweep",
        QUARTER,
        "--param",
        "cs=1kN*s/m,3kN*s/m",
        "--metric",
        "ride",
        "--road",
        "B",
        "--speed",
        "20m/s",
    ]);
    let table = stdout(&out);
    assert!(table.contains("rms T [m]"), "{table}");
    assert!(table.contains("ride: RMS on ISO 8608 class B"), "{table}");
    // Ride flags without the metric, several outputs with an FRF metric: refused.
    let e = usage(&["sweep", QUARTER, "--param", "cs=1kN*s/m", "--road", "B"]);
    assert!(e.contains("--road goes with --metric ride"), "{e}");
    let e = usage(&[
        "sweep",
        HALF,
        "--param",
        "kf=15kN/m",
        "--metric",
        "max,ride",
        "--road",
        "B",
        "--speed",
        "20m/s",
        "--output",
        "heave_acc",
        "--output",
        "pitch_acc",
    ]);
    assert!(e.contains("take one output"), "{e}");
    let e = usage(&[
        "sweep",
        QUARTER,
        "--param",
        "cs=1kN*s/m",
        "--metric",
        "ride",
        "--road",
        "B",
        "--speed",
        "10m/s,20m/s",
    ]);
    assert!(
        e.contains("--speed 10m/s,20m/s") && e.contains("one speed"),
        "{e}"
    );
    let e = usage(&[
        "sweep",
        QUARTER,
        "--param",
        "cs=1kN*s/m",
        "--metric",
        "ride",
        "--road",
        "B",
    ]);
    assert!(e.contains("needs --speed"), "{e}");
}

#[test]
fn a_study_without_ride_of_a_model_with_a_speed_param_still_works() {
    let doc = json_of(&[
        "sweep",
        HALF,
        "--param",
        "speed=10m/s,20m/s",
        "--output",
        "heave_acc",
        "--metric",
        "max",
        "--format",
        "json",
    ]);
    let rows = doc["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[1]["value"].as_f64(), Some(20.0));
    assert!(rows[0]["max"]["magnitude"].as_f64().unwrap() > 0.0);
    assert!(rows[0].get("ride").is_none());
}

#[test]
fn compare_reports_the_ride_of_both_models() {
    let doc = json_of(&[
        "compare",
        HALF,
        HALF,
        "--set-a",
        "cf=1.2kN*s/m",
        "--output",
        "heave_acc",
        "--road",
        "B",
        "--speed",
        "15m/s",
        "--weight",
        "heave_acc=wk",
        "--format",
        "json",
    ]);
    let ride = &doc["ride"];
    assert_eq!(ride["speed_m_s"].as_f64(), Some(15.0));
    let outputs = ride["outputs"].as_array().unwrap();
    assert_eq!(outputs.len(), 6);
    let a = json_of(&[
        "ride",
        HALF,
        "--set",
        "cf=1.2kN*s/m",
        "--road",
        "B",
        "--speed",
        "15m/s",
        "--weight",
        "heave_acc=wk",
        "--format",
        "json",
    ]);
    let b = json_of(&[
        "ride",
        HALF,
        "--road",
        "B",
        "--speed",
        "15m/s",
        "--weight",
        "heave_acc=wk",
        "--format",
        "json",
    ]);
    let (a, b) = (rms_list(&a["outputs"]), rms_list(&b["outputs"]));
    for (k, o) in outputs.iter().enumerate() {
        assert_eq!(o["name"].as_str().unwrap(), a[k].0);
        let (ra, rb) = (o["rms_a"].as_f64().unwrap(), o["rms_b"].as_f64().unwrap());
        assert_eq!(ra, a[k].1, "{}", a[k].0);
        assert_eq!(rb, b[k].1, "{}", a[k].0);
        assert!(close(o["ratio"].as_f64().unwrap(), ra / rb, 1e-15));
    }
    assert_eq!(outputs[0]["weighting"], "Wk");
    // Softer damping: more suspension travel.
    assert!(outputs[2]["ratio"].as_f64().unwrap() > 1.0);
    let out = qcar(&[
        "compare",
        HALF,
        HALF,
        "--set-a",
        "cf=1.2kN*s/m",
        "--output",
        "heave_acc",
        "--road",
        "B",
        "--speed",
        "15m/s",
    ]);
    let table = stdout(&out);
    assert!(table.contains("ride RMS on ISO 8608 class B"), "{table}");
    assert!(table.contains("rms A") && table.contains("A/B"), "{table}");
    let e = usage(&[
        "compare",
        HALF,
        HALF,
        "--output",
        "heave_acc",
        "--speed",
        "15m/s",
    ]);
    assert!(e.contains("--speed goes with --road"), "{e}");
    let e = usage(&[
        "compare",
        HALF,
        HALF,
        "--output",
        "heave_acc",
        "--road",
        "B",
    ]);
    assert!(e.contains("needs --speed"), "{e}");
}

#[test]
fn the_table_notes_force_inputs_the_road_does_not_drive() {
    let dir = std::env::temp_dir().join(format!("qcar-ride-force-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("pushed.qcar");
    let text =
        model_text(QUARTER).replace("output T = body", "force push at body\noutput T = body");
    std::fs::write(&path, text).unwrap();
    let p = path.to_str().unwrap();
    let out = qcar(&["ride", p, "--road", "B", "--speed", "20m/s"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let table = stdout(&out);
    assert!(
        table.contains("(force input push is not driven by the road: zero here)"),
        "{table}"
    );
    // The force changes nothing: the RMS is the quarter car's.
    let with = ride_json(&[p, "--road", "B", "--speed", "20m/s"]);
    let without = ride_json(&[QUARTER, "--road", "B", "--speed", "20m/s"]);
    assert!(close(with[0].1, without[0].1, 1e-12));
    let plain = stdout(&qcar(&["ride", QUARTER, "--road", "B", "--speed", "20m/s"]));
    assert!(!plain.contains("force input"), "{plain}");
    std::fs::remove_dir_all(&dir).unwrap();
}
