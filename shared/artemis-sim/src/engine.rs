//! MuJoCo model and data, with every index the sim needs resolved by name once at start-up.

use std::path::Path;

use artemis_joints::{JOINT_NAMES, N_JOINTS};
use artemis_msgs::{ImuSample, JointState, SimGroundTruth};

use crate::drive::DriveTargets;
use crate::gantry::{Gantry, GantryConfig};
use crate::scene::{GEOM_PREFIX, Scene};
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::MjVfs;

/// Names the sim looks up in the MJCF (see docs/CONTRACT.md).
pub mod names {
    /// Floating-base body, carrying a free joint.
    pub const BASE_BODY: &str = "body";
    /// Accelerometer sensor at the `imu` site.
    pub const IMU_ACCEL: &str = "imu_accel";
    /// Gyro sensor at the `imu` site.
    pub const IMU_GYRO: &str = "imu_gyro";
    /// Frame-quaternion sensor of the `imu` site.
    pub const IMU_QUAT: &str = "imu_quat";
    /// Touch sensors `[left, right]` at the toes.
    pub const TOE_FORCE: [&str; 2] = ["left_toe_force", "right_toe_force"];
    /// Touch sensors `[left, right]` at the heels.
    pub const HEEL_FORCE: [&str; 2] = ["left_heel_force", "right_heel_force"];
}

/// The `contype`/`conaffinity` bit robot geoms collide with each other on (models/artemis.xml;
/// bit 1 is the floor's).
pub const SELF_COLLISION_BIT: i32 = 2;

/// Errors loading or checking the MJCF.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// MuJoCo could not load the file.
    #[error("cannot load MJCF {path}: {detail}")]
    Load {
        /// File path (or "<string>").
        path: String,
        /// MuJoCo's message.
        detail: String,
    },
    /// A required element is missing.
    #[error("MJCF {path}: missing {kind} {name:?}")]
    Missing {
        /// File path.
        path: String,
        /// "joint", "actuator", "body", "sensor".
        kind: &'static str,
        /// The name looked up.
        name: String,
    },
    /// An element exists but is not what the sim needs.
    #[error("MJCF {path}: {kind} {name:?} {why}")]
    Wrong {
        /// File path.
        path: String,
        /// Element kind.
        kind: &'static str,
        /// Element name.
        name: String,
        /// What is wrong.
        why: String,
    },
}

/// Indices resolved from names.
#[derive(Debug, Clone)]
struct Map {
    qpos: [usize; N_JOINTS],
    dof: [usize; N_JOINTS],
    actuator: [usize; N_JOINTS],
    /// Index of each actuator's output in `actuator_force` / `actuator_gear`.
    out: [usize; N_JOINTS],
    gear: [f64; N_JOINTS],
    tau_min: [f64; N_JOINTS],
    tau_max: [f64; N_JOINTS],
    base_qpos: usize,
    base_dof: usize,
    accel: usize,
    gyro: usize,
    quat: usize,
    toe: [usize; 2],
    heel: [usize; 2],
}

/// The MuJoCo simulation of the robot.
pub struct MujocoSim {
    data: MjData<Box<MjModel>>,
    path: String,
    map: Map,
    steps: u64,
    implicit_damping: bool,
    applied: [f64; N_JOINTS],
    held_qpos: Vec<f64>,
    held_qvel: Vec<f64>,
    /// Body names by id (resolved once, so a push's name is looked up without allocating).
    body_names: Vec<String>,
    gantry: Gantry,
}

impl MujocoSim {
    /// Loads an MJCF file and resolves all names.
    pub fn load(path: &Path) -> Result<MujocoSim, ModelError> {
        let p = path.display().to_string();
        let model = MjModel::from_xml(path).map_err(|e| ModelError::Load {
            path: p.clone(),
            detail: format!("{e:?}"),
        })?;
        Self::from_model(model, &p)
    }

    /// Loads an MJCF file with the static geoms of `scene` added to its `<worldbody>`.
    ///
    /// The edited text is compiled from a virtual file of the same path, so MuJoCo resolves
    /// the model's relative asset paths (meshes, textures) against the model's own folder, as
    /// [`MujocoSim::load`] does, not against the working directory.
    pub fn load_with_scene(path: &Path, scene: &Scene) -> Result<MujocoSim, ModelError> {
        let p = path.display().to_string();
        let load = |detail: String| ModelError::Load {
            path: p.clone(),
            detail,
        };
        let text = std::fs::read_to_string(path).map_err(|e| load(e.to_string()))?;
        let xml = scene.insert_into(&text).map_err(|e| load(e.to_string()))?;
        let mut vfs = MjVfs::new();
        vfs.add_from_buffer(path, xml.as_bytes())
            .map_err(|e| load(format!("virtual file: {e:?}")))?;
        let model = MjModel::from_xml_vfs(path, &vfs).map_err(|e| {
            load(format!(
                "{e:?} (with scene {} from {})",
                scene.name, scene.origin
            ))
        })?;
        Self::from_model(model, &p)
    }

