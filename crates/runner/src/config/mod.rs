//! The run configuration: one typed TOML schema with defaults and layered presets.
//!
//! Resolution order (later wins): built-in defaults → the task's preset for its level count [HAC §1.11] and
//! parameters → the exploration revision's → the variant's → the `--config` file (brought to the current format)
//! → command-line flags → `--set key=value` overrides. Every key the user gives must exist in the schema
//! (unknown keys are rejected, naming the key); every value is range-checked, naming the key. The resolved
//! configuration is written as `config.toml` in the run folder, with its format's version, and is enough to
//! reproduce the run.
//!
//! | module | what |
//! |---|---|
//! | [`schema`] | the typed configuration ([`RunConfig`], [`TrainConfig`], [`EnvSel`]), its range checks, its text |
//! | [`presets`] | the layers of presets: the task's, the revision's, the variant's |
//! | [`resolve`] | the user's settings over the presets ([`RunConfig::resolve`], [`Overrides`]) |
//! | [`migrate`] | `config.toml`'s format versions ([`SCHEMA`]) and the migrations from older ones |

use toml::{Table, Value};

use hacesak_env::InvalidValue;

pub mod keys;
pub mod migrate;
pub mod presets;
pub mod resolve;
pub mod schema;

pub use migrate::SCHEMA;
pub use presets::preset;
pub use resolve::{Overrides, parse_set};
pub use schema::{EnvSel, RunConfig, TrainConfig, with_episodes};

/// A configuration error, naming the key at fault.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// A key not in the schema (quoted cut to [`MAX_QUOTED`] characters).
    #[error("unknown config key `{}`", quote(.0))]
    UnknownKey(String),
    /// A value of the wrong type or outside its range.
    #[error(transparent)]
    Invalid(#[from] InvalidValue),
    /// A `--set` that is not `key=value`.
    #[error("`--set {}`: expected key=value", quote(.0))]
    BadSet(String),
    /// The TOML could not be parsed (one line, of bounded length: see [`toml_message`]).
    #[error("config {origin}: {}", one_line(msg))]
    Parse {
        /// Where it came from.
        origin: String,
        /// The parser's message.
        msg: String,
    },
}

/// A [`ConfigError::Invalid`] naming `key` (the message on one line, of bounded length: [`one_line`]).
pub fn invalid(key: &str, msg: impl Into<String>) -> ConfigError {
    ConfigError::Invalid(InvalidValue::new(quote(key), one_line(&msg.into())))
}

/// The most characters of a key or value of the user's that an error message quotes; the rest is cut.
pub const MAX_QUOTED: usize = 80;
/// The most characters of one error message; the rest is cut.
pub const MAX_MESSAGE: usize = 1_000;

/// `s` as an error message quotes it: cut to [`MAX_QUOTED`] characters, saying how long it was.
pub fn quote(s: &str) -> String {
    let n = s.chars().count();
    if n <= MAX_QUOTED {
        return s.to_string();
    }
    // The whole quote fits in MAX_QUOTED, so that quoting it again leaves it as it is.
    let tail = format!("… ({n} characters)");
    let head: String = s.chars().take(MAX_QUOTED - tail.chars().count()).collect();
    format!("{head}{tail}")
}

/// `msg` as one line of bounded length: its lines joined by spaces, every backquoted span cut by [`quote`],
/// and the whole cut to about [`MAX_MESSAGE`] characters in its middle (its end often says what to do).
pub fn one_line(msg: &str) -> String {
    let flat = msg.lines().map(str::trim).filter(|l| !l.is_empty()).collect::<Vec<_>>().join(" ");
    let mut out = String::with_capacity(flat.len().min(MAX_MESSAGE + 16));
    for (i, part) in flat.split('`').enumerate() {
        if i > 0 {
            out.push('`');
        }
        // The odd parts are quoted (an unclosed last quote included).
        if i % 2 == 1 { out.push_str(&quote(part)) } else { out.push_str(part) }
    }
    let n = out.chars().count();
    if n > MAX_MESSAGE {
        let keep_end = MAX_MESSAGE / 5;
        let head: String = out.chars().take(MAX_MESSAGE - keep_end).collect();
        let tail: String = out.chars().skip(n - keep_end).collect();
        out = format!("{head} … {tail}");
    }
    out
}

/// A TOML parse or deserialization error of `text` on one line: where (line and column, and the key of that
/// line when it has one), and the parser's message, bounded ([`one_line`]); the input is not echoed. An integer
/// beyond TOML's range says the range.
pub fn toml_message(text: &str, e: &toml::de::Error) -> String {
    let mut msg = one_line(e.message());
    if msg.contains("value was too large") || msg.contains("value was too small") {
        msg.push_str(&format!("; an integer is from {} to {}", i64::MIN, i64::MAX));
    }
    let Some(span) = e.span() else { return msg };
    let start = span.start.min(text.len());
    let start = (0..=start).rev().find(|i| text.is_char_boundary(*i)).unwrap_or(0);
    let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
    let line = text[..start].matches('\n').count() + 1;
    let column = text[line_start..start].chars().count() + 1;
    // The key of the `key = value` line at fault, unless the message names it.
    let line_text = text[line_start..].lines().next().unwrap_or("");
    let key = line_text
        .split_once('=')
        .map(|(k, _)| quote(k.trim()))
        .filter(|k| !k.is_empty() && !k.starts_with(['[', '#']) && !msg.contains(&format!("`{k}`")))
        .map(|k| format!(" (`{k}`)"))
        .unwrap_or_default();
    format!("line {line}, column {column}{key}: {msg}")
}

