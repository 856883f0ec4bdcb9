//! Poles, zeros and modes.
//!
//! Every analysis starts from the same reduction of the free pencil
//! `P(s) = s^2 M_ff + s C_ff + K_ff` (see [`crate::pencil`]): an exact power-of-two
//! scaling, the massless directions found from the element forms (not from the
//! eigenvalues of `M`), static condensation of the directions with neither mass nor
//! damper, and a standard eigenproblem whose size is the degree of `det P`.
//!
//! - Poles: the eigenvalues of that standard matrix; the root at the origin (a floating
//!   network) counted exactly by deflating null spaces. Of each conjugate pair the root
//!   with `Im >= 0` is reported; with hysteretic loss the roots are not paired, and a
//!   root below the real axis is kept only when it is physical (see [`poles`]).
//! - Zeros of a channel: the invariant zeros of the channel's state-space realisation on
//!   the same reduced system, the relative degree deflated one Householder step at a time
//!   (no linearisation with infinite eigenvalues, no rank test on a huge pencil). A root
//!   of the numerator where `T` does not vanish is a pole that cancels (a mode the input
//!   does not excite or the output does not see); it is reported apart, not as a zero.
//! - Modes: undamped natural frequencies and shapes of `(Re K_ff, M_ff)`, the massless
//!   directions condensed statically (exact for the undamped problem), by the symmetric
//!   eigen-solver on the Cholesky-normalised stiffness.

use crate::pencil::{self, Reduced, SparsePencil, cx};
use faer::linalg::solvers::Solve;
use faer::{Mat, Side, c64};
use qcar_model::{InputKind, Model};
use std::f64::consts::TAU;

/// Dense eigen-analysis is refused above this many free coordinates (the lowest roots
/// and modes of larger models come from the sparse iterations).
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
    /// `det(s^2 M + s C + K)` vanishes for every `s`: these free coordinates (indices into
    /// `Model::coords`, the most involved first) can move with no mass, damper or spring
    /// resisting.
    SingularPencil {
        coords: Vec<usize>,
    },
    /// The mass matrix (or the damping of the massless directions) is not positive
    /// definite where the network has inertia: a negative mass or inertance.
    NotPassive,
    UnknownChannel(String),
    /// The input has delayed followers (`input road_r = delay(road, T)`): the channel's
    /// transfer function has `e^(-s T)` terms, and its zeros are not a polynomial's roots.
    Delayed {
        input: String,
        followers: Vec<String>,
    },
    /// The output does not respond to the input at all.
    IdenticallyZero,
}

impl std::fmt::Display for EigenError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EigenError::TooLarge { n_free } => write!(
                f,
                "{n_free} free coordinates is too many for a dense eigen-analysis (limit {DENSE_EIGEN_LIMIT}); use --lowest K for the lowest roots"
            ),
            EigenError::NoConvergence(m) => write!(f, "the eigen-solver did not converge: {m}"),
            EigenError::Delayed { input, followers } => write!(
                f,
                "input `{input}` is followed with a delay by {}: its responses have terms e^(-sT), so their zeros are not the roots of a polynomial and are not computed (the frequency response, peaks and notches honour the delay)",
                qcar_syntax::name_list(followers.iter().map(|f| format!("`{f}`")))
            ),
            EigenError::FloatingMassless => write!(
                f,
                "a massless coordinate is held by no spring, so it cannot be condensed"
            ),
            EigenError::SingularPencil { coords } => write!(
                f,
                "the network is singular: {} coordinate(s) can move with nothing resisting (no mass, damper or spring), so every s is a root",
                coords.len().max(1)
            ),
            EigenError::NotPassive => f.write_str(
                "the mass matrix is not positive definite on the coordinates that carry inertia (a negative mass or inertance?)",
            ),
            EigenError::UnknownChannel(m) => f.write_str(m),
            EigenError::IdenticallyZero => {
                f.write_str("the output does not respond to this input: every s is a zero")
            }
        }
    }
}

impl std::error::Error for EigenError {}

/// Poles with what the computation has to say about them.
#[derive(Debug, Clone, Default)]
pub struct PoleReport {
    pub poles: Vec<Pole>,
    /// Warnings for the user: a passivity check that failed, roots that could not be
    /// classified.
    pub notes: Vec<String>,
}

/// Zeros of one channel with the roots of the numerator that cancel a pole.
#[derive(Debug, Clone, Default)]
pub struct ZeroReport {
    pub zeros: Vec<Zero>,
    /// Roots of the numerator that coincide with a pole to round-off
    /// (`|z - p| <= CANCEL_TOL |p|`): a mode the input does not excite or the output does
    /// not see cancels there; neither is a zero or a pole of `T`.
    pub cancelled: Vec<NearPair>,
    /// Zeros within `NEAR_POLE |p|` of a pole `p` (but not cancelled): a nearly cancelled
    /// pair, whose zero is as sensitive as the separation is small.
    pub near_pole: Vec<NearPair>,
}

