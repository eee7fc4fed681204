//! The MuJoCo side of `render`: the MJCF posed by kinematics only (no stepping), the camera,
//! the overlay geoms, and the offscreen renderer (mujoco-rs `MjRenderer`: EGL, which on a
//! machine without a GPU or display is Mesa's software device, llvmpipe).

use super::timeline::Frame;
use super::{Camera, RenderError};
use artemis_joints::JOINT_NAMES;
use artemis_msgs::N_JOINTS;
use mujoco_rs::prelude::*;
use mujoco_rs::renderer::MjRenderer;
use std::path::Path;

/// Metres of arrow per newton of toe/heel force (the robot's weight, about 800 N, is 0.4 m
/// over both feet).
const FORCE_SCALE: f64 = 0.001;
/// Metres of arrow per newton of push.
const PUSH_SCALE: f64 = 0.005;
/// Overlay geoms per frame: four contact arrows, footstep, CoM target and its line, a push.
const OVERLAY_GEOMS: u32 = 16;

/// The model posed per frame and its renderer.
pub struct Scene {
    // The renderer's GL resources belong to this model; it is dropped first (field order).
    renderer: MjRenderer,
    data: MjData<Box<MjModel>>,
    qpos: [usize; N_JOINTS],
    base_qpos: usize,
    pelvis: usize,
    toe: [usize; 2],
    heel: [usize; 2],
    camera: Camera,
    /// Where `fixed` looks: the pelvis of the first frame.
    anchor: Option<[f64; 3]>,
    width: usize,
    height: usize,
}

fn load_err(path: &Path, detail: impl std::fmt::Display) -> RenderError {
    RenderError::Model {
        path: path.display().to_string(),
        detail: detail.to_string(),
    }
}

impl Scene {
    /// Loads `mjcf` and opens a `width` × `height` offscreen renderer on it.
    pub fn new(
        mjcf: &Path,
        width: usize,
        height: usize,
        camera: Camera,
    ) -> Result<Scene, RenderError> {
        let mut model = MjModel::from_xml(mjcf).map_err(|e| load_err(mjcf, format!("{e:?}")))?;
        // The offscreen framebuffer is sized from the model (MuJoCo's default is 640x480).
        {
            // SAFETY: plain integer fields of the visual options; nothing holds a reference.
            let g = unsafe { &mut model.ffi_mut().vis.global };
            g.offwidth = g.offwidth.max(width as i32);
            g.offheight = g.offheight.max(height as i32);
        }
        let id = |t: MjtObjBase, name: &str, what: &str| {
            model
                .name_to_id(t, name)
                .ok_or_else(|| load_err(mjcf, format!("no {what} `{name}`")))
        };
        let mut qpos = [0; N_JOINTS];
        for (i, name) in JOINT_NAMES.iter().enumerate() {
            let j = id(MjtObjBase::mjOBJ_JOINT, name, "joint")?;
            qpos[i] = model.jnt_qposadr()[j] as usize;
        }
        let base = id(MjtObjBase::mjOBJ_JOINT, "base", "free joint")?;
        let base_qpos = model.jnt_qposadr()[base] as usize;
        let pelvis = id(MjtObjBase::mjOBJ_BODY, "body", "body")?;
        let site = |n: &str| id(MjtObjBase::mjOBJ_SITE, n, "site");
        let toe = [site("left_toe")?, site("right_toe")?];
        let heel = [site("left_heel")?, site("right_heel")?];
        let mut data = MjData::new(Box::new(model));
        data.forward_kinematics();
        let backend = |e: mujoco_rs::renderer::RendererError| RenderError::Backend(e.to_string());
        let renderer = MjRenderer::builder()
            .width(width as u32)
            .height(height as u32)
            .num_visual_user_geom(OVERLAY_GEOMS)
            .build(data.model())
            .map_err(backend)?;

        Ok(Scene {
            renderer,
            data,
            qpos,
            base_qpos,
            pelvis,
            toe,
            heel,
            camera,
            anchor: None,
            width,
            height,
        })
    }

