//! The operator set-point (Section 4.3, step 2): what `artemis command` asks for, clamped to
//! the limits in `config/controller.toml` and reported back in `ControllerStatus`.
//!
//! Mode requests arrive as a level in every 10 Hz operator command; [`ModeEdge`] turns them
//! into edges so that a repeated request acts once.

use artemis_msgs::{ModeRequest, OperatorCommand, SetpointField};

/// The set-point in force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setpoint {
    /// `[vx, vy, yaw_rate]`, body frame (m/s, m/s, rad/s).
    pub velocity: [f64; 3],
    /// Body `[roll, pitch, yaw]`, rad; yaw relative to the heading held on entering BALANCE.
    pub rpy: [f64; 3],
    /// CoM height above the ground, m; `None` keeps the height the behaviour started with.
    pub com_height: Option<f64>,
    /// Lift-off percentage (Eq. 3.6).
    pub lift_off_percentage: f64,
}

impl Default for Setpoint {
    fn default() -> Self {
        Setpoint {
            velocity: [0.0; 3],
            rpy: [0.0; 3],
            com_height: None,
            lift_off_percentage: 1.0,
        }
    }
}

/// Limits of the operator set-point (`[operator]` in `config/controller.toml`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SetpointLimits {
    /// `|vx|` limit, m/s.
    pub vx: f64,
    /// `|vy|` limit, m/s.
    pub vy: f64,
    /// `|yaw_rate|` limit, rad/s.
    pub yaw_rate: f64,
    /// CoM height range `[min, max]`, m.
    pub com_height: [f64; 2],
    /// `|roll|` limit, rad.
    pub roll: f64,
    /// `|pitch|` limit, rad.
    pub pitch: f64,
    /// `|yaw|` limit, rad.
    pub yaw: f64,
    /// Lift-off percentage range `[min, max]`.
    pub lift_off_percentage: [f64; 2],
}

impl SetpointLimits {
    /// Checks that every limit is finite and every range is ordered.
    pub fn validate(&self) -> Result<(), String> {
        let sym = [
            ("vx", self.vx),
            ("vy", self.vy),
            ("yaw_rate", self.yaw_rate),
            ("roll", self.roll),
            ("pitch", self.pitch),
            ("yaw", self.yaw),
        ];
        for (k, v) in sym {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{k}: {v} must be finite and >= 0"));
            }
        }
        for (k, [lo, hi]) in [
            ("com_height", self.com_height),
            ("lift_off_percentage", self.lift_off_percentage),
        ] {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(format!("{k}: [{lo}, {hi}] is not an ordered finite range"));
            }
        }
        if self.lift_off_percentage[0] <= 0.0 || self.lift_off_percentage[1] > 1.0 {
            return Err("lift_off_percentage must lie in (0, 1]".into());
        }
        Ok(())
    }

    /// The allowed `(min, max)` of field `f` (the teleop clamps to the same limits).
    pub fn range(&self, f: SetpointField) -> (f64, f64) {
        let s = |x: f64| (-x, x);
        match f {
            SetpointField::Vx => s(self.vx),
            SetpointField::Vy => s(self.vy),
            SetpointField::YawRate => s(self.yaw_rate),
            SetpointField::ComHeight => (self.com_height[0], self.com_height[1]),
            SetpointField::Roll => s(self.roll),
            SetpointField::Pitch => s(self.pitch),
            SetpointField::Yaw => s(self.yaw),
            SetpointField::LiftOff => (self.lift_off_percentage[0], self.lift_off_percentage[1]),
        }
    }
}

impl Setpoint {
    /// Applies the fields `cmd` sets, each clamped into `limits`. Returns the
    /// [`SetpointField`] mask of the fields that were clamped. A non-finite value is not
    /// applied (the field keeps its value) and counts as clamped.
    pub fn apply(&mut self, cmd: &OperatorCommand, limits: &SetpointLimits) -> u32 {
        let mut clamped = 0;
        for f in SetpointField::ALL {
            if !cmd.sets(f) {
                continue;
            }
            let raw = cmd.value(f);
            if !raw.is_finite() {
                clamped |= f.bit();
                continue;
            }
            let (lo, hi) = limits.range(f);
            let v = raw.clamp(lo, hi);
            if v != raw {
                clamped |= f.bit();
            }
            match f {
                SetpointField::Vx => self.velocity[0] = v,
                SetpointField::Vy => self.velocity[1] = v,
                SetpointField::YawRate => self.velocity[2] = v,
                SetpointField::ComHeight => self.com_height = Some(v),
                SetpointField::Roll => self.rpy[0] = v,
                SetpointField::Pitch => self.rpy[1] = v,
                SetpointField::Yaw => self.rpy[2] = v,
                SetpointField::LiftOff => self.lift_off_percentage = v,
            }
        }
        clamped
    }
}

/// Edge detector for the mode level carried by every operator command.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ModeEdge {
    last: Option<ModeRequest>,
}

impl ModeEdge {
    /// Returns the request if it differs from the previous one (the first one counts).
    pub fn update(&mut self, level: ModeRequest) -> Option<ModeRequest> {
        if level == ModeRequest::None || self.last == Some(level) {
            self.last = Some(level);
            return None;
        }
        self.last = Some(level);
        Some(level)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> SetpointLimits {
        SetpointLimits {
            vx: 1.0,
            vy: 0.5,
            yaw_rate: 1.0,
            com_height: [0.7, 0.9],
            roll: 0.1,
            pitch: 0.2,
            yaw: 0.3,
            lift_off_percentage: [0.6, 1.0],
        }
    }

    #[test]
    fn fields_apply_only_when_set_and_are_clamped_and_reported() {
        let mut s = Setpoint::default();
        let mut c = OperatorCommand::default();
        c.set(SetpointField::Pitch, 0.5);
        c.set(SetpointField::ComHeight, 0.85);
        c.roll = 3.0; // not marked as set: ignored
        let clamped = s.apply(&c, &limits());
        assert_eq!(clamped, SetpointField::Pitch.bit());
        assert_eq!(s.rpy, [0.0, 0.2, 0.0]);
        assert_eq!(s.com_height, Some(0.85));
        assert_eq!(SetpointField::names(clamped).collect::<Vec<_>>(), ["pitch"]);
        let mut c = OperatorCommand::default();
        c.set(SetpointField::ComHeight, f64::NAN);
        c.set(SetpointField::LiftOff, 0.1);
        let clamped = s.apply(&c, &limits());
        assert_eq!(s.com_height, Some(0.85), "NaN is not applied");
        assert_eq!(s.lift_off_percentage, 0.6);
        assert_eq!(
            clamped,
            SetpointField::ComHeight.bit() | SetpointField::LiftOff.bit()
        );
    }

    #[test]
    fn mode_level_acts_once_per_change() {
        let mut e = ModeEdge::default();
        assert_eq!(e.update(ModeRequest::None), None);
        assert_eq!(e.update(ModeRequest::Balance), Some(ModeRequest::Balance));
        assert_eq!(e.update(ModeRequest::Balance), None);
        assert_eq!(e.update(ModeRequest::Stand), Some(ModeRequest::Stand));
        assert_eq!(e.update(ModeRequest::Balance), Some(ModeRequest::Balance));
    }
}
