//! `qcar compare A B`: where A's |T| is below B's, and at least `--factor` times below,
//! with band edges found by root finding on the exact responses.

use crate::frf::{pick_channel, sweep_from_args};
use crate::load::{Project, Setting};
use crate::text::num;
use crate::{CompareArgs, Failure, TableFormat};
use qcar::analysis::{Band, Comparison, RatioPoint, SingularPoint, compare_channels};

pub fn run(args: &CompareArgs) -> Result<(), Failure> {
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
    let (ma, mb) = (&la.model, &lb.model);
    let (oa, ia) = pick_channel(ma, &args.channel)?;
    let (ob, ib) = pick_channel(mb, &args.channel)?;
    let sweep = sweep_from_args(ma, &args.sweep)?;
    crate::frf::check_reach(mb, &sweep, &args.sweep)?;
    let grid = sweep.frequencies_hz();
    let result = compare_channels((ma, oa, ia), (mb, ob, ib), &grid, args.factor)
        .map_err(|e| Failure::Numerical(e.to_string()))?;
    let (name_a, name_b) = (pa.label(ma), pb.label(mb));
    let channel = format!("{} / {}", ma.outputs[oa].name, ma.inputs[ia].name);
    let text = match args.format {
        TableFormat::Json => json(&name_a, &name_b, &channel, &result),
        TableFormat::Table => table(&name_a, &name_b, &channel, &sweep.to_string(), &result),
    };
    crate::console::out(&text)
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

fn json(a: &str, b: &str, channel: &str, c: &Comparison) -> String {
    let doc = serde_json::json!({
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
    });
    serde_json::to_string_pretty(&doc).expect("JSON values serialise") + "\n"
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
