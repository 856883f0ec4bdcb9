//! Ride on a random road: ISO 8608 road spectra, the response PSD of every output, and its
//! RMS over a band by adaptive Gauss-Kronrod integration.
//!
//! The road: a one-sided spatial displacement PSD `Gd(n) = Gd(n0) (n / n0)^-w` (m^3, `n`
//! in cycles/m, `n0` = 0.1 cycle/m). At speed `v` the road under a wheel is a temporal
//! signal with one-sided PSD `G(f) = Gd(f / v) / v` (m^2/Hz). Every independent
//! displacement input of the model is driven by this spectrum, the inputs uncorrelated
//! with each other (left and right tracks); a delayed input (`delay(road_f, T)`) is the same
//! road, fully correlated with its source, and its path is already part of the source's
//! response. Force inputs are not driven. The response PSD of output `o` is
//! `S_o(f) = |W(f)|^2 G(f) sum_i |H_oi(f)|^2` with an optional frequency weighting `W`.
//!
//! The integral `int S_o(f) df` is computed on the whole band at once for every output
//! (one solve of the network per abscissa): the band is first split at every pole's
//! natural frequency and at its half-power points (`f_n (1 +- zeta)`), and in pieces no
//! wider than a quarter decade, then the piece with the largest error estimate is halved
//! until every output's estimated relative error is below [`RIDE_RTOL`]. Pieces are
//! integrated over `ln f` (an integrand that varies like a power of `f` is smooth there);
//! a band to 0 Hz integrates its first piece over `f`, a band to infinity its last over
//! `1/f`.
//!
//! QUADPACK is the reference for this scheme; no maintained Rust crate offers a
//! vector-valued adaptive Gauss-Kronrod integrator with initial breakpoints, so the
//! 40 lines are here.

use crate::eigen::poles;
use crate::frf::{FrfError, SweepSystem};
use faer::c64;
use qcar_model::{InputKind, Model};
use std::collections::BinaryHeap;
use std::f64::consts::TAU;

/// The reference spatial frequency of ISO 8608 road spectra, cycles/m.
pub const N0_CYCLES_PER_M: f64 = 0.1;

/// The relative accuracy of a ride RMS (each output's mean square).
pub const RIDE_RTOL: f64 = 1e-9;

/// The most pieces the integration may split a band into.
const MAX_PIECES: usize = 20_000;

/// A road's displacement spectrum (ISO 8608).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Road {
    /// The ISO 8608 class letter, when the road is one of the classes' geometric means.
    pub class: Option<char>,
    /// `Gd(n0)`, m^3 (m^2 per cycle/m).
    pub gd0_m3: f64,
    /// The waviness `w`: `Gd(n) ~ n^-w`.
    pub waviness: f64,
}

impl Road {
    /// ISO 8608 class A..H: the geometric mean `Gd(n0) = 16e-6 * 4^k` m^3, `k` = 0 for A to
    /// 7 for H, with waviness 2.
    pub fn class(letter: char) -> Option<Road> {
        let k = "ABCDEFGH".find(letter.to_ascii_uppercase())?;
        Some(Road {
            class: Some(letter.to_ascii_uppercase()),
            gd0_m3: 16e-6 * 4f64.powi(k as i32),
            waviness: 2.0,
        })
    }

    /// The spatial one-sided PSD `Gd(n)`, m^3, at `n` cycles/m.
    pub fn spatial_psd(&self, n_cycles_per_m: f64) -> f64 {
        self.gd0_m3 * (n_cycles_per_m / N0_CYCLES_PER_M).powf(-self.waviness)
    }

    /// The temporal one-sided PSD `Gd(f / v) / v`, m^2/Hz, at `f` Hz and speed `v` m/s.
    pub fn temporal_psd(&self, frequency_hz: f64, speed_m_s: f64) -> f64 {
        self.spatial_psd(frequency_hz / speed_m_s) / speed_m_s
    }
}

/// Why a ride RMS could not be computed.
#[derive(Debug, Clone, PartialEq)]
pub enum RideError {
    Frf(String),
    /// The model has no displacement input for the road to drive.
    NoRoadInput,
    /// The network is singular at a frequency of the band (an undamped resonance).
    Singular {
        frequency_hz: f64,
    },
    /// The integral does not settle: the PSD of `output` does not decay at an end of the
    /// band that reaches 0 Hz or infinity, or it is not integrable.
    Diverges {
        output: String,
        towards: &'static str,
    },
    /// The mean square of `output` on a finite band passes the largest double (a model
    /// in units some 1e150 times SI).
    Overflow {
        output: String,
    },
    /// The integration did not reach its accuracy within [`MAX_PIECES`] pieces.
    Inaccurate {
        output: String,
        relative_error: f64,
    },
}

