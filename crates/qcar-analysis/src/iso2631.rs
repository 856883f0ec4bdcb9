//! ISO 2631-1:1997 whole-body vibration: the frequency weightings of Annex A as exact
//! analogue transfer functions, and the comfort reactions of Annex C.
//!
//! Every weighting is the product of
//!
//! - band limiting, a 2nd-order Butterworth high-pass at `f1` and low-pass at `f2`
//!   (`Q1 = Q2 = 1/sqrt(2)`):
//!   `H_h(s) = s^2 / (s^2 + s w1/Q1 + w1^2)`, `H_l(s) = 1 / (1 + s/(Q2 w2) + s^2/w2^2)`;
//! - the acceleration-velocity transition
//!   `H_t(s) = (1 + s/w3) / (1 + s/(Q4 w4) + s^2/w4^2)`;
//! - for `Wk` only, the upward step
//!   `H_s(s) = (1 + s/(Q5 w5) + s^2/w5^2) / (1 + s/(Q6 w6) + s^2/w6^2) * (w5/w6)^2`,
//!   which rises from `(w5/w6)^2` (about 0.5) at low frequency to 1 at high frequency;
//!
//! with `w_i = 2 pi f_i` and `s = i 2 pi f`. The parameters (Hz):
//!
//! | weighting | f1  | f2  | f3   | f4   | Q4   | f5   | Q5   | f6   | Q6   |
//! |-----------|-----|-----|------|------|------|------|------|------|------|
//! | `Wk`      | 0.4 | 100 | 12.5 | 12.5 | 0.63 | 2.37 | 0.91 | 3.35 | 0.91 |
//! | `Wd`      | 0.4 | 100 | 2.0  | 2.0  | 0.63 | -    | -    | -    | -    |
//! | `Wc`      | 0.4 | 100 | 8.0  | 8.0  | 0.63 | -    | -    | -    | -    |
//! | `We`      | 0.4 | 100 | 1.0  | 1.0  | 0.63 | -    | -    | -    | -    |
//!
//! Sources for the form and the constants: ISO 2631-1:1997 Annex A (Table A.1), as
//! reproduced from ISO 8041 in the Larson Davis HVM200 reference manual, Table 3.1 and its
//! MATLAB listing (<https://www.easymanua.ls/larson-davis/hvm200/manual/686640?p=30>); the
//! same `Wd`/`Wc`/`We` band-limiting and transition parameters appear in a public BS 6841
//! implementation (`bs6841bandlimit.m`, PY 23/05/02). The weightings are checked in the
//! tests against the standard's tabulated factors (Tables 3 and 4).
//!
//! `Wk`: vertical (z) on the seat, standing or recumbent; `Wd`: horizontal (x, y);
//! `Wc`: seat-back x; `We`: rotational (all directions).

use faer::c64;
use std::f64::consts::{FRAC_1_SQRT_2, TAU};

/// An ISO 2631-1 frequency weighting.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Weighting {
    /// Vertical (z) acceleration: seat surface, standing, recumbent (except head).
    Wk,
    /// Horizontal (x, y) acceleration.
    Wd,
    /// Seat-back x acceleration (ISO 2631-1 Table 4).
    Wc,
    /// Rotational acceleration, all directions (ISO 2631-1 Table 4).
    We,
}

/// The parameters of one weighting (Hz, and the dimensionless Qs).
struct Parameters {
    f1: f64,
    f2: f64,
    f3: f64,
    f4: f64,
    q4: f64,
    /// The upward step `(f5, Q5, f6, Q6)`, if any.
    step: Option<(f64, f64, f64, f64)>,
}

/// Band-limiting high-pass corner `f1` (Hz), every weighting here.
const F1: f64 = 0.4;
/// Band-limiting low-pass corner `f2` (Hz), every weighting here.
const F2: f64 = 100.0;
/// `Q1 = Q2`: Butterworth.
const Q_BAND: f64 = FRAC_1_SQRT_2;

impl Weighting {
    /// Every weighting, in the order `Wk`, `Wd`, `Wc`, `We`.
    pub const ALL: [Weighting; 4] = [Weighting::Wk, Weighting::Wd, Weighting::Wc, Weighting::We];

