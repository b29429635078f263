//! The `hacesak` binary against hostile but fair input: sizes no machine holds, endless files, settings that
//! would be silently ignored, a second writer, a folder with the user's files in it, and error messages that
//! must name the key and say each cause once. Every check here failed before the fix it guards.

mod common;
use common::*;

use std::path::Path;
use std::process::Output;

use hacesak_runner::files::FolderLock;

/// A tiny point-four-rooms run.
const TINY: &[&str] = &[
    "--env",
    "point-four-rooms",
    "--set",
    "hac.batch_size=32",
    "--set",
    "hac.min_buffer=16",
    "--set",
    "hac.updates_per_episode=2",
    "--set",
    "train.eval_every=2",
    "--set",
    "train.eval_episodes=2",
    "--set",
    "train.checkpoint_every=2",
];

fn train(out: &Path, episodes: usize) -> Output {
    bin().arg("train").args(TINY).args(["--episodes", &episodes.to_string(), "--out"]).arg(out).output().unwrap()
}

#[test]
fn sizes_beyond_their_bounds_are_refused_before_anything_is_allocated() {
    let out = tmp("sizes");
    let o = out.to_str().unwrap();
    for (set, key) in [
        ("train.eval_episodes=100000000000", "train.eval_episodes"),
        ("train.eval_episodes=9223372036854775807", "train.eval_episodes"),
        ("train.eval_envs=100000000", "train.eval_envs"),
        ("train.threads=1000000", "train.threads"),
        ("train.episodes=9223372036854775807", "train.episodes"),
        ("hac.hidden=[1000000000]", "hac.hidden"),
        ("hac.surprise.hidden=[1000000000]", "hac.surprise.hidden"),
        ("hac.batch_size=9223372036854775807", "hac.batch_size"),
        ("hac.horizon=9223372036854775807", "hac.horizon"),
        ("hac.her_goals=1000000000000", "hac.her_goals"),
    ] {
        refused(&run(&["train", "--episodes", "1", "--set", set, "--out", o]), &[key]);
        assert!(!out.exists(), "{set}: a refused run leaves no folder");
    }
    // Within every per-key limit, but the networks and a batch's activations need terabytes.
    let wide = format!("hac.hidden=[{}]", vec!["16384"; 16].join(","));
    let e = refused(&run(&["train", "--set", &wide, "--set", "hac.batch_size=1048576", "--out", o]), &["GiB"]);
    assert!(e.contains("hac.hidden") && e.contains("memory"), "{e}");
    // `eval --episodes` of an absurd count, u64::MAX included, is refused before the run is even opened.
    for n in ["100000000000", "18446744073709551615"] {
        refused(&run(&["eval", "/nonexistent-run", "--episodes", n]), &["--episodes", "limit"]);
    }
}

