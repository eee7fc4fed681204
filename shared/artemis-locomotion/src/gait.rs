//! Gait scheduler (Pseudocode 4, steps 3–4; Section 3.2.2).
//!
//! A gait is a swing time `T` and a lift-off percentage `LOP`: the stance foot lifts off when
//! the swinging foot is `LOP` through its swing. At `LOP = 1` there is always exactly one foot
//! down (Figure 3.6); below 1 both feet are up for `T·(1 − LOP)` (Eq. 3.6, Figure 3.7). Each
//! foot's step is its stance followed by its swing, so a step lasts `2·LOP·T` and the stance
//! part `(2·LOP − 1)·T`.
//!
//! Touchdown comes from the contact estimator. A touchdown after `early_touchdown` of the
//! swing ends it early; a swing that reaches its end without contact is late and carries on
//! (the swing trajectory keeps reaching down) for at most `late_extension` before the foot is
//! declared in stance anyway. While walking (`LOP = 1`) the stance foot does not lift off
//! until the swinging foot is down.

use serde::Deserialize;

/// Gait settings (`[walk.gait]` in `config/controller.toml`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaitConfig {
    /// Swing time `T`, s (Section 4.3.1.1: 0.45 s walking on the robot).
    pub swing_time: f64,
    /// Swing time at and above `fast_speed[1]`, s; between the two speeds it is interpolated
    /// from `swing_time` (not in the dissertation: on this model a 0.45 s swing lets the
    /// lateral sway grow above 0.4 m/s, and quicker steps catch it).
    #[serde(default)]
    pub fast_swing_time: Option<f64>,
    /// Commanded speed range `[from, to]` over which the swing time moves to
    /// `fast_swing_time`, m/s.
    #[serde(default = "default_fast_speed")]
    pub fast_speed: [f64; 2],
    /// A contact after this swing phase is a (possibly early) touchdown.
    pub early_touchdown: f64,
    /// Longest late extension of a swing, s.
    pub late_extension: f64,
    /// Shortest stance before a foot may lift off again, s.
    pub min_stance: f64,
    /// Walking (`LOP = 1`): an early touchdown brings the other foot's lift-off forward to
    /// it, so the step ends on contact instead of holding a double support until the
    /// scheduled time (over unseen obstacles that double support kills the lateral sway
    /// the next stance needs).
    pub lift_off_at_early_touchdown: bool,
}

fn default_fast_speed() -> [f64; 2] {
    [0.3, 0.6]
}

impl Default for GaitConfig {
    fn default() -> Self {
        GaitConfig {
            swing_time: 0.45,
            fast_swing_time: None,
            fast_speed: default_fast_speed(),
            early_touchdown: 0.6,
            late_extension: 0.1,
            min_stance: 0.02,
            lift_off_at_early_touchdown: false,
        }
    }
}

impl GaitConfig {
    /// The swing time for a commanded horizontal speed (m/s): `swing_time` up to
    /// `fast_speed[0]`, `fast_swing_time` from `fast_speed[1]`, linear between.
    pub fn swing_time_at(&self, speed: f64) -> f64 {
        let Some(fast) = self.fast_swing_time else {
            return self.swing_time;
        };
        let [a, b] = self.fast_speed;
        let s = ((speed.abs() - a) / (b - a)).clamp(0.0, 1.0);
        if s.is_nan() {
            return self.swing_time;
        }
        self.swing_time + s * (fast - self.swing_time)
    }

