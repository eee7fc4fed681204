//! The simulation's operator commands (`artemis gantry`, `artemis reset`) and the judgement of
//! a re-arm: whether the robot is down, and what the operator should do next.

use crate::protocol::{SimInfo, TripInfo};
use artemis_msgs::{SimAction, SimCommand, SimGroundTruth};

/// Pelvis height below which the robot counts as down, m. The stand keyframe puts it at 0.88 m;
/// STAND ramps the joints to the standing posture and assumes the feet under the pelvis, which
/// cannot lift a robot lying on the floor.
pub const DOWN_PELVIS_HEIGHT: f64 = 0.6;

/// The process a profile must have for the sim-only commands.
pub const SIM_PROCESS: &str = "sim";

/// The process a reset restarts so its estimate and filters start afresh.
pub const CONTROLLER_PROCESS: &str = "controller";

/// Why the sim-only commands are refused in `profile`.
pub fn no_sim(what: &str, profile: &str) -> String {
    format!(
        "artemis {what} is simulation only: profile {profile:?} has no {SIM_PROCESS:?} process. \
         On the robot, hook it onto the lab gantry and lift it by hand, then re-arm."
    )
}

/// The sim command for `artemis gantry ACTION [H]`.
pub fn gantry_command(action: &str, height: Option<f64>) -> Result<SimCommand, String> {
    match (action, height) {
        ("on", None) => Ok(SimCommand::new(SimAction::GantryOn)),
        ("off", None) => Ok(SimCommand::new(SimAction::GantryOff)),
        ("height", Some(h)) if height_ok(h) => {
            let mut c = SimCommand::new(SimAction::GantryHeight);
            c.height = h;
            Ok(c)
        }
        ("height", Some(h)) => Err(format!(
            "gantry height {h} m is not in (0, {MAX_ANCHOR_HEIGHT}] m"
        )),
        ("height", None) => Err("gantry height needs a height in m".into()),
        ("on" | "off", Some(_)) => Err(format!("gantry {action} takes no height")),
        (a, _) => Err(format!("unknown gantry action {a:?} (on, off or height H)")),
    }
}

/// Highest anchor the sim accepts, m (the sim's `gantry::MAX_ANCHOR_HEIGHT`).
pub const MAX_ANCHOR_HEIGHT: f64 = 10.0;

/// Whether `h` is an anchor height the sim accepts.
pub fn height_ok(h: f64) -> bool {
    h.is_finite() && h > 0.0 && h <= MAX_ANCHOR_HEIGHT
}

/// Whether `gt` shows `c` carried out.
pub fn gantry_done(c: &SimCommand, gt: &SimGroundTruth) -> bool {
    match c.action() {
        Ok(SimAction::GantryOn) => gt.gantry == 1,
        Ok(SimAction::GantryOff) => gt.gantry == 0,
        Ok(SimAction::GantryHeight) => (gt.gantry_anchor[2] - c.height).abs() < 1e-9,
        _ => false,
    }
}

/// The status view of a ground truth.
pub fn info(gt: &SimGroundTruth) -> SimInfo {
    SimInfo {
        gantry: gt.gantry == 1,
        gantry_anchor: gt.gantry_anchor,
        gantry_tension: gt.gantry_tension,
        base_height: gt.base_position[2],
        held: gt.held == 1,
        resets: gt.resets,
    }
}

/// Why a re-arm is refused before it is sent: the robot is down (sim ground truth), and once
/// safety is OK the controller's pending stand request (a re-arm's, or `auto_stand` after a
/// restart) would start STAND from the floor. None = go ahead.
pub fn down_reason(gt: &SimGroundTruth) -> Option<String> {
    let h = gt.base_position[2];
    let on_ground = gt.non_foot_contacts;
    if h >= DOWN_PELVIS_HEIGHT && on_ground == 0 {
        return None;
    }
    let mut what = format!("the robot is down (pelvis at {h:.2} m");
    if on_ground > 0 {
        what.push_str(&format!(
            ", {on_ground} contact(s) of links other than the feet with the ground"
        ));
    }
    what.push(')');
    Some(format!(
        "re-arm refused: {what}; STAND cannot get up from the floor. Next: `artemis reset` puts \
         it back at the stand keyframe (held), or `artemis gantry on` and `artemis gantry height \
         H` lift it; then `artemis rearm`."
    ))
}

