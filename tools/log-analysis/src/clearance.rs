//! Self-collision clearance of a logged run: how close each checked link pair came.
//!
//! Distances come from the safety suite's own check ([`SelfCollision`]) with the pairs, shapes
//! and margin the safety process uses, so a pair reported here as under the margin is one that
//! would have tripped rule 100 while commanding torque (the tool does not look at the mode).
//! [`load_check`] builds the check the way `processes/safety` does; [`clearance`] runs it over
//! the joint states of a [`Run`].

use crate::Run;
use artemis_log::metrics;
use artemis_safety::SafetyConfig;
use artemis_safety::checks::SelfCollision;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// The repository's `config/safety.toml`, the safety process's default config.
pub fn default_config() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../config/safety.toml")
}

/// The safety check and its margin, built as `processes/safety` builds them.
pub struct SafetyCheck {
    /// The check, with the shape file's Appendix A pairs and the config's extra ignore pairs.
    pub check: SelfCollision,
    /// `collision.margin` of the config's start-up behaviour, m.
    pub margin: f64,
}

/// Loads `config` (no overlay: lockstep and real time do not change the collision margin) and
/// the self-collision check from `urdf` and `shapes` (default: the config's `[collision]
/// shapes`). A relative shape path that does not resolve from the working directory is looked
/// up beside the URDF, as safety does. Errors name the file.
pub fn load_check(
    config: &Path,
    urdf: &Path,
    shapes: Option<&Path>,
) -> Result<SafetyCheck, String> {
    let mut cfg = SafetyConfig::from_file(config, false).map_err(|e| e.to_string())?;
    if let Some(s) = shapes {
        cfg.collision.shapes = s.to_path_buf();
    }
    let check = SelfCollision::from_config(urdf, &cfg.collision).map_err(|e| e.to_string())?;
    Ok(SafetyCheck {
        check,
        margin: cfg.thresholds(cfg.default_behaviour).collision.margin,
    })
}

/// What [`clearance`] checks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClearanceOptions {
    /// Robot-time window `[from, to]`, s (the same time base as [`Run::window`]).
    pub from: f64,
    /// End of the window, s (`f64::INFINITY`: the end of the log).
    pub to: f64,
    /// Check every `every`-th joint state of the window (≥ 1).
    pub every: usize,
    /// Safety's trip distance, m: the time under it is reported per pair.
    pub margin: f64,
}

impl Default for ClearanceOptions {
    fn default() -> Self {
        ClearanceOptions {
            from: 0.0,
            to: f64::INFINITY,
            every: 1,
            margin: 0.01,
        }
    }
}

/// The closest approach of one checked pair.
#[derive(Debug, Clone, PartialEq)]
pub struct PairClearance {
    /// Link names, in the check's order.
    pub a: String,
    pub b: String,
    /// Smallest distance over the checked samples, m (negative: penetration depth; −∞ where the
    /// check could not answer, which safety counts as a collision).
    pub closest: f64,
    /// Robot time of the first sample at `closest`, s.
    pub at: f64,
    /// Robot time spent under the margin, s: from a sample under it to the next checked sample
    /// not under it (or the last one), as the contact timeline counts.
    pub under_margin: f64,
}

/// The clearance of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Clearance {
    /// Joint states checked.
    pub samples: usize,
    /// Joint states taken but not checked: a non-finite position (safety skips those too).
    pub skipped: usize,
    /// Joint states in the window (before decimation).
    pub in_window: usize,
    /// Decimation used.
    pub every: usize,
    /// Robot time of the first and last checked sample, s.
    pub window: (f64, f64),
    /// The margin the time under it is counted against, m.
    pub margin: f64,
    /// Every checked pair, closest first.
    pub pairs: Vec<PairClearance>,
}

/// Errors of [`clearance`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ClearanceError {
    /// No joint state with finite positions in the window.
    #[error("no joint states between {from} s and {to} s of robot time")]
    Empty {
        /// Window start, s.
        from: f64,
        /// Window end, s.
        to: f64,
    },
}

