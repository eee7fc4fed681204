use super::*;
use artemis_model::{Model, integrate, load_default};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Stand posture of config/controller.toml (CoM over mid-foot).
fn stand_q(model: &Model) -> Vec<f64> {
    let mut q = model.neutral();
    let set = |q: &mut Vec<f64>, name: &str, x: f64| {
        let k = model.joint_index(name).unwrap();
        q[7 + k] = x;
    };
    for side in ["left", "right"] {
        set(&mut q, &format!("{side}_hip_pitch"), -0.4);
        set(&mut q, &format!("{side}_knee_pitch"), 0.93);
        set(&mut q, &format!("{side}_ankle_pitch"), -0.53);
    }
    set(&mut q, "left_shoulder_roll", -1.45);
    set(&mut q, "right_shoulder_roll", 1.45);
    // Put the soles on z = 0.
    let mut d = Data::new(model);
    artemis_model::frames_forward_kinematics(model, &mut d, &q);
    let f = model.frame_index("left_sole").unwrap();
    q[2] -= d.o_mf[f].t.z;
    q
}

fn input<'a>(wbc: &Wbc, q: &'a [f64], v: &'a [f64], contact: [bool; 4]) -> WbcInput<'a> {
    let st = wbc.state();
    WbcInput {
        q,
        v,
        contact,
        com: Ref3 {
            pos: st.com,
            ..Default::default()
        },
        body_rotation: artemis_model::base_placement(q).r,
        body_angular: (Vec3::zeros(), Vec3::zeros()),
        stance_points: st.points,
        swing: [None, None],
        arm_posture: core::array::from_fn(|i| q[7 + 10 + i]),
        head_posture: [q[7 + 18], q[7 + 19]],
    }
}

fn wbc(model: &Model) -> Wbc {
    Wbc::new(model, WbcParams::balancing(), SolverSettings::default()).unwrap()
}

/// Residual of the full dynamics `M q̈ + h − Sᵀτ − J_cᵀ f`, evaluated independently with RNEA.
fn dynamics_residual(model: &Model, q: &[f64], v: &[f64], sol: &WbcSolution) -> f64 {
    let mut d = Data::new(model);
    let tau = rnea(model, &mut d, q, v, &sol.qdd).clone();
    compute_joint_jacobians(model, &mut d, q);
    let mut gf = vec![0.0; NV];
    for k in 0..N_JOINTS {
        gf[6 + k] += sol.tau[k];
    }
    for (p, name) in CONTACT_POINTS.iter().enumerate() {
        let f = model.frame_index(name).unwrap();
        let j = frame_jacobian(model, &mut d, f, ReferenceFrame::LocalWorldAligned);
        for c in 0..NV {
            gf[c] += (0..3).map(|r| j[(r, c)] * sol.forces[p][r]).sum::<f64>();
        }
    }
    (0..NV).map(|i| (tau[i] - gf[i]).abs()).fold(0.0, f64::max)
}

#[test]
fn standing_solution_satisfies_dynamics_friction_and_torque_limits() {
    let model = load_default().unwrap();
    let q = stand_q(&model);
    let v = vec![0.0; NV];
    let mut w = wbc(&model);
    w.update_model(&model, &q, &v);
    let inp = input(&w, &q, &v, [true; 4]);
    let sol = w.solve(&model, &inp).unwrap();
    assert!(usable(sol.info.status));
    let res = dynamics_residual(&model, &q, &v, &sol);
    assert!(res < 1e-4, "dynamics residual {res} N(m)");
    let mu = WbcParams::balancing().friction;
    let mut fz = 0.0;
    for f in sol.forces {
        assert!(f.z >= -1e-6, "pulling contact {f:?}");
        assert!(f.x.abs() <= mu * f.z + 1e-6 && f.y.abs() <= mu * f.z + 1e-6);
        fz += f.z;
    }
    // At rest and holding still, the feet carry the weight.
    let mg = model.total_mass * 9.81;
    assert!((fz - mg).abs() < 0.02 * mg, "Σfz = {fz}, mg = {mg}");
    for (k, t) in sol.tau.iter().enumerate() {
        assert!(t.abs() <= model.effort_limits[k] + 1e-9);
    }
    // Holding still: small accelerations.
    let qdd_max = sol.qdd.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    assert!(qdd_max < 0.5, "q̈ max {qdd_max}");
}

