//! `hacesak report RUNS_DIR`: the runs of a sweep (or any run folders under one folder) aggregated into the
//! report's Figure 3 and tables with statistics to trust.
//!
//! Writes into the output folder:
//! - `evaluations.csv`: every evaluation row of every run (`env, variant, seed, finished`, then the fixed
//!   columns of `metrics.csv`);
//! - per task, `TASK-success_hac-episodes`, `TASK-success_hac-steps`, `TASK-success_final_l2-episodes` and
//!   `TASK-success_final_l2-steps` (and for the traffic tasks, which have their own success, the same for
//!   `success_task`), each as `.svg` and `.png`: greedy success against training episodes and
//!   against training environment steps, mean ± 1 std band over seeds with each seed as a thin line. Against
//!   steps a run's value at `S` steps is that of its last evaluation at or before `S`, and a variant's band
//!   covers the steps all its runs reached;
//! - `report.md`: per task and over all tasks, each variant's final greedy success (the last evaluation of each
//!   run): mean ± std, the interquartile mean (IQM: the mean of the middle half of the runs, `scipy`'s
//!   `trim_mean(x, 0.25)`) with a 95 % stratified bootstrap interval (runs resampled with replacement within
//!   each task, 2 000 resamples, percentile interval), and the probability that HAC-E-SAK beats the variant
//!   (`P(X > Y) + ½ P(X = Y)` over pairs of runs of the same task, averaged over tasks; Agarwal et al. 2021),
//!   with its stratified bootstrap interval.
//!
//! Then learning speed, the report's three claims and HAC's paper's (3 levels beat 2) as pairs "A beats B" and
//! the ablations, each run judged on `success_hac`, or on `success_task` where the task has a success of its own
//! (the traffic tasks). The runs with a dead actor at some evaluation are listed with when it died ([`health`]).
//!
//! It also states the training time spent, per task and in all. Unfinished runs are included in the curves up to where they got, and left out of the final-success tables
//! (the table says how many runs each cell has). The bootstrap draws from a fixed seed: the same runs give the
//! same report.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;
use rand::RngExt;

use hacesak_runner::config::RunConfig;
use hacesak_runner::files::write_atomic;
use hacesak_runner::metrics::{LevelRow, MetricsRow, RUN_COLUMNS, SUCCESS_FINAL_L2, SUCCESS_HAC, SUCCESS_TASK};

/// The variant the report compares every other with.
pub const REFERENCE: &str = "hac-e-sak";
/// Bootstrap resamples.
pub const RESAMPLES: usize = 2000;

/// What can go wrong making a report.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// Nothing to report.
    #[error("{0}: no run folders (with config.toml and metrics.csv) found")]
    Empty(String),
    /// A file or folder that could not be read or written, or a run folder refused (the message says which).
    #[error("{0}")]
    Io(String),
}

pub mod health;
pub mod reference;
pub use reference::{Reference, read_references};

/// What a report draws beside its runs: reference controllers' success as level lines, and learning curves
/// from elsewhere.
#[derive(Debug, Clone, Default)]
pub struct Overlays {
    /// Level lines on the plots of the task's own success ([`read_baselines`]).
    pub baselines: Vec<Baseline>,
    /// Curves on the plots of their measure against episodes ([`read_references`]).
    pub references: Vec<Reference>,
}

/// A reference controller's task success, drawn as a dashed level line on its task's plots of the task's own
/// success and listed in `report.md` (e.g. the traffic tasks' all-human and FollowerStopper driving).
#[derive(Debug, Clone, PartialEq)]
pub struct Baseline {
    /// The task (`env` of the runs it is drawn with).
    pub env: String,
    /// What drove, as the legend names it.
    pub name: String,
    /// Its task success: the share of its episodes that met the task's bar, in `[0, 1]`.
    pub success: f64,
}

/// Reads baselines from a CSV file with the header `env,name,success_task` (more columns are allowed and
/// ignored), one row per baseline. A missing file, a missing column, a value outside `[0, 1]` or a malformed row
/// is an error naming the file and line.
pub fn read_baselines(path: &Path) -> Result<Vec<Baseline>, ReportError> {
    let bad = |msg: String| overlay_error(path, msg);
    let mut out = Vec::new();
    for (line, [env, name, succ]) in read_columns(path, ["env", "name", "success_task"])? {
        let success: f64 = succ.parse().map_err(|_| bad(format!("line {line}: `{succ}` is not a number")))?;
        if !(0.0..=1.0).contains(&success) {
            return Err(bad(format!("line {line}: success_task {success} is not in [0, 1]")));
        }
        if env.is_empty() || name.is_empty() {
            return Err(bad(format!("line {line}: env and name must not be empty")));
        }
        out.push(Baseline { env, name, success });
    }
    Ok(out)
}

/// An error in the overlay file `path` ([`read_baselines`], [`read_references`]).
fn overlay_error(path: &Path, msg: String) -> ReportError {
    ReportError::Io(format!("{}: {msg}", path.display()))
}

/// The rows of the small CSV file `path` (at most [`hacesak_runner::files::MAX_TEXT_BYTES`]; blank lines
/// skipped) as (line number, the fields of the columns `want`, in that order, trimmed); more columns are
/// allowed and ignored. A file that cannot be read or is empty, a missing column, or a row whose field count
/// differs from the header's is an error naming the file and line.
fn read_columns<const N: usize>(path: &Path, want: [&str; N]) -> Result<Vec<(usize, [String; N])>, ReportError> {
    let bad = |msg: String| overlay_error(path, msg);
    let text = hacesak_runner::files::read_text(path, hacesak_runner::files::MAX_TEXT_BYTES).map_err(|e| match e {
        hacesak_runner::files::FileError::Read { msg, .. } => bad(format!("cannot read: {msg}")),
        other => ReportError::Io(other.to_string()),
    })?;
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines.next().ok_or_else(|| bad(format!("empty; expected the header {}", want.join(","))))?;
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let mut idx = [0; N];
    for (i, name) in idx.iter_mut().zip(want) {
        *i = cols.iter().position(|c| *c == name).ok_or_else(|| bad(format!("no `{name}` column")))?;
    }
    let mut rows = Vec::new();
    for (k, line) in lines {
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        if f.len() != cols.len() {
            return Err(bad(format!("line {}: {} fields, the header has {}", k + 1, f.len(), cols.len())));
        }
        rows.push((k + 1, idx.map(|i| f[i].to_string())));
    }
    Ok(rows)
}

/// A run "solves" a task with a success of its own when its final evaluation's task success is at least this
/// (issue 17's rule for the traffic tasks).
pub const SOLVED: f64 = 0.8;

/// One run's evaluations.
#[derive(Debug, Clone)]
pub struct RunData {
    /// Its run folder.
    pub dir: PathBuf,
    /// Its task's name (`env.name`, e.g. `point-four-rooms`).
    pub env: String,
    /// Its variant's label in the report: the variant's name, with its revision and exploration settings where they differ.
    pub variant: String,
    /// Its seed (`seed` in its `config.toml`).
    pub seed: u64,
    /// Whether it reached its budget.
    pub finished: bool,
    /// Its metrics rows.
    pub rows: Vec<MetricsRow>,
}

/// Finds every run folder under `root` (the folder itself, its children and grandchildren).
pub fn collect(root: &Path) -> Result<Vec<RunData>, ReportError> {
    collect_all(root).map(|(runs, _)| runs)
}

/// Whether a row's greedy success values are shares (finite, in `[0, 1]`).
fn success_in_range(r: &MetricsRow) -> bool {
    [r.eval.success_hac, r.eval.success_task, r.eval.success_final_l2, r.train_success]
        .iter()
        .all(|v| (0.0..=1.0).contains(v))
}

/// [`collect`], and the runs left out with why (a `metrics.csv` that does not read, or a success that is not a
/// share), each also said on standard error.
pub fn collect_all(root: &Path) -> Result<(Vec<RunData>, Vec<String>), ReportError> {
    let mut dirs = Vec::new();
    let mut stack = vec![(root.to_path_buf(), 0)];
    while let Some((d, depth)) = stack.pop() {
        if d.join("config.toml").is_file() && d.join("metrics.csv").is_file() {
            dirs.push(d);
            continue;
        }
        if depth < 2
            && let Ok(rd) = std::fs::read_dir(&d)
        {
            for e in rd.flatten() {
                if e.path().is_dir() {
                    stack.push((e.path(), depth + 1));
                }
            }
        }
    }
    dirs.sort();
    let mut runs = Vec::new();
    let mut skipped = Vec::new();
    for dir in dirs {
        let text = hacesak_runner::files::read_text(&dir.join("config.toml"), hacesak_runner::files::MAX_TEXT_BYTES)
            .map_err(|e| ReportError::Io(e.to_string()))?;
        let Ok(cfg) = RunConfig::from_toml(&dir.display().to_string(), &text) else {
            // A folder whose configuration no longer loads is reported, not fatal.
            eprintln!("report: skipping {}: its config.toml does not load", dir.display());
            continue;
        };
        let path = dir.join("metrics.csv");
        let rows = hacesak_runner::files::read_run_file(&path, hacesak_runner::run::metrics_cap(&cfg))
            .map_err(|e| hacesak_runner::files::io_reason(&e))
            .and_then(|b| String::from_utf8(b).map_err(|_| "not UTF-8 text".to_string()))
            .and_then(|t| hacesak_runner::metrics::parse_metrics_strict(&t, cfg.levels))
            .and_then(|rows| match rows.iter().position(|r| !success_in_range(r)) {
                Some(i) => Err(format!("line {}: a success outside [0, 1] (NaN or infinite?)", i + 2)),
                None => Ok(rows),
            });
        let rows = match rows {
            Ok(rows) => rows,
            Err(why) => {
                // Left out of every table and curve, and said so: a damaged file must not pass for a run
                // with fewer evaluations.
                eprintln!("report: skipping {}: {why}", path.display());
                skipped.push(format!("{}: {why}", path.display()));
                continue;
            }
        };
        let finished = hacesak_runner::run::summary_finished(&dir);
        runs.push(RunData {
            dir,
            env: cfg.env.name.clone(),
            variant: variant_label(&cfg),
            seed: cfg.seed,
            finished,
            rows,
        });
    }
    if runs.is_empty() {
        return Err(ReportError::Empty(root.display().to_string()));
    }
    Ok((runs, skipped))
}

/// `scipy.stats.trim_mean(x, 0.25)`: the mean after cutting `⌊n/4⌋` values from each end.
pub fn iqm(x: &[f64]) -> f64 {
    if x.is_empty() {
        return f64::NAN;
    }
    let mut v = x.to_vec();
    v.sort_by(f64::total_cmp);
    let cut = v.len() / 4;
    let mid = &v[cut..v.len() - cut];
    mid.iter().sum::<f64>() / mid.len() as f64
}

