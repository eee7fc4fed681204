//! JSON encoding and JSON Schema of every contract message.
//!
//! Each type lists its fields once, in [`LogMessage::visit`]. The encoder ([`encode_json`]) and
//! the schema generator ([`json_schema`]) are two visitors over that list, so a field that is
//! encoded is always described, with its unit. Schemas are flat and self-contained (no `$ref`,
//! no `oneOf`), which Foxglove renders. Enum bytes are logged raw (`mode`) and by name
//! (`mode_name`, `"INVALID"` for an unknown byte). Padding is not logged.

use crate::json::Json;
use artemis_msgs::{
    ControllerStatus, ImuSample, JointCommand, JointState, Message, OperatorCommand, SafetyStatus,
    SimGroundTruth, SimPush,
};

/// Receives every logged field of a message, in order.
pub trait Visitor {
    /// An unsigned integer field.
    fn u64(&mut self, name: &str, desc: &str, v: u64);
    /// A floating-point field (NaN/inf are logged as `null`).
    fn f64(&mut self, name: &str, desc: &str, v: f64);
    /// A fixed-length array of floats.
    fn f64s(&mut self, name: &str, desc: &str, v: &[f64]);
    /// A fixed-length array of small unsigned integers.
    fn u8s(&mut self, name: &str, desc: &str, v: &[u8]);
    /// A text field.
    fn str(&mut self, name: &str, desc: &str, v: &str);
}

/// A contract message that the logger writes to its own MCAP channel.
pub trait LogMessage: Message {
    /// Position of this type in [`TOPICS`] (and the writer's channel table).
    const INDEX: usize;
    /// Schema name (`artemis.<Type>`).
    const SCHEMA_NAME: &'static str;
    /// Passes every logged field to `v`.
    fn visit<V: Visitor>(&self, v: &mut V);
}

/// Number of message channels (one per contract service).
pub const N_TOPICS: usize = 8;

/// The MCAP topic of each contract type, in [`LogMessage::INDEX`] order: the iceoryx2 service
/// name with a leading `/`, so Foxglove message paths read `/artemis/joint_state.q[3]`.
pub const TOPICS: [&str; N_TOPICS] = [
    "/artemis/joint_state",
    "/artemis/imu",
    "/artemis/joint_command",
    "/artemis/safety_status",
    "/artemis/controller_status",
    "/artemis/operator_command",
    "/artemis/sim_ground_truth",
    "/artemis/sim_push",
];

/// The MCAP topic of `M`.
pub fn topic<M: LogMessage>() -> &'static str {
    TOPICS[M::INDEX]
}

fn header<V: Visitor>(h: &artemis_msgs::Header, v: &mut V) {
    v.u64(
        "stamp_ns",
        "publisher's CLOCK_MONOTONIC when filled in, ns (also the MCAP log time)",
        h.stamp_ns,
    );
    v.u64(
        "seq",
        "per-publisher sequence number, +1 per message",
        h.seq,
    );
}

fn enum_name<E: core::fmt::Display, R>(r: Result<E, R>) -> EnumName {
    match r {
        Ok(e) => {
            let mut s = EnumName::default();
            use core::fmt::Write;
            let _ = write!(s, "{e}");
            s
        }
        Err(_) => {
            let mut s = EnumName::default();
            s.push("INVALID");
            s
        }
    }
}

/// Comma-separated [`SetpointField`](artemis_msgs::SetpointField) names of `mask`'s bits
/// (unknown bits are named by number).
fn field_names(mask: u32) -> EnumName {
    use core::fmt::Write;
    let mut s = EnumName::default();
    for (i, n) in artemis_msgs::SetpointField::names(mask).enumerate() {
        if i > 0 {
            s.push(",");
        }
        s.push(n);
    }
    let known = artemis_msgs::SetpointField::ALL
        .iter()
        .fold(0, |m, f| m | f.bit());
    let unknown = mask & !known;
    if unknown != 0 {
        let _ = write!(
            s,
            "{}unknown 0x{unknown:x}",
            if s.len > 0 { "," } else { "" }
        );
    }
    s
}

