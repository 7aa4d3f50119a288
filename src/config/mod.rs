//! Experiment configuration: one TOML (or JSON) file describes a whole
//! experiment.
//!
//! ```toml
//! name = "mountain-car-quick"
//! seed = 2015
//!
//! [environment]
//! type = "mountain_car"
//!
//! [features]
//! type = "tile_coder"
//! tilings = 10
//! tiles = [10, 10]
//!
//! [learner]
//! type = "gq_lambda"
//! alpha = 0.1
//! beta = 0.0001
//! gamma = 0.99
//! lambda = 0.4
//!
//! [behaviour]
//! type = "uniform_random"
//!
//! [potentials.height]
//! type = "height"
//!
//! [[demons]]
//! name = "base"              # no potential: the unshaped learner
//!
//! [[demons]]
//! name = "d2"
//! potential = "height"
//! scale = 100.0
//!
//! [[demon_grid]]             # potentials × scales, named "height@20", ...
//! potentials = ["height"]
//! scales = [20.0, 40.0]      # or { from = 1.0, to = 10000.0, count = 5, spacing = "geometric" }
//!
//! [[ensembles]]
//! name = "E"
//! demons = ["d2", "height@*"] # names or `*` patterns
//! voting = { type = "rank" }
//!
//! [protocol]
//! runs = 20
//! episodes = 100
//! evaluate_every = 5
//! max_steps = 2000
//! ```
//!
//! Instead of one `[learner]`, an experiment may name several learners
//! (`[[learners]]`, `[[learner_grid]]`: see [`LearnerGroup`] and
//! [`LearnerGrid`]); demons then name theirs (`learner = "NAME"`,
//! `[[demon_grid]] learners = ["pattern", ...]`).
//!
//! Prediction demons (`[[predictions]]`, general value functions learned
//! from the same stream), learned potentials (`[learned_potentials.NAME]`,
//! named by demons like `[potentials]`) and the states their predictions
//! are recorded at (`prediction_states`) are described in [`predictions`]'s
//! types: [`PredictionConfig`], [`LearnedPotentialConfig`].
//!
//! An optional `[output]` section ([`OutputConfig`]) asks `horde run` to
//! save every demon's learned weights (`weights = "final"` or
//! `{ every = N }`) and to checkpoint the runs in flight
//! (`checkpoint_every = N`), or to record learning diagnostics
//! (`diagnostics = true`); it is off by default and never part of the
//! config's hash.
//!
//! Every section names its implementation with `type = "..."` (typetag);
//! unknown types and misspelt fields are errors that name the line, the
//! field and the allowed values.
//! [`Experiment::from_config`](crate::experiment::Experiment::from_config)
//! then validates every value and every cross-reference, reporting all
//! problems together, and builds the runnable experiment.

use crate::behaviour::{BehaviourPolicy, UniformRandom};
use crate::env::Environment;
use crate::error::{Diagnostics, HordeError, Result};
use crate::features::FeatureMapSpec;
use crate::learner::LearnerSpec;
use crate::potential::{PotentialSpec, TerminalPotential};
use crate::voting::VotingRule;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

mod learners;
mod overrides;
pub mod predictions;

pub(crate) use learners::{names as learner_names, select as select_learners};
pub use learners::{LearnerGrid, LearnerGroup};
pub use overrides::{apply_overrides, Override};
pub(crate) use predictions::{validate as validate_predictions, Known};
pub use predictions::{
    CumulantConfig, LearnedPotentialConfig, PredictionConfig, PredictionLearnerConfig,
    TargetConfig, TerminationConfig,
};