/// `P(X > Y) + ½ P(X = Y)` for one draw from `x` against one from `y`.
pub fn prob_improvement(x: &[f64], y: &[f64]) -> f64 {
    if x.is_empty() || y.is_empty() {
        return f64::NAN;
    }
    let mut s = 0.0;
    for a in x {
        for b in y {
            s += if a > b {
                1.0
            } else if a == b {
                0.5
            } else {
                0.0
            };
        }
    }
    s / (x.len() * y.len()) as f64
}

fn resample(x: &[f64], rng: &mut hacesak_env::Rng) -> Vec<f64> {
    (0..x.len()).map(|_| x[rng.random_range(0..x.len())]).collect()
}

fn percentile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    let pos = q * (v.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    v[lo] + (v[hi] - v[lo]) * (pos - lo as f64)
}

/// The IQM over all runs of all tasks (`per_task[t]`: the final scores of task `t`'s runs) and its 95 %
/// stratified bootstrap interval.
pub fn iqm_ci(per_task: &[Vec<f64>], seed: u64) -> (f64, f64, f64) {
    let all: Vec<f64> = per_task.iter().flatten().copied().collect();
    let mut rng = hacesak_env::make_rng(seed, hacesak_env::streams::BOOTSTRAP_IQM, 0);
    let mut boot: Vec<f64> =
        (0..RESAMPLES).map(|_| iqm(&per_task.iter().flat_map(|t| resample(t, &mut rng)).collect::<Vec<_>>())).collect();
    (iqm(&all), percentile(&mut boot, 0.025), percentile(&mut boot, 0.975))
}

/// The probability of improvement of `x` over `y` averaged over tasks (`x[t]`, `y[t]`: the runs of task `t`;
/// tasks where either has no run are left out) and its 95 % stratified bootstrap interval.
pub fn prob_improvement_ci(x: &[Vec<f64>], y: &[Vec<f64>], seed: u64) -> (f64, f64, f64) {
    let pairs: Vec<(&Vec<f64>, &Vec<f64>)> = x.iter().zip(y).filter(|(a, b)| !a.is_empty() && !b.is_empty()).collect();
    if pairs.is_empty() {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    let mean = |f: &mut dyn FnMut(&Vec<f64>, &Vec<f64>) -> f64| {
        pairs.iter().map(|(a, b)| f(a, b)).sum::<f64>() / pairs.len() as f64
    };
    let point = mean(&mut |a, b| prob_improvement(a, b));
    let mut rng = hacesak_env::make_rng(seed, hacesak_env::streams::BOOTSTRAP_IMPROVEMENT, 0);
    let mut boot: Vec<f64> = (0..RESAMPLES)
        .map(|_| mean(&mut |a, b| prob_improvement(&resample(a, &mut rng), &resample(b, &mut rng))))
        .collect();
    (point, percentile(&mut boot, 0.025), percentile(&mut boot, 0.975))
}

fn mean_std(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let var = if x.len() > 1 { x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1.0) } else { 0.0 };
    (m, var.sqrt())
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(23, 190, 207),
    RGBColor(44, 160, 44),
    RGBColor(188, 189, 34),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(127, 127, 127),
];

/// The label suffix of a surprise explorer's run under revision 2, the literal reading of §4.2.
pub const READING_2: &str = " (under reading 2)";

/// A run's variant as the report names it (`docs/reference/algorithm.md` §5): a run whose explorer is not surprise is
/// the same method under revisions 2 and 3 (they explore identically), so both pool under the variant's name;
/// a surprise explorer's run under revision 2 is `NAME (under reading 2)`; a run under revision 1 is
/// `NAME (rev 1)`.
///
/// A run whose exploration settings depart from its task's preset for that revision (the ablations of
/// [`exploration_departures`]) is labelled with them too, `NAME [key=value, …]`, so that an ablation is never
/// pooled with the variant it changes.
pub fn variant_label(cfg: &RunConfig) -> String {
    let surprise = cfg.hac.explorer == hacesak_hac::explore::ExplorerKind::Surprise;
    let mut label = match cfg.hac.exploration_revision {
        1 => format!("{} (rev 1)", cfg.variant),
        2 if surprise => format!("{}{READING_2}", cfg.variant),
        _ => cfg.variant.clone(),
    };
    let departures = exploration_departures(cfg);
    if !departures.is_empty() {
        let _ = write!(label, " [{}]", departures.join(", "));
    }
    label
}

/// The exploration settings in which `cfg` departs from the preset of its task, levels and revision, as
/// `key=value`: `hac.perturb_prob` and `hac.sync_fallback`, and for a surprise explorer every `hac.surprise.*`
/// setting (they change nothing for another explorer) — the settings that make a run of a variant a different
/// method (`docs/reference/algorithm.md` §3–4).
pub fn exploration_departures(cfg: &RunConfig) -> Vec<String> {
    fn text<T: serde::Serialize>(v: &T) -> String {
        toml::Value::try_from(v).map(|v| v.to_string().trim_matches('"').to_string()).unwrap_or_default()
    }
    // A run's configuration was resolved from these presets, so they apply (a registered task's that no longer
    // does gives no departures rather than a wrong list).
    let Ok((p, _)) = hacesak_runner::config::preset(&cfg.env.name, cfg.levels, cfg.hac.exploration_revision) else {
        return Vec::new();
    };
    let h = &cfg.hac;
    let mut out = Vec::new();
    if h.perturb_prob != p.perturb_prob {
        out.push(format!("perturb_prob={}", text(&h.perturb_prob)));
    }
    if h.sync_fallback != p.sync_fallback {
        out.push(format!("sync_fallback={}", text(&h.sync_fallback)));
    }
    if h.explorer == hacesak_hac::explore::ExplorerKind::Surprise {
        let table = |c: &hacesak_hac::config::SurpriseConfig| match toml::Value::try_from(c) {
            Ok(toml::Value::Table(t)) => t,
            _ => toml::Table::new(),
        };
        let (mine, preset) = (table(&h.surprise), table(&p.surprise));
        // In the struct's order (the file's), which reads as the keys are documented.
        for (k, v) in &mine {
            if preset.get(k) != Some(v) {
                out.push(format!("surprise.{k}={}", v.to_string().trim_matches('"')));
            }
        }
    }
    out
}

/// The success a run must reach for the report's "episodes to pass" ([`first_pass`]).
pub const PASS: f64 = 0.7;

/// The normalised area under a curve of `(x, success)` points (trapezoids between evaluations, divided by the
/// `x` spanned): the mean success over training, 1 for a run that succeeds from its first evaluation on. NaN
/// for fewer than two points.
pub fn curve_area(points: &[(f64, f64)]) -> f64 {
    let (Some(first), Some(last)) = (points.first(), points.last()) else { return f64::NAN };
    let span = last.0 - first.0;
    if points.len() < 2 || span <= 0.0 {
        return f64::NAN;
    }
    points.windows(2).map(|w| 0.5 * (w[0].1 + w[1].1) * (w[1].0 - w[0].0)).sum::<f64>() / span
}

/// The first `x` of a curve at which success reached `bar`; `None` if it never did.
pub fn first_pass(points: &[(f64, f64)], bar: f64) -> Option<f64> {
    points.iter().find(|p| p.1 >= bar).map(|p| p.0)
}

/// The report's three claims, each as the pairs "A beats B" that test it (the same explorer or the same
/// synchronization on both sides), and HAC's paper's (§5.1: 3 levels beat 2 on every task).
pub const CLAIMS: [(&str, &[(&str, &str)]); 4] = [
    (
        "synchronized beats independent exploration",
        &[("hac-e-snn", "hac-2l"), ("hac-e-son", "hac-e-on"), ("hac-e-sak", "hac-e-ak")],
    ),
    (
        "surprise beats Gaussian and OU",
        &[("hac-e-sak", "hac-e-snn"), ("hac-e-sak", "hac-e-son"), ("hac-e-ak", "hac-2l"), ("hac-e-ak", "hac-e-on")],
    ),
    (
        "2-level synchronized beats 3-level HAC",
        &[("hac-e-snn", "hac-3l"), ("hac-e-son", "hac-3l"), ("hac-e-sak", "hac-3l")],
    ),
    ("3 levels beat 2 (HAC's paper)", &[("hac-3l", "hac-2l")]),
];

fn colour(variant: &str) -> RGBColor {
    let known = ["hac-2l", "hac-3l", "hac-e-snn", "hac-e-son", "hac-e-sak", "hac-e-on", "hac-e-ak"];
    PALETTE[known.iter().position(|v| *v == variant).unwrap_or(7)]
}

/// A column of a metrics row.
type Metric = fn(&MetricsRow) -> f64;

/// One variant's curve: per-seed points and the mean ± std on a grid.
struct Curve {
    variant: String,
    seeds: Vec<Vec<(f64, f64)>>,
    band: Vec<(f64, f64, f64)>,
}

/// Curves of `metric` against episodes (`steps = false`) or environment steps.
fn curves(runs: &[&RunData], metric: Metric, steps: bool) -> Vec<Curve> {
    let mut by_variant: BTreeMap<&str, Vec<&RunData>> = BTreeMap::new();
    for r in runs {
        by_variant.entry(r.variant.as_str()).or_default().push(r);
    }
    let x_of = |row: &MetricsRow| if steps { row.env_steps as f64 } else { row.train_episodes as f64 };
    by_variant
        .into_iter()
        .map(|(variant, rs)| {
            let seeds: Vec<Vec<(f64, f64)>> =
                rs.iter().map(|r| r.rows.iter().map(|row| (x_of(row), metric(row))).collect()).collect();
            // The grid: the union of evaluation points, up to where every run got.
            let reach = seeds.iter().map(|s| s.last().map_or(0.0, |p| p.0)).fold(f64::INFINITY, f64::min);
            let mut grid: Vec<f64> = seeds.iter().flatten().map(|p| p.0).filter(|x| *x <= reach).collect();
            grid.sort_by(f64::total_cmp);
            grid.dedup();
            // Each seed's latest evaluation at or before x, by a cursor per seed that only moves forward (the
            // rows are in training order), so that the band costs rows + grid, not their product.
            let mut at = vec![0usize; seeds.len()];
            let band = grid
                .iter()
                .map(|&x| {
                    let vals: Vec<f64> = seeds
                        .iter()
                        .zip(at.iter_mut())
                        .filter_map(|(s, i)| {
                            while *i < s.len() && s[*i].0 <= x {
                                *i += 1;
                            }
                            i.checked_sub(1).map(|j| s[j].1)
                        })
                        .filter(|v| v.is_finite())
                        .collect();
                    let (m, sd) = if vals.is_empty() { (f64::NAN, 0.0) } else { mean_std(&vals) };
                    (x, m, sd)
                })
                .filter(|p| p.1.is_finite())
                .collect();
            Curve { variant: variant.to_string(), seeds, band }
        })
        .collect()
}

