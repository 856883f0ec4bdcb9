//! Reading a model file and compiling it under the command line's case and overrides.
//! Diagnostics (errors and warnings) are printed to stderr here.
//!
//! Every override remembers the flag that gave it (`--set`, `--set-a`, `--param`,
//! `--range`) and its text there, and its expression's spans point at its own place in
//! the command line's text, so an error the library reports at an override (at a span in
//! `FileId::COMMAND_LINE`) is worded here, as a usage error naming that flag and value.
//!
//! Architecture invariant: the library's messages are never parsed for flag words; an
//! error is tied to its override by its span (or, unspanned, by the name it quotes).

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
    Project::from_args(args)?.load()
}

/// A param override given on the command line.
#[derive(Debug, Clone)]
pub struct Setting {
    /// The flag that gave it: `--set`, `--set-a`, `--set-b`, `--param`, `--range`.
    pub flag: &'static str,
    /// The flag's argument as typed: `ks=30kN/m`, `ks=15kN/m..30kN/m:4`, `0.1kg..2kg`.
    pub arg: String,
    /// The param it sets (`ks`, `tire.k`).
    pub name: String,
    /// The value's expression text.
    pub value: String,
    /// For one value of several (a study's), the value as shown in messages.
    pub shown: Option<String>,
}

impl Setting {
    /// `NAME=EXPR` of `--set` (or `--set-a`, `--set-b`).
    pub fn parse(flag: &'static str, arg: &str) -> Result<Setting, Failure> {
        let Some((name, value)) = arg.split_once('=') else {
            return Err(Failure::Usage(format!(
                "{flag} {arg}: expected NAME=EXPR, e.g. {flag} mis=0.5kg"
            )));
        };
        let name = name.trim();
        if name.is_empty() {
            return Err(Failure::Usage(format!(
                "{flag} {arg}: no param name before `=` (expected NAME=EXPR)"
            )));
        }
        Ok(Setting {
            flag,
            arg: arg.to_string(),
            name: name.to_string(),
            value: value.to_string(),
            shown: None,
        })
    }

    /// Each `NAME=EXPR` of a repeatable flag.
    pub fn parse_all(flag: &'static str, args: &[String]) -> Result<Vec<Setting>, Failure> {
        args.iter().map(|a| Setting::parse(flag, a)).collect()
    }

    /// One value of a study or search (`--param`, `--range`): `value` is its expression
    /// text, `shown` how messages show it.
    pub fn value_of(
        flag: &'static str,
        arg: &str,
        name: &str,
        value: String,
        shown: String,
    ) -> Self {
        Setting {
            flag,
            arg: arg.to_string(),
            name: name.to_string(),
            value,
            shown: Some(shown),
        }
    }

    /// `--set ks=30`, or `--param ks=1..2kg:3 (value 1.5 kg)`: where a message starts.
    fn origin(&self) -> String {
        match &self.shown {
            Some(shown) => format!("{} {} (value {shown})", self.flag, self.arg),
            None => format!("{} {}", self.flag, self.arg),
        }
    }

    /// A problem with this override as one usage line.
    fn usage(&self, why: &str) -> Failure {
        Failure::Usage(format!("{}: {why}", self.origin()))
    }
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
    set: Vec<Setting>,
    format: DiagnosticFormat,
}

impl Project {
    /// The model of a single-model command.
    pub fn from_args(args: &ModelArgs) -> Result<Project, Failure> {
        Project::open(
            &args.model,
            args.case.as_deref(),
            &Setting::parse_all("--set", &args.set)?,
            args.diagnostic_format,
        )
    }

