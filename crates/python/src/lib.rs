//! `hacesak._core`: the Rust side of the Python package `hacesak` (its Python side, in `python/hacesak`, makes
//! Gymnasium environments and the training functions of it).
//!
//! - [`VecCore`]: `n` instances of a task stepped in Rust with the GIL released, writing observations, rewards
//!   and end flags into NumPy arrays the caller allocated once; Gymnasium's next-step autoreset.
//! - [`train`]: a whole run of the runner (run folder, metrics, checkpoints, resume), with a progress callback
//!   and Ctrl-C turned into a checkpoint.
//! - [`Policy`]: a trained run's hierarchy acting greedily, batched, for environments the caller steps.
//!
//! Every error of the Rust side arrives as a Python exception with its one-line message: `ValueError` for bad
//! input (names, parameters, shapes, values), `RuntimeError` for the rest, `KeyboardInterrupt` for a training
//! stopped by Ctrl-C (after its checkpoint).
#![cfg_attr(test, allow(clippy::too_many_lines))]

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use hacesak_env::{BatchEnv, Task, goal_reached, make_rng, row, row_mut};
use hacesak_hac::{EpisodeRules, EpisodeTally, GreedyPolicy, coord_spec};
use hacesak_runner::config::{MAX_ENVS, MAX_THREADS, Overrides, RunConfig};
use hacesak_runner::run::{Event, RunError, Trainer, default_run_dir};
use numpy::{PyReadonlyArray2, PyReadwriteArray1, PyReadwriteArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

mod pytask;

fn value_error(msg: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(msg.to_string())
}

/// A run's error as Python's: configuration and parameter errors are the caller's (`ValueError`). The
/// runner's advice in command-line words (`--resume`, `hacesak train --resume DIR`) is given in Python's
/// (`resume=`).
fn run_error(e: RunError) -> PyErr {
    let msg = python_words(&e.to_string());
    match e {
        RunError::Config(_) | RunError::Env(_) => value_error(msg),
        RunError::Interrupted { .. } => PyKeyboardInterrupt::new_err(msg),
        _ => PyRuntimeError::new_err(msg),
    }
}

/// `msg` with the command line's words for resuming a run replaced by `hacesak.train`'s.
fn python_words(msg: &str) -> String {
    let mut m =
        msg.replace("use --resume to continue a run", "pass resume=THAT_FOLDER to hacesak.train to continue a run");
    if let Some((head, tail)) = m.split_once("resume with `hacesak train --resume ")
        && let Some((dir, rest)) = tail.split_once('`')
    {
        m = format!("{head}resume with `hacesak.train(resume={dir:?})`{rest}");
    }
    m
}

/// A Python value as a TOML value (for `--set`-like settings), naming `key` when it has no TOML form.
fn to_toml(key: &str, v: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        let i: i64 = v.extract().map_err(|_| value_error(format!("{key}: {v} does not fit in 64 bits")))?;
        return Ok(toml::Value::Integer(i));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract()?));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(v.extract()?));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, x) in d.iter() {
            let k: String = k.extract().map_err(|_| value_error(format!("{key}: keys must be strings")))?;
            let sub = format!("{key}.{k}");
            t.insert(k, to_toml(&sub, &x)?);
        }
        return Ok(toml::Value::Table(t));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let items: Vec<Bound<'_, PyAny>> = v.try_iter()?.collect::<PyResult<_>>()?;
        return Ok(toml::Value::Array(items.iter().map(|x| to_toml(key, x)).collect::<PyResult<_>>()?));
    }
    // NumPy scalars: integers through `__index__`, the rest as floats.
    if let Ok(i) = v.call_method0("__index__").and_then(|i| i.extract::<i64>()) {
        return Ok(toml::Value::Integer(i));
    }
    if let Ok(f) = v.extract::<f64>() {
        return Ok(toml::Value::Float(f));
    }
    Err(value_error(format!("{key}: {} is not a setting value (bool, int, float, str, list or dict)", v.repr()?)))
}

