//! The fuzz targets.

pub mod bear;
pub mod config;
pub mod controller;
pub mod mip;

use std::path::{Path, PathBuf};

use crate::Target;

/// Every target's name, in `--list` order.
pub const NAMES: &[&str] = &[
    "bear-stream",
    "mip-stream",
    "controller-toml",
    "wbc-toml",
    "safety-toml",
    "estimation-toml",
    "sim-toml",
    "hw-toml",
    "launch-toml",
    "scene-toml",
    "actuators-toml",
    "operator",
    "controller",
];

/// The repository this crate was built in (the seeds' home).
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Every target, with seeds from the repository at `root`.
pub fn all(root: &Path) -> Result<Vec<Box<dyn Target>>, String> {
    NAMES.iter().map(|n| by_name(root, n)).collect()
}

/// The target called `name`.
pub fn by_name(root: &Path, name: &str) -> Result<Box<dyn Target>, String> {
    Ok(match name {
        "bear-stream" => Box::new(bear::BearStream::new()),
        "mip-stream" => Box::new(mip::MipStream::new()),
        "operator" => Box::new(controller::OperatorTarget::new(root)?),
        "controller" => Box::new(controller::ControllerTarget::new(root)?),
        _ => {
            let t = config::targets(root)?
                .into_iter()
                .find(|t| t.name() == name)
                .ok_or_else(|| {
                    format!("unknown target {name:?} (artemis-fuzz --list names them)")
                })?;
            Box::new(t)
        }
    })
}