    /// Loads MJCF text (tests).
    pub fn from_xml_string(xml: &str) -> Result<MujocoSim, ModelError> {
        let model = MjModel::from_xml_string(xml).map_err(|e| ModelError::Load {
            path: "<string>".into(),
            detail: format!("{e:?}"),
        })?;
        Self::from_model(model, "<string>")
    }

    fn from_model(mut model: MjModel, path: &str) -> Result<MujocoSim, ModelError> {
        let map = resolve(&model, path)?;
        into_pd_actuators(&mut model, &map);
        let implicit_damping = matches!(
            model.ffi().opt.integrator,
            x if x == MjtIntegrator::mjINT_IMPLICITFAST as i32
                || x == MjtIntegrator::mjINT_IMPLICIT as i32
        );
        let body_names = (0..model.ffi().nbody as usize)
            .map(|b| {
                model
                    .id_to_name(MjtObjBase::mjOBJ_BODY, b)
                    .unwrap_or("")
                    .to_owned()
            })
            .collect();
        let mut data = MjData::new(Box::new(model));
        data.forward();
        Ok(MujocoSim {
            data,
            path: path.into(),
            map,
            steps: 0,
            implicit_damping,
            applied: [0.0; N_JOINTS],
            held_qpos: vec![],
            held_qvel: vec![],
            body_names,
            gantry: Gantry::new(GantryConfig::default()),
        })
    }

    /// Turns collisions between robot links on or off (MuJoCo still skips adjacent links and
    /// the model's `<exclude>` pairs). Robot-floor contacts are unaffected.
    pub fn set_self_collision(&mut self, on: bool) {
        let n = self.data.model().ffi().ngeom as usize;
        let body: Vec<i32> = self.data.model().geom_bodyid().to_vec();
        // SAFETY: `geom_conaffinity` has `ngeom` entries; only contact filter bits change, which
        // MuJoCo reads afresh on every collision pass.
        unsafe {
            let m = self.data.model_mut().ffi_mut();
            let aff = std::slice::from_raw_parts_mut(m.geom_conaffinity, n);
            for (g, a) in aff.iter_mut().enumerate() {
                if body[g] != 0 {
                    if on {
                        *a |= SELF_COLLISION_BIT;
                    } else {
                        *a &= !SELF_COLLISION_BIT;
                    }
                }
            }
        }
    }

    /// Whether some pair of robot geoms can collide (contact bits; see [`SELF_COLLISION_BIT`]).
    pub fn self_collision(&self) -> bool {
        let m = self.data.model();
        let (body, ty, aff) = (m.geom_bodyid(), m.geom_contype(), m.geom_conaffinity());
        let robot = || (0..body.len()).filter(|&g| body[g] != 0);
        robot().any(|a| robot().any(|b| ty[a] & aff[b] & SELF_COLLISION_BIT != 0))
    }

    /// Robot geom pairs that physical self-collision checks: on different bodies, not parent and
    /// child (MuJoCo's filter), not excluded by the model (the Appendix A list). Independent of
    /// [`MujocoSim::set_self_collision`] (tests and tools; allocates).
    pub fn self_collision_pairs(&self) -> Vec<(usize, usize)> {
        let m = self.data.model();
        let body = m.geom_bodyid();
        let parent = m.body_parentid();
        let excluded = m.exclude_signature();
        let mut pairs = vec![];
        for a in 0..body.len() {
            for b in a + 1..body.len() {
                let (ba, bb) = (body[a], body[b]);
                if ba == 0 || bb == 0 || ba == bb {
                    continue;
                }
                if parent[ba as usize] == bb || parent[bb as usize] == ba {
                    continue;
                }
                let sig = |x: i32, y: i32| (x << 16) + y;
                if excluded
                    .iter()
                    .any(|&s| s == sig(ba, bb) || s == sig(bb, ba))
                {
                    continue;
                }
                pairs.push((a, b));
            }
        }
        pairs
    }

    /// The smallest signed distance over [`MujocoSim::self_collision_pairs`], m, with the names
    /// of the two geoms' bodies; negative = interpenetration (tests and tools; allocates).
    pub fn self_clearance(&mut self) -> Option<(f64, String, String)> {
        let pairs = self.self_collision_pairs();
        let body: Vec<i32> = self.data.model().geom_bodyid().to_vec();
        let mut best: Option<(f64, usize, usize)> = None;
        for (a, b) in pairs {
            let d = self.data.geom_distance(a, b, 0.5, None);
            if best.is_none_or(|(x, _, _)| d < x) {
                best = Some((d, a, b));
            }
        }
        best.map(|(d, a, b)| {
            let name = |g: usize| self.body_names[body[g] as usize].clone();
            (d, name(a), name(b))
        })
    }

