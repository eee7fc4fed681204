//! BALANCE (Sections 3.2.6, 4.2): both feet down, the whole-body controller holds the CoM
//! over the support and the body at the operator's orientation and height, while the arms and
//! head regulate angular momentum and posture.
//!
//! Runs in the 500 Hz step ([`crate::Planner`]) on the state estimate. Its output is the WBC's
//! torque as feed-forward, plus `q_des`, `q̇_des` integrated from the WBC's `q̈` so that the
//! joint PD only corrects what the model misses (Section 4.3.1.2).

use artemis_estimation::StateEstimate;
use artemis_estimation::lie::{quat_xyzw_to_matrix, roll_pitch_yaw};
use artemis_joints::N_JOINTS;
use artemis_model::Model;
use artemis_model::spatial::{Vec3, rpy_to_matrix};
use artemis_msgs::CommandMode;
use artemis_wbc::{Ref3, SolveInfo, Wbc, WbcInput, WbcSolution};

use crate::config::BalanceConfig;
use crate::reference::{Generalized, JointReferences};
use crate::{JointCommandOut, PlanInput};

/// What one BALANCE step reports besides the command.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BalanceReport {
    /// CoM target, world.
    pub com_target: [f64; 3],
    /// Estimated CoM, world.
    pub com: [f64; 3],
    /// Solver outcome of this step (`None` if the WBC failed).
    pub info: Option<SolveInfo>,
}

/// BALANCE's state between steps.
#[derive(Debug)]
pub struct Balance {
    wbc: Wbc,
    config: BalanceConfig,
    active: bool,
    stance_points: [Vec3; 4],
    support_center: Vec3,
    ground_z: f64,
    /// When BALANCE was entered [s].
    entered: f64,
    heading: f64,
    height: f64,
    /// The CoM target in force: it moves from where the CoM was on entry to over the support
    /// centre, and with height commands, at `com_rate`.
    com_ref: Vec3,
    rpy: [f64; 3],
    refs: JointReferences,
    last_time: f64,
    state: Generalized,
    posture: [f64; N_JOINTS],
    /// Arm and head targets in force: STAND's posture, or WALK's when BALANCE follows WALK or
    /// RUN (see [`Balance::keep_walking_arms`]).
    arms: [f64; N_JOINTS],
    /// The last solution, for status.
    pub last: Option<WbcSolution>,
}

fn rate_limit(x: f64, target: f64, rate: f64, dt: f64) -> f64 {
    x + (target - x).clamp(-rate * dt, rate * dt)
}

impl Balance {
    /// Builds BALANCE with its WBC.
    pub fn new(model: &Model, wbc: Wbc, config: BalanceConfig, posture: [f64; N_JOINTS]) -> Self {
        Balance {
            wbc,
            config,
            active: false,
            stance_points: [Vec3::zeros(); 4],
            support_center: Vec3::zeros(),
            ground_z: 0.0,
            entered: 0.0,
            heading: 0.0,
            height: 0.0,
            com_ref: Vec3::zeros(),
            rpy: [0.0; 3],
            refs: JointReferences::new(model, config.integrator_leak, config.max_tracking_error),
            last_time: 0.0,
            state: Generalized::new(model),
            posture,
            arms: posture,
            last: None,
        }
    }

    /// Leaves BALANCE: the next step starts afresh from the measured state.
    pub fn reset(&mut self) {
        self.active = false;
        self.last = None;
        self.arms = self.posture;
    }

    /// BALANCE after WALK or RUN holds the arms where walking held them (`walk_posture`'s
    /// arms, wider than STAND's) until it is left: the capture steps leave the feet wide or
    /// staggered, and with STAND's arms a thigh came within safety's 1 cm self-collision margin
    /// of a forearm 2.8 s and 3.3 s into BALANCE after a stop from running (2 of about 30
    /// lockstep runs of `runs_in_place_with_flight_phases_then_forward`).
    pub fn keep_walking_arms(&mut self, walk_posture: &[f64; N_JOINTS]) {
        self.arms[10..].copy_from_slice(&walk_posture[10..]);
    }

