//! The gantry: an elastic rope from an overhead anchor to the pelvis, as ARTEMIS is run in the
//! lab. It only pulls (a slack rope carries nothing), so a standing robot does not feel it; a
//! collapsing one ends up hanging from it.
//!
//! Tension `T = max(0, k·e + c·ė)` for extension `e = |anchor − p| − rope_length > 0`, along
//! the rope, at the attachment point `p` on the pelvis (`config/sim.toml` `[gantry]`).

use serde::Deserialize;

/// `[gantry]` of `config/sim.toml`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GantryConfig {
    /// Engaged from start-up (off in the shipped walking set-up: the operator hooks it on).
    pub engaged: bool,
    /// Anchor height above the floor, m. Its x-y is placed over the attachment point when the
    /// gantry is engaged (a trolley pushed over the robot before hooking on).
    pub anchor_height: f64,
    /// Unstretched rope length, m.
    pub rope_length: f64,
    /// Rope stiffness, N/m.
    pub stiffness: f64,
    /// Rope damping, N·s/m (acts only while the rope is taut).
    pub damping: f64,
    /// Attachment point on the pelvis (`body`), body frame, m.
    pub attach: [f64; 3],
    /// Tension limit, N (a rope that snaps back from a large stretch must not fling the robot).
    pub max_tension: f64,
}

impl Default for GantryConfig {
    fn default() -> Self {
        GantryConfig {
            engaged: false,
            anchor_height: 2.5,
            rope_length: 1.33,
            stiffness: 10_000.0,
            damping: 600.0,
            attach: [0.0, 0.0, 0.30],
            max_tension: 3000.0,
        }
    }
}

/// Highest anchor the sim accepts, m.
pub const MAX_ANCHOR_HEIGHT: f64 = 10.0;

impl GantryConfig {
    /// The first out-of-range key, with what is allowed.
    pub fn validate(&self) -> Result<(), (&'static str, String, &'static str)> {
        let pos = |x: f64| x.is_finite() && x > 0.0;
        if !check_height(self.anchor_height) {
            return Err((
                "gantry.anchor_height",
                self.anchor_height.to_string(),
                "must be in (0, 10] m",
            ));
        }
        if !pos(self.rope_length) {
            return Err((
                "gantry.rope_length",
                self.rope_length.to_string(),
                "must be finite and > 0",
            ));
        }
        if !pos(self.stiffness) {
            return Err((
                "gantry.stiffness",
                self.stiffness.to_string(),
                "must be finite and > 0",
            ));
        }
        if !(self.damping.is_finite() && self.damping >= 0.0) {
            return Err((
                "gantry.damping",
                self.damping.to_string(),
                "must be finite and >= 0",
            ));
        }
        if !self.attach.iter().all(|x| x.is_finite()) {
            return Err((
                "gantry.attach",
                format!("{:?}", self.attach),
                "must be finite",
            ));
        }
        if !pos(self.max_tension) {
            return Err((
                "gantry.max_tension",
                self.max_tension.to_string(),
                "must be finite and > 0",
            ));
        }
        Ok(())
    }
}

/// Whether `h` is an anchor height the sim accepts.
pub fn check_height(h: f64) -> bool {
    h.is_finite() && h > 0.0 && h <= MAX_ANCHOR_HEIGHT
}

/// The gantry's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gantry {
    /// Rope parameters.
    pub config: GantryConfig,
    /// Whether the rope is hooked on.
    pub engaged: bool,
    /// Anchor in the world, m.
    pub anchor: [f64; 3],
    /// Tension of the last step, N.
    pub tension: f64,
}

impl Gantry {
    /// A gantry with the anchor at `config.anchor_height` over the origin (engaged as
    /// configured; [`Gantry::engage`] re-centres it over the robot).
    pub fn new(config: GantryConfig) -> Gantry {
        Gantry {
            config,
            engaged: config.engaged,
            anchor: [0.0, 0.0, config.anchor_height],
            tension: 0.0,
        }
    }

    /// Hooks the rope on, with the anchor's x-y over `attach_world`.
    pub fn engage(&mut self, attach_world: [f64; 3]) {
        self.engaged = true;
        self.anchor[0] = attach_world[0];
        self.anchor[1] = attach_world[1];
    }

