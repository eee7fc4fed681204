//! # artemis-wbc
//!
//! The weighted whole-body controller of Section 3.2.6: the QP of Eq. 3.45 with the full
//! dynamics and torque limits (the variant below Eq. 3.45), solved with clarabel.
//!
//! Decision variables `x = [q̈ (26), f (12), τ (20), s (20), s_c (6)]`: generalized
//! accelerations, the forces of the four contact points (left toe, left heel, right toe, right
//! heel; world axes), the joint torques, one joint-limit slack per joint and one slack per
//! self-collision pair. Constraints:
//! - `M q̈ + h = Sᵀτ + J_cᵀ f` (26 equality rows; `M` carries the reflected inertia of
//!   Table 4.5, see `artemis_model::crba`);
//! - per point in contact a friction pyramid `|f_x|, |f_y| ≤ μ f_z` and `0 ≤ f_z ≤ f_max`;
//!   a point out of contact has its `J_cᵀ` columns zeroed and loose bounds, so the force
//!   regularisation puts its force at exactly zero and the pattern never changes;
//! - `|τ| ≤ τ_max` (Appendix C);
//! - joint position and velocity limits as acceleration bounds, softened by the slack
//!   ([`JointLimits`]; not in Eq. 3.45, which leaves limits to the low-level firmware);
//! - self-collision avoidance: up to [`collision::MAX_PAIRS`] capsule pairs held apart by
//!   distance-acceleration bounds with their own slack ([`collision`]; not in Eq. 3.45).
//!
//! Tasks (Eq. 3.46 desired accelerations, weights and gains of Tables 4.2–4.3, see
//! [`params`]): CoM position, body orientation, centroidal angular momentum (desired zero),
//! stance-foot contact points, swing-foot position and orientation, arm and head posture,
//! plus force and `q̈` regularisation.
//!
//! All kinematic and dynamic quantities come from `artemis-model` on the caller's state: the
//! controller passes the state estimate, never simulator ground truth.
#![deny(missing_docs)]

pub mod collision;
pub mod condensed;
pub mod export;
pub mod params;
pub mod qp;

use artemis_joints::N_JOINTS;
use artemis_model::nalgebra::{DMatrix, Rotation3, Vector6};
use artemis_model::spatial::{Mat3, Vec3, rot_z};
use artemis_model::{
    Data, Model, ReferenceFrame, centroidal_momentum_matrix, compute_bias_accelerations,
    compute_joint_jacobians, frame_jacobian, frame_jdot_v, rnea,
};
use clarabel::solver::{DefaultSettings, DefaultSettingsBuilder};

pub use params::{JointLimits, Posture, Task3, WbcParams};
pub use qp::{FixedQp, QpError, SolveInfo, usable};

/// Velocity dimension (6 + 20).
pub const NV: usize = 6 + N_JOINTS;
/// Contact points, in [`CONTACT_POINTS`] order.
pub const N_POINTS: usize = 4;
/// Contact point frames (Figure 2.7).
pub const CONTACT_POINTS: [&str; N_POINTS] = ["left_toe", "left_heel", "right_toe", "right_heel"];
/// Foot (0 = left, 1 = right) of each contact point.
pub const POINT_FOOT: [usize; N_POINTS] = [0, 0, 1, 1];
/// Sole frames `[left, right]`, the swing-foot task frames.
pub const SOLES: [&str; 2] = ["left_sole", "right_sole"];
/// First joint index of the arms (4 per arm) and of the neck (2), canonical order.
pub const ARM_JOINTS: core::ops::Range<usize> = 10..18;
/// Neck joints, canonical order.
pub const HEAD_JOINTS: core::ops::Range<usize> = 18..20;

const NF: usize = 3 * N_POINTS;
const NP: usize = collision::MAX_PAIRS;
const F0: usize = NV;
const T0: usize = NV + NF;
const S0: usize = T0 + N_JOINTS;
const C0: usize = S0 + N_JOINTS;
const N: usize = C0 + NP;
const M_EQ: usize = NV;
const R_PYR: usize = M_EQ;
const R_FMIN: usize = R_PYR + 4 * N_POINTS;
const R_FMAX: usize = R_FMIN + N_POINTS;
const R_TMAX: usize = R_FMAX + N_POINTS;
const R_TMIN: usize = R_TMAX + N_JOINTS;
const R_QMAX: usize = R_TMIN + N_JOINTS;
const R_QMIN: usize = R_QMAX + N_JOINTS;
const R_SPOS: usize = R_QMIN + N_JOINTS;
const R_CA: usize = R_SPOS + N_JOINTS;
const R_CPOS: usize = R_CA + NP;
const M_ALL: usize = R_CPOS + NP;
/// A joint acceleration bound that does not bind (rows that are off keep their place in the
/// pattern). Far larger bounds (1e6) made clarabel fail without equilibration.
const LOOSE: f64 = 1e4;

/// The variable blocks of the QP, `(name, start, end)`: `q̈`, contact forces, joint torques,
/// joint-limit slacks, self-collision slacks.
pub const BLOCKS: [(&str, usize, usize); 5] = [
    ("qdd", 0, NV),
    ("f", F0, T0),
    ("tau", T0, S0),
    ("slack", S0, C0),
    ("collision_slack", C0, N),
];

