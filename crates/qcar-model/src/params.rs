//! Params: every top-level `param` evaluated once, before elaboration, under the selected
//! case and the caller's overrides; the cases checked, selected or not.
//!
//! A param's value may use other params and the top-level lets (evaluated here on the way
//! and handed to lowering, so each is evaluated once). Loop bounds, indices, component
//! arguments and every later expression read these values; a param referred to by any of
//! them counts as used.
//!
//! Overrides come from the caller (the CLI's `--set`, a study's grid point): their
//! expressions carry spans in the caller's file id (the CLI uses
//! [`qcar_syntax::FileId::COMMAND_LINE`]), and every error about one is reported at that
//! span, in words that name no flag: the caller words its own surface.
//!
//! Architecture invariant: this module knows only the file's top-level params, lets and
//! cases; it never looks at coordinates, elements or loops, and never mentions a flag.

use crate::compile::CompileOptions;
use crate::elaborate::{EnvId, ROOT};
use crate::eval::{self, Quantity, Scope, Value, short};
use crate::model::ValueSource;
use crate::units::Dim;
use qcar_syntax::ast::{self, Stmt, StmtKind};
use qcar_syntax::{Diagnostic, Diagnostics, Span, name_list, suggest};
use rustc_hash::{FxHashMap as HashMap, FxHashSet as HashSet};

/// A param as this compilation takes it.
pub(crate) struct Param<'a> {
    pub span: Span,
    default: &'a ast::Expr,
    chosen: &'a ast::Expr,
    pub source: ValueSource,
    /// `None` until evaluated; `Some(None)`: it failed (reported).
    pub value: Option<Option<Quantity>>,
}

/// The params of a file, evaluated.
pub(crate) struct Params<'a> {
    /// Declaration order.
    pub order: Vec<&'a str>,
    pub params: HashMap<&'a str, Param<'a>>,
    /// Top-level lets, by name, and the values of those a param needed.
    lets: HashMap<&'a str, (&'a ast::Expr, Span)>,
    pub let_values: HashMap<&'a str, Option<Value>>,
    /// Params something refers to.
    pub used: HashSet<&'a str>,
    /// Names being evaluated, for cycles.
    active: Vec<(&'a str, Span)>,
    stmts: &'a [Stmt],
}

impl<'a> Params<'a> {
    /// The value of param `name`, if it is one and it evaluated.
    pub fn value(&self, name: &str) -> Option<Option<Quantity>> {
        self.params.get(name).map(|p| p.value.flatten())
    }
}

/// Evaluates the params of `stmts` (a file's top level) under `options`.
pub(crate) fn evaluate<'a>(
    stmts: &'a [Stmt],
    options: &'a CompileOptions,
    diags: &mut Diagnostics,
) -> Params<'a> {
    let mut p = Params {
        order: Vec::new(),
        params: HashMap::default(),
        lets: HashMap::default(),
        let_values: HashMap::default(),
        used: HashSet::default(),
        active: Vec::new(),
        stmts,
    };
    for stmt in stmts {
        match &stmt.kind {
            StmtKind::Param { name, value } => {
                // A second declaration is reported by lowering ("declared twice").
                if p.params.contains_key(name.text.as_str()) {
                    continue;
                }
                p.order.push(&name.text);
                p.params.insert(
                    &name.text,
                    Param {
                        span: name.span,
                        default: value,
                        chosen: value,
                        source: ValueSource::Default,
                        value: None,
                    },
                );
            }
            StmtKind::Let { name, value } => {
                p.lets.entry(&name.text).or_insert((value, name.span));
            }
            _ => {}
        }
    }
    let mut cx = Cx { p, diags };
    cx.cases(options);
    cx.overrides(options);
    for i in 0..cx.p.order.len() {
        let name = cx.p.order[i];
        cx.param(name, Span::default());
    }
    cx.unselected_cases(options);
    cx.p
}

struct Cx<'a, 'd> {
    p: Params<'a>,
    diags: &'d mut Diagnostics,
}

