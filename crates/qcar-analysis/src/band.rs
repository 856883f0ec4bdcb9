//! A complex banded LU with partial pivoting (LAPACK's `zgbtf2`/`zgbtrs` scheme, unblocked),
//! for the frequency sweep's fast path: faer has no banded solver.
//!
//! Why pivoting: `Z(w) = K + i w C - w^2 M` is complex symmetric but not Hermitian nor
//! diagonally dominant above the first resonance (the diagonal `k - w^2 m` passes through
//! zero), so elimination without row interchanges can divide by a tiny pivot and lose every
//! digit. Partial pivoting within the band is what LAPACK does for banded systems; it has
//! the stability of dense partial pivoting and needs only `kl` more superdiagonals of fill.
//!
//! Storage is LAPACK's band layout, column-major with leading dimension
//! `ldab = 2 kl + ku + 1`: `A[i, j]` lives at `ab[j * ldab + kl + ku + i - j]`; the first
//! `kl` entries of each column are the fill rows that pivoting may write.

use faer::c64;

/// The shape of a band matrix: `n x n` with `kl` sub- and `ku` superdiagonals.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BandShape {
    pub n: usize,
    pub kl: usize,
    pub ku: usize,
}

impl BandShape {
    /// The leading dimension of the factor storage, fill rows included.
    pub fn ldab(self) -> usize {
        2 * self.kl + self.ku + 1
    }

    /// One sub- and one superdiagonal: the tridiagonal solver's case.
    pub fn is_tridiagonal(self) -> bool {
        self.kl == 1 && self.ku == 1
    }

    /// Entries of the factor storage.
    pub fn len(self) -> usize {
        self.n * self.ldab()
    }

    /// Where `A[i, j]` lives in the factor storage (`|i - j|` within the band).
    #[cfg(test)]
    pub fn index(self, i: usize, j: usize) -> usize {
        j * self.ldab() + self.kl + self.ku + i - j
    }
}

/// `|re| + |im|`, the pivot size LAPACK uses (cheaper than the modulus, same ordering of
/// magnitudes up to a factor `sqrt 2`).
#[inline(always)]
fn cabs1(z: c64) -> f64 {
    z.re.abs() + z.im.abs()
}

/// Magnitudes below this are flushed to zero in the tridiagonal solver's eliminated
/// right-hand sides and solutions. Along a long lossy chain the response decays geometrically, through
/// the subnormal numbers below 2.2e-308, where every operation costs a processor about a
/// hundred times more; a 50,000-mass chain spent most of its sweep there. Zero in their
/// place is what a processor's flush-to-zero mode gives. The sweep calls this solver on
/// the equilibrated system (`frf.rs`: `D Z D` with its diagonal near 1, right-hand sides
/// of unit size), so the threshold is 280 orders of magnitude below the system's own
/// scale whatever units the model was written in, not below SI.
const FLUSH_BELOW: f64 = 1e-280;

#[inline(always)]
fn flush(z: c64) -> c64 {
    if cabs1(z) < FLUSH_BELOW {
        c64::new(0.0, 0.0)
    } else {
        z
    }
}

#[inline(always)]
fn recip(z: c64) -> c64 {
    // Smith's algorithm would guard against overflow of re^2 + im^2; the entries of a
    // dynamic stiffness are far from 1e154, so the plain formula is exact enough. One
    // division, not two: it sits on the elimination's critical path.
    let s = 1.0 / (z.re * z.re + z.im * z.im);
    c64::new(z.re * s, -z.im * s)
}

/// Factors the band matrix in `ab` in place (`P A = L U`), writing the pivot rows to
/// `ipiv` and the reciprocals of `U`'s diagonal to `diag_inv`. `false` if a pivot is
/// exactly zero (the matrix is singular); `ab` is then garbage.
pub fn factor(shape: BandShape, ab: &mut [c64], ipiv: &mut [usize], diag_inv: &mut [c64]) -> bool {
    // Constant bandwidths let the compiler unroll the short inner loops of the chain cases.
    match (shape.kl, shape.ku) {
        (1, 1) => factor_impl(shape.n, 1, 1, ab, ipiv, diag_inv),
        (2, 2) => factor_impl(shape.n, 2, 2, ab, ipiv, diag_inv),
        (3, 3) => factor_impl(shape.n, 3, 3, ab, ipiv, diag_inv),
        (kl, ku) => factor_impl(shape.n, kl, ku, ab, ipiv, diag_inv),
    }
}

