//! Resonance peaks and antiresonance notches of a response: found on the sweep's grid,
//! then refined by Brent's minimiser on the exact response between the grid neighbours,
//! so the frequency is accurate to far better than the grid spacing.

use crate::frf::{FrfError, SweepSystem};
use crate::solve1d::brent_min;
use faer::c64;
use qcar_model::Model;
use std::f64::consts::TAU;

/// Whether an extremum is a peak (local maximum of |T|) or a notch (local minimum).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExtremumKind {
    Peak,
    Notch,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extremum {
    pub kind: ExtremumKind,
    pub frequency_hz: f64,
    pub magnitude: f64,
    /// A peak on an undamped resonance (or a notch on an exact zero): the response is
    /// unbounded (zero) there, and `magnitude` is only what rounding left.
    pub singular: bool,
}

impl Extremum {
    pub fn db(&self) -> f64 {
        20.0 * self.magnitude.log10()
    }
}

/// Local maxima and minima of `magnitude` over the grid, each refined by a parabola
/// through the three samples around it in (log f, log |T|). Grid ends are not extrema.
/// [`refined_extrema`] refines on the exact response instead.
pub fn find_extrema(frequency_hz: &[f64], magnitude: &[f64]) -> Vec<Extremum> {
    grid_extrema(frequency_hz, magnitude)
        .into_iter()
        .map(|(i, e)| {
            let x = |k: usize| frequency_hz[k].ln();
            let y = |k: usize| magnitude[k].ln();
            let (x, y) = parabola_vertex((x(i - 1), y(i - 1)), (x(i), y(i)), (x(i + 1), y(i + 1)))
                .unwrap_or((x(i), y(i)));
            Extremum {
                frequency_hz: x.exp(),
                magnitude: y.exp(),
                ..e
            }
        })
        .collect()
}

/// The grid samples that are local maxima or minima of `magnitude`, with their index.
fn grid_extrema(frequency_hz: &[f64], magnitude: &[f64]) -> Vec<(usize, Extremum)> {
    let n = frequency_hz.len().min(magnitude.len());
    let mut out = Vec::new();
    for i in 1..n.saturating_sub(1) {
        let (a, b, c) = (magnitude[i - 1], magnitude[i], magnitude[i + 1]);
        if !(a.is_finite() && b.is_finite() && c.is_finite()) || a <= 0.0 || c <= 0.0 || b <= 0.0 {
            continue;
        }
        let kind = if b > a && b >= c {
            ExtremumKind::Peak
        } else if b < a && b <= c {
            ExtremumKind::Notch
        } else {
            continue;
        };
        out.push((
            i,
            Extremum {
                kind,
                frequency_hz: frequency_hz[i],
                magnitude: b,
                singular: false,
            },
        ));
    }
    out
}

fn parabola_vertex(p0: (f64, f64), p1: (f64, f64), p2: (f64, f64)) -> Option<(f64, f64)> {
    let d1 = (p1.1 - p0.1) / (p1.0 - p0.0);
    let d2 = (p2.1 - p1.1) / (p2.0 - p1.0);
    let a = (d2 - d1) / (p2.0 - p0.0);
    if a == 0.0 || !a.is_finite() {
        return None;
    }
    let b = d1 - a * (p0.0 + p1.0);
    let x = -b / (2.0 * a);
    if x < p0.0 || x > p2.0 {
        return None;
    }
    let y = p1.1 + d1 * (x - p1.0) + a * (x - p0.0) * (x - p1.0);
    Some((x, y))
}

/// Tolerance of refined frequencies in `ln f`, i.e. relative in frequency.
pub const REFINE_TOL: f64 = 1e-10;

/// One output/input channel of a model, evaluated at any frequency: the sparse system is
/// set up once and each evaluation is one numeric factorisation.
#[derive(Debug)]
pub struct ChannelResponse<'m> {
    system: SweepSystem<'m>,
    index: usize,
    scratch: Vec<c64>,
}

