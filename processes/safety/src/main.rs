//! `artemis-safety`: the safety interface process (Section 3.1.4).
//!
//! Wakes on every joint-state publish (the sim's or hardware's event; no busy wait), drains
//! joint commands, controller status, IMU and operator commands, runs the check suite once per
//! joint-state tick and publishes `SafetyStatus` (its heartbeat) with the latched trip. While
//! HALT_DAMPING is latched the sim/hardware damps every joint. If joint states stop, it still
//! wakes every `--idle-ms` to keep its heartbeat going and to trip on joint-state staleness.
//!
//! Lockstep handshake (docs/CONTRACT.md): for tick k it waits up to `--command-wait-us` (default
//! 10 ms in lockstep, 500 µs in real time) for the command computed from joint state k, so the
//! status for k covers the command the sim applies at k. After 3 consecutive misses it stops
//! waiting until the controller publishes again, so a dead controller costs the wait only 3 times.
//!
//! Usage: `artemis-safety [--config config/safety.toml] [--urdf PATH] [--lockstep] [--idle-ms N] [--command-wait-us N] [--no-self-collision]`

mod wire;

use artemis_bus::{Bus, monotonic_ns};
use artemis_msgs::{
    ControllerStatus, ImuSample, JointCommand, JointState, Message, OperatorCommand, SafetyStatus,
};
use artemis_safety::{
    InputTracker, JointLimits, Overlay, Quantity, Rule, SafetyConfig, SafetySuite, Subject, Trip,
};
use std::process::ExitCode;
use std::time::Duration;

/// The safety interface process: runs the check suite once per joint-state tick and publishes
/// `SafetyStatus` (its heartbeat) with the latched trip.
#[derive(clap::Parser, Debug)]
#[command(name = "artemis-safety", version, args_override_self = true)]
struct Args {
    #[command(flatten)]
    bus: artemis_cli::BusArgs,
    /// Safety configuration (limits, thresholds, staleness).
    #[arg(long, value_name = "FILE", default_value = "config/safety.toml")]
    config: String,
    /// URDF for joint limits and self-collision [default: `urdf` of the config].
    #[arg(long, value_name = "PATH")]
    urdf: Option<String>,
    /// Lockstep run: merge the `[lockstep]` overrides of the config, wait longer for commands.
    #[arg(long)]
    lockstep: bool,
    /// Longest sleep while no joint state arrives, ms (1..=1000).
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=1000), allow_negative_numbers = true)]
    idle_ms: u64,
    /// How long to wait for the command of tick k, µs (0..=100000)
    /// [default: 10000 with --lockstep, else 500].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(0..=100_000), allow_negative_numbers = true)]
    command_wait_us: Option<u64>,
    // --rt-*: the check loop (the only thread).
    #[command(flatten)]
    rt: artemis_cli::RtArgs,
    /// No self-collision check (only for process tests with a stand-in URDF without collision
    /// links).
    #[arg(long)]
    no_self_collision: bool,
}

