//! Puts MuJoCo's library beside the extension module and lets the module find it there.
//!
//! hacesak-mujoco links `libmujoco.so.3.17.0` from `MUJOCO_DYNAMIC_LINK_DIR` (see `.cargo/config.toml`; its own
//! build script fetches the library from MuJoCo's PyPI wheel). This copies the library into the package's
//! Python folder (`python/hacesak/`, ignored by git), which maturin packs into the wheel, and gives the module
//! the rpath `$ORIGIN`: an installed wheel finds the library beside `_core.abi3.so`, wherever it is moved, with
//! no `LD_LIBRARY_PATH` and no auditwheel repair (whose in-place patching of cargo's output breaks rebuilds).
use std::path::PathBuf;
use std::process::Command;

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    println!("cargo::rustc-link-arg=-Wl,-rpath,$ORIGIN");
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap_or_default());
    let root = manifest.join("../..");
    let own = root.join("third_party/mujoco/lib");
    let dir = std::env::var("MUJOCO_DYNAMIC_LINK_DIR").map(PathBuf::from).unwrap_or_else(|_| own.clone());
    let lib = dir.join("libmujoco.so.3.17.0");
    println!("cargo::rerun-if-changed={}", lib.display());
    // hacesak-mujoco's build script fetches the library, but cargo may run this one first: fetch it here too
    // (the set-up script works under a lock, so the two do not race).
    if !lib.is_file() && dir.canonicalize().ok() == own.canonicalize().ok() {
        let _ = Command::new("bash").arg(root.join("scripts/setup/setup-mujoco.sh")).status();
    }
    let dest = manifest.join("python/hacesak/libmujoco.so.3.17.0");
    let size = |p: &PathBuf| std::fs::metadata(p).ok().map(|m| m.len());
    if size(&lib).is_none() {
        panic!("MuJoCo 3.17.0's library is missing at {} (scripts/setup/setup-mujoco.sh fetches it)", lib.display());
    }
    if size(&dest) != size(&lib)
        && let Err(e) = std::fs::copy(&lib, &dest)
    {
        panic!("cannot copy {} to {}: {e}", lib.display(), dest.display());
    }
}
