//! Operator commands (Pseudocode 4, step 2; Section 4.3 item 2 and 4.3.1.1).
//!
//! Commands arrive at 10 Hz. The yaw rate and the body orientation pass through a first-order
//! low-pass filter; the linear velocity through a slew-rate limiter with separate acceleration
//! and deceleration limits. A low-pass on velocity would couple the two: a smooth start would
//! mean a slow stop (Section 4.3 item 2). Instant velocity steps drove the knees into their
//! limits on the robot (Section 4.3.1.1).
//!
//! When commands stop for longer than `timeout`, the velocity target becomes zero and slews
//! there: the robot keeps stepping in place (it does not stop to double support on its own;
//! the operator's BALANCE request does that).

use serde::Deserialize;

/// First-order low-pass filter with cutoff `cutoff_hz`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowPass {
    /// Cutoff frequency, Hz.
    pub cutoff_hz: f64,
    /// Output.
    pub y: f64,
}

impl LowPass {
    /// A filter at `y0`.
    pub fn new(cutoff_hz: f64, y0: f64) -> Self {
        LowPass { cutoff_hz, y: y0 }
    }

    /// One step of length `dt` toward `x`.
    pub fn step(&mut self, x: f64, dt: f64) -> f64 {
        let tau = 1.0 / (2.0 * std::f64::consts::PI * self.cutoff_hz);
        self.y += (x - self.y) * (dt / (dt + tau));
        self.y
    }
}

/// Slew-rate limiter: the output moves toward the input at most `acceleration·dt` when its
/// magnitude grows and `deceleration·dt` when it shrinks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlewRate {
    /// Largest rate while speeding up, units/s.
    pub acceleration: f64,
    /// Largest rate while slowing down, units/s.
    pub deceleration: f64,
    /// Output.
    pub y: f64,
}

impl SlewRate {
    /// A limiter at `y0`.
    pub fn new(acceleration: f64, deceleration: f64, y0: f64) -> Self {
        SlewRate {
            acceleration,
            deceleration,
            y: y0,
        }
    }

    /// One step of length `dt` toward `x`.
    pub fn step(&mut self, x: f64, dt: f64) -> f64 {
        let d = x - self.y;
        // Speeding up: moving away from zero.
        let speeding_up = d * self.y > 0.0 || self.y == 0.0;
        let rate = if speeding_up {
            self.acceleration
        } else {
            self.deceleration
        };
        let step = d.clamp(-rate * dt, rate * dt);
        // Crossing zero while slowing down: stop at zero, speed up from there next step.
        let next = self.y + step;
        self.y = if !speeding_up && next * self.y < 0.0 {
            0.0
        } else {
            next
        };
        self.y
    }
}

/// Filter settings (`[walk.commands]` in `config/controller.toml`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommandConfig {
    /// Low-pass cutoff on yaw rate and body orientation, Hz (Section 4.3: 10 Hz).
    pub cutoff_hz: f64,
    /// Largest acceleration of the commanded `[vx, vy]`, m/s².
    pub acceleration: [f64; 2],
    /// Largest deceleration of the commanded `[vx, vy]`, m/s².
    pub deceleration: [f64; 2],
    /// Operator commands older than this are treated as zero velocity, s.
    pub timeout: f64,
}

impl Default for CommandConfig {
    fn default() -> Self {
        CommandConfig {
            cutoff_hz: 10.0,
            acceleration: [0.3, 0.2],
            deceleration: [0.6, 0.4],
            timeout: 0.5,
        }
    }
}

impl CommandConfig {
    /// Checks that every value is finite and positive.
    pub fn validate(&self) -> Result<(), String> {
        let all = [
            ("cutoff_hz", self.cutoff_hz),
            ("acceleration[0]", self.acceleration[0]),
            ("acceleration[1]", self.acceleration[1]),
            ("deceleration[0]", self.deceleration[0]),
            ("deceleration[1]", self.deceleration[1]),
            ("timeout", self.timeout),
        ];
        for (k, v) in all {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{k} must be finite and > 0, got {v}"));
            }
        }
        Ok(())
    }
}

/// The raw operator command the filter reads.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RawCommand {
    /// `[vx, vy, yaw_rate]`, heading frame, m/s and rad/s.
    pub velocity: [f64; 3],
    /// Body `[roll, pitch, yaw offset]`, rad.
    pub rpy: [f64; 3],
    /// Seconds since the newest operator command arrived.
    pub age: f64,
}

/// The filtered command the planners use.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FilteredCommand {
    /// `[vx, vy]`, heading frame, m/s.
    pub velocity: [f64; 2],
    /// Yaw rate, rad/s.
    pub yaw_rate: f64,
    /// Body `[roll, pitch, yaw offset]`, rad.
    pub rpy: [f64; 3],
    /// Operator commands timed out: velocity is slewing to zero.
    pub timed_out: bool,
}

/// Step 2 of Pseudocode 4.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandFilter {
    config: CommandConfig,
    velocity: [SlewRate; 2],
    yaw_rate: LowPass,
    rpy: [LowPass; 3],
}

