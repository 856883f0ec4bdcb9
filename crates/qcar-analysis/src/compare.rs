//! Comparing two responses: the frequency bands where one is below the other (or at least
//! a factor below), with band edges found by root finding on the exact responses, and the
//! extremes of their ratio.
//!
//! Where either response has a root on the frequency axis (an undamped pole, a zero
//! `s = i w`) the ratio `|A| / |B|` is unbounded or 0. Those points come from the exact
//! pole and zero lists, not from the grid: they split the band, and they are the ratio's
//! extremes when there are any.

use crate::frf::FrfError;
use crate::peaks::{
    COINCIDENT, ChannelResponse, ChannelRoots, Coordinate, REFINE_TOL, cluster, confirmed,
    gap_to_others,
};
use crate::solve1d::{bisect_sign, brent_min, brent_root};
use qcar_model::Model;
use std::f64::consts::TAU;

/// A frequency band `[lo_hz, hi_hz]`. `open_lo` / `open_hi` say that the band reaches the
/// end of the compared range, so its true edge may lie beyond it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Band {
    pub lo_hz: f64,
    pub hi_hz: f64,
    pub open_lo: bool,
    pub open_hi: bool,
}

/// A frequency where `|A| / |B|` is unbounded or 0: roots of A or B on the frequency
/// axis that do not cancel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SingularPoint {
    pub frequency_hz: f64,
    /// Undamped poles minus zeros of A there (see [`crate::AxisRoot::order`]).
    pub order_a: i64,
    /// The same for B.
    pub order_b: i64,
}

impl SingularPoint {
    /// `order_a - order_b`: above 0 the ratio is unbounded, below 0 it is 0.
    pub fn order(&self) -> i64 {
        self.order_a - self.order_b
    }

    /// Whether `|A| / |B|` is unbounded here (else it is 0).
    pub fn unbounded(&self) -> bool {
        self.order() > 0
    }

    /// What makes the ratio singular: `an undamped pole of A`, `a zero of A and an
    /// undamped pole of B`, ...
    pub fn cause(&self) -> String {
        let side = |order: i64, name: &str| -> Option<String> {
            let what = match order {
                0 => return None,
                1 => format!("an undamped pole of {name}"),
                -1 => format!("a zero of {name}"),
                n if n > 0 => format!("an undamped pole of {name} of order {n}"),
                n => format!("a zero of {name} of order {}", -n),
            };
            Some(what)
        };
        let parts: Vec<String> = [side(self.order_a, "A"), side(self.order_b, "B")]
            .into_iter()
            .flatten()
            .collect();
        parts.join(" and ")
    }
}

/// The ratio `|A| / |B|` at one frequency.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RatioPoint {
    pub frequency_hz: f64,
    /// Infinite or 0 at a singular point.
    pub ratio: f64,
    /// The roots that make the ratio unbounded or 0 here, if they do.
    pub singular: Option<SingularPoint>,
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
    /// The largest `|A| / |B|` (where A is worst against B): the lowest singular point
    /// where the ratio is unbounded, if there is one.
    pub max_ratio: Option<RatioPoint>,
    /// The smallest `|A| / |B|` (where A is best against B): the lowest singular point
    /// where the ratio is 0, if there is one.
    pub min_ratio: Option<RatioPoint>,
    /// Every frequency of the range where the ratio is unbounded or 0, increasing.
    pub singular: Vec<SingularPoint>,
    /// Whether the poles and zeros of both channels were known. Without them, singular
    /// points are not found and an extreme on one is only what rounding left.
    pub classified: bool,
}

/// Compares `|A|` against `|B|` over `frequency_hz` (increasing) from the grid alone,
/// given `ratio(f) = |A(f)| / |B(f)|`: see [`compare_with`], which knows the roots.
/// Samples where the ratio is not a positive finite number are skipped, and a ratio
/// unbounded at an undamped pole between samples is not seen.
pub fn compare(frequency_hz: &[f64], ratio: impl FnMut(f64) -> f64, factor: f64) -> Comparison {
    let none = ChannelRoots::default();
    compare_with(frequency_hz, ratio, |_| 1.0, factor, &none, &none)
}