    /// `"Wk"`, `"Wd"`, `"Wc"` or `"We"`.
    pub fn name(self) -> &'static str {
        match self {
            Weighting::Wk => "Wk",
            Weighting::Wd => "Wd",
            Weighting::Wc => "Wc",
            Weighting::We => "We",
        }
    }

    /// The weighting a name means, in any case (`"wk"`, `"Wk"`, `"WK"`, ...); no
    /// surrounding spaces.
    pub fn parse(s: &str) -> Option<Weighting> {
        Weighting::ALL
            .into_iter()
            .find(|w| w.name().eq_ignore_ascii_case(s))
    }

    fn parameters(self) -> Parameters {
        let transition = |f: f64| Parameters {
            f1: F1,
            f2: F2,
            f3: f,
            f4: f,
            q4: 0.63,
            step: None,
        };
        match self {
            Weighting::Wk => Parameters {
                step: Some((2.37, 0.91, 3.35, 0.91)),
                ..transition(12.5)
            },
            Weighting::Wd => transition(2.0),
            Weighting::Wc => transition(8.0),
            Weighting::We => transition(1.0),
        }
    }

    /// The complex weighting `H(i 2 pi f)` at `f` Hz (`f >= 0`; a negative `f` gives the
    /// conjugate of `H` at `|f|`). `H(0) = 0`.
    pub fn response(self, frequency_hz: f64) -> c64 {
        let p = self.parameters();
        let s = c64::new(0.0, TAU * frequency_hz);
        let one = c64::new(1.0, 0.0);
        let (w1, w2) = (TAU * p.f1, TAU * p.f2);
        let high_pass = s * s / (s * s + s * (w1 / Q_BAND) + w1 * w1);
        let low_pass = one / (one + s / (Q_BAND * w2) + s * s / (w2 * w2));
        let (w3, w4) = (TAU * p.f3, TAU * p.f4);
        let transition = (one + s / w3) / (one + s / (p.q4 * w4) + s * s / (w4 * w4));
        let step = match p.step {
            None => one,
            Some((f5, q5, f6, q6)) => {
                let (w5, w6) = (TAU * f5, TAU * f6);
                (one + s / (q5 * w5) + s * s / (w5 * w5))
                    / (one + s / (q6 * w6) + s * s / (w6 * w6))
                    * ((w5 / w6) * (w5 / w6))
            }
        };
        high_pass * low_pass * transition * step
    }

    /// `|H|` at `f` Hz.
    pub fn gain(self, frequency_hz: f64) -> f64 {
        self.response(frequency_hz).norm()
    }
}

/// The comfort reactions of ISO 2631-1 Annex C (C.2.3), m/s^2, as `(lower, upper, reaction)`.
/// The standard's ranges overlap; "less than 0.315" and "greater than 2" are open at their
/// stated end, the ranges "x to y" closed at both ends.
const COMFORT: [(f64, f64, &str); 6] = [
    (f64::NEG_INFINITY, 0.315, "not uncomfortable"),
    (0.315, 0.63, "a little uncomfortable"),
    (0.5, 1.0, "fairly uncomfortable"),
    (0.8, 1.6, "uncomfortable"),
    (1.25, 2.5, "very uncomfortable"),
    (2.0, f64::INFINITY, "extremely uncomfortable"),
];

