//! Printing diagnostics: rendered by `qcar::render` (ariadne reports or one short line
//! each), to stderr, with colour only on a terminal and without `NO_COLOR`.

use crate::DiagnosticFormat;
use qcar::syntax::Diagnostic;
use std::io::IsTerminal;

pub use qcar::render::Sources;

pub fn print_diagnostics(sources: &Sources, diagnostics: &[Diagnostic], format: DiagnosticFormat) {
    let color = std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none();
    crate::console::err(&qcar::render::render_all(
        sources,
        diagnostics,
        format.into(),
        color,
    ));
}
