//! # artemis-control
//!
//! The controller interface's logic (Section 3.1.3, Pseudocode 2), testable without
//! processes: each tick reads the measured state, updates the [`Fsm`], and computes the joint
//! command of the active state. The process (`processes/controller`) only moves messages.
//!
//! States now: PASSIVE (no torque), STAND ([`stand`]), BALANCE ([`balance`], the whole-body
//! controller), WALK ([`walk`], Pseudocode 4 on `artemis-locomotion`'s planners), RUN (the
//! same stepping machine with a lift-off percentage below 1 and the Running column of
//! Tables 4.2–4.3, Section 4.3.2) and HALT_DAMPING.
//!
//! Threading (Section 3.1.3): the interface part ([`Controller`]) runs every 1 kHz tick; the
//! estimation and whole-body control part ([`Planner`]) runs at 500 Hz. [`Controller::begin`]
//! returns the [`PlanInput`] on every second tick, a [`Planner`] turns it into a [`Plan`], and
//! [`Controller::accept`] hands the plan back; [`Controller::finish`] then computes the tick's
//! command from the newest plan. The process runs the planner on its own thread;
//! [`Controller::tick`] runs both in a fixed order on one thread (replay, tests, lockstep).
#![deny(missing_docs)]

pub mod balance;
pub mod compensation;
pub mod config;
pub mod fsm;
pub mod inputs;
pub mod operator;
mod reference;
pub mod stand;
pub mod walk;

use artemis_joints::N_JOINTS;
use artemis_model::{Data, Model};
pub use artemis_msgs::CommandMode;

use artemis_msgs::OperatorCommand;
pub use compensation::{Compensation, ContactCompensation};
pub use config::{BalanceConfig, ConfigError, ControllerConfig, PassiveMode, WalkConfig};
pub use fsm::{Fsm, FsmInputs, FsmState, ModeRequest};
pub use operator::{ModeEdge, Setpoint, SetpointLimits};
use stand::{Ramp, min_jerk};

/// Measured inputs of one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickInputs {
    /// Robot time [s] (sim time in simulation, monotonic time on hardware).
    pub time: f64,
    /// Joint positions [rad], canonical order.
    pub q: [f64; N_JOINTS],
    /// Joint velocities [rad/s].
    pub dq: [f64; N_JOINTS],
    /// Base orientation from the IMU (x, y, z, w), body frame to world.
    pub base_quat: [f64; 4],
    /// FSM inputs (safety, operator).
    pub fsm: FsmInputs,
    /// Raw sensors for the state estimator (Section 4.1); `None` skips estimation.
    pub sensors: Option<EstimatorSensors>,
    /// The newest operator command of this tick, if one arrived (its set-point fields and
    /// mode level; `fsm.request` and `fsm.rearm` carry what the process already decoded).
    pub operator: Option<OperatorCommand>,
}

/// What the state estimator reads besides `q`, `dq` and the IMU orientation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorSensors {
    /// Measured joint torques [N·m].
    pub tau: [f64; N_JOINTS],
    /// Toe force sensors `[left, right]` [N].
    pub toe_force: [f64; 2],
    /// Heel force sensors `[left, right]` [N].
    pub heel_force: [f64; 2],
    /// IMU specific force, IMU (= base) frame [m/s²].
    pub imu_accel: [f64; 3],
    /// IMU angular rate, IMU (= base) frame [rad/s].
    pub imu_gyro: [f64; 3],
    /// Robot time of the IMU sample [ns].
    pub imu_time_ns: u64,
}

/// The joint command of one tick, as the BEAR actuators take it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointCommandOut {
    /// Desired positions [rad].
    pub q_des: [f64; N_JOINTS],
    /// Desired velocities [rad/s].
    pub dq_des: [f64; N_JOINTS],
    /// Feed-forward torques [N·m].
    pub tau_ff: [f64; N_JOINTS],
    /// Position gains [N·m/rad].
    pub kp: [f64; N_JOINTS],
    /// Velocity gains [N·m·s/rad].
    pub kd: [f64; N_JOINTS],
    /// Actuator mode.
    pub mode: CommandMode,
}

impl Default for JointCommandOut {
    fn default() -> Self {
        JointCommandOut {
            q_des: [0.0; N_JOINTS],
            dq_des: [0.0; N_JOINTS],
            tau_ff: [0.0; N_JOINTS],
            kp: [0.0; N_JOINTS],
            kd: [0.0; N_JOINTS],
            mode: CommandMode::Off,
        }
    }
}

