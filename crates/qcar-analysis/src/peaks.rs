//! Resonance peaks and antiresonance notches of a response: found on the sweep's grid,
//! then refined by Brent's minimiser on the exact response between the grid neighbours,
//! so the frequency is accurate to far better than the grid spacing.

use crate::frf::{FrfError, SweepSystem, SweepWorkspace};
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
    /// A peak on an undamped resonance (or a notch on a zero of the frequency axis): the
    /// response is unbounded (zero) there. `magnitude` is then infinite (0) where the
    /// poles (zeros) are known, and only what rounding left where they are not.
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
    grid_extrema_fixed(frequency_hz, magnitude, &vec![false; magnitude.len()])
}

/// [`grid_extrema`] where `fixed[k]` marks a sample on a root of the frequency axis: a
/// singular peak (infinite magnitude) or notch (0) wherever it is, and a valid
/// neighbour of the samples next to it. Other samples that are not positive finite
/// numbers (a singular frequency of an unknown root) are skipped.
fn grid_extrema_fixed(
    frequency_hz: &[f64],
    magnitude: &[f64],
    fixed: &[bool],
) -> Vec<(usize, Extremum)> {
    let n = frequency_hz.len().min(magnitude.len()).min(fixed.len());
    let valid = |k: usize| fixed[k] || (magnitude[k].is_finite() && magnitude[k] > 0.0);
    let mut out = Vec::new();
    for i in 0..n {
        if fixed[i] {
            let kind = if magnitude[i] > 0.0 {
                ExtremumKind::Peak
            } else {
                ExtremumKind::Notch
            };
            out.push((
                i,
                Extremum {
                    kind,
                    frequency_hz: frequency_hz[i],
                    magnitude: magnitude[i],
                    singular: true,
                },
            ));
            continue;
        }
        if i == 0 || i + 1 >= n || !(valid(i - 1) && valid(i) && valid(i + 1)) {
            continue;
        }
        let (a, b, c) = (magnitude[i - 1], magnitude[i], magnitude[i + 1]);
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

/// The coordinate for refining between two frequencies: `ln f`, or `f` itself where the
/// interval starts at 0 Hz (with tolerances scaled to the interval's top).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Coordinate {
    pub(crate) log: bool,
    pub(crate) scale: f64,
}

impl Coordinate {
    pub(crate) fn between(f0: f64, f1: f64) -> Self {
        Coordinate {
            log: f0 > 0.0,
            scale: if f0 > 0.0 { 1.0 } else { f1 },
        }
    }

    pub(crate) fn to(self, f: f64) -> f64 {
        if self.log { f.ln() } else { f }
    }

    pub(crate) fn from(self, x: f64) -> f64 {
        if self.log { x.exp() } else { x }
    }
}

/// One output/input channel of a model, evaluated at any frequency: the system is set up
/// once, and each evaluation is one numeric factorisation (and its refinement) in a
/// workspace kept from call to call, so that an evaluation allocates nothing (a study
/// evaluates a channel thousands of times per design point).
#[derive(Debug)]
pub struct ChannelResponse<'m> {
    system: SweepSystem<'m>,
    index: usize,
    /// The model's number of inputs (the responses are output-major).
    inputs: usize,
    workspace: SweepWorkspace,
    out: Vec<c64>,
}

impl<'m> ChannelResponse<'m> {
    /// The channel of output `output` and input `input` (indices into the model's lists).
    pub fn new(model: &'m Model, output: usize, input: usize) -> Result<Self, FrfError> {
        let system = SweepSystem::new(model)?;
        let workspace = system.workspace();
        let out = vec![c64::new(0.0, 0.0); system.n_responses()];
        Ok(ChannelResponse {
            system,
            index: output * model.inputs.len() + input,
            inputs: model.inputs.len(),
            workspace,
            out,
        })
    }

    /// `T` at `frequency_hz`; NaN where the dynamic stiffness is singular.
    pub fn value(&mut self, frequency_hz: f64) -> c64 {
        if self
            .system
            .responses_into(TAU * frequency_hz, &mut self.workspace, &mut self.out)
        {
            self.out[self.index]
        } else {
            c64::new(f64::NAN, f64::NAN)
        }
    }

