//! Watkins' Q(λ) with linear function approximation: the `q_lambda` spec
//! and its runtime [`PerDemonQLambda`].

use super::gq::action_values;
use super::trace::SparseTrace;
use super::{
    read_block, validate_common, write_block, LearnerShape, LearnerSpec, OffPolicyLearner,
    StepSizes, Transition,
};
use crate::error::Diagnostics;
use serde::{Deserialize, Serialize};

/// How the features of the current state–action pair enter a Q(λ) trace.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TraceKind {
    /// `e ← e + φ` (the default).
    #[default]
    Accumulating,
    /// `e_i ← 1` for every active entry `i` of `φ` (Singh & Sutton 1996);
    /// the entries of other actions are left as they are.
    Replacing,
}

/// Watkins' Q(λ) with linear function approximation, for every demon that
/// shares `α, γ, λ`: the familiar non-gradient baseline. Off-policy under
/// function approximation it has no convergence guarantee (it can diverge,
/// e.g. on Baird's counterexample); in the tabular case it converges to `Q*`.
///
/// # The update
///
/// Per demon, with binary features `φ = φ(s, a)` (active state feature `i`
/// of `s` in action `a`'s block, index `a · num_features + i`):
///
/// ```text
/// δ  = r_d + γ max_b Q_d(s', b) − Q_d(s, a)      (no bootstrap when s' is terminal)
/// e ← γλ e   if a is greedy for the demon (among the tied maxima of Q_d(s, ·)),
///     0      otherwise (Watkins' cut after an exploratory action)
/// e ← e + φ  (accumulating)   or   e_i ← 1 for i ∈ φ  (replacing)
/// θ ← θ + α δ e
/// ```
///
/// `δ` and the greedy test use the old `θ`. The target is the greedy value
/// `max_b Q(s', b)`, which does not depend on a tie rule; an action tied at
/// the maximum counts as greedy and does not cut the trace. The behaviour
/// probability is not used. The per-weight step is
/// `step_sizes.per_weight(α, num_active)` (default: α per active feature,
/// see [`StepSizes`]). Traces are sparse (cleared in `O(trace length)`) and
/// [`OffPolicyLearner::start_episode`] clears them; a time-out is not
/// terminal (pass `terminal = false`, then call `start_episode`).
///
/// # Configuration
///
/// `type = "q_lambda"`, fields `alpha`, `gamma`, `lambda`, optionally
/// `trace` (`"accumulating"` | `"replacing"`) and `step_sizes`.
///
/// # Example
///
/// ```
/// use horde::learner::{LearnerShape, LearnerSpec, OffPolicyLearner, QLambda, TraceKind, Transition};
///
/// let spec = QLambda::new(0.5, 0.9, 0.8).with_trace(TraceKind::Replacing);
/// let shape = LearnerShape { num_features: 2, num_active: 1, num_actions: 2, num_demons: 1 };
/// let mut q = spec.build(shape);
/// q.start_episode();
/// let step = |q: &mut Box<dyn OffPolicyLearner>, s: usize, s2: usize, r: f64, terminal: bool| {
///     q.update(&Transition {
///         active: &[s], action: 0, behaviour_prob: 0.5,
///         rewards: &[r], next_active: &[s2], terminal,
///     })
/// };
/// step(&mut q, 0, 1, 0.0, false);
/// step(&mut q, 1, 0, 1.0, true); // the trace carries δ back to state 0
/// let mut v = [0.0; 2];
/// q.q_values(0, &[0], &mut v);
/// assert!((v[0] - 0.5 * 0.9 * 0.8).abs() < 1e-12); // α δ γλ with δ = 1
/// ```
///
/// # Reference
///
/// C. J. C. H. Watkins (1989). *Learning from Delayed Rewards*. PhD thesis,
/// Cambridge. R. S. Sutton and A. G. Barto (2018). *Reinforcement
/// Learning: An Introduction*, 2nd ed., §12.10 (Watkins's Q(λ)).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QLambda {
    /// Step size α (see [`StepSizes`]).
    pub alpha: f64,
    /// Discount factor γ ∈ [0, 1].
    pub gamma: f64,
    /// Trace decay λ ∈ [0, 1].
    pub lambda: f64,
    /// Accumulating (default) or replacing traces.
    #[serde(default)]
    pub trace: TraceKind,
    /// How α relates to the per-weight step (default: per active feature).
    #[serde(default)]
    pub step_sizes: StepSizes,
}

