//! Frequency response of every output to every input.
//!
//! With the coordinates split into free (f) and prescribed (p) ones and
//! `Z(w) = K + i w C - w^2 M`, a displacement input solves `Z_ff X_f = -Z_fp e_in` and a
//! force input `Z_ff X_f = F`. `Z_ff` has one sparsity pattern for every frequency (the
//! union of `M`, `C`, `K` and the diagonal), so everything that depends on the pattern is
//! done once in [`SweepSystem::new`]:
//!
//! - a reverse Cuthill-McKee ordering of the pattern; where it makes `Z_ff` narrow-banded
//!   (chains, ladders, tiny models), the sweep uses a banded LU with partial pivoting
//!   ([`crate::band`]) on `M`, `C`, `K` laid out in band storage;
//! - otherwise faer's sparse LU, its symbolic factorisation (with its COLAMD fill-reducing
//!   ordering) built once, the numeric factorisation redone per frequency into buffers
//!   that are reused.
//!
//! A [`SweepWorkspace`] holds every buffer one frequency needs, so the sweep allocates
//! nothing per frequency. The frequencies are split across threads (rayon), one workspace
//! per thread; each frequency's arithmetic is the same whichever thread runs it, so the
//! parallel result is bitwise the serial one.

use crate::band::{self, BandShape};
use crate::ldlt::{LdltWorkspace, SymbolicLdlt};
use crate::ordering;
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::sparse::linalg::lu::{LuSymbolicParams, NumericLu, SymbolicLu, factorize_symbolic_lu};
use faer::sparse::{SparseColMat, SparseColMatRef, SymbolicSparseColMat, Triplet};
use faer::{Conj, Mat, MatMut, Par, c64};
use qcar_model::{InputKind, LinearForm, MatrixKind, Model, OutputKind};
use std::f64::consts::TAU;
use std::sync::{Mutex, OnceLock};

/// The response of one output to one input over a frequency grid.
#[derive(Debug, Clone)]
pub struct Response {
    pub output: String,
    pub input: String,
    pub values: Vec<c64>,
}

#[derive(Debug, Clone)]
pub struct FrequencyResponse {
    pub frequency_hz: Vec<f64>,
    /// Ordered output-major: for each output, one response per input.
    pub responses: Vec<Response>,
    /// Frequencies (Hz) at which `Z_ff` was singular; the responses there are NaN.
    pub singular_hz: Vec<f64>,
    /// Frequencies where iterative refinement could not bring the responses to
    /// [`ACCURACY_TARGET`], with the estimated relative error there (largest over the
    /// responses): the problem is too ill-conditioned at that frequency for double
    /// precision. Empty where every response met the target.
    pub inaccurate: Vec<Inaccurate>,
}

/// A frequency where the responses may be less accurate than [`ACCURACY_TARGET`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inaccurate {
    pub frequency_hz: f64,
    /// The estimated relative error of the worst response there.
    pub relative_error: f64,
}

/// The relative accuracy every response is refined towards; a frequency whose estimated
/// error stays above it is reported in [`FrequencyResponse::inaccurate`].
pub const ACCURACY_TARGET: f64 = 1e-12;

/// Responses (in the equilibrated system, where the inputs have unit size) below this
/// are not estimated: they lie under the tridiagonal solver's flush of decaying values
/// (1e-280) or have decayed through most of the floating-point range, and have no
/// relative accuracy to speak of.
const NEGLIGIBLE: f64 = 1e-250;

/// Refinement stops once the error left is estimated below this: a hundredth of
/// [`ACCURACY_TARGET`], so that one step suffices wherever the first correction is below
/// 1e-7 (the error left is about its square).
const REFINED: f64 = 1e-2 * ACCURACY_TARGET;

/// At most this many refinement steps per frequency (each gains about
/// `-log10(eps * cond)` digits; three reach the target from a condition number of 1e10).
const MAX_REFINEMENT_STEPS: usize = 3;

impl FrequencyResponse {
    pub fn response(&self, output: &str, input: &str) -> Option<&Response> {
        self.responses
            .iter()
            .find(|r| r.output == output && r.input == input)
    }
}

/// What a sweep can fail with (beyond singular frequencies, which are reported in the
/// result).
#[derive(Debug, Clone, PartialEq)]
pub enum FrfError {
    /// faer could not build the symbolic factorisation (out of memory, index overflow).
    Factorisation(String),
}

impl std::fmt::Display for FrfError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FrfError::Factorisation(m) => write!(f, "sparse factorisation failed: {m}"),
        }
    }
}

impl std::error::Error for FrfError {}

/// Which linear solver a sweep is asked to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Solver {
    /// Banded where the reordered `Z_ff` is narrow (see [`BAND_FILL_LIMIT`]), else the
    /// supernodal `L D L^T`.
    #[default]
    Auto,
    /// The banded LU whatever the bandwidth (a dense LU in band storage at worst).
    Banded,
    /// faer's sparse LU.
    SparseLu,
    /// The supernodal complex-symmetric `L D L^T` under faer's AMD order
    /// ([`crate::ldlt`]), with faer's sparse LU for a frequency where a pivot is refused.
    SupernodalLdlt,
}

/// The solver a [`SweepSystem`] chose.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolverKind {
    /// No free coordinate: nothing to solve.
    Empty,
    /// The banded LU, with the bandwidths of `Z_ff` under the reverse Cuthill-McKee order.
    Banded { lower: usize, upper: usize },
    /// faer's sparse LU.
    SparseLu,
    /// The supernodal `L D L^T` (faer's sparse LU at a frequency where it refuses a pivot
    /// or its refined solution misses [`ACCURACY_TARGET`]).
    SupernodalLdlt,
}

/// `Solver::Auto` takes the banded LU when its storage (`n (2 kl + ku + 1)` entries, fill
/// included) is at most this many times the nonzeros of `Z_ff`, which keeps the sweep's
/// memory `O(nnz)`: a chain or ladder qualifies, a 2-D grid of more than a few hundred
/// coordinates does not.
pub const BAND_FILL_LIMIT: usize = 8;

/// `Solver::Auto` takes the banded LU for models with at most this many free coordinates
/// whatever their bandwidth: a dense LU of that size beats the sparse machinery.
pub const SMALL_MODEL: usize = 64;

/// Frequencies the tridiagonal solver takes at once.
const PAIR: usize = 2;

/// `M`, `C`, `K`'s free-free block in band storage under a bandwidth-reducing order.
#[derive(Debug)]
struct Band {
    shape: BandShape,
    /// `M`, `C`, `K` on the band, column-major, `kl + ku + 1` entries per column.
    mass: Vec<f64>,
    damping: Vec<f64>,
    stiffness: Vec<c64>,
}

/// `M`, `C`, `K`'s free-free block on one fixed sparse pattern, and its symbolic LU.
#[derive(Debug)]
struct Sparse {
    pattern: SymbolicSparseColMat<usize>,
    mass: Vec<f64>,
    damping: Vec<f64>,
    stiffness: Vec<c64>,
    symbolic: SymbolicLu<usize>,
}

/// `M`, `C`, `K`'s free-free block under the fill-reducing order, on the full (both
/// triangles) pattern of `P Z_ff P^T`, and the supernodal analysis of that pattern.
#[derive(Debug)]
struct Supernodal {
    symbolic: SymbolicLdlt,
    /// The pattern in the engine's order (the fallback LU factors the whole of it).
    pattern: SymbolicSparseColMat<usize>,
    mass: Vec<f64>,
    damping: Vec<f64>,
    stiffness: Vec<c64>,
    /// Per entry of `pattern`: its position in the factor's values for the lower triangle,
    /// `usize::MAX` for the upper one (the matrix is symmetric).
    target: Vec<usize>,
    /// faer's symbolic LU of `pattern`, built the first time a frequency needs it.
    fallback: OnceLock<Option<SymbolicLu<usize>>>,
}

#[derive(Debug)]
enum Engine {
    Empty,
    Band(Band),
    Sparse(Sparse),
    Supernodal(Box<Supernodal>),
}

/// One free row of an input's right-hand side: `w^2 m - i w c - k` for a displacement
/// input (column `coord` of `-Z`), the constant `-k` for a force input.
#[derive(Debug, Clone, Copy)]
struct RhsEntry {
    /// The row in the engine's order.
    row: usize,
    mass: f64,
    damping: f64,
    stiffness: c64,
}

/// What multiplies an output's form: 1, `i w`, `-w^2`, or an element's impedance.
#[derive(Debug, Clone, Copy)]
enum Gain {
    One,
    Velocity,
    Acceleration,
    Element(usize),
}

/// An output's form split into its free terms (rows in the engine's order) and its
/// prescribed terms (coordinate indices).
#[derive(Debug)]
struct OutputEval {
    /// `c_i D_i / sigma`: the free coefficients in the scaled variables, normalised.
    free: Vec<(usize, f64)>,
    prescribed: Vec<(usize, f64)>,
    gain: Gain,
    /// The power of two the free coefficients were divided by (`sigma rho_j` brings the
    /// sum back to the input's units in one exact factor, without passing through a
    /// scale that could underflow).
    sigma: f64,
}

/// Everything about the sweep that does not depend on frequency.
#[derive(Debug)]
pub struct SweepSystem<'m> {
    model: &'m Model,
    engine: Engine,
    /// `order[new] = old` for the engine's rows (the identity for the sparse LU).
    order: Vec<usize>,
    rhs: Vec<Vec<RhsEntry>>,
    /// The coordinate each input prescribes (`None` for a force input).
    input_coord: Vec<Option<usize>>,
    outputs: Vec<OutputEval>,
    /// The equilibration: the engine solves `(D Z D) y = D b / rho_j` for `y` with `D`
    /// a diagonal of powers of two, one per free coordinate (engine order), and `x =
    /// rho_j D y` (see [`equilibration`]).
    scale: Vec<f64>,
    /// `rho_j`, one per input (a power of two).
    rho: Vec<f64>,
    /// The element forms in the engine's scaled variables, for the refinement's residual;
    /// `None` where the sweep does not refine (the fast tridiagonal path).
    refiner: Option<Refiner>,
    /// Whether the tridiagonal fast path (no stored `L`, no refinement) is used.
    fast_tridiagonal: bool,
    /// What [`SweepSystem::rough_response`] needs (small refined chains only).
    rough: Option<RoughBounds>,
}

/// Models of at most this many free coordinates (chains: the tridiagonal solver) offer
/// [`SweepSystem::rough_response`], the unrefined solve with an error bound.
pub const ROUGH_LIMIT: usize = 64;

/// The sizes behind the rounding of a small chain's assembled `Z_ff(w)` and right-hand
/// sides, for the error bound of [`SweepSystem::rough_response`]: per band entry (the
/// tridiagonal layout of [`Band`]) and per input and free row, the sums over the elements
/// of `|z_e d'_a d'_b|` for each matrix (the stiffness's `|k| (1 + |loss|)`), in the
/// scaled variables; and `gamma`, the relative rounding that covers assembling, forming
/// and the residual's own arithmetic.
#[derive(Debug)]
struct RoughBounds {
    mass: Vec<f64>,
    damping: Vec<f64>,
    stiffness: Vec<f64>,
    /// Per input: `[mass, damping, stiffness]` per free row (engine order).
    rhs: Vec<Vec<[f64; 3]>>,
    gamma: f64,
}

/// One element in the engine's scaled variables: its terms are
/// `Refiner::terms[start..end]`.
#[derive(Debug)]
struct ResidualElement {
    matrix: MatrixKind,
    coefficient: f64,
    /// `coefficient * loss` for a spring.
    coefficient_loss: f64,
    start: usize,
    end: usize,
    /// Every coefficient of the scaled form is a power of two (a difference of two
    /// coordinates, a mass on its own one): its products are exact in plain `f64`.
    exact: bool,
}

/// Where a term of a scaled element form sits.
#[derive(Debug, Clone, Copy)]
enum Term {
    /// A free coordinate: its row in the engine's order.
    Free(usize),
    /// A prescribed coordinate (index into `Model::coords`).
    Prescribed(usize),
}

/// What the accurate residual `r = D b / rho - (D Z D) y` needs: every element as
/// `z_e d'_e d'_e^T` with the scaled form `d'_e = D d_e`, and each force input's scaled
/// load.
#[derive(Debug)]
struct Refiner {
    /// The elements the groups below do not hold.
    elements: Vec<ResidualElement>,
    terms: Vec<(Term, f64)>,
    /// The exact elements of one or two free terms and no prescribed one (every element
    /// of a chain but the few at its ends), by matrix, in structure-of-arrays form.
    groups: [Group; 3],
    /// Per input: the rows (engine order) and values of `D f / rho_j` for a force input.
    loads: Vec<Vec<(usize, f64)>>,
    /// The tridiagonal engine's exact elements of one or two neighbouring free terms, in
    /// row order, for the one-pass residual ([`Chain`]); `groups` are then empty.
    chain: Option<Chain>,
}

