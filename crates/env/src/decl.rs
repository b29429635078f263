//! Task declarations: what a task says of itself, in its own file, so that the runner and the tools know no
//! task by name (EnvPool's model: each environment declares its spec, parameters and defaults).
//!
//! A [`TaskDecl`] holds a task's name and description, whether it takes a model file, its parameters
//! ([`Params`]: a table of keys with their bounds and meaning, how to read and check them, their values, and
//! the parameter that picks presets, [`Pick`]), its presets (the settings of a run of it, a [`Layer`]), its own
//! migration of configurations written before the format number, how to make it, and what pictures of its
//! episodes need ([`TopDown`], [`TaskDecl::subgoals_on_end_dims`]). The registry of declarations by name is
//! `hacesak_envs`'s; a program adds its own there.
//!
//! Parameters travel as a TOML table ([`Table`]): `env.NAME.*` in a run's configuration, every key the task
//! declares once read ([`Params::read`]), or empty where none were given (the task's defaults).

use std::fmt;
use std::path::Path;
use std::sync::Arc;

use serde::Serialize;
use serde::de::DeserializeOwned;
pub use toml::{Table, Value};

use crate::{EnvError, InvalidValue, Task};

/// One layer of presets: dotted keys of a run's configuration (`hac.horizon`, `train.episodes`) and their
/// values, applied in order over HAC's defaults.
pub type Layer = Vec<(&'static str, Value)>;

/// Makes a task from its parameters (a table [`Params::read`] wrote, or empty: the task's defaults) and, for a
/// task that takes one, a model file in place of its own. An error names its key (`env.NAME.KEY`,
/// `env.model`).
pub type MakeTask = Arc<dyn Fn(&Table, Option<&Path>) -> Result<Arc<dyn Task>, EnvError> + Send + Sync>;

/// A [`MakeTask`] of `f`.
pub fn maker<F>(f: F) -> MakeTask
where
    F: Fn(&Table, Option<&Path>) -> Result<Arc<dyn Task>, EnvError> + Send + Sync + 'static,
{
    Arc::new(f)
}

/// A task's presets: the settings (`hac.*`, `train.*`) of a run of it with `levels` levels under exploration
/// revision `revision`, for the value `pick` of its preset-picking parameter ([`Pick`]; 0 for a task without
/// one). An empty layer leaves HAC's defaults.
pub type Presets = fn(levels: usize, revision: u8, pick: i64) -> Layer;

/// Everything the runner and the tools know of one task.
#[derive(Clone)]
pub struct TaskDecl {
    /// Registry name: lower-case letters, digits and `-` (`env = "NAME"`).
    pub name: String,
    /// One line of what it is (`hacesak envs`).
    pub description: String,
    /// Whether it takes a model file in place of its own (`env.model`; the MuJoCo tasks).
    pub takes_model: bool,
    /// Its parameters (`env.NAME.*`), if it has any.
    pub params: Option<Params>,
    /// Its presets ([`Presets`]; [`no_presets`]: HAC's defaults).
    pub presets: Presets,
    /// Its own part of the migration of a configuration of format version 0 (written before `config.toml` said
    /// its format) to version 1, run on the whole configuration's table (`env.NAME` holds the parameters,
    /// `hac` and `train` the settings) of a whole resolved configuration whose `[env]` table names this task,
    /// after the runner's own part. `None`: nothing to do.
    pub migrate_v0: Option<fn(&mut Table)>,
    /// Makes it.
    pub make: MakeTask,
    /// For a task on a plane seen from above: what its pictures draw (episode pictures, exploration maps).
    pub top_down: Option<TopDown>,
    /// Whether subgoal dimension `k` measures what end-goal dimension `k` does (so that pictures draw subgoals
    /// over the end goal's panels); false where the subgoal space is another (the traffic tasks: an AV's speed).
    pub subgoals_on_end_dims: bool,
}

impl TaskDecl {
    /// A task with no parameters, no model file, no presets (HAC's defaults) and no pictures of its own, made
    /// by `make` (its parameters are always empty, its model always `None`); set the other fields to declare
    /// more.
    pub fn new(name: &str, description: &str, make: MakeTask) -> Self {
        Self {
            name: name.into(),
            description: description.into(),
            takes_model: false,
            params: None,
            presets: no_presets,
            migrate_v0: None,
            make,
            top_down: None,
            subgoals_on_end_dims: true,
        }
    }

    /// The parameter that picks its presets, if any.
    pub fn pick(&self) -> Option<&Pick> {
        self.params.as_ref().and_then(|p| p.pick.as_ref())
    }

    /// The value of [`TaskDecl::pick`] a run gets unless it sets one (0 without such a parameter).
    pub fn default_pick(&self) -> i64 {
        self.pick().map_or(0, |p| p.default)
    }

    /// Checks what a declaration can get wrong: a name of lower-case letters, digits and `-`; parameters whose
    /// values for every pick read and pass their checks, with a row for each of their keys and no other; a
    /// preset-picking parameter among them whose default is one of its values.
    pub fn check(&self) -> Result<(), InvalidValue> {
        let name = &self.name;
        let bad = |msg: String| InvalidValue::new("env", msg);
        if name.is_empty() || !name.bytes().all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-') {
            return Err(bad(format!("task name {name:?}: use lower-case letters, digits and `-`")));
        }
        let Some(p) = &self.params else { return Ok(()) };
        if ["name", "model"].contains(&name.as_str()) {
            return Err(bad(format!(
                "task name `{name}`: a task with parameters may not take the name of a key of `env`"
            )));
        }
        let picks = p.pick.map_or(vec![0], |k| k.values.to_vec());
        if let Some(k) = p.pick
            && !k.values.contains(&k.default)
        {
            return Err(bad(format!("task `{name}`: its default {} {} is not one of its values", k.noun, k.default)));
        }
        for v in picks {
            let t = (p.preset)(v).map_err(|e| e.under("env"))?;
            (p.check)(&t).map_err(|e| bad(format!("task `{name}`: its parameters' values do not check: {e}")))?;
            let leaves = leaf_keys(&t);
            if let Some(k) = leaves.iter().find(|k| !p.rows.iter().any(|r| r.key == k.as_str())) {
                return Err(bad(format!("task `{name}`: parameter `{k}` has no row (key, bounds, meaning)")));
            }
            if let Some(r) = p.rows.iter().find(|r| !leaves.iter().any(|k| k == r.key)) {
                return Err(bad(format!("task `{name}`: the row of `{}` is no parameter of its", r.key)));
            }
        }
        if let Some(k) = p.pick
            && !p.rows.iter().any(|r| r.key == k.key)
        {
            return Err(bad(format!("task `{name}`: its preset-picking parameter `{}` is not one of its", k.key)));
        }
        Ok(())
    }
}

