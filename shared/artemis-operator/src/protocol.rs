//! The control socket protocol between `artemis <command>` and the `artemis up` daemon: one
//! JSON request line, one JSON response line, over a Unix stream socket in the run directory.

use serde::{Deserialize, Serialize};

/// A client request.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "cmd", rename_all = "kebab-case")]
pub enum Request {
    /// Report the status.
    Status,
    /// Send a signal to a process (`KILL`, `TERM`, `INT`, `HUP`, `STOP`, `CONT`).
    Kill {
        /// Process name.
        process: String,
        /// Signal name without `SIG`.
        signal: String,
    },
    /// Stop and start a process again, without touching the others.
    Restart {
        /// Process name.
        process: String,
    },
    /// Send the operator re-arm (and a mode request) to safety and the controller.
    Rearm {
        /// Mode requested with the re-arm (`stand`, `passive` or `none`).
        mode: String,
    },
    /// Update the operator set-point the daemon publishes at 10 Hz (only the fields given) and
    /// wait up to 1.5 s for the controller to report it in force.
    Command {
        /// Mode and set-point fields to set.
        setpoint: Setpoint,
    },
    /// Simulation only: engage (`on`) or release (`off`) the gantry, or move its anchor to
    /// `height` m (`height`).
    Gantry {
        /// `on`, `off` or `height`.
        action: String,
        /// The anchor height for `height`, m above the floor.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        height: Option<f64>,
    },
    /// Simulation only: stop the controller, put the robot back at the start keyframe (held),
    /// start the controller again (PASSIVE); a re-arm then stands it up.
    Reset,
    /// Stop everything and exit.
    Down,
}

/// Operator set-point fields, each optional (unset = not given / never set). The names are
/// those of [`OperatorCommand`](artemis_msgs::OperatorCommand) and
/// [`SetpointField::name`](artemis_msgs::SetpointField::name).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Setpoint {
    /// Requested mode, lower case (`passive`, `stand`, `balance`, `walk`, `run`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mode: Option<String>,
    /// Forward velocity, body frame, m/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vx: Option<f64>,
    /// Lateral velocity, body frame, m/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vy: Option<f64>,
    /// Yaw rate, rad/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yaw_rate: Option<f64>,
    /// CoM height above the ground, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub com_height: Option<f64>,
    /// Body roll, rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roll: Option<f64>,
    /// Body pitch, rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pitch: Option<f64>,
    /// Body yaw relative to the heading held when the behaviour started, rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yaw: Option<f64>,
    /// Lift-off percentage (Eq. 3.6).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lift_off_percentage: Option<f64>,
}

/// The operator set-point the daemon publishes on `artemis/operator_command`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OperatorInfo {
    /// Mode level in every sample (`None` until the first `--mode`).
    pub mode_request: String,
    /// Every field set so far, with its value (the `fields` mask of the samples).
    pub setpoint: Setpoint,
    /// Publishing rate, Hz.
    pub rate_hz: f64,
    /// Samples published since `up`.
    pub published: u64,
    /// Sequence number of the latest sample.
    pub seq: u64,
    /// The latest publish error, if the latest publish failed.
    pub error: Option<String>,
}

/// The controller's set-point in force, from its `ControllerStatus`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SetpointInForce {
    /// `[vx, vy, yaw_rate]`, m/s, m/s, rad/s.
    #[serde(deserialize_with = "nulls_as_nan")]
    pub velocity: [f64; 3],
    /// Body `[roll, pitch, yaw]`, rad.
    #[serde(deserialize_with = "nulls_as_nan")]
    pub rpy: [f64; 3],
    /// CoM height, m.
    #[serde(deserialize_with = "null_as_nan")]
    pub com_height: f64,
    /// Lift-off percentage.
    #[serde(deserialize_with = "null_as_nan")]
    pub lift_off_percentage: f64,
    /// Names of the fields the controller clamped.
    pub clamped: Vec<String>,
    /// The last mode request the controller refused, if any.
    pub refused_request: Option<String>,
    /// Estimated CoM in the world, m.
    #[serde(deserialize_with = "nulls_as_nan")]
    pub com_position: [f64; 3],
    /// The WBC's CoM target in the world, m (zero outside WBC states).
    #[serde(deserialize_with = "nulls_as_nan")]
    pub com_target: [f64; 3],
}

