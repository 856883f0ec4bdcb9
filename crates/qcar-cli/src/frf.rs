//! `qcar frf`: the frequency sweep as a table, CSV or JSON.

use crate::load::load;
use crate::text::num;
use crate::{ChannelArgs, Failure, FrfArgs, FrfFormat, SweepArgs};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use qcar::SweepOptions;
use qcar::analysis::FrequencyResponse;
use qcar::model::{Model, Spacing, Sweep, validate_sweep};
use qcar::syntax::{name_list, suggest};
use rayon::prelude::*;
use std::io::IsTerminal;

pub fn run(args: &FrfArgs) -> Result<(), Failure> {
    let loaded = load(&args.model)?;
    let model = &loaded.model;
    let sweep = sweep_from_args(model, &args.sweep)?;
    check_outputs(model, &args.output)?;
    let frf = compute(model, &sweep)?;
    let selected: Vec<usize> = frf
        .responses
        .iter()
        .enumerate()
        .filter(|(_, r)| args.output.is_empty() || args.output.contains(&r.output))
        .map(|(i, _)| i)
        .collect();
    let text = match args.format {
        FrfFormat::Json => json(model, &frf, &selected),
        FrfFormat::Csv => csv(model, &frf, &selected, ','),
        FrfFormat::Table => table(model, &frf, &selected),
    };
    match &args.output_file {
        Some(path) => {
            crate::output::refuse_inputs(std::slice::from_ref(path), &loaded.sources.paths())?;
            crate::output::write(path, text.as_bytes())?
        }
        None => crate::console::out(&text)?,
    }
    Ok(())
}

/// Sweeps of at least this many coordinate-frequency points (about a second) show a
/// progress bar, on an interactive terminal only.
const PROGRESS_POINTS: f64 = 5e7;

/// A progress bar on stderr of `len` steps, when `long` and stderr is a terminal; `None`
/// otherwise, so pipes, files and tests see nothing.
pub fn progress_bar(long: bool, len: usize, prefix: &str, noun: &str) -> Option<ProgressBar> {
    if !(long && std::io::stderr().is_terminal()) {
        return None;
    }
    let bar = ProgressBar::with_draw_target(Some(len as u64), ProgressDrawTarget::stderr());
    let template =
        format!("{{prefix}} [{{bar:40}}] {{pos}}/{{len}} {noun}, {{elapsed}} (eta {{eta}})");
    bar.set_style(
        ProgressStyle::with_template(&template)
            .expect("a valid template")
            .progress_chars("=> "),
    );
    bar.set_prefix(prefix.to_string());
    Some(bar)
}

/// Runs the sweep, warning about frequencies where `Z_ff` is singular. A long sweep shows
/// a progress bar on stderr when stderr is a terminal; pipes, files and tests see nothing.
pub fn compute(model: &Model, sweep: &Sweep) -> Result<FrequencyResponse, Failure> {
    let frequency_hz = sweep.frequencies_hz();
    let points = model.n_free.max(1) as f64 * frequency_hz.len() as f64;
    let bar = progress_bar(
        points >= PROGRESS_POINTS,
        frequency_hz.len(),
        "sweep",
        "frequencies",
    );
    let advance = |n: usize| {
        if let Some(bar) = &bar {
            bar.inc(n as u64);
        }
    };
    let options = SweepOptions {
        progress: bar.as_ref().map(|_| &advance as &(dyn Fn(usize) + Sync)),
        ..SweepOptions::default()
    };
    let result = qcar::frequency_response_with(model, &frequency_hz, &options);
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }
    let frf = result.map_err(|e| Failure::Numerical(e.to_string()))?;
    if !frf.singular_hz.is_empty() {
        let list: Vec<String> = frf
            .singular_hz
            .iter()
            .take(5)
            .map(|f| format!("{} Hz", num(*f, 8)))
            .collect();
        let more = if frf.singular_hz.len() > 5 {
            format!(" and {} more", frf.singular_hz.len() - 5)
        } else {
            String::new()
        };
        crate::console::warn(&format!(
            "the dynamic stiffness is singular at {}{more} (an undamped resonance on the grid, or a floating coordinate at 0 Hz); the responses there are NaN",
            list.join(", ")
        ));
    }
    if !frf.inaccurate.is_empty() {
        let list: Vec<String> = frf
            .inaccurate
            .iter()
            .take(5)
            .map(|f| format!("{} Hz", num(f.frequency_hz, 8)))
            .collect();
        let more = if frf.inaccurate.len() > 5 {
            format!(" and {} more", frf.inaccurate.len() - 5)
        } else {
            String::new()
        };
        let worst = frf
            .inaccurate
            .iter()
            .map(|f| f.relative_error)
            .fold(0.0, f64::max);
        crate::console::warn(&format!(
            "the responses at {}{more} may be less accurate than {:e} relative (estimated error up to {worst:.1e}): the network is too ill-conditioned there for double precision, even after iterative refinement",
            list.join(", "),
            qcar::analysis::ACCURACY_TARGET
        ));
    }
    Ok(frf)
}

