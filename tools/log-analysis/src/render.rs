//! `artemis-analyze render`: any log as a video (MP4 or GIF) or a contact sheet (PNG), headless.
//!
//! Each frame poses the MJCF model from the log's measured joint angles and base pose at the
//! frame's robot time, by kinematics only (`mj_fwdKinematics`, no stepping), and renders it
//! offscreen with mujoco-rs' `MjRenderer` (EGL; on a machine without GPU or display, Mesa's
//! software device). Overlays: toe/heel contact-sensor forces as green arrows, the planned
//! footstep as an orange disc, the CoM target as a blue ball over a line to the ground, a push
//! as a red arrow into the pelvis, and the time, controller behaviour and safety state as text.
//! Videos are encoded by ffmpeg from raw RGB on its stdin. Every output is written to a
//! temporary file beside the target and renamed when complete, so a failure leaves nothing.

mod encode;
pub mod scene;
pub mod timeline;

pub use scene::Scene;
pub use timeline::{Frame, Timeline};

use artemis_log::read::LogFile;
use artemis_msgs::{FsmState, SafetyState};
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// Camera placement.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Camera {
    /// Tracks the pelvis from behind its left shoulder, turning with its heading.
    Follow,
    /// Tracks the pelvis from the world's −y side (forward is to the right).
    Side,
    /// Tracks the pelvis from the world's +x side.
    Front,
    /// Still, looking at where the pelvis was in the first frame.
    Fixed,
}

/// Where the base pose comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BaseChoice {
    /// The sim's ground truth if the log has it, else the controller's estimate.
    Auto,
    /// The sim's ground truth (a simulation log).
    Truth,
    /// The controller's estimate (to see estimator drift).
    Estimate,
}

/// Errors of rendering.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The log lacks what a frame needs.
    #[error("the log has {0}")]
    Missing(String),
    /// The model could not be loaded or lacks a name.
    #[error("model {path}: {detail}")]
    Model {
        /// The MJCF file.
        path: String,
        /// Why.
        detail: String,
    },
    /// The GL context or the renderer failed.
    #[error("offscreen rendering: {0} (tools/setup.sh installs Mesa's EGL and llvmpipe)")]
    Backend(String),
    /// The requested window does not overlap the log.
    #[error(
        "the time window {from:.3}–{to:.3} s is outside the log, which covers {start:.3}–{end:.3} s of robot time"
    )]
    Window {
        /// Requested start, s.
        from: f64,
        /// Requested end, s.
        to: f64,
        /// Log start, s.
        start: f64,
        /// Log end, s.
        end: f64,
    },
    /// Writing the output failed.
    #[error("{0}")]
    Output(String),
}

/// What to render.
#[derive(Debug, Clone)]
pub struct RenderOptions {
    /// Start, robot time, s (default: the log's start).
    pub from: Option<f64>,
    /// End, robot time, s (default: the log's end).
    pub to: Option<f64>,
    /// Frames per second of robot time.
    pub fps: f64,
    /// Image width, px.
    pub width: usize,
    /// Image height, px.
    pub height: usize,
    /// Camera.
    pub camera: Camera,
    /// Base pose source.
    pub base: BaseChoice,
    /// Draw the overlays (markers and text).
    pub overlays: bool,
    /// The MJCF model.
    pub mjcf: PathBuf,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            from: None,
            to: None,
            fps: 30.0,
            width: 640,
            height: 480,
            camera: Camera::Follow,
            base: BaseChoice::Auto,
            overlays: true,
            mjcf: artemis_model::default_models_dir().join("artemis.xml"),
        }
    }
}

/// The part of the log `[from, to]` asks for, clamped to the log; an error if it does not
/// overlap the log at all.
pub fn window(
    tl: &Timeline,
    from: Option<f64>,
    to: Option<f64>,
) -> Result<(f64, f64), RenderError> {
    let (start, end) = tl.span();
    let (f, t) = (from.unwrap_or(start), to.unwrap_or(end));
    if f > end || t < start || f > t {
        return Err(RenderError::Window {
            from: f,
            to: t,
            start,
            end,
        });
    }
    Ok((f.max(start), t.min(end)))
}