impl<'m> ChannelResponse<'m> {
    /// The channel of output `output` and input `input` (indices into the model's lists).
    pub fn new(model: &'m Model, output: usize, input: usize) -> Result<Self, FrfError> {
        Ok(ChannelResponse {
            system: SweepSystem::new(model)?,
            index: output * model.inputs.len() + input,
            scratch: Vec::new(),
        })
    }

    /// `T` at `frequency_hz`; NaN where the dynamic stiffness is singular.
    pub fn value(&mut self, frequency_hz: f64) -> c64 {
        self.system
            .responses_at(TAU * frequency_hz, &mut self.scratch)
            .map_or(c64::new(f64::NAN, f64::NAN), |v| v[self.index])
    }

    /// `|T|` at `frequency_hz`; NaN where the dynamic stiffness is singular.
    pub fn magnitude(&mut self, frequency_hz: f64) -> f64 {
        self.value(frequency_hz).norm()
    }
}

/// The grid's extrema (see [`find_extrema`]), each refined on `magnitude` (a function of
/// the frequency in Hz) between its grid neighbours to [`REFINE_TOL`] relative.
/// `frequency_hz` must be increasing.
pub fn refined_extrema(
    frequency_hz: &[f64],
    samples: &[f64],
    mut magnitude: impl FnMut(f64) -> f64,
) -> Vec<Extremum> {
    let mut out: Vec<Extremum> = Vec::new();
    for (i, grid) in grid_extrema(frequency_hz, samples) {
        let (lo, hi) = (frequency_hz[i - 1].ln(), frequency_hz[i + 1].ln());
        let sign = match grid.kind {
            ExtremumKind::Peak => -1.0,
            ExtremumKind::Notch => 1.0,
        };
        let (x, fx) = brent_min(|x| sign * magnitude(x.exp()), lo, hi, REFINE_TOL);
        // The refined point is never worse than the grid's sample.
        let (frequency_hz, value) = if sign * samples[i] < fx {
            (frequency_hz[i], samples[i])
        } else {
            (x.exp(), sign * fx)
        };
        // Refining never moves a physical extremum this far from its grid neighbours
        // (a damping ratio of 1e-6 gives a factor of about 1e3 on a fine grid): only a
        // root on the real frequency axis does, where rounding sets the value.
        let neighbours = samples[i - 1].max(samples[i + 1]);
        let singular = match grid.kind {
            ExtremumKind::Peak => value > 1e6 * neighbours || !value.is_finite(),
            ExtremumKind::Notch => value < 1e-6 * samples[i - 1].min(samples[i + 1]),
        };
        let e = Extremum {
            kind: grid.kind,
            frequency_hz,
            magnitude: value,
            singular,
        };
        // Two grid extrema can refine to the same point on a flat top; keep one.
        if out.last().is_some_and(|p| {
            p.kind == e.kind && (p.frequency_hz - e.frequency_hz).abs() <= 1e-9 * e.frequency_hz
        }) {
            continue;
        }
        out.push(e);
    }
    out
}

/// Models up to this many free coordinates seed the search with their poles and zeros.
pub const SEED_LIMIT: usize = 200;

/// The refined peaks and notches of one channel over `frequency_hz` (increasing).
///
/// For models of at most [`SEED_LIMIT`] free coordinates, the damped frequency of every
/// oscillatory pole and zero inside the grid is added as a sample, so a resonance or an
/// antiresonance narrower than the grid spacing is not missed. (Each is added a hair
/// above the root, `1e-9` relative, so an undamped root is not sampled exactly on its
/// singularity.)
pub fn channel_extrema(
    model: &Model,
    output: usize,
    input: usize,
    frequency_hz: &[f64],
) -> Result<Vec<Extremum>, FrfError> {
    let roots = seed_roots(model, output, input);
    channel_extrema_seeded(model, output, input, frequency_hz, &roots)
}

