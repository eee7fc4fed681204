//! Off-line, deterministic replay of a logged run through a fresh
//! [`artemis_control::Controller`].
//!
//! The controller process, per joint state k, reads the newest IMU sample (finite quaternion),
//! the newest safety status of an earlier tick (`tick < k`) and the operator commands stamped
//! before joint state k that it has not applied yet, then publishes the command with
//! `source_seq = k`. Those rules and the assembly of the tick's inputs are one module,
//! [`artemis_control::inputs`], which the process and this replay both call. In lockstep the sim publishes the IMU sample of a tick before its joint
//! state, safety status k − 1 before joint state k (it waits for it), and an operator command
//! stamped before joint state k has arrived when the controller reads it, so these rules give
//! exactly what the controller saw, whatever the processes' timing (safety status k and an
//! operator command stamped during the tick race with the controller's read; the controller
//! leaves them for the next tick). [`replay`] rebuilds those inputs from the log, ticks the
//! controller once per logged command and compares every field.
//!
//! The replay must start where the controller started: log from before the controller comes
//! up (a logger attached mid-run cannot know the FSM, ramp and estimator state). In real-time
//! runs an input can arrive between the controller's read and its publish; such ticks show up
//! as differences.

use artemis_control::{Controller, JointCommandOut, inputs as rules};
use artemis_log::encode::topic;
use artemis_log::read::LogFile;
use artemis_msgs::{ImuSample, JointCommand, JointState, N_JOINTS, OperatorCommand, SafetyStatus};
use serde_json::Value;
use std::collections::HashMap;

/// Safety statuses older than this many ticks count as stale (the controller process's rule).
pub use artemis_control::inputs::SAFETY_FRESH_TICKS;

/// Errors of [`replay`].
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// Nothing to replay.
    #[error("the log has no joint commands ({0}); was the controller running?")]
    NoCommands(&'static str),
}

/// Largest difference of one command field.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FieldDiff {
    /// Largest absolute difference (NaN-safe: NaN vs a number counts as infinite).
    pub max_abs: f64,
    /// Tick (`source_seq`) and joint index of that difference.
    pub worst: Option<(u64, usize)>,
    /// First tick whose difference exceeds the tolerance.
    pub first_over: Option<u64>,
    /// Ticks whose difference exceeds the tolerance.
    pub ticks_over: u64,
}

