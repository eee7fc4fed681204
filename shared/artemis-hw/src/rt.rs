//! `[realtime]` of hw.toml: the hardware process's real-time settings when its launch profile
//! gives none. Applied by `artemis_rt`, the code every process uses.

use serde::Deserialize;

/// `[realtime]` in hw.toml.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RealtimeConfig {
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)` at start-up, so page faults cannot stall a tick.
    pub lock_memory: bool,
    /// SCHED_FIFO priority of the chain threads (1..=99); 0 leaves the default scheduler.
    pub priority: i32,
}

impl Default for RealtimeConfig {
    fn default() -> Self {
        RealtimeConfig {
            lock_memory: true,
            priority: 80,
        }
    }
}

impl RealtimeConfig {
    /// The same priority for both chain threads: the lower chain runs on the main thread,
    /// the upper chain on thread `upper`.
    pub fn settings(&self) -> artemis_rt::RtSettings {
        let p = (self.priority > 0).then_some(i64::from(self.priority));
        artemis_rt::RtSettings {
            priority: p,
            threads: p.map(|p| ("upper".to_owned(), p)).into_iter().collect(),
            lock_memory: self.lock_memory,
            cpus: Vec::new(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_chain_threads_get_the_priority_and_zero_means_none() {
        let s = RealtimeConfig::default().settings();
        assert_eq!(s.priority, Some(80));
        assert_eq!(s.threads.get("upper"), Some(&80));
        assert!(s.lock_memory && s.validate().is_ok());
        let off = RealtimeConfig {
            lock_memory: false,
            priority: 0,
        }
        .settings();
        assert!(off.is_empty());
    }
}
