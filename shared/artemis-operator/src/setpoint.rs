//! The operator set-point: mode names, the set-point the daemon holds and publishes at 10 Hz,
//! and the check of a controller status against a command.
//!
//! The daemon publishes the union of every field ever set (`fields` = all of them) and the
//! operator's latest requested mode as a level in every sample; the controller edge-detects mode
//! changes and clamps values to its limits (it reports both in `ControllerStatus`). A re-arm is
//! one sample with `rearm = 1`.

use crate::protocol::{
    ClampedField, CommandOutcome, CommandReport, OperatorInfo, Setpoint, SetpointInForce, WbcInfo,
};
use artemis_msgs::{ControllerStatus, FsmState, ModeRequest, OperatorCommand, SetpointField};

/// Modes `artemis command --mode` accepts.
pub const MODES: [ModeRequest; 5] = [
    ModeRequest::Passive,
    ModeRequest::Stand,
    ModeRequest::Balance,
    ModeRequest::Walk,
    ModeRequest::Run,
];

/// The lower-case CLI name of a mode.
pub fn mode_cli_name(m: ModeRequest) -> String {
    m.name().to_ascii_lowercase()
}

/// Parses a mode name (`passive|stand|balance|walk|run`, any case).
pub fn parse_mode(s: &str) -> Result<ModeRequest, String> {
    MODES
        .into_iter()
        .find(|m| m.name().eq_ignore_ascii_case(s))
        .ok_or_else(|| {
            format!(
                "--mode: unknown mode {s:?} (one of {})",
                MODES.map(mode_cli_name).join(", ")
            )
        })
}

/// Field `f` of a [`Setpoint`].
pub fn get(s: &Setpoint, f: SetpointField) -> Option<f64> {
    match f {
        SetpointField::Vx => s.vx,
        SetpointField::Vy => s.vy,
        SetpointField::YawRate => s.yaw_rate,
        SetpointField::ComHeight => s.com_height,
        SetpointField::Roll => s.roll,
        SetpointField::Pitch => s.pitch,
        SetpointField::Yaw => s.yaw,
        SetpointField::LiftOff => s.lift_off_percentage,
    }
}

/// Sets field `f` of a [`Setpoint`].
pub fn put(s: &mut Setpoint, f: SetpointField, v: Option<f64>) {
    let slot = match f {
        SetpointField::Vx => &mut s.vx,
        SetpointField::Vy => &mut s.vy,
        SetpointField::YawRate => &mut s.yaw_rate,
        SetpointField::ComHeight => &mut s.com_height,
        SetpointField::Roll => &mut s.roll,
        SetpointField::Pitch => &mut s.pitch,
        SetpointField::Yaw => &mut s.yaw,
        SetpointField::LiftOff => &mut s.lift_off_percentage,
    };
    *slot = v;
}

/// Checks a set-point received over the control socket (which anyone can write to).
pub fn validate(sp: &Setpoint) -> Result<Option<ModeRequest>, String> {
    for f in SetpointField::ALL {
        if let Some(v) = get(sp, f)
            && !v.is_finite()
        {
            return Err(format!("{}: {v} is not a finite number", f.name()));
        }
    }
    sp.mode.as_deref().map(parse_mode).transpose()
}

/// The set-point the daemon holds and publishes.
#[derive(Debug, Clone, Default)]
pub struct OperatorSetpoint {
    /// Every field set so far (its `fields` mask) and the mode level; header and `rearm` unused.
    msg: OperatorCommand,
    /// Samples published.
    pub published: u64,
    /// Sequence number of the latest sample.
    pub seq: u64,
    /// The latest publish error.
    pub error: Option<String>,
}

/// Publishing period of the operator set-point.
pub const PERIOD: std::time::Duration = std::time::Duration::from_millis(100);

