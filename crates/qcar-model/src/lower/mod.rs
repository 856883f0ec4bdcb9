//! Lowering: the elaborated statements to a [`Model`]. Declares every name (one symbol
//! table, indexed names by base and index), evaluates lets, points, masses, element
//! coefficients, forms, outputs and the sweep through the one evaluator
//! ([`crate::eval`]) with the params already evaluated ([`crate::params`]), then hands the
//! elements to [`crate::checks`] and [`crate::assembly`].
//!
//! Evaluation is lazy and memoised, so statements may appear in any order; a cycle among
//! `let`s is reported with its chain. Checks keep going after an error and report all of
//! them; a failed value is remembered as failed so one mistake gives one diagnostic.
//!
//! Architecture invariant: lowering never expands loops or components and never
//! re-evaluates a param; it reads the flat statements and the params' values.

mod delays;
mod elements;
mod outputs;
mod sweep;

pub use sweep::{MAX_POINTS, validate_sweep};

use crate::assembly::assemble;
use crate::checks;
use crate::compile::CompileOptions;
use crate::elaborate::{EnvId, Flat, Local};
use crate::eval::{self, Form, Quantity, Scope, Value};
use crate::form::LinearForm;
use crate::model::*;
use crate::params::Params;
use crate::units::{Dim, Exps};
use qcar_syntax::ast::{self, ExprKind, StmtKind};
use qcar_syntax::{Diagnostic, Diagnostics, Span, suggest};
use rustc_hash::FxHashMap as HashMap;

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
///
/// Names that end in decimal digits (`m123`, what generated flat files write) are kept the
/// same way, by the base before the digits (in their own map: `m123` is not `m[123]`), so
/// a flat file's 300,000 distinct names are not 300,000 entries of a hash table, each
/// lookup a cache miss.
#[derive(Default)]
struct Symbols<'a> {
    list: Vec<Symbol<'a>>,
    plain: HashMap<&'a str, u32>,
    indexed: HashMap<&'a str, IndexRun>,
    numbered: HashMap<&'a str, IndexRun>,
}

/// A name that ends in decimal digits without a leading zero (`m123`, `s0`), as the base
/// before them and their number: the one way to write that number, so the split is
/// one-to-one. `m007`, `x` and `12` are not split.
fn split_number(name: &str) -> Option<(&str, i64)> {
    let b = name.as_bytes();
    let digits = b.iter().rev().take_while(|c| c.is_ascii_digit()).count();
    if digits == 0 || digits == b.len() || digits > 15 {
        return None;
    }
    let start = b.len() - digits;
    if b[start] == b'0' && digits > 1 {
        return None;
    }
    Some((&name[..start], name[start..].parse().ok()?))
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
        if let Some((base, i)) = crate::elaborate::split_index(name) {
            return self.indexed.get(base)?.get(i);
        }
        match split_number(name) {
            Some((base, i)) => self.numbered.get(base)?.get(i),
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
            None => self.id(base)?,
        };
        Some(&self.list[id as usize])
    }

    fn get_key_value(&self, name: &str) -> Option<(&'a str, &Symbol<'a>)> {
        self.get(name).map(|s| (s.name, s))
    }

    fn keys(&self) -> impl Iterator<Item = &'a str> + '_ {
        self.list.iter().map(|s| s.name)
    }

    /// Adds a name that is not declared yet.
    fn insert(&mut self, name: &'a str, decl: Decl<'a>, span: Span) {
        let id = self.list.len() as u32;
        self.list.push(Symbol { name, decl, span });
        if let Some((base, i)) = crate::elaborate::split_index(name) {
            self.indexed.entry(base).or_default().insert(i, id);
        } else if let Some((base, i)) = split_number(name) {
            self.numbered.entry(base).or_default().insert(i, id);
        } else {
            self.plain.insert(name, id);
        }
    }
}

struct CoordDecl<'a> {
    name: &'a str,
    kind: CoordKind,
    mass: Option<(&'a ast::Expr, EnvId)>,
    span: Span,
}

pub(crate) struct Compiler<'a> {
    flat: &'a Flat<'a>,
    /// The text of the model file, for its stubs (see [`qcar_syntax::parse_stubbed`]).
    source: Option<&'a str>,
    symbols: Symbols<'a>,
    /// Declaration order of lets, for reporting.
    let_order: Vec<&'a str>,
    /// The params, evaluated; their use is counted here.
    params: Params<'a>,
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
    pub diags: Diagnostics,
    /// Scratch space for the concrete text of a name being resolved.
    name_buf: String,
    /// `input NAME = delay(..)`: the declared coordinate and its expression.
    delays: Vec<(usize, &'a ast::Expr, EnvId)>,
}

