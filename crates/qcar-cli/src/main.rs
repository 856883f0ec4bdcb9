//! `qcar`: the command-line tool. A thin layer over the library: it reads files, parses
//! command-line overrides, calls the compiler and analyses, and writes tables, CSV, JSON
//! and Matrix Market files. Exit codes: 0 success, 1 numerical failure, 2 invalid model
//! or usage.

mod analyze;
mod check;
mod diagnostics;
mod eigen;
mod frf;
mod load;
mod matrices;
mod text;

use clap::{Args, Parser, Subcommand, ValueEnum};

/// A compiled model is many small allocations (names, forms, AST nodes); mimalloc makes
/// them and their release several times cheaper than the system allocator.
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
    Check(ModelArgs),
    /// Write the assembled M, C, K and the input columns (JSON, or Matrix Market files).
    Matrices(MatricesArgs),
    /// Frequency response of the model's outputs to its inputs.
    Frf(FrfArgs),
    /// The main job: a one-screen summary of the model and its responses.
    Analyze(ModelArgs),
    /// Poles: roots of det(l^2 M + l C + K), one of each pair (Im >= 0).
    Poles(EigenArgs),
    /// Zeros (antiresonances) of one output/input channel.
    Zeros(ZerosArgs),
    /// Undamped modes of (Re K, M): frequencies, shapes, modal masses, participation.
    Modes(EigenArgs),
}

#[derive(Args, Debug)]
pub struct EigenArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    #[arg(long, value_enum, default_value_t = TableFormat::Table)]
    pub format: TableFormat,
}

#[derive(Args, Debug)]
pub struct ZerosArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// The output of the channel.
    #[arg(long)]
    pub output: String,
    /// The input of the channel (default: the model's only input).
    #[arg(long)]
    pub input: Option<String>,
    #[arg(long, value_enum, default_value_t = TableFormat::Table)]
    pub format: TableFormat,
}

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum TableFormat {
    Table,
    Json,
}

#[derive(Args, Debug, Clone)]
pub struct ModelArgs {
    /// The .qcar file.
    pub model: PathBuf,
    /// Evaluate the parameters under this `case` of the file.
    #[arg(long)]
    pub case: Option<String>,
    /// Override a param: NAME=EXPR, e.g. `--set mis=0.05kg`, `--set beta=4` (repeatable).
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
    /// One `file:line:col: severity: message` line each.
    Short,
}

#[derive(Args, Debug)]
pub struct MatricesArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    #[arg(long, value_enum, default_value_t = MatrixFormat::Json)]
    pub format: MatrixFormat,
    /// JSON: the output file (default stdout). mtx: the path prefix of the files
    /// (default: the model's name), written as PREFIX_M.mtx, PREFIX_C.mtx, PREFIX_K.mtx,
    /// PREFIX_B.mtx, PREFIX_coords.txt and PREFIX_inputs.txt.
    #[arg(short = 'o', long = "output-file", value_name = "PATH")]
    pub output_file: Option<PathBuf>,
}

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum MatrixFormat {
    Json,
    Mtx,
}

#[derive(Args, Debug)]
pub struct FrfArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Only this output (repeatable); default all.
    #[arg(long)]
    pub output: Vec<String>,
    /// Sweep start, Hz (overrides the model's `sweep`).
    #[arg(long, value_name = "HZ")]
    pub from: Option<f64>,
    /// Sweep end, Hz.
    #[arg(long, value_name = "HZ")]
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
    #[arg(long, value_enum, default_value_t = FrfFormat::Table)]
    pub format: FrfFormat,
    /// Write to this file instead of stdout.
    #[arg(short = 'o', long = "output-file", value_name = "FILE")]
    pub output_file: Option<PathBuf>,
}

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrfFormat {
    Table,
    Csv,
    Json,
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

impl From<std::io::Error> for Failure {
    fn from(e: std::io::Error) -> Self {
        Failure::Usage(format!("cannot write output: {e}"))
    }
}

/// Writes to stdout; a reader that went away (`qcar ... | head`) is not an error.
pub fn emit(text: &str) -> Result<(), Failure> {
    use std::io::Write;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => Ok(other?),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Check(args) => check::run(args),
        Command::Matrices(args) => matrices::run(args),
        Command::Frf(args) => frf::run(args),
        Command::Analyze(args) => analyze::run(args),
        Command::Poles(args) => eigen::run_poles(args),
        Command::Zeros(args) => eigen::run_zeros(args),
        Command::Modes(args) => eigen::run_modes(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Invalid) => ExitCode::from(2),
        Err(Failure::Usage(message)) => {
            eprintln!("error: {message}");
            ExitCode::from(2)
        }
        Err(Failure::Numerical(message)) => {
            eprintln!("error: {message}");
            ExitCode::from(1)
        }
    }
}
