//! How a level turns its greedy action into the action it takes: exploration modes (`docs/reference/algorithm.md` §3)
//! and explorers (§4).
//!
//! Every level has a [`Mode`] for the whole attempt sequence of its current goal, set by its parent when the
//! goal is emitted (the top level: [`Mode::Free`] in training, [`Mode::Test`] in evaluation). Revision 2 of
//! `docs/reference/algorithm.md` §3 (the method; a run selects it with `hac.exploration_revision = 2`):
//! - `Test`: greedy; the emitted subgoal puts the child in `Test` too.
//! - `Explore` (synchronized only): every decision is the explorer's action, never a uniform random one; the
//!   child inherits `Explore` (unless a test is drawn).
//! - `Free`, synchronized: with probability `γ_i` the explorer's action, and the child is put in `Explore`;
//!   otherwise the fallback, and the child is `Free`. The fallback is HAC's uniform random action
//!   (`hac.sync_fallback = random`, revision 2's preset) or, at levels above 0 only, the greedy action (`greedy`):
//!   level 0 never acts greedily in training outside `Test`. With `γ = 1 − ρ` (revision 2's preset) a `Free` level
//!   makes exactly HAC's per-decision choice; what synchronization adds is that a sub-hierarchy put in
//!   `Explore` explores with the explorer through its whole attempt sequence.
//! - `Free`, independent (`sync = false`, HAC): every decision is, with probability `ρ`, a uniform random
//!   action, else the explorer's; the child is `Free`.
//!
//! In any mode but `Test`, the emitted subgoal is tested with probability `λ` (the child then acts in `Test`
//! whatever this level's mode: "Test wins"); a tested subgoal may itself be perturbed, as in HAC.
//!
//! The explorers ([`Noise`]): Gaussian `a + b ⊙ N(0, σ²)`, Ornstein–Uhlenbeck `a + b ⊙ x`, or adversarial
//! surprise: under revision 3 (§4.1) Lewis's shaping of the Gaussian noise, `a + σ b ⊙ (m ⊙ ε + shift)`; under
//! revision 2 Lewis's proposed action, or `a + σ b ⊙ δ` with `δ = Lewis(s, a)`. The result is clipped to the
//! bounds.
//!
//! Draw order of one decision, fixed: (1) the `γ` draw (synchronized `Free` only) or the `ρ` draw
//! (independent only); (2) one value per dimension (uniform, normal, or OU innovation; revision 3's surprise
//! explorer its `ε`; none for revision 2's surprise explorer or a greedy fallback); (3) the `λ` draw. With `sync = false` and a Gaussian explorer this is exactly HAC's
//! `choose_action`.
//!
//! Revision 1 (`hac.exploration_revision = 1`, the reading of runs made before revision 2; kept so that they
//! resume as they ran): a synchronized `Free` level, level 0 included, perturbs with probability `γ` and is
//! greedy otherwise, and `Explore` draws `ρ` too.

use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use hacesak_env::Rng;

/// A level's exploration mode for one attempt sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Mode {
    /// Greedy; children are tested too.
    Test,
    /// Every action perturbed; children inherit `Explore`.
    Explore,
    /// The level decides for itself.
    Free,
}

impl Mode {
    /// Index for per-mode counters (`Test`, `Explore`, `Free`).
    pub fn index(self) -> usize {
        match self {
            Mode::Test => 0,
            Mode::Explore => 1,
            Mode::Free => 2,
        }
    }
}

/// Which explorer a level uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ExplorerKind {
    /// `a + b ⊙ N(0, σ²)`.
    Gaussian,
    /// `a + b ⊙ x`, `x ← x − θ x + σ ε`, one process per environment and level, reset at episode start.
    Ou,
    /// Knowledge-based adversarial surprise (Lewis and Clark, `docs/reference/algorithm.md` §4.1).
    Surprise,
}

/// A level's action space and its noise scale.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionSpace {
    /// Lower bounds.
    pub low: Vec<f32>,
    /// Upper bounds.
    pub high: Vec<f32>,
    /// Half-range `b` per dimension.
    pub half: Vec<f32>,
    /// Noise fraction `σ`.
    pub sigma: f32,
    /// Noise std per dimension: `σ × b`.
    pub noise_std: Vec<f32>,
}

impl ActionSpace {
    /// Bounds with noise std `sigma` × half-range.
    pub fn new(low: Vec<f32>, high: Vec<f32>, sigma: f32) -> Self {
        let half: Vec<f32> = low.iter().zip(&high).map(|(l, h)| (h - l) / 2.0).collect();
        let noise_std = half.iter().map(|b| sigma * b).collect();
        Self { low, high, half, sigma, noise_std }
    }

