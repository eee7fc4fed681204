//! `artemis-halt-latency`: halt latency in real time (not lockstep), docs/BENCHMARKS.md.
//!
//! Starts a sim launch profile under the supervisor (its own run dir and bus prefix), hooks the
//! gantry on (so a damped robot hangs and can be re-armed), then alternates controller SIGKILLs
//! and SIGSTOPs. For each it times, on the bus, the controller's last `JointCommand` (its
//! header stamp and the tick it answered) to the first `SimGroundTruth` whose applied mode is
//! damping (safety's HALT_DAMPING or the sim's own fallback): the ground truth of tick k+1 is
//! published right after tick k's step, so its stamp is when the damping has been applied.
//! All stamps are `CLOCK_MONOTONIC`, one clock for every process. It then restarts (KILL) or
//! continues (STOP) the controller, re-arms and lets the robot settle before the next trial.
//! Run it from the repository root (`tools/halt-latency`); it prints every trial and a summary.

mod stats;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode};
use std::time::{Duration, Instant};

use artemis_bus::{Bus, BusConfig, Subscriber};
use artemis_msgs::{
    AppliedMode, ControllerStatus, JointCommand, SafetyState, SafetyStatus, SimGroundTruth,
};
use stats::Trial;

/// Halt latency in real time: SIGKILL and SIGSTOP the controller of a sim process set and time
/// its last command to damping applied in the sim.
#[derive(clap::Parser, Debug)]
#[command(name = "artemis-halt-latency", version, args_override_self = true)]
struct Args {
    /// Controller SIGKILLs.
    #[arg(
        long,
        value_name = "N",
        default_value_t = 50,
        allow_negative_numbers = true
    )]
    kills: u32,
    /// Controller SIGSTOPs.
    #[arg(
        long,
        value_name = "N",
        default_value_t = 50,
        allow_negative_numbers = true
    )]
    stops: u32,
    /// Launch profile: a name (config/launch/NAME.toml) or a file; it must have `sim` and
    /// `controller`.
    #[arg(long, value_name = "NAME|FILE", default_value = "sim")]
    profile: String,
    /// Start the profile with `up --no-realtime` (every process on the default scheduler).
    #[arg(long)]
    no_realtime: bool,
    /// Folder of the release binaries (replaces `target/release` in the profile)
    /// [default: this binary's folder].
    #[arg(long, value_name = "DIR")]
    bin_dir: Option<PathBuf>,
    /// Pause after each re-arm before the next trial, ms.
    #[arg(
        long,
        value_name = "MS",
        default_value_t = 1500,
        allow_negative_numbers = true
    )]
    settle_ms: u64,
    /// The latency goal the summary counts against, ms.
    #[arg(
        long,
        value_name = "MS",
        default_value_t = 5.0,
        allow_negative_numbers = true
    )]
    within_ms: f64,
}

/// The newest of everything seen on the bus.
struct View {
    cmd: Subscriber<JointCommand>,
    gt: Subscriber<SimGroundTruth>,
    safety: Subscriber<SafetyStatus>,
    ctl: Subscriber<ControllerStatus>,
    last_cmd: Option<JointCommand>,
    last_gt: Option<SimGroundTruth>,
    last_safety: Option<SafetyStatus>,
    last_ctl: Option<ControllerStatus>,
}

impl View {
    fn new(bus: &Bus) -> Result<View, String> {
        let e = |e: &dyn std::fmt::Display| e.to_string();
        Ok(View {
            cmd: bus.subscriber().map_err(|x| e(&x))?,
            gt: bus.subscriber().map_err(|x| e(&x))?,
            safety: bus.subscriber().map_err(|x| e(&x))?,
            ctl: bus.subscriber().map_err(|x| e(&x))?,
            last_cmd: None,
            last_gt: None,
            last_safety: None,
            last_ctl: None,
        })
    }

