//! The sim against the real `models/artemis.xml`.

use artemis_msgs::{CommandMode, ImuSample, JointCommand, JointState, N_JOINTS, SimGroundTruth};
use artemis_sim::MujocoSim;
use artemis_sim::drive::{DriveModel, DriveTargets};

fn load() -> MujocoSim {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/artemis.xml");
    MujocoSim::load(&p).unwrap()
}

#[test]
fn artemis_model_resolves_all_names_and_limits() {
    let sim = load();
    let (lo, hi) = sim.torque_limits();
    let knee = artemis_joints::joint_index("left_knee_pitch").unwrap();
    assert_eq!((lo[knee], hi[knee]), (-167.0, 167.0));
    assert!((sim.timestep() - 0.001).abs() < 1e-12);
}

#[test]
fn artemis_stands_from_the_stand_keyframe_under_plain_joint_pd() {
    // Plain joint PD with kp ≈ 1500, kd ≈ 30 holds the model on its feet (with kp = 300 it sags).
    let mut sim = load();
    sim.reset_to_keyframe("stand").unwrap();
    let (mut q, mut dq, mut tau) = ([0.0; N_JOINTS], [0.0; N_JOINTS], [0.0; N_JOINTS]);
    sim.joints(&mut q, &mut dq);
    let (tau_min, tau_max) = sim.torque_limits();
    let drive = DriveModel {
        tau_min,
        tau_max,
        damping_kd: 20.0,
    };
    let mut targets = DriveTargets::default();
    let mut cmd = JointCommand::default();
    cmd.set_mode(CommandMode::Command);
    cmd.q_des = q;
    cmd.kp = [1500.0; N_JOINTS];
    cmd.kd = [30.0; N_JOINTS];
    let mut gt = SimGroundTruth::default();
    let mut heights = vec![];
    for k in 0..3000 {
        sim.joints(&mut q, &mut dq);
        drive.targets(CommandMode::Command, &cmd, &mut targets);
        sim.step(&targets);
        if k % 100 == 0 {
            sim.fill_ground_truth(&mut gt);
            heights.push(gt.base_position[2]);
        }
    }
    let mut js = JointState::default();
    sim.fill_joint_state(&mut js);
    let mut imu = ImuSample::default();
    sim.fill_imu(&mut imu);
    // No chatter: the light arm and neck joints are still (explicit 1 kHz PD at kd = 30 made
    // them oscillate at ±1.7 rad/s with saturated torques).
    let fastest = js.dq.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(fastest < 0.05, "joint velocities {:?}", js.dq);
    sim.applied_torque(&mut tau);
    assert!(
        tau.iter().zip(&tau_max).all(|(t, m)| t.abs() < 0.99 * m),
        "saturated: {tau:?}"
    );
    let last = &heights[heights.len() - 10..];
    let max = last.iter().cloned().fold(f64::MIN, f64::max);
    let min = last.iter().cloned().fold(f64::MAX, f64::min);
    assert!(min > 0.75, "fell: {heights:?}");
    assert!(max - min < 0.01, "base height not steady: {heights:?}");
    // The feet carry the weight (touch sensors) and the IMU reads about +g upwards.
    let weight: f64 = js.toe_force.iter().chain(&js.heel_force).sum();
    assert!(
        weight > 0.8 * 9.81 * 37.0,
        "foot forces {:?} {:?}",
        js.toe_force,
        js.heel_force
    );
    assert!((imu.accel[2] - 9.81).abs() < 0.5, "{:?}", imu.accel);
    assert!(sim.site_position("left_toe").unwrap()[2] < 0.05);
}

#[test]
fn only_the_feet_touch_the_ground_standing_and_more_once_the_robot_collapses() {
    let mut sim = load();
    sim.reset_to_keyframe("stand").unwrap();
    let mut gt = SimGroundTruth::default();
    // Standing on the keyframe: the soles touch, nothing else.
    sim.step(&DriveTargets::default());
    sim.fill_ground_truth(&mut gt);
    assert_eq!(gt.non_foot_contacts, 0);
    // No torque: the robot folds up and lies on the floor within 3 s.
    for _ in 0..3000 {
        sim.step(&DriveTargets::default());
    }
    sim.fill_ground_truth(&mut gt);
    assert!(
        gt.non_foot_contacts > 0,
        "collapsed (pelvis at {:.3} m) with no link but the feet on the ground",
        gt.base_position[2]
    );
    assert!(gt.base_position[2] < 0.5);
}