/// `(key, value)` settings from a Python dict, each key as `--set` spells it (`hac.horizon`), prefixed.
fn settings(prefix: &str, d: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<(String, toml::Value)>> {
    let mut out = Vec::new();
    if let Some(d) = d {
        for (k, v) in d.iter() {
            let k: String = k.extract().map_err(|_| value_error("setting names must be strings"))?;
            let key = format!("{prefix}{k}");
            out.push((key.clone(), to_toml(&key, &v)?));
        }
    }
    Ok(out)
}

/// The task `name` with its parameters (`env.*` settings), checked as the command line checks them.
fn make_task(name: &str, params: Option<&Bound<'_, PyDict>>) -> PyResult<Arc<dyn Task>> {
    let mut o = Overrides::default();
    o.flags.push(("env".into(), toml::Value::String(name.into())));
    o.flags.extend(settings("env.", params)?);
    let cfg = RunConfig::resolve(&o).map_err(value_error)?;
    cfg.env.make().map_err(value_error)
}

/// The built-in and registered tasks: `(name, description)`.
#[pyfunction]
fn tasks() -> Vec<(String, String)> {
    hacesak_envs::list()
}

/// The variants (`hacesak variants`): `(name, description)`.
#[pyfunction]
fn variants() -> Vec<(String, String)> {
    hacesak_runner::variants::VARIANTS.iter().map(|v| (v.name.to_string(), v.description.to_string())).collect()
}

/// A task's spaces and budgets as a dict (`state_dim`, `action_low`, `end_goal_thresholds`, …).
#[pyfunction]
#[pyo3(signature = (name, params=None))]
fn task_spec<'py>(py: Python<'py>, name: &str, params: Option<&Bound<'py, PyDict>>) -> PyResult<Bound<'py, PyDict>> {
    let task = make_task(name, params)?;
    let s = task.spec();
    let d = PyDict::new(py);
    d.set_item("name", &s.name)?;
    d.set_item("description", &s.description)?;
    d.set_item("state_dim", s.state_dim)?;
    d.set_item("action_dim", s.action_dim)?;
    d.set_item("action_low", s.action_low.clone())?;
    d.set_item("action_high", s.action_high.clone())?;
    d.set_item("end_goal_dim", s.end_goal_dim)?;
    d.set_item("end_goal_thresholds", s.end_goal_thresholds.clone())?;
    d.set_item("subgoal_dim", s.subgoal_dim)?;
    d.set_item("subgoal_thresholds", s.subgoal_thresholds.clone())?;
    d.set_item("subgoal_low", s.subgoal_low.clone())?;
    d.set_item("subgoal_high", s.subgoal_high.clone())?;
    d.set_item("max_actions", s.max_actions)?;
    d.set_item("terminate_on_goal", s.terminate_on_goal)?;
    Ok(d)
}

struct Inner {
    batch: BatchEnv,
    seed: u64,
    stream: u64,
    train_goals: bool,
    autoreset: bool,
    /// The task's episode rules (reward, ends, the step budget), shared with the coordinator.
    rules: EpisodeRules,
    /// Each instance's episode so far.
    tally: Vec<EpisodeTally>,
    /// Whether each instance's episode ended at the last step (it resets at the next, under autoreset).
    ended: Vec<bool>,
    actions: Vec<f32>,
    active: Vec<bool>,
}

/// The output arrays of one step, as slices.
struct Out<'a> {
    obs: &'a mut [f32],
    achieved: &'a mut [f32],
    desired: &'a mut [f32],
    reward: &'a mut [f32],
    terminated: &'a mut [bool],
    truncated: &'a mut [bool],
    success: &'a mut [bool],
    task_success: &'a mut [bool],
    task_return: &'a mut [f64],
}

