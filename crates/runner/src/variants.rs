//! The named variants of `docs/reference/algorithm.md` §6.

use hacesak_hac::explore::ExplorerKind;

/// A named combination of level count and exploration scheme.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Variant {
    /// Name used on the command line.
    pub name: &'static str,
    /// Default number of levels (`--set levels=3` changes it).
    pub levels: usize,
    /// Synchronized exploration.
    pub sync: bool,
    /// The explorer of every level.
    pub explorer: ExplorerKind,
    /// One-line description.
    pub description: &'static str,
}

const fn v(
    name: &'static str,
    levels: usize,
    sync: bool,
    explorer: ExplorerKind,
    description: &'static str,
) -> Variant {
    Variant { name, levels, sync, explorer, description }
}

/// Every variant.
pub const VARIANTS: &[Variant] = &[
    v("hac-2l", 2, false, ExplorerKind::Gaussian, "HAC, 2 levels, independent Gaussian exploration (baseline)"),
    v("hac-3l", 3, false, ExplorerKind::Gaussian, "HAC, 3 levels, independent Gaussian exploration (baseline)"),
    v("hac-e-snn", 2, true, ExplorerKind::Gaussian, "2 levels, synchronized exploration, Gaussian explorer"),
    v("hac-e-son", 2, true, ExplorerKind::Ou, "2 levels, synchronized exploration, Ornstein-Uhlenbeck explorer"),
    v(
        "hac-e-sak",
        2,
        true,
        ExplorerKind::Surprise,
        "2 levels, synchronized exploration, adversarial surprise (the method)",
    ),
    v(
        "hac-e-on",
        2,
        false,
        ExplorerKind::Ou,
        "2 levels, independent exploration, Ornstein-Uhlenbeck explorer (ablation)",
    ),
    v(
        "hac-e-ak",
        2,
        false,
        ExplorerKind::Surprise,
        "2 levels, independent exploration, adversarial surprise (ablation)",
    ),
];

/// Looks a variant up by name.
pub fn find(name: &str) -> Option<&'static Variant> {
    VARIANTS.iter().find(|v| v.name == name)
}

/// The exploration rule every variant follows (`docs/reference/algorithm.md` §3, revision 2), as `hacesak variants`
/// prints it.
pub const RULE: &str = "\
Exploration (docs/reference/algorithm.md §3, revision 2). A parent sets its child's mode with each subgoal, for the
child's whole attempt sequence:
  Test     greedy; the child is in Test too. A subgoal is tested with probability λ (hac.subgoal_test),
           whatever the parent's mode (Test wins).
  Explore  synchronized only: every decision is the explorer's action, never a uniform one; the child explores.
  Free     synchronized: with probability γ (hac.perturb_prob, 1 − ρ of the task's preset) the
           explorer's action, and the child is put in Explore; otherwise the fallback (hac.sync_fallback):
           random = HAC's uniform random action, greedy = the greedy action at levels above 0 only.
           Independent (HAC): with probability ρ (hac.random_action) a uniform action, else the explorer's.
Level 0 never acts greedily in training outside Test. This is the default. Revision 1, the first reading
(greedy fallback at every level, Explore drawing ρ, γ = 0.5, Lewis's bounded perturbations), is kept for
the runs made under it and selected with --set hac.exploration_revision=1 (docs/guide/variants.md, \"Which revision runs\").";

/// All variant names.
pub fn names() -> Vec<&'static str> {
    VARIANTS.iter().map(|v| v.name).collect()
}
