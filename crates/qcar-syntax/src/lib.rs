//! The `.qcar` language's syntax: a pure function from source text to an AST whose nodes
//! carry exact byte spans and to every syntax error, plus the [`Diagnostic`] type that
//! every later phase reports with.
//!
//! This crate does no IO and knows nothing about units, coordinates or matrices.

pub mod ast;
mod diagnostic;
mod errors;
pub mod keywords;
mod lexer;
#[cfg(test)]
mod oracle;
mod parser;
mod span;

pub use diagnostic::{
    Diagnostic, Diagnostics, LISTED_NAMES, Label, MAX_SUGGESTING, Severity, name_list, suggest,
};
pub use errors::{Expected, SyntaxError};
pub use keywords::is_keyword;
pub use parser::{
    MAX_BLOCK_DEPTH, MAX_NESTING, MAX_OPERATORS, MAX_SYNTAX_ERRORS, Parsed, parse, parse_expr,
    parse_stubbed, reparse_statement,
};
pub use span::{FileId, Span, Spanned, line_col};
