//! The operator's side of the supervisor (`artemis up`): everything a client of its control
//! socket needs, shared by the supervisor binary (`artemis status|command|…`) and the teleop
//! process, so that no process crate depends on another.
//!
//! - [`protocol`]: one JSON request line, one JSON response line, over a Unix socket.
//! - [`client`]: sending a request, and the human-readable forms of the answers.
//! - [`setpoint`]: the operator set-point: mode names, the set-point the daemon publishes at
//!   10 Hz, and the check of a controller status against a command. (The `artemis command`
//!   command line itself is clap's, in `artemis_supervisor::cli`.)
#![deny(missing_docs)]

use std::path::{Path, PathBuf};

pub mod client;
pub mod protocol;
pub mod setpoint;

/// File name of the control socket inside the run directory.
pub const SOCKET_NAME: &str = "supervisor.sock";

/// Socket path for a run directory.
pub fn socket_path(run_dir: &Path) -> PathBuf {
    run_dir.join(SOCKET_NAME)
}

/// The run directory when none is given: `$ARTEMIS_RUN_DIR`, else `$XDG_RUNTIME_DIR/artemis`,
/// else `/tmp/artemis-$USER`.
pub fn default_run_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("ARTEMIS_RUN_DIR") {
        return PathBuf::from(d);
    }
    if let Some(d) = std::env::var_os("XDG_RUNTIME_DIR") {
        return PathBuf::from(d).join("artemis");
    }
    let user = std::env::var("USER").unwrap_or_else(|_| "user".into());
    PathBuf::from(format!("/tmp/artemis-{user}"))
}
