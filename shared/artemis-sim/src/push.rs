//! Pushes: an external force at a named body for a duration of sim time, requested
//! with [`SimPush`] on `artemis/sim_push` by tests, tools or the operator.
//!
//! A valid push starts on the next physics step and lasts `round(duration_s / timestep)` steps
//! (at least one), counted in sim ticks, so lockstep runs are deterministic. Then the force is
//! cleared. A new push replaces the active one. Invalid pushes (unknown body, bad name,
//! non-finite or too large force, bad duration) are counted, reported on stderr the first time
//! each kind occurs, and never applied. Nothing here allocates or panics.

use artemis_msgs::{InvalidPush, SimPush};

use crate::engine::MujocoSim;

/// Why a push was not applied.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PushError {
    /// Name, force or duration out of the contract's limits.
    #[error(transparent)]
    Invalid(#[from] InvalidPush),
    /// The name is valid text but no MJCF body has it.
    #[error("push body not found in the MJCF")]
    UnknownBody,
}

/// The push being applied.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActivePush {
    /// MuJoCo body id.
    pub body: usize,
    /// Force, world frame, N.
    pub force: [f64; 3],
    /// Physics steps still to apply it for.
    pub remaining_steps: u64,
}

/// Push state and counters.
#[derive(Debug, Default)]
pub struct Pusher {
    active: Option<ActivePush>,
    /// Pushes accepted.
    pub accepted: u64,
    /// Pushes refused for their name, force or duration.
    pub rejected: u64,
    /// Pushes refused because the body does not exist.
    pub unknown_body: u64,
}

impl Pusher {
    /// Validates `p` and, if valid, sets its force on the sim from the next step on.
    pub fn offer(&mut self, sim: &mut MujocoSim, p: &SimPush) -> Result<(), PushError> {
        let r = self.validate(sim, p);
        match r {
            Ok(body) => {
                if let Some(old) = self.active.take() {
                    sim.set_body_force(old.body, [0.0; 3]);
                }
                let steps = (p.duration_s / sim.timestep()).round().max(1.0) as u64;
                sim.set_body_force(body, p.force);
                self.active = Some(ActivePush {
                    body,
                    force: p.force,
                    remaining_steps: steps,
                });
                self.accepted += 1;
                Ok(())
            }
            Err(e) => {
                let first = match e {
                    PushError::UnknownBody => {
                        self.unknown_body += 1;
                        self.unknown_body == 1
                    }
                    PushError::Invalid(_) => {
                        self.rejected += 1;
                        self.rejected == 1
                    }
                };
                if first {
                    eprintln!(
                        "sim: refusing push (body {:?}, force {:?} N, {} s): {e} \
                         (further refusals of this kind are only counted)",
                        artemis_msgs::read_fixed_str(&p.body),
                        p.force,
                        p.duration_s
                    );
                }
                Err(e)
            }
        }
    }

    fn validate(&self, sim: &MujocoSim, p: &SimPush) -> Result<usize, PushError> {
        p.check()?;
        let name = p.body_name()?;
        sim.body_index(name).ok_or(PushError::UnknownBody)
    }

    /// Call after each physics step: counts the step and clears the force when it is done.
    pub fn after_step(&mut self, sim: &mut MujocoSim) {
        if let Some(a) = &mut self.active {
            a.remaining_steps = a.remaining_steps.saturating_sub(1);
            if a.remaining_steps == 0 {
                sim.set_body_force(a.body, [0.0; 3]);
                self.active = None;
            }
        }
    }

    /// Ends the active push at once (a sim reset).
    pub fn cancel(&mut self, sim: &mut MujocoSim) {
        if let Some(a) = self.active.take() {
            sim.set_body_force(a.body, [0.0; 3]);
        }
    }

