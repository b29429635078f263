//! What a checkpoint holds of a trainer: writing `checkpoint.bin` from it, restoring it from one, and the checks
//! a checkpoint's counters must pass first. The file's layout is `crate::checkpoint`'s.

use std::path::Path;

use hacesak_hac::agent::Level;
use hacesak_hac::nets::Restored;
use hacesak_hac::replay::ReplayBuffer;

use super::folder::folder_err;
use super::{RunError, Trainer, next_checkpoint};
use crate::checkpoint::{self, CheckpointError, Header, LevelSections, PendingStats, Sections};
use crate::files::write_atomic;
use crate::metrics::parse_metrics_strict;

impl Trainer {
    /// Writes `checkpoint.bin` (atomically); only a trainer that holds its folder's lock writes.
    pub fn checkpoint(&self) -> Result<(), RunError> {
        if self.dir.as_os_str().is_empty() {
            return Ok(());
        }
        self.check_writer()?;
        let levels = self.learner.agent().levels.iter().map(|l| self.level_sections(l)).collect::<Result<_, _>>()?;
        // The metrics rows so far: the checkpoint is written before the results of its evaluation, and a run
        // killed between the two resumes with every row.
        let sections = Sections { levels, metrics: Some(self.metrics_csv().into_bytes()) };
        write_atomic(&self.dir.join("checkpoint.bin"), &checkpoint::encode(self.header(), &sections.encode()))?;
        Ok(())
    }

    /// A level's sections: its networks, its replay rows and its surprise explorer's.
    fn level_sections(&self, l: &Level) -> Result<LevelSections, RunError> {
        let rows = |b: &ReplayBuffer| -> Result<Vec<u8>, RunError> {
            let mut v = Vec::with_capacity(b.len() * b.bytes_per_transition());
            b.write_to(&mut v).map_err(|e| folder_err(&self.dir, "replay", &e))?;
            Ok(v)
        };
        let [actor, critic, actor_adam, critic_adam] = l.nets.to_bytes()?;
        let mut s =
            LevelSections { actor, critic, actor_adam, critic_adam, replay: rows(&l.buffer)?, ..Default::default() };
        if let Some(sp) = &l.surprise {
            s.explorer = sp.nets.to_bytes()?;
            s.held_out = rows(&sp.held_out)?;
        }
        if let Some(x) = &l.shaped {
            (s.explorer, s.held_out) = x.to_bytes();
        }
        Ok(s)
    }

    /// The counters and random streams as they stand, and the statistics gathered since the last metrics row.
    fn header(&self) -> Header {
        let levels = &self.learner.agent().levels;
        Header {
            train_episodes: self.train_episodes,
            env_steps: self.env_steps,
            wall_s: self.wall_s,
            next_eval: self.next_eval,
            train_window: self.window,
            agent_rngs: self.coord.rngs().to_vec(),
            env_rngs: self.batch.rngs().to_vec(),
            level_rngs: levels.iter().map(|l| l.rng.clone()).collect(),
            surprise_stored: levels.iter().map(|l| l.surprise.as_ref().map_or(0, |s| s.stored)).collect(),
            pending: Some(PendingStats {
                updates: levels.iter().map(|l| l.stats).collect(),
                surprise: levels
                    .iter()
                    .map(|l| l.surprise.as_ref().map(|s| s.nets.raw_stats()).unwrap_or_default())
                    .collect(),
                explore: self.coord.explore_stats().to_vec(),
            })
            .filter(PendingStats::is_finite),
            pending_updates: self.learner.due(),
            sections: Vec::new(),
        }
    }