/// Solver settings of the WBC (Section 4.4 for OSQP; these are clarabel's). The fields after
/// `equilibrate` are optional in `config/wbc.toml` and default to clarabel's own defaults.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverSettings {
    /// Iteration cap.
    pub max_iter: u32,
    /// Wall-clock limit of one solve, s; 0 = none (lockstep tests, where time is not real).
    pub time_limit: f64,
    /// Absolute and relative gap and feasibility tolerance.
    pub tolerance: f64,
    /// Ruiz equilibration (computed once, at the first solve).
    pub equilibrate: bool,
    /// Iterative refinement of every KKT solve (clarabel default: on).
    #[serde(default = "yes")]
    pub iterative_refinement: bool,
    /// Static regularisation constant of the KKT matrix; 0 turns static regularisation off
    /// (clarabel default: 1e-8).
    #[serde(default = "static_regularization_default")]
    pub static_regularization: f64,
    /// Solve the condensed QP ([`condensed`]: `q̈` eliminated through the dynamics, 32
    /// variables, no equality rows) instead of the full one. The solution, the export and the
    /// reported solve time (which then includes the condensation) are those of the full
    /// problem either way.
    #[serde(default)]
    pub condensed: bool,
}

fn yes() -> bool {
    true
}

fn static_regularization_default() -> f64 {
    1e-8
}

impl Default for SolverSettings {
    fn default() -> Self {
        SolverSettings {
            max_iter: 50,
            time_limit: 0.0,
            tolerance: 1e-7,
            equilibrate: true,
            iterative_refinement: true,
            static_regularization: static_regularization_default(),
            condensed: false,
        }
    }
}

impl SolverSettings {
    /// clarabel's settings: these fields, one thread, presolve off and zeros kept (so the
    /// pattern is fixed and values can be updated in place), no printing.
    pub fn clarabel(&self) -> DefaultSettings<f64> {
        self.clarabel_builder().build().unwrap_or_default()
    }

    /// The builder behind [`SolverSettings::clarabel`], for benchmarks that change more.
    pub fn clarabel_builder(&self) -> DefaultSettingsBuilder<f64> {
        let mut b = DefaultSettingsBuilder::default();
        b.verbose(false)
            .presolve_enable(false)
            .input_sparse_dropzeros(false)
            .max_iter(self.max_iter)
            .tol_gap_abs(self.tolerance)
            .tol_gap_rel(self.tolerance)
            .tol_feas(self.tolerance)
            .equilibrate_enable(self.equilibrate)
            .iterative_refinement_enable(self.iterative_refinement)
            .static_regularization_enable(self.static_regularization > 0.0)
            .max_threads(1);
        if self.static_regularization > 0.0 {
            b.static_regularization_constant(self.static_regularization);
        }
        if self.time_limit > 0.0 {
            b.time_limit(self.time_limit);
        }
        b
    }
}

/// A desired trajectory point of a three-dimensional quantity.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Ref3 {
    /// Position.
    pub pos: Vec3,
    /// Velocity.
    pub vel: Vec3,
    /// Acceleration (`a_ref` of Eq. 3.46).
    pub acc: Vec3,
}

/// A desired swing-foot state (Section 3.2.5): sole position and heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwingRef {
    /// Sole position, velocity and acceleration, world.
    pub position: Ref3,
    /// Desired sole yaw, rad (pitch is held parallel to the ground; roll is free).
    pub yaw: f64,
    /// Desired yaw rate, rad/s.
    pub yaw_rate: f64,
}

/// Inputs of one WBC solve.
#[derive(Debug, Clone, Copy)]
pub struct WbcInput<'a> {
    /// Generalized position (`nq`): estimated base pose, measured joints.
    pub q: &'a [f64],
    /// Generalized velocity (`nv`): estimated base twist (body frame), measured joint rates.
    pub v: &'a [f64],
    /// Which contact points are in contact ([`CONTACT_POINTS`] order).
    pub contact: [bool; N_POINTS],
    /// CoM reference, world.
    pub com: Ref3,
    /// Desired body orientation (body → world).
    pub body_rotation: Mat3,
    /// Desired body angular velocity and acceleration, world.
    pub body_angular: (Vec3, Vec3),
    /// Where each stance point is held, world (read for points in contact).
    pub stance_points: [Vec3; N_POINTS],
    /// Swing-foot references `[left, right]`; `None` for a foot without a swing task.
    pub swing: [Option<SwingRef>; 2],
    /// Arm posture targets (joints 10..18).
    pub arm_posture: [f64; 8],
    /// Head posture targets (joints 18..20).
    pub head_posture: [f64; 2],
}

/// The solution of one solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WbcSolution {
    /// Generalized accelerations.
    pub qdd: [f64; NV],
    /// Contact forces, world, [`CONTACT_POINTS`] order (zero for points not in contact).
    pub forces: [Vec3; N_POINTS],
    /// Joint torques, canonical order.
    pub tau: [f64; N_JOINTS],
    /// The largest joint-limit slack, rad/s² (0 when every limit row holds exactly).
    pub limit_slack: f64,
    /// The largest self-collision slack, m/s² (0 when every avoidance row holds exactly).
    pub collision_slack: f64,
    /// Solver outcome.
    pub info: SolveInfo,
}

