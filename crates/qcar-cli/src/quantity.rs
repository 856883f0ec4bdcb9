//! Quantities on the command line: frequencies (`--from 150Hz`), bands (`100..250Hz`),
//! ranges of a param (`15kN/m..30kN/m`) and the values a study gives a param. Each value
//! is an expression of the language, parsed by `qcar::syntax::parse_expr` and evaluated by
//! `qcar::model::eval_constant` with the language's unit table, so `rad/s`, `rpm` or
//! `kN/m` mean on the command line what they mean in a file; a frequency is read with
//! `qcar::model::frequency_hz`, the one reading of a quantity as a frequency.
//!
//! Architecture invariant: this module has no unit table and no number scanner of its
//! own; every value goes through the language's parser and evaluator.

use qcar::model::units::Dim;
use qcar::model::{Quantity, eval_constant, frequency_hz};
use qcar::syntax::ast::{Expr, ExprKind};
use qcar::syntax::{FileId, parse_expr};

/// A value typed on the command line, parsed and evaluated.
#[derive(Debug, Clone)]
pub struct Given {
    pub expr: Expr,
    pub quantity: Quantity,
}

/// One diagnostic of the language as a line: its message and first hint.
pub use qcar::load::sentence;

/// Parses `text` as one expression of the language.
fn parse(text: &str) -> Result<Expr, String> {
    parse_expr(text, FileId::COMMAND_LINE)
        .map_err(|d| format!("`{}`: {}", text.trim(), sentence(&d)))
}

/// Evaluates a parsed constant expression (numbers, units, functions; no names).
fn evaluate(text: &str, expr: Expr) -> Result<Given, String> {
    match eval_constant(&expr, "the value") {
        Ok(quantity) => Ok(Given { expr, quantity }),
        Err(diagnostics) => {
            let why = diagnostics
                .iter()
                .find(|d| d.is_error())
                .map_or("not a constant value".to_string(), sentence);
            Err(format!("`{}`: {why}", text.trim()))
        }
    }
}

/// A constant quantity: `30kN/m`, `"0.5 kg"`, `2*pi`, `150`.
pub fn parse_quantity(text: &str) -> Result<Given, String> {
    evaluate(text, parse(text)?)
}

/// A frequency in Hz; finite and not negative (0 Hz is the static response). A bare
/// number is Hz; `0.15kHz`, `9000rpm`, `62.83rad/s` are read as the language reads a
/// frequency.
pub fn parse_hz(text: &str) -> Result<f64, String> {
    let given = parse_quantity(text)?;
    let hz = frequency_hz(&given.quantity).map_err(|why| format!("`{}`: {why}", text.trim()))?;
    if !(hz.is_finite() && hz >= 0.0) {
        return Err(format!("`{}`: a frequency cannot be negative", text.trim()));
    }
    Ok(hz)
}

/// A band `LO..HI`, each end a frequency; a unit written only on `HI` applies to both
/// (`100..250Hz`, `0.1..1kHz`).
pub fn parse_band_hz(text: &str) -> Result<(f64, f64), String> {
    let Range { lo, hi, .. } = parse_range(text).map_err(|why| match why {
        RangeError::NotARange => {
            format!("`{}`: expected a band LO..HI, e.g. 100..250Hz", text.trim())
        }
        RangeError::Value(why) => why,
    })?;
    let hz =
        |g: &Given| frequency_hz(&g.quantity).map_err(|why| format!("`{}`: {why}", text.trim()));
    let (lo_hz, hi_hz) = (hz(&lo)?, hz(&hi)?);
    if !(lo_hz.is_finite() && hi_hz.is_finite() && lo_hz >= 0.0 && hi_hz > lo_hz) {
        return Err(format!("`{}`: a band needs 0 <= LO < HI", text.trim()));
    }
    Ok((lo_hz, hi_hz))
}

/// Why `LO..HI` was not read.
#[derive(Debug)]
pub enum RangeError {
    /// There is no `..` that splits the text into two values.
    NotARange,
    /// One end is not a value (the sentence says why).
    Value(String),
}

/// A range `LO..HI` of constant quantities.
#[derive(Debug, Clone)]
pub struct Range {
    pub lo: Given,
    pub hi: Given,
    /// The unit written on `HI` (else on `LO`) with its SI scale, to show the range's
    /// values as they were written: `("kN/m", 1000.0)` for `15..30kN/m`.
    pub unit: Option<(String, f64)>,
}

/// `LO..HI` as two constant quantities. A unit written only on `HI` applies to `LO` when
/// `LO` is a bare number (`100..250Hz`, `15..30kN/m`).
pub fn parse_range(text: &str) -> Result<Range, RangeError> {
    let (lo_text, hi_text) = split_range(text).ok_or(RangeError::NotARange)?;
    let hi = parse(hi_text).map_err(RangeError::Value)?;
    let mut lo = parse(lo_text).map_err(RangeError::Value)?;
    if let ExprKind::Number {
        unit: Some(unit), ..
    } = &hi.kind
    {
        give_unit(&mut lo, unit);
    }
    let lo = evaluate(lo_text, lo).map_err(RangeError::Value)?;
    let hi = evaluate(hi_text, hi).map_err(RangeError::Value)?;
    let unit = written_unit(hi_text, &hi).or_else(|| written_unit(lo_text, &lo));
    Ok(Range { lo, hi, unit })
}