impl fmt::Debug for TaskDecl {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("TaskDecl")
            .field("name", &self.name)
            .field("takes_model", &self.takes_model)
            .field("params", &self.params.as_ref().map(|p| p.rows.len()))
            .field("top_down", &self.top_down)
            .field("subgoals_on_end_dims", &self.subgoals_on_end_dims)
            .finish_non_exhaustive()
    }
}

/// The presets of a task without any: an empty layer, HAC's defaults.
pub fn no_presets(_levels: usize, _revision: u8, _pick: i64) -> Layer {
    Vec::new()
}

/// One parameter of a task, as the configuration reference shows it (its default comes from the values,
/// [`Params::preset`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Param {
    /// The key under `env.NAME`, dotted inside a sub-table (`noise`, `idm.accel`).
    pub key: &'static str,
    /// The values it may take, in words.
    pub bounds: &'static str,
    /// What it means.
    pub help: &'static str,
}

/// A [`Param`].
pub const fn param(key: &'static str, bounds: &'static str, help: &'static str) -> Param {
    Param { key, bounds, help }
}

/// Why a parameter table did not read: where (serde's path inside the table: `noise`, `idm.accel`, or `.` for
/// the table itself) and what.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReadError {
    /// The path of the value at fault.
    pub path: String,
    /// The deserializer's message.
    pub msg: String,
}

/// A parameter whose value picks presets: the values of the other parameters ([`Params::preset`]) and the
/// run's settings ([`TaskDecl::presets`]). A run keeps the value it was made with: a configuration file's own
/// may not be switched by a flag or `--set` (that would lay one value's settings under another's).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pick {
    /// Its key among the parameters (`formulation`).
    pub key: &'static str,
    /// What one value is called, in messages (`formulation`: "the formulations are 1 and 2", "a formulation-1
    /// configuration").
    pub noun: &'static str,
    /// The values it may take.
    pub values: &'static [i64],
    /// The value a run gets unless it sets one.
    pub default: i64,
}

