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
    assert_eq!(a["a"]["label"], "antiresonant_5dof@fig8");
    assert_eq!(a["a"]["case"], "fig8");
    assert_eq!(a["b"]["case"], serde_json::Value::Null);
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
        ("9000rpm", "200Hz"),
        ("1.5e2", "2e2Hz"),
    ] {
        let with_units = ok(&["frf", LEVER, "--from", from, "--to", to, "--points", "3"]);
        assert_eq!(bare, with_units, "{from} .. {to}");
    }
    let out = qcar(&["frf", LEVER, "--from", "150N"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("`150N`: a frequency must be in Hz"));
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
            "mis=0.1..1kg:7:log",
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
        &["sweep", FIVE, "--param", "mis=1..2kg:3", "--shard", "4/3"],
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

// ---------------------------------------------------------------------------------------
// The exact roots inside the band (issue 12): an undamped pole makes |A|/|B| unbounded, a
// notch on a grid sample is still a notch. Every expected value is a closed form.

use std::f64::consts::TAU;

/// Writes a model to a file of its own in the temp dir; the path as a string.
fn model_file(name: &str, text: &str) -> String {
    let dir = std::env::temp_dir().join(format!("qcar-studies-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}.qcar"));
    std::fs::write(&path, text).unwrap();
    path.to_str().unwrap().to_string()
}

/// A 1 kg mass on a 60 N/m spring over a moving base, with an undamped absorber (`ma`
/// on `ka = ma (2 pi fa)^2`) tuned to `fa` = 1 Hz; 2001 linear points on 0.5..1.5 Hz put
/// a sample exactly on 1 Hz, where T = 0 exactly.
const ABSORBER: &str = "model absorber \"undamped absorber tuned to 1 Hz\"
param ma = 0.1 kg
param fa = 1 Hz
let ka = ma * (2*pi*fa)^2
input base
mass main = 1 kg
mass abs = ma
spring k (base, main) k = 60 N/m
spring kabs (main, abs) k = ka
output T = main
sweep 0.5 Hz .. 1.5 Hz, 2001 points, lin
";

/// The absorber's two undamped natural frequencies (Hz): the roots in w^2 of
/// (K + ka - w^2 M)(ka - w^2 ma) = ka^2.
fn absorber_poles_hz(ma: f64, fa: f64) -> [f64; 2] {
    let (m, k) = (1.0, 60.0);
    let ka = ma * (TAU * fa).powi(2);
    // m ma w^4 - (m ka + ma (k + ka)) w^2 + k ka = 0
    let (a, b, c) = (m * ma, -(m * ka + ma * (k + ka)), k * ka);
    let d = (b * b - 4.0 * a * c).sqrt();
    [(-b - d) / (2.0 * a), (-b + d) / (2.0 * a)].map(|w2: f64| w2.sqrt() / TAU)
}

fn hz_of(list: &serde_json::Value) -> Vec<(f64, bool)> {
    list.as_array()
        .unwrap()
        .iter()
        .map(|e| (f(&e["frequency_hz"]), e["singular"] == true))
        .collect()
}

/// The lever isolator's undamped pole wp = w0 / sqrt(1 + mu alpha^2) and zero
/// wz = w0 / sqrt(mu alpha (alpha - 1)), with w0 = 1 Hz; the plain SDOF's pole is w0.
fn lever_pole_zero_hz() -> (f64, f64) {
    let (mu, alpha) = (0.001, 11.1f64);
    (
        1.0 / (1.0 + mu * alpha * alpha).sqrt(),
        1.0 / (mu * alpha * (alpha - 1.0)).sqrt(),
    )
}

#[test]
fn compare_is_unbounded_at_the_levers_undamped_pole() {
    let (wp, wz) = lever_pole_zero_hz();
    let doc = json(&["compare", LEVER, PLAIN, "--format", "json"]);
    // Not a finite ratio at the sweep's end: |A| is unbounded at the lever's resonance.
    let max = &doc["max_ratio"];
    assert_eq!(max["unbounded"], true, "{max}");
    assert!(max["ratio"].is_null(), "{max}");
    assert!((f(&max["frequency_hz"]) / wp - 1.0).abs() < 1e-9, "{max}");
    assert_eq!(max["cause"], "an undamped pole of A");
    // The ratio is 0 at the plain SDOF's pole and at the lever's zero.
    let singular: Vec<(f64, bool, String)> = doc["singular"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let cause = p["cause"].as_str().unwrap().to_string();
            (f(&p["frequency_hz"]), p["unbounded"] == true, cause)
        })
        .collect();
    let expected = [
        (wp, true, "an undamped pole of A"),
        (1.0, false, "an undamped pole of B"),
        (wz, false, "a zero of A"),
    ];
    assert_eq!(singular.len(), expected.len(), "{singular:?}");
    for ((f, unbounded, cause), (x, u, c)) in singular.iter().zip(expected) {
        assert!(
            (f / x - 1.0).abs() < 1e-9 && *unbounded == u && cause == c,
            "{singular:?}"
        );
    }
    let min = &doc["min_ratio"];
    assert_eq!(f(&min["ratio"]), 0.0, "{min}");
    assert!((f(&min["frequency_hz"]) - 1.0).abs() < 1e-9, "{min}");
    let table = ok(&["compare", LEVER, PLAIN]);
    assert!(
        table
            .contains("worst for A (max |A|/|B|): unbounded at 0.94356 Hz (an undamped pole of A)"),
        "{table}"
    );
    assert!(
        table.contains(
            "best for A (min |A|/|B|): 0 at 1 Hz (an undamped pole of B) and at 2.986605 Hz (a zero of A)"
        ),
        "{table}"
    );
}

