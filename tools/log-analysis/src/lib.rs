//! Turns an artemis-logger MCAP file into the measures of Chapter 4.
//!
//! [`extract`] lines the channels up per joint-state tick (ground truth and controller status
//! share the tick's `seq`; operator commands are held from their log time). [`analyze`] computes
//! the per-tick series and the run summary. The time axis is the robot clock
//! (`JointState::robot_time_ns`: sim time in simulation), so lockstep logs give rates per sim
//! second, not per wall second.

pub mod clearance;
pub mod plot;
pub mod render;

use artemis_log::metrics;
use artemis_log::read::LogFile;
use artemis_model::nalgebra::Vector3;
use artemis_model::spatial::quat_xyzw_to_matrix;
use artemis_model::{Data, Model, center_of_mass, frames_forward_kinematics};
use artemis_msgs::{
    ControllerStatus, JointCommand, JointState, N_JOINTS, OperatorCommand, SetpointField,
    SimGroundTruth,
};
use serde_json::Value;
use std::collections::HashMap;

/// Errors of the analysis.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    /// The log has no joint states: nothing to analyse.
    #[error("the log has no messages on {0}")]
    NoJointStates(&'static str),
    /// A contract joint is missing from the model.
    #[error("joint `{0}` is not in the model")]
    MissingJoint(String),
    /// A frame the analysis needs is missing from the model.
    #[error("frame `{0}` is not in the model (needed for {1})")]
    MissingFrame(&'static str, &'static str),
}

/// Where the base state came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BaseSource {
    /// `SimGroundTruth`.
    GroundTruth,
    /// The controller's estimate (`ControllerStatus`).
    Estimate,
    /// Neither: base fixed at the origin, velocities zero.
    None,
}

/// Base state of one tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Base {
    /// Position in the world, m.
    pub position: [f64; 3],
    /// Orientation `[x, y, z, w]`.
    pub quat: [f64; 4],
    /// Linear velocity, body frame, m/s.
    pub lin_vel: [f64; 3],
    /// Angular velocity, body frame, rad/s.
    pub ang_vel: [f64; 3],
}

/// One joint-state tick with what belongs to it.
#[derive(Debug, Clone, PartialEq)]
pub struct Tick {
    /// Robot time, s.
    pub t: f64,
    /// Joint-state seq.
    pub seq: u64,
    /// Joint positions, rad.
    pub q: [f64; N_JOINTS],
    /// Joint velocities, rad/s.
    pub dq: [f64; N_JOINTS],
    /// Joint torques, N·m (measured; sim: applied).
    pub tau: [f64; N_JOINTS],
    /// Toe + heel force per foot `[left, right]`, N.
    pub foot_force: [f64; 2],
    /// Base state, if the log has one for this tick (or earlier).
    pub base: Option<Base>,
    /// Estimated contact `[left, right]` from the controller, if logged.
    pub contact: Option<[bool; 2]>,
    /// Operator command `(vx, vy, yaw_rate)` in force, if any was logged.
    pub command: Option<[f64; 3]>,
    /// The whole-body controller's CoM target of this tick, if it reported one (non-zero);
    /// with a ground-truth base, moved into the true world by the base position error.
    pub com_target: Option<[f64; 3]>,
    /// `(τ_ff, τ_applied)`: the feed-forward torque of the command applied in the step that
    /// led to this tick (computed from tick − 1) and the torque the sim applied in that step.
    /// Simulation logs in Command mode only.
    pub torques: Option<([f64; N_JOINTS], [f64; N_JOINTS])>,
    /// The gait in force `[lift-off percentage, swing time s]` while WALK or RUN steps.
    pub gait: Option<[f64; 2]>,
    /// The controller's estimated base, when the base above is the sim's ground truth (to
    /// measure the estimator against it).
    pub estimate: Option<Base>,
}

/// The log lined up per tick.
#[derive(Debug, Clone)]
pub struct Run {
    /// Ticks in order.
    pub ticks: Vec<Tick>,
    /// Where [`Tick::base`] came from.
    pub base_source: BaseSource,
    /// `(tick, solve time [s], iterations, 500 Hz step time [s])` of every whole-body QP the
    /// controller reported, one per 500 Hz step (statuses repeat a plan's figures until the
    /// next one). The step time covers estimation, model quantities and the QP.
    pub wbc_solves: Vec<(u64, f64, u32, f64)>,
}

