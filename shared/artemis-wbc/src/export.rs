//! QP export for offline solver comparisons (docs/BENCHMARKS.md; format in `docs/QP-EXPORT.md`).
//!
//! Format: JSON Lines, one QP per line, in clarabel's form
//! `min ½xᵀPx + qᵀx  s.t.  Ax + s = b,  s ∈ {0}^zero × R₊^nonneg`:
//! ```json
//! {"format": "artemis-wbc-qp/1", "seq": 0, "t": 1.234, "n": 84, "m": 162, "zero": 26, "nonneg": 136,
//!  "blocks": {"qdd": [0, 26], "f": [26, 38], "tau": [38, 58], "slack": [58, 78],
//!             "collision_slack": [78, 84]},
//!  "P": {"colptr": [...], "rowval": [...], "nzval": [...]},   // upper triangle, CSC
//!  "q": [...],
//!  "A": {"colptr": [...], "rowval": [...], "nzval": [...]},   // CSC, m × n
//!  "b": [...],
//!  "x": [...], "status": "Solved", "iterations": 8, "solve_time": 0.00031}
//! ```
//! The first `zero` rows are equalities `A_i x = b_i`, the remaining `nonneg` rows are
//! `A_i x ≤ b_i`: in OSQP's `l ≤ Ax ≤ u` form, `l = b, u = b` for the first and `l = −∞,
//! u = b` for the rest. `t` is the robot time of the solve, s; `seq` counts the QPs the
//! controller solved (so gaps show `--export-qp-every` and dropped records). `x` is the
//! controller's clarabel solution (`null` when the solve failed), `solve_time` its wall-clock
//! solve time, s. `P` and `A` keep every entry of the fixed pattern, zeros included, so every
//! record of a run has the same `colptr`/`rowval`.
//!
//! ## Recording from the 500 Hz loop
//!
//! [`QpExport`] is the planner-side half and [`ExportWriter`] the writer thread: a pool of
//! preallocated snapshot buffers circulates between them through two bounded channels (a ring
//! of `capacity` slots). [`QpExport::record`] takes a free buffer, copies the values of `P`,
//! `q`, `A`, `b` and `x` into it (no allocation, no file I/O, no lock held while copying) and
//! hands it to the writer thread, which serialises it and returns the buffer. Why a ring and a
//! writer thread rather than one buffer written at exit: a 40 s balancing run has 20 000 QPs of
//! about 11 kB of values each (220 MB held in memory, 0.5 GB of JSON); a ring of a few hundred
//! slots bounds the memory whatever the run's length, and the file is complete up to the last
//! QP even if the process is stopped. If the writer falls behind and the ring is empty, a
//! real-time controller drops the record and counts it (the control loop never waits on the
//! disk); with `blocking` (lockstep, where the time is not real) it waits for a free slot, so
//! the export is complete and the run stays deterministic.

use std::io::Write;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use serde::{Deserialize, Serialize};

use crate::qp::{FixedQp, SolveInfo};

/// The `format` tag of every record.
pub const FORMAT: &str = "artemis-wbc-qp/1";

/// A CSC matrix as exported.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Csc {
    /// Column pointers (`n + 1`).
    pub colptr: Vec<usize>,
    /// Row index of each stored entry.
    pub rowval: Vec<usize>,
    /// Value of each stored entry.
    pub nzval: Vec<f64>,
}

impl Csc {
    fn from_clarabel(m: &CscMatrix<f64>) -> Csc {
        Csc {
            colptr: m.colptr.clone(),
            rowval: m.rowval.clone(),
            nzval: m.nzval.clone(),
        }
    }

    /// The clarabel matrix (`rows × cols`), zeros kept.
    pub fn to_clarabel(&self, rows: usize, cols: usize) -> CscMatrix<f64> {
        CscMatrix::new(
            rows,
            cols,
            self.colptr.clone(),
            self.rowval.clone(),
            self.nzval.clone(),
        )
    }
}

