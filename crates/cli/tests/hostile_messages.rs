//! The `hacesak` binary's error messages against hostile input (issue 30, round two): every error names the
//! key the user wrote (not a neighbour it is checked against), a seed beyond the largest is refused naming the
//! limit instead of being clamped, and TOML errors are one line of bounded length that say where, without
//! echoing the input. Every check here failed before the fix it guards.

mod common;
use common::*;

use std::process::Output;

/// `hacesak train` with `args`, into a folder that must not be made.
fn train(out: &std::path::Path, args: &[&str]) -> Output {
    let mut a = vec!["train", "--out", out.to_str().unwrap()];
    a.extend(args);
    let o = run(&a);
    assert!(!out.exists(), "{args:?}: a refused run leaves no folder");
    o
}

/// An experiment with `seeds` as given, checked by `hacesak sweep --dry-run`.
fn sweep_with(dir: &std::path::Path, body: &str) -> Output {
    std::fs::create_dir_all(dir).unwrap();
    let exp = dir.join("exp.toml");
    std::fs::write(&exp, body).unwrap();
    let out = dir.join("out");
    run(&["sweep", exp.to_str().unwrap(), "--dry-run", "--out", out.to_str().unwrap()])
}

fn experiment(seeds: &str) -> String {
    format!("name = \"m\"\nvariants = [\"hac-2l\"]\nseeds = {seeds}\n[[task]]\nenv = \"pendulum\"\nepisodes = 1\n")
}

/// F14: a road's check relating two keys named the other one, or a neighbour in the same check.
#[test]
fn road_errors_name_the_key_the_user_wrote() {
    let out = tmp("roads");
    for (env, set, key, not) in [
        ("ring", "env.ring.sub_threshold=-1", "`env.ring.sub_threshold`", "end_thresholds"),
        ("ring", "env.ring.length_max=10", "`env.ring.length_max`", "`env.ring.length_min`"),
        ("ring", "env.ring.horizon=10", "`env.ring.horizon`", "`env.ring.success_window`"),
        ("highway", "env.highway.sub_threshold=-1", "`env.highway.sub_threshold`", "end_thresholds"),
        ("highway", "env.highway.control_max=9000", "`env.highway.control_max`", "`env.highway.control_min`"),
        ("highway", "env.highway.control_min=2400", "`env.highway.control_min`", "`env.highway.control_max`"),
        ("highway", "env.highway.horizon=10", "`env.highway.horizon`", "`env.highway.success_window`"),
    ] {
        let e = refused(&train(&out, &["--env", env, "--set", set]), &[key]);
        assert!(!e.contains(not), "{set}: {e}");
    }
}

/// F14 and F15: a seed beyond the largest (u64::MAX is -1 as TOML's integer) ran another seed or was called
/// negative; `seeds = -1` was "untagged enum Seeds".
#[test]
fn a_seed_beyond_the_largest_is_refused_naming_the_limit() {
    let out = tmp("seed");
    const LIMIT: &str = "9223372036854775807";
    let huge = "18446744073709551615";
    refused(&train(&out, &["--seed", huge, "--episodes", "1"]), &["--seed", huge, LIMIT]);
    refused(&train(&out, &["--set", &format!("seed={huge}")]), &["`seed`", huge, LIMIT]);
    let cfg = out.with_extension("toml");
    std::fs::write(&cfg, format!("seed = {huge}\n")).unwrap();
    refused(&train(&out, &["--config", cfg.to_str().unwrap()]), &["`seed`", "line 1", LIMIT]);
    let _ = std::fs::remove_file(&cfg);
    // The largest seed itself is a seed.
    let dir = tmp("seeds");
    let ok = sweep_with(&dir, &experiment(&format!("[{LIMIT}]")));
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    let e = refused(&sweep_with(&dir, &experiment(&format!("[3, {huge}]"))), &["`seeds`", huge, LIMIT]);
    assert!(!e.contains("negative") && !e.contains("`seed`"), "{e}");
    for bad in ["-1", "[2, -1]", "\"3\""] {
        let e = refused(&sweep_with(&dir, &experiment(bad)), &["`seeds", "line 3"]);
        assert!(!e.contains("untagged"), "{bad}: {e}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// F16: TOML errors ran to 5 lines and echoed the input (a 900 KB key, a 900 KB error), from `--config`,
/// experiment files and `--set` values alike.
#[test]
fn toml_errors_are_one_short_line_saying_where() {
    let out = tmp("toml");
    let dir = tmp("toml-files");
    std::fs::create_dir_all(&dir).unwrap();
    let file = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let long = "k".repeat(900_000);
    // Bad TOML, a long line of it, and a long unknown key.
    let bad = file("bad.toml", "[hac]\nhorizon = = 3\n");
    refused(&train(&out, &["--config", &bad]), &["bad.toml", "line 2, column 11", "`horizon`"]);
    let bad_long = file("bad-long.toml", &format!("{long} = = 1\n"));
    refused(&train(&out, &["--config", &bad_long]), &["bad-long.toml", "line 1", "900000 characters"]);
    let unknown = file("unknown.toml", &format!("[hac]\n{long} = 1\n"));
    refused(&train(&out, &["--config", &unknown]), &["unknown config key", "`hac.kkk", "900004 characters"]);
    // An experiment file.
    let exp = file("exp.toml", &format!("{}{long} = 1\n", experiment("1")));
    let sweep_out = dir.join("out");
    let o = run(&["sweep", &exp, "--dry-run", "--out", sweep_out.to_str().unwrap()]);
    refused(&o, &["exp.toml", "line 7", "900000 characters"]);
    let exp = file("exp-bad.toml", &experiment("1 1"));
    refused(&run(&["sweep", &exp, "--dry-run", "--out", sweep_out.to_str().unwrap()]), &["line 3"]);
    // `--set` values and keys (an argument holds at most 128 KiB).
    let value = format!("hac.hidden=[64,{}", "1,".repeat(50_000));
    refused(&train(&out, &["--set", &value]), &["`hac.hidden`", "100006 characters"]);
    let name = format!("hac.explorer={}", "x".repeat(100_000));
    refused(&train(&out, &["--set", &name]), &["`hac.explorer`", "100000 characters"]);
    let key = format!("{}=1", "k".repeat(100_000));
    refused(&train(&out, &["--set", &key]), &["unknown config key", "100000 characters"]);
    let _ = std::fs::remove_dir_all(&dir);
}