/// Errors building a controller.
#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    /// The model lacks something the controller needs.
    #[error(transparent)]
    Compensation(#[from] compensation::CompensationError),
    /// The state estimator cannot be built for this model.
    #[error(transparent)]
    Estimation(#[from] artemis_estimation::EstimatorError),
    /// The whole-body controller cannot be built.
    #[error(transparent)]
    Wbc(#[from] artemis_wbc::WbcError),
    /// The model is not ARTEMIS-sized.
    #[error("model has {0} actuated joints, the controller needs {N_JOINTS}")]
    JointCount(usize),
    /// A `[self_collision]` pair of `wbc.toml` names a link without a capsule.
    #[error("wbc.toml self_collision: {0}")]
    SelfCollision(String),
}

/// The capsule pairs `config` names, in model body frames (from the shape file safety's
/// self-collision check uses, so the WBC holds apart exactly what safety measures).
fn collision_pairs(
    model: &Model,
    config: &config::SelfCollisionConfig,
) -> Result<Vec<[artemis_wbc::collision::BodyCapsule; 2]>, ControllerError> {
    if config.pairs.is_empty() {
        return Ok(Vec::new());
    }
    let shapes = artemis_safety::checks::SelfCollision::new(
        model.clone(),
        &config.shapes_text,
        &config.shapes_origin,
        &[],
    )
    .map_err(|e| ControllerError::SelfCollision(e.to_string()))?;
    let capsule = |link: &str| -> Result<artemis_wbc::collision::BodyCapsule, ControllerError> {
        let (body, a, b, radius) = shapes.body_capsule(link).ok_or_else(|| {
            ControllerError::SelfCollision(format!(
                "link {link:?} has no capsule in {} (links with shapes: {})",
                config.shapes_origin,
                shapes.link_names().join(", ")
            ))
        })?;
        Ok(artemis_wbc::collision::BodyCapsule {
            body,
            a: a.into(),
            b: b.into(),
            radius,
        })
    };
    config
        .pairs
        .iter()
        .map(|(a, b)| Ok([capsule(a)?, capsule(b)?]))
        .collect()
}

/// What the 500 Hz step needs from the interface tick that starts it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanInput {
    /// Interface tick counter (1 kHz).
    pub tick: u64,
    /// The tick's measured inputs.
    pub inputs: TickInputs,
    /// FSM state after this tick's update.
    pub state: FsmState,
    /// Operator set-point in force.
    pub setpoint: Setpoint,
    /// The STAND command of this tick (BALANCE starts its references from it).
    pub stand: JointCommandOut,
    /// Seconds since the newest operator command arrived (infinite if none yet).
    pub operator_age: f64,
    /// WALK should come to a stop (walking is no longer wanted).
    pub walk_stop: bool,
}

/// WBC figures of one 500 Hz step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WbcReport {
    /// Solve time, s (wall clock around clarabel's `solve`).
    pub solve_time: f64,
    /// Interior-point iterations.
    pub iterations: u32,
    /// CoM target, world.
    pub com_target: [f64; 3],
    /// CoM from the estimated state, world.
    pub com: [f64; 3],
}

/// The output of one 500 Hz step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plan {
    /// The interface tick it was planned on.
    pub tick: u64,
    /// Robot time it was planned at, s.
    pub time: f64,
    /// The FSM state it was planned for.
    pub state: FsmState,
    /// The command of a WBC behaviour; `None` when the state has none or the WBC failed.
    pub command: Option<JointCommandOut>,
    /// The WBC ran and gave no usable solution: the interface falls back.
    pub fallback: bool,
    /// WBC figures, when the WBC ran.
    pub wbc: Option<WbcReport>,
    /// The state estimate after this step.
    pub estimate: Option<artemis_estimation::StateEstimate>,
    /// WALK's figures, when WALK ran.
    pub walk: Option<walk::WalkReport>,
    /// Compute time of this step (estimation, model quantities, QP), s.
    pub step_time: f64,
}

/// Estimation and whole-body control: the 500 Hz part of the controller.
#[derive(Debug)]
pub struct Planner {
    model: Model,
    estimator: Option<artemis_estimation::StateEstimator>,
    balance: balance::Balance,
    walk: walk::Walk,
    export: Option<artemis_wbc::export::QpExport>,
}

