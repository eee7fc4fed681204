//! The command line (clap) and the three subcommands.

use std::path::PathBuf;
use std::time::Instant;

use artemis_model::*;
use serde_json::{Value, json};

/// Parses a comma-separated list of exactly `n` finite numbers for option `name`.
pub fn parse_vector(name: &str, text: &str, n: usize) -> Result<Vec<f64>, String> {
    let mut out = Vec::with_capacity(n);
    for (i, part) in text.split(',').enumerate() {
        let p = part.trim();
        let x: f64 = p
            .parse()
            .map_err(|_| format!("{name}: entry {i} `{p}` is not a number"))?;
        if !x.is_finite() {
            return Err(format!("{name}: entry {i} is not finite"));
        }
        out.push(x);
    }
    if out.len() != n {
        return Err(format!(
            "{name} takes {n} comma-separated numbers, got {}",
            out.len()
        ));
    }
    Ok(out)
}

/// The model inspection tool: prints JSON for scripts.
#[derive(clap::Parser, Debug)]
#[command(name = "artemis-model", version, args_override_self = true)]
pub struct Cli {
    /// Robot description (default: the repository's `models/artemis.urdf`).
    #[arg(long, value_name = "PATH", global = true)]
    urdf: Option<PathBuf>,
    /// Actuator table (default: the repository's `models/artemis-actuators.toml`).
    #[arg(long, value_name = "PATH", global = true)]
    actuators: Option<PathBuf>,
    #[command(subcommand)]
    command: Command,
}

#[derive(clap::Subcommand, Debug)]
enum Command {
    /// Joint names, total mass, armature, gear ratios, limits and frame names.
    Info,
    /// Centre of mass, mass matrix M, nonlinear effects h, inverse dynamics τ, frame poses and
    /// contact-frame Jacobians at one state.
    Dynamics {
        /// Configuration, nq comma-separated numbers: base position (m), base quaternion
        /// x y z w, joint angles (rad).
        #[arg(long, value_name = "Q", allow_hyphen_values = true)]
        q: String,
        /// Velocity, nv comma-separated numbers (base twist, joint rates in rad/s; default 0).
        #[arg(long, value_name = "V", allow_hyphen_values = true)]
        v: Option<String>,
        /// Acceleration, nv comma-separated numbers (default 0).
        #[arg(long, value_name = "A", allow_hyphen_values = true)]
        a: Option<String>,
    },
    /// Median ns per call of forward kinematics, Jacobians, RNEA and CRBA.
    Bench,
}

fn load(o: &Cli) -> Result<Model, String> {
    let dir = default_models_dir();
    let urdf = o.urdf.clone().unwrap_or_else(|| dir.join("artemis.urdf"));
    let act = o
        .actuators
        .clone()
        .unwrap_or_else(|| dir.join("artemis-actuators.toml"));
    Model::load(urdf, act).map_err(|e| e.to_string())
}

fn matrix_json(m: &artemis_model::nalgebra::DMatrix<f64>) -> Value {
    Value::Array(
        (0..m.nrows())
            .map(|r| json!((0..m.ncols()).map(|c| m[(r, c)]).collect::<Vec<_>>()))
            .collect(),
    )
}

/// Runs a parsed command line and returns the JSON to print.
pub fn run(o: &Cli) -> Result<Value, String> {
    match &o.command {
        Command::Info => Ok(info(&load(o)?)),
        Command::Dynamics { q, v, a } => {
            let m = load(o)?;
            let q = parse_vector("--q", q, m.nq)?;
            let quat_norm = q[3..7].iter().map(|x| x * x).sum::<f64>().sqrt();
            if (quat_norm - 1.0).abs() > 1e-6 {
                return Err(format!(
                    "--q: base quaternion (entries 3..7, x y z w) has norm {quat_norm}, expected 1"
                ));
            }
            let v = match v {
                Some(t) => parse_vector("--v", t, m.nv)?,
                None => vec![0.0; m.nv],
            };
            let a = match a {
                Some(t) => parse_vector("--a", t, m.nv)?,
                None => vec![0.0; m.nv],
            };
            Ok(dynamics(&m, &q, &v, &a))
        }
        Command::Bench => Ok(bench(&load(o)?)),
    }
}

