//! A tiny peer for integration tests and debugging.
//!
//! ```text
//! artemis-bus-probe [--bus-prefix P] [--skew-layout] [--latency] [--rt-priority N] sub SERVICE [--count N]
//! artemis-bus-probe [--bus-prefix P] [--skew-layout] pub SERVICE [--count N]
//! artemis-bus-probe [--bus-prefix P] push BODY FX FY FZ DURATION
//! ```
//! - `sub`: subscribes to SERVICE and prints one line per sample (seq, stamp) until N arrive.
//!   With `--latency` it prints nothing per sample and, at the end, the one-way latency
//!   (receive time − header `stamp_ns`, both `CLOCK_MONOTONIC`) median, p99 and max, woken by
//!   the service's event (the way the controller waits).
//! - `pub`: publishes N zeroed samples at 1 kHz.
//! - `--skew-layout`: advertises a layout hash different from this build's, i.e. behaves like a
//!   peer built with a different message layout. Peers must refuse it (exit code 2 here when
//!   *we* are refused, with the error on stderr).
//! - `push` sends one `SimPush`: force (FX, FY, FZ) N in the world frame at the centre of mass
//!   of MJCF body BODY for DURATION s of sim time (e.g. `push body 40 0 0 0.15`). It is checked
//!   against the contract's limits first (a usage error, exit 2, naming the value); the sim
//!   checks the body name.
//!
//! SERVICE is the last path component of a contract service (`joint_state`, `joint_command`,
//! `safety_status`, `imu`, `controller_status`, `operator_command`, `sim_ground_truth`, `sim_push`).
//! Options are clap's (order-free, `--help` exits 0, a usage error exits 2); the global ones
//! may come before or after the subcommand.
use std::process::ExitCode;
use std::time::Duration;

use artemis_bus::Bus;
use artemis_msgs::*;

/// Services `sub` and `pub` take.
const SERVICES: [&str; 8] = [
    "joint_state",
    "joint_command",
    "safety_status",
    "imu",
    "controller_status",
    "operator_command",
    "sim_ground_truth",
    "sim_push",
];

/// A tiny bus peer for tests and debugging: subscribe, publish, skew a layout, measure
/// latency, send a sim push.
#[derive(clap::Parser, Debug)]
#[command(name = "artemis-bus-probe", version, args_override_self = true)]
struct Args {
    #[command(flatten)]
    bus: artemis_cli::BusArgs,
    /// Advertise a layout hash other than this build's (a peer built from another layout).
    #[arg(long, global = true)]
    skew_layout: bool,
    /// `sub`: print only the one-way latency summary at the end.
    #[arg(long, global = true)]
    latency: bool,
    // --rt-*: the probe's only thread (latency measurements).
    #[command(flatten)]
    rt: artemis_cli::RtArgs,
    #[command(subcommand)]
    mode: Mode,
}

#[derive(clap::Subcommand, Debug)]
enum Mode {
    /// Subscribe to SERVICE and print each sample's seq and stamp (or, with --latency, a summary).
    Sub {
        /// Service name (last path component).
        #[arg(value_parser = clap::builder::PossibleValuesParser::new(SERVICES))]
        service: String,
        /// Stop after N samples.
        #[arg(
            long,
            value_name = "N",
            default_value_t = 1,
            allow_negative_numbers = true
        )]
        count: u64,
    },
    /// Publish N zeroed samples on SERVICE at 1 kHz.
    Pub {
        /// Service name (last path component).
        #[arg(value_parser = clap::builder::PossibleValuesParser::new(SERVICES))]
        service: String,
        /// How many samples.
        #[arg(
            long,
            value_name = "N",
            default_value_t = 1,
            allow_negative_numbers = true
        )]
        count: u64,
    },
    /// Send one SimPush: force (FX, FY, FZ) N at BODY's centre of mass for DURATION s.
    #[command(allow_negative_numbers = true)]
    Push {
        /// MJCF body name (at most 31 bytes).
        body: String,
        /// Force x, N (world frame).
        fx: f64,
        /// Force y, N.
        fy: f64,
        /// Force z, N.
        fz: f64,
        /// Duration of sim time, s.
        duration: f64,
    },
}

/// What `run` needs of the options.
struct Opts {
    skew: bool,
    publish: bool,
    count: u64,
    latency: bool,
}