/// Compares channel `(output, input)` of model `a` with one of model `b` over
/// `frequency_hz` (increasing), with the poles and zeros of both (for models of at most
/// [`crate::SEED_LIMIT`] free coordinates).
pub fn compare_channels(
    a: (&Model, usize, usize),
    b: (&Model, usize, usize),
    frequency_hz: &[f64],
    factor: f64,
) -> Result<Comparison, FrfError> {
    let mut ca = ChannelResponse::new(a.0, a.1, a.2)?;
    let mut cb = ChannelResponse::new(b.0, b.1, b.2)?;
    let (ra, rb) = (
        ChannelRoots::of(a.0, a.1, a.2),
        ChannelRoots::of(b.0, b.1, b.2),
    );
    Ok(compare_with(
        frequency_hz,
        |f| ca.magnitude(f),
        |f| cb.magnitude(f),
        factor,
        &ra,
        &rb,
    ))
}

/// One sample of the ratio: a grid point, or a singular point (`Some(index)` into the
/// comparison's list), whose ratio is infinite or 0.
#[derive(Debug, Clone, Copy)]
struct Sample {
    f: f64,
    r: f64,
    singular: Option<usize>,
}

/// Compares `|A|` (`a(f)`, the magnitude at `f` Hz) against `|B|` over `frequency_hz`
/// (increasing), with the poles and zeros of both channels.
///
/// Every root of A or B on the frequency axis inside the range that does not cancel is
/// a singular point of the ratio, at its exact frequency: it splits the range (the band
/// edges on each side of it are found separately), and the extremes are the singular
/// points when there are any. The damped frequencies of the other oscillatory roots are
/// added to the samples, so a resonance narrower than the grid is not missed. Sign
/// changes of `ln ratio` (and of `ln ratio + ln factor`) between samples are refined to
/// [`REFINE_TOL`] relative; other samples where the ratio is not a positive finite
/// number are skipped.
pub fn compare_with(
    frequency_hz: &[f64],
    mut a: impl FnMut(f64) -> f64,
    mut b: impl FnMut(f64) -> f64,
    factor: f64,
    roots_a: &ChannelRoots,
    roots_b: &ChannelRoots,
) -> Comparison {
    let classified = [roots_a, roots_b]
        .iter()
        .all(|r| r.poles.is_some() && r.zeros.is_some());
    let (lo, hi) = match (frequency_hz.first(), frequency_hz.last()) {
        (Some(&lo), Some(&hi)) => (lo, hi),
        _ => (0.0, 0.0),
    };
    // The roots of each side on the axis, confirmed on its own response; then the points
    // of the axis where they meet, with both orders.
    let mut points: Vec<(f64, (i64, i64))> = Vec::new();
    if !frequency_hz.is_empty() {
        for (roots, magnitude, is_a) in [
            (roots_a, &mut a as &mut dyn FnMut(f64) -> f64, true),
            (roots_b, &mut b as &mut dyn FnMut(f64) -> f64, false),
        ] {
            let mut magnitude = |f: f64| magnitude(f);
            for r in roots.axis(lo, hi) {
                let gap = gap_to_others(r.frequency_hz, roots.all());
                if confirmed(r.frequency_hz, r.order(), gap, &mut magnitude) {
                    let orders = if is_a { (r.order(), 0) } else { (0, r.order()) };
                    points.push((r.frequency_hz, orders));
                }
            }
        }
    }
    let axis: Vec<SingularPoint> = cluster(&mut points)
        .into_iter()
        .map(|(frequency_hz, orders)| SingularPoint {
            frequency_hz,
            order_a: orders.iter().map(|o| o.0).sum(),
            order_b: orders.iter().map(|o| o.1).sum(),
        })
        .collect();
    let singular: Vec<SingularPoint> = axis.iter().copied().filter(|p| p.order() != 0).collect();

    // The samples: the grid and the damped frequencies of the oscillatory roots, none on
    // a point of the axis; and the singular points.
    let mut grid = frequency_hz.to_vec();
    if frequency_hz.len() >= 3 {
        for s in roots_a.all().chain(roots_b.all()) {
            let f = s.im.abs() / TAU * (1.0 + 1e-9);
            if s.im.abs() > 1e-9 * s.norm() && f > lo && f < hi {
                grid.push(f);
            }
        }
    }
    grid.retain(|&f| {
        !axis
            .iter()
            .any(|p| (f - p.frequency_hz).abs() <= COINCIDENT * p.frequency_hz)
    });
    let mut ratio = |f: f64| a(f) / b(f);
    let mut samples: Vec<Sample> = grid
        .iter()
        .map(|&f| Sample {
            f,
            r: ratio(f),
            singular: None,
        })
        .filter(|s| s.r.is_finite() && s.r > 0.0)
        .collect();
    for (k, p) in singular.iter().enumerate() {
        samples.push(Sample {
            f: p.frequency_hz,
            r: if p.unbounded() { f64::INFINITY } else { 0.0 },
            singular: Some(k),
        });
    }
    samples.sort_by(|x, y| x.f.total_cmp(&y.f));
    samples.dedup_by(|x, y| x.f == y.f && x.singular.is_none() && y.singular.is_none());

    let better = bands(&samples, 0.0, &mut ratio);
    let factor_bands = bands(&samples, factor.ln(), &mut ratio);
    let at = |p: &SingularPoint| RatioPoint {
        frequency_hz: p.frequency_hz,
        ratio: if p.unbounded() { f64::INFINITY } else { 0.0 },
        singular: Some(*p),
    };
    let max_ratio = match singular.iter().find(|p| p.unbounded()) {
        Some(p) => Some(at(p)),
        None => extreme(&samples, -1.0, &mut ratio),
    };
    let min_ratio = match singular.iter().find(|p| !p.unbounded()) {
        Some(p) => Some(at(p)),
        None => extreme(&samples, 1.0, &mut ratio),
    };
    Comparison {
        better,
        factor,
        factor_bands,
        max_ratio,
        min_ratio,
        singular,
        classified,
    }
}

