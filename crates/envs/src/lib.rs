//! hacesak's tasks, one file each, and a registry by name.
//!
//! | name | file | what |
//! |---|---|---|
//! | `pendulum` | [`pendulum`] | HAC's inverted pendulum, integrated natively |
//! | `point-four-rooms` | [`point_four_rooms`] | a point mass in the Ant Four Rooms wall layout |
//! | `ur5-reacher` | [`hacesak_mujoco::ur5`] | HAC's UR5 Reacher on MuJoCo 3.17 |
//! | `ant-reacher` | [`hacesak_mujoco::ant`] | HAC's Ant Reacher on MuJoCo 3.17 |
//! | `ant-four-rooms` | [`hacesak_mujoco::ant`] | HAC's Ant Four Rooms on MuJoCo 3.17 |
//! | `ring` | [`hacesak_traffic::task`] | the Ring Road, simulated natively |
//! | `highway` | [`hacesak_traffic::highway_task`] | the Highway, simulated natively |
//!
//! Each task declares itself in its own file ([`TaskDecl`], e.g. [`pendulum::declaration`]): its name and
//! description, whether it takes a model file (the MuJoCo tasks, [`make_with`]), its parameters (the traffic
//! tasks': `env.ring.*`, `env.highway.*`) with the one that picks presets (the ring's `formulation`), its presets
//! per level count, its own migration of older configurations, how to make it, and what pictures of it need. The
//! runner and the tools read the declarations ([`find`], [`declarations`]) and know no task by name.
//!
//! The registry is open: a program that uses the library adds a task of its own with [`register`] (declared in
//! full) or [`register_factory`] (a name, a description and a factory), and from then on the runner trains,
//! evaluates, checkpoints and resumes it by name like a built-in one (`crates/runner/examples/custom_task.rs`).
#![cfg_attr(test, allow(clippy::too_many_lines))]

use std::path::Path;
use std::sync::{Arc, LazyLock, RwLock};

pub use hacesak_env::decl::{
    Layer, MakeTask, Param, Params, Pick, Table, TaskDecl, TaskParams, TopDown, Value, from_table, maker, no_presets,
    param,
};
use hacesak_env::{EnvError, InvalidValue, Task};
pub use hacesak_mujoco::PhysicsBench;
use hacesak_mujoco::{MjTask, Robot, ant, ur5};

pub mod pendulum;
pub mod point_four_rooms;

/// The task a run gets unless it names one (`env`).
pub const DEFAULT_TASK: &str = point_four_rooms::NAME;

/// The built-in tasks' declarations, each from its own file.
static BUILT_IN: LazyLock<Vec<Arc<TaskDecl>>> = LazyLock::new(|| {
    [
        pendulum::declaration(),
        point_four_rooms::declaration(),
        ur5::declaration(),
        ant::reacher_declaration(),
        ant::four_rooms_declaration(),
        hacesak_traffic::task::declaration(),
        hacesak_traffic::highway_task::declaration(),
    ]
    .into_iter()
    .map(Arc::new)
    .collect()
});

/// Makes a task a program registered without parameters ([`register_factory`]).
pub type TaskFactory = Arc<dyn Fn() -> Result<Arc<dyn Task>, EnvError> + Send + Sync>;

/// The tasks registered by the program, in the order registered.
static REGISTERED: RwLock<Vec<Arc<TaskDecl>>> = RwLock::new(Vec::new());

/// Every task's declaration: the built-in ones, then those the program registered.
pub fn declarations() -> Vec<Arc<TaskDecl>> {
    let mut v = BUILT_IN.clone();
    if let Ok(r) = REGISTERED.read() {
        v.extend(r.iter().cloned());
    }
    v
}

/// The declaration of the task `name`, built-in or registered.
pub fn find(name: &str) -> Option<Arc<TaskDecl>> {
    if let Some(d) = BUILT_IN.iter().find(|d| d.name == name) {
        return Some(d.clone());
    }
    REGISTERED.read().ok()?.iter().find(|d| d.name == name).cloned()
}

/// Names and one-line descriptions of every task: the built-in ones, then those the program registered.
pub fn list() -> Vec<(String, String)> {
    declarations().iter().map(|d| (d.name.clone(), d.description.clone())).collect()
}

/// Adds a task of the program's own, declared in full ([`TaskDecl`]: its name of lower-case letters, digits
/// and `-`, not a built-in task's name, not registered before; its parameters, presets and pictures, checked
/// by [`TaskDecl::check`]); its `make` runs each time a run, an evaluation or a resume needs the task. The
/// runner then treats it like a built-in task: `env.NAME.*` sets its parameters, its presets apply under
/// `--set hac.*` and `train.*`. A run of it resumes only in a program that has registered it again under the
/// same name.
pub fn register(decl: TaskDecl) -> Result<(), EnvError> {
    let bad = |msg: String| EnvError::from(InvalidValue::new("env", msg));
    decl.check()?;
    let name = decl.name.clone();
    if BUILT_IN.iter().any(|d| d.name == name) {
        return Err(bad(format!("task name `{name}` is a built-in task's")));
    }
    let mut r = REGISTERED.write().map_err(|_| bad("the task registry is poisoned".into()))?;
    if r.iter().any(|d| d.name == name) {
        return Err(bad(format!("task `{name}` is already registered")));
    }
    r.push(Arc::new(decl));
    Ok(())
}

