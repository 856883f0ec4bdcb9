//! Quantities on the command line (issue 13): every value a flag takes is a quantity of the
//! language, with its units and dimension rules; an override the model refuses is a usage
//! error (exit 2) naming the flag and the value, before any analysis runs.

mod cli;

use cli::{qcar, stderr, stdout};

/// `ks = 22 kN/m`.
const FOUR: &str = "models/paper/quarter_car_4dof.qcar";
/// `mis = 0.5 kg`, `beta = 100` (a bare number).
const FIVE: &str = "models/paper/antiresonant_5dof.qcar";
const LEVER: &str = "models/paper/lever_isolator_sdof.qcar";

fn ok(args: &[&str]) -> String {
    let out = qcar(args);
    assert!(
        out.status.success(),
        "qcar {}: {}",
        args.join(" "),
        stderr(&out)
    );
    stdout(&out)
}

fn json(args: &[&str]) -> serde_json::Value {
    serde_json::from_str(&ok(args)).unwrap()
}

/// Exit 2, nothing on stdout, and the one-line error (without `error: `).
fn refused(args: &[&str]) -> String {
    let out = qcar(args);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "qcar {}: {err}", args.join(" "));
    assert_eq!(
        stdout(&out),
        "",
        "qcar {}: refused before any output",
        args.join(" ")
    );
    err.trim_end()
        .strip_prefix("error: ")
        .unwrap_or_else(|| panic!("qcar {}: not a usage error: {err}", args.join(" ")))
        .to_string()
}

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// The poles' natural frequencies [Hz] of `qcar poles ARGS`.
fn poles_hz(args: &[&str]) -> Vec<f64> {
    let mut all = vec!["poles"];
    all.extend_from_slice(args);
    all.extend(["--format", "json"]);
    let doc = json(&all);
    let mut hz: Vec<f64> = doc["poles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| f(&p["natural_frequency_hz"]))
        .collect();
    hz.sort_by(f64::total_cmp);
    hz
}

/// A copy of `FOUR` with its `ks` line rewritten, as a file of its own.
fn four_with_ks(tag: &str, ks: &str) -> String {
    let text = std::fs::read_to_string(cli::root().join(FOUR)).unwrap();
    let line = "param ks    = 22 kN/m";
    assert!(text.contains(line), "the model still declares {line}");
    // Beside a copy of the library it imports (`../lib/tires.qcar`).
    let dir = std::env::temp_dir().join(format!("qcar-cli-units-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("paper")).unwrap();
    std::fs::create_dir_all(dir.join("lib")).unwrap();
    std::fs::copy(
        cli::root().join("models/lib/tires.qcar"),
        dir.join("lib/tires.qcar"),
    )
    .unwrap();
    let path = dir.join(format!("paper/quarter_car_4dof_{tag}.qcar"));
    std::fs::write(&path, text.replace(line, &format!("param ks    = {ks}"))).unwrap();
    path.to_str().unwrap().to_string()
}

#[test]
fn set_with_a_unit_is_the_edited_file_and_zero_needs_none() {
    let edited = four_with_ks("30k", "30 kN/m");
    assert_eq!(
        poles_hz(&[FOUR, "--set", "ks=30kN/m"]),
        poles_hz(&[&edited])
    );
    assert_eq!(
        poles_hz(&[FOUR, "--set", "ks=30 kN/m"]),
        poles_hz(&[&edited])
    );
    // 0 is zero in every unit: the body rests on the tire alone (a pole at 0 Hz).
    let zero = four_with_ks("0", "0 N/m");
    let hz = poles_hz(&[FOUR, "--set", "ks=0"]);
    assert_eq!(hz, poles_hz(&[&zero]));
}

#[test]
fn a_bare_number_for_a_stiffness_is_refused_at_the_set() {
    // Today `--set ks=30` silently means 30 N/m (a 0.002 Hz pole, exit 0).
    let e = refused(&["poles", FOUR, "--set", "ks=30"]);
    assert!(e.starts_with("--set ks=30: "), "{e}");
    assert!(e.contains("N/m"), "names the dimension: {e}");
    assert!(
        ["30kN/m", "30 kN/m", "30N/m", "30 N/m"]
            .iter()
            .any(|x| e.contains(x)),
        "gives an example with a unit: {e}"
    );
}

#[test]
fn a_wrong_dimension_is_refused_at_the_flag_that_gave_it() {
    let e = refused(&["poles", FOUR, "--set", "ks=3kg"]);
    assert!(e.starts_with("--set ks=3kg: "), "{e}");
    assert!(e.contains("N/m") && e.contains("kg"), "{e}");
    let e = refused(&["frf", FOUR, "--set", "ks = 3 kg"]);
    assert!(e.starts_with("--set ks = 3 kg: "), "{e}");
    // compare: the flag of the side that gave it.
    let e = refused(&["compare", FOUR, FOUR, "--set-b", "ks=3kg"]);
    assert!(e.starts_with("--set-b ks=3kg: "), "{e}");
    let e = refused(&[
        "compare", FOUR, FOUR, "--set-a", "ms=2kg", "--set-a", "ks=2m",
    ]);
    assert!(e.starts_with("--set-a ks=2m: "), "{e}");
    // A study: the value of the list that is wrong, before any value is analysed.
    let e = refused(&[
        "sweep",
        FOUR,
        "--param",
        "ks=20kN/m,3kg",
        "--metric",
        "poles",
    ]);
    assert!(e.starts_with("--param ks=20kN/m,3kg (value 3kg): "), "{e}");
    // plot: every model's values are checked before the first curve is computed.
    let dir = std::env::temp_dir().join(format!("qcar-cli-units-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let svg = dir.join("refused.svg");
    let e = refused(&[
        "plot",
        LEVER,
        FOUR,
        "--param",
        "ks=20kN/m,3kg",
        "-o",
        svg.to_str().unwrap(),
    ]);
    assert!(e.starts_with("--param ks=20kN/m,3kg (value 3kg): "), "{e}");
    assert!(!svg.exists(), "no figure is written");
    // tune: the range the search would run over.
    let e = refused(&[
        "tune",
        FOUR,
        "--param",
        "ks",
        "--pole-at",
        "1Hz",
        "--range",
        "1kg..2kg",
    ]);
    assert!(e.starts_with("--range 1kg..2kg (value "), "{e}");
    // A range whose ends disagree is refused as it is read.
    let e = refused(&["sweep", FOUR, "--param", "ks=15kN/m..3kg:4"]);
    assert!(
        e.starts_with("--param ks=15kN/m..3kg:4: `15kN/m` is in N/m, but `3kg` is in kg"),
        "{e}"
    );
}

#[test]
fn unknown_names_and_bad_expressions_are_worded_at_their_flag() {
    let e = refused(&["poles", FOUR, "--set", "kss=3kN/m"]);
    assert!(e.starts_with("--set kss=3kN/m: "), "{e}");
    assert!(e.contains("did you mean `ks`?"), "{e}");
    let e = refused(&["poles", FOUR, "--set", "ks=3 +"]);
    assert!(e.starts_with("--set ks=3 +: "), "{e}");
    let e = refused(&["sweep", FOUR, "--param", "ks=1..2 Hzz:3"]);
    assert!(e.contains("unknown unit `Hzz`"), "{e}");
    let e = refused(&["compare", FOUR, FOUR, "--set-a", "kss=1"]);
    assert!(e.starts_with("--set-a kss=1: "), "{e}");
}

#[test]
fn the_library_names_no_flag_the_cli_names_one() {
    for (args, flag) in [
        (&["poles", FOUR, "--set", "ks=3kg"][..], "--set"),
        (&["poles", FOUR, "--set", "kss=3kN/m"][..], "--set"),
        (&["poles", FOUR, "--set", "ks=30"][..], "--set"),
        (&["compare", FOUR, FOUR, "--set-b", "ks=3kg"][..], "--set-b"),
    ] {
        let e = refused(args);
        assert!(e.starts_with(&format!("{flag} ")), "{e}");
        assert_eq!(e.matches("--set").count(), 1, "one flag, the CLI's: {e}");
    }
}

#[test]
fn a_unit_on_a_bare_number_param_is_refused_at_the_set() {
    // Today the error appears at a spring line of the file.
    let e = refused(&["poles", FIVE, "--set", "beta=3 kg"]);
    assert!(e.starts_with("--set beta=3 kg: "), "{e}");
    assert!(
        !e.contains("antiresonant_5dof.qcar:"),
        "not at the file: {e}"
    );
    let e = refused(&["sweep", FIVE, "--param", "beta=1kg..2kg:3"]);
    assert!(e.starts_with("--param beta=1kg..2kg:3 (value "), "{e}");
}

#[test]
fn a_study_range_takes_units_and_its_rows_are_the_set_runs() {
    let sweep = |spec: &str| {
        json(&[
            "sweep", FOUR, "--param", spec, "--metric", "poles", "--format", "json",
        ])
    };
    let doc = sweep("ks=15kN/m..30kN/m:4");
    assert_eq!(doc, sweep("ks=15..30kN/m:4"), "a unit on HI is both ends'");
    let rows = doc["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 4);
    for (k, row) in rows.iter().enumerate() {
        let ks = f(&row["value"]);
        let expect = 15e3 + 5e3 * k as f64;
        assert!((ks / expect - 1.0).abs() < 1e-15, "row {k}: {ks}");
        let mut hz: Vec<f64> = row["poles"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| f(&p["natural_frequency_hz"]))
            .collect();
        hz.sort_by(f64::total_cmp);
        // The same SI value through --set (written back exactly) gives the same model.
        let set = format!("ks={ks:e} N/m");
        assert_eq!(hz, poles_hz(&[FOUR, "--set", &set]), "row {k}");
        let shown = format!("ks={}kN/m", 15 + 5 * k);
        assert_eq!(hz, poles_hz(&[FOUR, "--set", &shown]), "row {k}");
    }
    // The table shows each value in the unit the range was written in.
    let table = ok(&[
        "sweep",
        FOUR,
        "--param",
        "ks=15kN/m..30kN/m:4",
        "--metric",
        "poles",
    ]);
    for ks in ["15 kN/m", "20 kN/m", "25 kN/m", "30 kN/m"] {
        assert!(table.lines().any(|l| l.starts_with(ks)), "{ks}: {table}");
    }
    // Lists take units too, and a log range.
    let doc = json(&[
        "sweep",
        FOUR,
        "--param",
        "ks=15kN/m,20 kN/m",
        "--metric",
        "poles",
        "--format",
        "json",
    ]);
    let values: Vec<f64> = doc["rows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| f(&r["value"]))
        .collect();
    assert_eq!(values, [15e3, 20e3]);
    let doc = sweep("ks=10kN/m..1000kN/m:3:log");
    let values: Vec<f64> = doc["rows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| f(&r["value"]))
        .collect();
    assert!(
        (values[1] / 1e5 - 1.0).abs() < 1e-12 && values[2] == 1e6,
        "{values:?}"
    );
}

#[test]
fn tune_searches_a_range_with_units() {
    // The zero of T/road sqrt(k0 (1 + beta) / (mis alpha (alpha - 1))) / 2pi at fig8, from
    // Eq. (11): put it at 122.2 Hz by the isolator mass.
    let tune = |range: &str| {
        json(&[
            "tune",
            &format!("{FIVE}@fig8"),
            "--param",
            "mis",
            "--zero-at",
            "122.2Hz",
            "--range",
            range,
            "--format",
            "json",
        ])
    };
    let doc = tune("0.1kg..2kg");
    let w = std::f64::consts::TAU * 122.2;
    let exact = 101.0 * 22e3 / (3.3 * 2.3 * w * w);
    assert!((f(&doc["value"]) / exact - 1.0).abs() < 1e-9, "{doc}");
    assert!((f(&doc["zero_hz"]) / 122.2 - 1.0).abs() < 1e-9, "{doc}");
    let same = tune("100g..2kg");
    assert!((f(&same["value"]) / exact - 1.0).abs() < 1e-9, "{same}");
    let same = tune("0.1..2kg");
    assert!((f(&same["value"]) / exact - 1.0).abs() < 1e-9, "{same}");
}

#[test]
fn plot_labels_show_a_ranges_values_with_their_unit() {
    let dir = std::env::temp_dir().join(format!("qcar-cli-units-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let svg = dir.join("ks.svg");
    ok(&[
        "plot",
        FOUR,
        "--param",
        "ks=15kN/m..30kN/m:2",
        "-o",
        svg.to_str().unwrap(),
    ]);
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(
        text.contains("ks=15 kN/m") && text.contains("ks=30 kN/m"),
        "{text}"
    );
}

#[test]
fn rad_per_second_on_the_command_line_is_angular() {
    let frf =
        |from: &str, to: &str| ok(&["frf", LEVER, "--from", from, "--to", to, "--points", "3"]);
    // Today `--from 6.283rad/s` is 6.283 Hz.
    assert_eq!(frf("6.283185307179586rad/s", "2Hz"), frf("1", "2"));
    assert_eq!(frf("500mHz", "2"), frf("0.5", "2"));
    assert_eq!(frf("0.5", "12.566370614359172 rad/s"), frf("0.5", "2"));
    // A band: 0..125.66 rad/s is 0..20 Hz.
    let band = |b: &str| {
        ok(&[
            "sweep",
            LEVER,
            "--param",
            "alpha=5,10",
            "--metric",
            "max",
            "--band",
            b,
        ])
    };
    assert_eq!(band("0..125.66370614359172rad/s"), band("0..20Hz"));
}

#[test]
fn every_band_form_of_today_still_works() {
    // (The single frequencies' forms: tests/studies.rs, frequencies_take_units_or_bare_hz.)
    let band = |b: &str| {
        ok(&[
            "sweep",
            LEVER,
            "--param",
            "alpha=5,10",
            "--metric",
            "max",
            "--band",
            b,
        ])
    };
    assert_eq!(band("100..250Hz"), band("100Hz..250Hz"));
    assert_eq!(band("100..250Hz"), band("0.1..0.25kHz"));
    assert_eq!(band("100..250Hz"), band("100..250"));
    let out = qcar(&["frf", LEVER, "--from", "150kg"]);
    assert_eq!(out.status.code(), Some(2));
    let e = stderr(&out);
    assert!(e.contains("`150kg`") && e.contains("frequency"), "{e}");
}

#[test]
fn a_component_param_takes_units_in_a_study_and_its_errors_name_the_flag() {
    const CHAIN: &str = "models/tire/quarter_car_chain_tire.qcar";
    let doc = json(&[
        "sweep",
        CHAIN,
        "--param",
        "tire.k_total=100kN/m..200kN/m:2",
        "--metric",
        "poles",
        "--format",
        "json",
    ]);
    let rows = doc["rows"].as_array().unwrap();
    for (row, ktr) in rows.iter().zip(["100kN/m", "200kN/m"]) {
        let mut hz: Vec<f64> = row["poles"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| f(&p["natural_frequency_hz"]))
            .collect();
        hz.sort_by(f64::total_cmp);
        let set = format!("tire.k_total={ktr}");
        assert_eq!(hz, poles_hz(&[CHAIN, "--set", &set]), "{ktr}");
    }
    let values: Vec<f64> = rows.iter().map(|r| f(&r["value"])).collect();
    assert_eq!(values, [1e5, 2e5]);
    let e = refused(&["sweep", CHAIN, "--param", "tire.kk=1,2"]);
    assert!(e.starts_with("--param tire.kk=1,2 (value 1): "), "{e}");
    let e = refused(&["poles", CHAIN, "--set", "N=4", "--set", "tire.nn=3"]);
    assert!(e.starts_with("--set tire.nn=3: "), "{e}");
}

#[test]
fn a_param_in_rad_per_second_is_listed_in_rad_per_second_and_sweeps_at_its_hz() {
    // 62.83 rad/s is 10 Hz: listed as Hz it would read 2 pi times too high.
    let dir = std::env::temp_dir().join(format!("qcar-rad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("w.qcar");
    std::fs::write(
        &path,
        "param w = 62.83 rad/s\nparam th = 10 deg\ninput road\nmass body = 1 kg\n\
         spring s (road, body) k = 1 kN/m * th\noutput x = body\nsweep 1 Hz .. w, 3 points, log\n",
    )
    .unwrap();
    let listing = ok(&["check", path.to_str().unwrap()]);
    let row = |name: &str| {
        listing
            .lines()
            .find(|l| l.trim_start().starts_with(&format!("{name} ")))
            .unwrap_or_else(|| panic!("no row {name}: {listing}"))
            .split_whitespace()
            .skip(1)
            .collect::<Vec<_>>()
            .join(" ")
    };
    assert_eq!(row("w"), "62.83 rad/s");
    assert_eq!(row("th"), "0.174533 rad");
    let sweep = listing.lines().find(|l| l.starts_with("sweep:")).unwrap();
    let to_hz: f64 = sweep
        .split(".. ")
        .nth(1)
        .unwrap()
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        (to_hz - 62.83 / std::f64::consts::TAU).abs() < 1e-12,
        "{sweep}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
