//! `qcar ride`: the RMS of each output on an ISO 8608 random road at one or more speeds,
//! optionally weighted by ISO 2631-1 Wk or Wd, with the comfort reaction of Annex C.
//!
//! A model's param `speed`, when it has one, takes each value of `--speed` (a wheelbase
//! delay `(a + b) / speed` follows the speed that way).

use crate::emit::Format;
use crate::load::{Project, Setting};
use crate::quantity;
use crate::text::{num, table};
use crate::{Failure, RideArgs};
use qcar::analysis::iso2631::{Weighting, comfort_reaction};
use qcar::analysis::ride::{RideRequest, Road, ride_rms};
use qcar::model::units::{Dim, Exps};
use qcar::model::{Model, OutputKind};

/// The SI dimension of a speed.
const VELOCITY: Exps = Exps([0, 1, -1]);

/// Everything `ride` needs besides the model: the road, the speeds, the band, and which
/// outputs with which weighting. Shared with the studies and plots that take a road.
#[derive(Debug, Clone)]
pub struct RoadCase {
    pub road: Road,
    /// Each speed in m/s, with the text shown for it.
    pub speeds: Vec<(f64, String)>,
    /// `None`: the model's sweep.
    pub band_hz: Option<(f64, f64)>,
    /// `--weight OUTPUT=wk|wd|none`.
    pub weights: Vec<(String, Option<Weighting>)>,
}

impl RoadCase {
    pub fn from_args(
        road: &str,
        waviness: Option<f64>,
        speed: &str,
        band: Option<&str>,
        weights: &[String],
    ) -> Result<RoadCase, Failure> {
        let mut case = RoadCase::without_speeds(road, waviness, band, "--band", weights)?;
        case.speeds = parse_speeds(speed)?;
        Ok(case)
    }

    /// The road, band and weights, with no speed yet (a study whose param is the speed;
    /// a command with one speed). `band_flag` names the band's flag in messages.
    pub fn without_speeds(
        road: &str,
        waviness: Option<f64>,
        band: Option<&str>,
        band_flag: &str,
        weights: &[String],
    ) -> Result<RoadCase, Failure> {
        Ok(RoadCase {
            road: parse_road(road, waviness)?,
            speeds: Vec::new(),
            band_hz: band.map(|b| parse_band(b, band_flag)).transpose()?,
            weights: weights
                .iter()
                .map(|w| parse_weight(w))
                .collect::<Result<_, _>>()?,
        })
    }

    /// One speed (`--speed` of a study or a comparison): a list or a range is refused.
    pub fn one_speed(text: &str) -> Result<f64, Failure> {
        let speeds = parse_speeds(text)?;
        match speeds.as_slice() {
            [(v, _)] => Ok(*v),
            _ => Err(usage_speed(
                text,
                "give one speed here (e.g. 20m/s); `qcar ride` takes lists and ranges",
            )),
        }
    }

    /// The output names `--weight` gives, each checked against `model`.
    pub fn check_weights(&self, model: &Model) -> Result<(), Failure> {
        for (name, _) in &self.weights {
            crate::frf::check_outputs(model, std::slice::from_ref(name))?;
            self.weighting(model, name)?;
        }
        Ok(())
    }

    /// The weighting of output `name` (`--weight`), checked against its kind.
    pub fn weighting(&self, model: &Model, name: &str) -> Result<Option<Weighting>, Failure> {
        let Some((_, w)) = self.weights.iter().rev().find(|(n, _)| n == name) else {
            return Ok(None);
        };
        if let Some(w) = w {
            let output = model.output(name).expect("checked by the caller");
            if output_unit(model, &output.kind) != "m/s^2" {
                return Err(Failure::Usage(format!(
                    "--weight {name}={}: ISO 2631-1 weightings apply to translational accelerations (m/s^2); `{name}` is in {}",
                    w.name().to_lowercase(),
                    output_unit(model, &output.kind)
                )));
            }
        }
        Ok(*w)
    }

    /// The band of one model: `--band`, else its sweep.
    pub fn band(&self, model: &Model) -> (f64, f64) {
        self.band_hz
            .unwrap_or((model.sweep.from_hz, model.sweep.to_hz))
    }

    /// The model compiled at speed `v` (its param `speed` set, when it has one).
    pub fn compile_at(&self, project: &Project, model: &Model, v: f64) -> Result<Model, Failure> {
        if model.param("speed").is_none() {
            return Ok(model.clone());
        }
        Ok(project.compile(&[speed_setting(v)], false)?.model)
    }
}

