//! # horde-bench
//!
//! The workloads behind `horde bench` and the divan benchmarks in
//! `benches/benches/`: a [`Recorded`] stream of uniform-random behaviour on
//! a real environment plugin (the paper's Mountain Car of
//! `horde-mountain-car`, the analytic Cart-Pole of `horde-cartpole`),
//! replayed through a learner runtime ([`OffPolicyLearner::update`]) with
//! every demon's shaped reward computed as the Horde does; only that loop is
//! timed. The features are the real tile coders of the paper's settings and
//! the shaping potentials the real `horde-potentials` ones. Nothing here is
//! timed inside unit tests.
//!
//! | function | measures |
//! |---|---|
//! | [`mountain_car_learner_table`] | TDC and Greedy-GQ(λ) (batched f64, per-demon reference, batched f32) at 1 to 4096 demons on the Mountain Car features, the tile coder's rate |
//! | [`cart_pole_learner_table`] | the same at 1 to 256 demons on the Cart-Pole features |
//! | [`environment_table`] | environment steps per second of every environment plugin |
//! | [`suite`] | runs per second of the paper's Mountain Car suite on every core |
//! | [`scale::scale_table`] | memory bandwidth, one Horde of 16 to 65 536 GQ(λ) demons on 1 and 2 threads (f64, f32), each as a fraction of its roofline |
//!
//! ```
//! use horde_bench::{learner_throughput, mountain_car_stream, paper_learner};
//! use horde::learner::Layout;
//! use std::time::Duration;
//!
//! let stream = mountain_car_stream(2_000, 500)?;
//! let spec = paper_learner("gq_lambda", Layout::Batched).unwrap();
//! let rate = learner_throughput(spec.as_ref(), &stream, 16, Duration::from_millis(20));
//! assert!(rate > 0.0);
//! # Ok::<(), horde::HordeError>(())
//! ```

#![warn(missing_docs)]

use horde::config::{environment_from_str, ExperimentConfig};
use horde::env::Environment;
use horde::error::{Diagnostics, HordeError};
use horde::experiment::Experiment;
use horde::features::{FeatureMap, TileCoder};
use horde::learner::{
    GqLambda, Layout, LearnerShape, LearnerSpec, OffPolicyLearner, Precision, Tdc, Transition,
};
use horde::potential::{Potential, PotentialSpec};
use horde::rng::{run_rng, Stream};
use horde::space::ObservationSpace;
use horde_plugins::horde_mountain_car::MountainCar;
use rand::RngExt;
use serde::Serialize;
use std::time::{Duration, Instant};

// The suite and the streams name environments and potentials by `type`:
// link every plugin crate.
use horde_plugins as _;

pub mod scale;

/// One benchmark measurement, as `horde bench --json` prints it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BenchRecord {
    /// What was measured (`"learner_update"`, `"env_step"`, `"state_bytes"`, …).
    pub what: String,
    /// The learner (`"gq_lambda"`, `"tdc"`, with a `/per_demon` suffix for
    /// the reference layout), or `"-"`.
    pub learner: String,
    /// The feature set (`"mountain_car_10x10x10"`, …).
    pub features: String,
    /// Number of demons (0 where it does not apply).
    pub demons: usize,
    /// The measured value, in `unit` (a rate for every `…/s` unit).
    pub per_second: f64,
    /// The unit of `per_second` (`"demon-updates/s"`, `"steps/s"`,
    /// `"bytes/demon"`, `"runs/s"`).
    pub unit: String,
    /// Threads the measurement ran on (1 but for the `horde_threads`,
    /// `bandwidth` and suite records).
    pub threads: usize,
    /// For a learner's rate: the fraction of this machine's bound that it
    /// reaches (see [`scale`]: bandwidth or arithmetic, whichever is lower).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub roofline: Option<f64>,
}

/// One recorded transition of a [`Recorded`] stream.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RecordedStep {
    /// Index of `s` among the stream's observations.
    pub obs: usize,
    /// Index of `s'`.
    pub next: usize,
    /// The behaviour's action.
    pub action: usize,
    /// The environment's reward (−1 in Mountain Car).
    pub reward: f64,
    /// `s'` is terminal (the goal).
    pub terminal: bool,
    /// The episode ends after this step (terminal or time-out): the learner
    /// starts a new episode.
    pub last: bool,
}

/// A recorded stream of uniform-random behaviour on an environment: the
/// active features and the potentials' values of every observation, and
/// the transitions between them.
#[derive(Clone, Debug)]
pub struct Recorded {
    /// State features per action (the tile coder's `num_features`).
    pub num_features: usize,
    /// Active features per observation.
    pub num_active: usize,
    /// Actions.
    pub num_actions: usize,
    /// Active features, `num_active` per observation.
    pub active: Vec<usize>,
    /// Potentials per observation.
    pub num_potentials: usize,
    /// The potentials' values, `num_potentials` per observation.
    pub phi: Vec<f64>,
    /// The transitions, in order.
    pub steps: Vec<RecordedStep>,
}

