//! The rows of a run's `metrics.csv`, and the one table of their columns ([`RUN_COLUMNS`], [`LEVEL_COLUMNS`])
//! that every writer and reader goes through: the CSV header and rows, the parser, TensorBoard's scalars and
//! the report's `evaluations.csv` and curves.

use serde::{Deserialize, Serialize};

/// Results of one greedy evaluation.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct EvalResult {
    /// Share of episodes reaching the end goal at some step (HAC's test).
    pub success_hac: f64,
    /// Share of episodes ending within L2 distance 0.5 of the goal (the report's test).
    pub success_final_l2: f64,
    /// Mean return (primitive steps at −1 until the end goal is reached).
    pub mean_return: f64,
    /// Mean episode length.
    pub mean_steps: f64,
    /// Share of episodes meeting the task's own success definition (HAC's test for the goal-reaching tasks,
    /// the reward-threshold success for traffic).
    pub success_task: f64,
    /// Mean of the task's own return (the end-goal return for the goal-reaching tasks, the native reward
    /// summed for traffic).
    pub task_return: f64,
    /// Mean of the task's own headline measure (traffic: the mean speed over the steps its success judges,
    /// m/s); NaN for tasks without one.
    pub task_measure: f64,
}

/// Per-level statistics in a metrics row.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct LevelRow {
    /// Mean critic loss of the updates since the last row.
    pub critic_loss: f32,
    /// Mean actor loss (−mean Q of the policy's actions).
    pub actor_loss: f32,
    /// Mean Q of the sampled transitions.
    pub mean_q: f32,
    /// Transitions stored.
    pub buffer: usize,
    /// Share of this level's training decisions taken in `Test`, `Explore` and `Free` mode.
    pub mode_shares: [f64; 3],
    /// Mean `‖(a_taken − a_greedy)/b‖₂` over perturbed training decisions.
    pub perturbation: f64,
    /// Surprise explorers: Clark's training loss, its held-out error, and Lewis's objective (0 otherwise).
    /// Under revision 3 (normalised units): the ensemble's mean training loss, the ensemble mean's error on
    /// held-out rows, and the disagreement at Lewis's proposals.
    pub surprise: [f64; 3],
    /// Revision 3's surprise explorer (0 otherwise; NaN where nothing was measured since the last row): the
    /// disagreement at the Gaussian proposals of the same states and `ε`, the ratio of Lewis's disagreement to
    /// it, the realised surprise of the rows the explorer chose and of the others, and the entropy of
    /// `softmax(z)` over `ln d`.
    pub shaped: [f64; 5],
    /// The share of the actor's greedy action components at a bound, on its probe at this evaluation
    /// ([`hacesak_hac::health`]; NaN while its buffer is empty).
    pub saturated: f64,
    /// How much the actor's greedy action changes with the goal on that probe (NaN while its buffer is empty).
    pub goal_sensitivity: f64,
}

impl LevelRow {
    /// Whether the level's actor was dead at this evaluation: saturated and blind to its goal
    /// ([`hacesak_hac::health::is_dead`]; false where it was not measured).
    pub fn dead_actor(&self) -> bool {
        hacesak_hac::health::is_dead(self.saturated, self.goal_sensitivity)
    }
}

/// What the actor probe found for `level` over a run's `rows`: the evaluations that measured it (none in files
/// of builds older than the probe, or while its buffer was empty), and the training episodes of those that
/// found its actor dead.
pub fn probe_history(rows: &[MetricsRow], level: usize) -> (usize, Vec<usize>) {
    let measured = rows.iter().filter_map(|r| Some((r.train_episodes, r.levels.get(level)?)));
    let measured: Vec<_> = measured.filter(|(_, l)| l.saturated.is_finite()).collect();
    (measured.len(), measured.iter().filter(|(_, l)| l.dead_actor()).map(|&(e, _)| e).collect())
}

/// One row of `metrics.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricsRow {
    /// Training episodes finished.
    pub train_episodes: usize,
    /// Primitive environment steps in training.
    pub env_steps: u64,
    /// Seconds of training so far (evaluation excluded).
    pub wall_s: f64,
    /// The greedy evaluation made at this point of training (success, return, steps, the task's own measures).
    pub eval: EvalResult,
    /// Success rate of the training episodes since the last row.
    pub train_success: f64,
    /// Per-level statistics, bottom first.
    pub levels: Vec<LevelRow>,
}

