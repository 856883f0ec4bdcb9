//! Delayed inputs: `input road_r = delay(road_f, TIME)`. The delayed input keeps its own
//! prescribed coordinate (elements attach to it like to any input); what it adds is that
//! it is not independent: the model lists it beside its source with the delay in
//! seconds, and the analyses add its path to the source's response with `e^(-i w TIME)`.

use super::Compiler;
use crate::eval;
use crate::model::{Coordinate, DelayedInput, Input, InputKind};
use crate::units::{Dim, Exps};
use qcar_syntax::Diagnostic;
use qcar_syntax::ast::ExprKind;
use rustc_hash::FxHashMap as HashMap;

const FORM_HINT: &str = "write `input NAME = delay(SOURCE, TIME)`, e.g. `input road_r = delay(road_f, (a + b) / speed)`";

impl<'a> Compiler<'a> {
    /// Every delayed input, by its coordinate (final numbering): its source's coordinate
    /// (followed back to an independent input, delays summed) and the delay in seconds.
    /// Errors are reported; a failed delay is left out.
    pub(super) fn delays(&mut self, n_free: usize) -> HashMap<usize, (usize, f64)> {
        let mut direct: HashMap<usize, (usize, f64, qcar_syntax::Span)> = HashMap::default();
        for (decl, expr, env) in std::mem::take(&mut self.delays) {
            let slot = self.coord_index[decl];
            let ExprKind::Call { func, args } = &expr.kind else {
                let d = Diagnostic::error(
                    expr.span,
                    "an input is independent (`input NAME`) or a delayed copy of another",
                )
                .with_hint(FORM_HINT);
                self.diags.push(d);
                continue;
            };
            if func.text != "delay" || args.len() != 2 {
                let d = Diagnostic::error(
                    expr.span,
                    format!(
                        "an input can only be `delay(SOURCE, TIME)` of another input, not `{}(..)` with {} argument{}",
                        func.text,
                        args.len(),
                        if args.len() == 1 { "" } else { "s" }
                    ),
                )
                .with_hint(FORM_HINT);
                self.diags.push(d);
                continue;
            }
            let source = eval::eval_form(self, &args[0], env, "the input a delay follows");
            let time = eval::eval_scalar(self, &args[1], env, "a delay");
            let source = source.and_then(|f| match f.form.terms.as_slice() {
                [(c, k)] if *k == 1.0 && *c >= n_free => Some(*c),
                _ => {
                    let d = Diagnostic::error(
                        args[0].span,
                        "a delay follows an input: its first argument must be the name of an `input`",
                    )
                    .with_hint(FORM_HINT);
                    self.diags.push(d);
                    None
                }
            });
            let time = time.and_then(|q| {
                let ok = q.dim.fits(Exps::TIME) && q.value >= 0.0 && q.value.is_finite();
                if !ok {
                    let what = match q.dim {
                        Dim::Known(e) if e != Exps::TIME => {
                            format!("a delay must be a time (s), not a quantity in {}", q.dim)
                        }
                        _ => format!(
                            "a delay must be a time of 0 s or more, not {} s",
                            eval::short(q.value)
                        ),
                    };
                    let d = Diagnostic::error(args[1].span, what).with_hint(
                        "e.g. `0.12 s`, or `wheelbase / speed` with `param speed = 20 m/s`",
                    );
                    self.diags.push(d);
                }
                ok.then_some(q.value)
            });
            if let (Some(source), Some(time)) = (source, time) {
                if source == slot {
                    let d = Diagnostic::error(args[0].span, "an input cannot follow itself")
                        .with_hint(FORM_HINT);
                    self.diags.push(d);
                    continue;
                }
                direct.insert(slot, (source, time, expr.span));
            }
        }
        // Follow chains (`c = delay(b, t2)`, `b = delay(a, t1)`) back to an independent
        // input; a circle is an error at each of its members.
        let mut resolved = HashMap::default();
        for (&slot, &(_, _, span)) in &direct {
            let (mut at, mut total, mut steps) = (slot, 0.0, 0);
            while let Some(&(source, time, _)) = direct.get(&at) {
                total += time;
                at = source;
                steps += 1;
                if steps > direct.len() {
                    break;
                }
            }
            if steps > direct.len() {
                let d = Diagnostic::error(span, "delayed inputs follow each other in a circle")
                    .with_hint("one input of a chain of delays must be independent (`input NAME`)");
                self.diags.push(d);
            } else {
                resolved.insert(slot, (at, total));
            }
        }
        resolved
    }
}

/// The model's list of delayed inputs, in coordinate order, each naming its independent
/// source's position in `inputs`.
pub(super) fn delayed_inputs(
    coords: &[Coordinate],
    inputs: &[Input],
    delays: &HashMap<usize, (usize, f64)>,
) -> Vec<DelayedInput> {
    let mut out: Vec<DelayedInput> = delays
        .iter()
        .filter_map(|(&coord, &(source, delay_s))| {
            let source = inputs.iter().position(
                |i| matches!(i.kind, InputKind::Displacement { coord: c } if c == source),
            )?;
            Some(DelayedInput {
                name: coords[coord].name.clone(),
                coord,
                source,
                delay_s,
                span: coords[coord].span,
            })
        })
        .collect();
    out.sort_by_key(|d| d.coord);
    out
}