/// A range of one dimension, in SI.
#[derive(Debug, Clone)]
pub struct SiRange {
    pub lo: f64,
    pub hi: f64,
    /// The dimension of both ends (`Dim::Free` for bare numbers and dimensionless ones).
    pub dim: Dim,
    /// The unit it was written in, with its scale (see [`Range::unit`]).
    pub unit: Option<(String, f64)>,
}

/// `LO..HI` of constant quantities of one dimension, `LO < HI`, in SI.
pub fn si_range(text: &str) -> Result<SiRange, String> {
    let range = parse_range(text).map_err(|e| match e {
        RangeError::NotARange => "expected LO..HI".to_string(),
        RangeError::Value(why) => why,
    })?;
    let (lo, hi) = (range.lo.quantity, range.hi.quantity);
    let plain = |d: Dim| match d {
        Dim::Known(e) if e.is_none() => Dim::Free,
        d => d,
    };
    let dim = plain(lo.dim);
    if dim != plain(hi.dim) {
        let (a, b) = split_range(text).expect("a range was parsed");
        return Err(format!(
            "`{}` is {}, but `{}` is {}: give both ends the same unit (or write it on HI only)",
            a.trim(),
            in_words(lo.dim),
            b.trim(),
            in_words(hi.dim)
        ));
    }
    if !(lo.value.is_finite() && hi.value.is_finite() && lo.value < hi.value) {
        return Err("a range needs LO < HI".to_string());
    }
    Ok(SiRange {
        lo: lo.value,
        hi: hi.value,
        dim,
        unit: range.unit,
    })
}

/// `in kg`, `a bare number`.
fn in_words(dim: Dim) -> String {
    match dim {
        Dim::Free => "a bare number".to_string(),
        Dim::Known(e) if e.is_none() => "a bare number".to_string(),
        Dim::Known(_) => format!("in {dim}"),
    }
}

/// Gives a bare number (with its sign) the unit of the range's other end.
fn give_unit(expr: &mut Expr, unit: &qcar::syntax::Spanned<qcar::syntax::ast::Unit>) {
    match &mut expr.kind {
        ExprKind::Number { unit: u @ None, .. } => *u = Some(Box::new(unit.clone())),
        ExprKind::Unary { operand, .. } => give_unit(operand, unit),
        _ => {}
    }
}

/// Splits `LO..HI` at the `..` that leaves a valid expression on both sides. Numbers
/// such as `1.5` or `.5` contain one dot and units none, so in `1.5...5` only one split
/// parses; the first `..` is taken when none does, so the error is about a value.
pub fn split_range(text: &str) -> Option<(&str, &str)> {
    let splits: Vec<usize> = text.match_indices("..").map(|(i, _)| i).collect();
    let at = |i: usize| (&text[..i], &text[i + 2..]);
    splits
        .iter()
        .map(|&i| at(i))
        .find(|(lo, hi)| {
            parse_expr(lo, FileId::COMMAND_LINE).is_ok()
                && parse_expr(hi, FileId::COMMAND_LINE).is_ok()
        })
        .or_else(|| splits.first().map(|&i| at(i)))
}

