//! Footstep planners (Pseudocode 4, step 5; Section 3.2.3): where the swing foot lands.
//!
//! Both planners work in the heading frame (x forward along the desired heading, y to the
//! left, origin at the stance foot) and return the touchdown position of the swing foot's
//! sole in world axes. They run on every 500 Hz step during the swing, so the target reacts
//! to a push as soon as the estimate sees it (Section 4.3 step 5). The result is then kept
//! kinematically reachable and clear of the stance foot ([`StepLimits`]).
//!
//! - [`raibert`]: Raibert's heuristic with a capture-point gain (Eq. 3.7).
//! - [`alip`]: the angular-momentum planner on the ALIP model (Eqs. 3.8–3.32).

pub mod alip;
pub mod raibert;

use serde::Deserialize;

/// Which planner (`planner = "alip" | "raibert"` in `[walk.footstep]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PlannerKind {
    /// Raibert heuristic with capture-point gain (Eq. 3.7).
    Raibert,
    /// ALIP angular-momentum planner (Eqs. 3.8–3.32).
    Alip,
}

/// Step limits relative to the stance foot, heading frame, m.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StepLimits {
    /// Longest step forward.
    pub max_forward: f64,
    /// Longest step backward.
    pub max_backward: f64,
    /// Narrowest stance width (keeps the feet clear of each other).
    pub min_width: f64,
    /// Widest stance width.
    pub max_width: f64,
    /// Largest horizontal distance from the CoM at touchdown (leg reach).
    pub max_reach: f64,
}

impl Default for StepLimits {
    fn default() -> Self {
        StepLimits {
            max_forward: 0.45,
            max_backward: 0.35,
            min_width: 0.12,
            max_width: 0.45,
            max_reach: 0.45,
        }
    }
}

/// Footstep settings (`[walk.footstep]`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FootstepConfig {
    /// The planner.
    pub planner: PlannerKind,
    /// Desired step width `W_step` (lateral distance between the feet), m.
    pub step_width: f64,
    /// Capture-point gain `K` of Eq. 3.7, s (`√(h/g)` is the capture point's).
    pub capture_gain: f64,
    /// Use the measured `L_G` in `L_W` (Eq. 3.8); off drops it as Eqs. 3.17–3.18 do.
    pub include_centroidal_momentum: bool,
    /// Step limits.
    pub limits: StepLimits,
}

impl Default for FootstepConfig {
    fn default() -> Self {
        FootstepConfig {
            planner: PlannerKind::Alip,
            step_width: 0.2,
            capture_gain: 0.28,
            include_centroidal_momentum: true,
            limits: StepLimits::default(),
        }
    }
}

impl FootstepConfig {
    /// Checks ranges.
    pub fn validate(&self) -> Result<(), String> {
        let l = &self.limits;
        let all = [
            ("step_width", self.step_width),
            ("capture_gain", self.capture_gain),
            ("limits.max_forward", l.max_forward),
            ("limits.max_backward", l.max_backward),
            ("limits.min_width", l.min_width),
            ("limits.max_width", l.max_width),
            ("limits.max_reach", l.max_reach),
        ];
        for (k, v) in all {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{k} must be finite and >= 0, got {v}"));
            }
        }
        if l.min_width > l.max_width {
            return Err(format!(
                "limits.min_width {} > limits.max_width {}",
                l.min_width, l.max_width
            ));
        }
        Ok(())
    }
}

/// What a planner reads, world axes unless named.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FootstepInput {
    /// Swing foot: 0 left, 1 right.
    pub swing_foot: usize,
    /// Stance foot's sole position (the pivot), world.
    pub stance: [f64; 3],
    /// CoM position, world.
    pub com: [f64; 3],
    /// CoM velocity, world.
    pub com_vel: [f64; 3],
    /// Centroidal angular momentum `L_G`, world.
    pub angular_momentum: [f64; 3],
    /// Total mass, kg.
    pub mass: f64,
    /// Nominal CoM height above the ground `h`, m.
    pub height: f64,
    /// Time until the swing foot touches down, s.
    pub time_to_touchdown: f64,
    /// The part of `time_to_touchdown` with no foot on the ground (running: the stance foot
    /// lifts off first), s; 0 when walking.
    pub flight_before_touchdown: f64,
    /// Flight that follows the next stance, `T·(1 − LOP)` (Eq. 3.6), s; 0 when walking.
    pub next_flight_time: f64,
    /// Duration of the stance after this touchdown (the pendulum phase of the next step):
    /// `(2·LOP − 1)·T`, which is `T` when walking, s.
    pub next_step_time: f64,
    /// Nominal stance time `T_stance` of Eq. 3.7, s.
    pub stance_time: f64,
    /// Desired heading (yaw) at touchdown, rad.
    pub heading: f64,
    /// Desired CoM velocity `[vx, vy]`, heading frame, m/s.
    pub velocity: [f64; 2],
}

