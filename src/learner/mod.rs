//! Learners: a [`LearnerSpec`] (the typetag-registered `[learner]` section
//! of a config) builds the [`OffPolicyLearner`] runtime that a
//! [`Horde`](crate::horde::Horde) drives.
//!
//! # Spec and runtime
//!
//! The two halves of the boundary have different jobs:
//!
//! - a **spec** is configuration: plain data that serde reads from TOML or
//!   JSON and writes back unchanged. It validates its fields
//!   ([`LearnerSpec::validate`]), names the discount γ the shaping needs
//!   ([`LearnerSpec::gamma`]) and [`LearnerSpec::build`]s a runtime for a
//!   [`LearnerShape`] (features, actions, demons). It holds no weights, so a
//!   config round-trips and one spec builds a fresh learner for every run;
//! - a **runtime** is the learner itself: every demon's weights and traces,
//!   allocated once by `build`, in exactly one layout. Its hot path is three
//!   methods ([`OffPolicyLearner::update`], [`OffPolicyLearner::start_episode`],
//!   [`OffPolicyLearner::q_values`]); everything else (batched Q reads, the
//!   weight views used by health checks, diagnostics and saved weights) has
//!   a default.
//!
//! One runtime value owns **every demon** that shares its hyper-parameters
//! (the paper shares α, β, γ, λ among all demons). Per step it receives the
//! features of the transition once, the behaviour probability once, and one
//! reward per demon: only the reward differs between demons. This is what
//! makes a Horde cheap, and it leaves an implementation free to lay out the
//! weights of all demons together (feature-major) for a batched fast path.
//!
//! # Implementations
//!
//! | spec (`type`) | what | runtimes it builds |
//! |---|---|---|
//! | [`GqLambda`] (`gq_lambda`) | Greedy-GQ(λ), Maei & Sutton (2010), the paper's learner | [`PerDemonGq`] (`layout = "per_demon"`), [`BatchedGq<f64>`] (default), [`BatchedGq<f32>`] (`precision = "f32"`) |
//! | [`Tdc`] (`tdc`) | the control form of TDC (Sutton et al. 2009) = Greedy-GQ without traces (Maei et al. 2010) | [`PerDemonTdc`], [`BatchedTdc<f64>`], [`BatchedTdc<f32>`] |
//! | [`QLambda`] (`q_lambda`) | Watkins' Q(λ), the non-gradient baseline (it may diverge off-policy under function approximation) | [`PerDemonQLambda`] |
//!
//! The prediction (policy-evaluation) forms used to check the algorithms
//! against closed-form fixpoints live in [`prediction`], with
//! [`prediction::GtdLambda`], off-policy GTD(λ) for general value functions
//! (cumulant, state-dependent termination, importance ratio ρ = π/μ).
//!
//! ## Two layouts of the same arithmetic
//!
//! [`GqLambda`] and [`Tdc`] have a `layout` field ([`Layout`]): the default
//! `"batched"` stores every demon's weights **feature-major** (one row per
//! state-action feature, one column per demon) and keeps the traces as a
//! shared history of active features with a per-demon cut, so one step costs
//! a few passes over contiguous rows of demons; `"per_demon"` is the
//! straightforward reference, one weight vector and one sparse trace per
//! demon. Both perform the same floating-point operations on every weight,
//! in the same order, so they compute **bit-identical** weights (tested on
//! thousands of tile-coded Mountain Car transitions, both tie rules, with
//! and without traces being cut), and an experiment gives identical curves
//! with either. See `docs/performance.md` for the design and the numbers.

pub mod batched;
#[cfg(test)]
mod equivalence;
mod gq;
mod gtd;
mod qlambda;
#[cfg(test)]
mod state_tests;
mod tdc;
#[cfg(test)]
pub(crate) mod test_mdp;
mod trace;

pub mod prediction;

pub use batched::{BatchedGq, BatchedTdc, Real};
pub use gq::{GqLambda, PerDemonGq};
pub use qlambda::{PerDemonQLambda, QLambda, TraceKind};
pub use tdc::{PerDemonTdc, Tdc};

use crate::error::Diagnostics;
use serde::{Deserialize, Serialize};
use std::fmt::Debug;

