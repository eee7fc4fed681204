//! Weights and gains of the whole-body controller, one set per behaviour (Tables 4.2, 4.3).
//!
//! A task's weight `w` enters the cost as `½·Σ w_k·(J q̈ + J̇ v − a_d)_k²` (Eq. 3.45a); its gains
//! give the desired acceleration of Eq. 3.46, `a_d = K_p Δp + K_d Δv + a_ref`.

use serde::Deserialize;

/// Weight and PD gains of a three-axis task.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Task3 {
    /// Per-axis weight (Table 4.2).
    pub weight: [f64; 3],
    /// Per-axis proportional gain (Table 4.3, upper row).
    #[serde(default)]
    pub kp: [f64; 3],
    /// Per-axis derivative gain (Table 4.3, lower row).
    #[serde(default)]
    pub kd: [f64; 3],
}

impl Task3 {
    /// A task that is off (zero weight).
    pub const OFF: Task3 = Task3 {
        weight: [0.0; 3],
        kp: [0.0; 3],
        kd: [0.0; 3],
    };
}

/// Weight and gains of a joint-posture task over `N` joints (arm: 4, head: 2).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Posture<const N: usize> {
    /// Per-joint weight.
    #[serde(with = "serde_arrays")]
    pub weight: [f64; N],
    /// Per-joint proportional gain.
    #[serde(with = "serde_arrays")]
    pub kp: [f64; N],
    /// Per-joint derivative gain.
    #[serde(with = "serde_arrays")]
    pub kd: [f64; N],
}

mod serde_arrays {
    use serde::{Deserialize, Deserializer};
    pub fn deserialize<'de, D: Deserializer<'de>, const N: usize>(
        d: D,
    ) -> Result<[f64; N], D::Error> {
        let v = Vec::<f64>::deserialize(d)?;
        let n = v.len();
        v.try_into()
            .map_err(|_| serde::de::Error::custom(format!("expected {N} values, found {n}")))
    }
}

/// The whole-body controller's parameters for one behaviour (a column of Tables 4.2 and 4.3).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WbcParams {
    /// Centre-of-mass position, world axes.
    pub com: Task3,
    /// Body (pelvis) orientation, body axes (roll, pitch, yaw).
    pub body_orientation: Task3,
    /// Centroidal angular momentum, world axes; desired rate `−K_d·k_G` (desired momentum
    /// zero, Section 4.3.1.3). Only `kd` is used.
    pub angular_momentum: Task3,
    /// Stance-foot contact points (toe and heel), world axes.
    pub stance_foot: Task3,
    /// Swing-foot sole position, world axes.
    pub swing_foot_position: Task3,
    /// Swing-foot orientation, axes of the foot's heading (roll, pitch, yaw).
    pub swing_foot_orientation: Task3,
    /// Arm posture, per arm (shoulder pitch, roll, yaw, elbow).
    pub arm_posture: Posture<4>,
    /// Head posture (neck pan, tilt).
    pub head_posture: Posture<2>,
    /// Force regularisation weight (Table 4.2).
    pub force_regularization: f64,
    /// Joint-acceleration regularisation weight (Table 4.2).
    pub qddot_regularization: f64,
    /// Friction coefficient of the pyramid (below MuJoCo's μ = 1 for margin).
    pub friction: f64,
    /// Largest normal force per contact point, N.
    pub max_normal_force: f64,
}

