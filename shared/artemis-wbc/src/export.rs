//! QP export for offline solver comparisons (issue 10 benchmarks).
//!
//! Format: JSON Lines, one QP per line, in clarabel's form
//! `min ½xᵀPx + qᵀx  s.t.  Ax + s = b,  s ∈ {0}^zero × R₊^nonneg`:
//! ```json
//! {"t": 1.234, "n": 58, "m": 90, "zero": 26, "nonneg": 64,
//!  "P": {"colptr": [...], "rowval": [...], "nzval": [...]},   // upper triangle, CSC
//!  "q": [...],
//!  "A": {"colptr": [...], "rowval": [...], "nzval": [...]},   // CSC, m × n
//!  "b": [...], "solve_time": 0.00031, "iterations": 8}
//! ```
//! The first `zero` rows are equalities `A_i x = b_i`, the remaining `nonneg` rows are
//! `A_i x ≤ b_i`: in OSQP's `l ≤ Ax ≤ u` form, `l = b, u = b` for the first and `l = −∞,
//! u = b` for the rest. `t` is the robot time of the solve, s.

use std::io::Write;

use crate::qp::FixedQp;

/// Writes the last assembled QP of `qp` as one JSON line. Not for the hot loop: it allocates.
pub fn write_record(
    out: &mut impl Write,
    qp: &FixedQp,
    t: f64,
    solve_time: f64,
    iterations: u32,
) -> std::io::Result<()> {
    let (p, q, a, b) = qp.csc();
    let csc = |m: &clarabel::algebra::CscMatrix<f64>| serde_json::json!({"colptr": m.colptr, "rowval": m.rowval, "nzval": m.nzval});
    let rec = serde_json::json!({
        "t": t,
        "n": qp.n(),
        "m": qp.m(),
        "zero": qp.m_eq(),
        "nonneg": qp.m() - qp.m_eq(),
        "P": csc(p),
        "q": q,
        "A": csc(a),
        "b": b,
        "solve_time": solve_time,
        "iterations": iterations,
    });
    serde_json::to_writer(&mut *out, &rec)?;
    out.write_all(b"\n")
}