/// The exact elements of a tridiagonal system (every element of a chain but the few at
/// its ends), sorted by their first row, with `b = a + 1` for two terms and `b = a`,
/// `cb = 0` for one, in structure-of-arrays form. Every force then lands on the row being
/// finished or the next one, so the residual is one pass down the chain with both rows'
/// compensated sums in registers, every element's force formed once, and no array of
/// accumulators: the elements of [`Refiner::elements`] and the loads (a few rows at the
/// ends) are summed first into `extra_rows`' accumulators, which start their rows' sums.
/// Frequencies are taken `K` at a time, reading the element data once for all of them.
#[derive(Debug, Default)]
struct Chain {
    a: Vec<u32>,
    b: Vec<u32>,
    ca: Vec<f64>,
    cb: Vec<f64>,
    coefficient: Vec<f64>,
    /// `coefficient * loss` (0 but for a stiffness).
    loss: Vec<f64>,
    /// The element's matrix: 0 stiffness, 1 damping, 2 mass.
    kind: Vec<u8>,
    /// Sorted: every free row a term of [`Refiner::elements`] or a load touches.
    extra_rows: Vec<usize>,
}

impl Chain {
    /// The accumulator of an extra row.
    #[inline]
    fn slot(&self, row: usize) -> usize {
        self.extra_rows.binary_search(&row).unwrap_or(0)
    }

    /// `out_k = acc_k - Z' y_k` for `K` frequencies: `acc` holds each frequency's sums of
    /// the extra rows (`extra_rows.len()` each, in turn), `y` and `out` one column each.
    /// Every element's force `z_e (d'_e . y)` is rounded once and subtracted from its rows'
    /// sums in Sum2 form, as [`Group::subtract_forces`] does; each frequency's arithmetic is
    /// the same whatever `K`.
    // (The row index `i` walks the elements, the frequencies' columns and the sums at once.)
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn residual<const K: usize>(
        &self,
        omegas: [f64; K],
        acc: &[CDd],
        y: [&[c64]; K],
        out: &mut [&mut [c64]; K],
    ) {
        #[inline(always)]
        fn sub(acc: &mut CDd, c: f64, f: c64) {
            let (s, e) = two_sum(acc.re.hi, -c * f.re);
            acc.re.hi = s;
            acc.re.lo += e;
            let (s, e) = two_sum(acc.im.hi, -c * f.im);
            acc.im.hi = s;
            acc.im.lo += e;
        }
        let n = out[0].len();
        if n == 0 {
            return;
        }
        let ne = self.extra_rows.len();
        let w2 = omegas.map(|w| w * w);
        let m = self.a.len();
        let (a, b, ca, cb) = (&self.a[..m], &self.b[..m], &self.ca[..m], &self.cb[..m]);
        let (coefficient, loss, kind) = (&self.coefficient[..m], &self.loss[..m], &self.kind[..m]);
        let mut slot = 0usize;
        let start = |row: usize, slot: &mut usize| -> [CDd; K] {
            if *slot < ne && self.extra_rows[*slot] == row {
                let s = *slot;
                *slot += 1;
                std::array::from_fn(|k| acc[k * ne + s])
            } else {
                [CDd::default(); K]
            }
        };
        let mut cur = start(0, &mut slot);
        let mut e = 0usize;
        for i in 0..n {
            let mut next = if i + 1 < n {
                start(i + 1, &mut slot)
            } else {
                [CDd::default(); K]
            };
            while e < m && a[e] as usize == i {
                let (ra, rb) = (i, b[e] as usize);
                let (c, l) = (coefficient[e], loss[e]);
                for k in 0..K {
                    let z = match kind[e] {
                        0 => c64::new(c, l),
                        1 => c64::new(0.0, omegas[k] * c),
                        _ => c64::new(-w2[k] * c, 0.0),
                    };
                    let f = (y[k][ra] * ca[e] + y[k][rb] * cb[e]) * z;
                    sub(&mut cur[k], ca[e], f);
                    if rb != ra {
                        sub(&mut next[k], cb[e], f);
                    }
                }
                e += 1;
            }
            for k in 0..K {
                let s = &cur[k];
                out[k][i] = c64::new(s.re.hi + s.re.lo, s.im.hi + s.im.lo);
            }
            cur = next;
        }
    }
}

/// Exact elements of one matrix with one or two free terms (`d' = ca e_a + cb e_b`, `cb`
/// zero and `b = a` for one term) and their coefficients, in structure-of-arrays form, so
/// that the residual is one pass over plain arrays, with no per-term dispatch. `u32`
/// rows: 16 bytes an element less than `usize` (a model of more than 4e9 free
/// coordinates keeps every element in [`Refiner::elements`]).
#[derive(Debug, Default)]
struct Group {
    a: Vec<u32>,
    b: Vec<u32>,
    ca: Vec<f64>,
    cb: Vec<f64>,
    coefficient: Vec<f64>,
    /// `coefficient * loss` (stiffness only).
    loss: Vec<f64>,
}

impl Group {
    /// Every element's force `z_e (d'_e . y)` subtracted from the accumulators, each
    /// force rounded once (its form's coefficients are powers of two, so `d'_e . y` is
    /// rounded once too), the sums kept compensated (`hi`, `lo`: Ogita, Rump and Oishi's
    /// Sum2, as accurate as a double-double sum for these few terms a row and half its
    /// cost: no renormalisation per term). The residual is then exact for element data
    /// perturbed by a few eps each, as with the per-term double-double sums before.
    #[inline(always)]
    fn subtract_forces(&self, y: &[c64], acc: &mut [CDd], z: impl Fn(usize) -> c64) {
        #[inline(always)]
        fn sub(acc: &mut CDd, c: f64, f: c64) {
            let (s, e) = two_sum(acc.re.hi, -c * f.re);
            acc.re.hi = s;
            acc.re.lo += e;
            let (s, e) = two_sum(acc.im.hi, -c * f.im);
            acc.im.hi = s;
            acc.im.lo += e;
        }
        let n = self.a.len();
        let (b, ca, cb) = (&self.b[..n], &self.ca[..n], &self.cb[..n]);
        let force = |e: usize, a: usize, b: usize| (y[a] * ca[e] + y[b] * cb[e]) * z(e);
        // Two passes, one per end: along a chain element `e + 1` starts on the row where
        // `e` ends, and one pass over both ends would make every update wait for the
        // previous one (a latency chain through memory); the force is formed twice, the
        // same way, so each end gets exactly the same value.
        for (e, &a) in self.a.iter().enumerate() {
            let (a, b) = (a as usize, b[e] as usize);
            sub(&mut acc[a], ca[e], force(e, a, b));
        }
        for (e, &a) in self.a.iter().enumerate() {
            if cb[e] != 0.0 {
                let (a, b) = (a as usize, b[e] as usize);
                sub(&mut acc[b], cb[e], force(e, a, b));
            }
        }
    }
}

/// The buffers one frequency needs: the factor storage, pivots and solutions. One per
/// thread; reused from frequency to frequency.
pub struct SweepWorkspace {
    /// Band factor storage, or the values of `Z_ff` on the sparse pattern.
    values: Vec<c64>,
    /// The supernodal factor's values and scratch.
    factor: Vec<c64>,
    ldlt: Option<LdltWorkspace>,
    /// Whether `stack` is large enough for the sparse LU (the supernodal engine's
    /// fallback sizes it the first time it runs).
    lu_scratch_ready: bool,
    ipiv: Vec<usize>,
    /// The refined tridiagonal solver's row interchanges.
    swaps: Vec<bool>,
    diag_inv: Vec<c64>,
    numeric: NumericLu<usize, c64>,
    stack: MemBuffer,
    /// The solutions, one column of `n_free` per input, in the engine's order.
    x: Vec<c64>,
    /// The refinement's residuals and corrections (same layout as `x`), and one column
    /// of double-double accumulators.
    residual: Vec<c64>,
    accumulator: Vec<CDd>,
    /// [`SweepSystem::rough_response`]'s columns: the input's and one per free term of
    /// the output (the largest output's count), two frequencies' worth.
    rough: Vec<c64>,
    /// The estimated relative error of the last frequency solved (0 where the sweep does
    /// not refine).
    error: f64,
    /// The same for the two frequencies of the last [`SweepSystem::responses_pair_into`].
    pair_error: [f64; PAIR],
}

impl SweepWorkspace {
    /// The estimated relative error of the responses of the last frequency solved with
    /// this workspace (the last refinement step's relative change; 0 where the sweep
    /// does not refine).
    pub fn error(&self) -> f64 {
        self.error
    }
}

impl std::fmt::Debug for SweepWorkspace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SweepWorkspace")
            .field("values", &self.values.len())
            .field("x", &self.x.len())
            .finish_non_exhaustive()
    }
}

fn factorisation_error(e: impl std::fmt::Debug) -> FrfError {
    FrfError::Factorisation(format!("{e:?}"))
}

impl<'m> SweepSystem<'m> {
    pub fn new(model: &'m Model) -> Result<Self, FrfError> {
        Self::with_solver(model, Solver::Auto)
    }

    /// As [`SweepSystem::new`], with the solver chosen by the caller.
    pub fn with_solver(model: &'m Model, solver: Solver) -> Result<Self, FrfError> {
        let nf = model.n_free;
        let pattern = free_pattern(model)?;
        // `D` over every coordinate, in the model's order.
        let coord_scale = equilibration(model);
        let (engine, order) = if nf == 0 {
            (Engine::Empty, Vec::new())
        } else {
            let col_ptr = pattern.col_ptr();
            let row_idx = pattern.row_idx();
            let order = match solver {
                Solver::SparseLu => None,
                // A chain's order is a walk along it (`O(n)`, the same order as RCM's).
                _ => Some(
                    ordering::path_order(nf, col_ptr, row_idx).unwrap_or_else(|| {
                        ordering::reverse_cuthill_mckee(&ordering::Graph::from_pattern(
                            nf, col_ptr, row_idx,
                        ))
                    }),
                ),
            };
            let banded = order.as_ref().and_then(|order| {
                let inverse = invert(order);
                let (kl, ku) = ordering::bandwidths(nf, col_ptr, row_idx, &inverse);
                let shape = BandShape { n: nf, kl, ku };
                let narrow = nf <= SMALL_MODEL
                    || shape.len() <= BAND_FILL_LIMIT.saturating_mul(row_idx.len());
                (solver == Solver::Banded || (solver == Solver::Auto && narrow))
                    .then(|| band_values(model, shape, &inverse, &coord_scale))
            });
            let supernodal = match (&banded, solver) {
                (None, Solver::Auto | Solver::SupernodalLdlt) => {
                    supernodal(model, &pattern, &coord_scale)
                }
                _ => None,
            };
            match (banded, order, supernodal) {
                (Some(band), Some(order), _) => (Engine::Band(band), order),
                (None, _, Some((engine, order))) => (Engine::Supernodal(Box::new(engine)), order),
                _ => {
                    let symbolic =
                        factorize_symbolic_lu(pattern.as_ref(), LuSymbolicParams::default())
                            .map_err(factorisation_error)?;
                    let m = &model.matrices;
                    let sparse = Sparse {
                        mass: align(&pattern, m.mass.as_ref(), &coord_scale),
                        damping: align(&pattern, m.damping.as_ref(), &coord_scale),
                        stiffness: align(&pattern, m.stiffness.as_ref(), &coord_scale),
                        pattern,
                        symbolic,
                    };
                    (Engine::Sparse(sparse), (0..nf).collect())
                }
            }
        };
        let inverse = invert(&order);
        // One solve per independent input and one per delayed input: the delayed paths
        // are added to their sources' responses in `outputs_into`.
        let columns = input_columns(model);
        let rho: Vec<f64> = columns
            .iter()
            .map(|kind| input_scale(kind, &coord_scale))
            .collect();
        let rhs = columns
            .iter()
            .zip(&rho)
            .map(|(kind, &rho)| rhs_entries(model, kind, &inverse, &coord_scale, rho))
            .collect();
        let input_coord = columns
            .iter()
            .map(|kind| match kind {
                InputKind::Displacement { coord } => Some(*coord),
                InputKind::Force { .. } => None,
            })
            .collect();
        let outputs = model
            .outputs
            .iter()
            .map(|output| output_eval(model, output, &inverse, &coord_scale))
            .collect();
        let scale: Vec<f64> = order.iter().map(|&old| coord_scale[old]).collect();
        let tridiagonal = matches!(&engine, Engine::Band(b) if b.shape.is_tridiagonal());
        // Every sweep with something to compute is refined; only a chain with no input or
        // no output keeps the unrefined two-frequency tridiagonal path.
        let refiner = (nf > 0 && !model.inputs.is_empty() && !model.outputs.is_empty())
            .then(|| refiner(model, &columns, &inverse, &coord_scale, &rho, tridiagonal));
        let fast_tridiagonal = tridiagonal && refiner.is_none();
        let rough = (tridiagonal && refiner.is_some() && nf <= ROUGH_LIMIT)
            .then(|| rough_bounds(model, &columns, &inverse, &coord_scale))
            .flatten();
        Ok(SweepSystem {
            model,
            engine,
            order,
            rhs,
            input_coord,
            outputs,
            scale,
            rho,
            refiner,
            fast_tridiagonal,
            rough,
        })
    }