fn draw<DB: DrawingBackend>(
    area: DrawingArea<DB, Shift>,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    curves: &[Curve],
    (baselines, references): (&[&Baseline], &[&Reference]),
) -> Result<(), String> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    area.fill(&WHITE).map_err(err)?;
    let xmax = curves
        .iter()
        .flat_map(|c| c.seeds.iter().flatten())
        .map(|p| p.0)
        .chain(references.iter().flat_map(|r| r.points.iter().map(|p| p.0)))
        .fold(1.0f64, f64::max);
    let mut chart = ChartBuilder::on(&area)
        .caption(title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(0.0..xmax, 0.0..1.0)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(xlabel)
        .y_desc(ylabel)
        .x_labels(6)
        .y_labels(6)
        .x_label_formatter(&|x| if xmax >= 1e5 { format!("{:.1}M", x / 1e6) } else { format!("{x:.0}") })
        .draw()
        .map_err(err)?;
    for c in curves {
        let col = colour(&c.variant);
        for s in &c.seeds {
            chart.draw_series(LineSeries::new(s.iter().copied(), col.mix(0.35).stroke_width(1))).map_err(err)?;
        }
        if c.band.len() > 1 {
            let mut poly: Vec<(f64, f64)> = c.band.iter().map(|p| (p.0, (p.1 + p.2).min(1.0))).collect();
            poly.extend(c.band.iter().rev().map(|p| (p.0, (p.1 - p.2).max(0.0))));
            chart.draw_series(std::iter::once(Polygon::new(poly, col.mix(0.18)))).map_err(err)?;
        }
        chart
            .draw_series(LineSeries::new(c.band.iter().map(|p| (p.0, p.1)), col.stroke_width(2)))
            .map_err(err)?
            .label(format!("{} ({} seeds)", c.variant, c.seeds.len()))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], col.stroke_width(2)));
    }
    for (k, r) in references.iter().enumerate() {
        let col = BLACK.mix(0.85 - 0.4 * (k % 2) as f64);
        let line = DashedLineSeries::new(r.points.iter().copied(), 3, 3, col.stroke_width(2));
        chart.draw_series(line).map_err(err)?.label(format!("{} (reference)", r.name)).legend(move |(x, y)| {
            PathElement::new(vec![(x, y), (x + 3, y), (x + 6, y), (x + 9, y), (x + 16, y)], col.stroke_width(2))
        });
        chart.draw_series(r.points.iter().map(|&p| Circle::new(p, 2, col.filled()))).map_err(err)?;
    }
    for (k, b) in baselines.iter().enumerate() {
        let col = BLACK.mix(0.35 + 0.5 * (k % 2) as f64);
        let line = DashedLineSeries::new([(0.0, b.success), (xmax, b.success)], 6, 4, col.stroke_width(2));
        chart.draw_series(line).map_err(err)?.label(format!("{} (baseline, {:.2})", b.name, b.success)).legend(
            move |(x, y)| PathElement::new(vec![(x, y), (x + 6, y), (x + 10, y), (x + 16, y)], col.stroke_width(2)),
        );
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(err)?;
    area.present().map_err(err)
}

