//! Offline bench of the whole-body QP on exported problems (`docs/QP-EXPORT.md`).
//!
//! [`run`] solves every record of an export with one clarabel configuration, either the way the
//! controller does (one solver built from the first record, then only its values updated:
//! `update_P/q/A/b`, so the equilibration of the first QP is reused, as online) or with a fresh
//! solver per QP. Each solve is timed with `Instant` around `solve()` alone, as the controller
//! times it. [`accuracy`] compares solutions with a reference (the controller's own solutions
//! from the file, or another run) and measures the dynamics residual and the bound violation on
//! the original problem. [`eliminate_tau`] is a structural variant: the joint torques are
//! substituted out through the 20 actuated rows of the dynamics.

use std::collections::BTreeMap;
use std::time::Instant;

use artemis_wbc::export::{Csc, QpRecord};
use clarabel::solver::{DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver};

/// One configuration to bench.
#[derive(Debug, Clone)]
pub struct Variant {
    /// Name in the tables.
    pub name: String,
    /// clarabel's settings.
    pub settings: DefaultSettings<f64>,
    /// A fresh solver per QP instead of value updates of one solver.
    pub fresh: bool,
    /// Solve the problem with τ eliminated ([`eliminate_tau`]).
    pub eliminate_tau: bool,
    /// Solve the condensed problem, q̈ eliminated ([`condense`]).
    pub condense: bool,
}

/// The outcome of one solve.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Solve {
    /// The record's `seq`.
    pub seq: u64,
    /// Solve time, s (with a transformation's own time, `prep`, added).
    pub time: f64,
    /// Time of the per-QP transformation the controller would have to do (condensing), s.
    pub prep: f64,
    /// Interior-point iterations.
    pub iterations: u32,
    /// clarabel's status (`Debug` name).
    pub status: String,
    /// The solution in the original variables (`None` unless Solved or AlmostSolved).
    pub x: Option<Vec<f64>>,
}

/// Applies `key=value` to a settings builder. Keys: `tol` (gap abs/rel and feasibility
/// together) and clarabel's own names `tol_gap_abs`, `tol_gap_rel`, `tol_feas`,
/// `tol_ktratio`, `max_iter`, `time_limit`, `equilibrate` (`equilibrate_enable`),
/// `equilibrate_max_iter`, `iterative_refinement` (`iterative_refinement_enable`),
/// `static_reg` (constant; 0 disables), `dynamic_reg` (bool), `presolve` (bool),
/// `direct_solve_method`, `max_step_fraction`.
pub fn apply(b: &mut DefaultSettingsBuilder<f64>, key: &str, value: &str) -> Result<(), String> {
    let f = || {
        value
            .parse::<f64>()
            .map_err(|_| format!("{key}={value}: expected a number"))
    };
    let t = || match value {
        "true" | "on" | "1" => Ok(true),
        "false" | "off" | "0" => Ok(false),
        _ => Err(format!("{key}={value}: expected true or false")),
    };
    let u = || {
        value
            .parse::<u32>()
            .map_err(|_| format!("{key}={value}: expected a whole number"))
    };
    match key {
        "tol" => {
            let x = f()?;
            b.tol_gap_abs(x).tol_gap_rel(x).tol_feas(x);
        }
        "tol_gap_abs" => {
            b.tol_gap_abs(f()?);
        }
        "tol_gap_rel" => {
            b.tol_gap_rel(f()?);
        }
        "tol_feas" => {
            b.tol_feas(f()?);
        }
        "tol_ktratio" => {
            b.tol_ktratio(f()?);
        }
        "max_iter" => {
            b.max_iter(u()?);
        }
        "time_limit" => {
            b.time_limit(f()?);
        }
        "equilibrate" | "equilibrate_enable" => {
            b.equilibrate_enable(t()?);
        }
        "equilibrate_max_iter" => {
            b.equilibrate_max_iter(u()?);
        }
        "iterative_refinement" | "iterative_refinement_enable" => {
            b.iterative_refinement_enable(t()?);
        }
        "static_reg" => {
            let x = f()?;
            b.static_regularization_enable(x > 0.0);
            if x > 0.0 {
                b.static_regularization_constant(x);
            }
        }
        "dynamic_reg" => {
            b.dynamic_regularization_enable(t()?);
        }
        "presolve" => {
            b.presolve_enable(t()?);
        }
        "direct_solve_method" => {
            b.direct_solve_method(value.to_string());
        }
        "max_step_fraction" => {
            b.max_step_fraction(f()?);
        }
        other => return Err(format!("unknown setting {other:?}")),
    }
    Ok(())
}