impl Recorded {
    /// Records `steps` transitions of uniform-random behaviour on `env`
    /// through `features` (bound to its observation space), with episodes
    /// cut after `max_steps` steps, from the seed's behaviour stream (the
    /// environment draws from the seed's environment stream). The rewards
    /// are the environment's; `potentials` (bound to the same space, at
    /// least one) are evaluated at every observation so that shaped demons
    /// disagree as in the paper's tasks. Fails if the feature map rejects
    /// an observation or the environment an action.
    pub fn from_env(
        env: &mut dyn Environment,
        features: &mut dyn FeatureMap,
        potentials: &[Box<dyn Potential>],
        steps: usize,
        max_steps: usize,
        seed: u64,
    ) -> Result<Self, HordeError> {
        let space = env.observation_space();
        let (nf, k) = (features.num_features(), features.num_active());
        let na = env.num_actions().max(1);
        let np = potentials.len();
        if np == 0 {
            return Err(HordeError::Results(
                "a recorded stream needs at least one potential".into(),
            ));
        }
        let mut brng = run_rng(seed, 0, Stream::Behaviour);
        let mut erng = run_rng(seed, 0, Stream::Environment);
        let mut obs = vec![0.0; space.len()];
        let mut active = Vec::with_capacity((steps + steps / 8 + 8) * k);
        let mut phi = Vec::with_capacity((steps + steps / 8 + 8) * np);
        let mut out = Vec::with_capacity(steps);
        let mut x = vec![0; k];
        let mut push = |obs: &[f64], active: &mut Vec<usize>, phi: &mut Vec<f64>| {
            features.active(obs, &mut x)?;
            active.extend_from_slice(&x);
            phi.extend(potentials.iter().map(|p| p.value(obs)));
            Ok::<usize, HordeError>(phi.len() / np - 1)
        };
        env.reset(&mut erng, &mut obs);
        let mut cur = push(&obs, &mut active, &mut phi)?;
        let mut in_episode = 0;
        while out.len() < steps {
            let a = brng.random_range(0..na);
            let o = env.step(a, &mut erng, &mut obs)?;
            let next = push(&obs, &mut active, &mut phi)?;
            in_episode += 1;
            let last = o.terminated || in_episode >= max_steps;
            out.push(RecordedStep {
                obs: cur,
                next,
                action: a,
                reward: o.reward,
                terminal: o.terminated,
                last,
            });
            if last {
                env.reset(&mut erng, &mut obs);
                in_episode = 0;
                cur = push(&obs, &mut active, &mut phi)?;
            } else {
                cur = next;
            }
        }
        Ok(Self {
            num_features: nf,
            num_active: k,
            num_actions: na,
            active,
            num_potentials: np,
            phi,
            steps: out,
        })
    }

    /// The active features of observation `i`.
    pub fn features(&self, i: usize) -> &[usize] {
        &self.active[i * self.num_active..(i + 1) * self.num_active]
    }

    /// The potentials' values at observation `i`.
    pub fn potentials(&self, i: usize) -> &[f64] {
        &self.phi[i * self.num_potentials..(i + 1) * self.num_potentials]
    }

    /// The learner shape for `num_demons` demons.
    pub fn shape(&self, num_demons: usize) -> LearnerShape {
        LearnerShape {
            num_features: self.num_features,
            num_active: self.num_active,
            num_actions: self.num_actions,
            num_demons,
        }
    }
}

/// A set of shaped demons: demon 0 is unshaped, demon `d > 0` uses potential
/// `(d − 1) mod k` of the stream's `k` at a scale spread log-uniformly over
/// `[1, 1000]` (so every demon differs, at any count).
#[derive(Clone, Debug)]
pub struct DemonSet {
    /// Per demon: the potential (`None`: unshaped).
    pub potential: Vec<Option<usize>>,
    /// Per demon: the scale.
    pub scale: Vec<f64>,
}

impl DemonSet {
    /// `n` demons over `k` potentials, as described above.
    pub fn new(n: usize, k: usize) -> Self {
        let mut potential = Vec::with_capacity(n);
        let mut scale = Vec::with_capacity(n);
        for d in 0..n {
            if d == 0 {
                potential.push(None);
                scale.push(0.0);
            } else {
                potential.push(Some((d - 1) % k.max(1)));
                scale.push(10f64.powf(3.0 * (d - 1) as f64 / n.max(2) as f64));
            }
        }
        Self { potential, scale }
    }

    /// Number of demons.
    pub fn len(&self) -> usize {
        self.scale.len()
    }

    /// Whether there are no demons.
    pub fn is_empty(&self) -> bool {
        self.scale.is_empty()
    }

    /// Writes every demon's reward `base + c·(γΦ(s') − Φ(s))` (`Φ(s') = 0`
    /// when terminal) into `out`.
    #[inline]
    pub fn rewards(
        &self,
        base: f64,
        gamma: f64,
        phi: &[f64],
        phi_next: &[f64],
        terminal: bool,
        out: &mut [f64],
    ) {
        for ((r, p), &c) in out.iter_mut().zip(&self.potential).zip(&self.scale) {
            *r = match *p {
                None => base,
                Some(k) => {
                    let next = if terminal { 0.0 } else { phi_next[k] };
                    base + c * (gamma * next - phi[k])
                }
            };
        }
    }
}

