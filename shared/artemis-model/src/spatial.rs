//! Spatial algebra used by the algorithms: rigid transforms, motion and force vectors, and
//! rigid-body inertias (Featherstone, *Rigid Body Dynamics Algorithms*, 2008, ch. 2).
//!
//! Ordering: every 6-vector is **linear first, then angular**, the same as the generalized
//! velocity `v` of this crate (`[base linear, base angular, joints]`) and Pinocchio. Featherstone
//! writes angular first; the formulas below are his, reordered.
//!
//! Notation: `X_ab` style names follow Drake's monogram rule: [`Se3`] `m_ab` is the pose of frame
//! `b` in frame `a`; a vector suffixed `_a` is expressed in frame `a`.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3, Vector6};

/// 3-vector of `f64`.
pub type Vec3 = Vector3<f64>;
/// 3×3 matrix of `f64`.
pub type Mat3 = Matrix3<f64>;

/// Skew-symmetric matrix `[v]×` such that `[v]× w = v × w`.
#[inline]
pub fn skew(v: &Vec3) -> Mat3 {
    Mat3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Rotation matrix about the local z axis by `angle` radians.
#[inline]
pub fn rot_z(angle: f64) -> Mat3 {
    let (s, c) = angle.sin_cos();
    Mat3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Rotation from URDF roll-pitch-yaw (fixed axes): `R = Rz(yaw)·Ry(pitch)·Rx(roll)`.
pub fn rpy_to_matrix(rpy: [f64; 3]) -> Mat3 {
    let (sr, cr) = rpy[0].sin_cos();
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    Mat3::new(
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    )
}

/// A rigid transform (element of SE(3)): `p_a = r · p_b + t` maps coordinates in the child
/// frame `b` to the parent frame `a`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Se3 {
    /// Rotation `R_ab` (columns are `b`'s axes expressed in `a`).
    pub r: Mat3,
    /// Position of `b`'s origin in `a` [m].
    pub t: Vec3,
}

impl Default for Se3 {
    fn default() -> Self {
        Self::identity()
    }
}

impl Se3 {
    /// The identity transform.
    pub fn identity() -> Self {
        Se3 {
            r: Mat3::identity(),
            t: Vec3::zeros(),
        }
    }

    /// From a rotation and a translation.
    pub fn new(r: Mat3, t: Vec3) -> Self {
        Se3 { r, t }
    }

    /// Composition `self · other` (`m_ab · m_bc = m_ac`).
    #[inline]
    pub fn compose(&self, other: &Se3) -> Se3 {
        Se3 {
            r: self.r * other.r,
            t: self.r * other.t + self.t,
        }
    }

    /// Inverse transform.
    #[inline]
    pub fn inverse(&self) -> Se3 {
        let rt = self.r.transpose();
        Se3 {
            r: rt,
            t: -(rt * self.t),
        }
    }

    /// Maps a point from the child frame to the parent frame.
    #[inline]
    pub fn act_point(&self, p: &Vec3) -> Vec3 {
        self.r * p + self.t
    }

    /// Expresses a motion vector given in the parent frame `a` (at `a`'s origin) in the child
    /// frame `b` (at `b`'s origin): `v_b = X_ba · v_a`.
    #[inline]
    pub fn inv_act_motion(&self, m: &Motion) -> Motion {
        let ang = self.r.tr_mul(&m.ang);
        let lin = self.r.tr_mul(&(m.lin + m.ang.cross(&self.t)));
        Motion { lin, ang }
    }

    /// Expresses a motion vector given in the child frame `b` in the parent frame `a`.
    #[inline]
    pub fn act_motion(&self, m: &Motion) -> Motion {
        let ang = self.r * m.ang;
        let lin = self.r * m.lin + self.t.cross(&ang);
        Motion { lin, ang }
    }

    /// Expresses a force given in the child frame `b` (about `b`'s origin) in the parent
    /// frame `a` (about `a`'s origin): `f_a = X_baᵀ · f_b`.
    #[inline]
    pub fn act_force(&self, f: &Force) -> Force {
        let lin = self.r * f.lin;
        let ang = self.r * f.ang + self.t.cross(&lin);
        Force { lin, ang }
    }

    /// Unit quaternion of the rotation, as `[x, y, z, w]`.
    pub fn quaternion_xyzw(&self) -> [f64; 4] {
        let q = UnitQuaternion::from_matrix(&self.r);
        [q.i, q.j, q.k, q.w]
    }
}

/// Rotation matrix of a quaternion given as `[x, y, z, w]`. The quaternion is normalised first;
/// a zero quaternion gives the identity.
#[inline]
pub fn quat_xyzw_to_matrix(q: [f64; 4]) -> Mat3 {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if n.is_nan() || n <= 0.0 {
        return Mat3::identity();
    }
    let uq = UnitQuaternion::new_unchecked(Quaternion::new(q[3] / n, q[0] / n, q[1] / n, q[2] / n));
    uq.to_rotation_matrix().into_inner()
}

/// A spatial motion vector (twist or spatial acceleration): linear part at the frame origin,
/// then angular part, both expressed in the same frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion {
    /// Linear component [m/s or m/s²].
    pub lin: Vec3,
    /// Angular component [rad/s or rad/s²].
    pub ang: Vec3,
}