impl Planner {
    /// Builds the planner; all allocation but clarabel's first factorisation happens here.
    pub fn new(model: Model, config: &ControllerConfig) -> Result<Self, ControllerError> {
        let estimator = match &config.estimation {
            Some(c) => Some(artemis_estimation::StateEstimator::new(&model, c)?),
            None => None,
        };
        let pairs = collision_pairs(&model, &config.self_collision)?;
        let avoidance = config
            .self_collision
            .avoidance
            .unwrap_or(artemis_wbc::collision::Avoidance::OFF);
        let mut wbc = artemis_wbc::Wbc::new(&model, config.balance.wbc, config.balance.solver)?;
        wbc.set_joint_limits(config.balance.joint_limits)?;
        wbc.set_collision_pairs(&pairs, avoidance)?;
        let balance = balance::Balance::new(&model, wbc, config.balance, config.stand_posture);
        let mut wbc = artemis_wbc::Wbc::new(&model, config.walk.wbc, config.balance.solver)?;
        wbc.set_joint_limits(config.balance.joint_limits)?;
        wbc.set_collision_pairs(&pairs, avoidance)?;
        let mut walk = walk::Walk::new(
            &model,
            wbc,
            (config.walk, config.run),
            config.balance.wbc,
            config.walk.posture,
            (
                config.balance.integrator_leak,
                config.balance.max_tracking_error,
            ),
        );
        walk.set_run_pairs(&config.self_collision.held_running);
        Ok(Planner {
            model,
            estimator,
            balance,
            walk,
            export: None,
        })
    }

    /// The whole-body QP (its pattern is what an export needs up front).
    pub fn qp(&self) -> &artemis_wbc::FixedQp {
        self.balance.wbc().qp()
    }

    /// Exports every QP the WBC solves from now on (see [`artemis_wbc::export`]: the step
    /// only copies values into a preallocated ring; a writer thread does the I/O).
    pub fn set_qp_export(&mut self, export: artemis_wbc::export::QpExport) {
        self.export = Some(export);
    }

    /// Takes the export out again; dropping it lets the writer thread finish the file.
    pub fn take_qp_export(&mut self) -> Option<artemis_wbc::export::QpExport> {
        self.export.take()
    }

    /// One 500 Hz step (Pseudocode 4, steps 1 and 7 for BALANCE).
    pub fn step(&mut self, p: &PlanInput) -> Plan {
        let t0 = std::time::Instant::now();
        let mut plan = self.plan(p);
        plan.step_time = t0.elapsed().as_secs_f64();
        plan
    }