fn run<M: Message + Default>(bus: &Bus, a: &Opts) -> Result<(), String> {
    let layout = if a.skew {
        M::LAYOUT.with_hash(!M::LAYOUT.hash())
    } else {
        M::LAYOUT
    };
    if a.publish {
        let mut p = bus
            .publisher_with_layout::<M>(layout)
            .map_err(|e| e.to_string())?;
        println!("connected {} layout {layout}", M::SERVICE);
        for _ in 0..a.count {
            p.publish(&M::default()).map_err(|e| e.to_string())?;
            if !bus.sleep(Duration::from_millis(1)) {
                break;
            }
        }
    } else {
        let mut s = bus
            .subscriber_with_layout::<M>(layout)
            .map_err(|e| e.to_string())?;
        let w = bus.wakeup::<M>().map_err(|e| e.to_string())?;
        println!("connected {} layout {layout}", M::SERVICE);
        let mut n = 0;
        let mut lat = Vec::with_capacity(a.count as usize);
        let mut last_seq = 0;
        let mut gaps = 0;
        let mut last_sample = std::time::Instant::now();
        while n < a.count && !bus.termination_requested() {
            if last_sample.elapsed() > Duration::from_secs(5) {
                return Err(format!(
                    "no sample on {} for 5 s after {n} of {} (is the publisher running?)",
                    M::SERVICE,
                    a.count
                ));
            }
            while let Some(m) = s.receive().map_err(|e| e.to_string())? {
                last_sample = std::time::Instant::now();
                let h = m.header();
                if a.latency {
                    lat.push(artemis_bus::monotonic_ns().saturating_sub(h.stamp_ns));
                    if last_seq != 0 && h.seq != last_seq + 1 {
                        gaps += 1;
                    }
                    last_seq = h.seq;
                } else {
                    println!("seq {} stamp_ns {}", h.seq, h.stamp_ns);
                }
                n += 1;
            }
            w.wait_timeout(Duration::from_millis(100))
                .map_err(|e| e.to_string())?;
        }
        if a.latency && !lat.is_empty() {
            lat.sort_unstable();
            let pct = |p: f64| lat[((lat.len() - 1) as f64 * p).round() as usize] as f64 / 1e3;
            println!(
                "{} samples on {}: one-way latency median {:.1} us, p99 {:.1} us, max {:.1} us; {} seq gaps",
                lat.len(),
                M::SERVICE,
                pct(0.5),
                pct(0.99),
                pct(1.0),
                gaps
            );
        }
    }
    Ok(())
}

/// Publishes one push and stays connected briefly, so a subscriber that is between two
/// receives still finds the sample (history 1 also hands it to one that joins meanwhile).
fn send_push(bus: &Bus, p: &SimPush) -> Result<(), String> {
    let mut publisher = bus.publisher::<SimPush>().map_err(|e| e.to_string())?;
    publisher.publish(p).map_err(|e| e.to_string())?;
    println!(
        "sent push {:?} force {:?} N for {} s on {}",
        p.body_name().unwrap_or(""),
        p.force,
        p.duration_s,
        SimPush::SERVICE
    );
    bus.sleep(Duration::from_millis(200));
    Ok(())
}

fn main() -> ExitCode {
    let args: Args = clap::Parser::parse();
    let mut rt = args.rt.start(&[]);
    let push = match &args.mode {
        Mode::Push {
            body,
            fx,
            fy,
            fz,
            duration,
        } => {
            let bad = |msg: String| -> ! {
                use clap::CommandFactory;
                Args::command()
                    .error(clap::error::ErrorKind::ValueValidation, msg)
                    .exit()
            };
            if body.len() > 31 {
                bad(format!("push BODY {body:?} is longer than 31 bytes"));
            }
            let p = SimPush::new(body, [*fx, *fy, *fz], *duration);
            if let Err(e) = p.check() {
                bad(format!("push: {e}"));
            }
            Some(p)
        }
        _ => None,
    };
    let bus = match Bus::open("bus_probe", &args.bus.bus_config()) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("artemis-bus-probe: {e}");
            return ExitCode::from(1);
        }
    };
    rt.main_thread("probe");
    rt.report("artemis-bus-probe");
    let (service, o) = match args.mode {
        Mode::Sub { service, count } => (
            service,
            Opts {
                skew: args.skew_layout,
                publish: false,
                count,
                latency: args.latency,
            },
        ),
        Mode::Pub { service, count } => (
            service,
            Opts {
                skew: args.skew_layout,
                publish: true,
                count,
                latency: false,
            },
        ),
        Mode::Push { .. } => {
            let sent = push
                .ok_or_else(|| "no push".to_owned())
                .and_then(|p| send_push(&bus, &p));
            return match sent {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("artemis-bus-probe: {e}");
                    ExitCode::from(2)
                }
            };
        }
    };
    let a = &o;
    let r = match service.as_str() {
        "joint_state" => run::<JointState>(&bus, a),
        "joint_command" => run::<JointCommand>(&bus, a),
        "safety_status" => run::<SafetyStatus>(&bus, a),
        "imu" => run::<ImuSample>(&bus, a),
        "controller_status" => run::<ControllerStatus>(&bus, a),
        "operator_command" => run::<OperatorCommand>(&bus, a),
        "sim_ground_truth" => run::<SimGroundTruth>(&bus, a),
        "sim_push" => run::<SimPush>(&bus, a),
        other => Err(format!("unknown service {other:?}")),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("artemis-bus-probe: {e}");
            ExitCode::from(2)
        }
    }
}
