//! Mapping between the wire messages (`artemis-msgs`) and the safety crate's views.

use artemis_msgs::{
    CommandMode as WireMode, FsmState, ImuSample, JointCommand, JointState, NO_JOINT, SafetyState,
    SafetyStatus,
};
use artemis_safety::checks::{NO_REPLY, WARNING_MASK};
use artemis_safety::{
    Behaviour, CommandMode, CommandView, ImuView, JointStateView, LatchState, N_JOINTS, Subject,
    Trip,
};
use core::fmt::Write;

pub fn joint_state(m: &JointState) -> JointStateView {
    JointStateView {
        q: m.q,
        qd: m.dq,
        tau: m.tau,
        error: m.error,
        robot_time_ns: m.robot_time_ns,
    }
}

pub fn imu(m: &ImuSample) -> ImuView {
    ImuView {
        accel: m.accel,
        gyro: m.gyro,
        robot_time_ns: m.robot_time_ns,
    }
}

pub fn command(m: &JointCommand) -> CommandView {
    let mode = match m.mode() {
        Ok(WireMode::Off) => CommandMode::Off,
        Ok(WireMode::Command) => CommandMode::Command,
        Ok(WireMode::Damping) => CommandMode::Damping,
        Err(e) => CommandMode::Invalid(e.value),
    };
    CommandView {
        source_seq: m.source_seq,
        mode,
        q_des: m.q_des,
        qd_des: m.dq_des,
        tau_ff: m.tau_ff,
        kp: m.kp,
        kd: m.kd,
    }
}

/// Threshold set for the controller's FSM state and gait: WALK counts as running while RUN's
/// settings are in force (after RUN, until the gait stops; their touchdowns are RUN's) or
/// while the gait still has flights (the lift-off percentage slewing back to 1).
pub fn behaviour(s: &artemis_msgs::ControllerStatus) -> Behaviour {
    let flights = s.gait_lift_off > 0.0 && s.gait_lift_off < 1.0 - 1e-9;
    match s.state() {
        Ok(FsmState::Walk) if flights || s.gait_running_set != 0 => Behaviour::Running,
        Ok(FsmState::Walk) => Behaviour::Walking,
        Ok(FsmState::Run) => Behaviour::Running,
        Ok(FsmState::Balance) => Behaviour::Balancing,
        _ => Behaviour::Standing,
    }
}

/// A fixed-capacity `fmt::Write` target, so formatting a reason does not allocate.
struct Fixed<'a> {
    buf: &'a mut [u8],
    len: usize,
}

impl Write for Fixed<'_> {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        for ch in s.chars() {
            let mut b = [0u8; 4];
            let e = ch.encode_utf8(&mut b).as_bytes();
            if self.len + e.len() > self.buf.len() {
                return Ok(());
            }
            self.buf[self.len..self.len + e.len()].copy_from_slice(e);
            self.len += e.len();
        }
        Ok(())
    }
}

/// Compact reason, e.g. `command_stale: 3 > 2` or `command_torque_limit left_knee_pitch: 200 > 167`.
/// `links` names the self-collision shapes (`Subject::LinkPair` indices).
pub fn reason(trip: &Trip, links: &[String], out: &mut [u8; 64]) {
    out.fill(0);
    let mut w = Fixed { buf: out, len: 0 };
    let _ = write!(w, "{}", trip.rule.name());
    match trip.subject {
        Subject::Joint(j) => {
            if let Some(n) = artemis_safety::JOINT_NAMES.get(j as usize) {
                let _ = write!(w, " {n}");
            }
        }
        Subject::LinkPair(a, b) => {
            let name = |i: u16| links.get(i as usize).map(|s| s.as_str()).unwrap_or("?");
            let _ = write!(w, " {}/{}", name(a), name(b));
        }
        Subject::Axis(a) => {
            let _ = write!(w, " {}", ["x", "y", "z"].get(a as usize).unwrap_or(&"?"));
        }
        Subject::Robot => {}
    }
    if trip.value.is_finite() {
        let cmp = if trip.value < trip.threshold {
            "<"
        } else {
            ">"
        };
        let _ = write!(w, ": {:.4} {cmp} {:.4}", trip.value, trip.threshold);
    } else {
        let _ = write!(w, ": {} {}", trip.quantity.name(), trip.value);
    }
}

