//! HAC's inverted pendulum [HAC §2.5], integrated natively (no MuJoCo).
//!
//! Model (as HAC's `pendulum.xml`): a hinge with damping `b = 0.1`, a massless pole of length `l = 0.5` and a
//! 1 kg sphere of radius 0.05 at its tip, so `I = m l² + ⅖ m r² = 0.251`. `θ = 0` is upright, so gravity
//! pushes away from it: `I θ̈ = m g l sin θ − b θ̇ + u`, `u ∈ [−2, 2]` (motor, gear 1). Integration is MuJoCo's
//! Euler scheme with implicit damping: `θ̇' = (I θ̇ + dt (m g l sin θ + u)) / (I + dt b)`, `θ' = θ + dt θ̇'`,
//! with `dt = 0.002` and 10 substeps per action (0.02 s).
//!
//! Spaces:
//! - state `[cos θ, sin θ, θ̇]` (3); action `u` (1), bounds ±2;
//! - end goal and subgoal `[wrap(θ), clip(θ̇, ±15)]` (2), thresholds `(9.5°, 0.6)`, subgoal bounds `[±π, ±15]`;
//! - reset: `θ ~ U(π/4, 7π/4)`, `θ̇ ~ U(±0.05)`; training goals `θ ~ U(±16°)`, `θ̇ ~ U(±0.6)`; test goal `(0, 0)`;
//! - budget 1000 actions; reaching the end goal ends the episode.

use std::f32::consts::PI;
use std::sync::Arc;

use hacesak_env::decl::{Layer, TaskDecl, Value, maker};
use hacesak_env::{Env, Rng, Task, TaskSpec};
use rand::RngExt;

/// Registry name.
pub const NAME: &str = "pendulum";
/// One-line description.
pub const DESCRIPTION: &str =
    "HAC's inverted pendulum: swing up and balance (state 3, action 1, goal [angle, velocity])";

/// The task's declaration: no parameters, no model file; its presets ([`presets`]).
pub fn declaration() -> TaskDecl {
    TaskDecl { presets, ..TaskDecl::new(NAME, DESCRIPTION, maker(|_, _| Ok(Arc::new(Pendulum::new())))) }
}

/// HAC's pendulum values [HAC §1.11]: horizon 32 for 2 levels (10 for 3, 6 for 4), noises 0.1, `ρ` 0.2, 3
/// hindsight goals, 200 episodes' replay, and a budget of 400 training episodes.
pub fn presets(levels: usize, _revision: u8, _pick: i64) -> Layer {
    let h = match levels {
        3 => 10,
        4 => 6,
        _ => 32,
    };
    vec![
        ("hac.horizon", Value::Integer(h)),
        ("hac.atomic_noise", 0.1.into()),
        ("hac.subgoal_noise", 0.1.into()),
        ("hac.random_action", 0.2.into()),
        ("hac.her_goals", Value::Integer(3)),
        ("hac.episodes_to_store", Value::Integer(200)),
        ("train.episodes", Value::Integer(400)),
    ]
}

const MASS: f64 = 1.0;
const LENGTH: f64 = 0.5;
const GRAVITY: f64 = 9.81;
const DAMPING: f64 = 0.1;
const INERTIA: f64 = MASS * LENGTH * LENGTH + 0.4 * MASS * 0.05 * 0.05;
const DT: f64 = 0.002;
const SUBSTEPS: usize = 10;
const MAX_SPEED: f32 = 15.0;

/// Wraps an angle into (−π, π].
pub fn wrap_angle(x: f32) -> f32 {
    let mut y = (x + PI).rem_euclid(2.0 * PI) - PI;
    if y <= -PI {
        y += 2.0 * PI;
    }
    y
}

/// The pendulum task.
pub struct Pendulum {
    spec: TaskSpec,
}

impl Pendulum {
    /// Makes the task with HAC's settings.
    pub fn new() -> Self {
        let thr = [9.5f32.to_radians(), 0.6];
        Self {
            spec: TaskSpec {
                name: NAME.into(),
                description: DESCRIPTION.into(),
                state_dim: 3,
                action_dim: 1,
                action_low: vec![-2.0],
                action_high: vec![2.0],
                end_goal_dim: 2,
                end_goal_thresholds: thr.to_vec(),
                subgoal_dim: 2,
                subgoal_thresholds: thr.to_vec(),
                subgoal_low: vec![-PI, -MAX_SPEED],
                subgoal_high: vec![PI, MAX_SPEED],
                max_actions: 1000,
                terminate_on_goal: true,
            },
        }
    }
}

impl Default for Pendulum {
    fn default() -> Self {
        Self::new()
    }
}

fn project(state: &[f32], out: &mut [f32]) {
    out[0] = state[1].atan2(state[0]);
    out[1] = state[2].clamp(-MAX_SPEED, MAX_SPEED);
}

