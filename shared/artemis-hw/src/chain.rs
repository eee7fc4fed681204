//! One chain per thread: bring-up, then one BULK_COMM per tick that writes torque_enable and the
//! mode-3 goals and reads position, velocity and current of every device.

use artemis_msgs::{CommandMode, JointCommand, JointState, N_JOINTS};
use bear::bringup::{BringUpError, Expected, Found, check_chain};
use bear::bulk::MAX_BULK_DEVICES;
use bear::impedance::{ActuatorMap, JointCommand as ImpCommand, JointMeasurement};
use bear::{
    BulkCycle, Bus, ConfigReg, DeviceReply, Mode, RegValue, StatusReg, TorqueEnable, Transport,
};

use crate::config::{ChainId, HwConfig};

/// Bit set in `JointState::error[i]` when the actuator gave no valid reply this tick (the BEAR
/// error bits occupy 0..6).
pub const NO_REPLY: u8 = 0x80;

const READ: [StatusReg; 3] = [
    StatusReg::PresentPosition,
    StatusReg::PresentVelocity,
    StatusReg::PresentIq,
];
const WRITE: [StatusReg; 4] = [
    StatusReg::TorqueEnable,
    StatusReg::GoalPosition,
    StatusReg::GoalVelocity,
    StatusReg::GoalIq,
];

/// Errors setting up a chain.
#[derive(Debug, thiserror::Error)]
pub enum ChainError {
    /// Too many devices or a bad layout.
    #[error("chain {chain}: {detail}")]
    Layout {
        /// Chain.
        chain: &'static str,
        /// What.
        detail: String,
    },
    /// Bring-up refused.
    #[error(transparent)]
    BringUp(#[from] BringUpError),
    /// Bus error while configuring.
    #[error("chain {chain}: configuring actuator {id}: {source}")]
    Bus {
        /// Chain.
        chain: &'static str,
        /// Actuator.
        id: u8,
        /// Cause.
        source: bear::BearError,
    },
}

/// Outcome of one tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CycleReport {
    /// Devices with a valid reply.
    pub ok: usize,
    /// Devices without.
    pub failed: usize,
    /// Largest consecutive-miss count of any device.
    pub worst_missed: u32,
    /// Devices whose reply carried fault bits.
    pub faulted: usize,
}

struct JointSlot {
    index: usize,
    id: u8,
    map: ActuatorMap,
    meas: JointMeasurement,
    rotor_pos: f32,
}

/// A chain's devices, its preallocated bulk cycle and its bus.
pub struct ChainRunner<T: Transport> {
    /// Which chain.
    pub chain: ChainId,
    bus: Bus<T>,
    cycle: BulkCycle,
    joints: Vec<JointSlot>,
    sensors: Vec<(usize, u8, f64)>,
    device_kp: f64,
    device_kd: f64,
    watchdog_timeout: u32,
    missed: [u32; MAX_BULK_DEVICES],
    toe: [f64; 2],
    heel: [f64; 2],
}

impl<T: Transport> ChainRunner<T> {
    /// Lay out `chain` from `cfg` on `bus`.
    pub fn new(chain: ChainId, bus: Bus<T>, cfg: &HwConfig) -> Result<Self, ChainError> {
        let joints: Vec<JointSlot> = cfg
            .chain_joints(chain)
            .map(|j| JointSlot {
                index: j.index,
                id: j.id,
                map: j.map,
                meas: JointMeasurement::default(),
                rotor_pos: 0.0,
            })
            .collect();
        let sensors = if chain == ChainId::Lower {
            cfg.contact_sensors.clone()
        } else {
            Vec::new()
        };
        let ids: Vec<u8> = joints
            .iter()
            .map(|j| j.id)
            .chain(sensors.iter().map(|s| s.1))
            .collect();
        let cycle = BulkCycle::new(&ids, &READ, &WRITE).map_err(|e| ChainError::Layout {
            chain: chain.name(),
            detail: format!("{} devices: {e}", ids.len()),
        })?;
        Ok(ChainRunner {
            chain,
            bus,
            cycle,
            joints,
            sensors,
            device_kp: cfg.actuator.device_kp,
            device_kd: cfg.actuator.device_kd,
            watchdog_timeout: cfg.actuator.watchdog_timeout,
            missed: [0; MAX_BULK_DEVICES],
            toe: [0.0; 2],
            heel: [0.0; 2],
        })
    }

