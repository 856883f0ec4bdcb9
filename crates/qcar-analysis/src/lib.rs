//! Analyses of a compiled model: frequency response (a banded LU under a
//! bandwidth-reducing order, or faer's sparse LU with one symbolic factorisation, the
//! frequencies split across threads), poles, zeros and modes (dense, faer's QZ and self-adjoint
//! eigen-solvers), and the peaks and notches of a response.
//!
//! Inputs are [`qcar_model::Model`]s; outputs are plain values. No IO. Frequencies are Hz
//! in every public name that says `_hz`, rad/s (`omega`) inside.

mod band;
mod compare;
mod eigen;
mod frf;
mod ordering;
mod peaks;
mod solve1d;
mod tune;

pub use compare::{Band, Comparison, RatioPoint, compare};
pub use eigen::{
    DENSE_EIGEN_LIMIT, EigenError, Mode, Pole, Zero, channel, dominant_mass, modes, pole_shape,
    poles, transfer_at, zeros,
};
pub use frf::{
    ACCURACY_TARGET, BAND_FILL_LIMIT, FrequencyResponse, FrfError, Inaccurate, Response,
    SMALL_MODEL, Solver, SolverKind, SweepOptions, SweepSystem, SweepWorkspace, frequency_response,
    frequency_response_with, output_row,
};
pub use peaks::{
    ChannelResponse, Extremum, ExtremumKind, REFINE_TOL, SEED_LIMIT, channel_extrema,
    channel_extrema_seeded, find_extrema, refined_extrema, seed_roots,
};
pub use solve1d::{brent_min, brent_root};
pub use tune::{
    TUNE_TOL, TuneError, TuneTarget, Tuned, oscillatory_hz, root_frequencies, tune, tune_measure,
};