/// A whole experiment, as read from a config file.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentConfig {
    /// A short name (used as the default results folder).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// Free text.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// The experiment seed: run `i` uses streams derived from `(seed, i)`.
    pub seed: u64,
    /// The task.
    pub environment: Box<dyn Environment>,
    /// The state features shared by every demon.
    pub features: Box<dyn FeatureMapSpec>,
    /// The learner (and its hyper-parameters) shared by every demon, when
    /// there is one: `[learner]`. Exclusive with `learners` and
    /// `learner_grid`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub learner: Option<Box<dyn LearnerSpec>>,
    /// Named learners, each with its own demons (`[[learners]]`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub learners: Vec<LearnerGroup>,
    /// Named learners for every combination of listed parameter values
    /// (`[[learner_grid]]`), after those of `learners`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub learner_grid: Vec<LearnerGrid>,
    /// The fixed behaviour policy (default: uniform random).
    #[serde(default = "default_behaviour")]
    pub behaviour: Box<dyn BehaviourPolicy>,
    /// Shaping conventions.
    #[serde(default)]
    pub shaping: ShapingConfig,
    /// Named potentials, referred to by demons.
    #[serde(default)]
    pub potentials: BTreeMap<String, Box<dyn PotentialSpec>>,
    /// Explicitly listed demons.
    #[serde(default)]
    pub demons: Vec<DemonConfig>,
    /// Demons generated as potentials × scales.
    #[serde(default)]
    pub demon_grid: Vec<DemonGrid>,
    /// Ensembles of demons and their voting rules.
    #[serde(default)]
    pub ensembles: Vec<EnsembleConfig>,
    /// Prediction demons (general value functions) learned from the same
    /// stream (`[[predictions]]`, see [`PredictionConfig`]); their
    /// predictions are recorded in `predictions.csv`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub predictions: Vec<PredictionConfig>,
    /// Potentials whose `Φ(s)` is a prediction demon's or a control demon's
    /// current estimate (`[learned_potentials.NAME]`, see
    /// [`LearnedPotentialConfig`]); demons and cumulants name them like
    /// `[potentials]` entries.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub learned_potentials: BTreeMap<String, LearnedPotentialConfig>,
    /// Observations at which every prediction is recorded at every
    /// evaluation, after the run's start state (state 0 of
    /// `predictions.csv`; these are states 1, 2, ...).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub prediction_states: Vec<Vec<f64>>,
    /// Runs, episodes, evaluation schedule and step limit.
    pub protocol: Protocol,
    /// Numerical health checks.
    #[serde(default)]
    pub health: HealthConfig,
    /// What a run saves besides its evaluations (`[output]`: learned
    /// weights, checkpoints); off by default, and never part of the
    /// config's hash (it changes no result).
    #[serde(default, skip_serializing_if = "OutputConfig::is_default")]
    pub output: OutputConfig,
}

/// The `[output]` section: what `horde run` saves in the results folder
/// besides `curves.csv` and the summary. Every field is off by default (and
/// then not written back, so configs and their hashes are those of before
/// the section existed); the section is left out of
/// [`config_hash`](crate::results::config_hash), as it changes no result.
///
/// ```toml
/// [output]
/// weights = "final"          # or { every = 20 } (episodes), or "off"
/// checkpoint_every = 50      # episodes
/// # diagnostics = true       # mean |δ| and ‖θ‖ per demon and evaluation (not with checkpoints)
/// ```
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputConfig {
    /// Save every demon's learned weights per run
    /// (`weights/run_NNNNN/`, `.npy` files and a JSON index: see
    /// [`crate::weights`]).
    #[serde(default, skip_serializing_if = "WeightsOutput::is_off")]
    pub weights: WeightsOutput,
    /// Checkpoint the run in flight every this many learning episodes
    /// (`checkpoints/run_NNNNN.ckpt`: every learner's state, every random
    /// stream, the episode counter and the run's evaluations so far): a run
    /// killed mid-way resumes from its last checkpoint and ends exactly as
    /// an uninterrupted one. Off by default (no cost at all); needs
    /// learners that can save their state
    /// ([`LearnerSpec::can_checkpoint`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checkpoint_every: Option<usize>,
    /// Learning diagnostics (`diagnostics = true`): at every evaluation, per
    /// demon, the mean `|δ|` of its learning transitions since the previous
    /// evaluation and the norm of its weights `‖θ‖`, in
    /// `diagnostics/run_RRRRR.csv` ([`crate::results::DIAGNOSTICS_HEADER`]);
    /// `horde plot --diagnostics` draws them. Off by default (no cost: see
    /// [`crate::horde::Horde::enable_diagnostics`]); not with
    /// `checkpoint_every`.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub diagnostics: bool,
}

impl OutputConfig {
    /// Whether nothing is asked for (then the section is not serialised).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }
}

