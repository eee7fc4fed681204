//! Issue 7 evaluation of `artemis-estimation` against MuJoCo ground truth.
//!
//! The sim and the STAND controller (`artemis-control`, with its state estimator) run in one process, one
//! 1 ms physics step per control tick, so a run is deterministic (the lockstep sim's
//! semantics without the processes). Scripted motion: settle in STAND (0–2 s), squat
//! ±0.2 rad of knee at 0.5 Hz with feet flat (2–8 s), sway fore–aft ±0.015 rad of ankle
//! pitch at 0.2 Hz (8–14 s), stand still (14 s–end), pushed at the base (`body`) while
//! standing: forward (+x) at 15 s and backward at 17 s ([`Options::push_force`] for [`Options::push_duration`],
//! through `artemis_sim::push`, the code the sim process runs for `artemis/sim_push`).
//!
//! True contact of a point: its MuJoCo touch sensor reads more than [`TRUE_CONTACT_N`].
#![allow(clippy::needless_range_loop)]

use std::fmt::Write as _;
use std::path::PathBuf;

use artemis_control::{
    Controller, ControllerConfig, EstimatorSensors, FsmInputs, JointCommandOut, TickInputs,
};
use artemis_estimation::FusionPolicy;
use artemis_estimation::lie::{quat_xyzw_to_matrix, roll_pitch_yaw};
use artemis_joints::{N_JOINTS, joint_index};
use artemis_msgs::{CommandMode, ImuSample, JointState, SimGroundTruth};
use artemis_sim::MujocoSim;
use artemis_sim::drive::DriveTargets;
use artemis_sim::imu_noise::{Cv7Noise, Cv7NoiseParams};
use artemis_sim::push::Pusher;

/// Start times and directions of the pushes while standing, s and world unit vectors. Fore–aft
/// only: the STAND controller does not balance, and a lateral 30 N × 0.1 s push tips it over
/// about 1.5 s later, as do 40 N × 0.15 s or 50 N × 0.1 s fore–aft.
pub const PUSHES: [(f64, [f64; 3]); 2] = [(15.0, [1.0, 0.0, 0.0]), (17.0, [-1.0, 0.0, 0.0])];
/// Each push is scored from its start for this long (the push and the recovery), s.
pub const PUSH_WINDOW_S: f64 = 1.5;

/// Touch-sensor force above which a point is truly in contact, N.
pub const TRUE_CONTACT_N: f64 = 1.0;
/// Errors are scored after this time, s (the STAND ramp's first moments).
pub const SCORE_FROM_S: f64 = 0.5;

/// Run options.
#[derive(Debug, Clone)]
pub struct Options {
    /// Simulated time, s.
    pub duration: f64,
    /// Add CV7 IMU noise (bias, white noise, attitude error) with this seed.
    pub imu_noise_seed: Option<u64>,
    /// Override the contact fusion policy of `config/estimation.toml`.
    pub policy: Option<FusionPolicy>,
    /// Write a per-tick CSV here.
    pub csv: Option<String>,
    /// Start this high above the `stand` keyframe, m (a touchdown at the start).
    pub drop_height: f64,
    /// Ankle-pitch sway amplitude of 8–14 s, rad (0.015; from ~0.03 the STAND controller,
    /// which does not balance, tips over its toes: a run full of lift-offs).
    pub sway: f64,
    /// Force of each push in [`PUSHES`], N (30; 0 = no pushes).
    pub push_force: f64,
    /// Duration of each push, s (0.1).
    pub push_duration: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            duration: 20.0,
            imu_noise_seed: None,
            policy: None,
            csv: None,
            drop_height: 0.0,
            sway: 0.015,
            push_force: 30.0,
            push_duration: 0.1,
        }
    }
}

