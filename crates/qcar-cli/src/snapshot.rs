//! `qcar snapshot`: snapshot tests of a model's analyses. `--update` writes one JSON per
//! model (poles, the zeros of every channel (null for a model with delayed inputs, whose
//! responses have no polynomial zeros), the undamped modes, the refined peaks and
//! notches of every channel on the model's sweep); without it the current results are
//! compared with the file at a relative tolerance, and every value that moved is listed
//! (which pole, zero, mode, peak or notch, from what to what), exit 1.
//!
//! Unlike a text snapshot it does not break on the last printed digit: two values agree
//! when `|a - b| <= rtol * max(|a|, |b|, floor)`, where `floor` is 1e-9 of the largest
//! magnitude in the same list (a pole at 0 and one at 1e-17 rad/s are the same pole when
//! the others are at 1e2).

use crate::load::{Project, Setting};
use crate::{DiagnosticFormat, Failure, SnapshotArgs};
use qcar::analysis::{self, EigenError, ExtremumKind, channel_extrema};
use qcar::model::Model;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

/// The format of a snapshot file; a file of another version is refused, not misread.
const VERSION: u64 = 1;

pub fn run(args: &SnapshotArgs) -> Result<(), Failure> {
    if !(args.rtol.is_finite() && args.rtol >= 0.0) {
        return Err(Failure::Usage(format!(
            "--rtol {}: the tolerance must be a number >= 0 (e.g. 1e-9)",
            args.rtol
        )));
    }
    let set = Setting::parse_all("--set", &args.set)?;
    let mut moved_models = 0;
    let mut report = String::new();
    for model_ref in &args.models {
        let project = Project::open(model_ref, None, &set, DiagnosticFormat::Rich)?;
        let loaded = project.load()?;
        let model = &loaded.model;
        let path = snapshot_path(&args.dir, &project, model);
        let current = take(model, &args.set)?;
        if args.update {
            if let Some(dir) = path.parent() {
                std::fs::create_dir_all(dir)
                    .map_err(|e| Failure::Usage(format!("cannot create {}: {e}", dir.display())))?;
            }
            crate::output::refuse_inputs(std::slice::from_ref(&path), &loaded.sources.paths())?;
            crate::output::write(&path, crate::emit::pretty(&current).as_bytes())?;
            report.push_str(&format!("wrote {}\n", path.display()));
            continue;
        }
        let text = std::fs::read_to_string(&path).map_err(|e| {
            Failure::Usage(format!(
                "{}: cannot read the snapshot ({e}); write it first with `qcar snapshot {model_ref} --dir {} --update`",
                path.display(),
                args.dir.display()
            ))
        })?;
        let saved: Value = serde_json::from_str(&text).map_err(|e| {
            Failure::Usage(format!("{}: not a qcar snapshot ({e})", path.display()))
        })?;
        if saved["version"].as_u64() != Some(VERSION) {
            return Err(Failure::Usage(format!(
                "{}: a snapshot of version {} (this qcar writes version {VERSION}); write it again with --update",
                path.display(),
                saved["version"]
            )));
        }
        let moved = compare(&saved, &current, args.rtol);
        let label = project.label(model);
        if moved.is_empty() {
            report.push_str(&format!("ok      {label} ({})\n", path.display()));
        } else {
            moved_models += 1;
            report.push_str(&format!(
                "MOVED   {label} ({}): {} change{}\n",
                path.display(),
                moved.len(),
                if moved.len() == 1 { "" } else { "s" }
            ));
            for m in &moved {
                report.push_str(&format!("  {m}\n"));
            }
        }
    }
    crate::console::out(&report)?;
    if moved_models > 0 {
        return Err(Failure::Numerical(format!(
            "{moved_models} of {} model{} moved beyond --rtol {:e} (rerun with --update to accept)",
            args.models.len(),
            if args.models.len() == 1 { "" } else { "s" },
            args.rtol
        )));
    }
    Ok(())
}

/// `DIR/FILE-STEM.json`, or `DIR/FILE-STEM@CASE.json`.
fn snapshot_path(dir: &Path, project: &Project, model: &Model) -> PathBuf {
    let stem = project
        .path()
        .file_stem()
        .map_or_else(|| model.name.clone(), |s| s.to_string_lossy().into_owned());
    let name = match project.case() {
        Some(case) => format!("{stem}@{case}.json"),
        None => format!("{stem}.json"),
    };
    dir.join(name)
}

fn complex_list(list: impl Iterator<Item = (f64, f64)>) -> Value {
    list.map(|(re, im)| json!({ "re": re, "im": im })).collect()
}

