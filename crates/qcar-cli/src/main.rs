//! `qcar`: the command-line tool. A thin layer over the library: it reads files, parses
//! command-line overrides, calls the compiler and analyses, and writes tables, CSV, JSON
//! and Matrix Market files. Exit codes: 0 success, 1 numerical failure, 2 invalid model
//! or usage.

// Printing goes through `console`: these macros panic when a stream cannot be written.
#![deny(clippy::print_stdout, clippy::print_stderr)]

mod analyze;
mod check;
mod compare;
mod console;
mod diagnostics;
mod eigen;
mod emit;
mod frf;
mod load;
mod lowest;
mod matrices;
mod merge;
mod npz;
mod output;
mod peaks;
mod plot;
mod quantity;
mod ride;
mod shard;
mod snapshot;
mod study;
mod text;
mod tune;

use clap::{Args, Parser, Subcommand, ValueEnum};

/// A compiled model is many small allocations (names, forms, AST nodes); mimalloc makes
/// them and their release several times cheaper than the system allocator. It is built
/// without transparent huge pages (`no_thp`), whose page clearing made large models'
/// times swing between 0.8 s and 4 s.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    name = "qcar",
    version,
    about = "Compile and analyse linear lumped mechanical networks (.qcar models)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Parse and compile a model; list its coordinates, elements, inputs, outputs and warnings.
    Check(CheckArgs),
    /// Write the assembled M, C, K and the input columns (JSON, or Matrix Market files).
    Matrices(MatricesArgs),
    /// Frequency response of the model's outputs to its inputs.
    Frf(FrfArgs),
    /// The main job: a one-screen summary of the model and its responses.
    Analyze(AnalyzeArgs),
    /// Poles: roots of det(l^2 M + l C + K), one of each pair (Im >= 0).
    Poles(EigenArgs),
    /// Zeros (antiresonances) of one output/input channel.
    Zeros(ZerosArgs),
    /// Undamped modes of (Re K, M): frequencies, shapes, modal masses, participation.
    Modes(EigenArgs),
    /// Resonance peaks and antiresonance notches of each response, refined far below the
    /// grid spacing.
    Peaks(PeaksArgs),
    /// Where model A's |T| is below model B's (and at least --factor times below).
    Compare(CompareArgs),
    /// Solve for the parameter value that puts a zero or a pole at a frequency (--zero-at,
    /// --pole-at), or the largest |T| in a band at a level (--peak-at).
    Tune(TuneArgs),
    /// A parameter study: peaks, notches, zeros and poles for each value of a parameter.
    Sweep(StudyArgs),
    /// Draw responses (transmissibility, Bode) or a pole-zero map to SVG or PNG.
    Plot(PlotArgs),
    /// RMS of the outputs on an ISO 8608 random road at a speed (ISO 2631-1 weighting).
    Ride(RideArgs),
    /// Join the outputs of `frf --shard` or `sweep --shard` (CSV or JSON) into one, in order.
    Merge(MergeArgs),
    /// Snapshot tests of your models: write (`--update`) or check their poles, zeros,
    /// modes, peaks and notches against a JSON per model, at a relative tolerance.
    Snapshot(SnapshotArgs),
    /// Print a shell completion script: `qcar completions bash > ~/.local/share/bash-completion/completions/qcar`.
    Completions(CompletionsArgs),
    /// Print the man page (roff), or write one page per command into --dir.
    Man(ManArgs),
}

#[derive(Args, Debug)]
pub struct SnapshotArgs {
    /// The models, FILE or FILE@CASE (one snapshot file each).
    #[arg(value_name = "MODEL[@CASE]", required = true)]
    pub models: Vec<String>,
    /// The folder of the snapshot files (DIR/FILE.json, DIR/FILE@CASE.json).
    #[arg(long, value_name = "DIR")]
    pub dir: PathBuf,
    /// Write the snapshots from the current results instead of checking them.
    #[arg(long)]
    pub update: bool,
    /// Relative tolerance of the check: |a - b| <= rtol * max(|a|, |b|).
    #[arg(long, value_name = "R", default_value_t = 1e-9)]
    pub rtol: f64,
    /// Override a param in every model: NAME=EXPR (repeatable).
    #[arg(long = "set", value_name = "NAME=EXPR")]
    pub set: Vec<String>,
}

