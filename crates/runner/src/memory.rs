//! How much memory this process may use: the least of the machine's physical memory, what is left of the
//! process's address-space limit (`RLIMIT_AS`, `ulimit -v`) and its cgroup's memory limit (cgroup v2
//! `memory.max`, v1 `memory.limit_in_bytes`, the tightest of the cgroup and its ancestors). The memory checks
//! ([`check_memory`] for a run, `simulate`'s) refuse what would need more, naming the limit that binds.

use std::path::{Path, PathBuf};

use hacesak_env::Task;

use crate::config::{ConfigError, RunConfig, invalid};

/// Which limit bounds the memory a process may use.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum MemoryLimit {
    /// The machine's physical memory.
    Physical,
    /// The process's address-space limit (`RLIMIT_AS`, set by `ulimit -v`), less what it has mapped already
    /// and a margin for what is mapped but not used.
    AddressSpace,
    /// A cgroup's memory limit: the file it was read from.
    Cgroup(PathBuf),
}

/// The memory this process may use, and the limit that sets it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MemoryBudget {
    /// The memory, in bytes.
    pub bytes: u64,
    /// The limit they come from.
    pub limit: MemoryLimit,
}

impl MemoryBudget {
    /// The budget in words, for an error message: "this machine's 15.6 GiB of memory", "the 2.8 GiB of memory
    /// left under this process's address-space limit (RLIMIT_AS, `ulimit -v`)", "the 2.0 GiB memory limit of
    /// this process's cgroup (/sys/fs/cgroup/…/memory.max)".
    pub fn describe(&self) -> String {
        let gib = self.bytes as f64 / f64::from(1u32 << 30);
        match &self.limit {
            MemoryLimit::Physical => format!("this machine's {gib:.1} GiB of memory"),
            MemoryLimit::AddressSpace => format!(
                "the {gib:.1} GiB of memory left under this process's address-space limit (RLIMIT_AS, `ulimit -v`)"
            ),
            MemoryLimit::Cgroup(file) => {
                format!("the {gib:.1} GiB memory limit of this process's cgroup ({})", file.display())
            }
        }
    }
}

/// The least of the machine's physical memory, the address space left under `RLIMIT_AS` and the cgroup's
/// memory limit; `None` when none of them can be read.
pub fn memory_budget() -> Option<MemoryBudget> {
    let cgroup = std::fs::read_to_string("/proc/self/cgroup")
        .ok()
        .and_then(|text| cgroup_limit(Path::new("/sys/fs/cgroup"), &text))
        .map(|(bytes, file)| MemoryBudget { bytes, limit: MemoryLimit::Cgroup(file) });
    least([
        physical_memory().map(|bytes| MemoryBudget { bytes, limit: MemoryLimit::Physical }),
        address_space_left().map(|bytes| MemoryBudget { bytes, limit: MemoryLimit::AddressSpace }),
        cgroup,
    ])
}

/// The smallest of the budgets that are known (the first of equals).
fn least(budgets: [Option<MemoryBudget>; 3]) -> Option<MemoryBudget> {
    budgets.into_iter().flatten().reduce(|a, b| if b.bytes < a.bytes { b } else { a })
}

/// The machine's physical memory in bytes, if it can be read.
fn physical_memory() -> Option<u64> {
    // SAFETY: sysconf only reads system constants.
    let (pages, size) = unsafe { (libc::sysconf(libc::_SC_PHYS_PAGES), libc::sysconf(libc::_SC_PAGESIZE)) };
    (pages > 0 && size > 0).then(|| (pages as u64).saturating_mul(size as u64))
}

