//! `qcar sweep --param NAME=VALUES`: a parameter study. Each value compiles the model
//! anew and reports the channel's peaks and notches in a band, the largest response in
//! the low-frequency band, the zeros and the poles. Values run in parallel (rayon) and
//! come out in order; `--shard K/N` runs one contiguous block of them, so a study splits
//! across the array jobs of a batch scheduler.
//!
//! `--metric ride` adds the RMS of outputs on a random road (`--road`, `--speed`,
//! `--ride-band`, `--weight`), computed as `qcar ride` does (crate::ride::rows_at). The
//! model's param `speed` takes `--speed`, for every metric; a study of the param `speed`
//! itself drives the road at each value.

use crate::emit::Format;
use crate::frf::{pick_channel, sweep_from_args};
use crate::load::{Project, Setting};
use crate::quantity;
use crate::ride::{RideRow, RoadCase, output_unit, rows_at};
use crate::text::{num, quantity as with_unit, table};
use crate::{ChannelArgs, Failure, Metric, StudyArgs};
use qcar::analysis::{
    ChannelResponse, ChannelRoots, EigenError, EigenSystem, Extremum, ExtremumKind, SEED_LIMIT,
    oscillatory_hz, poles, zeros,
};
use qcar::model::Model;
use qcar::model::units::Dim;
use rayon::prelude::*;

/// One value of the study and what it gave.
struct Row {
    index: usize,
    /// The param's SI value.
    value: f64,
    /// The value as the table shows it, with its unit.
    shown: String,
    low_peak: Option<Extremum>,
    max: Option<Extremum>,
    peaks: Vec<Extremum>,
    notches: Vec<Extremum>,
    zeros_hz: Result<Vec<f64>, String>,
    /// (natural frequency [Hz], damping ratio).
    poles: Result<Vec<(f64, f64)>, String>,
    /// `ride`: one row per output.
    ride: Vec<RideRow>,
}

impl Row {
    /// A value with no FRF metric (a study of `ride` alone).
    fn bare(index: usize, value: f64, shown: String) -> Row {
        Row {
            index,
            value,
            shown,
            low_peak: None,
            max: None,
            peaks: Vec::new(),
            notches: Vec::new(),
            zeros_hz: Ok(Vec::new()),
            poles: Ok(Vec::new()),
            ride: Vec::new(),
        }
    }
}

/// `--metric ride`: the road case and which outputs.
struct RideStudy {
    case: RoadCase,
    /// `--speed` in m/s; `None` when the study's param is `speed`.
    speed: Option<f64>,
    /// Output names (checked), in the model's order.
    outputs: Vec<String>,
    /// Their units and weightings, for headers.
    columns: Vec<(String, String, Option<qcar::analysis::iso2631::Weighting>)>,
}

impl RideStudy {
    fn new(
        args: &StudyArgs,
        base: &Model,
        param: &str,
        sweep_band: (f64, f64),
    ) -> Result<RideStudy, Failure> {
        let road = args.road.as_deref().ok_or_else(|| {
            Failure::Usage(
                "--metric ride needs --road (an ISO 8608 class A..H, or Gd(n0) in m^3 such as 64e-6m^3)"
                    .to_string(),
            )
        })?;
        let mut case = RoadCase::without_speeds(
            road,
            args.waviness,
            args.ride_band.as_deref(),
            "--ride-band",
            &args.weight,
        )?;
        case.band_hz.get_or_insert(sweep_band);
        let speed = match (&args.speed, param == "speed") {
            (Some(text), false) => Some(RoadCase::one_speed(text)?),
            (None, true) => None,
            (Some(text), true) => {
                return Err(Failure::Usage(format!(
                    "--speed {text}: the study's param is `speed`, whose values are the speeds; leave out --speed"
                )));
            }
            (None, false) => {
                return Err(Failure::Usage(
                    "--metric ride needs --speed (one speed, e.g. 20m/s), or a study of the param `speed`"
                        .to_string(),
                ));
            }
        };
        crate::ride::check_road_input(base)?;
        crate::frf::check_outputs(base, &args.output)?;
        case.check_weights(base)?;
        let outputs: Vec<String> = base
            .outputs
            .iter()
            .filter(|o| args.output.is_empty() || args.output.contains(&o.name))
            .map(|o| o.name.clone())
            .collect();
        let columns = base
            .outputs
            .iter()
            .filter(|o| outputs.contains(&o.name))
            .map(|o| {
                Ok((
                    o.name.clone(),
                    output_unit(base, &o.kind),
                    case.weighting(base, &o.name)?,
                ))
            })
            .collect::<Result<_, Failure>>()?;
        Ok(RideStudy {
            case,
            speed,
            outputs,
            columns,
        })
    }