/// Replays `steps` transitions of `stream` (from transition `from`,
/// wrapping around) into `learner`, with `demons`' rewards at discount
/// `gamma`; returns the index to continue from. `rewards` is scratch of
/// length `demons.len()`.
pub fn replay(
    learner: &mut dyn OffPolicyLearner,
    gamma: f64,
    stream: &Recorded,
    demons: &DemonSet,
    rewards: &mut [f64],
    from: usize,
    steps: usize,
) -> usize {
    let n = stream.steps.len();
    let mut i = from;
    for _ in 0..steps {
        let st = stream.steps[i];
        demons.rewards(
            st.reward,
            gamma,
            stream.potentials(st.obs),
            stream.potentials(st.next),
            st.terminal,
            rewards,
        );
        learner.update(&Transition {
            active: stream.features(st.obs),
            action: st.action,
            behaviour_prob: 1.0 / stream.num_actions as f64,
            rewards,
            next_active: stream.features(st.next),
            terminal: st.terminal,
        });
        if st.last {
            learner.start_episode();
        }
        i += 1;
        if i == n {
            i = 0;
        }
    }
    i
}

/// The learners benchmarked: the paper's Greedy-GQ(λ) (α = 0.1, β = 0.0001,
/// γ = 0.99, λ = 0.4) and TDC with the same steps, in either layout (`None`
/// for another name).
pub fn paper_learner(name: &str, layout: Layout) -> Option<Box<dyn LearnerSpec>> {
    paper_learner_with(name, layout, Precision::F64)
}

/// [`paper_learner`] with the given weight precision (`F32` needs
/// `Layout::Batched`).
pub fn paper_learner_with(
    name: &str,
    layout: Layout,
    precision: Precision,
) -> Option<Box<dyn LearnerSpec>> {
    match name {
        "gq_lambda" => Some(Box::new(
            GqLambda::new(0.1, 0.0001, 0.99, 0.4)
                .with_layout(layout)
                .with_precision(precision),
        )),
        "tdc" => Some(Box::new(
            Tdc::new(0.1, 0.0001, 0.99)
                .with_layout(layout)
                .with_precision(precision),
        )),
        _ => None,
    }
}

/// A learner built from `spec` for `num_demons` demons on `stream`, warmed
/// up by a few thousand steps (so the weights are no longer all tied), with
/// everything [`Warm::step`] needs to continue the replay.
#[derive(Debug)]
pub struct Warm {
    /// The learner.
    pub learner: Box<dyn OffPolicyLearner>,
    /// The discount of the shaping.
    pub gamma: f64,
    /// The demons.
    pub demons: DemonSet,
    /// Reward scratch.
    pub rewards: Vec<f64>,
    /// Where the replay continues.
    pub at: usize,
}

impl Warm {
    /// Builds and warms up (see the type's documentation).
    pub fn new(spec: &dyn LearnerSpec, stream: &Recorded, num_demons: usize) -> Self {
        let demons = DemonSet::new(num_demons, stream.num_potentials);
        let mut learner = spec.build(stream.shape(num_demons));
        learner.start_episode();
        let mut rewards = vec![0.0; num_demons];
        let warm = (2_000_000 / num_demons.max(1)).clamp(200, 5_000);
        let gamma = spec.gamma();
        let at = replay(
            learner.as_mut(),
            gamma,
            stream,
            &demons,
            &mut rewards,
            0,
            warm,
        );
        Self {
            learner,
            gamma,
            demons,
            rewards,
            at,
        }
    }

    /// Replays the next `steps` transitions.
    pub fn step(&mut self, stream: &Recorded, steps: usize) {
        self.at = replay(
            self.learner.as_mut(),
            self.gamma,
            stream,
            &self.demons,
            &mut self.rewards,
            self.at,
            steps,
        );
    }
}

/// Demon-updates per second of the learner `spec` builds for `num_demons`
/// demons on `stream`: a warm-up ([`Warm`]), then chunks of about 10 ms of
/// steps until `budget` has elapsed (at least three chunks). Returns the
/// rate of the **fastest** chunk: on a shared machine the others are slowed
/// by other work, never sped up.
pub fn learner_throughput(
    spec: &dyn LearnerSpec,
    stream: &Recorded,
    num_demons: usize,
    budget: Duration,
) -> f64 {
    learner_throughput_with(spec, stream, num_demons, budget).0
}

/// [`learner_throughput`], also returning the learner's state bytes per
/// demon.
fn learner_throughput_with(
    spec: &dyn LearnerSpec,
    stream: &Recorded,
    num_demons: usize,
    budget: Duration,
) -> (f64, usize) {
    let mut w = Warm::new(spec, stream, num_demons);
    // ~10 ms per chunk at ~1e7 demon-updates/s.
    let chunk = (100_000 / num_demons.max(1)).clamp(16, 20_000);
    let start = Instant::now();
    let mut best = 0.0f64;
    let mut chunks = 0;
    while chunks < 3 || start.elapsed() < budget {
        let t0 = Instant::now();
        w.step(stream, chunk);
        let secs = t0.elapsed().as_secs_f64().max(1e-9);
        best = best.max(chunk as f64 * num_demons as f64 / secs);
        chunks += 1;
    }
    (best, w.learner.state_bytes_per_demon())
}

