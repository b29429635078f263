//! A point mass in the Ant Four Rooms wall layout [HAC §2.4]: HAC's hardest navigation problem without the
//! legs, cheap enough that a 2-level agent learns it in minutes.
//!
//! Layout (as Ant Four Rooms): the interior is `[−8, 8]²`; a central cross (`|x| ≤ 0.5, |y| ≤ 3.5` and
//! `|x| ≤ 3.5, |y| ≤ 0.5`) and four stubs on the outer walls (`6.5 ≤ |x| ≤ 8, |y| ≤ 0.5` and the mirror image)
//! leave four 7.5 × 7.5 rooms joined by doorways 3 wide at `|coordinate| ∈ [3.5, 6.5]`.
//!
//! Dynamics: the point is a disc of radius 0.2 moved kinematically, `p ← p + 0.8·a` for `a ∈ [−1, 1]²`, in 4
//! equal substeps; in each substep the x and then the y move is undone if it would overlap a wall (so the
//! point slides along walls). Moves are below the wall thickness, so it never passes through one.
//!
//! Spaces:
//! - state `[x, y]` (2); action `[vx, vy]` (2), bounds ±1;
//! - end goal and subgoal `[x, y]`, thresholds 0.5 each; subgoal bounds ±8;
//! - goals and starts as Ant Four Rooms: the goal in a room `r` drawn uniformly with `|x|, |y| ~ U(3, 6.5)` and
//!   the room's signs (r0 = (+,+), r1 = (−,+), r2 = (−,−), r3 = (+,−)); the start likewise in one of the three
//!   other rooms, drawn uniformly; the same rule in training and test;
//! - budget 200 actions; reaching the end goal ends the episode.

use std::sync::Arc;

use hacesak_env::decl::{Layer, TaskDecl, TopDown, Value, maker};
use hacesak_env::{Env, Rng, Task, TaskSpec};
use rand::RngExt;

/// Registry name.
pub const NAME: &str = "point-four-rooms";
/// One-line description.
pub const DESCRIPTION: &str =
    "a point mass in the Ant Four Rooms walls: reach a goal in another room (state 2, action 2, goal [x, y])";

/// The task's declaration: no parameters, no model file; its presets ([`presets`]); seen from above, the
/// cage, the walls and [`blocked`].
pub fn declaration() -> TaskDecl {
    TaskDecl {
        presets,
        top_down: Some(TopDown { cage: CAGE, walls: &WALLS, blocked: Some(blocked) }),
        ..TaskDecl::new(NAME, DESCRIPTION, maker(|_, _| Ok(Arc::new(PointFourRooms::new()))))
    }
}

/// Horizon 10 for 2 levels (5 for 3, 4 for 4), atomic noise 0.2, subgoal noise 0.1, `ρ` 0.2, 3 hindsight
/// goals, 500 episodes' replay; 300 training episodes, an evaluation and a checkpoint every 25.
pub fn presets(levels: usize, _revision: u8, _pick: i64) -> Layer {
    let h = match levels {
        3 => 5,
        4 => 4,
        _ => 10,
    };
    vec![
        ("hac.horizon", Value::Integer(h)),
        ("hac.atomic_noise", 0.2.into()),
        ("hac.subgoal_noise", 0.1.into()),
        ("hac.random_action", 0.2.into()),
        ("hac.her_goals", Value::Integer(3)),
        ("hac.episodes_to_store", Value::Integer(500)),
        ("train.episodes", Value::Integer(300)),
        ("train.eval_every", Value::Integer(25)),
        ("train.checkpoint_every", Value::Integer(25)),
    ]
}

/// Half-width of the free interior.
pub const CAGE: f32 = 8.0;
/// Radius of the point.
pub const RADIUS: f32 = 0.2;
/// Distance moved per unit action per step.
pub const SPEED: f32 = 0.8;
const SUBSTEPS: usize = 4;

/// The inner wall boxes as `(x_min, x_max, y_min, y_max)`: those of Ant Four Rooms.
pub const WALLS: [(f32, f32, f32, f32); 6] = hacesak_mujoco::ant::FOUR_ROOMS_WALLS;

/// Whether a disc of radius [`RADIUS`] at `(x, y)` overlaps a wall or leaves the interior.
pub fn blocked(x: f32, y: f32) -> bool {
    if x.abs() > CAGE - RADIUS || y.abs() > CAGE - RADIUS {
        return true;
    }
    WALLS.iter().any(|&(x0, x1, y0, y1)| {
        let dx = (x0 - x).max(0.0).max(x - x1);
        let dy = (y0 - y).max(0.0).max(y - y1);
        dx * dx + dy * dy < RADIUS * RADIUS
    })
}

/// The room (0–3) of a point, by the signs of its coordinates as in Ant Four Rooms.
pub fn room(x: f32, y: f32) -> usize {
    match (x >= 0.0, y >= 0.0) {
        (true, true) => 0,
        (false, true) => 1,
        (false, false) => 2,
        (true, false) => 3,
    }
}

const SIGNS: [(f32, f32); 4] = [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)];

/// The point-four-rooms task.
pub struct PointFourRooms {
    spec: TaskSpec,
}