    /// The solver this system uses.
    pub fn solver(&self) -> SolverKind {
        match &self.engine {
            Engine::Empty => SolverKind::Empty,
            Engine::Band(b) => SolverKind::Banded {
                lower: b.shape.kl,
                upper: b.shape.ku,
            },
            Engine::Sparse(_) => SolverKind::SparseLu,
            Engine::Supernodal(_) => SolverKind::SupernodalLdlt,
        }
    }

    /// The number of responses at one frequency: outputs times inputs.
    pub fn n_responses(&self) -> usize {
        self.model.outputs.len() * self.model.inputs.len()
    }

    /// Fresh buffers for [`SweepSystem::responses_into`].
    pub fn workspace(&self) -> SweepWorkspace {
        self.workspace_with(Vec::new())
    }

    fn workspace_with(&self, mut values: Vec<c64>) -> SweepWorkspace {
        let nf = self.model.n_free;
        let zero = c64::new(0.0, 0.0);
        let (len, stack) = match &self.engine {
            Engine::Empty => (0, StackReq::EMPTY),
            // The tridiagonal solver keeps `U` in three vectors and needs no pivot list; it
            // solves two frequencies at a time.
            Engine::Band(_) if self.fast_tridiagonal => (3 * nf * PAIR, StackReq::EMPTY),
            // The refined tridiagonal solver keeps `L` too (two frequencies at a time).
            Engine::Band(b) if b.shape.is_tridiagonal() => (4 * nf * PAIR, StackReq::EMPTY),
            Engine::Band(b) => (b.shape.len(), StackReq::EMPTY),
            Engine::Sparse(s) => (
                s.pattern.row_idx().len(),
                s.symbolic
                    .factorize_numeric_lu_scratch::<c64>(Par::Seq, Default::default())
                    .or(s
                        .symbolic
                        .solve_in_place_scratch::<c64>(self.rhs.len(), Par::Seq)),
            ),
            // The fallback LU's scratch is allocated the first time it runs.
            Engine::Supernodal(s) => (s.pattern.row_idx().len(), StackReq::EMPTY),
        };
        values.resize(len, zero);
        let pivots = match &self.engine {
            Engine::Band(b) if !b.shape.is_tridiagonal() => nf,
            _ => 0,
        };
        let swaps = match &self.engine {
            Engine::Band(b) if b.shape.is_tridiagonal() && !self.fast_tridiagonal => nf * PAIR,
            _ => 0,
        };
        let refine = self.refiner.is_some();
        let (factor, ldlt) = match &self.engine {
            Engine::Supernodal(s) => (
                vec![zero; s.symbolic.len_values()],
                Some(s.symbolic.workspace()),
            ),
            _ => (Vec::new(), None),
        };
        SweepWorkspace {
            factor,
            ldlt,
            lu_scratch_ready: !matches!(self.engine, Engine::Supernodal(_)),
            values,
            ipiv: vec![0; pivots],
            swaps: vec![false; swaps],
            diag_inv: vec![zero; pivots],
            numeric: NumericLu::new(),
            stack: MemBuffer::new(stack),
            x: vec![zero; nf * self.rhs.len() * self.batch()],
            residual: if refine {
                vec![zero; nf * self.rhs.len() * self.batch()]
            } else {
                Vec::new()
            },
            // The chain residual sums only its extra rows' elements in memory (two
            // frequencies at a time); the others one column of sums.
            accumulator: match &self.refiner {
                Some(Refiner {
                    chain: Some(chain), ..
                }) => vec![CDd::default(); chain.extra_rows.len() * PAIR],
                Some(_) => vec![CDd::default(); nf],
                None => Vec::new(),
            },
            rough: match &self.rough {
                Some(_) => {
                    let terms = self.outputs.iter().map(|o| o.free.len()).max().unwrap_or(0);
                    vec![zero; nf * (1 + terms) * PAIR]
                }
                None => Vec::new(),
            },
            error: 0.0,
            pair_error: [0.0; PAIR],
        }
    }

    /// How many frequencies one solve takes: two for the tridiagonal solver, else one.
    fn batch(&self) -> usize {
        if self.is_tridiagonal() { PAIR } else { 1 }
    }

    fn is_tridiagonal(&self) -> bool {
        matches!(&self.engine, Engine::Band(b) if b.shape.is_tridiagonal())
    }

    /// Whether the sweep refines its solutions (every sweep with an input and an output).
    pub fn refines(&self) -> bool {
        self.refiner.is_some()
    }

    /// Solves `Z_ff(w) X = B` for every input into `ws.x` (scaled: see
    /// [`SweepSystem::scale`]), refined where the system refines; `false` if `Z_ff` is
    /// singular at `omega` (a zero pivot or a non-finite solution). The estimated
    /// relative error is left in `ws.error`.
    fn solve_into(&self, omega: f64, ws: &mut SweepWorkspace) -> bool {
        let nf = self.model.n_free;
        let n_in = self.rhs.len();
        let w2 = omega * omega;
        ws.error = 0.0;
        match &self.engine {
            Engine::Empty => true,
            Engine::Band(b) if self.fast_tridiagonal => {
                // A chain: the tridiagonal solver, in one pass with the right-hand sides,
                // forming Z(w)'s entries as it goes.
                let z = |t: usize| b.stiffness[t] + c64::new(-w2 * b.mass[t], omega * b.damping[t]);
                let x = &mut ws.x[..nf * n_in];
                self.load_rhs(omega, x);
                band::solve_tridiagonal(nf, z, &mut ws.values, x, n_in)
            }
            Engine::Band(b) if b.shape.is_tridiagonal() => {
                // A chain, refined: the same elimination, keeping `L` for the corrections.
                let z = |t: usize| b.stiffness[t] + c64::new(-w2 * b.mass[t], omega * b.damping[t]);
                // (The workspace holds two frequencies' columns: this uses the first.)
                let x = &mut ws.x[..nf * n_in];
                self.load_rhs(omega, x);
                if !band::solve_tridiagonal_keep(nf, z, &mut ws.values, &mut ws.swaps, x, n_in) {
                    return false;
                }
                let (values, swaps) = (&ws.values, &ws.swaps);
                let solve = |v: &mut [c64]| band::tridiagonal_resolve(nf, values, swaps, v, n_in);
                if let Some(refiner) = &self.refiner {
                    ws.error = self.refine(
                        refiner,
                        omega,
                        x,
                        &mut ws.residual[..nf * n_in],
                        &mut ws.accumulator,
                        solve,
                    );
                }
                true
            }
            Engine::Band(b) => {
                let shape = b.shape;
                fill_band(b, omega, &mut ws.values);
                if !band::factor(shape, &mut ws.values, &mut ws.ipiv, &mut ws.diag_inv) {
                    return false;
                }
                self.load_rhs(omega, &mut ws.x);
                let (values, ipiv, diag_inv) = (&ws.values, &ws.ipiv, &ws.diag_inv);
                let solve = |v: &mut [c64]| {
                    for col in v.chunks_exact_mut(nf) {
                        band::solve(shape, values, ipiv, diag_inv, col);
                    }
                };
                self.solve_refined(
                    omega,
                    &mut ws.x,
                    &mut ws.residual,
                    &mut ws.accumulator,
                    &mut ws.error,
                    solve,
                )
            }
            Engine::Sparse(s) => {
                for (k, z) in ws.values.iter_mut().enumerate() {
                    *z = s.stiffness[k] + c64::new(-w2 * s.mass[k], omega * s.damping[k]);
                }
                self.sparse_lu_solve(&s.pattern, &s.symbolic, omega, ws)
            }
            Engine::Supernodal(s) => {
                for (k, z) in ws.values.iter_mut().enumerate() {
                    *z = s.stiffness[k] + c64::new(-w2 * s.mass[k], omega * s.damping[k]);
                }
                if self.supernodal_solve(s, omega, ws) {
                    return true;
                }
                // A refused pivot, a non-finite solution or a refined error above the
                // target: the pivoting LU decides this frequency (singular or not).
                let Some(symbolic) = s
                    .fallback
                    .get_or_init(|| {
                        factorize_symbolic_lu(s.pattern.as_ref(), LuSymbolicParams::default()).ok()
                    })
                    .as_ref()
                else {
                    return false;
                };
                if !ws.lu_scratch_ready {
                    ws.stack = MemBuffer::new(
                        symbolic
                            .factorize_numeric_lu_scratch::<c64>(Par::Seq, Default::default())
                            .or(symbolic.solve_in_place_scratch::<c64>(n_in, Par::Seq)),
                    );
                    ws.lu_scratch_ready = true;
                }
                ws.error = 0.0;
                self.sparse_lu_solve(&s.pattern, symbolic, omega, ws)
            }
        }
    }

    /// The supernodal `L D L^T` solve of `ws.values` (refined); `false` where a pivot was
    /// refused, the solution is not finite or the refined error misses
    /// [`ACCURACY_TARGET`].
    fn supernodal_solve(&self, s: &Supernodal, omega: f64, ws: &mut SweepWorkspace) -> bool {
        let zero = c64::new(0.0, 0.0);
        ws.factor.fill(zero);
        for (&t, &z) in s.target.iter().zip(&ws.values) {
            if t != usize::MAX {
                ws.factor[t] += z;
            }
        }
        let Some(scratch) = ws.ldlt.as_mut() else {
            return false;
        };
        if !s.symbolic.factor(&mut ws.factor, scratch) {
            return false;
        }
        self.load_rhs(omega, &mut ws.x);
        let factor = &ws.factor;
        let solve = |v: &mut [c64]| s.symbolic.solve(factor, v);
        self.solve_refined(
            omega,
            &mut ws.x,
            &mut ws.residual,
            &mut ws.accumulator,
            &mut ws.error,
            solve,
        ) && !(self.refiner.is_some() && (ws.error.is_nan() || ws.error > ACCURACY_TARGET))
    }

    /// faer's sparse LU solve of `ws.values` on `pattern` (refined).
    fn sparse_lu_solve(
        &self,
        pattern: &SymbolicSparseColMat<usize>,
        symbolic: &SymbolicLu<usize>,
        omega: f64,
        ws: &mut SweepWorkspace,
    ) -> bool {
        let nf = self.model.n_free;
        let n_in = self.rhs.len();
        let a = SparseColMatRef::new(pattern.as_ref(), &ws.values);
        let stack = MemStack::new(&mut ws.stack);
        let Ok(lu) =
            symbolic.factorize_numeric_lu(&mut ws.numeric, a, Par::Seq, stack, Default::default())
        else {
            return false;
        };
        self.load_rhs(omega, &mut ws.x);
        if n_in == 0 {
            return true;
        }
        let solve = |v: &mut [c64]| {
            let v = MatMut::from_column_major_slice_mut(v, nf, n_in);
            lu.solve_in_place_with_conj(Conj::No, v, Par::Seq, &mut *stack);
        };
        self.solve_refined(
            omega,
            &mut ws.x,
            &mut ws.residual,
            &mut ws.accumulator,
            &mut ws.error,
            solve,
        )
    }

    /// Solves into `x` with `solve` (an engine's factor), then refines `x` where the
    /// system refines, leaving the estimated error in `error`; `false` if the solution is
    /// not finite (a singular `Z_ff`).
    fn solve_refined(
        &self,
        omega: f64,
        x: &mut [c64],
        residual: &mut [c64],
        accumulator: &mut [CDd],
        error: &mut f64,
        mut solve: impl FnMut(&mut [c64]),
    ) -> bool {
        solve(x);
        if !all_finite(x) {
            return false;
        }
        if let Some(refiner) = &self.refiner {
            *error = self.refine(refiner, omega, x, residual, accumulator, solve);
        }
        true
    }

    /// Iterative refinement of the scaled solutions `y` (every input's column): the
    /// residual `r = b' - Z' y` from the element forms in double-double arithmetic (see
    /// [`Refiner`]), the correction `Z' dy = r` from the existing factors, `y += dy`;
    /// repeated while the error left is estimated above [`REFINED`] and the corrections
    /// shrink. Returns the estimate of the remaining relative error of the responses.
    fn refine(
        &self,
        refiner: &Refiner,
        omega: f64,
        y: &mut [c64],
        residual: &mut [c64],
        accumulator: &mut [CDd],
        mut solve: impl FnMut(&mut [c64]),
    ) -> f64 {
        // The error before the first step is taken as 1 (relative); each step's
        // correction `c` measures the error it removed, and the steps contract by about
        // `c / previous`, so the error left is about `c * min(1, c / previous)`.
        let mut previous = 1.0f64;
        let mut left = f64::INFINITY;
        for _ in 0..MAX_REFINEMENT_STEPS {
            self.residual(refiner, omega, y, residual, accumulator);
            solve(residual);
            if !all_finite(residual) {
                return left;
            }
            let change = self.correction_size(y, residual);
            for (v, d) in y.iter_mut().zip(residual.iter()) {
                *v += *d;
            }
            left = change * (change / previous).min(1.0);
            if left <= REFINED || change > 0.5 * previous {
                // Converged, or no longer converging (the estimate stays).
                break;
            }
            previous = change;
        }
        left.max(self.evaluation_error(y))
    }

