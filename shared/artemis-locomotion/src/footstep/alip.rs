//! The angular-momentum footstep planner on the ALIP model (Section 3.2.3.1, Eqs. 3.8–3.32).
//!
//! State: the CoM `p` relative to the stance contact and the angular momentum `L` about it
//! (Eq. 3.8: `L = L_G + m·p × ṗ`). At constant height `h` and zero ankle torque, Eq. 3.19 is
//! linear with the closed form `A(Δt)` of Eq. 3.21. The planner:
//! 1. predicts `L` at the coming touchdown (Eqs. 3.22–3.23);
//! 2. carries `L` through the impact unchanged (Eqs. 3.25–3.26);
//! 3. chooses the foot position so that `L` at the end of the next step is the desired one
//!    (Eqs. 3.29–3.32): `L_y^d = m·h·v_x^d` and
//!    `L_x^d = −m·h·v_y^d ∓ ½·m·h·W·ω·sinh(ωT)/(1 + cosh(ωT))`, negative when the current stance
//!    foot is the left one.
//!
//! Eqs. 3.29–3.32 as printed pair `L_x` with `p_x`; the model (Eq. 3.19, Eq. 3.21) pairs `L_x`
//! with `p_y` and `L_y` with `p_x`, which is what is implemented.

use super::{FootstepConfig, FootstepInput};
use crate::GRAVITY;

/// The ALIP state `[p_x, p_y, L_x, L_y]`.
pub type AlipState = [f64; 4];

/// Eq. 3.21: the state after `dt` from `x` (mass `m`, height `h`).
pub fn propagate(x: AlipState, m: f64, h: f64, dt: f64) -> AlipState {
    propagate_in(x, m, h, dt, GRAVITY)
}

/// [`propagate`] under the gravity `g` (running: the stance's mean vertical force per unit
/// mass, see [`footstep`]).
pub fn propagate_in(x: AlipState, m: f64, h: f64, dt: f64, g: f64) -> AlipState {
    let w = (g / h).sqrt();
    let (c, s) = ((w * dt).cosh(), (w * dt).sinh());
    let mhw = m * h * w;
    [
        c * x[0] + s / mhw * x[3],
        c * x[1] - s / mhw * x[2],
        -mhw * s * x[1] + c * x[2],
        mhw * s * x[0] + c * x[3],
    ]
}

/// Eq. 3.19's right-hand side (zero ankle torque).
pub fn derivative(x: AlipState, m: f64, h: f64) -> AlipState {
    [
        x[3] / (m * h),
        -x[2] / (m * h),
        -m * GRAVITY * x[1],
        m * GRAVITY * x[0],
    ]
}

