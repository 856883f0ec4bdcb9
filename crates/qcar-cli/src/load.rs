//! Reading a model file and compiling it under the command line's case and overrides.
//! Diagnostics (errors and warnings) are printed to stderr here.

use crate::diagnostics::{Sources, print_diagnostics};
use crate::{DiagnosticFormat, Failure, ModelArgs};
use qcar::model::{CompileOptions, Model, Override};
use qcar::syntax::{Diagnostic, FileId};
use std::path::{Path, PathBuf};

/// A compiled model plus the sources its diagnostics point into.
pub struct Loaded {
    pub model: Model,
    #[allow(dead_code)] // kept for analyses that report located numerical trouble
    pub sources: Sources,
}

pub fn load(args: &ModelArgs) -> Result<Loaded, Failure> {
    Project::open(
        &args.model,
        args.case.as_deref(),
        &args.set,
        args.diagnostic_format,
    )?
    .load()
}

/// `PATH@CASE` -> (PATH, CASE). A file whose name contains `@` is still found: the split
/// only happens when the whole text is not an existing path.
pub fn split_model_ref(text: &str) -> (PathBuf, Option<String>) {
    if Path::new(text).exists() {
        return (PathBuf::from(text), None);
    }
    match text.rsplit_once('@') {
        Some((path, case)) if !path.is_empty() && !case.is_empty() && !case.contains('/') => {
            (PathBuf::from(path), Some(case.to_string()))
        }
        _ => (PathBuf::from(text), None),
    }
}

/// A model file read once, with the case and overrides to compile it under; it compiles
/// as often as a study needs, with extra numeric overrides each time.
#[derive(Debug, Clone)]
pub struct Project {
    pub path: PathBuf,
    pub case: Option<String>,
    text: String,
    set: Vec<String>,
    format: DiagnosticFormat,
}

impl Project {
    /// The model of a single-model command.
    pub fn from_args(args: &ModelArgs) -> Result<Project, Failure> {
        Project::open(
            &args.model,
            args.case.as_deref(),
            &args.set,
            args.diagnostic_format,
        )
    }

    /// Reads `model_ref` (`PATH` or `PATH@CASE`); `case` (from `--case`) applies when the
    /// reference names none, and must agree with it when it does.
    pub fn open(
        model_ref: &str,
        case: Option<&str>,
        set: &[String],
        format: DiagnosticFormat,
    ) -> Result<Project, Failure> {
        let (path, ref_case) = split_model_ref(model_ref);
        let case = match (ref_case, case) {
            (Some(a), Some(b)) if a != b => {
                return Err(Failure::Usage(format!(
                    "`{model_ref}` names case `{a}` but --case says `{b}`; give one"
                )));
            }
            (Some(a), _) => Some(a),
            (None, b) => b.map(str::to_string),
        };
        let bytes = std::fs::read(&path)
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
        Ok(Project {
            path,
            case,
            text,
            set: set.to_vec(),
            format,
        })
    }

    /// `name@case` (or the file's name) for legends and reports.
    pub fn label(&self, model: &Model) -> String {
        match &self.case {
            Some(case) => format!("{}@{case}", model.name),
            None => model.name.clone(),
        }
    }

    /// Compiles with the command line's overrides, printing diagnostics.
    pub fn load(&self) -> Result<Loaded, Failure> {
        self.compile(&[], true)
    }

    /// Compiles with `extra` overrides (`NAME`, expression text) after the command line's;
    /// an override of the same name on the command line gives way. Diagnostics are printed
    /// when `report` is set; otherwise a failure carries the first error as one line.
    pub fn compile(&self, extra: &[(String, String)], report: bool) -> Result<Loaded, Failure> {
        let path = &self.path;
        let mut sources = Sources::new(path.display().to_string(), self.text.clone());
        let mut overrides = Vec::new();
        for set in &self.set {
            let Some((name, value)) = set.split_once('=') else {
                return Err(Failure::Usage(format!(
                    "--set {set}: expected NAME=EXPR, e.g. --set mis=0.5kg"
                )));
            };
            let name = name.trim();
            let value_expr =
                qcar::syntax::parse_expr(value, FileId::COMMAND_LINE).map_err(|d| {
                    Failure::Usage(format!(
                        "--set {set}: {} (in `{}`)",
                        d.message,
                        value.trim()
                    ))
                })?;
            if extra.iter().any(|(n, _)| n == name) {
                continue;
            }
            overrides.push(Override {
                name: name.to_string(),
                value: value_expr,
            });
        }
        for (name, value) in extra {
            let value = qcar::syntax::parse_expr(value, FileId::COMMAND_LINE)
                .map_err(|d| Failure::Usage(format!("{name}={value}: {}", d.message)))?;
            overrides.push(Override {
                name: name.clone(),
                value,
            });
        }
        sources.set_command_line(self.set.join(" "));
        let options = CompileOptions {
            case: self.case.clone(),
            set: overrides,
            default_name: path.file_stem().map(|s| s.to_string_lossy().into_owned()),
        };
        let parsed = qcar::parse(sources.main_text(), FileId::MAIN).into_result();
        let mut loader = FileLoader {
            sources: &mut sources,
            paths: vec![path.clone()],
        };
        let result = parsed
            .and_then(|file| qcar::model::compile_with_loader(&file, &options, Some(&mut loader)));
        match result {
            Ok(model) => {
                if report {
                    print_diagnostics(&sources, &model.warnings, self.format);
                }
                Ok(Loaded { model, sources })
            }
            Err(diagnostics) => {
                // Problems with the command line itself are one-line usage errors.
                if let Some(usage) = command_line_error(&diagnostics) {
                    return Err(Failure::Usage(usage));
                }
                if report {
                    print_diagnostics(&sources, &diagnostics, self.format);
                    return Err(Failure::Invalid);
                }
                let first = diagnostics
                    .iter()
                    .find(|d| d.is_error())
                    .map_or("the model does not compile".to_string(), |d| {
                        d.message.clone()
                    });
                Err(Failure::Usage(first))
            }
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
