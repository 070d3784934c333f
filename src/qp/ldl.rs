//! The sparse LDLᵀ factorization of the reduced KKT matrix, for a pattern that is fixed.
//!
//! A symmetric quasidefinite matrix `K` (upper triangle, CSC), permuted as `PKPᵀ`, is
//! factored as `PKPᵀ = (L + I) D (L + I)ᵀ` by the up-looking algorithm of QDLDL
//! (Stellato, Goulart et al.; the copy in Clarabel, `clarabel::qdldl`): row `k` of `L`
//! solves `(L + I)₀..ₖ D₀..ₖ yᵀ = K₀..ₖ,ₖ`, and `D_k = K_kk − Σ_j y_j² / D_j`. Its pivots
//! are regularized as QDLDL's are: a pivot of the wrong sign, or of magnitude below
//! [`REG_EPS`], becomes [`REG_DELTA`] with the expected sign.
//!
//! QDLDL walks the elimination tree at every factorization to find each row's pattern and
//! where its entries go in `L`. Here the pattern never changes between the interior-point
//! iterations, so that walk is done once ([`Ldl::new`]); each refactorization then runs
//! only the arithmetic, the same operations in the same order as QDLDL's, so the factors
//! and solutions are the same to the bit (checked against QDLDL in the tests below). On
//! the SQP's reduced matrix at N = 300 (order 900, 1 793 entries in `L`; a polish of
//! vehicle 1 / map type 2 / 2100 m under perf) QDLDL's refactorization took 12 % of the
//! samples and the assembly of the matrix 8 %; the two together take 12 % now.

use clarabel::algebra::CscMatrix;

/// Pivots below this magnitude (or of the wrong sign) are regularized (QDLDL's default).
pub const REG_EPS: f64 = 1e-12;
/// The magnitude a regularized pivot is given (QDLDL's default).
pub const REG_DELTA: f64 = 1e-7;

/// A zero pivot: the matrix is singular (after regularization, only for a NaN).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ZeroPivot;

/// One step of a row's elimination: column `col` of `L` so far is `lx[start..at]`, and the
/// row's entry in it goes to `at`.
#[derive(Debug, Clone, Copy)]
struct Step {
    col: u32,
    start: u32,
    at: u32,
}

/// The factorization of one fixed pattern; values are written with [`Ldl::values_mut`]
/// in the permuted order ([`Ldl::slot`]) and factored with [`Ldl::refactor`].
#[derive(Debug, Clone)]
pub struct Ldl {
    n: usize,
    /// `perm[i]`: the original row of permuted row `i`.
    perm: Vec<usize>,
    /// The permuted upper triangle, in QDLDL's storage order.
    a_colptr: Vec<usize>,
    a_rowval: Vec<usize>,
    a_val: Vec<f64>,
    /// Position in `a_val` of each entry of the input (its CSC order).
    slot: Vec<usize>,
    /// Expected sign of each pivot, permuted.
    signs: Vec<i8>,
    l_colptr: Vec<usize>,
    l_rowval: Vec<usize>,
    l_val: Vec<f64>,
    /// Steps of row `k`: `steps[step_ptr[k]..step_ptr[k + 1]]`, in QDLDL's order.
    step_ptr: Vec<usize>,
    steps: Vec<Step>,
    d_inv: Vec<f64>,
    y: Vec<f64>,
    work: Vec<f64>,
}