/// Touchdown relative to the stance foot, heading frame. `com`, `vel`: CoM relative to the
/// stance foot and its velocity, heading frame; `lg`: `L_G` x-y, heading frame.
pub fn footstep(
    c: &FootstepConfig,
    inp: &FootstepInput,
    com: [f64; 2],
    vel: [f64; 2],
    lg: [f64; 2],
) -> [f64; 2] {
    let (m, h) = (inp.mass, inp.height.max(0.1));
    let running = inp.flight_before_touchdown > 0.0 || inp.next_flight_time > 0.0;
    // Eq. 3.8 about the stance contact (heading axes), at the nominal height the model rests
    // on and without the CoM's vertical velocity. Running, that velocity swings through
    // ±g·t_air/2 every step. Walking blind over obstacles, the measured height above the
    // stance foot is off by the obstacle's height until the CoM has followed it; taken as
    // measured, the planner misjudged the sway after each box (in-process, 2-3 cm boxes: 14
    // of 24 seeds crossed, 17 at the nominal height; flat at 0.8 m/s the lateral speed
    // peaked at 1.2 m/s against 0.8).
    let (pz, vz) = (h, 0.0);
    let lx = lg[0] + m * (com[1] * vz - pz * vel[1]);
    let ly = lg[1] + m * (pz * vel[0] - com[0] * vz);
    // Eqs. 3.22–3.23: to the touchdown, on the stance foot while it is down ...
    let ttd = inp.time_to_touchdown.max(0.0);
    let flight = inp.flight_before_touchdown.clamp(0.0, ttd);
    // Running, the stance carries the whole stride's weight: its ground force averages
    // m·g·(T_stance + T_flight)/T_stance (the convex arc of Eqs. 3.38–3.41 accelerates the
    // CoM upward all stance long), and the pendulum runs on that gravity. Without it the
    // planner under-predicts the lateral divergence of each stance and the sway grows step
    // by step until the feet hit `max_width`.
    let g = if running && inp.next_step_time > 0.0 {
        GRAVITY * (inp.next_step_time + inp.next_flight_time.max(0.0)) / inp.next_step_time
    } else {
        GRAVITY
    };
    let mut x = propagate_in([com[0], com[1], lx, ly], m, h, ttd - flight, g);
    // ... then in flight: no ground force, so the horizontal CoM velocity (and with it L at
    // constant height) holds while the CoM coasts (Eqs. 3.33–3.34, horizontally).
    x[0] += x[3] / (m * h) * flight;
    x[1] -= x[2] / (m * h) * flight;
    // Eqs. 3.25–3.26: L is carried through the impact.
    let (lx, ly) = (x[2], x[3]);
    let w = (g / h).sqrt();
    let t = inp.next_step_time.max(1e-3);
    let (ch, sh) = ((w * t).cosh(), (w * t).sinh());
    let mhw = m * h * w;
    // Desired L at the end of the next stance. The swing foot is then the stance foot; its
    // CoM offset is toward the other foot. Walking, the symmetric orbit of step width W has
    // the lateral speed ½·W·ω·tanh(ωT/2) at the end of the stance (Eq. 3.30). Running, the
    // CoM also coasts `next_flight_time` at that speed before the other foot lands, so the
    // same width takes a smaller sway: W·ω·tanh(ωT/2) / (2 + ω·tanh(ωT/2)·t_flight).
    let sign = if inp.swing_foot == 1 { -1.0 } else { 1.0 };
    let th = sh / (1.0 + ch);
    let sway = c.step_width * w * th / (2.0 + w * th * inp.next_flight_time.max(0.0));
    let ly_d = m * h * inp.velocity[0];
    let lx_d = -m * h * inp.velocity[1] + sign * m * h * sway;
    // Eqs. 3.31–3.32: CoM relative to the new stance foot right after touchdown.
    let px_plus = (ly_d - ch * ly) / (mhw * sh);
    let py_plus = (lx_d - ch * lx) / (-mhw * sh);
    // Foot = CoM at touchdown − that offset.
    [x[0] - px_plus, x[1] - py_plus]
}

#[cfg(test)]
mod tests {
    use super::super::{FootstepConfig, FootstepInput, PlannerKind};
    use super::*;

    #[test]
    fn closed_form_eq_3_21_matches_integrating_eq_3_19() {
        let (m, h) = (37.0, 0.8);
        let x0 = [0.05, -0.08, 3.0, -2.0];
        // RK4 with a fine step.
        let mut x = x0;
        let dt = 1e-4;
        for _ in 0..4000 {
            let add =
                |a: AlipState, b: AlipState, s: f64| core::array::from_fn(|i| a[i] + s * b[i]);
            let k1 = derivative(x, m, h);
            let k2 = derivative(add(x, k1, dt / 2.0), m, h);
            let k3 = derivative(add(x, k2, dt / 2.0), m, h);
            let k4 = derivative(add(x, k3, dt), m, h);
            x = core::array::from_fn(|i| {
                x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            });
        }
        let y = propagate(x0, m, h, 0.4);
        for i in 0..4 {
            assert!(
                (x[i] - y[i]).abs() < 1e-9 * (1.0 + y[i].abs()),
                "{i}: {} vs {}",
                x[i],
                y[i]
            );
        }
    }

    fn input(swing_foot: usize) -> FootstepInput {
        FootstepInput {
            swing_foot,
            stance: [0.0; 3],
            com: [0.0, 0.0, 0.8],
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
            velocity: [0.0; 2],
        }
    }

    /// The planned step, then the ALIP through the next step: the planner's promise.
    fn end_of_next_step(inp: &FootstepInput, com: [f64; 2], vel: [f64; 2]) -> AlipState {
        let c = FootstepConfig {
            planner: PlannerKind::Alip,
            include_centroidal_momentum: false,
            ..FootstepConfig::default()
        };
        let (m, h) = (inp.mass, inp.height);
        let f = footstep(&c, inp, com, vel, [0.0; 2]);
        let lx = -m * h * vel[1];
        let ly = m * h * vel[0];
        let x = propagate([com[0], com[1], lx, ly], m, h, inp.time_to_touchdown);
        let x_plus = [x[0] - f[0], x[1] - f[1], x[2], x[3]];
        propagate(x_plus, m, h, inp.next_step_time)
    }