/// One exported QP (one line of the file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QpRecord {
    /// [`FORMAT`].
    pub format: String,
    /// Index of this QP among those the controller solved since it started.
    pub seq: u64,
    /// Robot time of the solve, s.
    pub t: f64,
    /// Variables.
    pub n: usize,
    /// Constraint rows.
    pub m: usize,
    /// Equality rows (the first `zero` rows of `A`).
    pub zero: usize,
    /// Inequality rows `A_i x ≤ b_i` (the rest).
    pub nonneg: usize,
    /// Named variable ranges `[start, end)`: for the WBC `qdd`, `f`, `tau`.
    pub blocks: std::collections::BTreeMap<String, [usize; 2]>,
    /// Upper triangle of `P`, CSC.
    #[serde(rename = "P")]
    pub p: Csc,
    /// Linear cost.
    pub q: Vec<f64>,
    /// Constraint matrix, CSC, `m × n`.
    #[serde(rename = "A")]
    pub a: Csc,
    /// Constraint right-hand side.
    pub b: Vec<f64>,
    /// The controller's solution, `None` when its solve failed.
    pub x: Option<Vec<f64>>,
    /// clarabel's status of the controller's solve (`Debug` name, e.g. `Solved`).
    pub status: String,
    /// Interior-point iterations of the controller's solve.
    pub iterations: u32,
    /// Wall-clock time of the controller's solve, s.
    pub solve_time: f64,
}

impl QpRecord {
    /// The record of the last assembled problem of `qp` and its solve. Allocates.
    pub fn from_qp(
        qp: &FixedQp,
        blocks: &[(&str, usize, usize)],
        seq: u64,
        t: f64,
        info: &SolveInfo,
        x: Option<&[f64]>,
    ) -> QpRecord {
        let (p, q, a, b) = qp.csc();
        QpRecord {
            format: FORMAT.into(),
            seq,
            t,
            n: qp.n(),
            m: qp.m(),
            zero: qp.m_eq(),
            nonneg: qp.m() - qp.m_eq(),
            blocks: blocks
                .iter()
                .map(|(k, s, e)| (k.to_string(), [*s, *e]))
                .collect(),
            p: Csc::from_clarabel(p),
            q: q.to_vec(),
            a: Csc::from_clarabel(a),
            b: b.to_vec(),
            x: x.map(<[f64]>::to_vec),
            status: format!("{:?}", info.status),
            iterations: info.iterations,
            solve_time: info.solve_time,
        }
    }

    /// Parses one line.
    pub fn parse(line: &str) -> Result<QpRecord, String> {
        let r: QpRecord = serde_json::from_str(line).map_err(|e| e.to_string())?;
        r.check()?;
        Ok(r)
    }

    /// Checks sizes and the CSC structure.
    pub fn check(&self) -> Result<(), String> {
        if self.format != FORMAT {
            return Err(format!("format {:?}, expected {FORMAT:?}", self.format));
        }
        if self.zero + self.nonneg != self.m || self.q.len() != self.n || self.b.len() != self.m {
            return Err("sizes disagree (n, m, zero + nonneg, q, b)".into());
        }
        if let Some(x) = &self.x
            && x.len() != self.n
        {
            return Err("x has the wrong length".into());
        }
        for (name, c, rows) in [("P", &self.p, self.n), ("A", &self.a, self.m)] {
            let nnz = c.rowval.len();
            if c.colptr.len() != self.n + 1
                || c.colptr[0] != 0
                || c.colptr[self.n] != nnz
                || c.nzval.len() != nnz
                || c.colptr.windows(2).any(|w| w[0] > w[1])
                || c.rowval.iter().any(|&r| r >= rows)
            {
                return Err(format!("{name} is not a valid CSC matrix"));
            }
        }
        Ok(())
    }

    /// The cones: `ZeroConeT(zero)`, then `NonnegativeConeT(nonneg)`.
    pub fn cones(&self) -> [SupportedConeT<f64>; 2] {
        [
            SupportedConeT::ZeroConeT(self.zero),
            SupportedConeT::NonnegativeConeT(self.nonneg),
        ]
    }

    /// A fresh clarabel solver for this problem.
    pub fn solver(&self, settings: DefaultSettings<f64>) -> Result<DefaultSolver<f64>, String> {
        DefaultSolver::new(
            &self.p.to_clarabel(self.n, self.n),
            &self.q,
            &self.a.to_clarabel(self.m, self.n),
            &self.b,
            &self.cones(),
            settings,
        )
        .map_err(|e| e.to_string())
    }

