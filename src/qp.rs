//! A primal-dual interior-point method for the SQP's QPs, on the reduced KKT system.
//!
//! # The problem
//! The QP of one SQP iteration ([`crate::sqp`], "One iteration") has one equality, the
//! distance of eq. 12, and otherwise only inequalities:
//!
//! ```text
//! min ½xᵀPx + qᵀx   s.t.   a₀ᵀx = b₀,   Gx + s = h,   s ≥ 0
//! ```
//!
//! with `A = [a₀ᵀ; G]` and `b = [b₀; h]` in Clarabel's convention (`Ax + s = b`,
//! `s ∈ {0} × ℝ₊ᵐ`, dual `z`, stationarity `Px + q + Aᵀz = 0`), so that either solver
//! can take the same data.
//!
//! # One iteration (Mehrotra predictor-corrector)
//! With residuals `r_d = Px + q + a₀y + Gᵀz`, `r_e = a₀ᵀx − b₀`, `r_p = Gx + s − h`, a
//! complementarity target `r_c` and `W = Z S⁻¹` (diagonal), the Newton step of the
//! KKT conditions eliminates `ds` and `dz`:
//!
//! ```text
//! [P + GᵀWG + δI   a₀] [dx]   [−r_d − Gᵀ(W r_p − S⁻¹ r_c)]
//! [a₀ᵀ            −δ ] [dy] = [−r_e                      ]
//! dz = W (G dx + r_p) − S⁻¹ r_c,      ds = −r_p − G dx
//! ```
//!
//! The affine step uses `r_c = s∘z`; the combined step
//! `r_c = s∘z + ds_a∘dz_a − σμ` with `σ = (μ_a/μ)³` (Mehrotra's heuristic).
//!
//! # Why the reduced system
//! Clarabel factors the full KKT matrix `[P + σI, Aᵀ; A, −W⁻¹]`, of order `n + m`
//! (3 298 at N = 300); here the `m` inequality rows are eliminated first, leaving order
//! `n + 1` (900 at N = 300). `GᵀWG` has the banded pattern of the steps (each row of `G`
//! couples the speeds of one step, or of one penalty window), so its sparse LDLᵀ —
//! QDLDL's, the factorization Clarabel uses — stays linear in N. The pattern is fixed by
//! the QP layout: it is analysed once, elimination tree and row patterns included, and
//! each iteration only runs QDLDL's arithmetic (`ldl`, the same bits). The elimination
//! order is approximate minimum degree by default, or given by a caller that knows the
//! structure ([`ReducedQp::with_ordering`]; the SQP's order adds no fill at all, and the
//! advisor analyses a new horizon at every re-plan). The
//! normal equations square the condition number of the full system; a small static
//! regularization `δ` (and QDLDL's dynamic one) keep the factorization defined, and each
//! iterate's residuals are recomputed from the data, so the inexact steps do not bias
//! the solution.
//!
//! # Warm start
//! The SQP's successive QPs differ only by the point of linearization and the trust
//! region, so [`Start::Previous`] starts from the last solved QP's `x` and `z`: the
//! slacks are recomputed for the new data, `s = h − Gx`, and slacks and duals are raised
//! to at least [`WARM_FLOOR`] so the iterate is strictly inside. (Keeping the step part
//! of `x`, not zeroing it, needed fewer iterations; so did this floor against 10⁻² and
//! 10⁻⁴, and against moving only the smaller of each `sᵢ, zᵢ` to a target `sᵢzᵢ`.) A
//! re-plan's first QP can start the same way from the plan before, its iterate shifted
//! onto the new layout ([`ReducedQp::load_start`]). A warm start near a degenerate
//! solution can stall (60 iterations on the constant map, where both branches of
//! eq. 10 are active); one that has not converged in [`WARM_MAX_ITER`] iterations is
//! retried from the cold start.
//!
//! # Termination
//! Clarabel's criteria: primal and dual residuals relative to the data's norms and the
//! duality gap `sᵀz`, absolute or relative to the objective, all below `tol`; after the
//! iteration limit, the same at `10⁴·tol` counts as solved (Clarabel's `AlmostSolved`).
//!
//! # References
//! Nocedal & Wright, *Numerical Optimization*, 2nd ed., §16.6 (interior-point methods for
//! QP) and §14.2 (Mehrotra's predictor-corrector); Goulart & Chen, *Clarabel: An
//! interior-point solver for conic programs with quadratic objectives* (2024).

mod ldl;

use clarabel::algebra::CscMatrix;
use clarabel::qdldl::{QDLDLFactorisation, QDLDLSettingsBuilder};
use ldl::Ldl;

/// Static regularization of the reduced KKT matrix (primal block `+δ`, equality `−δ`).
const DELTA: f64 = 1e-10;
/// Fraction of the distance to the boundary taken by a combined step.
const STEP_FRACTION: f64 = 0.99;
/// Factor on `tol` of the reduced accuracy accepted at the iteration limit.
const REDUCED_TOL_FACTOR: f64 = 1e4;

/// Smallest slack and dual of a warm start ([`Start::Previous`]), in the QP's units.
pub const WARM_FLOOR: f64 = 1e-3;

/// Where [`ReducedQp::solve`] starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Start {
    /// The least-squares point with `W = I`, slacks and duals shifted inside (Clarabel's
    /// start).
    Cold,
    /// The last solved QP's primal and dual, its slacks recomputed for the new data
    /// (module docs, "Warm start"); `Cold` when the last solve failed or there was none.
    Previous,
}

/// Iteration limit of a warm start before it is given up for the cold start.
pub const WARM_MAX_ITER: u32 = 30;

/// Why a QP was not solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum QpError {
    /// The iteration limit was reached short of even the reduced accuracy.
    #[error("QP not solved within {iterations} interior-point iterations")]
    MaxIterations {
        /// Iterations run.
        iterations: u32,
    },
    /// The factorization failed or an iterate became non-finite.
    #[error("QP numerical failure after {iterations} interior-point iterations")]
    Numerical {
        /// Iterations run.
        iterations: u32,
    },
}

