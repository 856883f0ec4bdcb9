//! Elaboration: `import`, `component`/`use` and `for` expanded into the flat list of core
//! statements that [`crate::compile`] lowers.
//!
//! Every declared name gets its concrete text: `m[i]` in a loop becomes `m[1]`, `m[2]`,
//! ...; inside an instance `tire` of a component, its own names become `tire.m[1]`.
//! Expressions are not rewritten or copied. Each flat statement points at its statement in
//! the source tree and at an *environment*: a chain of frames holding the loop variables'
//! values and the component instance, whose params and ports are bound to expressions in
//! the environment of its `use`. The compiler resolves names through that chain as it
//! evaluates ([`Flat::lookup`], [`Flat::write_name`]): a loop variable is a number, a
//! param or port is its bound expression, a name the component declares gets the
//! instance prefix, and any other name is the model's top level (so `ground`, `pi` and
//! the model's params stay visible). A 100,000-segment loop so costs one small frame per
//! iteration and one name per declaration, not a copy of its expressions.
//!
//! Loop bounds and indices are whole numbers computed from literals, loop variables,
//! component params and the model's top-level params (under the case and `--set`).
//! Spans are the source's, so a diagnostic in a library points into the library's file.

use crate::compile::{CompileOptions, Override, compile_flat};
use qcar_syntax::ast::{self, DeclName, Expr, ExprKind, Ident, Path, SourceFile, Stmt, StmtKind};
use qcar_syntax::{Diagnostic, FileId, Span, suggest};
use rustc_hash::{FxHashMap as HashMap, FxHashSet as HashSet};

/// Reads imported files for the elaborator (the library does no IO itself).
pub trait SourceLoader {
    /// The text of `path` (as written in an `import` of file `from`), with a file id that
    /// is the same every time the same file is asked for.
    fn load(&mut self, path: &str, from: FileId) -> Result<(FileId, String), String>;
}

/// Components nested deeper than this are refused (a component that uses itself).
const MAX_DEPTH: usize = 64;
/// Statements one elaboration may produce at most (a loop bound gone wrong).
const MAX_STATEMENTS: usize = 20_000_000;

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
    /// The model's top-level params (SI values) for indices.
    top: HashMap<String, f64>,
    /// How many bindings there are (their ids are `0..bindings`).
    pub bindings: u32,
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
            top: HashMap::default(),
            bindings: 0,
        }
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

    /// Writes the model-level name `path` means in `env` into `out` (`tire.m[3]` for
    /// `m[i - 1]` in instance `tire` with `i = 4`). `false` if an index failed (its error
    /// is reported).
    pub fn write_name(
        &self,
        path: &Path,
        env: EnvId,
        out: &mut String,
        diags: &mut Vec<Diagnostic>,
    ) -> bool {
        match self.write_base(path, env, out, diags) {
            Some(Some(i)) => {
                push_index(out, i);
                true
            }
            Some(None) => true,
            None => false,
        }
    }

    /// [`Flat::write_name`] without the last segment's index, which is returned instead
    /// (`tire.m` and `Some(3)`), so that an indexed name is found without formatting it.
    /// `None` if an index failed (its error is reported).
    pub fn write_base(
        &self,
        path: &Path,
        env: EnvId,
        out: &mut String,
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
                match self.index(index, env, diags) {
                    Some(i) if k == last => last_index = Some(i),
                    Some(i) => push_index(out, i),
                    None => ok = false,
                }
            }
        }
        ok.then_some(last_index)
    }

    /// A whole number from an index or a loop bound.
    pub fn index(&self, expr: &Expr, env: EnvId, diags: &mut Vec<Diagnostic>) -> Option<i64> {
        let value = self.number(expr, env, diags)?;
        if value.fract() != 0.0 || !value.is_finite() || value.abs() > 1e12 {
            diags.push(Diagnostic::error(
                expr.span,
                format!("an index or loop bound must be a whole number; this is {value}"),
            ));
            return None;
        }
        Some(value as i64)
    }

    /// The value of an index expression: numbers, loop variables, component params, the
    /// model's params and arithmetic (units are ignored: indices are pure numbers).
    fn number(&self, e: &Expr, env: EnvId, diags: &mut Vec<Diagnostic>) -> Option<f64> {
        use ast::BinaryOp::*;
        Some(match &e.kind {
            ExprKind::Number { value, .. } => *value,
            ExprKind::Path(path) => {
                if let Some(ident) = path.simple_name() {
                    match self.lookup(&ident.text, env) {
                        Some(Local::LoopVar(v)) => return Some(v as f64),
                        Some(Local::Bound(b)) => return self.number(b.expr, b.env, diags),
                        None => {}
                    }
                }
                let mut name = String::new();
                if !self.write_name(path, env, &mut name, diags) {
                    return None;
                }
                match self.top.get(&name) {
                    Some(v) => *v,
                    None => {
                        let names = self.top.keys().map(String::as_str);
                        let hint = suggest(&name, names).map(|s| format!("did you mean `{s}`?"));
                        let mut d = Diagnostic::error(
                            e.span,
                            format!(
                                "`{name}` is not known here: an index or loop bound may use numbers, loop variables, component params and the model's params"
                            ),
                        );
                        if let Some(h) = hint {
                            d.hints.push(h);
                        }
                        diags.push(d);
                        return None;
                    }
                }
            }
            ExprKind::Unary { op, operand } => {
                let v = self.number(operand, env, diags)?;
                if *op == ast::UnaryOp::Neg { -v } else { v }
            }
            ExprKind::Binary { op, lhs, rhs } => {
                let a = self.number(lhs, env, diags)?;
                let b = self.number(rhs, env, diags)?;
                match op {
                    Add => a + b,
                    Sub => a - b,
                    Mul => a * b,
                    Div => a / b,
                    Pow => a.powf(b),
                }
            }
            ExprKind::Call { func, .. } => {
                diags.push(Diagnostic::error(
                    e.span,
                    format!("`{}` is not allowed in an index or loop bound", func.text),
                ));
                return None;
            }
        })
    }
}

