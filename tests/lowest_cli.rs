//! `qcar modes --lowest K`, `qcar poles --lowest K` and `analyze` above the dense limit,
//! through the built binary.

mod cli;

use cli::{qcar, stderr, stdout};

const CHAIN: &str = "models/tire/quarter_car_chain_tire.qcar";

fn json(args: &[&str]) -> serde_json::Value {
    let out = qcar(args);
    assert!(out.status.success(), "{}", stderr(&out));
    serde_json::from_str(&stdout(&out)).unwrap()
}

fn list(doc: &serde_json::Value, key: &str, field: &str) -> Vec<f64> {
    doc[key]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m[field].as_f64().unwrap())
        .collect()
}

#[test]
fn lowest_modes_and_poles_are_the_first_dense_ones() {
    let base = [CHAIN, "--set", "N=60", "--format", "json"];
    let dense = json(&[&["modes"], &base[..]].concat());
    let sparse = json(&[&["modes"], &base[..], &["--lowest", "6"]].concat());
    assert_eq!(sparse["lowest"], 6);
    let (d, s) = (
        list(&dense, "modes", "frequency_hz"),
        list(&sparse, "modes", "frequency_hz"),
    );
    assert_eq!(s.len(), 6);
    for (a, b) in s.iter().zip(&d) {
        assert!((a - b).abs() <= 1e-9 * b, "{a} vs {b}");
    }
    let dense = json(&[&["poles"], &base[..]].concat());
    let sparse = json(&[&["poles"], &base[..], &["--lowest", "6"]].concat());
    for key in ["re", "im"] {
        let (d, s) = (list(&dense, "poles", key), list(&sparse, "poles", key));
        assert_eq!(s.len(), 6);
        let scale = list(&dense, "poles", "natural_frequency_hz");
        for ((a, b), f) in s.iter().zip(&d).zip(&scale) {
            assert!(
                (a - b).abs() <= 1e-9 * f * std::f64::consts::TAU,
                "{key}: {a} vs {b}"
            );
        }
    }
}

#[test]
fn lowest_zero_is_a_usage_error() {
    let out = qcar(&["modes", CHAIN, "--lowest", "0"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("--lowest"), "{}", stderr(&out));
}

#[test]
fn analyze_above_the_dense_limit_reports_the_lowest_and_says_so() {
    // 1,201 free coordinates: above the dense limit of 1,000.
    let out = qcar(&["analyze", CHAIN, "--set", "N=1200"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    assert_eq!(text.matches("above the dense limit").count(), 2, "{text}");
    let poles = text.split("poles (one of each pair").nth(1).unwrap();
    let (poles, modes) = poles.split_once("undamped modes").unwrap();
    let modes = modes.split("T / road").next().unwrap();
    // Body bounce first: 1.063 Hz damped at zeta 0.30 (as at any N), 1.0439 Hz undamped.
    assert!(
        poles.contains("1.063 ") && poles.contains("0.3002"),
        "{poles}"
    );
    assert!(modes.contains("1.0439"), "{modes}");
    assert!(!poles.contains("not computed") && !modes.contains("not computed"));
    // Ten rows each: lines that start with a frequency.
    for section in [poles, modes] {
        let rows = section
            .lines()
            .filter(|l| l.trim_start().starts_with(|c: char| c.is_ascii_digit()))
            .filter(|l| !l.contains("free coordinates"))
            .count();
        assert_eq!(rows, 10, "{section}");
    }
}
