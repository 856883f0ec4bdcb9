//! The quadratic pencil `P(s) = s^2 M_ff + s C_ff + K_ff` of a model, scaled and reduced
//! to a standard eigenproblem without any numerical guess about infinite eigenvalues.
//!
//! 1. **Scaling** by powers of two only (so it is exact): a coordinate scaling `x = D y`
//!    that gives every coordinate a diagonal weight `|K_ii| + g C_ii + g^2 M_ii` near 1,
//!    and a frequency scale `s = g mu` near the geometric mean of the coordinates' own
//!    frequencies. Multiplying every coefficient of a model by 1e150, or writing it in
//!    other units, changes nothing but these powers of two.
//! 2. **Massless directions, from the element forms**: `M = sum b_e d_e d_e^T`, so the
//!    null space of `M` is the set of `x` with `d_e . x = 0` for every inertial element.
//!    It is found from the forms (a coordinate with its own point mass is in the range;
//!    one that no inertial form mentions is in the null space; only the coordinates that
//!    get inertia through combinations need a rank decision, on the row-normalised forms,
//!    which does not depend on how large or small the masses are). Within that null space
//!    the damper forms separate the first-order directions (a damper, no mass) from the
//!    static ones (neither), which are condensed exactly.
//! 3. **Standard form**: with the mass and the damping of those blocks normalised by
//!    Cholesky factors, the roots are the eigenvalues of one matrix of size
//!    `2 n_q + n_d`, the degree of `det P`: no infinite eigenvalue is ever computed.
//!
//! The same reduced system, with the input's column and the output's row carried
//! through the same transformations, is a state-space realisation `(A, B, C, D)` of one
//! channel; its invariant zeros come from a deflation of the relative degree one step at
//! a time (each step a Householder reflection restricted to the nonzeros it touches).

// Index loops here spell out the block formulas of the module docs, row by row.
#![allow(clippy::needless_range_loop)]

use crate::eigen::EigenError;
use faer::linalg::solvers::Solve;
use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::sparse::linalg::solvers::{Lu as SparseLu, SymbolicLu};
use faer::sparse::{SparseColMat, Triplet};
use faer::{Mat, Par, Side, c64};
use qcar_model::{InputKind, MatrixKind, Model};

pub(crate) fn cx(x: f64) -> c64 {
    c64::new(x, 0.0)
}

/// The power of two nearest `x` (1 for zero, non-finite or negative `x`).
pub(crate) fn pow2(x: f64) -> f64 {
    if x.is_finite() && x > 0.0 {
        let e = x.log2().round().clamp(-1000.0, 1000.0) as i32;
        2f64.powi(e)
    } else {
        1.0
    }
}

/// Rank threshold for row-normalised forms: below this a combination of forms is taken
/// as exactly dependent (geometry, not mass or stiffness values).
const FORM_RANK_TOL: f64 = 1e-10;

/// The free blocks, scaled: `M' = g^2 D M D`, `C' = g D C D`, `K' = D K D`.
pub(crate) struct Scaled {
    pub n: usize,
    /// `x_i = d_i y_i`.
    pub d: Vec<f64>,
    /// `s = gamma mu`.
    pub gamma: f64,
    pub m: Mat<c64>,
    pub c: Mat<c64>,
    pub k: Mat<c64>,
    pub lossy: bool,
}

fn diag_of(model: &Model) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let nf = model.n_free;
    let (mut dm, mut dc, mut dk) = (vec![0.0; nf], vec![0.0; nf], vec![0.0; nf]);
    let mats = &model.matrices;
    for t in mats.mass.triplet_iter() {
        if t.row == t.col && t.row < nf {
            dm[t.row] += t.val.abs();
        }
    }
    for t in mats.damping.triplet_iter() {
        if t.row == t.col && t.row < nf {
            dc[t.row] += t.val.abs();
        }
    }
    for t in mats.stiffness.triplet_iter() {
        if t.row == t.col && t.row < nf {
            dk[t.row] += t.val.norm();
        }
    }
    (dm, dc, dk)
}

/// The frequency scale (rad/s) of a model's roots: the geometric mean of the
/// coordinates' own frequencies `sqrt(k/m)` (or `k/c`, `c/m` where a part is missing).
pub(crate) fn root_scale(model: &Model) -> f64 {
    let (dm, dc, dk) = diag_of(model);
    let mut logs = Vec::new();
    for i in 0..dm.len() {
        let (m, c, k) = (dm[i], dc[i], dk[i]);
        if m > 0.0 && k > 0.0 {
            logs.push(0.5 * (k / m).ln());
        } else if c > 0.0 && k > 0.0 {
            logs.push((k / c).ln());
        } else if m > 0.0 && c > 0.0 {
            logs.push((c / m).ln());
        }
    }
    if logs.is_empty() {
        return 1.0;
    }
    let mean = logs.iter().sum::<f64>() / logs.len() as f64;
    pow2(mean.exp())
}

/// The coordinate scaling for a frequency scale `gamma`. A free coordinate with nothing
/// on its diagonal (no element acts on it) makes the pencil singular.
fn coordinate_scaling(model: &Model, gamma: f64) -> Result<Vec<f64>, EigenError> {
    let (dm, dc, dk) = diag_of(model);
    let mut d = Vec::with_capacity(dm.len());
    let mut dangling = Vec::new();
    for i in 0..dm.len() {
        let w = dk[i] + gamma * dc[i] + gamma * gamma * dm[i];
        if w == 0.0 {
            dangling.push(i);
        }
        d.push(pow2(1.0 / w.sqrt()));
    }
    if !dangling.is_empty() {
        return Err(EigenError::SingularPencil { coords: dangling });
    }
    Ok(d)
}

/// The coordinate scaling `x = D y` alone (no dense matrices).
pub(crate) fn coordinate_scale(model: &Model) -> Result<Vec<f64>, EigenError> {
    coordinate_scaling(model, root_scale(model))
}

pub(crate) fn scaled(model: &Model) -> Result<Scaled, EigenError> {
    let n = model.n_free;
    let gamma = root_scale(model);
    let d = coordinate_scaling(model, gamma)?;
    let mut m = Mat::<c64>::zeros(n, n);
    let mut c = Mat::<c64>::zeros(n, n);
    let mut k = Mat::<c64>::zeros(n, n);
    let mats = &model.matrices;
    let g2 = gamma * gamma;
    for t in mats.mass.triplet_iter() {
        if t.row < n && t.col < n {
            m[(t.row, t.col)] += cx(*t.val * g2 * d[t.row] * d[t.col]);
        }
    }
    for t in mats.damping.triplet_iter() {
        if t.row < n && t.col < n {
            c[(t.row, t.col)] += cx(*t.val * gamma * d[t.row] * d[t.col]);
        }
    }
    let mut lossy = false;
    for t in mats.stiffness.triplet_iter() {
        if t.row < n && t.col < n {
            k[(t.row, t.col)] += *t.val * (d[t.row] * d[t.col]);
            lossy |= t.val.im != 0.0;
        }
    }
    Ok(Scaled {
        n,
        d,
        gamma,
        m,
        c,
        k,
        lossy,
    })
}