    /// The rounding error of evaluating the outputs from `y`, relative: about
    /// `eps * sum |c_i x_i| / |T|`, large where an output is a near-cancellation (a
    /// difference of two nearly equal displacements, a notch of a sum).
    fn evaluation_error(&self, y: &[c64]) -> f64 {
        let nf = self.model.n_free;
        let mut worst = 0.0f64;
        for (j, y) in y.chunks_exact(nf).enumerate() {
            for eval in &self.outputs {
                let (mut value, mut size) = (c64::new(0.0, 0.0), 0.0);
                for &(row, c) in &eval.free {
                    value += y[row] * c;
                    size += modulus(y[row]) * c.abs();
                }
                if let Some(p) = self.input_coord[j] {
                    for &(i, c) in &eval.prescribed {
                        if i == p {
                            let c = c / (eval.sigma * self.rho[j]);
                            value += c64::new(c, 0.0);
                            size += c.abs();
                        }
                    }
                }
                let terms = eval.free.len() + eval.prescribed.len();
                let v = modulus(value);
                if terms > 1 && size >= NEGLIGIBLE {
                    worst = worst.max(f64::EPSILON * size / v.max(NEGLIGIBLE));
                }
            }
        }
        worst
    }

    /// `b' - Z' y` for every input's column into `out`, accurately: each element's
    /// `d'^T y`, its force `z_e d'^T y` and the sums over a row's elements are formed in
    /// double-double arithmetic and rounded once at the end. The residual must come from
    /// the elements, not from the assembled `Z'`: assembling `k_stiff + k_soft` into one
    /// diagonal entry has already rounded away the soft spring's low digits (a stiffness
    /// ratio of 1e8 leaves it 8 digits), which no residual of the assembled matrix can
    /// bring back; the element forms still hold them exactly.
    fn residual(
        &self,
        refiner: &Refiner,
        omega: f64,
        y: &[c64],
        out: &mut [c64],
        accumulator: &mut [CDd],
    ) {
        if let Some(chain) = &refiner.chain {
            self.chain_residual::<1>(refiner, chain, [omega], [y], [out], accumulator);
            return;
        }
        let nf = self.model.n_free;
        let w2 = omega * omega;
        for (j, (y, out)) in y.chunks_exact(nf).zip(out.chunks_exact_mut(nf)).enumerate() {
            accumulator.fill(CDd::default());
            let [stiffness, damping, mass] = &refiner.groups;
            for &(row, v) in &refiner.loads[j] {
                accumulator[row].re = accumulator[row].re.add_f64(v);
            }
            stiffness.subtract_forces(y, accumulator, |e| {
                c64::new(stiffness.coefficient[e], stiffness.loss[e])
            });
            damping.subtract_forces(y, accumulator, |e| {
                c64::new(0.0, omega * damping.coefficient[e])
            });
            mass.subtract_forces(y, accumulator, |e| c64::new(-w2 * mass.coefficient[e], 0.0));
            self.subtract_element_forces(refiner, j, omega, y, accumulator, |row| row);
            for (o, a) in out.iter_mut().zip(accumulator.iter()) {
                *o = c64::new(a.re.hi + a.re.lo, a.im.hi + a.im.lo);
            }
        }
    }

    /// [`SweepSystem::residual`] of a tridiagonal system for `K` frequencies in one pass
    /// ([`Chain::residual`]); `accumulator` holds `K` sums per extra row.
    fn chain_residual<const K: usize>(
        &self,
        refiner: &Refiner,
        chain: &Chain,
        omegas: [f64; K],
        y: [&[c64]; K],
        out: [&mut [c64]; K],
        accumulator: &mut [CDd],
    ) {
        let nf = self.model.n_free;
        let ne = chain.extra_rows.len();
        let mut out = out;
        for j in 0..self.rhs.len() {
            let col = j * nf..(j + 1) * nf;
            for k in 0..K {
                let acc = &mut accumulator[k * ne..(k + 1) * ne];
                acc.fill(CDd::default());
                for &(row, v) in &refiner.loads[j] {
                    let s = chain.slot(row);
                    acc[s].re = acc[s].re.add_f64(v);
                }
                let slot = |row| chain.slot(row);
                self.subtract_element_forces(refiner, j, omegas[k], &y[k][col.clone()], acc, slot);
            }
            let mut cols = out.each_mut().map(|o| &mut o[col.clone()]);
            chain.residual::<K>(
                omegas,
                &accumulator[..K * ne],
                y.map(|y| &y[col.clone()]),
                &mut cols,
            );
        }
    }

    /// The forces of [`Refiner::elements`] on input `j`'s column `y` subtracted from the
    /// double-double sums `accumulator[index(row)]`.
    fn subtract_element_forces(
        &self,
        refiner: &Refiner,
        j: usize,
        omega: f64,
        y: &[c64],
        accumulator: &mut [CDd],
        index: impl Fn(usize) -> usize,
    ) {
        let w2 = omega * omega;
        let input = self.input_coord[j];
        for e in &refiner.elements {
            let terms = &refiner.terms[e.start..e.end];
            if e.exact {
                // A form of powers of two (a coordinate, a difference of two): its
                // products are exact, so `d' . y` and the force `z_e d' . y` are each
                // rounded once, i.e. exact for a coefficient off by at most 2 eps
                // relative. The sum over a row's elements, where the cancellation is,
                // stays double-double. The residual is then exact for element data
                // perturbed by 2 eps each, and the refined responses are as accurate
                // as that perturbation allows (the element data's own conditioning,
                // not the assembled matrix's), at a fifth of the full cost.
                let mut t = c64::new(0.0, 0.0);
                for &(term, c) in terms {
                    match term {
                        Term::Free(row) => t += y[row] * c,
                        Term::Prescribed(p) if Some(p) == input => t.re += c,
                        Term::Prescribed(_) => {}
                    }
                }
                let f = match e.matrix {
                    MatrixKind::Stiffness => t * c64::new(e.coefficient, e.coefficient_loss),
                    MatrixKind::Damping => t * c64::new(0.0, omega * e.coefficient),
                    MatrixKind::Mass => t * (-w2 * e.coefficient),
                };
                for &(term, c) in terms {
                    if let Term::Free(row) = term {
                        let acc = &mut accumulator[index(row)];
                        acc.re = acc.re.add_f64(-c * f.re);
                        acc.im = acc.im.add_f64(-c * f.im);
                    }
                }
                continue;
            }
            let mut t = CDd::default();
            for &(term, c) in terms {
                match term {
                    Term::Free(row) => {
                        t.re = t.re.add_product(c, y[row].re);
                        t.im = t.im.add_product(c, y[row].im);
                    }
                    // The input's unit displacement (in the scaled variables, `y_p = 1`).
                    Term::Prescribed(p) if Some(p) == input => t.re = t.re.add_f64(c),
                    Term::Prescribed(_) => {}
                }
            }
            // The element's force `z_e t`.
            let f = match e.matrix {
                MatrixKind::Stiffness => CDd {
                    re: t
                        .re
                        .mul_f64(e.coefficient)
                        .add(t.im.mul_f64(-e.coefficient_loss)),
                    im: t
                        .im
                        .mul_f64(e.coefficient)
                        .add(t.re.mul_f64(e.coefficient_loss)),
                },
                MatrixKind::Damping => {
                    let a = omega * e.coefficient;
                    CDd {
                        re: t.im.mul_f64(-a),
                        im: t.re.mul_f64(a),
                    }
                }
                MatrixKind::Mass => {
                    let a = -w2 * e.coefficient;
                    CDd {
                        re: t.re.mul_f64(a),
                        im: t.im.mul_f64(a),
                    }
                }
            };
            for &(term, c) in terms {
                if let Term::Free(row) = term {
                    let acc = &mut accumulator[index(row)];
                    acc.re = acc.re.add(f.re.mul_f64(-c));
                    acc.im = acc.im.add(f.im.mul_f64(-c));
                }
            }
        }
    }

    /// The largest relative change a correction `dy` makes to a response (before its
    /// output gain, which cancels): `|c'^T dy| / |c'^T y + c_p / rho_j|`. With no
    /// outputs, the largest relative change of a coordinate.
    fn correction_size(&self, y: &[c64], dy: &[c64]) -> f64 {
        let nf = self.model.n_free;
        let mut worst = 0.0f64;
        for (j, (y, dy)) in y.chunks_exact(nf).zip(dy.chunks_exact(nf)).enumerate() {
            for eval in &self.outputs {
                let (mut value, mut change) = (c64::new(0.0, 0.0), c64::new(0.0, 0.0));
                for &(row, c) in &eval.free {
                    value += y[row] * c;
                    change += dy[row] * c;
                }
                if let Some(p) = self.input_coord[j] {
                    for &(i, c) in &eval.prescribed {
                        if i == p {
                            value += c64::new(c / (eval.sigma * self.rho[j]), 0.0);
                        }
                    }
                }
                let (v, d) = (modulus(value), modulus(change));
                if v >= NEGLIGIBLE {
                    worst = worst.max(d / v);
                }
            }
        }
        worst
    }

    /// The unrefined response of output `output` to input `input` at `omega` (rad/s) with
    /// a bound on its relative error: `(T, bound)` such that the exact response of the
    /// element data `T*` has `|T - T*| <= bound |T|`. Only for small chains (at most
    /// [`ROUGH_LIMIT`] free coordinates, the tridiagonal solver, no delayed inputs) and
    /// where `Z_ff` is not singular; `None` otherwise (the caller takes
    /// [`SweepSystem::responses_into`]).
    ///
    /// The bound is Skeel's componentwise one, as LAPACK's `zgerfs` forms it: the error of
    /// the solution `y` is `Z^-1 r` for the exact residual `r = b - Z y` of the element
    /// data, and `|r| <= |r~| + gamma (|Z| |y| + |b|)` where `r~` is the residual computed
    /// in double precision from the assembled band and `|Z|`, `|b|` are the sums of the
    /// elements' sizes (so the rounding of assembling, of forming `Z(w)` and of the
    /// residual itself are all covered, cancellations included). The output `c^T y`
    /// then errs by at most `sum_r |c_r| |Z^-1|_(r,:) (|r~| + gamma (...))`, and row `r` of
    /// `Z^-1` is its column (`Z` is complex symmetric), one solve with the factors just
    /// computed. Where LAPACK estimates `|Z^-1| v` by a norm estimator, this takes the
    /// rows exactly (from the computed factors: their own error is of second order, and
    /// the bound is doubled for it), plus the rounding of evaluating the output.
    /// Cost: one elimination, with the input's column and one column `e_r` per free term
    /// of the output, and a residual of the three diagonals, against the refinement's
    /// elimination, double-double residual and correction solves.
    pub fn rough_response(
        &self,
        omega: f64,
        ws: &mut SweepWorkspace,
        output: usize,
        input: usize,
    ) -> Option<(c64, f64)> {
        let [r] = self.rough_batch::<1>([omega], ws, output, input);
        r
    }

    /// [`SweepSystem::rough_response`] at two frequencies, solved side by side (see
    /// [`SweepSystem::responses_pair_into`]); each result is exactly the single call's.
    pub fn rough_pair_response(
        &self,
        omegas: [f64; 2],
        ws: &mut SweepWorkspace,
        output: usize,
        input: usize,
    ) -> [Option<(c64, f64)>; 2] {
        self.rough_batch::<PAIR>(omegas, ws, output, input)
    }

    /// The output's coefficient on input `input`'s own coordinate: its response to a
    /// unit prescribed displacement there (zero for a force input).
    fn prescribed_term(&self, eval: &OutputEval, input: usize) -> f64 {
        self.input_coord[input].map_or(0.0, |p| {
            eval.prescribed
                .iter()
                .filter(|&&(i, _)| i == p)
                .fold(0.0, |sum, &(_, c)| sum + c)
        })
    }

