//! Reading a model file and compiling it under a case and param overrides: what the CLI
//! and the Python module both do with a model.
//!
//! Every override remembers where it came from (`flag`: the CLI's `--set`, `--set-a`,
//! `--param`, `--range`; the Python module's `set`) and its text there, and its
//! expression's spans point at its own place in a "command line" text made of them, so an
//! error the compiler reports at an override (at a span in `FileId::COMMAND_LINE`) is
//! worded here as a usage line naming that flag and value.
//!
//! Architecture invariant: the compiler's messages are never parsed for flag words; an
//! error is tied to its override by its span (or, unspanned, by the name it quotes).
//! Does IO (reads the model and its imports) but never writes to a stream.

use crate::render::Sources;
use qcar_model::{CompileOptions, Model, Override};
use qcar_syntax::{Diagnostic, FileId};
use std::path::{Path, PathBuf};

/// A compiled model plus the sources its diagnostics point into.
#[derive(Debug)]
pub struct Loaded {
    pub model: Model,
    pub sources: Sources,
}

/// Why a model could not be loaded.
#[derive(Debug)]
pub enum LoadError {
    /// A problem with the call itself (a file that cannot be read, an override that does
    /// not parse or is refused, an unknown case), as one line.
    Usage(String),
    /// The model is invalid: every diagnostic, with the sources they point into.
    Invalid {
        sources: Sources,
        diagnostics: Vec<Diagnostic>,
    },
}

/// A malformed override (`NAME=EXPR` expected), as one line.
#[derive(Debug)]
pub struct UsageError(pub String);

/// A diagnostic as one sentence: its message and, in parentheses, its first hint.
pub fn sentence(d: &Diagnostic) -> String {
    let mut line = d.message.clone();
    if let Some(hint) = d.hints.first() {
        line.push_str(&format!(" ({hint})"));
    }
    line
}

