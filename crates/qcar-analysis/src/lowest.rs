//! The lowest modes and poles of a model of any size: the `K` of smallest `|s|`, by
//! shift-invert Krylov-Schur on one sparse factorisation.
//!
//! - Modes: `(Re K_ff) phi = w^2 M_ff phi`. With a shift `sigma < 0` below the spectrum,
//!   `K - sigma M` is symmetric positive definite when the pencil is regular (also with
//!   rigid-body modes at 0 and massless coordinates), so faer's sparse Cholesky factors it
//!   once (its sparse LU if it is not definite: a negative stiffness). The operator
//!   `OP = (K - sigma M)^{-1} M` is self-adjoint in the `M` inner product; its eigenvalues
//!   `theta = 1 / (w^2 - sigma)` of largest size are the lowest modes. `M` may be singular:
//!   the start vector is taken in `range(OP)`, where `x^T M x` is a norm, and every Ritz
//!   vector is purged of the null-space components that round-off brings in by one more
//!   application of `OP` (Ericsson & Ruhe 1980, ARPACK's mode 3). The frequency is then the
//!   Rayleigh quotient of the purged vector, and its residual
//!   `|K x - w^2 M x| / ((|K| + w^2 |M|) |x|)` is checked.
//! - Poles: `Z(s) = s^2 M + s C + K` (K complex with loss), linearised as the first
//!   companion pencil `A z = s B z`, `A = [[0, I], [-K, -C]]`, `B = [[I, 0], [0, M]]`,
//!   `z = [x; s x]`. For `z = [a; b]`, `y = (A - sigma B)^{-1} B z` is
//!   `y1 = -Z(sigma)^{-1} (M b + (C + sigma M) a)`, `y2 = a + sigma y1`: one solve with one
//!   sparse LU of `Z(sigma)`. Its eigenvalues are `theta = 1 / (s - sigma)`; the infinite
//!   eigenvalues of a singular `M` map to `theta = 0` and never compete with the largest.
//!   `sigma = 0` gives the roots by `|s|`; a model whose `K_ff` is singular (a floating
//!   part) gets a tiny complex shift instead, `1e-8` of the root scale.
//!
//! faer has sparse factorisations but no sparse eigen-solver, so the Krylov-Schur iteration
//! (Stewart 2001: Arnoldi expansion, a restart onto the wanted Schur subspace, the Ritz
//! residual `|beta e_m^T y|` as the convergence test) is written here. Both use full
//! re-orthogonalisation (two classical Gram-Schmidt passes), which for the few tens of
//! basis vectors a restart keeps costs less than the solves.

use crate::eigen::{EigenError, Mode, Pole};
use faer::linalg::matmul::matmul;
use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Llt, Lu};
use faer::sparse::{SparseColMat, Triplet};
use faer::{Accum, Mat, MatMut, MatRef, Par, Side, c64};
use qcar_model::{InputKind, Model};
use std::f64::consts::TAU;

/// How many modes and poles `analyze` reports above the dense limit.
pub const ANALYZE_LOWEST: usize = 10;

/// Relative Ritz residual at which a Krylov eigenpair counts as converged.
const KRYLOV_TOL: f64 = 1e-12;

/// Restarts before the iteration gives up.
const MAX_RESTARTS: usize = 300;

/// The lowest poles with their shapes over the free coordinates (unit largest component).
#[derive(Debug, Clone)]
pub struct LowestPoles {
    pub poles: Vec<Pole>,
    pub shapes: Vec<Vec<c64>>,
    /// The shift of the shift-invert operator, rad/s.
    pub shift: c64,
}

/// The free-free blocks of M, C (real) and K (complex), sparse.
struct SparseFree {
    n: usize,
    m: SparseColMat<usize, f64>,
    c: SparseColMat<usize, f64>,
    k: SparseColMat<usize, c64>,
}

fn free_block<T: faer::traits::ComplexField + Copy>(
    a: &SparseColMat<usize, T>,
    n: usize,
) -> Result<SparseColMat<usize, T>, EigenError> {
    let entries: Vec<Triplet<usize, usize, T>> = a
        .triplet_iter()
        .filter(|t| t.row < n && t.col < n)
        .map(|t| Triplet::new(t.row, t.col, *t.val))
        .collect();
    SparseColMat::try_new_from_triplets(n, n, &entries)
        .map_err(|e| EigenError::NoConvergence(format!("sparse assembly: {e:?}")))
}

fn sparse_free(model: &Model) -> Result<SparseFree, EigenError> {
    let n = model.n_free;
    let mats = &model.matrices;
    Ok(SparseFree {
        n,
        m: free_block(&mats.mass, n)?,
        c: free_block(&mats.damping, n)?,
        k: free_block(&mats.stiffness, n)?,
    })
}

/// `y = A x` (overwrites `y`).
fn mul_real(a: &SparseColMat<usize, f64>, x: &[f64], y: &mut [f64]) {
    y.iter_mut().for_each(|v| *v = 0.0);
    let a = a.as_ref();
    let (rows, vals) = (a.symbolic().row_idx(), a.val());
    for (j, &xj) in x.iter().enumerate() {
        if xj != 0.0 {
            for p in a.symbolic().col_range(j) {
                y[rows[p]] += vals[p] * xj;
            }
        }
    }
}

/// `y += alpha A x` for a real `A` and complex vectors.
fn mul_add_real_c(a: &SparseColMat<usize, f64>, alpha: c64, x: &[c64], y: &mut [c64]) {
    let a = a.as_ref();
    let (rows, vals) = (a.symbolic().row_idx(), a.val());
    for (j, &xj) in x.iter().enumerate() {
        let t = alpha * xj;
        if t != c64::new(0.0, 0.0) {
            for p in a.symbolic().col_range(j) {
                y[rows[p]] += t * vals[p];
            }
        }
    }
}