    /// Bus counters.
    pub fn stats(&self) -> bear::BusStats {
        self.bus.stats()
    }

    /// The bus.
    pub fn bus_mut(&mut self) -> &mut Bus<T> {
        &mut self.bus
    }

    /// Bring-up: every device answers a ping without faults; actuators are disabled, set to
    /// mode 3 with the configured force gains, read back, and left damping.
    pub fn bring_up(&mut self) -> Result<Vec<Found>, ChainError> {
        let name = |i: usize| artemis_joints::JOINT_NAMES[i].to_string();
        let mut all: Vec<Expected> = self
            .joints
            .iter()
            .map(|j| Expected {
                id: j.id,
                name: name(j.index),
                mode: None,
            })
            .collect();
        all.extend(self.sensors.iter().map(|s| Expected {
            id: s.1,
            name: format!("{} contact sensor", artemis_joints::FOOT_NAMES[s.0]),
            mode: None,
        }));
        let chain = self.chain.name();
        // AOS recovery: a latched fault (e.g. a watchdog trip from an earlier run) is cleared by
        // torque_enable = 0 and a re-ping, a few times. A physical E-stop stays and is refused.
        for e in &all {
            for _ in 0..3 {
                match self.bus.ping(e.id) {
                    Ok(p) if p.error.has_fault() => {
                        let _ = self.bus.set_torque_enable(e.id, TorqueEnable::Disabled);
                        std::thread::sleep(std::time::Duration::from_millis(20));
                    }
                    _ => break,
                }
            }
        }
        check_chain(&mut self.bus, chain, &all)?;
        for j in &self.joints {
            let g = j.map.device_gains(self.device_kp, self.device_kd);
            let err = |source| ChainError::Bus {
                chain,
                id: j.id,
                source,
            };
            self.bus
                .set_torque_enable(j.id, TorqueEnable::Disabled)
                .map_err(err)?;
            self.bus
                .write_config(
                    j.id,
                    &[
                        (ConfigReg::Mode, RegValue::U32(Mode::DirectForce as u32)),
                        (ConfigReg::PGainForce, RegValue::F32(g.p_gain_force)),
                        (ConfigReg::DGainForce, RegValue::F32(g.d_gain_force)),
                    ],
                )
                .map_err(err)?;
            if self.watchdog_timeout > 0 {
                self.bus
                    .write_config(
                        j.id,
                        &[(
                            ConfigReg::WatchdogTimeout,
                            RegValue::U32(self.watchdog_timeout),
                        )],
                    )
                    .map_err(err)?;
            }
        }
        let mut act: Vec<Expected> = all[..self.joints.len()].to_vec();
        for e in &mut act {
            e.mode = Some(Mode::DirectForce);
        }
        let found = check_chain(&mut self.bus, chain, &act)?;
        for j in &self.joints {
            let err = |source| ChainError::Bus {
                chain,
                id: j.id,
                source,
            };
            self.bus
                .set_torque_enable(j.id, TorqueEnable::Damping)
                .map_err(err)?;
            // Writes have no reply: read the state back so a lost write is caught here.
            let mut te = [RegValue::U32(0)];
            self.bus
                .read_status(j.id, &[StatusReg::TorqueEnable], &mut te)
                .map_err(err)?;
            if te[0] != RegValue::U32(TorqueEnable::Damping as u32) {
                return Err(ChainError::Layout {
                    chain,
                    detail: format!(
                        "actuator {} reads torque_enable {:?} after being set to damping (3)",
                        j.id, te[0]
                    ),
                });
            }
        }
        Ok(found)
    }

