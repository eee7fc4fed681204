//! Identities and finite-difference checks of the algorithms on the real ARTEMIS model, at
//! seeded random configurations (style-anchors.md §1: test algorithms against each other).

use artemis_model::spatial::{Vec3, log3};
use artemis_model::*;
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn model() -> Model {
    load_default().expect("models/artemis.urdf loads")
}

struct Sampler(ChaCha8Rng);
impl Sampler {
    fn new(seed: u64) -> Self {
        Sampler(ChaCha8Rng::seed_from_u64(seed))
    }
    fn q(&mut self, m: &Model) -> Vec<f64> {
        random_configuration(m, || self.0.random::<f64>())
    }
    fn v(&mut self, m: &Model) -> Vec<f64> {
        (0..m.nv)
            .map(|_| self.0.random::<f64>() * 2.0 - 1.0)
            .collect()
    }
}

fn max_abs(a: &DMatrix<f64>) -> f64 {
    a.iter().fold(0.0, |m, x| m.max(x.abs()))
}

#[test]
fn total_mass_is_appendix_b_with_the_right_side_mirrored() {
    let m = model();
    // Appendix B: body + neck + 2 × (leg) + 2 × (arm).
    let leg = 1.4896 + 2.3689 + 6.0440 + 1.1257 + 0.1342;
    let arm = 0.3323 + 0.3481 + 0.3967 + 0.1325;
    let expected = 11.8028 + 0.3 + 0.1818 + 2.0 * leg + 2.0 * arm;
    assert!(
        (m.total_mass - expected).abs() < 1e-9,
        "{} vs {expected}",
        m.total_mass
    );
    assert!((m.total_mass - 37.03).abs() < 0.01);
    assert_eq!(m.nq, 27);
    assert_eq!(m.nv, 26);
    assert_eq!(m.joint_names, artemis_joints::JOINT_NAMES);
}

#[test]
fn rnea_equals_mass_matrix_times_acceleration_plus_nonlinear_effects() {
    let m = model();
    let mut d = Data::new(&m);
    let mut s = Sampler::new(1);
    for _ in 0..20 {
        let (q, v, a) = (s.q(&m), s.v(&m), s.v(&m));
        let tau = rnea(&m, &mut d, &q, &v, &a).clone();
        let mm = crba(&m, &mut d, &q).clone();
        let h = nonlinear_effects(&m, &mut d, &q, &v).clone();
        let rhs = &mm * DVector::from_column_slice(&a) + h;
        let err = (tau - rhs).amax();
        assert!(err < 1e-9, "RNEA - (M a + h) = {err}");
    }
}

#[test]
fn mass_matrix_is_symmetric_positive_definite_and_columns_match_rnea() {
    let m = model();
    let mut d = Data::new(&m);
    let mut s = Sampler::new(2);
    for _ in 0..10 {
        let q = s.q(&m);
        let mm = crba(&m, &mut d, &q).clone();
        assert!(max_abs(&(&mm - mm.transpose())) < 1e-12);
        assert!(
            mm.clone().cholesky().is_some(),
            "M is not positive definite"
        );
        // Column k of M = rnea(q, 0, e_k) − rnea(q, 0, 0) (Pinocchio unittest/crba.cpp).
        let zeros = vec![0.0; m.nv];
        let g = rnea(&m, &mut d, &q, &zeros, &zeros).clone();
        for k in [0, 4, 6, 9, 15, 25] {
            let mut e = zeros.clone();
            e[k] = 1.0;
            let col = rnea(&m, &mut d, &q, &zeros, &e).clone() - &g;
            assert!((col - mm.column(k)).amax() < 1e-10, "column {k}");
        }
    }
}

#[test]
fn reflected_inertia_is_on_the_joint_diagonal_only() {
    let bare = Model::from_urdf_file(default_models_dir().join("artemis.urdf")).unwrap();
    let full = model();
    let mut d1 = Data::new(&bare);
    let mut d2 = Data::new(&full);
    let q = Sampler::new(3).q(&full);
    let diff = crba(&full, &mut d2, &q).clone() - crba(&bare, &mut d1, &q).clone();
    for r in 0..26 {
        for c in 0..26 {
            let expect = if r == c && r >= 6 {
                full.armature[r - 6]
            } else {
                0.0
            };
            assert!((diff[(r, c)] - expect).abs() < 1e-12);
        }
    }
    // Table 4.5.
    assert_eq!(
        full.armature[full.joint_index("left_knee_pitch").unwrap()],
        0.0882
    );
    assert_eq!(
        full.armature[full.joint_index("right_ankle_pitch").unwrap()],
        0.0195
    );
    assert_eq!(
        full.armature[full.joint_index("neck_tilt").unwrap()],
        0.0012
    );
}