/// When a run's learned weights are saved (`[output] weights`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum WeightsOutput {
    /// Never (`"off"`, the default).
    #[default]
    Off,
    /// Once, at the end of the run (`"final"`).
    Final,
    /// After every `every` learning episodes and at the end
    /// (`{ every = N }`).
    Every {
        /// Episodes between saves (at least 1).
        every: usize,
    },
}

impl WeightsOutput {
    /// Whether weights are never saved.
    pub fn is_off(&self) -> bool {
        *self == WeightsOutput::Off
    }

    /// Whether weights are saved after learning episode `episode` of a run
    /// of `episodes` (the last always, unless off).
    pub fn saves_at(&self, episode: usize, episodes: usize) -> bool {
        match *self {
            WeightsOutput::Off => false,
            WeightsOutput::Final => episode == episodes,
            WeightsOutput::Every { every } => {
                episode == episodes || episode.is_multiple_of(every.max(1))
            }
        }
    }
}

const WEIGHTS_EXPECTED: &str = "\"off\", \"final\" or a table { every = N } (episodes, N >= 1)";

impl Serialize for WeightsOutput {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        match self {
            WeightsOutput::Off => s.serialize_str("off"),
            WeightsOutput::Final => s.serialize_str("final"),
            WeightsOutput::Every { every } => {
                let mut m = s.serialize_map(Some(1))?;
                m.serialize_entry("every", every)?;
                m.end()
            }
        }
    }
}

impl<'de> Deserialize<'de> for WeightsOutput {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = WeightsOutput;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(WEIGHTS_EXPECTED)
            }
            fn visit_str<E: serde::de::Error>(
                self,
                v: &str,
            ) -> std::result::Result<Self::Value, E> {
                match v {
                    "off" => Ok(WeightsOutput::Off),
                    "final" => Ok(WeightsOutput::Final),
                    other => Err(E::custom(format!(
                        "unknown weights setting `{other}`: expected {WEIGHTS_EXPECTED}"
                    ))),
                }
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut map: A,
            ) -> std::result::Result<Self::Value, A::Error> {
                use serde::de::Error;
                let mut every: Option<i64> = None;
                while let Some(key) = map.next_key::<String>()? {
                    if key != "every" {
                        return Err(A::Error::custom(format!(
                            "unknown field `{key}` in weights: expected {WEIGHTS_EXPECTED}"
                        )));
                    }
                    every = Some(map.next_value()?);
                }
                match every {
                    Some(n) if n >= 1 => Ok(WeightsOutput::Every { every: n as usize }),
                    Some(n) => Err(A::Error::custom(format!(
                        "weights.every = {n}: must be >= 1 (episodes between saves)"
                    ))),
                    None => Err(A::Error::custom(format!(
                        "weights table without `every`: expected {WEIGHTS_EXPECTED}"
                    ))),
                }
            }
        }
        d.deserialize_any(V)
    }
}

/// What to do when a demon's weights become non-finite or too large.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OnDivergence {
    /// Stop the experiment with an error naming run, demon, episode and step
    /// (the default).
    #[default]
    Stop,
    /// Mark the demon (and every ensemble containing it) as diverged from
    /// then on: its evaluations are flagged in `curves.csv` and its diverged
    /// runs are excluded from, and counted in, the summary.
    Mark,
}

/// Numerical health checks of the learners.
///
/// After every learning step the Horde checks that every demon's shaped
/// reward is finite; before every evaluation, at the end of the run, and
/// right after a non-finite reward, it scans every demon's weights: a
/// non-finite weight, or one whose magnitude exceeds `weight_bound`, is a
/// divergence. In `stop` mode the step at which the scan first fails is then
/// found by bisection over deterministic replays of the run's learning, so
/// the report names the exact step (when the excursion persists, as
/// divergence does). Evaluations never see an unchecked demon.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HealthConfig {
    /// Largest allowed weight magnitude (default 1e12).
    #[serde(default = "default_bound")]
    pub weight_bound: f64,
    /// Stop, or mark and continue (default stop).
    #[serde(default)]
    pub on_divergence: OnDivergence,
}

fn default_bound() -> f64 {
    1e12
}

impl Default for HealthConfig {
    fn default() -> Self {
        Self {
            weight_bound: default_bound(),
            on_divergence: OnDivergence::Stop,
        }
    }
}

