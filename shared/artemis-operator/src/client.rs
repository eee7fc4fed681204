//! `artemis status|kill|restart|rearm|command|down`: one request to the daemon, printed for humans
//! or as JSON.

use crate::protocol::{CommandReport, Request, Response, Setpoint, SetpointInForce, Status};
use crate::setpoint::get;
use crate::socket_path;
use artemis_msgs::SetpointField;
use std::io::{BufRead, BufReader, Write};
use std::os::unix::net::UnixStream;
use std::path::Path;
use std::time::Duration;

/// Sends `req` to the daemon in `run_dir` and waits for its answer.
pub fn request(run_dir: &Path, req: &Request, timeout: Duration) -> Result<Response, String> {
    let path = socket_path(run_dir);
    let mut s = UnixStream::connect(&path).map_err(|e| {
        format!(
            "no supervisor is running in {} ({e}); start one with `artemis up`",
            run_dir.display()
        )
    })?;
    let _ = s.set_read_timeout(Some(timeout));
    let mut line = serde_json::to_string(req).map_err(|e| e.to_string())?;
    line.push('\n');
    s.write_all(line.as_bytes())
        .map_err(|e| format!("cannot talk to the supervisor: {e}"))?;
    let mut answer = String::new();
    BufReader::new(s)
        .read_line(&mut answer)
        .map_err(|e| format!("no answer from the supervisor: {e}"))?;
    if answer.is_empty() {
        return Err("the supervisor closed the connection without answering".into());
    }
    serde_json::from_str(&answer).map_err(|e| format!("bad answer from the supervisor: {e}"))
}

/// Human-readable status table.
pub fn format_status(s: &Status) -> String {
    let mut out = format!(
        "profile {}{}{}  supervisor pid {}  up {:.1} s\n",
        s.profile,
        if s.lockstep { " (lockstep)" } else { "" },
        s.scene
            .as_deref()
            .map(|n| format!("  scene {n}"))
            .unwrap_or_default(),
        s.supervisor_pid,
        s.uptime_s
    );
    out += &format!(
        "{:<12} {:>8} {:<9} {:>8} {:>8}  {}\n",
        "PROCESS", "PID", "STATE", "RESTARTS", "FOR [s]", "LAST EXIT"
    );
    for p in &s.processes {
        out += &format!(
            "{:<12} {:>8} {:<9} {:>8} {:>8.1}  {}\n",
            p.name,
            p.pid.map(|x| x.to_string()).unwrap_or_else(|| "-".into()),
            p.state,
            format!("{}+{}", p.restarts, p.operator_restarts),
            p.state_age_s,
            p.last_exit.as_deref().unwrap_or("-")
        );
    }
    for p in &s.processes {
        if let Some(rt) = &p.realtime {
            out += &format!("real-time {}: {rt}\n", p.name);
        }
    }
    if let Some(m) = &s.sim {
        out += &format!("sim: {}\n", format_sim(m));
    }
    if let Some(r) = &s.robot {
        out += &format!(
            "controller: {}{}  joint-state tick {}\n",
            r.controller_state,
            if r.controller_alive { "" } else { " (silent)" },
            r.joint_state_tick
                .map(|t| t.to_string())
                .unwrap_or_else(|| "-".into())
        );
        if let Some(sp) = &r.setpoint {
            out += &format!("  set-point in force: {}\n", format_in_force(sp));
        }
        if let Some(w) = &r.wbc {
            out += &format!(
                "  wbc: {} solves, {} fallbacks{}, {} deadline misses, last solve {:.3} ms ({} iterations), max {:.3} ms\n",
                w.solves,
                w.fallbacks,
                if w.fallback_active {
                    " (fallback active)"
                } else {
                    ""
                },
                w.deadline_misses,
                w.solve_time_ns as f64 * 1e-6,
                w.iterations,
                w.solve_time_max_ns as f64 * 1e-6
            );
        }
    }
    if let Some(o) = &s.operator {
        out += &format!(
            "operator set-point (published at {} Hz, {} samples, seq {}): {}{}\n",
            o.rate_hz,
            o.published,
            o.seq,
            format_setpoint(&o.setpoint),
            o.error
                .as_deref()
                .map(|e| format!(" — not publishing: {e}"))
                .unwrap_or_default()
        );
    }
    match &s.safety {
        None => out += "safety: no bus link in this profile\n",
        Some(sf) => {
            out += &format!(
                "safety: {}{}  tick {}  heartbeat {}\n",
                sf.state,
                if sf.alive { "" } else { " (silent)" },
                sf.tick,
                sf.heartbeat
            );
            if let Some(t) = &sf.last_trip {
                out += &format!(
                    "last trip: {} ({}) at tick {}{}{}: value {} threshold {}{}\n",
                    t.check,
                    t.reason,
                    t.tick,
                    t.joint
                        .as_deref()
                        .map(|j| format!(" joint {j}"))
                        .unwrap_or_default(),
                    t.latency_ticks
                        .map(|l| format!(", {l} ticks after the last valid command"))
                        .unwrap_or_default(),
                    t.value,
                    t.threshold,
                    if t.latched {
                        " [latched]"
                    } else {
                        " [re-armed]"
                    }
                );
            }
        }
    }
    out
}