/// Three quarters of what is left of the address-space limit (`RLIMIT_AS`) after what the process has mapped
/// already (the rest for what is mapped but never used: thread stacks, the allocator's reserved arenas);
/// `None` without a limit.
fn address_space_left() -> Option<u64> {
    let mut lim = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
    // SAFETY: getrlimit writes one rlimit into the struct it is given.
    if unsafe { libc::getrlimit(libc::RLIMIT_AS, &mut lim) } != 0 || lim.rlim_cur == libc::RLIM_INFINITY {
        return None;
    }
    let limit: u64 = lim.rlim_cur;
    // The first field of /proc/self/statm: the pages mapped now.
    // SAFETY: sysconf only reads a system constant.
    let page = unsafe { libc::sysconf(libc::_SC_PAGESIZE) }.max(1) as u64;
    let mapped = std::fs::read_to_string("/proc/self/statm")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|p| p.parse::<u64>().ok()))
        .map_or(0, |p| p.saturating_mul(page));
    Some(limit.saturating_sub(mapped) / 4 * 3)
}

/// Refuses a configuration whose buffers and networks ([`hacesak_hac::agent::memory_bytes`]) would need more
/// than the `budget` ([`memory_budget`]), naming the keys that size them and the limit that
/// binds; nothing has been allocated yet.
pub fn check_memory(cfg: &RunConfig, task: &dyn Task, budget: &MemoryBudget) -> Result<(), ConfigError> {
    let limit = budget.bytes;
    let need = hacesak_hac::agent::memory_bytes(&cfg.hac, task.spec());
    // The environments' side: states, goals and the coordinator's per-level rows of every training and
    // evaluation environment (a generous 16 state-sized rows each).
    let spec = task.spec();
    let envs = (cfg.train.envs as u64).saturating_add(cfg.train.eval_envs as u64);
    let row = (spec.state_dim as u64).saturating_add(spec.end_goal_dim as u64).saturating_add(spec.action_dim as u64);
    let env_bytes = envs.saturating_mul(row).saturating_mul(16 * 4);
    let gib = |b: u64| b as f64 / f64::from(1u32 << 30);
    if env_bytes > limit {
        return Err(invalid(
            "train.envs",
            format!(
                "{} training and {} evaluation environments of {} state values would need {:.1} GiB, more than \
                 {}",
                cfg.train.envs,
                cfg.train.eval_envs,
                spec.state_dim,
                gib(env_bytes),
                budget.describe()
            ),
        ));
    }
    let need =
        hacesak_hac::agent::MemoryNeed { replay: need.replay, networks: need.networks.saturating_add(env_bytes) };
    if need.total() <= limit {
        return Ok(());
    }
    let h = &cfg.hac;
    let (key, what) = if need.replay >= need.networks {
        (
            "hac.episodes_to_store",
            format!(
                "the replay buffers would need {:.1} GiB (they grow with hac.episodes_to_store = {}, horizons (hac.horizon, hac.horizons) {}, \
                 hac.her_goals = {} and levels = {})",
                gib(need.replay),
                h.episodes_to_store,
                h.horizons_text(),
                h.her_goals,
                cfg.levels
            ),
        )
    } else {
        (
            "hac.hidden",
            format!(
                "the networks would need {:.1} GiB (they grow with hac.hidden = {:?}, hac.batch_size = {}, \
                 hac.surprise.hidden = {:?} and hac.surprise.batch_size = {})",
                gib(need.networks),
                h.hidden,
                h.batch_size,
                h.surprise.hidden,
                h.surprise.batch_size
            ),
        )
    };
    Err(invalid(
        key,
        format!("{what}; with everything else {:.1} GiB, more than {}", gib(need.total()), budget.describe()),
    ))
}

/// Limits at or above this are "no limit" (cgroup v1 writes 2⁶³ less a page for none).
const NO_LIMIT: u64 = 1 << 62;