impl Motion {
    /// The zero motion.
    pub fn zero() -> Self {
        Motion {
            lin: Vec3::zeros(),
            ang: Vec3::zeros(),
        }
    }

    /// From a 6-vector `[linear; angular]`.
    pub fn from_vector(v: &Vector6<f64>) -> Self {
        Motion {
            lin: Vec3::new(v[0], v[1], v[2]),
            ang: Vec3::new(v[3], v[4], v[5]),
        }
    }

    /// As a 6-vector `[linear; angular]`.
    pub fn to_vector(&self) -> Vector6<f64> {
        Vector6::new(
            self.lin.x, self.lin.y, self.lin.z, self.ang.x, self.ang.y, self.ang.z,
        )
    }

    /// Motion cross product `self ×ₘ m` (Featherstone Eq. 2.31, reordered).
    #[inline]
    pub fn cross_motion(&self, m: &Motion) -> Motion {
        Motion {
            lin: self.ang.cross(&m.lin) + self.lin.cross(&m.ang),
            ang: self.ang.cross(&m.ang),
        }
    }

    /// `self ×ₘ (ż · qd)`: cross product with a unit twist about the local z axis times `qd`.
    #[inline]
    pub fn cross_z(&self, qd: f64) -> Motion {
        // m = (0, 0, 0 | 0, 0, qd)
        Motion {
            lin: Vec3::new(self.lin.y * qd, -self.lin.x * qd, 0.0),
            ang: Vec3::new(self.ang.y * qd, -self.ang.x * qd, 0.0),
        }
    }

    /// Force cross product `self ×* f` (Featherstone Eq. 2.32, reordered).
    #[inline]
    pub fn cross_force(&self, f: &Force) -> Force {
        Force {
            lin: self.ang.cross(&f.lin),
            ang: self.ang.cross(&f.ang) + self.lin.cross(&f.lin),
        }
    }
}

impl core::ops::Add for Motion {
    type Output = Motion;
    fn add(self, o: Motion) -> Motion {
        Motion {
            lin: self.lin + o.lin,
            ang: self.ang + o.ang,
        }
    }
}

/// A spatial force vector (wrench or momentum): linear part, then the moment about the frame
/// origin, both expressed in the same frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Force {
    /// Force or linear momentum [N or kg·m/s].
    pub lin: Vec3,
    /// Moment about the origin [N·m or kg·m²/s].
    pub ang: Vec3,
}

impl Force {
    /// The zero force.
    pub fn zero() -> Self {
        Force {
            lin: Vec3::zeros(),
            ang: Vec3::zeros(),
        }
    }

    /// As a 6-vector `[linear; angular]`.
    pub fn to_vector(&self) -> Vector6<f64> {
        Vector6::new(
            self.lin.x, self.lin.y, self.lin.z, self.ang.x, self.ang.y, self.ang.z,
        )
    }
}

impl core::ops::Add for Force {
    type Output = Force;
    fn add(self, o: Force) -> Force {
        Force {
            lin: self.lin + o.lin,
            ang: self.ang + o.ang,
        }
    }
}

impl core::ops::AddAssign for Force {
    fn add_assign(&mut self, o: Force) {
        self.lin += o.lin;
        self.ang += o.ang;
    }
}

/// Rigid-body spatial inertia about a frame's origin, stored as mass `m`, first moment
/// `h = m·c` and rotational inertia `i_o` about the origin (not about the CoM).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia {
    /// Mass [kg].
    pub mass: f64,
    /// First moment of mass `m·c` [kg·m], with `c` the CoM in this frame.
    pub h: Vec3,
    /// Rotational inertia about the frame origin [kg·m²].
    pub i_o: Mat3,
}

impl Default for Inertia {
    fn default() -> Self {
        Self::zero()
    }
}

impl Inertia {
    /// Zero inertia (a massless body).
    pub fn zero() -> Self {
        Inertia {
            mass: 0.0,
            h: Vec3::zeros(),
            i_o: Mat3::zeros(),
        }
    }

