//! Hardware, IMU and safety processes together against the device emulators: first with this
//! test playing the controller (a stalled IMU stream makes safety latch HALT_DAMPING, which the
//! hardware process applies to every actuator), then with the real controller process standing.

mod common;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use artemis_bus::Bus;
use artemis_msgs::{
    CommandMode, ControllerStatus, FsmState, JointCommand, JointState, SafetyState, SafetyStatus,
};
use common::{Rig, posture, torque_enable};

#[test]
fn stalled_imu_trips_safety_and_the_hardware_damps() {
    let rig = Rig::start();
    // The controller: one command and one status per joint state, from the newest state.
    let stop = Arc::new(AtomicBool::new(false));
    let prefix = rig.bus_cfg.clone();
    let ctl_stop = stop.clone();
    let controller = std::thread::spawn(move || {
        let bus = Bus::open("test_controller", &prefix).unwrap();
        let mut js = bus.subscriber::<JointState>().unwrap();
        let mut cmd_pub = bus.publisher::<JointCommand>().unwrap();
        let mut st_pub = bus.publisher::<ControllerStatus>().unwrap();
        let mut cmd = JointCommand::default();
        cmd.set_mode(CommandMode::Command);
        cmd.q_des = posture();
        cmd.kp = [100.0; 20];
        cmd.kd = [2.0; 20];
        let mut st = ControllerStatus::default();
        st.set_state(FsmState::Stand);
        let mut last = 0;
        while !ctl_stop.load(Ordering::Relaxed) {
            if let Ok(Some(s)) = js.latest()
                && s.header.seq != last
            {
                last = s.header.seq;
                cmd.source_seq = last;
                st.tick = last;
                let _ = cmd_pub.publish(&cmd);
                let _ = st_pub.publish(&st);
            }
            std::thread::sleep(Duration::from_micros(300));
        }
    });

    let mut safety = rig.bus.subscriber::<SafetyStatus>().unwrap();
    let mut operator = rig
        .bus
        .publisher::<artemis_msgs::OperatorCommand>()
        .unwrap();
    let mut last_rearm = Instant::now();
    let mut status = SafetyStatus::default();
    let mut poll = |status: &mut SafetyStatus| {
        while let Ok(Some(s)) = safety.receive() {
            *status = s;
        }
    };
    // Commands are applied once everything is up and safety says OK.
    let t0 = Instant::now();
    loop {
        poll(&mut status);
        if status.state() == Ok(SafetyState::Ok)
            && status.tick > 0
            && torque_enable(&rig.lower, 1) == 1
            && torque_enable(&rig.upper, 10) == 1
        {
            break;
        }
        // Safety starts latched when it finds a controller already commanding
        // (started_while_commanding); the operator re-arms once commands are fresh.
        if status.state() == Ok(SafetyState::HaltDamping)
            && last_rearm.elapsed() > Duration::from_millis(200)
        {
            let o = artemis_msgs::OperatorCommand {
                rearm: 1,
                ..Default::default()
            };
            let _ = operator.publish(&o);
            last_rearm = Instant::now();
        }
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "stack did not come up (safety: {}):\n{}",
            status.reason(),
            rig.logs()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    // Hold the posture for a while under safety.
    std::thread::sleep(Duration::from_millis(500));
    poll(&mut status);
    assert_eq!(
        status.state(),
        Ok(SafetyState::Ok),
        "tripped early: {}\n{}",
        status.reason(),
        rig.logs()
    );
    assert_eq!(torque_enable(&rig.lower, 4), 1);

    // The IMU stream stalls; the controller keeps commanding.
    rig.imu.set_faults(cv7_emulator::Faults {
        stall: true,
        ..Default::default()
    });
    let t_stall = Instant::now();
    loop {
        poll(&mut status);
        if status.state() == Ok(SafetyState::HaltDamping)
            && torque_enable(&rig.lower, 4) == 3
            && torque_enable(&rig.upper, 1) == 3
        {
            break;
        }
        // A timeout, not a latency goal: halt latency is asserted in ticks (tests/tests/halt.rs).
        assert!(
            t_stall.elapsed() < Duration::from_secs(30),
            "no HALT_DAMPING after the IMU stalled:\n{}",
            rig.logs()
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    eprintln!("halted {:?} after the IMU stalled", t_stall.elapsed());
    assert!(
        status.reason().to_lowercase().contains("imu"),
        "trip reason: {}",
        status.reason()
    );
    // Latched: the IMU coming back does not release the actuators.
    rig.imu.set_faults(cv7_emulator::Faults::default());
    // Long enough for the hardware process's once-a-second status line.
    std::thread::sleep(Duration::from_millis(1200));
    assert_eq!(torque_enable(&rig.lower, 4), 3);
    assert_eq!(torque_enable(&rig.upper, 1), 3);
    stop.store(true, Ordering::Relaxed);
    controller.join().unwrap();
    let text = {
        let logs = rig.logs();
        drop(rig);
        logs
    };
    // Damped on safety's word (the commands stayed fresh), not on the process's own fallback.
    assert!(text.contains("applied SafetyDamping"), "{text}");
    assert!(text.contains("imu_stale"), "{text}");
    assert!(text.contains("IMU stream stale"), "{text}");
}

#[test]
fn the_controller_process_stands_the_robot_on_the_emulated_chains() {
    let mut rig = Rig::start();
    rig.spawn_bench_controller();
    let mut ctl = rig.bus.subscriber::<ControllerStatus>().unwrap();
    let mut safety = rig.bus.subscriber::<SafetyStatus>().unwrap();
    let mut js = rig.bus.subscriber::<JointState>().unwrap();
    let (mut state, mut status, mut joints) = (None, SafetyStatus::default(), None);
    let mut poll = |state: &mut Option<FsmState>,
                    status: &mut SafetyStatus,
                    joints: &mut Option<JointState>| {
        while let Ok(Some(c)) = ctl.receive() {
            *state = c.state().ok();
        }
        while let Ok(Some(s)) = safety.receive() {
            *status = s;
        }
        if let Ok(Some(j)) = js.latest() {
            *joints = Some(j);
        }
    };
    // The controller asks for STAND at start-up and gets it once safety reports OK.
    let t0 = Instant::now();
    while !(state == Some(FsmState::Stand) && torque_enable(&rig.lower, 4) == 1) {
        poll(&mut state, &mut status, &mut joints);
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "no STAND (controller {state:?}, safety {}):\n{}",
            status.reason(),
            rig.logs()
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    // STAND's commands reach the actuators: torque stays enabled (not damping) on both chains
    // while safety reports OK, and the emulated knees follow the ramp to the posture.
    let mut cmds = rig.bus.subscriber::<JointCommand>().unwrap();
    std::thread::sleep(Duration::from_millis(300));
    poll(&mut state, &mut status, &mut joints);
    assert_eq!(
        status.state(),
        Ok(SafetyState::Ok),
        "tripped: {}\n{}",
        status.reason(),
        rig.logs()
    );
    assert_eq!(state, Some(FsmState::Stand));
    assert_eq!(torque_enable(&rig.lower, 4), 1, "lower chain enabled");
    assert_eq!(torque_enable(&rig.upper, 1), 1, "upper chain enabled");
    let cmd = cmds.latest().unwrap().expect("joint commands");
    assert_eq!(cmd.mode(), Ok(CommandMode::Command));
    let knee = artemis_joints::joint_index("left_knee_pitch").unwrap();
    assert_eq!(
        cmd.kp[knee], 60.0,
        "STAND gains from the controller's config"
    );
    // After the ramp (at least 1 s) the knees hold the standing posture, still under safety.
    std::thread::sleep(Duration::from_millis(2500));
    poll(&mut state, &mut status, &mut joints);
    assert_eq!(
        status.state(),
        Ok(SafetyState::Ok),
        "tripped: {}\n{}",
        status.reason(),
        rig.logs()
    );
    let q = joints.expect("joint states").q;
    for side in ["left", "right"] {
        let k = artemis_joints::joint_index(&format!("{side}_knee_pitch")).unwrap();
        assert!(
            (q[k] - 0.93).abs() < 0.05,
            "{side} knee at {} rad, expected 0.93:\n{}",
            q[k],
            rig.logs()
        );
    }
}

/// Losing one chain's port (the emulator stops and its pty hangs up, as an unplugged adapter
/// does): the hardware process damps the other chain, reads the damping back, and exits naming
/// the chain it lost. Both ways round.
#[test]
fn losing_one_chain_damps_the_other_and_exits_naming_the_lost_chain() {
    for lost in ["upper", "lower"] {
        let mut rig = Rig::start();
        rig.spawn_bench_controller();
        let mut ctl = rig.bus.subscriber::<ControllerStatus>().unwrap();
        let mut state = None;
        let t0 = Instant::now();
        while !(state == Some(FsmState::Stand)
            && torque_enable(&rig.lower, 4) == 1
            && torque_enable(&rig.upper, 1) == 1)
        {
            while let Ok(Some(c)) = ctl.receive() {
                state = c.state().ok();
            }
            assert!(
                t0.elapsed() < Duration::from_secs(60),
                "no STAND ({state:?}):\n{}",
                rig.logs()
            );
            std::thread::sleep(Duration::from_millis(5));
        }
        let t_lost = Instant::now();
        if lost == "upper" {
            rig.upper.stop();
        } else {
            rig.lower.stop();
        }
        let hw = &mut rig.procs.0[0];
        let status = loop {
            if let Some(s) = hw.try_wait().unwrap() {
                break s;
            }
            assert!(
                t_lost.elapsed() < Duration::from_secs(10),
                "the hardware process did not exit after losing the {lost} chain:\n{}",
                rig.logs()
            );
            std::thread::sleep(Duration::from_millis(5));
        };
        eprintln!(
            "{lost} chain lost: hardware exited after {:.0} ms",
            t_lost.elapsed().as_secs_f64() * 1e3
        );
        let logs = rig.logs();
        assert!(!status.success(), "{status:?}\n{logs}");
        let survivor = if lost == "upper" { "lower" } else { "upper" };
        let survivor_emu = if lost == "upper" {
            &rig.lower
        } else {
            &rig.upper
        };
        let n = survivor_emu.model().devices.len();
        // Motors only: the contact-sensor boards on the lower chain have no torque stage.
        let motors: Vec<u8> = survivor_emu
            .model()
            .devices
            .iter()
            .filter(|d| d.torque_enable() != 0)
            .map(|d| d.id)
            .collect();
        assert!(
            logs.contains(&format!("{lost} chain lost"))
                && logs.contains(&format!(
                    "{survivor} chain damped, {} of {} actuators confirmed",
                    motors.len(),
                    motors.len()
                )),
            "{n} devices on the {survivor} chain, motors {motors:?}:\n{logs}"
        );
        for id in motors {
            assert_eq!(
                torque_enable(survivor_emu, id),
                3,
                "{survivor} chain actuator {id} not damping:\n{logs}"
            );
        }
    }
}
