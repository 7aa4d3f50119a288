//! The config of prediction demons (`[[predictions]]`), learned potentials
//! (`[learned_potentials.NAME]`) and the states their predictions are
//! recorded at (`prediction_states`): see [`crate::gvf`] for what they
//! compute.
//!
//! ```toml
//! # The discounted return of the behaviour policy, learned off-line from
//! # the stream by GTD(λ) (ρ = 1: on-policy), and the same for the greedy
//! # policy of demon `base` (off-policy: ρ = π/μ on every step).
//! [[predictions]]
//! name = "return_behaviour"
//! cumulant = "reward"            # or { observation = "position" },
//!                                # { potential = "height" }, { constant = 1.0 }
//! gamma = 0.99
//! target = "behaviour"           # or "uniform", or { greedy = "base" } (a demon or an ensemble)
//! learner = { type = "gtd_lambda", alpha = 0.1, beta = 0.0001, lambda = 0.9 }
//!
//! [[predictions]]
//! name = "steps_to_top"
//! cumulant = { constant = 1.0 }
//! gamma = 1.0
//! termination = { dimension = "position", at_least = 0.3 }   # γ(s) = 0 from there on
//! target = { greedy = "base" }
//! learner = { type = "tdc", alpha = 0.1, beta = 0.0001 }     # TDC = GTD(0)
//!
//! # Potentials that are another demon's current estimate.
//! [learned_potentials.v_behaviour]
//! prediction = "return_behaviour"
//! [learned_potentials.v_base]
//! value = "base"                 # max_a Q_base(s, a)
//!
//! # Where predictions.csv records every prediction at every evaluation
//! # (state 0 is always the run's start state; these are 1, 2, ...).
//! prediction_states = [[-0.5, 0.0], [0.3, 0.0]]
//! ```

use crate::error::Diagnostics;
use crate::learner::StepSizes;
use crate::space::ObservationSpace;
use serde::{Deserialize, Serialize};

/// One prediction demon (`[[predictions]]`): a general value function
/// learned off-policy from the behaviour stream (see
/// [`crate::gvf::PredictionDemon`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PredictionConfig {
    /// Unique name among the predictions (a column value of
    /// `predictions.csv`).
    pub name: String,
    /// What it accumulates.
    pub cumulant: CumulantConfig,
    /// The constant continuation γ ∈ [0, 1] (1 only with a termination, or
    /// in a task whose episodes end).
    pub gamma: f64,
    /// Where it terminates besides the episode's end (default: nowhere).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub termination: Option<TerminationConfig>,
    /// The policy it predicts for.
    pub target: TargetConfig,
    /// Its learner.
    pub learner: PredictionLearnerConfig,
}

/// A prediction demon's cumulant `C_{t+1}`, read on arrival at `s_{t+1}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum CumulantConfig {
    /// `"reward"`: the task's unshaped reward.
    Reward,
    /// `{ observation = "NAME" }`: that observation dimension of `s_{t+1}`.
    Observation(String),
    /// `{ potential = "NAME" }`: the value at `s_{t+1}` of a
    /// `[potentials.NAME]` or `[learned_potentials.NAME]` entry.
    Potential(String),
    /// `{ constant = C }`: a constant (1 predicts the discounted time to
    /// termination).
    Constant(f64),
}

/// A state-dependent termination: `γ(s) = 0` where observation dimension
/// `dimension` is at least `at_least`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TerminationConfig {
    /// The observation dimension's name.
    pub dimension: String,
    /// Terminates where `obs[dimension] ≥ at_least`.
    pub at_least: f64,
}

/// The target policy of a prediction demon.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum TargetConfig {
    /// `"uniform"`: every action with probability `1/n`.
    Uniform,
    /// `"behaviour"`: the behaviour policy (`ρ = 1`, on-policy).
    Behaviour,
    /// `{ greedy = "NAME" }`: greedy w.r.t. the demon or ensemble `NAME` as
    /// it is at each step (ties split uniformly).
    Greedy(String),
}

/// The learner of a prediction demon: GTD(λ), or TDC (GTD(0)).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum PredictionLearnerConfig {
    /// GTD(λ) (Maei 2011) with ρ on the trace:
    /// [`GtdLambda`](crate::learner::prediction::GtdLambda).
    GtdLambda {
        /// Step size α of θ (> 0).
        alpha: f64,
        /// Step size β of w (≥ 0).
        beta: f64,
        /// Trace decay λ ∈ [0, 1].
        lambda: f64,
        /// How α and β relate to the per-weight step (default
        /// `"per_active_feature"`: divided by the number of active
        /// features, as for the control learners).
        #[serde(default)]
        step_sizes: StepSizes,
    },
    /// TDC (Sutton et al. 2009), which is GTD(λ) with λ = 0.
    Tdc {
        /// Step size α of θ (> 0).
        alpha: f64,
        /// Step size β of w (≥ 0).
        beta: f64,
        /// As for `gtd_lambda` (default `"per_active_feature"`).
        #[serde(default)]
        step_sizes: StepSizes,
    },
}

impl PredictionLearnerConfig {
    /// `(α, β, λ, step_sizes)` as configured.
    pub fn parameters(&self) -> (f64, f64, f64, StepSizes) {
        match *self {
            Self::GtdLambda {
                alpha,
                beta,
                lambda,
                step_sizes,
            } => (alpha, beta, lambda, step_sizes),
            Self::Tdc {
                alpha,
                beta,
                step_sizes,
            } => (alpha, beta, 0.0, step_sizes),
        }
    }
}

