//! The report's "Dead actors" section: the runs with a level whose actor was saturated and blind to its goal
//! ([`hacesak_hac::health`]) at an evaluation, read from `metrics.csv`'s `saturated_i` and `goal_sensitivity_i`.

use std::fmt::Write as _;

use hacesak_hac::health::{DEAD_SATURATION, DEAD_SENSITIVITY, SAMPLE_GOALS, SAMPLE_STATES};

use hacesak_runner::metrics::probe_history;

use super::RunData;

/// One level of one run whose actor was dead at some evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct DeadLevel {
    /// The run, by its index in the runs given.
    pub run: usize,
    /// The level, 0 at the bottom.
    pub level: usize,
    /// Training episodes at the first evaluation that found it dead.
    pub first: usize,
    /// Whether it was still dead at the run's last evaluation.
    pub at_end: bool,
}

/// Every dead level of `runs`, in their order, and how many runs have no probe columns (older builds).
pub fn dead_levels(runs: &[RunData]) -> (Vec<DeadLevel>, usize) {
    let mut out = Vec::new();
    let mut unmeasured = 0;
    for (run, r) in runs.iter().enumerate() {
        let Some(last) = r.rows.last() else {
            unmeasured += 1;
            continue;
        };
        let history: Vec<_> = (0..last.levels.len()).map(|level| probe_history(&r.rows, level)).collect();
        if history.iter().all(|(probed, _)| *probed == 0) {
            unmeasured += 1;
            continue;
        }
        for (level, (_, dead_at)) in history.into_iter().enumerate() {
            if let Some(&first) = dead_at.first() {
                out.push(DeadLevel { run, level, first, at_end: last.levels[level].dead_actor() });
            }
        }
    }
    (out, unmeasured)
}

/// Writes the section to `md`.
pub fn section(md: &mut String, runs: &[RunData]) {
    let (dead, unmeasured) = dead_levels(runs);
    let _ = writeln!(md, "## Dead actors\n");
    let measured = runs.len() - unmeasured;
    let _ = write!(
        md,
        "A level's actor is *dead* at an evaluation when more than {:.0} % of its greedy action components sit at a \
         bound and its action barely changes with the goal (goal sensitivity below {DEAD_SENSITIVITY}), on \
         {SAMPLE_STATES} stored states × {SAMPLE_GOALS} stored goals: it sends one command whatever its goal. ",
        DEAD_SATURATION * 100.0
    );
    if measured == 0 {
        let _ = writeln!(
            md,
            "None of these {} runs has the measures: they come from builds older than the probe (`hacesak inspect` \
             measures a run from its last checkpoint).\n",
            runs.len()
        );
        return;
    }
    let _ = write!(md, "{measured} of {} runs have these measures", runs.len());
    if unmeasured > 0 {
        let _ = write!(
            md,
            " (the other {unmeasured}, from older builds, do not: `hacesak inspect` reads their last checkpoint)"
        );
    }
    if dead.is_empty() {
        let _ = writeln!(md, "; none of them had a dead actor at any evaluation.\n");
        return;
    }
    let runs_hit = {
        let mut v: Vec<usize> = dead.iter().map(|d| d.run).collect();
        v.dedup();
        v.len()
    };
    let _ = writeln!(md, "; {runs_hit} had one.\n");
    let _ = writeln!(
        md,
        "| task | variant | seed | level | dead from (episodes) | still dead at the end | final success_hac |"
    );
    let _ = writeln!(md, "|---|---|---:|---:|---:|---|---:|");
    for d in &dead {
        let r = &runs[d.run];
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {:.2} |",
            r.env,
            r.variant,
            r.seed,
            d.level,
            d.first,
            if d.at_end { "yes" } else { "no" },
            r.rows.last().map_or(f64::NAN, |x| x.eval.success_hac)
        );
    }
    md.push('\n');
}

#[cfg(test)]
mod tests {
    use std::path::PathBuf;

    use hacesak_runner::metrics::{EvalResult, LevelRow, MetricsRow};

    use super::*;

    /// A 2-level run whose rows have these `(saturated, goal_sensitivity)` for level 0, level 1 healthy (NaN
    /// where level 0 is: a file of an older build).
    fn run(seed: u64, level0: &[(f64, f64)]) -> RunData {
        let rows = level0
            .iter()
            .enumerate()
            .map(|(i, &(saturated, goal_sensitivity))| MetricsRow {
                train_episodes: 100 * (i + 1),
                env_steps: 0,
                wall_s: 0.0,
                eval: EvalResult { success_hac: 0.25, ..Default::default() },
                train_success: 0.0,
                levels: vec![
                    LevelRow { saturated, goal_sensitivity, ..Default::default() },
                    if saturated.is_nan() {
                        LevelRow { saturated, goal_sensitivity, ..Default::default() }
                    } else {
                        LevelRow { saturated: 0.5, goal_sensitivity: 0.3, ..Default::default() }
                    },
                ],
            })
            .collect();
        RunData {
            dir: PathBuf::from(format!("t__v__{seed}")),
            env: "t".into(),
            variant: "v".into(),
            seed,
            finished: true,
            rows,
        }
    }

    #[test]
    fn dead_levels_are_found_with_when_they_died_and_whether_they_stayed_dead() {
        let healthy = run(0, &[(0.5, 0.3), (0.9, 0.2)]);
        let died = run(1, &[(0.5, 0.3), (0.99, 0.001), (1.0, 0.0)]);
        let came_back = run(2, &[(0.97, 0.005), (0.6, 0.2)]);
        let older = run(3, &[(f64::NAN, f64::NAN)]);
        let runs = [healthy.clone(), died, came_back, older];
        let (dead, unmeasured) = dead_levels(&runs);
        assert_eq!(unmeasured, 1);
        let got: Vec<(u64, usize, usize, bool)> =
            dead.iter().map(|d| (runs[d.run].seed, d.level, d.first, d.at_end)).collect();
        assert_eq!(got, vec![(1, 0, 200, true), (2, 0, 100, false)]);
        let mut md = String::new();
        section(&mut md, &[healthy.clone(), run(1, &[(1.0, 0.0)])]);
        assert!(md.contains("2 of 2 runs have these measures; 1 had one."), "{md}");
        assert!(md.contains("| t | v | 1 | 0 | 100 | yes | 0.25 |"), "{md}");
        let mut md = String::new();
        section(&mut md, &[healthy, run(3, &[(f64::NAN, f64::NAN)])]);
        assert!(md.contains("1 of 2 runs have these measures (the other 1, from older builds"), "{md}");
        assert!(md.contains("none of them had a dead actor"), "{md}");
        assert!(md.contains("more than 95 % of its greedy action components") && md.contains("256 stored states × 16"));
        let mut md = String::new();
        section(&mut md, &[run(3, &[(f64::NAN, f64::NAN)])]);
        assert!(md.contains("None of these 1 runs has the measures"), "{md}");
    }
}