#[inline(always)]
fn factor_impl(
    n: usize,
    kl: usize,
    ku: usize,
    ab: &mut [c64],
    ipiv: &mut [usize],
    diag_inv: &mut [c64],
) -> bool {
    let ldab = 2 * kl + ku + 1;
    let kv = kl + ku;
    assert!(ab.len() >= n * ldab && ipiv.len() >= n && diag_inv.len() >= n);
    // `ju`: the last column that the row interchanges so far have reached.
    let mut ju = 0usize;
    for j in 0..n {
        let km = kl.min(n - 1 - j);
        let col = j * ldab + kv;
        // The pivot: the largest entry of column j on or below the diagonal.
        let mut jp = 0;
        let mut best = cabs1(ab[col]);
        for i in 1..=km {
            let a = cabs1(ab[col + i]);
            if a > best {
                best = a;
                jp = i;
            }
        }
        ipiv[j] = j + jp;
        if best == 0.0 || !best.is_finite() {
            return false;
        }
        ju = ju.max((j + ku + jp).min(n - 1));
        if jp != 0 {
            // Swap rows j and j + jp in columns j..=ju.
            for k in j..=ju {
                let base = k * ldab + kv + j - k;
                ab.swap(base, base + jp);
            }
        }
        let r = recip(ab[col]);
        diag_inv[j] = r;
        if km > 0 {
            for i in 1..=km {
                ab[col + i] *= r;
            }
            // Rank-1 update of rows j+1..=j+km, columns j+1..=ju.
            for k in j + 1..=ju {
                let base = k * ldab + kv + j - k;
                let u = ab[base];
                if u != c64::new(0.0, 0.0) {
                    for i in 1..=km {
                        let l = ab[col + i];
                        ab[base + i] -= l * u;
                    }
                }
            }
        }
    }
    true
}

/// Solves `A x = b` in place with the factors from [`factor`].
pub fn solve(shape: BandShape, ab: &[c64], ipiv: &[usize], diag_inv: &[c64], b: &mut [c64]) {
    match (shape.kl, shape.ku) {
        (1, 1) => solve_impl(shape.n, 1, 1, ab, ipiv, diag_inv, b),
        (2, 2) => solve_impl(shape.n, 2, 2, ab, ipiv, diag_inv, b),
        (3, 3) => solve_impl(shape.n, 3, 3, ab, ipiv, diag_inv, b),
        (kl, ku) => solve_impl(shape.n, kl, ku, ab, ipiv, diag_inv, b),
    }
}

#[inline(always)]
fn solve_impl(
    n: usize,
    kl: usize,
    ku: usize,
    ab: &[c64],
    ipiv: &[usize],
    diag_inv: &[c64],
    b: &mut [c64],
) {
    let ldab = 2 * kl + ku + 1;
    let kv = kl + ku;
    assert!(ab.len() >= n * ldab && ipiv.len() >= n && diag_inv.len() >= n && b.len() >= n);
    // L^-1 P b, column by column.
    if kl > 0 {
        for j in 0..n.saturating_sub(1) {
            let lm = kl.min(n - 1 - j);
            let p = ipiv[j];
            if p != j {
                b.swap(p, j);
            }
            let bj = b[j];
            let col = j * ldab + kv;
            for i in 1..=lm {
                b[j + i] -= ab[col + i] * bj;
            }
        }
    }
    // U^-1, column by column from the last; U has kl + ku superdiagonals.
    for j in (0..n).rev() {
        let xj = b[j] * diag_inv[j];
        b[j] = xj;
        let col = j * ldab + kv;
        for i in 1..=kv.min(j) {
            b[j - i] -= ab[col - i] * xj;
        }
    }
}

