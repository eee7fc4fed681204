//! The condensed form of the whole-body QP: `q̈` eliminated through the floating-base dynamics.
//!
//! The full QP has `x = [q̈ (nv), y]` with `y = [f, τ]`, the dynamics as its `nv` equality rows
//! `M q̈ + E y = b_eq` (`E = [−J_cᵀ, −Sᵀ]`, `b_eq = −h`), and inequality rows on `y` only. With
//! `M` symmetric positive definite, `q̈ = c₀ + K y`, `c₀ = M⁻¹ b_eq`, `K = −M⁻¹ E`, so the QP in
//! `y` alone is
//!
//! ```text
//! min ½ yᵀ P' y + q'ᵀ y   s.t.  A_in,y y ≤ b_in,
//! P' = Kᵀ P_qq K + Kᵀ P_qy + P_yq K + P_yy,   q' = Kᵀ (P_qq c₀ + c_q) + P_yq c₀ + c_y.
//! ```
//!
//! It has 32 variables and 64 sparse inequality rows instead of 58 variables, 26 dense
//! equality rows and 64 inequality rows, so each interior-point iteration factors a 96 × 96 KKT
//! matrix with a dense 32 × 32 block instead of a 148 × 148 one whose `q̈`–dynamics part (52
//! rows) fills in. The dynamics hold to rounding through the `M` solve (as they do in the full
//! form once the interior point method takes a full step). The price is one 26 × 26 Cholesky
//! factorisation and the products above per QP, outside the solver.
//!
//! Everything here works on dense row-major buffers preallocated in [`Condensed::new`]; a
//! condensation allocates nothing.

/// Why a problem could not be condensed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CondenseError {
    /// `M` (the leading block of the equality rows) is not positive definite.
    #[error("the mass matrix block is not positive definite")]
    NotPositiveDefinite,
    /// An inequality row involves `q̈`.
    #[error("inequality row {0} involves q̈; only rows on the other variables condense")]
    InequalityOnQdd(usize),
}

/// Workspace and result of one condensation.
#[derive(Debug, Clone)]
pub struct Condensed {
    nv: usize,
    ny: usize,
    m_in: usize,
    /// Cholesky factor of `M` (lower, row-major `nv × nv`).
    l: Vec<f64>,
    /// `K` (row-major `nv × ny`).
    pub k: Vec<f64>,
    /// `c₀`.
    pub c0: Vec<f64>,
    g: Vec<f64>,
    w: Vec<f64>,
    rhs: Vec<f64>,
    out: Vec<f64>,
    /// `P'` (row-major `ny × ny`, full symmetric).
    pub p: Vec<f64>,
    /// `q'`.
    pub q: Vec<f64>,
    /// `A_in,y` (row-major `m_in × ny`).
    pub a: Vec<f64>,
    /// `b_in`.
    pub b: Vec<f64>,
}

impl Condensed {
    /// Workspace for `nv` eliminated variables, `ny` kept ones and `m_in` inequality rows.
    pub fn new(nv: usize, ny: usize, m_in: usize) -> Condensed {
        Condensed {
            nv,
            ny,
            m_in,
            l: vec![0.0; nv * nv],
            k: vec![0.0; nv * ny],
            c0: vec![0.0; nv],
            g: vec![0.0; nv * ny],
            w: vec![0.0; nv],
            rhs: vec![0.0; nv],
            out: vec![0.0; nv],
            p: vec![0.0; ny * ny],
            q: vec![0.0; ny],
            a: vec![0.0; m_in * ny],
            b: vec![0.0; m_in],
        }
    }

    /// Kept variables.
    pub fn ny(&self) -> usize {
        self.ny
    }