impl QpError {
    /// Interior-point iterations run before the failure.
    pub fn iterations(&self) -> u32 {
        match *self {
            QpError::MaxIterations { iterations } | QpError::Numerical { iterations } => iterations,
        }
    }
}

/// The values of one QP on the analysed patterns ([`ReducedQp::solve`]'s arguments).
#[derive(Clone, Copy)]
struct Data<'a> {
    p_nz: &'a [f64],
    q: &'a [f64],
    a_nz: &'a [f64],
    b: &'a [f64],
}

/// A solved QP: primal `x`, dual `z` (Clarabel's convention, `z[0]` the equality's),
/// and the interior-point iterations it took.
#[derive(Debug, Clone)]
pub struct QpSolution {
    /// Primal solution.
    pub x: Vec<f64>,
    /// Dual solution, one per row of `A`.
    pub z: Vec<f64>,
    /// Interior-point iterations.
    pub iterations: u32,
}

/// One product `w[row]·a[ia]·a[ib]` of `GᵀWG` and the entry of the reduced matrix it
/// adds to.
#[derive(Debug, Clone, Copy)]
struct Product {
    row: u32,
    ia: u32,
    ib: u32,
    k: u32,
}

/// The interior-point solver for one fixed sparsity pattern of `P` and `A`; the pattern
/// is analysed once, and [`ReducedQp::solve`] takes the values.
pub struct ReducedQp {
    n: usize,
    m: usize,
    a_colptr: Vec<usize>,
    a_rowval: Vec<usize>,
    p_colptr: Vec<usize>,
    p_rowval: Vec<usize>,
    /// Reduced-matrix entry of each nonzero of `P` (upper triangle).
    p_to_k: Vec<usize>,
    /// Reduced-matrix entry of each diagonal `(i, i)`, `i < n`, and of `(n, n)`.
    diag_k: Vec<usize>,
    /// `(nonzero of A in row 0, reduced-matrix entry in column n)`.
    eq: Vec<(usize, usize)>,
    products: Vec<Product>,
    /// The reduced matrix's factorization; its values are assembled in its own order.
    ldl: Ldl,
    /// The last iterate within the reduced accuracy, returned if a later one fails.
    x_ok: Vec<f64>,
    z_ok: Vec<f64>,
    /// Whether `x` and `z` hold the last solve's solution (a warm start's point).
    solved: bool,
    // Work vectors.
    x: Vec<f64>,
    s: Vec<f64>,
    z: Vec<f64>,
    w: Vec<f64>,
    inv_s: Vec<f64>,
    rd: Vec<f64>,
    rp: Vec<f64>,
    rc: Vec<f64>,
    ax: Vec<f64>,
    px: Vec<f64>,
    atz: Vec<f64>,
    rhs: Vec<f64>,
    gdx: Vec<f64>,
    dz: Vec<f64>,
    ds: Vec<f64>,
    t: Vec<f64>,
}

impl std::fmt::Debug for ReducedQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ReducedQp")
            .field("n", &self.n)
            .field("m", &self.m)
            .field("nnz_reduced", &self.ldl.nnz_a())
            .field("nnz_l", &self.ldl.nnz_l())
            .field("products", &self.products.len())
            .finish_non_exhaustive()
    }
}

impl ReducedQp {
    /// Analyses the pattern of `p` (upper triangle, `n × n`) and `a` (`m × n`, row 0 the
    /// equality), with an approximate minimum degree ordering of the reduced matrix.
    /// Only the patterns are read. `None` if the patterns do not fit or the symbolic
    /// factorization fails.
    pub fn new(p: &CscMatrix<f64>, a: &CscMatrix<f64>) -> Option<Self> {
        Self::with_ordering(p, a, None)
    }

