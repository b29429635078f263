//! The configuration reference: every key of the schema with its bounds and meaning ([`KEYS`]), then every
//! task's own parameters (`env.NAME.*`) with theirs, from the task's declaration ([`hacesak_envs::Params`]);
//! the defaults come from the presets and the parameters' values themselves ([`reference`], `hacesak config`),
//! so the reference cannot drift from them.

use std::collections::BTreeMap;

use toml::{Table, Value};

use hacesak_envs::{DEFAULT_TASK, TaskDecl};

use super::{ConfigError, Overrides, RunConfig};

/// One key of the schema: its dotted key, bounds and meaning (the rows the tasks' parameters have too).
pub type Key = hacesak_env::decl::Param;

use hacesak_env::decl::param as k;

/// Every key of the schema but the tasks' own parameters (`env.NAME.*`, [`param_rows`]), in the order of
/// `config.toml`.
pub const KEYS: [Key; 50] = [
    k("env", "a task name (`hacesak envs`)", "the task; `[env]` with `name` when it has settings"),
    k(
        "env.model",
        "a path, MuJoCo tasks only",
        "an MJCF file to load in place of the task's own model (same joint and actuator names)",
    ),
    k("variant", "a variant name (`hacesak variants`)", "the method: level count, synchronized or not, explorer"),
    k("seed", "0 to 2⁶³ − 1", "the seed of every random stream"),
    k("levels", "1 to 4", "the number of levels (the variant's by default)"),
    k("train.episodes", "1 to 10⁹", "training episodes in all"),
    k("train.envs", "1 to 65 536", "environments advanced together"),
    k("train.threads", "1 to 1 024", "threads stepping expensive tasks and updating levels"),
    k("train.parallel_levels", "true or false", "update the levels on parallel threads, one each (same results)"),
    k(
        "train.overlap_updates",
        "true or false",
        "run each round of updates on a background thread while the environments go on stepping with the \
         policy from before it (the policy lags one round behind HAC's; deterministic)",
    ),
    k("train.eval_every", "at least 1", "training episodes between evaluations"),
    k("train.eval_episodes", "1 to 10⁶", "greedy episodes per evaluation"),
    k("train.eval_envs", "1 to 65 536", "evaluation episodes run at once"),
    k("train.checkpoint_every", "0 or more (0: only at the end)", "training episodes between checkpoints"),
    k("hac.levels", "equal to `levels`", "repeats `levels` (config.toml holds it); another value is refused"),
    k("hac.horizon", "1 to 10⁵", "`H`, attempts per goal at every level (1 level: the step budget)"),
    k(
        "hac.horizons",
        "empty, or one per level, each 1 to 10⁵",
        "one horizon per level, bottom first, in place of `H` (e.g. `[125, 8]`); replay sizes follow",
    ),
    k("hac.subgoal_test", "0 to 1", "`λ`, the probability that a subgoal is tested"),
    k("hac.random_action", "0 to 1", "`ρ`, the probability of a uniform random action when exploring"),
    k("hac.atomic_noise", "finite, ≥ 0", "level 0's noise std, a fraction of the action half-range"),
    k("hac.subgoal_noise", "finite, ≥ 0", "the subgoal noise std, a fraction of the subgoal half-range"),
    k("hac.her_goals", "0 to 1 000", "`G`, hindsight goals per finished attempt sequence"),
    k("hac.gamma", "(0, 1]", "the discount"),
    k("hac.batch_size", "1 to 2²⁰", "the actor-critic minibatch"),
    k("hac.updates_per_episode", "0 to 10⁶", "updates per level per finished training episode"),
    k(
        "hac.min_buffer",
        "0 or more",
        "no updates until a level holds more transitions than this (each task's reference code; it does not \
         follow a changed `hac.batch_size`); batches are min(size, batch) until a whole one fits",
    ),
    k("hac.pretrain_episodes", "0 or more", "no updates until more training episodes than this have finished"),
    k("hac.episodes_to_store", "at least 1", "`E` of HAC's replay size min(T_att·H^(k−1−i)·E, 10⁷)"),
    k("hac.hidden", "1 to 16 layers, widths 1 to 16 384", "hidden widths of every actor and critic"),
    k("hac.lr_actor", "finite, > 0", "the actors' Adam learning rate"),
    k("hac.lr_critic", "finite, > 0", "the critics' Adam learning rate"),
    k(
        "hac.action_l2",
        "0 to 1 000",
        "`λ` of the actors' action penalty: minimise −mean Q + λ·mean(a²), a in half-ranges (0: HAC's update)",
    ),
    k("hac.sync", "true or false", "synchronized exploration across levels (the variant's)"),
    k("hac.explorer", "`gaussian`, `ou` or `surprise`", "every level's explorer (the variant's)"),
    k(
        "hac.perturb_prob",
        "one value or one per level, each 0 to 1",
        "`γ_i`, the probability that a synchronized `Free` level takes its explorer's action",
    ),
    k(
        "hac.sync_fallback",
        "`random` or `greedy` (revision 1: `greedy` only)",
        "what a synchronized `Free` level does otherwise: HAC's uniform action, or the greedy one",
    ),
    k(
        "hac.exploration_revision",
        "1, 2 or 3 (a file's own may not be switched)",
        "the reading of the exploration rule (`docs/reference/algorithm.md` §3–5); it picks the exploration presets",
    ),
    k("hac.ou_theta", "(0, 1]", "the Ornstein-Uhlenbeck mean reversion `θ`"),
    k("hac.surprise.hidden", "1 to 16 layers, widths 1 to 16 384", "Lewis's and each Clark's hidden widths"),
    k("hac.surprise.lr", "finite, > 0", "their Adam learning rate"),
    k("hac.surprise.batch_size", "1 to 2²⁰", "the minibatch of one Lewis/Clark step"),
    k("hac.surprise.steps_per_update", "0 to 10⁶", "Lewis/Clark steps per actor-critic update (0: neither learns)"),
    k("hac.surprise.ensemble", "2 to 64, revision 3", "`K`, the size of Clark's ensemble"),
    k(
        "hac.surprise.held_out_fraction",
        "[0, 1), revision 3",
        "the share of executed rows routed to the held-out set Clark never trains on",
    ),
    k(
        "hac.surprise.shape",
        "`scale` or `scale-shift`, revision 3",
        "what Lewis shapes: per-axis noise scales (the same total noise), or those and a bounded shift",
    ),
    k("hac.surprise.shift", "0 to 10, revision 3", "`κ`, the shift's bound in units of `σb` (`scale-shift`)"),
    k(
        "hac.surprise.freeze_lewis",
        "true or false, revision 3",
        "Lewis keeps his initial output while Clark trains (the run is then HAC-E-SNN's)",
    ),
    k(
        "hac.surprise.held_out_every",
        "at least 1, revisions 1–2",
        "one stored transition in this many is copied to the held-out set behind `clark_held_out`",
    ),
    k(
        "hac.surprise.clark_on",
        "`perturbed` or `executed`, revisions 1–2",
        "what Clark trains on: Lewis's perturbed actions, or the executed ones",
    ),
    k(
        "hac.surprise.output",
        "`action` or `perturbation`, revisions 1–2",
        "what Lewis proposes: the action itself, or a bounded perturbation of the policy's",
    ),
];