/// A planned footstep.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Footstep {
    /// Touchdown position of the swing sole, world (z = stance sole's z: blind, flat).
    pub position: [f64; 3],
    /// Touchdown yaw, rad.
    pub yaw: f64,
    /// The planner's unclamped target, world x-y.
    pub unclamped: [f64; 2],
    /// A limit changed the target.
    pub clamped: bool,
}

impl Footstep {
    /// How far the limits held this step of `swing_foot` back toward the stance foot's side
    /// (across the touchdown heading), m: positive when the planner asked for a crossed or
    /// too-narrow step. Zero when nothing was clamped.
    pub fn held_inward(&self, swing_foot: usize) -> f64 {
        let lateral = [-self.yaw.sin(), self.yaw.cos()];
        let side = if swing_foot == 0 { 1.0 } else { -1.0 };
        -side
            * ((self.unclamped[0] - self.position[0]) * lateral[0]
                + (self.unclamped[1] - self.position[1]) * lateral[1])
    }
}

/// Rotation by `yaw` of a planar vector.
pub fn rot2(yaw: f64, v: [f64; 2]) -> [f64; 2] {
    let (s, c) = yaw.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

/// A planner instance (no state; selects [`raibert`] or [`alip`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FootstepPlanner {
    config: FootstepConfig,
}

impl FootstepPlanner {
    /// A planner with `config`.
    pub fn new(config: FootstepConfig) -> Self {
        FootstepPlanner { config }
    }

    /// The settings.
    pub fn config(&self) -> &FootstepConfig {
        &self.config
    }

    /// Plans the swing foot's touchdown.
    pub fn plan(&self, inp: &FootstepInput) -> Footstep {
        // Relative to the stance foot, heading frame.
        let to_h = |v: [f64; 2]| rot2(-inp.heading, v);
        let com = to_h([inp.com[0] - inp.stance[0], inp.com[1] - inp.stance[1]]);
        let vel = to_h([inp.com_vel[0], inp.com_vel[1]]);
        let lg = to_h([inp.angular_momentum[0], inp.angular_momentum[1]]);
        let lg = if self.config.include_centroidal_momentum {
            lg
        } else {
            [0.0; 2]
        };
        let rel = match self.config.planner {
            PlannerKind::Raibert => raibert::footstep(&self.config, inp, com, vel),
            PlannerKind::Alip => alip::footstep(&self.config, inp, com, vel, lg),
        };
        let (lim, clamped) = self.limit(inp.swing_foot, rel, com, vel, inp.time_to_touchdown);
        let w = rot2(inp.heading, lim);
        let u = rot2(inp.heading, rel);
        Footstep {
            position: [inp.stance[0] + w[0], inp.stance[1] + w[1], inp.stance[2]],
            yaw: inp.heading,
            unclamped: [inp.stance[0] + u[0], inp.stance[1] + u[1]],
            clamped,
        }
    }

    /// The last step before stopping: the swing foot lands `margin` beyond the capture point
    /// `ξ = c + ċ/ω` predicted at touchdown (ALIP prediction, Eq. 3.21), outward on the swing
    /// foot's side, so that double support can bring the CoM to rest between the feet.
    pub fn plan_capture(&self, inp: &FootstepInput, margin: f64) -> Footstep {
        let to_h = |v: [f64; 2]| rot2(-inp.heading, v);
        let com = to_h([inp.com[0] - inp.stance[0], inp.com[1] - inp.stance[1]]);
        let vel = to_h([inp.com_vel[0], inp.com_vel[1]]);
        let (m, h) = (inp.mass, inp.height.max(0.1));
        let x = alip::propagate(
            [com[0], com[1], -m * h * vel[1], m * h * vel[0]],
            m,
            h,
            inp.time_to_touchdown.max(0.0),
        );
        let w = (crate::GRAVITY / h).sqrt();
        let side = if inp.swing_foot == 0 { 1.0 } else { -1.0 };
        let (vx, vy) = (x[3] / (m * h), -x[2] / (m * h));
        let rel = [x[0] + vx / w, x[1] + vy / w + side * margin];
        let (lim, clamped) = self.limit(inp.swing_foot, rel, com, vel, inp.time_to_touchdown);
        let wv = rot2(inp.heading, lim);
        let u = rot2(inp.heading, rel);
        Footstep {
            position: [inp.stance[0] + wv[0], inp.stance[1] + wv[1], inp.stance[2]],
            yaw: inp.heading,
            unclamped: [inp.stance[0] + u[0], inp.stance[1] + u[1]],
            clamped,
        }
    }