/// Drains the command queue into the tracker. Returns true if anything arrived.
fn drain_commands(
    sub: &mut artemis_bus::Subscriber<JointCommand>,
    tracker: &mut InputTracker,
    last_source: &mut Option<u64>,
    commanding: &mut bool,
    started_ns: u64,
) -> bool {
    let mut any = false;
    while let Ok(Some(c)) = sub.receive() {
        any = true;
        tracker.on_command(&wire::command(&c));
        *last_source = Some(c.source_seq);
        // Commanding torque from before we started (the service history reaches us on the
        // controller's next send): we missed whatever happened meanwhile.
        *commanding |= c.mode == artemis_msgs::CommandMode::Command.as_u8()
            && c.header.stamp_ns < started_ns
            && started_ns - c.header.stamp_ns < 1_000_000_000;
    }
    any
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("artemis-safety: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> Result<(), String> {
    let args: Args = clap::Parser::parse();
    let mut rt = args.rt.start(&[]);
    rt.main_thread("checks");
    rt.report("artemis-safety");
    // Lockstep's looser bounds, or the tighter real-time ones once SCHED_FIFO holds.
    let overlay = if args.lockstep {
        Overlay::Lockstep
    } else if rt.fifo_granted() {
        Overlay::Realtime
    } else {
        Overlay::None
    };
    let config = SafetyConfig::from_file_with(&args.config, overlay).map_err(|e| e.to_string())?;
    if overlay == Overlay::Realtime {
        eprintln!(
            "artemis-safety: SCHED_FIFO granted: the [realtime] overlay of {} applies, where it has one",
            args.config
        );
    }
    let urdf = args
        .urdf
        .clone()
        .map(Into::into)
        .unwrap_or(config.urdf.clone());
    let limits = JointLimits::from_urdf_file(&urdf).map_err(|e| e.to_string())?;
    let (mut suite, link_names, pair_count) = if !args.no_self_collision {
        let collision =
            artemis_safety::checks::SelfCollision::from_config(&urdf, &config.collision)
                .map_err(|e| e.to_string())?;
        let names = collision.link_names();
        let n = collision.pair_count();
        (
            SafetySuite::with_all_checks(limits, &config, collision),
            names,
            n,
        )
    } else {
        eprintln!("artemis-safety: WARNING: self-collision check disabled (--no-self-collision)");
        (
            SafetySuite::with_standard_checks(limits, &config),
            Vec::new(),
            0,
        )
    };

    let bus = Bus::open("artemis-safety", &args.bus.bus_config()).map_err(|e| e.to_string())?;
    let e = |e: &dyn std::fmt::Display| e.to_string();
    let mut js_sub = bus.subscriber::<JointState>().map_err(|x| e(&x))?;
    let mut imu_sub = bus.subscriber::<ImuSample>().map_err(|x| e(&x))?;
    // Commands, controller status and re-arms each from the one publisher first heard: a
    // second process on these services cannot command, disguise or re-arm the robot.
    let mut cmd_sub = bus
        .subscriber::<JointCommand>()
        .map_err(|x| e(&x))?
        .single_publisher(artemis_bus::COMMAND_HANDOVER);
    let mut ctl_sub = bus
        .subscriber::<ControllerStatus>()
        .map_err(|x| e(&x))?
        .single_publisher(artemis_bus::COMMAND_HANDOVER);
    let mut op_sub = bus
        .subscriber::<OperatorCommand>()
        .map_err(|x| e(&x))?
        .single_publisher(artemis_bus::OPERATOR_HANDOVER);
    let mut status_pub = bus.publisher::<SafetyStatus>().map_err(|x| e(&x))?;
    let wakeup = bus.wakeup::<JointState>().map_err(|x| e(&x))?;
    let cmd_wakeup = bus.wakeup::<JointCommand>().map_err(|x| e(&x))?;
    let command_wait =
        args.command_wait_us
            .map(Duration::from_micros)
            .unwrap_or(if args.lockstep {
                Duration::from_millis(10)
            } else {
                Duration::from_micros(500)
            });
    const MAX_CONSECUTIVE_MISSES: u32 = 3;
    // Waits shorter than this (real time) poll; longer ones (lockstep) sleep on the event.
    const EVENT_WAIT_FROM: Duration = Duration::from_millis(2);
    const COMMAND_POLL: Duration = Duration::from_micros(50);
    let mut misses = 0u32;
    let mut last_source: Option<u64> = None;

    let started_ns = monotonic_ns();
    let mut tracker = InputTracker::new();
    let mut status = SafetyStatus::default();
    let mut reason = [0u8; 64];
    let mut heartbeat = 0u64;
    let mut started_latch_done = false;
    let mut last_resets: Option<u32> = None;
    let mut warnings = wire::WarningLog::new();
    eprintln!(
        "artemis-safety: {} checks ({}), {pair_count} self-collision pairs, {} mode, limits from {}, thresholds {}",
        suite.check_names().count(),
        suite.check_names().collect::<Vec<_>>().join(", "),
        if args.lockstep {
            "lockstep"
        } else {
            "real-time"
        },
        urdf.display(),
        args.config
    );

    let debug = std::env::var_os("ARTEMIS_SAFETY_DEBUG").is_some();
    let mut wait_errors = 0u64;
    loop {
        // Sleep until the next joint state, or `idle` without one.
        // Any signal (SIGCONT after a SIGSTOP, SIGCHLD, …) interrupts the wait; only SIGINT or
        // SIGTERM end the loop. A safety process that dies of a stray signal is a hazard.
        let woke = wakeup.wait_timeout(Duration::from_millis(args.idle_ms));
        if bus.termination_requested() {
            break;
        }
        if let Err(e) = woke
            && !format!("{e}").contains("Interrupt")
        {
            wait_errors += 1;
            if wait_errors <= 10 {
                eprintln!("artemis-safety: {e}");
            }
            std::thread::sleep(Duration::from_millis(args.idle_ms));
        }
        // One suite tick per joint state; one more (freshness, heartbeat) if none arrived.
        let mut ticked = false;
        loop {
            let js = js_sub.receive().ok().flatten();
            if js.is_none() && ticked {
                break;
            }
            ticked = true;
            // Drain the rest only after the joint state: whatever its peers published before
            // it is then visible, so command ages do not depend on wake-up timing.
            let now = monotonic_ns();
            let mut rearm = false;
            let mut commanding = false;
            if drain_commands(
                &mut cmd_sub,
                &mut tracker,
                &mut last_source,
                &mut commanding,
                started_ns,
            ) {
                misses = 0;
            }
            // Give the controller its share of tick k before judging it.
            if let Some(js) = &js
                && last_source.is_some()
                && misses < MAX_CONSECUTIVE_MISSES
            {
                let k = js.header.seq;
                let deadline = std::time::Instant::now() + command_wait;
                while last_source.is_some_and(|s| s < k) {
                    let now = std::time::Instant::now();
                    if now >= deadline {
                        break;
                    }
                    if command_wait < EVENT_WAIT_FROM {
                        // iceoryx2's listener times out through the socket's SO_RCVTIMEO, in
                        // jiffies: a 500 µs wait slept 4-8 ms on a HZ=250 kernel, so a dead
                        // controller stalled safety by ~21 ms (docs/BENCHMARKS.md "Halt
                        // latency in real time"). A sleep is an hrtimer: poll in short sleeps.
                        std::thread::sleep((deadline - now).min(COMMAND_POLL));
                    } else {
                        let _ = cmd_wakeup.wait_until(deadline);
                    }
                    drain_commands(
                        &mut cmd_sub,
                        &mut tracker,
                        &mut last_source,
                        &mut commanding,
                        started_ns,
                    );
                }
                if last_source.is_some_and(|s| s >= k) {
                    misses = 0;
                } else {
                    misses += 1;
                }
            }
            while let Ok(Some(s)) = ctl_sub.receive() {
                tracker.on_controller_status();
                suite.set_behaviour(wire::behaviour(&s));
            }
            while let Ok(Some(m)) = imu_sub.receive() {
                tracker.on_imu(&wire::imu(&m));
            }
            while let Ok(Some(o)) = op_sub.receive() {
                // A re-arm from before we started (service history) is not meant for us.
                if o.rearm == 1 && o.header.stamp_ns > started_ns {
                    rearm = true;
                }
            }
            for (service, foreign) in [
                (JointCommand::SERVICE, cmd_sub.foreign_to_report()),
                (ControllerStatus::SERVICE, ctl_sub.foreign_to_report()),
                (OperatorCommand::SERVICE, op_sub.foreign_to_report()),
            ] {
                if let Some(n) = foreign {
                    eprintln!(
                        "artemis-safety: ignoring {n} samples from a second publisher on {service}"
                    );
                }
            }
            if let Some(js) = &js {
                warnings.update(&js.error, |j, bits, last| {
                    let name = artemis_safety::JOINT_NAMES[j];
                    let more = if last {
                        "; further changes of this joint not logged"
                    } else {
                        ""
                    };
                    if bits == 0 {
                        eprintln!(
                            "artemis-safety: tick {}: actuator warning {name} cleared{more}",
                            js.header.seq
                        );
                    } else {
                        eprintln!(
                            "artemis-safety: tick {}: actuator warning {name} 0x{bits:02x} (self-clearing, no halt){more}",
                            js.header.seq
                        );
                    }
                });
                let restarts = tracker.stream_restarts();
                tracker.on_joint_state(js.header.seq, now, &wire::joint_state(js));
                if tracker.stream_restarts() != restarts {
                    eprintln!(
                        "artemis-safety: joint-state numbering restarted at {} (sim/hardware restart)",
                        js.header.seq
                    );
                    suite.reset_checks();
                }
                // A sim reset jumps the state: filters restart instead of judging the jump (the
                // latch is kept; a re-arm still needs the cause gone).
                if last_resets
                    .replace(js.resets)
                    .is_some_and(|r| r != js.resets)
                {
                    eprintln!(
                        "artemis-safety: tick {}: state discontinuity (sim reset {}): checks restart",
                        js.header.seq, js.resets
                    );
                    suite.reset_checks();
                }
            }
            let input = *tracker.input(now);
            if debug {
                eprintln!(
                    "tick {} command age {:?} imu age {:?}",
                    input.tick,
                    input.command_age_ticks(),
                    input.imu_age_ticks
                );
            }
            if commanding && !started_latch_done {
                started_latch_done = true;
                {
                    let t = Trip {
                        rule: Rule::StartedWhileCommanding,
                        subject: Subject::Robot,
                        quantity: Quantity::Score,
                        value: 1.0,
                        threshold: 0.0,
                    };
                    suite.latch_external(t, input.tick);
                    wire::reason(&t, &link_names, &mut reason);
                    eprintln!("artemis-safety: HALT_DAMPING at tick {}: {t}", input.tick);
                }
            }
            let was_halted = suite.state().is_halted();
            let trip = suite.tick(&input);
            if !was_halted && let (Some(t), true) = (trip, suite.state().is_halted()) {
                wire::reason(&t, &link_names, &mut reason);
                // Trip's Display numbers link pairs; the reason names them.
                let (sep, pair) = match t.subject {
                    Subject::LinkPair(..) => (" = ", artemis_msgs::read_fixed_str(&reason)),
                    _ => ("", ""),
                };
                eprintln!(
                    "artemis-safety: HALT_DAMPING at tick {}: {t}{sep}{pair} (latency {} ticks after the last valid command)",
                    input.tick,
                    suite
                        .state()
                        .latency_ticks()
                        .map(|l| l.to_string())
                        .unwrap_or_else(|| "?".into())
                );
            }
            if rearm {
                match suite.request_rearm() {
                    Ok(()) => eprintln!("artemis-safety: re-armed at tick {}", input.tick),
                    Err(e) => eprintln!("artemis-safety: tick {}: {e}", input.tick),
                }
            }
            heartbeat += 1;
            wire::status(&mut status, input.tick, heartbeat, suite.state(), &reason);
            if let Err(e) = status_pub.publish(&status) {
                eprintln!("artemis-safety: {e}");
            }
            if js.is_none() {
                break;
            }
        }
    }
    eprintln!("artemis-safety: stopping");
    Ok(())
}