    /// Drains every queue; returns the first ground truth after the newest command that shows
    /// damping, if any (one stamped before it belongs to an earlier halt).
    fn pump(&mut self) -> Option<SimGroundTruth> {
        while let Ok(Some(c)) = self.cmd.receive() {
            self.last_cmd = Some(c);
        }
        let after = self.last_cmd.map_or(0, |c| c.header.stamp_ns);
        let mut damping = None;
        while let Ok(Some(g)) = self.gt.receive() {
            if damping.is_none()
                && g.header.stamp_ns > after
                && matches!(
                    g.applied_mode(),
                    Ok(AppliedMode::SafetyDamping | AppliedMode::FallbackDamping)
                )
            {
                damping = Some(g);
            }
            if std::env::var_os("HALT_DEBUG").is_some() {
                eprintln!(
                    "gt seq {} applied {:?} age {} stamp {}",
                    g.header.seq,
                    g.applied_mode(),
                    g.command_age_ticks,
                    g.header.stamp_ns
                );
            }
            self.last_gt = Some(g);
        }
        while let Ok(Some(s)) = self.safety.receive() {
            if std::env::var_os("HALT_DEBUG").is_some() {
                eprintln!(
                    "safety tick {} state {:?} stamp {}",
                    s.tick,
                    s.state(),
                    s.header.stamp_ns
                );
            }
            self.last_safety = Some(s);
        }
        while let Ok(Some(c)) = self.ctl.receive() {
            self.last_ctl = Some(c);
        }
        damping
    }

    /// Safety OK, the sim applying the controller's commands, and those commands fresh.
    fn armed(&self) -> bool {
        let (Some(g), Some(c), Some(s)) = (&self.last_gt, &self.last_cmd, &self.last_safety) else {
            return false;
        };
        s.state() == Ok(SafetyState::Ok)
            && g.applied_mode() == Ok(AppliedMode::Command)
            && c.source_seq + 3 >= g.header.seq
    }
}

struct Set {
    artemis: PathBuf,
    run_dir: PathBuf,
    up: Child,
}

impl Set {
    fn cli(&self, args: &[&str]) -> Result<String, String> {
        let o = Command::new(&self.artemis)
            .arg("--run-dir")
            .arg(&self.run_dir)
            .args(args)
            .output()
            .map_err(|e| format!("cannot run {}: {e}", self.artemis.display()))?;
        let out = String::from_utf8_lossy(&o.stdout).into_owned();
        if o.status.success() {
            Ok(out)
        } else {
            Err(format!(
                "artemis {}: {}{}",
                args.join(" "),
                out.trim(),
                String::from_utf8_lossy(&o.stderr).trim()
            ))
        }
    }
}