/// What the run measured.
#[derive(Debug, Clone, Default)]
pub struct Report {
    /// Options used (as text).
    pub setup: String,
    /// Simulated seconds scored.
    pub scored_s: f64,
    /// Max |roll error|, deg.
    pub roll_max_deg: f64,
    /// Max |pitch error|, deg.
    pub pitch_max_deg: f64,
    /// RMS roll error, deg.
    pub roll_rms_deg: f64,
    /// RMS pitch error, deg.
    pub pitch_rms_deg: f64,
    /// RMS of the body-frame velocity error norm, m/s.
    pub vel_rms: f64,
    /// Max body-frame velocity error norm, m/s.
    pub vel_max: f64,
    /// RMS of the true body-frame velocity norm, m/s (for scale).
    pub true_vel_rms: f64,
    /// Position drift over the run, m (final error minus the error at scoring start).
    pub pos_drift: f64,
    /// Yaw drift, deg.
    pub yaw_drift_deg: f64,
    /// Path length of the true base, m.
    pub travelled: f64,
    /// Per-foot agreement of the estimated contact with the truth, fraction of ticks.
    pub foot_agreement: [f64; 2],
    /// Per-point agreement (left toe, left heel, right toe, right heel).
    pub point_agreement: [f64; 4],
    /// Foot-level false contact ticks (estimated contact, no true contact).
    pub false_contact_ticks: u64,
    /// Foot-level missed contact ticks.
    pub missed_contact_ticks: u64,
    /// True touchdown events (per foot) and the mean detection latency, ms.
    pub touchdowns: u64,
    /// Mean touchdown detection latency, ms (NaN without events).
    pub touchdown_latency_ms: f64,
    /// True lift-off events (per foot).
    pub liftoffs: u64,
    /// Mean lift-off detection latency, ms (NaN without events).
    pub liftoff_latency_ms: f64,
    /// False detections: episodes of estimated contact starting while the foot is in the air.
    pub false_detections: u64,
    /// Estimator errors returned (ticks).
    pub estimator_errors: u64,
    /// Pushes applied.
    pub pushes: u64,
    /// Seconds scored inside the push windows ([`PUSH_WINDOW_S`] from each push's start).
    pub push_scored_s: f64,
    /// Max |roll error| inside the push windows, deg.
    pub push_roll_max_deg: f64,
    /// Max |pitch error| inside the push windows, deg.
    pub push_pitch_max_deg: f64,
    /// RMS velocity error norm inside the push windows, m/s.
    pub push_vel_rms: f64,
    /// Largest true base speed inside the push windows, m/s (for scale).
    pub push_true_speed_max: f64,
}

