//! The controller's handling of what arrives on the bus: arbitrary bytes reinterpreted as the
//! `#[repr(C)]` messages (as a receiver sees shared memory), NaN, infinities, huge values,
//! time and sequence jumps and out-of-range enum bytes included.
//!
//! - `operator`: the pure functions the controller process calls on each `OperatorCommand`
//!   and `JointState` (`artemis_control::inputs`: `TickOperator::apply`, `operator_due`,
//!   `tick_inputs`; `Setpoint::apply` with the shipped `[operator]` limits; `ModeEdge`).
//!   Properties: the set-point is finite and inside the limits; a set, finite, in-range field
//!   is applied as sent and not reported clamped; nothing unset is reported clamped; safety is
//!   trusted only from an OK status.
//! - `controller`: whole sequences of joint states, IMU samples, safety statuses and operator
//!   commands through the same arrival rules as the process into a fresh
//!   `artemis_control::Controller` (FSM, STAND, estimation, WBC, WALK/RUN), one tick per joint
//!   state. Property: every command is finite and, in command mode, its positions inside the
//!   joint limits, its torques inside the effort limits and its gains inside the configured
//!   ones (what the safety process's command check demands).

use std::path::Path;

use artemis_control::inputs::{self as rules, TickOperator};
use artemis_control::{
    Controller, ControllerConfig, JointCommandOut, ModeEdge, Setpoint, SetpointLimits,
};
use artemis_joints::N_JOINTS;
use artemis_model::Model;
use artemis_msgs::{
    ImuSample, JointState, Message, ModeRequest, OperatorCommand, SafetyState, SafetyStatus,
    SetpointField,
};

use crate::Target;
use crate::mutate::{Dictionary, mutate};
use crate::rng::Rng;

/// A message of type `M` from the first `size_of::<M>()` bytes of `b` (zero-filled if short).
pub fn from_bytes<M: Message>(b: &[u8]) -> M {
    let mut m = M::zeroed();
    let n = b.len().min(size_of::<M>());
    // SAFETY: every message field is an integer, a float or an array of them (the contract's
    // `Zero` types), so any byte pattern is a valid value; `n` is within both buffers.
    unsafe { std::ptr::copy_nonoverlapping(b.as_ptr(), (&mut m as *mut M).cast::<u8>(), n) };
    m
}

/// The bytes of a message.
pub fn to_bytes<M: Message>(m: &M) -> &[u8] {
    // SAFETY: reading a `Copy` plain-data value as bytes; the messages have no padding
    // (compile-time size checks in artemis-msgs) or only explicit `_pad` fields.
    unsafe { std::slice::from_raw_parts((m as *const M).cast::<u8>(), size_of::<M>()) }
}

const KIND_JS: u8 = 0;
const KIND_OP: u8 = 1;
const KIND_SAFETY: u8 = 2;
const KIND_IMU: u8 = 3;

fn record_len(kind: u8) -> usize {
    match kind % 4 {
        KIND_JS => size_of::<JointState>(),
        KIND_OP => size_of::<OperatorCommand>(),
        KIND_SAFETY => size_of::<SafetyStatus>(),
        _ => size_of::<ImuSample>(),
    }
}

fn push<M: Message>(out: &mut Vec<u8>, kind: u8, m: &M) {
    out.push(kind);
    out.extend_from_slice(to_bytes(m));
}

/// Where each record of `input` starts.
fn record_starts(input: &[u8]) -> Vec<usize> {
    let mut v = Vec::new();
    let mut at = 0;
    while at < input.len() {
        v.push(at);
        at += 1 + record_len(input[at]);
    }
    v
}

/// Splits `input` into `(kind, bytes)` records; a short last record is zero-filled later.
fn records(input: &[u8]) -> impl Iterator<Item = (u8, &[u8])> {
    let mut at = 0;
    std::iter::from_fn(move || {
        let kind = *input.get(at)? % 4;
        let end = (at + 1 + record_len(kind)).min(input.len());
        let r = (kind, &input[at + 1..end]);
        at = end;
        Some(r)
    })
}

fn edge_f64(rng: &mut Rng) -> f64 {
    *rng.pick(&[
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::MAX,
        -f64::MAX,
        1e300,
        -1e-310,
        0.0,
        -0.0,
        1e6,
    ])
}