impl Drop for Set {
    fn drop(&mut self) {
        let _ = self.cli(&["down"]);
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(10) {
            if let Ok(Some(_)) = self.up.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = self.up.kill();
        let _ = self.up.wait();
    }
}

fn wait_until(
    v: &mut View,
    within: Duration,
    what: &str,
    f: impl Fn(&View) -> bool,
) -> Result<(), String> {
    let t0 = Instant::now();
    loop {
        v.pump();
        if f(v) {
            return Ok(());
        }
        if t0.elapsed() > within {
            return Err(format!("timed out after {within:?} waiting for {what}"));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "?".into())
}

/// One signal, timed; then the controller is brought back and the robot re-armed.
/// `None`: the damping came from a trip latched before the controller's last command (e.g.
/// limbs touching on the gantry), not from the signal; the trial does not count.
fn trial(
    set: &Set,
    v: &mut View,
    signal: &'static str,
    settle: Duration,
) -> Result<Option<Trial>, String> {
    // Something else may have tripped safety since (a loaded machine): re-arm first. Then
    // 200 ms without damping, so the halt measured is the one this signal causes.
    let mut quiet = false;
    for _ in 0..5 {
        if wait_until(v, Duration::from_secs(2), "an armed robot", View::armed).is_err() {
            rearm(set, v, settle)?;
        }
        let t0 = Instant::now();
        quiet = true;
        while t0.elapsed() < Duration::from_millis(200) {
            quiet &= v.pump().is_none();
            std::thread::sleep(Duration::from_millis(2));
        }
        if quiet {
            break;
        }
    }
    if !quiet {
        return Err("the robot does not stay armed for 200 ms".into());
    }
    v.pump();
    // Not waited for here: `artemis kill` answers after the exit and the node clean-up, and
    // the bus queues are read meanwhile.
    let mut kill = Command::new(&set.artemis)
        .arg("--run-dir")
        .arg(&set.run_dir)
        .args(["kill", "controller", "--signal", signal])
        .stdout(std::process::Stdio::null())
        .spawn()
        .map_err(|e| format!("cannot run {}: {e}", set.artemis.display()))?;
    let t0 = Instant::now();
    let damping = loop {
        if let Some(g) = v.pump() {
            break g;
        }
        if t0.elapsed() > Duration::from_secs(3) {
            let _ = kill.wait();
            return Err(format!("SIG{signal}: no damping in the sim within 3 s"));
        }
        std::thread::sleep(Duration::from_micros(200));
    };
    match kill.wait() {
        Ok(st) if st.success() => {}
        other => {
            return Err(format!(
                "artemis kill controller --signal {signal}: {other:?}"
            ));
        }
    }
    // A command in flight when the damping was seen is still the controller's last one.
    v.pump();
    let last = v.last_cmd.ok_or("no command was ever seen")?;
    let trial = Trial {
        signal,
        latency_ms: damping.header.stamp_ns.saturating_sub(last.header.stamp_ns) as f64 / 1e6,
        ticks: (damping.header.seq - 1).saturating_sub(last.source_seq),
        by_safety: damping.applied_mode() == Ok(AppliedMode::SafetyDamping),
    };
    // Which check tripped, once safety has said so (it may follow the sim's fallback).
    let _ = wait_until(v, Duration::from_millis(500), "the trip", |v| {
        v.last_safety
            .is_some_and(|s| s.state() == Ok(SafetyState::HaltDamping))
    });
    let reason = v
        .last_safety
        .map(|s| s.reason().to_owned())
        .unwrap_or_default();
    let trip = v.last_safety.map_or(0, |s| s.trip_tick);
    println!(
        "SIG{signal:<4} {:6.2} ms {:3} ticks  damping by {:<8}  last command for tick {}, \
         damping at tick {} (sim's command age {}), safety tripped at tick {trip}: {reason}",
        trial.latency_ms,
        trial.ticks,
        if trial.by_safety { "safety" } else { "the sim" },
        last.source_seq,
        damping.header.seq - 1,
        damping.command_age_ticks,
    );
    match signal {
        "KILL" => set.cli(&["restart", "controller"]).map(drop)?,
        _ => set
            .cli(&["kill", "controller", "--signal", "CONT"])
            .map(drop)?,
    }
    rearm(set, v, settle).map_err(|e| format!("after SIG{signal}: {e}"))?;
    if trial.by_safety && trip <= last.source_seq {
        println!("  (not counted: safety had tripped before the signal)");
        return Ok(None);
    }
    Ok(Some(trial))
}

/// Re-arms (a few tries: safety refuses while the cause is still there) and lets it settle.
fn rearm(set: &Set, v: &mut View, settle: Duration) -> Result<(), String> {
    let mut rearmed = Err(String::new());
    for _ in 0..10 {
        rearmed = set.cli(&["rearm"]);
        match &rearmed {
            Ok(_) => break,
            // Limbs left touching (or on the floor): back to the keyframe, as an operator would.
            Err(e) if e.contains("artemis reset") => {
                set.cli(&["reset"])?;
            }
            Err(_) => std::thread::sleep(Duration::from_millis(300)),
        }
    }
    rearmed.map_err(|e| format!("re-arm: {e}"))?;
    wait_until(
        v,
        Duration::from_secs(20),
        "the re-armed robot",
        View::armed,
    )?;
    std::thread::sleep(settle);
    Ok(())
}

/// The load average and the distribution per signal and overall.
fn report(trials: &[Trial], within_ms: f64) {
    println!("load average {} at the end", loadavg());
    for signal in ["KILL", "STOP"] {
        let of: Vec<Trial> = trials
            .iter()
            .copied()
            .filter(|t| t.signal == signal)
            .collect();
        if !of.is_empty() {
            println!("SIG{signal}: {}", stats::summary(&of, within_ms));
        }
    }
    if !trials.is_empty() {
        println!("all: {}", stats::summary(trials, within_ms));
    }
}

fn run(a: &Args) -> Result<(), String> {
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let bin_dir = match &a.bin_dir {
        Some(d) => std::path::absolute(d).map_err(|e| e.to_string())?,
        None => exe.parent().ok_or("no binary folder")?.to_owned(),
    };
    let artemis = bin_dir.join("artemis");
    // A name, or a file as `artemis up --profile` takes it.
    let src = if a.profile.contains('/') || a.profile.ends_with(".toml") {
        PathBuf::from(&a.profile)
    } else {
        Path::new("config/launch").join(format!("{}.toml", a.profile))
    };
    let text = std::fs::read_to_string(&src).map_err(|e| {
        format!(
            "--profile {}: cannot read {} ({e}); run from the repository root",
            a.profile,
            src.display()
        )
    })?;
    let prefix = format!("hl{}_", std::process::id());
    let run_dir = std::env::temp_dir().join(format!("artemis-halt-latency-{}", std::process::id()));
    std::fs::create_dir_all(&run_dir).map_err(|e| e.to_string())?;
    let profile = run_dir.join("profile.toml");
    std::fs::write(
        &profile,
        text.replace("target/release", &bin_dir.display().to_string()),
    )
    .map_err(|e| e.to_string())?;
    let log = std::fs::File::create(run_dir.join("up.log")).map_err(|e| e.to_string())?;
    let mut up = Command::new(&artemis);
    up.arg("--run-dir")
        .arg(&run_dir)
        .args(["up", "--quiet", "--profile"])
        .arg(&profile)
        .env("ARTEMIS_IOX_PREFIX", &prefix)
        .stdout(log.try_clone().map_err(|e| e.to_string())?)
        .stderr(log);
    if a.no_realtime {
        up.arg("--no-realtime");
    }
    let set = Set {
        up: up
            .spawn()
            .map_err(|e| format!("cannot start {}: {e}", artemis.display()))?,
        artemis,
        run_dir: run_dir.clone(),
    };
    let bus = Bus::open_recorder("halt_latency", &BusConfig::with_prefix(&prefix))
        .map_err(|e| e.to_string())?;
    let mut v = View::new(&bus)?;
    wait_until(
        &mut v,
        Duration::from_secs(90),
        "the process set standing",
        View::armed,
    )
    .map_err(|e| format!("{e} (logs in {})", run_dir.display()))?;
    set.cli(&["gantry", "on"])?;
    std::thread::sleep(Duration::from_millis(a.settle_ms));
    let status = set.cli(&["status"])?;
    println!(
        "profile {}{}, load average {} at start",
        a.profile,
        if a.no_realtime { " --no-realtime" } else { "" },
        loadavg()
    );
    for l in status.lines().filter(|l| l.starts_with("real-time")) {
        println!("{l}");
    }
    let settle = Duration::from_millis(a.settle_ms);
    let mut trials = Vec::new();
    let (mut kills, mut stops) = (0, 0);
    // Alternating, so a change in the machine's load touches both alike.
    while kills < a.kills || stops < a.stops {
        let signal = if kills < a.kills && (kills <= stops || stops >= a.stops) {
            kills += 1;
            "KILL"
        } else {
            stops += 1;
            "STOP"
        };
        match trial(&set, &mut v, signal, settle) {
            Ok(Some(t)) => trials.push(t),
            Ok(None) if signal == "KILL" => kills -= 1,
            Ok(None) => stops -= 1,
            Err(e) => {
                // What was measured still counts; the error says why the run ended early.
                report(&trials, a.within_ms);
                return Err(format!(
                    "stopped after {} trials: {e} (logs in {})",
                    trials.len(),
                    run_dir.display()
                ));
            }
        }
    }
    report(&trials, a.within_ms);
    drop(set);
    if std::env::var_os("HALT_DEBUG").is_none() {
        let _ = std::fs::remove_dir_all(&run_dir);
    }
    Ok(())
}

fn main() -> ExitCode {
    let a: Args = clap::Parser::parse();
    match run(&a) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("artemis-halt-latency: {e}");
            ExitCode::FAILURE
        }
    }
}
