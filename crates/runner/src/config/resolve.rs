//! Resolution: the user's settings (a `--config` file brought to the current schema, flags, `--set`) over the
//! layered presets ([`super::presets`]), checked against the schema: unknown keys are refused, every value is
//! range-checked, naming the key.

use toml::{Table, Value};

use hacesak_env::InvalidValue;
use hacesak_envs::{DEFAULT_TASK, TaskDecl};

use super::presets::{layered, variant_layer};
use super::{ConfigError, DEFAULT_REVISION, EnvSel, MAX_SEED, REVISIONS, RunConfig, invalid, quote};
use crate::variants::{self, Variant};

/// Recursively merges `over` into `base`, rejecting keys `base` does not have.
pub(super) fn merge(base: &mut Table, over: &Table, prefix: &str) -> Result<(), ConfigError> {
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

/// Inserts `v` at the dotted `path` of `t`, making the tables on the way (a value in the way is replaced).
pub(super) fn insert_path(t: &mut Table, path: &[String], v: Value) {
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

/// A check of a task's parameters that relates two keys (a road's `control_min < control_max`,
/// `success_window ≤ horizon`) names one of them, which may not be the one the user wrote: when the key named
/// is not among the user's `env.NAME.*` keys, the user's key whose preset value (from `presets`, the schema of
/// `env`) makes the parameters valid is named instead, with the same message.
fn blame_written_key(e: ConfigError, user: &Table, presets: &Table, cfg: &RunConfig) -> ConfigError {
    let ConfigError::Invalid(InvalidValue { key, msg }) = &e else { return e };
    let name = cfg.env.name.as_str();
    let prefix = format!("env.{name}.");
    let Some(named) = key.strip_prefix(&prefix) else { return e };
    let Some(params) = hacesak_envs::find(name).and_then(|d| d.params.clone()) else { return e };
    let (Some(Value::Table(given)), Some(Value::Table(preset))) =
        (user.get("env").and_then(|v| v.get(name)), presets.get(name))
    else {
        return e;
    };
    let mut written = Vec::new();
    leaf_paths(given, "", &mut written);
    if written.iter().any(|w| w == named) {
        return e;
    }
    let valid = |t: &Table| (params.read)(Value::Table(t.clone())).is_ok_and(|t| (params.check)(&t).is_ok());
    let mut preset = preset.clone();
    for w in written {
        let mut trial = cfg.env.params.clone();
        if let (Some(default), Some(slot)) = (leaf_mut(&mut preset, &w), leaf_mut(&mut trial, &w)) {
            *slot = default.clone();
            if valid(&trial) {
                return invalid(&format!("{prefix}{w}"), msg.clone());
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

/// What a `--config` file says of itself, before flags and sets: the revision of the exploration rule and its
/// `env` (where a task's preset-picking parameter, the ring's formulation, sits: named, or inferred for an old
/// `config.toml`), which a flag or `--set` may not switch underneath its settings.
struct FileMarks {
    revision: Option<Value>,
    env: Option<Value>,
}

/// The user's settings as one table: the `--config` file (brought to the current schema), then the flags, then
/// the `--set`s.
fn user_settings(o: &Overrides) -> Result<(Table, FileMarks), ConfigError> {
    let mut user = Table::new();
    if let Some((origin, text)) = &o.file {
        user = super::parse(origin, text)?;
        super::migrate::to_current(&mut user)?;
    }
    if let Some(env) = user.get_mut("env") {
        name_to_table(env);
    }
    let marks = FileMarks {
        revision: user.get("hac").and_then(|h| h.get("exploration_revision")).cloned(),
        env: user.get("env").cloned(),
    };
    for (k, v) in &o.flags {
        insert_setting(&mut user, &k.split('.').map(str::to_string).collect::<Vec<_>>(), v.clone());
    }
    for s in &o.sets {
        let (path, v) = parse_set(s)?;
        insert_setting(&mut user, &path, v);
    }
    Ok((user, marks))
}

/// The task, variant and level count the user chose (the defaults: [`DEFAULT_TASK`], hac-2l, the variant's).
fn chosen(user: &Table) -> Result<(String, String, &'static Variant, usize), ConfigError> {
    let env = match user.get("env") {
        None => DEFAULT_TASK.to_string(),
        Some(Value::Table(t)) => match t.get("name") {
            None => DEFAULT_TASK.to_string(),
            Some(Value::String(s)) => s.clone(),
            Some(v) => return Err(invalid("env.name", format!("expected a string, got {v}"))),
        },
        Some(v) => return Err(invalid("env", format!("expected a task name, got {v}"))),
    };
    let variant_name = match user.get("variant") {
        None => "hac-2l".to_string(),
        Some(Value::String(s)) => s.clone(),
        Some(v) => return Err(invalid("variant", format!("expected a string, got {v}"))),
    };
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
    Ok((env, variant_name, variant, levels))
}

/// The revision of the exploration rule, which picks the exploration presets (a `config.toml` without the key
/// was given revision 1 by its migration); a file's own may not be switched.
fn revision_of(user: &Table, marks: &FileMarks) -> Result<u8, ConfigError> {
    let revision = match user.get("hac").and_then(|h| h.get("exploration_revision")) {
        None => DEFAULT_REVISION,
        Some(Value::Integer(r)) if REVISIONS.contains(r) => *r as u8,
        Some(v) => {
            return Err(invalid("hac.exploration_revision", format!("{v}: the revisions are 1, 2 and 3")));
        }
    };
    if let Some(f) = &marks.revision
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
    Ok(revision)
}

/// The value of the task's preset-picking parameter ([`hacesak_envs::Pick`], the ring's formulation: its
/// parameter presets and the training settings that go with them; 0 for a task without one); `env.OTHER`
/// given for another task is refused by the merge. A file's own may not be switched.
fn pick_of(user: &Table, decl: &TaskDecl, marks: &FileMarks) -> Result<i64, ConfigError> {
    let Some(pick) = decl.pick() else { return Ok(0) };
    let name = decl.name.as_str();
    let at = |env: Option<&Value>| env.and_then(|e| e.get(name)).and_then(|p| p.get(pick.key)).cloned();
    let key = format!("env.{name}.{}", pick.key);
    let noun = pick.noun;
    let value = match at(user.get("env")) {
        None => pick.default,
        Some(Value::Integer(v)) if pick.values.contains(&v) => v,
        Some(v) => return Err(invalid(&key, format!("{v}: the {noun}s are {}", pick.values_in_words()))),
    };
    if let Some(f) = at(marks.env.as_ref())
        && f.as_integer() != Some(value)
    {
        return Err(invalid(
            &key,
            format!(
                "the config file is a {noun}-{f} configuration (its {name} and training settings are that \
                 {noun}'s); {value} would mix the two: start from the task's preset, or edit the file"
            ),
        ));
    }
    Ok(value)
}

/// The schema of `env` as a table, with the task's parameter presets for `pick`; an empty model means the
/// task's own.
fn env_presets(decl: &TaskDecl, pick: i64) -> Result<Table, ConfigError> {
    let mut t = Table::new();
    t.insert("name".into(), Value::String(decl.name.clone()));
    t.insert("model".into(), Value::String(String::new()));
    if let Some(p) = &decl.params {
        let values = (p.preset)(pick).map_err(|e| ConfigError::Invalid(e.under("env")))?;
        t.insert(decl.name.clone(), Value::Table(values));
    }
    Ok(t)
}

impl RunConfig {
    /// Resolves the presets (task, revision, variant: [`super::presets`]), the `--config` file, the flags and
    /// the `--set`s, in that order (later wins), into a validated configuration.
    pub fn resolve(o: &Overrides) -> Result<Self, ConfigError> {
        let (user, marks) = user_settings(o)?;
        let (env, variant_name, variant, levels) = chosen(&user)?;
        let revision = revision_of(&user, &marks)?;
        let decl = hacesak_envs::find(&env).ok_or_else(|| invalid("env", format!("unknown task `{env}`")))?;
        let pick = pick_of(&user, &decl, &marks)?;
        surprise_keys_of(&user, revision)?;
        let (mut hac, train) = layered(&env, levels, revision, pick)?;
        variant_layer(variant, &mut hac);
        let base = RunConfig { env: EnvSel::named(&env), variant: variant_name, seed: 0, levels, train, hac };
        let mut table = Table::try_from(&base).map_err(|e| invalid("", e.to_string()))?;
        let presets = env_presets(&decl, pick)?;
        table.insert("env".into(), Value::Table(presets.clone()));
        merge(&mut table, &user, "")?;
        let cfg: RunConfig = super::deserialize(Value::Table(table), "")?;
        cfg.validate().map_err(|e| blame_written_key(e, &user, &presets, &cfg))?;
        Ok(cfg)
    }
}