impl Ldl {
    /// Analyses the pattern of `k` (upper triangle, square, each column's diagonal
    /// present) under the permutation `perm` (`perm[i]` the row eliminated `i`-th) with
    /// pivot signs `signs` (unpermuted). `None` if `perm` is not a permutation of the
    /// rows, a length does not fit or `k` has an entry below the diagonal.
    pub fn new(k: &CscMatrix<f64>, perm: &[usize], signs: &[i8]) -> Option<Self> {
        let n = k.n;
        if k.m != n || perm.len() != n || signs.len() != n {
            return None;
        }
        let mut iperm = vec![usize::MAX; n];
        for (i, &p) in perm.iter().enumerate() {
            if p >= n || iperm[p] != usize::MAX {
                return None;
            }
            iperm[p] = i;
        }
        // The permuted upper triangle, entries stored in QDLDL's order (its
        // `permute_symmetric`: by input column, then input order), which sets the order
        // of each row's elimination steps below.
        let nnz = k.colptr[n];
        let mut count = vec![0usize; n];
        for col in 0..n {
            for &row in &k.rowval[k.colptr[col]..k.colptr[col + 1]] {
                if row > col {
                    return None;
                }
                count[iperm[row].max(iperm[col])] += 1;
            }
        }
        let mut a_colptr = vec![0usize; n + 1];
        for j in 0..n {
            a_colptr[j + 1] = a_colptr[j] + count[j];
        }
        let mut next = a_colptr[..n].to_vec();
        let mut a_rowval = vec![0usize; a_colptr[n]];
        let mut slot = vec![0usize; nnz];
        for col in 0..n {
            let (lo, hi) = (k.colptr[col], k.colptr[col + 1]);
            for (slot, &row) in slot[lo..hi].iter_mut().zip(&k.rowval[lo..hi]) {
                let (r, c) = (iperm[row], iperm[col]);
                let at = next[r.max(c)];
                a_rowval[at] = r.min(c);
                *slot = at;
                next[r.max(c)] += 1;
            }
        }
        // The elimination tree and the column counts of L (QDLDL's `etree`).
        const NONE: usize = usize::MAX;
        let mut etree = vec![NONE; n];
        let mut l_count = vec![0usize; n];
        let mut mark = vec![0usize; n];
        for j in 0..n {
            mark[j] = j;
            for &start in &a_rowval[a_colptr[j]..a_colptr[j + 1]] {
                let mut i = start;
                while mark[i] != j {
                    if etree[i] == NONE {
                        etree[i] = j;
                    }
                    l_count[i] += 1;
                    mark[i] = j;
                    i = etree[i];
                }
            }
        }
        let mut l_colptr = vec![0usize; n + 1];
        for j in 0..n {
            l_colptr[j + 1] = l_colptr[j] + l_count[j];
        }
        // Each row's steps, as QDLDL's factorization finds them: for each entry of column
        // k above the diagonal, in storage order, the unvisited path up the elimination
        // tree, reversed onto the row's list; the list is then worked from its end.
        let mut l_rowval = vec![0usize; l_colptr[n]];
        let mut fill = l_colptr[..n].to_vec();
        let mut visited = vec![false; n];
        let mut row_list: Vec<usize> = Vec::with_capacity(n);
        let mut path: Vec<usize> = Vec::with_capacity(n);
        let mut step_ptr = vec![0usize; n + 1];
        let mut steps = Vec::with_capacity(l_colptr[n]);
        for kk in 1..n {
            row_list.clear();
            for &b in &a_rowval[a_colptr[kk]..a_colptr[kk + 1]] {
                if b == kk || visited[b] {
                    continue;
                }
                visited[b] = true;
                path.clear();
                path.push(b);
                let mut i = etree[b];
                while i != NONE && i < kk && !visited[i] {
                    visited[i] = true;
                    path.push(i);
                    i = etree[i];
                }
                row_list.extend(path.iter().rev());
            }
            for &c in row_list.iter().rev() {
                let at = fill[c];
                steps.push(Step {
                    col: u32::try_from(c).ok()?,
                    start: u32::try_from(l_colptr[c]).ok()?,
                    at: u32::try_from(at).ok()?,
                });
                l_rowval[at] = kk;
                fill[c] += 1;
                visited[c] = false;
            }
            step_ptr[kk + 1] = steps.len();
        }
        step_ptr[1] = 0;
        let signs = perm.iter().map(|&p| signs[p]).collect();
        Some(Self {
            n,
            perm: perm.to_vec(),
            a_val: vec![0.0; a_colptr[n]],
            a_colptr,
            a_rowval,
            slot,
            signs,
            l_val: vec![0.0; l_colptr[n]],
            l_colptr,
            l_rowval,
            step_ptr,
            steps,
            d_inv: vec![0.0; n],
            y: vec![0.0; n],
            work: vec![0.0; n],
        })
    }

    /// Entries of the matrix's upper triangle.
    pub fn nnz_a(&self) -> usize {
        self.a_val.len()
    }

    /// Entries of `L` (strictly lower, as QDLDL counts them).
    pub fn nnz_l(&self) -> usize {
        self.l_colptr[self.n]
    }

    /// Where the input's entry `idx` (its CSC order) is held in [`Ldl::values_mut`].
    pub fn slot(&self, idx: usize) -> usize {
        self.slot[idx]
    }

    /// The values of the permuted matrix, to be written before [`Ldl::refactor`].
    pub fn values_mut(&mut self) -> &mut [f64] {
        &mut self.a_val
    }