    /// [`ReducedQp::new`] with the elimination order of the primal columns given:
    /// `order[i]` is the column eliminated `i`-th (a permutation of `0..n`), and the
    /// equality's row of the reduced matrix comes last. A caller that knows the
    /// structure can skip the ordering's analysis, which matters when patterns are new
    /// often (the advisor's horizon, and so the pattern, is new at every re-plan). `None`
    /// also if `order` is not a permutation of `0..n`.
    pub fn with_ordering(
        p: &CscMatrix<f64>,
        a: &CscMatrix<f64>,
        order: Option<&[usize]>,
    ) -> Option<Self> {
        let n = a.n;
        let m = a.m;
        if p.n != n || p.m != n || m < 2 || n == 0 {
            return None;
        }
        let perm = match order {
            None => None,
            Some(order) => {
                let mut seen = vec![false; n];
                if order.len() != n
                    || !order
                        .iter()
                        .all(|&c| c < n && !std::mem::replace(&mut seen[c], true))
                {
                    return None;
                }
                Some(order.iter().copied().chain([n]).collect::<Vec<_>>())
            }
        };
        // Rows of A (by row, columns ascending within each): (column, nonzero index).
        let mut row_ptr = vec![0usize; m + 1];
        for &r in &a.rowval[..a.colptr[n]] {
            row_ptr[r + 1] += 1;
        }
        for r in 0..m {
            row_ptr[r + 1] += row_ptr[r];
        }
        let mut by_row = vec![(0usize, 0usize); row_ptr[m]];
        let mut next = row_ptr.clone();
        for j in 0..n {
            for idx in a.colptr[j]..a.colptr[j + 1] {
                let r = a.rowval[idx];
                by_row[next[r]] = (j, idx);
                next[r] += 1;
            }
        }
        let rows: Vec<&[(usize, usize)]> = (0..m)
            .map(|r| &by_row[row_ptr[r]..row_ptr[r + 1]])
            .collect();
        // Pattern of the reduced matrix (upper triangle, order n + 1).
        let mut entries: Vec<(usize, usize)> = (0..=n).map(|i| (i, i)).collect();
        for j in 0..n {
            for idx in p.colptr[j]..p.colptr[j + 1] {
                let i = p.rowval[idx];
                if i > j {
                    return None;
                }
                entries.push((i, j));
            }
        }
        for row in rows.iter().skip(1) {
            for (u, &(cu, _)) in row.iter().enumerate() {
                for &(cv, _) in &row[u..] {
                    entries.push((cu.min(cv), cu.max(cv)));
                }
            }
        }
        for &(c, _) in rows[0] {
            entries.push((c, n));
        }
        // CSC of the distinct entries, rows ascending: bucketed by column, each column
        // sorted and deduplicated.
        let mut start = vec![0usize; n + 2];
        for &(_, j) in &entries {
            start[j + 1] += 1;
        }
        for j in 0..=n {
            start[j + 1] += start[j];
        }
        let mut bucket = vec![0usize; entries.len()];
        let mut next = start.clone();
        for &(i, j) in &entries {
            bucket[next[j]] = i;
            next[j] += 1;
        }
        let mut colptr = vec![0usize; n + 2];
        let mut rowval = Vec::with_capacity(entries.len());
        for j in 0..=n {
            let col = &mut bucket[start[j]..start[j + 1]];
            col.sort_unstable();
            let first = rowval.len();
            for &i in col.iter() {
                if rowval.len() == first || rowval.last() != Some(&i) {
                    rowval.push(i);
                }
            }
            colptr[j + 1] = rowval.len();
        }
        // The index of entry (i, j) in the pattern (rows sorted within each column).
        let at = |&(i, j): &(usize, usize)| -> usize {
            let (lo, hi) = (colptr[j], colptr[j + 1]);
            lo + rowval[lo..hi]
                .binary_search(&i)
                .expect("every looked-up entry is in the pattern")
        };
        let nnz = rowval.len();
        let mut p_to_k: Vec<usize> = (0..n)
            .flat_map(|j| (p.colptr[j]..p.colptr[j + 1]).map(move |idx| (p.rowval[idx], j)))
            .map(|e| at(&e))
            .collect();
        let mut diag_k: Vec<usize> = (0..=n).map(|i| at(&(i, i))).collect();
        let mut eq: Vec<(usize, usize)> =
            rows[0].iter().map(|&(c, idx)| (idx, at(&(c, n)))).collect();
        let mut products = Vec::new();
        for (r, row) in rows.iter().enumerate().skip(1) {
            for (u, &(cu, iu)) in row.iter().enumerate() {
                for &(cv, iv) in &row[u..] {
                    products.push(Product {
                        row: r as u32,
                        ia: iu as u32,
                        ib: iv as u32,
                        k: at(&(cu.min(cv), cu.max(cv))) as u32,
                    });
                }
            }
        }
        // A numerically harmless matrix for the analysis: identity on the primal block,
        // −1 on the equality.
        let mut kv = vec![0.0; nnz];
        for &k in &diag_k {
            kv[k] = 1.0;
        }
        let kn = diag_k[n];
        kv[kn] = -1.0;
        let kmat = CscMatrix::new(n + 1, n + 1, colptr, rowval, kv);
        let mut signs = vec![1i8; n + 1];
        signs[n] = -1;
        // The elimination order: the caller's, or QDLDL's approximate minimum degree.
        let perm = match perm {
            Some(perm) => perm,
            None => {
                let mut builder = QDLDLSettingsBuilder::default();
                builder.Dsigns(signs.clone());
                let settings = builder.build().ok()?;
                QDLDLFactorisation::new(&kmat, Some(settings)).ok()?.perm
            }
        };
        let ldl = Ldl::new(&kmat, &perm, &signs)?;
        // Every entry is assembled where the factorization holds it.
        for k in p_to_k.iter_mut().chain(diag_k.iter_mut()) {
            *k = ldl.slot(*k);
        }
        for (_, k) in eq.iter_mut() {
            *k = ldl.slot(*k);
        }
        for pr in products.iter_mut() {
            pr.k = ldl.slot(pr.k as usize) as u32;
        }
        Some(Self {
            n,
            m,
            a_colptr: a.colptr.clone(),
            a_rowval: a.rowval.clone(),
            p_colptr: p.colptr.clone(),
            p_rowval: p.rowval.clone(),
            p_to_k,
            diag_k,
            eq,
            products,
            ldl,
            x_ok: vec![0.0; n],
            z_ok: vec![0.0; m],
            solved: false,
            x: vec![0.0; n],
            s: vec![0.0; m],
            z: vec![0.0; m],
            w: vec![0.0; m],
            inv_s: vec![0.0; m],
            rd: vec![0.0; n],
            rp: vec![0.0; m],
            rc: vec![0.0; m],
            ax: vec![0.0; m],
            px: vec![0.0; n],
            atz: vec![0.0; n],
            rhs: vec![0.0; n + 1],
            gdx: vec![0.0; m],
            dz: vec![0.0; m],
            ds: vec![0.0; m],
            t: vec![0.0; m],
        })
    }

    /// Nonzeros of the reduced matrix's upper triangle and of its factor `L` (strictly
    /// lower, as QDLDL stores it): the fill the elimination order adds is their
    /// difference less the `n + 1` diagonal entries.
    pub fn nonzeros(&self) -> (usize, usize) {
        (self.ldl.nnz_a(), self.ldl.nnz_l())
    }

    /// Makes `x` (length n) and `z` (length m) the start of the next
    /// [`Start::Previous`] solve, as if a solve had ended there; `false` (and nothing
    /// changed) if the lengths do not fit or a value is not finite.
    pub fn load_start(&mut self, x: &[f64], z: &[f64]) -> bool {
        let fits =
            x.len() == self.n && z.len() == self.m && x.iter().chain(z).all(|v| v.is_finite());
        if fits {
            self.x.copy_from_slice(x);
            self.z.copy_from_slice(z);
            self.solved = true;
        }
        fits
    }

