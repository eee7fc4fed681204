//! Swing-foot trajectory (Pseudocode 4, step 5; Section 3.2.5, Eqs. 3.42–3.44).
//!
//! - x-y: a quintic per axis (Eq. 3.42), both axes in one QP with block-diagonal cost and
//!   constraints: minimum squared acceleration subject to the start and end position,
//!   velocity and acceleration (end velocity and acceleration zero).
//! - z: a ninth-order polynomial (Eqs. 3.43–3.44): minimum squared acceleration plus a heavy
//!   penalty on missing the step height at half the swing, subject to the same six boundary
//!   conditions. One polynomial over the whole swing, so there is no stop at the apex.
//!
//! Both are solved with clarabel (equality-constrained QPs on a fixed pattern) and re-solved
//! on every step from the current desired state to the newest footstep, over the remaining
//! swing time, so a moving footstep bends the trajectory without a jump in position,
//! velocity or acceleration. In the last `freeze_time` of the swing the footstep is no longer
//! followed (the re-solve would need unbounded accelerations as the remaining time goes to
//! zero). After the nominal end without a touchdown (late), the foot keeps reaching down at
//! `late_descent_speed`.
//!
//! Coefficients are in normalised time `τ = (t − t₀)/T_r ∈ [0, 1]` (the same polynomials,
//! far better conditioned than powers of seconds), and the cost is the exact integral
//! `∫ p̈(t)² dt`. Yaw is interpolated linearly from lift-off to the footstep's yaw; pitch is
//! held parallel to the ground (the WBC's swing orientation task, roll left free).

use artemis_wbc::qp::{FixedQp, QpError};
use clarabel::solver::DefaultSettingsBuilder;
use serde::Deserialize;

/// Swing settings (`[walk.swing]`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SwingConfig {
    /// Step height above the lift-off ground, m.
    pub step_height: f64,
    /// The footstep is frozen this long before the nominal touchdown, s.
    pub freeze_time: f64,
    /// Downward speed of a late swing, m/s.
    pub late_descent_speed: f64,
    /// Touchdown a little below the stance foot's height, so the foot arrives with contact
    /// rather than hovering (the ground is not known: the controller is blind), m.
    pub touchdown_depth: f64,
}

impl Default for SwingConfig {
    fn default() -> Self {
        SwingConfig {
            step_height: 0.08,
            freeze_time: 0.05,
            late_descent_speed: 0.3,
            touchdown_depth: 0.0,
        }
    }
}

impl SwingConfig {
    /// Checks ranges.
    pub fn validate(&self) -> Result<(), String> {
        for (k, v) in [
            ("step_height", self.step_height),
            ("freeze_time", self.freeze_time),
            ("late_descent_speed", self.late_descent_speed),
            ("touchdown_depth", self.touchdown_depth),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{k} must be finite and >= 0, got {v}"));
            }
        }
        if self.step_height > 0.3 {
            return Err(format!("step_height {} > 0.3 m", self.step_height));
        }
        Ok(())
    }
}

/// Position, velocity and acceleration of the swing sole, world.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SwingSample {
    /// Position.
    pub pos: [f64; 3],
    /// Velocity.
    pub vel: [f64; 3],
    /// Acceleration.
    pub acc: [f64; 3],
    /// Yaw, rad.
    pub yaw: f64,
    /// Yaw rate, rad/s.
    pub yaw_rate: f64,
}

const NXY: usize = 12;
const NZ: usize = 10;

/// `∫₀¹ φ_k''(τ) φ_l''(τ) dτ` for `φ_k = τ^k`.
fn acc_gram(k: usize, l: usize) -> f64 {
    if k < 2 || l < 2 {
        return 0.0;
    }
    let (k, l) = (k as f64, l as f64);
    k * (k - 1.0) * l * (l - 1.0) / (k + l - 3.0)
}

/// `d^r/dτ^r τ^k` at `τ`.
fn basis(k: usize, r: usize, tau: f64) -> f64 {
    if r > k {
        return 0.0;
    }
    let mut c = 1.0;
    for i in 0..r {
        c *= (k - i) as f64;
    }
    c * tau.powi((k - r) as i32)
}

/// A polynomial in normalised time over `[t0, t0 + dur]`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Poly<const N: usize> {
    a: [f64; N],
    t0: f64,
    dur: f64,
}

impl<const N: usize> Poly<N> {
    fn constant(x: f64, t0: f64, dur: f64) -> Self {
        let mut a = [0.0; N];
        a[0] = x;
        Poly { a, t0, dur }
    }