impl<'a> Cx<'a, '_> {
    fn cases(&mut self, options: &'a CompileOptions) {
        let mut cases: HashMap<&str, Span> = HashMap::default();
        let mut selected = None;
        for stmt in self.p.stmts {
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
                if !self.p.params.contains_key(arg.name.text.as_str()) {
                    let d = self.not_a_param(&arg.name.text, arg.name.span, "a case");
                    self.diags.push(d);
                }
            }
            if options.case.as_deref() == Some(name.text.as_str()) {
                selected = Some(overrides);
            }
        }
        let Some(case) = &options.case else {
            return;
        };
        match selected {
            Some(overrides) => {
                for arg in overrides {
                    if let Some(param) = self.p.params.get_mut(arg.name.text.as_str()) {
                        param.chosen = &arg.value;
                        param.source = ValueSource::Case;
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
                    None => d.with_hint(format!("the model's cases: {}", name_list(&names))),
                };
                self.diags.push(d);
            }
        }
    }

    fn overrides(&mut self, options: &'a CompileOptions) {
        for o in &options.set {
            // `instance.param` belongs to a component: elaboration takes it.
            if o.name.contains('.') {
                continue;
            }
            match self.p.params.get_mut(o.name.as_str()) {
                Some(param) => {
                    param.chosen = &o.value;
                    param.source = ValueSource::CommandLine;
                }
                None => {
                    let d = self.not_a_param(&o.name, o.value.span, "an override");
                    self.diags.push(d);
                }
            }
        }
    }

    /// Why `name`, which `by` sets, cannot be set.
    fn not_a_param(&self, name: &str, span: Span, by: &str) -> Diagnostic {
        let declared = self.p.stmts.iter().find_map(|s| {
            let (n, what) = match &s.kind {
                StmtKind::Let { name, .. } => (name, "a let"),
                StmtKind::Input { name, .. } | StmtKind::Node { name } => {
                    (&name.ident, "a coordinate")
                }
                StmtKind::Mass { name, at: None, .. } => (&name.ident, "a coordinate"),
                StmtKind::Mass { name, .. } | StmtKind::Element { name, .. } => {
                    (&name.ident, "an element")
                }
                StmtKind::Point { name, .. } => (&name.ident, "a point"),
                StmtKind::Force { name, .. } => (&name.ident, "a force input"),
                StmtKind::Output { name, .. } => (&name.ident, "an output"),
                _ => return None,
            };
            (n.text == name).then_some((n.span, what))
        });
        let mut d = match declared {
            Some((_, what)) => Diagnostic::error(
                span,
                format!("{by} can only set params; `{name}` is {what}"),
            ),
            None => Diagnostic::error(
                span,
                format!("{by} sets `{name}`, which is not a param of the model"),
            ),
        };
        match declared {
            Some((decl, "a let")) => {
                d = d
                    .with_label(decl, "declared here as a let")
                    .with_hint("a let is derived from params: set the params it depends on");
            }
            _ => {
                if let Some(s) = suggest(name, self.p.order.iter().copied()) {
                    d = d.with_hint(format!("did you mean `{s}`?"));
                } else if !self.p.order.is_empty() {
                    d = d.with_hint(format!("the model's params: {}", name_list(&self.p.order)));
                }
            }
        }
        d
    }

    /// Param `name`'s value, evaluated once.
    fn param(&mut self, name: &'a str, use_span: Span) -> Option<Quantity> {
        let param = &self.p.params[name];
        if let Some(v) = param.value {
            return v;
        }
        let (default_expr, chosen_expr, source, decl) =
            (param.default, param.chosen, param.source, param.span);
        if self.cycle(name, use_span) {
            return None;
        }
        self.p.active.push((name, use_span));
        let default = eval::eval_scalar(self, default_expr, ROOT, "a param's value");
        let value = match (default, source) {
            (None, _) => None,
            (Some(d), ValueSource::Default) => Some(d),
            (Some(default), _) => {
                let chosen = eval::eval_scalar(self, chosen_expr, ROOT, "a param's value");
                let case = (source == ValueSource::Case)
                    .then(|| options_case(self.p.stmts, chosen_expr))
                    .flatten();
                chosen.and_then(|c| {
                    self.fit_override(
                        name,
                        decl,
                        default,
                        c,
                        chosen_expr,
                        case.or(Some("")).filter(|_| source == ValueSource::Case),
                    )
                })
            }
        };
        self.p.active.pop();
        let param = self.p.params.get_mut(name).expect("a param");
        // A cycle found below may already have poisoned this param.
        if param.value.is_none() {
            param.value = Some(value);
        }
        param.value.flatten()
    }

    /// Whether evaluating `name` now closes a cycle (reported, and its members poisoned).
    fn cycle(&mut self, name: &'a str, use_span: Span) -> bool {
        let Some(pos) = self.p.active.iter().position(|(n, _)| *n == name) else {
            return false;
        };
        let chain: Vec<&'a str> = self.p.active[pos..].iter().map(|(n, _)| *n).collect();
        let mut d = Diagnostic::error(
            use_span,
            format!(
                "`{name}` depends on itself: {} -> {name}",
                chain.join(" -> ")
            ),
        );
        for (n, s) in &self.p.active[pos + 1..] {
            d = d.with_label(*s, format!("`{n}` is used here"));
        }
        d = d.with_label(use_span, format!("and `{name}` here, closing the cycle"));
        self.diags.push(
            d.with_hint("params and lets must not refer to themselves, directly or through others"),
        );
        for n in chain {
            if let Some(p) = self.p.params.get_mut(n) {
                p.value = Some(None);
            } else {
                self.p.let_values.insert(n, None);
            }
        }
        true
    }

    /// A case's or an override's value for param `name` (declared at `decl` with
    /// `default`): it must have the default's dimension. From the caller (an override),
    /// a bare number for a dimensioned param is refused, except 0; from a case, a bare
    /// number is the SI value in the param's dimension (as documented).
    fn fit_override(
        &mut self,
        name: &str,
        decl: Span,
        default: Quantity,
        chosen: Quantity,
        expr: &ast::Expr,
        case: Option<&str>,
    ) -> Option<Quantity> {
        let source = if case.is_some() {
            ValueSource::Case
        } else {
            ValueSource::CommandLine
        };
        let target = default.dim.exps();
        match chosen.dim {
            Dim::Free if target.is_none() => Some(Quantity {
                dim: default.dim,
                ..chosen
            }),
            Dim::Free if source == ValueSource::Case || chosen.value == 0.0 => Some(Quantity {
                dim: default.dim,
                angle: default.angle,
                ..chosen
            }),
            Dim::Free => {
                let v = short(chosen.value);
                let (what, hint) = match target.quantity_name() {
                    Some(n) => (
                        format!("{} ({})", n.name, n.unit),
                        n.examples
                            .iter()
                            .map(|u| format!("{v} {u}"))
                            .collect::<Vec<_>>()
                            .join(" or "),
                    ),
                    None => (format!("in {target}"), format!("{v} {target}")),
                };
                let d = Diagnostic::error(
                    expr.span,
                    format!("`{name}` is {what}: a bare number has no unit"),
                )
                .with_hint(format!("write {hint}"));
                self.diags.push(d);
                None
            }
            Dim::Known(c) if c == target => Some(chosen),
            Dim::Known(c) => {
                let is = match (default.dim, target.quantity_name()) {
                    (Dim::Free, _) => "a bare number".to_string(),
                    (_, _) if target.is_none() => "dimensionless".to_string(),
                    (_, Some(n)) => format!("in {target} ({})", n.name),
                    (_, None) => format!("in {target}"),
                };
                let message = if source == ValueSource::Case {
                    format!(
                        "`{name}` is in {target}, but case `{}` sets it in {c}",
                        case.unwrap_or_default()
                    )
                } else {
                    format!("`{name}` is {is}, but this value is in {c}")
                };
                let mut d = Diagnostic::error(expr.span, message);
                if expr.span.file == decl.file {
                    d = d.with_label(decl, format!("`{name}` declared here"));
                }
                d = if default.dim == Dim::Free || target.is_none() {
                    d.with_hint(format!(
                        "`{name}` is a pure number: give the value without a unit, or give the param's default a unit"
                    ))
                } else {
                    d.with_hint(format!("give the value in {target}"))
                };
                self.diags.push(d);
                None
            }
        }
    }

    /// The values of every case not selected, so their mistakes show without selecting
    /// them: each must evaluate and fit its param.
    fn unselected_cases(&mut self, options: &CompileOptions) {
        for stmt in self.p.stmts {
            let StmtKind::Case { name, overrides } = &stmt.kind else {
                continue;
            };
            if options.case.as_deref() == Some(name.text.as_str()) {
                continue;
            }
            for arg in overrides {
                let Some(param) = self.p.params.get(arg.name.text.as_str()) else {
                    continue;
                };
                let decl = param.span;
                let default = param.value.flatten();
                let value = eval::eval_scalar(self, &arg.value, ROOT, "a case value");
                if let (Some(default), Some(value)) = (default, value) {
                    let _ = self.fit_override(
                        &arg.name.text,
                        decl,
                        default,
                        value,
                        &arg.value,
                        Some(&name.text),
                    );
                }
            }
        }
    }

    fn let_value(&mut self, name: &'a str, use_span: Span) -> Option<Value> {
        if let Some(v) = self.p.let_values.get(name) {
            return v.clone();
        }
        if self.cycle(name, use_span) {
            return None;
        }
        let (expr, _) = self.p.lets[name];
        self.p.active.push((name, use_span));
        let value = eval::eval(self, expr, ROOT);
        self.p.active.pop();
        if let Some(None) = self.p.let_values.get(name) {
            return None;
        }
        self.p.let_values.insert(name, value.clone());
        value
    }
}

