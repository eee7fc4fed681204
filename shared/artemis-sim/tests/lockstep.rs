//! The lockstep handshake with real iceoryx2 ports: a fake controller and a fake safety
//! process answer from another thread (each with its own node, as separate processes would).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread;
use std::time::{Duration, Instant};

use artemis_bus::{Bus, BusConfig};
use artemis_msgs::{
    AppliedMode, CommandMode, JointCommand, JointState, N_JOINTS, SafetyState, SafetyStatus,
};
use artemis_sim::testing::mini_robot_mjcf;
use artemis_sim::{MujocoSim, SimConfig, SimMode, SimRunner};

#[derive(Clone, Copy)]
struct Peers {
    controller: bool,
    safety: bool,
    /// The controller stays silent for JointState seqs in this range.
    controller_gap: (u64, u64),
    /// The peers open their ports only after this long (processes started one after another).
    start_delay_ms: u64,
}

/// Answers every JointState with a command for that tick and/or a safety status for it.
fn spawn_peers(
    cfg: BusConfig,
    peers: Peers,
    stop: Arc<AtomicBool>,
    ready: Arc<AtomicU64>,
) -> thread::JoinHandle<()> {
    thread::spawn(move || {
        thread::sleep(Duration::from_millis(peers.start_delay_ms));
        let bus = Bus::open("fake_peers", &cfg).unwrap();
        let mut js_sub = bus.subscriber::<JointState>().unwrap();
        let js_wake = bus.wakeup::<JointState>().unwrap();
        let mut cmd_pub = bus.publisher::<JointCommand>().unwrap();
        let mut st_pub = bus.publisher::<SafetyStatus>().unwrap();
        ready.store(1, Ordering::SeqCst);
        let mut cmd = JointCommand::default();
        cmd.set_mode(CommandMode::Command);
        cmd.kp = [50.0; N_JOINTS];
        cmd.kd = [2.0; N_JOINTS];
        let mut st = SafetyStatus::default();
        st.set_state(SafetyState::Ok);
        while !stop.load(Ordering::SeqCst) {
            js_wake.wait_timeout(Duration::from_millis(5)).unwrap();
            while let Some(js) = js_sub.receive().unwrap() {
                let k = js.header.seq;
                let silent = k >= peers.controller_gap.0 && k < peers.controller_gap.1;
                if peers.controller && !silent {
                    cmd.source_seq = k;
                    cmd.q_des[3] = 0.3; // something the ground truth can tell apart
                    cmd_pub.publish(&cmd).unwrap();
                }
                if peers.safety {
                    st.tick = k;
                    st.heartbeat += 1;
                    st_pub.publish(&st).unwrap();
                }
            }
        }
    })
}

fn lockstep_config(wait_ms: f64, startup_wait_ms: f64) -> SimConfig {
    let mut c = SimConfig {
        mode: SimMode::Lockstep,
        initial_base_height: 0.2,
        ..SimConfig::default()
    };
    c.lockstep.wait_ms = wait_ms;
    c.lockstep.startup_wait_ms = startup_wait_ms;
    c.imu.noiseless = false;
    c
}

struct Run {
    reports: Vec<artemis_sim::TickReport>,
    counters: artemis_sim::Counters,
    final_qpos_knee: f64,
    elapsed: Duration,
    held_at_end: bool,
}

fn run(peers: Peers, ticks: u64, wait_ms: f64) -> Run {
    run_with(peers, ticks, lockstep_config(wait_ms, 0.0))
}

fn run_with(peers: Peers, ticks: u64, config: SimConfig) -> Run {
    let cfg = BusConfig::unique_for_test("lockstep");
    let bus = Bus::open("sim", &cfg).unwrap();
    let sim = MujocoSim::from_xml_string(&mini_robot_mjcf()).unwrap();
    let mut runner = SimRunner::new(&bus, sim, &config).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let ready = Arc::new(AtomicU64::new(0));
    let h = spawn_peers(cfg, peers, stop.clone(), ready.clone());
    while peers.start_delay_ms == 0 && ready.load(Ordering::SeqCst) == 0 {
        thread::sleep(Duration::from_millis(1));
    }
    let t0 = Instant::now();
    let reports = (0..ticks).map(|_| runner.step().unwrap()).collect();
    let elapsed = t0.elapsed();
    stop.store(true, Ordering::SeqCst);
    h.join().unwrap();
    let mut q = [0.0; N_JOINTS];
    let mut dq = [0.0; N_JOINTS];
    runner.sim().joints(&mut q, &mut dq);
    Run {
        reports,
        counters: runner.counters(),
        final_qpos_knee: q[3],
        elapsed,
        held_at_end: runner.is_held(),
    }
}

