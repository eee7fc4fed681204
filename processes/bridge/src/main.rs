//! `artemis-bridge`: the running process set, live in Foxglove (docs/LIVE.md).
//!
//! Attaches at any time like the logger and serves the Foxglove WebSocket protocol (the official
//! `foxglove` SDK): every contract service with the logger's JSON encoding and schemas, `/tf`
//! from forward kinematics of the estimated base pose and the measured joints, and the URDF as
//! `/robot_description`. The bus thread only drains subscribers into a bounded queue (a full
//! queue drops and counts, it never waits); a publishing thread encodes and hands frames to the
//! SDK, which drops the oldest frames of a slow client. With `--allow-commands`, set-points and
//! confirmed re-arms published by a client go to the supervisor as `artemis command` /
//! `artemis rearm` requests (one thread, one request at a time).
//!
//! Usage: `artemis-bridge [--host ADDR] [--port N] [--allow-commands] [--run-dir DIR]
//! [--bus-prefix P] [--urdf PATH | --no-tf] [--tf-hz N] [--backlog N] [--idle-ms N] [--duration-s S]`

use artemis_bus::{Bus, Subscriber};
use artemis_live::command::{self, ClientRequest};
use artemis_live::{LiveOptions, LiveServer};
use artemis_log::TfTree;
use artemis_msgs::{
    ControllerStatus, ImuSample, JointCommand, JointState, OperatorCommand, SafetyStatus,
    SimGroundTruth, SimPush,
};
use std::net::IpAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::time::{Duration, Instant};

/// Serves the running process set live to Foxglove over its WebSocket protocol (docs/LIVE.md)
/// until SIGINT/SIGTERM or --duration-s.
#[derive(clap::Parser, Debug)]
#[command(name = "artemis-bridge", version, args_override_self = true)]
struct Args {
    /// Interface to listen on. Anything but loopback lets every host that reaches it watch the
    /// robot (and, with --allow-commands, command it): there is no authentication.
    #[arg(long, value_name = "ADDR", default_value = "127.0.0.1")]
    host: IpAddr,
    /// TCP port (0 = any free port, printed at start).
    #[arg(long, value_name = "N", default_value_t = 8765)]
    port: u16,
    /// Take operator set-points and confirmed re-arms from Foxglove clients (sent to the
    /// supervisor as `artemis command` / `artemis rearm` would).
    #[arg(long)]
    allow_commands: bool,
    /// The supervisor's run directory (its control socket) [default: as `artemis`].
    #[arg(long, value_name = "DIR")]
    run_dir: Option<PathBuf>,
    #[command(flatten)]
    bus: artemis_cli::BusArgs,
    /// URDF for /tf and /robot_description [default: the repository's models/artemis.urdf].
    #[arg(long, value_name = "PATH")]
    urdf: Option<PathBuf>,
    /// Serve no transforms and no robot description (needs no URDF).
    #[arg(long)]
    no_tf: bool,
    /// /tf messages per second (1..=1000).
    #[arg(long, value_name = "N", default_value_t = 50, value_parser = clap::value_parser!(u64).range(1..=1000), allow_negative_numbers = true)]
    tf_hz: u64,
    /// Frames queued per client before its oldest are dropped (16..=65536).
    #[arg(long, value_name = "N", default_value_t = 1024, value_parser = clap::value_parser!(u64).range(16..=65536), allow_negative_numbers = true)]
    backlog: u64,
    /// Longest sleep while no joint state arrives, ms (1..=1000).
    #[arg(long, value_name = "N", default_value_t = 5, value_parser = clap::value_parser!(u64).range(1..=1000), allow_negative_numbers = true)]
    idle_ms: u64,
    /// Stop after this many seconds (> 0) [default: run until a signal].
    #[arg(long, value_name = "S", value_parser = positive_seconds, allow_negative_numbers = true)]
    duration_s: Option<Duration>,
}

fn positive_seconds(v: &str) -> Result<Duration, String> {
    v.parse::<f64>()
        .ok()
        .filter(|s| s.is_finite() && *s > 0.0)
        .map(Duration::from_secs_f64)
        .ok_or_else(|| "expected a positive number".into())
}

