//! Real-time settings of one process, the same code in every process: SCHED_FIFO priorities
//! of its named threads, `mlockall`, CPU affinity (docs/SUPERVISOR.md "Real-time settings").
//!
//! A launch profile gives them per process (`realtime = { … }`, [`RtSettings`]); the supervisor
//! hands them over as the shared `--rt-*` options ([`RtSettings::to_args`]); the process applies
//! them with [`Realtime`] and prints one summary line, or exactly one warning naming what was
//! not applied and how to grant it. Nothing here is fatal: without privileges a process runs on
//! the default scheduler, as before. [`observe`] reads back from `/proc` what a process really
//! runs with (`artemis status`).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::os::unix::thread::JoinHandleExt;

use nix::sched::CpuSet;
use nix::sys::mman::{MlockAllFlags, mlockall};
use nix::unistd::Pid;
use serde::Deserialize;

/// Highest CPU index an affinity mask can hold.
pub const MAX_CPUS: usize = CpuSet::count();

/// The settings of one process, as a launch profile writes them. Integers are kept wide so
/// that [`validate`](RtSettings::validate) can name an out-of-range value instead of serde.
#[derive(Debug, Clone, Default, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RtSettings {
    /// SCHED_FIFO priority (1..=99) of the process's time-critical thread (its main loop).
    #[serde(default)]
    pub priority: Option<i64>,
    /// SCHED_FIFO priorities of other named threads of the process (the controller's `planner`).
    #[serde(default)]
    pub threads: BTreeMap<String, i64>,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)`, so page faults cannot stall a tick.
    #[serde(default)]
    pub lock_memory: bool,
    /// CPUs the whole process may run on (empty: no change).
    #[serde(default)]
    pub cpus: Vec<i64>,
}

impl RtSettings {
    /// Nothing asked for.
    pub fn is_empty(&self) -> bool {
        self.priority.is_none()
            && self.threads.is_empty()
            && !self.lock_memory
            && self.cpus.is_empty()
    }

    /// Checks ranges; the error names the field (`priority`, `threads.planner`, `cpus`).
    pub fn validate(&self) -> Result<(), String> {
        let prio = |field: &str, p: i64| {
            if (1..=99).contains(&p) {
                Ok(())
            } else {
                Err(format!(
                    "{field} = {p} is not a SCHED_FIFO priority (1..=99)"
                ))
            }
        };
        if let Some(p) = self.priority {
            prio("priority", p)?;
        }
        for (name, p) in &self.threads {
            if name.is_empty()
                || !name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
            {
                return Err(format!(
                    "threads: {name:?} is not a thread name [A-Za-z0-9_-]"
                ));
            }
            prio(&format!("threads.{name}"), *p)?;
        }
        for (i, c) in self.cpus.iter().enumerate() {
            if !(0..MAX_CPUS as i64).contains(c) {
                return Err(format!("cpus: {c} is not a CPU index (0..{MAX_CPUS})"));
            }
            if self.cpus[..i].contains(c) {
                return Err(format!("cpus: CPU {c} is listed twice"));
            }
        }
        Ok(())
    }

    /// The shared command-line options that carry these settings (`artemis_cli::RtArgs`).
    pub fn to_args(&self) -> Vec<String> {
        let mut a = Vec::new();
        if let Some(p) = self.priority {
            a.extend(["--rt-priority".to_owned(), p.to_string()]);
        }
        for (name, p) in &self.threads {
            a.extend(["--rt-thread".to_owned(), format!("{name}={p}")]);
        }
        if self.lock_memory {
            a.push("--rt-lock-memory".to_owned());
        }
        if !self.cpus.is_empty() {
            let list: Vec<String> = self.cpus.iter().map(|c| c.to_string()).collect();
            a.extend(["--rt-cpus".to_owned(), list.join(",")]);
        }
        a
    }

    /// Refuses thread names the process does not have (a typo would otherwise do nothing).
    pub fn check_threads(&self, known: &[&str]) -> Result<(), String> {
        match self.threads.keys().find(|n| !known.contains(&n.as_str())) {
            None => Ok(()),
            Some(n) if known.is_empty() => Err(format!(
                "--rt-thread {n}: this process has no thread to prioritise besides its main loop (--rt-priority)"
            )),
            Some(n) => Err(format!(
                "--rt-thread {n}: unknown thread (this process has: {})",
                known.join(", ")
            )),
        }
    }
}

/// `0,2-3` → `[0, 2, 3]` (the `--rt-cpus` syntax, as `taskset -c`).
pub fn parse_cpus(s: &str) -> Result<Vec<i64>, String> {
    let mut out = Vec::new();
    for part in s.split(',') {
        let num = |x: &str| {
            x.trim()
                .parse::<i64>()
                .map_err(|_| format!("{x:?} is not a CPU index"))
        };
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b) = (num(a)?, num(b)?);
                if a > b {
                    return Err(format!("{part:?} is an empty range"));
                }
                out.extend(a..=b);
            }
            None => out.push(num(part)?),
        }
    }
    let s = RtSettings {
        cpus: out,
        ..Default::default()
    };
    s.validate()?;
    Ok(s.cpus)
}

/// `NAME=PRIORITY` (the `--rt-thread` syntax).
pub fn parse_thread(s: &str) -> Result<(String, i64), String> {
    let (name, p) = s
        .split_once('=')
        .ok_or_else(|| format!("{s:?}: expected NAME=PRIORITY"))?;
    let p: i64 = p
        .parse()
        .map_err(|_| format!("{p:?} is not a SCHED_FIFO priority (1..=99)"))?;
    let mut t = RtSettings::default();
    t.threads.insert(name.to_owned(), p);
    t.validate()?;
    Ok((name.to_owned(), p))
}

/// What could not be applied, grouped by the privilege that would grant it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Grant {
    Fifo,
    Lock,
    Cpu,
}

/// Applies [`RtSettings`] in a running process and collects the outcome, so that the process
/// prints one line: what was applied ([`summary`](Realtime::summary)) and at most one warning
/// ([`warning`](Realtime::warning)).
#[derive(Debug, Default)]
pub struct Realtime {
    settings: RtSettings,
    fifo: Vec<String>,
    locked: bool,
    cpus: Option<String>,
    refused: Vec<(Grant, String, String)>,
}

impl Realtime {
    /// Locks memory and sets the CPU affinity of every thread the process has so far (threads
    /// started later inherit it). Call it first in `main`.
    pub fn start(settings: &RtSettings) -> Realtime {
        let mut rt = Realtime {
            settings: settings.clone(),
            ..Default::default()
        };
        if settings.lock_memory {
            match mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE) {
                Ok(()) => rt.locked = true,
                Err(e) => rt
                    .refused
                    .push((Grant::Lock, "mlockall".into(), e.desc().into())),
            }
        }
        if !settings.cpus.is_empty() {
            let list = cpu_list(&settings.cpus);
            let mut set = CpuSet::new();
            for c in &settings.cpus {
                // Validated: within the mask.
                let _ = set.set(*c as usize);
            }
            match set_affinity(&tasks(), &set) {
                Ok(()) => rt.cpus = Some(list),
                Err(e) => {
                    rt.refused
                        .push((Grant::Cpu, format!("CPU affinity {list}"), e.desc().into()))
                }
            }
        }
        rt
    }

    /// SCHED_FIFO at `priority` for the calling thread (the process's main loop), `label`
    /// naming it in the report.
    pub fn main_thread(&mut self, label: &str) {
        if let Some(p) = self.settings.priority {
            // SAFETY: pthread_self is always valid for the calling thread.
            let t = unsafe { nix::libc::pthread_self() };
            self.set_fifo(t, label, p);
        }
    }

    /// SCHED_FIFO for thread `name` (its `threads` entry, if any), set from the thread that
    /// started it, so the report is complete as soon as the threads are started.
    pub fn thread<T>(&mut self, name: &str, handle: &std::thread::JoinHandle<T>) {
        if let Some(&p) = self.settings.threads.get(name) {
            self.set_fifo(handle.as_pthread_t(), name, p);
        }
    }

    fn set_fifo(&mut self, t: nix::libc::pthread_t, label: &str, p: i64) {
        let param = nix::libc::sched_param {
            sched_priority: p as i32,
        };
        // SAFETY: `t` is a live thread of this process (the caller holds it); `param` outlives the call.
        let r = unsafe { nix::libc::pthread_setschedparam(t, nix::libc::SCHED_FIFO, &param) };
        if r == 0 {
            self.fifo.push(format!("{p} ({label})"));
        } else {
            let e = nix::errno::Errno::from_raw(r);
            self.refused.push((
                Grant::Fifo,
                format!("SCHED_FIFO {p} ({label})"),
                e.desc().into(),
            ));
        }
    }

    /// Whether SCHED_FIFO was granted to at least one thread (the main loop, where asked).
    pub fn fifo_granted(&self) -> bool {
        !self.fifo.is_empty()
    }

    /// What was applied, e.g. `SCHED_FIFO 75 (interface), 70 (planner); memory locked; CPUs 1`;
    /// `None` if nothing was asked for or nothing was applied.
    pub fn summary(&self) -> Option<String> {
        let mut parts = Vec::new();
        if !self.fifo.is_empty() {
            parts.push(format!("SCHED_FIFO {}", self.fifo.join(", ")));
        }
        if self.locked {
            parts.push("memory locked".into());
        }
        if let Some(c) = &self.cpus {
            parts.push(format!("CPUs {c}"));
        }
        (!parts.is_empty()).then(|| parts.join("; "))
    }

    /// The one warning: everything that was refused, why, and how to grant it.
    pub fn warning(&self) -> Option<String> {
        if self.refused.is_empty() {
            return None;
        }
        let mut refused = self.refused.clone();
        refused.sort_by_key(|r| r.0);
        let mut out = String::from("warning: real-time settings not applied: ");
        let mut first = true;
        for grant in [Grant::Fifo, Grant::Lock, Grant::Cpu] {
            let of: Vec<&(Grant, String, String)> =
                refused.iter().filter(|r| r.0 == grant).collect();
            let Some(last) = of.last() else { continue };
            if !first {
                out += "; ";
            }
            first = false;
            let what: Vec<&str> = of.iter().map(|r| r.1.as_str()).collect();
            let _ = write!(out, "{} ({})", what.join(", "), last.2);
            out += match grant {
                Grant::Fifo => {
                    " -> running on the default scheduler; grant CAP_SYS_NICE or an rtprio limit \
                     (`ulimit -r 99`, `rtprio` in /etc/security/limits.conf)"
                }
                Grant::Lock => {
                    " -> memory not locked; grant CAP_IPC_LOCK or raise the memlock limit \
                     (`ulimit -l unlimited`, `memlock` in /etc/security/limits.conf)"
                }
                Grant::Cpu => " -> any CPU; name CPUs this machine has (`nproc`, `taskset -pc $$`)",
            };
        }
        Some(out)
    }

    /// Prints the summary and the warning (if any) on stderr, each prefixed with `process: `.
    pub fn report(&self, process: &str) {
        if let Some(s) = self.summary() {
            eprintln!("{process}: real-time: {s}");
        }
        if let Some(w) = self.warning() {
            eprintln!("{process}: {w}");
        }
    }
}

/// `[1, 2, 3, 5]` → `1-3,5`.
fn cpu_list(cpus: &[i64]) -> String {
    let mut v = cpus.to_vec();
    v.sort_unstable();
    let mut out = Vec::new();
    let mut i = 0;
    while i < v.len() {
        let mut j = i;
        while j + 1 < v.len() && v[j + 1] == v[j] + 1 {
            j += 1;
        }
        out.push(if i == j {
            v[i].to_string()
        } else {
            format!("{}-{}", v[i], v[j])
        });
        i = j + 1;
    }
    out.join(",")
}

/// Sets `set` on each thread of `tids`, the last refusal if any. A thread that ended after
/// `/proc/self/task` was read (ESRCH) needs no mask and is not a refusal.
fn set_affinity(tids: &[i32], set: &CpuSet) -> nix::Result<()> {
    let mut err = Ok(());
    for &tid in tids {
        match nix::sched::sched_setaffinity(Pid::from_raw(tid), set) {
            Ok(()) | Err(nix::errno::Errno::ESRCH) => {}
            Err(e) => err = Err(e),
        }
    }
    err
}

/// This process's thread ids (`/proc/self/task`); the calling thread's if that is unreadable.
fn tasks() -> Vec<i32> {
    let mut v: Vec<i32> = std::fs::read_dir("/proc/self/task")
        .map(|d| {
            d.filter_map(|e| e.ok()?.file_name().to_str()?.parse().ok())
                .collect()
        })
        .unwrap_or_default();
    if v.is_empty() {
        v.push(0);
    }
    v
}

/// One thread's scheduling as `/proc/PID/task/TID/stat` shows it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ThreadSched {
    /// `comm` (the thread's name, at most 15 bytes).
    pub name: String,
    /// Scheduling policy (`SCHED_OTHER` = 0, `SCHED_FIFO` = 1, `SCHED_RR` = 2, …).
    pub policy: u32,
    /// Real-time priority (0 under the normal policies).
    pub rt_priority: u32,
}

/// Parses a `stat` line: the name between the parentheses, `rt_priority` (field 40) and
/// `policy` (field 41).
pub fn parse_stat(line: &str) -> Option<ThreadSched> {
    let open = line.find('(')?;
    let close = line.rfind(')')?;
    let name = line.get(open + 1..close)?.to_owned();
    let rest: Vec<&str> = line.get(close + 1..)?.split_whitespace().collect();
    // `rest[0]` is field 3 (state).
    Some(ThreadSched {
        name,
        rt_priority: rest.get(37)?.parse().ok()?,
        policy: rest.get(38)?.parse().ok()?,
    })
}

/// A process's real-time state as the kernel reports it.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Observed {
    /// Every thread.
    pub threads: Vec<ThreadSched>,
    /// `VmLck` of `/proc/PID/status`, kiB.
    pub locked_kib: u64,
    /// `Cpus_allowed_list` of `/proc/PID/status`.
    pub cpus: String,
}

impl Observed {
    /// One line: `FIFO 80 artemis-sim; 1 other thread normal; locked 310 MiB; CPUs 0-1`.
    pub fn summary(&self) -> String {
        let rt: Vec<String> = self
            .threads
            .iter()
            .filter(|t| t.policy == 1 || t.policy == 2)
            .map(|t| {
                let pol = if t.policy == 1 { "FIFO" } else { "RR" };
                format!("{pol} {} {}", t.rt_priority, t.name)
            })
            .collect();
        let normal = self.threads.len() - rt.len();
        let mut out = if rt.is_empty() {
            "normal scheduling".to_owned()
        } else {
            let mut s = rt.join(", ");
            if normal > 0 {
                let _ = write!(s, " (+{normal} normal)");
            }
            s
        };
        if self.locked_kib > 0 {
            let _ = write!(out, "; locked {} MiB", self.locked_kib.div_ceil(1024));
        } else {
            out += "; not locked";
        }
        let _ = write!(out, "; CPUs {}", self.cpus);
        out
    }
}

/// Parses `VmLck` (kiB) and `Cpus_allowed_list` out of `/proc/PID/status`.
pub fn parse_status(text: &str) -> (u64, String) {
    let mut locked = 0;
    let mut cpus = String::new();
    for line in text.lines() {
        if let Some(v) = line.strip_prefix("VmLck:") {
            locked = v.trim().trim_end_matches("kB").trim().parse().unwrap_or(0);
        } else if let Some(v) = line.strip_prefix("Cpus_allowed_list:") {
            cpus = v.trim().to_owned();
        }
    }
    (locked, cpus)
}

/// Reads process `pid`'s threads' scheduling, locked memory and CPUs from `/proc`.
pub fn observe(pid: u32) -> std::io::Result<Observed> {
    let base = format!("/proc/{pid}");
    let (locked_kib, cpus) = parse_status(&std::fs::read_to_string(format!("{base}/status"))?);
    let mut threads = Vec::new();
    for e in std::fs::read_dir(format!("{base}/task"))? {
        let Ok(e) = e else { continue };
        // A thread may end between the listing and the read.
        if let Ok(line) = std::fs::read_to_string(e.path().join("stat"))
            && let Some(t) = parse_stat(&line)
        {
            threads.push(t);
        }
    }
    Ok(Observed {
        threads,
        locked_kib,
        cpus,
    })
}

#[cfg(test)]
mod tests;