    /// From mass, CoM `c` and rotational inertia about the CoM `i_c` (all in this frame), by
    /// the parallel-axis theorem `I_o = I_c + m [c]×ᵀ [c]×`.
    pub fn from_com(mass: f64, c: Vec3, i_c: Mat3) -> Self {
        let sc = skew(&c);
        Inertia {
            mass,
            h: c * mass,
            i_o: i_c + mass * sc.transpose() * sc,
        }
    }

    /// Centre of mass in this frame (the origin for a massless body).
    pub fn com(&self) -> Vec3 {
        if self.mass > 0.0 {
            self.h / self.mass
        } else {
            Vec3::zeros()
        }
    }

    /// Rotational inertia about the CoM.
    pub fn i_com(&self) -> Mat3 {
        let c = self.com();
        let sc = skew(&c);
        self.i_o - self.mass * sc.transpose() * sc
    }

    /// `I · v`: the momentum of a body with this inertia moving with twist `v`.
    #[inline]
    pub fn mul_motion(&self, v: &Motion) -> Force {
        Force {
            lin: self.mass * v.lin - self.h.cross(&v.ang),
            ang: self.h.cross(&v.lin) + self.i_o * v.ang,
        }
    }

    /// `I · ż`: the momentum of a unit rotation about the local z axis.
    #[inline]
    pub fn mul_z(&self) -> Force {
        // -h × z = (-h_y, h_x, 0)
        Force {
            lin: Vec3::new(-self.h.y, self.h.x, 0.0),
            ang: self.i_o.column(2).into_owned(),
        }
    }

    /// This inertia (given in child frame `b`) expressed in the parent frame `a`, with
    /// `m_ab` the child's pose in the parent.
    #[inline]
    pub fn transformed(&self, m_ab: &Se3) -> Inertia {
        let rh = m_ab.r * self.h;
        let p = m_ab.t;
        let rir = m_ab.r * self.i_o * m_ab.r.transpose();
        // Σ m (|r'|² I − r' r'ᵀ) with r' = p + R r, expanded.
        let pp = p.dot(&p);
        let prh = p.dot(&rh);
        let mut i_o = rir;
        i_o += Mat3::identity() * (self.mass * pp + 2.0 * prh);
        i_o -= self.mass * p * p.transpose() + p * rh.transpose() + rh * p.transpose();
        Inertia {
            mass: self.mass,
            h: rh + self.mass * p,
            i_o,
        }
    }

    /// Sum of two inertias expressed in the same frame.
    #[inline]
    pub fn add(&self, o: &Inertia) -> Inertia {
        Inertia {
            mass: self.mass + o.mass,
            h: self.h + o.h,
            i_o: self.i_o + o.i_o,
        }
    }

    /// Kinetic energy `½ vᵀ I v` of a body with this inertia moving with twist `v`.
    pub fn kinetic_energy(&self, v: &Motion) -> f64 {
        let f = self.mul_motion(v);
        0.5 * (f.lin.dot(&v.lin) + f.ang.dot(&v.ang))
    }
}

/// SO(3) exponential of a rotation vector.
pub fn exp3(w: &Vec3) -> Mat3 {
    let th = w.norm();
    let k = skew(w);
    if th < 1e-8 {
        return Mat3::identity() + k + 0.5 * k * k;
    }
    Mat3::identity() + (th.sin() / th) * k + ((1.0 - th.cos()) / (th * th)) * k * k
}

/// SO(3) logarithm: the rotation vector of `r` (angle in [0, π]).
pub fn log3(r: &Mat3) -> Vec3 {
    let uq = UnitQuaternion::from_matrix(r);
    uq.scaled_axis()
}

/// SE(3) exponential of a twist `[v; ω]` given in the body frame: the transform reached after
/// one unit of time at constant body twist.
pub fn exp6(m: &Motion) -> Se3 {
    let w = m.ang;
    let th = w.norm();
    let k = skew(&w);
    let r = exp3(&w);
    let v_mat = if th < 1e-8 {
        Mat3::identity() + 0.5 * k + k * k / 6.0
    } else {
        Mat3::identity()
            + ((1.0 - th.cos()) / (th * th)) * k
            + ((th - th.sin()) / (th * th * th)) * k * k
    };
    Se3 {
        r,
        t: v_mat * m.lin,
    }
}