/// A variant name (or a short list of names) on the stack (no allocation per message).
struct EnumName {
    buf: [u8; 96],
    len: usize,
}
impl Default for EnumName {
    fn default() -> Self {
        EnumName {
            buf: [0; 96],
            len: 0,
        }
    }
}
impl EnumName {
    fn push(&mut self, s: &str) {
        let n = s.len().min(self.buf.len() - self.len);
        self.buf[self.len..self.len + n].copy_from_slice(&s.as_bytes()[..n]);
        self.len += n;
    }
    fn as_str(&self) -> &str {
        core::str::from_utf8(&self.buf[..self.len]).unwrap_or("INVALID")
    }
}
impl core::fmt::Write for EnumName {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        self.push(s);
        Ok(())
    }
}

const JOINTS: &str = "artemis_joints::JOINT_NAMES order";

impl LogMessage for JointState {
    const INDEX: usize = 0;
    const SCHEMA_NAME: &'static str = "artemis.JointState";
    fn visit<V: Visitor>(&self, v: &mut V) {
        header(&self.header, v);
        v.u64(
            "robot_time_ns",
            "robot clock at the measurement (sim time in simulation), ns",
            self.robot_time_ns,
        );
        v.f64s("q", "joint positions, rad, JOINT_NAMES order", &self.q);
        v.f64s("dq", "joint velocities, rad/s, JOINT_NAMES order", &self.dq);
        v.f64s(
            "tau",
            "measured joint torques, N·m, JOINT_NAMES order",
            &self.tau,
        );
        v.f64s(
            "toe_force",
            "toe force sensors [left, right], N",
            &self.toe_force,
        );
        v.f64s(
            "heel_force",
            "heel force sensors [left, right], N",
            &self.heel_force,
        );
        v.u8s("error", "BEAR error byte per joint (0 = none)", &self.error);
        v.u64(
            "resets",
            "state discontinuities so far (sim resets; 0 on hardware)",
            self.resets as u64,
        );
    }
}

impl LogMessage for ImuSample {
    const INDEX: usize = 1;
    const SCHEMA_NAME: &'static str = "artemis.ImuSample";
    fn visit<V: Visitor>(&self, v: &mut V) {
        header(&self.header, v);
        v.u64(
            "robot_time_ns",
            "robot clock at the measurement, ns",
            self.robot_time_ns,
        );
        v.f64s(
            "accel",
            "specific force in the IMU frame [x, y, z], m/s²",
            &self.accel,
        );
        v.f64s(
            "gyro",
            "angular rate in the IMU frame [x, y, z], rad/s",
            &self.gyro,
        );
        v.f64s(
            "quat",
            "IMU orientation in the world (z up) [x, y, z, w]",
            &self.quat,
        );
    }
}

impl LogMessage for JointCommand {
    const INDEX: usize = 2;
    const SCHEMA_NAME: &'static str = "artemis.JointCommand";
    fn visit<V: Visitor>(&self, v: &mut V) {
        header(&self.header, v);
        v.u64(
            "source_seq",
            "seq of the JointState this command was computed from",
            self.source_seq,
        );
        v.f64s(
            "q_des",
            "desired joint positions, rad, JOINT_NAMES order",
            &self.q_des,
        );
        v.f64s("dq_des", "desired joint velocities, rad/s", &self.dq_des);
        v.f64s("tau_ff", "feed-forward torques, N·m", &self.tau_ff);
        v.f64s("kp", "position gains, N·m/rad", &self.kp);
        v.f64s("kd", "velocity gains, N·m·s/rad", &self.kd);
        v.u64(
            "mode",
            "CommandMode byte (0 Off, 1 Command, 2 Damping)",
            self.mode as u64,
        );
        v.str(
            "mode_name",
            "CommandMode name",
            enum_name(self.mode()).as_str(),
        );
    }
}

impl LogMessage for SafetyStatus {
    const INDEX: usize = 3;
    const SCHEMA_NAME: &'static str = "artemis.SafetyStatus";
    fn visit<V: Visitor>(&self, v: &mut V) {
        header(&self.header, v);
        v.u64("tick", "JointState seq the checks ran on", self.tick);
        v.u64("heartbeat", "safety cycle counter", self.heartbeat);
        v.u64(
            "trip_tick",
            "tick at which the current trip latched (0 = none)",
            self.trip_tick,
        );
        v.u64(
            "last_valid_command_seq",
            "source_seq of the last command that passed before the trip",
            self.last_valid_command_seq,
        );
        v.f64("value", "offending value of the tripped check", self.value);
        v.f64("threshold", "threshold the value violated", self.threshold);
        v.u64(
            "check",
            "id of the tripped check (0 = none)",
            self.check as u64,
        );
        v.u64(
            "joint",
            "offending joint index (65535 = none)",
            self.joint as u64,
        );
        v.u64(
            "state",
            "SafetyState byte (0 Ok, 1 HaltDamping)",
            self.state as u64,
        );
        v.str(
            "state_name",
            "SafetyState name",
            enum_name(self.state()).as_str(),
        );
        v.str("reason", "human-readable reason of the trip", self.reason());
    }
}