impl Inner {
    fn write_obs(&mut self, i: usize, out_obs: &mut [f32], out_ach: &mut [f32], out_des: &mut [f32]) {
        let spec = self.batch.task().spec();
        let (sd, gd) = (spec.state_dim, spec.end_goal_dim);
        row_mut(out_obs, i, sd).copy_from_slice(self.batch.state(i));
        self.batch.task().project_end(self.batch.state(i), row_mut(out_ach, i, gd));
        row_mut(out_des, i, gd).copy_from_slice(self.batch.goal(i));
    }

    fn reset_all(&mut self, seed: Option<u64>, obs: &mut [f32], ach: &mut [f32], des: &mut [f32]) {
        if let Some(s) = seed {
            self.seed = s;
            let rngs = (0..self.batch.len()).map(|i| make_rng(s, self.stream, i as u64)).collect();
            self.batch.set_rngs(rngs);
        }
        for i in 0..self.batch.len() {
            self.batch.reset(i, self.train_goals);
            self.tally[i] = EpisodeTally::default();
            self.ended[i] = false;
            self.write_obs(i, obs, ach, des);
        }
    }

    /// Takes the actions (`n × action_dim`), clipped to the bounds.
    fn set_actions(&mut self, a: &[f32]) {
        let task = self.batch.task().clone();
        let (lo, hi) = (&task.spec().action_low, &task.spec().action_high);
        let ad = lo.len();
        for (row, dst) in a.chunks(ad).zip(self.actions.chunks_mut(ad)) {
            for (j, (x, d)) in row.iter().zip(dst.iter_mut()).enumerate() {
                *d = x.clamp(lo[j], hi[j]);
            }
        }
    }

    fn step(&mut self, o: Out<'_>) {
        let n = self.batch.len();
        let task = self.batch.task().clone();
        let spec = task.spec();
        let gd = spec.end_goal_dim;
        for i in 0..n {
            self.active[i] = !(self.autoreset && self.ended[i]);
        }
        self.batch.step_where(&self.actions, &self.active);
        for i in 0..n {
            o.task_success[i] = false;
            o.task_return[i] = f64::NAN;
            if !self.active[i] {
                // Gymnasium's next-step autoreset: this step resets the instance and ignores its action.
                self.batch.reset(i, self.train_goals);
                self.tally[i] = EpisodeTally::default();
                self.ended[i] = false;
                self.write_obs(i, o.obs, o.achieved, o.desired);
                o.reward[i] = 0.0;
                o.terminated[i] = false;
                o.truncated[i] = false;
                o.success[i] = false;
                continue;
            }
            self.write_obs(i, o.obs, o.achieved, o.desired);
            let reached = goal_reached(row(o.desired, i, gd), row(o.achieved, i, gd), &spec.end_goal_thresholds);
            let end = self.rules.step(&mut self.tally[i], reached, self.batch.terminated(i));
            o.reward[i] = end.reward;
            o.success[i] = reached;
            o.terminated[i] = end.terminated;
            o.truncated[i] = end.truncated;
            self.ended[i] = end.terminated || end.truncated;
            if self.ended[i] {
                let own = self.batch.episode_metrics(i);
                (o.task_success[i], o.task_return[i]) = EpisodeRules::reported_task_measures(own, reached);
            }
        }
    }
}

/// `n` instances of one task stepped together in Rust (the engine of `hacesak.make_vec` and `hacesak.make`).
///
/// Instance `i` draws its goals and starts from `make_rng(seed, stream, i)` like the runner's
/// `BatchEnv`; actions are clipped to the action bounds; a step writes, per instance, the state
/// (`observation`), its end-goal projection (`achieved_goal`), the end goal (`desired_goal`), HAC's reward (0
/// when the end goal is reached within its thresholds, else −1), `terminated` (the goal reached where it ends
/// the episode, or the task's own end), `truncated` (the step budget), HAC's success and, at an episode's end,
/// the task's own success and return.
#[pyclass(module = "hacesak._core")]
struct VecCore {
    inner: Mutex<Inner>,
    num_envs: usize,
    state_dim: usize,
    action_dim: usize,
    goal_dim: usize,
}