impl Pick {
    /// The values in words: `1 and 2`, `1, 2 and 3`.
    pub fn values_in_words(&self) -> String {
        let v: Vec<String> = self.values.iter().map(i64::to_string).collect();
        match v.split_last() {
            None => String::new(),
            Some((last, [])) => last.clone(),
            Some((last, rest)) => format!("{} and {last}", rest.join(", ")),
        }
    }
}

/// A task's parameters: the keys under `env.NAME` with their bounds and meaning, and how to read, check and
/// preset them (for a typed struct: [`Params::typed`]).
#[derive(Debug, Clone)]
pub struct Params {
    /// One row per leaf key of the values (a unit test of `hacesak_envs` and [`TaskDecl::check`] hold them
    /// equal).
    pub rows: Vec<Param>,
    /// Reads the parameters a configuration gives (all of them or some; missing ones take the values the
    /// reader gives them) into the full table, or says where it failed.
    pub read: fn(Value) -> Result<Table, ReadError>,
    /// The values of the typed parameters' `Default` (what a key the user set but could not read is compared
    /// with, to name it).
    pub default: fn() -> Table,
    /// The values a run starts from for a pick ([`Pick`]; 0 for a task without one): its parameter presets.
    pub preset: fn(i64) -> Result<Table, InvalidValue>,
    /// Reads and range-checks a full table, naming the key at fault (`NAME.KEY`).
    pub check: fn(&Table) -> Result<(), InvalidValue>,
    /// The parameter that picks presets, if any.
    pub pick: Option<Pick>,
}

/// Parameters as a typed struct: read and written by serde (missing keys take what its `Deserialize` gives
/// them), range-checked by [`TaskParams::check`].
pub trait TaskParams: Serialize + DeserializeOwned + Default {
    /// Range checks, naming the key at fault (`NAME.KEY`).
    fn check(&self) -> Result<(), InvalidValue>;
}

impl Params {
    /// The parameters of the typed `T`, with its `rows`: its `Default` is its values (no [`Pick`]; add one with
    /// [`Params::with_pick`]).
    pub fn typed<T: TaskParams>(rows: Vec<Param>) -> Self {
        Self {
            rows,
            read: read_typed::<T>,
            default: default_table::<T>,
            preset: |_| Ok(default_table::<T>()),
            check: check_typed::<T>,
            pick: None,
        }
    }

    /// The same with `pick` choosing the values of the others by `preset`.
    pub fn with_pick(self, pick: Pick, preset: fn(i64) -> Result<Table, InvalidValue>) -> Self {
        Self { pick: Some(pick), preset, ..self }
    }
}

/// `t` as a table of its values.
pub fn to_table<T: Serialize>(t: &T) -> Result<Table, String> {
    match Value::try_from(t) {
        Ok(Value::Table(t)) => Ok(t),
        Ok(v) => Err(format!("parameters must be a table, got {v}")),
        Err(e) => Err(e.to_string()),
    }
}

/// The typed parameters `T` of the task `name` from their table: `T`'s `Default` for an empty one (none were
/// given), else the table read (an error names the key, `NAME.KEY`).
pub fn from_table<T: DeserializeOwned + Default>(name: &str, params: &Table) -> Result<T, InvalidValue> {
    if params.is_empty() {
        return Ok(T::default());
    }
    serde_path_to_error::deserialize::<_, T>(Value::Table(params.clone())).map_err(|e| {
        let path = e.path().to_string();
        let key = if path == "." { name.to_string() } else { format!("{name}.{path}") };
        InvalidValue::new(key, e.inner().message())
    })
}

/// The dotted paths of the values (not the tables) in `t`, in its order.
pub fn leaf_keys(t: &Table) -> Vec<String> {
    fn walk(t: &Table, prefix: &str, out: &mut Vec<String>) {
        for (k, v) in t {
            let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
            match v {
                Value::Table(sub) => walk(sub, &key, out),
                _ => out.push(key),
            }
        }
    }
    let mut out = Vec::new();
    walk(t, "", &mut out);
    out
}

fn read_typed<T: TaskParams>(v: Value) -> Result<Table, ReadError> {
    let t: T = serde_path_to_error::deserialize(v)
        .map_err(|e| ReadError { path: e.path().to_string(), msg: e.inner().message().to_string() })?;
    to_table(&t).map_err(|msg| ReadError { path: ".".into(), msg })
}