fn info(m: &Model) -> Value {
    json!({
        "name": m.name,
        "nq": m.nq,
        "nv": m.nv,
        "joint_names": m.joint_names,
        "total_mass": m.total_mass,
        "armature": m.armature,
        "gear_ratios": m.gear_ratios,
        "lower_limits": m.lower_limits,
        "upper_limits": m.upper_limits,
        "effort_limits": m.effort_limits,
        "frame_names": m.frames.iter().map(|f| f.name.clone()).collect::<Vec<_>>(),
    })
}

fn dynamics(m: &Model, q: &[f64], v: &[f64], a: &[f64]) -> Value {
    let mut d = Data::new(m);
    let com = center_of_mass(m, &mut d, q);
    let mm = crba(m, &mut d, q).clone();
    let h = nonlinear_effects(m, &mut d, q, v).clone();
    let tau = rnea(m, &mut d, q, v, a).clone();
    frames_forward_kinematics(m, &mut d, q);
    let mut frames = serde_json::Map::new();
    for (i, f) in m.frames.iter().enumerate() {
        let o = d.o_mf[i];
        frames.insert(
            f.name.clone(),
            json!({"position": o.t.as_slice(), "quaternion": o.quaternion_xyzw()}),
        );
    }
    compute_joint_jacobians(m, &mut d, q);
    let mut jacobians = serde_json::Map::new();
    for (i, f) in m.frames.iter().enumerate() {
        if f.name.ends_with("_toe") || f.name.ends_with("_heel") || f.name.ends_with("_sole") {
            let j = frame_jacobian(m, &mut d, i, ReferenceFrame::LocalWorldAligned);
            jacobians.insert(f.name.clone(), matrix_json(j));
        }
    }
    json!({
        "com": com.as_slice(),
        "M": matrix_json(&mm),
        "h": h.as_slice(),
        "tau": tau.as_slice(),
        "frames": frames,
        "jacobians": jacobians,
    })
}

/// Median nanoseconds per call of `f`, over batches.
fn median_ns(mut f: impl FnMut()) -> f64 {
    for _ in 0..2000 {
        f();
    }
    let batch = 200;
    let mut samples: Vec<f64> = (0..101)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..batch {
                f();
            }
            t.elapsed().as_nanos() as f64 / batch as f64
        })
        .collect();
    samples.sort_by(f64::total_cmp);
    samples[samples.len() / 2]
}

fn bench(m: &Model) -> Value {
    let mut d = Data::new(m);
    let mut q = m.neutral();
    for (k, x) in q[7..].iter_mut().enumerate() {
        *x = 0.1 + 0.01 * k as f64;
    }
    let v: Vec<f64> = (0..m.nv).map(|i| 0.05 * (i as f64).sin()).collect();
    let a: Vec<f64> = (0..m.nv).map(|i| 0.1 * (i as f64).cos()).collect();
    let fk = median_ns(|| frames_forward_kinematics(m, &mut d, std::hint::black_box(&q)));
    let jac = median_ns(|| {
        compute_joint_jacobians(m, &mut d, std::hint::black_box(&q));
    });
    let rn = median_ns(|| {
        rnea(m, &mut d, std::hint::black_box(&q), &v, &a);
    });
    let cr = median_ns(|| {
        crba(m, &mut d, std::hint::black_box(&q));
    });
    json!({
        "fk_ns": fk,
        "jacobians_ns": jac,
        "rnea_ns": rn,
        "crba_ns": cr,
        "nq": m.nq,
        "nv": m.nv,
        "note": "median ns per call; build with --release for meaningful figures",
    })
}
