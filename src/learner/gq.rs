//! Greedy-GQ(λ) (Maei & Sutton 2010): the `gq_lambda` spec and its
//! per-demon reference runtime ([`PerDemonGq`]; the batched runtime is
//! [`BatchedGq`]).

use super::trace::OrderedTrace;
use super::{
    greedy_policy, read_block, validate_common, validate_precision, write_block, BatchedGq,
    GreedyTies, Layout, LearnerShape, LearnerSpec, OffPolicyLearner, Params, Precision, StepSizes,
    TraceForm, Transition,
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
/// `step_sizes.secondary_per_weight(β, num_active)`. The default
/// [`StepSizes::PerActiveFeature`] divides the configured α and β by the
/// number of active features (RLPark's convention, under which the paper's
/// `α = 0.1, β = 0.0001` are meant); set `step_sizes = "per_weight"` for the
/// other reading, or `"beta_per_weight"` to divide α only.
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
/// [`LearnerSpec::build`] builds exactly one runtime: with `layout =
/// "batched"` (the default, [`Layout::Batched`]) a [`BatchedGq`], whose
/// weights of all demons are stored feature-major and whose traces are one
/// shared history of active features with a per-demon cut (see
/// [`BatchedGq`] and `docs/performance.md`); one step costs a few passes
/// over `O(num_actions · num_active + union trace length)` contiguous rows
/// of `num_demons` values. With `layout = "per_demon"` ([`Layout::PerDemon`],
/// the reference) a [`PerDemonGq`]: each demon keeps its own weight vectors
/// and a sparse trace (a dense array plus the list of its non-zero indices,
/// in the order they were first accumulated since the last cut; a cut
/// clears only the listed entries). With a single f64 demon both layouts
/// are the same array and the per-demon code is built (it has less overhead
/// per step). Both perform the same operations on every weight in the same
/// order, so they agree **bit for bit**. Neither allocates per step
/// (scratch space is allocated by `build`). `precision = "f32"`
/// ([`Precision::F32`]) builds a `BatchedGq<f32>`: about twice as fast from
/// a few hundred demons on, close to but not bit-identical with the f64
/// reference.
///
/// # Configuration
///
/// `type = "gq_lambda"`, fields `alpha`, `beta`, `gamma`, `lambda`, and
/// optionally `step_sizes` (`"per_active_feature"` | `"per_weight"`),
/// `ties` (`"uniform"` | `"first"`), `trace_form` (`"rho_on_old_trace"` |
/// `"rho_on_whole_trace"`), `layout` (`"batched"` | `"per_demon"`) and
/// `precision` (`"f64"` | `"f32"`, batched only: see [`Precision`]). Unknown
/// fields are rejected; the spec holds no run-time state, so a config
/// round-trips.
///
/// # Example
///
/// ```
/// use horde::learner::{GqLambda, LearnerShape, LearnerSpec, Transition};
///
/// let spec = GqLambda::new(0.1, 0.0001, 0.99, 0.4);
/// // 4 state features, 2 of them active per state, 3 actions, 2 demons.
/// let shape = LearnerShape { num_features: 4, num_active: 2, num_actions: 3, num_demons: 2 };
/// let mut gq = spec.build(shape);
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
}

impl GqLambda {
    /// A Greedy-GQ(λ) spec with the default step-size convention (per
    /// active feature), tie rule (uniform over tied maxima), trace form,
    /// layout (batched) and precision (f64).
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

    /// The resolved per-weight hyper-parameters for `shape`.
    pub(crate) fn params(&self, shape: LearnerShape) -> Params {
        Params {
            alpha: self.step_sizes.per_weight(self.alpha, shape.num_active),
            beta: self
                .step_sizes
                .secondary_per_weight(self.beta, shape.num_active),
            gamma: self.gamma,
            lambda: self.lambda,
            ties: self.ties,
            form: self.trace_form,
        }
    }

    /// The per-demon reference runtime for `shape`, whatever `layout` says
    /// (for comparisons; [`LearnerSpec::build`] picks by `layout`).
    pub fn per_demon(&self, shape: LearnerShape) -> PerDemonGq {
        PerDemonGq::new(self.params(shape), shape)
    }

