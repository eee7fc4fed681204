//! The analysis on synthetic logs written with the logger's own writer: known inputs give the
//! known PGM, CoT and Froude number.
#![allow(clippy::field_reassign_with_default)]

use artemis_log::read::read_file;
use artemis_log::{LogWriter, WriterOptions};
use artemis_log_analysis::{BaseSource, Options, analyze, extract};
use artemis_msgs::{
    ControllerStatus, JointState, N_JOINTS, OperatorCommand, SetpointField, SimGroundTruth,
};
use std::collections::BTreeMap;
use std::path::Path;

/// A scratch file named after `name`, removed when the test ends.
fn tmp(name: &str) -> tempfile::TempPath {
    tempfile::Builder::new()
        .prefix("artemis-analysis-test-")
        .suffix(&format!("-{name}"))
        .tempfile()
        .unwrap()
        .into_temp_path()
}

struct Synth {
    tau: [f64; N_JOINTS],
    dq: [f64; N_JOINTS],
    v_body: [f64; 3],
    yaw: f64,
    seconds: u64,
    contact: Option<fn(u64) -> [u8; 2]>,
    /// First tick with a controller status (the controller started after the sim).
    status_from: u64,
}

/// 1 kHz of joint states and ground truth; the base moves at `v_body` (body frame) with a
/// constant heading `yaw`.
fn write(path: &Path, s: &Synth) {
    let mut w =
        LogWriter::create(path, &WriterOptions::default(), None, 0, BTreeMap::new()).unwrap();
    let quat = [0.0, 0.0, (s.yaw / 2.0).sin(), (s.yaw / 2.0).cos()];
    for k in 1..=s.seconds * 1000 {
        let stamp = 5_000_000_000 + k * 1_000_000;
        let t = k as f64 * 1e-3;
        let mut g = SimGroundTruth::default();
        g.header.seq = k;
        g.header.stamp_ns = stamp;
        let vw = [
            s.v_body[0] * s.yaw.cos() - s.v_body[1] * s.yaw.sin(),
            s.v_body[0] * s.yaw.sin() + s.v_body[1] * s.yaw.cos(),
        ];
        g.base_position = [vw[0] * t, vw[1] * t, 1.0];
        g.base_quat = quat;
        g.base_lin_vel = s.v_body;
        w.sim_ground_truth(&g).unwrap();
        if let Some(c) = s.contact.filter(|_| k >= s.status_from) {
            let mut cs = ControllerStatus::default();
            cs.header.seq = k;
            cs.header.stamp_ns = stamp;
            cs.tick = k;
            cs.contact = c(k);
            w.controller_status(&cs).unwrap();
        }
        let mut j = JointState::default();
        j.header.seq = k;
        j.header.stamp_ns = stamp;
        j.robot_time_ns = k * 1_000_000;
        j.tau = s.tau;
        j.dq = s.dq;
        w.joint_state(&j).unwrap();
        if k % 100 == 1 {
            let mut o = OperatorCommand::default();
            o.header.seq = k / 100 + 1;
            o.header.stamp_ns = stamp;
            o.set(SetpointField::Vx, 0.5);
            w.operator_command(&o).unwrap();
        }
    }
    let sum = w.summary();
    w.finish(&sum).unwrap();
}

