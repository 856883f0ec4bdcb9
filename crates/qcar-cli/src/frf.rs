//! `qcar frf`: the frequency sweep as a table, CSV or JSON.

use crate::emit::Format;
use crate::load::load;
use crate::text::num;
use crate::{ChannelArgs, Failure, FrfArgs, SweepArgs};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use qcar::SweepOptions;
use qcar::analysis::FrequencyResponse;
use qcar::model::{Model, Spacing, Sweep, validate_sweep};
use qcar::syntax::{name_list, suggest};
use rayon::prelude::*;
use std::io::{IsTerminal, Write};

pub fn run(args: &FrfArgs) -> Result<(), Failure> {
    let format = args
        .out
        .format("frf", &[Format::Table, Format::Csv, Format::Json])?;
    let loaded = load(&args.model)?;
    let model = &loaded.model;
    let sweep = sweep_from_args(model, &args.sweep)?;
    check_outputs(model, &args.output)?;
    let shard = args
        .shard
        .as_deref()
        .map(crate::shard::Shard::from_arg)
        .transpose()?;
    let mut grid = sweep.frequencies_hz();
    let shard_json = shard.map(|s| {
        let (first, last) = s.range(grid.len());
        let mut job = format!("frf on {sweep}");
        for set in &args.model.set {
            job.push_str(&format!(", --set {set}"));
        }
        let json = s.json(grid.len(), job);
        grid.truncate(last);
        grid.drain(..first);
        json
    });
    let frf = compute_on(model, grid)?;
    let selected: Vec<usize> = frf
        .responses
        .iter()
        .enumerate()
        .filter(|(_, r)| args.output.is_empty() || args.output.contains(&r.output))
        .map(|(i, _)| i)
        .collect();
    // Streamed: the text of a long sweep is many times the size of its numbers, and is
    // written as it is formatted, never held whole (`frf --points 1e7` in JSON needed
    // 4.5 GB as one string).
    let fill = |w: &mut dyn Write| match format {
        Format::Json => json_to(
            w,
            model,
            &args.model.set,
            &frf,
            &selected,
            shard_json.as_ref(),
        ),
        Format::Csv => csv_to(w, &frf, &selected, ','),
        Format::Table => table_to(w, model, &frf, &selected),
    };
    args.out.write_stream(&loaded.sources.paths(), fill)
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
    compute_on(model, sweep.frequencies_hz())
}

/// As [`compute`], on the given frequencies (Hz).
pub fn compute_on(model: &Model, frequency_hz: Vec<f64>) -> Result<FrequencyResponse, Failure> {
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
            let file = if looks_like_a_file(name) {
                format!("; --output names a channel of the model: to write a file, use -o {name}")
            } else {
                String::new()
            };
            return Err(Failure::Usage(format!(
                "unknown output `{name}` ({hint}){file}"
            )));
        }
    }
    Ok(())
}

