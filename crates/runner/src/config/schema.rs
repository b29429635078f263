//! The schema: the typed configuration of a run (`config.toml`'s keys, their defaults in [`super::presets`]),
//! its range checks, and its text form.

use std::fmt;
use std::path::Path;
use std::sync::Arc;

use serde::{Deserialize, Deserializer, Serialize, Serializer};
use toml::{Table, Value};

use hacesak_env::{EnvError, InvalidValue, Task};
use hacesak_envs::Params;

use hacesak_hac::HacConfig;

use super::migrate::SCHEMA;
use super::{ConfigError, MAX_ENVS, MAX_EPISODES, MAX_EVAL_EPISODES, MAX_THREADS, invalid};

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

/// The task, its parameters and, for a task that takes one (the MuJoCo tasks), a model file in place of its
/// own.
///
/// Written `env = "NAME"`, or as a table `[env]` with `name = "NAME"`, `model = "PATH"` and the task's
/// parameters as the table `[env.NAME]` (`[env.ring]`); on the command line `--env NAME --set env.model=PATH
/// --set env.NAME.KEY=VALUE`. A model must have the task's joint and actuator names (see `hacesak_mujoco`).
#[derive(Debug, Clone, PartialEq)]
pub struct EnvSel {
    /// Task name (`hacesak envs`).
    pub name: String,
    /// An MJCF file to load instead of the task's own model.
    pub model: Option<String>,
    /// The task's parameters (`env.NAME.*`) as its declaration reads them (every key it declares), or empty
    /// when none were given (the task's defaults).
    pub params: Table,
}

impl EnvSel {
    /// The task, by name, with its default parameters.
    pub fn named(name: &str) -> Self {
        Self { name: name.into(), model: None, params: Table::new() }
    }

    /// Builds the task (loading and checking the model file, if any).
    pub fn make(&self) -> Result<Arc<dyn Task>, EnvError> {
        hacesak_envs::make_with(&self.name, self.model.as_deref().map(Path::new), &self.params)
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
        if self.model.is_none() && self.params.is_empty() {
            return s.serialize_str(&self.name);
        }
        let mut t = Table::new();
        t.insert("name".into(), Value::String(self.name.clone()));
        if let Some(m) = &self.model {
            t.insert("model".into(), Value::String(m.clone()));
        }
        if !self.params.is_empty() {
            t.insert(self.name.clone(), Value::Table(self.params.clone()));
        }
        t.serialize(s)
    }
}

/// Whether `name` is a task with parameters (whose table may sit under `env`).
fn has_params(name: &str) -> bool {
    hacesak_envs::find(name).is_some_and(|d| d.params.is_some())
}

