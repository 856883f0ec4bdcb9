//! The one evaluator: every expression of a model (params, lets, cases, overrides, loop
//! bounds, indices, component arguments, coefficients, forms, sweeps) and every quantity
//! of the command line is evaluated here, to a dimensioned scalar or a linear form.
//!
//! What a *name* means depends on the phase asking, so names are resolved by a
//! [`Scope`]: the params phase knows only the top-level params and lets, elaboration adds
//! loop variables and component arguments, lowering knows every declaration. Numbers,
//! units, arithmetic, functions, the dimension rules and the finiteness of every value are
//! the same for all of them.
//!
//! Architecture invariant: the only place an expression is evaluated; it knows no phase,
//! only the [`Scope`] it is given.

use crate::elaborate::EnvId;
use crate::form::LinearForm;
use crate::units::{Dim, Exps, UNIT_NAMES, angle_power, lookup_unit};
use qcar_syntax::ast::{self, BinaryOp, ExprKind, UnaryOp};
use qcar_syntax::{Diagnostic, Span, suggest};

/// A number with its dimension, in SI.
///
/// `angle` counts the radians in its unit (`rad/s` has 1, `Hz` and `1/s` have 0): it is
/// carried by products, quotients and powers but ignored by every dimension check, so
/// `rad/s` is `1/s` wherever a dimension is checked, and [`crate::frequency_hz`] can still
/// read `62.83 rad/s` as an angular frequency (10 Hz).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quantity {
    pub value: f64,
    pub dim: Dim,
    pub angle: i8,
}

impl Quantity {
    /// A quantity without radians in its unit.
    pub fn new(value: f64, dim: Dim) -> Quantity {
        Quantity {
            value,
            dim,
            angle: 0,
        }
    }
}

/// A linear form with the dimension of its terms (`Dim::Free` for `ground`, which has
/// no terms).
#[derive(Debug, Clone, PartialEq)]
pub struct Form {
    pub form: LinearForm,
    pub dim: Dim,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Scalar(Quantity),
    Form(Form),
}

impl Value {
    pub fn describe(&self) -> &'static str {
        match self {
            Value::Scalar(_) => "a number",
            Value::Form(_) => "a form of coordinates",
        }
    }
}

/// What names mean to the evaluator, in one phase of the compile.
pub(crate) trait Scope<'a> {
    fn report(&mut self, d: Diagnostic);
    /// The value `path` names in `env` (reporting an unknown name itself).
    fn path(&mut self, path: &ast::Path, span: Span, env: EnvId) -> Option<Value>;
    /// A declared name: its span and what it is ("a param"), for the warning on a unit
    /// that is also a name. Asking counts nothing as used.
    fn declared(&self, name: &str) -> Option<(Span, &'static str)>;
    /// `name` was meant as a name (written as a unit): count it as used.
    fn note_used(&mut self, name: &str);
}

/// The built-in functions and their number of arguments.
const FUNCTIONS: &[(&str, usize)] = &[
    ("sqrt", 1),
    ("abs", 1),
    ("exp", 1),
    ("ln", 1),
    ("log10", 1),
    ("sin", 1),
    ("cos", 1),
    ("tan", 1),
    ("atan", 1),
    ("sinh", 1),
    ("cosh", 1),
    ("tanh", 1),
    ("min", 2),
    ("max", 2),
    ("atan2", 2),
];