#[test]
fn com_read_out_of_the_mass_matrix_equals_the_direct_com() {
    // Section 2.3.3. With v = [linear; angular] in the body frame the base block is
    // [[m I, −[m c]×], [[m c]×, I_o]]. The dissertation prints the indices (5,3), (6,1), (4,2);
    // in this convention those entries hold −m·c, so c = −[M(5,3), M(6,1), M(4,2)]/m (1-based).
    let m = model();
    let mut d = Data::new(&m);
    let mut s = Sampler::new(4);
    for _ in 0..10 {
        let q = s.q(&m);
        let mm = crba(&m, &mut d, &q).clone();
        let mass = mm[(0, 0)];
        assert!((mass - m.total_mass).abs() < 1e-12);
        let p_b = -Vec3::new(mm[(4, 2)], mm[(5, 0)], mm[(3, 1)]) / mass;
        let base = base_placement(&q);
        let p_w = base.r * p_b + base.t;
        let com = center_of_mass(&m, &mut d, &q);
        assert!((p_w - com).norm() < 1e-12, "{p_w} vs {com}");
    }
}

/// Finite-difference step through the configuration manifold.
fn perturbed(m: &Model, q: &[f64], k: usize, h: f64) -> Vec<f64> {
    let mut dv = vec![0.0; m.nv];
    dv[k] = 1.0;
    let mut out = vec![0.0; m.nq];
    integrate(m, q, &dv, h, &mut out);
    out
}

#[test]
fn frame_jacobians_match_finite_differences() {
    let m = model();
    let mut d = Data::new(&m);
    let mut s = Sampler::new(5);
    let h = 1e-7;
    let frames: Vec<usize> = [
        "left_toe",
        "right_heel",
        "left_hand",
        "head",
        "right_sole",
        "body",
    ]
    .iter()
    .map(|n| m.frame_index(n).unwrap())
    .collect();
    for _ in 0..5 {
        let q = s.q(&m);
        for &fi in &frames {
            frames_forward_kinematics(&m, &mut d, &q);
            let o0 = d.o_mf[fi];
            compute_joint_jacobians(&m, &mut d, &q);
            let j_wa = frame_jacobian(&m, &mut d, fi, ReferenceFrame::LocalWorldAligned).clone();
            let j_loc = frame_jacobian(&m, &mut d, fi, ReferenceFrame::Local).clone();
            for k in 0..m.nv {
                let qp = perturbed(&m, &q, k, h);
                frames_forward_kinematics(&m, &mut d, &qp);
                let o1 = d.o_mf[fi];
                let dp = (o1.t - o0.t) / h;
                let dw = log3(&(o1.r * o0.r.transpose())) / h;
                for r in 0..3 {
                    assert!(
                        (j_wa[(r, k)] - dp[r]).abs() < 1e-5,
                        "frame {fi} col {k} lin"
                    );
                    assert!(
                        (j_wa[(3 + r, k)] - dw[r]).abs() < 1e-5,
                        "frame {fi} col {k} ang"
                    );
                }
                let lin_loc = o0.r.transpose() * dp;
                let ang_loc = o0.r.transpose() * dw;
                for r in 0..3 {
                    assert!((j_loc[(r, k)] - lin_loc[r]).abs() < 1e-5);
                    assert!((j_loc[(3 + r, k)] - ang_loc[r]).abs() < 1e-5);
                }
            }
        }
    }
}

