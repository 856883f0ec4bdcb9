//! Lowering a parsed file to a [`Model`]: resolve names, evaluate params and lets under a
//! case and command-line overrides, check dimensions, build elements, inputs, outputs,
//! the network graph, and assemble the matrices.
//!
//! Evaluation is lazy and memoised, so statements may appear in any order; a cycle among
//! `let`s is reported with its chain. Checks keep going after an error and report all of
//! them; a failed value is remembered as failed so one mistake gives one diagnostic.

use crate::assembly::assemble;
use crate::elaborate::{EnvId, Flat, Local, ROOT};
use crate::eval::{Form, Quantity, Value};
use crate::form::LinearForm;
use crate::model::*;
use crate::network::{Network, Undetermined, undetermined_coordinates};
use crate::units::{Dim, Exps, UNIT_NAMES, lookup_unit};
use qcar_syntax::ast::{self, BinaryOp, ExprKind, StmtKind, UnaryOp};
use qcar_syntax::{Diagnostic, Diagnostics, Span, suggest};
use rustc_hash::{FxHashMap as HashMap, FxHashSet as HashSet};

/// What to evaluate the parameters under.
#[derive(Debug, Clone, Default)]
pub struct CompileOptions {
    /// A `case` of the file whose overrides apply.
    pub case: Option<String>,
    /// `--set NAME=EXPR` overrides, applied after the case. Their expressions carry spans
    /// in whatever file id the caller gave them (the CLI uses `FileId::COMMAND_LINE`).
    pub set: Vec<Override>,
    /// The model's name when the file has no `model` line (the CLI passes the file stem).
    pub default_name: Option<String>,
}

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
    loader: Option<&mut dyn crate::elaborate::SourceLoader>,
) -> Result<Model, Vec<Diagnostic>> {
    // A file in the core language compiles as it is.
    if !crate::elaborate::needs_elaboration(&file.stmts) {
        return compile_flat(&Flat::plain(file), options);
    }
    let (libraries, diags) = crate::elaborate::load_imports(file, loader);
    let (flat, set) = crate::elaborate::elaborate(file, &libraries, options, diags)?;
    let options = CompileOptions {
        set,
        ..options.clone()
    };
    compile_flat(&flat, &options)
}

/// The value of a constant expression (numbers, units, built-in functions and constants,
/// no names of a model): what the command line gives for a quantity (`30kN/m`,
/// `6.283rad/s`), evaluated by the language's own evaluator and unit table. `what` names
/// the value in messages ("the value").
pub fn eval_constant(expr: &ast::Expr, what: &str) -> Result<Quantity, Vec<Diagnostic>> {
    let empty = ast::SourceFile { stmts: Vec::new() };
    let flat = Flat::plain(&empty);
    let mut cx = Compiler::new(&flat);
    let value = cx.eval_scalar(expr, ROOT, what);
    let diags = cx.diags.into_vec();
    match value {
        Some(q) if !diags.iter().any(Diagnostic::is_error) => Ok(q),
        _ => Err(diags),
    }
}

/// A frequency in Hz from a quantity where a frequency is expected (a sweep bound, a
/// command-line `--from` or band): a bare number is Hz, a quantity of dimension 1/s is
/// read as Hz. Anything else is refused with a sentence saying what it is.
pub fn frequency_hz(q: &Quantity) -> Result<f64, String> {
    if !q.dim.fits(Exps::FREQUENCY) {
        return Err(format!("a frequency must be in Hz; this is in {}", q.dim));
    }
    Ok(q.value)
}

/// Compiles an elaborated model (see [`crate::elaborate`]).
pub(crate) fn compile_flat<'a>(
    flat: &'a Flat<'a>,
    options: &'a CompileOptions,
) -> Result<Model, Vec<Diagnostic>> {
    let mut cx = Compiler::new(flat);
    cx.declare();
    cx.choose_param_values(options);
    let model = cx.build(options);
    let diagnostics = cx.diags.into_vec();
    if diagnostics.iter().any(Diagnostic::is_error) {
        return Err(diagnostics);
    }
    let mut model = model.expect("a model is built whenever there are no errors");
    model.warnings.extend(diagnostics);
    Ok(model)
}

/// Models with at least this many elements build their network and matrices in
/// parallel (a thread costs more than the work below it; studies compile small models by
/// the thousand).
const PARALLEL_ASSEMBLY: usize = 20_000;

#[derive(Debug, Clone, Copy)]
enum Decl<'a> {
    Param,
    Let(&'a ast::Expr, EnvId),
    Coord(usize),
    Point(&'a ast::Expr, EnvId),
    /// An element declared by a spring/damper/inerter/lever statement.
    Element,
    Force,
    Output,
}

impl Decl<'_> {
    fn what(&self) -> &'static str {
        match self {
            Decl::Param => "a param",
            Decl::Let(..) => "a let",
            Decl::Coord(_) => "a coordinate",
            Decl::Point(..) => "a point",
            Decl::Element => "an element",
            Decl::Force => "a force input",
            Decl::Output => "an output",
        }
    }
}

struct Symbol<'a> {
    name: &'a str,
    decl: Decl<'a>,
    span: Span,
}

/// The declared names. Names that end in an index (`tire.m[3]`, made by loops) are kept
/// by base and index, in vectors, so that a loop's 100,000 names cost no hashing of
/// their own and are found, as `m[i - 1]` is evaluated, without formatting the index.
#[derive(Default)]
struct Symbols<'a> {
    list: Vec<Symbol<'a>>,
    plain: HashMap<&'a str, u32>,
    indexed: HashMap<&'a str, IndexRun>,
}

/// The symbols `base[i]` of one base: a dense run from `first`, and any others.
#[derive(Default)]
struct IndexRun {
    first: i64,
    dense: Vec<u32>,
    sparse: HashMap<i64, u32>,
}

const NO_SYMBOL: u32 = u32::MAX;

impl IndexRun {
    fn get(&self, i: i64) -> Option<u32> {
        let k = i.checked_sub(self.first)?;
        match usize::try_from(k).ok().and_then(|k| self.dense.get(k)) {
            Some(&id) if id != NO_SYMBOL => Some(id),
            Some(_) => None,
            None => self.sparse.get(&i).copied(),
        }
    }

    fn insert(&mut self, i: i64, id: u32) {
        if self.dense.is_empty() && self.sparse.is_empty() {
            self.first = i;
        }
        match i
            .checked_sub(self.first)
            .and_then(|k| usize::try_from(k).ok())
        {
            Some(k) if k < self.dense.len() => self.dense[k] = id,
            // Growing the run by a little keeps it dense; far-off indices go aside.
            Some(k) if k <= self.dense.len() + 64 => {
                self.dense.resize(k, NO_SYMBOL);
                self.dense.push(id);
            }
            _ => {
                self.sparse.insert(i, id);
            }
        }
    }
}

impl<'a> Symbols<'a> {
    fn reserve(&mut self, n: usize) {
        self.list.reserve(n);
    }

    fn id(&self, name: &str) -> Option<u32> {
        match crate::elaborate::split_index(name) {
            Some((base, i)) => self.indexed.get(base)?.get(i),
            None => self.plain.get(name).copied(),
        }
    }

    fn get(&self, name: &str) -> Option<&Symbol<'a>> {
        self.id(name).map(|id| &self.list[id as usize])
    }

    /// `base[index]`, or `base` itself without an index.
    fn get_parts(&self, base: &str, index: Option<i64>) -> Option<&Symbol<'a>> {
        let id = match index {
            Some(i) => self.indexed.get(base)?.get(i)?,
            None => *self.plain.get(base)?,
        };
        Some(&self.list[id as usize])
    }

    fn get_key_value(&self, name: &str) -> Option<(&'a str, &Symbol<'a>)> {
        self.get(name).map(|s| (s.name, s))
    }

    fn contains_key(&self, name: &str) -> bool {
        self.id(name).is_some()
    }

    fn keys(&self) -> impl Iterator<Item = &'a str> + '_ {
        self.list.iter().map(|s| s.name)
    }

    /// Adds a name that is not declared yet.
    fn insert(&mut self, name: &'a str, decl: Decl<'a>, span: Span) {
        let id = self.list.len() as u32;
        self.list.push(Symbol { name, decl, span });
        match crate::elaborate::split_index(name) {
            Some((base, i)) => self.indexed.entry(base).or_default().insert(i, id),
            None => {
                self.plain.insert(name, id);
            }
        }
    }
}

struct CoordDecl<'a> {
    name: &'a str,
    kind: CoordKind,
    mass: Option<(&'a ast::Expr, EnvId)>,
    span: Span,
}

/// The expression a param takes in this compilation, and where it came from.
#[derive(Clone, Copy)]
struct ParamChoice<'a> {
    default: &'a ast::Expr,
    chosen: &'a ast::Expr,
    source: ValueSource,
}

struct Compiler<'a> {
    flat: &'a Flat<'a>,
    symbols: Symbols<'a>,
    /// Declaration order of params and lets, for reporting.
    param_order: Vec<&'a str>,
    let_order: Vec<&'a str>,
    params: HashMap<&'a str, ParamChoice<'a>>,
    coords: Vec<CoordDecl<'a>>,
    /// Position of each declared coordinate in the final (free first) numbering.
    coord_index: Vec<usize>,
    coord_dims: Vec<Option<Dim>>,
    /// Each coordinate's mass, once evaluated (`Some(None)`: it failed).
    masses: Vec<Option<Option<Quantity>>>,
    /// Params, lets and points, once evaluated.
    cache: HashMap<&'a str, Option<Value>>,
    /// Component params and ports, once evaluated, by binding id.
    bound: Vec<Option<Option<Value>>>,
    active: Vec<(&'a str, Span)>,
    used: HashSet<&'a str>,
    diags: Diagnostics,
    /// Scratch space for the concrete text of a name being resolved.
    name_buf: String,
}