    /// Factors the current values (QDLDL's `refactor`, the same arithmetic).
    pub fn refactor(&mut self) -> Result<(), ZeroPivot> {
        let n = self.n;
        let (ap, ai, ax) = (&self.a_colptr, &self.a_rowval, &self.a_val);
        let (li, lx) = (&self.l_rowval, &mut self.l_val);
        let (y, d_inv) = (&mut self.y, &mut self.d_inv);
        y.fill(0.0);
        for k in 0..n {
            let mut d = 0.0;
            for idx in ap[k]..ap[k + 1] {
                let b = ai[idx];
                if b == k {
                    d = ax[idx];
                } else {
                    y[b] = ax[idx];
                }
            }
            if k == 0 {
                // QDLDL takes the first stored entry as the first pivot.
                d = ax.first().copied().unwrap_or(0.0);
            }
            for s in &self.steps[self.step_ptr[k]..self.step_ptr[k + 1]] {
                let (c, start, at) = (s.col as usize, s.start as usize, s.at as usize);
                let yc = y[c];
                for (&lij, &lxj) in li[start..at].iter().zip(&lx[start..at]) {
                    y[lij] -= lxj * yc;
                }
                let l = yc * d_inv[c];
                lx[at] = l;
                d -= yc * l;
                y[c] = 0.0;
            }
            let sign = f64::from(self.signs[k]);
            if d * sign < REG_EPS {
                d = REG_DELTA * sign;
            }
            if d == 0.0 {
                return Err(ZeroPivot);
            }
            d_inv[k] = d.recip();
        }
        Ok(())
    }

    /// Solves `K x = b` in place with the last factorization (QDLDL's `solve`).
    pub fn solve(&mut self, b: &mut [f64]) {
        let x = &mut self.work;
        for (xi, &p) in x.iter_mut().zip(&self.perm) {
            *xi = b[p];
        }
        let (lp, li, lx) = (&self.l_colptr, &self.l_rowval, &self.l_val);
        for i in 0..self.n {
            let xi = x[i];
            for (&r, &v) in li[lp[i]..lp[i + 1]].iter().zip(&lx[lp[i]..lp[i + 1]]) {
                x[r] -= v * xi;
            }
        }
        for i in (0..self.n).rev() {
            let mut s = 0.0;
            for (&r, &v) in li[lp[i]..lp[i + 1]].iter().zip(&lx[lp[i]..lp[i + 1]]) {
                s += v * x[r];
            }
            x[i] *= self.d_inv[i];
            x[i] -= s;
        }
        for (&xi, &p) in x.iter().zip(&self.perm) {
            b[p] = xi;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clarabel::qdldl::{QDLDLFactorisation, QDLDLSettingsBuilder};

    /// A random quasidefinite matrix of order `n`: a positive block of `n − 1` with a
    /// band and a few far entries, and a last row and column coupling to all of it with
    /// a negative pivot (the reduced KKT matrix's shape), upper triangle, CSC.
    fn random_kkt(n: usize, seed: u64) -> CscMatrix<f64> {
        let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
        let mut rnd = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64) / ((1u64 << 53) as f64)
        };
        let mut colptr = vec![0];
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        for j in 0..n {
            let mut rows: Vec<usize> = Vec::new();
            if j == n - 1 {
                rows.extend((0..n - 1).filter(|_| rnd() < 0.7));
            } else {
                rows.extend(j.saturating_sub(3)..j);
                if j > 10 && rnd() < 0.2 {
                    rows.push((rnd() * (j - 5) as f64) as usize);
                }
            }
            rows.sort_unstable();
            rows.dedup();
            for &r in &rows {
                rowval.push(r);
                nzval.push(rnd() - 0.5);
            }
            rowval.push(j);
            nzval.push(if j == n - 1 {
                -1e-3 - rnd()
            } else {
                4.0 + 10.0 * rnd()
            });
            colptr.push(rowval.len());
        }
        CscMatrix::new(n, n, colptr, rowval, nzval)
    }

    fn signs(n: usize) -> Vec<i8> {
        let mut s = vec![1i8; n];
        s[n - 1] = -1;
        s
    }

    fn qdldl(k: &CscMatrix<f64>, perm: Option<Vec<usize>>) -> QDLDLFactorisation<f64> {
        let mut builder = QDLDLSettingsBuilder::default();
        builder.Dsigns(signs(k.n));
        if let Some(p) = perm {
            builder.perm(p);
        }
        QDLDLFactorisation::new(k, Some(builder.build().unwrap())).unwrap()
    }