/// Environment steps per second of `env` under uniform-random actions
/// (resetting at termination and every `max_steps` steps), for `budget`.
pub fn env_throughput(env: &mut dyn Environment, max_steps: usize, budget: Duration) -> f64 {
    let mut rng = run_rng(0, 0, Stream::Environment);
    let n = env.observation_space().len();
    let na = env.num_actions().max(1);
    let mut obs = vec![0.0; n];
    env.reset(&mut rng, &mut obs);
    let start = Instant::now();
    let mut steps = 0u64;
    let mut in_episode = 0;
    loop {
        for _ in 0..4096 {
            let a = rng.random_range(0..na);
            let done = env
                .step(a, &mut rng, &mut obs)
                .map_or(true, |o| o.terminated);
            in_episode += 1;
            if done || in_episode >= max_steps {
                env.reset(&mut rng, &mut obs);
                in_episode = 0;
            }
        }
        steps += 4096;
        if start.elapsed() >= budget {
            break;
        }
    }
    steps as f64 / start.elapsed().as_secs_f64()
}

/// Tile-coder evaluations per second (the features of one observation) of
/// the paper's Mountain Car coder, on a uniform-random Mountain Car
/// trajectory (the environment's steps are timed too: they are a small
/// part).
pub fn tile_coder_throughput(budget: Duration) -> Result<f64, HordeError> {
    let mut env = MountainCar::paper();
    let mut coder = paper_coder(&env.observation_space(), &[10, 10])?;
    let mut rng = run_rng(0, 0, Stream::Behaviour);
    let mut erng = run_rng(0, 0, Stream::Environment);
    let mut obs = vec![0.0; 2];
    env.reset(&mut erng, &mut obs);
    let mut x = vec![0; coder.num_active()];
    let start = Instant::now();
    let mut n = 0u64;
    let mut sink = 0usize;
    loop {
        for _ in 0..4096 {
            if env
                .step(rng.random_range(0..3usize), &mut erng, &mut obs)?
                .terminated
            {
                env.reset(&mut erng, &mut obs);
            }
            coder.active(&obs, &mut x)?;
            sink = sink.wrapping_add(x[0]);
        }
        n += 4096;
        if start.elapsed() >= budget {
            break;
        }
    }
    std::hint::black_box(sink);
    Ok(n as f64 / start.elapsed().as_secs_f64())
}

/// The paper's tile coder over `space`: 10 tilings of `tiles` intervals per
/// dimension, uniform offsets, at the space's bounds.
pub fn paper_coder(
    space: &ObservationSpace,
    tiles: &[usize],
) -> Result<Box<dyn FeatureMap>, HordeError> {
    let mut diag = Diagnostics::new();
    let coder = diag.scoped("features", |d| {
        TileCoder::new(10, tiles.to_vec()).bind(space, d)
    });
    diag.into_result("the benchmark's tile coder")?;
    coder
        .map(|c| Box::new(c) as Box<dyn FeatureMap>)
        .ok_or_else(|| HordeError::Results("the benchmark's tile coder did not bind".into()))
}

/// Binds potentials given as TOML to `space`.
fn potentials(
    space: &ObservationSpace,
    specs: &[&str],
) -> Result<Vec<Box<dyn Potential>>, HordeError> {
    let mut diag = Diagnostics::new();
    let mut out = Vec::with_capacity(specs.len());
    for text in specs {
        let spec: Box<dyn PotentialSpec> = toml::from_str(text).map_err(|e| HordeError::Parse {
            source_name: "a benchmark potential".into(),
            message: e.to_string(),
        })?;
        if let Some(p) = spec.bind(space, &mut diag) {
            out.push(p);
        }
    }
    diag.into_result("the benchmark's potentials")?;
    Ok(out)
}

/// A stream of `steps` transitions of uniform-random behaviour on the
/// paper's Mountain Car (`horde-mountain-car`, goal `x ≥ 0.6`), episodes cut
/// after `max_steps` steps, through the paper's tile coder (10 tilings of
/// 10×10: 1210 state features, 3 actions), with the paper's three
/// potentials (position, height, speed of `horde-potentials`); seed 2015.
pub fn mountain_car_stream(steps: usize, max_steps: usize) -> Result<Recorded, HordeError> {
    let mut env = MountainCar::paper();
    let space = env.observation_space();
    let mut coder = paper_coder(&space, &[10, 10])?;
    let phi = potentials(
        &space,
        &[
            "type = \"position\"",
            "type = \"height\"",
            "type = \"speed\"",
        ],
    )?;
    Recorded::from_env(&mut env, coder.as_mut(), &phi, steps, max_steps, 2015)
}

/// A stream of `steps` transitions of uniform-random behaviour on the
/// analytic Cart-Pole (`horde-cartpole` defaults), episodes cut after
/// `max_steps` steps, through the paper's Cart-Pole coder (10 tilings of 10
/// intervals per dimension: 146 410 state features, 2 actions), with the
/// paper's two potentials (angle, angular speed); seed 2015.
pub fn cart_pole_stream(steps: usize, max_steps: usize) -> Result<Recorded, HordeError> {
    let mut env = environment_from_str("type = \"cart_pole\"", "the benchmark's Cart-Pole")?;
    let space = env.observation_space();
    let mut coder = paper_coder(&space, &[10, 10, 10, 10])?;
    let phi = potentials(&space, &["type = \"angle\"", "type = \"angular_speed\""])?;
    Recorded::from_env(env.as_mut(), coder.as_mut(), &phi, steps, max_steps, 2015)
}

/// The demon counts of the Mountain Car throughput table.
pub const DEMON_COUNTS: [usize; 6] = [1, 16, 64, 256, 1024, 4096];

