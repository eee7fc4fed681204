//! What BALANCE and WALK share around the whole-body QP: the generalized state built from the
//! estimate, and the joint references integrated from the QP's `q̈`, so that the joint PD only
//! corrects what the model misses (Section 4.3.1.2).

use artemis_estimation::StateEstimate;
use artemis_joints::N_JOINTS;
use artemis_model::Model;

/// `q` and `v` (Section 2.3.3) from the estimated base and the measured joints.
#[derive(Debug)]
pub(crate) struct Generalized {
    pub q: Vec<f64>,
    pub v: Vec<f64>,
}

impl Generalized {
    pub fn new(model: &Model) -> Self {
        Generalized {
            q: model.neutral(),
            v: vec![0.0; model.nv],
        }
    }

    pub fn load(&mut self, est: &StateEstimate, q: &[f64; N_JOINTS], dq: &[f64; N_JOINTS]) {
        self.q[0..3].copy_from_slice(&est.base_position);
        self.q[3..7].copy_from_slice(&est.base_quat);
        artemis_model::normalize(&mut self.q);
        self.q[7..].copy_from_slice(q);
        self.v[0..3].copy_from_slice(&est.base_lin_vel);
        self.v[3..6].copy_from_slice(&est.base_ang_vel);
        self.v[6..].copy_from_slice(dq);
    }
}

/// Joint references `q_des`, `q̇_des` integrated from the WBC's `q̈`, leaking toward the
/// measurement so the PD corrects the model's error over a short horizon and never builds
/// up; within `max_error` of the measurement and inside the soft limits, with `q̇_des` inside
/// the Appendix C velocity limits (a QP spike at a contact change must not command more).
#[derive(Debug)]
pub(crate) struct JointReferences {
    pub q_des: [f64; N_JOINTS],
    pub dq_des: [f64; N_JOINTS],
    lower: [f64; N_JOINTS],
    upper: [f64; N_JOINTS],
    max_velocity: [f64; N_JOINTS],
    leak: f64,
    max_error: f64,
}

impl JointReferences {
    pub fn new(model: &Model, leak: f64, max_error: f64) -> Self {
        let mut lower = [0.0; N_JOINTS];
        let mut upper = [0.0; N_JOINTS];
        lower.copy_from_slice(&model.lower_limits[..N_JOINTS]);
        upper.copy_from_slice(&model.upper_limits[..N_JOINTS]);
        let max_velocity = core::array::from_fn(|k| model.velocity_limits[k].abs());
        JointReferences {
            q_des: [0.0; N_JOINTS],
            dq_des: [0.0; N_JOINTS],
            lower,
            upper,
            max_velocity,
            leak,
            max_error,
        }
    }

    /// Restarts the references at `q`, `dq`. A non-finite measurement (a bad sample at the
    /// switch) starts that joint at rest inside its limits instead: copied in, a NaN would stay
    /// in the reference for the whole behaviour (artemis-fuzz found one entering RUN).
    pub fn start(&mut self, q: &[f64; N_JOINTS], dq: &[f64; N_JOINTS]) {
        for k in 0..N_JOINTS {
            self.q_des[k] = if q[k].is_finite() {
                q[k]
            } else {
                0.0f64.clamp(self.lower[k], self.upper[k])
            };
            self.dq_des[k] = if dq[k].is_finite() { dq[k] } else { 0.0 };
        }
    }

    /// One step of length `dt` with the joint part of the QP's `q̈` (`qdd[6..]`).
    pub fn integrate(&mut self, qdd: &[f64], q: &[f64; N_JOINTS], dq: &[f64; N_JOINTS], dt: f64) {
        let leak = (self.leak * dt).min(1.0);
        if !(dt.is_finite() && qdd[6..6 + N_JOINTS].iter().all(|a| a.is_finite())) {
            return;
        }
        for k in 0..N_JOINTS {
            if !(q[k].is_finite() && dq[k].is_finite()) {
                // Hold this joint's reference through a bad sample.
                continue;
            }
            let a = qdd[6 + k];
            self.dq_des[k] += a * dt;
            self.dq_des[k] += (dq[k] - self.dq_des[k]) * leak;
            let v = self.max_velocity[k];
            self.dq_des[k] = self.dq_des[k].clamp(-v, v);
            self.q_des[k] += self.dq_des[k] * dt + 0.5 * a * dt * dt;
            self.q_des[k] += (q[k] - self.q_des[k]) * leak;
            let e = self.max_error;
            self.q_des[k] = self.q_des[k]
                .clamp(q[k] - e, q[k] + e)
                .clamp(self.lower[k], self.upper[k]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn velocity_references_stay_inside_the_appendix_c_limits() {
        let model = artemis_model::load_default().unwrap();
        let mut r = JointReferences::new(&model, 0.0, 1.0);
        let q = [0.5; N_JOINTS];
        r.start(&q, &[0.0; N_JOINTS]);
        // A q̈ spike of 1e5 rad/s² for one 2 ms step would ask for 200 rad/s.
        let mut qdd = vec![0.0; 6 + N_JOINTS];
        qdd[6 + 3] = 1e5;
        qdd[6 + 8] = -1e5;
        r.integrate(&qdd, &q, &[0.0; N_JOINTS], 0.002);
        assert_eq!(r.dq_des[3], model.velocity_limits[3]);
        assert_eq!(r.dq_des[8], -model.velocity_limits[8]);
        assert!(r.dq_des[3] > 0.0 && r.dq_des[0] == 0.0);
    }

    #[test]
    fn a_non_finite_sample_never_enters_the_references() {
        let model = artemis_model::load_default().unwrap();
        let mut r = JointReferences::new(&model, 10.0, 0.2);
        let mut q = [0.5; N_JOINTS];
        let mut dq = [0.1; N_JOINTS];
        q[2] = f64::NAN;
        dq[3] = f64::INFINITY;
        r.start(&q, &dq);
        let finite = |r: &JointReferences| r.q_des.iter().chain(&r.dq_des).all(|x| x.is_finite());
        assert!(finite(&r), "{:?} {:?}", r.q_des, r.dq_des);
        // A bad sample mid-behaviour holds that joint; a NaN q̈ holds all.
        let mut qdd = vec![1.0; 6 + N_JOINTS];
        r.integrate(&qdd, &q, &dq, 0.002);
        assert!(finite(&r));
        qdd[6 + 5] = f64::NAN;
        r.integrate(&qdd, &[0.5; N_JOINTS], &[0.1; N_JOINTS], 0.002);
        assert!(finite(&r));
        // Finite again: the references track the measurement.
        qdd[6 + 5] = 0.0;
        for _ in 0..500 {
            r.integrate(&qdd, &[0.5; N_JOINTS], &[0.0; N_JOINTS], 0.002);
        }
        assert!((r.q_des[2] - 0.5).abs() < 0.2, "{}", r.q_des[2]);
    }
}
