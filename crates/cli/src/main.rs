//! `hacesak`: train, evaluate and benchmark hierarchical agents.
#![cfg_attr(test, allow(clippy::too_many_lines))]

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};

mod sweep_cmd;

use hacesak_analysis::bench;
use hacesak_runner::config::Overrides;
use hacesak_runner::run::{EXIT_INTERRUPTED, Event, RunError, default_run_dir};
use hacesak_runner::{RunConfig, Trainer, variants};

#[derive(Parser)]
#[command(name = "hacesak", version, about = "Hierarchical Actor-Critic (HAC, HAC-E-SAK) in Rust")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(clap::Args, Clone, Default)]
struct ConfigArgs {
    /// Task (see `hacesak envs`).
    #[arg(long)]
    env: Option<String>,
    /// Variant (see `hacesak variants`).
    #[arg(long)]
    variant: Option<String>,
    /// Seed of every random stream.
    #[arg(long)]
    seed: Option<u64>,
    /// Training episodes.
    #[arg(long)]
    episodes: Option<usize>,
    /// Environments advanced together.
    #[arg(long)]
    envs: Option<usize>,
    /// Threads (environment stepping; level updates with train.parallel_levels).
    #[arg(long)]
    threads: Option<usize>,
    /// A TOML configuration file.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Override one setting, e.g. `--set hac.horizon=12` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
}