/// The Mountain Car feature set's name in [`BenchRecord::features`].
pub const MOUNTAIN_CAR_FEATURES: &str = "mountain_car_10x10x10";

/// The paper's Cart-Pole feature set's name in [`BenchRecord::features`].
pub const CART_POLE_FEATURES: &str = "cart_pole_10x10^4x10";

/// Demon counts of the Cart-Pole rows: its 2 × 146 410 state-action
/// features take 7.6 MB of θ, w and e per batched GQ(λ) demon (f64), so 1024
/// demons would need 7.8 GB; the rows stop at 256.
pub const CART_POLE_DEMON_COUNTS: [usize; 4] = [1, 16, 64, 256];

/// The learner table on Mountain Car features: TDC and GQ(λ), all three
/// runtimes, at every count of [`DEMON_COUNTS`], plus the tile coder's rate
/// and each learner's state bytes per demon. `quick` shortens every
/// measurement (~0.1 s instead of ~0.6 s).
pub fn mountain_car_learner_table(quick: bool) -> Result<Vec<BenchRecord>, HordeError> {
    let budget = Duration::from_millis(if quick { 100 } else { 600 });
    let stream = mountain_car_stream(50_000, 2000)?;
    let mut out = learner_table(&stream, MOUNTAIN_CAR_FEATURES, &DEMON_COUNTS, budget);
    out.push(BenchRecord {
        what: "tile_coder".into(),
        learner: "-".into(),
        features: MOUNTAIN_CAR_FEATURES.into(),
        demons: 0,
        per_second: tile_coder_throughput(budget)?,
        unit: "observations/s".into(),
        threads: 1,
        roofline: None,
    });
    Ok(out)
}

/// The learner table on the Cart-Pole features ([`CART_POLE_DEMON_COUNTS`]).
pub fn cart_pole_learner_table(quick: bool) -> Result<Vec<BenchRecord>, HordeError> {
    let budget = Duration::from_millis(if quick { 100 } else { 600 });
    let stream = cart_pole_stream(50_000, 1000)?;
    Ok(learner_table(
        &stream,
        CART_POLE_FEATURES,
        &CART_POLE_DEMON_COUNTS,
        budget,
    ))
}

/// `learner_update` (demon-updates/s) records of TDC and Greedy-GQ(λ) —
/// batched f64, per-demon reference, batched f32 — at each of `counts`
/// demons replaying `stream`, plus one `state_bytes` record per learner (at
/// 16 demons), each measured for about `budget` (see [`learner_throughput`]).
pub fn learner_table(
    stream: &Recorded,
    features: &str,
    counts: &[usize],
    budget: Duration,
) -> Vec<BenchRecord> {
    let mut out = Vec::new();
    let variants = [
        (Layout::Batched, Precision::F64, ""),
        (Layout::PerDemon, Precision::F64, "/per_demon"),
        (Layout::Batched, Precision::F32, "/f32"),
    ];
    for name in ["tdc", "gq_lambda"] {
        for (layout, precision, suffix) in variants {
            let label = format!("{name}{suffix}");
            for &nd in counts {
                let Some(spec) = paper_learner_with(name, layout, precision) else {
                    continue;
                };
                let (rate, bytes) = learner_throughput_with(spec.as_ref(), stream, nd, budget);
                out.push(BenchRecord {
                    what: "learner_update".into(),
                    learner: label.clone(),
                    features: features.into(),
                    demons: nd,
                    per_second: rate,
                    unit: "demon-updates/s".into(),
                    threads: 1,
                    roofline: None,
                });
                if nd == 16 {
                    out.push(BenchRecord {
                        what: "state_bytes".into(),
                        learner: label.clone(),
                        features: features.into(),
                        demons: nd,
                        per_second: bytes as f64,
                        unit: "bytes/demon".into(),
                        threads: 1,
                        roofline: None,
                    });
                }
            }
        }
    }
    out
}

/// Environment configs whose step rate [`environment_table`] measures, by
/// record name.
pub const ENVIRONMENTS: [(&str, &str); 3] = [
    ("mountain_car", "type = \"mountain_car\""),
    ("cart_pole/analytic", "type = \"cart_pole\""),
    (
        "cart_pole/rapier",
        "type = \"cart_pole\"\n[physics]\ntype = \"rapier\"",
    ),
];

/// `env_step` records (steps/s) of every environment of [`ENVIRONMENTS`],
/// each for about `budget`.
pub fn environment_table(budget: Duration) -> Result<Vec<BenchRecord>, HordeError> {
    ENVIRONMENTS
        .iter()
        .map(|&(name, text)| {
            let mut env = environment_from_str(text, name)?;
            Ok(BenchRecord {
                what: "env_step".into(),
                learner: "-".into(),
                features: name.into(),
                demons: 0,
                per_second: env_throughput(env.as_mut(), 2000, budget),
                unit: "steps/s".into(),
                threads: 1,
                roofline: None,
            })
        })
        .collect()
}

/// A Mountain Car experiment config with `groups` learner groups of
/// Greedy-GQ(λ) (the paper's α, β, γ; λ = 0.4 for one group, spread over
/// [0.3, 0.6] for several) and `demons` demons each: the base demon and the
/// paper's three potentials at evenly spread scales.
pub fn grouped_config(groups: usize, demons: usize) -> String {
    let groups = groups.max(1);
    let lambdas: Vec<f64> = (0..groups).map(|g| group_lambda(g, groups)).collect();
    config_of_groups(&lambdas, demons)
}