/// A random operator command: mostly sensible, sometimes out of range or not a number.
fn operator_command(rng: &mut Rng, stamp: u64, seq: u64) -> OperatorCommand {
    let mut c = OperatorCommand::default();
    c.header.stamp_ns = stamp;
    c.header.seq = seq;
    for f in SetpointField::ALL {
        if rng.one_in(2) {
            let v = match rng.below(8) {
                0 => edge_f64(rng),
                1 => rng.uniform(-10.0, 10.0),
                _ => match f {
                    SetpointField::ComHeight => rng.uniform(0.6, 1.0),
                    SetpointField::LiftOff => rng.uniform(0.5, 1.0),
                    _ => rng.uniform(-0.5, 0.5),
                },
            };
            c.set(f, v);
        }
    }
    if rng.one_in(8) {
        c.fields |= (rng.next_u64() as u32) & !0xFF;
    }
    c.mode_request = if rng.one_in(10) {
        rng.byte()
    } else {
        rng.below(6) as u8
    };
    c.rearm = if rng.one_in(6) {
        1
    } else if rng.one_in(20) {
        rng.byte()
    } else {
        0
    };
    c
}

/// The operator-input target.
pub struct OperatorTarget {
    limits: SetpointLimits,
}

impl OperatorTarget {
    /// With the shipped `[operator]` limits.
    pub fn new(root: &Path) -> Result<Self, String> {
        let c = ControllerConfig::from_file(root.join("config/controller.toml"))
            .map_err(|e| e.to_string())?;
        Ok(OperatorTarget { limits: c.operator })
    }
}

impl Target for OperatorTarget {
    fn name(&self) -> &'static str {
        "operator"
    }

    fn describe(&self) -> &'static str {
        "bytes as OperatorCommand/JointState/SafetyStatus/ImuSample through inputs::TickOperator, operator_due, tick_inputs, Setpoint::apply and ModeEdge; the set-point must stay finite and inside [operator]"
    }

    fn generate(&mut self, rng: &mut Rng, out: &mut Vec<u8>) {
        let n = 1 + rng.below(8);
        for i in 0..n {
            let stamp = rng.next_u64() >> 1;
            push(out, KIND_OP, &operator_command(rng, stamp, i as u64));
        }
        let mut js = JointState::default();
        js.header.seq = rng.next_u64() >> rng.below(64);
        js.header.stamp_ns = rng.next_u64() >> 1;
        js.robot_time_ns = rng.next_u64() >> rng.below(64);
        push(out, KIND_JS, &js);
        let s = SafetyStatus {
            tick: js.header.seq.wrapping_sub(rng.below(30) as u64),
            state: rng.below(3) as u8,
            ..SafetyStatus::default()
        };
        push(out, KIND_SAFETY, &s);
        push(out, KIND_IMU, &ImuSample::default());
        let dict = Dictionary {
            tokens: &[&[0xFF; 8], &[0; 8]],
            text: false,
        };
        mutate(out, &[], &dict, rng, 8192);
    }

    fn run(&mut self, input: &[u8]) -> Result<(), String> {
        let mut sp = Setpoint::default();
        let mut edge = ModeEdge::default();
        let mut tick = TickOperator::default();
        let (mut js, mut safety, mut imu) = (None, None, None);
        for (kind, b) in records(input) {
            match kind {
                KIND_OP => {
                    let op: OperatorCommand = from_bytes(b);
                    let _ = rules::operator_due(
                        op.header.stamp_ns,
                        op.header.seq,
                        op.header.stamp_ns / 2,
                    );
                    let mode = tick.apply(&op);
                    if mode.is_ok() != op.mode_request().is_ok() {
                        return Err("TickOperator::apply and mode_request disagree".into());
                    }
                    if let Ok(m) = op.mode_request() {
                        let _ = edge.update(m);
                        if m != ModeRequest::None && tick.fsm.request != Some(m) {
                            return Err(format!("request {m:?} not kept by TickOperator"));
                        }
                    }
                    let before = sp;
                    let clamped = sp.apply(&op, &self.limits);
                    check_setpoint(&sp, &before, &op, clamped, &self.limits)?;
                }
                KIND_JS => js = Some(from_bytes::<JointState>(b)),
                KIND_SAFETY => safety = Some(from_bytes::<SafetyStatus>(b)),
                _ => imu = Some(from_bytes::<ImuSample>(b)),
            }
        }
        if let Some(js) = js {
            let t = rules::tick_inputs(
                &js,
                imu.as_ref(),
                [0.0, 0.0, 0.0, 1.0],
                safety.as_ref(),
                tick,
            );
            if !t.time.is_finite() || t.time < 0.0 {
                return Err(format!(
                    "tick time {} from robot_time_ns {}",
                    t.time, js.robot_time_ns
                ));
            }
            let ok = safety
                .as_ref()
                .is_some_and(|s| s.state() == Ok(SafetyState::Ok));
            if t.fsm.safety_ok && !ok {
                return Err("safety trusted without an OK status".into());
            }
        }
        Ok(())
    }
}

