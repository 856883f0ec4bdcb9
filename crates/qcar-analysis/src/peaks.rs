//! Resonance peaks and antiresonance notches of a sampled magnitude curve.

/// Whether an extremum is a peak (local maximum of |T|) or a notch (local minimum).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExtremumKind {
    Peak,
    Notch,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extremum {
    pub kind: ExtremumKind,
    pub frequency_hz: f64,
    pub magnitude: f64,
}

impl Extremum {
    pub fn db(&self) -> f64 {
        20.0 * self.magnitude.log10()
    }
}

/// Local maxima and minima of `magnitude` over the grid, each refined by a parabola
/// through the three samples around it in (log f, log |T|). Grid ends are not extrema.
pub fn find_extrema(frequency_hz: &[f64], magnitude: &[f64]) -> Vec<Extremum> {
    let n = frequency_hz.len().min(magnitude.len());
    let mut out = Vec::new();
    for i in 1..n.saturating_sub(1) {
        let (a, b, c) = (magnitude[i - 1], magnitude[i], magnitude[i + 1]);
        if !(a.is_finite() && b.is_finite() && c.is_finite()) || a <= 0.0 || c <= 0.0 || b <= 0.0 {
            continue;
        }
        let kind = if b > a && b >= c {
            ExtremumKind::Peak
        } else if b < a && b <= c {
            ExtremumKind::Notch
        } else {
            continue;
        };
        let (x0, x1, x2) = (
            frequency_hz[i - 1].ln(),
            frequency_hz[i].ln(),
            frequency_hz[i + 1].ln(),
        );
        let (y0, y1, y2) = (a.ln(), b.ln(), c.ln());
        let (x, y) = parabola_vertex((x0, y0), (x1, y1), (x2, y2)).unwrap_or((x1, y1));
        out.push(Extremum {
            kind,
            frequency_hz: x.exp(),
            magnitude: y.exp(),
        });
    }
    out
}

fn parabola_vertex(p0: (f64, f64), p1: (f64, f64), p2: (f64, f64)) -> Option<(f64, f64)> {
    let d1 = (p1.1 - p0.1) / (p1.0 - p0.0);
    let d2 = (p2.1 - p1.1) / (p2.0 - p1.0);
    let a = (d2 - d1) / (p2.0 - p0.0);
    if a == 0.0 || !a.is_finite() {
        return None;
    }
    let b = d1 - a * (p0.0 + p1.0);
    let x = -b / (2.0 * a);
    if x < p0.0 || x > p2.0 {
        return None;
    }
    let y = p1.1 + d1 * (x - p1.0) + a * (x - p0.0) * (x - p1.0);
    Some((x, y))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_a_peak_between_samples() {
        // |T| = 1/|1 - r^2 + 0.1 i r| peaks at r ~ 1.
        let f: Vec<f64> = (0..200).map(|i| 0.5 + i as f64 * 0.01).collect();
        let m: Vec<f64> = f
            .iter()
            .map(|r| 1.0 / ((1.0 - r * r).powi(2) + (0.1 * r).powi(2)).sqrt())
            .collect();
        let peaks = find_extrema(&f, &m);
        assert_eq!(peaks.len(), 1);
        assert_eq!(peaks[0].kind, ExtremumKind::Peak);
        assert!(
            (peaks[0].frequency_hz - 0.9975).abs() < 2e-3,
            "{:?}",
            peaks[0]
        );
    }
}