const ALL: Peers = Peers {
    controller: true,
    safety: true,
    controller_gap: (0, 0),
    start_delay_ms: 0,
};

#[test]
fn handshake_advances_tick_by_tick_and_is_deterministic() {
    let a = run(ALL, 300, 200.0);
    assert_eq!(a.counters.ticks, 300);
    assert_eq!(a.counters.controller_misses, 0, "{:?}", a.counters);
    assert_eq!(a.counters.safety_misses, 0);
    assert_eq!(a.counters.fallback_damping_ticks, 0);
    for (i, r) in a.reports.iter().enumerate() {
        assert_eq!(r.tick, i as u64 + 1);
        assert!(r.controller_answered && r.safety_answered);
        assert_eq!(r.decision.applied, AppliedMode::Command);
        assert_eq!(r.decision.command_age, Some(0), "tick {}", r.tick);
    }
    // The PD command drove the knee towards 0.3 rad.
    assert!(
        (a.final_qpos_knee - 0.3).abs() < 0.05,
        "{}",
        a.final_qpos_knee
    );
    // Same inputs, same ticks: the same trajectory, bit for bit.
    let b = run(ALL, 300, 200.0);
    assert_eq!(a.final_qpos_knee.to_bits(), b.final_qpos_knee.to_bits());
}

#[test]
fn silent_controller_does_not_freeze_the_sim_and_it_damps() {
    let peers = Peers {
        controller: false,
        ..ALL
    };
    let wait_ms = 20.0;
    let r = run(peers, 200, wait_ms);
    assert_eq!(r.counters.ticks, 200);
    assert_eq!(r.counters.controller_misses, 200);
    assert_eq!(r.counters.safety_misses, 0);
    assert!(
        r.reports
            .iter()
            .all(|t| t.decision.applied == AppliedMode::FallbackDamping)
    );
    assert_eq!(r.counters.fallback_damping_ticks, 200);
    // The silent controller is waited for only until it has missed 3 ticks in a row, not on
    // every tick (which would take 200 × 20 ms = 4 s of wall clock).
    assert_eq!(r.counters.controller_timeouts, 3);
    assert_eq!(r.counters.safety_timeouts, 0);
}

#[test]
fn controller_gap_shows_up_as_command_age_and_then_fallback() {
    let peers = Peers {
        controller_gap: (50, 90),
        ..ALL
    };
    let r = run(peers, 150, 20.0);
    let at = |k: u64| r.reports[(k - 1) as usize];
    assert_eq!(at(49).decision.command_age, Some(0));
    // Ages grow tick by tick while it is silent (deterministic, in sim ticks) ...
    assert_eq!(at(55).decision.command_age, Some(6));
    assert_eq!(at(55).decision.applied, AppliedMode::Command);
    // ... until the command is older than command_stale_ticks (20): the sim damps by itself.
    assert_eq!(at(69).decision.applied, AppliedMode::Command);
    assert_eq!(at(70).decision.applied, AppliedMode::FallbackDamping);
    assert!(!at(70).controller_answered);
    // When it speaks again it is waited for and applied again.
    for k in 95..=150 {
        assert!(at(k).controller_answered, "tick {k}");
        assert_eq!(at(k).decision.applied, AppliedMode::Command, "tick {k}");
    }
    assert_eq!(r.counters.controller_misses, 40);
    // Waited until the deadline only for the first 3 silent ticks.
    assert_eq!(r.counters.controller_timeouts, 3);
}

#[test]
fn dead_safety_makes_the_sim_damp_on_its_own() {
    let peers = Peers {
        safety: false,
        ..ALL
    };
    let r = run(peers, 60, 20.0);
    assert_eq!(r.counters.safety_misses, 60);
    assert_eq!(r.counters.safety_timeouts, 3);
    assert!(
        r.reports
            .iter()
            .all(|t| t.decision.applied == AppliedMode::FallbackDamping)
    );
}

#[test]
fn peers_started_later_join_at_tick_one() {
    let peers = Peers {
        start_delay_ms: 300,
        ..ALL
    };
    let r = run_with(peers, 50, lockstep_config(20.0, 10_000.0));
    assert_eq!(r.counters.controller_misses, 0, "{:?}", r.counters);
    assert_eq!(r.counters.safety_misses, 0);
    assert!(r.reports[0].controller_answered && r.reports[0].safety_answered);
    assert!(
        r.reports
            .iter()
            .all(|t| t.decision.applied == AppliedMode::Command)
    );
    assert!(r.elapsed >= Duration::from_millis(250), "{:?}", r.elapsed);
}