/// Kinematic quantities of the last solve, for status and tests.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WbcState {
    /// CoM, world.
    pub com: Vec3,
    /// CoM velocity, world.
    pub com_vel: Vec3,
    /// Centroidal angular momentum, world.
    pub angular_momentum: Vec3,
    /// Contact point positions, world.
    pub points: [Vec3; N_POINTS],
    /// Sole positions, world.
    pub soles: [Vec3; 2],
    /// The self-collision pairs' distances and rates ([`Wbc::set_collision_pairs`] order;
    /// unused pairs at infinity).
    pub pairs: [collision::PairState; collision::MAX_PAIRS],
}

/// Errors building the WBC.
#[derive(Debug, thiserror::Error)]
pub enum WbcError {
    /// The model lacks a frame the WBC needs.
    #[error("model has no frame `{0}`")]
    MissingFrame(&'static str),
    /// The model is not ARTEMIS-sized.
    #[error("model has nv = {0}, the WBC needs {NV}")]
    Size(usize),
    /// Invalid parameters.
    #[error("invalid WBC parameters: {0}")]
    Params(String),
}

/// The whole-body controller: model workspace, Jacobian buffers and the fixed-pattern QP.
pub struct Wbc {
    data: Data,
    qp: FixedQp,
    params: WbcParams,
    point_frames: [usize; N_POINTS],
    sole_frames: [usize; 2],
    jc: [[[f64; NV]; 3]; N_POINTS],
    jc_bias: [Vec3; N_POINTS],
    js: [[[f64; NV]; 6]; 2],
    js_bias: [Vector6<f64>; 2],
    sole_rot: [Mat3; 2],
    h: [f64; NV],
    ag: DMatrix<f64>,
    hdot_bias: Vector6<f64>,
    zeros: Vec<f64>,
    all: [usize; NV],
    tau_max: [f64; N_JOINTS],
    q_limits: [(f64, f64); N_JOINTS],
    joint_limits: JointLimits,
    pairs: [Option<[collision::BodyCapsule; 2]>; NP],
    pairs_held: [bool; NP],
    pair_rows: [[f64; NV]; NP],
    avoidance: collision::Avoidance,
    state: WbcState,
    last_solve: Option<(SolveInfo, bool)>,
    /// The condensed form (`SolverSettings::condensed`): workspace and its QP.
    condensed: Option<(condensed::Condensed, FixedQp)>,
}

impl std::fmt::Debug for Wbc {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Wbc").field("qp", &self.qp).finish()
    }
}

fn frame_body_supports(model: &Model, frame: usize) -> &[usize] {
    &model.supports[model.frames[frame].body]
}