fn default_table<T: TaskParams>() -> Table {
    to_table(&T::default()).unwrap_or_default()
}

fn check_typed<T: TaskParams>(t: &Table) -> Result<(), InvalidValue> {
    let p: T = Value::Table(t.clone()).try_into().map_err(|e: toml::de::Error| InvalidValue::new("", e.message()))?;
    p.check()
}

/// What pictures of a task on a plane seen from above draw, in its state's first two coordinates (m): the
/// interior `[−cage, cage]²` and the wall boxes in it; and, where the task has one, the test of a position
/// being blocked (by a wall or the cage) that exploration maps count free cells with.
#[derive(Debug, Clone, Copy)]
pub struct TopDown {
    /// Half-width of the interior.
    pub cage: f32,
    /// The inner wall boxes as `(x_min, x_max, y_min, y_max)`.
    pub walls: &'static [(f32, f32, f32, f32)],
    /// Whether the task's body at `(x, y)` overlaps a wall or leaves the interior (`None`: maps are not drawn).
    pub blocked: Option<fn(f32, f32) -> bool>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    #[serde(default)]
    struct Speeds {
        speed: f32,
        inner: Inner,
    }

    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    #[serde(default)]
    struct Inner {
        gain: f64,
    }

    impl Default for Speeds {
        fn default() -> Self {
            Self { speed: 0.5, inner: Inner::default() }
        }
    }

    impl Default for Inner {
        fn default() -> Self {
            Self { gain: 1.0 }
        }
    }

    impl TaskParams for Speeds {
        fn check(&self) -> Result<(), InvalidValue> {
            if self.speed > 0.0 { Ok(()) } else { Err(InvalidValue::new("speeds.speed", "must be positive")) }
        }
    }

    fn decl() -> TaskDecl {
        let make = maker(|_, _| Err(EnvError::ZeroEnvs(0)));
        TaskDecl {
            params: Some(Params::typed::<Speeds>(vec![
                param("speed", "> 0", "how fast"),
                param("inner.gain", "any", "how much"),
            ])),
            ..TaskDecl::new("speeds", "a test", make)
        }
    }

    #[test]
    fn typed_parameters_read_in_full_and_name_the_key_at_fault() {
        let p = decl().params.unwrap();
        let mut given = Table::new();
        given.insert("speed".into(), Value::Float(2.0));
        let t = (p.read)(Value::Table(given)).unwrap();
        assert_eq!(leaf_keys(&t), ["inner.gain", "speed"].map(String::from).to_vec());
        assert_eq!(from_table::<Speeds>("speeds", &t).unwrap().speed, 2.0);
        assert_eq!(from_table::<Speeds>("speeds", &Table::new()).unwrap(), Speeds::default());
        let bad: Table = "[inner]\ngain = \"x\"\n".parse().unwrap();
        let e = (p.read)(Value::Table(bad.clone())).unwrap_err();
        assert_eq!(e.path, "inner.gain");
        assert_eq!(from_table::<Speeds>("speeds", &bad).unwrap_err().key, "speeds.inner.gain");
        let slow: Table = "speed = -1.0\n".parse().unwrap();
        assert_eq!((p.check)(&(p.read)(Value::Table(slow)).unwrap()).unwrap_err().key, "speeds.speed");
        assert_eq!((p.default)(), (p.preset)(0).unwrap());
    }

    #[test]
    fn a_declaration_is_checked() {
        decl().check().unwrap();
        let mut d = decl();
        d.name = "Speeds".into();
        assert!(d.check().unwrap_err().msg.contains("lower-case"));
        let mut d = decl();
        d.params.as_mut().unwrap().rows.pop();
        assert!(d.check().unwrap_err().msg.contains("`inner.gain` has no row"));
        let mut d = decl();
        d.params.as_mut().unwrap().rows.push(param("extra", "", ""));
        assert!(d.check().unwrap_err().msg.contains("`extra` is no parameter"));
        let pick = Pick { key: "speed", noun: "speed", values: &[1, 2], default: 3 };
        let d = TaskDecl { params: Some(decl().params.unwrap().with_pick(pick, |_| Ok(Table::new()))), ..decl() };
        assert!(d.check().unwrap_err().msg.contains("default speed 3"));
        assert_eq!(pick.values_in_words(), "1 and 2");
        assert_eq!(Pick { values: &[1, 2, 3], ..pick }.values_in_words(), "1, 2 and 3");
    }
}