/// [`channel_extrema`] with the roots (rad/s) to seed the grid with given, for a caller
/// that has computed the poles and zeros already.
pub fn channel_extrema_seeded(
    model: &Model,
    output: usize,
    input: usize,
    frequency_hz: &[f64],
    roots: &[c64],
) -> Result<Vec<Extremum>, FrfError> {
    let mut channel = ChannelResponse::new(model, output, input)?;
    let grid = seeded_grid(frequency_hz, roots);
    let samples: Vec<f64> = grid.iter().map(|&f| channel.magnitude(f)).collect();
    Ok(refined_extrema(&grid, &samples, |f| channel.magnitude(f)))
}

/// The poles and the channel's zeros (rad/s) for models of at most [`SEED_LIMIT`] free
/// coordinates; none for larger ones, or where an eigen-analysis fails (then the grid
/// alone is searched).
pub fn seed_roots(model: &Model, output: usize, input: usize) -> Vec<c64> {
    let mut roots = Vec::new();
    if model.n_free > SEED_LIMIT {
        return roots;
    }
    if let Ok(p) = crate::eigen::poles(model) {
        roots.extend(p.iter().map(|p| p.lambda));
    }
    if let Ok(z) = crate::eigen::zeros(model, output, input) {
        roots.extend(z.iter().map(|z| z.s));
    }
    roots
}

/// `frequency_hz` with the damped frequency of every oscillatory root inside it.
fn seeded_grid(frequency_hz: &[f64], roots: &[c64]) -> Vec<f64> {
    let mut grid = frequency_hz.to_vec();
    let (Some(&lo), Some(&hi)) = (frequency_hz.first(), frequency_hz.last()) else {
        return grid;
    };
    if frequency_hz.len() < 3 {
        return grid;
    }
    for s in roots {
        let f = s.im.abs() / TAU * (1.0 + 1e-9);
        if s.im.abs() > 1e-9 * s.norm() && f > lo && f < hi {
            grid.push(f);
        }
    }
    grid.sort_by(f64::total_cmp);
    grid.dedup_by(|a, b| (*a - *b).abs() <= 1e-12 * b.abs());
    grid
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_a_peak_between_samples() {
        // |T| = 1/|1 - r^2 + 0.1 i r| peaks at r ~ 1.
        let f: Vec<f64> = (0..200).map(|i| 0.5 + i as f64 * 0.01).collect();
        let m: Vec<f64> = f
            .iter()
            .map(|r| 1.0 / ((1.0 - r * r).powi(2) + (0.1 * r).powi(2)).sqrt())
            .collect();
        let peaks = find_extrema(&f, &m);
        assert_eq!(peaks.len(), 1);
        assert_eq!(peaks[0].kind, ExtremumKind::Peak);
        assert!(
            (peaks[0].frequency_hz - 0.9975).abs() < 2e-3,
            "{:?}",
            peaks[0]
        );
    }
}

#[cfg(test)]
mod refine_tests {
    use super::*;

    fn sdof(r: f64) -> f64 {
        1.0 / ((1.0 - r * r).powi(2) + (0.1 * r).powi(2)).sqrt()
    }

