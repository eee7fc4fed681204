//! Typed iceoryx2 helpers for the ARTEMIS contract (`artemis-msgs`).
//!
//! - [`Bus::open`] creates a node with an explicit iceoryx2 [`BusConfig`] (prefix and root
//!   folder). It never reads `$PWD/config/iceoryx2.toml`, so the repository's `config/` folder
//!   cannot change iceoryx2's behaviour, and parallel tests pick their own prefix.
//! - [`Bus::publisher`] / [`Bus::subscriber`] open a message's service with the project-wide
//!   static settings ([`SERVICE_SETTINGS`]) and check the peer's layout: iceoryx2 itself rejects
//!   a different type name or size, and we additionally refuse a different
//!   [`LayoutTag`](artemis_msgs::LayoutTag) (advertised as the service attribute
//!   [`LAYOUT_ATTRIBUTE`]) with an error naming the service, ours and theirs. Every received
//!   sample's header tag is checked again.
//! - Every publisher also notifies the event service of the same name after each send;
//!   [`Bus::wakeup`] opens a listener on it, so receivers sleep until data arrives or a
//!   deadline passes (no busy-waiting).
//! - [`Bus::cleanup_dead_nodes`] removes what crashed processes left behind.
#![deny(missing_docs)]

mod config;
mod event;
mod pubsub;

use std::time::Duration;

pub use config::{BusConfig, BusConfigError, ENV_PREFIX, ENV_ROOT};
pub use event::{EventOpenError, EventOptions, Notifier, NotifyError, WaitError, Wakeup};
use iceoryx2::prelude::*;
pub use pubsub::{PortOpenError, PublishError, Publisher, ReceiveError, Subscriber};

/// How long the publisher a joint-command consumer follows must be silent before another one
/// is followed ([`Subscriber::single_publisher`]): a restarted controller takes over, a second
/// one running beside it does not. 100 ticks at 1 kHz, far beyond safety's staleness limit
/// (5 ticks), so the robot is already damped when it happens.
pub const COMMAND_HANDOVER: Duration = Duration::from_millis(100);

/// The same for operator commands: the supervisor streams them at 10 Hz, so a source counts
/// as gone after 1 s, the controller's operator timeout (`[walk.commands] timeout`).
pub const OPERATOR_HANDOVER: Duration = Duration::from_secs(1);

/// Service attribute key carrying the publisher-side [`artemis_msgs::LayoutTag`].
pub const LAYOUT_ATTRIBUTE: &str = "artemis.layout";

/// Static settings every pub/sub service of the contract is opened with. They are the same
/// for every process, so opening never fails on mismatched capacities.
#[derive(Debug, Clone, Copy)]
pub struct ServiceSettings {
    /// Publishers per service: one live plus headroom for a restarted process whose dead
    /// predecessor has not been cleaned up yet, and for test peers.
    pub max_publishers: usize,
    /// Subscribers per service (controller, safety, logger, supervisor, tests).
    pub max_subscribers: usize,
    /// Nodes per service.
    pub max_nodes: usize,
    /// Samples kept for late joiners: they get the latest value at once.
    pub history_size: usize,
    /// Subscriber queue length. Measured here at 1 kHz: a queue of 2 dropped samples, 16 none.
    pub subscriber_buffer: usize,
    /// Subscriber queue length of a recording node ([`Bus::open_recorder`], the logger), and
    /// so the service's maximum. A recorder must not lose samples when the lockstep sim runs
    /// several times faster than real time or its thread is descheduled for a while: 1024
    /// samples are a third of a second at 3 kHz. Control processes keep `subscriber_buffer`.
    pub recorder_buffer: usize,
}

/// The settings used by [`Bus::publisher`] and [`Bus::subscriber`].
pub const SERVICE_SETTINGS: ServiceSettings = ServiceSettings {
    max_publishers: 4,
    max_subscribers: 16,
    max_nodes: 32,
    history_size: 1,
    subscriber_buffer: 16,
    recorder_buffer: 1024,
};

