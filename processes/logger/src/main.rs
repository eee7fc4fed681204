//! `artemis-logger`: writes every contract service to one MCAP file (docs/LOGGING.md).
//!
//! Attaches at any time (late joiners get each service's latest sample at once), wakes on every
//! joint-state publish (no busy wait; `--idle-ms` bounds the sleep when joint states stop) and
//! drains every subscriber on each wake, ground truth first so the transforms of joint state k
//! use the base pose of tick k. Received samples go by value through a bounded channel to a
//! writer thread (JSON, zstd, disk), so a slow write never backs up into the 16-sample bus
//! queues. SIGINT/SIGTERM finish the file: summary record, index, footer.
//! A chunk is closed at least every `--flush-ms`, which bounds what a SIGKILL loses.
//!
//! Usage: `artemis-logger [--output PATH] [--bus-prefix P] [--urdf PATH | --no-tf] [--tf-hz N]
//! [--compression-threads N] [--chunk-kib N] [--flush-ms N] [--idle-ms N] [--duration-s S] [--rt-priority N]`

use artemis_bus::{Bus, Subscriber};
use artemis_log::encode::N_TOPICS;
use artemis_log::writer::WriteError;
use artemis_log::{LogWriter, TfTree, WriterOptions};
use artemis_msgs::{
    ControllerStatus, ImuSample, JointCommand, JointState, OperatorCommand, SafetyStatus,
    SimGroundTruth, SimPush,
};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, sync_channel};
use std::time::{Duration, Instant};

/// Writes every contract service to one MCAP file (docs/LOGGING.md) until SIGINT/SIGTERM or
/// --duration-s.
#[derive(clap::Parser, Debug)]
#[command(name = "artemis-logger", version, args_override_self = true)]
struct Args {
    /// The MCAP file to write [default: logs/artemis-<unix seconds>.mcap].
    #[arg(long, short = 'o', value_name = "PATH")]
    output: Option<PathBuf>,
    #[command(flatten)]
    bus: artemis_cli::BusArgs,
    /// URDF for the link transforms [default: the repository's models/artemis.urdf].
    #[arg(long, value_name = "PATH")]
    urdf: Option<PathBuf>,
    /// Write no transforms (/tf) and need no URDF.
    #[arg(long)]
    no_tf: bool,
    /// Transforms per second (0..=1000; 0 = none).
    #[arg(long, value_name = "N", default_value_t = 100, value_parser = clap::value_parser!(u64).range(0..=1000), allow_negative_numbers = true)]
    tf_hz: u64,
    /// zstd compression threads (0..=8; 0 = compress on the writer thread).
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u32).range(0..=8), allow_negative_numbers = true)]
    compression_threads: u32,
    /// Uncompressed MCAP chunk size at which a chunk is closed, KiB (4..=65536).
    #[arg(long, value_name = "N", default_value_t = 1024, value_parser = clap::value_parser!(u64).range(4..=65536), allow_negative_numbers = true)]
    chunk_kib: u64,
    /// Close a chunk at least this often, ms (10..=600000): bounds what a SIGKILL loses.
    #[arg(long, value_name = "N", default_value_t = 1000, value_parser = clap::value_parser!(u64).range(10..=600_000), allow_negative_numbers = true)]
    flush_ms: u64,
    /// Longest sleep while no joint state arrives, ms (1..=1000).
    #[arg(long, value_name = "N", default_value_t = 5, value_parser = clap::value_parser!(u64).range(1..=1000), allow_negative_numbers = true)]
    idle_ms: u64,
    /// Stop after this many seconds (> 0) [default: run until a signal].
    #[arg(long, value_name = "S", value_parser = positive_seconds, allow_negative_numbers = true)]
    duration_s: Option<Duration>,
    // --rt-priority: the bus (receiving) thread.
    #[command(flatten)]
    rt: artemis_cli::RtArgs,
}

/// A positive number of seconds.
fn positive_seconds(v: &str) -> Result<Duration, String> {
    v.parse::<f64>()
        .ok()
        .filter(|s| s.is_finite() && *s > 0.0)
        .map(Duration::from_secs_f64)
        .ok_or_else(|| "expected a positive number".into())
}

/// Every contract subscriber.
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

fn open_subs(bus: &Bus) -> Result<Subs, String> {
    let e = |e: artemis_bus::PortOpenError| e.to_string();
    Ok(Subs {
        gt: bus.subscriber().map_err(e)?,
        js: bus.subscriber().map_err(e)?,
        imu: bus.subscriber().map_err(e)?,
        cmd: bus.subscriber().map_err(e)?,
        safety: bus.subscriber().map_err(e)?,
        ctrl: bus.subscriber().map_err(e)?,
        op: bus.subscriber().map_err(e)?,
        push: bus.subscriber().map_err(e)?,
    })
}