/// A learned potential (`[learned_potentials.NAME]`): `Φ(s)` is the current
/// estimate of another demon (see [`crate::gvf::LearnedPotential`]), and
/// shaping with it follows the dynamic rule of [`crate::gvf`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum LearnedPotentialConfig {
    /// `prediction = "NAME"`: the current prediction of that
    /// `[[predictions]]` entry.
    Prediction(String),
    /// `value = "NAME"`: the current `max_a Q(s, a)` of that demon.
    Value(String),
}

/// What is a known observation dimension: its index, or a reported problem.
fn dimension(space: &ObservationSpace, name: &str, field: &str, diag: &mut Diagnostics) -> usize {
    match space.index_of(name) {
        Some(i) => i,
        None => {
            diag.push(
                field,
                format!(
                    "unknown observation dimension `{name}` (the environment's: {})",
                    space.names()
                ),
            );
            0
        }
    }
}

/// The names used by the checks: hand-made potentials, learned ones,
/// demons and ensembles.
pub(crate) struct Known<'a> {
    pub potentials: Vec<&'a str>,
    pub learned: Vec<&'a str>,
    pub demons: Vec<&'a str>,
    pub ensembles: Vec<&'a str>,
}

fn listing(names: &[&str]) -> String {
    if names.is_empty() {
        "none".into()
    } else {
        names
            .iter()
            .map(|n| format!("`{n}`"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// Checks every `[[predictions]]` entry, every `[learned_potentials]`
/// entry and `prediction_states`, reporting each problem with its field
/// path and what is allowed.
pub(crate) fn validate(
    predictions: &[PredictionConfig],
    learned: &std::collections::BTreeMap<String, LearnedPotentialConfig>,
    states: &[Vec<f64>],
    space: &ObservationSpace,
    known: &Known<'_>,
    diag: &mut Diagnostics,
) {
    let names: Vec<&str> = predictions.iter().map(|p| p.name.as_str()).collect();
    for (i, p) in predictions.iter().enumerate() {
        diag.scoped(&format!("predictions[{i}]"), |d| {
            if let Some(why) = crate::results::name_problem(&p.name, false) {
                d.push(
                    "name",
                    format!("`{}` is not allowed: {why}", p.name.escape_debug()),
                );
            }
            if names[..i].contains(&p.name.as_str()) {
                d.push(
                    "name",
                    format!(
                        "the prediction name `{}` is used twice; names must be unique",
                        p.name
                    ),
                );
            }
            match &p.cumulant {
                CumulantConfig::Reward => {}
                CumulantConfig::Observation(n) => {
                    dimension(space, n, "cumulant.observation", d);
                }
                CumulantConfig::Potential(n) => {
                    if !known.potentials.contains(&n.as_str())
                        && !known.learned.contains(&n.as_str())
                    {
                        d.push(
                            "cumulant.potential",
                            format!(
                                "unknown potential `{n}` (potentials: {}; learned potentials: {})",
                                listing(&known.potentials),
                                listing(&known.learned)
                            ),
                        );
                    }
                }
                CumulantConfig::Constant(c) => d.finite("cumulant.constant", *c),
            }
            d.in_range("gamma", p.gamma, 0.0, 1.0);
            if let Some(t) = &p.termination {
                dimension(space, &t.dimension, "termination.dimension", d);
                d.finite("termination.at_least", t.at_least);
            }
            if let TargetConfig::Greedy(n) = &p.target {
                if !known.demons.contains(&n.as_str()) && !known.ensembles.contains(&n.as_str()) {
                    d.push(
                        "target.greedy",
                        format!(
                            "`{n}` names no demon or ensemble (demons: {}; ensembles: {})",
                            listing(&known.demons),
                            listing(&known.ensembles)
                        ),
                    );
                }
            }
            let (alpha, beta, lambda, _) = p.learner.parameters();
            d.positive("learner.alpha", alpha);
            if !(beta.is_finite() && beta >= 0.0) {
                d.push(
                    "learner.beta",
                    format!("{beta} is not allowed: must be a finite number >= 0"),
                );
            }
            d.in_range("learner.lambda", lambda, 0.0, 1.0);
        });
    }
    for (name, l) in learned {
        diag.scoped("learned_potentials", |d| {
            if known.potentials.contains(&name.as_str()) {
                d.push(
                    name,
                    format!(
                        "`{name}` is also the name of a [potentials.{name}] entry; names must be unique across potentials and learned potentials"
                    ),
                );
            }
            match l {
                LearnedPotentialConfig::Prediction(p) => {
                    if !names.contains(&p.as_str()) {
                        d.push(
                            &format!("{name}.prediction"),
                            format!("unknown prediction `{p}` (predictions: {})", listing(&names)),
                        );
                    }
                }
                LearnedPotentialConfig::Value(v) => {
                    if !known.demons.contains(&v.as_str()) {
                        d.push(
                            &format!("{name}.value"),
                            format!("`{v}` names no demon (demons: {})", listing(&known.demons)),
                        );
                    }
                }
            }
        });
    }
    if !states.is_empty() && predictions.is_empty() {
        diag.push(
            "prediction_states",
            "is given but there are no [[predictions]]: add one, or remove prediction_states",
        );
    }
    for (k, s) in states.iter().enumerate() {
        let field = format!("prediction_states[{k}]");
        if s.len() != space.len() {
            diag.push(
                &field,
                format!(
                    "has {} values; an observation of this environment has {} ({})",
                    s.len(),
                    space.len(),
                    space.names()
                ),
            );
        }
        for (j, &v) in s.iter().enumerate() {
            diag.finite(&format!("{field}[{j}]"), v);
        }
    }
}