/// The value at a dotted key of a resolved configuration's table, as TOML writes it (`—` when it is unset).
fn value_at(t: &Table, key: &str) -> String {
    let mut v: Option<&Value> = None;
    let mut table = Some(t);
    for part in key.split('.') {
        v = table.and_then(|t| t.get(part));
        table = v.and_then(Value::as_table);
    }
    match v {
        Some(Value::Table(t)) => t.get("name").map_or("—".into(), shown),
        Some(v) => shown(v),
        None => "—".into(),
    }
}

/// A value as the reference shows it: strings bare, and a number stored from an `f32` at its `f32` digits
/// (`0.2`, not `0.20000000298023224`).
fn shown(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Float(x) if f64::from(*x as f32) == *x => format!("{}", *x as f32),
        Value::Array(a) => format!("[{}]", a.iter().map(shown).collect::<Vec<_>>().join(", ")),
        v => v.to_string(),
    }
}

/// A resolved configuration as a table, `env` always in its table form.
fn table_of(cfg: &RunConfig) -> Result<Table, ConfigError> {
    let mut t = Table::try_from(cfg).map_err(|e| super::invalid("", e.to_string()))?;
    if let Some(Value::String(name)) = t.get("env").cloned() {
        let mut env = Table::new();
        env.insert("name".into(), Value::String(name));
        t.insert("env".into(), Value::Table(env));
    }
    Ok(t)
}

