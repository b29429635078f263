//! Mixed-autonomy traffic, simulated natively and vectorised (`docs/reference/traffic.md`; this project's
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
#![cfg_attr(test, allow(clippy::too_many_lines))]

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

/// The shortest time step (s) of a road: below it `v / dt` and `(limit − v) / dt` of the AVs' low-speed shift
/// and the failsafes grow without meaning (Flow's steps are 0.1–0.5 s).
pub const MIN_DT: f64 = 1e-3;
/// The longest time step (s): past it a step is no simulation of driving, and it bounds an episode's time
/// (`MAX_DT` × 2 `MAX_STEPS` = 2·10⁷ s, so times and positions stay finite) and a highway's departures per step.
pub const MAX_DT: f64 = 10.0;
/// The longest highway, with its ghost edge (m): positions along it stay finite and drawable.
pub const MAX_ROAD_LENGTH: f64 = 1e7;

/// Checks a road's time step (`ROAD.dt`): a number in [[`MIN_DT`], [`MAX_DT`]].
pub(crate) fn check_dt(road: &str, dt: f64) -> Result<(), InvalidValue> {
    if (MIN_DT..=MAX_DT).contains(&dt) {
        Ok(())
    } else {
        // 1e308 as written, not as 309 digits.
        let v = if dt.is_finite() && dt != 0.0 && !(1e-4..1e6).contains(&dt.abs()) {
            format!("{dt:e}")
        } else {
            format!("{dt}")
        };
        Err(bad(&format!("{road}.dt"), format!("{v} s must be in [{MIN_DT}, {MAX_DT}] s")))
    }
}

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