#[test]
fn compare_never_calls_a_pole_a_zero() {
    // On 0.5..2 Hz the smallest ratio is at the plain SDOF's pole (1 Hz), not at a zero.
    let (wp, _) = lever_pole_zero_hz();
    let table = ok(&["compare", LEVER, PLAIN, "--from", "0.5", "--to", "2"]);
    assert!(!table.contains("a zero of A"), "{table}");
    assert!(
        table.contains("best for A (min |A|/|B|): 0 at 1 Hz (an undamped pole of B)\n"),
        "{table}"
    );
    assert!(
        table.contains("unbounded at 0.94356 Hz (an undamped pole of A)"),
        "{table}"
    );
    // The band edges around the plain pole are still where |T_lever| = c |T_plain|:
    // 0.96899 (c = 1), 0.97859 and 1.09680 (c = 1/2), as on the full sweep.
    let doc = json(&[
        "compare", LEVER, PLAIN, "--from", "0.5", "--to", "2", "--format", "json",
    ]);
    assert!(
        (f(&doc["better"][0][0]) - 0.968_990_6).abs() < 1e-6,
        "{doc}"
    );
    assert!(
        (f(&doc["factor_bands"][0][0]) - 0.978_589_7).abs() < 1e-6,
        "{doc}"
    );
    assert!(
        (f(&doc["factor_bands"][0][1]) - 1.096_796).abs() < 1e-6,
        "{doc}"
    );
    assert!((f(&doc["max_ratio"]["frequency_hz"]) / wp - 1.0).abs() < 1e-9);
}

