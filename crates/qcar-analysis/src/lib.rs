//! Analyses of a compiled model: frequency response (sparse LU, one symbolic
//! factorisation per sweep), poles, zeros and modes (dense, faer's QZ and self-adjoint
//! eigen-solvers), and the peaks and notches of a response.
//!
//! Inputs are [`qcar_model::Model`]s; outputs are plain values. No IO. Frequencies are Hz
//! in every public name that says `_hz`, rad/s (`omega`) inside.

mod eigen;
mod frf;
mod peaks;

pub use eigen::{
    DENSE_EIGEN_LIMIT, EigenError, Mode, Pole, Zero, channel, dominant_mass, modes, pole_shape,
    poles, transfer_at, zeros,
};
pub use frf::{FrequencyResponse, FrfError, Response, SweepSystem, frequency_response, output_row};
pub use peaks::{Extremum, ExtremumKind, find_extrema};