/// Sizes a learner is built for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LearnerShape {
    /// State features per action block (the feature map's `num_features`).
    pub num_features: usize,
    /// Active state features per observation (the feature map's `num_active`).
    pub num_active: usize,
    /// Number of actions (weight blocks).
    pub num_actions: usize,
    /// Number of demons (independent weight vectors).
    pub num_demons: usize,
}

impl LearnerShape {
    /// Weights per demon and vector: `num_actions × num_features`
    /// (saturating, so that a memory plan of an absurd shape says "too
    /// much" instead of overflowing; such a shape is never built).
    pub fn num_weights(&self) -> usize {
        self.num_actions.saturating_mul(self.num_features)
    }
}

/// One transition as every demon sees it.
#[derive(Clone, Copy, Debug)]
pub struct Transition<'a> {
    /// Active state features of `s` (length `num_active`).
    pub active: &'a [usize],
    /// The action the behaviour policy took.
    pub action: usize,
    /// `b(a|s)`, the behaviour policy's probability of `action` (> 0).
    pub behaviour_prob: f64,
    /// One reward per demon (already shaped).
    pub rewards: &'a [f64],
    /// Active state features of `s'` (ignored when `terminal`).
    pub next_active: &'a [usize],
    /// `s'` is terminal: no bootstrapping, `φ̄' = 0`.
    pub terminal: bool,
}

/// The `[learner]` section of a config: a learner's hyper-parameters, which
/// build the [`OffPolicyLearner`] runtime.
///
/// # Contract
///
/// - `validate` reports every invalid hyper-parameter into `diag` (fields
///   relative to the learner's own section, e.g. `"alpha"`); `build` is only
///   called on a spec that validated cleanly;
/// - `gamma` is the discount γ the demons learn with (the Horde's shaping
///   uses the same γ: `F = γΦ(s') − Φ(s)`);
/// - `build(shape)` allocates a runtime with zeroed weights for exactly
///   `shape` and never panics for a shape with at least one feature, active
///   feature, action and demon; building twice gives two independent
///   learners that behave identically;
/// - the spec is plain data: `#[serde(deny_unknown_fields)]`, no run-time
///   state, so it round-trips through TOML and JSON (the conformance tests
///   of [`crate::conformance`] check all of this).
#[typetag::serde(tag = "type")]
pub trait LearnerSpec: Send + Sync + Debug + dyn_clone::DynClone {
    /// Reports invalid hyper-parameters (fields relative to `learner`).
    fn validate(&self, diag: &mut Diagnostics);

    /// The discount factor γ.
    fn gamma(&self) -> f64;

    /// A learner for `shape`, with zeroed weights.
    fn build(&self, shape: LearnerShape) -> Box<dyn OffPolicyLearner>;

    /// The bytes of learner state [`Self::build`] would allocate for
    /// `shape` (every demon together), computed **without building**: the
    /// memory plan of an experiment ([`crate::memory::MemoryPlan`]) refuses
    /// a config that cannot fit before anything large is allocated. It must
    /// be at least what the built runtime reports
    /// ([`OffPolicyLearner::state_bytes_per_demon`] × demons) and saturate
    /// rather than overflow for absurd shapes.
    ///
    /// The default assumes four `f64` per weight per demon (θ, w, a trace
    /// and one more: more than Greedy-GQ(λ) holds); a learner that holds
    /// more must override it.
    fn state_bytes(&self, shape: LearnerShape) -> u64 {
        bytes_of(&[4 * 8], shape.num_weights(), shape.num_demons)
    }

    /// Whether the runtimes it builds implement
    /// [`OffPolicyLearner::save_state`] and
    /// [`OffPolicyLearner::load_state`], so that a run can be checkpointed
    /// (`[output] checkpoint_every`). The default is false: a config asking
    /// for checkpoints of such a learner is refused with a message saying
    /// so, rather than resumed wrongly.
    fn can_checkpoint(&self) -> bool {
        false
    }