/// The analyses of a model as a snapshot document.
fn take(model: &Model, set: &[String]) -> Result<Value, Failure> {
    let failed = |e: EigenError| Failure::Numerical(format!("{}: {e}", model.name));
    let mut system = analysis::EigenSystem::new(model).map_err(failed)?;
    let poles = system.pole_report().map_err(failed)?.poles;
    let modes = analysis::modes(model).map_err(failed)?;
    let grid = model.sweep.frequencies_hz();
    let mut channels = Vec::new();
    for (o, output) in model.outputs.iter().enumerate() {
        for (i, input) in model.inputs.iter().enumerate() {
            let zeros = match system.zero_report(o, i) {
                Ok(r) => complex_list(r.zeros.iter().map(|z| (z.s.re, z.s.im))),
                Err(EigenError::IdenticallyZero) => json!([]),
                // A delayed input's responses have e^(-sT) terms: no polynomial zeros,
                // so none are kept (the peaks and notches honour the delay).
                Err(_) if !model.delayed.is_empty() => Value::Null,
                Err(e) => return Err(failed(e)),
            };
            let extrema = channel_extrema(model, o, i, &grid)
                .map_err(|e| Failure::Numerical(format!("{}: {e}", model.name)))?;
            let list = |kind| -> Value {
                extrema
                    .iter()
                    .filter(|e| e.kind == kind)
                    .map(|e| json!({ "frequency_hz": e.frequency_hz, "magnitude": e.magnitude }))
                    .collect()
            };
            channels.push(json!({
                "channel": format!("{} / {}", output.name, input.name),
                "zeros": zeros,
                "peaks": list(ExtremumKind::Peak),
                "notches": list(ExtremumKind::Notch),
            }));
        }
    }
    let mut doc = crate::emit::header(model, set);
    doc.insert("version".into(), VERSION.into());
    doc.insert("sweep".into(), crate::emit::sweep_json(&model.sweep));
    doc.insert(
        "poles".into(),
        complex_list(poles.iter().map(|p| (p.lambda.re, p.lambda.im))),
    );
    doc.insert(
        "modes_hz".into(),
        modes
            .iter()
            .map(|m| m.frequency_hz)
            .collect::<Vec<_>>()
            .into(),
    );
    doc.insert("channels".into(), channels.into());
    Ok(Value::Object(doc))
}

/// A value of a list: a complex number (`re`, `im`), an extremum (`frequency_hz`,
/// `magnitude`) or a plain number.
fn parts(v: &Value) -> Option<Vec<f64>> {
    if let Some(x) = v.as_f64() {
        return Some(vec![x]);
    }
    let keys: &[&str] = if v.get("re").is_some() {
        &["re", "im"]
    } else {
        &["frequency_hz", "magnitude"]
    };
    keys.iter().map(|k| v.get(*k)?.as_f64()).collect()
}

fn show(v: &Value, what: &str) -> String {
    match parts(v).as_deref() {
        Some([re, im]) if what.contains("pole") || what.contains("zero") => {
            let sign = if *im < 0.0 { '-' } else { '+' };
            format!(
                "{re:.10e} {sign} {:.10e}i rad/s ({:.8} Hz)",
                im.abs(),
                re.hypot(*im) / std::f64::consts::TAU
            )
        }
        Some([f, m]) => format!("{f:.10} Hz, |T| {m:.8e}"),
        Some([x]) => format!("{x:.10} Hz"),
        _ => v.to_string(),
    }
}

/// Every difference between two snapshots beyond `rtol`, one line each.
fn compare(saved: &Value, now: &Value, rtol: f64) -> Vec<String> {
    let mut moved = Vec::new();
    for key in ["model", "case", "set"] {
        if saved[key] != now[key] {
            moved.push(format!("{key}: {} now, was {}", now[key], saved[key]));
        }
    }
    compare_list("pole", &saved["poles"], &now["poles"], rtol, &mut moved);
    compare_list(
        "mode",
        &saved["modes_hz"],
        &now["modes_hz"],
        rtol,
        &mut moved,
    );
    let empty = Vec::new();
    let saved_ch = saved["channels"].as_array().unwrap_or(&empty);
    let now_ch = now["channels"].as_array().unwrap_or(&empty);
    for c in now_ch {
        let name = c["channel"].as_str().unwrap_or("?");
        match saved_ch.iter().find(|s| s["channel"] == c["channel"]) {
            None => moved.push(format!("channel {name}: new (not in the snapshot)")),
            Some(s) => {
                for (key, what) in [("zeros", "zero"), ("peaks", "peak"), ("notches", "notch")] {
                    compare_list(
                        &format!("{name}: {what}"),
                        &s[key],
                        &c[key],
                        rtol,
                        &mut moved,
                    );
                }
            }
        }
    }
    for s in saved_ch {
        if !now_ch.iter().any(|c| c["channel"] == s["channel"]) {
            moved.push(format!(
                "channel {}: gone (in the snapshot, not in the model)",
                s["channel"].as_str().unwrap_or("?")
            ));
        }
    }
    moved
}

