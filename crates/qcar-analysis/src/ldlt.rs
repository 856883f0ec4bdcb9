//! A supernodal `L D L^T` of a complex-symmetric sparse matrix (`A = A^T`, not Hermitian),
//! for `Z(w) = K + i w C - w^2 M`.
//!
//! The structure (fill-reducing order, supernodes, the row pattern of each supernode) is
//! faer's supernodal symbolic Cholesky under the cheaper, by predicted flops, of faer's AMD
//! ordering and a nested dissection (`ordering::nested_dissection`, tried above 2,000
//! columns: 1.5x fewer flops than AMD on a 300 x 300 grid), computed once per sweep.
//! The numeric factorisation is written here because faer's sparse `LDL^T` is for
//! Hermitian matrices (it conjugates the transposed factor and keeps a real `D`), which
//! `Z(w)` is not. It is left-looking over the supernodes: each supernode's dense panel
//! gathers its entries of `A`, subtracts the updates of the supernodes below it in the
//! elimination tree (dense products through faer's `matmul`, scattered into the panel),
//! then factors the panel in blocks (a small unblocked kernel per block of columns and a
//! faer `matmul` for the trailing update, triangular where the result is).
//!
//! There is no pivoting: a pivot small against its column (see [`PIVOT_TOLERANCE`])
//! stops the factorisation, and the caller takes its pivoting sparse LU for that
//! frequency instead.

use faer::linalg::matmul::triangular::{self, BlockStructure};
use faer::linalg::matmul::{self};
use faer::sparse::SymbolicSparseColMat;
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, SymbolicCholeskyRaw, SymmetricOrdering, factorize_symbolic_cholesky,
};
use faer::{Accum, Conj, MatMut, MatRef, Par, Side, c64};

/// A pivot below this fraction of the largest entry of its (updated) column is refused:
/// the multipliers of an unpivoted elimination would then grow past `1 / tolerance`
/// (sizes measured as `max(|re|, |im|)`, so past `sqrt(2) / tolerance` in modulus).
pub(crate) const PIVOT_TOLERANCE: f64 = 1e-6;

/// Columns of a panel factored by the unblocked kernel before one trailing `matmul`.
const BLOCK: usize = 48;

/// Below this many multiply-adds, an update is done by plain loops (a faer `matmul` call
/// costs more than it saves on a few hundred flops).
const SMALL_UPDATE: usize = 2048;

/// The pattern of the factor of `P A P^T`, supernode by supernode.
#[derive(Debug)]
pub(crate) struct SymbolicLdlt {
    n: usize,
    /// `order[new] = old`: the fill-reducing order.
    pub(crate) order: Vec<usize>,
    /// First column of each supernode, then `n`.
    begin: Vec<usize>,
    /// Supernode `s`'s rows below its diagonal block are `rows[row_ptr[s]..row_ptr[s+1]]`
    /// (increasing, new order).
    row_ptr: Vec<usize>,
    rows: Vec<usize>,
    /// Supernode `s`'s panel (its diagonal block and rows, column-major) is
    /// `values[val_ptr[s]..val_ptr[s+1]]`.
    val_ptr: Vec<usize>,
    /// The supernodes that update supernode `s` (those with a row in `s`'s columns):
    /// `updaters[upd_ptr[s]..upd_ptr[s+1]]`, increasing.
    upd_ptr: Vec<usize>,
    updaters: Vec<usize>,
    /// The largest number of rows of a panel (scratch sizes).
    max_rows: usize,
    /// Predicted multiply-adds of one factorisation (from the column counts): what the
    /// choice between the orderings compares.
    pub(crate) flops: f64,
    /// Which fill-reducing ordering won (read by the tests).
    #[cfg_attr(not(test), allow(dead_code))]
    pub(crate) ordering: Ordering,
}

/// The fill-reducing orderings the analysis chooses between.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Ordering {
    /// faer's approximate minimum degree.
    Amd,
    /// [`crate::ordering::nested_dissection`].
    NestedDissection,
}

