//! The one step the build scripts of the packages that link MuJoCo (through hacesak-mujoco) share: their
//! binaries and tests find MuJoCo's library at run time without `LD_LIBRARY_PATH`. Each such package lists this
//! crate under `[build-dependencies]` and its `build.rs` calls [`mujoco_rpath`].
#![cfg_attr(test, allow(clippy::too_many_lines))]

/// Prints the build-script instructions that give the package's targets an rpath to
/// `MUJOCO_DYNAMIC_LINK_DIR` (set in `.cargo/config.toml`, or by the user), and that rerun the build script
/// when that variable changes. Without the variable nothing is linked differently.
pub fn mujoco_rpath() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
