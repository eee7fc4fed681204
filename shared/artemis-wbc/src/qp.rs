//! The clarabel problem with a fixed sparsity pattern.
//!
//! clarabel solves `min ½xᵀPx + cᵀx s.t. Ax + s = b, s ∈ K`. The pattern of `P` (upper
//! triangle) and `A` is fixed when the problem is built; each tick only the values change
//! (`update_P/q/A/b`, presolve off, zeros kept), so the solver's symbolic factorisation is
//! reused. Values are assembled into dense row-major buffers and gathered into the CSC arrays
//! through precomputed index maps.
//!
//! clarabel is an interior-point method with no warm start: every solve starts from its own
//! initial point. That is the "cold start" that Section 4.2 had to force on OSQP at contact
//! changes; here it holds on every tick, so a contact change needs no special handling.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

/// Whether a status counts as a usable solution (full or reduced accuracy).
pub fn usable(status: SolverStatus) -> bool {
    matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved)
}

/// Outcome of one solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveInfo {
    /// clarabel's status.
    pub status: SolverStatus,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Wall-clock time of clarabel's `solve` (update and gather not included), s.
    pub solve_time: f64,
}

/// A QP with a fixed pattern. `n` variables, `m_eq` equality rows, then `m_ineq` rows of
/// `Ax ≤ b`.
pub struct FixedQp {
    n: usize,
    m: usize,
    m_eq: usize,
    /// Dense `P` (row-major, `n × n`, full symmetric); only the upper triangle is read.
    pub p_dense: Vec<f64>,
    /// Linear cost `c`.
    pub c: Vec<f64>,
    /// Dense `A` (row-major, `m × n`).
    pub a_dense: Vec<f64>,
    /// Right-hand side `b`.
    pub b: Vec<f64>,
    p: CscMatrix<f64>,
    a: CscMatrix<f64>,
    /// `(dense index, nz index)` for every stored entry of `P` and `A`.
    p_map: Vec<usize>,
    a_map: Vec<usize>,
    cones: [SupportedConeT<f64>; 2],
    settings: DefaultSettings<f64>,
    solver: Option<DefaultSolver<f64>>,
    /// The solution of the last successful solve.
    pub x: Vec<f64>,
}

impl std::fmt::Debug for FixedQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FixedQp")
            .field("n", &self.n)
            .field("m", &self.m)
            .field("m_eq", &self.m_eq)
            .field("nnz_p", &self.p.nzval.len())
            .field("nnz_a", &self.a.nzval.len())
            .finish()
    }
}

fn csc_from_mask(
    rows: usize,
    cols: usize,
    mask: impl Fn(usize, usize) -> bool,
) -> (CscMatrix<f64>, Vec<usize>) {
    let mut colptr = Vec::with_capacity(cols + 1);
    let mut rowval = Vec::new();
    let mut map = Vec::new();
    colptr.push(0);
    for c in 0..cols {
        for r in 0..rows {
            if mask(r, c) {
                rowval.push(r);
                map.push(r * cols + c);
            }
        }
        colptr.push(rowval.len());
    }
    let nz = rowval.len();
    (
        CscMatrix::new(rows, cols, colptr, rowval, vec![0.0; nz]),
        map,
    )
}

impl FixedQp {
    /// Builds the pattern. `p_mask(r, c)` (called for `r ≤ c`) and `a_mask(r, c)` say which
    /// entries may ever be non-zero.
    pub fn new(
        n: usize,
        m_eq: usize,
        m_ineq: usize,
        p_mask: impl Fn(usize, usize) -> bool,
        a_mask: impl Fn(usize, usize) -> bool,
        settings: DefaultSettings<f64>,
    ) -> FixedQp {
        let m = m_eq + m_ineq;
        let (p, p_map) = csc_from_mask(n, n, |r, c| r <= c && (r == c || p_mask(r, c)));
        let (a, a_map) = csc_from_mask(m, n, a_mask);
        FixedQp {
            n,
            m,
            m_eq,
            p_dense: vec![0.0; n * n],
            c: vec![0.0; n],
            a_dense: vec![0.0; m * n],
            b: vec![0.0; m],
            p,
            a,
            p_map,
            a_map,
            cones: [
                SupportedConeT::ZeroConeT(m_eq),
                SupportedConeT::NonnegativeConeT(m_ineq),
            ],
            settings,
            solver: None,
            x: vec![0.0; n],
        }
    }

    /// Number of variables.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Number of constraint rows.
    pub fn m(&self) -> usize {
        self.m
    }

    /// Number of equality rows.
    pub fn m_eq(&self) -> usize {
        self.m_eq
    }

    /// Zeroes the dense buffers before a new assembly.
    pub fn clear(&mut self) {
        self.p_dense.fill(0.0);
        self.c.fill(0.0);
        self.a_dense.fill(0.0);
        self.b.fill(0.0);
    }

