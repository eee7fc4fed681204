//! The set-point the teleop holds: actions change it, each value clamped to the controller's
//! own limits (`[operator]` in `config/controller.toml`) and the clamp reported; what changed
//! since the last send becomes one `artemis command`-style update for the supervisor.

use artemis_control::operator::SetpointLimits;
use artemis_msgs::{ModeRequest, SetpointField};
use artemis_operator::protocol::{CommandReport, Setpoint, Status};
use artemis_operator::setpoint::{get, mode_cli_name, put};

use crate::mapping::Action;

/// Index of a field in [`SetpointField::ALL`].
fn idx(f: SetpointField) -> usize {
    (f as u32).trailing_zeros() as usize
}

/// Values are kept on a 1 µ grid, so that ten steps of 0.1 make exactly 1.0.
fn tidy(v: f64) -> f64 {
    (v * 1e6).round() / 1e6 + 0.0
}

/// The teleop's set-point.
#[derive(Debug, Clone)]
pub struct Teleop {
    limits: SetpointLimits,
    value: [f64; 8],
    /// What the supervisor has of each field as far as the teleop knows (the start values, then
    /// what was sent; None after a failed send): a field goes out when its value differs.
    sent: [Option<f64>; 8],
    mode: Option<ModeRequest>,
}

impl Teleop {
    /// Starts from `start` (each value clamped into the limits).
    pub fn new(limits: SetpointLimits, start: [f64; 8]) -> Teleop {
        let mut t = Teleop {
            limits,
            value: [0.0; 8],
            sent: [None; 8],
            mode: None,
        };
        for f in SetpointField::ALL {
            let (lo, hi) = limits.range(f);
            let v = start[idx(f)];
            t.value[idx(f)] = if v.is_finite() {
                v.clamp(lo, hi)
            } else {
                lo.max(0.0).min(hi)
            };
            t.sent[idx(f)] = Some(t.value[idx(f)]);
        }
        t
    }

    /// The starting values from what a running supervisor reports: the operator set-point
    /// where a field has been set, else the controller's value in force; the CoM height from
    /// the estimated CoM, to the centimetre, when nobody has set one (the controller then holds
    /// the height it found), else the middle of its range.
    pub fn start_values(status: Option<&Status>, limits: &SetpointLimits) -> [f64; 8] {
        let (lo, hi) = limits.range(SetpointField::ComHeight);
        let mut v = [0.0; 8];
        v[idx(SetpointField::ComHeight)] = 0.5 * (lo + hi);
        v[idx(SetpointField::LiftOff)] = limits.range(SetpointField::LiftOff).1;
        let Some(s) = status else { return v };
        if let Some(sp) = s.robot.as_ref().and_then(|r| r.setpoint.as_ref()) {
            let in_force = [
                sp.velocity[0],
                sp.velocity[1],
                sp.velocity[2],
                sp.com_height,
                sp.rpy[0],
                sp.rpy[1],
                sp.rpy[2],
                sp.lift_off_percentage,
            ];
            for (i, x) in in_force.into_iter().enumerate() {
                if x.is_finite() {
                    v[i] = x;
                }
            }
            // The controller reports 0 for a height nobody set: it holds the one it found.
            let h = idx(SetpointField::ComHeight);
            if !(sp.com_height.is_finite() && sp.com_height > 0.0) {
                let z = sp.com_position[2];
                v[h] = if z.is_finite() && z > 0.0 {
                    (z * 100.0).round() / 100.0
                } else {
                    0.5 * (lo + hi)
                };
            }
        }
        if let Some(op) = &s.operator {
            for f in SetpointField::ALL {
                if let Some(x) = get(&op.setpoint, f) {
                    v[idx(f)] = x;
                }
            }
        }
        v.map(tidy)
    }

    /// The value of field `f`.
    pub fn value(&self, f: SetpointField) -> f64 {
        self.value[idx(f)]
    }

    /// The mode requested since the last update, if any.
    pub fn pending_mode(&self) -> Option<ModeRequest> {
        self.mode
    }

    fn set(&mut self, f: SetpointField, want: f64) -> Option<String> {
        let (lo, hi) = self.limits.range(f);
        let want = tidy(want);
        let v = want.clamp(lo, hi);
        let note = (v != want).then(|| {
            format!(
                "{} {want} is out of range [{lo}, {hi}]: clamped to {v}",
                f.name()
            )
        });
        self.value[idx(f)] = v;
        note
    }