#[test]
fn jdot_v_matches_finite_differences_of_the_jacobian() {
    let m = model();
    let mut d = Data::new(&m);
    let mut s = Sampler::new(6);
    let h = 1e-6;
    for name in ["left_toe", "right_heel", "left_hand"] {
        let fi = m.frame_index(name).unwrap();
        let q = s.q(&m);
        let v = s.v(&m);
        compute_bias_accelerations(&m, &mut d, &q, &v);
        let jdv = frame_jdot_v(&m, &d, fi, ReferenceFrame::LocalWorldAligned);
        let mut qp = vec![0.0; m.nq];
        let mut qm = vec![0.0; m.nq];
        integrate(&m, &q, &v, h, &mut qp);
        integrate(&m, &q, &v, -h, &mut qm);
        compute_joint_jacobians(&m, &mut d, &qp);
        let jp = frame_jacobian(&m, &mut d, fi, ReferenceFrame::LocalWorldAligned).clone();
        compute_joint_jacobians(&m, &mut d, &qm);
        let jm = frame_jacobian(&m, &mut d, fi, ReferenceFrame::LocalWorldAligned).clone();
        let fd = (jp - jm) / (2.0 * h) * DVector::from_column_slice(&v);
        for r in 0..6 {
            assert!(
                (fd[r] - jdv[r]).abs() < 1e-5,
                "{name} row {r}: fd {} vs {}",
                fd[r],
                jdv[r]
            );
        }
        // And J·v is the frame velocity.
        compute_joint_jacobians(&m, &mut d, &q);
        let jv = frame_jacobian(&m, &mut d, fi, ReferenceFrame::LocalWorldAligned).clone()
            * DVector::from_column_slice(&v);
        forward_kinematics(&m, &mut d, &q, Some(&v));
        let fv = frame_velocity(&m, &d, fi, ReferenceFrame::LocalWorldAligned);
        assert!((jv - DVector::from_column_slice(fv.as_slice())).amax() < 1e-12);
    }
}

#[test]
fn com_jacobian_and_centroidal_momentum_are_consistent() {
    let m = model();
    let mut d = Data::new(&m);
    let mut s = Sampler::new(7);
    let h = 1e-7;
    for _ in 0..5 {
        let q = s.q(&m);
        let v = s.v(&m);
        let c0 = center_of_mass(&m, &mut d, &q);
        let jc = jacobian_center_of_mass(&m, &mut d, &q).clone();
        for k in 0..m.nv {
            let c1 = center_of_mass(&m, &mut d, &perturbed(&m, &q, k, h));
            let fd = (c1 - c0) / h;
            for r in 0..3 {
                assert!((fd[r] - jc[(r, k)]).abs() < 1e-5, "J_com col {k}");
            }
        }
        let hg = centroidal_momentum(&m, &mut d, &q, &v);
        let ag = centroidal_momentum_matrix(&m, &mut d, &q).clone();
        let hg2 = &ag * DVector::from_column_slice(&v);
        assert!((DVector::from_column_slice(hg.as_slice()) - &hg2).amax() < 1e-10);
        // Linear centroidal momentum is m·ċ.
        let mcdot = &jc * DVector::from_column_slice(&v) * m.total_mass;
        for r in 0..3 {
            assert!((mcdot[r] - hg[r]).abs() < 1e-10);
        }
    }
}

/// Forward dynamics by solving M q̈ = τ − h (test only).
fn forward_dynamics(m: &Model, d: &mut Data, q: &[f64], v: &[f64], tau: &DVector<f64>) -> Vec<f64> {
    let mm = crba(m, d, q).clone();
    let h = nonlinear_effects(m, d, q, v).clone();
    let a = mm.cholesky().unwrap().solve(&(tau - h));
    a.as_slice().to_vec()
}

fn kinetic_energy(m: &Model, d: &mut Data, q: &[f64], v: &[f64]) -> f64 {
    let mm = crba(m, d, q).clone();
    let vv = DVector::from_column_slice(v);
    0.5 * vv.dot(&(mm * &vv))
}

/// RK4 on the configuration manifold (state q, v).
fn rk4_step(m: &Model, d: &mut Data, q: &[f64], v: &[f64], dt: f64) -> (Vec<f64>, Vec<f64>) {
    let tau = DVector::zeros(m.nv);
    let nv = m.nv;
    let add = |a: &[f64], b: &[f64], s: f64| -> Vec<f64> {
        a.iter().zip(b).map(|(x, y)| x + s * y).collect()
    };
    let qat = |dv: &[f64], s: f64| {
        let mut out = vec![0.0; m.nq];
        integrate(m, q, dv, s, &mut out);
        out
    };
    let k1v = v.to_vec();
    let k1a = forward_dynamics(m, d, q, v, &tau);
    let q2 = qat(&k1v, dt / 2.0);
    let k2v = add(v, &k1a, dt / 2.0);
    let k2a = forward_dynamics(m, d, &q2, &k2v, &tau);
    let q3 = qat(&k2v, dt / 2.0);
    let k3v = add(v, &k2a, dt / 2.0);
    let k3a = forward_dynamics(m, d, &q3, &k3v, &tau);
    let q4 = qat(&k3v, dt);
    let k4v = add(v, &k3a, dt);
    let k4a = forward_dynamics(m, d, &q4, &k4v, &tau);
    // The velocities of the base are body-frame twists at different poses; for small dt the
    // weighted average is a consistent first-order-correct tangent and RK4's error stays O(dt⁴)
    // in the joints. Energy and momentum checks below use tolerances that reflect this.
    let dq: Vec<f64> = (0..nv)
        .map(|i| (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]) / 6.0)
        .collect();
    let dv: Vec<f64> = (0..nv)
        .map(|i| (k1a[i] + 2.0 * k2a[i] + 2.0 * k3a[i] + k4a[i]) / 6.0)
        .collect();
    let qn = qat(&dq, dt);
    let vn = add(v, &dv, dt);
    (qn, vn)
}