impl std::fmt::Display for RideError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RideError::Frf(m) => f.write_str(m),
            RideError::NoRoadInput => f.write_str(
                "the model has no displacement input for the road to drive (a road moves an `input`; a `force` is not driven)",
            ),
            RideError::Singular { frequency_hz } => write!(
                f,
                "the network is singular at {frequency_hz:.6e} Hz in the band (an undamped resonance): its response PSD has no finite integral there"
            ),
            RideError::Diverges { output, towards } => write!(
                f,
                "the mean square of `{output}` does not converge towards {towards}: its PSD does not decay there; give a band with --band LO..HI"
            ),
            RideError::Overflow { output } => write!(
                f,
                "the mean square of `{output}` passes the largest double (1.8e308) on this band: its values are too large for double precision; write the model in smaller units"
            ),
            RideError::Inaccurate {
                output,
                relative_error,
            } => write!(
                f,
                "the RMS of `{output}` reached only a relative accuracy of {relative_error:.1e} (the integration's limit of {MAX_PIECES} pieces)"
            ),
        }
    }
}

impl From<FrfError> for RideError {
    fn from(e: FrfError) -> Self {
        RideError::Frf(e.to_string())
    }
}

/// One output's ride result.
#[derive(Debug, Clone, PartialEq)]
pub struct RideRms {
    /// The output (an index into `Model::outputs`).
    pub output: usize,
    /// The RMS, in the output's SI unit.
    pub rms: f64,
    /// The estimated relative error of the mean square.
    pub relative_error: f64,
}

/// A frequency weighting's gain `|W(f)|` as a function of Hz.
pub type Gain<'a> = &'a (dyn Fn(f64) -> f64 + Sync);

/// What to integrate: outputs (indices into `Model::outputs`) with optional weightings.
pub struct RideRequest<'a> {
    pub outputs: Vec<(usize, Option<Gain<'a>>)>,
}

impl std::fmt::Debug for RideRequest<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let list: Vec<(usize, bool)> = self
            .outputs
            .iter()
            .map(|(o, w)| (*o, w.is_some()))
            .collect();
        f.debug_struct("RideRequest")
            .field("outputs", &list)
            .finish()
    }
}

/// The response PSDs of the model's outputs on a road: for each output (as
/// `Model::outputs`), `sum_i |H_oi(f)|^2 G(f)` over the independent displacement inputs,
/// in (SI unit)^2/Hz. `None` where the network is singular.
pub struct RidePsd<'m> {
    system: SweepSystem<'m>,
    road: Road,
    speed_m_s: f64,
    /// The independent inputs the road drives (indices into `Model::inputs`).
    driven: Vec<usize>,
    n_inputs: usize,
    n_outputs: usize,
}

impl std::fmt::Debug for RidePsd<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RidePsd")
            .field("road", &self.road)
            .field("speed_m_s", &self.speed_m_s)
            .field("driven", &self.driven)
            .finish_non_exhaustive()
    }
}

impl<'m> RidePsd<'m> {
    pub fn new(model: &'m Model, road: Road, speed_m_s: f64) -> Result<Self, RideError> {
        let driven: Vec<usize> = model
            .inputs
            .iter()
            .enumerate()
            .filter(|(_, i)| matches!(i.kind, InputKind::Displacement { .. }))
            .map(|(k, _)| k)
            .collect();
        if driven.is_empty() {
            return Err(RideError::NoRoadInput);
        }
        Ok(RidePsd {
            system: SweepSystem::new(model)?,
            road,
            speed_m_s,
            driven,
            n_inputs: model.inputs.len(),
            n_outputs: model.outputs.len(),
        })
    }

    /// The inputs the road drives (indices into `Model::inputs`).
    pub fn driven(&self) -> &[usize] {
        &self.driven
    }

