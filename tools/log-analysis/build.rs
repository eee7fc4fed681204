// mujoco-rs links libmujoco.so from MUJOCO_DYNAMIC_LINK_DIR (set in .cargo/config.toml) but sets
// no rpath; embed it so this crate's binary and tests run without LD_LIBRARY_PATH.
fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
