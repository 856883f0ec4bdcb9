//! What every fuzz run does with one input, shared by the stable driver (`tests/fuzz.rs`,
//! run by `cargo test`) and the cargo-fuzz target (`fuzz/fuzz_targets/compile.rs`, which
//! includes this file by path): parse and compile the text as if it were a file next to
//! the shipped models, check that every diagnostic points inside the file it names, and
//! run the analyses on whatever compiles and is small.
//!
//! A panic is a failure (the caller catches it), and so is an `Err` returned here: a
//! diagnostic whose place is not in its file.

#![allow(dead_code)]

use qcar::model::{CompileOptions, SourceLoader};
use qcar::{Diagnostic, FileId, Span};
use std::path::{Path, PathBuf};

/// Reads `import`s relative to the importing file, as the CLI does, keeping every text so
/// that diagnostics can be checked against it. Only regular files of at most 1 MiB are read.
pub struct FuzzLoader {
    pub paths: Vec<PathBuf>,
    pub texts: Vec<String>,
}

impl SourceLoader for FuzzLoader {
    fn load(&mut self, path: &str, from: FileId) -> Result<(FileId, String), String> {
        let base = self
            .paths
            .get(from.0 as usize)
            .and_then(|p| p.parent())
            .ok_or("no importing file")?
            .to_path_buf();
        let full = std::fs::canonicalize(base.join(path)).map_err(|e| e.to_string())?;
        if let Some(i) = self.paths.iter().position(|p| *p == full) {
            return Ok((FileId(i as u32), self.texts[i].clone()));
        }
        let meta = std::fs::metadata(&full).map_err(|e| e.to_string())?;
        if !meta.is_file() || meta.len() > 1 << 20 {
            return Err("not a small regular file".into());
        }
        let text = std::fs::read_to_string(&full).map_err(|e| e.to_string())?;
        self.paths.push(full);
        self.texts.push(text.clone());
        Ok((FileId(self.paths.len() as u32 - 1), text))
    }
}

/// What the input did, for the driver's corpus: inputs with a new outcome are kept.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum Outcome {
    /// Compiled: the number of free coordinates, inputs and outputs (capped).
    Compiled(usize, usize, usize),
    /// Refused: the first diagnostic's message with names and numbers blanked out.
    Refused(String),
}

/// Parses and compiles `source` as the file `path` (imports resolve next to it), checks
/// every diagnostic's place, and analyses a small model that compiles.
pub fn exercise(source: &str, path: &Path) -> Result<Outcome, String> {
    let parsed = qcar::parse(source, FileId::MAIN);
    let mut loader = FuzzLoader {
        paths: vec![path.to_path_buf()],
        texts: vec![source.to_string()],
    };
    let result = match parsed.into_result() {
        Ok(file) => {
            qcar::model::compile_with_loader(&file, &CompileOptions::default(), Some(&mut loader))
        }
        Err(errors) => Err(errors),
    };
    let model = match result {
        Ok(model) => model,
        Err(diagnostics) => {
            check_places(&diagnostics, &loader.texts)?;
            if diagnostics.is_empty() {
                return Err("refused with no diagnostic".into());
            }
            if !diagnostics.iter().any(Diagnostic::is_error) {
                return Err("refused with warnings only".into());
            }
            return Ok(Outcome::Refused(shape(&diagnostics[0].message)));
        }
    };
    check_places(&model.warnings, &loader.texts)?;
    let outcome = Outcome::Compiled(
        model.n_free.min(8),
        model.inputs.len().min(3),
        model.outputs.len().min(3),
    );
    if model.n_free > 40 {
        return Ok(outcome);
    }
    let _ = qcar::frequency_response(&model, &[0.0, 0.1, 1.0, 100.0, 1e4]);
    let _ = qcar::analysis::poles(&model);
    let _ = qcar::analysis::modes(&model);
    for o in 0..model.outputs.len().min(2) {
        for i in 0..model.inputs.len().min(2) {
            let _ = qcar::analysis::zeros(&model, o, i);
        }
    }
    Ok(outcome)
}

/// Every span (primary and labels) lies in a file that was read, within its text, on
/// character boundaries, with `start <= end`.
pub fn check_places(diagnostics: &[Diagnostic], texts: &[String]) -> Result<(), String> {
    for d in diagnostics {
        let spans = d.span.iter().chain(d.labels.iter().map(|l| &l.span));
        for span in spans {
            check_span(*span, texts).map_err(|why| {
                format!(
                    "out-of-file location for `{}` at {span:?}: {why}",
                    d.message
                )
            })?;
        }
    }
    Ok(())
}

fn check_span(span: Span, texts: &[String]) -> Result<(), String> {
    let Some(text) = texts.get(span.file.0 as usize) else {
        return Err(format!("file {} was never read", span.file.0));
    };
    let (start, end) = (span.start as usize, span.end as usize);
    if start > end {
        return Err("start after end".into());
    }
    if end > text.len() {
        return Err(format!("ends past the file's {} bytes", text.len()));
    }
    if !text.is_char_boundary(start) || !text.is_char_boundary(end) {
        return Err("not on a character boundary".into());
    }
    Ok(())
}

/// A message with its quoted names and numbers blanked out: `unknown name `x`` and
/// `unknown name `y`` are one outcome.
fn shape(message: &str) -> String {
    let mut out = String::new();
    let mut quoted = false;
    for c in message.chars() {
        match c {
            '`' => {
                quoted = !quoted;
                out.push('`');
            }
            _ if quoted => {}
            '0'..='9' => {
                if !out.ends_with('#') {
                    out.push('#');
                }
            }
            _ => out.push(c),
        }
    }
    out
}