    /// The speed of one value of the study, m/s.
    fn speed_of(&self, model: &Model, shown: &str) -> Result<f64, Failure> {
        if let Some(v) = self.speed {
            return Ok(v);
        }
        let p = model.param("speed").ok_or_else(|| {
            Failure::Usage("--param speed: the model has no param `speed`".to_string())
        })?;
        if !(p.value.is_finite() && p.value > 0.0) {
            return Err(Failure::Usage(format!(
                "--param speed = {shown}: a speed is positive"
            )));
        }
        Ok(p.value)
    }
}

pub fn run(args: &StudyArgs) -> Result<(), Failure> {
    let format = args
        .out
        .format("sweep", &[Format::Table, Format::Csv, Format::Json])?;
    let project = Project::from_args(&args.model)?;
    let loaded = project.load()?;
    let inputs = loaded.sources.paths();
    args.out.refuse_inputs(&inputs)?;
    let base = loaded.model;
    let study = parse_values(&args.param)?;
    let name = study.name.clone();
    let all = study.values.len();
    let shard = args
        .shard
        .as_deref()
        .map(crate::shard::Shard::from_arg)
        .transpose()?;
    let (first, last) = shard.map_or((0, all), |s| s.range(all));
    // A value the override refuses is a usage error at `--param`, before any work.
    study.check(&project)?;
    let sweep = sweep_from_args(&base, &args.sweep)?;
    let grid = sweep.frequencies_hz();
    let band = args.band.unwrap_or((sweep.from_hz, sweep.to_hz));
    let metrics: Vec<Metric> = if args.metric.is_empty() {
        vec![
            Metric::LowPeak,
            Metric::Max,
            Metric::Peaks,
            Metric::Notches,
            Metric::Zeros,
            Metric::Poles,
        ]
    } else {
        args.metric.clone()
    };
    let wants = |m: Metric| metrics.contains(&m);
    let frf_wanted = metrics.iter().any(|&m| m != Metric::Ride);
    let ride = if wants(Metric::Ride) {
        Some(RideStudy::new(
            args,
            &base,
            &name,
            (sweep.from_hz, sweep.to_hz),
        )?)
    } else {
        for (flag, given) in [
            ("--road", args.road.is_some()),
            ("--speed", args.speed.is_some()),
            ("--waviness", args.waviness.is_some()),
            ("--ride-band", args.ride_band.is_some()),
            ("--weight", !args.weight.is_empty()),
        ] {
            if given {
                return Err(Failure::Usage(format!(
                    "{flag} goes with --metric ride (e.g. --metric ride or --metric max,ride)"
                )));
            }
        }
        None
    };
    let channel = if frf_wanted {
        if args.output.len() > 1 {
            return Err(Failure::Usage(format!(
                "--output {}: low-peak, max, peaks, notches, zeros and poles take one output; several go with --metric ride alone",
                args.output.join(" --output ")
            )));
        }
        let channel = ChannelArgs {
            output: args.output.first().cloned(),
            input: args.input.clone(),
        };
        Some(pick_channel(&base, &channel)?)
    } else {
        None
    };
    // The model's param `speed` takes `--speed` (not when the study sets it).
    let speed_setting = ride
        .as_ref()
        .and_then(|r| r.speed)
        .filter(|_| base.param("speed").is_some())
        .map(crate::ride::speed_setting);

    // A study of more than a few values shows its progress, on a terminal only.
    let bar = crate::frf::progress_bar(last - first >= 8, last - first, &name, "values");
    let rows: Vec<Row> = (first..last)
        .into_par_iter()
        .map(|index| -> Result<Row, Failure> {
            let given = &study.values[index];
            let mut settings = vec![study.setting(index)];
            settings.extend(speed_setting.clone());
            let model = project.compile(&settings, false)?.model;
            // The value the model took; a component's param (`tire.k`) is not in the
            // model's list, and then the value is the range's or the list's constant.
            let param = model.param(&name).map(|p| (p.value, p.dim));
            let constant = || {
                quantity::parse_quantity(&given.text)
                    .ok()
                    .map(|g| (g.quantity.value, g.quantity.dim))
            };
            let (value, dim) = param
                .or_else(|| given.si.map(|v| (v, Dim::Free)))
                .or_else(constant)
                .unwrap_or((f64::NAN, Dim::Free));
            let shown = match &given.shown {
                Some(shown) => shown.clone(),
                None if value.is_nan() => given.text.clone(),
                None => with_unit(value, dim),
            };
            let mut row = match channel {
                Some((o, i)) => row(
                    &model,
                    index,
                    (value, shown.clone()),
                    o,
                    i,
                    &grid,
                    band,
                    args.low_band,
                    &wants,
                )?,
                None => Row::bare(index, value, shown.clone()),
            };
            if let Some(r) = &ride {
                let v = r.speed_of(&model, &shown)?;
                row.ride = rows_at(&r.case, &model, &r.outputs, v).map_err(|e| match e {
                    Failure::Numerical(m) => Failure::Numerical(format!(
                        "{name} = {shown}: {}",
                        m.replace("--band LO..HI", "--ride-band LO..HI")
                    )),
                    other => other,
                })?;
            }
            if let Some(bar) = &bar {
                bar.inc(1);
            }
            Ok(row)
        })
        .collect::<Result<_, _>>()?;
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }

    let text = match format {
        Format::Json => json(
            &name,
            crate::emit::header(&base, &args.model.set),
            all,
            &rows,
            &wants,
            ride.as_ref(),
            shard.map(|s| {
                let mut job = format!(
                    "sweep --param {} on {sweep}, band {}..{} Hz, low band {}..{} Hz",
                    args.param, band.0, band.1, args.low_band.0, args.low_band.1
                );
                for set in &args.model.set {
                    job.push_str(&format!(", --set {set}"));
                }
                s.json(all, job)
            }),
        ),
        Format::Csv => csv(&rows, &wants, ride.as_ref(), !args.no_header),
        Format::Table => {
            let mut out = match channel {
                Some((o, i)) => format!(
                    "{}: {} / {}, {name} over {} values",
                    project.label(&base),
                    base.outputs[o].name,
                    base.inputs[i].name,
                    all
                ),
                None => format!("{}: {name} over {} values", project.label(&base), all),
            };
            if let Some(s) = shard {
                out.push_str(&format!(
                    " (shard {}/{}: values {}..{})",
                    s.index,
                    s.count,
                    first + 1,
                    last
                ));
            }
            out.push_str(&format!(
                "\nband {}..{} Hz, low band {}..{} Hz, on {sweep}\n\n",
                num(band.0, 6),
                num(band.1, 6),
                num(args.low_band.0, 6),
                num(args.low_band.1, 6)
            ));
            if let Some(r) = &ride {
                let speed = match r.speed {
                    Some(v) => format!("at {} m/s", num(v, 6)),
                    None => "at each speed".to_string(),
                };
                out.push_str(&format!(
                    "ride: RMS on {}, {speed}, band {}\n\n",
                    crate::ride::road_text(&r.case.road),
                    crate::ride::band_text(r.case.band(&base))
                ));
            }
            out.push_str(&human(&name, &rows, &wants, ride.as_ref()));
            out
        }
    };
    args.out.write(&inputs, &text)
}