/// Watkins' Q(λ) for every demon (see [`QLambda`] for the update): each
/// demon's θ and sparse trace in its own block.
#[derive(Clone, Debug)]
pub struct PerDemonQLambda {
    /// Per-weight step α (after [`StepSizes`]).
    alpha: f64,
    gamma: f64,
    lambda: f64,
    trace: TraceKind,
    shape: LearnerShape,
    theta: Vec<f64>,
    traces: Vec<SparseTrace>,
    q_s: Vec<f64>,
    q_next: Vec<f64>,
}

impl QLambda {
    /// A Q(λ) learner with accumulating traces and α per active feature.
    pub fn new(alpha: f64, gamma: f64, lambda: f64) -> Self {
        Self {
            alpha,
            gamma,
            lambda,
            trace: TraceKind::default(),
            step_sizes: StepSizes::default(),
        }
    }

    /// Sets the trace kind.
    pub fn with_trace(mut self, trace: TraceKind) -> Self {
        self.trace = trace;
        self
    }

    /// Sets the step-size convention.
    pub fn with_step_sizes(mut self, step_sizes: StepSizes) -> Self {
        self.step_sizes = step_sizes;
        self
    }
}

impl PerDemonQLambda {
    /// Sets the per-weight step size α (annealing in tests).
    #[cfg(test)]
    pub(crate) fn set_alpha(&mut self, alpha: f64) {
        self.alpha = alpha;
    }

    /// Number of non-zero entries of `demon`'s trace.
    #[cfg(test)]
    pub(crate) fn trace_len(&self, demon: usize) -> usize {
        self.traces[demon].len()
    }
}

fn max_of(q: &[f64]) -> f64 {
    q.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}

#[typetag::serde(name = "q_lambda")]
impl LearnerSpec for QLambda {
    fn validate(&self, diag: &mut Diagnostics) {
        validate_common(diag, self.alpha, self.gamma, Some(self.lambda), None);
    }

    fn gamma(&self) -> f64 {
        self.gamma
    }

    fn state_bytes(&self, shape: LearnerShape) -> u64 {
        // θ, e and the trace's index list, and the scratch
        super::bytes_of(&[2 * 8, 8], shape.num_weights(), shape.num_demons)
            .saturating_add(64u64.saturating_mul(shape.num_actions as u64))
    }

    fn can_checkpoint(&self) -> bool {
        true
    }

    fn splits_demons(&self) -> bool {
        // Per-demon weights and traces; the state is per demon.
        true
    }

    fn build(&self, shape: LearnerShape) -> Box<dyn OffPolicyLearner> {
        Box::new(self.per_demon(shape))
    }
}

impl QLambda {
    /// The runtime for `shape` (Q(λ) has one layout).
    pub fn per_demon(&self, shape: LearnerShape) -> PerDemonQLambda {
        let nw = shape.num_weights();
        PerDemonQLambda {
            alpha: self.step_sizes.per_weight(self.alpha, shape.num_active),
            gamma: self.gamma,
            lambda: self.lambda,
            trace: self.trace,
            shape,
            theta: vec![0.0; nw * shape.num_demons],
            traces: (0..shape.num_demons)
                .map(|_| SparseTrace::new(nw))
                .collect(),
            q_s: vec![0.0; shape.num_actions],
            q_next: vec![0.0; shape.num_actions],
        }
    }
}

impl OffPolicyLearner for PerDemonQLambda {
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
        let nf = shape.num_features;
        let nw = nf * shape.num_actions;
        let (alpha, gamma, lambda, kind) = (self.alpha, self.gamma, self.lambda, self.trace);
        let a = t.action;
        let st = self;
        for d in 0..shape.num_demons {
            let theta = &mut st.theta[d * nw..(d + 1) * nw];
            let e = &mut st.traces[d];

            action_values(theta, nf, t.active, &mut st.q_s);
            let greedy = st.q_s[a] == max_of(&st.q_s);
            let v_next = if t.terminal {
                0.0
            } else {
                action_values(theta, nf, t.next_active, &mut st.q_next);
                max_of(&st.q_next)
            };
            let delta = t.rewards[d] + gamma * v_next - st.q_s[a];

            e.decay(if greedy { gamma * lambda } else { 0.0 });
            match kind {
                TraceKind::Accumulating => {
                    for &i in t.active {
                        e.accumulate(a * nf + i);
                    }
                }
                TraceKind::Replacing => {
                    for &i in t.active {
                        e.replace(a * nf + i);
                    }
                }
            }
            let ad = alpha * delta;
            for (i, ei) in e.iter() {
                theta[i] += ad * ei;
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
        // θ and e per weight, plus the trace's index list.
        let nw = self.shape.num_weights();
        2 * nw * std::mem::size_of::<f64>() + nw * std::mem::size_of::<usize>()
    }

    fn weight_names(&self) -> &'static [&'static str] {
        &["theta"]
    }