    /// Restores networks, optimiser states, buffers, streams, counters and metrics rows from a checkpoint's
    /// header and sections, checked first against this run.
    pub(super) fn restore(&mut self, path: &Path, h: Header, sections: Vec<Vec<u8>>) -> Result<(), RunError> {
        let k = self.learner.agent().levels.len();
        let corrupt = |msg: String| CheckpointError::Corrupt { path: path.display().to_string(), msg };
        // The level sections the file holds (its metrics rows, where it has them, not counted).
        let held = sections.len() - usize::from(sections.len() == LevelSections::COUNT * k + 1);
        let streams_match =
            h.level_rngs.len() == k && h.agent_rngs.len() == self.coord.len() && h.env_rngs.len() == self.batch.len();
        let Some(sections) = Sections::decode(sections, k).filter(|_| streams_match) else {
            return Err(corrupt(format!(
                "it does not match this run: it holds {held} sections, {} level, {} agent and {} environment streams; \
                 this run needs {} sections ({} per level), {k}, {} and {} (written by another \
                 version of hacesak, or for another configuration?)",
                h.level_rngs.len(),
                h.agent_rngs.len(),
                h.env_rngs.len(),
                LevelSections::COUNT * k,
                LevelSections::COUNT,
                self.coord.len(),
                self.batch.len()
            ))
            .into());
        };
        // A metrics.csv that does not read is refused even where the checkpoint has the rows: it is left as it is.
        let on_disk = self.read_metrics()?;
        let rows = match sections.metrics {
            Some(bytes) => {
                let text = String::from_utf8(bytes).map_err(|_| corrupt("its metrics rows are not UTF-8".into()))?;
                parse_metrics_strict(&text, k).map_err(|e| corrupt(format!("its metrics rows: {e}")))?
            }
            None => on_disk,
        };
        let evaluated = rows.iter().any(|r| r.train_episodes == h.train_episodes);
        self.check_header(&h, evaluated).map_err(|msg| corrupt(format!("its header {msg}")))?;
        for (i, (level, s)) in self.learner.agent_mut().levels.iter_mut().zip(sections.levels).enumerate() {
            let restored = restore_level(level, i, s, &h).map_err(corrupt)?;
            self.weights_only |= restored == Restored::WeightsOnly;
        }
        self.coord.set_rngs(h.agent_rngs);
        self.batch.set_rngs(h.env_rngs);
        self.coord.reset_all();
        self.train_episodes = h.train_episodes;
        self.started = h.train_episodes;
        self.env_steps = h.env_steps;
        self.wall_s = h.wall_s;
        self.next_eval = h.next_eval;
        self.window = h.train_window;
        self.learner.set_due(h.pending_updates);
        if let Some(p) = h.pending.as_ref() {
            for (l, (u, s)) in self.learner.agent_mut().levels.iter_mut().zip(p.updates.iter().zip(&p.surprise)) {
                l.stats = *u;
                if let Some(sp) = l.surprise.as_mut() {
                    sp.nets.set_raw_stats(*s);
                }
            }
            self.coord.set_explore_stats(&p.explore);
        }
        self.next_ckpt = next_checkpoint(h.train_episodes, self.cfg.train.checkpoint_every);
        // Keep the metrics rows up to the checkpoint; later rows will be produced again.
        self.rows = rows.into_iter().filter(|r| r.train_episodes <= h.train_episodes).collect();
        Ok(())
    }