fn slice1<'a, T: numpy::Element>(a: &'a mut PyReadwriteArray1<'_, T>, n: usize, what: &str) -> PyResult<&'a mut [T]> {
    let s = a.as_slice_mut().map_err(|_| value_error(format!("{what}: the array must be contiguous")))?;
    if s.len() != n {
        return Err(value_error(format!("{what}: {} entries, expected {n}", s.len())));
    }
    Ok(s)
}

fn slice2<'a>(a: &'a mut PyReadwriteArray2<'_, f32>, rows: usize, cols: usize, what: &str) -> PyResult<&'a mut [f32]> {
    let shape = a.shape().to_vec();
    if shape != [rows, cols] {
        return Err(value_error(format!("{what}: shape {shape:?}, expected [{rows}, {cols}]")));
    }
    a.as_slice_mut().map_err(|_| value_error(format!("{what}: the array must be C-contiguous")))
}

#[pymethods]
impl VecCore {
    /// `VecCore(name, num_envs, seed=0, params=None, threads=1, train_goals=True, autoreset=True, stream=...)`.
    #[new]
    #[pyo3(signature = (name, num_envs, seed=0, params=None, threads=1, train_goals=true, autoreset=true, stream=hacesak_env::streams::ENV_TRAIN))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        name: &str,
        num_envs: usize,
        seed: u64,
        params: Option<&Bound<'_, PyDict>>,
        threads: usize,
        train_goals: bool,
        autoreset: bool,
        stream: u64,
    ) -> PyResult<Self> {
        if num_envs == 0 || num_envs > MAX_ENVS {
            return Err(value_error(format!("num_envs: {num_envs}, expected 1 to {MAX_ENVS}")));
        }
        if threads == 0 || threads > MAX_THREADS {
            return Err(value_error(format!("threads: {threads}, expected 1 to {MAX_THREADS}")));
        }
        let task = make_task(name, params)?;
        let s = task.spec().clone();
        let batch = BatchEnv::new(task, num_envs, seed, stream, threads).map_err(value_error)?;
        Ok(Self {
            inner: Mutex::new(Inner {
                batch,
                seed,
                stream,
                train_goals,
                autoreset,
                rules: EpisodeRules::new(&s),
                tally: vec![EpisodeTally::default(); num_envs],
                ended: vec![false; num_envs],
                actions: vec![0.0; num_envs * s.action_dim],
                active: vec![true; num_envs],
            }),
            num_envs,
            state_dim: s.state_dim,
            action_dim: s.action_dim,
            goal_dim: s.end_goal_dim,
        })
    }

    /// The same steps as `step` (the given actions, every step) run `steps` times in Rust, into buffers of its
    /// own, with no Python in between: the seconds taken. Against a Python loop of `step` with the same
    /// actions, this measures what the Python layer costs (`crates/python/bench/bench_envs.py`).
    fn bench_rust(&self, py: Python<'_>, actions: PyReadonlyArray2<'_, f32>, steps: usize) -> PyResult<f64> {
        let (n, ad, sd, gd) = (self.num_envs, self.action_dim, self.state_dim, self.goal_dim);
        if actions.shape() != [n, ad] {
            return Err(value_error(format!("actions: shape {:?}, expected [{n}, {ad}]", actions.shape())));
        }
        let a = actions.as_slice().map_err(|_| value_error("actions: the array must be C-contiguous"))?.to_vec();
        let inner = &self.inner;
        py.detach(|| {
            let mut g = inner.lock().map_err(|_| "the environment panicked earlier".to_string())?;
            let (mut obs, mut ach, mut des) = (vec![0.0; n * sd], vec![0.0; n * gd], vec![0.0; n * gd]);
            let (mut r, mut ret) = (vec![0.0; n], vec![0.0; n]);
            let (mut te, mut tr, mut su, mut ts) = (vec![false; n], vec![false; n], vec![false; n], vec![false; n]);
            let t = std::time::Instant::now();
            for _ in 0..steps {
                g.set_actions(&a);
                g.step(Out {
                    obs: &mut obs,
                    achieved: &mut ach,
                    desired: &mut des,
                    reward: &mut r,
                    terminated: &mut te,
                    truncated: &mut tr,
                    success: &mut su,
                    task_success: &mut ts,
                    task_return: &mut ret,
                });
            }
            Ok::<f64, String>(t.elapsed().as_secs_f64())
        })
        .map_err(PyRuntimeError::new_err)
    }

    /// The number of instances.
    #[getter]
    fn num_envs(&self) -> usize {
        self.num_envs
    }

    /// The seed the instances' streams were last made from.
    #[getter]
    fn seed(&self) -> PyResult<u64> {
        Ok(self.lock()?.seed)
    }

    /// Threads stepping the instances (1 when they step on the calling thread).
    #[getter]
    fn threads(&self) -> PyResult<usize> {
        Ok(self.lock()?.batch.threads())
    }

    /// Resets every instance (with new streams from `seed`, if given) and writes the observations.
    #[pyo3(signature = (obs, achieved, desired, seed=None))]
    fn reset(
        &self,
        py: Python<'_>,
        mut obs: PyReadwriteArray2<'_, f32>,
        mut achieved: PyReadwriteArray2<'_, f32>,
        mut desired: PyReadwriteArray2<'_, f32>,
        seed: Option<u64>,
    ) -> PyResult<()> {
        let n = self.num_envs;
        let obs = slice2(&mut obs, n, self.state_dim, "observation")?;
        let ach = slice2(&mut achieved, n, self.goal_dim, "achieved_goal")?;
        let des = slice2(&mut desired, n, self.goal_dim, "desired_goal")?;
        let inner = &self.inner;
        py.detach(|| {
            let mut g = inner.lock().map_err(|_| "the environment panicked earlier".to_string())?;
            g.reset_all(seed, obs, ach, des);
            Ok::<_, String>(g.batch.task().take_failure())
        })
        .map_err(PyRuntimeError::new_err)?
        .map_or(Ok(()), |f| Err(pytask::into_py_err(f)))
    }

    /// Steps every instance with its row of `actions` (`num_envs × action_dim`, float32; clipped to the
    /// bounds; NaN refused) and writes the results into the given arrays.
    #[allow(clippy::too_many_arguments)]
    fn step(
        &self,
        py: Python<'_>,
        actions: PyReadonlyArray2<'_, f32>,
        mut obs: PyReadwriteArray2<'_, f32>,
        mut achieved: PyReadwriteArray2<'_, f32>,
        mut desired: PyReadwriteArray2<'_, f32>,
        mut reward: PyReadwriteArray1<'_, f32>,
        mut terminated: PyReadwriteArray1<'_, bool>,
        mut truncated: PyReadwriteArray1<'_, bool>,
        mut success: PyReadwriteArray1<'_, bool>,
        mut task_success: PyReadwriteArray1<'_, bool>,
        mut task_return: PyReadwriteArray1<'_, f64>,
    ) -> PyResult<()> {
        let n = self.num_envs;
        let ad = self.action_dim;
        let shape = actions.shape().to_vec();
        if shape != [n, ad] {
            return Err(value_error(format!("actions: shape {shape:?}, expected [{n}, {ad}] (num_envs × action_dim)")));
        }
        let a = actions.as_slice().map_err(|_| value_error("actions: the array must be C-contiguous"))?;
        if let Some(k) = a.iter().position(|x| !x.is_finite()) {
            return Err(value_error(format!("actions: entry {} of environment {} is {}", k % ad, k / ad, a[k])));
        }
        let o = Out {
            obs: slice2(&mut obs, n, self.state_dim, "observation")?,
            achieved: slice2(&mut achieved, n, self.goal_dim, "achieved_goal")?,
            desired: slice2(&mut desired, n, self.goal_dim, "desired_goal")?,
            reward: slice1(&mut reward, n, "reward")?,
            terminated: slice1(&mut terminated, n, "terminated")?,
            truncated: slice1(&mut truncated, n, "truncated")?,
            success: slice1(&mut success, n, "is_success")?,
            task_success: slice1(&mut task_success, n, "task_success")?,
            task_return: slice1(&mut task_return, n, "task_return")?,
        };
        let inner = &self.inner;
        py.detach(|| {
            let mut g = inner.lock().map_err(|_| "the environment panicked earlier".to_string())?;
            g.set_actions(a);
            g.step(o);
            // An exception of a Python task's environment: that instance's episode ended; raised here.
            Ok::<_, String>(g.batch.task().take_failure())
        })
        .map_err(PyRuntimeError::new_err)?
        .map_or(Ok(()), |f| Err(pytask::into_py_err(f)))
    }
}

