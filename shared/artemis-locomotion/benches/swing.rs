//! Swing-trajectory re-solve time (Eqs. 3.42–3.44, both clarabel QPs of one step):
//! `cargo bench -p artemis-locomotion --bench swing`. A 0.45 s swing re-solved every 2 ms toward
//! a footstep that moves every step, as in WALK; prints median, p99 and max.

use std::time::Instant;

use artemis_locomotion::swing::{SwingConfig, SwingTrajectory};

fn main() {
    let mut s = SwingTrajectory::new(SwingConfig::default());
    let mut ns = Vec::new();
    let mut solver_ns = Vec::new();
    for swing in 0..400 {
        let t0 = swing as f64 * 0.45;
        s.start(t0, 0.45, [0.0, 0.1, 0.0], 0.0);
        let mut t = t0;
        while t < t0 + 0.45 - 0.05 {
            let target = [0.2 + 0.1 * (t - t0), 0.1 + 0.02 * (swing % 3) as f64, 0.0];
            let a = Instant::now();
            s.update(t, target, 0.1).expect("swing QP");
            ns.push(a.elapsed().as_nanos() as u64);
            solver_ns.push((s.last_solve_time * 1e9) as u64);
            t += 0.002;
        }
    }
    for (name, mut v) in [
        ("update (both QPs, assembly)", ns),
        ("clarabel solve (both)", solver_ns),
    ] {
        v.sort_unstable();
        let q = |f: f64| v[((v.len() - 1) as f64 * f) as usize] as f64 / 1000.0;
        println!(
            "{name:<30} n={:>6}  median {:>7.1} us  p99 {:>7.1} us  max {:>8.1} us",
            v.len(),
            q(0.5),
            q(0.99),
            q(1.0)
        );
    }
}