    /// Clamps a stance-relative heading-frame target into the step limits.
    fn limit(
        &self,
        swing_foot: usize,
        p: [f64; 2],
        com: [f64; 2],
        vel: [f64; 2],
        t: f64,
    ) -> ([f64; 2], bool) {
        let l = &self.config.limits;
        let side = if swing_foot == 0 { 1.0 } else { -1.0 };
        let mut q = p;
        // Reach: within max_reach of the CoM predicted (at constant velocity) at touchdown.
        let c = [com[0] + vel[0] * t, com[1] + vel[1] * t];
        let d = [q[0] - c[0], q[1] - c[1]];
        let n = d[0].hypot(d[1]);
        if n > l.max_reach && n > 0.0 {
            let s = l.max_reach / n;
            q = [c[0] + d[0] * s, c[1] + d[1] * s];
        }
        // Then the box around the stance foot, which wins: the feet never cross or collide.
        q[0] = q[0].clamp(-l.max_backward, l.max_forward);
        q[1] = side * (side * q[1]).clamp(l.min_width, l.max_width);
        let clamped = (q[0] - p[0]).abs() > 1e-12 || (q[1] - p[1]).abs() > 1e-12;
        (q, clamped)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input(swing_foot: usize) -> FootstepInput {
        FootstepInput {
            swing_foot,
            stance: [0.3, if swing_foot == 0 { -0.1 } else { 0.1 }, 0.02],
            com: [0.3, 0.0, 0.82],
            com_vel: [0.0; 3],
            angular_momentum: [0.0; 3],
            mass: 37.0,
            height: 0.8,
            time_to_touchdown: 0.2,
            flight_before_touchdown: 0.0,
            next_flight_time: 0.0,
            next_step_time: 0.45,
            stance_time: 0.45,
            heading: 0.0,
            velocity: [0.0; 2],
        }
    }

    #[test]
    fn limits_keep_steps_reachable_and_on_their_own_side() {
        for kind in [PlannerKind::Raibert, PlannerKind::Alip] {
            let p = FootstepPlanner::new(FootstepConfig {
                planner: kind,
                ..FootstepConfig::default()
            });
            for swing in 0..2 {
                let mut inp = input(swing);
                // A violent sideways velocity toward the swing foot's opposite side asks for
                // a crossed step; the limit keeps it on its own side.
                inp.com_vel = [3.0, if swing == 0 { -3.0 } else { 3.0 }, 0.0];
                let f = p.plan(&inp);
                assert!(f.clamped);
                assert!(f.held_inward(swing) > 0.1, "{kind:?} {swing}");
                let dy = f.position[1] - inp.stance[1];
                let side = if swing == 0 { 1.0 } else { -1.0 };
                assert!(side * dy >= 0.12 - 1e-12, "{kind:?} {swing}: {dy}");
                assert!(f.position[0] - inp.stance[0] <= 0.45 + 1e-12);
                assert_eq!(f.position[2], inp.stance[2]);
            }
        }
    }

    #[test]
    fn heading_rotates_the_step() {
        let p = FootstepPlanner::new(FootstepConfig::default());
        let mut inp = input(0);
        inp.stance = [0.0, 0.0, 0.0];
        inp.com = [0.0, 0.1, 0.8];
        let f0 = p.plan(&inp);
        // Rotate everything by 90°: the step rotates with it.
        inp.heading = std::f64::consts::FRAC_PI_2;
        inp.com = [-0.1, 0.0, 0.8];
        let f1 = p.plan(&inp);
        let r = rot2(inp.heading, [f0.position[0], f0.position[1]]);
        assert!((r[0] - f1.position[0]).abs() < 1e-9 && (r[1] - f1.position[1]).abs() < 1e-9);
        assert_eq!(f1.yaw, inp.heading);
    }
}