/// Distances of every checked pair at each (every `o.every`-th) joint state of `run` in the window.
pub fn clearance(
    run: &Run,
    check: &mut SelfCollision,
    o: &ClearanceOptions,
) -> Result<Clearance, ClearanceError> {
    let every = o.every.max(1);
    let window = run.window(o.from, o.to);
    let mut t = Vec::new();
    // Per pair: its row, and the under-margin flag of every checked sample.
    let mut rows: Vec<PairClearance> = Vec::new();
    let mut under: Vec<Vec<bool>> = Vec::new();
    let mut index: HashMap<(String, String), usize> = HashMap::new();
    let mut skipped = 0;
    for tick in window.ticks.iter().step_by(every) {
        if !tick.q.iter().all(|x| x.is_finite()) {
            skipped += 1;
            continue;
        }
        let k = t.len();
        t.push(tick.t);
        // Every pair: nothing is farther than infinity (NaN is kept as well).
        for (a, b, d) in check.pairs_below(&tick.q, f64::INFINITY) {
            // As `min_distance`: a distance parry could not compute counts as a collision.
            let d = if d.is_nan() { f64::NEG_INFINITY } else { d };
            let i = *index.entry((a, b)).or_insert_with_key(|(a, b)| {
                rows.push(PairClearance {
                    a: a.clone(),
                    b: b.clone(),
                    closest: f64::INFINITY,
                    at: tick.t,
                    under_margin: 0.0,
                });
                under.push(vec![false; k]);
                rows.len() - 1
            });
            if d < rows[i].closest {
                rows[i].closest = d;
                rows[i].at = tick.t;
            }
            under[i].push(d < o.margin);
        }
    }
    let (Some(&first), Some(&last)) = (t.first(), t.last()) else {
        return Err(ClearanceError::Empty {
            from: o.from,
            to: o.to,
        });
    };
    for (row, u) in rows.iter_mut().zip(&under) {
        // A fold from +0: an empty `sum` of floats is −0, printed as "-0.000".
        row.under_margin = metrics::intervals(&t, u)
            .iter()
            .fold(0.0, |s, (a, b)| s + (b - a));
    }
    rows.sort_by(|x, y| {
        x.closest
            .total_cmp(&y.closest)
            .then_with(|| (&x.a, &x.b).cmp(&(&y.a, &y.b)))
    });
    Ok(Clearance {
        samples: t.len(),
        skipped,
        in_window: window.ticks.len(),
        every,
        window: (first, last),
        margin: o.margin,
        pairs: rows,
    })
}

impl Clearance {
    /// The pairs whose closest approach is under `below`, closest first, at most `top`.
    pub fn closest(&self, below: f64, top: usize) -> impl Iterator<Item = &PairClearance> {
        self.pairs
            .iter()
            .filter(move |p| p.closest < below)
            .take(top)
    }

    /// The table printed by the CLI: a summary line, then one row per pair under `below`.
    pub fn table(&self, below: f64, top: usize) -> String {
        let mut s = format!(
            "checked {} of {} joint states (--every {}{}) over {:.3}–{:.3} s of robot time; {} pairs, safety margin {:.4} m\n",
            self.samples,
            self.in_window,
            self.every,
            if self.skipped > 0 {
                format!(", {} with non-finite positions skipped", self.skipped)
            } else {
                String::new()
            },
            self.window.0,
            self.window.1,
            self.pairs.len(),
            self.margin,
        );
        let n = self.pairs.iter().filter(|p| p.closest < below).count();
        if n == 0 {
            s += &format!("no pair came closer than {below:.4} m\n");
            return s;
        }
        s += &format!(
            "{:<20} {:<20} {:>12} {:>10} {:>17}\n",
            "link a", "link b", "closest [m]", "at [s]", "under margin [s]"
        );
        for p in self.closest(below, top) {
            s += &format!(
                "{:<20} {:<20} {:>12.4} {:>10.3} {:>17.3}\n",
                p.a, p.b, p.closest, p.at, p.under_margin
            );
        }
        if n > top {
            s += &format!(
                "({} more pairs closer than {below:.4} m; --top shows more)\n",
                n - top
            );
        }
        s
    }
}
