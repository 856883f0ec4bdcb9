//! Poles, zeros and modes, computed in second-order form.
//!
//! - Poles: the finite roots of `det(l^2 M_ff + l C_ff + K_ff) = 0`. Massless directions
//!   (the null space of `M_ff`, found by its eigendecomposition, so a lever mass's
//!   combinations are handled too) are split off exactly first: those that a damper
//!   touches become first-order states, the rest are condensed statically. The remaining
//!   linearisation has a nonsingular right-hand matrix, so faer's QZ returns only finite
//!   eigenvalues.
//! - Zeros of a channel: the finite roots of the bordered pencil
//!   `[[Z_ff(s), Z_fp(s) e_in], [o_f(s)^T, o_p(s)]]`. Exact powers of `s` come out of its
//!   border first, the multiplicity of the root at the origin is counted from ranks, and
//!   the other roots come from QZ on the linearisation (eigenvalues with
//!   `|beta| <= 1e-13 |alpha|` or beyond `1e8` times the root scale are infinite),
//!   polished by Newton on `det P`. Each is kept only if `T` itself vanishes there: at a
//!   true zero `|T|` is tiny against its value a little way off, while a spurious root
//!   (a perturbed infinite one, or a pole that cancels) does not make it vanish.
//! - Modes: undamped natural frequencies and shapes of `(Re K_ff, M_ff)`, massless
//!   directions condensed statically (exact for the undamped problem).
//!
//! Convention: of each pair of roots only the one with `Im(l) >= 0` is reported (real
//! roots all). With hysteretic springs the roots do not come in conjugate pairs; the
//! physical ones are followed from the lossless problem, where they are exactly the
//! `Im >= 0` half, as the loss factors grow to their values: the positive-frequency
//! branch of each oscillatory root, and every first-order root, also one that the loss
//! pushes below the real axis.

use crate::frf::output_row;
use faer::linalg::solvers::{GeneralizedEigen, Solve};
use faer::{Mat, Side, c64};
use qcar_model::{InputKind, Model};
use std::f64::consts::TAU;

/// A quadratic matrix pencil `(M, C, K)` of `s^2 M + s C + K`.
type Pencil = (Mat<c64>, Mat<c64>, Mat<c64>);
/// A pencil with the number of roots at `s = 0` taken out of it.
type DeflatedPencil = (Mat<c64>, Mat<c64>, Mat<c64>, usize);
/// An orthonormal split of a symmetric matrix: range basis, its eigenvalues, null basis.
type Split = (Mat<f64>, Vec<f64>, Mat<f64>);

/// Dense eigen-analysis is refused above this many free coordinates.
pub const DENSE_EIGEN_LIMIT: usize = 1000;

/// A root `l` of the characteristic equation, in rad/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pole {
    pub lambda: c64,
}

impl Pole {
    pub fn natural_frequency_hz(&self) -> f64 {
        self.lambda.norm() / TAU
    }

    pub fn damped_frequency_hz(&self) -> f64 {
        self.lambda.im / TAU
    }

    /// `-Re(l) / |l|`: 1 for a real decaying root, 0 for an undamped one.
    pub fn damping_ratio(&self) -> f64 {
        let n = self.lambda.norm();
        if n == 0.0 { 0.0 } else { -self.lambda.re / n }
    }
}

/// A zero of one channel (output, input), in rad/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Zero {
    pub s: c64,
}

impl Zero {
    pub fn frequency_hz(&self) -> f64 {
        self.s.norm() / TAU
    }
}

/// An undamped mode of `(Re K_ff, M_ff)`.
#[derive(Debug, Clone)]
pub struct Mode {
    pub frequency_hz: f64,
    /// Per free coordinate (index into `Model::coords`), normalised to unit modal mass
    /// (`phi^T M phi = 1`).
    pub shape: Vec<f64>,
    /// The generalized mass `phi^T M phi` of the shape scaled so that its largest
    /// component is 1: a physical mass, e.g. about the body mass for body bounce.
    pub modal_mass: f64,
    /// Per input (as in `Model::inputs`): `phi^T (M_ff r + M_fp e)` for a base input,
    /// with `r` the free coordinates' static response to a unit input; `phi^T F` for a
    /// force input. Its square is the mode's effective mass for that input.
    pub participation: Vec<f64>,
    /// Per inertial element (masses, levers, inerters; index into `Model::elements`), its
    /// share of the mode's kinetic energy.
    pub kinetic_energy_fraction: Vec<(usize, f64)>,
}

#[derive(Debug, Clone, PartialEq)]
pub enum EigenError {
    TooLarge {
        n_free: usize,
    },
    /// faer's eigen-solver did not converge.
    NoConvergence(String),
    /// Massless coordinates that no spring holds: the static condensation is singular.
    FloatingMassless,
    UnknownChannel(String),
    /// The output does not respond to the input at all.
    IdenticallyZero,
}

impl std::fmt::Display for EigenError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EigenError::TooLarge { n_free } => write!(
                f,
                "{n_free} free coordinates is too many for a dense eigen-analysis (limit {DENSE_EIGEN_LIMIT})"
            ),
            EigenError::NoConvergence(m) => write!(f, "the eigen-solver did not converge: {m}"),
            EigenError::FloatingMassless => write!(
                f,
                "a massless coordinate is held by no spring, so it cannot be condensed"
            ),
            EigenError::UnknownChannel(m) => f.write_str(m),
            EigenError::IdenticallyZero => {
                f.write_str("the output does not respond to this input: every s is a zero")
            }
        }
    }
}

impl std::error::Error for EigenError {}

/// The free-free blocks of M, C (real) and K (complex) as dense matrices.
struct DenseSystem {
    m: Mat<f64>,
    c: Mat<f64>,
    k: Mat<c64>,
}