    fn plan(&mut self, p: &PlanInput) -> Plan {
        let inp = &p.inputs;
        if let (Some(est), Some(s)) = (self.estimator.as_mut(), inp.sensors.as_ref()) {
            // On bad input the estimator keeps its previous estimate; control goes on.
            let _ = est.update(
                &self.model,
                &artemis_estimation::EstimatorInput {
                    q: &inp.q,
                    dq: &inp.dq,
                    tau: &s.tau,
                    toe_force: s.toe_force,
                    heel_force: s.heel_force,
                    imu_accel: s.imu_accel,
                    imu_gyro: s.imu_gyro,
                    imu_quat: inp.base_quat,
                    imu_time_ns: s.imu_time_ns,
                    // Eqs. 3.4–3.5 adapt to the gait's swing phase while walking.
                    swing_phase: self.walk.swing_phase(),
                },
            );
        }
        let estimate = self
            .estimator
            .as_ref()
            .map(|e| *e.estimate())
            .filter(|e| e.valid);
        let mut plan = Plan {
            tick: p.tick,
            time: inp.time,
            state: p.state,
            command: None,
            fallback: false,
            wbc: None,
            estimate,
            walk: None,
            step_time: 0.0,
        };
        if p.state != FsmState::Balance {
            self.balance.reset();
        }
        let stepping = matches!(p.state, FsmState::Walk | FsmState::Run);
        if p.state == FsmState::Balance && self.walk.phase() != walk::WalkPhase::Idle {
            // The first BALANCE tick after WALK or RUN (WALK has not been reset yet).
            self.balance.keep_walking_arms(self.walk.posture());
        }
        if !stepping {
            self.walk.reset();
        }
        if !(stepping || p.state == FsmState::Balance) {
            return plan;
        }
        let Some(est) = estimate else {
            plan.fallback = true;
            return plan;
        };
        let mut out = JointCommandOut::default();
        let (info, com_target, com, ok) = if stepping {
            let (rep, ok) = match self.walk.step(&self.model, p, &est, &mut out) {
                Ok(r) => (r, true),
                Err(r) => (r, false),
            };
            plan.walk = Some(rep);
            (rep.info, rep.com_target, rep.com, ok)
        } else {
            let (rep, ok) = match self.balance.step(&self.model, p, &est, &mut out) {
                Ok(r) => (r, true),
                Err(r) => (r, false),
            };
            (rep.info, rep.com_target, rep.com, ok)
        };
        // Export the QP the behaviour just solved (BALANCE, WALK and RUN share the pattern).
        let wbc = if stepping {
            self.walk.wbc_mut()
        } else {
            self.balance.wbc_mut()
        };
        if let Some((info, ok)) = wbc.take_last_solve()
            && let Some(export) = self.export.as_mut()
        {
            export.record(wbc.qp(), inp.time, &info, ok);
        }
        plan.wbc = Some(WbcReport {
            solve_time: info.map_or(0.0, |i| i.solve_time),
            iterations: info.map_or(0, |i| i.iterations),
            com_target,
            com,
        });
        // Every field, not only τ_ff: a NaN reference with finite torques came out of RUN
        // (artemis-fuzz), and safety trips on a NaN anywhere.
        let finite = [out.q_des, out.dq_des, out.tau_ff, out.kp, out.kd]
            .iter()
            .all(|a| a.iter().all(|x| x.is_finite()));
        if ok && finite {
            plan.command = Some(out);
        } else {
            plan.fallback = true;
        }
        plan
    }
}

/// WALK and RUN: the stepping machine runs.
fn is_stepping(s: FsmState) -> bool {
    matches!(s, FsmState::Walk | FsmState::Run)
}

/// Counters the interface keeps about the plans it received.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlanStats {
    /// WBC solves.
    pub solves: u64,
    /// Steps that fell back.
    pub fallbacks: u64,
    /// The newest step fell back.
    pub fallback_active: bool,
    /// Longest solve, s.
    pub solve_time_max: f64,
    /// 500 Hz steps that missed their deadline: the plan arrived more than one 500 Hz period
    /// after its tick, or the step was dropped because the planner was still busy.
    pub deadline_misses: u64,
}

/// The controller interface: FSM, STAND, the operator set-point, and the hand-off to and
/// from the [`Planner`].
#[derive(Debug)]
pub struct Controller {
    model: Model,
    data: Data,
    config: ControllerConfig,
    fsm: Fsm,
    ramp: Option<Ramp>,
    stand_since: f64,
    state_since: f64,
    compensation: ContactCompensation,
    last: Compensation,
    planner: Option<Planner>,
    plan: Option<Plan>,
    stats: PlanStats,
    setpoint: Setpoint,
    clamped: u32,
    refused: Option<ModeRequest>,
    mode_edge: ModeEdge,
    ticks: u64,
    stand_cmd: JointCommandOut,
    operator_time: f64,
    last_out: JointCommandOut,
    handover_from: Option<JointCommandOut>,
    /// Blend time of the hand-over in progress [s]; 0 takes the new command at once.
    handover_time: f64,
}

impl Controller {
    /// Builds a controller with its planner. All allocation happens here.
    pub fn new(model: Model, config: ControllerConfig) -> Result<Self, ControllerError> {
        if model.njoints() != N_JOINTS {
            return Err(ControllerError::JointCount(model.njoints()));
        }
        let data = Data::new(&model);
        let compensation = ContactCompensation::new(&model)?;
        let fsm = Fsm::with_balance(config.auto_stand, config.balance.auto);
        let planner = Planner::new(model.clone(), &config)?;
        let last = Compensation {
            forces: Default::default(),
            active: [false; 4],
            residual: 0.0,
        };
        let run_lift_off = config.run.lift_off_percentage;
        Ok(Controller {
            model,
            data,
            config,
            fsm,
            ramp: None,
            stand_since: 0.0,
            state_since: 0.0,
            compensation,
            last,
            planner: Some(planner),
            plan: None,
            stats: PlanStats::default(),
            // RUN's lift-off percentage until the operator sets one (WALK always uses 1).
            setpoint: Setpoint {
                lift_off_percentage: run_lift_off,
                ..Setpoint::default()
            },
            clamped: 0,
            refused: None,
            mode_edge: ModeEdge::default(),
            ticks: 0,
            stand_cmd: JointCommandOut::default(),
            operator_time: f64::NEG_INFINITY,
            last_out: JointCommandOut::default(),
            handover_from: None,
            handover_time: 0.0,
        })
    }

