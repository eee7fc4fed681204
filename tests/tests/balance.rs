//! BALANCE on the whole-body controller in lockstep MuJoCo, the state estimate in the loop
//! (Sections 3.2.6, 4.2). The operator's requests come as the supervisor sends them: a 10 Hz stream of
//! `OperatorCommand`s carrying the mode as a level. The CoM is measured on ground truth: the
//! sim's base pose and the joint states through `artemis_model::center_of_mass`.

use std::time::Duration;

use artemis_integration::{OperatorStream, Record, Stack};
use artemis_msgs::{
    ControllerStatus, FsmState, JointState, ModeRequest, OperatorCommand, SafetyState,
    SetpointField, SimGroundTruth, SimPush,
};

const TIMEOUT: Duration = Duration::from_secs(900);

/// Impulse BALANCE survives in each horizontal direction without stepping (README, "Balance"):
/// 65 N for 0.1 s at the pelvis (6.5 N·s).
const PUSH_LIMIT_N: f64 = 65.0;
const PUSH_DURATION_S: f64 = 0.1;

/// A lockstep stack and the operator's 10 Hz stream.
/// Field order is drop order: the ports on the stack's bus go before the stack, which then
/// removes the bus's files.
struct Run {
    op: OperatorStream,
    push: artemis_bus::Publisher<SimPush>,
    rec: Record,
    cmd: OperatorCommand,
    s: Stack,
}

impl Run {
    fn start(tag: &str, ticks: u64) -> Run {
        let mut s = Stack::start_lockstep(tag, ticks, &[]);
        s.record_joints();
        let op = OperatorStream::new(&s);
        let push = s.bus.publisher::<SimPush>().expect("push publisher");
        let mut cmd = OperatorCommand::default();
        cmd.set_mode_request(ModeRequest::Balance);
        Run {
            s,
            op,
            push,
            rec: Record::default(),
            cmd,
        }
    }

    /// Runs until ground truth reaches `tick`, the operator command streaming at 10 Hz.
    fn run_to(&mut self, tick: u64) {
        self.op
            .run_to(&mut self.s, &mut self.rec, &mut self.cmd, tick, TIMEOUT);
    }

    /// The tick on which the controller first reported BALANCE.
    fn entered(&self) -> u64 {
        self.rec
            .controller
            .iter()
            .find(|c| c.state() == Ok(FsmState::Balance))
            .unwrap_or_else(|| panic!("never reached BALANCE: {}", self.s.log("controller")))
            .tick
    }

    /// The newest controller status for a tick at or before `tick`.
    fn status_at(&self, tick: u64) -> &ControllerStatus {
        self.rec
            .controller
            .iter()
            .rev()
            .find(|c| c.tick <= tick)
            .unwrap_or_else(|| panic!("no controller status at or before {tick}"))
    }

    fn assert_safe_and_balancing(&self, until: u64) {
        let trip = self
            .rec
            .safety
            .iter()
            .find(|st| st.tick <= until && st.state() != Ok(SafetyState::Ok));
        assert!(
            trip.is_none(),
            "safety tripped: {}\n{}",
            trip.unwrap().reason(),
            self.s.log("controller")
        );
        let st = self.status_at(until);
        assert_eq!(
            st.state(),
            Ok(FsmState::Balance),
            "{}",
            self.s.log("controller")
        );
        assert_eq!(st.wbc_fallbacks, 0, "WBC fell back");
        for t in self.rec.truth.iter().filter(|t| t.header.seq <= until) {
            assert!(
                t.base_position[2] > 0.8,
                "pelvis at {:?} on tick {}",
                t.base_position,
                t.header.seq
            );
        }
    }
}

/// The controller's CoM target per tick (the newest status at or before it), moved into the
/// true world: the estimator's world drifts in position (unobservable, Section 4.1), so the
/// target moves by the base position error of its tick.
fn true_targets(r: &Run) -> Vec<Option<[f64; 3]>> {
    let n = r.rec.truth.iter().map(|t| t.header.seq).max().unwrap_or(0) as usize + 1;
    let mut truth_pos = vec![None; n];
    for t in &r.rec.truth {
        truth_pos[t.header.seq as usize] = Some(t.base_position);
    }
    let mut out = vec![None; n];
    for st in &r.rec.controller {
        let k = st.tick as usize;
        if k < n
            && let Some(p) = truth_pos[k]
            && st.com_target != [0.0; 3]
        {
            out[k] = Some(core::array::from_fn(|i| {
                st.com_target[i] + p[i] - st.base_position[i]
            }));
        }
    }
    for k in 1..n {
        if out[k].is_none() {
            out[k] = out[k - 1];
        }
    }
    out
}

