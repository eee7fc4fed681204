//! `artemis-controller`: the controller interface process (Section 3.1.3, Pseudocode 2).
//!
//! Wakes on every joint state (no busy wait), reads the newest IMU sample, safety status and
//! operator commands, runs one [`artemis_control::Controller`] tick and publishes the
//! `JointCommand` (tagged with the joint state's seq) and its `ControllerStatus` heartbeat.
//!
//! Threads (Section 3.1.3): this thread is the 1 kHz interface; estimation and the whole-body
//! controller ([`artemis_control::Planner`]) run at 500 Hz on a second thread. The hand-off is
//! a pair of one-slot channels (bounded, preallocated, lock-free on the fast path). In real
//! time the interface never waits: it uses the newest plan that has arrived, and a plan later
//! than its 2 ms period counts as a deadline miss. With `--lockstep` it waits for the plan of
//! its own tick, so a lockstep run is deterministic and `artemis-replay` reproduces it.
//!
//! Usage: `artemis-controller [--config config/controller.toml] [--lockstep] [--no-auto-stand]
//! [--export-qp FILE [--export-qp-every K] [--export-qp-max N]]
//! [--fault-nan-after-tick N] [--fault-garbage-after-tick N] [--fault-posture|--fault-velocity-step JOINT:TICK:RAD]
//! [--fault-oscillation JOINT:TICK:AMP:HZ]`
//!
//! `--export-qp FILE` writes every whole-body QP the planner solves (every K-th with
//! `--export-qp-every`, at most N with `--export-qp-max`) to FILE as JSON Lines
//! (`docs/QP-EXPORT.md`). The 500 Hz step only copies the problem's values into a
//! preallocated ring; a writer thread serialises and writes them (`artemis_wbc::export`). In
//! real time a record is dropped (and counted) when the ring is full; with `--lockstep` the
//! planner waits for a slot instead, so the export is complete. The count is printed at exit.
//! A command-line flag and not a config key: it is a per-run diagnostic whose files are large
//! (about 28 kB per QP, 0.5 GB for a 40 s run).
//!
//! `--fault-nan-after-tick N` is fault injection for tests: from joint-state tick N on, every
//! command carries a NaN feed-forward torque, as a broken controller would.
//! `--fault-garbage-after-tick N` fills every command's payload (references, gains, mode byte)
//! with pseudo-random bits from tick N on, keeping its header and source seq: a corrupted but
//! live controller (tools/fault-matrix). The other
//! `--fault-*` flags exercise the safety checks (tests/tests/safety_checks.rs): ramp
//! one joint into a self-colliding posture, step it (velocity spike) or oscillate it.

use std::process::ExitCode;
use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, sync_channel};
use std::time::{Duration, Instant};

use artemis_bus::{Bus, monotonic_ns};
use artemis_control::{
    Controller, ControllerConfig, JointCommandOut, Plan, PlanInput, Planner, inputs as rules,
};
use artemis_model::Model;
use artemis_msgs::{
    ControllerStatus, ImuSample, JointCommand, JointState, OperatorCommand, SafetyStatus,
};