    /// Takes the planner out, to run it on its own thread ([`Controller::tick`] then needs
    /// the plans through [`Controller::accept`]).
    pub fn take_planner(&mut self) -> Option<Planner> {
        self.planner.take()
    }

    /// The FSM state.
    pub fn state(&self) -> FsmState {
        self.fsm.state()
    }

    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The last contact-force distribution computed in STAND.
    pub fn last_compensation(&self) -> &Compensation {
        &self.last
    }

    /// The latest state estimate (Section 4.1), if an estimator is configured and has run.
    pub fn estimate(&self) -> Option<&artemis_estimation::StateEstimate> {
        self.plan.as_ref().and_then(|p| p.estimate.as_ref())
    }

    /// The newest plan.
    pub fn plan(&self) -> Option<&Plan> {
        self.plan.as_ref()
    }

    /// Plan counters.
    pub fn stats(&self) -> &PlanStats {
        &self.stats
    }

    /// The operator set-point in force.
    pub fn setpoint(&self) -> &Setpoint {
        &self.setpoint
    }

    /// [`artemis_msgs::SetpointField`] bits clamped in the newest operator command.
    pub fn clamped_fields(&self) -> u32 {
        self.clamped
    }

    /// The newest refused mode request.
    pub fn refused(&self) -> Option<ModeRequest> {
        self.refused
    }

    /// One control tick on one thread: [`Controller::begin`], the planner when due, then
    /// [`Controller::finish`]. Deterministic: the 500 Hz step runs on every second tick.
    pub fn tick(&mut self, inp: &TickInputs, out: &mut JointCommandOut) -> FsmState {
        if let Some(pi) = self.begin(inp)
            && let Some(planner) = self.planner.as_mut()
        {
            let plan = planner.step(&pi);
            self.accept(plan);
        }
        self.finish(inp, out)
    }

    /// First half of a tick: operator set-point, FSM update, STAND command. Returns the
    /// planner's input on 500 Hz ticks (every second tick).
    pub fn begin(&mut self, inp: &TickInputs) -> Option<PlanInput> {
        let mut fsm = inp.fsm;
        if let Some(op) = &inp.operator {
            self.clamped = self.setpoint.apply(op, &self.config.operator);
            self.operator_time = inp.time;
        }
        // Mode requests arrive as a level; act on changes only.
        fsm.request = fsm.request.and_then(|r| self.mode_edge.update(r));
        if fsm.request.is_some() {
            self.refused = None;
        }
        let t = inp.time;
        fsm.balance_ready = self.fsm.state() == FsmState::Stand
            && self
                .ramp
                .is_some_and(|r| r.done(t - self.config.balance.settle_time))
            && self.estimate().is_some();
        let good_plan = |s: FsmState| {
            self.plan
                .as_ref()
                .is_some_and(|p| p.state == s && p.command.is_some())
        };
        fsm.walk_ready = self.fsm.state() == FsmState::Balance
            && t - self.state_since >= self.config.walk.min_balance_time
            && good_plan(FsmState::Balance);
        fsm.walk_stopped = matches!(self.fsm.state(), FsmState::Walk | FsmState::Run)
            && self
                .plan
                .as_ref()
                .and_then(|p| p.walk)
                .is_some_and(|w| w.phase == walk::WalkPhase::Stopped);
        let prev = self.fsm.state();
        if let Some(next) = self.fsm.update(&fsm)
            && !(is_stepping(prev) && is_stepping(next))
        {
            // (WALK ↔ RUN is one stepping machine going on: no handover.)
            self.state_since = t;
            if next == FsmState::Stand {
                self.enter_stand(inp, matches!(prev, FsmState::Balance) || is_stepping(prev));
            }
            // WALK and RUN blend from the command last sent. BALANCE after WALK or RUN takes
            // over at once: the stop's last WBC command is already double support, and held
            // as the blend's frozen end for half a second (open loop, the robot moving on) it
            // lifted the CoM 2 cm and ran it forward over the toes in 1 of 25 lockstep stops
            // from RUN.
            (self.handover_from, self.handover_time) = match (prev, next) {
                (FsmState::Stand, FsmState::Balance) => (None, self.config.balance.handover_time),
                (FsmState::Walk | FsmState::Run, FsmState::Balance) => (Some(self.last_out), 0.0),
                (_, FsmState::Walk | FsmState::Run) => {
                    (Some(self.last_out), self.config.balance.handover_time)
                }
                _ => (None, self.config.balance.handover_time),
            };
        }
        // STAND's command is computed in STAND and BALANCE: BALANCE blends from it and falls
        // back to it.
        let mut stand = JointCommandOut::default();
        if matches!(
            self.fsm.state(),
            FsmState::Stand | FsmState::Balance | FsmState::Walk | FsmState::Run
        ) {
            self.stand(inp, &mut stand);
        }
        self.stand_cmd = stand;
        self.ticks += 1;
        if !(self.ticks - 1).is_multiple_of(2) {
            return None;
        }
        let pi = PlanInput {
            tick: self.ticks - 1,
            inputs: *inp,
            state: self.fsm.state(),
            setpoint: self.setpoint,
            stand,
            operator_age: inp.time - self.operator_time,
            walk_stop: !self.fsm.walk_wanted(),
        };
        Some(pi)
    }

