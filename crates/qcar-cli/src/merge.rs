//! `qcar merge`: joins the outputs of `qcar frf --shard` and `qcar sweep --shard` (one per
//! array job of a batch scheduler) into the output the unsharded command writes, in order,
//! checking that the shards belong together and that none is missing or repeated.
//!
//! - JSON carries its shard (`"shard": {"index", "count", "first", "last", "total"}`), so
//!   a merge of JSON checks every shard 1..N is there once and the items add up to the
//!   total; the merged document is the unsharded one, byte for byte.
//! - CSV has no room for that: a study's rows carry their value index (checked to run
//!   0, 1, ... without a gap or a repeat), a sweep's rows their frequency (checked to rise,
//!   and, on a uniform linear or logarithmic grid, to have no step missing where two
//!   shards meet). A missing *last* shard of a CSV cannot be seen; JSON can.

use crate::{Failure, MergeArgs};
use serde_json::Value;
use std::path::{Path, PathBuf};

pub fn run(args: &MergeArgs) -> Result<(), Failure> {
    if let Some(out) = &args.output_file {
        crate::output::refuse_inputs(std::slice::from_ref(out), &args.files)?;
    }
    let mut texts = Vec::with_capacity(args.files.len());
    for path in &args.files {
        let bytes = std::fs::read(path)
            .map_err(|e| Failure::Usage(format!("merge: cannot read {}: {e}", path.display())))?;
        let text = String::from_utf8(bytes).map_err(|_| {
            Failure::Usage(format!(
                "merge: {} is not text (expected the CSV or JSON of `qcar frf --shard` or `qcar sweep --shard`)",
                path.display()
            ))
        })?;
        texts.push(text);
    }
    let json = |t: &str| t.trim_start().starts_with('{');
    let merged = if texts.iter().all(|t| json(t)) {
        merge_json(&args.files, &texts)?
    } else if texts.iter().all(|t| !json(t)) {
        merge_csv(&args.files, &texts)?
    } else {
        return Err(Failure::Usage(
            "merge: the files mix JSON and CSV; merge the shards of one format".into(),
        ));
    };
    match &args.output_file {
        Some(path) => crate::output::write(path, merged.as_bytes()),
        None => crate::console::out(&merged),
    }
}

fn name(path: &Path) -> String {
    path.display().to_string()
}

fn usage(message: String) -> Failure {
    Failure::Usage(format!("merge: {message}"))
}

/// Which command wrote a JSON document.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum JsonKind {
    Study,
    Sweep,
}

fn json_kind(doc: &Value) -> Option<JsonKind> {
    let has = |k: &str| doc.get(k).is_some();
    if has("param") && has("rows") && has("values") {
        Some(JsonKind::Study)
    } else if has("frequency_hz") && has("responses") {
        Some(JsonKind::Sweep)
    } else {
        None
    }
}

/// A document's shard: (index, count, first, last, total), 1-based, inclusive.
#[derive(Debug, Clone, Copy)]
struct ShardInfo {
    index: u64,
    count: u64,
    first: u64,
    last: u64,
    total: u64,
}

/// A document's `shard.job`: what was split (see `Shard::json`).
fn job_of(doc: &Value) -> Option<&str> {
    doc.get("shard")?.get("job")?.as_str()
}

fn shard_info(doc: &Value, file: &Path) -> Result<Option<ShardInfo>, Failure> {
    let Some(s) = doc.get("shard") else {
        return Ok(None);
    };
    let field = |k: &str| {
        s.get(k).and_then(Value::as_u64).ok_or_else(|| {
            usage(format!(
                "{}: its \"shard\" has no whole-number \"{k}\"",
                name(file)
            ))
        })
    };
    let info = ShardInfo {
        index: field("index")?,
        count: field("count")?,
        first: field("first")?,
        last: field("last")?,
        total: field("total")?,
    };
    if info.index == 0 || info.index > info.count || info.last + 1 < info.first {
        return Err(usage(format!(
            "{}: its \"shard\" is not a shard K/N (K = {}, N = {})",
            name(file),
            info.index,
            info.count
        )));
    }
    Ok(Some(info))
}