/// Builds a variant from a base builder and `key=value,key=value` (also `mode=fresh|update`,
/// `eliminate_tau=true` and `condense=true`).
pub fn variant(
    name: &str,
    base: &DefaultSettingsBuilder<f64>,
    spec: &str,
) -> Result<Variant, String> {
    let mut b = base.clone();
    let (mut fresh, mut eliminate, mut condense) = (false, false, false);
    // `condense=` may come twice (the configured default, then the variant's own).
    for kv in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let (k, v) = kv
            .split_once('=')
            .ok_or_else(|| format!("{kv:?}: expected key=value"))?;
        match k {
            "mode" => {
                fresh = match v {
                    "fresh" => true,
                    "update" => false,
                    _ => return Err(format!("mode={v}: expected fresh or update")),
                }
            }
            "eliminate_tau" => eliminate = v == "true",
            "condense" => condense = v == "true",
            _ => apply(&mut b, k, v)?,
        }
    }
    let settings = b.build().map_err(|e| format!("{name}: {e}"))?;
    Ok(Variant {
        name: name.to_string(),
        settings,
        fresh,
        eliminate_tau: eliminate,
        condense,
    })
}

/// How to get the full solution back from a transformed problem.
#[derive(Debug, Clone)]
pub enum Back {
    /// τ was eliminated.
    Tau(Recover),
    /// q̈ was eliminated: `q̈ = c₀ + K y` (the condensation that did it).
    Qdd(Box<artemis_wbc::condensed::Condensed>),
}

impl Back {
    /// The full `x`.
    pub fn full(&self, y: &[f64]) -> Vec<f64> {
        match self {
            Back::Tau(r) => r.full(y),
            Back::Qdd(c) => {
                let mut x = vec![0.0; c.c0.len() + y.len()];
                c.expand(y, &mut x);
                x
            }
        }
    }
}

/// The condensed problem of a WBC record (`artemis_wbc::condensed`): q̈ eliminated through the
/// dynamics, 32 variables, no equality rows. The pattern: `P'` dense upper triangle, `A'` the
/// stored entries of the original inequality rows on the kept columns.
/// The third value is the time of the condensation proper (`Condensed::condense`), s: the
/// work the controller would add per QP.
pub fn condense(r: &QpRecord) -> Result<(QpRecord, Back, f64), String> {
    let [_, nv] = *r.blocks.get("qdd").ok_or("the record has no qdd block")?;
    if r.zero != nv {
        return Err("condensing needs exactly one equality row per q̈".into());
    }
    let (n, m) = (r.n, r.m);
    let ny = n - nv;
    let (a, sa) = dense(&r.a, m, n);
    let (pu, _) = dense(&r.p, n, n);
    let mut p = pu.clone();
    for i in 0..n {
        for j in 0..i {
            p[i * n + j] = pu[j * n + i];
        }
    }
    let mut c = artemis_wbc::condensed::Condensed::new(nv, ny, m - nv);
    let t0 = Instant::now();
    c.condense(&p, &r.q, &a, &r.b).map_err(|e| e.to_string())?;
    let prep = t0.elapsed().as_secs_f64();
    // Dense upper triangle (csc() keeps only the flagged entries).
    let upper: Vec<bool> = (0..ny * ny).map(|k| k / ny <= k % ny).collect();
    let mi = m - nv;
    let asx: Vec<bool> = (0..mi * ny)
        .map(|k| sa[(nv + k / ny) * n + nv + k % ny])
        .collect();
    let mut blocks = BTreeMap::new();
    for (k, [s0, s1]) in &r.blocks {
        if k != "qdd" {
            blocks.insert(k.clone(), [s0 - nv, s1 - nv]);
        }
    }
    Ok((
        QpRecord {
            format: r.format.clone(),
            seq: r.seq,
            t: r.t,
            n: ny,
            m: mi,
            zero: 0,
            nonneg: mi,
            blocks,
            p: csc(&c.p, &upper, ny, ny),
            q: c.q.clone(),
            a: csc(&c.a, &asx, mi, ny),
            b: c.b.clone(),
            x: None,
            status: r.status.clone(),
            iterations: r.iterations,
            solve_time: r.solve_time,
        },
        Back::Qdd(Box::new(c.clone())),
        prep,
    ))
}