/// Below this many columns only AMD is tried (nested dissection's separators pay off on
/// large meshes; on a small pattern the second analysis would cost more than it saves).
const ND_MIN_COLUMNS: usize = 2000;

/// Parts of at most this many vertices end the dissection.
const ND_LEAF: usize = 64;

impl SymbolicLdlt {
    /// The analysis of the symmetric pattern (both triangles stored, columns sorted) of
    /// an `n x n` matrix under the cheaper (by predicted flops) of faer's AMD order and a
    /// nested-dissection order; `None` if faer cannot build it.
    pub(crate) fn new(pattern: &SymbolicSparseColMat<usize>) -> Option<SymbolicLdlt> {
        let amd = Self::with_ordering(pattern, Ordering::Amd);
        if pattern.ncols() < ND_MIN_COLUMNS {
            return amd;
        }
        let nd = Self::with_ordering(pattern, Ordering::NestedDissection);
        match (amd, nd) {
            (Some(a), Some(d)) => Some(if d.flops < a.flops { d } else { a }),
            (a, d) => a.or(d),
        }
    }

    /// The analysis under one ordering.
    pub(crate) fn with_ordering(
        pattern: &SymbolicSparseColMat<usize>,
        ordering: Ordering,
    ) -> Option<SymbolicLdlt> {
        let n = pattern.ncols();
        let params = CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
            ..Default::default()
        };
        let fwd = match ordering {
            Ordering::Amd => None,
            Ordering::NestedDissection => {
                let graph =
                    crate::ordering::Graph::from_pattern(n, pattern.col_ptr(), pattern.row_idx());
                Some(crate::ordering::nested_dissection(&graph, ND_LEAF))
            }
        };
        Self::analyse(pattern, fwd, ordering, params)
    }

    /// The analysis under `order` (`order[new] = old`), or AMD's when `None`.
    fn analyse(
        pattern: &SymbolicSparseColMat<usize>,
        fwd: Option<Vec<usize>>,
        ordering: Ordering,
        params: CholeskySymbolicParams<'_>,
    ) -> Option<SymbolicLdlt> {
        let n = pattern.ncols();
        let inv;
        let order_by = match &fwd {
            None => SymmetricOrdering::Amd,
            Some(fwd) => {
                let mut i = vec![0usize; n];
                for (new, &old) in fwd.iter().enumerate() {
                    i[old] = new;
                }
                inv = i;
                SymmetricOrdering::Custom(faer::perm::PermRef::new_checked(fwd, &inv, n))
            }
        };
        let symbolic =
            factorize_symbolic_cholesky(pattern.as_ref(), Side::Lower, order_by, params).ok()?;
        let order: Vec<usize> = match symbolic.perm() {
            Some(p) => p.arrays().0.to_vec(),
            None => (0..n).collect(),
        };
        let SymbolicCholeskyRaw::Supernodal(sn) = symbolic.raw() else {
            return None;
        };
        let n_super = sn.n_supernodes();
        let mut begin: Vec<usize> = sn.supernode_begin().to_vec();
        begin.push(n);
        let mut row_ptr = vec![0usize; n_super + 1];
        let mut rows = Vec::new();
        let mut val_ptr = vec![0usize; n_super + 1];
        let mut max_rows = 0;
        let mut flops = 0.0;
        for s in 0..n_super {
            let pat = sn.supernode(s).pattern();
            rows.extend_from_slice(pat);
            row_ptr[s + 1] = rows.len();
            let ncols = begin[s + 1] - begin[s];
            let nrows = ncols + pat.len();
            max_rows = max_rows.max(nrows);
            val_ptr[s + 1] = val_ptr[s] + nrows * ncols;
            // Column j of the panel (0-based) has `nrows - j` entries: `c (c + 1) / 2`
            // multiply-adds each.
            for j in 0..ncols {
                let c = (nrows - j) as f64;
                flops += c * (c + 1.0) / 2.0;
            }
        }
        // Which supernode holds each column, then each supernode's updaters.
        let mut owner = vec![0usize; n];
        for s in 0..n_super {
            owner[begin[s]..begin[s + 1]].fill(s);
        }
        let mut counts = vec![0usize; n_super + 1];
        let each = |f: &mut dyn FnMut(usize, usize)| {
            for d in 0..n_super {
                let mut last = usize::MAX;
                for &r in &rows[row_ptr[d]..row_ptr[d + 1]] {
                    let s = owner[r];
                    if s != last {
                        f(s, d);
                        last = s;
                    }
                }
            }
        };
        each(&mut |s, _| counts[s + 1] += 1);
        for s in 0..n_super {
            counts[s + 1] += counts[s];
        }
        let upd_ptr = counts.clone();
        let mut updaters = vec![0usize; upd_ptr[n_super]];
        let mut next = counts;
        each(&mut |s, d| {
            updaters[next[s]] = d;
            next[s] += 1;
        });
        Some(SymbolicLdlt {
            n,
            order,
            begin,
            row_ptr,
            rows,
            val_ptr,
            upd_ptr,
            updaters,
            max_rows,
            flops,
            ordering,
        })
    }

    pub(crate) fn n_supernodes(&self) -> usize {
        self.begin.len() - 1
    }

    /// The number of stored entries of the factor (panels included whole).
    pub(crate) fn len_values(&self) -> usize {
        self.val_ptr[self.n_supernodes()]
    }

    /// Where entry `(row, col)` (new order, `row >= col`) of `P A P^T` sits in the
    /// factor's values; `None` if it is not in the pattern (it always is for an entry of
    /// the analysed matrix).
    pub(crate) fn position(&self, row: usize, col: usize, owner: &[usize]) -> Option<usize> {
        let s = owner[col];
        let (b, e) = (self.begin[s], self.begin[s + 1]);
        let ncols = e - b;
        let nrows = ncols + self.row_ptr[s + 1] - self.row_ptr[s];
        let local_row = if row < e {
            row.checked_sub(b)?
        } else {
            ncols
                + self.rows[self.row_ptr[s]..self.row_ptr[s + 1]]
                    .binary_search(&row)
                    .ok()?
        };
        Some(self.val_ptr[s] + (col - b) * nrows + local_row)
    }

    /// `owner[col]`: the supernode holding each column.
    pub(crate) fn owners(&self) -> Vec<usize> {
        let mut owner = vec![0usize; self.n];
        for s in 0..self.n_supernodes() {
            owner[self.begin[s]..self.begin[s + 1]].fill(s);
        }
        owner
    }

    /// Scratch the factorisation needs: the map from rows to panel rows and the dense
    /// products.
    pub(crate) fn workspace(&self) -> LdltWorkspace {
        LdltWorkspace {
            local: vec![usize::MAX; self.n],
            rows_local: vec![0; self.max_rows],
            product: vec![c64::new(0.0, 0.0); self.max_rows * BLOCK],
            scaled: vec![c64::new(0.0, 0.0); self.max_rows * BLOCK],
        }
    }

    /// Factors in place: `values` holds the lower triangle of `P A P^T` scattered to its
    /// factor positions (zeros elsewhere) and receives `L` (unit diagonal not stored) and
    /// `D` on the panels' diagonals. `false` if a pivot was refused or not finite.
    pub(crate) fn factor(&self, values: &mut [c64], ws: &mut LdltWorkspace) -> bool {
        let local = &mut ws.local;
        for s in 0..self.n_supernodes() {
            let (sb, se) = (self.begin[s], self.begin[s + 1]);
            let s_rows = &self.rows[self.row_ptr[s]..self.row_ptr[s + 1]];
            let ncols = se - sb;
            let nrows = ncols + s_rows.len();
            for (i, &r) in s_rows.iter().enumerate() {
                local[r] = ncols + i;
            }
            let (head, tail) = values.split_at_mut(self.val_ptr[s]);
            let panel = &mut tail[..nrows * ncols];
            for &d in &self.updaters[self.upd_ptr[s]..self.upd_ptr[s + 1]] {
                let (db, de) = (self.begin[d], self.begin[d + 1]);
                let d_rows = &self.rows[self.row_ptr[d]..self.row_ptr[d + 1]];
                let dn = de - db;
                let d_nrows = dn + d_rows.len();
                let ld = &head[self.val_ptr[d]..self.val_ptr[d + 1]];
                // The rows of `d` from `s`'s first column on; the first `mid` are in `s`'s
                // columns.
                let start = d_rows.partition_point(|&r| r < sb);
                let mid = d_rows[start..].partition_point(|&r| r < se);
                let below = d_rows.len() - start;
                // Each of `d`'s rows from `start` as a row of `s`'s panel, found once per
                // updater (the loops below would look it up once per column of `d`).
                let rows_local = &mut ws.rows_local[..below];
                for (slot, &r) in rows_local.iter_mut().zip(&d_rows[start..]) {
                    *slot = if r < se { r - sb } else { local[r] };
                }
                let rows_local = &*rows_local;
                // Columns `j0..j1` of the update: `L_d[i, :] D_d L_d[j, :]^T` for rows
                // `i >= j` of `d`'s rows from `start`.
                for j0 in (0..mid).step_by(BLOCK) {
                    let j1 = (j0 + BLOCK).min(mid);
                    let (m, r) = (j1 - j0, below - j0);
                    if m * r * dn <= SMALL_UPDATE {
                        for jj in j0..j1 {
                            let cj = d_rows[start + jj] - sb;
                            // Summed over `d`'s columns in a contiguous buffer, then
                            // scattered once (not once per column of `d`).
                            let sum = &mut ws.product[..below - jj];
                            sum.fill(c64::new(0.0, 0.0));
                            for k in 0..dn {
                                let col = &ld[k * d_nrows + dn + start..(k + 1) * d_nrows];
                                let t = col[jj] * ld[k * d_nrows + k];
                                for (acc, &l) in sum.iter_mut().zip(&col[jj..below]) {
                                    *acc += l * t;
                                }
                            }
                            let dst = &mut panel[cj * nrows..(cj + 1) * nrows];
                            for (&li, &v) in rows_local[jj..].iter().zip(sum.iter()) {
                                dst[li] -= v;
                            }
                        }
                        continue;
                    }
                    // scaled = (L_d[j0..j1, :] D_d), m x dn; product = L_d[j0.., :] scaled^T.
                    let scaled = &mut ws.scaled[..m * dn];
                    for k in 0..dn {
                        let dk = ld[k * d_nrows + k];
                        for jj in 0..m {
                            scaled[k * m + jj] = ld[k * d_nrows + dn + start + j0 + jj] * dk;
                        }
                    }
                    let lhs = MatRef::from_column_major_slice(ld, d_nrows, dn).submatrix(
                        dn + start + j0,
                        0,
                        r,
                        dn,
                    );
                    let rhs = MatRef::from_column_major_slice(scaled, m, dn);
                    let product = &mut ws.product[..r * m];
                    matmul::matmul_with_conj(
                        MatMut::from_column_major_slice_mut(product, r, m),
                        Accum::Replace,
                        lhs,
                        Conj::No,
                        rhs.transpose(),
                        Conj::No,
                        c64::new(1.0, 0.0),
                        Par::Seq,
                    );
                    for jj in 0..m {
                        let cj = d_rows[start + j0 + jj] - sb;
                        let pcol = &product[jj * r..(jj + 1) * r];
                        let dst = &mut panel[cj * nrows..(cj + 1) * nrows];
                        for (&li, &p) in rows_local[j0 + jj..j0 + r].iter().zip(&pcol[jj..r]) {
                            dst[li] -= p;
                        }
                    }
                }
            }
            if !factor_panel(panel, nrows, ncols, &mut ws.scaled) {
                for &r in s_rows {
                    local[r] = usize::MAX;
                }
                return false;
            }
            for &r in s_rows {
                local[r] = usize::MAX;
            }
        }
        true
    }

    /// Solves `L D L^T x = b` in place for `x.len() / n` columns (new order).
    pub(crate) fn solve(&self, values: &[c64], x: &mut [c64]) {
        let n = self.n;
        if n == 0 {
            return;
        }
        for x in x.chunks_exact_mut(n) {
            for s in 0..self.n_supernodes() {
                let (sb, se) = (self.begin[s], self.begin[s + 1]);
                let s_rows = &self.rows[self.row_ptr[s]..self.row_ptr[s + 1]];
                let ncols = se - sb;
                let nrows = ncols + s_rows.len();
                let panel = &values[self.val_ptr[s]..self.val_ptr[s + 1]];
                for j in 0..ncols {
                    let col = &panel[j * nrows..(j + 1) * nrows];
                    let xj = x[sb + j];
                    for i in j + 1..ncols {
                        x[sb + i] -= col[i] * xj;
                    }
                    for (i, &r) in s_rows.iter().enumerate() {
                        x[r] -= col[ncols + i] * xj;
                    }
                }
            }
            for s in 0..self.n_supernodes() {
                let (sb, se) = (self.begin[s], self.begin[s + 1]);
                let nrows = se - sb + self.row_ptr[s + 1] - self.row_ptr[s];
                let panel = &values[self.val_ptr[s]..self.val_ptr[s + 1]];
                for j in 0..se - sb {
                    x[sb + j] /= panel[j * nrows + j];
                }
            }
            for s in (0..self.n_supernodes()).rev() {
                let (sb, se) = (self.begin[s], self.begin[s + 1]);
                let s_rows = &self.rows[self.row_ptr[s]..self.row_ptr[s + 1]];
                let ncols = se - sb;
                let nrows = ncols + s_rows.len();
                let panel = &values[self.val_ptr[s]..self.val_ptr[s + 1]];
                for j in (0..ncols).rev() {
                    let col = &panel[j * nrows..(j + 1) * nrows];
                    let mut acc = x[sb + j];
                    for (i, &r) in s_rows.iter().enumerate() {
                        acc -= col[ncols + i] * x[r];
                    }
                    for i in j + 1..ncols {
                        acc -= col[i] * x[sb + i];
                    }
                    x[sb + j] = acc;
                }
            }
        }
    }
}

