//! The report's MuJoCo tasks on real MuJoCo 3.17.0 (through `mujoco-rs`): `ur5-reacher`, `ant-reacher` and
//! `ant-four-rooms`.
//!
//! | name | robot | file |
//! |---|---|---|
//! | `ur5-reacher` | [`ur5::Ur5Reacher`] | `models/ur5-reacher.xml` |
//! | `ant-reacher` | [`ant::Ant`] (open arena) | `models/ant-reacher.xml` |
//! | `ant-four-rooms` | [`ant::Ant`] (four rooms) | `models/ant-four-rooms.xml` |
//!
//! A task is a [`Robot`] (spaces, projections, goal and start sampling, frame skip, the joints that make up
//! the state and the joints the action drives) over one compiled `MjModel`. The shipped models are embedded;
//! [`MjTask::from_file`] loads a user's MJCF instead and checks that it has the same joints (by name and type)
//! and one actuator on each driven joint, with no other degrees of freedom or actuators. Joints and actuators
//! are looked up by name, so a model may order them differently; the state is always
//! `[qpos of the joints in the robot's order, qvel likewise]` and action `j` always drives the robot's `j`-th
//! driven joint. Before MuJoCo reads a user's file, [`scan::check_model`] bounds what it asks for (included
//! and asset files, height fields, textures, `<size memory>`).
//!
//! Each environment owns one `MjData`; the compiled model is shared. `reset` follows HAC's `reset_sim`: clear
//! the data (`mj_resetData`, so time and warm starts do not carry over, unlike HAC), write the sampled
//! positions and velocities, controls zero, then one physics step. `step` writes the controls and takes
//! `frame_skip` physics steps.
#![cfg_attr(test, allow(clippy::too_many_lines))]

use std::path::Path;
use std::sync::Arc;

use hacesak_env::{Env, EnvError, InvalidValue, Rng, Task, TaskSpec};
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::MjtObjBase;

pub mod ant;
pub mod scan;
pub mod ur5;

/// The MuJoCo version this crate is built for (`mj_version()`).
pub const MUJOCO_VERSION: i32 = 3_017_000;

/// What can go wrong loading MuJoCo or a model.
#[derive(Debug, thiserror::Error)]
pub enum MujocoError {
    /// The linked library is another version.
    #[error(
        "the linked MuJoCo library has mj_version() = {found}, hacesak needs 3.17.0: run scripts/setup/setup-mujoco.sh, or \
         point MUJOCO_DYNAMIC_LINK_DIR at MuJoCo 3.17.0's lib/ folder, and rebuild"
    )]
    Version {
        /// `mj_version()` of the linked library.
        found: i32,
    },
    /// MuJoCo could not read or compile the model.
    #[error("model {origin}: {msg}")]
    Load {
        /// The file (or "built-in NAME").
        origin: String,
        /// MuJoCo's message.
        msg: String,
    },
    /// The model compiled but does not fit the task.
    #[error("model {origin} does not fit task `{task}`: {msg}")]
    Mismatch {
        /// Where the model came from: its file's path, or `built-in NAME` for a shipped model.
        origin: String,
        /// The task's name.
        task: String,
        /// What is wrong.
        msg: String,
    },
}

/// Checks that the linked library is MuJoCo 3.17.0.
pub fn check_version() -> Result<(), MujocoError> {
    // SAFETY: mj_version only reads a constant of the loaded library.
    let found = unsafe { mujoco_rs::mujoco_c::mj_version() };
    if found == MUJOCO_VERSION { Ok(()) } else { Err(MujocoError::Version { found }) }
}

/// The kind of a joint the state is made of.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// A free joint: 7 positions (x, y, z, quaternion w x y z), 6 velocities.
    Free,
    /// A hinge: 1 position, 1 velocity.
    Hinge,
}

impl JointKind {
    fn sizes(self) -> (usize, usize) {
        match self {
            JointKind::Free => (7, 6),
            JointKind::Hinge => (1, 1),
        }
    }