fn merge_json(files: &[PathBuf], texts: &[String]) -> Result<String, Failure> {
    let mut docs = Vec::with_capacity(texts.len());
    for (file, text) in files.iter().zip(texts) {
        let doc: Value = serde_json::from_str(text)
            .map_err(|e| usage(format!("{}: not valid JSON ({e})", name(file))))?;
        let kind = json_kind(&doc).ok_or_else(|| {
            usage(format!(
                "{}: not the JSON of `qcar frf` or `qcar sweep` (merge joins their shards)",
                name(file)
            ))
        })?;
        let shard = shard_info(&doc, file)?;
        docs.push((file.as_path(), doc, kind, shard));
    }
    let kind = docs[0].2;
    if let Some((file, ..)) = docs.iter().find(|d| d.2 != kind) {
        return Err(usage(format!(
            "{} and {}: one is a sweep (`frf`), the other a study (`sweep`)",
            name(docs[0].0),
            name(file)
        )));
    }
    // Everything but the items and the shard must be the same in every shard.
    let items = match kind {
        JsonKind::Study => vec!["rows"],
        JsonKind::Sweep => vec!["frequency_hz", "responses"],
    };
    let frame = |doc: &Value| -> Value {
        let mut d = doc.clone();
        if let Some(map) = d.as_object_mut() {
            map.shift_remove("shard");
            for k in &items {
                map.shift_remove(*k);
            }
        }
        d
    };
    let first_frame = frame(&docs[0].1);
    for (file, doc, ..) in &docs[1..] {
        if frame(doc) != first_frame {
            return Err(usage(format!(
                "{} and {} are not shards of one job: their model, case, parameter or settings differ",
                name(docs[0].0),
                name(file)
            )));
        }
    }
    if kind == JsonKind::Sweep {
        let channels = |doc: &Value| -> Vec<(Value, Value)> {
            doc["responses"]
                .as_array()
                .map(|rs| {
                    rs.iter()
                        .map(|r| (r["output"].clone(), r["input"].clone()))
                        .collect()
                })
                .unwrap_or_default()
        };
        let first = channels(&docs[0].1);
        for (file, doc, ..) in &docs[1..] {
            if channels(doc) != first {
                return Err(usage(format!(
                    "{} and {} hold different responses (outputs / inputs)",
                    name(docs[0].0),
                    name(file)
                )));
            }
        }
    }
    if let Some((file, doc, ..)) = docs.iter().find(|d| job_of(&d.1) != job_of(&docs[0].1)) {
        return Err(usage(format!(
            "{} and {} are not shards of one job: `{}` against `{}`",
            name(docs[0].0),
            name(file),
            job_of(&docs[0].1).unwrap_or("(no job)"),
            job_of(doc).unwrap_or("(no job)")
        )));
    }
    check_shards(&docs.iter().map(|d| (d.0, d.3)).collect::<Vec<_>>())?;
    // In shard order (the shards are contiguous blocks).
    docs.sort_by_key(|d| d.3.map_or(0, |s| s.index));
    let mut out = docs[0].1.clone();
    let map = out.as_object_mut().expect("checked: an object");
    map.shift_remove("shard");
    match kind {
        JsonKind::Study => {
            let mut rows = Vec::new();
            for (_, doc, ..) in &docs {
                rows.extend(doc["rows"].as_array().cloned().unwrap_or_default());
            }
            let total = docs[0].1["values"].as_u64().unwrap_or(0);
            check_indices(rows.iter().map(|r| r["index"].as_u64()), Some(total))?;
            map["rows"] = Value::Array(rows);
        }
        JsonKind::Sweep => {
            let mut frequency = Vec::new();
            for (file, doc, _, shard) in &docs {
                let f = doc["frequency_hz"].as_array().cloned().unwrap_or_default();
                if let Some(s) = shard
                    && f.len() as u64 != s.last + 1 - s.first
                {
                    return Err(usage(format!(
                        "{}: shard {}/{} should hold frequencies {}..{} but holds {}",
                        name(file),
                        s.index,
                        s.count,
                        s.first,
                        s.last,
                        f.len()
                    )));
                }
                frequency.extend(f);
            }
            let mut responses = docs[0].1["responses"]
                .as_array()
                .cloned()
                .unwrap_or_default();
            for (k, r) in responses.iter_mut().enumerate() {
                for part in ["re", "im"] {
                    let mut joined = Vec::new();
                    for (file, doc, ..) in &docs {
                        let v = doc["responses"][k][part].as_array().ok_or_else(|| {
                            usage(format!(
                                "{}: response {} has no \"{part}\"",
                                name(file),
                                k + 1
                            ))
                        })?;
                        joined.extend(v.iter().cloned());
                    }
                    if joined.len() != frequency.len() {
                        return Err(usage(format!(
                            "response {} has {} values for {} frequencies",
                            k + 1,
                            joined.len(),
                            frequency.len()
                        )));
                    }
                    r[part] = Value::Array(joined);
                }
            }
            map["frequency_hz"] = Value::Array(frequency);
            map["responses"] = Value::Array(responses);
        }
    }
    Ok(serde_json::to_string_pretty(&out).expect("JSON values serialise") + "\n")
}

