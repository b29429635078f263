//! hacesak runs: the typed configuration, the train/evaluate loop, checkpoints, metrics and benchmarks. The
//! `hacesak` binary is a thin layer over this crate.

pub mod bench;
pub mod checkpoint;
pub mod config;
pub mod episode_plot;
pub mod explore_map;
pub mod files;
pub mod inspect;
pub mod metrics;
pub mod plot;
pub mod report;
pub mod run;
pub mod simulate;
pub mod slurm;
pub mod sweep;
pub mod tensorboard;
pub mod variants;

pub use config::{Overrides, RunConfig};
pub use run::{Event, MetricsRow, RunError, Summary, Trainer, eval_run, evaluate};