/// A set of orthonormal columns over the scaled free coordinates.
#[derive(Clone)]
pub(crate) struct Basis {
    pub mat: Mat<c64>,
    /// When every column is a unit vector: their coordinates.
    pub unit: Option<Vec<usize>>,
}

impl Basis {
    fn units(n: usize, cols: Vec<usize>) -> Self {
        let mat = Mat::from_fn(n, cols.len(), |i, j| {
            cx(if cols[j] == i { 1.0 } else { 0.0 })
        });
        Basis {
            mat,
            unit: Some(cols),
        }
    }
    fn dense(mat: Mat<c64>) -> Self {
        Basis { mat, unit: None }
    }
    pub fn ncols(&self) -> usize {
        self.mat.ncols()
    }
    pub fn concat(n: usize, parts: &[&Basis]) -> Basis {
        let total: usize = parts.iter().map(|b| b.ncols()).sum();
        let unit = parts
            .iter()
            .map(|b| b.unit.clone())
            .collect::<Option<Vec<_>>>()
            .map(|v| v.concat());
        let mut mat = Mat::<c64>::zeros(n, total);
        let mut at = 0;
        for b in parts {
            for j in 0..b.ncols() {
                for i in 0..n {
                    mat[(i, at + j)] = b.mat[(i, j)];
                }
            }
            at += b.ncols();
        }
        Basis { mat, unit }
    }
}

/// `X^H A Y` for bases `X`, `Y` (real columns, so `X^H = X^T`).
pub(crate) fn project(x: &Basis, a: &Mat<c64>, y: &Basis) -> Mat<c64> {
    match (&x.unit, &y.unit) {
        (Some(r), Some(c)) => Mat::from_fn(r.len(), c.len(), |i, j| a[(r[i], c[j])]),
        _ => x.mat.transpose() * a * &y.mat,
    }
}

/// `X^H v` for a column `v`.
fn project_vec(x: &Basis, v: &[c64]) -> Vec<c64> {
    match &x.unit {
        Some(cols) => cols.iter().map(|&i| v[i]).collect(),
        None => (0..x.ncols())
            .map(|j| (0..v.len()).fold(cx(0.0), |acc, i| acc + x.mat[(i, j)] * v[i]))
            .collect(),
    }
}

/// The orthonormal split of the scaled coordinates into `q` (inertia), `d` (damping but
/// no inertia) and `s` (neither).
pub(crate) struct Split {
    pub q: Basis,
    pub d: Basis,
    pub s: Basis,
}

/// Free parts of the forms of the elements that add to `which`, in scaled coordinates.
fn scaled_forms(model: &Model, sc: &Scaled, which: MatrixKind) -> Vec<Vec<(usize, f64)>> {
    model
        .elements
        .iter()
        .filter(|e| e.kind.matrix() == which && e.coefficient != 0.0)
        .map(|e| {
            e.form
                .terms
                .iter()
                .filter(|(i, v)| *i < sc.n && *v != 0.0)
                .map(|&(i, v)| (i, v * sc.d[i]))
                .collect::<Vec<_>>()
        })
        .filter(|f| !f.is_empty())
        .collect()
}

/// An orthonormal basis of the row space of `rows` (each normalised by `norms`) and of
/// its orthogonal complement, within the span of `cols` (a basis of `n`-space).
fn row_space_split(rows: &Mat<c64>, within: &Basis) -> Result<(Basis, Basis), EigenError> {
    let k = rows.ncols();
    if k == 0 {
        return Ok((
            Basis::dense(Mat::zeros(within.mat.nrows(), 0)),
            within.clone(),
        ));
    }
    if rows.nrows() == 0 {
        return Ok((
            Basis::dense(Mat::zeros(within.mat.nrows(), 0)),
            within.clone(),
        ));
    }
    let svd = rows
        .svd()
        .map_err(|e| EigenError::NoConvergence(format!("{e:?}")))?;
    let s = svd.S().column_vector();
    let v = svd.V();
    let rank = (0..s.nrows().min(k))
        .filter(|&i| s[i].re > FORM_RANK_TOL)
        .count();
    let range = Mat::from_fn(k, rank, |i, j| v[(i, j)]);
    let null = Mat::from_fn(k, k - rank, |i, j| v[(i, rank + j)]);
    let embed = |local: Mat<c64>| -> Basis { Basis::dense(&within.mat * &local) };
    Ok((embed(range), embed(null)))
}

/// The `q`/`d`/`s` split of a scaled pencil (see the module docs).
pub(crate) fn split(model: &Model, sc: &Scaled) -> Result<Split, EigenError> {
    let n = sc.n;
    let inertial = scaled_forms(model, sc, MatrixKind::Mass);
    let mut own_mass = vec![false; n];
    let mut in_form = vec![false; n];
    for f in &inertial {
        if f.len() == 1 {
            own_mass[f[0].0] = true;
        }
        for &(i, _) in f {
            in_form[i] = true;
        }
    }
    let g1: Vec<usize> = (0..n).filter(|&i| own_mass[i]).collect();
    let g2: Vec<usize> = (0..n).filter(|&i| in_form[i] && !own_mass[i]).collect();
    let g0: Vec<usize> = (0..n).filter(|&i| !in_form[i]).collect();
    let mut pos2 = vec![usize::MAX; n];
    for (j, &i) in g2.iter().enumerate() {
        pos2[i] = j;
    }
    // The multi-term forms restricted to G2 (their G1 parts are in the range already).
    let multi: Vec<&Vec<(usize, f64)>> = inertial
        .iter()
        .filter(|f| f.len() > 1 && f.iter().any(|(i, _)| pos2[*i] != usize::MAX))
        .collect();
    let rows = Mat::from_fn(multi.len(), g2.len(), |r, j| {
        let f = multi[r];
        let norm = f.iter().map(|(_, v)| v * v).sum::<f64>().sqrt();
        cx(f.iter()
            .find(|(i, _)| pos2[*i] == j)
            .map_or(0.0, |(_, v)| v / norm))
    });
    let (range2, null2) = if g2.is_empty() {
        (Basis::units(n, Vec::new()), Basis::units(n, Vec::new()))
    } else {
        row_space_split(&rows, &Basis::units(n, g2.clone()))?
    };
    let q = Basis::concat(n, &[&Basis::units(n, g1), &range2]);
    let null = Basis::concat(n, &[&null2, &Basis::units(n, g0)]);
    // Within the null space of M: the damper forms, each normalised before projection
    // (a form in the range of M projects to round-off, which the tolerance removes).
    let dampers = scaled_forms(model, sc, MatrixKind::Damping);
    let n0 = null.ncols();
    if n0 == 0 {
        return Ok(Split {
            q,
            d: Basis::units(n, Vec::new()),
            s: Basis::units(n, Vec::new()),
        });
    }
    let mut drows = Mat::<c64>::zeros(dampers.len(), n0);
    for (r, f) in dampers.iter().enumerate() {
        let norm = f.iter().map(|(_, v)| v * v).sum::<f64>().sqrt();
        let mut dense = vec![cx(0.0); n];
        for &(i, v) in f {
            dense[i] += cx(v / norm);
        }
        let p = project_vec(&null, &dense);
        for j in 0..n0 {
            drows[(r, j)] = p[j];
        }
    }
    // Unit-vector null spaces whose damper rows are unit vectors keep their structure.
    let local = Basis::units(n0, (0..n0).collect());
    let (dl, sl) = if let Some(cols) = &null.unit {
        let _ = cols;
        structural_split(&drows)?
    } else {
        let (a, b) = row_space_split(&drows, &local)?;
        (a, b)
    };
    let embed = |b: Basis| -> Basis {
        match (&null.unit, &b.unit) {
            (Some(cols), Some(loc)) => Basis::units(n, loc.iter().map(|&j| cols[j]).collect()),
            _ => Basis::dense(&null.mat * &b.mat),
        }
    };
    Ok(Split {
        q,
        d: embed(dl),
        s: embed(sl),
    })
}