    /// Whether a Horde may split this learner's demons into consecutive
    /// chunks, each a runtime [`Self::build`] builds for the chunk's demons
    /// alone, and update the chunks in parallel (on several threads:
    /// `horde run --horde-threads`). True only if that changes no bit of any
    /// demon's results: each demon's arithmetic must not depend on how many
    /// other demons its runtime holds, and [`OffPolicyLearner::save_state`]
    /// must hold each array as every demon's values one after the other
    /// (as [`LearnerState::from_weights`] does), so that the chunks' states
    /// concatenate into the state of one runtime and a checkpoint does not
    /// depend on the thread count. The default is false: such a learner
    /// always runs as one runtime on one thread.
    fn splits_demons(&self) -> bool {
        false
    }
}

/// `Σ per_weight × weights × demons` bytes, saturating (for
/// [`LearnerSpec::state_bytes`]).
pub fn bytes_of(per_weight: &[u64], num_weights: usize, num_demons: usize) -> u64 {
    let per: u64 = per_weight.iter().fold(0u64, |a, &b| a.saturating_add(b));
    per.saturating_mul(num_weights as u64)
        .saturating_mul(num_demons as u64)
}

/// A learner's state between two episodes (after an episode's last update,
/// before the next [`OffPolicyLearner::start_episode`]): named arrays of
/// numbers, restored bit for bit by [`OffPolicyLearner::load_state`] into a
/// runtime freshly built for the same spec and shape. A checkpoint of a run
/// stores one per learner.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LearnerState {
    /// `(name, values)` in the learner's own order (e.g. `theta` then `w`,
    /// each every demon's vector one after the other).
    pub arrays: Vec<(String, Vec<f64>)>,
}

impl LearnerState {
    /// The state made of every weight vector of `l` (all demons, demon
    /// after demon), which is the whole state between episodes of a
    /// learner whose [`OffPolicyLearner::start_episode`] clears everything
    /// else (traces and their bookkeeping): the built-in learners.
    pub fn from_weights(l: &dyn OffPolicyLearner) -> Option<Self> {
        let shape = l.shape();
        let nw = shape.num_weights();
        let mut arrays = Vec::new();
        for &name in l.weight_names() {
            let mut all = vec![0.0; nw * shape.num_demons];
            for (d, block) in all.chunks_exact_mut(nw.max(1)).enumerate() {
                if !l.read_weights(name, d, block) {
                    return None;
                }
            }
            arrays.push((name.to_string(), all));
        }
        Some(Self { arrays })
    }

    /// Writes the arrays of [`Self::from_weights`] back into `l` and starts
    /// a fresh episode; false (with a message) if a name or length does not
    /// fit `l`.
    pub fn into_weights(&self, l: &mut dyn OffPolicyLearner) -> Result<(), String> {
        let shape = l.shape();
        let nw = shape.num_weights();
        let names = l.weight_names();
        if self.arrays.len() != names.len() {
            return Err(format!(
                "the state holds {} arrays, the learner has {} weight vectors ({})",
                self.arrays.len(),
                names.len(),
                names.join(", ")
            ));
        }
        for ((name, values), &want) in self.arrays.iter().zip(names) {
            if name != want || values.len() != nw * shape.num_demons {
                return Err(format!(
                    "array `{name}` of {} values does not fit weight vector `{want}` of {} demons x {nw} weights",
                    values.len(),
                    shape.num_demons
                ));
            }
            for (d, block) in values.chunks_exact(nw.max(1)).enumerate() {
                if !l.write_weights(name, d, block) {
                    return Err(format!("the learner refused weights `{name}` of demon {d}"));
                }
            }
        }
        l.start_episode();
        Ok(())
    }
}

dyn_clone::clone_trait_object!(LearnerSpec);

/// A learner of greedy-policy action values for many demons, off-policy:
/// the runtime a [`LearnerSpec`] builds and a Horde drives.
///
/// # Contract
///
/// - `start_episode` clears eligibility traces (called at every episode
///   start, including after a truncation);
/// - `update` learns from one transition for every demon (one reward per
///   demon in `t.rewards`); the target policy is greedy with respect to each
///   demon's own current `Q`; demons never interact (demon `d`'s weights
///   depend only on the transitions and its own rewards);
/// - `q_values` writes `Q_d(s, ·)` for the active features of `s` into `out`
///   (length `num_actions`), summing the active weights in the order given
///   (tiling order), so that every code path that must agree bit for bit
///   does; `q_all` and `q_members` agree with it bit for bit;
/// - nothing panics, and nothing allocates in `update`, for inputs of the
///   built shape (indices below `num_features`, actions below `num_actions`).
///
/// Only `shape`, `start_episode`, `update` and `q_values` must be written;
/// the rest are defaults that a batched implementation overrides for speed
/// or a learner overrides to expose its weights.
pub trait OffPolicyLearner: Send + Sync + Debug {
    /// The shape it was built for.
    fn shape(&self) -> LearnerShape;

