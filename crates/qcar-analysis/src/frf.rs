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
use crate::ordering;
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::sparse::linalg::lu::{LuSymbolicParams, NumericLu, SymbolicLu, factorize_symbolic_lu};
use faer::sparse::{SparseColMat, SparseColMatRef, SymbolicSparseColMat, Triplet};
use faer::{Conj, Mat, MatMut, Par, c64};
use qcar_model::{InputKind, LinearForm, MatrixKind, Model, OutputKind};
use rayon::prelude::*;
use std::f64::consts::TAU;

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
}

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
    /// Banded where the reordered `Z_ff` is narrow (see [`BAND_FILL_LIMIT`]), else sparse LU.
    #[default]
    Auto,
    /// The banded LU whatever the bandwidth (a dense LU in band storage at worst).
    Banded,
    /// faer's sparse LU.
    SparseLu,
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

#[derive(Debug)]
enum Engine {
    Empty,
    Band(Band),
    Sparse(Sparse),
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
    free: Vec<(usize, f64)>,
    prescribed: Vec<(usize, f64)>,
    gain: Gain,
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
}

/// The buffers one frequency needs: the factor storage, pivots and solutions. One per
/// thread; reused from frequency to frequency.
pub struct SweepWorkspace {
    /// Band factor storage, or the values of `Z_ff` on the sparse pattern.
    values: Vec<c64>,
    ipiv: Vec<usize>,
    diag_inv: Vec<c64>,
    numeric: NumericLu<usize, c64>,
    stack: MemBuffer,
    /// The solutions, one column of `n_free` per input, in the engine's order.
    x: Vec<c64>,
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
        let (engine, order) = if nf == 0 {
            (Engine::Empty, Vec::new())
        } else {
            let col_ptr = pattern.col_ptr();
            let row_idx = pattern.row_idx();
            let order = match solver {
                Solver::SparseLu => None,
                _ => Some(ordering::reverse_cuthill_mckee(
                    &ordering::Graph::from_pattern(nf, col_ptr, row_idx),
                )),
            };
            let banded = order.as_ref().and_then(|order| {
                let inverse = invert(order);
                let (kl, ku) = ordering::bandwidths(nf, col_ptr, row_idx, &inverse);
                let shape = BandShape { n: nf, kl, ku };
                let narrow = nf <= SMALL_MODEL
                    || shape.len() <= BAND_FILL_LIMIT.saturating_mul(row_idx.len());
                (solver == Solver::Banded || narrow).then(|| band_values(model, shape, &inverse))
            });
            match (banded, order) {
                (Some(band), Some(order)) => (Engine::Band(band), order),
                _ => {
                    let symbolic =
                        factorize_symbolic_lu(pattern.as_ref(), LuSymbolicParams::default())
                            .map_err(factorisation_error)?;
                    let m = &model.matrices;
                    let sparse = Sparse {
                        mass: align(&pattern, m.mass.as_ref()),
                        damping: align(&pattern, m.damping.as_ref()),
                        stiffness: align(&pattern, m.stiffness.as_ref()),
                        pattern,
                        symbolic,
                    };
                    (Engine::Sparse(sparse), (0..nf).collect())
                }
            }
        };
        let inverse = invert(&order);
        let rhs = model
            .inputs
            .iter()
            .map(|input| rhs_entries(model, &input.kind, &inverse))
            .collect();
        let input_coord = model
            .inputs
            .iter()
            .map(|input| match input.kind {
                InputKind::Displacement { coord } => Some(coord),
                InputKind::Force { .. } => None,
            })
            .collect();
        let outputs = model
            .outputs
            .iter()
            .map(|output| output_eval(model, output, &inverse))
            .collect();
        Ok(SweepSystem {
            model,
            engine,
            order,
            rhs,
            input_coord,
            outputs,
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
            Engine::Band(b) if b.shape.is_tridiagonal() => (3 * nf * PAIR, StackReq::EMPTY),
            Engine::Band(b) => (b.shape.len(), StackReq::EMPTY),
            Engine::Sparse(s) => (
                s.pattern.row_idx().len(),
                s.symbolic
                    .factorize_numeric_lu_scratch::<c64>(Par::Seq, Default::default())
                    .or(s
                        .symbolic
                        .solve_in_place_scratch::<c64>(self.rhs.len(), Par::Seq)),
            ),
        };
        values.resize(len, zero);
        let pivots = match &self.engine {
            Engine::Band(b) if !b.shape.is_tridiagonal() => nf,
            _ => 0,
        };
        SweepWorkspace {
            values,
            ipiv: vec![0; pivots],
            diag_inv: vec![zero; pivots],
            numeric: NumericLu::new(),
            stack: MemBuffer::new(stack),
            x: vec![zero; nf * self.rhs.len() * self.batch()],
        }
    }