    /// `(p, ṗ, p̈)` at time `t` (clamped to the interval).
    fn eval(&self, t: f64) -> (f64, f64, f64) {
        let tau = ((t - self.t0) / self.dur).clamp(0.0, 1.0);
        let mut out = [0.0; 3];
        for (r, o) in out.iter_mut().enumerate() {
            *o =
                (0..N).map(|k| self.a[k] * basis(k, r, tau)).sum::<f64>() / self.dur.powi(r as i32);
        }
        (out[0], out[1], out[2])
    }
}

/// The boundary rows of one polynomial block: value, first and second derivative at τ = 0
/// and τ = 1. `bc` is in seconds (`p, ṗ, p̈` at start and end); the rows are in normalised
/// time, so derivatives are scaled by `dur` on the right-hand side and the matrix stays O(1).
fn boundary(qp: &mut FixedQp, row0: usize, col0: usize, n: usize, dur: f64, bc: [f64; 6]) {
    for (i, (tau, r)) in [(0.0, 0), (0.0, 1), (0.0, 2), (1.0, 0), (1.0, 1), (1.0, 2)]
        .into_iter()
        .enumerate()
    {
        for k in 0..n {
            let v = basis(k, r, tau);
            if v != 0.0 {
                qp.set_a(row0 + i, col0 + k, v);
            }
        }
        qp.b[row0 + i] = bc[i] * dur.powi(r as i32);
    }
}

/// The swing trajectory of one foot.
#[derive(Debug)]
pub struct SwingTrajectory {
    config: SwingConfig,
    xy: FixedQp,
    z: FixedQp,
    px: Poly<6>,
    py: Poly<6>,
    pz: Poly<10>,
    start_time: f64,
    swing_time: f64,
    apex_z: f64,
    yaw0: f64,
    yaw1: f64,
    target: [f64; 3],
    /// clarabel solves of the last update (for timing), s.
    pub last_solve_time: f64,
}

fn settings() -> clarabel::solver::DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .max_iter(50)
        .tol_feas(1e-9)
        .tol_gap_abs(1e-9)
        .tol_gap_rel(1e-9)
        .max_threads(1)
        .build()
        .unwrap_or_default()
}

impl SwingTrajectory {
    /// Builds both QPs (all allocation but clarabel's first factorisation happens here).
    pub fn new(config: SwingConfig) -> Self {
        // Block-diagonal x-y: variables [x (6), y (6)], rows [x bc (6), y bc (6)].
        let xy = FixedQp::new(
            NXY,
            NXY,
            0,
            |r, c| r / 6 == c / 6 && r % 6 >= 2 && c % 6 >= 2,
            |r, c| r / 6 == c / 6,
            settings(),
        );
        let z = FixedQp::new(NZ, 6, 0, |_, _| true, |_, _| true, settings());
        SwingTrajectory {
            config,
            xy,
            z,
            px: Poly::constant(0.0, 0.0, 1.0),
            py: Poly::constant(0.0, 0.0, 1.0),
            pz: Poly::constant(0.0, 0.0, 1.0),
            start_time: 0.0,
            swing_time: 1.0,
            apex_z: 0.0,
            yaw0: 0.0,
            yaw1: 0.0,
            target: [0.0; 3],
            last_solve_time: 0.0,
        }
    }

    /// The settings.
    pub fn config(&self) -> &SwingConfig {
        &self.config
    }

    /// The footstep being followed.
    pub fn target(&self) -> [f64; 3] {
        self.target
    }

    /// Starts a swing at lift-off: from `pos` (at rest) and `yaw`, ground at `pos.z`.
    pub fn start(&mut self, time: f64, swing_time: f64, pos: [f64; 3], yaw: f64) {
        self.start_time = time;
        self.swing_time = swing_time.max(0.05);
        self.apex_z = pos[2] + self.config.step_height;
        self.yaw0 = yaw;
        self.yaw1 = yaw;
        self.target = pos;
        self.px = Poly::constant(pos[0], time, self.swing_time);
        self.py = Poly::constant(pos[1], time, self.swing_time);
        self.pz = Poly::constant(pos[2], time, self.swing_time);
    }

    /// Ends the swing at `end` instead (step-time adaptation): the next
    /// [`SwingTrajectory::update`] re-solves to it. A later `end` changes nothing.
    pub fn end_at(&mut self, end: f64) {
        let t = (end - self.start_time).max(0.05);
        if t < self.swing_time {
            self.swing_time = t;
        }
    }