#[allow(clippy::too_many_arguments)]
fn row(
    model: &Model,
    index: usize,
    (value, shown): (f64, String),
    o: usize,
    i: usize,
    grid: &[f64],
    band: (f64, f64),
    low_band: (f64, f64),
    wants: &impl Fn(Metric) -> bool,
) -> Result<Row, Failure> {
    // The poles and zeros, computed once: for their metrics and to seed the peak search;
    // both from one reduction of the pencil (an EigenSystem), not one each.
    let seeding = model.n_free <= SEED_LIMIT;
    let want_poles = wants(Metric::Poles) || seeding;
    let want_zeros = wants(Metric::Zeros) || seeding;
    let (pole_list, zero_list) = if model.n_free == 0 || !(want_poles || want_zeros) {
        (
            want_poles.then(|| poles(model)),
            want_zeros.then(|| zeros(model, o, i)),
        )
    } else {
        match EigenSystem::new(model) {
            Ok(mut system) => (
                want_poles.then(|| system.pole_report().map(|r| r.poles)),
                want_zeros.then(|| system.zero_report(o, i).map(|r| r.zeros)),
            ),
            Err(e) => (
                want_poles.then(|| Err(e.clone())),
                want_zeros.then_some(Err(e)),
            ),
        }
    };
    let zero_list = zero_list.map(|z| match z {
        Err(EigenError::IdenticallyZero) => Ok(Vec::new()),
        other => other,
    });
    let mut seeds = ChannelRoots::default();
    if seeding {
        if let Some(Ok(p)) = &pole_list {
            seeds.poles = Some(p.iter().map(|p| p.lambda).collect());
        }
        if let Some(Ok(z)) = &zero_list {
            seeds.zeros = Some(z.iter().map(|z| z.s).collect());
        }
    }
    let numerical = |e: qcar::analysis::FrfError| Failure::Numerical(e.to_string());
    // One channel (one set-up of the sweep system) for the peak search and the band ends.
    let mut channel = ChannelResponse::new(model, o, i).map_err(numerical)?;
    let extrema = channel.extrema(grid, &seeds);
    let mut largest = |b: (f64, f64)| band_max(&extrema, &mut channel, grid, b);
    let in_band = |kind| -> Vec<Extremum> {
        extrema
            .iter()
            .filter(|e| e.kind == kind && (band.0..=band.1).contains(&e.frequency_hz))
            .copied()
            .collect()
    };
    let zeros_hz = match zero_list.filter(|_| wants(Metric::Zeros)) {
        Some(Ok(z)) => {
            let s: Vec<_> = z.iter().map(|z| z.s).collect();
            let mut hz = oscillatory_hz(&s);
            hz.sort_by(f64::total_cmp);
            Ok(hz)
        }
        Some(Err(e)) => Err(e.to_string()),
        None => Ok(Vec::new()),
    };
    let poles = match pole_list.filter(|_| wants(Metric::Poles)) {
        Some(Ok(p)) => {
            let mut list: Vec<(f64, f64)> = p
                .iter()
                .map(|p| (p.natural_frequency_hz(), p.damping_ratio()))
                .collect();
            list.sort_by(|a, b| a.0.total_cmp(&b.0));
            Ok(list)
        }
        Some(Err(e)) => Err(e.to_string()),
        None => Ok(Vec::new()),
    };
    Ok(Row {
        index,
        value,
        shown,
        low_peak: largest(low_band),
        max: largest(band),
        peaks: in_band(ExtremumKind::Peak),
        notches: in_band(ExtremumKind::Notch),
        zeros_hz,
        poles,
        ride: Vec::new(),
    })
}

