//! The iceoryx2 [`Link`]: subscribes to safety status (and to the data services used for
//! readiness), publishes the operator commands, and removes dead nodes' resources.

use crate::link::Link;
use crate::protocol::{RobotInfo, SafetyInfo, TripInfo};
use crate::setpoint;
use artemis_bus::{Bus, BusConfig, Publisher, Subscriber};
use artemis_msgs::{
    ControllerStatus, ImuSample, JOINT_NAMES, JointCommand, JointState, Message, NO_JOINT,
    OperatorCommand, SafetyState, SafetyStatus, SimCommand, SimGroundTruth,
};
use artemis_safety::Rule;
use std::time::{Duration, Instant};

/// Last arrival of a new sample on a service.
struct Seen<M: Message> {
    sub: Subscriber<M>,
    last_new: Option<Instant>,
    last: Option<M>,
}

impl<M: Message> Seen<M> {
    fn open(bus: &Bus) -> Result<Self, String> {
        let mut s = Seen {
            sub: bus.subscriber::<M>().map_err(|e| e.to_string())?,
            last_new: None,
            last: None,
        };
        // The history sample predates us: consume it without counting it as "new".
        if let Ok(Some(m)) = s.sub.latest() {
            s.last = Some(m);
        }
        Ok(s)
    }
    fn poll(&mut self) {
        if let Ok(Some(m)) = self.sub.latest() {
            self.last = Some(m);
            self.last_new = Some(Instant::now());
        }
    }
    fn new_since(&self, t: Instant) -> bool {
        self.last_new.is_some_and(|x| x > t)
    }
}

/// The supervisor's bus link.
pub struct BusLink {
    bus: Bus,
    config: BusConfig,
    operator: Publisher<OperatorCommand>,
    sim_command: Publisher<SimCommand>,
    truth: Seen<SimGroundTruth>,
    safety: Seen<SafetyStatus>,
    joint_state: Seen<JointState>,
    imu: Seen<ImuSample>,
    command: Seen<JointCommand>,
    controller: Seen<ControllerStatus>,
    last_trip: Option<TripInfo>,
}

impl BusLink {
    /// Opens node `artemis-supervisor` on the bus given by `ARTEMIS_IOX_PREFIX`/`ARTEMIS_IOX_ROOT`
    /// (the children inherit the same environment, so they all meet on one bus).
    pub fn open() -> Result<BusLink, String> {
        let config = BusConfig::from_env();
        // A dead supervisor from an earlier run may still hold the operator publisher slot.
        let _ = artemis_bus::cleanup_dead_nodes(&config);
        let bus = Bus::open("artemis-supervisor", &config).map_err(|e| e.to_string())?;
        Ok(BusLink {
            operator: bus
                .publisher::<OperatorCommand>()
                .map_err(|e| e.to_string())?,
            sim_command: bus.publisher::<SimCommand>().map_err(|e| e.to_string())?,
            truth: Seen::open(&bus)?,
            safety: Seen::open(&bus)?,
            joint_state: Seen::open(&bus)?,
            imu: Seen::open(&bus)?,
            command: Seen::open(&bus)?,
            controller: Seen::open(&bus)?,
            bus,
            config,
            last_trip: None,
        })
    }
}

fn state_name(s: &SafetyStatus) -> &'static str {
    match s.state() {
        Ok(SafetyState::Ok) => "OK",
        Ok(SafetyState::HaltDamping) => "HALT_DAMPING",
        Err(_) => "invalid",
    }
}

impl Link for BusLink {
    fn poll(&mut self) {
        self.safety.poll();
        self.joint_state.poll();
        self.imu.poll();
        self.command.poll();
        self.controller.poll();
        self.truth.poll();
        if let Some(s) = &self.safety.last {
            let latched = s.state() == Ok(SafetyState::HaltDamping);
            if s.check != 0 && latched {
                let joint = (s.joint != NO_JOINT)
                    .then(|| JOINT_NAMES.get(s.joint as usize).map(|n| n.to_string()))
                    .flatten();
                self.last_trip = Some(TripInfo {
                    check: Rule::from_code(s.check)
                        .map(|r| r.name().to_string())
                        .unwrap_or_else(|| format!("check #{}", s.check)),
                    code: s.check,
                    joint,
                    value: s.value,
                    threshold: s.threshold,
                    tick: s.trip_tick,
                    latency_ticks: (s.last_valid_command_seq != 0)
                        .then(|| s.trip_tick.saturating_sub(s.last_valid_command_seq)),
                    reason: s.reason().to_string(),
                    latched: true,
                });
            } else if !latched && let Some(t) = &mut self.last_trip {
                t.latched = false;
            }
        }
    }

    fn safety(&self) -> Option<SafetyInfo> {
        let s = self.safety.last.as_ref();
        let age = self.safety.last_new.map(|t| t.elapsed());
        Some(SafetyInfo {
            alive: age.is_some_and(|a| a < Duration::from_millis(500)),
            state: s.map(state_name).unwrap_or("unknown").to_string(),
            tick: s.map(|s| s.tick).unwrap_or(0),
            heartbeat: s.map(|s| s.heartbeat).unwrap_or(0),
            age_ms: age.map(|a| a.as_secs_f64() * 1e3),
            last_trip: self.last_trip.clone(),
        })
    }

    fn robot(&self) -> Option<RobotInfo> {
        let c = self.controller.last.as_ref();
        Some(RobotInfo {
            controller_state: c
                .and_then(|c| c.state().ok())
                .map(|s| s.name().to_string())
                .unwrap_or_else(|| "unknown".into()),
            controller_alive: self
                .controller
                .last_new
                .is_some_and(|t| t.elapsed() < Duration::from_millis(500)),
            joint_state_tick: self.joint_state.last.as_ref().map(|j| j.header.seq),
            setpoint: c.map(setpoint::in_force),
            wbc: c.map(setpoint::wbc),
        })
    }

    fn enabled(&self) -> bool {
        true
    }

    fn send_operator(&mut self, m: &OperatorCommand) -> Result<u64, String> {
        self.operator.publish(m).map_err(|e| e.to_string())
    }

    fn controller_status(&self) -> Option<(ControllerStatus, Instant)> {
        Some((self.controller.last?, self.controller.last_new?))
    }

    fn send_sim(&mut self, m: &SimCommand) -> Result<u64, String> {
        self.sim_command.publish(m).map_err(|e| e.to_string())
    }

    fn sim_truth(&self) -> Option<(SimGroundTruth, Instant)> {
        Some((self.truth.last?, self.truth.last_new?))
    }

    fn cleanup_dead_nodes(&mut self) -> Option<String> {
        let r = self.bus.cleanup_dead_nodes();
        let r2 = artemis_bus::cleanup_dead_nodes(&self.config).unwrap_or_default();
        let (cleaned, failed) = (r.cleaned + r2.cleaned, r.failed + r2.failed);
        (cleaned + failed > 0).then(|| {
            format!(
                "iceoryx2: removed {cleaned} dead node(s){}",
                if failed > 0 {
                    format!(", {failed} could not be removed")
                } else {
                    String::new()
                }
            )
        })
    }

    fn service_ready(&mut self, service: &str, since: Instant) -> bool {
        match service {
            s if s == JointState::SERVICE => self.joint_state.new_since(since),
            s if s == ImuSample::SERVICE => self.imu.new_since(since),
            s if s == SafetyStatus::SERVICE => self.safety.new_since(since),
            s if s == JointCommand::SERVICE => self.command.new_since(since),
            s if s == ControllerStatus::SERVICE => self.controller.new_since(since),
            _ => false,
        }
    }
}