    /// The batched runtime in precision `T` for `shape`, whatever `layout`
    /// and `precision` say.
    pub fn batched<T: super::Real>(&self, shape: LearnerShape) -> BatchedGq<T> {
        BatchedGq::new(self.params(shape), shape)
    }
}

#[typetag::serde(name = "gq_lambda")]
impl LearnerSpec for GqLambda {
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

    fn state_bytes(&self, shape: LearnerShape) -> u64 {
        // as `build` chooses its runtime
        match (self.layout, self.precision) {
            (_, Precision::F32) => super::batched::planned_bytes::<f32>(shape, 3, true),
            (Layout::Batched, Precision::F64) if shape.num_demons > 1 => {
                super::batched::planned_bytes::<f64>(shape, 3, true)
            }
            // θ, w, e, the trace's flag and index list, and the scratch
            _ => super::bytes_of(&[3 * 8, 1 + 8], shape.num_weights(), shape.num_demons)
                .saturating_add(64u64.saturating_mul(shape.num_actions as u64)),
        }
    }

    fn can_checkpoint(&self) -> bool {
        true
    }

    fn splits_demons(&self) -> bool {
        // Both layouts compute each demon from its own column / block only
        // (padding columns are exact zeros), and the state is per demon.
        true
    }

    fn build(&self, shape: LearnerShape) -> Box<dyn OffPolicyLearner> {
        // With one demon the per-demon code is the batched layout already
        // (one column), and has less overhead per step; f32 always takes
        // the batched code (the reference is f64).
        match (self.layout, self.precision) {
            (_, Precision::F32) => Box::new(self.batched::<f32>(shape)),
            (Layout::Batched, Precision::F64) if shape.num_demons > 1 => {
                Box::new(self.batched::<f64>(shape))
            }
            _ => Box::new(self.per_demon(shape)),
        }
    }
}

/// Greedy-GQ(λ) in the per-demon reference layout: each demon's θ, w and
/// sparse trace in its own block (see [`GqLambda`] for the update). Built by
/// [`GqLambda`] with `layout = "per_demon"` (or for a single f64 demon).
#[derive(Clone, Debug)]
pub struct PerDemonGq {
    p: Params,
    shape: LearnerShape,
    /// `num_demons × num_weights`, demon-major, each demon action-major.
    theta: Vec<f64>,
    w: Vec<f64>,
    traces: Vec<OrderedTrace>,
    q_s: Vec<f64>,
    q_next: Vec<f64>,
    pi_s: Vec<f64>,
    pi_next: Vec<f64>,
}

impl PerDemonGq {
    fn new(p: Params, shape: LearnerShape) -> Self {
        let nw = shape.num_weights();
        let na = shape.num_actions;
        Self {
            p,
            shape,
            theta: vec![0.0; nw * shape.num_demons],
            w: vec![0.0; nw * shape.num_demons],
            traces: (0..shape.num_demons)
                .map(|_| OrderedTrace::new(nw))
                .collect(),
            q_s: vec![0.0; na],
            q_next: vec![0.0; na],
            pi_s: vec![0.0; na],
            pi_next: vec![0.0; na],
        }
    }

    /// Number of entries of `demon`'s eligibility trace (the features
    /// accumulated since its last cut, each counted once).
    pub fn trace_len(&self, demon: usize) -> usize {
        self.traces[demon].len()
    }

    /// `demon`'s eligibility trace, dense and action-major.
    pub fn trace(&self, demon: usize) -> Vec<f64> {
        self.traces[demon].values.clone()
    }

    /// Sets the per-weight step sizes α and β (annealing in tests; a
    /// config's steps are fixed).
    #[cfg(test)]
    pub(crate) fn set_steps(&mut self, alpha: f64, beta: f64) {
        self.p.alpha = alpha;
        self.p.beta = beta;
    }
}

impl OffPolicyLearner for PerDemonGq {
    fn shape(&self) -> LearnerShape {
        self.shape
    }

    fn start_episode(&mut self) {
        for e in &mut self.traces {
            e.clear();
        }
    }