    /// Adds `w·(jᵀj)` to `P` and `w·(r)·jᵀ` to `c` for one least-squares row
    /// `½·w·(j·x − r)²` whose non-zeros are `idx`/`val`.
    #[inline]
    pub fn add_row(&mut self, idx: &[usize], val: &[f64], r: f64, w: f64) {
        if w == 0.0 {
            return;
        }
        let n = self.n;
        for (a, &i) in idx.iter().enumerate() {
            let wi = w * val[a];
            if wi == 0.0 {
                continue;
            }
            self.c[i] -= wi * r;
            let row = &mut self.p_dense[i * n..(i + 1) * n];
            for (b, &j) in idx.iter().enumerate() {
                row[j] += wi * val[b];
            }
        }
    }

    /// Adds `w` to the diagonal entry `i` of `P` (a regularisation term `½·w·x_i²`).
    #[inline]
    pub fn add_diag(&mut self, i: usize, w: f64) {
        self.p_dense[i * self.n + i] += w;
    }

    /// Sets `A[r, c]`.
    #[inline]
    pub fn set_a(&mut self, r: usize, c: usize, v: f64) {
        self.a_dense[r * self.n + c] = v;
    }

    /// Copies the dense buffers into the CSC values (checking the pattern in debug builds and
    /// that everything is finite). [`FixedQp::solve`] does this first.
    pub fn gather(&mut self) -> Result<(), QpError> {
        for (k, &d) in self.p_map.iter().enumerate() {
            self.p.nzval[k] = self.p_dense[d];
        }
        for (k, &d) in self.a_map.iter().enumerate() {
            self.a.nzval[k] = self.a_dense[d];
        }
        if cfg!(debug_assertions) {
            // Everything assembled must fit the pattern.
            let mut count = 0;
            for r in 0..self.n {
                for c in r..self.n {
                    count += (self.p_dense[r * self.n + c] != 0.0) as usize;
                }
            }
            let stored = self.p.nzval.iter().filter(|x| **x != 0.0).count();
            if count != stored {
                return Err(QpError::Pattern("P"));
            }
            let count = self.a_dense.iter().filter(|x| **x != 0.0).count();
            let stored = self.a.nzval.iter().filter(|x| **x != 0.0).count();
            if count != stored {
                return Err(QpError::Pattern("A"));
            }
        }
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if !(finite(&self.p.nzval) && finite(&self.a.nzval) && finite(&self.c) && finite(&self.b)) {
            return Err(QpError::NonFinite);
        }
        Ok(())
    }

    /// Solves the assembled problem. The first call builds the solver (this allocates);
    /// later calls only update its values. On success the solution is in [`FixedQp::x`].
    pub fn solve(&mut self) -> Result<SolveInfo, QpError> {
        self.gather()?;
        if self.solver.is_none() {
            let s = DefaultSolver::new(
                &self.p,
                &self.c,
                &self.a,
                &self.b,
                &self.cones,
                self.settings.clone(),
            )
            .map_err(|e| QpError::Setup(e.to_string()))?;
            self.solver = Some(s);
        } else if let Some(s) = self.solver.as_mut() {
            s.update_P(&self.p.nzval)
                .and_then(|_| s.update_q(&self.c))
                .and_then(|_| s.update_A(&self.a.nzval))
                .and_then(|_| s.update_b(&self.b))
                .map_err(|e| QpError::Setup(e.to_string()))?;
        }
        let Some(s) = self.solver.as_mut() else {
            return Err(QpError::Setup("no solver".into()));
        };
        // Timed here: clarabel's own `solve_time` adds its one-off setup time to every solve.
        let t0 = std::time::Instant::now();
        s.solve();
        let solve_time = t0.elapsed().as_secs_f64();
        let sol = &s.solution;
        let info = SolveInfo {
            status: sol.status,
            iterations: sol.iterations,
            solve_time,
        };
        if usable(sol.status) && sol.x.iter().all(|v| v.is_finite()) {
            self.x.copy_from_slice(&sol.x);
            Ok(info)
        } else {
            Err(QpError::Failed(info))
        }
    }

    /// The CSC data of the last assembled problem, for export: `(P upper, c, A, b)`.
    pub fn csc(&self) -> (&CscMatrix<f64>, &[f64], &CscMatrix<f64>, &[f64]) {
        (&self.p, &self.c, &self.a, &self.b)
    }
}

/// Why a solve produced no solution.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QpError {
    /// An assembled entry falls outside the fixed pattern (a bug in the assembly).
    #[error("assembled {0} has an entry outside its fixed sparsity pattern")]
    Pattern(&'static str),
    /// NaN or infinity in the problem data.
    #[error("problem data is not finite")]
    NonFinite,
    /// clarabel refused the problem or an update.
    #[error("solver setup: {0}")]
    Setup(String),
    /// The dynamics could not be condensed (`M` not positive definite).
    #[error(transparent)]
    Condense(#[from] crate::condensed::CondenseError),
    /// clarabel ran but returned no usable solution.
    #[error("solver returned {:?} after {} iterations", .0.status, .0.iterations)]
    Failed(SolveInfo),
}