impl OperatorSetpoint {
    /// Adds the fields given in `sp` (and its mode, as the new level). Call [`validate`] first.
    pub fn apply(&mut self, sp: &Setpoint, mode: Option<ModeRequest>) {
        for f in SetpointField::ALL {
            if let Some(v) = get(sp, f) {
                self.msg.set(f, v);
            }
        }
        if let Some(m) = mode {
            self.msg.set_mode_request(m);
        }
    }

    /// Sets the mode level (a re-arm's mode request).
    pub fn set_mode(&mut self, mode: ModeRequest) {
        self.msg.set_mode_request(mode);
    }

    /// The sample to publish (the publisher stamps the header).
    pub fn message(&self, rearm: bool) -> OperatorCommand {
        let mut m = self.msg;
        m.rearm = rearm as u8;
        m
    }

    /// The mode level.
    pub fn mode(&self) -> ModeRequest {
        self.msg.mode_request().unwrap_or(ModeRequest::None)
    }

    /// Every field set so far.
    pub fn setpoint(&self) -> Setpoint {
        let mut sp = Setpoint {
            mode: (self.mode() != ModeRequest::None).then(|| mode_cli_name(self.mode())),
            ..Setpoint::default()
        };
        for f in SetpointField::ALL {
            if self.msg.sets(f) {
                put(&mut sp, f, Some(self.msg.value(f)));
            }
        }
        sp
    }

    /// The status view.
    pub fn info(&self) -> OperatorInfo {
        OperatorInfo {
            mode_request: self.mode().name().to_string(),
            setpoint: self.setpoint(),
            rate_hz: 1.0 / PERIOD.as_secs_f64(),
            published: self.published,
            seq: self.seq,
            error: self.error.clone(),
        }
    }
}

/// The controller's value of field `f` in force.
pub fn in_force_value(s: &ControllerStatus, f: SetpointField) -> f64 {
    match f {
        SetpointField::Vx => s.setpoint_velocity[0],
        SetpointField::Vy => s.setpoint_velocity[1],
        SetpointField::YawRate => s.setpoint_velocity[2],
        SetpointField::ComHeight => s.setpoint_com_height,
        SetpointField::Roll => s.setpoint_rpy[0],
        SetpointField::Pitch => s.setpoint_rpy[1],
        SetpointField::Yaw => s.setpoint_rpy[2],
        SetpointField::LiftOff => s.setpoint_lift_off,
    }
}

/// The FSM state a mode request asks for.
pub fn state_for(m: ModeRequest) -> Option<FsmState> {
    match m {
        ModeRequest::None => None,
        ModeRequest::Passive => Some(FsmState::Passive),
        ModeRequest::Stand => Some(FsmState::Stand),
        ModeRequest::Balance => Some(FsmState::Balance),
        ModeRequest::Walk => Some(FsmState::Walk),
        ModeRequest::Run => Some(FsmState::Run),
    }
}

/// The set-point in force, from a controller status.
pub fn in_force(s: &ControllerStatus) -> SetpointInForce {
    SetpointInForce {
        velocity: s.setpoint_velocity,
        rpy: s.setpoint_rpy,
        com_height: s.setpoint_com_height,
        lift_off_percentage: s.setpoint_lift_off,
        clamped: SetpointField::names(s.clamped)
            .map(str::to_string)
            .collect(),
        refused_request: (s.refused_request != 0).then(|| {
            ModeRequest::try_from(s.refused_request)
                .map(|m| m.name().to_string())
                .unwrap_or_else(|_| format!("invalid mode byte {}", s.refused_request))
        }),
        com_position: s.com_position,
        com_target: s.com_target,
    }
}

/// The WBC counters of a controller status.
pub fn wbc(s: &ControllerStatus) -> WbcInfo {
    WbcInfo {
        solves: s.wbc_solves,
        fallbacks: s.wbc_fallbacks,
        deadline_misses: s.wbc_deadline_misses,
        solve_time_ns: s.wbc_solve_time_ns,
        solve_time_max_ns: s.wbc_solve_time_max_ns,
        iterations: s.wbc_iterations,
        fallback_active: s.wbc_fallback_active != 0,
    }
}

fn same(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0)
}

