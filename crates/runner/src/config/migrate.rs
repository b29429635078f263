//! The versions of `config.toml`'s format and the migrations between them.
//!
//! A written configuration says its format's version in a top-level `schema = N` ([`SCHEMA`] for files this
//! build writes). A file without it is version 0: every file written before the number existed. Reading a file
//! applies the migrations from its version up, in order, to the table it holds; the file itself is never
//! rewritten. A setting that picks presets (`hac.exploration_revision`, a task's preset-picking parameter such
//! as `env.ring.formulation`) stays a setting: a migration only makes explicit what an older file meant. A task
//! migrates its own parameters: its declaration's part of version 0's migration
//! ([`hacesak_envs::TaskDecl::migrate_v0`]) runs after the runner's.

use toml::{Table, Value};

use super::{ConfigError, invalid};

/// The version of the format this build writes (`schema = 1` at the top of `config.toml`).
pub const SCHEMA: u32 = 1;

/// One migration: the version it reads, what it does, and the change itself (on the whole file's table, or a
/// partial configuration file's: each migration decides what applies to which).
pub struct Migration {
    /// The version it brings up by one.
    pub from: u32,
    /// What it changes, in words.
    pub what: &'static str,
    /// The change.
    pub apply: fn(&mut Table),
}

/// Every migration, in order: `MIGRATIONS[v]` brings version `v` to `v + 1`.
pub const MIGRATIONS: [Migration; SCHEMA as usize] = [Migration {
    from: 0,
    what: "a whole configuration without `hac.exploration_revision` ran under revision 1 (it says so now, with \
           revision 1's fallback and Lewis); then its task's own version-0 migration of its parameters (the \
           ring's: a configuration without `env.ring.formulation` gets the formulation its values are, 2 for the \
           Figure-3 ring runs made before the key, 1 otherwise, and formulation 1's values for the keys it lacks)",
    apply: version_0,
}];

fn version_0(t: &mut Table) {
    mark_revision_1(t);
    tasks_own_version_0(t);
}

/// The format version a configuration's table says (`schema`), removed from it: 0 without the key; a version
/// newer than this build's, or a value that is not one, is refused.
pub fn take_version(t: &mut Table) -> Result<u32, ConfigError> {
    match t.remove("schema") {
        None => Ok(0),
        Some(Value::Integer(v)) if (0..=i64::from(SCHEMA)).contains(&v) => Ok(v as u32),
        Some(Value::Integer(v)) if v > i64::from(SCHEMA) => Err(invalid(
            "schema",
            format!(
                "{v}: this file was written by a newer hacesak (format version {v}; this build reads versions 0 \
                 to {SCHEMA}); use that build, or a newer one"
            ),
        )),
        Some(v) => Err(invalid("schema", format!("{v}: the format versions are 0 to {SCHEMA}"))),
    }
}

/// Brings a configuration's table to the current format: reads and removes its `schema`, then applies the
/// migrations from that version on. Returns the version it was written in.
pub fn to_current(t: &mut Table) -> Result<u32, ConfigError> {
    let v = take_version(t)?;
    for m in &MIGRATIONS[v as usize..] {
        (m.apply)(t);
    }
    Ok(v)
}

/// The task's own part of version 0's migration ([`hacesak_envs::TaskDecl::migrate_v0`]), on a whole resolved
/// configuration (every top-level key present) whose `[env]` table names the task (the form a configuration
/// with parameters is written in).
fn tasks_own_version_0(t: &mut Table) {
    let whole = ["env", "variant", "seed", "levels", "train", "hac"].iter().all(|k| t.contains_key(*k));
    let name = t.get("env").and_then(|e| e.get("name")).and_then(Value::as_str);
    if whole && let Some(migrate) = name.and_then(hacesak_envs::find).and_then(|d| d.migrate_v0) {
        migrate(t);
    }
}