    /// The last solve's primal and dual, if it succeeded (the start a
    /// [`Start::Previous`] solve would take).
    pub fn last_solution(&self) -> Option<(&[f64], &[f64])> {
        self.solved.then_some((&self.x[..], &self.z[..]))
    }

    /// Solves the QP with the given values on the analysed patterns: `p_nz` and `a_nz`
    /// in CSC order, `q` of length n, `b` of length m, from `start`.
    ///
    /// # Panics
    /// If a slice's length does not fit the analysed patterns (a caller's bug, not a
    /// property of the data).
    #[allow(clippy::too_many_arguments)]
    pub fn solve(
        &mut self,
        p_nz: &[f64],
        q: &[f64],
        a_nz: &[f64],
        b: &[f64],
        max_iter: u32,
        tol: f64,
        start: Start,
    ) -> Result<QpSolution, QpError> {
        let data = Data { p_nz, q, a_nz, b };
        let warm = start == Start::Previous && self.solved;
        self.solved = false;
        let mut spent = 0;
        if warm {
            match self.run(&data, max_iter.min(WARM_MAX_ITER), tol, true) {
                Ok(sol) => return Ok(sol),
                Err(e) => spent = e.iterations(),
            }
        }
        // A warm start that does not converge is retried from the cold start; the
        // iterations of both are counted.
        match self.run(&data, max_iter, tol, false) {
            Ok(sol) => Ok(QpSolution {
                iterations: sol.iterations + spent,
                ..sol
            }),
            Err(QpError::MaxIterations { iterations }) => Err(QpError::MaxIterations {
                iterations: iterations + spent,
            }),
            Err(QpError::Numerical { iterations }) => Err(QpError::Numerical {
                iterations: iterations + spent,
            }),
        }
    }

    /// One interior-point run from the cold start or, with `warm`, from `x` and `z`.
    fn run(
        &mut self,
        data: &Data,
        max_iter: u32,
        tol: f64,
        warm: bool,
    ) -> Result<QpSolution, QpError> {
        let Data { p_nz, q, a_nz, b } = *data;
        let (n, m) = (self.n, self.m);
        assert_eq!(q.len(), n, "q has the QP's columns");
        assert_eq!(b.len(), m, "b has the QP's rows");
        let mi = (m - 1) as f64;
        let mut ok_at: Option<u32> = None;
        // A numerical failure returns the last iterate within the reduced accuracy, as
        // Clarabel's `AlmostSolved` does: near the solution of a degenerate QP (both
        // branches of eq. 10 active) `W` spans 24 orders of magnitude and the normal
        // equations lose their last digits.
        let fail = |me: &Self, ok_at: Option<u32>, iterations: u32| match ok_at {
            Some(at) => Ok(QpSolution {
                x: me.x_ok.clone(),
                z: me.z_ok.clone(),
                iterations: at,
            }),
            None => Err(QpError::Numerical { iterations }),
        };
        if warm {
            // From the last solution: slacks for the new data, both floored inside; the
            // equality keeps its multiplier.
            let z0 = self.z[0];
            self.a_times(a_nz);
            for (((s, z), &bi), &ax) in self.s.iter_mut().zip(&mut self.z).zip(b).zip(&self.ax) {
                *s = (bi - ax).max(WARM_FLOOR);
                *z = z.max(WARM_FLOOR);
            }
            self.s[0] = 0.0;
            self.z[0] = z0;
        } else {
            // The least-squares point with W = I, slacks and duals shifted inside.
            self.w.fill(1.0);
            if self.factorize(p_nz, a_nz).is_err() {
                return Err(QpError::Numerical { iterations: 0 });
            }
            self.rp.fill(0.0);
            self.rp[1..].copy_from_slice(&b[1..]);
            self.at_times_rp(a_nz);
            for ((r, &qj), &atz) in self.rhs.iter_mut().zip(q).zip(&self.atz) {
                *r = -qj + atz;
            }
            self.rhs[n] = b[0];
            self.ldl.solve(&mut self.rhs);
            self.x.copy_from_slice(&self.rhs[..n]);
            self.a_times(a_nz);
            for (((s, z), &bi), &ax) in self.s.iter_mut().zip(&mut self.z).zip(b).zip(&self.ax) {
                *s = bi - ax;
                *z = -*s;
            }
            self.z[0] = self.rhs[n];
            self.s[0] = 0.0;
            shift_inside(&mut self.s[1..]);
            shift_inside(&mut self.z[1..]);
        }
        let norm_q = inf_norm(q);
        let norm_b = inf_norm(b);
        for iteration in 0..=max_iter {
            // Residuals.
            self.a_times(a_nz);
            self.p_times(p_nz);
            let (mut xpx, mut qx) = (0.0, 0.0);
            let (mut norm_rd, mut norm_px, mut norm_atz) = (0.0f64, 0.0f64, 0.0f64);
            for ((((rd_j, &qj), &px), &atz), &xj) in self
                .rd
                .iter_mut()
                .zip(q)
                .zip(&self.px)
                .zip(&self.atz)
                .zip(&self.x)
            {
                let rd = px + qj + atz;
                *rd_j = rd;
                xpx += xj * px;
                qx += qj * xj;
                norm_rd = norm_rd.max(rd.abs());
                norm_px = norm_px.max(px.abs());
                norm_atz = norm_atz.max(atz.abs());
            }
            self.rp[0] = self.ax[0] - b[0];
            let mut bz = b[0] * self.z[0];
            let (mut gap, mut norm_rp, mut norm_ax, mut norm_s) =
                (0.0, self.rp[0].abs(), self.ax[0].abs(), 0.0f64);
            for ((((rp_i, &bi), &ax), &s), &z) in self.rp[1..]
                .iter_mut()
                .zip(&b[1..])
                .zip(&self.ax[1..])
                .zip(&self.s[1..])
                .zip(&self.z[1..])
            {
                let rp = ax + s - bi;
                *rp_i = rp;
                gap += s * z;
                bz += bi * z;
                norm_rp = norm_rp.max(rp.abs());
                norm_ax = norm_ax.max(ax.abs());
                norm_s = norm_s.max(s);
            }
            if !(gap.is_finite() && xpx.is_finite()) {
                return fail(self, ok_at, iteration);
            }
            let pobj = 0.5 * xpx + qx;
            let dobj = -0.5 * xpx - bz;
            let feas_p = norm_rp / (1.0 + norm_b.max(norm_ax).max(norm_s));
            let feas_d = norm_rd / (1.0 + norm_q.max(norm_px).max(norm_atz));
            let converged = |tol: f64| {
                feas_p <= tol
                    && feas_d <= tol
                    && (gap <= tol || gap <= tol * pobj.abs().min(dobj.abs()))
            };
            if converged(tol) {
                self.solved = true;
                return Ok(self.solution(iteration));
            }
            if converged(REDUCED_TOL_FACTOR * tol) {
                self.x_ok.copy_from_slice(&self.x);
                self.z_ok.copy_from_slice(&self.z);
                ok_at = Some(iteration);
            }
            if iteration == max_iter {
                break;
            }
            let mu = gap / mi;
            for (((inv_s, w), &s), &z) in self.inv_s[1..]
                .iter_mut()
                .zip(&mut self.w[1..])
                .zip(&self.s[1..])
                .zip(&self.z[1..])
            {
                *inv_s = 1.0 / s;
                *w = z * *inv_s;
            }
            if self.factorize(p_nz, a_nz).is_err() {
                return fail(self, ok_at, iteration);
            }
            // Affine (predictor) step.
            for ((rc, &s), &z) in self.rc[1..].iter_mut().zip(&self.s[1..]).zip(&self.z[1..]) {
                *rc = s * z;
            }
            let (_, alpha) = self.direction(a_nz);
            let mut mu_aff = 0.0;
            for (((&s, &z), &ds), &dz) in self.s[1..]
                .iter()
                .zip(&self.z[1..])
                .zip(&self.ds[1..])
                .zip(&self.dz[1..])
            {
                mu_aff += (s + alpha * ds) * (z + alpha * dz);
            }
            mu_aff /= mi;
            let sigma = (mu_aff / mu).clamp(0.0, 1.0).powi(3);
            // Combined (corrector) step.
            for ((((rc, &s), &z), &ds), &dz) in self.rc[1..]
                .iter_mut()
                .zip(&self.s[1..])
                .zip(&self.z[1..])
                .zip(&self.ds[1..])
                .zip(&self.dz[1..])
            {
                *rc = s * z + ds * dz - sigma * mu;
            }
            let (dy, alpha) = self.direction(a_nz);
            let alpha = (STEP_FRACTION * alpha).min(1.0);
            if !(alpha.is_finite() && dy.is_finite() && sigma.is_finite()) {
                return fail(self, ok_at, iteration);
            }
            for (x, &dx) in self.x.iter_mut().zip(&self.rhs[..n]) {
                *x += alpha * dx;
            }
            self.z[0] += alpha * dy;
            for (((s, z), &ds), &dz) in self.s[1..]
                .iter_mut()
                .zip(&mut self.z[1..])
                .zip(&self.ds[1..])
                .zip(&self.dz[1..])
            {
                *s += alpha * ds;
                *z += alpha * dz;
            }
        }
        // The loop ends only at the limit: accepted if that last iterate was within the
        // reduced accuracy.
        if ok_at == Some(max_iter) {
            self.solved = true;
            Ok(self.solution(max_iter))
        } else {
            Err(QpError::MaxIterations {
                iterations: max_iter,
            })
        }
    }