fn check_setpoint(
    sp: &Setpoint,
    before: &Setpoint,
    op: &OperatorCommand,
    clamped: u32,
    limits: &SetpointLimits,
) -> Result<(), String> {
    let all = SetpointField::ALL.iter().fold(0, |m, f| m | f.bit());
    if clamped & !(op.fields & all) != 0 {
        return Err(format!(
            "clamped mask {clamped:#x} names fields not set ({:#x})",
            op.fields
        ));
    }
    for f in SetpointField::ALL {
        let v = match f {
            SetpointField::Vx => Some(sp.velocity[0]),
            SetpointField::Vy => Some(sp.velocity[1]),
            SetpointField::YawRate => Some(sp.velocity[2]),
            SetpointField::ComHeight => sp.com_height,
            SetpointField::Roll => Some(sp.rpy[0]),
            SetpointField::Pitch => Some(sp.rpy[1]),
            SetpointField::Yaw => Some(sp.rpy[2]),
            SetpointField::LiftOff => Some(sp.lift_off_percentage),
        };
        let Some(v) = v else { continue };
        let (lo, hi) = limits.range(f);
        // The default lift-off percentage (1) and zeros are inside every shipped range.
        if !v.is_finite() || (op.sets(f) && !(lo..=hi).contains(&v)) {
            return Err(format!(
                "{} = {v} after a command of {} (limits [{lo}, {hi}])",
                f.name(),
                op.value(f)
            ));
        }
        let raw = op.value(f);
        if op.sets(f)
            && raw.is_finite()
            && (lo..=hi).contains(&raw)
            && (v != raw || clamped & f.bit() != 0)
        {
            return Err(format!(
                "{} = {raw} inside the limits became {v} (clamped {clamped:#x})",
                f.name()
            ));
        }
        if !op.sets(f) && *sp != *before && field_differs(sp, before, f) {
            return Err(format!(
                "{} changed though the command does not set it",
                f.name()
            ));
        }
    }
    Ok(())
}

fn field_differs(a: &Setpoint, b: &Setpoint, f: SetpointField) -> bool {
    match f {
        SetpointField::Vx => a.velocity[0] != b.velocity[0],
        SetpointField::Vy => a.velocity[1] != b.velocity[1],
        SetpointField::YawRate => a.velocity[2] != b.velocity[2],
        SetpointField::ComHeight => a.com_height != b.com_height,
        SetpointField::Roll => a.rpy[0] != b.rpy[0],
        SetpointField::Pitch => a.rpy[1] != b.rpy[1],
        SetpointField::Yaw => a.rpy[2] != b.rpy[2],
        SetpointField::LiftOff => a.lift_off_percentage != b.lift_off_percentage,
    }
}

/// The whole-controller target.
pub struct ControllerTarget {
    model: Model,
    config: ControllerConfig,
    max_kp: [f64; N_JOINTS],
    max_kd: [f64; N_JOINTS],
    /// Ticks (joint states) run so far, per FSM state after the tick (`FsmState` order).
    pub ticks: [u64; 6],
    /// Messages decoded and fed so far (joint states, IMU samples, safety statuses, operator
    /// commands): the generated inputs the controller handled.
    pub messages: u64,
}

impl ControllerTarget {
    /// With the shipped configuration and model.
    pub fn new(root: &Path) -> Result<Self, String> {
        let config = ControllerConfig::from_file(root.join("config/controller.toml"))
            .map_err(|e| e.to_string())?;
        let model = Model::load(root.join(&config.urdf), root.join(&config.actuators))
            .map_err(|e| e.to_string())?;
        let mut max_kp = [0.0; N_JOINTS];
        let mut max_kd = [0.0; N_JOINTS];
        for k in 0..N_JOINTS {
            max_kp[k] = config.kp[k]
                .max(config.balance.kp[k])
                .max(config.walk.kp[k]);
            max_kd[k] = config.kd[k]
                .max(config.balance.kd[k])
                .max(config.walk.kd[k]);
        }
        Ok(ControllerTarget {
            model,
            config,
            max_kp,
            max_kd,
            ticks: [0; 6],
            messages: 0,
        })
    }