    /// Sets the gantry's rope parameters; it is engaged at once if `config.engaged`.
    pub fn set_gantry(&mut self, config: GantryConfig) {
        self.gantry = Gantry::new(config);
        if config.engaged {
            self.engage_gantry();
        }
    }

    /// Hooks the gantry on, its anchor over the pelvis's attachment point.
    pub fn engage_gantry(&mut self) {
        let (p, _) = self.attach_point();
        self.gantry.engage(p);
    }

    /// Unhooks the gantry.
    pub fn release_gantry(&mut self) {
        self.gantry.release();
        let d = self.map.base_dof;
        self.data.qfrc_applied_mut()[d..d + 6].fill(0.0);
    }

    /// Moves the gantry's anchor to `h` m above the floor; false if out of range.
    pub fn set_gantry_height(&mut self, h: f64) -> bool {
        self.gantry.set_height(h)
    }

    /// The gantry's state (engaged, anchor, last tension).
    pub fn gantry(&self) -> &Gantry {
        &self.gantry
    }

    /// World position and velocity of the gantry's attachment point on the pelvis.
    fn attach_point(&self) -> ([f64; 3], [f64; 3]) {
        let (qpos, qvel) = (self.data.qpos(), self.data.qvel());
        let (b, d) = (self.map.base_qpos, self.map.base_dof);
        let q = [qpos[b + 4], qpos[b + 5], qpos[b + 6], qpos[b + 3]]; // x y z w
        let a = self.gantry.config.attach;
        let ra = rotate(q, a);
        let w = [qvel[d + 3], qvel[d + 4], qvel[d + 5]]; // body frame
        let wxa = rotate(q, cross(w, a));
        (
            [qpos[b] + ra[0], qpos[b + 1] + ra[1], qpos[b + 2] + ra[2]],
            [qvel[d] + wxa[0], qvel[d + 1] + wxa[1], qvel[d + 2] + wxa[2]],
        )
    }

    /// Sets the rope's generalized force on the free joint for the next step: the force (world)
    /// on the linear dofs, `a × Rᵀf` on the angular ones (body frame), by power duality.
    fn apply_gantry(&mut self) {
        if !self.gantry.engaged {
            return;
        }
        let (p, v) = self.attach_point();
        let f = self.gantry.force(p, v);
        let b = self.map.base_qpos;
        let qpos = self.data.qpos();
        let q = [qpos[b + 4], qpos[b + 5], qpos[b + 6], qpos[b + 3]];
        let tau = cross(self.gantry.config.attach, rotate_inverse(q, f));
        let d = self.map.base_dof;
        let qfrc = self.data.qfrc_applied_mut();
        qfrc[d..d + 3].copy_from_slice(&f);
        qfrc[d + 3..d + 6].copy_from_slice(&tau);
    }

    /// Whether the model's integrator treats the drive's damping implicitly (`implicitfast` or
    /// `implicit`); with Euler or RK4 it is explicit and high kd chatters on light joints.
    pub fn implicit_damping(&self) -> bool {
        self.implicit_damping
    }

    /// Physics time step, s.
    pub fn timestep(&self) -> f64 {
        self.data.model().ffi().opt.timestep
    }

    /// Torque limits `(min, max)` per joint in JOINT_NAMES order, N·m (motor ctrlrange × gear).
    pub fn torque_limits(&self) -> ([f64; N_JOINTS], [f64; N_JOINTS]) {
        (self.map.tau_min, self.map.tau_max)
    }

    /// Number of physics steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Sim time, ns.
    pub fn time_ns(&self) -> u64 {
        (self.data.ffi().time * 1e9).round() as u64
    }

    /// Sets the joint positions (rad, JOINT_NAMES order) and the base height, zero velocities.
    pub fn set_initial(&mut self, q: &[f64; N_JOINTS], base_height: f64) {
        let m = &self.map;
        let qpos = self.data.qpos_mut();
        for i in 0..N_JOINTS {
            qpos[m.qpos[i]] = q[i];
        }
        qpos[m.base_qpos + 2] = base_height;
        self.data.qvel_mut().fill(0.0);
        self.data.forward();
    }