/// The largest |T| in a band (clipped to the grid): its largest refined peak, or an end
/// of the band when |T| is larger there. A singular peak (an undamped pole inside the
/// band) is the largest, with an infinite magnitude where the poles are known.
pub fn band_max(
    extrema: &[Extremum],
    channel: &mut ChannelResponse<'_>,
    grid: &[f64],
    (lo, hi): (f64, f64),
) -> Option<Extremum> {
    let (g0, g1) = (*grid.first()?, *grid.last()?);
    let (lo, hi) = (lo.max(g0), hi.min(g1));
    if lo > hi {
        return None;
    }
    let ends = [lo, hi].map(|f| Extremum {
        kind: ExtremumKind::Peak,
        frequency_hz: f,
        magnitude: channel.magnitude(f),
        singular: false,
    });
    extrema
        .iter()
        .filter(|e| e.kind == ExtremumKind::Peak && (lo..=hi).contains(&e.frequency_hz))
        .copied()
        .chain(ends.into_iter().filter(|e| e.magnitude.is_finite()))
        .filter(|e| !e.magnitude.is_nan())
        // A singular peak first: without the poles its magnitude is what rounding left.
        .max_by(|a, b| (a.singular.cmp(&b.singular)).then(a.magnitude.total_cmp(&b.magnitude)))
}

