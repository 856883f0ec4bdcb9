//! Reading a model file and compiling it under the command line's case and overrides.
//! Diagnostics (errors and warnings) are printed to stderr here.

use crate::diagnostics::{Sources, print_diagnostics};
use crate::{Failure, ModelArgs};
use qcar::model::{CompileOptions, Model, Override};
use qcar::syntax::{Diagnostic, FileId};

/// A compiled model plus the sources its diagnostics point into.
pub struct Loaded {
    pub model: Model,
    #[allow(dead_code)] // kept for analyses that report located numerical trouble
    pub sources: Sources,
}

pub fn load(args: &ModelArgs) -> Result<Loaded, Failure> {
    let path = &args.model;
    let bytes = std::fs::read(path)
        .map_err(|e| Failure::Usage(format!("cannot read {}: {e}", path.display())))?;
    let text = match String::from_utf8(bytes) {
        Ok(text) => text,
        Err(e) => {
            let offset = e.utf8_error().valid_up_to();
            let valid = String::from_utf8_lossy(&e.as_bytes()[..offset]).into_owned();
            let (line, col) = qcar::syntax::line_col(&valid, offset);
            return Err(Failure::Usage(format!(
                "{}:{line}:{col}: the file is not valid UTF-8 (byte {offset}); save it as UTF-8",
                path.display()
            )));
        }
    };
    let mut sources = Sources::new(path.display().to_string(), text);
    let mut overrides = Vec::new();
    for set in &args.set {
        let Some((name, value)) = set.split_once('=') else {
            return Err(Failure::Usage(format!(
                "--set {set}: expected NAME=EXPR, e.g. --set mis=0.5kg"
            )));
        };
        let name = name.trim();
        let value_expr = qcar::syntax::parse_expr(value, FileId::COMMAND_LINE).map_err(|d| {
            Failure::Usage(format!(
                "--set {set}: {} (in `{}`)",
                d.message,
                value.trim()
            ))
        })?;
        overrides.push(Override {
            name: name.to_string(),
            value: value_expr,
        });
    }
    sources.set_command_line(args.set.join(" "));
    let options = CompileOptions {
        case: args.case.clone(),
        set: overrides,
        default_name: path.file_stem().map(|s| s.to_string_lossy().into_owned()),
    };
    let parsed = qcar::parse(sources.main_text(), FileId::MAIN);
    let mut loader = FileLoader {
        sources: &mut sources,
        paths: vec![path.clone()],
    };
    let result = parsed
        .and_then(|file| qcar::model::compile_with_loader(&file, &options, Some(&mut loader)));
    match result {
        Ok(model) => {
            print_diagnostics(&sources, &model.warnings, args.diagnostic_format);
            Ok(Loaded { model, sources })
        }
        Err(diagnostics) => {
            // Problems with the command line itself are one-line usage errors.
            if let Some(usage) = command_line_error(&diagnostics) {
                return Err(Failure::Usage(usage));
            }
            print_diagnostics(&sources, &diagnostics, args.diagnostic_format);
            Err(Failure::Invalid)
        }
    }
}

/// Reads imported files relative to the file that imports them, each once.
struct FileLoader<'s> {
    sources: &'s mut Sources,
    /// The path of each file, by file id.
    paths: Vec<std::path::PathBuf>,
}

impl qcar::model::SourceLoader for FileLoader<'_> {
    fn load(&mut self, path: &str, from: FileId) -> Result<(FileId, String), String> {
        let base = self
            .paths
            .get(from.0 as usize)
            .and_then(|p| p.parent())
            .unwrap_or(std::path::Path::new("."));
        let full = base.join(path);
        let canonical =
            std::fs::canonicalize(&full).map_err(|e| format!("{}: {e}", full.display()))?;
        for (i, p) in self.paths.iter().enumerate() {
            if std::fs::canonicalize(p).ok().as_ref() == Some(&canonical) {
                return Ok((FileId(i as u32), self.sources.files[i].1.clone()));
            }
        }
        let text =
            std::fs::read_to_string(&canonical).map_err(|e| format!("{}: {e}", full.display()))?;
        let id = FileId(self.paths.len() as u32);
        self.paths.push(full.clone());
        self.sources
            .files
            .push((full.display().to_string(), text.clone()));
        Ok((id, text))
    }
}

/// An unspanned error (unknown `--case`, `--set` name) as one line with its hint.
fn command_line_error(diagnostics: &[Diagnostic]) -> Option<String> {
    let d = diagnostics
        .iter()
        .find(|d| d.is_error() && d.span.is_none_or(|s| s.file == FileId::COMMAND_LINE))?;
    let mut line = d.message.clone();
    if let Some(hint) = d.hints.first() {
        line.push_str(&format!(" ({hint})"));
    }
    Some(line)
}
