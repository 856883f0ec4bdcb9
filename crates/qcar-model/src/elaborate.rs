//! Elaboration: `import`, `component`/`use` and `for` expanded into the flat core
//! language that [`crate::compile`] lowers.
//!
//! Every declared name gets its concrete text: `m[i]` in a loop becomes `m[1]`, `m[2]`,
//! ...; inside an instance `tire` of a component, its own names become `tire.m[1]`. In
//! expressions, loop variables become numbers, a component's params and ports become the
//! expressions bound at its `use`, and its own names get the instance prefix; any other
//! name is the model's top level (so `ground`, `pi` and the model's params stay visible).
//! Loop bounds and indices are whole numbers computed from literals, loop variables,
//! component params and the model's top-level params (under the case and `--set`).
//! Spans are kept, so a diagnostic in a library points into the library's file.

use crate::compile::{CompileOptions, Override, compile_flat};
use qcar_syntax::ast::{
    self, DeclName, Expr, ExprKind, Ident, Path, Segment, SourceFile, Stmt, StmtKind,
};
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

/// Expands the file; returns the flat file and the `--set` overrides that are left for
/// the compiler (those of component params, `instance.param`, are used up here).
pub fn elaborate(
    file: &SourceFile,
    options: &CompileOptions,
    loader: Option<&mut dyn SourceLoader>,
) -> Result<(SourceFile, Vec<Override>), Vec<Diagnostic>> {
    if !needs_elaboration(&file.stmts) {
        return Ok((file.clone(), options.set.clone()));
    }
    let mut e = Elaborator {
        components: HashMap::default(),
        top: HashMap::default(),
        sets: HashMap::default(),
        diags: Vec::new(),
        produced: 0,
    };
    // Imports, recursively, and the components they and this file define.
    let mut libraries = Vec::new();
    let mut loader = loader;
    e.collect_imports(
        file,
        FileId::MAIN,
        &mut loader,
        &mut vec![FileId::MAIN],
        &mut HashSet::default(),
        &mut libraries,
    );
    for stmt in &file.stmts {
        e.define_component(stmt);
    }
    for lib in &libraries {
        for stmt in &lib.stmts {
            e.define_component(stmt);
        }
    }
    // `--set instance.param=...` belongs to a component; the rest to the compiler.
    let mut rest = Vec::new();
    for o in &options.set {
        if o.name.contains('.') {
            e.sets.insert(o.name.clone(), o.value.clone());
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
    let param_sets = rest
        .iter()
        .filter(|o| declared.contains(o.name.as_str()))
        .cloned()
        .collect();
    let param_options = CompileOptions {
        case: options.case.clone(),
        set: param_sets,
        default_name: None,
    };
    match compile_flat(&params_only, &param_options) {
        Ok(model) => {
            for p in &model.params {
                e.top.insert(p.name.clone(), p.value);
            }
        }
        Err(d) => return Err(d),
    }
    let mut out = Vec::new();
    let scope = Scope::top();
    e.expand(&file.stmts, &scope, &mut out, 0);
    let unused_sets: Vec<String> = e.sets.keys().cloned().collect();
    for name in unused_sets {
        e.diags.push(
            Diagnostic::error_unspanned(format!("--set {name}: no instance has this param"))
                .with_hint("write --set INSTANCE.PARAM=VALUE for a component param of a `use`"),
        );
    }
    if e.diags.iter().any(Diagnostic::is_error) {
        return Err(e.diags);
    }
    Ok((SourceFile { stmts: out }, rest))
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

struct ComponentDef {
    name: Ident,
    params: Vec<ast::ComponentParam>,
    ports: Vec<Ident>,
    body: Vec<Stmt>,
    /// Names its body declares (without indices), which get the instance prefix.
    locals: HashSet<String>,
}

struct Elaborator {
    components: HashMap<String, ComponentDef>,
    /// The model's top-level params (SI values).
    top: HashMap<String, f64>,
    /// `--set instance.param=EXPR`, removed as they are used.
    sets: HashMap<String, Expr>,
    diags: Vec<Diagnostic>,
    produced: usize,
}

/// What names mean where an expression is elaborated.
#[derive(Clone)]
struct Scope {
    /// `tire.` inside instance `tire`; empty at the top level.
    prefix: String,
    loop_vars: HashMap<String, i64>,
    params: HashMap<String, Expr>,
    ports: HashMap<String, Expr>,
    locals: HashSet<String>,
    /// Whether this is a component's body (where model-level statements are refused).
    in_component: bool,
}

impl Scope {
    fn top() -> Scope {
        Scope {
            prefix: String::new(),
            loop_vars: HashMap::default(),
            params: HashMap::default(),
            ports: HashMap::default(),
            locals: HashSet::default(),
            in_component: false,
        }
    }
}

fn collect_locals(stmts: &[Stmt], out: &mut HashSet<String>) {
    for s in stmts {
        if let Some(n) = decl_name(s) {
            out.insert(n.text.clone());
        }
        match &s.kind {
            StmtKind::Let { name, .. } => {
                out.insert(name.text.clone());
            }
            StmtKind::For { body, .. } => collect_locals(body, out),
            _ => {}
        }
    }
}

impl Elaborator {
    fn error(&mut self, span: Span, message: impl Into<String>) -> &mut Diagnostic {
        self.diags.push(Diagnostic::error(span, message));
        self.diags.last_mut().unwrap()
    }

    fn collect_imports(
        &mut self,
        file: &SourceFile,
        id: FileId,
        loader: &mut Option<&mut dyn SourceLoader>,
        stack: &mut Vec<FileId>,
        seen: &mut HashSet<FileId>,
        out: &mut Vec<SourceFile>,
    ) {
        for stmt in &file.stmts {
            let StmtKind::Import { path } = &stmt.kind else {
                continue;
            };
            let Some(l) = loader.as_deref_mut() else {
                self.error(
                    path.span,
                    "imports need files: this model was compiled from a string",
                )
                .hints
                .push(
                    "compile it with a loader (the `qcar` command does) or paste the components in"
                        .into(),
                );
                continue;
            };
            let (lib_id, text) = match l.load(&path.node, id) {
                Ok(x) => x,
                Err(message) => {
                    self.error(
                        path.span,
                        format!("cannot import \"{}\": {message}", path.node),
                    );
                    continue;
                }
            };
            if stack.contains(&lib_id) {
                self.error(
                    path.span,
                    format!(
                        "import cycle: \"{}\" imports itself, directly or through others",
                        path.node
                    ),
                );
                continue;
            }
            if !seen.insert(lib_id) {
                continue; // already imported through another path
            }
            let lib = match qcar_syntax::parse(&text, lib_id) {
                Ok(lib) => lib,
                Err(d) => {
                    self.diags.extend(d);
                    continue;
                }
            };
            for s in &lib.stmts {
                if !matches!(s.kind, StmtKind::Component { .. } | StmtKind::Import { .. }) {
                    self.error(
                        s.span,
                        "a library holds only `component` and `import` statements",
                    )
                    .labels
                    .push(qcar_syntax::Label {
                        span: path.span,
                        message: "imported here".into(),
                    });
                }
            }
            stack.push(lib_id);
            self.collect_imports(&lib, lib_id, loader, stack, seen, out);
            stack.pop();
            out.push(lib);
        }
    }

    fn define_component(&mut self, stmt: &Stmt) {
        let StmtKind::Component {
            name,
            params,
            ports,
            body,
        } = &stmt.kind
        else {
            return;
        };
        if let Some(first) = self.components.get(&name.text) {
            let first = first.name.span;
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
        self.components.insert(
            name.text.clone(),
            ComponentDef {
                name: name.clone(),
                params: params.clone(),
                ports: ports.clone(),
                body: body.clone(),
                locals,
            },
        );
    }

    /// A number as an expression.
    fn number(value: f64, span: Span) -> Expr {
        Expr {
            kind: ExprKind::Number { value, unit: None },
            span,
        }
    }

    fn ident(text: String, span: Span) -> Ident {
        Ident { text, span }
    }

    /// Substitutes loop variables, component params and ports, and gives local names
    /// their instance prefix and indices their values.
    fn subst(&mut self, expr: &Expr, scope: &Scope) -> Expr {
        let kind = match &expr.kind {
            ExprKind::Number { .. } => return expr.clone(),
            ExprKind::Path(path) => return self.subst_path(path, expr.span, scope),
            ExprKind::Call { func, args } => ExprKind::Call {
                func: func.clone(),
                args: args.iter().map(|a| self.subst(a, scope)).collect(),
            },
            ExprKind::Unary { op, operand } => ExprKind::Unary {
                op: *op,
                operand: Box::new(self.subst(operand, scope)),
            },
            ExprKind::Binary { op, lhs, rhs } => ExprKind::Binary {
                op: *op,
                lhs: Box::new(self.subst(lhs, scope)),
                rhs: Box::new(self.subst(rhs, scope)),
            },
        };
        Expr {
            kind,
            span: expr.span,
        }
    }

    fn subst_path(&mut self, path: &Path, span: Span, scope: &Scope) -> Expr {
        let first = &path.segments[0];
        if path.segments.len() == 1 && first.index.is_none() {
            let n = first.name.text.as_str();
            if let Some(&v) = scope.loop_vars.get(n) {
                return Self::number(v as f64, span);
            }
            if let Some(e) = scope.params.get(n) {
                return e.clone();
            }
            if let Some(e) = scope.ports.get(n) {
                return e.clone();
            }
        }
        let mut text = String::new();
        if scope.locals.contains(&first.name.text) {
            text.push_str(&scope.prefix);
        }
        for (k, seg) in path.segments.iter().enumerate() {
            if k > 0 {
                text.push('.');
            }
            text.push_str(&seg.name.text);
            if let Some(index) = &seg.index {
                match self.index(index, scope) {
                    Some(i) => text.push_str(&format!("[{i}]")),
                    None => text.push_str("[?]"),
                }
            }
        }
        Expr {
            kind: ExprKind::Path(Path {
                segments: vec![Segment {
                    name: Self::ident(text, span),
                    index: None,
                }],
            }),
            span,
        }
    }

    /// A whole number from an index or a loop bound.
    fn index(&mut self, expr: &Expr, scope: &Scope) -> Option<i64> {
        let e = self.subst(expr, scope);
        let value = self.number_of(&e)?;
        if value.fract() != 0.0 || !value.is_finite() || value.abs() > 1e12 {
            self.error(
                expr.span,
                format!("an index or loop bound must be a whole number; this is {value}"),
            );
            return None;
        }
        Some(value as i64)
    }

    /// The value of an elaborated expression made of numbers, the model's params and
    /// arithmetic (units are ignored: indices are pure numbers).
    fn number_of(&mut self, e: &Expr) -> Option<f64> {
        use ast::BinaryOp::*;
        Some(match &e.kind {
            ExprKind::Number { value, .. } => *value,
            ExprKind::Path(p) => {
                let name = &p.segments[0].name.text;
                match self.top.get(name) {
                    Some(v) => *v,
                    None => {
                        let names: Vec<&str> = self.top.keys().map(String::as_str).collect();
                        let hint = suggest(name, names).map(|s| format!("did you mean `{s}`?"));
                        let d = self.error(
                            e.span,
                            format!("`{name}` is not known here: an index or loop bound may use numbers, loop variables, component params and the model's params"),
                        );
                        if let Some(h) = hint {
                            d.hints.push(h);
                        }
                        return None;
                    }
                }
            }
            ExprKind::Unary { op, operand } => {
                let v = self.number_of(operand)?;
                if *op == ast::UnaryOp::Neg { -v } else { v }
            }
            ExprKind::Binary { op, lhs, rhs } => {
                let (a, b) = (self.number_of(lhs)?, self.number_of(rhs)?);
                match op {
                    Add => a + b,
                    Sub => a - b,
                    Mul => a * b,
                    Div => a / b,
                    Pow => a.powf(b),
                }
            }
            ExprKind::Call { func, .. } => {
                self.error(
                    e.span,
                    format!("`{}` is not allowed in an index or loop bound", func.text),
                );
                return None;
            }
        })
    }

    /// The concrete name a declaration gets in `scope`.
    fn declared(&mut self, name: &DeclName, scope: &Scope) -> DeclName {
        let mut text = format!("{}{}", scope.prefix, name.text);
        if let Some(index) = &name.index {
            match self.index(index, scope) {
                Some(i) => text.push_str(&format!("[{i}]")),
                None => text.push_str("[?]"),
            }
        }
        DeclName {
            ident: Self::ident(text, name.span),
            index: None,
        }
    }

    fn expand(&mut self, stmts: &[Stmt], scope: &Scope, out: &mut Vec<Stmt>, depth: usize) {
        for stmt in stmts {
            if self.produced > MAX_STATEMENTS {
                self.error(
                    stmt.span,
                    format!("the model expands to more than {MAX_STATEMENTS} statements"),
                );
                return;
            }
            self.expand_one(stmt, scope, out, depth);
        }
    }

    fn expand_one(&mut self, stmt: &Stmt, scope: &Scope, out: &mut Vec<Stmt>, depth: usize) {
        let span = stmt.span;
        let mut push = |this: &mut Self, kind: StmtKind| {
            this.produced += 1;
            out.push(Stmt { kind, span });
        };
        if scope.in_component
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
        let kind = match &stmt.kind {
            StmtKind::Import { .. } | StmtKind::Component { .. } => return,
            StmtKind::Model { .. }
            | StmtKind::Sweep { .. }
            | StmtKind::Case { .. }
            | StmtKind::Param { .. } => {
                // Model-level statements whose names are not scoped.
                match &stmt.kind {
                    StmtKind::Sweep {
                        from,
                        to,
                        points,
                        spacing,
                    } => StmtKind::Sweep {
                        from: self.subst(from, scope),
                        to: self.subst(to, scope),
                        points: self.subst(points, scope),
                        spacing: spacing.clone(),
                    },
                    other => other.clone(),
                }
            }
            StmtKind::Let { name, value } => StmtKind::Let {
                name: Self::ident(format!("{}{}", scope.prefix, name.text), name.span),
                value: self.subst(value, scope),
            },
            StmtKind::Input { name } => StmtKind::Input {
                name: self.declared(name, scope),
            },
            StmtKind::Node { name } => StmtKind::Node {
                name: self.declared(name, scope),
            },
            StmtKind::Force { name, at } => StmtKind::Force {
                name: self.declared(name, scope),
                at: self.subst(at, scope),
            },
            StmtKind::Mass { name, value, at } => StmtKind::Mass {
                name: self.declared(name, scope),
                value: self.subst(value, scope),
                at: at.as_ref().map(|a| self.subst(a, scope)),
            },
            StmtKind::Point { name, form } => StmtKind::Point {
                name: self.declared(name, scope),
                form: self.subst(form, scope),
            },
            StmtKind::Element {
                kind,
                name,
                terminals,
                args,
            } => StmtKind::Element {
                kind: kind.clone(),
                name: self.declared(name, scope),
                terminals: terminals.iter().map(|t| self.subst(t, scope)).collect(),
                args: args
                    .iter()
                    .map(|a| ast::Arg {
                        name: a.name.clone(),
                        value: self.subst(&a.value, scope),
                    })
                    .collect(),
            },
            StmtKind::Output { name, value } => StmtKind::Output {
                name: self.declared(name, scope),
                value: self.subst(value, scope),
            },
            StmtKind::For {
                var,
                from,
                to,
                body,
            } => {
                let (Some(a), Some(b)) = (self.index(from, scope), self.index(to, scope)) else {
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
                let mut inner = scope.clone();
                for i in a..=b {
                    inner.loop_vars.insert(var.text.clone(), i);
                    self.expand(body, &inner, out, depth);
                    if self.produced > MAX_STATEMENTS {
                        return;
                    }
                }
                return;
            }
            StmtKind::Use {
                component,
                name,
                args,
                ports,
            } => {
                self.instantiate(component, name, args, ports, span, scope, out, depth);
                return;
            }
        };
        push(self, kind);
    }

    #[allow(clippy::too_many_arguments)]
    fn instantiate(
        &mut self,
        component: &Ident,
        name: &DeclName,
        args: &[ast::Arg],
        ports: &[Expr],
        span: Span,
        scope: &Scope,
        out: &mut Vec<Stmt>,
        depth: usize,
    ) {
        if depth >= MAX_DEPTH {
            self.error(span, format!("components nest more than {MAX_DEPTH} deep"))
                .hints
                .push("does a component use itself?".into());
            return;
        }
        let Some(def) = self.components.get(&component.text) else {
            let names: Vec<&str> = self.components.keys().map(String::as_str).collect();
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
        let def_name = def.name.clone();
        let def_params = def.params.clone();
        let def_ports = def.ports.clone();
        let body = def.body.clone();
        let locals = def.locals.clone();
        let instance = self.declared(name, scope);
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
        let mut inner = Scope {
            prefix: format!("{}.", instance.text),
            loop_vars: HashMap::default(),
            params: HashMap::default(),
            ports: HashMap::default(),
            locals,
            in_component: true,
        };
        for (port, bound) in def_ports.iter().zip(ports) {
            inner
                .ports
                .insert(port.text.clone(), self.subst(bound, scope));
        }
        for p in &def_params {
            let key = format!("{}.{}", instance.text, p.name.text);
            let value = if let Some(set) = self.sets.remove(&key) {
                set
            } else if let Some(arg) = args.iter().find(|a| a.name.text == p.name.text) {
                // Parenthesised by the tree: `n * k` with `n = a + b` stays (a + b) * k.
                self.subst(&arg.value, scope)
            } else if let Some(default) = &p.default {
                self.subst(default, &inner)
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
            inner.params.insert(p.name.text.clone(), value);
        }
        self.expand(&body, &inner, out, depth + 1);
    }
}