/// The per-thread scratch of [`SymbolicLdlt::factor`].
#[derive(Debug)]
pub(crate) struct LdltWorkspace {
    local: Vec<usize>,
    /// An updater's rows as rows of the panel it updates.
    rows_local: Vec<usize>,
    product: Vec<c64>,
    scaled: Vec<c64>,
}

/// `L D L^T` of one dense panel (`nrows x ncols`, column-major; its top `ncols x ncols`
/// block is the diagonal block, lower triangle used), in place. `scratch` holds at least
/// `nrows * BLOCK` values.
fn factor_panel(a: &mut [c64], nrows: usize, ncols: usize, scratch: &mut [c64]) -> bool {
    for k0 in (0..ncols).step_by(BLOCK) {
        let k1 = (k0 + BLOCK).min(ncols);
        // Unblocked, right-looking within the block of columns.
        for j in k0..k1 {
            let (left, right) = a.split_at_mut((j + 1) * nrows);
            let col = &mut left[j * nrows..];
            let d = col[j];
            // Sizes as max(|re|, |im|), within a factor sqrt(2) of the modulus: libm's
            // `hypot` on every entry of the factor was an eighth of a grid's sweep.
            let size = |v: &c64| v.re.abs().max(v.im.abs());
            let largest = col[j..].iter().fold(0.0f64, |m, v| m.max(size(v)));
            let dn = size(&d);
            if dn <= PIVOT_TOLERANCE * largest || !dn.is_finite() || !largest.is_finite() {
                return false;
            }
            let inv = d.inv();
            for jj in j + 1..k1 {
                let f = col[jj] * inv;
                let target = &mut right[(jj - j - 1) * nrows..(jj - j) * nrows];
                for i in jj..nrows {
                    target[i] -= col[i] * f;
                }
            }
            for v in &mut col[j + 1..] {
                *v *= inv;
            }
        }
        if k1 == ncols {
            break;
        }
        // Trailing update of columns k1..ncols, rows k1..nrows:
        // A -= L[k1.., k0..k1] D L[k1..ncols, k0..k1]^T.
        let nb = k1 - k0;
        let m = ncols - k1;
        let scaled = &mut scratch[..m * nb];
        for k in 0..nb {
            let d = a[(k0 + k) * nrows + k0 + k];
            for jj in 0..m {
                scaled[k * m + jj] = a[(k0 + k) * nrows + k1 + jj] * d;
            }
        }
        let (left, right) = a.split_at_mut(k1 * nrows);
        let l = MatRef::from_column_major_slice(left, nrows, k1).submatrix(k1, k0, nrows - k1, nb);
        let rhs = MatRef::from_column_major_slice(scaled, m, nb).transpose();
        let dst = MatMut::from_column_major_slice_mut(right, nrows, m).subrows_mut(k1, nrows - k1);
        let (dst_top, dst_bottom) = dst.split_at_row_mut(m);
        let (l_top, l_bottom) = l.split_at_row(m);
        let minus_one = c64::new(-1.0, 0.0);
        triangular::matmul_with_conj(
            dst_top,
            BlockStructure::TriangularLower,
            Accum::Add,
            l_top,
            BlockStructure::Rectangular,
            Conj::No,
            rhs,
            BlockStructure::Rectangular,
            Conj::No,
            minus_one,
            Par::Seq,
        );
        if nrows > ncols {
            matmul::matmul_with_conj(
                dst_bottom,
                Accum::Add,
                l_bottom,
                Conj::No,
                rhs,
                Conj::No,
                minus_one,
                Par::Seq,
            );
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::Mat;
    use faer::linalg::solvers::Solve;
    use faer::sparse::{SparseColMat, Triplet};

    /// Uniform numbers in [0, 1) from a xorshift generator seeded with `seed`.
    fn uniform(seed: u64) -> impl FnMut() -> f64 {
        let mut state = seed;
        move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// The symmetric pattern (with diagonal) of a `side x side` grid.
    fn grid(side: usize) -> SymbolicSparseColMat<usize> {
        let n = side * side;
        let mut t = Vec::new();
        for i in 0..n {
            t.push(Triplet::new(i, i, 1.0));
            let (r, c) = (i / side, i % side);
            for j in [
                (c + 1 < side).then_some(i + 1),
                (r + 1 < side).then_some(i + side),
            ]
            .into_iter()
            .flatten()
            {
                t.push(Triplet::new(i, j, 1.0));
                t.push(Triplet::new(j, i, 1.0));
            }
        }
        SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &t)
            .unwrap()
            .symbolic()
            .to_owned()
            .unwrap()
    }

    #[test]
    fn order_is_a_permutation_and_beats_the_natural_order_on_a_grid() {
        let side = 30;
        let s = SymbolicLdlt::new(&grid(side)).unwrap();
        let mut seen = s.order.clone();
        seen.sort_unstable();
        assert_eq!(seen, (0..side * side).collect::<Vec<_>>());
        // The natural (row-by-row) order fills the whole band of width `side`:
        // about n * side entries in L, n * side^2 / 2 multiply-adds.
        let n = (side * side) as f64;
        let natural_flops = n * (side * side) as f64 / 2.0;
        assert!(
            s.flops < 0.5 * natural_flops,
            "{} vs {natural_flops}",
            s.flops
        );
    }

    /// A random complex-symmetric matrix on a random symmetric pattern (diagonally
    /// dominant in modulus, so no pivot is refused), factored and solved, against a dense
    /// LU of the same matrix.
    #[test]
    fn factor_and_solve_match_a_dense_solve() {
        let mut next = uniform(0x1234_5678);
        for &(n, extra) in &[(7usize, 5usize), (60, 150), (300, 900)] {
            let mut entries = std::collections::BTreeMap::new();
            for i in 0..n {
                entries.insert((i, i), c64::new(0.0, 0.0));
            }
            for _ in 0..extra {
                let (i, j) = ((next() * n as f64) as usize, (next() * n as f64) as usize);
                if i != j {
                    let v = c64::new(next() - 0.5, next() - 0.5);
                    entries.insert((i.max(j), i.min(j)), v);
                }
            }
            let mut dense = Mat::<c64>::zeros(n, n);
            for (&(i, j), &v) in &entries {
                dense[(i, j)] = v;
                dense[(j, i)] = v;
            }
            for i in 0..n {
                let row: f64 = (0..n).map(|j| dense[(i, j)].norm()).sum();
                dense[(i, i)] = c64::new(1.0 + row, 0.3 * next() - 2.0 * row);
            }
            let t: Vec<_> = (0..n)
                .flat_map(|j| (0..n).map(move |i| (i, j)))
                .filter(|&(i, j)| dense[(i, j)] != c64::new(0.0, 0.0) || i == j)
                .map(|(i, j)| Triplet::new(i, j, 1.0))
                .collect();
            let pattern = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &t)
                .unwrap()
                .symbolic()
                .to_owned()
                .unwrap();
            for ordering in [Ordering::Amd, Ordering::NestedDissection] {
                let s = SymbolicLdlt::with_ordering(&pattern, ordering).unwrap();
                solve_matches_dense(&s, &dense, &mut next);
            }
        }
    }

    /// Factors `dense` (its pattern analysed under `s`) and solves a random right-hand
    /// side, against a dense LU.
    fn solve_matches_dense(s: &SymbolicLdlt, dense: &Mat<c64>, next: &mut impl FnMut() -> f64) {
        let n = dense.nrows();
        let owner = s.owners();
        let inverse = {
            let mut inv = vec![0; n];
            for (new, &old) in s.order.iter().enumerate() {
                inv[old] = new;
            }
            inv
        };
        let mut values = vec![c64::new(0.0, 0.0); s.len_values()];
        for j in 0..n {
            for i in 0..n {
                let v = dense[(i, j)];
                let (pi, pj) = (inverse[i], inverse[j]);
                if (v != c64::new(0.0, 0.0) || i == j) && pi >= pj {
                    let at = s.position(pi, pj, &owner);
                    assert!(at.is_some(), "n {n} ({i},{j}) -> ({pi},{pj}) {:?}", s.order);
                    values[at.unwrap()] += v;
                }
            }
        }
        let mut ws = s.workspace();
        assert!(s.factor(&mut values, &mut ws), "n = {n}");
        let b: Vec<c64> = (0..n).map(|_| c64::new(next(), next())).collect();
        let mut x: Vec<c64> = (0..n).map(|k| b[s.order[k]]).collect();
        s.solve(&values, &mut x);
        let bm = Mat::<c64>::from_fn(n, 1, |i, _| b[i]);
        let reference = dense.partial_piv_lu().solve(&bm);
        for i in 0..n {
            let got = x[inverse[i]];
            let want = reference[(i, 0)];
            assert!(
                (got - want).norm() <= 1e-12 * want.norm().max(1e-3),
                "n = {n}, {:?}, row {i}: {got} vs {want}",
                s.ordering
            );
        }
    }

    /// Nested dissection on grids: a permutation, far less fill than the natural order,
    /// within a small factor of AMD (ahead of it on large grids), the analysis keeps the
    /// cheaper of the two, and the factor under it solves like a dense LU.
    #[test]
    fn nested_dissection_orders_grids_with_little_fill() {
        for side in [40usize, 300] {
            let p = grid(side);
            let n = side * side;
            let nd = SymbolicLdlt::with_ordering(&p, Ordering::NestedDissection).unwrap();
            let amd = SymbolicLdlt::with_ordering(&p, Ordering::Amd).unwrap();
            let mut seen = nd.order.clone();
            seen.sort_unstable();
            assert_eq!(seen, (0..n).collect::<Vec<_>>());
            let natural = n as f64 * (side * side) as f64 / 2.0;
            eprintln!(
                "grid {side}: natural {natural:.3e}, AMD {:.3e}, ND {:.3e}",
                amd.flops, nd.flops
            );
            assert!(nd.flops < 0.6 * natural, "{} vs {natural}", nd.flops);
            assert!(
                nd.flops < 2.0 * amd.flops,
                "ND {} vs AMD {}",
                nd.flops,
                amd.flops
            );
            if side >= 300 {
                // Where it matters, dissection is ahead (measured 1.62e8 against 2.45e8).
                assert!(
                    nd.flops < 0.8 * amd.flops,
                    "ND {} vs AMD {}",
                    nd.flops,
                    amd.flops
                );
            }
            let best = SymbolicLdlt::new(&p).unwrap();
            assert_eq!(best.flops, nd.flops.min(amd.flops));
        }
        // Disconnected pieces (two grids side by side, no edge between them) are ordered
        // piece by piece: still a permutation.
        let g = crate::ordering::Graph {
            start: vec![0, 1, 2, 3, 4],
            adj: vec![1, 0, 3, 2],
        };
        let mut order = crate::ordering::nested_dissection(&g, 1);
        order.sort_unstable();
        assert_eq!(order, vec![0, 1, 2, 3]);
        // A grid matrix with random complex values, factored under nested dissection.
        let mut next = uniform(0x9e37_79b9);
        let side = 45;
        let p = grid(side);
        let n = side * side;
        let mut dense = Mat::<c64>::zeros(n, n);
        for j in 0..n {
            for &i in &p.row_idx()[p.col_ptr()[j]..p.col_ptr()[j + 1]] {
                if i > j {
                    let v = c64::new(next() - 0.5, next() - 0.5);
                    dense[(i, j)] = v;
                    dense[(j, i)] = v;
                }
            }
        }
        for i in 0..n {
            let row: f64 = (0..n).map(|j| dense[(i, j)].norm()).sum();
            dense[(i, i)] = c64::new(1.0 + row, -0.5 * row);
        }
        let s = SymbolicLdlt::with_ordering(&p, Ordering::NestedDissection).unwrap();
        solve_matches_dense(&s, &dense, &mut next);
    }

    /// A zero pivot (an exactly singular leading block) is refused, not divided by.
    #[test]
    fn a_zero_pivot_is_refused() {
        let t = [
            Triplet::new(0, 0, 1.0),
            Triplet::new(1, 0, 1.0),
            Triplet::new(0, 1, 1.0),
            Triplet::new(1, 1, 1.0),
        ];
        let pattern = SparseColMat::<usize, f64>::try_new_from_triplets(2, 2, &t)
            .unwrap()
            .symbolic()
            .to_owned()
            .unwrap();
        let s = SymbolicLdlt::new(&pattern).unwrap();
        let owner = s.owners();
        let mut values = vec![c64::new(0.0, 0.0); s.len_values()];
        // [[1, 1], [1, 1]] in either order: the second pivot is exactly zero.
        for (i, j) in [(0, 0), (1, 0), (1, 1)] {
            values[s.position(i, j, &owner).unwrap()] = c64::new(1.0, 0.0);
        }
        let mut ws = s.workspace();
        assert!(!s.factor(&mut values, &mut ws));
    }
}