/// λ of group `g` of `groups` in [`grouped_config`].
fn group_lambda(g: usize, groups: usize) -> f64 {
    if groups > 1 {
        0.3 + 0.3 * g as f64 / (groups - 1) as f64
    } else {
        0.4
    }
}

/// The config of [`grouped_config`] with one group per λ of `lambdas`.
fn config_of_groups(lambdas: &[f64], demons: usize) -> String {
    let mut text = String::from(
        "name = \"horde_step\"\nseed = 2015\n[environment]\ntype = \"mountain_car\"\n\
         [features]\ntype = \"tile_coder\"\ntilings = 10\ntiles = [10, 10]\n\
         [potentials.position]\ntype = \"position\"\n[potentials.height]\ntype = \"height\"\n\
         [potentials.speed]\ntype = \"speed\"\n",
    );
    let shaped = demons.saturating_sub(1);
    let per = shaped.div_ceil(3).max(1);
    let scales: Vec<String> = (0..per).map(|i| format!("{}.0", 10 * (i + 1))).collect();
    for (g, lambda) in lambdas.iter().enumerate() {
        text.push_str(&format!(
            "[[learners]]\nname = \"g{g}\"\ntype = \"gq_lambda\"\nalpha = 0.1\nbeta = 0.0001\ngamma = 0.99\nlambda = {lambda}\n"
        ));
        // base + `shaped` demons: the grid gives 3 × per, trimmed by explicit demons.
        text.push_str(&format!(
            "[[demons]]\nname = \"base/g{g}\"\nlearner = \"g{g}\"\n"
        ));
        let mut n = 0;
        'fill: for p in ["position", "height", "speed"] {
            for s in &scales {
                if n == shaped {
                    break 'fill;
                }
                text.push_str(&format!(
                    "[[demons]]\nname = \"{p}@{s}/g{g}\"\npotential = \"{p}\"\nscale = {s}\nlearner = \"g{g}\"\n"
                ));
                n += 1;
            }
        }
    }
    text.push_str("[protocol]\nruns = 1\nepisodes = 1\nevaluate_every = 1\nmax_steps = 2000\n");
    text
}

/// One step of a recorded trajectory: (action, reward, next observation,
/// terminal, last step of its episode).
pub type TrajectoryStep = (usize, f64, [f64; 2], bool, bool);

/// A recorded uniform-random Mountain Car trajectory of `len` steps (seed
/// 2015, run 0), episodes cut after `max_episode_steps`: its start
/// observation and its steps, to drive whole Horde steps in a benchmark.
pub fn mountain_car_trajectory(
    len: usize,
    max_episode_steps: usize,
) -> Result<([f64; 2], Vec<TrajectoryStep>), HordeError> {
    let mut env = MountainCar::paper();
    let mut erng = run_rng(2015, 0, Stream::Environment);
    let mut brng = run_rng(2015, 0, Stream::Behaviour);
    let mut obs = [0.0; 2];
    env.reset(&mut erng, &mut obs);
    let start_obs = obs;
    let mut steps = Vec::with_capacity(len);
    let mut in_episode = 0;
    while steps.len() < len {
        let a = brng.random_range(0..3usize);
        let o = env.step(a, &mut erng, &mut obs)?;
        in_episode += 1;
        let last = o.terminated || in_episode == max_episode_steps;
        steps.push((a, o.reward, obs, o.terminated, last));
        if last {
            env.reset(&mut erng, &mut obs);
            in_episode = 0;
        }
    }
    Ok((start_obs, steps))
}

/// Whole-Horde learning steps per second (features, potentials, shaped
/// rewards and every group's update) of [`grouped_config`]`(groups,
/// demons)`, replaying a recorded uniform-random Mountain Car trajectory
/// through [`Horde::learn`](horde::horde::Horde::learn), as demon-updates
/// per second (steps × demons); the fastest of ~10 ms chunks over
/// `budget`.
pub fn horde_step_throughput(
    groups: usize,
    demons: usize,
    budget: Duration,
) -> Result<f64, HordeError> {
    hordes_step_throughput(&[grouped_config(groups, demons)], false, budget)
}

/// [`horde_step_throughput`] of one group of `demons` with the learning
/// diagnostics on ([`horde::horde::Horde::enable_diagnostics`]: two Q reads
/// per demon and step besides the update).
pub fn diagnostics_throughput(demons: usize, budget: Duration) -> Result<f64, HordeError> {
    hordes_step_throughput(&[grouped_config(1, demons)], true, budget)
}

/// The alternative to learner groups: the groups of [`grouped_config`]`(groups,
/// demons)` as `groups` separate one-group Hordes, all stepped on the same
/// transitions in turn (each computes its own features and potentials), as
/// demon-updates per second over all of them.
pub fn separate_hordes_throughput(
    groups: usize,
    demons: usize,
    budget: Duration,
) -> Result<f64, HordeError> {
    let groups = groups.max(1);
    let configs: Vec<String> = (0..groups)
        .map(|g| config_of_groups(&[group_lambda(g, groups)], demons))
        .collect();
    hordes_step_throughput(&configs, false, budget)
}

