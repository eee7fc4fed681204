//! The check suite: a list of checks built at start-up, iterated every tick without allocating.

use crate::checks::{
    ActuatorError, CommandFreshness, CommandSanity, ControllerHeartbeat, ImuFreshness, ImuLimits,
    JointLimitsMeasured, JointStateFinite, JointStateFreshness, JointVelocity, Oscillation,
    SelfCollision,
};
use crate::{
    Behaviour, Check, CheckContext, HaltLatch, JointLimits, LatchState, RearmError, SafetyConfig,
    Thresholds, TickInput, Trip,
};

/// Runs the registered checks each tick and drives the HALT_DAMPING latch.
pub struct SafetySuite {
    checks: Vec<Box<dyn Check>>,
    limits: JointLimits,
    thresholds: [Thresholds; crate::config::Behaviour::COUNT],
    behaviour: Behaviour,
    latch: HaltLatch,
    current: Option<Trip>,
    last_valid_command_seq: Option<u64>,
    tick: u64,
}

impl SafetySuite {
    /// An empty suite; add checks with [`SafetySuite::push`] before the loop starts.
    pub fn new(limits: JointLimits, config: &SafetyConfig) -> Self {
        SafetySuite {
            checks: Vec::with_capacity(32),
            limits,
            thresholds: config.thresholds,
            behaviour: config.default_behaviour,
            latch: HaltLatch::new(),
            current: None,
            last_valid_command_seq: None,
            tick: 0,
        }
    }

    /// Every check that needs no robot model, in priority order (the first trip on a tick is
    /// the reported one): joint-state validity and freshness, actuator error codes, command
    /// sanity, command freshness, controller heartbeat, IMU freshness, measured joint
    /// position/torque, joint velocity, IMU limits, oscillation.
    pub fn with_standard_checks(limits: JointLimits, config: &SafetyConfig) -> Self {
        let mut s = Self::new(limits, config);
        s.push(Box::new(JointStateFinite))
            .push(Box::new(JointStateFreshness))
            .push(Box::new(ActuatorError::new()))
            .push(Box::new(CommandSanity))
            .push(Box::new(CommandFreshness))
            .push(Box::new(ControllerHeartbeat))
            .push(Box::new(ImuFreshness))
            .push(Box::new(JointLimitsMeasured::new()))
            .push(Box::new(JointVelocity::new()))
            .push(Box::new(ImuLimits::new()))
            .push(Box::new(Oscillation::new()));
        s
    }

    /// The full suite of Section 3.1.4: [`SafetySuite::with_standard_checks`] plus
    /// self-collision (last: it is the most expensive and the rarest).
    pub fn with_all_checks(
        limits: JointLimits,
        config: &SafetyConfig,
        self_collision: SelfCollision,
    ) -> Self {
        let mut s = Self::with_standard_checks(limits, config);
        s.push(Box::new(self_collision));
        s
    }

    /// Appends a check (start-up only: this may allocate).
    pub fn push(&mut self, check: Box<dyn Check>) -> &mut Self {
        self.checks.push(check);
        self
    }

    /// Names of the registered checks, in order.
    pub fn check_names(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.checks.iter().map(|c| c.name())
    }

    /// Resets every check's internal state (e.g. after the joint-state stream restarted).
    pub fn reset_checks(&mut self) {
        for c in self.checks.iter_mut() {
            c.reset();
        }
    }

    /// Switches the active threshold set.
    pub fn set_behaviour(&mut self, b: Behaviour) {
        self.behaviour = b;
    }

    /// The active behaviour.
    pub fn behaviour(&self) -> Behaviour {
        self.behaviour
    }

