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
//! The MuJoCo tasks take an optional model file ([`make_with`]); the native ones have none. The traffic tasks
//! take their parameters ([`Traffic`]).
//!
//! The registry is open: a program that uses the library adds a task of its own with [`register`], and from then
//! on the runner trains, evaluates, checkpoints and resumes it by name like a built-in one
//! (`crates/runner/examples/custom_task.rs`).
#![cfg_attr(test, allow(clippy::too_many_lines))]

use std::path::Path;
use std::sync::{Arc, RwLock};

use hacesak_env::{EnvError, InvalidValue, Task};
pub use hacesak_mujoco::PhysicsBench;
use hacesak_mujoco::{MjTask, Robot, ant, ur5};

pub mod pendulum;
pub mod point_four_rooms;

/// The built-in tasks' names and one-line descriptions.
const BUILT_IN: [(&str, &str); 7] = [
    (pendulum::NAME, pendulum::DESCRIPTION),
    (point_four_rooms::NAME, point_four_rooms::DESCRIPTION),
    (ur5::NAME, ur5::DESCRIPTION),
    (ant::REACHER, ant::REACHER_DESCRIPTION),
    (ant::FOUR_ROOMS, ant::FOUR_ROOMS_DESCRIPTION),
    (hacesak_traffic::task::NAME, hacesak_traffic::task::DESCRIPTION),
    (hacesak_traffic::highway_task::NAME, hacesak_traffic::highway_task::DESCRIPTION),
];

/// Makes a task a program registered ([`register`]).
pub type TaskFactory = Arc<dyn Fn() -> Result<Arc<dyn Task>, EnvError> + Send + Sync>;

/// The tasks registered by the program: name, description, factory.
static REGISTERED: RwLock<Vec<(String, String, TaskFactory)>> = RwLock::new(Vec::new());

/// Names and one-line descriptions of every task: the built-in ones, then those the program registered.
pub fn list() -> Vec<(String, String)> {
    let mut v: Vec<(String, String)> = BUILT_IN.iter().map(|(n, d)| (n.to_string(), d.to_string())).collect();
    if let Ok(r) = REGISTERED.read() {
        v.extend(r.iter().map(|(n, d, _)| (n.clone(), d.clone())));
    }
    v
}

/// Adds a task of the program's own under `name` (lower-case letters, digits and `-`, not a built-in task's
/// name, not registered before), made by `factory` each time a run, an evaluation or a resume needs it; the
/// runner then treats it like a built-in task (presets: HAC's defaults; `--set hac.*` and `train.*` apply). A run
/// of it resumes only in a program that has registered it again under the same name.
pub fn register(name: &str, description: &str, factory: TaskFactory) -> Result<(), EnvError> {
    let bad = |msg: String| EnvError::from(InvalidValue::new("env", msg));
    if name.is_empty() || !name.bytes().all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-') {
        return Err(bad(format!("task name {name:?}: use lower-case letters, digits and `-`")));
    }
    if BUILT_IN.iter().any(|(n, _)| *n == name) {
        return Err(bad(format!("task name `{name}` is a built-in task's")));
    }
    let mut r = REGISTERED.write().map_err(|_| bad("the task registry is poisoned".into()))?;
    if r.iter().any(|(n, _, _)| n == name) {
        return Err(bad(format!("task `{name}` is already registered")));
    }
    r.push((name.to_string(), description.to_string(), factory));
    Ok(())
}

fn registered(name: &str) -> Option<TaskFactory> {
    REGISTERED.read().ok()?.iter().find(|(n, _, _)| n == name).map(|(_, _, f)| f.clone())
}

/// Whether a task runs on MuJoCo (and so takes a model file).
pub fn is_mujoco(name: &str) -> bool {
    [ur5::NAME, ant::REACHER, ant::FOUR_ROOMS].contains(&name)
}