fn compare_list(what: &str, saved: &Value, now: &Value, rtol: f64, moved: &mut Vec<String>) {
    let empty = Vec::new();
    let a = saved.as_array().unwrap_or(&empty);
    let b = now.as_array().unwrap_or(&empty);
    let magnitude =
        |v: &Value| parts(v).map_or(0.0, |p| p.iter().map(|x| x * x).sum::<f64>().sqrt());
    let largest = a.iter().chain(b).map(magnitude).fold(0.0, f64::max);
    let floor = 1e-9 * largest;
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        let (Some(px), Some(py)) = (parts(x), parts(y)) else {
            moved.push(format!("{what} {}: unreadable in the snapshot", k + 1));
            continue;
        };
        // Each part on its own scale (a peak's frequency and magnitude differ by decades),
        // complex numbers as one.
        let same = if what.contains("pole") || what.contains("zero") {
            let d = px
                .iter()
                .zip(&py)
                .map(|(p, q)| (p - q).powi(2))
                .sum::<f64>()
                .sqrt();
            d <= rtol * magnitude(x).max(magnitude(y)).max(floor)
        } else {
            px.iter()
                .zip(&py)
                .all(|(p, q)| (p - q).abs() <= rtol * p.abs().max(q.abs()).max(1e-300))
        };
        if !same {
            moved.push(format!(
                "{what} {}: {} now, was {}",
                k + 1,
                show(y, what),
                show(x, what)
            ));
        }
    }
    if a.len() != b.len() {
        let (n, m) = (b.len(), a.len());
        let extra: Vec<String> = if n > m {
            b[m..].iter().map(|v| show(v, what)).collect()
        } else {
            a[n..].iter().map(|v| show(v, what)).collect()
        };
        moved.push(format!(
            "{what}s: {n} now, were {m} ({} {})",
            if n > m { "new:" } else { "gone:" },
            extra.join("; ")
        ));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn doc(poles: &[(f64, f64)], peaks: &[(f64, f64)]) -> Value {
        json!({
            "model": "m", "case": null, "set": {},
            "poles": complex_list(poles.iter().copied()),
            "modes_hz": [1.0, 2.0],
            "channels": [{
                "channel": "T / road",
                "zeros": [],
                "peaks": peaks.iter().map(|&(f, m)| json!({"frequency_hz": f, "magnitude": m})).collect::<Vec<_>>(),
                "notches": [],
            }],
        })
    }

    #[test]
    fn last_digit_noise_passes_and_a_real_move_is_named() {
        let a = doc(&[(-1.0, 10.0), (0.0, 0.0)], &[(1.5, 3.0)]);
        let noise = doc(
            &[(-1.0 + 1e-14, 10.0), (1e-17, 0.0)],
            &[(1.5 * (1.0 + 1e-12), 3.0)],
        );
        assert!(compare(&a, &noise, 1e-9).is_empty());
        let moved = doc(&[(-1.0, 10.1), (0.0, 0.0)], &[(1.5, 3.0)]);
        let list = compare(&a, &moved, 1e-9);
        assert_eq!(list.len(), 1, "{list:?}");
        assert!(list[0].starts_with("pole 1: "), "{list:?}");
        assert!(list[0].contains("1.0100000000e1"), "{list:?}");
        let peak = doc(&[(-1.0, 10.0), (0.0, 0.0)], &[(1.5, 3.1)]);
        let list = compare(&a, &peak, 1e-9);
        assert!(list[0].starts_with("T / road: peak 1:"), "{list:?}");
        // A loose tolerance accepts it.
        assert!(compare(&a, &peak, 0.1).is_empty());
    }

    #[test]
    fn a_lost_or_new_value_is_counted() {
        let a = doc(&[(-1.0, 10.0)], &[(1.5, 3.0)]);
        let b = doc(&[(-1.0, 10.0), (-2.0, 20.0)], &[]);
        let list = compare(&a, &b, 1e-9);
        assert!(
            list.iter()
                .any(|l| l.starts_with("poles: 2 now, were 1 (new:")),
            "{list:?}"
        );
        assert!(
            list.iter()
                .any(|l| l.starts_with("T / road: peaks: 0 now, were 1 (gone:")),
            "{list:?}"
        );
    }
}