impl Wbc {
    /// Builds the WBC for `model`. Allocation happens here and at the first solve (clarabel
    /// builds its factorisation then); later solves reuse it.
    pub fn new(
        model: &Model,
        params: WbcParams,
        settings: SolverSettings,
    ) -> Result<Wbc, WbcError> {
        if model.nv != NV {
            return Err(WbcError::Size(model.nv));
        }
        params.validate().map_err(WbcError::Params)?;
        let mut point_frames = [0; N_POINTS];
        for (f, name) in point_frames.iter_mut().zip(CONTACT_POINTS) {
            *f = model
                .frame_index(name)
                .ok_or(WbcError::MissingFrame(name))?;
        }
        let mut sole_frames = [0; 2];
        for (f, name) in sole_frames.iter_mut().zip(SOLES) {
            *f = model
                .frame_index(name)
                .ok_or(WbcError::MissingFrame(name))?;
        }
        // Structural pattern of M: entry (r, c) can be non-zero when one coordinate moves a
        // body the other one supports (base rows and columns are dense).
        let body_of = |c: usize| if c < 6 { 0 } else { c - 5 };
        let m_mask = |r: usize, c: usize| {
            r < 6
                || c < 6
                || model.supports[body_of(c)].contains(&r)
                || model.supports[body_of(r)].contains(&c)
        };
        let point_supports: Vec<Vec<usize>> = point_frames
            .iter()
            .map(|&f| frame_body_supports(model, f).to_vec())
            .collect();
        let a_mask = |r: usize, c: usize| -> bool {
            if r < M_EQ {
                if c < NV {
                    return m_mask(r, c);
                }
                if c < T0 {
                    return point_supports[(c - F0) / 3].contains(&r);
                }
                return r == 6 + (c - T0);
            }
            if r < R_FMIN {
                let p = (r - R_PYR) / 4;
                let k = (r - R_PYR) % 4;
                let tangential = F0 + 3 * p + k / 2;
                return c == tangential || c == F0 + 3 * p + 2;
            }
            if r < R_FMAX {
                return c == F0 + 3 * (r - R_FMIN) + 2;
            }
            if r < R_TMAX {
                return c == F0 + 3 * (r - R_FMAX) + 2;
            }
            if r < R_TMIN {
                return c == T0 + (r - R_TMAX);
            }
            if r < R_QMAX {
                return c == T0 + (r - R_TMIN);
            }
            if r < R_SPOS {
                let k = (r - R_QMAX) % N_JOINTS;
                return c == 6 + k || c == S0 + k;
            }
            if r < R_CA {
                return c == S0 + (r - R_SPOS);
            }
            // Avoidance rows: dense over q̈, so any pair fits the pattern.
            if r < R_CPOS {
                return c < NV || c == C0 + (r - R_CA);
            }
            c == C0 + (r - R_CPOS)
        };
        let a_mask = &a_mask;
        let qp = FixedQp::new(
            N,
            M_EQ,
            M_ALL - M_EQ,
            |r, c| r < NV && c < NV,
            a_mask,
            settings.clarabel(),
        );
        // Condensed: the 52 force, torque and slack variables, a dense P; the joint-limit rows
        // on q̈ become dense rows on them (q̈ = c₀ + K y).
        let condensed = settings.condensed.then(|| {
            (
                condensed::Condensed::new(NV, N - NV, M_ALL - M_EQ),
                FixedQp::new(
                    N - NV,
                    0,
                    M_ALL - M_EQ,
                    |_, _| true,
                    |r, c| {
                        let r = M_EQ + r;
                        (R_QMAX..R_SPOS).contains(&r)
                            || (R_CA..R_CPOS).contains(&r)
                            || a_mask(r, NV + c)
                    },
                    settings.clarabel(),
                ),
            )
        });
        let mut tau_max = [0.0; N_JOINTS];
        tau_max.copy_from_slice(&model.effort_limits[..N_JOINTS]);
        let mut q_limits = [(0.0, 0.0); N_JOINTS];
        for (k, l) in q_limits.iter_mut().enumerate() {
            *l = (model.lower_limits[k], model.upper_limits[k]);
        }
        let mut all = [0; NV];
        for (i, a) in all.iter_mut().enumerate() {
            *a = i;
        }
        Ok(Wbc {
            data: Data::new(model),
            qp,
            params,
            point_frames,
            sole_frames,
            jc: [[[0.0; NV]; 3]; N_POINTS],
            jc_bias: [Vec3::zeros(); N_POINTS],
            js: [[[0.0; NV]; 6]; 2],
            js_bias: [Vector6::zeros(); 2],
            sole_rot: [Mat3::identity(); 2],
            h: [0.0; NV],
            ag: DMatrix::zeros(6, NV),
            hdot_bias: Vector6::zeros(),
            zeros: vec![0.0; NV],
            all,
            tau_max,
            q_limits,
            joint_limits: JointLimits::default(),
            pairs: [None; NP],
            pairs_held: [true; NP],
            pair_rows: [[0.0; NV]; NP],
            avoidance: collision::Avoidance::OFF,
            state: WbcState::default(),
            last_solve: None,
            condensed,
        })
    }

    /// The parameters in use.
    pub fn params(&self) -> &WbcParams {
        &self.params
    }

    /// Replaces the parameters (a behaviour change). Keeps the QP structure.
    pub fn set_params(&mut self, params: WbcParams) -> Result<(), WbcError> {
        params.validate().map_err(WbcError::Params)?;
        self.params = params;
        Ok(())
    }

    /// Replaces the joint-limit rows' settings ([`JointLimits`]; the default is on).
    pub fn set_joint_limits(&mut self, limits: JointLimits) -> Result<(), WbcError> {
        limits.validate().map_err(WbcError::Params)?;
        self.joint_limits = limits;
        Ok(())
    }

    /// Sets the capsule pairs the avoidance rows hold apart (at most
    /// [`collision::MAX_PAIRS`]) and their settings. No pairs or [`collision::Avoidance::OFF`]:
    /// no row acts.
    pub fn set_collision_pairs(
        &mut self,
        pairs: &[[collision::BodyCapsule; 2]],
        avoidance: collision::Avoidance,
    ) -> Result<(), WbcError> {
        avoidance.validate().map_err(WbcError::Params)?;
        if pairs.len() > NP {
            return Err(WbcError::Params(format!(
                "self_collision.pairs: {} pairs, at most {NP}",
                pairs.len()
            )));
        }
        for [a, b] in pairs {
            if a.body == b.body || a.body >= self.data.o_mi.len() || b.body >= self.data.o_mi.len()
            {
                return Err(WbcError::Params(format!(
                    "self_collision.pairs: bodies {} and {} must be two bodies of the model",
                    a.body, b.body
                )));
            }
        }
        self.pairs = [None; NP];
        for (slot, p) in self.pairs.iter_mut().zip(pairs) {
            *slot = Some(*p);
        }
        self.avoidance = avoidance;
        self.pairs_held = [true; NP];
        Ok(())
    }

    /// Which of the [`Wbc::set_collision_pairs`] pairs the rows hold (`held[i]` for pair `i`;
    /// all after `set_collision_pairs`). A pair not held is still measured in
    /// [`WbcState::pairs`]; its row is loose. For switching behaviours in the loop: no allocation.
    pub fn hold_collision_pairs(&mut self, held: [bool; NP]) {
        self.pairs_held = held;
    }