fn dense_free(model: &Model) -> Result<DenseSystem, EigenError> {
    let nf = model.n_free;
    if nf > DENSE_EIGEN_LIMIT {
        return Err(EigenError::TooLarge { n_free: nf });
    }
    let mut m = Mat::<f64>::zeros(nf, nf);
    let mut c = Mat::<f64>::zeros(nf, nf);
    let mut k = Mat::<c64>::zeros(nf, nf);
    let mats = &model.matrices;
    for t in mats.mass.triplet_iter() {
        if t.row < nf && t.col < nf {
            m[(t.row, t.col)] += *t.val;
        }
    }
    for t in mats.damping.triplet_iter() {
        if t.row < nf && t.col < nf {
            c[(t.row, t.col)] += *t.val;
        }
    }
    for t in mats.stiffness.triplet_iter() {
        if t.row < nf && t.col < nf {
            k[(t.row, t.col)] += *t.val;
        }
    }
    Ok(DenseSystem { m, c, k })
}

fn frobenius<T: Copy>(a: &Mat<T>, abs: impl Fn(T) -> f64) -> f64 {
    let mut s = 0.0;
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            s += abs(a[(i, j)]).powi(2);
        }
    }
    s.sqrt()
}

fn cx(x: f64) -> c64 {
    c64::new(x, 0.0)
}

/// Eigenvalues `l = alpha / beta` of the pencil `A - l B` (faer's complex QZ), with the
/// infinite ones (`beta = 0`) dropped only when `|beta| <= tol |alpha|`.
fn pencil_eigenvalues(a: &Mat<c64>, b: &Mat<c64>, tol: f64) -> Result<Vec<c64>, EigenError> {
    if a.nrows() == 0 {
        return Ok(Vec::new());
    }
    let gevd = GeneralizedEigen::new(a.as_ref(), b.as_ref())
        .map_err(|e| EigenError::NoConvergence(format!("{e:?}")))?;
    let alpha = gevd.S_a().column_vector();
    let beta = gevd.S_b().column_vector();
    let mut out = Vec::new();
    for i in 0..a.nrows() {
        let (al, be) = (alpha[i], beta[i]);
        if be.norm() > tol * al.norm() && be.norm() > 0.0 {
            out.push(al / be);
        } else if al.norm() == 0.0 && be.norm() == 0.0 {
            return Err(EigenError::IdenticallyZero);
        }
    }
    Ok(out)
}

/// The scale `gamma` of the roots of `l^2 M + l C + K` (Fan, Lin & Van Dooren): the
/// linearisation is solved in `mu = l / gamma`, where its blocks have comparable norms.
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

/// Keeps the physical half of the roots: `Im >= 0` (real roots included); with a loss
/// factor `max_loss`, roots just below the real axis (|Im| <= max_loss |l|) too.
fn upper_half(roots: Vec<c64>, max_loss: f64) -> Vec<c64> {
    let tol = 1e-9 + max_loss;
    sort_roots(
        roots
            .into_iter()
            .filter(|l| l.im >= -tol * l.norm())
            .collect(),
    )
}

fn max_loss(model: &Model) -> f64 {
    model
        .elements
        .iter()
        .map(|e| e.loss.abs())
        .fold(0.0, f64::max)
}

/// An orthonormal basis split of a real symmetric matrix: eigenvectors whose eigenvalue
/// is significant (`|e| > rel * max|e|`) and those that are numerically zero.
fn split_symmetric(a: &Mat<f64>, rel: f64) -> Result<Split, EigenError> {
    let n = a.nrows();
    if n == 0 {
        return Ok((Mat::zeros(0, 0), Vec::new(), Mat::zeros(0, 0)));
    }
    let evd = a
        .self_adjoint_eigen(Side::Lower)
        .map_err(|e| EigenError::NoConvergence(format!("{e:?}")))?;
    let s = evd.S().column_vector();
    let u = evd.U();
    let max = (0..n).map(|i| s[i].abs()).fold(0.0, f64::max);
    let range: Vec<usize> = (0..n)
        .filter(|&i| s[i].abs() > rel * max && max > 0.0)
        .collect();
    let null: Vec<usize> = (0..n).filter(|i| !range.contains(i)).collect();
    let pick = |cols: &[usize]| Mat::<f64>::from_fn(n, cols.len(), |i, j| u[(i, cols[j])]);
    Ok((
        pick(&range),
        range.iter().map(|&i| s[i]).collect(),
        pick(&null),
    ))
}

fn to_complex(a: &Mat<f64>) -> Mat<c64> {
    Mat::from_fn(a.nrows(), a.ncols(), |i, j| cx(a[(i, j)]))
}

/// `X^T A Y` for real `X`, `Y`.
fn congruence(x: &Mat<f64>, a: &Mat<c64>, y: &Mat<f64>) -> Mat<c64> {
    to_complex(&x.transpose().to_owned()) * a * to_complex(y)
}

/// The poles of the model, sorted by natural frequency.
pub fn poles(model: &Model) -> Result<Vec<Pole>, EigenError> {
    let sys = dense_free(model)?;
    let nf = model.n_free;
    // Rigid-body roots at the origin, counted exactly (QZ returns a k-fold root only to
    // ~eps^(1/k)); the candidates nearest the origin stand for them.
    let (nm, nc, nk) = (
        frobenius(&sys.m, f64::abs),
        frobenius(&sys.c, f64::abs),
        frobenius(&sys.k, |z: c64| z.norm()),
    );
    let gamma = root_scale(nm, nc, nk);
    let delta = 1.0 / (nk + gamma * nc + gamma * gamma * nm).max(f64::MIN_POSITIVE);
    let at_origin = origin_multiplicity(
        &Mat::from_fn(nf, nf, |i, j| cx(sys.m[(i, j)] * gamma * gamma * delta)),
        &Mat::from_fn(nf, nf, |i, j| cx(sys.c[(i, j)] * gamma * delta)),
        &Mat::from_fn(nf, nf, |i, j| sys.k[(i, j)] * delta),
    )?;
    let roots_at = |t: f64| -> Result<Vec<c64>, EigenError> {
        let scaled = DenseSystem {
            m: sys.m.clone(),
            c: sys.c.clone(),
            k: Mat::from_fn(nf, nf, |i, j| {
                c64::new(sys.k[(i, j)].re, t * sys.k[(i, j)].im)
            }),
        };
        let mut roots = quadratic_roots_symmetric(&scaled)?;
        roots.sort_by(|a, b| a.norm().total_cmp(&b.norm()));
        Ok(roots.split_off(at_origin.min(roots.len())))
    };
    let mut roots = track_physical(roots_at, max_loss(model), nf <= TRACKING_LIMIT)?;
    roots.extend(std::iter::repeat_n(c64::new(0.0, 0.0), at_origin));
    Ok(sort_roots(roots)
        .into_iter()
        .map(|lambda| Pole { lambda })
        .collect())
}

