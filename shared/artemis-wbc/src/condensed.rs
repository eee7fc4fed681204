//! The condensed form of the whole-body QP: `q̈` eliminated through the floating-base dynamics.
//!
//! The full QP has `x = [q̈ (nv), y]` with `y = [f, τ, s]`, the dynamics as its `nv` equality
//! rows `M q̈ + E y = b_eq` (`E = [−J_cᵀ, −Sᵀ, 0]`, `b_eq = −h`), and inequality rows
//! `A_q q̈ + A_y y ≤ b_in`. With `M` symmetric positive definite, `q̈ = c₀ + K y`,
//! `c₀ = M⁻¹ b_eq`, `K = −M⁻¹ E`, so the QP in `y` alone is
//!
//! ```text
//! min ½ yᵀ P' y + q'ᵀ y   s.t.  (A_y + A_q K) y ≤ b_in − A_q c₀,
//! P' = Kᵀ P_qq K + Kᵀ P_qy + P_yq K + P_yy,   q' = Kᵀ (P_qq c₀ + c_q) + P_yq c₀ + c_y.
//! ```
//!
//! It has 58 variables and no equality rows instead of 84 variables and 26 dense equality rows;
//! the joint-limit and self-collision rows (which bound `q̈`) become dense rows in `y`, the
//! others stay sparse. The
//! dynamics hold to rounding through the `M` solve (as they do in the full form once the
//! interior point method takes a full step). The price is one 26 × 26 Cholesky factorisation
//! and the products above per QP, outside the solver.
//!
//! Everything here works on dense row-major buffers preallocated in [`Condensed::new`]; a
//! condensation allocates nothing.

/// Why a problem could not be condensed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CondenseError {
    /// `M` (the leading block of the equality rows) is not positive definite.
    #[error("the mass matrix block is not positive definite")]
    NotPositiveDefinite,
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
    pqq: Vec<f64>,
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
            pqq: vec![0.0; nv * nv],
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
    /// equality rows first) and `b`, with `n = nv + ny`. Every product is written as row
    /// updates (`y += α x` over contiguous rows), which the compiler vectorises.
    pub fn condense(
        &mut self,
        p: &[f64],
        c: &[f64],
        a: &[f64],
        b: &[f64],
    ) -> Result<(), CondenseError> {
        let (nv, ny, n) = (self.nv, self.ny, self.nv + self.ny);
        debug_assert_eq!(p.len(), n * n);
        debug_assert_eq!(a.len(), (nv + self.m_in) * n);
        let pu = |i: usize, j: usize| if i <= j { p[i * n + j] } else { p[j * n + i] };
        // P_qq, full symmetric, from the upper triangle.
        for i in 0..nv {
            for j in 0..nv {
                self.pqq[i * nv + j] = pu(i, j);
            }
        }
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
        // [K | c₀] = M⁻¹ [−E | b_eq], all columns at once: forward L Z = R, then Lᵀ X = Z.
        // K is row-major nv × ny; c₀ rides along.
        for i in 0..nv {
            let (done, rest) = self.k.split_at_mut(i * ny);
            let row = &mut rest[..ny];
            for (x, e) in row.iter_mut().zip(&a[i * n + nv..(i + 1) * n]) {
                *x = -e;
            }
            let mut c0 = b[i];
            for k in 0..i {
                let f = self.l[i * nv + k];
                axpy(row, -f, &done[k * ny..(k + 1) * ny]);
                c0 -= f * self.c0[k];
            }
            let d = 1.0 / self.l[i * nv + i];
            row.iter_mut().for_each(|x| *x *= d);
            self.c0[i] = c0 * d;
        }
        for i in (0..nv).rev() {
            let (head, tail) = self.k.split_at_mut((i + 1) * ny);
            let row = &mut head[i * ny..];
            let mut c0 = self.c0[i];
            for k in i + 1..nv {
                let f = self.l[k * nv + i];
                axpy(row, -f, &tail[(k - i - 1) * ny..(k - i) * ny]);
                c0 -= f * self.c0[k];
            }
            let d = 1.0 / self.l[i * nv + i];
            row.iter_mut().for_each(|x| *x *= d);
            self.c0[i] = c0 * d;
        }
        // G = P_qq K + P_qy (row-major nv × ny).
        for r in 0..nv {
            let g = &mut self.g[r * ny..(r + 1) * ny];
            for (j, x) in g.iter_mut().enumerate() {
                *x = pu(r, nv + j);
            }
            for j in 0..nv {
                let f = self.pqq[r * nv + j];
                if f != 0.0 {
                    axpy(g, f, &self.k[j * ny..(j + 1) * ny]);
                }
            }
        }
        // P' = Kᵀ G + P_yq K + P_yy (row-major ny × ny; clarabel reads the upper triangle).
        for i in 0..ny {
            for j in 0..ny {
                self.p[i * ny + j] = pu(nv + i, nv + j);
            }
        }
        for r in 0..nv {
            let g = &self.g[r * ny..(r + 1) * ny];
            let k = &self.k[r * ny..(r + 1) * ny];
            for i in 0..ny {
                let (kri, pyq) = (k[i], pu(r, nv + i));
                let row = &mut self.p[i * ny..(i + 1) * ny];
                if kri != 0.0 {
                    axpy(row, kri, g);
                }
                if pyq != 0.0 {
                    axpy(row, pyq, k);
                }
            }
        }
        // q' = Kᵀ (P_qq c₀ + c_q) + P_yq c₀ + c_y.
        for (r, (w, cr)) in self.w.iter_mut().zip(&c[..nv]).enumerate() {
            let row = &self.pqq[r * nv..(r + 1) * nv];
            *w = row.iter().zip(&self.c0).fold(*cr, |s, (a, b)| s + a * b);
        }
        self.q.copy_from_slice(&c[nv..n]);
        for r in 0..nv {
            let k = &self.k[r * ny..(r + 1) * ny];
            axpy(&mut self.q, self.w[r], k);
            for i in 0..ny {
                self.q[i] += pu(r, nv + i) * self.c0[r];
            }
        }
        // The inequality rows: A_q q̈ + A_y y ≤ b becomes (A_y + A_q K) y ≤ b − A_q c₀.
        for i in 0..self.m_in {
            let row = &a[(nv + i) * n..(nv + i + 1) * n];
            let out = &mut self.a[i * ny..(i + 1) * ny];
            out.copy_from_slice(&row[nv..]);
            let mut bi = b[nv + i];
            for (r, &x) in row[..nv].iter().enumerate() {
                if x != 0.0 {
                    axpy(out, x, &self.k[r * ny..(r + 1) * ny]);
                    bi -= x * self.c0[r];
                }
            }
            self.b[i] = bi;
        }
        Ok(())
    }

    /// The full solution `[q̈, y]` from `y` into `x` (`nv + ny`).
    pub fn expand(&self, y: &[f64], x: &mut [f64]) {
        let (nv, ny) = (self.nv, self.ny);
        for (r, xr) in x[..nv].iter_mut().enumerate() {
            let k = &self.k[r * ny..(r + 1) * ny];
            *xr = k.iter().zip(y).fold(self.c0[r], |s, (a, b)| s + a * b);
        }
        x[nv..nv + ny].copy_from_slice(&y[..ny]);
    }
}

/// `y += α x`.
#[inline]
fn axpy(y: &mut [f64], alpha: f64, x: &[f64]) {
    for (y, x) in y.iter_mut().zip(x) {
        *y += alpha * x;
    }
}
