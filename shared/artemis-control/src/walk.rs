//! WALK (Sections 3.2.2–3.2.6, 4.3.1): Pseudocode 4 on the state estimate, one step per
//! 500 Hz tick, ending in the whole-body controller with the Walking column of Tables 4.2–4.3.
//!
//! Phases:
//! - **shift**: both feet down, the CoM moves part of the way toward the first stance foot
//!   (`start_shift`) so the first single support does not begin with the CoM a full
//!   half-width away from its only support;
//! - **stepping**: the gait scheduler alternates the feet (`LOP = 1`: always one foot down),
//!   the footstep planner re-plans the swing foot's touchdown every step and the swing QPs
//!   bend the trajectory toward it;
//! - **stopping**: on a BALANCE or STAND request the velocity command slews to zero; once slow,
//!   the next swing is the last one and lands beyond the capture point;
//! - **stopped**: both feet down; the controller hands back to BALANCE.
//!
//! The controller is blind. The ground height is the stance foot's estimated height at its
//! touchdown, and the CoM height follows it at `height_rate`. Each footstep is planned at the
//! lowest recent foothold, so an obstacle shows up as an early touchdown: the double
//! support that follows keeps the sideways sway going (`early_touchdown_com_weight`). A
//! mid-sole landing on an edge, which neither force sensor feels, is found from the residual
//! and the swing tracking (`blocked_touchdown_*`).

use artemis_estimation::StateEstimate;
use artemis_estimation::lie::{quat_xyzw_to_matrix, roll_pitch_yaw};
use artemis_joints::N_JOINTS;
use artemis_locomotion::com_height::ComHeightPlanner;
use artemis_locomotion::commands::{CommandFilter, RawCommand};
use artemis_locomotion::footstep::{Footstep, FootstepInput, FootstepPlanner};
use artemis_locomotion::gait::{GaitEvent, GaitScheduler};
use artemis_locomotion::swing::SwingTrajectory;
use artemis_model::Model;
use artemis_model::spatial::{Vec3, rpy_to_matrix};
use artemis_msgs::{CommandMode, FsmState};
use artemis_wbc::{Ref3, SolveInfo, SwingRef, Wbc, WbcInput, WbcParams, WbcSolution};

use crate::config::{RunConfig, WalkConfig};
use crate::reference::{Generalized, JointReferences};
use crate::stand::min_jerk;
use crate::{JointCommandOut, PlanInput};

/// Touchdowns remembered for the footstep height (two strides): blind, the floor is taken as
/// no higher than the lowest recent foothold.
const FOOTHOLD_MEMORY: usize = 4;

/// Where WALK is (`ControllerStatus::walk_phase` carries it as its discriminant).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum WalkPhase {
    /// Not entered.
    #[default]
    Idle,
    /// Weight shift before the first lift-off.
    Shift,
    /// Stepping.
    Stepping,
    /// The last swing is under way.
    Stopping,
    /// Both feet down after a stop: BALANCE may take over.
    Stopped,
}

/// What one WALK step reports besides the command.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WalkReport {
    /// Phase after this step.
    pub phase: WalkPhase,
    /// CoM target, world (x-y: the estimate while stepping, where the task has no gain).
    pub com_target: [f64; 3],
    /// Estimated CoM, world.
    pub com: [f64; 3],
    /// Solver outcome (`None` if the WBC failed).
    pub info: Option<SolveInfo>,
    /// Desired contact `[left, right]`.
    pub desired_contact: [bool; 2],
    /// Swing phase `[left, right]` (`None` in stance).
    pub swing_phase: [Option<f64>; 2],
    /// The footstep of the swinging foot, world.
    pub footstep: Option<[f64; 3]>,
    /// Filtered velocity command `[vx, vy, yaw_rate]`, heading frame.
    pub velocity: [f64; 3],
    /// Swing QP solve time of this step, s.
    pub swing_solve_time: f64,
    /// Lift-off percentage in force (1 walking; below 1 the gait has flights, Eq. 3.6).
    pub lift_off_percentage: f64,
    /// Swing time of the swings being started, s.
    pub swing_time: f64,
    /// RUN's settings are in force (the Running column, RUN's footstep planner, swing time and
    /// velocity correction): in RUN, and in WALK after RUN until the gait stops.
    pub running_set: bool,
}