/// Above this many free coordinates roots are not tracked from the lossless problem
/// (see `track_physical`); the `Im >= -max_loss |l|` rule decides instead.
const TRACKING_LIMIT: usize = 400;

/// The physical roots of a pencil whose stiffness has a loss part scaled by `t`: at
/// `t = 0` (no loss) the pencil is real, its roots come in conjugate pairs and the
/// physical ones are exactly the `Im >= 0` half (real roots all); they are followed in
/// 16 steps to `t = 1` by nearest match. This keeps an overdamped root that the loss
/// pushes below the real axis, and drops the negative-frequency partner of a lightly
/// damped one. Without loss only `t = 1` is solved; without `track` (large models) the
/// `Im >= -max_loss |l|` rule decides.
fn track_physical(
    roots_at: impl Fn(f64) -> Result<Vec<c64>, EigenError>,
    max_loss: f64,
    track: bool,
) -> Result<Vec<c64>, EigenError> {
    if max_loss == 0.0 || !track {
        return Ok(upper_half(roots_at(1.0)?, max_loss));
    }
    let mut tracked = upper_half(roots_at(0.0)?, 0.0);
    const STEPS: usize = 16;
    for step in 1..=STEPS {
        let pool = roots_at(step as f64 / STEPS as f64)?;
        // Greedy matching, closest pairs first, each pool root used once.
        let mut pairs: Vec<(f64, usize, usize)> = Vec::with_capacity(tracked.len() * pool.len());
        for (i, a) in tracked.iter().enumerate() {
            for (j, b) in pool.iter().enumerate() {
                pairs.push(((a - b).norm() / a.norm().max(b.norm()).max(1e-300), i, j));
            }
        }
        pairs.sort_by(|x, y| x.0.total_cmp(&y.0));
        let mut next: Vec<Option<c64>> = vec![None; tracked.len()];
        let mut used = vec![false; pool.len()];
        for (distance, i, j) in pairs {
            // A root moves a little per step; one with no root nearby was spurious.
            if distance > 0.2 {
                break;
            }
            if next[i].is_none() && !used[j] {
                next[i] = Some(pool[j]);
                used[j] = true;
            }
        }
        tracked = next.into_iter().flatten().collect();
    }
    Ok(tracked)
}

/// Roots by magnitude, then imaginary and real part; near-real ones made real.
fn sort_roots(roots: Vec<c64>) -> Vec<c64> {
    let mut roots: Vec<c64> = roots
        .into_iter()
        .map(|l| {
            if l.im.abs() <= 1e-12 * l.norm() {
                c64::new(l.re, 0.0)
            } else {
                l
            }
        })
        .map(|l| {
            if l.re.abs() <= 1e-12 * l.norm() {
                c64::new(0.0, l.im)
            } else {
                l
            }
        })
        .collect();
    roots.sort_by(|a, b| {
        a.norm()
            .total_cmp(&b.norm())
            .then(a.im.total_cmp(&b.im))
            .then(a.re.total_cmp(&b.re))
    });
    roots
}