    #[test]
    fn the_step_reaches_the_desired_momentum_at_the_end_of_the_next_step() {
        let (m, h) = (37.0, 0.8);
        for swing in 0..2 {
            for (com, vel, vd, t) in [
                ([0.0, 0.1], [0.0, -0.2], [0.0, 0.0], 0.2),
                ([0.05, -0.1], [0.4, 0.3], [0.5, 0.0], 0.1),
                ([-0.02, 0.0], [-0.3, 0.0], [-0.2, 0.1], 0.3),
            ] {
                let mut inp = input(swing);
                inp.velocity = vd;
                inp.time_to_touchdown = t;
                let end = end_of_next_step(&inp, com, vel);
                let w = (GRAVITY / h).sqrt();
                let (ch, sh) = ((w * 0.4f64).cosh(), (w * 0.4f64).sinh());
                let sign = if swing == 1 { -1.0 } else { 1.0 };
                let lx_d = -m * h * vd[1] + sign * 0.5 * m * h * 0.2 * w * sh / (1.0 + ch);
                assert!((end[3] - m * h * vd[0]).abs() < 1e-9, "L_y {}", end[3]);
                assert!((end[2] - lx_d).abs() < 1e-9, "L_x {}", end[2]);
            }
        }
    }

    #[test]
    fn in_place_gait_is_periodic_with_the_step_width() {
        // Walking in place from the symmetric state the planner aims for, the feet land
        // W apart and the state repeats mirrored.
        let (m, h) = (37.0, 0.8);
        let c = FootstepConfig {
            planner: PlannerKind::Alip,
            include_centroidal_momentum: false,
            ..FootstepConfig::default()
        };
        // Start: stance right (swing left), CoM at +W/2 relative to the right foot, moving
        // left as much as the periodic orbit needs.
        let mut x: AlipState = [0.0, 0.1, 0.0, 0.0];
        let mut swing = 0;
        let mut feet = vec![];
        for _ in 0..12 {
            let mut inp = input(swing);
            inp.time_to_touchdown = 0.4;
            let f = footstep(
                &c,
                &inp,
                [x[0], x[1]],
                [x[3] / (m * h), -x[2] / (m * h)],
                [0.0; 2],
            );
            feet.push(f);
            let xe = propagate(x, m, h, 0.4);
            x = [xe[0] - f[0], xe[1] - f[1], xe[2], xe[3]];
            swing = 1 - swing;
        }
        // After the transient the lateral step is ±W with no forward drift.
        for f in &feet[6..] {
            assert!((f[1].abs() - 0.2).abs() < 1e-3, "{f:?}");
            assert!(f[0].abs() < 1e-9);
        }
    }

    #[test]
    fn running_gait_is_periodic_with_the_step_width_and_speed() {
        // Stance 0.16 s then flight 0.12 s (T = 0.4, LOP = 0.7): planned at each touchdown
        // for the next, the feet land W apart, the stride settles, and the speed at every
        // lift-off is the commanded one.
        let (m, h, ts, tf) = (37.0, 0.8, 0.16, 0.12);
        let c = FootstepConfig {
            planner: PlannerKind::Alip,
            include_centroidal_momentum: false,
            ..FootstepConfig::default()
        };
        for vd in [0.0, 1.0] {
            let mut x: AlipState = [0.0, 0.05, 0.0, 0.0];
            let mut swing = 0;
            let mut feet = vec![];
            let mut lift_off_speed = vec![];
            for _ in 0..16 {
                let mut inp = input(swing);
                inp.velocity = [vd, 0.0];
                inp.time_to_touchdown = ts + tf;
                inp.flight_before_touchdown = tf;
                inp.next_step_time = ts;
                inp.next_flight_time = tf;
                let f = footstep(
                    &c,
                    &inp,
                    [x[0], x[1]],
                    [x[3] / (m * h), -x[2] / (m * h)],
                    [0.0; 2],
                );
                feet.push(f);
                // Stance, then flight at constant velocity, then the new foot.
                let mut xe = propagate_in(x, m, h, ts, GRAVITY * (ts + tf) / ts);
                lift_off_speed.push(xe[3] / (m * h));
                xe[0] += xe[3] / (m * h) * tf;
                xe[1] -= xe[2] / (m * h) * tf;
                x = [xe[0] - f[0], xe[1] - f[1], xe[2], xe[3]];
                swing = 1 - swing;
            }
            for f in &feet[8..] {
                assert!((f[1].abs() - 0.2).abs() < 1e-3, "{vd}: {f:?}");
                assert!((f[0] - feet[15][0]).abs() < 1e-6, "{vd}: {f:?}");
            }
            for s in &lift_off_speed[8..] {
                assert!((s - vd).abs() < 1e-6, "{vd}: {s}");
            }
            // A step covers the flight at that speed plus a stance that is slower mid-way.
            let step = feet[15][0];
            assert!(
                step <= vd * (ts + tf) + 1e-9 && step >= 0.95 * vd * (ts + tf),
                "{step}"
            );
        }
    }
}
