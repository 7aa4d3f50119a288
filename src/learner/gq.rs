//! Greedy-GQ(λ) (Maei & Sutton 2010) for many demons that share
//! hyper-parameters, and the sparse eligibility trace the trace-based
//! learners of this module share.

use super::batched::{each, Fast, GqBatched, GqFast};
use super::{
    greedy_policy, validate_common, validate_precision, GreedyTies, Layout, LearnerShape,
    OffPolicyLearner, Precision, StepSizes, TraceForm, Transition,
};
use crate::error::Diagnostics;
use serde::{Deserialize, Serialize};

/// Greedy-GQ(λ): gradient-TD learning of the greedy policy's action values,
/// off-policy, with eligibility traces, for every demon that shares `α, β,
/// γ, λ` (Maei & Sutton 2010; the learner of the paper's Horde).
///
/// # The update
///
/// Every demon `d` keeps a primary weight vector `θ_d`, a secondary weight
/// vector `w_d` and an eligibility trace `e_d`, each with
/// `num_actions × num_features` entries, action-major. The features are
/// binary: `φ = φ(s, a)` has a one at `a · num_features + i` for every active
/// state feature `i` of `s`, so `Q_d(s, a) = θ_dᵀφ(s, a)` is the sum of the
/// `num_active` weights of action `a`'s block, summed **in the order the
/// active features are given** (tiling order) — in every code path, so that
/// paths that must agree bit for bit do.
///
/// The target policy `π_d` is greedy with respect to the demon's own current
/// `Q_d` (ties: see below). On a transition `(s, a, r_d, s')` taken with
/// behaviour probability `b(a|s)`:
///
/// ```text
/// ρ   = π_d(a|s) / b(a|s)
/// φ̄'  = Σ_b π_d(b|s') φ(s', b)                (φ̄' = 0 when s' is terminal)
/// δ   = r_d + γ θᵀφ̄' − θᵀφ
/// e  ← φ + γλρ · e                            (accumulating)
/// θ  ← θ + α (δ e − γ(1−λ)(wᵀe) φ̄')
/// w  ← w + β (δ e − (wᵀφ) φ)
/// ```
///
/// `δ`, `wᵀe` and `wᵀφ` are computed with the **old** `θ` and `w` (all
/// scalars first, then the weights move). The new trace enters `wᵀe`, as in
/// Maei & Sutton's algorithm.
///
/// ## Where ρ enters the trace
///
/// By default ρ multiplies **only the old trace** (`e ← φ + γλρe`, the
/// action-value form of GQ(λ) in Maei & Sutton 2010). `trace_form =
/// "rho_on_whole_trace"` ([`TraceForm::RhoOnWholeTrace`]) selects the
/// state-value GTD(λ) form `e ← ρ(φ + γλe)` instead, so that the choice can
/// be measured; everything below is said of the default. With a greedy
/// target, `π_d(a|s)` is 0 unless `a` is greedy, so:
///
/// - a **non-greedy** behaviour action **cuts the trace** (`ρ = 0`);
/// - a greedy one multiplies it by `γλρ`; with a uniform behaviour over 3
///   actions and a unique maximum, `ρ = 3` and the factor is `3γλ` (1.188
///   for the paper's Mountain Car `γ = 0.99, λ = 0.4`). This is expected: the
///   trace is an importance-weighted sum, not a bug.
///
/// ## Ties
///
/// Early in learning many action values are exactly equal. With
/// [`GreedyTies::Uniform`] (the default) `π_d` is uniform over the `k` tied
/// maxima, so a tied behaviour action has `ρ = 1/(k·b(a|s))` (`|A|/k` for a
/// uniform behaviour) and `φ̄'` is the mean of the tied actions' features.
/// With [`GreedyTies::First`] `π_d` picks the lowest-index maximum, as
/// RLPark does.
///
/// ## Step sizes
///
/// The per-weight steps are `step_sizes.per_weight(α, num_active)` and
/// likewise for β. The default [`StepSizes::PerActiveFeature`] divides the
/// configured α and β by the number of active features (RLPark's convention,
/// under which the paper's `α = 0.1, β = 0.0001` are meant); set
/// `step_sizes = "per_weight"` for the other reading.
///
/// ## Episodes
///
/// [`OffPolicyLearner::start_episode`] clears every trace. A time-out is
/// **not** terminal: the caller passes `terminal = false` for the last
/// transition of a truncated episode (so it bootstraps from `s'`) and then
/// calls `start_episode`.
///
/// ## Layout and cost
///
/// With `layout = "batched"` (the default, [`Layout::Batched`]) the weights
/// of all demons are stored feature-major and the traces are one shared
/// history of active features with a per-demon cut (see the module
/// `learner::batched` and `docs/performance.md`); one step costs a few
/// passes over `O(num_actions · num_active + union trace length)` contiguous
/// rows of `num_demons` values. With `layout = "per_demon"`
/// ([`Layout::PerDemon`], the reference) each demon keeps its own weight
/// vectors and a sparse trace (a dense array plus the list of its non-zero
/// indices, in the order they were first accumulated since the last cut; a
/// cut clears only the listed entries). With a single demon both layouts
/// are the same array and the per-demon code runs. Both perform the same operations on
/// every weight in the same order, so they agree **bit for bit**. Neither
/// allocates per step (scratch space is allocated in
/// [`OffPolicyLearner::init`]). `precision = "f32"` ([`Precision::F32`])
/// runs the batched code on f32 weights: about twice as fast from a few
/// hundred demons on, close to but not bit-identical with the f64 reference.
///
/// # Configuration
///
/// `type = "gq_lambda"`, fields `alpha`, `beta`, `gamma`, `lambda`, and
/// optionally `step_sizes` (`"per_active_feature"` | `"per_weight"`),
/// `ties` (`"uniform"` | `"first"`), `trace_form` (`"rho_on_old_trace"` |
/// `"rho_on_whole_trace"`), `layout` (`"batched"` | `"per_demon"`) and
/// `precision` (`"f64"` | `"f32"`, batched only: see [`Precision`]). Unknown
/// fields are rejected; the run-time state is not serialised, so a config
/// round-trips.
///
/// # Example
///
/// ```
/// use horde::learner::{GqLambda, LearnerShape, OffPolicyLearner, Transition};
///
/// let mut gq = GqLambda::new(0.1, 0.0001, 0.99, 0.4);
/// // 4 state features, 2 of them active per state, 3 actions, 2 demons.
/// gq.init(LearnerShape { num_features: 4, num_active: 2, num_actions: 3, num_demons: 2 });
/// gq.start_episode();
/// gq.update(&Transition {
///     active: &[0, 2],
///     action: 1,
///     behaviour_prob: 1.0 / 3.0,
///     rewards: &[1.0, -1.0], // one reward per demon
///     next_active: &[1, 3],
///     terminal: false,
/// });
/// let mut q = [0.0; 3];
/// gq.q_values(0, &[0, 2], &mut q);
/// // All values were tied, so ρ = 1 and action 1 moved by α·δ = 0.1 · 1.
/// assert!((q[1] - 0.1).abs() < 1e-12);
/// assert_eq!((q[0], q[2]), (0.0, 0.0));
/// gq.q_values(1, &[0, 2], &mut q);
/// assert!((q[1] + 0.1).abs() < 1e-12);
/// ```
///
/// # Reference
///
/// H. R. Maei and R. S. Sutton (2010). GQ(λ): A general gradient algorithm
/// for temporal-difference prediction learning with eligibility traces.
/// *Proc. 3rd Conference on Artificial General Intelligence*, 91–96.
/// H. R. Maei, Cs. Szepesvári, S. Bhatnagar, R. S. Sutton (2010). Toward
/// off-policy learning control with function approximation. *ICML*
/// (Greedy-GQ).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GqLambda {
    /// Step size α of the primary weights θ (see [`StepSizes`]).
    pub alpha: f64,
    /// Step size β of the secondary weights w (see [`StepSizes`]).
    pub beta: f64,
    /// Discount factor γ ∈ [0, 1].
    pub gamma: f64,
    /// Trace decay λ ∈ [0, 1]; λ = 0 is Greedy-GQ (the control form of TDC).
    pub lambda: f64,
    /// How α and β relate to the per-weight step (default: per active feature).
    #[serde(default)]
    pub step_sizes: StepSizes,
    /// The demons' tie rule for their greedy target (default: uniform).
    #[serde(default)]
    pub ties: GreedyTies,
    /// Where ρ enters the eligibility trace (default: on the old trace
    /// only, `e ← φ + γλρe`).
    #[serde(default, skip_serializing_if = "TraceForm::is_default")]
    pub trace_form: TraceForm,
    /// How the demons' weights are laid out (default: batched; the results
    /// are identical either way).
    #[serde(default, skip_serializing_if = "Layout::is_batched")]
    pub layout: Layout,
    /// The weights' floating-point type (default f64; `"f32"` is faster
    /// and not bit-identical, see [`Precision`]).
    #[serde(default, skip_serializing_if = "Precision::is_default")]
    pub precision: Precision,
    #[serde(skip)]
    state: GqState,
    #[serde(skip)]
    fast: Option<GqFast>,
}

