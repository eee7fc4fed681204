//! `artemis-sim`: the simulation interface process (Section 3.1.2).
//!
//! ```text
//! artemis-sim [--config FILE] [--model FILE] [--scene NAME_OR_FILE] [--lockstep | --realtime] [--wait-ms MS]
//!             [--max-ticks N] [--bus-prefix P] [--status-every N] [--no-safety]
//!             [--fault-error-byte JOINT:TICK:BYTE] [--rt-priority N]
//! ```
//! Defaults come from `config/sim.toml` (if present) and are overridden by the flags.
//! `--scene NAME` is `scenes/NAME.toml` beside the config file (`config/scenes/NAME.toml`);
//! a value with a `/` or ending in `.toml` is a file path. `flat` (the default) is the model's
//! floor alone and needs no file.
//! The iceoryx2 prefix is `--bus-prefix`, else `$ARTEMIS_IOX_PREFIX`, else `artemis_`.
//! Exit codes: 0 stopped (signal or --max-ticks), 1 bad config/scene/model, 2 usage error (bad
//! or unknown option, clap's message naming it) or bus failure (e.g. a peer's layout mismatch).
use std::path::PathBuf;
use std::process::ExitCode;

use artemis_bus::Bus;
use artemis_msgs::AppliedMode;
use artemis_sim::{ErrorByteFault, MujocoSim, Scene, SimConfig, SimMode, SimRunner};

/// The simulation interface process: MuJoCo at 1 kHz, publishes joint states, IMU samples and
/// ground truth, applies joint commands (lockstep: waits for each tick's command). Options
/// override `config/sim.toml`.
#[derive(clap::Parser, Debug)]
#[command(name = "artemis-sim", version, args_override_self = true)]
struct Args {
    /// Simulation configuration [default: config/sim.toml if present, else built-in defaults].
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// MuJoCo model (MJCF) [default: `model` of the config].
    #[arg(long, value_name = "FILE")]
    model: Option<String>,
    /// Terrain: a name (scenes/NAME.toml beside the config) or a scene file; `flat` = the
    /// model's floor [default: `scene` of the config].
    #[arg(long, value_name = "NAME_OR_FILE")]
    scene: Option<String>,
    /// Lockstep: wait for the command of every tick (deterministic).
    #[arg(long, overrides_with = "realtime")]
    lockstep: bool,
    /// Real time: one tick per millisecond of wall time.
    #[arg(long, overrides_with = "lockstep")]
    realtime: bool,
    /// Lockstep: how long to wait for a tick's command, ms (0 < MS <= 10000)
    /// [default: `lockstep.wait_ms` of the config].
    #[arg(long, value_name = "MS", value_parser = wait_ms, allow_negative_numbers = true)]
    wait_ms: Option<f64>,
    /// Stop after N ticks (0 = run until a signal) [default: `max_ticks` of the config].
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    max_ticks: Option<u64>,
    #[command(flatten)]
    bus: artemis_cli::BusArgs,
    /// Print a status line every N ticks (0 = never).
    #[arg(
        long,
        value_name = "N",
        default_value_t = 1000,
        allow_negative_numbers = true
    )]
    status_every: u64,
    /// Do not require a safety status to apply commands (`defence.require_safety = false`).
    #[arg(long)]
    no_safety: bool,
    /// Test fault: from tick TICK, report BYTE (decimal or 0x hex) as JOINT's (name or index)
    /// error byte.
    #[arg(long, value_name = "JOINT:TICK:BYTE", value_parser = parse_fault)]
    fault_error_byte: Option<ErrorByteFault>,
    // --rt-*: the sim loop (the only thread).
    #[command(flatten)]
    rt: artemis_cli::RtArgs,
}

impl Args {
    /// `--lockstep` or `--realtime`, whichever came last.
    fn mode(&self) -> Option<SimMode> {
        if self.lockstep {
            Some(SimMode::Lockstep)
        } else if self.realtime {
            Some(SimMode::RealTime)
        } else {
            None
        }
    }
}

/// ` gantry T N` on the status line while the gantry is engaged (formatting, no allocation).
struct GantryNote<'a>(&'a artemis_sim::gantry::Gantry);

impl std::fmt::Display for GantryNote<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.0.engaged {
            write!(f, " gantry {:.0} N", self.0.tension)
        } else {
            Ok(())
        }
    }
}

/// A lockstep wait in (0, 10000] ms (what the config accepts for `lockstep.wait_ms`).
fn wait_ms(s: &str) -> Result<f64, String> {
    s.parse()
        .ok()
        .filter(|w: &f64| w.is_finite() && *w > 0.0 && *w <= 10_000.0)
        .ok_or_else(|| "must be a number of ms in (0, 10000]".into())
}

/// `JOINT:TICK:BYTE`, JOINT by name or index.
fn parse_fault(s: &str) -> Result<ErrorByteFault, String> {
    let parts: Vec<&str> = s.split(':').collect();
    let [joint, tick, byte] = parts.as_slice() else {
        return Err("expected JOINT:TICK:BYTE".into());
    };
    let joint = artemis_joints::joint_index(joint)
        .or_else(|| joint.parse().ok().filter(|i| *i < artemis_joints::N_JOINTS))
        .ok_or_else(|| format!("unknown joint {joint:?}"))?;
    let byte = if let Some(hex) = byte.strip_prefix("0x") {
        u8::from_str_radix(hex, 16).ok()
    } else {
        byte.parse().ok()
    }
    .ok_or_else(|| format!("not a byte: {byte:?}"))?;
    let tick = tick
        .parse()
        .map_err(|_| format!("not a tick number: {tick:?}"))?;
    Ok(ErrorByteFault { joint, tick, byte })
}