    /// `|T|` at `frequency_hz`; NaN where the dynamic stiffness is singular.
    pub fn magnitude(&mut self, frequency_hz: f64) -> f64 {
        self.value(frequency_hz).norm()
    }

    /// `|T|` at `frequency_hz` unrefined, with a bound on its relative error against
    /// the exact response (see [`SweepSystem::rough_response`]); `None` where the system
    /// offers no such bound (a model that is not a small chain) or `Z_ff` is singular.
    pub fn rough_magnitude(&mut self, frequency_hz: f64) -> Option<(f64, f64)> {
        let (output, input) = (
            self.index / self.inputs.max(1),
            self.index % self.inputs.max(1),
        );
        self.system
            .rough_response(TAU * frequency_hz, &mut self.workspace, output, input)
            .map(rough_modulus)
    }

    /// [`ChannelResponse::rough_magnitude`] at two frequencies, solved side by side
    /// (each result exactly the single call's).
    pub fn rough_pair_magnitude(&mut self, frequency_hz: [f64; 2]) -> [Option<(f64, f64)>; 2] {
        let (output, input) = (
            self.index / self.inputs.max(1),
            self.index % self.inputs.max(1),
        );
        self.system
            .rough_pair_response(
                frequency_hz.map(|f| TAU * f),
                &mut self.workspace,
                output,
                input,
            )
            .map(|r| r.map(rough_modulus))
    }

    /// The refined peaks and notches of this channel over `frequency_hz` (increasing),
    /// with its poles and zeros: [`extrema_with_roots`], the grid scanned unrefined where
    /// the system bounds the error (see [`ChannelResponse::rough_magnitude`]). The result
    /// is exactly [`extrema_with_roots`]'s with [`ChannelResponse::magnitude`].
    pub fn extrema(&mut self, frequency_hz: &[f64], roots: &ChannelRoots) -> Vec<Extremum> {
        extrema_sampled(frequency_hz, roots, self)
    }
}

/// What the extremum search evaluates: `exact` is the refined magnitude, `rough` an
/// unrefined one with a bound on its relative error (or `None`: take `exact`).
trait Sampler {
    fn exact(&mut self, frequency_hz: f64) -> f64;
    fn rough(&mut self, frequency_hz: f64) -> Option<(f64, f64)>;
    fn rough_pair(&mut self, frequency_hz: [f64; 2]) -> [Option<(f64, f64)>; 2] {
        frequency_hz.map(|f| self.rough(f))
    }
}

impl Sampler for ChannelResponse<'_> {
    fn exact(&mut self, frequency_hz: f64) -> f64 {
        self.magnitude(frequency_hz)
    }
    fn rough(&mut self, frequency_hz: f64) -> Option<(f64, f64)> {
        self.rough_magnitude(frequency_hz)
    }
    fn rough_pair(&mut self, frequency_hz: [f64; 2]) -> [Option<(f64, f64)>; 2] {
        self.rough_pair_magnitude(frequency_hz)
    }
}

/// A magnitude function alone: every sample exact.
struct Exact<F>(F);

impl<F: FnMut(f64) -> f64> Sampler for Exact<F> {
    fn exact(&mut self, frequency_hz: f64) -> f64 {
        (self.0)(frequency_hz)
    }
    fn rough(&mut self, _: f64) -> Option<(f64, f64)> {
        None
    }
}

/// A rough sample is used only where its error bound is below this (relative); above
/// it the sample is evaluated exactly.
const ROUGH_TOL: f64 = 1e-8;

/// The grid's extrema (see [`find_extrema`]), each refined on `magnitude` (a function of
/// the frequency in Hz) between its grid neighbours to [`REFINE_TOL`] relative.
/// `frequency_hz` must be increasing. Without the channel's poles and zeros, an extremum
/// is called singular (a root on the frequency axis) when refining takes it a factor of
/// 1e6 beyond its grid neighbours; [`channel_extrema`] knows the roots instead.
pub fn refined_extrema(
    frequency_hz: &[f64],
    samples: &[f64],
    magnitude: impl FnMut(f64) -> f64,
) -> Vec<Extremum> {
    let fixed = vec![false; samples.len()];
    refine(frequency_hz, samples, &fixed, (true, true), magnitude)
}