#[test]
fn random_states_and_targets_respect_every_constraint() {
    let model = load_default().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let q0 = stand_q(&model);
    let mut w = wbc(&model);
    for trial in 0..20 {
        let mut q = q0.clone();
        for k in 0..N_JOINTS {
            q[7 + k] += rng.random_range(-0.1..0.1);
        }
        let v: Vec<f64> = (0..NV).map(|_| rng.random_range(-0.5..0.5)).collect();
        let contact = [
            rng.random_bool(0.8),
            rng.random_bool(0.8),
            rng.random_bool(0.8),
            rng.random_bool(0.8),
        ];
        w.update_model(&model, &q, &v);
        let mut inp = input(&w, &q, &v, contact);
        inp.com.pos += Vec3::new(
            rng.random_range(-0.1..0.1),
            rng.random_range(-0.1..0.1),
            rng.random_range(-0.1..0.1),
        );
        let sol = w
            .solve(&model, &inp)
            .unwrap_or_else(|e| panic!("trial {trial}: {e}"));
        let res = dynamics_residual(&model, &q, &v, &sol);
        let scale = w
            .nonlinear_effects()
            .iter()
            .fold(1.0f64, |m, x| m.max(x.abs()));
        assert!(res < 1e-5 * scale, "trial {trial}: residual {res}");
        for (p, f) in sol.forces.iter().enumerate() {
            if !contact[p] {
                assert_eq!(*f, Vec3::zeros());
                continue;
            }
            let tol = 1e-5 * (1.0 + f.z.abs());
            assert!(f.z >= -tol && f.z <= 1500.0 + tol, "trial {trial}: {f:?}");
            assert!(f.x.abs() <= 0.7 * f.z + tol, "trial {trial}: {f:?}");
            assert!(f.y.abs() <= 0.7 * f.z + tol, "trial {trial}: {f:?}");
        }
        for (k, t) in sol.tau.iter().enumerate() {
            assert!(t.abs() <= model.effort_limits[k] + 1e-9);
        }
    }
}

#[test]
fn contact_set_changes_keep_solving_with_the_same_structure() {
    let model = load_default().unwrap();
    let q = stand_q(&model);
    let v = vec![0.0; NV];
    let mut w = wbc(&model);
    let patterns = [
        [true; 4],
        [true, true, false, false],
        [false; 4],
        [false, false, true, true],
        [true, false, false, true],
        [true; 4],
    ];
    let nnz = {
        w.update_model(&model, &q, &v);
        let inp = input(&w, &q, &v, patterns[0]);
        w.solve(&model, &inp).unwrap();
        let (p, _, a, _) = w.qp().csc();
        (p.nzval.len(), a.nzval.len())
    };
    for c in patterns {
        w.update_model(&model, &q, &v);
        let inp = input(&w, &q, &v, c);
        let sol = w.solve(&model, &inp).unwrap();
        assert!(dynamics_residual(&model, &q, &v, &sol) < 1e-4, "{c:?}");
        let loaded: f64 = sol.forces.iter().map(|f| f.z).sum();
        if c == [false; 4] {
            // Flight: no force, the whole robot falls at g.
            assert_eq!(loaded, 0.0);
            let (ag, bias) = w.centroidal();
            let mut mcdd = 0.0;
            for k in 0..NV {
                mcdd += ag[(2, k)] * sol.qdd[k];
            }
            let cdd = (mcdd + bias[2]) / model.total_mass;
            assert!((cdd + 9.81).abs() < 1e-4, "CoM z̈ in flight {cdd}");
        } else {
            assert!(loaded > 100.0, "{c:?}: Σfz {loaded}");
        }
        let (p, _, a, _) = w.qp().csc();
        assert_eq!((p.nzval.len(), a.nzval.len()), nnz);
    }
}

#[test]
fn centroidal_bias_matches_finite_differences() {
    let model = load_default().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut w = wbc(&model);
    let mut d = Data::new(&model);
    for _ in 0..5 {
        let mut q = stand_q(&model);
        for k in 0..N_JOINTS {
            q[7 + k] += rng.random_range(-0.3..0.3);
        }
        let v: Vec<f64> = (0..NV).map(|_| rng.random_range(-1.0..1.0)).collect();
        let a: Vec<f64> = (0..NV).map(|_| rng.random_range(-1.0..1.0)).collect();
        w.update_model(&model, &q, &v);
        let (ag, bias) = w.centroidal();
        let predicted: Vec<f64> = (0..6)
            .map(|r| (0..NV).map(|c| ag[(r, c)] * a[c]).sum::<f64>() + bias[r])
            .collect();
        let dt = 1e-6;
        let h_at = |d: &mut Data, s: f64| {
            let dv: Vec<f64> = (0..NV).map(|k| v[k] * s + 0.5 * a[k] * s * s).collect();
            let mut qs = vec![0.0; model.nq];
            integrate(&model, &q, &dv, 1.0, &mut qs);
            let vs: Vec<f64> = (0..NV).map(|k| v[k] + a[k] * s).collect();
            let ag = centroidal_momentum_matrix(&model, d, &qs).clone();
            (0..6)
                .map(|r| (0..NV).map(|c| ag[(r, c)] * vs[c]).sum::<f64>())
                .collect::<Vec<f64>>()
        };
        let hp = h_at(&mut d, dt);
        let hm = h_at(&mut d, -dt);
        for r in 0..6 {
            let fd = (hp[r] - hm[r]) / (2.0 * dt);
            assert!(
                (fd - predicted[r]).abs() < 1e-4 * (1.0 + fd.abs()),
                "row {r}: finite difference {fd}, model {}",
                predicted[r]
            );
        }
    }
}