/// Judges a controller status (one computed after the command reached the controller) against
/// the command `req`. `Unconfirmed` means "not (yet) in force": keep waiting, or report it at
/// the deadline. A field counts as in force when the controller's value equals the request, or
/// when the controller reports it clamped.
pub fn judge(req: &Setpoint, s: &ControllerStatus) -> CommandReport {
    let mut clamped = Vec::new();
    let mut pending = Vec::new();
    for f in SetpointField::ALL {
        let Some(want) = get(req, f) else { continue };
        let have = in_force_value(s, f);
        if same(want, have) {
            continue;
        }
        if s.clamped & f.bit() != 0 {
            clamped.push(ClampedField {
                field: f.name().into(),
                requested: want,
                applied: have,
            });
        } else {
            pending.push(f.name().to_string());
        }
    }
    let mode = req.mode.as_deref().and_then(|m| parse_mode(m).ok());
    let state = s.state().ok();
    let mut refused_mode = None;
    if let Some(m) = mode {
        if state.is_some() && state == state_for(m) {
            // In the requested mode.
        } else if s.refused_request == m.as_u8() {
            refused_mode = Some(m.name().to_string());
        } else {
            pending.push("mode".into());
        }
    }
    let outcome = if refused_mode.is_some() {
        CommandOutcome::Refused
    } else if pending.is_empty() {
        CommandOutcome::Accepted
    } else {
        CommandOutcome::Unconfirmed
    };
    CommandReport {
        outcome,
        requested: req.clone(),
        state: Some(
            state
                .map(|s| s.name().to_string())
                .unwrap_or_else(|| format!("invalid state byte {}", s.state)),
        ),
        in_force: Some(in_force(s)),
        clamped,
        refused_mode,
        pending,
    }
}

/// The report when no controller status arrived during the wait.
pub fn no_answer(req: &Setpoint) -> CommandReport {
    CommandReport {
        outcome: CommandOutcome::NoAnswer,
        requested: req.clone(),
        state: None,
        in_force: None,
        clamped: vec![],
        refused_mode: None,
        pending: vec![],
    }
}

/// Controller ticks after the command was sent before a status is judged: the controller reads
/// operator commands at the start of a tick, so the first statuses after sending may predate it.
pub const SETTLE_TICKS: u64 = 4;

#[cfg(test)]
mod tests {
    use super::*;

    /// `--mode M --vx V ...` as a set-point (the CLI itself is `artemis_supervisor::cli`).
    fn parse(s: &str) -> Result<Setpoint, String> {
        let mut sp = Setpoint::default();
        let words: Vec<&str> = s.split_whitespace().collect();
        for w in words.chunks(2) {
            let v = w[1];
            let field = match w[0] {
                "--mode" => {
                    sp.mode = Some(mode_cli_name(parse_mode(v)?));
                    continue;
                }
                "--vx" => SetpointField::Vx,
                "--vy" => SetpointField::Vy,
                "--yaw-rate" => SetpointField::YawRate,
                "--height" => SetpointField::ComHeight,
                "--roll" => SetpointField::Roll,
                "--pitch" => SetpointField::Pitch,
                "--yaw" => SetpointField::Yaw,
                "--lift-off" => SetpointField::LiftOff,
                o => return Err(format!("{o}?")),
            };
            put(&mut sp, field, Some(v.parse().map_err(|_| v.to_string())?));
        }
        Ok(sp)
    }

    #[test]
    fn the_socket_side_rejects_non_finite_values_and_unknown_modes() {
        let mut sp = Setpoint {
            pitch: Some(f64::NAN),
            ..Setpoint::default()
        };
        assert!(validate(&sp).unwrap_err().starts_with("pitch:"));
        sp.pitch = Some(0.1);
        sp.mode = Some("hover".into());
        assert!(validate(&sp).is_err());
        sp.mode = Some("walk".into());
        assert_eq!(validate(&sp), Ok(Some(ModeRequest::Walk)));
    }