impl Run {
    /// The part of the run with robot time in `[from, to]` s.
    pub fn window(&self, from: f64, to: f64) -> Run {
        let ticks: Vec<Tick> = self
            .ticks
            .iter()
            .filter(|t| t.t >= from && t.t <= to)
            .cloned()
            .collect();
        let (lo, hi) = match (ticks.first(), ticks.last()) {
            (Some(a), Some(b)) => (a.seq, b.seq),
            _ => (1, 0),
        };
        Run {
            wbc_solves: self
                .wbc_solves
                .iter()
                .filter(|s| (lo..=hi).contains(&s.0))
                .copied()
                .collect(),
            ticks,
            base_source: self.base_source,
        }
    }
}

fn arr<const N: usize>(v: &Value) -> [f64; N] {
    core::array::from_fn(|i| v[i].as_f64().unwrap_or(f64::NAN))
}

fn base_of(v: &Value) -> Base {
    Base {
        position: arr(&v["base_position"]),
        quat: arr(&v["base_quat"]),
        lin_vel: arr(&v["base_lin_vel"]),
        ang_vel: arr(&v["base_ang_vel"]),
    }
}

/// Lines the log up per joint-state tick.
pub fn extract(log: &LogFile) -> Result<Run, AnalysisError> {
    let js = log.json(artemis_log::encode::topic::<JointState>());
    if js.is_empty() {
        return Err(AnalysisError::NoJointStates(artemis_log::encode::topic::<
            JointState,
        >()));
    }
    let by_seq = |topic: &str, key: &str| -> HashMap<u64, Value> {
        log.json(topic)
            .into_iter()
            .filter_map(|(_, v)| v[key].as_u64().map(|s| (s, v)))
            .collect()
    };
    let gt = by_seq(artemis_log::encode::topic::<SimGroundTruth>(), "seq");
    let cs = by_seq(artemis_log::encode::topic::<ControllerStatus>(), "tick");
    let cmds = by_seq(artemis_log::encode::topic::<JointCommand>(), "source_seq");
    let base_source = if !gt.is_empty() {
        BaseSource::GroundTruth
    } else if !cs.is_empty() {
        BaseSource::Estimate
    } else {
        BaseSource::None
    };
    let mut ops: Vec<(u64, Value)> = log
        .json(artemis_log::encode::topic::<OperatorCommand>())
        .into_iter()
        .collect();
    ops.sort_by_key(|o| o.0);
    // A command sets only the fields in its `fields` mask; the others keep their value (zero
    // before they are first set). Logs from before the mask existed set every field.
    let mut held = [0.0; 3];
    let ops: Vec<(u64, [f64; 3])> = ops
        .into_iter()
        .map(|(t, v)| {
            let mask = v["fields"].as_u64().unwrap_or(u64::MAX);
            let fields = [SetpointField::Vx, SetpointField::Vy, SetpointField::YawRate];
            for (h, f) in held.iter_mut().zip(fields) {
                if mask & f.bit() as u64 != 0 {
                    *h = v[f.name()].as_f64().unwrap_or(f64::NAN);
                }
            }
            (t, held)
        })
        .collect();
    let mut next_op = 0;
    let mut command = None;
    let (mut base, mut contact) = (None, None);
    let mut ticks = Vec::with_capacity(js.len());
    let mut statuses: Vec<&Value> = cs.values().collect();
    statuses.sort_by_key(|c| c["tick"].as_u64().unwrap_or(0));
    let mut wbc_solves = Vec::new();
    let mut last_count = 0;
    for c in statuses {
        let count = c["wbc_solves"].as_u64().unwrap_or(0);
        if count > last_count {
            let t = c["wbc_solve_time_ns"].as_u64().unwrap_or(0) as f64 * 1e-9;
            wbc_solves.push((
                c["tick"].as_u64().unwrap_or(0),
                t,
                c["wbc_iterations"].as_u64().unwrap_or(0) as u32,
                c["plan_time_ns"].as_u64().unwrap_or(0) as f64 * 1e-9,
            ));
        }
        last_count = count;
    }
    for (log_time, v) in &js {
        let seq = v["seq"].as_u64().unwrap_or(0);
        while next_op < ops.len() && ops[next_op].0 <= *log_time {
            command = Some(ops[next_op].1);
            next_op += 1;
        }
        match base_source {
            BaseSource::GroundTruth => {
                if let Some(g) = gt.get(&seq) {
                    base = Some(base_of(g));
                }
            }
            BaseSource::Estimate => {
                if let Some(c) = cs.get(&seq) {
                    base = Some(base_of(c));
                }
            }
            BaseSource::None => {
                base = Some(Base {
                    quat: [0.0, 0.0, 0.0, 1.0],
                    ..Base::default()
                })
            }
        }
        if let Some(c) = cs.get(&seq) {
            let b = |i: usize| c["contact"][i].as_u64().unwrap_or(0) != 0;
            contact = Some([b(0), b(1)]);
        }
        // The target is in the estimator's world, whose position drifts (it is unobservable,
        // Section 4.1); against ground truth it is moved by the base position error.
        let com_target = cs.get(&seq).and_then(|c| {
            let mut t: [f64; 3] = arr(&c["com_target"]);
            if t == [0.0; 3] || !t.iter().all(|x| x.is_finite()) {
                return None;
            }
            if let (BaseSource::GroundTruth, Some(g)) = (base_source, gt.get(&seq)) {
                let (pt, pe): ([f64; 3], [f64; 3]) =
                    (arr(&g["base_position"]), arr(&c["base_position"]));
                for k in 0..3 {
                    t[k] += pt[k] - pe[k];
                }
            }
            Some(t)
        });
        // The sim applies the command of tick k − 1 during the step to tick k; a command in
        // Command mode (1) that the sim applied as such (applied_mode 1).
        let torques = match (seq.checked_sub(1).and_then(|k| cmds.get(&k)), gt.get(&seq)) {
            (Some(c), Some(g))
                if c["mode"].as_u64() == Some(1) && g["applied_mode"].as_u64() == Some(1) =>
            {
                Some((arr(&c["tau_ff"]), arr(&g["tau_applied"])))
            }
            _ => None,
        };
        let gait = cs.get(&seq).and_then(|c| {
            let (lop, t) = (
                c["gait_lift_off"].as_f64().unwrap_or(0.0),
                c["gait_swing_time"].as_f64().unwrap_or(0.0),
            );
            (lop > 0.0 && t > 0.0).then_some([lop, t])
        });
        let estimate = match base_source {
            BaseSource::GroundTruth => cs.get(&seq).map(base_of),
            _ => None,
        };
        let toe: [f64; 2] = arr(&v["toe_force"]);
        let heel: [f64; 2] = arr(&v["heel_force"]);
        ticks.push(Tick {
            t: v["robot_time_ns"].as_u64().unwrap_or(0) as f64 * 1e-9,
            seq,
            q: arr(&v["q"]),
            dq: arr(&v["dq"]),
            tau: arr(&v["tau"]),
            foot_force: [toe[0] + heel[0], toe[1] + heel[1]],
            base,
            contact,
            command,
            com_target,
            torques,
            gait,
            estimate,
        });
    }
    Ok(Run {
        ticks,
        base_source,
        wbc_solves,
    })
}