impl<'a> Compiler<'a> {
    pub fn new(
        flat: &'a Flat<'a>,
        source: Option<&'a str>,
        params: Params<'a>,
        diags: Diagnostics,
    ) -> Self {
        let mut cache = HashMap::default();
        cache.extend(params.let_values.iter().map(|(k, v)| (*k, v.clone())));
        Compiler {
            flat,
            source,
            symbols: Symbols::default(),
            let_order: Vec::new(),
            params,
            coords: Vec::new(),
            coord_index: Vec::new(),
            coord_dims: Vec::new(),
            masses: Vec::new(),
            cache,
            bound: vec![None; flat.bindings as usize],
            active: Vec::new(),
            diags,
            name_buf: String::new(),
            delays: Vec::new(),
        }
    }

    // ---- pass 1: names ------------------------------------------------------------------

    pub fn declare(&mut self) {
        let flat = self.flat;
        self.symbols.reserve(flat.stmts.len());
        for fs in &flat.stmts {
            let (stmt, text, env) = (fs.stmt, flat.name(fs), fs.env);
            let (name, decl) = match &stmt.kind {
                StmtKind::Param { name, .. } => (name, Decl::Param),
                StmtKind::Let { name, value } => {
                    self.let_order.push(text);
                    (name, Decl::Let(value, env))
                }
                StmtKind::Input { name, value } => {
                    let decl = self.add_coord(text, name.span, CoordKind::Input, None);
                    if let Some(value) = value {
                        self.delays.push((self.coords.len() - 1, value, env));
                    }
                    (&name.ident, decl)
                }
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
            Some(Decl::Let(expr, env)) | Some(Decl::Point(expr, env)) => {
                eval::eval(self, expr, env)
            }
            _ => unreachable!("eval_named is only called for lets and points"),
        };
        self.active.pop();
        // A cycle found below may already have poisoned this name.
        if let Some(None) = self.cache.get(name) {
            return None;
        }
        self.cache.insert(name, value.clone());
        value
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
                Some(q) if q.dim.exps() == Exps::INERTIA => Dim::Known(Exps::NONE),
                _ => Dim::Known(Exps::LENGTH),
            },
        };
        self.coord_dims[i] = Some(dim);
        dim
    }

    fn mass_value(&mut self, i: usize, expr: &ast::Expr, env: EnvId) -> Option<Quantity> {
        if let Some(q) = self.masses[i] {
            return q;
        }
        let q = eval::eval_scalar(self, expr, env, "a mass");
        let q = q.and_then(|q| {
            if q.dim.fits(Exps::MASS) || q.dim.fits(Exps::INERTIA) {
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

    /// The model-level name `path` means in `env` (`tire.m[3]`), as one of the symbols'
    /// keys when it is declared; `Err` with the text when it is not, `None` when an index
    /// failed (reported).
    fn resolve_name(
        &mut self,
        path: &ast::Path,
        env: EnvId,
    ) -> Option<Result<(&'a str, Decl<'a>), String>> {
        let mut buf = std::mem::take(&mut self.name_buf);
        let mut index_errors = Vec::new();
        let index = self
            .flat
            .write_base(path, env, &mut buf, &mut self.params, &mut index_errors);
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

    /// A stub's statement, parsed again whole from the source; an error if there is no
    /// source or it does not give the statement back (neither happens to a stub of
    /// [`crate::compile_source`]'s own parse).
    fn reparse(&mut self, stmt: &ast::Stmt) -> Option<ast::Stmt> {
        let whole = self
            .source
            .and_then(|source| qcar_syntax::reparse_statement(source, stmt.span));
        if whole.is_none() {
            let d = Diagnostic::error(
                stmt.span,
                "this statement's tree was not kept (a stub of `parse_stubbed`)",
            )
            .with_hint("compile a stubbed parse with `compile_source`, which has its text");
            self.diags.push(d);
        }
        whole
    }

    // ---- pass 2: the model -----------------------------------------------------------------

    /// The model without its matrices, and which elements also hold against ground (for
    /// the floating check): [`finish`] checks the network and assembles it, after the
    /// compiler and the flat statements are dropped, so that their memory is free again.
    pub fn build(&mut self, options: &CompileOptions) -> Option<(Model, Vec<bool>)> {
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
                // Evaluated, and their errors reported, by the params phase.
                StmtKind::Param { .. } => {}
                StmtKind::Let { name, .. } => {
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
                    if let Some(element) =
                        self.mass(decl_name, value, at.as_deref(), stmt.span, env)
                    {
                        elements.push(element);
                        grounded.push(true);
                    }
                }
                StmtKind::Element {
                    kind,
                    terminals,
                    args,
                    ..
                } => {
                    // A stub's tree lives only while it is lowered.
                    let whole;
                    let (terminals, args) = if stmt.is_stub() {
                        whole = self.reparse(stmt);
                        match whole.as_ref().map(|s| &s.kind) {
                            Some(StmtKind::Element {
                                terminals, args, ..
                            }) => (&terminals[..], &args[..]),
                            _ => continue,
                        }
                    } else {
                        (&terminals[..], &args[..])
                    };
                    if let Some((element, ground)) =
                        self.element(kind, decl_name, terminals, args, stmt.span, env)
                    {
                        elements.push(element);
                        grounded.push(ground);
                    }
                }
                StmtKind::Force { at, .. } => {
                    if let Some(form) =
                        eval::eval_form(self, at, env, "a force's point of application")
                    {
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
                            .with_hint("remove all but one `sweep` line");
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

        // Before the unused-param check: a delay may be a param's only use.
        let n_prescribed = self
            .coords
            .iter()
            .filter(|c| c.kind == CoordKind::Input)
            .count();
        let delays = self.delays(self.coords.len() - n_prescribed);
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
            .filter(|&(i, c)| c.kind == CoordKind::Input && !delays.contains_key(&i))
            .map(|(i, c)| Input {
                name: c.name.clone(),
                kind: InputKind::Displacement { coord: i },
                span: c.span,
            })
            .collect();
        let delayed = delays::delayed_inputs(&coords, &inputs, &delays);
        inputs.extend(forces);

        if self.diags.has_errors() {
            return None;
        }
        self.diags.extend(checks::io_warnings(
            model_span.unwrap_or_default(),
            inputs.len(),
            outputs.len(),
        ));

        let params = self.values_of(&self.params.order.clone(), true);
        let lets = self.values_of(&self.let_order.clone(), false);
        let case_names = flat
            .stmts
            .iter()
            .filter_map(|s| match &s.stmt.kind {
                StmtKind::Case { name, .. } => Some(name.text.to_string()),
                _ => None,
            })
            .collect();

        Some((
            Model {
                name: name
                    .or_else(|| options.default_name.clone())
                    .unwrap_or_else(|| "unnamed".to_string()),
                description,
                case: options.case.clone(),
                coords,
                n_free,
                elements,
                inputs,
                delayed,
                outputs,
                sweep: sweep.unwrap_or(Sweep::DEFAULT),
                params,
                lets,
                case_names,
                // Assembled by `finish`, once the compiler's tables are gone.
                matrices: assemble(0, &[]),
                warnings: Vec::new(),
            },
            grounded,
        ))
    }

    fn values_of(&mut self, names: &[&'a str], are_params: bool) -> Vec<ParamValue> {
        names
            .iter()
            .filter_map(|&n| {
                let (q, source) = if are_params {
                    let p = &self.params.params[n];
                    (p.value.flatten()?, p.source)
                } else {
                    let Some(Value::Scalar(q)) = self.cache.get(n).cloned().flatten() else {
                        return None;
                    };
                    (q, ValueSource::Default)
                };
                Some(ParamValue {
                    name: n.to_string(),
                    value: q.value,
                    dim: q.dim,
                    angle: q.angle,
                    source,
                })
            })
            .collect()
    }

    fn warn_unused_params(&mut self) {
        for name in self.params.order.clone() {
            if !self.params.used.contains(name)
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
}

impl<'a> Scope<'a> for Compiler<'a> {
    fn report(&mut self, d: Diagnostic) {
        self.diags.push(d);
    }

    fn path(&mut self, path: &ast::Path, span: Span, env: EnvId) -> Option<Value> {
        if let Some(ident) = path.simple_name() {
            match self.flat.lookup(&ident.text, env) {
                Some(Local::LoopVar(v)) => {
                    return Some(Value::Scalar(Quantity::new(v as f64, Dim::Free)));
                }
                Some(Local::Bound(b)) => {
                    if let Some(value) = &self.bound[b.id as usize] {
                        return value.clone();
                    }
                    let value = eval::eval(self, b.expr, b.env);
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
                        Value::Scalar(Quantity::new(std::f64::consts::PI, Dim::Free))
                    } else {
                        Value::Form(Form {
                            form: LinearForm::default(),
                            dim: Dim::Free,
                        })
                    });
                }
                _ if self.flat.is_dropped(&text) => return None,
                _ => {
                    let mut d = Diagnostic::error(span, format!("unknown name `{text}`"));
                    let names = self.symbols.keys().chain(["ground", "pi"]);
                    if self.diags.may_suggest()
                        && let Some(s) = suggest(&text, names)
                    {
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
            self.params.used.insert(name);
        }
        match decl {
            // Evaluated before elaboration; the params phase reported its errors.
            Decl::Param => self.params.value(name).flatten().map(Value::Scalar),
            Decl::Let(..) | Decl::Point(..) => self.eval_named(name, span),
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

    fn declared(&self, name: &str) -> Option<(Span, &'static str)> {
        self.symbols.get(name).map(|s| (s.span, s.decl.what()))
    }

    fn note_used(&mut self, name: &str) {
        if let Some((
            key,
            Symbol {
                decl: Decl::Param, ..
            },
        )) = self.symbols.get_key_value(name)
        {
            self.params.used.insert(key);
        }
    }
}

/// The checks of the network and the assembly of `M`, `C`, `K` of a built model
/// ([`Compiler::build`]); `None` when the network is undetermined (the errors are in
/// `diags`).
pub(crate) fn finish(
    mut model: Model,
    grounded: &[bool],
    diags: &mut Diagnostics,
) -> Option<Model> {
    let (coords, elements, n_free) = (&model.coords, &model.elements, model.n_free);
    // The checks of the network and the matrices are independent; a large model
    // runs them on two threads.
    let checks_of = || {
        let floating = checks::floating_coordinates(coords, elements, grounded);
        let undetermined = checks::undetermined_coordinates(n_free, elements);
        (floating, undetermined)
    };
    let ((floating, undetermined), matrices) = if elements.len() >= PARALLEL_ASSEMBLY {
        std::thread::scope(|scope| {
            let checks = scope.spawn(checks_of);
            let matrices = assemble(coords.len(), elements);
            (checks.join().expect("the checks run"), matrices)
        })
    } else {
        (checks_of(), assemble(coords.len(), elements))
    };
    if !undetermined.is_empty() {
        diags.extend(checks::undetermined_errors(coords, &undetermined));
        return None;
    }
    diags.extend(checks::floating_warning(coords, &floating));
    model.matrices = matrices;
    Some(model)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::compile;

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
    fn numbered_names_are_kept_by_base_and_number_and_stay_distinct() {
        assert_eq!(split_number("m123"), Some(("m", 123)));
        assert_eq!(split_number("tire.s0"), Some(("tire.s", 0)));
        for n in ["m007", "m00", "x", "12", "m", "m1234567890123456"] {
            assert_eq!(split_number(n), None, "{n}");
        }
        // `m1`, `m01`, `m[1]` and `m` are four names.
        let names = ["m1", "m01", "m[1]", "m", "m2", "m0", "k10", "m1000000"];
        let mut symbols = Symbols::default();
        for n in names {
            symbols.insert(n, Decl::Element, Span::default());
        }
        for n in names {
            assert_eq!(symbols.get(n).map(|s| s.name), Some(n));
        }
        for n in ["m3", "m001", "m[2]", "k1", "m10", "m999999"] {
            assert!(symbols.get(n).is_none(), "{n}");
        }
        assert_eq!(symbols.get_parts("m1", None).map(|s| s.name), Some("m1"));
        // A flat file's numbered chain compiles as its loop twin does.
        let flat = crate::compile_str(
            "input road\nmass m1 = 1 kg\nmass m2 = 1 kg\nmass m01 = 2 kg\nspring s1 (road, m1) k = 1 kN/m\nspring s2 (m1, m2) k = 1 kN/m\nspring s3 (m2, m01) k = 1 kN/m\noutput x = m2",
            &CompileOptions::default(),
        )
        .unwrap();
        let names: Vec<&str> = flat.coords.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["m1", "m2", "m01", "road"]);
        let m01 = flat.matrices.mass.to_dense();
        assert_eq!((m01[(2, 2)], m01[(0, 0)]), (2.0, 1.0));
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