    #[test]
    fn refines_far_below_the_grid_spacing() {
        // The peak of 1/|1 - r^2 + 0.1 i r| is at r = sqrt(1 - 0.1^2/2).
        let f: Vec<f64> = (0..60).map(|i| 0.5 + i as f64 * 0.025).collect();
        let m: Vec<f64> = f.iter().map(|&r| sdof(r)).collect();
        let peaks = refined_extrema(&f, &m, sdof);
        assert_eq!(peaks.len(), 1);
        let exact = (1.0f64 - 0.005).sqrt();
        assert!(
            (peaks[0].frequency_hz / exact - 1.0).abs() < 1e-7,
            "{:?}",
            peaks[0]
        );
        let top = 1.0 / (0.1 * (1.0f64 - 0.0025).sqrt());
        assert!((peaks[0].magnitude / top - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_notch_at_an_exact_zero() {
        // |1 - r^2| vanishes at r = 1: a kink, not a parabola.
        let t = |r: f64| (1.0 - r * r).abs() / (1.0 + r * r);
        let f: Vec<f64> = (0..41).map(|i| 0.5 + i as f64 * 0.0371).collect();
        let m: Vec<f64> = f.iter().map(|&r| t(r)).collect();
        let notches = refined_extrema(&f, &m, t);
        assert_eq!(notches.len(), 1);
        assert_eq!(notches[0].kind, ExtremumKind::Notch);
        assert!(
            (notches[0].frequency_hz - 1.0).abs() < 1e-8,
            "{:?}",
            notches[0]
        );
    }
}

#[cfg(test)]
mod seed_tests {
    use super::*;

    #[test]
    fn a_resonance_narrower_than_the_grid_is_found() {
        // 1 kg on 1 N/m... scaled to 1 Hz, damping ratio 1e-5: the peak is 1e-5 wide, the
        // grid's spacing 40 %.
        let c = 2.0 * 1e-5 * std::f64::consts::TAU;
        let src = format!(
            "input base\nmass load = 1 kg\nspring k (base, load) k = 39.47841760435743\n\
             damper c (base, load) c = {c}\noutput T = load\n"
        );
        let file = qcar_syntax::parse(&src, qcar_syntax::FileId::MAIN).unwrap();
        let model = qcar_model::compile(&file, &Default::default()).unwrap();
        let grid: Vec<f64> = (0..12).map(|k| 0.1 * 1.5f64.powi(k)).collect();
        let peaks: Vec<Extremum> = channel_extrema(&model, 0, 0, &grid)
            .unwrap()
            .into_iter()
            .filter(|e| e.kind == ExtremumKind::Peak)
            .collect();
        assert_eq!(peaks.len(), 1, "{peaks:?}");
        // |T| = |1 + 2 i z r| / |1 - r^2 + 2 i z r| peaks within 1e-9 of r = 1, at about
        // 1 / (2 z) = 5e4.
        assert!((peaks[0].frequency_hz - 1.0).abs() < 1e-8, "{:?}", peaks[0]);
        assert!(
            (peaks[0].magnitude / 5e4 - 1.0).abs() < 1e-3,
            "{:?}",
            peaks[0]
        );
        // The pole's damped frequency is one of the samples.
        let seeded = seeded_grid(&grid, &seed_roots(&model, 0, 0));
        assert_eq!(seeded.len(), grid.len() + 1);
        assert!(seeded.iter().any(|f| (f - 1.0).abs() < 1e-8), "{seeded:?}");
    }

    #[test]
    fn a_resonance_between_two_rising_samples_is_found() {
        // Two masses: a narrow resonance near 3 Hz sits on the flank of a broad one, and
        // the coarse grid sees no local maximum there at all.
        let src = "input base\nmass a = 1 kg\nmass b = 0.01 kg\n\
                   spring k1 (base, a) k = 39.478\ndamper c1 (base, a) c = 5\n\
                   spring k2 (a, b) k = 3.5531\ndamper c2 (a, b) c = 0.0001\noutput T = a\n";
        let file = qcar_syntax::parse(src, qcar_syntax::FileId::MAIN).unwrap();
        let model = qcar_model::compile(&file, &Default::default()).unwrap();
        let grid: Vec<f64> = (0..9).map(|k| 0.1 * 2f64.powi(k)).collect();
        let seeded = channel_extrema(&model, 0, 0, &grid).unwrap();
        let mut channel = ChannelResponse::new(&model, 0, 0).unwrap();
        let samples: Vec<f64> = grid.iter().map(|&f| channel.magnitude(f)).collect();
        let unseeded = refined_extrema(&grid, &samples, |f| channel.magnitude(f));
        assert!(seeded.len() > unseeded.len(), "{seeded:?} vs {unseeded:?}");
    }
}
