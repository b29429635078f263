//! Lets this package's binaries and tests find MuJoCo's library (linked through hacesak-mujoco) at run time
//! without `LD_LIBRARY_PATH`: an rpath to `MUJOCO_DYNAMIC_LINK_DIR` (see `.cargo/config.toml`).
fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
