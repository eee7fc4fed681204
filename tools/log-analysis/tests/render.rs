//! `artemis-analyze render` on a log recorded from the lockstep process set (sim, safety,
//! controller, logger; the workspace binaries from this test's target folder, which
//! `tools/test.sh` builds first). One log serves every test: the controller starts PASSIVE
//! (`--no-auto-stand`), so the sim holds the robot still in its gantry; at tick 600 the operator
//! asks for BALANCE (the hold is released, STAND ramps, BALANCE follows); at tick 2500 the
//! pelvis is pushed forward (60 N for 0.1 s, inside the balance limit). Rendering needs
//! Mesa's EGL and ffmpeg, which `tools/setup.sh` installs: these tests never skip.

use artemis_integration::{OperatorStream, Record, Stack};
use artemis_log::read::read_file;
use artemis_log_analysis::render::{
    self, BaseChoice, Camera, RenderOptions, Renderer, Timeline, sheet_grid,
};
use artemis_msgs::{ModeRequest, OperatorCommand, SimPush};
use mujoco_rs::renderer::png;
use nix::sys::signal::Signal;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::time::Duration;

const EXE: &str = env!("CARGO_BIN_EXE_artemis-analyze");
const BALANCE_AT: u64 = 600;
const PUSH_AT: u64 = 2500;
const TICKS: u64 = 3600;

/// The recorded log (recorded once per test binary) and the folder holding it.
fn log() -> &'static Path {
    static LOG: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    &LOG.get_or_init(|| {
        let dir = tempfile::Builder::new()
            .prefix("artemis-render-test-")
            .tempdir()
            .unwrap();
        let path = dir.path().join("run.mcap");
        record(&path);
        (dir, path)
    })
    .1
}

fn record(path: &Path) {
    let mut s = Stack::new("render");
    // The logger first, so it is subscribed before the first tick.
    s.spawn(
        "logger",
        "artemis-logger",
        &["--output", path.to_str().unwrap(), "--no-tf"],
    );
    std::thread::sleep(Duration::from_millis(500));
    s.spawn_lockstep(TICKS + 1000, &["--no-auto-stand"]);
    let mut rec = Record::default();
    let mut op = OperatorStream::new(&s);
    let mut idle = OperatorCommand::default();
    let timeout = Duration::from_secs(300);
    op.run_to(&mut s, &mut rec, &mut idle, BALANCE_AT, timeout);
    let mut cmd = OperatorCommand::default();
    cmd.set_mode_request(ModeRequest::Balance);
    op.run_to(&mut s, &mut rec, &mut cmd, PUSH_AT, timeout);
    s.bus
        .publisher::<SimPush>()
        .unwrap()
        .publish(&SimPush::new("body", [60.0, 0.0, 0.0], 0.1))
        .unwrap();
    op.run_to(&mut s, &mut rec, &mut cmd, TICKS, timeout);
    s.signal("logger", Signal::SIGTERM);
    assert_eq!(
        s.wait_exit("logger", Duration::from_secs(60)),
        Some(0),
        "logger: {}",
        s.log("logger")
    );
}

/// Robot time of sim tick `k`, s (1 ms ticks).
fn at(k: u64) -> f64 {
    k as f64 * 1e-3
}

fn ffprobe(path: &Path) -> (usize, usize, usize) {
    let o = Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-select_streams", "v:0"])
        .args(["-show_entries", "stream=width,height,nb_read_frames"])
        .args(["-of", "csv=p=0"])
        .arg(path)
        .output()
        .expect("ffprobe (tools/setup.sh installs ffmpeg)");
    let s = String::from_utf8_lossy(&o.stdout);
    let v: Vec<usize> = s
        .trim()
        .split(',')
        .map(|x| x.parse().unwrap_or_else(|_| panic!("ffprobe said {s:?}")))
        .collect();
    (v[0], v[1], v[2])
}

fn run(args: &[&str]) -> std::process::Output {
    Command::new(EXE).args(args).output().unwrap()
}

