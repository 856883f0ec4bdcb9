//! Shared pieces of the integration tests: loading shipped models, and an independent
//! dense reference (matrices written out by hand, solved with faer's dense LU).

#![allow(dead_code)]

pub mod fuzz_body;
pub mod language;
pub mod networks;
pub mod paper;

use qcar::c64;
use qcar::faer::Mat;
use qcar::faer::linalg::solvers::Solve;
use qcar::model::{CompileOptions, Model, Override};
use std::path::PathBuf;

pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

pub fn read_model(relative: &str) -> String {
    std::fs::read_to_string(repo_root().join(relative))
        .unwrap_or_else(|e| panic!("{relative}: {e}"))
}

/// Reads `import`ed files relative to the importing file, as the CLI does.
pub struct RepoLoader {
    pub paths: Vec<PathBuf>,
}

impl qcar::model::SourceLoader for RepoLoader {
    fn load(&mut self, path: &str, from: qcar::FileId) -> Result<(qcar::FileId, String), String> {
        let base = self.paths[from.0 as usize].parent().unwrap().to_path_buf();
        let full = std::fs::canonicalize(base.join(path)).map_err(|e| e.to_string())?;
        if let Some(i) = self
            .paths
            .iter()
            .position(|p| std::fs::canonicalize(p).ok().as_ref() == Some(&full))
        {
            return Ok((
                qcar::FileId(i as u32),
                std::fs::read_to_string(&full).unwrap(),
            ));
        }
        self.paths.push(full.clone());
        Ok((
            qcar::FileId(self.paths.len() as u32 - 1),
            std::fs::read_to_string(&full).map_err(|e| e.to_string())?,
        ))
    }
}

/// Compiles source text as if it were the file `relative` (imports resolve next to it).
pub fn compile_text_at(
    relative: &str,
    source: &str,
    options: &CompileOptions,
) -> Result<Model, Vec<qcar::Diagnostic>> {
    let file = qcar::parse(source, qcar::FileId::MAIN).into_result()?;
    let mut loader = RepoLoader {
        paths: vec![repo_root().join(relative)],
    };
    qcar::model::compile_with_loader(&file, options, Some(&mut loader))
}

/// Compiles a shipped model under a case and `NAME=EXPR` overrides.
pub fn compile_model(relative: &str, case: Option<&str>, set: &[(&str, &str)]) -> Model {
    let source = read_model(relative);
    let options = CompileOptions {
        case: case.map(str::to_string),
        set: set
            .iter()
            .map(|(n, v)| Override {
                name: n.to_string(),
                value: qcar::syntax::parse_expr(v, qcar::FileId::COMMAND_LINE).unwrap(),
            })
            .collect(),
        default_name: None,
    };
    compile_text_at(relative, &source, &options).unwrap_or_else(|d| panic!("{relative}: {d:#?}"))
}

/// The response of `output` to `input` at one frequency (Hz), through the library.
pub fn qcar_response(model: &Model, output: &str, input: &str, freq_hz: f64) -> c64 {
    let frf = qcar::frequency_response(model, &[freq_hz]).unwrap();
    frf.response(output, input).unwrap().values[0]
}

/// Solves the dense complex system `z x = b` with faer's dense partial-pivoting LU.
pub fn dense_solve(z: &[Vec<c64>], b: &[c64]) -> Vec<c64> {
    let n = b.len();
    let a = Mat::<c64>::from_fn(n, n, |i, j| z[i][j]);
    let mut rhs = Mat::<c64>::from_fn(n, 1, |i, _| b[i]);
    a.partial_piv_lu().solve_in_place(rhs.as_mut());
    (0..n).map(|i| rhs[(i, 0)]).collect()
}

/// `|a - b| <= tol * max(|b|, floor)`, with a message naming both.
#[track_caller]
pub fn assert_close(a: c64, b: c64, tol: f64, floor: f64, what: &str) {
    let err = (a - b).norm();
    let scale = b.norm().max(floor);
    assert!(
        err <= tol * scale,
        "{what}: qcar {a} vs reference {b} (relative error {:.3e})",
        err / scale
    );
}

pub fn log_grid(from_hz: f64, to_hz: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| from_hz * (to_hz / from_hz).powf(i as f64 / (n - 1) as f64))
        .collect()
}