/// `y += A x` for a complex `A`.
fn mul_add_c(a: &SparseColMat<usize, c64>, x: &[c64], y: &mut [c64]) {
    let a = a.as_ref();
    let (rows, vals) = (a.symbolic().row_idx(), a.val());
    for (j, &xj) in x.iter().enumerate() {
        if xj != c64::new(0.0, 0.0) {
            for p in a.symbolic().col_range(j) {
                y[rows[p]] += vals[p] * xj;
            }
        }
    }
}

/// The largest column sum of `|A|`.
fn norm1<T: Copy>(a: &SparseColMat<usize, T>, abs: impl Fn(T) -> f64) -> f64 {
    let a = a.as_ref();
    (0..a.ncols())
        .map(|j| a.val_of_col(j).iter().map(|&v| abs(v)).sum::<f64>())
        .fold(0.0, f64::max)
}

/// A sparse symmetric factorisation: Cholesky where the matrix is definite, LU otherwise.
enum RealFactor {
    Llt(Llt<usize, f64>),
    Lu(Box<Lu<usize, f64>>),
}

impl RealFactor {
    fn new(a: &SparseColMat<usize, f64>) -> Result<Self, EigenError> {
        match a.sp_cholesky(Side::Lower) {
            Ok(l) => Ok(RealFactor::Llt(l)),
            Err(_) => a
                .sp_lu()
                .map(|lu| RealFactor::Lu(Box::new(lu)))
                .map_err(|e| EigenError::NoConvergence(format!("sparse LU: {e:?}"))),
        }
    }

    fn solve(&self, x: &mut [f64]) {
        let n = x.len();
        let rhs = MatMut::from_column_major_slice_mut(x, n, 1);
        match self {
            RealFactor::Llt(l) => l.solve_in_place(rhs),
            RealFactor::Lu(l) => l.solve_in_place(rhs),
        }
    }
}

/// A deterministic pseudo-random vector (xorshift), entries in `[-1, 1)`.
fn random_vector(n: usize, seed: u64) -> Vec<f64> {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    (0..n)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        })
        .collect()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn col(v: &[f64]) -> MatRef<'_, f64> {
    MatRef::from_column_major_slice(v, v.len(), 1)
}

fn col_c(v: &[c64]) -> MatRef<'_, c64> {
    MatRef::from_column_major_slice(v, v.len(), 1)
}

/// `w -= V (V^T bw)`, the coefficients added to `total`: one Gram-Schmidt pass in the
/// inner product whose Gram vector of `w` is `bw`.
fn project_out(v: MatRef<'_, f64>, w: &mut [f64], bw: &[f64], total: &mut [f64]) {
    let mut coef = Mat::<f64>::zeros(v.ncols(), 1);
    matmul(
        &mut coef,
        Accum::Replace,
        v.transpose(),
        col(bw),
        1.0,
        Par::Seq,
    );
    let n = w.len();
    matmul(
        MatMut::from_column_major_slice_mut(w, n, 1),
        Accum::Add,
        v,
        &coef,
        -1.0,
        Par::Seq,
    );
    total
        .iter_mut()
        .enumerate()
        .for_each(|(i, t)| *t += coef[(i, 0)]);
}

/// `w -= V (V^H w)`, Euclidean, the coefficients added to `total`.
fn project_out_c(v: MatRef<'_, c64>, w: &mut [c64], total: &mut [c64]) {
    let mut coef = Mat::<c64>::zeros(v.ncols(), 1);
    matmul(
        &mut coef,
        Accum::Replace,
        v.adjoint(),
        col_c(w),
        c64::new(1.0, 0.0),
        Par::Seq,
    );
    let n = w.len();
    matmul(
        MatMut::from_column_major_slice_mut(w, n, 1),
        Accum::Add,
        v,
        &coef,
        c64::new(-1.0, 0.0),
        Par::Seq,
    );
    total
        .iter_mut()
        .enumerate()
        .for_each(|(i, t)| *t += coef[(i, 0)]);
}

/// The Krylov basis size for `nev` wanted pairs (ARPACK's default `2 nev + 1`, at least
/// 20), or `None` when the problem is too small for a Krylov method to pay.
fn basis_size(nev: usize, n: usize) -> Option<usize> {
    let ncv = (2 * nev + 1).max(20);
    (ncv < n).then_some(ncv)
}

/// Converged eigenpairs of a Krylov-Schur run: `theta` and the vectors (columns).
struct Converged<T> {
    theta: Vec<T>,
    vectors: Mat<T>,
}