/// How a column's value is written: an integer, or a number with this many decimals.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// Written and read as a whole number.
    Integer,
    /// Written with this many decimals.
    Decimals(usize),
}

impl Format {
    fn write(self, out: &mut String, v: f64) {
        use std::fmt::Write;
        let _ = match self {
            Format::Integer => write!(out, "{}", v as u64),
            Format::Decimals(d) => write!(out, "{v:.d$}"),
        };
    }

    fn read(self, s: &str) -> Option<f64> {
        match self {
            Format::Integer => s.parse::<u64>().ok().map(|v| v as f64),
            Format::Decimals(_) => s.parse::<f64>().ok(),
        }
    }
}

/// What a file written before a column existed reads in its place.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Missing {
    /// The column must be there: a file without it has no rows.
    Required,
    /// This value.
    Value(f64),
    /// The value of another column of the same table (by name).
    Repeat(&'static str),
}

/// A column of `metrics.csv` over the whole run (`R = MetricsRow`) or one level (`R = LevelRow`).
#[derive(Debug)]
pub struct Column<R> {
    /// The CSV name (suffixed `_{level}` for level columns).
    pub name: &'static str,
    /// The TensorBoard tag (`None`: not a scalar; level columns are tagged `level{i}/{name}`).
    pub tag: Option<&'static str>,
    /// How it is written and read.
    pub format: Format,
    /// What older files read in its place.
    pub missing: Missing,
    /// The value in a row.
    pub get: fn(&R) -> f64,
    /// Sets the value in a row.
    pub set: fn(&mut R, f64),
    /// What it means, one sentence for the reference (`hacesak columns`).
    pub help: &'static str,
}

macro_rules! column {
    ($name:literal, $tag:expr, $format:expr, $missing:expr, |$r:ident| $field:expr, $ty:ty, $help:literal) => {
        Column {
            name: $name,
            tag: $tag,
            format: $format,
            missing: $missing,
            get: |$r| $field as f64,
            set: |$r, v| $field = v as $ty,
            help: $help,
        }
    };
}

use Format::{Decimals, Integer};
use Missing::{Repeat, Required, Value};

/// The run-wide columns, in the file's order.
pub const RUN_COLUMNS: [Column<MetricsRow>; 11] = [
    column!(
        "train_episodes",
        None,
        Integer,
        Required,
        |r| r.train_episodes,
        usize,
        "Training episodes done when the row's evaluation ran."
    ),
    column!(
        "env_steps",
        Some("train/env_steps"),
        Integer,
        Required,
        |r| r.env_steps,
        u64,
        "Primitive environment steps in training so far."
    ),
    column!(
        "wall_s",
        Some("train/wall_s"),
        Decimals(3),
        Required,
        |r| r.wall_s,
        f64,
        "Seconds of training so far (evaluation excluded); the one column that differs between repeats."
    ),
    column!(
        "success_hac",
        Some("eval/success_hac"),
        Decimals(4),
        Required,
        |r| r.eval.success_hac,
        f64,
        "Greedy success, HAC's test: the share of evaluation episodes that reach the end goal at some step."
    ),
    column!(
        "success_final_l2",
        Some("eval/success_final_l2"),
        Decimals(4),
        Required,
        |r| r.eval.success_final_l2,
        f64,
        "Greedy success, the report's test: the share of evaluation episodes that end within L2 distance 0.5 of the goal."
    ),
    column!(
        "mean_return",
        Some("eval/mean_return"),
        Decimals(3),
        Required,
        |r| r.eval.mean_return,
        f64,
        "Mean return of the evaluation episodes (−1 a primitive step until the end goal is reached)."
    ),
    column!(
        "mean_steps",
        Some("eval/mean_steps"),
        Decimals(3),
        Required,
        |r| r.eval.mean_steps,
        f64,
        "Mean length of the evaluation episodes, in primitive steps."
    ),
    column!(
        "train_success",
        Some("train/success"),
        Decimals(4),
        Required,
        |r| r.train_success,
        f64,
        "Success rate (HAC's test) of the training episodes since the previous row."
    ),
    column!(
        "success_task",
        Some("eval/success_task"),
        Decimals(4),
        Repeat("success_hac"),
        |r| r.eval.success_task,
        f64,
        "The task's own success: the reward-threshold success on the traffic tasks, `success_hac` elsewhere."
    ),
    column!(
        "task_return",
        Some("eval/task_return"),
        Decimals(4),
        Repeat("mean_return"),
        |r| r.eval.task_return,
        f64,
        "The task's own return (h-baselines' on the traffic tasks), `mean_return` elsewhere."
    ),
    column!(
        "task_measure",
        Some("eval/task_measure"),
        Decimals(4),
        Value(f64::NAN),
        |r| r.eval.task_measure,
        f64,
        "The task's headline measure: the mean speed (m/s) over the steps its success judges on the traffic tasks, NaN elsewhere."
    ),
];