#[derive(Args, Debug)]
pub struct CompletionsArgs {
    /// The shell.
    #[arg(value_enum)]
    pub shell: clap_complete::Shell,
}

#[derive(Args, Debug)]
pub struct ManArgs {
    /// Write qcar.1 and one qcar-COMMAND.1 per command into this folder instead of
    /// printing qcar.1.
    #[arg(long, value_name = "DIR")]
    pub dir: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub struct RideArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// The road: an ISO 8608 class A..H (geometric mean Gd(n0) = 16e-6 * 4^k m^3, n0 = 0.1
    /// cycle/m), or Gd(n0) itself in m^3 (`64e-6m^3`).
    #[arg(long, value_name = "CLASS|GD0", allow_hyphen_values = true)]
    pub road: String,
    /// The road's waviness w, Gd(n) ~ n^-w (default 2).
    #[arg(long, value_name = "W")]
    pub waviness: Option<f64>,
    /// The speed (`20m/s`, `72km/h`), a list (`10m/s,20m/s`) or a range LO..HI:N
    /// (`10m/s..40m/s:7`): one row per speed. The model's param `speed`, if it has one,
    /// takes each value.
    #[arg(long, value_name = "V")]
    pub speed: String,
    /// The band of the RMS (default: the model's sweep), e.g. 0.5..80Hz; `all` for 0 Hz
    /// to infinity.
    #[arg(long, value_name = "LO..HI")]
    pub band: Option<String>,
    /// Weight an acceleration output by ISO 2631-1 Wk (vertical) or Wd (horizontal):
    /// OUTPUT=wk|wd|none (repeatable).
    #[arg(long, value_name = "OUTPUT=W")]
    pub weight: Vec<String>,
    /// Only this output channel (the name of an `output` of the model, not a file: that
    /// is -o; repeatable); default all.
    #[arg(long)]
    pub output: Vec<String>,
    #[command(flatten)]
    pub out: emit::OutArgs,
}

/// The frequency grid, overriding the model's `sweep`.
#[derive(Args, Debug, Clone, Default)]
pub struct SweepArgs {
    /// Sweep start: Hz, or with a unit (`0.1`, `150Hz`, `0.15kHz`, `942.5rad/s`).
    #[arg(long, value_name = "FREQ", value_parser = quantity::parse_hz)]
    pub from: Option<f64>,
    /// Sweep end: Hz, or with a unit.
    #[arg(long, value_name = "FREQ", value_parser = quantity::parse_hz)]
    pub to: Option<f64>,
    /// Number of frequencies.
    #[arg(long)]
    pub points: Option<usize>,
    /// Linearly spaced frequencies.
    #[arg(long, conflicts_with = "log")]
    pub lin: bool,
    /// Logarithmically spaced frequencies.
    #[arg(long)]
    pub log: bool,
}

/// The channel of a study: one output (default: the model's only one) and one input.
#[derive(Args, Debug, Clone)]
pub struct ChannelArgs {
    /// The output channel: the name of an `output` of the model (default: its only one).
    /// Not a file.
    #[arg(long)]
    pub output: Option<String>,
    /// The input (default: the model's only input).
    #[arg(long)]
    pub input: Option<String>,
}

#[derive(Args, Debug)]
pub struct CheckArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    #[command(flatten)]
    pub out: emit::OutArgs,
}

#[derive(Args, Debug)]
pub struct AnalyzeArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    #[command(flatten)]
    pub out: emit::OutArgs,
    /// Also draw the responses to this file (.svg or .png).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub struct PeaksArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Only this output channel (the name of an `output` of the model, not a file;
    /// repeatable); default all.
    #[arg(long)]
    pub output: Vec<String>,
    /// Only this input; default all.
    #[arg(long)]
    pub input: Option<String>,
    #[command(flatten)]
    pub sweep: SweepArgs,
    #[command(flatten)]
    pub out: emit::OutArgs,
}