    /// Kinematics of the last solve.
    pub fn state(&self) -> &WbcState {
        &self.state
    }

    /// The QP of the last solve (for export and tests).
    pub fn qp(&self) -> &FixedQp {
        &self.qp
    }

    /// The outcome of the last solve that reached clarabel, `(info, usable)`, and clears it:
    /// `None` if no solve ran since the last call (or the data never reached the solver).
    pub fn take_last_solve(&mut self) -> Option<(SolveInfo, bool)> {
        self.last_solve.take()
    }

    /// Computes the model quantities at (`q`, `v`): `M`, `h`, `A_G` and its bias `Ȧ_G v`, the
    /// contact-point and sole Jacobians and their `J̇ v`. Public for the identity tests.
    pub fn update_model(&mut self, model: &Model, q: &[f64], v: &[f64]) {
        let d = &mut self.data;
        centroidal_momentum_matrix(model, d, q);
        self.ag.copy_from(&d.a_g);
        let com = d.com;
        // RNEA at q̈ = 0: tau = h(q, v), and the root's force is the rate of change of the
        // total spatial momentum plus the gravity wrench (Featherstone's −g offset).
        rnea(model, d, q, v, &self.zeros);
        self.h.copy_from_slice(d.tau.as_slice());
        let f0 = d.f[0];
        let base = d.o_mi[0];
        let lin_w = base.r * f0.lin;
        let ang_w = base.r * f0.ang + base.t.cross(&lin_w);
        let mg = model.gravity * model.total_mass;
        let bias_lin = lin_w + mg;
        let bias_ang_o = ang_w + com.cross(&mg);
        let kdot = bias_ang_o - com.cross(&bias_lin);
        self.hdot_bias = Vector6::new(bias_lin.x, bias_lin.y, bias_lin.z, kdot.x, kdot.y, kdot.z);

        compute_joint_jacobians(model, d, q);
        for p in 0..N_POINTS {
            let f = self.point_frames[p];
            let fr = &model.frames[f];
            self.state.points[p] = d.o_mi[fr.body].compose(&fr.placement).t;
            let j = frame_jacobian(model, d, f, ReferenceFrame::LocalWorldAligned);
            for r in 0..3 {
                for c in 0..NV {
                    self.jc[p][r][c] = j[(r, c)];
                }
            }
        }
        for s in 0..2 {
            let f = self.sole_frames[s];
            let fr = &model.frames[f];
            let o = d.o_mi[fr.body].compose(&fr.placement);
            self.state.soles[s] = o.t;
            self.sole_rot[s] = o.r;
            let j = frame_jacobian(model, d, f, ReferenceFrame::LocalWorldAligned);
            for r in 0..6 {
                for c in 0..NV {
                    self.js[s][r][c] = j[(r, c)];
                }
            }
        }
        compute_bias_accelerations(model, d, q, v);
        for p in 0..N_POINTS {
            let a = frame_jdot_v(
                model,
                d,
                self.point_frames[p],
                ReferenceFrame::LocalWorldAligned,
            );
            self.jc_bias[p] = Vec3::new(a[0], a[1], a[2]);
        }
        for s in 0..2 {
            self.js_bias[s] = frame_jdot_v(
                model,
                d,
                self.sole_frames[s],
                ReferenceFrame::LocalWorldAligned,
            );
        }
        let mut hg = Vector6::zeros();
        for r in 0..6 {
            hg[r] = (0..NV).map(|c| self.ag[(r, c)] * v[c]).sum();
        }
        self.update_pairs(model, v);
        self.state.com = com;
        self.state.com_vel = Vec3::new(hg[0], hg[1], hg[2]) / model.total_mass;
        self.state.angular_momentum = Vec3::new(hg[3], hg[4], hg[5]);
    }