#[test]
fn robot_is_held_until_the_first_command_mode_command() {
    // Without a controller the robot stays where it started (a gantry), damped or not.
    let peers = Peers {
        controller: false,
        ..ALL
    };
    let cfg = BusConfig::unique_for_test("held");
    let bus = Bus::open("sim", &cfg).unwrap();
    let sim = MujocoSim::from_xml_string(&mini_robot_mjcf()).unwrap();
    let mut runner = SimRunner::new(&bus, sim, &lockstep_config(20.0, 0.0)).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let ready = Arc::new(AtomicU64::new(0));
    let h = spawn_peers(cfg, peers, stop.clone(), ready.clone());
    while ready.load(Ordering::SeqCst) == 0 {
        thread::sleep(Duration::from_millis(1));
    }
    let mut gt = artemis_msgs::SimGroundTruth::default();
    for _ in 0..300 {
        runner.step().unwrap();
    }
    runner.sim().fill_ground_truth(&mut gt);
    stop.store(true, Ordering::SeqCst);
    h.join().unwrap();
    assert!(runner.is_held());
    assert!(
        (gt.base_position[2] - 0.2).abs() < 1e-9,
        "{:?}",
        gt.base_position
    );
    // With a controller the hold ends at the first applied command and the base drops.
    let r = run(ALL, 300, 200.0);
    assert!(!r.held_at_end);
}

#[test]
fn a_push_sent_on_the_bus_moves_the_base_and_bad_ones_are_counted() {
    let cfg = BusConfig::unique_for_test("push");
    let bus = Bus::open("sim", &cfg).unwrap();
    let sim = MujocoSim::from_xml_string(&mini_robot_mjcf()).unwrap();
    let mut runner = SimRunner::new(&bus, sim, &lockstep_config(200.0, 0.0)).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let ready = Arc::new(AtomicU64::new(0));
    let h = spawn_peers(cfg.clone(), ALL, stop.clone(), ready.clone());
    while ready.load(Ordering::SeqCst) == 0 {
        thread::sleep(Duration::from_millis(1));
    }
    let operator = Bus::open("operator", &cfg).unwrap();
    let mut push_pub = operator.publisher::<artemis_msgs::SimPush>().unwrap();
    let mut gt = artemis_msgs::SimGroundTruth::default();
    for _ in 0..500 {
        runner.step().unwrap();
    }
    runner.sim().fill_ground_truth(&mut gt);
    let y0 = gt.base_position[1];
    push_pub
        .publish(&artemis_msgs::SimPush::new(
            "no_such_body",
            [0.0, 400.0, 0.0],
            0.1,
        ))
        .unwrap();
    runner.step().unwrap();
    push_pub
        .publish(&artemis_msgs::SimPush::new("body", [0.0, 400.0, 0.0], 0.1))
        .unwrap();
    runner.step().unwrap();
    assert!(runner.active_push().is_some());
    for _ in 0..99 {
        runner.step().unwrap();
    }
    assert_eq!(runner.active_push(), None);
    runner.sim().fill_ground_truth(&mut gt);
    stop.store(true, Ordering::SeqCst);
    h.join().unwrap();
    let c = runner.counters();
    assert_eq!(
        (c.pushes, c.pushes_unknown_body, c.pushes_rejected),
        (1, 1, 0)
    );
    assert!(gt.base_position[1] - y0 > 0.005, "{:?}", gt.base_position);
    assert!(gt.base_lin_vel[1] > 0.05, "{:?}", gt.base_lin_vel);
}

/// A controller that always commands and a safety whose state the test sets (0 OK, 1 latched).
fn spawn_switchable_peers(
    cfg: BusConfig,
    latched: Arc<AtomicU64>,
    stop: Arc<AtomicBool>,
    ready: Arc<AtomicU64>,
) -> thread::JoinHandle<()> {
    thread::spawn(move || {
        let bus = Bus::open("fake_peers", &cfg).unwrap();
        let mut js_sub = bus.subscriber::<JointState>().unwrap();
        let js_wake = bus.wakeup::<JointState>().unwrap();
        let mut cmd_pub = bus.publisher::<JointCommand>().unwrap();
        let mut st_pub = bus.publisher::<SafetyStatus>().unwrap();
        ready.store(1, Ordering::SeqCst);
        let mut cmd = JointCommand::default();
        cmd.set_mode(CommandMode::Command);
        let mut st = SafetyStatus::default();
        while !stop.load(Ordering::SeqCst) {
            js_wake.wait_timeout(Duration::from_millis(5)).unwrap();
            while let Some(js) = js_sub.receive().unwrap() {
                cmd.source_seq = js.header.seq;
                cmd_pub.publish(&cmd).unwrap();
                st.set_state(if latched.load(Ordering::SeqCst) == 1 {
                    SafetyState::HaltDamping
                } else {
                    SafetyState::Ok
                });
                st.tick = js.header.seq;
                st.heartbeat += 1;
                st_pub.publish(&st).unwrap();
            }
        }
    })
}

