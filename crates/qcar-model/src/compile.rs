//! The driver: the phases in order, imports -> params -> elaborate -> lower (with its
//! checks and assembly), and the entry points for a constant quantity and a frequency.
//!
//! Every phase runs even after an earlier one reported errors (a failed statement is left
//! out, and what depends on it is not reported again), so the caller gets every problem
//! of the file at once.
//!
//! Architecture invariant: the driver owns no language rule; it only sequences the
//! phases and collects their diagnostics.

use crate::elaborate::{self, Flat};
use crate::eval::Quantity;
use crate::lower::Compiler;
use crate::model::Model;
use crate::params::{self, Params};
use crate::units::Exps;
use qcar_syntax::ast;
use qcar_syntax::{Diagnostic, Diagnostics};

/// What to evaluate the parameters under.
#[derive(Debug, Clone, Default)]
pub struct CompileOptions {
    /// A `case` of the file whose overrides apply.
    pub case: Option<String>,
    /// Overrides of params, applied after the case.
    pub set: Vec<Override>,
    /// The model's name when the file has no `model` line (the CLI passes the file stem).
    pub default_name: Option<String>,
}

/// `NAME = EXPR` from the caller (the CLI's `--set`, a study's grid point). Its origin
/// is its expression's span: the caller parses the expression with its own file id (the
/// CLI uses [`qcar_syntax::FileId::COMMAND_LINE`]), every error about the override is
/// reported at that span, and the caller words it for its surface: the library never
/// names a flag.
#[derive(Debug, Clone)]
pub struct Override {
    pub name: String,
    pub value: ast::Expr,
}

/// Compiles a parsed file. On success the model carries its warnings; on failure every
/// diagnostic found (errors and warnings) comes back. Components, loops and indexed names
/// are expanded first; an `import` needs [`compile_with_loader`].
pub fn compile(file: &ast::SourceFile, options: &CompileOptions) -> Result<Model, Vec<Diagnostic>> {
    compile_with_loader(file, options, None)
}

/// [`compile`], with a loader for the files that `import`s name.
pub fn compile_with_loader(
    file: &ast::SourceFile,
    options: &CompileOptions,
    loader: Option<&mut dyn crate::imports::SourceLoader>,
) -> Result<Model, Vec<Diagnostic>> {
    let (built, diags) = build(file, None, options, loader);
    finish(built, diags)
}

/// Parses and compiles the text of the model file ([`FileId::MAIN`]): the same model and
/// the same diagnostics as [`compile_with_loader`] on [`qcar_syntax::parse`]'s tree (its
/// syntax errors, if any), in less memory. The file is parsed with
/// [`qcar_syntax::parse_stubbed`], so a top-level element statement's tree exists only
/// while it is lowered (parsed again from `source` then, and dropped), and the tree is
/// dropped before the network is checked and assembled.
///
/// [`FileId::MAIN`]: qcar_syntax::FileId::MAIN
pub fn compile_source(
    source: &str,
    options: &CompileOptions,
    loader: Option<&mut dyn crate::imports::SourceLoader>,
) -> Result<Model, Vec<Diagnostic>> {
    let file = qcar_syntax::parse_stubbed(source, qcar_syntax::FileId::MAIN).into_result()?;
    let (built, diags) = build(&file, Some(source), options, loader);
    drop(file);
    finish(built, diags)
}

/// The model without its matrices (see [`Compiler::build`]) and the diagnostics so far;
/// `source` is the text of `file`, for its stubs.
fn build<'a>(
    file: &'a ast::SourceFile,
    source: Option<&'a str>,
    options: &'a CompileOptions,
    loader: Option<&mut dyn crate::imports::SourceLoader>,
) -> (Option<(Model, Vec<bool>)>, Diagnostics) {
    let mut diags = Diagnostics::default();
    let params = params::evaluate(&file.stmts, options, &mut diags);
    // A file in the core language is lowered as it is.
    if !elaborate::needs_elaboration(&file.stmts) {
        return lower(Flat::plain(file), source, params, diags, options);
    }
    let (libraries, import_diags) = crate::imports::load_imports(file, loader);
    let imports_failed = import_diags.iter().any(Diagnostic::is_error);
    let mut diags = diags.into_vec();
    diags.extend(import_diags);
    let (flat, params) = elaborate::elaborate(
        file,
        &libraries,
        options,
        params,
        &mut diags,
        imports_failed,
    );
    let mut all = Diagnostics::default();
    all.extend(diags);
    lower(flat, source, params, all, options)
}

/// Lowers the flat statements, then drops them and the compiler's tables, so that the
/// network's checks and matrices ([`finish`]) take the room they leave.
fn lower<'a>(
    flat: Flat<'a>,
    source: Option<&'a str>,
    params: Params<'a>,
    diags: Diagnostics,
    options: &'a CompileOptions,
) -> (Option<(Model, Vec<bool>)>, Diagnostics) {
    let mut cx = Compiler::new(&flat, source, params, diags);
    cx.declare();
    let built = cx.build(options);
    (built, cx.diags)
}

/// Checks and assembles a built model; every diagnostic on failure.
fn finish(
    built: Option<(Model, Vec<bool>)>,
    mut diags: Diagnostics,
) -> Result<Model, Vec<Diagnostic>> {
    let model =
        built.and_then(|(model, grounded)| crate::lower::finish(model, &grounded, &mut diags));
    let diagnostics = diags.into_vec();
    if diagnostics.iter().any(Diagnostic::is_error) {
        return Err(diagnostics);
    }
    let mut model = model.expect("a model is built whenever there are no errors");
    model.warnings.extend(diagnostics);
    Ok(model)
}

/// The value of a constant expression (numbers, units, built-in functions and constants,
/// no names of a model): what the command line gives for a quantity (`30kN/m`,
/// `62.83rad/s`), evaluated by the language's own evaluator and unit table. `what` names
/// the value in messages ("the value").
pub fn eval_constant(expr: &ast::Expr, what: &str) -> Result<Quantity, Vec<Diagnostic>> {
    params::constant(expr, what)
}

/// A frequency in Hz from a quantity where a frequency is expected (a sweep bound, a
/// command-line `--from` or band): a bare number is Hz, a quantity of dimension 1/s is
/// Hz, and one with a radian in its unit (`rad/s`, `deg/s`) is an angular frequency,
/// divided by 2 pi. Anything else is refused with a sentence saying what it is.
pub fn frequency_hz(q: &Quantity) -> Result<f64, String> {
    if !q.dim.fits(Exps::FREQUENCY) {
        return Err(format!(
            "a frequency must be in Hz or rad/s; this is in {}",
            q.dim
        ));
    }
    match q.angle {
        0 => Ok(q.value),
        1 => Ok(q.value / std::f64::consts::TAU),
        n => Err(format!(
            "a frequency has at most one radian in its unit; this has {n}"
        )),
    }
}
