//! `artemis-imu`: the IMU interface process (Section 3.1.1).
//!
//! Configures the 3DM-CV7 to stream filter set 0x82 (attitude quaternion, compensated angular
//! rate, compensated acceleration) at the configured rate from the queried base rate, then
//! publishes every sample as `ImuSample` in the contract's frames. If no sample arrives within
//! `stale_ms` it stops publishing and says so; the safety process then trips on the stale IMU.
//! After a second of silence it tries to reconfigure the device, once per second.

use std::time::{Duration, Instant};

use artemis_bus::Bus as IoxBus;
use artemis_hw::HwConfig;
use artemis_hw::imu::to_imu_sample;
use artemis_msgs::ImuSample;
use mip::{Cv7, Cv7Config, SerialTransport};

/// The IMU interface process: configures the 3DM-CV7 and publishes every sample as ImuSample.
#[derive(clap::Parser, Debug)]
#[command(name = "artemis-imu", version, args_override_self = true)]
struct Args {
    /// Hardware configuration (the `[imu]` section: port, baud rate and sample rate).
    #[arg(long, value_name = "FILE", default_value = "config/hw.toml")]
    config: String,
    // --set KEY=VALUE: one key of the config replaced (how `config/launch/hardware-emulated.toml`
    // points the ports at the emulators).
    #[command(flatten)]
    sets: artemis_cli::ConfigSets,
    #[command(flatten)]
    bus: artemis_cli::BusArgs,
    // --rt-*: the sample loop (the only thread).
    #[command(flatten)]
    rt: artemis_cli::RtArgs,
}

fn fail(msg: impl std::fmt::Display) -> ! {
    eprintln!("artemis-imu: {msg}");
    std::process::exit(1)
}

fn main() {
    let Args {
        config,
        sets,
        bus,
        rt,
    } = clap::Parser::parse();
    let mut rt = rt.start(&[]);
    let iox = bus.bus_config();
    let cfg = sets
        .load(&config, HwConfig::parse)
        .unwrap_or_else(|e| fail(e));
    let Some(imu_cfg) = cfg.imu else {
        fail(format!("{config} has no [imu] section"))
    };
    let t = SerialTransport::open(&imu_cfg.port, imu_cfg.baud).unwrap_or_else(|e| fail(e));
    let mut imu = Cv7::new(t, Cv7Config::default());
    let (info, setup) = imu
        .configure_filter_stream(imu_cfg.rate_hz)
        .unwrap_or_else(|e| fail(format!("configuring the CV7 on {}: {e}", imu_cfg.port)));
    eprintln!(
        "artemis-imu: {} serial {} firmware {}: set 0x82 base {} Hz / decimation {} = {} Hz{}",
        info.model(),
        info.serial(),
        info.firmware(),
        setup.base_rate_hz,
        setup.decimation,
        setup.rate_hz,
        if setup.with_timestamp {
            ""
        } else {
            " (no device timestamp)"
        }
    );
    if (setup.rate_hz - imu_cfg.rate_hz as f64).abs() > 0.5 {
        eprintln!(
            "artemis-imu: warning: {} Hz requested, the base rate allows {} Hz",
            imu_cfg.rate_hz, setup.rate_hz
        );
    }

    rt.main_thread("samples");
    rt.report("artemis-imu");
    let bus = IoxBus::open("imu", &iox).unwrap_or_else(|e| fail(e));
    bus.cleanup_dead_nodes();
    let mut publisher = bus.publisher::<ImuSample>().unwrap_or_else(|e| fail(e));
    let stale = Duration::from_millis(imu_cfg.stale_ms);
    let mut msg = ImuSample::default();
    let mut last_sample = Instant::now();
    let mut stale_since: Option<Instant> = None;
    let mut last_retry = Instant::now();
    let mut stale_episodes = 0u64;
    let mut published = 0u64;
    let mut last_report = Instant::now();
    while !bus.termination_requested() {
        match imu.read_sample(Instant::now() + stale.min(Duration::from_millis(100))) {
            Ok(Some(s)) if s.complete() => {
                if let Some(t0) = stale_since.take() {
                    eprintln!(
                        "artemis-imu: stream back after {} ms stale",
                        t0.elapsed().as_millis()
                    );
                }
                last_sample = Instant::now();
                to_imu_sample(&s, &mut msg);
                msg.robot_time_ns = artemis_bus::monotonic_ns();
                if let Err(e) = publisher.publish(&msg) {
                    eprintln!("artemis-imu: {e}");
                }
                published += 1;
            }
            // A sample with an invalid field is not published (the filter is not ready).
            Ok(Some(_)) => {}
            Ok(None) => {}
            Err(e) => fail(format!("reading the CV7: {e}")),
        }
        if last_sample.elapsed() > stale && stale_since.is_none() {
            stale_since = Some(last_sample);
            stale_episodes += 1;
            eprintln!(
                "artemis-imu: IMU stream stale: no valid sample for {} ms; not publishing",
                last_sample.elapsed().as_millis()
            );
        }
        if let Some(t0) = stale_since
            && t0.elapsed() > Duration::from_secs(1)
            && last_retry.elapsed() > Duration::from_secs(1)
        {
            last_retry = Instant::now();
            match imu.configure_filter_stream(imu_cfg.rate_hz) {
                Ok(_) => eprintln!("artemis-imu: reconfigured the CV7 after a stall"),
                Err(e) => eprintln!("artemis-imu: reconfiguration failed: {e}"),
            }
        }
        if last_report.elapsed() >= Duration::from_secs(1) {
            let st = imu.stats();
            eprintln!(
                "artemis-imu: published {published} stale_episodes {stale_episodes} \
                 checksum_errors {} garbage_bytes {} bad_samples {} timeouts {} nacks {}",
                st.parser.checksum_errors,
                st.parser.garbage_bytes,
                st.bad_samples,
                st.timeouts,
                st.nacks
            );
            last_report = Instant::now();
        }
    }
    eprintln!("artemis-imu: termination requested");
}