/// The damped/static split of a null space of unit vectors: a null coordinate that no
/// damper form mentions is static; the rest need the rank decision only among themselves.
fn structural_split(drows: &Mat<c64>) -> Result<(Basis, Basis), EigenError> {
    let n0 = drows.ncols();
    let touched: Vec<usize> = (0..n0)
        .filter(|&j| (0..drows.nrows()).any(|r| drows[(r, j)].norm() > FORM_RANK_TOL))
        .collect();
    let untouched: Vec<usize> = (0..n0).filter(|j| !touched.contains(j)).collect();
    // Dampers on the touched ones only: if each touched coordinate has a damper of its
    // own (a single-term row), they are all damped, with no rank decision.
    let single: Vec<bool> = (0..n0)
        .map(|j| {
            (0..drows.nrows()).any(|r| {
                drows[(r, j)].norm() > FORM_RANK_TOL
                    && (0..n0).all(|jj| jj == j || drows[(r, jj)].norm() <= FORM_RANK_TOL)
            })
        })
        .collect();
    if touched.iter().all(|&j| single[j]) {
        return Ok((Basis::units(n0, touched), Basis::units(n0, untouched)));
    }
    let sub = Basis::units(n0, touched.clone());
    let rows = Mat::from_fn(drows.nrows(), touched.len(), |r, j| drows[(r, touched[j])]);
    let (a, b) = row_space_split(&rows, &sub)?;
    let s = Basis::concat(n0, &[&b, &Basis::units(n0, untouched)]);
    Ok((a, s))
}

/// `L^-1 X` for a lower-triangular `L`.
fn lsolve(l: &Mat<c64>, x: &Mat<c64>) -> Mat<c64> {
    let mut out = x.clone();
    solve_lower_triangular_in_place(l.as_ref(), out.as_mut(), Par::Seq);
    out
}

/// `X L^-T` (`L` lower-triangular, real-valued entries).
fn rsolve_t(x: &Mat<c64>, l: &Mat<c64>) -> Mat<c64> {
    // X L^-T = (L^-1 X^T)^T
    lsolve(l, &x.transpose().to_owned()).transpose().to_owned()
}

/// The reduced standard-form system of a model: `mu z = A z` (scaled), with everything
/// needed to map states back to coordinates and to carry an input and an output.
pub(crate) struct Reduced {
    pub sc: Scaled,
    pub split: Split,
    pub nq: usize,
    pub nd: usize,
    /// Cholesky factors of `M_qq` and `C_dd`.
    lq: Mat<c64>,
    ld: Mat<c64>,
    /// `K_ss^-1 K_sx` (static condensation), `x = [q; d]`.
    kss_lu: Option<faer::linalg::solvers::PartialPivLu<c64>>,
    ksx_sol: Mat<c64>,
    /// Blocks after condensation and normalisation.
    kt: Mat<c64>,
    ct: Mat<c64>,
    pub a: Mat<c64>,
}

impl std::fmt::Debug for Reduced {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Reduced")
            .field("n", &self.sc.n)
            .field("nq", &self.nq)
            .field("nd", &self.nd)
            .finish()
    }
}

fn check_finite(a: &Mat<c64>) -> bool {
    (0..a.nrows())
        .all(|i| (0..a.ncols()).all(|j| a[(i, j)].re.is_finite() && a[(i, j)].im.is_finite()))
}

fn cholesky(a: &Mat<c64>) -> Result<Mat<c64>, EigenError> {
    let n = a.nrows();
    if n == 0 {
        return Ok(Mat::zeros(0, 0));
    }
    let sym = Mat::from_fn(n, n, |i, j| (a[(i, j)] + a[(j, i)]) * 0.5);
    match sym.llt(Side::Lower) {
        Ok(llt) => Ok(llt.L().to_owned()),
        Err(_) => Err(EigenError::NotPassive),
    }
}