    fn read_weights(&self, name: &str, demon: usize, out: &mut [f64]) -> bool {
        name == "theta" && read_block(&self.theta, self.shape.num_weights(), demon, out)
    }

    fn write_weights(&mut self, name: &str, demon: usize, values: &[f64]) -> bool {
        let nw = self.shape.num_weights();
        name == "theta" && write_block(&mut self.theta, nw, demon, values)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learner::test_mdp::{argmax, compare, Mdp, Sim, ANNEAL, TABULAR_TOL};

    #[test]
    fn q_lambda_learns_the_optimal_tabular_policy() {
        let mdp = Mdp::chain();
        let q_star = mdp.q_star();
        let optimal: Vec<usize> = q_star.iter().map(|r| argmax(r)).collect();
        for (lambda, trace) in [
            (0.0, TraceKind::Accumulating),
            (0.6, TraceKind::Accumulating),
            (0.6, TraceKind::Replacing),
        ] {
            let mut q = QLambda::new(0.1, mdp.gamma, lambda)
                .with_trace(trace)
                .per_demon(LearnerShape {
                    num_features: 4,
                    num_active: 1,
                    num_actions: 3,
                    num_demons: 1,
                });
            let mut sim = Sim::new(33, 1);
            for (alpha, steps) in ANNEAL {
                // One active feature: the per-weight step is α itself.
                q.set_alpha(alpha);
                sim.run(&mdp, &[vec![0.0; 4]], &mut q, steps);
            }
            let (err, same) = compare(&q, 0, &q_star, &optimal);
            eprintln!("Q(λ={lambda}, {trace:?}): max |Q − Q*| = {err:.4}");
            assert!(
                err < TABULAR_TOL,
                "λ={lambda} {trace:?}: max |Q − Q*| = {err}"
            );
            assert!(same);
        }
    }

    #[test]
    fn watkins_cut_and_tied_actions_count_as_greedy() {
        let mut q = QLambda::new(1.0, 0.9, 0.5).per_demon(LearnerShape {
            num_features: 3,
            num_active: 1,
            num_actions: 2,
            num_demons: 1,
        });
        let mut step = |s: usize, a: usize, r: f64| {
            q.update(&Transition {
                active: &[s],
                action: a,
                behaviour_prob: 0.5,
                rewards: &[r],
                next_active: &[2],
                terminal: false,
            });
            q.trace_len(0)
        };
        assert_eq!(step(0, 1, 1.0), 1); // all tied: action 1 is greedy
        assert_eq!(step(1, 0, 0.0), 2); // tied in state 1: the trace survives
        assert_eq!(step(0, 0, 0.0), 1); // Q(0,1) = 1 > Q(0,0): cut
    }

    #[test]
    fn validate_reports_gamma_lambda_and_alpha_together() {
        let mut diag = Diagnostics::new();
        diag.scoped("learner", |d| QLambda::new(0.0, 1.5, -0.1).validate(d));
        let fields: Vec<&str> = diag.issues().iter().map(|i| i.field.as_str()).collect();
        assert_eq!(fields, ["learner.alpha", "learner.gamma", "learner.lambda"]);
        assert!(diag.issues()[1].message.contains("1.5"));
        assert!(diag.issues()[2].message.contains("-0.1"));
    }

    #[test]
    fn config_round_trips() {
        let text =
            r#"{"type":"q_lambda","alpha":0.1,"gamma":0.9,"lambda":0.8,"trace":"replacing"}"#;
        let l: Box<dyn LearnerSpec> = serde_json::from_str(text).unwrap();
        let back = serde_json::to_string(&l).unwrap();
        assert_eq!(
            back,
            r#"{"type":"q_lambda","alpha":0.1,"gamma":0.9,"lambda":0.8,"trace":"replacing","step_sizes":"per_active_feature"}"#
        );
        let bad = r#"{"type":"q_lambda","alpha":0.1,"gamma":0.9,"lambda":0.8,"trace":"dutch"}"#;
        assert!(serde_json::from_str::<Box<dyn LearnerSpec>>(bad).is_err());
    }
}