impl<'a> Compiler<'a> {
    fn new(flat: &'a Flat<'a>) -> Self {
        Compiler {
            flat,
            symbols: Symbols::default(),
            param_order: Vec::new(),
            let_order: Vec::new(),
            params: HashMap::default(),
            coords: Vec::new(),
            coord_index: Vec::new(),
            coord_dims: Vec::new(),
            masses: Vec::new(),
            cache: HashMap::default(),
            bound: vec![None; flat.bindings as usize],
            active: Vec::new(),
            used: HashSet::default(),
            diags: Diagnostics::default(),
            name_buf: String::new(),
        }
    }

    // ---- pass 1: names ------------------------------------------------------------------

    fn declare(&mut self) {
        let flat = self.flat;
        self.symbols.reserve(flat.stmts.len());
        for fs in &flat.stmts {
            let (stmt, text, env) = (fs.stmt, flat.name(fs), fs.env);
            let (name, decl) = match &stmt.kind {
                StmtKind::Param { name, value } => {
                    self.param_order.push(text);
                    self.params.insert(
                        text,
                        ParamChoice {
                            default: value,
                            chosen: value,
                            source: ValueSource::Default,
                        },
                    );
                    (name, Decl::Param)
                }
                StmtKind::Let { name, value } => {
                    self.let_order.push(text);
                    (name, Decl::Let(value, env))
                }
                StmtKind::Input { name } => (
                    &name.ident,
                    self.add_coord(text, name.span, CoordKind::Input, None),
                ),
                StmtKind::Node { name } => (
                    &name.ident,
                    self.add_coord(text, name.span, CoordKind::Node, None),
                ),
                StmtKind::Mass {
                    name,
                    value,
                    at: None,
                } => (
                    &name.ident,
                    self.add_coord(text, name.span, CoordKind::Mass, Some((value, env))),
                ),
                StmtKind::Mass {
                    name, at: Some(_), ..
                } => (&name.ident, Decl::Element),
                StmtKind::Point { name, form } => (&name.ident, Decl::Point(form, env)),
                StmtKind::Element { name, .. } => (&name.ident, Decl::Element),
                StmtKind::Force { name, .. } => (&name.ident, Decl::Force),
                StmtKind::Output { name, .. } => (&name.ident, Decl::Output),
                // Elaboration has already expanded these (see `elaborate`).
                StmtKind::Model { .. }
                | StmtKind::Sweep { .. }
                | StmtKind::Case { .. }
                | StmtKind::Import { .. }
                | StmtKind::Component { .. }
                | StmtKind::Use { .. }
                | StmtKind::For { .. } => {
                    continue;
                }
            };
            self.define(text, name.span, decl);
        }
        // Free coordinates first, prescribed after, each in declaration order.
        let n_free = self
            .coords
            .iter()
            .filter(|c| c.kind != CoordKind::Input)
            .count();
        let (mut free, mut prescribed) = (0, n_free);
        self.coord_index = self
            .coords
            .iter()
            .map(|c| {
                let slot = if c.kind == CoordKind::Input {
                    &mut prescribed
                } else {
                    &mut free
                };
                *slot += 1;
                *slot - 1
            })
            .collect();
        self.coord_dims = vec![None; self.coords.len()];
        self.masses = vec![None; self.coords.len()];
    }

    fn add_coord(
        &mut self,
        name: &'a str,
        span: Span,
        kind: CoordKind,
        mass: Option<(&'a ast::Expr, EnvId)>,
    ) -> Decl<'a> {
        self.coords.push(CoordDecl {
            name,
            kind,
            mass,
            span,
        });
        Decl::Coord(self.coords.len() - 1)
    }

    fn define(&mut self, name: &'a str, span: Span, decl: Decl<'a>) {
        if matches!(name, "ground" | "pi") {
            let d = Diagnostic::error(span, format!("`{name}` is a reserved name"))
                .with_hint("choose another name");
            self.diags.push(d);
            return;
        }
        if let Some(previous) = self.symbols.get(name) {
            let d = Diagnostic::error(span, format!("`{name}` is declared twice"))
                .with_label(previous.span, format!("first declared here as {}", previous.decl.what()))
                .with_hint("every param, let, coordinate, point, element, input and output needs its own name");
            self.diags.push(d);
            return;
        }
        self.symbols.insert(name, decl, span);
    }

    // ---- cases and overrides --------------------------------------------------------------

    fn choose_param_values(&mut self, options: &'a CompileOptions) {
        let mut cases: HashMap<&str, Span> = HashMap::default();
        let mut selected = None;
        for stmt in self.flat.stmts.iter().map(|s| s.stmt) {
            let StmtKind::Case { name, overrides } = &stmt.kind else {
                continue;
            };
            if let Some(first) = cases.get(name.text.as_str()) {
                let d =
                    Diagnostic::error(name.span, format!("case `{}` is declared twice", name.text))
                        .with_label(*first, "first declared here");
                self.diags.push(d);
                continue;
            }
            cases.insert(&name.text, name.span);
            let mut seen: HashMap<&str, Span> = HashMap::default();
            for arg in overrides {
                if let Some(first) = seen.insert(&arg.name.text, arg.name.span) {
                    let d = Diagnostic::error(
                        arg.name.span,
                        format!("case `{}` sets `{}` twice", name.text, arg.name.text),
                    )
                    .with_label(first, "first set here");
                    self.diags.push(d);
                }
                self.check_overridable(&arg.name.text, arg.name.span, "a case");
            }
            if options.case.as_deref() == Some(name.text.as_str()) {
                selected = Some(overrides);
            }
        }
        if let Some(case) = &options.case {
            match selected {
                Some(overrides) => {
                    for arg in overrides {
                        if let Some(choice) = self.params.get_mut(arg.name.text.as_str()) {
                            choice.chosen = &arg.value;
                            choice.source = ValueSource::Case;
                        }
                    }
                }
                None => {
                    let mut names: Vec<&str> = cases.keys().copied().collect();
                    names.sort_unstable();
                    let mut d = Diagnostic::error_unspanned(format!("unknown case `{case}`"));
                    d = match suggest(case, names.iter().copied()) {
                        Some(s) => d.with_hint(format!("did you mean `{s}`?")),
                        None if names.is_empty() => d.with_hint("the model declares no cases"),
                        None => d.with_hint(format!("the model's cases: {}", names.join(", "))),
                    };
                    self.diags.push(d);
                }
            }
        }
        for o in &options.set {
            if self.check_overridable(&o.name, o.value.span, "--set") {
                let choice = self.params.get_mut(o.name.as_str()).unwrap();
                choice.chosen = &o.value;
                choice.source = ValueSource::CommandLine;
            }
        }
    }

    /// Whether `name` is a param; if not, reports why it cannot be overridden.
    fn check_overridable(&mut self, name: &str, span: Span, by: &str) -> bool {
        if self.params.contains_key(name) {
            return true;
        }
        let message = match self.symbols.get(name) {
            Some(sym) => format!("{by} can only set params; `{name}` is {}", sym.decl.what()),
            None => format!("{by} sets `{name}`, which is not a param of the model"),
        };
        let mut d = if by == "--set" {
            Diagnostic::error_unspanned(message)
        } else {
            Diagnostic::error(span, message)
        };
        if let Some(Symbol {
            decl: Decl::Let(..),
            span,
            ..
        }) = self.symbols.get(name)
        {
            d = d
                .with_label(*span, "declared here as a let")
                .with_hint("a let is derived from params: set the params it depends on");
        } else if let Some(s) = suggest(name, self.param_order.iter().copied()) {
            d = d.with_hint(format!("did you mean `{s}`?"));
        } else if !self.param_order.is_empty() {
            d = d.with_hint(format!(
                "the model's params: {}",
                self.param_order.join(", ")
            ));
        }
        self.diags.push(d);
        false
    }

    // ---- evaluation ------------------------------------------------------------------------

    fn eval_named(&mut self, name: &'a str, use_span: Span) -> Option<Value> {
        if let Some(v) = self.cache.get(name) {
            return v.clone();
        }
        if let Some(pos) = self.active.iter().position(|(n, _)| *n == name) {
            let chain: Vec<&str> = self.active[pos..].iter().map(|(n, _)| *n).collect();
            let mut d = Diagnostic::error(
                use_span,
                format!(
                    "`{name}` depends on itself: {} -> {name}",
                    chain.join(" -> ")
                ),
            );
            for (n, s) in &self.active[pos + 1..] {
                d = d.with_label(*s, format!("`{n}` is used here"));
            }
            d = d.with_label(use_span, format!("and `{name}` here, closing the cycle"));
            self.diags.push(d.with_hint(
                "params and lets must not refer to themselves, directly or through others",
            ));
            // Poison every member of the cycle so the error is reported once.
            for n in chain {
                self.cache.insert(n, None);
            }
            return None;
        }
        self.active.push((name, use_span));
        let value = match self.symbols.get(name).map(|s| s.decl) {
            Some(Decl::Param) => self.eval_param(name),
            Some(Decl::Let(expr, env)) | Some(Decl::Point(expr, env)) => self.eval(expr, env),
            _ => unreachable!("eval_named is only called for params, lets and points"),
        };
        self.active.pop();
        // A cycle found below may already have poisoned this name.
        if let Some(None) = self.cache.get(name) {
            return None;
        }
        self.cache.insert(name, value.clone());
        value
    }