#[derive(Args, Debug)]
pub struct CompareArgs {
    /// Model A: FILE or FILE@CASE.
    #[arg(value_name = "A[@CASE]")]
    pub a: String,
    /// Model B: FILE or FILE@CASE.
    #[arg(value_name = "B[@CASE]")]
    pub b: String,
    /// Also report where A is at least this many times below B.
    #[arg(long, default_value_t = 2.0)]
    pub factor: f64,
    #[command(flatten)]
    pub channel: ChannelArgs,
    /// The case for a model named without `@CASE`.
    #[arg(long)]
    pub case: Option<String>,
    /// Override a param in both models: NAME=EXPR (repeatable).
    #[arg(long = "set", value_name = "NAME=EXPR")]
    pub set: Vec<String>,
    /// Override a param in model A only (repeatable).
    #[arg(long = "set-a", value_name = "NAME=EXPR")]
    pub set_a: Vec<String>,
    /// Override a param in model B only (repeatable).
    #[arg(long = "set-b", value_name = "NAME=EXPR")]
    pub set_b: Vec<String>,
    /// The frequency grid (default: model A's sweep).
    #[command(flatten)]
    pub sweep: SweepArgs,
    /// Also the ride RMS of A and B on this road (ISO 8608 class A..H or Gd(n0) in m^3)
    /// for each output both models have; needs --speed.
    #[arg(long, value_name = "CLASS|GD0", allow_hyphen_values = true)]
    pub road: Option<String>,
    /// The road's waviness w (default 2).
    #[arg(long, value_name = "W")]
    pub waviness: Option<f64>,
    /// One speed for the ride RMS (`20m/s`); a model's param `speed` takes it (also for
    /// the comparison of |T|).
    #[arg(long, value_name = "V")]
    pub speed: Option<String>,
    /// The band of the ride RMS (default: the comparison's sweep, model A's or --from/--to),
    /// e.g. 0.5..80Hz, or `all` for 0 Hz to infinity.
    #[arg(long, value_name = "LO..HI")]
    pub ride_band: Option<String>,
    /// Weight an acceleration output by ISO 2631-1: OUTPUT=wk|wd|none (repeatable).
    #[arg(long, value_name = "OUTPUT=W")]
    pub weight: Vec<String>,
    #[command(flatten)]
    pub out: emit::OutArgs,
    #[arg(long, value_enum, default_value_t = DiagnosticFormat::Rich)]
    pub diagnostic_format: DiagnosticFormat,
}

#[derive(Args, Debug)]
#[command(group(clap::ArgGroup::new("target").required(true).args(["zero_at", "pole_at", "peak_at"])))]
pub struct TuneArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// The param to solve for (a top-level `param`, or `INSTANCE.PARAM`).
    #[arg(long)]
    pub param: String,
    /// Put a zero of the channel at this frequency (Hz, or with a unit).
    #[arg(long, value_name = "FREQ", value_parser = quantity::parse_hz)]
    pub zero_at: Option<f64>,
    /// Put a pole of the model at this frequency (natural frequency |s|/2pi).
    #[arg(long, value_name = "FREQ", value_parser = quantity::parse_hz)]
    pub pole_at: Option<f64>,
    /// Make the largest |T| in --band equal this level: dB (`7`, `7dB`).
    #[arg(long, value_name = "DB", value_parser = parse_db, allow_hyphen_values = true)]
    pub peak_at: Option<f64>,
    /// The band of --peak-at (default: the whole sweep), e.g. 0..20Hz.
    #[arg(long, value_name = "LO..HI", value_parser = quantity::parse_band_hz)]
    pub band: Option<(f64, f64)>,
    /// Search the param only in LO..HI, with units (`0.1kg..2kg`); default: widen from
    /// its value by factors of 2.
    #[arg(long, value_name = "LO..HI")]
    pub range: Option<String>,
    #[command(flatten)]
    pub channel: ChannelArgs,
    /// The grid for the peaks before and after.
    #[command(flatten)]
    pub sweep: SweepArgs,
    #[command(flatten)]
    pub out: emit::OutArgs,
}