/// The values of `--param NAME=VALUES`.
#[derive(Debug, Clone)]
pub struct Study {
    pub name: String,
    /// The flag's argument as typed.
    pub arg: String,
    pub values: Vec<StudyValue>,
    /// A range's values share one unit, so one of them checks them all.
    pub is_range: bool,
}

/// One value of a study.
#[derive(Debug, Clone)]
pub struct StudyValue {
    /// The override's expression: a list's value as typed, a range's SI value with its
    /// SI unit (read back bit-exactly).
    pub text: String,
    /// A range's value, SI.
    pub si: Option<f64>,
    /// A range's value as tables show it, in the unit the range was written in.
    pub shown: Option<String>,
}

impl Study {
    /// The override of value `k`, with the flag it came from.
    pub fn setting(&self, k: usize) -> Setting {
        let v = &self.values[k];
        let shown = v.shown.clone().unwrap_or_else(|| v.text.trim().to_string());
        Setting::value_of("--param", &self.arg, &self.name, v.text.clone(), shown)
    }

    /// Compiles with the values that can fail at the override before any work: one value
    /// of a range (a nonzero one: 0 is zero in every unit), every value of a list.
    pub fn check(&self, project: &Project) -> Result<(), Failure> {
        if self.is_range {
            let k = self
                .values
                .iter()
                .position(|v| v.si.is_some_and(|x| x != 0.0))
                .unwrap_or(0);
            return project.check(&[self.setting(k)]);
        }
        (0..self.values.len()).try_for_each(|k| project.check(&[self.setting(k)]))
    }
}

/// `NAME=V1,V2,...` or `NAME=LO..HI:N[:log]`. Values are quantities of the language
/// (`15kN/m,20kN/m`, `15kN/m..30kN/m:4`, `15..30kN/m:4`: a unit written only on `HI`
/// applies to both ends); a range's values are computed in SI.
pub fn parse_values(text: &str) -> Result<Study, Failure> {
    let usage = |why: &str| {
        Failure::Usage(format!(
            "--param {text}: {why} (expected NAME=V1,V2,... or NAME=LO..HI:N or NAME=LO..HI:N:log)"
        ))
    };
    let (name, spec) = text.split_once('=').ok_or_else(|| usage("no `=`"))?;
    let name = name.trim().to_string();
    if name.is_empty() {
        return Err(usage("no param name"));
    }
    let spec = spec.trim();
    let parts: Vec<&str> = spec.split(':').collect();
    let range = quantity::split_range(parts[0]).is_some();
    if range && parts.len() == 1 {
        return Err(usage("a range needs a count, e.g. NAME=1..2:5"));
    }
    if !range || parts.len() > 3 {
        if parts.len() > 1 {
            return Err(usage("`:` follows a range LO..HI only"));
        }
        let values: Vec<StudyValue> = quantity::split_list(spec)
            .into_iter()
            .map(|v| StudyValue {
                text: v.trim().to_string(),
                si: None,
                shown: None,
            })
            .collect();
        if values.iter().any(|v| v.text.is_empty()) {
            return Err(usage("an empty value"));
        }
        return Ok(Study {
            name,
            arg: text.to_string(),
            values,
            is_range: false,
        });
    }
    let log = match parts.get(2) {
        None => false,
        Some(&"log") => true,
        Some(other) => return Err(usage(&format!("unknown spacing `{other}`"))),
    };
    let quantity::SiRange { lo, hi, dim, unit } =
        quantity::si_range(parts[0]).map_err(|why| usage(&why))?;
    let n: usize = parts[1]
        .trim()
        .parse()
        .ok()
        .filter(|&n| (1..=1_000_000).contains(&n))
        .ok_or_else(|| usage("the count must be a whole number from 1 to 1000000"))?;
    if log && !(lo > 0.0 && hi > 0.0) {
        return Err(usage("a log range needs positive ends"));
    }
    let values = (0..n)
        .map(|k| {
            let t = if n == 1 {
                0.0
            } else {
                k as f64 / (n - 1) as f64
            };
            let v = if k + 1 == n && n > 1 {
                hi
            } else if log {
                lo * (hi / lo).powf(t)
            } else {
                lo + t * (hi - lo)
            };
            let shown = match &unit {
                Some((u, scale)) => format!("{} {u}", num(v / scale, 6)),
                None => with_unit(v, dim),
            };
            StudyValue {
                text: quantity::si_text(v, dim),
                si: Some(v),
                shown: Some(shown),
            }
        })
        .collect();
    Ok(Study {
        name,
        arg: text.to_string(),
        values,
        is_range: true,
    })
}

