//! Actuator error codes (rule 107): the BEAR status byte of every joint, every tick.
//!
//! `JointState.error` carries the BEAR error bits 0..6 (docs/PROTOCOLS.md 1.7; the always-set bit 7
//! of a valid reply is stripped by the chain) and [`NO_REPLY`] (0x80) when the actuator gave no
//! valid reply this tick. Bits 0 (communication) and 1 (overheat) are self-clearing warnings
//! and are ignored; bits 2..6 are faults and trip at once. A missing or unexpected reply trips
//! once it persists beyond `actuator.no_reply_max_ticks`.

use crate::{Check, CheckContext, Quantity, Rule, Subject, TickInput, Trip};
use artemis_joints::N_JOINTS;

/// Self-clearing warning bits (communication 0x01, overheat 0x02).
pub const WARNING_MASK: u8 = 0x03;
/// Fault bits: absolute position 0x04, watchdog/E-stop 0x08, joint limit 0x10, hardware 0x20,
/// initialization 0x40.
pub const FAULT_MASK: u8 = 0x7C;
/// Set by the chain when an actuator gave no valid (or an unexpected) reply this tick.
pub const NO_REPLY: u8 = 0x80;

/// The actuator error-code check.
#[derive(Debug, Clone, Default)]
pub struct ActuatorError {
    no_reply_ticks: [u32; N_JOINTS],
    last_tick: Option<u64>,
}

impl ActuatorError {
    /// A check that has seen no replies yet.
    pub fn new() -> Self {
        Self::default()
    }
}

impl Check for ActuatorError {
    fn name(&self) -> &'static str {
        "actuator_error"
    }

    fn evaluate(&mut self, input: &TickInput, ctx: &CheckContext<'_>) -> Option<Trip> {
        input.joint_state_age_ms?;
        // Count missing replies once per joint state, not per evaluation.
        let new_tick = self.last_tick != Some(input.tick);
        self.last_tick = Some(input.tick);
        let allowed = ctx.thresholds.actuator.no_reply_max_ticks;
        let mut first = None;
        for (j, &e) in input.joint_state.error.iter().enumerate() {
            if e & NO_REPLY != 0 {
                if new_tick {
                    self.no_reply_ticks[j] = self.no_reply_ticks[j].saturating_add(1);
                }
            } else {
                self.no_reply_ticks[j] = 0;
            }
            if first.is_some() {
                continue;
            }
            if e & FAULT_MASK != 0 || self.no_reply_ticks[j] > allowed {
                first = Some(Trip {
                    rule: Rule::ActuatorError,
                    subject: Subject::Joint(j as u8),
                    quantity: Quantity::ErrorCode,
                    value: e as f64,
                    threshold: WARNING_MASK as f64,
                });
            }
        }
        first
    }

    fn reset(&mut self) {
        *self = Self::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Behaviour;
    use crate::suite::tests::{ctx_fixture, input_with_command};

    fn run(c: &mut ActuatorError, i: &TickInput, no_reply_max: u32) -> Option<Trip> {
        let (limits, mut th) = ctx_fixture();
        th.actuator.no_reply_max_ticks = no_reply_max;
        let ctx = CheckContext {
            limits: &limits,
            thresholds: &th,
            behaviour: Behaviour::Standing,
        };
        c.evaluate(i, &ctx)
    }

    #[test]
    fn warnings_are_ignored() {
        let mut c = ActuatorError::new();
        for (t, byte) in [0x00u8, 0x01, 0x02, 0x03].into_iter().enumerate() {
            let mut i = input_with_command(t as u64 + 1, t as u64);
            i.joint_state.error = [byte; N_JOINTS];
            assert_eq!(run(&mut c, &i, 0), None, "byte {byte:#04x}");
        }
    }

    #[test]
    fn every_fault_bit_trips_naming_the_joint() {
        for bit in 2..7 {
            let mut c = ActuatorError::new();
            let mut i = input_with_command(1, 0);
            // A warning bit alongside does not hide the fault.
            i.joint_state.error[13] = (1 << bit) | 0x02;
            let t = run(&mut c, &i, 0).unwrap_or_else(|| panic!("bit {bit} did not trip"));
            assert_eq!(t.rule, Rule::ActuatorError);
            assert_eq!(t.subject, Subject::Joint(13));
            assert_eq!(t.value, ((1 << bit) | 0x02) as f64);
            assert!(t.to_string().contains("left_elbow_pitch"), "{t}");
        }
    }

    #[test]
    fn missing_reply_trips_after_the_allowed_ticks() {
        let mut c = ActuatorError::new();
        let mut tripped = None;
        for t in 1..=10u64 {
            let mut i = input_with_command(t, t - 1);
            if t >= 4 {
                i.joint_state.error[7] = NO_REPLY;
            }
            if let Some(trip) = run(&mut c, &i, 2) {
                tripped.get_or_insert((t, trip.subject));
            }
        }
        // Missing at 4, 5 (2 allowed), trips on the third: tick 6.
        assert_eq!(tripped, Some((6, Subject::Joint(7))));
        // A reply in between resets the count.
        let mut c = ActuatorError::new();
        for t in 1..=20u64 {
            let mut i = input_with_command(t, t - 1);
            if t % 3 != 0 {
                i.joint_state.error[7] = NO_REPLY;
            }
            assert_eq!(run(&mut c, &i, 2), None, "tick {t}");
        }
    }
}