    fn solution(&self, iterations: u32) -> QpSolution {
        QpSolution {
            x: self.x.clone(),
            z: self.z.clone(),
            iterations,
        }
    }

    /// Assembles `[P + GᵀWG + δI, a₀; a₀ᵀ, −δ]` and refactors it.
    fn factorize(&mut self, p_nz: &[f64], a_nz: &[f64]) -> Result<(), ()> {
        let (kv, w) = (self.ldl.values_mut(), &self.w[..]);
        kv.fill(0.0);
        for (&k, &v) in self.p_to_k.iter().zip(p_nz) {
            kv[k] += v;
        }
        for &k in &self.diag_k[..self.n] {
            kv[k] += DELTA;
        }
        for pr in &self.products {
            kv[pr.k as usize] += w[pr.row as usize] * a_nz[pr.ia as usize] * a_nz[pr.ib as usize];
        }
        for &(idx, k) in &self.eq {
            kv[k] = a_nz[idx];
        }
        kv[self.diag_k[self.n]] = -DELTA;
        self.ldl.refactor().map_err(|_| ())
    }

    /// The Newton direction for the current `rc`: `dx` in `rhs[..n]`, `dz`, `ds`;
    /// returns `dy` and the largest step in (0, 1] along `(ds, dz)` that keeps
    /// `s, z ≥ 0` (NaN if the direction is not finite), found in the same pass.
    fn direction(&mut self, a_nz: &[f64]) -> (f64, f64) {
        let n = self.n;
        self.t[0] = 0.0;
        for ((((t, &w), &rp), &rc), &inv_s) in self.t[1..]
            .iter_mut()
            .zip(&self.w[1..])
            .zip(&self.rp[1..])
            .zip(&self.rc[1..])
            .zip(&self.inv_s[1..])
        {
            *t = w * rp - rc * inv_s;
        }
        // rhs = −r_d − Gᵀt, −r_e.
        let t = &self.t[..];
        for ((rhs, &rd), col) in self.rhs[..n]
            .iter_mut()
            .zip(&self.rd)
            .zip(self.a_colptr.windows(2))
        {
            let (lo, hi) = (col[0], col[1]);
            let mut acc = 0.0;
            for (&r, &v) in self.a_rowval[lo..hi].iter().zip(&a_nz[lo..hi]) {
                acc += v * t[r];
            }
            *rhs = -rd - acc;
        }
        self.rhs[n] = -self.rp[0];
        self.ldl.solve(&mut self.rhs);
        self.gdx.fill(0.0);
        let gdx = &mut self.gdx[..];
        for (&dxj, col) in self.rhs[..n].iter().zip(self.a_colptr.windows(2)) {
            let (lo, hi) = (col[0], col[1]);
            for (&r, &v) in self.a_rowval[lo..hi].iter().zip(&a_nz[lo..hi]) {
                gdx[r] += v * dxj;
            }
        }
        let mut alpha: f64 = 1.0;
        let mut sum = 0.0;
        for (((((dz_i, ds_i), &gdx), &w), &rp), ((&rc, &inv_s), (&s, &z))) in self.dz[1..]
            .iter_mut()
            .zip(&mut self.ds[1..])
            .zip(&self.gdx[1..])
            .zip(&self.w[1..])
            .zip(&self.rp[1..])
            .zip(
                self.rc[1..]
                    .iter()
                    .zip(&self.inv_s[1..])
                    .zip(self.s[1..].iter().zip(&self.z[1..])),
            )
        {
            let dz = w * (gdx + rp) - rc * inv_s;
            let ds = -rp - gdx;
            *dz_i = dz;
            *ds_i = ds;
            sum += ds + dz;
            // Each ratio is divided out only where it can lower α (a margin far above
            // the rounding, so that the same ratios win as if all were divided).
            if ds < 0.0 && may_bound(s, ds, alpha) {
                alpha = alpha.min(-s / ds);
            }
            if dz < 0.0 && may_bound(z, dz, alpha) {
                alpha = alpha.min(-z / dz);
            }
        }
        (self.rhs[n], if sum.is_finite() { alpha } else { f64::NAN })
    }