/// Krylov-Schur for an operator that is self-adjoint in the inner product
/// `<x, y> = x^T B y` (B semi-definite, the start in `range(op)`): the `nev` eigenpairs
/// of largest `|theta|`, fewer when the operator's range has fewer dimensions.
fn symmetric_krylov_schur(
    n: usize,
    nev: usize,
    op: &dyn Fn(&[f64], &mut [f64]),
    b: &dyn Fn(&[f64], &mut [f64]),
) -> Result<Converged<f64>, EigenError> {
    let ncv = basis_size(nev, n).unwrap_or(n.saturating_sub(1)).max(1);
    let mut v = Mat::<f64>::zeros(n, ncv + 1);
    let mut h = Mat::<f64>::zeros(ncv + 1, ncv);
    let mut w = vec![0.0; n];
    let mut bw = vec![0.0; n];
    let mut seed = 1;

    // A start vector in range(op), B-normalised; `None` if op has nothing left outside
    // the first `j` basis vectors.
    // The random vector is taken out of the basis before `op` is applied, so that the
    // directions found already (which `op` may stretch by many decades) do not swamp it.
    let fresh = |v: &Mat<f64>, j: usize, seed: u64, w: &mut Vec<f64>, bw: &mut Vec<f64>| {
        let mut x = random_vector(n, seed);
        let orth = |x: &mut Vec<f64>, bx: &mut Vec<f64>| {
            for _ in 0..2 {
                if j > 0 {
                    b(x, bx);
                    let mut total = vec![0.0; j];
                    project_out(v.subcols(0, j), x, bx, &mut total);
                }
            }
        };
        orth(&mut x, bw);
        op(&x, w);
        b(w, bw);
        let before = dot(w, bw).max(0.0).sqrt();
        orth(w, bw);
        b(w, bw);
        let norm = dot(w, bw).max(0.0).sqrt();
        (norm.is_finite() && norm > 1e-8 * before && norm > 0.0).then_some(norm)
    };

    match fresh(&v, 0, seed, &mut w, &mut bw) {
        Some(norm) => (0..n).for_each(|i| v[(i, 0)] = w[i] / norm),
        None => {
            return Ok(Converged {
                theta: Vec::new(),
                vectors: Mat::zeros(n, 0),
            });
        }
    }
    let mut k = 0;
    for _restart in 0..MAX_RESTARTS {
        let mut size = ncv;
        let mut exhausted = false;
        let mut j = k;
        while j < ncv {
            op(v.col_as_slice(j), &mut w);
            let mut coef_total = vec![0.0; j + 1];
            // Gram-Schmidt in the B inner product, a second pass only where the first
            // cancelled much (Daniel, Gragg, Kaufman & Stewart's test).
            b(&w, &mut bw);
            let before = dot(&w, &bw).max(0.0).sqrt();
            project_out(v.subcols(0, j + 1), &mut w, &bw, &mut coef_total);
            b(&w, &mut bw);
            let mut beta = dot(&w, &bw).max(0.0).sqrt();
            if beta < std::f64::consts::FRAC_1_SQRT_2 * before {
                project_out(v.subcols(0, j + 1), &mut w, &bw, &mut coef_total);
                b(&w, &mut bw);
                beta = dot(&w, &bw).max(0.0).sqrt();
            }
            (0..=j).for_each(|i| h[(i, j)] = coef_total[i]);
            let scale = coef_total.iter().map(|c| c * c).sum::<f64>().sqrt();
            if beta > 1e-10 * scale {
                h[(j + 1, j)] = beta;
                (0..n).for_each(|i| v[(i, j + 1)] = w[i] / beta);
            } else {
                // An invariant subspace: go on with a fresh direction, if any is left.
                seed += 1;
                h[(j + 1, j)] = 0.0;
                match fresh(&v, j + 1, seed, &mut w, &mut bw) {
                    Some(norm) => (0..n).for_each(|i| v[(i, j + 1)] = w[i] / norm),
                    None => {
                        size = j + 1;
                        exhausted = true;
                        break;
                    }
                }
            }
            j += 1;
        }
        let t = Mat::<f64>::from_fn(size, size, |i, j| 0.5 * (h[(i, j)] + h[(j, i)]));
        let evd = t
            .self_adjoint_eigen(Side::Lower)
            .map_err(|e| EigenError::NoConvergence(format!("{e:?}")))?;
        let theta = evd.S().column_vector();
        let y = evd.U();
        let mut order: Vec<usize> = (0..size).collect();
        order.sort_by(|&a, &b| theta[b].abs().total_cmp(&theta[a].abs()));
        let beta_last = if exhausted { 0.0 } else { h[(size, size - 1)] };
        let theta_max = theta[order[0]].abs();
        let wanted = nev.min(size);
        let converged = order[..wanted].iter().all(|&i| {
            let r = (beta_last * y[(size - 1, i)]).abs();
            r <= KRYLOV_TOL * theta[i].abs().max(1e-3 * theta_max)
        });
        if converged || exhausted {
            let keep: Vec<usize> = order[..wanted]
                .iter()
                .copied()
                .filter(|&i| theta[i].abs() > 1e-13 * theta_max)
                .collect();
            let ysel = Mat::<f64>::from_fn(size, keep.len(), |r, c| y[(r, keep[c])]);
            return Ok(Converged {
                theta: keep.iter().map(|&i| theta[i]).collect(),
                vectors: v.subcols(0, size) * &ysel,
            });
        }
        // Restart onto the `keep` wanted Ritz vectors; v_{size} follows them.
        let keep = (wanted + (size - wanted) / 2).min(size - 1);
        let ysel = Mat::<f64>::from_fn(size, keep, |r, c| y[(r, order[c])]);
        let vk = v.subcols(0, size) * &ysel;
        let next: Vec<f64> = v.col_as_slice(size).to_vec();
        v.subcols_mut(0, keep).copy_from(&vk);
        v.col_as_slice_mut(keep).copy_from_slice(&next);
        h.fill(0.0);
        for c in 0..keep {
            h[(c, c)] = theta[order[c]];
            h[(keep, c)] = beta_last * y[(size - 1, order[c])];
        }
        k = keep;
    }
    Err(EigenError::NoConvergence(format!(
        "shift-invert Lanczos: {nev} modes not converged after {MAX_RESTARTS} restarts"
    )))
}