impl VecCore {
    fn lock(&self) -> PyResult<std::sync::MutexGuard<'_, Inner>> {
        self.inner.lock().map_err(|_| PyRuntimeError::new_err("the environment panicked earlier"))
    }
}

/// The states of `num_envs` instances driven by the runner's own `BatchEnv` (no Python layer): each instance
/// reset with a training goal, then stepped `actions.shape[0] / num_envs` times, resetting where an episode
/// ends as Gymnasium's autoreset does. For tests that the Python environments step the same dynamics.
#[pyfunction]
#[pyo3(signature = (name, num_envs, seed, actions, params=None))]
fn reference_states(
    name: &str,
    num_envs: usize,
    seed: u64,
    actions: PyReadonlyArray2<'_, f32>,
    params: Option<&Bound<'_, PyDict>>,
) -> PyResult<Vec<Vec<f32>>> {
    if num_envs == 0 || num_envs > MAX_ENVS {
        return Err(value_error(format!("num_envs: {num_envs}, expected 1 to {MAX_ENVS}")));
    }
    let task = make_task(name, params)?;
    let spec = task.spec().clone();
    let ad = spec.action_dim;
    if actions.shape()[1] != ad || actions.shape()[0] % num_envs != 0 {
        return Err(value_error(format!("actions: shape {:?}, expected [steps × {num_envs}, {ad}]", actions.shape())));
    }
    let mut b = BatchEnv::new(task.clone(), num_envs, seed, hacesak_env::streams::ENV_TRAIN, 1).map_err(value_error)?;
    let a = actions.as_slice().map_err(|_| value_error("actions: the array must be C-contiguous"))?;
    let mut states = Vec::new();
    let rules = EpisodeRules::new(&spec);
    let mut tally = vec![EpisodeTally::default(); num_envs];
    let mut ended = vec![false; num_envs];
    for i in 0..num_envs {
        b.reset(i, true);
    }
    states.push(b.states().to_vec());
    let mut proj = vec![0.0; spec.end_goal_dim];
    for rows in a.chunks(num_envs * ad) {
        let clipped: Vec<f32> =
            rows.iter().enumerate().map(|(k, x)| x.clamp(spec.action_low[k % ad], spec.action_high[k % ad])).collect();
        let active: Vec<bool> = ended.iter().map(|e| !e).collect();
        b.step_where(&clipped, &active);
        for i in 0..num_envs {
            if ended[i] {
                b.reset(i, true);
                tally[i] = EpisodeTally::default();
                ended[i] = false;
                continue;
            }
            task.project_end(b.state(i), &mut proj);
            let reached = goal_reached(b.goal(i), &proj, &spec.end_goal_thresholds);
            let end = rules.step(&mut tally[i], reached, b.terminated(i));
            ended[i] = end.terminated || end.truncated;
        }
        states.push(b.states().to_vec());
    }
    Ok(states)
}

