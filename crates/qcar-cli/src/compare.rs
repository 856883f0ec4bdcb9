//! `qcar compare A B`: where A's |T| is below B's, and at least `--factor` times below,
//! with band edges found by root finding on the exact responses.
//!
//! With `--road` and `--speed`, also the ride RMS of A and of B on that road for every
//! output both models have, and their ratio: a design with lower |T| in one channel may
//! still ride worse. A model's param `speed` takes `--speed`, for the |T| comparison too.

use crate::emit::{Format, header, pretty};
use crate::frf::{pick_channel, sweep_from_args};
use crate::load::{Project, Setting};
use crate::ride::{RideRow, RoadCase, rows_at};
use crate::text::{num, table as grid_table};
use crate::{CompareArgs, Failure};
use qcar::analysis::{Band, Comparison, RatioPoint, SingularPoint, compare_channels};

pub fn run(args: &CompareArgs) -> Result<(), Failure> {
    let format = args.out.format("compare", &[Format::Table, Format::Json])?;
    if !(args.factor.is_finite() && args.factor > 1.0) {
        return Err(Failure::Usage(format!(
            "--factor {}: the factor must be a number above 1",
            args.factor
        )));
    }
    let both = Setting::parse_all("--set", &args.set)?;
    let open = |r: &str, flag: &'static str, own: &[String]| -> Result<Project, Failure> {
        let mut set = both.clone();
        set.extend(Setting::parse_all(flag, own)?);
        Project::open(r, args.case.as_deref(), &set, args.diagnostic_format)
    };
    let pa = open(&args.a, "--set-a", &args.set_a)?;
    let pb = open(&args.b, "--set-b", &args.set_b)?;
    let (la, lb) = (pa.load()?, pb.load()?);
    let mut inputs = la.sources.paths();
    inputs.extend(lb.sources.paths());
    args.out.refuse_inputs(&inputs)?;
    let ride = ride_case(args)?;
    // At `--speed`, a model's param `speed` takes it (for |T| too).
    let at = |p: &Project, m: &qcar::model::Model| match &ride {
        Some((case, v)) => case.compile_at(p, m, *v),
        None => Ok(m.clone()),
    };
    let (ma, mb) = (&at(&pa, &la.model)?, &at(&pb, &lb.model)?);
    let (oa, ia) = pick_channel(ma, &args.channel)?;
    let (ob, ib) = pick_channel(mb, &args.channel)?;
    let sweep = sweep_from_args(ma, &args.sweep)?;
    crate::frf::check_reach(mb, &sweep, &args.sweep)?;
    let grid = sweep.frequencies_hz();
    let result = compare_channels((ma, oa, ia), (mb, ob, ib), &grid, args.factor)
        .map_err(|e| Failure::Numerical(e.to_string()))?;
    let (name_a, name_b) = (pa.label(ma), pb.label(mb));
    let channel = format!("{} / {}", ma.outputs[oa].name, ma.inputs[ia].name);
    let ride = match ride {
        Some((mut case, v)) => {
            case.band_hz.get_or_insert((sweep.from_hz, sweep.to_hz));
            Some(ride_rows(&case, v, ma, mb)?)
        }
        None => None,
    };
    let text = match format {
        Format::Json => {
            // Each model with its own case and overrides (`--set` and its `--set-a/-b`).
            let side = |m: &qcar::model::Model, label: &str, own: &[String]| {
                let mut set = args.set.clone();
                set.extend(own.iter().cloned());
                let mut h = header(m, &set);
                h.insert("label".into(), label.into());
                serde_json::Value::Object(h)
            };
            let mut doc = json(
                side(ma, &name_a, &args.set_a),
                side(mb, &name_b, &args.set_b),
                &channel,
                &result,
            );
            if let Some(r) = &ride {
                doc["ride"] = ride_json(r);
            }
            pretty(&doc)
        }
        Format::Table | Format::Csv => {
            let mut out = table(&name_a, &name_b, &channel, &sweep.to_string(), &result);
            if let Some(r) = &ride {
                out.push_str(&ride_table(r));
            }
            out
        }
    };
    args.out.write(&inputs, &text)
}