    #[test]
    fn the_published_set_point_is_the_union_of_every_command_and_the_mode_is_a_level() {
        let mut op = OperatorSetpoint::default();
        let m = op.message(false);
        assert_eq!((m.fields, m.mode_request, m.rearm), (0, 0, 0));
        let a = parse("--mode balance --height 0.85 --pitch 0.1").unwrap();
        op.apply(&a, validate(&a).unwrap());
        let b = parse("--vx 0.2 --pitch -0.05").unwrap();
        op.apply(&b, validate(&b).unwrap());
        let m = op.message(false);
        assert_eq!(
            m.fields,
            SetpointField::ComHeight.bit() | SetpointField::Pitch.bit() | SetpointField::Vx.bit()
        );
        assert_eq!((m.com_height, m.pitch, m.vx), (0.85, -0.05, 0.2));
        // No new mode: the level stays.
        assert_eq!(m.mode_request(), Ok(ModeRequest::Balance));
        assert_eq!(m.rearm, 0);
        assert_eq!(op.message(true).rearm, 1);
        let sp = op.setpoint();
        assert_eq!(sp.mode.as_deref(), Some("balance"));
        assert_eq!((sp.vx, sp.pitch, sp.roll), (Some(0.2), Some(-0.05), None));
        assert_eq!(op.info().mode_request, "Balance");
        op.set_mode(ModeRequest::Stand);
        assert_eq!(op.message(false).mode_request(), Ok(ModeRequest::Stand));
    }

    fn status(state: FsmState) -> ControllerStatus {
        let mut s = ControllerStatus {
            state: state.as_u8(),
            ..Default::default()
        };
        s.setpoint_com_height = 0.85;
        s.setpoint_rpy = [0.0, 0.1, 0.0];
        s.setpoint_lift_off = 1.0;
        s
    }

    #[test]
    fn judging_a_status_accepted_clamped_refused_or_pending() {
        let req = parse("--mode balance --height 0.85 --roll 0 --pitch 0.1 --yaw 0").unwrap();
        let r = judge(&req, &status(FsmState::Balance));
        assert_eq!(r.outcome, CommandOutcome::Accepted);
        assert!(r.clamped.is_empty() && r.pending.is_empty() && r.refused_mode.is_none());
        assert_eq!(r.state.as_deref(), Some("Balance"));

        // Pitch clamped to 0.1 from 0.4: still accepted, and reported.
        let req = parse("--mode balance --pitch 0.4").unwrap();
        let mut s = status(FsmState::Balance);
        s.clamped = SetpointField::Pitch.bit();
        let r = judge(&req, &s);
        assert_eq!(r.outcome, CommandOutcome::Accepted);
        assert_eq!(
            r.clamped,
            vec![ClampedField {
                field: "pitch".into(),
                requested: 0.4,
                applied: 0.1
            }]
        );
        assert_eq!(r.in_force.unwrap().clamped, vec!["pitch".to_string()]);

        // A value that differs without a clamp bit has not been taken up yet.
        s.clamped = 0;
        let r = judge(&req, &s);
        assert_eq!(r.outcome, CommandOutcome::Unconfirmed);
        assert_eq!(r.pending, vec!["pitch".to_string()]);

        // Mode not reached yet, then refused.
        let req = parse("--mode run").unwrap();
        let mut s = status(FsmState::Stand);
        assert_eq!(judge(&req, &s).pending, vec!["mode".to_string()]);
        s.refused_request = ModeRequest::Run.as_u8();
        let r = judge(&req, &s);
        assert_eq!(r.outcome, CommandOutcome::Refused);
        assert_eq!(r.refused_mode.as_deref(), Some("Run"));
        assert_eq!(r.in_force.unwrap().refused_request.as_deref(), Some("Run"));
        // A refusal of another mode does not refuse this one.
        let r = judge(&parse("--mode stand").unwrap(), &s);
        assert_eq!(r.outcome, CommandOutcome::Accepted);
        assert_eq!(no_answer(&req).outcome, CommandOutcome::NoAnswer);
    }
}