/// Ground-truth CoM per tick (where a joint state of the same seq was recorded).
fn true_com(truth: &[SimGroundTruth], joints: &[JointState]) -> Vec<(u64, [f64; 3])> {
    let model = artemis_model::load_default().expect("model");
    let mut data = artemis_model::Data::new(&model);
    let mut q = model.neutral();
    let by_seq: std::collections::HashMap<u64, &JointState> =
        joints.iter().map(|j| (j.header.seq, j)).collect();
    truth
        .iter()
        .filter_map(|t| {
            let j = by_seq.get(&t.header.seq)?;
            q[..3].copy_from_slice(&t.base_position);
            q[3..7].copy_from_slice(&t.base_quat);
            q[7..].copy_from_slice(&j.q);
            let c = artemis_model::center_of_mass(&model, &mut data, &q);
            Some((t.header.seq, [c.x, c.y, c.z]))
        })
        .collect()
}

/// Ground-truth sole positions `[left, right]` at the first tick at or after `tick` for which
/// both the joint state and the ground truth were recorded (the recorder may miss a sample of
/// one of them; a CI run once had no ground truth for the first joint state).
fn soles_at(r: &Run, tick: u64) -> [[f64; 3]; 2] {
    let model = artemis_model::load_default().expect("model");
    let mut data = artemis_model::Data::new(&model);
    let (j, t) = r
        .rec
        .joints
        .iter()
        .filter(|j| j.header.seq >= tick)
        .find_map(|j| {
            r.rec
                .truth
                .iter()
                .find(|t| t.header.seq == j.header.seq)
                .map(|t| (j, t))
        })
        .expect("a joint state and ground truth of the same tick");
    let mut q = model.neutral();
    q[..3].copy_from_slice(&t.base_position);
    q[3..7].copy_from_slice(&t.base_quat);
    q[7..].copy_from_slice(&j.q);
    artemis_model::frames_forward_kinematics(&model, &mut data, &q);
    ["left_sole", "right_sole"].map(|n| {
        let p = data.o_mf[model.frame_index(n).expect("sole frame")].t;
        [p.x, p.y, p.z]
    })
}

fn rpy(q: [f64; 4]) -> [f64; 3] {
    let [x, y, z, w] = q;
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    [roll, pitch, yaw]
}

#[test]
fn balance_request_hands_over_from_stand_to_the_whole_body_controller() {
    let mut r = Run::start("balance", 3000);
    // Pitch beyond the configured limit: clamped and reported.
    r.cmd.set(SetpointField::Pitch, 0.5);
    r.run_to(3000);
    let entered = r.entered();
    // STAND first: the ramp (at least 1 s) and the settle time (0.5 s) come before BALANCE.
    assert!(entered >= 1500, "BALANCE at tick {entered}");
    let during: Vec<_> = r
        .rec
        .controller
        .iter()
        .filter(|c| c.tick >= entered && c.tick < entered + 400)
        .collect();
    assert!(
        during.len() > 300,
        "{} statuses in the hand-over",
        during.len()
    );
    let (first, end) = (during[0], during[during.len() - 1]);
    // One QP per 500 Hz step, none fell back, every one converged.
    let solves = end.wbc_solves - first.wbc_solves;
    assert!(
        (195..=201).contains(&solves),
        "{solves} solves in 400 ticks"
    );
    assert!(
        during
            .iter()
            .skip(2)
            .all(|c| c.wbc_iterations > 0 && c.wbc_iterations < 50)
    );
    assert_eq!(end.setpoint_rpy[1], 0.3);
    assert_ne!(end.clamped & SetpointField::Pitch.bit(), 0);
    let target = end.com_target;
    assert!(target[2] > 0.7 && target[2] < 0.9, "CoM target {target:?}");
    r.assert_safe_and_balancing(entered + 400);
}

#[test]
fn balance_holds_the_com_on_its_target_for_30_s() {
    let end = 34_000;
    let mut r = Run::start("balhold", end);
    r.run_to(end);
    let entered = r.entered();
    let from = entered + 1000;
    assert!(from + 30_000 <= end, "BALANCE only at tick {entered}");
    r.assert_safe_and_balancing(end);
    let com = true_com(&r.rec.truth, &r.rec.joints);
    let targets = true_targets(&r);
    let mut worst = (0.0f64, 0u64);
    let mut n = 0;
    for (seq, c) in com
        .iter()
        .filter(|(s, _)| (from..from + 30_000).contains(s))
    {
        let t = targets[*seq as usize].expect("CoM target");
        let e = ((c[0] - t[0]).powi(2) + (c[1] - t[1]).powi(2) + (c[2] - t[2]).powi(2)).sqrt();
        if e > worst.0 {
            worst = (e, *seq);
        }
        n += 1;
    }
    assert!(n > 20_000, "only {n} ground-truth CoM samples in the 30 s");
    eprintln!(
        "largest CoM error over 30 s: {:.4} m at tick {}",
        worst.0, worst.1
    );
    assert!(
        worst.0 < 0.01,
        "CoM {:.4} m from its target at tick {}",
        worst.0,
        worst.1
    );
}