impl Reduced {
    pub fn new(model: &Model) -> Result<Self, EigenError> {
        let sc = scaled(model)?;
        let split = split(model, &sc)?;
        let (nq, nd, ns) = (split.q.ncols(), split.d.ncols(), split.s.ncols());
        let x = Basis::concat(sc.n, &[&split.q, &split.d]);
        let mut k_xx = project(&x, &sc.k, &x);
        let (kss_lu, ksx_sol) = if ns > 0 {
            let k_ss = project(&split.s, &sc.k, &split.s);
            let k_sx = project(&split.s, &sc.k, &x);
            singular_static(model, &sc, &split.s, &k_ss)?;
            let lu = k_ss.partial_piv_lu();
            let sol = lu.solve(&k_sx);
            if !check_finite(&sol) {
                return Err(EigenError::SingularPencil {
                    coords: largest_coords(&split.s, sc.n),
                });
            }
            let k_xs = project(&x, &sc.k, &split.s);
            k_xx = &k_xx - &k_xs * &sol;
            (Some(lu), sol)
        } else {
            (None, Mat::zeros(0, nq + nd))
        };
        let c_xx = project(&x, &sc.c, &x);
        let m_qq = project(&split.q, &sc.m, &split.q);
        let lq = cholesky(&m_qq)?;
        let c_dd = Mat::from_fn(nd, nd, |i, j| c_xx[(nq + i, nq + j)]);
        let ld = cholesky(&c_dd)?;
        // T = blockdiag(Lq^-T, Ld^-T); Kt = T^T K T, Ct = T^T C T.
        let tt = |a: &Mat<c64>| -> Mat<c64> {
            // rows: blockdiag(Lq^-1, Ld^-1) a ; cols: a blockdiag(Lq^-T, Ld^-T)
            let mut r = a.clone();
            let top = lsolve(&lq, &Mat::from_fn(nq, nq + nd, |i, j| r[(i, j)]));
            let bot = lsolve(&ld, &Mat::from_fn(nd, nq + nd, |i, j| r[(nq + i, j)]));
            for j in 0..nq + nd {
                for i in 0..nq {
                    r[(i, j)] = top[(i, j)];
                }
                for i in 0..nd {
                    r[(nq + i, j)] = bot[(i, j)];
                }
            }
            let left = rsolve_t(&Mat::from_fn(nq + nd, nq, |i, j| r[(i, j)]), &lq);
            let right = rsolve_t(&Mat::from_fn(nq + nd, nd, |i, j| r[(i, nq + j)]), &ld);
            for i in 0..nq + nd {
                for j in 0..nq {
                    r[(i, j)] = left[(i, j)];
                }
                for j in 0..nd {
                    r[(i, nq + j)] = right[(i, j)];
                }
            }
            r
        };
        let kt = tt(&k_xx);
        let ct = tt(&c_xx);
        let a = standard_form(&kt, &ct, nq, nd);
        if !check_finite(&a) {
            return Err(EigenError::NoConvergence(
                "the reduced pencil is not finite".into(),
            ));
        }
        Ok(Reduced {
            sc,
            split,
            nq,
            nd,
            lq,
            ld,
            kss_lu,
            ksx_sol,
            kt,
            ct,
            a,
        })
    }
}

/// The coordinates (indices into `Model::coords`) with the largest components in a basis.
fn largest_coords(b: &Basis, n: usize) -> Vec<usize> {
    let mut w: Vec<(usize, f64)> = (0..n)
        .map(|i| {
            (
                i,
                (0..b.ncols())
                    .map(|j| b.mat[(i, j)].norm())
                    .fold(0.0, f64::max),
            )
        })
        .filter(|(_, v)| *v > 1e-3)
        .collect();
    w.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    w.into_iter().map(|(i, _)| i).collect()
}

/// A static block (no mass, no damper) with a null direction makes `det P` vanish for
/// every `s` (for a passive network): refused, naming the coordinates that move.
fn singular_static(
    _model: &Model,
    sc: &Scaled,
    s: &Basis,
    k_ss: &Mat<c64>,
) -> Result<(), EigenError> {
    let ns = k_ss.nrows();
    let svd = k_ss
        .svd()
        .map_err(|e| EigenError::NoConvergence(format!("{e:?}")))?;
    let sv = svd.S().column_vector();
    let max = sv[0].re;
    let tiny: Vec<usize> = (0..ns).filter(|&i| sv[i].re <= 1e-12 * max).collect();
    if tiny.is_empty() && max > 0.0 {
        return Ok(());
    }
    let v = svd.V();
    let null = Mat::from_fn(ns, tiny.len().max(1), |i, j| {
        v[(i, tiny.get(j).copied().unwrap_or(ns - 1))]
    });
    let dir = Basis::dense(&s.mat * &null);
    Err(EigenError::SingularPencil {
        coords: largest_coords(&dir, sc.n),
    })
}

/// `mu z = A z` for `z = [z_q, v, z_d]` (see the module docs):
/// `A = [[0, I, 0], [-Kqq + Cqd Kdq, -Cqq + Cqd Cdq, -Kqd + Cqd Kdd], [-Kdq, -Cdq, -Kdd]]`.
fn standard_form(kt: &Mat<c64>, ct: &Mat<c64>, nq: usize, nd: usize) -> Mat<c64> {
    let size = 2 * nq + nd;
    let mut a = Mat::<c64>::zeros(size, size);
    let kb = |i: usize, j: usize| kt[(i, j)];
    let cb = |i: usize, j: usize| ct[(i, j)];
    for i in 0..nq {
        a[(i, nq + i)] = cx(1.0);
    }
    // Cqd * [Kdq, Cdq, Kdd] (nq x (nq + nq + nd)).
    let cqd = Mat::from_fn(nq, nd, |i, j| cb(i, nq + j));
    let rhs = Mat::from_fn(nd, 2 * nq + nd, |i, j| {
        if j < nq {
            kb(nq + i, j)
        } else if j < 2 * nq {
            cb(nq + i, j - nq)
        } else {
            kb(nq + i, nq + (j - 2 * nq))
        }
    });
    let corr = if nd > 0 {
        &cqd * &rhs
    } else {
        Mat::zeros(nq, 2 * nq + nd)
    };
    for i in 0..nq {
        for j in 0..nq {
            a[(nq + i, j)] = -kb(i, j) + corr[(i, j)];
            a[(nq + i, nq + j)] = -cb(i, j) + corr[(i, nq + j)];
        }
        for j in 0..nd {
            a[(nq + i, 2 * nq + j)] = -kb(i, nq + j) + corr[(i, 2 * nq + j)];
        }
    }
    for i in 0..nd {
        for j in 0..2 * nq + nd {
            a[(2 * nq + i, j)] = -rhs[(i, j)];
        }
    }
    a
}

/// The eigenvalues of `a`, with the multiplicity of the eigenvalue 0 found exactly by
/// deflating null spaces (a rigid-body root is a Jordan block that an eigen-solver would
/// return only to `eps^(1/k)`). Real arithmetic when `real` (exact conjugate pairs).
pub(crate) fn eigenvalues_with_origin(
    a: &Mat<c64>,
    real: bool,
) -> Result<(Vec<c64>, usize), EigenError> {
    let (a, at_origin) = if real {
        let ar = Mat::from_fn(a.nrows(), a.ncols(), |i, j| a[(i, j)].re);
        let (ar, k) = deflate_origin_real(&ar)?;
        (
            Mat::from_fn(ar.nrows(), ar.ncols(), |i, j| cx(ar[(i, j)])),
            k,
        )
    } else {
        deflate_origin(a)?
    };
    let vals = eigenvalues(&a, real)?;
    Ok((vals, at_origin))
}