    /// Clears eligibility traces.
    fn start_episode(&mut self);

    /// Learns from one transition, for every demon.
    fn update(&mut self, t: &Transition<'_>);

    /// Writes `Q_demon(s, a)` for every action `a` into `out`.
    fn q_values(&self, demon: usize, active: &[usize], out: &mut [f64]);

    /// Writes every demon's `Q(s, ·)` into `out` (demons × actions,
    /// row-major). The default calls [`Self::q_values`] per demon.
    fn q_all(&self, active: &[usize], out: &mut [f64]) {
        let na = self.shape().num_actions.max(1);
        for (d, row) in out.chunks_exact_mut(na).enumerate() {
            self.q_values(d, active, row);
        }
    }

    /// Writes the `Q(s, ·)` of each demon of `members` into `out` (members ×
    /// actions, row-major: `out[m · num_actions + a]` for `members[m]`), as
    /// an ensemble needs. The default calls [`Self::q_values`] per member; a
    /// feature-major learner reads each active row once for all members.
    fn q_members(&self, members: &[usize], active: &[usize], out: &mut [f64]) {
        let na = self.shape().num_actions.max(1);
        for (row, &d) in out.chunks_exact_mut(na).zip(members) {
            self.q_values(d, active, row);
        }
    }

    /// Writes the contribution of each active feature to `Q_demon(s, ·)`:
    /// `out[k · num_actions + a]` (length `active.len() · num_actions`) is the
    /// action value `demon` would give with `active[k]` as the only active
    /// feature. For a linear learner (`Q(s, a) = Σ_k θ[a, active[k]]`, every
    /// learner of this crate) these parts sum to [`Self::q_values`] up to
    /// rounding; with a tile coder part `k` is tiling `k`'s own estimate of
    /// `Q(s, a)` divided by the number of tilings. Read by voting rules that
    /// measure a demon's confidence
    /// ([`VotingRule::uses_parts`](crate::voting::VotingRule::uses_parts));
    /// never on the learning path. The default calls [`Self::q_values`] once
    /// per active feature.
    fn q_parts(&self, demon: usize, active: &[usize], out: &mut [f64]) {
        let na = self.shape().num_actions.max(1);
        for (row, k) in out.chunks_exact_mut(na).zip(0..active.len()) {
            self.q_values(demon, &active[k..k + 1], row);
        }
    }

    /// Bytes of learner state (weights, traces, scratch) per demon; 0 if
    /// unknown. For benchmarks and capacity planning.
    fn state_bytes_per_demon(&self) -> usize {
        0
    }

    /// The names of the per-demon weight vectors this learner exposes,
    /// primary first (`Q = θᵀφ` for the first): e.g. `["theta", "w"]`.
    /// Health checks scan the first; diagnostics and saved weights use all
    /// of them. The default exposes none (then the Horde's health checks see
    /// nothing).
    fn weight_names(&self) -> &'static [&'static str] {
        &[]
    }

    /// Copies weight vector `name` of `demon` into `out` (action-major:
    /// `out[a · num_features + i]`, length [`LearnerShape::num_weights`]), as
    /// f64. Returns false (leaving `out` as it was) for an unknown name, a
    /// demon out of range or a wrong length. Not the hot path.
    fn read_weights(&self, name: &str, demon: usize, out: &mut [f64]) -> bool {
        let _ = (name, demon, out);
        false
    }

    /// Overwrites weight vector `name` of `demon` with `values` (layout as
    /// in [`Self::read_weights`]; an f32 learner rounds). Returns false,
    /// changing nothing, for an unknown name, a demon out of range or a
    /// wrong length. Traces are not touched: call it between episodes.
    fn write_weights(&mut self, name: &str, demon: usize, values: &[f64]) -> bool {
        let _ = (name, demon, values);
        false
    }