#[test]
fn constant_torques_give_the_known_pgm() {
    let mut tau = [12.0; N_JOINTS];
    let ankles: Vec<usize> = artemis_joints::JOINT_NAMES
        .iter()
        .enumerate()
        .filter(|(_, n)| n.contains("ankle"))
        .map(|(i, _)| i)
        .collect();
    assert_eq!(ankles.len(), 2);
    for &a in &ankles {
        tau[a] = 3.0;
    }
    let p = tmp("pgm.mcap");
    write(
        &p,
        &Synth {
            tau,
            dq: [0.0; N_JOINTS],
            v_body: [0.0; 3],
            yaw: 0.0,
            seconds: 2,
            contact: None,
            status_from: 0,
        },
    );
    let log = read_file(&p).unwrap();
    let run = extract(&log).unwrap();
    assert_eq!(run.ticks.len(), 2000);
    assert_eq!(run.base_source, BaseSource::GroundTruth);
    let model = artemis_model::load_default().unwrap();
    let r = analyze(&run, &model, &Options::default()).unwrap();
    // Eq. 4.1: RMS(ankle) = 3, RMS(all) = sqrt((18·144 + 2·9) / 20).
    let want = 1.0 - 3.0 / ((18.0 * 144.0 + 2.0 * 9.0) / 20.0f64).sqrt();
    assert!(r.pgm.iter().all(|x| (x - want).abs() < 1e-12));
    assert!((r.pgm_mean.unwrap() - want).abs() < 1e-12);
    assert!((r.pgm_run.unwrap() - want).abs() < 1e-12);
    // All 2000 ticks land in the bin of `want`.
    let bin = (want * r.pgm_histogram.len() as f64) as usize;
    assert_eq!(r.pgm_histogram[bin], 2000);
    // Standing still: CoT and Froude undefined / zero.
    assert!(r.cot.iter().all(|c| c.is_nan()));
    assert!(r.froude.iter().all(|f| *f == 0.0));
    assert!(r.table().contains("PGM"));
}

#[test]
fn constant_velocity_with_known_power_gives_the_known_cot_and_froude() {
    // Every joint: 5 N·m at 2 rad/s (half of them negative work) → |P| = 20 · 10 W = 200 W.
    let tau = [5.0; N_JOINTS];
    let dq: [f64; N_JOINTS] = core::array::from_fn(|i| if i % 2 == 0 { 2.0 } else { -2.0 });
    let p = tmp("cot.mcap");
    let contact: fn(u64) -> [u8; 2] = |k| if (k / 250) % 2 == 0 { [1, 0] } else { [0, 1] };
    // 0.6 m/s forward and 0.8 m/s sideways in the body frame, heading 40°: 1 m/s horizontal.
    write(
        &p,
        &Synth {
            tau,
            dq,
            v_body: [0.6, 0.8, 0.0],
            yaw: 40f64.to_radians(),
            seconds: 7,
            contact: Some(contact),
            status_from: 0,
        },
    );
    let log = read_file(&p).unwrap();
    let model = artemis_model::load_default().unwrap();
    let run = extract(&log).unwrap();
    let r = analyze(&run, &model, &Options::default()).unwrap();
    let m = model.total_mass;
    assert!(m > 10.0);
    let want = 200.0 / (m * 9.81 * 1.0);
    assert!(r.power.iter().all(|p| (p - 200.0).abs() < 1e-9));
    assert!(r.speed.iter().all(|v| (v - 1.0).abs() < 1e-9));
    assert!(r.cot.iter().all(|c| (c - want).abs() < 1e-9));
    // The 5 s window is full from t = 5 s on (ticks start at 1 ms).
    let full = r.t.iter().position(|&t| t - r.t[0] >= 5.0).unwrap();
    assert!(r.cot_window[..full].iter().all(|c| c.is_nan()));
    assert!(r.cot_window[full..].iter().all(|c| (c - want).abs() < 1e-9));
    // Signed power: half the joints do negative work → P = 0.
    let signed = analyze(
        &run,
        &model,
        &Options {
            signed_power: true,
            ..Options::default()
        },
    )
    .unwrap();
    assert!(signed.power.iter().all(|p| p.abs() < 1e-9));
    // Eq. 4.3 with the FK hip height of the zero posture.
    let h = r.hip_height[0];
    assert!(h > 0.3 && h < 1.5, "hip height {h}");
    assert!(r.froude.iter().all(|f| (f - 1.0 / (9.81 * h)).abs() < 1e-9));
    // Commanded vs achieved, contact timeline from the controller's estimate.
    assert!(r.commanded[0].iter().all(|c| *c == 0.5));
    assert!(r.achieved[0].iter().all(|a| (a - 0.6).abs() < 1e-12));
    let est = r.contact_est.as_ref().unwrap();
    assert!(est[0][0] && !est[1][0]);
    // Left in contact while floor(k / 250) is even, k = 1..=7000: blocks 0, 2, …, 28.
    let left_steps = artemis_log::metrics::intervals(&r.t, &est[0]).len();
    assert_eq!(left_steps, 15);
    let right_steps = artemis_log::metrics::intervals(&r.t, &est[1]).len();
    assert_eq!(right_steps, 14);
    // CoM height is constant for a rigid posture at constant base height.
    let z0 = r.com_z[0];
    assert!(r.com_z.iter().all(|z| (z - z0).abs() < 1e-9));
    assert!(r.com_vz.iter().all(|v| v.abs() < 1e-6));
    assert!(r.csv().lines().count() == r.t.len() + 1);
    // Base travel: from v_world · 1 ms to v_world · 7 s, at z = 1 m.
    let (s40, c40) = 40f64.to_radians().sin_cos();
    let vw = [0.6 * c40 - 0.8 * s40, 0.6 * s40 + 0.8 * c40];
    let tr = r.travel().unwrap();
    for (k, v) in vw.iter().enumerate() {
        assert!((tr.start[k] - v * 1e-3).abs() < 1e-12, "{tr:?}");
        assert!((tr.end[k] - v * 7.0).abs() < 1e-9, "{tr:?}");
    }
    assert!((tr.widest_y - vw[1].abs() * 7.0).abs() < 1e-9, "{tr:?}");
    assert_eq!(tr.lowest_z, 1.0);
    assert!(
        r.table()
            .contains("base travel: x -0.000 -> -0.382 m, y 0.001 -> 6.990 m"),
        "{}",
        r.table()
    );

    let dir = tempfile::Builder::new()
        .prefix("artemis-analysis-plots-")
        .tempdir()
        .unwrap();
    let files = artemis_log_analysis::plot::write_all(&r, dir.path()).unwrap();
    assert_eq!(files.len(), 6);
    for f in files {
        let bytes = std::fs::read(&f).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", f.display());
        assert!(
            bytes.len() > 2000,
            "{} is {} bytes",
            f.display(),
            bytes.len()
        );
    }
}