/// Whole-body controller counters from `ControllerStatus`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WbcInfo {
    /// QPs solved since the controller started.
    pub solves: u64,
    /// Ticks on which the bounded fallback was used.
    pub fallbacks: u64,
    /// 500 Hz steps that missed their deadline.
    pub deadline_misses: u64,
    /// Last solve time, ns.
    pub solve_time_ns: u64,
    /// Maximum solve time, ns.
    pub solve_time_max_ns: u64,
    /// Interior-point iterations of the last solve.
    pub iterations: u32,
    /// The last step used the fallback.
    pub fallback_active: bool,
}

/// How the controller took up an `artemis command`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CommandOutcome {
    /// Every field is in force (some possibly clamped) and the controller is in the mode asked for.
    Accepted,
    /// The controller refused the requested mode.
    Refused,
    /// A controller answered, but within the wait it did not report the command in force.
    Unconfirmed,
    /// No controller status arrived during the wait.
    NoAnswer,
}

/// A field the controller clamped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClampedField {
    /// Field name.
    pub field: String,
    /// What the operator asked for.
    pub requested: f64,
    /// What the controller applies.
    #[serde(deserialize_with = "null_as_nan")]
    pub applied: f64,
}

/// The answer to [`Request::Command`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CommandReport {
    /// The verdict.
    pub outcome: CommandOutcome,
    /// What this command set.
    pub requested: Setpoint,
    /// The controller FSM state in the status judged (None without an answer).
    pub state: Option<String>,
    /// The controller's set-point in force (None without an answer).
    pub in_force: Option<SetpointInForce>,
    /// Fields of this command the controller clamped.
    pub clamped: Vec<ClampedField>,
    /// The requested mode, if the controller refused it.
    pub refused_mode: Option<String>,
    /// Fields (and `mode`) not (yet) in force when the wait ended.
    pub pending: Vec<String>,
}

/// The daemon's answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Response {
    /// Whether the request succeeded.
    pub ok: bool,
    /// What happened, or what was wrong.
    pub message: String,
    /// The status after the request.
    pub status: Option<Status>,
    /// For [`Request::Command`]: how the controller took it up.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub command: Option<CommandReport>,
}

/// Whole-system status.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Status {
    /// Profile name.
    pub profile: String,
    /// Started with `--lockstep`.
    pub lockstep: bool,
    /// Terrain scene given to `up --scene` (None: each process's own default, flat in the sim).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scene: Option<String>,
    /// The daemon's pid.
    pub supervisor_pid: u32,
    /// Seconds since `up`.
    pub uptime_s: f64,
    /// Processes in start order.
    pub processes: Vec<ProcessStatus>,
    /// The safety interface as seen on the bus (None if the bus link is disabled).
    pub safety: Option<SafetyInfo>,
    /// The controller and the robot as seen on the bus (None if the bus link is disabled).
    #[serde(default)]
    pub robot: Option<RobotInfo>,
    /// The operator set-point this daemon publishes (None if the bus link is disabled).
    #[serde(default)]
    pub operator: Option<OperatorInfo>,
    /// The simulation's gantry and resets (None without a sim ground truth on the bus).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sim: Option<SimInfo>,
}

/// What the sim reports beyond the robot's sensors (`SimGroundTruth`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimInfo {
    /// The gantry is engaged.
    pub gantry: bool,
    /// Gantry anchor `[x, y, z]` in the world, m.
    #[serde(deserialize_with = "nulls_as_nan")]
    pub gantry_anchor: [f64; 3],
    /// Rope tension, N (0 = slack or released).
    #[serde(deserialize_with = "null_as_nan")]
    pub gantry_tension: f64,
    /// True pelvis height, m.
    #[serde(deserialize_with = "null_as_nan")]
    pub base_height: f64,
    /// The sim holds the robot (start-up or after a reset, until a command after a re-arm).
    pub held: bool,
    /// Resets so far.
    pub resets: u64,
}

/// What the controller and the sim/hardware report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotInfo {
    /// Controller FSM state (`Passive`, `Stand`, `HaltDamping`, …), or `unknown`.
    pub controller_state: String,
    /// A controller status arrived within the last 500 ms.
    pub controller_alive: bool,
    /// Latest joint-state tick (sim tick or hardware cycle), if any.
    pub joint_state_tick: Option<u64>,
    /// The controller's set-point in force (None before its first status).
    #[serde(default)]
    pub setpoint: Option<SetpointInForce>,
    /// Whole-body controller counters (None before the controller's first status).
    #[serde(default)]
    pub wbc: Option<WbcInfo>,
}