/// Reads the files `file` imports, recursively, each once: the libraries, in an order
/// where every file comes after those it imports, and the errors found.
pub(crate) fn load_imports(
    file: &SourceFile,
    loader: Option<&mut dyn SourceLoader>,
) -> (Vec<SourceFile>, Vec<Diagnostic>) {
    let mut libraries = Vec::new();
    let mut diags = Vec::new();
    let mut loader = loader;
    collect_imports(
        file,
        FileId::MAIN,
        &mut loader,
        &mut vec![FileId::MAIN],
        &mut HashSet::default(),
        &mut libraries,
        &mut diags,
    );
    (libraries, diags)
}

/// Expands the file (its imported `libraries` read by [`load_imports`]); returns the flat
/// model and the `--set` overrides that are left for the compiler (those of component
/// params, `instance.param`, are used up here).
pub(crate) fn elaborate<'a>(
    file: &'a SourceFile,
    libraries: &'a [SourceFile],
    options: &'a CompileOptions,
    diags: Vec<Diagnostic>,
) -> Result<(Flat<'a>, Vec<Override>), Vec<Diagnostic>> {
    let mut e = Elaborator {
        components: HashMap::default(),
        defs: Vec::new(),
        flat: Flat::new(),
        sets: HashMap::default(),
        diags,
        produced: 0,
    };
    for stmt in &file.stmts {
        e.define_component(stmt);
    }
    for lib in libraries {
        for stmt in &lib.stmts {
            e.define_component(stmt);
        }
    }
    // `--set instance.param=...` belongs to a component; the rest to the compiler.
    let mut rest = Vec::new();
    for o in &options.set {
        if o.name.contains('.') {
            e.sets.insert(o.name.clone(), &o.value);
        } else {
            rest.push(o.clone());
        }
    }
    // The model's top-level params, evaluated under the case and overrides, for loop
    // bounds and indices.
    let params_only = SourceFile {
        stmts: file
            .stmts
            .iter()
            .filter(|s| matches!(s.kind, StmtKind::Param { .. } | StmtKind::Case { .. }))
            .cloned()
            .collect(),
    };
    // Only overrides of declared params: the full compile reports the others in context.
    let declared: HashSet<&str> = params_only
        .stmts
        .iter()
        .filter_map(|s| match &s.kind {
            StmtKind::Param { name, .. } => Some(name.text.as_str()),
            _ => None,
        })
        .collect();
    let param_options = CompileOptions {
        case: options.case.clone(),
        set: rest
            .iter()
            .filter(|o| declared.contains(o.name.as_str()))
            .cloned()
            .collect(),
        default_name: None,
    };
    match compile_flat(&Flat::plain(&params_only), &param_options) {
        Ok(model) => {
            for p in &model.params {
                e.flat.top.insert(p.name.clone(), p.value);
            }
        }
        Err(d) => return Err(d),
    }
    e.expand(&file.stmts, ROOT, false, 0);
    let mut unused_sets: Vec<&String> = e.sets.keys().collect();
    unused_sets.sort();
    for name in unused_sets {
        e.diags.push(
            Diagnostic::error_unspanned(format!("--set {name}: no instance has this param"))
                .with_hint("write --set INSTANCE.PARAM=VALUE for a component param of a `use`"),
        );
    }
    if e.diags.iter().any(Diagnostic::is_error) {
        return Err(e.diags);
    }
    Ok((e.flat, rest))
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
        StmtKind::Input { name }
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

#[allow(clippy::too_many_arguments)]
fn collect_imports(
    file: &SourceFile,
    id: FileId,
    loader: &mut Option<&mut dyn SourceLoader>,
    stack: &mut Vec<FileId>,
    seen: &mut HashSet<FileId>,
    out: &mut Vec<SourceFile>,
    diags: &mut Vec<Diagnostic>,
) {
    for stmt in &file.stmts {
        let StmtKind::Import { path } = &stmt.kind else {
            continue;
        };
        let Some(l) = loader.as_deref_mut() else {
            diags.push(
                Diagnostic::error(
                    path.span,
                    "imports need files: this model was compiled from a string",
                )
                .with_hint(
                    "compile it with a loader (the `qcar` command does) or paste the components in",
                ),
            );
            continue;
        };
        let (lib_id, text) = match l.load(&path.node, id) {
            Ok(x) => x,
            Err(message) => {
                diags.push(Diagnostic::error(
                    path.span,
                    format!("cannot import \"{}\": {message}", path.node),
                ));
                continue;
            }
        };
        if stack.contains(&lib_id) {
            diags.push(Diagnostic::error(
                path.span,
                format!(
                    "import cycle: \"{}\" imports itself, directly or through others",
                    path.node
                ),
            ));
            continue;
        }
        if !seen.insert(lib_id) {
            continue; // already imported through another path
        }
        let lib = match qcar_syntax::parse(&text, lib_id).into_result() {
            Ok(lib) => lib,
            Err(d) => {
                diags.extend(d);
                continue;
            }
        };
        for s in &lib.stmts {
            if !matches!(s.kind, StmtKind::Component { .. } | StmtKind::Import { .. }) {
                diags.push(
                    Diagnostic::error(
                        s.span,
                        "a library holds only `component` and `import` statements",
                    )
                    .with_label(path.span, "imported here"),
                );
            }
        }
        stack.push(lib_id);
        collect_imports(&lib, lib_id, loader, stack, seen, out, diags);
        stack.pop();
        out.push(lib);
    }
}

struct ComponentDef<'a> {
    name: &'a Ident,
    params: &'a [ast::ComponentParam],
    ports: &'a [Ident],
    body: &'a [Stmt],
}