/// [`refined_extrema`] where `fixed[k]` marks a sample on a root of the frequency axis
/// (its magnitude infinite for a pole, 0 for a zero): an extremum as it is. `guess`
/// says whether peaks and notches (in that order) that refine far beyond their
/// neighbours are called singular (when the poles, or the zeros, are not known).
fn refine(
    frequency_hz: &[f64],
    samples: &[f64],
    fixed: &[bool],
    guess: (bool, bool),
    mut magnitude: impl FnMut(f64) -> f64,
) -> Vec<Extremum> {
    let mut out: Vec<Extremum> = Vec::new();
    for (i, grid) in grid_extrema_fixed(frequency_hz, samples, fixed) {
        let e = if fixed[i] {
            grid
        } else {
            let (f0, f1) = (frequency_hz[i - 1], frequency_hz[i + 1]);
            let c = Coordinate::between(f0, f1);
            let sign = match grid.kind {
                ExtremumKind::Peak => -1.0,
                ExtremumKind::Notch => 1.0,
            };
            let (x, fx) = brent_min(
                |x| sign * magnitude(c.from(x)),
                c.to(f0),
                c.to(f1),
                REFINE_TOL * c.scale,
            );
            // The refined point is never worse than the grid's sample.
            let (frequency_hz, value) = if sign * samples[i] < fx {
                (frequency_hz[i], samples[i])
            } else {
                (c.from(x), sign * fx)
            };
            // Refining never moves a physical extremum this far from its grid neighbours
            // (a damping ratio of 1e-6 gives a factor of about 1e3 on a fine grid): only a
            // root on the real frequency axis does, where rounding sets the value.
            let singular = match grid.kind {
                ExtremumKind::Peak => {
                    guess.0
                        && (value > 1e6 * samples[i - 1].max(samples[i + 1]) || !value.is_finite())
                }
                ExtremumKind::Notch => guess.1 && value < 1e-6 * samples[i - 1].min(samples[i + 1]),
            };
            Extremum {
                kind: grid.kind,
                frequency_hz,
                magnitude: value,
                singular,
            }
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

/// A root whose damping ratio `|Re s| / |s|` is below this lies on the frequency axis:
/// an undamped pole, where `|T|` is unbounded, or a zero `s = i w`, where `T` vanishes.
/// (Rounding leaves the real part of an undamped root at ~1e-16 |s|; a physical damping
/// ratio of 1e-9 is a quality factor of 5e8.)
pub const AXIS_TOL: f64 = 1e-9;

/// Roots of the frequency axis closer than this (relative) are one point: a pole and a
/// zero there cancel.
pub const COINCIDENT: f64 = 1e-8;

/// The poles of a model and the zeros of one channel (rad/s). `None` stands for a list
/// that was not computed: a model above [`SEED_LIMIT`] free coordinates, or an
/// eigen-analysis that failed; the grid alone is searched then.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ChannelRoots {
    pub poles: Option<Vec<c64>>,
    pub zeros: Option<Vec<c64>>,
}

/// A point of the frequency axis where a channel has undamped poles or zeros `s = i w`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisRoot {
    pub frequency_hz: f64,
    pub poles: usize,
    pub zeros: usize,
}

impl AxisRoot {
    /// Poles minus zeros: above 0, `|T|` is unbounded there; below 0, `T` is 0; at 0,
    /// they cancel.
    pub fn order(&self) -> i64 {
        self.poles as i64 - self.zeros as i64
    }
}

/// The frequency (Hz) of a root on the frequency axis (`Im s >= 0`, damping ratio below
/// [`AXIS_TOL`]; the origin is 0 Hz), or `None`.
fn axis_hz(s: c64) -> Option<f64> {
    if s.re == 0.0 && s.im == 0.0 {
        Some(0.0)
    } else if s.im > 0.0 && s.re.abs() <= AXIS_TOL * s.norm() {
        Some(s.im / TAU)
    } else {
        None
    }
}

impl ChannelRoots {
    /// The poles and the channel's zeros, for models of at most [`SEED_LIMIT`] free
    /// coordinates. A channel that does not respond to its input at all has no zeros.
    pub fn of(model: &Model, output: usize, input: usize) -> Self {
        if model.n_free > SEED_LIMIT {
            return ChannelRoots::default();
        }
        let poles = crate::eigen::poles(model)
            .ok()
            .map(|p| p.iter().map(|p| p.lambda).collect());
        let zeros = match crate::eigen::zeros(model, output, input) {
            Ok(z) => Some(z.iter().map(|z| z.s).collect()),
            Err(crate::eigen::EigenError::IdenticallyZero) => Some(Vec::new()),
            Err(_) => None,
        };
        ChannelRoots { poles, zeros }
    }

    /// Every root known, poles first.
    pub fn all(&self) -> impl Iterator<Item = c64> + '_ {
        let poles = self.poles.iter().flatten();
        let zeros = self.zeros.iter().flatten();
        poles.chain(zeros).copied()
    }

    /// The points of the frequency axis in `[lo_hz, hi_hz]` where the channel has
    /// undamped poles or zeros, increasing; roots closer than [`COINCIDENT`] are one
    /// point. A point just outside the ends (by [`COINCIDENT`]) is moved onto them.
    pub fn axis(&self, lo_hz: f64, hi_hz: f64) -> Vec<AxisRoot> {
        let mut roots: Vec<(f64, bool)> = Vec::new();
        let near = |f: f64| f >= lo_hz - COINCIDENT * lo_hz && f <= hi_hz + COINCIDENT * hi_hz;
        for (list, pole) in [(&self.poles, true), (&self.zeros, false)] {
            for &s in list.iter().flatten() {
                if let Some(f) = axis_hz(s).filter(|&f| near(f)) {
                    roots.push((f.clamp(lo_hz, hi_hz), pole));
                }
            }
        }
        cluster(&mut roots)
            .into_iter()
            .map(|(frequency_hz, members)| AxisRoot {
                frequency_hz,
                poles: members.iter().filter(|&&p| p).count(),
                zeros: members.iter().filter(|&&p| !p).count(),
            })
            .collect()
    }
}