#[test]
fn a_reset_on_the_bus_holds_the_robot_until_a_command_after_a_re_arm() {
    use artemis_msgs::{SimAction, SimCommand, SimGroundTruth};
    let cfg = BusConfig::unique_for_test("reset");
    let bus = Bus::open("sim", &cfg).unwrap();
    let sim = MujocoSim::from_xml_string(&mini_robot_mjcf()).unwrap();
    let mut runner = SimRunner::new(&bus, sim, &lockstep_config(200.0, 0.0)).unwrap();
    let (stop, ready) = (
        Arc::new(AtomicBool::new(false)),
        Arc::new(AtomicU64::new(0)),
    );
    let latched = Arc::new(AtomicU64::new(0));
    let h = spawn_switchable_peers(cfg.clone(), latched.clone(), stop.clone(), ready.clone());
    while ready.load(Ordering::SeqCst) == 0 {
        thread::sleep(Duration::from_millis(1));
    }
    let operator = Bus::open("operator", &cfg).unwrap();
    let mut sim_pub = operator.publisher::<SimCommand>().unwrap();
    let mut js_sub = operator.subscriber::<JointState>().unwrap();
    let mut gt_sub = operator.subscriber::<SimGroundTruth>().unwrap();
    let mut gt = SimGroundTruth::default();
    let steps = |runner: &mut SimRunner, n: usize| {
        for _ in 0..n {
            runner.step().unwrap();
        }
    };
    // The zero-gain commands release the start-up hold; the base drops from 0.2 m.
    steps(&mut runner, 300);
    assert!(!runner.is_held());
    runner.sim().fill_ground_truth(&mut gt);
    assert!(gt.base_position[2] < 0.19, "{:?}", gt.base_position);

    // Gantry commands are carried out and show in the ground truth; a bad height is refused.
    sim_pub
        .publish(&SimCommand::new(SimAction::GantryOn))
        .unwrap();
    let mut height = SimCommand::new(SimAction::GantryHeight);
    height.height = 1.9;
    sim_pub.publish(&height).unwrap();
    height.height = f64::NAN;
    sim_pub.publish(&height).unwrap();
    steps(&mut runner, 3);
    runner.sim().fill_ground_truth(&mut gt);
    assert_eq!((gt.gantry, gt.gantry_anchor[2]), (1, 1.9));
    assert_eq!(runner.counters().sim_commands_rejected, 1);
    sim_pub
        .publish(&SimCommand::new(SimAction::GantryOff))
        .unwrap();

    // Reset with safety OK and the controller still commanding: held until a re-arm.
    sim_pub.publish(&SimCommand::new(SimAction::Reset)).unwrap();
    steps(&mut runner, 200);
    runner.sim().fill_ground_truth(&mut gt);
    assert!(runner.is_held() && gt.gantry == 0);
    assert!(
        (gt.base_position[2] - 0.2).abs() < 1e-9,
        "{:?}",
        gt.base_position
    );
    assert_eq!(runner.counters().resets, 1);
    let mut last = None;
    while let Ok(Some(js)) = js_sub.receive() {
        last = Some(js);
    }
    assert_eq!(
        last.unwrap().resets,
        1,
        "joint states carry the discontinuity"
    );
    let mut last = None;
    while let Ok(Some(g)) = gt_sub.receive() {
        last = Some(g);
    }
    assert_eq!(last.unwrap().resets, 1);
    // Latched, then re-armed: the next applied command ends the hold.
    latched.store(1, Ordering::SeqCst);
    steps(&mut runner, 20);
    assert!(runner.is_held());
    latched.store(0, Ordering::SeqCst);
    steps(&mut runner, 20);
    assert!(!runner.is_held());
    stop.store(true, Ordering::SeqCst);
    h.join().unwrap();
}
