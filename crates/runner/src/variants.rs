//! The named variants of `docs/hac-e-sak.md` §6.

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

/// All variant names.
pub fn names() -> Vec<&'static str> {
    VARIANTS.iter().map(|v| v.name).collect()
}