/// All finite roots of `det(l^2 M + l C + K)` for symmetric `M`, `C` (real) and `K`,
/// with massless directions split off exactly (see the module docs).
fn quadratic_roots_symmetric(sys: &DenseSystem) -> Result<Vec<c64>, EigenError> {
    let n = sys.m.nrows();
    if n == 0 {
        return Ok(Vec::new());
    }
    let nm = frobenius(&sys.m, f64::abs);
    let nc = frobenius(&sys.c, f64::abs);
    let nk = frobenius(&sys.k, |z: c64| z.norm());
    let gamma = root_scale(nm, nc, nk);
    // Scaled: l = gamma mu; M' = gamma^2 M, C' = gamma C, K' = K, all divided by a common
    // norm so the pencil is well balanced.
    let delta = 1.0 / (nk + gamma * nc + gamma * gamma * nm).max(f64::MIN_POSITIVE);
    let m = Mat::from_fn(n, n, |i, j| sys.m[(i, j)] * gamma * gamma * delta);
    let c = Mat::from_fn(n, n, |i, j| sys.c[(i, j)] * gamma * delta);
    let k = Mat::from_fn(n, n, |i, j| sys.k[(i, j)] * delta);

    // 1. Split M's range (q) from its null space.
    let (vq, mq, vn) = split_symmetric(&m, 1e-12)?;
    // 2. Within M's null space, split the directions a damper touches (d) from the
    //    static ones (s).
    let c_nn = vn.transpose() * &c * &vn;
    let (wd, _, ws) = split_symmetric(&c_nn, 1e-12)?;
    let vd = &vn * &wd;
    let vs = &vn * &ws;
    let (nq, nd, ns) = (vq.ncols(), vd.ncols(), vs.ncols());
    // Static directions must carry no damping at all (true for dampers with c >= 0).
    let c_s_all = vs.transpose() * &c;
    if ns > 0 && frobenius(&c_s_all, f64::abs) > 1e-9 * frobenius(&c, f64::abs).max(1e-300) {
        return general_quadratic_roots(&m, &c, &k)
            .map(|r| r.into_iter().map(|mu| mu * gamma).collect());
    }
    let kc = |x: &Mat<f64>, y: &Mat<f64>| congruence(x, &k, y);
    let rc = |x: &Mat<f64>, y: &Mat<f64>| to_complex(&(x.transpose() * &c * y));
    // 3. Condense the static directions: x_s = -K_ss^{-1} (K_sq x_q + K_sd x_d).
    let k_ss = kc(&vs, &vs);
    let dyn_basis: Mat<f64> = {
        let mut b = Mat::<f64>::zeros(n, nq + nd);
        for j in 0..nq {
            for i in 0..n {
                b[(i, j)] = vq[(i, j)];
            }
        }
        for j in 0..nd {
            for i in 0..n {
                b[(i, nq + j)] = vd[(i, j)];
            }
        }
        b
    };
    let mut k_r = kc(&dyn_basis, &dyn_basis);
    if ns > 0 {
        let k_sx = kc(&vs, &dyn_basis);
        let lu = k_ss.partial_piv_lu();
        let sol = lu.solve(&k_sx);
        if (0..sol.nrows()).any(|i| {
            (0..sol.ncols()).any(|j| !sol[(i, j)].re.is_finite() || !sol[(i, j)].im.is_finite())
        }) {
            return Err(EigenError::FloatingMassless);
        }
        let k_xs = kc(&dyn_basis, &vs);
        k_r = &k_r - &k_xs * &sol;
    }
    // 4. Linearise in z = [x_q, v_q, x_d]:
    //    B = [[I, 0, 0], [0, M_qq, C_qd], [0, 0, C_dd]],
    //    A = [[0, I, 0], [-K_qq, -C_qq, -K_qd], [-K_dq, -C_dq, -K_dd]].
    let size = 2 * nq + nd;
    let mut a = Mat::<c64>::zeros(size, size);
    let mut b = Mat::<c64>::zeros(size, size);
    let c_qq = rc(&vq, &vq);
    let c_qd = rc(&vq, &vd);
    let c_dq = rc(&vd, &vq);
    let c_dd = rc(&vd, &vd);
    for i in 0..nq {
        b[(i, i)] = cx(1.0);
        a[(i, nq + i)] = cx(1.0);
        b[(nq + i, nq + i)] = cx(mq[i]);
    }
    for i in 0..nq {
        for j in 0..nq {
            a[(nq + i, j)] = -k_r[(i, j)];
            a[(nq + i, nq + j)] = -c_qq[(i, j)];
        }
        for j in 0..nd {
            b[(nq + i, 2 * nq + j)] = c_qd[(i, j)];
            a[(nq + i, 2 * nq + j)] = -k_r[(i, nq + j)];
        }
    }
    for i in 0..nd {
        for j in 0..nq {
            a[(2 * nq + i, j)] = -k_r[(nq + i, j)];
            a[(2 * nq + i, nq + j)] = -c_dq[(i, j)];
        }
        for j in 0..nd {
            b[(2 * nq + i, 2 * nq + j)] = c_dd[(i, j)];
            a[(2 * nq + i, 2 * nq + j)] = -k_r[(nq + i, nq + j)];
        }
    }
    // B is nonsingular here (identity, the diagonal of M's range, C on the damped
    // massless directions), so the roots are the eigenvalues of B^-1 A. faer's complex QZ
    // can fail to converge on these pencils (seen on a 50-segment tire chain); its
    // standard eigen-solver on B^-1 A does not.
    let a = b.partial_piv_lu().solve(&a);
    let mu = if a.nrows() == 0 {
        Vec::new()
    } else {
        a.eigenvalues()
            .map_err(|e| EigenError::NoConvergence(format!("{e:?}")))?
    };
    Ok(mu.into_iter().map(|mu| mu * gamma).collect())
}

/// Finite roots of a general (possibly nonsymmetric) quadratic pencil in already scaled
/// form, by QZ on the first companion linearisation; infinite roots are those with
/// `|beta| <= 1e-10 |alpha|`.
fn general_quadratic_roots(
    m: &Mat<f64>,
    c: &Mat<f64>,
    k: &Mat<c64>,
) -> Result<Vec<c64>, EigenError> {
    let (a, b) = companion(&to_complex(m), &to_complex(c), k);
    pencil_eigenvalues(&a, &b, 1e-10)
}

/// First companion linearisation of `l^2 M + l C + K`: `A z = l B z`, `z = [x, l x]`.
fn companion(m: &Mat<c64>, c: &Mat<c64>, k: &Mat<c64>) -> (Mat<c64>, Mat<c64>) {
    let n = m.nrows();
    let mut a = Mat::<c64>::zeros(2 * n, 2 * n);
    let mut b = Mat::<c64>::zeros(2 * n, 2 * n);
    for i in 0..n {
        a[(i, n + i)] = cx(1.0);
        b[(i, i)] = cx(1.0);
        for j in 0..n {
            a[(n + i, j)] = -k[(i, j)];
            a[(n + i, n + j)] = -c[(i, j)];
            b[(n + i, n + j)] = m[(i, j)];
        }
    }
    (a, b)
}