fn default_behaviour() -> Box<dyn BehaviourPolicy> {
    Box::new(UniformRandom {})
}

/// Conventions of potential-based shaping.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShapingConfig {
    /// `Φ` at terminal states (default `zero`).
    #[serde(default)]
    pub terminal_potential: TerminalPotential,
}

/// One demon: a potential (or none, for the base learner) and a scale.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DemonConfig {
    /// Unique name (a policy name in the results).
    pub name: String,
    /// Name of an entry of `[potentials]`; absent for the unshaped learner.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub potential: Option<String>,
    /// Scale `c` of the shaping `c·(γΦ(s') − Φ(s))` (default 1).
    #[serde(default = "one")]
    pub scale: f64,
    /// The learner group it belongs to (required when the experiment has
    /// more than one learner; absent with a single `[learner]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub learner: Option<String>,
}

fn one() -> f64 {
    1.0
}

/// Demons for every (potential, scale) pair, named `{potential}@{scale}`,
/// and, with `learners`, for every selected learner too, named
/// `{potential}@{scale}/{learner}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DemonGrid {
    /// Names of entries of `[potentials]`.
    pub potentials: Vec<String>,
    /// Scales: a list (`scales = [20.0, 40.0]`), or generated by a
    /// [`ScaleRange`] (`scales = { from = 1.0, to = 10000.0, count = 5,
    /// spacing = "geometric" }`), which is expanded to its list when the
    /// config is read (and serialised as that list).
    #[serde(deserialize_with = "scales_list_or_range")]
    pub scales: Vec<f64>,
    /// Learner names or `*` patterns (e.g. `"gq(*"`): the grid's demons are
    /// repeated for each selected learner. Required when the experiment has
    /// more than one learner.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub learners: Option<Vec<String>>,
    /// Also an unshaped demon per selected learner, named `base/{learner}`
    /// (`base` without `learners`), listed before the shaped ones.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub unshaped: bool,
}

/// Scales generated over `[from, to]`: `count` of them, spaced
/// geometrically or evenly (a `[[demon_grid]]`'s `scales = { from, to,
/// count, spacing }`). Geometric: the `i`-th scale is `from · (to /
/// from)^(i / (count − 1))`, computed in f64; linear: `from + (to − from) ·
/// i / (count − 1)`. The first is `from` and the last `to`, exactly; with
/// `count = 1` the only scale is `from`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScaleRange {
    /// The first scale.
    pub from: f64,
    /// The last scale.
    pub to: f64,
    /// How many scales, 1 to [`ScaleRange::MAX_COUNT`].
    pub count: usize,
    /// How they are spaced.
    pub spacing: Spacing,
}

/// The spacing of a [`ScaleRange`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Spacing {
    /// Equal ratios between neighbours (`from` and `to` must be > 0).
    Geometric,
    /// Equal differences between neighbours.
    Linear,
}

impl ScaleRange {
    /// The most scales one range may generate: 2²⁰. Each becomes a demon
    /// per potential, and a million Mountain Car demons already hold ~44 GB
    /// of f32 learner state, so no Horde that fits in memory needs more;
    /// the bound keeps a one-line typo from generating billions of demon
    /// names before the memory plan can refuse the experiment.
    pub const MAX_COUNT: usize = 1 << 20;

    /// The scales, or what is wrong with the range (a message naming the
    /// key and the allowed values).
    pub fn values(&self) -> std::result::Result<Vec<f64>, String> {
        let Self {
            from,
            to,
            count,
            spacing,
        } = *self;
        if !(1..=Self::MAX_COUNT).contains(&count) {
            return Err(format!(
                "count is {count}; it must be 1 to {}",
                Self::MAX_COUNT
            ));
        }
        for (key, v) in [("from", from), ("to", to)] {
            if !v.is_finite() {
                return Err(format!("{key} is {v}; it must be a finite number"));
            }
            if spacing == Spacing::Geometric && v <= 0.0 {
                return Err(format!(
                    "{key} is {v}; a geometric spacing needs from > 0 and to > 0 \
                     (spacing = \"linear\" allows any finite numbers)"
                ));
            }
        }
        if count == 1 {
            return Ok(vec![from]);
        }
        let last = (count - 1) as f64;
        let mut out: Vec<f64> = (0..count)
            .map(|i| {
                let t = i as f64 / last;
                match spacing {
                    Spacing::Geometric => from * (to / from).powf(t),
                    Spacing::Linear => from + (to - from) * t,
                }
            })
            .collect();
        out[0] = from;
        out[count - 1] = to;
        Ok(out)
    }
}

