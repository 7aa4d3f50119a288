//! The control form of TDC (Greedy-GQ without traces): the `tdc` spec and
//! its per-demon reference runtime ([`PerDemonTdc`]; the batched runtime is
//! [`BatchedTdc`]).

use super::gq::action_values;
use super::{
    greedy_policy, read_block, validate_common, validate_precision, write_block, BatchedTdc,
    GreedyTies, Layout, LearnerShape, LearnerSpec, OffPolicyLearner, Params, Precision, StepSizes,
    TraceForm, Transition,
};
use crate::error::Diagnostics;
use serde::{Deserialize, Serialize};

/// The control form of TDC (Sutton et al. 2009) — Greedy-GQ without traces
/// (Maei et al. 2010), the update written in the paper's Eq. (12)–(13) — for
/// every demon that shares `α, β, γ`.
///
/// # The update
///
/// Per demon, with binary features `φ = φ(s, a)` (active state feature `i`
/// of `s` in action `a`'s block: index `a · num_features + i`), the greedy
/// target `π_d` with respect to the demon's current `Q_d` (ties per
/// [`GreedyTies`]) and `φ̄' = Σ_b π_d(b|s') φ(s', b)` (zero when `s'` is
/// terminal):
///
/// ```text
/// δ = r_d + γ θᵀφ̄' − θᵀφ
/// θ ← θ + α (δ φ − γ (wᵀφ) φ̄')
/// w ← w + β (δ − wᵀφ) φ
/// ```
///
/// `δ` and `wᵀφ` use the old weights. No importance ratio appears: for the
/// one-step action-value update the behaviour's choice of `a` needs no
/// correction (`b(a|s)` is ignored).
///
/// The weights are moved term by term in the expanded order
/// `θ += αδφ; θ −= αγ(wᵀφ)φ̄'; w += βδφ; w −= β(wᵀφ)φ`. This is the order
/// [`super::GqLambda`] uses, so Greedy-GQ(λ = 0) takes **exactly** the same
/// steps, bit for bit (a unit test checks it).
///
/// α and β are per active feature by default (see [`StepSizes`]); `Q` sums
/// the active weights in the given (tiling) order.
///
/// [`LearnerSpec::build`] builds exactly one runtime: with `layout =
/// "batched"` (the default) a [`BatchedTdc`], whose weights of all demons are
/// stored feature-major (a row per state-action feature, a column per demon)
/// so that every step is a few passes over contiguous rows; with `layout =
/// "per_demon"` (the reference) a [`PerDemonTdc`], each demon with its own
/// vectors (with a single f64 demon the two are the same array, and the
/// per-demon code is built). The two agree bit for bit.
///
/// # Configuration
///
/// `type = "tdc"`, fields `alpha`, `beta`, `gamma`, optionally `step_sizes`,
/// `ties`, `layout` (`"batched"` | `"per_demon"`) and `precision` (`"f64"` |
/// `"f32"`, batched only: see [`Precision`]).
///
/// # Example
///
/// ```
/// use horde::learner::{LearnerShape, LearnerSpec, Tdc, Transition};
///
/// let shape = LearnerShape { num_features: 3, num_active: 1, num_actions: 2, num_demons: 1 };
/// let mut tdc = Tdc::new(0.5, 0.1, 0.9).build(shape);
/// tdc.update(&Transition {
///     active: &[0],
///     action: 0,
///     behaviour_prob: 0.5,
///     rewards: &[2.0],
///     next_active: &[1],
///     terminal: true,
/// });
/// let mut q = [0.0; 2];
/// tdc.q_values(0, &[0], &mut q);
/// assert_eq!(q, [1.0, 0.0]); // α·δ = 0.5 · 2
/// ```
///
/// # Reference
///
/// R. S. Sutton, H. R. Maei, D. Precup, S. Bhatnagar, D. Silver,
/// Cs. Szepesvári, E. Wiewiora (2009). Fast gradient-descent methods for
/// temporal-difference learning with linear function approximation. *ICML*.
/// H. R. Maei, Cs. Szepesvári, S. Bhatnagar, R. S. Sutton (2010). Toward
/// off-policy learning control with function approximation. *ICML*.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tdc {
    /// Step size α of the primary weights θ.
    pub alpha: f64,
    /// Step size β of the secondary weights w.
    pub beta: f64,
    /// Discount factor γ ∈ [0, 1].
    pub gamma: f64,
    /// How α and β relate to the per-weight step (default: per active feature).
    #[serde(default)]
    pub step_sizes: StepSizes,
    /// The demons' tie rule for their greedy target (default: uniform).
    #[serde(default)]
    pub ties: GreedyTies,
    /// How the demons' weights are laid out (default: batched; the results
    /// are identical either way).
    #[serde(default, skip_serializing_if = "Layout::is_batched")]
    pub layout: Layout,
    /// The weights' floating-point type (default f64; `"f32"` is faster
    /// and not bit-identical, see [`Precision`]).
    #[serde(default, skip_serializing_if = "Precision::is_default")]
    pub precision: Precision,
}