pub fn check_outputs(model: &Model, names: &[String]) -> Result<(), Failure> {
    for name in names {
        if model.output(name).is_none() {
            let names: Vec<&str> = model.outputs.iter().map(|o| o.name.as_str()).collect();
            let hint = match suggest(name, names.iter().copied()) {
                Some(s) => format!("did you mean `{s}`?"),
                None => format!("the model's outputs: {}", name_list(&names)),
            };
            return Err(Failure::Usage(format!("unknown output `{name}` ({hint})")));
        }
    }
    Ok(())
}

/// The model's sweep with the command line's changes, checked (see [`check_reach`]).
pub fn sweep_from_args(model: &Model, args: &SweepArgs) -> Result<Sweep, Failure> {
    let mut sweep = model.sweep;
    if let Some(f) = args.from {
        sweep.from_hz = f;
    }
    if let Some(f) = args.to {
        sweep.to_hz = f;
    }
    if let Some(n) = args.points {
        sweep.points = n;
    }
    if args.lin {
        sweep.spacing = Spacing::Lin;
    }
    if args.log {
        sweep.spacing = Spacing::Log;
    }
    validate_sweep(&sweep).map_err(|m| Failure::Usage(format!("bad sweep: {m}")))?;
    check_reach(model, &sweep, args)?;
    Ok(sweep)
}

/// Refuses a sweep that reaches frequencies where the model's dynamic stiffness
/// `K + i w C - w^2 M` cannot be formed in double precision (its responses would be NaN),
/// naming the flag (or the model's sweep) that set the highest frequency.
pub fn check_reach(model: &Model, sweep: &Sweep, args: &SweepArgs) -> Result<(), Failure> {
    let Some((limit_hz, term)) = qcar::analysis::max_frequency_hz(model) else {
        return Ok(());
    };
    let (top, flag) = if sweep.points == 1 {
        (sweep.from_hz, args.from.map(|_| "--from"))
    } else {
        (sweep.to_hz, args.to.map(|_| "--to"))
    };
    if top <= limit_hz {
        return Ok(());
    }
    let origin = match flag {
        Some(flag) => format!("{flag} {} Hz", num(top, 6)),
        None => format!("the sweep of {} (up to {} Hz)", model.name, num(top, 6)),
    };
    let term = match term {
        qcar::analysis::Overflowing::Mass => "w^2 M",
        qcar::analysis::Overflowing::Damping => "w C",
    };
    Err(Failure::Usage(format!(
        "{origin}: above {} Hz the dynamic stiffness of {} overflows double precision \
         ({term} passes {:e}, and its responses would be NaN); end the sweep at {} Hz or below",
        num(limit_hz, 3),
        model.name,
        qcar::analysis::ENTRY_LIMIT,
        num(limit_hz, 3)
    )))
}