    /// Distances, avoidance rows `J_d` and their `J̇_d v` (see [`collision`]); needs the joint
    /// Jacobians and the bias accelerations of this state.
    fn update_pairs(&mut self, model: &Model, v: &[f64]) {
        let d = &self.data;
        for i in 0..NP {
            self.state.pairs[i] = collision::PairState::default();
            let row = &mut self.pair_rows[i];
            row.fill(0.0);
            let Some(caps) = self.pairs[i] else { continue };
            let world = |c: &collision::BodyCapsule| {
                let o = &d.o_mi[c.body];
                (o.r * c.a + o.t, o.r * c.b + o.t)
            };
            let (p1, q1) = world(&caps[0]);
            let (p2, q2) = world(&caps[1]);
            let (s, t) = collision::closest_segment_params(p1, q1, p2, q2);
            let c1 = p1 + (q1 - p1) * s;
            let c2 = p2 + (q2 - p2) * t;
            let gap = c1 - c2;
            let norm = gap.norm();
            if norm < 1e-9 {
                // Segments cross: no normal; the row stays loose (safety has tripped long before).
                self.state.pairs[i].distance = -caps[0].radius - caps[1].radius;
                continue;
            }
            let n = gap / norm;
            let mut bias = 0.0;
            for (k, (c, pw)) in [(caps[0], c1), (caps[1], c2)].into_iter().enumerate() {
                let sign = if k == 0 { 1.0 } else { -1.0 };
                for &col in &model.supports[c.body] {
                    let lin0 = Vec3::new(
                        d.j_world[(0, col)],
                        d.j_world[(1, col)],
                        d.j_world[(2, col)],
                    );
                    let ang = Vec3::new(
                        d.j_world[(3, col)],
                        d.j_world[(4, col)],
                        d.j_world[(5, col)],
                    );
                    row[col] += sign * n.dot(&(lin0 + ang.cross(&pw)));
                }
                // Classical acceleration of the body point at q̈ = 0 (as frame_jdot_v does for a frame).
                let o = &d.o_mi[c.body];
                let r_l = o.r.transpose() * (pw - o.t);
                let (vb, ab) = (&d.v[c.body], &d.a[c.body]);
                let v_p = vb.lin + vb.ang.cross(&r_l);
                let a_p = ab.lin + ab.ang.cross(&r_l) + vb.ang.cross(&v_p);
                bias += sign * n.dot(&(o.r * a_p));
            }
            let rate: f64 = row.iter().zip(v).map(|(a, b)| a * b).sum();
            self.state.pairs[i] = collision::PairState {
                distance: norm - caps[0].radius - caps[1].radius,
                rate,
                bias,
            };
        }
    }

    /// `(A_G, Ȧ_G v)` of the last [`Wbc::update_model`].
    pub fn centroidal(&self) -> (&DMatrix<f64>, &Vector6<f64>) {
        (&self.ag, &self.hdot_bias)
    }

    /// `h(q, v)` of the last [`Wbc::update_model`].
    pub fn nonlinear_effects(&self) -> &[f64; NV] {
        &self.h
    }

    /// One solve of Eq. 3.45. On error the caller uses its fallback.
    pub fn solve(&mut self, model: &Model, inp: &WbcInput) -> Result<WbcSolution, QpError> {
        self.last_solve = None;
        let nonfinite = |s: &[f64]| !s.iter().all(|x| x.is_finite());
        if inp.q.len() != model.nq || inp.v.len() != NV || nonfinite(inp.q) || nonfinite(inp.v) {
            return Err(QpError::NonFinite);
        }
        self.update_model(model, inp.q, inp.v);
        self.solve_prepared(model, inp)
    }

    /// [`Wbc::solve`] after the caller ran [`Wbc::update_model`] on the same `q`, `v` (a
    /// planner that reads [`Wbc::state`] first saves computing the model twice).
    pub fn solve_prepared(
        &mut self,
        model: &Model,
        inp: &WbcInput,
    ) -> Result<WbcSolution, QpError> {
        let nonfinite = |s: &[f64]| !s.iter().all(|x| x.is_finite());
        if inp.q.len() != model.nq || inp.v.len() != NV || nonfinite(inp.q) || nonfinite(inp.v) {
            return Err(QpError::NonFinite);
        }
        self.assemble(model, inp);
        let r = match self.condensed.as_mut() {
            None => self.qp.solve(),
            Some((cond, cqp)) => Self::solve_condensed(&mut self.qp, cond, cqp),
        };
        self.last_solve = match &r {
            Ok(info) => Some((*info, true)),
            Err(QpError::Failed(info)) => Some((*info, false)),
            Err(_) => None,
        };
        let info = r?;
        let x = &self.qp.x;
        let mut sol = WbcSolution {
            qdd: [0.0; NV],
            forces: [Vec3::zeros(); N_POINTS],
            tau: [0.0; N_JOINTS],
            limit_slack: x[S0..C0].iter().fold(0.0, |a: f64, b| a.max(*b)),
            collision_slack: x[C0..N].iter().fold(0.0, |a: f64, b| a.max(*b)),
            info,
        };
        sol.qdd.copy_from_slice(&x[..NV]);
        for p in 0..N_POINTS {
            if inp.contact[p] {
                sol.forces[p] = Vec3::new(x[F0 + 3 * p], x[F0 + 3 * p + 1], x[F0 + 3 * p + 2]);
            }
        }
        for k in 0..N_JOINTS {
            // Interior-point solutions sit within tolerance of the bounds; clamp the rest.
            sol.tau[k] = x[T0 + k].clamp(-self.tau_max[k], self.tau_max[k]);
        }
        Ok(sol)
    }

    /// Condenses the assembled problem, solves it and expands the solution into `qp.x`. The
    /// time reported covers the condensation and the solve.
    fn solve_condensed(
        qp: &mut FixedQp,
        cond: &mut condensed::Condensed,
        cqp: &mut FixedQp,
    ) -> Result<SolveInfo, QpError> {
        let t0 = std::time::Instant::now();
        // The full problem's CSC values too: they are what an export records.
        qp.gather()?;
        cond.condense(&qp.p_dense, &qp.c, &qp.a_dense, &qp.b)?;
        cqp.p_dense.copy_from_slice(&cond.p);
        cqp.c.copy_from_slice(&cond.q);
        cqp.a_dense.copy_from_slice(&cond.a);
        cqp.b.copy_from_slice(&cond.b);
        let r = cqp.solve();
        let elapsed = t0.elapsed().as_secs_f64();
        match r {
            Ok(mut info) => {
                cond.expand(&cqp.x, &mut qp.x);
                info.solve_time = elapsed;
                Ok(info)
            }
            Err(QpError::Failed(mut info)) => {
                info.solve_time = elapsed;
                Err(QpError::Failed(info))
            }
            Err(e) => Err(e),
        }
    }