#[derive(Args, Debug)]
pub struct StudyArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// NAME=V1,V2,... (expressions with units: `ks=15kN/m,20kN/m`) or NAME=LO..HI:N (N
    /// values, linear; NAME=LO..HI:N:log for geometric spacing): `ks=15kN/m..30kN/m:4`.
    #[arg(long, value_name = "NAME=VALUES")]
    pub param: String,
    /// What to report per value (comma-separated): low-peak, max, peaks, notches, zeros,
    /// poles, ride. Default: all but ride.
    #[arg(long, value_delimiter = ',', value_enum)]
    pub metric: Vec<Metric>,
    /// The band of `max`, `peaks` and `notches` (default: the whole sweep), e.g. 100..250Hz.
    #[arg(long, value_name = "LO..HI", value_parser = quantity::parse_band_hz)]
    pub band: Option<(f64, f64)>,
    /// The band of `low-peak`.
    #[arg(long, value_name = "LO..HI", value_parser = quantity::parse_band_hz, default_value = "0..20Hz")]
    pub low_band: (f64, f64),
    /// Run only part K of N of the values (contiguous blocks, in order): K/N, or `auto` in
    /// a Slurm array job (SLURM_ARRAY_TASK_ID / _COUNT), `auto/N` in a Kubernetes indexed
    /// Job (JOB_COMPLETION_INDEX). `qcar merge` joins the shards.
    #[arg(long, value_name = "K/N|auto")]
    pub shard: Option<String>,
    /// CSV: leave out the header line (to append shards).
    #[arg(long)]
    pub no_header: bool,
    /// The output channel: the name of an `output` of the model, not a file (default:
    /// its only one). `--metric ride` takes several (repeatable; default all outputs);
    /// the other metrics take one.
    #[arg(long)]
    pub output: Vec<String>,
    /// The input (default: the model's only input); not used by `ride`, whose road drives
    /// every independent input.
    #[arg(long)]
    pub input: Option<String>,
    /// `ride`: the road, an ISO 8608 class A..H or Gd(n0) in m^3 (`64e-6m^3`).
    #[arg(long, value_name = "CLASS|GD0", allow_hyphen_values = true)]
    pub road: Option<String>,
    /// `ride`: the road's waviness w (default 2).
    #[arg(long, value_name = "W")]
    pub waviness: Option<f64>,
    /// `ride`: one speed (`20m/s`, `72km/h`); the model's param `speed`, if it has one,
    /// takes it for every metric. Not needed when the study's param is `speed`.
    #[arg(long, value_name = "V")]
    pub speed: Option<String>,
    /// `ride`: the band of the RMS (default: the sweep), e.g. 0.5..80Hz, or `all` for 0 Hz
    /// to infinity. (`--band` is the band of max, peaks and notches.)
    #[arg(long, value_name = "LO..HI")]
    pub ride_band: Option<String>,
    /// `ride`: weight an acceleration output by ISO 2631-1, OUTPUT=wk|wd|none (repeatable).
    #[arg(long, value_name = "OUTPUT=W")]
    pub weight: Vec<String>,
    #[command(flatten)]
    pub sweep: SweepArgs,
    #[command(flatten)]
    pub out: emit::OutArgs,
}

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    /// The largest |T| in --low-band.
    LowPeak,
    /// The largest |T| in --band.
    Max,
    /// Every refined peak in --band.
    Peaks,
    /// Every refined notch in --band.
    Notches,
    /// The channel's zeros (oscillatory ones, natural frequency).
    Zeros,
    /// The model's poles (natural frequency and damping ratio).
    Poles,
    /// The RMS of each output on a random road (--road, --speed, --ride-band, --weight).
    Ride,
}