/// The bordered quadratic pencil of a channel: unknowns `[x_f; u]` (u the input's
/// amplitude), rows `Z_ff x_f + z_in u = 0` and the output row.
fn bordered_pencil(model: &Model, output: usize, input: usize) -> Result<Pencil, EigenError> {
    let sys = dense_free(model)?;
    let nf = model.n_free;
    let n = nf + 1;
    let mut m = Mat::<c64>::zeros(n, n);
    let mut c = Mat::<c64>::zeros(n, n);
    let mut k = Mat::<c64>::zeros(n, n);
    for i in 0..nf {
        for j in 0..nf {
            m[(i, j)] = cx(sys.m[(i, j)]);
            c[(i, j)] = cx(sys.c[(i, j)]);
            k[(i, j)] = sys.k[(i, j)];
        }
    }
    let inp = &model.inputs[input];
    let input_coord = match &inp.kind {
        InputKind::Displacement { coord } => {
            let mats = &model.matrices;
            for t in mats.mass.triplet_iter() {
                if t.col == *coord && t.row < nf {
                    m[(t.row, nf)] += cx(*t.val);
                }
            }
            for t in mats.damping.triplet_iter() {
                if t.col == *coord && t.row < nf {
                    c[(t.row, nf)] += cx(*t.val);
                }
            }
            for t in mats.stiffness.triplet_iter() {
                if t.col == *coord && t.row < nf {
                    k[(t.row, nf)] += *t.val;
                }
            }
            Some(*coord)
        }
        InputKind::Force { form } => {
            for &(i, v) in &form.terms {
                k[(i, nf)] -= cx(v);
            }
            None
        }
    };
    // The output row: a form over [x_f; u] times 1, s or s^2.
    let (row, power, factor) = output_row(model, &model.outputs[output]);
    let target = match power {
        0 => &mut k,
        1 => &mut c,
        _ => &mut m,
    };
    for &(i, v) in &row.terms {
        if i < nf {
            target[(nf, i)] += factor * v;
        } else if Some(i) == input_coord {
            target[(nf, nf)] += factor * v;
        }
    }
    Ok((m, c, k))
}

/// The zeros of the response of `output` to `input` (indices into the model's lists),
/// sorted by frequency.
pub fn zeros(model: &Model, output: usize, input: usize) -> Result<Vec<Zero>, EigenError> {
    let (m, c, k) = bordered_pencil(model, output, input)?;
    let (m, c, k, at_origin) = deflate_origin(m, c, k)?;
    let nm = frobenius(&m, |z: c64| z.norm());
    let nc = frobenius(&c, |z: c64| z.norm());
    let nk = frobenius(&k, |z: c64| z.norm());
    let gamma = root_scale(nm, nc, nk);
    let delta = 1.0 / (nk + gamma * nc + gamma * gamma * nm).max(f64::MIN_POSITIVE);
    let n = m.nrows();
    let ms = Mat::from_fn(n, n, |i, j| m[(i, j)] * (gamma * gamma * delta));
    let cs = Mat::from_fn(n, n, |i, j| c[(i, j)] * (gamma * delta));
    let ks = Mat::from_fn(n, n, |i, j| k[(i, j)] * delta);
    // A channel whose response is round-off everywhere (an output that this input cannot
    // move) has det P = 0 for every s: no zeros to find.
    let probes = [0.3_f64, 1.1, 2.0].map(|t| c64::new(gamma * t.cos(), gamma * t.sin()));
    if probes.iter().all(|&s| {
        transfer_with_size(model, output, input, s)
            .is_some_and(|(t, size)| t.norm() <= 1e-10 * size)
    }) {
        return Err(EigenError::IdenticallyZero);
    }
    // Rank decisions need the border on the block's scale: the input's column and the
    // output's row come in their own units (a unit force against kN/m stiffnesses).
    // Scaling a row or a column leaves the roots where they are.
    let (mut mb, mut cb, mut kb) = (ms.clone(), cs.clone(), ks.clone());
    balance_border(&mut mb, &mut cb, &mut kb, 1.0);
    // Roots at the origin: QZ returns a k-fold root there only to ~eps^(1/k), so its
    // multiplicity is counted exactly instead, from the ranks of block Toeplitz
    // matrices, and the k candidates nearest the origin stand for it. Poles at the
    // origin (a floating network) cancel as many.
    let in_pencil = origin_multiplicity(&mb, &cb, &kb)?;
    let sys = dense_free(model)?;
    let nf = model.n_free;
    let poles_at_origin = origin_multiplicity(
        &Mat::from_fn(nf, nf, |i, j| cx(sys.m[(i, j)] * gamma * gamma * delta)),
        &Mat::from_fn(nf, nf, |i, j| cx(sys.c[(i, j)] * gamma * delta)),
        &Mat::from_fn(nf, nf, |i, j| sys.k[(i, j)] * delta),
    )?;
    let at_origin = (in_pencil + at_origin).saturating_sub(poles_at_origin);
    // The candidates with the loss scaled by t (see `track_physical`).
    let roots_at = |t: f64| -> Result<Vec<c64>, EigenError> {
        let kt = Mat::from_fn(n, n, |i, j| c64::new(ks[(i, j)].re, t * ks[(i, j)].im));
        let (a, b) = companion(&ms, &cs, &kt);
        let mut mu = pencil_eigenvalues(&a, &b, 1e-13)?;
        mu.sort_by(|x, y| x.norm().total_cmp(&y.norm()));
        Ok(mu
            .into_iter()
            .skip(in_pencil)
            .filter(|mu| mu.re.is_finite() && mu.im.is_finite() && mu.norm() <= 1e8)
            .map(|mu| mu * gamma)
            .collect())
    };
    let candidates = track_physical(roots_at, max_loss(model), n <= TRACKING_LIMIT)?;
    let mut found = Vec::new();
    for s in candidates {
        let s = polish(&m, &c, &k, s);
        if is_true_zero(model, output, input, s, gamma) {
            found.push(s);
        }
    }
    found.extend(std::iter::repeat_n(c64::new(0.0, 0.0), at_origin));
    Ok(sort_roots(found).into_iter().map(|s| Zero { s }).collect())
}

