//! Tuning one parameter so that a zero (antiresonance) or a pole of the model lands on a
//! target frequency: a bracket on the number of roots below the target, bisection until
//! one root crosses in it, then Brent's root finder on that root's frequency.

use crate::eigen::{EigenError, poles, zeros};
use crate::solve1d::{bisect_sign, brent_root};
use qcar_model::Model;

/// Which roots are placed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TuneTarget {
    /// A zero of the channel (output, input), indices into the model's lists.
    Zero { output: usize, input: usize },
    /// A pole of the model.
    Pole,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Tuned {
    /// The parameter's value (SI) that places the root.
    pub value: f64,
    /// The placed root's natural frequency `|s| / 2 pi` at `value`.
    pub achieved_hz: f64,
    /// How many models were compiled and analysed.
    pub evaluations: usize,
}

#[derive(Debug, Clone, PartialEq)]
pub enum TuneError {
    /// The model did not compile at this value of the parameter.
    Model {
        value: f64,
        message: String,
    },
    Eigen {
        value: f64,
        error: EigenError,
    },
    /// No value in the searched range moves a root across the target.
    NoCrossing {
        lo: f64,
        hi: f64,
        /// The lowest and highest root frequencies seen (Hz).
        seen_hz: Option<(f64, f64)>,
    },
    /// No value in the searched range takes the measure across the target.
    MeasureNotReached {
        lo: f64,
        hi: f64,
        /// The lowest and highest finite values of the measure seen.
        seen: Option<(f64, f64)>,
        /// Whether the measure was infinite at some values (an undamped resonance in
        /// the band).
        unbounded: bool,
    },
    /// The root finder ended farther from the target than asked.
    NotConverged {
        value: f64,
        achieved_hz: f64,
    },
}

impl std::fmt::Display for TuneError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TuneError::Model { value, message } => {
                write!(f, "the model does not compile at {value:e}: {message}")
            }
            TuneError::Eigen { value, error } => write!(f, "at {value:e}: {error}"),
            TuneError::NoCrossing { lo, hi, seen_hz } => {
                write!(
                    f,
                    "no value from {lo:.4e} to {hi:.4e} moves a root across the target"
                )?;
                if let Some((a, b)) = seen_hz {
                    let (a, b) = (plain_or_exp(*a), plain_or_exp(*b));
                    write!(f, " (the roots seen lie between {a} Hz and {b} Hz)")?;
                }
                Ok(())
            }
            TuneError::MeasureNotReached {
                lo,
                hi,
                seen,
                unbounded,
            } => {
                write!(
                    f,
                    "no value from {lo:.4e} to {hi:.4e} takes the measure to the target"
                )?;
                match (seen, unbounded) {
                    (Some((a, b)), false) => write!(f, " (it stays between {a:.6} and {b:.6})"),
                    (Some((a, b)), true) => write!(
                        f,
                        " (it stays between {a:.6} and {b:.6} where it is finite, and is \
                         unbounded elsewhere: an undamped resonance in the band)"
                    ),
                    (None, true) => f.write_str(
                        " (it is unbounded at every value tried: an undamped resonance in the band)",
                    ),
                    (None, false) => Ok(()),
                }
            }
            TuneError::NotConverged { value, achieved_hz } if achieved_hz.is_finite() => write!(
                f,
                "the search stopped at {value:e} with the root at {achieved_hz} Hz, not close enough"
            ),
            TuneError::NotConverged { value, .. } => write!(
                f,
                "the search stopped at {value:e}, where the root it followed is gone: the \
                 number of roots below the target changes there without one crossing it \
                 (a root turns overdamped, or the model's roots change in number)"
            ),
        }
    }
}

impl std::error::Error for TuneError {}

/// Six decimals for ordinary magnitudes, scientific beyond them (1e150 Hz is not 150
/// digits).
fn plain_or_exp(x: f64) -> String {
    if x == 0.0 || (1e-3..1e9).contains(&x.abs()) {
        format!("{x:.6}")
    } else {
        format!("{x:.6e}")
    }
}

/// Relative accuracy of the placed root's frequency.
pub const TUNE_TOL: f64 = 1e-9;

