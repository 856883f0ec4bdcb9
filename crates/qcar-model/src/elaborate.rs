//! Elaboration: `component`/`use` and `for` (and the components of imported libraries)
//! expanded into the flat list of core statements that [`crate::lower`] lowers.
//!
//! Every declared name gets its concrete text: `m[i]` in a loop becomes `m[1]`, `m[2]`,
//! ...; inside an instance `tire` of a component, its own names become `tire.m[1]`.
//! Expressions are not rewritten or copied. Each flat statement points at its statement in
//! the source tree and at an *environment*: a chain of frames holding the loop variables'
//! values and the component instance, whose params and ports are bound to expressions in
//! the environment of its `use`. The compiler resolves names through that chain as it
//! evaluates ([`Flat::lookup`], [`Flat::write_base`]): a loop variable is a number, a
//! param or port is its bound expression, a name the component declares gets the
//! instance prefix, and any other name is the model's top level (so `ground`, `pi` and
//! the model's params stay visible). A 100,000-segment loop so costs one small frame per
//! iteration and one name per declaration, not a copy of its expressions.
//!
//! Loop bounds and indices are evaluated by the one evaluator ([`crate::eval`]) in a
//! params-only scope ([`BoundScope`]): literals, loop variables, component params and the
//! model's top-level params, already evaluated under the case and the overrides
//! ([`crate::params`]). They must be whole and dimensionless. Spans are the source's, so a
//! diagnostic in a library points into the library's file. Errors do not stop the
//! expansion; what they leave undeclared is recorded ([`Flat::is_dropped`]).
//!
//! Architecture invariant: elaboration expands; it evaluates nothing but bounds and
//! indices, never an element's value or a let.

use crate::compile::{CompileOptions, Override};
use crate::eval::{self, Quantity, Scope, Value};
use crate::params::Params;
use crate::units::Dim;
use qcar_syntax::ast::{self, DeclName, Expr, ExprKind, Ident, Path, SourceFile, Stmt, StmtKind};
use qcar_syntax::{Diagnostic, Span, name_list, suggest};
use rustc_hash::{FxHashMap as HashMap, FxHashSet as HashSet};

/// Components nested deeper than this are refused (a component that uses itself).
const MAX_DEPTH: usize = 64;
/// Statements one elaboration may produce at most (a loop bound gone wrong, or a model
/// too large for the memory of a machine). Compiling a loop model takes about 320 bytes
/// per statement, matrices included (measured in session 7: 3.9e6 statements peak at
/// 1.22 GB in `qcar matrices`), so a model at the limit needs about 4 GB.
#[cfg(not(test))]
const MAX_STATEMENTS: usize = 12_000_000;
/// Small in unit tests, so that a test can reach it.
#[cfg(test)]
const MAX_STATEMENTS: usize = 10_000;

/// An environment: an index into [`Flat`]'s frames.
pub(crate) type EnvId = u32;
/// The model's top level.
pub(crate) const ROOT: EnvId = 0;

/// The elaborated model: its core statements in order, each with its concrete name and
/// the environment its expressions are evaluated in.
pub(crate) struct Flat<'a> {
    pub stmts: Vec<FlatStmt<'a>>,
    frames: Vec<Frame<'a>>,
    instances: Vec<Instance<'a>>,
    /// The locals of each component (names its body declares), by component index.
    locals: Vec<HashSet<&'a str>>,
    /// Every concrete name, back to back; [`FlatStmt`] holds a range into it.
    names: String,
    /// How many bindings there are (their ids are `0..bindings`).
    pub bindings: u32,
    /// Names (and instance prefixes, ending in `.`) that an elaboration error left
    /// undeclared: lowering does not report them again as unknown.
    dropped: HashSet<String>,
}

/// A core statement of the elaborated model.
#[derive(Clone, Copy)]
pub(crate) struct FlatStmt<'a> {
    pub stmt: &'a Stmt,
    pub env: EnvId,
    /// The declared name's range in [`Flat::names`] (empty for unnamed statements).
    name: (u32, u32),
}

struct Frame<'a> {
    parent: EnvId,
    kind: FrameKind<'a>,
}

enum FrameKind<'a> {
    Root,
    Loop {
        var: &'a str,
        value: i64,
    },
    /// A component instance's body: its first `visible` params are in scope (all of them,
    /// except while a param's default is evaluated, which sees the params before it).
    Instance {
        instance: u32,
        visible: u32,
    },
}

struct Instance<'a> {
    /// `tire.` for instance `tire`.
    prefix: String,
    component: u32,
    params: Vec<(&'a str, Binding<'a>)>,
    ports: Vec<(&'a str, Binding<'a>)>,
}

/// A component param or port: the expression bound to it and where that is evaluated.
/// Its value is the same at every use, so the compiler evaluates it once, by `id`.
#[derive(Clone, Copy)]
pub(crate) struct Binding<'a> {
    pub expr: &'a Expr,
    pub env: EnvId,
    pub id: u32,
}

/// What a plain name means in an environment, when it is not a model-level name.
pub(crate) enum Local<'a> {
    LoopVar(i64),
    Bound(Binding<'a>),
}

impl<'a> Flat<'a> {
    fn new() -> Self {
        Flat {
            stmts: Vec::new(),
            frames: vec![Frame {
                parent: ROOT,
                kind: FrameKind::Root,
            }],
            instances: Vec::new(),
            locals: Vec::new(),
            names: String::new(),
            bindings: 0,
            dropped: HashSet::default(),
        }
    }

