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
//! Exit codes: 0 stopped (signal or --max-ticks), 1 bad arguments/config/model, 2 bus failure.
use std::path::PathBuf;
use std::process::ExitCode;

use artemis_bus::{Bus, BusConfig};
use artemis_msgs::AppliedMode;
use artemis_sim::{ErrorByteFault, MujocoSim, Scene, SimConfig, SimMode, SimRunner};

const USAGE: &str = "usage: artemis-sim [--config FILE] [--model FILE] [--scene NAME_OR_FILE] \
[--lockstep | --realtime] \
[--wait-ms MS] [--max-ticks N] [--bus-prefix P] [--status-every N] [--no-safety] \
[--fault-error-byte JOINT:TICK:BYTE] [--rt-priority N]";

struct Args {
    config: Option<PathBuf>,
    model: Option<String>,
    scene: Option<String>,
    mode: Option<SimMode>,
    wait_ms: Option<f64>,
    max_ticks: Option<u64>,
    bus_prefix: Option<String>,
    status_every: u64,
    no_safety: bool,
    fault: Option<ErrorByteFault>,
    rt_priority: Option<i32>,
}

fn parse_args() -> Result<Args, String> {
    let mut a = Args {
        config: None,
        model: None,
        scene: None,
        mode: None,
        wait_ms: None,
        max_ticks: None,
        bus_prefix: None,
        status_every: 1000,
        no_safety: false,
        fault: None,
        rt_priority: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(arg) = it.next() {
        let mut value = |name: &str| it.next().ok_or_else(|| format!("{name} needs a value"));
        match arg.as_str() {
            "--config" => a.config = Some(value("--config")?.into()),
            "--model" => a.model = Some(value("--model")?),
            "--scene" => a.scene = Some(value("--scene")?),
            "--lockstep" => a.mode = Some(SimMode::Lockstep),
            "--realtime" => a.mode = Some(SimMode::RealTime),
            "--wait-ms" => a.wait_ms = Some(number(&value("--wait-ms")?, "--wait-ms")?),
            "--max-ticks" => a.max_ticks = Some(number(&value("--max-ticks")?, "--max-ticks")?),
            "--bus-prefix" => a.bus_prefix = Some(value("--bus-prefix")?),
            "--status-every" => {
                a.status_every = number(&value("--status-every")?, "--status-every")?
            }
            "--no-safety" => a.no_safety = true,
            "--fault-error-byte" => a.fault = Some(parse_fault(&value("--fault-error-byte")?)?),
            "--rt-priority" => {
                let p: i32 = number(&value("--rt-priority")?, "--rt-priority")?;
                if !(1..=99).contains(&p) {
                    return Err(format!("--rt-priority {p}: must be in 1..=99"));
                }
                a.rt_priority = Some(p);
            }
            "-h" | "--help" => return Err(USAGE.into()),
            other => return Err(format!("unknown argument {other:?}\n{USAGE}")),
        }
    }
    Ok(a)
}

fn number<T: std::str::FromStr>(s: &str, name: &str) -> Result<T, String> {
    s.parse()
        .map_err(|_| format!("{name}: not a valid number: {s:?}"))
}

/// `JOINT:TICK:BYTE`, JOINT by name or index.
fn parse_fault(s: &str) -> Result<ErrorByteFault, String> {
    let parts: Vec<&str> = s.split(':').collect();
    let [joint, tick, byte] = parts.as_slice() else {
        return Err(format!(
            "--fault-error-byte: expected JOINT:TICK:BYTE, got {s:?}"
        ));
    };
    let joint = artemis_joints::joint_index(joint)
        .or_else(|| joint.parse().ok().filter(|i| *i < artemis_joints::N_JOINTS))
        .ok_or_else(|| format!("--fault-error-byte: unknown joint {joint:?}"))?;
    let byte = if let Some(hex) = byte.strip_prefix("0x") {
        u8::from_str_radix(hex, 16).ok()
    } else {
        byte.parse().ok()
    }
    .ok_or_else(|| format!("--fault-error-byte: not a byte: {byte:?}"))?;
    Ok(ErrorByteFault {
        joint,
        tick: number(tick, "--fault-error-byte tick")?,
        byte,
    })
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
    if let Some(m) = a.mode {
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
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("artemis-sim: {e}");
            return ExitCode::from(1);
        }
    };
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
    let bus_cfg = args
        .bus_prefix
        .as_deref()
        .map(BusConfig::with_prefix)
        .unwrap_or_else(BusConfig::from_env);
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
    runner.set_error_byte_fault(args.fault);
    if let Some(p) = args.rt_priority {
        // Not fatal: the sim still runs, with overruns counted.
        match artemis_bus::set_realtime_priority(p) {
            Ok(()) => eprintln!("artemis-sim: running at SCHED_FIFO priority {p}"),
            Err(e) => eprintln!("artemis-sim: warning: {e}"),
        }
    }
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
                "artemis-sim: scene {} tick {} applied {}{} cmd_age {} misses ctrl/safety {}/{} invalid {} fallback {} overruns {} pushes {} refused {}",
                scene.name,
                report.tick,
                report.decision.applied,
                if runner.is_held() { " (held)" } else { "" },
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