/// Finds the value of a parameter that puts a root (`target`) at `target_hz`.
/// `build(value)` compiles the model with the parameter set to `value` (SI). The search
/// starts at `start` and widens by factors of 2 on both sides (up to 2^40), or scans
/// `range` when given. Roots count by natural frequency `|s| / 2 pi`, and only oscillatory
/// ones (Im s > 0).
pub fn tune(
    mut build: impl FnMut(f64) -> Result<Model, String>,
    start: f64,
    range: Option<(f64, f64)>,
    target_hz: f64,
    target: TuneTarget,
) -> Result<Tuned, TuneError> {
    let mut evaluations = 0usize;
    let mut seen: Option<(f64, f64)> = None;
    let mut roots = |value: f64| -> Result<Vec<f64>, TuneError> {
        evaluations += 1;
        let model = build(value).map_err(|message| TuneError::Model { value, message })?;
        let mut hz =
            root_frequencies(&model, target).map_err(|error| TuneError::Eigen { value, error })?;
        hz.sort_by(f64::total_cmp);
        if let (Some(&a), Some(&b)) = (hz.first(), hz.last()) {
            seen = Some(seen.map_or((a, b), |(lo, hi)| (lo.min(a), hi.max(b))));
        }
        Ok(hz)
    };
    let below = |hz: &[f64]| hz.iter().filter(|&&f| f < target_hz).count();

    // A bracket [a, b] of values across which the count of roots below the target changes.
    let bracket = find_bracket(|v| Ok(below(&roots(v)?)), start, range)?;
    let Some(((mut a, mut na), (mut b, mut nb))) = bracket else {
        let (lo, hi) = searched(start, range);
        return Err(TuneError::NoCrossing {
            lo,
            hi,
            seen_hz: seen,
        });
    };

    // Bisect until exactly one root crosses (or the bracket cannot shrink further).
    let geometric = a > 0.0 && b > 0.0;
    for _ in 0..200 {
        if na.abs_diff(nb) <= 1 {
            break;
        }
        // Where the product or the sum overflows: square roots first, halves first.
        let mid = match (geometric, (a * b).sqrt(), 0.5 * (a + b)) {
            (true, mid, _) if mid.is_finite() => mid,
            (true, ..) => a.sqrt() * b.sqrt(),
            (false, _, mid) if mid.is_finite() => mid,
            (false, ..) => 0.5 * a + 0.5 * b,
        };
        if mid == a || mid == b {
            break;
        }
        let n = below(&roots(mid)?);
        if n != na {
            (b, nb) = (mid, n);
        } else {
            (a, na) = (mid, n);
        }
    }

    // The crossing root is the (min(na, nb))-th lowest on both sides.
    let index = na.min(nb);
    let offset = |v: f64| -> Result<f64, TuneError> {
        Ok(roots(v)?
            .get(index)
            .map_or(f64::NAN, |f| f / target_hz - 1.0))
    };
    let value = fallible_root(offset, a, b, 1e-15 * a.abs().max(b.abs()))?;
    let achieved = roots(value)?.get(index).copied().unwrap_or(f64::NAN);
    let close = (achieved / target_hz - 1.0).abs() <= TUNE_TOL;
    if !close {
        return Err(TuneError::NotConverged {
            value,
            achieved_hz: achieved,
        });
    }
    Ok(Tuned {
        value,
        achieved_hz: achieved,
        evaluations,
    })
}

/// The natural frequencies (Hz) of the oscillatory roots of `target`.
pub fn root_frequencies(model: &Model, target: TuneTarget) -> Result<Vec<f64>, EigenError> {
    let roots: Vec<faer::c64> = match target {
        TuneTarget::Zero { output, input } => match zeros(model, output, input) {
            Ok(z) => z.into_iter().map(|z| z.s).collect(),
            Err(EigenError::IdenticallyZero) => Vec::new(),
            Err(e) => return Err(e),
        },
        TuneTarget::Pole => poles(model)?.into_iter().map(|p| p.lambda).collect(),
    };
    Ok(oscillatory_hz(&roots))
}

/// The natural frequencies (Hz) of the oscillatory roots (Im s > 0) among `roots` (rad/s),
/// in their order.
pub fn oscillatory_hz(roots: &[faer::c64]) -> Vec<f64> {
    roots
        .iter()
        .filter(|s| s.im > 1e-9 * s.norm())
        .map(|s| s.norm() / std::f64::consts::TAU)
        .collect()
}

/// Finds the value of a parameter at which a scalar measure of the model (say, the peak of
/// |T| in a band, in dB) equals `target`: widening from `start` by factors of 2 (or scanning
/// `range`) until the measure crosses the target, then Brent's root finder. The measure
/// must be continuous in the parameter between the bracket's ends.
pub fn tune_measure(
    mut measure: impl FnMut(f64) -> Result<f64, TuneError>,
    start: f64,
    range: Option<(f64, f64)>,
    target: f64,
) -> Result<(f64, f64, usize), TuneError> {
    let mut evaluations = 0usize;
    let mut seen: Option<(f64, f64)> = None;
    let mut unbounded = false;
    let mut eval = |v: f64| -> Result<f64, TuneError> {
        evaluations += 1;
        let m = measure(v)?;
        if m.is_finite() {
            seen = Some(seen.map_or((m, m), |(a, b)| (a.min(m), b.max(m))));
        }
        unbounded |= m == f64::INFINITY;
        Ok(m - target)
    };
    let bracket = find_bracket(|v| Ok(eval(v)? <= 0.0), start, range)?;
    let Some(((a, _), (b, _))) = bracket else {
        let (lo, hi) = searched(start, range);
        return Err(TuneError::MeasureNotReached {
            lo,
            hi,
            seen,
            unbounded,
        });
    };
    let value = fallible_root(&mut eval, a, b, 1e-13 * a.abs().max(b.abs()))?;
    let achieved = eval(value)? + target;
    Ok((value, achieved, evaluations))
}