    /// Resets the state to the MJCF keyframe `name` (e.g. `stand`).
    pub fn reset_to_keyframe(&mut self, name: &str) -> Result<(), ModelError> {
        let key = self
            .data
            .model()
            .name_to_id(MjtObjBase::mjOBJ_KEY, name)
            .ok_or_else(|| ModelError::Missing {
                path: self.path.clone(),
                kind: "keyframe",
                name: name.into(),
            })?;
        self.data
            .reset_keyframe(key)
            .map_err(|e| ModelError::Wrong {
                path: self.path.clone(),
                kind: "keyframe",
                name: name.into(),
                why: format!("cannot be applied: {e:?}"),
            })?;
        self.data.forward();
        Ok(())
    }

    /// A sim reset: the state of keyframe `name` (zero velocity, no applied forces) with the sim
    /// time kept, so the robot clock never runs backwards. An engaged gantry is re-centred.
    /// `name = ""` resets to the model's `qpos0` (then set the posture with
    /// [`MujocoSim::set_initial`]).
    pub fn reset_keeping_time(&mut self, name: &str) -> Result<(), ModelError> {
        let t = self.data.ffi().time;
        if name.is_empty() {
            self.data.reset();
        } else {
            self.reset_to_keyframe(name)?;
        }
        // SAFETY: writes one plain number of our own data.
        unsafe { self.data.ffi_mut().time = t };
        self.data.qvel_mut().fill(0.0);
        self.data.forward();
        if self.gantry.engaged {
            self.engage_gantry();
        }
        Ok(())
    }

    /// Remembers the current state for [`MujocoSim::restore_held`] (allocates the first time).
    pub fn hold_here(&mut self) {
        // Reuses the buffers: a reset holds again without allocating.
        self.held_qpos.clear();
        self.held_qpos.extend_from_slice(self.data.qpos());
        self.held_qvel.clear();
        self.held_qvel.extend_from_slice(self.data.qvel());
    }

    /// Puts the state back to the one saved by [`MujocoSim::hold_here`] (a gantry holding the
    /// robot), keeping the time. No allocation.
    pub fn restore_held(&mut self) {
        if self.held_qpos.len() == self.data.qpos().len() {
            self.data.qpos_mut().copy_from_slice(&self.held_qpos);
            self.data.qvel_mut().copy_from_slice(&self.held_qvel);
            self.data.forward();
        }
    }

    /// Id of the MJCF body `name` (not the world body 0), without allocating.
    pub fn body_index(&self, name: &str) -> Option<usize> {
        (1..self.body_names.len()).find(|&b| self.body_names[b] == name)
    }

    /// Sets the external force on body `body` (world frame, N, at its centre of mass; MuJoCo's
    /// `xfrc_applied`, no torque). It stays until changed; `[0; 3]` clears it.
    pub fn set_body_force(&mut self, body: usize, force: [f64; 3]) {
        if let Some(f) = self.data.xfrc_applied_mut().get_mut(body) {
            *f = [force[0], force[1], force[2], 0.0, 0.0, 0.0];
        }
    }

    /// The external force currently set on body `body`, world frame, N.
    pub fn body_force(&self, body: usize) -> [f64; 3] {
        self.data
            .xfrc_applied()
            .get(body)
            .map_or([0.0; 3], |f| [f[0], f[1], f[2]])
    }

    /// World position of site `name`, m (tests and tools; not for the hot loop).
    pub fn site_position(&self, name: &str) -> Option<[f64; 3]> {
        let id = self.data.model().name_to_id(MjtObjBase::mjOBJ_SITE, name)?;
        Some(self.data.site_xpos()[id])
    }

    /// World position of geom `name`, m (tests and tools; not for the hot loop).
    pub fn geom_position(&self, name: &str) -> Option<[f64; 3]> {
        let id = self.data.model().name_to_id(MjtObjBase::mjOBJ_GEOM, name)?;
        Some(self.data.geom_xpos()[id])
    }

    /// The smallest signed distance between a scene geom (`scene_…`) and a geom of the robot
    /// (any body but the world), m, with both names; `None` if the model has no scene geoms or
    /// nothing lies within 1 m. Negative means they intersect (tests and tools; allocates).
    pub fn scene_clearance(&mut self) -> Option<(f64, String, String)> {
        let model = self.data.model();
        let n = model.ffi().ngeom as usize;
        let body = model.geom_bodyid();
        let name = |g: usize| {
            model
                .id_to_name(MjtObjBase::mjOBJ_GEOM, g)
                .unwrap_or("")
                .to_owned()
        };
        let scene: Vec<usize> = (0..n)
            .filter(|&g| body[g] == 0 && name(g).starts_with(GEOM_PREFIX))
            .collect();
        let robot: Vec<usize> = (0..n).filter(|&g| body[g] != 0).collect();
        let names: Vec<String> = (0..n).map(name).collect();
        let mut best: Option<(f64, usize, usize)> = None;
        for &s in &scene {
            for &r in &robot {
                let d = self.data.geom_distance(s, r, 1.0, None);
                if d < 1.0 && best.is_none_or(|(b, _, _)| d < b) {
                    best = Some((d, s, r));
                }
            }
        }
        best.map(|(d, s, r)| (d, names[s].clone(), names[r].clone()))
    }

