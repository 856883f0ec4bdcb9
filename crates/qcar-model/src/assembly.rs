//! Sparse assembly of `M`, `C`, `K`: every element adds `coefficient * d d^T`.
//!
//! Architecture invariant: the one rule `coefficient * d d^T`; no element kind is special
//! here beyond the matrix the kind table gives it.

use crate::model::{Element, Matrices, MatrixKind};
use faer::c64;
use faer::sparse::{SparseColMat, SymbolicSparseColMat};

/// Assembles the three matrices over `n` coordinates, straight into compressed columns.
///
/// Written by hand rather than through faer's `try_new_from_triplets` because that needs
/// the whole triplet list (24-32 bytes an entry) and then builds an argsort and the
/// matrix beside it: at a million elements that was 280 MB and half a second more than
/// this. Here the elements are read twice, once to count each column's entries and once
/// to write them in place (row index and value, in element order), then each column is
/// sorted by row (stably, so duplicates are summed in element order, as faer's triplet
/// constructor sums them) and its duplicates summed in place. The work arrays are the
/// result's own, so the peak is the raw entries once.
///
/// `c_i * c_j` is formed first, so entries `(i, j)` and `(j, i)` are bit-for-bit equal
/// and the matrices exactly symmetric.
pub fn assemble(n: usize, elements: &[Element]) -> Matrices {
    let mut mass = Columns::new(n);
    let mut damping = Columns::new(n);
    let mut stiffness = Columns::new(n);
    for e in elements {
        let len = e.form.terms.len();
        let cols = match e.kind.matrix() {
            MatrixKind::Mass => &mut mass,
            MatrixKind::Damping => &mut damping,
            MatrixKind::Stiffness => &mut stiffness,
        };
        for &(j, _) in &e.form.terms {
            cols.count(j, len);
        }
    }
    let mut mass = mass.start::<f64>();
    let mut damping = damping.start::<f64>();
    let mut stiffness = stiffness.start::<c64>();
    for e in elements {
        let terms = &e.form.terms;
        match e.kind.matrix() {
            MatrixKind::Mass => mass.outer(terms, |v| e.coefficient * v),
            MatrixKind::Damping => damping.outer(terms, |v| e.coefficient * v),
            MatrixKind::Stiffness => stiffness.outer(terms, |v| {
                let v = e.coefficient * v;
                c64::new(v, v * e.loss)
            }),
        }
    }
    Matrices {
        mass: mass.finish(),
        damping: damping.finish(),
        stiffness: stiffness.finish(),
    }
}

/// The first pass: how many raw entries each column gets (`ptr[j + 1]`).
struct Columns {
    n: usize,
    ptr: Vec<usize>,
}

impl Columns {
    fn new(n: usize) -> Self {
        Columns {
            n,
            ptr: vec![0; n + 1],
        }
    }

    fn count(&mut self, col: usize, entries: usize) {
        self.ptr[col + 1] += entries;
    }

    /// Column starts from the counts, and room for every raw entry.
    fn start<T: Copy + Default>(mut self) -> Filling<T> {
        for j in 0..self.n {
            self.ptr[j + 1] += self.ptr[j];
        }
        let raw = self.ptr[self.n];
        Filling {
            next: self.ptr[..self.n].to_vec(),
            ptr: self.ptr,
            rows: vec![0; raw],
            vals: vec![T::default(); raw],
            n: self.n,
        }
    }
}

/// The second pass: raw entries written at each column's cursor.
struct Filling<T> {
    n: usize,
    ptr: Vec<usize>,
    next: Vec<usize>,
    rows: Vec<usize>,
    vals: Vec<T>,
}

impl<T: Copy + std::ops::Add<Output = T>> Filling<T> {
    /// `value(c_i * c_j)` at `(i, j)` for every pair of terms.
    fn outer(&mut self, terms: &[(usize, f64)], value: impl Fn(f64) -> T) {
        for &(j, cj) in terms {
            let at = self.next[j];
            for (k, &(i, ci)) in terms.iter().enumerate() {
                self.rows[at + k] = i;
                self.vals[at + k] = value(ci * cj);
            }
            self.next[j] = at + terms.len();
        }
    }