/// The columns of each level, in the file's order (suffixed with the level index, bottom first).
pub const LEVEL_COLUMNS: [Column<LevelRow>; 18] = [
    column!(
        "critic_loss",
        None,
        Decimals(6),
        Required,
        |l| l.critic_loss,
        f32,
        "The level's critic loss, mean over its updates since the previous row."
    ),
    column!(
        "actor_loss",
        None,
        Decimals(6),
        Required,
        |l| l.actor_loss,
        f32,
        "The level's actor loss (−Q of its actions, plus the action penalty where the task sets one), mean over its updates since the previous row."
    ),
    column!(
        "mean_q",
        None,
        Decimals(6),
        Required,
        |l| l.mean_q,
        f32,
        "The level's mean Q value over its update batches since the previous row."
    ),
    column!("buffer", None, Integer, Required, |l| l.buffer, usize, "Transitions in the level's replay buffer."),
    column!(
        "mode_test",
        None,
        Decimals(4),
        Value(0.0),
        |l| l.mode_shares[0],
        f64,
        "Share of the level's training decisions in mode Test since the previous row."
    ),
    column!(
        "mode_explore",
        None,
        Decimals(4),
        Value(0.0),
        |l| l.mode_shares[1],
        f64,
        "Share of the level's training decisions in mode Explore since the previous row."
    ),
    column!(
        "mode_free",
        None,
        Decimals(4),
        Value(0.0),
        |l| l.mode_shares[2],
        f64,
        "Share of the level's training decisions in mode Free since the previous row."
    ),
    column!(
        "perturbation",
        None,
        Decimals(5),
        Value(0.0),
        |l| l.perturbation,
        f64,
        "Mean normalised perturbation ‖(a − π)/b‖₂ over the level's perturbed decisions since the previous row."
    ),
    column!(
        "clark_loss",
        None,
        Decimals(6),
        Value(0.0),
        |l| l.surprise[0],
        f64,
        "Surprise explorers: Clark's training loss (revision 3: the ensemble's, in normalised units); 0 for other explorers."
    ),
    column!(
        "clark_held_out",
        None,
        Decimals(6),
        Value(0.0),
        |l| l.surprise[1],
        f64,
        "Surprise explorers: Clark's error on held-out transitions with their own actions (revision 2: copies that stay in the replay buffer; revision 3: executed rows he never trains on); NaN before any."
    ),
    column!(
        "lewis_objective",
        None,
        Decimals(6),
        Value(0.0),
        |l| l.surprise[2],
        f64,
        "Surprise explorers: Lewis's objective since the previous row (revision 3: the ensemble's disagreement at his proposals, normalised)."
    ),
    column!(
        "gauss_disagreement",
        None,
        Decimals(6),
        Value(f64::NAN),
        |l| l.shaped[0],
        f64,
        "Revision 3: the ensemble's disagreement at Gaussian proposals of the same states and ε."
    ),
    column!(
        "disagreement_ratio",
        None,
        Decimals(4),
        Value(f64::NAN),
        |l| l.shaped[1],
        f64,
        "Revision 3: the disagreement at Lewis's proposals over `gauss_disagreement` (> 1: he finds where the ensemble disagrees)."
    ),
    column!(
        "surprise_explorer",
        None,
        Decimals(6),
        Value(f64::NAN),
        |l| l.shaped[2],
        f64,
        "Revision 3: the realised surprise (the ensemble mean's error when a row is recorded) of the executed rows Lewis's explorer chose."
    ),
    column!(
        "surprise_other",
        None,
        Decimals(6),
        Value(f64::NAN),
        |l| l.shaped[3],
        f64,
        "Revision 3: the realised surprise of the other executed rows (uniform, greedy fallback, tested)."
    ),
    column!(
        "lewis_entropy",
        None,
        Decimals(4),
        Value(f64::NAN),
        |l| l.shaped[4],
        f64,
        "Revision 3: the entropy of softmax(z) over ln d: 1 the Gaussian explorer's even noise, 0 all of it on one axis."
    ),
    column!(
        "saturated",
        None,
        Decimals(4),
        Value(f64::NAN),
        |l| l.saturated,
        f64,
        "Share of the actor's greedy action components within 1 % of a bound, on 256 stored states × 16 stored goals at this evaluation; NaN while the buffer is empty."
    ),
    column!(
        "goal_sensitivity",
        None,
        Decimals(4),
        Value(f64::NAN),
        |l| l.goal_sensitivity,
        f64,
        "How much the actor's greedy action changes with the goal on the same probe (std over goals / half-range). Saturated above 0.95 and sensitivity below 0.01: a dead actor."
    ),
];