    fn ours(k: &CscMatrix<f64>, perm: &[usize]) -> Ldl {
        let mut ldl = Ldl::new(k, perm, &signs(k.n)).expect("a permutation");
        for (idx, &v) in k.nzval.iter().enumerate() {
            let at = ldl.slot(idx);
            ldl.values_mut()[at] = v;
        }
        ldl.refactor().expect("quasidefinite");
        ldl
    }

    /// The same factors and solutions as QDLDL's, bit for bit, under its AMD order and
    /// under a given one, and again after new values (the refactorization).
    #[test]
    fn factors_and_solves_as_qdldl_does_to_the_bit() {
        for (n, seed) in [(5, 1), (40, 2), (200, 3), (901, 4)] {
            let k = random_kkt(n, seed);
            let amd = qdldl(&k, None);
            let reversed: Vec<usize> = (0..n - 1).rev().chain([n - 1]).collect();
            for mut reference in [amd, qdldl(&k, Some(reversed))] {
                let perm = reference.perm.clone();
                let mut ldl = ours(&k, &perm);
                assert_eq!(ldl.nnz_l(), reference.nnzL());
                assert_eq!(ldl.l_colptr, reference.L.colptr);
                assert_eq!(ldl.l_rowval, reference.L.rowval);
                assert_eq!(ldl.l_val, reference.L.nzval, "n = {n}");
                assert_eq!(ldl.d_inv, reference.Dinv);
                let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
                let (mut x, mut x_ref) = (b.clone(), b.clone());
                ldl.solve(&mut x);
                reference.solve(&mut x_ref);
                assert_eq!(x, x_ref);
                // New values on the same pattern.
                let values = k
                    .nzval
                    .iter()
                    .enumerate()
                    .map(|(i, v)| v * (1.0 + 0.1 * (i as f64).sin()))
                    .collect();
                let k2 = CscMatrix::new(n, n, k.colptr.clone(), k.rowval.clone(), values);
                let all: Vec<usize> = (0..k2.nzval.len()).collect();
                reference.update_values(&all, &k2.nzval);
                reference.refactor().unwrap();
                for (idx, &v) in k2.nzval.iter().enumerate() {
                    let at = ldl.slot(idx);
                    ldl.values_mut()[at] = v;
                }
                ldl.refactor().unwrap();
                assert_eq!(ldl.l_val, reference.L.nzval);
                assert_eq!(ldl.d_inv, reference.Dinv);
                let (mut x, mut x_ref) = (b.clone(), b);
                ldl.solve(&mut x);
                reference.solve(&mut x_ref);
                assert_eq!(x, x_ref);
            }
        }
    }

    /// A pivot of the wrong sign is regularized as QDLDL's is, and the solution matches.
    #[test]
    fn regularizes_a_bad_pivot_as_qdldl_does() {
        let k = CscMatrix::new(
            3,
            3,
            vec![0, 1, 3, 6],
            vec![0, 0, 1, 0, 1, 2],
            vec![-1.0, 0.5, 2.0, 0.1, 0.2, -1.0],
        );
        let mut reference = qdldl(&k, Some(vec![0, 1, 2]));
        let mut ldl = ours(&k, &[0, 1, 2]);
        assert_eq!(ldl.d_inv, reference.Dinv);
        assert_eq!(ldl.d_inv[0], 1.0 / REG_DELTA);
        let (mut x, mut x_ref) = (vec![1.0, 2.0, 3.0], vec![1.0, 2.0, 3.0]);
        ldl.solve(&mut x);
        reference.solve(&mut x_ref);
        assert_eq!(x, x_ref);
    }

    /// A permutation with a repeat, lengths that do not fit, an entry below the diagonal.
    #[test]
    fn rejects_what_is_not_a_permutation() {
        let k = random_kkt(5, 7);
        assert!(Ldl::new(&k, &[0, 1, 2, 3, 3], &signs(5)).is_none());
        assert!(Ldl::new(&k, &[0, 1, 2, 3], &signs(5)).is_none());
        assert!(Ldl::new(&k, &[0, 1, 2, 3, 4], &signs(4)).is_none());
        let lower = CscMatrix::new(2, 2, vec![0, 2, 3], vec![0, 1, 1], vec![1.0, 0.5, 1.0]);
        assert!(Ldl::new(&lower, &[0, 1], &[1, 1]).is_none());
    }
}