#[test]
fn a_command_updates_only_the_velocity_fields_its_mask_sets() {
    let p = tmp("mask.mcap");
    let mut w = LogWriter::create(&p, &WriterOptions::default(), None, 0, BTreeMap::new()).unwrap();
    // (tick, fields set, values as in the message, including ones whose bit is clear)
    let ops: [(u64, &[SetpointField], [f64; 3]); 3] = [
        (100, &[SetpointField::Vx], [0.5, 9.0, 9.0]),
        (
            200,
            &[SetpointField::YawRate, SetpointField::ComHeight],
            [9.0, 9.0, 0.2],
        ),
        (300, &[SetpointField::Vy], [9.0, -0.1, 9.0]),
    ];
    for k in 1..=400u64 {
        let stamp = 1_000_000_000 + k * 1_000_000;
        if let Some((_, set, vals)) = ops.iter().find(|o| o.0 == k) {
            let mut o = OperatorCommand::default();
            o.header.seq = k;
            o.header.stamp_ns = stamp;
            (o.vx, o.vy, o.yaw_rate) = (vals[0], vals[1], vals[2]);
            for f in set.iter() {
                let v = o.value(*f);
                o.set(*f, v);
            }
            w.operator_command(&o).unwrap();
        }
        let mut j = JointState::default();
        j.header.seq = k;
        j.header.stamp_ns = stamp;
        j.robot_time_ns = k * 1_000_000;
        w.joint_state(&j).unwrap();
    }
    let sum = w.summary();
    w.finish(&sum).unwrap();
    let run = extract(&read_file(&p).unwrap()).unwrap();
    let at = |k: usize| run.ticks[k - 1].command;
    assert_eq!(at(50), None);
    assert_eq!(at(150), Some([0.5, 0.0, 0.0]));
    assert_eq!(at(250), Some([0.5, 0.0, 0.2]));
    assert_eq!(at(350), Some([0.5, -0.1, 0.2]));
}

