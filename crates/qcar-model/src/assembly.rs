//! Sparse assembly of `M`, `C`, `K`: every element adds `coefficient * d d^T`.
//!
//! Architecture invariant: the one rule `coefficient * d d^T`; no element kind is special
//! here beyond the matrix the kind table gives it.

use crate::model::{Element, Matrices, MatrixKind};
use faer::c64;
use faer::sparse::{SparseColMat, Triplet};

/// Assembles the three matrices over `n` coordinates. Duplicate entries sum (faer's
/// triplet constructor does that), so each element just emits its outer product.
pub fn assemble(n: usize, elements: &[Element]) -> Matrices {
    let mut count = [0usize; 3];
    for element in elements {
        let slot = match element.kind.matrix() {
            MatrixKind::Mass => 0,
            MatrixKind::Damping => 1,
            MatrixKind::Stiffness => 2,
        };
        count[slot] += element.form.terms.len() * element.form.terms.len();
    }
    let mut mass = Vec::with_capacity(count[0]);
    let mut damping = Vec::with_capacity(count[1]);
    let mut stiffness = Vec::with_capacity(count[2]);
    for element in elements {
        for &(i, ci) in &element.form.terms {
            for &(j, cj) in &element.form.terms {
                // `ci * cj` first: multiplication commutes exactly, so the matrix is exactly symmetric.
                let v = element.coefficient * (ci * cj);
                match element.kind.matrix() {
                    MatrixKind::Mass => mass.push(Triplet::new(i, j, v)),
                    MatrixKind::Damping => damping.push(Triplet::new(i, j, v)),
                    MatrixKind::Stiffness => {
                        stiffness.push(Triplet::new(i, j, c64::new(v, v * element.loss)))
                    }
                }
            }
        }
    }
    Matrices {
        mass: SparseColMat::try_new_from_triplets(n, n, &mass).expect("indices are in range"),
        damping: SparseColMat::try_new_from_triplets(n, n, &damping).expect("indices are in range"),
        stiffness: SparseColMat::try_new_from_triplets(n, n, &stiffness)
            .expect("indices are in range"),
    }
}
