//! The distribution of one signal's trials, as docs/BENCHMARKS.md states it.

/// One trial: from the controller's last command to the first sim tick that applied damping.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trial {
    /// `KILL` or `STOP`.
    pub signal: &'static str,
    /// Wall clock, ms: damping tick's ground-truth stamp − last command's stamp (both
    /// `CLOCK_MONOTONIC`).
    pub latency_ms: f64,
    /// Sim ticks: damping tick − the tick the last command answered.
    pub ticks: u64,
    /// The damping's authority: `safety` (HALT_DAMPING) or `fallback` (the sim's own).
    pub by_safety: bool,
}

/// Nearest-rank percentile `p` (0..=1) of sorted values.
pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = (p * sorted.len() as f64).ceil().max(1.0) as usize;
    sorted[rank.min(sorted.len()) - 1]
}

/// `n min median p95 max within` of the latencies (ms) and the ticks, one line.
pub fn summary(trials: &[Trial], within_ms: f64) -> String {
    let mut ms: Vec<f64> = trials.iter().map(|t| t.latency_ms).collect();
    ms.sort_by(f64::total_cmp);
    let mut ticks: Vec<f64> = trials.iter().map(|t| t.ticks as f64).collect();
    ticks.sort_by(f64::total_cmp);
    let within = ms.iter().filter(|m| **m <= within_ms).count();
    let safety = trials.iter().filter(|t| t.by_safety).count();
    format!(
        "n {} | ms min {:.2} median {:.2} p95 {:.2} max {:.2} | within {within_ms} ms {within}/{} | \
         ticks min {} median {} p95 {} max {} | by safety {safety}, by the sim's fallback {}",
        ms.len(),
        percentile(&ms, 0.0),
        percentile(&ms, 0.5),
        percentile(&ms, 0.95),
        percentile(&ms, 1.0),
        ms.len(),
        percentile(&ticks, 0.0),
        percentile(&ticks, 0.5),
        percentile(&ticks, 0.95),
        percentile(&ticks, 1.0),
        trials.len() - safety,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles_and_the_summary_line() {
        let v: Vec<f64> = (1..=20).map(f64::from).collect();
        assert_eq!(percentile(&v, 0.0), 1.0);
        assert_eq!(percentile(&v, 0.5), 10.0);
        assert_eq!(percentile(&v, 0.95), 19.0);
        assert_eq!(percentile(&v, 1.0), 20.0);
        assert!(percentile(&[], 0.5).is_nan());
        let t = |ms, ticks, by_safety| Trial {
            signal: "KILL",
            latency_ms: ms,
            ticks,
            by_safety,
        };
        let s = summary(&[t(6.5, 7, true), t(4.0, 5, true), t(20.0, 21, false)], 5.0);
        assert!(
            s.starts_with("n 3 | ms min 4.00 median 6.50 p95 20.00 max 20.00"),
            "{s}"
        );
        assert!(s.contains("within 5 ms 1/3"), "{s}");
        assert!(s.contains("ticks min 5 median 7 p95 21 max 21"), "{s}");
        assert!(s.contains("by safety 2, by the sim's fallback 1"), "{s}");
    }
}
