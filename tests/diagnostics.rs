//! The diagnostics corpus: every file in `tests/data/err/` must fail `qcar check` with
//! exit code 2 and a located diagnostic; every file in `tests/data/warn/` must pass with
//! exit code 0 and a warning. The rendered diagnostics are insta snapshots.

use std::path::PathBuf;
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn corpus(dir: &str) -> Vec<String> {
    let mut files: Vec<String> = std::fs::read_dir(root().join(dir))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "qcar"))
        .map(|p| format!("{dir}/{}", p.file_name().unwrap().to_string_lossy()))
        .collect();
    files.sort();
    files
}

fn check(file: &str, format: &str) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_qcar"))
        .args(["check", file, "--diagnostic-format", format])
        .current_dir(root())
        .env("NO_COLOR", "1")
        .output()
        .unwrap();
    (out.status.code(), String::from_utf8(out.stderr).unwrap())
}

fn name(file: &str) -> String {
    file.rsplit('/')
        .next()
        .unwrap()
        .trim_end_matches(".qcar")
        .to_string()
}

#[test]
fn every_invalid_model_fails_with_a_located_diagnostic() {
    let files = corpus("tests/data/err");
    assert!(files.len() >= 30, "{files:?}");
    for file in files {
        let (code, short) = check(&file, "short");
        assert_eq!(code, Some(2), "{file} must be rejected:\n{short}");
        // Every error starts with file:line:col, the not-UTF-8 one too.
        let first = short
            .lines()
            .find(|l| l.contains("error"))
            .unwrap_or_else(|| panic!("{file}: no error\n{short}"));
        // (An error inside an imported library is located in the library's file.)
        let location = first.split(": ").next().unwrap_or("");
        let parts: Vec<&str> = location.rsplitn(3, ':').collect();
        let located = parts.len() == 3
            && parts[2].ends_with(".qcar")
            && parts[0].parse::<usize>().is_ok()
            && parts[1].parse::<usize>().is_ok();
        assert!(located, "{file}: not located: {first}");
        let (_, rich) = check(&file, "rich");
        let source = std::fs::read(root().join(&file)).unwrap();
        insta::with_settings!({ description => String::from_utf8_lossy(&source).into_owned(), omit_expression => true, snapshot_suffix => name(&file) }, {
            insta::assert_snapshot!("err", format!("{short}\n{rich}"));
        });
    }
}

#[test]
fn every_warning_model_passes_with_its_warning() {
    for file in corpus("tests/data/warn") {
        let (code, short) = check(&file, "short");
        assert_eq!(code, Some(0), "{file}: warnings must not fail:\n{short}");
        assert!(
            short.contains(": warning: "),
            "{file}: no warning:\n{short}"
        );
        let (_, rich) = check(&file, "rich");
        insta::with_settings!({ omit_expression => true, snapshot_suffix => name(&file) }, {
            insta::assert_snapshot!("warn", format!("{short}\n{rich}"));
        });
    }
}