    /// Condenses the full problem given densely: `p` (`n × n`, row-major; only its upper
    /// triangle is read, as clarabel reads it), `c` (`n`), `a` (`(nv + m_in) × n`, the `nv`
    /// equality rows first) and `b`, with `n = nv + ny`.
    pub fn condense(
        &mut self,
        p: &[f64],
        c: &[f64],
        a: &[f64],
        b: &[f64],
    ) -> Result<(), CondenseError> {
        let (nv, ny, n) = (self.nv, self.ny, self.nv + self.ny);
        debug_assert_eq!(p.len(), n * n);
        let p = |i: usize, j: usize| if i <= j { p[i * n + j] } else { p[j * n + i] };
        debug_assert_eq!(a.len(), (nv + self.m_in) * n);
        // Cholesky M = L Lᵀ (M is the leading nv × nv block of the equality rows).
        for i in 0..nv {
            for j in 0..=i {
                let mut s = a[i * n + j];
                for k in 0..j {
                    s -= self.l[i * nv + k] * self.l[j * nv + k];
                }
                if i == j {
                    if s <= 0.0 || !s.is_finite() {
                        return Err(CondenseError::NotPositiveDefinite);
                    }
                    self.l[i * nv + i] = s.sqrt();
                } else {
                    self.l[i * nv + j] = s / self.l[j * nv + j];
                }
            }
        }
        // c₀ = M⁻¹ b_eq and K = −M⁻¹ E, E = A_eq[:, nv..].
        cholesky_solve(&self.l, nv, &b[..nv], &mut self.w, &mut self.c0);
        for col in 0..ny {
            for r in 0..nv {
                self.rhs[r] = -a[r * n + nv + col];
            }
            cholesky_solve(&self.l, nv, &self.rhs, &mut self.w, &mut self.out);
            for r in 0..nv {
                self.k[r * ny + col] = self.out[r];
            }
        }
        // G = P_qq K + P_qy (nv × ny).
        for r in 0..nv {
            for col in 0..ny {
                let mut s = p(r, nv + col);
                for j in 0..nv {
                    s += p(r, j) * self.k[j * ny + col];
                }
                self.g[r * ny + col] = s;
            }
        }
        // P' = Kᵀ G + P_yq K + P_yy (symmetric: fill the upper triangle, mirror).
        for i in 0..ny {
            for j in i..ny {
                let mut s = p(nv + i, nv + j);
                for r in 0..nv {
                    s +=
                        self.k[r * ny + i] * self.g[r * ny + j] + p(nv + i, r) * self.k[r * ny + j];
                }
                self.p[i * ny + j] = s;
                self.p[j * ny + i] = s;
            }
        }
        // q' = Kᵀ (P_qq c₀ + c_q) + P_yq c₀ + c_y.
        for r in 0..nv {
            let mut s = c[r];
            for j in 0..nv {
                s += p(r, j) * self.c0[j];
            }
            self.w[r] = s;
        }
        for i in 0..ny {
            let mut s = c[nv + i];
            for r in 0..nv {
                s += self.k[r * ny + i] * self.w[r] + p(nv + i, r) * self.c0[r];
            }
            self.q[i] = s;
        }
        // The inequality rows, on y only.
        for i in 0..self.m_in {
            let row = &a[(nv + i) * n..(nv + i + 1) * n];
            if row[..nv].iter().any(|x| *x != 0.0) {
                return Err(CondenseError::InequalityOnQdd(nv + i));
            }
            self.a[i * ny..(i + 1) * ny].copy_from_slice(&row[nv..]);
            self.b[i] = b[nv + i];
        }
        Ok(())
    }

    /// The full solution `[q̈, y]` from `y` into `x` (`nv + ny`).
    pub fn expand(&self, y: &[f64], x: &mut [f64]) {
        let (nv, ny) = (self.nv, self.ny);
        for r in 0..nv {
            let mut s = self.c0[r];
            for i in 0..ny {
                s += self.k[r * ny + i] * y[i];
            }
            x[r] = s;
        }
        x[nv..nv + ny].copy_from_slice(&y[..ny]);
    }
}

/// Solves `L Lᵀ z = rhs` into `out` (`L` lower, row-major `n × n`; `tmp` has `n`).
fn cholesky_solve(l: &[f64], n: usize, rhs: &[f64], tmp: &mut [f64], out: &mut [f64]) {
    for i in 0..n {
        let mut s = rhs[i];
        for k in 0..i {
            s -= l[i * n + k] * tmp[k];
        }
        tmp[i] = s / l[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = tmp[i];
        for k in i + 1..n {
            s -= l[k * n + i] * out[k];
        }
        out[i] = s / l[i * n + i];
    }
}