impl LogMessage for ControllerStatus {
    const INDEX: usize = 4;
    const SCHEMA_NAME: &'static str = "artemis.ControllerStatus";
    fn visit<V: Visitor>(&self, v: &mut V) {
        header(&self.header, v);
        v.u64("tick", "JointState seq this tick processed", self.tick);
        v.u64(
            "tick_time_ns",
            "compute time of the last tick, ns",
            self.tick_time_ns,
        );
        v.u64(
            "tick_time_max_ns",
            "maximum compute time since start, ns",
            self.tick_time_max_ns,
        );
        v.u64(
            "overruns",
            "ticks that exceeded their period",
            self.overruns,
        );
        v.f64s(
            "base_position",
            "estimated base position in the world [x, y, z], m",
            &self.base_position,
        );
        v.f64s(
            "base_quat",
            "estimated base orientation in the world [x, y, z, w]",
            &self.base_quat,
        );
        v.f64s(
            "base_lin_vel",
            "estimated base linear velocity, body frame, m/s",
            &self.base_lin_vel,
        );
        v.f64s(
            "base_ang_vel",
            "estimated base angular velocity, body frame, rad/s",
            &self.base_ang_vel,
        );
        v.f64s(
            "com_position",
            "estimated centre of mass in the world [x, y, z], m",
            &self.com_position,
        );
        v.f64s(
            "com_target",
            "whole-body controller's CoM target in the world [x, y, z], m (zero outside WBC states)",
            &self.com_target,
        );
        v.f64s(
            "setpoint_velocity",
            "operator set-point in force after clamping [vx, vy, yaw_rate], m/s, m/s, rad/s",
            &self.setpoint_velocity,
        );
        v.f64s(
            "setpoint_rpy",
            "operator set-point in force: body [roll, pitch, yaw], rad (yaw relative to the heading held when the behaviour started)",
            &self.setpoint_rpy,
        );
        v.f64(
            "setpoint_com_height",
            "operator set-point in force: CoM height above the ground, m",
            self.setpoint_com_height,
        );
        v.f64(
            "setpoint_lift_off",
            "operator set-point in force: lift-off percentage (Eq. 3.6)",
            self.setpoint_lift_off,
        );
        v.u64(
            "wbc_solve_time_ns",
            "solve time of the last whole-body QP, ns (0 if none ran)",
            self.wbc_solve_time_ns,
        );
        v.u64(
            "wbc_solve_time_max_ns",
            "maximum whole-body QP solve time since start, ns",
            self.wbc_solve_time_max_ns,
        );
        v.u64(
            "wbc_solves",
            "whole-body QPs solved since start",
            self.wbc_solves,
        );
        v.u64(
            "wbc_fallbacks",
            "ticks on which the WBC returned its bounded fallback since start",
            self.wbc_fallbacks,
        );
        v.u64(
            "wbc_deadline_misses",
            "500 Hz steps that missed their deadline since start",
            self.wbc_deadline_misses,
        );
        v.u64(
            "plan_time_ns",
            "compute time of the last 500 Hz step (estimation, model quantities, QP), ns",
            self.plan_time_ns,
        );
        v.u64(
            "wbc_iterations",
            "interior-point iterations of the last whole-body QP",
            self.wbc_iterations as u64,
        );
        v.u64(
            "clamped",
            "SetpointField bits of the set-point fields the controller clamped",
            self.clamped as u64,
        );
        v.str(
            "clamped_names",
            "names of the clamped set-point fields, comma-separated",
            field_names(self.clamped).as_str(),
        );
        v.u8s(
            "contact",
            "estimated contact [left, right] (1 = in contact)",
            &self.contact,
        );
        v.u64("state", "FsmState byte", self.state as u64);
        v.str(
            "state_name",
            "FsmState name",
            enum_name(self.state()).as_str(),
        );
        v.u64(
            "refused_request",
            "last refused ModeRequest byte (0 = none refused)",
            self.refused_request as u64,
        );
        v.str(
            "refused_request_name",
            "last refused ModeRequest name (None = none refused)",
            enum_name(artemis_msgs::ModeRequest::try_from(self.refused_request)).as_str(),
        );
        v.u64(
            "wbc_fallback_active",
            "1 if the last WBC step used the fallback instead of a QP solution",
            self.wbc_fallback_active as u64,
        );
        v.f64s(
            "walk_velocity",
            "WALK's filtered velocity command [vx, vy, yaw_rate], heading frame",
            &self.walk_velocity,
        );
        v.f64(
            "gait_lift_off",
            "gait lift-off percentage in force (Eq. 3.6; 1 walking, 0 outside WALK/RUN)",
            self.gait_lift_off,
        );
        v.f64(
            "gait_swing_time",
            "gait swing time of the swings being started, s (0 outside WALK/RUN)",
            self.gait_swing_time,
        );
        v.f64s(
            "footstep",
            "swinging foot's planned footstep in the world [x, y, z], m",
            &self.footstep,
        );
        v.f64s(
            "swing_phase",
            "swing phase [left, right]; -1 in stance",
            &self.swing_phase,
        );
        v.u64(
            "walk_phase",
            "WALK phase: 0 not walking, 1 weight shift, 2 stepping, 3 stopping, 4 stopped",
            self.walk_phase as u64,
        );
        v.u8s(
            "desired_contact",
            "gait scheduler's desired contact [left, right] (1 = stance)",
            &self.desired_contact,
        );
        v.u64(
            "gait_running_set",
            "1 while RUN's settings are in force (RUN, and WALK after RUN until the gait stops)",
            self.gait_running_set as u64,
        );
    }
}

