//! From input events (a key, a gamepad button or stick) to set-point [`Action`]s. Pure: the
//! tables below are the whole mapping, printed at start ([`keyboard_help`], [`gamepad_help`])
//! and in the README.

use artemis_msgs::{ModeRequest, SetpointField};

/// What one input asks the teleop to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// Add `delta` to a field (clamped to its limits).
    Nudge(SetpointField, f64),
    /// Set a field to `fraction × its limit` (a stick; `fraction` in `[-1, 1]`).
    Stick(SetpointField, f64),
    /// vx, vy and yaw rate to zero.
    ZeroVelocity,
    /// Body roll, pitch and yaw to zero.
    CentreBody,
    /// Request a controller mode.
    Mode(ModeRequest),
    /// Send what is pending and stop.
    Quit,
}

/// One keyboard binding: the keys, what they do, and the words printed for them.
struct KeyBinding {
    key: u8,
    action: Action,
}

const fn nudge(key: u8, f: SetpointField, d: f64) -> KeyBinding {
    KeyBinding {
        key,
        action: Action::Nudge(f, d),
    }
}

const fn act(key: u8, action: Action) -> KeyBinding {
    KeyBinding { key, action }
}

/// Velocity steps per key press: vx m/s, vy m/s, yaw rate rad/s.
pub const VELOCITY_STEP: [f64; 3] = [0.1, 0.05, 0.1];
/// CoM height step per key press, m.
pub const HEIGHT_STEP: f64 = 0.01;
/// Body roll and pitch step per key press, rad.
pub const TILT_STEP: f64 = 0.02;
/// Body yaw step per key press, rad.
pub const YAW_STEP: f64 = 0.05;
/// Lift-off percentage step per key press.
pub const LIFT_OFF_STEP: f64 = 0.05;

use SetpointField as F;

const KEYS: [KeyBinding; 24] = [
    nudge(b'w', F::Vx, VELOCITY_STEP[0]),
    nudge(b's', F::Vx, -VELOCITY_STEP[0]),
    nudge(b'a', F::Vy, VELOCITY_STEP[1]),
    nudge(b'd', F::Vy, -VELOCITY_STEP[1]),
    nudge(b'q', F::YawRate, VELOCITY_STEP[2]),
    nudge(b'e', F::YawRate, -VELOCITY_STEP[2]),
    act(b' ', Action::ZeroVelocity),
    nudge(b'r', F::ComHeight, HEIGHT_STEP),
    nudge(b'f', F::ComHeight, -HEIGHT_STEP),
    nudge(b'i', F::Pitch, TILT_STEP),
    nudge(b'k', F::Pitch, -TILT_STEP),
    nudge(b'l', F::Roll, TILT_STEP),
    nudge(b'j', F::Roll, -TILT_STEP),
    nudge(b'u', F::Yaw, YAW_STEP),
    nudge(b'o', F::Yaw, -YAW_STEP),
    act(b'c', Action::CentreBody),
    nudge(b']', F::LiftOff, LIFT_OFF_STEP),
    nudge(b'[', F::LiftOff, -LIFT_OFF_STEP),
    act(b'1', Action::Mode(ModeRequest::Stand)),
    act(b'2', Action::Mode(ModeRequest::Balance)),
    act(b'3', Action::Mode(ModeRequest::Walk)),
    act(b'4', Action::Mode(ModeRequest::Run)),
    act(b'x', Action::Quit),
    // Ctrl-D (end of transmission) also quits, like EOF on a script.
    act(0x04, Action::Quit),
];

/// The action of key byte `key` (letters in either case), if it has one.
pub fn key_action(key: u8) -> Option<Action> {
    let k = key.to_ascii_lowercase();
    KEYS.iter().find(|b| b.key == k).map(|b| b.action)
}

/// The keyboard mapping, as printed at start.
pub fn keyboard_help() -> String {
    "\
keyboard (artemis-teleop --keyboard):
  w / s   vx       +/- 0.1 m/s       (forward / back)
  a / d   vy       +/- 0.05 m/s      (left / right)
  q / e   yaw rate +/- 0.1 rad/s     (turn left / right)
  space   vx, vy and yaw rate to 0
  r / f   CoM height +/- 0.01 m
  i / k   body pitch +/- 0.02 rad    (nose down / up)
  l / j   body roll  +/- 0.02 rad
  u / o   body yaw   +/- 0.05 rad    (left / right)
  c       body roll, pitch and yaw to 0
  ] / [   lift-off percentage +/- 0.05
  1 2 3 4 mode STAND, BALANCE, WALK, RUN
  x       quit (also Ctrl-D; Ctrl-C stops at once)
"
    .into()
}