#[derive(Args, Debug)]
pub struct PlotArgs {
    /// One or more models, FILE or FILE@CASE: one curve each.
    #[arg(value_name = "MODEL[@CASE]", required = true)]
    pub models: Vec<String>,
    /// The figure: .svg or .png.
    #[arg(short = 'o', long = "output-file", value_name = "FILE")]
    pub output_file: PathBuf,
    #[arg(long, value_enum, default_value_t = PlotKind::Transmissibility)]
    pub kind: PlotKind,
    /// The magnitude axis: dB, linear, or logarithmic |T| (`--kind psd` is always log-log).
    #[arg(long, value_enum, default_value_t = Scale::Db)]
    pub scale: Scale,
    /// The output channel: the name of an `output` of the model, not a file (that is -o;
    /// default: its only one). `--kind psd`: repeatable, default all outputs.
    #[arg(long)]
    pub output: Vec<String>,
    /// The input (default: the model's only input). Not for `--kind psd`, where the road
    /// drives every independent displacement input.
    #[arg(long)]
    pub input: Option<String>,
    /// `--kind psd`: the road, an ISO 8608 class A..H or Gd(n0) in m^3 (`64e-6m^3`).
    #[arg(long, value_name = "CLASS|GD0")]
    pub road: Option<String>,
    /// `--kind psd`: the road's waviness w, Gd(n) ~ n^-w (default 2).
    #[arg(long, value_name = "W")]
    pub waviness: Option<f64>,
    /// `--kind psd`: the speed, one value (`20m/s`, `72km/h`); the model's param `speed`,
    /// if it has one, takes it.
    #[arg(long, value_name = "V")]
    pub speed: Option<String>,
    /// `--kind psd`: draw the ISO 2631-1 weighted PSD |W|^2 S of an acceleration output
    /// instead of S: OUTPUT=wk|wd|none (repeatable). Only the weighted curve is drawn.
    #[arg(long, value_name = "OUTPUT=W")]
    pub weight: Vec<String>,
    /// The case for a model named without `@CASE`.
    #[arg(long)]
    pub case: Option<String>,
    /// Override a param in every model: NAME=EXPR (repeatable).
    #[arg(long = "set", value_name = "NAME=EXPR")]
    pub set: Vec<String>,
    /// One curve per value of a param (at most 50): NAME=V1,V2,... or NAME=LO..HI:N[:log].
    #[arg(long, value_name = "NAME=VALUES")]
    pub param: Option<String>,
    /// The figure's title (default: the models' names).
    #[arg(long)]
    pub title: Option<String>,
    /// Size in pixels, WIDTHxHEIGHT.
    #[arg(long, default_value = "900x600")]
    pub size: String,
    /// `--kind bode`: draw the phase wrapped into (-180, 180] degrees. By default it is
    /// unwrapped (continuous across +-180, as python-control and MATLAB draw it).
    #[arg(long)]
    pub wrap_phase: bool,
    /// The frequency grid (default: each model's own sweep); `--lin` also makes the
    /// frequency axis linear.
    #[command(flatten)]
    pub sweep: SweepArgs,
    #[arg(long, value_enum, default_value_t = DiagnosticFormat::Rich)]
    pub diagnostic_format: DiagnosticFormat,
}

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlotKind {
    /// |T| against a log-frequency axis, one curve per model.
    Transmissibility,
    /// Magnitude and phase.
    Bode,
    /// Poles (x) and zeros (o) in the s-plane, in Hz.
    Polezero,
    /// The PSD of outputs on a random road (--road, --speed), log-log, one curve per
    /// model and output.
    Psd,
}

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    Db,
    Linear,
    Log,
}

#[derive(Args, Debug)]
pub struct EigenArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    #[command(flatten)]
    pub out: emit::OutArgs,
    /// Only the K of smallest |s| (poles) or lowest frequency (modes), by a sparse
    /// shift-invert Krylov method: any model size.
    #[arg(long, value_name = "K")]
    pub lowest: Option<usize>,
}

#[derive(Args, Debug)]
pub struct ZerosArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// The output of the channel: the name of an `output` of the model (not a file).
    #[arg(long)]
    pub output: String,
    /// The input of the channel (default: the model's only input).
    #[arg(long)]
    pub input: Option<String>,
    #[command(flatten)]
    pub out: emit::OutArgs,
}

#[derive(Args, Debug, Clone)]
pub struct ModelArgs {
    /// The .qcar file, or FILE@CASE to evaluate it under one of its cases.
    #[arg(value_name = "MODEL[@CASE]")]
    pub model: String,
    /// Evaluate the parameters under this `case` of the file.
    #[arg(long)]
    pub case: Option<String>,
    /// Override a param: NAME=EXPR, e.g. `--set mis=0.05kg`, `--set beta=4` (repeatable);
    /// a param with a dimension needs a unit.
    #[arg(long = "set", value_name = "NAME=EXPR")]
    pub set: Vec<String>,
    /// How to print diagnostics.
    #[arg(long, value_enum, default_value_t = DiagnosticFormat::Rich)]
    pub diagnostic_format: DiagnosticFormat,
}

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum DiagnosticFormat {
    /// Source line, caret and hints.
    Rich,
    /// One `file:line:col: severity: message` line each; a problem with no place in a
    /// file (a file that cannot be read, an unknown case) is one `severity: message` line.
    Short,
}