/// Evaluates `expr` in `env`. Every value is finite: an infinity or NaN is reported at the
/// smallest expression that produced it.
pub(crate) fn eval<'a, S: Scope<'a> + ?Sized>(
    s: &mut S,
    expr: &ast::Expr,
    env: EnvId,
) -> Option<Value> {
    let value = match &expr.kind {
        ExprKind::Number { value, unit } => {
            let mut q = Quantity::new(*value, Dim::Free);
            if let Some(unit) = unit {
                let (scale, exps, angle) = resolve_unit(s, &unit.node)?;
                q = Quantity {
                    value: value * scale,
                    dim: Dim::Known(exps),
                    angle,
                };
            }
            Value::Scalar(q)
        }
        ExprKind::Path(path) => s.path(path, expr.span, env)?,
        ExprKind::Call { func, args } => call(s, func, args, expr.span, env)?,
        ExprKind::Unary { op, operand } => {
            let v = eval(s, operand, env)?;
            match (op, v) {
                (UnaryOp::Plus, v) => v,
                (UnaryOp::Neg, Value::Scalar(q)) => Value::Scalar(Quantity {
                    value: -q.value,
                    ..q
                }),
                (UnaryOp::Neg, Value::Form(f)) => Value::Form(Form {
                    form: f.form.scale(-1.0),
                    dim: f.dim,
                }),
            }
        }
        ExprKind::Binary { op, lhs, rhs } => {
            let (l, r) = (eval(s, lhs, env), eval(s, rhs, env));
            binary(s, *op, l?, r?, lhs, rhs, expr.span)?
        }
    };
    match &value {
        // A name's value was checked where it was defined.
        _ if matches!(expr.kind, ExprKind::Path(_)) => {}
        Value::Scalar(q) if !q.value.is_finite() => {
            let d = Diagnostic::error(expr.span, format!("this evaluates to {}", q.value))
                .with_hint("every value must be finite: check the magnitudes, units and function arguments");
            s.report(d);
            return None;
        }
        Value::Form(f) if f.form.terms.iter().any(|(_, c)| !c.is_finite()) => {
            s.report(Diagnostic::error(
                expr.span,
                "a coefficient of this form is not finite",
            ));
            return None;
        }
        _ => {}
    }
    Some(value)
}

/// [`eval`], requiring a number; `what` names it in the message ("a loss factor").
pub(crate) fn eval_scalar<'a, S: Scope<'a> + ?Sized>(
    s: &mut S,
    expr: &ast::Expr,
    env: EnvId,
    what: &str,
) -> Option<Quantity> {
    match eval(s, expr, env)? {
        Value::Scalar(q) => Some(q),
        Value::Form(_) => {
            let d = Diagnostic::error(
                expr.span,
                format!("{what} must be a number, not a form of coordinates"),
            )
            .with_hint("coordinates may appear only in terminals, points, forces and outputs");
            s.report(d);
            None
        }
    }
}

/// [`eval`], requiring a form.
pub(crate) fn eval_form<'a, S: Scope<'a> + ?Sized>(
    s: &mut S,
    expr: &ast::Expr,
    env: EnvId,
    what: &str,
) -> Option<Form> {
    match eval(s, expr, env)? {
        Value::Form(f) => Some(f),
        Value::Scalar(_) => {
            let d = Diagnostic::error(
                expr.span,
                format!(
                    "{what} must be a coordinate or a linear form of coordinates, not a number"
                ),
            )
            .with_hint("use a coordinate name, `ground`, or a combination such as `a*x - (a-1)*y`");
            s.report(d);
            None
        }
    }
}

/// The largest whole number an index or a loop bound may be (names are built from it, and
/// a loop this long would not fit in memory anyway).
pub(crate) const MAX_INDEX: f64 = 1e12;

/// A whole, dimensionless number: an index or a loop bound.
pub(crate) fn eval_whole<'a, S: Scope<'a> + ?Sized>(
    s: &mut S,
    expr: &ast::Expr,
    env: EnvId,
    what: &str,
) -> Option<i64> {
    let q = eval_scalar(s, expr, env, what)?;
    if !q.dim.fits(Exps::NONE) {
        let d = Diagnostic::error(
            expr.span,
            format!(
                "{what} must be a dimensionless whole number; this is in {}",
                q.dim
            ),
        )
        .with_hint("indices and loop bounds count: write them without a unit");
        s.report(d);
        return None;
    }
    if q.value.abs() > MAX_INDEX {
        let d = Diagnostic::error(
            expr.span,
            format!(
                "{what} is out of range: {} (at most 1e12 in size)",
                short(q.value)
            ),
        );
        s.report(d);
        return None;
    }
    if q.value.fract() != 0.0 {
        let d = Diagnostic::error(
            expr.span,
            format!("{what} must be a whole number; this is {}", short(q.value)),
        );
        s.report(d);
        return None;
    }
    Some(q.value as i64)
}

