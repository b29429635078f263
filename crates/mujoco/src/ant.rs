//! The Ant tasks [HAC §2.2–2.4]: a quadruped walks its torso to a goal position, in an open arena
//! (`ant-reacher`) or through the doorways of four rooms (`ant-four-rooms`).
//!
//! - State: `qpos (15) + qvel (14)` = 29: torso position and quaternion, 8 joint angles, torso linear and
//!   angular velocity, 8 joint velocities (joint order hip_1, ankle_1, …, hip_4, ankle_4). Action: 8 motor
//!   commands in ±1, in HAC's actuator order hip_4, ankle_4, hip_1, ankle_1, hip_2, ankle_2, hip_3, ankle_3.
//! - End goal: torso `(x, y, z)`. Subgoal: `[x, y, min(z, 1), clip(vx, ±3), clip(vy, ±3)]`, bounds
//!   `[±cage, ±cage, [0, 1], ±3, ±3]`.
//! - Start pose: `(x, y, 0.55)`, identity orientation, hips 0, ankles `(1, −1, −1, 1)` rad, velocities 0.
//! - Ant Reacher: cage 11.75; the goal is drawn first, `x, y ~ U(−9.5, 9.5)`, `z ~ U(0.45, 0.55)`; the start
//!   `x, y ~ U(−9.5, 9.5)²` is redrawn until it is more than 8 from the goal. Thresholds `(0.5, 0.5, 0.2)` and
//!   `(0.5, 0.5, 0.2, 0.5, 0.5)`; 500 actions.
//! - Ant Four Rooms: cage 8; the goal's room `r ~ U{0..3}` with signs `(+,+), (−,+), (−,−), (+,−)`,
//!   `|x|, |y| ~ U(3, 6.5)`, `z ~ U(0.45, 0.55)`; the start in one of the other three rooms, uniformly, with
//!   `|x|, |y| ~ U(3, 6.5)`. Thresholds `(0.4, 0.4, 0.2)` and `(0.4, 0.4, 0.2, 0.8, 0.8)`; 700 actions.
//! - 15 physics steps of 0.02 s (RK4) per action.

use hacesak_env::decl::{Layer, TaskDecl, TopDown, Value, maker};
use hacesak_env::{Rng, TaskSpec};
use rand::RngExt;

use crate::{JointKind, Robot, clip};

/// Registry name of the open-arena task.
pub const REACHER: &str = "ant-reacher";
/// Registry name of the four-room task.
pub const FOUR_ROOMS: &str = "ant-four-rooms";
/// One-line description of [`REACHER`].
pub const REACHER_DESCRIPTION: &str =
    "Ant Reacher on MuJoCo 3.17: walk the torso to a goal in an open arena (state 29, action 8, goal x y z)";
/// One-line description of [`FOUR_ROOMS`].
pub const FOUR_ROOMS_DESCRIPTION: &str =
    "Ant Four Rooms on MuJoCo 3.17: walk to a goal in another room (state 29, action 8, goal x y z)";

const JOINTS: &[(&str, JointKind)] = &[
    ("root", JointKind::Free),
    ("hip_1", JointKind::Hinge),
    ("ankle_1", JointKind::Hinge),
    ("hip_2", JointKind::Hinge),
    ("ankle_2", JointKind::Hinge),
    ("hip_3", JointKind::Hinge),
    ("ankle_3", JointKind::Hinge),
    ("hip_4", JointKind::Hinge),
    ("ankle_4", JointKind::Hinge),
];
/// HAC's actuator order.
pub const DRIVEN: &[&str] = &["hip_4", "ankle_4", "hip_1", "ankle_1", "hip_2", "ankle_2", "hip_3", "ankle_3"];
const MAX_SPEED: f32 = 3.0;
/// Joint angles of the start pose (qpos order).
pub const START_JOINTS: [f64; 8] = [0.0, 1.0, 0.0, -1.0, 0.0, -1.0, 0.0, 1.0];
/// Signs of `(x, y)` in rooms 0..3.
pub const ROOM_SIGNS: [(f64, f64); 4] = [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)];

/// The inner walls of Ant Four Rooms as `(x_min, x_max, y_min, y_max)`: the central cross and the four stubs
/// (the outer walls bound the interior ±8). `point-four-rooms` uses the same layout.
pub const FOUR_ROOMS_WALLS: [(f32, f32, f32, f32); 6] = [
    (-0.5, 0.5, -3.5, 3.5),
    (-3.5, 3.5, -0.5, 0.5),
    (6.5, 8.0, -0.5, 0.5),
    (-8.0, -6.5, -0.5, 0.5),
    (-0.5, 0.5, 6.5, 8.0),
    (-0.5, 0.5, -8.0, -6.5),
];

/// Half-width of Ant Reacher's arena (m).
pub const REACHER_CAGE: f32 = 11.75;
/// Half-width of Ant Four Rooms' interior (m).
pub const FOUR_ROOMS_CAGE: f32 = 8.0;

