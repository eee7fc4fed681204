//! Command-line options that several binaries share, defined once so that every process
//! spells, documents and checks them the same way. A binary adds them to its own clap
//! struct with `#[command(flatten)]`.

use artemis_bus::BusConfig;

/// Which bus the process joins (every process of one set uses the same prefix).
#[derive(clap::Args, Debug, Clone, Default, PartialEq, Eq)]
pub struct BusArgs {
    /// iceoryx2 service prefix (default: $ARTEMIS_IOX_PREFIX, else `artemis_`).
    #[arg(long, value_name = "PREFIX")]
    pub bus_prefix: Option<String>,
}

impl BusArgs {
    /// The bus configuration: the option, else the environment, else the default prefix.
    pub fn bus_config(&self) -> BusConfig {
        self.bus_prefix
            .as_deref()
            .map(BusConfig::with_prefix)
            .unwrap_or_else(BusConfig::from_env)
    }
}

/// Real-time settings of a process (`artemis_rt`): what a launch profile's `realtime` table
/// becomes on the command line (`artemis_rt::RtSettings::to_args`).
#[derive(clap::Args, Debug, Clone, Default, PartialEq, Eq)]
pub struct RtArgs {
    /// SCHED_FIFO priority (1..=99) of the time-critical thread [default: normal scheduling].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(i32).range(1..=99), allow_negative_numbers = true)]
    pub rt_priority: Option<i32>,
    /// SCHED_FIFO priority of another named thread of the process (repeatable).
    #[arg(long, value_name = "NAME=N", value_parser = artemis_rt::parse_thread)]
    pub rt_thread: Vec<(String, i64)>,
    /// Lock all memory (mlockall), so page faults cannot stall a tick.
    #[arg(long)]
    pub rt_lock_memory: bool,
    /// CPUs the process may run on, as `taskset -c` (`1`, `0,2-3`) [default: any].
    #[arg(long, value_name = "LIST", value_parser = cpus)]
    pub rt_cpus: Option<Cpus>,
}

/// A `--rt-cpus` list (a newtype: clap would take a bare `Vec` for repeated values).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Cpus(pub Vec<i64>);

fn cpus(s: &str) -> Result<Cpus, String> {
    artemis_rt::parse_cpus(s).map(Cpus)
}

impl RtArgs {
    /// The settings these options ask for.
    pub fn settings(&self) -> artemis_rt::RtSettings {
        artemis_rt::RtSettings {
            priority: self.rt_priority.map(i64::from),
            threads: self.rt_thread.iter().cloned().collect(),
            lock_memory: self.rt_lock_memory,
            cpus: self.rt_cpus.clone().map(|c| c.0).unwrap_or_default(),
        }
    }

    /// Locks memory and sets the affinity (first thing in `main`); a `--rt-thread` naming none
    /// of `threads` is a usage error (exit 2). Then `main_thread` / `thread` and `report`.
    pub fn start(&self, threads: &[&str]) -> artemis_rt::Realtime {
        let s = self.settings();
        if let Err(e) = s.check_threads(threads) {
            clap::Error::raw(clap::error::ErrorKind::ValueValidation, format!("{e}\n")).exit();
        }
        artemis_rt::Realtime::start(&s)
    }
}

/// Overrides of single keys of a process's TOML config: how a launch profile runs the same
/// config with, e.g., the serial ports pointed at emulators (`--set chains.lower.port=/tmp/x`).
#[derive(clap::Args, Debug, Clone, Default, PartialEq, Eq)]
pub struct ConfigSets {
    /// Replace one key of the config file, as a dotted TOML key and a value (`--set
    /// bus.margin_us=20000`, `--set chains.lower.port=/tmp/artemis-emu-lower`); repeatable. The
    /// value is read as TOML, else as a string; the tables on the way must exist.
    #[arg(long = "set", value_name = "KEY=VALUE", value_parser = parse_set)]
    pub sets: Vec<String>,
}

fn parse_set(s: &str) -> Result<String, String> {
    split_set(s)?;
    Ok(s.to_string())
}

impl ConfigSets {
    /// Reads `path`, applies the overrides, and hands the text to `parse` with an origin that
    /// names the file and the overrides. Errors name the file, or the `--set` that failed.
    pub fn load<T, E: std::fmt::Display>(
        &self,
        path: &str,
        parse: impl FnOnce(&str, &str) -> Result<T, E>,
    ) -> Result<T, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {path}: {e}"))?;
        if self.sets.is_empty() {
            return parse(&text, path).map_err(|e| e.to_string());
        }
        let text = self.apply(&text).map_err(|e| format!("{path}: {e}"))?;
        let origin = format!("{path} with --set {}", self.sets.join(" --set "));
        parse(&text, &origin).map_err(|e| e.to_string())
    }

    /// The TOML `text` with the overrides applied.
    pub fn apply(&self, text: &str) -> Result<String, String> {
        let mut root: toml::Table = toml::from_str(text).map_err(|e| e.to_string())?;
        for set in &self.sets {
            apply_set(&mut root, set).map_err(|e| format!("--set {set}: {e}"))?;
        }
        Ok(root.to_string())
    }
}