impl Task for Pendulum {
    fn spec(&self) -> &TaskSpec {
        &self.spec
    }
    fn project_end(&self, state: &[f32], out: &mut [f32]) {
        project(state, out)
    }
    fn project_sub(&self, state: &[f32], out: &mut [f32]) {
        project(state, out)
    }
    fn new_env(&self) -> Box<dyn Env> {
        Box::new(PendulumEnv { theta: 0.0, omega: 0.0 })
    }
}

/// One pendulum (angle and angular velocity kept in f64 for accuracy).
pub struct PendulumEnv {
    theta: f64,
    omega: f64,
}

impl PendulumEnv {
    fn write(&self, state: &mut [f32]) {
        state[0] = self.theta.cos() as f32;
        state[1] = self.theta.sin() as f32;
        state[2] = self.omega as f32;
    }
}

impl Env for PendulumEnv {
    fn reset(&mut self, rng: &mut Rng, train: bool, state: &mut [f32], goal: &mut [f32]) {
        if train {
            let a = 16f32.to_radians();
            goal[0] = rng.random_range(-a..a);
            goal[1] = rng.random_range(-0.6..0.6);
        } else {
            goal[0] = 0.0;
            goal[1] = 0.0;
        }
        self.theta = rng.random_range(PI as f64 / 4.0..7.0 * PI as f64 / 4.0);
        self.omega = rng.random_range(-0.05..0.05);
        self.write(state);
    }

    fn step(&mut self, action: &[f32], state: &mut [f32]) {
        let u = f64::from(action[0].clamp(-2.0, 2.0));
        for _ in 0..SUBSTEPS {
            let torque = MASS * GRAVITY * LENGTH * self.theta.sin() + u;
            self.omega = (INERTIA * self.omega + DT * torque) / (INERTIA + DT * DAMPING);
            self.theta += DT * self.omega;
        }
        self.write(state);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hacesak_env::make_rng;

    #[test]
    fn wrap_is_in_half_open_interval() {
        for x in [-10.0f32, -PI, -3.0, 0.0, 3.0, PI, 7.0, 100.0] {
            let y = wrap_angle(x);
            assert!(y > -PI && y <= PI, "{x} -> {y}");
            assert!(((x - y) / (2.0 * PI)).fract().abs() < 1e-4 || ((x - y) / (2.0 * PI)).fract().abs() > 1.0 - 1e-4);
        }
    }

    #[test]
    fn reset_draws_from_hac_ranges_and_test_goal_is_upright() {
        let t = Pendulum::new();
        let mut e = t.new_env();
        let mut rng = make_rng(3, 0, 0);
        let (mut s, mut g, mut p) = ([0f32; 3], [0f32; 2], [0f32; 2]);
        for _ in 0..500 {
            e.reset(&mut rng, true, &mut s, &mut g);
            assert!(g[0].abs() <= 16f32.to_radians() && g[1].abs() <= 0.6);
            t.project_end(&s, &mut p);
            // θ ∈ [π/4, 7π/4) means the wrapped angle is at least π/4 away from upright.
            assert!(p[0].abs() >= PI / 4.0 - 1e-5, "{p:?}");
            assert!(s[2].abs() <= 0.05);
        }
        e.reset(&mut rng, false, &mut s, &mut g);
        assert_eq!(g, [0.0, 0.0]);
    }

    #[test]
    fn pendulum_falls_from_near_upright_and_energy_decays_without_torque() {
        let mut e = PendulumEnv { theta: 0.01, omega: 0.0 };
        let mut s = [0f32; 3];
        for _ in 0..50 {
            e.step(&[0.0], &mut s);
        }
        // Linearised and undamped: θ(t) = θ₀ cosh(√(mgl/I)·t) ≈ 0.41 after 1 s; damping takes a little off.
        assert!(e.theta > 0.3 && e.theta < 0.42, "gravity pushes away from upright: {}", e.theta);
        // Energy (with θ = 0 upright): E = ½ I ω² + m g l cos θ; damping only removes energy.
        let energy = |e: &PendulumEnv| 0.5 * INERTIA * e.omega.powi(2) + MASS * GRAVITY * LENGTH * e.theta.cos();
        let mut last = energy(&e);
        for _ in 0..200 {
            e.step(&[0.0], &mut s);
            let now = energy(&e);
            assert!(now <= last + 1e-3, "{now} > {last}");
            last = now;
        }
    }

    #[test]
    fn torque_is_clipped_to_bounds() {
        let mut a = PendulumEnv { theta: PI as f64, omega: 0.0 };
        let mut b = PendulumEnv { theta: PI as f64, omega: 0.0 };
        let mut s = [0f32; 3];
        a.step(&[2.0], &mut s);
        b.step(&[50.0], &mut s);
        assert_eq!(a.omega, b.omega);
    }
}
