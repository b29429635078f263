//! Checkpoint files: one self-checking binary file per run, replaced atomically.
//!
//! Layout: the magic `HACESAK\x01`, a little-endian `u64` header length, a JSON header ([`Header`]: counters,
//! random streams, section lengths), the sections ([`Sections`]: per level, bottom first, the ten of
//! [`LevelSections`]; then the metrics rows), and a CRC-32 of everything before it. A truncated or altered file
//! fails the length or CRC check and is reported as corrupt; nothing is loaded from it.

use std::path::Path;

use serde::{Deserialize, Serialize};

use hacesak_env::Rng;

const MAGIC: &[u8; 8] = b"HACESAK\x01";

/// Errors reading or writing checkpoints and other run files.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// The file could not be read or written.
    #[error("{path}: {}", crate::files::io_reason(err))]
    Io {
        /// The file.
        path: String,
        /// The OS error (in the message, and not repeated as a source).
        err: std::io::Error,
    },
    /// The file is not a valid checkpoint.
    #[error("{path}: corrupt checkpoint ({msg})")]
    Corrupt {
        /// The file.
        path: String,
        /// What is wrong.
        msg: String,
    },
}

/// Counters and random streams of a run at a checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// Training episodes finished.
    pub train_episodes: usize,
    /// Primitive environment steps in training.
    pub env_steps: u64,
    /// Seconds of training so far.
    pub wall_s: f64,
    /// Training episodes at which the next evaluation is due.
    pub next_eval: usize,
    /// Successful training episodes since the last evaluation, and all since then.
    pub train_window: (usize, usize),
    /// Mini-agent streams of the training coordinator.
    pub agent_rngs: Vec<Rng>,
    /// Training environments' streams.
    pub env_rngs: Vec<Rng>,
    /// Levels' minibatch streams.
    pub level_rngs: Vec<Rng>,
    /// Per level, transitions stored so far by a surprise explorer (decides which go to the held-out set).
    #[serde(default)]
    pub surprise_stored: Vec<u64>,
    /// The statistics accumulated since the last metrics row, so that the first row after a resume covers
    /// the same episodes as it would have without the interruption (absent in older files, or when some value
    /// was not finite: that row then covers the episodes since the checkpoint only).
    #[serde(default)]
    pub pending: Option<PendingStats>,
    /// Updates per level due but not yet run (`train.overlap_updates`: the round that starts right after the
    /// checkpoint); a resume runs them first.
    #[serde(default)]
    pub pending_updates: usize,
    /// Section lengths in bytes, in order.
    pub sections: Vec<u64>,
}

/// Per level (bottom first): the sums behind a metrics row's columns, since the previous row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PendingStats {
    /// Update statistics (sums and count).
    pub updates: Vec<hacesak_hac::nets::UpdateStats>,
    /// Surprise explorers' statistics (sums and count; zero for other explorers).
    pub surprise: Vec<hacesak_hac::surprise::SurpriseStats>,
    /// Exploration counters.
    pub explore: Vec<hacesak_hac::coordinator::ExploreStats>,
}

impl PendingStats {
    /// Whether every value can be written to the JSON header exactly (JSON has no NaN).
    pub fn is_finite(&self) -> bool {
        self.updates.iter().all(|u| u.critic_loss.is_finite() && u.actor_loss.is_finite() && u.mean_q.is_finite())
            && self.surprise.iter().all(|s| s.clark_loss.is_finite() && s.lewis_objective.is_finite())
            && self.explore.iter().all(|x| x.perturbation_norm.is_finite())
    }
}

/// One level's sections, by name; in the file they come in the order of the fields. A section a level has
/// nothing for (the explorer's, without a surprise explorer) is empty.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LevelSections {
    /// DDPG's actor network.
    pub actor: Vec<u8>,
    /// DDPG's critic network.
    pub critic: Vec<u8>,
    /// The actor's Adam state.
    pub actor_adam: Vec<u8>,
    /// The critic's Adam state.
    pub critic_adam: Vec<u8>,
    /// The replay buffer's rows.
    pub replay: Vec<u8>,
    /// The surprise explorer's networks and state, in its own four parts: revision 2's
    /// ([`hacesak_hac::surprise::Surprise::to_bytes`]) Lewis, Clark and their Adam states; revision 3's
    /// ([`hacesak_hac::shaped::ShapedSurprise::to_bytes`]) Lewis with his Adam state, the `K` Clarks with theirs,
    /// the running statistics, streams and sums, and the executed training rows.
    pub explorer: [Vec<u8>; 4],
    /// The surprise explorer's held-out rows (revision 2: transitions; revision 3: executed rows).
    pub held_out: Vec<u8>,
}

impl LevelSections {
    /// Sections per level.
    pub const COUNT: usize = 10;
}