/// Frame times of a video over `[from, to]` at `fps`: `from + k / fps` for as many whole
/// frame periods as fit (at least one frame), so the video lasts the window.
pub fn frame_times(from: f64, to: f64, fps: f64) -> Vec<f64> {
    let n = (((to - from) * fps) + 1e-9).floor().max(1.0) as usize;
    (0..n).map(|k| from + k as f64 / fps).collect()
}

/// `n` contact-sheet times spread evenly over `[from, to]`, both ends included.
pub fn sheet_times(from: f64, to: f64, n: usize) -> Vec<f64> {
    match n {
        0 => vec![],
        1 => vec![from],
        _ => (0..n)
            .map(|k| from + (to - from) * k as f64 / (n - 1) as f64)
            .collect(),
    }
}

/// Rows and columns of an `n`-tile contact sheet: as square as it gets, wider than tall.
pub fn sheet_grid(n: usize) -> (usize, usize) {
    let cols = (n as f64).sqrt().ceil().max(1.0) as usize;
    (n.div_ceil(cols), cols)
}

static STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

extern "C" fn on_stop(_signal: nix::libc::c_int) {
    // Async-signal-safe: one atomic store.
    STOP.store(true, std::sync::atomic::Ordering::Relaxed);
}

/// Makes SIGINT and SIGTERM end a render between frames with an error, so that its temporary
/// file is removed (killed by the default action, it would stay behind).
pub fn stop_on_signals() {
    use nix::sys::signal::{SaFlags, SigAction, SigHandler, SigSet, Signal, sigaction};
    let action = SigAction::new(
        SigHandler::Handler(on_stop),
        SaFlags::SA_RESTART,
        SigSet::empty(),
    );
    for s in [Signal::SIGINT, Signal::SIGTERM] {
        // SAFETY: the handler only stores to an atomic.
        let _ = unsafe { sigaction(s, &action) };
    }
}

fn check_stop() -> Result<(), RenderError> {
    if STOP.load(std::sync::atomic::Ordering::Relaxed) {
        return Err(RenderError::Output(
            "interrupted by a signal; nothing written".into(),
        ));
    }
    Ok(())
}

/// Height of the caption strip under each contact-sheet tile, px.
pub const CAPTION: usize = 28;

/// A log ready to be drawn frame by frame.
pub struct Renderer {
    scene: Scene,
    timeline: Timeline,
    overlays: bool,
    text: bool,
    image: Vec<u8>,
    last: Option<Frame>,
}

impl Renderer {
    /// Reads what frames need from `log` and opens the renderer.
    pub fn new(log: &LogFile, o: &RenderOptions) -> Result<Renderer, RenderError> {
        let timeline = Timeline::from_log(log, o.base)?;
        Self::from_timeline(timeline, o)
    }

    /// Opens the renderer on an extracted timeline.
    pub fn from_timeline(timeline: Timeline, o: &RenderOptions) -> Result<Renderer, RenderError> {
        let scene = Scene::new(&o.mjcf, o.width, o.height, o.camera)?;
        Ok(Renderer {
            scene,
            timeline,
            overlays: o.overlays,
            text: o.overlays && crate::plot::text_available(),
            image: vec![0; o.width * o.height * 3],
            last: None,
        })
    }

    /// The log's timeline.
    pub fn timeline(&self) -> &Timeline {
        &self.timeline
    }

    /// Whether text can be drawn (a TrueType font was found).
    pub fn has_text(&self) -> bool {
        self.text
    }