/// The most a seed may be (`seed`, `--seed`, an experiment's `seeds`): the largest TOML integer, as a run's
/// `config.toml` stores it.
pub const MAX_SEED: u64 = i64::MAX as u64;

/// The revision of the exploration rule a new run gets (`hac.exploration_revision`): revision 3, the method
/// (`docs/reference/algorithm.md` §3–5: revision 2's synchronized rule with §4.1's surprise explorer). Revision 2 (the
/// literal reading of the surprise explorer) and revision 1 (the first reading of the synchronized rule; a
/// `config.toml` without the key) are kept for the runs made under them and selectable by the key.
pub const DEFAULT_REVISION: u8 = 3;

/// The revisions of the exploration rule.
pub const REVISIONS: std::ops::RangeInclusive<i64> = 1..=3;

/// The most greedy episodes of one evaluation (`train.eval_episodes`, `hacesak eval --episodes`).
pub const MAX_EVAL_EPISODES: usize = 1_000_000;
/// The most training episodes of a run (`train.episodes`).
pub const MAX_EPISODES: usize = 1_000_000_000;
/// The most environments advanced together (`train.envs`, `train.eval_envs`).
pub const MAX_ENVS: usize = 65_536;
/// The most threads (`train.threads`).
pub const MAX_THREADS: usize = 1_024;

/// Deserializes `v` as `T`, naming the key at fault (`prefix` first) in the error ([`key_error`]).
pub(crate) fn deserialize<T: serde::de::DeserializeOwned>(v: Value, prefix: &str) -> Result<T, ConfigError> {
    serde_path_to_error::deserialize::<_, T>(v)
        .map_err(|e| key_error(prefix, &e.path().to_string(), e.inner().message()))
}

/// A deserialization error at serde's `path` under `prefix` (`.`: the value itself) as a configuration error
/// naming its key. Messages that already name their key (`` `env.ring`: … ``, from [`EnvSel`]) are kept as
/// they are.
pub(crate) fn key_error(prefix: &str, path: &str, msg: &str) -> ConfigError {
    let msg = plain_types(msg);
    if let Some(key) = msg.strip_prefix("unknown config key `").and_then(|r| r.strip_suffix('`')) {
        return ConfigError::UnknownKey(key.to_string());
    }
    if let Some((key, m)) = msg.strip_prefix('`').and_then(|r| r.split_once("`: ")) {
        return invalid(key, m);
    }
    let key = match (prefix.is_empty(), path) {
        (_, ".") => prefix.to_string(),
        (true, p) => p.to_string(),
        (false, p) => format!("{prefix}.{p}"),
    };
    invalid(&key, msg)
}

/// Parses a configuration's text into its table (the error on one line, naming where: [`toml_message`]).
fn parse(origin: &str, text: &str) -> Result<Table, ConfigError> {
    text.parse::<Table>().map_err(|e| ConfigError::Parse { origin: origin.into(), msg: toml_message(text, &e) })
}