    /// The learner's whole state between episodes (see [`LearnerState`]),
    /// for checkpoints; `None` (the default) if it cannot be saved, and then
    /// its spec's [`LearnerSpec::can_checkpoint`] must be false.
    fn save_state(&self) -> Option<LearnerState> {
        None
    }

    /// Restores a state from [`Self::save_state`] of a runtime of the same
    /// spec and shape, then starts an episode: afterwards the learner
    /// behaves exactly (bit for bit) as the saved one would have. An error
    /// says what does not fit; the default cannot restore anything.
    fn load_state(&mut self, state: &LearnerState) -> Result<(), String> {
        let _ = state;
        Err("this learner cannot restore a saved state".into())
    }

    /// The first demon in index order that is not `skip`ped and whose
    /// primary weights hold a non-finite value or one of magnitude above
    /// `bound`, with the first such value (in action-major order). The
    /// default reads every demon's primary vector through
    /// [`Self::read_weights`] (one allocation per call); a feature-major
    /// learner scans its rows in place. `skip` has one entry per demon.
    fn find_unhealthy(&self, bound: f64, skip: &[bool]) -> Option<(usize, f64)> {
        let shape = self.shape();
        let name = *self.weight_names().first()?;
        let mut buf = vec![0.0; shape.num_weights()];
        (0..shape.num_demons)
            .filter(|&d| !skip.get(d).copied().unwrap_or(false))
            .find_map(|d| {
                if !self.read_weights(name, d, &mut buf) {
                    return None;
                }
                buf.iter()
                    .copied()
                    .find(|v| !(v.is_finite() && v.abs() <= bound))
                    .map(|v| (d, v))
            })
    }
}

/// `save_state`/`load_state` through [`LearnerState::from_weights`]: for a
/// runtime whose `start_episode` clears everything but its weight vectors.
macro_rules! state_by_weights {
    () => {
        fn save_state(&self) -> Option<$crate::learner::LearnerState> {
            $crate::learner::LearnerState::from_weights(self)
        }

        fn load_state(&mut self, state: &$crate::learner::LearnerState) -> Result<(), String> {
            state.into_weights(self)
        }
    };
}
pub(crate) use state_by_weights;

/// Demon `demon`'s block of a demon-major weight array (`nw` weights each).
#[inline]
pub(crate) fn demon_block(weights: &[f64], nw: usize, demon: usize) -> &[f64] {
    &weights[demon * nw..(demon + 1) * nw]
}

/// [`OffPolicyLearner::read_weights`] for a demon-major array: copies
/// `demon`'s block into `out` if the sizes fit.
pub(crate) fn read_block(weights: &[f64], nw: usize, demon: usize, out: &mut [f64]) -> bool {
    if out.len() != nw || (demon + 1) * nw > weights.len() {
        return false;
    }
    out.copy_from_slice(demon_block(weights, nw, demon));
    true
}

/// [`OffPolicyLearner::write_weights`] for a demon-major array.
pub(crate) fn write_block(weights: &mut [f64], nw: usize, demon: usize, values: &[f64]) -> bool {
    if values.len() != nw || (demon + 1) * nw > weights.len() {
        return false;
    }
    weights[demon * nw..(demon + 1) * nw].copy_from_slice(values);
    true
}

/// Weight vector `name` of demon `d` of `l` (test helper; panics if the
/// learner does not expose it).
#[cfg(test)]
pub(crate) fn weights_of(l: &dyn OffPolicyLearner, name: &str, d: usize) -> Vec<f64> {
    let mut out = vec![0.0; l.shape().num_weights()];
    assert!(
        l.read_weights(name, d, &mut out),
        "no weights `{name}` of demon {d}"
    );
    out
}

/// The hyper-parameters of a GQ(λ)/TDC runtime, resolved at build time:
/// the per-weight steps (after [`StepSizes`]) and the conventions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Params {
    /// Per-weight step of θ.
    pub(crate) alpha: f64,
    /// Per-weight step of w.
    pub(crate) beta: f64,
    /// Discount γ.
    pub(crate) gamma: f64,
    /// Trace decay λ (0 for TDC).
    pub(crate) lambda: f64,
    /// The greedy target's tie rule.
    pub(crate) ties: GreedyTies,
    /// Where ρ enters the trace (GQ(λ) only).
    pub(crate) form: TraceForm,
}