/// Groups `(frequency, tag)` pairs whose frequencies are within [`COINCIDENT`] of the
/// next (relative), in increasing order: each group's mean frequency and its tags.
pub(crate) fn cluster<T: Copy>(items: &mut [(f64, T)]) -> Vec<(f64, Vec<T>)> {
    items.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out: Vec<(f64, Vec<T>, f64, f64)> = Vec::new(); // (sum, tags, last, count)
    for &(f, tag) in items.iter() {
        match out.last_mut() {
            Some((sum, tags, last, count)) if f - *last <= COINCIDENT * f => {
                *sum += f;
                *count += 1.0;
                *last = f;
                tags.push(tag);
            }
            _ => out.push((f, vec![tag], f, 1.0)),
        }
    }
    out.into_iter()
        .map(|(sum, tags, _, count)| (sum / count, tags))
        .collect()
}

/// Whether the exact response confirms a root of order `order` (see
/// [`AxisRoot::order`]) at `f_hz`: `|T|` must grow (a pole) or shrink (a zero) as the
/// frequency closes in, on both sides, between `1e-4` and `1e-7` relative (or `gap / 4`,
/// the distance to the nearest other root, where that is closer). A root listed by
/// mistake fails, and the grid alone is searched there.
pub(crate) fn confirmed(
    f_hz: f64,
    order: i64,
    gap: f64,
    magnitude: &mut impl FnMut(f64) -> f64,
) -> bool {
    let far = (1e-4f64).min(0.25 * gap);
    let close = 1e-7;
    if order == 0 || f_hz == 0.0 || far < 100.0 * close {
        // Nothing to check, or no room to check it in: the list stands.
        return true;
    }
    [1.0, -1.0].into_iter().all(|side| {
        let at = |d: f64| f_hz * (1.0 + side * d);
        let (near, away) = (magnitude(at(close)), magnitude(at(far)));
        if order > 0 {
            // |T| ~ 1/d: a factor of 1e3 over three decades, and more for a double root.
            near > 10.0 * away || near.is_infinite()
        } else {
            near < 0.1 * away || near == 0.0
        }
    })
}

/// The relative distance from `f_hz` to the nearest other root (by damped frequency) in
/// `roots`, or 1.
pub(crate) fn gap_to_others(f_hz: f64, roots: impl Iterator<Item = c64>) -> f64 {
    roots
        .map(|s| s.im.abs() / TAU)
        .map(|g| (g - f_hz).abs() / f_hz.max(f64::MIN_POSITIVE))
        .filter(|&d| d > COINCIDENT)
        .fold(1.0, f64::min)
}