/// A few Newton steps on `det P(s)` (`d/ds log det P = tr(P^-1 P')`), kept only if they
/// converge: QZ's roots of a pencil with widely spread scales can be off by more than
/// the zero test tolerates.
fn polish(m: &Mat<c64>, c: &Mat<c64>, k: &Mat<c64>, s0: c64) -> c64 {
    let n = m.nrows();
    let mut s = s0;
    for _ in 0..4 {
        let p = Mat::from_fn(n, n, |i, j| m[(i, j)] * s * s + c[(i, j)] * s + k[(i, j)]);
        let dp = Mat::from_fn(n, n, |i, j| m[(i, j)] * (s * 2.0) + c[(i, j)]);
        let x = p.partial_piv_lu().solve(&dp);
        let trace = (0..n).fold(cx(0.0), |acc, i| acc + x[(i, i)]);
        if !(trace.re.is_finite() && trace.im.is_finite()) || trace.norm() == 0.0 {
            return s;
        }
        let step = cx(1.0) / trace;
        if step.norm() > 1e-3 * s.norm().max(1e-300) {
            return s0; // not converging to this root: keep QZ's value
        }
        s -= step;
        if step.norm() <= 1e-14 * s.norm() {
            break;
        }
    }
    s
}

/// Scales the last row and the last column of a bordered pencil so that their weight
/// (`|k| + gamma |c| + gamma^2 |m|`) matches an average column of the block.
fn balance_border(m: &mut Mat<c64>, c: &mut Mat<c64>, k: &mut Mat<c64>, gamma: f64) {
    let n = m.nrows();
    let last = n - 1;
    if last == 0 {
        return;
    }
    let w = |m: &Mat<c64>, c: &Mat<c64>, k: &Mat<c64>, i: usize, j: usize| {
        k[(i, j)].norm() + gamma * c[(i, j)].norm() + gamma * gamma * m[(i, j)].norm()
    };
    let mut blk = 0.0;
    for i in 0..last {
        for j in 0..last {
            blk += w(m, c, k, i, j);
        }
    }
    let target = blk / last as f64;
    let col: f64 = (0..last).map(|i| w(m, c, k, i, last)).sum();
    if col > 0.0 && target > 0.0 {
        let f = target / col;
        for i in 0..n {
            m[(i, last)] *= f;
            c[(i, last)] *= f;
            k[(i, last)] *= f;
        }
    }
    let row: f64 = (0..last).map(|j| w(m, c, k, last, j)).sum();
    if row > 0.0 && target > 0.0 {
        let f = target / row;
        for j in 0..n {
            m[(last, j)] *= f;
            c[(last, j)] *= f;
            k[(last, j)] *= f;
        }
    }
}

/// The algebraic multiplicity of the root `s = 0` of `det(s^2 M + s C + K)`: with `T_j`
/// the block lower-triangular Toeplitz matrix of `K, C, M` with `j` block rows,
/// `dim ker T_j` grows by the number of Jordan chains longer than `j - 1` and settles at
/// the multiplicity (Gohberg, Lancaster & Rodman). Ranks are decided on the scaled pencil.
fn origin_multiplicity(m: &Mat<c64>, c: &Mat<c64>, k: &Mat<c64>) -> Result<usize, EigenError> {
    let n = m.nrows();
    if n == 0 {
        return Ok(0);
    }
    let scale = frobenius(k, |z: c64| z.norm())
        + frobenius(c, |z: c64| z.norm())
        + frobenius(m, |z: c64| z.norm());
    let mut previous = 0;
    for j in 1..=2 * n + 1 {
        let t = Mat::<c64>::from_fn(j * n, j * n, |r, col| {
            let (br, bc) = (r / n, col / n);
            if br < bc {
                return cx(0.0);
            }
            let (i, jj) = (r % n, col % n);
            match br - bc {
                0 => k[(i, jj)],
                1 => c[(i, jj)],
                2 => m[(i, jj)],
                _ => cx(0.0),
            }
        });
        let sv = t
            .singular_values()
            .map_err(|e| EigenError::NoConvergence(format!("{e:?}")))?;
        let kernel = sv.iter().filter(|&&x| x <= 1e-11 * scale).count();
        if kernel == previous {
            return Ok(kernel);
        }
        previous = kernel;
    }
    Ok(previous)
}

/// Takes the exact powers of `s` out of the bordered pencil's last row and column, and
/// returns how many zeros that puts at `s = 0`. An output of velocity, acceleration or
/// damper/inertia force has its row in `C` or `M`; an input that acts only through a
/// damper or a lever mass has its column there. QZ would return such a multiple root
/// at the origin only to about `eps^(1/k)`; taken out, it is exact.
fn deflate_origin(
    mut m: Mat<c64>,
    mut c: Mat<c64>,
    mut k: Mat<c64>,
) -> Result<DeflatedPencil, EigenError> {
    let n = m.nrows();
    let last = n - 1;
    let zero = c64::new(0.0, 0.0);
    let in_row = |a: &Mat<c64>| (0..n).any(|j| a[(last, j)] != zero);
    let in_col = |a: &Mat<c64>| (0..last).any(|i| a[(i, last)] != zero);
    let mut at_origin = 0;
    // The row: entries all in one of K, C, M.
    if !in_row(&k) {
        let from_c = in_row(&c);
        for j in 0..n {
            let v = if from_c { c[(last, j)] } else { m[(last, j)] };
            k[(last, j)] = v;
            c[(last, j)] = if from_c { m[(last, j)] } else { zero };
            m[(last, j)] = zero;
        }
        at_origin += if from_c { 1 } else { 2 };
        if !in_row(&k) {
            return Err(EigenError::IdenticallyZero);
        }
    }
    // The column, when the corner (the output's share of the input itself) is zero.
    if k[(last, last)] == zero && c[(last, last)] == zero && m[(last, last)] == zero {
        while !in_col(&k) {
            if !in_col(&c) && !in_col(&m) {
                return Err(EigenError::IdenticallyZero);
            }
            for i in 0..last {
                k[(i, last)] = c[(i, last)];
                c[(i, last)] = m[(i, last)];
                m[(i, last)] = zero;
            }
            at_origin += 1;
        }
    }
    Ok((m, c, k, at_origin))
}