/// How to get the torques back from a problem with τ eliminated: per torque, its dynamics row
/// over the remaining variables, that row's `b` and τ's coefficient.
#[derive(Debug, Clone)]
pub struct Recover {
    n_full: usize,
    tau0: usize,
    rows: Vec<(Vec<f64>, f64, f64)>,
}

impl Recover {
    /// The full `x` (with τ) from the reduced solution.
    pub fn full(&self, y: &[f64]) -> Vec<f64> {
        let mut x = vec![0.0; self.n_full];
        x[..y.len()].copy_from_slice(y);
        for (j, (row, b, a)) in self.rows.iter().enumerate() {
            let s: f64 = row.iter().zip(y).map(|(r, v)| r * v).sum();
            x[self.tau0 + j] = (b - s) / a;
        }
        x
    }
}

fn dense(c: &Csc, rows: usize, cols: usize) -> (Vec<f64>, Vec<bool>) {
    let mut v = vec![0.0; rows * cols];
    let mut s = vec![false; rows * cols];
    for col in 0..cols {
        for k in c.colptr[col]..c.colptr[col + 1] {
            v[c.rowval[k] * cols + col] = c.nzval[k];
            s[c.rowval[k] * cols + col] = true;
        }
    }
    (v, s)
}

fn csc(v: &[f64], s: &[bool], rows: usize, cols: usize) -> Csc {
    let mut out = Csc {
        colptr: vec![0],
        rowval: vec![],
        nzval: vec![],
    };
    for col in 0..cols {
        for r in 0..rows {
            if s[r * cols + col] {
                out.rowval.push(r);
                out.nzval.push(v[r * cols + col]);
            }
        }
        out.colptr.push(out.rowval.len());
    }
    out
}

/// Substitutes the torques out of a WBC record: each τ_j appears in exactly one equality row
/// (`… + a·τ_j = b`, the actuated rows of `M q̈ + h = Sᵀτ + J_cᵀf`) and, with coefficient
/// `±1`, in its bound rows. The τ columns and their equality rows go; each bound row becomes a
/// dense row over `(q̈, f)`. The pattern depends only on the record's pattern, so every record
/// of a run reduces to the same pattern. τ must have no cost.
pub fn eliminate_tau(r: &QpRecord) -> Result<(QpRecord, Recover), String> {
    let [t0, t1] = *r.blocks.get("tau").ok_or("the record has no tau block")?;
    if t1 != r.n {
        return Err("tau must be the last block".into());
    }
    let (n, m) = (r.n, r.m);
    let (a, sa) = dense(&r.a, m, n);
    let (p, sp) = dense(&r.p, n, n);
    for i in 0..n {
        for j in t0..n {
            if p[i * n + j] != 0.0 || p[j * n + i] != 0.0 {
                return Err("tau has a cost; cannot eliminate it".into());
            }
        }
    }
    if r.q[t0..].iter().any(|x| *x != 0.0) {
        return Err("tau has a linear cost; cannot eliminate it".into());
    }
    let mut eq_row = vec![usize::MAX; n - t0];
    for (j, e) in eq_row.iter_mut().enumerate() {
        let rows: Vec<usize> = (0..r.zero).filter(|&i| sa[i * n + t0 + j]).collect();
        if rows.len() != 1 || a[rows[0] * n + t0 + j] == 0.0 {
            return Err(format!("tau {j} is not in exactly one equality row"));
        }
        *e = rows[0];
        if (0..n - t0).any(|k| k != j && sa[rows[0] * n + t0 + k]) {
            return Err("an equality row holds two torques".into());
        }
    }
    let ny = t0;
    let mut rows = Vec::new();
    for (j, &e) in eq_row.iter().enumerate() {
        rows.push((a[e * n..e * n + ny].to_vec(), r.b[e], a[e * n + t0 + j]));
    }
    // New rows: the equalities without τ, then every inequality with τ substituted.
    let keep_eq: Vec<usize> = (0..r.zero).filter(|i| !eq_row.contains(i)).collect();
    let ineq: Vec<usize> = (r.zero..m).collect();
    let mr = keep_eq.len() + ineq.len();
    let mut av = vec![0.0; mr * ny];
    let mut asx = vec![false; mr * ny];
    let mut b = vec![0.0; mr];
    for (k, &i) in keep_eq.iter().chain(ineq.iter()).enumerate() {
        b[k] = r.b[i];
        for c in 0..ny {
            av[k * ny + c] = a[i * n + c];
            asx[k * ny + c] = sa[i * n + c];
        }
        for (j, &e) in eq_row.iter().enumerate() {
            if !sa[i * n + t0 + j] {
                continue;
            }
            let s = a[i * n + t0 + j] / a[e * n + t0 + j];
            for c in 0..ny {
                av[k * ny + c] -= s * a[e * n + c];
                asx[k * ny + c] |= sa[e * n + c];
            }
            b[k] -= s * r.b[e];
        }
    }
    let mut blocks = BTreeMap::new();
    for (k, v) in &r.blocks {
        if k != "tau" {
            blocks.insert(k.clone(), *v);
        }
    }
    // P restricted to (q̈, f): τ has no cost.
    let mut pv = vec![0.0; ny * ny];
    let mut ps = vec![false; ny * ny];
    for i in 0..ny {
        for j in 0..ny {
            pv[i * ny + j] = p[i * n + j];
            ps[i * ny + j] = sp[i * n + j];
        }
    }
    let out = QpRecord {
        format: r.format.clone(),
        seq: r.seq,
        t: r.t,
        n: ny,
        m: mr,
        zero: keep_eq.len(),
        nonneg: ineq.len(),
        blocks,
        p: csc(&pv, &ps, ny, ny),
        q: r.q[..ny].to_vec(),
        a: csc(&av, &asx, mr, ny),
        b,
        x: None,
        status: r.status.clone(),
        iterations: r.iterations,
        solve_time: r.solve_time,
    };
    Ok((
        out,
        Recover {
            n_full: n,
            tau0: t0,
            rows,
        },
    ))
}

