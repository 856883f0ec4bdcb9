//! Formatting for people: significant digits, units, forms, aligned tables.

use qcar::model::units::Dim;
use qcar::model::{LinearForm, Model};
use std::borrow::Cow;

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

/// Appends `x` as `format!("{x:e}")` writes it (the shortest digits that read back as `x`,
/// in scientific notation: `1.5e0`, `1e-7`, `-0e0`, `inf`, `NaN`), several times faster:
/// the digits come from zmij (Schubfach). Where `x` lies exactly halfway between two
/// shortest candidates the last digit may be the other one; both read back as `x`. A long
/// sweep's CSV is mostly this.
pub fn push_exp(out: &mut Vec<u8>, x: f64, buf: &mut zmij::Buffer) {
    if !x.is_finite() {
        out.extend_from_slice(format!("{x:e}").as_bytes());
        return;
    }
    // zmij writes `1.5`, `100.0`, `0.001`, `1e-7`, `-1.2345e+20`: split it into the
    // integer and fraction digits and the exponent, then find the significant digits and
    // where the decimal point falls after the first of them.
    let mut s = buf.format_finite(x).as_bytes();
    if let [b'-', rest @ ..] = s {
        out.push(b'-');
        s = rest;
    }
    let (mantissa, exponent) = match s.iter().position(|&c| c == b'e') {
        Some(p) => {
            let (negative, e) = match &s[p + 1..] {
                [b'-', e @ ..] => (true, e),
                [b'+', e @ ..] => (false, e),
                e => (false, e),
            };
            let e = e.iter().fold(0i32, |e, &d| 10 * e + i32::from(d - b'0'));
            (&s[..p], if negative { -e } else { e })
        }
        None => (s, 0),
    };
    let (int_part, frac_part) = match mantissa.iter().position(|&c| c == b'.') {
        Some(p) => (&mantissa[..p], &mantissa[p + 1..]),
        None => (mantissa, &[][..]),
    };
    let mut digits = [0u8; 24];
    let (mut len, mut point) = (0, 0i32);
    if int_part.iter().all(|&d| d == b'0') {
        // `0.000123`: the zeros after the point only place the digits.
        let zeros = frac_part.iter().take_while(|&&d| d == b'0').count();
        let rest = &frac_part[zeros..];
        let n = rest.len().min(digits.len());
        digits[..n].copy_from_slice(&rest[..n]);
        len = n;
        point = -(zeros as i32) + exponent;
    } else {
        for part in [int_part, frac_part] {
            let n = part.len().min(digits.len() - len);
            digits[len..len + n].copy_from_slice(&part[..n]);
            len += n;
        }
        point += int_part.len() as i32 + exponent;
    }
    while len > 0 && digits[len - 1] == b'0' {
        len -= 1;
    }
    if len == 0 {
        out.extend_from_slice(b"0e0");
        return;
    }
    out.push(digits[0]);
    if len > 1 {
        out.push(b'.');
        out.extend_from_slice(&digits[1..len]);
    }
    out.push(b'e');
    let e = point - 1;
    if e < 0 {
        out.push(b'-');
    }
    let mut scratch = [0u8; 4];
    let mut n = e.unsigned_abs();
    let mut at = scratch.len();
    loop {
        at -= 1;
        scratch[at] = b'0' + (n % 10) as u8;
        n /= 10;
        if n == 0 {
            break;
        }
    }
    out.extend_from_slice(&scratch[at..]);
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

/// [`quantity`] for a value whose unit has radians (`angle`, see
/// `qcar::model::Quantity::angle`): `62.83 rad/s`, not `62.83 Hz` (which is 2 pi times
/// more); `0.174533 rad`.
pub fn quantity_with_angle(value: f64, dim: Dim, angle: i8) -> String {
    let plain = |d: Dim| match d {
        Dim::Free => true,
        Dim::Known(e) => e.is_none(),
    };
    match (angle, dim) {
        (1, Dim::Known(e)) if e == qcar::model::units::Exps::FREQUENCY => {
            format!("{} rad/s", num(value, 6))
        }
        (1, d) if plain(d) => format!("{} rad", num(value, 6)),
        _ => quantity(value, dim),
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

/// The most characters a table cell shows: a longer one (a generated name) is cut to
/// `TABLE_CELL_CHARS - 1` characters and `…`, so the columns stay readable. CSV and JSON
/// keep every name whole.
pub const TABLE_CELL_CHARS: usize = 64;

/// `cell`, cut to [`TABLE_CELL_CHARS`] characters with a trailing `…` when longer.
fn fit(cell: &str) -> Cow<'_, str> {
    match cell.char_indices().nth(TABLE_CELL_CHARS) {
        None => cell.into(),
        Some(_) => {
            let end = cell
                .char_indices()
                .nth(TABLE_CELL_CHARS - 1)
                .map_or(cell.len(), |(i, _)| i);
            format!("{}…", &cell[..end]).into()
        }
    }
}

/// Left-aligned columns separated by two spaces, each row indented by `indent`. Cells of
/// more than [`TABLE_CELL_CHARS`] characters are shortened (see there).
pub fn table(header: &[&str], rows: &[Vec<String>], indent: usize) -> String {
    let header: Vec<Cow<str>> = header.iter().map(|h| fit(h)).collect();
    let rows: Vec<Vec<Cow<str>>> = rows
        .iter()
        .map(|row| row.iter().map(|c| fit(c)).collect())
        .collect();
    let mut widths: Vec<usize> = header.iter().map(|h| h.chars().count()).collect();
    for row in &rows {
        for (w, cell) in widths.iter_mut().zip(row) {
            *w = (*w).max(cell.chars().count());
        }
    }
    let pad = " ".repeat(indent);
    // Padding by hand: `format!("{cell:<w$}")` panics for widths above 65535.
    let line = |cells: &[Cow<'_, str>]| {
        let mut s = pad.clone();
        for (k, (cell, w)) in cells.iter().zip(&widths).enumerate() {
            s.push_str(cell);
            if k + 1 < cells.len() {
                let n = w.saturating_sub(cell.chars().count()) + 2;
                s.extend(std::iter::repeat_n(' ', n));
            }
        }
        s.truncate(s.trim_end().len());
        s + "\n"
    };
    let mut out = line(&header);
    for row in &rows {
        out.push_str(&line(row));
    }
    out
}

/// [`table`] streamed: `row(k, cells)` fills the cells of row `k` (called twice per row,
/// once to measure the columns and once to write), so a table of millions of rows never
/// exists in memory as text.
pub fn table_to(
    w: &mut dyn std::io::Write,
    header: &[&str],
    n_rows: usize,
    row: &dyn Fn(usize, &mut Vec<String>),
) -> std::io::Result<()> {
    let mut widths: Vec<usize> = header.iter().map(|h| fit(h).chars().count()).collect();
    let mut cells = Vec::new();
    for k in 0..n_rows {
        cells.clear();
        row(k, &mut cells);
        for (w, cell) in widths.iter_mut().zip(&cells) {
            *w = (*w).max(fit(cell).chars().count());
        }
    }
    let mut line = String::new();
    let mut emit = |cells: &mut dyn Iterator<Item = Cow<'_, str>>,
                    w: &mut dyn std::io::Write|
     -> std::io::Result<()> {
        line.clear();
        let cells: Vec<Cow<str>> = cells.collect();
        for (k, (cell, width)) in cells.iter().zip(&widths).enumerate() {
            line.push_str(cell);
            if k + 1 < cells.len() {
                let n = width.saturating_sub(cell.chars().count()) + 2;
                line.extend(std::iter::repeat_n(' ', n));
            }
        }
        line.truncate(line.trim_end().len());
        line.push('\n');
        w.write_all(line.as_bytes())
    };
    emit(&mut header.iter().map(|h| fit(h)), w)?;
    for k in 0..n_rows {
        cells.clear();
        row(k, &mut cells);
        emit(&mut cells.iter().map(|c| fit(c)), w)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_streamed_table_is_the_table() {
        let rows: Vec<Vec<String>> = (0..30)
            .map(|k| vec![format!("{}", k * k * k), "x".repeat(k % 7), format!("r{k}")])
            .collect();
        let mut streamed = Vec::new();
        table_to(&mut streamed, &["a", "bb", "c"], rows.len(), &|k, cells| {
            cells.extend(rows[k].iter().cloned())
        })
        .unwrap();
        assert_eq!(
            String::from_utf8(streamed).unwrap(),
            table(&["a", "bb", "c"], &rows, 0)
        );
    }

    #[test]
    fn push_exp_writes_what_the_standard_library_writes() {
        let mut buf = zmij::Buffer::new();
        // The same notation and the same (shortest) number of digits as the standard
        // library, reading back as exactly `x`. The last digit may differ where the value
        // lies exactly halfway between two shortest candidates (1658206780088562.25
        // prints as `1.6582067800885622e15` here, `...623e15` there): both read back as
        // `x`.
        let mut same = 0usize;
        let mut check = |x: f64| {
            let mut bytes = Vec::new();
            push_exp(&mut bytes, x, &mut buf);
            let ours = String::from_utf8(bytes).unwrap();
            let std = format!("{x:e}");
            if ours == std {
                same += 1;
                return;
            }
            let back: f64 = ours.parse().unwrap();
            assert_eq!(
                back.to_bits(),
                x.to_bits(),
                "{ours} does not read back as {std}"
            );
            assert_eq!(ours.len(), std.len(), "{ours} vs {std}");
            assert_eq!(
                ours.split_once('e').unwrap().1,
                std.split_once('e').unwrap().1
            );
        };
        for x in [
            0.0,
            -0.0,
            0.1,
            1.5,
            100.0,
            1e-7,
            1e15,
            1e16,
            1e21,
            1e22,
            5e-324,
            -5e-324,
            2.2250738585072014e-308,
            1.7976931348623157e308,
            -1.7976931348623157e308,
            123.456,
            1e23_f64.next_down(),
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1.0 / 3.0,
            -20.0 * 1e-17f64.log10(),
        ] {
            check(x);
        }
        // Random bit patterns (every exponent), and values of a sweep's magnitudes.
        let mut state = 0x9e3779b97f4a7c15u64;
        for _ in 0..200_000 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            check(f64::from_bits(state));
            check((state >> 11) as f64 / (1u64 << 53) as f64 * 1e3);
        }
        // Ties are rare.
        assert!(same > 399_000, "{same} of 400,022 identical");
    }

    #[test]
    fn long_cells_are_cut_and_the_columns_stay_aligned() {
        let long = "m".repeat(70_000);
        let rows = vec![
            vec!["1".to_string(), long.clone(), "x".to_string()],
            vec!["22".to_string(), "ü".repeat(64), "y".to_string()],
        ];
        let text = table(&["a", "name", long.as_str()], &rows, 2);
        let lines: Vec<&str> = text.lines().collect();
        let cut = format!("{}…", "m".repeat(63));
        assert_eq!(lines[0], format!("  a   name{}  {cut}", " ".repeat(60)));
        assert_eq!(lines[1], format!("  1   {cut}  x"));
        // 64 characters fit whole.
        assert_eq!(lines[2], format!("  22  {}  y", "ü".repeat(64)));
    }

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