/// The refined peaks and notches of one channel over `frequency_hz` (increasing).
///
/// For models of at most [`SEED_LIMIT`] free coordinates the poles and zeros are known:
/// every undamped pole (zero) inside the grid is a peak of unbounded `|T|` (a notch of
/// `T = 0`) at its exact frequency, whether or not it falls on a sample; and the damped
/// frequency of every other oscillatory pole and zero is added as a sample, so a
/// resonance or an antiresonance narrower than the grid spacing is not missed. (Each is
/// added a hair above the root, `1e-9` relative.)
pub fn channel_extrema(
    model: &Model,
    output: usize,
    input: usize,
    frequency_hz: &[f64],
) -> Result<Vec<Extremum>, FrfError> {
    let roots = ChannelRoots::of(model, output, input);
    channel_extrema_seeded(model, output, input, frequency_hz, &roots)
}

/// [`channel_extrema`] with the poles and zeros given, for a caller that has computed
/// them already.
pub fn channel_extrema_seeded(
    model: &Model,
    output: usize,
    input: usize,
    frequency_hz: &[f64],
    roots: &ChannelRoots,
) -> Result<Vec<Extremum>, FrfError> {
    let mut channel = ChannelResponse::new(model, output, input)?;
    Ok(channel.extrema(frequency_hz, roots))
}

/// The refined extrema of `magnitude` (a function of the frequency in Hz) over
/// `frequency_hz` (increasing), with the channel's poles and zeros: see
/// [`channel_extrema`].
pub fn extrema_with_roots(
    frequency_hz: &[f64],
    roots: &ChannelRoots,
    magnitude: impl FnMut(f64) -> f64,
) -> Vec<Extremum> {
    extrema_sampled(frequency_hz, roots, &mut Exact(magnitude))
}

/// [`extrema_with_roots`] on a [`Sampler`]. The grid is sampled roughly where the sampler
/// can (each sample an interval `|T| (1 +- bound)` holding the exact magnitude); a sample
/// that may be an extremum for some values in those intervals has itself and its two
/// neighbours evaluated exactly. Every other sample is then not an extremum for the
/// exact values either (they lie in the intervals), and every candidate is decided on
/// exact values, so the extrema, and their refinement (which reads only a candidate's
/// and its neighbours' samples), are those of the all-exact scan.
fn extrema_sampled(
    frequency_hz: &[f64],
    roots: &ChannelRoots,
    sampler: &mut impl Sampler,
) -> Vec<Extremum> {
    let (Some(&lo), Some(&hi)) = (frequency_hz.first(), frequency_hz.last()) else {
        return Vec::new();
    };
    let mut magnitude = |f: f64| sampler.exact(f);
    let axis: Vec<AxisRoot> = roots
        .axis(lo, hi)
        .into_iter()
        .filter(|a| {
            let gap = gap_to_others(a.frequency_hz, roots.all());
            confirmed(a.frequency_hz, a.order(), gap, &mut magnitude)
        })
        .collect();
    let mut grid = seeded_grid(frequency_hz, roots.all());
    // No sample sits on a root of the axis (the response is NaN, 0 or rounding there);
    // the roots that do not cancel are samples of their own.
    grid.retain(|&f| {
        !axis
            .iter()
            .any(|a| (f - a.frequency_hz).abs() <= COINCIDENT * a.frequency_hz)
    });
    // (frequency, magnitude, fixed, relative half-width of the interval: 0 when exact)
    let mut samples: Vec<(f64, f64, bool, f64)> = Vec::with_capacity(grid.len() + axis.len());
    for pair in grid.chunks(2) {
        let rough = match *pair {
            [a, b] => sampler.rough_pair([a, b]),
            [a] => [sampler.rough(a), None],
            _ => [None, None],
        };
        for (&f, r) in pair.iter().zip(rough) {
            samples.push(match r {
                Some((m, bound)) if m.is_finite() && m > 0.0 && bound <= ROUGH_TOL => {
                    // The exact evaluation is itself within the refinement's target of
                    // the exact response: the interval holds it too.
                    (f, m, false, 2.0 * bound + 4.0 * crate::frf::ACCURACY_TARGET)
                }
                _ => (f, sampler.exact(f), false, 0.0),
            });
        }
    }
    for a in axis.iter().filter(|a| a.order() != 0) {
        let value = if a.order() > 0 { f64::INFINITY } else { 0.0 };
        samples.push((a.frequency_hz, value, true, 0.0));
    }
    samples.sort_by(|a, b| a.0.total_cmp(&b.0));
    let n = samples.len();
    let interval = |s: &(f64, f64, bool, f64)| (s.1 * (1.0 - s.3), s.1 * (1.0 + s.3));
    for i in 1..n.saturating_sub(1) {
        if samples[i].2 || samples[i - 1..=i + 1].iter().all(|s| s.3 == 0.0) {
            continue;
        }
        let (a, b, c) = (
            interval(&samples[i - 1]),
            interval(&samples[i]),
            interval(&samples[i + 1]),
        );
        let peak = b.1 > a.0 && b.1 >= c.0;
        let notch = b.0 < a.1 && b.0 <= c.1;
        if peak || notch {
            for s in &mut samples[i - 1..=i + 1] {
                if s.3 != 0.0 {
                    *s = (s.0, sampler.exact(s.0), false, 0.0);
                }
            }
        }
    }
    let f: Vec<f64> = samples.iter().map(|s| s.0).collect();
    let m: Vec<f64> = samples.iter().map(|s| s.1).collect();
    let fixed: Vec<bool> = samples.iter().map(|s| s.2).collect();
    let guess = (roots.poles.is_none(), roots.zeros.is_none());
    refine(&f, &m, &fixed, guess, |f| sampler.exact(f))
}