/// Options of [`analyze`].
#[derive(Debug, Clone)]
pub struct Options {
    /// Signed power `Σ τω` instead of `Σ |τω|` in Eq. (4.2).
    pub signed_power: bool,
    /// Speed below which CoT is undefined, m/s.
    pub v_min: f64,
    /// CoT averaging window, s (Figure 4.14: 5 s).
    pub cot_window: f64,
    /// Toe + heel force above which a foot counts as in contact, N (force-sensor contact).
    pub contact_force: f64,
    /// PGM histogram bins over [0, 1] (Figure 4.13).
    pub pgm_bins: usize,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            signed_power: false,
            v_min: 0.05,
            cot_window: 5.0,
            contact_force: 20.0,
            pgm_bins: 20,
        }
    }
}

/// Per-tick series and the run summary.
#[derive(Debug, Clone, Default)]
pub struct Report {
    /// Robot time, s.
    pub t: Vec<f64>,
    /// Eq. (4.1) per tick (NaN where undefined).
    pub pgm: Vec<f64>,
    /// PGM histogram counts over [0, 1].
    pub pgm_histogram: Vec<u64>,
    /// Mean of the per-tick PGM (the dissertation's "average PGM of the run").
    pub pgm_mean: Option<f64>,
    /// Eq. (4.1) with RMS over the whole run.
    pub pgm_run: Option<f64>,
    /// Joint mechanical power, W.
    pub power: Vec<f64>,
    /// Horizontal base speed in the world, m/s.
    pub speed: Vec<f64>,
    /// Eq. (4.2) per tick (NaN below `v_min`).
    pub cot: Vec<f64>,
    /// Eq. (4.2) over the trailing window (NaN until full).
    pub cot_window: Vec<f64>,
    /// Hip height above the lowest sole, m.
    pub hip_height: Vec<f64>,
    /// Base position in the world, m (NaN without a base source).
    pub base_position: Vec<[f64; 3]>,
    /// Eq. (4.3) per tick.
    pub froude: Vec<f64>,
    /// CoM height, m.
    pub com_z: Vec<f64>,
    /// CoM vertical velocity, m/s.
    pub com_vz: Vec<f64>,
    /// Horizontal distance of the CoM (from the logged base: ground truth in sim) to the
    /// whole-body controller's CoM target, m (NaN where the controller reported none).
    pub com_error_xy: Vec<f64>,
    /// Vertical CoM error against the target, m (NaN likewise).
    pub com_error_z: Vec<f64>,
    /// Share of the applied joint torque that is feed-forward, `1 − Σ|τ_applied − τ_ff| /
    /// Σ|τ_applied|` over joints and the ticks with a WBC CoM target (Section 4.3.1.2: the
    /// PD feedback is below 5 % on ARTEMIS). `None` without such ticks.
    pub feedforward_share: Option<f64>,
    /// Whole-body QP solve times, s, one per solve ([`Run::wbc_solves`]).
    pub wbc_solve_time: Vec<f64>,
    /// Interior-point iterations per solve.
    pub wbc_iterations: Vec<u32>,
    /// Compute time of the 500 Hz step of each solve (estimation, model quantities, QP), s.
    pub plan_time: Vec<f64>,
    /// Estimated contact per foot (controller), if logged. Valid from `contact_est_from` on:
    /// before the first controller status there is no estimate (shown as a gap, not as 0).
    pub contact_est: Option<[Vec<bool>; 2]>,
    /// Index of the first tick with an estimated contact.
    pub contact_est_from: usize,
    /// Force-sensor contact per foot.
    pub contact_force: [Vec<bool>; 2],
    /// Commanded `(vx, vy, yaw_rate)` per tick (NaN before the first command).
    pub commanded: [Vec<f64>; 3],
    /// Achieved body-frame vx, vy and world yaw rate per tick.
    pub achieved: [Vec<f64>; 3],
    /// Flight phases from the force sensors (no foot above the contact force):
    /// `(start s, duration s, planned s)`, the planned flight being `T·(1 − LOP)` (Eq. 3.6)
    /// of the gait in force at its start (NaN if the controller reported none). Flights cut
    /// by the window's ends are left out.
    pub flights: Vec<(f64, f64, f64)>,
    /// Knee pitch torque `[left, right]`, N·m (measured; sim: applied): Figure 4.21 compares
    /// running's stance knee torque with walking's.
    pub knee_torque: [Vec<f64>; 2],
    /// Estimated minus true base velocity, world, norm, m/s (NaN without both).
    pub estimate_velocity_error: Vec<f64>,
    /// Estimated minus true base height, m (NaN without both).
    pub estimate_z_error: Vec<f64>,
    /// Where the base state came from.
    pub base_source: Option<BaseSource>,
    /// Robot mass used for CoT, kg.
    pub mass: f64,
}