#[test]
fn single_task_without_active_constraints_is_the_least_squares_solution() {
    // min ½ Σ w_i (J_i x − r_i)² + ½ ε |x|², with box constraints far away.
    use artemis_model::nalgebra::{DMatrix, DVector};
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (n, rows) = (6, 4);
    let j = DMatrix::from_fn(rows, n, |_, _| rng.random_range(-1.0..1.0));
    let r = DVector::from_fn(rows, |_, _| rng.random_range(-1.0..1.0));
    let w = DVector::from_fn(rows, |_, _| rng.random_range(0.5..2.0));
    let eps = 1e-3;
    // One equality (x_0 + x_1 = b) that the unconstrained optimum already satisfies would
    // be active by definition, so use only loose bounds |x_i| ≤ 100.
    let mut qp = FixedQp::new(
        n,
        0,
        2 * n,
        |_, _| true,
        |r, c| r % n == c,
        SolverSettings::default().clarabel(),
    );
    qp.clear();
    let idx: Vec<usize> = (0..n).collect();
    for i in 0..rows {
        let row: Vec<f64> = (0..n).map(|c| j[(i, c)]).collect();
        qp.add_row(&idx, &row, r[i], w[i]);
    }
    for i in 0..n {
        qp.add_diag(i, eps);
        qp.set_a(i, i, 1.0);
        qp.b[i] = 100.0;
        qp.set_a(n + i, i, -1.0);
        qp.b[n + i] = 100.0;
    }
    qp.solve().unwrap();
    let wm = DMatrix::from_diagonal(&w);
    let h = j.transpose() * &wm * &j + DMatrix::identity(n, n) * eps;
    let x = h.lu().solve(&(j.transpose() * &wm * &r)).unwrap();
    for i in 0..n {
        assert!(
            (qp.x[i] - x[i]).abs() < 1e-6 * (1.0 + x[i].abs()),
            "x[{i}] = {}, analytic {}",
            qp.x[i],
            x[i]
        );
    }
}

#[test]
fn infeasible_and_non_finite_problems_are_errors_not_panics() {
    // x ≤ −1 and −x ≤ −1 (x ≥ 1): infeasible.
    let mut qp = FixedQp::new(
        1,
        0,
        2,
        |_, _| true,
        |_, _| true,
        SolverSettings::default().clarabel(),
    );
    qp.clear();
    qp.add_diag(0, 1.0);
    qp.set_a(0, 0, 1.0);
    qp.b[0] = -1.0;
    qp.set_a(1, 0, -1.0);
    qp.b[1] = -1.0;
    match qp.solve() {
        Err(QpError::Failed(info)) => assert!(!usable(info.status)),
        other => panic!("expected a failed solve, got {other:?}"),
    }
    // NaN in the state never reaches the solver.
    let model = load_default().unwrap();
    let mut w = wbc(&model);
    let mut q = stand_q(&model);
    let v = vec![0.0; NV];
    w.update_model(&model, &q, &v);
    let st_points = w.state().points;
    q[9] = f64::NAN;
    let inp = WbcInput {
        stance_points: st_points,
        ..input(&w, &q, &v, [true; 4])
    };
    assert_eq!(w.solve(&model, &inp).unwrap_err(), QpError::NonFinite);
    // A NaN target is caught before the solve as well.
    let q = stand_q(&model);
    let mut inp = input(&w, &q, &v, [true; 4]);
    inp.com.pos.x = f64::NAN;
    assert_eq!(w.solve(&model, &inp).unwrap_err(), QpError::NonFinite);
    // And the solver still works afterwards.
    let inp = input(&w, &q, &v, [true; 4]);
    assert!(w.solve(&model, &inp).is_ok());
}

