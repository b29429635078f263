//! Tasks defined in Python: a Gymnasium goal environment (goal-dictionary observations, a `Box` action space)
//! plus the facts HAC needs that Gymnasium does not give, trained by the runner like a built-in task.
//!
//! The state HAC sees is the environment's `observation` followed by its `achieved_goal`, so the end-goal
//! projection is that tail; the subgoal projection picks entries of the state (`subgoal_indices`, by default
//! the achieved goal's). Every instance is its own Python environment, stepped with the GIL taken (the batch
//! steps them on one thread). An exception raised by an environment ends that episode at once and stops the
//! training at the episode's end (with a checkpoint); the training then raises it.

use std::sync::{Arc, Mutex};

use hacesak_env::{Env, EnvError, Rng, Task, TaskFailure, TaskSpec};
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rand::RngExt;

/// The first exception one of a [`PyTask`]'s environments raised and nobody took yet, shared by the task and its
/// environments: each task instance has its own ([`Task::take_failure`] takes it).
#[derive(Clone, Default)]
struct Failure(Arc<Mutex<Option<PyErr>>>);

impl Failure {
    /// Keeps `e` unless an earlier exception is still untaken (the first one is the cause).
    fn record(&self, e: PyErr) {
        // A poisoned lock means a thread panicked holding it; the exception is then kept all the same.
        let mut slot = self.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        if slot.is_none() {
            *slot = Some(e);
        }
    }

    fn take(&self) -> Option<PyErr> {
        self.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner).take()
    }
}

/// The Python exception inside a [`TaskFailure`] a [`PyTask`] reported, as it was raised; any other error as a
/// `RuntimeError` with its message.
pub fn into_py_err(f: TaskFailure) -> PyErr {
    match f.downcast::<PyErr>() {
        Ok(e) => *e,
        Err(other) => pyo3::exceptions::PyRuntimeError::new_err(other.to_string()),
    }
}

fn bad(msg: String) -> EnvError {
    EnvError::from(hacesak_env::InvalidValue::new("env", msg))
}

/// A task whose environments are Python objects (see the module's documentation).
pub struct PyTask {
    spec: TaskSpec,
    obs_dim: usize,
    sub: Vec<usize>,
    make_env: Py<PyAny>,
    failure: Failure,
}

/// Reads a float vector out of any array-like Python object.
fn floats(obj: &Bound<'_, PyAny>) -> PyResult<Vec<f32>> {
    let np = obj.py().import("numpy")?;
    let a = np.call_method1("asarray", (obj, "float32"))?.call_method0("ravel")?;
    let a: PyReadonlyArray1<'_, f32> = a.extract()?;
    Ok(a.as_slice()?.to_vec())
}

fn goal_obs(obs: &Bound<'_, PyAny>) -> PyResult<(Vec<f32>, Vec<f32>, Vec<f32>)> {
    let get = |k: &str| -> PyResult<Vec<f32>> {
        let v = obs.get_item(k).map_err(|_| {
            pyo3::exceptions::PyValueError::new_err(format!(
                "the environment's observation has no `{k}`: a goal environment returns a dict with \
                 `observation`, `achieved_goal` and `desired_goal`"
            ))
        })?;
        floats(&v)
    };
    Ok((get("observation")?, get("achieved_goal")?, get("desired_goal")?))
}

impl PyTask {
    /// Builds the task `name` from the Python registry (`hacesak._tasks`): its environment factory and facts,
    /// checked on one environment made and reset here.
    pub fn build(py: Python<'_>, name: &str) -> Result<Self, EnvError> {
        let err = |e: PyErr| bad(format!("task `{name}`: {e}"));
        let reg = py.import("hacesak._tasks").map_err(err)?;
        let entry = reg.call_method1("lookup", (name,)).map_err(err)?;
        let make_env = entry.get_item(0).map_err(err)?.unbind();
        let facts = entry.get_item(1).map_err(err)?;
        let facts = facts.cast::<PyDict>().map_err(|e| bad(format!("task `{name}`: facts: {e}")))?;
        let env = make_env.call0(py).map_err(err)?.into_bound(py);
        let kw = PyDict::new(py);
        kw.set_item("seed", 0).map_err(err)?;
        let obs = env.call_method("reset", (), Some(&kw)).and_then(|r| r.get_item(0)).map_err(err)?;
        let (o, a, d) = goal_obs(&obs).map_err(err)?;
        if a.len() != d.len() || a.is_empty() {
            return Err(bad(format!(
                "task `{name}`: achieved_goal has {} entries and desired_goal {}: they must be equal and not empty",
                a.len(),
                d.len()
            )));
        }
        let space = env.getattr("action_space").map_err(err)?;
        let low = floats(&space.getattr("low").map_err(err)?).map_err(err)?;
        let high = floats(&space.getattr("high").map_err(err)?).map_err(err)?;
        if low.is_empty() || low.iter().chain(&high).any(|x| !x.is_finite()) {
            return Err(bad(format!("task `{name}`: the action space must be a Box with finite bounds")));
        }
        let fact = |k: &str| facts.get_item(k).ok().flatten().filter(|v| !v.is_none());
        let vec_fact = |k: &str| -> Result<Option<Vec<f32>>, EnvError> {
            fact(k).map(|v| floats(&v).map_err(|e| bad(format!("task `{name}`: {k}: {e}")))).transpose()
        };
        let (od, gd) = (o.len(), a.len());
        let sd = od + gd;
        let thr = vec_fact("end_goal_thresholds")?
            .ok_or_else(|| bad(format!("task `{name}`: end_goal_thresholds is required")))?;
        let sub: Vec<usize> = match fact("subgoal_indices") {
            None => (od..sd).collect(),
            Some(v) => v.extract().map_err(|e| bad(format!("task `{name}`: subgoal_indices: {e}")))?,
        };
        if sub.is_empty() || sub.iter().any(|&i| i >= sd) {
            return Err(bad(format!(
                "task `{name}`: subgoal_indices must be indices into the state (observation then achieved goal: {sd} entries)"
            )));
        }
        let sub_thr = vec_fact("subgoal_thresholds")?
            .unwrap_or_else(|| if sub == (od..sd).collect::<Vec<_>>() { thr.clone() } else { Vec::new() });
        let sub_low = vec_fact("subgoal_low")?.ok_or_else(|| bad(format!("task `{name}`: subgoal_low is required")))?;
        let sub_high =
            vec_fact("subgoal_high")?.ok_or_else(|| bad(format!("task `{name}`: subgoal_high is required")))?;
        let max_actions: usize = match fact("max_actions") {
            Some(v) => v.extract().map_err(|e| bad(format!("task `{name}`: max_actions: {e}")))?,
            None => return Err(bad(format!("task `{name}`: max_actions is required"))),
        };
        let terminate_on_goal: bool = match fact("terminate_on_goal") {
            Some(v) => v.extract().map_err(|e| bad(format!("task `{name}`: terminate_on_goal: {e}")))?,
            None => true,
        };
        let description: String =
            fact("description").and_then(|v| v.extract().ok()).unwrap_or_else(|| "a task defined in Python".into());
        let spec = TaskSpec {
            name: name.to_string(),
            description,
            state_dim: sd,
            action_dim: low.len(),
            action_low: low,
            action_high: high,
            end_goal_dim: gd,
            end_goal_thresholds: thr,
            subgoal_dim: sub.len(),
            subgoal_thresholds: sub_thr,
            subgoal_low: sub_low,
            subgoal_high: sub_high,
            max_actions,
            terminate_on_goal,
        };
        spec.validate()?;
        Ok(Self { spec, obs_dim: od, sub, make_env, failure: Failure::default() })
    }
}