impl LogMessage for OperatorCommand {
    const INDEX: usize = 5;
    const SCHEMA_NAME: &'static str = "artemis.OperatorCommand";
    fn visit<V: Visitor>(&self, v: &mut V) {
        header(&self.header, v);
        v.f64("vx", "desired forward velocity, body frame, m/s", self.vx);
        v.f64("vy", "desired lateral velocity, body frame, m/s", self.vy);
        v.f64("yaw_rate", "desired yaw rate, rad/s", self.yaw_rate);
        v.f64(
            "com_height",
            "desired CoM height above the ground, m",
            self.com_height,
        );
        v.f64("roll", "desired body roll, rad", self.roll);
        v.f64("pitch", "desired body pitch, rad", self.pitch);
        v.f64(
            "yaw",
            "desired body yaw relative to the heading held when the behaviour started, rad",
            self.yaw,
        );
        v.f64(
            "lift_off_percentage",
            "lift-off percentage of the gait (Eq. 3.6); 1 = walking, below 1 = flight phases",
            self.lift_off_percentage,
        );
        v.u64(
            "fields",
            "SetpointField bits: which set-point fields this command sets (clear = keep)",
            self.fields as u64,
        );
        v.str(
            "fields_names",
            "names of the set-point fields this command sets, comma-separated",
            field_names(self.fields).as_str(),
        );
        v.u64(
            "mode_request",
            "ModeRequest byte: the operator's requested mode, as a level",
            self.mode_request as u64,
        );
        v.str(
            "mode_request_name",
            "ModeRequest name",
            enum_name(self.mode_request()).as_str(),
        );
        v.u64("rearm", "1 = re-arm request", self.rearm as u64);
    }
}

