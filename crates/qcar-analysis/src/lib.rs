//! Analyses of a compiled model: frequency response (sparse LU, one symbolic
//! factorisation per sweep) and the peaks and notches of a response.
//!
//! Inputs are [`qcar_model::Model`]s; outputs are plain values. No IO. Frequencies are Hz
//! in every public name that says `_hz`, rad/s (`omega`) inside.

mod frf;
mod peaks;

pub use frf::{FrequencyResponse, FrfError, Response, SweepSystem, frequency_response};
pub use peaks::{Extremum, ExtremumKind, find_extrema};