#[test]
fn a_notch_on_a_grid_sample_is_still_a_notch() {
    let path = model_file("absorber", ABSORBER);
    let grid_has_1hz = (0..2001).any(|i| 0.5 + i as f64 / 2000.0 == 1.0);
    assert!(grid_has_1hz);
    let doc = json(&["peaks", &path, "--format", "json"]);
    let notches = hz_of(&doc["notches"]);
    // The absorber's zero sqrt(ka / ma) = 2 pi fa: T = 0 at 1 Hz.
    assert_eq!(notches.len(), 1, "{notches:?}");
    assert!(
        (notches[0].0 - 1.0).abs() < 1e-9 && notches[0].1,
        "{notches:?}"
    );
    assert_eq!(f(&doc["notches"][0]["magnitude"]), 0.0);
    let peaks = hz_of(&doc["peaks"]);
    let exact = absorber_poles_hz(0.1, 1.0);
    assert_eq!(peaks.len(), 2, "{peaks:?}");
    for ((f, singular), x) in peaks.iter().zip(exact) {
        assert!(
            (f / x - 1.0).abs() < 1e-9 && *singular,
            "{peaks:?} vs {exact:?}"
        );
    }
    let table = ok(&["peaks", &path]);
    assert!(table.contains("    1       ~0 (a zero)  -inf\n"), "{table}");
    // `analyze` finds it the same way.
    let report = ok(&["analyze", &path]);
    assert!(!report.contains("notches: none"), "{report}");
    assert!(
        report.contains("    1       ~0 (a zero)  -inf\n"),
        "{report}"
    );
}

#[test]
fn an_undamped_pole_on_a_grid_sample_is_an_unbounded_peak() {
    // The plain SDOF's pole sqrt(k/m) / 2pi = 1 Hz is a sample of 0.5..1.5 Hz, 2001
    // linear points, where the dynamic stiffness is singular.
    let args = [
        "peaks", PLAIN, "--from", "0.5", "--to", "1.5", "--points", "2001", "--lin",
    ];
    let mut json_args = args.to_vec();
    json_args.extend(["--format", "json"]);
    let doc = json(&json_args);
    let peaks = hz_of(&doc["peaks"]);
    assert_eq!(peaks.len(), 1, "{doc}");
    assert!((peaks[0].0 - 1.0).abs() < 1e-9 && peaks[0].1, "{doc}");
    assert!(
        doc["peaks"][0]["magnitude"].is_null(),
        "unbounded, not a number"
    );
    assert!(ok(&args).contains("    1       ~inf (undamped)  inf\n"));
}

