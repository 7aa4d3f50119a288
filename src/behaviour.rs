//! Behaviour policies: the fixed policies that generate the experience
//! stream every demon learns from (the paper's *latent* setting).

use crate::error::Diagnostics;
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};
use std::fmt::Debug;

/// A fixed, stochastic behaviour policy `b(a|s)`.
///
/// # Contract
/// - `act` returns an action in `0..num_actions` and its probability
///   `b(a|s) > 0`; learning never changes the behaviour;
/// - every action the target policies may take must have `b(a|s) > 0`
///   (coverage), or importance ratios are undefined.
#[typetag::serde(tag = "type")]
pub trait BehaviourPolicy: Send + Sync + Debug + dyn_clone::DynClone {
    /// Checks the policy against the number of actions.
    fn validate(&self, num_actions: usize, diag: &mut Diagnostics) {
        let _ = (num_actions, diag);
    }

    /// Samples an action for observation `obs`; returns it with `b(a|s)`.
    fn act(&self, obs: &[f64], num_actions: usize, rng: &mut dyn Rng) -> (usize, f64);
}

dyn_clone::clone_trait_object!(BehaviourPolicy);

/// Uniform random over all actions (the paper's behaviour): `b(a|s) = 1/|A|`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UniformRandom {}

#[typetag::serde(name = "uniform_random")]
impl BehaviourPolicy for UniformRandom {
    fn act(&self, _obs: &[f64], num_actions: usize, rng: &mut dyn Rng) -> (usize, f64) {
        (rng.random_range(0..num_actions), 1.0 / num_actions as f64)
    }
}

/// A state-independent distribution over actions given by non-negative
/// weights (normalised to sum to one), e.g. `weights = [1, 2, 1]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FixedDistribution {
    /// One non-negative weight per action.
    pub weights: Vec<f64>,
}

#[typetag::serde(name = "fixed_distribution")]
impl BehaviourPolicy for FixedDistribution {
    fn validate(&self, num_actions: usize, diag: &mut Diagnostics) {
        if self.weights.len() != num_actions {
            diag.push(
                "weights",
                format!(
                    "has {} entries; the environment has {num_actions} actions, so exactly {num_actions} are needed",
                    self.weights.len()
                ),
            );
        }
        for (i, w) in self.weights.iter().enumerate() {
            if !(w.is_finite() && *w > 0.0) {
                diag.push(
                    &format!("weights[{i}]"),
                    format!(
                        "{w} is not allowed: every action needs a finite weight > 0 (coverage)"
                    ),
                );
            }
        }
    }

    fn act(&self, _obs: &[f64], _num_actions: usize, rng: &mut dyn Rng) -> (usize, f64) {
        let total: f64 = self.weights.iter().sum();
        let mut u = rng.random::<f64>() * total;
        for (a, &w) in self.weights.iter().enumerate() {
            if u < w {
                return (a, w / total);
            }
            u -= w;
        }
        let last = self.weights.len() - 1;
        (last, self.weights[last] / total)
    }
}