/// Reads a `[[demon_grid]]`'s `scales`: a list of numbers, or a
/// [`ScaleRange`] table expanded to its list.
fn scales_list_or_range<'de, D>(de: D) -> std::result::Result<Vec<f64>, D::Error>
where
    D: serde::Deserializer<'de>,
{
    struct Scales;
    impl<'de> serde::de::Visitor<'de> for Scales {
        type Value = Vec<f64>;

        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str(
                "a list of scales, or { from = ..., to = ..., count = ..., \
                 spacing = \"geometric\" | \"linear\" }",
            )
        }

        fn visit_seq<A: serde::de::SeqAccess<'de>>(
            self,
            seq: A,
        ) -> std::result::Result<Vec<f64>, A::Error> {
            Deserialize::deserialize(serde::de::value::SeqAccessDeserializer::new(seq))
        }

        fn visit_map<A: serde::de::MapAccess<'de>>(
            self,
            map: A,
        ) -> std::result::Result<Vec<f64>, A::Error> {
            let range: ScaleRange =
                Deserialize::deserialize(serde::de::value::MapAccessDeserializer::new(map))?;
            range.values().map_err(serde::de::Error::custom)
        }
    }
    de.deserialize_any(Scales)
}

impl DemonGrid {
    /// The generated demon name for `potential` at `scale`.
    pub fn demon_name(potential: &str, scale: f64) -> String {
        format!("{potential}@{scale}")
    }
}

/// An ensemble: a vote over a subset of the demons.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnsembleConfig {
    /// Unique name (a policy name in the results).
    pub name: String,
    /// Demon names or patterns with `*` (e.g. `"height@*"`, `"*"`).
    pub demons: Vec<String>,
    /// The voting rule.
    pub voting: Box<dyn VotingRule>,
}

/// The evaluation protocol (paper §5: every `z` episodes each demon's greedy
/// policy and each ensemble is run once from the start state, no learning).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Protocol {
    /// Independent runs.
    pub runs: usize,
    /// Learning episodes per run.
    pub episodes: usize,
    /// Evaluate after every `evaluate_every` learning episodes (`z`).
    pub evaluate_every: usize,
    /// Step limit of every episode (learning and evaluation), applied as
    /// truncation: the last transition bootstraps, it is not terminal.
    pub max_steps: usize,
    /// Also evaluate before the first learning episode (episode 0).
    #[serde(default)]
    pub evaluate_at_start: bool,
}

impl Protocol {
    /// The episodes after which an evaluation happens.
    pub fn evaluation_episodes(&self) -> Vec<usize> {
        let start = if self.evaluate_at_start { 0 } else { 1 };
        (start..=self.episodes)
            .filter(|e| e % self.evaluate_every.max(1) == 0)
            .collect()
    }
}

/// Matches `name` against `pattern`, where `*` matches any run of characters.
pub fn glob_match(pattern: &str, name: &str) -> bool {
    let parts: Vec<&str> = pattern.split('*').collect();
    if parts.len() == 1 {
        return pattern == name;
    }
    let mut rest = name;
    for (i, part) in parts.iter().enumerate() {
        if i == 0 {
            match rest.strip_prefix(part) {
                Some(r) => rest = r,
                None => return false,
            }
        } else if i == parts.len() - 1 {
            return rest.ends_with(part);
        } else {
            match rest.find(part) {
                Some(pos) => rest = &rest[pos + part.len()..],
                None => return false,
            }
        }
    }
    true
}