    /// How many frequencies one solve takes: two for the tridiagonal solver, else one.
    fn batch(&self) -> usize {
        if self.is_tridiagonal() { PAIR } else { 1 }
    }

    fn is_tridiagonal(&self) -> bool {
        matches!(&self.engine, Engine::Band(b) if b.shape.is_tridiagonal())
    }

    /// Solves `Z_ff(w) X = B` for every input into `ws.x`; `false` if `Z_ff` is singular
    /// at `omega` (a zero pivot or a non-finite solution).
    fn solve_into(&self, omega: f64, ws: &mut SweepWorkspace) -> bool {
        let nf = self.model.n_free;
        let w2 = omega * omega;
        let load_rhs = |x: &mut [c64]| self.load_rhs(omega, x);
        match &self.engine {
            Engine::Empty => true,
            Engine::Band(b) if b.shape.is_tridiagonal() => {
                // A chain: the tridiagonal solver, in one pass with the right-hand sides,
                // forming Z(w)'s entries as it goes.
                let z = |t: usize| b.stiffness[t] + c64::new(-w2 * b.mass[t], omega * b.damping[t]);
                let x = &mut ws.x[..nf * self.rhs.len()];
                load_rhs(x);
                band::solve_tridiagonal(nf, z, &mut ws.values, x, self.rhs.len())
            }
            Engine::Band(b) => {
                let shape = b.shape;
                fill_band(b, omega, &mut ws.values);
                if !band::factor(shape, &mut ws.values, &mut ws.ipiv, &mut ws.diag_inv) {
                    return false;
                }
                load_rhs(&mut ws.x);
                for col in ws.x.chunks_exact_mut(nf) {
                    band::solve(shape, &ws.values, &ws.ipiv, &ws.diag_inv, col);
                }
                all_finite(&ws.x)
            }
            Engine::Sparse(s) => {
                for (k, z) in ws.values.iter_mut().enumerate() {
                    *z = s.stiffness[k] + c64::new(-w2 * s.mass[k], omega * s.damping[k]);
                }
                let a = SparseColMatRef::new(s.pattern.as_ref(), &ws.values);
                let stack = MemStack::new(&mut ws.stack);
                let Ok(lu) = s.symbolic.factorize_numeric_lu(
                    &mut ws.numeric,
                    a,
                    Par::Seq,
                    stack,
                    Default::default(),
                ) else {
                    return false;
                };
                load_rhs(&mut ws.x);
                let n_in = self.rhs.len();
                if n_in > 0 {
                    let x = MatMut::from_column_major_slice_mut(&mut ws.x, nf, n_in);
                    lu.solve_in_place_with_conj(Conj::No, x, Par::Seq, stack);
                }
                all_finite(&ws.x)
            }
        }
    }

