//! The estimator tick does not allocate (DEVELOPERS.md: hot loops do not allocate). One test
//! per binary, so the counting allocator sees only this thread's work.

mod common;

use artemis_estimation::{EstimationConfig, EstimatorInput, StateEstimator};
use artemis_joints::N_JOINTS;

#[global_allocator]
static GLOBAL: artemis_alloc_count::Counting = artemis_alloc_count::Counting;

#[test]
fn estimator_update_does_not_allocate() {
    let model = artemis_model::load_default().unwrap();
    let config = EstimationConfig::repository_default().unwrap();
    let mut est = StateEstimator::new(&model, &config).unwrap();
    let q = common::stand_q();
    let dq = [0.0; N_JOINTS];
    let w = model.total_mass * 9.81 / 4.0;
    let tau = common::standing_torques(&model, &q, [w; 4]);
    let run = |k: u64, est: &mut StateEstimator| {
        // Feet alternate so contacts are added and removed.
        let up = (k / 50) % 3;
        let toe = [if up == 1 { 0.0 } else { w }, w];
        let heel = [w, if up == 2 { 0.0 } else { w }];
        let inp = EstimatorInput {
            q: &q,
            dq: &dq,
            tau: &tau,
            toe_force: toe,
            heel_force: heel,
            imu_accel: [0.01 * (k as f64).sin(), 0.0, 9.81],
            imu_gyro: [0.0, 0.001, 0.0],
            imu_quat: [0.0, 0.0, 0.0, 1.0],
            imu_time_ns: 2_000_000 * k,
            swing_phase: [Some(0.1), None],
        };
        est.update(&model, &inp).unwrap().contact.point_contact
    };
    for k in 0..10 {
        run(k, &mut est);
    }
    let before = artemis_alloc_count::allocations();
    let mut changes = 0;
    let mut prev = [false; 4];
    for k in 10..1010 {
        let c = run(k, &mut est);
        if c != prev {
            changes += 1;
            prev = c;
        }
    }
    let allocs = artemis_alloc_count::allocations() - before;
    assert!(
        changes > 10,
        "contacts must change during the run ({changes})"
    );
    assert_eq!(allocs, 0, "allocations in 1000 estimator ticks");
}