/// Every section of a checkpoint, by name: encoded to the file's list and decoded from it here only.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Sections {
    /// Per level, bottom first.
    pub levels: Vec<LevelSections>,
    /// `metrics.csv`'s text at the checkpoint (absent in files of older builds, whose rows come from
    /// `metrics.csv`).
    pub metrics: Option<Vec<u8>>,
}

impl Sections {
    /// The file's list of sections, in order.
    pub fn encode(self) -> Vec<Vec<u8>> {
        let mut out = Vec::with_capacity(self.levels.len() * LevelSections::COUNT + 1);
        for l in self.levels {
            let [e0, e1, e2, e3] = l.explorer;
            out.extend([l.actor, l.critic, l.actor_adam, l.critic_adam, l.replay, e0, e1, e2, e3, l.held_out]);
        }
        out.extend(self.metrics);
        out
    }

    /// The named sections of a file's list for `levels` levels; `None` when the list holds neither
    /// [`LevelSections::COUNT`] a level nor that and the metrics rows.
    pub fn decode(list: Vec<Vec<u8>>, levels: usize) -> Option<Self> {
        let n = LevelSections::COUNT.checked_mul(levels)?;
        if list.len() != n && list.len() != n + 1 {
            return None;
        }
        let mut s = list.into_iter();
        let mut next = || s.next().unwrap_or_default();
        let levels = (0..levels)
            .map(|_| LevelSections {
                actor: next(),
                critic: next(),
                actor_adam: next(),
                critic_adam: next(),
                replay: next(),
                explorer: [next(), next(), next(), next()],
                held_out: next(),
            })
            .collect();
        Some(Self { levels, metrics: s.next() })
    }
}

/// Encodes a checkpoint.
pub fn encode(mut header: Header, sections: &[Vec<u8>]) -> Vec<u8> {
    header.sections = sections.iter().map(|s| s.len() as u64).collect();
    let json = serde_json::to_vec(&header).unwrap_or_default();
    let mut out = Vec::with_capacity(16 + json.len() + sections.iter().map(Vec::len).sum::<usize>() + 4);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&(json.len() as u64).to_le_bytes());
    out.extend_from_slice(&json);
    for s in sections {
        out.extend_from_slice(s);
    }
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

/// Decodes and verifies a checkpoint.
pub fn decode(path: &Path, bytes: &[u8]) -> Result<(Header, Vec<Vec<u8>>), CheckpointError> {
    let bad = |msg: &str| CheckpointError::Corrupt { path: path.display().to_string(), msg: msg.into() };
    if bytes.len() < 20 || &bytes[..8] != MAGIC {
        return Err(bad("not a hacesak checkpoint"));
    }
    let (body, crc) = bytes.split_at(bytes.len() - 4);
    if crc32fast::hash(body) != u32::from_le_bytes([crc[0], crc[1], crc[2], crc[3]]) {
        return Err(bad("checksum mismatch: the file is truncated or damaged"));
    }
    // Every length read from the file is checked against what is there before it is used: no arithmetic on
    // it may overflow, and nothing is allocated from it.
    let hlen = u64::from_le_bytes(body[8..16].try_into().map_err(|_| bad("short header"))?);
    let hend = usize::try_from(hlen)
        .ok()
        .and_then(|h| h.checked_add(16))
        .filter(|&e| e <= body.len())
        .ok_or_else(|| bad("header length beyond the end of the file"))?;
    let header: Header = serde_json::from_slice(&body[16..hend]).map_err(|e| bad(&format!("header: {e}")))?;
    let mut pos = hend;
    let mut sections = Vec::with_capacity(header.sections.len());
    for &len in &header.sections {
        let end = usize::try_from(len)
            .ok()
            .and_then(|l| pos.checked_add(l))
            .filter(|&e| e <= body.len())
            .ok_or_else(|| bad("section beyond the end"))?;
        sections.push(body[pos..end].to_vec());
        pos = end;
    }
    if pos != body.len() {
        return Err(bad("trailing bytes after the last section"));
    }
    Ok((header, sections))
}

