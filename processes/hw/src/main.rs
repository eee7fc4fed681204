//! `artemis-hardware`: the hardware interface process (Section 3.1.1).
//!
//! Two BEAR chains run concurrently, one thread each, at 1 kHz. Every tick the process
//! publishes `JointState` (seq = tick), takes the newest valid `JointCommand` and
//! `SafetyStatus`, and applies the command only while both are fresh; otherwise it damps on its
//! own authority. Start-up refuses with a clear message if a port is in use, the config is
//! wrong, or any actuator is missing or misconfigured.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use artemis_bus::Bus as IoxBus;
use artemis_hw::{ChainId, ChainRunner, CycleReport, Fallback, Guard, HwConfig};
use artemis_msgs::{CommandMode, JointCommand, JointState, SafetyStatus};
use bear::{Bus, SerialTransport};

/// The hardware interface process: two BEAR chains at 1 kHz, publishes JointState, applies
/// JointCommand while it and the safety status are fresh, damps on its own otherwise.
#[derive(clap::Parser, Debug)]
#[command(name = "artemis-hardware", version, args_override_self = true)]
struct Args {
    /// Hardware configuration (the two BEAR chains' ports, baud rate, actuators and real-time settings).
    #[arg(long, value_name = "FILE", default_value = "config/hw.toml")]
    config: String,
    // --set KEY=VALUE: one key of the config replaced (how `config/launch/hardware-emulated.toml`
    // points the ports at the emulators).
    #[command(flatten)]
    sets: artemis_cli::ConfigSets,
    #[command(flatten)]
    bus: artemis_cli::BusArgs,
    // --rt-priority: the lower chain (main thread); --rt-thread upper=N: the upper chain.
    // Given any, they replace `[realtime]` of the config.
    #[command(flatten)]
    rt: artemis_cli::RtArgs,
}
const TICK: Duration = Duration::from_millis(1);

/// Shared between the main (lower chain) thread and the upper-chain thread.
struct Shared {
    mode: CommandMode,
    cmd: JointCommand,
    upper: JointState,
    upper_report: CycleReport,
    upper_stats: bear::BusStats,
    upper_error: Option<String>,
    /// Set by the upper thread as it stops: (confirmed in damping, actuators).
    upper_damped: Option<(usize, usize)>,
}

fn fail(msg: impl std::fmt::Display) -> ! {
    eprintln!("artemis-hardware: {msg}");
    std::process::exit(1)
}

