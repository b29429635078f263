//! The run configuration: one typed TOML schema with defaults and per-task presets.
//!
//! Resolution order (later wins): built-in defaults → the task's preset for its level count [HAC §1.11] → the
//! `--config` file → command-line flags → `--set key=value` overrides. Every key the user gives must exist in
//! the schema (unknown keys are rejected, naming the key); every value is range-checked, naming the key. The
//! resolved configuration is written as `config.toml` in the run folder and is enough to reproduce the run.

use std::fmt;
use std::path::Path;
use std::sync::Arc;

use serde::{Deserialize, Deserializer, Serialize, Serializer};
use toml::{Table, Value};

use hacesak_env::{EnvError, InvalidValue, Task};
use hacesak_traffic::highway_task::HighwayTaskParams;
use hacesak_traffic::task::RingTaskParams;

use hacesak_hac::HacConfig;

use crate::variants::{self, Variant};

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

/// Deserializes `v` as `T`, naming the key at fault (`prefix` first) in the error. Messages that already name
/// their key (`` `env.ring`: … ``, from [`EnvSel`]) are kept as they are.
fn deserialize<T: serde::de::DeserializeOwned>(v: Value, prefix: &str) -> Result<T, ConfigError> {
    serde_path_to_error::deserialize::<_, T>(v).map_err(|e| {
        let msg = plain_types(e.inner().message());
        if let Some(key) = msg.strip_prefix("unknown config key `").and_then(|r| r.strip_suffix('`')) {
            return ConfigError::UnknownKey(key.to_string());
        }
        if let Some((key, m)) = msg.strip_prefix('`').and_then(|r| r.split_once("`: ")) {
            return invalid(key, m);
        }
        let path = e.path().to_string();
        let key = match (prefix.is_empty(), path.as_str()) {
            (_, ".") => prefix.to_string(),
            (true, p) => p.to_string(),
            (false, p) => format!("{prefix}.{p}"),
        };
        invalid(&key, msg)
    })
}

/// Training-loop settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// Training episodes in all.
    pub episodes: usize,
    /// Environments advanced together.
    pub envs: usize,
    /// Threads stepping environments (tasks whose steps are expensive) and updating levels.
    pub threads: usize,
    /// Update the levels in parallel (one thread each; results do not change).
    pub parallel_levels: bool,
    /// Run each round of updates on a background thread while the environments go on stepping, acting with the
    /// policy from before the round; the transitions of those steps are stored when the round ends, at the next
    /// episode end. The policy lags one update round behind HAC's (deterministic; off by default).
    #[serde(default)]
    pub overlap_updates: bool,
    /// Evaluate every this many training episodes.
    pub eval_every: usize,
    /// Greedy episodes per evaluation.
    pub eval_episodes: usize,
    /// Environments advanced together in evaluation.
    pub eval_envs: usize,
    /// Checkpoint every this many training episodes (0: only at the end).
    pub checkpoint_every: usize,
}

/// The task and, for a MuJoCo task, an optional model file in place of the shipped one.
///
/// Written `env = "NAME"`, or as a table `[env]` with `name = "NAME"` and `model = "PATH"`; on the command line
/// `--env NAME --set env.model=PATH`. A model must have the task's joint and actuator names (see
/// `hacesak_mujoco`).
#[derive(Debug, Clone, PartialEq)]
pub struct EnvSel {
    /// Task name (`hacesak envs`).
    pub name: String,
    /// An MJCF file to load instead of the task's own model.
    pub model: Option<String>,
    /// The ring's parameters (`env.ring.*`; only for `ring`).
    pub ring: Option<RingTaskParams>,
    /// The highway's parameters (`env.highway.*`; only for `highway`).
    pub highway: Option<HighwayTaskParams>,
}

impl EnvSel {
    /// The task, by name.
    pub fn named(name: &str) -> Self {
        Self { name: name.into(), model: None, ring: None, highway: None }
    }

    /// Builds the task (loading and checking the model file, if any).
    pub fn make(&self) -> Result<Arc<dyn Task>, EnvError> {
        let traffic = hacesak_envs::Traffic { ring: self.ring.as_ref(), highway: self.highway.as_ref() };
        hacesak_envs::make_with(&self.name, self.model.as_deref().map(Path::new), traffic)
    }
}

impl fmt::Display for EnvSel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.name)
    }
}

impl PartialEq<&str> for EnvSel {
    fn eq(&self, other: &&str) -> bool {
        self.name == *other
    }
}

impl Serialize for EnvSel {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        if self.model.is_none() && self.ring.is_none() && self.highway.is_none() {
            return s.serialize_str(&self.name);
        }
        let mut t = Table::new();
        t.insert("name".into(), Value::String(self.name.clone()));
        if let Some(m) = &self.model {
            t.insert("model".into(), Value::String(m.clone()));
        }
        if let Some(r) = &self.ring {
            let v = Value::try_from(r).map_err(serde::ser::Error::custom)?;
            t.insert("ring".into(), v);
        }
        if let Some(h) = &self.highway {
            let v = Value::try_from(h).map_err(serde::ser::Error::custom)?;
            t.insert("highway".into(), v);
        }
        t.serialize(s)
    }
}

