//! `compile_source` (the `qcar` binary's way to compile: the element statements kept as
//! stubs and parsed again as they are lowered, the tree dropped before assembly) gives
//! exactly what `compile_with_loader` gives on `parse`'s whole tree: the same model,
//! matrices bit for bit, and the same diagnostics, on every model of the workspace, on
//! every error and warning fixture, and on large generated flat files with and without
//! mistakes in their element statements.

mod common;

use common::{RepoLoader, repo_root};
use qcar::model::{CompileOptions, Model, Override, compile_source, compile_with_loader};
use qcar::{Diagnostic, FileId};
use std::path::{Path, PathBuf};

fn loader(path: &Path) -> RepoLoader {
    RepoLoader {
        paths: vec![path.to_path_buf()],
    }
}

/// Both ways, as text: `Model` and `Diagnostic` print every field (every matrix entry
/// with all its digits), so equal text is the same result.
fn both(path: &Path, text: &str, options: &CompileOptions) -> (String, String) {
    let whole: Result<Model, Vec<Diagnostic>> = qcar::parse(text, FileId::MAIN)
        .into_result()
        .and_then(|file| compile_with_loader(&file, options, Some(&mut loader(path))));
    let streamed = compile_source(text, options, Some(&mut loader(path)));
    (format!("{whole:?}"), format!("{streamed:?}"))
}

fn files_under(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            files_under(&path, out);
        } else if path.extension().is_some_and(|e| e == "qcar") {
            out.push(path);
        }
    }
}

#[test]
fn every_model_and_fixture_compiles_to_the_same_result_from_its_text() {
    let root = repo_root();
    let mut paths = Vec::new();
    for dir in ["models", "examples", "tests", "docs"] {
        files_under(&root.join(dir), &mut paths);
    }
    let (mut compiled, mut refused) = (0, 0);
    for path in &paths {
        let Ok(text) = std::fs::read_to_string(path) else {
            continue;
        };
        let (whole, streamed) = both(path, &text, &CompileOptions::default());
        assert_eq!(streamed, whole, "{}", path.display());
        if whole.starts_with("Ok") {
            compiled += 1;
        } else {
            refused += 1;
        }
    }
    assert!(
        compiled >= 20 && refused >= 20,
        "{compiled} compiled, {refused} refused"
    );
}

#[test]
fn a_model_under_a_case_and_overrides_compiles_to_the_same_result() {
    let path = repo_root().join("models/tire/quarter_car_chain_tire.qcar");
    let text = std::fs::read_to_string(&path).unwrap();
    for (name, value) in [("N", "40"), ("ks", "30 kN/m"), ("ks", "3 kg"), ("N", "1")] {
        let options = CompileOptions {
            set: vec![Override {
                name: name.to_string(),
                value: qcar::syntax::parse_expr(value, FileId::COMMAND_LINE).unwrap(),
            }],
            ..CompileOptions::default()
        };
        let (whole, streamed) = both(&path, &text, &options);
        assert_eq!(streamed, whole, "{name} = {value}");
    }
}

/// A chain written one element per line, as generated files are (bench/frontend.py),
/// with `mistakes` written into some of its element statements.
fn flat(n: usize, mistakes: bool) -> String {
    let mut out = String::from(
        "model flat\nparam k = 10 kN/m\nparam c = 50 N*s/m\nparam m = 1 kg\ninput road\n",
    );
    let mut prev = "road".to_string();
    for i in 1..=n {
        out.push_str(&format!("mass m{i} = 0.5 * m\n"));
        let k = match i % 997 {
            5 if mistakes => "2 * c",  // a damping coefficient for a stiffness
            9 if mistakes => "2 * kk", // an unknown name
            _ => "2 * k",
        };
        out.push_str(&format!(
            "spring s{i} ({prev}, m{i}) k = {k}, loss = 0.01\n"
        ));
        let d = if mistakes && i % 1999 == 7 { "s3" } else { "d" };
        out.push_str(&format!("damper {d}{i} ({prev}, m{i}) c = c\n"));
        prev = format!("m{i}");
    }
    out.push_str(&format!("output T = m{n}\noutput F = force(s{n})\n"));
    out
}

#[test]
fn a_large_flat_file_compiles_to_the_same_result_with_and_without_mistakes() {
    let path = repo_root().join("models/flat.qcar");
    for mistakes in [false, true] {
        // 3 x 12,000 statements, over a megabyte: the parse in parts is taken.
        let text = flat(12_000, mistakes);
        assert!(text.len() > 1 << 20);
        let stubs = qcar::syntax::parse_stubbed(&text, FileId::MAIN)
            .file
            .stmts
            .iter()
            .filter(|s| s.is_stub())
            .count();
        assert_eq!(stubs, 24_000);
        let (whole, streamed) = both(&path, &text, &CompileOptions::default());
        assert_eq!(whole.starts_with("Ok"), !mistakes);
        assert_eq!(streamed, whole, "mistakes: {mistakes}");
    }
}