impl LogMessage for SimGroundTruth {
    const INDEX: usize = 6;
    const SCHEMA_NAME: &'static str = "artemis.SimGroundTruth";
    fn visit<V: Visitor>(&self, v: &mut V) {
        header(&self.header, v);
        v.u64(
            "sim_tick",
            "sim tick (1 ms physics steps taken)",
            self.sim_tick,
        );
        v.u64("sim_time_ns", "sim time, ns", self.sim_time_ns);
        v.f64s(
            "base_position",
            "true base position in the world [x, y, z], m",
            &self.base_position,
        );
        v.f64s(
            "base_quat",
            "true base orientation in the world [x, y, z, w]",
            &self.base_quat,
        );
        v.f64s(
            "base_lin_vel",
            "true base linear velocity, body frame, m/s",
            &self.base_lin_vel,
        );
        v.f64s(
            "base_ang_vel",
            "true base angular velocity, body frame, rad/s",
            &self.base_ang_vel,
        );
        v.f64s(
            "tau_applied",
            "torque applied during tick − 1, N·m, JOINT_NAMES order",
            &self.tau_applied,
        );
        v.u64(
            "invalid_commands",
            "commands rejected so far",
            self.invalid_commands,
        );
        v.u64(
            "fallback_damping_ticks",
            "ticks the sim damped on its own authority",
            self.fallback_damping_ticks,
        );
        v.u64(
            "controller_misses",
            "lockstep ticks advanced without the controller's command",
            self.controller_misses,
        );
        v.u64(
            "safety_misses",
            "lockstep ticks advanced without the safety status",
            self.safety_misses,
        );
        v.u64(
            "command_age_ticks",
            "age of the newest valid command when tick − 1 was applied (u64::MAX = none)",
            self.command_age_ticks,
        );
        v.u64(
            "applied_mode",
            "AppliedMode byte of tick − 1",
            self.applied_mode as u64,
        );
        v.str(
            "applied_mode_name",
            "AppliedMode name",
            enum_name(self.applied_mode()).as_str(),
        );
        v.u64(
            "held",
            "1 while the sim holds the robot in its initial state (no Command-mode command applied yet)",
            self.held as u64,
        );
        v.f64s(
            "gantry_anchor",
            "gantry anchor in the world [x, y, z], m",
            &self.gantry_anchor,
        );
        v.f64(
            "gantry_tension",
            "gantry rope tension after this step, N (0 = slack or released)",
            self.gantry_tension,
        );
        v.u64("resets", "sim resets so far", self.resets);
        v.u64(
            "non_foot_contacts",
            "contacts between the ground and links other than the feet after this step",
            self.non_foot_contacts as u64,
        );
        v.u64(
            "gantry",
            "1 while the gantry is engaged (holds the pelvis when the rope is taut)",
            self.gantry as u64,
        );
        v.u64(
            "self_contacts",
            "contacts between two robot links after this step (limbs touching each other)",
            self.self_contacts as u64,
        );
    }
}

/// Encoder visitor: writes the fields as one JSON object.
struct Encoder<'a>(&'a mut Json);

impl Visitor for Encoder<'_> {
    fn u64(&mut self, name: &str, _: &str, v: u64) {
        self.0.key(name);
        self.0.u64(v);
    }
    fn f64(&mut self, name: &str, _: &str, v: f64) {
        self.0.key(name);
        self.0.f64(v);
    }
    fn f64s(&mut self, name: &str, _: &str, v: &[f64]) {
        self.0.key(name);
        self.0.begin_array();
        for x in v {
            self.0.f64(*x);
        }
        self.0.end_array();
    }
    fn u8s(&mut self, name: &str, _: &str, v: &[u8]) {
        self.0.key(name);
        self.0.begin_array();
        for x in v {
            self.0.u64(*x as u64);
        }
        self.0.end_array();
    }
    fn str(&mut self, name: &str, _: &str, v: &str) {
        self.0.key(name);
        self.0.string(v);
    }
}

/// Clears `out` and writes `m` as a JSON object into it.
pub fn encode_json<M: LogMessage>(m: &M, out: &mut Json) {
    out.clear();
    out.begin_object();
    m.visit(&mut Encoder(out));
    out.end_object();
}

/// Schema visitor: collects each field's JSON Schema. Numbers are declared `"type": "number"`
/// although NaN/inf are logged as `null`: Foxglove's schema parser takes one type per field.
struct SchemaBuilder {
    props: serde_json::Map<String, serde_json::Value>,
    required: Vec<serde_json::Value>,
}

impl SchemaBuilder {
    fn add(&mut self, name: &str, schema: serde_json::Value) {
        self.props.insert(name.into(), schema);
        self.required.push(name.into());
    }
}