    fn mj_type(self) -> i32 {
        match self {
            JointKind::Free => 0,
            JointKind::Hinge => 3,
        }
    }
}

/// What a MuJoCo task adds to its model: spaces, projections, sampling and timing.
pub trait Robot: Clone + Send + Sync + 'static {
    /// Registry name.
    fn name(&self) -> &'static str;
    /// The shipped MJCF text.
    fn model_xml(&self) -> &'static str;
    /// The joints whose positions, then velocities, make up the state, in this order.
    fn joints(&self) -> &'static [(&'static str, JointKind)];
    /// The joint that action dimension `j` drives (one actuator each).
    fn driven(&self) -> &'static [&'static str];
    /// Physics steps per action.
    fn frame_skip(&self) -> usize;
    /// Spaces and budgets (`state_dim` = positions + velocities of [`Robot::joints`]).
    fn spec(&self) -> TaskSpec;
    /// Projects a state into the end-goal space.
    fn project_end(&self, state: &[f32], out: &mut [f32]);
    /// Projects a state into the subgoal space.
    fn project_sub(&self, state: &[f32], out: &mut [f32]);
    /// Samples an end goal and an initial state (positions `qpos` and velocities `qvel` in the state's order).
    fn sample(&self, rng: &mut Rng, train: bool, goal: &mut [f32], qpos: &mut [f64], qvel: &mut [f64]);
}

/// Where the state's joints and the action's actuators sit in a compiled model.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Layout {
    /// For each state joint: (qpos address, dof address, positions, velocities).
    pub joints: Vec<(usize, usize, usize, usize)>,
    /// For each action dimension: the actuator index.
    pub actuators: Vec<usize>,
    /// Positions in the state.
    pub nq: usize,
    /// Velocities in the state.
    pub nv: usize,
}

/// Checks the compiled model's simulation options that every task relies on: a finite, positive time step (a
/// NaN or negative one steps to NaN and floods the terminal with MuJoCo's warnings), finite gravity, wind,
/// magnetic field, density and viscosity, and at least one solver iteration.
fn check_options(model: &MjModel) -> Result<(), String> {
    let o = &model.ffi().opt;
    if !(o.timestep.is_finite() && o.timestep > 0.0 && o.timestep <= 1.0) {
        return Err(format!("its option timestep = {} must be a finite time step in (0, 1] s", o.timestep));
    }
    for (k, v) in [("gravity", &o.gravity[..]), ("wind", &o.wind[..]), ("magnetic", &o.magnetic[..])] {
        if v.iter().any(|x| !x.is_finite()) {
            return Err(format!("its option {k} = {v:?} must be finite"));
        }
    }
    for (k, v) in [("density", o.density), ("viscosity", o.viscosity)] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(format!("its option {k} = {v} must be finite and non-negative"));
        }
    }
    if o.iterations < 1 {
        return Err(format!("its option iterations = {} must be at least 1", o.iterations));
    }
    Ok(())
}

