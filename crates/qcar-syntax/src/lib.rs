//! The `.qcar` language's syntax: a pure function from source text to an AST whose nodes
//! carry byte spans, plus the [`Diagnostic`] type that every later phase reports with.
//!
//! This crate does no IO and knows nothing about units, coordinates or matrices.

pub mod ast;
mod diagnostic;
mod fast;
mod parser;
mod span;

pub use diagnostic::{Diagnostic, Diagnostics, Label, Severity, suggest};
pub use parser::{MAX_NESTING, parse, parse_expr};
pub use span::{FileId, Span, Spanned, line_col};