/// The ISO 2631-1 Annex C comfort reaction to a weighted RMS acceleration `a_w` (m/s^2):
///
/// | `a_w` (m/s^2)      | returned                                           |
/// |--------------------|----------------------------------------------------|
/// | < 0.315            | "not uncomfortable"                                |
/// | 0.315 to < 0.5     | "a little uncomfortable"                           |
/// | 0.5 to 0.63        | "a little uncomfortable to fairly uncomfortable"   |
/// | > 0.63 to < 0.8    | "fairly uncomfortable"                             |
/// | 0.8 to 1           | "fairly uncomfortable to uncomfortable"            |
/// | > 1 to < 1.25      | "uncomfortable"                                    |
/// | 1.25 to 1.6        | "uncomfortable to very uncomfortable"              |
/// | > 1.6 to 2         | "very uncomfortable"                               |
/// | > 2 to 2.5         | "very uncomfortable to extremely uncomfortable"    |
/// | > 2.5              | "extremely uncomfortable"                          |
///
/// The standard's bands overlap and a value in an overlap is in both: the result names
/// every band `a_w` lies in, the milder first, joined by " to " (no value lies in more than
/// two). The standard's "less than 0.315" and "greater than 2" exclude their end; its
/// ranges "x to y" include both ends. A NaN or negative `a_w` (not an RMS) gives
/// "undefined".
pub fn comfort_reaction(a_w: f64) -> &'static str {
    if a_w.is_nan() || a_w < 0.0 {
        return "undefined";
    }
    let last = COMFORT.len() - 1;
    let inside = |i: usize| {
        let (lo, hi, _) = COMFORT[i];
        let above = if i == last { a_w > lo } else { a_w >= lo };
        let below = if i == 0 { a_w < hi } else { a_w <= hi };
        above && below
    };
    let first = (0..COMFORT.len()).find(|&i| inside(i));
    match first {
        // Unreachable for a non-negative number: the bands cover [0, inf].
        None => "undefined",
        Some(i) if i < last && inside(i + 1) => match i {
            1 => "a little uncomfortable to fairly uncomfortable",
            2 => "fairly uncomfortable to uncomfortable",
            3 => "uncomfortable to very uncomfortable",
            _ => "very uncomfortable to extremely uncomfortable",
        },
        Some(i) => COMFORT[i].2,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The one-third-octave bands of ISO 2631-1 Tables 3 and 4, 0.1 Hz to 400 Hz, nominal
    /// frequencies (band numbers -10 to 26).
    const NOMINAL_HZ: [f64; 37] = [
        0.1, 0.125, 0.16, 0.2, 0.25, 0.315, 0.4, 0.5, 0.63, 0.8, 1.0, 1.25, 1.6, 2.0, 2.5, 3.15,
        4.0, 5.0, 6.3, 8.0, 10.0, 12.5, 16.0, 20.0, 25.0, 31.5, 40.0, 50.0, 63.0, 80.0, 100.0,
        125.0, 160.0, 200.0, 250.0, 315.0, 400.0,
    ];

    // ISO 2631-1:1997 Table 3 (Wk, Wd) and Table 4 (Wc, We), the weighting factors x 1000
    // as printed, transcribed identically in several public sources: the `wk`/`wd` lists
    // of an `overall_aw_value` Python script (0.1-400 Hz), an `ISO2631Analyzer` Python
    // class (Tables 3 and 4, 0.1-80 Hz) and a C# comfort calculator (`wk`/`wd`/`wc`,
    // 0.5-80 Hz), all public GitHub code. Written as text so that the precision of each
    // entry (its last printed digit) is known. The standard computed them at the
    // *nominal* band frequencies, not at the exact centres 10^(n/10): Wk is 48.6 at
    // 0.125 Hz and 49.3 at 10^(-0.9) = 0.1259 Hz, the table prints 48.6, and every entry
    // matches the nominal frequency.
    const TABLE_WK: [&str; 37] = [
        "31.2", "48.6", "79.0", "121", "182", "263", "352", "418", "459", "477", "482", "484",
        "494", "531", "631", "804", "967", "1039", "1054", "1036", "988", "902", "768", "636",
        "513", "405", "314", "246", "186", "132", "88.7", "54.0", "28.5", "15.2", "7.90", "3.98",
        "1.95",
    ];
    const TABLE_WD: [&str; 37] = [
        "62.4", "97.3", "158", "243", "365", "530", "713", "853", "944", "992", "1011", "1008",
        "968", "890", "776", "642", "512", "409", "323", "253", "212", "161", "125", "100", "80.0",
        "63.2", "49.4", "38.8", "29.5", "21.1", "14.1", "8.63", "4.55", "2.43", "1.26", "0.64",
        "0.31",
    ];
    const TABLE_WC: [&str; 30] = [
        "62.4", "97.2", "158", "243", "364", "527", "708", "843", "929", "972", "991", "1000",
        "1007", "1012", "1017", "1022", "1024", "1013", "974", "891", "776", "647", "512", "409",
        "325", "256", "199", "156", "118", "84.4",
    ];
    const TABLE_WE: [&str; 30] = [
        "62.5", "97.5", "159", "245", "368", "536", "723", "862", "939", "941", "880", "772",
        "632", "512", "409", "323", "253", "202", "160", "125", "100", "80.1", "62.5", "50.0",
        "39.9", "31.6", "24.7", "19.4", "14.8", "10.5",
    ];

    /// A table entry's value and the unit of its last printed digit.
    fn entry(text: &str) -> (f64, f64) {
        let value: f64 = text.parse().unwrap();
        let decimals = text.split_once('.').map_or(0, |(_, d)| d.len());
        (value, 10f64.powi(-(decimals as i32)))
    }

    /// `1000 |H|` agrees with each entry within half its last digit (its rounding) plus
    /// `slack` of that digit; `skip` lists bands checked elsewhere.
    fn check_table(w: Weighting, frequencies: &[f64], table: &[&str], slack: f64, skip: &[f64]) {
        assert_eq!(frequencies.len(), table.len());
        for (&f, &text) in frequencies.iter().zip(table) {
            if skip.contains(&f) {
                continue;
            }
            let (value, unit) = entry(text);
            let got = 1000.0 * w.gain(f);
            assert!(
                (got - value).abs() <= (0.5 + slack) * unit,
                "{} at {f} Hz: 1000 |H| = {got:.4}, table {text}",
                w.name()
            );
        }
    }

    #[test]
    fn wk_matches_table_3() {
        // Slack of a quarter digit: two entries sit just outside their rounding,
        // 1.25 Hz (484.55 printed 484) and 16 Hz (768.70 printed 768); the rest are within
        // half a digit.
        check_table(Weighting::Wk, &NOMINAL_HZ, &TABLE_WK, 0.25, &[]);
    }

    #[test]
    fn wd_matches_table_3() {
        check_table(Weighting::Wd, &NOMINAL_HZ, &TABLE_WD, 0.0, &[10.0]);
        // The printed 212 at 10 Hz is out of line with the transfer function (201.7) and
        // with its neighbours' trend (253 at 8 Hz, 161 at 12.5 Hz): taken as a misprint of
        // 202, the value a public table computed at the exact band centres also gives (see
        // `matches_exact_centre_table`).
        assert!((1000.0 * Weighting::Wd.gain(10.0) - 202.0).abs() <= 0.5);
    }

    #[test]
    fn wc_and_we_match_table_4() {
        check_table(Weighting::Wc, &NOMINAL_HZ[..30], &TABLE_WC, 0.0, &[]);
        check_table(Weighting::We, &NOMINAL_HZ[..30], &TABLE_WE, 0.0, &[]);
    }

    #[test]
    fn matches_exact_centre_table() {
        // A second, independent public table (`WK_TABLE` of an `iso_weighting.py`,
        // "ISO 2631-1 and VDI 2057", Wk and Wd 0.1-80 Hz) was computed at the exact band
        // centres 10^(n/10) Hz: it differs from Table 3 where the nominal and exact
        // frequencies differ (0.125 Hz: 49.3 vs 48.6) and agrees with these transfer
        // functions at the exact centres within its rounding.
        let exact: Vec<f64> = (-10..20).map(|n| 10f64.powf(f64::from(n) / 10.0)).collect();
        let wk = [
            "31.2", "49.3", "77.6", "121", "183", "264", "350", "419", "459", "477", "482", "485",
            "493", "531", "633", "807", "965", "1039", "1054", "1037", "988", "899", "774", "637",
            "510", "403", "316", "245", "186", "134",
        ];
        let wd = [
            "62.4", "98.7", "155", "242", "368", "533", "710", "854", "944", "991", "1011", "1007",
            "971", "891", "773", "640", "514", "408", "323", "255", "202", "160", "127", "100",
            "79.6", "63.0", "49.6", "38.7", "29.5", "21.3",
        ];
        check_table(Weighting::Wk, &exact, &wk, 0.0, &[]);
        check_table(Weighting::Wd, &exact, &wd, 0.0, &[]);
    }

    #[test]
    fn vanishes_at_dc_and_high_frequency() {
        for w in Weighting::ALL {
            assert_eq!(w.gain(0.0), 0.0, "{}", w.name());
            assert!(w.gain(1e-3) < 1e-4, "{}", w.name());
            assert!(w.gain(1e4) < 1e-5, "{}", w.name());
            // High-pass: 40 dB/decade at DC; low-pass and transition: 60 dB/decade above.
            let low = w.gain(1e-3) / w.gain(1e-2);
            assert!((low - 0.01).abs() < 1e-3, "{}: {low}", w.name());
            let high = w.gain(1e5) / w.gain(1e4);
            assert!((high - 1e-3).abs() < 1e-5, "{}: {high}", w.name());
        }
    }

    #[test]
    fn phase_is_continuous() {
        // A rational function without poles or zeros on the imaginary axis away from s = 0:
        // on a fine log grid the phase moves by little per step, and unwrapped it runs from
        // +pi (the high-pass's double zero) to -3 pi/2 (low-pass -pi, transition -pi/2).
        for w in Weighting::ALL {
            let steps = 4000;
            let f = |k: usize| 10f64.powf(-3.0 + 8.0 * k as f64 / steps as f64);
            let mut previous = w.response(f(0));
            let mut phase = previous.arg();
            assert!(
                (phase - std::f64::consts::PI).abs() < 0.01,
                "{}: {phase}",
                w.name()
            );
            for k in 1..=steps {
                let h = w.response(f(k));
                let step = (h / previous).arg();
                assert!(step.abs() < 0.05, "{} at {} Hz: {step}", w.name(), f(k));
                phase += step;
                previous = h;
            }
            let end = -1.5 * std::f64::consts::PI;
            assert!((phase - end).abs() < 0.01, "{}: {phase}", w.name());
        }
    }

    #[test]
    fn wk_is_flat_at_4_to_8_hz() {
        for k in 0..=60 {
            let f = 4.0 * 2f64.powf(f64::from(k) / 60.0);
            let g = Weighting::Wk.gain(f);
            assert!((g - 1.0).abs() < 0.06, "{f} Hz: {g}");
        }
        // Its maximum, 1.054 near 6.3 Hz; about 0.48 on the plateau at 1 Hz.
        assert!((Weighting::Wk.gain(6.3) - 1.054).abs() < 5e-4);
        assert!((Weighting::Wk.gain(1.0) - 0.482).abs() < 5e-4);
        // Wd is flat around 1 Hz instead.
        assert!((Weighting::Wd.gain(1.0) - 1.011).abs() < 5e-4);
    }

    #[test]
    fn names_round_trip() {
        for w in Weighting::ALL {
            assert_eq!(Weighting::parse(w.name()), Some(w));
            assert_eq!(Weighting::parse(&w.name().to_uppercase()), Some(w));
            assert_eq!(Weighting::parse(&w.name().to_lowercase()), Some(w));
        }
        assert_eq!(Weighting::parse("wK"), Some(Weighting::Wk));
        assert_eq!(Weighting::parse("Wx"), None);
        assert_eq!(Weighting::parse(" wk"), None);
        assert_eq!(Weighting::parse(""), None);
    }

    #[test]
    fn comfort_reactions() {
        let cases = [
            (0.0, "not uncomfortable"),
            (0.3149, "not uncomfortable"),
            (0.315, "a little uncomfortable"),
            (0.4, "a little uncomfortable"),
            (0.5, "a little uncomfortable to fairly uncomfortable"),
            (0.63, "a little uncomfortable to fairly uncomfortable"),
            (0.7, "fairly uncomfortable"),
            (0.8, "fairly uncomfortable to uncomfortable"),
            (1.0, "fairly uncomfortable to uncomfortable"),
            (1.1, "uncomfortable"),
            (1.25, "uncomfortable to very uncomfortable"),
            (1.6, "uncomfortable to very uncomfortable"),
            (1.8, "very uncomfortable"),
            (2.0, "very uncomfortable"),
            (2.2, "very uncomfortable to extremely uncomfortable"),
            (2.5, "very uncomfortable to extremely uncomfortable"),
            (2.51, "extremely uncomfortable"),
            (f64::INFINITY, "extremely uncomfortable"),
            (-1.0, "undefined"),
            (f64::NAN, "undefined"),
        ];
        for (a_w, expected) in cases {
            assert_eq!(comfort_reaction(a_w), expected, "a_w = {a_w}");
        }
    }
}