    fn eval_param(&mut self, name: &'a str) -> Option<Value> {
        let choice = self.params[name];
        let default = self.eval_scalar(choice.default, ROOT, "a param's value")?;
        if choice.source == ValueSource::Default {
            return Some(Value::Scalar(default));
        }
        let chosen = self.eval_scalar(choice.chosen, ROOT, "a param's value")?;
        match (default.dim, chosen.dim) {
            (Dim::Known(d), Dim::Free) => Some(Value::Scalar(Quantity {
                value: chosen.value,
                dim: Dim::Known(d),
            })),
            (Dim::Known(d), Dim::Known(c)) if d != c => {
                let mut diag = Diagnostic::error(
                    choice.chosen.span,
                    format!("`{name}` is in {d}, but this value is in {c}"),
                );
                if let Some(sym) = self.symbols.get(name) {
                    diag = diag.with_label(sym.span, format!("`{name}` declared here in {d}"));
                }
                if choice.source == ValueSource::CommandLine {
                    diag.span = None;
                    diag.message = format!("--set {name}: {}", diag.message);
                    diag.labels.clear();
                }
                self.diags.push(diag);
                None
            }
            _ => Some(Value::Scalar(chosen)),
        }
    }

    fn eval_scalar(&mut self, expr: &'a ast::Expr, env: EnvId, what: &str) -> Option<Quantity> {
        match self.eval(expr, env)? {
            Value::Scalar(q) => Some(q),
            Value::Form(_) => {
                let d = Diagnostic::error(
                    expr.span,
                    format!("{what} must be a number, not a form of coordinates"),
                )
                .with_hint("coordinates may appear only in terminals, points, forces and outputs");
                self.diags.push(d);
                None
            }
        }
    }

    fn eval_form(&mut self, expr: &'a ast::Expr, env: EnvId, what: &str) -> Option<Form> {
        match self.eval(expr, env)? {
            Value::Form(f) => Some(f),
            Value::Scalar(_) => {
                let d = Diagnostic::error(
                    expr.span,
                    format!(
                        "{what} must be a coordinate or a linear form of coordinates, not a number"
                    ),
                )
                .with_hint(
                    "use a coordinate name, `ground`, or a combination such as `a*x - (a-1)*y`",
                );
                self.diags.push(d);
                None
            }
        }
    }

    fn coord_dim(&mut self, i: usize) -> Dim {
        if let Some(d) = self.coord_dims[i] {
            return d;
        }
        // Provisional, so that a mass expression referring to its own coordinate cannot loop.
        self.coord_dims[i] = Some(Dim::Known(Exps::LENGTH));
        let dim = match self.coords[i].mass {
            None => Dim::Known(Exps::LENGTH),
            Some((expr, env)) => match self.mass_value(i, expr, env) {
                Some(q) if q.dim.exps() == Exps([1, 2, 0]) => Dim::Known(Exps::NONE),
                _ => Dim::Known(Exps::LENGTH),
            },
        };
        self.coord_dims[i] = Some(dim);
        dim
    }

    fn mass_value(&mut self, i: usize, expr: &'a ast::Expr, env: EnvId) -> Option<Quantity> {
        if let Some(q) = self.masses[i] {
            return q;
        }
        let q = self.eval_scalar(expr, env, "a mass");
        let q = q.and_then(|q| {
            if q.dim.fits(Exps::MASS) || q.dim.fits(Exps([1, 2, 0])) {
                Some(q)
            } else {
                let d = Diagnostic::error(
                    expr.span,
                    format!(
                        "a mass must be in kg (translation) or kg*m^2 (rotation); this is in {}",
                        q.dim
                    ),
                )
                .with_hint("give the value a mass unit, e.g. `45.4 kg`");
                self.diags.push(d);
                None
            }
        });
        self.masses[i] = Some(q);
        q
    }

    fn eval(&mut self, expr: &'a ast::Expr, env: EnvId) -> Option<Value> {
        let value = match &expr.kind {
            ExprKind::Number { value, unit } => {
                let mut q = Quantity {
                    value: *value,
                    dim: Dim::Free,
                };
                if let Some(unit) = unit {
                    let (scale, exps) = self.resolve_unit(&unit.node)?;
                    q = Quantity {
                        value: value * scale,
                        dim: Dim::Known(exps),
                    };
                }
                Value::Scalar(q)
            }
            ExprKind::Path(path) => return self.eval_path(path, expr.span, env),
            ExprKind::Call { func, args } => return self.eval_call(func, args, expr.span, env),
            ExprKind::Unary { op, operand } => {
                let v = self.eval(operand, env)?;
                match (op, v) {
                    (UnaryOp::Plus, v) => v,
                    (UnaryOp::Neg, Value::Scalar(q)) => Value::Scalar(Quantity {
                        value: -q.value,
                        dim: q.dim,
                    }),
                    (UnaryOp::Neg, Value::Form(f)) => Value::Form(Form {
                        form: f.form.scale(-1.0),
                        dim: f.dim,
                    }),
                }
            }
            ExprKind::Binary { op, lhs, rhs } => {
                let (l, r) = (self.eval(lhs, env), self.eval(rhs, env));
                self.binary(*op, l?, r?, lhs, rhs, expr.span)?
            }
        };
        if let Value::Scalar(q) = &value
            && !q.value.is_finite()
        {
            let d = Diagnostic::error(expr.span, format!("this evaluates to {}", q.value))
                .with_hint(
                    "the value overflows or is not a number; check the magnitudes and units",
                );
            self.diags.push(d);
            return None;
        }
        if let Value::Form(f) = &value
            && f.form.terms.iter().any(|(_, c)| !c.is_finite())
        {
            let d = Diagnostic::error(expr.span, "a coefficient of this form is not finite");
            self.diags.push(d);
            return None;
        }
        Some(value)
    }

    fn resolve_unit(&mut self, unit: &'a ast::Unit) -> Option<(f64, Exps)> {
        let mut scale = 1.0;
        let mut exps = Exps::NONE;
        let mut ok = true;
        for factor in &unit.factors {
            let name = factor.name.text.as_str();
            match lookup_unit(name) {
                Some((s, e)) if factor.power.unsigned_abs() <= 12 => {
                    scale *= s.powi(factor.power);
                    exps = exps + e.scale(factor.power as i8);
                    if unit.factors.len() == 1
                        && factor.power == 1
                        && let Some(sym) = self.symbols.get(name)
                    {
                        // `0.96 ms` is 0.96 milliseconds even when the model has a param `ms`.
                        let d = Diagnostic::warning(
                            factor.name.span,
                            format!(
                                "`{name}` here is the unit, not the {} `{name}`",
                                sym.decl
                                    .what()
                                    .trim_start_matches("a ")
                                    .trim_start_matches("an ")
                            ),
                        )
                        .with_label(sym.span, format!("`{name}` declared here"))
                        .with_hint(format!(
                            "to multiply by it, write `* {name}`; to silence this, rename it"
                        ));
                        self.diags.push(d);
                    }
                }
                Some(_) => {
                    let d = Diagnostic::error(factor.name.span, "unit power out of range");
                    self.diags.push(d);
                    ok = false;
                }
                None => {
                    let mut d =
                        Diagnostic::error(factor.name.span, format!("unknown unit `{name}`"));
                    if self.symbols.contains_key(name) || name == "pi" {
                        // Meant as the name: count it as used, so it is not also "unused".
                        if let Some((k, _)) = self.symbols.get_key_value(name) {
                            self.used.insert(k);
                        }
                        d = d.with_hint(format!(
                            "`{name}` is a name, not a unit: write `* {name}` to multiply by it"
                        ));
                    } else if let Some(s) = suggest(name, UNIT_NAMES.iter().copied()) {
                        d = d.with_hint(format!("did you mean `{s}`?"));
                    } else {
                        d = d.with_hint(format!("known units: {}", UNIT_NAMES.join(", ")));
                    }
                    self.diags.push(d);
                    ok = false;
                }
            }
        }
        ok.then_some((scale, exps))
    }

    /// The model-level name `path` means in `env` (`tire.m[3]`), as one of the symbols'
    /// keys when it is declared; `Err` with the text when it is not, `None` when an index
    /// failed (reported).
    fn resolve_name(
        &mut self,
        path: &'a ast::Path,
        env: EnvId,
    ) -> Option<Result<(&'a str, Decl<'a>), String>> {
        let mut buf = std::mem::take(&mut self.name_buf);
        let mut index_errors = Vec::new();
        let index = self.flat.write_base(path, env, &mut buf, &mut index_errors);
        self.diags.extend(index_errors);
        let found = index.map(|index| match self.symbols.get_parts(&buf, index) {
            Some(symbol) => Ok((symbol.name, symbol.decl)),
            None => {
                let mut text = buf.clone();
                if let Some(i) = index {
                    crate::elaborate::push_index(&mut text, i);
                }
                Err(text)
            }
        });
        self.name_buf = buf;
        found
    }

