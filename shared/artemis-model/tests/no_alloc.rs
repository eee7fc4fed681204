//! Per-tick calls must not allocate (style-anchors.md §1, Pinocchio's `test_crba_malloc`).

use artemis_model::*;

#[global_allocator]
static GLOBAL: artemis_alloc_count::Counting = artemis_alloc_count::Counting;

#[test]
fn hot_calls_do_not_allocate() {
    let m = load_default().unwrap();
    let mut d = Data::new(&m);
    let mut q = m.neutral();
    q[7 + 3] = 0.9;
    q[7 + 8] = 0.9;
    let v: Vec<f64> = (0..m.nv).map(|i| 0.01 * i as f64).collect();
    let a = v.clone();
    let toe = m.frame_index("left_toe").unwrap();
    let sole = m.frame_index("left_sole").unwrap();
    let mut q_out = q.clone();
    frames_forward_kinematics(&m, &mut d, &q);
    let target = d.o_mf[sole];
    let before = artemis_alloc_count::allocations();
    for _ in 0..10 {
        frames_forward_kinematics(&m, &mut d, &q);
        forward_kinematics(&m, &mut d, &q, Some(&v));
        compute_joint_jacobians(&m, &mut d, &q);
        frame_jacobian(&m, &mut d, toe, ReferenceFrame::LocalWorldAligned);
        compute_bias_accelerations(&m, &mut d, &q, &v);
        let _ = frame_jdot_v(&m, &d, toe, ReferenceFrame::LocalWorldAligned);
        rnea(&m, &mut d, &q, &v, &a);
        crba(&m, &mut d, &q);
        nonlinear_effects(&m, &mut d, &q, &v);
        gravity_torques(&m, &mut d, &q);
        jacobian_center_of_mass(&m, &mut d, &q);
        let _ = centroidal_momentum(&m, &mut d, &q, &v);
        centroidal_momentum_matrix(&m, &mut d, &q);
        integrate(&m, &q, &v, 0.001, &mut q_out);
        let _ = single_chain_ik(
            &m,
            &mut d,
            sole,
            &target,
            &mut q_out,
            &IkSettings::default(),
        );
    }
    let after = artemis_alloc_count::allocations();
    assert_eq!(
        after - before,
        0,
        "hot calls allocated {} times",
        after - before
    );
}