    /// Evaluates every check on this tick (also while halted) and latches on the first trip.
    /// Returns the first trip of this tick, if any. Does not allocate.
    pub fn tick(&mut self, input: &TickInput) -> Option<Trip> {
        let ctx = CheckContext {
            limits: &self.limits,
            thresholds: &self.thresholds[self.behaviour.index()],
            behaviour: self.behaviour,
        };
        let mut first = None;
        for c in self.checks.iter_mut() {
            let v = c.evaluate(input, &ctx);
            if first.is_none() {
                first = v;
            }
        }
        self.tick = input.tick;
        self.current = first;
        match first {
            Some(t) => {
                self.latch.trip(t, input.tick, self.last_valid_command_seq);
            }
            None => {
                if let Some(c) = &input.command {
                    self.last_valid_command_seq = Some(c.source_seq);
                }
            }
        }
        first
    }

    /// Latches HALT_DAMPING for a reason found outside the check list (e.g. the process
    /// started while a controller was already commanding). Returns true if it newly latched.
    pub fn latch_external(&mut self, trip: Trip, tick: u64) -> bool {
        self.latch.trip(trip, tick, self.last_valid_command_seq)
    }

    /// Operator re-arm: accepted only if no check tripped on the latest tick.
    pub fn request_rearm(&mut self) -> Result<(), RearmError> {
        self.latch.rearm(self.current.as_ref())
    }

    /// Latch state (armed, or halted with the latching trip and tick).
    pub fn state(&self) -> &LatchState {
        self.latch.state()
    }

    /// The latch, with its counters.
    pub fn latch(&self) -> &HaltLatch {
        &self.latch
    }

    /// The first trip on the latest tick (the cause, if still present).
    pub fn current_trip(&self) -> Option<&Trip> {
        self.current.as_ref()
    }

    /// Tick of the latest evaluation.
    pub fn last_tick(&self) -> u64 {
        self.tick
    }