/// How a learner lays out the weights of its demons (same arithmetic, same
/// results bit for bit; only the speed differs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Layout {
    /// Feature-major weights and a shared trace history: the fast path (the
    /// default).
    #[default]
    Batched,
    /// One weight vector and one sparse trace per demon: the reference.
    PerDemon,
}

impl Layout {
    /// Whether this is the default layout (it is then not serialised, so
    /// configs written before the field existed round-trip unchanged).
    pub fn is_batched(&self) -> bool {
        *self == Layout::Batched
    }
}

/// The floating-point type of a batched learner's weights and traces.
///
/// [`Precision::F64`] (the default) is bit-identical to the per-demon
/// reference and to every committed result. [`Precision::F32`] stores θ, w
/// and e as `f32` and does all per-demon arithmetic in `f32`: half the bytes
/// per demon and twice the lanes per vector instruction, at the price of
/// rounding: `Q` stays within a tested tolerance of the f64 reference (1e-4
/// relative; 1e-2 with λ = 0.9's long traces), so learning curves are close
/// to but not the f64 ones bit for bit. It needs `layout = "batched"` and is
/// never chosen silently. Measured speed-up and differences:
/// `docs/performance.md` ("Precision" and "f32").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Precision {
    /// 64-bit weights (the default).
    #[default]
    F64,
    /// 32-bit weights (batched layout only).
    F32,
}

impl Precision {
    /// Whether this is the default precision (then not serialised, so
    /// configs and result hashes written before the field existed are
    /// unchanged).
    pub fn is_default(&self) -> bool {
        *self == Precision::F64
    }
}

/// Reports `precision = "f32"` with `layout = "per_demon"` (the reference
/// layout is f64 only).
pub(crate) fn validate_precision(diag: &mut Diagnostics, precision: Precision, layout: Layout) {
    if precision == Precision::F32 && layout == Layout::PerDemon {
        diag.push(
            "precision",
            "\"f32\" needs layout = \"batched\" (the per-demon reference is f64 only); \
             allowed with \"per_demon\": \"f64\"",
        );
    }
}

/// Where the importance-sampling ratio `ρ = π(a|s)/b(a|s)` enters
/// Greedy-GQ(λ)'s eligibility trace.
///
/// The paper does not write its trace out; it cites Maei & Sutton (2010),
/// whose GQ(λ) uses `e ← φ + γλρe` (the default). The other reading,
/// `e ← ρ(φ + γλe)`, is the trace of the state-value GTD(λ)/off-policy
/// TD(λ) family; under a greedy target it also zeroes the current feature
/// when the behaviour action is not greedy, and weighs it by ρ when it is.
/// The two agree when `ρ = 1` on every step (on-policy). This switch exists
/// so that the choice can be measured (`experiments/paper/ablation_trace_form.toml`,
/// `docs/reproduction.md`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TraceForm {
    /// `e ← φ + γλρ·e`: ρ multiplies the old trace only (GQ(λ), Maei &
    /// Sutton 2010; the default).
    #[default]
    RhoOnOldTrace,
    /// `e ← ρ·(φ + γλ·e)`: ρ multiplies the whole new trace.
    RhoOnWholeTrace,
}

impl TraceForm {
    /// Whether this is the default form (it is then not serialised, so
    /// configs and result hashes written before the field existed are
    /// unchanged).
    pub fn is_default(&self) -> bool {
        *self == TraceForm::RhoOnOldTrace
    }

    /// The amount a step adds to the trace entry of each active feature:
    /// 1 for [`TraceForm::RhoOnOldTrace`], ρ for
    /// [`TraceForm::RhoOnWholeTrace`].
    #[inline(always)]
    pub fn increment(self, rho: f64) -> f64 {
        match self {
            TraceForm::RhoOnOldTrace => 1.0,
            TraceForm::RhoOnWholeTrace => rho,
        }
    }
}