impl<'de> Deserialize<'de> for EnvSel {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        match Value::deserialize(d)? {
            Value::String(name) => Ok(Self::named(&name)),
            Value::Table(t) => {
                if let Some(k) = t.keys().find(|k| !["name", "model", "ring", "highway"].contains(&k.as_str())) {
                    return Err(D::Error::custom(format!("unknown config key `env.{k}`")));
                }
                let text = |k: &str| match t.get(k) {
                    None => Ok(None),
                    Some(Value::String(s)) => Ok(Some(s.clone())),
                    Some(v) => Err(D::Error::custom(format!("`env.{k}` must be a string, got {v}"))),
                };
                let name = text("name")?.ok_or_else(|| D::Error::custom("`env` needs a `name`"))?;
                let named = |e: ConfigError| D::Error::custom(e.to_string().replacen("invalid value for ", "", 1));
                let ring = match t.get("ring") {
                    None => None,
                    Some(v) => Some(deserialize_params::<RingTaskParams>(v.clone(), "env.ring").map_err(named)?),
                };
                let highway = match t.get("highway") {
                    None => None,
                    Some(v) => Some(deserialize_params::<HighwayTaskParams>(v.clone(), "env.highway").map_err(named)?),
                };
                Ok(Self { name, model: text("model")?.filter(|m| !m.is_empty()), ring, highway })
            }
            v => Err(D::Error::custom(format!("`env` must be a task name or a table, got {v}"))),
        }
    }
}

/// The whole configuration of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// The task (`hacesak envs`), and optionally its model file.
    pub env: EnvSel,
    /// Variant name (`hacesak variants`).
    pub variant: String,
    /// Seed of every random stream.
    pub seed: u64,
    /// Number of levels (the variant's by default).
    pub levels: usize,
    /// Training loop.
    pub train: TrainConfig,
    /// Algorithm hyperparameters.
    pub hac: HacConfig,
}

