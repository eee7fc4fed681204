//! One sim tick: publish what the hardware and IMU processes would, gather the answers
//! (lockstep: wait for them), decide, apply, step.

use std::time::{Duration, Instant};

use artemis_bus::{Bus, PortOpenError, Publisher, Subscriber, Wakeup};
use artemis_guard::{Decision, Guard};
use artemis_msgs::{
    AppliedMode, ImuSample, JointCommand, JointState, N_JOINTS, SafetyState, SafetyStatus,
    SimAction, SimCommand, SimGroundTruth,
};

use crate::config::{SimConfig, SimMode};
use crate::drive::{DriveModel, DriveTargets};
use crate::engine::MujocoSim;
use crate::imu_noise::{Cv7Noise, Cv7NoiseParams};
use crate::lockstep::PeerWait;
use crate::push::{PushError, Pusher};
use artemis_msgs::SimPush;

/// Errors of the runner.
#[derive(Debug, thiserror::Error)]
pub enum RunnerError {
    /// A port could not be opened (e.g. a peer with another message layout).
    #[error(transparent)]
    Port(#[from] PortOpenError),
    /// An event service could not be opened.
    #[error(transparent)]
    Event(#[from] artemis_bus::EventOpenError),
    /// Publishing failed.
    #[error(transparent)]
    Publish(#[from] artemis_bus::PublishError),
    /// Receiving failed.
    #[error(transparent)]
    Receive(#[from] artemis_bus::ReceiveError),
    /// Waiting failed.
    #[error(transparent)]
    Wait(#[from] artemis_bus::WaitError),
    /// The initial keyframe does not exist or does not fit the model.
    #[error(transparent)]
    Model(#[from] crate::engine::ModelError),
}

/// A fault to inject: from `tick` on, joint `joint` reports error byte `byte`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ErrorByteFault {
    /// Joint index.
    pub joint: usize,
    /// First tick with the fault.
    pub tick: u64,
    /// The error byte.
    pub byte: u8,
}

/// Counters the sim exposes (also published in [`SimGroundTruth`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Ticks completed.
    pub ticks: u64,
    /// Commands rejected (NaN/Inf, negative gain, bad mode, from the future).
    pub invalid_commands: u64,
    /// Ticks damped on the sim's own authority.
    pub fallback_damping_ticks: u64,
    /// Lockstep: ticks advanced without the controller's command for that tick.
    pub controller_misses: u64,
    /// Lockstep: ticks advanced without safety's status for that tick.
    pub safety_misses: u64,
    /// Lockstep: ticks on which the sim waited for the controller until the deadline (the
    /// wall-clock cost of a silent controller is this × `wait_ms`).
    pub controller_timeouts: u64,
    /// Lockstep: the same for safety.
    pub safety_timeouts: u64,
    /// Real-time: ticks that overran their 1 ms slot.
    pub overruns: u64,
    /// Samples dropped because of a foreign layout tag.
    pub rejected_samples: u64,
    /// Joint commands dropped because they came from a second publisher while the followed
    /// controller was alive ([`artemis_bus::COMMAND_HANDOVER`]); also in `invalid_commands`.
    pub foreign_commands: u64,
    /// Longest wall-clock gap between two consecutive JointState publications, µs.
    pub max_publish_gap_us: u64,
    /// Tick that followed the longest gap.
    pub max_publish_gap_tick: u64,
    /// Pushes accepted ([`SimPush`]).
    pub pushes: u64,
    /// Pushes refused: bad name, non-finite or too large force, bad duration.
    pub pushes_rejected: u64,
    /// Pushes refused because no MJCF body has the name.
    pub pushes_unknown_body: u64,
    /// Resets done ([`SimAction::Reset`]).
    pub resets: u64,
    /// Sim commands refused (unknown action, bad anchor height).
    pub sim_commands_rejected: u64,
}

/// What happened on one tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TickReport {
    /// The tick (JointState seq) that was published and then stepped.
    pub tick: u64,
    /// What was applied.
    pub decision: Decision,
    /// Lockstep: the controller answered for this tick.
    pub controller_answered: bool,
    /// Lockstep: safety answered for this tick.
    pub safety_answered: bool,
}

/// How the robot started, so a reset puts it back the same way.
#[derive(Debug, Clone)]
struct StartState {
    keyframe: String,
    q0: [f64; N_JOINTS],
    base_height: f64,
}

/// Where a reset's hold is in waiting for a re-arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum RearmWait {
    /// Not after a reset (start-up: the first applied command releases the hold).
    No,
    /// Waiting for safety to report HALT_DAMPING.
    Latch,
    /// Latched; waiting for OK.
    Ok,
}

/// The simulation interface's loop state. Nothing here allocates per tick.
pub struct SimRunner {
    sim: MujocoSim,
    drive: DriveModel,
    guard: Guard,
    noise: Option<Cv7Noise>,
    imu_decimation: u64,
    wait: Duration,
    mode: SimMode,
    js_pub: Publisher<JointState>,
    imu_pub: Publisher<ImuSample>,
    gt_pub: Publisher<SimGroundTruth>,
    cmd_sub: Subscriber<JointCommand>,
    cmd_wake: Wakeup,
    safety_sub: Subscriber<SafetyStatus>,
    safety_wake: Wakeup,
    push_sub: Subscriber<SimPush>,
    pusher: Pusher,
    sim_cmd_sub: Subscriber<SimCommand>,
    start: StartState,
    /// After a reset: the hold ends only on a command applied after safety went from
    /// HALT_DAMPING back to OK (a re-arm), not on a command of the controller from before.
    await_rearm: RearmWait,
    /// Robot links touched each other after the last step.
    touching: bool,
    /// A link other than the feet touched the ground after the last step.
    grounded: bool,
    controller: PeerWait,
    safety: PeerWait,
    tick: u64,
    tau: [f64; N_JOINTS],
    targets: DriveTargets,
    js: JointState,
    imu: ImuSample,
    gt: SimGroundTruth,
    counters: Counters,
    fault: Option<ErrorByteFault>,
    next_slot: Option<Instant>,
    held: bool,
    last_publish: Option<Instant>,
    startup_wait: Duration,
    startup_deadline: Option<Instant>,
}

impl SimRunner {
    /// Wires the sim to the bus and sets the initial state. The first published tick is 1.
    pub fn new(bus: &Bus, mut sim: MujocoSim, cfg: &SimConfig) -> Result<SimRunner, RunnerError> {
        let mut q0 = [0.0; N_JOINTS];
        for (name, q) in &cfg.initial_posture {
            if let Some(i) = artemis_joints::joint_index(name) {
                q0[i] = *q;
            }
        }
        let start = StartState {
            keyframe: cfg.keyframe.clone(),
            q0,
            base_height: cfg.initial_base_height,
        };
        if cfg.keyframe.is_empty() {
            sim.set_initial(&q0, cfg.initial_base_height);
        } else {
            sim.reset_to_keyframe(&cfg.keyframe)?;
        }
        sim.set_self_collision(cfg.self_collision);
        sim.set_gantry(cfg.gantry);
        if cfg.hold_until_command {
            sim.hold_here();
        }
        let (tau_min, tau_max) = sim.torque_limits();
        let dt_imu = sim.timestep() * cfg.imu.decimation as f64;
        let params = if cfg.imu.noiseless {
            Cv7NoiseParams::NONE
        } else {
            cfg.imu.noise
        };
        Ok(SimRunner {
            drive: DriveModel {
                tau_min,
                tau_max,
                damping_kd: cfg.defence.damping_kd,
            },
            guard: Guard::new(cfg.defence),
            noise: (!cfg.imu.noiseless).then(|| Cv7Noise::new(params, dt_imu, cfg.imu.seed)),
            imu_decimation: cfg.imu.decimation,
            wait: Duration::from_secs_f64(cfg.lockstep.wait_ms / 1000.0),
            mode: cfg.mode,
            js_pub: bus.publisher()?,
            imu_pub: bus.publisher()?,
            gt_pub: bus.publisher()?,
            cmd_sub: bus
                .subscriber()?
                .single_publisher(artemis_bus::COMMAND_HANDOVER),
            cmd_wake: bus.wakeup::<JointCommand>()?,
            safety_sub: bus.subscriber()?,
            safety_wake: bus.wakeup::<SafetyStatus>()?,
            push_sub: bus.subscriber()?,
            pusher: Pusher::default(),
            sim_cmd_sub: bus.subscriber()?,
            start,
            await_rearm: RearmWait::No,
            touching: false,
            grounded: false,
            controller: PeerWait::new(cfg.lockstep.max_consecutive_misses),
            safety: PeerWait::new(cfg.lockstep.max_consecutive_misses),
            tick: 1,
            tau: [0.0; N_JOINTS],
            targets: DriveTargets::default(),
            js: JointState::default(),
            imu: ImuSample::default(),
            gt: SimGroundTruth::default(),
            counters: Counters::default(),
            fault: None,
            sim,
            next_slot: None,
            held: cfg.hold_until_command,
            last_publish: None,
            startup_wait: Duration::from_secs_f64(cfg.lockstep.startup_wait_ms / 1000.0),
            startup_deadline: None,
        })
    }

    /// Injects an actuator error byte from a given tick on (safety-suite tests).
    pub fn set_error_byte_fault(&mut self, fault: Option<ErrorByteFault>) {
        self.fault = fault;
    }

    /// True while the robot is held in its initial state (no Command-mode command applied yet).
    pub fn is_held(&self) -> bool {
        self.held
    }

    /// The next tick to be published.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Counters so far.
    pub fn counters(&self) -> Counters {
        let mut c = self.counters;
        c.foreign_commands = self.cmd_sub.foreign();
        c.invalid_commands = self.guard.invalid_commands + c.foreign_commands;
        c.fallback_damping_ticks = self.guard.fallback_ticks;
        c.controller_misses = self.controller.total_misses;
        c.safety_misses = self.safety.total_misses;
        c.rejected_samples = self.cmd_sub.rejected()
            + self.safety_sub.rejected()
            + self.push_sub.rejected()
            + self.sim_cmd_sub.rejected();
        c.pushes = self.pusher.accepted;
        c.pushes_rejected = self.pusher.rejected;
        c.pushes_unknown_body = self.pusher.unknown_body;
        c
    }

    /// Carries out a sim command (the bus path is `artemis/sim_command`, drained before every
    /// step). A reset puts the robot back as it started and holds it until a command is
    /// applied after a re-arm; the joint states count it (`resets`) so safety restarts its
    /// filters instead of judging the jump.
    pub fn command(&mut self, c: &SimCommand) -> Result<(), String> {
        let r = match c.action() {
            Ok(SimAction::None) => Ok(()),
            Ok(SimAction::GantryOn) => {
                self.sim.engage_gantry();
                Ok(())
            }
            Ok(SimAction::GantryOff) => {
                self.sim.release_gantry();
                Ok(())
            }
            Ok(SimAction::GantryHeight) => {
                if self.sim.set_gantry_height(c.height) {
                    Ok(())
                } else {
                    Err(format!(
                        "gantry height {} m is not in (0, {}] m",
                        c.height,
                        crate::gantry::MAX_ANCHOR_HEIGHT
                    ))
                }
            }
            Ok(SimAction::Reset) => self.reset(),
            Err(e) => Err(e.to_string()),
        };
        if r.is_err() {
            self.counters.sim_commands_rejected += 1;
        }
        r
    }

    fn reset(&mut self) -> Result<(), String> {
        self.pusher.cancel(&mut self.sim);
        self.sim
            .reset_keeping_time(&self.start.keyframe)
            .map_err(|e| e.to_string())?;
        if self.start.keyframe.is_empty() {
            self.sim.set_initial(&self.start.q0, self.start.base_height);
        }
        self.sim.hold_here();
        self.held = true;
        self.await_rearm = RearmWait::Latch;
        self.counters.resets += 1;
        self.tau = [0.0; N_JOINTS];
        Ok(())
    }

    /// Applies a push from the next physics step on (tests and tools; the bus path is
    /// `artemis/sim_push`, drained before every step).
    pub fn push(&mut self, p: &SimPush) -> Result<(), PushError> {
        self.pusher.offer(&mut self.sim, p)
    }

    /// The push being applied, if any.
    pub fn active_push(&self) -> Option<crate::push::ActivePush> {
        self.pusher.active()
    }

    /// The simulation (ground truth access for tests and tools).
    pub fn sim(&self) -> &MujocoSim {
        &self.sim
    }

    /// Runs one tick in the configured mode.
    pub fn step(&mut self) -> Result<TickReport, RunnerError> {
        match self.mode {
            SimMode::Lockstep => self.tick_lockstep(),
            SimMode::RealTime => self.tick_realtime(),
        }
    }

    fn publish(&mut self) -> Result<(), RunnerError> {
        let k = self.tick;
        // IMU and ground truth first: a controller woken by the joint state finds them there.
        if (k - 1).is_multiple_of(self.imu_decimation) {
            self.sim.fill_imu(&mut self.imu);
            if let Some(n) = &mut self.noise {
                n.apply(&mut self.imu.gyro, &mut self.imu.accel, &mut self.imu.quat);
            }
            self.imu_pub.publish(&self.imu)?;
        }
        let c = self.counters();
        self.sim.fill_ground_truth(&mut self.gt);
        self.gt.tau_applied = self.tau;
        self.gt.invalid_commands = c.invalid_commands;
        self.gt.fallback_damping_ticks = c.fallback_damping_ticks;
        self.gt.controller_misses = c.controller_misses;
        self.gt.safety_misses = c.safety_misses;
        self.gt_pub.publish_with_seq(&self.gt, k)?;

        self.sim.fill_joint_state(&mut self.js);
        self.js.tau = self.tau;
        self.js.resets = self.counters.resets as u32;
        if let Some(f) = self.fault
            && k >= f.tick
            && f.joint < N_JOINTS
        {
            self.js.error[f.joint] = f.byte;
        }
        self.js_pub.publish_with_seq(&self.js, k)?;
        let now = Instant::now();
        if let Some(prev) = self.last_publish {
            let gap = now.duration_since(prev).as_micros() as u64;
            if gap > self.counters.max_publish_gap_us {
                self.counters.max_publish_gap_us = gap;
                self.counters.max_publish_gap_tick = k;
            }
        }
        self.last_publish = Some(now);
        Ok(())
    }

    /// Takes every queued command; returns (heard anything, answered tick k).
    fn drain_commands(&mut self) -> Result<(bool, bool), RunnerError> {
        let k = self.tick;
        let (mut heard, mut answered) = (false, false);
        while let Some(c) = self.cmd_sub.receive()? {
            heard = true;
            // An invalid command for tick k still counts as the controller's answer: waiting
            // longer would not make it valid.
            answered |= c.source_seq == k;
            let _ = self.guard.offer_command(&c, k);
        }
        if let Some(foreign) = self.cmd_sub.foreign_to_report() {
            // Rare, so a message (and its allocation) is acceptable.
            eprintln!(
                "artemis-sim: ignoring joint_command from a second publisher ({foreign} samples): commands are taken from the controller first heard until it is silent for {:?}",
                artemis_bus::COMMAND_HANDOVER
            );
        }
        Ok((heard, answered))
    }

    fn drain_safety(&mut self) -> Result<(bool, bool), RunnerError> {
        let k = self.tick;
        let (mut heard, mut answered) = (false, false);
        while let Some(s) = self.safety_sub.receive()? {
            heard = true;
            answered |= s.tick == k;
            self.await_rearm = match (self.await_rearm, s.state()) {
                (RearmWait::Latch, Ok(SafetyState::HaltDamping)) => RearmWait::Ok,
                (RearmWait::Ok, Ok(SafetyState::Ok)) => RearmWait::No,
                (w, _) => w,
            };
            self.guard.offer_safety(&s, k);
        }
        Ok((heard, answered))
    }

    /// Lockstep tick: publish tick k, wait (until the deadline) for the controller's command
    /// and safety's status for k, then apply and step.
    pub fn tick_lockstep(&mut self) -> Result<TickReport, RunnerError> {
        self.publish()?;
        let now = Instant::now();
        let deadline = now + self.wait;
        let startup = *self.startup_deadline.get_or_insert(now + self.startup_wait);
        let deadline_for = |p: &PeerWait| {
            if !p.ever_heard() && startup > deadline {
                startup
            } else {
                deadline
            }
        };

        let (heard, mut c_ok) = self.drain_commands()?;
        if heard {
            self.controller.heard();
        }
        let c_deadline = deadline_for(&self.controller);
        let c_waits = !c_ok && self.controller.should_wait();
        while !c_ok && self.controller.should_wait() && Instant::now() < c_deadline {
            self.cmd_wake.wait_until(self.slice(c_deadline, deadline))?;
            let (heard, ok) = self.drain_commands()?;
            if heard {
                self.controller.heard();
            }
            c_ok |= ok;
        }
        if c_waits && !c_ok {
            self.counters.controller_timeouts += 1;
        }

        let (heard, mut s_ok) = self.drain_safety()?;
        if heard {
            self.safety.heard();
        }
        let s_deadline = deadline_for(&self.safety).max(deadline);
        let s_waits = !s_ok && self.safety.should_wait();
        while !s_ok && self.safety.should_wait() && Instant::now() < s_deadline {
            self.safety_wake
                .wait_until(self.slice(s_deadline, deadline))?;
            let (heard, ok) = self.drain_safety()?;
            if heard {
                self.safety.heard();
            }
            s_ok |= ok;
        }
        if s_waits && !s_ok {
            self.counters.safety_timeouts += 1;
        }
        self.safety.end_tick(s_ok);
        // A controller that was not waited for may have answered while safety was.
        if !c_ok {
            let (heard, ok) = self.drain_commands()?;
            if heard {
                self.controller.heard();
            }
            c_ok = ok;
        }
        self.controller.end_tick(c_ok);

        let decision = self.apply();
        Ok(TickReport {
            tick: self.tick - 1,
            decision,
            controller_answered: c_ok,
            safety_answered: s_ok,
        })
    }

    /// While waiting past the tick's own deadline for a peer that has not started yet, wake every
    /// 20 ms to hand the current tick to subscribers that joined meanwhile (history + wake-up).
    fn slice(&self, until: Instant, tick_deadline: Instant) -> Instant {
        if until <= tick_deadline {
            return until;
        }
        if artemis_bus::termination_requested() {
            return Instant::now(); // stop waiting; the caller's loop ends on the deadline
        }
        self.js_pub.refresh();
        self.imu_pub.refresh();
        self.gt_pub.refresh();
        until.min(Instant::now() + Duration::from_millis(20))
    }

    /// Real-time tick: publish tick k, sleep to the end of its 1 ms slot, apply the newest
    /// command, step.
    pub fn tick_realtime(&mut self) -> Result<TickReport, RunnerError> {
        let dt = Duration::from_secs_f64(self.sim.timestep());
        let slot_end = *self.next_slot.get_or_insert_with(|| Instant::now() + dt);
        self.publish()?;
        let now = Instant::now();
        if now < slot_end {
            std::thread::sleep(slot_end - now);
        } else {
            self.counters.overruns += 1;
        }
        // Absolute schedule; after a long stall, restart it instead of sprinting to catch up.
        let next = slot_end + dt;
        self.next_slot = Some(if Instant::now() > next + 10 * dt {
            Instant::now() + dt
        } else {
            next
        });
        let (_, c_ok) = self.drain_commands()?;
        let (_, s_ok) = self.drain_safety()?;
        let decision = self.apply();
        Ok(TickReport {
            tick: self.tick - 1,
            decision,
            controller_answered: c_ok,
            safety_answered: s_ok,
        })
    }

    fn apply(&mut self) -> Decision {
        let k = self.tick;
        let d = self.guard.decide(k, None);
        match (d.applied, self.guard.command()) {
            (AppliedMode::Command | AppliedMode::Off | AppliedMode::Damping, Some(cmd)) => {
                self.drive.targets(d.mode, cmd, &mut self.targets)
            }
            _ => self.drive.damping_targets(&mut self.targets),
        }
        self.gt.applied_mode = d.applied.as_u8();
        self.gt.command_age_ticks = d.command_age.unwrap_or(u64::MAX);
        if self.held && d.applied == AppliedMode::Command && self.await_rearm == RearmWait::No {
            self.held = false;
        }
        while let Ok(Some(c)) = self.sim_cmd_sub.receive() {
            match self.command(&c) {
                Ok(()) => eprintln!(
                    "artemis-sim: tick {k}: {}",
                    c.action().map(|a| a.name()).unwrap_or("?")
                ),
                Err(e) => eprintln!("artemis-sim: tick {k}: refusing sim command: {e}"),
            }
        }
        // Pushes that arrived are applied from this step on; errors are counted in `pusher`.
        while let Ok(Some(p)) = self.push_sub.receive() {
            let _ = self.pusher.offer(&mut self.sim, &p);
        }
        self.sim.step(&self.targets);
        // Say when limbs start touching each other (once per episode, naming the first pair).
        let (n, pair) = self.sim.self_contacts();
        if n > 0
            && !self.touching
            && let Some((a, b)) = pair
        {
            log_line(format_args!(
                "artemis-sim: tick {k}: self-contact {}/{} ({n} contacts)",
                self.sim.body_name(a),
                self.sim.body_name(b)
            ));
        }
        self.touching = n > 0;
        // Likewise when a link other than the feet starts touching the ground or the terrain.
        let (n, link) = self.sim.ground_contacts_off_the_feet();
        if n > 0
            && !self.grounded
            && let Some(b) = link
        {
            log_line(format_args!(
                "artemis-sim: tick {k}: {} touches the ground ({n} contacts)",
                self.sim.body_name(b)
            ));
        }
        self.grounded = n > 0;
        self.pusher.after_step(&mut self.sim);
        self.sim.applied_torque(&mut self.tau);
        if self.held {
            self.sim.restore_held();
        }
        self.gt.held = self.held as u8;
        self.gt.resets = self.counters.resets;
        self.tick += 1;
        self.counters.ticks += 1;
        d
    }
}

/// A diagnostic line on standard error from the 1 kHz step. Straight to the unbuffered stderr,
/// which formats without allocating (`eprintln!` goes through the test harness's output
/// capture when there is one, and that grows a buffer); errors are dropped, as for any log.
fn log_line(args: std::fmt::Arguments) {
    use std::io::Write;
    let mut e = std::io::stderr().lock();
    let _ = e.write_fmt(args);
    let _ = e.write_all(b"\n");
}
