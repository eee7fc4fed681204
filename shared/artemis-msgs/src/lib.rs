//! The shared-memory contract of the ARTEMIS process set (Figure 3.1).
//!
//! Every type exchanged between processes lives here, so that all binaries agree on the
//! iceoryx2 type name, size and field layout. Each message:
//! - is `#[repr(C)]`, `Copy`, fixed size, heap-free and has no implicit padding (explicit
//!   `_pad` fields keep every byte in shared memory initialised);
//! - starts with a [`Header`]: monotonic timestamp (ns), sequence number and a [`LayoutTag`];
//! - has an explicit iceoryx2 `type_name` (`artemis::…`) and a service name constant.
//!
//! Per-joint arrays are indexed in [`artemis_joints::JOINT_NAMES`] order. Per-foot arrays are
//! indexed `[left, right]` ([`artemis_joints::FOOT_NAMES`]).
//!
//! Enum-like fields are stored as raw `u8` and decoded through validating accessors
//! (`mode()`, `state()`, …) that return [`InvalidEnum`] instead of panicking, because a peer
//! (or a bit flip) may write any byte.
#![deny(missing_docs)]

use core::fmt;

pub use artemis_joints::{JOINT_NAMES, N_JOINTS};
use iceoryx2::prelude::ZeroCopySend;

mod layout;
pub use layout::{LayoutTag, fnv1a_32};

/// Version of the contract as a whole. Bump it on any semantic change that keeps the byte
/// layout (units, frames, meaning of a field); layout changes are caught by the hash anyway.
pub const CONTRACT_VERSION: u16 = 1;

/// Service names. Each pub/sub service has an event service of the same name that the
/// publisher notifies after every send (see `artemis-bus`).
pub mod services {
    /// [`crate::JointState`], 1 kHz, published by the hardware or sim process.
    pub const JOINT_STATE: &str = "artemis/joint_state";
    /// [`crate::ImuSample`], 500 Hz, published by the IMU or sim process.
    pub const IMU: &str = "artemis/imu";
    /// [`crate::JointCommand`], once per control tick, published by the controller.
    pub const JOINT_COMMAND: &str = "artemis/joint_command";
    /// [`crate::SafetyStatus`], 1 kHz, published by the safety process.
    pub const SAFETY_STATUS: &str = "artemis/safety_status";
    /// [`crate::ControllerStatus`], once per control tick, published by the controller.
    pub const CONTROLLER_STATUS: &str = "artemis/controller_status";
    /// [`crate::OperatorCommand`], 10 Hz, published by the operator tool / supervisor.
    pub const OPERATOR_COMMAND: &str = "artemis/operator_command";
    /// [`crate::SimGroundTruth`], 1 kHz, published by the sim process only.
    pub const SIM_GROUND_TRUTH: &str = "artemis/sim_ground_truth";
    /// [`crate::SimPush`], on demand, published by tests, tools or the operator; sim only.
    pub const SIM_PUSH: &str = "artemis/sim_push";
    /// [`crate::SimCommand`], on demand, published by the supervisor (`artemis gantry`,
    /// `artemis reset`) or tests; sim only.
    pub const SIM_COMMAND: &str = "artemis/sim_command";
}

/// A raw byte that does not decode to any variant of the named enum.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("invalid {enum_name} value {value} (0x{value:02x})")]
pub struct InvalidEnum {
    /// Name of the enum that failed to decode.
    pub enum_name: &'static str,
    /// The offending raw value.
    pub value: u8,
}