impl Report {
    /// The report as a Markdown table.
    pub fn markdown(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "Setup: {}; scored {:.1} s\n", self.setup, self.scored_s);
        let _ = writeln!(s, "| quantity | value |\n|---|---|");
        let _ = writeln!(
            s,
            "| roll error, max / RMS | {:.3}° / {:.3}° |",
            self.roll_max_deg, self.roll_rms_deg
        );
        let _ = writeln!(
            s,
            "| pitch error, max / RMS | {:.3}° / {:.3}° |",
            self.pitch_max_deg, self.pitch_rms_deg
        );
        let _ = writeln!(
            s,
            "| base velocity error (body frame, norm), RMS / max | {:.4} / {:.4} m/s (true speed RMS {:.3} m/s) |",
            self.vel_rms, self.vel_max, self.true_vel_rms
        );
        let minutes = self.scored_s / 60.0;
        let per_m = |x: f64| {
            if self.travelled > 1e-3 {
                format!("{:.3}", x / self.travelled)
            } else {
                "n/a".into()
            }
        };
        let _ = writeln!(
            s,
            "| position drift | {:.4} m = {:.4} m/min = {} m per m travelled ({:.3} m travelled) |",
            self.pos_drift,
            self.pos_drift / minutes,
            per_m(self.pos_drift),
            self.travelled
        );
        let _ = writeln!(
            s,
            "| yaw drift | {:.3}° = {:.3}°/min = {}°/m |",
            self.yaw_drift_deg,
            self.yaw_drift_deg / minutes,
            per_m(self.yaw_drift_deg)
        );
        let _ = writeln!(
            s,
            "| foot contact agreement (left, right) | {:.2}%, {:.2}% |",
            100.0 * self.foot_agreement[0],
            100.0 * self.foot_agreement[1]
        );
        let _ = writeln!(
            s,
            "| point contact agreement (LT, LH, RT, RH) | {:.2}%, {:.2}%, {:.2}%, {:.2}% |",
            100.0 * self.point_agreement[0],
            100.0 * self.point_agreement[1],
            100.0 * self.point_agreement[2],
            100.0 * self.point_agreement[3]
        );
        let _ = writeln!(
            s,
            "| foot-level false / missed contact ticks | {} / {} |",
            self.false_contact_ticks, self.missed_contact_ticks
        );
        let lat = if self.touchdowns == 0 {
            "n/a".to_string()
        } else {
            format!("{:.1} ms", self.touchdown_latency_ms)
        };
        let _ = writeln!(
            s,
            "| touchdowns, mean detection latency | {}, {} |",
            self.touchdowns, lat
        );
        let lat = if self.liftoffs == 0 {
            "n/a".to_string()
        } else {
            format!("{:.1} ms", self.liftoff_latency_ms)
        };
        let _ = writeln!(
            s,
            "| lift-offs, mean detection latency | {}, {} |",
            self.liftoffs, lat
        );
        let _ = writeln!(
            s,
            "| false detections (contact episodes starting in the air) | {} |",
            self.false_detections
        );
        let _ = writeln!(s, "| estimator errors | {} |", self.estimator_errors);
        if self.pushes > 0 {
            let _ = writeln!(
                s,
                "| while pushed ({} pushes, {:.1} s scored): roll / pitch max, velocity RMS | {:.3}° / {:.3}°, {:.4} m/s (true speed max {:.3} m/s) |",
                self.pushes,
                self.push_scored_s,
                self.push_roll_max_deg,
                self.push_pitch_max_deg,
                self.push_vel_rms,
                self.push_true_speed_max
            );
        }
        s
    }
}

fn repo(p: &str) -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../..")).join(p)
}

/// Joint offsets of the scripted motion at time `t`, added to the STAND posture.
fn script(t: f64, sway: f64, dq: &mut [f64; N_JOINTS]) {
    let two_pi = std::f64::consts::TAU;
    *dq = [0.0; N_JOINTS];
    let (knee, ankle) = if (2.0..8.0).contains(&t) {
        let d = 0.2 * (1.0 - (two_pi * 0.5 * (t - 2.0)).cos()) * 0.5;
        (d, 0.0)
    } else if (8.0..14.0).contains(&t) {
        (0.0, sway * (two_pi * 0.2 * (t - 8.0)).sin())
    } else {
        (0.0, 0.0)
    };
    for side in ["left", "right"] {
        let k = joint_index(&format!("{side}_knee_pitch")).unwrap();
        let h = joint_index(&format!("{side}_hip_pitch")).unwrap();
        let a = joint_index(&format!("{side}_ankle_pitch")).unwrap();
        // Feet stay parallel to the trunk's pitch: hip + knee + ankle unchanged.
        dq[k] = knee;
        dq[h] = -0.5 * knee;
        dq[a] = -0.5 * knee + ankle;
    }
}