/// Registers a system sans-serif font for the PNG plots (DejaVu Sans or Liberation Sans, as Debian installs
/// them); false when none is found (the PNGs are then skipped; the SVGs name the font and need none).
pub(crate) fn font_ready() -> bool {
    static READY: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *READY.get_or_init(|| {
        let candidates = [
            "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
            "/usr/share/fonts/TTF/DejaVuSans.ttf",
            "/usr/share/fonts/dejavu/DejaVuSans.ttf",
            "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
        ];
        for c in candidates {
            if let Ok(bytes) = std::fs::read(c) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        false
    })
}

/// What a report wrote.
#[derive(Debug, Clone)]
pub struct ReportSummary {
    /// Runs found.
    pub runs: usize,
    /// The tasks of the runs found, sorted, each once.
    pub tasks: Vec<String>,
    /// Files written.
    pub files: Vec<PathBuf>,
    /// Whether PNGs were skipped for want of a font.
    pub png_skipped: bool,
}

fn fmt_ci(v: (f64, f64, f64)) -> String {
    if v.0.is_nan() { "–".into() } else { format!("{:.2} [{:.2}, {:.2}]", v.0, v.1, v.2) }
}

/// The report's folder when none is given: `root/report`, or, when `root` is itself a run folder (which a
/// reader never writes into), `NAME-report` in the current folder.
pub fn default_out(root: &Path) -> PathBuf {
    if root.join("config.toml").is_file() {
        let name = root.canonicalize().ok().and_then(|d| d.file_name().map(|n| n.to_string_lossy().into_owned()));
        PathBuf::from(format!("{}-report", name.unwrap_or_else(|| "run".into())))
    } else {
        root.join("report")
    }
}

/// Whether `name` is a file the report writes (`report.md`, `evaluations.csv`, its pictures).
fn report_file(name: &str) -> bool {
    name == "report.md" || name == "evaluations.csv" || name.ends_with(".svg") || name.ends_with(".png")
}

/// Takes `out` as the report's folder: new, empty, or holding nothing but a report's files and marked as one
/// (or, written by a build before the marker, with a `report.md` of the report's own heading), so that a
/// report never replaces a file of the user's.
fn claim_report_dir(out: &Path) -> Result<(), ReportError> {
    let older_report = |dir: &Path| {
        let mut head = String::new();
        std::fs::File::open(dir.join("report.md"))
            .and_then(|f| std::io::Read::read_to_string(&mut std::io::Read::take(f, 64), &mut head))
            .is_ok()
            && head.starts_with("# Report: ")
    };
    hacesak_runner::files::claim_output_dir_by(out, &report_file, &older_report)
        .map_err(|e| ReportError::Io(format!("{e} (report --out)")))
}

/// Aggregates the runs under `root` into `out` (default `root/report`).
pub fn report(root: &Path, out: Option<&Path>) -> Result<ReportSummary, ReportError> {
    report_with(root, out, &Overlays::default())
}

/// [`report`] with `overlays` drawn on the plots of their tasks and listed in `report.md`: the baselines on the
/// plots of the task's own success, the reference curves on those of their measure against episodes.
pub fn report_with(root: &Path, out: Option<&Path>, overlays: &Overlays) -> Result<ReportSummary, ReportError> {
    let baselines = &overlays.baselines[..];
    let (runs, skipped) = collect_all(root)?;
    let out = out.map(Path::to_path_buf).unwrap_or_else(|| default_out(root));
    claim_report_dir(&out)?;
    let io = |e: hacesak_runner::files::FileError| ReportError::Io(e.to_string());
    let mut files = Vec::new();

    // Every evaluation row.
    files.push(write_evaluations(&runs, &out)?);

    let tasks: Vec<String> = {
        let mut t: Vec<String> = runs.iter().map(|r| r.env.clone()).collect();
        t.sort();
        t.dedup();
        t
    };
    let png = font_ready();
    let metrics = report_metrics();
    // The task's own success is shown only for tasks that have one (the traffic tasks, whose runs report a
    // finite task measure); elsewhere it repeats success_hac.
    let own: Vec<&String> = tasks
        .iter()
        .filter(|t| runs.iter().any(|r| &r.env == *t && r.rows.iter().any(|row| row.eval.task_measure.is_finite())))
        .collect();
    let applies = |name: &str, task: &String| name != SUCCESS_TASK.name || own.contains(&task);
    draw_curves(&runs, &tasks, &applies, overlays, &out, png, &mut files)?;

    // The adversarial game over training: per task and label of revision 3's surprise explorer, its run of
    // the lowest seed.
    let game_pictures = draw_games(&runs, &tasks, &out, png, &mut files)?;

    // Final success of finished runs, per task and variant.
    let variants: Vec<String> = {
        let mut v: Vec<String> = runs.iter().map(|r| r.variant.clone()).collect();
        v.sort();
        v.dedup();
        v
    };
    let mut md = String::new();
    overview(&mut md, root, &runs, &skipped, &tasks, variants.len());
    solved_and_baselines(&mut md, &runs, &own, &variants, baselines);
    reference_table(&mut md, &tasks, &applies, &overlays.references);
    final_tables(&mut md, &runs, &tasks, &applies, &variants);
    health::section(&mut md, &runs);
    speed_and_claims(&mut md, &runs, &tasks);
    game(&mut md, &runs, &tasks);
    for (task, variant, seed, path) in &game_pictures {
        let file = path.file_name().map(|f| f.to_string_lossy().to_string()).unwrap_or_default();
        let _ = writeln!(md, "{task}, {variant}, seed {seed}, over training:\n\n![]({file})\n");
    }
    let _ = writeln!(md, "## Plots\n");
    for t in &tasks {
        for (name, _, _) in metrics.iter().filter(|m| applies(m.0, t)) {
            let _ = writeln!(md, "![]({t}-{name}-episodes.svg) ![]({t}-{name}-steps.svg)\n");
        }
    }
    let p = out.join("report.md");
    write_atomic(&p, md.as_bytes()).map_err(io)?;
    files.push(p);
    Ok(ReportSummary { runs: runs.len(), tasks, files, png_skipped: !png })
}

/// The report's three success measures: column name, axis label and getter.
fn report_metrics() -> [(&'static str, &'static str, Metric); 3] {
    [
        (SUCCESS_HAC.name, "success (HAC: end goal reached)", SUCCESS_HAC.get),
        (SUCCESS_FINAL_L2.name, "success (final L2 ≤ 0.5)", SUCCESS_FINAL_L2.get),
        (SUCCESS_TASK.name, "success (the task's own: reward threshold)", SUCCESS_TASK.get),
    ]
}

/// The final values of `metric` of the finished runs of `task` and `variant`.
fn finals(runs: &[RunData], task: &str, variant: &str, metric: Metric) -> Vec<f64> {
    runs.iter()
        .filter(|r| r.env == task && r.variant == variant && r.finished)
        .filter_map(|r| r.rows.last().map(metric))
        .collect()
}

/// Writes every evaluation row of `runs` to `out/evaluations.csv`; returns its path.
fn write_evaluations(runs: &[RunData], out: &Path) -> Result<PathBuf, ReportError> {
    let io = |e: hacesak_runner::files::FileError| ReportError::Io(e.to_string());
    let mut csv = String::from("env,variant,seed,finished");
    for c in &RUN_COLUMNS {
        csv.push(',');
        csv.push_str(c.name);
    }
    csv.push('\n');
    for r in runs {
        for row in &r.rows {
            let _ = writeln!(csv, "{},{},{},{},{}", r.env, r.variant, r.seed, r.finished, row.csv_run_fields());
        }
    }
    let p = out.join("evaluations.csv");
    write_atomic(&p, csv.as_bytes()).map_err(io)?;
    Ok(p)
}

/// Draws the curves of each success measure that `applies` to a task, against episodes and against steps,
/// as SVG (and PNG when `png`) into `out`, the baselines of `overlays` on the task's own success and its
/// reference curves on their measure against episodes; adds the files to `files`.
fn draw_curves(
    runs: &[RunData],
    tasks: &[String],
    applies: &dyn Fn(&str, &String) -> bool,
    overlays: &Overlays,
    out: &Path,
    png: bool,
    files: &mut Vec<PathBuf>,
) -> Result<(), ReportError> {
    let metrics = report_metrics();
    for task in tasks {
        let task_runs: Vec<&RunData> = runs.iter().filter(|r| &r.env == task).collect();
        for (name, label, metric) in metrics {
            if !applies(name, task) {
                continue;
            }
            for steps in [false, true] {
                let c = curves(&task_runs, metric, steps);
                let axis = if steps { "steps" } else { "episodes" };
                let xlabel = if steps { "training environment steps" } else { "training episodes" };
                let title = format!("{task}: greedy {name}, mean ± 1 std over seeds");
                let stem = out.join(format!("{task}-{name}-{axis}"));
                let svg_path = stem.with_extension("svg");
                let lines: Vec<&Baseline> = if name == SUCCESS_TASK.name {
                    overlays.baselines.iter().filter(|b| &b.env == task).collect()
                } else {
                    Vec::new()
                };
                let refs: Vec<&Reference> = if steps {
                    Vec::new()
                } else {
                    overlays.references.iter().filter(|r| &r.env == task && r.measure == name).collect()
                };
                let refs = (&lines[..], &refs[..]);
                {
                    let area = SVGBackend::new(&svg_path, (760, 460)).into_drawing_area();
                    draw(area, &title, xlabel, label, &c, refs).map_err(ReportError::Io)?;
                }
                files.push(svg_path);
                if png {
                    let png_path = stem.with_extension("png");
                    {
                        let area = BitMapBackend::new(&png_path, (760, 460)).into_drawing_area();
                        draw(area, &title, xlabel, label, &c, refs).map_err(ReportError::Io)?;
                    }
                    files.push(png_path);
                }
            }
        }
    }
    Ok(())
}

/// Draws the adversarial game over training, per task and label of revision 3's surprise explorer, of its run
/// of the lowest seed, as SVG (and PNG when `png`) into `out`; adds the files to `files` and returns each
/// picture's task, label, seed and SVG path.
fn draw_games(
    runs: &[RunData],
    tasks: &[String],
    out: &Path,
    png: bool,
    files: &mut Vec<PathBuf>,
) -> Result<Vec<(String, String, u64, PathBuf)>, ReportError> {
    let mut game_pictures = Vec::new();
    for task in tasks {
        let mut shown: Vec<&str> = Vec::new();
        let mut task_runs: Vec<&RunData> = runs.iter().filter(|r| &r.env == task && is_game_run(r)).collect();
        task_runs.sort_by_key(|r| r.seed);
        for r in task_runs {
            if shown.contains(&r.variant.as_str()) {
                continue;
            }
            shown.push(&r.variant);
            let name: String =
                r.variant.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' { c } else { '_' }).collect();
            let stem = out.join(format!("{task}-{name}-game"));
            let k = r.rows.first().map_or(0, |x| x.levels.len()).max(1);
            let size = (1000, 300 * k as u32);
            let svg_path = stem.with_extension("svg");
            {
                let area = SVGBackend::new(&svg_path, size).into_drawing_area();
                draw_game(area, r).map_err(ReportError::Io)?;
            }
            files.push(svg_path.clone());
            if png {
                let png_path = stem.with_extension("png");
                {
                    let area = BitMapBackend::new(&png_path, size).into_drawing_area();
                    draw_game(area, r).map_err(ReportError::Io)?;
                }
                files.push(png_path);
            }
            game_pictures.push((task.clone(), r.variant.clone(), r.seed, svg_path));
        }
    }
    Ok(game_pictures)
}

/// The report's heading and first paragraphs: what was counted, the runs left out, the training time spent
/// and the (task, variant, seed) found in several folders.
fn overview(md: &mut String, root: &Path, runs: &[RunData], skipped: &[String], tasks: &[String], variants: usize) {
    let _ = writeln!(md, "# Report: {}\n", root.display());
    let unfinished = runs.iter().filter(|r| !r.finished).count();
    let _ = writeln!(
        md,
        "Runs: {} ({} unfinished: in the curves, not in the tables); tasks: {}; variants: {}. Final success is the last \
         greedy evaluation of each finished run. IQM: interquartile mean over runs, with a 95 % stratified \
         bootstrap interval ({RESAMPLES} resamples); P(sak > X): probability that a HAC-E-SAK run beats a run of \
         X on the same task (ties count ½), with its bootstrap interval.\n",
        runs.len(),
        unfinished,
        tasks.len(),
        variants
    );
    if !skipped.is_empty() {
        let _ = writeln!(
            md,
            "**Left out** ({}: their results do not read, so they are in no table or curve):\n",
            skipped.len()
        );
        for s in skipped {
            let _ = writeln!(md, "- {s}");
        }
        md.push('\n');
    }
    // The compute spent: each run's training clock at its last evaluation (evaluations excluded).
    let hours = |t: Option<&String>| {
        runs.iter()
            .filter(|r| t.is_none_or(|t| &r.env == t))
            .filter_map(|r| r.rows.last())
            .map(|x| x.wall_s)
            .sum::<f64>()
            / 3600.0
    };
    let per_task: Vec<String> = tasks.iter().map(|t| format!("{t} {:.2} h", hours(Some(t)))).collect();
    let _ = writeln!(
        md,
        "Training time spent (each run's training clock at its last evaluation; evaluations not counted): {:.2} h ({}).\n",
        hours(None),
        per_task.join(", ")
    );
    // Several folders for one (task, variant, seed) are all counted; say so, since it is rarely meant.
    let mut seen: BTreeMap<(&str, &str, u64), Vec<String>> = BTreeMap::new();
    for r in runs {
        seen.entry((r.env.as_str(), r.variant.as_str(), r.seed)).or_default().push(r.dir.display().to_string());
    }
    for ((t, v, sd), dirs) in seen.iter().filter(|(_, d)| d.len() > 1) {
        let line = format!("{t} / {v} / seed {sd} has {} run folders, all counted: {}", dirs.len(), dirs.join(", "));
        eprintln!("report: {line}");
        let _ = writeln!(md, "Note: {line}.\n");
    }
}

/// The seeds solved per variant on tasks with a success of their own (`own`), and the `baselines` drawn on
/// their plots.
fn solved_and_baselines(
    md: &mut String,
    runs: &[RunData],
    own: &[&String],
    variants: &[String],
    baselines: &[Baseline],
) {
    // Tasks with a success of their own: how many seeds end solved (issue 17's rule), and the baselines.
    if !own.is_empty() {
        let _ = writeln!(md, "## Seeds solved (final {} ≥ {SOLVED})\n", SUCCESS_TASK.name);
        let _ = writeln!(md, "| task | variant | solved / finished runs |\n|---|---|---:|");
        for t in own {
            for v in variants {
                let f = finals(runs, t, v, SUCCESS_TASK.get);
                if !f.is_empty() {
                    let solved = f.iter().filter(|x| **x >= SOLVED).count();
                    let _ = writeln!(md, "| {t} | {v} | {solved} / {} |", f.len());
                }
            }
        }
        md.push('\n');
    }
    // Only where they are drawn: tasks of these runs with a success of their own.
    let shown: Vec<&Baseline> = baselines.iter().filter(|b| own.contains(&&b.env)).collect();
    if !shown.is_empty() {
        let _ = writeln!(md, "## Baselines (dashed lines on the {} plots)\n", SUCCESS_TASK.name);
        let _ = writeln!(md, "| task | baseline | {} |\n|---|---|---:|", SUCCESS_TASK.name);
        for b in &shown {
            let _ = writeln!(md, "| {} | {} | {:.2} |", b.env, b.name, b.success);
        }
        md.push('\n');
    }
}

/// The reference curves drawn on these tasks' plots: each one's points and last value.
fn reference_table(md: &mut String, tasks: &[String], applies: &dyn Fn(&str, &String) -> bool, refs: &[Reference]) {
    let shown: Vec<&Reference> =
        refs.iter().filter(|r| tasks.contains(&r.env) && applies(&r.measure, &r.env)).collect();
    if shown.is_empty() {
        return;
    }
    let _ = writeln!(md, "## Reference curves (dashed, with dots, on the plots against episodes)\n");
    let _ =
        writeln!(md, "| task | measure | reference | points | episodes | last value |\n|---|---|---|---:|---:|---:|");
    for r in shown {
        let (first, last) = (r.points.first().map_or(0.0, |p| p.0), r.points.last().copied().unwrap_or_default());
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {first:.0}–{:.0} | {:.2} |",
            r.env,
            r.measure,
            r.name,
            r.points.len(),
            last.0,
            last.1
        );
    }
    md.push('\n');
}

/// The tables of final success, per success measure that `applies`: per task and variant, and over the
/// tasks every variant finished, with the probability of improvement of HAC-E-SAK where it ran.
fn final_tables(
    md: &mut String,
    runs: &[RunData],
    tasks: &[String],
    applies: &dyn Fn(&str, &String) -> bool,
    variants: &[String],
) {
    let metrics = report_metrics();
    let has_ref = variants.iter().any(|v| v == REFERENCE);
    for (name, _, metric) in metrics {
        let tasks: Vec<String> = tasks.iter().filter(|t| applies(name, t)).cloned().collect();
        if tasks.is_empty() {
            continue;
        }
        let _ = writeln!(md, "## Final {name}\n");
        let mut header = String::from("| task | variant | runs | mean ± std | IQM [95 % CI] |");
        let mut rule = String::from("|---|---|---:|---:|---:|");
        if has_ref {
            header.push_str(" P(sak > X) [95 % CI] |");
            rule.push_str("---:|");
        }
        let _ = writeln!(md, "{header}\n{rule}");
        let mut rows_for = |label: &str, task_list: &[String]| {
            for v in variants {
                let per_task: Vec<Vec<f64>> = task_list.iter().map(|t| finals(runs, t, v, metric)).collect();
                let n: usize = per_task.iter().map(Vec::len).sum();
                if n == 0 {
                    continue;
                }
                let all: Vec<f64> = per_task.iter().flatten().copied().collect();
                let (m, sd) = mean_std(&all);
                let mut line = format!("| {label} | {v} | {n} | {m:.2} ± {sd:.2} | {} |", fmt_ci(iqm_ci(&per_task, 0)));
                if has_ref {
                    let sak: Vec<Vec<f64>> = task_list.iter().map(|t| finals(runs, t, REFERENCE, metric)).collect();
                    let cell = if v == REFERENCE {
                        "–".to_string()
                    } else {
                        fmt_ci(prob_improvement_ci(&sak, &per_task, 0))
                    };
                    let _ = write!(line, " {cell} |");
                }
                let _ = writeln!(md, "{line}");
            }
        };
        for t in &tasks {
            rows_for(t, std::slice::from_ref(t));
        }
        // Aggregates only over the tasks every variant has finished runs on, so that each row averages the same
        // tasks.
        let common: Vec<String> =
            tasks.iter().filter(|t| variants.iter().all(|v| !finals(runs, t, v, metric).is_empty())).cloned().collect();
        if common.len() > 1 {
            rows_for(&format!("all of {}", common.join(", ")), &common);
        }
        let _ = writeln!(md);
    }
}

