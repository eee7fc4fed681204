//! Physical self-collision and the gantry on the real `models/artemis.xml`, stepped tick by tick
//! as the lockstep sim does (no wall clock): a robot collapsing under HALT_DAMPING keeps its
//! limbs apart, and one hanging on the gantry stays up near its standing height.

use artemis_msgs::{N_JOINTS, SimGroundTruth};
use artemis_sim::MujocoSim;
use artemis_sim::drive::{DriveModel, DriveTargets};
use artemis_sim::gantry::GantryConfig;

/// Interpenetration the soft contacts of MuJoCo's solver allow (default solref 0.02 s), m.
const SOLVER_TOLERANCE: f64 = 0.005;

fn load() -> MujocoSim {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/artemis.xml");
    let mut sim = MujocoSim::load(&p).unwrap();
    sim.reset_to_keyframe("stand").unwrap();
    sim
}

/// HALT_DAMPING as the sim applies it (`[defence] damping_kd` = 20).
fn damping() -> DriveTargets {
    let (tau_min, tau_max) = load().torque_limits();
    let drive = DriveModel {
        tau_min,
        tau_max,
        damping_kd: 20.0,
    };
    let mut t = DriveTargets::default();
    drive.damping_targets(&mut t);
    t
}

/// Collapses the robot for `ticks` under damping; the smallest self-clearance seen (every 5
/// ticks) with the pair, and the final pelvis height.
fn collapse(self_collision: bool, ticks: usize) -> ((f64, String, String), f64) {
    let mut sim = load();
    sim.set_self_collision(self_collision);
    assert_eq!(sim.self_collision(), self_collision);
    let t = damping();
    let mut worst = (f64::INFINITY, String::new(), String::new());
    for k in 0..ticks {
        sim.step(&t);
        if k % 5 == 0 {
            let c = sim.self_clearance().unwrap();
            if c.0 < worst.0 {
                worst = c;
            }
        }
    }
    let mut gt = SimGroundTruth::default();
    sim.fill_ground_truth(&mut gt);
    (worst, gt.base_position[2])
}

#[test]
fn a_damped_collapse_keeps_every_robot_geom_pair_at_its_contact_margin() {
    // 21 link geoms: 210 pairs minus parent-child and the Appendix A exclusions leave the 161
    // pairs the safety check tests (docs/SAFETY.md), from the same list.
    let pairs = load().self_collision_pairs().len();
    assert_eq!(pairs, 161);
    // 10 s: the arms settle onto the folded legs only after several seconds.
    let ((d, a, b), h) = collapse(true, 10_000);
    assert!(h < 0.5, "the robot did not collapse (pelvis at {h:.3} m)");
    assert!(
        d >= -SOLVER_TOLERANCE,
        "{a}/{b} interpenetrate by {:.4} m during the collapse",
        -d
    );
}

#[test]
fn without_self_collision_the_same_collapse_puts_limbs_through_each_other() {
    // What the test above guards against (issue 15: the forearm through the thigh; here the
    // left forearm sinks 2.7 cm into the left femur).
    let ((d, a, b), _) = collapse(false, 10_000);
    assert!(
        d < -2.0 * SOLVER_TOLERANCE,
        "expected interpenetration without self-collision; closest {a}/{b} at {d:.4} m"
    );
}

#[test]
fn a_damped_robot_on_the_gantry_hangs_near_its_standing_height() {
    let mut sim = load();
    let mut gt = SimGroundTruth::default();
    sim.fill_ground_truth(&mut gt);
    let standing = gt.base_position[2];
    let cfg = GantryConfig {
        engaged: true,
        ..GantryConfig::default()
    };
    sim.set_gantry(cfg);
    // Slack while standing on the keyframe: it must not lift a standing robot.
    sim.step(&DriveTargets::default());
    assert_eq!(sim.gantry().tension, 0.0);
    let t = damping();
    for _ in 0..4000 {
        sim.step(&t);
    }
    sim.fill_ground_truth(&mut gt);
    let h = gt.base_position[2];
    assert!(
        (standing - h) < 0.1,
        "hanging at {h:.3} m, standing {standing:.3} m"
    );
    assert_eq!(
        gt.non_foot_contacts, 0,
        "a link other than the feet is down"
    );
    assert!(gt.gantry == 1 && gt.gantry_tension > 50.0, "{gt:?}");
    // Upright: the body z axis within 15° of vertical.
    let [x, y, _, _] = gt.base_quat;
    let up_z = 1.0 - 2.0 * (x * x + y * y);
    assert!(
        up_z > 15f64.to_radians().cos(),
        "tilted: {:?}",
        gt.base_quat
    );
    // Lowering the anchor by 0.3 m lowers the robot; releasing it drops it to the floor.
    assert!(sim.set_gantry_height(cfg.anchor_height - 0.3));
    for _ in 0..3000 {
        sim.step(&t);
    }
    sim.fill_ground_truth(&mut gt);
    assert!(
        gt.base_position[2] < h - 0.1,
        "{:.3} vs {h:.3}",
        gt.base_position[2]
    );
    sim.release_gantry();
    for _ in 0..3000 {
        sim.step(&t);
    }
    sim.fill_ground_truth(&mut gt);
    assert_eq!((gt.gantry, gt.gantry_tension), (0, 0.0));
    assert!(gt.base_position[2] < 0.5, "{:.3}", gt.base_position[2]);
}

#[test]
fn a_reset_goes_back_to_the_keyframe_at_rest_without_turning_back_the_clock() {
    let mut sim = load();
    let t = damping();
    for _ in 0..1500 {
        sim.step(&t);
    }
    let before = sim.time_ns();
    sim.reset_keeping_time("stand").unwrap();
    assert_eq!(sim.time_ns(), before);
    let (mut q, mut dq) = ([0.0; N_JOINTS], [0.0; N_JOINTS]);
    sim.joints(&mut q, &mut dq);
    let fresh = load();
    let (mut q0, mut dq0) = ([0.0; N_JOINTS], [0.0; N_JOINTS]);
    fresh.joints(&mut q0, &mut dq0);
    assert_eq!(q, q0);
    assert!(dq.iter().all(|v| *v == 0.0));
    let mut gt = SimGroundTruth::default();
    sim.fill_ground_truth(&mut gt);
    assert!(gt.base_lin_vel.iter().all(|v| *v == 0.0));
    assert!(
        (gt.base_position[2] - 0.8846).abs() < 1e-3,
        "{:?}",
        gt.base_position
    );
}