/// Whether the capture point `c + ċ/ω` lies inside the support polygon of the four contact
/// points, at least `margin` from its edges.
fn capture_point_inside(st: &artemis_wbc::WbcState, _mass: f64, height: f64, margin: f64) -> bool {
    let w = (artemis_locomotion::GRAVITY / height.max(0.1)).sqrt();
    let cp = [st.com.x + st.com_vel.x / w, st.com.y + st.com_vel.y / w];
    let mut pts: [[f64; 2]; 4] = core::array::from_fn(|i| [st.points[i].x, st.points[i].y]);
    // Convex hull of four points (monotone chain), counter-clockwise.
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull = [[0.0; 2]; 8];
    let mut n = 0;
    for pass in 0..2 {
        let start = n;
        for k in 0..4 {
            let p = if pass == 0 { pts[k] } else { pts[3 - k] };
            while n >= start + 2 && cross(hull[n - 2], hull[n - 1], p) <= 0.0 {
                n -= 1;
            }
            hull[n] = p;
            n += 1;
        }
        n -= 1;
    }
    if n < 3 {
        return false;
    }
    (0..n).all(|i| {
        let (a, b) = (hull[i], hull[(i + 1) % n]);
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        len > 0.0 && cross(a, b, cp) / len >= margin
    })
}

/// WALK's state between steps.
#[derive(Debug)]
pub struct Walk {
    wbc: Wbc,
    config: WalkConfig,
    run: RunConfig,
    /// The self-collision pairs the WBC holds in the running set (`run_pairs`).
    run_pairs_held: [bool; artemis_wbc::collision::MAX_PAIRS],
    run_planner: FootstepPlanner,
    /// The lift-off percentage in force, slewed toward RUN's set-point (1 in WALK).
    lift_off: f64,
    /// RUN was asked for since the gait started: RUN's swing time stays in force.
    ran: bool,
    double_support: WbcParams,
    filter: CommandFilter,
    gait: GaitScheduler,
    planner: FootstepPlanner,
    swing: [SwingTrajectory; 2],
    com_height: ComHeightPlanner,
    phase: WalkPhase,
    phase_since: f64,
    first_swing: usize,
    stance_points: [Vec3; 4],
    /// Heights of the last `FOOTHOLD_MEMORY` touchdowns, newest at `foothold_next - 1`.
    footholds: [f64; FOOTHOLD_MEMORY],
    foothold_next: usize,
    ground_z: f64,
    com_ground: f64,
    heading: f64,
    height: f64,
    nominal_height: f64,
    shift_from: Vec3,
    shift_to: Vec3,
    footstep: Option<Footstep>,
    /// Each foot's last planned footstep, world.
    planned: [Option<[f64; 3]>; 2],
    slow_steps: u32,
    /// CoM and time at the last two touchdowns, for the stride-averaged velocity.
    touchdowns: [(Vec3, f64); 2],
    touchdown_count: u32,
    /// Velocity correction from the stride-averaged velocity error, heading frame.
    /// One per gait (`[walking, running]`): each planner configuration leaves its own offset,
    /// so a switch between WALK and RUN does not carry one gait's correction into the other.
    velocity_correction: [[f64; 2]; 2],
    refs: JointReferences,
    last_time: f64,
    state: Generalized,
    posture: [f64; N_JOINTS],
    /// The last solution, for status.
    pub last: Option<WbcSolution>,
}