/// Whether a run's metrics hold revision 3's surprise explorer's columns (its entropy is measured, never 0 for
/// a run that trained at all).
fn is_game_run(r: &RunData) -> bool {
    r.rows.iter().any(|x| x.levels.iter().any(|l| l.shaped[4].is_finite() && l.shaped[4] != 0.0))
}

/// One run's adversarial game over training, one row of two panels per level: on a log scale, Clark's held-out
/// error and the realised surprise of the rows Lewis's explorer chose and of the others; on a linear one, the
/// disagreement ratio (Lewis's proposals over the Gaussian ones) and the entropy of the shaping.
fn draw_game<DB: DrawingBackend>(area: DrawingArea<DB, Shift>, run: &RunData) -> Result<(), String> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    area.fill(&WHITE).map_err(err)?;
    let k = run.rows.first().map_or(0, |x| x.levels.len());
    let xmax = run.rows.iter().map(|r| r.train_episodes as f64).fold(1.0, f64::max);
    let rows = area.split_evenly((k.max(1), 2));
    let left: [(&str, Get, RGBColor); 3] = [
        ("Clark's held-out error", |l| l.surprise[1], PALETTE[0]),
        ("realised surprise, Lewis's rows", |l| l.shaped[2], PALETTE[4]),
        ("realised surprise, other rows", |l| l.shaped[3], PALETTE[7]),
    ];
    let right: [(&str, Get, RGBColor); 2] = [
        ("disagreement ratio, Lewis / Gaussian", |l| l.shaped[1], PALETTE[6]),
        ("entropy of the shaping", |l| l.shaped[4], PALETTE[2]),
    ];
    for level in 0..k {
        let series = |get: Get| -> Vec<(f64, f64)> {
            run.rows
                .iter()
                .filter_map(|r| r.levels.get(level).map(|l| (r.train_episodes as f64, get(l))))
                .filter(|p| p.1.is_finite())
                .collect()
        };
        let title = format!("{} seed {}, level {level}", run.variant, run.seed);
        game_errors(&rows[2 * level], &title, xmax, &series, &left)?;
        game_shaping(&rows[2 * level + 1], &title, xmax, &series, &right)?;
    }
    area.present().map_err(err)
}

/// A level's value in a metrics row, for [`draw_game`].
type Get = fn(&LevelRow) -> f64;

/// [`draw_game`]'s left panel of a level titled `title`, on a log scale: each of `left`'s values, drawn
/// from `series`, over `0..xmax` training episodes.
fn game_errors<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    xmax: f64,
    series: &dyn Fn(Get) -> Vec<(f64, f64)>,
    left: &[(&str, Get, RGBColor); 3],
) -> Result<(), String> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let pos: Vec<f64> = left.iter().flat_map(|(_, g, _)| series(*g)).map(|p| p.1).filter(|v| *v > 0.0).collect();
    let (lo, hi) = pos.iter().fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(*v), b.max(*v)));
    let (lo, hi) = if pos.is_empty() { (1e-3, 1.0) } else { (lo * 0.8, hi * 1.25) };
    let mut chart = ChartBuilder::on(area)
        .caption(format!("{title}: errors (log scale)"), ("sans-serif", 15))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..xmax, (lo..hi).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("training episodes")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_labels(5)
        .draw()
        .map_err(err)?;
    for &(name, get, col) in left {
        let pts: Vec<(f64, f64)> = series(get).into_iter().filter(|p| p.1 > 0.0).collect();
        chart
            .draw_series(LineSeries::new(pts, col.stroke_width(2)))
            .map_err(err)?
            .label(name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], col.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(err)?;
    Ok(())
}

/// [`draw_game`]'s right panel of a level titled `title`, on a linear scale: each of `right`'s values, drawn
/// from `series`, over `0..xmax` training episodes, with the line at 1.
fn game_shaping<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    xmax: f64,
    series: &dyn Fn(Get) -> Vec<(f64, f64)>,
    right: &[(&str, Get, RGBColor); 2],
) -> Result<(), String> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let top = right.iter().flat_map(|(_, g, _)| series(*g)).map(|p| p.1).fold(1.2f64, f64::max);
    let mut chart = ChartBuilder::on(area)
        .caption(format!("{title}: the shaping"), ("sans-serif", 15))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(40)
        .build_cartesian_2d(0.0..xmax, 0.0..top)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("training episodes")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_labels(5)
        .draw()
        .map_err(err)?;
    for &(name, get, col) in right {
        chart
            .draw_series(LineSeries::new(series(get), col.stroke_width(2)))
            .map_err(err)?
            .label(name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], col.stroke_width(2)));
    }
    chart
        .draw_series(DashedLineSeries::new([(0.0, 1.0), (xmax, 1.0)], 5, 4, BLACK.mix(0.4).stroke_width(1)))
        .map_err(err)?;
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .position(SeriesLabelPosition::LowerRight)
        .draw()
        .map_err(err)?;
    Ok(())
}

/// The adversarial game of revision 3's surprise explorer (`docs/reference/algorithm.md` §4.1), per task, variant and
/// level, from the explorer's metrics columns: over the first and the last third of each run's evaluations
/// (means over the rows, then over the runs), Clark's held-out error, the ratio of the disagreement at Lewis's
/// proposals to the Gaussian proposals' of the same states and `ε`, the realised surprise of the rows the
/// explorer chose and of the others, and the entropy of `softmax(z)` over `ln d` (1: unshaped).
fn game(md: &mut String, runs: &[RunData], tasks: &[String]) {
    let mut rows = String::new();
    let mut labels: Vec<&str> = runs.iter().map(|r| r.variant.as_str()).collect();
    labels.sort_unstable();
    labels.dedup();
    for t in tasks {
        for label in &labels {
            let group: Vec<&RunData> = runs
                .iter()
                .filter(|r| {
                    &r.env == t
                        && r.variant == *label
                        && r.rows.iter().any(|x| x.levels.iter().any(|l| l.shaped[4].is_finite() && l.shaped[4] != 0.0))
                })
                .collect();
            let Some(k) = group.first().map(|r| r.rows.first().map_or(0, |x| x.levels.len())) else { continue };
            for level in 0..k {
                // Per run, the means of a column over its first and last third of rows (finite values only).
                let thirds = |get: &dyn Fn(&LevelRow) -> f64| -> (f64, f64) {
                    let (mut early, mut late) = (Vec::new(), Vec::new());
                    for r in &group {
                        let v: Vec<f64> = r
                            .rows
                            .iter()
                            .filter_map(|x| x.levels.get(level))
                            .map(get)
                            .filter(|v| v.is_finite())
                            .collect();
                        let third = v.len().div_ceil(3).max(1);
                        if v.len() >= 2 {
                            early.push(v[..third].iter().sum::<f64>() / third as f64);
                            late.push(v[v.len() - third..].iter().sum::<f64>() / third as f64);
                        }
                    }
                    (mean_std(&early).0, mean_std(&late).0)
                };
                let cell = |(a, b): (f64, f64), d: usize| format!("{a:.d$} → {b:.d$}");
                let _ = writeln!(
                    rows,
                    "| {t} | {label} | {level} | {} | {} | {} | {} | {} | {} |",
                    group.len(),
                    cell(thirds(&|l| l.surprise[1]), 3),
                    cell(thirds(&|l| l.shaped[1]), 3),
                    cell(thirds(&|l| l.shaped[2]), 3),
                    cell(thirds(&|l| l.shaped[3]), 3),
                    cell(thirds(&|l| l.shaped[4]), 2),
                );
            }
        }
    }
    if !rows.is_empty() {
        let _ = writeln!(
            md,
            "## The adversarial game (revision 3's surprise explorer)\n\nPer level, the mean over runs of each \
             run's mean over its first third of evaluations → its last third (normalised units): Clark's error on \
             held-out executed rows; the disagreement at Lewis's proposals over the Gaussian proposals' of the same \
             states and ε (> 1: Lewis finds where the ensemble disagrees); the realised surprise (the ensemble \
             mean's error when a row is recorded) of the rows Lewis's explorer chose and of the others (uniform, \
             greedy fallback, tested); the entropy of softmax(z) over ln d (1: the Gaussian explorer's even \
             noise, 0: all of it on one axis). \"Gradually becomes predictable\" reads as the realised surprise \
             of Lewis's rows falling.\n\n\
             | task | variant | level | runs | Clark held-out | disagreement ratio | surprise, Lewis's rows | surprise, other rows | entropy |\n\
             |---|---|---:|---:|---:|---:|---:|---:|---:|\n{rows}"
        );
    }
}

/// A finished run's scores on its success measure ([`judged_success`]): final success, the area under its curve
/// against episodes ([`curve_area`]), and the episodes and environment steps at which it first reached [`PASS`].
struct Scores {
    seed: u64,
    last: f64,
    area: f64,
    pass_episodes: Option<f64>,
    pass_steps: Option<f64>,
}

impl Scores {
    fn of(r: &RunData) -> Option<Scores> {
        if !r.finished || r.rows.is_empty() {
            return None;
        }
        let get = judged_success(r);
        let by_episodes: Vec<(f64, f64)> = r.rows.iter().map(|x| (x.train_episodes as f64, get(x))).collect();
        let by_steps: Vec<(f64, f64)> = r.rows.iter().map(|x| (x.env_steps as f64, get(x))).collect();
        Some(Scores {
            seed: r.seed,
            last: r.rows.last().map_or(f64::NAN, get),
            area: curve_area(&by_episodes),
            pass_episodes: first_pass(&by_episodes, PASS),
            pass_steps: first_pass(&by_steps, PASS),
        })
    }
}

/// The success a run is judged on in the learning-speed, claims and ablation tables: the task's own success
/// (`success_task`, the report's reward threshold) where the task has one (its runs record a finite task
/// measure: the traffic tasks, whose episodes run their whole horizon, so that reaching the end goal at some
/// step says little), else `success_hac`.
fn judged_success(r: &RunData) -> fn(&MetricsRow) -> f64 {
    if r.rows.iter().any(|x| x.eval.task_measure.is_finite()) {
        |x| x.eval.success_task
    } else {
        |x| x.eval.success_hac
    }
}

/// Finished runs' scores by (task, variant label).
type Groups = BTreeMap<(String, String), Vec<Scores>>;

/// The median of values where `None` (never) counts as larger than any; `None` when the median is never.
fn median_pass(x: &[Option<f64>]) -> Option<f64> {
    let mut v: Vec<f64> = x.iter().map(|p| p.unwrap_or(f64::INFINITY)).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let m = if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) };
    m.is_finite().then_some(m)
}