    /// Checks ranges.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.swing_time.is_finite() && (0.1..=2.0).contains(&self.swing_time)) {
            return Err(format!(
                "swing_time {} must be in [0.1, 2] s",
                self.swing_time
            ));
        }
        if let Some(t) = self.fast_swing_time
            && !(t.is_finite() && (0.1..=2.0).contains(&t))
        {
            return Err(format!("fast_swing_time {t} must be in [0.1, 2] s"));
        }
        let [a, b] = self.fast_speed;
        if !(a.is_finite() && b.is_finite() && 0.0 <= a && a < b) {
            return Err(format!(
                "fast_speed [{a}, {b}] must be finite with 0 <= from < to (m/s)"
            ));
        }
        if !(self.early_touchdown.is_finite() && (0.0..=1.0).contains(&self.early_touchdown)) {
            return Err(format!(
                "early_touchdown {} must be in [0, 1]",
                self.early_touchdown
            ));
        }
        for (k, v) in [
            ("late_extension", self.late_extension),
            ("min_stance", self.min_stance),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{k} {v} must be finite and >= 0"));
            }
        }
        Ok(())
    }
}

/// Per-foot bookkeeping of Section 4.3, step 4.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FootTiming {
    /// The foot is in swing (no desired contact).
    pub swinging: bool,
    /// Fraction of the whole step (stance then swing), `[0, 1]`.
    pub step_phase: f64,
    /// Fraction of the nominal stance time elapsed, `[0, 1]`.
    pub stance_phase: f64,
    /// Fraction of the swing time elapsed, `[0, 1]` (0 in stance).
    pub swing_phase: f64,
    /// Nominal stance time left, s.
    pub remaining_stance: f64,
    /// Swing time left, s (0 in stance and in a late extension).
    pub remaining_swing: f64,
    /// In stance: the next event is a lift-off.
    pub imminent_lift_off: bool,
    /// In swing: the next event is a touchdown.
    pub imminent_touchdown: bool,
    /// Time since the current phase began, s.
    pub elapsed: f64,
    /// The swing is past its end without contact (late touchdown).
    pub late: bool,
}

/// A gait event of the last update.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GaitEvent {
    /// Foot `0` (left) or `1` (right) lifted off.
    LiftOff(usize),
    /// Foot touched down; `early` when before the end of its swing, `late` after.
    Touchdown {
        /// Foot index.
        foot: usize,
        /// Before the nominal end.
        early: bool,
        /// After the nominal end (contact found in the late extension, or forced).
        late: bool,
    },
}

/// The scheduler.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitScheduler {
    config: GaitConfig,
    lift_off_percentage: f64,
    swinging: [bool; 2],
    phase_start: [f64; 2],
    /// Each foot's swing time, fixed at its lift-off (a new swing time applies to new swings).
    swing_duration: [f64; 2],
    /// The foot that lifts off next, and the earliest time it may.
    next_foot: usize,
    next_lift: f64,
    stopping: bool,
    running: bool,
    /// The next lift-off is the first after [`GaitScheduler::start`]: no minimum stance.
    first_lift: bool,
    time: f64,
}

impl GaitScheduler {
    /// A scheduler with both feet down and no stepping.
    pub fn new(config: GaitConfig) -> Self {
        GaitScheduler {
            config,
            lift_off_percentage: 1.0,
            swinging: [false; 2],
            phase_start: [0.0; 2],
            swing_duration: [config.swing_time; 2],
            next_foot: 0,
            next_lift: 0.0,
            stopping: false,
            running: false,
            first_lift: false,
            time: 0.0,
        }
    }

    /// The settings.
    pub fn config(&self) -> &GaitConfig {
        &self.config
    }

    /// Swing time of the swings to come, s.
    pub fn swing_time(&self) -> f64 {
        self.config.swing_time
    }

    /// Changes the swing time from the next lift-off on (a swing under way keeps its own:
    /// walking and running use different ones, Section 4.3). Out-of-range values are ignored.
    pub fn set_swing_time(&mut self, t: f64) {
        if t.is_finite() && (0.1..=2.0).contains(&t) {
            self.config.swing_time = t;
        }
    }

    /// Lift-off percentage in force.
    pub fn lift_off_percentage(&self) -> f64 {
        self.lift_off_percentage
    }

    /// The gait has flight phases (`LOP < 1`, Eq. 3.6): running rather than walking.
    pub fn has_flights(&self) -> bool {
        self.lift_off_percentage < 1.0 - 1e-9
    }