    /// Image size, px.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Poses the model at `f` (joint angles and base pose, then kinematics only).
    fn pose(&mut self, f: &Frame) {
        let qpos = self.data.qpos_mut();
        for (i, &a) in self.qpos.iter().enumerate() {
            qpos[a] = f.q[i];
        }
        let b = self.base_qpos;
        qpos[b..b + 3].copy_from_slice(&f.base_position);
        // MuJoCo's quaternion is w x y z; the contract's is x y z w.
        let [x, y, z, w] = f.base_quat;
        qpos[b + 3..b + 7].copy_from_slice(&[w, x, y, z]);
        self.data.forward_kinematics();
    }

    /// The pelvis (base body) of the posed model: its centre of mass, inside the torso box,
    /// world, m.
    pub fn pelvis(&self) -> [f64; 3] {
        self.data.xipos()[self.pelvis]
    }

    fn place_camera(&mut self, f: &Frame) {
        let p = self.pelvis();
        let anchor = *self.anchor.get_or_insert(p);
        let [x, y, z, w] = f.base_quat;
        let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
        let cam = self.renderer.camera_mut();
        cam.type_ = MjtCamera::mjCAMERA_FREE as i32;
        let (lookat, azimuth, elevation, distance) = match self.camera {
            // Behind the robot's left shoulder, turning with its heading.
            Camera::Follow => (p, yaw.to_degrees() + 135.0, -15.0, 3.0),
            // From world −y (the robot's right at zero yaw: forward is to the right).
            Camera::Side => (p, 90.0, -5.0, 3.2),
            // From in front (world +x), tracking the pelvis.
            Camera::Front => (p, 180.0, -5.0, 3.2),
            // Still, at where the pelvis was in the first frame.
            Camera::Fixed => (anchor, 135.0, -20.0, 4.0),
        };
        cam.lookat = [lookat[0], lookat[1], lookat[2] - 0.3];
        cam.azimuth = azimuth;
        cam.elevation = elevation;
        cam.distance = distance;
    }

    fn overlays(&mut self, f: &Frame) -> Result<(), RenderError> {
        let toe: Vec<[f64; 3]> = self.toe.iter().map(|&s| self.data.site_xpos()[s]).collect();
        let heel: Vec<[f64; 3]> = self
            .heel
            .iter()
            .map(|&s| self.data.site_xpos()[s])
            .collect();
        let pelvis = self.data.xipos()[self.pelvis];
        let scene = self.renderer.user_scene_mut();
        scene.clear_geom();
        let mut add = |kind: MjtGeom, from: [f64; 3], to: [f64; 3], width: f64, rgba: [f32; 4]| {
            // SAFETY: the scene was allocated with OVERLAY_GEOMS user slots, and
            // try_create_geom checks the count.
            let g = unsafe { scene.try_create_geom(kind, None, None, None, Some(rgba)) }
                .map_err(|e| RenderError::Backend(format!("overlay: {e}")))?;
            g.connect(width, from, to);
            Ok::<(), RenderError>(())
        };
        let green = [0.1, 0.85, 0.2, 0.9];
        for foot in 0..2 {
            for (p, force) in [
                (toe[foot], f.toe_force[foot]),
                (heel[foot], f.heel_force[foot]),
            ] {
                if force > 1.0 {
                    let to = [p[0], p[1], p[2] + force * FORCE_SCALE];
                    add(MjtGeom::mjGEOM_ARROW, p, to, 0.015, green)?;
                }
            }
        }
        if let Some(s) = f.footstep {
            let from = [s[0], s[1], s[2] + 0.002];
            let to = [s[0], s[1], s[2] + 0.006];
            add(
                MjtGeom::mjGEOM_CYLINDER,
                from,
                to,
                0.06,
                [1.0, 0.6, 0.0, 0.8],
            )?;
        }
        if let Some(c) = f.com_target {
            let ground = [c[0], c[1], 0.0];
            add(MjtGeom::mjGEOM_LINE, ground, c, 2.0, [0.2, 0.5, 1.0, 0.9])?;
        }
        let com = f.com_target;
        if let Some(force) = f.push {
            // Drawn ending at the pelvis, pointing the way it pushes.
            let from = [
                pelvis[0] - force[0] * PUSH_SCALE,
                pelvis[1] - force[1] * PUSH_SCALE,
                pelvis[2] - force[2] * PUSH_SCALE,
            ];
            add(
                MjtGeom::mjGEOM_ARROW,
                from,
                pelvis,
                0.03,
                [0.95, 0.1, 0.1, 1.0],
            )?;
        }
        if let Some(c) = com {
            // A sphere is no connector (mjv_connector stops the process on it): placed directly.
            let r = 0.03;
            // SAFETY: as in `add`.
            unsafe {
                scene.try_create_geom(
                    MjtGeom::mjGEOM_SPHERE,
                    Some([r, r, r]),
                    Some(c),
                    Some([1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]),
                    Some([0.2, 0.5, 1.0, 0.9]),
                )
            }
            .map_err(|e| RenderError::Backend(format!("overlay: {e}")))?;
        }
        Ok(())
    }

