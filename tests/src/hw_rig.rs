//! The hardware rig: two BEAR chain emulators and a CV7 emulator on pseudo-terminals (in this
//! process), with the hardware, IMU and safety processes running against them. Shared by the
//! full-stack hardware tests (`processes/hw/tests`) and `tools/fault-matrix`.
//!
//! The binaries are taken from the target directory of the caller ([`crate::binary`]; a
//! workspace `cargo test` or `cargo build --bins` builds them all first).

use std::mem::ManuallyDrop;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use artemis_bus::{Bus, BusConfig};
use bear_emulator::{ChainModel, Device, Emulator, Kind};

/// The repository root (configs and models).
pub const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");

/// A workspace binary beside the caller's ([`crate::binary`]).
pub fn sibling(name: &str) -> PathBuf {
    crate::binary(name)
}

/// Child processes, stopped (SIGTERM, then SIGKILL after 3 s) on drop.
pub struct Procs(pub Vec<Child>);

impl Drop for Procs {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = Command::new("kill")
                .args(["-TERM", &c.id().to_string()])
                .status();
        }
        for c in &mut self.0 {
            let t0 = Instant::now();
            while c.try_wait().ok().flatten().is_none() && t0.elapsed() < Duration::from_secs(3) {
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// The torque-enable register of actuator `id` (1 enabled, 3 damping).
pub fn torque_enable(e: &Emulator, id: u8) -> u32 {
    e.model().device(id).unwrap().torque_enable()
}

/// Standing posture inside the Appendix C limits (legs bent, arms and neck at zero).
pub fn posture() -> [f64; 20] {
    let mut q = [0.0; 20];
    for leg in [0, 5] {
        q[leg + 2] = -0.4;
        q[leg + 3] = 1.0;
        q[leg + 4] = -0.6;
    }
    q
}

/// The emulators and processes of one full-stack test.
pub struct Rig {
    /// Lower chain emulator (10 leg actuators, contact sensors 11 and 12).
    pub lower: Emulator,
    /// Upper chain emulator (8 arm and 2 neck actuators).
    pub upper: Emulator,
    /// CV7 emulator.
    pub imu: cv7_emulator::Emulator,
    /// Log and config folder.
    pub dir: PathBuf,
    /// The bus the processes use.
    pub bus_cfg: BusConfig,
    /// The test's own node (dropped by hand, after the processes, in [`Drop`]).
    pub bus: ManuallyDrop<Bus>,
    /// hw, imu, safety (and whatever the test adds), stopped on drop.
    pub procs: Procs,
    /// One rig at a time in a test process: three rigs at once (the tests of one file run in
    /// parallel) on 2 cores let an actuator watchdog fire, and a test saw fault damping where
    /// it expected safety's. Released last, after the rig's cleanup.
    _one: std::sync::MutexGuard<'static, ()>,
}

static ONE_RIG: std::sync::Mutex<()> = std::sync::Mutex::new(());

impl Drop for Rig {
    /// A failed test keeps its logs and configs; a passing one leaves nothing in the temp folder.
    fn drop(&mut self) {
        // Emulators first, while the processes still hold their ports: a CV7 emulator whose
        // host has closed the port can stay blocked in its read, and its stop() never returns.
        self.lower.stop();
        self.upper.stop();
        self.imu.stop();
        drop(Procs(std::mem::take(&mut self.procs.0)));
        let _ = artemis_bus::cleanup_dead_nodes(&self.bus_cfg);
        // SAFETY: dropped once, here, and never used again (Drop).
        unsafe { ManuallyDrop::drop(&mut self.bus) };
        // iceoryx2 keeps the bus's node counter after the last node; the prefix is the rig's.
        let _ = artemis_bus::remove_empty_bus(&self.bus_cfg);
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

impl Rig {
    /// Starts the emulators and the hardware, IMU and safety processes.
    pub fn start() -> Rig {
        Rig::start_with(|_, _| {})
    }

    /// [`Rig::start`], calling `prepare(lower, upper)` on the chain emulators before any
    /// process starts (e.g. to set faults seen at bring-up).
    pub fn start_with(prepare: impl FnOnce(&Emulator, &Emulator)) -> Rig {
        let one = ONE_RIG.lock().unwrap_or_else(|e| e.into_inner());
        let safety_bin = sibling("artemis-safety");
        let imu_bin = sibling("artemis-imu");
        let hw_bin = sibling("artemis-hardware");
        let mut l: Vec<Device> = (1..=10).map(|i| Device::new(i, Kind::Actuator)).collect();
        // The legs start bent inside the Appendix C limits (a knee cannot sit at 0 rad: its hard
        // stop is 0.375), converted to rotor angles through config/hw.toml's own maps.
        let hw = artemis_hw::HwConfig::load(&format!("{ROOT}/config/hw.toml")).unwrap();
        for j in hw.chain_joints(artemis_hw::ChainId::Lower) {
            if let Some(d) = l.iter_mut().find(|d| d.id == j.id) {
                d.position = j.map.rotor_position(posture()[j.index]);
            }
        }
        l.extend([11, 12].map(|i| Device::new(i, Kind::ContactSensor)));
        let lower = bear_emulator::spawn(ChainModel::new(l, 1)).unwrap();
        let upper = bear_emulator::spawn(ChainModel::new(
            (1..=10).map(|i| Device::new(i, Kind::Actuator)).collect(),
            2,
        ))
        .unwrap();
        let imu = cv7_emulator::spawn(cv7_emulator::Cv7Model::new(3)).unwrap();
        prepare(&lower, &upper);

        let bus_cfg = BusConfig::unique_for_test("full");
        let dir = std::env::temp_dir().join(format!("artemis-full-stack-{}", bus_cfg.prefix));
        std::fs::create_dir_all(&dir).unwrap();
        let hw_cfg = dir.join("hw.toml");
        std::fs::write(
            &hw_cfg,
            std::fs::read_to_string(format!("{ROOT}/config/hw.toml"))
                .unwrap()
                .replace("/dev/artemis-lower", &lower.path)
                .replace("/dev/artemis-upper", &upper.path)
                .replace("/dev/artemis-imu", &imu.path)
                .replace("margin_us = 2000", "margin_us = 20000")
                .replace("bulk_margin_us = 400", "bulk_margin_us = 3000")
                .replace("max_missed_cycles = 10", "max_missed_cycles = 200")
                .replace("lock_memory = true", "lock_memory = false")
                .replace("priority = 80", "priority = 0"),
        )
        .unwrap();
        // Real time on a shared 2-core machine: liveness limits widened (crate::widened_safety).
        let safety_cfg = crate::widened_safety(&dir);
        let log = |n: &str| std::fs::File::create(dir.join(format!("{n}.log"))).unwrap();
        let spawn = |bin: &std::path::Path, args: &[&str], name: &str| {
            Command::new(bin)
                .args(args)
                .env("ARTEMIS_IOX_PREFIX", &bus_cfg.prefix)
                .stdout(Stdio::null())
                .stderr(log(name))
                .spawn()
                .unwrap()
        };
        let hw_cfg_s = hw_cfg.to_string_lossy().into_owned();
        let mut procs = Procs(vec![]);
        procs.0.push(spawn(&hw_bin, &["--config", &hw_cfg_s], "hw"));
        procs
            .0
            .push(spawn(&imu_bin, &["--config", &hw_cfg_s], "imu"));
        // As in the hardware launch profile, safety starts once the IMU publishes.
        let bus = Bus::open("test_observer", &bus_cfg).unwrap();
        let mut imu_sub = bus.subscriber::<artemis_msgs::ImuSample>().unwrap();
        let t0 = Instant::now();
        while imu_sub.receive().unwrap().is_none() {
            assert!(
                t0.elapsed() < Duration::from_secs(30),
                "no IMU sample: {}",
                std::fs::read_to_string(dir.join("imu.log")).unwrap_or_default()
            );
            std::thread::sleep(Duration::from_millis(5));
        }
        let urdf = format!("{ROOT}/models/artemis.urdf");
        procs.0.push(spawn(
            &safety_bin,
            &["--config", &safety_cfg.to_string_lossy(), "--urdf", &urdf],
            "safety",
        ));
        let logs = || {
            ["hw", "imu", "safety"]
                .map(|n| {
                    format!(
                        "--- {n}\n{}",
                        std::fs::read_to_string(dir.join(format!("{n}.log"))).unwrap_or_default()
                    )
                })
                .join("\n")
        };
        let _ = &logs;
        Rig {
            lower,
            upper,
            imu,
            dir,
            bus_cfg,
            bus: ManuallyDrop::new(bus),
            procs,
            _one: one,
        }
    }

    /// Starts `bin` (a sibling binary) from the repository root on the rig's bus.
    pub fn spawn(&mut self, bin: &str, args: &[&str], name: &str) {
        let log = std::fs::File::create(self.dir.join(format!("{name}.log"))).unwrap();
        let child = Command::new(sibling(bin))
            .args(args)
            .current_dir(ROOT)
            .env("ARTEMIS_IOX_PREFIX", &self.bus_cfg.prefix)
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
            .unwrap();
        self.procs.0.push(child);
    }

    /// Starts the real controller for the emulated chains: STAND only (no BALANCE: the feet
    /// are on no floor), no gravity compensation (the emulated joints carry no load) and
    /// bench gains (the robot's leg gains on a bare rotor make it ring at the loop rate).
    pub fn spawn_bench_controller(&mut self) {
        let ctl_cfg = self.dir.join("controller.toml");
        let text = std::fs::read_to_string(format!("{ROOT}/config/controller.toml")).unwrap();
        assert!(text.contains("gravity_compensation = true"));
        let text = text
            .replace(
                "gravity_compensation = true",
                "gravity_compensation = false",
            )
            .replace("kp = 300.0, kd = 8.0", "kp = 60.0, kd = 2.0")
            .replace(
                "estimation = \"estimation.toml\"",
                &format!("estimation = \"{ROOT}/config/estimation.toml\""),
            )
            .replace("auto = true", "auto = false")
            .replace(
                "wbc = \"wbc.toml\"",
                &format!("wbc = \"{ROOT}/config/wbc.toml\""),
            );
        std::fs::write(&ctl_cfg, text).unwrap();
        self.spawn(
            "artemis-controller",
            &["--config", &ctl_cfg.to_string_lossy()],
            "controller",
        );
    }

    /// Every process log, for assertion messages.
    pub fn logs(&self) -> String {
        ["hw", "imu", "safety", "controller"]
            .map(|n| {
                format!(
                    "--- {n}\n{}",
                    std::fs::read_to_string(self.dir.join(format!("{n}.log"))).unwrap_or_default()
                )
            })
            .join("\n")
    }
}