    /// Renders the frame at robot time `t`: RGB, rows from the top.
    pub fn frame(&mut self, t: f64) -> Result<&[u8], RenderError> {
        let mut f = self.timeline.frame(t);
        if !self.overlays {
            (f.footstep, f.com_target, f.push) = (None, None, None);
            (f.toe_force, f.heel_force) = ([0.0; 2], [0.0; 2]);
        }
        let rgb = self.scene.render(&f)?;
        self.image.copy_from_slice(rgb);
        if self.text {
            let (w, h) = self.scene.size();
            label(&mut self.image, w, h, &f, self.timeline.base)?;
        }
        self.last = Some(f);
        Ok(&self.image)
    }

    /// Where the pelvis of the last rendered frame appears, `(column, row)` px.
    pub fn pelvis_pixel(&self) -> Option<(f64, f64)> {
        self.scene.project(self.scene.pelvis())
    }

    /// Image size, px.
    pub fn size(&self) -> (usize, usize) {
        self.scene.size()
    }
}

fn walk_phase(p: u8) -> &'static str {
    match p {
        1 => " (weight shift)",
        2 => " (stepping)",
        3 => " (stopping)",
        4 => " (stopped)",
        _ => "",
    }
}

fn plot_err(e: impl std::fmt::Display) -> RenderError {
    RenderError::Output(format!("drawing text: {e}"))
}

/// The frame's text: time and base source, behaviour, safety (red when halted).
fn label(
    rgb: &mut [u8],
    w: usize,
    h: usize,
    f: &Frame,
    base: BaseChoice,
) -> Result<(), RenderError> {
    let area = BitMapBackend::with_buffer(rgb, (w as u32, h as u32)).into_drawing_area();
    let size = (h as f64 / 24.0).clamp(11.0, 28.0);
    let font = ("sans-serif", size).into_font();
    let mut lines = vec![(
        format!(
            "t = {:.2} s   base: {}",
            f.t,
            if base == BaseChoice::Truth {
                "ground truth"
            } else {
                "estimate"
            }
        ),
        WHITE,
    )];
    if let Some((s, phase)) = f.behaviour {
        let p = if s == FsmState::Walk {
            walk_phase(phase)
        } else {
            ""
        };
        lines.push((format!("controller: {}{p}", s.name().to_uppercase()), WHITE));
    }
    if let Some((s, reason)) = &f.safety {
        match s {
            SafetyState::Ok => lines.push(("safety: OK".into(), WHITE)),
            SafetyState::HaltDamping => lines.push((
                format!("safety: HALT_DAMPING {reason}"),
                RGBColor(255, 80, 80),
            )),
        }
    }
    let step = (size * 1.25) as i32;
    let band = step * lines.len() as i32 + 8;
    area.draw(&Rectangle::new(
        [(0, 0), (w as i32, band)],
        BLACK.mix(0.45).filled(),
    ))
    .map_err(plot_err)?;
    for (i, (text, colour)) in lines.iter().enumerate() {
        area.draw(&Text::new(
            text.as_str(),
            (8, 4 + i as i32 * step),
            font.clone().color(colour),
        ))
        .map_err(plot_err)?;
    }
    area.present().map_err(plot_err)
}

/// What a render wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Frames (or tiles) drawn.
    pub frames: usize,
    /// Window rendered, robot time, s.
    pub window: (f64, f64),
    /// Base pose source used.
    pub base: BaseChoice,
    /// Wall time of drawing and encoding (the frame loop, not reading the log), s.
    pub seconds: f64,
}