/// Per-task hyperparameters [HAC §1.11] and budgets. The MuJoCo tasks take HAC's values for their level count
/// (UR5: the root code's; the Ants: the 2020 values of the Ant code, with its warm-up episodes), a test every
/// 50 (UR5) or 100 (Ant) training episodes as HAC's schedule, and budgets of 600 (UR5) and 1 500 (Ant)
/// training episodes. A level count HAC does not define (4 levels) reuses the 3-level horizon.
///
/// The exploration settings follow the revision of the rule (`docs/reference/algorithm.md` §3–5): revisions 2 and 3 take
/// `γ = 1 − ρ`, the uniform fallback and each task's update start, and differ only in the surprise explorer
/// (revision 3: Clark's ensemble and Lewis shaping the noise, §4.1; revision 2: Lewis proposing actions);
/// revision 1 its own values (`γ = 0.5`, the greedy fallback, Lewis's perturbations, updates from more than
/// 256 transitions).
#[expect(clippy::too_many_lines, reason = "issue 32: split with the registry and schema step")]
pub fn preset(env: &str, levels: usize, revision: u8) -> (HacConfig, TrainConfig) {
    let mut h = HacConfig::default();
    let mut t = TrainConfig {
        episodes: 500,
        envs: 1,
        threads: 1,
        parallel_levels: false,
        overlap_updates: false,
        eval_every: 50,
        eval_episodes: 100,
        eval_envs: 100,
        checkpoint_every: 50,
    };
    match env {
        "pendulum" => {
            h.horizon = match levels {
                3 => 10,
                4 => 6,
                _ => 32,
            };
            h.atomic_noise = 0.1;
            h.subgoal_noise = 0.1;
            h.random_action = 0.2;
            h.her_goals = 3;
            h.episodes_to_store = 200;
            t.episodes = 400;
        }
        "point-four-rooms" => {
            h.horizon = match levels {
                3 => 5,
                4 => 4,
                _ => 10,
            };
            h.atomic_noise = 0.2;
            h.subgoal_noise = 0.1;
            h.random_action = 0.2;
            h.her_goals = 3;
            h.episodes_to_store = 500;
            t.episodes = 300;
            t.eval_every = 25;
            t.checkpoint_every = 25;
        }
        "ur5-reacher" => {
            h.horizon = match levels {
                1 => 600,
                2 => 25,
                _ => 10,
            };
            h.atomic_noise = 0.1;
            h.subgoal_noise = 0.03;
            h.random_action = 0.2;
            h.her_goals = 3;
            h.episodes_to_store = 500;
            t.episodes = 600;
        }
        "ant-reacher" | "ant-four-rooms" => {
            let reacher = env == "ant-reacher";
            h.horizon = match (levels, reacher) {
                (1, true) => 500,
                (1, false) => 700,
                (2, true) => 23,
                (2, false) => 27,
                _ => 10,
            };
            h.atomic_noise = 0.2;
            h.subgoal_noise = 0.2;
            h.random_action = 0.3;
            h.her_goals = 2;
            h.episodes_to_store = 500;
            h.pretrain_episodes = if reacher { 25 } else { 30 };
            t.episodes = 1500;
            t.eval_every = 100;
            t.checkpoint_every = 50;
        }
        "ring" | "highway" => {
            // HAC's top level also has a horizon, so H^levels must cover the 1 000 steps (h-baselines' manager,
            // with a meta period of 10, has none): 32 for 2 levels (6.4 s subgoals), 10 for 3.
            h.horizon = match levels {
                1 => 1000,
                2 => 32,
                _ => 10,
            };
            h.atomic_noise = 0.1;
            h.subgoal_noise = 0.1;
            h.random_action = 0.2;
            h.her_goals = 3;
            h.episodes_to_store = 100;
            t.episodes = 500;
            t.eval_every = 25;
            t.eval_episodes = 10;
            t.eval_envs = 10;
            t.checkpoint_every = 10;
        }
        _ => {}
    }
    h.exploration_revision = revision;
    h.surprise = hacesak_hac::config::SurpriseConfig::revision(revision);
    if revision == 1 {
        h.perturb_prob = vec![0.5];
        h.sync_fallback = hacesak_hac::explore::SyncFallback::Greedy;
        h.surprise.output = Some(hacesak_hac::surprise::SurpriseOutput::Perturbation);
        h.min_buffer = 256;
    } else {
        // A synchronized `Free` level explores with probability `1 − ρ`, so that it makes HAC's per-decision
        // choice (`docs/reference/algorithm.md` §3).
        h.perturb_prob = vec![1.0 - h.random_action];
        h.sync_fallback = hacesak_hac::explore::SyncFallback::Random;
        // Updates start as in each task's reference code (§5): once the buffer holds a whole batch (HAC's root
        // code: pendulum, UR5, and this project's point-four-rooms and traffic tasks), or, in the Ant code,
        // once it holds more than 250, with batches of min(size, batch) until it holds a whole one.
        let ant = env == "ant-reacher" || env == "ant-four-rooms";
        h.min_buffer = if ant { 250 } else { h.batch_size - 1 };
    }
    h.levels = levels;
    (h, t)
}

/// Recursively merges `over` into `base`, rejecting keys `base` does not have.
fn merge(base: &mut Table, over: &Table, prefix: &str) -> Result<(), ConfigError> {
    for (k, v) in over {
        let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
        match (base.get_mut(k), v) {
            (None, _) => return Err(ConfigError::UnknownKey(key)),
            (Some(Value::Table(b)), Value::Table(o)) => merge(b, o, &key)?,
            (Some(Value::Table(_)), _) => {
                return Err(invalid(&key, "expected a table of settings"));
            }
            (Some(slot), v) => {
                *slot = match (&*slot, v) {
                    // Integers are accepted where floats are expected (`--set hac.gamma=1`).
                    (Value::Float(_), Value::Integer(i)) => Value::Float(*i as f64),
                    // Every integer setting is a count or a seed.
                    (Value::Integer(_), Value::Integer(i)) if *i < 0 => {
                        return Err(invalid(&key, format!("{i} is negative; expected a non-negative integer")));
                    }
                    (a, b) if a.type_str() != b.type_str() => {
                        let got = quote(&b.to_string());
                        return Err(invalid(&key, format!("expected {}, got {} `{got}`", a.type_str(), b.type_str())));
                    }
                    _ => v.clone(),
                };
            }
        }
    }
    Ok(())
}

/// Parses one `key=value`; the value is read as TOML, or as a plain string if that fails. An integer beyond
/// TOML's range is refused (it would otherwise be taken for a string), saying the range.
pub fn parse_set(s: &str) -> Result<(Vec<String>, Value), ConfigError> {
    let (k, v) = s.split_once('=').ok_or_else(|| ConfigError::BadSet(s.into()))?;
    let k = k.trim();
    if k.is_empty() {
        return Err(ConfigError::BadSet(s.into()));
    }
    let v = v.trim();
    let digits = v.strip_prefix(['-', '+']).unwrap_or(v).replace('_', "");
    if !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()) && v.replace('_', "").parse::<i64>().is_err() {
        let v = quote(v);
        return Err(invalid(
            k,
            if k == "seed" && !v.starts_with('-') {
                format!("{v} is more than the largest seed, {MAX_SEED}")
            } else {
                format!("{v} is out of range: an integer is from {} to {}", i64::MIN, i64::MAX)
            },
        ));
    }
    let value = match format!("x = {v}").parse::<Table>() {
        Ok(mut t) => t.remove("x").unwrap_or(Value::String(v.into())),
        Err(_) => Value::String(v.into()),
    };
    Ok((k.split('.').map(str::to_string).collect(), value))
}