/// The configuration and the folder scene names resolve in (`scenes/` beside the file).
fn load_config(a: &Args) -> Result<(SimConfig, PathBuf), String> {
    let default = PathBuf::from("config/sim.toml");
    let file = a.config.clone().or(default.exists().then_some(default));
    let mut cfg = match &file {
        Some(p) => SimConfig::load(p).map_err(|e| e.to_string())?,
        None => SimConfig::default(),
    };
    let scenes_dir = file
        .as_deref()
        .and_then(|p| p.parent())
        .map(|d| d.join("scenes"))
        .unwrap_or_else(|| PathBuf::from("config/scenes"));
    if let Some(m) = &a.model {
        cfg.model = m.clone();
    }
    if let Some(s) = &a.scene {
        cfg.scene = s.clone();
    }
    if let Some(m) = a.mode() {
        cfg.mode = m;
    }
    if let Some(w) = a.wait_ms {
        cfg.lockstep.wait_ms = w;
    }
    if let Some(n) = a.max_ticks {
        cfg.max_ticks = n;
    }
    if a.no_safety {
        cfg.defence.require_safety = false;
    }
    cfg.validate("command line").map_err(|e| e.to_string())?;
    Ok((cfg, scenes_dir))
}

fn main() -> ExitCode {
    let args: Args = clap::Parser::parse();
    let mut rt = args.rt.start(&[]);
    let (cfg, scenes_dir) = match load_config(&args) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("artemis-sim: {e}");
            return ExitCode::from(1);
        }
    };
    let scene_file = Scene::resolve(&cfg.scene, &scenes_dir);
    // `flat` needs no file: run without config/ (e.g. from a crate folder) on the bare floor.
    let scene = if cfg.scene == "flat" && !scene_file.exists() {
        Ok(Scene::flat())
    } else {
        Scene::load(&scene_file)
    };
    let scene = match scene {
        Ok(s) => s,
        Err(e) => {
            eprintln!("artemis-sim: {e}");
            return ExitCode::from(1);
        }
    };
    let sim = match MujocoSim::load_with_scene(cfg.model.as_ref(), &scene) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("artemis-sim: {e}");
            return ExitCode::from(1);
        }
    };
    let bus_cfg = args.bus.bus_config();
    let bus = match Bus::open("sim", &bus_cfg) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("artemis-sim: {e}");
            return ExitCode::from(2);
        }
    };
    let cleaned = bus.cleanup_dead_nodes();
    if cleaned.cleaned > 0 {
        eprintln!(
            "artemis-sim: removed {} dead iceoryx2 node(s)",
            cleaned.cleaned
        );
    }
    let mut runner = match SimRunner::new(&bus, sim, &cfg) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("artemis-sim: {e}");
            return ExitCode::from(2);
        }
    };
    runner.set_error_byte_fault(args.fault_error_byte);
    // Not fatal when refused: the sim still runs, with overruns counted.
    rt.main_thread("sim");
    rt.report("artemis-sim");
    eprintln!(
        "artemis-sim: {} mode, model {}, scene {} ({}, {} static geoms), bus prefix {:?}",
        match cfg.mode {
            SimMode::Lockstep => "lockstep",
            SimMode::RealTime => "real-time",
        },
        cfg.model,
        scene.name,
        scene.origin,
        scene.geoms.len(),
        bus_cfg.prefix
    );
    while !bus.termination_requested() && (cfg.max_ticks == 0 || runner.tick() <= cfg.max_ticks) {
        let report = match runner.step() {
            Ok(r) => r,
            Err(e) => {
                eprintln!("artemis-sim: {e}");
                return ExitCode::from(2);
            }
        };
        if args.status_every > 0 && report.tick % args.status_every == 0 {
            let c = runner.counters();
            // No allocation in the loop: a missing command age prints as -1.
            eprintln!(
                "artemis-sim: scene {} tick {} applied {}{}{} cmd_age {} misses ctrl/safety {}/{} invalid {} fallback {} overruns {} pushes {} refused {}",
                scene.name,
                report.tick,
                report.decision.applied,
                if runner.is_held() { " (held)" } else { "" },
                GantryNote(runner.sim().gantry()),
                report.decision.command_age.map_or(-1, |a| a as i64),
                c.controller_misses,
                c.safety_misses,
                c.invalid_commands,
                c.fallback_damping_ticks,
                c.overruns,
                c.pushes,
                c.pushes_rejected + c.pushes_unknown_body,
            );
            if report.decision.applied == AppliedMode::FallbackDamping {
                eprintln!(
                    "artemis-sim: damping on its own ({:?})",
                    report.decision.fallback
                );
            }
        }
    }
    let c = runner.counters();
    eprintln!("artemis-sim: stopped after {} ticks ({c:?})", c.ticks);
    ExitCode::SUCCESS
}