/// A resolved configuration written before `hac.exploration_revision` existed ran under revision 1 of the
/// synchronized rule (`docs/reference/algorithm.md` §5): it says so now, so that it repeats and resumes as it ran.
/// Only a whole resolved configuration (a `config.toml`: every top-level key present) is taken to be one.
fn mark_revision_1(t: &mut Table) {
    let whole = ["env", "variant", "seed", "levels", "train", "hac"].iter().all(|k| t.contains_key(*k));
    if let (true, Some(Value::Table(h))) = (whole, t.get_mut("hac"))
        && !h.contains_key("exploration_revision")
    {
        h.insert("exploration_revision".into(), Value::Integer(1));
        h.entry("sync_fallback").or_insert_with(|| Value::String("greedy".into()));
        // Files from before the surprise explorer have no `[hac.surprise]` table at all.
        if let Value::Table(s) = h.entry("surprise").or_insert_with(|| Value::Table(Table::new())) {
            s.entry("output").or_insert_with(|| Value::String("perturbation".into()));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Overrides, RunConfig};

    /// A revision-2 configuration: its keys are those a file from before the format number could hold.
    fn resolved() -> RunConfig {
        let sets = ["variant=hac-e-sak", "env=pendulum", "hac.exploration_revision=2"].map(String::from).to_vec();
        RunConfig::resolve(&Overrides { sets, ..Default::default() }).unwrap()
    }

    #[test]
    fn migrations_are_in_order_and_reach_this_builds_format() {
        for (i, m) in MIGRATIONS.iter().enumerate() {
            assert_eq!(m.from, i as u32, "{}", m.what);
        }
        assert_eq!(MIGRATIONS.len(), SCHEMA as usize);
    }

    #[test]
    fn a_written_configuration_says_its_format_and_reads_back_the_same() {
        let c = resolved();
        let text = c.to_toml();
        assert_eq!(text.lines().filter(|l| *l == format!("schema = {SCHEMA}")).count(), 1, "{text}");
        assert_eq!(RunConfig::from_toml("x", &text).unwrap(), c);
        // Passed back with --config (the way to repeat a run), too.
        let o = Overrides { file: Some(("run/config.toml".into(), text)), ..Default::default() };
        assert_eq!(RunConfig::resolve(&o).unwrap(), c);
    }

    #[test]
    fn a_file_without_the_number_is_version_0_and_is_migrated() {
        let text: String = resolved()
            .to_toml()
            .lines()
            .filter(|l| !["schema", "exploration_revision", "sync_fallback", "output"].iter().any(|k| l.starts_with(k)))
            .map(|l| format!("{l}\n"))
            .collect();
        let mut t: Table = text.parse().unwrap();
        assert_eq!(to_current(&mut t).unwrap(), 0);
        // Version 0's migration: a whole configuration without the revision ran under revision 1.
        assert_eq!(t["hac"]["exploration_revision"].as_integer(), Some(1));
        assert_eq!(RunConfig::from_toml("old/config.toml", &text).unwrap().hac.exploration_revision, 1);
        // The same text saying it is of the current format is not migrated: without the key it is not
        // revision 1 (a partial or hand-written file of today's format gets the default).
        let mut t: Table = format!("schema = {SCHEMA}\n{text}").parse().unwrap();
        assert_eq!(to_current(&mut t).unwrap(), SCHEMA);
        assert!(t.get("schema").is_none() && t["hac"].get("exploration_revision").is_none());
    }

    #[test]
    fn a_newer_or_malformed_format_version_is_refused_naming_it() {
        let text = resolved().to_toml();
        let newer = text.replace(&format!("schema = {SCHEMA}"), &format!("schema = {}", SCHEMA + 1));
        let e = RunConfig::from_toml("run/config.toml", &newer).unwrap_err().to_string();
        assert!(e.contains("run/config.toml") && e.contains("`schema`") && e.contains("newer hacesak"), "{e}");
        let o = Overrides { file: Some(("mine.toml".into(), newer)), ..Default::default() };
        let e = RunConfig::resolve(&o).unwrap_err().to_string();
        assert!(e.contains("schema") && e.contains("newer hacesak"), "{e}");
        for bad in ["-1", "\"1\"", "1.0", "[1]"] {
            let t = text.replace(&format!("schema = {SCHEMA}"), &format!("schema = {bad}"));
            let e = RunConfig::from_toml("run/config.toml", &t).unwrap_err().to_string();
            assert!(e.contains("`schema`") && e.contains("format versions are 0 to"), "{bad}: {e}");
        }
    }
}