/// What to do after safety stayed latched through a re-arm, by the latched trip.
pub fn still_latched(state: &str, trip: Option<&TripInfo>, sim: bool) -> String {
    let Some(t) = trip else {
        return format!(
            "re-arm refused: safety still {state}, no trip reported; check `artemis status`"
        );
    };
    let lift = if sim {
        "`artemis reset` (back to the stand keyframe) or `artemis gantry on` / `artemis gantry height H` (lift it)"
    } else {
        "lift the robot on the gantry and move the limbs apart by hand"
    };
    let next = match t.check.as_str() {
        "self_collision" => format!(
            "links are still in contact ({}): {lift}, then re-arm",
            t.reason
        ),
        "joint_position" | "joint_velocity" | "joint_torque" => {
            format!(
                "the joint is still outside its limit ({}): {lift}, then re-arm",
                t.reason
            )
        }
        "command_stale" | "command_non_finite" | "controller_heartbeat" => format!(
            "the controller's commands are not valid yet ({}): `artemis status` shows whether it runs; `artemis restart controller`, then re-arm",
            t.reason
        ),
        _ => format!(
            "the cause is still present ({}): remove it, then re-arm",
            t.reason
        ),
    };
    format!("re-arm refused: safety still {state} — {next}")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trip(check: &str) -> TripInfo {
        TripInfo {
            check: check.into(),
            code: 100,
            joint: None,
            value: -0.0779,
            threshold: 0.01,
            tick: 5,
            latency_ticks: None,
            reason: "right_adductor/right_fore_arm".into(),
            latched: true,
        }
    }

    #[test]
    fn a_collapsed_robot_is_down_and_the_message_says_what_to_do() {
        let mut gt = SimGroundTruth::default();
        gt.base_position[2] = 0.88;
        assert_eq!(down_reason(&gt), None);
        gt.base_position[2] = 0.18;
        gt.non_foot_contacts = 3;
        let m = down_reason(&gt).unwrap();
        assert!(m.contains("0.18 m") && m.contains("3 contact"), "{m}");
        assert!(
            m.contains("artemis reset") && m.contains("artemis gantry on"),
            "{m}"
        );
        // Standing height but a knee on the ground: down too.
        gt.base_position[2] = 0.7;
        gt.non_foot_contacts = 1;
        assert!(down_reason(&gt).is_some());
    }

    #[test]
    fn a_latched_re_arm_names_the_next_step_not_a_question() {
        let m = still_latched("HALT_DAMPING", Some(&trip("self_collision")), true);
        assert!(!m.contains('?'), "{m}");
        assert!(m.contains("right_adductor/right_fore_arm") && m.contains("artemis reset"));
        let m = still_latched("HALT_DAMPING", Some(&trip("self_collision")), false);
        assert!(!m.contains("artemis reset") && m.contains("gantry"), "{m}");
        let m = still_latched("HALT_DAMPING", Some(&trip("command_stale")), true);
        assert!(m.contains("artemis restart controller"), "{m}");
    }

    #[test]
    fn gantry_commands_are_checked_before_they_are_sent() {
        assert_eq!(
            gantry_command("on", None).unwrap().action(),
            Ok(SimAction::GantryOn)
        );
        let c = gantry_command("height", Some(2.2)).unwrap();
        assert_eq!((c.action(), c.height), (Ok(SimAction::GantryHeight), 2.2));
        for (a, h) in [
            ("height", None),
            ("height", Some(-1.0)),
            ("height", Some(f64::NAN)),
            ("on", Some(1.0)),
            ("up", None),
        ] {
            assert!(gantry_command(a, h).is_err(), "{a} {h:?}");
        }
        let mut gt = SimGroundTruth::default();
        assert!(!gantry_done(&c, &gt));
        gt.gantry_anchor[2] = 2.2;
        assert!(gantry_done(&c, &gt));
    }
}