/// Runs the scripted motion and scores the estimate.
pub fn run(o: &Options) -> Result<Report, String> {
    let mut sim = MujocoSim::load(&repo("models/artemis.xml")).map_err(|e| e.to_string())?;
    sim.reset_to_keyframe("stand").map_err(|e| e.to_string())?;
    if o.drop_height > 0.0 {
        let (mut q, mut dq) = ([0.0; N_JOINTS], [0.0; N_JOINTS]);
        sim.joints(&mut q, &mut dq);
        let mut gt0 = SimGroundTruth::default();
        sim.fill_ground_truth(&mut gt0);
        sim.set_initial(&q, gt0.base_position[2] + o.drop_height);
    }
    let mut ctrl_cfg =
        ControllerConfig::from_file(repo("config/controller.toml")).map_err(|e| e.to_string())?;
    // The evaluation scripts motions on top of STAND's posture; BALANCE would fight them.
    ctrl_cfg.balance.auto = false;
    let load = || {
        artemis_model::Model::load(
            repo("models/artemis.urdf"),
            repo("models/artemis-actuators.toml"),
        )
        .map_err(|e| e.to_string())
    };
    let est_cfg = ctrl_cfg
        .estimation
        .as_mut()
        .ok_or("config/controller.toml has no `estimation` key")?;
    if let Some(p) = o.policy {
        est_cfg.contact.policy = p;
    }
    let policy = est_cfg.contact.policy;
    let mut controller = Controller::new(load()?, ctrl_cfg).map_err(|e| e.to_string())?;
    let dt = sim.timestep();
    let mut noise = o
        .imu_noise_seed
        .map(|seed| Cv7Noise::new(Cv7NoiseParams::default(), dt, seed));

    let mut js = JointState::default();
    let mut imu = ImuSample::default();
    let mut gt = SimGroundTruth::default();
    let mut out = JointCommandOut::default();
    let mut tau = [0.0; N_JOINTS];
    let mut offsets = [0.0; N_JOINTS];
    let mut csv = String::new();
    if o.csv.is_some() {
        csv.push_str("t,roll_err_deg,pitch_err_deg,yaw_err_deg,vx_err,vy_err,vz_err,vx_true,vy_true,vz_true,pos_err,contact_lt,contact_lh,contact_rt,contact_rh,true_lt,true_lh,true_rt,true_rh,fn_lt,fn_lh,fn_rt,fn_rh\n");
    }

    let mut r = Report {
        setup: format!(
            "{} s stand/squat/sway ±{} rad{}, pushes {} N × {} s, IMU noise {}, policy {:?}",
            o.duration,
            o.sway,
            if o.drop_height > 0.0 {
                format!(" after a {} m drop", o.drop_height)
            } else {
                String::new()
            },
            o.push_force,
            o.push_duration,
            o.imu_noise_seed
                .map_or("off".to_string(), |s| format!("CV7 seed {s}")),
            policy
        ),
        touchdown_latency_ms: f64::NAN,
        liftoff_latency_ms: f64::NAN,
        ..Default::default()
    };
    let (mut n, mut sr, mut sp, mut sv, mut stv) = (0u64, 0.0, 0.0, 0.0, 0.0);
    let mut foot_ok = [0u64; 2];
    let mut point_ok = [0u64; 4];
    let mut start_err: Option<([f64; 3], f64)> = None;
    let mut last_true_pos: Option<[f64; 3]> = None;
    let mut prev_true_foot = [false; 2];
    let mut nc = 0u64;
    let mut pending_td: [Option<f64>; 2] = [None; 2];
    let mut latency_sum = 0.0;
    let mut pending_lo: [Option<f64>; 2] = [None; 2];
    let mut lo_sum = 0.0;
    let mut prev_est_foot = [false; 2];
    let mut pusher = Pusher::default();
    let (mut n_push, mut sv_push) = (0u64, 0.0);
    let steps = (o.duration / dt).round() as u64;
    for k in 0..steps {
        let t = k as f64 * dt;
        if o.push_force > 0.0 {
            for (t0, dir) in PUSHES {
                if k == (t0 / dt).round() as u64 {
                    let f = dir.map(|d| d * o.push_force);
                    let p = artemis_msgs::SimPush::new("body", f, o.push_duration);
                    pusher.offer(&mut sim, &p).map_err(|e| e.to_string())?;
                    r.pushes += 1;
                }
            }
        }
        let pushed = o.push_force > 0.0
            && PUSHES
                .iter()
                .any(|(t0, _)| t >= *t0 && t < t0 + PUSH_WINDOW_S);
        sim.fill_joint_state(&mut js);
        sim.applied_torque(&mut tau);
        js.tau = tau;
        sim.fill_imu(&mut imu);
        sim.fill_ground_truth(&mut gt);
        if let Some(nz) = noise.as_mut() {
            nz.apply(&mut imu.gyro, &mut imu.accel, &mut imu.quat);
        }

        // Controller: STAND, then the script on top of its posture.
        let inputs = TickInputs {
            time: t,
            q: js.q,
            dq: js.dq,
            base_quat: imu.quat,
            fsm: FsmInputs {
                safety_ok: true,
                request: None,
                rearm: false,
                balance_ready: false,
                walk_ready: false,
                walk_stopped: false,
            },
            operator: None,
            sensors: Some(EstimatorSensors {
                tau: js.tau,
                toe_force: js.toe_force,
                heel_force: js.heel_force,
                imu_accel: imu.accel,
                imu_gyro: imu.gyro,
                imu_time_ns: imu.robot_time_ns,
            }),
        };
        // The estimate comes from the controller's own estimator (top of its tick), so this
        // also checks the wiring the controller process uses.
        controller.tick(&inputs, &mut out);
        let Some(&e) = controller.estimate() else {
            r.estimator_errors += 1;
            sim.step(&DriveTargets::default());
            pusher.after_step(&mut sim);
            continue;
        };
        script(t, o.sway, &mut offsets);
        let mut targets = DriveTargets::default();
        if out.mode == CommandMode::Command {
            for i in 0..N_JOINTS {
                let q_des = out.q_des[i] + offsets[i];
                targets.tau0[i] = out.tau_ff[i] + out.kp[i] * q_des + out.kd[i] * out.dq_des[i];
                targets.kp[i] = out.kp[i];
                targets.kd[i] = out.kd[i];
            }
        }

        // Score.
        let true_point = [
            js.toe_force[0] > TRUE_CONTACT_N,
            js.heel_force[0] > TRUE_CONTACT_N,
            js.toe_force[1] > TRUE_CONTACT_N,
            js.heel_force[1] > TRUE_CONTACT_N,
        ];
        let true_foot = [
            true_point[0] || true_point[1],
            true_point[2] || true_point[3],
        ];
        let r_true = quat_xyzw_to_matrix(gt.base_quat);
        let r_est = quat_xyzw_to_matrix(e.base_quat);
        let rpy_t = roll_pitch_yaw(&r_true);
        let rpy_e = roll_pitch_yaw(&r_est);
        let wrap = |a: f64| {
            (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
        };
        let deg = 180.0 / std::f64::consts::PI;
        let er = wrap(rpy_e[0] - rpy_t[0]) * deg;
        let ep = wrap(rpy_e[1] - rpy_t[1]) * deg;
        let ey = wrap(rpy_e[2] - rpy_t[2]) * deg;
        let ev: [f64; 3] = core::array::from_fn(|i| e.base_lin_vel[i] - gt.base_lin_vel[i]);
        let evn = ev.iter().map(|x| x * x).sum::<f64>().sqrt();
        let tvn = gt.base_lin_vel.iter().map(|x| x * x).sum::<f64>();
        let epos: [f64; 3] = core::array::from_fn(|i| e.base_position[i] - gt.base_position[i]);
        if t >= SCORE_FROM_S {
            n += 1;
            r.roll_max_deg = r.roll_max_deg.max(er.abs());
            r.pitch_max_deg = r.pitch_max_deg.max(ep.abs());
            sr += er * er;
            sp += ep * ep;
            sv += evn * evn;
            stv += tvn;
            r.vel_max = r.vel_max.max(evn);
            let (p0, y0) = *start_err.get_or_insert((epos, ey));
            r.pos_drift = (0..3)
                .map(|i| (epos[i] - p0[i]).powi(2))
                .sum::<f64>()
                .sqrt();
            r.yaw_drift_deg = ey - y0;
            if let Some(lp) = last_true_pos {
                r.travelled += (0..3)
                    .map(|i| (gt.base_position[i] - lp[i]).powi(2))
                    .sum::<f64>()
                    .sqrt();
            }
            last_true_pos = Some(gt.base_position);
        }
        if pushed {
            n_push += 1;
            r.push_roll_max_deg = r.push_roll_max_deg.max(er.abs());
            r.push_pitch_max_deg = r.push_pitch_max_deg.max(ep.abs());
            sv_push += evn * evn;
            r.push_true_speed_max = r.push_true_speed_max.max(tvn.sqrt());
        }
        // Contacts are scored from the first tick (the estimator starts with no contact).
        nc += 1;
        for f in 0..2 {
            if e.contact.foot_contact[f] == true_foot[f] {
                foot_ok[f] += 1;
            } else if e.contact.foot_contact[f] {
                r.false_contact_ticks += 1;
            } else {
                r.missed_contact_ticks += 1;
            }
            if true_foot[f] && !prev_true_foot[f] {
                r.touchdowns += 1;
                pending_td[f] = Some(t);
            }
            if let Some(t0) = pending_td[f]
                && e.contact.foot_contact[f]
            {
                latency_sum += t - t0;
                pending_td[f] = None;
            }
            if !true_foot[f] && prev_true_foot[f] {
                r.liftoffs += 1;
                pending_lo[f] = Some(t);
            }
            if let Some(t0) = pending_lo[f]
                && !e.contact.foot_contact[f]
            {
                lo_sum += t - t0;
                pending_lo[f] = None;
            }
            if e.contact.foot_contact[f] && !prev_est_foot[f] && !true_foot[f] {
                r.false_detections += 1;
            }
        }
        prev_est_foot = e.contact.foot_contact;
        for i in 0..4 {
            point_ok[i] += (e.contact.point_contact[i] == true_point[i]) as u64;
        }
        prev_true_foot = true_foot;
        if o.csv.is_some() && k % 10 == 0 {
            let c = |b: bool| b as u8;
            let _ = writeln!(
                csv,
                "{t:.3},{er:.5},{ep:.5},{ey:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{},{},{},{},{},{},{},{},{:.1},{:.1},{:.1},{:.1}",
                ev[0],
                ev[1],
                ev[2],
                gt.base_lin_vel[0],
                gt.base_lin_vel[1],
                gt.base_lin_vel[2],
                epos.iter().map(|x| x * x).sum::<f64>().sqrt(),
                c(e.contact.point_contact[0]),
                c(e.contact.point_contact[1]),
                c(e.contact.point_contact[2]),
                c(e.contact.point_contact[3]),
                c(true_point[0]),
                c(true_point[1]),
                c(true_point[2]),
                c(true_point[3]),
                e.contact.residual_normal_force[0],
                e.contact.residual_normal_force[1],
                e.contact.residual_normal_force[2],
                e.contact.residual_normal_force[3],
            );
        }
        sim.step(&targets);
        pusher.after_step(&mut sim);
    }
    r.push_scored_s = n_push as f64 * dt;
    r.push_vel_rms = (sv_push / n_push.max(1) as f64).sqrt();
    let nf = n.max(1) as f64;
    r.scored_s = n as f64 * dt;
    r.roll_rms_deg = (sr / nf).sqrt();
    r.pitch_rms_deg = (sp / nf).sqrt();
    r.vel_rms = (sv / nf).sqrt();
    r.true_vel_rms = (stv / nf).sqrt();
    r.foot_agreement = foot_ok.map(|x| x as f64 / nc.max(1) as f64);
    r.point_agreement = point_ok.map(|x| x as f64 / nc.max(1) as f64);
    let detected = r.touchdowns - pending_td.iter().filter(|p| p.is_some()).count() as u64;
    if detected > 0 {
        r.touchdown_latency_ms = 1e3 * latency_sum / detected as f64;
    }
    let detected = r.liftoffs - pending_lo.iter().filter(|p| p.is_some()).count() as u64;
    if detected > 0 {
        r.liftoff_latency_ms = 1e3 * lo_sum / detected as f64;
    }
    if let Some(path) = &o.csv {
        std::fs::write(path, csv).map_err(|e| format!("cannot write {path}: {e}"))?;
    }
    Ok(r)
}
