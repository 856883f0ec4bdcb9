//! Frequencies and bands on the command line: a bare number is Hz, or a number with a
//! unit: `150`, `150Hz`, `"150 Hz"`, `0.15kHz`, `942.5rad/s`, `9000rpm`.

use std::f64::consts::TAU;

/// Units a command-line frequency may carry, with their value in Hz.
const UNITS: &[(&str, f64)] = &[
    ("Hz", 1.0),
    ("mHz", 1e-3),
    ("kHz", 1e3),
    ("MHz", 1e6),
    ("rad/s", 1.0 / TAU),
    ("rpm", 1.0 / 60.0),
];

/// A frequency in Hz; finite and not negative (0 Hz is the static response).
pub fn parse_hz(text: &str) -> Result<f64, String> {
    let (value, unit) = split_unit(text)?;
    let hz = match unit {
        None => value,
        Some(unit) => value * unit_hz(unit)?,
    };
    if !(hz.is_finite() && hz >= 0.0) {
        return Err(format!("`{}`: a frequency cannot be negative", text.trim()));
    }
    Ok(hz)
}

/// A band `LO..HI`, each end a frequency; a unit written only on `HI` applies to both
/// (`100..250Hz`, `0.1..1kHz`).
pub fn parse_band_hz(text: &str) -> Result<(f64, f64), String> {
    let Some((lo, hi)) = text.split_once("..") else {
        return Err(format!(
            "`{}`: expected a band LO..HI, e.g. 100..250Hz",
            text.trim()
        ));
    };
    let (hi_value, hi_unit) = split_unit(hi)?;
    let (lo_value, lo_unit) = split_unit(lo)?;
    let scale = |unit: Option<&str>| unit.or(hi_unit).map_or(Ok(1.0), unit_hz);
    let (lo_hz, hi_hz) = (lo_value * scale(lo_unit)?, hi_value * scale(hi_unit)?);
    if !(lo_hz.is_finite() && hi_hz.is_finite() && lo_hz >= 0.0 && hi_hz > lo_hz) {
        return Err(format!("`{}`: a band needs 0 <= LO < HI", text.trim()));
    }
    Ok((lo_hz, hi_hz))
}

fn split_unit(text: &str) -> Result<(f64, Option<&str>), String> {
    let t = text.trim();
    let end = t
        .char_indices()
        .find(|&(i, c)| {
            !(c.is_ascii_digit()
                || c == '.'
                || c == '+'
                || c == '-'
                || ((c == 'e' || c == 'E') && next_is_exponent(&t[i + 1..])))
        })
        .map_or(t.len(), |(i, _)| i);
    let (number, unit) = t.split_at(end);
    let value: f64 = number.parse().map_err(|_| {
        format!("`{t}`: expected a frequency such as 150, 150Hz, \"150 Hz\" or 0.15kHz")
    })?;
    let unit = unit.trim();
    Ok((value, (!unit.is_empty()).then_some(unit)))
}

fn next_is_exponent(rest: &str) -> bool {
    let mut chars = rest.chars();
    match chars.next() {
        Some(c) if c.is_ascii_digit() => true,
        Some('+' | '-') => chars.next().is_some_and(|c| c.is_ascii_digit()),
        _ => false,
    }
}

fn unit_hz(unit: &str) -> Result<f64, String> {
    if let Some(&(_, scale)) = UNITS.iter().find(|(u, _)| *u == unit) {
        return Ok(scale);
    }
    // Forgive the case of `hz`, but not `mhz`, which could be milli or mega.
    if unit.eq_ignore_ascii_case("hz") {
        return Ok(1.0);
    }
    if unit.eq_ignore_ascii_case("khz") {
        return Ok(1e3);
    }
    let known: Vec<&str> = UNITS.iter().map(|(u, _)| *u).collect();
    Err(format!(
        "unknown frequency unit `{unit}` (use one of {})",
        known.join(", ")
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_spelling_of_150_hz() {
        for text in [
            "150", "150Hz", "150 Hz", " 150 Hz ", "0.15kHz", "1.5e2", "1.5e2Hz", "150hz",
        ] {
            assert_eq!(parse_hz(text), Ok(150.0), "{text}");
        }
        assert!((parse_hz("942.477796rad/s").unwrap() - 150.0).abs() < 1e-6);
        assert_eq!(parse_hz("9000rpm"), Ok(150.0));
        assert_eq!(parse_hz("2 MHz"), Ok(2e6));
    }

    #[test]
    fn bad_frequencies_say_why() {
        assert!(
            parse_hz("abc")
                .unwrap_err()
                .contains("expected a frequency")
        );
        assert!(
            parse_hz("150 N")
                .unwrap_err()
                .contains("unknown frequency unit `N`")
        );
        assert!(parse_hz("-3 Hz").unwrap_err().contains("negative"));
        assert_eq!(parse_hz("0"), Ok(0.0));
    }

    #[test]
    fn bands() {
        assert_eq!(parse_band_hz("100..250Hz"), Ok((100.0, 250.0)));
        assert_eq!(parse_band_hz("0.1..1kHz"), Ok((100.0, 1000.0)));
        assert_eq!(parse_band_hz("500Hz..1kHz"), Ok((500.0, 1000.0)));
        assert_eq!(parse_band_hz("0..20"), Ok((0.0, 20.0)));
        assert!(parse_band_hz("20..10").is_err());
        assert!(parse_band_hz("20").is_err());
    }
}