impl CommandFilter {
    /// A filter at rest (zero velocity, level body).
    pub fn new(config: CommandConfig) -> Self {
        let slew = |k: usize| SlewRate::new(config.acceleration[k], config.deceleration[k], 0.0);
        CommandFilter {
            config,
            velocity: [slew(0), slew(1)],
            yaw_rate: LowPass::new(config.cutoff_hz, 0.0),
            rpy: [LowPass::new(config.cutoff_hz, 0.0); 3],
        }
    }

    /// Restarts at rest with body orientation `rpy`.
    pub fn reset(&mut self, rpy: [f64; 3]) {
        *self = CommandFilter::new(self.config);
        for (f, x) in self.rpy.iter_mut().zip(rpy) {
            f.y = x;
        }
    }

    /// The current output without stepping.
    pub fn output(&self) -> FilteredCommand {
        FilteredCommand {
            velocity: [self.velocity[0].y, self.velocity[1].y],
            yaw_rate: self.yaw_rate.y,
            rpy: [self.rpy[0].y, self.rpy[1].y, self.rpy[2].y],
            timed_out: false,
        }
    }

    /// One step of length `dt`.
    pub fn step(&mut self, raw: &RawCommand, dt: f64) -> FilteredCommand {
        // NaN age counts as timed out.
        let timed_out = !matches!(
            raw.age.partial_cmp(&self.config.timeout),
            Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal)
        );
        let target = |x: f64| if timed_out || !x.is_finite() { 0.0 } else { x };
        for k in 0..2 {
            self.velocity[k].step(target(raw.velocity[k]), dt);
        }
        self.yaw_rate.step(target(raw.velocity[2]), dt);
        for (f, x) in self.rpy.iter_mut().zip(raw.rpy) {
            if x.is_finite() {
                f.step(x, dt);
            }
        }
        FilteredCommand {
            timed_out,
            ..self.output()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slew_rate_bounds_acceleration_and_deceleration() {
        let mut s = SlewRate::new(0.5, 2.0, 0.0);
        let dt = 0.002;
        let mut prev = 0.0;
        let mut t = 0.0;
        // Step input to 1: rises at exactly 0.5 /s, reaches 1 after 2 s.
        while t < 3.0 {
            let y = s.step(1.0, dt);
            assert!((y - prev) / dt <= 0.5 + 1e-9, "acceleration bounded");
            prev = y;
            t += dt;
        }
        assert!((prev - 1.0).abs() < 1e-12);
        // Step down to -1: slows down at 2 /s through zero, then speeds up at 0.5 /s.
        let mut hit_zero_at = None;
        for k in 0..2000 {
            let y = s.step(-1.0, dt);
            let rate = (y - prev) / dt;
            if prev > 0.0 {
                assert!(rate >= -2.0 - 1e-9);
            } else {
                assert!(
                    rate >= -0.5 - 1e-9,
                    "speeding up again at the acceleration limit"
                );
            }
            if y == 0.0 && hit_zero_at.is_none() {
                hit_zero_at = Some(k);
            }
            prev = y;
        }
        // 1 → 0 at 2 /s takes 0.5 s = 250 steps.
        assert!(matches!(hit_zero_at, Some(249 | 250)), "{hit_zero_at:?}");
        assert!((prev + 1.0).abs() < 1e-9);
    }

    #[test]
    fn low_pass_has_its_time_constant() {
        let mut f = LowPass::new(10.0, 0.0);
        let dt = 1e-4;
        let tau = 1.0 / (2.0 * std::f64::consts::PI * 10.0);
        let n = (tau / dt).round() as usize;
        for _ in 0..n {
            f.step(1.0, dt);
        }
        // 1 − e⁻¹ after one time constant (discretisation error at dt ≪ τ is small).
        assert!((f.y - (1.0 - (-1.0f64).exp())).abs() < 5e-3, "{}", f.y);
    }

    #[test]
    fn stale_commands_slew_to_zero() {
        let c = CommandConfig::default();
        let mut f = CommandFilter::new(c);
        let mut raw = RawCommand {
            velocity: [0.4, 0.0, 0.3],
            ..Default::default()
        };
        for _ in 0..2000 {
            f.step(&raw, 0.002);
        }
        assert!((f.output().velocity[0] - 0.4).abs() < 1e-9);
        raw.age = c.timeout + 0.01;
        let out = f.step(&raw, 0.002);
        assert!(out.timed_out);
        assert!((out.velocity[0] - (0.4 - c.deceleration[0] * 0.002)).abs() < 1e-12);
        for _ in 0..1000 {
            f.step(&raw, 0.002);
        }
        assert_eq!(f.output().velocity[0], 0.0);
        assert!(f.output().yaw_rate.abs() < 1e-6);
        // NaN in the command is ignored, not propagated.
        raw.age = 0.0;
        raw.velocity = [f64::NAN; 3];
        raw.rpy = [f64::NAN; 3];
        let out = f.step(&raw, 0.002);
        assert!(out.velocity.iter().chain(&out.rpy).all(|x| x.is_finite()));
    }
}