    fn assemble(&mut self, model: &Model, inp: &WbcInput) {
        let p = self.params;
        let m = model.total_mass;
        let v = inp.v;
        self.qp.clear();
        let mut row = [0.0; NV];
        let all = self.all;

        // CoM position (world): rows of A_G / m.
        let st = self.state;
        for r in 0..3 {
            for (c, x) in row.iter_mut().enumerate() {
                *x = self.ag[(r, c)] / m;
            }
            let a_d = p.com.kp[r] * (inp.com.pos[r] - st.com[r])
                + p.com.kd[r] * (inp.com.vel[r] - st.com_vel[r])
                + inp.com.acc[r];
            self.qp
                .add_row(&all, &row, a_d - self.hdot_bias[r] / m, p.com.weight[r]);
        }
        // Angular momentum (world): k̇_G,d = −K_d k_G.
        for r in 0..3 {
            for (c, x) in row.iter_mut().enumerate() {
                *x = self.ag[(3 + r, c)];
            }
            let a_d = -p.angular_momentum.kd[r] * st.angular_momentum[r];
            self.qp.add_row(
                &all,
                &row,
                a_d - self.hdot_bias[3 + r],
                p.angular_momentum.weight[r],
            );
        }
        // Body orientation, body axes: ω̇_b = q̈[3..6].
        let rb = artemis_model::base_placement(inp.q).r;
        let e_w =
            Rotation3::from_matrix_unchecked(inp.body_rotation * rb.transpose()).scaled_axis();
        let e_b = rb.transpose() * e_w;
        let w_des_b = rb.transpose() * inp.body_angular.0;
        let a_ref_b = rb.transpose() * inp.body_angular.1;
        for r in 0..3 {
            let a_d = p.body_orientation.kp[r] * e_b[r]
                + p.body_orientation.kd[r] * (w_des_b[r] - v[3 + r])
                + a_ref_b[r];
            self.qp
                .add_row(&[3 + r], &[1.0], a_d, p.body_orientation.weight[r]);
        }
        // Stance-foot contact points.
        for pt in 0..N_POINTS {
            if !inp.contact[pt] {
                continue;
            }
            for r in 0..3 {
                let j = &self.jc[pt][r];
                let vel: f64 = j.iter().zip(v).map(|(a, b)| a * b).sum();
                let a_d = p.stance_foot.kp[r] * (inp.stance_points[pt][r] - st.points[pt][r])
                    - p.stance_foot.kd[r] * vel;
                self.qp
                    .add_row(&all, j, a_d - self.jc_bias[pt][r], p.stance_foot.weight[r]);
            }
        }
        // Swing feet: sole position (world) and orientation (heading axes).
        for s in 0..2 {
            let Some(sw) = inp.swing[s] else { continue };
            for r in 0..3 {
                let j = &self.js[s][r];
                let vel: f64 = j.iter().zip(v).map(|(a, b)| a * b).sum();
                let t = &p.swing_foot_position;
                let a_d = t.kp[r] * (sw.position.pos[r] - st.soles[s][r])
                    + t.kd[r] * (sw.position.vel[r] - vel)
                    + sw.position.acc[r];
                self.qp
                    .add_row(&all, j, a_d - self.js_bias[s][r], t.weight[r]);
            }
            let heading = rot_z(sw.yaw);
            let e_w = Rotation3::from_matrix_unchecked(heading * self.sole_rot[s].transpose())
                .scaled_axis();
            let e_h = heading.transpose() * e_w;
            let w_des_h = Vec3::new(0.0, 0.0, sw.yaw_rate);
            let t = &p.swing_foot_orientation;
            for r in 0..3 {
                // Row r of Hᵀ·J_ang.
                for (c, x) in row.iter_mut().enumerate() {
                    *x = (0..3).map(|k| heading[(k, r)] * self.js[s][3 + k][c]).sum();
                }
                let w: f64 = row.iter().zip(v).map(|(a, b)| a * b).sum();
                let bias: f64 = (0..3)
                    .map(|k| heading[(k, r)] * self.js_bias[s][3 + k])
                    .sum();
                let a_d = t.kp[r] * e_h[r] + t.kd[r] * (w_des_h[r] - w);
                self.qp.add_row(&all, &row, a_d - bias, t.weight[r]);
            }
        }
        // Arm and head posture.
        let q = inp.q;
        for (i, k) in ARM_JOINTS.enumerate() {
            let t = &p.arm_posture;
            let a = i % 4;
            let a_d = t.kp[a] * (inp.arm_posture[i] - q[7 + k]) - t.kd[a] * v[6 + k];
            self.qp.add_row(&[6 + k], &[1.0], a_d, t.weight[a]);
        }
        for (i, k) in HEAD_JOINTS.enumerate() {
            let t = &p.head_posture;
            let a_d = t.kp[i] * (inp.head_posture[i] - q[7 + k]) - t.kd[i] * v[6 + k];
            self.qp.add_row(&[6 + k], &[1.0], a_d, t.weight[i]);
        }
        // Regularisation.
        for i in 0..NV {
            self.qp.add_diag(i, p.qddot_regularization);
        }
        for i in 0..NF {
            self.qp.add_diag(F0 + i, p.force_regularization);
        }

        // Dynamics: M q̈ − J_cᵀ f − Sᵀ τ = −h.
        let dm = &self.data.m;
        for r in 0..NV {
            for c in 0..NV {
                let x = dm[(r, c)];
                if x != 0.0 {
                    self.qp.set_a(r, c, x);
                }
            }
            self.qp.b[r] = -self.h[r];
        }
        for pt in 0..N_POINTS {
            if !inp.contact[pt] {
                continue;
            }
            for ax in 0..3 {
                for r in 0..NV {
                    let x = self.jc[pt][ax][r];
                    if x != 0.0 {
                        self.qp.set_a(r, F0 + 3 * pt + ax, -x);
                    }
                }
            }
        }
        for k in 0..N_JOINTS {
            self.qp.set_a(6 + k, T0 + k, -1.0);
        }
        // Friction pyramid and normal-force bounds; loose boxes out of contact.
        let mu = p.friction;
        for pt in 0..N_POINTS {
            let (fx, fy, fz) = (F0 + 3 * pt, F0 + 3 * pt + 1, F0 + 3 * pt + 2);
            let slack = if inp.contact[pt] { 0.0 } else { 1.0 };
            let r0 = R_PYR + 4 * pt;
            for (k, (col, sign)) in [(fx, 1.0), (fx, -1.0), (fy, 1.0), (fy, -1.0)]
                .into_iter()
                .enumerate()
            {
                self.qp.set_a(r0 + k, col, sign);
                self.qp.set_a(r0 + k, fz, -mu);
                self.qp.b[r0 + k] = slack;
            }
            self.qp.set_a(R_FMIN + pt, fz, -1.0);
            self.qp.b[R_FMIN + pt] = slack;
            self.qp.set_a(R_FMAX + pt, fz, 1.0);
            self.qp.b[R_FMAX + pt] = if inp.contact[pt] {
                p.max_normal_force
            } else {
                1.0
            };
        }
        for k in 0..N_JOINTS {
            self.qp.set_a(R_TMAX + k, T0 + k, 1.0);
            self.qp.b[R_TMAX + k] = self.tau_max[k];
            self.qp.set_a(R_TMIN + k, T0 + k, -1.0);
            self.qp.b[R_TMIN + k] = self.tau_max[k];
        }
        // Joint limits: q̈ − s ≤ q̈_max, −q̈ − s ≤ −q̈_min, −s ≤ 0.
        let jl = self.joint_limits;
        for k in 0..N_JOINTS {
            let (lo, hi) = self.q_limits[k];
            let (amin, amax) = jl
                .bounds(q[7 + k], v[6 + k], lo, hi)
                .unwrap_or((-LOOSE, LOOSE));
            self.qp.set_a(R_QMAX + k, 6 + k, 1.0);
            self.qp.set_a(R_QMAX + k, S0 + k, -1.0);
            self.qp.b[R_QMAX + k] = amax.min(LOOSE);
            self.qp.set_a(R_QMIN + k, 6 + k, -1.0);
            self.qp.set_a(R_QMIN + k, S0 + k, -1.0);
            self.qp.b[R_QMIN + k] = -amin.max(-LOOSE);
            self.qp.set_a(R_SPOS + k, S0 + k, -1.0);
            self.qp.add_diag(S0 + k, jl.slack_weight);
            self.qp.c[S0 + k] = jl.slack_weight;
        }
        // Self-collision: −J_d q̈ − s_c ≤ J̇_d v + kp·(d − d_min) + kd·ḋ, −s_c ≤ 0.
        let av = self.avoidance;
        for i in 0..NP {
            let ps = self.state.pairs[i];
            match av.bound(ps.distance, ps.rate) {
                Some(rhs) if self.pairs[i].is_some() && self.pairs_held[i] => {
                    for (c, &x) in self.pair_rows[i].iter().enumerate() {
                        if x != 0.0 {
                            self.qp.set_a(R_CA + i, c, -x);
                        }
                    }
                    self.qp.b[R_CA + i] = (ps.bias + rhs).min(LOOSE);
                }
                _ => self.qp.b[R_CA + i] = LOOSE,
            }
            self.qp.set_a(R_CA + i, C0 + i, -1.0);
            self.qp.set_a(R_CPOS + i, C0 + i, -1.0);
            self.qp.add_diag(C0 + i, av.slack_weight);
            self.qp.c[C0 + i] = av.slack_weight;
        }
    }
}

#[cfg(test)]
mod tests;