fn layout<R: Robot>(robot: &R, model: &MjModel, origin: &str) -> Result<Layout, MujocoError> {
    let bad = |msg: String| MujocoError::Mismatch { origin: origin.into(), task: robot.name().into(), msg };
    check_options(model).map_err(bad)?;
    let f = model.ffi();
    let mut joints = Vec::new();
    let (mut nq, mut nv) = (0, 0);
    for &(name, kind) in robot.joints() {
        let id = model
            .name_to_id(MjtObjBase::mjOBJ_JOINT, name)
            .ok_or_else(|| bad(format!("it has no joint named `{name}`")))?;
        let ty = model.jnt_type()[id] as i32;
        if ty != kind.mj_type() {
            return Err(bad(format!("joint `{name}` has MuJoCo type {ty}, expected {kind:?}")));
        }
        let (q, v) = kind.sizes();
        joints.push((model.jnt_qposadr()[id] as usize, model.jnt_dofadr()[id] as usize, q, v));
        nq += q;
        nv += v;
    }
    if f.nq as usize != nq || f.nv as usize != nv {
        return Err(bad(format!(
            "it has nq = {}, nv = {}; the task's joints ({}) have nq = {nq}, nv = {nv} (extra degrees of freedom?)",
            f.nq,
            f.nv,
            robot.joints().iter().map(|j| j.0).collect::<Vec<_>>().join(", ")
        )));
    }
    if f.nu as usize != robot.driven().len() {
        return Err(bad(format!("it has {} actuators, the task needs {}", f.nu, robot.driven().len())));
    }
    let mut actuators = Vec::new();
    for &name in robot.driven() {
        let jid = model.name_to_id(MjtObjBase::mjOBJ_JOINT, name).ok_or_else(|| bad(format!("no joint `{name}`")))?;
        let on: Vec<usize> = (0..f.nu as usize)
            .filter(|&a| model.actuator_trntype()[a] as i32 == 0 && model.actuator_trnid()[a][0] as usize == jid)
            .collect();
        match on.as_slice() {
            [a] => actuators.push(*a),
            [] => return Err(bad(format!("no actuator drives joint `{name}`"))),
            _ => return Err(bad(format!("{} actuators drive joint `{name}`, expected one", on.len()))),
        }
    }
    Ok(Layout { joints, actuators, nq, nv })
}

/// `robot`'s task as the registry makes it (each task's declaration, [`ur5::declaration`],
/// [`ant::reacher_declaration`], [`ant::four_rooms_declaration`]): on its shipped model, or on `model` (an MJCF
/// file), loaded and checked; an error names `env.model`.
pub fn make_task<R: Robot>(robot: R, model: Option<&Path>) -> Result<Arc<dyn Task>, EnvError> {
    let task = match model {
        None => MjTask::new(robot),
        Some(p) => MjTask::from_file(robot, p),
    };
    match task {
        Ok(t) => Ok(Arc::new(t)),
        Err(e) => Err(EnvError::from(InvalidValue::new("env.model", e.to_string()))),
    }
}

/// A MuJoCo task: a robot over a compiled model.
pub struct MjTask<R: Robot> {
    robot: R,
    spec: TaskSpec,
    model: Arc<MjModel>,
    layout: Arc<Layout>,
    origin: String,
}

impl<R: Robot> MjTask<R> {
    /// The task on its shipped model.
    pub fn new(robot: R) -> Result<Self, MujocoError> {
        let origin = format!("built-in {}", robot.name());
        let xml = robot.model_xml();
        Self::build(robot, origin, |_| MjModel::from_xml_string(xml))
    }

    /// The task on a user's MJCF file (same joint names and types, one actuator per driven joint).
    pub fn from_file(robot: R, path: &Path) -> Result<Self, MujocoError> {
        let origin = path.display().to_string();
        let msg = match std::fs::metadata(path) {
            Err(_) => Some("no such file"),
            Ok(m) if m.is_dir() => Some("is a folder, not an MJCF file"),
            Ok(m) if !m.is_file() => Some("is not a regular file (a device or a pipe?), not an MJCF file"),
            Ok(_) => None,
        };
        if let Some(msg) = msg {
            return Err(MujocoError::Load { origin, msg: msg.into() });
        }
        // What the model asks for, before MuJoCo allocates it.
        scan::check_model(path).map_err(|msg| MujocoError::Load { origin: origin.clone(), msg })?;
        Self::build(robot, origin, |p| MjModel::from_xml(p))
    }

    fn build(
        robot: R,
        origin: String,
        load: impl FnOnce(&str) -> Result<MjModel, mujoco_rs::error::MjModelError>,
    ) -> Result<Self, MujocoError> {
        check_version()?;
        // MuJoCo's messages span lines; an error here is one line.
        let one_line =
            |e: mujoco_rs::error::MjModelError| e.to_string().split_whitespace().collect::<Vec<_>>().join(" ");
        let model = load(&origin).map_err(|e| MujocoError::Load { origin: origin.clone(), msg: one_line(e) })?;
        let layout = layout(&robot, &model, &origin)?;
        Ok(Self { spec: robot.spec(), robot, model: Arc::new(model), layout: Arc::new(layout), origin })
    }

