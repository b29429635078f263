//! hacesak's analysis tools: what reads run folders, or drives the run loop of [`hacesak_runner`] to measure
//! or picture it, kept apart from the run loop so that it stays a small library (the Python package and the
//! cluster's tasks call it without these).
//!
//! - [`report`]: the tables, curves and claims of a folder of runs;
//! - [`episode_plot`]: one greedy episode of a trained run as a picture;
//! - [`explore_map`]: early exploration coverage of the variants;
//! - [`simulate`]: traffic episodes driven by hand-designed controllers or a trained policy;
//! - [`inspect`]: a run's last checkpoint, level by level;
//! - [`bench`]: the throughput benchmarks of `hacesak bench`.
#![cfg_attr(test, allow(clippy::too_many_lines))]

pub mod bench;
pub mod episode_plot;
pub mod explore_map;
pub mod inspect;
pub mod report;
pub mod simulate;