    /// Hands a plan back from the planner. A plan for a tick more than one 500 Hz period
    /// (2 ticks) before the current one counts as a deadline miss.
    pub fn accept(&mut self, plan: Plan) {
        if let Some(w) = plan.wbc {
            self.stats.solves += u64::from(plan.command.is_some());
            self.stats.solve_time_max = self.stats.solve_time_max.max(w.solve_time);
        }
        if self.ticks.saturating_sub(plan.tick + 1) > 2 {
            self.stats.deadline_misses += 1;
        }
        if plan.fallback {
            self.stats.fallbacks += 1;
        }
        self.stats.fallback_active = plan.fallback;
        self.plan = Some(plan);
    }

    /// Counts a 500 Hz step the process could not hand to a busy planner.
    pub fn plan_dropped(&mut self) {
        self.stats.deadline_misses += 1;
    }

    /// Second half of a tick: the active state's command from the STAND command and the
    /// newest plan.
    pub fn finish(&mut self, inp: &TickInputs, out: &mut JointCommandOut) -> FsmState {
        *out = JointCommandOut::default();
        match self.fsm.state() {
            FsmState::Stand => *out = self.stand_cmd,
            FsmState::Balance => self.wbc_behaviour(FsmState::Balance, inp, out),
            FsmState::Walk => self.wbc_behaviour(FsmState::Walk, inp, out),
            FsmState::Run => self.wbc_behaviour(FsmState::Run, inp, out),
            FsmState::HaltDamping => out.mode = CommandMode::Damping,
            _ => {
                out.mode = match self.config.passive_mode {
                    PassiveMode::Off => CommandMode::Off,
                    PassiveMode::Damping => CommandMode::Damping,
                };
                out.q_des = self.clamped(inp.q);
            }
        }
        self.last_out = *out;
        self.fsm.state()
    }

    fn enter_stand(&mut self, inp: &TickInputs, from_balance: bool) {
        // Enter STAND from the measured posture, clamped into the soft limits so the
        // command is always one the safety process accepts.
        let mut from = inp.q;
        for (k, x) in from.iter_mut().enumerate() {
            *x = if x.is_finite() {
                x.clamp(self.model.lower_limits[k], self.model.upper_limits[k])
            } else {
                self.config.stand_posture[k]
            };
        }
        let to = self.clamped(self.config.stand_posture);
        self.ramp = Some(Ramp::new(
            from,
            to,
            inp.time,
            self.config.ramp_speed,
            self.config.min_ramp_duration,
        ));
        // From BALANCE the feet already carry the robot: keep the feed-forward on.
        self.stand_since = if from_balance {
            f64::NEG_INFINITY
        } else {
            inp.time
        };
    }