/// Whether `T` really vanishes at `s`: `|T(s)|` must be tiny against `|T|` a relative
/// step `1e-4` away (near the origin, a step of `1e-7 scale`). A root of the bordered pencil where `T` does not vanish is a pole
/// of a part of the network that the input does not excite or the output does not see
/// (a cancelled pole-zero pair); it is not a zero of `T` and is dropped.
fn is_true_zero(model: &Model, output: usize, input: usize, s: c64, scale: f64) -> bool {
    let at = transfer_at(model, output, input, s);
    let step = 1e-4 * s.norm().max(1e-3 * scale);
    let near: f64 = [
        c64::new(step, 0.0),
        c64::new(0.0, step),
        c64::new(-step, 0.0),
        c64::new(0.0, -step),
    ]
    .iter()
    .filter_map(|d| transfer_at(model, output, input, s + d))
    .map(|t| t.norm())
    .fold(0.0, f64::max);
    at.is_some_and(|t| t.norm() <= 1e-2 * near)
}

/// `T(s)` at a complex `s`, by a dense solve; `None` where `Z_ff(s)` is singular.
pub fn transfer_at(model: &Model, output: usize, input: usize, s: c64) -> Option<c64> {
    transfer_with_size(model, output, input, s).map(|(t, _)| t)
}

/// `T(s)` and the size of the terms it sums (`sum |o_i x_i|`), which tells round-off
/// from a real value when they cancel.
fn transfer_with_size(model: &Model, output: usize, input: usize, s: c64) -> Option<(c64, f64)> {
    let (m, c, k) = bordered_pencil(model, output, input).ok()?;
    schur_value(&m, &c, &k, s)
}

/// The Schur complement of a bordered pencil at `s`: `P_pp - row Z_ff^{-1} col`, and the
/// size of the terms it sums.
fn schur_value(m: &Mat<c64>, c: &Mat<c64>, k: &Mat<c64>, s: c64) -> Option<(c64, f64)> {
    let n = m.nrows();
    let nf = n - 1;
    let p = Mat::from_fn(n, n, |i, j| m[(i, j)] * s * s + c[(i, j)] * s + k[(i, j)]);
    if nf == 0 {
        return Some((p[(0, 0)], p[(0, 0)].norm()));
    }
    let zff = Mat::from_fn(nf, nf, |i, j| p[(i, j)]);
    let rhs = Mat::from_fn(nf, 1, |i, _| -p[(i, nf)]);
    let x = zff.partial_piv_lu().solve(&rhs);
    let mut t = p[(nf, nf)];
    let mut size = t.norm();
    for i in 0..nf {
        let term = p[(nf, i)] * x[(i, 0)];
        t += term;
        size += term.norm();
    }
    (t.re.is_finite() && t.im.is_finite()).then_some((t, size))
}

/// Undamped modes of `(Re K_ff, M_ff)`, sorted by frequency.
pub fn modes(model: &Model) -> Result<Vec<Mode>, EigenError> {
    let sys = dense_free(model)?;
    let nf = model.n_free;
    if nf == 0 {
        return Ok(Vec::new());
    }
    let kr = Mat::from_fn(nf, nf, |i, j| sys.k[(i, j)].re);
    let (vq, mq, vn) = split_symmetric(&sys.m, 1e-12)?;
    let nq = vq.ncols();
    if nq == 0 {
        return Ok(Vec::new()); // nothing carries mass: no modes
    }
    // Condense M's null space statically: x = V_q q + V_n r, r = -K_nn^{-1} K_nq q.
    let k_qq = vq.transpose() * &kr * &vq;
    let (k_hat, r_of_q) = if vn.ncols() > 0 {
        let k_nn = vn.transpose() * &kr * &vn;
        let k_nq = vn.transpose() * &kr * &vq;
        let sol = k_nn.partial_piv_lu().solve(&k_nq);
        if (0..sol.nrows()).any(|i| (0..sol.ncols()).any(|j| !sol[(i, j)].is_finite())) {
            return Err(EigenError::FloatingMassless);
        }
        let k_qn = vq.transpose() * &kr * &vn;
        (&k_qq - &k_qn * &sol, -sol)
    } else {
        (k_qq, Mat::<f64>::zeros(0, nq))
    };
    // Symmetric standard form: D^{-1/2} K_hat D^{-1/2} psi = w^2 psi, M_qq = D (diagonal).
    let inv_sqrt: Vec<f64> = mq.iter().map(|d| 1.0 / d.sqrt()).collect();
    let s = Mat::from_fn(nq, nq, |i, j| {
        let v = 0.5 * (k_hat[(i, j)] + k_hat[(j, i)]);
        v * inv_sqrt[i] * inv_sqrt[j]
    });
    let evd = s
        .self_adjoint_eigen(Side::Lower)
        .map_err(|e| EigenError::NoConvergence(format!("{e:?}")))?;
    let w2 = evd.S().column_vector();
    let psi = evd.U();

    let influence = input_influences(model, &sys)?;
    let mut modes = Vec::with_capacity(nq);
    for j in 0..nq {
        let q = Mat::from_fn(nq, 1, |i, _| psi[(i, j)] * inv_sqrt[i]);
        let mut phi = &vq * &q;
        if vn.ncols() > 0 {
            phi = &phi + &vn * (&r_of_q * &q);
        }
        let mut shape: Vec<f64> = (0..nf).map(|i| phi[(i, 0)]).collect();
        // A deterministic sign: the largest component positive.
        let (imax, _) = shape.iter().enumerate().fold((0, 0.0), |best, (i, v)| {
            if v.abs() > best.1 { (i, v.abs()) } else { best }
        });
        if shape[imax] < 0.0 {
            shape.iter_mut().for_each(|v| *v = -*v);
        }
        let peak = shape[imax].abs();
        let modal_mass = if peak > 0.0 { 1.0 / (peak * peak) } else { 0.0 };
        let participation = influence
            .iter()
            .map(|g| shape.iter().zip(g).map(|(a, b)| a * b).sum())
            .collect();
        let mut energies = inertial_energies(model, |c| cx(shape[c]));
        let total: f64 = energies.iter().map(|(_, e)| e).sum();
        if total > 0.0 {
            energies.iter_mut().for_each(|(_, e)| *e /= total);
        }
        modes.push(Mode {
            frequency_hz: w2[j].max(0.0).sqrt() / TAU,
            shape,
            modal_mass,
            participation,
            kinetic_energy_fraction: energies,
        });
    }
    modes.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
    Ok(modes)
}