/// SE(3) logarithm: the body twist `ξ` with `exp6(ξ) = m`.
pub fn log6(m: &Se3) -> Motion {
    let w = log3(&m.r);
    let th = w.norm();
    let k = skew(&w);
    let v_inv = if th < 1e-8 {
        Mat3::identity() - 0.5 * k + k * k / 12.0
    } else {
        let half = 0.5 * th;
        Mat3::identity() - 0.5 * k + ((1.0 - half * half.cos() / half.sin()) / (th * th)) * k * k
    };
    Motion {
        lin: v_inv * m.t,
        ang: w,
    }
}

/// Parameters `(s, t)` ∈ [0, 1]² of the closest points `p₁ + s·(q₁ − p₁)` and
/// `p₂ + t·(q₂ − p₂)` of two segments (Ericson, *Real-Time Collision Detection*, 5.1.9).
pub fn closest_segment_params(p1: Vec3, q1: Vec3, p2: Vec3, q2: Vec3) -> (f64, f64) {
    const EPS: f64 = 1e-12;
    let d1 = q1 - p1;
    let d2 = q2 - p2;
    let r = p1 - p2;
    let a = d1.dot(&d1);
    let e = d2.dot(&d2);
    let f = d2.dot(&r);
    if a <= EPS && e <= EPS {
        return (0.0, 0.0);
    }
    if a <= EPS {
        return (0.0, (f / e).clamp(0.0, 1.0));
    }
    let c = d1.dot(&r);
    if e <= EPS {
        return ((-c / a).clamp(0.0, 1.0), 0.0);
    }
    let b = d1.dot(&d2);
    let denom = a * e - b * b;
    let s = if denom > EPS * a * e {
        ((b * f - c * e) / denom).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let t = (b * s + f) / e;
    if t < 0.0 {
        ((-c / a).clamp(0.0, 1.0), 0.0)
    } else if t > 1.0 {
        (((b - c) / a).clamp(0.0, 1.0), 1.0)
    } else {
        (s, t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn some_se3() -> Se3 {
        Se3::new(rpy_to_matrix([0.3, -0.7, 1.9]), Vec3::new(0.1, -0.4, 0.25))
    }

    #[test]
    fn rpy_matches_composed_rotations() {
        let rpy = [0.3, -0.7, 1.9];
        let rx = UnitQuaternion::from_euler_angles(rpy[0], 0.0, 0.0);
        let ry = UnitQuaternion::from_euler_angles(0.0, rpy[1], 0.0);
        let rz = UnitQuaternion::from_euler_angles(0.0, 0.0, rpy[2]);
        let r = (rz * ry * rx).to_rotation_matrix().into_inner();
        assert!((r - rpy_to_matrix(rpy)).norm() < 1e-14);
    }

    #[test]
    fn exp_log_round_trip() {
        let m = some_se3();
        let back = exp6(&log6(&m));
        assert!((back.r - m.r).norm() < 1e-12);
        assert!((back.t - m.t).norm() < 1e-12);
    }

    #[test]
    fn force_and_motion_transforms_are_dual() {
        // The power f·v is frame-invariant.
        let x = some_se3();
        let v_b = Motion {
            lin: Vec3::new(0.3, 0.2, -0.1),
            ang: Vec3::new(-0.5, 0.4, 0.9),
        };
        let f_b = Force {
            lin: Vec3::new(1.0, -2.0, 0.5),
            ang: Vec3::new(0.2, 0.1, -0.3),
        };
        let v_a = x.act_motion(&v_b);
        let f_a = x.act_force(&f_b);
        let p_b = f_b.lin.dot(&v_b.lin) + f_b.ang.dot(&v_b.ang);
        let p_a = f_a.lin.dot(&v_a.lin) + f_a.ang.dot(&v_a.ang);
        assert!((p_a - p_b).abs() < 1e-12);
        let back = x.inv_act_motion(&v_a);
        assert!((back.lin - v_b.lin).norm() < 1e-12 && (back.ang - v_b.ang).norm() < 1e-12);
    }

    #[test]
    fn transformed_inertia_gives_same_momentum() {
        let i_b = Inertia::from_com(
            2.5,
            Vec3::new(0.1, -0.05, 0.2),
            Mat3::new(0.03, 0.001, 0.0, 0.001, 0.02, 0.002, 0.0, 0.002, 0.025),
        );
        let x = some_se3();
        let v_b = Motion {
            lin: Vec3::new(0.3, 0.2, -0.1),
            ang: Vec3::new(-0.5, 0.4, 0.9),
        };
        let h_a = x.act_force(&i_b.mul_motion(&v_b));
        let h_a2 = i_b.transformed(&x).mul_motion(&x.act_motion(&v_b));
        assert!((h_a.lin - h_a2.lin).norm() < 1e-12 && (h_a.ang - h_a2.ang).norm() < 1e-12);
    }
}