/// [`REACHER`]'s declaration: a model file may replace its own (`env.model`); no parameters; its presets
/// ([`presets`]); seen from above, its open arena.
pub fn reacher_declaration() -> TaskDecl {
    TaskDecl {
        takes_model: true,
        presets: |levels, _, _| presets(true, levels),
        top_down: Some(TopDown { cage: REACHER_CAGE, walls: &[], blocked: None }),
        ..TaskDecl::new(REACHER, REACHER_DESCRIPTION, maker(|_, model| crate::make_task(Ant::reacher(), model)))
    }
}

/// [`FOUR_ROOMS`]'s declaration: as [`reacher_declaration`], its arena the four rooms' walls.
pub fn four_rooms_declaration() -> TaskDecl {
    TaskDecl {
        takes_model: true,
        presets: |levels, _, _| presets(false, levels),
        top_down: Some(TopDown { cage: FOUR_ROOMS_CAGE, walls: &FOUR_ROOMS_WALLS, blocked: None }),
        ..TaskDecl::new(
            FOUR_ROOMS,
            FOUR_ROOMS_DESCRIPTION,
            maker(|_, model| crate::make_task(Ant::four_rooms(), model)),
        )
    }
}

/// The Ants' values for the level count (the 2020 values of HAC's Ant code, with its warm-up episodes):
/// horizon 500 (Reacher) or 700 (Four Rooms) for 1 level, 23 or 27 for 2, 10 above; noises 0.2, `ρ` 0.3, 2
/// hindsight goals, 500 episodes' replay, 25 or 30 episodes before the first update; updates once the buffer
/// holds more than 250 (`hac.min_buffer`, as the Ant code; read by exploration revisions 2 and 3); a budget of
/// 1 500 training episodes, a test every 100 (HAC's schedule) and a checkpoint every 50.
pub fn presets(reacher: bool, levels: usize) -> Layer {
    let h = match (levels, reacher) {
        (1, true) => 500,
        (1, false) => 700,
        (2, true) => 23,
        (2, false) => 27,
        _ => 10,
    };
    vec![
        ("hac.horizon", Value::Integer(h)),
        ("hac.atomic_noise", 0.2.into()),
        ("hac.subgoal_noise", 0.2.into()),
        ("hac.random_action", 0.3.into()),
        ("hac.her_goals", Value::Integer(2)),
        ("hac.episodes_to_store", Value::Integer(500)),
        ("hac.pretrain_episodes", Value::Integer(if reacher { 25 } else { 30 })),
        ("hac.min_buffer", Value::Integer(250)),
        ("train.episodes", Value::Integer(1500)),
        ("train.eval_every", Value::Integer(100)),
        ("train.checkpoint_every", Value::Integer(50)),
    ]
}

/// Which of the two Ant tasks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arena {
    /// The open arena.
    Reacher,
    /// Four rooms.
    FourRooms,
}

/// An Ant robot in one arena.
#[derive(Debug, Clone)]
pub struct Ant {
    /// Which arena it walks in (the open Ant Reacher or Ant Four Rooms), which sets its goal and start rules.
    pub arena: Arena,
}

impl Ant {
    /// The open-arena task.
    pub fn reacher() -> Self {
        Self { arena: Arena::Reacher }
    }

    /// The four-room task.
    pub fn four_rooms() -> Self {
        Self { arena: Arena::FourRooms }
    }

    fn cage(&self) -> f32 {
        match self.arena {
            Arena::Reacher => REACHER_CAGE,
            Arena::FourRooms => FOUR_ROOMS_CAGE,
        }
    }
}

/// The room (0..3, by the signs of [`ROOM_SIGNS`]) of a point.
pub fn room(x: f64, y: f64) -> usize {
    match (x >= 0.0, y >= 0.0) {
        (true, true) => 0,
        (false, true) => 1,
        (false, false) => 2,
        (true, false) => 3,
    }
}

fn in_room(rng: &mut Rng, r: usize) -> (f64, f64) {
    let (sx, sy) = ROOM_SIGNS[r];
    (sx * rng.random_range(3.0..6.5), sy * rng.random_range(3.0..6.5))
}