/// A number as people read it: shortest round-trip form, in exponent notation when it is
/// very large or small (`1e308`, not 309 digits).
pub(crate) fn short(v: f64) -> String {
    if v != 0.0 && (v.abs() >= 1e12 || v.abs() < 1e-6) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// A unit's SI scale, dimension and radians.
fn resolve_unit<'a, S: Scope<'a> + ?Sized>(s: &mut S, unit: &ast::Unit) -> Option<(f64, Exps, i8)> {
    let mut scale = 1.0;
    let mut exps = Exps::NONE;
    let mut angle: i64 = 0;
    let mut ok = true;
    for factor in &unit.factors {
        let name = factor.name.text.as_str();
        let power = i64::from(factor.power);
        let Some((sc, e)) = lookup_unit(name) else {
            let mut d = Diagnostic::error(factor.name.span, format!("unknown unit `{name}`"));
            if s.declared(name).is_some() || name == "pi" {
                // Meant as the name: count it as used, so it is not also "unused".
                s.note_used(name);
                d = d.with_hint(format!(
                    "`{name}` is a name, not a unit: write `* {name}` to multiply by it"
                ));
            } else if let Some(sg) = suggest(name, UNIT_NAMES.iter().copied()) {
                d = d.with_hint(format!("did you mean `{sg}`?"));
            } else {
                d = d.with_hint(format!("known units: {}", UNIT_NAMES.join(", ")));
            }
            s.report(d);
            ok = false;
            continue;
        };
        let combined = if power.abs() <= MAX_POWER {
            exps.combine(power, e)
        } else {
            None
        };
        let Some(combined) = combined else {
            s.report(out_of_range(factor.name.span));
            ok = false;
            continue;
        };
        exps = combined;
        angle = angle.saturating_add(power.saturating_mul(angle_power(name)));
        scale *= sc.powf(power as f64);
        if unit.factors.len() == 1
            && factor.power == 1
            && let Some((span, what)) = s.declared(name)
        {
            // `0.96 ms` is 0.96 milliseconds even when the model has a param `ms`.
            let d = Diagnostic::warning(
                factor.name.span,
                format!(
                    "`{name}` here is the unit, not the {} `{name}`",
                    what.trim_start_matches("a ").trim_start_matches("an ")
                ),
            )
            .with_label(span, format!("`{name}` declared here"))
            .with_hint(format!(
                "to multiply by it, write `* {name}`; to silence this, rename it"
            ));
            s.report(d);
        }
    }
    let angle = i8::try_from(angle).unwrap_or(0);
    ok.then_some((scale, exps, angle))
}

/// The largest power a unit or a dimensioned value may be raised to.
const MAX_POWER: i64 = 12;

fn out_of_range(span: Span) -> Diagnostic {
    Diagnostic::error(span, "unit power out of range").with_hint(
        "a unit or a dimensioned value takes whole powers up to 12, and a dimension's exponents stay within 127",
    )
}

fn call<'a, S: Scope<'a> + ?Sized>(
    s: &mut S,
    func: &ast::Ident,
    args: &[ast::Expr],
    span: Span,
    env: EnvId,
) -> Option<Value> {
    let name = func.text.as_str();
    if matches!(name, "vel" | "acc" | "force") {
        let d = Diagnostic::error(span, format!("`{name}(...)` may only be a whole output"))
            .with_hint(format!("write `output NAME = {name}(...)`"));
        s.report(d);
        return None;
    }
    let Some(&(_, arity)) = FUNCTIONS.iter().find(|(f, _)| *f == name) else {
        let known = FUNCTIONS.iter().map(|(f, _)| *f);
        let mut d = Diagnostic::error(func.span, format!("unknown function `{name}`"));
        d = match suggest(name, known.clone()) {
            Some(sg) => d.with_hint(format!("did you mean `{sg}`?")),
            None => d.with_hint(format!(
                "functions: {}",
                known.collect::<Vec<_>>().join(", ")
            )),
        };
        s.report(d);
        return None;
    };
    if args.len() != arity {
        let d = Diagnostic::error(
            span,
            format!("`{name}` takes {arity} argument(s), not {}", args.len()),
        );
        s.report(d);
        return None;
    }
    let mut values = Vec::with_capacity(arity);
    for arg in args {
        values.push(eval_scalar(s, arg, env, "a function argument"));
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
                s.report(d);
                return None;
            }
            let dim = match x.dim {
                Dim::Free => Dim::Free,
                Dim::Known(e) => {
                    match e.half() {
                        Some(h) => Dim::Known(h),
                        None => {
                            let d = Diagnostic::error(span, format!("the square root of {e} has no dimension"))
                            .with_hint("a bare number counts as dimensionless in a product: give it a unit");
                            s.report(d);
                            return None;
                        }
                    }
                }
            };
            Quantity {
                value: x.value.sqrt(),
                dim,
                angle: x.angle / 2,
            }
        }
        "abs" => Quantity {
            value: x.value.abs(),
            ..x
        },
        "min" | "max" => {
            let y = values[1];
            let Some(dim) = x.dim.unify(y.dim) else {
                let d = Diagnostic::error(span, format!("`{name}` of {} and {}", x.dim, y.dim));
                s.report(d);
                return None;
            };
            let v = if name == "min" {
                x.value.min(y.value)
            } else {
                x.value.max(y.value)
            };
            Quantity {
                value: v,
                dim,
                angle: sum_angle(&x, &y),
            }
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
                    s.report(d);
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
                _ => unreachable!("every function of FUNCTIONS is computed"),
            };
            Quantity::new(v, Dim::NONE)
        }
    };
    Some(Value::Scalar(q))
}