    fn check(&self, out: &JointCommandOut, tick: u64) -> Result<(), String> {
        let m = &self.model;
        for k in 0..N_JOINTS {
            let name = artemis_joints::JOINT_NAMES[k];
            let vals = [
                out.q_des[k],
                out.dq_des[k],
                out.tau_ff[k],
                out.kp[k],
                out.kd[k],
            ];
            if vals.iter().any(|x| !x.is_finite()) {
                return Err(format!(
                    "tick {tick}: {name}: non-finite command {vals:?} ({:?})",
                    out.mode
                ));
            }
            // Limits bind in command mode only: in Off and Damping the drives ignore q_des,
            // τ_ff and kp, and safety checks them only for being finite (checks/command.rs).
            if out.mode != artemis_control::CommandMode::Command {
                continue;
            }
            let eps = 1e-9;
            if out.q_des[k] < m.lower_limits[k] - eps || out.q_des[k] > m.upper_limits[k] + eps {
                return Err(format!(
                    "tick {tick}: {name}: q_des {} outside [{}, {}]",
                    out.q_des[k], m.lower_limits[k], m.upper_limits[k]
                ));
            }
            if out.tau_ff[k].abs() > m.effort_limits[k] + eps {
                return Err(format!(
                    "tick {tick}: {name}: tau_ff {} beyond {}",
                    out.tau_ff[k], m.effort_limits[k]
                ));
            }
            if !(0.0..=self.max_kp[k] + eps).contains(&out.kp[k])
                || !(0.0..=self.max_kd[k] + eps).contains(&out.kd[k])
            {
                return Err(format!(
                    "tick {tick}: {name}: gains kp {} kd {} outside the configured [0, {}], [0, {}]",
                    out.kp[k], out.kd[k], self.max_kp[k], self.max_kd[k]
                ));
            }
        }
        Ok(())
    }
}