fn insert_path(t: &mut Table, path: &[String], v: Value) {
    if path.len() == 1 {
        t.insert(path[0].clone(), v);
        return;
    }
    let sub = t.entry(path[0].clone()).or_insert_with(|| Value::Table(Table::new()));
    if !sub.is_table() {
        *sub = Value::Table(Table::new());
    }
    if let Value::Table(s) = sub {
        insert_path(s, &path[1..], v);
    }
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

/// [`deserialize`] for a traffic road's parameters, whose `#[serde(flatten)]` hides the failing key's path from
/// serde: when the error names only the table, each value is replaced in turn by its default until the table
/// deserializes, and that key (or that key inside a sub-table) is named.
fn deserialize_params<T>(v: Value, prefix: &str) -> Result<T, ConfigError>
where
    T: serde::de::DeserializeOwned + Serialize + Default,
{
    let e = match deserialize::<T>(v.clone(), prefix) {
        Ok(t) => return Ok(t),
        Err(e) => e,
    };
    let ConfigError::Invalid(InvalidValue { key, msg }) = e else { return Err(e) };
    let ok = |t: &Table| Value::Table(t.clone()).try_into::<T>().is_ok();
    if key == prefix
        && let (Value::Table(t), Ok(Value::Table(d))) = (&v, Value::try_from(T::default()))
    {
        for (k, given) in t {
            let Some(default) = d.get(k) else { continue };
            let mut trial = t.clone();
            trial.insert(k.clone(), default.clone());
            if !ok(&trial) {
                continue;
            }
            if let (Value::Table(sub), Value::Table(dsub)) = (given, default) {
                for k2 in sub.keys() {
                    let mut inner = sub.clone();
                    if let Some(d2) = dsub.get(k2) {
                        inner.insert(k2.clone(), d2.clone());
                    }
                    let mut trial = t.clone();
                    trial.insert(k.clone(), Value::Table(inner));
                    if ok(&trial) {
                        return Err(invalid(&format!("{prefix}.{k}.{k2}"), msg));
                    }
                }
            }
            return Err(invalid(&format!("{prefix}.{k}"), msg));
        }
    }
    Err(invalid(&key, msg))
}

/// The training settings that are part of a ring formulation ([`RingTaskParams::formulation`]): formulation 2's
/// action penalty of 1 and learning rates 10⁻⁴ for every actor and critic (`docs/research/traffic-formulation.md`,
/// candidate c9), the same for every method; formulation 1 keeps the preset's.
pub fn ring_formulation_training(formulation: u8, h: &mut HacConfig) {
    if formulation >= 2 {
        h.action_l2 = 1.0;
        h.lr_actor = 1e-4;
        h.lr_critic = 1e-4;
    }
}

/// A resolved ring configuration written before `env.ring.formulation` existed was made from formulation 1's
/// preset, with whatever it set on top: its missing ring keys and `hac.action_l2` take the values such a run
/// ran with (formulation 1's, and 0), and it is labelled with the formulation whose values it holds (2 for
/// the Figure-3 ring runs made before the key, which set all of formulation 2's values; 1 otherwise), so that
/// it repeats, resumes and compares as it ran. Only a whole resolved configuration (every top-level key
/// present) is taken to be one.
fn mark_ring_formulation(t: &mut Table) {
    let whole = ["env", "variant", "seed", "levels", "train", "hac"].iter().all(|k| t.contains_key(*k));
    let is_ring = t.get("env").and_then(|e| e.get("name")).and_then(Value::as_str) == Some(hacesak_traffic::task::NAME);
    if !whole || !is_ring {
        return;
    }
    if let Some(Value::Table(h)) = t.get_mut("hac") {
        h.entry("action_l2").or_insert(Value::Float(0.0));
    }
    let Some(Value::Table(env)) = t.get_mut("env") else { return };
    let Value::Table(ring) = env.entry("ring").or_insert_with(|| Value::Table(Table::new())) else { return };
    if ring.contains_key("formulation") {
        return;
    }
    if let Ok(Value::Table(first)) = Value::try_from(RingTaskParams::first()) {
        for (k, v) in first {
            ring.entry(k).or_insert(v);
        }
    }
    let task_second = RingTaskParams::deserialize(Value::Table(ring.clone())).is_ok_and(|p| p.has_second_task_values());
    let training_second = match t.get("hac").and_then(|h| HacConfig::deserialize(h.clone()).ok()) {
        Some(h) => {
            let mut second = h.clone();
            ring_formulation_training(2, &mut second);
            (h.action_l2, h.lr_actor, h.lr_critic) == (second.action_l2, second.lr_actor, second.lr_critic)
        }
        None => false,
    };
    let f = if task_second && training_second { 2 } else { 1 };
    if let Some(Value::Table(env)) = t.get_mut("env")
        && let Some(Value::Table(ring)) = env.get_mut("ring")
    {
        ring.insert("formulation".into(), Value::Integer(f));
    }
}

/// A resolved configuration written before `hac.exploration_revision` existed ran under revision 1 of the
/// synchronized rule (`docs/reference/algorithm.md` §5): it says so now, so that it repeats and resumes as it ran.
/// Only a whole resolved configuration (a `config.toml`: every top-level key present) is taken to be one.
fn mark_revision_1(t: &mut Table) {
    let whole = ["env", "variant", "seed", "levels", "train", "hac"].iter().all(|k| t.contains_key(*k));
    if let (true, Some(Value::Table(h))) = (whole, t.get_mut("hac"))
        && !h.contains_key("exploration_revision")
    {
        h.insert("exploration_revision".into(), Value::Integer(1));
        h.entry("sync_fallback").or_insert_with(|| Value::String("greedy".into()));
        // Files from before the surprise explorer have no `[hac.surprise]` table at all.
        if let Value::Table(s) = h.entry("surprise").or_insert_with(|| Value::Table(Table::new())) {
            s.entry("output").or_insert_with(|| Value::String("perturbation".into()));
        }
    }
}

/// Refuses a `[hac.surprise]` key of another revision than `revision`, saying why (before the merge, which
/// would call it unknown).
fn surprise_keys_of(user: &Table, revision: u8) -> Result<(), ConfigError> {
    use hacesak_hac::config::{REVISION_2_SURPRISE_KEYS, REVISION_3_SURPRISE_KEYS, revision_2_only, revision_3_only};
    let Some(Value::Table(sc)) = user.get("hac").and_then(|h| h.get("surprise")) else { return Ok(()) };
    let others: &[&str] = if revision >= 3 { &REVISION_2_SURPRISE_KEYS } else { &REVISION_3_SURPRISE_KEYS };
    match others.iter().find(|k| sc.contains_key(**k)) {
        Some(k) if revision >= 3 => Err(invalid(&format!("hac.surprise.{k}"), revision_2_only(k))),
        Some(k) => Err(invalid(&format!("hac.surprise.{k}"), revision_3_only(k, revision))),
        None => Ok(()),
    }
}

/// `env = "NAME"` in its table form, `{ name = "NAME" }` (other values are left for validation).
fn name_to_table(env: &mut Value) {
    if let Value::String(name) = env {
        let mut table = Table::new();
        table.insert("name".into(), Value::String(std::mem::take(name)));
        *env = Value::Table(table);
    }
}

/// Like [`insert_path`], but `env` may be a name or a table: a name given where a table is being filled
/// becomes its `name`, and setting `env` to a name keeps a `model` already given.
fn insert_setting(t: &mut Table, path: &[String], v: Value) {
    if path[0] != "env" {
        return insert_path(t, path, v);
    }
    let env = t.entry("env".to_string()).or_insert_with(|| Value::Table(Table::new()));
    name_to_table(env);
    match (env, path.len(), v) {
        (Value::Table(e), 1, Value::String(name)) => {
            e.insert("name".into(), Value::String(name));
        }
        (env, 1, v) => *env = v,
        (Value::Table(e), _, v) => insert_path(e, &path[1..], v),
        (env, _, _) => *env = Value::Table(Table::new()),
    }
}

/// The dotted paths of the values (not tables) in `t`.
fn leaf_paths(t: &Table, prefix: &str, out: &mut Vec<String>) {
    for (k, v) in t {
        let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
        match v {
            Value::Table(sub) => leaf_paths(sub, &key, out),
            _ => out.push(key),
        }
    }
}

/// The value at a dotted `path` of `t`, mutable.
fn leaf_mut<'a>(t: &'a mut Table, path: &str) -> Option<&'a mut Value> {
    let (head, rest) = match path.split_once('.') {
        Some((h, r)) => (h, Some(r)),
        None => (path, None),
    };
    match (t.get_mut(head)?, rest) {
        (Value::Table(sub), Some(rest)) => leaf_mut(sub, rest),
        (v, None) => Some(v),
        _ => None,
    }
}