/// Every shard 1..N of one N present once, all of one total; or a single unsharded file.
fn check_shards(shards: &[(&Path, Option<ShardInfo>)]) -> Result<(), Failure> {
    let unsharded: Vec<&Path> = shards
        .iter()
        .filter(|s| s.1.is_none())
        .map(|s| s.0)
        .collect();
    if !unsharded.is_empty() {
        if shards.len() == 1 {
            return Ok(());
        }
        return Err(usage(format!(
            "{} was not written with --shard (it holds the whole job, or is from an older qcar); merge the shards' files only",
            name(unsharded[0])
        )));
    }
    let info = |k: usize| shards[k].1.expect("checked above");
    let (count, total) = (info(0).count, info(0).total);
    let mut seen: Vec<Option<&Path>> = vec![None; count.min(1 << 20) as usize];
    for (k, (file, _)) in shards.iter().enumerate() {
        let s = info(k);
        if s.count != count || s.total != total {
            return Err(usage(format!(
                "{} is shard {}/{} of {} items, {} shard {}/{} of {}: not one job",
                name(shards[0].0),
                info(0).index,
                count,
                total,
                name(file),
                s.index,
                s.count,
                s.total
            )));
        }
        let slot = seen
            .get_mut(s.index as usize - 1)
            .ok_or_else(|| usage(format!("{}: {count} shards is too many", name(file))))?;
        if let Some(other) = slot {
            return Err(usage(format!(
                "{} and {} are both shard {}/{count}",
                name(other),
                name(file),
                s.index
            )));
        }
        *slot = Some(file);
    }
    let missing: Vec<String> = seen
        .iter()
        .enumerate()
        .filter(|(_, s)| s.is_none())
        .map(|(k, _)| format!("{}/{count}", k + 1))
        .collect();
    if !missing.is_empty() {
        let many = missing.len() > 1;
        return Err(usage(format!(
            "shard{} {} {} missing: run {} and merge again",
            if many { "s" } else { "" },
            qcar::syntax::name_list(&missing),
            if many { "are" } else { "is" },
            if many { "them" } else { "it" }
        )));
    }
    Ok(())
}

/// The rows' value indices (0-based, as `qcar sweep` writes them) run 0, 1, ... in order
/// without a gap or a repeat (to `total - 1` where the total is known).
fn check_indices(
    indices: impl Iterator<Item = Option<u64>>,
    total: Option<u64>,
) -> Result<(), Failure> {
    let mut expected = 0;
    for index in indices {
        let index = index.ok_or_else(|| usage("a row has no value index".into()))?;
        if index < expected {
            return Err(usage(format!(
                "the row of value index {index} is in two shards"
            )));
        }
        if index > expected {
            return Err(usage(format!(
                "the rows of value indices {expected}..{} are missing: a shard was not merged",
                index - 1
            )));
        }
        expected += 1;
    }
    if let Some(total) = total
        && expected != total
    {
        return Err(usage(format!(
            "the rows of value indices {expected}..{} (of {total} values) are missing: a shard was not merged",
            total.saturating_sub(1)
        )));
    }
    Ok(())
}

/// One CSV file: its header (if it has one) and its data lines.
struct Csv<'a> {
    file: &'a Path,
    header: Option<&'a str>,
    rows: Vec<&'a str>,
}