#[test]
fn an_endless_config_file_is_cut_off_and_a_pipe_still_works() {
    let out = tmp("config");
    let o = out.to_str().unwrap();
    refused(&run(&["train", "--config", "/dev/zero", "--out", o]), &["/dev/zero", "is a device"]);
    // An endless pipe is cut at the bound.
    let mut child = bin()
        .args(["train", "--config", "/dev/stdin", "--out", o])
        .stdin(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let feeder = std::thread::spawn(move || {
        use std::io::Write;
        let chunk = vec![b'#'; 1 << 16];
        while stdin.write_all(&chunk).is_ok() {}
    });
    refused(&child.wait_with_output().unwrap(), &["/dev/stdin", "larger than"]);
    feeder.join().unwrap();
    refused(&run(&["train", "--config", "/tmp", "--out", o]), &["/tmp", "is a folder"]);
    refused(&run(&["train", "--config", "/no/such.toml", "--out", o]), &["/no/such.toml", "no such file"]);
    // A pipe (`--config <(...)` in a shell).
    let mut child = bin()
        .args(["train", "--config", "/dev/stdin", "--out", o])
        .stdin(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    use std::io::Write;
    child.stdin.take().unwrap().write_all(b"[hac]\nhorizon = 7\n[train]\neval_every = 0\n").unwrap();
    let r = child.wait_with_output().unwrap();
    // The piped file was read: its deliberately bad value is what is refused.
    refused(&r, &["train.eval_every"]);
    assert!(!out.exists());
}

#[test]
fn settings_that_would_be_silently_ignored_are_refused() {
    let out = tmp("ignored");
    let o = out.to_str().unwrap();
    // `hac.levels` used to be accepted and replaced by the variant's level count.
    refused(&run(&["train", "--set", "hac.levels=3", "--out", o]), &["hac.levels", "levels"]);
    let cfg = out.with_extension("toml");
    std::fs::write(&cfg, "[hac]\nlevels = 3\n").unwrap();
    refused(&run(&["train", "--config", cfg.to_str().unwrap(), "--out", o]), &["hac.levels"]);
    let _ = std::fs::remove_file(&cfg);
    assert!(!out.exists());
    // Steps beyond the horizon were silently capped; NaN, negative and infinite desired speeds were taken.
    refused(&run(&["simulate", "--steps", "5000", "--out", o]), &["--steps 5000", "horizon"]);
    for u in ["nan", "-1", "inf"] {
        refused(&run(&["simulate", "--controller", &format!("follower-stopper={u}"), "--out", o]), &["--controller"]);
    }
    assert!(!out.exists(), "nothing was simulated");
}

#[test]
fn resuming_with_a_budget_below_what_is_done_is_refused_and_changes_nothing() {
    let out = tmp("budget");
    assert!(train(&out, 4).status.success());
    let before = std::fs::read(out.join("config.toml")).unwrap();
    let o = out.to_str().unwrap();
    refused(&run(&["train", "--resume", o, "--episodes", "2"]), &["--episodes 2", "4 episodes"]);
    assert_eq!(std::fs::read(out.join("config.toml")).unwrap(), before, "config.toml was rewritten");
    // Equal to what is done: accepted (nothing left to train).
    assert!(run(&["train", "--resume", o, "--episodes", "4"]).status.success());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_run_killed_before_its_first_checkpoint_resumes_from_its_config() {
    let out = tmp("no-checkpoint");
    assert!(train(&out, 2).status.success());
    // As a kill before the first checkpoint leaves it: the configuration and nothing learned.
    for f in ["checkpoint.bin", "summary.json", "metrics.csv"] {
        std::fs::remove_file(out.join(f)).unwrap();
    }
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let o = out.to_str().unwrap();
    let r = run(&["train", "--resume", o]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(summary.contains("\"finished\": true") && summary.contains("\"train_episodes\": 2"), "{summary}");
    assert_eq!(std::fs::read_to_string(out.join("notes.txt")).unwrap(), "mine");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_second_writer_is_refused_naming_the_holder() {
    let out = tmp("locked");
    assert!(train(&out, 2).status.success());
    let o = out.to_str().unwrap();
    let lock = FolderLock::acquire(&out).unwrap();
    let holder = format!("pid {}", std::process::id());
    refused(&run(&["train", "--resume", o, "--episodes", "4"]), &["in use by", &holder]);
    // Reading is not writing: a run being trained can be evaluated and inspected.
    assert!(run(&["eval", o, "--episodes", "2"]).status.success());
    assert!(run(&["inspect", o]).status.success());
    drop(lock);
    assert!(run(&["train", "--resume", o, "--episodes", "4"]).status.success());
    // A sweep's folder too.
    let exp = out.with_extension("toml");
    std::fs::write(
        &exp,
        "name = \"l\"\nvariants = [\"hac-2l\"]\nseeds = 1\n[[task]]\nenv = \"pendulum\"\nepisodes = 1\n",
    )
    .unwrap();
    let sweep_dir = tmp("locked-sweep");
    std::fs::create_dir_all(&sweep_dir).unwrap();
    let lock = FolderLock::acquire(&sweep_dir).unwrap();
    let r = run(&["sweep", exp.to_str().unwrap(), "--out", sweep_dir.to_str().unwrap()]);
    refused(&r, &["in use by", &holder]);
    drop(lock);
    let _ = std::fs::remove_file(&exp);
    let _ = std::fs::remove_dir_all(&sweep_dir);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn simulate_never_overwrites_a_folder_it_did_not_write() {
    let run_dir = tmp("sim-into-run");
    assert!(train(&run_dir, 2).status.success());
    let summary = std::fs::read(run_dir.join("summary.json")).unwrap();
    let o = run_dir.to_str().unwrap();
    refused(&run(&["simulate", "--steps", "10", "--out", o]), &["did not write"]);
    assert_eq!(std::fs::read(run_dir.join("summary.json")).unwrap(), summary, "the run's summary was overwritten");
    // Its own folder it may write again.
    let sim = tmp("sim");
    let s = sim.to_str().unwrap();
    assert!(run(&["simulate", "--steps", "10", "--out", s]).status.success());
    assert!(run(&["simulate", "--steps", "10", "--out", s]).status.success());
    let _ = std::fs::remove_dir_all(&sim);
    let _ = std::fs::remove_dir_all(&run_dir);
}

#[test]
fn errors_name_the_key_and_the_value_and_say_each_cause_once() {
    let out = tmp("messages");
    let o = out.to_str().unwrap();
    for (args, needles) in [
        (vec!["--set", "hac.explorer=foo"], vec!["`hac.explorer`", "foo"]),
        (vec!["--set", "hac.hidden=[64.5]"], vec!["`hac.hidden", "64.5"]),
        (vec!["--env", "ring", "--set", "env.ring.frames=0"], vec!["`env.ring.frames`"]),
        (vec!["--env", "ring", "--set", "env.ring.length_max=5000000000"], vec!["`env.ring.length_max`", "5000000000"]),
        (vec!["--env", "highway", "--set", "env.highway.noise_scaling=x"], vec!["`env.highway"]),
        (vec!["--env", "ant-reacher", "--set", "env.model=/tmp"], vec!["`env.model`", "is a folder"]),
        (vec!["--env", "ant-reacher", "--set", "env.model=/dev/null"], vec!["`env.model`", "not a regular file"]),
    ] {
        let mut a = vec!["train", "--out", o];
        a.extend(args);
        refused(&run(&a), &needles);
    }
    // A checkpoint that cannot be read: its path and reason, once.
    let r = tmp("messages-run");
    assert!(train(&r, 2).status.success());
    std::fs::remove_file(r.join("checkpoint.bin")).unwrap();
    std::fs::create_dir_all(r.join("checkpoint.bin")).unwrap();
    let e = refused(&run(&["eval", r.to_str().unwrap()]), &["checkpoint.bin"]);
    assert!(!e.contains("os error"), "{e}");
    refused(&run(&["eval", "/no/such/run"]), &["/no/such/run", "no such run folder"]);
    let _ = std::fs::remove_dir_all(&r);
}

/// The names a run writes, each at its own or its temporary name, where a link may be planted.
const RUN_FILE_LINKS: &[&str] = &[
    ".hacesak.lock",
    "metrics.csv.tmp",
    "checkpoint.bin.tmp",
    "config.toml.tmp",
    "summary.json.tmp",
    "curve.svg.tmp",
    "checkpoint.bin",
    "metrics.csv",
    "summary.json",
    "curve.svg",
    "tb",
];

fn is_link(p: &Path) -> bool {
    std::fs::symlink_metadata(p).is_ok_and(|m| m.file_type().is_symlink())
}

#[test]
fn no_run_file_is_written_through_a_link() {
    let base = tmp("links");
    std::fs::create_dir_all(&base).unwrap();
    let victim = base.join("victim");
    let u = base.join("u");
    assert!(train(&u, 4).status.success());
    let pristine = base.join("pristine");
    std::fs::rename(&u, &pristine).unwrap();
    for name in RUN_FILE_LINKS {
        let _ = std::fs::remove_dir_all(&u);
        copy_dir(&pristine, &u);
        std::fs::write(&victim, b"precious").unwrap();
        let at = u.join(name);
        if at.is_dir() {
            std::fs::remove_dir_all(&at).unwrap();
        } else {
            let _ = std::fs::remove_file(&at);
        }
        let to = if *name == "tb" { base.clone() } else { victim.clone() };
        std::os::unix::fs::symlink(&to, &at).unwrap();
        let o = bin().args(["train", "--resume"]).arg(&u).args(["--episodes", "6"]).output().unwrap();
        // The last line is the error (the run may have started training before it came to the file).
        let err = String::from_utf8_lossy(&o.stderr).trim().lines().last().unwrap_or("").to_string();
        assert!(!o.status.success() && err.contains(name) && err.contains("symbolic link"), "{name}: {err}");
        assert!(!err.contains("panicked"), "{err}");
        assert_eq!(std::fs::read(&victim).unwrap(), b"precious", "{name}: {err}");
        assert!(is_link(&at), "{name}: the link is left as it is");
        for f in ["checkpoint.bin", "metrics.csv", "config.toml"] {
            assert!(*name == f || !is_link(&u.join(f)), "{name}: {f} became a link");
        }
    }
    let _ = std::fs::remove_dir_all(&base);
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let dst = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &dst);
        } else {
            std::fs::copy(e.path(), dst).unwrap();
        }
    }
}

fn mkfifo(p: &Path) {
    let c = std::ffi::CString::new(p.as_os_str().as_encoded_bytes()).unwrap();
    // SAFETY: a NUL-terminated path we own.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o644) }, 0, "mkfifo {}", p.display());
}

/// A character device (as root, like CI: a copy of /dev/null's node) or, without root, a named pipe: either is
/// something that no output may replace.
fn special_file(p: &Path) -> &'static str {
    let c = std::ffi::CString::new(p.as_os_str().as_encoded_bytes()).unwrap();
    // SAFETY: a NUL-terminated path we own; makedev(1, 3) is /dev/null's device number.
    if unsafe { libc::mknod(c.as_ptr(), libc::S_IFCHR | 0o666, libc::makedev(1, 3)) } == 0 {
        "is a device"
    } else {
        mkfifo(p);
        "is a named pipe"
    }
}

fn is_regular(p: &Path) -> bool {
    std::fs::symlink_metadata(p).is_ok_and(|m| m.file_type().is_file())
}

#[test]
fn outputs_replace_neither_devices_nor_the_users_files_and_readers_write_nothing_into_a_run() {
    let base = tmp("outputs");
    std::fs::create_dir_all(&base).unwrap();
    let u = base.join("u");
    assert!(train(&u, 2).status.success());
    let before: Vec<_> = {
        let mut v: Vec<_> = std::fs::read_dir(&u).unwrap().map(|e| e.unwrap().file_name()).collect();
        v.sort();
        v
    };
    // A device or a pipe at --out.
    let dev = base.join("dev");
    let kind = special_file(&dev);
    for args in [
        vec!["plot-episode".to_string(), u.display().to_string(), "--out".into(), dev.display().to_string()],
        vec!["explore".into(), "--episodes".into(), "1".into(), "--out".into(), dev.display().to_string()],
        vec!["bench".into(), "--episodes".into(), "1".into(), "--json".into(), dev.display().to_string()],
    ] {
        let o = bin().args(&args).output().unwrap();
        refused(&o, &["dev", kind]);
        assert!(!is_regular(&dev), "{args:?}: replaced");
    }
    // A file of the user's at --out is left as it is; a picture of ours is replaced.
    let mine = base.join("mine.png");
    std::fs::write(&mine, b"\x89PNG\r\n\x1a\nthe user's").unwrap();
    let o = bin().arg("plot-episode").arg(&u).arg("--out").arg(&mine).output().unwrap();
    refused(&o, &["mine.png", "not written by hacesak"]);
    assert_eq!(std::fs::read(&mine).unwrap(), b"\x89PNG\r\n\x1a\nthe user's");
    let ours = base.join("ours.png");
    for _ in 0..2 {
        let o = bin().arg("plot-episode").arg(&u).arg("--out").arg(&ours).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    // The report: a folder of the user's, or `/`, is refused; the default for a run folder is outside it.
    let theirs = base.join("theirs");
    std::fs::create_dir_all(&theirs).unwrap();
    std::fs::write(theirs.join("report.md"), b"my notes").unwrap();
    refused(&bin().arg("report").arg(&u).arg("--out").arg(&theirs).output().unwrap(), &["theirs", "did not write"]);
    assert_eq!(std::fs::read(theirs.join("report.md")).unwrap(), b"my notes");
    assert!(!theirs.join("evaluations.csv").exists());
    refused(&run(&["report", u.to_str().unwrap(), "--out", "/"]), &["did not write"]);
    for _ in 0..2 {
        let o = bin().current_dir(&base).arg("report").arg(&u).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    assert!(base.join("u-report/report.md").is_file());
    // plot-episode's default goes to the current folder.
    let o = bin().current_dir(&base).arg("plot-episode").arg(&u).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(base.join("u-episode.png").is_file());
    let mut after: Vec<_> = std::fs::read_dir(&u).unwrap().map(|e| e.unwrap().file_name()).collect();
    after.sort();
    assert_eq!(before, after, "readers wrote into the run folder");
    let _ = std::fs::remove_dir_all(&base);
}

/// A run of [`TINY`] killed (SIGKILL) at `point` (`HACESAK_KILL_AT`) and then resumed to its budget: its
/// metrics, but for the wall clock, against the uninterrupted run's.
fn killed_and_resumed(base: &Path, point: &str, reference: &str) -> Result<(), String> {
    let d = base.join(point.replace(':', "-"));
    let o = bin()
        .arg("train")
        .args(TINY)
        .args(["--episodes", "4", "--out"])
        .arg(&d)
        .env(hacesak_runner::files::FAILPOINT_VAR, point)
        .output()
        .unwrap();
    use std::os::unix::process::ExitStatusExt;
    if o.status.signal() != Some(libc::SIGKILL) {
        return Err(format!("{point}: the run was not killed there ({})", o.status));
    }
    {
        let mut r = bin().args(["train", "--resume"]).arg(&d).output().unwrap();
        let said = String::from_utf8_lossy(&r.stderr).to_string();
        if !r.status.success() && said.contains("holds no run yet") {
            // Killed before its config.toml was written: the folder counts as empty, and the same command
            // trains it.
            r = bin().arg("train").args(TINY).args(["--episodes", "4", "--out"]).arg(&d).output().unwrap();
        }
        if !r.status.success() {
            return Err(format!("{point}: resume failed: {}", String::from_utf8_lossy(&r.stderr)));
        }
    }
    let m = std::fs::read_to_string(d.join("metrics.csv")).map_err(|e| format!("{point}: metrics.csv: {e}"))?;
    if without_wall_clock(&m) != reference {
        return Err(format!("{point}: metrics differ from the uninterrupted run's:\n{m}"));
    }
    let left: Vec<String> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect();
    if !left.is_empty() {
        return Err(format!("{point}: temporary files left after the resumed run ended: {left:?}"));
    }
    Ok(())
}

/// A metrics.csv without its wall-clock column.
fn without_wall_clock(m: &str) -> String {
    let wall = m.lines().next().unwrap_or("").split(',').position(|c| c == "wall_s").unwrap_or(usize::MAX);
    m.lines()
        .map(|l| l.split(',').enumerate().filter(|(i, _)| *i != wall).map(|(_, f)| f).collect::<Vec<_>>().join(","))
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn a_kill_at_any_write_up_to_past_the_first_checkpoint_leaves_a_folder_that_resumes_to_the_same_metrics() {
    let base = tmp("kills");
    std::fs::create_dir_all(&base).unwrap();
    let r = base.join("reference");
    assert!(bin().arg("train").args(TINY).args(["--episodes", "4", "--out"]).arg(&r).status().unwrap().success());
    let reference = without_wall_clock(&std::fs::read_to_string(r.join("metrics.csv")).unwrap());
    // Writes up to the first checkpoint's results: config.toml; the results of episode 0 (metrics.csv,
    // curve.svg, TensorBoard, summary.json); checkpoint.bin at episode 2, then its results: 10 writes.
    let points: Vec<String> = ["create", "write", "rename", "renamed"]
        .iter()
        .flat_map(|p| (1..=11).map(move |n| format!("{p}:{n}")))
        .collect();
    let failures: Vec<String> = std::thread::scope(|s| {
        let chunks: Vec<_> = points
            .chunks(points.len().div_ceil(2))
            .map(|c| {
                let (base, reference) = (&base, &reference);
                s.spawn(move || {
                    c.iter().filter_map(|p| killed_and_resumed(base, p, reference).err()).collect::<Vec<_>>()
                })
            })
            .collect();
        chunks.into_iter().flat_map(|h| h.join().unwrap()).collect()
    });
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn a_damaged_metrics_csv_is_refused_on_resume_naming_its_line_and_left_as_it_is() {
    let u = tmp("metrics");
    assert!(train(&u, 4).status.success());
    let good = std::fs::read(u.join("metrics.csv")).unwrap();
    let lines = good.iter().filter(|&&b| b == b'\n').count();
    for (extra, why) in [(&b"garbage\n"[..], "fields"), (&b"\xff"[..], "not UTF-8")] {
        let bad = [good.as_slice(), extra].concat();
        std::fs::write(u.join("metrics.csv"), &bad).unwrap();
        let o = bin().args(["train", "--resume"]).arg(&u).args(["--episodes", "6"]).output().unwrap();
        refused(&o, &["metrics.csv", &format!("line {}", lines + 1), why]);
        assert_eq!(std::fs::read(u.join("metrics.csv")).unwrap(), bad, "left as it is");
    }
    std::fs::write(u.join("metrics.csv"), &good).unwrap();
    let o = bin().args(["train", "--resume"]).arg(&u).args(["--episodes", "6"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let _ = std::fs::remove_dir_all(&u);
}

#[test]
fn checkpoint_headers_with_impossible_counters_are_refused() {
    use hacesak_runner::checkpoint;
    let u = tmp("header");
    assert!(train(&u, 4).status.success());
    let path = u.join("checkpoint.bin");
    let good = std::fs::read(&path).unwrap();
    let (h, sections) = checkpoint::decode(&path, &good).unwrap();
    let cases: Vec<(&str, checkpoint::Header)> = vec![
        ("steps", checkpoint::Header { env_steps: u64::MAX, ..h.clone() }),
        ("successes", checkpoint::Header { train_window: (usize::MAX, 0), ..h.clone() }),
        ("next evaluation", checkpoint::Header { next_eval: 0, ..h.clone() }),
        ("updates are due", checkpoint::Header { pending_updates: 1_000_000_000_000_000, ..h.clone() }),
        ("budget", checkpoint::Header { train_episodes: 1 << 40, ..h.clone() }),
        ("s of training", checkpoint::Header { wall_s: -1.0, ..h.clone() }),
    ];
    for (what, bad) in cases {
        // The CRC is valid: only the counters are wrong.
        let bytes = checkpoint::encode(bad, &sections);
        std::fs::write(&path, &bytes).unwrap();
        let o = bin().args(["train", "--resume"]).arg(&u).output().unwrap();
        refused(&o, &["checkpoint.bin", "corrupt checkpoint", what]);
        assert_eq!(std::fs::read(&path).unwrap(), bytes, "{what}: left as it is");
    }
    let _ = std::fs::remove_dir_all(&u);
}

#[test]
fn run_files_that_are_links_pipes_or_too_large_are_refused_without_reading_them() {
    let u = tmp("runfiles");
    assert!(train(&u, 4).status.success());
    let ck = u.join("checkpoint.bin");
    let good = std::fs::read(&ck).unwrap();
    // A sparse checkpoint far larger than this run can write, refused by its size.
    std::fs::remove_file(&ck).unwrap();
    std::fs::File::create(&ck).unwrap().set_len(6 << 30).unwrap();
    refused(&run(&["train", "--resume", u.to_str().unwrap()]), &["checkpoint.bin", "more than"]);
    refused(&run(&["eval", u.to_str().unwrap()]), &["checkpoint.bin", "more than"]);
    std::fs::remove_file(&ck).unwrap();
    std::os::unix::fs::symlink("/dev/zero", &ck).unwrap();
    refused(&run(&["train", "--resume", u.to_str().unwrap()]), &["checkpoint.bin", "symbolic link"]);
    std::fs::remove_file(&ck).unwrap();
    std::fs::write(&ck, &good).unwrap();
    let m = u.join("metrics.csv");
    std::fs::remove_file(&m).unwrap();
    mkfifo(&m);
    refused(&run(&["train", "--resume", u.to_str().unwrap(), "--episodes", "6"]), &["metrics.csv", "named pipe"]);
    std::fs::remove_file(&m).unwrap();
    std::os::unix::fs::symlink("/dev/zero", &m).unwrap();
    refused(&run(&["train", "--resume", u.to_str().unwrap(), "--episodes", "6"]), &["metrics.csv", "symbolic link"]);
    let _ = std::fs::remove_dir_all(&u);
}

#[test]
fn a_pipe_with_no_writer_is_refused_instead_of_waited_on() {
    let base = tmp("fifo");
    std::fs::create_dir_all(&base).unwrap();
    let f = base.join("fifo");
    mkfifo(&f);
    let fs = f.to_str().unwrap().to_string();
    let u = base.join("u");
    std::thread::scope(|s| {
        let runs = [
            vec!["train".to_string(), "--config".into(), fs.clone(), "--out".into(), u.display().to_string()],
            vec!["sweep".into(), fs.clone()],
            vec!["report".into(), base.display().to_string(), "--baselines".into(), fs.clone()],
        ];
        for args in runs {
            s.spawn(move || {
                let o = bin().args(&args).output().unwrap();
                refused(&o, &["fifo", "gave nothing"]);
            });
        }
    });
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn the_report_says_which_runs_it_leaves_out_and_never_tables_a_success_that_is_not_a_share() {
    let base = tmp("report-damaged");
    let good = base.join("good");
    assert!(train(&good, 2).status.success());
    let m = std::fs::read_to_string(good.join("metrics.csv")).unwrap();
    // One run whose metrics.csv has a garbage line, one whose last success is NaN.
    for (name, text) in [
        ("garbled", format!("{m}garbage\n")),
        ("nan", {
            let mut lines: Vec<String> = m.lines().map(String::from).collect();
            let at = lines[0].split(',').position(|c| c == "success_final_l2").unwrap();
            let last = lines.len() - 1;
            let mut f: Vec<String> = lines[last].split(',').map(String::from).collect();
            f[at] = "NaN".into();
            lines[last] = f.join(",");
            lines.join("\n") + "\n"
        }),
    ] {
        let d = base.join(name);
        copy_dir(&good, &d);
        std::fs::write(d.join("metrics.csv"), text).unwrap();
    }
    let out = tmp("report-damaged-out");
    let o = bin().arg("report").arg(&base).arg("--out").arg(&out).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("garbled/metrics.csv: line") && err.contains("nan/metrics.csv: line"), "{err}");
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("Runs: 1 ") && md.contains("**Left out** (2"), "{md}");
    let _ = std::fs::remove_dir_all(&base);
    let _ = std::fs::remove_dir_all(&out);
}