/// Computes every series of the report.
pub fn analyze(run: &Run, model: &Model, o: &Options) -> Result<Report, AnalysisError> {
    let ankle: Vec<usize> = artemis_joints::JOINT_NAMES
        .iter()
        .enumerate()
        .filter(|(_, n)| n.contains("ankle"))
        .map(|(i, _)| i)
        .collect();
    let mut jmap = [0usize; N_JOINTS];
    for (i, n) in artemis_joints::JOINT_NAMES.iter().enumerate() {
        jmap[i] = model
            .joint_index(n)
            .ok_or_else(|| AnalysisError::MissingJoint(n.to_string()))?;
    }
    let frame = |name: &'static str, why| {
        model
            .frame_index(name)
            .ok_or(AnalysisError::MissingFrame(name, why))
    };
    let soles = [
        frame("left_sole", "Froude")?,
        frame("right_sole", "Froude")?,
    ];
    // Hip height: the hip pitch axes (bodies of the hip pitch joints).
    let hips = [
        jmap[artemis_joints::joint_index("left_hip_pitch").unwrap_or(2)] + 1,
        jmap[artemis_joints::joint_index("right_hip_pitch").unwrap_or(7)] + 1,
    ];
    let knees = [
        artemis_joints::joint_index("left_knee_pitch").unwrap_or(3),
        artemis_joints::joint_index("right_knee_pitch").unwrap_or(8),
    ];
    let mut data = Data::new(model);
    let mut q = model.neutral();
    let mut r = Report {
        mass: model.total_mass,
        base_source: Some(run.base_source),
        ..Report::default()
    };
    let n = run.ticks.len();
    let mut est = [Vec::with_capacity(n), Vec::with_capacity(n)];
    let mut any_est = false;
    let (mut pd_abs, mut applied_abs) = (0.0, 0.0);
    for tk in &run.ticks {
        r.t.push(tk.t);
        r.pgm
            .push(metrics::pgm(&tk.tau, &ankle).unwrap_or(f64::NAN));
        r.power
            .push(metrics::mechanical_power(&tk.tau, &tk.dq, o.signed_power));
        let b = tk.base.unwrap_or(Base {
            quat: [0.0, 0.0, 0.0, 1.0],
            ..Base::default()
        });
        r.base_position
            .push(tk.base.map_or([f64::NAN; 3], |b| b.position));
        let rot = quat_xyzw_to_matrix(b.quat);
        let v_world = rot * Vector3::from(b.lin_vel);
        let w_world = rot * Vector3::from(b.ang_vel);
        let speed = v_world.x.hypot(v_world.y);
        r.speed.push(speed);
        r.cot.push(
            metrics::cot(r.power[r.power.len() - 1], model.total_mass, speed, o.v_min)
                .unwrap_or(f64::NAN),
        );
        q[..3].copy_from_slice(&b.position);
        q[3..7].copy_from_slice(&b.quat);
        for (i, &m) in jmap.iter().enumerate() {
            q[7 + m] = if tk.q[i].is_finite() { tk.q[i] } else { 0.0 };
        }
        frames_forward_kinematics(model, &mut data, &q);
        let sole_z = data.o_mf[soles[0]].t.z.min(data.o_mf[soles[1]].t.z);
        let hip_z = 0.5 * (data.o_mi[hips[0]].t.z + data.o_mi[hips[1]].t.z);
        let h = hip_z - sole_z;
        r.hip_height.push(h);
        r.froude.push(metrics::froude(speed, h).unwrap_or(f64::NAN));
        let com = center_of_mass(model, &mut data, &q);
        r.com_z.push(com.z);
        let (exy, ez) = tk.com_target.map_or((f64::NAN, f64::NAN), |c| {
            ((com.x - c[0]).hypot(com.y - c[1]), com.z - c[2])
        });
        r.com_error_xy.push(exy);
        r.com_error_z.push(ez);
        if let (Some(_), Some((ff, applied))) = (tk.com_target, tk.torques) {
            for (f, a) in ff.iter().zip(&applied) {
                if f.is_finite() && a.is_finite() {
                    pd_abs += (a - f).abs();
                    applied_abs += a.abs();
                }
            }
        }
        for f in 0..2 {
            r.contact_force[f].push(tk.foot_force[f] > o.contact_force);
            est[f].push(tk.contact.is_some_and(|c| c[f]));
        }
        if !any_est && tk.contact.is_some() {
            r.contact_est_from = r.contact_force[0].len() - 1;
        }
        any_est |= tk.contact.is_some();
        let c = tk.command.unwrap_or([f64::NAN; 3]);
        for (series, value) in r.commanded.iter_mut().zip(c) {
            series.push(value);
        }
        let (ev, ez) = tk.estimate.map_or((f64::NAN, f64::NAN), |e| {
            let ve = quat_xyzw_to_matrix(e.quat) * Vector3::from(e.lin_vel);
            ((ve - v_world).norm(), e.position[2] - b.position[2])
        });
        r.estimate_velocity_error.push(ev);
        for (series, &k) in r.knee_torque.iter_mut().zip(&knees) {
            series.push(tk.tau[k]);
        }
        r.estimate_z_error.push(ez);
        r.achieved[0].push(b.lin_vel[0]);
        r.achieved[1].push(b.lin_vel[1]);
        r.achieved[2].push(w_world.z);
    }
    if any_est {
        r.contact_est = Some(est);
    }
    let airborne: Vec<bool> = (0..n)
        .map(|i| !r.contact_force[0][i] && !r.contact_force[1][i])
        .collect();
    let first_t = r.t.first().copied().unwrap_or(0.0);
    let last_t = r.t.last().copied().unwrap_or(0.0);
    for (a, b) in metrics::intervals(&r.t, &airborne) {
        if a <= first_t || b >= last_t {
            continue;
        }
        let i = r.t.partition_point(|&t| t < a).min(n.saturating_sub(1));
        let planned = run.ticks[i]
            .gait
            .map_or(f64::NAN, |[lop, t]| t * (1.0 - lop));
        r.flights.push((a, b - a, planned));
    }
    r.feedforward_share = (applied_abs > 0.0).then(|| 1.0 - pd_abs / applied_abs);
    r.wbc_solve_time = run.wbc_solves.iter().map(|s| s.1).collect();
    r.wbc_iterations = run.wbc_solves.iter().map(|s| s.2).collect();
    r.plan_time = run.wbc_solves.iter().map(|s| s.3).collect();
    r.com_vz = metrics::derivative(&r.t, &r.com_z);
    r.cot_window = metrics::windowed_cot(
        &r.t,
        &r.power,
        &r.speed,
        model.total_mass,
        o.cot_window,
        o.v_min,
    )
    .into_iter()
    .map(|x| x.unwrap_or(f64::NAN))
    .collect();
    r.pgm_histogram = metrics::histogram(r.pgm.iter().copied(), o.pgm_bins, 0.0, 1.0);
    r.pgm_mean = metrics::mean(r.pgm.iter().copied());
    r.pgm_run = metrics::pgm_run(run.ticks.iter().map(|t| &t.tau[..]), &ankle);
    Ok(r)
}