/// The eigenvalues of `a` (real arithmetic when `real`).
pub(crate) fn eigenvalues(a: &Mat<c64>, real: bool) -> Result<Vec<c64>, EigenError> {
    let n = a.nrows();
    if n == 0 {
        return Ok(Vec::new());
    }
    if real {
        let ar = Mat::from_fn(n, n, |i, j| a[(i, j)].re);
        ar.eigenvalues()
            .map_err(|e| EigenError::NoConvergence(format!("{e:?}")))
    } else {
        a.eigenvalues()
            .map_err(|e| EigenError::NoConvergence(format!("{e:?}")))
    }
}

/// Deflates the eigenvalue 0 of `a` exactly: returns the remaining matrix and the
/// algebraic multiplicity of 0.
pub(crate) fn deflate_origin(a: &Mat<c64>) -> Result<(Mat<c64>, usize), EigenError> {
    deflate_origin_with(a, |z| z.norm())
}

/// [`deflate_origin`] in real arithmetic (so that a real matrix stays real).
pub(crate) fn deflate_origin_real(a: &Mat<f64>) -> Result<(Mat<f64>, usize), EigenError> {
    deflate_origin_with(a, f64::abs)
}

/// The deflation for either field, `abs` its modulus: a full-pivoting LU tests cheaply
/// for a (numerically) singular matrix; its SVD null space `V_2` is then deflated,
/// `eig(A) = {0}^k + eig(V_1^H A V_1)`, until none is left.
fn deflate_origin_with<T: faer::traits::ComplexField + Copy>(
    a: &Mat<T>,
    abs: impl Fn(T) -> f64,
) -> Result<(Mat<T>, usize), EigenError> {
    let mut a = a.clone();
    let mut at_origin = 0;
    loop {
        let n = a.nrows();
        if n == 0 {
            return Ok((a, at_origin));
        }
        let norm = (0..n)
            .flat_map(|i| (0..n).map(move |j| (i, j)))
            .map(|(i, j)| abs(a[(i, j)]))
            .fold(0.0, f64::max);
        let lu = a.full_piv_lu();
        let u = lu.U();
        let min_pivot = (0..n).map(|i| abs(u[(i, i)])).fold(f64::INFINITY, f64::min);
        if min_pivot > 1e-13 * norm * (n as f64).sqrt() {
            break;
        }
        let svd = a
            .svd()
            .map_err(|e| EigenError::NoConvergence(format!("{e:?}")))?;
        let s = svd.S().column_vector();
        let smax = abs(s[0]);
        let k = (0..n)
            .filter(|&i| abs(s[i]) <= 1e-12 * smax * (n as f64).sqrt())
            .count();
        if k == 0 {
            break;
        }
        at_origin += k;
        let v = svd.V();
        let v1 = Mat::from_fn(n, n - k, |i, j| v[(i, j)]);
        a = v1.adjoint() * &a * &v1;
    }
    Ok((a, at_origin))
}

/// A channel realised on the reduced system: `mu xi = A xi + B u`, `y0 = C xi + D u`, with
/// `y = s^power y0` the output.
pub(crate) struct Realisation {
    pub b: Vec<c64>,
    pub c: Vec<c64>,
    pub d: c64,
    pub power: u32,
}