#[derive(Args, Debug)]
pub struct MatricesArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// How to write the matrices: json (dense M, C, K and input columns), mtx (Matrix
    /// Market files), npz (numpy's .npz: sparse CSC M, C, K, the input and output
    /// matrices, names) or state-space (the real descriptor system E x' = A x + B u,
    /// y = C x + D u as JSON). Default: from the extension of -o (.json, .npz), else json.
    #[arg(long, value_enum)]
    pub format: Option<MatrixFormat>,
    /// json, state-space: the output file (default stdout). npz: the file (required).
    /// mtx: the path prefix of the files (default: the model's name), written as
    /// PREFIX_M.mtx, PREFIX_C.mtx, PREFIX_K.mtx, PREFIX_B.mtx, PREFIX_coords.txt and
    /// PREFIX_inputs.txt.
    #[arg(short = 'o', long = "output-file", value_name = "PATH")]
    pub output_file: Option<PathBuf>,
}

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum MatrixFormat {
    /// One JSON document (dense M, C, K, input columns).
    Json,
    /// Matrix Market files, one per matrix.
    Mtx,
    /// numpy's .npz: sparse CSC M, C, K, the input and output matrices, names (-o F.npz).
    Npz,
    /// The real descriptor system E x' = A x + B u, y = C x + D u as JSON.
    StateSpace,
}

#[derive(Args, Debug)]
pub struct FrfArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Only this output channel (the name of an `output` of the model, not a file: that
    /// is -o; repeatable); default all.
    #[arg(long)]
    pub output: Vec<String>,
    /// The frequency grid (default: the model's `sweep`).
    #[command(flatten)]
    pub sweep: SweepArgs,
    /// Sweep only part K of N of the grid's frequencies (contiguous blocks, in order):
    /// K/N, or `auto` in a Slurm array job (SLURM_ARRAY_TASK_ID / _COUNT), `auto/N` in a
    /// Kubernetes indexed Job (JOB_COMPLETION_INDEX). `qcar merge` joins the shards.
    #[arg(long, value_name = "K/N|auto")]
    pub shard: Option<String>,
    #[command(flatten)]
    pub out: emit::OutArgs,
}

#[derive(Args, Debug)]
pub struct MergeArgs {
    /// The shards' outputs (CSV or JSON of `qcar frf --shard` or `qcar sweep --shard`), in
    /// any order.
    #[arg(required = true, value_name = "FILE")]
    pub files: Vec<PathBuf>,
    /// Write to this file instead of stdout.
    #[arg(short = 'o', long = "output-file", value_name = "FILE")]
    pub output_file: Option<PathBuf>,
}

/// A level in dB: `7`, `7dB`, `-3.5 dB`.
fn parse_db(text: &str) -> Result<f64, String> {
    let t = text.trim();
    let number = t.strip_suffix("dB").unwrap_or(t).trim();
    number
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| format!("`{t}`: expected a level in dB, e.g. 7 or 7dB"))
}

/// Why a command failed, and so which exit code it gets.
#[derive(Debug)]
pub enum Failure {
    /// Invalid model or usage (diagnostics are already printed): exit 2.
    Invalid,
    /// A command-line problem, printed as one line: exit 2.
    Usage(String),
    /// A numerical failure: exit 1.
    Numerical(String),
}

/// Address space each worker thread is given under a limit (`ulimit -v`): its stack and
/// the allocator's reservations. Measured on a 5-DOF model: 8 threads ran in 41 MB, 32
/// needed 550 MB (mimalloc reserves its arenas a gigabyte at a time) and 64 aborted in 2 GB.
const ADDRESS_SPACE_PER_THREAD: u64 = 256 << 20;

/// Under a limit on the address space, as many rayon workers as fit in it (at least one,
/// at most the cores): without a limit each core gets one, and on a machine with many
/// cores the allocator's reservations aborted small models in 2 GB. `RAYON_NUM_THREADS`
/// asks for a number, which is also held to what fits.
fn limit_threads() {
    #[cfg(unix)]
    {
        let Some(limit) = rustix::process::getrlimit(rustix::process::Resource::As).current else {
            return;
        };
        let wanted = std::env::var("RAYON_NUM_THREADS")
            .ok()
            .and_then(|n| n.trim().parse::<usize>().ok())
            .filter(|&n| n > 0)
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
        let fit = (limit / ADDRESS_SPACE_PER_THREAD).clamp(1, wanted as u64) as usize;
        // An error means the pool exists already; nothing to do then.
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(fit)
            .build_global();
    }
}

