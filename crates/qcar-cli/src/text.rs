//! Formatting for people: significant digits, units, forms, aligned tables.

use qcar::model::units::Dim;
use qcar::model::{LinearForm, Model};

/// `x` with `sig` significant digits, no trailing zeros, plain notation for ordinary
/// magnitudes and scientific beyond them.
pub fn num(x: f64, sig: usize) -> String {
    if x == 0.0 {
        return "0".into();
    }
    if !x.is_finite() {
        return format!("{x}");
    }
    let magnitude = x.abs().log10().floor() as i32;
    if !(-4..=8).contains(&magnitude) {
        let s = format!("{:.*e}", sig.saturating_sub(1), x);
        let (mantissa, exp) = s.split_once('e').unwrap();
        return format!("{}e{exp}", trim_zeros(mantissa));
    }
    let decimals = (sig as i32 - 1 - magnitude).max(0) as usize;
    trim_zeros(&format!("{x:.decimals$}")).to_string()
}

fn trim_zeros(s: &str) -> &str {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        s
    }
}

/// A value with the unit of its dimension, e.g. `528000 N/m`.
pub fn quantity(value: f64, dim: Dim) -> String {
    match dim {
        Dim::Free => num(value, 6),
        Dim::Known(e) if e.is_none() => num(value, 6),
        Dim::Known(e) => {
            let unit = e.to_string();
            let unit = unit.split(' ').next().unwrap_or("");
            format!("{} {unit}", num(value, 6))
        }
    }
}

/// A form over the model's coordinates, e.g. `3.3*body - 2.3*base`.
pub fn form(model: &Model, form: &LinearForm) -> String {
    if form.terms.is_empty() {
        return "ground".into();
    }
    let mut s = String::new();
    for (k, &(i, c)) in form.terms.iter().enumerate() {
        let name = &model.coords[i].name;
        let (sign, mag) = if c < 0.0 { ("-", -c) } else { ("+", c) };
        if k == 0 {
            if sign == "-" {
                s.push('-');
            }
        } else {
            s.push_str(&format!(" {sign} "));
        }
        if mag != 1.0 {
            s.push_str(&format!("{}*", num(mag, 6)));
        }
        s.push_str(name);
    }
    s
}

/// Left-aligned columns separated by two spaces, each row indented by `indent`.
pub fn table(header: &[&str], rows: &[Vec<String>], indent: usize) -> String {
    let mut widths: Vec<usize> = header.iter().map(|h| h.chars().count()).collect();
    for row in rows {
        for (w, cell) in widths.iter_mut().zip(row) {
            *w = (*w).max(cell.chars().count());
        }
    }
    let pad = " ".repeat(indent);
    let line = |cells: Vec<&str>| {
        let mut s = pad.clone();
        for (k, (cell, w)) in cells.iter().zip(&widths).enumerate() {
            if k + 1 == cells.len() {
                s.push_str(cell);
            } else {
                s.push_str(&format!("{cell:<w$}  "));
            }
        }
        s.trim_end().to_string() + "\n"
    };
    let mut out = line(header.to_vec());
    for row in rows {
        out.push_str(&line(row.iter().map(String::as_str).collect()));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_read_like_an_engineer_writes_them() {
        assert_eq!(num(528000.0, 6), "528000");
        assert_eq!(num(0.908, 6), "0.908");
        assert_eq!(num(1.0204081632, 4), "1.02");
        assert_eq!(num(-3.3, 6), "-3.3");
        assert_eq!(num(1.5e-9, 3), "1.5e-9");
        assert_eq!(num(0.0, 3), "0");
    }
}