/// How far the search widens from its start: factors of 2 up to `2^WIDEN`.
const WIDEN: i32 = 40;
/// How many points of a given range are scanned.
const SCAN: usize = 17;

/// The values searched: `range`, or `start` widened by `2^WIDEN` both ways; as (lo, hi).
fn searched(start: f64, range: Option<(f64, f64)>) -> (f64, f64) {
    let (a, b) = range.unwrap_or((start / 2f64.powi(WIDEN), start * 2f64.powi(WIDEN)));
    (a.min(b), a.max(b))
}

/// Two neighbouring values, with their classes, across which `class` changes: scanning
/// [`SCAN`] points of `range` (geometric when both ends are positive), or widening from
/// `start` by factors of 2 on both sides. A value where `class` fails stops the widening
/// on that side (a model may not compile far from its design value); in a scan, or at
/// the start, it is an error. `None` when no change is found.
#[allow(clippy::type_complexity)]
fn find_bracket<K: PartialEq + Copy>(
    mut class: impl FnMut(f64) -> Result<K, TuneError>,
    start: f64,
    range: Option<(f64, f64)>,
) -> Result<Option<((f64, K), (f64, K))>, TuneError> {
    if let Some((lo, hi)) = range {
        let log = lo > 0.0 && hi > 0.0;
        let mut prev: Option<(f64, K)> = None;
        for k in 0..SCAN {
            let t = k as f64 / (SCAN - 1) as f64;
            // Ratios and differences that overflow (1e-300..1e300) are interpolated as
            // logarithms or as a weighted sum.
            let v = match (log, hi / lo, hi - lo) {
                (true, ratio, _) if ratio.is_finite() => lo * ratio.powf(t),
                (_, _, width) if !log && width.is_finite() => lo + t * width,
                _ if k == 0 => lo,
                _ if k + 1 == SCAN => hi,
                (true, ..) => (lo.ln() + t * (hi.ln() - lo.ln())).exp().clamp(lo, hi),
                (false, ..) => lo * (1.0 - t) + hi * t,
            };
            let c = class(v)?;
            if let Some(p) = prev
                && p.1 != c
            {
                return Ok(Some((p, (v, c))));
            }
            prev = Some((v, c));
        }
        return Ok(None);
    }
    let c0 = class(start)?;
    let (mut up, mut down) = (Some((start, c0)), Some((start, c0)));
    for k in 1..=WIDEN {
        let scale = 2f64.powi(k);
        for (side, value) in [(&mut up, start * scale), (&mut down, start / scale)] {
            let Some(last) = *side else { continue };
            // Past the range of f64 (a start of 1e300 doubled), or no longer changing.
            if value == last.0 || !value.is_finite() {
                continue;
            }
            match class(value) {
                Ok(c) if c != last.1 => return Ok(Some((last, (value, c)))),
                Ok(c) => *side = Some((value, c)),
                Err(_) => *side = None,
            }
        }
    }
    Ok(None)
}

/// Brent's root of `f` on `[a, b]`, where evaluating `f` may fail: the first failure is
/// the result. Without a sign change inside, the middle of the bracket.
fn fallible_root(
    mut f: impl FnMut(f64) -> Result<f64, TuneError>,
    a: f64,
    b: f64,
    xtol: f64,
) -> Result<f64, TuneError> {
    let mut failure = None;
    // Each value is one model solved: the ends are evaluated once, for both searches.
    let mut known: Vec<(f64, f64)> = Vec::new();
    let mut g = |v: f64| {
        if let Some(&(_, d)) = known.iter().find(|k| k.0 == v) {
            return d;
        }
        let d = match f(v) {
            Ok(d) => d,
            Err(e) => {
                failure.get_or_insert(e);
                f64::NAN
            }
        };
        if v == a || v == b {
            known.push((v, d));
        }
        d
    };
    let root = brent_root(&mut g, a, b, xtol);
    let (ga, gb) = (g(a), g(b));
    // An infinite value (a measure unbounded at an undamped resonance) at an end or
    // inside: bisection on the sign, which needs no finite values.
    let root = match root {
        Some(r) => r,
        None if (ga <= 0.0) != (gb <= 0.0) => {
            let (lo, hi) = (a.min(b), a.max(b));
            let lo_below = if lo == a { ga <= 0.0 } else { gb <= 0.0 };
            // `bisect_sign` tests `< 0`; the classes here are `<= 0`.
            bisect_sign(
                |v| if g(v) <= 0.0 { -1.0 } else { 1.0 },
                lo,
                hi,
                lo_below,
                xtol,
            )
        }
        None => 0.5 * (a + b),
    };
    match failure {
        Some(e) => Err(e),
        None => Ok(root),
    }
}