/// A param override given on the command line (or in the Python module's `set`).
#[derive(Debug, Clone)]
pub struct Setting {
    /// The flag that gave it: `--set`, `--set-a`, `--set-b`, `--param`, `--range` (the
    /// Python module's `set`, `study`, `tune`).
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
    pub fn parse(flag: &'static str, arg: &str) -> Result<Setting, UsageError> {
        let Some((name, value)) = arg.split_once('=') else {
            return Err(UsageError(format!(
                "{flag} {arg}: expected NAME=EXPR, e.g. {flag} mis=0.5kg"
            )));
        };
        let name = name.trim();
        if name.is_empty() {
            return Err(UsageError(format!(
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
    pub fn parse_all(flag: &'static str, args: &[String]) -> Result<Vec<Setting>, UsageError> {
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
    fn usage(&self, why: &str) -> LoadError {
        LoadError::Usage(format!("{}: {why}", self.origin()))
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
}

impl Project {
    /// Reads `model_ref` (`PATH` or `PATH@CASE`); `case` (from `--case`) applies when the
    /// reference names none, and must agree with it when it does.
    pub fn open(
        model_ref: &str,
        case: Option<&str>,
        set: &[Setting],
    ) -> Result<Project, LoadError> {
        let (path, ref_case) = split_model_ref(model_ref);
        let case = match (ref_case, case) {
            (Some(a), Some(b)) if a != b => {
                return Err(LoadError::Usage(format!(
                    "`{model_ref}` names case `{a}` but --case says `{b}`; give one"
                )));
            }
            (Some(a), _) => Some(a),
            (None, b) => b.map(str::to_string),
        };
        let bytes = read_source(&path)
            .map_err(|why| LoadError::Usage(format!("cannot read {}: {why}", path.display())))?;
        let text = match String::from_utf8(bytes) {
            Ok(text) => text,
            Err(e) => {
                // A diagnostic like any other, at the first invalid byte: the text before it
                // is valid, so in the text shown it is at the same offset, as U+FFFD.
                let offset = e.utf8_error().valid_up_to();
                let shown = String::from_utf8_lossy(e.as_bytes()).into_owned();
                let span =
                    qcar_syntax::Span::new(FileId::MAIN, offset, offset + '\u{FFFD}'.len_utf8());
                let d =
                    Diagnostic::error(span, format!("the file is not valid UTF-8 (byte {offset})"))
                        .with_hint("save it as UTF-8");
                let sources = Sources::new(path.display().to_string(), shown);
                return Err(LoadError::Invalid {
                    sources,
                    diagnostics: vec![d],
                });
            }
        };
        Ok(Project {
            path,
            case,
            text,
            set: set.to_vec(),
        })
    }

    /// `name@case` (or the file's name) for legends and reports.
    pub fn label(&self, model: &Model) -> String {
        match &self.case {
            Some(case) => format!("{}@{case}", model.name),
            None => model.name.clone(),
        }
    }

    /// Compiles with `extra` overrides after the project's own; an own override of the
    /// same name gives way. An invalid model is `LoadError::Invalid` with every diagnostic
    /// when `report` is set; otherwise a failure carries the first error as one line. An
    /// error at an override is a usage line naming its flag, either way. The warnings
    /// are in the model's `warnings`.
    pub fn compile(&self, extra: &[Setting], report: bool) -> Result<Loaded, LoadError> {
        let path = &self.path;
        let mut sources = Sources::new(path.display().to_string(), self.text.clone());
        let given: Vec<&Setting> = self
            .set
            .iter()
            .filter(|s| !extra.iter().any(|e| e.name == s.name))
            .chain(extra)
            .collect();
        let (command_line, starts) = command_line(&given);
        let mut overrides = Vec::with_capacity(given.len());
        for (setting, &start) in given.iter().zip(&starts) {
            overrides.push(Override {
                name: setting.name.clone(),
                value: parse_at(setting, start)?,
            });
        }
        sources.set_command_line(command_line);
        let options = CompileOptions {
            case: self.case.clone(),
            set: overrides,
            default_name: path.file_stem().map(|s| s.to_string_lossy().into_owned()),
        };
        let parsed = qcar_syntax::parse(sources.main_text(), FileId::MAIN).into_result();
        let mut loader = FileLoader {
            sources: &mut sources,
            paths: vec![path.clone()],
        };
        let result = parsed
            .and_then(|file| qcar_model::compile_with_loader(&file, &options, Some(&mut loader)));
        match result {
            Ok(model) => Ok(Loaded { model, sources }),
            Err(diagnostics) => {
                // Problems with the command line itself are one-line usage errors.
                if let Some(usage) = command_line_error(&diagnostics, &given, &starts) {
                    return Err(LoadError::Usage(usage));
                }
                if report {
                    return Err(LoadError::Invalid {
                        sources,
                        diagnostics,
                    });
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
                    None => LoadError::Usage(first),
                })
            }
        }
    }

    /// Adds overrides to the project's own; an own one of the same name gives way.
    pub fn add_settings(&mut self, extra: &[Setting]) {
        self.set.retain(|s| !extra.iter().any(|e| e.name == s.name));
        self.set.extend_from_slice(extra);
    }

    /// Compiles once with `extra`, to refuse a bad value at its flag before any work.
    pub fn check(&self, extra: &[Setting]) -> Result<(), LoadError> {
        self.compile(extra, false).map(|_| ())
    }
}

/// The expression text of an SI value of dimension `dim`, which the language reads back
/// bit-exactly: Rust writes the shortest decimal that parses back to the same `f64`, and
/// the SI unit (`N/m`, `kg*m^2`, `kg*m^3*s^-1`) has scale 1. A bare number stays bare.
pub fn si_text(value: f64, dim: qcar_model::units::Dim) -> String {
    match si_unit(dim) {
        Some(unit) => format!("{value:e} {unit}"),
        None => format!("{value:e}"),
    }
}

/// The SI unit of a dimension as the language writes it; `None` for a bare number or a
/// dimensionless one.
pub fn si_unit(dim: qcar_model::units::Dim) -> Option<String> {
    match dim {
        qcar_model::units::Dim::Known(e) if !e.is_none() => {
            // The dimension's display is its SI unit, then maybe a gloss: `N*m (J)`.
            let shown = e.to_string();
            Some(shown.split(' ').next().unwrap_or("").to_string())
        }
        _ => None,
    }
}

/// The command line's text, `FLAG NAME=VALUE` for each override, and where each value
/// starts in it.
fn command_line(given: &[&Setting]) -> (String, Vec<usize>) {
    let mut text = String::new();
    let mut starts = Vec::with_capacity(given.len());
    for setting in given {
        if !text.is_empty() {
            text.push(' ');
        }
        text.push_str(&format!("{} {}=", setting.flag, setting.name));
        starts.push(text.len());
        text.push_str(&setting.value);
    }
    (text, starts)
}

/// An override's value parsed with the spans of its place in the command line. Written by
/// hand because `parse_expr` spans its source from 0 and takes no offset: the value,
/// padded with as many spaces as come before it, gets the spans of its place, which is
/// what ties an error the library reports at a span there to this override.
fn parse_at(setting: &Setting, start: usize) -> Result<qcar_syntax::ast::Expr, LoadError> {
    // By hand: `format!("{:start$}")` panics for a width above 65535 (a long command line).
    let padded = " ".repeat(start) + &setting.value;
    qcar_syntax::parse_expr(&padded, FileId::COMMAND_LINE)
        .map_err(|d| setting.usage(&format!("{} (in `{}`)", sentence(&d), setting.value.trim())))
}

/// Reads imported files relative to the file that imports them, each once.
struct FileLoader<'s> {
    sources: &'s mut Sources,
    /// The path of each file, by file id.
    paths: Vec<std::path::PathBuf>,
}

impl qcar_model::SourceLoader for FileLoader<'_> {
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
        let bytes = read_source(&canonical).map_err(|why| format!("{}: {why}", full.display()))?;
        let text = String::from_utf8(bytes)
            .map_err(|_| format!("{}: the file is not valid UTF-8", full.display()))?;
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
            let why = sentence(d);
            match owner(d) {
                Some(setting) => format!("{}: {why}", setting.origin()),
                None => why,
            }
        })
        .collect();
    (!lines.is_empty()).then(|| lines.join("\nerror: "))
}

/// The largest model or library file qcar reads (a generated flat file of a million
/// elements is about 35 MB).
pub const MAX_SOURCE_BYTES: u64 = 256 << 20;

/// A model's or a library's bytes: a regular file only (a FIFO would block, a device
/// such as `/dev/zero` never ends), of at most [`MAX_SOURCE_BYTES`], both checked before
/// anything is read (and the read itself stops past the cap, should the file grow).
pub fn read_source(path: &std::path::Path) -> Result<Vec<u8>, String> {
    use std::io::Read;
    let meta = std::fs::metadata(path).map_err(|e| e.to_string())?;
    if meta.is_dir() {
        return Err("it is a directory, not a model file".into());
    }
    if !meta.is_file() {
        return Err(
            "it is not a regular file (a FIFO, a device or a socket); qcar reads models from files"
                .into(),
        );
    }
    let too_large = || {
        format!(
            "the file is larger than {} MiB, the most a model or library file may be",
            MAX_SOURCE_BYTES >> 20
        )
    };
    if meta.len() > MAX_SOURCE_BYTES {
        return Err(too_large());
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    std::fs::File::open(path)
        .and_then(|f| f.take(MAX_SOURCE_BYTES + 1).read_to_end(&mut bytes))
        .map_err(|e| e.to_string())?;
    if bytes.len() as u64 > MAX_SOURCE_BYTES {
        return Err(too_large());
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use qcar_syntax::Span;

    fn set(flag: &'static str, arg: &str) -> Setting {
        Setting::parse(flag, arg).unwrap()
    }

    #[test]
    fn an_error_at_an_override_names_its_flag_and_value() {
        let a = set("--set", "ms=400kg");
        let b = set("--set-b", "ks=30");
        let c = Setting::value_of("--param", "ks=1..2:3", "cs", "1.5e0".into(), "1.5".into());
        let given = [&a, &b, &c];
        let (text, starts) = command_line(&given);
        assert_eq!(text, "--set ms=400kg --set-b ks=30 --param cs=1.5e0");
        // Each value's span is its place in that text.
        let spans: Vec<Span> = given
            .iter()
            .zip(&starts)
            .map(|(s, &at)| parse_at(s, at).unwrap().span)
            .collect();
        for (span, s) in spans.iter().zip(&given) {
            let (lo, hi) = (span.start as usize, span.end as usize);
            assert_eq!(&text[lo..hi], s.value, "{span:?}");
        }
        // The library's messages name no flag; the CLI adds the one that gave the value.
        let at = |k: usize, m: &str| {
            vec![Diagnostic::error(spans[k], m).with_hint("write 30kN/m or 30N/m")]
        };
        let line = |d: Vec<Diagnostic>| command_line_error(&d, &given, &starts).unwrap();
        assert_eq!(
            line(at(
                1,
                "`ks` is a stiffness (N/m): a bare number needs a unit"
            )),
            "--set-b ks=30: `ks` is a stiffness (N/m): a bare number needs a unit \
             (write 30kN/m or 30N/m)"
        );
        assert!(line(at(0, "x")).starts_with("--set ms=400kg: x"));
        assert!(line(at(2, "x")).starts_with("--param ks=1..2:3 (value 1.5): x"));
        // Unspanned: by the name it quotes; else as it is.
        let quoted = vec![Diagnostic::error_unspanned("`cs` is not a param")];
        assert!(line(quoted).starts_with("--param ks=1..2:3 (value 1.5): `cs`"));
        let other = vec![Diagnostic::error_unspanned("unknown case `fig12`")];
        assert_eq!(line(other), "unknown case `fig12`");
        // An error in the file is not the command line's.
        let file = vec![Diagnostic::error(Span::new(FileId::MAIN, 0, 1), "x")];
        assert!(command_line_error(&file, &given, &starts).is_none());
    }

    #[test]
    fn a_set_needs_a_name_and_an_equals_sign() {
        for bad in ["ks", "=3"] {
            match Setting::parse("--set-a", bad) {
                Err(UsageError(m)) => assert!(m.starts_with(&format!("--set-a {bad}: "))),
                other => panic!("{bad}: {other:?}"),
            }
        }
    }
}