#[test]
fn balance_follows_body_orientation_and_com_height_commands() {
    // Each set-point is held for 3 s; the last second of each is scored on ground truth.
    let steps: [(&str, [f64; 4]); 4] = [
        ("pitch 0.1", [0.0, 0.1, 0.0, 0.0]),
        ("roll 0.05", [0.05, 0.0, 0.0, 0.0]),
        ("yaw 0.2", [0.0, 0.0, 0.2, 0.0]),
        ("CoM 3 cm lower", [0.0, 0.0, 0.0, -0.03]),
    ];
    let mut r = Run::start("balcmd", 4000 + 3000 * steps.len() as u64);
    r.run_to(4000);
    let entered = r.entered();
    let start = r.status_at(3900).com_target;
    let at_entry = r
        .rec
        .truth
        .iter()
        .find(|t| t.header.seq >= entered)
        .unwrap();
    let yaw0 = rpy(at_entry.base_quat)[2];
    // The height BALANCE holds: the CoM target over the ground under the support, which
    // is the floor (z = 0) within the estimate's drift.
    let held = start[2];
    let mut report = String::new();
    for (i, (name, [roll, pitch, yaw, dh])) in steps.iter().enumerate() {
        r.cmd.set(SetpointField::Roll, *roll);
        r.cmd.set(SetpointField::Pitch, *pitch);
        r.cmd.set(SetpointField::Yaw, *yaw);
        r.cmd.set(SetpointField::ComHeight, held + dh);
        let end = 4000 + 3000 * (i as u64 + 1);
        r.run_to(end);
        let mut err = [0.0f64; 4];
        for t in r
            .rec
            .truth
            .iter()
            .filter(|t| (end - 1000..end).contains(&t.header.seq))
        {
            let a = rpy(t.base_quat);
            err[0] = err[0].max((a[0] - roll).abs());
            err[1] = err[1].max((a[1] - pitch).abs());
            err[2] = err[2].max((a[2] - yaw0 - yaw).abs());
        }
        let com = true_com(&r.rec.truth, &r.rec.joints);
        let targets = true_targets(&r);
        for (seq, c) in com.iter().filter(|(s, _)| (end - 1000..end).contains(s)) {
            err[3] = err[3].max((c[2] - targets[*seq as usize].expect("target")[2]).abs());
        }
        let target_z = r.status_at(end - 1).com_target[2];
        report += &format!(
            "{name}: settled error roll {:.4} pitch {:.4} yaw {:.4} rad, CoM z {:.4} m (target moved {:+.4} m)\n",
            err[0],
            err[1],
            err[2],
            err[3],
            target_z - start[2]
        );
        r.assert_safe_and_balancing(end);
        assert!((target_z - start[2] - dh).abs() < 0.003, "{name}: {report}");
        assert!(
            err[0] < 0.02 && err[1] < 0.02 && err[2] < 0.02,
            "{name}: {report}"
        );
        assert!(err[3] < 0.01, "{name}: {report}");
    }
    eprintln!("{report}");
}

#[test]
fn balance_rejects_pushes_in_four_directions_without_stepping() {
    let dirs = [
        ("forward", [1.0, 0.0]),
        ("backward", [-1.0, 0.0]),
        ("left", [0.0, 1.0]),
        ("right", [0.0, -1.0]),
    ];
    let per = 3000;
    let mut r = Run::start("balpush", 4000 + per * dirs.len() as u64);
    r.run_to(4000);
    let entered = r.entered();
    assert!(entered < 3500, "BALANCE only at tick {entered}");
    for (i, (name, d)) in dirs.iter().enumerate() {
        let at = 4000 + per * i as u64;
        r.push
            .publish(&SimPush::new(
                "body",
                [d[0] * PUSH_LIMIT_N, d[1] * PUSH_LIMIT_N, 0.0],
                PUSH_DURATION_S,
            ))
            .expect("push");
        r.run_to(at + per);
        // Without stepping: neither sole moved by more than 1 cm (a foot may tip onto its edge
        // during the push; it comes back down where it was).
        let before = soles_at(&r, at);
        let after = soles_at(&r, at + per - 1);
        for f in 0..2 {
            let d = (0..3)
                .map(|k| (after[f][k] - before[f][k]).powi(2))
                .sum::<f64>()
                .sqrt();
            assert!(d < 0.01, "{name} push: sole {f} moved {d:.4} m");
        }
        r.assert_safe_and_balancing(at + per);
        // Back over the support: the CoM is within 1 cm of its target again.
        let com = true_com(&r.rec.truth, &r.rec.joints);
        let (seq, c) = com.iter().rev().find(|(s, _)| *s <= at + per).expect("CoM");
        let t = true_targets(&r)[*seq as usize].expect("CoM target");
        let e = (c[0] - t[0]).hypot(c[1] - t[1]);
        assert!(
            e < 0.01,
            "{name} push: CoM {e:.4} m off target after {per} ticks"
        );
    }
}