/// `--road`, `--speed` and the rest, or `None` without `--road`.
fn ride_case(args: &CompareArgs) -> Result<Option<(RoadCase, f64)>, Failure> {
    let Some(road) = &args.road else {
        for (flag, given) in [
            ("--speed", args.speed.is_some()),
            ("--waviness", args.waviness.is_some()),
            ("--ride-band", args.ride_band.is_some()),
            ("--weight", !args.weight.is_empty()),
        ] {
            if given {
                return Err(Failure::Usage(format!(
                    "{flag} goes with --road (the ride RMS of A and B on a random road, e.g. --road B --speed 20m/s)"
                )));
            }
        }
        return Ok(None);
    };
    let case = RoadCase::without_speeds(
        road,
        args.waviness,
        args.ride_band.as_deref(),
        "--ride-band",
        &args.weight,
    )?;
    let speed = args.speed.as_deref().ok_or_else(|| {
        Failure::Usage(format!(
            "--road {road} needs --speed (one speed, e.g. 20m/s)"
        ))
    })?;
    Ok(Some((case, RoadCase::one_speed(speed)?)))
}

/// The ride comparison: road, speed, band and the rows of A and of B (outputs of both).
struct RideComparison {
    case: RoadCase,
    speed: f64,
    /// (A's row, B's row) per common output, in A's order.
    rows: Vec<(RideRow, RideRow)>,
}

fn ride_rows(
    case: &RoadCase,
    v: f64,
    ma: &qcar::model::Model,
    mb: &qcar::model::Model,
) -> Result<RideComparison, Failure> {
    let common: Vec<String> = ma
        .outputs
        .iter()
        .filter(|o| mb.output(&o.name).is_some())
        .map(|o| o.name.clone())
        .collect();
    if common.is_empty() {
        return Err(Failure::Usage(format!(
            "--road: `{}` and `{}` have no output of the same name to compare on the road",
            ma.name, mb.name
        )));
    }
    for (name, _) in &case.weights {
        if !common.contains(name) {
            return Err(Failure::Usage(format!(
                "--weight {name}=...: `{name}` is not an output of both models (common outputs: {})",
                common.join(", ")
            )));
        }
    }
    for m in [ma, mb] {
        crate::ride::check_road_input(m)?;
        case.check_weights(m)?;
    }
    let band_flag = |e: Failure| match e {
        Failure::Numerical(m) => {
            Failure::Numerical(m.replace("--band LO..HI", "--ride-band LO..HI"))
        }
        other => other,
    };
    let a = rows_at(case, ma, &common, v).map_err(band_flag)?;
    let b = rows_at(case, mb, &common, v).map_err(band_flag)?;
    let rows = a
        .into_iter()
        .map(|ra| {
            let rb = b
                .iter()
                .find(|r| r.output == ra.output)
                .expect("the output is in both")
                .clone();
            (ra, rb)
        })
        .collect();
    Ok(RideComparison {
        case: case.clone(),
        speed: v,
        rows,
    })
}

fn ride_json(r: &RideComparison) -> serde_json::Value {
    let (lo, hi) = r.case.band_hz.expect("the comparison sets the band");
    let outputs: Vec<serde_json::Value> = r
        .rows
        .iter()
        .map(|(a, b)| {
            serde_json::json!({
                "name": a.output,
                "unit": a.unit,
                "weighting": a.weighting.map(|w| w.name()),
                "rms_a": a.rms,
                "rms_b": b.rms,
                "ratio": finite(a.rms / b.rms),
            })
        })
        .collect();
    serde_json::json!({
        "road": {
            "class": r.case.road.class.map(|c| c.to_string()),
            "gd0_m3": r.case.road.gd0_m3,
            "n0_cycles_per_m": qcar::analysis::ride::N0_CYCLES_PER_M,
            "waviness": r.case.road.waviness,
        },
        "speed_m_s": r.speed,
        "band_hz": [lo, if hi.is_finite() { serde_json::json!(hi) } else { serde_json::json!("inf") }],
        "outputs": outputs,
    })
}

fn ride_table(r: &RideComparison) -> String {
    let band = r.case.band_hz.expect("the comparison sets the band");
    let mut out = format!(
        "\nride RMS on {}, at {} m/s, band {}:\n",
        crate::ride::road_text(&r.case.road),
        num(r.speed, 6),
        crate::ride::band_text(band)
    );
    let body: Vec<Vec<String>> = r
        .rows
        .iter()
        .map(|(a, b)| {
            let ratio = a.rms / b.rms;
            vec![
                a.output.clone(),
                num(a.rms, 5),
                num(b.rms, 5),
                a.unit.clone(),
                a.weighting
                    .map_or("none".to_string(), |w| w.name().to_string()),
                if ratio.is_finite() {
                    num(ratio, 5)
                } else {
                    "unbounded".to_string()
                },
            ]
        })
        .collect();
    out.push_str(&grid_table(
        &["output", "rms A", "rms B", "unit", "weighting", "A/B"],
        &body,
        2,
    ));
    out
}

