//! Lowering of outputs: a form's displacement, velocity or acceleration, or the force
//! an element transmits.
//!
//! Architecture invariant: an output observes what lowering built; it adds no element
//! and no coordinate.

use super::{Compiler, Decl};
use crate::elaborate::EnvId;
use crate::eval;
use crate::model::{CoordKind, OutputKind};
use qcar_syntax::ast::{self, ExprKind};
use qcar_syntax::{Diagnostic, suggest};
use rustc_hash::FxHashMap as HashMap;

impl<'a> Compiler<'a> {
    pub(super) fn output(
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
                "vel" => eval::eval_form(self, arg, env, "the argument of `vel`")
                    .map(|f| OutputKind::Velocity(f.form)),
                "acc" => eval::eval_form(self, arg, env, "the argument of `acc`")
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
                    if self.symbols.get(name).is_none() && self.flat.is_dropped(name) {
                        return None;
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
                    if self.diags.may_suggest()
                        && let Some(s) = suggest(name, element_of.keys().copied())
                    {
                        d = d.with_hint(format!("did you mean `{s}`?"));
                    }
                    self.diags.push(d);
                    None
                }
            };
        }
        eval::eval_form(self, value, env, "an output").map(|f| OutputKind::Displacement(f.form))
    }
}