struct Elaborator<'a> {
    /// Component index by name.
    components: HashMap<&'a str, u32>,
    defs: Vec<ComponentDef<'a>>,
    flat: Flat<'a>,
    /// `--set instance.param=EXPR`, removed as they are used.
    sets: HashMap<String, &'a Expr>,
    diags: Vec<Diagnostic>,
    produced: usize,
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

impl<'a> Elaborator<'a> {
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
    fn declare(&mut self, ident: &Ident, index: Option<&Expr>, env: EnvId) -> Option<(u32, u32)> {
        let index = match index {
            Some(index) => Some(self.flat.index(index, env, &mut self.diags)?),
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
                self.error(
                    stmt.span,
                    format!("the model expands to more than {MAX_STATEMENTS} statements"),
                );
                return;
            }
            self.expand_one(stmt, env, in_component, depth);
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
                let a = self.flat.index(from, env, &mut self.diags);
                let b = self.flat.index(to, env, &mut self.diags);
                let (Some(a), Some(b)) = (a, b) else {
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
        if depth >= MAX_DEPTH {
            self.error(span, format!("components nest more than {MAX_DEPTH} deep"))
                .hints
                .push("does a component use itself?".into());
            return;
        }
        let Some(&index) = self.components.get(component.text.as_str()) else {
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
            return;
        };
        let def = &self.defs[index as usize];
        let (def_name, def_params, def_ports, body) = (def.name, def.params, def.ports, def.body);
        let Some(range) = self.declare(&name.ident, name.index.as_deref(), env) else {
            return;
        };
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
                    list.join(", "),
                    ports.len()
                ),
            )
            .labels
            .push(qcar_syntax::Label {
                span: def_name.span,
                message: "defined here".into(),
            });
            return;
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
                    .push(hint.unwrap_or_else(|| format!("its params: {}", names.join(", "))));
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
            let binding = if let Some(set) = self.sets.remove(&key) {
                self.bind(set, ROOT)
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
        self.expand(body, inner, true, depth + 1);
    }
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