/// The level columns revision 3's surprise explorer fills, or fills differently from revision 2 (a run with
/// `hac.surprise.freeze_lewis` equals HAC-E-SNN's in every other column).
pub const SURPRISE_COLUMNS: [&str; 8] = [
    "clark_loss",
    "clark_held_out",
    "lewis_objective",
    "gauss_disagreement",
    "disagreement_ratio",
    "surprise_explorer",
    "surprise_other",
    "lewis_entropy",
];

/// The reference table of `metrics.csv`'s columns, in Markdown, made from [`RUN_COLUMNS`] and [`LEVEL_COLUMNS`]
/// (`hacesak columns`; `docs/reference/run-folder.md` holds it between the markers [`COLUMNS_BEGIN`] and
/// [`COLUMNS_END`], checked by a test).
pub fn columns_markdown() -> String {
    use std::fmt::Write;
    fn row<R>(out: &mut String, c: &Column<R>, level: bool) {
        let name = if level { format!("`{}_i`", c.name) } else { format!("`{}`", c.name) };
        let tag = match (c.tag, level) {
            (Some(t), _) => format!("`{t}`"),
            (None, true) => format!("`level{{i}}/{}`", c.name),
            (None, false) => "–".to_string(),
        };
        let format = match c.format {
            Format::Integer => "integer".to_string(),
            Format::Decimals(d) => format!("{d} decimals"),
        };
        let missing = match c.missing {
            Missing::Required => "required".to_string(),
            Missing::Value(v) if v.is_nan() => "NaN".to_string(),
            Missing::Value(v) => format!("{v}"),
            Missing::Repeat(other) => format!("`{other}`"),
        };
        let _ = writeln!(out, "| {name} | {tag} | {format} | {missing} | {} |", c.help);
    }
    let mut out = String::from(
        "| column | TensorBoard tag | written as | in a file of an older build | meaning |\n|---|---|---|---|---|\n",
    );
    for c in &RUN_COLUMNS {
        row(&mut out, c, false);
    }
    for c in &LEVEL_COLUMNS {
        row(&mut out, c, true);
    }
    out
}

/// The line before the generated table in `docs/reference/run-folder.md`.
pub const COLUMNS_BEGIN: &str = "<!-- metrics columns: made by `hacesak columns`, checked by a test -->";
/// The line after it.
pub const COLUMNS_END: &str = "<!-- end of metrics columns -->";

/// HAC's greedy success (`success_hac`).
pub const SUCCESS_HAC: &Column<MetricsRow> = &RUN_COLUMNS[3];
/// The report's greedy success (`success_final_l2`).
pub const SUCCESS_FINAL_L2: &Column<MetricsRow> = &RUN_COLUMNS[4];
/// The task's own greedy success (`success_task`).
pub const SUCCESS_TASK: &Column<MetricsRow> = &RUN_COLUMNS[8];

/// The run-wide column named `name`.
pub fn run_column(name: &str) -> Option<&'static Column<MetricsRow>> {
    RUN_COLUMNS.iter().find(|c| c.name == name)
}

