//! The named variants of `docs/hac-e-sak.md` §6 available so far.

/// A named combination of level count and exploration scheme.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Variant {
    /// Name used on the command line.
    pub name: &'static str,
    /// Default number of levels.
    pub levels: usize,
    /// One-line description.
    pub description: &'static str,
}

/// Every variant.
pub const VARIANTS: &[Variant] = &[
    Variant {
        name: "hac-2l",
        levels: 2,
        description: "HAC, 2 levels, independent Gaussian exploration with uniform random actions (baseline)",
    },
    Variant {
        name: "hac-3l",
        levels: 3,
        description: "HAC, 3 levels, independent Gaussian exploration with uniform random actions (baseline)",
    },
];

/// Looks a variant up by name.
pub fn find(name: &str) -> Option<&'static Variant> {
    VARIANTS.iter().find(|v| v.name == name)
}

/// All variant names.
pub fn names() -> Vec<&'static str> {
    VARIANTS.iter().map(|v| v.name).collect()
}
