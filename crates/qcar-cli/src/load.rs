//! Reading a model file and compiling it under the command line's case and overrides
//! (`qcar::load` does the reading and compiling; this module ties it to the flags and
//! prints the diagnostics, errors and warnings, to stderr).
//!
//! Every override remembers the flag that gave it (`--set`, `--set-a`, `--param`,
//! `--range`) and its text there, so an error the library reports at an override is a
//! usage error naming that flag and value (see `qcar::load`).

use crate::diagnostics::print_diagnostics;
use crate::{DiagnosticFormat, Failure, ModelArgs};
use qcar::load::LoadError;
use qcar::model::Model;

pub use qcar::load::{Loaded, Setting, split_model_ref};

pub fn load(args: &ModelArgs) -> Result<Loaded, Failure> {
    Project::from_args(args)?.load()
}

impl From<qcar::load::UsageError> for Failure {
    fn from(e: qcar::load::UsageError) -> Self {
        Failure::Usage(e.0)
    }
}

impl From<DiagnosticFormat> for qcar::render::DiagnosticFormat {
    fn from(f: DiagnosticFormat) -> Self {
        match f {
            DiagnosticFormat::Rich => qcar::render::DiagnosticFormat::Rich,
            DiagnosticFormat::Short => qcar::render::DiagnosticFormat::Short,
        }
    }
}

/// A failure to load as the CLI reports it: a usage line, or the diagnostics printed.
fn failure(e: LoadError, format: DiagnosticFormat) -> Failure {
    match e {
        LoadError::Usage(line) => Failure::Usage(line),
        LoadError::Invalid {
            sources,
            diagnostics,
        } => {
            print_diagnostics(&sources, &diagnostics, format);
            Failure::Invalid
        }
    }
}

/// A model file read once, with the case and overrides to compile it under; it compiles
/// as often as a study needs, with extra numeric overrides each time.
#[derive(Debug, Clone)]
pub struct Project {
    inner: qcar::load::Project,
    format: DiagnosticFormat,
}

impl Project {
    /// The model of a single-model command.
    pub fn from_args(args: &ModelArgs) -> Result<Project, Failure> {
        Project::open(
            &args.model,
            args.case.as_deref(),
            &Setting::parse_all("--set", &args.set)?,
            args.diagnostic_format,
        )
    }

    /// Reads `model_ref` (`PATH` or `PATH@CASE`); `case` (from `--case`) applies when the
    /// reference names none, and must agree with it when it does.
    pub fn open(
        model_ref: &str,
        case: Option<&str>,
        set: &[Setting],
        format: DiagnosticFormat,
    ) -> Result<Project, Failure> {
        let inner =
            qcar::load::Project::open(model_ref, case, set).map_err(|e| failure(e, format))?;
        Ok(Project { inner, format })
    }

    /// `name@case` (or the file's name) for legends and reports.
    pub fn label(&self, model: &Model) -> String {
        self.inner.label(model)
    }

    /// The model file's path.
    pub fn path(&self) -> &std::path::Path {
        &self.inner.path
    }

    /// The case it is evaluated under, if any.
    pub fn case(&self) -> Option<&str> {
        self.inner.case.as_deref()
    }

    /// Compiles with the command line's overrides, printing diagnostics.
    pub fn load(&self) -> Result<Loaded, Failure> {
        self.compile(&[], true)
    }

    /// Compiles with `extra` overrides after the command line's; an override of the same
    /// name on the command line gives way. Diagnostics are printed when `report` is set;
    /// otherwise a failure carries the first error as one line. An error at an override
    /// is a usage error naming its flag, either way.
    pub fn compile(&self, extra: &[Setting], report: bool) -> Result<Loaded, Failure> {
        let loaded = self
            .inner
            .compile(extra, report)
            .map_err(|e| failure(e, self.format))?;
        if report {
            print_diagnostics(&loaded.sources, &loaded.model.warnings, self.format);
        }
        Ok(loaded)
    }

    /// Compiles once with `extra`, to refuse a bad value at its flag before any work.
    pub fn check(&self, extra: &[Setting]) -> Result<(), Failure> {
        self.compile(extra, false).map(|_| ())
    }
}