/// The controller interface process: one controller tick per joint state (1 kHz), estimation
/// and the whole-body controller at 500 Hz on a second thread.
#[derive(clap::Parser, Debug)]
#[command(
    name = "artemis-controller",
    version,
    args_override_self = true,
    group(clap::ArgGroup::new("fault").multiple(false))
)]
struct Args {
    #[command(flatten)]
    bus: artemis_cli::BusArgs,
    // --rt-priority: the 1 kHz interface; --rt-thread planner=N: the 500 Hz planner.
    #[command(flatten)]
    rt: artemis_cli::RtArgs,
    /// Controller configuration (model, gains, FSM, WBC, operator limits).
    #[arg(long, value_name = "FILE", default_value = "config/controller.toml")]
    config: String,
    // --set KEY=VALUE: one key of the config replaced (e.g. `--set balance.auto=false`).
    #[command(flatten)]
    sets: artemis_cli::ConfigSets,
    /// Wait for the plan of each tick (deterministic; what the lockstep sim and replay need).
    #[arg(long)]
    lockstep: bool,
    /// Do not stand up on its own once safety is OK (overrides `auto_stand` of the config).
    #[arg(long, overrides_with = "auto_stand")]
    no_auto_stand: bool,
    /// Stand up on its own once safety is OK (overrides `auto_stand` of the config).
    #[arg(long, overrides_with = "no_auto_stand")]
    auto_stand: bool,
    /// Write every whole-body QP the planner solves to FILE as JSON Lines (docs/QP-EXPORT.md).
    #[arg(long, value_name = "FILE", help_heading = "QP export")]
    export_qp: Option<String>,
    /// With --export-qp: keep every K-th QP (the first is always kept).
    #[arg(long, value_name = "K", default_value_t = 1, requires = "export_qp",
          value_parser = clap::value_parser!(u64).range(1..), help_heading = "QP export", allow_negative_numbers = true)]
    export_qp_every: u64,
    /// With --export-qp: stop after N records [default: no limit].
    #[arg(long, value_name = "N", requires = "export_qp",
          value_parser = clap::value_parser!(u64).range(1..), help_heading = "QP export", allow_negative_numbers = true)]
    export_qp_max: Option<u64>,
    /// Test fault: from joint-state tick N on, every command carries a NaN feed-forward torque.
    #[arg(
        long,
        value_name = "N",
        help_heading = "Fault injection (tests)",
        allow_negative_numbers = true
    )]
    fault_nan_after_tick: Option<u64>,
    /// Test fault: from joint-state tick N on, every command's payload is pseudo-random bits.
    #[arg(
        long,
        value_name = "N",
        help_heading = "Fault injection (tests)",
        allow_negative_numbers = true
    )]
    fault_garbage_after_tick: Option<u64>,
    /// Test fault: from tick TICK, ramp JOINT's q_des to RAD (rad) at 1 rad/s.
    #[arg(long, value_name = "JOINT:TICK:RAD", group = "fault", value_parser = posture_fault,
          allow_hyphen_values = true, help_heading = "Fault injection (tests)")]
    fault_posture: Option<CommandFault>,
    /// Test fault: from tick TICK, add a step of RAD (rad) to JOINT's q_des (a velocity spike).
    #[arg(long, value_name = "JOINT:TICK:RAD", group = "fault", value_parser = step_fault,
          allow_hyphen_values = true, help_heading = "Fault injection (tests)")]
    fault_velocity_step: Option<CommandFault>,
    /// Test fault: from tick TICK, add AMP·sin(2π·HZ·t) (rad, Hz) to JOINT's q_des.
    #[arg(long, value_name = "JOINT:TICK:AMP:HZ", group = "fault", value_parser = oscillation_fault,
          allow_hyphen_values = true, help_heading = "Fault injection (tests)")]
    fault_oscillation: Option<CommandFault>,
}

impl Args {
    /// `Some(true)` / `Some(false)` if `--auto-stand` / `--no-auto-stand` was given last.
    fn auto_stand(&self) -> Option<bool> {
        if self.auto_stand {
            Some(true)
        } else if self.no_auto_stand {
            Some(false)
        } else {
            None
        }
    }

    /// The one command fault given, if any.
    fn fault(&self) -> Option<CommandFault> {
        self.fault_posture
            .or(self.fault_velocity_step)
            .or(self.fault_oscillation)
    }
}

/// Overwrites the payload of `cmd` (not its header or source seq) with xorshift bits seeded by
/// `seed`: deterministic garbage, different every tick.
fn fill_garbage(cmd: &mut JointCommand, seed: u64) {
    let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut next = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    for a in [
        &mut cmd.q_des,
        &mut cmd.dq_des,
        &mut cmd.tau_ff,
        &mut cmd.kp,
        &mut cmd.kd,
    ] {
        for v in a.iter_mut() {
            *v = f64::from_bits(next());
        }
    }
    cmd.mode = next() as u8;
}