impl Visitor for SchemaBuilder {
    fn u64(&mut self, name: &str, desc: &str, _: u64) {
        self.add(
            name,
            serde_json::json!({"type": "integer", "minimum": 0, "description": desc}),
        );
    }
    fn f64(&mut self, name: &str, desc: &str, _: f64) {
        self.add(
            name,
            serde_json::json!({"type": "number", "description": desc}),
        );
    }
    fn f64s(&mut self, name: &str, desc: &str, v: &[f64]) {
        self.add(
            name,
            serde_json::json!({
                "type": "array", "description": desc, "minItems": v.len(), "maxItems": v.len(),
                "items": {"type": "number"}
            }),
        );
    }
    fn u8s(&mut self, name: &str, desc: &str, v: &[u8]) {
        self.add(
            name,
            serde_json::json!({
                "type": "array", "description": desc, "minItems": v.len(), "maxItems": v.len(),
                "items": {"type": "integer", "minimum": 0, "maximum": 255}
            }),
        );
    }
    fn str(&mut self, name: &str, desc: &str, _: &str) {
        self.add(
            name,
            serde_json::json!({"type": "string", "description": desc}),
        );
    }
}

/// The JSON Schema (as a value) of `M`'s encoding.
pub fn json_schema<M: LogMessage + Default>() -> serde_json::Value {
    let mut b = SchemaBuilder {
        props: serde_json::Map::new(),
        required: Vec::new(),
    };
    M::default().visit(&mut b);
    serde_json::json!({
        "title": M::SCHEMA_NAME,
        "description": format!(
            "{} on iceoryx2 service {} (contract layout {}); per-joint arrays in {}",
            M::TYPE_NAME, M::SERVICE, M::LAYOUT, JOINTS
        ),
        "type": "object",
        "properties": b.props,
        "required": b.required,
    })
}