#[test]
fn zero_torque_free_floating_motion_conserves_energy_and_momentum() {
    let mut m = model();
    m.gravity = Vec3::zeros();
    let mut d = Data::new(&m);
    let mut s = Sampler::new(8);
    let mut q = s.q(&m);
    let mut v: Vec<f64> = s.v(&m).iter().map(|x| x * 0.5).collect();
    let e0 = kinetic_energy(&m, &mut d, &q, &v);
    let h0 = centroidal_momentum(&m, &mut d, &q, &v);
    let dt = 2e-4;
    for _ in 0..1000 {
        let (qn, vn) = rk4_step(&m, &mut d, &q, &v, dt);
        q = qn;
        v = vn;
    }
    let e1 = kinetic_energy(&m, &mut d, &q, &v);
    let h1 = centroidal_momentum(&m, &mut d, &q, &v);
    assert!(((e1 - e0) / e0).abs() < 1e-4, "energy drift {e0} -> {e1}");
    let scale = h0.norm().max(1.0);
    assert!(
        (h1 - h0).norm() / scale < 1e-4,
        "centroidal momentum drift {h0} -> {h1}"
    );
}

#[test]
fn gravity_does_no_work_on_a_free_falling_robot_other_than_through_potential_energy() {
    let m = model();
    let mut d = Data::new(&m);
    let mut s = Sampler::new(9);
    let mut q = s.q(&m);
    let mut v: Vec<f64> = s.v(&m).iter().map(|x| x * 0.3).collect();
    let energy = |d: &mut Data, q: &[f64], v: &[f64]| {
        kinetic_energy(&m, d, q, v) - m.total_mass * m.gravity.dot(&center_of_mass(&m, d, q))
    };
    let e0 = energy(&mut d, &q, &v);
    for _ in 0..1000 {
        let (qn, vn) = rk4_step(&m, &mut d, &q, &v, 2e-4);
        q = qn;
        v = vn;
    }
    let e1 = energy(&mut d, &q, &v);
    assert!(((e1 - e0) / e0.abs().max(1.0)).abs() < 1e-4, "{e0} -> {e1}");
}

#[test]
fn ik_reaches_reachable_foot_poses_and_reports_unreachable_ones() {
    let m = model();
    let mut d = Data::new(&m);
    let mut s = Sampler::new(10);
    let sole = m.frame_index("left_sole").unwrap();
    let settings = IkSettings {
        max_iterations: 100,
        ..IkSettings::default()
    };
    for _ in 0..10 {
        // A target from forward kinematics of a random leg posture is reachable by construction.
        let mut q_goal = m.neutral();
        let truth = s.q(&m);
        q_goal[7..12].copy_from_slice(&truth[7..12]);
        frames_forward_kinematics(&m, &mut d, &q_goal);
        let target = d.o_mf[sole];
        // Start from a nearby standing posture.
        let mut q = m.neutral();
        q[7..12].copy_from_slice(&[0.0, 0.0, -0.4, 1.0, -0.6]);
        for k in 0..5 {
            q[7 + k] = 0.5 * (q[7 + k] + truth[7 + k]);
        }
        let sol = single_chain_ik(&m, &mut d, sole, &target, &mut q, &settings).expect("reachable");
        frames_forward_kinematics(&m, &mut d, &q);
        assert!((d.o_mf[sole].t - target.t).norm() < 1e-8, "{sol:?}");
        assert!((d.o_mf[sole].r - target.r).norm() < 1e-8);
        // Only the left leg moved.
        assert!(q[12..].iter().all(|x| *x == 0.0));
    }
    // 2 m below the hip is out of reach.
    let mut q = m.neutral();
    let far = Se3::new(nalgebra::Matrix3::identity(), Vec3::new(0.0, 0.1, -2.0));
    let err = single_chain_ik(&m, &mut d, sole, &far, &mut q, &settings).unwrap_err();
    assert!(matches!(err, IkError::NotConverged { .. }), "{err}");
    let base = m.frame_index("body").unwrap();
    assert!(matches!(
        single_chain_ik(&m, &mut d, base, &far, &mut q, &settings),
        Err(IkError::NoChain(_))
    ));
}