    /// The push being applied, if any.
    pub fn active(&self) -> Option<ActivePush> {
        self.active
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::mini_robot_mjcf;

    fn sim() -> MujocoSim {
        MujocoSim::from_xml_string(&mini_robot_mjcf()).unwrap()
    }

    fn base_x(sim: &MujocoSim) -> ([f64; 3], [f64; 3]) {
        let mut gt = artemis_msgs::SimGroundTruth::default();
        sim.fill_ground_truth(&mut gt);
        (gt.base_position, gt.base_lin_vel)
    }

    #[test]
    fn push_moves_the_base_in_the_force_direction_and_stops_after_its_duration() {
        let mut s = sim();
        let mut p = Pusher::default();
        // Land first, so only the push moves it sideways.
        for _ in 0..500 {
            s.step_torque(&[0.0; artemis_msgs::N_JOINTS]);
            p.after_step(&mut s);
        }
        let (x0, _) = base_x(&s);
        let body = s.body_index("body").unwrap();
        // 20 kg box on low-friction spheres would slide; push sideways (+y) hard enough.
        p.offer(&mut s, &SimPush::new("body", [0.0, 400.0, 0.0], 0.1))
            .unwrap();
        assert_eq!(p.active().unwrap().remaining_steps, 100);
        for k in 0..100 {
            assert_eq!(s.body_force(body), [0.0, 400.0, 0.0], "step {k}");
            s.step_torque(&[0.0; artemis_msgs::N_JOINTS]);
            p.after_step(&mut s);
        }
        assert_eq!(p.active(), None);
        assert_eq!(s.body_force(body), [0.0; 3]);
        let (x1, v1) = base_x(&s);
        assert!(x1[1] - x0[1] > 0.005, "moved {} m", x1[1] - x0[1]);
        assert!(v1[1] > 0.05, "vy {}", v1[1]);
        assert!((x1[0] - x0[0]).abs() < 0.2 * (x1[1] - x0[1]));
        // After the push, friction stops the slide: the base comes to rest again.
        for _ in 0..1000 {
            s.step_torque(&[0.0; artemis_msgs::N_JOINTS]);
            p.after_step(&mut s);
        }
        let (_, v2) = base_x(&s);
        assert!(v2[1].abs() < 0.01, "still sliding at {} m/s", v2[1]);
        assert_eq!(p.accepted, 1);
    }

    #[test]
    fn invalid_pushes_are_counted_and_never_applied() {
        let mut s = sim();
        let mut p = Pusher::default();
        let body = s.body_index("body").unwrap();
        assert_eq!(
            p.offer(&mut s, &SimPush::new("no_such_body", [10.0, 0.0, 0.0], 0.1)),
            Err(PushError::UnknownBody)
        );
        assert_eq!(
            p.offer(&mut s, &SimPush::new("no_such_body", [10.0, 0.0, 0.0], 0.1)),
            Err(PushError::UnknownBody)
        );
        assert_eq!(p.unknown_body, 2);
        let bad = [
            SimPush::new("body", [f64::NAN, 0.0, 0.0], 0.1),
            SimPush::new("body", [1e6, 0.0, 0.0], 0.1),
            SimPush::new("body", [10.0, 0.0, 0.0], f64::INFINITY),
            SimPush::new("body", [10.0, 0.0, 0.0], -0.1),
            SimPush::new("", [10.0, 0.0, 0.0], 0.1),
            SimPush {
                body: [0xff; 32],
                ..SimPush::new("body", [10.0, 0.0, 0.0], 0.1)
            },
        ];
        for b in &bad {
            assert!(
                matches!(p.offer(&mut s, b), Err(PushError::Invalid(_))),
                "{b:?}"
            );
        }
        assert_eq!(p.rejected, bad.len() as u64);
        assert_eq!(p.accepted, 0);
        assert_eq!(p.active(), None);
        assert_eq!(s.body_force(body), [0.0; 3]);
        // The world body is not a push target.
        assert_eq!(s.body_index("world"), None);
    }

    #[test]
    fn a_new_push_replaces_the_active_one_and_a_short_one_lasts_one_step() {
        let mut s = sim();
        let mut p = Pusher::default();
        let base = s.body_index("body").unwrap();
        let link_name = artemis_joints::JOINT_NAMES[0].to_owned() + "_link";
        let link = s.body_index(&link_name).unwrap();
        p.offer(&mut s, &SimPush::new("body", [5.0, 0.0, 0.0], 1.0))
            .unwrap();
        p.offer(&mut s, &SimPush::new(&link_name, [0.0, 0.0, 7.0], 1e-6))
            .unwrap();
        assert_eq!(s.body_force(base), [0.0; 3]);
        assert_eq!(s.body_force(link), [0.0, 0.0, 7.0]);
        assert_eq!(p.active().unwrap().remaining_steps, 1);
        s.step_torque(&[0.0; artemis_msgs::N_JOINTS]);
        p.after_step(&mut s);
        assert_eq!(s.body_force(link), [0.0; 3]);
        assert_eq!(p.active(), None);
    }
}