/// The keys of `cfg` with its values, its task's parameters last, as a Markdown table (`hacesak config` with a
/// configuration's flags).
pub fn values(cfg: &RunConfig) -> Result<String, ConfigError> {
    let t = table_of(cfg)?;
    let mut md = String::from("| key | value | bounds | meaning |\n|---|---|---|---|\n");
    for key in KEYS {
        md.push_str(&format!("| `{}` | `{}` | {} | {} |\n", key.key, value_at(&t, key.key), key.bounds, key.help));
    }
    if let Some(p) = hacesak_envs::find(&cfg.env.name).and_then(|d| d.params.clone()) {
        for row in &p.rows {
            let key = format!("env.{}.{}", cfg.env.name, row.key);
            md.push_str(&format!("| `{key}` | `{}` | {} | {} |\n", value_at(&t, &key), row.bounds, row.help));
        }
    }
    Ok(md)
}

/// The reference's rows of a task's parameters (none for a task without any): each key under `env.NAME` with
/// its value under the task's default pick, and under each other pick where that differs (the ring:
/// `` `6`; formulation 1: `10` ``), its bounds and its meaning.
pub fn param_rows(decl: &TaskDecl) -> Result<String, ConfigError> {
    let Some(p) = &decl.params else { return Ok(String::new()) };
    let values = |pick: i64| (p.preset)(pick).map_err(|e| ConfigError::Invalid(e.under("env")));
    let default = values(decl.default_pick())?;
    let mut others: Vec<(i64, Table)> = Vec::new();
    for v in p.pick.iter().flat_map(|k| k.values.iter().filter(|v| **v != k.default)) {
        others.push((*v, values(*v)?));
    }
    let mut md = String::new();
    for row in &p.rows {
        let v = value_at(&default, row.key);
        let mut shown = format!("`{v}`");
        for (pick, t) in others.iter().filter(|_| p.pick.is_some_and(|k| k.key != row.key)) {
            let w = value_at(t, row.key);
            if w != v {
                let noun = p.pick.map_or("", |k| k.noun);
                shown.push_str(&format!("; {noun} {pick}: `{w}`"));
            }
        }
        md.push_str(&format!("| `env.{}.{}` | {shown} | {} | {} |\n", decl.name, row.key, row.bounds, row.help));
    }
    Ok(md)
}