    /// Joint positions and velocities.
    pub fn joints(&self, q: &mut [f64; N_JOINTS], dq: &mut [f64; N_JOINTS]) {
        let qpos = self.data.qpos();
        let qvel = self.data.qvel();
        for i in 0..N_JOINTS {
            q[i] = qpos[self.map.qpos[i]];
            dq[i] = qvel[self.map.dof[i]];
        }
    }

    /// Fills q, dq and the raw foot forces of `js` (not the header, tau or error bytes).
    pub fn fill_joint_state(&self, js: &mut JointState) {
        self.joints(&mut js.q, &mut js.dq);
        let s = self.data.sensordata();
        for f in 0..2 {
            js.toe_force[f] = s[self.map.toe[f]];
            js.heel_force[f] = s[self.map.heel[f]];
        }
        js.robot_time_ns = self.time_ns();
    }

    /// Fills the true (noise-free) IMU reading: specific force and angular rate in the `imu`
    /// site frame, site orientation in the world as `[x, y, z, w]`.
    pub fn fill_imu(&self, imu: &mut ImuSample) {
        let s = self.data.sensordata();
        imu.accel
            .copy_from_slice(&s[self.map.accel..self.map.accel + 3]);
        imu.gyro
            .copy_from_slice(&s[self.map.gyro..self.map.gyro + 3]);
        let q = &s[self.map.quat..self.map.quat + 4]; // MuJoCo: w, x, y, z
        imu.quat = [q[1], q[2], q[3], q[0]];
        imu.robot_time_ns = self.time_ns();
    }

    /// Fills the base pose and twist of `gt`. MuJoCo's free joint stores the linear velocity in
    /// the world frame and the angular velocity in the body frame; the contract wants both in
    /// the body frame (DEVELOPERS.md), so the linear part is rotated by Rᵀ.
    pub fn fill_ground_truth(&self, gt: &mut SimGroundTruth) {
        let qpos = self.data.qpos();
        let qvel = self.data.qvel();
        let b = self.map.base_qpos;
        let d = self.map.base_dof;
        gt.base_position.copy_from_slice(&qpos[b..b + 3]);
        let (w, x, y, z) = (qpos[b + 3], qpos[b + 4], qpos[b + 5], qpos[b + 6]);
        gt.base_quat = [x, y, z, w];
        let v = [qvel[d], qvel[d + 1], qvel[d + 2]];
        gt.base_lin_vel = rotate_inverse([x, y, z, w], v);
        gt.base_ang_vel = [qvel[d + 3], qvel[d + 4], qvel[d + 5]];
        gt.sim_time_ns = self.time_ns();
        gt.sim_tick = self.steps;
        gt.non_foot_contacts = self.non_foot_ground_contacts().min(255) as u8;
        gt.gantry = u8::from(self.gantry.engaged);
        gt.self_contacts = self.self_contacts().0.min(255) as u8;
        gt.gantry_anchor = self.gantry.anchor;
        gt.gantry_tension = self.gantry.tension;
    }

    /// Links other than the feet in contact with the ground (any geom of the world body: the
    /// floor and scene terrain) after the last step: the "fell" criterion of the walking
    /// tests. Allocation-free.
    pub fn non_foot_ground_contacts(&self) -> u32 {
        self.ground_contacts_off_the_feet().0
    }

    /// [`MujocoSim::non_foot_ground_contacts`], and the body of the first one (a name by
    /// [`MujocoSim::body_name`]). Allocation-free.
    pub fn ground_contacts_off_the_feet(&self) -> (u32, Option<usize>) {
        let bodyid = self.data.model().geom_bodyid();
        let is_foot = |b: usize| {
            self.body_names
                .get(b)
                .is_some_and(|n| n == "left_foot" || n == "right_foot")
        };
        let (mut n, mut first) = (0, None);
        for c in self.data.contact() {
            let (Some(&b1), Some(&b2)) = (
                bodyid.get(c.geom[0] as usize),
                bodyid.get(c.geom[1] as usize),
            ) else {
                continue;
            };
            let other = match (b1, b2) {
                (0, b) | (b, 0) => b as usize,
                _ => continue,
            };
            if other != 0 && !is_foot(other) {
                n += 1;
                first.get_or_insert(other);
            }
        }
        (n, first)
    }