#[test]
fn com_error_against_the_wbc_target_and_feedforward_share_are_measured() {
    use artemis_msgs::{CommandMode, JointCommand};
    let model = artemis_model::load_default().unwrap();
    // Base at (0, 0, 1), joints at zero: the true CoM is the model's.
    let mut q = model.neutral();
    q[2] = 1.0;
    let mut data = artemis_model::Data::new(&model);
    let com = artemis_model::center_of_mass(&model, &mut data, &q);
    let target = [com.x + 0.03, com.y + 0.04, com.z - 0.01];
    let path = tmp("wbc.mcap");
    let mut w =
        LogWriter::create(&path, &WriterOptions::default(), None, 0, BTreeMap::new()).unwrap();
    let tau = [10.0; N_JOINTS];
    for k in 1..=2000u64 {
        let stamp = 5_000_000_000 + k * 1_000_000;
        let mut g = SimGroundTruth::default();
        g.header.seq = k;
        g.header.stamp_ns = stamp;
        g.base_position = [0.0, 0.0, 1.0];
        g.base_quat = [0.0, 0.0, 0.0, 1.0];
        g.tau_applied = tau;
        g.applied_mode = 1;
        w.sim_ground_truth(&g).unwrap();
        // The controller runs the WBC from tick 1001 on.
        let mut cs = ControllerStatus::default();
        cs.header.seq = k;
        cs.header.stamp_ns = stamp;
        cs.tick = k;
        // The estimate agrees with ground truth here (no drift to move the target by).
        cs.base_position = [0.0, 0.0, 1.0];
        if k > 1000 {
            cs.com_target = target;
            // A QP every second tick: 200 us and 8 iterations, 400 us and 12 on every tenth.
            cs.wbc_solves = (k - 1000).div_ceil(2);
            let slow = cs.wbc_solves % 10 == 0;
            cs.wbc_solve_time_ns = if slow { 400_000 } else { 200_000 };
            cs.wbc_iterations = if slow { 12 } else { 8 };
            cs.plan_time_ns = cs.wbc_solve_time_ns + 50_000;
        }
        w.controller_status(&cs).unwrap();
        let mut c = JointCommand::default();
        c.header.seq = k;
        c.header.stamp_ns = stamp;
        c.source_seq = k;
        c.set_mode(CommandMode::Command);
        // 90 % feed-forward in the WBC part, none before.
        c.tau_ff = if k >= 1000 {
            [9.0; N_JOINTS]
        } else {
            [0.0; N_JOINTS]
        };
        w.joint_command(&c).unwrap();
        let mut j = JointState::default();
        j.header.seq = k;
        j.header.stamp_ns = stamp;
        j.robot_time_ns = k * 1_000_000;
        w.joint_state(&j).unwrap();
    }
    let sum = w.summary();
    w.finish(&sum).unwrap();
    let run = extract(&read_file(&path).unwrap()).unwrap();
    let r = analyze(&run, &model, &Options::default()).unwrap();
    let with_target: Vec<usize> = (0..r.t.len())
        .filter(|&i| r.com_error_xy[i].is_finite())
        .collect();
    assert_eq!(with_target.len(), 1000);
    for i in with_target {
        assert!(
            (r.com_error_xy[i] - 0.05).abs() < 1e-9,
            "{}",
            r.com_error_xy[i]
        );
        assert!(
            (r.com_error_z[i] - 0.01).abs() < 1e-9,
            "{}",
            r.com_error_z[i]
        );
    }
    let share = r.feedforward_share.unwrap();
    assert!((share - 0.9).abs() < 1e-12, "feed-forward share {share}");
    assert!(
        r.table()
            .contains("feed-forward share of the applied torque 90.0 %")
    );
    // One figure per solve, not per status.
    assert_eq!(r.wbc_solve_time.len(), 500);
    assert_eq!(r.wbc_iterations.iter().filter(|&&i| i == 12).count(), 50);
    let expected =
        "500 solves, solve time median 200 us, p99 400 us, max 400 us; iterations median 8, max 12";
    assert!(r.table().contains(expected), "{}", r.table());
    assert!(
        r.table().contains(
            "500 Hz step (estimation, model quantities, QP): median 250 us, p99 450 us, max 450 us"
        ),
        "{}",
        r.table()
    );
    // A window keeps its own ticks and solves: robot time 1.5-2.0 s.
    let w = run.window(1.5, 2.0);
    assert_eq!(w.ticks.len(), 501);
    assert_eq!(
        w.wbc_solves.len(),
        250,
        "a solve on every odd tick 1501..1999"
    );
    assert!(run.window(5.0, 6.0).ticks.is_empty());
    let _ = std::fs::remove_file(path);
}

