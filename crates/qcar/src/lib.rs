//! qcar as a library: parse a `.qcar` model, compile it to sparse `M`, `C`, `K`, and
//! analyse it. This crate re-exports the phase crates under one roof:
//!
//! - [`syntax`]: `&str -> SourceFile` (pest grammar, AST with spans, diagnostics);
//! - [`model`]: `SourceFile -> Model` (names, units, params/cases, forms, assembly);
//! - [`analysis`]: `Model -> results` (frequency response, peaks).
//!
//! ```
//! let source = "
//!     input base
//!     mass  load = 1 kg
//!     spring s (base, load) k = 39.48 N/m
//!     output T = load
//! ";
//! let model = qcar::compile_str(source, &qcar::CompileOptions::default()).unwrap();
//! let frf = qcar::frequency_response(&model, &[0.5]).unwrap();
//! let t = frf.response("T", "base").unwrap().values[0];
//! // Below resonance (1 Hz) the load follows the base, amplified: 1/(1 - 0.25).
//! assert!((t.re - 1.0 / 0.75).abs() < 1e-3);
//! ```

pub use qcar_analysis as analysis;
pub use qcar_model as model;
pub use qcar_syntax as syntax;

pub use faer;
pub use faer::c64;
pub use qcar_analysis::{
    FrequencyResponse, Response, SweepOptions, frequency_response, frequency_response_with,
};
pub use qcar_model::{CompileOptions, Model, Override, compile, compile_str};
pub use qcar_syntax::{Diagnostic, FileId, Severity, Span, parse};

pub mod load;
pub mod render;