    fn rough_batch<const K: usize>(
        &self,
        omegas: [f64; K],
        ws: &mut SweepWorkspace,
        output: usize,
        input: usize,
    ) -> [Option<(c64, f64)>; K] {
        let none = [None; K];
        let Some(rough) = self.rough.as_ref() else {
            return none;
        };
        let Engine::Band(b) = &self.engine else {
            return none;
        };
        let nf = self.model.n_free;
        let n_in = self.rhs.len();
        let Some(eval) = self.outputs.get(output) else {
            return none;
        };
        // One elimination solves the input's column and, for each free term `r` of the
        // output, `Z u = e_r`.
        let cols = 1 + eval.free.len();
        let block = nf * cols;
        if input >= n_in || nf == 0 || nf > ROUGH_LIMIT || K > PAIR || ws.rough.len() < K * block {
            return none;
        }
        let w2 = omegas.map(|w| w * w);
        let zero = c64::new(0.0, 0.0);
        for s in 0..K {
            let x = &mut ws.rough[s * block..(s + 1) * block];
            x.fill(zero);
            for e in &self.rhs[input] {
                x[e.row] = c64::new(
                    w2[s] * e.mass - e.stiffness.re,
                    -omegas[s] * e.damping - e.stiffness.im,
                );
            }
            for (k, &(row, _)) in eval.free.iter().enumerate() {
                x[(k + 1) * nf + row] = c64::new(1.0, 0.0);
            }
            ws.residual[s * nf..(s + 1) * nf].copy_from_slice(&x[..nf]);
        }
        let ok = band::solve_tridiagonal_batch::<K>(
            nf,
            |t| {
                let (k, m, c) = (b.stiffness[t], b.mass[t], b.damping[t]);
                std::array::from_fn(|s| k + c64::new(-w2[s] * m, omegas[s] * c))
            },
            &mut ws.values,
            &mut ws.rough[..K * block],
            cols,
        );
        let prescribed = self.prescribed_term(eval, input);
        let f = eval.sigma * self.rho[input];
        let terms = (eval.free.len() + eval.prescribed.len() + 4) as f64;
        std::array::from_fn(|s| {
            if !ok[s] {
                return None;
            }
            let (omega, w2) = (omegas[s], w2[s]);
            let x = &ws.rough[s * block..(s + 1) * block];
            let y = &x[..nf];
            let rhs = &ws.residual[s * nf..(s + 1) * nf];
            let sizes = &rough.rhs[input];
            let z = |t: usize| b.stiffness[t] + c64::new(-w2 * b.mass[t], omega * b.damping[t]);
            let g = |t: usize| rough.stiffness[t] + omega * rough.damping[t] + w2 * rough.mass[t];
            // The bound on each row's exact residual (see `rough_response`).
            let mut w = [0.0f64; ROUGH_LIMIT];
            for i in 0..nf {
                let [m, c, k] = sizes[i];
                let t = 3 * i + 1;
                let mut r = rhs[i] - z(t) * y[i];
                let mut size = l1(rhs[i]) + k + omega * c + w2 * m + g(t) * l1(y[i]);
                if i > 0 {
                    r -= z(t - 2) * y[i - 1];
                    size += g(t - 2) * l1(y[i - 1]);
                }
                if i + 1 < nf {
                    r -= z(t + 2) * y[i + 1];
                    size += g(t + 2) * l1(y[i + 1]);
                }
                w[i] = l1(r) + rough.gamma * size;
            }
            // The error of `c^T y`: row `r` of `Z^-1` (its column `u`) against the
            // residual bound, doubled for the error of `u` itself.
            let (mut value, mut size, mut error) = (zero, 0.0f64, 0.0f64);
            for (k, &(row, c)) in eval.free.iter().enumerate() {
                value += y[row] * c;
                size += c.abs() * l1(y[row]);
                let u = &x[(k + 1) * nf..(k + 2) * nf];
                let row_error: f64 = u.iter().zip(&w[..nf]).map(|(u, w)| l1(*u) * w).sum();
                error += c.abs() * 2.0 * row_error;
            }
            let total = modulus(value * f + prescribed);
            // Evaluating the sum, scaling it and the gain: a few roundings of the terms'
            // sizes.
            let bound =
                (f * error + 4.0 * terms * f64::EPSILON * (f * size + prescribed.abs())) / total;
            if !(bound.is_finite() && total > 0.0) {
                return None;
            }
            let t = match eval.gain {
                Gain::One => value * f + prescribed,
                Gain::Velocity => (value * f + prescribed) * c64::new(0.0, omega),
                Gain::Acceleration => (value * f + prescribed) * (-omega * omega),
                Gain::Element(e) => {
                    (value * f + prescribed) * self.model.elements[e].impedance(omega)
                }
            };
            t.is_finite().then_some((t, bound))
        })
    }

    /// Every response (output-major: for each output, one value per input) at one
    /// frequency `omega` (rad/s) into `out` (length [`SweepSystem::n_responses`]);
    /// `false`, with `out` untouched, where `Z_ff` is singular. Allocates nothing.
    /// [`SweepWorkspace::error`] has the estimated relative error after the call.
    pub fn responses_into(&self, omega: f64, ws: &mut SweepWorkspace, out: &mut [c64]) -> bool {
        if !self.solve_into(omega, ws) {
            return false;
        }
        self.outputs_into(omega, &ws.x, out);
        true
    }

    /// [`SweepSystem::responses_into`] at two frequencies, solved together where the
    /// solver can (the tridiagonal one: see [`band::solve_tridiagonal_batch`]); the
    /// results are exactly those of two single calls.
    pub fn responses_pair_into(
        &self,
        omegas: [f64; 2],
        ws: &mut SweepWorkspace,
        out: [&mut [c64]; 2],
    ) -> [bool; 2] {
        let [out_a, out_b] = out;
        ws.pair_error = [0.0; PAIR];
        let b = match &self.engine {
            Engine::Band(b) if self.fast_tridiagonal => b,
            Engine::Band(b) if b.shape.is_tridiagonal() => {
                let ok = self.solve_pair_into(b, omegas, ws);
                let block = self.model.n_free * self.rhs.len();
                if ok[0] {
                    self.outputs_into(omegas[0], &ws.x[..block], out_a);
                }
                if ok[1] {
                    self.outputs_into(omegas[1], &ws.x[block..2 * block], out_b);
                }
                return ok;
            }
            _ => {
                return [
                    self.responses_into(omegas[0], ws, out_a),
                    self.responses_into(omegas[1], ws, out_b),
                ];
            }
        };
        let nf = self.model.n_free;
        let block = nf * self.rhs.len();
        let w2 = omegas.map(|w| w * w);
        let z = |t: usize| {
            let (k, m, c) = (b.stiffness[t], b.mass[t], b.damping[t]);
            [0, 1].map(|s| k + c64::new(-w2[s] * m, omegas[s] * c))
        };
        ws.error = 0.0;
        // (`max(1)`: a model without inputs has nothing to load.)
        for (&omega, x) in omegas.iter().zip(ws.x.chunks_exact_mut(block.max(1))) {
            self.load_rhs(omega, x);
        }
        let ok = band::solve_tridiagonal_batch::<PAIR>(
            nf,
            z,
            &mut ws.values,
            &mut ws.x[..PAIR * block],
            self.rhs.len(),
        );
        if ok[0] {
            self.outputs_into(omegas[0], &ws.x[..block], out_a);
        }
        if ok[1] {
            self.outputs_into(omegas[1], &ws.x[block..2 * block], out_b);
        }
        ok
    }

    /// The refined tridiagonal solve of two frequencies side by side: one elimination
    /// of both (keeping `L`), then the refinement steps of both in lockstep, each step's
    /// two correction solves together ([`band::tridiagonal_resolve_batch`]). Each
    /// frequency's arithmetic is exactly that of [`SweepSystem::solve_into`] on it alone;
    /// the estimated errors go to `ws.pair_error`.
    fn solve_pair_into(&self, b: &Band, omegas: [f64; 2], ws: &mut SweepWorkspace) -> [bool; 2] {
        let nf = self.model.n_free;
        let n_in = self.rhs.len();
        let block = nf * n_in;
        let w2 = omegas.map(|w| w * w);
        let z = |t: usize| {
            let (k, m, c) = (b.stiffness[t], b.mass[t], b.damping[t]);
            [0, 1].map(|s| k + c64::new(-w2[s] * m, omegas[s] * c))
        };
        // (`max(1)`: a model without inputs has nothing to load.)
        for (&omega, x) in omegas.iter().zip(ws.x.chunks_exact_mut(block.max(1))) {
            self.load_rhs(omega, x);
        }
        let ok = band::solve_tridiagonal_keep_batch::<PAIR>(
            nf,
            z,
            &mut ws.values,
            &mut ws.swaps,
            &mut ws.x[..PAIR * block],
            n_in,
        );
        let Some(refiner) = &self.refiner else {
            return ok;
        };
        if block == 0 {
            return ok;
        }
        // As `refine`, per frequency; a frequency that has stopped (or failed) has its
        // residual zeroed so that the shared correction solve leaves it zero.
        let mut active = ok;
        let mut previous = [1.0f64; PAIR];
        let mut left = [f64::INFINITY; PAIR];
        let mut failed = [false; PAIR];
        for _ in 0..MAX_REFINEMENT_STEPS {
            if let (Some(chain), [true, true]) = (&refiner.chain, active) {
                // Both frequencies' residuals in one pass down the chain.
                let (y0, y1) = ws.x[..PAIR * block].split_at(block);
                let (r0, r1) = ws.residual[..PAIR * block].split_at_mut(block);
                self.chain_residual::<PAIR>(
                    refiner,
                    chain,
                    omegas,
                    [y0, y1],
                    [r0, r1],
                    &mut ws.accumulator,
                );
            } else {
                for k in 0..PAIR {
                    let r = &mut ws.residual[k * block..(k + 1) * block];
                    if active[k] {
                        let y = &ws.x[k * block..(k + 1) * block];
                        self.residual(refiner, omegas[k], y, r, &mut ws.accumulator);
                    } else {
                        r.fill(c64::new(0.0, 0.0));
                    }
                }
            }
            band::tridiagonal_resolve_batch::<PAIR>(
                nf,
                &ws.values,
                &ws.swaps,
                &mut ws.residual[..PAIR * block],
                n_in,
            );
            for k in 0..PAIR {
                if !active[k] {
                    continue;
                }
                let dy = &ws.residual[k * block..(k + 1) * block];
                let y = &mut ws.x[k * block..(k + 1) * block];
                if !all_finite(dy) {
                    failed[k] = true;
                    active[k] = false;
                    continue;
                }
                let change = self.correction_size(y, dy);
                for (v, d) in y.iter_mut().zip(dy) {
                    *v += *d;
                }
                left[k] = change * (change / previous[k]).min(1.0);
                if left[k] <= REFINED || change > 0.5 * previous[k] {
                    active[k] = false;
                }
                previous[k] = change;
            }
            if !active.iter().any(|&a| a) {
                break;
            }
        }
        for k in 0..PAIR {
            ws.pair_error[k] = if failed[k] || !ok[k] {
                left[k]
            } else {
                left[k].max(self.evaluation_error(&ws.x[k * block..(k + 1) * block]))
            };
        }
        ok
    }

    /// The right-hand sides `-Z_fp(w) Y` of every input into `x` (one column each).
    fn load_rhs(&self, omega: f64, x: &mut [c64]) {
        let nf = self.model.n_free;
        let w2 = omega * omega;
        for (j, entries) in self.rhs.iter().enumerate() {
            let col = &mut x[j * nf..(j + 1) * nf];
            col.fill(c64::new(0.0, 0.0));
            for e in entries {
                col[e.row] = c64::new(
                    w2 * e.mass - e.stiffness.re,
                    -omega * e.damping - e.stiffness.im,
                );
            }
        }
    }

    /// The outputs at `omega` from the solutions `x` (one column per input, then one per
    /// delayed input, whose responses are added to their sources' with `e^(-i w T)`).
    fn outputs_into(&self, omega: f64, x_all: &[c64], out: &mut [c64]) {
        let nf = self.model.n_free;
        let n_in = self.model.inputs.len();
        let delayed = &self.model.delayed;
        for (o, eval) in self.outputs.iter().enumerate() {
            let gain = match eval.gain {
                Gain::One => None,
                Gain::Velocity => Some(c64::new(0.0, omega)),
                Gain::Acceleration => Some(c64::new(-omega * omega, 0.0)),
                Gain::Element(e) => Some(self.model.elements[e].impedance(omega)),
            };
            for j in 0..self.rhs.len() {
                let x = &x_all[j * nf..(j + 1) * nf];
                let mut acc = c64::new(0.0, 0.0);
                for &(row, c) in &eval.free {
                    acc += x[row] * c;
                }
                // The prescribed displacements for this input: unit amplitude on its
                // coordinate, zero elsewhere.
                let prescribed = self.prescribed_term(eval, j);
                // From the scaled solution back to the input's units (`x = rho D y`, `D`
                // in the output's coefficients): the factors (and the gain) are multiplied
                // together first, so that a value of the user's size is never formed
                // from one of the scaled system's size through an intermediate that
                // under- or overflows.
                let f = eval.sigma * self.rho[j];
                let value = match gain {
                    None => acc * f + prescribed,
                    Some(g) => acc * (g * f) + g * prescribed,
                };
                match j.checked_sub(n_in).map(|d| &delayed[d]) {
                    None => out[o * n_in + j] = value,
                    Some(d) => {
                        let (sin, cos) = (omega * d.delay_s).sin_cos();
                        out[o * n_in + d.source] += value * c64::new(cos, -sin);
                    }
                }
            }
        }
    }