    /// `ax ← Ax` and `atz ← Aᵀz` (all rows, `z[0]` the equality's multiplier).
    fn a_times(&mut self, a_nz: &[f64]) {
        self.ax.fill(0.0);
        let (ax, z) = (&mut self.ax[..], &self.z[..]);
        for ((atz, &xj), col) in self
            .atz
            .iter_mut()
            .zip(&self.x)
            .zip(self.a_colptr.windows(2))
        {
            let (lo, hi) = (col[0], col[1]);
            let mut acc = 0.0;
            for (&r, &v) in self.a_rowval[lo..hi].iter().zip(&a_nz[lo..hi]) {
                ax[r] += v * xj;
                acc += v * z[r];
            }
            *atz = acc;
        }
    }

    /// `atz ← Aᵀrp`, with `rp` holding `[0; h]` (the start's right-hand side).
    fn at_times_rp(&mut self, a_nz: &[f64]) {
        for j in 0..self.n {
            let (lo, hi) = (self.a_colptr[j], self.a_colptr[j + 1]);
            let mut acc = 0.0;
            for (&r, &v) in self.a_rowval[lo..hi].iter().zip(&a_nz[lo..hi]) {
                acc += v * self.rp[r];
            }
            self.atz[j] = acc;
        }
    }

    /// `px ← Px` from the upper triangle.
    fn p_times(&mut self, p_nz: &[f64]) {
        self.px.fill(0.0);
        for j in 0..self.n {
            let (lo, hi) = (self.p_colptr[j], self.p_colptr[j + 1]);
            for (&i, &v) in self.p_rowval[lo..hi].iter().zip(&p_nz[lo..hi]) {
                self.px[i] += v * self.x[j];
                if i != j {
                    self.px[j] += v * self.x[i];
                }
            }
        }
    }
}

/// Whether the step to the boundary of `v ≥ 0` along `dv < 0`, `−v/dv`, can be below
/// `alpha`: `v ≤ α·|dv|` with a relative margin of 10⁻⁹, or a product too small to
/// compare. It never says no to a ratio that is below `alpha` once divided (the division
/// and the product each round by at most 2⁻⁵³ relative), so `α` comes out the same.
fn may_bound(v: f64, dv: f64, alpha: f64) -> bool {
    let reach = alpha * -dv;
    v <= reach * (1.0 + 1e-9) || reach < f64::MIN_POSITIVE
}

/// Moves `v` strictly inside the nonnegative orthant: `v + (1 + α)` with `α = −min v`
/// when `min v ≤ 0` (Clarabel's and CVXOPT's rule).
fn shift_inside(v: &mut [f64]) {
    let min = v.iter().copied().fold(f64::INFINITY, f64::min);
    if min <= 0.0 {
        let shift = 1.0 - min;
        for x in v.iter_mut() {
            *x += shift;
        }
    }
}

fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clarabel::solver::{
        DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
    };
    use proptest::prelude::*;

    /// CSC from dense column-major entries, keeping the given positions even when zero
    /// (a fixed pattern whose values change).
    fn csc(m: usize, n: usize, entries: &[(usize, usize, f64)]) -> CscMatrix<f64> {
        let mut e = entries.to_vec();
        e.sort_by_key(|&(i, j, _)| (j, i));
        let mut colptr = vec![0; n + 1];
        for &(_, j, _) in &e {
            colptr[j + 1] += 1;
        }
        for j in 0..n {
            colptr[j + 1] += colptr[j];
        }
        CscMatrix::new(
            m,
            n,
            colptr,
            e.iter().map(|&(i, _, _)| i).collect(),
            e.iter().map(|&(_, _, v)| v).collect(),
        )
    }

    /// min ½(x₁² + x₂²) − x₁ − x₂ s.t. x₁ + x₂ = 1, x₁ ≤ 0.2: x = (0.2, 0.8), and from
    /// stationarity the equality's multiplier is 0.2 and the bound's 0.6.
    #[test]
    fn solves_a_small_qp_by_hand() {
        let p = csc(2, 2, &[(0, 0, 1.0), (1, 1, 1.0)]);
        let a = csc(2, 2, &[(0, 0, 1.0), (0, 1, 1.0), (1, 0, 1.0)]);
        let mut qp = ReducedQp::new(&p, &a).unwrap();
        let sol = qp
            .solve(
                &p.nzval,
                &[-1.0, -1.0],
                &a.nzval,
                &[1.0, 0.2],
                50,
                1e-10,
                Start::Cold,
            )
            .unwrap();
        for (got, want) in sol.x.iter().zip([0.2, 0.8]) {
            assert!((got - want).abs() < 1e-8, "x {got} vs {want}");
        }
        for (got, want) in sol.z.iter().zip([0.2, 0.6]) {
            assert!((got - want).abs() < 1e-8, "z {got} vs {want}");
        }
        assert!(sol.iterations <= 20, "{} iterations", sol.iterations);
    }

    #[test]
    fn rejects_a_pattern_that_does_not_fit() {
        let p = csc(3, 3, &[(0, 0, 1.0)]);
        let a = csc(2, 2, &[(0, 0, 1.0), (1, 1, 1.0)]);
        assert!(ReducedQp::new(&p, &a).is_none());
        // Lower-triangle entries of P are not an upper triangle.
        let p = csc(2, 2, &[(1, 0, 1.0)]);
        assert!(ReducedQp::new(&p, &a).is_none());
    }

    /// A random QP with the SQP's shape: a banded P (diagonal and super-diagonal), one
    /// dense equality, and rows coupling neighbours, inside a box so that it is bounded
    /// and `x = x_feas` is feasible.
    fn random_qp(n: usize, seed: &[f64]) -> (CscMatrix<f64>, Vec<f64>, CscMatrix<f64>, Vec<f64>) {
        let r = |k: usize| seed[k % seed.len()];
        let mut pe = Vec::new();
        for i in 0..n {
            pe.push((i, i, 0.1 + r(i).abs()));
            if i + 1 < n {
                pe.push((i, i + 1, 0.04 * r(i + 7)));
            }
        }
        let q: Vec<f64> = (0..n).map(|i| 3.0 * r(i + 3)).collect();
        let x_feas: Vec<f64> = (0..n).map(|i| 0.5 * r(i + 11)).collect();
        let mut ae = Vec::new();
        let mut b = Vec::new();
        for j in 0..n {
            ae.push((0, j, 1.0 + 0.5 * r(j + 5).abs()));
        }
        b.push(ae.iter().map(|&(_, j, v)| v * x_feas[j]).sum());
        let mut row = 1;
        for j in 0..n {
            // Box: −1 ≤ x_j ≤ 1.
            ae.push((row, j, 1.0));
            b.push(1.0);
            ae.push((row + 1, j, -1.0));
            b.push(1.0);
            row += 2;
        }
        for j in 0..n.saturating_sub(1) {
            // c_j x_j + d_j x_{j+1} ≤ value at x_feas + slack ≥ 0.
            let (c, d) = (r(j + 13), r(j + 17));
            ae.push((row, j, c));
            ae.push((row, j + 1, d));
            b.push(c * x_feas[j] + d * x_feas[j + 1] + 0.3 * r(j + 19).abs());
            row += 1;
        }
        (csc(n, n, &pe), q, csc(row, n, &ae), b)
    }

    fn clarabel_objective(
        p: &CscMatrix<f64>,
        q: &[f64],
        a: &CscMatrix<f64>,
        b: &[f64],
    ) -> Option<(f64, Vec<f64>)> {
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .tol_gap_abs(1e-10)
            .tol_gap_rel(1e-10)
            .tol_feas(1e-10)
            .build()
            .unwrap();
        let cones = [
            SupportedConeT::ZeroConeT(1),
            SupportedConeT::NonnegativeConeT(a.m - 1),
        ];
        let mut s = DefaultSolver::new(p, q, a, b, &cones, settings).ok()?;
        s.solve();
        matches!(s.solution.status, SolverStatus::Solved)
            .then(|| (s.solution.obj_val, s.solution.x.clone()))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]
        /// On random QPs of the SQP's shape the reduced solver reaches Clarabel's optimal
        /// value, and its solution is feasible.
        #[test]
        fn matches_clarabel_on_random_qps(
            n in 2usize..40,
            seed in proptest::collection::vec(-1.0f64..1.0, 23),
        ) {
            let (p, q, a, b) = random_qp(n, &seed);
            let mut qp = ReducedQp::new(&p, &a).unwrap();
            let sol = qp.solve(&p.nzval, &q, &a.nzval, &b, 60, 1e-9, Start::Cold).unwrap();
            check_against_clarabel(&p, &q, &a, &b, &sol)?;
        }

        /// Started from the solution of another QP on the same pattern (the SQP's next
        /// QP), the reduced solver reaches the new QP's optimal value just the same.
        #[test]
        fn warm_start_from_another_qp_reaches_the_same_optimum(
            n in 2usize..40,
            seed in proptest::collection::vec(-1.0f64..1.0, 23),
            noise in proptest::collection::vec(-0.2f64..0.2, 23),
        ) {
            let (p, q, a, b) = random_qp(n, &seed);
            let mut qp = ReducedQp::new(&p, &a).unwrap();
            qp.solve(&p.nzval, &q, &a.nzval, &b, 60, 1e-9, Start::Cold).unwrap();
            let moved: Vec<f64> =
                seed.iter().zip(&noise).map(|(s, e)| (s + e).clamp(-1.0, 1.0)).collect();
            let (p2, q2, a2, b2) = random_qp(n, &moved);
            let sol = qp
                .solve(&p2.nzval, &q2, &a2.nzval, &b2, 60, 1e-9, Start::Previous)
                .unwrap();
            check_against_clarabel(&p2, &q2, &a2, &b2, &sol)?;
        }
    }

    /// Re-solving a QP from its own solution takes fewer iterations than from the cold
    /// start, and a failed solve leaves nothing to warm-start from.
    #[test]
    fn warm_start_from_the_same_qp_saves_iterations() {
        let seed: Vec<f64> = (0..23)
            .map(|k| ((k * 37 % 23) as f64 / 11.0) - 1.0)
            .collect();
        let (p, q, a, b) = random_qp(30, &seed);
        let mut qp = ReducedQp::new(&p, &a).unwrap();
        let cold = qp
            .solve(&p.nzval, &q, &a.nzval, &b, 60, 1e-9, Start::Cold)
            .unwrap();
        let warm = qp
            .solve(&p.nzval, &q, &a.nzval, &b, 60, 1e-9, Start::Previous)
            .unwrap();
        assert!(
            warm.iterations < cold.iterations,
            "warm {} vs cold {}",
            warm.iterations,
            cold.iterations
        );
        check_against_clarabel(&p, &q, &a, &b, &warm).unwrap();
        // One iteration is not enough: the solve fails, and the next "warm" start is the
        // cold one, with the cold start's iteration count.
        assert!(qp
            .solve(&p.nzval, &q, &a.nzval, &b, 1, 1e-9, Start::Cold)
            .is_err());
        let again = qp
            .solve(&p.nzval, &q, &a.nzval, &b, 60, 1e-9, Start::Previous)
            .unwrap();
        assert_eq!(again.iterations, cold.iterations);
    }

    /// A given elimination order solves the same QP as the default one; an order that
    /// is not a permutation of the columns is refused.
    #[test]
    fn any_elimination_order_solves_the_same_qp() {
        let (p, q, a, b) = random_qp(7, &[0.3, -1.2, 0.8, 2.1, -0.4, 1.7, 0.9]);
        let mut amd = ReducedQp::new(&p, &a).unwrap();
        let want = amd
            .solve(&p.nzval, &q, &a.nzval, &b, 60, 1e-9, Start::Cold)
            .unwrap();
        let reversed: Vec<usize> = (0..7).rev().collect();
        let interleaved = [0, 6, 1, 5, 2, 4, 3];
        for order in [&reversed[..], &interleaved[..]] {
            let mut qp = ReducedQp::with_ordering(&p, &a, Some(order)).unwrap();
            let got = qp
                .solve(&p.nzval, &q, &a.nzval, &b, 60, 1e-9, Start::Cold)
                .unwrap();
            for (g, w) in got.x.iter().zip(&want.x) {
                assert!(
                    (g - w).abs() <= 1e-7 * (1.0 + w.abs()),
                    "{order:?}: {g} vs {w}"
                );
            }
        }
        for bad in [
            &[0, 1, 2, 3, 4, 5][..],
            &[0, 1, 2, 3, 4, 5, 5],
            &[0, 1, 2, 3, 4, 5, 7],
        ] {
            assert!(
                ReducedQp::with_ordering(&p, &a, Some(bad)).is_none(),
                "{bad:?}"
            );
        }
    }

    /// A start of the wrong length or with a non-finite value is refused and changes
    /// nothing; a fitting one is what the next warm solve starts from.
    #[test]
    fn load_start_checks_its_input() {
        let seed: Vec<f64> = (0..23)
            .map(|k| ((k * 29 % 23) as f64 / 11.0) - 1.0)
            .collect();
        let (p, q, a, b) = random_qp(8, &seed);
        let mut qp = ReducedQp::new(&p, &a).unwrap();
        assert!(qp.last_solution().is_none());
        assert!(!qp.load_start(&[0.0; 7], &vec![1.0; a.m]));
        assert!(!qp.load_start(&[0.0; 8], &vec![1.0; a.m + 1]));
        let mut z = vec![1.0; a.m];
        z[3] = f64::NAN;
        assert!(!qp.load_start(&[0.0; 8], &z));
        assert!(qp.last_solution().is_none());
        let cold = qp
            .solve(&p.nzval, &q, &a.nzval, &b, 60, 1e-9, Start::Cold)
            .unwrap();
        let (x, z) = qp.last_solution().unwrap();
        assert_eq!((x, z), (&cold.x[..], &cold.z[..]));
        let (x, z) = (cold.x.clone(), cold.z.clone());
        let mut other = ReducedQp::new(&p, &a).unwrap();
        assert!(other.load_start(&x, &z));
        let warm = other
            .solve(&p.nzval, &q, &a.nzval, &b, 60, 1e-9, Start::Previous)
            .unwrap();
        assert!(warm.iterations < cold.iterations);
        check_against_clarabel(&p, &q, &a, &b, &warm).unwrap();
    }

    /// The reduced solver's `sol` reaches Clarabel's optimal value and is feasible.
    fn check_against_clarabel(
        p: &CscMatrix<f64>,
        q: &[f64],
        a: &CscMatrix<f64>,
        b: &[f64],
        sol: &QpSolution,
    ) -> Result<(), TestCaseError> {
        let n = q.len();
        let (want, _) = clarabel_objective(p, q, a, b).expect("Clarabel solves");
        let x = &sol.x;
        let mut px = vec![0.0; n];
        for j in 0..n {
            for idx in p.colptr[j]..p.colptr[j + 1] {
                let i = p.rowval[idx];
                px[i] += p.nzval[idx] * x[j];
                if i != j {
                    px[j] += p.nzval[idx] * x[i];
                }
            }
        }
        let got: f64 = (0..n).map(|j| 0.5 * x[j] * px[j] + q[j] * x[j]).sum();
        prop_assert!(
            (got - want).abs() <= 1e-6 * (1.0 + want.abs()),
            "{got} vs {want}"
        );
        let mut ax = vec![0.0; a.m];
        for (j, xj) in x.iter().enumerate() {
            for idx in a.colptr[j]..a.colptr[j + 1] {
                ax[a.rowval[idx]] += a.nzval[idx] * xj;
            }
        }
        prop_assert!((ax[0] - b[0]).abs() <= 1e-7 * (1.0 + b[0].abs()));
        for i in 1..a.m {
            prop_assert!(ax[i] <= b[i] + 1e-7, "row {i}: {} > {}", ax[i], b[i]);
        }
        for &zi in &sol.z[1..] {
            prop_assert!(zi >= 0.0);
        }
        Ok(())
    }
}