/// Krylov-Schur for a general complex operator, Euclidean inner product: the `nev`
/// eigenpairs of largest `|theta|` (eigenvalues numerically 0 dropped).
fn general_krylov_schur(
    n: usize,
    nev: usize,
    op: &dyn Fn(&[c64], &mut [c64]),
) -> Result<Converged<c64>, EigenError> {
    let ncv = basis_size(nev, n).unwrap_or(n.saturating_sub(1)).max(1);
    let mut v = Mat::<c64>::zeros(n, ncv + 1);
    let mut h = Mat::<c64>::zeros(ncv + 1, ncv);
    let mut w = vec![c64::new(0.0, 0.0); n];
    let mut seed = 1;
    let norm = |x: &[c64]| x.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt();

    // Applied three times to a random vector, so that the start has no components along
    // the nilpotent part (the infinite eigenvalues of index up to 3).
    // Applied three times to a random vector, so that the start has no components along
    // the nilpotent part (the infinite eigenvalues of index up to 3); taken out of the
    // basis before each application, so that the directions found already do not swamp it.
    let fresh = |v: &Mat<c64>, j: usize, seed: u64, w: &mut Vec<c64>, scale: f64| {
        let mut x: Vec<c64> = random_vector(n, seed)
            .into_iter()
            .map(|a| c64::new(a, 0.0))
            .collect();
        let orth = |x: &mut Vec<c64>| {
            for _ in 0..2 {
                if j > 0 {
                    let mut total = vec![c64::new(0.0, 0.0); j];
                    project_out_c(v.subcols(0, j), x, &mut total);
                }
            }
        };
        let mut last = 0.0;
        for _ in 0..3 {
            orth(&mut x);
            op(&x, w);
            let before = norm(w);
            orth(w);
            let s = norm(w);
            if !(s.is_finite() && s > 0.0) {
                return None;
            }
            last = s / before.max(scale);
            x.iter_mut().zip(w.iter()).for_each(|(a, b)| *a = b / s);
        }
        w.copy_from_slice(&x);
        // Nothing left outside the basis: what op leaves is round-off of its largest
        // eigenvalues (`scale`, the largest entry of H so far).
        (last > 1e-13).then_some(1.0)
    };
    match fresh(&v, 0, seed, &mut w, 0.0) {
        Some(s) => (0..n).for_each(|i| v[(i, 0)] = w[i] / s),
        None => {
            return Ok(Converged {
                theta: Vec::new(),
                vectors: Mat::zeros(n, 0),
            });
        }
    }
    let mut k = 0;
    for _restart in 0..MAX_RESTARTS {
        let mut size = ncv;
        let mut exhausted = false;
        let mut j = k;
        while j < ncv {
            op(v.col_as_slice(j), &mut w);
            let before = norm(&w);
            let mut coef_total = vec![c64::new(0.0, 0.0); j + 1];
            project_out_c(v.subcols(0, j + 1), &mut w, &mut coef_total);
            let mut beta = norm(&w);
            if beta < std::f64::consts::FRAC_1_SQRT_2 * before {
                project_out_c(v.subcols(0, j + 1), &mut w, &mut coef_total);
                beta = norm(&w);
            }
            (0..=j).for_each(|i| h[(i, j)] = coef_total[i]);
            if beta > 1e-10 * before {
                h[(j + 1, j)] = c64::new(beta, 0.0);
                (0..n).for_each(|i| v[(i, j + 1)] = w[i] / beta);
            } else {
                seed += 1;
                h[(j + 1, j)] = c64::new(0.0, 0.0);
                let scale = (0..=j)
                    .flat_map(|c| (0..=c + 1).map(move |r| (r, c)))
                    .map(|(r, c)| h[(r, c)].norm())
                    .fold(0.0, f64::max);
                match fresh(&v, j + 1, seed, &mut w, scale) {
                    Some(s) => (0..n).for_each(|i| v[(i, j + 1)] = w[i] / s),
                    None => {
                        size = j + 1;
                        exhausted = true;
                        break;
                    }
                }
            }
            j += 1;
        }
        let hm = Mat::<c64>::from_fn(size, size, |i, j| h[(i, j)]);
        let evd = hm
            .eigen()
            .map_err(|e| EigenError::NoConvergence(format!("{e:?}")))?;
        let theta = evd.S().column_vector();
        let u = evd.U();
        // Unit eigenvectors of the projected matrix.
        let y = Mat::<c64>::from_fn(size, size, |r, c| {
            let s = (0..size).map(|i| u[(i, c)].norm_sqr()).sum::<f64>().sqrt();
            u[(r, c)] / s
        });
        let mut order: Vec<usize> = (0..size).collect();
        order.sort_by(|&a, &b| theta[b].norm().total_cmp(&theta[a].norm()));
        let beta_last = if exhausted {
            0.0
        } else {
            h[(size, size - 1)].re
        };
        let theta_max = theta[order[0]].norm();
        let wanted = nev.min(size);
        let converged = order[..wanted].iter().all(|&i| {
            let r = (y[(size - 1, i)] * beta_last).norm();
            r <= KRYLOV_TOL * theta[i].norm().max(1e-3 * theta_max)
        });
        if converged || exhausted {
            let keep: Vec<usize> = order[..wanted]
                .iter()
                .copied()
                .filter(|&i| theta[i].norm() > 1e-13 * theta_max)
                .collect();
            let ysel = Mat::<c64>::from_fn(size, keep.len(), |r, c| y[(r, keep[c])]);
            return Ok(Converged {
                theta: keep.iter().map(|&i| theta[i]).collect(),
                vectors: v.subcols(0, size) * &ysel,
            });
        }
        // Restart onto an orthonormal basis Q of the wanted Ritz vectors: an invariant
        // subspace of H, so H Q = Q S with S = Q^H H Q, and the residual row follows Q.
        let keep = (wanted + (size - wanted) / 2).min(size - 1);
        let ysel = Mat::<c64>::from_fn(size, keep, |r, c| y[(r, order[c])]);
        let q = ysel.qr().compute_thin_Q();
        let s = q.adjoint() * &hm * &q;
        let vk = v.subcols(0, size) * &q;
        let next: Vec<c64> = v.col_as_slice(size).to_vec();
        v.subcols_mut(0, keep).copy_from(&vk);
        v.col_as_slice_mut(keep).copy_from_slice(&next);
        h.fill(c64::new(0.0, 0.0));
        for c in 0..keep {
            for r in 0..keep {
                h[(r, c)] = s[(r, c)];
            }
            h[(keep, c)] = q[(size - 1, c)] * beta_last;
        }
        k = keep;
    }
    Err(EigenError::NoConvergence(format!(
        "shift-invert Arnoldi: {nev} poles not converged after {MAX_RESTARTS} restarts"
    )))
}