/// A zero close to a pole.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NearPair {
    pub zero: c64,
    pub pole: c64,
    /// `|zero - pole| / |pole|`.
    pub separation: f64,
}

/// Below this relative distance a root of the numerator and a root of `det P` are one
/// cancelled pair (eigenvalues are computed to about `1e-14` relative when well
/// conditioned; a genuine pair this close cannot be told from a cancelled one).
pub const CANCEL_TOL: f64 = 1e-11;
/// A zero this close (relative) to a pole is flagged as a nearly cancelled pair.
pub const NEAR_POLE: f64 = 1e-4;

/// Whether the model's pencil is regular (`det P(s)` not identically zero): a
/// [`EigenError::SingularPencil`] names the coordinates that move with nothing resisting.
/// Costs the scaling and the split, not an eigen-solution; any size.
pub fn check_regular(model: &Model) -> Result<(), EigenError> {
    if model.n_free > DENSE_EIGEN_LIMIT {
        return Ok(());
    }
    Reduced::new(model).map(|_| ())
}

fn check_size(model: &Model) -> Result<(), EigenError> {
    if model.n_free > DENSE_EIGEN_LIMIT {
        return Err(EigenError::TooLarge {
            n_free: model.n_free,
        });
    }
    Ok(())
}

fn max_loss(model: &Model) -> f64 {
    model
        .elements
        .iter()
        .map(|e| e.loss.abs())
        .fold(0.0, f64::max)
}

/// All coefficients and loss factors non-negative: every root has `Re s <= 0`.
pub fn is_passive(model: &Model) -> bool {
    model
        .elements
        .iter()
        .all(|e| e.coefficient >= 0.0 && e.loss >= 0.0)
}