/// Makes a task by its registry name, on its own model.
pub fn make(name: &str) -> Result<Arc<dyn Task>, EnvError> {
    make_with(name, None, Traffic::default())
}

/// Parameters of the traffic tasks (each `None`: its defaults); giving one for another task is an error.
#[derive(Debug, Clone, Copy, Default)]
pub struct Traffic<'a> {
    /// The ring's (`env.ring.*`).
    pub ring: Option<&'a hacesak_traffic::task::RingTaskParams>,
    /// The highway's (`env.highway.*`).
    pub highway: Option<&'a hacesak_traffic::highway_task::HighwayTaskParams>,
}

fn mujoco<R: Robot>(robot: R, model: Option<&Path>) -> Result<Arc<dyn Task>, EnvError> {
    let task = match model {
        None => MjTask::new(robot),
        Some(p) => MjTask::from_file(robot, p),
    };
    match task {
        Ok(t) => Ok(Arc::new(t)),
        Err(e) => Err(EnvError::from(InvalidValue::new("env.model", e.to_string()))),
    }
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

/// Makes a task by its registry name; a MuJoCo task loads `model` (an MJCF file) instead of its own; the
/// traffic tasks take their parameters from `traffic` (defaults otherwise).
pub fn make_with(name: &str, model: Option<&Path>, traffic: Traffic<'_>) -> Result<Arc<dyn Task>, EnvError> {
    use hacesak_traffic::{highway_task, task as ring};
    for (given, key, owner) in
        [(traffic.ring.is_some(), "ring", ring::NAME), (traffic.highway.is_some(), "highway", highway_task::NAME)]
    {
        if given && name != owner {
            return Err(EnvError::from(InvalidValue::new(
                format!("env.{key}"),
                format!("{key} parameters given for task `{name}`"),
            )));
        }
    }
    let param_error = |e: InvalidValue| EnvError::from(e.under("env"));
    if model.is_some() && !is_mujoco(name) {
        return Err(EnvError::from(InvalidValue::new(
            "env.model",
            format!("task `{name}` is simulated natively and takes no model file"),
        )));
    }
    match name {
        pendulum::NAME => Ok(Arc::new(pendulum::Pendulum::new())),
        point_four_rooms::NAME => Ok(Arc::new(point_four_rooms::PointFourRooms::new())),
        ur5::NAME => mujoco(ur5::Ur5Reacher, model),
        ant::REACHER => mujoco(ant::Ant::reacher(), model),
        ant::FOUR_ROOMS => mujoco(ant::Ant::four_rooms(), model),
        ring::NAME => ring::RingTask::new(traffic.ring.cloned().unwrap_or_default())
            .map(|t| Arc::new(t) as Arc<dyn Task>)
            .map_err(param_error),
        highway_task::NAME => highway_task::HighwayTask::new(traffic.highway.cloned().unwrap_or_default())
            .map(|t| Arc::new(t) as Arc<dyn Task>)
            .map_err(param_error),
        other => match registered(other) {
            Some(factory) => factory(),
            None => Err(EnvError::from(InvalidValue::new(
                "env",
                format!(
                    "unknown task `{other}`; known tasks: {}",
                    list().iter().map(|(n, _)| n.as_str()).collect::<Vec<_>>().join(", ")
                ),
            ))),
        },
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
        let e = make_with("pendulum", Some(Path::new("x.xml")), Traffic::default()).err().unwrap().to_string();
        assert!(e.contains("env.model") && e.contains("natively"), "{e}");
        let e =
            make_with("ant-four-rooms", Some(Path::new("/no/such.xml")), Traffic::default()).err().unwrap().to_string();
        assert!(e.contains("env.model") && e.contains("/no/such.xml") && e.contains("no such file"), "{e}");
    }

    #[test]
    fn unknown_task_is_a_clear_error() {
        let e = make("nope").err().unwrap().to_string();
        assert!(e.contains("unknown task `nope`") && e.contains("pendulum"), "{e}");
    }
}
