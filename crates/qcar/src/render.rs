//! Rendering diagnostics as text: ariadne reports (file:line:col, the source line, a
//! caret, hints) or one short `file:line:col: severity: message` line each. The CLI prints
//! these to stderr (with colour on a terminal); the Python module raises them.
//!
//! Architecture invariant: renders only; never writes to a stream.

use ariadne::{Config, IndexType, Label, Report, ReportKind};
use qcar_syntax::{Diagnostic, FileId, Severity};

/// How diagnostics are rendered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DiagnosticFormat {
    /// Source line, caret and hints.
    Rich,
    /// One `file:line:col: severity: message` line each; a problem with no place in a
    /// file is one `severity: message` line.
    Short,
}

/// The texts diagnostics point into: file `FileId(i)` is `files[i]` (the model first,
/// then its imports), and the command line.
#[derive(Debug, Clone)]
pub struct Sources {
    pub files: Vec<(String, String)>,
    command_line: String,
}

impl Sources {
    /// The paths of the files read (the model and its imports).
    pub fn paths(&self) -> Vec<std::path::PathBuf> {
        self.files.iter().map(|(name, _)| name.into()).collect()
    }

    pub fn new(main_name: String, main_text: String) -> Self {
        Sources {
            files: vec![(main_name, main_text)],
            command_line: String::new(),
        }
    }

    pub fn main_text(&self) -> &str {
        &self.files[0].1
    }

    pub fn set_command_line(&mut self, text: String) {
        self.command_line = text;
    }

    fn get(&self, file: FileId) -> (&str, &str) {
        match self.files.get(file.0 as usize) {
            Some((name, text)) if file != FileId::COMMAND_LINE => (name, text),
            _ => ("<command line>", &self.command_line),
        }
    }
}

/// Diagnostics the rich format shows at most; the rest are counted in one line
/// ("and 9,800 more errors"). The short format lists every one (a line each, for tools).
pub const MAX_SHOWN: usize = 200;

/// The diagnostics as text, without colour unless asked: in the rich format the first
/// [`MAX_SHOWN`], then a line counting the rest. The sources' line index is made once.
pub fn render_all(
    sources: &Sources,
    diagnostics: &[Diagnostic],
    format: DiagnosticFormat,
    color: bool,
) -> String {
    let mut all: Vec<(String, &str)> = sources
        .files
        .iter()
        .map(|(name, text)| (name.clone(), text.as_str()))
        .collect();
    all.push(("<command line>".to_string(), &sources.command_line));
    let mut cache = ariadne::sources(all);
    let shown = match format {
        DiagnosticFormat::Rich => MAX_SHOWN.min(diagnostics.len()),
        DiagnosticFormat::Short => diagnostics.len(),
    };
    let mut lines = LineStarts::default();
    let mut out = String::new();
    for d in &diagnostics[..shown] {
        out.push_str(&render(sources, d, format, color, &mut cache, &mut lines));
    }
    let rest = &diagnostics[shown..];
    if !rest.is_empty() {
        let errors = rest
            .iter()
            .filter(|d| d.severity == Severity::Error)
            .count();
        let warnings = rest.len() - errors;
        let mut parts = Vec::new();
        for (n, what) in [(errors, "error"), (warnings, "warning")] {
            if n > 0 {
                let s = if n == 1 { "" } else { "s" };
                parts.push(format!(
                    "{} more {what}{s}",
                    qcar_model::thousands(n as u64)
                ));
            }
        }
        out.push_str(&format!(
            "and {} (only the first {MAX_SHOWN} are shown; `--diagnostic-format short` lists every one)\n",
            parts.join(" and ")
        ));
    }
    out
}

/// Where each line of a file starts, made when a short diagnostic first points into it:
/// `line_col` of each of 10,000 diagnostics would read the file up to its offset.
#[derive(Default)]
struct LineStarts {
    files: std::collections::HashMap<FileId, Vec<usize>>,
}

impl LineStarts {
    /// 1-based line and column (in characters) of byte `offset` of `text`, as `line_col`.
    fn line_col(&mut self, file: FileId, text: &str, offset: usize) -> (usize, usize) {
        let starts = self.files.entry(file).or_insert_with(|| {
            std::iter::once(0)
                .chain(text.match_indices('\n').map(|(i, _)| i + 1))
                .collect()
        });
        let mut offset = offset.min(text.len());
        while !text.is_char_boundary(offset) {
            offset -= 1;
        }
        let line = starts.partition_point(|&s| s <= offset);
        let col = text[starts[line - 1]..offset].chars().count() + 1;
        (line, col)
    }
}

/// One diagnostic as text, without colour unless asked; `cache` holds the sources.
fn render(
    sources: &Sources,
    d: &Diagnostic,
    format: DiagnosticFormat,
    color: bool,
    cache: &mut impl ariadne::Cache<String>,
    lines: &mut LineStarts,
) -> String {
    let Some(span) = d.span else {
        // Without a place in a file: `severity: message` (one line in the short format).
        let mut s = format!("{}: {}\n", d.severity, d.message);
        if format == DiagnosticFormat::Short {
            return s;
        }
        for hint in &d.hints {
            s.push_str(&format!("  hint: {hint}\n"));
        }
        return s;
    };
    let (name, text) = sources.get(span.file);
    if format == DiagnosticFormat::Short {
        let (line, col) = lines.line_col(span.file, text, span.start as usize);
        return format!("{name}:{line}:{col}: {}: {}\n", d.severity, d.message);
    }
    let kind = match d.severity {
        Severity::Error => ReportKind::Error,
        Severity::Warning => ReportKind::Warning,
    };
    let clamp = |r: std::ops::Range<usize>| {
        r.start.min(text.len())..r.end.min(text.len()).max(r.start.min(text.len()))
    };
    let config = Config::default()
        .with_index_type(IndexType::Byte)
        .with_color(color);
    let id = name.to_string();
    // A label on the primary span names the culprit; otherwise the message does.
    let primary = d
        .labels
        .iter()
        .find(|l| l.span == span)
        .map_or(d.message.as_str(), |l| l.message.as_str());
    let mut report = Report::build(kind, (id.clone(), clamp(span.range())))
        .with_config(config)
        .with_message(&d.message)
        .with_label(Label::new((id, clamp(span.range()))).with_message(primary));
    for label in d.labels.iter().filter(|l| l.span != span) {
        let (lname, ltext) = sources.get(label.span.file);
        let r = label.span.range();
        let r = r.start.min(ltext.len())..r.end.min(ltext.len());
        report = report.with_label(Label::new((lname.to_string(), r)).with_message(&label.message));
    }
    for hint in &d.hints {
        report = report.with_help(hint);
    }
    let mut buf = Vec::new();
    report
        .finish()
        .write(cache, &mut buf)
        .expect("writing to a Vec cannot fail");
    String::from_utf8_lossy(&buf).into_owned()
}