/// Roots by magnitude, then imaginary and real part; a part below `1e-12 |l|` (round-off
/// of an eigen-solver) is set to zero.
fn sort_roots(roots: Vec<c64>) -> Vec<c64> {
    let mut roots: Vec<c64> = roots
        .into_iter()
        .map(|l| {
            let n = l.norm();
            let im = if l.im.abs() <= 1e-12 * n { 0.0 } else { l.im };
            let re = if l.re.abs() <= 1e-12 * n { 0.0 } else { l.re };
            c64::new(re, im)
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

/// Every finite root of `det P(s)` (rad/s, both halves of the plane) and how many are at
/// the origin (included in the list as exact zeros).
fn all_roots(model: &Model, red: &Reduced) -> Result<Vec<c64>, EigenError> {
    let (mus, at_origin) = pencil::eigenvalues_with_origin(&red.a, !red.sc.lossy)?;
    let g = red.sc.gamma;
    let mut roots: Vec<c64> = mus.into_iter().map(|m| m * g).collect();
    // Refined on the sparse pencil itself (the eigen-solver's backward error is relative
    // to the whole reduced matrix; the refinement's to the root's own neighbourhood).
    if let Some(sp) = SparsePencil::new(model, &red.sc.d)
        && refinable(model, &sp)
    {
        let real = !red.sc.lossy;
        let original = roots.clone();
        for l in roots.iter_mut() {
            if l.norm() == 0.0 || (real && l.im < 0.0) {
                continue;
            }
            let r = sp.refine_root(*l);
            // A real root of a real pencil stays real.
            *l = if real && l.im == 0.0 {
                c64::new(r.re, 0.0)
            } else {
                r
            };
        }
        if real {
            // Keep exact conjugate pairs: a lower root mirrors its refined partner.
            for i in 0..roots.len() {
                if original[i].im < 0.0 {
                    let partner =
                        (0..roots.len())
                            .filter(|&j| original[j].im > 0.0)
                            .min_by(|&a, &b| {
                                (original[a] - original[i].conj())
                                    .norm()
                                    .total_cmp(&(original[b] - original[i].conj()).norm())
                            });
                    if let Some(j) = partner {
                        roots[i] = roots[j].conj();
                    }
                }
            }
        }
    }
    roots.extend(std::iter::repeat_n(cx(0.0), at_origin));
    Ok(roots)
}

/// The poles of the model, sorted by natural frequency.
///
/// Of each conjugate pair, the root with `Im >= 0`; real roots, all. With hysteretic
/// loss (`k (1 + i loss)`, the response to `e^{+i w t}`) the roots are not paired: a
/// root with `Im >= 0` is physical; one below the real axis is physical when it is the
/// decaying first-order kind that the loss pushed there, decided on its own mode `x`:
/// the single-degree-of-freedom quadratic `m s^2 + c s + k` with `m = x^H M x`,
/// `c = x^H C x`, `k = x^H Re(K) x` (of which `s` is a root exactly) is overdamped,
/// `c^2 >= 4 m k`. A root far below the axis (`|Im s| > 4 max_loss |s|`) is the
/// negative-frequency partner of an oscillatory one and is dropped without that test.
pub fn poles(model: &Model) -> Result<Vec<Pole>, EigenError> {
    pole_report(model).map(|r| r.poles)
}

/// [`poles`] with notes.
pub fn pole_report(model: &Model) -> Result<PoleReport, EigenError> {
    check_size(model)?;
    if model.n_free == 0 {
        return Ok(PoleReport::default());
    }
    let red = Reduced::new(model)?;
    let roots = all_roots(model, &red)?;
    Ok(poles_from_roots(model, &red, roots))
}

fn poles_from_roots(model: &Model, red: &Reduced, roots: Vec<c64>) -> PoleReport {
    let mut notes = Vec::new();
    let kept = physical_half(model, red, roots, &mut notes);
    let passive = is_passive(model);
    let mut out = Vec::with_capacity(kept.len());
    let mut unstable = Vec::new();
    for l in kept {
        let mut l = l;
        if passive && l.re > 0.0 {
            // Round-off can put an undamped root of a passive network a hair to the
            // right of the axis; beyond that margin it is reported, not hidden.
            if l.re <= PASSIVITY_TOL * l.norm() {
                l.re = 0.0;
            } else {
                unstable.push(l);
            }
        }
        out.push(Pole { lambda: l });
    }
    if !unstable.is_empty() {
        notes.push(format!(
            "the network is passive, so no root can have Re s > 0, but {} computed root(s) do (the first at {:.6} Hz with Re/|s| = {:.2e}): the eigen-solution is not trustworthy for this model",
            unstable.len(),
            unstable[0].norm() / TAU,
            unstable[0].re / unstable[0].norm()
        ));
    }
    PoleReport { poles: out, notes }
}

/// Roots are refined on the sparse pencil for models up to this many free coordinates,
/// and for sparse ones (a chain, a tree: at most 12 stored entries per coordinate) up to
/// the dense limit.
pub const REFINE_LIMIT: usize = 200;

fn refinable(model: &Model, sp: &SparsePencil) -> bool {
    model.n_free <= REFINE_LIMIT || sp.nnz() <= 12 * model.n_free
}

/// How far right of the imaginary axis (relative to `|s|`) a root of a passive network
/// may fall by round-off before it is reported as a failed passivity check.
pub const PASSIVITY_TOL: f64 = 1e-8;

/// The physical half of a list of roots (see [`poles`]), sorted.
fn physical_half(
    model: &Model,
    red: &Reduced,
    roots: Vec<c64>,
    notes: &mut Vec<String>,
) -> Vec<c64> {
    if !red.sc.lossy {
        return sort_roots(roots.into_iter().filter(|l| l.im >= 0.0).collect());
    }
    let band = (4.0 * max_loss(model)).min(1.0);
    let mut sparse: Option<Option<SparsePencil>> = None;
    let mut kept = Vec::new();
    let mut unclassified = 0;
    for l in roots {
        if l.im >= 0.0 {
            kept.push(l);
            continue;
        }
        if -l.im > band * l.norm() {
            continue;
        }
        let sp = sparse.get_or_insert_with(|| SparsePencil::new(model, &red.sc.d));
        let verdict = sp.as_ref().and_then(|sp| sp.null_vector(l)).map(|x| {
            let (m, c, k) = sp.as_ref().expect("built").rayleigh(&x);
            c * c >= 4.0 * m * k
        });
        match verdict {
            Some(true) => kept.push(l),
            Some(false) => {}
            None => {
                unclassified += 1;
                kept.push(l);
            }
        }
    }
    if unclassified > 0 {
        notes.push(format!(
            "{unclassified} root(s) below the real axis could not be classified and are listed"
        ));
    }
    sort_roots(kept)
}

/// The zeros of the response of `output` to `input` (indices into the model's lists),
/// sorted by frequency.
pub fn zeros(model: &Model, output: usize, input: usize) -> Result<Vec<Zero>, EigenError> {
    zero_report(model, output, input).map(|r| r.zeros)
}

/// [`zeros`] with the pole-zero pairs that cancel.
pub fn zero_report(model: &Model, output: usize, input: usize) -> Result<ZeroReport, EigenError> {
    EigenSystem::new(model)?.zero_report(output, input)
}

/// Refuses a channel whose input has delayed followers: its transfer function is not
/// rational.
fn undelayed(model: &Model, input: usize) -> Result<(), EigenError> {
    let followers: Vec<String> = model.delays_of(input).map(|d| d.name.clone()).collect();
    if followers.is_empty() {
        return Ok(());
    }
    Err(EigenError::Delayed {
        input: model.inputs[input].name.clone(),
        followers,
    })
}

/// One model's reduced pencil and (once computed) all the roots of `det P`, shared by
/// its poles and the zeros of every channel: `analyze` and the studies pay for one
/// reduction and one eigen-solution per model, not one per channel.
#[derive(Debug)]
pub struct EigenSystem<'m> {
    model: &'m Model,
    red: Reduced,
    roots: Option<Vec<c64>>,
}

impl<'m> EigenSystem<'m> {
    pub fn new(model: &'m Model) -> Result<Self, EigenError> {
        check_size(model)?;
        Ok(EigenSystem {
            model,
            red: Reduced::new(model)?,
            roots: None,
        })
    }

    fn roots(&mut self) -> Result<Vec<c64>, EigenError> {
        if self.roots.is_none() {
            self.roots = Some(all_roots(self.model, &self.red)?);
        }
        Ok(self.roots.clone().unwrap_or_default())
    }

    /// [`pole_report`].
    pub fn pole_report(&mut self) -> Result<PoleReport, EigenError> {
        let roots = self.roots()?;
        Ok(poles_from_roots(self.model, &self.red, roots))
    }

    /// [`zero_report`].
    pub fn zero_report(&mut self, output: usize, input: usize) -> Result<ZeroReport, EigenError> {
        undelayed(self.model, input)?;
        let mut cache = self.roots.clone();
        let r = zero_report_in(self.model, &self.red, output, input, &mut cache);
        if self.roots.is_none() {
            self.roots = cache;
        }
        r
    }
}

fn zero_report_in(
    model: &Model,
    red: &Reduced,
    output: usize,
    input: usize,
    roots_cache: &mut Option<Vec<c64>>,
) -> Result<ZeroReport, EigenError> {
    let real_out = {
        let (_, _, factor) = crate::frf::output_row(model, &model.outputs[output]);
        factor.im == 0.0
    };
    let real = !red.sc.lossy && real_out;
    let r = red.realise(model, output, input);
    let Some((mus, z_origin)) = pencil::siso_zeros(&red.a, &r.b, &r.c, r.d, real)? else {
        return Err(EigenError::IdenticallyZero);
    };
    let p_origin = if z_origin + r.power as usize > 0 {
        if real {
            let ar = Mat::from_fn(red.a.nrows(), red.a.ncols(), |i, j| red.a[(i, j)].re);
            pencil::deflate_origin_real(&ar)?.1
        } else {
            pencil::deflate_origin(&red.a)?.1
        }
    } else {
        0
    };
    let at_origin = (z_origin + r.power as usize).saturating_sub(p_origin);
    let g = red.sc.gamma;
    let candidates: Vec<c64> = mus
        .into_iter()
        .map(|m| m * g)
        .filter(|s| s.norm() > 0.0)
        .collect();
    // Each candidate is refined by Newton's method on T itself (the zero-dynamics matrix
    // can be much worse conditioned than the zero). Whether Newton settles where T
    // vanishes tells a zero of T from a cancelled pair: at a pole that cancels, T does
    // not vanish. The poles it is compared with: on a refinable model, the one the
    // Rayleigh iteration finds next to each candidate (if any, within 1e-4); otherwise
    // every root of det P.
    let transfer =
        Transfer::new(model, output, input, &red.sc.d).filter(|t| refinable(model, &t.pencil));
    let mut pool: Vec<c64> = match &transfer {
        Some(t) => candidates
            .iter()
            .filter_map(|&z| t.pencil.nearby_root(z))
            .collect(),
        None if candidates.is_empty() => Vec::new(),
        None => {
            if roots_cache.is_none() {
                *roots_cache = Some(all_roots(model, red)?);
            }
            roots_cache.clone().unwrap_or_default()
        }
    };
    pool.retain(|p| p.norm() > 0.0);
    let distance = |s: c64| {
        pool.iter()
            .map(|p| (s - p).norm() / p.norm())
            .fold(f64::INFINITY, f64::min)
    };
    let candidates: Vec<(c64, Option<bool>)> = candidates
        .into_iter()
        .map(|z| match &transfer {
            Some(t) => match t.refine_zero(z, distance(z)) {
                Some(r) => (
                    if real && z.im == 0.0 {
                        c64::new(r.re, 0.0)
                    } else {
                        r
                    },
                    Some(true),
                ),
                None => (z, Some(false)),
            },
            None => (z, None),
        })
        .collect();
    let mut found = Vec::new();
    let mut cancelled = Vec::new();
    let mut near = Vec::new();
    for (s, settled) in candidates {
        let nearest = pool
            .iter()
            .enumerate()
            .map(|(j, p)| (j, (s - p).norm() / p.norm()))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        // Cancelled: Newton on T did not settle next to a pole, or (without that test, on
        // large models) the root is a pole to round-off.
        let cancels = |d: f64| match settled {
            Some(true) => d <= 1e-15,
            Some(false) => d <= NEAR_POLE,
            None => d <= CANCEL_TOL,
        };
        match nearest {
            Some((j, d)) if cancels(d) => {
                cancelled.push(NearPair {
                    zero: s,
                    pole: pool.swap_remove(j),
                    separation: d,
                });
            }
            Some((j, d)) if d <= NEAR_POLE => {
                near.push(NearPair {
                    zero: s,
                    pole: pool[j],
                    separation: d,
                });
                found.push(s);
            }
            _ => found.push(s),
        }
    }
    let mut kept = physical_half_zeros(model, red, found);
    kept.extend(std::iter::repeat_n(cx(0.0), at_origin));
    let upper: Vec<c64> =
        physical_half_zeros(model, red, cancelled.iter().map(|c| c.zero).collect());
    let mut cancelled: Vec<NearPair> = cancelled
        .into_iter()
        .filter(|c| upper.contains(&c.zero))
        .collect();
    cancelled.sort_by(|a, b| a.zero.norm().total_cmp(&b.zero.norm()));
    let kept_set = sort_roots(kept);
    let near_pole = near
        .into_iter()
        .filter(|n| {
            kept_set
                .iter()
                .any(|z| (*z - n.zero).norm() <= 1e-12 * n.zero.norm())
        })
        .collect();
    Ok(ZeroReport {
        zeros: kept_set.into_iter().map(|s| Zero { s }).collect(),
        cancelled,
        near_pole,
    })
}

/// Zeros have no mode of their own to classify: of a lossy channel, a zero below the
/// real axis is kept when it lies within `max_loss |s|` of it (a first-order zero that
/// the loss moved), as the loss moves a real zero by at most that much.
fn physical_half_zeros(model: &Model, red: &Reduced, roots: Vec<c64>) -> Vec<c64> {
    if !red.sc.lossy {
        return roots.into_iter().filter(|l| l.im >= 0.0).collect();
    }
    let tol = max_loss(model);
    roots
        .into_iter()
        .filter(|l| l.im >= -tol * l.norm())
        .collect()
}

/// `T(s)` of one channel at complex `s`, on the sparse pencil (scaled coordinates).
struct Transfer<'m> {
    model: &'m Model,
    pencil: SparsePencil,
    d: Vec<f64>,
    output: usize,
    input: usize,
}

impl<'m> Transfer<'m> {
    fn new(model: &'m Model, output: usize, input: usize, d: &[f64]) -> Option<Self> {
        Some(Transfer {
            model,
            pencil: SparsePencil::new(model, d)?,
            d: d.to_vec(),
            output,
            input,
        })
    }

    fn value(&self, s: c64) -> Option<c64> {
        let (g, _) = self.numerator_part(s, false)?;
        let (_, power, factor) =
            crate::frf::output_row(self.model, &self.model.outputs[self.output]);
        let mut sp = cx(1.0);
        for _ in 0..power {
            sp *= s;
        }
        let t = g * factor * sp;
        (t.re.is_finite() && t.im.is_finite()).then_some(t)
    }

    /// `g(s) = o . x(s) + o_p` (the output without its factor and power of `s`, whose
    /// zeros away from the origin are `T`'s) and, if asked, `g'(s)`, from one factorisation:
    /// `x = P^-1 r`, `x' = P^-1 (r' - P' x)`.
    fn numerator_part(&self, s: c64, derivative: bool) -> Option<(c64, c64)> {
        let model = self.model;
        let n = model.n_free;
        let d = &self.d;
        let mats = &model.matrices;
        let mut rhs = Mat::<c64>::zeros(n, 1);
        let mut drhs = Mat::<c64>::zeros(n, 1);
        let inp = &model.inputs[self.input];
        let input_coord = match &inp.kind {
            InputKind::Displacement { coord } => {
                for t in mats.mass.triplet_iter() {
                    if t.col == *coord && t.row < n {
                        rhs[(t.row, 0)] -= s * s * (*t.val * d[t.row]);
                        drhs[(t.row, 0)] -= s * (2.0 * *t.val * d[t.row]);
                    }
                }
                for t in mats.damping.triplet_iter() {
                    if t.col == *coord && t.row < n {
                        rhs[(t.row, 0)] -= s * (*t.val * d[t.row]);
                        drhs[(t.row, 0)] -= cx(*t.val * d[t.row]);
                    }
                }
                for t in mats.stiffness.triplet_iter() {
                    if t.col == *coord && t.row < n {
                        rhs[(t.row, 0)] -= *t.val * d[t.row];
                    }
                }
                Some(*coord)
            }
            InputKind::Force { form } => {
                for &(i, v) in &form.terms {
                    if i < n {
                        rhs[(i, 0)] += cx(v * d[i]);
                    }
                }
                None
            }
        };
        let lu = self.pencil.factor(s)?;
        let y = lu.solve(&rhs);
        let (row, _, _) = crate::frf::output_row(model, &model.outputs[self.output]);
        let dot = |y: &Mat<c64>, with_input: bool| {
            let mut t = cx(0.0);
            for &(i, v) in &row.terms {
                if i < n {
                    t += y[(i, 0)] * (v * d[i]);
                } else if with_input && Some(i) == input_coord {
                    t += cx(v);
                }
            }
            t
        };
        let g = dot(&y, true);
        let dg = if derivative {
            let py = self.pencil.apply_derivative(s, &y);
            let dy = lu.solve(&(&drhs - &py));
            dot(&dy, false)
        } else {
            cx(0.0)
        };
        (g.re.is_finite() && g.im.is_finite() && dg.re.is_finite() && dg.im.is_finite())
            .then_some((g, dg))
    }

    /// A zero of `T` refined from `z0` by Newton's method on `g` (exact derivative);
    /// `None` when the steps do not settle: a root of the numerator where `T` does not
    /// vanish (a cancelled pole-zero pair) does not attract it.
    fn refine_zero(&self, z0: c64, delta: f64) -> Option<c64> {
        // Next to a pole at relative distance `delta`, T is evaluated with a relative error
        // of about 1e-16 / delta: the tolerances follow.
        let tol = (1e-9f64).max(1e-15 / delta.max(1e-300)).min(1e-6);
        let mut z = z0;
        let mut best: Option<(f64, c64)> = None;
        for k in 0..8 {
            let (g, dg) = self.numerator_part(z, true)?;
            if g.norm() == 0.0 {
                return Some(z);
            }
            if dg.norm() == 0.0 {
                break;
            }
            let step = g / dg;
            let size = step.norm();
            if !size.is_finite() || (k == 0 && size > 1e-3 * z0.norm().max(1e-300)) {
                return None; // T does not vanish near z0
            }
            if best.is_some_and(|(b, _)| size > 1e3 * b) {
                break; // round-off took over
            }
            z -= step;
            if best.is_none_or(|(b, _)| size < b) {
                best = Some((size, z));
            }
            if size <= 1e-15 * z.norm() {
                break;
            }
        }
        // Settled: a step fell below 1e-9 |z| (the attainable accuracy of a zero is
        // limited by cancellation in T; a cancelled pair never gets that far), and T
        // really vanishes there: |g| small against |g| a relative 1e-4 away (where T is
        // round-off all around, Newton's steps are small but mean nothing).
        let (size, z) = best?;
        if size > tol * z.norm() {
            return None;
        }
        let at = self.numerator_part(z, false)?.0.norm();
        let h = (1e-4f64).min(0.1 * delta) * z.norm();
        let near = [
            c64::new(h, 0.0),
            c64::new(0.0, h),
            c64::new(-h, 0.0),
            c64::new(0.0, -h),
        ]
        .iter()
        .filter_map(|d| self.numerator_part(z + d, false))
        .map(|(g, _)| g.norm())
        .fold(0.0, f64::max);
        // A genuine zero dips by orders of magnitude (1e-10 typically, 1e-2 beside a pole
        // 1e-8 away); at a cancelled pair T is about as large as all around.
        (at <= 0.1 * near).then_some(z)
    }
}

/// `T(s)` at a complex `s`; `None` where `Z_ff(s)` is singular.
pub fn transfer_at(model: &Model, output: usize, input: usize, s: c64) -> Option<c64> {
    let d = pencil::coordinate_scale(model).ok()?;
    Transfer::new(model, output, input, &d)?.value(s)
}

/// The free-free blocks of M and K (real part) as dense matrices, for the modes' shapes.
struct DenseSystem {
    m: Mat<f64>,
    k: Mat<c64>,
}

fn dense_free(model: &Model) -> DenseSystem {
    let nf = model.n_free;
    let mut m = Mat::<f64>::zeros(nf, nf);
    let mut k = Mat::<c64>::zeros(nf, nf);
    let mats = &model.matrices;
    for t in mats.mass.triplet_iter() {
        if t.row < nf && t.col < nf {
            m[(t.row, t.col)] += *t.val;
        }
    }
    for t in mats.stiffness.triplet_iter() {
        if t.row < nf && t.col < nf {
            k[(t.row, t.col)] += *t.val;
        }
    }
    DenseSystem { m, k }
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

/// Undamped modes of `(Re K_ff, M_ff)`, sorted by frequency.
pub fn modes(model: &Model) -> Result<Vec<Mode>, EigenError> {
    check_size(model)?;
    let nf = model.n_free;
    if nf == 0 {
        return Ok(Vec::new());
    }
    let sc = pencil::scaled(model)?;
    let split = pencil::split(model, &sc)?;
    let nq = split.q.ncols();
    if nq == 0 {
        return Ok(Vec::new()); // nothing carries mass: no modes
    }
    let kr = Mat::from_fn(nf, nf, |i, j| cx(sc.k[(i, j)].re));
    let null = pencil::Basis::concat(nf, &[&split.d, &split.s]);
    let k_qq = pencil::project(&split.q, &kr, &split.q);
    // Condense M's null space statically: y = V_q w + V_n r, r = -K_nn^{-1} K_nq w.
    let (k_hat, r_of_q) = if null.ncols() > 0 {
        let k_nn = pencil::project(&null, &kr, &null);
        let k_nq = pencil::project(&null, &kr, &split.q);
        let sol = k_nn.partial_piv_lu().solve(&k_nq);
        if (0..sol.nrows()).any(|i| (0..sol.ncols()).any(|j| !sol[(i, j)].re.is_finite())) {
            return Err(EigenError::FloatingMassless);
        }
        let k_qn = pencil::project(&split.q, &kr, &null);
        (&k_qq - &k_qn * &sol, -sol)
    } else {
        (k_qq, Mat::<c64>::zeros(0, nq))
    };
    let m_qq = pencil::project(&split.q, &sc.m, &split.q);
    let mr = Mat::from_fn(nq, nq, |i, j| 0.5 * (m_qq[(i, j)].re + m_qq[(j, i)].re));
    let l = mr
        .llt(Side::Lower)
        .map_err(|_| EigenError::NotPassive)?
        .L()
        .to_owned();
    let khr = Mat::from_fn(nq, nq, |i, j| 0.5 * (k_hat[(i, j)].re + k_hat[(j, i)].re));
    // S = L^-1 K_hat L^-T (symmetric).
    let mut t = khr.clone();
    faer::linalg::triangular_solve::solve_lower_triangular_in_place(
        l.as_ref(),
        t.as_mut(),
        faer::Par::Seq,
    );
    let mut st = t.transpose().to_owned();
    faer::linalg::triangular_solve::solve_lower_triangular_in_place(
        l.as_ref(),
        st.as_mut(),
        faer::Par::Seq,
    );
    let s = Mat::from_fn(nq, nq, |i, j| 0.5 * (st[(i, j)] + st[(j, i)]));
    let evd = s
        .self_adjoint_eigen(Side::Lower)
        .map_err(|e| EigenError::NoConvergence(format!("{e:?}")))?;
    let w2 = evd.S().column_vector();
    let psi = evd.U();
    let w2max = (0..nq).map(|j| w2[j].abs()).fold(0.0, f64::max);
    let g2 = sc.gamma * sc.gamma;

    let sys = dense_free(model);
    let influence = input_influences(model, &sys)?;
    let mut modes = Vec::with_capacity(nq);
    // Every shape at once: W = L^-T Psi, Y = V_q W + V_n R W (a few matrix products; one
    // product per mode costs more in thread hand-offs than in arithmetic).
    let mut w_all = psi.to_owned();
    faer::linalg::triangular_solve::solve_upper_triangular_in_place(
        l.transpose(),
        w_all.as_mut(),
        faer::Par::Seq,
    );
    let wc_all = Mat::from_fn(nq, nq, |i, j| cx(w_all[(i, j)]));
    let mut y_all = &split.q.mat * &wc_all;
    if null.ncols() > 0 {
        y_all = &y_all + &null.mat * (&r_of_q * &wc_all);
    }
    for j in 0..nq {
        let y = Mat::from_fn(nf, 1, |i, _| y_all[(i, j)]);
        let mut shape: Vec<f64> = (0..nf).map(|i| y[(i, 0)].re * sc.d[i]).collect();
        // Unit modal mass in the model's units.
        let mut mm = 0.0;
        for t in model.matrices.mass.triplet_iter() {
            if t.row < nf && t.col < nf {
                mm += shape[t.row] * *t.val * shape[t.col];
            }
        }
        if mm > 0.0 {
            let f = 1.0 / mm.sqrt();
            shape.iter_mut().for_each(|v| *v *= f);
        }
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
        let lam = if w2[j].abs() <= 1e-13 * w2max {
            0.0
        } else {
            w2[j].max(0.0)
        };
        modes.push(Mode {
            frequency_hz: (lam * g2).sqrt() / TAU,
            shape,
            modal_mass,
            participation,
            kinetic_energy_fraction: energies,
        });
    }
    modes.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
    // The dense eigen-solver's error is relative to the largest w^2 (1e10 times the
    // body mode's in a fine chain tire): the lowest modes (all of them in small models)
    // are refined on the sparse pencil.
    if let Some(sp) = SparsePencil::new(model, &sc.d) {
        let count = if refinable(model, &sp) {
            modes.len()
        } else {
            20
        };
        for m in modes.iter_mut().take(count) {
            let w = m.frequency_hz * TAU;
            m.frequency_hz = sp.refine_mode(w * w).max(0.0).sqrt() / TAU;
        }
        modes.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
    }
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
    // One influence per column the sweep solves (a delayed input's own coordinate
    // too), folded into its source below: the static response (`w = 0`, where every
    // delay factor is 1) to an input is the sum over its paths.
    for kind in &crate::frf::input_columns(model) {
        let g = match kind {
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

/// `(output index, input index)` of a channel by names; `input` may be omitted when the
/// model has one input.
pub fn channel(
    model: &Model,
    output: &str,
    input: Option<&str>,
) -> Result<(usize, usize), EigenError> {
    let outputs: Vec<&str> = model.outputs.iter().map(|x| x.name.as_str()).collect();
    let inputs: Vec<&str> = model.inputs.iter().map(|x| x.name.as_str()).collect();
    // `unknown output `x` (did you mean `y`? / the model's outputs: ...)`.
    let unknown = |what: &str, name: &str, names: &[&str]| {
        let hint = match qcar_syntax::suggest(name, names.iter().copied()) {
            Some(s) => format!("did you mean `{s}`?"),
            None if names.is_empty() => format!("the model has no {what}s"),
            None => format!("the model's {what}s: {}", qcar_syntax::name_list(names)),
        };
        EigenError::UnknownChannel(format!("unknown {what} `{name}` ({hint})"))
    };
    let o = outputs
        .iter()
        .position(|x| *x == output)
        .ok_or_else(|| unknown("output", output, &outputs))?;
    let i = match input {
        Some(name) => inputs
            .iter()
            .position(|x| *x == name)
            .ok_or_else(|| match model.delayed.iter().find(|d| d.name == name) {
                Some(d) => EigenError::UnknownChannel(format!(
                    "`{name}` is a delayed copy of input `{}` (by {} s), not an independent input: the responses to `{}` include its path; name `--input {}`",
                    model.inputs[d.source].name,
                    d.delay_s,
                    model.inputs[d.source].name,
                    model.inputs[d.source].name
                )),
                None => unknown("input", name, &inputs),
            })?,
        None if inputs.len() == 1 => 0,
        None if inputs.is_empty() => {
            return Err(EigenError::UnknownChannel(
                "the model has no inputs, so a channel has nothing to respond to: declare a \
                 base motion with `input NAME` or a force with `force NAME at FORM`"
                    .into(),
            ));
        }
        None => {
            return Err(EigenError::UnknownChannel(format!(
                "the model has several inputs ({}): name one with --input",
                qcar_syntax::name_list(&inputs)
            )));
        }
    };
    Ok((o, i))
}

/// The shape of a pole's mode, by inverse iteration on the sparse `Z(l)`: a vector over
/// the free coordinates, scaled to unit largest component.
pub fn pole_shape(model: &Model, pole: &Pole) -> Result<Vec<c64>, EigenError> {
    Ok(pole_shapes(model, std::slice::from_ref(pole))?.remove(0))
}

/// [`pole_shape`] for many poles on one symbolic factorisation.
pub fn pole_shapes(model: &Model, poles: &[Pole]) -> Result<Vec<Vec<c64>>, EigenError> {
    let nf = model.n_free;
    let d = pencil::coordinate_scale(model)?;
    let sp = SparsePencil::new(model, &d)
        .ok_or_else(|| EigenError::NoConvergence("sparse factorisation".into()))?;
    Ok(poles
        .iter()
        .map(|p| {
            let y = sp
                .null_vector(p.lambda)
                .unwrap_or_else(|| vec![cx(0.0); nf]);
            let mut x: Vec<c64> = (0..nf).map(|i| y[i] * d[i]).collect();
            let peak = x.iter().map(|z| z.norm()).fold(0.0, f64::max);
            if peak > 0.0 && peak.is_finite() {
                x.iter_mut().for_each(|z| *z /= cx(peak));
            }
            x
        })
        .collect())
}

/// The inertial element (mass, lever, inerter) that carries most kinetic energy in a
/// shape over the free coordinates; `None` if no inertial element moves.
pub fn dominant_mass(model: &Model, shape: &[c64]) -> Option<usize> {
    let energies = inertial_energies(model, |c| shape[c]);
    let max = energies.iter().map(|(_, e)| *e).fold(0.0, f64::max);
    // Symmetric masses tie up to round-off: the first of those within 1e-6 of the
    // largest, so that the answer does not flip with the last bits of the shape.
    energies
        .into_iter()
        .find(|(_, e)| *e > 0.0 && *e >= (1.0 - 1e-6) * max)
        .map(|(i, _)| i)
}

/// `|b| |d . x|^2` of every inertial element (mass, lever, inerter) for a shape `x` over
/// the free coordinates (prescribed ones held at zero): its share of kinetic energy,
/// unnormalised.
pub(crate) fn inertial_energies(model: &Model, shape: impl Fn(usize) -> c64) -> Vec<(usize, f64)> {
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