    /// Sorts each column by row and sums its duplicates, compacting in place.
    fn finish(self) -> SparseColMat<usize, T> {
        let Filling {
            n,
            mut ptr,
            next,
            mut rows,
            mut vals,
        } = self;
        drop(next);
        let mut scratch: Vec<(usize, T)> = Vec::new();
        let mut write = 0;
        for j in 0..n {
            let (start, end) = (ptr[j], ptr[j + 1]);
            ptr[j] = write;
            scratch.clear();
            scratch.extend((start..end).map(|k| (rows[k], vals[k])));
            // Stable: entries of one (i, j) keep element order, and are summed in it.
            scratch.sort_by_key(|&(i, _)| i);
            let mut last = usize::MAX;
            for &(i, v) in &scratch {
                if i == last {
                    vals[write - 1] = vals[write - 1] + v;
                } else {
                    rows[write] = i;
                    vals[write] = v;
                    write += 1;
                    last = i;
                }
            }
        }
        ptr[n] = write;
        rows.truncate(write);
        rows.shrink_to_fit();
        vals.truncate(write);
        vals.shrink_to_fit();
        let symbolic = SymbolicSparseColMat::new_checked(n, n, ptr, None, rows);
        SparseColMat::new(symbolic, vals)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::form::LinearForm;
    use crate::model::ElementKind;
    use crate::units::Exps;
    use faer::sparse::Triplet;

    /// The assembly this module replaced: every entry a triplet, summed by faer.
    fn by_triplets(n: usize, elements: &[Element]) -> Matrices {
        let (mut m, mut c, mut k) = (Vec::new(), Vec::new(), Vec::new());
        for e in elements {
            for &(i, ci) in &e.form.terms {
                for &(j, cj) in &e.form.terms {
                    let v = e.coefficient * (ci * cj);
                    match e.kind.matrix() {
                        MatrixKind::Mass => m.push(Triplet::new(i, j, v)),
                        MatrixKind::Damping => c.push(Triplet::new(i, j, v)),
                        MatrixKind::Stiffness => {
                            k.push(Triplet::new(i, j, c64::new(v, v * e.loss)))
                        }
                    }
                }
            }
        }
        Matrices {
            mass: SparseColMat::try_new_from_triplets(n, n, &m).unwrap(),
            damping: SparseColMat::try_new_from_triplets(n, n, &c).unwrap(),
            stiffness: SparseColMat::try_new_from_triplets(n, n, &k).unwrap(),
        }
    }

    /// The dense sum of `coefficient * d d^T`, entry by entry, in element order.
    fn dense(n: usize, elements: &[Element], kind: MatrixKind) -> Vec<Vec<c64>> {
        let mut a = vec![vec![c64::new(0.0, 0.0); n]; n];
        for e in elements.iter().filter(|e| e.kind.matrix() == kind) {
            for &(i, ci) in &e.form.terms {
                for &(j, cj) in &e.form.terms {
                    let v = e.coefficient * (ci * cj);
                    a[i][j] += c64::new(v, v * e.loss);
                }
            }
        }
        a
    }

    fn entries<T: Copy>(a: &SparseColMat<usize, T>) -> Vec<(usize, usize, T)> {
        let (sym, vals) = a.parts();
        let mut out = Vec::new();
        for j in 0..a.ncols() {
            let range = sym.col_ptr()[j]..sym.col_ptr()[j + 1];
            for k in range {
                out.push((sym.row_idx()[k], j, vals[k]));
            }
        }
        out
    }

    /// A small deterministic generator (the tests must not depend on a crate's RNG).
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> u64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            self.0 >> 33
        }
        fn below(&mut self, n: usize) -> usize {
            (self.next() % n as u64) as usize
        }
        fn unit(&mut self) -> f64 {
            self.next() as f64 / (1u64 << 31) as f64
        }
    }

    fn random_model(seed: u64, n: usize, count: usize) -> Vec<Element> {
        let mut r = Lcg(seed);
        let kinds = [
            ElementKind::Mass,
            ElementKind::Spring,
            ElementKind::Damper,
            ElementKind::Inerter,
            ElementKind::Lever,
        ];
        (0..count)
            .map(|e| {
                let kind = kinds[r.below(kinds.len())];
                // One to four distinct coordinates, sorted, as a `LinearForm` keeps them;
                // a few hubs so that some columns collect many duplicates.
                let mut idx: Vec<usize> = (0..1 + r.below(4))
                    .map(|_| {
                        if r.below(4) == 0 {
                            r.below(3)
                        } else {
                            r.below(n)
                        }
                    })
                    .collect();
                idx.sort_unstable();
                idx.dedup();
                let terms = idx
                    .into_iter()
                    .map(|i| {
                        (
                            i,
                            if r.below(2) == 0 {
                                1.0
                            } else {
                                4.0 * r.unit() - 2.0
                            },
                        )
                    })
                    .collect();
                Element {
                    name: format!("e{e}"),
                    kind,
                    coefficient: 1e3 * r.unit() + 1e-3,
                    loss: if kind == ElementKind::Spring {
                        0.1 * r.unit()
                    } else {
                        0.0
                    },
                    form: LinearForm { terms },
                    form_dim: Exps::LENGTH,
                    span: Default::default(),
                }
            })
            .collect()
    }

    #[test]
    fn the_columns_equal_faer_triplets_and_the_dense_sum_on_random_models() {
        for seed in 0..40u64 {
            let n = 1 + (seed as usize * 7) % 60;
            let elements = random_model(seed, n, 5 * n);
            let got = assemble(n, &elements);
            let old = by_triplets(n, &elements);
            // The same pattern, sorted and without duplicates, as faer builds it, and the
            // same values (faer's unstable sort may sum a long column's duplicates in
            // another order: equal to rounding).
            let same = |a: Vec<(usize, usize, c64)>, b: Vec<(usize, usize, c64)>| {
                assert_eq!(a.len(), b.len(), "seed {seed}");
                for (x, y) in a.iter().zip(&b) {
                    assert_eq!((x.0, x.1), (y.0, y.1), "seed {seed}");
                    assert!((x.2 - y.2).norm() <= 1e-13 * y.2.norm(), "seed {seed}");
                }
            };
            let real = |a: &SparseColMat<usize, f64>| {
                entries(a)
                    .into_iter()
                    .map(|(i, j, v)| (i, j, c64::new(v, 0.0)))
                    .collect::<Vec<_>>()
            };
            same(real(&got.mass), real(&old.mass));
            same(real(&got.damping), real(&old.damping));
            same(entries(&got.stiffness), entries(&old.stiffness));
            for (kind, a) in [
                (MatrixKind::Mass, real(&got.mass)),
                (MatrixKind::Damping, real(&got.damping)),
                (MatrixKind::Stiffness, entries(&got.stiffness)),
            ] {
                let d = dense(n, &elements, kind);
                let mut seen = vec![vec![false; n]; n];
                for (i, j, v) in a {
                    assert!(!seen[i][j], "seed {seed}: ({i}, {j}) twice");
                    seen[i][j] = true;
                    assert_eq!(v, d[i][j], "seed {seed} {kind:?} ({i}, {j})");
                    // Exactly symmetric.
                    assert_eq!(d[j][i], v, "seed {seed} {kind:?} ({j}, {i})");
                }
                // Every entry the elements touch is stored (it may sum to zero).
                for e in elements.iter().filter(|e| e.kind.matrix() == kind) {
                    for &(i, _) in &e.form.terms {
                        for &(j, _) in &e.form.terms {
                            assert!(seen[i][j], "seed {seed}: ({i}, {j}) missing");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn no_elements_and_no_coordinates_give_empty_matrices() {
        for n in [0, 3] {
            let m = assemble(n, &[]);
            assert_eq!(m.mass.nrows(), n);
            assert_eq!(m.stiffness.ncols(), n);
            assert_eq!(m.damping.row_idx().len(), 0);
        }
    }
}