    /// Rebuilds the problem and solves it with a fresh clarabel solver: `(status, x)`.
    pub fn solve(
        &self,
        settings: DefaultSettings<f64>,
    ) -> Result<(SolverStatus, Vec<f64>), String> {
        let mut s = self.solver(settings)?;
        s.solve();
        Ok((s.solution.status, s.solution.x.clone()))
    }

    /// Writes the record as one JSON line.
    pub fn write(&self, out: &mut impl Write) -> std::io::Result<()> {
        serde_json::to_writer(&mut *out, self)?;
        out.write_all(b"\n")
    }
}

/// Writes the last assembled QP of `qp` as one JSON line. Not for the hot loop: it allocates
/// (the controller uses [`QpExport`]).
pub fn write_record(
    out: &mut impl Write,
    qp: &FixedQp,
    blocks: &[(&str, usize, usize)],
    seq: u64,
    t: f64,
    info: &SolveInfo,
    x: Option<&[f64]>,
) -> std::io::Result<()> {
    QpRecord::from_qp(qp, blocks, seq, t, info, x).write(out)
}

/// Reads every record of an export file, in order.
pub fn read_file(path: &Path) -> Result<Vec<QpRecord>, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| QpRecord::parse(l).map_err(|e| format!("{}:{}: {e}", path.display(), i + 1)))
        .collect()
}

/// Which QPs to export and how.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExportOptions {
    /// Export every `every`-th QP (1 = all). The first QP is always exported.
    pub every: u64,
    /// Stop after this many records (`u64::MAX`: no limit).
    pub max_records: u64,
    /// Preallocated snapshot slots between the planner and the writer thread.
    pub capacity: usize,
    /// Wait for a free slot instead of dropping the record (lockstep).
    pub blocking: bool,
}

impl Default for ExportOptions {
    fn default() -> Self {
        ExportOptions {
            every: 1,
            max_records: u64::MAX,
            capacity: 256,
            blocking: false,
        }
    }
}

/// The values of one QP; the pattern is the same for every record and kept by the writer.
struct Snapshot {
    seq: u64,
    t: f64,
    info: SolveInfo,
    solved: bool,
    p: Vec<f64>,
    q: Vec<f64>,
    a: Vec<f64>,
    b: Vec<f64>,
    x: Vec<f64>,
}

/// Counters shared by the two halves.
#[derive(Debug, Default)]
struct Counters {
    dropped: AtomicU64,
}

/// The planner-side half of the export: call [`QpExport::record`] after each solve.
pub struct QpExport {
    free: Receiver<Box<Snapshot>>,
    full: SyncSender<Box<Snapshot>>,
    options: ExportOptions,
    solves: u64,
    taken: u64,
    counters: Arc<Counters>,
}

impl std::fmt::Debug for QpExport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("QpExport")
            .field("options", &self.options)
            .field("solves", &self.solves)
            .field("taken", &self.taken)
            .finish()
    }
}

/// What the writer thread did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ExportSummary {
    /// Records written.
    pub written: u64,
    /// Records dropped because the ring was full (real-time mode only).
    pub dropped: u64,
}

/// The writer thread; [`ExportWriter::finish`] waits for it once the [`QpExport`] is dropped.
#[derive(Debug)]
pub struct ExportWriter {
    handle: std::thread::JoinHandle<std::io::Result<u64>>,
    counters: Arc<Counters>,
}

impl ExportWriter {
    /// Waits until the [`QpExport`] has been dropped and every record is on disk.
    pub fn finish(self) -> std::io::Result<ExportSummary> {
        let written = self
            .handle
            .join()
            .map_err(|_| std::io::Error::other("QP export writer thread panicked"))??;
        Ok(ExportSummary {
            written,
            dropped: self.counters.dropped.load(Ordering::Relaxed),
        })
    }
}

impl QpExport {
    /// Creates (truncates) `path` and starts the writer thread for problems shaped like `qp`
    /// (its pattern is read now; only values are copied later). Allocates every slot here.
    pub fn start(
        path: &Path,
        qp: &FixedQp,
        blocks: &[(&str, usize, usize)],
        options: ExportOptions,
    ) -> std::io::Result<(QpExport, ExportWriter)> {
        let file = std::fs::File::create(path)?;
        Self::start_with(Box::new(file), qp, blocks, options)
    }