/// Run-time state of [`GqLambda`]'s per-demon reference layout (never
/// serialised).
#[derive(Clone, Debug, Default)]
struct GqState {
    shape: Option<LearnerShape>,
    /// `num_demons × num_weights`, demon-major, each demon action-major.
    theta: Vec<f64>,
    w: Vec<f64>,
    traces: Vec<OrderedTrace>,
    q_s: Vec<f64>,
    q_next: Vec<f64>,
    pi_s: Vec<f64>,
    pi_next: Vec<f64>,
}

impl GqLambda {
    /// A Greedy-GQ(λ) learner with the default step-size convention
    /// (per active feature) and tie rule (uniform over tied maxima).
    pub fn new(alpha: f64, beta: f64, gamma: f64, lambda: f64) -> Self {
        Self {
            alpha,
            beta,
            gamma,
            lambda,
            step_sizes: StepSizes::default(),
            ties: GreedyTies::default(),
            trace_form: TraceForm::default(),
            layout: Layout::default(),
            precision: Precision::default(),
            state: GqState::default(),
            fast: None,
        }
    }

    /// Sets the weight layout (the results do not depend on it).
    pub fn with_layout(mut self, layout: Layout) -> Self {
        self.layout = layout;
        self
    }

    /// Sets the weights' precision (`F32` needs the batched layout).
    pub fn with_precision(mut self, precision: Precision) -> Self {
        self.precision = precision;
        self
    }

    /// Sets the step-size convention.
    pub fn with_step_sizes(mut self, step_sizes: StepSizes) -> Self {
        self.step_sizes = step_sizes;
        self
    }

    /// Sets the tie rule of the demons' greedy target.
    pub fn with_ties(mut self, ties: GreedyTies) -> Self {
        self.ties = ties;
        self
    }

    /// Sets where ρ enters the eligibility trace.
    pub fn with_trace_form(mut self, trace_form: TraceForm) -> Self {
        self.trace_form = trace_form;
        self
    }

    /// The secondary weights `w` of `demon`, action-major (for tests and
    /// diagnostics).
    pub fn secondary(&self, demon: usize) -> Vec<f64> {
        if let Some(f) = &self.fast {
            return f.secondary(demon);
        }
        let nw = self.num_weights();
        super::demon_block(&self.state.w, nw, demon).to_vec()
    }

    /// Number of entries of `demon`'s eligibility trace (the features
    /// accumulated since its last cut, each counted once).
    pub fn trace_len(&self, demon: usize) -> usize {
        if let Some(f) = &self.fast {
            return each!(f, f => f.trace_len(demon));
        }
        self.state.traces[demon].len()
    }

    /// `demon`'s eligibility trace, dense and action-major (for tests and
    /// diagnostics).
    pub fn trace(&self, demon: usize) -> Vec<f64> {
        if let Some(f) = &self.fast {
            return each!(f, f => f.trace(demon));
        }
        self.state.traces[demon].values.clone()
    }