    /// Contacts between two robot links after the last step, and the bodies of the first one
    /// (names by [`MujocoSim::body_name`]). Allocation-free.
    pub fn self_contacts(&self) -> (u32, Option<(usize, usize)>) {
        let bodyid = self.data.model().geom_bodyid();
        let (mut n, mut first) = (0, None);
        for c in self.data.contact() {
            let (Some(&b1), Some(&b2)) = (
                bodyid.get(c.geom[0] as usize),
                bodyid.get(c.geom[1] as usize),
            ) else {
                continue;
            };
            if b1 != 0 && b2 != 0 {
                n += 1;
                first.get_or_insert((b1 as usize, b2 as usize));
            }
        }
        (n, first)
    }

    /// Name of body `b` ("" if out of range).
    pub fn body_name(&self, b: usize) -> &str {
        self.body_names.get(b).map_or("", |s| s.as_str())
    }

    /// Drives the joints with `t` for one time step: τ = clamp(tau0 − kp·q − kd·q̇), evaluated by
    /// MuJoCo inside the step (implicitly in q̇ with `implicitfast`). Then recomputes the derived
    /// quantities (sensors) for the new state.
    pub fn step(&mut self, t: &DriveTargets) {
        self.apply_gantry();
        let m = &self.map;
        {
            // SAFETY: only the bias parameters of our own affine actuators change, plain numbers
            // that no MuJoCo invariant depends on.
            let model = unsafe { self.data.model_mut() };
            let bias = model.actuator_biasprm_mut();
            for i in 0..N_JOINTS {
                let g2 = m.gear[i] * m.gear[i];
                let b = &mut bias[m.actuator[i]];
                b[0] = 0.0;
                b[1] = -t.kp[i] / g2;
                b[2] = -t.kd[i] / g2;
            }
        }
        let ctrl = self.data.ctrl_mut();
        for i in 0..N_JOINTS {
            ctrl[m.actuator[i]] = t.tau0[i] / m.gear[i];
        }
        self.data.step();
        // The forces of the step just taken (evaluated at its start); forward() below
        // recomputes them for the new state.
        let f = self.data.actuator_force();
        for i in 0..N_JOINTS {
            self.applied[i] = f[m.out[i]] * m.gear[i];
        }
        self.data.forward();
        self.steps += 1;
    }

    /// Joint torques MuJoCo applied during the last step, N·m (actuator force × gear).
    pub fn applied_torque(&self, tau: &mut [f64; N_JOINTS]) {
        *tau = self.applied;
    }

    /// Applies plain joint torques `tau` (N·m) for one step (open-loop tests and tools).
    pub fn step_torque(&mut self, tau: &[f64; N_JOINTS]) {
        let t = DriveTargets {
            tau0: *tau,
            ..DriveTargets::default()
        };
        self.step(&t);
    }
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// v_world = R(q)·v_body for a unit quaternion `[x, y, z, w]`.
pub fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    rotate_inverse([-q[0], -q[1], -q[2], q[3]], v)
}

/// v_body = Rᵀ(q)·v_world for a unit quaternion `[x, y, z, w]`.
pub fn rotate_inverse(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let [x, y, z, w] = q;
    // Rotation by the conjugate: v' = v + 2w(u×v)' ... with u = −(x, y, z).
    let u = [-x, -y, -z];
    let t = [
        2.0 * (u[1] * v[2] - u[2] * v[1]),
        2.0 * (u[2] * v[0] - u[0] * v[2]),
        2.0 * (u[0] * v[1] - u[1] * v[0]),
    ];
    [
        v[0] + w * t[0] + (u[1] * t[2] - u[2] * t[1]),
        v[1] + w * t[1] + (u[2] * t[0] - u[0] * t[2]),
        v[2] + w * t[2] + (u[0] * t[1] - u[1] * t[0]),
    ]
}

/// Turns each joint's `<motor>` into the BEAR drive: force = ctrl + b₁·q + b₂·q̇ (affine bias,
/// set per tick by [`MujocoSim::step`]), with the *force* (not the control) clamped to the
/// motor's ctrlrange, so the torque limit holds for the whole PD output as on the actuator.
fn into_pd_actuators(model: &mut MjModel, map: &Map) {
    for i in 0..N_JOINTS {
        let a = map.actuator[i];
        let range = model.actuator_ctrlrange()[a];
        // SAFETY: MjtBias::mjBIAS_AFFINE is a valid bias type for a joint-transmission actuator.
        unsafe { model.actuator_biastype_mut()[a] = MjtBias::mjBIAS_AFFINE };
        model.actuator_biasprm_mut()[a] = [0.0; 10];
        model.actuator_forcelimited_mut()[a] = true;
        model.actuator_forcerange_mut()[a] = range;
        model.actuator_ctrllimited_mut()[a] = false;
    }
}