    /// Nominal stance time `(2·LOP − 1)·T`, s.
    pub fn stance_time(&self) -> f64 {
        ((2.0 * self.lift_off_percentage - 1.0) * self.config.swing_time).max(0.0)
    }

    /// Desired flight time `T·(1 − LOP)` (Eq. 3.6), s.
    pub fn flight_time(&self) -> f64 {
        self.config.swing_time * (1.0 - self.lift_off_percentage)
    }

    /// Changes the lift-off percentage (takes effect at the next lift-off).
    pub fn set_lift_off_percentage(&mut self, lop: f64) {
        if lop.is_finite() {
            self.lift_off_percentage = lop.clamp(0.5, 1.0);
        }
    }

    /// Starts stepping at `time` with both feet down: `first` lifts off at once.
    pub fn start(&mut self, time: f64, first: usize) {
        self.swinging = [false; 2];
        self.phase_start = [time; 2];
        self.first_lift = true;
        self.next_foot = first.min(1);
        self.next_lift = time;
        self.stopping = false;
        self.running = true;
        self.time = time;
    }

    /// Stops lifting feet off; [`GaitScheduler::stopped`] once both are down.
    pub fn stop(&mut self) {
        self.stopping = true;
    }

    /// Stepping, or stopping with a foot still up.
    pub fn stepping(&self) -> bool {
        self.running && !self.stopped()
    }

    /// A stop was asked for and both feet are down.
    pub fn stopped(&self) -> bool {
        self.stopping && !self.swinging[0] && !self.swinging[1]
    }

    /// The foot that lifts off next.
    pub fn next_foot(&self) -> usize {
        self.next_foot
    }

    /// Desired contact of each foot `[left, right]` (Pseudocode 4, step 3).
    pub fn desired_contact(&self) -> [bool; 2] {
        [!self.swinging[0], !self.swinging[1]]
    }

    /// Updates to `time` with the estimated foot contacts; returns what happened.
    pub fn update(&mut self, time: f64, contact: [bool; 2]) -> Option<GaitEvent> {
        self.time = time;
        if !self.running {
            return None;
        }
        let t_new = self.config.swing_time;
        // Touchdowns.
        for (f, &down) in contact.iter().enumerate() {
            if !self.swinging[f] {
                continue;
            }
            let t = self.swing_duration[f];
            let s = (time - self.phase_start[f]) / t;
            let early = down && s >= self.config.early_touchdown && s < 1.0;
            let on_time = down && s >= 1.0;
            let forced = s * t >= t + self.config.late_extension;
            if early || on_time || forced {
                self.swinging[f] = false;
                self.phase_start[f] = time;
                let late = (on_time && s > 1.0 + 1e-9) || forced;
                if early && self.config.lift_off_at_early_touchdown && !self.has_flights() {
                    self.next_lift = self.next_lift.min(time);
                }
                return Some(GaitEvent::Touchdown {
                    foot: f,
                    early,
                    late,
                });
            }
        }
        // Lift-off of the next foot.
        let f = self.next_foot;
        let other = 1 - f;
        let walking = !self.has_flights();
        let ready = !self.stopping
            && !self.swinging[f]
            && time >= self.next_lift - 1e-9
            && (self.first_lift || time - self.phase_start[f] >= self.config.min_stance - 1e-9)
            && !(walking && self.swinging[other]);
        if ready {
            self.swinging[f] = true;
            self.phase_start[f] = time;
            self.swing_duration[f] = t_new;
            self.first_lift = false;
            self.next_foot = other;
            self.next_lift = time + self.lift_off_percentage * t_new;
            return Some(GaitEvent::LiftOff(f));
        }
        None
    }