/// Changes of a joint's warning bits that are logged; later ones are not (a flickering
/// communication warning must not flood the log).
pub const WARNING_LOG_LIMIT: u32 = 20;

/// The actuator warning bits (communication, overheat: self-clearing, not a trip; docs/PROTOCOLS.md
/// 1.7) last logged per joint, so the log shows that safety saw a warning and when it cleared.
pub struct WarningLog {
    last: [u8; N_JOINTS],
    logged: [u32; N_JOINTS],
}

impl WarningLog {
    pub fn new() -> Self {
        WarningLog {
            last: [0; N_JOINTS],
            logged: [0; N_JOINTS],
        }
    }

    /// Calls `f(joint, bits, last)` for each joint whose warning bits differ from the last
    /// logged (`bits` 0 = cleared; `last` = the final change logged for this joint). A tick
    /// without a reply (`NO_REPLY`) says nothing about warnings and changes nothing.
    pub fn update(&mut self, error: &[u8; N_JOINTS], mut f: impl FnMut(usize, u8, bool)) {
        for (j, &e) in error.iter().enumerate() {
            let bits = e & WARNING_MASK;
            if e & NO_REPLY != 0 || bits == self.last[j] {
                continue;
            }
            self.last[j] = bits;
            if self.logged[j] < WARNING_LOG_LIMIT {
                self.logged[j] += 1;
                f(j, bits, self.logged[j] == WARNING_LOG_LIMIT);
            }
        }
    }
}