fn ok(args: &[&str]) {
    let o = run(args);
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

fn files_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn a_video_has_the_requested_size_and_frame_count_mp4_and_gif() {
    let log = log();
    let dir = tempfile::tempdir().unwrap();
    let (from, to) = (at(PUSH_AT - 500), at(PUSH_AT + 500));
    let mp4 = dir.path().join("push.mp4");
    let (f, t) = (format!("{from}"), format!("{to}"));
    let l = log.to_str().unwrap();
    ok(&[
        "render",
        l,
        "-o",
        mp4.to_str().unwrap(),
        "--from",
        &f,
        "--to",
        &t,
        "--fps",
        "12",
        "--size",
        "320x240",
    ]);
    assert_eq!(ffprobe(&mp4), (320, 240, 12), "1 s at 12 fps");
    let gif = dir.path().join("push.gif");
    ok(&[
        "render",
        l,
        "-o",
        gif.to_str().unwrap(),
        "--from",
        &f,
        "--to",
        &t,
        "--fps",
        "5",
        "--size",
        "200x150",
        "--camera",
        "side",
    ]);
    assert_eq!(ffprobe(&gif), (200, 150, 5), "1 s at 5 fps");
    // Nothing but the two outputs: the temporary files were renamed.
    assert_eq!(files_in(dir.path()), ["push.gif", "push.mp4"]);
}

fn options(camera: Camera) -> RenderOptions {
    RenderOptions {
        width: 320,
        height: 240,
        camera,
        ..RenderOptions::default()
    }
}

/// Pixels (of w × h RGB) whose channels differ by more than 8 levels.
fn changed(a: &[u8], b: &[u8]) -> usize {
    a.chunks(3)
        .zip(b.chunks(3))
        .filter(|(p, q)| p.iter().zip(q.iter()).any(|(x, y)| x.abs_diff(*y) > 8))
        .count()
}

#[test]
fn consecutive_frames_differ_while_the_robot_moves_and_not_while_it_stands_still() {
    let log = read_file(log()).unwrap();
    let tl = Timeline::from_log(&log, BaseChoice::Auto).unwrap();
    assert_eq!(
        tl.base,
        BaseChoice::Truth,
        "a sim log draws the ground truth"
    );
    // Without the text (it shows the time, which changes in every frame).
    let o = RenderOptions {
        overlays: false,
        ..options(Camera::Fixed)
    };
    let mut r = Renderer::from_timeline(tl.clone(), &o).unwrap();
    let frames = |r: &mut Renderer, from: f64| -> Vec<Vec<u8>> {
        (0..6)
            .map(|k| r.frame(from + k as f64 / 30.0).unwrap().to_vec())
            .collect()
    };
    // Held in the gantry: the log's pose does not change, nor does the picture.
    let still_from = at(100);
    let poses: Vec<_> = (0..6)
        .map(|k| {
            let f = tl.frame(still_from + k as f64 / 30.0);
            (f.q, f.base_position, f.base_quat)
        })
        .collect();
    assert!(
        poses.windows(2).all(|w| w[0] == w[1]),
        "held still in the log"
    );
    for w in frames(&mut r, still_from).windows(2) {
        assert_eq!(
            changed(&w[0], &w[1]),
            0,
            "a still robot gives identical frames"
        );
    }
    // After the push the robot sways (the logged base moves) and every consecutive pair of
    // frames differs.
    let sway = |k: u64| tl.frame(at(PUSH_AT + 50) + k as f64 / 30.0).base_position;
    assert!(
        (0..5).all(|k| sway(k) != sway(k + 1)),
        "the base moves in the log"
    );
    let moving: Vec<usize> = frames(&mut r, at(PUSH_AT + 50))
        .windows(2)
        .map(|w| changed(&w[0], &w[1]))
        .collect();
    assert!(moving.iter().all(|&n| n > 20), "changed pixels {moving:?}");
}

#[test]
fn the_estimate_is_drawn_on_request() {
    let log = read_file(log()).unwrap();
    let truth = Timeline::from_log(&log, BaseChoice::Auto).unwrap();
    let est = Timeline::from_log(&log, BaseChoice::Estimate).unwrap();
    assert_eq!(est.base, BaseChoice::Estimate);
    let (a, b) = (truth.frame(at(PUSH_AT)), est.frame(at(PUSH_AT)));
    // The pose drawn is the controller's estimate of that tick (ticks are 1 ms; a tick's
    // neighbour is within a millimetre), not the ground truth.
    let statuses = log.json(artemis_log::encode::topic::<artemis_msgs::ControllerStatus>());
    let logged = statuses
        .iter()
        .filter(|(_, v)| v["tick"].as_u64().is_some_and(|k| k <= PUSH_AT))
        .max_by_key(|(_, v)| v["tick"].as_u64())
        .map(|(_, v)| [0, 1, 2].map(|i| v["base_position"][i].as_f64().unwrap()))
        .unwrap();
    for i in 0..3 {
        assert!(
            (b.base_position[i] - logged[i]).abs() < 1e-3,
            "{b:?} vs {logged:?}"
        );
    }
    assert_ne!(a.base_position, b.base_position, "not the ground truth");
    assert_eq!(a.q, b.q, "the same joint angles");
    let o = RenderOptions {
        base: BaseChoice::Estimate,
        ..options(Camera::Follow)
    };
    let mut r = Renderer::from_timeline(est, &o).unwrap();
    assert_eq!(r.frame(at(PUSH_AT)).unwrap().len(), 320 * 240 * 3);
}

/// Robot pixels are grey; the floor is blue and the sky black.
fn robot_pixel(p: &[u8]) -> bool {
    let (lo, hi) = (*p.iter().min().unwrap(), *p.iter().max().unwrap());
    hi > 70 && hi - lo < 24
}

#[test]
fn the_robot_is_in_frame_around_the_projected_pelvis_for_every_camera() {
    let log = read_file(log()).unwrap();
    let tl = Timeline::from_log(&log, BaseChoice::Auto).unwrap();
    for camera in [Camera::Follow, Camera::Side, Camera::Front, Camera::Fixed] {
        let o = RenderOptions {
            overlays: false,
            ..options(camera)
        };
        let mut r = Renderer::from_timeline(tl.clone(), &o).unwrap();
        let (w, h) = r.size();
        for t in [at(200), at(PUSH_AT + 100), at(TICKS - 10)] {
            let img = r.frame(t).unwrap().to_vec();
            let (px, py) = r.pelvis_pixel().expect("pelvis in front of the camera");
            assert!(
                (0.0..w as f64).contains(&px) && (0.0..h as f64).contains(&py),
                "{camera:?} at {t} s: pelvis projects to ({px}, {py})"
            );
            let (cx, cy) = (px as usize, py as usize);
            let (mut robot, mut all) = (0, 0);
            for y in cy.saturating_sub(6)..(cy + 6).min(h) {
                for x in cx.saturating_sub(6)..(cx + 6).min(w) {
                    all += 1;
                    robot += robot_pixel(&img[(y * w + x) * 3..][..3]) as usize;
                }
            }
            assert!(
                robot * 2 > all,
                "{camera:?} at {t} s: {robot} of {all} pixels around ({cx}, {cy}) are the robot"
            );
        }
    }
}

#[test]
fn a_contact_sheet_has_n_tiles_with_the_robot_in_each() {
    let log = log();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sheet.png");
    let (w, h) = (160, 120);
    ok(&[
        "render",
        log.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--sheet",
        "5",
        "--size",
        "160x120",
    ]);
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&out).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut img = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut img).unwrap();
    let (rows, cols) = sheet_grid(5);
    assert_eq!((rows, cols), (2, 3));
    let th = h + render::CAPTION;
    assert_eq!(
        (info.width as usize, info.height as usize),
        (cols * w, rows * th)
    );
    let sw = cols * w;
    let robot_in_tile = |k: usize| {
        let (x0, y0) = ((k % cols) * w, (k / cols) * th);
        (y0..y0 + h)
            .flat_map(|y| (x0..x0 + w).map(move |x| (y * sw + x) * 3))
            .filter(|&i| robot_pixel(&img[i..i + 3]))
            .count()
    };
    let counts: Vec<usize> = (0..rows * cols).map(robot_in_tile).collect();
    // Five rendered tiles, the sixth cell blank (white is no robot: it saturates).
    assert!(counts[..5].iter().all(|&n| n > 100), "{counts:?}");
    assert!(
        img[(th * sw + 2 * w) * 3..]
            .chunks(3)
            .take(w)
            .all(|p| p == [255, 255, 255]),
        "the sixth cell is empty"
    );
}