/// The override of the model's param `speed` by `--speed` (SI value `v`, m/s).
pub fn speed_setting(v: f64) -> Setting {
    Setting::value_of(
        "--speed",
        &format!("{v} m/s"),
        "speed",
        quantity::si_text(v, Dim::Known(VELOCITY)),
        format!("{} m/s", num(v, 6)),
    )
}

/// Refuses a model with no displacement input: the road has nothing to drive.
pub fn check_road_input(model: &Model) -> Result<(), Failure> {
    if !model
        .inputs
        .iter()
        .any(|i| matches!(i.kind, qcar::model::InputKind::Displacement { .. }))
    {
        return Err(Failure::Usage(format!(
            "`{}` has no displacement input for the road to drive (a road moves an `input`)",
            model.name
        )));
    }
    Ok(())
}

/// `--road A..H` or a `Gd(n0)` in m^3 (`64e-6`, `64e-6 m^3`).
fn parse_road(text: &str, waviness: Option<f64>) -> Result<Road, Failure> {
    let t = text.trim();
    let mut road = if t.len() == 1
        && let Some(road) = Road::class(t.chars().next().expect("one character"))
    {
        road
    } else {
        let q = quantity::parse_quantity(t).map_err(|why| {
            Failure::Usage(format!(
                "--road {t}: {why} (expected an ISO 8608 class A..H or Gd(n0) in m^3, e.g. 64e-6m^3)"
            ))
        })?;
        let volume = Exps([0, 3, 0]);
        if !q.quantity.dim.fits(volume) || q.quantity.value.is_nan() || q.quantity.value <= 0.0 {
            return Err(Failure::Usage(format!(
                "--road {t}: Gd(n0) is a positive displacement PSD in m^3 (m^2 per cycle/m), e.g. 64e-6m^3; or give a class A..H"
            )));
        }
        Road {
            class: None,
            gd0_m3: q.quantity.value,
            waviness: 2.0,
        }
    };
    if let Some(w) = waviness {
        if !(w.is_finite() && w > 0.0 && w < 10.0) {
            return Err(Failure::Usage(format!(
                "--waviness {w}: the waviness is a positive number, 2 for ISO 8608 roads (typically 1.5 to 3)"
            )));
        }
        road.waviness = w;
    }
    Ok(road)
}

/// `--speed 20m/s`, `--speed 72km/h`, a list `10m/s,20m/s` or a range
/// `10m/s..40m/s:7` (N values, linear).
fn parse_speeds(text: &str) -> Result<Vec<(f64, String)>, Failure> {
    let study = crate::study::parse_values(&format!("speed={text}"))
        .map_err(|_| usage_speed(text, "expected V, V1,V2,... or LO..HI:N"))?;
    let mut out = Vec::new();
    for v in &study.values {
        let q = quantity::parse_quantity(&v.text).map_err(|why| usage_speed(text, &why))?;
        if !q.quantity.dim.fits(VELOCITY) || q.quantity.dim == Dim::Free {
            return Err(usage_speed(
                text,
                "a speed needs a unit of speed, e.g. 20m/s or 72km/h",
            ));
        }
        let s = q.quantity.value;
        if !(s.is_finite() && s > 0.0) {
            return Err(usage_speed(text, "a speed is positive"));
        }
        out.push((s, format!("{} m/s", num(s, 6))));
    }
    Ok(out)
}

fn usage_speed(text: &str, why: &str) -> Failure {
    Failure::Usage(format!("--speed {text}: {why}"))
}

/// `--band LO..HI` in Hz, or `all` (0 Hz to infinity).
fn parse_band(text: &str, flag: &str) -> Result<(f64, f64), Failure> {
    if text.trim() == "all" {
        return Ok((0.0, f64::INFINITY));
    }
    quantity::parse_band_hz(text).map_err(|why| Failure::Usage(format!("{flag} {text}: {why}")))
}

/// `OUTPUT=wk|wd|none`.
fn parse_weight(text: &str) -> Result<(String, Option<Weighting>), Failure> {
    let usage = |why: &str| {
        Failure::Usage(format!(
            "--weight {text}: {why} (expected OUTPUT=wk, OUTPUT=wd or OUTPUT=none)"
        ))
    };
    let (name, w) = text.split_once('=').ok_or_else(|| usage("no `=`"))?;
    let w = match w.trim() {
        "none" => None,
        other => Some(
            Weighting::parse(other)
                .ok_or_else(|| usage(&format!("unknown weighting `{other}`")))?,
        ),
    };
    Ok((name.trim().to_string(), w))
}

