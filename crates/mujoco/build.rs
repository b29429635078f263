//! Puts MuJoCo 3.17.0's library in place before anything links it, and lets this package's tests find it at
//! run time without `LD_LIBRARY_PATH`.
//!
//! mujoco-rs links `libmujoco.so` from `MUJOCO_DYNAMIC_LINK_DIR` (set in `.cargo/config.toml` to
//! `third_party/mujoco/lib`, where a committed linker script points at `libmujoco.so.3.17.0`). When that folder
//! is the project's own and the library is missing, this runs `scripts/setup/setup-mujoco.sh`, which takes it from the
//! PyPI wheel `mujoco==3.17.0`.
use std::path::PathBuf;
use std::process::Command;

fn main() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap_or_default()).join("../..");
    let own = root.join("third_party/mujoco/lib");
    let dir = std::env::var("MUJOCO_DYNAMIC_LINK_DIR").map(PathBuf::from).unwrap_or_else(|_| own.clone());
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    println!("cargo::rerun-if-changed={}", dir.join("libmujoco.so.3.17.0").display());
    let is_own = dir.canonicalize().ok() == own.canonicalize().ok();
    if is_own && !dir.join("libmujoco.so.3.17.0").is_file() {
        let script = root.join("scripts/setup/setup-mujoco.sh");
        let ok = Command::new("bash").arg(&script).status().map(|s| s.success()).unwrap_or(false);
        if !ok || !dir.join("libmujoco.so.3.17.0").is_file() {
            panic!(
                "MuJoCo 3.17.0 is missing and `{}` could not fetch it (it needs python3 and access to PyPI). \
                 Run it by hand to see why, or set MUJOCO_DYNAMIC_LINK_DIR to the absolute path of a folder holding \
                 MuJoCo 3.17.0's libmujoco.so and rebuild.",
                script.display()
            );
        }
    }
    println!("cargo::rustc-link-arg=-Wl,-rpath,{}", dir.display());
}
