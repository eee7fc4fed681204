//! CoM height trajectory (Pseudocode 4, step 6; Section 3.2.4, Eqs. 3.33–3.41).
//!
//! Only the vertical CoM is planned. In flight the reference is ballistic (Eqs. 3.33–3.34). On
//! the ground it is the convex arc of Eqs. 3.38–3.41 that leaves the ground, at the next
//! lift-off, at the nominal height with the upward velocity `v_nom = g·t_air/2` (Eq. 3.37) the
//! planned flight needs. At a lift-off percentage of 1 there is no flight, `v_nom = 0`, and the
//! arc collapses to a constant height (Figure 3.16).
//!
//! Eq. 3.35 as printed reads `t_air = 1 − s_LO`; with Eq. 3.6 it is `T_swing·(1 − s_LO)`.

use crate::GRAVITY;

/// A planned vertical CoM state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ComHeight {
    /// Height, world z, m.
    pub z: f64,
    /// Vertical velocity, m/s.
    pub vz: f64,
    /// Vertical acceleration, m/s².
    pub az: f64,
}

/// The nominal timings of Eqs. 3.35–3.37: `(t_air, t_ground, v_nom)`.
pub fn nominal(swing_time: f64, lift_off_percentage: f64) -> (f64, f64, f64) {
    let t_air = swing_time * (1.0 - lift_off_percentage).max(0.0);
    let t_ground = (lift_off_percentage * swing_time - t_air).max(1e-3);
    (t_air, t_ground, GRAVITY * t_air / 2.0)
}

/// The CoM height planner.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ComHeightPlanner {
    flight: Option<ComHeight>,
}

impl ComHeightPlanner {
    /// A planner on the ground.
    pub fn new() -> Self {
        ComHeightPlanner::default()
    }

    /// One step of length `dt`. `nominal_z`: the nominal height (world); `airborne`: no foot
    /// is desired in contact; `swing_phase`: the phase of the foot in the air when one foot
    /// is down (0 when both are down).
    pub fn step(
        &mut self,
        nominal_z: f64,
        swing_time: f64,
        lift_off_percentage: f64,
        airborne: bool,
        swing_phase: f64,
        dt: f64,
    ) -> ComHeight {
        let (_, t_ground, v_nom) = nominal(swing_time, lift_off_percentage);
        if airborne {
            // Eqs. 3.33–3.34 from the lift-off state.
            let s = self.flight.get_or_insert(ComHeight {
                z: nominal_z,
                vz: v_nom,
                az: -GRAVITY,
            });
            s.z += s.vz * dt;
            s.vz -= GRAVITY * dt;
            s.az = -GRAVITY;
            return *s;
        }
        self.flight = None;
        // Eqs. 3.38–3.39: time to the next lift-off.
        let s_next = (lift_off_percentage - swing_phase).max(0.0);
        let t_next = (swing_time * s_next).min(t_ground);
        // Eqs. 3.40–3.41.
        let k = v_nom / t_ground;
        ComHeight {
            z: nominal_z + k * t_next * (t_next - t_ground),
            vz: 2.0 * k * (t_ground / 2.0 - t_next),
            az: 2.0 * k,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lift_off_percentage_one_is_constant_height() {
        let mut p = ComHeightPlanner::new();
        for k in 0..100 {
            let h = p.step(0.8, 0.45, 1.0, false, k as f64 / 100.0, 0.002);
            assert_eq!((h.z, h.vz, h.az), (0.8, 0.0, 0.0));
        }
    }

    #[test]
    fn stance_arc_and_flight_are_consistent_figures_3_12_to_3_14() {
        let (t, lop, dt) = (0.4, 0.7, 1e-4);
        let (t_air, t_ground, v_nom) = nominal(t, lop);
        assert!((t_air - 0.12).abs() < 1e-12 && (t_ground - 0.16).abs() < 1e-12);
        let mut p = ComHeightPlanner::new();
        // Ground phase: the other foot's swing phase runs from LOP − t_ground/T to LOP.
        let s0 = lop - t_ground / t;
        let n = (t_ground / dt).round() as usize;
        let mut prev = p.step(0.8, t, lop, false, s0, dt);
        assert!((prev.z - 0.8).abs() < 1e-12 && (prev.vz + v_nom).abs() < 1e-12);
        let mut lowest = prev.z;
        for k in 1..=n {
            let h = p.step(0.8, t, lop, false, s0 + k as f64 * dt / t, dt);
            // Velocity is the derivative of position.
            let fd = (h.z - prev.z) / dt;
            assert!((fd - 0.5 * (h.vz + prev.vz)).abs() < 1e-6);
            lowest = lowest.min(h.z);
            prev = h;
        }
        // Symmetric convex arc: back at nominal height, leaving upward at v_nom.
        assert!((prev.z - 0.8).abs() < 1e-9 && (prev.vz - v_nom).abs() < 1e-9);
        assert!((lowest - (0.8 - v_nom * t_ground / 4.0)).abs() < 1e-6);
        // Flight: ballistic from there, back at nominal height after t_air.
        let m = (t_air / dt).round() as usize;
        let mut h = prev;
        for _ in 0..m {
            h = p.step(0.8, t, lop, true, 0.0, dt);
        }
        assert!((h.z - 0.8).abs() < 1e-3, "{}", h.z);
        assert!((h.vz + v_nom).abs() < 1e-3);
    }
}
