//! Rendering diagnostics: ariadne reports (file:line:col, the source line, a caret, hints)
//! or one short `file:line:col: severity: message` line each.

use crate::DiagnosticFormat;
use ariadne::{Config, IndexType, Label, Report, ReportKind};
use qcar::syntax::{Diagnostic, FileId, Severity, line_col};
use std::io::IsTerminal;

/// The texts diagnostics point into: file `FileId(i)` is `files[i]` (the model first,
/// then its imports), and the command line.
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

pub fn print_diagnostics(sources: &Sources, diagnostics: &[Diagnostic], format: DiagnosticFormat) {
    let color = std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none();
    let mut out = String::new();
    for d in diagnostics {
        out.push_str(&render(sources, d, format, color));
    }
    crate::console::err(&out);
}

/// One diagnostic as text, without colour unless asked.
pub fn render(sources: &Sources, d: &Diagnostic, format: DiagnosticFormat, color: bool) -> String {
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
        let (line, col) = line_col(text, span.start as usize);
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
    let mut all: Vec<(String, String)> = sources.files.clone();
    all.push(("<command line>".to_string(), sources.command_line.clone()));
    let cache = ariadne::sources(all);
    report
        .finish()
        .write(cache, &mut buf)
        .expect("writing to a Vec cannot fail");
    String::from_utf8_lossy(&buf).into_owned()
}