/// The SI unit of an output's values.
pub fn output_unit(model: &Model, kind: &OutputKind) -> String {
    let rotation = |form: &qcar::model::LinearForm| {
        form.terms
            .iter()
            .all(|&(i, _)| model.coords[i].dim == Dim::NONE)
    };
    match kind {
        OutputKind::Displacement(f) => if rotation(f) { "rad" } else { "m" }.to_string(),
        OutputKind::Velocity(f) => if rotation(f) { "rad/s" } else { "m/s" }.to_string(),
        OutputKind::Acceleration(f) => if rotation(f) { "rad/s^2" } else { "m/s^2" }.to_string(),
        OutputKind::Force { element } => {
            if rotation(&model.elements[*element].form) {
                "N*m".to_string()
            } else {
                "N".to_string()
            }
        }
    }
}

type GainFn = Box<dyn Fn(f64) -> f64 + Sync>;

/// One output's row.
#[derive(Debug, Clone)]
pub struct RideRow {
    pub output: String,
    pub rms: f64,
    pub unit: String,
    pub weighting: Option<Weighting>,
}

/// The ride RMS of `outputs` (names; empty: all) of one model at speed `v`.
pub fn rows_at(
    case: &RoadCase,
    model: &Model,
    outputs: &[String],
    v: f64,
) -> Result<Vec<RideRow>, Failure> {
    let mut wanted = Vec::new();
    for (o, output) in model.outputs.iter().enumerate() {
        if outputs.is_empty() || outputs.contains(&output.name) {
            wanted.push((o, case.weighting(model, &output.name)?));
        }
    }
    let gains: Vec<Option<GainFn>> = wanted
        .iter()
        .map(|(_, w)| w.map(|w| Box::new(move |f: f64| w.gain(f)) as GainFn))
        .collect();
    let request = RideRequest {
        outputs: wanted
            .iter()
            .zip(&gains)
            .map(|((o, _), g)| (*o, g.as_deref()))
            .collect(),
    };
    let results = ride_rms(model, case.road, v, case.band(model), &request)
        .map_err(|e| Failure::Numerical(e.to_string()))?;
    Ok(results
        .iter()
        .zip(&wanted)
        .map(|(r, (o, w))| {
            let output = &model.outputs[*o];
            RideRow {
                output: output.name.clone(),
                rms: r.rms,
                unit: output_unit(model, &output.kind),
                weighting: *w,
            }
        })
        .collect())
}

pub fn run(args: &RideArgs) -> Result<(), Failure> {
    let format = args
        .out
        .format("ride", &[Format::Table, Format::Csv, Format::Json])?;
    let project = Project::from_args(&args.model)?;
    let loaded = project.load()?;
    let model = &loaded.model;
    crate::frf::check_outputs(model, &args.output)?;
    let case = RoadCase::from_args(
        &args.road,
        args.waviness,
        &args.speed,
        args.band.as_deref(),
        &args.weight,
    )?;
    for (name, _) in &case.weights {
        crate::frf::check_outputs(model, std::slice::from_ref(name))?;
    }
    check_road_input(model)?;
    if model.param("speed").is_some()
        && let Some(set) = args
            .model
            .set
            .iter()
            .find(|s| s.split_once('=').is_some_and(|(n, _)| n.trim() == "speed"))
    {
        return Err(Failure::Usage(format!(
            "--set {set}: the param `speed` takes the value of --speed in `qcar ride`; give the speed once, with --speed"
        )));
    }
    let mut blocks = Vec::new();
    for (v, shown) in &case.speeds {
        let at = case.compile_at(&project, model, *v)?;
        let rows = rows_at(&case, &at, &args.output, *v)?;
        blocks.push((*v, shown.clone(), rows));
    }
    let label = project.label(model);
    let text = match format {
        Format::Json => json(model, &args.model.set, &case, &blocks),
        Format::Csv => csv(&blocks),
        Format::Table => human(&label, model, &case, &blocks),
    };
    args.out.write(&loaded.sources.paths(), &text)
}

type Block = (f64, String, Vec<RideRow>);