    /// Source seq of the last command that passed every check.
    pub fn last_valid_command_seq(&self) -> Option<u64> {
        self.last_valid_command_seq
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::limits::test_limits;
    use crate::{CommandMode, CommandView, Rule};
    use artemis_joints::N_JOINTS;

    pub(crate) fn config() -> SafetyConfig {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/safety.toml");
        // Lockstep thresholds: command_max_age_ticks = 2, as the latency tests assume.
        SafetyConfig::from_file(path, true).unwrap()
    }

    pub(crate) fn ctx_fixture() -> (JointLimits, Thresholds) {
        (test_limits(), *config().thresholds(Behaviour::Standing))
    }

    /// A nominal standing input at `tick` with a command computed from `source_seq`.
    pub(crate) fn input_with_command(tick: u64, source_seq: u64) -> TickInput {
        let mut q = [0.0; N_JOINTS];
        for leg in [0, 5] {
            q[leg + 2] = -0.4;
            q[leg + 3] = 1.0;
            q[leg + 4] = -0.6;
        }
        let mut i = TickInput {
            tick,
            joint_state_age_ms: Some(0.5),
            imu_age_ticks: Some(1),
            controller_heartbeat_age_ticks: Some(1),
            ..Default::default()
        };
        i.joint_state.q = q;
        i.command = Some(CommandView {
            source_seq,
            mode: CommandMode::Command,
            q_des: q,
            qd_des: [0.0; N_JOINTS],
            tau_ff: [5.0; N_JOINTS],
            kp: [300.0; N_JOINTS],
            kd: [10.0; N_JOINTS],
        });
        i
    }

    fn suite() -> SafetySuite {
        SafetySuite::with_standard_checks(test_limits(), &config())
    }

    #[test]
    fn controller_that_stops_latches_within_three_ticks_of_last_command() {
        let mut s = suite();
        // Lockstep: the command computed from tick t-1 is there when tick t is evaluated.
        for t in 1..=100 {
            assert_eq!(s.tick(&input_with_command(t, t - 1)), None);
        }
        // Controller killed after computing from tick 99: tick 101 (age 2) passes, 102 (age 3) trips.
        let last = 99;
        let mut tripped_at = None;
        for t in 101..=110 {
            if s.tick(&input_with_command(t, last)).is_some() && tripped_at.is_none() {
                tripped_at = Some(t);
            }
        }
        assert_eq!(tripped_at, Some(last + 3));
        match *s.state() {
            LatchState::Halted { trip, tick, .. } => {
                assert_eq!(trip.rule, Rule::CommandStale);
                assert_eq!(tick, last + 3);
            }
            LatchState::Armed => panic!("not halted"),
        }
        assert_eq!(s.state().latency_ticks(), Some(3));
    }

    #[test]
    fn nan_command_latches_on_the_tick_it_is_seen() {
        let mut s = suite();
        for t in 1..=10 {
            s.tick(&input_with_command(t, t - 1));
        }
        let mut i = input_with_command(11, 10);
        i.command.as_mut().unwrap().q_des[0] = f64::NAN;
        assert_eq!(s.tick(&i).unwrap().rule, Rule::CommandNonFinite);
        assert_eq!(s.state().latency_ticks(), Some(11 - 9));
    }

    #[test]
    fn latch_holds_until_rearm_and_rearm_needs_the_cause_gone() {
        let mut s = suite();
        s.tick(&input_with_command(1, 0));
        let mut bad = input_with_command(2, 1);
        bad.command.as_mut().unwrap().kp[3] = 1e6;
        s.tick(&bad);
        assert!(s.state().is_halted());
        // Good ticks do not clear it.
        for t in 3..50 {
            s.tick(&input_with_command(t, t - 1));
            assert!(s.state().is_halted(), "latch cleared itself at tick {t}");
        }
        // Cause present → refused, still halted, and the original trip is kept.
        s.tick(&bad);
        let e = s.request_rearm().unwrap_err();
        assert!(matches!(e, RearmError::CausePresent(t) if t.rule == Rule::CommandGainRange));
        assert!(s.state().is_halted());
        s.tick(&input_with_command(60, 60));
        match *s.state() {
            LatchState::Halted { tick, trip, .. } => {
                assert_eq!((tick, trip.rule), (2, Rule::CommandGainRange))
            }
            LatchState::Armed => panic!(),
        }
        // Cause gone → accepted.
        s.request_rearm().unwrap();
        assert_eq!(*s.state(), LatchState::Armed);
        assert_eq!(s.latch().rearm_count(), 1);
        assert_eq!(s.latch().trip_count(), 1);
    }

    #[test]
    fn a_restarted_controller_can_be_rearmed_once_its_commands_are_fresh() {
        let mut s = suite();
        for t in 1..=20 {
            s.tick(&input_with_command(t, t - 1));
        }
        for t in 21..=30 {
            s.tick(&input_with_command(t, 19));
        }
        assert!(s.state().is_halted());
        assert!(s.request_rearm().is_err());
        // New controller in PASSIVE: fresh commands with mode off.
        let mut i = input_with_command(31, 30);
        i.command.as_mut().unwrap().mode = CommandMode::Off;
        s.tick(&i);
        s.request_rearm().unwrap();
        assert!(!s.state().is_halted());
    }

    #[test]
    fn custom_checks_plug_in() {
        struct AlwaysAt(u64);
        impl Check for AlwaysAt {
            fn name(&self) -> &'static str {
                "always_at"
            }
            fn evaluate(&mut self, input: &TickInput, _: &CheckContext<'_>) -> Option<Trip> {
                (input.tick >= self.0).then_some(Trip {
                    rule: Rule::JointOscillation,
                    subject: crate::Subject::Joint(0),
                    quantity: crate::Quantity::Score,
                    value: 1.0,
                    threshold: 0.5,
                })
            }
        }
        let mut s = suite();
        s.push(Box::new(AlwaysAt(5)));
        assert_eq!(s.check_names().last(), Some("always_at"));
        for t in 1..5 {
            assert_eq!(s.tick(&input_with_command(t, t - 1)), None);
        }
        assert_eq!(
            s.tick(&input_with_command(5, 4)).unwrap().rule,
            Rule::JointOscillation
        );
    }
}
