//! How the controller interface turns what arrived on the bus into one tick's
//! [`TickInputs`] (Pseudocode 2, "read sensors, safety and operator"). One copy, used by the
//! controller process, by `artemis-replay` and by the replay test, so replay is checked
//! against the rules the process runs.
//!
//! Per joint state `k` (stamp `s_k`) the interface uses:
//! - the newest IMU sample with a finite quaternion;
//! - the newest safety status of an earlier tick (`tick < k`): in lockstep status `k − 1` is
//!   out before joint state `k` while status `k` races with the read;
//! - the operator commands stamped before `s_k` and not before the controller started (the
//!   service history replays an old command to a late joiner). Mode requests (the last one
//!   wins) and re-arms are decoded here; the newest command carries the set-point.

use artemis_msgs::{
    ImuSample, JointState, ModeRequest, OperatorCommand, SafetyState, SafetyStatus,
};

use crate::{EstimatorSensors, FsmInputs, TickInputs};

/// Safety is trusted only while its newest status is at most this many joint-state ticks old.
pub const SAFETY_FRESH_TICKS: u64 = 20;

/// A safety status may be used for joint state `k`.
#[inline]
pub fn safety_usable(status_tick: u64, k: u64) -> bool {
    status_tick < k
}

/// An operator command stamped `op_stamp` is from before a controller that started at
/// `started` (replayed by the service history) and is never applied.
#[inline]
pub fn operator_before_start(op_stamp: u64, started: u64) -> bool {
    op_stamp < started
}

/// Operator command stamped `op_stamp` is due at the joint state stamped `js_stamp`, for a
/// controller that started at `started`: `Some(true)` due, `Some(false)` not yet, `None`
/// never (from before the start).
#[inline]
pub fn operator_due(op_stamp: u64, js_stamp: u64, started: u64) -> Option<bool> {
    (!operator_before_start(op_stamp, started)).then_some(op_stamp < js_stamp)
}

/// The FSM inputs and the newest operator command of one tick, accumulated command by command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickOperator {
    /// Request and re-arm so far; safety is set by [`tick_inputs`].
    pub fsm: FsmInputs,
    /// The newest command applied.
    pub operator: Option<OperatorCommand>,
}

impl Default for TickOperator {
    fn default() -> Self {
        TickOperator {
            fsm: FsmInputs {
                safety_ok: false,
                request: None,
                rearm: false,
                balance_ready: false,
                walk_ready: false,
                walk_stopped: false,
            },
            operator: None,
        }
    }
}

impl TickOperator {
    /// Applies one due command. A mode byte that is not a [`ModeRequest`] is returned as an
    /// error (the rest of the command still applies).
    pub fn apply(&mut self, op: &OperatorCommand) -> Result<(), artemis_msgs::InvalidEnum> {
        let mode = op.mode_request();
        if let Ok(r) = mode
            && r != ModeRequest::None
        {
            self.fsm.request = Some(r);
        }
        self.fsm.rearm |= op.rearm == 1;
        self.operator = Some(*op);
        mode.map(|_| ())
    }
}

/// One tick's inputs from joint state `js`, the IMU sample in use (if any), the base
/// orientation held from the last good sample, the newest usable safety status and the
/// operator commands applied this tick.
pub fn tick_inputs(
    js: &JointState,
    imu: Option<&ImuSample>,
    base_quat: [f64; 4],
    safety: Option<&SafetyStatus>,
    op: TickOperator,
) -> TickInputs {
    let mut fsm = op.fsm;
    fsm.safety_ok = safety.is_some_and(|s| {
        s.state() == Ok(SafetyState::Ok)
            && js.header.seq.saturating_sub(s.tick) <= SAFETY_FRESH_TICKS
    });
    TickInputs {
        time: js.robot_time_ns as f64 * 1e-9,
        q: js.q,
        dq: js.dq,
        base_quat,
        fsm,
        sensors: imu.map(|imu| EstimatorSensors {
            tau: js.tau,
            toe_force: js.toe_force,
            heel_force: js.heel_force,
            imu_accel: imu.accel,
            imu_gyro: imu.gyro,
            imu_time_ns: imu.robot_time_ns,
        }),
        operator: op.operator,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rules_of_one_tick() {
        assert!(safety_usable(9, 10) && !safety_usable(10, 10));
        assert_eq!(operator_due(5, 10, 6), None);
        assert!(operator_before_start(5, 6) && !operator_before_start(6, 6));
        assert_eq!(operator_due(7, 10, 6), Some(true));
        assert_eq!(operator_due(10, 10, 6), Some(false));

        let mut op = TickOperator::default();
        let mut a = OperatorCommand::default();
        a.set_mode_request(ModeRequest::Walk);
        a.vx = 0.3;
        let b = OperatorCommand {
            rearm: 1,
            vx: 0.5,
            ..OperatorCommand::default()
        };
        op.apply(&a).unwrap();
        op.apply(&b).unwrap();
        let mut bad = b;
        bad.mode_request = 200;
        assert!(op.apply(&bad).is_err());
        // The last real request stays, re-arm sticks, the newest command carries the set-point.
        assert_eq!(op.fsm.request, Some(ModeRequest::Walk));
        assert!(op.fsm.rearm);
        assert_eq!(op.operator.map(|o| o.vx), Some(0.5));

        let mut js = JointState::default();
        js.header.seq = 100;
        js.robot_time_ns = 2_500_000_000;
        js.q[3] = 0.4;
        let mut s = SafetyStatus::default();
        s.set_state(SafetyState::Ok);
        s.tick = 80;
        let imu = ImuSample::default();
        let t = tick_inputs(&js, Some(&imu), [0.0, 0.0, 0.0, 1.0], Some(&s), op);
        assert!(t.fsm.safety_ok && t.sensors.is_some());
        assert_eq!((t.time, t.q[3]), (2.5, 0.4));
        s.tick = 79;
        assert!(!tick_inputs(&js, None, [0.0; 4], Some(&s), op).fsm.safety_ok);
        s.tick = 99;
        s.set_state(SafetyState::HaltDamping);
        assert!(!tick_inputs(&js, None, [0.0; 4], Some(&s), op).fsm.safety_ok);
        assert!(tick_inputs(&js, None, [0.0; 4], None, op).sensors.is_none());
    }
}