    /// Every response (output-major: for each output, one value per input) at one
    /// frequency `omega` (rad/s); `None` where `Z_ff` is singular. `scratch` holds the
    /// factor storage between calls; a sweep should rather reuse a [`SweepWorkspace`]
    /// with [`SweepSystem::responses_into`].
    pub fn responses_at(&self, omega: f64, scratch: &mut Vec<c64>) -> Option<Vec<c64>> {
        let mut ws = self.workspace_with(std::mem::take(scratch));
        let mut out = vec![c64::new(0.0, 0.0); self.n_responses()];
        let ok = self.responses_into(omega, &mut ws, &mut out);
        *scratch = ws.values;
        ok.then_some(out)
    }

    /// Solves `Z_ff(w) X = B` for every input at once: `X` is `n_free x n_inputs` in the
    /// model's coordinate order; `None` if `Z_ff` is singular there.
    pub fn solve(&self, omega: f64, scratch: &mut Vec<c64>) -> Option<Mat<c64>> {
        let mut ws = self.workspace_with(std::mem::take(scratch));
        let ok = self.solve_into(omega, &mut ws);
        let nf = self.model.n_free;
        let inverse = invert(&self.order);
        let x = Mat::from_fn(nf, self.rhs.len(), |i, j| {
            ws.x[j * nf + inverse[i]] * (self.rho[j] * self.scale[inverse[i]])
        });
        *scratch = ws.values;
        ok.then_some(x)
    }
}

/// `|re| + |im|`, an upper bound of `|z|` (by at most `sqrt 2`) without a square root:
/// what the error bounds of [`SweepSystem::rough_response`] take for every size.
#[inline(always)]
fn l1(z: c64) -> f64 {
    z.re.abs() + z.im.abs()
}

/// `|z|` for the refinement's error estimates: `sqrt(re^2 + im^2)` where no square can
/// over- or underflow harmfully (within an ulp of `hypot`), libm's `hypot` elsewhere.
/// `hypot` is exact to the last bit but was a tenth of a 5-DOF study's time, spent on
/// estimates whose every use is a comparison with a threshold far from round-off.
#[inline]
pub(crate) fn modulus(z: c64) -> f64 {
    let m = z.re.abs().max(z.im.abs());
    if m > 1e-150 && m < 1e150 {
        (z.re * z.re + z.im * z.im).sqrt()
    } else {
        z.norm()
    }
}

/// `2^k` for `k` in the normal range, exactly.
fn pow2(k: i32) -> f64 {
    f64::from_bits(((1023 + k.clamp(-1022, 1023)) as u64) << 52)
}

/// The exponent `e` of a positive finite `v` (`2^e <= v < 2^(e+1)`).
fn exponent(v: f64) -> i32 {
    if v >= f64::MIN_POSITIVE {
        ((v.to_bits() >> 52) & 0x7ff) as i32 - 1023
    } else {
        v.log2().floor() as i32
    }
}

/// The symmetric equilibration `D`: one power of two per coordinate (every coordinate,
/// the model's order), `D_i = 2^-round(log2(g_i) / 2)` with `g_i = |K_ii| + w_ref |C_ii|
/// + w_ref^2 |M_ii|` and `w_ref` the model's own frequency scale (the geometric mean of
/// the free coordinates' `sqrt(K_ii / M_ii)`, or of the ratios that exist).
///
/// Why: `Z(w)` in the user's units can sit anywhere in the floating-point range (all
/// coefficients times 1e200 squares past the largest double in a pivot's modulus; times
/// 1e-200 underflows it), and coordinates in different units (a rotation in rad beside a
/// translation in m) differ in scale by the square of a length. `D Z D` has every
/// diagonal near 1 at `w_ref`, whatever the units: `g_i` scales with the coordinate's
/// unit squared and with a factor common to all coefficients, `w_ref` with the unit of
/// time, so `D Z D` (and the responses computed from it) does not depend on the units the
/// model was written in. Powers of two make the scaling exact: it changes no digit, only
/// the exponents (and, through the row scaling, which rows partial pivoting prefers).
fn equilibration(model: &Model) -> Vec<f64> {
    let n = model.n_coords();
    let nf = model.n_free;
    let m = &model.matrices;
    let (mut k, mut c, mut mass) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for t in m.stiffness.triplet_iter() {
        if t.row == t.col {
            k[t.row] += t.val.norm();
        }
    }
    for t in m.damping.triplet_iter() {
        if t.row == t.col {
            c[t.row] += t.val.abs();
        }
    }
    for t in m.mass.triplet_iter() {
        if t.row == t.col {
            mass[t.row] += t.val.abs();
        }
    }
    // The geometric mean, over the free coordinates that have both, of `sqrt(K_ii / M_ii)`
    // (else of `K_ii / C_ii`, else of `C_ii / M_ii`): each ratio is independent of its
    // coordinate's unit, the mean scales with the unit of time.
    let mean = |ratio: &dyn Fn(usize) -> Option<f64>| {
        let (mut sum, mut count) = (0.0, 0usize);
        for i in 0..nf {
            if let Some(r) = ratio(i)
                && r > 0.0
                && r.is_finite()
            {
                sum += r.ln();
                count += 1;
            }
        }
        (count > 0).then(|| (sum / count as f64).exp())
    };
    let both = |a: f64, b: f64| (a > 0.0 && b > 0.0).then(|| a / b);
    let w_ref = mean(&|i| both(k[i], mass[i]).map(f64::sqrt))
        .or_else(|| mean(&|i| both(k[i], c[i])))
        .or_else(|| mean(&|i| both(c[i], mass[i])))
        .unwrap_or(1.0);
    (0..n)
        .map(|i| {
            let g = k[i] + w_ref * (c[i] + w_ref * mass[i]);
            if g > 0.0 && g.is_finite() {
                pow2(-(exponent(g).div_euclid(2)))
            } else {
                1.0
            }
        })
        .collect()
}

/// What the sweep solves for: every independent input (as `Model::inputs`), then every
/// delayed input's own coordinate (as `Model::delayed`).
pub fn input_columns(model: &Model) -> Vec<InputKind> {
    model
        .inputs
        .iter()
        .map(|i| i.kind.clone())
        .chain(
            model
                .delayed
                .iter()
                .map(|d| InputKind::Displacement { coord: d.coord }),
        )
        .collect()
}

/// `rho_j` for one input: `1 / D_p` for a displacement of coordinate `p` (so that the
/// scaled right-hand side is a column of `D Z D`), and for a force along `f` the power of
/// two that brings `max |D_i f_i|` into [1, 2).
fn input_scale(kind: &InputKind, d: &[f64]) -> f64 {
    match kind {
        InputKind::Displacement { coord } => 1.0 / d[*coord],
        InputKind::Force { form } => {
            let size = form
                .terms
                .iter()
                .map(|&(i, c)| (c * d[i]).abs())
                .fold(0.0, f64::max);
            if size > 0.0 && size.is_finite() {
                pow2(exponent(size))
            } else {
                1.0
            }
        }
    }
}

/// The element forms in the engine's scaled variables (`d' = D d`, free terms by their
/// engine row) and each force input's scaled load `D f / rho_j`.
fn refiner(
    model: &Model,
    columns: &[InputKind],
    inverse: &[usize],
    d: &[f64],
    rho: &[f64],
    tridiagonal: bool,
) -> Refiner {
    let nf = model.n_free;
    let mut elements = Vec::new();
    let mut terms = Vec::new();
    let mut groups: [Group; 3] = Default::default();
    // The tridiagonal engine's elements for `Chain`, in the model's order until sorted.
    let mut links = Chain::default();
    for e in &model.elements {
        if e.coefficient == 0.0 {
            continue;
        }
        let start = terms.len();
        // The scaled form `D d` normalised by a power of two `sigma` (its largest term in
        // [1, 2)), the coefficient times `sigma^2`: `z d' d'^T` unchanged and exact, but
        // the force `z (d' . y)` formed at the scaled system's own size, not at the
        // user's (with every coefficient 1e-200 of itself, `coefficient * (d' . y)` would
        // underflow before the second factor brought it back).
        let size = e
            .form
            .terms
            .iter()
            .map(|&(i, c)| (c * d[i]).abs())
            .fold(0.0, f64::max);
        let sigma = if size > 0.0 && size.is_finite() {
            pow2(exponent(size))
        } else {
            1.0
        };
        for &(i, c) in &e.form.terms {
            let term = if i < nf {
                Term::Free(inverse[i])
            } else {
                Term::Prescribed(i)
            };
            terms.push((term, c * d[i] / sigma));
        }
        if !terms[start..].iter().any(|t| matches!(t.0, Term::Free(_))) {
            terms.truncate(start);
            continue;
        }
        let coefficient = e.coefficient * sigma * sigma;
        let exact = terms[start..]
            .iter()
            .all(|&(_, c)| c.abs().to_bits() & ((1u64 << 52) - 1) == 0 && c.is_normal());
        // One or two free terms, no prescribed one, rows that fit a `u32`.
        let mut free = [(0u32, 0.0f64); 2];
        let mut count = 0usize;
        for &(t, c) in &terms[start..] {
            match t {
                Term::Free(row) if count < 2 && row <= u32::MAX as usize => {
                    free[count] = (row as u32, c);
                    count += 1;
                }
                _ => {
                    count = usize::MAX;
                    break;
                }
            }
        }
        let kind = match e.kind.matrix() {
            MatrixKind::Stiffness => 0u8,
            MatrixKind::Damping => 1,
            MatrixKind::Mass => 2,
        };
        if tridiagonal && exact && (1..=2).contains(&count) {
            // First row first (`y_a ca + y_b cb` is the same sum either way round).
            let (mut p, mut q) = (free[0], if count == 2 { free[1] } else { free[0] });
            if count == 1 {
                q.1 = 0.0;
            } else if q.0 < p.0 {
                std::mem::swap(&mut p, &mut q);
            }
            if count == 1 || q.0 == p.0 + 1 {
                let loss = if kind == 0 { coefficient * e.loss } else { 0.0 };
                links.a.push(p.0);
                links.b.push(q.0);
                links.ca.push(p.1);
                links.cb.push(q.1);
                links.coefficient.push(coefficient);
                links.loss.push(loss);
                links.kind.push(kind);
                terms.truncate(start);
                continue;
            }
        }
        if !tridiagonal && exact && (1..=2).contains(&count) {
            let g = &mut groups[match e.kind.matrix() {
                MatrixKind::Stiffness => 0,
                MatrixKind::Damping => 1,
                MatrixKind::Mass => 2,
            }];
            let (a, ca) = free[0];
            let (b, cb) = if count == 2 { free[1] } else { (a, 0.0) };
            g.a.push(a);
            g.b.push(b);
            g.ca.push(ca);
            g.cb.push(cb);
            g.coefficient.push(coefficient);
            if e.kind.matrix() == MatrixKind::Stiffness {
                g.loss.push(coefficient * e.loss);
            }
            terms.truncate(start);
            continue;
        }
        elements.push(ResidualElement {
            exact,
            matrix: e.kind.matrix(),
            coefficient,
            coefficient_loss: coefficient * e.loss,
            start,
            end: terms.len(),
        });
    }
    let loads: Vec<Vec<(usize, f64)>> = columns
        .iter()
        .zip(rho)
        .map(|(kind, &rho)| match kind {
            InputKind::Displacement { .. } => Vec::new(),
            InputKind::Force { form } => form
                .terms
                .iter()
                .filter(|&&(i, _)| i < nf)
                .map(|&(i, c)| (inverse[i], c * d[i] / rho))
                .collect(),
        })
        .collect();
    let chain = tridiagonal.then(|| {
        // A counting sort by first row: `O(n)` (the elements of a chain come nearly in
        // order, but the model's order is the user's). Each array is permuted in turn,
        // so that the set-up holds one array's copy at a time, not a second chain.
        let mut first = vec![0u32; nf + 1];
        for &a in &links.a {
            first[a as usize + 1] += 1;
        }
        for i in 0..nf {
            first[i + 1] += first[i];
        }
        let mut sorted = vec![0u32; links.a.len()];
        for (e, &a) in links.a.iter().enumerate() {
            let at = &mut first[a as usize];
            sorted[*at as usize] = e as u32;
            *at += 1;
        }
        drop(first);
        fn permuted<T: Copy>(v: Vec<T>, order: &[u32]) -> Vec<T> {
            order.iter().map(|&e| v[e as usize]).collect()
        }
        let mut extra_rows: Vec<usize> = elements
            .iter()
            .flat_map(|e: &ResidualElement| &terms[e.start..e.end])
            .filter_map(|&(t, _)| match t {
                Term::Free(row) => Some(row),
                Term::Prescribed(_) => None,
            })
            .chain(loads.iter().flatten().map(|&(row, _)| row))
            .collect();
        extra_rows.sort_unstable();
        extra_rows.dedup();
        Chain {
            a: permuted(links.a, &sorted),
            b: permuted(links.b, &sorted),
            ca: permuted(links.ca, &sorted),
            cb: permuted(links.cb, &sorted),
            coefficient: permuted(links.coefficient, &sorted),
            loss: permuted(links.loss, &sorted),
            kind: permuted(links.kind, &sorted),
            extra_rows,
        }
    });
    Refiner {
        elements,
        terms,
        groups,
        loads,
        chain,
    }
}