    fn num_weights(&self) -> usize {
        self.state
            .shape
            .map_or(0, |s| s.num_features * s.num_actions)
    }
}

#[typetag::serde(name = "gq_lambda")]
impl OffPolicyLearner for GqLambda {
    fn validate(&self, diag: &mut Diagnostics) {
        validate_common(
            diag,
            self.alpha,
            self.gamma,
            Some(self.lambda),
            Some(self.beta),
        );
        validate_precision(diag, self.precision, self.layout);
    }

    fn gamma(&self) -> f64 {
        self.gamma
    }

    fn init(&mut self, shape: LearnerShape) {
        let nw = shape.num_features * shape.num_actions;
        let na = shape.num_actions;
        // With one demon the per-demon code is the batched layout already
        // (one column), and has less overhead per step; f32 always takes
        // the batched code (the reference is f64).
        let f32 = self.precision == Precision::F32;
        if self.layout == Layout::Batched && (shape.num_demons > 1 || f32) {
            self.state = GqState {
                shape: Some(shape),
                ..GqState::default()
            };
            let (nf, nd, k) = (shape.num_features, shape.num_demons, shape.num_active);
            self.fast = Some(if f32 {
                Fast::F32(GqBatched::new(nf, na, nd, k))
            } else {
                Fast::F64(GqBatched::new(nf, na, nd, k))
            });
            return;
        }
        self.fast = None;
        self.state = GqState {
            shape: Some(shape),
            theta: vec![0.0; nw * shape.num_demons],
            w: vec![0.0; nw * shape.num_demons],
            traces: (0..shape.num_demons)
                .map(|_| OrderedTrace::new(nw))
                .collect(),
            q_s: vec![0.0; na],
            q_next: vec![0.0; na],
            pi_s: vec![0.0; na],
            pi_next: vec![0.0; na],
        };
    }

    fn start_episode(&mut self) {
        if let Some(f) = &mut self.fast {
            each!(f, f => f.start_episode());
        }
        for e in &mut self.state.traces {
            e.clear();
        }
    }

    fn update(&mut self, t: &Transition<'_>) {
        let Some(shape) = self.state.shape else {
            return;
        };
        let alpha = self.step_sizes.per_weight(self.alpha, shape.num_active);
        let beta = self.step_sizes.per_weight(self.beta, shape.num_active);
        let (gamma, lambda) = (self.gamma, self.lambda);
        if let Some(f) = &mut self.fast {
            let (ties, form) = (self.ties, self.trace_form);
            each!(f, f => f.update(t, alpha, beta, gamma, lambda, ties, form));
            return;
        }
        let nf = shape.num_features;
        let nw = nf * shape.num_actions;
        let a = t.action;
        let st = &mut self.state;
        for d in 0..shape.num_demons {
            let theta = &mut st.theta[d * nw..(d + 1) * nw];
            let w = &mut st.w[d * nw..(d + 1) * nw];
            let e = &mut st.traces[d];

            // Scalars, all with the old θ and w.
            action_values(theta, nf, t.active, &mut st.q_s);
            greedy_policy(&st.q_s, self.ties, &mut st.pi_s);
            let rho = st.pi_s[a] / t.behaviour_prob;
            let mut v_next = 0.0;
            if !t.terminal {
                action_values(theta, nf, t.next_active, &mut st.q_next);
                greedy_policy(&st.q_next, self.ties, &mut st.pi_next);
                for (&p, &q) in st.pi_next.iter().zip(&st.q_next) {
                    if p > 0.0 {
                        v_next += p * q;
                    }
                }
            }
            let delta = t.rewards[d] + gamma * v_next - st.q_s[a];

            // e ← φ + γλρ e (default) or e ← ρ(φ + γλe): a decay by γλρ,
            // then each active entry grows by 1 or ρ. Entries that
            // underflow to zero (or grow by a zero ρ) stay listed, so the
            // list is exactly the features accumulated since the last cut,
            // in first-accumulation order (the order `wᵀe` is summed in, by
            // both layouts).
            e.decay(gamma * lambda * rho);
            let inc = self.trace_form.increment(rho);
            for &i in t.active {
                e.accumulate_by(a * nf + i, inc);
            }
            let w_e = e.dot(w);
            let mut w_phi = 0.0;
            for &i in t.active {
                w_phi += w[a * nf + i];
            }

            // θ += α(δe − γ(1−λ)(wᵀe)φ̄').
            let ad = alpha * delta;
            for (i, ei) in e.iter() {
                theta[i] += ad * ei;
            }
            if !t.terminal {
                let corr = alpha * gamma * (1.0 - lambda) * w_e;
                for (b, &p) in st.pi_next.iter().enumerate() {
                    if p > 0.0 {
                        let c = corr * p;
                        for &i in t.next_active {
                            theta[b * nf + i] -= c;
                        }
                    }
                }
            }

            // w += β(δe − (wᵀφ)φ).
            let bd = beta * delta;
            for (i, ei) in e.iter() {
                w[i] += bd * ei;
            }
            let bw = beta * w_phi;
            for &i in t.active {
                w[a * nf + i] -= bw;
            }
        }
    }

    fn q_values(&self, demon: usize, active: &[usize], out: &mut [f64]) {
        if let Some(f) = &self.fast {
            return f.q_values(demon, active, out);
        }
        let nw = self.num_weights();
        let nf = self.state.shape.map_or(0, |s| s.num_features);
        action_values(
            super::demon_block(&self.state.theta, nw, demon),
            nf,
            active,
            out,
        );
    }

    fn q_all(&self, active: &[usize], num_actions: usize, out: &mut [f64]) {
        match &self.fast {
            Some(f) => f.q_all(active, out),
            None => super::q_all_by_demon(self, active, num_actions, out),
        }
    }

    fn q_members(&self, members: &[usize], active: &[usize], num_actions: usize, out: &mut [f64]) {
        match &self.fast {
            Some(f) => f.q_members(members, active, out),
            None => super::q_members_by_demon(self, members, active, num_actions, out),
        }
    }