impl Robot for Ant {
    fn name(&self) -> &'static str {
        match self.arena {
            Arena::Reacher => REACHER,
            Arena::FourRooms => FOUR_ROOMS,
        }
    }

    fn model_xml(&self) -> &'static str {
        match self.arena {
            Arena::Reacher => include_str!("../models/ant-reacher.xml"),
            Arena::FourRooms => include_str!("../models/ant-four-rooms.xml"),
        }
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
        let c = self.cage();
        let (name, description, t, tv, max_actions) = match self.arena {
            Arena::Reacher => (REACHER, REACHER_DESCRIPTION, 0.5, 0.5, 500),
            Arena::FourRooms => (FOUR_ROOMS, FOUR_ROOMS_DESCRIPTION, 0.4, 0.8, 700),
        };
        TaskSpec {
            name: name.into(),
            description: description.into(),
            state_dim: 29,
            action_dim: 8,
            action_low: vec![-1.0; 8],
            action_high: vec![1.0; 8],
            end_goal_dim: 3,
            end_goal_thresholds: vec![t, t, 0.2],
            subgoal_dim: 5,
            subgoal_thresholds: vec![t, t, 0.2, tv, tv],
            subgoal_low: vec![-c, -c, 0.0, -MAX_SPEED, -MAX_SPEED],
            subgoal_high: vec![c, c, 1.0, MAX_SPEED, MAX_SPEED],
            max_actions,
            terminate_on_goal: true,
        }
    }

    fn project_end(&self, state: &[f32], out: &mut [f32]) {
        out.copy_from_slice(&state[..3]);
    }

    fn project_sub(&self, state: &[f32], out: &mut [f32]) {
        out[0] = state[0];
        out[1] = state[1];
        out[2] = state[2].min(1.0);
        out[3] = clip(state[15], MAX_SPEED);
        out[4] = clip(state[16], MAX_SPEED);
    }

    fn sample(&self, rng: &mut Rng, _train: bool, goal: &mut [f32], qpos: &mut [f64], qvel: &mut [f64]) {
        let (gx, gy, sx, sy);
        match self.arena {
            Arena::Reacher => {
                gx = rng.random_range(-9.5..9.5);
                gy = rng.random_range(-9.5..9.5);
                goal[2] = rng.random_range(0.45f32..0.55);
                loop {
                    let (x, y): (f64, f64) = (rng.random_range(-9.5..9.5), rng.random_range(-9.5..9.5));
                    if ((x - gx) * (x - gx) + (y - gy) * (y - gy)).sqrt() > 8.0 {
                        (sx, sy) = (x, y);
                        break;
                    }
                }
            }
            Arena::FourRooms => {
                let gr = rng.random_range(0..4usize);
                (gx, gy) = in_room(rng, gr);
                goal[2] = rng.random_range(0.45f32..0.55);
                let sr = (gr + 1 + rng.random_range(0..3usize)) % 4;
                (sx, sy) = in_room(rng, sr);
            }
        }
        goal[0] = gx as f32;
        goal[1] = gy as f32;
        qpos[..7].copy_from_slice(&[sx, sy, 0.55, 1.0, 0.0, 0.0, 0.0]);
        qpos[7..].copy_from_slice(&START_JOINTS);
        qvel.fill(0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hacesak_env::make_rng;

    fn draw(a: &Ant, seed: u64) -> ([f32; 3], [f64; 15]) {
        let mut rng = make_rng(seed, 0, 0);
        let (mut g, mut q, mut v) = ([0.0; 3], [0.0; 15], [0.0; 14]);
        a.sample(&mut rng, true, &mut g, &mut q, &mut v);
        assert!(v.iter().all(|x| *x == 0.0));
        (g, q)
    }

    #[test]
    fn four_rooms_start_and_goal_are_in_different_rooms_and_all_pairs_occur() {
        let a = Ant::four_rooms();
        let mut pairs = [[0usize; 4]; 4];
        for seed in 0..4000 {
            let (g, q) = draw(&a, seed);
            for c in [g[0] as f64, g[1] as f64, q[0], q[1]] {
                assert!((3.0..=6.5).contains(&c.abs()), "{c}");
            }
            assert!((0.45..=0.55).contains(&g[2]));
            let (rg, rs) = (room(g[0] as f64, g[1] as f64), room(q[0], q[1]));
            assert_ne!(rg, rs, "seed {seed}");
            pairs[rg][rs] += 1;
            assert_eq!(&q[2..], &[0.55, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0, -1.0, 0.0, 1.0]);
        }
        for (i, row) in pairs.iter().enumerate() {
            for (j, n) in row.iter().enumerate() {
                // 4000 draws over 12 ordered pairs: about 333 each.
                assert!(i == j || (*n > 250 && *n < 420), "{pairs:?}");
            }
        }
    }

    #[test]
    fn reacher_start_is_more_than_8_from_the_goal() {
        let a = Ant::reacher();
        for seed in 0..4000 {
            let (g, q) = draw(&a, seed);
            let d = ((q[0] - g[0] as f64).powi(2) + (q[1] - g[1] as f64).powi(2)).sqrt();
            assert!(d > 8.0, "seed {seed}: {d}");
            for c in [g[0] as f64, g[1] as f64, q[0], q[1]] {
                assert!(c.abs() <= 9.5);
            }
        }
    }

    #[test]
    fn subgoal_projection_clips_height_and_velocity() {
        let a = Ant::four_rooms();
        let mut s = [0.0f32; 29];
        s[..3].copy_from_slice(&[1.0, -2.0, 1.7]);
        s[15] = 4.0;
        s[16] = -0.5;
        let mut g = [0.0; 5];
        a.project_sub(&s, &mut g);
        assert_eq!(g, [1.0, -2.0, 1.0, 3.0, -0.5]);
        let mut e = [0.0; 3];
        a.project_end(&s, &mut e);
        assert_eq!(e, [1.0, -2.0, 1.7]);
    }
}