    fn eval_path(&mut self, path: &'a ast::Path, span: Span, env: EnvId) -> Option<Value> {
        if let Some(ident) = path.simple_name() {
            match self.flat.lookup(&ident.text, env) {
                Some(Local::LoopVar(v)) => {
                    return Some(Value::Scalar(Quantity {
                        value: v as f64,
                        dim: Dim::Free,
                    }));
                }
                Some(Local::Bound(b)) => {
                    if let Some(value) = &self.bound[b.id as usize] {
                        return value.clone();
                    }
                    let value = self.eval(b.expr, b.env);
                    self.bound[b.id as usize] = Some(value.clone());
                    return value;
                }
                None => {}
            }
        }
        let (name, decl) = match self.resolve_name(path, env)? {
            Ok(found) => found,
            Err(text) => match text.as_str() {
                "pi" | "ground" => {
                    return Some(if text == "pi" {
                        // A pure number like a bare literal: `2*pi*f0` has f0's dimension.
                        Value::Scalar(Quantity {
                            value: std::f64::consts::PI,
                            dim: Dim::Free,
                        })
                    } else {
                        Value::Form(Form {
                            form: LinearForm::default(),
                            dim: Dim::Free,
                        })
                    });
                }
                _ => {
                    let mut d = Diagnostic::error(span, format!("unknown name `{text}`"));
                    let names = self.symbols.keys().chain(["ground", "pi"]);
                    if let Some(s) = suggest(&text, names) {
                        d = d.with_hint(format!("did you mean `{s}`?"));
                    }
                    self.diags.push(d);
                    return None;
                }
            },
        };
        // `ground` and `pi` are never declared (`define` refuses them). Only params are
        // reported when unused.
        if let Decl::Param = decl {
            self.used.insert(name);
        }
        match decl {
            Decl::Param | Decl::Let(..) | Decl::Point(..) => self.eval_named(name, span),
            Decl::Coord(i) => {
                let dim = self.coord_dim(i);
                Some(Value::Form(Form {
                    form: LinearForm::coordinate(self.coord_index[i]),
                    dim,
                }))
            }
            Decl::Element | Decl::Force | Decl::Output => {
                let mut d =
                    Diagnostic::error(span, format!("`{name}` is {}, not a value", decl.what()));
                if matches!(decl, Decl::Element) {
                    d = d.with_hint(format!(
                        "to observe its force, write `output f = force({name})`"
                    ));
                }
                self.diags.push(d);
                None
            }
        }
    }

    fn eval_call(
        &mut self,
        func: &'a ast::Ident,
        args: &'a [ast::Expr],
        span: Span,
        env: EnvId,
    ) -> Option<Value> {
        let name = func.text.as_str();
        if matches!(name, "vel" | "acc" | "force") {
            let d = Diagnostic::error(span, format!("`{name}(...)` may only be a whole output"))
                .with_hint(format!("write `output NAME = {name}(...)`"));
            self.diags.push(d);
            return None;
        }
        let arity = match name {
            "sqrt" | "abs" | "exp" | "ln" | "log10" | "sin" | "cos" | "tan" | "atan" | "sinh"
            | "cosh" | "tanh" => 1,
            "min" | "max" | "atan2" => 2,
            _ => {
                let known = [
                    "sqrt", "abs", "exp", "ln", "log10", "sin", "cos", "tan", "atan", "sinh",
                    "cosh", "tanh", "min", "max", "atan2",
                ];
                let mut d = Diagnostic::error(func.span, format!("unknown function `{name}`"));
                d = match suggest(name, known) {
                    Some(s) => d.with_hint(format!("did you mean `{s}`?")),
                    None => d.with_hint(format!("functions: {}", known.join(", "))),
                };
                self.diags.push(d);
                return None;
            }
        };
        if args.len() != arity {
            let d = Diagnostic::error(
                span,
                format!("`{name}` takes {arity} argument(s), not {}", args.len()),
            );
            self.diags.push(d);
            return None;
        }
        let mut values = Vec::with_capacity(arity);
        for arg in args {
            values.push(self.eval_scalar(arg, env, "a function argument"));
        }
        let values: Vec<Quantity> = values.into_iter().collect::<Option<_>>()?;
        let x = values[0];
        let q = match name {
            "sqrt" => {
                if x.value < 0.0 {
                    let d = Diagnostic::error(
                        span,
                        format!("square root of a negative number ({})", x.value),
                    );
                    self.diags.push(d);
                    return None;
                }
                let dim = match x.dim {
                    Dim::Free => Dim::Free,
                    Dim::Known(e) => match e.half() {
                        Some(h) => Dim::Known(h),
                        None => {
                            let d = Diagnostic::error(span, format!("the square root of {e} has no dimension"))
                                .with_hint("a bare number counts as dimensionless in a product: give it a unit");
                            self.diags.push(d);
                            return None;
                        }
                    },
                };
                Quantity {
                    value: x.value.sqrt(),
                    dim,
                }
            }
            "abs" => Quantity {
                value: x.value.abs(),
                dim: x.dim,
            },
            "min" | "max" => {
                let y = values[1];
                let Some(dim) = x.dim.unify(y.dim) else {
                    let d = Diagnostic::error(span, format!("`{name}` of {} and {}", x.dim, y.dim));
                    self.diags.push(d);
                    return None;
                };
                let v = if name == "min" {
                    x.value.min(y.value)
                } else {
                    x.value.max(y.value)
                };
                Quantity { value: v, dim }
            }
            _ => {
                for (arg, v) in args.iter().zip(&values) {
                    if !v.dim.fits(Exps::NONE) {
                        let d = Diagnostic::error(
                            arg.span,
                            format!(
                                "`{name}` needs a dimensionless argument; this is in {}",
                                v.dim
                            ),
                        );
                        self.diags.push(d);
                        return None;
                    }
                }
                let v = match name {
                    "exp" => x.value.exp(),
                    "ln" => x.value.ln(),
                    "log10" => x.value.log10(),
                    "sin" => x.value.sin(),
                    "cos" => x.value.cos(),
                    "tan" => x.value.tan(),
                    "atan" => x.value.atan(),
                    "sinh" => x.value.sinh(),
                    "cosh" => x.value.cosh(),
                    "tanh" => x.value.tanh(),
                    "atan2" => x.value.atan2(values[1].value),
                    _ => unreachable!(),
                };
                Quantity {
                    value: v,
                    dim: Dim::NONE,
                }
            }
        };
        Some(Value::Scalar(q))
    }