    /// Shortens the swing of foot `f` under way to end at `end` (step-time adaptation); a
    /// later `end` changes nothing. Walking, the other foot's lift-off follows the new end.
    pub fn end_swing_at(&mut self, f: usize, end: f64) {
        if !self.swinging[f] {
            return;
        }
        let t = (end - self.phase_start[f]).max(0.05);
        if t < self.swing_duration[f] {
            self.swing_duration[f] = t;
            if self.next_foot != f {
                self.next_lift = self
                    .next_lift
                    .min(self.phase_start[f] + self.lift_off_percentage * t);
            }
        }
    }

    /// The bookkeeping of foot `f` (Section 4.3, step 4).
    pub fn timing(&self, f: usize) -> FootTiming {
        let t = if self.swinging[f] {
            self.swing_duration[f]
        } else {
            self.config.swing_time
        };
        let elapsed = (self.time - self.phase_start[f]).max(0.0);
        let stance = self.stance_time();
        let step = stance + t;
        if self.swinging[f] {
            let s = elapsed / t;
            FootTiming {
                swinging: true,
                step_phase: ((stance + elapsed.min(t)) / step).min(1.0),
                stance_phase: 1.0,
                swing_phase: s.min(1.0),
                remaining_stance: 0.0,
                remaining_swing: (t - elapsed).max(0.0),
                imminent_lift_off: false,
                imminent_touchdown: true,
                elapsed,
                late: s > 1.0,
            }
        } else {
            FootTiming {
                swinging: false,
                step_phase: if step > 0.0 {
                    (elapsed.min(stance) / step).min(1.0)
                } else {
                    0.0
                },
                stance_phase: if stance > 0.0 {
                    (elapsed / stance).min(1.0)
                } else {
                    1.0
                },
                swing_phase: 0.0,
                remaining_stance: (stance - elapsed).max(0.0),
                remaining_swing: 0.0,
                imminent_lift_off: self.running && !self.stopping,
                imminent_touchdown: false,
                elapsed,
                late: false,
            }
        }
    }

    /// Swing phase of each foot for the contact estimator (Eqs. 3.4–3.5): `None` in stance.
    pub fn swing_phase(&self) -> [Option<f64>; 2] {
        core::array::from_fn(|f| {
            let t = self.timing(f);
            t.swinging.then_some(t.swing_phase)
        })
    }