fn main() -> ExitCode {
    // A write past the file-size limit (`ulimit -f`) raises SIGXFSZ, whose default action
    // kills the process with a temporary output file left behind. With a handler the
    // write fails with EFBIG instead, and the output writer cleans up and says why.
    #[cfg(unix)]
    let _ = signal_hook::flag::register(
        signal_hook::consts::SIGXFSZ,
        std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false)),
    );
    // clap's help, version and usage errors go through `console` too, so a full or
    // closed stream is handled as for every other output.
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return clap_exit(&e),
    };
    limit_threads();
    let result = match &cli.command {
        Command::Check(args) => check::run(args),
        Command::Matrices(args) => matrices::run(args),
        Command::Frf(args) => frf::run(args),
        Command::Analyze(args) => analyze::run(args),
        Command::Peaks(args) => peaks::run(args),
        Command::Compare(args) => compare::run(args),
        Command::Tune(args) => tune::run(args),
        Command::Sweep(args) => study::run(args),
        Command::Plot(args) => plot::run(args),
        Command::Ride(args) => ride::run(args),
        Command::Merge(args) => merge::run(args),
        Command::Poles(args) => eigen::run_poles(args),
        Command::Zeros(args) => eigen::run_zeros(args),
        Command::Modes(args) => eigen::run_modes(args),
        Command::Snapshot(args) => snapshot::run(args),
        Command::Completions(args) => completions(args),
        Command::Man(args) => man(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Invalid) => ExitCode::from(2),
        Err(Failure::Usage(message)) => {
            console::err(&format!("error: {message}\n"));
            ExitCode::from(2)
        }
        Err(Failure::Numerical(message)) => {
            console::err(&format!("error: {message}\n"));
            ExitCode::from(1)
        }
    }
}

/// `qcar completions SHELL`: the script clap_complete generates from the command tree.
fn completions(args: &CompletionsArgs) -> Result<(), Failure> {
    use clap::CommandFactory;
    let mut cmd = Cli::command();
    let mut bytes = Vec::new();
    clap_complete::generate(args.shell, &mut cmd, "qcar", &mut bytes);
    console::out(&String::from_utf8_lossy(&bytes))
}

/// `qcar man`: qcar.1 on stdout, or every page into `--dir` (atomically, as a set).
fn man(args: &ManArgs) -> Result<(), Failure> {
    use clap::CommandFactory;
    let cmd = Cli::command();
    let render = |c: clap::Command| -> Vec<u8> {
        let mut bytes = Vec::new();
        clap_mangen::Man::new(c)
            .render(&mut bytes)
            .expect("rendering into memory");
        bytes
    };
    let Some(dir) = &args.dir else {
        return console::out(&String::from_utf8_lossy(&render(cmd)));
    };
    let mut pages = vec![(dir.join("qcar.1"), render(cmd.clone()))];
    for sub in cmd.get_subcommands() {
        let name = format!("qcar-{}", sub.get_name());
        let page = sub.clone().name(name.clone()).bin_name(name.clone());
        pages.push((dir.join(format!("{name}.1")), render(page)));
    }
    std::fs::create_dir_all(dir)
        .map_err(|e| Failure::Usage(format!("cannot create {}: {e}", dir.display())))?;
    let files: Vec<(PathBuf, &[u8])> = pages.iter().map(|(p, b)| (p.clone(), &b[..])).collect();
    output::write_set(&files)?;
    console::err(&format!(
        "wrote {} pages into {}\n",
        pages.len(),
        dir.display()
    ));
    Ok(())
}

/// Prints clap's help, version or usage error (coloured only on a terminal, without
/// `NO_COLOR`) and gives its exit code: 0 for help and version, 2 for a usage error.
fn clap_exit(e: &clap::Error) -> ExitCode {
    use std::io::IsTerminal;
    let terminal = if e.use_stderr() {
        std::io::stderr().is_terminal()
    } else {
        std::io::stdout().is_terminal()
    };
    let styled = e.render();
    let text = if terminal && std::env::var_os("NO_COLOR").is_none() {
        styled.ansi().to_string()
    } else {
        styled.to_string()
    };
    if e.use_stderr() {
        console::err(&text);
        return ExitCode::from(2);
    }
    match console::out(&text) {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Usage(message) | Failure::Numerical(message)) => {
            console::err(&format!("error: {message}\n"));
            ExitCode::from(2)
        }
        Err(Failure::Invalid) => ExitCode::from(2),
    }
}