impl Walk {
    /// Builds WALK with its own WBC. `double_support`: the WBC parameters of the
    /// double-support phases (BALANCE's), `leak`/`max_error`: the joint-reference integrator's.
    pub fn new(
        model: &Model,
        wbc: Wbc,
        (config, run): (WalkConfig, RunConfig),
        double_support: WbcParams,
        posture: [f64; N_JOINTS],
        (integrator_leak, max_tracking_error): (f64, f64),
    ) -> Self {
        Walk {
            wbc,
            config,
            run,
            run_pairs_held: [true; artemis_wbc::collision::MAX_PAIRS],
            run_planner: FootstepPlanner::new(run.footstep),
            lift_off: 1.0,
            ran: false,
            double_support,
            filter: CommandFilter::new(config.commands),
            gait: GaitScheduler::new(config.gait),
            planner: FootstepPlanner::new(config.footstep),
            swing: [
                SwingTrajectory::new(config.swing),
                SwingTrajectory::new(config.swing),
            ],
            com_height: ComHeightPlanner::new(),
            phase: WalkPhase::Idle,
            phase_since: 0.0,
            first_swing: 0,
            stance_points: [Vec3::zeros(); 4],
            footholds: [0.0; FOOTHOLD_MEMORY],
            foothold_next: 0,
            ground_z: 0.0,
            com_ground: 0.0,
            heading: 0.0,
            height: 0.0,
            nominal_height: 0.0,
            shift_from: Vec3::zeros(),
            shift_to: Vec3::zeros(),
            footstep: None,
            planned: [None; 2],
            slow_steps: 0,
            touchdowns: [(Vec3::zeros(), 0.0); 2],
            touchdown_count: 0,
            velocity_correction: [[0.0; 2]; 2],
            refs: JointReferences::new(model, integrator_leak, max_tracking_error),
            last_time: 0.0,
            state: Generalized::new(model),
            posture,
            last: None,
        }
    }

    /// Which self-collision pairs (in `[self_collision] pairs` order) the WBC holds while
    /// running (`run_pairs`); WALK holds them all.
    pub fn set_run_pairs(&mut self, held: &[bool]) {
        for (slot, h) in self.run_pairs_held.iter_mut().zip(held) {
            *slot = *h;
        }
    }

    /// The whole-body controller, mutably (to take its last solve's outcome for the export).
    pub fn wbc_mut(&mut self) -> &mut Wbc {
        &mut self.wbc
    }

    /// Leaves WALK.
    pub fn reset(&mut self) {
        self.phase = WalkPhase::Idle;
        self.last = None;
    }

    /// The phase.
    pub fn phase(&self) -> WalkPhase {
        self.phase
    }

    /// WALK's posture targets (STAND's, with `[walk] posture`'s overrides).
    pub fn posture(&self) -> &[f64; N_JOINTS] {
        &self.posture
    }

    /// Swing phase of each foot for the contact estimator (Eqs. 3.4–3.5).
    pub fn swing_phase(&self) -> [Option<f64>; 2] {
        match self.phase {
            WalkPhase::Stepping | WalkPhase::Stopping => self.gait.swing_phase(),
            _ => [None, None],
        }
    }

    /// The swing reference of foot `f` at `time`.
    fn swing_ref(&self, f: usize, time: f64) -> SwingRef {
        let s = self.swing[f].sample(time);
        SwingRef {
            position: Ref3 {
                pos: s.pos.into(),
                vel: s.vel.into(),
                acc: s.acc.into(),
            },
            yaw: s.yaw,
            yaw_rate: s.yaw_rate,
        }
    }

    /// The height each footstep is planned at: the lowest of the last `FOOTHOLD_MEMORY`
    /// touchdowns and the feet down now. Blind, the ground ahead is unknown; aimed low, a
    /// higher ground only brings the touchdown forward (handled), where aimed at a box top the
    /// foot would still be in the air at the end of the swing on the floor beyond it. With
    /// the feet alone (both on boxes), the swing aimed at a box top, the floor beyond came
    /// late and the robot fell sideways (lockstep, 0.3 m/s).
    fn footstep_height(&self) -> f64 {
        self.stance_points
            .iter()
            .map(|p| p.z)
            .chain(self.footholds)
            .fold(f64::INFINITY, f64::min)
    }