impl Tdc {
    /// A TDC control spec with the default step sizes, tie rule, layout
    /// (batched) and precision (f64).
    pub fn new(alpha: f64, beta: f64, gamma: f64) -> Self {
        Self {
            alpha,
            beta,
            gamma,
            step_sizes: StepSizes::default(),
            ties: GreedyTies::default(),
            layout: Layout::default(),
            precision: Precision::default(),
        }
    }

    /// Sets the weights' precision (`F32` needs the batched layout).
    pub fn with_precision(mut self, precision: Precision) -> Self {
        self.precision = precision;
        self
    }

    /// Sets the weight layout (the results do not depend on it).
    pub fn with_layout(mut self, layout: Layout) -> Self {
        self.layout = layout;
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

    /// The resolved per-weight hyper-parameters for `shape` (λ = 0).
    pub(crate) fn params(&self, shape: LearnerShape) -> Params {
        Params {
            alpha: self.step_sizes.per_weight(self.alpha, shape.num_active),
            beta: self
                .step_sizes
                .secondary_per_weight(self.beta, shape.num_active),
            gamma: self.gamma,
            lambda: 0.0,
            ties: self.ties,
            form: TraceForm::default(),
        }
    }

    /// The per-demon reference runtime for `shape`, whatever `layout` says.
    pub fn per_demon(&self, shape: LearnerShape) -> PerDemonTdc {
        PerDemonTdc::new(self.params(shape), shape)
    }

    /// The batched runtime in precision `T` for `shape`, whatever `layout`
    /// and `precision` say.
    pub fn batched<T: super::Real>(&self, shape: LearnerShape) -> BatchedTdc<T> {
        BatchedTdc::new(self.params(shape), shape)
    }
}

#[typetag::serde(name = "tdc")]
impl LearnerSpec for Tdc {
    fn validate(&self, diag: &mut Diagnostics) {
        validate_common(diag, self.alpha, self.gamma, None, Some(self.beta));
        validate_precision(diag, self.precision, self.layout);
    }

    fn gamma(&self) -> f64 {
        self.gamma
    }

    fn state_bytes(&self, shape: LearnerShape) -> u64 {
        // as `build` chooses its runtime
        match (self.layout, self.precision) {
            (_, Precision::F32) => super::batched::planned_bytes::<f32>(shape, 2, false),
            (Layout::Batched, Precision::F64) if shape.num_demons > 1 => {
                super::batched::planned_bytes::<f64>(shape, 2, false)
            }
            // θ and w, and the scratch
            _ => super::bytes_of(&[2 * 8], shape.num_weights(), shape.num_demons)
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
        // With one demon the per-demon code is the batched layout already;
        // f32 always takes the batched code (the reference is f64).
        match (self.layout, self.precision) {
            (_, Precision::F32) => Box::new(self.batched::<f32>(shape)),
            (Layout::Batched, Precision::F64) if shape.num_demons > 1 => {
                Box::new(self.batched::<f64>(shape))
            }
            _ => Box::new(self.per_demon(shape)),
        }
    }
}

/// TDC control in the per-demon reference layout: each demon's θ and w in
/// its own block (see [`Tdc`] for the update).
#[derive(Clone, Debug)]
pub struct PerDemonTdc {
    p: Params,
    shape: LearnerShape,
    theta: Vec<f64>,
    w: Vec<f64>,
    q_next: Vec<f64>,
    pi_next: Vec<f64>,
}

impl PerDemonTdc {
    fn new(p: Params, shape: LearnerShape) -> Self {
        let nw = shape.num_weights();
        Self {
            p,
            shape,
            theta: vec![0.0; nw * shape.num_demons],
            w: vec![0.0; nw * shape.num_demons],
            q_next: vec![0.0; shape.num_actions],
            pi_next: vec![0.0; shape.num_actions],
        }
    }

