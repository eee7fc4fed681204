//! The teleop loop: input events → [`Teleop`] → one set-point update at a time to the
//! supervisor (which alone publishes on the bus), with what it answers printed.
//!
//! Events that arrive while an update is on its way are taken together into the next one. On
//! quit, end of input, a stop signal or a lost input device the velocities go to zero first, so
//! the robot does not walk on with nobody at the controls.

use std::io::Write;
use std::path::PathBuf;
use std::time::Duration;

use artemis_operator::client::{format_in_force, format_setpoint, request};
use artemis_operator::protocol::{CommandOutcome, Request, Response, Setpoint};

use crate::mapping::{Action, PadAxis, PadButton, axis_action, button_action, key_action};
use crate::state::Teleop;

/// One input event.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// A key byte.
    Key(u8),
    /// A gamepad button press.
    Button(PadButton),
    /// A gamepad stick position.
    Axis(PadAxis, f64),
    /// The input ended (stdin closed).
    End,
    /// SIGINT, SIGTERM or SIGHUP.
    Stop,
    /// The input failed (device lost, read error).
    Error(String),
}

/// A source of input events.
pub trait Input {
    /// Events that arrived, waiting up to `timeout` for the first one.
    fn poll(&mut self, timeout: Duration) -> Vec<Event>;
}

/// Where set-point updates go.
pub trait Supervisor {
    /// Sends one update and returns the answer (or why there is none).
    fn send(&mut self, update: &Setpoint) -> Result<Response, String>;
}

/// The `artemis up` daemon's control socket, as `artemis command` uses it.
#[derive(Debug, Clone)]
pub struct SocketSupervisor {
    /// Its run directory.
    pub run_dir: PathBuf,
    /// How long to wait for an answer (the daemon itself waits up to 1.5 s for the controller).
    pub timeout: Duration,
}

impl Supervisor for SocketSupervisor {
    fn send(&mut self, update: &Setpoint) -> Result<Response, String> {
        request(
            &self.run_dir,
            &Request::Command {
                setpoint: update.clone(),
            },
            self.timeout,
        )
    }
}

/// How a session ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum End {
    /// The operator quit, or the input ended.
    Quit,
    /// A stop signal.
    Signal,
    /// The input failed.
    InputLost(String),
}

/// Runs until quit. Output goes to `out` (lines end in `\n`; the terminal keeps output
/// processing in raw mode).
pub fn run(
    teleop: &mut Teleop,
    input: &mut dyn Input,
    sup: &mut dyn Supervisor,
    out: &mut dyn Write,
) -> End {
    loop {
        let mut end = None;
        for ev in input.poll(Duration::from_millis(100)) {
            let action = match ev {
                Event::Key(k) => key_action(k),
                Event::Button(b) => button_action(b),
                Event::Axis(a, v) => axis_action(a, v),
                Event::End => Some(Action::Quit),
                Event::Stop => {
                    end = Some(End::Signal);
                    break;
                }
                Event::Error(e) => {
                    end = Some(End::InputLost(e));
                    break;
                }
            };
            match action {
                Some(Action::Quit) => {
                    end = Some(End::Quit);
                    break;
                }
                Some(a) => {
                    for note in teleop.apply(a) {
                        let _ = writeln!(out, "clamped: {note}");
                    }
                }
                None => {}
            }
        }
        if let Some(end) = end {
            if let End::InputLost(e) = &end {
                let _ = writeln!(out, "input lost: {e}");
            }
            let _ = writeln!(out, "stopping: velocities to zero");
            teleop.apply(Action::ZeroVelocity);
            flush(teleop, sup, out);
            return end;
        }
        flush(teleop, sup, out);
    }
}

/// Sends what changed, if anything, and prints the answer.
fn flush(teleop: &mut Teleop, sup: &mut dyn Supervisor, out: &mut dyn Write) {
    let Some(update) = teleop.take_update() else {
        return;
    };
    let _ = writeln!(out, "-> {}", format_setpoint(&update));
    match sup.send(&update) {
        Err(e) => {
            let _ = writeln!(out, "not sent: {e}");
            // Nothing reached the supervisor: send these fields again with the next update.
            teleop.requeue(&update);
        }
        Ok(resp) => {
            let _ = writeln!(out, "   {}", resp.message);
            let Some(report) = &resp.command else { return };
            for note in teleop.adopt(report) {
                let _ = writeln!(out, "   {note}");
            }
            if report.outcome == CommandOutcome::Unconfirmed && !report.pending.is_empty() {
                let _ = writeln!(out, "   not in force yet: {}", report.pending.join(", "));
            }
            if let Some(sp) = &report.in_force {
                let _ = writeln!(
                    out,
                    "   in force ({}): {}",
                    report.state.as_deref().unwrap_or("?"),
                    format_in_force(sp)
                );
            }
        }
    }
    let _ = writeln!(out, "   holding: {}", teleop.summary());
    let _ = out.flush();
}