/// One process.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProcessStatus {
    /// Name from the profile.
    pub name: String,
    /// Current pid, if it has a live (or stopped) child.
    pub pid: Option<u32>,
    /// `pending`, `starting`, `running`, `paused` (SIGSTOP), `stopping`, `backoff`, `exited`, `failed`.
    pub state: String,
    /// Automatic restarts since `up`.
    pub restarts: u32,
    /// Operator restarts since `up`.
    pub operator_restarts: u32,
    /// Seconds in the current state.
    pub state_age_s: f64,
    /// How the previous run ended, if it did.
    pub last_exit: Option<String>,
    /// Log file (stdout and stderr).
    pub log: String,
    /// Its real-time state as the kernel shows it (scheduling of each thread, locked memory,
    /// CPUs; `artemis_rt::Observed::summary`), while it has a process.
    #[serde(default)]
    pub realtime: Option<String>,
}

/// Safety status summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SafetyInfo {
    /// A status has been received recently (within 500 ms).
    pub alive: bool,
    /// `OK`, `HALT_DAMPING`, or `unknown` before the first status.
    pub state: String,
    /// Joint-state tick of the latest status.
    pub tick: u64,
    /// Heartbeat counter of the latest status.
    pub heartbeat: u64,
    /// Milliseconds since the latest status arrived.
    pub age_ms: Option<f64>,
    /// The latched trip (current or most recent).
    pub last_trip: Option<TripInfo>,
}

/// A latched trip as reported by the safety process.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TripInfo {
    /// Rule name (`command_stale`, …).
    pub check: String,
    /// Rule code.
    pub code: u16,
    /// Joint name, if the trip is about one joint.
    pub joint: Option<String>,
    /// Measured value (JSON `null` when NaN or infinite, as JSON has no such numbers).
    #[serde(deserialize_with = "null_as_nan")]
    pub value: f64,
    /// Threshold (JSON `null` when infinite: "must be finite").
    #[serde(deserialize_with = "null_as_nan")]
    pub threshold: f64,
    /// Tick at which it latched.
    pub tick: u64,
    /// Ticks from the joint state of the last valid command to the trip, when known.
    pub latency_ticks: Option<u64>,
    /// Text reason from the safety process.
    pub reason: String,
    /// Still latched (false once re-armed).
    pub latched: bool,
}

/// serde_json writes non-finite floats as `null`; read them back as NaN instead of failing.
fn null_as_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// [`null_as_nan`] for arrays.
fn nulls_as_nan<'de, D: serde::Deserializer<'de>, const N: usize>(
    d: D,
) -> Result<[f64; N], D::Error> {
    let v = Vec::<Option<f64>>::deserialize(d)?;
    if v.len() != N {
        return Err(serde::de::Error::invalid_length(
            v.len(),
            &"a fixed-length array",
        ));
    }
    Ok(core::array::from_fn(|i| v[i].unwrap_or(f64::NAN)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_finite_trip_values_survive_the_json_round_trip() {
        let t = TripInfo {
            check: "command_non_finite".into(),
            code: 3,
            joint: Some("left_knee_pitch".into()),
            value: f64::NAN,
            threshold: f64::INFINITY,
            tick: 3000,
            latency_ticks: Some(1),
            reason: "x".into(),
            latched: true,
        };
        let j = serde_json::to_string(&t).unwrap();
        assert!(j.contains("\"value\":null"), "{j}");
        let back: TripInfo = serde_json::from_str(&j).unwrap();
        assert!(back.value.is_nan() && back.threshold.is_nan());
        assert_eq!(back.tick, 3000);
    }

    #[test]
    fn a_non_finite_set_point_in_force_does_not_break_the_status() {
        let mut s = artemis_msgs::ControllerStatus::default();
        s.setpoint_rpy[1] = f64::NAN;
        s.setpoint_com_height = f64::INFINITY;
        let sp = crate::setpoint::in_force(&s);
        let j = serde_json::to_string(&sp).unwrap();
        let back: SetpointInForce = serde_json::from_str(&j).unwrap();
        assert!(back.rpy[1].is_nan() && back.com_height.is_nan());
        assert_eq!(back.rpy[0], 0.0);
        // Old daemons' answers (no set-point fields) still parse.
        let r: Response =
            serde_json::from_str(r#"{"ok":true,"message":"x","status":null}"#).unwrap();
        assert!(r.command.is_none());
    }
}