    /// Holds the support at `points` (flattened per foot) and its centre.
    fn hold_support(&mut self, points: &[Vec3; 4]) {
        self.stance_points = flat_feet(*points);
        self.support_center = self.stance_points.iter().sum::<Vec3>() / 4.0;
        self.ground_z = self.support_center.z;
    }

    /// The whole-body controller.
    pub fn wbc(&self) -> &Wbc {
        &self.wbc
    }

    /// The whole-body controller, mutably (to take its last solve's outcome).
    pub fn wbc_mut(&mut self) -> &mut Wbc {
        &mut self.wbc
    }

    /// Whether BALANCE has been entered since the last reset.
    pub fn active(&self) -> bool {
        self.active
    }

    /// One 500 Hz step on the estimate `est`. BALANCE starts its joint references from the
    /// STAND command in `p` (the command in force when it began), so they do not jump.
    /// Returns the report, as `Err` when the WBC gave no solution (the caller falls back).
    pub fn step(
        &mut self,
        model: &Model,
        p: &PlanInput,
        est: &StateEstimate,
        out: &mut JointCommandOut,
    ) -> Result<BalanceReport, BalanceReport> {
        let (time, q, dq, setpoint) = (p.inputs.time, &p.inputs.q, &p.inputs.dq, &p.setpoint);
        self.state.load(est, q, dq);
        if !self.active {
            // Hold the support as found: stance points where they are, heading as it is,
            // height as it is; the CoM target starts where the CoM is and moves over the
            // support centre.
            self.wbc.update_model(model, &self.state.q, &self.state.v);
            let st = *self.wbc.state();
            self.hold_support(&st.points);
            self.entered = time;
            let rpy = roll_pitch_yaw(&quat_xyzw_to_matrix(est.base_quat));
            self.heading = rpy[2];
            self.height = st.com.z - self.ground_z;
            self.com_ref = st.com;
            self.rpy = [rpy[0], rpy[1], 0.0];
            // From the measured joints: BALANCE starts after STAND (where they sit on STAND's
            // references) or after WALK (where STAND's posture is far from the stride).
            self.refs.start(q, &[0.0; N_JOINTS]);
            self.last_time = time;
            self.active = true;
        }
        let dt = (time - self.last_time).clamp(0.0, 0.01);
        self.last_time = time;
        if time - self.entered < self.config.foot_settle_time {
            // The feet as measured (last solve's kinematics): a foot still sliding or rocking
            // flat is held where it ends up, not dragged back to where it first touched.
            let points = self.wbc.state().points;
            self.hold_support(&points);
        }
        let c = &self.config;
        self.height = setpoint.com_height.unwrap_or(self.height);
        for k in 0..3 {
            self.rpy[k] = rate_limit(self.rpy[k], setpoint.rpy[k], c.angle_rate, dt);
        }
        let goal = Vec3::new(
            self.support_center.x + c.com_offset[0],
            self.support_center.y + c.com_offset[1],
            self.ground_z + self.height,
        );
        let prev = self.com_ref;
        for k in 0..3 {
            self.com_ref[k] = rate_limit(self.com_ref[k], goal[k], c.com_rate, dt);
        }
        let com_target = self.com_ref;
        let com_vel = if dt > 0.0 {
            (self.com_ref - prev) / dt
        } else {
            Vec3::zeros()
        };
        let body_rotation = rpy_to_matrix([self.rpy[0], self.rpy[1], self.heading + self.rpy[2]]);
        // BALANCE is double support by definition: every point may carry force (the pyramid
        // keeps it unilateral). Dropping a lightly loaded foot on the contact estimate would
        // take away the very support that has to catch a lean toward it.
        let contact = [true; 4];
        let inp = WbcInput {
            q: &self.state.q,
            v: &self.state.v,
            contact,
            com: Ref3 {
                pos: com_target,
                vel: com_vel,
                acc: Vec3::zeros(),
            },
            body_rotation,
            body_angular: (Vec3::zeros(), Vec3::zeros()),
            stance_points: self.stance_points,
            swing: [None, None],
            arm_posture: core::array::from_fn(|i| self.arms[10 + i]),
            head_posture: [self.arms[18], self.arms[19]],
        };
        let result = self.wbc.solve(model, &inp);
        let st = self.wbc.state();
        let mut report = BalanceReport {
            com_target: com_target.into(),
            com: st.com.into(),
            info: None,
        };
        let sol = match result {
            Ok(s) => s,
            Err(_) => {
                self.last = None;
                return Err(report);
            }
        };
        report.info = Some(sol.info);
        self.last = Some(sol);
        self.refs.integrate(&sol.qdd, q, dq, dt);
        out.q_des = self.refs.q_des;
        out.dq_des = self.refs.dq_des;
        out.tau_ff = sol.tau;
        out.kp = c.kp;
        out.kd = c.kd;
        out.mode = CommandMode::Command;
        Ok(report)
    }
}