/// A road's check that relates two keys (`control_min < control_max`, `success_window ≤ horizon`) names one
/// of them, which may not be the one the user wrote: when the key named is not among the user's `env.ring.*`
/// or `env.highway.*` keys, the user's key whose preset value (from `presets`, the schema of `env`) makes the
/// road valid is named instead, with the same message.
fn blame_written_key(e: ConfigError, user: &Table, presets: &Table, cfg: &RunConfig) -> ConfigError {
    let ConfigError::Invalid(InvalidValue { key, msg }) = &e else { return e };
    for road in ["ring", "highway"] {
        let prefix = format!("env.{road}.");
        let Some(named) = key.strip_prefix(&prefix) else { continue };
        let (Some(Value::Table(given)), Some(Value::Table(preset))) =
            (user.get("env").and_then(|v| v.get(road)), presets.get(road))
        else {
            continue;
        };
        let mut written = Vec::new();
        leaf_paths(given, "", &mut written);
        if written.iter().any(|w| w == named) {
            return e;
        }
        let current = match road {
            "ring" => cfg.env.ring.as_ref().and_then(|p| Value::try_from(p).ok()),
            _ => cfg.env.highway.as_ref().and_then(|p| Value::try_from(p).ok()),
        };
        let Some(Value::Table(current)) = current else { return e };
        let valid = |t: Table| match road {
            "ring" => RingTaskParams::deserialize(Value::Table(t)).is_ok_and(|p| p.validate().is_ok()),
            _ => HighwayTaskParams::deserialize(Value::Table(t)).is_ok_and(|p| p.validate().is_ok()),
        };
        let mut preset = preset.clone();
        for w in written {
            let mut trial = current.clone();
            if let (Some(default), Some(slot)) = (leaf_mut(&mut preset, &w), leaf_mut(&mut trial, &w)) {
                *slot = default.clone();
                if valid(trial) {
                    return invalid(&format!("{prefix}{w}"), msg.clone());
                }
            }
        }
    }
    e
}