    /// The number of action (or subgoal) dimensions.
    pub fn dim(&self) -> usize {
        self.low.len()
    }
}

/// The exploration constants of one level.
#[derive(Debug, Clone, PartialEq)]
pub struct ExploreParams {
    /// Synchronized (`true`) or independent (`false`, HAC) exploration.
    pub sync: bool,
    /// `γ_i`: probability that a synchronized `Free` level perturbs a decision.
    pub gamma: f64,
    /// `ρ`: probability of a uniform random action when perturbing.
    pub rho: f64,
    /// `λ`: probability that an emitted subgoal is tested.
    pub lambda: f64,
    /// How a perturbing decision draws its noise (`hac.explorer`: Gaussian, Ornstein-Uhlenbeck or surprise).
    pub kind: ExplorerKind,
    /// OU mean reversion `θ`.
    pub ou_theta: f32,
    /// A synchronized `Free` level's fallback is the greedy action (`hac.sync_fallback = greedy`; levels above
    /// 0 only); otherwise HAC's uniform random action.
    pub greedy_fallback: bool,
    /// The reading of `docs/reference/algorithm.md` §3 the level follows: 2 (the method), or 1 (runs made before it).
    pub revision: u8,
    /// What a surprise explorer's Lewis gives for a decision (the reading of `docs/reference/algorithm.md` §4).
    pub lewis: LewisOutput,
}

/// What a surprise explorer's Lewis gives for a decision, by the reading of `docs/reference/algorithm.md` §4.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LewisOutput {
    /// A bounded perturbation `δ ∈ [−1, 1]^d` of the greedy action, `a + σ b ⊙ δ` (revision 1; revision 2's
    /// `hac.surprise.output = perturbation`).
    Perturbation,
    /// The exploratory action itself (revision 2's `hac.surprise.output = action`).
    Action,
    /// Per-axis scales `m` and a shift of the Gaussian noise, `a + b ⊙ σ ⊙ (m ⊙ ε + shift)` (revision 3,
    /// §4.1): before Lewis learns (`m = 1`, no shift) the Gaussian explorer, draw for draw.
    #[default]
    Shape,
}

/// Who chose the action a level took in one decision (the executed rows of revision 3 keep it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub enum Chooser {
    /// The level's explorer (Gaussian, OU or surprise).
    #[default]
    Explorer,
    /// HAC's uniform random action.
    Uniform,
    /// The greedy action as a synchronized `Free` level's fallback (`hac.sync_fallback = greedy`).
    Greedy,
    /// The greedy action of a level in `Test`.
    Test,
}

impl Chooser {
    /// A small integer code (stored with executed rows).
    pub fn code(self) -> u8 {
        match self {
            Chooser::Explorer => 0,
            Chooser::Uniform => 1,
            Chooser::Greedy => 2,
            Chooser::Test => 3,
        }
    }

    /// The chooser of [`Chooser::code`] (`None` for another value).
    pub fn from_code(c: u8) -> Option<Self> {
        [Chooser::Explorer, Chooser::Uniform, Chooser::Greedy, Chooser::Test].get(usize::from(c)).copied()
    }
}

/// The fallback of a synchronized `Free` level that does not explore (`hac.sync_fallback`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SyncFallback {
    /// HAC's uniform random action over the level's range (the report's public code; the default).
    #[default]
    Random,
    /// The greedy action at levels above 0 (Alg. 2's lines 16–18 read literally; an ablation).
    Greedy,
}