fn usable(status: clarabel::solver::SolverStatus) -> bool {
    artemis_wbc::usable(status)
}

/// Solves every record with `v`, in order.
pub fn run(records: &[QpRecord], v: &Variant) -> Result<Vec<Solve>, String> {
    let prepared: Vec<(QpRecord, Option<Back>, f64)> = if v.eliminate_tau {
        records
            .iter()
            .map(|r| eliminate_tau(r).map(|(q, rec)| (q, Some(Back::Tau(rec)), 0.0)))
            .collect::<Result<_, _>>()?
    } else if v.condense {
        records
            .iter()
            .map(|r| condense(r).map(|(q, b, t)| (q, Some(b), t)))
            .collect::<Result<_, _>>()?
    } else {
        records.iter().map(|r| (r.clone(), None, 0.0)).collect()
    };
    let mut out = Vec::with_capacity(records.len());
    let mut solver: Option<DefaultSolver<f64>> = None;
    for (r, recover, prep) in &prepared {
        let s = match (&mut solver, v.fresh) {
            (Some(s), false) => {
                let ok = s
                    .update_P(&r.p.nzval)
                    .and_then(|_| s.update_q(&r.q))
                    .and_then(|_| s.update_A(&r.a.nzval))
                    .and_then(|_| s.update_b(&r.b));
                if let Err(e) = ok {
                    return Err(format!("{}: update refused: {e}", v.name));
                }
                s
            }
            (slot, _) => {
                *slot = Some(r.solver(v.settings.clone())?);
                slot.as_mut().ok_or("no solver")?
            }
        };
        let t0 = Instant::now();
        s.solve();
        let time = t0.elapsed().as_secs_f64();
        let sol = &s.solution;
        let x = usable(sol.status).then(|| match recover {
            Some(rec) => rec.full(&sol.x),
            None => sol.x.clone(),
        });
        out.push(Solve {
            seq: r.seq,
            time: time + prep,
            prep: *prep,
            iterations: sol.iterations,
            status: format!("{:?}", sol.status),
            x,
        });
    }
    Ok(out)
}

/// Quantile (nearest rank) of sorted data.
pub fn quantile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let k = ((p * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[k - 1]
}

/// Timing and status figures of one run.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Timing {
    /// Median solve time, s.
    pub median: f64,
    /// 99th percentile, s.
    pub p99: f64,
    /// Maximum, s.
    pub max: f64,
    /// Median iterations.
    pub iter_median: f64,
    /// Maximum iterations.
    pub iter_max: u32,
    /// Count per status.
    pub status: BTreeMap<String, usize>,
}