impl Reduced {
    /// The input column `b(mu) = mu^2 m + mu c + k` (scaled rows, `P y + b u = 0`) and the
    /// output row over `[y; u]`.
    pub fn realise(&self, model: &Model, output: usize, input: usize) -> Realisation {
        let sc = &self.sc;
        let n = sc.n;
        let (nq, nd) = (self.nq, self.nd);
        let mut mp = vec![cx(0.0); n];
        let mut cp = vec![cx(0.0); n];
        let mut kp = vec![cx(0.0); n];
        let inp = &model.inputs[input];
        let mats = &model.matrices;
        let g = sc.gamma;
        let input_coord = match &inp.kind {
            InputKind::Displacement { coord } => {
                for t in mats.mass.triplet_iter() {
                    if t.col == *coord && t.row < n {
                        mp[t.row] += cx(*t.val * g * g * sc.d[t.row]);
                    }
                }
                for t in mats.damping.triplet_iter() {
                    if t.col == *coord && t.row < n {
                        cp[t.row] += cx(*t.val * g * sc.d[t.row]);
                    }
                }
                for t in mats.stiffness.triplet_iter() {
                    if t.col == *coord && t.row < n {
                        kp[t.row] += *t.val * sc.d[t.row];
                    }
                }
                Some(*coord)
            }
            InputKind::Force { form } => {
                for &(i, v) in &form.terms {
                    if i < n {
                        kp[i] -= cx(v * sc.d[i]);
                    }
                }
                None
            }
        };
        // The input's own scale: its column's weight near 1.
        let weight: f64 = (0..n)
            .map(|i| mp[i].norm() + cp[i].norm() + kp[i].norm())
            .sum();
        let beta = pow2(1.0 / weight.max(f64::MIN_POSITIVE));
        for v in mp.iter_mut().chain(cp.iter_mut()).chain(kp.iter_mut()) {
            *v *= beta;
        }
        let (row, power, factor) = crate::frf::output_row(model, &model.outputs[output]);
        let mut o = vec![cx(0.0); n];
        let mut op = cx(0.0);
        for &(i, v) in &row.terms {
            if i < n {
                o[i] += factor * (v * sc.d[i]);
            } else if Some(i) == input_coord {
                op += factor * (v * beta);
            }
        }
        // Output scale (irrelevant to the zeros, kept near 1 for the rank decisions).
        let on: f64 = o.iter().map(|z| z.norm()).sum::<f64>() + op.norm();
        let og = pow2(1.0 / on.max(f64::MIN_POSITIVE));
        o.iter_mut().for_each(|z| *z *= og);
        op *= og;

        // Project the column and the row: q, d, s parts.
        let x = Basis::concat(n, &[&self.split.q, &self.split.d]);
        let mq = project_vec(&self.split.q, &mp);
        let cx_ = project_vec(&x, &cp);
        let mut kx = project_vec(&x, &kp);
        let ox = project_vec(&x, &o);
        let mut ox_hat = ox.clone();
        let mut ou = op;
        if let Some(lu) = &self.kss_lu {
            let ks = project_vec(&self.split.s, &kp);
            let os = project_vec(&self.split.s, &o);
            let ns = ks.len();
            let ks_m = Mat::from_fn(ns, 1, |i, _| ks[i]);
            let ks_sol = lu.solve(&ks_m); // K_ss^-1 k_s
            let k_xs = project(&x, &sc.k, &self.split.s);
            let corr = &k_xs * &ks_sol;
            for i in 0..nq + nd {
                kx[i] -= corr[(i, 0)];
            }
            // o_hat_x = o_x - (K_ss^-1 K_sx)^T o_s ; o_hat_u = -o_s . K_ss^-1 k_s
            for i in 0..nq + nd {
                let mut acc = cx(0.0);
                for j in 0..ns {
                    acc += self.ksx_sol[(j, i)] * os[j];
                }
                ox_hat[i] -= acc;
            }
            for j in 0..ns {
                ou -= os[j] * ks_sol[(j, 0)];
            }
        }
        // Normalise: rows by blockdiag(Lq^-1, Ld^-1); output by blockdiag(Lq^-T, Ld^-T).
        let lvec = |l: &Mat<c64>, v: &[c64]| -> Vec<c64> {
            let mut m = Mat::from_fn(v.len(), 1, |i, _| v[i]);
            solve_lower_triangular_in_place(l.as_ref(), m.as_mut(), Par::Seq);
            (0..v.len()).map(|i| m[(i, 0)]).collect()
        };
        let mt = lvec(&self.lq, &mq);
        let cq = lvec(&self.lq, &cx_[..nq]);
        let cd = lvec(&self.ld, &cx_[nq..]);
        let kq = lvec(&self.lq, &kx[..nq]);
        let kd = lvec(&self.ld, &kx[nq..]);
        // c^T = o_hat^T blockdiag(Lq^-T, Ld^-T)  <=>  c = blockdiag(Lq^-1, Ld^-1) o_hat
        let oq = lvec(&self.lq, &ox_hat[..nq]);
        let od = lvec(&self.ld, &ox_hat[nq..]);
        let kt = &self.kt;
        let ct = &self.ct;
        let mv = |m: &Mat<c64>, r0: usize, c0: usize, rows: usize, v: &[c64]| -> Vec<c64> {
            (0..rows)
                .map(|i| {
                    v.iter()
                        .enumerate()
                        .fold(cx(0.0), |acc, (j, x)| acc + m[(r0 + i, c0 + j)] * *x)
                })
                .collect()
        };
        let sub =
            |a: &[c64], b: &[c64]| -> Vec<c64> { a.iter().zip(b).map(|(x, y)| x - y).collect() };
        // g_d = c_d - Cdq m ; h_d = k_d - Kdq m - Kdd g_d
        let gd = sub(&cd, &mv(ct, nq, 0, nd, &mt));
        let hd = sub(&sub(&kd, &mv(kt, nq, 0, nd, &mt)), &mv(kt, nq, nq, nd, &gd));
        // g_q = c_q - Cqq m - Cqd g_d ; h_q = k_q - Kqq m - Kqd g_d
        let gq = sub(&sub(&cq, &mv(ct, 0, 0, nq, &mt)), &mv(ct, 0, nq, nq, &gd));
        let hq = sub(&sub(&kq, &mv(kt, 0, 0, nq, &mt)), &mv(kt, 0, nq, nq, &gd));
        // B = [-g_q ; Cqq g_q - h_q - Cqd (Cdq g_q - h_d) ; Cdq g_q - h_d]
        let bd = sub(&mv(ct, nq, 0, nd, &gq), &hd);
        let bv = sub(&sub(&mv(ct, 0, 0, nq, &gq), &hq), &mv(ct, 0, nq, nq, &bd));
        let mut b = Vec::with_capacity(2 * nq + nd);
        b.extend(gq.iter().map(|z| -z));
        b.extend(bv);
        b.extend(bd);
        let mut c = Vec::with_capacity(2 * nq + nd);
        c.extend(oq.iter().copied());
        c.extend(std::iter::repeat_n(cx(0.0), nq));
        c.extend(od.iter().copied());
        let dot = |a: &[c64], b: &[c64]| a.iter().zip(b).fold(cx(0.0), |acc, (x, y)| acc + x * y);
        let d = ou - dot(&oq, &mt) - dot(&od, &gd);
        Realisation { b, c, d, power }
    }
}

/// Tolerance below which a feedthrough or a first Markov parameter is structurally zero.
const MARKOV_TOL: f64 = 1e-13;

/// The invariant zeros (in `mu`) of a SISO system `(A, B, C, D)`, and how many of them are
/// at the origin (counted exactly). The relative degree is deflated one step at a time:
/// a reflection `U` with `U^H B = beta e_1`; if `(C U)_1` vanishes, the first state is the
/// new input of the remaining ones; otherwise the zeros are the eigenvalues of
/// `A22 - a21 c2 / c1`. Each reflection is applied only on the rows and columns where it
/// is not the identity, so a chain costs `O(n)` a step.
pub(crate) fn siso_zeros(
    a: &Mat<c64>,
    b: &[c64],
    c: &[c64],
    d: c64,
    real: bool,
) -> Result<Option<(Vec<c64>, usize)>, EigenError> {
    let n0 = a.nrows();
    let mut a = a.clone();
    let mut b = b.to_vec();
    let mut c = c.to_vec();
    let norm = |v: &[c64]| v.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt();
    let (bn, cn) = (norm(&b), norm(&c));
    if (bn == 0.0 || cn == 0.0) && d.norm() == 0.0 {
        return Ok(None); // identically zero
    }
    // D != 0: zeros = eig(A - B C / D). With B or C zero these are the eigenvalues of A
    // (every mode decoupled): they cancel the poles, but count at the origin.
    if d.norm() > MARKOV_TOL * bn * cn || bn == 0.0 || cn == 0.0 {
        let z = Mat::from_fn(n0, n0, |i, j| a[(i, j)] - b[i] * c[j] / d);
        return eigenvalues_with_origin(&z, real).map(Some);
    }
    let frob = (0..n0)
        .flat_map(|i| (0..n0).map(move |j| (i, j)))
        .map(|(i, j)| a[(i, j)].norm_sqr())
        .sum::<f64>()
        .sqrt();
    // Couplings below round-off of the whole system are no couplings: a part of the
    // network that the input does not reach gets only round-off, never a zero.
    let floor = 1e-13 * frob.max(bn);
    let c_floor = 1e-13 * cn;
    // The active system is `a[k.., k..]`, `b[k..]`, `c[k..]`: no copy per step.
    for k in 0..n0 {
        let bn = norm(&b[k..]);
        if bn <= floor {
            return Ok(None); // the output does not respond
        }
        // Bring b's largest entry to the front (a permutation similarity), so that the
        // reflection below touches only b's own support.
        let piv = (k..n0)
            .max_by(|&i, &j| b[i].norm().total_cmp(&b[j].norm()))
            .unwrap_or(k);
        if piv != k {
            b.swap(k, piv);
            c.swap(k, piv);
            for j in k..n0 {
                let t = a[(k, j)];
                a[(k, j)] = a[(piv, j)];
                a[(piv, j)] = t;
            }
            for i in k..n0 {
                let t = a[(i, k)];
                a[(i, k)] = a[(i, piv)];
                a[(i, piv)] = t;
            }
        }
        // Householder reflector H = I - tau v v^H with H b = alpha e_k.
        let bk = b[k];
        let phase = if bk.norm() > 0.0 {
            bk / bk.norm()
        } else {
            cx(1.0)
        };
        let alpha = -phase * bn;
        let mut v = vec![cx(0.0); n0];
        v[k..].copy_from_slice(&b[k..]);
        v[k] -= alpha;
        let vn2: f64 = v[k..].iter().map(|z| z.norm_sqr()).sum();
        let nz: Vec<usize> = (k..n0).filter(|&i| v[i] != cx(0.0)).collect();
        if vn2 > 0.0 {
            let tau = 2.0 / vn2;
            // Rows: A[nz, k..] -= tau v (v^H A)
            let mut w = vec![cx(0.0); n0];
            for &i in &nz {
                let vi = v[i].conj();
                for j in k..n0 {
                    w[j] += vi * a[(i, j)];
                }
            }
            for &i in &nz {
                let f = v[i] * tau;
                for j in k..n0 {
                    let wj = w[j];
                    a[(i, j)] -= f * wj;
                }
            }
            // Columns: A[k.., nz] -= tau (A v) v^H
            for i in k..n0 {
                let mut acc = cx(0.0);
                for &j in &nz {
                    acc += a[(i, j)] * v[j];
                }
                let f = acc * tau;
                for &j in &nz {
                    a[(i, j)] -= f * v[j].conj();
                }
            }
            // c <- c H
            let cv = nz.iter().fold(cx(0.0), |acc, &j| acc + c[j] * v[j]);
            for &j in &nz {
                c[j] -= cv * tau * v[j].conj();
            }
        }
        let c1 = c[k];
        let cn = norm(&c[k..]);
        if cn <= c_floor {
            return Ok(None);
        }
        if c1.norm() > MARKOV_TOL * cn {
            let m = n0 - k - 1;
            let z = Mat::from_fn(m, m, |i, j| {
                a[(k + 1 + i, k + 1 + j)] - a[(k + 1 + i, k)] * c[k + 1 + j] / c1
            });
            return eigenvalues_with_origin(&z, real).map(Some);
        }
        // The first state becomes the input of the rest: b <- a21, c <- c2.
        for i in k + 1..n0 {
            b[i] = a[(i, k)];
        }
    }
    Ok(None)
}

