//! Configuration goldens: every configuration the repository keeps or can make resolves exactly as it did when
//! the goldens were written (`tests/fixtures/config-goldens.txt`, made by the build of the commit that added
//! them, before the configuration code was split into schema, migrations and layered presets; issue 32).
//!
//! Three sets, each line `KIND NAME HASH` with the 64-bit FNV-1a hash of the resolved configuration's TOML
//! (`toml::to_string(&RunConfig)`, without the file's header lines):
//! - `kept`: every `config.toml` under `docs/` and `experiments/` read as a run folder's (`RunConfig::from_toml`);
//! - `preset`: every registered task × level count 1–4 × exploration revision 1–3 × variant, resolved from flags;
//! - `experiment`: every run of every experiment file under `experiments/`, as `hacesak sweep` resolves it.
//!
//! A difference, or a configuration of the goldens that is gone, names the configuration (those added since have
//! no "before" and are not compared); `HACESAK_WRITE_GOLDENS=PATH` writes the current build's lines to PATH
//! (never over the fixture itself) to compare with a line-by-line diff.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use hacesak_runner::RunConfig;
use hacesak_runner::config::Overrides;
use hacesak_runner::sweep::Experiment;

fn fnv(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3))
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn hash(cfg: &RunConfig) -> String {
    format!("{:016x}", fnv(&toml::to_string(cfg).expect("a resolved configuration serializes")))
}

fn files(dir: &Path, pick: &dyn Fn(&Path) -> bool, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        let p = e.path();
        if e.file_type().is_ok_and(|t| t.is_dir()) {
            files(&p, pick, out);
        } else if pick(&p) {
            out.push(p);
        }
    }
}

fn rel(p: &Path) -> String {
    p.strip_prefix(root()).unwrap_or(p).display().to_string().replace("/./", "/")
}

fn current() -> BTreeMap<String, String> {
    let mut lines = BTreeMap::new();
    let mut kept = Vec::new();
    for d in ["docs", "experiments"] {
        files(&root().join(d), &|p| p.file_name().is_some_and(|n| n == "config.toml"), &mut kept);
    }
    assert!(kept.len() > 400, "the repository keeps its run folders ({} config.toml found)", kept.len());
    for p in kept {
        let text = std::fs::read_to_string(&p).unwrap();
        let cfg = RunConfig::from_toml(&p.display().to_string(), &text)
            .unwrap_or_else(|e| panic!("{}: a kept configuration no longer reads: {e}", rel(&p)));
        lines.insert(format!("kept {}", rel(&p)), hash(&cfg));
    }
    let variants = hacesak_runner::variants::names();
    for (task, _) in hacesak_envs::list() {
        for levels in 1..=4 {
            for revision in 1..=3 {
                for v in &variants {
                    let sets = vec![
                        format!("env=\"{task}\""),
                        format!("variant=\"{v}\""),
                        format!("levels={levels}"),
                        format!("hac.exploration_revision={revision}"),
                    ];
                    let o = Overrides { sets, ..Default::default() };
                    let name = format!("preset {task}/{v}/{levels}/{revision}");
                    let h = match RunConfig::resolve(&o) {
                        Ok(cfg) => hash(&cfg),
                        Err(e) => format!("refused:{:016x}", fnv(&e.to_string())),
                    };
                    lines.insert(name, h);
                }
            }
        }
    }
    let mut exps = Vec::new();
    files(&root().join("experiments"), &|p| p.extension().is_some_and(|e| e == "toml"), &mut exps);
    for p in exps {
        let e = Experiment::load(&p, Some(Path::new("/nonexistent")))
            .unwrap_or_else(|e| panic!("{}: an experiment no longer loads: {e}", rel(&p)));
        for r in &e.runs {
            lines.insert(format!("experiment {}:{}", rel(&p), r.name), hash(&r.cfg));
        }
    }
    lines
}

#[test]
fn every_configuration_resolves_as_before() {
    let now = current();
    let text: String = now.iter().map(|(k, v)| format!("{k} {v}\n")).collect();
    if let Ok(path) = std::env::var("HACESAK_WRITE_GOLDENS") {
        let fixture = root().join("crates/runner/tests/fixtures/config-goldens.txt");
        let same = match (std::fs::canonicalize(&path), std::fs::canonicalize(&fixture)) {
            (Ok(a), Ok(b)) => a == b,
            _ => false,
        };
        assert!(!same, "HACESAK_WRITE_GOLDENS writes elsewhere than the fixture");
        std::fs::write(&path, &text).unwrap();
    }
    let golden = std::fs::read_to_string(root().join("crates/runner/tests/fixtures/config-goldens.txt")).unwrap();
    let golden: BTreeMap<String, String> =
        golden.lines().filter_map(|l| l.rsplit_once(' ').map(|(k, v)| (k.to_string(), v.to_string()))).collect();
    let mut diffs = Vec::new();
    for (k, v) in &golden {
        match now.get(k) {
            None => diffs.push(format!("{k}: gone")),
            Some(n) if n != v => diffs.push(format!("{k}: {v} before, {n} now")),
            _ => {}
        }
    }
    // Configurations made since (runs kept, experiments and tasks added) have no "before": they are not
    // compared until the goldens are written again.
    assert!(diffs.is_empty(), "{} configurations resolve differently:\n{}", diffs.len(), diffs.join("\n"));
}
