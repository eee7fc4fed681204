//! A stepping session (WALK or RUN) on a lockstep stack, driven the way an operator drives it:
//! a 10 Hz stream of `OperatorCommand`s. Shared by the walking and running tests.
//!
//! "Falling" is the pelvis dropping below 0.6 m (standing height 0.88 m), any link other than
//! the feet touching the ground (`SimGroundTruth::non_foot_contacts`), or safety tripping.

use std::time::Duration;

use crate::{OperatorStream, Record, Stack};
use artemis_msgs::{
    ControllerStatus, FsmState, ModeRequest, OperatorCommand, SafetyState, SetpointField,
    SimGroundTruth,
};

/// Wall-clock bound of one `run_to`.
pub const TIMEOUT: Duration = Duration::from_secs(1500);

/// One stack at a time: two lockstep stacks (sim, safety, a two-thread controller each) on a
/// 2-core machine starve each other past the lockstep wait, and safety then trips on a stale
/// command.
pub static ONE_STACK: std::sync::Mutex<()> = std::sync::Mutex::new(());
/// Pelvis height below which the robot has fallen, m.
pub const FALL_HEIGHT: f64 = 0.6;

/// How a session failed ([`Session::first_failure`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Failure {
    /// The sim tick it happened on.
    pub tick: u64,
    /// What happened, as a sentence.
    pub what: String,
}

/// A stack, its operator stream, what it recorded and the command being streamed.
/// Field order is drop order: the operator stream's port goes before the stack, which then
/// removes the bus's files.
pub struct Session {
    op: OperatorStream,
    /// Everything seen on the bus.
    pub rec: Record,
    /// The operator command streamed at 10 Hz.
    pub cmd: OperatorCommand,
    /// The stack.
    pub s: Stack,
}

impl Session {
    /// A lockstep stack for `ticks`, asking for WALK.
    pub fn start(tag: &str, ticks: u64) -> Session {
        Session::from_stack(Stack::start_lockstep(tag, ticks, &[]))
    }

    /// A session on `s`, asking for WALK with zero velocity.
    pub fn from_stack(s: Stack) -> Session {
        let op = OperatorStream::new(&s);
        let mut cmd = OperatorCommand::default();
        cmd.set_mode_request(ModeRequest::Walk);
        cmd.fields =
            SetpointField::Vx as u32 | SetpointField::Vy as u32 | SetpointField::YawRate as u32;
        Session {
            s,
            op,
            rec: Record::default(),
            cmd,
        }
    }

    /// Sets the commanded velocity.
    pub fn velocity(&mut self, vx: f64, vy: f64, yaw_rate: f64) {
        self.cmd.vx = vx;
        self.cmd.vy = vy;
        self.cmd.yaw_rate = yaw_rate;
    }

    /// Runs until ground truth reaches `tick`, the operator command streaming at 10 Hz.
    pub fn run_to(&mut self, tick: u64) {
        self.op
            .run_to(&mut self.s, &mut self.rec, &mut self.cmd, tick, TIMEOUT);
    }

    /// The first tick the controller reported `state`.
    pub fn first_tick_in(&self, state: FsmState) -> u64 {
        self.rec
            .controller
            .iter()
            .find(|c| c.state() == Ok(state))
            .unwrap_or_else(|| {
                panic!(
                    "never reached {state:?}: {}\n{}",
                    self.s.log("controller"),
                    self.s.log("safety")
                )
            })
            .tick
    }

    /// Controller statuses of ticks in `[from, to]`.
    pub fn statuses(&self, from: u64, to: u64) -> impl Iterator<Item = &ControllerStatus> {
        self.rec
            .controller
            .iter()
            .filter(move |c| c.tick >= from && c.tick <= to)
    }

    /// Ground truth of ticks in `[from, to]`.
    pub fn truth(&self, from: u64, to: u64) -> Vec<&SimGroundTruth> {
        self.rec
            .truth
            .iter()
            .filter(|t| t.header.seq >= from && t.header.seq <= to)
            .collect()
    }

    /// The sim log's lines that contain `needle`, joined (for assertion messages).
    fn sim_log_lines(&self, needle: &str) -> String {
        self.s
            .log("sim")
            .lines()
            .filter(|l| l.contains(needle))
            .collect::<Vec<_>>()
            .join("; ")
    }

    /// No fall and no safety trip up to `until`; the controller in `state` from `from`.
    pub fn assert_walking(&self, from: u64, until: u64, state: FsmState) {
        self.assert_stepping(from, until, &[state]);
    }

    /// No fall and no safety trip up to `until`; the controller in one of `states` from
    /// `from`.
    pub fn assert_stepping(&self, from: u64, until: u64, states: &[FsmState]) {
        if let Some(f) = self.first_failure(from, until, states) {
            let log = if f.what.starts_with("safety tripped") {
                self.s.log("controller")
            } else {
                String::new()
            };
            panic!("{}\n{log}", f.what);
        }
    }