fn merge_csv(files: &[PathBuf], texts: &[String]) -> Result<String, Failure> {
    let parsed: Vec<Csv> = files
        .iter()
        .zip(texts)
        .map(|(file, text)| {
            let mut lines = text.lines().filter(|l| !l.trim().is_empty()).peekable();
            // A header starts with a name; a data line with a number.
            let header = lines
                .next_if(|l| l.starts_with(|c: char| c.is_ascii_alphabetic()))
                .map(str::trim_end);
            Csv {
                file,
                header,
                rows: lines.map(str::trim_end).collect(),
            }
        })
        .collect();
    let header = parsed.iter().find_map(|c| c.header);
    if let Some(h) = header
        && let Some(c) = parsed.iter().find(|c| c.header.is_some_and(|x| x != h))
    {
        return Err(usage(format!(
            "{} has another header than the first: not shards of one job",
            name(c.file)
        )));
    }
    let key = |row: &str| row.split(',').next().unwrap_or("").trim().to_string();
    let first_column = header.map(|h| h.split(',').next().unwrap_or(""));
    let study = match first_column {
        Some("index") => true,
        Some("frequency_hz") => false,
        Some(other) => {
            return Err(usage(format!(
                "a CSV whose first column is `{other}`: merge joins the CSV of `qcar frf --shard` (frequency_hz, ...) and `qcar sweep --shard` (index, ...)"
            )));
        }
        // Headerless (`sweep --no-header`): a study's index is a whole number.
        None => parsed
            .iter()
            .flat_map(|c| c.rows.iter())
            .all(|r| key(r).parse::<u64>().is_ok()),
    };
    let mut out = String::new();
    if let Some(h) = header {
        out.push_str(h);
        out.push('\n');
    }
    if study {
        let mut rows: Vec<(u64, &str)> = Vec::new();
        for c in &parsed {
            for r in &c.rows {
                let index = key(r).parse::<u64>().map_err(|_| {
                    usage(format!(
                        "{}: the row `{}` has no value index",
                        name(c.file),
                        short(r)
                    ))
                })?;
                rows.push((index, r));
            }
        }
        rows.sort_by_key(|r| r.0);
        check_indices(rows.iter().map(|r| Some(r.0)), None)?;
        check_values(&parsed, &rows)?;
        for (_, r) in rows {
            out.push_str(r);
            out.push('\n');
        }
    } else {
        let mut blocks: Vec<(f64, &Csv)> = Vec::new();
        for c in &parsed {
            let mut prev = f64::NEG_INFINITY;
            for r in &c.rows {
                let f = key(r).parse::<f64>().ok().filter(|f| f.is_finite());
                let Some(f) = f else {
                    return Err(usage(format!(
                        "{}: the row `{}` does not start with a frequency",
                        name(c.file),
                        short(r)
                    )));
                };
                if f <= prev {
                    return Err(usage(format!(
                        "{}: its frequencies do not rise ({prev:e} Hz, then {f:e} Hz)",
                        name(c.file)
                    )));
                }
                prev = f;
            }
            if let Some(first) = c.rows.first() {
                blocks.push((key(first).parse().expect("checked"), c));
            }
        }
        blocks.sort_by(|a, b| a.0.total_cmp(&b.0));
        let frequencies: Vec<f64> = blocks
            .iter()
            .flat_map(|b| {
                b.1.rows
                    .iter()
                    .map(|r| key(r).parse::<f64>().expect("checked"))
            })
            .collect();
        check_grid(&blocks, &frequencies)?;
        for (_, c) in blocks {
            for r in &c.rows {
                out.push_str(r);
                out.push('\n');
            }
        }
    }
    Ok(out)
}