    /// Re-solves from the current desired state at `time` to `footstep` (world) with yaw
    /// `yaw`. Inside the freeze window only the yaw target changes nothing; returns the
    /// solve error if clarabel fails (the previous trajectory is kept).
    pub fn update(&mut self, time: f64, footstep: [f64; 3], yaw: f64) -> Result<(), QpError> {
        let end = self.start_time + self.swing_time;
        let remaining = end - time;
        self.last_solve_time = 0.0;
        if remaining <= self.config.freeze_time {
            return Ok(());
        }
        self.yaw1 = yaw;
        let footstep = [
            footstep[0],
            footstep[1],
            footstep[2] - self.config.touchdown_depth,
        ];
        self.target = footstep;
        let (x0, y0, z0) = (self.px.eval(time), self.py.eval(time), self.pz.eval(time));
        // x-y quintic (Eq. 3.42).
        let qp = &mut self.xy;
        qp.clear();
        for blk in 0..2 {
            for k in 2..6 {
                for l in 2..6 {
                    // ∫ p̈² dt = T_r⁻³ ∫ p''(τ)² dτ: the factor does not move the minimiser.
                    qp.p_dense[(6 * blk + k) * NXY + 6 * blk + l] = acc_gram(k, l);
                }
            }
        }
        let bx = [x0.0, x0.1, x0.2, footstep[0], 0.0, 0.0];
        let by = [y0.0, y0.1, y0.2, footstep[1], 0.0, 0.0];
        boundary(qp, 0, 0, 6, remaining, bx);
        boundary(qp, 6, 6, 6, remaining, by);
        let ixy = qp.solve()?;
        // z ninth-order (Eqs. 3.43–3.44): the apex at the swing's half time while it is ahead.
        let qz = &mut self.z;
        qz.clear();
        for k in 0..NZ {
            for l in 0..NZ {
                qz.p_dense[k * NZ + l] = acc_gram(k, l);
            }
        }
        let tau_apex = (self.start_time + self.swing_time / 2.0 - time) / remaining;
        if tau_apex > 0.0 {
            // Heavy against the O(1–10³) acceleration Gram entries, so the apex is met within
            // a fraction of a millimetre; heavier makes the problem badly scaled.
            let w = 1e5;
            let row: [f64; NZ] = core::array::from_fn(|k| basis(k, 0, tau_apex));
            let idx: [usize; NZ] = core::array::from_fn(|k| k);
            qz.add_row(&idx, &row, self.apex_z, w);
        }
        for k in 0..NZ {
            // A small ridge: without it clarabel stalls (InsufficientProgress) on some re-solves,
            // the degree-9 Gram being Hilbert-like. The boundary conditions stay exact.
            qz.add_diag(k, 1e-3);
        }
        let bz = [z0.0, z0.1, z0.2, footstep[2], 0.0, 0.0];
        boundary(qz, 0, 0, NZ, remaining, bz);
        let iz = qz.solve()?;
        self.last_solve_time = ixy.solve_time + iz.solve_time;
        let xs = &self.xy.x;
        self.px = Poly {
            a: core::array::from_fn(|k| xs[k]),
            t0: time,
            dur: remaining,
        };
        self.py = Poly {
            a: core::array::from_fn(|k| xs[6 + k]),
            t0: time,
            dur: remaining,
        };
        self.pz = Poly {
            a: core::array::from_fn(|k| self.z.x[k]),
            t0: time,
            dur: remaining,
        };
        Ok(())
    }