impl<'a> Scope<'a> for Cx<'a, '_> {
    fn report(&mut self, d: Diagnostic) {
        self.diags.push(d);
    }

    fn path(&mut self, path: &ast::Path, span: Span, _env: EnvId) -> Option<Value> {
        let name = path.simple_name().map(|i| i.text.as_str());
        if let Some(name) = name {
            if let Some((&key, _)) = self.p.params.get_key_value(name) {
                self.p.used.insert(key);
                return self.param(key, span).map(Value::Scalar);
            }
            if let Some((&key, _)) = self.p.lets.get_key_value(name) {
                return self.let_value(key, span);
            }
            if name == "pi" {
                return Some(Value::Scalar(Quantity::new(
                    std::f64::consts::PI,
                    Dim::Free,
                )));
            }
        }
        let text = written(path);
        let mut d = Diagnostic::error(
            span,
            format!(
                "`{text}` cannot be used here: a param's value may use numbers, units, params and lets"
            ),
        );
        if let Some(s) = suggest(
            &text,
            self.p.order.iter().chain(self.p.lets.keys()).copied(),
        ) {
            d = d.with_hint(format!("did you mean `{s}`?"));
        }
        self.diags.push(d);
        None
    }

    fn declared(&self, name: &str) -> Option<(Span, &'static str)> {
        if let Some(p) = self.p.params.get(name) {
            return Some((p.span, "a param"));
        }
        self.p.lets.get(name).map(|(_, span)| (*span, "a let"))
    }