    /// Whether `name` would have been declared but for an error already reported.
    pub fn is_dropped(&self, name: &str) -> bool {
        let base = split_index(name).map_or(name, |(b, _)| b);
        // Looked up by its base and by each prefix ending in `.`: one probe per segment,
        // not a scan of the dropped names for each unknown one.
        self.dropped.contains(base)
            || name
                .match_indices('.')
                .any(|(i, _)| self.dropped.contains(&name[..=i]))
    }

    /// The file as it is: every statement at the top level, named as written. For a file
    /// in the core language (see [`needs_elaboration`]).
    pub fn plain(file: &'a SourceFile) -> Self {
        let mut flat = Flat::new();
        flat.names.reserve(file.stmts.len() * 8);
        flat.stmts.reserve(file.stmts.len());
        for stmt in &file.stmts {
            let start = flat.names.len();
            if let Some(name) = stmt_name(stmt) {
                flat.names.push_str(&name.text);
            }
            flat.stmts.push(FlatStmt {
                stmt,
                env: ROOT,
                name: (start as u32, flat.names.len() as u32),
            });
        }
        flat
    }

    /// The concrete name a statement declares (`tire.m[3]`), `""` for unnamed ones.
    pub fn name(&self, s: &FlatStmt<'a>) -> &str {
        &self.names[s.name.0 as usize..s.name.1 as usize]
    }

    /// A loop variable or a component param or port named `name` in `env`, innermost
    /// first; `None` for any other name. Frames stop at the instance: a component's body
    /// does not see the loops around its `use`.
    pub fn lookup(&self, name: &str, env: EnvId) -> Option<Local<'a>> {
        let mut env = env;
        loop {
            let frame = &self.frames[env as usize];
            match &frame.kind {
                FrameKind::Root => return None,
                FrameKind::Loop { var, value } => {
                    if *var == name {
                        return Some(Local::LoopVar(*value));
                    }
                }
                FrameKind::Instance { instance, visible } => {
                    let inst = &self.instances[*instance as usize];
                    let param = inst.params[..*visible as usize]
                        .iter()
                        .find(|(n, _)| *n == name);
                    let found = param.or_else(|| inst.ports.iter().find(|(n, _)| *n == name));
                    return found.map(|(_, b)| Local::Bound(*b));
                }
            }
            env = frame.parent;
        }
    }

    /// The instance prefix a name written `first...` gets in `env`: the innermost
    /// instance's, if its component declares `first`.
    fn prefix(&self, first: &str, env: EnvId) -> &str {
        let mut env = env;
        loop {
            let frame = &self.frames[env as usize];
            match &frame.kind {
                FrameKind::Root => return "",
                FrameKind::Loop { .. } => env = frame.parent,
                FrameKind::Instance { instance, .. } => {
                    let inst = &self.instances[*instance as usize];
                    return if self.locals[inst.component as usize].contains(first) {
                        &inst.prefix
                    } else {
                        ""
                    };
                }
            }
        }
    }

    /// Writes the model-level name `path` means in `env` into `out` (`tire.m` for
    /// `m[i - 1]` in instance `tire`), without the last segment's index, which is returned instead
    /// (`tire.m` and `Some(3)`), so that an indexed name is found without formatting it.
    /// `None` if an index failed (its error is reported).
    pub fn write_base(
        &self,
        path: &Path,
        env: EnvId,
        out: &mut String,
        params: &mut Params<'a>,
        diags: &mut Vec<Diagnostic>,
    ) -> Option<Option<i64>> {
        out.clear();
        out.push_str(self.prefix(&path.segments[0].name.text, env));
        let mut ok = true;
        let last = path.segments.len() - 1;
        let mut last_index = None;
        for (k, seg) in path.segments.iter().enumerate() {
            if k > 0 {
                out.push('.');
            }
            out.push_str(&seg.name.text);
            if let Some(index) = &seg.index {
                match self.index(index, env, params, diags) {
                    Some(i) if k == last => last_index = Some(i),
                    Some(i) => push_index(out, i),
                    None => ok = false,
                }
            }
        }
        ok.then_some(last_index)
    }

    /// A whole, dimensionless number from an index or a loop bound, by the one evaluator
    /// in the params-only scope ([`BoundScope`]).
    pub fn index(
        &self,
        expr: &Expr,
        env: EnvId,
        params: &mut Params<'a>,
        diags: &mut Vec<Diagnostic>,
    ) -> Option<i64> {
        let mut scope = BoundScope {
            flat: self,
            params,
            diags,
        };
        eval::eval_whole(&mut scope, expr, env, "an index or loop bound")
    }
}

/// What names mean in a loop bound or an index: numbers, loop variables, component params
/// (their bound expressions, in the environment of their `use`) and the model's params,
/// already evaluated. Nothing else exists yet when loops are expanded.
struct BoundScope<'f, 'a> {
    flat: &'f Flat<'a>,
    params: &'f mut Params<'a>,
    diags: &'f mut Vec<Diagnostic>,
}

impl<'a> Scope<'a> for BoundScope<'_, 'a> {
    fn report(&mut self, d: Diagnostic) {
        self.diags.push(d);
    }

