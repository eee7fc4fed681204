//! A rate gate driven by message stamps (not by a timer), so a decimated stream keeps the
//! messages' own timing and a gate costs nothing while nothing arrives.

/// Passes at most one message per `period_ns` of stamps.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RateGate {
    period_ns: u64,
    /// Stamp at or after which the next message passes (None: the next one passes).
    next_ns: Option<u64>,
}

impl RateGate {
    /// A gate passing at most `hz` messages per second (0 or non-finite: every message).
    pub fn new(hz: f64) -> RateGate {
        RateGate {
            period_ns: period_ns(hz),
            next_ns: None,
        }
    }

    /// The gate's period, ns (0 = every message).
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// Changes the rate; the next message passes.
    pub fn set_hz(&mut self, hz: f64) {
        *self = RateGate::new(hz);
    }

    /// Whether the message stamped `stamp_ns` passes. The schedule advances by whole periods
    /// (no drift from late messages); a stamp that jumps back or far ahead (a restarted
    /// publisher) restarts the schedule instead of stalling or bursting.
    pub fn pass(&mut self, stamp_ns: u64) -> bool {
        if self.period_ns == 0 {
            return true;
        }
        let p = self.period_ns;
        let due = match self.next_ns {
            None => true,
            Some(next) => stamp_ns >= next || next - stamp_ns > 2 * p,
        };
        if due {
            let next = self.next_ns.map_or(stamp_ns, |n| n) + p;
            self.next_ns = Some(if next <= stamp_ns || next - stamp_ns > p {
                stamp_ns + p
            } else {
                next
            });
        }
        due
    }
}

fn period_ns(hz: f64) -> u64 {
    if hz.is_finite() && hz > 0.0 {
        (1e9 / hz).round() as u64
    } else {
        0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn count(g: &mut RateGate, step_ns: u64, n: u64) -> u64 {
        (0..n)
            .filter(|k| g.pass(1_000_000_000 + k * step_ns))
            .count() as u64
    }

    #[test]
    fn a_1khz_stream_is_decimated_to_the_rate_asked_for() {
        let mut g = RateGate::new(50.0);
        // 1 kHz for 2 s: 100 messages at 50 Hz.
        assert_eq!(count(&mut g, 1_000_000, 2000), 100);
        let mut g = RateGate::new(30.0);
        let n = count(&mut g, 1_000_000, 3000);
        assert!((89..=91).contains(&n), "{n}");
        // A rate above the stream's passes everything.
        let mut g = RateGate::new(2000.0);
        assert_eq!(count(&mut g, 1_000_000, 500), 500);
        // 0 = no decimation.
        let mut g = RateGate::new(0.0);
        assert_eq!(count(&mut g, 1_000_000, 500), 500);
        assert_eq!(RateGate::new(f64::NAN).period_ns(), 0);
    }

    #[test]
    fn jittered_arrivals_keep_the_average_rate() {
        let mut g = RateGate::new(50.0);
        let mut t = 0u64;
        let mut n = 0;
        for k in 0..10_000u64 {
            // 1 kHz with ±0.4 ms jitter.
            t = k * 1_000_000 + (k * 7919 % 800_000);
            n += g.pass(t) as u32;
        }
        let hz = n as f64 / (t as f64 * 1e-9);
        assert!((hz - 50.0).abs() < 1.0, "{hz}");
    }

    #[test]
    fn a_publisher_restart_restarts_the_schedule() {
        let mut g = RateGate::new(10.0);
        assert!(g.pass(5_000_000_000));
        assert!(!g.pass(5_050_000_000));
        // Stamps jump back (a restarted sim): the next message passes at once.
        assert!(g.pass(1_000_000_000));
        assert!(!g.pass(1_050_000_000));
        assert!(g.pass(1_100_000_000));
        // A long silence: one message, not a burst.
        assert!(g.pass(9_000_000_000));
        assert!(!g.pass(9_001_000_000));
    }
}