    /// Reads `model_ref` (`PATH` or `PATH@CASE`); `case` (from `--case`) applies when the
    /// reference names none, and must agree with it when it does.
    pub fn open(
        model_ref: &str,
        case: Option<&str>,
        set: &[Setting],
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

    /// Compiles with `extra` overrides after the command line's; an override of the same
    /// name on the command line gives way. Diagnostics are printed when `report` is set;
    /// otherwise a failure carries the first error as one line. An error at an override
    /// is a usage error naming its flag, either way.
    pub fn compile(&self, extra: &[Setting], report: bool) -> Result<Loaded, Failure> {
        let path = &self.path;
        let mut sources = Sources::new(path.display().to_string(), self.text.clone());
        let given: Vec<&Setting> = self
            .set
            .iter()
            .filter(|s| !extra.iter().any(|e| e.name == s.name))
            .chain(extra)
            .collect();
        // The command line's text, `FLAG NAME=VALUE` each, and where each value starts.
        let mut command_line = String::new();
        let mut starts = Vec::with_capacity(given.len());
        let mut overrides = Vec::with_capacity(given.len());
        for setting in &given {
            if !command_line.is_empty() {
                command_line.push(' ');
            }
            command_line.push_str(&format!("{} {}=", setting.flag, setting.name));
            let start = command_line.len();
            command_line.push_str(&setting.value);
            starts.push(start);
            // `parse_expr` spans its source from 0; the value, padded with the spaces
            // before it, gets the spans of its place in the command line, which is what
            // ties an error at a span there to this override.
            let padded = format!("{:start$}{}", "", setting.value);
            let value = qcar::syntax::parse_expr(&padded, FileId::COMMAND_LINE).map_err(|d| {
                setting.usage(&format!(
                    "{} (in `{}`)",
                    crate::quantity::sentence(&d),
                    setting.value.trim()
                ))
            })?;
            overrides.push(Override {
                name: setting.name.clone(),
                value,
            });
        }
        sources.set_command_line(command_line);
        let options = CompileOptions {
            case: self.case.clone(),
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
                if report {
                    print_diagnostics(&sources, &model.warnings, self.format);
                }
                Ok(Loaded { model, sources })
            }
            Err(diagnostics) => {
                // Problems with the command line itself are one-line usage errors.
                if let Some(usage) = command_line_error(&diagnostics, &given, &starts) {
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
                // Quiet compiles are a study's or a search's: say which value failed.
                Err(match extra.last() {
                    Some(setting) => setting.usage(&first),
                    None => Failure::Usage(first),
                })
            }
        }
    }

    /// Compiles once with `extra`, to refuse a bad value at its flag before any work.
    pub fn check(&self, extra: &[Setting]) -> Result<(), Failure> {
        self.compile(extra, false).map(|_| ())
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

/// The errors that are the command line's, one line each: those at a span in the command
/// line's text, worded with the flag and value of the override that span falls in, and
/// unspanned ones (an unknown case, an unknown param), tied to the override whose name
/// they quote (or whose dotted component name they contain) when there is one.
fn command_line_error(
    diagnostics: &[Diagnostic],
    given: &[&Setting],
    starts: &[usize],
) -> Option<String> {
    let owner = |d: &Diagnostic| -> Option<&Setting> {
        match d.span {
            Some(span) => {
                let at = span.start as usize;
                let k = starts.partition_point(|&s| s <= at).checked_sub(1)?;
                Some(given[k])
            }
            // The name quoted (`ks`), or a component param's dotted name (`tire.n`),
            // which no other word of a message can be.
            None => given
                .iter()
                .rev()
                .find(|s| d.message.contains(&format!("`{}`", s.name)))
                .or_else(|| {
                    given
                        .iter()
                        .rev()
                        .find(|s| s.name.contains('.') && d.message.contains(&s.name))
                })
                .copied(),
        }
    };
    let lines: Vec<String> = diagnostics
        .iter()
        .filter(|d| d.is_error() && d.span.is_none_or(|s| s.file == FileId::COMMAND_LINE))
        .map(|d| {
            let why = crate::quantity::sentence(d);
            match owner(d) {
                Some(setting) => format!("{}: {why}", setting.origin()),
                None => why,
            }
        })
        .collect();
    (!lines.is_empty()).then(|| lines.join("\nerror: "))
}