/// The element sizes of a small chain for [`SweepSystem::rough_response`]'s bound (see
/// [`RoughBounds`]); `None` where a model has delayed inputs or an element couples free
/// rows outside the three diagonals (its cancelled sum would be a rounding the bound
/// does not see).
fn rough_bounds(
    model: &Model,
    columns: &[InputKind],
    inverse: &[usize],
    d: &[f64],
) -> Option<RoughBounds> {
    let nf = model.n_free;
    if !model.delayed.is_empty() {
        return None;
    }
    let mut mass = vec![0.0; 3 * nf];
    let mut damping = vec![0.0; 3 * nf];
    let mut stiffness = vec![0.0; 3 * nf];
    let mut count = vec![0usize; 3 * nf];
    let mut rhs = vec![vec![[0.0; 3]; nf]; columns.len()];
    let mut rhs_count = vec![vec![0usize; nf]; columns.len()];
    for e in &model.elements {
        if e.coefficient == 0.0 {
            continue;
        }
        let (size, slot) = match e.kind.matrix() {
            MatrixKind::Mass => (e.coefficient.abs(), 0),
            MatrixKind::Damping => (e.coefficient.abs(), 1),
            MatrixKind::Stiffness => (e.coefficient.abs() * (1.0 + e.loss.abs()), 2),
        };
        for &(i, ci) in &e.form.terms {
            if i >= nf {
                continue;
            }
            let a = inverse[i];
            for &(j, cj) in &e.form.terms {
                let v = size * (ci * d[i]).abs() * (cj * d[j]).abs();
                if j < nf {
                    let b = inverse[j];
                    if a.abs_diff(b) > 1 {
                        return None;
                    }
                    let t = 3 * b + 1 + a - b;
                    [&mut mass, &mut damping, &mut stiffness][slot][t] += v;
                    count[t] += 1;
                } else {
                    for (k, kind) in columns.iter().enumerate() {
                        if matches!(kind, InputKind::Displacement { coord } if *coord == j) {
                            rhs[k][a][slot] += v;
                            rhs_count[k][a] += 1;
                        }
                    }
                }
            }
        }
    }
    let most = count
        .iter()
        .chain(rhs_count.iter().flatten())
        .copied()
        .max()
        .unwrap_or(0);
    // Each assembled entry is a sum of `most` products of a few factors, rounded; forming
    // `k + i w c - w^2 m` and the residual's complex products and sums add a few more
    // roundings of the same sizes. `(most + 10)` units of `4 eps` covers them all with
    // room to spare.
    let gamma = 4.0 * (most as f64 + 10.0) * f64::EPSILON;
    Some(RoughBounds {
        mass,
        damping,
        stiffness,
        rhs,
        gamma,
    })
}

/// A double-double number `hi + lo` (`|lo| <= ulp(hi) / 2`): about 32 digits, for the
/// refinement's residual. Written here because no maintained crate offers a double-double
/// that compiles to plain inlined `f64` arithmetic; the residual needs only sums and
/// products by doubles.
#[derive(Debug, Clone, Copy, Default)]
struct Dd {
    hi: f64,
    lo: f64,
}

/// A complex double-double.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct CDd {
    re: Dd,
    im: Dd,
}

/// `a + b = s + e` exactly (Knuth's two-sum).
#[inline(always)]
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

/// `a * b = p + e` exactly, by Dekker's splitting (each factor into two 26-bit halves
/// whose products are exact). Not `f64::mul_add`: without the `fma` target feature (the
/// release build targets baseline x86-64) that is a call into libm per product, which made
/// the residual cost four times the whole solve. Valid while `|a|, |b| < 1e300` (the
/// split multiplies by 2^27 + 1): the residual works on the equilibrated system, whose
/// entries and solutions are far from that.
#[inline(always)]
fn two_product(a: f64, b: f64) -> (f64, f64) {
    #[inline(always)]
    fn split(a: f64) -> (f64, f64) {
        let c = 134_217_729.0 * a;
        let hi = c - (c - a);
        (hi, a - hi)
    }
    let p = a * b;
    let (ah, al) = split(a);
    let (bh, bl) = split(b);
    (p, ((ah * bh - p) + ah * bl + al * bh) + al * bl)
}

impl Dd {
    #[inline(always)]
    fn renormalise(s: f64, e: f64) -> Dd {
        let hi = s + e;
        Dd {
            hi,
            lo: e - (hi - s),
        }
    }

    #[inline(always)]
    fn add(self, other: Dd) -> Dd {
        let (s, e) = two_sum(self.hi, other.hi);
        Dd::renormalise(s, e + (self.lo + other.lo))
    }

    #[inline(always)]
    fn add_f64(self, b: f64) -> Dd {
        let (s, e) = two_sum(self.hi, b);
        Dd::renormalise(s, e + self.lo)
    }

    /// `self + a * b`, the product exact.
    #[inline(always)]
    fn add_product(self, a: f64, b: f64) -> Dd {
        let (p, e) = two_product(a, b);
        self.add(Dd { hi: p, lo: e })
    }

    #[inline(always)]
    fn mul_f64(self, b: f64) -> Dd {
        let (p, e) = two_product(self.hi, b);
        Dd::renormalise(p, e + self.lo * b)
    }
}

/// `inverse[old] = new` for `order[new] = old`.
fn invert(order: &[usize]) -> Vec<usize> {
    let mut inverse = vec![0; order.len()];
    for (new, &old) in order.iter().enumerate() {
        inverse[old] = new;
    }
    inverse
}

fn all_finite(x: &[c64]) -> bool {
    x.iter().all(|v| v.re.is_finite() && v.im.is_finite())
}

/// The pattern of `Z_ff`: the free-free entries of `M`, `C`, `K` and the whole diagonal
/// (so a coordinate with nothing on its diagonal still has a structural entry).
fn free_pattern(model: &Model) -> Result<SymbolicSparseColMat<usize>, FrfError> {
    let nf = model.n_free;
    let m = &model.matrices;
    let mut entries: Vec<Triplet<usize, usize, f64>> =
        (0..nf).map(|i| Triplet::new(i, i, 0.0)).collect();
    let mut push_ff = |rows: &[usize], col_ptr: &[usize]| {
        for col in 0..nf.min(col_ptr.len().saturating_sub(1)) {
            for &row in &rows[col_ptr[col]..col_ptr[col + 1]] {
                if row < nf {
                    entries.push(Triplet::new(row, col, 0.0));
                }
            }
        }
    };
    push_ff(m.mass.symbolic().row_idx(), m.mass.symbolic().col_ptr());
    push_ff(
        m.damping.symbolic().row_idx(),
        m.damping.symbolic().col_ptr(),
    );
    push_ff(
        m.stiffness.symbolic().row_idx(),
        m.stiffness.symbolic().col_ptr(),
    );
    SparseColMat::<usize, f64>::try_new_from_triplets(nf, nf, &entries)
        .map_err(factorisation_error)?
        .symbolic()
        .to_owned()
        .map_err(factorisation_error)
}

/// `D M D`, `D C D`, `D K D`'s free-free blocks in band storage under
/// `inverse[old] = new`.
fn band_values(model: &Model, shape: BandShape, inverse: &[usize], d: &[f64]) -> Band {
    let nf = shape.n;
    let width = shape.kl + shape.ku + 1;
    let at = |row: usize, col: usize| {
        let (i, j) = (inverse[row], inverse[col]);
        j * width + shape.ku + i - j
    };
    let m = &model.matrices;
    let mut mass = vec![0.0; nf * width];
    let mut damping = vec![0.0; nf * width];
    let mut stiffness = vec![c64::new(0.0, 0.0); nf * width];
    // (`D` is powers of two: scaling is exact.)
    for t in m.mass.triplet_iter() {
        if t.row < nf && t.col < nf {
            mass[at(t.row, t.col)] += *t.val * (d[t.row] * d[t.col]);
        }
    }
    for t in m.damping.triplet_iter() {
        if t.row < nf && t.col < nf {
            damping[at(t.row, t.col)] += *t.val * (d[t.row] * d[t.col]);
        }
    }
    for t in m.stiffness.triplet_iter() {
        if t.row < nf && t.col < nf {
            stiffness[at(t.row, t.col)] += *t.val * (d[t.row] * d[t.col]);
        }
    }
    Band {
        shape,
        mass,
        damping,
        stiffness,
    }
}

/// `Z_ff(w)` into the band factor storage: the band from `M`, `C`, `K`, zeros in the fill
/// rows.
fn fill_band(b: &Band, omega: f64, ab: &mut [c64]) {
    let w2 = omega * omega;
    let BandShape { kl, ku, .. } = b.shape;
    let width = kl + ku + 1;
    let ldab = b.shape.ldab();
    let zero = c64::new(0.0, 0.0);
    for (j, col) in ab.chunks_exact_mut(ldab).enumerate() {
        let (fill, band) = col.split_at_mut(kl);
        fill.fill(zero);
        let range = j * width..(j + 1) * width;
        let (m, c, k) = (
            &b.mass[range.clone()],
            &b.damping[range.clone()],
            &b.stiffness[range],
        );
        for t in 0..width {
            band[t] = k[t] + c64::new(-w2 * m[t], omega * c[t]);
        }
    }
}

/// `Z_ff(w)`'s three diagonals from a band of width 3 (`kl = ku = 1`): column `j` holds
/// `A[j-1, j]`, `A[j, j]`, `A[j+1, j]`.
/// The supernodal engine: faer's AMD order and supernodal analysis of `Z_ff`'s pattern,
/// `D M D`, `D C D`, `D K D` on the reordered pattern and where each of its lower entries
/// goes in the factor; `None` if the analysis fails (the caller takes the sparse LU).
fn supernodal(
    model: &Model,
    pattern: &SymbolicSparseColMat<usize>,
    d: &[f64],
) -> Option<(Supernodal, Vec<usize>)> {
    let symbolic = SymbolicLdlt::new(pattern)?;
    let order = symbolic.order.clone();
    let inverse = invert(&order);
    let nf = pattern.ncols();
    let (col_ptr, row_idx) = (pattern.col_ptr(), pattern.row_idx());
    let mut entries = Vec::with_capacity(row_idx.len());
    for col in 0..nf {
        for &row in &row_idx[col_ptr[col]..col_ptr[col + 1]] {
            entries.push(Triplet::new(inverse[row], inverse[col], 0.0));
        }
    }
    let permuted = SparseColMat::<usize, f64>::try_new_from_triplets(nf, nf, &entries)
        .ok()?
        .symbolic()
        .to_owned()
        .ok()?;
    // `align` places entry (row, col) of the model's order; place (inverse[row],
    // inverse[col]) instead by aligning on the permuted pattern through the inverse.
    let m = &model.matrices;
    let owner = symbolic.owners();
    let (pc, pr) = (permuted.col_ptr(), permuted.row_idx());
    let mut target = vec![usize::MAX; pr.len()];
    for col in 0..nf {
        for k in pc[col]..pc[col + 1] {
            if pr[k] >= col {
                target[k] = symbolic.position(pr[k], col, &owner)?;
            }
        }
    }
    let engine = Supernodal {
        mass: align_permuted(&permuted, m.mass.as_ref(), d, &inverse),
        damping: align_permuted(&permuted, m.damping.as_ref(), d, &inverse),
        stiffness: align_permuted(&permuted, m.stiffness.as_ref(), d, &inverse),
        symbolic,
        pattern: permuted,
        target,
        fallback: OnceLock::new(),
    };
    Some((engine, order))
}

/// As [`align`], onto a pattern in the order `inverse[old] = new`.
fn align_permuted<T: Copy + Default + std::ops::AddAssign + std::ops::Mul<f64, Output = T>>(
    pattern: &SymbolicSparseColMat<usize>,
    mat: SparseColMatRef<'_, usize, T>,
    d: &[f64],
    inverse: &[usize],
) -> Vec<T> {
    let nf = pattern.ncols();
    let col_ptr = pattern.col_ptr();
    let row_idx = pattern.row_idx();
    let mut out = vec![T::default(); row_idx.len()];
    for t in mat.triplet_iter() {
        if t.row < nf && t.col < nf {
            let (row, col) = (inverse[t.row], inverse[t.col]);
            let range = col_ptr[col]..col_ptr[col + 1];
            let k = row_idx[range.clone()]
                .binary_search(&row)
                .expect("the pattern contains every entry");
            out[range.start + k] += *t.val * (d[t.row] * d[t.col]);
        }
    }
    out
}

/// The values of `D mat D`'s free-free block, aligned to `pattern` (which contains it).
fn align<T: Copy + Default + std::ops::AddAssign + std::ops::Mul<f64, Output = T>>(
    pattern: &SymbolicSparseColMat<usize>,
    mat: SparseColMatRef<'_, usize, T>,
    d: &[f64],
) -> Vec<T> {
    let nf = pattern.ncols();
    let col_ptr = pattern.col_ptr();
    let row_idx = pattern.row_idx();
    let mut out = vec![T::default(); row_idx.len()];
    for t in mat.triplet_iter() {
        if t.row < nf && t.col < nf {
            let range = col_ptr[t.col]..col_ptr[t.col + 1];
            let k = row_idx[range.clone()]
                .binary_search(&t.row)
                .expect("the pattern contains every entry");
            out[range.start + k] += *t.val * (d[t.row] * d[t.col]);
        }
    }
    out
}