    /// Renders `f` and returns the RGB image (row-major from the top, 3 bytes per pixel).
    pub fn render(&mut self, f: &Frame) -> Result<&[u8], RenderError> {
        self.pose(f);
        self.place_camera(f);
        self.overlays(f)?;
        // The scene's headlight is placed from the camera of the previous update: a second
        // update puts it at this frame's camera (else the first frame after a camera move is
        // lit from the old place). Updating is cheap next to drawing.
        for _ in 0..2 {
            self.renderer
                .sync_data(&mut self.data)
                .map_err(|e| RenderError::Backend(format!("{e}")))?;
        }
        self.renderer
            .render()
            .map_err(|e| RenderError::Backend(format!("{e}")))?;
        self.renderer
            .rgb_flat()
            .ok_or_else(|| RenderError::Backend("the renderer has no RGB buffer".into()))
    }

    /// Pixel `(column, row)` at which world point `p` appears in the last rendered frame, if
    /// it is in front of the camera.
    pub fn project(&self, p: [f64; 3]) -> Option<(f64, f64)> {
        let c = &self.renderer.scene().ffi().camera[0];
        let f32v = |v: [f32; 3]| [v[0] as f64, v[1] as f64, v[2] as f64];
        let (pos, fwd, up) = (f32v(c.pos), f32v(c.forward), f32v(c.up));
        let right = [
            fwd[1] * up[2] - fwd[2] * up[1],
            fwd[2] * up[0] - fwd[0] * up[2],
            fwd[0] * up[1] - fwd[1] * up[0],
        ];
        let d = [p[0] - pos[0], p[1] - pos[1], p[2] - pos[2]];
        let dot = |a: [f64; 3]| a[0] * d[0] + a[1] * d[1] + a[2] * d[2];
        let (x, y, z) = (dot(right), dot(up), dot(fwd));
        if z <= 0.0 {
            return None;
        }
        let near = c.frustum_near as f64;
        let (xn, yn) = (x * near / z, y * near / z);
        // mjr_render sizes the frustum's width from the viewport's aspect ratio.
        let (b, t) = (c.frustum_bottom as f64, c.frustum_top as f64);
        let half = 0.5 * self.width as f64 / self.height as f64 * (t - b);
        let (l, r) = (
            c.frustum_center as f64 - half,
            c.frustum_center as f64 + half,
        );
        Some((
            (xn - l) / (r - l) * self.width as f64,
            (t - yn) / (t - b) * self.height as f64,
        ))
    }
}