/// Test-only command faults for the safety checks (`--fault-posture`,
/// `--fault-velocity-step`, `--fault-oscillation`).
#[derive(Debug, Clone, Copy)]
enum CommandFault {
    /// From `tick`, ramp joint `j`'s q_des to `rad` at 1 rad/s (e.g. a self-colliding posture).
    Posture { j: usize, tick: u64, rad: f64 },
    /// From `tick`, add a step of `rad` to joint `j`'s q_des (a velocity spike).
    Step { j: usize, tick: u64, rad: f64 },
    /// From `tick`, add `amp`·sin(2π·hz·t) to joint `j`'s q_des (and its rate to q̇_des).
    Oscillation {
        j: usize,
        tick: u64,
        amp: f64,
        hz: f64,
    },
}

/// `JOINT:TICK:` and the `n` finite numbers after it.
fn parse_fault(v: &str, n: usize, what: &str) -> Result<(usize, u64, Vec<f64>), String> {
    let f: Vec<&str> = v.split(':').collect();
    let bad = || format!("expected {what}");
    if f.len() != n + 2 {
        return Err(bad());
    }
    let j = artemis_msgs::JOINT_NAMES
        .iter()
        .position(|name| *name == f[0])
        .ok_or_else(|| format!("unknown joint {:?}", f[0]))?;
    let tick: u64 = f[1].parse().map_err(|_| bad())?;
    let nums = f[2..]
        .iter()
        .map(|x| {
            x.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(bad)
        })
        .collect::<Result<_, _>>()?;
    Ok((j, tick, nums))
}

fn posture_fault(v: &str) -> Result<CommandFault, String> {
    let (j, tick, x) = parse_fault(v, 1, "JOINT:TICK:RAD")?;
    Ok(CommandFault::Posture { j, tick, rad: x[0] })
}

fn step_fault(v: &str) -> Result<CommandFault, String> {
    let (j, tick, x) = parse_fault(v, 1, "JOINT:TICK:RAD")?;
    Ok(CommandFault::Step { j, tick, rad: x[0] })
}

fn oscillation_fault(v: &str) -> Result<CommandFault, String> {
    let (j, tick, x) = parse_fault(v, 2, "JOINT:TICK:AMP:HZ")?;
    Ok(CommandFault::Oscillation {
        j,
        tick,
        amp: x[0],
        hz: x[1],
    })
}