impl ExperimentConfig {
    /// Parses a TOML config; `origin` names the source in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self> {
        let parse_err = |message: String| HordeError::Parse {
            source_name: origin.to_string(),
            message: message.trim_end().to_string(),
        };
        let de = toml::Deserializer::parse(text).map_err(|e| parse_err(e.to_string()))?;
        serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            let message = e.inner().to_string();
            // typetag buffers a section before handing it to the concrete type, so
            // serde's path (and toml's span) stop at the section: find the field.
            match locate_field(text, &path) {
                Some(field) => parse_err(format!("field `{field}`: {message}")),
                None if path != "." && !path.is_empty() => {
                    parse_err(format!("field `{path}`: {message}"))
                }
                None => parse_err(message),
            }
        })
    }

    /// Parses a JSON config; `origin` names the source in errors.
    pub fn from_json_str(text: &str, origin: &str) -> Result<Self> {
        serde_json::from_str(text).map_err(|e| HordeError::Parse {
            source_name: origin.to_string(),
            message: e.to_string(),
        })
    }

    /// Parses a config (`json`: JSON, else TOML) with `overrides` applied
    /// in order (see [`Override`]), and returns it with its **effective
    /// text**: the text itself when there are no overrides, else a header
    /// listing them followed by the merged config as TOML (what a results
    /// folder keeps as its `config.toml`, so a copy reproduces the run and
    /// its hash includes the overrides). Errors name the overridden field
    /// paths as they name a file's (unknown fields, wrong types, values out
    /// of range at validation).
    pub fn from_str_with_overrides(
        text: &str,
        origin: &str,
        json: bool,
        overrides: &[Override],
    ) -> Result<(Self, String)> {
        if overrides.is_empty() {
            let cfg = if json {
                Self::from_json_str(text, origin)?
            } else {
                Self::from_toml_str(text, origin)?
            };
            return Ok((cfg, text.to_string()));
        }
        let parse_err = |message: String| HordeError::Parse {
            source_name: origin.to_string(),
            message,
        };
        let mut table: toml::Table = if json {
            serde_json::from_str(text).map_err(|e| parse_err(e.to_string()))?
        } else {
            toml::from_str(text).map_err(|e| parse_err(e.to_string()))?
        };
        apply_overrides(&mut table, overrides)?;
        let merged = toml::to_string(&table).map_err(|e| parse_err(e.to_string()))?;
        let mut effective = format!("# {origin} with\n");
        for o in overrides {
            effective.push_str(&format!("#   --set {}={}\n", o.path, o.value));
        }
        effective.push_str(&merged);
        let with = format!(
            "{origin} (with --set {})",
            overrides
                .iter()
                .map(|o| o.path.as_str())
                .collect::<Vec<_>>()
                .join(", --set ")
        );
        Ok((Self::from_toml_str(&effective, &with)?, effective))
    }

    /// Reads a config file (`.json` as JSON, anything else as TOML).
    pub fn load(path: &Path) -> Result<Self> {
        let text = read_text(path)?;
        let origin = path.display().to_string();
        if path.extension().is_some_and(|e| e == "json") {
            Self::from_json_str(&text, &origin)
        } else {
            Self::from_toml_str(&text, &origin)
        }
    }

    /// Serialises back to TOML.
    pub fn to_toml_string(&self) -> Result<String> {
        toml::to_string(self).map_err(|e| HordeError::Parse {
            source_name: "<serialise>".into(),
            message: e.to_string(),
        })
    }

    /// Every learner of the experiment, in order: the single `[learner]`
    /// (named `learner`), or the `[[learners]]` then each
    /// `[[learner_grid]]`'s. Reports into `diag` (with field paths) a
    /// missing learner, `[learner]` beside named ones, duplicate names and
    /// grid mistakes.
    pub fn learner_groups(&self, diag: &mut Diagnostics) -> Vec<LearnerGroup> {
        let named = !self.learners.is_empty() || !self.learner_grid.is_empty();
        match (&self.learner, named) {
            (Some(spec), false) => {
                return vec![LearnerGroup {
                    name: "learner".into(),
                    spec: spec.clone(),
                }]
            }
            (Some(_), true) => {
                diag.push(
                    "learner",
                    "is given together with [[learners]] or [[learner_grid]]: use one [learner] for a single learner, or name every learner in [[learners]]",
                );
                return Vec::new();
            }
            (None, false) => {
                diag.push(
                    "learner",
                    "missing: add a [learner] section (or named [[learners]])",
                );
                return Vec::new();
            }
            (None, true) => {}
        }
        let mut all: Vec<LearnerGroup> = self.learners.clone();
        for (i, g) in self.learner_grid.iter().enumerate() {
            all.extend(diag.scoped(&format!("learner_grid[{i}]"), |d| g.expand(d)));
        }
        let mut seen = std::collections::BTreeSet::new();
        for (i, g) in all.iter().enumerate() {
            let field = if i < self.learners.len() {
                format!("learners[{i}].name")
            } else {
                "learner_grid".to_string()
            };
            if let Some(why) = crate::results::name_problem(&g.name, true) {
                diag.push(
                    &field,
                    format!(
                        "the learner name `{}` is not allowed (it is part of its demons' names): {why}",
                        g.name.escape_debug()
                    ),
                );
            }
            if !seen.insert(g.name.clone()) {
                diag.push(
                    &field,
                    format!(
                        "the learner name `{}` is used twice; names must be unique",
                        g.name
                    ),
                );
            }
        }
        all
    }

    /// The demons, explicit ones first, then each grid's, with the index of
    /// their learner in `learners` (see [`ExperimentConfig::learner_groups`]).
    /// Reports into `diag` a demon naming an unknown learner, or none where
    /// the experiment has several.
    pub fn demon_list(&self, learners: &[LearnerGroup], diag: &mut Diagnostics) -> Vec<DemonEntry> {
        let single = self.learner.is_some();
        let several = learners.len() > 1;
        let mut out = Vec::new();
        for (i, d) in self.demons.iter().enumerate() {
            let field = format!("demons[{i}].learner");
            let learner = match (&d.learner, single) {
                (Some(_), true) => {
                    diag.push(
                        &field,
                        "names a learner, but the experiment has a single [learner]: remove it, or name the learners in [[learners]]",
                    );
                    0
                }
                (None, _) if several => {
                    diag.push(
                        &field,
                        format!(
                            "missing: the experiment has several learners; name one ({})",
                            learner_names(learners)
                        ),
                    );
                    0
                }
                (None, _) => 0,
                (Some(name), false) => match learners.iter().position(|g| &g.name == name) {
                    Some(k) => k,
                    None => {
                        diag.push(
                            &field,
                            format!("unknown learner `{name}` ({})", learner_names(learners)),
                        );
                        0
                    }
                },
            };
            out.push(DemonEntry {
                name: d.name.clone(),
                potential: d.potential.clone(),
                scale: d.scale,
                learner,
            });
        }
        for (i, g) in self.demon_grid.iter().enumerate() {
            let field = format!("demon_grid[{i}].learners");
            let (picked, suffix) = match (&g.learners, single) {
                (Some(_), true) => {
                    diag.push(
                        &field,
                        "names learners, but the experiment has a single [learner]: remove it, or name the learners in [[learners]]",
                    );
                    (vec![0], false)
                }
                (Some(patterns), false) => {
                    (select_learners(patterns, learners, &field, diag), true)
                }
                (None, _) if several => {
                    diag.push(
                        &field,
                        format!(
                            "missing: the experiment has several learners; select some with names or `*` patterns ({})",
                            learner_names(learners)
                        ),
                    );
                    (Vec::new(), false)
                }
                (None, _) => (vec![0], false),
            };
            let label = |base: String, k: usize| {
                if suffix {
                    format!("{base}/{}", learners[k].name)
                } else {
                    base
                }
            };
            for k in picked {
                if g.unshaped {
                    out.push(DemonEntry {
                        name: label("base".into(), k),
                        potential: None,
                        scale: 0.0,
                        learner: k,
                    });
                }
                for p in &g.potentials {
                    for &c in &g.scales {
                        out.push(DemonEntry {
                            name: label(DemonGrid::demon_name(p, c), k),
                            potential: Some(p.clone()),
                            scale: c,
                            learner: k,
                        });
                    }
                }
            }
        }
        out
    }
}