/// Renders `[from, to]` of the log into the video `out` (`.mp4` or `.gif`).
pub fn render_video(log: &LogFile, o: &RenderOptions, out: &Path) -> Result<Summary, RenderError> {
    let kind = encode::Kind::of(out)?;
    kind.check_size(o.width, o.height)?;
    let mut r = Renderer::new(log, o)?;
    let (from, to) = window(r.timeline(), o.from, o.to)?;
    let times = frame_times(from, to, o.fps);
    let t0 = std::time::Instant::now();
    let mut video = encode::Video::start(kind, out, o.width, o.height, o.fps)?;
    for &t in &times {
        check_stop()?;
        video.push(r.frame(t)?)?;
    }
    video.finish()?;
    Ok(Summary {
        frames: times.len(),
        window: (from, to),
        base: r.timeline().base,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// Renders `n` frames spread over `[from, to]` into one PNG grid with their times under them.
pub fn render_sheet(
    log: &LogFile,
    o: &RenderOptions,
    n: usize,
    out: &Path,
) -> Result<Summary, RenderError> {
    if !out
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png"))
    {
        return Err(RenderError::Output(format!(
            "{}: a contact sheet is a PNG (.png)",
            out.display()
        )));
    }
    let mut r = Renderer::new(log, o)?;
    let (from, to) = window(r.timeline(), o.from, o.to)?;
    let times = sheet_times(from, to, n);
    let (w, h) = r.size();
    let (rows, cols) = sheet_grid(n);
    let (sw, sh) = (cols * w, rows * (h + CAPTION));
    let t0 = std::time::Instant::now();
    let mut sheet = vec![255u8; sw * sh * 3];
    for (k, &t) in times.iter().enumerate() {
        check_stop()?;
        let img = r.frame(t)?;
        let (x0, y0) = ((k % cols) * w, (k / cols) * (h + CAPTION));
        for y in 0..h {
            let dst = ((y0 + y) * sw + x0) * 3;
            sheet[dst..dst + w * 3].copy_from_slice(&img[y * w * 3..(y + 1) * w * 3]);
        }
    }
    if crate::plot::text_available() {
        let area =
            BitMapBackend::with_buffer(&mut sheet, (sw as u32, sh as u32)).into_drawing_area();
        let font = ("sans-serif", 18.0).into_font().color(&BLACK);
        for (k, &t) in times.iter().enumerate() {
            let (x0, y0) = ((k % cols) * w, (k / cols) * (h + CAPTION) + h);
            area.draw(&Text::new(
                format!("{t:.2} s"),
                (x0 as i32 + 8, y0 as i32 + 5),
                font.clone(),
            ))
            .map_err(plot_err)?;
        }
        area.present().map_err(plot_err)?;
    }
    check_stop()?;
    encode::write_png(out, &sheet, sw, sh)?;
    Ok(Summary {
        frames: times.len(),
        window: (from, to),
        base: r.timeline().base,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_video_lasts_its_window_with_one_frame_per_period() {
        let t = frame_times(2.0, 3.0, 10.0);
        assert_eq!(t.len(), 10);
        assert!((t[0] - 2.0).abs() < 1e-12 && (t[9] - 2.9).abs() < 1e-12);
        // 0.1 s at 30 fps is 3 frames (not 2 by rounding 2.9999…); shorter than a frame is one.
        assert_eq!(frame_times(0.0, 0.1, 30.0).len(), 3);
        assert_eq!(frame_times(1.0, 1.001, 30.0), vec![1.0]);
    }

    #[test]
    fn a_sheet_spreads_its_tiles_over_the_window_ends_included() {
        assert_eq!(sheet_times(0.0, 1.0, 5), vec![0.0, 0.25, 0.5, 0.75, 1.0]);
        assert_eq!(sheet_times(3.0, 4.0, 1), vec![3.0]);
        assert_eq!(sheet_grid(1), (1, 1));
        assert_eq!(sheet_grid(5), (2, 3));
        assert_eq!(sheet_grid(8), (3, 3));
        assert_eq!(sheet_grid(9), (3, 3));
        assert_eq!(sheet_grid(12), (3, 4));
        for n in 1..50 {
            let (r, c) = sheet_grid(n);
            assert!(r * c >= n && (r - 1) * c < n, "{n}: {r}x{c}");
        }
    }
}
