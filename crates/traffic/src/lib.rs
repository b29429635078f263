//! Mixed-autonomy traffic, simulated natively and vectorised (`docs/traffic-reference.md`; this project's
//! version choices are its §6).
//!
//! - [`idm`]: the Intelligent Driver Model of the human drivers.
//! - [`ring`]: the Ring Road: one lane, `N` vehicles of which some are automated (AVs), many rings advanced in
//!   one call in structure-of-arrays layout, in parallel across cores.
//!
//! - [`control`]: hand-designed AV controllers (FollowerStopper, hold, human) for comparison.
//! - [`task`]: the ring as a goal-conditioned task for HAC (`ring`).
//!
//! Work in progress (issue 5): the Highway, `hacesak simulate`, the baselines and the HAC results come next.

pub mod control;
pub mod highway;
pub mod idm;
pub mod ring;
pub mod task;

/// A parameter outside its range.
#[derive(Debug, thiserror::Error)]
#[error("invalid traffic parameter `{key}`: {msg}")]
pub struct ParamError {
    /// The parameter's name.
    pub key: String,
    /// What is wrong.
    pub msg: String,
}

pub(crate) fn bad(key: &str, msg: impl Into<String>) -> ParamError {
    ParamError { key: key.into(), msg: msg.into() }
}
