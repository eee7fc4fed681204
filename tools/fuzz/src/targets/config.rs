//! The TOML loaders, one target each: the text a process reads at start-up goes through the
//! same parse-and-validate function the process calls.
//!
//! Seeds are the repository's own files (`config/`, `config/launch/`, `config/scenes/`,
//! `models/`); every TOML file of the repository is also spliced from, so keys and tables of
//! one file turn up in another. Mutations are text-aware: numbers become edge values (`nan`,
//! `inf`, `1e309`, `2^64`, …), tokens like `[[process]]`, `=`, quotes and brackets are
//! inserted.
//!
//! Properties: an error's message is non-empty and names the file it came from; an accepted
//! configuration holds no NaN (a NaN threshold or gain makes every comparison false, so a check
//! would never trip), and passes the loader's own checks where it has them.

use std::path::{Path, PathBuf};

use artemis_control::ControllerConfig;
use artemis_joints::N_JOINTS;

use crate::Target;
use crate::mutate::{Dictionary, mutate};
use crate::rng::Rng;

const MAX_INPUT: usize = 32 * 1024;

type Check = Box<dyn Fn(&str, &str) -> Result<(), String>>;

/// One loader.
pub struct TomlTarget {
    name: &'static str,
    describe: &'static str,
    seeds: Vec<Vec<u8>>,
    corpus: Vec<Vec<u8>>,
    check: Check,
}

const TOKENS: &[&[u8]] = &[
    b"[[process]]\n",
    b"[[random_boxes]]\n",
    b"[[box]]\n",
    b"[[slope]]\n",
    b"[[joint]]\n",
    b"[[contact_sensor]]\n",
    b"[[actuator]]\n",
    b"[defaults]\n",
    b"[lockstep]\n",
    b"[behaviour.walking]\n",
    b"[a.b.c]\n",
    b" = ",
    b"=",
    b"\"",
    b"'",
    b"'''",
    b"\"\"\"",
    b"[",
    b"]",
    b"{",
    b"}",
    b",",
    b".",
    b"#",
    b"\n",
    b"\\u0000",
    b"\\",
    b"count = 1000000000\n",
    b"count = 100000\n",
    b"seed = -1\n",
    b"x = nan\n",
];

fn read_dir_toml(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    v.retain(|p| p.extension().is_some_and(|e| e == "toml"));
    v.sort();
    v
}

/// The NaN property: the accepted value's debug form names no NaN.
fn no_nan(origin: &str, debug: String) -> Result<(), String> {
    match debug.find("NaN") {
        Some(i) => {
            let from = i.saturating_sub(80);
            let ctx: String = debug[from..(i + 3).min(debug.len())].chars().collect();
            Err(format!("{origin}: accepted a NaN value (…{ctx})"))
        }
        None => Ok(()),
    }
}

/// The error property: a message that names the file.
fn names_origin(origin: &str, e: impl std::fmt::Display) -> Result<(), String> {
    let m = e.to_string();
    if m.trim().is_empty() || !m.contains(origin) {
        return Err(format!("error does not name {origin}: {m:?}"));
    }
    Ok(())
}

fn check_controller(text: &str, origin: &str) -> Result<(), String> {
    match ControllerConfig::parse(text, origin) {
        Err(e) => names_origin(origin, e),
        Ok(c) => {
            c.operator
                .validate()
                .map_err(|m| format!("accepted [operator] fails its own check: {m}"))?;
            for (k, x) in c.stand_posture.iter().enumerate() {
                if !x.is_finite() {
                    return Err(format!("stand posture of joint {k} is {x}"));
                }
            }
            for gains in [
                &c.kp,
                &c.kd,
                &c.balance.kp,
                &c.balance.kd,
                &c.walk.kp,
                &c.walk.kd,
            ] {
                if gains.iter().any(|g| !(g.is_finite() && *g >= 0.0)) {
                    return Err(format!("accepted gains {gains:?}"));
                }
            }
            no_nan(origin, format!("{c:?}"))
        }
    }
}

