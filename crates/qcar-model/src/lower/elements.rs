//! Lowering of masses and elements: arguments by the kind table ([`crate::model::KINDS`]),
//! terminals to the form `d = p - q`, the coefficient's dimension from the form's.
//!
//! Architecture invariant: every fact about a kind (its keys, its matrix, its
//! coefficient's dimension) comes from the kind table and [`coefficient_exps`]; nothing
//! here lists kinds again.

use super::{Compiler, Decl};
use crate::eval::{self, Form, Quantity};
use crate::form::LinearForm;
use crate::model::{Element, ElementKind, KINDS, coefficient_exps};
use crate::units::{Dim, Exps};
use qcar_syntax::ast;
use qcar_syntax::{Diagnostic, Span, suggest};

impl<'a> Compiler<'a> {
    /// A `mass` statement's element: on its own coordinate, or `at` a form.
    pub(super) fn mass(
        &mut self,
        decl_name: &'a str,
        value: &'a ast::Expr,
        at: Option<&'a ast::Expr>,
        span: Span,
        env: crate::elaborate::EnvId,
    ) -> Option<Element> {
        let element = match at {
            None => {
                let Some(Decl::Coord(i)) = self.symbols.get(decl_name).map(|s| s.decl) else {
                    return None;
                };
                let dim = self.coord_dim(i).exps();
                let mass = self.mass_value(i, value, env);
                mass.map(|q| (q.value, LinearForm::coordinate(self.coord_index[i]), dim))
            }
            Some(at) => {
                let form = eval::eval_form(self, at, env, "the form a mass moves with");
                let mass = eval::eval_scalar(self, value, env, "a mass");
                match (form, mass) {
                    (Some(form), Some(mass)) => {
                        let need =
                            self.coefficient_dim(ElementKind::Mass, form.dim.exps(), span)?;
                        self.check_coefficient(value, mass, need, "a mass", "mass");
                        Some((mass.value, form.form, form.dim.exps()))
                    }
                    _ => None,
                }
            }
        };
        let (coefficient, form, form_dim) = element?;
        {
            if coefficient < 0.0 {
                let d = Diagnostic::error(
                    value.span,
                    format!("mass `{decl_name}` is negative ({coefficient} kg)"),
                )
                .with_hint("a mass must be positive");
                self.diags.push(d);
            } else if coefficient == 0.0 {
                let d = Diagnostic::error(value.span, format!("mass `{decl_name}` is zero"))
                    .with_hint("declare a massless coordinate with `node NAME`");
                self.diags.push(d);
            }
            if form.is_zero() {
                let d = Diagnostic::error(
                    span,
                    format!("mass `{decl_name}` moves with ground: it adds nothing"),
                );
                self.diags.push(d);
                return None;
            }
            Some(Element {
                name: decl_name.to_string(),
                kind: ElementKind::Mass,
                coefficient,
                loss: 0.0,
                form,
                form_dim,
                span,
            })
        }
    }

    /// The dimension `kind`'s coefficient needs on a form of dimension `form_dim`.
    fn coefficient_dim(&mut self, kind: ElementKind, form_dim: Exps, span: Span) -> Option<Exps> {
        let need = coefficient_exps(kind, form_dim);
        if need.is_none() {
            self.diags.push(Diagnostic::error(
                span,
                format!("unit power out of range: a form in {form_dim} has no coefficient"),
            ));
        }
        need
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
        // What the value found would be: its dimension's name, and the coefficients of a
        // translation that have it ("a stiffness (a spring's k)").
        let kind_of = |e: Exps| {
            let name = e.quantity_name()?.name;
            let users: Vec<&str> = KINDS
                .iter()
                .filter(|k| coefficient_exps(k.kind, Exps::LENGTH) == Some(e))
                .map(|k| k.what)
                .collect();
            Some(match users.as_slice() {
                [] => name.to_string(),
                [one] => format!("{name} ({one})"),
                [first @ .., last] => format!("{name} ({} or {last})", first.join(", ")),
            })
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

    pub(super) fn element<'t>(
        &mut self,
        kind: &qcar_syntax::Spanned<ast::ElementKind>,
        name: &'a str,
        terminals: &'t [ast::Expr],
        args: &'t [ast::Arg],
        span: Span,
        env: crate::elaborate::EnvId,
    ) -> Option<(Element, bool)> {
        let model_kind = match kind.node {
            ast::ElementKind::Spring => ElementKind::Spring,
            ast::ElementKind::Damper => ElementKind::Damper,
            ast::ElementKind::Inerter => ElementKind::Inerter,
            ast::ElementKind::Lever => ElementKind::Lever,
        };
        let spec = model_kind.spec();
        let (keyword, keys, required) = (spec.keyword, spec.keys, spec.required);
        let mut ok = true;
        // The arguments, by their key's position in `keys`.
        let mut found: [Option<&'t ast::Expr>; 2] = [None; 2];
        let get = |found: &[Option<&'t ast::Expr>; 2], key: &str| {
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
                let example = keys
                    .iter()
                    .position(|k| k == key)
                    .map_or("", |i| spec.examples[i]);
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
        let p = eval::eval_form(self, &terminals[0], env, "a terminal");
        let q = match terminals.get(1) {
            Some(t) => eval::eval_form(self, t, env, "a terminal"),
            None => Some(Form {
                form: LinearForm::default(),
                dim: Dim::Free,
            }),
        };
        // Evaluate the coefficients even if a terminal failed, to report their errors too.
        if p.is_none() || q.is_none() {
            for key in keys {
                if let Some(expr) = get(&found, key) {
                    eval::eval_scalar(self, expr, env, "a coefficient");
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
            let r = eval::eval_scalar(self, ratio_expr, env, "a lever ratio")?;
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
            let d = if lever {
                Diagnostic::error(span, format!("lever `{name}` moves its mass with ground"))
                    .with_hint("a lever needs a base and a load that move differently")
            } else if p.form.is_zero() && q.form.is_zero() {
                Diagnostic::error(
                    span,
                    format!("{keyword} `{name}` acts on ground only: it adds nothing"),
                )
                .with_hint("connect it to a coordinate: `(x)` or `(x, ground)` ties `x` to ground")
            } else {
                Diagnostic::error(span, format!("{keyword} `{name}` connects a point to itself"))
                    .with_hint("an element needs two different ends; a grounded element is written `(x)` or `(x, ground)`")
            };
            self.diags.push(d);
            return None;
        }
        let form_dim = dim.exps();
        let main_key = spec.coefficient;
        let coef_expr = get(&found, main_key)?;
        let coef = eval::eval_scalar(self, coef_expr, env, "a coefficient")?;
        let need = self.coefficient_dim(model_kind, form_dim, span)?;
        ok &= self.check_coefficient(coef_expr, coef, need, spec.what, main_key);
        let mut loss = 0.0;
        if let Some(loss_expr) = get(&found, "loss") {
            let l = eval::eval_scalar(self, loss_expr, env, "a loss factor")?;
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
}