    fn state_bytes_per_demon(&self) -> usize {
        let nw = self.num_weights();
        match &self.fast {
            // θ, w, e per weight, plus the shared `last_seen` (one u64 per
            // weight) and history, split over the demons.
            Some(b) => {
                let shared = each!(b, b => (nw * 8 + b.history_bytes()) / b.cols.real.max(1));
                3 * nw * b.weight_bytes() + shared
            }
            // θ, w, e per weight, plus the trace's listed flag and index list.
            None => 3 * nw * std::mem::size_of::<f64>() + nw * (1 + std::mem::size_of::<usize>()),
        }
    }

    fn theta(&self, demon: usize) -> Vec<f64> {
        if let Some(f) = &self.fast {
            return f.theta(demon);
        }
        let nw = self.num_weights();
        super::demon_block(&self.state.theta, nw, demon).to_vec()
    }
}

/// `out[a] = Σ_i theta[a·nf + active[i]]`, summed in the given order, for
/// every action block `a` (one per entry of `out`).
#[inline]
pub(crate) fn action_values(theta: &[f64], nf: usize, active: &[usize], out: &mut [f64]) {
    for (a, q) in out.iter_mut().enumerate() {
        let block = &theta[a * nf..(a + 1) * nf];
        let mut sum = 0.0;
        for &i in active {
            sum += block[i];
        }
        *q = sum;
    }
}

/// The reference layout's eligibility trace: a dense value array plus the
/// list of the indices accumulated since the last cut, in the order they
/// were first accumulated. Unlike [`SparseTrace`], an entry that underflows
/// to zero stays listed, so the list (the order `wᵀe` is summed in) depends
/// only on the history of cuts and active features, as in the batched
/// layout.
#[derive(Clone, Debug, Default)]
pub(crate) struct OrderedTrace {
    pub(crate) values: Vec<f64>,
    listed: Vec<bool>,
    order: Vec<usize>,
}

impl OrderedTrace {
    /// A zero trace over `n` weights (nothing allocates later).
    pub(crate) fn new(n: usize) -> Self {
        Self {
            values: vec![0.0; n],
            listed: vec![false; n],
            order: Vec::with_capacity(n),
        }
    }

    /// Number of listed entries.
    pub(crate) fn len(&self) -> usize {
        self.order.len()
    }

    /// Sets every entry to zero and empties the list.
    pub(crate) fn clear(&mut self) {
        for &i in &self.order {
            self.values[i] = 0.0;
            self.listed[i] = false;
        }
        self.order.clear();
    }

    /// `e ← factor · e`; a zero factor clears the trace.
    pub(crate) fn decay(&mut self, factor: f64) {
        if factor == 0.0 {
            self.clear();
        } else if factor != 1.0 {
            for &i in &self.order {
                self.values[i] *= factor;
            }
        }
    }

    /// `e[i] += x` (listing `i` even when `x` is zero).
    #[inline]
    pub(crate) fn accumulate_by(&mut self, i: usize, x: f64) {
        if !self.listed[i] {
            self.listed[i] = true;
            self.order.push(i);
        }
        self.values[i] += x;
    }

    /// `Σ_i w[i] e[i]` over the listed entries, in list order.
    #[inline]
    pub(crate) fn dot(&self, w: &[f64]) -> f64 {
        let mut sum = 0.0;
        for &i in &self.order {
            sum += w[i] * self.values[i];
        }
        sum
    }

    /// The listed entries `(index, value)`, in list order.
    #[inline]
    pub(crate) fn iter(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        self.order.iter().map(|&i| (i, self.values[i]))
    }
}

/// A sparse eligibility trace: a dense value array plus the list of its
/// non-zero indices (in the order they became non-zero).
///
/// Invariant: an index is listed exactly when its value is non-zero, so
/// clearing and decaying cost `O(len)`, not `O(weights)`. Entries that
/// underflow to exactly zero while decaying are dropped from the list.
#[derive(Clone, Debug, Default)]
pub(crate) struct SparseTrace {
    values: Vec<f64>,
    nonzero: Vec<usize>,
}

impl SparseTrace {
    /// A zero trace over `n` weights (the index list is preallocated to `n`,
    /// so nothing allocates later).
    pub(crate) fn new(n: usize) -> Self {
        Self {
            values: vec![0.0; n],
            nonzero: Vec::with_capacity(n),
        }
    }

    /// Number of non-zero entries.
    #[cfg(test)]
    pub(crate) fn len(&self) -> usize {
        self.nonzero.len()
    }

    /// Sets every entry to zero.
    pub(crate) fn clear(&mut self) {
        for &i in &self.nonzero {
            self.values[i] = 0.0;
        }
        self.nonzero.clear();
    }

    /// `e ← factor · e`; a zero factor clears the trace.
    pub(crate) fn decay(&mut self, factor: f64) {
        if factor == 0.0 {
            self.clear();
        } else if factor != 1.0 {
            let values = &mut self.values;
            self.nonzero.retain(|&i| {
                values[i] *= factor;
                values[i] != 0.0
            });
        }
    }

    /// `e[i] += 1` (accumulating trace).
    #[inline]
    pub(crate) fn accumulate(&mut self, i: usize) {
        if self.values[i] == 0.0 {
            self.nonzero.push(i);
        }
        self.values[i] += 1.0;
    }

    /// `e[i] = 1` (replacing trace).
    #[inline]
    pub(crate) fn replace(&mut self, i: usize) {
        if self.values[i] == 0.0 {
            self.nonzero.push(i);
        }
        self.values[i] = 1.0;
    }

    /// `Σ_i w[i] e[i]` over the listed entries, in list order.
    #[cfg(test)]
    pub(crate) fn dot(&self, w: &[f64]) -> f64 {
        let mut sum = 0.0;
        for &i in &self.nonzero {
            sum += w[i] * self.values[i];
        }
        sum
    }