fn check_wbc(base: &ControllerConfig, text: &str, origin: &str) -> Result<(), String> {
    let mut c = base.clone();
    match c.apply_wbc(text, origin) {
        Err(e) => names_origin(origin, e),
        Ok(()) => {
            for (what, p) in [
                ("balance", &c.balance.wbc),
                ("walk", &c.walk.wbc),
                ("run", &c.run.wbc),
            ] {
                p.validate()
                    .map_err(|m| format!("accepted [{what}] fails its own check: {m}"))?;
            }
            no_nan(
                origin,
                format!(
                    "{:?} {:?} {:?} {:?}",
                    c.balance.wbc, c.walk.wbc, c.run.wbc, c.balance.solver
                ),
            )
        }
    }
}

fn check_safety(text: &str, origin: &str) -> Result<(), String> {
    for lockstep in [false, true] {
        match artemis_safety::SafetyConfig::from_toml_str(text, origin, lockstep) {
            Err(e) => names_origin(origin, e)?,
            Ok(c) => no_nan(origin, format!("{c:?}"))?,
        }
    }
    Ok(())
}

fn check_estimation(text: &str, origin: &str) -> Result<(), String> {
    match artemis_estimation::EstimationConfig::from_toml(text, origin) {
        Err(e) => names_origin(origin, e),
        Ok(c) => {
            let n = c.contact.normal;
            let norm = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            if norm.is_nan() || (norm - 1.0).abs() >= 1e-9 {
                return Err(format!(
                    "accepted contact normal {n:?} is not a unit vector after normalisation"
                ));
            }
            no_nan(origin, format!("{c:?}"))
        }
    }
}

fn check_sim(text: &str, origin: &str) -> Result<(), String> {
    match artemis_sim::config::SimConfig::parse(text, origin) {
        Err(e) => names_origin(origin, e),
        Ok(c) => {
            c.validate(origin)
                .map_err(|e| format!("accepted config fails its own validate: {e}"))?;
            no_nan(origin, format!("{c:?}"))
        }
    }
}

fn check_hw(text: &str, origin: &str) -> Result<(), String> {
    match artemis_hw::config::HwConfig::parse(text, origin) {
        Err(e) => names_origin(origin, e),
        Ok(c) => {
            if c.joints.len() != N_JOINTS || c.joints.iter().enumerate().any(|(i, j)| j.index != i)
            {
                return Err(format!(
                    "accepted a joint map of {} joints out of order",
                    c.joints.len()
                ));
            }
            for (i, a) in c.joints.iter().enumerate() {
                if c.joints[..i]
                    .iter()
                    .any(|b| b.chain == a.chain && b.id == a.id)
                {
                    return Err(format!("accepted ID {} twice on one chain", a.id));
                }
            }
            no_nan(origin, format!("{c:?}"))
        }
    }
}

fn check_profile(text: &str, origin: &str) -> Result<(), String> {
    match artemis_supervisor::profile::Profile::from_toml_str(text, origin) {
        Err(e) => names_origin(origin, e),
        Ok(p) => {
            if p.processes.is_empty() {
                return Err("accepted a profile without processes".into());
            }
            for (i, s) in p.processes.iter().enumerate() {
                if s.command.is_empty() || s.command[0].is_empty() {
                    return Err(format!("accepted process {:?} without a program", s.name));
                }
                if p.processes[..i].iter().any(|o| o.name == s.name) {
                    return Err(format!("accepted process name {:?} twice", s.name));
                }
            }
            no_nan(origin, format!("{p:?}"))
        }
    }
}

fn check_scene(text: &str, origin: &str) -> Result<(), String> {
    match artemis_sim::scene::Scene::parse(text, "fuzz", origin) {
        Err(e) => names_origin(origin, e),
        Ok(s) => {
            for g in &s.geoms {
                let finite = g
                    .pos
                    .iter()
                    .chain(&g.half_size)
                    .chain(&g.quat)
                    .all(|x| x.is_finite());
                let n2: f64 = g.quat.iter().map(|x| x * x).sum();
                if !finite || g.half_size.iter().any(|&h| h <= 0.0) || (n2 - 1.0).abs() > 1e-6 {
                    return Err(format!("accepted geom {g:?}"));
                }
            }
            Ok(())
        }
    }
}