    /// The desired state at `time`.
    pub fn sample(&self, time: f64) -> SwingSample {
        let (x, y, z) = (self.px.eval(time), self.py.eval(time), self.pz.eval(time));
        let s = ((time - self.start_time) / self.swing_time).clamp(0.0, 1.0);
        let moving = time < self.start_time + self.swing_time;
        let mut out = SwingSample {
            pos: [x.0, y.0, z.0],
            vel: [x.1, y.1, z.1],
            acc: [x.2, y.2, z.2],
            yaw: self.yaw0 + (self.yaw1 - self.yaw0) * s,
            yaw_rate: if moving {
                (self.yaw1 - self.yaw0) / self.swing_time
            } else {
                0.0
            },
        };
        let late = time - (self.start_time + self.swing_time);
        if late > 0.0 {
            // Late touchdown: keep reaching down.
            out.pos[2] -= self.config.late_descent_speed * late;
            out.vel = [0.0, 0.0, -self.config.late_descent_speed];
            out.acc = [0.0; 3];
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    /// A 0.1 m step height and no freeze window: every update re-solves.
    fn apex_config() -> SwingConfig {
        SwingConfig {
            step_height: 0.1,
            freeze_time: 0.0,
            ..SwingConfig::default()
        }
    }

    #[test]
    fn quintic_and_ninth_order_meet_their_boundary_conditions_and_the_apex() {
        let mut s = SwingTrajectory::new(apex_config());
        s.start(1.0, 0.4, [0.1, 0.2, 0.02], 0.0);
        s.update(1.0, [0.4, 0.1, 0.02], 0.3).unwrap();
        let a = s.sample(1.0);
        let b = s.sample(1.4);
        let mid = s.sample(1.2);
        for k in 0..3 {
            assert!(
                close(a.vel[k], 0.0, 1e-6) && close(a.acc[k], 0.0, 1e-5),
                "{a:?}"
            );
            assert!(
                close(b.vel[k], 0.0, 1e-6) && close(b.acc[k], 0.0, 1e-5),
                "{b:?}"
            );
        }
        assert!(close(a.pos[0], 0.1, 1e-7) && close(a.pos[1], 0.2, 1e-7));
        assert!(close(b.pos[0], 0.4, 1e-7) && close(b.pos[1], 0.1, 1e-7));
        assert!(close(b.pos[2], 0.02, 1e-7));
        // Apex: step height above the lift-off ground at T/2, and the highest point.
        assert!(close(mid.pos[2], 0.12, 5e-4), "apex {}", mid.pos[2]);
        let top = (0..=400)
            .map(|k| s.sample(1.0 + k as f64 * 1e-3).pos[2])
            .fold(f64::MIN, f64::max);
        assert!(top < 0.12 + 5e-3);
        // The quintic at rest-to-rest is the minimum-jerk-like symmetric profile: half way.
        assert!(close(mid.pos[0], 0.25, 1e-6));
        assert!(close(mid.yaw, 0.15, 1e-12) && close(a.yaw_rate, 0.75, 1e-12));
    }

    #[test]
    fn a_swing_ended_early_reaches_its_footstep_at_rest_at_the_new_end() {
        let mut s = SwingTrajectory::new(apex_config());
        s.start(0.0, 0.4, [0.0, 0.1, 0.0], 0.0);
        s.update(0.0, [0.3, 0.1, 0.0], 0.0).unwrap();
        let before = s.sample(0.2);
        // Half-way (at the apex), cut to end at 0.32 s; a later end changes nothing.
        s.end_at(0.32);
        s.end_at(0.38);
        s.update(0.2, [0.3, -0.05, 0.0], 0.0).unwrap();
        let now = s.sample(0.2);
        let end = s.sample(0.32);
        for k in 0..3 {
            // Continuous where it was cut, at rest on the footstep at the new end.
            assert!(close(before.pos[k], now.pos[k], 1e-7), "{before:?} {now:?}");
            assert!(close(before.vel[k], now.vel[k], 1e-6), "{before:?} {now:?}");
            assert!(close(end.vel[k], 0.0, 1e-6), "{end:?}");
        }
        assert!(close(end.pos[0], 0.3, 1e-7) && close(end.pos[1], -0.05, 1e-7));
        assert!(close(end.pos[2], 0.0, 1e-7), "{end:?}");
        // Past the new end it is a late touchdown: reaching down.
        assert!(s.sample(0.34).pos[2] < 0.0);
    }

    #[test]
    fn re_solving_toward_a_moved_footstep_is_continuous() {
        let mut s = SwingTrajectory::new(SwingConfig::default());
        s.start(0.0, 0.4, [0.0, 0.1, 0.0], 0.0);
        s.update(0.0, [0.3, 0.1, 0.0], 0.0).unwrap();
        let dt = 0.002;
        let mut prev = s.sample(0.0);
        let mut t = 0.0;
        while t < 0.4 - 1e-9 {
            t += dt;
            // The footstep moves every step (a push seen by the planner).
            let target = [0.3 + 0.3 * t, 0.1 - 0.1 * t, 0.0];
            let before = s.sample(t);
            s.update(t, target, 0.0)
                .unwrap_or_else(|e| panic!("t {t}: {e}"));
            let after = s.sample(t);
            for k in 0..3 {
                assert!(close(before.pos[k], after.pos[k], 1e-7), "pos jump at {t}");
                assert!(close(before.vel[k], after.vel[k], 1e-5), "vel jump at {t}");
                assert!(close(before.acc[k], after.acc[k], 1e-3), "acc jump at {t}");
                // Bounded motion from step to step.
                assert!((after.pos[k] - prev.pos[k]).abs() < 0.02);
            }
            prev = after;
        }
        let end = s.sample(0.4);
        // Lands on the footstep frozen `freeze_time` before the end.
        let frozen = [0.3 + 0.3 * 0.35, 0.1 - 0.1 * 0.35];
        assert!(
            close(end.pos[0], frozen[0], 3e-3),
            "{:?} vs {frozen:?}",
            end.pos
        );
        assert!(close(end.pos[1], frozen[1], 2e-3));
        assert!(close(end.pos[2], 0.0, 1e-6));
        // Late: keeps reaching down.
        let late = s.sample(0.5);
        assert!(close(late.pos[2], -0.03, 1e-9) && late.vel[2] < 0.0);
    }
}