#[test]
fn com_task_accelerates_the_com_toward_its_target() {
    let model = load_default().unwrap();
    let q = stand_q(&model);
    let v = vec![0.0; NV];
    let mut w = wbc(&model);
    w.update_model(&model, &q, &v);
    let mut inp = input(&w, &q, &v, [true; 4]);
    inp.com.pos.z -= 0.05;
    let sol = w.solve(&model, &inp).unwrap();
    let (ag, bias) = w.centroidal();
    let czdd = ((0..NV).map(|c| ag[(2, c)] * sol.qdd[c]).sum::<f64>() + bias[2]) / model.total_mass;
    // K_p,z = 50 on a 5 cm error: about −2.5 m/s², unloaded from the feet.
    assert!(czdd < -1.5 && czdd > -3.0, "CoM z̈ = {czdd}");
    let fz: f64 = sol.forces.iter().map(|f| f.z).sum();
    assert!(fz < model.total_mass * 9.81 * 0.9);
}

/// `½xᵀPx + cᵀx` of the last assembled problem (P's upper triangle, as the solver reads it).
fn cost(qp: &FixedQp, x: &[f64]) -> f64 {
    let n = qp.n();
    let mut j: f64 = qp.c.iter().zip(x).map(|(a, b)| a * b).sum();
    for r in 0..n {
        j += 0.5 * qp.p_dense[r * n + r] * x[r] * x[r];
        for c in r + 1..n {
            j += qp.p_dense[r * n + c] * x[r] * x[c];
        }
    }
    j
}

#[test]
fn exported_problem_reads_back_rebuilds_and_solves_to_the_same_solution() {
    use crate::export::{QpRecord, write_record};
    let model = load_default().unwrap();
    let q = stand_q(&model);
    let mut v = vec![0.0; NV];
    let mut w = wbc(&model);
    let settings = SolverSettings::default();
    for step in 0..3 {
        v[6 + step] = 0.2 * step as f64;
        w.update_model(&model, &q, &v);
        let mut inp = input(&w, &q, &v, [true, true, step != 1, true]);
        inp.com.pos.x += 0.01 * step as f64;
        let sol = w.solve(&model, &inp).unwrap();
        let (info, ok) = w.take_last_solve().unwrap();
        assert!(ok);
        assert_eq!(info, sol.info);
        let mut buf = Vec::new();
        write_record(
            &mut buf,
            w.qp(),
            &BLOCKS,
            step as u64,
            0.5,
            &info,
            Some(&w.qp().x[..]),
        )
        .unwrap();
        let text = String::from_utf8(buf).unwrap();
        assert_eq!(text.lines().count(), 1);
        let rec = QpRecord::parse(text.trim_end()).unwrap();
        // Every f64 survives the JSON round trip exactly.
        let (p, c, a, b) = w.qp().csc();
        assert_eq!(rec.p.nzval, p.nzval);
        assert_eq!(rec.p.rowval, p.rowval);
        assert_eq!(rec.a.nzval, a.nzval);
        assert_eq!(rec.a.colptr, a.colptr);
        assert_eq!(rec.q, c);
        assert_eq!(rec.b, b);
        assert_eq!((rec.n, rec.m, rec.zero, rec.nonneg), (84, 162, 26, 136));
        assert_eq!(rec.blocks["tau"], [38, 58]);
        assert_eq!(rec.blocks["slack"], [58, 78]);
        assert_eq!(rec.blocks["collision_slack"], [78, 84]);
        assert_eq!(rec.x.as_deref(), Some(&w.qp().x[..]));
        assert_eq!(rec.status, "Solved");
        let (status, x) = rec.solve(settings.clarabel()).unwrap();
        assert!(usable(status));
        if step == 0 {
            // The controller's first solve builds its solver from exactly this data: the
            // rebuilt problem gives the same solution bit for bit.
            assert_eq!(x, w.qp().x);
        } else {
            // Later solves update values in a solver equilibrated on the first problem; a
            // fresh solver scales differently, so the two agree to the solver tolerance: the
            // same cost, while x itself can differ along the flat directions of the cost
            // (those held only by the 1e-4 and 1e-3 regularisations).
            let (j, j_ref) = (cost(w.qp(), &x), cost(w.qp(), &w.qp().x));
            assert!(
                (j - j_ref).abs() < 1e-6 * j_ref.abs().max(1.0),
                "cost {j} vs {j_ref}"
            );
        }
    }
}

