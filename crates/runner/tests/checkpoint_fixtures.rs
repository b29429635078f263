//! Checkpoints written by an older build still resume exactly: each run folder of `tests/fixtures/checkpoints`
//! (see its README: stopped mid-run by the build of commit `e3ef50a`) is resumed to its end, and its
//! `metrics.csv` must equal, in every column but `wall_s`, that build's uninterrupted run
//! (`expected-metrics.csv`) and this build's run of the same `config.toml` from scratch.

use std::path::{Path, PathBuf};

use hacesak_runner::checkpoint;
use hacesak_runner::{RunConfig, Trainer};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/checkpoints").join(name)
}

/// A fresh copy of `src` under the temporary folder (the fixture itself is never written to).
fn copy_dir(src: &Path, dst: &Path) {
    std::fs::create_dir_all(dst).unwrap();
    for e in std::fs::read_dir(src).unwrap() {
        let e = e.unwrap();
        let to = dst.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &to);
        } else {
            std::fs::copy(e.path(), &to).unwrap();
        }
    }
}

/// `metrics.csv`'s lines without the `wall_s` column.
fn without_wall(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let wall = header.iter().position(|c| *c == "wall_s").unwrap();
    text.lines()
        .map(|l| l.split(',').enumerate().filter(|(i, _)| *i != wall).map(|(_, f)| f).collect::<Vec<_>>().join(","))
        .collect()
}

fn resumes_exactly(name: &str, pending_updates: usize) {
    let src = fixture(name);
    let tmp = std::env::temp_dir().join(format!("hacesak-fixture-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let (resumed, scratch) = (tmp.join("resumed"), tmp.join("scratch"));
    copy_dir(&src, &resumed);

    // The fixture is what it claims: a checkpoint mid-run, with the round of updates it says due.
    let (h, _) = checkpoint::read(&src.join("checkpoint.bin"), u64::MAX).unwrap();
    let text = std::fs::read_to_string(src.join("config.toml")).unwrap();
    let cfg = RunConfig::from_toml("config.toml", &text).unwrap();
    assert!(h.train_episodes > 0 && h.train_episodes < cfg.train.episodes, "{name}: at {}", h.train_episodes);
    assert_eq!(h.pending_updates, pending_updates, "{name}: updates due at the checkpoint");

    let mut t = Trainer::resume(resumed.clone(), None).unwrap_or_else(|e| panic!("{name}: resume: {e}"));
    assert!(!t.restarted(), "{name}: resumed from its checkpoint");
    let s = t.run(true, &mut |_| {}).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert!(s.finished && s.train_episodes == cfg.train.episodes, "{name}: {s:?}");
    drop(t);
    Trainer::create(cfg, scratch.clone()).unwrap().run(true, &mut |_| {}).unwrap();

    let expected = without_wall(&src.join("expected-metrics.csv"));
    assert_eq!(without_wall(&resumed.join("metrics.csv")), expected, "{name}: resumed");
    assert_eq!(without_wall(&scratch.join("metrics.csv")), expected, "{name}: from scratch");
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn two_levels_resume_exactly() {
    resumes_exactly("hac-2l", 0);
}

#[test]
fn three_levels_resume_exactly() {
    resumes_exactly("hac-3l", 0);
}

#[test]
fn the_surprise_explorer_resumes_exactly() {
    resumes_exactly("hac-e-sak", 0);
}

#[test]
fn overlapped_updates_resume_exactly() {
    resumes_exactly("hac-e-sak-overlap", 10);
}