impl CommandFault {
    fn apply(&self, seq: u64, cmd: &mut JointCommand) {
        match *self {
            CommandFault::Posture { j, tick, rad } if seq >= tick => {
                let t = (seq - tick) as f64 * 1e-3;
                let from = cmd.q_des[j];
                let q = if rad > from {
                    (from + t).min(rad)
                } else {
                    (from - t).max(rad)
                };
                cmd.dq_des[j] = if q == rad { 0.0 } else { (rad - from).signum() };
                cmd.q_des[j] = q;
            }
            CommandFault::Step { j, tick, rad } if seq >= tick => cmd.q_des[j] += rad,
            CommandFault::Oscillation { j, tick, amp, hz } if seq >= tick => {
                let w = 2.0 * std::f64::consts::PI * hz;
                let t = (seq - tick) as f64 * 1e-3;
                cmd.q_des[j] += amp * (w * t).sin();
                cmd.dq_des[j] += amp * w * (w * t).cos();
            }
            _ => {}
        }
    }
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("artemis-controller: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> Result<(), String> {
    let args: Args = clap::Parser::parse();
    let mut rt = args.rt.start(&["planner"]);
    let fault = args.fault();
    let dir = std::path::Path::new(&args.config)
        .parent()
        .unwrap_or(std::path::Path::new("."))
        .to_path_buf();
    let mut config = args.sets.load(&args.config, |text, origin| {
        ControllerConfig::from_text(text, origin, &dir)
    })?;
    if let Some(auto) = args.auto_stand() {
        config.auto_stand = auto;
    }
    let model = Model::load(&config.urdf, &config.actuators).map_err(|e| e.to_string())?;
    let mut controller = Controller::new(model, config).map_err(|e| e.to_string())?;
    let mut planner = controller
        .take_planner()
        .ok_or("controller has no planner")?;
    let export = match &args.export_qp {
        Some(path) => {
            let options = artemis_wbc::export::ExportOptions {
                every: args.export_qp_every,
                max_records: args.export_qp_max.unwrap_or(u64::MAX),
                capacity: 256,
                blocking: args.lockstep,
            };
            let (e, writer) = artemis_wbc::export::QpExport::start(
                path.as_ref(),
                planner.qp(),
                &artemis_wbc::BLOCKS,
                options,
            )
            .map_err(|e| format!("--export-qp {path}: {e}"))?;
            planner.set_qp_export(e);
            Some((path.clone(), writer))
        }
        None => None,
    };
    let (plan_tx, plan_rx, planner_thread) = spawn_planner(planner)?;
    rt.main_thread("interface");
    rt.thread("planner", &planner_thread);
    rt.report("artemis-controller");

    let bus = Bus::open("artemis-controller", &args.bus.bus_config()).map_err(|e| e.to_string())?;
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let mut js_sub = bus.subscriber::<JointState>().map_err(|x| err(&x))?;
    let mut imu_sub = bus.subscriber::<ImuSample>().map_err(|x| err(&x))?;
    let mut safety_sub = bus.subscriber::<SafetyStatus>().map_err(|x| err(&x))?;
    // Operator set-points from one source (the supervisor's stream) at a time.
    let mut op_sub = bus
        .subscriber::<OperatorCommand>()
        .map_err(|x| err(&x))?
        .single_publisher(artemis_bus::OPERATOR_HANDOVER);
    let mut cmd_pub = bus.publisher::<JointCommand>().map_err(|x| err(&x))?;
    let mut status_pub = bus.publisher::<ControllerStatus>().map_err(|x| err(&x))?;
    let wakeup = bus.wakeup::<JointState>().map_err(|x| err(&x))?;
    eprintln!(
        "artemis-controller: {} loaded, state {:?}",
        args.config,
        controller.state()
    );

    let started_ns = monotonic_ns();
    let mut base_quat = [0.0, 0.0, 0.0, 1.0];
    let mut imu_last: Option<ImuSample> = None;
    let mut safety: Option<SafetyStatus> = None;
    let mut held_safety: Option<SafetyStatus> = None;
    let mut held_ops: Vec<OperatorCommand> = Vec::with_capacity(16);
    let mut cmd = JointCommand::default();
    let mut status = ControllerStatus::default();
    let mut out = JointCommandOut::default();
    let (mut tick_max_ns, mut overruns) = (0u64, 0u64);
    let mut last_state = controller.state();
    let mut wait_errors = 0u64;
    loop {
        // Only SIGINT/SIGTERM end the loop. Any other signal (SIGCONT after a SIGSTOP, …)
        // interrupts the wait; a controller that died of it would trip safety for nothing.
        let woke = wakeup.wait_timeout(Duration::from_millis(100));
        if bus.termination_requested() {
            break;
        }
        if let Err(e) = woke {
            wait_errors += 1;
            if wait_errors <= 10 {
                eprintln!("artemis-controller: wake-up wait: {e}");
            }
        }
        // Newest joint state only: in real time a late tick is skipped, not queued.
        let Ok(Some(js)) = js_sub.latest() else {
            continue;
        };
        let t_start = Instant::now();
        if let Ok(Some(imu)) = imu_sub.latest()
            && imu.quat.iter().all(|x| x.is_finite())
        {
            base_quat = imu.quat;
            imu_last = Some(imu);
        }
        // Safety: the newest status of an earlier tick. In lockstep status k − 1 is always out
        // before joint state k (the sim waits for it) while status k races with this read, so
        // only earlier ticks make the input the same in every run and in `artemis-replay`.
        // (In real time this costs at most one tick of staleness.)
        // The rules are `artemis_control::inputs` (shared with artemis-replay); what races
        // with this read (safety status k, a command stamped after joint state k) is held for
        // the next tick.
        let k = js.header.seq;
        if let Some(s) = held_safety.take_if(|s| rules::safety_usable(s.tick, k)) {
            safety = Some(s);
        }
        while let Ok(Some(s)) = safety_sub.receive() {
            if rules::safety_usable(s.tick, k) {
                safety = Some(s);
            } else {
                held_safety = Some(s);
            }
        }
        while let Ok(Some(op)) = op_sub.receive() {
            if rules::operator_before_start(op.header.stamp_ns, started_ns) {
                continue;
            }
            if held_ops.len() == held_ops.capacity() {
                held_ops.remove(0);
            }
            held_ops.push(op);
        }
        let due = held_ops
            .iter()
            .take_while(|op| {
                rules::operator_due(op.header.stamp_ns, js.header.stamp_ns, started_ns)
                    == Some(true)
            })
            .count();
        let mut tick_op = rules::TickOperator::default();
        for op in held_ops.drain(..due) {
            if let Err(e) = tick_op.apply(&op) {
                eprintln!(
                    "artemis-controller: ignoring the mode of operator command {}: {e}",
                    op.header.seq
                );
            }
        }
        let inputs =
            rules::tick_inputs(&js, imu_last.as_ref(), base_quat, safety.as_ref(), tick_op);
        if let Some(pi) = controller.begin(&inputs) {
            // A plan still unclaimed in the slot means the planner is behind: this step is
            // dropped and counted, the interface goes on with the newest plan it has.
            if plan_tx.try_send(pi).is_err() {
                controller.plan_dropped();
            } else if args.lockstep {
                match plan_rx.recv() {
                    Ok(p) => controller.accept(p),
                    Err(_) => return Err("planner thread died".into()),
                }
            }
        }
        loop {
            match plan_rx.try_recv() {
                Ok(p) => controller.accept(p),
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => return Err("planner thread died".into()),
            }
        }
        let state = controller.finish(&inputs, &mut out);
        cmd.source_seq = js.header.seq;
        cmd.q_des = out.q_des;
        cmd.dq_des = out.dq_des;
        cmd.tau_ff = out.tau_ff;
        cmd.kp = out.kp;
        cmd.kd = out.kd;
        cmd.set_mode(out.mode);
        if args
            .fault_nan_after_tick
            .is_some_and(|n| js.header.seq >= n)
        {
            cmd.tau_ff[0] = f64::NAN;
        }
        if args
            .fault_garbage_after_tick
            .is_some_and(|n| js.header.seq >= n)
        {
            fill_garbage(&mut cmd, js.header.seq);
        }
        if let Some(f) = &fault
            && out.mode == artemis_msgs::CommandMode::Command
        {
            f.apply(js.header.seq, &mut cmd);
        }
        if let Err(e) = cmd_pub.publish(&cmd) {
            eprintln!("artemis-controller: {e}");
        }
        let elapsed = t_start.elapsed().as_nanos() as u64;
        tick_max_ns = tick_max_ns.max(elapsed);
        if elapsed > 1_000_000 {
            overruns += 1;
        }
        status.tick = js.header.seq;
        status.tick_time_ns = elapsed;
        status.tick_time_max_ns = tick_max_ns;
        status.overruns = overruns;
        status.base_quat = base_quat;
        if let Some(e) = controller.estimate() {
            status.base_position = e.base_position;
            status.base_quat = e.base_quat;
            status.base_lin_vel = e.base_lin_vel;
            status.base_ang_vel = e.base_ang_vel;
            status.contact = e.contact.foot_contact.map(u8::from);
        }
        fill_wbc_status(&controller, &mut status);
        status.set_state(state);
        let _ = status_pub.publish(&status);
        if state != last_state {
            eprintln!(
                "artemis-controller: {:?} -> {:?} at tick {}",
                last_state, state, js.header.seq
            );
            last_state = state;
        }
    }
    eprintln!("artemis-controller: stopping");
    // Closing the planner's input ends its thread, which drops the export's planner half; the
    // writer then drains the ring and closes the file.
    drop(plan_tx);
    drop(plan_rx);
    let _ = planner_thread.join();
    if let Some((path, writer)) = export {
        match writer.finish() {
            Ok(s) => eprintln!(
                "artemis-controller: exported {} QPs to {path} ({} dropped: the writer fell behind)",
                s.written, s.dropped
            ),
            Err(e) => return Err(format!("--export-qp {path}: {e}")),
        }
    }
    Ok(())
}

type PlannerThread = (
    SyncSender<PlanInput>,
    Receiver<Plan>,
    std::thread::JoinHandle<()>,
);

/// Starts the 500 Hz planner thread: one-slot channels each way.
fn spawn_planner(mut planner: Planner) -> Result<PlannerThread, String> {
    let (in_tx, in_rx) = sync_channel::<PlanInput>(1);
    let (out_tx, out_rx) = sync_channel::<Plan>(1);
    let handle = std::thread::Builder::new()
        .name("planner".into())
        .spawn(move || {
            while let Ok(pi) = in_rx.recv() {
                let plan = planner.step(&pi);
                // The interface drains this slot every tick; if it has gone, so do we.
                if out_tx.send(plan).is_err() {
                    break;
                }
            }
        })
        .map_err(|e| format!("cannot start the planner thread: {e}"))?;
    Ok((in_tx, out_rx, handle))
}

/// The WBC, set-point and plan fields of the status.
fn fill_wbc_status(c: &Controller, status: &mut ControllerStatus) {
    let sp = c.setpoint();
    status.setpoint_velocity = sp.velocity;
    status.setpoint_rpy = sp.rpy;
    status.setpoint_com_height = sp.com_height.unwrap_or(0.0);
    status.setpoint_lift_off = sp.lift_off_percentage;
    status.clamped = c.clamped_fields();
    status.refused_request = c.refused().map_or(0, |r| r.as_u8());
    let st = c.stats();
    status.wbc_solves = st.solves;
    status.wbc_fallbacks = st.fallbacks;
    status.wbc_fallback_active = u8::from(st.fallback_active);
    status.wbc_solve_time_max_ns = (st.solve_time_max * 1e9) as u64;
    status.wbc_deadline_misses = st.deadline_misses;
    status.plan_time_ns = c.plan().map_or(0, |p| (p.step_time * 1e9) as u64);
    match c.plan().and_then(|p| p.walk) {
        Some(w) => {
            status.walk_velocity = w.velocity;
            status.gait_lift_off = w.lift_off_percentage;
            status.gait_swing_time = w.swing_time;
            status.footstep = w.footstep.unwrap_or([0.0; 3]);
            status.swing_phase = w.swing_phase.map(|s| s.unwrap_or(-1.0));
            status.walk_phase = w.phase as u8;
            status.desired_contact = w.desired_contact.map(u8::from);
            status.gait_running_set = u8::from(w.running_set);
        }
        None => {
            status.walk_velocity = [0.0; 3];
            status.gait_lift_off = 0.0;
            status.gait_swing_time = 0.0;
            status.footstep = [0.0; 3];
            status.swing_phase = [-1.0; 2];
            status.walk_phase = 0;
            status.desired_contact = [0; 2];
            status.gait_running_set = 0;
        }
    }
    match c.plan().and_then(|p| p.wbc) {
        Some(w) => {
            status.wbc_solve_time_ns = (w.solve_time * 1e9) as u64;
            status.wbc_iterations = w.iterations;
            status.com_position = w.com;
            status.com_target = w.com_target;
        }
        None => {
            status.wbc_solve_time_ns = 0;
            status.wbc_iterations = 0;
            status.com_position = [0.0; 3];
            status.com_target = [0.0; 3];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bits(a: &[f64]) -> Vec<u64> {
        a.iter().map(|v| v.to_bits()).collect()
    }

    #[test]
    fn garbage_replaces_the_payload_every_tick_and_keeps_header_and_source_seq() {
        let mut a = JointCommand::default();
        a.header.seq = 7;
        a.source_seq = 42;
        let mut b = a;
        fill_garbage(&mut a, 1000);
        fill_garbage(&mut b, 1001);
        assert_eq!((a.header.seq, a.source_seq), (7, 42));
        let zero = bits(&[0.0; artemis_msgs::N_JOINTS]);
        for (x, y) in [(&a.q_des, &b.q_des), (&a.kp, &b.kp), (&a.kd, &b.kd)] {
            assert_ne!(bits(x), zero);
            assert_ne!(bits(x), bits(y), "the same garbage on two ticks");
        }
        let mut c = JointCommand::default();
        fill_garbage(&mut c, 1000);
        assert_eq!(bits(&c.tau_ff), bits(&a.tau_ff), "not deterministic");
    }
}
