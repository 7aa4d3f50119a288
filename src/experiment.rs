//! Running experiments: independent runs, evaluation, parallelism, results.
//!
//! A run learns for `protocol.episodes` episodes from the behaviour policy's
//! stream; after every `evaluate_every` episodes it evaluates each demon's
//! greedy policy and each ensemble once from the start state, without
//! learning, on a separate copy of the environment and with a random stream
//! of its own per policy, keyed by the policy's name: evaluating more
//! policies changes neither what the demons learn nor how any other policy
//! is evaluated, so a demon or ensemble gives the same numbers alone or in a
//! larger Horde.
//! A policy's *return* is the sum of the task's unshaped rewards.
//!
//! Runs are independent and seeded from `(seed, run index)`: results do not
//! depend on the number of threads or on which thread ran which run.

use crate::config::{
    glob_match, CumulantConfig, DemonEntry, ExperimentConfig, LearnedPotentialConfig, OnDivergence,
    TargetConfig,
};
use crate::env::Environment;
use crate::error::{Diagnostics, HordeError, Result};
use crate::features::FeatureMap;
use crate::gvf::{Cumulant, LearnedPotential, PredictionDemon, TargetPolicy, Termination};
use crate::horde::{Demon, Ensemble, Horde, PolicyRef};
use crate::learner::prediction::GtdLambda;
use crate::learner::LearnerSpec;
use crate::potential::Potential;
use crate::rng::{mix64, run_rng, run_seed, Pcg64, Stream};
use crate::space::ObservationSpace;
use rand::Rng;
use rand::SeedableRng;
use std::collections::{BTreeMap, BTreeSet};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;

/// The fewest demons (of learner groups that may be split,
/// [`LearnerSpec::splits_demons`]) per Horde thread for which
/// [`HordeThreads::Auto`] uses another thread: below it a step is too short
/// for the hand-over between threads to pay (measured, docs/performance.md:
/// one Horde of GQ(λ) demons on the Mountain Car features).
pub const AUTO_DEMONS_PER_HORDE_THREAD: usize = 256;

/// How many threads each Horde updates its demons on (`horde run
/// --horde-threads`). Results never depend on it (see [`crate::horde`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum HordeThreads {
    /// As many as the thread budget leaves after one thread per run in
    /// flight, but only one per [`AUTO_DEMONS_PER_HORDE_THREAD`] demons:
    /// a small Horde stays on one thread.
    #[default]
    Auto,
    /// This many (at least 1; at most the thread budget).
    Fixed(usize),
}

/// A `--horde-threads` value that is neither `auto` nor a positive integer.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("horde threads: `{0}` is not allowed; allowed values are `auto` or a whole number of threads >= 1")]
pub struct HordeThreadsError(pub String);

impl std::str::FromStr for HordeThreads {
    type Err = HordeThreadsError;

    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        let t = s.trim();
        if t.eq_ignore_ascii_case("auto") {
            return Ok(Self::Auto);
        }
        match t.parse::<usize>() {
            Ok(n) if n >= 1 => Ok(Self::Fixed(n)),
            _ => Err(HordeThreadsError(s.to_string())),
        }
    }
}

impl std::fmt::Display for HordeThreads {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Auto => f.write_str("auto"),
            Self::Fixed(n) => write!(f, "{n}"),
        }
    }
}

/// How a thread budget is shared between runs and Horde threads
/// ([`Experiment::parallelism`]): `runs × horde_threads ≤ budget`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Parallelism {
    /// Runs in flight at once (worker threads, each with its Horde).
    pub runs: usize,
    /// Threads each Horde updates its demons on.
    pub horde_threads: usize,
}

/// What [`Experiment::evaluate_traced`] calls after every step: `(step,
/// action, outcome, observation)`, and once before the first step with
/// `(0, None, None, start observation)`.
pub type StepObserver<'a> =
    dyn FnMut(usize, Option<usize>, Option<&crate::env::StepOutcome>, &[f64]) + 'a;

/// Whether a policy is a demon's greedy policy or an ensemble's vote.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PolicyKind {
    /// A demon's greedy policy.
    Demon,
    /// An ensemble's vote.
    Ensemble,
}

/// One evaluation of one policy in one run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Evaluation {
    /// Learning episodes completed before the evaluation.
    pub episode: usize,
    /// Index into [`Experiment::policies`].
    pub policy: usize,
    /// Sum of unshaped rewards of the evaluation episode.
    pub ret: f64,
    /// Steps of the evaluation episode.
    pub steps: usize,
    /// The policy is (or contains) a demon marked as diverged.
    pub diverged: bool,
}

/// A demon marked as diverged (with `health.on_divergence = "mark"`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Divergence {
    /// Demon index.
    pub demon: usize,
    /// Learning episode in which it was detected.
    pub episode: usize,
    /// Steps of that episode completed when it was detected (detection
    /// happens right after a step whose shaped reward was non-finite, else
    /// at the scan before the next evaluation or at the end of the run).
    pub step: usize,
    /// The offending weight.
    pub value: f64,
}

/// Everything one run produced.
#[derive(Clone, Debug, PartialEq)]
pub struct RunResult {
    /// The run index.
    pub run: usize,
    /// Every evaluation, ordered by episode then policy.
    pub evaluations: Vec<Evaluation>,
    /// Learning transitions processed (environment steps while learning).
    pub learning_steps: u64,
    /// Demons marked as diverged during the run.
    pub divergences: Vec<Divergence>,
    /// The learning diagnostics (`[output] diagnostics = true`), ordered by
    /// episode then demon; empty when off.
    pub diagnostics: Vec<DiagnosticRow>,
    /// Every prediction demon's prediction at every prediction state at
    /// every evaluation, ordered by episode, prediction, then state; empty
    /// without `[[predictions]]`.
    pub predictions: Vec<PredictionRow>,
}

/// One prediction demon's prediction at one state at one evaluation (a row
/// of `predictions.csv`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PredictionRow {
    /// The evaluation's episode (learning episodes done).
    pub episode: usize,
    /// The prediction demon (index into [`Experiment::predictions`]).
    pub prediction: usize,
    /// The state: 0 the run's start state, `k ≥ 1` entry `k − 1` of
    /// `prediction_states` (see [`Experiment::prediction_states`]).
    pub state: usize,
    /// The prediction `θᵀφ(s)`.
    pub value: f64,
}