/// The radians of a sum or a min/max: a bare number takes the other's; terms that
/// disagree (`1 rad/s + 1 Hz`) give none.
fn sum_angle(a: &Quantity, b: &Quantity) -> i8 {
    match (a.dim, b.dim) {
        _ if a.angle == b.angle => a.angle,
        (Dim::Free, _) => b.angle,
        (_, Dim::Free) => a.angle,
        _ => 0,
    }
}

fn binary<'a, S: Scope<'a> + ?Sized>(
    s: &mut S,
    op: BinaryOp,
    l: Value,
    r: Value,
    lhs: &ast::Expr,
    rhs: &ast::Expr,
    span: Span,
) -> Option<Value> {
    use Value::{Form as F, Scalar as Sc};
    let not_linear = |s: &mut S, why: &str| {
        let d = Diagnostic::error(span, format!("not linear in the coordinates: {why}"))
            .with_label(lhs.span, l.describe())
            .with_label(rhs.span, r.describe())
            .with_hint("forms may only be added, subtracted, and scaled by numbers");
        s.report(d);
        None
    };
    let dim = |s: &mut S, d: Option<Dim>| {
        if d.is_none() {
            s.report(out_of_range(span));
        }
        d
    };
    let angle = |a: i8, b: i8, sign: i8| {
        b.checked_mul(sign)
            .and_then(|b| a.checked_add(b))
            .unwrap_or(0)
    };
    match (op, &l, &r) {
        (BinaryOp::Add | BinaryOp::Sub, Sc(a), Sc(b)) => {
            let Some(d) = a.dim.unify(b.dim) else {
                let verb = if op == BinaryOp::Add {
                    "add"
                } else {
                    "subtract"
                };
                let d = Diagnostic::error(span, format!("cannot {verb} {} and {}", a.dim, b.dim))
                    .with_label(lhs.span, format!("in {}", a.dim))
                    .with_label(rhs.span, format!("in {}", b.dim));
                s.report(d);
                return None;
            };
            let value = if op == BinaryOp::Add {
                a.value + b.value
            } else {
                a.value - b.value
            };
            Some(Sc(Quantity {
                value,
                dim: d,
                angle: sum_angle(a, b),
            }))
        }
        (BinaryOp::Add | BinaryOp::Sub, F(a), F(b)) => {
            let Some(d) = a.dim.unify(b.dim) else {
                let d = Diagnostic::error(span, format!("cannot combine a form in {} with one in {}", a.dim, b.dim))
                    .with_label(lhs.span, format!("in {}", a.dim))
                    .with_label(rhs.span, format!("in {}", b.dim))
                    .with_hint("scale a rotation by a length (e.g. `1.2 m * pitch`) to combine it with a translation");
                s.report(d);
                return None;
            };
            let factor = if op == BinaryOp::Add { 1.0 } else { -1.0 };
            Some(F(Form {
                form: a.form.add_scaled(&b.form, factor),
                dim: d,
            }))
        }
        (BinaryOp::Add | BinaryOp::Sub, _, _) => not_linear(s, "a number is added to a form"),
        (BinaryOp::Mul, Sc(a), Sc(b)) => Some(Sc(Quantity {
            value: a.value * b.value,
            dim: dim(s, a.dim.times(b.dim))?,
            angle: angle(a.angle, b.angle, 1),
        })),
        (BinaryOp::Mul, Sc(q), F(f)) | (BinaryOp::Mul, F(f), Sc(q)) => Some(F(Form {
            form: f.form.scale(q.value),
            dim: dim(s, q.dim.times(f.dim))?,
        })),
        (BinaryOp::Mul, F(_), F(_)) => not_linear(s, "a product of two forms"),
        (BinaryOp::Div, _, Sc(b)) if b.value == 0.0 => {
            let d =
                Diagnostic::error(span, "division by zero").with_label(rhs.span, "this is zero");
            s.report(d);
            None
        }
        (BinaryOp::Div, Sc(a), Sc(b)) => Some(Sc(Quantity {
            value: a.value / b.value,
            dim: dim(s, a.dim.over(b.dim))?,
            angle: angle(a.angle, b.angle, -1),
        })),
        (BinaryOp::Div, F(f), Sc(q)) => Some(F(Form {
            form: f.form.scale(1.0 / q.value),
            dim: dim(s, f.dim.over(q.dim))?,
        })),
        (BinaryOp::Div, _, F(_)) => not_linear(s, "a division by a form"),
        (BinaryOp::Pow, Sc(a), Sc(b)) => {
            if !b.dim.fits(Exps::NONE) {
                let d = Diagnostic::error(
                    rhs.span,
                    format!("an exponent must be dimensionless; this is in {}", b.dim),
                );
                s.report(d);
                return None;
            }
            let n = b.value;
            let (d, ang) = match a.dim {
                Dim::Known(e) if !e.is_none() || a.angle != 0 => {
                    if n.fract() != 0.0 {
                        let d = Diagnostic::error(
                            span,
                            format!("{} raised to {} has no dimension", a.dim, short(n)),
                        )
                        .with_hint("a dimensioned value may only be raised to a whole power");
                        s.report(d);
                        return None;
                    }
                    let whole = n as i64;
                    let p = if n.abs() <= MAX_POWER as f64 {
                        e.pow(whole)
                    } else {
                        None
                    };
                    let Some(p) = p else {
                        s.report(out_of_range(span));
                        return None;
                    };
                    let ang = i8::try_from(i64::from(a.angle).saturating_mul(whole)).unwrap_or(0);
                    (Dim::Known(p), ang)
                }
                d => (d, 0),
            };
            Some(Sc(Quantity {
                value: a.value.powf(n),
                dim: d,
                angle: ang,
            }))
        }
        (BinaryOp::Pow, _, _) => not_linear(s, "a power of a form"),
    }
}