/// The `count` lowest undamped modes of `(Re K_ff, M_ff)`, sorted by frequency, each as
/// [`crate::modes`] gives it (unit modal mass shape, modal mass, participation, energy
/// shares). Small models (fewer coordinates than a Krylov basis) go to the dense solver.
pub fn lowest_modes(model: &Model, count: usize) -> Result<Vec<Mode>, EigenError> {
    let n = model.n_free;
    if count == 0 || n == 0 {
        return Ok(Vec::new());
    }
    if basis_size(count, n).is_none() {
        let mut all = crate::eigen::modes(model)?;
        all.truncate(count);
        return Ok(all);
    }
    let sys = sparse_free(model)?;
    let kr = real_part(&sys.k)?;
    // The shift: a hundredth of the smallest diagonal ratio K_ii / M_ii below zero, far
    // under the lowest mode yet far from making K - sigma M as singular as K may be.
    let mut ratio = f64::INFINITY;
    let (kd, md) = (diagonal(&kr), diagonal(&sys.m));
    for i in 0..n {
        if md[i] > 0.0 && kd[i] > 0.0 {
            ratio = ratio.min(kd[i] / md[i]);
        }
    }
    if !ratio.is_finite() {
        ratio = norm1(&kr, f64::abs) / norm1(&sys.m, f64::abs).max(f64::MIN_POSITIVE);
    }
    if !(ratio.is_finite() && ratio > 0.0) {
        return Ok(Vec::new()); // nothing carries mass
    }
    let sigma = -1e-2 * ratio;
    let shifted = add_scaled(&kr, &sys.m, -sigma)?;
    let factor = RealFactor::new(&shifted)?;
    let m = &sys.m;
    let op = |x: &[f64], y: &mut [f64]| {
        mul_real(m, x, y);
        factor.solve(y);
    };
    let b = |x: &[f64], y: &mut [f64]| mul_real(m, x, y);
    let found = symmetric_krylov_schur(n, count, &op, &b)?;

    let (nk, nm) = (norm1(&kr, f64::abs), norm1(m, f64::abs));
    let influence = input_influences(model, &sys, &kr)?;
    let mut modes = Vec::with_capacity(found.theta.len());
    let mut kx = vec![0.0; n];
    let mut mx = vec![0.0; n];
    let mut worst: f64 = 0.0;
    for (j, &theta) in found.theta.iter().enumerate() {
        // Purge: x = OP (V y) / theta, then unit M-norm and the Rayleigh quotient.
        let mut x = vec![0.0; n];
        op(found.vectors.col_as_slice(j), &mut x);
        x.iter_mut().for_each(|v| *v /= theta);
        mul_real(m, &x, &mut mx);
        let mass = dot(&x, &mx);
        if !(mass.is_finite() && mass > 0.0) {
            continue;
        }
        let scale = 1.0 / mass.sqrt();
        x.iter_mut().for_each(|v| *v *= scale);
        mx.iter_mut().for_each(|v| *v *= scale);
        mul_real(&kr, &x, &mut kx);
        let w2 = dot(&x, &kx);
        let res = kx
            .iter()
            .zip(&mx)
            .map(|(a, b)| (a - w2 * b).powi(2))
            .sum::<f64>()
            .sqrt();
        let xn = dot(&x, &x).sqrt();
        worst = worst.max(res / ((nk + w2.abs() * nm) * xn));
        modes.push(finish_mode(model, x, w2, &influence));
    }
    if worst > 1e-8 {
        return Err(EigenError::NoConvergence(format!(
            "shift-invert Lanczos: relative residual {worst:.1e} of the lowest modes"
        )));
    }
    modes.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
    modes.truncate(count);
    Ok(modes)
}

/// A mode from its unit-modal-mass shape, as the dense `modes` builds it.
fn finish_mode(model: &Model, mut shape: Vec<f64>, w2: f64, influence: &[Vec<f64>]) -> Mode {
    let (imax, _) =
        shape.iter().enumerate().fold(
            (0, 0.0),
            |best, (i, v)| {
                if v.abs() > best.1 { (i, v.abs()) } else { best }
            },
        );
    if shape[imax] < 0.0 {
        shape.iter_mut().for_each(|v| *v = -*v);
    }
    let peak = shape[imax].abs();
    let modal_mass = if peak > 0.0 { 1.0 / (peak * peak) } else { 0.0 };
    let participation = influence.iter().map(|g| dot(&shape, g)).collect();
    let mut energies = crate::eigen::inertial_energies(model, |c| faer::c64::new(shape[c], 0.0));
    let total: f64 = energies.iter().map(|(_, e)| e).sum();
    if total > 0.0 {
        energies.iter_mut().for_each(|(_, e)| *e /= total);
    }
    Mode {
        frequency_hz: w2.max(0.0).sqrt() / TAU,
        shape,
        modal_mass,
        participation,
        kinetic_energy_fraction: energies,
    }
}

