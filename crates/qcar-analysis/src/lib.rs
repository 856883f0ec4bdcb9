//! Analyses of a compiled model: frequency response (a banded LU under a
//! bandwidth-reducing order, or faer's sparse LU with one symbolic factorisation, the
//! frequencies split across threads), poles, zeros and modes (dense, faer's QZ and self-adjoint
//! eigen-solvers), the lowest modes and poles of a model of any size (sparse shift-invert
//! Krylov-Schur, `lowest.rs`), and the peaks and notches of a response; the ISO 2631-1
//! whole-body vibration weightings and comfort reactions (`iso2631`); the real descriptor
//! state space of a lossless model (`statespace`).
//!
//! Inputs are [`qcar_model::Model`]s; outputs are plain values. No IO. Frequencies are Hz
//! in every public name that says `_hz`, rad/s (`omega`) inside.

mod band;
mod compare;
mod eigen;
mod frf;
pub mod iso2631;
mod ldlt;
mod lowest;
mod ordering;
mod peaks;
mod pencil;
pub mod ride;
mod solve1d;
mod statespace;
mod tune;

pub use compare::{
    Band, Comparison, RatioPoint, SingularPoint, compare, compare_channels, compare_with,
};
pub use eigen::{
    CANCEL_TOL, DENSE_EIGEN_LIMIT, EigenError, EigenSystem, Mode, NEAR_POLE, NearPair,
    PASSIVITY_TOL, Pole, PoleReport, REFINE_LIMIT, Zero, ZeroReport, channel, check_regular,
    dominant_mass, is_passive, modes, pole_report, pole_shape, pole_shapes, poles, transfer_at,
    zero_report, zeros,
};
pub use frf::{
    ACCURACY_TARGET, BAND_FILL_LIMIT, ENTRY_LIMIT, FrequencyResponse, FrfError, Inaccurate,
    Overflowing, Response, SMALL_MODEL, Solver, SolverKind, SweepOptions, SweepSystem,
    SweepWorkspace, frequency_response, frequency_response_with, max_frequency_hz, output_row,
};
pub use iso2631::{Weighting, comfort_reaction};
pub use lowest::{ANALYZE_LOWEST, LowestPoles, lowest_modes, lowest_poles};
pub use peaks::{
    AXIS_TOL, AxisRoot, COINCIDENT, ChannelResponse, ChannelRoots, Extremum, ExtremumKind,
    REFINE_TOL, SEED_LIMIT, channel_extrema, channel_extrema_seeded, extrema_with_roots,
    find_extrema, refined_extrema, seed_roots,
};
pub use solve1d::{bisect_sign, brent_min, brent_root};
pub use statespace::{StateSpace, StateSpaceError, Triplets, state_space};
pub use tune::{
    TUNE_TOL, TuneError, TuneTarget, Tuned, oscillatory_hz, root_frequencies, tune, tune_measure,
};