    /// A touchdown the force sensors miss: late in its swing (from `blocked_touchdown_phase`)
    /// the foot is held above its swing reference by more than `blocked_touchdown_height`
    /// while the residual estimator (Eq. 3.1) sees a contact. A foot that lands mid-sole on an
    /// edge loads neither the toe nor the heel sensor, and its swing ran on into the late
    /// extension. The residual alone, late in the swing, also fired in the air (at 0.8 m/s on
    /// flat ground the feet then landed a centimetre early and the gait widened); a foot in
    /// the air follows its reference, a blocked one stays above it.
    fn blocked_swing(
        &self,
        f: usize,
        time: f64,
        st: &artemis_wbc::WbcState,
        est: &StateEstimate,
    ) -> bool {
        let c = &self.config;
        let t = self.gait.timing(f);
        if !(t.swinging && t.swing_phase >= c.blocked_touchdown_phase) {
            return false;
        }
        let above = st.soles[f].z - self.swing[f].sample(time).pos[2];
        let residual =
            est.contact.residual_contact[2 * f] || est.contact.residual_contact[2 * f + 1];
        residual && above > c.blocked_touchdown_height
    }

    fn set_phase(&mut self, phase: WalkPhase, time: f64) {
        self.phase = phase;
        self.phase_since = time;
    }

    fn enter(&mut self, p: &PlanInput, est: &StateEstimate) {
        let st = *self.wbc.state();
        let time = p.inputs.time;
        self.stance_points = st.points;
        self.ground_z = st.points.iter().map(|x| x.z).sum::<f64>() / 4.0;
        self.footholds = [self.ground_z; FOOTHOLD_MEMORY];
        let rpy = roll_pitch_yaw(&quat_xyzw_to_matrix(est.base_quat));
        self.heading = rpy[2];
        self.height = st.com.z - self.ground_z;
        self.com_ground = self.ground_z;
        self.nominal_height = self.height;
        self.filter.reset([rpy[0], rpy[1], 0.0]);
        self.gait = GaitScheduler::new(self.config.gait);
        // Every gait starts walking; RUN's lift-off percentage slews in from there.
        self.lift_off = 1.0;
        self.ran = false;
        self.com_height = ComHeightPlanner::new();
        // Step first with the foot on the side of the commanded sideways velocity (left if
        // none): the CoM then shifts onto the other foot.
        self.first_swing = if p.setpoint.velocity[1] < 0.0 { 1 } else { 0 };
        let stance = 1 - self.first_swing;
        let centre = st.points.iter().sum::<Vec3>() / 4.0;
        let foot = (st.points[2 * stance] + st.points[2 * stance + 1]) / 2.0;
        self.shift_from = st.com;
        self.shift_to = centre + (foot - centre) * self.config.start_shift;
        self.shift_to.z = st.com.z;
        self.footstep = None;
        self.planned = [None; 2];
        self.slow_steps = 0;
        self.touchdown_count = 0;
        self.velocity_correction = [[0.0; 2]; 2];
        self.refs.start(&p.inputs.q, &p.inputs.dq);
        self.last_time = time;
        self.set_phase(WalkPhase::Shift, time);
    }

    /// Once per touchdown: the CoM velocity averaged over the last stride (two steps, so the
    /// lateral sway cancels) against the command, integrated into a bounded correction of
    /// the velocity the footstep planner aims for. The planners' models (ALIP: massless legs,
    /// no ankle torque) leave a steady velocity offset on this robot; this removes it.
    fn stride_feedback(&mut self, com: Vec3, time: f64, cmd: [f64; 2], running: bool) {
        let (old, t_old) = self.touchdowns[0];
        self.touchdowns = [self.touchdowns[1], (com, time)];
        self.touchdown_count += 1;
        let span = time - t_old;
        if self.touchdown_count < 3 || span <= 0.0 {
            return;
        }
        let d = (com - old) / span;
        let (s, c) = self.heading.sin_cos();
        let v = [c * d.x + s * d.y, -s * d.x + c * d.y];
        let g = self.config.stride_velocity_gain;
        let m = self.config.max_velocity_correction;
        let c = &mut self.velocity_correction[usize::from(running)];
        for k in 0..2 {
            c[k] = (c[k] + g * (cmd[k] - v[k])).clamp(-m, m);
        }
    }