/// The tightest memory limit of the cgroups in `proc_self_cgroup` (the text of `/proc/self/cgroup`) and their
/// ancestors under the cgroup file system mounted at `root`, with the file it was read from: v2's
/// `memory.max` under `root`, v1's `memory.limit_in_bytes` under `root/memory`. A cgroup path that the mount
/// does not show (a container's namespace) is looked up from its nearest ancestor that it does.
pub fn cgroup_limit(root: &Path, proc_self_cgroup: &str) -> Option<(u64, PathBuf)> {
    let mut best: Option<(u64, PathBuf)> = None;
    for line in proc_self_cgroup.lines() {
        let mut f = line.splitn(3, ':');
        let (Some(_), Some(controllers), Some(path)) = (f.next(), f.next(), f.next()) else { continue };
        let (base, file) = if controllers.is_empty() {
            (root.to_path_buf(), "memory.max")
        } else if controllers.split(',').any(|c| c == "memory") {
            (root.join("memory"), "memory.limit_in_bytes")
        } else {
            continue;
        };
        // The cgroup and each ancestor up to the mount's root.
        let mut rel = PathBuf::from(path.trim_start_matches('/'));
        loop {
            let candidate = base.join(&rel).join(file);
            if let Some(bytes) = std::fs::read_to_string(&candidate).ok().and_then(|t| parse_limit(&t))
                && best.as_ref().is_none_or(|(b, _)| bytes < *b)
            {
                best = Some((bytes, candidate));
            }
            if !rel.pop() {
                break;
            }
        }
    }
    best
}

/// A cgroup limit file's value in bytes; `None` for `max` or a value meaning no limit.
fn parse_limit(text: &str) -> Option<u64> {
    text.trim().parse::<u64>().ok().filter(|&b| b < NO_LIMIT)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tree(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("hacesak-cgroup-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    fn put(path: &Path, text: &str) {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, text).unwrap();
    }

    #[test]
    fn cgroup_v2_takes_the_tightest_of_the_group_and_its_ancestors() {
        let root = tree("v2");
        put(&root.join("memory.max"), "max\n");
        put(&root.join("a/memory.max"), "2147483648\n");
        put(&root.join("a/b/memory.max"), "max\n");
        let (bytes, file) = cgroup_limit(&root, "0::/a/b\n").unwrap();
        assert_eq!(bytes, 2 << 30);
        assert_eq!(file, root.join("a/memory.max"));
        // No limit anywhere.
        put(&root.join("a/memory.max"), "max\n");
        assert_eq!(cgroup_limit(&root, "0::/a/b\n"), None);
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn cgroup_v1_reads_the_memory_controller_and_ignores_its_no_limit_value() {
        let root = tree("v1");
        put(&root.join("memory/memory.limit_in_bytes"), "9223372036854771712\n");
        let text = "4:memory:/process_api/x\n3:cpuset:/\n0::/\n";
        assert_eq!(cgroup_limit(&root, text), None);
        // The group itself is not mounted (a container's view): its ancestors are still read.
        put(&root.join("memory/memory.limit_in_bytes"), "1073741824\n");
        assert_eq!(cgroup_limit(&root, text), Some((1 << 30, root.join("memory/memory.limit_in_bytes"))));
        put(&root.join("memory/process_api/x/memory.limit_in_bytes"), "536870912\n");
        assert_eq!(
            cgroup_limit(&root, text),
            Some((512 << 20, root.join("memory/process_api/x/memory.limit_in_bytes")))
        );
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn the_least_limit_is_the_budget_and_is_named() {
        let b = |bytes, limit| Some(MemoryBudget { bytes, limit });
        let cg = MemoryLimit::Cgroup(PathBuf::from("/sys/fs/cgroup/memory.max"));
        let got =
            least([b(16 << 30, MemoryLimit::Physical), b(3 << 30, MemoryLimit::AddressSpace), b(4 << 30, cg)]).unwrap();
        assert_eq!(got.limit, MemoryLimit::AddressSpace);
        assert!(got.describe().contains("RLIMIT_AS") && got.describe().contains("3.0 GiB"), "{}", got.describe());
        let cg = MemoryLimit::Cgroup(PathBuf::from("/sys/fs/cgroup/memory.max"));
        let got = least([b(16 << 30, MemoryLimit::Physical), None, b(1 << 30, cg)]).unwrap();
        assert!(got.describe().contains("cgroup (/sys/fs/cgroup/memory.max)"), "{}", got.describe());
        assert_eq!(least([None, None, None]), None);
    }

    #[test]
    fn this_process_has_a_budget_no_larger_than_its_machine() {
        let b = memory_budget().unwrap();
        assert!(b.bytes > 0 && b.bytes <= physical_memory().unwrap());
    }
}