/// A received sample on its way to the writer thread. Sent by value through a bounded
/// channel whose slots are allocated once, so receiving allocates nothing.
#[allow(clippy::large_enum_variant)]
enum Sample {
    Gt(SimGroundTruth),
    Js(JointState),
    Imu(ImuSample),
    Cmd(JointCommand),
    Safety(SafetyStatus),
    Ctrl(ControllerStatus),
    Op(OperatorCommand),
    Push(SimPush),
}

/// Samples the channel holds: about half a second of everything at full rate, so a slow
/// write (a chunk being compressed, a disk stall) never backs up into the bus queues.
const QUEUE: usize = 4096;

/// Receive errors are reported once per service and never end the logger.
#[derive(Default)]
struct ReceiveErrors([u64; N_TOPICS]);

/// The writer thread is gone (it failed); stop receiving.
struct WriterGone;

fn drain<M: artemis_log::LogMessage>(
    sub: &mut Subscriber<M>,
    errors: &mut ReceiveErrors,
    tx: &SyncSender<Sample>,
    wrap: fn(M) -> Sample,
) -> Result<(), WriterGone> {
    loop {
        match sub.receive() {
            Ok(Some(m)) => tx.send(wrap(m)).map_err(|_| WriterGone)?,
            Ok(None) => return Ok(()),
            Err(e) => {
                if errors.0[M::INDEX] == 0 {
                    eprintln!("artemis-logger: {e} (further errors on this service counted)");
                }
                errors.0[M::INDEX] += 1;
                return Ok(());
            }
        }
    }
}

fn drain_all(
    s: &mut Subs,
    tx: &SyncSender<Sample>,
    errs: &mut ReceiveErrors,
) -> Result<(), WriterGone> {
    // Ground truth before joint state: the transforms of tick k use the base pose of tick k.
    drain(&mut s.gt, errs, tx, Sample::Gt)?;
    drain(&mut s.ctrl, errs, tx, Sample::Ctrl)?;
    drain(&mut s.js, errs, tx, Sample::Js)?;
    drain(&mut s.imu, errs, tx, Sample::Imu)?;
    drain(&mut s.cmd, errs, tx, Sample::Cmd)?;
    drain(&mut s.safety, errs, tx, Sample::Safety)?;
    drain(&mut s.op, errs, tx, Sample::Op)?;
    drain(&mut s.push, errs, tx, Sample::Push)?;
    Ok(())
}

fn write(w: &mut LogWriter, s: &Sample) -> Result<(), WriteError> {
    match s {
        Sample::Gt(m) => w.sim_ground_truth(m),
        Sample::Js(m) => w.joint_state(m),
        Sample::Imu(m) => w.imu(m),
        Sample::Cmd(m) => w.joint_command(m),
        Sample::Safety(m) => w.safety_status(m),
        Sample::Ctrl(m) => w.controller_status(m),
        Sample::Op(m) => w.operator_command(m),
        Sample::Push(m) => w.sim_push(m),
    }
}

/// The writer thread: encodes, compresses and writes until the channel closes; closes a chunk
/// at least every `flush`.
fn writer_loop(
    mut w: LogWriter,
    rx: Receiver<Sample>,
    flush: Duration,
    start: Instant,
) -> (LogWriter, Result<(), String>) {
    let mut last_flush = Instant::now();
    let mut gaps_reported = 0;
    loop {
        match rx.recv_timeout(flush) {
            Ok(s) => {
                if let Err(e) = write(&mut w, &s) {
                    return (w, Err(e.to_string()));
                }
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => return (w, Ok(())),
        }
        if w.gap_events().len() > gaps_reported {
            report_gaps(&w, &mut gaps_reported, start);
        }
        if last_flush.elapsed() >= flush {
            if let Err(e) = w.flush() {
                return (w, Err(e.to_string()));
            }
            last_flush = Instant::now();
        }
    }
}

/// Prints sequence gaps as they happen (the first `MAX_GAP_EVENTS`; the summary counts all).
fn report_gaps(w: &LogWriter, reported: &mut usize, start: Instant) {
    for g in &w.gap_events()[*reported..] {
        eprintln!(
            "artemis-logger: {} missing before seq {} on {} ({:.3} s after start)",
            g.missing,
            g.seq,
            artemis_log::encode::TOPICS[g.topic],
            start.elapsed().as_secs_f64()
        );
    }
    *reported = w.gap_events().len();
}

fn default_output() -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    PathBuf::from("logs").join(format!("artemis-{secs}.mcap"))
}