/// Shards of one grid meet without overlap and, on a uniform grid (linear or
/// logarithmic), without a missing step.
fn check_grid(blocks: &[(f64, &Csv)], f: &[f64]) -> Result<(), Failure> {
    for pair in f.windows(2) {
        if pair[1] <= pair[0] {
            return Err(usage(format!(
                "the frequency {:e} Hz is in two shards (or the shards overlap)",
                pair[1]
            )));
        }
    }
    if f.len() < 3 {
        return Ok(());
    }
    let uniform = |step: &dyn Fn(f64, f64) -> f64| -> Option<f64> {
        let steps: Vec<f64> = f.windows(2).map(|p| step(p[0], p[1])).collect();
        let s = steps.iter().copied().fold(f64::INFINITY, f64::min);
        // Every step a whole multiple of the smallest: a uniform grid with steps left out.
        steps
            .iter()
            .all(|&x| {
                let k = (x / s).round();
                k >= 1.0 && (x - k * s).abs() <= 1e-6 * x
            })
            .then_some(s)
    };
    let lin = uniform(&|a, b| b - a);
    let log = if f[0] > 0.0 {
        uniform(&|a, b| (b / a).ln())
    } else {
        None
    };
    let step: Box<dyn Fn(f64, f64) -> f64> = match (lin, log) {
        (Some(_), _) => Box::new(|a, b| b - a),
        (None, Some(_)) => Box::new(|a: f64, b: f64| (b / a).ln()),
        _ => return Ok(()),
    };
    let smallest = lin.or(log).expect("one of them");
    let mut at = 0;
    for pair in blocks.windows(2) {
        at += pair[0].1.rows.len();
        let (a, b) = (f[at - 1], f[at]);
        if step(a, b) > 1.5 * smallest {
            return Err(usage(format!(
                "frequencies between {a:e} Hz ({}) and {b:e} Hz ({}) are missing: a shard was not merged",
                name(pair[0].1.file),
                name(pair[1].1.file)
            )));
        }
    }
    Ok(())
}

/// A study over a range (`LO..HI:N`, linear or log) has evenly spaced values: when every
/// shard's own values are, with one step, the merged values must keep that step where the
/// shards meet (shards of `beta=0.1..0.5:6` and `beta=0.2..0.5:6` have the same indices
/// but do not belong together). Lists of values are not checked (CSV carries no more).
fn check_values(parsed: &[Csv], rows: &[(u64, &str)]) -> Result<(), Failure> {
    let value = |r: &str| {
        r.split(',')
            .nth(1)
            .and_then(|v| v.trim().parse::<f64>().ok())
    };
    let Some(values) = rows
        .iter()
        .map(|r| value(r.1))
        .collect::<Option<Vec<f64>>>()
    else {
        return Ok(());
    };
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs());
    let lin = |a: f64, b: f64| b - a;
    let log = |a: f64, b: f64| {
        if a > 0.0 && b > 0.0 {
            (b / a).ln()
        } else {
            f64::NAN
        }
    };
    for step in [&lin as &dyn Fn(f64, f64) -> f64, &log] {
        // Each shard's own step, where it has two values or more.
        let mut steps = Vec::new();
        let mut uniform = true;
        for c in parsed {
            let v: Option<Vec<f64>> = c.rows.iter().map(|r| value(r)).collect();
            let Some(v) = v else { return Ok(()) };
            let s: Vec<f64> = v.windows(2).map(|p| step(p[0], p[1])).collect();
            if let Some(&first) = s.first() {
                uniform &= s.iter().all(|&x| close(x, first));
                // Two steps or more: the shard's spacing is known, not a coincidence.
                steps.push((first, s.len() >= 2));
            }
        }
        let Some(&(first, _)) = steps.first() else {
            continue;
        };
        if !uniform {
            continue;
        }
        if !steps.iter().all(|&(x, _)| close(x, first)) {
            let sure: Vec<f64> = steps.iter().filter(|s| s.1).map(|s| s.0).collect();
            if sure.len() >= 2 && !sure.iter().all(|&x| close(x, sure[0])) {
                return Err(usage(
                    "the shards' values are evenly spaced with different steps: not shards of one study (another --param?)".into(),
                ));
            }
            continue;
        }
        for (k, pair) in values.windows(2).enumerate() {
            if !close(step(pair[0], pair[1]), first) {
                return Err(usage(format!(
                    "the values of rows {} and {} ({:e}, {:e}) do not continue the shards' even spacing: not shards of one study (another --param?)",
                    rows[k].0,
                    rows[k + 1].0,
                    pair[0],
                    pair[1]
                )));
            }
        }
        return Ok(());
    }
    Ok(())
}

fn short(row: &str) -> String {
    if row.chars().count() > 40 {
        format!("{}...", row.chars().take(40).collect::<String>())
    } else {
        row.to_string()
    }
}