#[test]
fn the_export_ring_writes_every_kth_qp_in_order_up_to_its_limit() {
    use crate::export::{ExportOptions, QpExport, QpRecord};
    use std::sync::{Arc, Mutex};
    #[derive(Clone)]
    struct Shared(Arc<Mutex<Vec<u8>>>);
    impl std::io::Write for Shared {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
    let model = load_default().unwrap();
    let q = stand_q(&model);
    let v = vec![0.0; NV];
    let mut w = wbc(&model);
    let out = Shared(Arc::new(Mutex::new(Vec::new())));
    let options = ExportOptions {
        every: 2,
        max_records: 3,
        capacity: 2,
        blocking: true,
    };
    let (mut export, writer) =
        QpExport::start_with(Box::new(out.clone()), w.qp(), &BLOCKS, options).unwrap();
    let mut cs = vec![];
    for k in 0..9 {
        w.update_model(&model, &q, &v);
        let mut inp = input(&w, &q, &v, [true; 4]);
        inp.com.pos.z -= 0.002 * k as f64;
        w.solve(&model, &inp).unwrap();
        let (info, ok) = w.take_last_solve().unwrap();
        let queued = export.record(w.qp(), 0.002 * k as f64, &info, ok);
        assert_eq!(queued, k % 2 == 0 && k <= 4, "QP {k}");
        cs.push(w.qp().csc().1.to_vec());
    }
    assert_eq!(export.solves(), 9);
    drop(export);
    let summary = writer.finish().unwrap();
    assert_eq!((summary.written, summary.dropped), (3, 0));
    let text = String::from_utf8(out.0.lock().unwrap().clone()).unwrap();
    let recs: Vec<QpRecord> = text.lines().map(|l| QpRecord::parse(l).unwrap()).collect();
    assert_eq!(recs.iter().map(|r| r.seq).collect::<Vec<_>>(), [0, 2, 4]);
    for r in &recs {
        assert_eq!(r.q, cs[r.seq as usize]);
        assert_eq!(r.t, 0.002 * r.seq as f64);
    }
}

#[test]
fn the_condensed_qp_gives_the_full_qps_optimum_and_holds_the_dynamics() {
    let model = load_default().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(19);
    let q0 = stand_q(&model);
    let mut full = wbc(&model);
    let settings = SolverSettings {
        condensed: true,
        ..SolverSettings::default()
    };
    let mut cond = Wbc::new(&model, WbcParams::balancing(), settings).unwrap();
    let (mut worst_full, mut worst_cond) = (0.0f64, 0.0f64);
    for trial in 0..15 {
        let mut q = q0.clone();
        for k in 0..N_JOINTS {
            q[7 + k] += rng.random_range(-0.1..0.1);
        }
        let mut v: Vec<f64> = (0..NV).map(|_| rng.random_range(-0.5..0.5)).collect();
        if trial % 5 == 4 {
            // A knee at its lower limit, moving toward it: the joint-limit rows bind.
            let k = model.joint_index("right_knee_pitch").unwrap();
            q[7 + k] = model.lower_limits[k] + 0.005;
            v[6 + k] = -2.0;
        }
        let contact = if trial % 3 == 2 {
            [true, false, true, true]
        } else {
            [true; 4]
        };
        full.update_model(&model, &q, &v);
        let mut inp = input(&full, &q, &v, contact);
        inp.com.pos += Vec3::new(rng.random_range(-0.05..0.05), 0.0, -0.02);
        let a = full.solve(&model, &inp).unwrap();
        let b = cond.solve(&model, &inp).unwrap();
        // The same optimum: equal cost on the full problem (x itself is loose along the
        // directions only the small regularisations hold).
        let (ja, jb) = (cost(full.qp(), &full.qp().x), cost(full.qp(), &cond.qp().x));
        assert!(
            (ja - jb).abs() < 1e-6 * ja.abs().max(1.0),
            "trial {trial}: cost full {ja}, condensed {jb}"
        );
        let fz = |s: &WbcSolution| s.forces.iter().map(|f| f.z).sum::<f64>();
        // The total normal force (m(g + c̈_z)) to within the tolerance's looseness.
        assert!(
            (fz(&a) - fz(&b)).abs() < 1.0 + 5e-3 * fz(&a).abs(),
            "trial {trial}: Σf_z {} vs {}",
            fz(&a),
            fz(&b)
        );
        worst_full = worst_full.max(dynamics_residual(&model, &q, &v, &a));
        worst_cond = worst_cond.max(dynamics_residual(&model, &q, &v, &b));
        for (p, f) in b.forces.iter().enumerate() {
            if contact[p] {
                let tol = 1e-5 * (1.0 + f.z.abs());
                assert!(
                    f.z >= -tol && f.x.abs() <= 0.7 * f.z + tol,
                    "trial {trial}: {f:?}"
                );
            }
        }
        // The export sees the full problem and the expanded solution.
        assert_eq!((cond.qp().n(), cond.qp().m()), (84, 162));
        assert_eq!(&cond.qp().x[..NV], &b.qdd[..]);
    }
    // Both hold the dynamics to rounding: the interior point method meets linear equalities
    // exactly once it takes a full step, and the condensed form eliminates them through M.
    assert!(worst_full < 1e-9, "full dynamics residual {worst_full}");
    assert!(
        worst_cond < 1e-9,
        "condensed dynamics residual {worst_cond}"
    );
}

#[test]
fn joint_limit_bounds_stop_a_joint_at_its_limit_within_the_horizon() {
    let jl = JointLimits::default();
    let t = jl.horizon;
    // At rest on the upper limit: no acceleration toward it; free the other way.
    let (amin, amax) = jl.bounds(1.0, 0.0, -1.0, 1.0).unwrap();
    assert_eq!(amax, 0.0);
    assert!(amin < -100.0);
    // Moving toward the limit: constant q̈_max from (q, v) reaches the limit exactly at T.
    for (q, v) in [(0.9, 1.0), (0.5, 3.0), (0.99, -0.5), (1.02, 0.0)] {
        let (_, amax) = jl.bounds(q, v, -1.0, 1.0).unwrap();
        let q_t = q + v * t + 0.5 * amax * t * t;
        if amax < (jl.velocity_max - v) / t {
            assert!((q_t - 1.0).abs() < 1e-12, "q {q} v {v}: q(T) = {q_t}");
        }
    }
    // The velocity bound: at the speed limit, no further acceleration.
    let (_, amax) = jl.bounds(0.0, jl.velocity_max, -10.0, 10.0).unwrap();
    assert!(amax.abs() < 1e-12);
    // Margin moves the limit inward; off gives no bounds.
    let m = JointLimits { margin: 0.1, ..jl };
    assert_eq!(m.bounds(0.9, 0.0, -1.0, 1.0).unwrap().1, 0.0);
    assert_eq!(JointLimits::OFF.bounds(0.0, 0.0, -1.0, 1.0), None);
    assert!(
        JointLimits {
            horizon: -1.0,
            ..jl
        }
        .validate()
        .is_err()
    );
    assert!(
        JointLimits {
            slack_weight: 0.0,
            ..jl
        }
        .validate()
        .unwrap_err()
        .contains("slack_weight")
    );
}

/// A posture target beyond a joint's limit: without the rows the QP accelerates the joint past
/// it; with them the joint's q̈ meets its bound and no slack is used.
#[test]
fn a_posture_target_beyond_a_limit_is_held_at_the_bound() {
    let model = load_default().unwrap();
    let q0 = stand_q(&model);
    let k = model.joint_index("left_elbow_pitch").unwrap();
    let (lo, hi) = (model.lower_limits[k], model.upper_limits[k]);
    let mut q = q0.clone();
    q[7 + k] = hi - 0.01;
    let mut v = vec![0.0; NV];
    v[6 + k] = 1.0;
    let mut w = wbc(&model);
    let mut off = wbc(&model);
    off.set_joint_limits(JointLimits::OFF).unwrap();
    w.update_model(&model, &q, &v);
    let mut inp = input(&w, &q, &v, [true; 4]);
    inp.arm_posture[k - 10] = hi + 0.5;
    let a = w.solve(&model, &inp).unwrap();
    let b = off.solve(&model, &inp).unwrap();
    let (_, amax) = JointLimits::default()
        .bounds(q[7 + k], v[6 + k], lo, hi)
        .unwrap();
    assert!(amax < -20.0, "bound {amax}");
    assert!(b.qdd[6 + k] > 0.0, "unconstrained q̈ {}", b.qdd[6 + k]);
    assert!(
        a.qdd[6 + k] <= amax + 1e-6,
        "q̈ {} > bound {amax}",
        a.qdd[6 + k]
    );
    assert!(a.limit_slack < 1e-6, "slack {}", a.limit_slack);
    assert!(dynamics_residual(&model, &q, &v, &a) < 1e-6);
}

/// When the torque limits cannot meet a bound, the slack keeps the problem feasible and the
/// joint is stopped as hard as the torques allow.
#[test]
fn an_unreachable_bound_is_met_through_the_slack_at_the_torque_limit() {
    let model = load_default().unwrap();
    let q0 = stand_q(&model);
    let k = model.joint_index("left_knee_pitch").unwrap();
    let mut q = q0.clone();
    q[7 + k] = model.lower_limits[k];
    let mut v = vec![0.0; NV];
    v[6 + k] = -40.0;
    let mut w = wbc(&model);
    w.update_model(&model, &q, &v);
    // Left foot in the air: the knee's deceleration comes from its torque alone.
    let inp = input(&w, &q, &v, [false, false, true, true]);
    let sol = w.solve(&model, &inp).unwrap();
    assert!(sol.limit_slack > 1.0, "slack {}", sol.limit_slack);
    assert!(
        // The knee pushes near its limit (the other leg joints share the work through coupling).
        sol.tau[k] >= 0.95 * model.effort_limits[k],
        "knee torque {} of {}",
        sol.tau[k],
        model.effort_limits[k]
    );
    assert!(sol.qdd[6 + k] > 100.0, "knee q̈ {}", sol.qdd[6 + k]);
}

/// A capsule of `models/artemis-collision.toml` on the body of link `link`.
fn capsule(
    model: &Model,
    link: &str,
    a: [f64; 3],
    b: [f64; 3],
    radius: f64,
) -> collision::BodyCapsule {
    let fr = &model.frames[model.frame_index(link).unwrap()];
    let to_body = |p: [f64; 3]| fr.placement.r * Vec3::from(p) + fr.placement.t;
    collision::BodyCapsule {
        body: fr.body,
        a: to_body(a),
        b: to_body(b),
        radius,
    }
}

fn adductors(model: &Model) -> [collision::BodyCapsule; 2] {
    [
        capsule(
            model,
            "left_adductor",
            [0.0; 3],
            [0.0, 0.008, -0.1455],
            0.05,
        ),
        capsule(
            model,
            "right_adductor",
            [0.0; 3],
            [0.0, -0.008, -0.1455],
            0.05,
        ),
    ]
}

const ON: collision::Avoidance = collision::Avoidance {
    activation: 1.0,
    min_distance: 0.02,
    kp: 400.0,
    kd: 40.0,
    slack_weight: 1e3,
};

#[test]
fn collision_distance_rate_and_acceleration_match_finite_differences() {
    let model = load_default().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut w = wbc(&model);
    let pair = adductors(&model);
    w.set_collision_pairs(&[pair], ON).unwrap();
    let mut d = Data::new(&model);
    for _ in 0..8 {
        let mut q = stand_q(&model);
        for k in 0..N_JOINTS {
            q[7 + k] += rng.random_range(-0.3..0.3);
        }
        let v: Vec<f64> = (0..NV).map(|_| rng.random_range(-1.0..1.0)).collect();
        let a: Vec<f64> = (0..NV).map(|_| rng.random_range(-1.0..1.0)).collect();
        w.update_model(&model, &q, &v);
        let ps = w.state().pairs[0];
        // The witness points and the normal at s = 0, as material points of their bodies.
        let world = |d: &Data, c: &collision::BodyCapsule| {
            let o = &d.o_mi[c.body];
            (o.r * c.a + o.t, o.r * c.b + o.t)
        };
        artemis_model::forward_kinematics(&model, &mut d, &q, None);
        let ((p1, q1), (p2, q2)) = (world(&d, &pair[0]), world(&d, &pair[1]));
        let (s, t) = collision::closest_segment_params(p1, q1, p2, q2);
        let (c1, c2) = (p1 + (q1 - p1) * s, p2 + (q2 - p2) * t);
        let n = (c1 - c2).normalize();
        let local = |c: &collision::BodyCapsule, p: Vec3| {
            let o = &d.o_mi[c.body];
            o.r.transpose() * (p - o.t)
        };
        let (l1, l2) = (local(&pair[0], c1), local(&pair[1], c2));
        let at = |d: &mut Data, s: f64| {
            let dv: Vec<f64> = (0..NV).map(|k| v[k] * s + 0.5 * a[k] * s * s).collect();
            let mut qs = vec![0.0; model.nq];
            integrate(&model, &q, &dv, 1.0, &mut qs);
            artemis_model::forward_kinematics(&model, d, &qs, None);
            let ((p1, q1), (p2, q2)) = (world(d, &pair[0]), world(d, &pair[1]));
            let (s, t) = collision::closest_segment_params(p1, q1, p2, q2);
            let dist =
                (p1 + (q1 - p1) * s - p2 - (q2 - p2) * t).norm() - pair[0].radius - pair[1].radius;
            let m = |c: &collision::BodyCapsule, l: Vec3| {
                let o = &d.o_mi[c.body];
                o.r * l + o.t
            };
            (dist, n.dot(&(m(&pair[0], l1) - m(&pair[1], l2))))
        };
        let h = 1e-5;
        let (dp, gp) = at(&mut d, h);
        let (dm, gm) = at(&mut d, -h);
        let (d0, g0) = at(&mut d, 0.0);
        assert!(
            (d0 - ps.distance).abs() < 1e-12,
            "distance {d0} vs {}",
            ps.distance
        );
        let rate = (dp - dm) / (2.0 * h);
        assert!(
            (rate - ps.rate).abs() < 1e-6,
            "ḋ: finite difference {rate}, model {}",
            ps.rate
        );
        // nᵀ(p̈₁ − p̈₂) of the material points: J_d a + J̇_d v exactly.
        let acc = (gp - 2.0 * g0 + gm) / (h * h);
        let jd = w.pair_rows[0];
        let predicted: f64 = jd.iter().zip(&a).map(|(x, y)| x * y).sum::<f64>() + ps.bias;
        assert!(
            (acc - predicted).abs() < 1e-3 * (1.0 + acc.abs()),
            "nᵀ(p̈₁ − p̈₂): finite difference {acc}, model {predicted}"
        );
    }
}

#[test]
fn the_avoidance_row_decelerates_a_closing_pair_and_is_loose_when_far_or_off() {
    let model = load_default().unwrap();
    let q = stand_q(&model);
    let pair = adductors(&model);
    let mut w = wbc(&model);
    w.set_collision_pairs(&[pair], ON).unwrap();
    let mut off = wbc(&model);
    off.set_collision_pairs(&[pair], collision::Avoidance::OFF)
        .unwrap();
    // Both hips yaw and roll inward: the adductors close at several cm/s.
    let mut v = vec![0.0; NV];
    w.update_model(&model, &q, &v);
    let jd = w.pair_rows[0];
    for k in 0..10 {
        v[6 + k] = -jd[6 + k].signum() * 3.0 * (jd[6 + k].abs() > 1e-3) as i32 as f64;
    }
    w.update_model(&model, &q, &v);
    let ps = w.state().pairs[0];
    assert!(ps.rate < -0.05, "closing rate {}", ps.rate);
    // The right foot is up (no swing task): its leg is free to open the gap.
    let inp = input(&w, &q, &v, [true, true, false, false]);
    let b = off.solve(&model, &inp).unwrap();
    let jd = w.pair_rows[0];
    let ddot =
        |x: &[f64; NV]| -> f64 { jd.iter().zip(x).map(|(j, q)| j * q).sum::<f64>() + ps.bias };
    // Damping that asks 3 m/s² more separation than the other tasks give (min_distance at
    // the current distance, so only kd acts): the row must bind, and it can be met.
    let on = collision::Avoidance {
        activation: 1.0,
        min_distance: ps.distance,
        kp: 400.0,
        kd: (ddot(&b.qdd) + 0.5) / -ps.rate,
        // Above what the balance tasks lose by opening the gap on a line foot (at 1e3 the
        // row takes 3 % of it and the slack the rest), so that the row is met exactly.
        slack_weight: 1e5,
    };
    assert!(on.kd > 0.0, "kd {}", on.kd);
    w.set_collision_pairs(&[pair], on).unwrap();
    let a = w.solve_prepared(&model, &inp).unwrap();
    let need = -on.bound(ps.distance, ps.rate).unwrap();
    assert!(
        ddot(&b.qdd) < need - 0.4,
        "without the row d̈ = {}",
        ddot(&b.qdd)
    );
    assert!(
        ddot(&a.qdd) >= need - 1e-5 - a.collision_slack,
        "d̈ = {} < {need} (slack {})",
        ddot(&a.qdd),
        a.collision_slack
    );
    assert!(a.collision_slack < 1e-6, "slack {}", a.collision_slack);
    assert!(dynamics_residual(&model, &q, &v, &a) < 1e-6);
    // Beyond `activation` the row is loose: the same solution as with the rows off.
    let mut far = wbc(&model);
    far.set_collision_pairs(
        &[pair],
        collision::Avoidance {
            activation: ps.distance * 0.5,
            min_distance: 0.0,
            ..on
        },
    )
    .unwrap();
    let c = far.solve(&model, &inp).unwrap();
    // A pair set not to be held (RUN's choice) is loose too, and still measured.
    w.hold_collision_pairs([false; collision::MAX_PAIRS]);
    let e = w.solve(&model, &inp).unwrap();
    assert_eq!(w.state().pairs[0].distance, ps.distance);
    for x in [&c, &e] {
        for k in 0..NV {
            // Within the interior point's tolerance (one more loose row moves its path a little).
            let tol = 1e-4 * (1.0 + b.qdd[k].abs());
            assert!(
                (x.qdd[k] - b.qdd[k]).abs() < tol,
                "q̈[{k}] {} vs {}",
                x.qdd[k],
                b.qdd[k]
            );
        }
    }
}

#[test]
fn collision_settings_and_pairs_are_validated() {
    let model = load_default().unwrap();
    let mut w = wbc(&model);
    let pair = adductors(&model);
    let bad = collision::Avoidance {
        min_distance: 2.0,
        ..ON
    };
    let e = w.set_collision_pairs(&[pair], bad).unwrap_err().to_string();
    assert!(e.contains("min_distance"), "{e}");
    let same = [pair[0], pair[0]];
    let e = w.set_collision_pairs(&[same], ON).unwrap_err().to_string();
    assert!(e.contains("two bodies"), "{e}");
    let e = w
        .set_collision_pairs(&[pair; collision::MAX_PAIRS + 1], ON)
        .unwrap_err()
        .to_string();
    assert!(e.contains("at most"), "{e}");
}
