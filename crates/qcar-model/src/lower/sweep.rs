//! Lowering of the `sweep` line: its bounds read as frequencies by
//! [`crate::frequency_hz`] (the reading the command line uses too), its grid checked by
//! [`validate_sweep`].
//!
//! Architecture invariant: a frequency is turned into Hz only by `frequency_hz`.

use super::Compiler;
use crate::compile::frequency_hz;
use crate::elaborate::EnvId;
use crate::eval;
use crate::model::{Spacing, Sweep};
use crate::units::Exps;
use qcar_syntax::Diagnostic;
use qcar_syntax::ast;

impl<'a> Compiler<'a> {
    pub(super) fn sweep(
        &mut self,
        from: &'a ast::Expr,
        to: &'a ast::Expr,
        points: &'a ast::Expr,
        spacing: Option<&qcar_syntax::Spanned<ast::Spacing>>,
        env: EnvId,
    ) -> Option<Sweep> {
        let freq = |this: &mut Self, e: &'a ast::Expr| -> Option<f64> {
            let q = eval::eval_scalar(this, e, env, "a sweep frequency")?;
            match frequency_hz(&q) {
                Ok(hz) => Some(hz),
                Err(message) => {
                    let message = format!("a sweep {}", message.trim_start_matches("a "));
                    let d = Diagnostic::error(e.span, message)
                        .with_hint("write e.g. `0.1 Hz`, `1 kHz` or `62.83 rad/s`");
                    this.diags.push(d);
                    None
                }
            }
        };
        let (f0, f1) = (freq(self, from), freq(self, to));
        let n = eval::eval_scalar(self, points, env, "a number of points");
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