#[cfg(test)]
mod tests {
    use super::*;
    use artemis_control::operator::SetpointLimits;
    use artemis_msgs::SetpointField;
    use artemis_operator::protocol::{ClampedField, CommandReport};
    use std::collections::VecDeque;

    fn limits() -> SetpointLimits {
        SetpointLimits {
            vx: 2.1,
            vy: 0.5,
            yaw_rate: 1.0,
            com_height: [0.70, 0.86],
            roll: 0.15,
            pitch: 0.3,
            yaw: 0.4,
            lift_off_percentage: [0.6, 1.0],
        }
    }

    /// A script: one batch of events per poll.
    struct Script(VecDeque<Vec<Event>>);

    impl Input for Script {
        fn poll(&mut self, _: Duration) -> Vec<Event> {
            self.0.pop_front().unwrap_or_else(|| vec![Event::End])
        }
    }

    /// A supervisor whose controller clamps vx to 0.4 and refuses WALK; the first send fails.
    #[derive(Default)]
    struct Fake {
        sent: Vec<Setpoint>,
        fail_first: bool,
    }

    impl Supervisor for Fake {
        fn send(&mut self, u: &Setpoint) -> Result<Response, String> {
            if self.fail_first {
                self.fail_first = false;
                return Err("no supervisor".into());
            }
            self.sent.push(u.clone());
            let clamped =
                u.vx.filter(|v| *v > 0.4)
                    .map(|v| ClampedField {
                        field: "vx".into(),
                        requested: v,
                        applied: 0.4,
                    })
                    .into_iter()
                    .collect();
            let refused = (u.mode.as_deref() == Some("walk")).then(|| "Walk".to_string());
            Ok(Response {
                ok: refused.is_none(),
                message: match &refused {
                    Some(m) => format!("controller refused mode {m} (state Balance)"),
                    None => "controller took the command up (state Balance)".into(),
                },
                status: None,
                command: Some(CommandReport {
                    outcome: if refused.is_some() {
                        CommandOutcome::Refused
                    } else {
                        CommandOutcome::Accepted
                    },
                    requested: u.clone(),
                    state: Some("Balance".into()),
                    in_force: None,
                    clamped,
                    refused_mode: refused,
                    pending: vec![],
                }),
            })
        }
    }

    fn keys(s: &str) -> Vec<Event> {
        s.bytes().map(Event::Key).collect()
    }

    #[test]
    fn a_scripted_session_sends_batched_updates_adopts_clamps_and_stops_the_robot() {
        let mut t = Teleop::new(limits(), Teleop::start_values(None, &limits()));
        let mut input = Script(VecDeque::from([
            keys("www"),
            keys("ww3"),
            keys("s"),
            keys("ax this is after the quit"),
        ]));
        let mut sup = Fake {
            fail_first: true,
            ..Fake::default()
        };
        let mut out = Vec::new();
        assert_eq!(run(&mut t, &mut input, &mut sup, &mut out), End::Quit);
        let out = String::from_utf8(out).unwrap();
        // The first update did not get through and went again with the second.
        assert!(out.contains("not sent: no supervisor"), "{out}");
        let vx: Vec<_> = sup.sent.iter().map(|u| u.vx).collect();
        assert_eq!(sup.sent[0].mode.as_deref(), Some("walk"), "{out}");
        assert_eq!(vx[0], Some(0.5));
        assert!(
            out.contains("controller clamped vx: requested 0.5, applied 0.4"),
            "{out}"
        );
        assert!(out.contains("controller refused mode Walk"), "{out}");
        // 's' continues from the applied 0.4.
        assert_eq!(vx[1], Some(0.3));
        // 'a' in the last batch counts, what follows 'x' does not, then the velocities go to
        // zero: vy is back where the supervisor has it, so only vx is sent.
        let last = sup.sent.last().unwrap();
        assert_eq!((last.vx, last.vy, last.yaw_rate), (Some(0.0), None, None));
        assert_eq!(t.value(SetpointField::Vy), 0.0);
        assert_eq!(sup.sent.len(), 3, "{:?}", sup.sent);
        assert!(out.contains("stopping: velocities to zero"), "{out}");
    }

    #[test]
    fn a_lost_input_zeroes_the_velocities() {
        let mut t = Teleop::new(limits(), Teleop::start_values(None, &limits()));
        let mut input = Script(VecDeque::from([
            vec![Event::Axis(PadAxis::LeftStickY, 1.0)],
            vec![Event::Error("gamepad gone".into())],
        ]));
        let mut sup = Fake::default();
        let mut out = Vec::new();
        let end = run(&mut t, &mut input, &mut sup, &mut out);
        assert_eq!(end, End::InputLost("gamepad gone".into()));
        assert_eq!(sup.sent[0].vx, Some(2.1), "full stick = the limit");
        assert_eq!(sup.sent.last().unwrap().vx, Some(0.0));
    }
}