fn column<T: Copy>(
    mat: SparseColMatRef<'_, usize, T>,
    col: usize,
) -> impl Iterator<Item = (usize, T)> + '_ {
    let rows = mat.symbolic().row_idx_of_col_raw(col);
    let vals = mat.val_of_col(col);
    rows.iter().zip(vals).map(|(r, v)| (*r, *v))
}

/// The free rows of an input's scaled right-hand side `D b / rho`, in the engine's
/// order, one entry a row.
fn rhs_entries(
    model: &Model,
    kind: &InputKind,
    inverse: &[usize],
    d: &[f64],
    rho: f64,
) -> Vec<RhsEntry> {
    let nf = model.n_free;
    let zero = c64::new(0.0, 0.0);
    // Column `p` of `-Z` scaled: `D_row * D_p`, and `rho = 1 / D_p`; a force: `D_row / rho`.
    let column_scale = match kind {
        InputKind::Displacement { coord } => d[*coord],
        InputKind::Force { .. } => 1.0 / rho,
    };
    let entry = |row: usize, mass: f64, damping: f64, stiffness: c64| {
        let f = d[row] * column_scale;
        RhsEntry {
            row: inverse[row],
            mass: mass * f,
            damping: damping * f,
            stiffness: stiffness * f,
        }
    };
    let mut entries: Vec<RhsEntry> = Vec::new();
    match kind {
        InputKind::Displacement { coord } => {
            // -Z_fp e_in: column `coord` of -Z, free rows only.
            let m = &model.matrices;
            for (row, v) in column(m.mass.as_ref(), *coord).filter(|e| e.0 < nf) {
                entries.push(entry(row, v, 0.0, zero));
            }
            for (row, v) in column(m.damping.as_ref(), *coord).filter(|e| e.0 < nf) {
                entries.push(entry(row, 0.0, v, zero));
            }
            for (row, v) in column(m.stiffness.as_ref(), *coord).filter(|e| e.0 < nf) {
                entries.push(entry(row, 0.0, 0.0, v));
            }
        }
        InputKind::Force { form } => {
            for &(i, c) in &form.terms {
                entries.push(entry(i, 0.0, 0.0, c64::new(-c, 0.0)));
            }
        }
    }
    entries.sort_by_key(|e| e.row);
    let mut merged: Vec<RhsEntry> = Vec::with_capacity(entries.len());
    for e in entries {
        match merged.last_mut() {
            Some(last) if last.row == e.row => {
                last.mass += e.mass;
                last.damping += e.damping;
                last.stiffness += e.stiffness;
            }
            _ => merged.push(e),
        }
    }
    merged
}

/// An output's form with its free coefficients scaled by `D` (the solve's `y = x / D`).
fn output_eval(
    model: &Model,
    output: &qcar_model::Output,
    inverse: &[usize],
    d: &[f64],
) -> OutputEval {
    let nf = model.n_free;
    let (form, gain) = match &output.kind {
        OutputKind::Displacement(form) => (form, Gain::One),
        OutputKind::Velocity(form) => (form, Gain::Velocity),
        OutputKind::Acceleration(form) => (form, Gain::Acceleration),
        OutputKind::Force { element } => (&model.elements[*element].form, Gain::Element(*element)),
    };
    let (free, prescribed): (Vec<_>, Vec<_>) = form.terms.iter().partition(|&&(i, _)| i < nf);
    let size = free
        .iter()
        .map(|&(i, c)| (c * d[i]).abs())
        .fold(0.0, f64::max);
    let sigma = if size > 0.0 && size.is_finite() {
        pow2(exponent(size))
    } else {
        1.0
    };
    OutputEval {
        free: free
            .into_iter()
            .map(|(i, c)| (inverse[i], c * d[i] / sigma))
            .collect(),
        prescribed,
        gain,
        sigma,
    }
}

/// An output as `factor * s^power * (row . x)` over all coordinates, `s = i w`:
/// displacement `(form, 0, 1)`, velocity `(form, 1, 1)`, acceleration `(form, 2, 1)`, and
/// an element's force `(d, p, coefficient)` with `p` = 0, 1, 2 for a spring (complex
/// coefficient `k (1 + i loss)`), a damper, and an inertial element.
pub fn output_row<'m>(
    model: &'m Model,
    output: &'m qcar_model::Output,
) -> (&'m LinearForm, u32, c64) {
    let one = c64::new(1.0, 0.0);
    match &output.kind {
        OutputKind::Displacement(form) => (form, 0, one),
        OutputKind::Velocity(form) => (form, 1, one),
        OutputKind::Acceleration(form) => (form, 2, one),
        OutputKind::Force { element } => {
            let e = &model.elements[*element];
            match e.kind.matrix() {
                MatrixKind::Stiffness => {
                    (&e.form, 0, c64::new(e.coefficient, e.coefficient * e.loss))
                }
                MatrixKind::Damping => (&e.form, 1, c64::new(e.coefficient, 0.0)),
                MatrixKind::Mass => (&e.form, 2, c64::new(e.coefficient, 0.0)),
            }
        }
    }
}

/// How a sweep runs.
#[derive(Clone, Copy, Default)]
pub struct SweepOptions<'a> {
    /// Run single-threaded (the result is bitwise the same either way).
    pub serial: bool,
    pub solver: Solver,
    /// Called with the number of frequencies just finished, from any thread.
    pub progress: Option<&'a (dyn Fn(usize) + Sync)>,
}

impl std::fmt::Debug for SweepOptions<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SweepOptions")
            .field("serial", &self.serial)
            .field("solver", &self.solver)
            .field("progress", &self.progress.is_some())
            .finish()
    }
}

/// The largest entry of `Z(w) = K + i w C - w^2 M` that a solve may meet: the
/// factorisation multiplies two entries (and squares them in magnitudes), so above
/// `sqrt(f64::MAX)`, about 1.3e154, the products overflow and the responses are NaN.
pub const ENTRY_LIMIT: f64 = 1.3e154;

/// Which term of `Z(w)` limits the frequencies a model can be evaluated at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Overflowing {
    /// `w^2 M`: the inertia.
    Mass,
    /// `w C`: the damping.
    Damping,
}

/// The largest frequency (Hz) at which every entry of `w^2 M` and `w C` stays below
/// [`ENTRY_LIMIT`], and the term that reaches it first; `None` for a model without mass
/// or damping, whose `Z` does not grow with frequency.
pub fn max_frequency_hz(model: &Model) -> Option<(f64, Overflowing)> {
    let largest = |vals: &[f64]| vals.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let m = largest(model.matrices.mass.val());
    let c = largest(model.matrices.damping.val());
    // w^2 m <= L and w c <= L.
    let by_mass = (m > 0.0).then(|| (ENTRY_LIMIT / m).sqrt() / TAU);
    let by_damping = (c > 0.0).then(|| ENTRY_LIMIT / c / TAU);
    match (by_mass, by_damping) {
        (Some(a), Some(b)) if b < a => Some((b, Overflowing::Damping)),
        (Some(a), _) => Some((a, Overflowing::Mass)),
        (None, Some(b)) => Some((b, Overflowing::Damping)),
        (None, None) => None,
    }
}

/// The sweep over the given frequencies (Hz), across all cores.
pub fn frequency_response(
    model: &Model,
    frequency_hz: &[f64],
) -> Result<FrequencyResponse, FrfError> {
    frequency_response_with(model, frequency_hz, &SweepOptions::default())
}

/// The sweep over the given frequencies (Hz), run as `options` say.
pub fn frequency_response_with(
    model: &Model,
    frequency_hz: &[f64],
    options: &SweepOptions<'_>,
) -> Result<FrequencyResponse, FrfError> {
    let system = SweepSystem::with_solver(model, options.solver)?;
    let n_freq = frequency_hz.len();
    let n_resp = system.n_responses();
    // One row of `stride` values per frequency (at least one, so that chunks are never
    // empty when there is nothing to report but singularity).
    let stride = n_resp.max(1);
    let mut flat = vec![c64::new(0.0, 0.0); n_freq * stride];
    // Per frequency: NaN where `Z_ff` is singular, else the estimated relative error.
    let mut status = vec![0.0f64; n_freq];
    let run = |ws: &mut SweepWorkspace, freqs: &[f64], rows: &mut [c64], flags: &mut [f64]| {
        let nan = c64::new(f64::NAN, f64::NAN);
        if system.is_tridiagonal() {
            // Two frequencies at a time (the tridiagonal solver overlaps them), then the
            // odd one.
            let pairs = freqs.len() / 2;
            let (rows2, rows1) = rows.split_at_mut(2 * pairs * stride);
            let (flags2, flags1) = flags.split_at_mut(2 * pairs);
            for ((f, row), flag) in freqs
                .chunks_exact(2)
                .zip(rows2.chunks_exact_mut(2 * stride))
                .zip(flags2.chunks_exact_mut(2))
            {
                let (a, b) = row.split_at_mut(stride);
                let omegas = [TAU * f[0], TAU * f[1]];
                let ok =
                    system.responses_pair_into(omegas, ws, [&mut a[..n_resp], &mut b[..n_resp]]);
                for (s, part) in [a, b].into_iter().enumerate() {
                    if ok[s] {
                        flag[s] = ws.pair_error[s];
                    } else {
                        flag[s] = f64::NAN;
                        part.fill(nan);
                    }
                }
            }
            if let [f] = freqs[2 * pairs..] {
                if system.responses_into(TAU * f, ws, &mut rows1[..n_resp]) {
                    flags1[0] = ws.error;
                } else {
                    flags1[0] = f64::NAN;
                    rows1.fill(nan);
                }
            }
        } else {
            for ((f, row), flag) in freqs
                .iter()
                .zip(rows.chunks_exact_mut(stride))
                .zip(flags.iter_mut())
            {
                if system.responses_into(TAU * f, ws, &mut row[..n_resp]) {
                    *flag = ws.error;
                } else {
                    *flag = f64::NAN;
                    row.fill(nan);
                }
            }
        }
        if let Some(progress) = options.progress {
            progress(freqs.len());
        }
    };
    let threads = if options.serial {
        1
    } else {
        rayon::current_num_threads()
    };
    // Enough chunks to balance the threads and to report progress often; each needs no
    // allocation of its own (one workspace per worker).
    // Even, so that the tridiagonal solver's pairs do not straddle chunks.
    let chunk = n_freq.div_ceil(threads * 32).max(1).next_multiple_of(2);
    if threads > 1 && n_freq > 1 {
        // One workspace per worker, made once, each worker taking the next chunk until
        // none is left: rayon's `for_each_init` makes one per job it splits off, and a
        // chain's workspace is about 200 bytes a coordinate, allocated and zeroed again
        // for every chunk. Which worker solves a chunk does not change its result.
        let chunks = frequency_hz
            .chunks(chunk)
            .zip(flat.chunks_mut(chunk * stride))
            .zip(status.chunks_mut(chunk));
        let workers = threads.min(n_freq.div_ceil(chunk));
        let queue = Mutex::new(chunks);
        rayon::scope(|scope| {
            for _ in 0..workers {
                scope.spawn(|_| {
                    let mut ws = system.workspace();
                    loop {
                        let next = queue.lock().unwrap_or_else(|e| e.into_inner()).next();
                        let Some(((freqs, rows), flags)) = next else {
                            break;
                        };
                        run(&mut ws, freqs, rows, flags);
                    }
                });
            }
        });
    } else {
        let mut ws = system.workspace();
        for ((freqs, rows), flags) in frequency_hz
            .chunks(chunk)
            .zip(flat.chunks_mut(chunk * stride))
            .zip(status.chunks_mut(chunk))
        {
            run(&mut ws, freqs, rows, flags);
        }
    }
    let responses = model
        .outputs
        .iter()
        .flat_map(|o| model.inputs.iter().map(move |i| (o, i)))
        .enumerate()
        .map(|(r, (o, i))| Response {
            output: o.name.clone(),
            input: i.name.clone(),
            values: flat.iter().skip(r).step_by(stride).copied().collect(),
        })
        .collect();
    let singular_hz = frequency_hz
        .iter()
        .zip(&status)
        .filter(|(_, s)| s.is_nan())
        .map(|(f, _)| *f)
        .collect();
    let inaccurate = frequency_hz
        .iter()
        .zip(&status)
        .filter(|(_, s)| **s > ACCURACY_TARGET)
        .map(|(&frequency_hz, &relative_error)| Inaccurate {
            frequency_hz,
            relative_error,
        })
        .collect();
    Ok(FrequencyResponse {
        frequency_hz: frequency_hz.to_vec(),
        responses,
        singular_hz,
        inaccurate,
    })
}