fn standing(m: &Model, hip: f64, knee: f64, ankle: f64) -> Vec<f64> {
    let mut q = m.neutral();
    for side in ["left", "right"] {
        q[7 + m.joint_index(&format!("{side}_hip_pitch")).unwrap()] = hip;
        q[7 + m.joint_index(&format!("{side}_knee_pitch")).unwrap()] = knee;
        q[7 + m.joint_index(&format!("{side}_ankle_pitch")).unwrap()] = ankle;
    }
    q
}

#[test]
fn standing_postures_put_the_com_over_the_line_feet() {
    let m = model();
    let mut d = Data::new(&m);
    let sole_mid_and_com = |d: &mut Data, q: &[f64]| {
        frames_forward_kinematics(&m, d, q);
        let ls = d.o_mf[m.frame_index("left_sole").unwrap()];
        let rs = d.o_mf[m.frame_index("right_sole").unwrap()].t;
        // hip + knee + ankle pitch = 0 keeps the soles flat.
        assert!((ls.r.column(2) - Vec3::z()).norm() < 1e-9);
        ((ls.t + rs) / 2.0, center_of_mass(&m, d, q))
    };
    // Hip -0.40, knee 1.0, ankle -0.60 puts the CoM near mid-foot at about 0.80 m.
    // Measured on this model: 2.3 cm ahead of mid-foot, inside the 14 cm heel-to-toe line.
    let (mid, com) = sole_mid_and_com(&mut d, &standing(&m, -0.4, 1.0, -0.6));
    assert!(
        (com.x - mid.x).abs() < 0.03 && com.x < mid.x + 0.07,
        "CoM x {} vs mid-foot {}",
        com.x,
        mid.x
    );
    assert!(com.y.abs() < 0.01);
    assert!(
        ((com.z - mid.z) - 0.80).abs() < 0.03,
        "CoM height {}",
        com.z - mid.z
    );
    // The keyframe/controller standing posture (knee 0.93) centres the CoM within 1 cm.
    let (mid, com) = sole_mid_and_com(&mut d, &standing(&m, -0.4, 0.93, -0.53));
    assert!(
        (com.x - mid.x).abs() < 0.01,
        "CoM x {} vs mid-foot {}",
        com.x,
        mid.x
    );
    // With the legs straight the CoM is behind the feet (it sits behind the hip joints).
    let (mid, com) = sole_mid_and_com(&mut d, &m.neutral());
    assert!(com.x < mid.x - 0.03);
}

#[test]
fn malformed_urdf_gives_a_clear_error() {
    let err = Model::from_urdf_str("<robot name=\"x\"><link name=\"a\"></robot>").unwrap_err();
    assert!(matches!(err, ModelError::Urdf { .. }), "{err}");
    let err = Model::from_urdf_file("/nonexistent/artemis.urdf").unwrap_err();
    assert!(
        err.to_string().contains("/nonexistent/artemis.urdf"),
        "{err}"
    );
    // A URDF missing one of the canonical joints names it.
    let text = std::fs::read_to_string(default_models_dir().join("artemis.urdf")).unwrap();
    let broken = text.replace("name=\"neck_tilt\"", "name=\"neck_tilt_renamed\"");
    let err = Model::from_urdf_str(&broken).unwrap_err();
    assert!(err.to_string().contains("neck_tilt"), "{err}");
    // A negative mass names the link.
    let broken = text.replacen("<mass value=\"11.8028\"/>", "<mass value=\"-1\"/>", 1);
    let err = Model::from_urdf_str(&broken).unwrap_err();
    assert!(
        err.to_string().contains("body") && err.to_string().contains("negative"),
        "{err}"
    );
    // A NaN in a joint origin is caught.
    let broken = text.replacen("xyz=\"-0.1 0.0625 -0.025\"", "xyz=\"NaN 0.0625 -0.025\"", 1);
    let err = Model::from_urdf_str(&broken).unwrap_err();
    assert!(
        matches!(err, ModelError::NonFinite(_) | ModelError::Urdf { .. }),
        "{err}"
    );
}