fn extremum_json(e: &Option<Extremum>) -> serde_json::Value {
    match e {
        Some(e) => serde_json::json!({
            "frequency_hz": e.frequency_hz,
            "magnitude": e.magnitude,
            "db": e.db(),
            "singular": e.singular,
        }),
        None => serde_json::Value::Null,
    }
}

fn list_json(list: &[Extremum]) -> serde_json::Value {
    list.iter().map(|e| extremum_json(&Some(*e))).collect()
}

fn json(
    name: &str,
    header: serde_json::Map<String, serde_json::Value>,
    total: usize,
    rows: &[Row],
    wants: &impl Fn(Metric) -> bool,
    ride: Option<&RideStudy>,
    shard: Option<serde_json::Value>,
) -> String {
    let rows: Vec<serde_json::Value> = rows
        .iter()
        .map(|r| {
            let mut v = serde_json::json!({ "index": r.index, "value": r.value });
            if wants(Metric::LowPeak) {
                v["low_peak"] = extremum_json(&r.low_peak);
            }
            if wants(Metric::Max) {
                v["max"] = extremum_json(&r.max);
            }
            if wants(Metric::Peaks) {
                v["peaks"] = list_json(&r.peaks);
            }
            if wants(Metric::Notches) {
                v["notches"] = list_json(&r.notches);
            }
            if wants(Metric::Zeros) {
                v["zeros_hz"] = match &r.zeros_hz {
                    Ok(z) => serde_json::json!(z),
                    Err(e) => serde_json::json!({ "error": e }),
                };
            }
            if wants(Metric::Poles) {
                v["poles"] = match &r.poles {
                    Ok(p) => p
                        .iter()
                        .map(|&(f, zeta)| {
                            serde_json::json!({ "natural_frequency_hz": f, "zeta": zeta })
                        })
                        .collect(),
                    Err(e) => serde_json::json!({ "error": e }),
                };
            }
            if ride.is_some() {
                v["ride"] = r
                    .ride
                    .iter()
                    .map(|o| {
                        serde_json::json!({
                            "name": o.output,
                            "rms": o.rms,
                            "unit": o.unit,
                            "weighting": o.weighting.map(|w| w.name()),
                        })
                    })
                    .collect();
            }
            v
        })
        .collect();
    let mut doc = crate::emit::with_header(
        header,
        serde_json::json!({
            "param": name,
            "values": total,
        }),
    );
    // A shard says which block of the values it holds, for `qcar merge`.
    if let Some(shard) = shard {
        doc["shard"] = shard;
    }
    doc["rows"] = serde_json::Value::Array(rows);
    if let Some(r) = ride {
        let (lo, hi) = r.case.band_hz.expect("the study sets the band");
        doc["ride"] = serde_json::json!({
            "road": {
                "class": r.case.road.class.map(|c| c.to_string()),
                "gd0_m3": r.case.road.gd0_m3,
                "n0_cycles_per_m": qcar::analysis::ride::N0_CYCLES_PER_M,
                "waviness": r.case.road.waviness,
            },
            "speed_m_s": r.speed,
            "band_hz": [lo, if hi.is_finite() { serde_json::json!(hi) } else { serde_json::json!("inf") }],
        });
    }
    serde_json::to_string_pretty(&doc).expect("JSON values serialise") + "\n"
}