fn resolve(model: &MjModel, path: &str) -> Result<Map, ModelError> {
    let missing = |kind, name: &str| ModelError::Missing {
        path: path.into(),
        kind,
        name: name.into(),
    };
    let wrong = |kind, name: &str, why: String| ModelError::Wrong {
        path: path.into(),
        kind,
        name: name.into(),
        why,
    };
    let jnt_type = model.jnt_type();
    let qposadr = model.jnt_qposadr();
    let dofadr = model.jnt_dofadr();
    let trnid = model.actuator_trnid();
    let gear = model.actuator_gear();
    let outadr = model.actuator_outadr();
    let gaintype = model.actuator_gaintype();
    let biastype = model.actuator_biastype();
    let gainprm = model.actuator_gainprm();
    let dyntype = model.actuator_dyntype();
    let ctrlrange = model.actuator_ctrlrange();
    let ctrllimited = model.actuator_ctrllimited();
    let mut map = Map {
        qpos: [0; N_JOINTS],
        dof: [0; N_JOINTS],
        actuator: [0; N_JOINTS],
        out: [0; N_JOINTS],
        gear: [1.0; N_JOINTS],
        tau_min: [0.0; N_JOINTS],
        tau_max: [0.0; N_JOINTS],
        base_qpos: 0,
        base_dof: 0,
        accel: 0,
        gyro: 0,
        quat: 0,
        toe: [0; 2],
        heel: [0; 2],
    };
    for (i, name) in JOINT_NAMES.iter().enumerate() {
        let j = model
            .name_to_id(MjtObjBase::mjOBJ_JOINT, name)
            .ok_or_else(|| missing("joint", name))?;
        if jnt_type[j] != MjtJoint::mjJNT_HINGE {
            return Err(wrong(
                "joint",
                name,
                format!("is {:?}, not a hinge", jnt_type[j]),
            ));
        }
        map.qpos[i] = qposadr[j] as usize;
        map.dof[i] = dofadr[j] as usize;
        let a = model
            .name_to_id(MjtObjBase::mjOBJ_ACTUATOR, name)
            .ok_or_else(|| missing("actuator", name))?;
        if trnid[a][0] as usize != j {
            return Err(wrong(
                "actuator",
                name,
                "does not drive the joint of the same name".into(),
            ));
        }
        let out = outadr[a] as usize;
        let g = gear[out][0];
        if dyntype[a] != MjtDyn::mjDYN_NONE
            || gaintype[a] != MjtGain::mjGAIN_FIXED
            || gainprm[a][0] != 1.0
            || biastype[a] != MjtBias::mjBIAS_NONE
        {
            return Err(wrong(
                "actuator",
                name,
                "is not a plain <motor> (no dynamics, unit fixed gain, no bias)".into(),
            ));
        }
        if !(g.is_finite() && g > 0.0) {
            return Err(wrong("actuator", name, format!("has gear {g}; need > 0")));
        }
        if !ctrllimited[a] {
            return Err(wrong(
                "actuator",
                name,
                "has no ctrlrange; the motor ctrlrange is the torque limit".into(),
            ));
        }
        let [lo, hi] = ctrlrange[a];
        if !(lo < 0.0 && hi > 0.0) {
            return Err(wrong(
                "actuator",
                name,
                format!("ctrlrange [{lo}, {hi}] must straddle 0"),
            ));
        }
        map.actuator[i] = a;
        map.out[i] = out;
        map.gear[i] = g;
        map.tau_min[i] = g * lo;
        map.tau_max[i] = g * hi;
    }
    let body = model
        .name_to_id(MjtObjBase::mjOBJ_BODY, names::BASE_BODY)
        .ok_or_else(|| missing("body", names::BASE_BODY))?;
    let jntadr = model.body_jntadr()[body];
    if jntadr < 0 || jnt_type[jntadr as usize] != MjtJoint::mjJNT_FREE {
        return Err(wrong(
            "body",
            names::BASE_BODY,
            "has no free joint as its first joint".into(),
        ));
    }
    map.base_qpos = qposadr[jntadr as usize] as usize;
    map.base_dof = dofadr[jntadr as usize] as usize;

    let sensor_adr = model.sensor_adr();
    let sensor_dim = model.sensor_dim();
    let sensor = |name: &str, dim: i32| -> Result<usize, ModelError> {
        let s = model
            .name_to_id(MjtObjBase::mjOBJ_SENSOR, name)
            .ok_or_else(|| missing("sensor", name))?;
        if sensor_dim[s] != dim {
            return Err(wrong(
                "sensor",
                name,
                format!("has dimension {}, expected {dim}", sensor_dim[s]),
            ));
        }
        Ok(sensor_adr[s] as usize)
    };
    map.accel = sensor(names::IMU_ACCEL, 3)?;
    map.gyro = sensor(names::IMU_GYRO, 3)?;
    map.quat = sensor(names::IMU_QUAT, 4)?;
    for f in 0..2 {
        map.toe[f] = sensor(names::TOE_FORCE[f], 1)?;
        map.heel[f] = sensor(names::HEEL_FORCE[f], 1)?;
    }
    Ok(map)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::mini_robot_mjcf;

    #[test]
    fn names_resolve_and_limits_come_from_ctrlrange() {
        let sim = MujocoSim::from_xml_string(&mini_robot_mjcf()).unwrap();
        let (lo, hi) = sim.torque_limits();
        assert_eq!(lo[0], -60.0);
        assert_eq!(hi[0], 60.0);
        assert_eq!(hi[19], 10.0);
        assert!((sim.timestep() - 0.001).abs() < 1e-12);
    }

    #[test]
    fn missing_names_are_reported() {
        let xml = mini_robot_mjcf()
            .replace("<joint name=\"neck_tilt\"", "<joint name=\"neck_tilt_x\"")
            .replace("joint=\"neck_tilt\"", "joint=\"neck_tilt_x\"");
        let e = MujocoSim::from_xml_string(&xml).err().unwrap();
        assert!(e.to_string().contains("missing joint \"neck_tilt\""), "{e}");
        let xml = mini_robot_mjcf().replace("name=\"imu_gyro\"", "name=\"gyro\"");
        let e = MujocoSim::from_xml_string(&xml).err().unwrap();
        assert!(e.to_string().contains("imu_gyro"), "{e}");
    }

    #[test]
    fn mujoco_applies_exactly_the_bear_drive_law_with_clamping() {
        let mut sim = MujocoSim::from_xml_string(&mini_robot_mjcf()).unwrap();
        sim.set_initial(&[0.1; N_JOINTS], 0.5);
        let (tau_min, tau_max) = sim.torque_limits();
        let drive = crate::drive::DriveModel {
            tau_min,
            tau_max,
            damping_kd: 5.0,
        };
        let mut t = DriveTargets::default();
        for i in 0..N_JOINTS {
            t.tau0[i] = (i as f64 - 8.0) * 3.0;
            t.kp[i] = 40.0 + i as f64;
            t.kd[i] = 1.5;
        }
        t.tau0[0] = 500.0; // saturates at +60
        let (mut q, mut dq) = ([0.0; N_JOINTS], [0.0; N_JOINTS]);
        let (mut expected, mut applied) = ([0.0; N_JOINTS], [0.0; N_JOINTS]);
        for _ in 0..50 {
            sim.joints(&mut q, &mut dq);
            drive.evaluate(&t, &q, &dq, &mut expected);
            sim.step(&t);
            sim.applied_torque(&mut applied);
            for i in 0..N_JOINTS {
                assert!(
                    (applied[i] - expected[i]).abs() < 1e-9,
                    "joint {i}: {applied:?} vs {expected:?}"
                );
            }
        }
        assert_eq!(applied[0], 60.0);
    }

    #[test]
    fn body_frame_velocity_conversion() {
        // Yaw 90°: world +x is body −y.
        let s = core::f64::consts::FRAC_1_SQRT_2;
        let v = rotate_inverse([0.0, 0.0, s, s], [1.0, 0.0, 0.0]);
        assert!((v[0]).abs() < 1e-12 && (v[1] + 1.0).abs() < 1e-12, "{v:?}");
    }

    #[test]
    fn base_falls_and_imu_reads_gravity_at_rest() {
        let mut sim = MujocoSim::from_xml_string(&mini_robot_mjcf()).unwrap();
        sim.set_initial(&[0.0; N_JOINTS], 0.5);
        let tau = [0.0; N_JOINTS];
        let mut gt = SimGroundTruth::default();
        for _ in 0..150 {
            sim.step_torque(&tau);
        }
        sim.fill_ground_truth(&mut gt);
        assert!(gt.base_position[2] < 0.5, "{:?}", gt.base_position);
        for _ in 0..2000 {
            sim.step_torque(&tau);
        }
        let mut imu = ImuSample::default();
        sim.fill_imu(&mut imu);
        assert!((imu.accel[2] - 9.81).abs() < 0.2, "{:?}", imu.accel);
        let mut js = JointState::default();
        sim.fill_joint_state(&mut js);
        let total = js.toe_force.iter().chain(js.heel_force.iter()).sum::<f64>();
        assert!(total > 1.0, "feet carry the weight: {js:?}");
    }
}