fn stats(x: &[f64]) -> (Option<f64>, f64, f64) {
    let f = x.iter().copied().filter(|v| v.is_finite());
    let (mn, mx) = f
        .clone()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    (metrics::mean(f), mn, mx)
}

fn fmt(v: Option<f64>) -> String {
    v.map_or("-".into(), |v| format!("{v:.4}"))
}

/// Where the base went over the analysed span (the ground truth in a sim log, else the
/// estimate): how far a blind walk got, and whether it went down.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Travel {
    /// First and last base position, m.
    pub start: [f64; 3],
    pub end: [f64; 3],
    /// Largest |y|, m.
    pub widest_y: f64,
    /// Lowest base z, m.
    pub lowest_z: f64,
}

impl Report {
    /// Base travel over the span, or `None` without base positions.
    pub fn travel(&self) -> Option<Travel> {
        let mut p = self
            .base_position
            .iter()
            .filter(|p| p.iter().all(|x| x.is_finite()));
        let start = *p.next()?;
        let mut t = Travel {
            start,
            end: start,
            widest_y: start[1].abs(),
            lowest_z: start[2],
        };
        for x in p {
            t.end = *x;
            t.widest_y = t.widest_y.max(x[1].abs());
            t.lowest_z = t.lowest_z.min(x[2]);
        }
        Some(t)
    }