/// Steps the Hordes of `configs` in lockstep on a recorded uniform-random
/// Mountain Car trajectory (see [`horde_step_throughput`]).
fn hordes_step_throughput(
    configs: &[String],
    diagnostics: bool,
    budget: Duration,
) -> Result<f64, HordeError> {
    let mut hordes = Vec::with_capacity(configs.len());
    let mut total = 0;
    for text in configs {
        let config = ExperimentConfig::from_toml_str(text, "horde_step")?;
        let exp = Experiment::from_config(config, "horde_step")?;
        total += exp.demons().len();
        let mut h = exp.new_horde();
        if diagnostics {
            h.enable_diagnostics();
        }
        hordes.push(h);
    }
    let (start_obs, steps) = mountain_car_trajectory(20_000, 2000)?;
    for h in &mut hordes {
        h.begin_episode(&start_obs)?;
    }
    let mut at = 0;
    let mut run = |hordes: &mut [horde::horde::Horde], n: usize| -> Result<(), HordeError> {
        for _ in 0..n {
            let (a, r, next, terminal, last) = steps[at];
            for h in hordes.iter_mut() {
                h.learn(a, 1.0 / 3.0, r, &next, terminal)?;
                if last {
                    h.begin_episode(&start_obs)?;
                }
            }
            at = (at + 1) % steps.len();
        }
        Ok(())
    };
    run(&mut hordes, 3000)?;
    let chunk = (200_000 / total.max(1)).clamp(16, 20_000);
    let start = Instant::now();
    let (mut best, mut chunks) = (0.0f64, 0);
    while chunks < 3 || start.elapsed() < budget {
        let t0 = Instant::now();
        run(&mut hordes, chunk)?;
        best = best.max((chunk * total) as f64 / t0.elapsed().as_secs_f64().max(1e-9));
        chunks += 1;
    }
    Ok(best)
}

/// The cost of learner groups: `horde_step` records (demon-updates/s of a
/// whole Horde step) for one group of 31 demons (the unit the groups are
/// made of), one group of 124, 4 groups × 31 in one Horde, and the same 4
/// groups as 4 separate Hordes stepped on the same transitions, on the
/// Mountain Car features.
pub fn group_table(quick: bool) -> Result<Vec<BenchRecord>, HordeError> {
    let budget = Duration::from_millis(if quick { 100 } else { 800 });
    let mut out = Vec::new();
    for (groups, demons, separate) in [
        (1usize, 31usize, false),
        (1, 124, false),
        (4, 31, false),
        (4, 31, true),
    ] {
        let learner = if separate {
            format!("gq_lambda x{groups} separate Hordes")
        } else {
            format!(
                "gq_lambda x{groups} group{}",
                if groups > 1 { "s" } else { "" }
            )
        };
        let per_second = if separate {
            separate_hordes_throughput(groups, demons, budget)?
        } else {
            horde_step_throughput(groups, demons, budget)?
        };
        out.push(BenchRecord {
            what: "horde_step".into(),
            learner,
            features: MOUNTAIN_CAR_FEATURES.into(),
            demons: groups * demons,
            per_second,
            unit: "demon-updates/s".into(),
            threads: 1,
            roofline: None,
        });
    }
    // the learning diagnostics' cost when on (off, it is the 1 x 124 row)
    out.push(BenchRecord {
        what: "horde_step".into(),
        learner: "gq_lambda x1 group, diagnostics on".into(),
        features: MOUNTAIN_CAR_FEATURES.into(),
        demons: 124,
        per_second: diagnostics_throughput(124, budget)?,
        unit: "demon-updates/s".into(),
        threads: 1,
        roofline: None,
    });
    Ok(out)
}

/// The paper's full Mountain Car suite (embedded, so `horde bench` works
/// from any directory).
pub const MOUNTAIN_CAR_SUITE: &str =
    include_str!("../../experiments/paper/mountain_car_suite.toml");

/// Times a slice of the paper's Mountain Car suite on `threads` threads (10
/// runs per thread, or one with `quick`) and projects its 1000 runs.
pub fn suite(quick: bool, threads: usize) -> Result<Vec<BenchRecord>, HordeError> {
    let config = ExperimentConfig::from_toml_str(MOUNTAIN_CAR_SUITE, "mountain_car_suite.toml")?;
    let total_runs = config.protocol.runs;
    let experiment = Experiment::from_config(config, "mountain_car_suite.toml")?;
    let threads = threads.max(1);
    let n = if quick { threads } else { 10 * threads };
    let runs: Vec<usize> = (0..n).collect();
    let mut steps = 0u64;
    let start = Instant::now();
    experiment.run_many(&runs, threads, &mut |r| {
        steps += r.learning_steps;
        Ok(())
    })?;
    let secs = start.elapsed().as_secs_f64();
    let demons = experiment.demons().len();
    let record = |what: &str, per_second: f64, unit: String| BenchRecord {
        what: what.into(),
        learner: "gq_lambda".into(),
        features: MOUNTAIN_CAR_FEATURES.into(),
        demons,
        per_second,
        unit,
        threads,
        roofline: None,
    };
    Ok(vec![
        record("suite_runs", n as f64 / secs, "runs/s".into()),
        record(
            "suite_demon_updates",
            steps as f64 * demons as f64 / secs,
            "demon-updates/s (incl. evaluation)".into(),
        ),
        record(
            "suite_projected",
            secs / n as f64 * total_runs as f64,
            format!("seconds for {total_runs} runs on {threads} threads"),
        ),
    ])
}