/// Trains one run with the runner: `settings` are `(key, value)` pairs as `--set` takes them (`env`,
/// `variant`, `seed`, `train.episodes`, `hac.*`, …); `out` the new run folder (default
/// `runs/ENV__VARIANT__SEED__TIME`), or `resume` an existing one. `progress(done, total, actions_per_s)` is
/// called (with the GIL) at most every 0.2 s; Ctrl-C makes the run checkpoint at its next episode's end and
/// raise `KeyboardInterrupt`. Returns the run folder and `summary.json`'s text.
#[pyfunction]
#[pyo3(signature = (settings, out=None, resume=None, episodes=None, progress=None))]
fn train(
    py: Python<'_>,
    settings: Vec<(String, Bound<'_, PyAny>)>,
    out: Option<PathBuf>,
    resume: Option<PathBuf>,
    episodes: Option<usize>,
    progress: Option<Py<PyAny>>,
) -> PyResult<(String, String)> {
    let mut trainer = match resume {
        Some(dir) => {
            if !settings.is_empty() {
                return Err(value_error("resume: a resumed run keeps its config.toml; give no other settings"));
            }
            Trainer::resume(dir, episodes).map_err(run_error)?
        }
        None => {
            let mut o = Overrides::default();
            for (k, v) in &settings {
                o.flags.push((k.clone(), to_toml(k, v)?));
            }
            if let Some(e) = episodes {
                o.flags.push(("train.episodes".into(), toml::Value::Integer(e.min(i64::MAX as usize) as i64)));
            }
            let cfg = RunConfig::resolve(&o).map_err(value_error)?;
            let dir = out.unwrap_or_else(|| default_run_dir(&PathBuf::from("runs"), &cfg));
            Trainer::create(cfg, dir).map_err(run_error)?
        }
    };
    let cancel = Arc::new(AtomicBool::new(false));
    trainer.set_cancel(cancel.clone());
    let dir = trainer.dir().display().to_string();
    // The progress callback's own exception, if it raised one: training stops at the next episode's end and
    // the exception is raised once the checkpoint is written.
    let mut callback_error: Option<PyErr> = None;
    let result = py.detach(|| {
        let mut on_event = |ev: Event<'_>| {
            if let Event::Episodes { done, total, actions_per_s } = ev {
                Python::attach(|py| {
                    if let Err(e) = py.check_signals() {
                        callback_error.get_or_insert(e);
                        cancel.store(true, Ordering::SeqCst);
                    }
                    if let Some(cb) = &progress
                        && callback_error.is_none()
                        && let Err(e) = cb.call1(py, (done, total, actions_per_s))
                    {
                        callback_error = Some(e);
                        cancel.store(true, Ordering::SeqCst);
                    }
                });
            }
        };
        trainer.run(true, &mut on_event).map(|s| serde_json::to_string_pretty(&s).unwrap_or_default())
    });
    match (result, callback_error) {
        // An exception of a Python task's environment (it stopped the run, with a checkpoint) comes first.
        (Err(RunError::TaskFailed { source, .. }), _) => Err(pytask::into_py_err(source)),
        (Err(RunError::Interrupted { .. }), Some(e)) => Err(e),
        (Ok(_), Some(e)) => Err(e),
        (Err(e), _) => Err(run_error(e)),
        (Ok(summary), None) => Ok((dir, summary)),
    }
}