/// Splits a list `V1,V2,...` at the commas outside parentheses (`max(1, 2)` is one value).
pub fn split_list(text: &str) -> Vec<&str> {
    let mut parts = Vec::new();
    let (mut depth, mut start) = (0i32, 0);
    for (i, c) in text.char_indices() {
        match c {
            '(' => depth += 1,
            ')' => depth -= 1,
            ',' if depth == 0 => {
                parts.push(&text[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    parts.push(&text[start..]);
    parts
}

pub use qcar::load::si_text;

/// The unit written on a range's end (`kN/m` in `15..30kN/m`), with its SI scale, to show
/// a range's values as the user wrote them.
fn written_unit(text: &str, given: &Given) -> Option<(String, f64)> {
    let ExprKind::Number {
        value,
        unit: Some(unit),
    } = &given.expr.kind
    else {
        return None;
    };
    let span = unit.span;
    let unit_text = text.get(span.start as usize..span.end as usize)?.trim();
    let scale = given.quantity.value / value;
    (scale.is_finite() && scale != 0.0 && !unit_text.is_empty())
        .then(|| (unit_text.to_string(), scale))
}

#[cfg(test)]
mod tests {
    use super::*;
    use qcar::model::units::Exps;

    #[test]
    fn every_spelling_of_150_hz() {
        for text in [
            "150", "150Hz", "150 Hz", " 150 Hz ", "0.15kHz", "1.5e2", "1.5e2Hz",
        ] {
            assert_eq!(parse_hz(text), Ok(150.0), "{text}");
        }
        assert_eq!(parse_hz("9000rpm"), Ok(9000.0 / 60.0));
        assert_eq!(parse_hz("2 MHz"), Ok(2e6));
        assert_eq!(parse_hz("0"), Ok(0.0));
    }

    #[test]
    fn rad_per_second_is_angular() {
        assert!((parse_hz("942.477796rad/s").unwrap() - 150.0).abs() < 1e-6);
        assert!((parse_hz("6.283185307179586rad/s").unwrap() - 1.0).abs() < 1e-12);
        assert_eq!(parse_hz("500mHz"), Ok(0.5));
    }

    #[test]
    fn bad_frequencies_say_why() {
        let e = parse_hz("abc").unwrap_err();
        assert!(e.starts_with("`abc`:"), "{e}");
        let e = parse_hz("150 N").unwrap_err();
        assert!(e.contains("`150 N`") && e.contains("frequency"), "{e}");
        // The language's own message for a unit it does not know, with its suggestion.
        let e = parse_hz("150 Hzz").unwrap_err();
        assert!(e.contains("unknown unit `Hzz`") && e.contains("Hz"), "{e}");
        assert!(parse_hz("-3 Hz").unwrap_err().contains("negative"));
    }

    #[test]
    fn bands() {
        assert_eq!(parse_band_hz("100..250Hz"), Ok((100.0, 250.0)));
        assert_eq!(parse_band_hz("0.1..1kHz"), Ok((100.0, 1000.0)));
        assert_eq!(parse_band_hz("500Hz..1kHz"), Ok((500.0, 1000.0)));
        assert_eq!(parse_band_hz("0..20"), Ok((0.0, 20.0)));
        assert_eq!(parse_band_hz("1e-3..2"), Ok((1e-3, 2.0)));
        assert_eq!(parse_band_hz(" 100 Hz .. 250 Hz "), Ok((100.0, 250.0)));
        assert!(parse_band_hz("20..10").is_err());
        assert!(parse_band_hz("20").unwrap_err().contains("expected a band"));
        assert!(parse_band_hz("1kg..2kg").unwrap_err().contains("frequency"));
    }

    #[test]
    fn ranges_split_at_the_right_dots() {
        assert_eq!(split_range("1e-3..2"), Some(("1e-3", "2")));
        assert_eq!(split_range("-1..1"), Some(("-1", "1")));
        assert_eq!(split_range("1.5...5"), Some(("1.5", ".5")));
        assert_eq!(split_range("0.1kg..2kg"), Some(("0.1kg", "2kg")));
        assert_eq!(split_range("12"), None);
        let r = parse_range("15..30kN/m").unwrap();
        assert_eq!((r.lo.quantity.value, r.hi.quantity.value), (15e3, 30e3));
        assert_eq!(r.lo.quantity.dim, r.hi.quantity.dim);
        assert_eq!(r.unit, Some(("kN/m".into(), 1e3)));
        let r = parse_range("-1..2N").unwrap();
        assert_eq!(r.lo.quantity.value, -1.0);
        assert_eq!(r.lo.quantity.dim, Dim::Known(Exps([1, 1, -2])));
        // A unit on LO only is not spread to HI.
        let r = parse_range("1kg..2").unwrap();
        assert_eq!(r.hi.quantity.dim, Dim::Free);
        assert_eq!(r.unit, Some(("kg".into(), 1.0)));
        assert_eq!(parse_range("1..2").unwrap().unit, None);
    }

    #[test]
    fn lists_split_outside_parentheses() {
        assert_eq!(split_list("15kN/m,20kN/m"), ["15kN/m", "20kN/m"]);
        assert_eq!(split_list("max(1, 2),3"), ["max(1, 2)", "3"]);
    }

    #[test]
    fn si_text_reads_back_bit_exactly() {
        let dims = [
            Dim::Free,
            Dim::Known(Exps::NONE),
            Dim::Known(Exps([1, 0, 0])),
            Dim::Known(Exps([1, 0, -2])),
            Dim::Known(Exps([1, 0, -1])),
            Dim::Known(Exps([1, 2, -2])),
            Dim::Known(Exps([1, 2, 0])),
            Dim::Known(Exps([0, 0, -1])),
            Dim::Known(Exps([0, 1, -2])),
            Dim::Known(Exps([2, 3, -1])),
            Dim::Known(Exps([0, -1, 1])),
        ];
        let values = [
            0.0,
            1.0,
            0.1 + 0.2,
            15e3 + (30e3 - 15e3) / 3.0,
            -2.5e-7,
            std::f64::consts::PI * 1e300,
            f64::MIN_POSITIVE,
        ];
        for dim in dims {
            for v in values {
                let back = parse_quantity(&si_text(v, dim)).unwrap().quantity;
                assert_eq!(back.value.to_bits(), v.to_bits(), "{v:e} in {dim}");
                let expect = match dim {
                    Dim::Known(e) if e.is_none() => Dim::Free,
                    d => d,
                };
                assert_eq!(back.dim, expect, "{v:e} in {dim}");
            }
        }
    }
}