impl MetricsRow {
    /// The CSV header for `k` levels.
    pub fn csv_header(k: usize) -> String {
        let mut names: Vec<String> = RUN_COLUMNS.iter().map(|c| c.name.to_string()).collect();
        for i in 0..k {
            names.extend(LEVEL_COLUMNS.iter().map(|c| format!("{}_{i}", c.name)));
        }
        names.join(",")
    }

    /// The run-wide values as CSV fields (no trailing comma).
    pub fn csv_run_fields(&self) -> String {
        let mut s = String::new();
        for (j, c) in RUN_COLUMNS.iter().enumerate() {
            if j > 0 {
                s.push(',');
            }
            c.format.write(&mut s, (c.get)(self));
        }
        s
    }

    /// The row as CSV.
    pub fn csv(&self) -> String {
        let mut s = self.csv_run_fields();
        for l in &self.levels {
            for c in &LEVEL_COLUMNS {
                s.push(',');
                c.format.write(&mut s, (c.get)(l));
            }
        }
        s
    }

    /// TensorBoard's scalars of this row (tag, value), finite values only.
    pub fn scalars(&self) -> Vec<(String, f32)> {
        let mut s: Vec<(String, f64)> =
            RUN_COLUMNS.iter().filter_map(|c| c.tag.map(|t| (t.to_string(), (c.get)(self)))).collect();
        for (i, l) in self.levels.iter().enumerate() {
            s.extend(LEVEL_COLUMNS.iter().map(|c| (format!("level{i}/{}", c.name), (c.get)(l))));
        }
        s.into_iter().filter(|(_, v)| v.is_finite()).map(|(k, v)| (k, v as f32)).collect()
    }
}

/// Where each column of a table sits in a file's header (`None`: absent), or `None` if a required one is absent.
fn locate<R>(columns: &[Column<R>], names: &[&str], suffix: &str) -> Option<Vec<Option<usize>>> {
    let at: Vec<Option<usize>> =
        columns.iter().map(|c| names.iter().position(|n| *n == format!("{}{suffix}", c.name))).collect();
    let complete = columns.iter().zip(&at).all(|(c, a)| a.is_some() || c.missing != Required);
    complete.then_some(at)
}

/// Reads one row of a table from the fields `f` (`at`: the columns' positions from [`locate`]).
fn read_into<R>(columns: &[Column<R>], at: &[Option<usize>], f: &[&str], row: &mut R) -> Option<()> {
    // Columns present first, so that a missing one can repeat another's value.
    for (c, a) in columns.iter().zip(at) {
        if let Some(a) = a {
            (c.set)(row, c.format.read(f[*a])?);
        }
    }
    for (c, a) in columns.iter().zip(at) {
        if a.is_none() {
            let v = match c.missing {
                Required => return None,
                Value(v) => v,
                Repeat(other) => (columns.iter().find(|o| o.name == other)?.get)(row),
            };
            (c.set)(row, v);
        }
    }
    Some(())
}

/// Reads the rows of a `metrics.csv` written for `k` levels, by its header's column names (malformed lines are
/// skipped). Files from before a column existed are read too, with the column's [`Missing`] value:
/// `success_task` and `task_return` then repeat `success_hac` and `mean_return`, `task_measure` is NaN, and a
/// level's missing exploration columns are 0.
pub fn parse_metrics(text: &str, k: usize) -> Vec<MetricsRow> {
    rows_of(text, k).map(|rows| rows.filter_map(|(_, r)| r.ok()).collect()).unwrap_or_default()
}

/// [`parse_metrics`] for a file that must be whole (a run's own, on resume): the first line that does not read
/// as a row, or a header without the required columns, is an error naming its line (1-based).
pub fn parse_metrics_strict(text: &str, k: usize) -> Result<Vec<MetricsRow>, String> {
    let rows = rows_of(text, k)
        .ok_or_else(|| format!("line 1: not the header of a {k}-level metrics.csv (a required column is missing)"))?;
    rows.map(|(i, r)| r.map_err(|why| format!("line {}: {why}", i + 1))).collect()
}