/// A trained run's hierarchy (its last checkpoint), acting greedily for environments the caller steps.
#[pyclass(module = "hacesak._core", unsendable)]
struct Policy {
    trainer: Trainer,
    control: Option<GreedyPolicy>,
    actions: Vec<f32>,
}

#[pymethods]
impl Policy {
    /// Loads the run folder `run_dir` (read-only: a run being trained can be loaded).
    #[new]
    fn new(run_dir: PathBuf) -> PyResult<Self> {
        let trainer = Trainer::open(&run_dir).map_err(run_error)?;
        Ok(Self { trainer, control: None, actions: Vec::new() })
    }

    /// The run's configuration, as `config.toml` text.
    #[getter]
    fn config(&self) -> String {
        self.trainer.config().to_toml()
    }

    /// The run's task name.
    #[getter]
    fn env(&self) -> String {
        self.trainer.config().env.name.clone()
    }

    /// Forgets every environment's episode (the next `act` starts new ones).
    fn reset(&mut self) {
        self.control = None;
    }

    /// Primitive actions (`n × action_dim`) for states (`n × state_dim`) and end goals (`n × end_goal_dim`);
    /// `episode_start[i]` marks an environment whose state starts a new episode (its first call always does).
    #[pyo3(signature = (states, goals, episode_start=None))]
    fn act(
        &mut self,
        states: PyReadonlyArray2<'_, f32>,
        goals: PyReadonlyArray2<'_, f32>,
        episode_start: Option<Vec<bool>>,
    ) -> PyResult<Vec<f32>> {
        let task = self.trainer.task().clone();
        let spec = task.spec();
        let n = states.shape()[0];
        if n == 0 || n > MAX_ENVS {
            return Err(value_error(format!("observation: {n} rows, expected 1 to {MAX_ENVS}")));
        }
        if states.shape() != [n, spec.state_dim] {
            return Err(value_error(format!(
                "observation: shape {:?}, expected [{n}, {}]",
                states.shape(),
                spec.state_dim
            )));
        }
        if goals.shape() != [n, spec.end_goal_dim] {
            return Err(value_error(format!(
                "desired_goal: shape {:?}, expected [{n}, {}]",
                goals.shape(),
                spec.end_goal_dim
            )));
        }
        let s = states.as_slice().map_err(|_| value_error("observation: the array must be C-contiguous"))?;
        let g = goals.as_slice().map_err(|_| value_error("desired_goal: the array must be C-contiguous"))?;
        if s.iter().chain(g).any(|x| !x.is_finite()) {
            return Err(value_error("observation: NaN or infinite entries"));
        }
        if self.control.as_ref().is_none_or(|c| c.len() != n) {
            let spec = coord_spec(&self.trainer.config().hac, task.spec(), false);
            self.control = Some(GreedyPolicy::new(spec, task.clone(), n));
        }
        let Some(control) = self.control.as_mut() else { return Err(PyRuntimeError::new_err("no controller")) };
        if let Some(starts) = episode_start {
            if starts.len() != n {
                return Err(value_error(format!("episode_start: {} entries, expected {n}", starts.len())));
            }
            for (e, _) in starts.iter().enumerate().filter(|(_, s)| **s) {
                control.reset(e);
            }
        }
        self.actions.resize(n * spec.action_dim, 0.0);
        control.act(self.trainer.agent_mut(), s, g, &mut self.actions);
        Ok(self.actions.clone())
    }
}