/// The reference (`hacesak config`, held in `docs/reference/configuration.md`): every key with its default
/// under each task's preset (2 levels, hac-2l, revision 3; the surprise keys hac-e-sak's, under revision 2 for
/// its own keys), grouped by value, the first group being the default task's ([`DEFAULT_TASK`]); then each
/// task's parameters ([`param_rows`]).
pub fn reference() -> Result<String, ConfigError> {
    let mut per_task: Vec<(String, Table, Table, Table)> = Vec::new();
    let mut names: Vec<String> = hacesak_envs::list().into_iter().map(|(n, _)| n).collect();
    names.sort_by_key(|n| n != DEFAULT_TASK);
    for name in names {
        let resolve = |variant: &str, revision: u8| {
            let sets = vec![
                format!("env=\"{name}\""),
                format!("variant=\"{variant}\""),
                format!("hac.exploration_revision={revision}"),
            ];
            RunConfig::resolve(&Overrides { sets, ..Default::default() }).and_then(|c| table_of(&c))
        };
        per_task.push((name.clone(), resolve("hac-2l", 3)?, resolve("hac-e-sak", 3)?, resolve("hac-e-sak", 2)?));
    }
    let mut md = String::from("| key | default | bounds | meaning |\n|---|---|---|---|\n");
    for key in KEYS {
        let surprise = key.key.starts_with("hac.surprise.");
        let mut groups: BTreeMap<String, (usize, Vec<&str>)> = BTreeMap::new();
        for (i, (name, plain, sak, sak2)) in per_task.iter().enumerate() {
            let v = match value_at(if surprise { sak } else { plain }, key.key) {
                unset if unset == "—" && surprise => format!("{} (revision 2)", value_at(sak2, key.key)),
                v => v,
            };
            groups.entry(v).or_insert((i, Vec::new())).1.push(name);
        }
        let mut groups: Vec<(String, (usize, Vec<&str>))> = groups.into_iter().collect();
        groups.sort_by_key(|(_, (first, _))| *first);
        let default = if key.key == "env" || groups.len() == 1 {
            format!("`{}`", groups[0].0)
        } else {
            let mut parts = vec![format!("`{}`", groups[0].0)];
            parts.extend(groups[1..].iter().map(|(v, (_, tasks))| format!("{}: `{v}`", tasks.join(", "))));
            parts.join("; ")
        };
        md.push_str(&format!("| `{}` | {default} | {} | {} |\n", key.key, key.bounds, key.help));
    }
    for decl in hacesak_envs::declarations() {
        md.push_str(&param_rows(&decl)?);
    }
    Ok(md)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The dotted paths of the values in `t` (tables' own keys, not the tables).
    fn leaves(t: &Table, prefix: &str, out: &mut Vec<String>) {
        for (k, v) in t {
            let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
            match v {
                Value::Table(sub) if key != "env" => leaves(sub, &key, out),
                _ => out.push(key),
            }
        }
    }

    #[test]
    fn every_key_of_the_schema_is_in_the_reference_and_nothing_else() {
        let mut seen = std::collections::BTreeSet::new();
        for (sets, revision) in
            [(vec!["variant=hac-e-sak"], 3), (vec!["variant=hac-e-sak", "hac.exploration_revision=2"], 2)]
        {
            let sets = sets.into_iter().map(String::from).collect();
            let cfg = RunConfig::resolve(&Overrides { sets, ..Default::default() }).unwrap();
            assert_eq!(cfg.hac.exploration_revision, revision);
            let mut keys = Vec::new();
            leaves(&table_of(&cfg).unwrap(), "", &mut keys);
            for key in keys {
                assert!(KEYS.iter().any(|k| k.key == key), "`{key}` is in the schema but not in KEYS");
                seen.insert(key);
            }
        }
        for k in KEYS.iter().filter(|k| k.key != "env.model") {
            assert!(seen.contains(k.key), "`{}` is in KEYS but not in the schema", k.key);
        }
        let names: Vec<&str> = KEYS.iter().map(|k| k.key).collect();
        let mut sorted = names.clone();
        sorted.dedup();
        assert_eq!(sorted.len(), names.len(), "a key is listed twice");
    }

    #[test]
    fn the_reference_gives_each_tasks_preset() {
        let md = reference().unwrap();
        assert!(md.contains("| `train.episodes` | `300`; ") && md.contains("pendulum: `400`"), "{md}");
        assert!(md.contains("| `hac.atomic_noise` | `0.2`; ") && md.contains("`action (revision 2)`"), "{md}");
        assert!(md.contains("ant-reacher, ant-four-rooms: `1500`"), "{md}");
        let params: usize =
            hacesak_envs::declarations().iter().filter_map(|d| d.params.as_ref()).map(|p| p.rows.len()).sum();
        assert_eq!(md.lines().count(), KEYS.len() + params + 2);
        assert!(md.contains("| `env.ring.sub_max` | `6`; formulation 1: `10` | > 0 |"), "{md}");
        assert!(md.contains("| `env.ring.formulation` | `2` |") && md.contains("| `env.highway.idm.accel` | `1.3` |"));
    }

    #[test]
    fn the_documentation_holds_the_reference() {
        let doc = include_str!("../../../../docs/reference/configuration.md");
        let (begin, end) = ("<!-- hacesak config: begin -->\n", "<!-- hacesak config: end -->");
        let held = doc.split_once(begin).and_then(|(_, r)| r.split_once(end)).map(|(t, _)| t);
        assert_eq!(
            held,
            Some(reference().unwrap().as_str()),
            "docs/reference/configuration.md's table is not `hacesak config`'s output: write it again \
             (`hacesak config > table`, between the markers)"
        );
    }
}