/// What the publishing thread gets: a sample by value (slots allocated once) or a report.
#[allow(clippy::large_enum_variant)]
enum Item {
    Gt(SimGroundTruth),
    Js(JointState),
    Imu(ImuSample),
    Cmd(JointCommand),
    Safety(SafetyStatus),
    Ctrl(ControllerStatus),
    Op(OperatorCommand),
    Push(SimPush),
    Outcome(Box<command::Outcome>),
}

/// About half a second of every service at full rate.
const QUEUE: usize = 4096;

struct Subs {
    gt: Subscriber<SimGroundTruth>,
    js: Subscriber<JointState>,
    imu: Subscriber<ImuSample>,
    cmd: Subscriber<JointCommand>,
    safety: Subscriber<SafetyStatus>,
    ctrl: Subscriber<ControllerStatus>,
    op: Subscriber<OperatorCommand>,
    push: Subscriber<SimPush>,
}

/// Samples dropped because the publishing thread was behind, and receive errors.
#[derive(Default)]
struct Counters {
    dropped: u64,
    errors: u64,
}

fn drain<M: artemis_msgs::Message>(
    sub: &mut Subscriber<M>,
    tx: &SyncSender<Item>,
    c: &mut Counters,
    wrap: fn(M) -> Item,
) -> bool {
    loop {
        match sub.receive() {
            Ok(Some(m)) => match tx.try_send(wrap(m)) {
                Ok(()) => {}
                Err(TrySendError::Full(_)) => c.dropped += 1,
                Err(TrySendError::Disconnected(_)) => return false,
            },
            Ok(None) => return true,
            Err(e) => {
                if c.errors == 0 {
                    eprintln!("artemis-bridge: {e} (further receive errors counted)");
                }
                c.errors += 1;
                return true;
            }
        }
    }
}

fn drain_all(s: &mut Subs, tx: &SyncSender<Item>, c: &mut Counters) -> bool {
    // Controller status first: the /tf of a joint state uses the newest estimate.
    drain(&mut s.ctrl, tx, c, Item::Ctrl)
        && drain(&mut s.gt, tx, c, Item::Gt)
        && drain(&mut s.js, tx, c, Item::Js)
        && drain(&mut s.imu, tx, c, Item::Imu)
        && drain(&mut s.cmd, tx, c, Item::Cmd)
        && drain(&mut s.safety, tx, c, Item::Safety)
        && drain(&mut s.op, tx, c, Item::Op)
        && drain(&mut s.push, tx, c, Item::Push)
}

fn publish_loop(mut live: LiveServer, rx: Receiver<Item>) -> LiveServer {
    while let Ok(item) = rx.recv() {
        match item {
            Item::Gt(m) => live.publish(&m),
            Item::Js(m) => live.publish(&m),
            Item::Imu(m) => live.publish(&m),
            Item::Cmd(m) => live.publish(&m),
            Item::Safety(m) => live.publish(&m),
            Item::Ctrl(m) => live.publish(&m),
            Item::Op(m) => live.publish(&m),
            Item::Push(m) => live.publish(&m),
            Item::Outcome(o) => {
                eprintln!("artemis-bridge: {}", o.status_text().replace('\n', "; "));
                live.report(&o);
            }
        }
    }
    live
}

