//! End-to-end: the design-study commands (`peaks`, `compare`, `tune`, `sweep`, `plot`),
//! frequencies with units and `MODEL@CASE` references, through the built binary.

mod cli;
mod common;

use cli::qcar;
use common::paper::{five_dof_reference, golden_extrema};

fn ok(args: &[&str]) -> String {
    let out = qcar(args);
    assert!(
        out.status.success(),
        "qcar {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn json(args: &[&str]) -> serde_json::Value {
    serde_json::from_str(&ok(args)).unwrap()
}

/// Exit code 2 and a one-line message containing `needle`.
fn usage_error(args: &[&str], needle: &str) {
    let out = qcar(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "qcar {}: {err}", args.join(" "));
    assert!(err.contains(needle), "qcar {}: {err}", args.join(" "));
}

const LEVER: &str = "models/paper/lever_isolator_sdof.qcar";
const PLAIN: &str = "models/paper/sdof.qcar";
const FIVE: &str = "models/paper/antiresonant_5dof.qcar";
const FOUR: &str = "models/paper/quarter_car_4dof.qcar";

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("{v} is not a number"))
}

#[test]
fn compare_json_has_the_bands_of_the_paper() {
    let doc = json(&["compare", LEVER, PLAIN, "--factor", "2", "--format", "json"]);
    assert_eq!(doc["factor"], 2.0);
    let better = doc["better"].as_array().unwrap();
    assert_eq!(better.len(), 1);
    assert!((f(&better[0][0]) - 0.96899).abs() < 1e-4, "{better:?}");
    assert!((f(&better[0][1]) - 4.35886).abs() < 1e-4, "{better:?}");
    let twice = doc["factor_bands"].as_array().unwrap();
    assert_eq!(twice.len(), 2);
    assert!((f(&twice[1][0]) - 1.9255).abs() < 1e-3 && (f(&twice[1][1]) - 3.7379).abs() < 1e-3);
    assert!(f(&doc["min_ratio"]["ratio"]) < 1e-6);
    insta::assert_snapshot!("compare_lever_plain", ok(&["compare", LEVER, PLAIN]));
}

#[test]
fn model_at_case_works_wherever_a_model_is_taken() {
    let by_ref = ok(&["analyze", &format!("{FIVE}@fig9")]);
    let by_flag = ok(&["analyze", FIVE, "--case", "fig9"]);
    assert_eq!(by_ref, by_flag);
    assert!(by_ref.contains("case fig9"));
    let a = json(&["compare", &format!("{FIVE}@fig8"), FOUR, "--format", "json"]);
    assert_eq!(a["a"], "antiresonant_5dof@fig8");
    usage_error(
        &["poles", &format!("{FIVE}@fig8"), "--case", "fig9"],
        "names case `fig8` but --case says `fig9`",
    );
    usage_error(&["check", &format!("{FIVE}@fig99")], "fig99");
}