impl<'de> Deserialize<'de> for EnvSel {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        match Value::deserialize(d)? {
            Value::String(name) => Ok(Self::named(&name)),
            Value::Table(t) => {
                // Besides `name` and `model`: a task's parameters (those of a task this program does not know,
                // under its own name, are kept for the error that it is unknown).
                let given = t.get("name").and_then(Value::as_str);
                let fits = |k: &str| has_params(k) || (Some(k) == given && hacesak_envs::find(k).is_none());
                if let Some(k) = t.keys().find(|k| !["name", "model"].contains(&k.as_str()) && !fits(k)) {
                    return Err(D::Error::custom(format!("unknown config key `env.{k}`")));
                }
                let text = |k: &str| match t.get(k) {
                    None => Ok(None),
                    Some(Value::String(s)) => Ok(Some(s.clone())),
                    Some(v) => Err(D::Error::custom(format!("`env.{k}` must be a string, got {v}"))),
                };
                let name = text("name")?.ok_or_else(|| D::Error::custom("`env` needs a `name`"))?;
                if let Some(k) = t.keys().find(|k| !["name", "model", name.as_str()].contains(&k.as_str())) {
                    return Err(D::Error::custom(format!("`env.{k}`: {k} parameters given for task `{name}`")));
                }
                let named = |e: ConfigError| D::Error::custom(e.to_string().replacen("invalid value for ", "", 1));
                let params = match (t.get(&name), hacesak_envs::find(&name).and_then(|d| d.params.clone())) {
                    (None, _) => Table::new(),
                    (Some(v), Some(p)) => deserialize_params(&p, v.clone(), &format!("env.{name}")).map_err(named)?,
                    (Some(Value::Table(raw)), None) => raw.clone(),
                    (Some(v), None) => return Err(D::Error::custom(format!("`env.{name}` must be a table, got {v}"))),
                };
                Ok(Self { name, model: text("model")?.filter(|m| !m.is_empty()), params })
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

impl RunConfig {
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
        self.train.validate()?;
        self.hac.validate("hac")?;
        self.env.validate()
    }

    /// The configuration as TOML text (what `config.toml` holds), in the current format ([`SCHEMA`]).
    pub fn to_toml(&self) -> String {
        let mut s =
            String::from("# hacesak run configuration (resolved; pass it back with --config to repeat the run)\n");
        s.push_str(&format!("schema = {SCHEMA}\n"));
        s.push_str(&toml::to_string(self).unwrap_or_default());
        s
    }

    /// Reads a resolved configuration written by [`RunConfig::to_toml`], of this build's format or an older
    /// one (brought to the current one by [`super::migrate`]).
    pub fn from_toml(origin: &str, text: &str) -> Result<Self, ConfigError> {
        let mut table = super::parse(origin, text)?;
        let in_file = |e: ConfigError| match e {
            ConfigError::Invalid(InvalidValue { key, msg }) => {
                ConfigError::Parse { origin: origin.into(), msg: format!("`{key}`: {msg}") }
            }
            e => e,
        };
        super::migrate::to_current(&mut table).map_err(in_file)?;
        let cfg: RunConfig = super::deserialize(Value::Table(table), "").map_err(in_file)?;
        cfg.validate()?;
        Ok(cfg)
    }
}

/// `text` (a `config.toml` of any format version) with its training budget set to `episodes`, every other
/// line as it was: an old file keeps its format (it is never upgraded by a budget change). `None` when the file
/// does not hold `episodes = …` on a line of its own under `[train]` (then [`RunConfig::to_toml`] is written).
pub fn with_episodes(text: &str, episodes: usize) -> Option<String> {
    let mut section = "";
    let mut done = false;
    let mut out = String::with_capacity(text.len() + 8);
    for line in text.split_inclusive('\n') {
        let bare = line.trim();
        if bare.starts_with('[') {
            section = bare;
        }
        let key = bare.split_once('=').map(|(k, _)| k.trim());
        if !done && section == "[train]" && key == Some("episodes") {
            out.push_str(&format!("episodes = {episodes}{}", if line.ends_with('\n') { "\n" } else { "" }));
            done = true;
        } else {
            out.push_str(line);
        }
    }
    done.then_some(out)
}

impl TrainConfig {
    /// Counts that must be at least 1, and the limits of the sizes.
    fn validate(&self) -> Result<(), ConfigError> {
        let t = self;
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
        Ok(())
    }
}

impl EnvSel {
    /// The task's parameters (built, so their checks run) and the model file (loaded and checked now, so a bad
    /// file is reported before a run folder exists).
    fn validate(&self) -> Result<(), ConfigError> {
        let decl = hacesak_envs::find(&self.name);
        if !self.params.is_empty() || decl.as_ref().is_some_and(|d| d.params.is_some()) {
            self.make().map_err(|e| match e {
                EnvError::Invalid(e) => ConfigError::Invalid(e),
                e => invalid("env", e.to_string()),
            })?;
        }
        if self.model.is_some() {
            if !decl.as_ref().is_some_and(|d| d.takes_model) {
                return Err(invalid("env.model", format!("task `{}` takes no model file", self.name)));
            }
            self.make().map_err(|e| {
                let msg = match e {
                    EnvError::Invalid(e) => e.msg,
                    e => e.to_string(),
                };
                invalid("env.model", msg)
            })?;
        }
        Ok(())
    }
}

/// A task's parameters read by its declaration ([`Params::read`]), naming the key at fault. Where the
/// parameters flatten a sub-struct (the traffic roads' `#[serde(flatten)]`), serde loses the failing key's
/// path: when the error names only the table, each value is replaced in turn by its default until the table
/// reads, and that key (or that key inside a sub-table) is named.
fn deserialize_params(p: &Params, v: Value, prefix: &str) -> Result<Table, ConfigError> {
    let e = match (p.read)(v.clone()) {
        Ok(t) => return Ok(t),
        Err(e) => super::key_error(prefix, &e.path, &e.msg),
    };
    let ConfigError::Invalid(InvalidValue { key, msg }) = e else { return Err(e) };
    let ok = |t: &Table| (p.read)(Value::Table(t.clone())).is_ok();
    if key == prefix
        && let Value::Table(t) = &v
    {
        let d = (p.default)();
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
