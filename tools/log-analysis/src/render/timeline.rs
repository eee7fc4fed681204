//! What each video frame shows, read from the log: the measured joint angles and contact
//! forces of the last joint state at or before the frame's robot time, the base pose of that
//! tick (ground truth or estimate), the controller's and safety's state, the planned footstep,
//! the CoM target, and a push being applied.

use super::{BaseChoice, RenderError};
use artemis_log::encode::topic;
use artemis_log::read::LogFile;
use artemis_msgs::{
    ControllerStatus, FsmState, JointState, N_JOINTS, SafetyState, SafetyStatus, SimGroundTruth,
    SimPush,
};
use serde_json::Value;
use std::collections::HashMap;

/// Everything one frame draws.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Robot time of the frame, s.
    pub t: f64,
    /// Joint angles, rad, `JOINT_NAMES` order.
    pub q: [f64; N_JOINTS],
    /// Base position in the world, m.
    pub base_position: [f64; 3],
    /// Base orientation `[x, y, z, w]`.
    pub base_quat: [f64; 4],
    /// Toe and heel contact-sensor forces `[left, right]`, N.
    pub toe_force: [f64; 2],
    /// See `toe_force`.
    pub heel_force: [f64; 2],
    /// The swing foot's planned footstep (world of the drawn base), m.
    pub footstep: Option<[f64; 3]>,
    /// The whole-body controller's CoM target (world of the drawn base), m.
    pub com_target: Option<[f64; 3]>,
    /// Force of a push being applied now, world, N.
    pub push: Option<[f64; 3]>,
    /// Controller behaviour and WALK phase, if the log has controller statuses.
    pub behaviour: Option<(FsmState, u8)>,
    /// Safety state and the trip's reason, if the log has safety statuses.
    pub safety: Option<(SafetyState, String)>,
}

#[derive(Debug, Clone)]
struct Tick {
    t: f64,
    q: [f64; N_JOINTS],
    toe: [f64; 2],
    heel: [f64; 2],
    base: [f64; 7],
    footstep: Option<[f64; 3]>,
    com_target: Option<[f64; 3]>,
    behaviour: Option<(FsmState, u8)>,
    safety: Option<(SafetyState, String)>,
}

/// The log as frames can be drawn from it.
#[derive(Debug, Clone)]
pub struct Timeline {
    ticks: Vec<Tick>,
    /// `(start, end, force)` of each valid push, robot time, s.
    pushes: Vec<(f64, f64, [f64; 3])>,
    /// Where the base pose comes from.
    pub base: BaseChoice,
}

fn arr<const N: usize>(v: &Value) -> Option<[f64; N]> {
    let mut out = [0.0; N];
    for (i, o) in out.iter_mut().enumerate() {
        *o = v.get(i)?.as_f64()?;
    }
    out.iter().all(|x| x.is_finite()).then_some(out)
}

/// A point, or None for the all-zero "not reported".
fn point(v: &Value) -> Option<[f64; 3]> {
    arr::<3>(v).filter(|p| *p != [0.0; 3])
}

/// `f` of every message on `topic` with a `key`, by that key. Messages are parsed one at a
/// time into what `f` keeps, so a long log never holds all its JSON at once.
fn by_key<T>(log: &LogFile, topic: &str, key: &str, f: impl Fn(&Value) -> T) -> HashMap<u64, T> {
    log.topic(topic)
        .filter_map(|m| serde_json::from_slice::<Value>(&m.data).ok())
        .filter_map(|v| v[key].as_u64().map(|k| (k, f(&v))))
        .collect()
}

fn pose(v: &Value) -> Option<[f64; 7]> {
    let (p, q) = (arr::<3>(&v["base_position"])?, arr::<4>(&v["base_quat"])?);
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    (n > 0.5).then(|| [p[0], p[1], p[2], q[0] / n, q[1] / n, q[2] / n, q[3] / n])
}

/// What a frame takes from a controller status.
struct Status {
    pose: Option<[f64; 7]>,
    behaviour: Option<(FsmState, u8)>,
    footstep: Option<[f64; 3]>,
    com_target: Option<[f64; 3]>,
}

fn status(c: &Value) -> Status {
    Status {
        pose: pose(c),
        behaviour: c["state"]
            .as_u64()
            .and_then(|s| FsmState::try_from(s as u8).ok())
            .map(|s| (s, c["walk_phase"].as_u64().unwrap_or(0) as u8)),
        footstep: point(&c["footstep"]),
        com_target: point(&c["com_target"]),
    }
}

/// A joint state: log time, seq, robot time, q, toe and heel forces.
type Row = (u64, u64, f64, [f64; N_JOINTS], [f64; 2], [f64; 2]);