    /// Every output's PSD at `frequency_hz` into `out` (length: the number of outputs);
    /// `false` where the network is singular.
    fn psd_into(&self, frequency_hz: f64, ws: &mut Workspace, out: &mut [f64]) -> bool {
        let omega = TAU * frequency_hz;
        if !self
            .system
            .responses_into(omega, &mut ws.sweep, &mut ws.responses)
        {
            return false;
        }
        let g = if frequency_hz > 0.0 {
            self.road.temporal_psd(frequency_hz, self.speed_m_s)
        } else {
            // `G(0)` is infinite for any waviness > 0; the product with a response that
            // vanishes at 0 Hz is taken as its limit 0 (the integrand is never evaluated
            // exactly at 0 by the integration, which uses open rules).
            0.0
        };
        // `(|H| sqrt(G))^2`, not `|H|^2 G`: a force of a model in large units squares past
        // the largest double before the road's small PSD would bring it back.
        let root_g = g.sqrt();
        for (o, v) in out.iter_mut().enumerate() {
            let row = &ws.responses[o * self.n_inputs..(o + 1) * self.n_inputs];
            *v = self
                .driven
                .iter()
                .map(|&i| {
                    let a = row[i].norm() * root_g;
                    a * a
                })
                .sum();
        }
        true
    }

    /// Every output's PSD at each frequency (Hz): `psd[f][o]`; `None` where singular.
    pub fn psd(&self, frequencies_hz: &[f64]) -> Vec<Option<Vec<f64>>> {
        let mut ws = self.workspace();
        frequencies_hz
            .iter()
            .map(|&f| {
                let mut out = vec![0.0; self.n_outputs];
                self.psd_into(f, &mut ws, &mut out).then_some(out)
            })
            .collect()
    }

    fn workspace(&self) -> Workspace {
        Workspace {
            sweep: self.system.workspace(),
            responses: vec![c64::new(0.0, 0.0); self.system.n_responses()],
        }
    }
}

struct Workspace {
    sweep: crate::frf::SweepWorkspace,
    responses: Vec<c64>,
}

/// The RMS of each requested output on `road` at `speed_m_s` over `band_hz` (`lo` may be
/// 0 and `hi` infinite).
pub fn ride_rms(
    model: &Model,
    road: Road,
    speed_m_s: f64,
    band_hz: (f64, f64),
    request: &RideRequest<'_>,
) -> Result<Vec<RideRms>, RideError> {
    let psd = RidePsd::new(model, road, speed_m_s)?;
    let breaks = breakpoints(model, band_hz);
    let n = request.outputs.len();
    let mut ws = psd.workspace();
    let mut all = vec![0.0; model.outputs.len()];
    let mut singular = None;
    // The integrand on the piece's own variable: the weighted PSDs of the requested
    // outputs times the Jacobian.
    let mut eval = |f: f64, jac: f64, out: &mut [f64]| {
        if !psd.psd_into(f, &mut ws, &mut all) {
            singular.get_or_insert(f);
            out.fill(0.0);
            return;
        }
        for (v, (o, w)) in out.iter_mut().zip(&request.outputs) {
            let gain = w.map_or(1.0, |w| w(f));
            *v = all[*o] * gain * gain * jac;
        }
    };
    let mut heap = BinaryHeap::new();
    for w in breaks.windows(2) {
        let map = if w[0] == 0.0 {
            Map::Linear
        } else if w[1].is_infinite() {
            Map::Reciprocal
        } else {
            Map::Log
        };
        heap.push(Piece::of_band(map, w[0], w[1], n, &mut eval));
    }
    // Halve the piece whose error weighs most against its outputs' totals until every
    // output's summed error is within the tolerance.
    loop {
        let (mut total, mut error) = (vec![0.0; n], vec![0.0; n]);
        for p in heap.iter() {
            for k in 0..n {
                total[k] += p.value[k];
                error[k] += p.error[k];
            }
        }
        let done = (0..n).all(|k| error[k] <= RIDE_RTOL * total[k].abs());
        if done || heap.len() >= MAX_PIECES || (0..n).any(|k| !total[k].is_finite()) {
            break;
        }
        // Re-key by relative contribution (the totals move as pieces split).
        let mut pieces: Vec<Piece> = heap.into_vec();
        for p in &mut pieces {
            p.key = (0..n)
                .map(|k| p.error[k] / total[k].abs().max(f64::MIN_POSITIVE))
                .fold(0.0, f64::max);
        }
        heap = BinaryHeap::from(pieces);
        // Split the worst pieces in a batch (an eighth of them, at least one) before
        // summing again.
        let batch = (heap.len() / 8).max(1);
        for _ in 0..batch {
            let Some(worst) = heap.pop() else { break };
            for p in worst.split(n, &mut eval) {
                heap.push(p);
            }
        }
    }
    if let Some(frequency_hz) = singular {
        return Err(RideError::Singular { frequency_hz });
    }
    let (mut total, mut error) = (vec![0.0; n], vec![0.0; n]);
    let mut ends = vec![(0.0f64, 0.0f64); n];
    for p in heap.iter() {
        for k in 0..n {
            total[k] += p.value[k];
            error[k] += p.error[k];
            if p.map != Map::Log {
                ends[k].0 += p.value[k];
                ends[k].1 += p.error[k];
            }
        }
    }
    let mut out = Vec::with_capacity(n);
    for (k, (o, _)) in request.outputs.iter().enumerate() {
        let name = model.outputs[*o].name.clone();
        if !total[k].is_finite() && band_hz.0 > 0.0 && band_hz.1.is_finite() {
            return Err(RideError::Overflow { output: name });
        }
        if !total[k].is_finite() {
            return Err(RideError::Diverges {
                output: name,
                towards: if band_hz.0 == 0.0 {
                    "0 Hz"
                } else {
                    "infinite frequency"
                },
            });
        }
        let rel = if total[k] > 0.0 {
            error[k] / total[k]
        } else {
            0.0
        };
        if rel > RIDE_RTOL * 10.0 {
            // Most of the error in the pieces that reach 0 Hz or infinity: the integral
            // does not settle there.
            if ends[k].1 > 0.5 * error[k] && (band_hz.0 == 0.0 || band_hz.1.is_infinite()) {
                let towards = if band_hz.1.is_infinite() {
                    "infinite frequency"
                } else {
                    "0 Hz"
                };
                return Err(RideError::Diverges {
                    output: name,
                    towards,
                });
            }
            return Err(RideError::Inaccurate {
                output: name,
                relative_error: rel,
            });
        }
        out.push(RideRms {
            output: *o,
            rms: total[k].max(0.0).sqrt(),
            relative_error: rel,
        });
    }
    Ok(out)
}