    fn path(&mut self, path: &Path, span: Span, env: EnvId) -> Option<Value> {
        if let Some(ident) = path.simple_name() {
            match self.flat.lookup(&ident.text, env) {
                Some(Local::LoopVar(v)) => {
                    return Some(Value::Scalar(Quantity::new(v as f64, Dim::Free)));
                }
                Some(Local::Bound(b)) => return eval::eval(self, b.expr, b.env),
                None => {}
            }
            let name = ident.text.as_str();
            if self.flat.prefix(name, env).is_empty()
                && let Some((&key, _)) = self.params.params.get_key_value(name)
            {
                self.params.used.insert(key);
                return self.params.value(key).flatten().map(Value::Scalar);
            }
            if name == "pi" {
                return Some(Value::Scalar(Quantity::new(
                    std::f64::consts::PI,
                    Dim::Free,
                )));
            }
        }
        let name = crate::params::written(path);
        let mut d = Diagnostic::error(
            span,
            format!(
                "`{name}` is not known here: an index or loop bound may use numbers, loop variables, component params and the model's params"
            ),
        );
        if self.diags.len() < qcar_syntax::MAX_SUGGESTING
            && let Some(s) = suggest(&name, self.params.order.iter().copied())
        {
            d = d.with_hint(format!("did you mean `{s}`?"));
        }
        self.diags.push(d);
        None
    }

    fn declared(&self, name: &str) -> Option<(Span, &'static str)> {
        self.params.params.get(name).map(|p| (p.span, "a param"))
    }

    fn note_used(&mut self, name: &str) {
        if let Some((&key, _)) = self.params.params.get_key_value(name) {
            self.params.used.insert(key);
        }
    }
}

/// Expands the file (its imported `libraries` read by [`crate::imports`]) with its
/// top-level params already evaluated; returns the flat model and the overrides of
/// component params (`instance.param`) it could not place. Errors go to `diags`; the
/// expansion goes on past them, so that lowering reports the rest of the file's errors.
pub(crate) fn elaborate<'a>(
    file: &'a SourceFile,
    libraries: &'a [SourceFile],
    options: &'a CompileOptions,
    params: Params<'a>,
    diags: &mut Vec<Diagnostic>,
    imports_failed: bool,
) -> (Flat<'a>, Params<'a>) {
    let mut e = Elaborator {
        imports_failed,
        components: HashMap::default(),
        defs: Vec::new(),
        flat: Flat::new(),
        sets: HashMap::default(),
        params,
        diags: std::mem::take(diags),
        produced: 0,
        overflowed: false,
        nesting: 0,
        count_cut: false,
        checked_loops: HashSet::default(),
        top: &file.stmts,
        top_names: None,
    };
    for stmt in &file.stmts {
        e.define_component(stmt);
    }
    for lib in libraries {
        for stmt in &lib.stmts {
            e.define_component(stmt);
        }
    }
    // `instance.param=...` belongs to a component; the params phase took the rest.
    let mut placed: Vec<&'a Override> = Vec::new();
    for o in &options.set {
        if o.name.contains('.') {
            e.sets.insert(o.name.clone(), o);
            placed.push(o);
        }
    }
    e.expand(&file.stmts, ROOT, false, 0);
    for o in placed {
        if e.sets.contains_key(&o.name) {
            e.diags.push(
                Diagnostic::error(
                    o.value.span,
                    format!(
                        "no instance `{}` has a param `{}`",
                        o.name.rsplit_once('.').map_or("", |p| p.0),
                        o.name.rsplit_once('.').map_or("", |p| p.1)
                    ),
                )
                .with_hint("set a component param of a `use` as INSTANCE.PARAM"),
            );
        }
    }
    *diags = e.diags;
    (e.flat, e.params)
}

pub(crate) fn needs_elaboration(stmts: &[Stmt]) -> bool {
    stmts.iter().any(|s| {
        matches!(
            s.kind,
            StmtKind::Import { .. }
                | StmtKind::Component { .. }
                | StmtKind::Use { .. }
                | StmtKind::For { .. }
        ) || decl_name(s).is_some_and(|n| n.index.is_some())
    })
}

fn decl_name(stmt: &Stmt) -> Option<&DeclName> {
    match &stmt.kind {
        StmtKind::Input { name, .. }
        | StmtKind::Node { name }
        | StmtKind::Force { name, .. }
        | StmtKind::Mass { name, .. }
        | StmtKind::Point { name, .. }
        | StmtKind::Element { name, .. }
        | StmtKind::Output { name, .. }
        | StmtKind::Use { name, .. } => Some(name),
        _ => None,
    }
}

/// The name a core statement declares, as written.
fn stmt_name(stmt: &Stmt) -> Option<&Ident> {
    match &stmt.kind {
        StmtKind::Param { name, .. } | StmtKind::Let { name, .. } => Some(name),
        _ => decl_name(stmt).map(|n| &n.ident),
    }
}

struct ComponentDef<'a> {
    name: &'a Ident,
    params: &'a [ast::ComponentParam],
    ports: &'a [Ident],
    body: &'a [Stmt],
}