/// [`register`] for a task with no parameters, no model file and no presets (HAC's defaults), made by
/// `factory` ([`TaskDecl::new`]).
pub fn register_factory(name: &str, description: &str, factory: TaskFactory) -> Result<(), EnvError> {
    register(TaskDecl::new(name, description, Arc::new(move |_: &Table, _: Option<&Path>| factory())))
}

/// Whether a task runs on MuJoCo ([`physics_bench`] measures it).
pub fn is_mujoco(name: &str) -> bool {
    [ur5::NAME, ant::REACHER, ant::FOUR_ROOMS].contains(&name)
}

/// Makes a task by its registry name, on its own model, with its default parameters.
pub fn make(name: &str) -> Result<Arc<dyn Task>, EnvError> {
    make_with(name, None, &Table::new())
}

/// For a MuJoCo task, [`hacesak_mujoco::physics_bench`] on its model; `None` for the native tasks.
pub fn physics_bench(
    name: &str,
    model: Option<&Path>,
    actions: usize,
    rounds: usize,
) -> Result<Option<PhysicsBench>, EnvError> {
    fn run<R: Robot>(
        robot: R,
        model: Option<&Path>,
        actions: usize,
        rounds: usize,
    ) -> Result<Option<PhysicsBench>, EnvError> {
        let task = match model {
            None => MjTask::new(robot),
            Some(p) => MjTask::from_file(robot, p),
        }
        .map_err(|e| EnvError::from(InvalidValue::new("env.model", e.to_string())))?;
        Ok(Some(hacesak_mujoco::physics_bench(&task, actions, rounds)))
    }
    match name {
        ur5::NAME => run(ur5::Ur5Reacher, model, actions, rounds),
        ant::REACHER => run(ant::Ant::reacher(), model, actions, rounds),
        ant::FOUR_ROOMS => run(ant::Ant::four_rooms(), model, actions, rounds),
        _ => Ok(None),
    }
}

/// Makes a task by its registry name; one that takes a model file loads `model` instead of its own; `params`
/// are its parameters (`env.NAME.*`: a table its declaration reads, or empty for its defaults).
pub fn make_with(name: &str, model: Option<&Path>, params: &Table) -> Result<Arc<dyn Task>, EnvError> {
    let decl = find(name);
    if !params.is_empty() && decl.as_ref().is_some_and(|d| d.params.is_none()) {
        return Err(EnvError::from(InvalidValue::new(
            format!("env.{name}"),
            format!("task `{name}` takes no parameters"),
        )));
    }
    if model.is_some() && !decl.as_ref().is_some_and(|d| d.takes_model) {
        return Err(EnvError::from(InvalidValue::new(
            "env.model",
            format!("task `{name}` is simulated natively and takes no model file"),
        )));
    }
    match decl {
        Some(d) => (d.make)(params, model),
        None => Err(EnvError::from(InvalidValue::new(
            "env",
            format!(
                "unknown task `{name}`; known tasks: {}",
                list().iter().map(|(n, _)| n.as_str()).collect::<Vec<_>>().join(", ")
            ),
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_listed_task_builds_with_a_valid_spec() {
        for (name, _) in list() {
            let t = make(&name).unwrap();
            assert_eq!(t.spec().name, name);
            t.spec().validate().unwrap();
        }
    }

    #[test]
    fn a_model_file_is_only_for_mujoco_tasks_and_must_exist() {
        let none = Table::new();
        let e = make_with("pendulum", Some(Path::new("x.xml")), &none).err().unwrap().to_string();
        assert!(e.contains("env.model") && e.contains("natively"), "{e}");
        let e = make_with("ant-four-rooms", Some(Path::new("/no/such.xml")), &none).err().unwrap().to_string();
        assert!(e.contains("env.model") && e.contains("/no/such.xml") && e.contains("no such file"), "{e}");
    }

    /// Every built-in declaration passes its checks (a row for each parameter and no other, values that read
    /// and check for every pick), makes its task from the values it reads, and its presets name keys of a run's
    /// configuration only.
    #[test]
    fn every_declaration_is_whole() {
        for d in declarations() {
            d.check().unwrap_or_else(|e| panic!("{}: {e}", d.name));
            if let Some(p) = &d.params {
                let picks = p.pick.map_or(vec![0], |k| k.values.to_vec());
                for v in picks {
                    let t = (p.preset)(v).unwrap();
                    assert_eq!((p.read)(Value::Table(t.clone())).unwrap(), t, "{}: a preset reads as itself", d.name);
                    assert_eq!(make_with(&d.name, None, &t).unwrap().spec().name, d.name);
                }
            }
            for levels in 1..=4 {
                for (k, _) in (d.presets)(levels, 3, d.default_pick()) {
                    assert!(k.starts_with("hac.") || k.starts_with("train."), "{}: {k}", d.name);
                }
            }
        }
        assert_eq!(find(DEFAULT_TASK).unwrap().name, "point-four-rooms");
        let e = make_with("pendulum", None, &"x = 1".parse().unwrap()).err().unwrap().to_string();
        assert!(e.contains("`env.pendulum`") && e.contains("takes no parameters"), "{e}");
        let e = make_with("ring", None, &"noise = \"x\"".parse().unwrap()).err().unwrap().to_string();
        // The road's keys are flattened into the ring's, which hides the key from serde (the runner finds it).
        assert!(e.contains("`env.ring") && e.contains("expected f64"), "{e}");
    }

    #[test]
    fn unknown_task_is_a_clear_error() {
        let e = make("nope").err().unwrap().to_string();
        assert!(e.contains("unknown task `nope`") && e.contains("pendulum"), "{e}");
    }
}