impl Timeline {
    /// Lines the log up per joint-state tick. `base` picks the pose source; `Auto` is the
    /// ground truth when the log has it (a sim log), else the estimate (a hardware log).
    pub fn from_log(log: &LogFile, base: BaseChoice) -> Result<Timeline, RenderError> {
        let js_topic = topic::<JointState>();
        let mut rows: Vec<Row> = log
            .topic(js_topic)
            .filter_map(|m| {
                let v: Value = serde_json::from_slice(&m.data).ok()?;
                Some((
                    m.log_time,
                    v["seq"].as_u64()?,
                    v["robot_time_ns"].as_u64()? as f64 * 1e-9,
                    arr::<N_JOINTS>(&v["q"])?,
                    arr(&v["toe_force"]).unwrap_or([0.0; 2]),
                    arr(&v["heel_force"]).unwrap_or([0.0; 2]),
                ))
            })
            .collect();
        if rows.is_empty() {
            return Err(RenderError::Missing(format!(
                "no joint states (no messages on {js_topic} with a seq, robot time and finite q)"
            )));
        }
        let gt = by_key(log, topic::<SimGroundTruth>(), "seq", pose);
        let cs = by_key(log, topic::<ControllerStatus>(), "tick", status);
        let ss = by_key(log, topic::<SafetyStatus>(), "tick", |s| {
            s["state"]
                .as_u64()
                .and_then(|x| SafetyState::try_from(x as u8).ok())
                .map(|x| (x, s["reason"].as_str().unwrap_or("").to_owned()))
        });
        let base = match base {
            BaseChoice::Auto if !gt.is_empty() => BaseChoice::Truth,
            BaseChoice::Auto => BaseChoice::Estimate,
            b => b,
        };
        let source_pose = |seq: u64| match base {
            BaseChoice::Truth => gt.get(&seq).copied().flatten(),
            _ => cs.get(&seq).and_then(|c| c.pose),
        };
        let any_pose = match base {
            BaseChoice::Truth => gt.values().any(|p| p.is_some()),
            _ => cs.values().any(|c| c.pose.is_some()),
        };
        if !any_pose {
            let (what, source_topic) = match base {
                BaseChoice::Truth => ("ground-truth base pose", topic::<SimGroundTruth>()),
                _ => ("estimated base pose", topic::<ControllerStatus>()),
            };
            return Err(RenderError::Missing(format!(
                "no {what} (no valid messages on {source_topic}){}",
                if base == BaseChoice::Estimate && !gt.is_empty() {
                    "; the ground truth is there, drop --base estimate"
                } else {
                    ""
                }
            )));
        }
        rows.sort_by_key(|r| r.1);
        let mut ticks = Vec::with_capacity(rows.len());
        let (mut last_base, mut behaviour, mut safety) = (None, None, None);
        let mut robot_clock: Vec<(u64, f64)> = Vec::with_capacity(rows.len());
        for &(log_time, seq, t, q, toe, heel) in &rows {
            robot_clock.push((log_time, t));
            if let Some(b) = source_pose(seq) {
                last_base = Some(b);
            }
            let c = cs.get(&seq);
            if let Some(c) = c {
                behaviour = c.behaviour;
            }
            if let Some(s) = ss.get(&seq) {
                safety = s.clone();
            }
            // Until the first base pose there is nothing to place the model at.
            let Some(b) = last_base else { continue };
            // The controller's targets are in the estimator's world; against ground truth
            // they move by the base position error (as in the analysis).
            let shift = match (base, c.and_then(|c| c.pose)) {
                (BaseChoice::Truth, Some(e)) => [b[0] - e[0], b[1] - e[1], b[2] - e[2]],
                _ => [0.0; 3],
            };
            let moved = |p: [f64; 3]| [p[0] + shift[0], p[1] + shift[1], p[2] + shift[2]];
            ticks.push(Tick {
                t,
                q,
                toe,
                heel,
                base: b,
                footstep: c.and_then(|c| c.footstep).map(moved),
                com_target: c.and_then(|c| c.com_target).map(moved),
                behaviour,
                safety: safety.clone(),
            });
        }
        if ticks.is_empty() {
            return Err(RenderError::Missing(
                "no joint state with a base pose at or before it".into(),
            ));
        }
        ticks.sort_by(|a, b| a.t.total_cmp(&b.t));
        // A push is stamped on the publisher's clock; it starts at the first joint state
        // stamped after it (the sim applies it from its next step).
        robot_clock.sort_by_key(|r| r.0);
        let pushes = log
            .json(topic::<SimPush>())
            .into_iter()
            .filter(|(_, v)| v["valid"].as_str() == Some("ok"))
            .filter_map(|(stamp, v)| {
                let force = arr::<3>(&v["force"])?;
                let d = v["duration_s"].as_f64()?;
                let i = robot_clock.partition_point(|r| r.0 < stamp);
                let t0 = robot_clock.get(i)?.1;
                Some((t0, t0 + d, force))
            })
            .collect();
        Ok(Timeline {
            ticks,
            pushes,
            base,
        })
    }

    /// Robot time of the first and last drawable tick, s.
    pub fn span(&self) -> (f64, f64) {
        (self.ticks[0].t, self.ticks[self.ticks.len() - 1].t)
    }

    /// Pushes `(start, end, force)`, robot time.
    pub fn pushes(&self) -> &[(f64, f64, [f64; 3])] {
        &self.pushes
    }

    /// The frame at robot time `t`: the last tick at or before it (the first tick before the
    /// start).
    pub fn frame(&self, t: f64) -> Frame {
        let i = self.ticks.partition_point(|k| k.t <= t).saturating_sub(1);
        let k = &self.ticks[i];
        Frame {
            t,
            q: k.q,
            base_position: [k.base[0], k.base[1], k.base[2]],
            base_quat: [k.base[3], k.base[4], k.base[5], k.base[6]],
            toe_force: k.toe,
            heel_force: k.heel,
            footstep: k.footstep,
            com_target: k.com_target,
            push: self
                .pushes
                .iter()
                .find(|(a, b, _)| (*a..*b).contains(&t))
                .map(|p| p.2),
            behaviour: k.behaviour,
            safety: k.safety.clone(),
        }
    }
}