/// Registers the Python task `name` (its environment factory and facts are in `hacesak._tasks`) with the
/// runner's task registry, once per process: from then on `train`, `make_vec` and `evaluate` know it by name.
#[pyfunction]
fn register_python_task(name: &str, description: &str) -> PyResult<()> {
    if hacesak_envs::list().iter().any(|(n, _)| n == name) {
        return Ok(());
    }
    let owned = name.to_string();
    let factory: hacesak_envs::TaskFactory =
        Arc::new(move || Python::attach(|py| pytask::PyTask::build(py, &owned)).map(|t| Arc::new(t) as Arc<dyn Task>));
    hacesak_envs::register_factory(name, description, factory).map_err(value_error)
}

/// The module `hacesak._core`.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(tasks, m)?)?;
    m.add_function(wrap_pyfunction!(variants, m)?)?;
    m.add_function(wrap_pyfunction!(task_spec, m)?)?;
    m.add_function(wrap_pyfunction!(reference_states, m)?)?;
    m.add_function(wrap_pyfunction!(train, m)?)?;
    m.add_function(wrap_pyfunction!(register_python_task, m)?)?;
    m.add_class::<VecCore>()?;
    m.add_class::<Policy>()?;
    m.add("EXIT_INTERRUPTED", hacesak_runner::run::EXIT_INTERRUPTED)?;
    m.add("MAX_ENVS", MAX_ENVS)?;
    m.add("MAX_THREADS", MAX_THREADS)?;
    m.add("STREAM_ENV_TRAIN", hacesak_env::streams::ENV_TRAIN)?;
    m.add("STREAM_ENV_EVAL", hacesak_env::streams::ENV_EVAL)?;
    Ok(())
}
