//! From a parsed `.qcar` file to a compiled [`Model`]: names, units and dimensions,
//! params/lets/cases/overrides, linear forms, the network graph (petgraph) and the sparse
//! `M`, `C`, `K` (faer), assembled with the one rule "coefficient * d d^T, d = p - q".
//!
//! Pure: takes an AST and options, returns a model or diagnostics. No IO.

mod assembly;
mod compile;
mod elaborate;
mod eval;
mod form;
mod model;
mod network;
pub mod units;

pub use assembly::assemble;
pub use compile::{
    CompileOptions, MAX_POINTS, Override, compile, compile_with_loader, eval_constant,
    frequency_hz, validate_sweep,
};
pub use elaborate::SourceLoader;
pub use eval::{Form, Quantity, Value};
pub use form::LinearForm;
pub use model::*;
pub use network::{Network, NetworkNode};
pub use qcar_syntax::{Diagnostic, FileId, Severity, Span};

/// Parses and compiles a model held in a string (file id [`FileId::MAIN`]).
pub fn compile_str(source: &str, options: &CompileOptions) -> Result<Model, Vec<Diagnostic>> {
    let file = qcar_syntax::parse(source, FileId::MAIN).into_result()?;
    compile(&file, options)
}