impl Task for PyTask {
    fn spec(&self) -> &TaskSpec {
        &self.spec
    }

    fn project_end(&self, state: &[f32], out: &mut [f32]) {
        out.copy_from_slice(&state[self.obs_dim..]);
    }

    fn project_sub(&self, state: &[f32], out: &mut [f32]) {
        for (o, &i) in out.iter_mut().zip(&self.sub) {
            *o = state[i];
        }
    }

    fn new_env(&self) -> Box<dyn Env> {
        let env = Python::attach(|py| match self.make_env.call0(py) {
            Ok(e) => Some(e),
            Err(e) => {
                self.failure.record(e);
                None
            }
        });
        Box::new(PyEnv { env, obs_dim: self.obs_dim, ended: false, failure: self.failure.clone() })
    }

    fn take_failure(&self) -> Option<TaskFailure> {
        self.failure.take().map(|e| Box::new(e) as TaskFailure)
    }
}

/// One Python environment of a [`PyTask`] (`None` once it failed).
struct PyEnv {
    env: Option<Py<PyAny>>,
    obs_dim: usize,
    ended: bool,
    /// Its task's: where an exception this environment raises goes.
    failure: Failure,
}

impl PyEnv {
    fn write(&self, obs: &Bound<'_, PyAny>, state: &mut [f32], goal: Option<&mut [f32]>) -> PyResult<()> {
        let (o, a, d) = goal_obs(obs)?;
        if o.len() != self.obs_dim || o.len() + a.len() != state.len() {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "the observation changed size: {} + {} entries, expected {} + {}",
                o.len(),
                a.len(),
                self.obs_dim,
                state.len() - self.obs_dim
            )));
        }
        state[..self.obs_dim].copy_from_slice(&o);
        state[self.obs_dim..].copy_from_slice(&a);
        if let Some(g) = goal {
            g.copy_from_slice(&d);
        }
        Ok(())
    }

    fn fail(&mut self, e: PyErr) {
        self.failure.record(e);
        self.env = None;
        self.ended = true;
    }
}

impl Env for PyEnv {
    fn reset(&mut self, rng: &mut Rng, _train: bool, state: &mut [f32], goal: &mut [f32]) {
        let seed: u32 = rng.random();
        self.ended = false;
        let Some(env) = &self.env else {
            self.ended = true;
            return;
        };
        let r = Python::attach(|py| -> PyResult<()> {
            let kw = PyDict::new(py);
            kw.set_item("seed", seed)?;
            let out = env.call_method(py, "reset", (), Some(&kw))?;
            let obs = out.bind(py).get_item(0)?;
            self.write(&obs, state, Some(goal))
        });
        if let Err(e) = r {
            self.fail(e);
        }
    }

    fn step(&mut self, action: &[f32], state: &mut [f32]) {
        let Some(env) = &self.env else { return };
        let r = Python::attach(|py| -> PyResult<bool> {
            let a = PyArray1::from_slice(py, action);
            let out = env.call_method1(py, "step", (a,))?;
            let out = out.bind(py);
            let obs = out.get_item(0)?;
            let ended = out.get_item(2)?.is_truthy()? || out.get_item(3)?.is_truthy()?;
            self.write(&obs, state, None)?;
            Ok(ended)
        });
        match r {
            Ok(ended) => self.ended = ended,
            Err(e) => self.fail(e),
        }
    }

    fn terminated(&self) -> bool {
        self.ended
    }
}
