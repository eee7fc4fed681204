//! Cost of one sim physics step (`MujocoSim::step`: drive law, MuJoCo step, sensors) on
//! `models/artemis.xml`, with and without robot self-collision, standing under joint PD and
//! collapsing under HALT_DAMPING (docs/BENCHMARKS.md).
//!
//! `cargo run --release -p artemis-sim --example step_cost [-- --rounds N]`
use std::time::Instant;

use clap::Parser;

use artemis_msgs::{CommandMode, JointCommand, N_JOINTS};
use artemis_sim::MujocoSim;
use artemis_sim::drive::{DriveModel, DriveTargets};

fn sim(self_collision: bool) -> MujocoSim {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/artemis.xml");
    let mut s = MujocoSim::load(&p).expect("models/artemis.xml");
    s.reset_to_keyframe("stand").expect("stand keyframe");
    s.set_self_collision(self_collision);
    s
}

/// Per-step wall times, ns, over `steps` steps of `targets(sim)`.
fn run(self_collision: bool, steps: usize, stand: bool) -> Vec<u64> {
    let mut s = sim(self_collision);
    let (tau_min, tau_max) = s.torque_limits();
    let drive = DriveModel {
        tau_min,
        tau_max,
        damping_kd: 20.0,
    };
    let mut t = DriveTargets::default();
    let (mut q, mut dq) = ([0.0; N_JOINTS], [0.0; N_JOINTS]);
    s.joints(&mut q, &mut dq);
    let mut cmd = JointCommand::default();
    cmd.set_mode(CommandMode::Command);
    cmd.q_des = q;
    cmd.kp = [1500.0; N_JOINTS];
    cmd.kd = [30.0; N_JOINTS];
    if stand {
        drive.targets(CommandMode::Command, &cmd, &mut t);
    } else {
        drive.damping_targets(&mut t);
    }
    let mut times = Vec::with_capacity(steps);
    for _ in 0..steps {
        let t0 = Instant::now();
        s.step(&t);
        times.push(t0.elapsed().as_nanos() as u64);
    }
    times
}

fn stats(mut v: Vec<u64>) -> (f64, f64, f64) {
    v.sort_unstable();
    let mean = v.iter().sum::<u64>() as f64 / v.len() as f64;
    let p = |f: f64| v[((v.len() - 1) as f64 * f) as usize] as f64;
    (p(0.5) / 1e3, mean / 1e3, p(0.99) / 1e3)
}

/// Sim step cost with and without self-collision.
#[derive(Parser)]
struct Args {
    /// Rounds per scenario; the best round is reported (the machine is shared).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..))]
    rounds: u32,
}

fn main() {
    let rounds = Args::parse().rounds;
    println!("scenario (steps)            self-collision  median µs  mean µs  p99 µs");
    for (name, stand, steps) in [
        ("standing, joint PD", true, 5000),
        ("damped collapse", false, 10_000),
    ] {
        for sc in [false, true] {
            // Best round of `rounds` (the machine is shared): the median of all steps.
            let mut best: Option<(f64, f64, f64)> = None;
            for _ in 0..rounds {
                let r = stats(run(sc, steps, stand));
                if best.is_none_or(|b| r.1 < b.1) {
                    best = Some(r);
                }
            }
            let (med, mean, p99) = best.unwrap_or_default();
            println!(
                "{name:<20} ({steps:>5})  {:<14}  {med:>9.1}  {mean:>7.1}  {p99:>6.1}",
                if sc { "on" } else { "off" }
            );
        }
    }
}