struct Elaborator<'a> {
    /// An import could not be read or parsed: a component not found may be in it, so
    /// its `use` is dropped without a second error.
    imports_failed: bool,
    /// Component index by name.
    components: HashMap<&'a str, u32>,
    defs: Vec<ComponentDef<'a>>,
    flat: Flat<'a>,
    /// Overrides `instance.param=EXPR`, removed as they are used.
    sets: HashMap<String, &'a Override>,
    params: Params<'a>,
    diags: Vec<Diagnostic>,
    produced: usize,
    /// The statement limit was reached (reported once, at the `use` or `for` that did it).
    overflowed: bool,
    /// How many `for`s and `use`s are being expanded around the current statement.
    nesting: usize,
    /// A count ([`Elaborator::count`]) stopped at its limit: its number is a lower bound.
    count_cut: bool,
    /// The `for` statements whose variable is checked (by address).
    checked_loops: HashSet<usize>,
    /// The file's top-level statements.
    top: &'a [Stmt],
    /// The names they declare, made when a loop variable is first checked.
    top_names: Option<HashMap<&'a str, Span>>,
}

fn collect_locals<'a>(stmts: &'a [Stmt], out: &mut HashSet<&'a str>) {
    for s in stmts {
        if let Some(n) = decl_name(s) {
            out.insert(&n.text);
        }
        match &s.kind {
            StmtKind::Let { name, .. } => {
                out.insert(&name.text);
            }
            StmtKind::For { body, .. } => collect_locals(body, out),
            _ => {}
        }
    }
}

/// The names a component body declares, with their spans (in loops too).
fn collect_decls<'a>(stmts: &'a [Stmt], out: &mut Vec<&'a Ident>) {
    for s in stmts {
        match &s.kind {
            StmtKind::Let { name, .. } => out.push(name),
            StmtKind::For { body, .. } => collect_decls(body, out),
            _ => {
                if let Some(n) = decl_name(s) {
                    out.push(&n.ident);
                }
            }
        }
    }
}

impl<'a> Elaborator<'a> {
    /// Records that instance `name` (in `env`) is not expanded: its names are dropped.
    fn drop_instance(&mut self, name: &'a DeclName, env: EnvId) {
        let index = name.index.as_deref();
        let mut scratch = Vec::new();
        let index = match index {
            Some(e) => match self.flat.index(e, env, &mut self.params, &mut scratch) {
                Some(i) => Some(i),
                None => return,
            },
            None => None,
        };
        let mut text = String::from(self.prefix_in(env));
        text.push_str(&name.ident.text);
        if let Some(i) = index {
            push_index(&mut text, i);
        }
        text.push('.');
        self.flat.dropped.insert(text);
    }

    /// Records that the statements of a loop `body` are not expanded.
    fn drop_body(&mut self, body: &'a [Stmt], env: EnvId) {
        let mut decls = Vec::new();
        collect_decls(body, &mut decls);
        for s in body {
            if let StmtKind::Use { name, .. } = &s.kind {
                let mut text = String::from(self.prefix_in(env));
                text.push_str(&name.ident.text);
                text.push('.');
                self.flat.dropped.insert(text);
            }
        }
        let prefix = self.prefix_in(env).to_string();
        for d in decls {
            self.flat.dropped.insert(format!("{prefix}{}", d.text));
        }
    }

    /// The prefix names declared in `env` get.
    fn prefix_in(&self, env: EnvId) -> &str {
        match self.flat.frames[instance_frame(&self.flat.frames, env) as usize].kind {
            FrameKind::Instance { instance, .. } => &self.flat.instances[instance as usize].prefix,
            _ => "",
        }
    }