    /// The non-zero entries `(index, value)`, in list order.
    #[inline]
    pub(crate) fn iter(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        self.nonzero.iter().map(|&i| (i, self.values[i]))
    }
}

/// A small episodic tabular control problem and a simulator, shared by the
/// learner tests of this module.
#[cfg(test)]
pub(crate) mod test_mdp {
    use crate::learner::{OffPolicyLearner, Transition};
    use crate::rng::{run_rng, Pcg64, Stream};
    use rand::RngExt;

    /// One outcome of `(s, a)`: probability, next state (`None` = terminal),
    /// reward.
    pub(crate) type Outcome = (f64, Option<usize>, f64);

    /// Four states, three actions, stochastic transitions, a terminal goal.
    #[derive(Debug)]
    pub(crate) struct Mdp {
        pub(crate) num_states: usize,
        pub(crate) num_actions: usize,
        pub(crate) gamma: f64,
        pub(crate) outcomes: Vec<Vec<Vec<Outcome>>>,
    }

    impl Mdp {
        /// A noisy chain `0 – 1 – 2 – 3 – goal`: action 0 ("left") moves
        /// left w.p. 0.8, right w.p. 0.2; action 1 ("right") the converse;
        /// action 2 ("jump") lands in state 0 or 3 with equal probability at
        /// a cost of 2. Every step costs 1; reaching the goal (right of 3)
        /// pays 10 and ends the episode.
        pub(crate) fn chain() -> Self {
            let n = 4;
            let right = |s: usize| if s + 1 == n { None } else { Some(s + 1) };
            let rew = |next: Option<usize>| if next.is_none() { 10.0 } else { -1.0 };
            let left = |s: usize| Some(s.saturating_sub(1));
            let outcomes = (0..n)
                .map(|s| {
                    vec![
                        vec![(0.8, left(s), rew(left(s))), (0.2, right(s), rew(right(s)))],
                        vec![(0.8, right(s), rew(right(s))), (0.2, left(s), rew(left(s)))],
                        vec![(0.5, Some(0), -2.0), (0.5, Some(3), -2.0)],
                    ]
                })
                .collect();
            Self {
                num_states: n,
                num_actions: 3,
                gamma: 0.9,
                outcomes,
            }
        }

        /// `Q*` by value iteration (to a residual below 1e-13).
        pub(crate) fn q_star(&self) -> Vec<Vec<f64>> {
            let mut q = vec![vec![0.0; self.num_actions]; self.num_states];
            loop {
                let v: Vec<f64> = q
                    .iter()
                    .map(|row| row.iter().copied().fold(f64::NEG_INFINITY, f64::max))
                    .collect();
                let mut change: f64 = 0.0;
                for s in 0..self.num_states {
                    for a in 0..self.num_actions {
                        let new: f64 = self.outcomes[s][a]
                            .iter()
                            .map(|&(p, next, r)| p * (r + self.gamma * next.map_or(0.0, |n| v[n])))
                            .sum();
                        change = change.max((new - q[s][a]).abs());
                        q[s][a] = new;
                    }
                }
                if change < 1e-13 {
                    return q;
                }
            }
        }
    }

    /// The first maximising action.
    pub(crate) fn argmax(q: &[f64]) -> usize {
        let mut best = 0;
        for a in 1..q.len() {
            if q[a] > q[best] {
                best = a;
            }
        }
        best
    }

    /// Uniform-random behaviour on an [`Mdp`] with one-hot features; demon
    /// `j` gets `r + γΦ_j(s') − Φ_j(s)` (`Φ_j(terminal) = 0`).
    #[derive(Debug)]
    pub(crate) struct Sim {
        rng: Pcg64,
        state: usize,
        steps_in_episode: usize,
        /// Episodes are cut (not terminated) after this many steps.
        pub(crate) time_limit: usize,
        rewards: Vec<f64>,
        /// Number of transitions that ended in the terminal state.
        pub(crate) terminals: usize,
        /// Number of episodes cut by the time limit.
        pub(crate) timeouts: usize,
    }

    impl Sim {
        pub(crate) fn new(seed: u64, num_demons: usize) -> Self {
            Self {
                rng: run_rng(seed, 0, Stream::Behaviour),
                state: usize::MAX,
                steps_in_episode: 0,
                time_limit: 25,
                rewards: vec![0.0; num_demons],
                terminals: 0,
                timeouts: 0,
            }
        }

        /// Runs `steps` behaviour steps, feeding every transition to
        /// `learner`.
        pub(crate) fn run(
            &mut self,
            mdp: &Mdp,
            potentials: &[Vec<f64>],
            learner: &mut dyn OffPolicyLearner,
            steps: usize,
        ) {
            let na = mdp.num_actions;
            for _ in 0..steps {
                if self.state == usize::MAX {
                    self.state = self.rng.random_range(0..mdp.num_states);
                    self.steps_in_episode = 0;
                    learner.start_episode();
                }
                let s = self.state;
                let a = self.rng.random_range(0..na);
                let u: f64 = self.rng.random();
                let outs = &mdp.outcomes[s][a];
                let mut acc = 0.0;
                let mut pick = outs[outs.len() - 1];
                for &o in outs {
                    acc += o.0;
                    if u < acc {
                        pick = o;
                        break;
                    }
                }
                let (_, next, r) = pick;
                for (j, slot) in self.rewards.iter_mut().enumerate() {
                    let phi = &potentials[j];
                    let phi_next = next.map_or(0.0, |n| phi[n]);
                    *slot = r + mdp.gamma * phi_next - phi[s];
                }
                let next_idx = next.unwrap_or(0);
                learner.update(&Transition {
                    active: &[s],
                    action: a,
                    behaviour_prob: 1.0 / na as f64,
                    rewards: &self.rewards,
                    next_active: &[next_idx],
                    terminal: next.is_none(),
                });
                self.steps_in_episode += 1;
                match next {
                    None => {
                        self.terminals += 1;
                        self.state = usize::MAX;
                    }
                    Some(_) if self.steps_in_episode >= self.time_limit => {
                        // A time-out: learned with terminal = false above.
                        self.timeouts += 1;
                        self.state = usize::MAX;
                    }
                    Some(n) => self.state = n,
                }
            }
        }
    }