/// Errors of [`Bus::open`].
#[derive(Debug, thiserror::Error)]
pub enum NodeOpenError {
    /// The node name is not a valid iceoryx2 node name.
    #[error("invalid node name {name:?}: {detail}")]
    InvalidName {
        /// The name given.
        name: String,
        /// iceoryx2's complaint.
        detail: String,
    },
    /// The iceoryx2 configuration could not be built.
    #[error(transparent)]
    Config(#[from] BusConfigError),
    /// iceoryx2 refused to create the node.
    #[error("cannot create iceoryx2 node {name:?}: {detail}")]
    Create {
        /// The node name.
        name: String,
        /// iceoryx2's error.
        detail: String,
    },
}

/// Result of a dead-node scan.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CleanupReport {
    /// Dead nodes whose resources were removed.
    pub cleaned: u64,
    /// Dead nodes that could not be cleaned (permissions, or another process is cleaning).
    pub failed: u64,
}

/// Summary of the nodes registered under this bus's prefix and root.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct NodeCensus {
    /// Names of alive nodes.
    pub alive: Vec<String>,
    /// Names of dead nodes (crashed without cleanup).
    pub dead: Vec<String>,
    /// Nodes that are inaccessible or in an undefined state.
    pub other: usize,
}

/// One process's connection to the bus: an iceoryx2 node plus the settings to open ports.
pub struct Bus {
    node: Node<ipc::Service>,
    config: BusConfig,
    iox_config: iceoryx2::config::Config,
    subscriber_buffer: usize,
}

impl Bus {
    /// Creates a node named `name` under `config`'s prefix and root. SIGINT/SIGTERM are caught
    /// (see [`termination_requested`]); poll [`Bus::termination_requested`] in the loop.
    pub fn open(name: &str, config: &BusConfig) -> Result<Bus, NodeOpenError> {
        let iox_config = config.iceoryx_config()?;
        let node_name: NodeName = name.try_into().map_err(|e| NodeOpenError::InvalidName {
            name: name.to_string(),
            detail: format!("{e:?}"),
        })?;
        install_termination_handler();
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&iox_config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| NodeOpenError::Create {
                name: name.to_string(),
                detail: format!("{e:?}"),
            })?;
        restrict_node_counter(&config.prefix);
        Ok(Bus {
            node,
            config: config.clone(),
            iox_config,
            subscriber_buffer: SERVICE_SETTINGS.subscriber_buffer,
        })
    }

    /// Like [`Bus::open`], for a recording node (the logger): its subscribers get the deep
    /// [`ServiceSettings::recorder_buffer`] queue.
    pub fn open_recorder(name: &str, config: &BusConfig) -> Result<Bus, NodeOpenError> {
        let mut bus = Bus::open(name, config)?;
        bus.subscriber_buffer = SERVICE_SETTINGS.recorder_buffer;
        Ok(bus)
    }

    /// The configuration this bus was opened with.
    pub fn config(&self) -> &BusConfig {
        &self.config
    }

    /// The node name.
    pub fn name(&self) -> String {
        self.node.name().to_string()
    }

    /// The underlying iceoryx2 node, for anything the helpers do not cover.
    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    /// Opens a layout-checked publisher for `M` on `M::SERVICE`.
    pub fn publisher<M: artemis_msgs::Message>(&self) -> Result<Publisher<M>, PortOpenError> {
        Publisher::open(&self.node, M::LAYOUT)
    }

    /// Opens a layout-checked subscriber for `M` on `M::SERVICE`.
    pub fn subscriber<M: artemis_msgs::Message>(&self) -> Result<Subscriber<M>, PortOpenError> {
        Subscriber::open(&self.node, M::LAYOUT, self.subscriber_buffer)
    }

    /// Like [`Bus::publisher`] but advertising `layout` instead of `M::LAYOUT`. Only for tests
    /// that need a peer "built with a different layout"; production code never calls this.
    #[doc(hidden)]
    pub fn publisher_with_layout<M: artemis_msgs::Message>(
        &self,
        layout: artemis_msgs::LayoutTag,
    ) -> Result<Publisher<M>, PortOpenError> {
        Publisher::open(&self.node, layout)
    }

    /// Like [`Bus::subscriber`] but expecting `layout`. Test-only, see
    /// [`Bus::publisher_with_layout`].
    #[doc(hidden)]
    pub fn subscriber_with_layout<M: artemis_msgs::Message>(
        &self,
        layout: artemis_msgs::LayoutTag,
    ) -> Result<Subscriber<M>, PortOpenError> {
        Subscriber::open(&self.node, layout, self.subscriber_buffer)
    }

    /// A listener woken by every publish on `M`'s service.
    pub fn wakeup<M: artemis_msgs::Message>(&self) -> Result<Wakeup, EventOpenError> {
        Wakeup::open(&self.node, M::SERVICE, &EventOptions::default())
    }

    /// A listener on an arbitrary event service (e.g. a heartbeat with a deadline).
    pub fn listener(
        &self,
        service: &str,
        options: &EventOptions,
    ) -> Result<Wakeup, EventOpenError> {
        Wakeup::open(&self.node, service, options)
    }

    /// A notifier on an arbitrary event service.
    pub fn notifier(
        &self,
        service: &str,
        options: &EventOptions,
    ) -> Result<Notifier, EventOpenError> {
        Notifier::open(&self.node, service, options)
    }

    /// True once SIGINT or SIGTERM was received. One atomic load: no syscall, no allocation
    /// (iceoryx2's own signal handler allocates on every query, so it is disabled).
    pub fn termination_requested(&self) -> bool {
        termination_requested()
    }

    /// Sleeps up to `d` (less if a signal arrives), returning `false` once termination was
    /// requested.
    pub fn sleep(&self, d: Duration) -> bool {
        let _ = self.node.wait(d);
        !termination_requested()
    }

    /// Removes the resources of dead nodes under this prefix and root, so that a restarted
    /// process can reconnect (its predecessor's publisher slot is freed).
    pub fn cleanup_dead_nodes(&self) -> CleanupReport {
        let s = self.node.try_cleanup_dead_nodes();
        CleanupReport {
            cleaned: s.cleanups,
            failed: s.failed_cleanups,
        }
    }

    /// Lists the nodes under this bus's prefix and root.
    pub fn census(&self) -> NodeCensus {
        census(&self.iox_config)
    }
}