fn check_actuators(text: &str, origin: &str) -> Result<(), String> {
    match artemis_model::parse_actuators(text, origin) {
        Err(e) => names_origin(origin, e),
        Ok(a) => no_nan(origin, format!("{a:?}")),
    }
}

/// Every TOML target.
pub fn targets(root: &Path) -> Result<Vec<TomlTarget>, String> {
    let read = |p: &Path| std::fs::read(p).map_err(|e| format!("{}: {e}", p.display()));
    let mut all_files = read_dir_toml(&root.join("config"));
    all_files.extend(read_dir_toml(&root.join("config/launch")));
    all_files.extend(read_dir_toml(&root.join("config/scenes")));
    all_files.extend(read_dir_toml(&root.join("models")));
    let corpus: Vec<Vec<u8>> = all_files
        .iter()
        .map(|p| read(p))
        .collect::<Result<_, _>>()?;
    let one = |rel: &str| -> Result<Vec<Vec<u8>>, String> { Ok(vec![read(&root.join(rel))?]) };
    let many = |rel: &str| -> Result<Vec<Vec<u8>>, String> {
        let v: Vec<Vec<u8>> = read_dir_toml(&root.join(rel))
            .iter()
            .map(|p| read(p))
            .collect::<Result<_, _>>()?;
        if v.is_empty() {
            return Err(format!("no seeds in {rel}"));
        }
        Ok(v)
    };
    let base = ControllerConfig::parse(
        &String::from_utf8_lossy(&read(&root.join("config/controller.toml"))?),
        "config/controller.toml",
    )
    .map_err(|e| e.to_string())?;
    let t = |name, describe, seeds, check| TomlTarget {
        name,
        describe,
        seeds,
        corpus: corpus.clone(),
        check,
    };
    Ok(vec![
        t(
            "controller-toml",
            "config/controller.toml through ControllerConfig::parse",
            one("config/controller.toml")?,
            Box::new(check_controller) as Check,
        ),
        t(
            "wbc-toml",
            "config/wbc.toml through ControllerConfig::apply_wbc (the balance.wbc file)",
            one("config/wbc.toml")?,
            Box::new(move |t: &str, o: &str| check_wbc(&base, t, o)),
        ),
        t(
            "safety-toml",
            "config/safety.toml through SafetyConfig::from_toml_str, real time and lockstep",
            one("config/safety.toml")?,
            Box::new(check_safety),
        ),
        t(
            "estimation-toml",
            "config/estimation.toml through EstimationConfig::from_toml",
            one("config/estimation.toml")?,
            Box::new(check_estimation),
        ),
        t(
            "sim-toml",
            "config/sim.toml through SimConfig::parse",
            one("config/sim.toml")?,
            Box::new(check_sim),
        ),
        t(
            "hw-toml",
            "config/hw.toml through HwConfig::parse",
            one("config/hw.toml")?,
            Box::new(check_hw),
        ),
        t(
            "launch-toml",
            "config/launch/*.toml through the supervisor's Profile::from_toml_str",
            many("config/launch")?,
            Box::new(check_profile),
        ),
        t(
            "scene-toml",
            "config/scenes/*.toml through Scene::parse (geoms generated)",
            many("config/scenes")?,
            Box::new(check_scene),
        ),
        t(
            "actuators-toml",
            "models/artemis-actuators.toml through artemis_model::parse_actuators",
            one("models/artemis-actuators.toml")?,
            Box::new(check_actuators),
        ),
    ])
}

impl Target for TomlTarget {
    fn name(&self) -> &'static str {
        self.name
    }

    fn describe(&self) -> &'static str {
        self.describe
    }

    fn generate(&mut self, rng: &mut Rng, out: &mut Vec<u8>) {
        let seed = rng.pick(&self.seeds);
        out.extend_from_slice(seed);
        let dict = Dictionary {
            tokens: TOKENS,
            text: true,
        };
        mutate(out, &self.corpus, &dict, rng, MAX_INPUT);
    }

    fn run(&mut self, input: &[u8]) -> Result<(), String> {
        // The processes read text with read_to_string, which refuses invalid UTF-8 before any
        // parser runs; lossy decoding keeps such inputs useful.
        let text = String::from_utf8_lossy(input);
        (self.check)(&text, &format!("fuzz/{}.toml", self.name))
    }
}