/// Declares a fieldless `repr(u8)` enum with a validating `TryFrom<u8>` and `as_u8`.
macro_rules! wire_enum {
    ($(#[$m:meta])* pub enum $name:ident { $($(#[$vm:meta])* $variant:ident = $val:literal,)+ }) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[repr(u8)]
        pub enum $name { $($(#[$vm])* $variant = $val,)+ }

        impl $name {
            /// All variants, in declaration order.
            pub const ALL: &'static [$name] = &[$($name::$variant,)+];
            /// The raw byte written into messages.
            pub const fn as_u8(self) -> u8 { self as u8 }
            /// Variant name, for logs and status output.
            pub const fn name(self) -> &'static str {
                match self { $($name::$variant => stringify!($variant),)+ }
            }
        }

        impl TryFrom<u8> for $name {
            type Error = InvalidEnum;
            fn try_from(value: u8) -> Result<Self, InvalidEnum> {
                match value {
                    $($val => Ok($name::$variant),)+
                    _ => Err(InvalidEnum { enum_name: stringify!($name), value }),
                }
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result { f.write_str(self.name()) }
        }
    };
}

wire_enum! {
    /// Actuator command mode, mirroring the BEAR modes the hardware process maps to.
    pub enum CommandMode {
        /// Zero torque (actuators limp).
        Off = 0,
        /// τ = τ_ff + kp·(q_des − q) + kd·(q̇_des − q̇), clamped to the torque limits.
        Command = 1,
        /// Pure high-gain damper, τ = −k_damp·q̇ (HALT_DAMPING). Gains in the command are ignored.
        Damping = 2,
    }
}

wire_enum! {
    /// State of the safety interface (Section 3.1.4).
    pub enum SafetyState {
        /// All checks pass; the controller's commands are applied.
        Ok = 0,
        /// A check tripped; latched until an explicit operator re-arm.
        HaltDamping = 1,
    }
}

wire_enum! {
    /// Controller finite-state-machine state (Section 3.1.3, docs/ARCHITECTURE.md "FSM").
    pub enum FsmState {
        /// No torque, waiting for an operator request.
        Passive = 0,
        /// Ramping to or holding the standing posture.
        Stand = 1,
        /// Damping all joints after a fault.
        HaltDamping = 2,
        /// Balancing on the whole-body controller (Section 3.2.6).
        Balance = 3,
        /// Walking (Section 4.3.1).
        Walk = 4,
        /// Running (Section 4.3.2): WALK's stepping machine with flight phases.
        Run = 5,
    }
}

wire_enum! {
    /// Mode the operator asks the controller for.
    pub enum ModeRequest {
        /// No change requested; only the velocity set-points apply.
        None = 0,
        /// Go to PASSIVE.
        Passive = 1,
        /// Go to STAND.
        Stand = 2,
        /// Go to BALANCE.
        Balance = 3,
        /// Go to WALK (through BALANCE).
        Walk = 4,
        /// Go to RUN (through BALANCE and WALK).
        Run = 5,
    }
}

wire_enum! {
    /// What the sim (or hardware) process actually applied on a tick.
    pub enum AppliedMode {
        /// Zero torque.
        Off = 0,
        /// The controller's command.
        Command = 1,
        /// Damping, because the command asked for it.
        Damping = 2,
        /// Damping, because safety said HALT_DAMPING.
        SafetyDamping = 3,
        /// Damping on the sim/hardware process's own authority (stale heartbeat or commands):
        /// the last line of defence.
        FallbackDamping = 4,
    }
}

wire_enum! {
    /// What a [`SimCommand`] asks the sim to do.
    pub enum SimAction {
        /// Nothing (an all-zero message).
        None = 0,
        /// Engage the gantry: the rope holds the pelvis (`config/sim.toml` `[gantry]`).
        GantryOn = 1,
        /// Release the gantry.
        GantryOff = 2,
        /// Move the gantry's anchor to `height` (m above the floor); engaged or not.
        GantryHeight = 3,
        /// Put the robot back at the start keyframe with zero velocity and hold it there until
        /// a command is applied after a re-arm (as at start-up).
        Reset = 4,
    }
}

/// Offending joint index meaning "no particular joint".
pub const NO_JOINT: u16 = u16::MAX;

/// Common header at the start of every message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("artemis::Header")]
pub struct Header {
    /// Publisher's `CLOCK_MONOTONIC` time when the message was filled in, ns. For wall-clock
    /// latency and freshness; use the `robot_time_ns` fields for control.
    pub stamp_ns: u64,
    /// Sequence number, incremented by one per message on this service by its publisher.
    pub seq: u64,
    /// The publisher's [`LayoutTag`] of this message type (raw). Receivers drop samples whose
    /// tag differs from their own.
    pub layout: u64,
}

/// Field description of [`Header`], mixed into every message's layout hash.
const HEADER_LAYOUT: &str = "Header{stamp_ns:u64;seq:u64;layout:u64;}";

/// A message type of the contract.
pub trait Message: Copy + fmt::Debug + ZeroCopySend + Send + 'static {
    /// iceoryx2 service name this type is published on.
    const SERVICE: &'static str;
    /// iceoryx2 type name (also given to `#[type_name]`).
    const TYPE_NAME: &'static str;
    /// Field-by-field description the layout hash is computed from.
    const LAYOUT_DESCRIPTION: &'static str;
    /// This build's layout tag: contract version, size and hash of the field description.
    const LAYOUT: LayoutTag;
    /// An all-zero message (valid: every enum's zero is a variant).
    fn zeroed() -> Self;
    /// The common header.
    fn header(&self) -> &Header;
    /// The common header, mutable.
    fn header_mut(&mut self) -> &mut Header;
}

/// Declares a message struct and its [`Message`] impl. The layout description is the
/// stringified field list, so any change of a field name, type or order changes the hash.
macro_rules! message {
    (
        $(#[$m:meta])*
        pub struct $name:ident ($tn:literal, $service:expr) {
            $($(#[$fm:meta])* pub $field:ident : $ty:ty,)+
        }
    ) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
        #[repr(C)]
        #[type_name($tn)]
        pub struct $name { $($(#[$fm])* pub $field: $ty,)+ }

        impl Message for $name {
            const SERVICE: &'static str = $service;
            const TYPE_NAME: &'static str = $tn;
            const LAYOUT_DESCRIPTION: &'static str = concat!(
                $tn, "{", $(stringify!($field), ":", stringify!($ty), ";",)+ "}"
            );
            const LAYOUT: LayoutTag = LayoutTag::new(
                CONTRACT_VERSION,
                core::mem::size_of::<Self>(),
                fnv1a_32(Self::LAYOUT_DESCRIPTION) ^ fnv1a_32(HEADER_LAYOUT),
            );
            fn zeroed() -> Self {
                Self { $($field: Zero::zero(),)+ }
            }
            fn header(&self) -> &Header { &self.header }
            fn header_mut(&mut self) -> &mut Header { &mut self.header }
        }

        impl Default for $name {
            fn default() -> Self {
                let mut m = <Self as Message>::zeroed();
                m.header.layout = <Self as Message>::LAYOUT.raw();
                m
            }
        }
    };
}

/// Zero value for the field types used in messages.
trait Zero {
    fn zero() -> Self;
}
impl Zero for Header {
    fn zero() -> Self {
        Header::default()
    }
}
macro_rules! zero_num { ($($t:ty),*) => { $(impl Zero for $t { fn zero() -> Self { 0 as $t } })* }; }
zero_num!(u8, u16, u32, u64, i8, i16, i32, i64, f32, f64);
impl<T: Zero + Copy, const N: usize> Zero for [T; N] {
    fn zero() -> Self {
        [T::zero(); N]
    }
}

message! {
    /// Joint state, 1 kHz, from the hardware (BEAR) or sim process.
    pub struct JointState ("artemis::JointState", services::JOINT_STATE) {
        /// Common header; `seq` is the tick number the lockstep handshake refers to.
        pub header: Header,
        /// Robot clock at the measurement, ns: sim time in simulation, `CLOCK_MONOTONIC` on
        /// hardware. Integrate control with this, so lockstep runs are deterministic.
        pub robot_time_ns: u64,
        /// Joint positions, rad, `JOINT_NAMES` order.
        pub q: [f64; N_JOINTS],
        /// Joint velocities, rad/s.
        pub dq: [f64; N_JOINTS],
        /// Measured joint torques, N·m (sim: the torque actually applied).
        pub tau: [f64; N_JOINTS],
        /// Raw toe force sensor readings `[left, right]`, N (sim: MuJoCo touch sensor).
        pub toe_force: [f64; 2],
        /// Raw heel force sensor readings `[left, right]`, N.
        pub heel_force: [f64; 2],
        /// Actuator error byte per joint as reported by the BEAR (0 = no error).
        pub error: [u8; N_JOINTS],
        /// State discontinuities so far: the sim counts its resets (`artemis reset`); the
        /// hardware never jumps and sends 0. A change tells safety to restart its filters.
        pub resets: u32,
    }
}

message! {
    /// IMU sample, 500 Hz, from the IMU (3DM-CV7) or sim process.
    pub struct ImuSample ("artemis::ImuSample", services::IMU) {
        /// Common header.
        pub header: Header,
        /// Robot clock at the measurement, ns (see [`JointState::robot_time_ns`]).
        pub robot_time_ns: u64,
        /// Filter-compensated specific force in the IMU frame, m/s² (reads +g upwards at rest).
        pub accel: [f64; 3],
        /// Filter-compensated angular rate in the IMU frame, rad/s.
        pub gyro: [f64; 3],
        /// Orientation of the IMU frame in the world frame (z up), unit quaternion `[x, y, z, w]`.
        pub quat: [f64; 4],
    }
}

message! {
    /// Joint command, one per control tick, from the controller. Mirrors what a BEAR takes.
    pub struct JointCommand ("artemis::JointCommand", services::JOINT_COMMAND) {
        /// Common header.
        pub header: Header,
        /// `header.seq` of the [`JointState`] this command was computed from, so staleness is
        /// measurable in ticks.
        pub source_seq: u64,
        /// Desired joint positions, rad.
        pub q_des: [f64; N_JOINTS],
        /// Desired joint velocities, rad/s.
        pub dq_des: [f64; N_JOINTS],
        /// Feed-forward torques, N·m.
        pub tau_ff: [f64; N_JOINTS],
        /// Position gains, N·m/rad.
        pub kp: [f64; N_JOINTS],
        /// Velocity gains, N·m·s/rad.
        pub kd: [f64; N_JOINTS],
        /// [`CommandMode`] as a raw byte; read it through [`JointCommand::mode`].
        pub mode: u8,
        /// Explicit padding; always zero.
        pub _pad: [u8; 7],
    }
}

message! {
    /// Safety interface status, 1 kHz (Section 3.1.4).
    pub struct SafetyStatus ("artemis::SafetyStatus", services::SAFETY_STATUS) {
        /// Common header.
        pub header: Header,
        /// `header.seq` of the latest [`JointState`] the checks ran on (the tick it speaks for).
        pub tick: u64,
        /// Heartbeat counter, incremented on every safety cycle.
        pub heartbeat: u64,
        /// Tick (JointState seq) at which the current trip latched; 0 if none.
        pub trip_tick: u64,
        /// `source_seq` of the last command that passed every check before the trip (0 if none):
        /// `trip_tick - last_valid_command_seq` is the halt latency in ticks.
        pub last_valid_command_seq: u64,
        /// Offending value of the tripped check (unit depends on the check).
        pub value: f64,
        /// Threshold the value violated.
        pub threshold: f64,
        /// Id of the tripped check (defined by the safety crate; 0 = none).
        pub check: u16,
        /// Offending joint index, or [`NO_JOINT`].
        pub joint: u16,
        /// [`SafetyState`] as a raw byte; read it through [`SafetyStatus::state`].
        pub state: u8,
        /// Explicit padding; always zero.
        pub _pad: [u8; 3],
        /// Human-readable reason of the trip, NUL-padded ASCII/UTF-8.
        pub reason: [u8; 64],
    }
}

message! {
    /// Controller status, once per control tick.
    pub struct ControllerStatus ("artemis::ControllerStatus", services::CONTROLLER_STATUS) {
        /// Common header.
        pub header: Header,
        /// `header.seq` of the [`JointState`] this tick processed.
        pub tick: u64,
        /// Compute time of the last tick, ns.
        pub tick_time_ns: u64,
        /// Maximum compute time since start, ns.
        pub tick_time_max_ns: u64,
        /// Number of ticks that exceeded their period.
        pub overruns: u64,
        /// Estimated base position in the world, m.
        pub base_position: [f64; 3],
        /// Estimated base orientation in the world, `[x, y, z, w]`.
        pub base_quat: [f64; 4],
        /// Estimated base linear velocity in the body frame, m/s.
        pub base_lin_vel: [f64; 3],
        /// Estimated base angular velocity in the body frame, rad/s.
        pub base_ang_vel: [f64; 3],
        /// Estimated centre of mass in the world (from the estimated base pose), m, while the
        /// whole-body controller runs (zero in other states).
        pub com_position: [f64; 3],
        /// The whole-body controller's CoM target in the world, m (zero outside WBC states).
        pub com_target: [f64; 3],
        /// Operator set-point in force after clamping: `[vx, vy, yaw_rate]` (m/s, m/s, rad/s).
        pub setpoint_velocity: [f64; 3],
        /// Operator set-point in force: body `[roll, pitch, yaw]` (rad; yaw relative to the
        /// heading held when the behaviour started).
        pub setpoint_rpy: [f64; 3],
        /// Operator set-point in force: CoM height above the ground, m; 0 until the operator
        /// sets one (BALANCE then holds the height it started with).
        pub setpoint_com_height: f64,
        /// Operator set-point in force: lift-off percentage (Eq. 3.6).
        pub setpoint_lift_off: f64,
        /// Solve time of the last whole-body QP, ns (0 if none ran).
        pub wbc_solve_time_ns: u64,
        /// Maximum whole-body QP solve time since start, ns.
        pub wbc_solve_time_max_ns: u64,
        /// Whole-body QPs solved since start.
        pub wbc_solves: u64,
        /// Ticks on which the WBC returned its bounded fallback (failed, infeasible or
        /// over its time limit) since start.
        pub wbc_fallbacks: u64,
        /// 500 Hz steps that missed their deadline since start.
        pub wbc_deadline_misses: u64,
        /// Compute time of the last 500 Hz step (estimation, model quantities, QP), ns.
        pub plan_time_ns: u64,
        /// WALK's filtered velocity command `[vx, vy, yaw_rate]`, heading frame (Pseudocode 4
        /// step 2; zero outside WALK).
        pub walk_velocity: [f64; 3],
        /// The gait's lift-off percentage in force (Eq. 3.6): 1 walking, below 1 the gait
        /// has flights of `gait_swing_time·(1 − gait_lift_off)` (zero outside WALK and RUN).
        pub gait_lift_off: f64,
        /// The gait's swing time for the swings it starts, s (zero outside WALK and RUN).
        pub gait_swing_time: f64,
        /// The swinging foot's planned footstep in the world, m (zero when no foot swings).
        pub footstep: [f64; 3],
        /// Swing phase `[left, right]` (Section 3.2.2); −1 for a foot in stance or outside WALK.
        pub swing_phase: [f64; 2],
        /// Interior-point iterations of the last whole-body QP.
        pub wbc_iterations: u32,
        /// [`SetpointField`] bits of the set-point fields the controller clamped (latest
        /// operator command).
        pub clamped: u32,
        /// Estimated contact state `[left, right]` (1 = in contact).
        pub contact: [u8; 2],
        /// [`FsmState`] as a raw byte; read it through [`ControllerStatus::state`].
        pub state: u8,
        /// The last refused [`ModeRequest`] as a raw byte (0 = none refused).
        pub refused_request: u8,
        /// 1 if the last WBC step used the fallback instead of a QP solution.
        pub wbc_fallback_active: u8,
        /// WALK phase: 0 not walking, 1 weight shift, 2 stepping, 3 stopping, 4 stopped.
        pub walk_phase: u8,
        /// Desired contact `[left, right]` from the gait scheduler (1 = stance).
        pub desired_contact: [u8; 2],
        /// 1 while RUN's settings are in force (in RUN, and in WALK after RUN until the gait
        /// stops; Section 4.3.2): safety then uses its running thresholds.
        pub gait_running_set: u8,
        /// Explicit padding; always zero.
        pub _pad: [u8; 7],
    }
}

message! {
    /// Operator command, 10 Hz (Section 4.3, step 2). Fields whose [`SetpointField`] bit is
    /// clear in `fields` are not set by this command and keep their value in the controller.
    pub struct OperatorCommand ("artemis::OperatorCommand", services::OPERATOR_COMMAND) {
        /// Common header.
        pub header: Header,
        /// Desired forward velocity, body frame, m/s.
        pub vx: f64,
        /// Desired lateral velocity, body frame, m/s.
        pub vy: f64,
        /// Desired yaw rate, rad/s.
        pub yaw_rate: f64,
        /// Desired CoM height above the ground, m.
        pub com_height: f64,
        /// Desired body roll, rad.
        pub roll: f64,
        /// Desired body pitch, rad.
        pub pitch: f64,
        /// Desired body yaw relative to the heading held when the behaviour started, rad.
        pub yaw: f64,
        /// Lift-off percentage of the gait (Eq. 3.6); 1 = walking, below 1 = flight phases.
        pub lift_off_percentage: f64,
        /// [`SetpointField`] bits: which set-point fields this command sets.
        pub fields: u32,
        /// [`ModeRequest`] as a raw byte; read it through [`OperatorCommand::mode_request`].
        pub mode_request: u8,
        /// 1 = re-arm request (clears a latched HALT_DAMPING). Act on each sample (new `seq`)
        /// that carries it, not on the level.
        pub rearm: u8,
        /// Explicit padding; always zero.
        pub _pad: [u8; 2],
    }
}

/// Bits of [`OperatorCommand::fields`] and [`ControllerStatus::clamped`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum SetpointField {
    /// `vx`.
    Vx = 1,
    /// `vy`.
    Vy = 2,
    /// `yaw_rate`.
    YawRate = 4,
    /// `com_height`.
    ComHeight = 8,
    /// `roll`.
    Roll = 16,
    /// `pitch`.
    Pitch = 32,
    /// `yaw`.
    Yaw = 64,
    /// `lift_off_percentage`.
    LiftOff = 128,
}

impl SetpointField {
    /// Every field, in message order.
    pub const ALL: [SetpointField; 8] = [
        SetpointField::Vx,
        SetpointField::Vy,
        SetpointField::YawRate,
        SetpointField::ComHeight,
        SetpointField::Roll,
        SetpointField::Pitch,
        SetpointField::Yaw,
        SetpointField::LiftOff,
    ];
    /// The bit.
    pub const fn bit(self) -> u32 {
        self as u32
    }
    /// The field's name in the message (and on the `artemis command` line).
    pub const fn name(self) -> &'static str {
        match self {
            SetpointField::Vx => "vx",
            SetpointField::Vy => "vy",
            SetpointField::YawRate => "yaw_rate",
            SetpointField::ComHeight => "com_height",
            SetpointField::Roll => "roll",
            SetpointField::Pitch => "pitch",
            SetpointField::Yaw => "yaw",
            SetpointField::LiftOff => "lift_off_percentage",
        }
    }
    /// Names of the fields whose bits are set in `mask`.
    pub fn names(mask: u32) -> impl Iterator<Item = &'static str> {
        Self::ALL
            .into_iter()
            .filter(move |f| mask & f.bit() != 0)
            .map(|f| f.name())
    }
}

message! {
    /// Simulation ground truth and sim counters, 1 kHz. Simulation only, for evaluation.
    pub struct SimGroundTruth ("artemis::SimGroundTruth", services::SIM_GROUND_TRUTH) {
        /// Common header; `seq` equals the `JointState` seq of the same tick.
        pub header: Header,
        /// Sim tick (number of 1 ms physics steps taken).
        pub sim_tick: u64,
        /// Sim time, ns.
        pub sim_time_ns: u64,
        /// True base position in the world, m.
        pub base_position: [f64; 3],
        /// True base orientation in the world, `[x, y, z, w]`.
        pub base_quat: [f64; 4],
        /// True base linear velocity in the body frame, m/s (DEVELOPERS.md convention).
        pub base_lin_vel: [f64; 3],
        /// True base angular velocity in the body frame, rad/s.
        pub base_ang_vel: [f64; 3],
        /// Torque applied to each joint during the step that led to this state (tick − 1), N·m.
        pub tau_applied: [f64; N_JOINTS],
        /// Commands rejected so far (NaN/Inf or invalid mode byte).
        pub invalid_commands: u64,
        /// Ticks on which the sim damped on its own authority (stale heartbeat or commands).
        pub fallback_damping_ticks: u64,
        /// Lockstep: ticks advanced without the controller's command for that tick.
        pub controller_misses: u64,
        /// Lockstep: ticks advanced without the safety status for that tick.
        pub safety_misses: u64,
        /// Age in ticks of the newest valid command when tick − 1 was applied (tick − 1 − its
        /// `source_seq`); `u64::MAX` if none had arrived.
        pub command_age_ticks: u64,
        /// Gantry anchor in the world `[x, y, z]`, m (where the rope hangs from).
        pub gantry_anchor: [f64; 3],
        /// Gantry rope tension after this step, N (0 when slack or released).
        pub gantry_tension: f64,
        /// Sim resets so far (`artemis reset`; equals `JointState::resets`).
        pub resets: u64,
        /// [`AppliedMode`] of tick − 1 as a raw byte; read it through
        /// [`SimGroundTruth::applied_mode`].
        pub applied_mode: u8,
        /// 1 while the sim holds the robot in its initial state (a gantry) because no
        /// `Command`-mode command has been applied yet.
        pub held: u8,
        /// Contacts between the ground (floor or terrain) and links other than the feet after
        /// this step (saturates at 255): a fall, or a knee or hand on the ground.
        pub non_foot_contacts: u8,
        /// 1 while the gantry is engaged (the rope holds the pelvis when taut).
        pub gantry: u8,
        /// Contacts between two robot links after this step (saturates at 255): limbs touching
        /// each other (physical self-collision).
        pub self_contacts: u8,
        /// Explicit padding; always zero.
        pub _pad: [u8; 3],
    }
}

message! {
    /// A push for the simulation: apply `force` at the centre of mass of body `body` for
    /// `duration_s` of sim time (pushes for estimation and balance tests and the operator).
    /// Simulation only; the sim validates it ([`SimPush::body_name`], [`SimPush::check`]).
    pub struct SimPush ("artemis::SimPush", services::SIM_PUSH) {
        /// Common header.
        pub header: Header,
        /// Force in the world frame (z up), N, applied at the body's centre of mass.
        pub force: [f64; 3],
        /// How long the force is applied, s of sim time (rounded to whole physics steps, at
        /// least one).
        pub duration_s: f64,
        /// MJCF body name, NUL-padded UTF-8; read it through [`SimPush::body_name`].
        pub body: [u8; 32],
    }
}

message! {
    /// An operator command for the simulation: the gantry and the reset. Simulation only; the
    /// supervisor publishes it for `artemis gantry` and `artemis reset` (the hardware profile
    /// refuses both).
    pub struct SimCommand ("artemis::SimCommand", services::SIM_COMMAND) {
        /// Common header.
        pub header: Header,
        /// Anchor height for [`SimAction::GantryHeight`], m above the floor.
        pub height: f64,
        /// [`SimAction`] as a raw byte; read it through [`SimCommand::action`].
        pub action: u8,
        /// Explicit padding; always zero.
        pub _pad: [u8; 7],
    }
}

impl SimCommand {
    /// A command for `action` (height 0).
    pub fn new(action: SimAction) -> SimCommand {
        SimCommand {
            action: action.as_u8(),
            ..SimCommand::default()
        }
    }
    /// The action, validated.
    pub fn action(&self) -> Result<SimAction, InvalidEnum> {
        SimAction::try_from(self.action)
    }
}

/// Largest push force magnitude the sim accepts, N (about 2.5 × ARTEMIS's weight).
pub const SIM_PUSH_MAX_FORCE_N: f64 = 2000.0;
/// Longest push the sim accepts, s.
pub const SIM_PUSH_MAX_DURATION_S: f64 = 10.0;

/// Why a [`SimPush`] is refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum InvalidPush {
    /// The body name is empty, not NUL-padded UTF-8, or fills all 32 bytes without a NUL.
    #[error("push body name is empty or not NUL-padded UTF-8")]
    BodyName,
    /// A force component is NaN or infinite.
    #[error("push force component {axis} is not finite ({value})")]
    NonFiniteForce {
        /// 0 = x, 1 = y, 2 = z.
        axis: usize,
        /// The value.
        value: f64,
    },
    /// The force magnitude exceeds [`SIM_PUSH_MAX_FORCE_N`].
    #[error("push force {norm:.1} N exceeds the limit {SIM_PUSH_MAX_FORCE_N} N")]
    ForceTooLarge {
        /// |force|, N.
        norm: f64,
    },
    /// The duration is not finite, not positive, or exceeds [`SIM_PUSH_MAX_DURATION_S`].
    #[error("push duration {0} s is not in (0, {SIM_PUSH_MAX_DURATION_S}] s")]
    Duration(f64),
}

impl SimPush {
    /// A push of `force` (world, N) at `body` for `duration_s`. The name is truncated to 31
    /// bytes so the buffer always ends in a NUL.
    pub fn new(body: &str, force: [f64; 3], duration_s: f64) -> SimPush {
        let mut p = SimPush {
            force,
            duration_s,
            ..SimPush::default()
        };
        write_fixed_str(&mut p.body[..31], body);
        p
    }
    /// The body name, validated: non-empty UTF-8 followed only by NULs, at most 31 bytes.
    pub fn body_name(&self) -> Result<&str, InvalidPush> {
        let end = self
            .body
            .iter()
            .position(|&b| b == 0)
            .ok_or(InvalidPush::BodyName)?;
        if end == 0 || self.body[end..].iter().any(|&b| b != 0) {
            return Err(InvalidPush::BodyName);
        }
        core::str::from_utf8(&self.body[..end]).map_err(|_| InvalidPush::BodyName)
    }
    /// Checks name, force and duration against the limits above.
    pub fn check(&self) -> Result<(), InvalidPush> {
        self.body_name()?;
        if let Some(axis) = self.force.iter().position(|f| !f.is_finite()) {
            return Err(InvalidPush::NonFiniteForce {
                axis,
                value: self.force[axis],
            });
        }
        let norm = self.force.iter().map(|f| f * f).sum::<f64>().sqrt();
        if norm > SIM_PUSH_MAX_FORCE_N {
            return Err(InvalidPush::ForceTooLarge { norm });
        }
        let d = self.duration_s;
        if !(d.is_finite() && d > 0.0 && d <= SIM_PUSH_MAX_DURATION_S) {
            return Err(InvalidPush::Duration(d));
        }
        Ok(())
    }
}

impl JointCommand {
    /// The command mode, validated.
    pub fn mode(&self) -> Result<CommandMode, InvalidEnum> {
        CommandMode::try_from(self.mode)
    }
    /// Sets the command mode.
    pub fn set_mode(&mut self, mode: CommandMode) {
        self.mode = mode.as_u8();
    }
    /// First non-finite value among the per-joint fields, as `(field, joint index)`.
    pub fn first_non_finite(&self) -> Option<(&'static str, usize)> {
        let fields: [(&'static str, &[f64; N_JOINTS]); 5] = [
            ("q_des", &self.q_des),
            ("dq_des", &self.dq_des),
            ("tau_ff", &self.tau_ff),
            ("kp", &self.kp),
            ("kd", &self.kd),
        ];
        fields
            .into_iter()
            .find_map(|(name, a)| a.iter().position(|v| !v.is_finite()).map(|i| (name, i)))
    }
}

impl SafetyStatus {
    /// The safety state, validated.
    pub fn state(&self) -> Result<SafetyState, InvalidEnum> {
        SafetyState::try_from(self.state)
    }
    /// Sets the safety state.
    pub fn set_state(&mut self, state: SafetyState) {
        self.state = state.as_u8();
    }
    /// Stores `reason`, truncated at a character boundary to fit, NUL-padded.
    pub fn set_reason(&mut self, reason: &str) {
        write_fixed_str(&mut self.reason, reason);
    }
    /// The reason text (up to the first NUL; invalid UTF-8 is cut at the first bad byte).
    pub fn reason(&self) -> &str {
        read_fixed_str(&self.reason)
    }
}

impl ControllerStatus {
    /// The FSM state, validated.
    pub fn state(&self) -> Result<FsmState, InvalidEnum> {
        FsmState::try_from(self.state)
    }
    /// Sets the FSM state.
    pub fn set_state(&mut self, state: FsmState) {
        self.state = state.as_u8();
    }
}

impl OperatorCommand {
    /// The mode request, validated.
    pub fn mode_request(&self) -> Result<ModeRequest, InvalidEnum> {
        ModeRequest::try_from(self.mode_request)
    }
    /// Sets the mode request.
    pub fn set_mode_request(&mut self, mode: ModeRequest) {
        self.mode_request = mode.as_u8();
    }
    /// True if this command sets `field`.
    pub fn sets(&self, field: SetpointField) -> bool {
        self.fields & field.bit() != 0
    }
    /// The value of `field` in this command.
    pub fn value(&self, field: SetpointField) -> f64 {
        match field {
            SetpointField::Vx => self.vx,
            SetpointField::Vy => self.vy,
            SetpointField::YawRate => self.yaw_rate,
            SetpointField::ComHeight => self.com_height,
            SetpointField::Roll => self.roll,
            SetpointField::Pitch => self.pitch,
            SetpointField::Yaw => self.yaw,
            SetpointField::LiftOff => self.lift_off_percentage,
        }
    }
    /// Sets `field` to `value` and marks it set.
    pub fn set(&mut self, field: SetpointField, value: f64) {
        match field {
            SetpointField::Vx => self.vx = value,
            SetpointField::Vy => self.vy = value,
            SetpointField::YawRate => self.yaw_rate = value,
            SetpointField::ComHeight => self.com_height = value,
            SetpointField::Roll => self.roll = value,
            SetpointField::Pitch => self.pitch = value,
            SetpointField::Yaw => self.yaw = value,
            SetpointField::LiftOff => self.lift_off_percentage = value,
        }
        self.fields |= field.bit();
    }
}

impl SimGroundTruth {
    /// The applied mode, validated.
    pub fn applied_mode(&self) -> Result<AppliedMode, InvalidEnum> {
        AppliedMode::try_from(self.applied_mode)
    }
}

/// Copies `s` into a NUL-padded fixed buffer, truncating at a UTF-8 boundary.
pub fn write_fixed_str(buf: &mut [u8], s: &str) {
    let mut n = s.len().min(buf.len());
    while !s.is_char_boundary(n) {
        n -= 1;
    }
    buf[..n].copy_from_slice(&s.as_bytes()[..n]);
    buf[n..].fill(0);
}

/// Reads a NUL-padded fixed buffer; stops at the first NUL or invalid UTF-8 byte.
pub fn read_fixed_str(buf: &[u8]) -> &str {
    let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    match core::str::from_utf8(&buf[..end]) {
        Ok(s) => s,
        Err(e) => core::str::from_utf8(&buf[..e.valid_up_to()]).unwrap_or(""),
    }
}

// Compile-time size checks: a change here is a contract change (bump docs/CONTRACT.md).
const _: () = {
    use core::mem::size_of;
    const H: usize = 24;
    const J: usize = 8 * N_JOINTS;
    assert!(size_of::<Header>() == H);
    assert!(size_of::<JointState>() == H + 8 + 3 * J + 32 + N_JOINTS + 4);
    assert!(size_of::<ImuSample>() == H + 8 + 80);
    assert!(size_of::<JointCommand>() == H + 8 + 5 * J + 8);
    assert!(size_of::<SafetyStatus>() == H + 48 + 8 + 64);
    // ... + WALK: walk_velocity (24), gait lift-off and swing time (16), footstep (24),
    // swing_phase (16), gait_running_set and padding (8).
    assert!(size_of::<ControllerStatus>() == H + 32 + 104 + 48 + 64 + 64 + 64 + 8 + 8 + 8);
    assert!(size_of::<OperatorCommand>() == H + 64 + 8);
    // ... + gantry anchor (24), tension (8), resets (8).
    assert!(size_of::<SimGroundTruth>() == H + 16 + 104 + J + 40 + 40 + 8);
    assert!(size_of::<SimCommand>() == H + 16);
    assert!(size_of::<SimPush>() == H + 32 + 32);
    assert!(size_of::<SimPush>().is_multiple_of(8));
    // Every message is a multiple of 8 bytes, so arrays of them have no padding either.
    assert!(size_of::<JointState>().is_multiple_of(8));
    assert!(size_of::<SafetyStatus>().is_multiple_of(8));
    assert!(size_of::<ControllerStatus>().is_multiple_of(8));
};

#[cfg(test)]
mod tests {
    use super::*;

    fn check<M: Message + Default>() {
        let m = M::default();
        assert_eq!(m.header().layout, M::LAYOUT.raw());
        assert_eq!(M::LAYOUT.size(), core::mem::size_of::<M>());
        assert_eq!(M::LAYOUT.version(), CONTRACT_VERSION);
        // The iceoryx2 type name must be the declared one, so all binaries agree.
        assert_eq!(unsafe { <M as ZeroCopySend>::type_name() }, M::TYPE_NAME);
        assert!(M::TYPE_NAME.starts_with("artemis::"));
        assert!(M::SERVICE.starts_with("artemis/"));
    }

    #[test]
    fn every_message_is_tagged_and_named() {
        check::<JointState>();
        check::<ImuSample>();
        check::<JointCommand>();
        check::<SafetyStatus>();
        check::<ControllerStatus>();
        check::<OperatorCommand>();
        check::<SimGroundTruth>();
        check::<SimPush>();
        check::<SimCommand>();
    }

    #[test]
    fn layout_hashes_differ_between_types_and_track_fields() {
        let tags = [
            JointState::LAYOUT,
            ImuSample::LAYOUT,
            JointCommand::LAYOUT,
            SafetyStatus::LAYOUT,
            ControllerStatus::LAYOUT,
            OperatorCommand::LAYOUT,
            SimGroundTruth::LAYOUT,
            SimPush::LAYOUT,
            SimCommand::LAYOUT,
        ];
        for (i, a) in tags.iter().enumerate() {
            for b in &tags[i + 1..] {
                assert_ne!(a.hash(), b.hash());
            }
        }
        assert!(JointCommand::LAYOUT_DESCRIPTION.contains("q_des:[f64; N_JOINTS];"));
        assert!(JointCommand::LAYOUT_DESCRIPTION.contains("mode:u8;"));
    }

    #[test]
    fn enums_reject_unknown_bytes_without_panicking() {
        let mut c = JointCommand::default();
        for mode in CommandMode::ALL {
            c.set_mode(*mode);
            assert_eq!(c.mode(), Ok(*mode));
        }
        c.mode = 3;
        let err = c.mode().unwrap_err();
        assert_eq!(err.value, 3);
        assert_eq!(err.to_string(), "invalid CommandMode value 3 (0x03)");
        for b in 0..=255u8 {
            let ok = SafetyState::try_from(b).is_ok();
            assert_eq!(ok, b <= 1, "byte {b}");
            assert_eq!(FsmState::try_from(b).is_ok(), b <= 5);
            assert_eq!(ModeRequest::try_from(b).is_ok(), b <= 5);
            assert_eq!(AppliedMode::try_from(b).is_ok(), b <= 4);
            assert_eq!(SimAction::try_from(b).is_ok(), b <= 4);
        }
    }

    #[test]
    fn non_finite_commands_are_located() {
        let mut c = JointCommand::default();
        assert_eq!(c.first_non_finite(), None);
        c.kd[7] = f64::NAN;
        assert_eq!(c.first_non_finite(), Some(("kd", 7)));
        c.q_des[3] = f64::INFINITY;
        assert_eq!(c.first_non_finite(), Some(("q_des", 3)));
    }

    #[test]
    fn push_body_name_and_limits_are_validated() {
        let p = SimPush::new("body", [40.0, 0.0, 0.0], 0.15);
        assert_eq!(p.body_name(), Ok("body"));
        assert_eq!(p.check(), Ok(()));
        let long = SimPush::new(&"x".repeat(40), [0.0; 3], 1.0);
        assert_eq!(long.body_name().map(str::len), Ok(31));
        let mut bad = p;
        bad.body = [b'a'; 32]; // no NUL
        assert_eq!(bad.check(), Err(InvalidPush::BodyName));
        bad.body = [0; 32];
        assert_eq!(bad.check(), Err(InvalidPush::BodyName));
        bad.body[1] = b'a'; // a byte after the terminating NUL
        assert_eq!(bad.body_name(), Err(InvalidPush::BodyName));
        bad = p;
        bad.body[0] = 0xff;
        assert_eq!(bad.body_name(), Err(InvalidPush::BodyName));
        bad = p;
        bad.force[2] = f64::NAN;
        assert!(matches!(
            bad.check(),
            Err(InvalidPush::NonFiniteForce { axis: 2, .. })
        ));
        bad = p;
        bad.force = [1500.0, 1500.0, 0.0];
        assert!(matches!(
            bad.check(),
            Err(InvalidPush::ForceTooLarge { .. })
        ));
        for d in [0.0, -1.0, f64::INFINITY, f64::NAN, 11.0] {
            bad = p;
            bad.duration_s = d;
            assert!(matches!(bad.check(), Err(InvalidPush::Duration(_))), "{d}");
        }
    }

    #[test]
    fn reason_text_round_trips_and_truncates_on_char_boundary() {
        let mut s = SafetyStatus::default();
        s.set_reason("command stale: 4 ticks");
        assert_eq!(s.reason(), "command stale: 4 ticks");
        let long = "é".repeat(40); // 80 bytes
        s.set_reason(&long);
        assert_eq!(s.reason(), "é".repeat(32));
        s.reason[0] = 0xff;
        assert_eq!(s.reason(), "");
    }
}