/// The channel a study looks at: `--output` (default: the model's only output) and
/// `--input` (default: its only input).
pub fn pick_channel(model: &Model, args: &ChannelArgs) -> Result<(usize, usize), Failure> {
    let output = match &args.output {
        Some(name) => {
            check_outputs(model, std::slice::from_ref(name))?;
            name.as_str()
        }
        None if model.outputs.len() == 1 => model.outputs[0].name.as_str(),
        None => {
            let names: Vec<&str> = model.outputs.iter().map(|o| o.name.as_str()).collect();
            return Err(Failure::Usage(if names.is_empty() {
                format!("{} has no outputs: add an `output` line", model.name)
            } else {
                format!(
                    "{} has several outputs ({}): name one with --output",
                    model.name,
                    name_list(&names)
                )
            }));
        }
    };
    qcar::analysis::channel(model, output, args.input.as_deref()).map_err(crate::eigen::numerical)
}

fn json(model: &Model, frf: &FrequencyResponse, selected: &[usize]) -> String {
    let responses: Vec<serde_json::Value> = selected
        .iter()
        .map(|&i| {
            let r = &frf.responses[i];
            serde_json::json!({
                "output": r.output,
                "input": r.input,
                "re": r.values.iter().map(|v| v.re).collect::<Vec<_>>(),
                "im": r.values.iter().map(|v| v.im).collect::<Vec<_>>(),
            })
        })
        .collect();
    let doc = serde_json::json!({
        "model": model.name,
        "case": model.case,
        "frequency_hz": frf.frequency_hz,
        "responses": responses,
    });
    serde_json::to_string_pretty(&doc).expect("JSON values serialise") + "\n"
}

fn column_prefix(model: &Model, r: &qcar::Response) -> String {
    if model.inputs.len() > 1 {
        format!("{}:{}", r.input, r.output)
    } else {
        r.output.clone()
    }
}

fn csv(model: &Model, frf: &FrequencyResponse, selected: &[usize], sep: char) -> String {
    let mut out = String::from("frequency_hz");
    for &i in selected {
        let p = column_prefix(model, &frf.responses[i]);
        for suffix in ["mag", "db", "phase_deg", "re", "im"] {
            out.push_str(&format!("{sep}{p}_{suffix}"));
        }
    }
    out.push('\n');
    // Formatting floats is most of the time of a long sweep's CSV: rows in blocks, the
    // blocks on all cores, joined in order (the text is the same as one thread's).
    let sep = u8::try_from(sep).expect("an ASCII separator");
    let rows = |range: std::ops::Range<usize>| {
        let mut text = Vec::with_capacity(range.len() * (1 + 5 * selected.len()) * 22);
        let mut buf = zmij::Buffer::new();
        for k in range {
            crate::text::push_exp(&mut text, frf.frequency_hz[k], &mut buf);
            for &i in selected {
                let v = frf.responses[i].values[k];
                let mag = v.norm();
                for x in [
                    mag,
                    20.0 * mag.log10(),
                    v.im.atan2(v.re).to_degrees(),
                    v.re,
                    v.im,
                ] {
                    text.push(sep);
                    crate::text::push_exp(&mut text, x, &mut buf);
                }
            }
            text.push(b'\n');
        }
        String::from_utf8(text).expect("ASCII")
    };
    let n = frf.frequency_hz.len();
    let block = 1024;
    let blocks: Vec<String> = (0..n.div_ceil(block))
        .into_par_iter()
        .map(|b| rows(b * block..((b + 1) * block).min(n)))
        .collect();
    out.reserve_exact(blocks.iter().map(String::len).sum());
    for b in blocks {
        out.push_str(&b);
    }
    out
}

fn table(model: &Model, frf: &FrequencyResponse, selected: &[usize]) -> String {
    let mut header = vec!["f [Hz]".to_string()];
    for &i in selected {
        let p = column_prefix(model, &frf.responses[i]);
        header.extend([format!("|{p}|"), format!("{p} [dB]"), format!("{p} [deg]")]);
    }
    let rows: Vec<Vec<String>> = frf
        .frequency_hz
        .iter()
        .enumerate()
        .map(|(k, f)| {
            let mut row = vec![num(*f, 6)];
            for &i in selected {
                let v = frf.responses[i].values[k];
                row.push(num(v.norm(), 6));
                row.push(format!("{:.2}", 20.0 * v.norm().log10()));
                row.push(format!("{:.2}", v.im.atan2(v.re).to_degrees()));
            }
            row
        })
        .collect();
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    crate::text::table(&header, &rows, 0)
}