    /// The robot this task drives (its spaces, projections and sampling rules).
    pub fn robot(&self) -> &R {
        &self.robot
    }

    /// Where the model came from (a path, or `built-in NAME`).
    pub fn origin(&self) -> &str {
        &self.origin
    }

    /// The compiled model.
    pub fn model(&self) -> &Arc<MjModel> {
        &self.model
    }

    /// Joint and actuator addresses in the model.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// A concrete environment (the same as [`Task::new_env`], without the box).
    pub fn env(&self) -> MjEnv<R> {
        MjEnv {
            robot: self.robot.clone(),
            data: MjData::new(self.model.clone()),
            layout: self.layout.clone(),
            frame_skip: self.robot.frame_skip(),
            qpos: vec![0.0; self.layout.nq],
            qvel: vec![0.0; self.layout.nv],
        }
    }
}

impl<R: Robot> Task for MjTask<R> {
    fn spec(&self) -> &TaskSpec {
        &self.spec
    }

    fn project_end(&self, state: &[f32], out: &mut [f32]) {
        self.robot.project_end(state, out)
    }

    fn project_sub(&self, state: &[f32], out: &mut [f32]) {
        self.robot.project_sub(state, out)
    }

    fn new_env(&self) -> Box<dyn Env> {
        Box::new(self.env())
    }

    fn parallel_step(&self) -> bool {
        true
    }
}

/// One simulator instance: its own `MjData` over the task's shared model.
pub struct MjEnv<R: Robot> {
    robot: R,
    data: MjData<Arc<MjModel>>,
    layout: Arc<Layout>,
    frame_skip: usize,
    qpos: Vec<f64>,
    qvel: Vec<f64>,
}

impl<R: Robot> MjEnv<R> {
    /// Clears the simulation, writes positions and velocities (in the state's order), zeroes the controls and
    /// takes one physics step, as HAC's `reset_sim`.
    pub fn reset_to(&mut self, qpos: &[f64], qvel: &[f64]) {
        self.data.reset();
        let dq = self.data.qpos_mut();
        let mut k = 0;
        for &(qa, _, q, _) in &self.layout.joints {
            dq[qa..qa + q].copy_from_slice(&qpos[k..k + q]);
            k += q;
        }
        let dv = self.data.qvel_mut();
        let mut k = 0;
        for &(_, va, _, v) in &self.layout.joints {
            dv[va..va + v].copy_from_slice(&qvel[k..k + v]);
            k += v;
        }
        self.data.step();
    }

    /// Writes the controls of one action and takes `frame_skip` physics steps.
    pub fn apply(&mut self, action: &[f32]) {
        let ctrl = self.data.ctrl_mut();
        for (&a, &id) in action.iter().zip(&self.layout.actuators) {
            ctrl[id] = f64::from(a);
        }
        for _ in 0..self.frame_skip {
            self.data.step();
        }
    }

    /// Positions then velocities of the state's joints, in double precision.
    pub fn raw_state(&self, out: &mut Vec<f64>) {
        out.clear();
        let (q, v) = (self.data.qpos(), self.data.qvel());
        for &(qa, _, n, _) in &self.layout.joints {
            out.extend_from_slice(&q[qa..qa + n]);
        }
        for &(_, va, _, n) in &self.layout.joints {
            out.extend_from_slice(&v[va..va + n]);
        }
    }

    /// The simulation time in seconds.
    pub fn time(&self) -> f64 {
        self.data.time()
    }