    /// One tick: goals from `cmd` in `mode`, one bulk cycle, results into `state` (only this
    /// chain's joints and, on the lower chain, the contact forces). Allocation-free.
    pub fn cycle(
        &mut self,
        mode: CommandMode,
        cmd: &JointCommand,
        state: &mut JointState,
    ) -> Result<CycleReport, bear::BearError> {
        for (d, j) in self.joints.iter().enumerate() {
            let i = j.index;
            let (te, goal) = match mode {
                CommandMode::Command => {
                    let c = ImpCommand {
                        q_des: cmd.q_des[i],
                        dq_des: cmd.dq_des[i],
                        tau_ff: cmd.tau_ff[i],
                        kp: cmd.kp[i],
                        kd: cmd.kd[i],
                    };
                    match j.map.goal(&c, self.device_kp, self.device_kd, &j.meas) {
                        Ok(g) => (TorqueEnable::Enabled, g),
                        // Validated upstream; a bad joint command damps that joint.
                        Err(_) => (TorqueEnable::Damping, hold(j.rotor_pos)),
                    }
                }
                CommandMode::Damping => (TorqueEnable::Damping, hold(j.rotor_pos)),
                CommandMode::Off => (TorqueEnable::Disabled, hold(j.rotor_pos)),
            };
            self.cycle.set_write(d, 0, RegValue::U32(te as u32));
            self.cycle
                .set_write(d, 1, RegValue::F32(goal.goal_position));
            self.cycle
                .set_write(d, 2, RegValue::F32(goal.goal_velocity));
            self.cycle.set_write(d, 3, RegValue::F32(goal.goal_iq));
        }
        let nj = self.joints.len();
        for k in 0..self.sensors.len() {
            self.cycle.set_write(nj + k, 0, RegValue::U32(0));
        }
        self.bus.bulk(&mut self.cycle)?;
        let mut r = CycleReport::default();
        for (d, reply) in self.cycle.replies().iter().enumerate() {
            match reply {
                DeviceReply::Ok(e) => {
                    r.ok += 1;
                    self.missed[d] = 0;
                    if e.has_fault() {
                        r.faulted += 1;
                    }
                    let v = |k| {
                        self.cycle
                            .read_value(d, k)
                            .map(|v| v.as_f32())
                            .unwrap_or(0.0)
                    };
                    let (p, w, iq) = (v(0), v(1), v(2));
                    if d < nj {
                        let j = &mut self.joints[d];
                        j.rotor_pos = p;
                        j.meas = j.map.measurement(p, w, iq);
                        state.q[j.index] = j.meas.q;
                        state.dq[j.index] = j.meas.dq;
                        state.tau[j.index] = j.meas.tau;
                        state.error[j.index] = e.0 & 0x7F;
                    } else {
                        let (foot, _, scale) = self.sensors[d - nj];
                        self.toe[foot] = p as f64 * scale;
                        self.heel[foot] = w as f64 * scale;
                    }
                }
                _ => {
                    r.failed += 1;
                    self.missed[d] = self.missed[d].saturating_add(1);
                    if d < nj {
                        state.error[self.joints[d].index] |= NO_REPLY;
                    }
                }
            }
            r.worst_missed = r.worst_missed.max(self.missed[d]);
        }
        if self.chain == ChainId::Lower && !self.sensors.is_empty() {
            state.toe_force = self.toe;
            state.heel_force = self.heel;
        }
        Ok(r)
    }

    /// Put every actuator in damping with individual writes (shutdown path).
    pub fn damp_all(&mut self) {
        for j in &self.joints {
            let _ = self.bus.set_torque_enable(j.id, TorqueEnable::Damping);
        }
    }

    /// [`ChainRunner::damp_all`], then reads each actuator's torque-enable register back:
    /// `(confirmed in damping, actuators)`. The path when the other chain is lost, so the
    /// process can say whether this chain is safe before it exits.
    pub fn damp_all_confirmed(&mut self) -> (usize, usize) {
        self.damp_all();
        let mut confirmed = 0;
        for j in &self.joints {
            let mut out = [RegValue::U32(0)];
            if self
                .bus
                .read_status(j.id, &[StatusReg::TorqueEnable], &mut out)
                .is_ok()
                && out[0] == RegValue::U32(TorqueEnable::Damping as u32)
            {
                confirmed += 1;
            }
        }
        (confirmed, self.joints.len())
    }

    /// Canonical indices of this chain's joints.
    pub fn joint_indices(&self) -> impl Iterator<Item = usize> + '_ {
        self.joints.iter().map(|j| j.index)
    }
}

fn hold(rotor_pos: f32) -> bear::impedance::ActuatorGoal {
    bear::impedance::ActuatorGoal {
        goal_position: rotor_pos,
        goal_velocity: 0.0,
        goal_iq: 0.0,
    }
}

/// Every joint index appears in exactly one chain (checked by the config); this is the count.
pub const JOINTS: usize = N_JOINTS;
