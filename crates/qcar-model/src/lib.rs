//! From a parsed `.qcar` file to a compiled [`Model`], in phases, each a module owning one
//! thing (see docs/architecture.md):
//! [`imports`] -> [`params`] -> [`elaborate`] -> [`lower`] (elements, outputs, sweep)
//! -> [`checks`] -> [`assembly`], all evaluating through the one evaluator [`eval`] with
//! the one unit table [`units`] and the one table of element kinds ([`KINDS`]).
//!
//! Pure: takes an AST and options, returns a model or diagnostics. No IO.

mod assembly;
mod checks;
mod compile;
mod elaborate;
mod eval;
mod form;
mod imports;
mod lower;
mod model;
mod params;
pub mod units;

pub use assembly::assemble;
pub use compile::{
    CompileOptions, Override, compile, compile_source, compile_with_loader, eval_constant,
    frequency_hz,
};
pub use elaborate::thousands;
pub use eval::{Form, Quantity, Value};
pub use form::LinearForm;
pub use imports::SourceLoader;
pub use lower::{MAX_POINTS, validate_sweep};
pub use model::*;
pub use qcar_syntax::{Diagnostic, FileId, Severity, Span};

/// Parses and compiles a model held in a string (file id [`FileId::MAIN`]), without
/// imports: [`compile_source`] without a loader.
pub fn compile_str(source: &str, options: &CompileOptions) -> Result<Model, Vec<Diagnostic>> {
    compile_source(source, options, None)
}

#[cfg(test)]
mod tests;
