//! Per-tick code does not allocate: a counting allocator watches the sim's thread while it runs
//! lockstep ticks against peers answering from another thread. The only allocations are
//! iceoryx2 0.10's own, one small `Arc` per published sample (see artemis-bus's
//! `tests/alloc_probe.rs`), so the count must equal the number of samples sent.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread;
use std::time::Duration;

use artemis_bus::{Bus, BusConfig};
use artemis_msgs::{CommandMode, JointCommand, JointState, SafetyState, SafetyStatus};
use artemis_sim::testing::mini_robot_mjcf;
use artemis_sim::{MujocoSim, SimConfig, SimMode, SimRunner};

#[global_allocator]
static GLOBAL: artemis_alloc_count::Counting = artemis_alloc_count::Counting;

use artemis_alloc_count::allocations;

#[test]
fn lockstep_ticks_do_not_allocate() {
    let cfg = BusConfig::unique_for_test("noalloc");
    let bus = Bus::open("sim", &cfg).unwrap();
    let sim = MujocoSim::from_xml_string(&mini_robot_mjcf()).unwrap();
    let mut config = SimConfig {
        mode: SimMode::Lockstep,
        initial_base_height: 0.2,
        ..SimConfig::default()
    };
    config.lockstep.wait_ms = 200.0;
    config.lockstep.startup_wait_ms = 0.0;
    let mut runner = SimRunner::new(&bus, sim, &config).unwrap();

    let stop = Arc::new(AtomicBool::new(false));
    let stop2 = stop.clone();
    let peer_cfg = cfg.clone();
    let (tx, rx) = std::sync::mpsc::channel();
    let peers = thread::spawn(move || {
        let bus = Bus::open("peers", &peer_cfg).unwrap();
        let mut js = bus.subscriber::<JointState>().unwrap();
        let wake = bus.wakeup::<JointState>().unwrap();
        let mut cmd_pub = bus.publisher::<JointCommand>().unwrap();
        let mut st_pub = bus.publisher::<SafetyStatus>().unwrap();
        tx.send(()).unwrap();
        let mut cmd = JointCommand::default();
        cmd.set_mode(CommandMode::Command);
        let mut st = SafetyStatus::default();
        st.set_state(SafetyState::Ok);
        while !stop2.load(Ordering::SeqCst) {
            wake.wait_timeout(Duration::from_millis(5)).unwrap();
            while let Some(j) = js.receive().unwrap() {
                cmd.source_seq = j.header.seq;
                cmd_pub.publish(&cmd).unwrap();
                st.tick = j.header.seq;
                st_pub.publish(&st).unwrap();
            }
        }
    });
    rx.recv().unwrap();
    for _ in 0..50 {
        runner.step().unwrap();
    }
    let before = allocations();
    let mut answered = 0;
    for _ in 0..500 {
        let r = runner.step().unwrap();
        answered += (r.controller_answered && r.safety_answered) as u32;
    }
    let during = allocations() - before;
    stop.store(true, Ordering::SeqCst);
    peers.join().unwrap();
    assert_eq!(answered, 500);
    // Ticks 51..=550: JointState and SimGroundTruth each tick, ImuSample on odd ticks.
    let sends = 500 + 500 + 250;
    assert_eq!(
        during, sends,
        "{during} allocations in 500 ticks, {sends} samples sent"
    );
}