/// Lists the nodes under `config`'s prefix and root without creating a node.
pub fn node_census(config: &BusConfig) -> Result<NodeCensus, BusConfigError> {
    Ok(census(&config.iceoryx_config()?))
}

/// Removes the resources of all dead nodes under `config`'s prefix and root without creating a
/// node (creating one would also trigger iceoryx2's automatic cleanup).
pub fn cleanup_dead_nodes(config: &BusConfig) -> Result<CleanupReport, BusConfigError> {
    let cfg = config.iceoryx_config()?;
    let mut report = CleanupReport::default();
    let _ = Node::<ipc::Service>::list(&cfg, |state| {
        if let NodeState::Dead(view) = state {
            match view.try_remove_stale_resources() {
                Ok(()) => report.cleaned += 1,
                Err(_) => report.failed += 1,
            }
        }
        CallbackProgression::Continue
    });
    Ok(report)
}

/// Where iceoryx2 keeps its shared memory (POSIX shm on Linux).
const SHM_DIR: &str = "/dev/shm";

/// Makes the bus's node counter (`<prefix>…node.<version>.global_mgmt` in /dev/shm) owner-only.
/// iceoryx2 creates it read-write for everyone, unlike every other segment of the bus (0600),
/// so another user could corrupt it. Best effort: a file of another owner is left alone.
fn restrict_node_counter(prefix: &str) {
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    let Ok(dir) = std::fs::read_dir(SHM_DIR) else {
        return;
    };
    let uid = nix::unistd::geteuid().as_raw();
    for entry in dir.flatten() {
        let name = entry.file_name();
        let name = name.to_string_lossy();
        if !name.starts_with(prefix) || !name.ends_with(".global_mgmt") {
            continue;
        }
        if let Ok(m) = entry.metadata()
            && m.uid() == uid
            && m.mode() & 0o077 != 0
        {
            let _ = std::fs::set_permissions(entry.path(), std::fs::Permissions::from_mode(0o600));
        }
    }
}

/// Every file of the bus `config` (its prefix): shared memory in /dev/shm, node files and event
/// sockets under iceoryx2's root, each with its permission bits (`mode & 0o777`). For checks
/// that the bus is owner-only, and for finding leftovers.
pub fn bus_files(config: &BusConfig) -> Result<Vec<(std::path::PathBuf, u32)>, BusConfigError> {
    use std::os::unix::fs::PermissionsExt;
    let root = config.iceoryx_config()?.global.root_path().to_string();
    let mut seen = Vec::new();
    for dir in [SHM_DIR, root.as_str()] {
        let mut stack = vec![std::path::PathBuf::from(dir)];
        while let Some(d) = stack.pop() {
            for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
                let Ok(m) = e.metadata() else { continue };
                if m.is_dir() {
                    stack.push(e.path());
                } else if e.file_name().to_string_lossy().starts_with(&config.prefix) {
                    seen.push((e.path(), m.permissions().mode() & 0o777));
                }
            }
        }
    }
    Ok(seen)
}