/// The explorer-specific source of a perturbation for one decision.
pub enum Noise<'a> {
    /// Fresh Gaussian noise.
    Gaussian,
    /// This environment's OU process state for the level (advanced when used).
    Ou(&'a mut [f32]),
    /// Lewis's proposal `δ ∈ [−1, 1]^d` for this row: the action is `a + σ b ⊙ δ`.
    Surprise(&'a [f32]),
    /// Lewis's proposed action for this row (`hac.surprise.output = action`): the action is the proposal.
    Action(&'a [f32]),
    /// Revision 3's shaping for this row: per-axis scales `m` and a shift, both in units of `σ b`; the action
    /// is `a + σ b ⊙ (m ⊙ ε + shift)`, `ε` one standard normal per dimension drawn where the Gaussian
    /// explorer draws its own (so `m = 1` and a zero shift give the Gaussian explorer's action bit for bit).
    Shaped {
        /// Per-axis noise scales `m(z)` (their squares average 1).
        scale: &'a [f32],
        /// The shift `κ tanh(w)` (zero for the `scale` shape).
        shift: &'a [f32],
    },
}

/// What one decision did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Decision {
    /// Whether the action was perturbed.
    pub perturbed: bool,
    /// Who chose the action.
    pub chosen: Chooser,
    /// The mode handed to the child with the emitted subgoal.
    pub child: Mode,
}

/// Turns the greedy action in `a` into the action taken (in place), following the level's `mode`.
pub fn decide(
    a: &mut [f32],
    space: &ActionSpace,
    mode: Mode,
    p: &ExploreParams,
    noise: Noise<'_>,
    rng: &mut Rng,
) -> Decision {
    if mode == Mode::Test {
        return Decision { perturbed: false, chosen: Chooser::Test, child: Mode::Test };
    }
    if p.revision == 1 {
        return decide_revision_1(a, space, mode, p, noise, rng);
    }
    /// What an untested decision does.
    #[derive(PartialEq)]
    enum Act {
        Explorer,
        Uniform,
        Greedy,
    }
    let act = match (p.sync, mode) {
        (false, _) if rng.random::<f64>() < p.rho => Act::Uniform,
        (false, _) | (true, Mode::Explore) => Act::Explorer,
        _ if rng.random::<f64>() < p.gamma => Act::Explorer,
        _ if p.greedy_fallback => Act::Greedy,
        _ => Act::Uniform,
    };
    match act {
        Act::Uniform => uniform(a, space, rng),
        Act::Explorer => explore(a, space, p, noise, rng),
        Act::Greedy => {}
    }
    let tested = rng.random::<f64>() < p.lambda;
    let child = if tested {
        Mode::Test
    } else if p.sync && act == Act::Explorer {
        Mode::Explore
    } else {
        Mode::Free
    };
    let chosen = match act {
        Act::Explorer => Chooser::Explorer,
        Act::Uniform => Chooser::Uniform,
        Act::Greedy => Chooser::Greedy,
    };
    Decision { perturbed: act != Act::Greedy, chosen, child }
}

/// A uniform random action over the level's bounds.
fn uniform(a: &mut [f32], space: &ActionSpace, rng: &mut Rng) {
    for (d, x) in a.iter_mut().enumerate() {
        *x = rng.random_range(space.low[d]..=space.high[d]);
    }
}

/// The explorer's action from the greedy one, clipped to the bounds.
fn explore(a: &mut [f32], space: &ActionSpace, p: &ExploreParams, noise: Noise<'_>, rng: &mut Rng) {
    match noise {
        Noise::Gaussian => {
            for (d, x) in a.iter_mut().enumerate() {
                let z: f32 = StandardNormal.sample(rng);
                *x += space.noise_std[d] * z;
            }
        }
        Noise::Ou(state) => {
            for (d, x) in a.iter_mut().enumerate() {
                let z: f32 = StandardNormal.sample(rng);
                state[d] += -p.ou_theta * state[d] + space.sigma * z;
                *x += space.half[d] * state[d];
            }
        }
        Noise::Surprise(delta) => {
            for (d, x) in a.iter_mut().enumerate() {
                *x += space.noise_std[d] * delta[d];
            }
        }
        Noise::Action(proposal) => a.copy_from_slice(proposal),
        Noise::Shaped { scale, shift } => {
            for (d, x) in a.iter_mut().enumerate() {
                let z: f32 = StandardNormal.sample(rng);
                // Without a shift the same product as the Gaussian explorer's, so `m = 1` is bit for bit.
                let u = if shift[d] == 0.0 { scale[d] * z } else { scale[d] * z + shift[d] };
                *x += space.noise_std[d] * u;
            }
        }
    }
    for (d, x) in a.iter_mut().enumerate() {
        *x = x.clamp(space.low[d], space.high[d]);
    }
}

/// [`decide`] under revision 1's reading (runs made before revision 2): a synchronized `Free` level perturbs
/// with probability `γ` and is greedy otherwise (level 0 included), and every perturbation draws `ρ`.
fn decide_revision_1(
    a: &mut [f32],
    space: &ActionSpace,
    mode: Mode,
    p: &ExploreParams,
    noise: Noise<'_>,
    rng: &mut Rng,
) -> Decision {
    let perturbed = match (p.sync, mode) {
        (false, _) | (true, Mode::Explore) => true,
        _ => rng.random::<f64>() < p.gamma,
    };
    let mut chosen = Chooser::Greedy;
    if perturbed {
        if rng.random::<f64>() < p.rho {
            uniform(a, space, rng);
            chosen = Chooser::Uniform;
        } else {
            explore(a, space, p, noise, rng);
            chosen = Chooser::Explorer;
        }
    }
    let tested = rng.random::<f64>() < p.lambda;
    let child = if tested {
        Mode::Test
    } else if p.sync && perturbed {
        Mode::Explore
    } else {
        Mode::Free
    };
    Decision { perturbed, chosen, child }
}

/// HAC's `choose_action` [HAC §1.4]: greedy when `greedy` (evaluation or a tested level; the emitted subgoal is
/// then tested iff this level is), otherwise Gaussian/uniform perturbation and a `λ` test draw. Returns whether
/// the emitted subgoal is tested. Equal to [`decide`] with `sync = false` and a Gaussian explorer.
pub fn choose_action(
    a: &mut [f32],
    space: &ActionSpace,
    greedy: bool,
    tested: bool,
    rho: f64,
    lambda: f64,
    rng: &mut Rng,
) -> bool {
    if greedy {
        return tested;
    }
    let p = ExploreParams {
        sync: false,
        gamma: 1.0,
        rho,
        lambda,
        kind: ExplorerKind::Gaussian,
        ou_theta: 0.0,
        greedy_fallback: false,
        revision: 2,
        lewis: LewisOutput::Shape,
    };
    decide(a, space, Mode::Free, &p, Noise::Gaussian, rng).child == Mode::Test
}

#[cfg(test)]
mod tests {
    use super::*;
    use hacesak_env::make_rng;

    fn params(sync: bool, kind: ExplorerKind) -> ExploreParams {
        ExploreParams {
            sync,
            gamma: 0.5,
            rho: 0.0,
            lambda: 0.0,
            kind,
            ou_theta: 0.15,
            greedy_fallback: false,
            revision: 2,
            lewis: LewisOutput::Perturbation,
        }
    }

    /// Over `n` decisions from the greedy action 0 in `[−1, 1]` with a tiny explorer noise: how many took the
    /// explorer's action (within 1e-6 of 0; a uniform draw lands there once in 10⁶), a uniform one (farther), or
    /// the greedy one (exactly 0); and the children's modes.
    fn tally(mode: Mode, p: &ExploreParams, n: usize, rng: &mut Rng) -> ([usize; 3], [usize; 3]) {
        let sp = ActionSpace::new(vec![-1.0], vec![1.0], 1e-8);
        let (mut acts, mut children) = ([0usize; 3], [0usize; 3]);
        for _ in 0..n {
            let mut a = [0.0f32];
            let d = decide(&mut a, &sp, mode, p, Noise::Gaussian, rng);
            let kind = if !d.perturbed {
                assert_eq!(a[0], 0.0, "not perturbed but changed");
                2
            } else if a[0].abs() < 1e-6 {
                0
            } else {
                1
            };
            acts[kind] += 1;
            children[d.child.index()] += 1;
        }
        (acts, children)
    }

    /// `|x − n p| ≤ 5 σ` of a binomial count.
    fn near(x: usize, n: usize, p: f64) -> bool {
        (x as f64 - n as f64 * p).abs() <= 5.0 * (n as f64 * p * (1.0 - p)).sqrt() + 1.0
    }

    #[test]
    fn a_free_level_with_the_random_fallback_makes_hacs_choice_and_hands_down_explore_with_the_explorer() {
        let mut rng = make_rng(7, 0, 0);
        let n = 20_000;
        // HAC: ρ = 0.2 uniform, else the explorer; the child stays Free.
        let hac = ExploreParams { rho: 0.2, ..params(false, ExplorerKind::Gaussian) };
        let (acts, children) = tally(Mode::Free, &hac, n, &mut rng);
        assert!(near(acts[1], n, 0.2) && acts[2] == 0 && children == [0, 0, n], "{acts:?} {children:?}");
        // Synchronized Free with γ = 1 − ρ: the same shares; exactly the explorer's decisions hand down Explore.
        let sync = ExploreParams { rho: 0.2, gamma: 0.8, ..params(true, ExplorerKind::Gaussian) };
        let (acts, children) = tally(Mode::Free, &sync, n, &mut rng);
        assert!(near(acts[1], n, 0.2) && acts[2] == 0, "{acts:?}");
        assert_eq!(children, [0, acts[0], acts[1]]);
        // γ set apart from ρ: the fallback has probability 1 − γ, whatever ρ.
        let other = ExploreParams { gamma: 0.5, ..sync.clone() };
        let (acts, _) = tally(Mode::Free, &other, n, &mut rng);
        assert!(near(acts[1], n, 0.5), "{acts:?}");
    }

    #[test]
    fn explore_takes_the_explorers_action_every_time_and_never_a_uniform_one() {
        let mut rng = make_rng(8, 0, 0);
        let p = ExploreParams { rho: 1.0, gamma: 0.0, ..params(true, ExplorerKind::Gaussian) };
        assert_eq!(tally(Mode::Explore, &p, 5000, &mut rng), ([5000, 0, 0], [0, 5000, 0]));
    }

    #[test]
    fn the_greedy_fallback_keeps_the_greedy_action_and_the_child_free() {
        let mut rng = make_rng(9, 0, 0);
        let n = 20_000;
        let p = ExploreParams { rho: 0.2, gamma: 0.3, greedy_fallback: true, ..params(true, ExplorerKind::Gaussian) };
        let (acts, children) = tally(Mode::Free, &p, n, &mut rng);
        assert!(near(acts[0], n, 0.3) && acts[1] == 0, "{acts:?}");
        assert_eq!(children, [0, acts[0], acts[2]]);
    }

    #[test]
    fn revision_1_is_kept_for_the_runs_made_under_it() {
        // γ-gated perturbations, greedy otherwise; Explore draws ρ too.
        let mut rng = make_rng(10, 0, 0);
        let n = 20_000;
        let p = ExploreParams { rho: 0.2, gamma: 0.5, revision: 1, ..params(true, ExplorerKind::Gaussian) };
        let (acts, children) = tally(Mode::Free, &p, n, &mut rng);
        assert!(near(acts[2], n, 0.5) && near(acts[1], n, 0.1), "{acts:?}");
        assert_eq!(children, [0, acts[0] + acts[1], acts[2]]);
        let (acts, _) = tally(Mode::Explore, &p, n, &mut rng);
        assert!(near(acts[1], n, 0.2) && acts[2] == 0, "{acts:?}");
    }

    #[test]
    fn noise_std_is_sigma_times_half_range() {
        let sp = ActionSpace::new(vec![-2.0, 0.0], vec![2.0, 10.0], 0.1);
        assert_eq!(sp.noise_std, vec![0.2, 0.5]);
        let mut rng = make_rng(0, 0, 0);
        let n = 20_000;
        let mut sum = [0f64; 2];
        for _ in 0..n {
            let mut a = [0.0, 5.0];
            choose_action(&mut a, &sp, false, false, 0.0, 0.0, &mut rng);
            sum[0] += (a[0] as f64).powi(2);
            sum[1] += (a[1] as f64 - 5.0).powi(2);
        }
        let std = [(sum[0] / n as f64).sqrt(), (sum[1] / n as f64).sqrt()];
        assert!((std[0] - 0.2).abs() < 0.01 && (std[1] - 0.5).abs() < 0.02, "{std:?}");
    }

    #[test]
    fn greedy_keeps_action_and_propagates_test() {
        let sp = ActionSpace::new(vec![-1.0], vec![1.0], 0.5);
        let mut rng = make_rng(0, 0, 0);
        let mut a = [0.3];
        assert!(choose_action(&mut a, &sp, true, true, 1.0, 0.0, &mut rng));
        assert!(!choose_action(&mut a, &sp, true, false, 1.0, 1.0, &mut rng));
        assert_eq!(a, [0.3]);
        for sync in [false, true] {
            let d = decide(&mut a, &sp, Mode::Test, &params(sync, ExplorerKind::Gaussian), Noise::Gaussian, &mut rng);
            assert_eq!(d, Decision { perturbed: false, chosen: Chooser::Test, child: Mode::Test });
            assert_eq!(a, [0.3]);
        }
    }

    #[test]
    fn perturbed_and_random_actions_respect_bounds_and_rates() {
        let sp = ActionSpace::new(vec![-1.0, 3.0], vec![1.0, 4.0], 2.0);
        let mut rng = make_rng(1, 0, 0);
        let mut tested = 0;
        for _ in 0..10_000 {
            let mut a = [0.9, 3.9];
            tested += choose_action(&mut a, &sp, false, false, 0.2, 0.3, &mut rng) as usize;
            assert!((-1.0..=1.0).contains(&a[0]) && (3.0..=4.0).contains(&a[1]), "{a:?}");
        }
        assert!((2800..3200).contains(&tested), "λ = 0.3 gives {tested} / 10000");
        let mut ou = [0.0f32; 2];
        for kind in [ExplorerKind::Ou, ExplorerKind::Surprise] {
            for _ in 0..2000 {
                let mut a = [0.9, 3.9];
                let noise = match kind {
                    ExplorerKind::Ou => Noise::Ou(&mut ou),
                    _ => Noise::Surprise(&[1.0, 1.0]),
                };
                decide(&mut a, &sp, Mode::Explore, &params(true, kind), noise, &mut rng);
                assert!((-1.0..=1.0).contains(&a[0]) && (3.0..=4.0).contains(&a[1]), "{a:?}");
            }
        }
    }

    #[test]
    fn mode_rules() {
        let sp = ActionSpace::new(vec![-1.0], vec![1.0], 0.1);
        let mut rng = make_rng(2, 0, 0);
        let count = |mode: Mode, p: &ExploreParams, rng: &mut Rng| {
            let (mut perturbed, mut children) = (0, [0usize; 3]);
            for _ in 0..10_000 {
                let mut a = [0.0];
                let d = decide(&mut a, &sp, mode, p, Noise::Gaussian, rng);
                perturbed += d.perturbed as usize;
                children[d.child.index()] += 1;
            }
            (perturbed, children)
        };
        // Independent: Free always perturbs and never hands down Explore.
        let ind = params(false, ExplorerKind::Gaussian);
        let (pert, ch) = count(Mode::Free, &ind, &mut rng);
        assert_eq!((pert, ch), (10_000, [0, 0, 10_000]));
        // Synchronized Free: every decision acts (the explorer with γ = 0.5, else the uniform fallback); exactly
        // the explorer's hand down Explore.
        let syn = params(true, ExplorerKind::Gaussian);
        let (pert, ch) = count(Mode::Free, &syn, &mut rng);
        assert_eq!(pert, 10_000);
        assert!((4800..5200).contains(&ch[1]) && ch[0] == 0 && ch[1] + ch[2] == 10_000, "{ch:?}");
        // Explore always perturbs and propagates Explore.
        let (pert, ch) = count(Mode::Explore, &syn, &mut rng);
        assert_eq!((pert, ch), (10_000, [0, 10_000, 0]));
        // A test draw dominates: λ = 1 hands down Test whatever the mode.
        let all = ExploreParams { lambda: 1.0, ..syn.clone() };
        for m in [Mode::Explore, Mode::Free] {
            assert_eq!(count(m, &all, &mut rng).1, [10_000, 0, 0]);
        }
    }

    /// OU as implemented: `x_{t+1} = (1 − θ) x_t + σ ε_t`, so the lag-k autocorrelation is `(1 − θ)^k` and the
    /// stationary variance `σ² / (1 − (1 − θ)²)`.
    #[test]
    fn ou_autocorrelation_and_stationary_spread_match_the_process() {
        let theta = 0.15f32;
        // σ small enough that |x| stays far below 1, so nothing is clipped to the bounds ±b.
        let sp = ActionSpace::new(vec![-10.0], vec![10.0], 0.05);
        let p = ExploreParams { gamma: 1.0, ou_theta: theta, ..params(true, ExplorerKind::Ou) };
        let mut rng = make_rng(3, 0, 0);
        let mut x = [0.0f32];
        let n = 200_000;
        let mut xs = Vec::with_capacity(n);
        for t in 0..n + 1000 {
            let mut a = [0.0];
            decide(&mut a, &sp, Mode::Explore, &p, Noise::Ou(&mut x), &mut rng);
            assert!((a[0] - 10.0 * x[0]).abs() < 1e-5, "a = a₀ + b·x: {} vs {}", a[0], x[0]);
            if t >= 1000 {
                xs.push(x[0] as f64);
            }
        }
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
        let want_var = 0.05f64.powi(2) / (1.0 - (1.0 - theta as f64).powi(2));
        assert!((var / want_var - 1.0).abs() < 0.05, "variance {var} vs {want_var}");
        for k in [1usize, 5, 10] {
            let c = xs.windows(k + 1).map(|w| (w[0] - mean) * (w[k] - mean)).sum::<f64>() / (n - k) as f64 / var;
            let want = (1.0 - theta as f64).powi(k as i32);
            assert!((c - want).abs() < 0.03, "lag {k}: {c} vs {want}");
        }
    }
}