#[test]
fn bad_input_gets_a_clear_error_and_leaves_no_file() {
    let log = log();
    let l = log.to_str().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.mp4");
    let o = out.to_str().unwrap();
    let fails = |args: &[&str], code: i32, says: &str| {
        let r = run(args);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(code), "{args:?}: {err}");
        assert!(
            err.contains(says),
            "{args:?}: {err:?} does not say {says:?}"
        );
    };
    fails(&["render", l, "-o", o, "--camera", "top"], 2, "--camera");
    fails(&["render", l, "-o", o, "--size", "640"], 2, "--size");
    fails(
        &["render", l, "-o", o, "--from", "100", "--to", "200"],
        1,
        "outside the log",
    );
    fails(
        &[
            "render",
            l,
            "-o",
            o,
            "--base",
            "truth",
            "--mjcf",
            "/nonexistent.xml",
        ],
        1,
        "/nonexistent.xml",
    );
    fails(
        &[
            "render",
            l,
            "-o",
            dir.path().join("x.avi").to_str().unwrap(),
        ],
        1,
        ".mp4 or .gif",
    );
    fails(&["render", l, "-o", o, "--size", "321x240"], 1, "even");
    // A log with joint states but no base pose, and one with neither.
    let no_base = dir.path().join("joints-only.mcap");
    synthetic(&no_base, true);
    fails(
        &["render", no_base.to_str().unwrap(), "-o", o],
        1,
        "no estimated base pose",
    );
    fails(
        &[
            "render",
            no_base.to_str().unwrap(),
            "-o",
            o,
            "--base",
            "truth",
        ],
        1,
        "no ground-truth base pose",
    );
    let empty = dir.path().join("empty.mcap");
    synthetic(&empty, false);
    fails(
        &["render", empty.to_str().unwrap(), "-o", o],
        1,
        "no joint states",
    );
    // Every failure above came before any output was opened: nothing was left behind.
    assert_eq!(files_in(dir.path()), ["empty.mcap", "joints-only.mcap"]);
}