/// The first pieces of a band: its ends, every pole's natural frequency and half-power
/// points inside it, and points a quarter decade apart.
fn breakpoints(model: &Model, (lo, hi): (f64, f64)) -> Vec<f64> {
    let mut points = vec![lo, hi];
    if model.n_free <= crate::DENSE_EIGEN_LIMIT
        && let Ok(poles) = poles(model)
    {
        for p in poles {
            let fn_hz = p.natural_frequency_hz();
            let zeta = if p.lambda.norm() > 0.0 {
                (-p.lambda.re / p.lambda.norm()).clamp(0.0, 1.0)
            } else {
                0.0
            };
            for f in [fn_hz, fn_hz * (1.0 - zeta), fn_hz * (1.0 + zeta)] {
                if f.is_finite() && f > lo && f < hi {
                    points.push(f);
                }
            }
        }
    }
    // Quarter decades between the finite, positive ends (around 1 Hz up to the poles
    // when the band reaches 0 or infinity).
    let first = if lo > 0.0 {
        lo
    } else {
        points
            .iter()
            .copied()
            .filter(|&f| f > 0.0 && f.is_finite())
            .fold(f64::INFINITY, f64::min)
            .min(1.0)
            * 0.1
    };
    let last = if hi.is_finite() {
        hi
    } else {
        points
            .iter()
            .copied()
            .filter(|f| f.is_finite())
            .fold(1.0, f64::max)
            * 10.0
    };
    if first < last && first > 0.0 {
        let steps = (4.0 * (last / first).log10()).ceil().clamp(1.0, 400.0) as usize;
        for k in 0..=steps {
            let f = first * (last / first).powf(k as f64 / steps as f64);
            if f > lo && f < hi {
                points.push(f);
            }
        }
    }
    points.sort_by(f64::total_cmp);
    points.dedup_by(|a, b| (*a - *b).abs() <= 1e-12 * b.abs());
    points
}

/// The variable a piece is integrated over.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Map {
    /// `f` itself (a piece from 0 Hz).
    Linear,
    /// `u = ln f`: `df = f du`.
    Log,
    /// `t = lo / f` on (0, 1] (a piece to infinity): `df = lo / t^2 dt`.
    Reciprocal,
}

/// The integrand: `(f Hz, Jacobian, out)`.
type Eval<'e> = dyn FnMut(f64, f64, &mut [f64]) + 'e;