/// What the user gave: a config file's text (if any), flag values and `--set` strings.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    /// Text of a `--config` file and its name.
    pub file: Option<(String, String)>,
    /// Flags, as dotted keys and values (applied after the file).
    pub flags: Vec<(String, Value)>,
    /// `--set key=value` strings (applied last).
    pub sets: Vec<String>,
}

impl RunConfig {
    /// Resolves defaults, preset, file, flags and sets into a validated configuration.
    #[expect(clippy::too_many_lines, reason = "issue 32: split with the registry and schema step")]
    pub fn resolve(o: &Overrides) -> Result<Self, ConfigError> {
        let mut user = Table::new();
        if let Some((origin, text)) = &o.file {
            user = text
                .parse::<Table>()
                .map_err(|e| ConfigError::Parse { origin: origin.clone(), msg: toml_message(text, &e) })?;
            mark_revision_1(&mut user);
            mark_ring_formulation(&mut user);
        }
        if let Some(env) = user.get_mut("env") {
            name_to_table(env);
        }
        // The revision a config file is written for (named, or marked above for an old config.toml): its
        // exploration settings are that revision's, so a flag or `--set` may not switch it underneath them.
        let file_revision = user.get("hac").and_then(|h| h.get("exploration_revision")).cloned();
        let ring_formulation =
            |u: &Table| u.get("env").and_then(|e| e.get("ring")).and_then(|r| r.get("formulation")).cloned();
        let file_formulation = ring_formulation(&user);
        for (k, v) in &o.flags {
            insert_setting(&mut user, &k.split('.').map(str::to_string).collect::<Vec<_>>(), v.clone());
        }
        for s in &o.sets {
            let (path, v) = parse_set(s)?;
            insert_setting(&mut user, &path, v);
        }
        let get_str = |k: &str, d: &str| -> Result<String, ConfigError> {
            match user.get(k) {
                None => Ok(d.to_string()),
                Some(Value::String(s)) => Ok(s.clone()),
                Some(v) => Err(invalid(k, format!("expected a string, got {v}"))),
            }
        };
        let env = match user.get("env") {
            None => "point-four-rooms".to_string(),
            Some(Value::Table(t)) => match t.get("name") {
                None => "point-four-rooms".to_string(),
                Some(Value::String(s)) => s.clone(),
                Some(v) => return Err(invalid("env.name", format!("expected a string, got {v}"))),
            },
            Some(v) => return Err(invalid("env", format!("expected a task name, got {v}"))),
        };
        let variant_name = get_str("variant", "hac-2l")?;
        let variant: &Variant = variants::find(&variant_name).ok_or_else(|| {
            invalid("variant", format!("unknown variant `{variant_name}`; known: {}", variants::names().join(", ")))
        })?;
        let levels = match user.get("levels") {
            None => variant.levels,
            Some(Value::Integer(l)) if (1..=4).contains(l) => *l as usize,
            Some(v) => return Err(invalid("levels", format!("{v} is not an integer in 1..=4"))),
        };
        // `hac.levels` is in the schema (config.toml repeats it) but the count is the top-level `levels`: a
        // different value would be silently replaced, so it is refused.
        if let Some(v) = user.get("hac").and_then(|h| h.get("levels"))
            && v.as_integer() != Some(levels as i64)
        {
            return Err(invalid(
                "hac.levels",
                format!(
                    "{v} disagrees with levels = {levels}; the level count is the top-level key `levels`: \
                     set that, and remove `hac.levels` or make it equal"
                ),
            ));
        }
        let names: Vec<String> = hacesak_envs::list().into_iter().map(|(n, _)| n).collect();
        if !names.contains(&env) {
            return Err(invalid("env", format!("unknown task `{env}`; known: {}", names.join(", "))));
        }
        // The revision of the exploration rule picks the exploration presets (a config.toml without the key was
        // marked revision 1 above).
        let revision = match user.get("hac").and_then(|h| h.get("exploration_revision")) {
            None => DEFAULT_REVISION,
            Some(Value::Integer(r)) if REVISIONS.contains(r) => *r as u8,
            Some(v) => {
                return Err(invalid("hac.exploration_revision", format!("{v}: the revisions are 1, 2 and 3")));
            }
        };
        if let Some(f) = file_revision
            && f.as_integer() != Some(i64::from(revision))
        {
            return Err(invalid(
                "hac.exploration_revision",
                format!(
                    "the config file is a revision-{f} configuration (its exploration settings are that \
                     revision's); {revision} would mix the two: start from the task's preset, or edit the file"
                ),
            ));
        }
        let is_ring = env == hacesak_traffic::task::NAME;
        // The ring's formulation picks its task presets and the training settings that go with it.
        // (`env.ring` given for another task is refused when the environment is built.)
        let formulation = match ring_formulation(&user).filter(|_| is_ring) {
            None => hacesak_traffic::task::FORMULATION,
            Some(Value::Integer(f)) if (1..=2).contains(&f) => f as u8,
            Some(v) => return Err(invalid("env.ring.formulation", format!("{v}: the formulations are 1 and 2"))),
        };
        if let Some(f) = file_formulation.filter(|_| is_ring)
            && f.as_integer() != Some(i64::from(formulation))
        {
            return Err(invalid(
                "env.ring.formulation",
                format!(
                    "the config file is a formulation-{f} configuration (its ring and training settings are that \
                     formulation's); {formulation} would mix the two: start from the task's preset, or edit the file"
                ),
            ));
        }
        surprise_keys_of(&user, revision)?;
        let (mut hac, train) = preset(&env, levels, revision);
        if is_ring {
            ring_formulation_training(formulation, &mut hac);
        }
        hac.sync = variant.sync;
        hac.explorer = variant.explorer;
        let base = RunConfig { env: EnvSel::named(&env), variant: variant_name, seed: 0, levels, train, hac };
        let mut table = Table::try_from(&base).map_err(|e| invalid("", e.to_string()))?;
        // The schema of `env` as a table; an empty model means the task's own.
        let mut env_table = Table::new();
        let is_highway = env == hacesak_traffic::highway_task::NAME;
        env_table.insert("name".into(), Value::String(env));
        env_table.insert("model".into(), Value::String(String::new()));
        if is_ring {
            let ring = RingTaskParams::preset(formulation).map_err(|e| invalid("env.ring.formulation", e.msg))?;
            let ring = Value::try_from(ring).map_err(|e| invalid("env.ring", e.to_string()))?;
            env_table.insert("ring".into(), ring);
        }
        if is_highway {
            let h = Value::try_from(HighwayTaskParams::default()).map_err(|e| invalid("env.highway", e.to_string()))?;
            env_table.insert("highway".into(), h);
        }
        let presets = env_table.clone();
        table.insert("env".into(), Value::Table(env_table));
        merge(&mut table, &user, "")?;
        let cfg: RunConfig = deserialize(Value::Table(table), "")?;
        cfg.validate().map_err(|e| blame_written_key(e, &user, &presets, &cfg))?;
        Ok(cfg)
    }

