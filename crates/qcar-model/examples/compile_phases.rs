//! Time and heap of each phase of the compiler on one file: read, parse, compile (params,
//! elaborate, lower, check, assemble), per element, and what the result keeps (the model
//! and its matrices).
//!
//!     cargo run --release -p qcar-model --example compile_phases -- FILE [NAME=NUMBER ...]
//!
//! It compiles with `compile_source` (the `qcar` binary's way); with QCAR_WHOLE_TREE set,
//! with `parse` and then `compile_with_loader` on the whole tree, the phases apart.
//!
//! CPU time is the process's (user + system, /proc/self/stat), so a busy machine does not
//! inflate it; memory is resident memory above the start (the allocator is the `qcar`
//! binary's, mimalloc): after each phase, and the peak during it (Linux only).

use qcar_model::{CompileOptions, Override, SourceLoader, compile_source, compile_with_loader};
use qcar_syntax::{FileId, parse, parse_expr};
/// The allocator the `qcar` binary uses, so that resident memory is what it would be.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// Resident bytes now, and the peak since the last reset (`VmRSS`, `VmHWM`).
fn resident() -> (usize, usize) {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let field = |name: &str| {
        status
            .lines()
            .find_map(|l| l.strip_prefix(name))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<usize>().ok())
            .unwrap_or(0)
            * 1024
    };
    (field("VmRSS:"), field("VmHWM:"))
}

/// Starts a new peak (Linux: writing 5 to clear_refs resets `VmHWM` to the current RSS).
fn reset_peak() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

/// User + system CPU seconds of the process so far.
fn cpu() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // Fields after the command's closing parenthesis: utime is the 14th field, stime 15th.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|s| s.parse::<f64>().ok()).unwrap_or(0.0);
    (ticks(11) + ticks(12)) / 100.0
}

/// Imports read relative to the model file's folder (one level: ids by order of asking).
#[derive(Debug)]
struct Files(std::path::PathBuf, Vec<String>);

impl SourceLoader for Files {
    fn load(&mut self, path: &str, _from: FileId) -> Result<(FileId, String), String> {
        let id = match self.1.iter().position(|p| p == path) {
            Some(i) => i,
            None => {
                self.1.push(path.to_string());
                self.1.len() - 1
            }
        };
        let text = std::fs::read_to_string(self.0.join(path)).map_err(|e| e.to_string())?;
        Ok((FileId(id as u32 + 1), text))
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(path) = args.first() else {
        eprintln!("usage: compile_phases FILE [NAME=NUMBER ...]");
        std::process::exit(2);
    };
    let set = args[1..]
        .iter()
        .map(|a| {
            let (name, value) = a.split_once('=').expect("NAME=EXPR");
            Override {
                name: name.to_string(),
                value: parse_expr(value, FileId::COMMAND_LINE).expect("a valid expression"),
            }
        })
        .collect();
    let options = CompileOptions {
        set,
        ..CompileOptions::default()
    };

    let mut rows = Vec::new();
    let mut phase = |name: &str, t0: f64| {
        let t = cpu();
        let (live, peak) = resident();
        rows.push((name.to_string(), t - t0, live, peak));
        reset_peak();
        t
    };
    let t = cpu();
    let (start_rss, _) = resident();
    reset_peak();
    let source = std::fs::read_to_string(path).expect("a readable UTF-8 file");
    let t = phase("read", t);
    let dir = std::path::Path::new(path)
        .parent()
        .unwrap_or(std::path::Path::new("."));
    let mut files = Files(dir.to_path_buf(), Vec::new());
    let model = if std::env::var_os("QCAR_WHOLE_TREE").is_some() {
        let parsed = parse(&source, FileId::MAIN);
        assert!(
            parsed.errors.is_empty(),
            "syntax errors: {:?}",
            parsed.errors
        );
        let t = phase("parse (whole tree)", t);
        let model = compile_with_loader(&parsed.file, &options, Some(&mut files));
        let t = phase("compile", t);
        drop(parsed);
        let _ = phase("drop the tree", t);
        model
    } else {
        let model = compile_source(&source, &options, Some(&mut files));
        let _ = phase("parse + compile", t);
        model
    };
    let model = match model {
        Ok(m) => m,
        Err(d) => panic!("compile errors: {:?}", &d[..d.len().min(3)]),
    };
    drop(source);

    let n = model.elements.len().max(1) as f64;
    let m = &model.matrices;
    let bytes = |nnz: usize, cols: usize, value: usize| nnz * (8 + value) + (cols + 1) * 8;
    let matrices = bytes(m.mass.compute_nnz(), m.mass.ncols(), 8)
        + bytes(m.damping.compute_nnz(), m.damping.ncols(), 8)
        + bytes(m.stiffness.compute_nnz(), m.stiffness.ncols(), 16);
    println!(
        "{path}: {} elements, {} coordinates",
        model.elements.len(),
        model.coords.len()
    );
    println!(
        "{:<22} {:>8} {:>9} {:>9} {:>9}",
        "phase", "cpu s", "us/el", "RSS B/el", "peak B/el"
    );
    for (name, dt, live, peak) in &rows {
        println!(
            "{name:<22} {dt:>8.3} {:>9.3} {:>9.0} {:>9.0}",
            dt / n * 1e6,
            live.saturating_sub(start_rss) as f64 / n,
            peak.saturating_sub(start_rss) as f64 / n
        );
    }
    let total: f64 = rows.iter().map(|r| r.1).sum();
    println!(
        "total: {total:.3} s cpu, {:.3} us per element; the matrices' own arrays {:.0} B/el",
        total / n * 1e6,
        matrices as f64 / n,
    );
}