/// One demon of an experiment, as its config declares it.
#[derive(Clone, Debug, PartialEq)]
pub struct DemonEntry {
    /// Its name (a policy name in the results).
    pub name: String,
    /// The potential shaping it (`None`: the unshaped learner).
    pub potential: Option<String>,
    /// The scale `c`.
    pub scale: f64,
    /// Its learner: an index into [`ExperimentConfig::learner_groups`].
    pub learner: usize,
}

/// Finds which key of a typetag section made it fail to deserialise, by
/// deserialising the section's implementation with one key at a time.
fn locate_field(text: &str, path: &str) -> Option<String> {
    let root: toml::Table = toml::from_str(text).ok()?;
    let mut node = toml::Value::Table(root);
    for seg in path.split('.') {
        let (key, index) = match seg.find('[') {
            Some(i) => (
                &seg[..i],
                seg[i + 1..].trim_end_matches(']').parse::<usize>().ok(),
            ),
            None => (seg, None),
        };
        node = node.get(key)?.clone();
        if let Some(i) = index {
            node = node.get(i)?.clone();
        }
    }
    let table = node.as_table()?;
    let tag = table.get("type")?.clone();
    let section = path.split(['.', '[']).next().unwrap_or("");
    let fails = |probe: toml::Value| -> Option<String> {
        let r = match section {
            "environment" => probe.try_into::<Box<dyn Environment>>().err(),
            "features" => probe.try_into::<Box<dyn FeatureMapSpec>>().err(),
            "learner" | "learners" => probe.try_into::<Box<dyn LearnerSpec>>().err(),
            "behaviour" => probe.try_into::<Box<dyn BehaviourPolicy>>().err(),
            "potentials" => probe.try_into::<Box<dyn PotentialSpec>>().err(),
            "ensembles" => probe.try_into::<Box<dyn VotingRule>>().err(),
            _ => None,
        };
        r.map(|e| e.to_string())
    };
    for (key, value) in table {
        if key == "type" || (section == "learners" && key == "name") {
            continue;
        }
        let mut probe = toml::Table::new();
        probe.insert("type".into(), tag.clone());
        probe.insert(key.clone(), value.clone());
        if let Some(msg) = fails(toml::Value::Table(probe)) {
            if !msg.contains("missing field") {
                return Some(format!("{path}.{key}"));
            }
        }
    }
    None
}