    fn binary(
        &mut self,
        op: BinaryOp,
        l: Value,
        r: Value,
        lhs: &ast::Expr,
        rhs: &ast::Expr,
        span: Span,
    ) -> Option<Value> {
        use Value::{Form as F, Scalar as S};
        let not_linear = |this: &mut Self, why: &str| {
            let d = Diagnostic::error(span, format!("not linear in the coordinates: {why}"))
                .with_label(lhs.span, l_desc(&l))
                .with_label(rhs.span, l_desc(&r))
                .with_hint("forms may only be added, subtracted, and scaled by numbers");
            this.diags.push(d);
            None
        };
        fn l_desc(v: &Value) -> &'static str {
            v.describe()
        }
        match (op, &l, &r) {
            (BinaryOp::Add | BinaryOp::Sub, S(a), S(b)) => {
                let Some(dim) = a.dim.unify(b.dim) else {
                    let d = Diagnostic::error(
                        span,
                        format!(
                            "cannot {} {} and {}",
                            if op == BinaryOp::Add {
                                "add"
                            } else {
                                "subtract"
                            },
                            a.dim,
                            b.dim
                        ),
                    )
                    .with_label(lhs.span, format!("in {}", a.dim))
                    .with_label(rhs.span, format!("in {}", b.dim));
                    self.diags.push(d);
                    return None;
                };
                let value = if op == BinaryOp::Add {
                    a.value + b.value
                } else {
                    a.value - b.value
                };
                Some(S(Quantity { value, dim }))
            }
            (BinaryOp::Add | BinaryOp::Sub, F(a), F(b)) => {
                let Some(dim) = a.dim.unify(b.dim) else {
                    let d = Diagnostic::error(span, format!("cannot combine a form in {} with one in {}", a.dim, b.dim))
                        .with_label(lhs.span, format!("in {}", a.dim))
                        .with_label(rhs.span, format!("in {}", b.dim))
                        .with_hint("scale a rotation by a length (e.g. `1.2 m * pitch`) to combine it with a translation");
                    self.diags.push(d);
                    return None;
                };
                let factor = if op == BinaryOp::Add { 1.0 } else { -1.0 };
                Some(F(Form {
                    form: a.form.add_scaled(&b.form, factor),
                    dim,
                }))
            }
            (BinaryOp::Add | BinaryOp::Sub, _, _) => {
                not_linear(self, "a number is added to a form")
            }
            (BinaryOp::Mul, S(a), S(b)) => Some(S(Quantity {
                value: a.value * b.value,
                dim: a.dim * b.dim,
            })),
            (BinaryOp::Mul, S(s), F(f)) | (BinaryOp::Mul, F(f), S(s)) => Some(F(Form {
                form: f.form.scale(s.value),
                dim: s.dim * f.dim,
            })),
            (BinaryOp::Mul, F(_), F(_)) => not_linear(self, "a product of two forms"),
            (BinaryOp::Div, _, S(b)) if b.value == 0.0 => {
                let d = Diagnostic::error(span, "division by zero")
                    .with_label(rhs.span, "this is zero");
                self.diags.push(d);
                None
            }
            (BinaryOp::Div, S(a), S(b)) => Some(S(Quantity {
                value: a.value / b.value,
                dim: a.dim / b.dim,
            })),
            (BinaryOp::Div, F(f), S(s)) => Some(F(Form {
                form: f.form.scale(1.0 / s.value),
                dim: f.dim / s.dim,
            })),
            (BinaryOp::Div, _, F(_)) => not_linear(self, "a division by a form"),
            (BinaryOp::Pow, S(a), S(b)) => {
                if !b.dim.fits(Exps::NONE) {
                    let d = Diagnostic::error(
                        rhs.span,
                        format!("an exponent must be dimensionless; this is in {}", b.dim),
                    );
                    self.diags.push(d);
                    return None;
                }
                let dim = match a.dim {
                    Dim::Known(e) if !e.is_none() => {
                        let n = b.value;
                        if n.fract() != 0.0 || n.abs() > 12.0 {
                            let d = Diagnostic::error(
                                span,
                                format!("{} raised to {} has no dimension", a.dim, n),
                            )
                            .with_hint(
                                "a dimensioned value may only be raised to a whole power up to 12",
                            );
                            self.diags.push(d);
                            return None;
                        }
                        let scaled = Exps(
                            [e.0[0] as i32, e.0[1] as i32, e.0[2] as i32]
                                .map(|x| x * n as i32)
                                .map(|x| x.clamp(-120, 120) as i8),
                        );
                        Dim::Known(scaled)
                    }
                    d => d,
                };
                Some(S(Quantity {
                    value: a.value.powf(b.value),
                    dim,
                }))
            }
            (BinaryOp::Pow, _, _) => not_linear(self, "a power of a form"),
        }
    }

    // ---- pass 2: the model -----------------------------------------------------------------

    fn build(&mut self, options: &CompileOptions) -> Option<Model> {
        let mut name = None;
        let mut description = None;
        let mut sweep = None;
        // At most one element per statement; untouched capacity costs no memory.
        let mut elements = Vec::with_capacity(self.flat.stmts.len());
        let mut grounded = Vec::with_capacity(self.flat.stmts.len());
        let mut forces = Vec::new();
        let mut output_stmts = Vec::new();
        let mut model_span: Option<Span> = None;
        let mut sweep_span: Option<Span> = None;

        let flat = self.flat;
        for fs in &flat.stmts {
            let (stmt, env, decl_name) = (fs.stmt, fs.env, flat.name(fs));
            match &stmt.kind {
                StmtKind::Model {
                    name: n,
                    description: d,
                } => {
                    if let Some(first) = model_span {
                        let diag = Diagnostic::error(stmt.span, "a file declares one model")
                            .with_label(first, "first `model` line");
                        self.diags.push(diag);
                        continue;
                    }
                    model_span = Some(stmt.span);
                    name = Some(n.text.to_string());
                    description = d.as_ref().map(|d| d.node.clone());
                }
                StmtKind::Param { name, .. } | StmtKind::Let { name, .. } => {
                    // Evaluate every one so errors show even where unused.
                    if self
                        .symbols
                        .get(decl_name)
                        .is_some_and(|s| s.span == name.span)
                    {
                        self.eval_named(decl_name, name.span);
                    }
                }
                StmtKind::Point { name, .. } => {
                    if self
                        .symbols
                        .get(decl_name)
                        .is_some_and(|s| s.span == name.span)
                    {
                        self.eval_named(decl_name, name.span);
                    }
                }
                StmtKind::Mass { value, at, .. } => {
                    let element = match at {
                        None => {
                            let Some(Decl::Coord(i)) = self.symbols.get(decl_name).map(|s| s.decl)
                            else {
                                continue;
                            };
                            let dim = self.coord_dim(i).exps();
                            let mass = self.mass_value(i, value, env);
                            mass.map(|q| {
                                (q.value, LinearForm::coordinate(self.coord_index[i]), dim)
                            })
                        }
                        Some(at) => {
                            let form = self.eval_form(at, env, "the form a mass moves with");
                            let mass = self.eval_scalar(value, env, "a mass");
                            match (form, mass) {
                                (Some(form), Some(mass)) => {
                                    let need = coefficient_exps(ElementKind::Mass, form.dim.exps());
                                    self.check_coefficient(value, mass, need, "a mass", "mass");
                                    Some((mass.value, form.form, form.dim.exps()))
                                }
                                _ => None,
                            }
                        }
                    };
                    if let Some((coefficient, form, form_dim)) = element {
                        if coefficient < 0.0 {
                            let d = Diagnostic::error(
                                value.span,
                                format!("mass `{decl_name}` is negative ({coefficient} kg)"),
                            )
                            .with_hint("a mass must be positive");
                            self.diags.push(d);
                        } else if coefficient == 0.0 {
                            let d = Diagnostic::error(
                                value.span,
                                format!("mass `{decl_name}` is zero"),
                            )
                            .with_hint("declare a massless coordinate with `node NAME`");
                            self.diags.push(d);
                        }
                        if form.is_zero() {
                            let d = Diagnostic::error(
                                stmt.span,
                                format!("mass `{decl_name}` moves with ground: it adds nothing"),
                            );
                            self.diags.push(d);
                            continue;
                        }
                        elements.push(Element {
                            name: decl_name.to_string(),
                            kind: ElementKind::Mass,
                            coefficient,
                            loss: 0.0,
                            form,
                            form_dim,
                            span: stmt.span,
                        });
                        grounded.push(true);
                    }
                }
                StmtKind::Element {
                    kind,
                    terminals,
                    args,
                    ..
                } => {
                    if let Some((element, ground)) =
                        self.element(kind, decl_name, terminals, args, stmt.span, env)
                    {
                        elements.push(element);
                        grounded.push(ground);
                    }
                }
                StmtKind::Force { at, .. } => {
                    if let Some(form) = self.eval_form(at, env, "a force's point of application") {
                        let free = self.free_part(&form.form);
                        if free.is_zero() {
                            let d = Diagnostic::error(
                                at.span,
                                format!("force `{decl_name}` acts on no free coordinate"),
                            )
                            .with_hint(
                                "apply a force to a mass or a node, not to ground or an input",
                            );
                            self.diags.push(d);
                        } else {
                            forces.push(Input {
                                name: decl_name.to_string(),
                                kind: InputKind::Force { form: free },
                                span: stmt.span,
                            });
                        }
                    }
                }
                StmtKind::Output { value, .. } => {
                    output_stmts.push((decl_name, value, stmt.span, env))
                }
                StmtKind::Sweep {
                    from,
                    to,
                    points,
                    spacing,
                } => {
                    if let Some(first) = sweep_span {
                        let d = Diagnostic::error(stmt.span, "a model has one `sweep` line")
                            .with_label(first, "first `sweep` line")
                            .with_hint(
                                "override the grid on the command line with --from, --to, --points",
                            );
                        self.diags.push(d);
                        continue;
                    }
                    sweep_span = Some(stmt.span);
                    sweep = self.sweep(from, to, points, spacing.as_ref(), env);
                }
                StmtKind::Input { .. }
                | StmtKind::Node { .. }
                | StmtKind::Case { .. }
                | StmtKind::Import { .. }
                | StmtKind::Component { .. }
                | StmtKind::Use { .. }
                | StmtKind::For { .. } => {}
            }
        }

        // Element names, for outputs that observe an element's force.
        let observes_force = output_stmts.iter().any(|(_, value, _, _)| {
            matches!(&value.kind, ExprKind::Call { func, .. } if func.text == "force")
        });
        let element_of: HashMap<&str, usize> = if observes_force {
            elements
                .iter()
                .enumerate()
                .map(|(i, e)| (e.name.as_str(), i))
                .collect()
        } else {
            HashMap::default()
        };
        let mut outputs = Vec::new();
        for (name, value, span, env) in output_stmts {
            if let Some(kind) = self.output(value, env, &element_of) {
                outputs.push(Output {
                    name: name.to_string(),
                    kind,
                    span,
                });
            }
        }

        self.check_unselected_cases(options);
        self.warn_unused_params();

        let coords: Vec<Coordinate> = {
            let mut slots: Vec<Option<Coordinate>> = vec![None; self.coords.len()];
            for i in 0..self.coords.len() {
                let dim = self.coord_dim(i);
                let c = &self.coords[i];
                slots[self.coord_index[i]] = Some(Coordinate {
                    name: c.name.to_string(),
                    kind: c.kind,
                    dim,
                    span: c.span,
                });
            }
            slots
                .into_iter()
                .map(|c| c.expect("every slot is filled"))
                .collect()
        };
        let n_free = coords.iter().filter(|c| c.kind != CoordKind::Input).count();

        let mut inputs: Vec<Input> = coords
            .iter()
            .enumerate()
            .filter(|(_, c)| c.kind == CoordKind::Input)
            .map(|(i, c)| Input {
                name: c.name.clone(),
                kind: InputKind::Displacement { coord: i },
                span: c.span,
            })
            .collect();
        inputs.extend(forces);

        if self.diags.has_errors() {
            return None;
        }

        if inputs.is_empty() {
            self.diags.push(
                Diagnostic::warning(
                    model_span.unwrap_or_default(),
                    "the model has no inputs: there is nothing to excite it",
                )
                .with_hint(
                    "declare a base motion with `input NAME` or a force with `force NAME at FORM`",
                ),
            );
        }
        if outputs.is_empty() {
            self.diags.push(
                Diagnostic::warning(
                    model_span.unwrap_or_default(),
                    "the model has no outputs: frequency responses will be empty",
                )
                .with_hint("add e.g. `output T = body`"),
            );
        }

        // The network (and the search for floating coordinates) and the matrices are
        // independent; a large model builds them on two threads.
        let network_of = || {
            let network = Network::build(&coords, &elements, &grounded);
            let floating = network.floating_coordinates(&coords, &elements);
            let undetermined = undetermined_coordinates(n_free, &elements);
            (network, (floating, undetermined))
        };
        let ((network, (floating, undetermined)), matrices) = if elements.len() >= PARALLEL_ASSEMBLY
        {
            std::thread::scope(|scope| {
                let network = scope.spawn(network_of);
                let matrices = assemble(coords.len(), &elements);
                (network.join().expect("the network builds"), matrices)
            })
        } else {
            (network_of(), assemble(coords.len(), &elements))
        };
        if !undetermined.is_empty() {
            self.refuse_undetermined(&coords, &undetermined);
            return None;
        }
        if !floating.is_empty() {
            let names: Vec<String> = floating
                .iter()
                .map(|&i| format!("`{}`", coords[i].name))
                .collect();
            let mut d = Diagnostic::warning(
                coords[floating[0]].span,
                format!(
                    "{} {} no spring path to ground or an input: rigid-body motion (K is singular at 0 Hz)",
                    names.join(", "),
                    if floating.len() == 1 { "has" } else { "have" }
                ),
            );
            for &i in floating.iter().skip(1).take(8) {
                d = d.with_label(coords[i].span, "also floating");
            }
            self.diags.push(d.with_hint("tie the coordinate to ground or an input with a spring, or expect an infinite response at 0 Hz"));
        }

        let params = self.values_of(&self.param_order.clone(), true);
        let lets = self.values_of(&self.let_order.clone(), false);
        let case_names = flat
            .stmts
            .iter()
            .filter_map(|s| match &s.stmt.kind {
                StmtKind::Case { name, .. } => Some(name.text.to_string()),
                _ => None,
            })
            .collect();

        Some(Model {
            name: name
                .or_else(|| options.default_name.clone())
                .unwrap_or_else(|| "unnamed".to_string()),
            description,
            case: options.case.clone(),
            coords,
            n_free,
            elements,
            inputs,
            outputs,
            sweep: sweep.unwrap_or(Sweep::DEFAULT),
            params,
            lets,
            case_names,
            matrices,
            network,
            warnings: Vec::new(),
        })
    }

    /// One error per dangling coordinate and per group of coordinates that move with
    /// nothing resisting, at the line that declared the (first) coordinate.
    fn refuse_undetermined(&mut self, coords: &[Coordinate], found: &[Undetermined]) {
        const NAMED: usize = 4;
        for u in found {
            let d = match u {
                Undetermined::Dangling(i) => Diagnostic::error(
                    coords[*i].span,
                    format!(
                        "no element acts on `{}`: its motion is undetermined at every frequency (the network's equations are singular)",
                        coords[*i].name
                    ),
                )
                .with_hint("connect it with a spring (or another element), or remove it"),
                Undetermined::Group(group) => {
                    let mut names: Vec<String> = group
                        .iter()
                        .take(NAMED)
                        .map(|&i| format!("`{}`", coords[i].name))
                        .collect();
                    if group.len() > NAMED {
                        names.push(format!("{} more", group.len() - NAMED));
                    }
                    let list = match names.len() {
                        1 => names[0].clone(),
                        n => format!("{} and {}", names[..n - 1].join(", "), names[n - 1]),
                    };
                    let mut d = Diagnostic::error(
                        coords[group[0]].span,
                        format!(
                            "{list} can move with no mass, damper or spring resisting: det(s^2 M + s C + K) is zero at every s, so no response, pole or zero exists"
                        ),
                    );
                    for &i in group.iter().skip(1).take(NAMED - 1) {
                        d = d.with_label(coords[i].span, "also free to move");
                    }
                    d.with_hint("tie these coordinates to ground, an input or a mass with a spring, give one of them a mass, or remove them")
                }
            };
            self.diags.push(d);
        }
    }

    fn values_of(&mut self, names: &[&'a str], are_params: bool) -> Vec<ParamValue> {
        names
            .iter()
            .filter_map(|&n| {
                let Some(Value::Scalar(q)) = self.cache.get(n).cloned().flatten() else {
                    return None;
                };
                let source = if are_params {
                    self.params[n].source
                } else {
                    ValueSource::Default
                };
                Some(ParamValue {
                    name: n.to_string(),
                    value: q.value,
                    dim: q.dim,
                    source,
                })
            })
            .collect()
    }

    /// Evaluates the values of every case not selected, so their mistakes show without
    /// `--case`: each must evaluate and have its param's dimension.
    fn check_unselected_cases(&mut self, options: &CompileOptions) {
        for stmt in self.flat.stmts.iter().map(|s| s.stmt) {
            let StmtKind::Case { name, overrides } = &stmt.kind else {
                continue;
            };
            if options.case.as_deref() == Some(name.text.as_str()) {
                continue;
            }
            for arg in overrides {
                let Some(choice) = self.params.get(arg.name.text.as_str()).copied() else {
                    continue;
                };
                let (Some(default), Some(value)) = (
                    self.eval_scalar(choice.default, ROOT, "a param's value"),
                    self.eval_scalar(&arg.value, ROOT, "a case value"),
                ) else {
                    continue;
                };
                if let (Dim::Known(d), Dim::Known(v)) = (default.dim, value.dim)
                    && d != v
                {
                    let diag = Diagnostic::error(
                        arg.value.span,
                        format!(
                            "`{}` is in {d}, but case `{}` sets it in {v}",
                            arg.name.text, name.text
                        ),
                    );
                    self.diags.push(diag);
                }
            }
        }
    }

    fn warn_unused_params(&mut self) {
        for name in self.param_order.clone() {
            if !self.used.contains(name)
                && let Some(sym) = self.symbols.get(name)
                && matches!(sym.decl, Decl::Param)
            {
                let d = Diagnostic::warning(sym.span, format!("param `{name}` is never used"))
                    .with_hint("remove it, or use it in an element, a let or a point");
                self.diags.push(d);
            }
        }
    }

    /// The part of a form on free coordinates (a force on an input does no work that
    /// the solution sees).
    fn free_part(&self, form: &LinearForm) -> LinearForm {
        let n_free = self
            .coords
            .iter()
            .filter(|c| c.kind != CoordKind::Input)
            .count();
        LinearForm {
            terms: form
                .terms
                .iter()
                .copied()
                .filter(|&(i, _)| i < n_free)
                .collect(),
        }
    }

    fn check_coefficient(
        &mut self,
        expr: &ast::Expr,
        q: Quantity,
        need: Exps,
        what: &str,
        key: &str,
    ) -> bool {
        if q.dim.fits(need) {
            return true;
        }
        let found = q.dim.exps();
        let mut d = Diagnostic::error(
            expr.span,
            format!("{what} must be in {need}; this is in {found}"),
        )
        .with_label(expr.span, format!("this is in {found}"));
        let kind_of = |e: Exps| match e.0 {
            [1, 0, -2] => Some("a stiffness (a spring's k)"),
            [1, 0, -1] => Some("a damping coefficient (a damper's c)"),
            [1, 0, 0] => Some("a mass (an inerter's b or a mass)"),
            _ => None,
        };
        d = match kind_of(found) {
            Some(kind) => d.with_hint(format!("{found} is {kind}; `{key}` here is in {need}")),
            None => d.with_hint(format!(
                "write `{key}` in {need}, e.g. with a unit on the number"
            )),
        };
        self.diags.push(d);
        false
    }

    fn element(
        &mut self,
        kind: &qcar_syntax::Spanned<ast::ElementKind>,
        name: &'a str,
        terminals: &'a [ast::Expr],
        args: &'a [ast::Arg],
        span: Span,
        env: EnvId,
    ) -> Option<(Element, bool)> {
        let keyword = kind.node.keyword();
        let (model_kind, keys, required): (ElementKind, &[&str], &[&str]) = match kind.node {
            ast::ElementKind::Spring => (ElementKind::Spring, &["k", "loss"], &["k"]),
            ast::ElementKind::Damper => (ElementKind::Damper, &["c"], &["c"]),
            ast::ElementKind::Inerter => (ElementKind::Inerter, &["b"], &["b"]),
            ast::ElementKind::Lever => (ElementKind::Lever, &["ratio", "mass"], &["ratio", "mass"]),
        };
        let mut ok = true;
        // The arguments, by their key's position in `keys`.
        let mut found: [Option<&'a ast::Expr>; 2] = [None; 2];
        let get = |found: &[Option<&'a ast::Expr>; 2], key: &str| {
            keys.iter().position(|k| *k == key).and_then(|i| found[i])
        };
        for arg in args {
            let key = arg.name.text.as_str();
            if !keys.contains(&key) {
                let mut d = Diagnostic::error(
                    arg.name.span,
                    format!("a {keyword} has no argument `{key}`"),
                );
                d = match suggest(key, keys.iter().copied()) {
                    Some(s) => d.with_hint(format!("did you mean `{s}`?")),
                    None => d.with_hint(format!("a {keyword} takes: {}", keys.join(", "))),
                };
                self.diags.push(d);
                ok = false;
            } else if get(&found, key).is_some() {
                let d = Diagnostic::error(arg.name.span, format!("`{key}` is given twice"));
                self.diags.push(d);
                ok = false;
            } else if let Some(i) = keys.iter().position(|k| *k == key) {
                found[i] = Some(&arg.value);
            }
        }
        for key in required {
            if get(&found, key).is_none() {
                let example = match *key {
                    "k" => "k = 20 kN/m",
                    "c" => "c = 2 kN*s/m",
                    "b" => "b = 50 kg",
                    "ratio" => "ratio = 3.3",
                    _ => "mass = 0.5 kg",
                };
                let d =
                    Diagnostic::error(span, format!("{keyword} `{name}` is missing `{key} = ...`"))
                        .with_hint(format!("add e.g. `{example}`"));
                self.diags.push(d);
                ok = false;
            }
        }
        let lever = kind.node == ast::ElementKind::Lever;
        if lever && terminals.len() != 2 {
            let d = Diagnostic::error(
                span,
                format!(
                    "a lever takes two terminals (BASE, LOAD), not {}",
                    terminals.len()
                ),
            );
            self.diags.push(d);
            return None;
        }
        if terminals.len() > 2 {
            let d = Diagnostic::error(
                terminals[2].span,
                format!(
                    "a {keyword} has one or two terminals, not {}",
                    terminals.len()
                ),
            )
            .with_hint("combine coordinates into one form, e.g. `(a*x - (a-1)*y, ground)`");
            self.diags.push(d);
            return None;
        }
        let p = self.eval_form(&terminals[0], env, "a terminal");
        let q = match terminals.get(1) {
            Some(t) => self.eval_form(t, env, "a terminal"),
            None => Some(Form {
                form: LinearForm::default(),
                dim: Dim::Free,
            }),
        };
        // Evaluate the coefficients even if a terminal failed, to report their errors too.
        if p.is_none() || q.is_none() {
            for key in keys {
                if let Some(expr) = get(&found, key) {
                    self.eval_scalar(expr, env, "a coefficient");
                }
            }
        }
        let (p, q) = (p?, q?);
        let Some(dim) = p.dim.unify(q.dim) else {
            let d = Diagnostic::error(
                span,
                format!(
                    "the terminals of `{name}` differ in dimension: {} and {}",
                    p.dim, q.dim
                ),
            )
            .with_label(terminals[0].span, format!("in {}", p.dim))
            .with_label(terminals[1].span, format!("in {}", q.dim));
            self.diags.push(d);
            return None;
        };
        let grounded = terminals.len() == 1 || p.form.is_zero() || q.form.is_zero();
        let form = if lever {
            let ratio_expr = get(&found, "ratio")?;
            let r = self.eval_scalar(ratio_expr, env, "a lever ratio")?;
            if !r.dim.fits(Exps::NONE) {
                let d = Diagnostic::error(
                    ratio_expr.span,
                    format!("a lever ratio is dimensionless; this is in {}", r.dim),
                );
                self.diags.push(d);
                return None;
            }
            let ratio = r.value;
            // ratio*LOAD - (ratio-1)*BASE
            q.form.scale(ratio).add_scaled(&p.form, -(ratio - 1.0))
        } else {
            p.form.add_scaled(&q.form, -1.0)
        };
        if form.is_zero() {
            let msg = if lever {
                format!("lever `{name}` moves its mass with ground")
            } else {
                format!("{keyword} `{name}` connects a point to itself")
            };
            let d = Diagnostic::error(span, msg).with_hint("an element needs two different ends; a grounded element is written `(x)` or `(x, ground)`");
            self.diags.push(d);
            return None;
        }
        let form_dim = dim.exps();
        let main_key = required[required.len() - 1];
        let coef_expr = get(&found, main_key)?;
        let coef = self.eval_scalar(coef_expr, env, "a coefficient")?;
        let need = coefficient_exps(model_kind, form_dim);
        let what = match model_kind {
            ElementKind::Spring => "a spring's k",
            ElementKind::Damper => "a damper's c",
            ElementKind::Inerter => "an inerter's b",
            _ => "a lever's mass",
        };
        ok &= self.check_coefficient(coef_expr, coef, need, what, main_key);
        let mut loss = 0.0;
        if let Some(loss_expr) = get(&found, "loss") {
            let l = self.eval_scalar(loss_expr, env, "a loss factor")?;
            if !l.dim.fits(Exps::NONE) {
                let d = Diagnostic::error(
                    loss_expr.span,
                    format!("a loss factor is dimensionless; this is in {}", l.dim),
                );
                self.diags.push(d);
                ok = false;
            }
            loss = l.value;
        }
        if model_kind == ElementKind::Lever && coef.value < 0.0 {
            let d = Diagnostic::error(
                coef_expr.span,
                format!("lever `{name}` has a negative mass"),
            );
            self.diags.push(d);
            ok = false;
        }
        if coef.value == 0.0 {
            let d = Diagnostic::warning(
                coef_expr.span,
                format!("{keyword} `{name}` has {main_key} = 0: it adds nothing"),
            );
            self.diags.push(d);
        }
        ok.then(|| {
            (
                Element {
                    name: name.to_string(),
                    kind: model_kind,
                    coefficient: coef.value,
                    loss,
                    form,
                    form_dim,
                    span,
                },
                grounded || lever,
            )
        })
    }

    fn output(
        &mut self,
        value: &'a ast::Expr,
        env: EnvId,
        element_of: &HashMap<&str, usize>,
    ) -> Option<OutputKind> {
        if let ExprKind::Call { func, args } = &value.kind
            && matches!(func.text.as_str(), "vel" | "acc" | "force")
        {
            if args.len() != 1 {
                let d =
                    Diagnostic::error(value.span, format!("`{}` takes one argument", func.text));
                self.diags.push(d);
                return None;
            }
            let arg = &args[0];
            return match func.text.as_str() {
                "vel" => self
                    .eval_form(arg, env, "the argument of `vel`")
                    .map(|f| OutputKind::Velocity(f.form)),
                "acc" => self
                    .eval_form(arg, env, "the argument of `acc`")
                    .map(|f| OutputKind::Acceleration(f.form)),
                _ => {
                    // A name of the model (not a loop variable or a bound param).
                    let path = match &arg.kind {
                        ExprKind::Path(p)
                            if p.simple_name()
                                .is_none_or(|i| self.flat.lookup(&i.text, env).is_none()) =>
                        {
                            Some(p)
                        }
                        _ => None,
                    };
                    let Some(path) = path else {
                        let d = Diagnostic::error(
                            arg.span,
                            "`force(...)` takes the name of an element",
                        )
                        .with_hint("e.g. `output Ftire = force(tire1)`");
                        self.diags.push(d);
                        return None;
                    };
                    let text = match self.resolve_name(path, env)? {
                        Ok((name, _)) => name.to_string(),
                        Err(text) => text,
                    };
                    let name = text.as_str();
                    if let Some(&e) = element_of.get(name) {
                        return Some(OutputKind::Force { element: e });
                    }
                    let mut d = match self.symbols.get(name) {
                        Some(sym) => Diagnostic::error(
                            arg.span,
                            format!("`{name}` is {}, not an element", sym.decl.what()),
                        ),
                        None => Diagnostic::error(arg.span, format!("unknown element `{name}`")),
                    };
                    match self.symbols.get(name).map(|s| s.decl) {
                        // The element (or the mass on this coordinate) failed to compile:
                        // its error is already reported.
                        Some(Decl::Element) => return None,
                        Some(Decl::Coord(i)) if self.coords[i].kind == CoordKind::Mass => {
                            return None;
                        }
                        Some(Decl::Coord(i)) => {
                            d.message = format!(
                                "`{name}` is a massless {}: no force of its own to observe",
                                if self.coords[i].kind == CoordKind::Node {
                                    "node"
                                } else {
                                    "input"
                                }
                            );
                            d = d
                                .with_hint("name an element that acts on it, e.g. `force(SPRING)`");
                            self.diags.push(d);
                            return None;
                        }
                        _ => {}
                    }
                    if let Some(s) = suggest(name, element_of.keys().copied()) {
                        d = d.with_hint(format!("did you mean `{s}`?"));
                    }
                    self.diags.push(d);
                    None
                }
            };
        }
        self.eval_form(value, env, "an output")
            .map(|f| OutputKind::Displacement(f.form))
    }

    fn sweep(
        &mut self,
        from: &'a ast::Expr,
        to: &'a ast::Expr,
        points: &'a ast::Expr,
        spacing: Option<&qcar_syntax::Spanned<ast::Spacing>>,
        env: EnvId,
    ) -> Option<Sweep> {
        let freq = |this: &mut Self, e: &'a ast::Expr| -> Option<f64> {
            let q = this.eval_scalar(e, env, "a sweep frequency")?;
            if !q.dim.fits(Exps::FREQUENCY) {
                let d = Diagnostic::error(
                    e.span,
                    format!("a sweep frequency must be in Hz; this is in {}", q.dim),
                )
                .with_hint("write e.g. `0.1 Hz` or `1 kHz`");
                this.diags.push(d);
                return None;
            }
            Some(q.value)
        };
        let (f0, f1) = (freq(self, from), freq(self, to));
        let n = self.eval_scalar(points, env, "a number of points");
        let (f0, f1, n) = (f0?, f1?, n?);
        if !n.dim.fits(Exps::NONE)
            || n.value.fract() != 0.0
            || n.value < 1.0
            || n.value > MAX_POINTS as f64
        {
            let d = Diagnostic::error(
                points.span,
                format!(
                    "the number of points must be a whole number from 1 to {MAX_POINTS}, not {}",
                    n.value
                ),
            );
            self.diags.push(d);
            return None;
        }
        let spacing = match spacing.map(|s| s.node) {
            Some(ast::Spacing::Lin) => Spacing::Lin,
            _ => Spacing::Log,
        };
        let sweep = Sweep {
            from_hz: f0,
            to_hz: f1,
            points: n.value as usize,
            spacing,
        };
        if let Err(message) = validate_sweep(&sweep) {
            let d = Diagnostic::error(from.span.to(points.span), message);
            self.diags.push(d);
            return None;
        }
        Some(sweep)
    }
}