fn bands_json(bands: &[Band]) -> serde_json::Value {
    bands
        .iter()
        .map(|b| serde_json::json!([b.lo_hz, b.hi_hz]))
        .collect()
}

/// A number, or `null` where it is infinite (JSON has no infinity).
fn finite(v: f64) -> serde_json::Value {
    if v.is_finite() {
        v.into()
    } else {
        serde_json::Value::Null
    }
}

fn point_json(p: &Option<RatioPoint>) -> serde_json::Value {
    match p {
        Some(p) => serde_json::json!({
            "frequency_hz": p.frequency_hz,
            "ratio": finite(p.ratio),
            "db": finite(p.db()),
            "unbounded": p.ratio == f64::INFINITY,
            "cause": p.singular.map(|s| s.cause()),
        }),
        None => serde_json::Value::Null,
    }
}

fn singular_json(points: &[SingularPoint]) -> serde_json::Value {
    points
        .iter()
        .map(|p| {
            serde_json::json!({
                "frequency_hz": p.frequency_hz,
                "unbounded": p.unbounded(),
                "cause": p.cause(),
            })
        })
        .collect()
}

fn json(
    a: serde_json::Value,
    b: serde_json::Value,
    channel: &str,
    c: &Comparison,
) -> serde_json::Value {
    serde_json::json!({
        "a": a,
        "b": b,
        "channel": channel,
        "better": bands_json(&c.better),
        "factor": c.factor,
        "factor_bands": bands_json(&c.factor_bands),
        "max_ratio": point_json(&c.max_ratio),
        "min_ratio": point_json(&c.min_ratio),
        "singular": singular_json(&c.singular),
        "classified": c.classified,
    })
}

fn band_text(b: &Band) -> String {
    let lo = if b.open_lo {
        format!("{} Hz (sweep start)", num(b.lo_hz, 7))
    } else {
        format!("{} Hz", num(b.lo_hz, 7))
    };
    let hi = if b.open_hi {
        format!("{} Hz (sweep end)", num(b.hi_hz, 7))
    } else {
        format!("{} Hz", num(b.hi_hz, 7))
    };
    format!("{lo} .. {hi}")
}

fn table(a: &str, b: &str, channel: &str, sweep: &str, c: &Comparison) -> String {
    let mut out = format!("A = {a}\nB = {b}\n{channel}, on {sweep}\n\n");
    let list = |title: String, bands: &[Band], out: &mut String| {
        out.push_str(&title);
        if bands.is_empty() {
            out.push_str(" nowhere\n");
        } else {
            out.push('\n');
            for band in bands {
                out.push_str(&format!("  {}\n", band_text(band)));
            }
        }
    };
    list("|A| < |B|:".into(), &c.better, &mut out);
    list(
        format!("|A| <= |B| / {}:", num(c.factor, 6)),
        &c.factor_bands,
        &mut out,
    );
    for (title, p, unbounded) in [
        ("best for A (min |A|/|B|)", &c.min_ratio, false),
        ("worst for A (max |A|/|B|)", &c.max_ratio, true),
    ] {
        let Some(p) = p else { continue };
        if p.singular.is_some() {
            // Every singular point of this kind, from the exact roots.
            let (value, points): (&str, Vec<String>) = (
                if unbounded { "unbounded" } else { "0" },
                c.singular
                    .iter()
                    .filter(|s| s.unbounded() == unbounded)
                    .map(|s| format!("{} Hz ({})", num(s.frequency_hz, 7), s.cause()))
                    .collect(),
            );
            out.push_str(&format!(
                "{title}: {value} at {}\n",
                points.join(" and at ")
            ));
            continue;
        }
        if !c.classified && !(1e-9..=1e9).contains(&p.ratio) {
            // Without the roots, an extreme this far out is likely a root of the frequency
            // axis, whose value is rounding; whose root it is, is not known.
            out.push_str(&format!(
                "{title}: {} ({:.2} dB) at {} Hz (perhaps a root on the frequency axis: the \
                 poles and zeros were not computed)\n",
                num(p.ratio, 5),
                p.db(),
                num(p.frequency_hz, 7)
            ));
            continue;
        }
        out.push_str(&format!(
            "{title}: {} ({:.2} dB) at {} Hz\n",
            num(p.ratio, 5),
            p.db(),
            num(p.frequency_hz, 7)
        ));
    }
    out
}