/// The dotted key and the value of one `a.b.c=value`: the value read as TOML, else as a string.
fn split_set(set: &str) -> Result<(Vec<&str>, toml::Value), String> {
    let (key, value) = set
        .split_once('=')
        .ok_or_else(|| "expected KEY=VALUE".to_string())?;
    let parts: Vec<&str> = key.trim().split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(format!("bad key {:?}", key.trim()));
    }
    let value = value.trim();
    let value = toml::from_str::<toml::Table>(&format!("v = {value}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(value.to_string()));
    Ok((parts, value))
}

/// Sets one `a.b.c=value` in `root`. The tables on the way must exist, so a typo in a table
/// name is an error rather than a new table nobody reads.
fn apply_set(root: &mut toml::Table, set: &str) -> Result<(), String> {
    let (parts, value) = split_set(set)?;
    let Some((last, tables)) = parts.split_last() else {
        return Err("empty key".into());
    };
    let mut t = root;
    for (i, p) in tables.iter().enumerate() {
        t = match t.get_mut(*p) {
            Some(toml::Value::Table(x)) => x,
            _ => return Err(format!("no table [{}] in the file", tables[..=i].join("."))),
        };
    }
    t.insert((*last).to_string(), value);
    Ok(())
}

#[cfg(test)]
mod set_tests {
    use super::*;

    #[test]
    fn set_overrides_replace_keys_and_name_what_was_wrong() {
        let text = "[bus]\nbaud = 8000000\nmargin_us = 2000\n[chains.lower]\nport = \"/dev/a\"\n";
        let sets = |v: &[&str]| ConfigSets {
            sets: v.iter().map(|s| s.to_string()).collect(),
        };
        let out = sets(&["chains.lower.port=/tmp/emu", "bus.margin_us = 20000"])
            .apply(text)
            .unwrap();
        let t: toml::Table = toml::from_str(&out).unwrap();
        assert_eq!(t["chains"]["lower"]["port"].as_str(), Some("/tmp/emu"));
        assert_eq!(t["bus"]["margin_us"].as_integer(), Some(20000));
        assert_eq!(t["bus"]["baud"].as_integer(), Some(8000000));
        for (set, says) in [
            ("chains.lowr.port=/tmp/x", "no table [chains.lowr]"),
            ("bus.margin_us", "expected KEY=VALUE"),
            ("bus..baud=1", "bad key"),
        ] {
            let e = sets(&[set]).apply(text).unwrap_err();
            assert!(e.contains(says) && e.contains(set), "{set}: {e}");
        }
        // The shape is checked when the option is parsed; the tables once the file is read.
        assert!(parse_set("bus.margin_us").is_err());
        assert!(parse_set("chains.lowr.port=/x").is_ok());
    }
}

/// The convention's checks for each binary's `tests/cli.rs`: `--help` exits 0 and lists the
/// options, a usage error exits 2 and names the option.
pub mod check {
    use std::process::{Command, Output};

    /// Runs binary `exe` with `args` and collects its output.
    pub fn run(exe: &str, args: &[&str]) -> Output {
        Command::new(exe)
            .args(args)
            .output()
            .unwrap_or_else(|e| panic!("cannot run {exe}: {e}"))
    }

    /// `exe args` exits 0 and its stdout mentions every item.
    pub fn help_lists(exe: &str, args: &[&str], items: &[&str]) {
        let o = run(exe, args);
        let out = String::from_utf8_lossy(&o.stdout);
        assert_eq!(o.status.code(), Some(0), "{args:?}: {out}");
        for item in items {
            assert!(out.contains(item), "{item} missing from {args:?}: {out}");
        }
    }

    /// `exe args` is a usage error: exit 2, and stderr names `option`.
    pub fn usage_error(exe: &str, args: &[&str], option: &str) {
        let o = run(exe, args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(option), "{args:?}: {err}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser, Debug)]
    struct Both {
        #[command(flatten)]
        bus: BusArgs,
        #[command(flatten)]
        rt: RtArgs,
        #[arg(long)]
        other: bool,
    }

    #[test]
    fn shared_options_parse_in_any_order_and_bad_priorities_name_the_option() {
        let a = Both::try_parse_from(["x", "--rt-priority", "10", "--other", "--bus-prefix", "p_"])
            .unwrap();
        assert_eq!(a.bus.bus_prefix.as_deref(), Some("p_"));
        assert_eq!(a.bus.bus_config().prefix, "p_");
        assert_eq!(a.rt.rt_priority, Some(10));
        assert!(a.other);
        for bad in ["0", "100", "-3", "high"] {
            let e = Both::try_parse_from(["x", "--rt-priority", bad]).unwrap_err();
            assert_eq!(e.exit_code(), 2);
            assert!(e.to_string().contains("--rt-priority"), "{e}");
        }
        let none = Both::try_parse_from(["x"]).unwrap();
        assert_eq!(none.bus, BusArgs::default());
        assert_eq!(none.rt.rt_priority, None);
        assert!(none.rt.settings().is_empty());
    }

    #[test]
    fn profile_settings_round_trip_through_the_options() {
        let s = artemis_rt::RtSettings {
            priority: Some(75),
            threads: [("planner".to_owned(), 70)].into(),
            lock_memory: true,
            cpus: vec![0, 1],
        };
        let mut argv = vec!["x".to_owned()];
        argv.extend(s.to_args());
        let a = Both::try_parse_from(argv).unwrap();
        assert_eq!(a.rt.settings(), s);
        for (args, option) in [
            (&["--rt-thread", "planner"][..], "--rt-thread"),
            (&["--rt-thread", "planner=100"], "--rt-thread"),
            (&["--rt-cpus", "1-0"], "--rt-cpus"),
            (&["--rt-cpus", "x"], "--rt-cpus"),
        ] {
            let e = Both::try_parse_from(std::iter::once(&"x").chain(args)).unwrap_err();
            assert_eq!(e.exit_code(), 2);
            assert!(e.to_string().contains(option), "{e}");
        }
    }
}