/// Timing and status figures of `solves`.
pub fn timing(solves: &[Solve]) -> Timing {
    let mut t: Vec<f64> = solves.iter().map(|s| s.time).collect();
    t.sort_by(f64::total_cmp);
    let mut it: Vec<f64> = solves.iter().map(|s| s.iterations as f64).collect();
    it.sort_by(f64::total_cmp);
    let mut status = BTreeMap::new();
    for s in solves {
        *status.entry(s.status.clone()).or_insert(0) += 1;
    }
    Timing {
        median: quantile(&t, 0.5),
        p99: quantile(&t, 0.99),
        max: t.last().copied().unwrap_or(f64::NAN),
        iter_median: quantile(&it, 0.5),
        iter_max: solves.iter().map(|s| s.iterations).max().unwrap_or(0),
        status,
    }
}

/// Accuracy against a reference, over all records where both have a solution.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Accuracy {
    /// Records compared.
    pub compared: usize,
    /// Records whose solution equals the reference bit for bit.
    pub bitwise_equal: usize,
    /// Largest deviation per block (`qdd` rad/s² or m/s², `f` N, `tau` N·m).
    pub max_dev: BTreeMap<String, f64>,
    /// Largest `|A_eq x − b_eq|` (the dynamics residual, N or N·m).
    pub eq_residual: f64,
    /// Largest `max(0, A_in x − b_in)` (friction, normal-force and torque bounds).
    pub bound_violation: f64,
    /// Largest `(J(x) − J(x_ref)) / max(1, |J(x_ref)|)` of the cost `J = ½xᵀPx + qᵀx`.
    pub cost_excess: f64,
}

/// `A x − b`, row by row.
pub fn residual(r: &QpRecord, x: &[f64]) -> Vec<f64> {
    let mut ax = vec![0.0; r.m];
    for (c, xc) in x.iter().enumerate().take(r.n) {
        for k in r.a.colptr[c]..r.a.colptr[c + 1] {
            ax[r.a.rowval[k]] += r.a.nzval[k] * xc;
        }
    }
    ax.iter().zip(&r.b).map(|(a, b)| a - b).collect()
}

/// `½xᵀPx + qᵀx` (P stored as its upper triangle).
pub fn cost(r: &QpRecord, x: &[f64]) -> f64 {
    let mut j: f64 = r.q.iter().zip(x).map(|(a, b)| a * b).sum();
    for (c, xc) in x.iter().enumerate().take(r.n) {
        for k in r.p.colptr[c]..r.p.colptr[c + 1] {
            let i = r.p.rowval[k];
            let v = r.p.nzval[k] * x[i] * xc;
            j += if i == c { 0.5 * v } else { v };
        }
    }
    j
}

/// Compares `solves` with `reference` (same order as `records`).
pub fn accuracy(
    records: &[QpRecord],
    solves: &[Solve],
    reference: &[Option<Vec<f64>>],
) -> Accuracy {
    let mut acc = Accuracy::default();
    for ((r, s), x_ref) in records.iter().zip(solves).zip(reference) {
        let Some(x) = &s.x else { continue };
        let res = residual(r, x);
        for (i, v) in res.iter().enumerate() {
            if i < r.zero {
                acc.eq_residual = acc.eq_residual.max(v.abs());
            } else {
                acc.bound_violation = acc.bound_violation.max(*v);
            }
        }
        let Some(x_ref) = x_ref else { continue };
        acc.compared += 1;
        acc.bitwise_equal +=
            usize::from(x.iter().zip(x_ref).all(|(a, b)| a.to_bits() == b.to_bits()));
        for (name, [s0, s1]) in &r.blocks {
            let d = (*s0..*s1)
                .map(|i| (x[i] - x_ref[i]).abs())
                .fold(0.0, f64::max);
            let e = acc.max_dev.entry(name.clone()).or_insert(0.0);
            *e = e.max(d);
        }
        let (j, j_ref) = (cost(r, x), cost(r, x_ref));
        acc.cost_excess = acc.cost_excess.max((j - j_ref) / j_ref.abs().max(1.0));
    }
    acc
}
