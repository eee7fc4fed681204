//! Allocation in a steady WBC solve (DEVELOPERS.md: hot loops do not allocate). The first solve
//! builds clarabel's factorisation and allocates; later ones, contact changes included, only
//! update values. Our part (model quantities, assembly, the value updates) allocates nothing.
//! clarabel 0.11's `solve` itself makes one small allocation per call, which we cannot avoid
//! without patching it: `DefaultInfo::reset` clears its "solve" timer's sub-timer map, which
//! drops the nested "IP iteration" map, and the first sub-timer of the next solve allocates it
//! anew. One test per binary, so the counting allocator sees only this work.

use artemis_model::spatial::Vec3;
use artemis_wbc::{Ref3, SolverSettings, Wbc, WbcInput, WbcParams};

#[global_allocator]
static GLOBAL: artemis_alloc_count::Counting = artemis_alloc_count::Counting;

#[test]
fn steady_solves_do_not_allocate() {
    // The full QP, then the condensed one (q̈ eliminated: a Cholesky of M and products on
    // preallocated buffers before the solve).
    for condensed in [false, true] {
        steady(condensed);
    }
}

fn steady(condensed: bool) {
    let model = artemis_model::load_default().unwrap();
    let mut q = model.neutral();
    for (name, x) in [
        ("hip_pitch", -0.4),
        ("knee_pitch", 0.93),
        ("ankle_pitch", -0.53),
    ] {
        for side in ["left", "right"] {
            q[7 + model.joint_index(&format!("{side}_{name}")).unwrap()] = x;
        }
    }
    q[2] = 0.88;
    let mut v = vec![0.0; model.nv];
    let settings = SolverSettings {
        condensed,
        ..SolverSettings::default()
    };
    let mut wbc = Wbc::new(&model, WbcParams::balancing(), settings).unwrap();
    wbc.update_model(&model, &q, &v);
    let st = *wbc.state();
    let solve = |wbc: &mut Wbc, q: &[f64], v: &[f64], contact: [bool; 4]| {
        let inp = WbcInput {
            q,
            v,
            contact,
            com: Ref3 {
                pos: st.com + Vec3::new(0.01, 0.0, -0.01),
                ..Default::default()
            },
            body_rotation: artemis_model::base_placement(q).r,
            body_angular: (Vec3::zeros(), Vec3::zeros()),
            stance_points: st.points,
            swing: [None, None],
            arm_posture: [0.0; 8],
            head_posture: [0.0; 2],
        };
        wbc.solve(&model, &inp).unwrap();
    };
    solve(&mut wbc, &q, &v, [true; 4]);
    // The model quantities alone: nothing.
    let ((), n) = artemis_alloc_count::count(|| {
        for _ in 0..5 {
            wbc.update_model(&model, &q, &v);
        }
    });
    assert_eq!(n, 0, "allocations in update_model (condensed {condensed})");
    let before = artemis_alloc_count::allocations();
    for k in 0..20 {
        v[6 + k % 20] = 0.01 * k as f64;
        let contact = [true, k % 3 != 0, true, k % 5 != 0];
        solve(&mut wbc, &q, &v, contact);
    }
    // Whole solves: clarabel's one timer map per solve, and nothing else.
    let n = artemis_alloc_count::allocations() - before;
    assert!(
        n <= 20,
        "{n} allocations in 20 steady solves (clarabel's timers make 20; condensed {condensed})"
    );
}