/// Solves `A X = B` for a tridiagonal `A` with partial pivoting (LAPACK's `zgtsv`: the
/// elimination and the right-hand sides in one pass), where `entry` gives `A` in the band
/// layout with one sub- and one superdiagonal (`entry(3j) = A[j-1, j]`,
/// `entry(3j+1) = A[j, j]`, `entry(3j+2) = A[j+1, j]`). The entries are formed as the
/// elimination reaches them, so a sweep fills no matrix of its own: one forward pass reads
/// `A` and writes `U` (the reciprocal pivots and two superdiagonals) to `work` (length at
/// least `3n`), one backward pass reads `U`. `b` holds `nrhs` columns of length `n` and
/// is overwritten with `X`. `false` if a pivot is exactly zero or `X` is not finite.
pub fn solve_tridiagonal(
    n: usize,
    entry: impl Fn(usize) -> c64,
    work: &mut [c64],
    b: &mut [c64],
    nrhs: usize,
) -> bool {
    let [ok] = solve_tridiagonal_batch::<1>(n, |t| [entry(t)], work, b, nrhs);
    ok
}

/// [`solve_tridiagonal`] for `K` systems of the same size at once (a sweep's neighbouring
/// frequencies): `entry(t)` gives the entry `t` of each, `work` holds at least `3 n K`
/// values and `b` the `K` systems' right-hand sides one after the other (`n * nrhs` each).
/// The elimination is a chain of dependent divisions and products; running `K`
/// independent chains side by side lets the processor overlap them. Each system's
/// arithmetic is exactly that of [`solve_tridiagonal`] on it alone.
pub fn solve_tridiagonal_batch<const K: usize>(
    n: usize,
    entry: impl Fn(usize) -> [c64; K],
    work: &mut [c64],
    b: &mut [c64],
    nrhs: usize,
) -> [bool; K] {
    if n == 0 {
        return [true; K];
    }
    assert!(work.len() >= 3 * n * K && b.len() >= n * nrhs * K);
    if nrhs == 1 {
        // The common case, with the column loops gone.
        return tridiagonal_impl::<K, false>(n, entry, work, &mut [], b, 1);
    }
    tridiagonal_impl::<K, false>(n, entry, work, &mut [], b, nrhs)
}

/// [`solve_tridiagonal`] that also keeps `L` (the multipliers in `work`, which needs
/// `4n` values, and the row interchanges in `swaps`, `n - 1` of them), so that
/// [`tridiagonal_resolve`] can solve more right-hand sides with the same factors (the
/// sweep's iterative refinement).
pub fn solve_tridiagonal_keep(
    n: usize,
    entry: impl Fn(usize) -> c64,
    work: &mut [c64],
    swaps: &mut [bool],
    b: &mut [c64],
    nrhs: usize,
) -> bool {
    if n == 0 {
        return true;
    }
    let [ok] = solve_tridiagonal_keep_batch::<1>(n, |t| [entry(t)], work, swaps, b, nrhs);
    ok
}

/// [`solve_tridiagonal_keep`] for `K` systems side by side (as
/// [`solve_tridiagonal_batch`]): `work` holds at least `4 n K` values, `swaps` `n K`,
/// and [`tridiagonal_resolve_batch`] solves with the `K` factors together.
pub fn solve_tridiagonal_keep_batch<const K: usize>(
    n: usize,
    entry: impl Fn(usize) -> [c64; K],
    work: &mut [c64],
    swaps: &mut [bool],
    b: &mut [c64],
    nrhs: usize,
) -> [bool; K] {
    if n == 0 {
        return [true; K];
    }
    assert!(work.len() >= 4 * n * K && swaps.len() + K >= n * K && b.len() >= n * nrhs * K);
    tridiagonal_impl::<K, true>(n, entry, work, swaps, b, nrhs)
}