    /// Applies one action; returns a note when a value was clamped to its limit. `Quit` is
    /// the caller's business and changes nothing here.
    pub fn apply(&mut self, a: Action) -> Vec<String> {
        let targets: Vec<(SetpointField, f64)> = match a {
            Action::Nudge(f, d) => vec![(f, self.value(f) + d)],
            Action::Stick(f, fraction) => {
                let (lo, hi) = self.limits.range(f);
                let limit = if fraction >= 0.0 { hi } else { -lo };
                vec![(f, fraction * limit)]
            }
            Action::ZeroVelocity => [SetpointField::Vx, SetpointField::Vy, SetpointField::YawRate]
                .map(|f| (f, 0.0))
                .to_vec(),
            Action::CentreBody => [
                SetpointField::Roll,
                SetpointField::Pitch,
                SetpointField::Yaw,
            ]
            .map(|f| (f, 0.0))
            .to_vec(),
            Action::Mode(m) => {
                self.mode = Some(m);
                vec![]
            }
            Action::Quit => vec![],
        };
        targets
            .into_iter()
            .filter_map(|(f, v)| self.set(f, v))
            .collect()
    }

    /// What changed since the last call, as one update for the supervisor (None: nothing).
    pub fn take_update(&mut self) -> Option<Setpoint> {
        let changed: Vec<SetpointField> = SetpointField::ALL
            .into_iter()
            .filter(|&f| self.sent[idx(f)] != Some(self.value(f)))
            .collect();
        if changed.is_empty() && self.mode.is_none() {
            return None;
        }
        let mut sp = Setpoint {
            mode: self.mode.take().map(mode_cli_name),
            ..Setpoint::default()
        };
        for f in changed {
            put(&mut sp, f, Some(self.value(f)));
            self.sent[idx(f)] = Some(self.value(f));
        }
        Some(sp)
    }

    /// Marks the fields of an update that did not reach the supervisor for the next one.
    pub fn requeue(&mut self, update: &Setpoint) {
        for f in SetpointField::ALL {
            if get(update, f).is_some() {
                self.sent[idx(f)] = None;
            }
        }
        if self.mode.is_none() {
            self.mode = update
                .mode
                .as_deref()
                .and_then(|m| artemis_operator::setpoint::parse_mode(m).ok());
        }
    }

    /// Takes up the controller's answer: a field it clamped (its limits are stricter than the
    /// file the teleop read) continues from the value it applies. Returns what to report (a
    /// refused mode is in the supervisor's message already).
    pub fn adopt(&mut self, report: &CommandReport) -> Vec<String> {
        let mut notes = Vec::new();
        for c in &report.clamped {
            notes.push(format!(
                "controller clamped {}: requested {}, applied {}",
                c.field, c.requested, c.applied
            ));
            if let Some(f) = SetpointField::ALL.into_iter().find(|f| f.name() == c.field)
                && c.applied.is_finite()
            {
                self.value[idx(f)] = tidy(c.applied);
            }
        }
        notes
    }