    /// One 500 Hz step on the estimate `est` (`p.walk_stop`: BALANCE or STAND was asked
    /// for). Returns the report, as `Err` when the WBC gave no solution (the caller falls
    /// back); the report is the same size either way, so it is not boxed.
    #[allow(clippy::result_large_err)]
    pub fn step(
        &mut self,
        model: &Model,
        p: &PlanInput,
        est: &StateEstimate,
        out: &mut JointCommandOut,
    ) -> Result<WalkReport, WalkReport> {
        let (time, q, dq, sp) = (p.inputs.time, &p.inputs.q, &p.inputs.dq, &p.setpoint);
        self.state.load(est, q, dq);
        // Step 1 (the estimate) is done; the model quantities at it.
        self.wbc.update_model(model, &self.state.q, &self.state.v);
        let st = *self.wbc.state();
        if self.phase == WalkPhase::Idle {
            self.enter(p, est);
        }
        let dt = (time - self.last_time).clamp(0.0, 0.01);
        self.last_time = time;
        let c = self.config;

        // Step 2: operator commands.
        let stop = p.walk_stop;
        let raw = RawCommand {
            velocity: if stop { [0.0; 3] } else { sp.velocity },
            rpy: sp.rpy,
            age: p.operator_age,
        };
        let cmd = self.filter.step(&raw, dt);
        let stepping = matches!(self.phase, WalkPhase::Stepping | WalkPhase::Stopping);
        if stepping {
            self.heading += cmd.yaw_rate * dt;
        }
        let target_height = sp.com_height.unwrap_or(self.height);
        self.nominal_height +=
            (target_height - self.nominal_height).clamp(-c.height_rate * dt, c.height_rate * dt);

        // Steps 3–4: desired contact and gait bookkeeping.
        match self.phase {
            WalkPhase::Shift if time - self.phase_since >= c.start_shift_time => {
                if stop {
                    self.set_phase(WalkPhase::Stopped, time);
                } else {
                    self.gait.start(time, self.first_swing);
                    self.set_phase(WalkPhase::Stepping, time);
                }
            }
            WalkPhase::Stopped if !stop => {
                // Asked to walk again before BALANCE took over.
                self.phase = WalkPhase::Idle;
                self.enter(p, est);
            }
            _ => {}
        }
        // RUN: the operator's lift-off percentage, slewed (Section 4.3.2: the walk–run
        // continuum); WALK, and any stop, return it to 1.
        let running = p.state == FsmState::Run;
        let lop_target = if running && !stop {
            sp.lift_off_percentage
        } else {
            1.0
        };
        let r = self.run.lift_off_rate * dt;
        self.lift_off += (lop_target - self.lift_off).clamp(-r, r);
        self.gait.set_lift_off_percentage(self.lift_off);
        // RUN's swing time from the run request on, and kept back in WALK until the gait
        // stops: going back to WALK's longer swings on the way out of RUN made the first
        // walking strides irregular (in-process: a fall within 3 s in 4 of 4 RUN -> WALK
        // switches, in place and at 0.5 m/s).
        self.ran |= running;
        self.gait.set_swing_time(if self.ran {
            self.run.swing_time
        } else {
            c.gait.swing_time_at(cmd.velocity[0].hypot(cmd.velocity[1]))
        });
        // The Running column, RUN's footstep planner and its velocity correction apply from the
        // run request until the gait stops, and while the gait has flights: back in WALK the
        // stance arcs of the slewing lift-off percentage still need the running CoM height
        // gains (with the Walking column there the CoM sank 9 cm and the knee bent to 1.6 rad).
        // Switching back to the walking set when the lift-off percentage reached 1 jolted the
        // gait (in-process, RUN -> WALK at 0.5 m/s: 1 fall in 10, lateral speed up to
        // 0.8 m/s; kept: none in 10, at most 0.46 m/s). A stop hands back once the flights
        // end: the capture steps are tuned on the walking set.
        let flight_gait = self.gait.has_flights();
        let running_set = flight_gait || (self.ran && !stop);
        if matches!(self.phase, WalkPhase::Stepping | WalkPhase::Stopping) {
            let mut contact = est.contact.foot_contact;
            // Not with the running settings (RUN, and WALK after RUN): their swing foot lags
            // its reference late in the swing, and the rule then put it down in the air (6
            // flights in 4 s walking after RUN, lockstep).
            if !running_set {
                for (f, down) in contact.iter_mut().enumerate() {
                    *down |= self.blocked_swing(f, time, &st, est);
                }
            }
            // A touchdown and the next lift-off may fall on one step.
            for _ in 0..2 {
                let Some(ev) = self.gait.update(time, contact) else {
                    break;
                };
                match ev {
                    GaitEvent::LiftOff(f) => {
                        let t_swing = self.gait.swing_time();
                        self.swing[f].start(time, t_swing, st.soles[f].into(), self.heading);
                        let slow = cmd.velocity[0].hypot(cmd.velocity[1]) < c.stop_speed;
                        self.slow_steps = if stop && slow { self.slow_steps + 1 } else { 0 };
                        // Step in place a few steps first: the capture steps only stop a gait
                        // that has settled.
                        // Capture steps need a walking gait: a stop from RUN first brings the
                        // lift-off percentage back to 1.
                        if self.slow_steps > c.settle_steps
                            && self.phase == WalkPhase::Stepping
                            && !flight_gait
                        {
                            // From now on every step is a capture step, until one ends with
                            // the capture point inside the double support.
                            self.set_phase(WalkPhase::Stopping, time);
                        }
                    }
                    GaitEvent::Touchdown { foot, .. } => {
                        // Hold the new stance points where they landed (no-slip), on the
                        // ground under the lower one: a foot that lands pitched (heel or toe
                        // first, as after a flight) is flattened onto it, not held pitched.
                        let mut landed = st.points;
                        let z = crate::balance::flatten_foot(&mut landed, foot);
                        for k in [2 * foot, 2 * foot + 1] {
                            self.stance_points[k] = landed[k];
                        }
                        self.ground_z = z;
                        self.footholds[self.foothold_next] = z;
                        self.foothold_next = (self.foothold_next + 1) % FOOTHOLD_MEMORY;
                        self.stride_feedback(st.com, time, cmd.velocity, running_set);
                        if self.phase == WalkPhase::Stopping
                            && capture_point_inside(
                                &st,
                                model.total_mass,
                                self.nominal_height,
                                c.stop_margin / 2.0,
                            )
                        {
                            // Both feet are down and can bring the CoM to rest: stop here.
                            self.gait.stop();
                        }
                    }
                }
            }
            if self.gait.stopped() {
                self.set_phase(WalkPhase::Stopped, time);
            }
        }
        let desired = match self.phase {
            WalkPhase::Stepping | WalkPhase::Stopping => self.gait.desired_contact(),
            _ => [true, true],
        };

        // Step 5: footstep and swing trajectory of the foot in the air.
        let mut swing_ref = [None, None];
        let mut footstep = None;
        let mut swing_solve_time = 0.0;
        let flight_time = self.gait.flight_time();
        for f in 0..2 {
            if desired[f] {
                continue;
            }
            let o = 1 - f;
            let timing = self.gait.timing(f);
            let heading = self.heading + cmd.yaw_rate * timing.remaining_swing;
            if !desired[o] && self.gait.timing(o).remaining_swing < timing.remaining_swing {
                // In flight, and the other foot lands first: this foot lands after that
                // foot's stance and the next flight. It aims at the nominal stride beyond the
                // other's footstep until that foot is down and the plan has a pivot.
                let side = if f == 0 { 1.0 } else { -1.0 };
                let stride = self.gait.stance_time() + flight_time;
                let base = self.planned[o].map_or(st.soles[f], |p| p.into());
                let d = artemis_locomotion::footstep::rot2(
                    heading,
                    [cmd.velocity[0] * stride, side * c.footstep.step_width],
                );
                let target = [base[0] + d[0], base[1] + d[1], self.footstep_height()];
                let _ = self.swing[f].update(time, target, heading);
                swing_solve_time += self.swing[f].last_solve_time;
                swing_ref[f] = Some(self.swing_ref(f, time));
                continue;
            }
            let stance_sole = (self.stance_points[2 * o] + self.stance_points[2 * o + 1]) / 2.0;
            // Running: the part of the swing left after the stance foot lifts off.
            let flight_before_touchdown = if flight_gait {
                (timing.remaining_swing - self.gait.time_to_lift_off(o)).max(0.0)
            } else {
                0.0
            };
            let inp = FootstepInput {
                swing_foot: f,
                stance: [stance_sole.x, stance_sole.y, self.ground_z],
                com: st.com.into(),
                com_vel: st.com_vel.into(),
                angular_momentum: st.angular_momentum.into(),
                mass: model.total_mass,
                height: self.nominal_height,
                time_to_touchdown: timing.remaining_swing,
                flight_before_touchdown,
                next_flight_time: flight_time,
                next_step_time: self.gait.stance_time().max(1e-3),
                stance_time: self.gait.stance_time().max(1e-3),
                heading,
                velocity: [
                    cmd.velocity[0] + self.velocity_correction[usize::from(running_set)][0],
                    cmd.velocity[1] + self.velocity_correction[usize::from(running_set)][1],
                ],
            };
            let planner = if running_set {
                &self.run_planner
            } else {
                &self.planner
            };
            let mut fs = if self.phase == WalkPhase::Stopping {
                planner.plan_capture(&inp, c.stop_margin)
            } else {
                planner.plan(&inp)
            };
            fs.position[2] = self.footstep_height();
            let a = &c.step_time_adaptation;
            // `running_set` covers gaits with flights too.
            if a.enabled
                && !running_set
                && fs.held_inward(f) > a.inward
                && timing.swing_phase >= a.min_phase
                && timing.remaining_swing > a.remaining
            {
                self.gait.end_swing_at(f, time + a.remaining);
                self.swing[f].end_at(time + a.remaining);
            }
            // On a solver failure the previous trajectory is kept.
            let _ = self.swing[f].update(time, fs.position, fs.yaw);
            swing_solve_time += self.swing[f].last_solve_time;
            swing_ref[f] = Some(self.swing_ref(f, time));
            footstep = Some(fs.position);
            self.planned[f] = Some(fs.position);
            self.footstep = Some(fs);
        }

        // The CoM height follows the ground under the stance foot at `height_rate`: raised by
        // a whole box height in one tick, the CoM lifted the other foot off the floor.
        let r = c.height_rate * dt;
        self.com_ground += (self.ground_z - self.com_ground).clamp(-r, r);
        // Step 6: CoM height (constant at LOP 1, Eqs. 3.33–3.41 otherwise).
        let swing_phase = (0..2)
            .filter(|&f| !desired[f])
            .map(|f| self.gait.timing(f).swing_phase)
            .next()
            .unwrap_or(0.0);
        let z = self.com_height.step(
            self.com_ground + self.nominal_height,
            self.gait.swing_time(),
            self.gait.lift_off_percentage(),
            !desired[0] && !desired[1],
            swing_phase,
            dt,
        );
        let (com_pos, com_vel, params, com_acc) = match self.phase {
            WalkPhase::Shift => {
                let (s, ds) = min_jerk((time - self.phase_since) / c.start_shift_time);
                let d = self.shift_to - self.shift_from;
                let mut pos = self.shift_from + d * s;
                pos.z = z.z;
                let mut vel = d * (ds / c.start_shift_time);
                vel.z = z.vz;
                (pos, vel, self.double_support, Vec3::new(0.0, 0.0, z.az))
            }
            WalkPhase::Stopped => {
                let mut pos = st.com;
                pos.z = z.z;
                (
                    pos,
                    Vec3::new(0.0, 0.0, z.vz),
                    self.double_support,
                    Vec3::new(0.0, 0.0, z.az),
                )
            }
            _ => {
                let (s, co) = self.heading.sin_cos();
                let v = cmd.velocity;
                let mut vel = Vec3::new(co * v[0] - s * v[1], s * v[0] + co * v[1], z.vz);
                let mut params = if running_set { self.run.wbc } else { c.wbc };
                let mut acc = Vec3::new(0.0, 0.0, z.az);
                if desired == [true, true] && !running_set && c.early_touchdown_com_weight > 0.0 {
                    // Double support after an early touchdown (on an unseen obstacle): the
                    // sideways sway carries on as if the foot still to lift off were the only
                    // support, until its scheduled lift-off. Left to the Walking column the
                    // x-y velocity task stopped the sway, and the next single support then
                    // began with the CoM at rest half a step width from its foot (in-process,
                    // 2-4 cm boxes: a fall at the first box).
                    let o = self.gait.next_foot();
                    let foot = (self.stance_points[2 * o] + self.stance_points[2 * o + 1]) / 2.0;
                    let w2 = artemis_locomotion::GRAVITY / self.nominal_height.max(0.1);
                    let lateral = Vec3::new(-s, co, 0.0);
                    vel += lateral * (st.com_vel - vel).dot(&lateral);
                    acc += lateral * (w2 * (st.com - foot).dot(&lateral));
                    params.com.weight[0] = c.early_touchdown_com_weight;
                    params.com.weight[1] = c.early_touchdown_com_weight;
                }
                (Vec3::new(st.com.x, st.com.y, z.z), vel, params, acc)
            }
        };
        let _ = self.wbc.set_params(params);
        self.wbc.hold_collision_pairs(if running_set {
            self.run_pairs_held
        } else {
            [true; artemis_wbc::collision::MAX_PAIRS]
        });

        // Step 7: the whole-body QP.
        let contact = [desired[0], desired[0], desired[1], desired[1]];
        let body_rotation = rpy_to_matrix([cmd.rpy[0], cmd.rpy[1], self.heading + cmd.rpy[2]]);
        let yaw_rate = if stepping { cmd.yaw_rate } else { 0.0 };
        let inp = WbcInput {
            q: &self.state.q,
            v: &self.state.v,
            contact,
            com: Ref3 {
                pos: com_pos,
                vel: com_vel,
                acc: com_acc,
            },
            body_rotation,
            body_angular: (Vec3::new(0.0, 0.0, yaw_rate), Vec3::zeros()),
            stance_points: self.stance_points,
            swing: swing_ref,
            arm_posture: core::array::from_fn(|i| self.posture[10 + i]),
            head_posture: [self.posture[18], self.posture[19]],
        };
        let result = self.wbc.solve_prepared(model, &inp);
        let mut report = WalkReport {
            phase: self.phase,
            com_target: com_pos.into(),
            com: st.com.into(),
            info: None,
            desired_contact: desired,
            swing_phase: self.swing_phase(),
            footstep,
            velocity: [cmd.velocity[0], cmd.velocity[1], cmd.yaw_rate],
            swing_solve_time,
            lift_off_percentage: self.gait.lift_off_percentage(),
            swing_time: self.gait.swing_time(),
            running_set,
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