/// Solves with the factors [`solve_tridiagonal_keep`] left: `b` (`nrhs` columns of
/// length `n`) is overwritten with `A^-1 b`.
pub fn tridiagonal_resolve(n: usize, work: &[c64], swaps: &[bool], b: &mut [c64], nrhs: usize) {
    tridiagonal_resolve_batch::<1>(n, work, swaps, b, nrhs);
}

/// Solves with the `K` factors [`solve_tridiagonal_keep_batch`] left, side by side: `b`
/// holds the `K` systems' right-hand sides one after the other (`n * nrhs` each). Both
/// passes are chains of dependent products; `K` of them interleaved let the processor
/// overlap them, so two systems cost little more than one.
pub fn tridiagonal_resolve_batch<const K: usize>(
    n: usize,
    work: &[c64],
    swaps: &[bool],
    b: &mut [c64],
    nrhs: usize,
) {
    if n == 0 {
        return;
    }
    let block = n * nrhs;
    assert!(work.len() >= 4 * n * K && swaps.len() + K >= n * K && b.len() >= block * K);
    let u = |i: usize, k: usize| 4 * (i * K + k);
    for c in 0..nrhs {
        let at = |k: usize, i: usize| k * block + c * n + i;
        // The same arithmetic as the elimination's, with the row being eliminated and
        // the two rows of the back substitution kept in registers, and the interchanges
        // made by selects (a branch on them mispredicts wherever pivots nearly tie).
        let mut cur = [c64::new(0.0, 0.0); K];
        for k in 0..K {
            cur[k] = b[at(k, 0)];
        }
        for i in 0..n - 1 {
            for k in 0..K {
                let next = b[at(k, i + 1)];
                let swap = swaps[i * K + k];
                let p = if swap { next } else { cur[k] };
                let o = if swap { cur[k] } else { next };
                b[at(k, i)] = p;
                cur[k] = o - work[u(i, k) + 3] * p;
            }
        }
        let mut x1 = [c64::new(0.0, 0.0); K];
        for k in 0..K {
            x1[k] = cur[k] * work[u(n - 1, k)];
            b[at(k, n - 1)] = x1[k];
        }
        if n > 1 {
            let mut x2 = x1;
            for k in 0..K {
                let w = u(n - 2, k);
                x1[k] = (b[at(k, n - 2)] - work[w + 1] * x2[k]) * work[w];
                b[at(k, n - 2)] = x1[k];
            }
            for i in (0..n - 2).rev() {
                for k in 0..K {
                    let w = u(i, k);
                    let x = (b[at(k, i)] - work[w + 1] * x1[k] - work[w + 2] * x2[k]) * work[w];
                    b[at(k, i)] = x;
                    (x1[k], x2[k]) = (x, x1[k]);
                }
            }
        }
    }
}