    fn note_used(&mut self, name: &str) {
        if let Some((&key, _)) = self.p.params.get_key_value(name) {
            self.p.used.insert(key);
        }
    }
}

/// A constant expression: numbers, units, functions and `pi`, no names of a model.
pub(crate) fn constant(expr: &ast::Expr, what: &str) -> Result<Quantity, Vec<Diagnostic>> {
    let stmts: &[Stmt] = &[];
    let options = CompileOptions::default();
    let mut diags = Diagnostics::default();
    let p = evaluate(stmts, &options, &mut diags);
    let mut cx = Cx {
        p,
        diags: &mut diags,
    };
    let value = eval::eval_scalar(&mut cx, expr, ROOT, what);
    let diags = diags.into_vec();
    match value {
        Some(q) if !diags.iter().any(Diagnostic::is_error) => Ok(q),
        _ => Err(diags),
    }
}

/// The name of the case whose entry is `value`.
fn options_case<'a>(stmts: &'a [Stmt], value: &ast::Expr) -> Option<&'a str> {
    stmts.iter().find_map(|s| match &s.kind {
        StmtKind::Case { name, overrides }
            if overrides.iter().any(|a| std::ptr::eq(&a.value, value)) =>
        {
            Some(name.text.as_str())
        }
        _ => None,
    })
}

/// A name as written, indices elided: `tire.m[..]`.
pub(crate) fn written(path: &ast::Path) -> String {
    let mut out = String::new();
    for (k, seg) in path.segments.iter().enumerate() {
        if k > 0 {
            out.push('.');
        }
        out.push_str(&seg.name.text);
        if seg.index.is_some() {
            out.push_str("[..]");
        }
    }
    out
}