impl WbcParams {
    /// Checks the values: finite, non-negative weights and gains, `0 < friction`, positive
    /// force bound. Returns the first offending field's name.
    pub fn validate(&self) -> Result<(), String> {
        let tasks = [
            ("com", &self.com),
            ("body_orientation", &self.body_orientation),
            ("angular_momentum", &self.angular_momentum),
            ("stance_foot", &self.stance_foot),
            ("swing_foot_position", &self.swing_foot_position),
            ("swing_foot_orientation", &self.swing_foot_orientation),
        ];
        let ok = |x: f64| x.is_finite() && x >= 0.0;
        for (name, t) in tasks {
            for (what, v) in [("weight", t.weight), ("kp", t.kp), ("kd", t.kd)] {
                if !v.iter().all(|x| ok(*x)) {
                    return Err(format!("{name}.{what} must be finite and >= 0, got {v:?}"));
                }
            }
        }
        let posture = [
            ("arm_posture.weight", &self.arm_posture.weight[..]),
            ("arm_posture.kp", &self.arm_posture.kp[..]),
            ("arm_posture.kd", &self.arm_posture.kd[..]),
            ("head_posture.weight", &self.head_posture.weight[..]),
            ("head_posture.kp", &self.head_posture.kp[..]),
            ("head_posture.kd", &self.head_posture.kd[..]),
        ];
        for (name, v) in posture {
            if !v.iter().all(|x| ok(*x)) {
                return Err(format!("{name} must be finite and >= 0, got {v:?}"));
            }
        }
        if !(self.force_regularization.is_finite() && self.force_regularization > 0.0) {
            return Err(format!(
                "force_regularization must be > 0, got {}",
                self.force_regularization
            ));
        }
        if !(self.qddot_regularization.is_finite() && self.qddot_regularization > 0.0) {
            return Err(format!(
                "qddot_regularization must be > 0, got {}",
                self.qddot_regularization
            ));
        }
        if !(self.friction.is_finite() && self.friction > 0.0 && self.friction <= 2.0) {
            return Err(format!("friction must be in (0, 2], got {}", self.friction));
        }
        if !(self.max_normal_force.is_finite() && self.max_normal_force > 0.0) {
            return Err(format!(
                "max_normal_force must be > 0, got {}",
                self.max_normal_force
            ));
        }
        Ok(())
    }

    /// The Balancing column of Tables 4.2 and 4.3.
    pub fn balancing() -> WbcParams {
        WbcParams {
            com: Task3 {
                weight: [10.0, 10.0, 100.0],
                kp: [50.0, 50.0, 50.0],
                kd: [10.0, 10.0, 15.0],
            },
            body_orientation: Task3 {
                weight: [80.0, 80.0, 80.0],
                kp: [500.0, 500.0, 200.0],
                kd: [25.0, 25.0, 20.0],
            },
            angular_momentum: Task3 {
                weight: [10.0, 10.0, 0.1],
                kp: [0.0; 3],
                kd: [10.0, 10.0, 1.0],
            },
            stance_foot: Task3 {
                weight: [1000.0; 3],
                kp: [1000.0; 3],
                kd: [100.0; 3],
            },
            swing_foot_position: Task3 {
                weight: [10.0; 3],
                kp: [100.0; 3],
                kd: [10.0; 3],
            },
            swing_foot_orientation: Task3 {
                weight: [1.0; 3],
                kp: [0.0, 50.0, 300.0],
                kd: [0.0, 10.0, 50.0],
            },
            arm_posture: Posture {
                weight: [1.0; 4],
                kp: [100.0; 4],
                kd: [20.0; 4],
            },
            head_posture: Posture {
                weight: [1.0; 2],
                kp: [100.0; 2],
                kd: [20.0; 2],
            },
            force_regularization: 0.001,
            qddot_regularization: 0.0001,
            friction: 0.7,
            max_normal_force: 1500.0,
        }
    }

    /// The Walking column of Tables 4.2 and 4.3. CoM x-y has no position gain: in walking the
    /// horizontal CoM is left to foot placement (Section 4.3.1).
    pub fn walking() -> WbcParams {
        WbcParams {
            com: Task3 {
                weight: [1.0, 1.0, 100.0],
                kp: [0.0, 0.0, 100.0],
                kd: [2.5, 2.5, 5.0],
            },
            body_orientation: Task3 {
                weight: [20.0, 20.0, 40.0],
                kp: [250.0, 250.0, 100.0],
                kd: [40.0, 40.0, 10.0],
            },
            angular_momentum: Task3 {
                weight: [10.0, 10.0, 10.0],
                kp: [0.0; 3],
                kd: [10.0, 10.0, 10.0],
            },
            stance_foot: Task3 {
                weight: [1000.0; 3],
                kp: [50.0; 3],
                kd: [5.0; 3],
            },
            swing_foot_position: Task3 {
                weight: [40.0; 3],
                kp: [1500.0, 1500.0, 1000.0],
                kd: [5.0, 5.0, 20.0],
            },
            swing_foot_orientation: Task3 {
                weight: [1.0; 3],
                kp: [0.0, 25.0, 150.0],
                kd: [0.0, 5.0, 25.0],
            },
            arm_posture: Posture {
                weight: [10.0; 4],
                kp: [100.0; 4],
                kd: [20.0; 4],
            },
            head_posture: Posture {
                weight: [10.0; 2],
                kp: [100.0; 2],
                kd: [20.0; 2],
            },
            force_regularization: 0.001,
            qddot_regularization: 0.0001,
            friction: 0.7,
            max_normal_force: 1500.0,
        }
    }

