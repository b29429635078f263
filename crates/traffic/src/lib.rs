//! Mixed-autonomy traffic, simulated natively and vectorised (`docs/traffic.md`; this project's
//! version choices are its §6).
//!
//! - [`idm`]: the Intelligent Driver Model of the human drivers.
//! - [`ring`]: the Ring Road: one lane, `N` vehicles of which some are automated (AVs), many rings advanced in
//!   one call in structure-of-arrays layout, in parallel across cores.
//!
//! - [`highway`]: the Highway: one lane with an inflow and a downstream bottleneck (the ghost edge), AVs
//!   controlled in a control range, many roads advanced in one call, in parallel across cores.
//! - [`control`]: hand-designed AV controllers (FollowerStopper, PI with saturation, proportional, IDM, hold,
//!   human) for comparison, with their own or the learned AV's acceleration bound.
//! - [`task`]: the ring as a goal-conditioned task for HAC (`ring`).
//! - [`highway_task`]: the highway as a goal-conditioned task for HAC (`highway`).

pub mod control;
pub mod highway;
pub mod highway_task;
pub mod idm;
pub mod ring;
pub mod task;

/// The most steps of a horizon, a warm-up or a frame spacing (a thousand times the tasks' 1 000).
pub const MAX_STEPS: usize = 1_000_000;
/// The most stacked observation frames.
pub const MAX_FRAMES: usize = 1_000;
/// The most vehicles on a ring (the report's has 22).
pub const MAX_RING_VEHICLES: usize = 10_000;

/// Checks a road's step counts, naming the parameter (`ROAD.KEY`): `horizon`, `frames` and `frame_every` at
/// least 1, and all of them (`warmup` too) within their limits.
pub(crate) fn check_steps(
    road: &str,
    horizon: usize,
    warmup: usize,
    frames: usize,
    frame_every: usize,
) -> Result<(), InvalidValue> {
    for (k, v, max) in [
        ("horizon", horizon, MAX_STEPS),
        ("warmup", warmup, MAX_STEPS),
        ("frames", frames, MAX_FRAMES),
        ("frame_every", frame_every, MAX_STEPS),
    ] {
        if v == 0 && k != "warmup" {
            return Err(bad(&format!("{road}.{k}"), "must be at least 1"));
        }
        if v > max {
            return Err(bad(&format!("{road}.{k}"), format!("{v} is more than the limit {max}")));
        }
    }
    Ok(())
}

pub use hacesak_env::InvalidValue;

/// A parameter outside its range (its key relative to the road's parameters, e.g. `noise`).
pub(crate) fn bad(key: &str, msg: impl Into<String>) -> InvalidValue {
    InvalidValue::new(key, msg)
}