#[derive(Subcommand)]
enum Cmd {
    /// Train an agent; writes a run folder with config.toml, metrics.csv, summary.json and checkpoint.bin.
    /// SIGTERM or SIGINT: a checkpoint at the next episode's end, then exit status 75 (resume with --resume).
    Train {
        #[command(flatten)]
        c: ConfigArgs,
        /// Run folder (default: runs/{env}__{variant}__{seed}__{time}).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Continue the run in this folder from its last checkpoint (a run killed before its first checkpoint
        /// starts again from its config.toml). One process writes to a run folder at a time.
        #[arg(long, conflicts_with_all = ["env", "variant", "seed", "envs", "threads", "config", "sets", "out"])]
        resume: Option<PathBuf>,
    },
    /// Evaluate a saved run greedily.
    Eval {
        /// The run folder.
        run_dir: PathBuf,
        /// Greedy episodes.
        #[arg(long, default_value_t = 100)]
        episodes: usize,
    },
    /// List the tasks and their spaces.
    Envs,
    /// List the variants.
    Variants,
    /// List the columns of a run's metrics.csv (a Markdown table: TensorBoard tag, format, what older files
    /// read, meaning).
    Columns,
    /// The configuration reference: every key with its default under each task's preset, its bounds and its
    /// meaning (a Markdown table). With a configuration's flags (`--env`, `--variant`, `--set`, `--config`, …),
    /// that configuration's resolved values instead.
    Config {
        #[command(flatten)]
        c: ConfigArgs,
    },
    /// Draw where training explores on point-four-rooms (PNG heat map with the walls) and print coverage.
    /// `--variant all` draws every variant side by side, in the order of `hacesak variants`.
    Explore {
        #[command(flatten)]
        c: ConfigArgs,
        /// The PNG to write.
        #[arg(long, default_value = "explore.png")]
        out: PathBuf,
    },
    /// Draw one greedy episode of a trained run as a PNG: a top-down view (walls, path, end goal, subgoals as
    /// they were set) for the Ant tasks and point-four-rooms; traces of each end-goal dimension over time
    /// (achieved, goal band, subgoals) for UR5 and the pendulum, and for the ring and the highway with the
    /// subgoal dimensions in panels of their own.
    PlotEpisode {
        /// The run folder (its latest checkpoint is used).
        run_dir: PathBuf,
        /// The PNG to write (default: NAME-episode.png in the current folder, NAME the run folder's name; a
        /// reader writes nothing into a run folder).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Seed of the evaluation episode (default: the run's seed: its first evaluation episode).
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Check the health of a run's levels from its last checkpoint (nothing is written): per level, the share
    /// of reached-goal (reward 0) and penalty transitions in its buffer, and on stored states and goals the
    /// share of saturated actor outputs, how much the action depends on the goal, and the mean Q. Flags dead
    /// actors (saturated and blind to the goal), and says at how many of the run's evaluations training found
    /// each level's actor dead, and first when.
    Inspect {
        /// The run folder.
        run_dir: PathBuf,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Simulate one ring episode (after the warm-up) with a hand-designed AV controller or a trained policy;
    /// write trajectory.csv, time-space.png and summary.json.
    Simulate {
        /// The road: `ring` or `highway`.
        #[arg(long, default_value = "ring")]
        env: String,
        /// Steps to record (default: the horizon, 1000).
        #[arg(long)]
        steps: Option<usize>,
        /// A trained run on the ring or the highway: its greedy policy drives the AVs.
        #[arg(long)]
        policy: Option<PathBuf>,
        /// `human` (all-human driving), `hold`, `follower-stopper[=U]`, `pi-saturation`, `proportional[=U[,K[,T]]]`,
        /// `idm[=T]`, each but human and hold with an optional `@av` (through the road's own ±max_accel, the
        /// learned AV's interface) or `@A` (±A m/s²); U in m/s or `0.9x` (× v_eq); or `all` (human, hold and
        /// follower-stopper, each into its own folder). See `docs/research/traffic-bar.md`.
        #[arg(long, default_value = "human")]
        controller: String,
        /// Seed of the episode (the first evaluation episode of a run with this seed).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// A road parameter for the controllers, e.g. `--set env.ring.noise=0.3` or
        /// `--set env.highway.end_speed=7` (repeatable; a policy drives on its own run's road).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
    },
    /// Run an experiment: tasks × variants × seeds, several runs at once, resumable (see experiments/).
    Sweep(SweepArgs),
    /// Aggregate the runs under a folder: Figure-3 plots (SVG and PNG), final-success tables with IQM, bootstrap
    /// intervals and the probability that HAC-E-SAK beats each variant, and one CSV of every evaluation.
    Report {
        /// A sweep's folder, or any folder holding run folders.
        runs_dir: PathBuf,
        /// Output folder (default: RUNS_DIR/report; for a single run folder, NAME-report in the current folder;
        /// an existing folder must be empty or a report's own).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Reference controllers to draw on the plots of the task's own success: a CSV file with the header
        /// `env,name,success_task` (e.g. from `scripts/research/traffic-bar.py … --baselines FILE`).
        #[arg(long)]
        baselines: Option<PathBuf>,
        /// Learning curves from elsewhere to draw on the plots against episodes: a CSV file with the header
        /// `env,name,measure,train_episodes,success`, one row per point (e.g.
        /// `docs/data/references/hac-authors.csv`: HAC's authors' logged Ant Four Rooms curve).
        #[arg(long)]
        references: Option<PathBuf>,
    },
    /// Measure training throughput and its breakdown, batched policy cost and replay memory.
    Bench {
        #[command(flatten)]
        c: ConfigArgs,
        /// Tasks to measure (default: pendulum and point-four-rooms).
        #[arg(long = "task", value_delimiter = ',')]
        tasks: Vec<String>,
        /// Environment counts to measure.
        #[arg(long = "n", value_delimiter = ',', default_values_t = vec![1usize, 8, 64])]
        ns: Vec<usize>,
        /// Write the results as JSON to this file too.
        #[arg(long)]
        json: Option<PathBuf>,
    },
}

/// `hacesak sweep`'s arguments.
#[derive(clap::Args)]
struct SweepArgs {
    /// The experiment file (TOML).
    experiment: PathBuf,
    /// Runs at once (default: one per core).
    #[arg(long)]
    jobs: Option<usize>,
    /// Output folder (default: runs/NAME).
    #[arg(long)]
    out: Option<PathBuf>,
    /// List the runs and their state without running anything.
    #[arg(long)]
    dry_run: bool,
    /// Run only this task (repeat for several; default: all).
    #[arg(long = "task", value_name = "ENV")]
    tasks: Vec<String>,
    /// Run only this variant (repeat for several; default: all).
    #[arg(long = "variant", value_name = "VARIANT")]
    variants: Vec<String>,
    /// Run only these seeds: `3`, `0-4` or `1,5,7` (repeat for several; default: all).
    #[arg(long = "seed", value_name = "SEEDS")]
    seeds: Vec<String>,
    /// Submit the unfinished runs to Slurm as job arrays (one task per run) and return; with --dry-run, only
    /// write the batch scripts (into OUT/slurm/).
    #[arg(long, conflicts_with_all = ["status", "cancel", "jobs"])]
    slurm: bool,
    /// Slurm partition (with --slurm).
    #[arg(long, requires = "slurm")]
    partition: Option<String>,
    /// Slurm time limit of each task, e.g. 04:00:00 (with --slurm; a task's `slurm_time` overrides it). A run
    /// near the limit checkpoints and its task requeues itself.
    #[arg(long, requires = "slurm")]
    time: Option<String>,
    /// At most this many array tasks at once (with --slurm).
    #[arg(long, requires = "slurm")]
    max_running: Option<usize>,
    /// One more `sbatch` argument, e.g. --sbatch-arg=--mem=4G (with --slurm; repeatable).
    #[arg(long = "sbatch-arg", requires = "slurm", allow_hyphen_values = true)]
    sbatch_args: Vec<String>,
    /// Seconds before the time limit at which a run is told to checkpoint (with --slurm).
    #[arg(long, requires = "slurm", default_value_t = 300)]
    lead: u32,
    /// Print where every run stands (finished, running, pending, interrupted, failed, not started), from the
    /// run folders and Slurm's queue.
    #[arg(long, conflicts_with_all = ["cancel", "dry_run", "jobs"])]
    status: bool,
    /// Cancel the experiment's Slurm jobs (runs keep their last checkpoints).
    #[arg(long, conflicts_with_all = ["dry_run", "jobs"])]
    cancel: bool,
    /// Run one run of the experiment in this process, by the sweep's rules (what an array task runs).
    #[arg(long, hide = true, conflicts_with_all = ["slurm", "status", "cancel", "dry_run", "jobs"])]
    run_one: Option<String>,
}

fn overrides(c: &ConfigArgs) -> Result<Overrides> {
    let mut o = Overrides::default();
    if let Some(p) = &c.config {
        let text = hacesak_runner::files::read_text(p, hacesak_runner::files::MAX_TEXT_BYTES)
            .context("cannot read the config file")?;
        o.file = Some((p.display().to_string(), text));
    }
    let s = |v: &str| toml::Value::String(v.to_string());
    // A number beyond its key's limit is refused naming the flag, never clamped (a seed beyond the largest
    // would have run another seed).
    let i = |flag: &str, v: u64, max: u64, what: &str| {
        if v > max {
            bail!("--{flag} {v}: more than the {what}, {max}");
        }
        Ok(toml::Value::Integer(i64::try_from(v).context("an integer beyond TOML's")?))
    };
    if let Some(v) = &c.env {
        o.flags.push(("env".into(), s(v)));
    }
    if let Some(v) = &c.variant {
        o.flags.push(("variant".into(), s(v)));
    }
    if let Some(v) = c.seed {
        o.flags.push(("seed".into(), i("seed", v, hacesak_runner::config::MAX_SEED, "largest seed")?));
    }
    let limit = |n: usize| n as u64;
    if let Some(v) = c.episodes {
        let max = limit(hacesak_runner::config::MAX_EPISODES);
        o.flags.push(("train.episodes".into(), i("episodes", v as u64, max, "limit")?));
    }
    if let Some(v) = c.envs {
        o.flags.push(("train.envs".into(), i("envs", v as u64, limit(hacesak_runner::config::MAX_ENVS), "limit")?));
    }
    if let Some(v) = c.threads {
        let max = limit(hacesak_runner::config::MAX_THREADS);
        o.flags.push(("train.threads".into(), i("threads", v as u64, max, "limit")?));
    }
    o.sets = c.sets.clone();
    Ok(o)
}

fn progress_printer(total: usize) -> impl FnMut(Event<'_>) {
    let tty = std::io::stderr().is_terminal();
    let bar = tty.then(|| {
        let b = ProgressBar::new(total as u64);
        b.set_style(
            ProgressStyle::with_template("{bar:30} {pos}/{len} episodes  {msg}  [{elapsed_precise} < {eta_precise}]")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b
    });
    let mut success = f64::NAN;
    // Under a sweep, one `@episodes N` line per change on stdout feeds the sweep's progress bar.
    let sweep = std::env::var_os(hacesak_runner::sweep::PROGRESS_ENV).is_some();
    let mut last = usize::MAX;
    // Which levels' actors were dead at the last evaluation: a warning is printed when that changes.
    let mut dead: Vec<bool> = Vec::new();
    move |ev| match ev {
        Event::Episodes { done, actions_per_s, .. } => {
            if sweep && done != last {
                use std::io::Write;
                last = done;
                let mut out = std::io::stdout().lock();
                let _ = writeln!(out, "@episodes {done}");
                let _ = out.flush();
            }
            if let Some(b) = &bar {
                b.set_position(done as u64);
                b.set_message(format!("success {success:.2}  {actions_per_s:.0} actions/s"));
            }
        }
        Event::Eval(r) => {
            success = r.eval.success_hac;
            let line = format!(
                "episodes {:>6}  steps {:>9}  success_hac {:.2}  success_final_l2 {:.2}  return {:>8.1}  {:.0} actions/s",
                r.train_episodes,
                r.env_steps,
                r.eval.success_hac,
                r.eval.success_final_l2,
                r.eval.mean_return,
                r.env_steps as f64 / r.wall_s.max(1e-9)
            );
            let say = |line: String| match &bar {
                Some(b) => b.println(line),
                None => eprintln!("{line}"),
            };
            say(line);
            dead.resize(r.levels.len(), false);
            for (i, (l, was)) in r.levels.iter().zip(dead.iter_mut()).enumerate() {
                if l.dead_actor() != *was {
                    *was = l.dead_actor();
                    say(dead_actor_line(i, r.train_episodes, l));
                }
            }
        }
    }
}

/// The warning when a level's actor dies (or the note when it comes back), at an evaluation.
fn dead_actor_line(level: usize, episodes: usize, l: &hacesak_runner::run::LevelRow) -> String {
    if l.dead_actor() {
        format!(
            "warning: level {level}'s actor is dead at {episodes} episodes: saturated {:.3}, goal sensitivity {:.4}; \
             it sends one command whatever its goal, and its updates can hardly move it again (`hacesak inspect` \
             on the run folder shows it; docs/guide/troubleshooting.md)",
            l.saturated, l.goal_sensitivity
        )
    } else {
        format!(
            "level {level}'s actor depends on its goal again at {episodes} episodes: saturated {:.3}, goal \
             sensitivity {:.4}",
            l.saturated, l.goal_sensitivity
        )
    }
}

/// A flag that the first SIGTERM or SIGINT sets, for a run or a sweep to stop at its next safe point with a
/// checkpoint; a second one ends the process at once (status 128 + the signal's number).
pub(crate) fn interrupt_flag() -> Result<Arc<AtomicBool>> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let flag = Arc::new(AtomicBool::new(false));
    for sig in [SIGTERM, SIGINT] {
        // The shutdown is registered first, so that the signal that sets the flag does not also end the process.
        signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, Arc::clone(&flag))
            .and_then(|_| signal_hook::flag::register(sig, Arc::clone(&flag)))
            .context("cannot install the SIGTERM/SIGINT handlers")?;
    }
    Ok(flag)
}

fn train(c: ConfigArgs, out: Option<PathBuf>, resume: Option<PathBuf>) -> Result<()> {
    let cancel = interrupt_flag()?;
    let t = match resume {
        Some(dir) => Trainer::resume(dir, c.episodes)?,
        None => {
            let cfg = RunConfig::resolve(&overrides(&c)?)?;
            let dir = out.unwrap_or_else(|| default_run_dir(&PathBuf::from("runs"), &cfg));
            Trainer::create(cfg, dir)?
        }
    };
    train_with(t, cancel)
}

/// Trains `t` to its budget, printing progress, stopping with a checkpoint when `cancel` is set.
pub(crate) fn train_with(mut t: Trainer, cancel: Arc<AtomicBool>) -> Result<()> {
    let cfg = t.config().clone();
    if t.restarted() {
        eprintln!("{}: no checkpoint yet; starting the run again from its config.toml", t.dir().display());
    }
    eprintln!(
        "training {} / {} / seed {} : {} levels, H = {}, {} episodes, {} envs -> {}",
        cfg.env,
        cfg.variant,
        cfg.seed,
        cfg.levels,
        cfg.hac.horizons_text(),
        cfg.train.episodes,
        cfg.train.envs,
        t.dir().display()
    );
    t.set_cancel(cancel);
    let s = t.run(true, &mut progress_printer(cfg.train.episodes))?;
    println!(
        "done: {} episodes, {} steps, {:.1} s, {:.0} actions/s; final success_hac {:.2}, success_final_l2 {:.2}",
        s.train_episodes, s.env_steps, s.wall_s, s.actions_per_s, s.final_success_hac, s.final_success_final_l2
    );
    println!("curve:   {} (data: {})", t.dir().join("curve.svg").display(), t.dir().join("metrics.csv").display());
    println!("summary: {}", t.dir().join("summary.json").display());
    Ok(())
}

fn bench_cmd(c: ConfigArgs, tasks: Vec<String>, ns: Vec<usize>, json: Option<PathBuf>) -> Result<()> {
    let tasks = if tasks.is_empty() { vec!["pendulum".to_string(), "point-four-rooms".to_string()] } else { tasks };
    let plan = bench::Plan { tasks, ns, episodes: c.episodes, threads: c.threads.unwrap_or(1) };
    // A file at --json is replaced only when it is an earlier bench's output.
    let earlier_bench = |head: &[u8]| {
        let head = String::from_utf8_lossy(head);
        head.starts_with('[')
            && ["\"Task\": {", "\"RingSimulation\": {", "\"HighwaySimulation\": {", "\"Explorers\": {"]
                .iter()
                .any(|k| head.contains(k))
    };
    if let Some(p) = &json {
        hacesak_runner::files::check_output_file(p, &earlier_bench)?;
    }
    let sections = bench::run(&overrides(&c)?, &plan, &mut print_bench_section)?;
    if let Some(p) = json {
        hacesak_runner::files::write_atomic(&p, serde_json::to_string_pretty(&sections)?.as_bytes())?;
    }
    Ok(())
}

/// Prints one section of `hacesak bench`'s results.
fn print_bench_section(s: &bench::Section) {
    match s {
        bench::Section::RingSimulation(r) => print_ring(r),
        bench::Section::HighwaySimulation(h) => print_highway(h),
        bench::Section::Task(t) => print_task(t),
        bench::Section::Explorers(x) => print_explorers(x),
    }
}

/// Prints `hacesak bench`'s section on the ring's simulation speed, natively and in SUMO.
fn print_ring(r: &bench::RingSimulation) {
    println!("== ring simulation (22 vehicles, all-human, noise on)");
    println!("native, 1 ring, 1 core: {:.0} ring-steps/s", r.native_1);
    println!(
        "native, 1024 rings, 1 core: {:.0} ring-steps/s; on {} threads: {:.0}",
        r.native_1024_1core, r.threads, r.native_1024
    );
    match r.sumo_traci {
        Some(s) => println!(
            "SUMO + TraCI, 1 ring: {s:.0} ring-steps/s; native / SUMO per core = {:.0}x (1 ring), {:.0}x (1024 rings)",
            r.native_1 / s,
            r.native_1024_1core / s
        ),
        None => {
            println!("SUMO + TraCI: not measured (SUMO or python3 missing; scripts/setup/setup-sumo.sh installs it)")
        }
    }
}

/// Prints `hacesak bench`'s section on the highway's simulation speed.
fn print_highway(h: &bench::HighwaySimulation) {
    println!("== highway simulation (all-human, noise on, {:.0} vehicles on the road)", h.vehicles);
    println!(
        "native, 1 road, 1 core: {:.0} highway-steps/s ({:.1} M vehicle-steps/s)",
        h.native_1,
        h.native_1 * h.vehicles / 1e6
    );
    println!(
        "native, 64 roads, 1 core: {:.0} highway-steps/s; on {} threads: {:.0}",
        h.native_64_1core, h.threads, h.native_64
    );
}

/// Prints `hacesak bench`'s section on a task's physics, training throughput, policy cost and replay memory.
fn print_task(t: &bench::TaskBench) {
    println!(
        "== {}: {} levels, H = {}, batch {}, {} updates/episode, hidden {:?}",
        t.task, t.levels, t.horizon, t.batch_size, t.updates_per_episode, t.hidden
    );
    if let Some(p) = &t.physics {
        println!(
            "physics, one core: raw mj_step {:.0} actions/s, environment step {:.0} actions/s: overhead {:+.1}%",
            p.raw_actions_per_s,
            p.env_actions_per_s,
            100.0 * p.overhead
        );
    }
    println!(
        "{:>5} {:>9} {:>11} {:>7} {:>7} {:>8} {:>7} {:>12}   µs per step: env policy other updates",
        "n", "episodes", "actions/s", "env", "policy", "updates", "other", "other/no-upd",
    );
    for r in &t.training {
        if let Some(p) = t.physics_batch.iter().find(|p| p.n == r.envs) {
            println!(
                "      physics only, {} envs on {} threads: {:.0} actions/s; training / physics = {:.2}",
                p.n, p.threads, p.physics_actions_per_s, p.training_over_physics
            );
        }
        let u = r.us_per_step;
        println!(
            "{:>5} {:>9} {:>11.0} {:>6.1}% {:>6.1}% {:>7.1}% {:>6.1}% {:>11.1}%   {:>7.2} {:>6.2} {:>5.2} {:>7.1}",
            r.envs,
            r.episodes,
            r.actions_per_s,
            100.0 * r.env_share,
            100.0 * r.policy_share,
            100.0 * r.update_share,
            100.0 * r.bookkeeping_share,
            100.0 * r.bookkeeping_share_of_step,
            u[0],
            u[1],
            u[2],
            u[3]
        );
    }
    let p = &t.policy;
    println!(
        "policy: one batched call for 64 envs {:.1} µs, one single call {:.1} µs; 64-batch / 8 singles = {:.2}",
        p.batched_64_us, p.single_us, p.ratio_64_vs_8_singles
    );
    for (i, m) in t.replay.iter().enumerate() {
        println!(
            "replay level {i}: capacity {}, {} bytes/transition stored, {} bytes raw f32 payload",
            m.capacity, m.bytes_per_transition, m.raw_bytes
        );
    }
}

/// Prints `hacesak bench`'s section on the synchronized variants' throughput and Lewis's cost.
fn print_explorers(x: &bench::ExplorerBench) {
    println!("== explorers on point-four-rooms (synchronized variants, n = 1)");
    println!("{:<10} {:>11} {:>16} {:>14}", "variant", "actions/s", "policy µs/step", "µs/update");
    for (v, r) in &x.variants {
        println!("{v:<10} {:>11.0} {:>16.2} {:>14.0}", r.actions_per_s, r.us_per_step[1], r.us_per_update);
    }
    for l in &x.lewis {
        println!(
            "hac-e-sak level 0, {} rows: actor {:.2} µs, Lewis {:.2} µs ({:.2}x; multiply-adds {:.2}x); one \
             Lewis/Clark step on {} transitions {:.0} µs{}",
            l.n,
            l.actor_us,
            l.lewis_us,
            l.time_ratio,
            l.macs_ratio,
            x.surprise_batch,
            l.step_us,
            if l.record_us.is_finite() {
                format!("; recording one executed row {:.2} µs", l.record_us)
            } else {
                String::new()
            }
        );
    }
}

fn explore_cmd(mut c: ConfigArgs, out: PathBuf) -> Result<()> {
    // Checked before anything trains: a path that may not be written is said at once.
    hacesak_runner::files::check_output_file(&out, &hacesak_runner::files::is_our_png)?;
    if c.episodes.is_none() {
        c.episodes = Some(50);
    }
    let names: Vec<String> = match c.variant.as_deref() {
        Some("all") => variants::names().iter().map(|s| s.to_string()).collect(),
        Some(v) => vec![v.to_string()],
        None => vec!["hac-2l".to_string()],
    };
    let mut maps = Vec::new();
    let (mut episodes, mut seed) = (0, 0);
    for v in &names {
        let mut cv = c.clone();
        cv.variant = Some(v.clone());
        if cv.env.is_none() {
            cv.env = Some("point-four-rooms".into());
        }
        let cfg = RunConfig::resolve(&overrides(&cv)?)?;
        let map = hacesak_analysis::explore_map::record(&cfg)?;
        println!("{v:<10} {} training episodes, seed {}: coverage {:.3}", cfg.train.episodes, cfg.seed, map.coverage());
        episodes = cfg.train.episodes;
        seed = cfg.seed;
        maps.push((format!("{v}: coverage {:.3}", map.coverage()), map));
    }
    let title = format!(
        "point-four-rooms: positions visited in the first {episodes} training episodes, seed {seed} (axes in m)"
    );
    hacesak_analysis::explore_map::write_png(&out, &maps, &title)?;
    println!("map: {} (panels left to right: {})", out.display(), names.join(", "));
    Ok(())
}

/// `hacesak config`: the reference, or one configuration's values.
fn config_cmd(c: &ConfigArgs) -> Result<()> {
    use hacesak_runner::config::keys;
    let o = overrides(c)?;
    if o.file.is_none() && o.flags.is_empty() && o.sets.is_empty() {
        print!("{}", keys::reference()?);
    } else {
        print!("{}", keys::values(&RunConfig::resolve(&o)?)?);
    }
    Ok(())
}

fn run() -> Result<()> {
    match Cli::parse().cmd {
        Cmd::Train { c, out, resume } => train(c, out, resume),
        Cmd::Eval { run_dir, episodes } => eval_cmd(run_dir, episodes),
        Cmd::Envs => envs_cmd(),
        Cmd::Columns => {
            print!("{}", hacesak_runner::metrics::columns_markdown());
            Ok(())
        }
        Cmd::Config { c } => config_cmd(&c),
        Cmd::Variants => {
            for v in variants::VARIANTS {
                println!("{:<10} {}", v.name, v.description);
            }
            println!("\n{}", variants::RULE);
            Ok(())
        }
        Cmd::Bench { c, tasks, ns, json } => bench_cmd(c, tasks, ns, json),
        Cmd::Sweep(a) => sweep(a),
        Cmd::Report { runs_dir, out, baselines, references } => report_cmd(runs_dir, out, baselines, references),
        Cmd::Explore { c, out } => explore_cmd(c, out),
        Cmd::Simulate { env, steps, policy, controller, seed, sets, out } => {
            simulate_cmd(env, steps, policy, controller, seed, sets, out)
        }
        Cmd::Inspect { run_dir, json } => inspect_cmd(run_dir, json),
        Cmd::PlotEpisode { run_dir, out, seed } => plot_episode_cmd(run_dir, out, seed),
    }
}

/// `hacesak eval`: greedy episodes of a saved run.
fn eval_cmd(run_dir: PathBuf, episodes: usize) -> Result<()> {
    if episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    let (cfg, r) = hacesak_runner::eval_run(&run_dir, episodes)?;
    println!(
        "{} / {} / seed {}: {} greedy episodes: success_hac {:.3}, success_final_l2 {:.3}, mean return {:.1}, mean steps {:.1}",
        cfg.env, cfg.variant, cfg.seed, episodes, r.success_hac, r.success_final_l2, r.mean_return, r.mean_steps
    );
    Ok(())
}

/// `hacesak envs`: the tasks and their dimensions.
fn envs_cmd() -> Result<()> {
    for (name, desc) in hacesak_envs::list() {
        let t = hacesak_envs::make(&name)?;
        let s = t.spec();
        println!("{name:<18} {desc}");
        println!(
            "{:<18} state {}, action {} in [{:?}, {:?}], end goal {} (thr {:?}), subgoal {} (thr {:?}), budget {} actions",
            "",
            s.state_dim,
            s.action_dim,
            s.action_low,
            s.action_high,
            s.end_goal_dim,
            s.end_goal_thresholds,
            s.subgoal_dim,
            s.subgoal_thresholds,
            s.max_actions
        );
    }
    Ok(())
}

/// `hacesak sweep`: run, resume, submit, inspect or cancel an experiment's sweep.
fn sweep(a: SweepArgs) -> Result<()> {
    let SweepArgs {
        experiment,
        jobs,
        out,
        dry_run,
        tasks,
        variants,
        seeds,
        slurm,
        partition,
        time,
        max_running,
        sbatch_args,
        lead,
        status,
        cancel,
        run_one,
    } = a;
    let seeds = seeds.iter().map(|s| sweep_cmd::parse_seeds(s)).collect::<Result<Vec<_>>>()?.concat();
    let subset = (&tasks[..], &variants[..], &seeds[..]);
    if let Some(name) = run_one {
        sweep_cmd::run_one(&experiment, out, &name)
    } else if status {
        sweep_cmd::status_cmd(&experiment, out, subset)
    } else if cancel {
        sweep_cmd::cancel_cmd(&experiment, out)
    } else if slurm {
        let opts = hacesak_runner::slurm::SlurmOptions { partition, time, max_running, sbatch_args, lead_s: lead };
        sweep_cmd::slurm_submit(&experiment, out, subset, &opts, dry_run)
    } else {
        sweep_cmd::sweep_cmd(&experiment, jobs, out, dry_run, subset)
    }
}

/// `hacesak report`: the tables and plots of a folder of runs.
fn report_cmd(
    runs_dir: PathBuf,
    out: Option<PathBuf>,
    baselines: Option<PathBuf>,
    references: Option<PathBuf>,
) -> Result<()> {
    use hacesak_analysis::report::{Overlays, read_baselines, read_references};
    let overlays = Overlays {
        baselines: baselines.map(|b| read_baselines(&b)).transpose()?.unwrap_or_default(),
        references: references.map(|r| read_references(&r)).transpose()?.unwrap_or_default(),
    };
    let r = hacesak_analysis::report::report_with(&runs_dir, out.as_deref(), &overlays)?;
    println!("report: {} runs, tasks {}; {} files:", r.runs, r.tasks.join(", "), r.files.len());
    for f in &r.files {
        println!("  {}", f.display());
    }
    if r.png_skipped {
        println!("(PNG plots skipped: no DejaVu or Liberation Sans font found; `apt-get install fonts-dejavu-core`)");
    }
    Ok(())
}

/// `hacesak simulate`: traffic episodes driven by controllers or a trained policy.
fn simulate_cmd(
    env: String,
    steps: Option<usize>,
    policy: Option<PathBuf>,
    controller: String,
    seed: u64,
    sets: Vec<String>,
    out: PathBuf,
) -> Result<()> {
    use hacesak_analysis::simulate::{plan, simulate};
    let (road, runs) = plan(&env, &sets, policy, &controller, steps, &out)?;
    println!(
        "{:<40} {:>7} {:>6} {:>6} {:>11} {:>9} {:>8} {:>9}",
        "driver", "length", "goal v", "steps", "mean speed", "last 100", "spread", "success"
    );
    for (d, dir) in runs {
        let s = simulate(&d, &road, seed, steps, &dir)?;
        println!(
            "{:<40} {:>7.0} {:>6.2} {:>6} {:>11.3} {:>9.3} {:>8.3} {:>9}{}",
            s.driver,
            s.length,
            s.goal_speed,
            s.steps,
            s.mean_speed,
            s.mean_speed_last_100,
            s.speed_spread,
            s.success,
            if s.collision { "  (collision)" } else { "" }
        );
        println!("{:<40} -> {}", "", dir.display());
    }
    Ok(())
}

/// `hacesak inspect`: a run's last checkpoint, level by level.
fn inspect_cmd(run_dir: PathBuf, json: bool) -> Result<()> {
    let (episodes, health) = hacesak_analysis::inspect::inspect(&run_dir)?;
    if json {
        let v = serde_json::json!({ "train_episodes": episodes, "levels": health });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!("{}: checkpoint at {episodes} training episodes", run_dir.display());
    println!(
        "{:>5} {:>9} {:>8} {:>8} {:>9} {:>16} {:>8}",
        "level", "buffer", "reward0", "penalty", "saturated", "goal_sensitivity", "mean_q"
    );
    for h in &health {
        println!(
            "{:>5} {:>9} {:>8.3} {:>8.3} {:>9.3} {:>16.4} {:>8.2}{}",
            h.level,
            h.buffer,
            h.reward0,
            h.penalty,
            h.saturated,
            h.goal_sensitivity,
            h.mean_q,
            if h.dead_actor() {
                format!(
                    "  dead actor: saturated and blind to its goal, always about {:?}",
                    h.mean_action.iter().map(|a| (a * 100.0).round() / 100.0).collect::<Vec<_>>()
                )
            } else {
                String::new()
            }
        );
    }
    for h in health.iter().filter(|h| h.probed > 0) {
        let first = h.dead_at.first().map_or(String::new(), |e| format!(", first at {e} episodes"));
        println!("level {} in training: dead at {} of {} evaluations{first}", h.level, h.dead_at.len(), h.probed);
    }
    for h in &health {
        if let Some(x) = &h.surprise {
            let [e, u, g, t] = x.choosers;
            println!(
                "level {} surprise explorer (revision 3): {} training and {} held-out executed rows (explorer {e:.2}, \
                 uniform {u:.2}, greedy fallback {g:.2}, test {t:.2}); Clark's held-out error {:.4}; on sampled \
                 states, disagreement at Lewis's proposals / Gaussian ones {:.3}, entropy of the shaping {:.2}, \
                 mean noise scale per axis {:?}",
                h.level,
                x.train_rows,
                x.held_out_rows,
                x.held_out_error,
                x.disagreement_ratio,
                x.entropy,
                x.mean_scale.iter().map(|v| (v * 100.0).round() / 100.0).collect::<Vec<_>>()
            );
        }
    }
    Ok(())
}

/// `hacesak plot-episode`: one greedy episode's picture.
fn plot_episode_cmd(run_dir: PathBuf, out: Option<PathBuf>, seed: Option<u64>) -> Result<()> {
    let out = out.unwrap_or_else(|| {
        let name = run_dir.canonicalize().ok().and_then(|d| d.file_name().map(|n| n.to_string_lossy().into_owned()));
        PathBuf::from(format!("{}-episode.png", name.unwrap_or_else(|| "run".into())))
    });
    // Checked before the episode is played: a path that may not be written is said at once.
    hacesak_runner::files::check_output_file(&out, &hacesak_runner::files::is_our_png)?;
    let trace = hacesak_analysis::episode_plot::record(&run_dir, seed)?;
    hacesak_analysis::episode_plot::write_png(&trace, &out)?;
    println!(
        "{}: one greedy episode, {} steps, {}; subgoals set: {}; picture: {}",
        trace.env,
        trace.achieved.len(),
        if trace.success { "reached the end goal" } else { "did not reach the end goal" },
        trace
            .subgoals
            .iter()
            .enumerate()
            .map(|(l, g)| format!("level {} {}", l + 1, 1 + g.windows(2).filter(|w| w[0] != w[1]).count().min(g.len())))
            .collect::<Vec<_>>()
            .join(", "),
        out.display()
    );
    Ok(())
}

fn main() -> ExitCode {
    // Output piped into `head` and the like: end quietly when the reader goes away, as Unix tools do, instead
    // of panicking on the broken pipe.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // One line of bounded length, whatever the error quotes.
            eprintln!("error: {}", hacesak_runner::config::one_line(&format!("{e:#}")));
            let interrupted = matches!(e.downcast_ref::<RunError>(), Some(RunError::Interrupted { .. }))
                || matches!(
                    e.downcast_ref::<hacesak_runner::sweep::SweepError>(),
                    Some(hacesak_runner::sweep::SweepError::Interrupted { .. })
                );
            if interrupted { ExitCode::from(EXIT_INTERRUPTED) } else { ExitCode::FAILURE }
        }
    }
}
