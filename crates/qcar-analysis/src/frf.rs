//! Frequency response of every output to every input.
//!
//! With the coordinates split into free (f) and prescribed (p) ones and
//! `Z(w) = K + i w C - w^2 M`, a displacement input solves `Z_ff X_f = -Z_fp e_in` and a
//! force input `Z_ff X_f = F`. `Z_ff` has one sparsity pattern for every frequency (the
//! union of `M`, `C`, `K` and the diagonal), so the pattern and faer's symbolic LU are
//! built once, and each frequency only refills the values and refactors numerically.

use faer::Mat;
use faer::c64;
use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::{SparseColMat, SparseColMatRef, SymbolicSparseColMat, Triplet};
use qcar_model::{InputKind, LinearForm, MatrixKind, Model, OutputKind};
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

/// The free-free block of `Z(w)` on one fixed pattern, with `M`, `C`, `K` values aligned
/// to it, plus what the right-hand sides and outputs need.
#[derive(Debug)]
pub struct SweepSystem<'m> {
    model: &'m Model,
    pattern: SymbolicSparseColMat<usize>,
    mass: Vec<f64>,
    damping: Vec<f64>,
    stiffness: Vec<c64>,
    symbolic_lu: Option<SymbolicLu<usize>>,
}

impl<'m> SweepSystem<'m> {
    pub fn new(model: &'m Model) -> Result<Self, FrfError> {
        let nf = model.n_free;
        let m = &model.matrices;
        let mut entries: Vec<Triplet<usize, usize, f64>> =
            (0..nf).map(|i| Triplet::new(i, i, 0.0)).collect();
        let mut push_ff = |mat: SparseColMatRef<'_, usize, f64>| {
            for t in mat.triplet_iter() {
                if t.row < nf && t.col < nf {
                    entries.push(Triplet::new(t.row, t.col, 0.0));
                }
            }
        };
        push_ff(m.mass.as_ref());
        push_ff(m.damping.as_ref());
        for t in m.stiffness.as_ref().triplet_iter() {
            if t.row < nf && t.col < nf {
                entries.push(Triplet::new(t.row, t.col, 0.0));
            }
        }
        let pattern = SparseColMat::<usize, f64>::try_new_from_triplets(nf, nf, &entries)
            .map_err(|e| FrfError::Factorisation(format!("{e:?}")))?
            .symbolic()
            .to_owned()
            .map_err(|e| FrfError::Factorisation(format!("{e:?}")))?;
        let mass = align(&pattern, m.mass.as_ref());
        let damping = align(&pattern, m.damping.as_ref());
        let stiffness = align(&pattern, m.stiffness.as_ref());
        let symbolic_lu = if nf > 0 {
            Some(
                SymbolicLu::try_new(pattern.as_ref())
                    .map_err(|e| FrfError::Factorisation(format!("{e:?}")))?,
            )
        } else {
            None
        };
        Ok(SweepSystem {
            model,
            pattern,
            mass,
            damping,
            stiffness,
            symbolic_lu,
        })
    }

    /// `Z_ff(w)`'s values on the fixed pattern, written into `out`.
    fn fill(&self, omega: f64, out: &mut [c64]) {
        let w2 = omega * omega;
        for (k, z) in out.iter_mut().enumerate() {
            *z = self.stiffness[k] + c64::new(-w2 * self.mass[k], omega * self.damping[k]);
        }
    }

    /// The right-hand side of every input at `omega`, as the columns of an `n_free x
    /// n_inputs` matrix.
    fn rhs(&self, omega: f64) -> Mat<c64> {
        let model = self.model;
        let nf = model.n_free;
        let mut b = Mat::<c64>::zeros(nf, model.inputs.len());
        for (j, input) in model.inputs.iter().enumerate() {
            match &input.kind {
                InputKind::Displacement { coord } => {
                    // -Z_fp e_in: column `coord` of -Z, free rows only.
                    let w2 = omega * omega;
                    let m = &model.matrices;
                    let col = *coord;
                    for (row, v) in column(m.mass.as_ref(), col) {
                        if row < nf {
                            b[(row, j)] += c64::new(w2 * v, 0.0);
                        }
                    }
                    for (row, v) in column(m.damping.as_ref(), col) {
                        if row < nf {
                            b[(row, j)] -= c64::new(0.0, omega * v);
                        }
                    }
                    for (row, v) in column(m.stiffness.as_ref(), col) {
                        if row < nf {
                            b[(row, j)] -= v;
                        }
                    }
                }
                InputKind::Force { form } => {
                    for &(i, c) in &form.terms {
                        b[(i, j)] += c64::new(c, 0.0);
                    }
                }
            }
        }
        b
    }

    /// Solves `Z_ff(w) X = B` for every input at once; `None` if `Z_ff` is singular there.
    pub fn solve(&self, omega: f64, values: &mut Vec<c64>) -> Option<Mat<c64>> {
        let mut b = self.rhs(omega);
        let Some(symbolic) = &self.symbolic_lu else {
            return Some(b);
        };
        values.resize(self.pattern.row_idx().len(), c64::new(0.0, 0.0));
        self.fill(omega, values);
        let z = SparseColMatRef::new(self.pattern.as_ref(), values);
        let lu = Lu::try_new_with_symbolic(symbolic.clone(), z).ok()?;
        lu.solve_in_place(b.as_mut());
        let finite = (0..b.ncols())
            .all(|j| (0..b.nrows()).all(|i| b[(i, j)].re.is_finite() && b[(i, j)].im.is_finite()));
        finite.then_some(b)
    }
}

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

