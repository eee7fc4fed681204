//! The 1 kHz tick must not allocate: count allocations around many suite ticks, including trips,
//! halted ticks and re-arms. Own test binary, so no other test allocates concurrently.

use artemis_safety::{
    CommandMode, CommandView, InputTracker, JointLimits, JointStateView, N_JOINTS, SafetyConfig,
    SafetySuite,
};

#[global_allocator]
static GLOBAL: artemis_alloc_count::Counting = artemis_alloc_count::Counting;

#[test]
fn suite_tick_does_not_allocate() {
    let cfg = SafetyConfig::from_file(
        concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/safety.toml"),
        false,
    )
    .unwrap();
    let limits = JointLimits::new([-3.0; N_JOINTS], [3.0; N_JOINTS], [100.0; N_JOINTS]).unwrap();
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let collision = artemis_safety::checks::SelfCollision::from_files(
        format!("{root}/models/artemis.urdf"),
        format!("{root}/{}", cfg.collision.shapes.display()),
        &cfg.collision.ignore,
    )
    .unwrap();
    let mut suite = SafetySuite::with_all_checks(limits, &cfg, collision);
    assert_eq!(suite.check_names().last(), Some("self_collision"));
    let mut tracker = InputTracker::new();
    let mut js = JointStateView::default();
    // Standing posture, so self-collision evaluates every pair without tripping.
    for leg in [0, 5] {
        js.q[leg + 2] = -0.4;
        js.q[leg + 3] = 0.93;
        js.q[leg + 4] = -0.53;
    }
    js.q[11] = -1.45;
    js.q[15] = 1.45;
    let mut cmd = CommandView {
        mode: CommandMode::Command,
        ..Default::default()
    };
    let before = artemis_alloc_count::allocations();
    let mut trips = 0;
    for t in 1..=5000u64 {
        // An actuator fault at 4000 and a folded elbow (forearm into the torso) at 4500.
        js.error[13] = if t == 4000 { 0x10 } else { 0 };
        js.q[13] = if t == 4500 { -1.5 } else { 0.0 };
        tracker.on_joint_state(t, t * 1_000_000, &js);
        if t % 2 == 0 {
            tracker.on_imu(&Default::default());
        }
        tracker.on_controller_status();
        // Commands stop between ticks 2000 and 2100, and one is NaN at 3000.
        if !(2000..2100).contains(&t) {
            cmd.source_seq = t - 1;
            cmd.q_des = js.q;
            cmd.q_des[0] = if t == 3000 { f64::NAN } else { 0.0 };
            tracker.on_command(&cmd);
        }
        let input = *tracker.input(t * 1_000_000 + 500_000);
        if suite.tick(&input).is_some() {
            trips += 1;
        }
        if suite.state().is_halted() && t % 50 == 0 {
            let _ = suite.request_rearm();
        }
    }
    let after = artemis_alloc_count::allocations();
    assert!(trips > 0, "the scenario must exercise trips");
    assert_eq!(suite.latch().trip_count(), 4);
    assert_eq!(after - before, 0, "the safety tick allocated");
}