#[inline(always)]
fn tridiagonal_impl<const K: usize, const KEEP: bool>(
    n: usize,
    entry: impl Fn(usize) -> [c64; K],
    work: &mut [c64],
    swaps: &mut [bool],
    b: &mut [c64],
    nrhs: usize,
) -> [bool; K] {
    let zero = c64::new(0.0, 0.0);
    let block = n * nrhs;
    // `U` row by row: for row i and system k, at 3 (i K + k): the reciprocal pivot and
    // the two superdiagonals (and with `KEEP`, at 4 i, then the multiplier).
    let stride = if KEEP { 4 } else { 3 };
    let u = |i: usize, k: usize| stride * (i * K + k);
    let mut ok = [true; K];
    // Row i of the active matrix: its diagonal and superdiagonal (both changed by the
    // step before); the next row's entries are read as they are needed.
    let mut d = entry(1);
    let mut du = if n > 1 { entry(3) } else { [zero; K] };
    for i in 0..n - 1 {
        let dl = entry(3 * i + 2);
        let d_next = entry(3 * (i + 1) + 1);
        let du_next = if i + 2 < n {
            entry(3 * (i + 2))
        } else {
            [zero; K]
        };
        for k in 0..K {
            // Partial pivoting: row i+1 becomes the pivot row when its entry in column i
            // is the larger. Near ties the choice flips from row to row unpredictably,
            // so it is made with selects, not branches: the pivot row `p` (its entries
            // in columns i, i+1, i+2) and the other row `o`, then `o - fact * p`.
            let swap = cabs1(d[k]) < cabs1(dl[k]);
            let (p0, p1, p2) = if swap {
                (dl[k], d_next[k], du_next[k])
            } else {
                (d[k], du[k], zero)
            };
            let (o0, o1, o2) = if swap {
                (d[k], du[k], zero)
            } else {
                (dl[k], d_next[k], du_next[k])
            };
            ok[k] &= cabs1(p0) != 0.0;
            let r = recip(p0);
            let fact = o0 * r;
            let at = u(i, k);
            work[at] = r;
            work[at + 1] = p1;
            work[at + 2] = p2;
            if KEEP {
                work[at + 3] = fact;
                swaps[i * K + k] = swap;
            }
            for c in 0..nrhs {
                let col = &mut b[k * block + c * n..k * block + (c + 1) * n];
                let (bp, bo) = if swap {
                    (col[i + 1], col[i])
                } else {
                    (col[i], col[i + 1])
                };
                col[i] = bp;
                col[i + 1] = bo - fact * bp;
                // Once a decaying right-hand side is flushed, the rows after it stay
                // exactly zero, so every 16th row is enough (and keeps the check off
                // the critical path).
                if i % 16 == 0 {
                    col[i + 1] = flush(col[i + 1]);
                }
            }
            d[k] = o1 - fact * p1;
            du[k] = o2 - fact * p2;
        }
    }
    for k in 0..K {
        ok[k] &= cabs1(d[k]) != 0.0 && cabs1(d[k]).is_finite();
        work[u(n - 1, k)] = recip(d[k]);
    }
    // Back substitution with U: reciprocal diagonal, superdiagonals.
    let finite = |z: c64| z.re.is_finite() & z.im.is_finite();
    for c in 0..nrhs {
        for k in 0..K {
            let col = &mut b[k * block + c * n..k * block + (c + 1) * n];
            col[n - 1] *= work[u(n - 1, k)];
            ok[k] &= finite(col[n - 1]);
            if n > 1 {
                let at = u(n - 2, k);
                col[n - 2] = (col[n - 2] - work[at + 1] * col[n - 1]) * work[at];
                ok[k] &= finite(col[n - 2]);
            }
        }
        for i in (0..n.saturating_sub(2)).rev() {
            for k in 0..K {
                let at = u(i, k);
                let col = &mut b[k * block + c * n..k * block + (c + 1) * n];
                col[i] =
                    (col[i] - work[at + 1] * col[i + 1] - work[at + 2] * col[i + 2]) * work[at];
                // Likewise for a solution decaying towards the top: two rows in a row
                // flushed, and (where the right-hand side is zero) the rest stay zero.
                if i % 16 < 2 {
                    col[i] = flush(col[i]);
                }
                ok[k] &= finite(col[i]);
            }
        }
    }
    ok
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::Mat;
    use faer::linalg::solvers::Solve;

    /// A deterministic pseudo-random number in [-1, 1).
    fn lcg(state: &mut u64) -> f64 {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    fn check(n: usize, kl: usize, ku: usize, seed: u64, weak_diagonal: bool) {
        let shape = BandShape { n, kl, ku };
        let mut state = seed;
        let mut dense = Mat::<c64>::zeros(n, n);
        let mut ab = vec![c64::new(0.0, 0.0); shape.len()];
        for j in 0..n {
            for i in j.saturating_sub(ku)..(j + kl + 1).min(n) {
                let mut v = c64::new(lcg(&mut state), lcg(&mut state));
                if weak_diagonal && i == j {
                    // A tiny diagonal forces row interchanges.
                    v *= 1e-9;
                }
                dense[(i, j)] = v;
                ab[shape.index(i, j)] = v;
            }
        }
        let b: Vec<c64> = (0..n)
            .map(|_| c64::new(lcg(&mut state), lcg(&mut state)))
            .collect();
        let mut ipiv = vec![0; n];
        let mut dinv = vec![c64::new(0.0, 0.0); n];
        assert!(
            factor(shape, &mut ab, &mut ipiv, &mut dinv),
            "n {n} kl {kl} ku {ku} seed {seed}: singular"
        );
        let mut x = b.clone();
        solve(shape, &ab, &ipiv, &dinv, &mut x);
        // Backward stability: the residual is small against |A| |x| (this is what
        // pivoting buys; without it a tiny diagonal ruins the residual).
        let norm_a = (0..n)
            .map(|i| (0..n).map(|j| dense[(i, j)].norm()).sum::<f64>())
            .fold(0.0, f64::max);
        let norm_x = x.iter().map(|v| v.norm()).fold(0.0, f64::max);
        for i in 0..n {
            let ax: c64 = (0..n).map(|j| dense[(i, j)] * x[j]).sum();
            let r = (ax - b[i]).norm();
            assert!(
                r <= 1e-13 * norm_a * norm_x,
                "n {n} kl {kl} ku {ku} seed {seed}: residual {r:e} at row {i}"
            );
        }
        if !weak_diagonal {
            let rhs = Mat::<c64>::from_fn(n, 1, |i, _| b[i]);
            let reference = dense.partial_piv_lu().solve(&rhs);
            let scale = (0..n).map(|i| reference[(i, 0)].norm()).fold(0.0, f64::max);
            for i in 0..n {
                let err = (x[i] - reference[(i, 0)]).norm();
                assert!(
                    err <= 1e-8 * scale,
                    "n {n} kl {kl} ku {ku} seed {seed}: x[{i}] = {:?}, dense {:?}",
                    x[i],
                    reference[(i, 0)]
                );
            }
        }
    }

    #[test]
    fn agrees_with_a_dense_solve() {
        for (n, kl, ku) in [
            (1, 0, 0),
            (1, 1, 1),
            (2, 1, 1),
            (5, 1, 1),
            (40, 1, 1),
            (40, 2, 2),
            (40, 3, 3),
            (40, 4, 2),
            (40, 0, 3),
            (40, 3, 0),
            (7, 6, 6),
            (30, 5, 5),
        ] {
            for seed in 0..5 {
                check(n, kl, ku, seed, false);
                // A weak diagonal makes a triangular band (kl or ku zero) numerically singular.
                check(n, kl, ku, seed + 100, kl > 0 && ku > 0);
            }
        }
    }

    #[test]
    fn a_zero_pivot_is_singular() {
        // [[0, 1], [0, 1]]: the first column is zero.
        let shape = BandShape { n: 2, kl: 1, ku: 1 };
        let mut ab = vec![c64::new(0.0, 0.0); shape.len()];
        ab[shape.index(0, 1)] = c64::new(1.0, 0.0);
        ab[shape.index(1, 1)] = c64::new(1.0, 0.0);
        let mut ipiv = vec![0; 2];
        let mut dinv = vec![c64::new(0.0, 0.0); 2];
        assert!(!factor(shape, &mut ab, &mut ipiv, &mut dinv));
    }

    #[test]
    fn a_solution_decaying_past_the_subnormals_is_flushed_to_zero() {
        // diag 2.5, off-diagonals -1: from a unit load at either end the solution falls by
        // a factor 2 a row, below 1e-308 after about 1,000 rows.
        let n = 3000;
        let shape = BandShape { n, kl: 1, ku: 1 };
        let entry = |t: usize| match t % 3 {
            1 => c64::new(2.5, 0.1),
            0 if t >= 3 => c64::new(-1.0, 0.0),
            2 if t / 3 + 1 < n => c64::new(-1.0, 0.0),
            _ => c64::new(0.0, 0.0),
        };
        for load in [0, n - 1] {
            let mut x = vec![c64::new(0.0, 0.0); n];
            x[load] = c64::new(1.0, 0.0);
            let mut work = vec![c64::new(0.0, 0.0); 3 * n];
            assert!(solve_tridiagonal(n, entry, &mut work, &mut x, 1));
            // The reference: the band LU, without flushing.
            let mut ab = vec![c64::new(0.0, 0.0); shape.len()];
            for j in 0..n {
                for (k, i) in [(0, j.wrapping_sub(1)), (1, j), (2, j + 1)] {
                    if i < n {
                        ab[shape.index(i, j)] = entry(3 * j + k);
                    }
                }
            }
            let (mut ipiv, mut dinv) = (vec![0; n], vec![c64::new(0.0, 0.0); n]);
            assert!(factor(shape, &mut ab, &mut ipiv, &mut dinv));
            let mut y = vec![c64::new(0.0, 0.0); n];
            y[load] = c64::new(1.0, 0.0);
            solve(shape, &ab, &ipiv, &dinv, &mut y);
            let mut flushed = 0;
            for i in 0..n {
                let (a, b) = (x[i], y[i]);
                assert!(!a.re.is_subnormal() && !a.im.is_subnormal(), "row {i}: {a}");
                if b.norm() > 1e-250 {
                    assert!((a - b).norm() <= 1e-12 * b.norm(), "row {i}: {a} vs {b}");
                } else if a == c64::new(0.0, 0.0) {
                    flushed += 1;
                } else {
                    assert!(a.norm() < 1e-250, "row {i}: {a}");
                }
            }
            // The tail is exactly zero, never subnormal.
            assert!(flushed > n / 2, "{flushed} rows flushed");
        }
    }

    #[test]
    fn the_tridiagonal_solver_agrees_with_the_band_lu() {
        for (n, nrhs) in [(1, 1), (2, 1), (3, 2), (50, 1), (50, 3)] {
            for seed in 0..6 {
                let mut state = seed;
                let shape = BandShape { n, kl: 1, ku: 1 };
                let mut ab = vec![c64::new(0.0, 0.0); shape.len()];
                for i in 0..n {
                    // Odd seeds: a weak diagonal, so rows are interchanged.
                    let scale = if seed % 2 == 1 { 1e-6 } else { 1.0 };
                    ab[shape.index(i, i)] = c64::new(lcg(&mut state), lcg(&mut state)) * scale;
                    if i + 1 < n {
                        ab[shape.index(i + 1, i)] = c64::new(lcg(&mut state), lcg(&mut state));
                        ab[shape.index(i, i + 1)] = c64::new(lcg(&mut state), lcg(&mut state));
                    }
                }
                let b: Vec<c64> = (0..n * nrhs)
                    .map(|_| c64::new(lcg(&mut state), lcg(&mut state)))
                    .collect();
                let mut x = b.clone();
                // The band layout with three entries per column, as `Band` stores it.
                let a = ab.clone();
                let entry = |t: usize| {
                    let j = t / 3;
                    match (t % 3, j) {
                        (0, 0) => c64::new(0.0, 0.0),
                        (k, _) if j + k > n => c64::new(0.0, 0.0),
                        (k, _) => a[shape.index(j + k - 1, j)],
                    }
                };
                let mut work = vec![c64::new(0.0, 0.0); 3 * n];
                assert!(solve_tridiagonal(n, entry, &mut work, &mut x, nrhs));
                let mut ipiv = vec![0; n];
                let mut dinv = vec![c64::new(0.0, 0.0); n];
                assert!(factor(shape, &mut ab, &mut ipiv, &mut dinv));
                for c in 0..nrhs {
                    let mut y = b[c * n..(c + 1) * n].to_vec();
                    solve(shape, &ab, &ipiv, &dinv, &mut y);
                    let scale = y.iter().map(|v| v.norm()).fold(0.0, f64::max);
                    for i in 0..n {
                        let err = (x[c * n + i] - y[i]).norm();
                        assert!(err <= 1e-9 * scale, "n {n} seed {seed} rhs {c} row {i}");
                    }
                }
            }
        }
    }
}
