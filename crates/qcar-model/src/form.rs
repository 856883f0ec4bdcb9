//! Linear forms over the model's coordinates: `alpha*body - (alpha-1)*base`.
//!
//! Architecture invariant: no operation leaves a zero term (a lever of ratio 1 is
//! `d = load`, never `load + 0*base`).

use smallvec::SmallVec;

/// The terms of a form: two inline (an element between two coordinates, the common
/// case, costs no allocation of its own), more on the heap.
pub type Terms = SmallVec<[(usize, f64); 2]>;

/// A sparse linear combination `sum c_i x_i`, terms sorted by coordinate index with no
/// repeats and no zero coefficients.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LinearForm {
    pub terms: Terms,
}

impl LinearForm {
    pub fn coordinate(index: usize) -> Self {
        LinearForm {
            terms: smallvec::smallvec![(index, 1.0)],
        }
    }

    pub fn is_zero(&self) -> bool {
        self.terms.is_empty()
    }

    pub fn scale(&self, factor: f64) -> LinearForm {
        let mut out = LinearForm {
            terms: self.terms.iter().map(|&(i, c)| (i, c * factor)).collect(),
        };
        out.terms.retain(|&mut (_, c)| c != 0.0);
        out
    }

    /// `self + factor * other`.
    pub fn add_scaled(&self, other: &LinearForm, factor: f64) -> LinearForm {
        let (a, b) = (&self.terms, &other.terms);
        let mut terms = Terms::with_capacity(a.len() + b.len());
        let (mut i, mut j) = (0, 0);
        while i < a.len() || j < b.len() {
            let take_a = j >= b.len() || (i < a.len() && a[i].0 < b[j].0);
            let take_b = i >= a.len() || (j < b.len() && b[j].0 < a[i].0);
            if take_a {
                terms.push(a[i]);
                i += 1;
            } else if take_b {
                let c = factor * b[j].1;
                if c != 0.0 {
                    terms.push((b[j].0, c));
                }
                j += 1;
            } else {
                let c = a[i].1 + factor * b[j].1;
                if c != 0.0 {
                    terms.push((a[i].0, c));
                }
                i += 1;
                j += 1;
            }
        }
        LinearForm { terms }
    }

    pub fn coefficient(&self, index: usize) -> f64 {
        self.terms
            .binary_search_by_key(&index, |&(i, _)| i)
            .map_or(0.0, |k| self.terms[k].1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn add_merges_and_cancels() {
        let a = LinearForm {
            terms: smallvec::smallvec![(0, 1.0), (2, 3.0)],
        };
        let b = LinearForm {
            terms: smallvec::smallvec![(1, 1.0), (2, 1.5)],
        };
        assert_eq!(
            a.add_scaled(&b, -2.0).terms.as_slice(),
            [(0, 1.0), (1, -2.0)]
        );
        assert!(a.add_scaled(&a, -1.0).is_zero());
        // A zero factor adds no zero terms (a lever of ratio 1 is `d = load`).
        assert_eq!(a.add_scaled(&b, 0.0).terms, a.terms);
        assert_eq!(a.coefficient(2), 3.0);
        assert_eq!(a.coefficient(1), 0.0);
    }
}