/// Gamepad buttons the mapping uses (gilrs's names; South is A on an Xbox pad, cross on a
/// PlayStation pad).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PadButton {
    /// A / cross.
    South,
    /// B / circle.
    East,
    /// Y / triangle.
    North,
    /// X / square.
    West,
    /// Left shoulder.
    LeftShoulder,
    /// Right shoulder.
    RightShoulder,
    /// D-pad up.
    DPadUp,
    /// D-pad down.
    DPadDown,
    /// D-pad left.
    DPadLeft,
    /// D-pad right.
    DPadRight,
    /// Start.
    Start,
}

/// Gamepad sticks the mapping uses; values in `[-1, 1]`, up and right positive (gilrs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PadAxis {
    /// Left stick, up/down.
    LeftStickY,
    /// Left stick, left/right.
    LeftStickX,
    /// Right stick, left/right.
    RightStickX,
}

/// The action of a button press.
pub fn button_action(b: PadButton) -> Option<Action> {
    Some(match b {
        PadButton::South => Action::Mode(ModeRequest::Stand),
        PadButton::East => Action::Mode(ModeRequest::Balance),
        PadButton::North => Action::Mode(ModeRequest::Walk),
        PadButton::West => Action::Mode(ModeRequest::Run),
        PadButton::LeftShoulder => Action::ZeroVelocity,
        PadButton::RightShoulder => Action::CentreBody,
        PadButton::DPadUp => Action::Nudge(F::ComHeight, HEIGHT_STEP),
        PadButton::DPadDown => Action::Nudge(F::ComHeight, -HEIGHT_STEP),
        PadButton::DPadRight => Action::Nudge(F::LiftOff, LIFT_OFF_STEP),
        PadButton::DPadLeft => Action::Nudge(F::LiftOff, -LIFT_OFF_STEP),
        PadButton::Start => Action::Quit,
    })
}

/// Stick positions within this of the centre count as centred.
pub const STICK_DEADZONE: f64 = 0.1;
/// Stick commands move in steps of this fraction of the limit (fewer, coarser updates).
pub const STICK_RESOLUTION: f64 = 0.05;

/// The action of a stick position: the fraction of the field's limit it asks for, with the
/// dead zone removed (rescaled so the command still reaches the limit at full deflection) and
/// quantised to [`STICK_RESOLUTION`]. Up is forward, left is +vy and a left turn.
pub fn axis_action(a: PadAxis, value: f64) -> Option<Action> {
    if !value.is_finite() {
        return None;
    }
    let v = value.clamp(-1.0, 1.0);
    let live = if v.abs() <= STICK_DEADZONE {
        0.0
    } else {
        v.signum() * (v.abs() - STICK_DEADZONE) / (1.0 - STICK_DEADZONE)
    };
    let q = (live / STICK_RESOLUTION).round() * STICK_RESOLUTION;
    let (field, sign) = match a {
        PadAxis::LeftStickY => (F::Vx, 1.0),
        PadAxis::LeftStickX => (F::Vy, -1.0),
        PadAxis::RightStickX => (F::YawRate, -1.0),
    };
    Some(Action::Stick(field, sign * q + 0.0))
}