fn main() {
    let Args {
        config,
        sets,
        bus,
        rt,
    } = clap::Parser::parse();
    let iox = bus.bus_config();
    let cfg = sets
        .load(&config, HwConfig::parse)
        .unwrap_or_else(|e| fail(e));
    let mut rt = if rt.settings().is_empty() {
        artemis_rt::Realtime::start(&cfg.realtime.settings())
    } else {
        rt.start(&["upper"])
    };

    // Open both ports first (exclusive: a second hw process is refused here), then bring up.
    let mut runners = Vec::new();
    for chain in ChainId::ALL {
        let Some(c) = cfg.chains.get(&chain) else {
            continue;
        };
        let t = SerialTransport::open(&c.port, cfg.bus.baud)
            .unwrap_or_else(|e| fail(format!("chain {}: {e}", chain.name())));
        let r = ChainRunner::new(chain, Bus::new(t, cfg.bus), &cfg).unwrap_or_else(|e| fail(e));
        runners.push(r);
    }
    for r in &mut runners {
        let found = r.bring_up().unwrap_or_else(|e| fail(e));
        eprintln!(
            "artemis-hardware: chain {} up: {} actuators in mode 3, damping",
            r.chain.name(),
            found.len()
        );
    }
    let mut lower = None;
    let mut upper = None;
    for r in runners {
        match r.chain {
            ChainId::Lower => lower = Some(r),
            ChainId::Upper => upper = Some(r),
        }
    }

    let bus = IoxBus::open("hardware", &iox).unwrap_or_else(|e| fail(e));
    bus.cleanup_dead_nodes();
    let mut pub_state = bus.publisher::<JointState>().unwrap_or_else(|e| fail(e));
    // Commands from the controller first heard only (a second publisher is ignored).
    let mut sub_cmd = bus
        .subscriber::<JointCommand>()
        .unwrap_or_else(|e| fail(e))
        .single_publisher(artemis_bus::COMMAND_HANDOVER);
    let mut sub_safety = bus.subscriber::<SafetyStatus>().unwrap_or_else(|e| fail(e));

    let shared = Arc::new(Mutex::new(Shared {
        mode: CommandMode::Damping,
        cmd: JointCommand::default(),
        upper: JointState::default(),
        upper_report: CycleReport::default(),
        upper_stats: bear::BusStats::default(),
        upper_error: None,
        upper_damped: None,
    }));
    let stop = Arc::new(AtomicBool::new(false));
    let mut upper_thread = upper.map(|mut r| {
        let (shared, stop) = (shared.clone(), stop.clone());
        std::thread::Builder::new()
            .name("chain-upper".into())
            .spawn(move || {
                let mut st = JointState::default();
                let mut next = Instant::now();
                while !stop.load(Ordering::Relaxed) {
                    let (mode, cmd) = {
                        let s = shared.lock().unwrap_or_else(|p| p.into_inner());
                        (s.mode, s.cmd)
                    };
                    let res = r.cycle(mode, &cmd, &mut st);
                    {
                        let mut s = shared.lock().unwrap_or_else(|p| p.into_inner());
                        match res {
                            Ok(rep) => s.upper_report = rep,
                            Err(e) => s.upper_error = Some(e.to_string()),
                        }
                        for i in r.joint_indices() {
                            s.upper.q[i] = st.q[i];
                            s.upper.dq[i] = st.dq[i];
                            s.upper.tau[i] = st.tau[i];
                            s.upper.error[i] = st.error[i];
                        }
                        s.upper_stats = r.stats();
                    }
                    next += TICK;
                    match next.checked_duration_since(Instant::now()) {
                        Some(d) => std::thread::sleep(d),
                        None => next = Instant::now(),
                    }
                }
                let damped = r.damp_all_confirmed();
                shared
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .upper_damped = Some(damped);
            })
            .unwrap_or_else(|e| fail(format!("cannot start the upper-chain thread: {e}")))
    });

    rt.main_thread("lower chain");
    if let Some(t) = &upper_thread {
        rt.thread("upper", t);
    }
    rt.report("artemis-hardware");
    let mut guard = Guard::new(cfg.defence);
    let mut state = JointState::default();
    let mut tick: u64 = 0;
    let mut next = Instant::now();
    let mut last_report = Instant::now();
    let mut lower_report = CycleReport::default();
    let mut fallbacks = [0u64; 7];
    let mut ticks_in_window = 0u64;
    eprintln!("artemis-hardware: running at 1 kHz");
    while !bus.termination_requested() {
        tick += 1;
        // Commands and safety first, so this tick's decision uses the newest.
        while let Ok(Some(c)) = sub_cmd.receive() {
            if let Err(e) = guard.offer_command(&c, tick)
                && (guard.invalid_commands == 1 || guard.invalid_commands.is_multiple_of(1000))
            {
                eprintln!(
                    "artemis-hardware: refused command ({} so far): {e}",
                    guard.invalid_commands
                );
            }
        }
        if let Some(foreign) = sub_cmd.foreign_to_report() {
            eprintln!(
                "artemis-hardware: ignoring joint_command from a second publisher ({foreign} samples)"
            );
        }
        if let Ok(Some(s)) = sub_safety.latest() {
            guard.offer_safety(&s, tick);
        }
        let (upper_report, upper_err) = {
            let s = shared.lock().unwrap_or_else(|p| p.into_inner());
            (s.upper_report, s.upper_error.clone())
        };
        if let Some(e) = upper_err {
            // The lower chain may be mid-command: damp it and read it back before exiting.
            stop.store(true, Ordering::Relaxed);
            let (ok, n) = lower.as_mut().map_or((0, 0), |r| r.damp_all_confirmed());
            if let Some(t) = upper_thread.take() {
                let _ = t.join();
            }
            fail(format!(
                "upper chain lost: {e}; lower chain damped, {ok} of {n} actuators confirmed"
            ));
        }
        let actuator = if lower_report.worst_missed.max(upper_report.worst_missed)
            > cfg.defence.max_missed_cycles
        {
            Some(Fallback::ActuatorLost)
        } else if lower_report.faulted + upper_report.faulted > 0 {
            Some(Fallback::ActuatorFault)
        } else {
            None
        };
        let d = guard.decide(tick, actuator);
        if let Some(f) = d.fallback {
            fallbacks[f as usize] += 1;
        }
        let cmd = guard.command().copied().unwrap_or_default();
        if let Some(r) = lower.as_mut() {
            match r.cycle(d.mode, &cmd, &mut state) {
                Ok(rep) => lower_report = rep,
                Err(e) => {
                    // The upper thread damps its chain and reads it back when it stops.
                    stop.store(true, Ordering::Relaxed);
                    if let Some(t) = upper_thread.take() {
                        let _ = t.join();
                    }
                    let (ok, n) = shared
                        .lock()
                        .unwrap_or_else(|p| p.into_inner())
                        .upper_damped
                        .unwrap_or((0, 0));
                    fail(format!(
                        "lower chain lost: {e}; upper chain damped, {ok} of {n} actuators confirmed"
                    ));
                }
            }
        }
        {
            let mut s = shared.lock().unwrap_or_else(|p| p.into_inner());
            s.mode = d.mode;
            s.cmd = cmd;
            for i in 0..artemis_msgs::N_JOINTS {
                if cfg.joints[i].chain == ChainId::Upper {
                    state.q[i] = s.upper.q[i];
                    state.dq[i] = s.upper.dq[i];
                    state.tau[i] = s.upper.tau[i];
                    state.error[i] = s.upper.error[i];
                }
            }
        }
        state.robot_time_ns = artemis_bus::monotonic_ns();
        if let Err(e) = pub_state.publish_with_seq(&state, tick) {
            eprintln!("artemis-hardware: {e}");
        }
        ticks_in_window += 1;
        if last_report.elapsed() >= Duration::from_secs(1) {
            let lower_stats = lower.as_ref().map(|r| r.stats()).unwrap_or_default();
            let upper_stats = shared.lock().unwrap_or_else(|p| p.into_inner()).upper_stats;
            eprintln!(
                "artemis-hardware: tick {tick} ({ticks_in_window} Hz) mode {:?} applied {:?} \
                 fallback[no_cmd {} stale_cmd {} no_safety {} stale_safety {} bad_safety {} lost {} faulted {}] \
                 refused_cmds {} | lower timeouts {} send_timeouts {} checksum {} wrong_id {} duplicates {} dev_failures {} faults {} \
                 | upper timeouts {} send_timeouts {} checksum {} wrong_id {} duplicates {} dev_failures {} faults {}",
                d.mode,
                d.applied,
                fallbacks[Fallback::NoCommand as usize],
                fallbacks[Fallback::StaleCommand as usize],
                fallbacks[Fallback::NoSafety as usize],
                fallbacks[Fallback::StaleSafety as usize],
                fallbacks[Fallback::InvalidSafety as usize],
                fallbacks[Fallback::ActuatorLost as usize],
                fallbacks[Fallback::ActuatorFault as usize],
                guard.invalid_commands,
                lower_stats.timeouts,
                lower_stats.send_timeouts,
                lower_stats.checksum_errors,
                lower_stats.wrong_id,
                lower_stats.duplicates,
                lower_stats.bulk_device_failures,
                lower_stats.fault_replies,
                upper_stats.timeouts,
                upper_stats.send_timeouts,
                upper_stats.checksum_errors,
                upper_stats.wrong_id,
                upper_stats.duplicates,
                upper_stats.bulk_device_failures,
                upper_stats.fault_replies,
            );
            last_report = Instant::now();
            ticks_in_window = 0;
        }
        next += TICK;
        match next.checked_duration_since(Instant::now()) {
            Some(dt) => std::thread::sleep(dt),
            None => next = Instant::now(),
        }
    }
    eprintln!("artemis-hardware: termination requested, damping all actuators");
    stop.store(true, Ordering::Relaxed);
    if let Some(r) = lower.as_mut() {
        r.damp_all();
    }
    if let Some(t) = upper_thread {
        let _ = t.join();
    }
}
