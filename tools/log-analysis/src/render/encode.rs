//! Output files: videos through ffmpeg (raw RGB frames on its stdin), PNG with the `png`
//! crate. Both are written to a temporary file in the target's folder and renamed over the
//! target only once complete; on any error the temporary file is removed.

use super::RenderError;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use tempfile::NamedTempFile;

/// Video container by file extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// H.264 in MP4.
    Mp4,
    /// Animated GIF (one palette for the whole video).
    Gif,
}

impl Kind {
    /// The kind `path`'s extension names.
    pub fn of(path: &Path) -> Result<Kind, RenderError> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .as_deref()
        {
            Some("mp4") => Ok(Kind::Mp4),
            Some("gif") => Ok(Kind::Gif),
            _ => Err(RenderError::Output(format!(
                "{}: the output must end in .mp4 or .gif (or .png with --sheet)",
                path.display()
            ))),
        }
    }

    /// H.264 in yuv420p (what players expect) halves the chroma: both sides must be even.
    pub fn check_size(self, w: usize, h: usize) -> Result<(), RenderError> {
        if self == Kind::Mp4 && (!w.is_multiple_of(2) || !h.is_multiple_of(2)) {
            return Err(RenderError::Output(format!(
                "an MP4 needs an even width and height (H.264 yuv420p), not {w}x{h}"
            )));
        }
        Ok(())
    }
}

fn temp_beside(out: &Path, suffix: &str) -> Result<NamedTempFile, RenderError> {
    let dir = match out.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    tempfile::Builder::new()
        .prefix(".artemis-render-")
        .suffix(suffix)
        .tempfile_in(&dir)
        .map_err(|e| RenderError::Output(format!("cannot write in {}: {e}", dir.display())))
}

fn persist(tmp: NamedTempFile, out: &Path) -> Result<(), RenderError> {
    // The temporary file is private (0600); the output is an ordinary file.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = tmp
            .as_file()
            .set_permissions(std::fs::Permissions::from_mode(0o644));
    }
    tmp.persist(out)
        .map(|_| ())
        .map_err(|e| RenderError::Output(format!("{}: {}", out.display(), e.error)))
}

/// An ffmpeg encoding into a temporary file.
pub struct Video {
    child: Child,
    stdin: Option<ChildStdin>,
    /// Taken when the file is moved into place.
    tmp: Option<NamedTempFile>,
    out: PathBuf,
    frame_bytes: usize,
}

impl Video {
    /// Starts ffmpeg for `w` × `h` RGB frames at `fps`.
    pub fn start(
        kind: Kind,
        out: &Path,
        w: usize,
        h: usize,
        fps: f64,
    ) -> Result<Video, RenderError> {
        let tmp = temp_beside(out, ".part")?;
        let mut cmd = Command::new("ffmpeg");
        cmd.args(["-hide_banner", "-loglevel", "error", "-nostdin", "-y"])
            .args(["-f", "rawvideo", "-pix_fmt", "rgb24"])
            .args(["-s", &format!("{w}x{h}"), "-framerate", &format!("{fps}")])
            .args(["-i", "pipe:0"]);
        match kind {
            Kind::Mp4 => cmd.args([
                "-c:v",
                "libx264",
                "-preset",
                "veryfast",
                "-crf",
                "18",
                "-pix_fmt",
                "yuv420p",
                "-movflags",
                "+faststart",
                "-f",
                "mp4",
            ]),
            // One palette from all frames, then mapped without dithering noise between frames.
            Kind::Gif => cmd.args([
                "-filter_complex",
                "split[a][b];[a]palettegen=stats_mode=full[p];[b][p]paletteuse=dither=bayer",
                "-f",
                "gif",
            ]),
        };
        cmd.arg(tmp.path())
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        let mut child = cmd.spawn().map_err(|e| {
            RenderError::Output(format!(
                "cannot start ffmpeg ({e}); tools/setup.sh installs it"
            ))
        })?;
        let stdin = child.stdin.take();
        Ok(Video {
            child,
            stdin,
            tmp: Some(tmp),
            out: out.to_path_buf(),
            frame_bytes: w * h * 3,
        })
    }

    fn failed(&mut self, what: String) -> RenderError {
        self.stdin = None;
        let _ = self.child.kill();
        let mut err = String::new();
        if let Some(mut e) = self.child.stderr.take() {
            let _ = std::io::Read::read_to_string(&mut e, &mut err);
        }
        let _ = self.child.wait();
        RenderError::Output(format!("ffmpeg: {what}: {}", err.trim()))
    }

    /// Hands one frame to the encoder.
    pub fn push(&mut self, rgb: &[u8]) -> Result<(), RenderError> {
        debug_assert_eq!(rgb.len(), self.frame_bytes);
        let r = match self.stdin.as_mut() {
            Some(s) => s.write_all(rgb),
            None => return Err(self.failed("already closed".into())),
        };
        r.map_err(|e| self.failed(e.to_string()))
    }

    /// Closes the input, waits for ffmpeg and moves the file into place.
    pub fn finish(mut self) -> Result<(), RenderError> {
        self.stdin = None;
        let mut err = String::new();
        if let Some(mut e) = self.child.stderr.take() {
            let _ = std::io::Read::read_to_string(&mut e, &mut err);
        }
        let status = self
            .child
            .wait()
            .map_err(|e| RenderError::Output(format!("ffmpeg: {e}")))?;
        if !status.success() {
            return Err(RenderError::Output(format!(
                "ffmpeg failed ({status}): {}",
                err.trim()
            )));
        }
        match self.tmp.take() {
            Some(tmp) => persist(tmp, &self.out),
            None => Err(RenderError::Output("ffmpeg: output already moved".into())),
        }
    }
}

impl Drop for Video {
    fn drop(&mut self) {
        // Not finished: stop ffmpeg; the temporary file removes itself.
        if self.stdin.is_some() {
            self.stdin = None;
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Writes an 8-bit RGB PNG.
pub fn write_png(out: &Path, rgb: &[u8], w: usize, h: usize) -> Result<(), RenderError> {
    use mujoco_rs::renderer::png;
    let tmp = temp_beside(out, ".part")?;
    let io = |e: png::EncodingError| RenderError::Output(format!("{}: {e}", out.display()));
    {
        let mut enc = png::Encoder::new(std::io::BufWriter::new(tmp.as_file()), w as u32, h as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Balanced);
        let mut writer = enc.write_header().map_err(io)?;
        writer.write_image_data(rgb).map_err(io)?;
        writer.finish().map_err(io)?;
    }
    persist(tmp, out)
}