/// The gamepad mapping, as printed at start.
pub fn gamepad_help() -> String {
    "\
gamepad:
  left stick up/down     vx, up to the vx limit
  left stick left/right  vy (left positive), up to the vy limit
  right stick left/right yaw rate (left turn positive), up to the limit
  left shoulder          vx, vy and yaw rate to 0
  right shoulder         body roll, pitch and yaw to 0
  d-pad up / down        CoM height +/- 0.01 m
  d-pad right / left     lift-off percentage +/- 0.05
  A B Y X (S E N W)      mode STAND, BALANCE, WALK, RUN
  Start                  quit (Ctrl-C stops at once)
"
    .into()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_suggested_keyboard_mapping() {
        assert_eq!(key_action(b'w'), Some(Action::Nudge(F::Vx, 0.1)));
        assert_eq!(
            key_action(b'W'),
            Some(Action::Nudge(F::Vx, 0.1)),
            "either case"
        );
        assert_eq!(key_action(b's'), Some(Action::Nudge(F::Vx, -0.1)));
        assert_eq!(key_action(b'a'), Some(Action::Nudge(F::Vy, 0.05)));
        assert_eq!(key_action(b'd'), Some(Action::Nudge(F::Vy, -0.05)));
        assert_eq!(key_action(b'q'), Some(Action::Nudge(F::YawRate, 0.1)));
        assert_eq!(key_action(b'e'), Some(Action::Nudge(F::YawRate, -0.1)));
        assert_eq!(key_action(b'r'), Some(Action::Nudge(F::ComHeight, 0.01)));
        assert_eq!(key_action(b'f'), Some(Action::Nudge(F::ComHeight, -0.01)));
        assert_eq!(key_action(b' '), Some(Action::ZeroVelocity));
        assert_eq!(key_action(b']'), Some(Action::Nudge(F::LiftOff, 0.05)));
        assert_eq!(key_action(b'['), Some(Action::Nudge(F::LiftOff, -0.05)));
        for (k, m) in [
            (b'1', ModeRequest::Stand),
            (b'2', ModeRequest::Balance),
            (b'3', ModeRequest::Walk),
            (b'4', ModeRequest::Run),
        ] {
            assert_eq!(key_action(k), Some(Action::Mode(m)));
        }
        assert_eq!(key_action(b'x'), Some(Action::Quit));
        assert_eq!(key_action(0x04), Some(Action::Quit));
        assert_eq!(key_action(b'z'), None);
        assert_eq!(key_action(b'\n'), None);
        // No key is bound twice, and every bound key is in the printed help.
        let help = keyboard_help();
        for (i, b) in KEYS.iter().enumerate() {
            assert!(
                KEYS[i + 1..].iter().all(|o| o.key != b.key),
                "{}",
                b.key as char
            );
            if b.key.is_ascii_graphic() {
                assert!(
                    help.contains(b.key as char),
                    "{} missing in help",
                    b.key as char
                );
            }
        }
    }

    #[test]
    fn sticks_have_a_dead_zone_reach_the_limit_and_are_quantised() {
        let stick = |a, v| match axis_action(a, v) {
            Some(Action::Stick(f, x)) => (f, x),
            other => panic!("{other:?}"),
        };
        assert_eq!(stick(PadAxis::LeftStickY, 0.05), (F::Vx, 0.0));
        assert_eq!(stick(PadAxis::LeftStickY, -0.1), (F::Vx, 0.0));
        assert_eq!(stick(PadAxis::LeftStickY, 1.0), (F::Vx, 1.0));
        assert_eq!(
            stick(PadAxis::LeftStickY, 1.7),
            (F::Vx, 1.0),
            "out of range clamps"
        );
        let (_, half) = stick(PadAxis::LeftStickY, 0.55);
        assert!((half - 0.5).abs() < 1e-12, "{half}");
        // Left (negative x) is +vy and a left turn.
        assert_eq!(stick(PadAxis::LeftStickX, -1.0), (F::Vy, 1.0));
        assert_eq!(stick(PadAxis::RightStickX, 1.0), (F::YawRate, -1.0));
        // Small wobbles give the same command (fewer updates).
        assert_eq!(
            stick(PadAxis::LeftStickY, 0.801),
            stick(PadAxis::LeftStickY, 0.805)
        );
        assert_eq!(axis_action(PadAxis::LeftStickY, f64::NAN), None);
    }

    #[test]
    fn every_button_has_its_printed_action() {
        assert_eq!(
            button_action(PadButton::South),
            Some(Action::Mode(ModeRequest::Stand))
        );
        assert_eq!(
            button_action(PadButton::North),
            Some(Action::Mode(ModeRequest::Walk))
        );
        assert_eq!(button_action(PadButton::Start), Some(Action::Quit));
        assert_eq!(
            button_action(PadButton::DPadUp),
            Some(Action::Nudge(F::ComHeight, HEIGHT_STEP))
        );
        assert!(gamepad_help().contains("left shoulder"));
    }
}