/// The most frequencies one sweep may have (each costs a sparse factorisation).
pub const MAX_POINTS: usize = 10_000_000;

/// Checks a frequency grid: positive point count, increasing, log sweeps above 0 Hz.
pub fn validate_sweep(sweep: &Sweep) -> Result<(), String> {
    if sweep.points == 0 {
        return Err("a sweep needs at least one point".into());
    }
    if sweep.points > MAX_POINTS {
        return Err(format!(
            "a sweep has at most {MAX_POINTS} points, not {}",
            sweep.points
        ));
    }
    if !(sweep.from_hz.is_finite() && sweep.to_hz.is_finite()) {
        return Err("sweep frequencies must be finite".into());
    }
    if sweep.from_hz < 0.0 {
        return Err(format!(
            "a sweep cannot start below 0 Hz ({} Hz)",
            sweep.from_hz
        ));
    }
    if sweep.points > 1 && sweep.to_hz <= sweep.from_hz {
        return Err(format!(
            "a sweep must go up: from {} Hz to {} Hz",
            sweep.from_hz, sweep.to_hz
        ));
    }
    if sweep.spacing == Spacing::Log && sweep.from_hz <= 0.0 {
        return Err("a log sweep cannot start at 0 Hz: start above 0, or use `lin`".into());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Compiles `body` after a small valid preamble; returns (line, message) of each
    /// error, lines counted in `body`.
    fn errors(body: &str) -> Vec<(usize, String)> {
        let preamble =
            "input road\nmass body = 10 kg\nspring s0 (road, body) k = 1 kN/m\noutput x = body\n";
        let source = format!("{preamble}{body}");
        let file = match qcar_syntax::parse(&source, qcar_syntax::FileId::MAIN).into_result() {
            Ok(f) => f,
            Err(d) => return located(&source, &d, 4),
        };
        match compile(&file, &CompileOptions::default()) {
            Ok(_) => Vec::new(),
            Err(d) => located(&source, &d, 4),
        }
    }

    fn located(source: &str, diags: &[Diagnostic], skip: usize) -> Vec<(usize, String)> {
        diags
            .iter()
            .filter(|d| d.is_error())
            .map(|d| {
                let line = d.span.map_or(0, |s| {
                    qcar_syntax::line_col(source, s.start as usize).0 - skip
                });
                (line, d.message.clone())
            })
            .collect()
    }

    fn warnings(body: &str) -> Vec<String> {
        let source = format!(
            "input road\nmass body = 10 kg\nspring s0 (road, body) k = 1 kN/m\noutput x = body\n{body}"
        );
        crate::compile_str(&source, &CompileOptions::default())
            .expect("compiles")
            .warnings
            .into_iter()
            .map(|d| d.message)
            .collect()
    }

    #[track_caller]
    fn assert_error(body: &str, line: usize, needle: &str) {
        let errs = errors(body);
        assert!(
            errs.iter().any(|(l, m)| *l == line && m.contains(needle)),
            "expected `{needle}` on line {line} of\n{body}\ngot {errs:?}"
        );
    }

    #[test]
    fn each_semantic_check_reports_at_its_line() {
        assert_error("mass m2 = 1 kgs", 1, "unknown unit `kgs`");
        assert_error("spring s1 (road, bdy) k = 1", 1, "unknown name `bdy`");
        assert_error("mass body = 2 kg", 1, "`body` is declared twice");
        assert_error(
            "damper d (road, body) c = 1 kN/m",
            1,
            "a damper's c must be in N*s/m; this is in N/m",
        );
        assert_error(
            "spring s1 (road, body) k = 2 kg",
            1,
            "a spring's k must be in N/m",
        );
        assert_error(
            "inerter i (road, body) b = 2 N/m",
            1,
            "an inerter's b must be in kg",
        );
        assert_error("let a = 1 kg + 1 m", 1, "cannot add kg and m");
        assert_error("mass m2 = -1 kg", 1, "negative");
        assert_error("mass m2 = 0 kg", 1, "is zero");
        assert_error("let a = 1e300 * 1e300", 1, "evaluates to inf");
        assert_error("let z = 0\nlet a = 1 / z", 2, "division by zero");
        assert_error("let a = b\nlet b = a", 2, "depends on itself");
        assert_error(
            "spring s1 (body, body) k = 1",
            1,
            "connects a point to itself",
        );
        assert_error("spring s1 (road * body) k = 1", 1, "not linear");
        assert_error("spring s1 (body + 1) k = 1", 1, "not linear");
        assert_error("spring s1 (body / body) k = 1", 1, "not linear");
        assert_error("output y = nothing", 1, "unknown name `nothing`");
        assert_error("output f = force(nothing)", 1, "unknown element `nothing`");
        assert_error("node n\noutput f = force(n)", 2, "massless node");
        assert_error(
            "lever l (road, body) mass = 1 kg",
            1,
            "missing `ratio = ...`",
        );
        assert_error("lever l (road, body) ratio = 2", 1, "missing `mass = ...`");
        assert_error("sweep 10 Hz .. 1 Hz, 10 points", 1, "must go up");
        assert_error("sweep 1 Hz .. 10 Hz, 0 points", 1, "whole number");
        assert_error(
            "sweep 0 Hz .. 10 Hz, 10 points, log",
            1,
            "log sweep cannot start at 0 Hz",
        );
        assert_error("sweep 1 kg .. 10 Hz, 10 points", 1, "must be in Hz");
        assert_error("input road", 1, "`road` is declared twice");
        assert_error("case c { nope = 1 }", 1, "not a param");
        assert_error(
            "param p = 1 kg\ncase c { p = 1 N }",
            2,
            "`p` is in kg, but case `c` sets it in N",
        );
        assert_error(
            "spring s1 (road, body) k = 1, q = 2",
            1,
            "has no argument `q`",
        );
        assert_error("spring s1 (road, body)", 1, "missing `k = ...`");
        assert_error("let a = sqrt(1 kg)", 1, "square root of kg");
        assert_error("let a = sqrt(-1)", 1, "negative");
        assert_error("let a = foo(1)", 1, "unknown function `foo`");
        assert_error("let a = vel(body)", 1, "may only be a whole output");
        assert_error("mass ground = 1 kg", 1, "reserved");
        assert_error("force f at road", 1, "acts on no free coordinate");
        assert_error(
            "spring s1 (road, body, body) k = 1",
            1,
            "one or two terminals",
        );
        assert_error("let a = 2 ^ (1 kg)", 1, "exponent must be dimensionless");
        assert_error(
            "mass r = 2 kg*m^2\nspring t (r, body) k = 1",
            2,
            "differ in dimension",
        );
    }

    #[test]
    fn several_errors_are_all_reported() {
        let errs =
            errors("mass m2 = 1 kgs\nspring s1 (road, bdy) k = 1\ndamper d (road, body) c = 1 N/m");
        let lines: Vec<usize> = errs.iter().map(|(l, _)| *l).collect();
        assert_eq!(lines, [1, 2, 3], "{errs:?}");
    }

    #[test]
    fn warnings_do_not_fail_the_compile() {
        assert!(
            warnings("param spare = 2")
                .iter()
                .any(|w| w.contains("never used"))
        );
        assert!(
            warnings("damper d (road, body) c = 0")
                .iter()
                .any(|w| w.contains("c = 0"))
        );
        assert!(
            warnings("mass free = 1 kg\ndamper d (body, free) c = 1")
                .iter()
                .any(|w| w.contains("no spring path"))
        );
    }

    #[test]
    fn bare_numbers_take_the_slot_s_dimension_and_units_scale() {
        let model = crate::compile_str(
            "param m = 2000 g\ninput road\nmass body = m\nspring s (road, body) k = 3 * 2 kN/m\ndamper d (road, body) c = 50\noutput x = body",
            &CompileOptions::default(),
        )
        .unwrap();
        let k = model.elements.iter().find(|e| e.name == "s").unwrap();
        assert_eq!(k.coefficient, 6000.0);
        let m = model.elements.iter().find(|e| e.name == "body").unwrap();
        assert_eq!(m.coefficient, 2.0);
        let d = model.elements.iter().find(|e| e.name == "d").unwrap();
        assert_eq!(d.coefficient, 50.0);
    }

    #[test]
    fn indexed_names_are_found_by_base_and_index() {
        // A dense run with a hole, far-off and negative indices, nested indices, a plain name.
        let names = [
            "m[1]",
            "m[2]",
            "m[4]",
            "m[1000]",
            "m[-3]",
            "tire[2].m[7]",
            "m",
        ];
        let mut symbols = Symbols::default();
        for n in names {
            symbols.insert(n, Decl::Element, Span::default());
        }
        for n in names {
            assert_eq!(symbols.get(n).map(|s| s.name), Some(n));
        }
        for n in [
            "m[3]",
            "m[0]",
            "m[999]",
            "m[5]",
            "tire[2].m[8]",
            "tire.m[7]",
            "x",
        ] {
            assert!(symbols.get(n).is_none(), "{n}");
        }
        let found = symbols.get_parts("tire[2].m", Some(7)).map(|s| s.name);
        assert_eq!(found, Some("tire[2].m[7]"));
        for i in [0, 7, -12, i64::MAX, i64::MIN] {
            let mut text = String::from("s");
            crate::elaborate::push_index(&mut text, i);
            assert_eq!(text, format!("s[{i}]"));
            assert_eq!(crate::elaborate::split_index(&text), Some(("s", i)));
        }
    }

    #[test]
    fn a_rotation_is_a_coordinate_with_an_inertia() {
        let model = crate::compile_str(
            "input road\nmass z = 1000 kg\nmass pitch = 2100 kg*m^2\npoint front = z + 1.2 m * pitch\nspring s (road, front) k = 20 kN/m\nspring r (pitch) k = 5 kN*m\noutput x = front",
            &CompileOptions::default(),
        )
        .unwrap();
        let pitch = model.coords.iter().find(|c| c.name == "pitch").unwrap();
        assert_eq!(pitch.dim, Dim::NONE);
        let s = model.elements.iter().find(|e| e.name == "s").unwrap();
        assert_eq!(
            s.form
                .coefficient(model.coord_index("pitch").unwrap())
                .abs(),
            1.2
        );
    }
}