/// `P(s)` of the (scaled) free blocks as a sparse matrix, factored at any complex `s` on
/// one symbolic analysis: for transfer values and inverse iteration.
pub(crate) struct SparsePencil {
    n: usize,
    pattern: faer::sparse::SymbolicSparseColMat<usize>,
    symbolic: SymbolicLu<usize>,
    m: Vec<f64>,
    c: Vec<f64>,
    k: Vec<c64>,
}

impl std::fmt::Debug for SparsePencil {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SparsePencil").field("n", &self.n).finish()
    }
}

impl SparsePencil {
    /// The pencil in the coordinates `y` with `x = D y`.
    pub fn new(model: &Model, d: &[f64]) -> Option<Self> {
        let n = model.n_free;
        let mats = &model.matrices;
        let mut trip: Vec<Triplet<usize, usize, (f64, f64, c64)>> = (0..n)
            .map(|i| Triplet::new(i, i, (0.0, 0.0, cx(0.0))))
            .collect();
        for t in mats.mass.triplet_iter() {
            if t.row < n && t.col < n {
                trip.push(Triplet::new(
                    t.row,
                    t.col,
                    (*t.val * d[t.row] * d[t.col], 0.0, cx(0.0)),
                ));
            }
        }
        for t in mats.damping.triplet_iter() {
            if t.row < n && t.col < n {
                trip.push(Triplet::new(
                    t.row,
                    t.col,
                    (0.0, *t.val * d[t.row] * d[t.col], cx(0.0)),
                ));
            }
        }
        for t in mats.stiffness.triplet_iter() {
            if t.row < n && t.col < n {
                trip.push(Triplet::new(
                    t.row,
                    t.col,
                    (0.0, 0.0, *t.val * (d[t.row] * d[t.col])),
                ));
            }
        }
        let pat: Vec<Triplet<usize, usize, f64>> = trip
            .iter()
            .map(|t| Triplet::new(t.row, t.col, 0.0))
            .collect();
        let pm = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &pat).ok()?;
        let pattern = pm.symbolic().to_owned().ok()?;
        // Values aligned to the pattern.
        let col_ptr = pattern.col_ptr();
        let row_idx = pattern.row_idx();
        let nnz = row_idx.len();
        let (mut m, mut c, mut k) = (vec![0.0; nnz], vec![0.0; nnz], vec![cx(0.0); nnz]);
        for t in &trip {
            let range = col_ptr[t.col]..col_ptr[t.col + 1];
            let pos = range.start + row_idx[range].binary_search(&t.row).ok()?;
            m[pos] += t.val.0;
            c[pos] += t.val.1;
            k[pos] += t.val.2;
        }
        let symbolic = SymbolicLu::try_new(pattern.as_ref()).ok()?;
        Some(SparsePencil {
            n,
            pattern,
            symbolic,
            m,
            c,
            k,
        })
    }

    /// Stored entries of the pattern (for a cost estimate).
    pub fn nnz(&self) -> usize {
        self.m.len()
    }

    /// `(2 s M + C) x`.
    pub fn apply_derivative(&self, s: c64, x: &Mat<c64>) -> Mat<c64> {
        let mut out = Mat::<c64>::zeros(self.n, 1);
        let col_ptr = self.pattern.col_ptr();
        let row_idx = self.pattern.row_idx();
        for j in 0..self.n {
            for q in col_ptr[j]..col_ptr[j + 1] {
                out[(row_idx[q], 0)] += (s * (2.0 * self.m[q]) + self.c[q]) * x[(j, 0)];
            }
        }
        out
    }

    /// The sparse LU of `P(s)`.
    pub(crate) fn factor(&self, s: c64) -> Option<SparseLu<usize, c64>> {
        let vals: Vec<c64> = (0..self.m.len())
            .map(|i| s * s * self.m[i] + s * self.c[i] + self.k[i])
            .collect();
        let a = faer::sparse::SparseColMatRef::new(self.pattern.as_ref(), &vals);
        SparseLu::try_new_with_symbolic(self.symbolic.clone(), a).ok()
    }

    /// `x^T P(s) x` and `x^T P'(s) x` (the bilinear form, not Hermitian: `P` is
    /// complex symmetric, so `x^T` is its left eigenvector where `x` is the right one).
    fn forms(&self, s: c64, x: &[c64]) -> (c64, c64) {
        let col_ptr = self.pattern.col_ptr();
        let row_idx = self.pattern.row_idx();
        let (mut p, mut dp) = (cx(0.0), cx(0.0));
        for j in 0..self.n {
            for q in col_ptr[j]..col_ptr[j + 1] {
                let w = x[row_idx[q]] * x[j];
                p += (s * s * self.m[q] + s * self.c[q] + self.k[q]) * w;
                dp += (s * (2.0 * self.m[q]) + self.c[q]) * w;
            }
        }
        (p, dp)
    }

    /// A root of `det P` refined from `s0` by the two-sided Rayleigh iteration
    /// `s <- s - x^T P(s) x / x^T P'(s) x` with `x` from inverse iteration at `s` (cubic
    /// convergence for a simple root); `s0` itself when the steps do not settle.
    pub fn refine_root(&self, s0: c64) -> c64 {
        self.rayleigh_root(s0).0
    }

    /// The root of `det P` that the Rayleigh iteration from `s0` settles on, if it settles
    /// within `1e-4 |s0|` of it: a pole next to a zero's candidate.
    pub fn nearby_root(&self, s0: c64) -> Option<c64> {
        let (s, settled) = self.rayleigh_root(s0);
        settled.then_some(s)
    }

    /// `(root, settled)`; see [`SparsePencil::refine_root`].
    fn rayleigh_root(&self, s0: c64) -> (c64, bool) {
        let n = self.n;
        let mut s = s0;
        let mut last = f64::INFINITY;
        for _ in 0..4 {
            let shift = s * c64::new(1.0, 1e-13) + c64::new(1e-300, 0.0);
            let Some(lu) = self.factor(shift) else {
                // Singular to working precision: s is on the root.
                return (s, true);
            };
            let b = Mat::from_fn(n, 1, |i, _| {
                c64::new(1.0 + 0.37 * ((i * 7919) % 13) as f64, 0.1 * i as f64)
            });
            let mut x = lu.solve(&b);
            x = lu.solve(&x);
            if !check_finite(&x) {
                return (s, true);
            }
            let peak = (0..n).map(|i| x[(i, 0)].norm()).fold(0.0, f64::max);
            if !(peak > 0.0 && peak.is_finite()) {
                return (s, true);
            }
            let xv: Vec<c64> = (0..n).map(|i| x[(i, 0)] / peak).collect();
            let (p, dp) = self.forms(s, &xv);
            if dp.norm() == 0.0 {
                return (s, false);
            }
            let step = p / dp;
            if !(step.re.is_finite() && step.im.is_finite()) {
                return (s, false);
            }
            let size = step.norm();
            if size > 1e-4 * s0.norm().max(1e-300) || size > last {
                return if last.is_finite() {
                    (s, last <= 1e-10 * s.norm())
                } else {
                    (s0, false)
                };
            }
            s -= step;
            last = size;
            if size <= 1e-16 * s.norm() {
                break;
            }
        }
        (s, last <= 1e-10 * s.norm())
    }

    /// An undamped mode's `w^2` refined by inverse iteration on `Re K - sigma M` and the
    /// Rayleigh quotient `x^T Re(K) x / x^T M x` (its error is the square of the
    /// vector's): `lam` itself when that fails.
    pub fn refine_mode(&self, lam: f64) -> f64 {
        let n = self.n;
        if lam.is_nan() || lam <= 0.0 {
            return lam;
        }
        let sigma = lam * (1.0 + 1e-10);
        let vals: Vec<c64> = (0..self.m.len())
            .map(|i| cx(self.k[i].re - sigma * self.m[i]))
            .collect();
        let a = faer::sparse::SparseColMatRef::new(self.pattern.as_ref(), &vals);
        let Ok(lu) = SparseLu::try_new_with_symbolic(self.symbolic.clone(), a) else {
            return lam;
        };
        let mut x = Mat::from_fn(n, 1, |i, _| cx(1.0 + 0.37 * ((i * 7919) % 13) as f64));
        for _ in 0..2 {
            x = lu.solve(&x);
            let peak = (0..n).map(|i| x[(i, 0)].norm()).fold(0.0, f64::max);
            if !(peak > 0.0 && peak.is_finite()) {
                return lam;
            }
            x = Mat::from_fn(n, 1, |i, _| cx(x[(i, 0)].re / peak));
        }
        let col_ptr = self.pattern.col_ptr();
        let row_idx = self.pattern.row_idx();
        let (mut num, mut den) = (0.0, 0.0);
        for j in 0..n {
            for q in col_ptr[j]..col_ptr[j + 1] {
                let w = x[(row_idx[q], 0)].re * x[(j, 0)].re;
                num += self.k[q].re * w;
                den += self.m[q] * w;
            }
        }
        let r = num / den;
        // Accept only a correction the dense value could have missed (round-off of a
        // graded spectrum), not a jump to another mode.
        if r.is_finite() && (r - lam).abs() <= 1e-4 * lam {
            r
        } else {
            lam
        }
    }

    /// `x^H M x`, `x^H C x`, `x^H Re(K) x`.
    pub fn rayleigh(&self, x: &[c64]) -> (f64, f64, f64) {
        let col_ptr = self.pattern.col_ptr();
        let row_idx = self.pattern.row_idx();
        let (mut m, mut c, mut k) = (0.0, 0.0, 0.0);
        for j in 0..self.n {
            for p in col_ptr[j]..col_ptr[j + 1] {
                let w = x[row_idx[p]].conj() * x[j];
                m += self.m[p] * w.re;
                c += self.c[p] * w.re;
                k += self.k[p].re * w.re;
            }
        }
        (m, c, k)
    }

    /// A null vector of `P(s)` for `s` near a root, by two steps of inverse iteration.
    pub fn null_vector(&self, s: c64) -> Option<Vec<c64>> {
        let n = self.n;
        let shift =
            s * c64::new(1.0 + 1e-10, 1e-10) + c64::new(1e-12, 1e-12) * s.norm().max(1e-300);
        let mut x = Mat::from_fn(n, 1, |i, _| {
            c64::new(1.0 + 0.37 * ((i * 7919) % 13) as f64, 0.1 * i as f64)
        });
        let lu = self.factor(shift)?;
        for _ in 0..3 {
            x = lu.solve(&x);
            if !check_finite(&x) {
                return None;
            }
            let peak = (0..n).map(|i| x[(i, 0)].norm()).fold(0.0, f64::max);
            if !(peak.is_finite() && peak > 0.0) {
                return None;
            }
            x = Mat::from_fn(n, 1, |i, _| x[(i, 0)] / peak);
        }
        Some((0..n).map(|i| x[(i, 0)]).collect())
    }
}