    fn update(&mut self, t: &Transition<'_>) {
        let shape = self.shape;
        let Params {
            alpha,
            beta,
            gamma,
            lambda,
            ties,
            form,
        } = self.p;
        let st = self;
        let nf = shape.num_features;
        let nw = nf * shape.num_actions;
        let a = t.action;
        for d in 0..shape.num_demons {
            let theta = &mut st.theta[d * nw..(d + 1) * nw];
            let w = &mut st.w[d * nw..(d + 1) * nw];
            let e = &mut st.traces[d];

            // Scalars, all with the old θ and w.
            action_values(theta, nf, t.active, &mut st.q_s);
            greedy_policy(&st.q_s, ties, &mut st.pi_s);
            let rho = st.pi_s[a] / t.behaviour_prob;
            let mut v_next = 0.0;
            if !t.terminal {
                action_values(theta, nf, t.next_active, &mut st.q_next);
                greedy_policy(&st.q_next, ties, &mut st.pi_next);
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
            let inc = form.increment(rho);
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
        let nw = self.shape.num_weights();
        action_values(
            super::demon_block(&self.theta, nw, demon),
            self.shape.num_features,
            active,
            out,
        );
    }

    super::state_by_weights!();

    fn state_bytes_per_demon(&self) -> usize {
        // θ, w, e per weight, plus the trace's listed flag and index list.
        let nw = self.shape.num_weights();
        3 * nw * std::mem::size_of::<f64>() + nw * (1 + std::mem::size_of::<usize>())
    }

    fn weight_names(&self) -> &'static [&'static str] {
        &["theta", "w"]
    }

    fn read_weights(&self, name: &str, demon: usize, out: &mut [f64]) -> bool {
        let nw = self.shape.num_weights();
        match name {
            "theta" => read_block(&self.theta, nw, demon, out),
            "w" => read_block(&self.w, nw, demon, out),
            _ => false,
        }
    }

    fn write_weights(&mut self, name: &str, demon: usize, values: &[f64]) -> bool {
        let nw = self.shape.num_weights();
        match name {
            "theta" => write_block(&mut self.theta, nw, demon, values),
            "w" => write_block(&mut self.w, nw, demon, values),
            _ => false,
        }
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

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::learner::test_mdp::{argmax, compare, Mdp, Sim, ANNEAL, TABULAR_TOL};
    use crate::learner::{weights_of, Tdc};
    use crate::rng::{run_rng, Stream};
    use rand::RngExt;

    /// Random tile-coded transitions: `tilings` tilings of `tiles` tiles,
    /// one active tile per tiling, in tiling order.
    fn random_active(rng: &mut crate::rng::Pcg64, tilings: usize, tiles: usize, out: &mut [usize]) {
        for (t, slot) in out.iter_mut().enumerate().take(tilings) {
            *slot = t * tiles + rng.random_range(0..tiles);
        }
    }

    /// Builds every spec (4 tilings × 8 tiles, 3 actions, 2 demons) and
    /// feeds all of them the same random stream of tile-coded transitions:
    /// uniform behaviour, random rewards, 5% terminal steps (followed by
    /// `start_episode`). Returns the learners.
    fn feed_random(
        specs: &[&dyn LearnerSpec],
        seed: u64,
        steps: usize,
    ) -> Vec<Box<dyn OffPolicyLearner>> {
        let (tilings, tiles, na) = (4, 8, 3);
        let mut rng = run_rng(seed, 0, Stream::Environment);
        let mut s = vec![0; tilings];
        let mut s2 = vec![0; tilings];
        random_active(&mut rng, tilings, tiles, &mut s);
        let shape = LearnerShape {
            num_features: tilings * tiles,
            num_active: tilings,
            num_actions: na,
            num_demons: 2,
        };
        let mut learners: Vec<Box<dyn OffPolicyLearner>> =
            specs.iter().map(|s| s.build(shape)).collect();
        for l in learners.iter_mut() {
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
        learners
    }

    fn shape(num_features: usize, num_active: usize, num_demons: usize) -> LearnerShape {
        LearnerShape {
            num_features,
            num_active,
            num_actions: 3,
            num_demons,
        }
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn gq_lambda_zero_takes_exactly_tdc_steps() {
        for ties in [GreedyTies::Uniform, GreedyTies::First] {
            let gq = GqLambda::new(0.5, 0.2, 0.9, 0.0).with_ties(ties);
            let tdc = Tdc::new(0.5, 0.2, 0.9).with_ties(ties);
            let gq_traced = GqLambda::new(0.5, 0.2, 0.9, 0.7).with_ties(ties);
            let l = feed_random(&[&gq, &tdc, &gq_traced], 11, 5000);
            let (gq, tdc, gq_traced) = (l[0].as_ref(), l[1].as_ref(), l[2].as_ref());
            for d in 0..2 {
                let (a, b) = (weights_of(gq, "theta", d), weights_of(tdc, "theta", d));
                assert!(a.iter().all(|x| x.is_finite()));
                assert!(a.iter().any(|&x| x != 0.0));
                assert_eq!(bits(&a), bits(&b), "θ differs, demon {d}, {ties:?}");
                assert_eq!(
                    bits(&weights_of(gq, "w", d)),
                    bits(&weights_of(tdc, "w", d))
                );
                // The test has teeth: with traces the steps differ.
                let c = weights_of(gq_traced, "theta", d);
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
        let (tilings, tiles, na) = (4, 8, 3);
        let mut gq = GqLambda::new(0.5, 0.2, 0.9, 0.7)
            .with_ties(GreedyTies::First)
            .per_demon(shape(tilings * tiles, tilings, 1));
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
        let mut gq = GqLambda::new(1.0, 0.1, 0.99, 0.4)
            .with_step_sizes(StepSizes::PerWeight)
            .per_demon(shape(2, 1, 1));
        let step = |gq: &mut PerDemonGq, s: usize, a: usize, r: f64| {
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

    /// The trace views of both GQ(λ) runtimes, for tests written once.
    trait Traced: OffPolicyLearner {
        fn trace_of(&self, d: usize) -> Vec<f64>;
        fn trace_len_of(&self, d: usize) -> usize;
    }

    impl Traced for PerDemonGq {
        fn trace_of(&self, d: usize) -> Vec<f64> {
            self.trace(d)
        }
        fn trace_len_of(&self, d: usize) -> usize {
            self.trace_len(d)
        }
    }

    impl Traced for BatchedGq<f64> {
        fn trace_of(&self, d: usize) -> Vec<f64> {
            self.trace(d)
        }
        fn trace_len_of(&self, d: usize) -> usize {
            self.trace_len(d)
        }
    }

    /// The whole-trace form's hand-computed traces, on a runtime built by
    /// `build` from a spec (two demons; demon 1 sees reward 0 and stays
    /// tied, ρ = 1 throughout).
    fn whole_trace_case<L: Traced>(build: impl Fn(&GqLambda) -> L, label: &str) {
        let step = |gq: &mut L, s: usize, a: usize, r: f64| {
            gq.update(&Transition {
                active: &[s],
                action: a,
                behaviour_prob: 1.0 / 3.0,
                rewards: &[r, 0.0],
                next_active: &[1],
                terminal: false,
            })
        };
        let spec = GqLambda::new(1.0, 0.1, 0.99, 0.4).with_step_sizes(StepSizes::PerWeight);
        let mut gq = build(&spec.clone().with_trace_form(TraceForm::RhoOnWholeTrace));
        gq.start_episode();
        step(&mut gq, 0, 0, 1.0);
        assert_eq!(gq.trace_of(0)[0], 1.0, "{label}");
        // δ = 0 on this step, so Q(0, 0) = 1 stays the unique maximum.
        step(&mut gq, 0, 0, 1.0);
        let e = gq.trace_of(0);
        assert!((e[0] - 3.0 * (1.0 + 0.99 * 0.4)).abs() < 1e-15, "{label}");
        assert!((gq.trace_of(1)[0] - (1.0 + 0.99 * 0.4)).abs() < 1e-15);
        // A non-greedy action zeroes the whole trace, the new entry too (it
        // stays listed, with value zero).
        step(&mut gq, 0, 1, 0.0);
        assert!(gq.trace_of(0).iter().all(|&x| x == 0.0), "{label}");
        assert_eq!(gq.trace_len_of(0), 1);
        // The old form keeps the new entry at 1.
        let mut old = build(&spec);
        old.start_episode();
        step(&mut old, 0, 0, 1.0);
        step(&mut old, 0, 0, 1.0);
        step(&mut old, 0, 1, 0.0);
        assert_eq!(old.trace_of(0)[2], 1.0);
        assert_eq!(old.trace_len_of(0), 1);
    }

    #[test]
    fn whole_trace_form_weighs_the_new_features_by_rho_too() {
        // The same two steps under e ← ρ(φ + γλe): ρ = 1, then ρ = 3.
        whole_trace_case(|s| s.per_demon(shape(2, 1, 2)), "per demon");
        whole_trace_case(|s| s.batched::<f64>(shape(2, 1, 2)), "batched");
    }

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
            let mut gq = GqLambda::new(0.1, 0.1, mdp.gamma, lambda)
                .with_ties(ties)
                .per_demon(shape(4, 1, 1));
            let mut sim = Sim::new(5, 1);
            for (alpha, steps) in ANNEAL {
                // One active feature: the per-weight step is α itself.
                gq.set_steps(alpha, alpha);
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
            // Two demons in the batched layout, one in the reference: the
            // unshaped demon must learn exactly the same either way.
            let spec = GqLambda::new(0.1, 0.1, mdp.gamma, lambda);
            let mut two = spec.batched::<f64>(shape(4, 1, 2));
            let mut one = spec.per_demon(shape(4, 1, 1));
            let (mut sim2, mut sim1) = (Sim::new(9, 2), Sim::new(9, 1));
            for (alpha, steps) in ANNEAL {
                two.set_steps(alpha, alpha);
                one.set_steps(alpha, alpha);
                sim2.run(&mdp, &potentials, &mut two, steps);
                sim1.run(&mdp, std::slice::from_ref(&zero), &mut one, steps);
            }
            let (w2, w1) = (
                |n: &str| weights_of(&two, n, 0),
                |n: &str| weights_of(&one, n, 0),
            );
            assert_eq!(bits(&w2("theta")), bits(&w1("theta")), "demons interfere");
            assert_eq!(bits(&w2("w")), bits(&w1("w")));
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
    fn step_size_readings_divide_what_they_say() {
        let shape = shape(100, 10, 1);
        let spec = |s| GqLambda::new(0.1, 0.0001, 0.99, 0.4).with_step_sizes(s);
        let p = spec(StepSizes::PerActiveFeature).params(shape);
        assert_eq!((p.alpha, p.beta), (0.1 / 10.0, 0.0001 / 10.0));
        let p = spec(StepSizes::PerWeight).params(shape);
        assert_eq!((p.alpha, p.beta), (0.1, 0.0001));
        let p = spec(StepSizes::BetaPerWeight).params(shape);
        assert_eq!((p.alpha, p.beta), (0.1 / 10.0, 0.0001));
        let p = crate::learner::Tdc::new(0.1, 0.0001, 0.99)
            .with_step_sizes(StepSizes::BetaPerWeight)
            .params(shape);
        assert_eq!((p.alpha, p.beta), (0.1 / 10.0, 0.0001));
        let text = r#"{"type":"gq_lambda","alpha":0.1,"beta":0.1,"gamma":0.9,"lambda":0,"step_sizes":"beta_per_weight"}"#;
        assert!(serde_json::from_str::<Box<dyn LearnerSpec>>(text).is_ok());
    }

    #[test]
    fn config_round_trips_and_rejects_unknown_fields() {
        let text = r#"{"type":"gq_lambda","alpha":0.1,"beta":0.0001,"gamma":0.99,"lambda":0.4}"#;
        let l: Box<dyn LearnerSpec> = serde_json::from_str(text).unwrap();
        assert_eq!(l.gamma(), 0.99);
        let back = serde_json::to_string(&l).unwrap();
        assert_eq!(
            back,
            r#"{"type":"gq_lambda","alpha":0.1,"beta":0.0001,"gamma":0.99,"lambda":0.4,"step_sizes":"per_active_feature","ties":"uniform"}"#
        );
        let again: Box<dyn LearnerSpec> = serde_json::from_str(&back).unwrap();
        assert_eq!(serde_json::to_string(&again).unwrap(), back);
        let first = r#"{"type":"gq_lambda","alpha":0.1,"beta":0.1,"gamma":0.9,"lambda":0,"ties":"first","step_sizes":"per_weight"}"#;
        assert!(serde_json::from_str::<Box<dyn LearnerSpec>>(first).is_ok());
        let typo = r#"{"type":"gq_lambda","alpha":0.1,"beta":0.1,"gamma":0.9,"lamda":0.4}"#;
        assert!(serde_json::from_str::<Box<dyn LearnerSpec>>(typo).is_err());
    }
}