/// The runs of samples where `ln ratio + shift < 0`, with refined edges.
fn bands(samples: &[Sample], shift: f64, ratio: &mut impl FnMut(f64) -> f64) -> Vec<Band> {
    let below = |r: f64| r.ln() + shift < 0.0;
    let mut out = Vec::new();
    let mut start: Option<(f64, bool)> = None;
    for (k, s) in samples.iter().enumerate() {
        match (start, below(s.r)) {
            (None, true) => {
                start = Some(if k == 0 {
                    (s.f, true)
                } else {
                    (edge(&samples[k - 1], s, shift, ratio), false)
                });
            }
            (Some((lo, open_lo)), false) => {
                out.push(Band {
                    lo_hz: lo,
                    hi_hz: edge(&samples[k - 1], s, shift, ratio),
                    open_lo,
                    open_hi: false,
                });
                start = None;
            }
            _ => {}
        }
    }
    if let (Some((lo, open_lo)), Some(last)) = (start, samples.last()) {
        out.push(Band {
            lo_hz: lo,
            hi_hz: last.f,
            open_lo,
            open_hi: true,
        });
    }
    out
}

/// Where `ln ratio(f) + shift` changes sign between samples `s0` and `s1`.
fn edge(s0: &Sample, s1: &Sample, shift: f64, ratio: &mut impl FnMut(f64) -> f64) -> f64 {
    let c = Coordinate::between(s0.f, s1.f);
    let mut g = |x: f64| ratio(c.from(x)).ln() + shift;
    let (x0, x1) = (c.to(s0.f), c.to(s1.f));
    let xtol = REFINE_TOL * 1e-2 * c.scale;
    if s0.singular.is_none()
        && s1.singular.is_none()
        && let Some(x) = brent_root(&mut g, x0, x1, xtol)
    {
        return c.from(x);
    }
    // A singular end, or an infinite or NaN value inside the interval: bisect on the
    // sign, which needs no finite values (and no value at a singular end).
    c.from(bisect_sign(&mut g, x0, x1, s0.r.ln() + shift < 0.0, xtol))
}

