//! Lets this package's binaries and tests find MuJoCo's library (linked through hacesak-mujoco) at run time
//! without `LD_LIBRARY_PATH`: an rpath to `MUJOCO_DYNAMIC_LINK_DIR` (see `.cargo/config.toml`).
fn main() {
    hacesak_build_rpath::mujoco_rpath();
}