/// Puts foot `f`'s toe and heel points (`2f`, `2f + 1`) on the ground under the lower one and
/// returns that height. A foot that landed heel or toe first is held flat, not pitched: held
/// pitched, its raised end would never bear the force the WBC plans on it.
pub(crate) fn flatten_foot(points: &mut [Vec3; 4], f: usize) -> f64 {
    let z = points[2 * f].z.min(points[2 * f + 1].z);
    points[2 * f].z = z;
    points[2 * f + 1].z = z;
    z
}

/// Both feet flattened, as WALK holds each foot at touchdown. BALANCE after a stop starts on
/// the touchdown of the last step, often a foot that landed heel or toe first; held pitched,
/// the real support would be a triangle whose diagonal runs through the support centre, the
/// CoM target.
fn flat_feet(mut points: [Vec3; 4]) -> [Vec3; 4] {
    for f in 0..2 {
        flatten_foot(&mut points, f);
    }
    points
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ControllerConfig;
    use std::path::Path;

    #[test]
    fn a_pitched_foot_is_held_flat_under_its_lower_end() {
        // Left foot landed heel first (toe 2 cm up), right foot toe first (heel 1 cm up).
        let p = [
            Vec3::new(0.1, 0.1, 0.02),
            Vec3::new(-0.1, 0.1, 0.0),
            Vec3::new(0.15, -0.1, 0.005),
            Vec3::new(-0.05, -0.1, 0.015),
        ];
        let f = flat_feet(p);
        for (k, z) in [0.0, 0.0, 0.005, 0.005].into_iter().enumerate() {
            assert_eq!(f[k].z, z, "point {k}");
            assert_eq!((f[k].x, f[k].y), (p[k].x, p[k].y), "point {k}");
        }
    }

    #[test]
    fn balance_after_stepping_keeps_the_walking_arms_until_it_is_left() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let c = ControllerConfig::from_file(root.join("config/controller.toml")).unwrap();
        let model = artemis_model::load_default().unwrap();
        let wbc = Wbc::new(&model, c.balance.wbc, c.balance.solver).unwrap();
        let mut b = Balance::new(&model, wbc, c.balance, c.stand_posture);
        assert_eq!(b.arms, c.stand_posture);
        // The shipped WALK posture holds the arms wider than STAND's, or this tests nothing.
        assert_ne!(c.walk.posture[10..], c.stand_posture[10..]);
        b.keep_walking_arms(&c.walk.posture);
        assert_eq!(b.arms[10..], c.walk.posture[10..]);
        // The legs are BALANCE's own business (its stance), not the posture's.
        assert_eq!(b.arms[..10], c.stand_posture[..10]);
        b.reset();
        assert_eq!(b.arms, c.stand_posture);
    }
}