    /// As [`QpExport::start`], writing to any `out` (tests).
    pub fn start_with(
        out: Box<dyn Write + Send>,
        qp: &FixedQp,
        blocks: &[(&str, usize, usize)],
        options: ExportOptions,
    ) -> std::io::Result<(QpExport, ExportWriter)> {
        let capacity = options.capacity.max(1);
        let (free_tx, free_rx) = sync_channel::<Box<Snapshot>>(capacity);
        let (full_tx, full_rx) = sync_channel::<Box<Snapshot>>(capacity);
        let (p, q, a, b) = qp.csc();
        for _ in 0..capacity {
            let s = Box::new(Snapshot {
                seq: 0,
                t: 0.0,
                info: SolveInfo {
                    status: SolverStatus::Unsolved,
                    iterations: 0,
                    solve_time: 0.0,
                },
                solved: false,
                p: vec![0.0; p.nzval.len()],
                q: vec![0.0; q.len()],
                a: vec![0.0; a.nzval.len()],
                b: vec![0.0; b.len()],
                x: vec![0.0; qp.n()],
            });
            free_tx
                .send(s)
                .map_err(|_| std::io::Error::other("slot pool"))?;
        }
        // The template record: pattern and sizes; values are filled per snapshot.
        let mut template = QpRecord::from_qp(
            qp,
            blocks,
            0,
            0.0,
            &SolveInfo {
                status: SolverStatus::Unsolved,
                iterations: 0,
                solve_time: 0.0,
            },
            None,
        );
        let counters = Arc::new(Counters::default());
        let handle = std::thread::Builder::new().name("qp-export".into()).spawn(
            move || -> std::io::Result<u64> {
                let mut out = std::io::BufWriter::with_capacity(1 << 20, out);
                let mut written = 0u64;
                let mut result = Ok(());
                while let Ok(s) = full_rx.recv() {
                    if result.is_ok() {
                        fill(&mut template, &s);
                        result = template.write(&mut out);
                        written += u64::from(result.is_ok());
                    }
                    // The planner may already be gone; then the slot is simply dropped.
                    let _ = free_tx.send(s);
                }
                result?;
                out.flush()?;
                Ok(written)
            },
        )?;
        Ok((
            QpExport {
                free: free_rx,
                full: full_tx,
                options,
                solves: 0,
                taken: 0,
                counters: counters.clone(),
            },
            ExportWriter { handle, counters },
        ))
    }

    /// Records the QP just solved by `qp` (robot time `t`); `solved` says whether `qp.x` holds
    /// this solve's solution. Copies values only: no allocation, no I/O. Returns whether the
    /// record was queued.
    pub fn record(&mut self, qp: &FixedQp, t: f64, info: &SolveInfo, solved: bool) -> bool {
        let seq = self.solves;
        self.solves += 1;
        if !seq.is_multiple_of(self.options.every.max(1)) || self.taken >= self.options.max_records
        {
            return false;
        }
        let slot = if self.options.blocking {
            self.free.recv().ok()
        } else {
            self.free.try_recv().ok()
        };
        let Some(mut s) = slot else {
            self.counters.dropped.fetch_add(1, Ordering::Relaxed);
            return false;
        };
        let (p, q, a, b) = qp.csc();
        s.seq = seq;
        s.t = t;
        s.info = *info;
        s.solved = solved;
        s.p.copy_from_slice(&p.nzval);
        s.q.copy_from_slice(q);
        s.a.copy_from_slice(&a.nzval);
        s.b.copy_from_slice(b);
        s.x.copy_from_slice(&qp.x);
        if self.full.send(s).is_err() {
            // The writer has stopped (an I/O error): nothing more can be written.
            self.counters.dropped.fetch_add(1, Ordering::Relaxed);
            return false;
        }
        self.taken += 1;
        true
    }

    /// QPs seen so far (exported or not).
    pub fn solves(&self) -> u64 {
        self.solves
    }
}

fn fill(r: &mut QpRecord, s: &Snapshot) {
    r.seq = s.seq;
    r.t = s.t;
    r.p.nzval.copy_from_slice(&s.p);
    r.q.copy_from_slice(&s.q);
    r.a.nzval.copy_from_slice(&s.a);
    r.b.copy_from_slice(&s.b);
    r.x = s.solved.then(|| s.x.clone());
    r.status = format!("{:?}", s.info.status);
    r.iterations = s.info.iterations;
    r.solve_time = s.info.solve_time;
}