    /// BALANCE's, WALK's or RUN's command: the newest plan, blended in from where the previous
    /// state left off; STAND's compensation while there is no good plan.
    fn wbc_behaviour(&mut self, state: FsmState, inp: &TickInputs, out: &mut JointCommandOut) {
        let stand = self.handover_from.unwrap_or(self.stand_cmd);
        let plan = self
            .plan
            .as_ref()
            .filter(|p| {
                (p.state == state || (is_stepping(p.state) && is_stepping(state))) && !p.fallback
            })
            .and_then(|p| p.command.map(|c| (c, p.time)));
        let Some((mut wbc, t_plan)) = plan else {
            // The WBC failed: STAND's gravity and contact compensation, which is bounded by
            // the torque limits. No plan for this state yet: hold what was handed over.
            *out = if self.stats.fallback_active {
                self.stand_cmd
            } else {
                stand
            };
            return;
        };
        // Between 500 Hz steps the references move on at the planned rate.
        let dt = (inp.time - t_plan).clamp(0.0, 0.004);
        for k in 0..N_JOINTS {
            // Within the soft limits: safety rejects a reference beyond them (a knee
            // straightening at speed walked its reference past the limit between steps).
            wbc.q_des[k] = (wbc.q_des[k] + wbc.dq_des[k] * dt)
                .clamp(self.model.lower_limits[k], self.model.upper_limits[k]);
        }
        let s = if self.handover_time > 0.0 {
            min_jerk((inp.time - self.state_since) / self.handover_time).0
        } else {
            1.0
        };
        for k in 0..N_JOINTS {
            let mix = |a: f64, b: f64| (1.0 - s) * a + s * b;
            out.q_des[k] = mix(stand.q_des[k], wbc.q_des[k]);
            out.dq_des[k] = mix(stand.dq_des[k], wbc.dq_des[k]);
            let limit = self.model.effort_limits[k];
            out.tau_ff[k] = mix(stand.tau_ff[k], wbc.tau_ff[k]).clamp(-limit, limit);
            out.kp[k] = mix(stand.kp[k], wbc.kp[k]);
            out.kd[k] = mix(stand.kd[k], wbc.kd[k]);
        }
        out.mode = CommandMode::Command;
    }

    fn clamped(&self, mut q: [f64; N_JOINTS]) -> [f64; N_JOINTS] {
        for (k, x) in q.iter_mut().enumerate() {
            *x = if x.is_finite() {
                x.clamp(self.model.lower_limits[k], self.model.upper_limits[k])
            } else {
                0.0
            };
        }
        q
    }