fn fmt_count(x: Option<f64>) -> String {
    match x {
        None => "never".into(),
        Some(v) if v >= 1e4 => format!("{:.0}k", v / 1e3),
        Some(v) => format!("{v:.0}"),
    }
}

/// `>` when the 95 % interval of P(A > B) lies above ½, `<` when below, `=` when it contains ½.
fn mark(ci: (f64, f64, f64)) -> &'static str {
    if ci.0.is_nan() {
        "?"
    } else if ci.1 > 0.5 {
        ">"
    } else if ci.2 < 0.5 {
        "<"
    } else {
        "="
    }
}

/// Three comparisons of run groups `a` against `b` (each: per task, the runs' scores): P(A > B) on final
/// success, on the area under the curve, and on reaching [`PASS`] earlier (runs that never do tie with each
/// other and lose to any that does), each with its stratified bootstrap interval.
fn compare(a: &[Vec<&Scores>], b: &[Vec<&Scores>]) -> [(f64, f64, f64); 3] {
    let pick = |g: &[Vec<&Scores>], f: &dyn Fn(&Scores) -> f64| -> Vec<Vec<f64>> {
        g.iter().map(|t| t.iter().map(|s| f(s)).collect()).collect()
    };
    let last = |s: &Scores| s.last;
    let area = |s: &Scores| s.area;
    let early = |s: &Scores| -s.pass_episodes.unwrap_or(f64::INFINITY);
    [
        prob_improvement_ci(&pick(a, &last), &pick(b, &last), 0),
        prob_improvement_ci(&pick(a, &area), &pick(b, &area), 0),
        prob_improvement_ci(&pick(a, &early), &pick(b, &early), 0),
    ]
}

/// A claim's verdict over its pairs, from each pair's three readings ([`mark`]): it *holds* when some pair shows
/// A better on some measure and no pair shows B better on any; it is *contradicted* when B is better on some
/// measure in more than half of the pairs; otherwise it is *not supported*. Returns the verdict and the counts
/// of pairs with A better somewhere and with B better somewhere.
pub fn verdict(pairs: &[[&str; 3]]) -> (&'static str, usize, usize) {
    let a_better = pairs.iter().filter(|m| m.contains(&">")).count();
    let b_better = pairs.iter().filter(|m| m.contains(&"<")).count();
    let v = if 2 * b_better > pairs.len() {
        "contradicted"
    } else if a_better > 0 && b_better == 0 {
        "holds"
    } else {
        "not supported"
    };
    (v, a_better, b_better)
}

/// The three comparisons' cells and their reading, `P final | P area | P first | marks`.
fn comparison_cells(c: &[(f64, f64, f64); 3]) -> String {
    format!("{} | {} | {} | {} {} {}", fmt_ci(c[0]), fmt_ci(c[1]), fmt_ci(c[2]), mark(c[0]), mark(c[1]), mark(c[2]))
}

/// The report's sections on learning speed, the claims and the ablations (finished runs, each judged on
/// [`judged_success`]).
fn speed_and_claims(md: &mut String, runs: &[RunData], tasks: &[String]) {
    let mut groups: Groups = BTreeMap::new();
    for r in runs {
        if let Some(s) = Scores::of(r) {
            groups.entry((r.env.clone(), r.variant.clone())).or_default().push(s);
        }
    }
    if groups.is_empty() {
        return;
    }
    for g in groups.values_mut() {
        g.sort_by_key(|s| s.seed);
    }
    learning_speed(md, &groups);
    let labels: Vec<&str> = {
        let mut v: Vec<&str> = groups.keys().map(|k| k.1.as_str()).collect();
        v.sort();
        v.dedup();
        v
    };
    claims(md, &groups, &labels, tasks);
    ablations(md, &groups, &labels, tasks);
}

/// The scores of `groups` of the runs labelled `label` on each task of `ts`.
fn by_task<'g>(groups: &'g Groups, label: &str, ts: &[&str]) -> Vec<Vec<&'g Scores>> {
    ts.iter()
        .map(|t| groups.get(&(t.to_string(), label.to_string())).map(|g| g.iter().collect()).unwrap_or_default())
        .collect()
}

/// The learning-speed table: per task and label of `groups`, then per label over all its tasks.
fn learning_speed(md: &mut String, groups: &Groups) {
    let _ = writeln!(
        md,
        "## Learning speed (success_hac; on the traffic tasks their own success)\n\nFinished runs, judged here and in \
         the claims and ablation tables on success_hac, except on tasks with a success of their own (the traffic \
         tasks, whose episodes run their whole horizon): there on that success (success_task). \
         Area: the area under a run's curve of greedy success \
         against training episodes, divided by the episodes (its mean success over training; higher is faster). \
         Episodes to {PASS}: the first evaluation at which a run's greedy success reached {PASS}, by seed \
         (`never`: not within its budget); medians count `never` as the largest.\n"
    );
    let _ = writeln!(
        md,
        "| task | variant | runs | final IQM [95 % CI] | area IQM [95 % CI] | reached {PASS} | episodes to {PASS}, by seed | median episodes | median steps |\n|---|---|---:|---:|---:|---:|---|---:|---:|"
    );
    for ((task, variant), g) in groups {
        let lasts: Vec<f64> = g.iter().map(|s| s.last).collect();
        let areas: Vec<f64> = g.iter().map(|s| s.area).filter(|a| a.is_finite()).collect();
        let passes: Vec<Option<f64>> = g.iter().map(|s| s.pass_episodes).collect();
        let steps: Vec<Option<f64>> = g.iter().map(|s| s.pass_steps).collect();
        let by_seed: Vec<String> = g.iter().map(|s| format!("{}: {}", s.seed, fmt_count(s.pass_episodes))).collect();
        let _ = writeln!(
            md,
            "| {task} | {variant} | {} | {} | {} | {}/{} | {} | {} | {} |",
            g.len(),
            fmt_ci(iqm_ci(&[lasts], 0)),
            fmt_ci(iqm_ci(&[areas], 0)),
            passes.iter().filter(|p| p.is_some()).count(),
            g.len(),
            by_seed.join(", "),
            fmt_count(median_pass(&passes)),
            fmt_count(median_pass(&steps)),
        );
    }
    // Each variant over all the tasks it has finished runs on: the IQM over every run (stratified intervals).
    let mut pooled: BTreeMap<&str, Vec<&String>> = BTreeMap::new();
    for (task, variant) in groups.keys() {
        pooled.entry(variant.as_str()).or_default().push(task);
    }
    for (variant, ts) in pooled.iter().filter(|(_, ts)| ts.len() > 1) {
        let per = |f: fn(&Scores) -> f64| -> Vec<Vec<f64>> {
            ts.iter()
                .map(|t| groups[&((*t).clone(), variant.to_string())].iter().map(f).filter(|v| v.is_finite()).collect())
                .collect()
        };
        let n: usize = ts.iter().map(|t| groups[&((*t).clone(), variant.to_string())].len()).sum();
        let names: Vec<&str> = ts.iter().map(|t| t.as_str()).collect();
        let _ = writeln!(
            md,
            "| all of {} | {variant} | {n} | {} | {} | | | | |",
            names.join(", "),
            fmt_ci(iqm_ci(&per(|s| s.last), 0)),
            fmt_ci(iqm_ci(&per(|s| s.area), 0)),
        );
    }
    let _ = writeln!(md);
}