/// `mode balance, com_height 0.85, pitch 0.1`, or `nothing set`.
pub fn format_setpoint(sp: &Setpoint) -> String {
    let mut parts: Vec<String> = Vec::new();
    if let Some(m) = &sp.mode {
        parts.push(format!("mode {m}"));
    }
    for f in SetpointField::ALL {
        if let Some(v) = get(sp, f) {
            parts.push(format!("{} {v}", f.name()));
        }
    }
    if parts.is_empty() {
        "nothing set".into()
    } else {
        parts.join(", ")
    }
}

/// The controller's set-point in force, clamped fields and a refused mode.
pub fn format_in_force(sp: &SetpointInForce) -> String {
    let mut out = format!(
        "vx {} m/s, vy {} m/s, yaw_rate {} rad/s, roll {} rad, pitch {} rad, yaw {} rad, com_height {} m, lift_off_percentage {}",
        sp.velocity[0],
        sp.velocity[1],
        sp.velocity[2],
        sp.rpy[0],
        sp.rpy[1],
        sp.rpy[2],
        sp.com_height,
        sp.lift_off_percentage
    );
    if !sp.clamped.is_empty() {
        out += &format!("; clamped: {}", sp.clamped.join(", "));
    }
    if let Some(m) = &sp.refused_request {
        out += &format!("; refused mode {m}");
    }
    out
}

/// What `artemis command` prints after the daemon's one-line message.
pub fn format_command_report(r: &CommandReport) -> String {
    let mut out = String::new();
    if let (Some(state), Some(sp)) = (&r.state, &r.in_force) {
        out += &format!("controller state: {state}\n");
        out += &format!("set-point in force: {}\n", format_in_force(sp));
    }
    for c in &r.clamped {
        out += &format!(
            "clamped {}: requested {}, applied {}\n",
            c.field, c.requested, c.applied
        );
    }
    if let Some(m) = &r.refused_mode {
        out += &format!("controller refused mode {m}\n");
    }
    if !r.pending.is_empty() {
        out += &format!("not in force: {}\n", r.pending.join(", "));
    }
    out
}

/// The sim's gantry, hold and resets in one line (`artemis status`, `artemis gantry`).
pub fn format_sim(s: &crate::protocol::SimInfo) -> String {
    let [x, y, z] = s.gantry_anchor;
    let gantry = if s.gantry {
        format!(
            "gantry engaged: anchor ({x:.2}, {y:.2}, {z:.2}) m, rope tension {:.0} N",
            s.gantry_tension
        )
    } else {
        format!("gantry released (anchor at {z:.2} m)")
    };
    format!(
        "{gantry}; pelvis at {:.2} m{}; {} reset(s)",
        s.base_height,
        if s.held { ", held" } else { "" },
        s.resets
    )
}