impl PointFourRooms {
    /// Makes the task.
    pub fn new() -> Self {
        Self {
            spec: TaskSpec {
                name: NAME.into(),
                description: DESCRIPTION.into(),
                state_dim: 2,
                action_dim: 2,
                action_low: vec![-1.0; 2],
                action_high: vec![1.0; 2],
                end_goal_dim: 2,
                end_goal_thresholds: vec![0.5; 2],
                subgoal_dim: 2,
                subgoal_thresholds: vec![0.5; 2],
                subgoal_low: vec![-CAGE; 2],
                subgoal_high: vec![CAGE; 2],
                max_actions: 200,
                terminate_on_goal: true,
            },
        }
    }
}

impl Default for PointFourRooms {
    fn default() -> Self {
        Self::new()
    }
}

impl Task for PointFourRooms {
    fn spec(&self) -> &TaskSpec {
        &self.spec
    }
    fn project_end(&self, state: &[f32], out: &mut [f32]) {
        out.copy_from_slice(&state[..2]);
    }
    fn project_sub(&self, state: &[f32], out: &mut [f32]) {
        out.copy_from_slice(&state[..2]);
    }
    fn new_env(&self) -> Box<dyn Env> {
        Box::new(PointEnv { x: 0.0, y: 0.0 })
    }
}

/// One point.
pub struct PointEnv {
    x: f32,
    y: f32,
}

fn in_room(rng: &mut Rng, r: usize) -> (f32, f32) {
    let (sx, sy) = SIGNS[r];
    (sx * rng.random_range(3.0..6.5f32), sy * rng.random_range(3.0..6.5f32))
}

impl Env for PointEnv {
    fn reset(&mut self, rng: &mut Rng, _train: bool, state: &mut [f32], goal: &mut [f32]) {
        let goal_room = rng.random_range(0..4usize);
        let (gx, gy) = in_room(rng, goal_room);
        goal[0] = gx;
        goal[1] = gy;
        let start_room = (goal_room + 1 + rng.random_range(0..3usize)) % 4;
        (self.x, self.y) = in_room(rng, start_room);
        state[0] = self.x;
        state[1] = self.y;
    }

    fn step(&mut self, action: &[f32], state: &mut [f32]) {
        let dx = action[0].clamp(-1.0, 1.0) * SPEED / SUBSTEPS as f32;
        let dy = action[1].clamp(-1.0, 1.0) * SPEED / SUBSTEPS as f32;
        for _ in 0..SUBSTEPS {
            if !blocked(self.x + dx, self.y) {
                self.x += dx;
            }
            if !blocked(self.x, self.y + dy) {
                self.y += dy;
            }
        }
        state[0] = self.x;
        state[1] = self.y;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hacesak_env::make_rng;

    #[test]
    fn start_and_goal_lie_in_different_rooms_and_free_space() {
        let t = PointFourRooms::new();
        let mut e = t.new_env();
        let mut rng = make_rng(7, 0, 0);
        let (mut s, mut g) = ([0f32; 2], [0f32; 2]);
        let mut pairs = std::collections::HashSet::new();
        for _ in 0..2000 {
            e.reset(&mut rng, true, &mut s, &mut g);
            assert_ne!(room(s[0], s[1]), room(g[0], g[1]));
            assert!(!blocked(s[0], s[1]) && !blocked(g[0], g[1]));
            for v in s.iter().chain(&g) {
                assert!((3.0..=6.5).contains(&v.abs()), "{v}");
            }
            pairs.insert((room(s[0], s[1]), room(g[0], g[1])));
        }
        assert_eq!(pairs.len(), 12, "every ordered pair of distinct rooms occurs");
    }

    #[test]
    fn walls_block_and_doorways_pass() {
        let t = PointFourRooms::new();
        let mut e = PointEnv { x: 3.0, y: 2.0 };
        let mut s = [0f32; 2];
        // Push west into the central wall from room 0: x stops at 0.5 + radius.
        for _ in 0..20 {
            e.step(&[-1.0, 0.0], &mut s);
        }
        assert!((s[0] - (0.5 + RADIUS)).abs() < SPEED / SUBSTEPS as f32 + 1e-5 && s[0] >= 0.5 + RADIUS, "{s:?}");
        // Through the north doorway (y = 5) the point crosses into room 1.
        let mut e = PointEnv { x: 3.0, y: 5.0 };
        for _ in 0..20 {
            e.step(&[-1.0, 0.0], &mut s);
        }
        assert_eq!(room(s[0], s[1]), 1, "{s:?}");
        // It never leaves the cage.
        for _ in 0..40 {
            e.step(&[-1.0, 1.0], &mut s);
        }
        assert!(s[0] >= -CAGE + RADIUS && s[1] <= CAGE - RADIUS);
        let _ = t;
    }

    #[test]
    fn random_walks_never_enter_walls() {
        let mut rng = make_rng(1, 2, 3);
        let mut e = PointEnv { x: 5.0, y: 5.0 };
        let mut s = [0f32; 2];
        for _ in 0..20_000 {
            let a = [rng.random_range(-1.0..1.0f32), rng.random_range(-1.0..1.0f32)];
            e.step(&a, &mut s);
            assert!(!blocked(s[0], s[1]), "{s:?}");
        }
    }
}