    /// Every response (output-major: for each output, one value per input) at one
    /// frequency `omega` (rad/s) into `out` (length [`SweepSystem::n_responses`]);
    /// `false`, with `out` untouched, where `Z_ff` is singular. Allocates nothing.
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
        let b = match &self.engine {
            Engine::Band(b) if self.is_tridiagonal() => b,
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

    /// The outputs at `omega` from the solutions `x` (one column per input).
    fn outputs_into(&self, omega: f64, x_all: &[c64], out: &mut [c64]) {
        let nf = self.model.n_free;
        let n_in = self.rhs.len();
        for (o, eval) in self.outputs.iter().enumerate() {
            let gain = match eval.gain {
                Gain::One => None,
                Gain::Velocity => Some(c64::new(0.0, omega)),
                Gain::Acceleration => Some(c64::new(-omega * omega, 0.0)),
                Gain::Element(e) => Some(self.model.elements[e].impedance(omega)),
            };
            for j in 0..n_in {
                let x = &x_all[j * nf..(j + 1) * nf];
                let mut acc = c64::new(0.0, 0.0);
                for &(row, c) in &eval.free {
                    acc += x[row] * c;
                }
                // The prescribed displacements for this input: unit amplitude on its
                // coordinate, zero elsewhere.
                if let Some(p) = self.input_coord[j] {
                    for &(i, c) in &eval.prescribed {
                        if i == p {
                            acc += c64::new(c, 0.0);
                        }
                    }
                }
                out[o * n_in + j] = match gain {
                    None => acc,
                    Some(g) => acc * g,
                };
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
        let x = Mat::from_fn(nf, self.rhs.len(), |i, j| ws.x[j * nf + inverse[i]]);
        *scratch = ws.values;
        ok.then_some(x)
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

/// `M`, `C`, `K`'s free-free blocks in band storage under `inverse[old] = new`.
fn band_values(model: &Model, shape: BandShape, inverse: &[usize]) -> Band {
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
    for t in m.mass.triplet_iter() {
        if t.row < nf && t.col < nf {
            mass[at(t.row, t.col)] += *t.val;
        }
    }
    for t in m.damping.triplet_iter() {
        if t.row < nf && t.col < nf {
            damping[at(t.row, t.col)] += *t.val;
        }
    }
    for t in m.stiffness.triplet_iter() {
        if t.row < nf && t.col < nf {
            stiffness[at(t.row, t.col)] += *t.val;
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
/// The values of `mat`'s free-free block, aligned to `pattern` (which contains it).
fn align<T: Copy + Default + std::ops::AddAssign>(
    pattern: &SymbolicSparseColMat<usize>,
    mat: SparseColMatRef<'_, usize, T>,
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
            out[range.start + k] += *t.val;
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

/// The free rows of an input's right-hand side, in the engine's order, one entry a row.
fn rhs_entries(model: &Model, kind: &InputKind, inverse: &[usize]) -> Vec<RhsEntry> {
    let nf = model.n_free;
    let zero = c64::new(0.0, 0.0);
    let entry = |row: usize, mass: f64, damping: f64, stiffness: c64| RhsEntry {
        row: inverse[row],
        mass,
        damping,
        stiffness,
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

fn output_eval(model: &Model, output: &qcar_model::Output, inverse: &[usize]) -> OutputEval {
    let nf = model.n_free;
    let (form, gain) = match &output.kind {
        OutputKind::Displacement(form) => (form, Gain::One),
        OutputKind::Velocity(form) => (form, Gain::Velocity),
        OutputKind::Acceleration(form) => (form, Gain::Acceleration),
        OutputKind::Force { element } => (&model.elements[*element].form, Gain::Element(*element)),
    };
    let (free, prescribed): (Vec<_>, Vec<_>) = form.terms.iter().partition(|&&(i, _)| i < nf);
    OutputEval {
        free: free.into_iter().map(|(i, c)| (inverse[i], c)).collect(),
        prescribed,
        gain,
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
    let mut singular = vec![false; n_freq];
    let run = |ws: &mut SweepWorkspace, freqs: &[f64], rows: &mut [c64], flags: &mut [bool]| {
        let nan = c64::new(f64::NAN, f64::NAN);
        // Two frequencies at a time (the tridiagonal solver overlaps them), then the odd one.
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
            let ok = system.responses_pair_into(omegas, ws, [&mut a[..n_resp], &mut b[..n_resp]]);
            for (s, part) in [a, b].into_iter().enumerate() {
                if !ok[s] {
                    flag[s] = true;
                    part.fill(nan);
                }
            }
        }
        if let [f] = freqs[2 * pairs..]
            && !system.responses_into(TAU * f, ws, &mut rows1[..n_resp])
        {
            flags1[0] = true;
            rows1.fill(nan);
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
    // allocation of its own (workspaces are per rayon job).
    // Even, so that the tridiagonal solver's pairs do not straddle chunks.
    let chunk = n_freq.div_ceil(threads * 32).max(1).next_multiple_of(2);
    if threads > 1 && n_freq > 1 {
        frequency_hz
            .par_chunks(chunk)
            .zip(flat.par_chunks_mut(chunk * stride))
            .zip(singular.par_chunks_mut(chunk))
            .for_each_init(
                || system.workspace(),
                |ws, ((freqs, rows), flags)| run(ws, freqs, rows, flags),
            );
    } else {
        let mut ws = system.workspace();
        for ((freqs, rows), flags) in frequency_hz
            .chunks(chunk)
            .zip(flat.chunks_mut(chunk * stride))
            .zip(singular.chunks_mut(chunk))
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
        .zip(&singular)
        .filter(|(_, s)| **s)
        .map(|(f, _)| *f)
        .collect();
    Ok(FrequencyResponse {
        frequency_hz: frequency_hz.to_vec(),
        responses,
        singular_hz,
    })
}
