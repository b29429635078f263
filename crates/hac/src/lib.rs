//! IterHAC: Hierarchical Actor-Critic (Levy et al. 2019) as an iterative, batched coordinator.
//!
//! - [`coordinator`]: the control flow (`docs/reference/algorithm.md` §2), readable top to bottom;
//! - [`episode`]: the episode rules (reward, ends, the step budget, the finished episode's report);
//! - [`explore`]: exploration modes and how a level perturbs its action (Gaussian, OU, surprise);
//! - [`shaped`]: the adversarial surprise explorer of revision 3 (Clark's ensemble, Lewis's noise shaping);
//! - [`surprise`]: the Lewis/Clark networks of revision 2's literal reading;
//! - [`health`]: whether a level's actor still depends on its goal (saturation, goal sensitivity);
//! - [`levels`]: what the coordinator asks of the levels (batched actions, a transition store);
//! - [`hindsight`]: hindsight-goal relabelling;
//! - [`replay`]: per-level preallocated replay buffers;
//! - [`nets`]: per-level DDPG actor and critic, on [`dense`]'s hand-written networks;
//! - [`dense`]: small ReLU networks with their backward pass, and Adam;
//! - [`policy`]: a trained hierarchy acting greedily for environments the caller steps;
//! - [`agent`]: levels = networks + buffers, and the glue from config to coordinator;
//! - [`config`]: the typed hyperparameters.
#![cfg_attr(test, allow(clippy::too_many_lines))]

pub mod agent;
pub mod config;
pub mod coordinator;
pub mod dense;
pub mod episode;
pub mod explore;
pub mod health;
pub mod hindsight;
pub mod legacy;
pub mod levels;
pub mod nets;
pub mod policy;
pub mod replay;
mod rows;
pub mod shaped;
pub mod surprise;

pub use agent::{Agent, Level, coord_spec};
pub use config::{HacConfig, InvalidValue};
pub use coordinator::{CoordSpec, IterHac, LevelSpec, Levels, Observed, Stepped, Transition};
pub use episode::{EpisodeResult, EpisodeRules, EpisodeTally, StepEnd};
pub use policy::GreedyPolicy;