/// Reads and verifies a checkpoint file of at most `max` bytes (a regular file, never read through a link).
pub fn read(path: &Path, max: u64) -> Result<(Header, Vec<Vec<u8>>), CheckpointError> {
    let bytes = crate::files::read_run_file(path, max).map_err(|err| match err.kind() {
        std::io::ErrorKind::InvalidData => {
            CheckpointError::Corrupt { path: path.display().to_string(), msg: err.to_string() }
        }
        _ => CheckpointError::Io { path: path.display().to_string(), err },
    })?;
    decode(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use hacesak_env::make_rng;

    fn header() -> Header {
        Header {
            train_episodes: 3,
            env_steps: 99,
            wall_s: 1.5,
            next_eval: 10,
            train_window: (1, 3),
            agent_rngs: vec![make_rng(1, 2, 3)],
            env_rngs: vec![make_rng(4, 5, 6)],
            level_rngs: vec![],
            surprise_stored: vec![],
            pending: Some(PendingStats {
                updates: vec![hacesak_hac::nets::UpdateStats {
                    critic_loss: 0.1 + 0.2,
                    updates: 3,
                    ..Default::default()
                }],
                surprise: vec![Default::default()],
                explore: vec![hacesak_hac::coordinator::ExploreStats {
                    decisions: [1, 2, 3],
                    perturbed: 2,
                    perturbation_norm: 1.0 / 3.0,
                }],
            }),
            pending_updates: 80,
            sections: vec![],
        }
    }

    #[test]
    fn round_trips_and_detects_damage() {
        let secs = vec![vec![1u8, 2, 3], vec![], vec![9; 100]];
        let bytes = encode(header(), &secs);
        let p = Path::new("x.bin");
        let (h, s) = decode(p, &bytes).unwrap();
        assert_eq!(s, secs);
        assert_eq!(h.agent_rngs, header().agent_rngs);
        assert!(decode(p, &bytes[..bytes.len() - 1]).unwrap_err().to_string().contains("corrupt"));
        let mut flipped = bytes.clone();
        flipped[30] ^= 1;
        assert!(decode(p, &flipped).is_err());
        assert!(decode(p, b"garbage garbage garbage").is_err());
    }

    /// A file whose CRC is right but whose length fields are hostile.
    fn with_crc(mut body: Vec<u8>) -> Vec<u8> {
        let crc = crc32fast::hash(&body);
        body.extend_from_slice(&crc.to_le_bytes());
        body
    }

    #[test]
    fn hostile_lengths_are_refused_without_panic_or_allocation() {
        let p = Path::new("x.bin");
        // A header length that overflows when added to its offset (this panicked on a slice index).
        for hlen in [u64::MAX, u64::MAX - 8, u64::MAX - 15, 1 << 40] {
            let mut b = MAGIC.to_vec();
            b.extend_from_slice(&hlen.to_le_bytes());
            b.extend_from_slice(b"{}");
            let e = decode(p, &with_crc(b)).unwrap_err().to_string();
            assert!(e.contains("corrupt") && e.contains("header length"), "{hlen}: {e}");
        }
        // Section lengths that overflow, or that claim more sections than there are bytes.
        let good = encode(header(), &[vec![1u8, 2, 3]]);
        let body = &good[..good.len() - 4];
        let hlen = u64::from_le_bytes(body[8..16].try_into().unwrap()) as usize;
        let json = std::str::from_utf8(&body[16..16 + hlen]).unwrap();
        assert!(json.contains("\"sections\":[3]"), "{json}");
        for sections in
            [format!("[{}]", u64::MAX), format!("[1,{}]", u64::MAX), format!("[{}]", vec!["0"; 100].join(","))]
        {
            let json = json.replace("\"sections\":[3]", &format!("\"sections\":{sections}"));
            let mut b = MAGIC.to_vec();
            b.extend_from_slice(&(json.len() as u64).to_le_bytes());
            b.extend_from_slice(json.as_bytes());
            b.extend_from_slice(&[1, 2, 3]);
            let e = decode(p, &with_crc(b)).unwrap_err().to_string();
            assert!(e.contains("corrupt"), "{sections}: {e}");
        }
    }

    #[test]
    fn sections_keep_the_files_order_and_round_trip() {
        // Two levels of ten sections, then the metrics rows: the order of every build since the rows came in.
        let list: Vec<Vec<u8>> = (0..21u8).map(|i| vec![i]).collect();
        let s = Sections::decode(list.clone(), 2).unwrap();
        let l = &s.levels[1];
        assert_eq!(
            (&l.actor, &l.critic, &l.actor_adam, &l.critic_adam, &l.replay),
            (&vec![10], &vec![11], &vec![12], &vec![13], &vec![14])
        );
        assert_eq!((&l.explorer, &l.held_out), (&[vec![15], vec![16], vec![17], vec![18]], &vec![19]));
        assert_eq!(s.metrics, Some(vec![20]));
        assert_eq!(s.clone().encode(), list);
        // Without the metrics rows (older builds).
        let old = Sections::decode(list[..20].to_vec(), 2).unwrap();
        assert_eq!((old.metrics, old.levels), (None, s.levels));
        for (n, levels) in [(19, 2), (22, 2), (21, 3), (0, 1)] {
            assert_eq!(Sections::decode(list.iter().cycle().take(n).cloned().collect(), levels), None, "{n}");
        }
    }
}
