//! Helpers shared by the `hacesak` binary's integration tests (each test file is its own crate and uses what
//! it needs).
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Command, Output};

/// The `hacesak` binary cargo built for these tests.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hacesak"))
}

/// A fresh path under the temporary folder, named by the test file, the process and `name` (removed first if
/// an earlier run left it).
pub fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hacesak-{}-{}-{name}", env!("CARGO_CRATE_NAME"), std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// `hacesak ARGS…`, to its end.
pub fn run(args: &[&str]) -> Output {
    bin().args(args).output().unwrap()
}

/// The longest error message a refusal may print.
pub const SHORT: usize = 1_200;

/// Checks that `o` is a refusal as the CLI must give one: a failure with an exit status (not a signal, a panic
/// or an abort), one line of at most [`SHORT`] bytes naming every one of `needles`, each cause said once.
/// Returns the message.
pub fn refused(o: &Output, needles: &[&str]) -> String {
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.code().is_some(), "killed by a signal ({:?}): {err}", o.status);
    assert!(!o.status.success(), "should fail: {err}");
    for n in needles {
        assert!(err.contains(n), "stderr should mention {n:?}: {err}");
    }
    assert!(!err.contains("panicked") && !err.contains("memory allocation"), "no panic or abort: {err}");
    assert_eq!(err.trim().lines().count(), 1, "one-line error: {err}");
    assert!(err.len() <= SHORT, "an error of {} bytes: {}…", err.len(), &err[..SHORT.min(err.len())]);
    assert!(err.matches("os error").count() <= 1, "a cause said twice: {err}");
    let parts: Vec<&str> = err.trim().split(": ").collect();
    assert!(parts.windows(2).all(|w| w[0] != w[1]), "a doubled cause: {err}");
    err
}