#[test]
fn frequencies_take_units_or_bare_hz() {
    let bare = ok(&[
        "frf", LEVER, "--from", "150", "--to", "200", "--points", "3",
    ]);
    for (from, to) in [
        ("150Hz", "200 Hz"),
        ("0.15kHz", "0.2kHz"),
        ("9000rpm", "200hz"),
    ] {
        let with_units = ok(&["frf", LEVER, "--from", from, "--to", to, "--points", "3"]);
        assert_eq!(bare, with_units, "{from} .. {to}");
    }
    let out = qcar(&["frf", LEVER, "--from", "150N"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown frequency unit `N`"));
}

#[test]
fn peaks_json_per_response() {
    let doc = json(&["peaks", &format!("{FIVE}@fig8"), "--format", "json"]);
    assert_eq!(doc["output"], "T");
    let notches = doc["notches"].as_array().unwrap();
    // The isolator's zero sqrt(kis / (mis a (a - 1))) is the deepest notch.
    let kis = 101.0 * 22e3;
    let wz_hz = (kis / (0.5 * 3.3 * 2.3f64)).sqrt() / std::f64::consts::TAU;
    let deepest = notches
        .iter()
        .min_by(|a, b| f(&a["magnitude"]).total_cmp(&f(&b["magnitude"])))
        .unwrap();
    assert!(
        (f(&deepest["frequency_hz"]) / wz_hz - 1.0).abs() < 1e-6,
        "{deepest}"
    );
    for key in ["frequency_hz", "magnitude", "db"] {
        assert!(doc["peaks"][0][key].is_number(), "{key}");
    }
    assert_eq!(doc["responses"].as_array().unwrap().len(), 1);
    insta::assert_snapshot!("peaks_5dof_fig8", ok(&["peaks", &format!("{FIVE}@fig8")]));
}

#[test]
fn tune_json_puts_the_zero_where_asked() {
    for target in ["122.2", "0.1222kHz"] {
        let doc = json(&[
            "tune",
            &format!("{FIVE}@fig8"),
            "--param",
            "alpha",
            "--zero-at",
            target,
            "--format",
            "json",
        ]);
        assert_eq!(doc["param"], "alpha");
        assert!((f(&doc["zero_hz"]) / 122.2 - 1.0).abs() < 1e-9, "{doc}");
        let q = 101.0 * 22e3 / (0.5 * (std::f64::consts::TAU * 122.2f64).powi(2));
        let exact = 0.5 * (1.0 + (1.0 + 4.0 * q).sqrt());
        assert!((f(&doc["value"]) / exact - 1.0).abs() < 1e-6, "{doc}");
        assert!(
            doc["after"]["notches"]
                .as_array()
                .unwrap()
                .iter()
                .any(|n| { (f(&n["frequency_hz"]) / 122.2 - 1.0).abs() < 1e-6 })
        );
    }
    let doc = json(&[
        "tune",
        LEVER,
        "--param",
        "alpha",
        "--pole-at",
        "0.9Hz",
        "--range",
        "1..30",
        "--format",
        "json",
    ]);
    assert!((f(&doc["pole_hz"]) - 0.9).abs() < 1e-9);
    usage_error(
        &["tune", LEVER, "--param", "alpah", "--zero-at", "3"],
        "did you mean `alpha`?",
    );
    let out = qcar(&[
        "tune",
        LEVER,
        "--param",
        "alpha",
        "--pole-at",
        "5",
        "--range",
        "2..30",
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no value"));
}

#[test]
fn sweep_rows_follow_the_closed_form_and_shards_add_up() {
    fn args<'a>(extra: &[&'a str]) -> Vec<&'a str> {
        let mut a = vec![
            "sweep",
            "models/paper/antiresonant_5dof.qcar@fig8",
            "--param",
            "mis=0.1..1:7:log",
            "--metric",
            "zeros,notches,low-peak",
            "--format",
            "json",
        ];
        a.extend_from_slice(extra);
        a
    }
    let full = json(&args(&[]));
    assert_eq!(full["param"], "mis");
    let rows = full["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 7);
    for row in rows {
        let mis = f(&row["value"]);
        let wz_hz = (101.0 * 22e3 / (mis * 3.3 * 2.3)).sqrt() / std::f64::consts::TAU;
        let zeros: Vec<f64> = row["zeros_hz"].as_array().unwrap().iter().map(f).collect();
        assert!(
            zeros.iter().any(|z| (z / wz_hz - 1.0).abs() < 1e-7),
            "{mis}: {zeros:?}"
        );
        assert!(row.get("poles").is_none(), "only the metrics asked for");
    }
    let mut joined = Vec::new();
    for k in 1..=3 {
        let shard = json(&args(&["--shard", &format!("{k}/3")]));
        joined.extend(shard["rows"].as_array().unwrap().iter().cloned());
    }
    assert_eq!(&joined, rows);
    // A list of values with units, as CSV without a header (for appending shards).
    let csv = ok(&[
        "sweep",
        FIVE,
        "--case",
        "fig8",
        "--param",
        "mis=50g,0.5kg",
        "--metric",
        "zeros",
        "--format",
        "csv",
        "--no-header",
    ]);
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 2, "{csv}");
    assert!(lines[1].starts_with("1,5e-1,121.78"), "{csv}");
    usage_error(
        &["sweep", FIVE, "--param", "mis=1..2:3", "--shard", "4/3"],
        "--shard 4/3",
    );
    usage_error(&["sweep", FIVE, "--param", "mis"], "expected NAME=V1,V2");
}

/// Reads a PNG: (width, height, RGB pixels).
fn read_png(path: &std::path::Path) -> (u32, u32, Vec<[u8; 3]>) {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let pixels = buf[..info.buffer_size()]
        .chunks(channels)
        .map(|p| [p[0], p[1], p[2]])
        .collect();
    (info.width, info.height, pixels)
}

#[test]
fn plot_writes_readable_svg_and_png() {
    let dir = std::env::temp_dir().join(format!("qcar-plot-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let svg = dir.join("fig8.svg");
    let png = dir.join("fig8.png");
    for path in [&svg, &png] {
        ok(&[
            "plot",
            FOUR,
            &format!("{FIVE}@fig8"),
            "-o",
            path.to_str().unwrap(),
            "--from",
            "50",
            "--to",
            "400Hz",
        ]);
    }
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg"), "{}", &text[..80]);
    for label in [
        "quarter_car_4dof",
        "antiresonant_5dof@fig8",
        "frequency [Hz]",
        "|T / road| [dB]",
    ] {
        assert!(text.contains(label), "the SVG lacks `{label}`");
    }
    // Two curves of hundreds of points each.
    let points: usize = text
        .split("points=\"")
        .skip(1)
        .map(|s| s.split('"').next().unwrap().split_whitespace().count())
        .sum();
    assert!(points > 1000, "{points} points");

    let (w, h, pixels) = read_png(&png);
    assert_eq!((w, h), (900, 600));
    let inked = pixels.iter().filter(|p| **p != [255, 255, 255]).count();
    let share = inked as f64 / pixels.len() as f64;
    assert!((0.02..0.6).contains(&share), "{share}");
    // The black curve, the red one, and text (anti-aliased grey).
    assert!(pixels.iter().filter(|p| **p == [0, 0, 0]).count() > 500);
    assert!(
        pixels
            .iter()
            .filter(|p| p[0] > 180 && p[1] < 80 && p[2] < 80)
            .count()
            > 300
    );

    for kind in ["bode", "polezero"] {
        let out = dir.join(format!("{kind}.svg"));
        ok(&[
            "plot",
            LEVER,
            PLAIN,
            "--kind",
            kind,
            "-o",
            out.to_str().unwrap(),
        ]);
        assert!(
            std::fs::read_to_string(&out)
                .unwrap()
                .contains("lever_isolator_sdof")
        );
    }
    let from_analyze = dir.join("analyze.png");
    let out = qcar(&["analyze", LEVER, "--plot", from_analyze.to_str().unwrap()]);
    assert!(out.status.success());
    assert_eq!(read_png(&from_analyze).0, 900);
    usage_error(&["plot", LEVER, "-o", "x.pdf"], "must end in .svg or .png");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The study beyond the paper (docs/tutorial.md): the softest isolator stage (smallest
/// beta) whose ride peak stays at a limit. `tune --peak-at` against golden-section search
/// on the hand-written Eq. (11).
#[test]
fn tune_peak_at_finds_the_softest_isolator_for_a_ride_limit() {
    let doc = json(&[
        "tune",
        &format!("{FIVE}@fig11"),
        "--param",
        "beta",
        "--peak-at",
        "6.77dB",
        "--band",
        "0..20Hz",
        "--format",
        "json",
    ]);
    let beta = f(&doc["value"]);
    assert!((f(&doc["peak_db"]) - 6.77).abs() < 1e-6, "{doc}");
    // The largest |T| below 20 Hz, from the reference.
    let band_peak_db = |beta: f64, lo: f64, hi: f64| {
        let t = |f: f64| five_dof_reference(2.3, 0.05, beta, f).norm();
        golden_extrema(t, lo, hi, 1500)
            .iter()
            .filter(|e| e.2)
            .map(|e| e.1)
            .chain([t(lo), t(hi)])
            .fold(0.0, f64::max)
            .log10()
            * 20.0
    };
    let ride = band_peak_db(beta, 0.1, 20.0);
    assert!(
        (ride - 6.77).abs() < 1e-6,
        "beta {beta}: ride peak {ride} dB"
    );
    // The trade-off: a softer stage isolates the tire band better and rides worse.
    let tire = |b: f64| band_peak_db(b, 100.0, 250.0);
    assert!(tire(4.0) < tire(beta) && tire(beta) < tire(100.0));
    assert!(band_peak_db(4.0, 0.1, 20.0) > 6.77 && band_peak_db(100.0, 0.1, 20.0) < 6.77);
}

#[test]
fn study_tables_read_like_a_report() {
    insta::assert_snapshot!(
        "tune_alpha_fig8",
        ok(&[
            "tune",
            &format!("{FIVE}@fig8"),
            "--param",
            "alpha",
            "--zero-at",
            "122.1Hz"
        ])
    );
    insta::assert_snapshot!(
        "sweep_beta_fig11",
        ok(&[
            "sweep",
            &format!("{FIVE}@fig11"),
            "--param",
            "beta=2..200:5:log",
            "--band",
            "100..250Hz",
        ])
    );
}