/// Fills the status message from the latch (the header is stamped by the publisher).
pub fn status(
    out: &mut SafetyStatus,
    tick: u64,
    heartbeat: u64,
    state: &LatchState,
    reason_text: &[u8; 64],
) {
    out.tick = tick;
    out.heartbeat = heartbeat;
    match *state {
        LatchState::Armed => {
            out.set_state(SafetyState::Ok);
            out.trip_tick = 0;
            out.last_valid_command_seq = 0;
            out.check = 0;
            out.joint = NO_JOINT;
            out.value = 0.0;
            out.threshold = 0.0;
            out.reason = [0; 64];
        }
        LatchState::Halted {
            trip,
            tick,
            last_valid_command_seq,
        } => {
            out.set_state(SafetyState::HaltDamping);
            out.trip_tick = tick;
            out.last_valid_command_seq = last_valid_command_seq.unwrap_or(0);
            out.check = trip.rule.code();
            out.joint = match trip.subject {
                Subject::Joint(j) => j as u16,
                _ => NO_JOINT,
            };
            out.value = trip.value;
            out.threshold = trip.threshold;
            out.reason = *reason_text;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use artemis_safety::{Quantity, Rule};

    #[test]
    fn walking_with_flights_left_or_after_run_uses_the_running_thresholds() {
        let mut c = artemis_msgs::ControllerStatus {
            state: FsmState::Walk.as_u8(),
            gait_lift_off: 1.0,
            ..Default::default()
        };
        assert_eq!(behaviour(&c), Behaviour::Walking);
        c.gait_lift_off = 0.85;
        assert_eq!(behaviour(&c), Behaviour::Running);
        // WALK after RUN: the flights are over, RUN's settings are still in force.
        c.gait_lift_off = 1.0;
        c.gait_running_set = 1;
        assert_eq!(behaviour(&c), Behaviour::Running);
        c.gait_running_set = 0;
        c.state = FsmState::Run.as_u8();
        c.gait_lift_off = 1.0;
        assert_eq!(behaviour(&c), Behaviour::Running);
        c.state = FsmState::Balance.as_u8();
        c.gait_lift_off = 0.0;
        assert_eq!(behaviour(&c), Behaviour::Balancing);
        c.state = 200;
        assert_eq!(behaviour(&c), Behaviour::Standing);
    }

    #[test]
    fn warnings_are_logged_on_change_only_and_bounded() {
        let mut w = WarningLog::new();
        let mut seen = vec![];
        let mut e = [0u8; N_JOINTS];
        w.update(&e, |j, b, l| seen.push((j, b, l)));
        assert!(seen.is_empty(), "no warning, nothing logged");
        e[3] = 0x03;
        w.update(&e, |j, b, l| seen.push((j, b, l)));
        w.update(&e, |j, b, l| seen.push((j, b, l)));
        assert_eq!(seen, [(3, 0x03, false)], "a held warning is logged once");
        // A missing reply and fault bits do not change what is known about warnings.
        e[3] = NO_REPLY;
        w.update(&e, |j, b, l| seen.push((j, b, l)));
        e[3] = 0x13;
        w.update(&e, |j, b, l| seen.push((j, b, l)));
        assert_eq!(seen.len(), 1);
        e[3] = 0;
        w.update(&e, |j, b, l| seen.push((j, b, l)));
        assert_eq!(seen[1], (3, 0, false), "clearing is logged");
        seen.clear();
        for i in 0..100 {
            e[5] = (i % 2) as u8;
            w.update(&e, |j, b, l| seen.push((j, b, l)));
        }
        assert_eq!(seen.len(), WARNING_LOG_LIMIT as usize);
        assert!(seen.last().unwrap().2, "the last logged change says so");
    }

    fn text(t: &Trip) -> String {
        let mut b = [0u8; 64];
        reason(t, &[], &mut b);
        artemis_msgs::read_fixed_str(&b).to_string()
    }

    #[test]
    fn reasons_are_short_and_name_rule_joint_and_values() {
        let t = Trip {
            rule: Rule::CommandTorqueLimit,
            subject: Subject::Joint(3),
            quantity: Quantity::Torque,
            value: 200.0,
            threshold: 167.0,
        };
        assert_eq!(
            text(&t),
            "command_torque_limit left_knee_pitch: 200.0000 > 167.0000"
        );
        let nan = Trip {
            value: f64::NAN,
            threshold: f64::INFINITY,
            rule: Rule::CommandNonFinite,
            ..t
        };
        assert_eq!(
            text(&nan),
            "command_non_finite left_knee_pitch: torque [N m] NaN"
        );
        // The longest joint and rule names still fit (truncated, never split in a char).
        let long = Trip {
            rule: Rule::StartedWhileCommanding,
            subject: Subject::Joint(16),
            value: -123456.789,
            ..t
        };
        assert!(text(&long).len() <= 64);
        let pair = Trip {
            rule: Rule::SelfCollision,
            subject: Subject::LinkPair(1, 0),
            quantity: Quantity::Distance,
            value: -0.02,
            threshold: 0.01,
        };
        let mut b = [0u8; 64];
        reason(&pair, &["body".into(), "left_fore_arm".into()], &mut b);
        assert_eq!(
            artemis_msgs::read_fixed_str(&b),
            "self_collision left_fore_arm/body: -0.0200 < 0.0100"
        );
    }

    #[test]
    fn halted_status_carries_trip_and_latency_fields() {
        let t = Trip {
            rule: Rule::CommandStale,
            subject: Subject::Robot,
            quantity: Quantity::AgeTicks,
            value: 3.0,
            threshold: 2.0,
        };
        let mut b = [0u8; 64];
        reason(&t, &[], &mut b);
        let mut s = SafetyStatus::default();
        let halted = LatchState::Halted {
            trip: t,
            tick: 103,
            last_valid_command_seq: Some(100),
        };
        status(&mut s, 110, 7, &halted, &b);
        assert_eq!(s.state(), Ok(SafetyState::HaltDamping));
        assert_eq!(
            (s.tick, s.heartbeat, s.trip_tick, s.last_valid_command_seq),
            (110, 7, 103, 100)
        );
        assert_eq!((s.check, s.joint), (Rule::CommandStale.code(), NO_JOINT));
        assert_eq!(s.reason(), "command_stale: 3.0000 > 2.0000");
        status(&mut s, 111, 8, &LatchState::Armed, &b);
        assert_eq!(s.state(), Ok(SafetyState::Ok));
        assert_eq!((s.check, s.trip_tick), (0, 0));
    }
}