    /// Time until foot `f`'s next lift-off under ideal conditions, s (0 if swinging).
    pub fn time_to_lift_off(&self, f: usize) -> f64 {
        if self.swinging[f] {
            return 0.0;
        }
        if f == self.next_foot {
            (self.next_lift - self.time).max(0.0)
        } else {
            // After the other foot's lift-off and its share of the cycle.
            (self.next_lift - self.time).max(0.0)
                + self.lift_off_percentage * self.config.swing_time
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs an ideal gait (touchdown exactly at the end of each swing) and records the
    /// desired contact at 1 kHz.
    fn timeline(lop: f64, seconds: f64) -> Vec<(f64, [bool; 2])> {
        // Touchdown only at the end of a swing: ideal ground under an ideal foot.
        let cfg = GaitConfig {
            swing_time: 0.4,
            early_touchdown: 1.0,
            ..GaitConfig::default()
        };
        let mut g = GaitScheduler::new(cfg);
        g.set_lift_off_percentage(lop);
        g.start(0.0, 0);
        let mut out = vec![];
        let n = (seconds * 1000.0).round() as usize;
        for k in 0..=n {
            let t = k as f64 * 1e-3;
            // Several events can fall on one tick (touchdown then lift-off).
            while g.update(t, [true, true]).is_some() {}
            out.push((t, g.desired_contact()));
        }
        out
    }

    fn intervals(tl: &[(f64, [bool; 2])], pred: impl Fn([bool; 2]) -> bool) -> Vec<(f64, f64)> {
        let mut v = vec![];
        let mut start = None;
        for &(t, c) in tl {
            match (pred(c), start) {
                (true, None) => start = Some(t),
                (false, Some(s)) => {
                    v.push((s, t));
                    start = None;
                }
                _ => {}
            }
        }
        v
    }

    #[test]
    fn lift_off_percentage_one_is_single_support_throughout_figure_3_6() {
        let tl = timeline(1.0, 2.0);
        // Never both up, never both down after the start.
        assert!(tl.iter().all(|(_, c)| c[0] || c[1]));
        assert!(tl.iter().skip(1).all(|(_, c)| !(c[0] && c[1])));
        // Left swings 0–0.4, right 0.4–0.8, left 0.8–1.2 ...
        let left = intervals(&tl, |c| !c[0]);
        let right = intervals(&tl, |c| !c[1]);
        for (k, (s, e)) in left.iter().take(3).enumerate() {
            assert!((s - 0.8 * k as f64).abs() < 1.5e-3 && (e - s - 0.4).abs() < 1.5e-3);
        }
        for (k, (s, e)) in right.iter().take(2).enumerate() {
            assert!((s - 0.4 - 0.8 * k as f64).abs() < 1.5e-3 && (e - s - 0.4).abs() < 1.5e-3);
        }
    }

    #[test]
    fn lift_off_percentage_0_7_gives_0_12_s_flights_figure_3_7() {
        let tl = timeline(0.7, 3.0);
        let flights = intervals(&tl, |c| !c[0] && !c[1]);
        assert!(flights.len() >= 8, "{flights:?}");
        for (s, e) in &flights {
            // Eq. 3.6: 0.4 · (1 − 0.7) = 0.12 s.
            assert!((e - s - 0.12).abs() < 1.5e-3, "flight {s}..{e}");
        }
        // Flights start every LOP·T = 0.28 s, when the stance foot lifts off.
        for w in flights.windows(2) {
            assert!((w[1].0 - w[0].0 - 0.28).abs() < 1.5e-3);
        }
        // Each foot: swing 0.4 s, stance (2·0.7 − 1)·0.4 = 0.16 s.
        let left_stance = intervals(&tl, |c| c[0]);
        for (s, e) in left_stance.iter().skip(1).take(4) {
            assert!((e - s - 0.16).abs() < 1.5e-3, "stance {s}..{e}");
        }
    }

    #[test]
    fn early_and_late_touchdowns() {
        let mut g = GaitScheduler::new(GaitConfig {
            swing_time: 0.4,
            early_touchdown: 0.6,
            late_extension: 0.1,
            min_stance: 0.0,
            lift_off_at_early_touchdown: false,
            ..GaitConfig::default()
        });
        g.start(0.0, 0);
        assert_eq!(g.update(0.0, [true, true]), Some(GaitEvent::LiftOff(0)));
        // Contact before 0.6 of the swing is ignored (a scuff at lift-off).
        assert_eq!(g.update(0.1, [true, true]), None);
        assert!(g.timing(0).swinging);
        // Early touchdown at 0.3 s (phase 0.75).
        assert_eq!(
            g.update(0.3, [true, true]),
            Some(GaitEvent::Touchdown {
                foot: 0,
                early: true,
                late: false
            })
        );
        // Walking: the right foot still lifts off on schedule, at the left's phase 1.
        assert_eq!(g.update(0.35, [true, true]), None);
        assert_eq!(g.update(0.4, [true, true]), Some(GaitEvent::LiftOff(1)));
        // Late: no contact at 0.8 s; the swing carries on, the left foot waits.
        assert_eq!(g.update(0.8, [true, false]), None);
        assert!(g.timing(1).swinging && g.timing(1).remaining_swing == 0.0);
        assert_eq!(g.update(0.85, [true, false]), None);
        assert!(g.timing(1).late && g.timing(1).swinging);
        assert!(g.timing(0).imminent_lift_off && !g.timing(0).swinging);
        assert_eq!(
            g.update(0.86, [true, true]),
            Some(GaitEvent::Touchdown {
                foot: 1,
                early: false,
                late: true
            })
        );
        assert_eq!(g.update(0.86, [true, true]), Some(GaitEvent::LiftOff(0)));
        // Never any contact: forced down after the late extension.
        assert_eq!(g.update(1.26, [false, true]), None);
        assert!(matches!(
            g.update(1.37, [false, true]),
            Some(GaitEvent::Touchdown {
                foot: 0,
                late: true,
                ..
            })
        ));
    }

    #[test]
    fn an_early_touchdown_can_start_the_next_swing_at_once() {
        let mut g = GaitScheduler::new(GaitConfig {
            swing_time: 0.4,
            early_touchdown: 0.6,
            late_extension: 0.1,
            min_stance: 0.02,
            lift_off_at_early_touchdown: true,
            ..GaitConfig::default()
        });
        g.start(0.0, 0);
        assert_eq!(g.update(0.0, [true, true]), Some(GaitEvent::LiftOff(0)));
        assert!(matches!(
            g.update(0.3, [true, true]),
            Some(GaitEvent::Touchdown { early: true, .. })
        ));
        // The right foot lifts on the same tick, not on schedule at 0.4 s.
        assert_eq!(g.update(0.3, [true, true]), Some(GaitEvent::LiftOff(1)));
        // And its swing lasts a full T from there.
        assert_eq!(g.update(0.68, [true, false]), None);
        assert!(g.timing(1).swinging && g.timing(1).remaining_swing > 0.019);
        // An on-time touchdown keeps the schedule: the left lifts at the right's phase 1.
        let t_down = 0.3 + 0.4 + 1e-10;
        assert!(matches!(
            g.update(t_down, [true, true]),
            Some(GaitEvent::Touchdown {
                foot: 1,
                early: false,
                late: false
            })
        ));
        assert_eq!(g.update(t_down, [true, true]), Some(GaitEvent::LiftOff(0)));
    }

    #[test]
    fn a_shortened_swing_lands_at_its_new_end_and_the_other_foot_follows() {
        let mut g = GaitScheduler::new(GaitConfig {
            swing_time: 0.4,
            early_touchdown: 1.0,
            min_stance: 0.02,
            ..GaitConfig::default()
        });
        g.start(0.0, 0);
        assert_eq!(g.update(0.0, [true, true]), Some(GaitEvent::LiftOff(0)));
        assert_eq!(g.update(0.2, [true, true]), None);
        // Half-way, the swing is cut to end 0.12 s from now; a later end changes nothing.
        g.end_swing_at(0, 0.32);
        g.end_swing_at(0, 0.38);
        assert!((g.timing(0).remaining_swing - 0.12).abs() < 1e-12);
        assert!((g.timing(0).swing_phase - 0.2 / 0.32).abs() < 1e-12);
        assert_eq!(g.update(0.31, [true, true]), None);
        // On time at the new end (not early), and the right foot lifts at once, not at 0.4 s.
        assert!(matches!(
            g.update(0.32 + 1e-10, [true, true]),
            Some(GaitEvent::Touchdown {
                foot: 0,
                early: false,
                late: false
            })
        ));
        assert_eq!(g.update(0.34, [true, true]), Some(GaitEvent::LiftOff(1)));
        // The next swing has the full swing time; a foot on the ground is never shortened.
        assert_eq!(g.timing(1).remaining_swing, 0.4);
        g.end_swing_at(0, 0.35);
        assert!(!g.timing(0).swinging);
    }

    #[test]
    fn stop_finishes_the_swing_then_both_feet_stay_down() {
        let mut g = GaitScheduler::new(GaitConfig::default());
        g.start(0.0, 1);
        g.update(0.0, [true, true]);
        assert_eq!(g.desired_contact(), [true, false]);
        g.stop();
        assert!(!g.stopped());
        g.update(0.45, [true, true]);
        assert!(g.stopped());
        for k in 0..100 {
            g.update(0.5 + k as f64 * 0.01, [true, true]);
            assert_eq!(g.desired_contact(), [true, true]);
        }
    }

    #[test]
    fn bookkeeping_phases_and_remaining_times() {
        let mut g = GaitScheduler::new(GaitConfig {
            swing_time: 0.4,
            ..GaitConfig::default()
        });
        g.set_lift_off_percentage(0.7);
        g.start(0.0, 0);
        g.update(0.0, [true, true]);
        g.update(0.1, [true, true]);
        let l = g.timing(0);
        assert!(l.swinging && l.imminent_touchdown && !l.imminent_lift_off);
        assert!((l.swing_phase - 0.25).abs() < 1e-12);
        assert!((l.remaining_swing - 0.3).abs() < 1e-12);
        // Step = stance 0.16 + swing 0.4; 0.1 s into the swing is (0.16 + 0.1)/0.56.
        assert!((l.step_phase - 0.26 / 0.56).abs() < 1e-12);
        let r = g.timing(1);
        assert!(!r.swinging && r.imminent_lift_off);
        assert!((r.remaining_stance - 0.06).abs() < 1e-12);
        assert_eq!(g.swing_phase()[1], None);
        assert!((g.swing_phase()[0].unwrap() - 0.25).abs() < 1e-12);
        assert!((g.time_to_lift_off(1) - 0.18).abs() < 1e-12);
        assert!((g.flight_time() - 0.12).abs() < 1e-12);
    }

    #[test]
    fn a_new_swing_time_applies_from_the_next_lift_off() {
        let mut g = GaitScheduler::new(GaitConfig {
            swing_time: 0.45,
            early_touchdown: 1.0,
            ..GaitConfig::default()
        });
        g.set_lift_off_percentage(0.7);
        g.start(0.0, 0);
        assert_eq!(g.update(0.0, [true, true]), Some(GaitEvent::LiftOff(0)));
        g.set_swing_time(0.4);
        // The left swing keeps its 0.45 s; the right lifts off at 0.7 of it.
        assert_eq!(g.timing(0).remaining_swing, 0.45);
        assert_eq!(g.update(0.3, [true, true]), None);
        assert!((g.timing(0).swing_phase - 0.3 / 0.45).abs() < 1e-12);
        assert_eq!(g.update(0.315, [false, true]), Some(GaitEvent::LiftOff(1)));
        // The right swing is the new 0.4 s, and the left lands at 0.45 s, not 0.4.
        assert_eq!(g.timing(1).remaining_swing, 0.4);
        assert_eq!(g.update(0.4, [true, false]), None);
        assert!(matches!(
            g.update(0.45, [true, false]),
            Some(GaitEvent::Touchdown { foot: 0, .. })
        ));
        // Out-of-range swing times are ignored.
        g.set_swing_time(f64::NAN);
        g.set_swing_time(5.0);
        assert_eq!(g.swing_time(), 0.4);
    }

    #[test]
    fn swing_time_follows_the_commanded_speed_between_the_two_speeds() {
        let c = GaitConfig {
            fast_swing_time: Some(0.35),
            ..GaitConfig::default()
        };
        assert_eq!(c.swing_time_at(0.0), 0.45);
        assert_eq!(c.swing_time_at(0.3), 0.45);
        assert!((c.swing_time_at(0.45) - 0.40).abs() < 1e-12);
        assert!((c.swing_time_at(-0.45) - 0.40).abs() < 1e-12);
        assert_eq!(c.swing_time_at(0.6), 0.35);
        assert_eq!(c.swing_time_at(2.0), 0.35);
        assert_eq!(c.swing_time_at(f64::NAN), 0.45);
        assert_eq!(GaitConfig::default().swing_time_at(1.0), 0.45);
        let bad = GaitConfig {
            fast_speed: [0.6, 0.3],
            ..c
        };
        assert!(bad.validate().unwrap_err().contains("fast_speed"));
        let bad = GaitConfig {
            fast_swing_time: Some(0.0),
            ..c
        };
        assert!(bad.validate().unwrap_err().contains("fast_swing_time"));
    }
}