/// The poles and the channel's zeros (rad/s) as one list, poles first: see
/// [`ChannelRoots::of`].
pub fn seed_roots(model: &Model, output: usize, input: usize) -> Vec<c64> {
    ChannelRoots::of(model, output, input).all().collect()
}

/// `frequency_hz` with the damped frequency of every oscillatory root inside it (a hair
/// above it).
fn seeded_grid(frequency_hz: &[f64], roots: impl Iterator<Item = c64>) -> Vec<f64> {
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
    fn refines_next_to_a_sample_at_0_hz() {
        // A linear grid from 0 Hz: the refinement between 0 and 1.2 is in f, not ln f.
        let f = [0.0, 0.9, 1.2, 2.0];
        let m: Vec<f64> = f.iter().map(|&r| sdof(r)).collect();
        let peaks = refined_extrema(&f, &m, sdof);
        assert_eq!(peaks.len(), 1);
        let exact = (1.0f64 - 0.005).sqrt();
        assert!(
            (peaks[0].frequency_hz / exact - 1.0).abs() < 1e-7,
            "{peaks:?}"
        );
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
        let file = qcar_syntax::parse(&src, qcar_syntax::FileId::MAIN)
            .into_result()
            .unwrap();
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
        let seeded = seeded_grid(&grid, seed_roots(&model, 0, 0).into_iter());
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
        let file = qcar_syntax::parse(src, qcar_syntax::FileId::MAIN)
            .into_result()
            .unwrap();
        let model = qcar_model::compile(&file, &Default::default()).unwrap();
        let grid: Vec<f64> = (0..9).map(|k| 0.1 * 2f64.powi(k)).collect();
        let seeded = channel_extrema(&model, 0, 0, &grid).unwrap();
        let mut channel = ChannelResponse::new(&model, 0, 0).unwrap();
        let samples: Vec<f64> = grid.iter().map(|&f| channel.magnitude(f)).collect();
        let unseeded = refined_extrema(&grid, &samples, |f| channel.magnitude(f));
        assert!(seeded.len() > unseeded.len(), "{seeded:?} vs {unseeded:?}");
    }
}

/// `|T|` of a rough response and its bound: `sqrt(re^2 + im^2)` in place of libm's
/// `hypot` (a twentieth of a study's time), which errs by at most two ulps where no
/// square can over- or underflow, so the bound grows by four ulps to cover it.
fn rough_modulus((t, bound): (c64, f64)) -> (f64, f64) {
    (crate::frf::modulus(t), bound + 4.0 * f64::EPSILON)
}