#[derive(Debug)]
struct Piece {
    map: Map,
    /// The ends in the piece's own variable.
    a: f64,
    b: f64,
    /// `Map::Reciprocal`: the frequency at `t = 1`.
    scale: f64,
    value: Vec<f64>,
    error: Vec<f64>,
    /// The largest error (weighted by the outputs' totals when split): the heap's key.
    key: f64,
}

impl PartialEq for Piece {
    fn eq(&self, other: &Self) -> bool {
        self.key == other.key
    }
}
impl Eq for Piece {}
impl PartialOrd for Piece {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Piece {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.key.total_cmp(&other.key)
    }
}

/// QUADPACK's 15-point Kronrod abscissae (on [-1, 1], the positive half, the centre last)
/// and weights, and the embedded 7-point Gauss weights (of abscissae 1, 3, 5, 7).
const XGK: [f64; 8] = [
    0.991_455_371_120_812_6,
    0.949_107_912_342_758_5,
    0.864_864_423_359_769_1,
    0.741_531_185_599_394_4,
    0.586_087_235_467_691_1,
    0.405_845_151_377_397_2,
    0.207_784_955_007_898_5,
    0.0,
];
const WGK: [f64; 8] = [
    0.022_935_322_010_529_22,
    0.063_092_092_629_978_55,
    0.104_790_010_322_250_2,
    0.140_653_259_715_525_9,
    0.169_004_726_639_267_9,
    0.190_350_578_064_785_4,
    0.204_432_940_075_298_9,
    0.209_482_141_084_727_8,
];
const WG: [f64; 4] = [
    0.129_484_966_168_869_7,
    0.279_705_391_489_276_7,
    0.381_830_050_505_118_9,
    0.417_959_183_673_469_4,
];

impl Piece {
    /// The piece of the band from `lo` to `hi` Hz in the variable `map` says.
    fn of_band(map: Map, lo: f64, hi: f64, n: usize, eval: &mut Eval<'_>) -> Piece {
        match map {
            Map::Linear => Piece::new(map, lo, hi, 0.0, n, eval),
            Map::Log => Piece::new(map, lo.ln(), hi.ln(), 0.0, n, eval),
            // `t = lo / f`: from t = 0 (f = inf) to 1 (f = lo).
            Map::Reciprocal => Piece::new(map, 0.0, 1.0, lo, n, eval),
        }
    }

    /// The piece from `a` to `b` in its own variable, by the 15-point Kronrod rule, with
    /// the difference from the embedded 7-point Gauss rule as its error estimate.
    fn new(map: Map, a: f64, b: f64, scale: f64, n: usize, eval: &mut Eval<'_>) -> Piece {
        let (centre, half) = (0.5 * (a + b), 0.5 * (b - a));
        let mut kronrod = vec![0.0; n];
        let mut gauss = vec![0.0; n];
        let mut values = vec![0.0; n];
        for (j, (&x, &wk)) in XGK.iter().zip(&WGK).enumerate() {
            let signs: &[f64] = if x == 0.0 { &[1.0] } else { &[-1.0, 1.0] };
            for &sign in signs {
                let u = centre + sign * half * x;
                let (f, jac) = match map {
                    Map::Linear => (u, 1.0),
                    Map::Log => {
                        let f = u.exp();
                        (f, f)
                    }
                    Map::Reciprocal => (scale / u, scale / (u * u)),
                };
                eval(f, jac, &mut values);
                for k in 0..n {
                    kronrod[k] += wk * values[k];
                    if j % 2 == 1 {
                        gauss[k] += WG[j / 2] * values[k];
                    }
                }
            }
        }
        let mut key = 0.0f64;
        let mut error = vec![0.0; n];
        for k in 0..n {
            kronrod[k] *= half;
            gauss[k] *= half;
            error[k] = (kronrod[k] - gauss[k]).abs();
            if !kronrod[k].is_finite() {
                error[k] = f64::INFINITY;
            }
            key = key.max(error[k]);
        }
        Piece {
            map,
            a,
            b,
            scale,
            value: kronrod,
            error,
            key,
        }
    }

    fn split(&self, n: usize, eval: &mut Eval<'_>) -> [Piece; 2] {
        let m = 0.5 * (self.a + self.b);
        [
            Piece::new(self.map, self.a, m, self.scale, n, eval),
            Piece::new(self.map, m, self.b, self.scale, n, eval),
        ]
    }
}