/// The extreme of `sign * ratio` (`sign` 1: the minimum, -1: the maximum) over the
/// samples off the singular points, refined between its neighbours.
fn extreme(
    samples: &[Sample],
    sign: f64,
    ratio: &mut impl FnMut(f64) -> f64,
) -> Option<RatioPoint> {
    let (k, s) = samples
        .iter()
        .enumerate()
        .filter(|(_, s)| s.singular.is_none())
        .min_by(|x, y| (sign * x.1.r.ln()).total_cmp(&(sign * y.1.r.ln())))?;
    let mut best = RatioPoint {
        frequency_hz: s.f,
        ratio: s.r,
        singular: None,
    };
    if k > 0 && k + 1 < samples.len() {
        let (f0, f1) = (samples[k - 1].f, samples[k + 1].f);
        let c = Coordinate::between(f0, f1);
        let (x, v) = brent_min(
            |x| sign * ratio(c.from(x)),
            c.to(f0),
            c.to(f1),
            REFINE_TOL * c.scale,
        );
        if v < sign * best.ratio {
            best = RatioPoint {
                frequency_hz: c.from(x),
                ratio: sign * v,
                singular: None,
            };
        }
    }
    Some(best)
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::c64;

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
        assert!(!c.classified && c.singular.is_empty());
    }

    /// `|A| = 1 / |1 - (f/fa)^2|` (an undamped pole at `fa`), `|B| = |1 - (f/fb)^2|` (a
    /// zero at `fb`): both make the ratio unbounded; a pole of B at `fc` makes it 0.
    #[test]
    fn singular_points_come_from_the_roots() {
        let (fa, fb, fc) = (1.1, 1.7, 1.3);
        let a = |f: f64| 1.0 / (1.0 - (f / fa).powi(2)).abs();
        let b = |f: f64| (1.0 - (f / fb).powi(2)).abs() / (1.0 - (f / fc).powi(2)).abs();
        let w = |f: f64| c64::new(0.0, TAU * f);
        let roots_a = ChannelRoots {
            poles: Some(vec![w(fa), w(fa).conj()]),
            zeros: Some(vec![]),
        };
        let roots_b = ChannelRoots {
            poles: Some(vec![w(fc), w(fc).conj()]),
            zeros: Some(vec![w(fb), w(fb).conj()]),
        };
        // A grid that has a sample exactly on every root.
        let f: Vec<f64> = (0..=200).map(|i| 0.5 + 0.01 * i as f64).collect();
        assert!(f.contains(&1.1) && f.contains(&1.3) && f.contains(&1.7));
        let c = compare_with(&f, a, b, 2.0, &roots_a, &roots_b);
        assert!(c.classified);
        let found: Vec<(f64, i64)> = c
            .singular
            .iter()
            .map(|p| (p.frequency_hz, p.order()))
            .collect();
        assert_eq!(found.len(), 3, "{found:?}");
        for ((f, order), (exact, o)) in found.iter().zip([(fa, 1), (fc, -1), (fb, 1)]) {
            assert!((f / exact - 1.0).abs() < 1e-12 && *order == o, "{found:?}");
        }
        let max = c.max_ratio.unwrap();
        assert!(max.ratio.is_infinite() && (max.frequency_hz - fa).abs() < 1e-12);
        assert_eq!(max.singular.unwrap().cause(), "an undamped pole of A");
        let min = c.min_ratio.unwrap();
        assert!(min.ratio == 0.0 && (min.frequency_hz - fc).abs() < 1e-12);
        assert_eq!(min.singular.unwrap().cause(), "an undamped pole of B");
        assert_eq!(c.singular[2].cause(), "a zero of B");
        // Around the pole of B the ratio is below 1: a band on each side of fc, edges
        // where |A| = |B|, found from the singular point outward.
        let g = |f: f64| a(f) / b(f) - 1.0;
        for band in &c.better {
            for e in [band.lo_hz, band.hi_hz] {
                if e > 0.5 && e < 2.5 {
                    assert!(g(e).abs() < 1e-8, "{band:?}: {}", g(e));
                }
            }
        }
        assert!(
            c.better
                .iter()
                .any(|b| b.lo_hz < fc && b.hi_hz > fc && !b.open_lo && !b.open_hi),
            "{:?}",
            c.better
        );
    }

    #[test]
    fn a_pole_in_both_cancels() {
        let fa = 1.1;
        let a = |f: f64| 2.0 / (1.0 - (f / fa).powi(2)).abs();
        let b = |f: f64| 1.0 / (1.0 - (f / fa).powi(2)).abs();
        let w = c64::new(0.0, TAU * fa);
        let roots = ChannelRoots {
            poles: Some(vec![w, w.conj()]),
            zeros: Some(vec![]),
        };
        let f: Vec<f64> = (0..=200).map(|i| 0.5 + 0.01 * i as f64).collect();
        let c = compare_with(&f, a, b, 2.0, &roots, &roots);
        assert!(c.singular.is_empty());
        let (max, min) = (c.max_ratio.unwrap(), c.min_ratio.unwrap());
        assert!((max.ratio - 2.0).abs() < 1e-9 && (min.ratio - 2.0).abs() < 1e-9);
        assert!(c.better.is_empty());
    }
}