    /// One line: every value held.
    pub fn summary(&self) -> String {
        let v = |f| self.value(f);
        format!(
            "vx {:+.2} m/s  vy {:+.2} m/s  yaw_rate {:+.2} rad/s  com_height {:.3} m  \
             roll {:+.2} pitch {:+.2} yaw {:+.2} rad  lift_off {:.2}",
            v(SetpointField::Vx),
            v(SetpointField::Vy),
            v(SetpointField::YawRate),
            v(SetpointField::ComHeight),
            v(SetpointField::Roll),
            v(SetpointField::Pitch),
            v(SetpointField::Yaw),
            v(SetpointField::LiftOff)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mapping::key_action;
    use artemis_operator::protocol::{ClampedField, CommandOutcome};

    /// The shipped `[operator]` limits of config/controller.toml.
    pub fn limits() -> SetpointLimits {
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

    fn keys(t: &mut Teleop, s: &str) -> Vec<String> {
        s.bytes()
            .filter_map(key_action)
            .flat_map(|a| t.apply(a))
            .collect()
    }

    fn start() -> Teleop {
        Teleop::new(limits(), Teleop::start_values(None, &limits()))
    }

    #[test]
    fn keys_change_only_their_fields_and_one_update_carries_them() {
        let mut t = start();
        assert_eq!(t.take_update(), None, "nothing pressed, nothing sent");
        assert!(keys(&mut t, "wwwaq").is_empty());
        let sp = t.take_update().unwrap();
        assert_eq!(
            (sp.vx, sp.vy, sp.yaw_rate),
            (Some(0.3), Some(0.05), Some(0.1))
        );
        assert_eq!((sp.com_height, sp.pitch, sp.mode), (None, None, None));
        assert_eq!(t.take_update(), None);
        keys(&mut t, "r3");
        let sp = t.take_update().unwrap();
        assert_eq!(sp.com_height, Some(0.79));
        assert_eq!(sp.mode.as_deref(), Some("walk"));
        assert_eq!(sp.vx, None);
        // Space zeroes the velocities; c centres the body.
        keys(&mut t, "ik ");
        let sp = t.take_update().unwrap();
        assert_eq!(
            (sp.vx, sp.vy, sp.yaw_rate, sp.pitch),
            (Some(0.0), Some(0.0), Some(0.0), None)
        );
        keys(&mut t, "iiu");
        keys(&mut t, "c");
        assert_eq!(t.value(SetpointField::Pitch), 0.0);
        assert_eq!(t.value(SetpointField::Yaw), 0.0);
        // A key and its opposite cancel: nothing to send.
        keys(&mut t, "ws");
        let sp = t.take_update();
        assert!(sp.as_ref().is_none_or(|s| s.vx.is_none()), "{sp:?}");
    }

    #[test]
    fn out_of_range_values_are_clamped_to_the_limits_and_reported() {
        let mut t = start();
        let notes = keys(&mut t, &"w".repeat(25));
        assert_eq!(t.value(SetpointField::Vx), 2.1);
        assert_eq!(notes.len(), 4, "22 .. 25 presses were clamped: {notes:?}");
        assert!(
            notes[0].contains("vx 2.2 is out of range [-2.1, 2.1]: clamped to 2.1"),
            "{notes:?}"
        );
        // Coming back starts from the limit, not from 2.5.
        keys(&mut t, "sssss");
        assert!((t.value(SetpointField::Vx) - 1.6).abs() < 1e-12);
        // The lift-off percentage starts at its top (1.0): ']' is clamped, '[' goes down.
        let notes = keys(&mut t, "]");
        assert_eq!(notes.len(), 1, "{notes:?}");
        keys(&mut t, "[[");
        assert_eq!(t.value(SetpointField::LiftOff), 0.9);
        keys(&mut t, &"f".repeat(20));
        assert_eq!(t.value(SetpointField::ComHeight), 0.7);
        keys(&mut t, &"l".repeat(10));
        assert_eq!(t.value(SetpointField::Roll), 0.15);
        let sp = t.take_update().unwrap();
        assert_eq!(sp.vx, Some(1.6));
        assert_eq!(sp.roll, Some(0.15));
        // A stick at full deflection asks for the limit, never beyond it.
        t.apply(Action::Stick(SetpointField::Vy, -1.0));
        assert_eq!(t.value(SetpointField::Vy), -0.5);
        t.apply(Action::Stick(SetpointField::ComHeight, 1.0));
        assert_eq!(t.value(SetpointField::ComHeight), 0.86);
    }

    #[test]
    fn start_values_come_from_the_supervisor_and_are_clamped() {
        let l = limits();
        let v = Teleop::start_values(None, &l);
        assert_eq!(v[idx(SetpointField::ComHeight)], 0.78);
        assert_eq!(v[idx(SetpointField::LiftOff)], 1.0);
        let t = Teleop::new(l, [9.0, 0.0, -9.0, f64::NAN, 0.0, 0.0, 0.0, 1.0]);
        assert_eq!(t.value(SetpointField::Vx), 2.1);
        assert_eq!(t.value(SetpointField::YawRate), -1.0);
        assert_eq!(t.value(SetpointField::ComHeight), 0.7);
        let status: Status = serde_json::from_str(
            r#"{"profile":"sim","lockstep":true,"supervisor_pid":1,"uptime_s":1.0,"processes":[],
                "safety":null,
                "robot":{"controller_state":"Balance","controller_alive":true,"joint_state_tick":5,
                  "setpoint":{"velocity":[0.2,0.0,0.0],"rpy":[0.0,0.1,0.0],"com_height":0.0,
                    "lift_off_percentage":1.0,"clamped":[],"refused_request":null,
                    "com_position":[0.0,0.0,0.812],"com_target":[0.0,0.0,0.0]},"wbc":null},
                "operator":{"mode_request":"Balance","setpoint":{"mode":"balance","vx":0.2,"yaw":0.05},
                  "rate_hz":10.0,"published":3,"seq":3,"error":null}}"#,
        )
        .unwrap();
        let v = Teleop::start_values(Some(&status), &l);
        assert_eq!(v[idx(SetpointField::Vx)], 0.2);
        assert_eq!(v[idx(SetpointField::Pitch)], 0.1, "in force");
        assert_eq!(v[idx(SetpointField::Yaw)], 0.05, "operator's");
        assert_eq!(
            v[idx(SetpointField::ComHeight)],
            0.81,
            "the CoM the controller holds"
        );
    }

    #[test]
    fn the_controllers_clamp_is_adopted_and_reported() {
        let mut t = start();
        keys(&mut t, "wwwww");
        let sp = t.take_update().unwrap();
        let report = CommandReport {
            outcome: CommandOutcome::Refused,
            requested: sp,
            state: Some("Balance".into()),
            in_force: None,
            clamped: vec![ClampedField {
                field: "vx".into(),
                requested: 0.5,
                applied: 0.4,
            }],
            refused_mode: Some("Walk".into()),
            pending: vec![],
        };
        let notes = t.adopt(&report);
        assert_eq!(notes, ["controller clamped vx: requested 0.5, applied 0.4"]);
        keys(&mut t, "s");
        assert!((t.value(SetpointField::Vx) - 0.3).abs() < 1e-12);
    }
}