/// Reads a file as UTF-8 text, naming it in the error.
pub(crate) fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| HordeError::Io {
        path: path.to_path_buf(),
        source: e,
    })
}

/// Reads an environment section from a file that is either an experiment
/// config (its `[environment]` table is used) or an environment-only config
/// (a top-level `type = ...`).
pub fn load_environment(path: &Path) -> Result<Box<dyn Environment>> {
    environment_from_str(&read_text(path)?, &path.display().to_string())
}

/// [`load_environment`] on a string; `origin` names the source in errors.
pub fn environment_from_str(text: &str, origin: &str) -> Result<Box<dyn Environment>> {
    let parse_err = |message: String| HordeError::Parse {
        source_name: origin.to_string(),
        message: message.trim_end().to_string(),
    };
    let value: toml::Table = toml::from_str(text).map_err(|e| parse_err(e.to_string()))?;
    let env_value = match value.get("environment") {
        Some(v) => v.clone(),
        None => toml::Value::Table(value),
    };
    let env: Box<dyn Environment> = env_value
        .try_into()
        .map_err(|e: toml::de::Error| parse_err(format!("in the environment section: {e}")))?;
    let mut diag = Diagnostics::new();
    diag.scoped("environment", |d| env.validate(d));
    diag.into_result(origin)?;
    Ok(env)
}

/// A parsed TOML table (re-exported for tools that inspect configs).
pub type TomlTable = toml::Table;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn glob() {
        assert!(glob_match("*", "anything"));
        assert!(glob_match("height@*", "height@20"));
        assert!(!glob_match("height@*", "speed@20"));
        assert!(glob_match("*@20", "speed@20"));
        assert!(glob_match("a*c*e", "abcde"));
        assert!(!glob_match("a*c*e", "abcd"));
        assert!(glob_match("base", "base"));
        assert!(!glob_match("base", "base2"));
    }

    #[test]
    fn evaluation_schedule() {
        let p = Protocol {
            runs: 1,
            episodes: 20,
            evaluate_every: 5,
            max_steps: 10,
            evaluate_at_start: false,
        };
        assert_eq!(p.evaluation_episodes(), vec![5, 10, 15, 20]);
        let p = Protocol {
            evaluate_at_start: true,
            ..p
        };
        assert_eq!(p.evaluation_episodes(), vec![0, 5, 10, 15, 20]);
    }
}