/// Removes what iceoryx2 keeps of a bus (prefix and root) once none of its nodes is left: the
/// per-bus node counter (`<prefix>…node.<version>.global_mgmt` in /dev/shm), which iceoryx2
/// creates with the first node and never removes. With a fresh prefix per test run they pile
/// up (thousands seen in /dev/shm). Returns whether it was there. Does nothing while any node,
/// alive or dead, is registered.
///
/// Only for a bus this process owns, e.g. a test's [`BusConfig::unique_for_test`] prefix: a
/// process opening a node on it at this moment could find its counter gone.
pub fn remove_empty_bus(config: &BusConfig) -> Result<bool, BusConfigError> {
    let cfg = config.iceoryx_config()?;
    let c = census(&cfg);
    if !c.alive.is_empty() || !c.dead.is_empty() || c.other > 0 {
        return Ok(false);
    }
    // SAFETY: no node is registered on this bus, and the caller owns it (no process is about
    // to open one), which is what iceoryx2 requires of this removal.
    Ok(
        unsafe { iceoryx2::testing::remove_global_mgmt_segment::<ipc::Service>(&cfg) }
            .unwrap_or(false),
    )
}

fn census(cfg: &iceoryx2::config::Config) -> NodeCensus {
    use iceoryx2::node::NodeView;
    let mut c = NodeCensus::default();
    let name_of = |d: Option<&iceoryx2::node::NodeDetails>| {
        d.map(|d| d.name().to_string())
            .unwrap_or_else(|| "<unnamed>".into())
    };
    let _ = Node::<ipc::Service>::list(cfg, |state| {
        match &state {
            NodeState::Alive(v) => c.alive.push(name_of(v.details().as_ref())),
            NodeState::Dead(v) => c.dead.push(name_of(v.details().as_ref())),
            _ => c.other += 1,
        }
        CallbackProgression::Continue
    });
    c
}

static TERMINATION: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

extern "C" fn on_termination(_signal: nix::libc::c_int) {
    // Async-signal-safe: one atomic store.
    TERMINATION.store(true, std::sync::atomic::Ordering::Relaxed);
}

/// Installs the SIGINT/SIGTERM handler (once per process). `SA_RESTART`, so other signals'
/// and this one's interruptions do not turn into errors of blocking iceoryx2 calls.
fn install_termination_handler() {
    use nix::sys::signal::{SaFlags, SigAction, SigHandler, SigSet, Signal, sigaction};
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let action = SigAction::new(
            SigHandler::Handler(on_termination),
            SaFlags::SA_RESTART,
            SigSet::empty(),
        );
        for s in [Signal::SIGINT, Signal::SIGTERM] {
            // SAFETY: the handler only stores to an atomic.
            let _ = unsafe { sigaction(s, &action) };
        }
    });
}

/// True once SIGINT or SIGTERM reached this process (after the first [`Bus::open`]).
pub fn termination_requested() -> bool {
    TERMINATION.load(std::sync::atomic::Ordering::Relaxed)
}

/// `CLOCK_MONOTONIC` now, ns. The clock every header's `stamp_ns` uses.
pub fn monotonic_ns() -> u64 {
    let mut ts = std::mem::MaybeUninit::<Timespec>::uninit();
    // SAFETY: clock_gettime writes a timespec into the pointer; CLOCK_MONOTONIC always exists.
    unsafe {
        clock_gettime(CLOCK_MONOTONIC, ts.as_mut_ptr());
        let ts = ts.assume_init();
        ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
    }
}

#[repr(C)]
struct Timespec {
    tv_sec: i64,
    tv_nsec: i64,
}
const CLOCK_MONOTONIC: i32 = 1;
unsafe extern "C" {
    fn clock_gettime(clk: i32, ts: *mut Timespec) -> i32;
}

#[cfg(test)]
mod tests;