#[test]
fn flights_are_timed_from_the_force_sensors_against_the_planned_flight() {
    let model = artemis_model::load_default().unwrap();
    let path = tmp("flight.mcap");
    let mut w =
        LogWriter::create(&path, &WriterOptions::default(), None, 0, BTreeMap::new()).unwrap();
    // A 0.28 s stride: one foot loaded 0.18 s, then 0.10 s with no load, alternating feet.
    // The gait reports LOP 0.7 and swing time 0.4 s: 0.12 s planned.
    for k in 1..=3000u64 {
        let stamp = 5_000_000_000 + k * 1_000_000;
        let phase = k % 280;
        let foot = ((k / 280) % 2) as usize;
        let mut g = SimGroundTruth::default();
        g.header.seq = k;
        g.header.stamp_ns = stamp;
        g.base_position = [0.0, 0.0, 1.0];
        g.base_quat = [0.0, 0.0, 0.0, 1.0];
        g.base_lin_vel = [1.0, 0.0, 0.0];
        w.sim_ground_truth(&g).unwrap();
        let mut cs = ControllerStatus::default();
        cs.header.seq = k;
        cs.header.stamp_ns = stamp;
        cs.tick = k;
        cs.gait_lift_off = 0.7;
        cs.gait_swing_time = 0.4;
        // The estimate: 0.1 m/s off in flight, exact in contact.
        cs.base_position = [0.0, 0.0, 1.0];
        cs.base_quat = [0.0, 0.0, 0.0, 1.0];
        cs.base_lin_vel = [if phase >= 180 { 1.1 } else { 1.0 }, 0.0, 0.0];
        w.controller_status(&cs).unwrap();
        let mut j = JointState::default();
        j.header.seq = k;
        j.header.stamp_ns = stamp;
        j.robot_time_ns = k * 1_000_000;
        if phase < 180 {
            j.toe_force[foot] = 300.0;
            j.heel_force[foot] = 100.0;
        }
        w.joint_state(&j).unwrap();
    }
    let sum = w.summary();
    w.finish(&sum).unwrap();
    let run = extract(&read_file(&path).unwrap()).unwrap();
    let r = analyze(&run, &model, &Options::default()).unwrap();
    // 3000 ticks hold 10 full strides; the last flight is cut by the end.
    assert_eq!(r.flights.len(), 10, "{:?}", r.flights);
    for &(_, d, planned) in &r.flights {
        assert!((d - 0.1).abs() < 1.5e-3, "flight {d}");
        assert!((planned - 0.12).abs() < 1e-12, "planned {planned}");
    }
    let table = r.table();
    assert!(table.contains("flights (force sensors): 10"), "{table}");
    assert!(
        table.contains("in flight 0.1000 m/s, in contact 0.0000 m/s"),
        "{table}"
    );
}

#[test]
fn the_estimated_contact_starts_at_the_first_controller_status_not_as_a_flight() {
    let p = tmp("late-controller.mcap");
    write(
        &p,
        &Synth {
            tau: [0.0; N_JOINTS],
            dq: [0.0; N_JOINTS],
            v_body: [0.0; 3],
            yaw: 0.0,
            seconds: 2,
            contact: Some(|_| [1, 1]),
            status_from: 500,
        },
    );
    let log = read_file(&p).unwrap();
    let model = artemis_model::load_default().unwrap();
    let r = analyze(&extract(&log).unwrap(), &model, &Options::default()).unwrap();
    // Tick 500 is the 500th sample (ticks start at 1).
    assert_eq!(r.contact_est_from, 499);
    let text = r.table();
    assert!(
        text.contains("contact (estimated): left 100.0 %, right 100.0 %, flight phases 0"),
        "{text}"
    );
    let csv = r.csv();
    let rows: Vec<&str> = csv.lines().collect();
    let est = |row: &str| {
        row.split(',')
            .skip(12)
            .take(2)
            .collect::<Vec<_>>()
            .join(",")
    };
    assert_eq!(
        est(rows[1]),
        ",",
        "no estimate before the controller: {}",
        rows[1]
    );
    assert_eq!(est(rows[500]), "1,1", "{}", rows[500]);
}