/// Per input, `g` with participation `phi^T g`, as the dense `modes` defines it: `F` for a
/// force, `M_ff r + M_fp e` for a base input, `r` the static response to it by
/// `Re K_ff + 1e-12 |K| I` (the same tiny shift keeps a floating part finite).
fn input_influences(
    model: &Model,
    sys: &SparseFree,
    kr: &SparseColMat<usize, f64>,
) -> Result<Vec<Vec<f64>>, EigenError> {
    let n = sys.n;
    let mats = &model.matrices;
    let mut factor: Option<RealFactor> = None;
    let mut out = Vec::new();
    // One influence per column the sweep solves (a delayed input's own coordinate
    // too), folded into its source below: the static response (`w = 0`, where every
    // delay factor is 1) to an input is the sum over its paths.
    for kind in &crate::frf::input_columns(model) {
        let g = match kind {
            InputKind::Force { form } => {
                let mut g = vec![0.0; n];
                for &(i, v) in &form.terms {
                    if i < n {
                        g[i] += v;
                    }
                }
                g
            }
            InputKind::Displacement { coord } => {
                if factor.is_none() {
                    let frob = kr.val().iter().map(|v| v * v).sum::<f64>().sqrt();
                    let shift = 1e-12 * frob.max(f64::MIN_POSITIVE);
                    let eye = SparseColMat::<usize, f64>::try_new_from_triplets(
                        n,
                        n,
                        &(0..n).map(|i| Triplet::new(i, i, 1.0)).collect::<Vec<_>>(),
                    )
                    .map_err(|e| EigenError::NoConvergence(format!("{e:?}")))?;
                    factor = Some(RealFactor::new(&add_scaled(kr, &eye, shift)?)?);
                }
                let mut r = vec![0.0; n];
                let mut m_fp = vec![0.0; n];
                for t in mats.stiffness.triplet_iter() {
                    if t.col == *coord && t.row < n {
                        r[t.row] -= t.val.re;
                    }
                }
                for t in mats.mass.triplet_iter() {
                    if t.col == *coord && t.row < n {
                        m_fp[t.row] += *t.val;
                    }
                }
                factor.as_ref().expect("factored above").solve(&mut r);
                let mut g = vec![0.0; n];
                mul_real(&sys.m, &r, &mut g);
                g.iter_mut()
                    .zip(&m_fp)
                    .map(|(a, b)| {
                        let v = *a + b;
                        if v.is_finite() { v } else { f64::NAN }
                    })
                    .collect()
            }
        };
        out.push(g);
    }
    let n_in = model.inputs.len();
    for (k, d) in model.delayed.iter().enumerate() {
        let (head, tail) = out.split_at_mut(n_in);
        for (a, b) in head[d.source].iter_mut().zip(&tail[k]) {
            *a += b;
        }
    }
    out.truncate(n_in);
    Ok(out)
}

fn real_part(k: &SparseColMat<usize, c64>) -> Result<SparseColMat<usize, f64>, EigenError> {
    let entries: Vec<Triplet<usize, usize, f64>> = k
        .triplet_iter()
        .map(|t| Triplet::new(t.row, t.col, t.val.re))
        .collect();
    SparseColMat::try_new_from_triplets(k.nrows(), k.ncols(), &entries)
        .map_err(|e| EigenError::NoConvergence(format!("sparse assembly: {e:?}")))
}

fn diagonal(a: &SparseColMat<usize, f64>) -> Vec<f64> {
    let mut d = vec![0.0; a.nrows()];
    for t in a.triplet_iter() {
        if t.row == t.col {
            d[t.row] += *t.val;
        }
    }
    d
}

/// `A + alpha B`, with every diagonal entry present.
fn add_scaled(
    a: &SparseColMat<usize, f64>,
    b: &SparseColMat<usize, f64>,
    alpha: f64,
) -> Result<SparseColMat<usize, f64>, EigenError> {
    let n = a.nrows();
    let mut entries: Vec<Triplet<usize, usize, f64>> =
        (0..n).map(|i| Triplet::new(i, i, 0.0)).collect();
    entries.extend(a.triplet_iter().map(|t| Triplet::new(t.row, t.col, *t.val)));
    entries.extend(
        b.triplet_iter()
            .map(|t| Triplet::new(t.row, t.col, alpha * *t.val)),
    );
    SparseColMat::try_new_from_triplets(n, n, &entries)
        .map_err(|e| EigenError::NoConvergence(format!("sparse assembly: {e:?}")))
}

/// `K + sigma C + sigma^2 M`, complex, every diagonal entry present.
fn dynamic_stiffness(sys: &SparseFree, sigma: c64) -> Result<SparseColMat<usize, c64>, EigenError> {
    let n = sys.n;
    let mut entries: Vec<Triplet<usize, usize, c64>> = (0..n)
        .map(|i| Triplet::new(i, i, c64::new(0.0, 0.0)))
        .collect();
    entries.extend(
        sys.k
            .triplet_iter()
            .map(|t| Triplet::new(t.row, t.col, *t.val)),
    );
    entries.extend(
        sys.c
            .triplet_iter()
            .map(|t| Triplet::new(t.row, t.col, sigma * *t.val)),
    );
    entries.extend(
        sys.m
            .triplet_iter()
            .map(|t| Triplet::new(t.row, t.col, sigma * sigma * *t.val)),
    );
    SparseColMat::try_new_from_triplets(n, n, &entries)
        .map_err(|e| EigenError::NoConvergence(format!("sparse assembly: {e:?}")))
}