    /// The Running column of Tables 4.2 and 4.3: the Walking column with a stiffer CoM height
    /// and body orientation, a softer swing foot in x-y, more swing-foot yaw weight and more
    /// force regularisation.
    pub fn running() -> WbcParams {
        let w = WbcParams::walking();
        WbcParams {
            com: Task3 {
                kp: [0.0, 0.0, 300.0],
                kd: [2.5, 2.5, 60.0],
                ..w.com
            },
            body_orientation: Task3 {
                kp: [500.0, 500.0, 200.0],
                kd: [40.0, 40.0, 40.0],
                ..w.body_orientation
            },
            swing_foot_position: Task3 {
                kp: [250.0, 250.0, 1500.0],
                kd: [2.5, 2.5, 20.0],
                ..w.swing_foot_position
            },
            swing_foot_orientation: Task3 {
                weight: [1.0, 1.0, 10.0],
                ..w.swing_foot_orientation
            },
            force_regularization: 0.005,
            ..w
        }
    }
}

/// Joint position and velocity limits as rows of the QP (`[joint_limits]` in `config/wbc.toml`).
///
/// Eq. 3.45 has no joint-limit rows; without them a long swing or an impact can drive a knee
/// past its soft limit while every task is met. Each joint gets
/// `q̈_min − s ≤ q̈ ≤ q̈_max + s`, `s ≥ 0`, with the bounds that stop it at the limit within
/// `horizon` under constant acceleration, `q̈_max = 2·(q_hi − q − v·T)/T²`, and that keep
/// `|v| ≤ velocity_max` after `T`, `q̈_max ≤ (v_max − v)/T` (Del Prete, "Joint position and
/// velocity bounds in discrete-time acceleration/torque control", RA-L 2018, takes the same
/// horizon view). The slack `s` costs `slack_weight·(s + ½·s²)`: the linear term makes the
/// penalty exact (no slack while the rows' multipliers stay below the weight), the quadratic one
/// grows it with the violation, and the problem stays feasible when the torque limits cannot stop
/// the joint in time; the solution then stops it as hard as they allow. 1e3 costs about one
/// interior-point iteration over no rows; 1e5 cost eight.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointLimits {
    /// Horizon `T` of the bounds, s; 0 turns the rows off (they stay in the pattern, loose).
    pub horizon: f64,
    /// Distance kept inside the model's soft position limits (Appendix C), rad.
    pub margin: f64,
    /// Joint speed bound, rad/s.
    pub velocity_max: f64,
    /// Weight of the slack's cost `w·(s + ½·s²)`, s in rad/s².
    pub slack_weight: f64,
}

impl Default for JointLimits {
    fn default() -> Self {
        JointLimits {
            horizon: 0.05,
            margin: 0.0,
            velocity_max: 14.0,
            slack_weight: 1e3,
        }
    }
}

impl JointLimits {
    /// Off: no joint-limit rows act.
    pub const OFF: JointLimits = JointLimits {
        horizon: 0.0,
        margin: 0.0,
        velocity_max: 14.0,
        slack_weight: 1e3,
    };

    /// Checks the values; returns the first offending field's name.
    pub fn validate(&self) -> Result<(), String> {
        let fields = [
            ("joint_limits.horizon", self.horizon, 0.0),
            ("joint_limits.margin", self.margin, 0.0),
        ];
        for (name, v, min) in fields {
            if !(v.is_finite() && v >= min) {
                return Err(format!("{name} must be finite and >= {min}, got {v}"));
            }
        }
        for (name, v) in [
            ("joint_limits.velocity_max", self.velocity_max),
            ("joint_limits.slack_weight", self.slack_weight),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name} must be finite and > 0, got {v}"));
            }
        }
        Ok(())
    }

    /// The `(q̈_min, q̈_max)` bounds of one joint at position `q` and rate `v` inside the position
    /// limits `(lo, hi)`. `None` when the rows are off.
    pub fn bounds(&self, q: f64, v: f64, lo: f64, hi: f64) -> Option<(f64, f64)> {
        let t = self.horizon;
        if t <= 0.0 {
            return None;
        }
        let (lo, hi) = (lo + self.margin, hi - self.margin);
        let pos_max = 2.0 * (hi - q - v * t) / (t * t);
        let pos_min = 2.0 * (lo - q - v * t) / (t * t);
        let vel_max = (self.velocity_max - v) / t;
        let vel_min = (-self.velocity_max - v) / t;
        Some((pos_min.max(vel_min), pos_max.min(vel_max)))
    }
}