    /// Unhooks the rope.
    pub fn release(&mut self) {
        self.engaged = false;
        self.tension = 0.0;
    }

    /// Moves the anchor to height `h`; false (and nothing changes) if `h` is out of range.
    pub fn set_height(&mut self, h: f64) -> bool {
        if !check_height(h) {
            return false;
        }
        self.anchor[2] = h;
        true
    }

    /// The rope force on the attachment point at world position `p` moving at `v` (world, N),
    /// and the tension; zero when released or slack. Stores the tension.
    pub fn force(&mut self, p: [f64; 3], v: [f64; 3]) -> [f64; 3] {
        self.tension = 0.0;
        if !self.engaged {
            return [0.0; 3];
        }
        let d = [
            self.anchor[0] - p[0],
            self.anchor[1] - p[1],
            self.anchor[2] - p[2],
        ];
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let c = &self.config;
        let stretch = len - c.rope_length;
        if stretch <= 0.0 || len < 1e-9 {
            return [0.0; 3];
        }
        let u = [d[0] / len, d[1] / len, d[2] / len];
        // d|anchor − p|/dt = −u·v (the anchor does not move).
        let rate = -(u[0] * v[0] + u[1] * v[1] + u[2] * v[2]);
        let t = (c.stiffness * stretch + c.damping * rate).clamp(0.0, c.max_tension);
        self.tension = t;
        [t * u[0], t * u[1], t * u[2]]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn taut() -> Gantry {
        let mut g = Gantry::new(GantryConfig {
            anchor_height: 2.0,
            rope_length: 1.0,
            stiffness: 1000.0,
            damping: 100.0,
            ..GantryConfig::default()
        });
        g.engage([0.5, -0.2, 0.0]);
        g
    }

    #[test]
    fn a_released_or_slack_rope_carries_nothing() {
        let mut g = taut();
        assert_eq!(g.anchor, [0.5, -0.2, 2.0]);
        // 0.9 m below the anchor: slack.
        assert_eq!(g.force([0.5, -0.2, 1.1], [0.0, 0.0, -1.0]), [0.0; 3]);
        g.release();
        assert_eq!(g.force([0.5, -0.2, 0.5], [0.0; 3]), [0.0; 3]);
        assert_eq!(g.tension, 0.0);
    }

    #[test]
    fn a_taut_rope_pulls_toward_the_anchor_with_spring_and_damper() {
        let mut g = taut();
        // 1.1 m below: 0.1 m stretch, at rest: 100 N straight up.
        let f = g.force([0.5, -0.2, 0.9], [0.0; 3]);
        assert!((f[2] - 100.0).abs() < 1e-9 && f[0].abs() < 1e-12, "{f:?}");
        // Falling at 1 m/s stretches it: + c·1.
        let f = g.force([0.5, -0.2, 0.9], [0.0, 0.0, -1.0]);
        assert!((f[2] - 200.0).abs() < 1e-9, "{f:?}");
        // Springing back fast: a rope cannot push.
        let f = g.force([0.5, -0.2, 0.9], [0.0, 0.0, 5.0]);
        assert_eq!(f, [0.0; 3]);
        // Off to the side: the force points back to the anchor.
        let f = g.force([1.5, -0.2, 0.9], [0.0; 3]);
        assert!(f[0] < 0.0 && f[2] > 0.0, "{f:?}");
    }

    #[test]
    fn the_anchor_height_is_range_checked_and_tension_capped() {
        let mut g = taut();
        assert!(!g.set_height(f64::NAN) && !g.set_height(0.0) && !g.set_height(11.0));
        assert_eq!(g.anchor[2], 2.0);
        assert!(g.set_height(3.0));
        let f = g.force([0.5, -0.2, -100.0], [0.0; 3]);
        assert_eq!(f[2], GantryConfig::default().max_tension);
        let bad = GantryConfig {
            stiffness: -1.0,
            ..GantryConfig::default()
        };
        assert_eq!(bad.validate().unwrap_err().0, "gantry.stiffness");
        assert!(GantryConfig::default().validate().is_ok());
    }
}