/// Whether a factorisation of `a` gives a usable inverse: a solve of a random right-hand
/// side is finite, has a small residual and does not grow beyond `1e12` of the
/// condition a nonsingular matrix of this norm could have.
fn factor_usable(a: &SparseColMat<usize, c64>, lu: &Lu<usize, c64>) -> bool {
    let n = a.nrows();
    let r: Vec<c64> = random_vector(n, 7)
        .into_iter()
        .map(|x| c64::new(x, 0.0))
        .collect();
    let mut x = r.clone();
    lu.solve_in_place(MatMut::from_column_major_slice_mut(&mut x, n, 1));
    let nx = x.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt();
    let nr = r.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt();
    if !nx.is_finite() {
        return false;
    }
    let na = norm1(a, |z: c64| z.norm());
    let mut ax = vec![c64::new(0.0, 0.0); n];
    mul_add_c(a, &x, &mut ax);
    let res = ax
        .iter()
        .zip(&r)
        .map(|(a, b)| (a - b).norm_sqr())
        .sum::<f64>()
        .sqrt();
    na * nx <= 1e12 * nr && res <= 1e-8 * nr
}

/// `Z(sigma)` and its sparse LU.
type Factored = (SparseColMat<usize, c64>, Lu<usize, c64>);

/// The `count` poles of smallest `|s|` in the physical half (`Im >= 0`, and for a lossy
/// model the near-real ones with `Im >= -max_loss |s|`, as [`crate::poles`] reports them),
/// sorted by `|s|`, with their shapes. Small models go to the dense solver.
pub fn lowest_poles(model: &Model, count: usize) -> Result<LowestPoles, EigenError> {
    let n = model.n_free;
    if count == 0 || n == 0 {
        return Ok(LowestPoles {
            poles: Vec::new(),
            shapes: Vec::new(),
            shift: c64::new(0.0, 0.0),
        });
    }
    let nev = 2 * count + 4;
    if basis_size(nev, 2 * n).is_none() {
        let mut poles = crate::eigen::poles(model)?;
        poles.truncate(count);
        let shapes = poles
            .iter()
            .map(|p| crate::eigen::pole_shape(model, p))
            .collect::<Result<_, _>>()?;
        return Ok(LowestPoles {
            poles,
            shapes,
            shift: c64::new(0.0, 0.0),
        });
    }
    let sys = sparse_free(model)?;
    let (nm, nc, nk) = (
        norm1(&sys.m, f64::abs),
        norm1(&sys.c, f64::abs),
        norm1(&sys.k, |z: c64| z.norm()),
    );
    let gamma = root_scale(nm, nc, nk);
    let lu_of = |sigma: c64| -> Result<Factored, EigenError> {
        let z = dynamic_stiffness(&sys, sigma)?;
        let lu = z
            .sp_lu()
            .map_err(|e| EigenError::NoConvergence(format!("sparse LU: {e:?}")))?;
        Ok((z, lu))
    };
    let mut sigma = c64::new(0.0, 0.0);
    let mut factored = lu_of(sigma).ok().filter(|(z, lu)| factor_usable(z, lu));
    if factored.is_none() {
        // K_ff singular (a floating part): a shift off both axes, small against the root
        // scale. Not tinier: the defective rigid-body roots make |OP| grow like
        // 1 / |sigma|^2, and the round-off of its largest directions must not swamp the
        // others. Roots are then found by distance from sigma; the ones within reach of
        // the origin are checked below.
        sigma = c64::from_polar(1e-2 * gamma, 1.0);
        factored = Some(lu_of(sigma)?);
    }
    let (_, lu) = factored.expect("factored above");
    let (m, c) = (&sys.m, &sys.c);
    let op = |z: &[c64], y: &mut [c64]| {
        let (a, b) = z.split_at(n);
        let (y1, y2) = y.split_at_mut(n);
        y1.iter_mut().for_each(|v| *v = c64::new(0.0, 0.0));
        mul_add_real_c(m, c64::new(1.0, 0.0), b, y1);
        mul_add_real_c(c, c64::new(1.0, 0.0), a, y1);
        mul_add_real_c(m, sigma, a, y1);
        lu.solve_in_place(MatMut::from_column_major_slice_mut(y1, n, 1));
        for i in 0..n {
            y1[i] = -y1[i];
            y2[i] = a[i] + sigma * y1[i];
        }
    };
    let max_loss = model
        .elements
        .iter()
        .map(|e| e.loss.abs())
        .fold(0.0, f64::max);
    let mut nev = 2 * count + 4;
    let mut kept = loop {
        let found = general_krylov_schur(2 * n, nev, &op)?;
        let mut roots: Vec<(c64, Vec<c64>)> = Vec::new();
        let mut worst: f64 = 0.0;
        for (j, &theta) in found.theta.iter().enumerate() {
            let mut s = sigma + c64::new(1.0, 0.0) / theta;
            // With K_ff singular, the rigid-body roots at 0 are defective (a free mass has
            // s^2 m = 0): any backward-stable solver returns them split by ~sqrt(eps) of the
            // root scale, so roots that near the origin are the origin.
            if sigma.norm() > 0.0 && s.norm() <= 1e-6 * gamma {
                s = c64::new(0.0, 0.0);
            }
            let x: Vec<c64> = found.vectors.col_as_slice(j)[..n].to_vec();
            if s != c64::new(0.0, 0.0) {
                s = polish(&sys, &x, s);
            }
            // The residual of the quadratic problem, relative to its terms.
            let mut zx = vec![c64::new(0.0, 0.0); n];
            mul_add_c(&sys.k, &x, &mut zx);
            mul_add_real_c(c, s, &x, &mut zx);
            mul_add_real_c(m, s * s, &x, &mut zx);
            let xn = x.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt();
            let res = zx.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt();
            let size = (nk + s.norm() * nc + s.norm_sqr() * nm) * xn;
            if size > 0.0 {
                worst = worst.max(res / size);
            }
            roots.push((s, x));
        }
        if worst > 1e-8 {
            return Err(EigenError::NoConvergence(format!(
                "shift-invert Arnoldi: relative residual {worst:.1e} of the lowest poles"
            )));
        }
        let tol = 1e-9 + max_loss;
        let mut kept: Vec<(c64, Vec<c64>)> = roots
            .into_iter()
            .filter(|(s, _)| s.im >= -tol * s.norm())
            .map(|(s, x)| (tidy_root(s), x))
            .collect();
        kept.sort_by(|(a, _), (b, _)| {
            a.norm()
                .total_cmp(&b.norm())
                .then(a.im.total_cmp(&b.im))
                .then(a.re.total_cmp(&b.re))
        });
        // Every root with |s| <= reach is among those found (the nev nearest sigma);
        // fewer than nev found means every finite one was.
        let complete = found.theta.len() < nev;
        let reach = found
            .theta
            .iter()
            .map(|t| (c64::new(1.0, 0.0) / t).norm())
            .fold(0.0, f64::max)
            - sigma.norm();
        if complete || (kept.len() >= count && kept[count - 1].0.norm() <= reach) {
            break kept;
        }
        nev *= 2;
        if basis_size(nev, 2 * n).is_none() {
            return Err(EigenError::NoConvergence(format!(
                "shift-invert Arnoldi: the {count} poles nearest 0 are not within reach of the shift {sigma}"
            )));
        }
    };
    kept.truncate(count);
    let mut poles = Vec::with_capacity(kept.len());
    let mut shapes = Vec::with_capacity(kept.len());
    for (s, mut x) in kept {
        let peak = x
            .iter()
            .copied()
            .max_by(|a, b| a.norm().total_cmp(&b.norm()))
            .unwrap_or(c64::new(1.0, 0.0));
        if peak.norm() > 0.0 {
            x.iter_mut().for_each(|v| *v /= peak);
        }
        poles.push(Pole { lambda: s });
        shapes.push(x);
    }
    Ok(LowestPoles {
        poles,
        shapes,
        shift: sigma,
    })
}