/// How the configured step sizes α and β relate to the per-weight step.
///
/// With tile coding, `num_active` weights move on every update, so a
/// per-weight step of α moves `Q` by about `num_active · α`. The paper's
/// Mountain Car parameters (α = 0.1, β = 0.0001, 10 tilings) are those of
/// RLPark's Greedy-GQ Mountain Car test, which divides both by the number of
/// active features; with α = 0.1 per weight every learner fails. So the
/// default is [`StepSizes::PerActiveFeature`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StepSizes {
    /// Per-weight step = configured / `num_active` (the default).
    #[default]
    PerActiveFeature,
    /// Per-weight step = configured.
    PerWeight,
    /// α per active feature, β per weight: the primary step divided by
    /// `num_active`, the secondary step as configured (an ablation of the
    /// RLPark reading, which divides both; the paper states neither).
    BetaPerWeight,
}

impl StepSizes {
    /// The per-weight step for a configured step `value` of the primary
    /// weights (α).
    pub fn per_weight(self, value: f64, num_active: usize) -> f64 {
        match self {
            StepSizes::PerActiveFeature | StepSizes::BetaPerWeight => {
                value / num_active.max(1) as f64
            }
            StepSizes::PerWeight => value,
        }
    }

    /// The per-weight step for a configured step `value` of the secondary
    /// weights (β): as [`per_weight`](Self::per_weight), except that
    /// [`StepSizes::BetaPerWeight`] leaves it undivided.
    pub fn secondary_per_weight(self, value: f64, num_active: usize) -> f64 {
        match self {
            StepSizes::BetaPerWeight => value,
            other => other.per_weight(value, num_active),
        }
    }
}

/// How a demon's greedy target policy treats exactly tied action values.
///
/// Early in learning many `Q` values are exactly equal (weights still zero),
/// so this choice decides `ρ = π(a|s)/b(a|s)` and `φ̄'` on many steps.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GreedyTies {
    /// π is uniform over the `k` tied maximising actions: `π(a|s) = 1/k` for
    /// each of them, `φ̄'` is the mean of their features (the default).
    #[default]
    Uniform,
    /// π picks the first (lowest-index) maximising action, as RLPark does.
    First,
}

/// The greedy target policy's view of `q`: returns `(k, first)` where `k` is
/// the number of actions tied at the maximum and `first` the lowest of them,
/// and writes `π(a)` for every action into `pi` (for the given tie rule).
#[inline]
pub fn greedy_policy(q: &[f64], ties: GreedyTies, pi: &mut [f64]) -> (usize, usize) {
    let mut best = f64::NEG_INFINITY;
    let mut first = 0;
    let mut k = 0;
    for (a, &v) in q.iter().enumerate() {
        if v > best {
            best = v;
            first = a;
            k = 1;
        } else if v == best {
            k += 1;
        }
    }
    match ties {
        GreedyTies::Uniform => {
            let p = 1.0 / k.max(1) as f64;
            for (a, slot) in pi.iter_mut().enumerate() {
                *slot = if q[a] == best { p } else { 0.0 };
            }
        }
        GreedyTies::First => {
            for (a, slot) in pi.iter_mut().enumerate() {
                *slot = if a == first { 1.0 } else { 0.0 };
            }
        }
    }
    (k, first)
}

/// Validates the hyper-parameters every learner shares.
pub(crate) fn validate_common(
    diag: &mut Diagnostics,
    alpha: f64,
    gamma: f64,
    lambda: Option<f64>,
    beta: Option<f64>,
) {
    diag.positive("alpha", alpha);
    diag.in_range("gamma", gamma, 0.0, 1.0);
    if let Some(l) = lambda {
        diag.in_range("lambda", l, 0.0, 1.0);
    }
    if let Some(b) = beta {
        diag.positive("beta", b);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn greedy_policy_ties() {
        let mut pi = [0.0; 3];
        assert_eq!(
            greedy_policy(&[1.0, 3.0, 3.0], GreedyTies::Uniform, &mut pi),
            (2, 1)
        );
        assert_eq!(pi, [0.0, 0.5, 0.5]);
        assert_eq!(
            greedy_policy(&[1.0, 3.0, 3.0], GreedyTies::First, &mut pi),
            (2, 1)
        );
        assert_eq!(pi, [0.0, 1.0, 0.0]);
        greedy_policy(&[0.0, 0.0, 0.0], GreedyTies::Uniform, &mut pi);
        assert_eq!(pi, [1.0 / 3.0; 3]);
    }
}
