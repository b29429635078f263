//! Mixed-autonomy traffic, simulated natively and vectorised (`docs/traffic-reference.md`; this project's
//! version choices are its §6).
//!
//! - [`idm`]: the Intelligent Driver Model of the human drivers.
//! - [`ring`]: the Ring Road: one lane, `N` vehicles of which some are automated (AVs), many rings advanced in
//!   one call in structure-of-arrays layout, in parallel across cores.
//!
//! Work in progress (issue 5): the Highway, the goal-conditioned tasks for HAC, `hacesak simulate` and the
//! comparison with SUMO come next.

pub mod idm;
pub mod ring;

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