#[test]
fn a_render_stopped_by_sigterm_leaves_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("long.mp4");
    let mut child = Command::new(EXE)
        .args([
            "render",
            log().to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Once its temporary file exists it is encoding (the whole log at 30 fps takes far longer).
    let t0 = std::time::Instant::now();
    while files_in(dir.path()).is_empty() {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no temporary file appeared"
        );
        assert!(
            child.try_wait().unwrap().is_none(),
            "exited before encoding"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(child.id() as i32),
        Signal::SIGTERM,
    )
    .unwrap();
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("interrupted"), "{err}");
    assert!(
        files_in(dir.path()).is_empty(),
        "{:?}",
        files_in(dir.path())
    );
}

/// A log written with the logger's own writer: joint states only, or nothing at all.
fn synthetic(path: &Path, joints: bool) {
    let mut w = artemis_log::LogWriter::create(
        path,
        &artemis_log::WriterOptions::default(),
        None,
        0,
        Default::default(),
    )
    .unwrap();
    if joints {
        for k in 1..=100u64 {
            let mut js = artemis_msgs::JointState::default();
            js.header.seq = k;
            js.header.stamp_ns = 1_000_000_000 + k * 1_000_000;
            js.robot_time_ns = k * 1_000_000;
            w.joint_state(&js).unwrap();
        }
    }
    let summary = w.summary();
    w.finish(&summary).unwrap();
}