impl LogMessage for SimPush {
    const INDEX: usize = 7;
    const SCHEMA_NAME: &'static str = "artemis.SimPush";
    fn visit<V: Visitor>(&self, v: &mut V) {
        header(&self.header, v);
        v.str(
            "body",
            "MJCF body pushed (at its centre of mass); empty if the name is invalid",
            self.body_name().unwrap_or(""),
        );
        v.f64s("force", "push force, world frame [x, y, z], N", &self.force);
        v.f64(
            "duration_s",
            "push duration, s of sim time",
            self.duration_s,
        );
        v.str(
            "valid",
            "\"ok\" or why the sim refuses this push (name, force or duration)",
            match self.check() {
                Ok(()) => "ok",
                Err(artemis_msgs::InvalidPush::BodyName) => "invalid body name",
                Err(artemis_msgs::InvalidPush::NonFiniteForce { .. }) => "non-finite force",
                Err(artemis_msgs::InvalidPush::ForceTooLarge { .. }) => "force too large",
                Err(artemis_msgs::InvalidPush::Duration(_)) => "invalid duration",
            },
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::Value;

    /// Every schema property is present in the encoding with the declared type, and vice versa.
    fn check<M: LogMessage + Default>(m: &M) -> Value {
        let schema = json_schema::<M>();
        assert_eq!(schema["type"], "object");
        assert_eq!(schema["title"], M::SCHEMA_NAME);
        assert!(M::SCHEMA_NAME.starts_with("artemis."));
        assert_eq!(TOPICS[M::INDEX], format!("/{}", M::SERVICE));
        let mut j = Json::default();
        encode_json(m, &mut j);
        let v: Value = serde_json::from_str(&j.buf).unwrap_or_else(|e| panic!("{e}: {}", j.buf));
        let props = schema["properties"].as_object().unwrap();
        let obj = v.as_object().unwrap();
        assert_eq!(
            props.keys().collect::<Vec<_>>(),
            obj.keys().collect::<Vec<_>>(),
            "{}",
            M::SCHEMA_NAME
        );
        for (k, p) in props {
            let val = &obj[k];
            assert!(
                p["description"].as_str().is_some_and(|d| !d.is_empty()),
                "{k}"
            );
            match p["type"].as_str() {
                Some("integer") => assert!(val.is_u64(), "{k}: {val}"),
                Some("string") => assert!(val.is_string(), "{k}: {val}"),
                Some("array") => {
                    let a = val.as_array().unwrap();
                    assert_eq!(a.len() as u64, p["minItems"].as_u64().unwrap(), "{k}");
                }
                _ => assert!(val.is_number() || val.is_null(), "{k}: {val}"),
            }
        }
        v
    }

    #[test]
    #[allow(clippy::field_reassign_with_default)]
    fn every_schema_matches_its_encoding() {
        let mut js = JointState::default();
        js.header.seq = 42;
        js.header.stamp_ns = 123_456_789;
        js.q[3] = 0.25;
        js.tau[19] = f64::NAN;
        js.error[2] = 7;
        let v = check(&js);
        assert_eq!(v["seq"], 42);
        assert_eq!(v["stamp_ns"], 123_456_789);
        assert_eq!(v["q"][3], 0.25);
        assert!(v["tau"][19].is_null());
        assert_eq!(v["error"][2], 7);
        assert_eq!(v["q"].as_array().unwrap().len(), artemis_msgs::N_JOINTS);

        let mut c = JointCommand::default();
        c.mode = 1;
        c.kp[0] = 100.0;
        let v = check(&c);
        assert_eq!(v["mode_name"], "Command");
        assert_eq!(v["kp"][0], 100.0);
        c.mode = 9;
        let mut j = Json::default();
        encode_json(&c, &mut j);
        let v: Value = serde_json::from_str(&j.buf).unwrap();
        assert_eq!(v["mode_name"], "INVALID");
        assert_eq!(v["mode"], 9);

        let mut s = SafetyStatus::default();
        s.set_reason("joint \"knee\" over limit");
        s.state = 1;
        let v = check(&s);
        assert_eq!(v["reason"], "joint \"knee\" over limit");
        assert_eq!(v["state_name"], "HaltDamping");

        check(&ImuSample::default());
        let mut cs = ControllerStatus::default();
        cs.contact = [1, 0];
        let v = check(&cs);
        assert_eq!(v["contact"], serde_json::json!([1, 0]));
        let mut op = OperatorCommand::default();
        op.vx = 0.5;
        assert_eq!(check(&op)["vx"], 0.5);
        let mut gt = SimGroundTruth::default();
        gt.command_age_ticks = u64::MAX;
        assert_eq!(check(&gt)["command_age_ticks"], u64::MAX);
        let v = check(&SimPush::new("body", [40.0, 0.0, -1.0], 0.15));
        assert_eq!(v["body"], "body");
        assert_eq!(v["force"], serde_json::json!([40.0, 0.0, -1.0]));
        assert_eq!(v["duration_s"], 0.15);
        assert_eq!(v["valid"], "ok");
        let v = check(&SimPush::new("body", [f64::NAN, 0.0, 0.0], 0.15));
        assert!(v["force"][0].is_null());
        assert_eq!(v["valid"], "non-finite force");
    }

    /// Every field of the struct (but the header, which is logged as `stamp_ns` and `seq`, and
    /// padding) is logged under its own name, so a field added to the contract cannot be
    /// forgotten here.
    fn logs_every_field<M: LogMessage + Default>() {
        let d = M::LAYOUT_DESCRIPTION;
        let body = &d[d.find('{').unwrap() + 1..d.rfind('}').unwrap()];
        let schema = json_schema::<M>();
        let mut n = 0;
        // `name:type;` declarations; array types (`[f64; N]`) hold a `;` of their own.
        let mut depth = 0;
        let decls = body.split(|c| {
            match c {
                '[' => depth += 1,
                ']' => depth -= 1,
                _ => {}
            }
            c == ';' && depth == 0
        });
        for decl in decls.filter(|x| !x.is_empty()) {
            let name = decl.split(':').next().unwrap().trim();
            if name == "header" || name.starts_with('_') {
                continue;
            }
            assert!(
                schema["properties"][name].is_object(),
                "{}: field {name} is not logged",
                M::SCHEMA_NAME
            );
            n += 1;
        }
        assert!(n > 0, "{d}");
        assert!(
            schema["properties"]["stamp_ns"].is_object() && schema["properties"]["seq"].is_object()
        );
    }

    #[test]
    fn every_contract_field_is_logged_under_its_name() {
        logs_every_field::<JointState>();
        logs_every_field::<ImuSample>();
        logs_every_field::<JointCommand>();
        logs_every_field::<SafetyStatus>();
        logs_every_field::<ControllerStatus>();
        logs_every_field::<OperatorCommand>();
        logs_every_field::<SimGroundTruth>();
        logs_every_field::<SimPush>();
    }

    #[test]
    #[allow(clippy::field_reassign_with_default)]
    fn set_point_fields_masks_and_wbc_counters_are_encoded() {
        use artemis_msgs::{ModeRequest, SetpointField};
        let mut op = OperatorCommand::default();
        op.set(SetpointField::ComHeight, 0.85);
        op.set(SetpointField::Pitch, 0.1);
        op.set(SetpointField::LiftOff, 0.6);
        op.set_mode_request(ModeRequest::Balance);
        let v = check(&op);
        assert_eq!(v["com_height"], 0.85);
        assert_eq!(v["pitch"], 0.1);
        assert_eq!(v["lift_off_percentage"], 0.6);
        assert_eq!(v["fields"], 8 + 32 + 128);
        assert_eq!(v["fields_names"], "com_height,pitch,lift_off_percentage");
        assert_eq!(v["mode_request_name"], "Balance");
        op.fields = u32::MAX;
        let all = check(&op);
        let names = all["fields_names"].as_str().unwrap();
        assert!(
            names.starts_with("vx,vy,yaw_rate,com_height,roll,pitch,yaw,lift_off_percentage,")
                && names.ends_with("unknown 0xffffff00"),
            "{names}"
        );

        let mut cs = ControllerStatus::default();
        cs.setpoint_rpy = [0.0, 0.1, -0.2];
        cs.setpoint_velocity = [0.3, 0.0, 0.1];
        cs.setpoint_com_height = 0.8;
        cs.setpoint_lift_off = 1.0;
        cs.com_position = [0.01, 0.0, 0.82];
        cs.com_target = [0.0, 0.0, 0.8];
        cs.wbc_solve_time_ns = 450_000;
        cs.wbc_solve_time_max_ns = 1_200_000;
        cs.wbc_solves = 1234;
        cs.wbc_fallbacks = 2;
        cs.wbc_deadline_misses = 1;
        cs.wbc_iterations = 11;
        cs.clamped = SetpointField::Vx.bit() | SetpointField::Pitch.bit();
        cs.refused_request = ModeRequest::Run.as_u8();
        cs.wbc_fallback_active = 1;
        let v = check(&cs);
        assert_eq!(v["setpoint_rpy"], serde_json::json!([0.0, 0.1, -0.2]));
        assert_eq!(v["setpoint_velocity"][0], 0.3);
        assert_eq!(v["setpoint_com_height"], 0.8);
        assert_eq!(v["com_position"][2], 0.82);
        assert_eq!(v["com_target"][2], 0.8);
        assert_eq!(v["wbc_solve_time_ns"], 450_000);
        assert_eq!(v["wbc_solve_time_max_ns"], 1_200_000);
        assert_eq!(v["wbc_solves"], 1234);
        assert_eq!(v["wbc_fallbacks"], 2);
        assert_eq!(v["wbc_deadline_misses"], 1);
        assert_eq!(v["wbc_iterations"], 11);
        assert_eq!(v["clamped"], 1 + 32);
        assert_eq!(v["clamped_names"], "vx,pitch");
        assert_eq!(v["refused_request_name"], "Run");
        assert_eq!(v["wbc_fallback_active"], 1);
        cs.refused_request = 0;
        cs.clamped = 0;
        let v = check(&cs);
        assert_eq!(v["refused_request_name"], "None");
        assert_eq!(v["clamped_names"], "");
    }

    #[test]
    fn floats_round_trip_bit_for_bit() {
        let mut c = JointCommand::default();
        let mut x = 0.123_456_789_f64;
        for i in 0..artemis_msgs::N_JOINTS {
            x = (x * 7.77 + 0.1).fract() * 10f64.powi(i as i32 - 10);
            c.tau_ff[i] = if i % 2 == 0 { x } else { -x };
            c.kp[i] = 1.0 / (i as f64 + 3.0);
        }
        let mut j = Json::default();
        encode_json(&c, &mut j);
        let v: Value = serde_json::from_str(&j.buf).unwrap();
        for i in 0..artemis_msgs::N_JOINTS {
            assert_eq!(
                v["tau_ff"][i].as_f64().unwrap().to_bits(),
                c.tau_ff[i].to_bits()
            );
            assert_eq!(v["kp"][i].as_f64().unwrap().to_bits(), c.kp[i].to_bits());
        }
    }

    #[test]
    fn topics_are_distinct_contract_services() {
        for (i, a) in TOPICS.iter().enumerate() {
            assert!(a.starts_with("/artemis/"));
            for b in &TOPICS[i + 1..] {
                assert_ne!(a, b);
            }
        }
    }
}
