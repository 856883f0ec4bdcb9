//! `qcar snapshot`: writing snapshots, passing on rounding-level changes, failing with the
//! moved values named on real ones; and `qcar completions` / `qcar man`.

mod cli;

use cli::{qcar, stderr, stdout};
use serde_json::Value;

const PAPER: &str = "models/paper/antiresonant_5dof.qcar";
const QUARTER: &str = "models/paper/quarter_car_2dof.qcar";

fn temp_dir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("qcar-snapshot-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn a_snapshot_passes_until_the_model_moves() {
    let dir = temp_dir("moves");
    let d = dir.to_str().unwrap();
    let fig8 = format!("{PAPER}@fig8");
    let out = qcar(&["snapshot", &fig8, QUARTER, "--dir", d, "--update"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let saved_path = dir.join("antiresonant_5dof@fig8.json");
    let saved: Value =
        serde_json::from_str(&std::fs::read_to_string(&saved_path).unwrap()).unwrap();
    assert!(dir.join("quarter_car_2dof.json").exists());
    // The snapshot holds the analyses the single commands give.
    let poles: Value =
        serde_json::from_str(&stdout(&qcar(&["poles", &fig8, "--format", "json"]))).unwrap();
    let snap_poles = saved["poles"].as_array().unwrap();
    assert_eq!(snap_poles.len(), poles["poles"].as_array().unwrap().len());
    for (s, p) in snap_poles.iter().zip(poles["poles"].as_array().unwrap()) {
        assert_eq!(s["re"], p["re"]);
        assert_eq!(s["im"], p["im"]);
    }
    assert_eq!(saved["case"], "fig8");
    assert_eq!(saved["channels"][0]["channel"], "T / road");
    assert!(
        !saved["channels"][0]["notches"]
            .as_array()
            .unwrap()
            .is_empty()
    );

    // Unchanged: ok, exit 0.
    let out = qcar(&["snapshot", &fig8, QUARTER, "--dir", d]);
    assert!(out.status.success(), "{}{}", stdout(&out), stderr(&out));
    assert_eq!(stdout(&out).matches("ok ").count(), 2, "{}", stdout(&out));

    // A change of a param at 1e-13 relative moves the results by rounding only: it passes
    // at the default 1e-9, and is seen at 1e-17.
    let check: Value =
        serde_json::from_str(&stdout(&qcar(&["check", &fig8, "--format", "json"]))).unwrap();
    let ks = check["params"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "k0")
        .map(|p| p["value"].as_f64().unwrap())
        .expect("the paper model has k0");
    let nudged = format!("k0={:.17e}N/m", ks * (1.0 + 1e-13));
    let out = qcar(&["snapshot", &fig8, "--dir", d]);
    assert!(out.status.success());
    let loose = qcar(&["snapshot", &fig8, "--dir", d, "--set", &nudged]);
    // The snapshot's `set` records the override: that is reported as a change.
    assert_eq!(loose.status.code(), Some(1));
    assert!(stdout(&loose).contains("set: "), "{}", stdout(&loose));
    assert!(!stdout(&loose).contains("pole "), "{}", stdout(&loose));
    let strict = qcar(&[
        "snapshot", &fig8, "--dir", d, "--set", &nudged, "--rtol", "1e-17",
    ]);
    assert_eq!(strict.status.code(), Some(1));
    assert!(stdout(&strict).contains("pole "), "{}", stdout(&strict));

    // A real change: every moved pole named, from what to what.
    let out = qcar(&["snapshot", &fig8, "--dir", d, "--set", "beta=50"]);
    assert_eq!(out.status.code(), Some(1), "{}", stdout(&out));
    let text = stdout(&out);
    assert!(text.contains("MOVED   antiresonant_5dof@fig8"), "{text}");
    assert!(text.contains("now, was"), "{text}");
    assert!(
        stderr(&out).contains("moved beyond --rtol"),
        "{}",
        stderr(&out)
    );

    // An edited snapshot: the edited value is reported with the current one.
    let mut edited = saved.clone();
    let im = edited["poles"][2]["im"].as_f64().unwrap();
    edited["poles"][2]["im"] = (im * 1.01).into();
    std::fs::write(&saved_path, serde_json::to_string_pretty(&edited).unwrap()).unwrap();
    let out = qcar(&["snapshot", &fig8, "--dir", d]);
    assert_eq!(out.status.code(), Some(1));
    let text = stdout(&out);
    let line = text
        .lines()
        .find(|l| l.contains("pole 3:"))
        .unwrap_or_else(|| panic!("{text}"));
    assert!(line.contains(&format!("{:.10e}", im * 1.01)), "{line}");
    assert!(
        !text.contains("pole 1:") && !text.contains("pole 2:"),
        "{text}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_missing_snapshot_is_a_usage_error_with_the_way_to_write_it() {
    let dir = temp_dir("missing");
    let out = qcar(&["snapshot", QUARTER, "--dir", dir.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("--update"), "{}", stderr(&out));
    let out = qcar(&[
        "snapshot",
        QUARTER,
        "--dir",
        dir.to_str().unwrap(),
        "--rtol",
        "-1",
    ]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn completions_for_every_shell_and_man_pages() {
    for shell in ["bash", "zsh", "fish", "powershell", "elvish"] {
        let out = qcar(&["completions", shell]);
        assert!(out.status.success(), "{shell}: {}", stderr(&out));
        let text = stdout(&out);
        for word in ["snapshot", "frf", "output-file"] {
            assert!(text.contains(word), "{shell} completions lack {word}");
        }
    }
    let out = qcar(&["completions", "tcsh"]);
    assert_eq!(out.status.code(), Some(2));

    let out = qcar(&["man"]);
    assert!(out.status.success());
    let page = stdout(&out);
    assert!(
        page.starts_with(".ie") || page.contains(".TH qcar"),
        "{}",
        &page[..200]
    );
    assert!(page.contains("snapshot"));
    let dir = temp_dir("man");
    let out = qcar(&["man", "--dir", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let frf = std::fs::read_to_string(dir.join("qcar-frf.1")).unwrap();
    assert!(frf.contains(".TH qcar-frf"), "{}", &frf[..200]);
    assert!(frf.contains("output\\-file"), "the page lists -o");
    assert!(dir.join("qcar.1").exists() && dir.join("qcar-snapshot.1").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}