    /// Duration covered, s.
    pub fn duration(&self) -> f64 {
        match (self.t.first(), self.t.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }

    /// The summary table printed by the CLI.
    pub fn table(&self) -> String {
        let mut s = String::new();
        s += &format!(
            "ticks {}   robot time {:.3} s   base from {:?}   mass {:.2} kg\n",
            self.t.len(),
            self.duration(),
            self.base_source.unwrap_or(BaseSource::None),
            self.mass
        );
        s += &format!(
            "{:<34} {:>10} {:>10} {:>10}\n",
            "measure", "mean", "min", "max"
        );
        let mut row = |name: &str, x: &[f64]| {
            let (m, mn, mx) = stats(x);
            let g = |v: f64| {
                if v.is_finite() {
                    format!("{v:.4}")
                } else {
                    "-".into()
                }
            };
            s += &format!("{:<34} {:>10} {:>10} {:>10}\n", name, fmt(m), g(mn), g(mx));
        };
        row("PGM, Eq. 4.1 (per tick)", &self.pgm);
        row("joint mechanical power [W]", &self.power);
        row("horizontal speed [m/s]", &self.speed);
        row("CoT, Eq. 4.2 (raw)", &self.cot);
        row("CoT, Eq. 4.2 (5 s window)", &self.cot_window);
        row("hip height above sole [m]", &self.hip_height);
        row("Froude number, Eq. 4.3", &self.froude);
        row("CoM z [m]", &self.com_z);
        row("CoM z velocity [m/s]", &self.com_vz);
        row("CoM - WBC target, horizontal [m]", &self.com_error_xy);
        row("CoM - WBC target, vertical [m]", &self.com_error_z);
        row(
            "estimate - truth, velocity [m/s]",
            &self.estimate_velocity_error,
        );
        row("estimate - truth, base z [m]", &self.estimate_z_error);
        row("left knee pitch torque [N m]", &self.knee_torque[0]);
        row("right knee pitch torque [N m]", &self.knee_torque[1]);
        for (k, name) in ["vx [m/s]", "vy [m/s]", "yaw rate [rad/s]"]
            .iter()
            .enumerate()
        {
            row(&format!("commanded {name}"), &self.commanded[k]);
            row(&format!("achieved {name}"), &self.achieved[k]);
            let err: Vec<f64> = self.commanded[k]
                .iter()
                .zip(&self.achieved[k])
                .map(|(c, a)| a - c)
                .collect();
            row(&format!("achieved - commanded {name}"), &err);
        }
        if let Some(t) = self.travel() {
            s += &format!(
                "base travel: x {:.3} -> {:.3} m, y {:.3} -> {:.3} m (widest |y| {:.3} m), lowest base z {:.3} m\n",
                t.start[0], t.end[0], t.start[1], t.end[1], t.widest_y, t.lowest_z
            );
        }
        s += &format!(
            "PGM over the whole run (RMS over time and joints): {}\n",
            fmt(self.pgm_run)
        );
        if !self.wbc_solve_time.is_empty() {
            let q = |v: &[f64], p: f64| {
                let mut v = v.to_vec();
                v.sort_by(f64::total_cmp);
                v[((v.len() - 1) as f64 * p).round() as usize]
            };
            let it: Vec<f64> = self.wbc_iterations.iter().map(|&i| i as f64).collect();
            s += &format!(
                "whole-body QP: {} solves, solve time median {:.0} us, p99 {:.0} us, max {:.0} us; iterations median {:.0}, max {:.0}\n",
                self.wbc_solve_time.len(),
                1e6 * q(&self.wbc_solve_time, 0.5),
                1e6 * q(&self.wbc_solve_time, 0.99),
                1e6 * q(&self.wbc_solve_time, 1.0),
                q(&it, 0.5),
                q(&it, 1.0)
            );
            s += &format!(
                "500 Hz step (estimation, model quantities, QP): median {:.0} us, p99 {:.0} us, max {:.0} us\n",
                1e6 * q(&self.plan_time, 0.5),
                1e6 * q(&self.plan_time, 0.99),
                1e6 * q(&self.plan_time, 1.0)
            );
        }
        let wbc_ticks = self.com_error_xy.iter().filter(|x| x.is_finite()).count();
        s += &format!(
            "whole-body control: {} ticks with a CoM target; feed-forward share of the applied torque {}\n",
            wbc_ticks,
            self.feedforward_share
                .map_or("-".into(), |f| format!("{:.1} %", 100.0 * f))
        );
        if !self.flights.is_empty() {
            let d: Vec<f64> = self.flights.iter().map(|f| f.1).collect();
            let p: Vec<f64> = self.flights.iter().map(|f| f.2).collect();
            let (dm, dmin, dmax) = stats(&d);
            let (pm, _, _) = stats(&p);
            s += &format!(
                "flights (force sensors): {} , duration mean {} s (min {:.3}, max {:.3}), planned T(1 - LOP) mean {} s\n",
                self.flights.len(),
                fmt(dm),
                dmin,
                dmax,
                fmt(pm)
            );
            // The estimator through flight (Section 4.1): no contact points in the filter.
            let (air, ground): (Vec<usize>, Vec<usize>) = (0..self.t.len())
                .filter(|&i| self.estimate_velocity_error[i].is_finite())
                .partition(|&i| !self.contact_force[0][i] && !self.contact_force[1][i]);
            let rms = |ix: &[usize]| {
                (!ix.is_empty()).then(|| {
                    (ix.iter()
                        .map(|&i| self.estimate_velocity_error[i].powi(2))
                        .sum::<f64>()
                        / ix.len() as f64)
                        .sqrt()
                })
            };
            s += &format!(
                "estimator velocity error RMS: in flight {} m/s, in contact {} m/s\n",
                fmt(rms(&air)),
                fmt(rms(&ground))
            );
        }
        let hist: Vec<String> = self.pgm_histogram.iter().map(|c| c.to_string()).collect();
        s += &format!(
            "PGM histogram over [0, 1], {} bins: {}\n",
            hist.len(),
            hist.join(" ")
        );
        for (src, c, from) in [
            (
                "estimated",
                self.contact_est.as_ref(),
                self.contact_est_from,
            ),
            ("force sensors", Some(&self.contact_force), 0),
        ] {
            let Some(c) = c else {
                s += &format!("contact ({src}): not logged\n");
                continue;
            };
            // From the series' first sample: no "flight" before the first estimate.
            let (t, c) = (&self.t[from..], [&c[0][from..], &c[1][from..]]);
            let frac = |v: &[bool]| v.iter().filter(|&&b| b).count() as f64 / v.len().max(1) as f64;
            let flight: Vec<bool> = c[0].iter().zip(c[1]).map(|(l, r)| !l && !r).collect();
            let phases = metrics::intervals(t, &flight);
            let longest = phases.iter().map(|(a, b)| b - a).fold(0.0, f64::max);
            s += &format!(
                "contact ({src}): left {:.1} %, right {:.1} %, flight phases {} (longest {:.3} s), left touch-downs {}, right touch-downs {}\n",
                100.0 * frac(c[0]),
                100.0 * frac(c[1]),
                phases.len(),
                longest,
                metrics::intervals(t, c[0]).len(),
                metrics::intervals(t, c[1]).len()
            );
        }
        s
    }

    /// Every per-tick series as CSV (header line first).
    pub fn csv(&self) -> String {
        let mut s = String::from(
            "t,pgm,power,speed,cot,cot_window,hip_height,froude,com_z,com_vz,com_error_xy,com_error_z,contact_est_left,contact_est_right,contact_force_left,contact_force_right,cmd_vx,cmd_vy,cmd_yaw_rate,vx,vy,yaw_rate\n",
        );
        for i in 0..self.t.len() {
            let est = |f: usize| {
                self.contact_est
                    .as_ref()
                    .filter(|_| i >= self.contact_est_from)
                    .map_or("".into(), |c| (c[f][i] as u8).to_string())
            };
            s += &format!(
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
                self.t[i],
                self.pgm[i],
                self.power[i],
                self.speed[i],
                self.cot[i],
                self.cot_window[i],
                self.hip_height[i],
                self.froude[i],
                self.com_z[i],
                self.com_vz[i],
                self.com_error_xy[i],
                self.com_error_z[i],
                est(0),
                est(1),
                self.contact_force[0][i] as u8,
                self.contact_force[1][i] as u8,
                self.commanded[0][i],
                self.commanded[1][i],
                self.commanded[2][i],
                self.achieved[0][i],
                self.achieved[1][i],
                self.achieved[2][i]
            );
        }
        s
    }
}