    /// Range checks of every value, naming the key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.hac.levels != self.levels {
            return Err(invalid(
                "hac.levels",
                format!(
                    "{} disagrees with levels = {}; the level count is the top-level key `levels`",
                    self.hac.levels, self.levels
                ),
            ));
        }
        let t = &self.train;
        for (k, v) in [
            ("train.episodes", t.episodes),
            ("train.envs", t.envs),
            ("train.threads", t.threads),
            ("train.eval_every", t.eval_every),
            ("train.eval_episodes", t.eval_episodes),
            ("train.eval_envs", t.eval_envs),
        ] {
            if v == 0 {
                return Err(invalid(k, "must be at least 1"));
            }
        }
        for (k, v, max) in [
            ("train.episodes", t.episodes, MAX_EPISODES),
            ("train.envs", t.envs, MAX_ENVS),
            ("train.eval_envs", t.eval_envs, MAX_ENVS),
            ("train.threads", t.threads, MAX_THREADS),
            ("train.eval_episodes", t.eval_episodes, MAX_EVAL_EPISODES),
        ] {
            if v > max {
                return Err(invalid(k, format!("{v} is more than the limit {max}")));
            }
        }
        self.hac.validate("hac")?;
        let traffic = [hacesak_traffic::task::NAME, hacesak_traffic::highway_task::NAME];
        if self.env.ring.is_some() || self.env.highway.is_some() || traffic.contains(&self.env.name.as_str()) {
            self.env.make().map_err(|e| match e {
                EnvError::Invalid(e) => ConfigError::Invalid(e),
                e => invalid("env", e.to_string()),
            })?;
        }
        if self.env.model.is_some() {
            if !hacesak_envs::is_mujoco(&self.env.name) {
                return Err(invalid("env.model", format!("task `{}` takes no model file", self.env.name)));
            }
            // Loads and checks the model now, so a bad file is reported before a run folder exists.
            self.env.make().map_err(|e| {
                let msg = match e {
                    EnvError::Invalid(e) => e.msg,
                    e => e.to_string(),
                };
                invalid("env.model", msg)
            })?;
        }
        Ok(())
    }

    /// The configuration as TOML text (what `config.toml` holds).
    pub fn to_toml(&self) -> String {
        let mut s =
            String::from("# hacesak run configuration (resolved; pass it back with --config to repeat the run)\n");
        s.push_str(&toml::to_string(self).unwrap_or_default());
        s
    }

    /// Reads a resolved configuration written by [`RunConfig::to_toml`].
    pub fn from_toml(origin: &str, text: &str) -> Result<Self, ConfigError> {
        let mut table = text
            .parse::<Table>()
            .map_err(|e| ConfigError::Parse { origin: origin.into(), msg: toml_message(text, &e) })?;
        mark_revision_1(&mut table);
        mark_ring_formulation(&mut table);
        let cfg: RunConfig = deserialize(Value::Table(table), "").map_err(|e| match e {
            ConfigError::Invalid(InvalidValue { key, msg }) => {
                ConfigError::Parse { origin: origin.into(), msg: format!("`{key}`: {msg}") }
            }
            e => e,
        })?;
        cfg.validate()?;
        Ok(cfg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sets(s: &[&str]) -> Overrides {
        Overrides { sets: s.iter().map(|x| x.to_string()).collect(), ..Default::default() }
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
        let (mut r2, r3) = (preset("ur5-reacher", 2, 2).0, preset("ur5-reacher", 2, 3).0);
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
        let r = two.env.ring.as_ref().unwrap();
        assert_eq!((r.formulation, r.end_goal, r.sub_max, r.sub_threshold), (2, EndGoal::Mean, 6.0, 1.0));
        assert_eq!((two.hac.action_l2, two.hac.lr_actor, two.hac.lr_critic), (1.0, 1e-4, 1e-4));
        let one = RunConfig::resolve(&sets(&["env=ring", "env.ring.formulation=1"])).unwrap();
        assert_eq!(one.env.ring.as_ref().unwrap(), &RingTaskParams::first());
        assert_eq!((one.hac.action_l2, one.hac.lr_actor, one.hac.lr_critic), (0.0, 1e-3, 1e-3));
        // A key set beside the formulation overrides its preset.
        let c = RunConfig::resolve(&sets(&["env=ring", "env.ring.sub_max=8", "hac.action_l2=0.5"])).unwrap();
        assert_eq!((c.env.ring.as_ref().unwrap().sub_max, c.env.ring.as_ref().unwrap().formulation), (8.0, 2));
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
        assert_eq!(fig.env.ring.as_ref().unwrap().formulation, 2);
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
        assert_eq!(
            c0.env.ring.as_ref().unwrap(),
            &RingTaskParams { ring: c0.env.ring.clone().unwrap().ring, ..RingTaskParams::first() }
        );
        assert_eq!((c0.hac.action_l2, c0.hac.lr_actor), (0.0, 1e-3));
        // Older still: no task keys under [env.ring] and no `hac.action_l2` (a run from before issue 17). It is
        // formulation 1, with that formulation's end goal and subgoal range and no action penalty.
        let task_keys =
            ["end_goal", "end_thresholds", "subgoal", "sub_threshold", "sub_min", "sub_max", "sub_gap", "action_l2"];
        let older: String =
            c0_text.lines().filter(|l| !task_keys.iter().any(|k| l.starts_with(k))).map(|l| format!("{l}\n")).collect();
        let c = RunConfig::from_toml("older/config.toml", &older).unwrap();
        assert_eq!(c, c0);
        assert_eq!(c.env.ring.as_ref().unwrap().end_goal, EndGoal::MeanStd);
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
            .filter(|l| !["exploration_revision", "sync_fallback", "output"].iter().any(|k| l.starts_with(k)))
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
        let h = c.env.highway.clone().unwrap();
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
        let r = c.env.ring.clone().unwrap();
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
