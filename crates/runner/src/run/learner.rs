//! How a run's levels learn: in place after each episode, or, with `train.overlap_updates`, a round at a time on
//! a background thread while the coordinator goes on acting (ARCHITECTURE.md, "Determinism").

use hacesak_hac::Agent;
use hacesak_hac::agent::{LaggedActor, LearnJob};
use hacesak_hac::coordinator::Levels;
use hacesak_hac::nets::NetError;

use crate::config::TrainConfig;

/// The agent, its levels home or away learning on the background thread, and the round of updates due but not
/// started. A round of the overlap mode becomes due at an episode's end ([`Learner::episodes_ended`]) and starts
/// only after that episode's evaluation and checkpoint ([`Learner::start_due`]), so both see the levels home;
/// a checkpoint records the round as `pending_updates` ([`Learner::due`]), and a resume starts with it.
pub(super) struct Learner {
    agent: Agent,
    /// The round running in the background (the levels went with it), and what acts meanwhile.
    away: Option<(LearnJob, LaggedActor)>,
    /// Updates per level due but not started.
    due: usize,
    /// `train.overlap_updates`.
    overlap: bool,
    /// `train.parallel_levels`.
    parallel: bool,
}

impl Learner {
    /// A learner of `agent` as `train` says (levels in parallel or not, updates overlapped or not).
    pub(super) fn new(agent: Agent, train: &TrainConfig) -> Self {
        Self { agent, away: None, due: 0, overlap: train.overlap_updates, parallel: train.parallel_levels }
    }

    /// The agent. Its levels are home whenever a trainer's method other than [`crate::Trainer::run`] runs.
    pub(super) fn agent(&self) -> &Agent {
        &self.agent
    }

    /// The agent, to change (its levels home, as for [`Learner::agent`]).
    pub(super) fn agent_mut(&mut self) -> &mut Agent {
        &mut self.agent
    }

    /// What the coordinator acts through: the levels, or while they are away the frozen copies of their actors,
    /// which queue what is stored.
    pub(super) fn acting(&mut self) -> &mut dyn Levels {
        match &mut self.away {
            Some((_, lagged)) => lagged,
            None => &mut self.agent,
        }
    }

    /// Episodes ended, with `updates` per level owed for them. In place they run now. Overlapped, the round in
    /// the background (if any) ends here: its levels come home and store what was queued meanwhile; this round
    /// becomes due.
    pub(super) fn episodes_ended(&mut self, updates: usize) -> Result<(), NetError> {
        if self.overlap {
            self.come_home()?;
            self.due = updates;
        } else if updates > 0 {
            self.agent.learn(updates, self.parallel)?;
        }
        Ok(())
    }

    /// Starts the round due, if any: overlapped, on the background thread, the coordinator acting meanwhile with
    /// the policy as it is now; otherwise in place (a round due only comes from a checkpoint of the overlap mode).
    pub(super) fn start_due(&mut self) -> Result<(), NetError> {
        let n = std::mem::take(&mut self.due);
        if n == 0 {
            return Ok(());
        }
        if self.overlap {
            let lagged = self.agent.lagged();
            let job = self.agent.start_learning(n, self.parallel);
            self.away = Some((job, lagged));
            Ok(())
        } else {
            self.agent.learn(n, self.parallel)
        }
    }

    /// Updates per level due but not started (a checkpoint's `pending_updates`).
    pub(super) fn due(&self) -> usize {
        self.due
    }

    /// Sets the round due, from a checkpoint.
    pub(super) fn set_due(&mut self, updates: usize) {
        self.due = updates;
    }

    /// Waits for the round in the background, if any, and stores the transitions queued meanwhile.
    fn come_home(&mut self) -> Result<(), NetError> {
        if let Some((job, mut lagged)) = self.away.take() {
            self.agent.finish_learning(job)?;
            lagged.flush_into(&mut self.agent);
        }
        Ok(())
    }
}