pub fn road_text(road: &Road) -> String {
    match road.class {
        Some(c) => format!(
            "ISO 8608 class {c} (Gd(n0) = {} m^3, n0 = 0.1 cycle/m, w = {})",
            num(road.gd0_m3, 4),
            num(road.waviness, 4)
        ),
        None => format!(
            "Gd(n0) = {} m^3 (n0 = 0.1 cycle/m), w = {}",
            num(road.gd0_m3, 4),
            num(road.waviness, 4)
        ),
    }
}

pub fn band_text(band: (f64, f64)) -> String {
    let hi = if band.1.is_infinite() {
        "inf".to_string()
    } else {
        num(band.1, 6)
    };
    format!("{} .. {hi} Hz", num(band.0, 6))
}

fn human(label: &str, model: &Model, case: &RoadCase, blocks: &[Block]) -> String {
    let mut out = format!(
        "{label} on {}, {}\n(each independent input driven by the road, uncorrelated with the others)\n",
        road_text(&case.road),
        band_text(case.band(model))
    );
    let forces: Vec<&str> = model
        .inputs
        .iter()
        .filter(|i| matches!(i.kind, qcar::model::InputKind::Force { .. }))
        .map(|i| i.name.as_str())
        .collect();
    if !forces.is_empty() {
        out.push_str(&format!(
            "(force input{} {} {} not driven by the road: zero here)\n",
            if forces.len() == 1 { "" } else { "s" },
            forces.join(", "),
            if forces.len() == 1 { "is" } else { "are" }
        ));
    }
    let weighted = blocks
        .iter()
        .any(|(_, _, rows)| rows.iter().any(|r| r.weighting.is_some()));
    let mut header = vec!["speed", "output", "rms", "unit", "weighting"];
    if weighted {
        header.push("comfort (ISO 2631-1 Annex C)");
    }
    let mut rows = Vec::new();
    for (_, shown, block) in blocks {
        for r in block {
            let mut row = vec![
                shown.clone(),
                r.output.clone(),
                num(r.rms, 5),
                r.unit.clone(),
                r.weighting
                    .map_or("none".to_string(), |w| w.name().to_string()),
            ];
            if weighted {
                row.push(
                    r.weighting
                        .map_or(String::new(), |_| comfort_reaction(r.rms).to_string()),
                );
            }
            rows.push(row);
        }
    }
    out.push('\n');
    out.push_str(&table(&header, &rows, 0));
    out
}

fn csv(blocks: &[Block]) -> String {
    let mut out = String::from("speed_m_s,output,rms,unit,weighting\n");
    for (v, _, rows) in blocks {
        for r in rows {
            out.push_str(&format!(
                "{v:e},{},{:e},{},{}\n",
                r.output,
                r.rms,
                r.unit,
                r.weighting.map_or("none", |w| w.name())
            ));
        }
    }
    out
}

fn json(model: &Model, set: &[String], case: &RoadCase, blocks: &[Block]) -> String {
    let band = case.band(model);
    let road = serde_json::json!({
        "class": case.road.class.map(|c| c.to_string()),
        "gd0_m3": case.road.gd0_m3,
        "n0_cycles_per_m": qcar::analysis::ride::N0_CYCLES_PER_M,
        "waviness": case.road.waviness,
    });
    let docs: Vec<serde_json::Value> = blocks
        .iter()
        .map(|(v, _, rows)| {
            let outputs: Vec<serde_json::Value> = rows
                .iter()
                .map(|r| {
                    serde_json::json!({
                        "name": r.output,
                        "rms": r.rms,
                        "unit": r.unit,
                        "weighting": r.weighting.map(|w| w.name()),
                        "comfort": r.weighting.map(|_| comfort_reaction(r.rms)),
                    })
                })
                .collect();
            serde_json::json!({
                "model": model.name,
                "case": model.case,
                "set": crate::emit::set_json(set),
                "road": road,
                "speed_m_s": v,
                "band_hz": [band.0, if band.1.is_finite() { serde_json::json!(band.1) } else { serde_json::json!("inf") }],
                "outputs": outputs,
            })
        })
        .collect();
    let value = if docs.len() == 1 {
        docs.into_iter().next().expect("one")
    } else {
        serde_json::Value::Array(docs)
    };
    let mut text = serde_json::to_string_pretty(&value).expect("JSON serialises");
    text.push('\n');
    text
}