/// `x^T Z(s) x`, and its derivative `x^T (2 s M + C) x`.
fn bilinear(sys: &SparseFree, x: &[c64], s: c64) -> (c64, c64) {
    let n = sys.n;
    let zero = c64::new(0.0, 0.0);
    let (mut kx, mut cx, mut mx) = (vec![zero; n], vec![zero; n], vec![zero; n]);
    mul_add_c(&sys.k, x, &mut kx);
    mul_add_real_c(&sys.c, c64::new(1.0, 0.0), x, &mut cx);
    mul_add_real_c(&sys.m, c64::new(1.0, 0.0), x, &mut mx);
    let dot = |a: &[c64]| -> c64 { x.iter().zip(a).map(|(p, q)| p * q).sum() };
    let (xk, xc, xm) = (dot(&kx), dot(&cx), dot(&mx));
    (xk + s * xc + s * s * xm, xc + s * xm * 2.0)
}

/// Newton on the two-sided Rayleigh functional `x^T Z(s) x = 0`. `Z` is complex
/// symmetric (`M`, `C`, `K` symmetric, `K` complex with loss), so `x^T` is the left
/// eigenvector, and the root it gives is off by the square of the error in `x`: it
/// sharpens the Ritz value, whose error is linear in it for a non-normal operator.
fn polish(sys: &SparseFree, x: &[c64], s0: c64) -> c64 {
    let mut s = s0;
    for _ in 0..3 {
        let (f, df) = bilinear(sys, x, s);
        if df.norm() == 0.0 || !(f / df).norm().is_finite() {
            return s0;
        }
        let step = f / df;
        s -= step;
        if step.norm() <= 1e-15 * s.norm() {
            break;
        }
    }
    // A step that runs off (a poor vector) keeps the Ritz value.
    if (s - s0).norm() <= 1e-6 * s0.norm() {
        s
    } else {
        s0
    }
}

/// Near-real roots made real and near-imaginary ones imaginary, as `poles` prints them.
fn tidy_root(l: c64) -> c64 {
    let l = if l.im.abs() <= 1e-12 * l.norm() {
        c64::new(l.re, 0.0)
    } else {
        l
    };
    if l.re.abs() <= 1e-12 * l.norm() {
        c64::new(0.0, l.im)
    } else {
        l
    }
}

/// The scale of the roots of `l^2 M + l C + K` from the matrices' norms.
fn root_scale(m: f64, c: f64, k: f64) -> f64 {
    let g = if m > 0.0 && k > 0.0 {
        (k / m).sqrt()
    } else if c > 0.0 && k > 0.0 {
        k / c
    } else if m > 0.0 && c > 0.0 {
        c / m
    } else {
        1.0
    };
    if g.is_finite() && g > 0.0 { g } else { 1.0 }
}