/// The rows of a `metrics.csv` with their line numbers (0-based) and, for a line that does not read, why; `None`
/// when the header lacks a required column.
fn rows_of(text: &str, k: usize) -> Option<impl Iterator<Item = (usize, Result<MetricsRow, String>)> + '_> {
    let mut lines = text.lines().enumerate();
    let (_, header) = lines.next()?;
    let names: Vec<&str> = header.split(',').collect();
    let run_at = locate(&RUN_COLUMNS, &names, "")?;
    let level_at = (0..k).map(|i| locate(&LEVEL_COLUMNS, &names, &format!("_{i}"))).collect::<Option<Vec<_>>>()?;
    Some(lines.map(move |(i, line)| {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != names.len() {
            return (i, Err(format!("{} fields where the header has {}", f.len(), names.len())));
        }
        let mut row = MetricsRow {
            train_episodes: 0,
            env_steps: 0,
            wall_s: 0.0,
            eval: EvalResult::default(),
            train_success: 0.0,
            levels: vec![LevelRow::default(); k],
        };
        let read = read_into(&RUN_COLUMNS, &run_at, &f, &mut row).and_then(|()| {
            row.levels.iter_mut().zip(&level_at).try_for_each(|(l, at)| read_into(&LEVEL_COLUMNS, at, &f, l))
        });
        (i, read.map(|()| row).ok_or_else(|| "a field that does not read as its column's number".to_string()))
    }))
}