/// One demon's learning diagnostics at one evaluation (`[output]
/// diagnostics`; see [`Horde::enable_diagnostics`]).
#[derive(Clone, Debug, PartialEq)]
pub struct DiagnosticRow {
    /// The evaluation's episode (learning episodes done).
    pub episode: usize,
    /// The demon (index into [`Experiment::demons`]).
    pub demon: usize,
    /// Mean `|δ|` over the learning transitions since the previous
    /// evaluation; `None` when there were none (the evaluation before
    /// learning).
    pub mean_abs_td_error: Option<f64>,
    /// Those transitions' number.
    pub td_steps: u64,
    /// `‖θ‖`, the Euclidean norm of the demon's primary weights (NaN if its
    /// learner exposes none).
    pub theta_norm: f64,
}

/// The evaluation stream of the policy called `name` in run `run` of an
/// experiment seeded with `seed`, as the runner starts it: each policy's
/// evaluations draw from their own stream (its start states and tie
/// breaks), one evaluation episode after the other.
pub fn evaluation_rng(seed: u64, run: usize, name: &str) -> Pcg64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in name.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    Pcg64::seed_from_u64(mix64(run_seed(seed, run as u64, Stream::Evaluation) ^ h))
}

/// How [`Experiment::run_inner`] ended.
enum Inner {
    Finished(RunResult),
    Stopped {
        horde: Box<Horde>,
        episode: usize,
        step: usize,
    },
}

/// What a replay found: the first unhealthy demon (if any) and where the
/// replay stopped (episode, step within it).
type Probe = (Option<(usize, f64)>, usize, usize);

/// Why [`Experiment::run_inner`] halted.
enum Halt {
    Error(HordeError),
    /// A health scan failed after learning step `bad`; the last passed scan
    /// was after step `clean`.
    Diverged {
        clean: u64,
        bad: u64,
    },
}

impl<E: Into<HordeError>> From<E> for Halt {
    fn from(e: E) -> Self {
        Halt::Error(e.into())
    }
}

/// A validated, runnable experiment (see [`Experiment::from_config`]).
#[derive(Debug)]
pub struct Experiment {
    config: ExperimentConfig,
    space: ObservationSpace,
    num_actions: usize,
    /// The feature map bound to `space` (each run clones it).
    features: Box<dyn FeatureMap>,
    /// The learners by name; each run builds a runtime of each.
    learners: Vec<(String, Box<dyn LearnerSpec>)>,
    demons: Vec<Demon>,
    potentials: Vec<Box<dyn Potential>>,
    ensembles: Vec<Ensemble>,
    policies: Vec<(String, PolicyKind)>,
    /// Threads per Horde in [`Self::run_many_with`].
    horde_threads: HordeThreads,
    /// The prediction demons, with zero weights (each run clones them).
    predictions: Vec<PredictionDemon>,
    /// The learned potentials, in the potential slots after `potentials`.
    learned: Vec<LearnedPotential>,
}

/// The key of the random stream that draws a run's prediction start state
/// (a control character: no policy name can hold one, so it is no
/// policy's evaluation stream).
const PREDICTION_START_STREAM: &str = "\u{0}prediction start state";