fn hz_list(list: impl Iterator<Item = f64>, sep: &str) -> String {
    list.map(|f| num(f, 7)).collect::<Vec<_>>().join(sep)
}

fn csv(
    rows: &[Row],
    wants: &impl Fn(Metric) -> bool,
    ride: Option<&RideStudy>,
    header: bool,
) -> String {
    let mut head = vec!["index".to_string(), "value".to_string()];
    for (m, key) in [(Metric::LowPeak, "low_peak"), (Metric::Max, "max")] {
        if wants(m) {
            head.extend(["hz", "mag", "db"].map(|s| format!("{key}_{s}")));
        }
    }
    for (m, key) in [
        (Metric::Peaks, "peaks_hz"),
        (Metric::Notches, "notches_hz"),
        (Metric::Zeros, "zeros_hz"),
        (Metric::Poles, "poles_hz"),
    ] {
        if wants(m) {
            head.push(key.to_string());
        }
    }
    if let Some(r) = ride {
        head.extend(r.columns.iter().map(|(name, _, _)| format!("rms_{name}")));
    }
    let mut out = String::new();
    if header {
        out.push_str(&head.join(","));
        out.push('\n');
    }
    for r in rows {
        let mut cells = vec![r.index.to_string(), format!("{:e}", r.value)];
        for (m, e) in [(Metric::LowPeak, &r.low_peak), (Metric::Max, &r.max)] {
            if wants(m) {
                match e {
                    Some(e) => cells.extend([
                        format!("{:e}", e.frequency_hz),
                        format!("{:e}", e.magnitude),
                        format!("{:e}", e.db()),
                    ]),
                    None => cells.extend([String::new(), String::new(), String::new()]),
                }
            }
        }
        if wants(Metric::Peaks) {
            cells.push(hz_list(r.peaks.iter().map(|e| e.frequency_hz), ";"));
        }
        if wants(Metric::Notches) {
            cells.push(hz_list(r.notches.iter().map(|e| e.frequency_hz), ";"));
        }
        if wants(Metric::Zeros) {
            cells.push(match &r.zeros_hz {
                Ok(z) => hz_list(z.iter().copied(), ";"),
                Err(_) => "error".into(),
            });
        }
        if wants(Metric::Poles) {
            cells.push(match &r.poles {
                Ok(p) => hz_list(p.iter().map(|p| p.0), ";"),
                Err(_) => "error".into(),
            });
        }
        cells.extend(r.ride.iter().map(|o| format!("{:e}", o.rms)));
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    out
}

fn human(
    name: &str,
    rows: &[Row],
    wants: &impl Fn(Metric) -> bool,
    ride: Option<&RideStudy>,
) -> String {
    let mut header = vec![name.to_string()];
    let peak_cell = |e: &Option<Extremum>| match e {
        Some(e) if e.singular => format!("unbounded @ {} Hz", num(e.frequency_hz, 5)),
        Some(e) => format!("{:.2} dB @ {} Hz", e.db(), num(e.frequency_hz, 5)),
        None => "-".into(),
    };
    let list_cell = |list: &[Extremum]| {
        if list.is_empty() {
            "-".to_string()
        } else {
            list.iter()
                .map(|e| num(e.frequency_hz, 5))
                .collect::<Vec<_>>()
                .join(" ")
        }
    };
    for (m, title) in [
        (Metric::LowPeak, "low-band peak"),
        (Metric::Max, "band max"),
        (Metric::Peaks, "peaks [Hz]"),
        (Metric::Notches, "notches [Hz]"),
        (Metric::Zeros, "zeros [Hz]"),
        (Metric::Poles, "poles f_n [Hz]"),
    ] {
        if wants(m) {
            header.push(title.to_string());
        }
    }
    if let Some(r) = ride {
        header.extend(r.columns.iter().map(|(name, unit, w)| match w {
            Some(w) => format!("rms {}({name}) [{unit}]", w.name()),
            None => format!("rms {name} [{unit}]"),
        }));
    }
    let body: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            let mut cells = vec![r.shown.clone()];
            if wants(Metric::LowPeak) {
                cells.push(peak_cell(&r.low_peak));
            }
            if wants(Metric::Max) {
                cells.push(peak_cell(&r.max));
            }
            if wants(Metric::Peaks) {
                cells.push(list_cell(&r.peaks));
            }
            if wants(Metric::Notches) {
                cells.push(list_cell(&r.notches));
            }
            if wants(Metric::Zeros) {
                cells.push(match &r.zeros_hz {
                    Ok(z) if z.is_empty() => "-".into(),
                    Ok(z) => hz_list(z.iter().copied(), " "),
                    Err(e) => format!("({e})"),
                });
            }
            if wants(Metric::Poles) {
                cells.push(match &r.poles {
                    Ok(p) => hz_list(p.iter().map(|p| p.0), " "),
                    Err(e) => format!("({e})"),
                });
            }
            cells.extend(r.ride.iter().map(|o| num(o.rms, 5)));
            cells
        })
        .collect();
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    table(&header, &body, 0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_lists_and_ranges() {
        let texts = |s: &Study| s.values.iter().map(|v| v.text.clone()).collect::<Vec<_>>();
        let si = |s: &Study| s.values.iter().map(|v| v.si.unwrap()).collect::<Vec<_>>();
        let study = parse_values("beta=4,10, 100").unwrap();
        assert_eq!(study.name, "beta");
        assert_eq!(texts(&study), ["4", "10", "100"]);
        let study = parse_values("mis=0.05kg,0.5 kg").unwrap();
        assert_eq!(texts(&study), ["0.05kg", "0.5 kg"]);
        let v = si(&parse_values("beta=1..3:5").unwrap());
        assert_eq!(v, [1.0, 1.5, 2.0, 2.5, 3.0]);
        let v = si(&parse_values("beta=1..100:3:log").unwrap());
        assert!((v[1] - 10.0).abs() < 1e-12 && v[2] == 100.0, "{v:?}");
        assert!(parse_values("beta").is_err());
        assert!(parse_values("beta=1..2:0").is_err());
        assert!(parse_values("beta=0..2:3:log").is_err());
        assert!(parse_values("beta=1..2").is_err());
    }

    #[test]
    fn ranges_take_units_and_keep_si_values_exact() {
        let study = parse_values("ks=15kN/m..30kN/m:4").unwrap();
        let shown: Vec<_> = study
            .values
            .iter()
            .map(|v| v.shown.clone().unwrap())
            .collect();
        assert_eq!(shown, ["15 kN/m", "20 kN/m", "25 kN/m", "30 kN/m"]);
        for v in &study.values {
            let back = quantity::parse_quantity(&v.text).unwrap().quantity;
            assert_eq!(back.value.to_bits(), v.si.unwrap().to_bits(), "{}", v.text);
            assert_eq!(back.dim, Dim::Known(qcar::model::units::Exps([1, 0, -2])));
        }
        let same = parse_values("ks=15..30kN/m:4").unwrap();
        let texts: Vec<_> = same.values.iter().map(|v| &v.text).collect();
        let first: Vec<_> = study.values.iter().map(|v| &v.text).collect();
        assert_eq!(texts, first);
        let err = |t: &str| match parse_values(t) {
            Err(Failure::Usage(m)) => m,
            other => panic!("{t}: {other:?}"),
        };
        let e = err("ks=15kN/m..3kg:4");
        assert!(
            e.starts_with("--param ks=15kN/m..3kg:4: `15kN/m` is in N/m, but `3kg` is in kg"),
            "{e}"
        );
        assert!(err("ks=15kN/m..30:4").contains("is a bare number"));
        assert!(err("ks=1..2 Hzz:4").contains("unknown unit `Hzz`"));
    }
}