fn run(a: Args) -> Result<(), String> {
    let config = a.bus.bus_config();
    let (tf, urdf_text) = if a.no_tf {
        (None, None)
    } else {
        let path = a
            .urdf
            .clone()
            .unwrap_or_else(|| artemis_model::default_models_dir().join("artemis.urdf"));
        let text = std::fs::read_to_string(&path)
            .map_err(|e| format!("URDF {}: {e} (or pass --no-tf)", path.display()))?;
        let model = artemis_model::Model::from_urdf_file(&path)
            .map_err(|e| format!("URDF {}: {e}", path.display()))?;
        let tree =
            TfTree::new(model, &text).map_err(|e| format!("URDF {}: {e}", path.display()))?;
        (Some(tree), Some(text))
    };
    let run_dir = a
        .run_dir
        .clone()
        .unwrap_or_else(artemis_operator::default_run_dir);
    let opts = LiveOptions {
        host: a.host.to_string(),
        port: a.port,
        allow_commands: a.allow_commands,
        run_dir: run_dir.clone(),
        robot_description: urdf_text,
        backlog: a.backlog as usize,
        name: format!("artemis-bridge (bus prefix {})", config.prefix),
    };
    let live = LiveServer::start(&opts, tf, a.tf_hz as f64)?;
    let bus = Bus::open_recorder("artemis_bridge", &config).map_err(|e| e.to_string())?;
    let e = |e: artemis_bus::PortOpenError| e.to_string();
    let mut subs = Subs {
        gt: bus.subscriber().map_err(e)?,
        js: bus.subscriber().map_err(e)?,
        imu: bus.subscriber().map_err(e)?,
        cmd: bus.subscriber().map_err(e)?,
        safety: bus.subscriber().map_err(e)?,
        ctrl: bus.subscriber().map_err(e)?,
        op: bus.subscriber().map_err(e)?,
        push: bus.subscriber().map_err(e)?,
    };
    let wake = bus.wakeup::<JointState>().map_err(|e| e.to_string())?;
    if !a.host.is_loopback() {
        eprintln!(
            "artemis-bridge: listening on {} (not loopback): anyone who reaches this port sees the robot{}",
            a.host,
            if a.allow_commands {
                " and can command it"
            } else {
                ""
            }
        );
    }
    eprintln!(
        "artemis-bridge: serving ws://{}:{} ({} services, /tf at {} Hz{}, commands {}; bus prefix {:?})",
        a.host,
        live.port(),
        artemis_log::encode::N_TOPICS,
        if a.no_tf { 0 } else { a.tf_hz },
        if a.no_tf { "" } else { ", /robot_description" },
        if a.allow_commands {
            format!("on via the supervisor in {}", run_dir.display())
        } else {
            "off".into()
        },
        config.prefix
    );

    let stop = Arc::new(AtomicBool::new(false));
    let (tx, rx) = sync_channel::<Item>(QUEUE);
    let commander = match live.commands() {
        Some(q) => {
            let (tx, stop) = (tx.clone(), stop.clone());
            let dir = run_dir.clone();
            Some(
                std::thread::Builder::new()
                    .name("commands".into())
                    .spawn(move || {
                        while !stop.load(Ordering::Relaxed) {
                            let Some(r) = q.pop(Duration::from_millis(100)) else {
                                continue;
                            };
                            let o = command::send(&dir, &r, Duration::from_secs(5));
                            if let ClientRequest::Rearm { .. } = r {
                                eprintln!("artemis-bridge: re-arm requested by a Foxglove client");
                            }
                            if tx.send(Item::Outcome(Box::new(o))).is_err() {
                                break;
                            }
                        }
                    })
                    .map_err(|e| format!("cannot start the command thread: {e}"))?,
            )
        }
        None => None,
    };
    let publisher = std::thread::Builder::new()
        .name("publish".into())
        .spawn(move || publish_loop(live, rx))
        .map_err(|e| format!("cannot start the publishing thread: {e}"))?;

    let start = Instant::now();
    let mut counters = Counters::default();
    while !bus.termination_requested() {
        if let Err(e) = wake.wait_timeout(Duration::from_millis(a.idle_ms)) {
            if bus.termination_requested() {
                break;
            }
            eprintln!("artemis-bridge: {e}");
            std::thread::sleep(Duration::from_millis(a.idle_ms));
        }
        if !drain_all(&mut subs, &tx, &mut counters) {
            break;
        }
        if a.duration_s.is_some_and(|d| start.elapsed() >= d) {
            break;
        }
    }
    stop.store(true, Ordering::Relaxed);
    if let Some(c) = commander {
        let _ = c.join();
    }
    drop(tx);
    let mut live = publisher
        .join()
        .map_err(|_| "the publishing thread panicked".to_string())?;
    let st = live.stats();
    eprintln!(
        "artemis-bridge: {:.1} s, {} samples dropped before publishing (bridge behind), {} receive errors, {} client messages refused",
        start.elapsed().as_secs_f64(),
        counters.dropped,
        counters.errors,
        live.refused()
    );
    for i in 0..artemis_live::server::N_CHANNELS {
        eprintln!(
            "artemis-bridge:   {:<28} {:>9} encoded {:>9} frames",
            artemis_live::server::channel_topic(i),
            st.encoded[i],
            st.frames[i]
        );
    }
    live.stop();
    Ok(())
}

fn main() -> ExitCode {
    match run(clap::Parser::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("artemis-bridge: {e}");
            ExitCode::FAILURE
        }
    }
}