impl Experiment {
    /// Validates every value and cross-reference of `config` (all problems
    /// together, each with its field path and the allowed values), binds
    /// the feature map and the potentials to the environment's observation
    /// space and builds the runnable experiment. `origin` names the source
    /// in errors.
    pub fn from_config(config: ExperimentConfig, origin: &str) -> Result<Self> {
        let cfg = &config;
        let mut diag = Diagnostics::new();
        diag.scoped("environment", |d| cfg.environment.validate(d));
        let space = cfg.environment.observation_space();
        let num_actions = cfg.environment.num_actions();
        if num_actions == 0 {
            diag.push(
                "environment",
                "the environment reports 0 actions; at least 1 is needed",
            );
        }
        let features = diag.scoped("features", |d| cfg.features.build(&space, d));
        let groups = cfg.learner_groups(&mut diag);
        for (k, g) in groups.iter().enumerate() {
            let section = match (&cfg.learner, k < cfg.learners.len()) {
                (Some(_), _) => "learner".to_string(),
                (None, true) => format!("learners[{k}]"),
                (None, false) => format!("learner_grid (learner `{}`)", g.name),
            };
            diag.scoped(&section, |d| g.spec.validate(d));
        }
        diag.scoped("behaviour", |d| cfg.behaviour.validate(num_actions, d));
        let mut bound: BTreeMap<String, Box<dyn Potential>> = BTreeMap::new();
        for (name, p) in &cfg.potentials {
            if let Some(b) = diag.scoped("potentials", |d| d.scoped(name, |d| p.bind(&space, d))) {
                bound.insert(name.clone(), b);
            }
        }
        let potential_names: Vec<String> = cfg
            .potentials
            .keys()
            .chain(cfg.learned_potentials.keys())
            .cloned()
            .collect();
        let known_potentials = if potential_names.is_empty() {
            "none are defined: add a [potentials.NAME] section".to_string()
        } else {
            format!(
                "defined potentials: {}",
                potential_names
                    .iter()
                    .map(|n| format!("`{n}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        };
        crate::results::check_policy_names(cfg, &mut diag);
        for (i, d) in cfg.demons.iter().enumerate() {
            let field = format!("demons[{i}]");
            if let Some(p) = &d.potential {
                if !cfg.potentials.contains_key(p) && !cfg.learned_potentials.contains_key(p) {
                    diag.push(
                        &format!("{field}.potential"),
                        format!("unknown potential `{p}` ({known_potentials})"),
                    );
                }
            }
            diag.finite(&format!("{field}.scale"), d.scale);
        }
        for (i, g) in cfg.demon_grid.iter().enumerate() {
            let field = format!("demon_grid[{i}]");
            if g.potentials.is_empty() {
                diag.push(
                    &format!("{field}.potentials"),
                    "is empty: list at least one potential",
                );
            }
            if g.scales.is_empty() {
                diag.push(
                    &format!("{field}.scales"),
                    "is empty: list at least one scale",
                );
            }
            for (j, p) in g.potentials.iter().enumerate() {
                if !cfg.potentials.contains_key(p) && !cfg.learned_potentials.contains_key(p) {
                    diag.push(
                        &format!("{field}.potentials[{j}]"),
                        format!("unknown potential `{p}` ({known_potentials})"),
                    );
                }
            }
            for (j, &c) in g.scales.iter().enumerate() {
                diag.finite(&format!("{field}.scales[{j}]"), c);
            }
        }
        let demons = cfg.demon_list(&groups, &mut diag);
        if demons.is_empty() {
            diag.push(
                "demons",
                "no demons: add a [[demons]] entry or a [[demon_grid]]",
            );
        }
        let mut seen = BTreeSet::new();
        for DemonEntry { name, .. } in &demons {
            if !seen.insert(name.clone()) {
                diag.push(
                    "demons",
                    format!("the demon name `{name}` is used twice; names must be unique"),
                );
            }
        }
        let mut members = Vec::with_capacity(cfg.ensembles.len());
        for (i, e) in cfg.ensembles.iter().enumerate() {
            let field = format!("ensembles[{i}]");
            if !seen.insert(e.name.clone()) {
                diag.push(
                    &format!("{field}.name"),
                    format!(
                        "`{}` is already the name of a demon or ensemble; names must be unique",
                        e.name
                    ),
                );
            }
            let mut idx: Vec<usize> = Vec::new();
            for (j, pat) in e.demons.iter().enumerate() {
                let matched: Vec<usize> = demons
                    .iter()
                    .enumerate()
                    .filter(|(_, d)| glob_match(pat, &d.name))
                    .map(|(k, _)| k)
                    .collect();
                if matched.is_empty() {
                    diag.push(
                        &format!("{field}.demons[{j}]"),
                        format!(
                            "`{pat}` names no demon (demons: {})",
                            demons
                                .iter()
                                .map(|d| format!("`{}`", d.name))
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    );
                }
                for k in matched {
                    if !idx.contains(&k) {
                        idx.push(k);
                    }
                }
            }
            let min = e.voting.min_demons();
            if idx.len() < min {
                diag.push(
                    &format!("{field}.demons"),
                    format!(
                        "selects {} demon(s); this voting rule needs at least {min}",
                        idx.len()
                    ),
                );
            }
            diag.scoped(&format!("{field}.voting"), |d| e.voting.validate(d));
            members.push(idx);
        }
        crate::config::validate_predictions(
            &cfg.predictions,
            &cfg.learned_potentials,
            &cfg.prediction_states,
            &space,
            &crate::config::Known {
                potentials: cfg.potentials.keys().map(String::as_str).collect(),
                learned: cfg.learned_potentials.keys().map(String::as_str).collect(),
                demons: demons.iter().map(|d| d.name.as_str()).collect(),
                ensembles: cfg.ensembles.iter().map(|e| e.name.as_str()).collect(),
            },
            &mut diag,
        );
        let p = &cfg.protocol;
        diag.scoped("protocol", |d| {
            d.at_least("runs", p.runs, 1);
            d.at_least("episodes", p.episodes, 1);
            d.at_least("max_steps", p.max_steps, 1);
            d.at_least("evaluate_every", p.evaluate_every, 1);
            if p.evaluate_every > p.episodes && p.episodes >= 1 {
                d.push(
                    "evaluate_every",
                    format!(
                        "{} is larger than episodes = {}: no evaluation would happen; use 1..={}",
                        p.evaluate_every, p.episodes, p.episodes
                    ),
                );
            }
        });
        diag.scoped("health", |d| {
            d.positive("weight_bound", cfg.health.weight_bound)
        });
        diag.scoped("output", |d| {
            if let crate::config::WeightsOutput::Every { every } = cfg.output.weights {
                d.at_least("weights.every", every, 1);
            }
            if cfg.output.diagnostics && cfg.output.checkpoint_every.is_some() {
                d.push(
                    "diagnostics",
                    "not with checkpoint_every: a run resumed from a checkpoint would lose the TD errors summed before it; turn one of them off",
                );
            }
            if let Some(n) = cfg.output.checkpoint_every {
                d.at_least("checkpoint_every", n, 1);
                if !cfg.predictions.is_empty() {
                    d.push(
                        "checkpoint_every",
                        "not with [[predictions]]: a checkpoint does not hold the prediction demons' weights and traces, so a resumed run would not be the same run; remove checkpoint_every or the predictions",
                    );
                }
                for g in &groups {
                    if !g.spec.can_checkpoint() {
                        d.push(
                            "checkpoint_every",
                            format!(
                                "learner `{}` cannot checkpoint (its runtime does not save and restore its state: LearnerSpec::can_checkpoint is false); remove checkpoint_every or use a learner that can (gq_lambda, tdc, q_lambda)",
                                g.name
                            ),
                        );
                    }
                }
            }
        });
        diag.into_result(origin)?;
        let Some(features) = features else {
            return Err(HordeError::Results(
                "internal: the feature map reported no problem but did not build".into(),
            ));
        };
        let learners = groups.into_iter().map(|g| (g.name, g.spec)).collect();
        Self::assemble(
            config,
            space,
            num_actions,
            features,
            bound,
            learners,
            demons,
            members,
        )
    }

    /// The experiment from validated parts: only the potentials some demon
    /// uses are kept (and evaluated per step).
    #[allow(clippy::too_many_arguments)]
    fn assemble(
        config: ExperimentConfig,
        space: ObservationSpace,
        num_actions: usize,
        features: Box<dyn FeatureMap>,
        mut bound: BTreeMap<String, Box<dyn Potential>>,
        learners: Vec<(String, Box<dyn LearnerSpec>)>,
        demon_list: Vec<DemonEntry>,
        members: Vec<Vec<usize>>,
    ) -> Result<Self> {
        // The hand-made potentials some demon or cumulant uses, in order of
        // first use (demons first), then every learned potential.
        let learned_names: Vec<String> = config.learned_potentials.keys().cloned().collect();
        let mut used: Vec<String> = Vec::new();
        let cumulant_potentials = config.predictions.iter().filter_map(|p| match &p.cumulant {
            CumulantConfig::Potential(n) => Some(n),
            _ => None,
        });
        for p in demon_list
            .iter()
            .filter_map(|d| d.potential.as_ref())
            .chain(cumulant_potentials)
        {
            if !learned_names.contains(p) && !used.contains(p) {
                used.push(p.clone());
            }
        }
        let slot = |p: &str| -> Option<usize> {
            used.iter().position(|u| u == p).or_else(|| {
                learned_names
                    .iter()
                    .position(|u| u == p)
                    .map(|j| used.len() + j)
            })
        };
        let mut demons = Vec::with_capacity(demon_list.len());
        for DemonEntry {
            name,
            potential,
            scale,
            learner,
        } in demon_list
        {
            let potential = match potential {
                None => None,
                Some(p) => Some(slot(&p).ok_or_else(|| {
                    HordeError::Results(format!("internal: potential `{p}` has no slot"))
                })?),
            };
            demons.push(Demon {
                name,
                potential,
                scale,
                learner,
            });
        }
        let mut potentials = Vec::with_capacity(used.len());
        for name in &used {
            match bound.remove(name) {
                Some(p) => potentials.push(p),
                None => {
                    return Err(HordeError::Results(format!(
                        "internal: potential `{name}` vanished after validation"
                    )))
                }
            }
        }
        let ensembles: Vec<Ensemble> = config
            .ensembles
            .iter()
            .zip(members)
            .map(|(e, m)| Ensemble {
                name: e.name.clone(),
                members: m,
                rule: e.voting.clone(),
            })
            .collect();
        let demon_index = |n: &str| demons.iter().position(|d| d.name == n);
        let internal = |what: &str, n: &str| {
            HordeError::Results(format!("internal: {what} `{n}` vanished after validation"))
        };
        let (nf, nk) = (features.num_features(), features.num_active());
        let mut predictions = Vec::with_capacity(config.predictions.len());
        for p in &config.predictions {
            let dim = |n: &str| space.index_of(n).ok_or_else(|| internal("dimension", n));
            let cumulant = match &p.cumulant {
                CumulantConfig::Reward => Cumulant::Reward,
                CumulantConfig::Observation(n) => Cumulant::Observation(dim(n)?),
                CumulantConfig::Potential(n) => {
                    Cumulant::Potential(slot(n).ok_or_else(|| internal("potential", n))?)
                }
                CumulantConfig::Constant(c) => Cumulant::Constant(*c),
            };
            let termination = match &p.termination {
                None => None,
                Some(t) => Some(Termination {
                    dimension: dim(&t.dimension)?,
                    at_least: t.at_least,
                }),
            };
            let target = match &p.target {
                TargetConfig::Uniform => TargetPolicy::Uniform,
                TargetConfig::Behaviour => TargetPolicy::Behaviour,
                TargetConfig::Greedy(n) => match demon_index(n) {
                    Some(d) => TargetPolicy::Greedy(PolicyRef::Demon(d)),
                    None => match ensembles.iter().position(|e| e.name == *n) {
                        Some(e) => TargetPolicy::Greedy(PolicyRef::Ensemble(e)),
                        None => return Err(internal("policy", n)),
                    },
                },
            };
            let (alpha, beta, lambda, steps) = p.learner.parameters();
            predictions.push(PredictionDemon {
                name: p.name.clone(),
                cumulant,
                gamma: p.gamma,
                termination,
                target,
                learner: GtdLambda::new(
                    nf,
                    steps.per_weight(alpha, nk),
                    steps.per_weight(beta, nk),
                    lambda,
                ),
                drop_rho: false,
            });
        }
        let mut learned = Vec::with_capacity(learned_names.len());
        for l in config.learned_potentials.values() {
            learned.push(match l {
                LearnedPotentialConfig::Prediction(n) => LearnedPotential::Prediction(
                    config
                        .predictions
                        .iter()
                        .position(|p| p.name == *n)
                        .ok_or_else(|| internal("prediction", n))?,
                ),
                LearnedPotentialConfig::Value(n) => {
                    LearnedPotential::Value(demon_index(n).ok_or_else(|| internal("demon", n))?)
                }
            });
        }
        let mut policies: Vec<(String, PolicyKind)> = demons
            .iter()
            .map(|d| (d.name.clone(), PolicyKind::Demon))
            .collect();
        policies.extend(
            ensembles
                .iter()
                .map(|e| (e.name.clone(), PolicyKind::Ensemble)),
        );
        Ok(Self {
            config,
            space,
            num_actions,
            features,
            learners,
            demons,
            potentials,
            ensembles,
            policies,
            horde_threads: HordeThreads::Auto,
            predictions,
            learned,
        })
    }

    /// Sets how many threads each Horde of [`Self::run_many_with`] updates
    /// its demons on (default [`HordeThreads::Auto`]); results do not change.
    pub fn set_horde_threads(&mut self, horde_threads: HordeThreads) {
        self.horde_threads = horde_threads;
    }

    /// The setting of [`Self::set_horde_threads`].
    pub fn horde_threads(&self) -> HordeThreads {
        self.horde_threads
    }

    /// How `threads` threads are shared for `runs` runs, so that
    /// `runs in flight × Horde threads ≤ threads` (never oversubscribed):
    /// with [`HordeThreads::Fixed`]`(h)`, `h` (at most `threads`) threads
    /// per Horde and `threads / h` runs at once; with
    /// [`HordeThreads::Auto`], first one thread per run (at most `runs`),
    /// then the threads left over per run go to its Horde, at most one per
    /// [`AUTO_DEMONS_PER_HORDE_THREAD`] demons of splittable learner
    /// groups. Both are at most `runs` and at least 1.
    pub fn parallelism(&self, threads: usize, runs: usize) -> Parallelism {
        let threads = threads.max(1);
        let runs = runs.max(1);
        match self.horde_threads {
            HordeThreads::Fixed(h) => {
                let h = h.clamp(1, threads);
                Parallelism {
                    runs: (threads / h).clamp(1, runs),
                    horde_threads: h,
                }
            }
            HordeThreads::Auto => {
                let workers = threads.min(runs);
                let splittable: usize = self
                    .learners
                    .iter()
                    .enumerate()
                    .filter(|(_, (_, spec))| spec.splits_demons())
                    .map(|(k, _)| self.demons.iter().filter(|d| d.learner == k).count())
                    .sum();
                let useful = (splittable / AUTO_DEMONS_PER_HORDE_THREAD).max(1);
                Parallelism {
                    runs: workers,
                    horde_threads: (threads / workers).clamp(1, useful),
                }
            }
        }
    }

    /// The prediction demons (`[[predictions]]`) as each run starts them
    /// (zero weights), in config order.
    pub fn predictions(&self) -> &[PredictionDemon] {
        &self.predictions
    }

    /// Makes every prediction demon ignore the importance ratio (`ρ = 1`
    /// whatever the policies), as RLPark's prediction demon does: **biased**
    /// off-policy (it learns the behaviour's values, not the target's). For
    /// tests and for showing that bias only; no config can ask for it.
    pub fn drop_importance_ratios(&mut self) {
        for p in &mut self.predictions {
            p.drop_rho = true;
        }
    }

    /// The states at which predictions are recorded in run `run`: the run's
    /// start state (drawn once per run by the environment's `reset` from a
    /// stream of its own, so it changes nothing else; the start state
    /// itself for a task with a fixed start), then `prediction_states`.
    pub fn prediction_states(&self, run: usize) -> Vec<Vec<f64>> {
        let mut env = self.config.environment.clone();
        let mut rng = evaluation_rng(self.config.seed, run, PREDICTION_START_STREAM);
        let mut start = vec![0.0; self.space.len()];
        env.reset(&mut rng, &mut start);
        std::iter::once(start)
            .chain(self.config.prediction_states.iter().cloned())
            .collect()
    }

    /// The (validated, bound) configuration.
    pub fn config(&self) -> &ExperimentConfig {
        &self.config
    }

    /// The environment's observation space.
    pub fn observation_space(&self) -> &ObservationSpace {
        &self.space
    }

    /// The environment's number of actions.
    pub fn num_actions(&self) -> usize {
        self.num_actions
    }

    /// The feature map, bound to the observation space (a fresh copy per
    /// run).
    pub fn features(&self) -> &dyn FeatureMap {
        self.features.as_ref()
    }

    /// The learners, in order, by name: one for a single `[learner]`
    /// (named `learner`), else the `[[learners]]` then the grids'. A demon's
    /// [`Demon::learner`] indexes this list.
    pub fn learners(&self) -> &[(String, Box<dyn LearnerSpec>)] {
        &self.learners
    }

    /// The demons, in policy order.
    pub fn demons(&self) -> &[Demon] {
        &self.demons
    }

    /// The ensembles.
    pub fn ensembles(&self) -> &[Ensemble] {
        &self.ensembles
    }

    /// Every evaluated policy: the demons, then the ensembles.
    pub fn policies(&self) -> &[(String, PolicyKind)] {
        &self.policies
    }

    /// Index of the policy called `name`.
    pub fn policy_index(&self, name: &str) -> Option<usize> {
        self.policies.iter().position(|(n, _)| n == name)
    }

    /// The memory plan of this experiment on `threads` threads (shared
    /// between runs and Horde threads as [`Self::parallelism`] says) with `runs_to_do` runs still to perform and `runs_total` runs whose
    /// evaluations are kept for the summary (see [`crate::memory`]);
    /// computed from the specs, without building anything.
    pub fn memory_plan(
        &self,
        threads: usize,
        runs_to_do: usize,
        runs_total: usize,
    ) -> crate::memory::MemoryPlan {
        let nf = self.features.num_features();
        let na = self.features.num_active();
        let par = self.parallelism(threads, runs_to_do);
        let mut learners = Vec::with_capacity(self.learners.len());
        let mut per_horde = 0u64;
        for (k, (name, spec)) in self.learners.iter().enumerate() {
            let n = self.demons.iter().filter(|d| d.learner == k).count();
            if n == 0 {
                continue;
            }
            // split over the Horde's threads as the Horde splits it
            let chunks = if spec.splits_demons() {
                crate::horde::chunk_sizes(n, par.horde_threads)
            } else {
                vec![n]
            };
            let bytes = chunks.iter().fold(0u64, |sum, &c| {
                sum.saturating_add(spec.state_bytes(crate::learner::LearnerShape {
                    num_features: nf,
                    num_active: na,
                    num_actions: self.num_actions,
                    num_demons: c,
                }))
            });
            per_horde = per_horde.saturating_add(bytes);
            learners.push((name.clone(), bytes));
        }
        // The Horde's own: per demon its entry, name, place and two
        // rewards; per policy its evaluation stream; per ensemble member
        // two Q rows of scratch.
        let names: usize = self.policies.iter().map(|(n, _)| n.len()).sum();
        let members: usize = self.ensembles.iter().map(|e| e.members.len()).sum();
        let own = (self.demons.len() as u64)
            .saturating_mul((std::mem::size_of::<Demon>() + 2 * 8 + 16) as u64)
            .saturating_add(names as u64)
            .saturating_add(
                (self.policies.len() as u64).saturating_mul(std::mem::size_of::<Pcg64>() as u64),
            )
            .saturating_add(
                (members as u64 + 1)
                    .saturating_mul(self.num_actions as u64)
                    .saturating_mul(4 * 8),
            );
        // Per prediction demon: θ, w, e (f64), the list and flags of its
        // non-zero traces, per feature.
        let gvfs = (self.predictions.len() as u64).saturating_mul((nf as u64).saturating_mul(33));
        per_horde = per_horde.saturating_add(own).saturating_add(gvfs);
        let hordes = par.runs;
        let evaluations = (self.config.protocol.evaluation_episodes().len() as u64)
            .saturating_mul(self.policies.len() as u64)
            .saturating_mul(std::mem::size_of::<Evaluation>() as u64);
        let results = evaluations.saturating_mul(runs_total.max(1) as u64);
        crate::memory::MemoryPlan {
            learners,
            per_horde,
            hordes,
            results,
            total: per_horde
                .saturating_mul(hordes as u64)
                .saturating_add(results),
        }
    }

    /// A fresh Horde for one run (zero weights), on one thread.
    pub fn new_horde(&self) -> Horde {
        self.new_horde_threads(1)
    }

    /// A fresh Horde whose demons are updated on `threads` threads (see
    /// [`Horde::with_learners_threads`]). Same results.
    pub fn new_horde_threads(&self, threads: usize) -> Horde {
        let specs: Vec<&dyn LearnerSpec> = self.learners.iter().map(|(_, s)| s.as_ref()).collect();
        let horde = Horde::with_learners_threads(
            threads,
            self.features.clone(),
            &specs,
            self.potentials.clone(),
            self.demons.clone(),
            self.ensembles.clone(),
            self.config.shaping.terminal_potential,
            self.num_actions,
        );
        if self.predictions.is_empty() && self.learned.is_empty() {
            horde
        } else {
            horde.with_predictions(self.predictions.clone(), self.learned.clone())
        }
    }

    /// Performs run `run` (deterministic in `(seed, run)`).
    ///
    /// With `health.on_divergence = "stop"` a diverging demon ends the run
    /// with [`HordeError::Diverged`], naming the step at which its weights
    /// first failed the check: the weights are scanned before every
    /// evaluation and at the end of the run (and right after a non-finite
    /// shaped reward), and on a failed scan the step is found by bisection
    /// over deterministic replays of the run's learning (exact when the
    /// excursion persists, as divergence does).
    pub fn run(&self, run: usize) -> Result<RunResult> {
        self.run_with(run, None, None)
    }

    /// [`Self::run`], saving what the config's `[output]` section asks for
    /// into the results folder `out` (if given): the learned weights
    /// ([`crate::weights`]) and checkpoints ([`crate::checkpoint`]); with
    /// checkpoints on, a run that has one in `out` continues from it.
    /// Results are the same bit for bit with or without `out`. With
    /// `cancel`, the run is abandoned with [`HordeError::Cancelled`] at the
    /// first episode boundary after it is set; a run that finishes is
    /// identical to [`run`](Self::run)'s.
    pub fn run_with(
        &self,
        run: usize,
        out: Option<&std::path::Path>,
        cancel: Option<&AtomicBool>,
    ) -> Result<RunResult> {
        self.run_threads(run, out, cancel, 1)
    }

    /// [`Self::run_with`] with the Horde's demons updated on `threads`
    /// threads (see [`Self::new_horde_threads`]); the same results on any
    /// number.
    pub fn run_threads(
        &self,
        run: usize,
        out: Option<&std::path::Path>,
        cancel: Option<&AtomicBool>,
        threads: usize,
    ) -> Result<RunResult> {
        match self.run_inner(run, None, out, cancel, threads) {
            Ok(Inner::Finished(r)) => Ok(r),
            Ok(Inner::Stopped { .. }) => Err(HordeError::Results(
                "internal: a full run stopped early".into(),
            )),
            Err(Halt::Error(e)) => Err(e),
            Err(Halt::Diverged { clean, bad }) => Err(self.pinpoint(run, clean, bad)),
        }
    }

    /// Bisects `(clean, bad]` (learning steps of run `run`) for the first
    /// step after which a weight scan fails, and reports it.
    fn pinpoint(&self, run: usize, mut clean: u64, mut bad: u64) -> HordeError {
        let probe = |t: u64| -> std::result::Result<Probe, HordeError> {
            match self.run_inner(run, Some(t), None, None, 1) {
                Ok(Inner::Stopped {
                    horde,
                    episode,
                    step,
                }) => Ok((
                    self.scan(&horde, &vec![None; self.demons.len()]),
                    episode,
                    step,
                )),
                Ok(Inner::Finished(_)) => Err(HordeError::Results(format!(
                    "internal: replay of run {run} ended before step {t}"
                ))),
                Err(Halt::Error(e)) => Err(e),
                Err(Halt::Diverged { .. }) => Err(HordeError::Results(
                    "internal: a replay does not check health".into(),
                )),
            }
        };
        while bad - clean > 1 {
            let mid = clean + (bad - clean) / 2;
            match probe(mid) {
                Ok((Some(_), _, _)) => bad = mid,
                Ok((None, _, _)) => clean = mid,
                Err(e) => return e,
            }
        }
        match probe(bad) {
            Ok((Some((d, value)), episode, step)) => HordeError::Diverged {
                run,
                demon: self.demons[d].name.clone(),
                episode,
                step,
                total_steps: bad,
                value,
                bound: self.config.health.weight_bound,
            },
            Ok((None, _, _)) => HordeError::Results(format!(
                "internal: run {run} failed a health check at step {bad} but not when replayed; this is a determinism bug"
            )),
            Err(e) => e,
        }
    }

    /// First demon (not yet marked) with a non-finite weight or one beyond
    /// the bound: `(demon, offending value)`.
    fn scan(&self, horde: &Horde, marked: &[Option<usize>]) -> Option<(usize, f64)> {
        let skip: Vec<bool> = marked.iter().map(Option::is_some).collect();
        horde.find_unhealthy(self.config.health.weight_bound, &skip)
    }

    /// The run's learning and evaluation. With `until = Some(t)` it only
    /// learns (no evaluation, no health checks) and stops after `t` learning
    /// steps, returning the Horde: the replay used to pinpoint divergence.
    /// Learning never depends on evaluation (separate random streams and
    /// environment copies), so a replay reproduces the run's weights exactly.
    /// `cancel`, when set, stops the run at the next episode boundary with
    /// [`HordeError::Cancelled`].
    fn run_inner(
        &self,
        run: usize,
        until: Option<u64>,
        out: Option<&std::path::Path>,
        cancel: Option<&AtomicBool>,
        threads: usize,
    ) -> std::result::Result<Inner, Halt> {
        let seed = self.config.seed;
        let protocol = &self.config.protocol;
        let stop = self.config.health.on_divergence == OnDivergence::Stop;
        let replay = until.is_some();
        let mut env = self.config.environment.clone();
        let mut eval_env = self.config.environment.clone();
        let mut horde = self.new_horde_threads(threads);
        let diagnose = self.config.output.diagnostics && !replay;
        let mut diagnostics = Vec::new();
        let mut scratch = Vec::new();
        let predict = !self.predictions.is_empty() && !replay;
        let prediction_states = if predict {
            self.prediction_states(run)
        } else {
            Vec::new()
        };
        let mut predictions = Vec::new();
        if diagnose {
            horde.enable_diagnostics();
        }
        let behaviour = self.config.behaviour.as_ref();
        let mut beh_rng = run_rng(seed, run as u64, Stream::Behaviour);
        let mut env_rng = run_rng(seed, run as u64, Stream::Environment);
        // One evaluation stream per policy, keyed by its name: a policy's
        // evaluations do not depend on which other policies are evaluated.
        let mut eval_rngs: Vec<Pcg64> = self
            .policies
            .iter()
            .map(|(name, _)| evaluation_rng(seed, run, name))
            .collect();
        let dim = self.space.len();
        let mut obs = vec![0.0; dim];
        let mut next = vec![0.0; dim];
        let schedule = protocol.evaluation_episodes();
        let mut evaluations = Vec::with_capacity(schedule.len() * self.policies.len());
        let mut divergences = Vec::new();
        let mut marked: Vec<Option<usize>> = vec![None; self.demons.len()];
        let mut learning_steps = 0u64;
        let mut clean_at = 0u64;
        let na = self.num_actions;
        let mut sched = schedule.iter().peekable();
        let output = &self.config.output;
        let checkpoint_every = output.checkpoint_every.filter(|_| out.is_some() && !replay);
        let mut first_episode = 1;
        if let (Some(_), Some(dir)) = (checkpoint_every, out) {
            if let Some(state) = crate::checkpoint::load(dir, run)? {
                self.restore(&mut horde, &state)?;
                beh_rng = state.behaviour;
                env_rng = state.environment;
                eval_rngs = state.evaluation;
                marked = state.marked;
                evaluations = state.evaluations;
                divergences = state.divergences;
                learning_steps = state.learning_steps;
                clean_at = state.clean_at;
                first_episode = state.episode + 1;
                while sched.peek().is_some_and(|&&e| e <= state.episode) {
                    sched.next();
                }
            }
        }
        if first_episode == 1 && sched.peek() == Some(&&0) {
            sched.next();
            if !replay {
                self.evaluate_all(
                    &mut horde,
                    &mut eval_env,
                    &mut eval_rngs,
                    0,
                    &marked,
                    &mut evaluations,
                )?;
                if diagnose {
                    diagnostic_rows(&mut horde, 0, &mut scratch, &mut diagnostics);
                }
                if predict {
                    prediction_rows(&mut horde, 0, &prediction_states, &mut predictions)?;
                }
            }
        }
        for episode in first_episode..=protocol.episodes {
            if cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
                return Err(Halt::Error(HordeError::Cancelled));
            }
            env.reset(&mut env_rng, &mut obs);
            horde.begin_episode(&obs)?;
            let mut step = 0;
            // Scans the weights; in stop mode a failure halts the run for pinpointing.
            let mut check = |horde: &Horde,
                             step: usize,
                             total: u64,
                             clean_at: &mut u64,
                             marked: &mut Vec<Option<usize>>|
             -> std::result::Result<(), Halt> {
                if let Some((i, value)) =
                    horde.find_unhealthy_prediction(self.config.health.weight_bound)
                {
                    return Err(Halt::Error(HordeError::PredictionDiverged {
                        run,
                        prediction: horde.predictions()[i].name.clone(),
                        episode,
                        step,
                        value,
                        bound: self.config.health.weight_bound,
                    }));
                }
                while let Some((d, value)) = self.scan(horde, marked) {
                    if stop {
                        return Err(Halt::Diverged {
                            clean: *clean_at,
                            bad: total,
                        });
                    }
                    marked[d] = Some(episode);
                    divergences.push(Divergence {
                        demon: d,
                        episode,
                        step,
                        value,
                    });
                }
                *clean_at = total;
                Ok(())
            };
            while step < protocol.max_steps {
                let (a, p) = behaviour.act(&obs, na, &mut beh_rng);
                let out = env.step(a, &mut env_rng, &mut next)?;
                horde.learn(a, p, out.reward, &next, out.terminated)?;
                learning_steps += 1;
                step += 1;
                if until == Some(learning_steps) {
                    return Ok(Inner::Stopped {
                        horde: Box::new(horde),
                        episode,
                        step,
                    });
                }
                if !replay && !horde.last_rewards().iter().all(|r| r.is_finite()) {
                    check(&horde, step, learning_steps, &mut clean_at, &mut marked)?;
                }
                if out.terminated {
                    break;
                }
                std::mem::swap(&mut obs, &mut next);
            }
            let evaluate_now = sched.peek() == Some(&&episode);
            if !replay && (evaluate_now || episode == protocol.episodes) {
                check(&horde, step, learning_steps, &mut clean_at, &mut marked)?;
            }
            if let Some(dir) = out.filter(|_| !replay) {
                if output.weights.saves_at(episode, protocol.episodes) {
                    crate::weights::save_snapshot(
                        dir,
                        self,
                        &horde,
                        run,
                        episode,
                        learning_steps,
                        &eval_rngs,
                    )?;
                }
            }
            if evaluate_now {
                sched.next();
                if !replay {
                    self.evaluate_all(
                        &mut horde,
                        &mut eval_env,
                        &mut eval_rngs,
                        episode,
                        &marked,
                        &mut evaluations,
                    )?;
                    if diagnose {
                        diagnostic_rows(&mut horde, episode, &mut scratch, &mut diagnostics);
                    }
                    if predict {
                        prediction_rows(&mut horde, episode, &prediction_states, &mut predictions)?;
                    }
                }
            }
            if let (Some(n), Some(dir)) = (checkpoint_every, out) {
                if episode.is_multiple_of(n) && episode < protocol.episodes {
                    let state = crate::checkpoint::RunState {
                        run,
                        episode,
                        learning_steps,
                        clean_at,
                        behaviour: beh_rng.clone(),
                        environment: env_rng.clone(),
                        evaluation: eval_rngs.clone(),
                        marked: marked.clone(),
                        evaluations: evaluations.clone(),
                        divergences: divergences.clone(),
                        learners: self.save_learners(&horde)?,
                    };
                    crate::checkpoint::save(dir, &state)?;
                }
            }
        }
        Ok(Inner::Finished(RunResult {
            run,
            evaluations,
            learning_steps,
            divergences,
            diagnostics,
            predictions,
        }))
    }

    /// Every learner's state (between episodes), for a checkpoint.
    fn save_learners(&self, horde: &Horde) -> Result<Vec<crate::learner::LearnerState>> {
        horde.save_learner_states().ok_or_else(|| {
            HordeError::Results(
                "internal: a learner that can checkpoint did not save its state".into(),
            )
        })
    }

    /// Loads a checkpoint's learner states into a fresh Horde.
    fn restore(&self, horde: &mut Horde, state: &crate::checkpoint::RunState) -> Result<()> {
        if state.evaluation.len() != self.policies.len() || state.marked.len() != self.demons.len()
        {
            return Err(HordeError::Results(format!(
                "the checkpoint of run {} holds {} evaluation streams and {} demons, the experiment has {} policies and {} demons; delete it to start the run afresh",
                state.run,
                state.evaluation.len(),
                state.marked.len(),
                self.policies.len(),
                self.demons.len()
            )));
        }
        let n = horde.num_learner_groups();
        if state.learners.len() != n {
            return Err(HordeError::Results(format!(
                "the checkpoint of run {} holds {} learner states, the experiment has {n} learners; delete it to start the run afresh",
                state.run,
                state.learners.len()
            )));
        }
        for (k, s) in state.learners.iter().enumerate() {
            horde.load_learner_state(k, s).map_err(|why| {
                HordeError::Results(format!(
                    "the checkpoint of run {} does not fit learner {k}: {why}; delete it to start the run afresh",
                    state.run
                ))
            })?;
        }
        Ok(())
    }

    fn evaluate_all(
        &self,
        horde: &mut Horde,
        env: &mut Box<dyn Environment>,
        rngs: &mut [Pcg64],
        episode: usize,
        marked: &[Option<usize>],
        out: &mut Vec<Evaluation>,
    ) -> Result<()> {
        for (i, (_, kind)) in self.policies.iter().enumerate() {
            let (policy, diverged) = match kind {
                PolicyKind::Demon => (PolicyRef::Demon(i), marked[i].is_some()),
                PolicyKind::Ensemble => {
                    let e = i - self.demons.len();
                    let bad = self.ensembles[e]
                        .members
                        .iter()
                        .any(|&m| marked[m].is_some());
                    (PolicyRef::Ensemble(e), bad)
                }
            };
            let (ret, steps) = self.evaluate(horde, env.as_mut(), policy, &mut rngs[i])?;
            out.push(Evaluation {
                episode,
                policy: i,
                ret,
                steps,
                diverged,
            });
        }
        Ok(())
    }

    /// Runs `policy` once from the start state without learning, for at most
    /// `protocol.max_steps` steps; returns (sum of rewards, steps).
    pub fn evaluate(
        &self,
        horde: &mut Horde,
        env: &mut dyn Environment,
        policy: PolicyRef,
        rng: &mut dyn Rng,
    ) -> Result<(f64, usize)> {
        self.evaluate_traced(horde, env, policy, rng, &mut |_, _, _, _| {})
    }

    /// [`Self::evaluate`], calling `on_step(step, action, outcome,
    /// observation)` after every step and once before the first with
    /// `(0, None, None, start observation)`: the trajectory `horde rollout
    /// --from` prints. Draws exactly what [`Self::evaluate`] draws.
    pub fn evaluate_traced(
        &self,
        horde: &mut Horde,
        env: &mut dyn Environment,
        policy: PolicyRef,
        rng: &mut dyn Rng,
        on_step: &mut StepObserver<'_>,
    ) -> Result<(f64, usize)> {
        let mut obs = vec![0.0; self.space.len()];
        env.reset(rng, &mut obs);
        on_step(0, None, None, &obs);
        let mut ret = 0.0;
        let mut steps = 0;
        while steps < self.config.protocol.max_steps {
            let a = horde.act(policy, &obs, rng)?;
            let out = env.step(a, rng, &mut obs)?;
            ret += out.reward;
            steps += 1;
            on_step(steps, Some(a), Some(&out), &obs);
            if out.terminated {
                break;
            }
        }
        Ok((ret, steps))
    }

    /// The [`PolicyRef`] of the policy called `name`, or an error listing
    /// the policies.
    pub fn policy_ref(&self, name: &str) -> Result<PolicyRef> {
        match self.policy_index(name) {
            Some(i) if i < self.demons.len() => Ok(PolicyRef::Demon(i)),
            Some(i) => Ok(PolicyRef::Ensemble(i - self.demons.len())),
            None => Err(HordeError::Results(format!(
                "no policy `{name}` in this experiment (policies: {})",
                self.policies
                    .iter()
                    .map(|(n, _)| format!("`{n}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ))),
        }
    }

    /// Performs the runs `runs` on `threads` threads (shared between runs
    /// and Horde threads as [`Self::parallelism`] says), handing each
    /// finished run to `on_result` (on the calling thread, in completion
    /// order). Stops at the first error (of a run or of `on_result`).
    pub fn run_many(
        &self,
        runs: &[usize],
        threads: usize,
        on_result: &mut dyn FnMut(RunResult) -> Result<()>,
    ) -> Result<()> {
        self.run_many_with(runs, threads, None, &AtomicBool::new(false), on_result)
    }

    /// [`Self::run_many`] with each run saving what `[output]` asks for
    /// into the results folder `out` (see [`Self::run_with`]), stopping when
    /// `cancel` is set (by a signal handler or another thread): no new run
    /// starts, the runs in flight are abandoned at their next episode
    /// boundary, and it returns [`HordeError::Cancelled`] once every worker
    /// has stopped. The runs handed to `on_result` before are complete (a
    /// results folder keeps them and resumes from them). Never set, it is
    /// exactly `run_many`.
    pub fn run_many_with(
        &self,
        runs: &[usize],
        threads: usize,
        out: Option<&std::path::Path>,
        cancel: &AtomicBool,
        on_result: &mut dyn FnMut(RunResult) -> Result<()>,
    ) -> Result<()> {
        let par = self.parallelism(threads, runs.len());
        let next = AtomicUsize::new(0);
        let stop = AtomicBool::new(false);
        std::thread::scope(|scope| {
            let (tx, rx) = mpsc::channel::<Result<RunResult>>();
            for _ in 0..par.runs {
                let tx = tx.clone();
                let next = &next;
                let stop = &stop;
                scope.spawn(move || loop {
                    if stop.load(Ordering::Relaxed) || cancel.load(Ordering::Relaxed) {
                        break;
                    }
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&run) = runs.get(i) else { break };
                    let r = self.run_threads(run, out, Some(cancel), par.horde_threads);
                    let failed = r.is_err();
                    if tx.send(r).is_err() || failed {
                        break;
                    }
                });
            }
            drop(tx);
            let mut first_err = None;
            let mut cancelled = false;
            let mut delivered = 0;
            for r in rx {
                match r {
                    // a run abandoned on cancellation; the others finish or stop too
                    Err(HordeError::Cancelled) => cancelled = true,
                    Ok(r) if first_err.is_none() => {
                        delivered += 1;
                        if let Err(e) = on_result(r) {
                            stop.store(true, Ordering::Relaxed);
                            first_err = Some(e);
                        }
                    }
                    Ok(_) => {}
                    Err(e) => {
                        if first_err.is_none() {
                            stop.store(true, Ordering::Relaxed);
                            first_err = Some(e);
                        }
                    }
                }
            }
            match first_err {
                Some(e) => Err(e),
                // a worker that saw the flag between two runs sends nothing
                None if cancelled || (cancel.load(Ordering::Relaxed) && delivered < runs.len()) => {
                    Err(HordeError::Cancelled)
                }
                None => Ok(()),
            }
        })
    }
}

/// Appends every demon's [`DiagnosticRow`] at evaluation `episode` to `out`
/// (and restarts the Horde's TD-error sums).
fn diagnostic_rows(
    horde: &mut Horde,
    episode: usize,
    scratch: &mut Vec<f64>,
    out: &mut Vec<DiagnosticRow>,
) {
    let Some(stats) = horde.take_diagnostics() else {
        return;
    };
    for (demon, st) in stats.into_iter().enumerate() {
        out.push(DiagnosticRow {
            episode,
            demon,
            mean_abs_td_error: (st.steps > 0).then_some(st.mean_abs),
            td_steps: st.steps,
            theta_norm: horde.primary_weight_norm(demon, scratch),
        });
    }
}

/// Appends every prediction demon's prediction at every state of `states`
/// at evaluation `episode` to `out`.
fn prediction_rows(
    horde: &mut Horde,
    episode: usize,
    states: &[Vec<f64>],
    out: &mut Vec<PredictionRow>,
) -> Result<()> {
    for prediction in 0..horde.predictions().len() {
        for (state, obs) in states.iter().enumerate() {
            out.push(PredictionRow {
                episode,
                prediction,
                state,
                value: horde.prediction(prediction, obs)?,
            });
        }
    }
    Ok(())
}