    /// Sets the per-weight step sizes α and β (annealing in tests).
    #[cfg(test)]
    pub(crate) fn set_steps(&mut self, alpha: f64, beta: f64) {
        self.p.alpha = alpha;
        self.p.beta = beta;
    }
}

impl OffPolicyLearner for PerDemonTdc {
    fn shape(&self) -> LearnerShape {
        self.shape
    }

    fn start_episode(&mut self) {}

    fn update(&mut self, t: &Transition<'_>) {
        let shape = self.shape;
        let Params {
            alpha,
            beta,
            gamma,
            ties,
            ..
        } = self.p;
        let st = self;
        let nf = shape.num_features;
        let nw = nf * shape.num_actions;
        let a = t.action;
        for d in 0..shape.num_demons {
            let theta = &mut st.theta[d * nw..(d + 1) * nw];
            let w = &mut st.w[d * nw..(d + 1) * nw];

            let mut q_sa = 0.0;
            let mut w_phi = 0.0;
            for &i in t.active {
                q_sa += theta[a * nf + i];
                w_phi += w[a * nf + i];
            }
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
            let delta = t.rewards[d] + gamma * v_next - q_sa;

            let ad = alpha * delta;
            for &i in t.active {
                theta[a * nf + i] += ad;
            }
            if !t.terminal {
                let corr = alpha * gamma * w_phi;
                for (b, &p) in st.pi_next.iter().enumerate() {
                    if p > 0.0 {
                        let c = corr * p;
                        for &i in t.next_active {
                            theta[b * nf + i] -= c;
                        }
                    }
                }
            }
            let bd = beta * delta;
            for &i in t.active {
                w[a * nf + i] += bd;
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
        // θ and w: two weights per state-action feature per demon.
        2 * self.shape.num_weights() * std::mem::size_of::<f64>()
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learner::test_mdp::{argmax, compare, Mdp, Sim, ANNEAL, TABULAR_TOL};

    #[test]
    fn tdc_learns_the_optimal_tabular_policy() {
        let mdp = Mdp::chain();
        let q_star = mdp.q_star();
        let optimal: Vec<usize> = q_star.iter().map(|r| argmax(r)).collect();
        let mut tdc = Tdc::new(0.1, 0.1, mdp.gamma).per_demon(LearnerShape {
            num_features: 4,
            num_active: 1,
            num_actions: 3,
            num_demons: 1,
        });
        let mut sim = Sim::new(21, 1);
        for (alpha, steps) in ANNEAL {
            // One active feature: the per-weight step is α itself.
            tdc.set_steps(alpha, alpha);
            sim.run(&mdp, &[vec![0.0; 4]], &mut tdc, steps);
        }
        let (err, same) = compare(&tdc, 0, &q_star, &optimal);
        eprintln!("TDC: max |Q − Q*| = {err:.4}");
        assert!(err < TABULAR_TOL, "max |Q − Q*| = {err}");
        assert!(same);
    }

    #[test]
    fn validate_and_config() {
        let mut diag = Diagnostics::new();
        Tdc::new(0.0, 0.0, 1.5).validate(&mut diag);
        let fields: Vec<&str> = diag.issues().iter().map(|i| i.field.as_str()).collect();
        assert_eq!(fields, ["alpha", "gamma", "beta"]);
        let text = r#"{"type":"tdc","alpha":0.1,"beta":0.01,"gamma":0.9,"ties":"first"}"#;
        let l: Box<dyn LearnerSpec> = serde_json::from_str(text).unwrap();
        let back = serde_json::to_string(&l).unwrap();
        assert_eq!(
            back,
            r#"{"type":"tdc","alpha":0.1,"beta":0.01,"gamma":0.9,"step_sizes":"per_active_feature","ties":"first"}"#
        );
        let bad = r#"{"type":"tdc","alpha":0.1,"beta":0.01,"gamma":0.9,"lambda":0.4}"#;
        assert!(serde_json::from_str::<Box<dyn LearnerSpec>>(bad).is_err());
    }
}