    fn stand(&mut self, inp: &TickInputs, out: &mut JointCommandOut) {
        let Some(ramp) = self.ramp else { return };
        ramp.sample(inp.time, &mut out.q_des, &mut out.dq_des);
        let quat = if inp.base_quat.iter().all(|x| x.is_finite()) {
            inp.base_quat
        } else {
            [0.0, 0.0, 0.0, 1.0]
        };
        self.last = self.compensation.compute(
            &self.model,
            &mut self.data,
            quat,
            &out.q_des,
            &mut out.tau_ff,
        );
        let (mut blend, _) =
            min_jerk((inp.time - self.stand_since) / self.config.feedforward_blend);
        if !self.config.gravity_compensation {
            blend = 0.0;
        }
        for k in 0..N_JOINTS {
            let limit = self.model.effort_limits[k];
            out.tau_ff[k] = (out.tau_ff[k] * blend).clamp(-limit, limit);
        }
        out.kp = self.config.kp;
        out.kd = self.config.kd;
        out.mode = CommandMode::Command;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn controller() -> Controller {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let config = ControllerConfig::from_file(root.join("config/controller.toml")).unwrap();
        let model = Model::load(root.join(&config.urdf), root.join(&config.actuators)).unwrap();
        Controller::new(model, config).unwrap()
    }

    #[test]
    fn the_wbc_measures_the_configured_pairs_as_safety_does() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let config = ControllerConfig::from_file(root.join("config/controller.toml")).unwrap();
        let model = Model::load(root.join(&config.urdf), root.join(&config.actuators)).unwrap();
        let mut sc = config.self_collision.clone();
        assert!(sc.avoidance.is_some() && !sc.pairs.is_empty(), "{sc:?}");
        // The configured pairs and more, up to the six slots.
        for (a, b) in [
            ("left_adductor", "right_adductor"),
            ("left_femur", "left_fore_arm"),
            ("right_femur", "right_fore_arm"),
            ("left_tibia", "right_tibia"),
            ("left_femur", "right_tibia"),
            ("left_foot", "right_foot"),
        ] {
            if sc.pairs.len() < artemis_wbc::collision::MAX_PAIRS
                && !sc.pairs.iter().any(|p| p.0 == a && p.1 == b)
            {
                sc.pairs.push((a.into(), b.into()));
            }
        }
        let sc = &sc;
        let pairs = collision_pairs(&model, sc).unwrap();
        let mut wbc =
            artemis_wbc::Wbc::new(&model, config.walk.wbc, config.balance.solver).unwrap();
        wbc.set_collision_pairs(&pairs, sc.avoidance.unwrap())
            .unwrap();
        let mut safety =
            artemis_safety::checks::SelfCollision::new(model.clone(), &sc.shapes_text, "t", &[])
                .unwrap();
        // The stand posture, then hips rolled and yawed in (adductors close) and the arms
        // swung down onto the thighs: distances from 10 cm to overlap.
        let mut rng = 0x2545_f491_4f6c_dd1d_u64;
        let mut uniform = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for k in 0..40 {
            let mut joints = config.stand_posture;
            if k > 0 {
                for j in joints.iter_mut() {
                    *j += 0.8 * uniform();
                }
            }
            let mut q = model.neutral();
            q[..7].copy_from_slice(&[0.3, -0.2, 1.0, 0.1, 0.2, -0.3, 0.927_361_8]);
            q[7..].copy_from_slice(&joints);
            wbc.update_model(&model, &q, &[0.0; artemis_wbc::NV]);
            for (i, (a, b)) in sc.pairs.iter().enumerate() {
                let want = safety.distance_between(&joints, a, b).unwrap();
                let got = wbc.state().pairs[i].distance;
                assert!(
                    (got - want).abs() < 1e-9,
                    "posture {k}, {a}–{b}: WBC {got}, safety {want}"
                );
            }
        }
    }

    #[test]
    fn a_self_collision_pair_without_a_capsule_is_refused_by_name() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let mut config = ControllerConfig::from_file(root.join("config/controller.toml")).unwrap();
        let model = Model::load(root.join(&config.urdf), root.join(&config.actuators)).unwrap();
        // The torso is a box and "left_wing" is no link: both refused, naming the link.
        for bad in ["body", "left_wing"] {
            config.self_collision.pairs = vec![("left_femur".into(), bad.into())];
            let e = Planner::new(model.clone(), &config)
                .unwrap_err()
                .to_string();
            assert!(e.contains("self_collision") && e.contains(bad), "{e}");
        }
    }

    fn inputs(time: f64) -> TickInputs {
        TickInputs {
            time,
            q: [0.0; N_JOINTS],
            dq: [0.0; N_JOINTS],
            base_quat: [0.0, 0.0, 0.0, 1.0],
            fsm: FsmInputs {
                safety_ok: true,
                request: None,
                rearm: false,
                balance_ready: false,
                walk_ready: false,
                walk_stopped: false,
            },
            sensors: None,
            operator: None,
        }
    }

    #[test]
    fn plans_come_every_second_tick_and_late_or_dropped_ones_are_deadline_misses() {
        let mut c = controller();
        let mut planner = c.take_planner().unwrap();
        let mut out = JointCommandOut::default();
        let mut pending = vec![];
        for k in 0..8u64 {
            if let Some(pi) = c.begin(&inputs(k as f64 * 1e-3)) {
                assert_eq!(pi.tick, k);
                pending.push(pi);
            }
            c.finish(&inputs(k as f64 * 1e-3), &mut out);
        }
        assert_eq!(
            pending.iter().map(|p| p.tick).collect::<Vec<_>>(),
            [0, 2, 4, 6]
        );
        // The plan of tick 6 arrives on tick 7: in time. The plan of tick 0 arrives on tick 7:
        // late.
        c.accept(planner.step(&pending[3]));
        assert_eq!(c.stats().deadline_misses, 0);
        c.accept(planner.step(&pending[0]));
        assert_eq!(c.stats().deadline_misses, 1);
        c.plan_dropped();
        assert_eq!(c.stats().deadline_misses, 2);
    }
}