/// Formats records as an aligned text table.
pub fn format_table(records: &[BenchRecord]) -> String {
    let mut s = format!(
        "{:<16} {:<22} {:<22} {:>6} {:>7} {:>14}  {:<10} {}\n",
        "what", "learner", "features", "demons", "threads", "value", "roofline", "unit"
    );
    for r in records {
        s.push_str(&format!(
            "{:<16} {:<22} {:<22} {:>6} {:>7} {:>14}  {:<10} {}\n",
            r.what,
            r.learner,
            r.features,
            r.demons,
            r.threads,
            format_value(r.per_second),
            r.roofline
                .map_or(String::new(), |f| format!("{:.0}%", 100.0 * f)),
            r.unit
        ));
    }
    s
}

fn format_value(v: f64) -> String {
    if v >= 1e6 {
        format!("{:.2}e6", v / 1e6)
    } else if v >= 1e4 {
        format!("{:.0}", v)
    } else {
        format!("{:.2}", v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mountain_car_stream_is_the_paper_task_through_the_paper_coder() {
        let s = mountain_car_stream(3000, 500).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((s.num_features, s.num_active, s.num_actions), (1210, 10, 3));
        assert_eq!(s.steps.len(), 3000);
        // No goal in 3000 random steps: six time-outs of 500.
        assert_eq!(s.steps.iter().filter(|st| st.last).count(), 6);
        for st in &s.steps {
            let x = s.features(st.obs);
            assert!(x.iter().enumerate().all(|(t, &i)| i / 121 == t));
            assert_eq!(st.reward, -1.0);
            // the paper's potentials are in [0, 1]
            assert!(s
                .potentials(st.next)
                .iter()
                .all(|p| (0.0..=1.0).contains(p)));
        }
        // Consecutive observations share most tiles (the car moves slowly).
        let shared = s
            .features(s.steps[10].obs)
            .iter()
            .zip(s.features(s.steps[10].next))
            .filter(|(a, b)| a == b)
            .count();
        assert!(shared >= 5, "{shared}");
    }

    #[test]
    fn the_cart_pole_stream_has_drops_and_negative_potentials() {
        let s = cart_pole_stream(2000, 1000).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((s.num_active, s.num_actions, s.num_potentials), (10, 2, 2));
        assert!(s.steps.iter().any(|st| st.terminal));
        assert!(s.phi.iter().all(|p| (-1.0..=0.0).contains(p)));
    }

    #[test]
    fn grouped_configs_have_the_asked_groups_and_demons() {
        for (groups, demons) in [(1, 31), (4, 31), (1, 124), (2, 5)] {
            let text = grouped_config(groups, demons);
            let cfg = ExperimentConfig::from_toml_str(&text, "g").unwrap_or_else(|e| panic!("{e}"));
            let exp = Experiment::from_config(cfg, "g").unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(exp.learners().len(), groups);
            assert_eq!(exp.demons().len(), groups * demons);
            assert!(
                horde_step_throughput(groups, demons, Duration::from_millis(2)).unwrap_or(0.0)
                    > 0.0
            );
            assert!(
                separate_hordes_throughput(groups, demons, Duration::from_millis(2)).unwrap_or(0.0)
                    > 0.0
            );
            assert!(diagnostics_throughput(demons, Duration::from_millis(2)).unwrap_or(0.0) > 0.0);
        }
        // the separate Hordes are the groups, one per config
        for g in 0..4 {
            let one = config_of_groups(&[group_lambda(g, 4)], 31);
            let all = grouped_config(4, 31);
            let lambda = format!("lambda = {}\n", group_lambda(g, 4));
            assert!(one.contains(&lambda) && all.contains(&lambda));
        }
    }

    #[test]
    fn demon_set_rewards() {
        let d = DemonSet::new(4, 3);
        let mut r = [0.0; 4];
        d.rewards(-1.0, 0.5, &[0.2, 0.4, 0.6], &[1.0, 1.0, 1.0], false, &mut r);
        assert_eq!(r[0], -1.0);
        assert!((r[1] - (-1.0 + 1.0 * (0.5 - 0.2))).abs() < 1e-12);
        d.rewards(-1.0, 0.5, &[0.2, 0.4, 0.6], &[1.0, 1.0, 1.0], true, &mut r);
        assert!((r[2] - (-1.0 - d.scale[2] * 0.4)).abs() < 1e-12);
        assert!(format_table(&[]).starts_with("what"));
    }

    #[test]
    fn a_learner_replays_a_stream() {
        let s = mountain_car_stream(500, 200).unwrap_or_else(|e| panic!("{e}"));
        let spec = paper_learner("tdc", Layout::Batched).unwrap_or_else(|| panic!("tdc"));
        let mut w = Warm::new(spec.as_ref(), &s, 3);
        w.step(&s, 100);
        let mut q = [0.0; 3];
        w.learner.q_values(1, s.features(0), &mut q);
        assert!(q.iter().any(|&v| v != 0.0));
        assert!(learner_throughput(spec.as_ref(), &s, 3, Duration::from_millis(5)) > 0.0);
    }
}
