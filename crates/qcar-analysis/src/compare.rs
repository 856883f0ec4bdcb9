//! Comparing two responses: the frequency bands where one is below the other (or at least
//! a factor below), with band edges found by root finding on the exact responses, and the
//! extremes of their ratio.

use crate::peaks::REFINE_TOL;
use crate::solve1d::{brent_min, brent_root};

/// A frequency band `[lo_hz, hi_hz]`. `open_lo` / `open_hi` say that the band reaches the
/// end of the compared range, so its true edge may lie beyond it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Band {
    pub lo_hz: f64,
    pub hi_hz: f64,
    pub open_lo: bool,
    pub open_hi: bool,
}

/// The ratio `|A| / |B|` at one frequency.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RatioPoint {
    pub frequency_hz: f64,
    pub ratio: f64,
}

impl RatioPoint {
    pub fn db(&self) -> f64 {
        20.0 * self.ratio.log10()
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// Where `|A| < |B|`.
    pub better: Vec<Band>,
    /// The factor `F` of `factor_bands`.
    pub factor: f64,
    /// Where `|A| <= |B| / F`.
    pub factor_bands: Vec<Band>,
    /// The largest `|A| / |B|` (where A is worst against B).
    pub max_ratio: Option<RatioPoint>,
    /// The smallest `|A| / |B|` (where A is best against B).
    pub min_ratio: Option<RatioPoint>,
}

/// Compares `|A|` against `|B|` over `frequency_hz` (increasing), given `ratio(f) = |A(f)|
/// / |B(f)|`. Sign changes of `ln ratio` (and of `ln ratio + ln factor`) between grid
/// samples are refined to [`REFINE_TOL`] relative; samples where the ratio is not a
/// positive finite number (a singular frequency) are skipped.
pub fn compare(frequency_hz: &[f64], mut ratio: impl FnMut(f64) -> f64, factor: f64) -> Comparison {
    let samples: Vec<(f64, f64)> = frequency_hz
        .iter()
        .map(|&f| (f, ratio(f)))
        .filter(|(_, r)| r.is_finite() && *r > 0.0)
        .collect();
    let better = bands(&samples, 0.0, &mut ratio);
    let factor_bands = bands(&samples, factor.ln(), &mut ratio);
    let max_ratio = extreme(&samples, -1.0, &mut ratio);
    let min_ratio = extreme(&samples, 1.0, &mut ratio);
    Comparison {
        better,
        factor,
        factor_bands,
        max_ratio,
        min_ratio,
    }
}

/// The runs of samples where `ln ratio + shift < 0`, with refined edges.
fn bands(samples: &[(f64, f64)], shift: f64, ratio: &mut impl FnMut(f64) -> f64) -> Vec<Band> {
    let below = |r: f64| r.ln() + shift < 0.0;
    let mut out = Vec::new();
    let mut start: Option<(f64, bool)> = None;
    for (k, &(f, r)) in samples.iter().enumerate() {
        match (start, below(r)) {
            (None, true) => {
                start = Some(if k == 0 {
                    (f, true)
                } else {
                    (edge(samples[k - 1].0, f, shift, ratio), false)
                });
            }
            (Some((lo, open_lo)), false) => {
                out.push(Band {
                    lo_hz: lo,
                    hi_hz: edge(samples[k - 1].0, f, shift, ratio),
                    open_lo,
                    open_hi: false,
                });
                start = None;
            }
            _ => {}
        }
    }
    if let (Some((lo, open_lo)), Some(&(hi, _))) = (start, samples.last()) {
        out.push(Band {
            lo_hz: lo,
            hi_hz: hi,
            open_lo,
            open_hi: true,
        });
    }
    out
}

/// Where `ln ratio(f) + shift` changes sign between `f0` and `f1`, in `ln f`.
fn edge(f0: f64, f1: f64, shift: f64, ratio: &mut impl FnMut(f64) -> f64) -> f64 {
    let mut g = |x: f64| ratio(x.exp()).ln() + shift;
    let (a, b) = (f0.ln(), f1.ln());
    if let Some(x) = brent_root(&mut g, a, b, REFINE_TOL * 1e-2) {
        return x.exp();
    }
    // An infinite or NaN value inside the interval (an exact zero or pole): bisect on the
    // sign, which needs no finite values.
    let (mut lo, mut hi) = (a, b);
    let lo_sign = g(a) < 0.0;
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if (g(mid) < 0.0) == lo_sign {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < REFINE_TOL * 1e-2 {
            break;
        }
    }
    (0.5 * (lo + hi)).exp()
}

/// The sample extreme of `sign * ln ratio` (`sign` 1: the minimum, -1: the maximum),
/// refined between its neighbours.
fn extreme(
    samples: &[(f64, f64)],
    sign: f64,
    ratio: &mut impl FnMut(f64) -> f64,
) -> Option<RatioPoint> {
    let (k, &(f, r)) = samples
        .iter()
        .enumerate()
        .min_by(|a, b| (sign * a.1.1.ln()).total_cmp(&(sign * b.1.1.ln())))?;
    let mut best = RatioPoint {
        frequency_hz: f,
        ratio: r,
    };
    if k > 0 && k + 1 < samples.len() {
        let (lo, hi) = (samples[k - 1].0.ln(), samples[k + 1].0.ln());
        let (x, v) = brent_min(|x| sign * ratio(x.exp()), lo, hi, REFINE_TOL);
        if v < sign * best.ratio {
            best = RatioPoint {
                frequency_hz: x.exp(),
                ratio: sign * v,
            };
        }
    }
    Some(best)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bands_of_a_known_ratio() {
        // ratio = f / 2: below 1 under 2 Hz, below 1/4 under 0.5 Hz.
        let f: Vec<f64> = (0..100).map(|i| 0.1 * 1.05f64.powi(i)).collect();
        let c = compare(&f, |f| f / 2.0, 4.0);
        assert_eq!(c.better.len(), 1);
        assert!(c.better[0].open_lo && !c.better[0].open_hi);
        assert!((c.better[0].hi_hz - 2.0).abs() < 1e-10, "{:?}", c.better);
        assert!((c.factor_bands[0].hi_hz - 0.5).abs() < 1e-10);
        assert!((c.min_ratio.unwrap().frequency_hz - 0.1).abs() < 1e-15);
        assert_eq!(c.max_ratio.unwrap().frequency_hz, *f.last().unwrap());
    }
}