fn run(a: Args) -> Result<(), String> {
    let mut rt = a.rt.start(&[]);
    let config = a.bus.bus_config();
    let output = a.output.clone().unwrap_or_else(default_output);
    if let Some(dir) = output.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("cannot create log folder {}: {e}", dir.display()))?;
    }
    let urdf_path = a
        .urdf
        .clone()
        .unwrap_or_else(|| artemis_model::default_models_dir().join("artemis.urdf"));
    let mut urdf_text = None;
    let tf = if !a.no_tf {
        let text = std::fs::read_to_string(&urdf_path)
            .map_err(|e| format!("URDF {}: {e} (or pass --no-tf)", urdf_path.display()))?;
        let model = artemis_model::Model::from_urdf_file(&urdf_path)
            .map_err(|e| format!("URDF {}: {e}", urdf_path.display()))?;
        let tree =
            TfTree::new(model, &text).map_err(|e| format!("URDF {}: {e}", urdf_path.display()))?;
        urdf_text = Some(text);
        Some(tree)
    } else {
        None
    };
    let mut meta = BTreeMap::new();
    meta.insert("bus_prefix".into(), config.prefix.clone());
    meta.insert(
        "contract_version".into(),
        artemis_msgs::CONTRACT_VERSION.to_string(),
    );
    meta.insert(
        "logger".into(),
        concat!("artemis-logger ", env!("CARGO_PKG_VERSION")).into(),
    );
    meta.insert(
        "urdf".into(),
        if !a.no_tf {
            urdf_path.display().to_string()
        } else {
            "none".into()
        },
    );
    meta.insert("tf_hz".into(), a.tf_hz.to_string());
    meta.insert(
        "compression_threads".into(),
        a.compression_threads.to_string(),
    );
    meta.insert(
        "start_monotonic_ns".into(),
        artemis_bus::monotonic_ns().to_string(),
    );
    let opts = WriterOptions {
        compression_threads: a.compression_threads,
        chunk_size: a.chunk_kib * 1024,
        ..WriterOptions::default()
    };
    let tf_period_ns = 1_000_000_000u64.checked_div(a.tf_hz).unwrap_or(0);
    let mut w =
        LogWriter::create(&output, &opts, tf, tf_period_ns, meta).map_err(|e| e.to_string())?;
    if let Some(text) = &urdf_text {
        w.attach("artemis.urdf", "application/xml", text.as_bytes())
            .map_err(|e| e.to_string())?;
    }
    // Subscribe only once the file is ready: a slow start must not overflow the queues.
    let bus = Bus::open_recorder("artemis_logger", &config).map_err(|e| e.to_string())?;
    let mut subs = open_subs(&bus)?;
    let wake = bus.wakeup::<JointState>().map_err(|e| e.to_string())?;

    eprintln!(
        "artemis-logger: logging {} services and /tf to {} (bus prefix {:?})",
        N_TOPICS,
        output.display(),
        config.prefix
    );

    let start = Instant::now();
    let (tx, rx) = sync_channel::<Sample>(QUEUE);
    let flush = Duration::from_millis(a.flush_ms);
    let writer = std::thread::Builder::new()
        .name("mcap-writer".into())
        .spawn(move || writer_loop(w, rx, flush, start))
        .map_err(|e| format!("cannot start the writer thread: {e}"))?;
    // Only the bus thread: the writer (and its zstd worker) keep the normal scheduler, so the
    // heavy work never preempts anything; reception does not starve behind builds.
    rt.main_thread("bus");
    rt.report("artemis-logger");
    let mut errs = ReceiveErrors::default();
    while !bus.termination_requested() {
        if let Err(e) = wake.wait_timeout(Duration::from_millis(a.idle_ms)) {
            if bus.termination_requested() {
                break;
            }
            // A broken listener must not turn into a busy loop.
            eprintln!("artemis-logger: {e}");
            std::thread::sleep(Duration::from_millis(a.idle_ms));
        }
        if drain_all(&mut subs, &tx, &mut errs).is_err() {
            break;
        }
        if a.duration_s.is_some_and(|d| start.elapsed() >= d) {
            break;
        }
    }
    // What arrived between the last wake and the signal.
    let _ = drain_all(&mut subs, &tx, &mut errs);
    drop(tx);
    let (w, result) = writer
        .join()
        .map_err(|_| "the writer thread panicked".to_string())?;
    let mut summary = w.summary();
    summary.rejected = [
        subs.js.rejected(),
        subs.imu.rejected(),
        subs.cmd.rejected(),
        subs.safety.rejected(),
        subs.ctrl.rejected(),
        subs.op.rejected(),
        subs.gt.rejected(),
        subs.push.rejected(),
    ];
    eprint!(
        "artemis-logger: summary of {}\n{}",
        output.display(),
        summary.table()
    );
    let dropped: u64 = summary.channels.iter().map(|c| c.seq.missing).sum();
    if dropped > 0 {
        eprintln!("artemis-logger: {dropped} samples missing (sequence gaps, see the table)");
    }
    w.finish(&summary).map_err(|e| e.to_string())?;
    eprintln!("artemis-logger: finished {}", output.display());
    result
}

fn main() -> ExitCode {
    match run(clap::Parser::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("artemis-logger: {e}");
            ExitCode::FAILURE
        }
    }
}