impl Target for ControllerTarget {
    fn name(&self) -> &'static str {
        "controller"
    }

    fn describe(&self) -> &'static str {
        "sequences of bytes as JointState/ImuSample/SafetyStatus/OperatorCommand through the process's arrival rules into a fresh Controller (FSM, STAND, estimation, WBC, WALK/RUN); every command finite and inside joint, effort and gain limits"
    }

    fn generate(&mut self, rng: &mut Rng, out: &mut Vec<u8>) {
        // A robot standing and balancing (time steps up to 50 ms reach BALANCE and WALK in a
        // few hundred ticks), with operator commands, safety trips and re-arms.
        let dt: u64 = *rng.pick(&[1_000_000, 5_000_000, 20_000_000, 50_000_000]);
        let ticks = 20 + rng.below(200);
        let mut t = 1_000_000_000u64;
        for k in 1..=ticks as u64 {
            t += dt;
            if rng.one_in(60) {
                t = t.wrapping_add(rng.next_u64() >> rng.below(64));
            }
            if k % 2 == 0 {
                let mut imu = ImuSample::default();
                imu.header.stamp_ns = t;
                imu.robot_time_ns = t;
                let tilt = rng.uniform(-0.02, 0.02);
                imu.quat = [tilt, 0.0, 0.0, (1.0 - tilt * tilt).sqrt()];
                imu.accel = [0.0, 0.0, 9.81];
                imu.gyro = [rng.uniform(-0.01, 0.01), 0.0, 0.0];
                push(out, KIND_IMU, &imu);
            }
            let mut s = SafetyStatus {
                tick: k - 1,
                ..SafetyStatus::default()
            };
            s.header.stamp_ns = t;
            s.set_state(if rng.one_in(80) {
                SafetyState::HaltDamping
            } else {
                SafetyState::Ok
            });
            push(out, KIND_SAFETY, &s);
            if rng.one_in(25) {
                push(out, KIND_OP, &operator_command(rng, t - 1, k));
            }
            let mut js = JointState::default();
            js.header.seq = k;
            js.header.stamp_ns = t;
            js.robot_time_ns = t;
            for j in 0..N_JOINTS {
                js.q[j] = self.config.stand_posture[j] + rng.uniform(-0.01, 0.01);
                js.dq[j] = rng.uniform(-0.05, 0.05);
                js.tau[j] = rng.uniform(-5.0, 5.0);
            }
            js.toe_force = [150.0, 150.0];
            js.heel_force = [150.0, 150.0];
            push(out, KIND_JS, &js);
        }
        // Field-level edits that keep the records aligned (most of them), then now and then a
        // byte-level mutation that may shift everything after it into garbage.
        let starts: Vec<usize> = record_starts(out);
        for _ in 0..1 + rng.below(1 + ticks / 8) {
            let at = *rng.pick(&starts);
            let len = record_len(out[at]);
            let off = at + 1 + rng.below(len);
            if rng.one_in(3) {
                out[off] = rng.byte();
            } else {
                // An edge value over a (probably) 8-byte-aligned field.
                let off = at + 1 + (off - at - 1) / 8 * 8;
                let (e, n) = crate::mutate::binary_edge(rng);
                let end = (off + n).min(at + 1 + len);
                out[off..end].copy_from_slice(&e[..end - off]);
            }
        }
        if rng.one_in(8) {
            let dict = Dictionary {
                tokens: &[&[KIND_JS], &[KIND_OP]],
                text: false,
            };
            mutate(out, &[], &dict, rng, 1 << 20);
        }
    }

    fn stats(&self) -> Option<String> {
        let t = &self.ticks;
        Some(format!(
            "{} messages, {} controller ticks: PASSIVE {}, STAND {}, BALANCE {}, WALK {}, RUN {}, HALT_DAMPING {}",
            self.messages,
            t.iter().sum::<u64>(),
            t[0],
            t[1],
            t[3],
            t[4],
            t[5],
            t[2]
        ))
    }

    fn run(&mut self, input: &[u8]) -> Result<(), String> {
        let mut c =
            Controller::new(self.model.clone(), self.config.clone()).map_err(|e| e.to_string())?;
        // The process's arrival rules (processes/controller/src/main.rs), on `inputs`' functions.
        let started = 0u64;
        let mut base_quat = [0.0, 0.0, 0.0, 1.0];
        let mut imu_last: Option<ImuSample> = None;
        let mut imu_new: Option<ImuSample> = None;
        let mut safety: Option<SafetyStatus> = None;
        let mut held_safety: Option<SafetyStatus> = None;
        let mut safety_new: Vec<SafetyStatus> = Vec::new();
        let mut held_ops: Vec<OperatorCommand> = Vec::with_capacity(16);
        let mut out = JointCommandOut::default();
        for (kind, b) in records(input) {
            self.messages += 1;
            match kind {
                KIND_IMU => imu_new = Some(from_bytes(b)),
                KIND_SAFETY => safety_new.push(from_bytes(b)),
                KIND_OP => {
                    let op: OperatorCommand = from_bytes(b);
                    if rules::operator_before_start(op.header.stamp_ns, started) {
                        continue;
                    }
                    if held_ops.len() == held_ops.capacity() {
                        held_ops.remove(0);
                    }
                    held_ops.push(op);
                }
                _ => {
                    let js: JointState = from_bytes(b);
                    if let Some(imu) = imu_new.take()
                        && imu.quat.iter().all(|x| x.is_finite())
                    {
                        base_quat = imu.quat;
                        imu_last = Some(imu);
                    }
                    let k = js.header.seq;
                    if let Some(s) = held_safety.take_if(|s| rules::safety_usable(s.tick, k)) {
                        safety = Some(s);
                    }
                    for s in safety_new.drain(..) {
                        if rules::safety_usable(s.tick, k) {
                            safety = Some(s);
                        } else {
                            held_safety = Some(s);
                        }
                    }
                    let due = held_ops
                        .iter()
                        .take_while(|op| {
                            rules::operator_due(op.header.stamp_ns, js.header.stamp_ns, started)
                                == Some(true)
                        })
                        .count();
                    let mut tick_op = TickOperator::default();
                    for op in held_ops.drain(..due) {
                        let _ = tick_op.apply(&op);
                    }
                    let inputs = rules::tick_inputs(
                        &js,
                        imu_last.as_ref(),
                        base_quat,
                        safety.as_ref(),
                        tick_op,
                    );
                    let state = c.tick(&inputs, &mut out);
                    self.ticks[(state.as_u8() as usize).min(5)] += 1;
                    self.check(&out, k)?;
                }
            }
        }
        Ok(())
    }
}
