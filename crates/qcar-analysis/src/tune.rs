//! Tuning one parameter so that a zero (antiresonance) or a pole of the model lands on a
//! target frequency: a bracket on the number of roots below the target, bisection until
//! one root crosses in it, then Brent's root finder on that root's frequency.

use crate::eigen::{EigenError, poles, zeros};
use crate::solve1d::brent_root;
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
        /// The lowest and highest values of the measure seen.
        seen: Option<(f64, f64)>,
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
                    write!(f, " (the roots seen lie between {a:.6} Hz and {b:.6} Hz)")?;
                }
                Ok(())
            }
            TuneError::MeasureNotReached { lo, hi, seen } => {
                write!(
                    f,
                    "no value from {lo:.4e} to {hi:.4e} takes the measure to the target"
                )?;
                if let Some((a, b)) = seen {
                    write!(f, " (it stays between {a:.6} and {b:.6})")?;
                }
                Ok(())
            }
            TuneError::NotConverged { value, achieved_hz } => write!(
                f,
                "the search stopped at {value:e} with the root at {achieved_hz} Hz, not close enough"
            ),
        }
    }
}

impl std::error::Error for TuneError {}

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
    let candidates: Vec<f64> = match range {
        Some((lo, hi)) => {
            let n = 17;
            let log = lo > 0.0 && hi > 0.0;
            (0..n)
                .map(|k| {
                    let t = k as f64 / (n - 1) as f64;
                    if log {
                        (lo.ln() + t * (hi.ln() - lo.ln())).exp()
                    } else {
                        lo + t * (hi - lo)
                    }
                })
                .collect()
        }
        None => Vec::new(),
    };
    let mut bracket = None;
    if range.is_some() {
        let mut prev: Option<(f64, usize)> = None;
        for &v in &candidates {
            let n = below(&roots(v)?);
            if let Some((pv, pn)) = prev
                && pn != n
            {
                bracket = Some(((pv, pn), (v, n)));
                break;
            }
            prev = Some((v, n));
        }
    } else {
        let n0 = below(&roots(start)?);
        let (mut up, mut down) = ((start, n0), (start, n0));
        for k in 1..=40 {
            let scale = 2f64.powi(k);
            for (side, value) in [(&mut up, start * scale), (&mut down, start / scale)] {
                if bracket.is_some() || value == side.0 {
                    continue;
                }
                // A model may not compile far from its design value; that side stops there.
                let Ok(hz) = roots(value) else { continue };
                let n = below(&hz);
                if n != side.1 {
                    bracket = Some((*side, (value, n)));
                }
                *side = (value, n);
            }
            if bracket.is_some() {
                break;
            }
        }
    }
    let (lo, hi) = match range {
        Some(r) => r,
        None => (start / 2f64.powi(40), start * 2f64.powi(40)),
    };
    let Some(((mut a, mut na), (mut b, mut nb))) = bracket else {
        return Err(TuneError::NoCrossing {
            lo: lo.min(hi),
            hi: lo.max(hi),
            seen_hz: seen,
        });
    };

    // Bisect until exactly one root crosses (or the bracket cannot shrink further).
    let geometric = a > 0.0 && b > 0.0;
    for _ in 0..200 {
        if na.abs_diff(nb) <= 1 {
            break;
        }
        let mid = if geometric {
            (a * b).sqrt()
        } else {
            0.5 * (a + b)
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
    let mut failure = None;
    let mut offset = |v: f64| match roots(v) {
        Ok(hz) => hz.get(index).map_or(f64::NAN, |f| f / target_hz - 1.0),
        Err(e) => {
            failure.get_or_insert(e);
            f64::NAN
        }
    };
    let xtol = 1e-15 * a.abs().max(b.abs());
    let value = brent_root(&mut offset, a, b, xtol);
    if let Some(e) = failure {
        return Err(e);
    }
    let value = value.unwrap_or(0.5 * (a + b));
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
    Ok(roots
        .into_iter()
        .filter(|s| s.im > 1e-9 * s.norm())
        .map(|s| s.norm() / std::f64::consts::TAU)
        .collect())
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
    let mut eval = |v: f64| -> Result<f64, TuneError> {
        evaluations += 1;
        let m = measure(v)?;
        if m.is_finite() {
            seen = Some(seen.map_or((m, m), |(a, b)| (a.min(m), b.max(m))));
        }
        Ok(m - target)
    };
    let mut bracket = None;
    match range {
        Some((lo, hi)) => {
            let n = 17;
            let log = lo > 0.0 && hi > 0.0;
            let mut prev: Option<(f64, f64)> = None;
            for k in 0..n {
                let t = k as f64 / (n - 1) as f64;
                let v = if log {
                    lo * (hi / lo).powf(t)
                } else {
                    lo + t * (hi - lo)
                };
                let d = eval(v)?;
                if let Some((pv, pd)) = prev
                    && (pd <= 0.0) != (d <= 0.0)
                {
                    bracket = Some((pv, v));
                    break;
                }
                prev = Some((v, d));
            }
        }
        None => {
            let d0 = eval(start)?;
            let (mut up, mut down) = (start, start);
            for k in 1..=40 {
                let scale = 2f64.powi(k);
                for (side, value) in [(&mut up, start * scale), (&mut down, start / scale)] {
                    if bracket.is_some() {
                        break;
                    }
                    let Ok(d) = eval(value) else { continue };
                    if (d <= 0.0) != (d0 <= 0.0) {
                        bracket = Some((*side, value));
                    }
                    *side = value;
                }
                if bracket.is_some() {
                    break;
                }
            }
        }
    }
    let Some((a, b)) = bracket else {
        let (lo, hi) = range.unwrap_or((start / 2f64.powi(40), start * 2f64.powi(40)));
        return Err(TuneError::MeasureNotReached {
            lo: lo.min(hi),
            hi: lo.max(hi),
            seen,
        });
    };
    let mut failure = None;
    let xtol = 1e-13 * a.abs().max(b.abs());
    let value = brent_root(
        |v| match eval(v) {
            Ok(d) => d,
            Err(e) => {
                failure.get_or_insert(e);
                f64::NAN
            }
        },
        a,
        b,
        xtol,
    );
    if let Some(e) = failure {
        return Err(e);
    }
    let value = value.unwrap_or(0.5 * (a + b));
    let achieved = eval(value)? + target;
    Ok((value, achieved, evaluations))
}