    /// A loop variable must not hide a constant or a name of the model or component.
    fn check_loop_var(&mut self, var: &'a Ident, env: EnvId) {
        let name = var.text.as_str();
        if matches!(name, "pi" | "ground") {
            self.error(
                var.span,
                format!("the loop variable `{name}` shadows the built-in `{name}`"),
            )
            .hints
            .push("choose another name, e.g. `i`".into());
            return;
        }
        let mut found: Option<(Span, &'static str)>;
        if let FrameKind::Instance { instance, .. } =
            self.flat.frames[instance_frame(&self.flat.frames, env) as usize].kind
        {
            let component = self.flat.instances[instance as usize].component;
            let def = &self.defs[component as usize];
            let mut decls = Vec::new();
            collect_decls(def.body, &mut decls);
            found = decls
                .iter()
                .find(|d| d.text == name)
                .map(|d| (d.span, "a name of the component"))
                .or_else(|| {
                    def.ports
                        .iter()
                        .find(|p| p.text == name)
                        .map(|p| (p.span, "a port"))
                })
                .or_else(|| {
                    def.params
                        .iter()
                        .find(|p| p.name.text == name)
                        .map(|p| (p.name.span, "a param"))
                });
        } else {
            if self.top_names.is_none() {
                let mut decls = Vec::new();
                collect_decls(self.top, &mut decls);
                let mut names = HashMap::default();
                for d in decls {
                    names.entry(d.text.as_str()).or_insert(d.span);
                }
                self.top_names = Some(names);
            }
            found = self
                .top_names
                .as_ref()
                .and_then(|names| names.get(name))
                .map(|&span| (span, "a name of the model"));
            if found.is_none() {
                found = self.params.params.get(name).map(|p| (p.span, "a param"));
            }
        }
        if let Some((span, what)) = found {
            let d = self.error(
                var.span,
                format!("the loop variable `{name}` shadows {what}"),
            );
            d.labels.push(qcar_syntax::Label {
                span,
                message: format!("`{name}` declared here"),
            });
            d.hints
                .push("choose another name for the loop variable".into());
        }
    }

    fn error(&mut self, span: Span, message: impl Into<String>) -> &mut Diagnostic {
        self.diags.push(Diagnostic::error(span, message));
        self.diags.last_mut().unwrap()
    }

    fn define_component(&mut self, stmt: &'a Stmt) {
        let StmtKind::Component {
            name,
            params,
            ports,
            body,
        } = &stmt.kind
        else {
            return;
        };
        if let Some(&first) = self.components.get(name.text.as_str()) {
            let first = self.defs[first as usize].name.span;
            self.error(
                name.span,
                format!("component `{}` is defined twice", name.text),
            )
            .labels
            .push(qcar_syntax::Label {
                span: first,
                message: "first defined here".into(),
            });
            return;
        }
        let mut locals = HashSet::default();
        collect_locals(body, &mut locals);
        // A name of the body that is also a port or a param would hide it.
        let mut decls = Vec::new();
        collect_decls(body, &mut decls);
        for ident in decls {
            let clash = ports
                .iter()
                .map(|p| (p, "a port"))
                .chain(params.iter().map(|p| (&p.name, "a param")))
                .find(|(p, _)| p.text == ident.text);
            if let Some((first, what)) = clash {
                self.error(ident.span, format!("`{}` is declared twice", ident.text))
                    .labels
                    .push(qcar_syntax::Label {
                        span: first.span,
                        message: format!("first declared here as {what} of `{}`", name.text),
                    });
                self.diags
                    .last_mut()
                    .expect("just reported")
                    .hints
                    .push("a component's ports, params and the names its body declares need names of their own".into());
            }
        }
        self.components.insert(&name.text, self.defs.len() as u32);
        self.defs.push(ComponentDef {
            name,
            params,
            ports,
            body,
        });
        self.flat.locals.push(locals);
    }

    fn push_frame(&mut self, parent: EnvId, kind: FrameKind<'a>) -> EnvId {
        self.flat.frames.push(Frame { parent, kind });
        (self.flat.frames.len() - 1) as EnvId
    }

    /// Appends the concrete name a declaration gets in `env` to the names, and returns
    /// its range (`None` if its index failed; the error is reported).
    fn declare(
        &mut self,
        ident: &Ident,
        index: Option<&'a Expr>,
        env: EnvId,
    ) -> Option<(u32, u32)> {
        let index = match index {
            Some(index) => Some(
                self.flat
                    .index(index, env, &mut self.params, &mut self.diags)?,
            ),
            None => None,
        };
        let flat = &mut self.flat;
        let start = flat.names.len();
        // Every name a component declares is its own: it gets the instance's prefix.
        if let FrameKind::Instance { instance, .. } =
            flat.frames[instance_frame(&flat.frames, env) as usize].kind
        {
            flat.names
                .push_str(&flat.instances[instance as usize].prefix);
        }
        flat.names.push_str(&ident.text);
        if let Some(i) = index {
            push_index(&mut flat.names, i);
        }
        Some((start as u32, flat.names.len() as u32))
    }

    fn bind(&mut self, expr: &'a Expr, env: EnvId) -> Binding<'a> {
        self.flat.bindings += 1;
        Binding {
            expr,
            env,
            id: self.flat.bindings - 1,
        }
    }

    fn push(&mut self, stmt: &'a Stmt, env: EnvId, name: (u32, u32)) {
        self.produced += 1;
        self.flat.stmts.push(FlatStmt { stmt, env, name });
    }

    fn expand(&mut self, stmts: &'a [Stmt], env: EnvId, in_component: bool, depth: usize) {
        for stmt in stmts {
            if self.produced > MAX_STATEMENTS {
                return;
            }
            let compound = matches!(stmt.kind, StmtKind::For { .. } | StmtKind::Use { .. });
            // A `for` or `use` of the top level is counted before it is expanded, so that
            // `for i in 1 .. 1e5 { for j in 1 .. 1e5 { ... } }` is refused at once, not
            // after gigabytes.
            if compound && self.nesting == 0 && !self.overflowed && !self.fits(stmt, env, depth) {
                continue;
            }
            if compound {
                self.nesting += 1;
            }
            self.expand_one(stmt, env, in_component, depth);
            if compound {
                self.nesting -= 1;
            }
            // Reported once, at the outermost `for` or `use` whose expansion overflowed.
            if compound && self.nesting == 0 && self.produced > MAX_STATEMENTS && !self.overflowed {
                self.overflowed = true;
                self.error(
                    stmt.span,
                    format!("this expands the model to more than {MAX_STATEMENTS} statements"),
                )
                .hints
                .push("check the loop bounds and the components this uses".into());
            }
        }
    }

    fn expand_one(&mut self, stmt: &'a Stmt, env: EnvId, in_component: bool, depth: usize) {
        let span = stmt.span;
        if in_component
            && matches!(
                stmt.kind,
                StmtKind::Model { .. }
                    | StmtKind::Param { .. }
                    | StmtKind::Input { .. }
                    | StmtKind::Force { .. }
                    | StmtKind::Output { .. }
                    | StmtKind::Sweep { .. }
                    | StmtKind::Case { .. }
                    | StmtKind::Import { .. }
                    | StmtKind::Component { .. }
            )
        {
            self.error(span, "this statement belongs to the model, not inside a component")
                .hints
                .push("a component holds masses, nodes, points, elements, lets, `for` loops and `use`s; give it params and ports instead".into());
            return;
        }
        match &stmt.kind {
            StmtKind::Import { .. } | StmtKind::Component { .. } => {}
            // Model-level statements, evaluated at the top level whatever loop they sit in.
            StmtKind::Model { .. } | StmtKind::Case { .. } => self.push(stmt, ROOT, (0, 0)),
            StmtKind::Param { name, .. } => {
                if let Some(range) = self.declare(name, None, ROOT) {
                    self.push(stmt, ROOT, range);
                }
            }
            StmtKind::Sweep { .. } => self.push(stmt, env, (0, 0)),
            StmtKind::Let { name, .. } => {
                if let Some(range) = self.declare(name, None, env) {
                    self.push(stmt, env, range);
                }
            }
            StmtKind::Input { .. }
            | StmtKind::Node { .. }
            | StmtKind::Force { .. }
            | StmtKind::Mass { .. }
            | StmtKind::Point { .. }
            | StmtKind::Element { .. }
            | StmtKind::Output { .. } => {
                let name = decl_name(stmt).expect("these statements declare a name");
                if let Some(range) = self.declare(&name.ident, name.index.as_deref(), env) {
                    self.push(stmt, env, range);
                }
            }
            StmtKind::For {
                var,
                from,
                to,
                body,
            } => {
                if self.checked_loops.insert(std::ptr::from_ref(stmt) as usize) {
                    self.check_loop_var(var, env);
                }
                let a = self
                    .flat
                    .index(from, env, &mut self.params, &mut self.diags);
                let b = self.flat.index(to, env, &mut self.params, &mut self.diags);
                let (Some(a), Some(b)) = (a, b) else {
                    self.drop_body(body, env);
                    return;
                };
                if b >= a && (b - a) as usize > MAX_STATEMENTS {
                    self.error(
                        span,
                        format!(
                            "this loop runs {} times, more than {MAX_STATEMENTS}",
                            b - a + 1
                        ),
                    );
                    return;
                }
                if b >= a {
                    let frames = (b - a + 1) as usize;
                    self.flat.frames.reserve(frames);
                    self.flat
                        .stmts
                        .reserve(frames.saturating_mul(body.len()).min(1 << 24));
                }
                for i in a..=b {
                    let inner = self.push_frame(
                        env,
                        FrameKind::Loop {
                            var: &var.text,
                            value: i,
                        },
                    );
                    self.expand(body, inner, in_component, depth);
                    if self.produced > MAX_STATEMENTS {
                        return;
                    }
                }
            }
            StmtKind::Use {
                component,
                name,
                args,
                ports,
            } => self.instantiate(component, name, args, ports, span, env, depth),
        }
    }

    /// Counts every model name an expression mentions as used (see `instantiate`).
    fn note_names(&mut self, expr: &Expr) {
        match &expr.kind {
            ExprKind::Number { .. } => {}
            ExprKind::Path(path) => {
                if let [segment] = path.segments.as_slice()
                    && let Some((&key, _)) =
                        self.params.params.get_key_value(segment.name.text.as_str())
                {
                    self.params.used.insert(key);
                }
                for segment in &path.segments {
                    if let Some(index) = &segment.index {
                        self.note_names(index);
                    }
                }
            }
            ExprKind::Call { args, .. } => args.iter().for_each(|a| self.note_names(a)),
            ExprKind::Unary { operand, .. } => self.note_names(operand),
            ExprKind::Binary { lhs, rhs, .. } => {
                self.note_names(lhs);
                self.note_names(rhs);
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn instantiate(
        &mut self,
        component: &'a Ident,
        name: &'a DeclName,
        args: &'a [ast::Arg],
        ports: &'a [Expr],
        span: Span,
        env: EnvId,
        depth: usize,
    ) {
        if let Some((body, inner)) =
            self.bind_instance(component, name, args, ports, span, env, depth, false)
        {
            self.expand(body, inner, true, depth + 1);
        }
    }

    /// The instance a `use` makes: its component's body and the environment it expands
    /// in (`None` after an error, reported). `counting` leaves the `--set`s in place.
    #[allow(clippy::too_many_arguments)]
    fn bind_instance(
        &mut self,
        component: &'a Ident,
        name: &'a DeclName,
        args: &'a [ast::Arg],
        ports: &'a [Expr],
        span: Span,
        env: EnvId,
        depth: usize,
        counting: bool,
    ) -> Option<(&'a [Stmt], EnvId)> {
        if depth >= MAX_DEPTH {
            self.error(span, format!("components nest more than {MAX_DEPTH} deep"))
                .hints
                .push("does a component use itself?".into());
            return None;
        }
        let Some(&index) = self.components.get(component.text.as_str()) else {
            self.drop_instance(name, env);
            // The arguments name the params they use; without the component they are not
            // evaluated, and those params must not be reported as never used.
            for arg in args {
                self.note_names(&arg.value);
            }
            for port in ports {
                self.note_names(port);
            }
            if self.imports_failed {
                return None;
            }
            let names: Vec<&str> = self.components.keys().copied().collect();
            let hint = suggest(&component.text, names.iter().copied())
                .map(|s| format!("did you mean `{s}`?"));
            let d = self.error(
                component.span,
                format!("unknown component `{}`", component.text),
            );
            match hint {
                Some(h) => d.hints.push(h),
                None => d.hints.push(
                    "define it with `component NAME (...) (...) { ... }`, or `import` a library"
                        .into(),
                ),
            }
            return None;
        };
        let def = &self.defs[index as usize];
        let (def_name, def_params, def_ports, body) = (def.name, def.params, def.ports, def.body);
        let range = self.declare(&name.ident, name.index.as_deref(), env)?;
        let instance_name = self.flat.names[range.0 as usize..range.1 as usize].to_string();
        // The instance's own name is not a statement: take it back off the names.
        self.flat.names.truncate(range.0 as usize);
        if ports.len() != def_ports.len() {
            let list: Vec<&str> = def_ports.iter().map(|p| p.text.as_str()).collect();
            self.error(
                span,
                format!(
                    "component `{}` has {} ports ({}), this `use` binds {}",
                    def_name.text,
                    def_ports.len(),
                    name_list(&list),
                    ports.len()
                ),
            )
            .labels
            .push(qcar_syntax::Label {
                span: def_name.span,
                message: "defined here".into(),
            });
            self.flat.dropped.insert(format!("{instance_name}."));
            return None;
        }
        for arg in args {
            if !def_params.iter().any(|p| p.name.text == arg.name.text) {
                let names: Vec<&str> = def_params.iter().map(|p| p.name.text.as_str()).collect();
                let hint = suggest(&arg.name.text, names.iter().copied())
                    .map(|s| format!("did you mean `{s}`?"));
                let d = self.error(
                    arg.name.span,
                    format!(
                        "component `{}` has no param `{}`",
                        def_name.text, arg.name.text
                    ),
                );
                d.hints
                    .push(hint.unwrap_or_else(|| format!("its params: {}", name_list(&names))));
            }
        }
        let instance = self.flat.instances.len() as u32;
        let mut port_bindings = Vec::with_capacity(ports.len());
        for (port, bound) in def_ports.iter().zip(ports) {
            let binding = self.bind(bound, env);
            port_bindings.push((port.text.as_str(), binding));
        }
        self.flat.instances.push(Instance {
            prefix: format!("{instance_name}."),
            component: index,
            params: Vec::with_capacity(def_params.len()),
            ports: port_bindings,
        });
        for p in def_params {
            let key = format!("{instance_name}.{}", p.name.text);
            let set = if counting {
                self.sets.get(&key).copied()
            } else {
                self.sets.remove(&key)
            };
            let binding = if let Some(set) = set {
                self.bind(&set.value, ROOT)
            } else if let Some(arg) = args.iter().find(|a| a.name.text == p.name.text) {
                self.bind(&arg.value, env)
            } else if let Some(default) = &p.default {
                // A default sees the ports and the params before it.
                let visible = self.flat.instances[instance as usize].params.len() as u32;
                let inner = self.push_frame(env, FrameKind::Instance { instance, visible });
                self.bind(default, inner)
            } else {
                self.error(
                    span,
                    format!(
                        "`use {}` needs a value for `{}`",
                        def_name.text, p.name.text
                    ),
                )
                .hints
                .push(format!("add `{} = ...` to its parameter list", p.name.text));
                continue;
            };
            self.flat.instances[instance as usize]
                .params
                .push((&p.name.text, binding));
        }
        let visible = self.flat.instances[instance as usize].params.len() as u32;
        let inner = self.push_frame(env, FrameKind::Instance { instance, visible });
        Some((body, inner))
    }

    /// Whether the top-level `for` or `use` `stmt` fits in the statements left; if not,
    /// it is reported (with its count and the limit) and its names are dropped.
    fn fits(&mut self, stmt: &'a Stmt, env: EnvId, depth: usize) -> bool {
        let limit = (MAX_STATEMENTS - self.produced.min(MAX_STATEMENTS)) as u64;
        let diags = std::mem::take(&mut self.diags);
        self.count_cut = false;
        let n = self.count(std::slice::from_ref(stmt), env, depth, limit);
        self.diags = diags;
        if n <= limit {
            return true;
        }
        self.overflowed = true;
        // The count saturates at u64::MAX (3^64 nested iterations would wrap): say "more
        // than" rather than print the saturated number as if it were the count.
        let n = if n == u64::MAX {
            format!("more than {}", thousands(n))
        } else if self.count_cut {
            format!("at least {}", thousands(n))
        } else {
            thousands(n)
        };
        let mut span = stmt.span;
        let what = match &stmt.kind {
            StmtKind::For { to, body, .. } => {
                self.drop_body(body, env);
                // `for i in 1 .. n`, not the whole body.
                span.end = to.span.end;
                "loop"
            }
            StmtKind::Use { name, .. } => {
                self.drop_instance(name, env);
                "`use`"
            }
            _ => "statement",
        };
        self.error(
            span,
            format!(
                "this {what} expands to {n} statements; a model may have at most {}",
                thousands(MAX_STATEMENTS as u64)
            ),
        )
        .hints
        .push("make the loop bounds (or the sizes the components are given) smaller; a loop iteration with nothing in it and each `use` count as one".into());
        false
    }

    /// How many statements `stmts` expand to in `env`, counting a loop iteration that
    /// produces nothing and each `use` as one (each costs memory too). It stops soon after
    /// `limit` (setting `count_cut`). Nothing is expanded and no error is kept: bounds
    /// that fail count one, their error comes with the expansion.
    fn count(&mut self, stmts: &'a [Stmt], env: EnvId, depth: usize, limit: u64) -> u64 {
        let mut total: u64 = 0;
        for stmt in stmts {
            if total > limit {
                self.count_cut = true;
                break;
            }
            let left = limit - total;
            total = total.saturating_add(match &stmt.kind {
                StmtKind::Import { .. } | StmtKind::Component { .. } => 0,
                StmtKind::For {
                    var,
                    from,
                    to,
                    body,
                } => {
                    let a = self
                        .flat
                        .index(from, env, &mut self.params, &mut self.diags);
                    let b = self.flat.index(to, env, &mut self.params, &mut self.diags);
                    match (a, b) {
                        (Some(a), Some(b)) if b >= a => {
                            let trips = (b - a) as u64 + 1;
                            if !body
                                .iter()
                                .any(|s| is_compound(s) && mentions(s, &var.text))
                            {
                                // Every iteration expands alike: count one.
                                let inner = self.loop_frame(env, var, a);
                                let one = self.count(body, inner, depth, left).max(1);
                                self.flat.frames.truncate(inner as usize);
                                trips.saturating_mul(one)
                            } else {
                                let mut sum: u64 = 0;
                                for i in a..=b {
                                    if sum > left {
                                        self.count_cut = true;
                                        break;
                                    }
                                    let inner = self.loop_frame(env, var, i);
                                    let one = self.count(body, inner, depth, left - sum).max(1);
                                    self.flat.frames.truncate(inner as usize);
                                    sum = sum.saturating_add(one);
                                }
                                sum
                            }
                        }
                        (Some(_), Some(_)) => 0,
                        _ => 1,
                    }
                }
                StmtKind::Use {
                    component,
                    name,
                    args,
                    ports,
                } => {
                    let (frames, instances, bindings, names) = (
                        self.flat.frames.len(),
                        self.flat.instances.len(),
                        self.flat.bindings,
                        self.flat.names.len(),
                    );
                    let inner = self
                        .bind_instance(component, name, args, ports, stmt.span, env, depth, true);
                    let n = match inner {
                        Some((body, inner)) => self.count(body, inner, depth + 1, left),
                        None => 0,
                    };
                    self.flat.frames.truncate(frames);
                    self.flat.instances.truncate(instances);
                    self.flat.bindings = bindings;
                    self.flat.names.truncate(names);
                    n.saturating_add(1)
                }
                _ => 1,
            });
        }
        total
    }

    fn loop_frame(&mut self, env: EnvId, var: &'a Ident, value: i64) -> EnvId {
        self.push_frame(
            env,
            FrameKind::Loop {
                var: &var.text,
                value,
            },
        )
    }
}

fn is_compound(stmt: &Stmt) -> bool {
    matches!(stmt.kind, StmtKind::For { .. } | StmtKind::Use { .. })
}

/// Whether a `for` or `use` mentions `var` where a count depends on it: in a loop bound or
/// a `use`'s argument, also in the loops and `use`s inside it.
fn mentions(stmt: &Stmt, var: &str) -> bool {
    match &stmt.kind {
        StmtKind::For { from, to, body, .. } => {
            expr_mentions(from, var)
                || expr_mentions(to, var)
                || body.iter().any(|s| mentions(s, var))
        }
        StmtKind::Use { args, name, .. } => {
            args.iter().any(|a| expr_mentions(&a.value, var))
                || name.index.as_deref().is_some_and(|e| expr_mentions(e, var))
        }
        _ => false,
    }
}

fn expr_mentions(expr: &Expr, var: &str) -> bool {
    match &expr.kind {
        ExprKind::Number { .. } => false,
        ExprKind::Path(path) => path.segments.iter().any(|seg| {
            seg.name.text == var || seg.index.as_ref().is_some_and(|i| expr_mentions(i, var))
        }),
        ExprKind::Call { args, .. } => args.iter().any(|a| expr_mentions(a, var)),
        ExprKind::Unary { operand, .. } => expr_mentions(operand, var),
        ExprKind::Binary { lhs, rhs, .. } => expr_mentions(lhs, var) || expr_mentions(rhs, var),
    }
}

/// `4000000` as `4,000,000` (for messages: the model's and the command line's).
pub fn thousands(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// Appends `[i]` (without `fmt`'s machinery: names are made by the hundred thousand).
pub(crate) fn push_index(out: &mut String, i: i64) {
    let mut digits = [0u8; 20];
    let mut k = digits.len();
    let mut v = i.unsigned_abs();
    loop {
        k -= 1;
        digits[k] = b'0' + (v % 10) as u8;
        v /= 10;
        if v == 0 {
            break;
        }
    }
    out.push('[');
    if i < 0 {
        out.push('-');
    }
    out.push_str(std::str::from_utf8(&digits[k..]).expect("ASCII digits"));
    out.push(']');
}

/// A name made by [`push_index`] split back into its base and its last index
/// (`tire.m[3]` into `tire.m` and 3); `None` for a name without a final index.
pub(crate) fn split_index(name: &str) -> Option<(&str, i64)> {
    let inner = name.strip_suffix(']')?;
    let open = inner.rfind('[')?;
    Some((&name[..open], inner[open + 1..].parse().ok()?))
}

/// The innermost instance frame around `env`, or the root.
fn instance_frame(frames: &[Frame<'_>], env: EnvId) -> EnvId {
    let mut env = env;
    loop {
        match frames[env as usize].kind {
            FrameKind::Loop { .. } => env = frames[env as usize].parent,
            _ => return env,
        }
    }
}
