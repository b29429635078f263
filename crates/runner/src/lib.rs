//! hacesak runs: the typed configuration, the train/evaluate loop, checkpoints, metrics, sweeps and their
//! Slurm submission. The tools that read run folders (reports, plots, simulation, inspection, benchmarks) are
//! `hacesak_analysis`; the `hacesak` binary is a thin layer over both.
#![cfg_attr(test, allow(clippy::too_many_lines))]

pub mod checkpoint;
pub mod config;
pub mod files;
pub mod memory;
pub mod metrics;
pub mod plot;
pub mod run;
pub mod slurm;
pub mod sweep;
pub mod tensorboard;
pub mod variants;

pub use config::{Overrides, RunConfig};
pub use run::{Event, MetricsRow, RunError, Summary, Trainer, eval_run, evaluate};