/// Per input, the vector `g` with participation `phi^T g`: `M_ff r + M_fp e` for a base
/// input (`r = -K_ff^{-1} K_fp e`, the static response), `F` for a force.
fn input_influences(model: &Model, sys: &DenseSystem) -> Result<Vec<Vec<f64>>, EigenError> {
    let nf = model.n_free;
    // A tiny shift keeps the static solve finite where a part of the network floats
    // (its static response to the input is then ~0, as it should be for participation).
    let shift = 1e-12
        * frobenius(&Mat::from_fn(nf, nf, |i, j| sys.k[(i, j)].re), f64::abs)
            .max(f64::MIN_POSITIVE);
    let kr = Mat::from_fn(nf, nf, |i, j| {
        sys.k[(i, j)].re + if i == j { shift } else { 0.0 }
    });
    let lu = kr.partial_piv_lu();
    let mats = &model.matrices;
    let mut out = Vec::new();
    for input in &model.inputs {
        let g = match &input.kind {
            InputKind::Force { form } => {
                let mut g = vec![0.0; nf];
                for &(i, v) in &form.terms {
                    g[i] += v;
                }
                g
            }
            InputKind::Displacement { coord } => {
                let mut k_fp = Mat::<f64>::zeros(nf, 1);
                let mut m_fp = vec![0.0; nf];
                for t in mats.stiffness.triplet_iter() {
                    if t.col == *coord && t.row < nf {
                        k_fp[(t.row, 0)] += t.val.re;
                    }
                }
                for t in mats.mass.triplet_iter() {
                    if t.col == *coord && t.row < nf {
                        m_fp[t.row] += *t.val;
                    }
                }
                let r = lu.solve(&(-&k_fp));
                (0..nf)
                    .map(|i| {
                        let mr: f64 = (0..nf).map(|j| sys.m[(i, j)] * r[(j, 0)]).sum();
                        let v = mr + m_fp[i];
                        if v.is_finite() { v } else { f64::NAN }
                    })
                    .collect()
            }
        };
        out.push(g);
    }
    Ok(out)
}

/// `(output index, input index)` of a channel by names; `input` may be omitted when the
/// model has one input.
pub fn channel(
    model: &Model,
    output: &str,
    input: Option<&str>,
) -> Result<(usize, usize), EigenError> {
    let o = model
        .outputs
        .iter()
        .position(|x| x.name == output)
        .ok_or_else(|| EigenError::UnknownChannel(format!("unknown output `{output}`")))?;
    let i = match input {
        Some(name) => model
            .inputs
            .iter()
            .position(|x| x.name == name)
            .ok_or_else(|| EigenError::UnknownChannel(format!("unknown input `{name}`")))?,
        None if model.inputs.len() == 1 => 0,
        None => {
            return Err(EigenError::UnknownChannel(
                "the model has several inputs: name one with --input".into(),
            ));
        }
    };
    Ok((o, i))
}

/// The shape of a pole's mode, by one step of inverse iteration on `Z(l)`: a vector over
/// the free coordinates, scaled to unit largest component.
pub fn pole_shape(model: &Model, pole: &Pole) -> Result<Vec<c64>, EigenError> {
    let sys = dense_free(model)?;
    let nf = model.n_free;
    let s = pole.lambda * c64::new(1.0 + 1e-9, 1e-9) + c64::new(1e-9, 1e-9);
    let z = Mat::from_fn(nf, nf, |i, j| {
        cx(sys.m[(i, j)]) * s * s + cx(sys.c[(i, j)]) * s + sys.k[(i, j)]
    });
    let lu = z.partial_piv_lu();
    let mut x = Mat::from_fn(nf, 1, |i, _| c64::new(1.0 + 0.1 * i as f64, 0.0));
    for _ in 0..2 {
        x = lu.solve(&x);
        let peak = (0..nf).map(|i| x[(i, 0)].norm()).fold(0.0, f64::max);
        if !(peak.is_finite() && peak > 0.0) {
            break;
        }
        x = Mat::from_fn(nf, 1, |i, _| x[(i, 0)] / cx(peak));
    }
    Ok((0..nf).map(|i| x[(i, 0)]).collect())
}

/// The inertial element (mass, lever, inerter) that carries most kinetic energy in a
/// shape over the free coordinates; `None` if no inertial element moves.
pub fn dominant_mass(model: &Model, shape: &[c64]) -> Option<usize> {
    inertial_energies(model, |c| shape[c])
        .into_iter()
        .filter(|(_, e)| *e > 0.0)
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, _)| i)
}

/// `|b| |d . x|^2` of every inertial element (mass, lever, inerter) for a shape `x` over
/// the free coordinates (prescribed ones held at zero): its share of kinetic energy,
/// unnormalised.
fn inertial_energies(model: &Model, shape: impl Fn(usize) -> c64) -> Vec<(usize, f64)> {
    let nf = model.n_free;
    model
        .elements
        .iter()
        .enumerate()
        .filter(|(_, e)| e.kind.is_inertial())
        .map(|(i, e)| {
            let d = e
                .form
                .terms
                .iter()
                .filter(|(c, _)| *c < nf)
                .fold(cx(0.0), |acc, &(c, v)| acc + shape(c) * v);
            (i, e.coefficient.abs() * d.norm_sqr())
        })
        .collect()
}
