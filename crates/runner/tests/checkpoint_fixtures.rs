//! Checkpoints written by an older build still resume exactly: each run folder of `tests/fixtures/checkpoints`
//! (see its README: stopped mid-run by the build of commit `e3ef50a`) is resumed to its end, and its
//! `metrics.csv` must equal, in every column but `wall_s`, that build's uninterrupted run
//! (`expected-metrics.csv`) and this build's run of the same `config.toml` from scratch. The columns that build did
//! not write (the actor probe's) are NaN in the rows its checkpoint held and equal to the run from scratch after.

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

/// `metrics.csv`: its header and its rows, field by field.
fn table(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines().map(|l| l.split(',').map(str::to_string).collect::<Vec<_>>());
    let header = lines.next().unwrap();
    (header, lines.collect())
}

/// The lines of `t` with the columns `names` only, in that order.
fn project(t: &(Vec<String>, Vec<Vec<String>>), names: &[String]) -> Vec<String> {
    let at: Vec<usize> = names
        .iter()
        .map(|n| t.0.iter().position(|c| c == n).unwrap_or_else(|| panic!("no column {n} in {:?}", t.0)))
        .collect();
    t.1.iter().map(|row| at.iter().map(|&i| row[i].as_str()).collect::<Vec<_>>().join(",")).collect()
}

/// The actor probe's columns (`saturated_i`, `goal_sensitivity_i`), which the fixtures' build did not write.
fn is_probe_column(c: &str) -> bool {
    ["saturated_", "goal_sensitivity_"].iter().any(|p| c.strip_prefix(p).is_some_and(|i| i.parse::<usize>().is_ok()))
}

fn resumes_exactly(name: &str, pending_updates: usize) {
    let src = fixture(name);
    let tmp = std::env::temp_dir().join(format!("hacesak-fixture-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let (resumed, scratch) = (tmp.join("resumed"), tmp.join("scratch"));
    copy_dir(&src, &resumed);

    // The fixture is what it claims: a checkpoint mid-run, with the round of updates it says due.
    let (h, sections) = checkpoint::read(&src.join("checkpoint.bin"), u64::MAX).unwrap();
    let text = std::fs::read_to_string(src.join("config.toml")).unwrap();
    let cfg = RunConfig::from_toml("config.toml", &text).unwrap();
    assert!(h.train_episodes > 0 && h.train_episodes < cfg.train.episodes, "{name}: at {}", h.train_episodes);
    assert_eq!(h.pending_updates, pending_updates, "{name}: updates due at the checkpoint");

    let mut t = Trainer::resume(resumed.clone(), None).unwrap_or_else(|e| panic!("{name}: resume: {e}"));
    assert!(!t.restarted(), "{name}: resumed from its checkpoint");
    let s = t.run(true, &mut |_| {}).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert!(s.finished && s.train_episodes == cfg.train.episodes, "{name}: {s:?}");
    drop(t);
    Trainer::create(cfg.clone(), scratch.clone()).unwrap().run(true, &mut |_| {}).unwrap();

    // Every column the fixture's build wrote but `wall_s` is equal.
    let expected = table(&src.join("expected-metrics.csv"));
    let (resumed, scratch) = (table(&resumed.join("metrics.csv")), table(&scratch.join("metrics.csv")));
    let old: Vec<String> = expected.0.iter().filter(|c| *c != "wall_s").cloned().collect();
    assert_eq!(project(&resumed, &old), project(&expected, &old), "{name}: resumed");
    assert_eq!(project(&scratch, &old), project(&expected, &old), "{name}: from scratch");
    // The actor probe's columns, new since: NaN in the rows the old build's checkpoint held (it measured
    // nothing), then the same as from scratch, since the probe draws from a stream of its own.
    let probe: Vec<String> = scratch.0.iter().filter(|c| is_probe_column(c)).cloned().collect();
    assert_eq!(probe.len(), 2 * cfg.levels, "{name}: {:?}", scratch.0);
    assert!(expected.0.iter().all(|c| !is_probe_column(c)), "{name}: the fixture predates the probe");
    let (r, f) = (project(&resumed, &probe), project(&scratch, &probe));
    let held = checkpoint::Sections::decode(sections, cfg.levels).and_then(|s| s.metrics).expect("metrics rows");
    let before = String::from_utf8(held).unwrap().lines().count() - 1;
    assert!(before > 0 && before < r.len(), "{name}: {before} of {} rows from the checkpoint", r.len());
    for (k, (a, b)) in r.iter().zip(&f).enumerate() {
        if k < before {
            assert!(a.split(',').all(|v| v == "NaN"), "{name}: row {k} came from the old checkpoint: {a}");
        } else {
            assert_eq!(a, b, "{name}: row {k}");
        }
    }
    // From scratch, a level is probed once its buffer holds something, and not before.
    for (k, row) in scratch.1.iter().enumerate() {
        for (c, v) in scratch.0.iter().zip(row).filter(|(c, _)| is_probe_column(c)) {
            let level = c.rsplit('_').next().unwrap();
            let buffer = &row[scratch.0.iter().position(|b| *b == format!("buffer_{level}")).unwrap()];
            let v: f64 = v.parse().unwrap();
            assert_eq!(v.is_finite(), buffer != "0", "{name}: row {k}: {c} {v} with buffer {buffer}");
        }
    }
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