/// serde's type names in words (`expected u32` → `expected an integer from 0 to 4294967295`).
fn plain_types(msg: &str) -> String {
    let mut m = msg.to_string();
    for (t, words) in [
        ("u32", format!("an integer from 0 to {}", u32::MAX)),
        ("u64", format!("an integer from 0 to {}", u64::MAX)),
        ("usize", "a non-negative integer".to_string()),
        ("f32", "a number".to_string()),
        ("f64", "a number".to_string()),
        ("a boolean", "true or false".to_string()),
    ] {
        m = m.replace(&format!("expected {t}"), &format!("expected {words}"));
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use hacesak_traffic::task::RingTaskParams;
    use std::path::Path;

    /// The task's parameters of a resolved configuration (given in full).
    fn params<T: serde::de::DeserializeOwned>(c: &RunConfig) -> T {
        assert!(!c.env.params.is_empty(), "{}: no parameters", c.env.name);
        Value::Table(c.env.params.clone()).try_into().unwrap()
    }

    fn ring(c: &RunConfig) -> RingTaskParams {
        params(c)
    }

    fn sets(s: &[&str]) -> Overrides {
        Overrides { sets: s.iter().map(|x| x.to_string()).collect(), ..Default::default() }
    }

    #[test]
    fn a_raised_budget_changes_the_episodes_line_only() {
        let c = RunConfig::resolve(&sets(&["env=pendulum"])).unwrap();
        let text = c.to_toml();
        let edited = with_episodes(&text, 1234).unwrap();
        let changed: Vec<(&str, &str)> = text.lines().zip(edited.lines()).filter(|(a, b)| a != b).collect();
        assert_eq!(changed, [("episodes = 400", "episodes = 1234")]);
        let back = RunConfig::from_toml("x", &edited).unwrap();
        assert_eq!(
            (back.train.episodes, RunConfig { train: TrainConfig { episodes: 400, ..back.train.clone() }, ..back }),
            (1234, c)
        );
        // `episodes` elsewhere (a task's own key of that name) is not the budget; no budget line: None.
        assert_eq!(with_episodes("[env.x]\nepisodes = 3\n", 9), None);
    }

    #[test]
    fn defaults_resolve_to_the_task_preset() {
        let c = RunConfig::resolve(&sets(&["env=pendulum"])).unwrap();
        assert_eq!((c.levels, c.hac.horizon, c.hac.episodes_to_store), (2, 32, 200));
        let c = RunConfig::resolve(&sets(&["env=pendulum", "variant=hac-3l"])).unwrap();
        assert_eq!((c.levels, c.hac.horizon), (3, 10));
        let c = RunConfig::resolve(&sets(&["variant=hac-e-sak", "levels=3"])).unwrap();
        assert_eq!((c.levels, c.hac.sync, c.hac.explorer), (3, true, hacesak_hac::explore::ExplorerKind::Surprise));
        let c = RunConfig::resolve(&sets(&["variant=hac-e-on"])).unwrap();
        assert_eq!((c.levels, c.hac.sync, c.hac.explorer), (2, false, hacesak_hac::explore::ExplorerKind::Ou));
    }

    #[test]
    fn each_revision_has_its_presets_and_gamma_follows_the_presets_rho() {
        use hacesak_hac::explore::SyncFallback;
        use hacesak_hac::surprise::SurpriseOutput;
        const REV2: &str = "hac.exploration_revision=2";
        // The default is revision 3; revision 1 keeps its own presets.
        let c = RunConfig::resolve(&sets(&["variant=hac-e-snn", "hac.exploration_revision=1"])).unwrap();
        assert_eq!((c.hac.exploration_revision, c.hac.sync_fallback), (1, SyncFallback::Greedy));
        assert_eq!((c.hac.perturb_prob.clone(), c.hac.min_buffer), (vec![0.5], 256));
        assert_eq!(c.hac.surprise.output, Some(SurpriseOutput::Perturbation));
        for (s, rev) in [(&["variant=hac-e-snn"][..], 3), (&["variant=hac-e-snn", REV2], 2)] {
            let c = RunConfig::resolve(&sets(s)).unwrap();
            assert_eq!((c.hac.exploration_revision, c.hac.sync_fallback), (rev, SyncFallback::Random));
            let output = (rev == 2).then_some(SurpriseOutput::Action);
            assert_eq!((c.hac.perturb_prob.clone(), c.hac.surprise.output), (vec![0.8], output));
            assert_eq!(c.hac.min_buffer, 1023, "a whole batch of 1024");
        }
        assert_eq!(DEFAULT_REVISION, 3);
        // Revisions 2 and 3 differ in the surprise explorer's settings only.
        let (mut r2, r3) = (preset("ur5-reacher", 2, 2).unwrap().0, preset("ur5-reacher", 2, 3).unwrap().0);
        assert_ne!(r2.surprise, r3.surprise);
        (r2.surprise, r2.exploration_revision) = (r3.surprise.clone(), 3);
        assert_eq!(r2, r3);
        let ant = RunConfig::resolve(&sets(&["variant=hac-e-sak", "env=ant-reacher", REV2])).unwrap();
        assert!((ant.hac.perturb_prob[0] - 0.7).abs() < 1e-12, "1 − ρ with the Ants' ρ = 0.3");
        // Of the preset: a ρ set by the user does not move γ; a γ set explicitly overrides it.
        let c = RunConfig::resolve(&sets(&["hac.random_action=0.5", REV2])).unwrap();
        assert_eq!(c.hac.perturb_prob, vec![0.8]);
        let c = RunConfig::resolve(&sets(&["hac.perturb_prob=[0.5]", "hac.sync_fallback=greedy", REV2])).unwrap();
        assert_eq!((c.hac.perturb_prob.clone(), c.hac.sync_fallback), (vec![0.5], SyncFallback::Greedy));
        let e = RunConfig::resolve(&sets(&["hac.exploration_revision=1", "hac.sync_fallback=random"]))
            .unwrap_err()
            .to_string();
        assert!(e.contains("hac.sync_fallback") && e.contains("revision 1"), "{e}");
        let e = RunConfig::resolve(&sets(&["hac.exploration_revision=4"])).unwrap_err().to_string();
        assert!(e.contains("hac.exploration_revision"), "{e}");
        let e = RunConfig::resolve(&sets(&["hac.sync_fallback=sideways"])).unwrap_err().to_string();
        assert!(e.contains("`hac.sync_fallback`") && e.contains("sideways"), "{e}");
    }

    /// New ring runs get formulation 2, task and training settings; `env.ring.formulation=1` gives the first;
    /// other tasks keep the preset's training settings.
    #[test]
    fn the_ring_defaults_to_formulation_2_and_formulation_1_is_one_key_away() {
        use hacesak_traffic::task::EndGoal;
        let two = RunConfig::resolve(&sets(&["env=ring"])).unwrap();
        let r = &ring(&two);
        assert_eq!((r.formulation, r.end_goal, r.sub_max, r.sub_threshold), (2, EndGoal::Mean, 6.0, 1.0));
        assert_eq!((two.hac.action_l2, two.hac.lr_actor, two.hac.lr_critic), (1.0, 1e-4, 1e-4));
        let one = RunConfig::resolve(&sets(&["env=ring", "env.ring.formulation=1"])).unwrap();
        assert_eq!(ring(&one), RingTaskParams::first());
        assert_eq!((one.hac.action_l2, one.hac.lr_actor, one.hac.lr_critic), (0.0, 1e-3, 1e-3));
        // A key set beside the formulation overrides its preset.
        let c = RunConfig::resolve(&sets(&["env=ring", "env.ring.sub_max=8", "hac.action_l2=0.5"])).unwrap();
        assert_eq!((ring(&c).sub_max, ring(&c).formulation), (8.0, 2));
        assert_eq!(c.hac.action_l2, 0.5);
        for bad in ["env.ring.formulation=3", "env.ring.formulation=0", "env.ring.formulation=\"two\""] {
            let e = RunConfig::resolve(&sets(&["env=ring", bad])).unwrap_err().to_string();
            assert!(e.contains("env.ring.formulation") && e.contains("1 and 2"), "{bad}: {e}");
        }
        for env in ["point-four-rooms", "highway", "pendulum"] {
            let c = RunConfig::resolve(&sets(&[&format!("env={env}")])).unwrap();
            assert_eq!((c.hac.action_l2, c.hac.lr_actor), (0.0, 1e-3), "{env}");
        }
        let e = RunConfig::resolve(&sets(&["env=highway", "env.ring.formulation=1"])).unwrap_err().to_string();
        assert!(e.contains("ring"), "{e}");
    }

    /// A ring `config.toml` written before `env.ring.formulation` existed keeps its meaning: keys it lacks take
    /// the values it ran with, and it is labelled by the formulation whose values it holds. Checked on the
    /// run folders kept in `docs/data/traffic`: the Figure-3 ring runs (formulation 2's values, set one by one
    /// in `experiments/traffic-figure3.toml`) and the first screen (the preset of the time).
    #[test]
    fn ring_configurations_written_before_the_formulation_key_keep_their_meaning() {
        use hacesak_traffic::task::EndGoal;
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let read = |rel: &str| {
            let text = std::fs::read_to_string(root.join(rel)).unwrap();
            assert!(!text.contains("formulation"), "{rel} is from before the key");
            (RunConfig::from_toml(rel, &text).unwrap(), text)
        };
        let (fig, fig_text) = read("docs/data/traffic/traffic-figure3/ring__hac-2l__0/config.toml");
        assert_eq!(ring(&fig).formulation, 2);
        // Resolving its experiment's settings today gives the same configuration, so the sweep resumes it.
        let mut o = sets(&[
            "env=ring",
            "variant=hac-2l",
            "seed=0",
            "hac.exploration_revision=2",
            "hac.action_l2=1",
            "hac.lr_actor=1e-4",
            "hac.lr_critic=1e-4",
            "env.ring.end_goal=mean",
            "env.ring.end_thresholds=[0.2, 0.5]",
            "env.ring.sub_max=6",
            "env.ring.sub_threshold=1.0",
        ]);
        o.flags.push(("train.episodes".into(), Value::Integer(500)));
        assert_eq!(RunConfig::resolve(&o).unwrap(), fig);
        let (c0, c0_text) = read("docs/data/traffic/traffic-formulation-c0-baseline/ring__hac-2l__100/config.toml");
        assert_eq!(ring(&c0), RingTaskParams { ring: ring(&c0).ring, ..RingTaskParams::first() });
        assert_eq!((c0.hac.action_l2, c0.hac.lr_actor), (0.0, 1e-3));
        // Older still: no task keys under [env.ring] and no `hac.action_l2` (a run from before issue 17). It is
        // formulation 1, with that formulation's end goal and subgoal range and no action penalty.
        let task_keys =
            ["end_goal", "end_thresholds", "subgoal", "sub_threshold", "sub_min", "sub_max", "sub_gap", "action_l2"];
        let older: String =
            c0_text.lines().filter(|l| !task_keys.iter().any(|k| l.starts_with(k))).map(|l| format!("{l}\n")).collect();
        let c = RunConfig::from_toml("older/config.toml", &older).unwrap();
        assert_eq!(c, c0);
        assert_eq!(ring(&c).end_goal, EndGoal::MeanStd);
        // Passed with --config it is the same run, and it may not be switched to the other formulation.
        let file = Overrides { file: Some(("older/config.toml".into(), older)), ..Default::default() };
        assert_eq!(RunConfig::resolve(&file).unwrap(), c0);
        let mixed = Overrides { sets: vec!["env.ring.formulation=2".into()], ..file };
        let e = RunConfig::resolve(&mixed).unwrap_err().to_string();
        assert!(e.contains("env.ring.formulation") && e.contains("formulation-1 configuration"), "{e}");
        let file = Overrides { file: Some(("fig/config.toml".into(), fig_text)), ..Default::default() };
        assert_eq!(RunConfig::resolve(&file).unwrap(), fig);
        // Written again, both carry their label and read back the same.
        for cfg in [&fig, &c0] {
            assert_eq!(&RunConfig::from_toml("x", &cfg.to_toml()).unwrap(), cfg);
        }
    }

    /// A `config.toml` written before `hac.exploration_revision` existed ran under revision 1: read back (to
    /// resume, or passed with `--config` to repeat the run) it still means revision 1, greedy fallback and its
    /// stored γ. A partial config file is not such a configuration.
    #[test]
    fn configurations_written_before_revision_2_keep_revision_1() {
        use hacesak_hac::explore::SyncFallback;
        use hacesak_hac::surprise::SurpriseOutput;
        let now = RunConfig::resolve(&sets(&["variant=hac-e-sak", "hac.exploration_revision=2"])).unwrap();
        let old_text: String = now
            .to_toml()
            .lines()
            // Such a file has no format version either (`schema`: version 0).
            .filter(|l| !["schema", "exploration_revision", "sync_fallback", "output"].iter().any(|k| l.starts_with(k)))
            .map(
                |l| if l.starts_with("perturb_prob") { "perturb_prob = [0.5]\n".to_string() } else { format!("{l}\n") },
            )
            .collect();
        assert!(!old_text.contains("exploration_revision") && old_text.contains("perturb_prob = [0.5]"));
        let old = RunConfig::from_toml("old/config.toml", &old_text).unwrap();
        assert_eq!((old.hac.exploration_revision, old.hac.sync_fallback), (1, SyncFallback::Greedy));
        assert_eq!(old.hac.surprise.output, Some(SurpriseOutput::Perturbation));
        assert_eq!(old.hac.perturb_prob, vec![0.5]);
        // It round-trips as revision 1 from now on.
        assert_eq!(RunConfig::from_toml("x", &old.to_toml()).unwrap(), old);
        let file = Overrides { file: Some(("old/config.toml".into(), old_text.clone())), ..Default::default() };
        assert_eq!(RunConfig::resolve(&file).unwrap(), old);
        // Switching such a file to revision 2 would lay revision 1's γ, fallback and Lewis over revision 2's
        // rule: refused.
        let mixed = Overrides { sets: vec!["hac.exploration_revision=2".into()], ..file };
        let e = RunConfig::resolve(&mixed).unwrap_err().to_string();
        assert!(e.contains("hac.exploration_revision") && e.contains("revision-1 configuration"), "{e}");
        // A file from before the surprise explorer (no [hac.surprise] table) still reads as revision 1.
        let no_surprise: String = {
            let mut skip = false;
            old_text
                .lines()
                .filter(|l| {
                    if l.starts_with('[') {
                        skip = l.starts_with("[hac.surprise]");
                    }
                    !skip
                })
                .map(|l| format!("{l}\n"))
                .collect()
        };
        assert!(!no_surprise.contains("[hac.surprise]"));
        let c = RunConfig::from_toml("older/config.toml", &no_surprise).unwrap();
        assert_eq!((c.hac.exploration_revision, c.hac.surprise.output), (1, Some(SurpriseOutput::Perturbation)));
        // A partial file is not an old config.toml: it gets the default, or the revision it names.
        let partial = |text: &str| Overrides { file: Some(("mine.toml".into(), text.into())), ..Default::default() };
        let r = |text: &str| RunConfig::resolve(&partial(text)).unwrap().hac.exploration_revision;
        assert_eq!(r("[hac]\nhorizon = 7\n"), DEFAULT_REVISION);
        assert_eq!(r("[hac]\nhorizon = 7\nexploration_revision = 2\n"), 2);
        // Built, a revision-1 run's levels follow revision 1.
        let spec = hacesak_hac::coord_spec(&old.hac, old.env.make().unwrap().spec(), true);
        assert!(spec.levels.iter().all(|l| l.explore.revision == 1));
    }

    #[test]
    fn sets_override_and_round_trip() {
        let c = RunConfig::resolve(&sets(&["hac.horizon=7", "train.envs=4", "hac.gamma=1", "seed=9"])).unwrap();
        assert_eq!((c.hac.horizon, c.train.envs, c.hac.gamma, c.seed), (7, 4, 1.0, 9));
        assert_eq!(RunConfig::from_toml("x", &c.to_toml()).unwrap(), c);
    }

    #[test]
    fn highway_parameters_are_settings_under_env_highway() {
        let c = RunConfig::resolve(&sets(&["env=highway", "env.highway.end_speed=7", "env.highway.num_rl=3"])).unwrap();
        let h: hacesak_traffic::highway_task::HighwayTaskParams = params(&c);
        assert_eq!((h.highway.end_speed, h.highway.num_rl), (7.0, 3));
        assert_eq!(RunConfig::from_toml("x", &c.to_toml()).unwrap(), c);
        let spec = c.env.make().unwrap().spec().clone();
        assert_eq!((spec.action_dim, spec.state_dim, spec.max_actions), (3, 3 * 15 + 2, 1000));
        assert_eq!(c.hac.horizon, 32, "2 levels of 32 cover the 1 000 steps");
        for (set, key) in [
            ("env.highway.end_sped=1", "`env.highway.end_sped`"),
            ("env.highway.length=-1", "env.highway.length"),
            ("env.highway.av_share=2", "env.highway.av_share"),
            ("env.highway.control_max=9000", "env.highway.control_max"),
        ] {
            let e = RunConfig::resolve(&sets(&["env=highway", set])).unwrap_err().to_string();
            assert!(e.contains(key), "{set}: {e}");
        }
        let e = RunConfig::resolve(&sets(&["env=ring", "env.highway.noise=1"])).unwrap_err().to_string();
        assert!(e.contains("env.highway"), "{e}");
    }

    #[test]
    fn ring_parameters_are_settings_under_env_ring() {
        let c =
            RunConfig::resolve(&sets(&["env=ring", "env.ring.noise=0.3", "env.ring.noise_scaling=per-step"])).unwrap();
        let r = ring(&c);
        assert_eq!((r.ring.noise, r.ring.noise_scaling), (0.3, hacesak_traffic::ring::NoiseScaling::PerStep));
        assert_eq!(RunConfig::from_toml("x", &c.to_toml()).unwrap(), c);
        assert_eq!(c.env.make().unwrap().spec().max_actions, 1000);
        let e = RunConfig::resolve(&sets(&["env=ring", "env.ring.nois=1"])).unwrap_err().to_string();
        assert!(e.contains("`env.ring.nois`"), "{e}");
        let e = RunConfig::resolve(&sets(&["env=ring", "env.ring.length_min=-4"])).unwrap_err().to_string();
        assert!(e.contains("env.ring.length_min"), "{e}");
        let e = RunConfig::resolve(&sets(&["env=ring", "env.ring.avs=30"])).unwrap_err().to_string();
        assert!(e.contains("`env.ring.avs`"), "{e}");
        let e = RunConfig::resolve(&sets(&["env=pendulum", "env.ring.noise=1"])).unwrap_err().to_string();
        assert!(e.contains("env.ring"), "{e}");
    }

    #[test]
    fn clark_on_is_a_named_choice() {
        use hacesak_hac::surprise::ClarkActions;
        const REV2: &str = "hac.exploration_revision=2";
        let c = RunConfig::resolve(&sets(&["variant=hac-e-sak", REV2, "hac.surprise.clark_on=executed"])).unwrap();
        assert_eq!(c.hac.surprise.clark_on, Some(ClarkActions::Executed));
        assert_eq!(
            RunConfig::resolve(&sets(&["variant=hac-e-sak", REV2])).unwrap().hac.surprise.clark_on,
            Some(ClarkActions::Perturbed)
        );
        let e = RunConfig::resolve(&sets(&[REV2, "hac.surprise.clark_on=sideways"])).unwrap_err().to_string();
        assert!(e.contains("sideways") || e.contains("clark_on"), "{e}");
    }

    /// Each revision has only its own `[hac.surprise]` keys: the other's are refused, saying why, and neither
    /// appears in the other's `config.toml`.
    #[test]
    fn surprise_keys_belong_to_their_revision() {
        use hacesak_hac::shaped::Shape;
        for k in ["output=\"perturbation\"", "clark_on=\"executed\"", "held_out_every=5"] {
            let e = RunConfig::resolve(&sets(&["variant=hac-e-sak", &format!("hac.surprise.{k}")]))
                .unwrap_err()
                .to_string();
            assert!(e.contains("hac.surprise.") && e.contains("literal reading") && e.contains("revision = 2"), "{e}");
        }
        for k in ["ensemble=3", "held_out_fraction=0.1", "shape=\"scale-shift\"", "shift=0.5", "freeze_lewis=true"] {
            let e = RunConfig::resolve(&sets(&[
                "variant=hac-e-sak",
                "hac.exploration_revision=2",
                &format!("hac.surprise.{k}"),
            ]))
            .unwrap_err()
            .to_string();
            assert!(e.contains("belongs to revision 3") && e.contains("revision 2"), "{e}");
        }
        let c = RunConfig::resolve(&sets(&[
            "variant=hac-e-sak",
            "hac.surprise.shape=scale-shift",
            "hac.surprise.ensemble=3",
            "hac.surprise.freeze_lewis=true",
        ]))
        .unwrap();
        let sc = &c.hac.surprise;
        assert_eq!((sc.shape(), sc.ensemble(), sc.freeze_lewis(), sc.shift()), (Shape::ScaleShift, 3, true, 1.0));
        let text = c.to_toml();
        assert!(text.contains("ensemble = 3") && !text.contains("clark_on") && !text.contains("output"), "{text}");
        assert_eq!(RunConfig::from_toml("x", &text).unwrap(), c);
        let r2 = RunConfig::resolve(&sets(&["variant=hac-e-sak", "hac.exploration_revision=2"])).unwrap();
        let text = r2.to_toml();
        assert!(text.contains("clark_on") && !text.contains("ensemble") && !text.contains("freeze_lewis"), "{text}");
        assert_eq!(RunConfig::from_toml("x", &text).unwrap(), r2);
        for (k, v) in [("ensemble", "1"), ("held_out_fraction", "1.0"), ("shift", "-1"), ("shape", "\"wide\"")] {
            let e = RunConfig::resolve(&sets(&["variant=hac-e-sak", &format!("hac.surprise.{k}={v}")]))
                .unwrap_err()
                .to_string();
            assert!(e.contains(&format!("hac.surprise.{k}")), "{k}: {e}");
        }
    }

    #[test]
    fn mujoco_presets_follow_hac() {
        let c = RunConfig::resolve(&sets(&["env=ur5-reacher", "levels=3"])).unwrap();
        assert_eq!((c.hac.horizon, c.hac.subgoal_noise, c.train.episodes), (10, 0.03, 600));
        let c = RunConfig::resolve(&sets(&["env=ant-four-rooms"])).unwrap();
        assert_eq!((c.hac.horizon, c.hac.pretrain_episodes, c.hac.her_goals, c.train.eval_every), (27, 30, 2, 100));
        let c = RunConfig::resolve(&sets(&["env=ant-reacher"])).unwrap();
        assert_eq!((c.hac.horizon, c.hac.pretrain_episodes, c.hac.random_action), (23, 25, 0.3));
        // Under revision 2, updates start as in each task's code: more than 250 for the Ants, a whole batch of
        // 1024 elsewhere.
        let c = RunConfig::resolve(&sets(&["env=ant-reacher", "hac.exploration_revision=2"])).unwrap();
        assert_eq!((c.hac.min_buffer, c.hac.batch_size), (250, 1024));
        for env in ["pendulum", "point-four-rooms", "ur5-reacher", "ring", "highway"] {
            let c = RunConfig::resolve(&sets(&[&format!("env={env}"), "hac.exploration_revision=2"])).unwrap();
            assert_eq!(c.hac.min_buffer, 1023, "{env}: no updates until the buffer holds more than 1023");
        }
    }

    #[test]
    fn a_model_file_is_given_as_env_model_and_round_trips() {
        let dir = std::env::temp_dir().join(format!("hacesak-cfg-model-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("ant.xml");
        std::fs::write(&path, hacesak_mujoco::Robot::model_xml(&hacesak_mujoco::ant::Ant::four_rooms())).unwrap();
        let model = format!("env.model={}", path.display());
        // The name may come before or after the model, as a flag or a setting.
        let flag = Overrides {
            flags: vec![("env".into(), Value::String("ant-four-rooms".into()))],
            sets: vec![model.clone()],
            ..Default::default()
        };
        let c = RunConfig::resolve(&flag).unwrap();
        assert_eq!(c.env, EnvSel { model: Some(path.display().to_string()), ..EnvSel::named("ant-four-rooms") });
        assert_eq!(c.hac.horizon, 27, "the preset of the named task applies");
        let c2 = RunConfig::resolve(&sets(&[&model, "env=ant-four-rooms"])).unwrap();
        assert_eq!(c2.env, c.env);
        assert_eq!(RunConfig::from_toml("x", &c.to_toml()).unwrap(), c);
        let file = Overrides {
            file: Some((
                "f.toml".into(),
                format!("[env]\nname = \"ant-four-rooms\"\nmodel = {:?}\n", path.display().to_string()),
            )),
            ..Default::default()
        };
        assert_eq!(RunConfig::resolve(&file).unwrap().env, c.env);
        // Without a model the config file keeps the plain form.
        assert!(RunConfig::resolve(&sets(&["env=pendulum"])).unwrap().to_toml().contains("env = \"pendulum\""));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn bad_model_settings_name_the_key() {
        let e = RunConfig::resolve(&sets(&["env=ant-reacher", "env.model=/no/such.xml"])).unwrap_err().to_string();
        assert!(e.contains("`env.model`") && e.contains("no such file"), "{e}");
        let e = RunConfig::resolve(&sets(&["env=pendulum", "env.model=/no/such.xml"])).unwrap_err().to_string();
        assert!(e.contains("`env.model`") && e.contains("takes no model"), "{e}");
        let e = RunConfig::resolve(&sets(&["env.bogus=1"])).unwrap_err().to_string();
        assert!(e.contains("`env.bogus`"), "{e}");
        let e = RunConfig::resolve(&sets(&["env.model=3"])).unwrap_err().to_string();
        assert!(e.contains("env.model"), "{e}");
    }

    /// A road's check relating two keys names the one the user wrote; a seed beyond the largest is refused
    /// naming the limit; TOML errors are one line of bounded length saying where (issue 30, F14–F16).
    #[test]
    fn errors_name_the_key_written_and_stay_one_short_line() {
        let err = |s: &[&str]| RunConfig::resolve(&sets(s)).unwrap_err().to_string();
        for (env, set, key) in [
            ("env=ring", "env.ring.sub_threshold=-1", "`env.ring.sub_threshold`"),
            ("env=ring", "env.ring.length_max=10", "`env.ring.length_max`"),
            ("env=ring", "env.ring.length_min=100", "`env.ring.length_min`"),
            ("env=highway", "env.highway.sub_threshold=0", "`env.highway.sub_threshold`"),
            ("env=highway", "env.highway.control_max=9000", "`env.highway.control_max`"),
            ("env=highway", "env.highway.horizon=10", "`env.highway.horizon`"),
        ] {
            let e = err(&[env, set]);
            assert!(e.contains(key), "{set}: {e}");
        }
        let e = err(&["seed=18446744073709551615"]);
        assert!(e.contains("`seed`") && e.contains(&MAX_SEED.to_string()), "{e}");
        assert_eq!(RunConfig::resolve(&sets(&[&format!("seed={MAX_SEED}")])).unwrap().seed, MAX_SEED);
        let file = |text: &str| Overrides { file: Some(("f.toml".into(), text.into())), ..Default::default() };
        let e = RunConfig::resolve(&file("[hac]\nhorizon = = 3\n")).unwrap_err().to_string();
        assert_eq!(e, "config f.toml: line 2, column 11 (`horizon`): extra `=`, expected nothing");
        let long = "k".repeat(900_000);
        for text in [format!("{long} = = 1\n"), format!("[hac]\n{long} = 1\n")] {
            let e = RunConfig::resolve(&file(&text)).unwrap_err().to_string();
            assert!(e.len() < 300 && e.lines().count() == 1 && e.contains("characters)"), "{}", &e[..e.len().min(300)]);
        }
        let e = err(&[&format!("hac.hidden=[{}", "1,".repeat(100_000))]);
        assert!(e.len() < 300 && e.contains("`hac.hidden`"), "{}", &e[..e.len().min(300)]);
        // The bounds themselves: a cut quote is cut no further, and a message is one line.
        let q = quote(&long);
        assert!(q.chars().count() <= MAX_QUOTED && q.ends_with("(900000 characters)"), "{q}");
        assert_eq!(quote(&q), q);
        assert_eq!(one_line("a\n  b\n\nc `short`"), "a b c `short`");
        let cut = one_line(&format!("{} see the log", "x".repeat(5_000)));
        assert!(cut.chars().count() == MAX_MESSAGE + 3 && cut.ends_with("see the log"), "{cut}");
    }

    #[test]
    fn unknown_keys_and_bad_values_name_the_key() {
        let e = RunConfig::resolve(&sets(&["hac.horizn=3"])).unwrap_err().to_string();
        assert!(e.contains("`hac.horizn`"), "{e}");
        let e = RunConfig::resolve(&sets(&["bogus=1"])).unwrap_err().to_string();
        assert!(e.contains("`bogus`"), "{e}");
        let e = RunConfig::resolve(&sets(&["hac.horizon=0"])).unwrap_err().to_string();
        assert!(e.contains("`hac.horizon`"), "{e}");
        let e = RunConfig::resolve(&sets(&["hac.horizon=-3"])).unwrap_err().to_string();
        assert!(e.contains("horizon"), "{e}");
        let e = RunConfig::resolve(&sets(&["train.envs=0"])).unwrap_err().to_string();
        assert!(e.contains("`train.envs`"), "{e}");
        let e = RunConfig::resolve(&sets(&["env=nope"])).unwrap_err().to_string();
        assert!(e.contains("unknown task `nope`"), "{e}");
        let e = RunConfig::resolve(&sets(&["variant=nope"])).unwrap_err().to_string();
        assert!(e.contains("unknown variant `nope`"), "{e}");
        let e = RunConfig::resolve(&sets(&["noequals"])).unwrap_err().to_string();
        assert!(e.contains("key=value"), "{e}");
        let file = Overrides { file: Some(("f.toml".into(), "[train]\nepisodez = 3\n".into())), ..Default::default() };
        let e = RunConfig::resolve(&file).unwrap_err().to_string();
        assert!(e.contains("`train.episodez`"), "{e}");
    }
}