    fn write_state(&self, state: &mut [f32]) {
        let (q, v) = (self.data.qpos(), self.data.qvel());
        let mut k = 0;
        for &(qa, _, n, _) in &self.layout.joints {
            for x in &q[qa..qa + n] {
                state[k] = *x as f32;
                k += 1;
            }
        }
        for &(_, va, _, n) in &self.layout.joints {
            for x in &v[va..va + n] {
                state[k] = *x as f32;
                k += 1;
            }
        }
    }
}

impl<R: Robot> Env for MjEnv<R> {
    fn reset(&mut self, rng: &mut Rng, train: bool, state: &mut [f32], goal: &mut [f32]) {
        let (mut qpos, mut qvel) = (std::mem::take(&mut self.qpos), std::mem::take(&mut self.qvel));
        self.robot.sample(rng, train, goal, &mut qpos, &mut qvel);
        self.reset_to(&qpos, &qvel);
        (self.qpos, self.qvel) = (qpos, qvel);
        self.write_state(state);
    }

    fn step(&mut self, action: &[f32], state: &mut [f32]) {
        self.apply(action);
        self.write_state(state);
    }
}

/// Clips `x` into `[-b, b]`.
pub(crate) fn clip(x: f32, b: f32) -> f32 {
    x.clamp(-b, b)
}

/// Environment actions per second on one core: raw `mj_step` loops against the environment's `step`.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct PhysicsBench {
    /// Actions per second of `frame_skip` raw `mj_step` calls with the controls written (no state copy).
    pub raw_actions_per_s: f64,
    /// Actions per second of [`Env::step`] (controls mapped, physics, state copied to `f32`).
    pub env_actions_per_s: f64,
    /// `raw / env − 1`: what the environment adds to the physics.
    pub overhead: f64,
}

/// Measures [`PhysicsBench`] for `task`: `rounds` alternating rounds of `actions` actions each, raw and through
/// the environment, from the same start and with the same deterministic controls, so both see the same
/// physics.
pub fn physics_bench<R: Robot>(task: &MjTask<R>, actions: usize, rounds: usize) -> PhysicsBench {
    use std::time::Instant;
    let spec = &task.spec;
    let controls: Vec<f32> = (0..actions * spec.action_dim)
        .map(|k| {
            let j = k % spec.action_dim;
            let u = ((k as f32) * 0.618_034).fract();
            spec.action_low[j] + u * (spec.action_high[j] - spec.action_low[j])
        })
        .collect();
    let mut rng = hacesak_env::make_rng(0, 0, 0);
    let (mut goal, mut qpos, mut qvel) =
        (vec![0.0; spec.end_goal_dim], vec![0.0; task.layout.nq], vec![0.0; task.layout.nv]);
    task.robot.sample(&mut rng, true, &mut goal, &mut qpos, &mut qvel);
    let mut state = vec![0.0f32; spec.state_dim];
    let (mut raw_s, mut env_s) = (0.0, 0.0);
    let fs = task.robot.frame_skip();
    for _ in 0..rounds.max(1) {
        let mut raw = task.env();
        raw.reset_to(&qpos, &qvel);
        let t = Instant::now();
        for a in controls.chunks(spec.action_dim) {
            let ctrl = raw.data.ctrl_mut();
            for (&x, &id) in a.iter().zip(&task.layout.actuators) {
                ctrl[id] = f64::from(x);
            }
            for _ in 0..fs {
                raw.data.step();
            }
        }
        raw_s += t.elapsed().as_secs_f64();
        let mut env = task.env();
        env.reset_to(&qpos, &qvel);
        let t = Instant::now();
        for a in controls.chunks(spec.action_dim) {
            Env::step(&mut env, a, &mut state);
        }
        env_s += t.elapsed().as_secs_f64();
        std::hint::black_box(&state);
    }
    let n = (actions * rounds.max(1)) as f64;
    let (raw, env) = (n / raw_s.max(1e-12), n / env_s.max(1e-12));
    PhysicsBench { raw_actions_per_s: raw, env_actions_per_s: env, overhead: raw / env - 1.0 }
}
