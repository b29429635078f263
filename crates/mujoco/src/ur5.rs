//! UR5 Reacher [HAC §2.1]: three joints of a UR5 arm to reach a goal configuration.
//!
//! - State: `qpos (3) + qvel (3)`, angles raw (unwrapped). Action: the three velocity-servo targets, bounds
//!   `[3.15, 5, 3.15]` (`force = 10 ctrl − 10 qvel`, so these are not torques).
//! - End goal: `bound_angle(qpos)` (3), thresholds 10° each. Subgoal: `[bound_angle(qpos), clip(qvel, ±4)]` (6),
//!   bounds ±2π and ±4, thresholds 10° and 2 rad/s. `bound_angle(x) = sign(x) (|x| mod 2π)` keeps (−2π, 2π), so a
//!   joint at `θ + 2π` does not reach goal `θ` (as HAC).
//! - Goals (training and test alike): `θ1 ~ U(−π, π)`, `θ2 ~ U(−π/4, 0)`, `θ3 ~ U(−π/4, π/4)`, redrawn until
//!   `|θ1| > π/4`, the forearm joint is above 0.05 and the wrist above 0.15 ([`forearm_z`], [`wrist_z`]).
//! - Start: pan `~ U(−π/8, π/8)`, lift 3.22757851e-3, elbow −1.27944547e-1, velocities 0; then one physics step.
//! - 15 physics steps of 0.002 s per action; 600 actions per episode.

use std::f32::consts::PI;

use hacesak_env::decl::{Layer, TaskDecl, Value, maker};
use hacesak_env::{Rng, TaskSpec};
use rand::RngExt;

use crate::{JointKind, Robot, clip};

/// Registry name.
pub const NAME: &str = "ur5-reacher";
/// One-line description.
pub const DESCRIPTION: &str =
    "UR5 Reacher on MuJoCo 3.17: move 3 arm joints to a goal configuration (state 6, action 3, goal 3 angles)";

/// The task's declaration: a model file may replace its own (`env.model`); no parameters; its presets
/// ([`presets`]).
pub fn declaration() -> TaskDecl {
    TaskDecl {
        takes_model: true,
        presets,
        ..TaskDecl::new(NAME, DESCRIPTION, maker(|_, model| crate::make_task(Ur5Reacher, model)))
    }
}

/// HAC's values for the level count [HAC §1.11] (the root code's): horizon 600 for 1 level, 25 for 2, 10
/// above; atomic noise 0.1, subgoal noise 0.03, `ρ` 0.2, 3 hindsight goals, 500 episodes' replay; a budget of
/// 600 training episodes (a test every 50, HAC's schedule, is the default).
pub fn presets(levels: usize, _revision: u8, _pick: i64) -> Layer {
    let h = match levels {
        1 => 600,
        2 => 25,
        _ => 10,
    };
    vec![
        ("hac.horizon", Value::Integer(h)),
        ("hac.atomic_noise", 0.1.into()),
        ("hac.subgoal_noise", 0.03.into()),
        ("hac.random_action", 0.2.into()),
        ("hac.her_goals", Value::Integer(3)),
        ("hac.episodes_to_store", Value::Integer(500)),
        ("train.episodes", Value::Integer(600)),
    ]
}

const JOINTS: &[(&str, JointKind)] = &[
    ("shoulder_pan_joint", JointKind::Hinge),
    ("shoulder_lift_joint", JointKind::Hinge),
    ("elbow_joint", JointKind::Hinge),
];
const DRIVEN: &[&str] = &["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint"];
const MAX_SPEED: f32 = 4.0;

/// HAC's `bound_angle`: `sign(x) (|x| mod 2π)`, in (−2π, 2π).
pub fn bound_angle(x: f32) -> f32 {
    x.signum() * (x.abs() % (2.0 * PI))
}

/// Height of the elbow (forearm joint) for shoulder-lift angle `t2`: `0.089159 − 0.425 sin θ2`.
pub fn forearm_z(t2: f64) -> f64 {
    0.089159 - 0.425 * t2.sin()
}

/// Height of the wrist: `0.089159 − 0.425 sin θ2 − 0.39225 sin(θ2 + θ3)`.
pub fn wrist_z(t2: f64, t3: f64) -> f64 {
    forearm_z(t2) - 0.39225 * (t2 + t3).sin()
}

/// Draws one end goal by HAC's rejection rule.
pub fn sample_goal(rng: &mut Rng) -> [f64; 3] {
    use std::f64::consts::PI;
    loop {
        let t1 = rng.random_range(-PI..PI);
        let t2 = rng.random_range(-PI / 4.0..0.0);
        let t3 = rng.random_range(-PI / 4.0..PI / 4.0);
        if t1.abs() > PI / 4.0 && forearm_z(t2) > 0.05 && wrist_z(t2, t3) > 0.15 {
            return [t1, t2, t3];
        }
    }
}

/// The UR5 Reacher robot.
#[derive(Debug, Clone, Default)]
pub struct Ur5Reacher;