/// Evaluates `form` on the full coordinate vector `[x_f; y]`.
fn apply(form: &LinearForm, x_free: &Mat<c64>, col: usize, y: &[c64]) -> c64 {
    let nf = x_free.nrows();
    form.terms.iter().fold(c64::new(0.0, 0.0), |acc, &(i, c)| {
        let xi = if i < nf { x_free[(i, col)] } else { y[i - nf] };
        acc + xi * c
    })
}

impl SweepSystem<'_> {
    /// Every response (output-major: for each output, one value per input) at one
    /// frequency `omega` (rad/s); `None` where `Z_ff` is singular. `scratch` holds the
    /// values of `Z_ff` between calls.
    pub fn responses_at(&self, omega: f64, scratch: &mut Vec<c64>) -> Option<Vec<c64>> {
        let model = self.model;
        let x = self.solve(omega, scratch)?;
        let n_in = model.inputs.len();
        let np = model.n_prescribed();
        let mut out = vec![c64::new(0.0, 0.0); model.outputs.len() * n_in];
        let mut y = vec![c64::new(0.0, 0.0); np];
        for (j, input) in model.inputs.iter().enumerate() {
            // Prescribed displacements for this input: unit amplitude on its coordinate.
            y.iter_mut().for_each(|v| *v = c64::new(0.0, 0.0));
            if let InputKind::Displacement { coord } = input.kind {
                y[coord - model.n_free] = c64::new(1.0, 0.0);
            }
            for (o, output) in model.outputs.iter().enumerate() {
                out[o * n_in + j] = match &output.kind {
                    OutputKind::Displacement(form) => apply(form, &x, j, &y),
                    OutputKind::Velocity(form) => apply(form, &x, j, &y) * c64::new(0.0, omega),
                    OutputKind::Acceleration(form) => {
                        apply(form, &x, j, &y) * c64::new(-omega * omega, 0.0)
                    }
                    OutputKind::Force { element } => {
                        let e = &model.elements[*element];
                        e.impedance(omega) * apply(&e.form, &x, j, &y)
                    }
                };
            }
        }
        Some(out)
    }
}

/// The sweep over the given frequencies (Hz).
pub fn frequency_response(
    model: &Model,
    frequency_hz: &[f64],
) -> Result<FrequencyResponse, FrfError> {
    let system = SweepSystem::new(model)?;
    let mut responses: Vec<Response> = model
        .outputs
        .iter()
        .flat_map(|o| {
            model.inputs.iter().map(move |i| Response {
                output: o.name.clone(),
                input: i.name.clone(),
                values: Vec::with_capacity(frequency_hz.len()),
            })
        })
        .collect();
    let mut singular_hz = Vec::new();
    let mut scratch = Vec::new();
    for &f in frequency_hz {
        match system.responses_at(TAU * f, &mut scratch) {
            Some(values) => {
                for (r, v) in responses.iter_mut().zip(values) {
                    r.values.push(v);
                }
            }
            None => {
                singular_hz.push(f);
                for r in &mut responses {
                    r.values.push(c64::new(f64::NAN, f64::NAN));
                }
            }
        }
    }
    Ok(FrequencyResponse {
        frequency_hz: frequency_hz.to_vec(),
        responses,
        singular_hz,
    })
}
