//! Raibert's heuristic with a capture-point gain (Eq. 3.7).
//!
//! `p^d = ṗ·T_stance/2 + K·(ṗ − ṗ^d)` about the CoM's ground projection at touchdown, per
//! heading axis, plus half the step width to the swing foot's side. With `K = √(h/g)` the
//! feedback term is the capture point's offset.

use super::{FootstepConfig, FootstepInput};

/// Touchdown relative to the stance foot, heading frame. `com`, `vel`: CoM relative to the
/// stance foot and its velocity, heading frame.
pub fn footstep(c: &FootstepConfig, inp: &FootstepInput, com: [f64; 2], vel: [f64; 2]) -> [f64; 2] {
    let side = if inp.swing_foot == 0 { 1.0 } else { -1.0 };
    let t = inp.time_to_touchdown.max(0.0);
    let mut p = [0.0; 2];
    for k in 0..2 {
        // Eq. 3.7 about the CoM predicted at touchdown (constant velocity).
        p[k] = com[k]
            + vel[k] * t
            + vel[k] * inp.stance_time / 2.0
            + c.capture_gain * (vel[k] - inp.velocity[k]);
    }
    p[1] += side * c.step_width / 2.0;
    p
}

#[cfg(test)]
mod tests {
    use super::super::{FootstepConfig, FootstepInput, PlannerKind};
    use super::*;

    #[test]
    fn eq_3_7_symmetry_and_velocity_error() {
        let c = FootstepConfig {
            planner: PlannerKind::Raibert,
            ..FootstepConfig::default()
        };
        let mut inp = FootstepInput {
            swing_foot: 0,
            stance: [0.0; 3],
            com: [0.0; 3],
            com_vel: [0.0; 3],
            angular_momentum: [0.0; 3],
            mass: 37.0,
            height: 0.8,
            time_to_touchdown: 0.0,
            flight_before_touchdown: 0.0,
            next_flight_time: 0.0,
            next_step_time: 0.4,
            stance_time: 0.4,
            heading: 0.0,
            velocity: [0.5, 0.0],
        };
        // At the desired velocity: the neutral point v·T/2 ahead of the CoM.
        let p = footstep(&c, &inp, [0.0, 0.1], [0.5, 0.0]);
        assert!((p[0] - 0.1).abs() < 1e-12);
        assert!((p[1] - (0.1 + 0.1)).abs() < 1e-12);
        // Too fast by 0.2 m/s: the foot goes K·0.2 further ahead, which slows the robot.
        let q = footstep(&c, &inp, [0.0, 0.1], [0.7, 0.0]);
        assert!((q[0] - (0.7 * 0.2 + c.capture_gain * 0.2)).abs() < 1e-12);
        inp.swing_foot = 1;
        let r = footstep(&c, &inp, [0.0, -0.1], [0.5, 0.0]);
        assert!((r[1] - (-0.1 - 0.1)).abs() < 1e-12);
    }
}