#[test]
fn tune_sees_a_notch_on_a_grid_sample_and_an_unbounded_band_peak() {
    let path = model_file("absorber_tune", ABSORBER);
    // The zero sqrt(ka / ma) / 2pi = fa: put it on the 1.2 Hz sample.
    let doc = json(&[
        "tune",
        &path,
        "--param",
        "fa",
        "--zero-at",
        "1.2",
        "--format",
        "json",
    ]);
    assert!((f(&doc["value"]) / 1.2 - 1.0).abs() < 1e-9, "{doc}");
    for (key, fa) in [("before", 1.0), ("after", 1.2)] {
        let notches = hz_of(&doc[key]["notches"]);
        assert_eq!(notches.len(), 1, "{key}: {notches:?}");
        assert!(
            (notches[0].0 / fa - 1.0).abs() < 1e-9 && notches[0].1,
            "{key}"
        );
        let peaks = hz_of(&doc[key]["peaks"]);
        for ((f, singular), x) in peaks.iter().zip(absorber_poles_hz(0.1, fa)) {
            assert!((f / x - 1.0).abs() < 1e-9 && *singular, "{key}: {peaks:?}");
        }
    }
    // The plain SDOF's pole f0 stays inside 0.5..1.5 Hz for f0 in 0.8..1.2: the band's
    // peak is unbounded at every value, never a finite level such as 20 dB.
    let out = qcar(&[
        "tune",
        PLAIN,
        "--param",
        "f0",
        "--peak-at",
        "20dB",
        "--band",
        "0.5..1.5Hz",
        "--range",
        "0.8..1.2Hz",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("unbounded at every value tried"), "{err}");
    // From f0 = 1 Hz the band's peak is unbounded until the pole leaves the band; above
    // it, the largest |T| is at 1.5 Hz: 1 / |1 - (1.5 / f0)^2| = 10 at f0 = 1.5 / sqrt(0.9).
    let doc = json(&[
        "tune",
        PLAIN,
        "--param",
        "f0",
        "--peak-at",
        "20dB",
        "--band",
        "0.5..1.5Hz",
        "--format",
        "json",
    ]);
    assert!(
        (f(&doc["value"]) / (1.5 / 0.9f64.sqrt()) - 1.0).abs() < 1e-9,
        "{doc}"
    );
    assert_eq!(f(&doc["peak_hz"]), 1.5);
    // Before, the pole at 1 Hz is an unbounded peak.
    let before = hz_of(&doc["before"]["peaks"]);
    assert_eq!(before.len(), 1);
    assert!(
        (before[0].0 - 1.0).abs() < 1e-9 && before[0].1,
        "{before:?}"
    );
}

#[test]
fn sweep_band_max_is_unbounded_with_an_undamped_pole_inside() {
    // f0 = 1 Hz is inside 0.5..1.5 Hz, f0 = 2 Hz is not: there the largest |T| is at
    // 1.5 Hz, 1 / (1 - 0.5625).
    let doc = json(&[
        "sweep",
        PLAIN,
        "--param",
        "f0=1Hz,2Hz",
        "--metric",
        "max",
        "--band",
        "0.5..1.5Hz",
        "--format",
        "json",
    ]);
    let rows = doc["rows"].as_array().unwrap();
    assert_eq!(rows[0]["max"]["singular"], true, "{doc}");
    assert!(
        (f(&rows[0]["max"]["frequency_hz"]) - 1.0).abs() < 1e-9,
        "{doc}"
    );
    assert!(rows[0]["max"]["magnitude"].is_null(), "{doc}");
    assert_eq!(rows[1]["max"]["singular"], false, "{doc}");
    assert!(
        (f(&rows[1]["max"]["magnitude"]) * 0.4375 - 1.0).abs() < 1e-12,
        "{doc}"
    );
}

/// Where |T_lever(r)| = c |T_plain(r)|, with T_lever = (1 - r^2/wz^2) / (1 - r^2/wp^2) and
/// T_plain = 1 / (1 - r^2): the roots x = r^2 > 0 of (1 - x/xz)(1 - x) = +-c (1 - x/xp).
fn lever_crossings(c: f64) -> Vec<f64> {
    let (wp, wz) = lever_pole_zero_hz();
    let (xp, xz) = (wp * wp, wz * wz);
    let mut out = Vec::new();
    for sign in [1.0, -1.0] {
        // x^2/xz - x (1 + 1/xz) + 1 = sign c (1 - x/xp)
        let (a, b, c0) = (1.0 / xz, -(1.0 + 1.0 / xz) + sign * c / xp, 1.0 - sign * c);
        let d = b * b - 4.0 * a * c0;
        if d >= 0.0 {
            for x in [(-b - d.sqrt()) / (2.0 * a), (-b + d.sqrt()) / (2.0 * a)] {
                if x > 0.0 {
                    out.push(x.sqrt());
                }
            }
        }
    }
    out.sort_by(f64::total_cmp);
    out
}

#[test]
fn compare_splits_the_band_at_the_exact_roots() {
    // On 20 samples no sample sees |A| <= |B| / 2 around the plain pole (r = 1): the band
    // 0.979 .. 1.097 is found from the pole itself, where the ratio is 0.
    for points in ["20", "2000"] {
        let doc = json(&[
            "compare", LEVER, PLAIN, "--points", points, "--format", "json",
        ]);
        for (key, c) in [("better", 1.0), ("factor_bands", 0.5)] {
            let edges: Vec<f64> = doc[key]
                .as_array()
                .unwrap()
                .iter()
                .flat_map(|b| [f(&b[0]), f(&b[1])])
                .collect();
            let exact = lever_crossings(c);
            assert_eq!(
                edges.len(),
                exact.len(),
                "{points}, {key}: {edges:?} vs {exact:?}"
            );
            for (e, x) in edges.iter().zip(&exact) {
                assert!((e / x - 1.0).abs() < 1e-9, "{points}, {key}: {e} vs {x}");
            }
        }
    }
}