impl Robot for Ur5Reacher {
    fn name(&self) -> &'static str {
        NAME
    }

    fn model_xml(&self) -> &'static str {
        include_str!("../models/ur5-reacher.xml")
    }

    fn joints(&self) -> &'static [(&'static str, JointKind)] {
        JOINTS
    }

    fn driven(&self) -> &'static [&'static str] {
        DRIVEN
    }

    fn frame_skip(&self) -> usize {
        15
    }

    fn spec(&self) -> TaskSpec {
        let a = 10f32.to_radians();
        TaskSpec {
            name: NAME.into(),
            description: DESCRIPTION.into(),
            state_dim: 6,
            action_dim: 3,
            action_low: vec![-3.15, -5.0, -3.15],
            action_high: vec![3.15, 5.0, 3.15],
            end_goal_dim: 3,
            end_goal_thresholds: vec![a; 3],
            subgoal_dim: 6,
            subgoal_thresholds: vec![a, a, a, 2.0, 2.0, 2.0],
            subgoal_low: vec![-2.0 * PI, -2.0 * PI, -2.0 * PI, -MAX_SPEED, -MAX_SPEED, -MAX_SPEED],
            subgoal_high: vec![2.0 * PI, 2.0 * PI, 2.0 * PI, MAX_SPEED, MAX_SPEED, MAX_SPEED],
            max_actions: 600,
            terminate_on_goal: true,
        }
    }

    fn project_end(&self, state: &[f32], out: &mut [f32]) {
        for (o, s) in out.iter_mut().zip(&state[..3]) {
            *o = bound_angle(*s);
        }
    }

    fn project_sub(&self, state: &[f32], out: &mut [f32]) {
        for i in 0..3 {
            out[i] = bound_angle(state[i]);
            out[3 + i] = clip(state[3 + i], MAX_SPEED);
        }
    }

    fn sample(&self, rng: &mut Rng, _train: bool, goal: &mut [f32], qpos: &mut [f64], qvel: &mut [f64]) {
        for (g, t) in goal.iter_mut().zip(sample_goal(rng)) {
            *g = t as f32;
        }
        let pan = std::f64::consts::PI / 8.0;
        qpos.copy_from_slice(&[rng.random_range(-pan..pan), 3.22757851e-3, -1.27944547e-1]);
        qvel.fill(0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hacesak_env::make_rng;

    #[test]
    fn bound_angle_keeps_the_sign_and_wraps_magnitude() {
        assert!((bound_angle(1.0) - 1.0).abs() < 1e-6);
        assert!((bound_angle(-1.0) + 1.0).abs() < 1e-6);
        assert!((bound_angle(2.0 * PI + 0.5) - 0.5).abs() < 1e-5);
        assert!((bound_angle(-2.0 * PI - 0.5) + 0.5).abs() < 1e-5);
        // θ + 2π is not wrapped to θ − 2π's image: the magnitude is reduced, the sign kept.
        assert!((bound_angle(-0.5) + 0.5).abs() < 1e-6);
    }

    #[test]
    fn goals_follow_the_rejection_rule_and_about_62_percent_are_accepted() {
        use std::f64::consts::PI;
        let mut rng = make_rng(3, 0, 0);
        for _ in 0..5000 {
            let [t1, t2, t3] = sample_goal(&mut rng);
            assert!(t1.abs() > PI / 4.0 && t1.abs() <= PI);
            assert!((-PI / 4.0..0.0).contains(&t2) && (-PI / 4.0..PI / 4.0).contains(&t3));
            assert!(forearm_z(t2) > 0.05 && wrist_z(t2, t3) > 0.15);
        }
        // Acceptance rate of the raw draws (the reference quotes about 62 %).
        let n = 200_000;
        let ok = (0..n)
            .filter(|_| {
                let t1: f64 = rng.random_range(-PI..PI);
                let t2: f64 = rng.random_range(-PI / 4.0..0.0);
                let t3: f64 = rng.random_range(-PI / 4.0..PI / 4.0);
                t1.abs() > PI / 4.0 && forearm_z(t2) > 0.05 && wrist_z(t2, t3) > 0.15
            })
            .count();
        let rate = ok as f64 / n as f64;
        assert!((0.60..0.64).contains(&rate), "{rate}");
    }

    #[test]
    fn projections_wrap_angles_and_clip_velocities() {
        let r = Ur5Reacher;
        let s = [7.0, -0.5, 0.2, 5.0, -9.0, 1.0];
        let mut e = [0.0; 3];
        r.project_end(&s, &mut e);
        assert!((e[0] - (7.0 - 2.0 * PI)).abs() < 1e-5 && e[1] == -0.5 && e[2] == 0.2);
        let mut g = [0.0; 6];
        r.project_sub(&s, &mut g);
        assert_eq!(&g[3..], &[4.0, -4.0, 1.0]);
        assert_eq!(&g[..3], &e);
    }
}