#[cfg(test)]
mod tests {
    /// `docs/reference/run-folder.md` holds the table `columns_markdown` makes now (after a column changes:
    /// `hacesak columns`, pasted between the markers).
    #[test]
    fn the_reference_holds_the_columns_table() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/reference/run-folder.md");
        let doc = std::fs::read_to_string(path).unwrap();
        let a = doc.find(super::COLUMNS_BEGIN).expect("the begin marker") + super::COLUMNS_BEGIN.len() + 1;
        let b = doc.find(super::COLUMNS_END).expect("the end marker");
        assert_eq!(
            &doc[a..b],
            super::columns_markdown(),
            "docs/reference/run-folder.md's metrics columns differ from the table: paste `hacesak columns` there"
        );
    }

    use super::*;

    fn example() -> MetricsRow {
        let level = LevelRow {
            critic_loss: 0.5,
            actor_loss: -1.25,
            mean_q: -3.5,
            buffer: 7,
            mode_shares: [0.25, 0.5, 0.25],
            perturbation: 0.125,
            surprise: [0.5, 0.25, 0.0625],
            shaped: [0.125, 1.5, 0.25, 0.75, 0.875],
            saturated: 0.5,
            goal_sensitivity: 0.0625,
        };
        let eval = EvalResult {
            success_hac: 0.5,
            success_final_l2: 0.25,
            mean_return: -20.5,
            mean_steps: 30.25,
            success_task: 0.75,
            task_return: 12.5,
            task_measure: 3.25,
        };
        MetricsRow { train_episodes: 20, env_steps: 400, wall_s: 1.5, eval, train_success: 0.1, levels: vec![level; 2] }
    }

    #[test]
    fn the_csv_has_the_historical_header_and_formats() {
        // The file format of every run folder written so far: its columns keep their names, order and formats,
        // and new ones (revision 3's, then the actor's probe) come after them.
        assert_eq!(
            MetricsRow::csv_header(1),
            "train_episodes,env_steps,wall_s,success_hac,success_final_l2,mean_return,mean_steps,train_success,\
             success_task,task_return,task_measure,critic_loss_0,actor_loss_0,mean_q_0,buffer_0,mode_test_0,\
             mode_explore_0,mode_free_0,perturbation_0,clark_loss_0,clark_held_out_0,lewis_objective_0,\
             gauss_disagreement_0,disagreement_ratio_0,surprise_explorer_0,surprise_other_0,lewis_entropy_0,\
             saturated_0,goal_sensitivity_0"
        );
        let mut r = example();
        r.levels.truncate(1);
        assert_eq!(
            r.csv(),
            "20,400,1.500,0.5000,0.2500,-20.500,30.250,0.1000,0.7500,12.5000,3.2500,0.500000,-1.250000,-3.500000,7,\
             0.2500,0.5000,0.2500,0.12500,0.500000,0.250000,0.062500,0.125000,1.5000,0.250000,0.750000,0.8750,\
             0.5000,0.0625"
        );
    }

    #[test]
    fn rows_round_trip_and_every_column_is_read_back() {
        let r = example();
        let text = format!("{}\n{}\n", MetricsRow::csv_header(2), r.csv());
        assert_eq!(parse_metrics(&text, 2), vec![r]);
    }

    #[test]
    fn older_files_read_each_missing_column_as_declared() {
        let r = example();
        let text = format!("{}\n{}\n", MetricsRow::csv_header(2), r.csv());
        // Without task_measure.
        let old = text.replace(",task_measure", "").replace(",3.2500", "");
        let back = parse_metrics(&old, 2);
        assert_eq!(back.len(), 1, "{old}");
        assert!(
            back[0].eval.task_measure.is_nan() && back[0].eval.task_return == 12.5 && back[0].levels[1].buffer == 7
        );
        // Without any of the task columns: they repeat HAC's.
        let old = text.replace(",success_task,task_return,task_measure", "").replace(",0.7500,12.5000,3.2500", "");
        let back = parse_metrics(&old, 2);
        assert_eq!((back[0].eval.success_task, back[0].eval.task_return), (0.5, -20.5), "{old}");
        // A required column missing: no rows.
        assert!(parse_metrics(&text.replace("mean_steps", "other"), 2).is_empty());
        assert!(parse_metrics(&text.replace("buffer_1", "other"), 2).is_empty());
        // A file from before revision 3's columns and the actor's probe reads them as NaN (nothing measured), and
        // no level of it is called dead.
        let new = [
            "gauss_disagreement",
            "disagreement_ratio",
            "surprise_explorer",
            "surprise_other",
            "lewis_entropy",
            "saturated",
            "goal_sensitivity",
        ];
        let header = MetricsRow::csv_header(2);
        let keep: Vec<bool> = header
            .split(',')
            .map(|c| !new.iter().any(|n| c.strip_prefix(n).is_some_and(|i| i.starts_with('_'))))
            .collect();
        let strip = |line: &str| -> String {
            line.split(',').zip(&keep).filter(|(_, k)| **k).map(|(v, _)| v).collect::<Vec<_>>().join(",")
        };
        let old = format!("{}\n{}\n", strip(&header), strip(&r.csv()));
        assert!(!old.contains("lewis_entropy"));
        let back = parse_metrics(&old, 2);
        assert_eq!(back.len(), 1, "{old}");
        assert!(back[0].levels.iter().all(|l| l.shaped.iter().all(|v| v.is_nan())), "{:?}", back[0].levels);
        assert!(back[0].levels.iter().all(|l| l.saturated.is_nan() && l.goal_sensitivity.is_nan() && !l.dead_actor()));
        assert_eq!(back[0].levels[1].surprise, [0.5, 0.25, 0.0625]);
        // A malformed line is skipped.
        assert!(parse_metrics(&text.replace(",400,", ",4x0,"), 2).is_empty());
    }

    #[test]
    fn named_columns_are_the_ones_they_name() {
        assert_eq!(
            [SUCCESS_HAC.name, SUCCESS_FINAL_L2.name, SUCCESS_TASK.name],
            ["success_hac", "success_final_l2", "success_task"]
        );
        let r = example();
        assert_eq!([(SUCCESS_HAC.get)(&r), (SUCCESS_FINAL_L2.get)(&r), (SUCCESS_TASK.get)(&r)], [0.5, 0.25, 0.75]);
    }

    #[test]
    fn names_and_tags_are_unique() {
        let mut names: Vec<&str> =
            RUN_COLUMNS.iter().map(|c| c.name).chain(LEVEL_COLUMNS.iter().map(|c| c.name)).collect();
        let mut tags: Vec<&str> = RUN_COLUMNS.iter().filter_map(|c| c.tag).collect();
        let (n, t) = (names.len(), tags.len());
        names.sort_unstable();
        names.dedup();
        tags.sort_unstable();
        tags.dedup();
        assert_eq!((names.len(), tags.len()), (n, t));
        assert!(RUN_COLUMNS.iter().all(|c| match c.missing {
            Repeat(o) => run_column(o).is_some_and(|o| o.missing == Required),
            _ => true,
        }));
    }
}