    /// The earliest way the session failed up to `until`, if any: a safety trip, a fall (the
    /// pelvis below [`FALL_HEIGHT`], or a link other than the feet on the ground), limbs
    /// touching each other, or the controller outside `states` from `from`.
    pub fn first_failure(&self, from: u64, until: u64, states: &[FsmState]) -> Option<Failure> {
        let mut found = Vec::new();
        if let Some(st) = self
            .rec
            .safety
            .iter()
            .find(|st| st.tick <= until && st.state() != Ok(SafetyState::Ok))
        {
            found.push(Failure {
                tick: st.tick,
                what: format!("safety tripped: {}", st.reason()),
            });
        }
        let bad = |t: &&SimGroundTruth| {
            t.base_position[2] <= FALL_HEIGHT || t.non_foot_contacts != 0 || t.self_contacts != 0
        };
        if let Some(t) = self
            .rec
            .truth
            .iter()
            .filter(|t| t.header.seq <= until)
            .find(bad)
        {
            let tick = t.header.seq;
            let what = if t.base_position[2] <= FALL_HEIGHT {
                format!("fell: pelvis at {:?} on tick {tick}", t.base_position)
            } else if t.non_foot_contacts != 0 {
                format!(
                    "fell: a link other than the feet touches the ground on tick {tick} (the sim log names it): {}",
                    self.sim_log_lines("touches the ground")
                )
            } else {
                // Limbs collide in the sim as on the robot: a swing through the other leg shows.
                format!(
                    "limbs touch each other on tick {tick} (the sim log names the pair): {}",
                    self.sim_log_lines("self-contact")
                )
            };
            found.push(Failure { tick, what });
        }
        if let Some(c) = self
            .statuses(from, until)
            .find(|c| !states.iter().any(|x| c.state() == Ok(*x)))
        {
            found.push(Failure {
                tick: c.tick,
                what: format!("left {states:?} on tick {}: {:?}", c.tick, c.state()),
            });
        }
        found.into_iter().min_by_key(|f| f.tick)
    }

    /// Mean ground-truth velocity `[vx, vy, yaw rate]` (world) over `[from, to]`.
    pub fn mean_velocity(&self, from: u64, to: u64) -> [f64; 3] {
        let tr = self.truth(from, to);
        let (a, b) = (tr.first().expect("truth"), tr.last().expect("truth"));
        let dt = (b.header.seq - a.header.seq) as f64 * 1e-3;
        // Unwrapped yaw over the window.
        let mut yaw_total = 0.0;
        for w in tr.windows(2) {
            let d = yaw(w[1].base_quat) - yaw(w[0].base_quat);
            yaw_total += (d + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
                - std::f64::consts::PI;
        }
        [
            (b.base_position[0] - a.base_position[0]) / dt,
            (b.base_position[1] - a.base_position[1]) / dt,
            yaw_total / dt,
        ]
    }

    /// The largest horizontal distance of the controller's CoM estimate from its CoM target
    /// over `[from, to]` (both in the estimator's world), m: a BALANCE that holds its CoM over
    /// the support keeps this to millimetres.
    pub fn max_com_error_xy(&self, from: u64, to: u64) -> f64 {
        self.statuses(from, to)
            .map(|c| {
                (c.com_position[0] - c.com_target[0]).hypot(c.com_position[1] - c.com_target[1])
            })
            .fold(0.0, f64::max)
    }

    /// Touchdowns (desired contact 0 → 1) in `[from, to]`.
    pub fn touchdowns(&self, from: u64, to: u64) -> usize {
        let mut prev: Option<[u8; 2]> = None;
        let mut n = 0;
        for c in self.statuses(from, to) {
            if let Some(p) = prev {
                n += (0..2)
                    .filter(|&f| p[f] == 0 && c.desired_contact[f] == 1)
                    .count();
            }
            prev = Some(c.desired_contact);
        }
        n
    }
}

impl Session {
    /// Flight phases in `[from, to]` from the true contact forces (the sim's toe and heel
    /// sensors, [`Stack::record_joints`] needed): `(first tick, ticks)` of each run of ticks
    /// on which no sensor reads above `force` N. A flight cut by the window's ends is left out.
    pub fn flights(&self, from: u64, to: u64, force: f64) -> Vec<(u64, u64)> {
        let mut out = vec![];
        let mut start: Option<u64> = None;
        let mut first = true;
        for j in self
            .rec
            .joints
            .iter()
            .filter(|j| j.header.seq >= from && j.header.seq <= to)
        {
            let airborne = j.toe_force.iter().chain(&j.heel_force).all(|f| *f <= force);
            match (airborne, start) {
                (true, None) if !first => start = Some(j.header.seq),
                (false, Some(s)) => {
                    out.push((s, j.header.seq - s));
                    start = None;
                }
                _ => {}
            }
            first = first && airborne;
        }
        out
    }
}

/// Yaw of a quaternion `[x, y, z, w]`.
pub fn yaw(q: [f64; 4]) -> f64 {
    let [x, y, z, w] = q;
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

/// `measured` within `share` of `wanted`.
pub fn within(measured: f64, wanted: f64, share: f64) -> bool {
    (measured - wanted).abs() <= share * wanted.abs()
}