    /// Checks a checkpoint header's counters against each other and this run's configuration, so that a file
    /// with a valid CRC but impossible values (altered, or of another run) is refused instead of trained on.
    /// `evaluated`: whether the run's rows hold an evaluation at the checkpoint's episode.
    fn check_header(&self, h: &Header, evaluated: bool) -> Result<(), String> {
        let n = self.coord.len();
        let c = &self.cfg.train;
        // Every finished episode took at most the task's budget of steps, and each resume (at most one per
        // checkpoint, so per finished episode, and one more) dropped at most `n` episodes in flight.
        let max_steps = (h.train_episodes as u64 + 1)
            .saturating_mul(n as u64 + 1)
            .saturating_mul(self.task.spec().max_actions.max(1) as u64);
        let max_pending = if c.overlap_updates { self.cfg.hac.updates_per_episode.saturating_mul(n) } else { 0 };
        let problems = [
            (
                h.train_episodes > c.episodes,
                format!("says {} episodes, past the run's budget of {}", h.train_episodes, c.episodes),
            ),
            (
                h.env_steps < h.train_episodes as u64 || h.env_steps > max_steps,
                format!(
                    "says {} steps for {} episodes (between {} and {max_steps} are possible)",
                    h.env_steps, h.train_episodes, h.train_episodes
                ),
            ),
            (!(h.wall_s.is_finite() && h.wall_s >= 0.0), format!("says {} s of training", h.wall_s)),
            (
                (evaluated && h.next_eval <= h.train_episodes)
                    || h.next_eval > h.train_episodes.saturating_add(c.eval_every),
                format!(
                    "says the next evaluation is at episode {} after {} episodes, evaluated every {} (it must come \
                     after the last one, at most {} episodes on)",
                    h.next_eval, h.train_episodes, c.eval_every, c.eval_every
                ),
            ),
            (
                h.train_window.0 > h.train_window.1 || h.train_window.1 > h.train_episodes,
                format!(
                    "says {} successes in {} training episodes since the last evaluation (of {} in all)",
                    h.train_window.0, h.train_window.1, h.train_episodes
                ),
            ),
            (
                h.pending_updates > max_pending,
                format!(
                    "says {} updates are due, more than the {max_pending} one round can ask for \
                     (hac.updates_per_episode × train.envs, with train.overlap_updates)",
                    h.pending_updates
                ),
            ),
            (
                h.surprise_stored.iter().any(|&s| s > h.env_steps),
                format!("says more transitions stored ({:?}) than steps taken ({})", h.surprise_stored, h.env_steps),
            ),
        ];
        match problems.into_iter().find(|(bad, _)| *bad) {
            Some((_, msg)) => Err(msg),
            None => Ok(()),
        }
    }
    /// Why a trainer restored from an older build's networks ([`Restored::WeightsOnly`]) does not train.
    pub(super) fn weights_only_error(&self) -> RunError {
        RunError::Folder(format!(
            "{}: this checkpoint holds the burn networks of an older build (DDPG up to commit 302c573, the \
             surprise explorer's up to the native Lewis and Clark): their weights load, so `eval`, `inspect` and \
             `plot-episode` work, but their optimiser states do not, so training cannot resume exactly; resume it \
             with that build",
            self.dir.display()
        ))
    }
    /// The largest checkpoint this run can write: its buffers at capacity and its networks with their
    /// optimiser states ([`hacesak_hac::agent::memory_bytes`]), twice over, plus the header and metrics rows.
    pub(super) fn checkpoint_cap(&self) -> u64 {
        let need = hacesak_hac::agent::memory_bytes(&self.cfg.hac, self.task.spec()).total();
        need.saturating_mul(2).saturating_add(self.metrics_cap()).saturating_add(64 << 20)
    }
}

/// Restores level `i` from its sections and the header's streams and counts: [`Restored::WeightsOnly`] when one
/// of its networks came from an older build's burn networks (weights, no optimiser state).
fn restore_level(level: &mut Level, i: usize, s: LevelSections, h: &Header) -> Result<Restored, String> {
    let LevelSections { actor, critic, actor_adam, critic_adam, replay, explorer, held_out } = s;
    let mut restored =
        level.nets.load_bytes(&[actor, critic, actor_adam, critic_adam]).map_err(|e| format!("level {i}: {e}"))?;
    level.buffer.read_from(&replay).map_err(|e| format!("level {i}: {e}"))?;
    if let Some(sp) = &mut level.surprise {
        if sp.nets.load_bytes(&explorer).map_err(|e| format!("level {i} surprise: {e}"))? == Restored::WeightsOnly {
            restored = Restored::WeightsOnly;
        }
        sp.held_out.read_from(&held_out).map_err(|e| format!("level {i} held-out: {e}"))?;
        sp.stored = h.surprise_stored.get(i).copied().unwrap_or(0);
    }
    if let Some(x) = &mut level.shaped {
        x.load_bytes(&explorer, &held_out).map_err(|e| format!("level {i} surprise: {e}"))?;
    }
    level.rng = h.level_rngs[i].clone();
    Ok(restored)
}