/// What [`replay`] found.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReplayReport {
    /// Commands replayed.
    pub ticks: u64,
    /// Logged commands whose joint state is not in the log (skipped).
    pub missing_joint_state: u64,
    /// Differences per field: `q_des`, `dq_des`, `tau_ff`, `kp`, `kd`.
    pub fields: [(&'static str, FieldDiff); 5],
    /// Ticks whose command mode differs.
    pub mode_mismatches: u64,
    /// First of them.
    pub first_mode_mismatch: Option<u64>,
    /// Tolerance used.
    pub tol: f64,
}

impl ReplayReport {
    /// True if every field of every tick is within the tolerance.
    pub fn matches(&self) -> bool {
        self.ticks > 0
            && self.mode_mismatches == 0
            && self.fields.iter().all(|(_, f)| f.ticks_over == 0)
    }

    /// Human-readable report.
    pub fn table(&self) -> String {
        let mut s = format!(
            "replayed {} ticks ({} logged commands without their joint state), tolerance {:e}\n",
            self.ticks, self.missing_joint_state, self.tol
        );
        s += &format!(
            "{:<8} {:>12} {:>14} {:>12} {:>10}\n",
            "field", "max |diff|", "at tick/joint", "first over", "ticks over"
        );
        for (name, f) in &self.fields {
            let worst = f.worst.map_or("-".into(), |(t, j)| {
                format!("{t}/{}", artemis_joints::JOINT_NAMES[j])
            });
            s += &format!(
                "{:<8} {:>12.3e} {:>14} {:>12} {:>10}\n",
                name,
                f.max_abs,
                worst,
                f.first_over.map_or("-".into(), |t| t.to_string()),
                f.ticks_over
            );
        }
        s += &format!(
            "mode mismatches: {}{}\n{}\n",
            self.mode_mismatches,
            self.first_mode_mismatch
                .map_or(String::new(), |t| format!(" (first at tick {t})")),
            if self.matches() {
                "MATCH: the controller reproduces the logged commands"
            } else {
                "DIFFERENT"
            }
        );
        s
    }
}

fn arr<const N: usize>(v: &Value) -> [f64; N] {
    core::array::from_fn(|i| v[i].as_f64().unwrap_or(f64::NAN))
}

fn u(v: &Value, k: &str) -> u64 {
    v[k].as_u64().unwrap_or(0)
}

enum Ev<'a> {
    Imu(&'a Value),
    Cmd(&'a Value),
}

/// Replays `log` through `controller` (fresh, built with the run's configuration).
pub fn replay(
    log: &LogFile,
    controller: &mut Controller,
    tol: f64,
) -> Result<ReplayReport, ReplayError> {
    let js: HashMap<u64, Value> = log
        .json(topic::<JointState>())
        .into_iter()
        .map(|(_, v)| (u(&v, "seq"), v))
        .collect();
    let imu = log.json(topic::<ImuSample>());
    let safety = log.json(topic::<SafetyStatus>());
    let ops = log.json(topic::<OperatorCommand>());
    let cmds = log.json(topic::<JointCommand>());
    if cmds.is_empty() {
        return Err(ReplayError::NoCommands(topic::<JointCommand>()));
    }
    // IMU samples and commands in stamp order (at equal stamps the input first); safety
    // statuses by tick and operator commands by their own stamp, taken at each command.
    let mut evs: Vec<(u64, u8, Ev)> = Vec::new();
    evs.extend(imu.iter().map(|(t, v)| (*t, 0, Ev::Imu(v))));
    evs.extend(cmds.iter().map(|(t, v)| (*t, 1, Ev::Cmd(v))));
    evs.sort_by_key(|e| (e.0, e.1));
    let mut safety: Vec<(u64, u64)> = safety
        .iter()
        .map(|(_, v)| (u(v, "tick"), u(v, "state")))
        .collect();
    safety.sort_by_key(|s| s.0);
    let mut ops: Vec<&Value> = ops.iter().map(|(_, v)| v).collect();
    ops.sort_by_key(|v| u(v, "stamp_ns"));
    let (mut next_safety, mut next_op) = (0usize, 0usize);
    // The controller ignores operator commands from before it started; its first command is
    // the best bound the log has.
    let first_cmd_stamp = cmds.iter().map(|c| c.0).min().unwrap_or(0);
    let first_js_stamp = cmds
        .iter()
        .filter_map(|(_, c)| js.get(&u(c, "source_seq")))
        .map(|v| u(v, "stamp_ns"))
        .min()
        .unwrap_or(first_cmd_stamp);

    let mut r = ReplayReport {
        tol,
        fields: [
            ("q_des", FieldDiff::default()),
            ("dq_des", FieldDiff::default()),
            ("tau_ff", FieldDiff::default()),
            ("kp", FieldDiff::default()),
            ("kd", FieldDiff::default()),
        ],
        ..ReplayReport::default()
    };
    let mut base_quat = [0.0, 0.0, 0.0, 1.0];
    let mut imu_last: Option<ImuSample> = None;
    let mut safety_last: Option<SafetyStatus> = None;
    let mut out = JointCommandOut::default();
    for (_, _, ev) in evs {
        match ev {
            Ev::Imu(v) => {
                let q: [f64; 4] = arr(&v["quat"]);
                if q.iter().all(|x| x.is_finite()) {
                    base_quat = q;
                    imu_last = Some(imu_from_json(v));
                }
            }
            Ev::Cmd(c) => {
                let k = u(c, "source_seq");
                let Some(j) = js.get(&k) else {
                    r.missing_joint_state += 1;
                    continue;
                };
                while let Some(&(tick, state)) = safety.get(next_safety)
                    && rules::safety_usable(tick, k)
                {
                    safety_last = Some(SafetyStatus {
                        tick,
                        state: state as u8,
                        ..SafetyStatus::default()
                    });
                    next_safety += 1;
                }
                let js_stamp = u(j, "stamp_ns");
                let mut tick_op = rules::TickOperator::default();
                while let Some(v) = ops.get(next_op) {
                    match rules::operator_due(u(v, "stamp_ns"), js_stamp, first_js_stamp) {
                        Some(false) => break,
                        Some(true) => {
                            // A bad mode byte is ignored, as the process does.
                            let _ = tick_op.apply(&operator_from_json(v));
                        }
                        None => {}
                    }
                    next_op += 1;
                }
                let inputs = rules::tick_inputs(
                    &joint_state_from_json(k, j),
                    imu_last.as_ref(),
                    base_quat,
                    safety_last.as_ref(),
                    tick_op,
                );
                controller.tick(&inputs, &mut out);
                r.ticks += 1;
                let ours: [&[f64; N_JOINTS]; 5] =
                    [&out.q_des, &out.dq_des, &out.tau_ff, &out.kp, &out.kd];
                for (f, (name, d)) in r.fields.iter_mut().enumerate() {
                    let logged: [f64; N_JOINTS] = arr(&c[*name]);
                    let mut over = false;
                    for (i, (&a, &b)) in ours[f].iter().zip(&logged).enumerate() {
                        // The log writes non-finite values as null (NaN here).
                        let diff = if a.is_finite() && b.is_finite() {
                            (a - b).abs()
                        } else if a.is_finite() != b.is_finite() {
                            f64::INFINITY
                        } else {
                            0.0
                        };
                        if diff > d.max_abs {
                            d.max_abs = diff;
                            d.worst = Some((k, i));
                        }
                        over |= diff > tol;
                    }
                    if over {
                        d.ticks_over += 1;
                        d.first_over.get_or_insert(k);
                    }
                }
                if u(c, "mode") != out.mode.as_u8() as u64 {
                    r.mode_mismatches += 1;
                    r.first_mode_mismatch.get_or_insert(k);
                }
            }
        }
    }
    Ok(r)
}

/// The operator command as the log's JSON encoder wrote it.
fn joint_state_from_json(seq: u64, v: &Value) -> JointState {
    let mut js = JointState {
        robot_time_ns: u(v, "robot_time_ns"),
        q: arr(&v["q"]),
        dq: arr(&v["dq"]),
        tau: arr(&v["tau"]),
        toe_force: arr(&v["toe_force"]),
        heel_force: arr(&v["heel_force"]),
        ..JointState::default()
    };
    js.header.seq = seq;
    js.header.stamp_ns = u(v, "stamp_ns");
    js
}

fn imu_from_json(v: &Value) -> ImuSample {
    ImuSample {
        quat: arr(&v["quat"]),
        accel: arr(&v["accel"]),
        gyro: arr(&v["gyro"]),
        robot_time_ns: u(v, "robot_time_ns"),
        ..ImuSample::default()
    }
}

fn operator_from_json(v: &Value) -> OperatorCommand {
    let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    OperatorCommand {
        vx: f("vx"),
        vy: f("vy"),
        yaw_rate: f("yaw_rate"),
        com_height: f("com_height"),
        roll: f("roll"),
        pitch: f("pitch"),
        yaw: f("yaw"),
        lift_off_percentage: f("lift_off_percentage"),
        fields: u(v, "fields") as u32,
        mode_request: u(v, "mode_request") as u8,
        rearm: u(v, "rearm") as u8,
        ..OperatorCommand::default()
    }
}