/// The claims table, each pair of `CLAIMS` under each label suffix of `labels` on the `tasks` both sides ran,
/// and the verdicts it gives.
fn claims(md: &mut String, groups: &Groups, labels: &[&str], tasks: &[String]) {
    let has = |t: &str, label: &str| groups.contains_key(&(t.to_string(), label.to_string()));
    let per_task = |label: &str, ts: &[&str]| by_task(groups, label, ts);
    // The claims: for each pair, variants of one label suffix (one revision and set of exploration settings).
    let suffixes: Vec<&str> = {
        let mut v: Vec<&str> = labels.iter().map(|l| l.find(' ').map_or("", |i| &l[i..])).collect();
        v.sort();
        v.dedup();
        v
    };
    let mut rows = String::new();
    // Each claim's readings per (claim and label suffix, task), in the order the rows come.
    type Readings = Vec<[&'static str; 3]>;
    let mut readings: Vec<((String, String), Readings)> = Vec::new();
    let mut row = |claim: &str, a: &str, b: &str, ts: &[&str], task_label: &str| {
        let (ga, gb) = (per_task(a, ts), per_task(b, ts));
        let n = |g: &[Vec<&Scores>]| g.iter().map(Vec::len).sum::<usize>();
        let c = compare(&ga, &gb);
        let key = (claim.to_string(), task_label.to_string());
        let marks = [mark(c[0]), mark(c[1]), mark(c[2])];
        match readings.iter_mut().find(|(k, _)| *k == key) {
            Some((_, v)) => v.push(marks),
            None => readings.push((key, vec![marks])),
        }
        let _ = writeln!(
            rows,
            "| {claim} | {a} vs {b} | {task_label} | {}/{} | {} |",
            n(&ga),
            n(&gb),
            comparison_cells(&c)
        );
    };
    // Under reading 2 only the surprise explorer explored differently: its other side is the variant pooled over
    // revisions 2 and 3.
    let is_surprise = |x: &str| {
        hacesak_runner::variants::find(x).is_some_and(|v| v.explorer == hacesak_hac::explore::ExplorerKind::Surprise)
    };
    let side = |x: &str, suffix: &str| {
        if suffix.starts_with(READING_2) && !is_surprise(x) { x.to_string() } else { format!("{x}{suffix}") }
    };
    for (claim, pairs) in CLAIMS {
        for suffix in &suffixes {
            for (a, b) in pairs.iter() {
                // A pair without a surprise explorer is the same under both readings: it is read once.
                if suffix.starts_with(READING_2) && !is_surprise(a) && !is_surprise(b) {
                    continue;
                }
                let (a, b) = (side(a, suffix), side(b, suffix));
                let both: Vec<&str> = tasks.iter().map(String::as_str).filter(|t| has(t, &a) && has(t, &b)).collect();
                let claim = format!("{claim}{suffix}");
                for t in &both {
                    row(&claim, &a, &b, &[t], t);
                }
                if both.len() > 1 {
                    row(&claim, &a, &b, &both, &format!("all of {}", both.join(", ")));
                }
            }
        }
    }
    if !rows.is_empty() {
        let _ = writeln!(
            md,
            "## The report's claims\n\nEach claim is tested by pairs \"A beats B\" (same explorer, or same \
             synchronization, on both sides), on finished runs of one revision and set of exploration settings. \
             P(A > B): the probability that a run of A beats a run of B of the same task (ties ½; over several \
             tasks, the mean over tasks), with its 95 % stratified bootstrap interval, on final success, on the \
             area under the curve, and on reaching {PASS} in fewer episodes (runs that never do tie with each \
             other). Reading, per measure in that order: `>` A better (the interval lies above ½), `<` B better \
             (below ½), `=` no difference shown.\n\n\
             | claim | pair | task | runs A/B | P(A > B) final | P(A > B) area | P(A reaches {PASS} first) | reading |\n\
             |---|---|---|---:|---:|---:|---:|---|\n{rows}"
        );
        let mut table = String::new();
        for ((claim, task), marks) in &readings {
            let (v, a, b) = verdict(marks);
            let _ = writeln!(table, "| {claim} | {task} | {} | **{v}** | {a} | {b} |", marks.len());
        }
        let _ = writeln!(
            md,
            "## Verdicts\n\nPer claim and task, from the readings above: a claim *holds* when some pair shows A \
             better on some measure and no pair shows B better on any; it is *contradicted* when B is better on \
             some measure in more than half of its pairs; otherwise it is *not supported*.\n\n\
             | claim | task | pairs | verdict | pairs with A better | pairs with B better |\n\
             |---|---|---:|---|---:|---:|\n{table}"
        );
    }
}

/// The ablations table: each label of `labels` with exploration settings of its own against the variant it
/// changes, on the `tasks` both ran.
fn ablations(md: &mut String, groups: &Groups, labels: &[&str], tasks: &[String]) {
    let has = |t: &str, label: &str| groups.contains_key(&(t.to_string(), label.to_string()));
    let per_task = |label: &str, ts: &[&str]| by_task(groups, label, ts);
    // Ablations: a label with exploration settings of its own against the variant it changes.
    let mut rows = String::new();
    for label in labels.iter().filter(|l| l.contains(" [")) {
        let base = &label[..label.find(" [").unwrap_or(label.len())];
        for t in tasks.iter().map(String::as_str).filter(|t| has(t, label)) {
            if !has(t, base) {
                continue;
            }
            let (ga, gb) = (per_task(label, &[t]), per_task(base, &[t]));
            let c = compare(&ga, &gb);
            let iqm_of = |g: &[Vec<&Scores>]| iqm(&g[0].iter().map(|s| s.last).collect::<Vec<_>>());
            let _ = writeln!(
                rows,
                "| {label} | {t} | {}/{} | {:.2} vs {:.2} | {} |",
                ga[0].len(),
                gb[0].len(),
                iqm_of(&ga),
                iqm_of(&gb),
                comparison_cells(&c)
            );
        }
    }
    if !rows.is_empty() {
        let _ = writeln!(
            md,
            "## Ablations\n\nA run labelled with exploration settings of its own (A) against the variant it \
             changes (B), as in the claims table.\n\n\
             | ablation (A) | task | runs A/B | final IQM A vs B | P(A > B) final | P(A > B) area | P(A reaches {PASS} first) | reading |\n\
             |---|---|---:|---:|---:|---:|---:|---|\n{rows}"
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn revisions_are_kept_apart_where_they_explore_differently() {
        let resolve = |sets: &[&str]| {
            let sets = sets.iter().map(|s| s.to_string()).collect();
            RunConfig::resolve(&hacesak_runner::Overrides { sets, ..Default::default() }).unwrap()
        };
        assert_eq!(variant_label(&resolve(&["variant=hac-e-sak"])), "hac-e-sak", "the default revision");
        let r = |v: &str, rev: u8| {
            variant_label(&resolve(&[&format!("variant={v}"), &format!("hac.exploration_revision={rev}")]))
        };
        assert_eq!(r("hac-e-sak", 2), "hac-e-sak (under reading 2)");
        assert_eq!(r("hac-e-ak", 2), "hac-e-ak (under reading 2)");
        // The other explorers explore identically under revisions 2 and 3: one method, pooled.
        for v in ["hac-2l", "hac-3l", "hac-e-snn", "hac-e-son", "hac-e-on"] {
            assert_eq!((r(v, 2), r(v, 3)), (v.to_string(), v.to_string()));
            assert_eq!(r(v, 1), format!("{v} (rev 1)"));
        }
        assert_eq!(r("hac-e-sak", 1), "hac-e-sak (rev 1)");
    }

    #[test]
    fn ablations_are_labelled_with_the_settings_they_change() {
        let cfg = |variant: &str, sets: &[&str]| {
            let mut all = vec![format!("variant={variant}"), "env=point-four-rooms".to_string()];
            all.extend(sets.iter().map(|s| s.to_string()));
            RunConfig::resolve(&hacesak_runner::Overrides { sets: all, ..Default::default() }).unwrap()
        };
        let rev = |r: u8| format!("hac.exploration_revision={r}");
        for r in [1, 2, 3] {
            for v in ["hac-e-snn", "hac-e-sak"] {
                assert!(exploration_departures(&cfg(v, &[&rev(r)])).is_empty(), "revision {r}'s own preset");
            }
        }
        let c = cfg("hac-e-snn", &[&rev(2), "hac.sync_fallback=greedy", "hac.perturb_prob=[0.5]"]);
        assert_eq!(exploration_departures(&c), ["perturb_prob=[0.5]", "sync_fallback=greedy"]);
        let c = cfg("hac-e-sak", &[&rev(2), "hac.surprise.output=perturbation", "hac.surprise.clark_on=executed"]);
        assert_eq!(exploration_departures(&c), ["surprise.clark_on=executed", "surprise.output=perturbation"]);
        assert!(variant_label(&c).ends_with(" [surprise.clark_on=executed, surprise.output=perturbation]"));
        assert!(variant_label(&c).starts_with("hac-e-sak (under reading 2)"));
        // Every hac.surprise.* setting that departs from the preset is named, for a surprise explorer only.
        let c = cfg(
            "hac-e-sak",
            &["hac.surprise.shape=scale-shift", "hac.surprise.steps_per_update=0", "hac.surprise.lr=1e-4"],
        );
        let d = exploration_departures(&c);
        for k in ["surprise.shape=scale-shift", "surprise.steps_per_update=0", "surprise.lr=0.0001"] {
            assert!(d.iter().any(|x| x == k), "{k} in {d:?}");
        }
        assert!(exploration_departures(&cfg("hac-e-snn", &["hac.surprise.ensemble=3"])).is_empty());
    }

    #[test]
    fn verdicts_follow_the_rule() {
        let (eq, gt, lt) = (["=", "=", "="], ["=", ">", "="], ["<", "=", "<"]);
        assert_eq!(verdict(&[gt, eq, eq]), ("holds", 1, 0), "A better once, B never");
        assert_eq!(verdict(&[eq, eq, eq]), ("not supported", 0, 0), "no difference anywhere");
        assert_eq!(verdict(&[gt, gt, lt]), ("not supported", 2, 1), "B better in one of three");
        assert_eq!(verdict(&[lt, lt, eq]), ("contradicted", 0, 2), "B better in two of three");
        assert_eq!(verdict(&[lt, lt, eq, eq]), ("not supported", 0, 2), "half is not most");
        assert_eq!(verdict(&[[">", "<", "="]]), ("contradicted", 1, 1), "a pair with both counts as B better");
        assert_eq!(verdict(&[["?", "?", "?"]]), ("not supported", 0, 0), "no evidence");
    }

    #[test]
    fn curve_area_and_first_pass() {
        assert_eq!(curve_area(&[(0.0, 0.0), (100.0, 1.0)]), 0.5, "a straight ramp");
        assert_eq!(curve_area(&[(0.0, 1.0), (50.0, 1.0), (300.0, 1.0)]), 1.0);
        assert_eq!(curve_area(&[(0.0, 0.0), (50.0, 0.0), (100.0, 1.0), (200.0, 1.0)]), 0.625);
        assert!(curve_area(&[(0.0, 0.3)]).is_nan() && curve_area(&[]).is_nan());
        let c = [(0.0, 0.0), (25.0, 0.5), (50.0, 0.7), (75.0, 0.2), (100.0, 0.9)];
        assert_eq!(first_pass(&c, PASS), Some(50.0), "the first, not the last, crossing");
        assert_eq!(first_pass(&c, 0.95), None);
        assert_eq!(median_pass(&[Some(10.0), None, Some(30.0)]), Some(30.0), "never counts as the largest");
        assert_eq!(median_pass(&[Some(10.0), None]), None);
        assert_eq!(median_pass(&[Some(10.0), Some(20.0)]), Some(15.0));
        assert_eq!((mark((0.8, 0.6, 0.9)), mark((0.3, 0.1, 0.45)), mark((0.5, 0.2, 0.8))), (">", "<", "="));
    }

    /// A finished run of `variant` on `env` whose greedy success follows `curve` (one point per 50 episodes).
    fn fake_run(env: &str, variant: &str, seed: u64, curve: &[f64]) -> RunData {
        let rows = curve
            .iter()
            .enumerate()
            .map(|(i, &s)| MetricsRow {
                train_episodes: 50 * i,
                env_steps: 1000 * i as u64,
                wall_s: i as f64,
                // As a task without a success of its own records it (`NaN`).
                eval: hacesak_runner::metrics::EvalResult {
                    success_hac: s,
                    task_measure: f64::NAN,
                    ..Default::default()
                },
                train_success: 0.0,
                levels: Vec::new(),
            })
            .collect();
        RunData {
            dir: PathBuf::from(format!("{env}__{variant}__{seed}")),
            env: env.into(),
            variant: variant.into(),
            seed,
            finished: true,
            rows,
        }
    }

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("hacesak-report-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn baselines_are_read_from_csv_and_bad_files_are_refused_naming_the_line() {
        let d = tmp("baselines");
        let p = d.join("b.csv");
        std::fs::write(&p, "env,name,success_task,seeds\nring,all-human,0.0,10\n\nring,FollowerStopper,0.9,10\n")
            .unwrap();
        let b = read_baselines(&p).unwrap();
        assert_eq!(b.len(), 2);
        assert_eq!(b[1], Baseline { env: "ring".into(), name: "FollowerStopper".into(), success: 0.9 });
        for (text, want) in [
            ("", "empty"),
            ("env,name\nring,x\n", "no `success_task` column"),
            ("env,name,success_task\nring,x,1.5\n", "line 2: success_task 1.5 is not in [0, 1]"),
            ("env,name,success_task\nring,x,NaN\n", "is not in [0, 1]"),
            ("env,name,success_task\nring,x,often\n", "line 2: `often` is not a number"),
            ("env,name,success_task\nring,x\n", "line 2: 2 fields, the header has 3"),
            ("env,name,success_task\n,x,0.5\n", "must not be empty"),
        ] {
            std::fs::write(&p, text).unwrap();
            let e = read_baselines(&p).unwrap_err().to_string();
            assert!(e.contains(want) && e.contains("b.csv"), "{text:?}: {e}");
        }
        assert!(read_baselines(&d.join("none.csv")).unwrap_err().to_string().contains("cannot read"));
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_traffic_report_counts_solved_seeds_and_draws_the_baselines() {
        let d = tmp("traffic");
        let sets = [
            "env=ring",
            "variant=hac-2l",
            "env.ring.warmup=50",
            "env.ring.horizon=120",
            "env.ring.success_window=50",
            "train.episodes=2",
            "train.eval_every=1",
            "train.eval_episodes=2",
            "train.eval_envs=2",
        ];
        for seed in [0, 1] {
            let mut all: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
            all.push(format!("seed={seed}"));
            let cfg =
                RunConfig::resolve(&hacesak_runner::config::Overrides { sets: all, ..Default::default() }).unwrap();
            let mut t = hacesak_runner::Trainer::create(cfg, d.join(format!("ring__hac-2l__{seed}"))).unwrap();
            t.run(true, &mut |_| {}).unwrap();
        }
        let refs = [
            Baseline { env: "ring".into(), name: "all-human".into(), success: 0.0 },
            Baseline { env: "ring".into(), name: "FollowerStopper".into(), success: 0.9 },
            Baseline { env: "highway".into(), name: "not drawn".into(), success: 0.5 },
        ];
        let overlays = Overlays { baselines: refs.to_vec(), ..Default::default() };
        let r = report_with(&d, None, &overlays).unwrap();
        let md = std::fs::read_to_string(d.join("report/report.md")).unwrap();
        let finals: Vec<f64> = collect(&d).unwrap().iter().map(|r| r.rows.last().unwrap().eval.success_task).collect();
        let solved = finals.iter().filter(|x| **x >= SOLVED).count();
        assert!(md.contains(&format!("| ring | hac-2l | {solved} / 2 |")), "{finals:?}\n{md}");
        assert!(md.contains("| ring | FollowerStopper | 0.90 |") && md.contains("| ring | all-human | 0.00 |"), "{md}");
        assert!(!md.contains("not drawn"), "a baseline of a task without runs is left out");
        let svg = std::fs::read_to_string(d.join("report/ring-success_task-episodes.svg")).unwrap();
        assert!(svg.contains("FollowerStopper (baseline, 0.90)"), "the legend names the baseline");
        let other = std::fs::read_to_string(d.join("report/ring-success_hac-episodes.svg")).unwrap();
        assert!(!other.contains("baseline"), "only the task-success plots carry baselines");
        assert!(r.files.iter().any(|f| f.ends_with("ring-success_task-steps.svg")));
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_reference_curve_is_drawn_on_its_measures_plot_against_episodes_only_and_listed() {
        let d = tmp("reference");
        let sets = ["env=point-four-rooms", "train.episodes=2", "train.eval_every=1", "train.eval_episodes=2"];
        let cfg = RunConfig::resolve(&hacesak_runner::config::Overrides {
            sets: sets.iter().map(|s| s.to_string()).collect(),
            ..Default::default()
        })
        .unwrap();
        hacesak_runner::Trainer::create(cfg, d.join("p4r__hac-2l__0")).unwrap().run(true, &mut |_| {}).unwrap();
        let refs = vec![
            Reference {
                env: "point-four-rooms".into(),
                name: "their log".into(),
                measure: SUCCESS_HAC.name.into(),
                points: vec![(0.0, 0.0), (100.0, 0.5), (300.0, 0.75)],
            },
            Reference {
                env: "ant-reacher".into(),
                name: "not drawn".into(),
                measure: "success_hac".into(),
                points: vec![(0.0, 0.1)],
            },
        ];
        report_with(&d, None, &Overlays { references: refs, ..Default::default() }).unwrap();
        let md = std::fs::read_to_string(d.join("report/report.md")).unwrap();
        assert!(md.contains("| point-four-rooms | success_hac | their log | 3 | 0–300 | 0.75 |"), "{md}");
        assert!(!md.contains("not drawn"), "a reference of a task without runs is left out");
        let svg = |f: &str| std::fs::read_to_string(d.join("report").join(f)).unwrap();
        let episodes = svg("point-four-rooms-success_hac-episodes.svg");
        assert!(episodes.contains("their log (reference)"), "the legend names it");
        assert!(episodes.contains("\n300\n"), "the axis runs to the reference's 300 episodes, beyond the run's 2");
        for other in ["point-four-rooms-success_hac-steps.svg", "point-four-rooms-success_final_l2-episodes.svg"] {
            assert!(!svg(other).contains("(reference)"), "{other} carries no reference");
        }
        let _ = std::fs::remove_dir_all(&d);
    }

    /// On a task with a success of its own the tables judge that success, not success_hac.
    #[test]
    fn a_task_with_its_own_success_is_judged_on_it() {
        let mut runs = Vec::new();
        for seed in 0..6 {
            let j = seed as f64 * 0.01;
            // success_hac says the reverse of the task's own success.
            let mut a = fake_run("ring", "hac-e-snn", seed, &[0.0, 0.1, 0.1, 0.1]);
            let mut b = fake_run("ring", "hac-2l", seed, &[0.0, 1.0, 1.0, 1.0]);
            for (r, task) in [(&mut a, [0.0, 0.8, 0.9, 0.9 + j]), (&mut b, [0.0, 0.0, 0.1, 0.2 + j])] {
                for (row, t) in r.rows.iter_mut().zip(task) {
                    (row.eval.success_task, row.eval.task_measure) = (t, 4.0 * t);
                }
            }
            runs.extend([a, b]);
        }
        let mut md = String::new();
        speed_and_claims(&mut md, &runs, &["ring".to_string()]);
        let l =
            md.lines().find(|l| l.starts_with("| synchronized beats independent exploration | hac-e-snn vs hac-2l |"));
        assert!(l.is_some_and(|l| l.ends_with("| > > > |")), "{md}");
        assert!(
            md.contains("| synchronized beats independent exploration | ring | 1 | **holds** | 1 | 0 |"),
            "the verdict follows the one pair's readings: {md}"
        );
        let l = md.lines().find(|l| l.starts_with("| ring | hac-2l | 6 |")).unwrap_or_default();
        assert!(l.contains("0/6") && l.contains("0: never"), "{l}");
    }

    #[test]
    fn the_claims_table_compares_each_pair_and_reads_the_intervals() {
        let mut runs = Vec::new();
        for seed in 0..6 {
            // Synchronized Gaussian learns early and ends high; plain HAC learns late; 3-level HAC the same as
            // the synchronized variant.
            let j = seed as f64 * 0.01;
            runs.push(fake_run("t", "hac-e-snn", seed, &[0.0, 0.5, 0.8, 0.9 + j]));
            runs.push(fake_run("t", "hac-2l", seed, &[0.0, 0.0, 0.2, 0.5 + j]));
            runs.push(fake_run("t", "hac-3l", seed, &[0.0, 0.5, 0.8, 0.9 + j]));
            runs.push(fake_run("t", "hac-e-snn [sync_fallback=greedy]", seed, &[0.0, 0.0, 0.0, 0.0]));
        }
        let mut md = String::new();
        speed_and_claims(&mut md, &runs, &["t".to_string()]);
        let line = |start: &str| {
            md.lines().find(|l| l.starts_with(start)).unwrap_or_else(|| panic!("no row {start:?} in\n{md}")).to_string()
        };
        let l = line("| synchronized beats independent exploration | hac-e-snn vs hac-2l | t | 6/6 |");
        assert!(l.ends_with("| > > > |"), "{l}");
        let l = line("| 2-level synchronized beats 3-level HAC | hac-e-snn vs hac-3l | t | 6/6 |");
        assert!(l.contains("| 0.50 [") && l.ends_with("| = = = |"), "{l}");
        // HAC's paper's claim: 3-level HAC (here learning early) against 2-level HAC, with its verdict.
        let l = line("| 3 levels beat 2 (HAC's paper) | hac-3l vs hac-2l | t | 6/6 |");
        assert!(l.ends_with("| > > > |"), "{l}");
        assert!(md.contains("| 3 levels beat 2 (HAC's paper) | t | 1 | **holds** | 1 | 0 |"), "{md}");
        // Pairs whose runs are missing are left out.
        assert!(!md.contains("hac-e-son vs"), "{md}");
        // Learning speed: episodes to 0.7 by seed, and the median.
        let l = line("| t | hac-2l | 6 |");
        assert!(l.contains("0: never") && l.ends_with("| never | never |"), "{l}");
        let l = line("| t | hac-e-snn | 6 |");
        assert!(l.contains("6/6") && l.contains("| 100 | 2000 |"), "{l}");
        // The ablation against the variant it changes.
        let l = line("| hac-e-snn [sync_fallback=greedy] | t | 6/6 |");
        assert!(l.ends_with("| < < < |"), "{l}");
    }

    #[test]
    fn iqm_is_scipys_trimmed_mean() {
        assert_eq!(iqm(&[1.0, 2.0, 3.0]), 2.0, "n < 4: the plain mean");
        assert_eq!(iqm(&[0.0, 10.0, 1.0, 2.0]), 1.5, "one cut from each end");
        assert_eq!(iqm(&[100.0, 1.0, 2.0, 3.0, -50.0]), 2.0);
        let x: Vec<f64> = (0..8).map(f64::from).collect();
        assert_eq!(iqm(&x), (2.0 + 3.0 + 4.0 + 5.0) / 4.0);
    }

    #[test]
    fn probability_of_improvement_counts_pairs_and_ties() {
        assert_eq!(prob_improvement(&[1.0, 1.0], &[0.0, 0.0]), 1.0);
        assert_eq!(prob_improvement(&[0.0], &[1.0]), 0.0);
        assert_eq!(prob_improvement(&[0.5, 0.5], &[0.5]), 0.5, "ties count half");
        assert_eq!(prob_improvement(&[1.0, 0.0], &[0.5]), 0.5);
    }

    #[test]
    fn bootstrap_intervals_contain_the_estimate_and_shrink_with_agreement() {
        let spread = vec![vec![0.0, 0.2, 0.5, 0.9, 1.0], vec![0.1, 0.3, 0.4, 0.8, 0.95]];
        let (m, lo, hi) = iqm_ci(&spread, 0);
        assert!(lo <= m && m <= hi && hi - lo > 0.1, "{lo} {m} {hi}");
        let same = vec![vec![0.75; 5], vec![0.75; 5]];
        assert_eq!(iqm_ci(&same, 0), (0.75, 0.75, 0.75), "no spread, no interval");
        assert_eq!(iqm_ci(&spread, 3), iqm_ci(&spread, 3), "deterministic");
        let x = vec![vec![0.9, 1.0, 0.95], vec![0.8, 0.9, 1.0]];
        let y = vec![vec![0.1, 0.2, 0.0], vec![0.3, 0.2, 0.1]];
        assert_eq!(prob_improvement_ci(&x, &y, 0), (1.0, 1.0, 1.0));
        let (p, lo, hi) = prob_improvement_ci(&spread, &y, 0);
        assert!(lo <= p && p <= hi && p > 0.5, "{lo} {p} {hi}");
        assert!(prob_improvement_ci(&[vec![]], &[vec![1.0]], 0).0.is_nan());
    }
}