/// A value of `--output` that reads as a file name (a path separator, or an extension
/// of a file qcar reads or writes) was meant for `-o`.
pub fn looks_like_a_file(name: &str) -> bool {
    const EXTENSIONS: [&str; 10] = [
        "csv", "json", "png", "svg", "txt", "tsv", "mtx", "npz", "dat", "qcar",
    ];
    name.contains(['/', '\\'])
        || std::path::Path::new(name)
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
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

/// The document `{"model", "case", "frequency_hz", "responses": [{"output", "input",
/// "re", "im"}]}` as `serde_json::to_string_pretty` writes it (the same bytes), written as
/// it goes; a NaN (a singular frequency) is `null`, as serde_json writes it.
fn json_to(
    w: &mut dyn Write,
    model: &Model,
    set: &[String],
    frf: &FrequencyResponse,
    selected: &[usize],
    shard: Option<&serde_json::Value>,
) -> std::io::Result<()> {
    fn string(w: &mut dyn Write, s: &str) -> std::io::Result<()> {
        serde_json::to_writer(&mut *w, s).map_err(std::io::Error::other)
    }
    fn numbers(
        w: &mut dyn Write,
        indent: &str,
        values: &mut dyn ExactSizeIterator<Item = f64>,
    ) -> std::io::Result<()> {
        if values.len() == 0 {
            return w.write_all(b"[]");
        }
        w.write_all(b"[")?;
        for (k, x) in values.enumerate() {
            w.write_all(if k == 0 { b"\n" } else { b",\n" })?;
            w.write_all(indent.as_bytes())?;
            w.write_all(b"  ")?;
            serde_json::to_writer(&mut *w, &x).map_err(std::io::Error::other)?;
        }
        write!(w, "\n{indent}]")
    }
    w.write_all(b"{\n  \"model\": ")?;
    string(w, &model.name)?;
    w.write_all(b",\n  \"case\": ")?;
    match &model.case {
        Some(case) => string(w, case)?,
        None => w.write_all(b"null")?,
    }
    w.write_all(b",\n  \"set\": ")?;
    // Nested one level down, as `to_string_pretty` (and so `qcar merge`) writes it.
    let text =
        serde_json::to_string_pretty(&crate::emit::set_json(set)).map_err(std::io::Error::other)?;
    w.write_all(text.replace('\n', "\n  ").as_bytes())?;
    if let Some(shard) = shard {
        // Which block of the grid this is, for `qcar merge`: a small object, written as
        // `to_string_pretty` nests it one level down.
        let text = serde_json::to_string_pretty(shard).map_err(std::io::Error::other)?;
        w.write_all(b",\n  \"shard\": ")?;
        w.write_all(text.replace('\n', "\n  ").as_bytes())?;
    }
    w.write_all(b",\n  \"frequency_hz\": ")?;
    numbers(w, "  ", &mut frf.frequency_hz.iter().copied())?;
    w.write_all(b",\n  \"responses\": ")?;
    if selected.is_empty() {
        w.write_all(b"[]")?;
    } else {
        w.write_all(b"[")?;
        for (n, &i) in selected.iter().enumerate() {
            let r = &frf.responses[i];
            w.write_all(if n == 0 { b"\n" } else { b",\n" })?;
            w.write_all(b"    {\n      \"output\": ")?;
            string(w, &r.output)?;
            w.write_all(b",\n      \"input\": ")?;
            string(w, &r.input)?;
            w.write_all(b",\n      \"re\": ")?;
            numbers(w, "      ", &mut r.values.iter().map(|v| v.re))?;
            w.write_all(b",\n      \"im\": ")?;
            numbers(w, "      ", &mut r.values.iter().map(|v| v.im))?;
            w.write_all(b"\n    }")?;
        }
        w.write_all(b"\n  ]")?;
    }
    w.write_all(b"\n}\n")
}

/// `OUTPUT/INPUT`, the channel, whatever the number of inputs (a column's name does not
/// change when the model gains an input).
fn column_prefix(r: &qcar::Response) -> String {
    format!("{}/{}", r.output, r.input)
}

fn csv_to(
    w: &mut dyn Write,
    frf: &FrequencyResponse,
    selected: &[usize],
    sep: char,
) -> std::io::Result<()> {
    let mut header = String::from("frequency_hz");
    for &i in selected {
        let p = column_prefix(&frf.responses[i]);
        for suffix in ["mag", "db", "phase_deg", "re", "im"] {
            header.push_str(&format!("{sep}{p}_{suffix}"));
        }
    }
    header.push('\n');
    w.write_all(header.as_bytes())?;
    // Formatting floats is most of the time of a long sweep's CSV: rows in blocks, the
    // blocks of a batch on all cores, written in order (the text is the same as one
    // thread's), one batch in memory at a time.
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
        text
    };
    let n = frf.frequency_hz.len();
    let block = 1024;
    let batch = 64;
    let n_blocks = n.div_ceil(block);
    for first in (0..n_blocks).step_by(batch) {
        let blocks: Vec<Vec<u8>> = (first..(first + batch).min(n_blocks))
            .into_par_iter()
            .map(|b| rows(b * block..((b + 1) * block).min(n)))
            .collect();
        for b in blocks {
            w.write_all(&b)?;
        }
    }
    Ok(())
}

fn table_to(
    w: &mut dyn Write,
    model: &Model,
    frf: &FrequencyResponse,
    selected: &[usize],
) -> std::io::Result<()> {
    let mut header = vec!["f [Hz]".to_string()];
    for &i in selected {
        // For people the output alone where the model has one input.
        let r = &frf.responses[i];
        let p = if model.inputs.len() > 1 {
            column_prefix(r)
        } else {
            r.output.clone()
        };
        header.extend([format!("|{p}|"), format!("{p} [dB]"), format!("{p} [deg]")]);
    }
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    let row = |k: usize, cells: &mut Vec<String>| {
        cells.push(num(frf.frequency_hz[k], 6));
        for &i in selected {
            let v = frf.responses[i].values[k];
            cells.push(num(v.norm(), 6));
            cells.push(format!("{:.2}", 20.0 * v.norm().log10()));
            cells.push(format!("{:.2}", v.im.atan2(v.re).to_degrees()));
        }
    };
    crate::text::table_to(w, &header, frf.frequency_hz.len(), &row)
}