    /// `max_{s,a} |Q_demon(s,a) − (target(s,a))|` and whether the greedy
    /// policy (first maximum) matches `optimal`.
    pub(crate) fn compare(
        learner: &dyn OffPolicyLearner,
        demon: usize,
        target: &[Vec<f64>],
        optimal: &[usize],
    ) -> (f64, bool) {
        let mut err: f64 = 0.0;
        let mut same = true;
        let mut q = vec![0.0; target[0].len()];
        for (s, row) in target.iter().enumerate() {
            learner.q_values(demon, &[s], &mut q);
            for (a, &t) in row.iter().enumerate() {
                err = err.max((q[a] - t).abs());
            }
            same &= argmax(&q) == optimal[s];
        }
        (err, same)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::test_mdp::{argmax, compare, Mdp, Sim};
    use super::*;
    use crate::learner::Tdc;
    use crate::rng::{run_rng, Stream};
    use rand::RngExt;

    /// Random tile-coded transitions: `tilings` tilings of `tiles` tiles,
    /// one active tile per tiling, in tiling order.
    fn random_active(rng: &mut crate::rng::Pcg64, tilings: usize, tiles: usize, out: &mut [usize]) {
        for (t, slot) in out.iter_mut().enumerate().take(tilings) {
            *slot = t * tiles + rng.random_range(0..tiles);
        }
    }

    /// Initialises every learner (4 tilings × 8 tiles, 3 actions, 2 demons)
    /// and feeds all of them the same random stream of tile-coded
    /// transitions: uniform behaviour, random rewards, 5% terminal steps
    /// (followed by `start_episode`).
    fn feed_random(learners: &mut [&mut dyn OffPolicyLearner], seed: u64, steps: usize) {
        let (tilings, tiles, na) = (4, 8, 3);
        let mut rng = run_rng(seed, 0, Stream::Environment);
        let mut s = vec![0; tilings];
        let mut s2 = vec![0; tilings];
        random_active(&mut rng, tilings, tiles, &mut s);
        for l in learners.iter_mut() {
            l.init(LearnerShape {
                num_features: tilings * tiles,
                num_active: tilings,
                num_actions: na,
                num_demons: 2,
            });
            l.start_episode();
        }
        for _ in 0..steps {
            random_active(&mut rng, tilings, tiles, &mut s2);
            let a = rng.random_range(0..na);
            let terminal = rng.random::<f64>() < 0.05;
            let r0: f64 = rng.random::<f64>() * 2.0 - 1.0;
            let r1 = if rng.random::<f64>() < 0.5 { 1.0 } else { 0.0 };
            let t = Transition {
                active: &s,
                action: a,
                behaviour_prob: 1.0 / na as f64,
                rewards: &[r0, r1],
                next_active: &s2,
                terminal,
            };
            for l in learners.iter_mut() {
                l.update(&t);
                if terminal {
                    l.start_episode();
                }
            }
            if terminal {
                random_active(&mut rng, tilings, tiles, &mut s);
            } else {
                std::mem::swap(&mut s, &mut s2);
            }
        }
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn gq_lambda_zero_takes_exactly_tdc_steps() {
        for ties in [GreedyTies::Uniform, GreedyTies::First] {
            let mut gq = GqLambda::new(0.5, 0.2, 0.9, 0.0).with_ties(ties);
            let mut tdc = Tdc::new(0.5, 0.2, 0.9).with_ties(ties);
            let mut gq_traced = GqLambda::new(0.5, 0.2, 0.9, 0.7).with_ties(ties);
            feed_random(&mut [&mut gq, &mut tdc, &mut gq_traced], 11, 5000);
            for d in 0..2 {
                let (a, b) = (gq.theta(d), tdc.theta(d));
                assert!(a.iter().all(|x| x.is_finite()));
                assert!(a.iter().any(|&x| x != 0.0));
                assert_eq!(bits(&a), bits(&b), "θ differs, demon {d}, {ties:?}");
                assert_eq!(bits(&gq.secondary(d)), bits(&tdc.secondary(d)));
                // The test has teeth: with traces the steps differ.
                let c = gq_traced.theta(d);
                let diff = a
                    .iter()
                    .zip(&c)
                    .map(|(x, y)| (x - y).abs())
                    .fold(0.0, f64::max);
                assert!(
                    diff > 1e-3,
                    "GQ(0.7) should differ from TDC, max diff {diff}"
                );
            }
        }
    }

    #[test]
    fn traces_are_cut_by_non_greedy_actions_and_kept_by_greedy_ones() {
        let mut gq = GqLambda::new(0.5, 0.2, 0.9, 0.7).with_ties(GreedyTies::First);
        let (tilings, tiles, na) = (4, 8, 3);
        gq.init(LearnerShape {
            num_features: tilings * tiles,
            num_active: tilings,
            num_actions: na,
            num_demons: 1,
        });
        let mut rng = run_rng(3, 0, Stream::Environment);
        let mut s = vec![0; tilings];
        let mut s2 = vec![0; tilings];
        random_active(&mut rng, tilings, tiles, &mut s);
        let (mut kept, mut cut) = (0, 0);
        let mut q = [0.0; 3];
        for _ in 0..2000 {
            random_active(&mut rng, tilings, tiles, &mut s2);
            let a = rng.random_range(0..na);
            gq.q_values(0, &s, &mut q);
            let greedy = argmax(&q) == a;
            let before = gq.trace_len(0);
            gq.update(&Transition {
                active: &s,
                action: a,
                behaviour_prob: 1.0 / 3.0,
                rewards: &[rng.random::<f64>()],
                next_active: &s2,
                terminal: false,
            });
            let after = gq.trace_len(0);
            if greedy {
                assert!(after >= before.max(tilings));
                kept += 1;
            } else {
                assert_eq!(after, tilings, "a non-greedy action cuts the trace");
                cut += usize::from(before > tilings);
            }
            std::mem::swap(&mut s, &mut s2);
        }
        assert!(kept > 100 && cut > 100, "kept {kept}, cut {cut}");
        gq.start_episode();
        assert_eq!(gq.trace_len(0), 0);
    }

    #[test]
    fn greedy_trace_is_multiplied_by_three_gamma_lambda() {
        // Uniform behaviour over 3 actions, a unique maximum: ρ = 3.
        let mut gq = GqLambda::new(1.0, 0.1, 0.99, 0.4).with_step_sizes(StepSizes::PerWeight);
        gq.init(LearnerShape {
            num_features: 2,
            num_active: 1,
            num_actions: 3,
            num_demons: 1,
        });
        let step = |gq: &mut GqLambda, s: usize, a: usize, r: f64| {
            gq.update(&Transition {
                active: &[s],
                action: a,
                behaviour_prob: 1.0 / 3.0,
                rewards: &[r],
                next_active: &[1],
                terminal: false,
            })
        };
        step(&mut gq, 0, 0, 1.0); // ties: ρ = 1; Q(0,0) becomes 1
        step(&mut gq, 0, 0, 0.0); // action 0 now the unique greedy: ρ = 3
        let e = gq.trace(0);
        assert!((e[0] - (1.0 + 3.0 * 0.99 * 0.4)).abs() < 1e-15);
    }

    #[test]
    fn whole_trace_form_weighs_the_new_features_by_rho_too() {
        // The same two steps under e ← ρ(φ + γλe): ρ = 1, then ρ = 3.
        for layout in [Layout::PerDemon, Layout::Batched] {
            let mut gq = GqLambda::new(1.0, 0.1, 0.99, 0.4)
                .with_step_sizes(StepSizes::PerWeight)
                .with_trace_form(TraceForm::RhoOnWholeTrace)
                .with_layout(layout);
            // Two demons so that `Batched` runs its own code; demon 1 sees
            // reward 0 and stays tied (ρ = 1 throughout).
            gq.init(LearnerShape {
                num_features: 2,
                num_active: 1,
                num_actions: 3,
                num_demons: 2,
            });
            gq.start_episode();
            let step = |gq: &mut GqLambda, s: usize, a: usize, r: f64| {
                gq.update(&Transition {
                    active: &[s],
                    action: a,
                    behaviour_prob: 1.0 / 3.0,
                    rewards: &[r, 0.0],
                    next_active: &[1],
                    terminal: false,
                })
            };
            step(&mut gq, 0, 0, 1.0);
            assert_eq!(gq.trace(0)[0], 1.0, "{layout:?}");
            // δ = 0 on this step, so Q(0, 0) = 1 stays the unique maximum.
            step(&mut gq, 0, 0, 1.0);
            let e = gq.trace(0);
            assert!(
                (e[0] - 3.0 * (1.0 + 0.99 * 0.4)).abs() < 1e-15,
                "{layout:?}"
            );
            assert!((gq.trace(1)[0] - (1.0 + 0.99 * 0.4)).abs() < 1e-15);
            // A non-greedy action zeroes the whole trace, the new entry too
            // (it stays listed, with value zero).
            step(&mut gq, 0, 1, 0.0);
            assert!(gq.trace(0).iter().all(|&x| x == 0.0), "{layout:?}");
            assert_eq!(gq.trace_len(0), 1);
            // The old form keeps the new entry at 1.
            let mut old = GqLambda::new(1.0, 0.1, 0.99, 0.4)
                .with_step_sizes(StepSizes::PerWeight)
                .with_layout(layout);
            old.init(LearnerShape {
                num_features: 2,
                num_active: 1,
                num_actions: 3,
                num_demons: 2,
            });
            old.start_episode();
            step(&mut old, 0, 0, 1.0);
            step(&mut old, 0, 0, 1.0);
            step(&mut old, 0, 1, 0.0);
            assert_eq!(old.trace(0)[2], 1.0);
            assert_eq!(old.trace_len(0), 1);
        }
    }

    /// Step-size schedule `(α = β, steps)` for the tabular runs: constant
    /// steps leave noise of order `σ·sqrt(α/2)` around the fixpoint, so the
    /// runs anneal to α = 1e-4 (8.2 million transitions in all).
    pub(crate) const ANNEAL: [(f64, usize); 7] = [
        (0.1, 200_000),
        (0.03, 200_000),
        (0.01, 300_000),
        (0.003, 500_000),
        (0.001, 1_000_000),
        (0.0003, 2_000_000),
        (0.0001, 4_000_000),
    ];

    /// Tolerance on `max_{s,a} |Q − Q*|` for the tabular runs. `|Q*| ≤ 9`;
    /// after [`ANNEAL`] the sampling noise left is a few hundredths per entry
    /// (the maximum over the 12 entries measured 0.02–0.085 over seeds and
    /// learners), so 0.12 leaves a margin yet fails on a bias above ~1% of
    /// `Q*`, or on any wrong greedy action (every gap in `Q*` exceeds 0.3).
    pub(crate) const TABULAR_TOL: f64 = 0.12;

    #[test]
    fn greedy_gq_learns_the_optimal_tabular_policy() {
        let mdp = Mdp::chain();
        let q_star = mdp.q_star();
        let optimal: Vec<usize> = q_star.iter().map(|r| argmax(r)).collect();
        // The problem is well posed: every state has a clear best action.
        for row in &q_star {
            let mut sorted = row.clone();
            sorted.sort_by(f64::total_cmp);
            assert!(sorted[2] - sorted[1] > 0.3, "{row:?}");
        }
        assert_ne!(
            optimal,
            vec![optimal[0]; 4],
            "the optimal policy is not constant"
        );
        let zero = vec![0.0; mdp.num_states];
        for (lambda, ties) in [
            (0.0, GreedyTies::Uniform),
            (0.0, GreedyTies::First),
            (0.5, GreedyTies::Uniform),
            (0.5, GreedyTies::First),
        ] {
            let mut gq = GqLambda::new(0.1, 0.1, mdp.gamma, lambda).with_ties(ties);
            gq.init(LearnerShape {
                num_features: 4,
                num_active: 1,
                num_actions: 3,
                num_demons: 1,
            });
            let mut sim = Sim::new(5, 1);
            for (alpha, steps) in ANNEAL {
                gq.alpha = alpha;
                gq.beta = alpha;
                sim.run(&mdp, std::slice::from_ref(&zero), &mut gq, steps);
            }
            let (err, same) = compare(&gq, 0, &q_star, &optimal);
            eprintln!("Greedy-GQ(λ={lambda}, {ties:?}): max |Q − Q*| = {err:.4}");
            assert!(sim.terminals > 1000 && sim.timeouts > 1000);
            assert!(
                err < TABULAR_TOL,
                "λ={lambda} {ties:?}: max |Q − Q*| = {err}"
            );
            assert!(same, "λ={lambda} {ties:?}: greedy policy is not optimal");
        }
    }

    #[test]
    fn shaping_keeps_the_optimal_policy_and_demons_do_not_interfere() {
        let mdp = Mdp::chain();
        let q_star = mdp.q_star();
        let optimal: Vec<usize> = q_star.iter().map(|r| argmax(r)).collect();
        let zero = vec![0.0; 4];
        // A deliberately misleading potential (it prefers state 0).
        let phi = vec![6.0, 2.0, -1.0, 0.5];
        let potentials = [zero.clone(), phi.clone()];
        for lambda in [0.0, 0.5] {
            let shape = |num_demons| LearnerShape {
                num_features: 4,
                num_active: 1,
                num_actions: 3,
                num_demons,
            };
            let mut two = GqLambda::new(0.1, 0.1, mdp.gamma, lambda);
            two.init(shape(2));
            let mut one = GqLambda::new(0.1, 0.1, mdp.gamma, lambda);
            one.init(shape(1));
            let (mut sim2, mut sim1) = (Sim::new(9, 2), Sim::new(9, 1));
            for (alpha, steps) in ANNEAL {
                for l in [&mut two, &mut one] {
                    l.alpha = alpha;
                    l.beta = alpha;
                }
                sim2.run(&mdp, &potentials, &mut two, steps);
                sim1.run(&mdp, std::slice::from_ref(&zero), &mut one, steps);
            }
            assert_eq!(bits(&two.theta(0)), bits(&one.theta(0)), "demons interfere");
            assert_eq!(bits(&two.secondary(0)), bits(&one.secondary(0)));
            let shaped: Vec<Vec<f64>> = q_star
                .iter()
                .zip(&phi)
                .map(|(row, p)| row.iter().map(|q| q - p).collect())
                .collect();
            let (err0, same0) = compare(&two, 0, &q_star, &optimal);
            let (err1, same1) = compare(&two, 1, &shaped, &optimal);
            eprintln!("λ={lambda}: unshaped err {err0:.4}, shaped err vs Q*−Φ {err1:.4}");
            assert!(err0 < TABULAR_TOL && err1 < TABULAR_TOL, "{err0} {err1}");
            assert!(same0 && same1);
        }
    }

    #[test]
    fn validate_reports_every_problem() {
        let gq = GqLambda::new(0.0, -1.0, 1.5, -0.1);
        let mut diag = Diagnostics::new();
        diag.scoped("learner", |d| gq.validate(d));
        let fields: Vec<&str> = diag.issues().iter().map(|i| i.field.as_str()).collect();
        assert_eq!(
            fields,
            [
                "learner.alpha",
                "learner.gamma",
                "learner.lambda",
                "learner.beta"
            ]
        );
        let mut ok = Diagnostics::new();
        GqLambda::new(0.1, 0.0001, 0.99, 0.4).validate(&mut ok);
        assert!(ok.is_empty());
    }

    #[test]
    fn config_round_trips_and_rejects_unknown_fields() {
        let text = r#"{"type":"gq_lambda","alpha":0.1,"beta":0.0001,"gamma":0.99,"lambda":0.4}"#;
        let l: Box<dyn OffPolicyLearner> = serde_json::from_str(text).unwrap();
        assert_eq!(l.gamma(), 0.99);
        let back = serde_json::to_string(&l).unwrap();
        assert_eq!(
            back,
            r#"{"type":"gq_lambda","alpha":0.1,"beta":0.0001,"gamma":0.99,"lambda":0.4,"step_sizes":"per_active_feature","ties":"uniform"}"#
        );
        let again: Box<dyn OffPolicyLearner> = serde_json::from_str(&back).unwrap();
        assert_eq!(serde_json::to_string(&again).unwrap(), back);
        let first = r#"{"type":"gq_lambda","alpha":0.1,"beta":0.1,"gamma":0.9,"lambda":0,"ties":"first","step_sizes":"per_weight"}"#;
        assert!(serde_json::from_str::<Box<dyn OffPolicyLearner>>(first).is_ok());
        let typo = r#"{"type":"gq_lambda","alpha":0.1,"beta":0.1,"gamma":0.9,"lamda":0.4}"#;
        assert!(serde_json::from_str::<Box<dyn OffPolicyLearner>>(typo).is_err());
    }

    #[test]
    fn sparse_trace_keeps_its_invariant() {
        let mut e = SparseTrace::new(5);
        e.accumulate(3);
        e.accumulate(1);
        e.accumulate(3);
        assert_eq!(e.iter().collect::<Vec<_>>(), [(3, 2.0), (1, 1.0)]);
        e.decay(0.5);
        assert_eq!(e.dot(&[1.0; 5]), 1.5);
        e.decay(1e-200);
        e.decay(1e-200); // underflows to exactly zero: dropped from the list
        assert_eq!(e.len(), 0);
        assert!(e.values.iter().all(|&v| v == 0.0));
        e.replace(2);
        e.replace(2);
        assert_eq!(e.iter().collect::<Vec<_>>(), [(2, 1.0)]);
        e.decay(0.0);
        assert_eq!(e.len(), 0);
        assert_eq!(e.values[2], 0.0);
    }
}
