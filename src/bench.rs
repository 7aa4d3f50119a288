//! Benchmark workloads: the library side of `horde bench` and of the
//! `benches/` harness (and the Mountain Car stream the learner equivalence
//! tests replay).
//!
//! The core crate cannot depend on the Mountain Car plugin, so this module
//! carries the three lines of Mountain Car dynamics it needs
//! ([`MountainCarDynamics`], the paper's task: start `(−0.5, 0)`, goal
//! `x ≥ 0.6`) and the paper's potentials in closed form. The features are
//! the real [`TileCoder`] of the paper's setting (10 tilings of 10×10 over
//! `[−1.2, 0.6] × [−0.07, 0.07]`, uniform offsets: 1210 state features per
//! action, 3 actions).
//!
//! A learner benchmark replays a [`Recorded`] stream of uniform-random
//! behaviour through [`OffPolicyLearner::update`], computing every demon's
//! shaped reward per step as the Horde does; only that loop is timed.
//! Nothing here is timed inside unit tests.

use crate::env::Environment;
use crate::error::Diagnostics;
use crate::features::{FeatureMap, TileCoder};
use crate::learner::{
    GqLambda, Layout, LearnerShape, OffPolicyLearner, Precision, Tdc, Transition,
};
use crate::rng::{run_rng, Stream};
use crate::space::{Dimension, ObservationSpace};
use rand::RngExt;
use serde::Serialize;
use std::time::{Duration, Instant};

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
}

/// The paper's Mountain Car dynamics (Sutton & Barto; the Horde paper's
/// goal `x ≥ 0.6`), inline so the core crate can drive real transitions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MountainCarDynamics {
    /// Position `x ∈ [−1.2, 0.6]`.
    pub x: f64,
    /// Velocity `v ∈ [−0.07, 0.07]`.
    pub v: f64,
    /// The goal position (terminal when `x ≥ goal`).
    pub goal: f64,
}

impl MountainCarDynamics {
    /// At the start state `(−0.5, 0)` with the paper's goal `0.6`.
    pub fn new() -> Self {
        Self {
            x: -0.5,
            v: 0.0,
            goal: 0.6,
        }
    }

    /// Back to the start state.
    pub fn reset(&mut self) {
        self.x = -0.5;
        self.v = 0.0;
    }

    /// One step with action 0 (reverse), 1 (coast) or 2 (forward); returns
    /// whether the goal was reached.
    #[inline]
    pub fn step(&mut self, action: usize) -> bool {
        self.v = (self.v + 0.001 * (action as f64 - 1.0) - 0.0025 * (3.0 * self.x).cos())
            .clamp(-0.07, 0.07);
        self.x = (self.x + self.v).clamp(-1.2, 0.6);
        if self.x <= -1.2 {
            self.v = 0.0;
        }
        self.x >= self.goal
    }

    /// The observation space `(position, velocity)`.
    pub fn space() -> ObservationSpace {
        ObservationSpace::new(vec![
            Dimension::new("position", -1.2, 0.6),
            Dimension::new("velocity", -0.07, 0.07),
        ])
    }

    /// The paper's potentials at `(x, v)`: Φ₁ = normalised position, Φ₂ =
    /// normalised height `(sin 3x + 1)/2`, Φ₃ = `(|v|/0.07)²`.
    pub fn potentials(x: f64, v: f64) -> [f64; 3] {
        let s = v / 0.07;
        [(x + 1.2) / 1.8, ((3.0 * x).sin() + 1.0) / 2.0, s * s]
    }
}

impl Default for MountainCarDynamics {
    fn default() -> Self {
        Self::new()
    }
}

/// The paper's Mountain Car tile coder (10 tilings of 10×10, uniform
/// offsets), bound to [`MountainCarDynamics::space`].
pub fn mountain_car_tile_coder() -> TileCoder {
    let mut coder = TileCoder::new(10, vec![10, 10]);
    let mut diag = Diagnostics::new();
    coder.bind(&MountainCarDynamics::space(), &mut diag);
    debug_assert!(diag.is_empty());
    coder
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

/// A recorded stream of uniform-random behaviour on Mountain Car: the
/// active features and potentials of every observation, and the
/// transitions between them.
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
    /// The three potentials per observation.
    pub phi: Vec<[f64; 3]>,
    /// The transitions, in order.
    pub steps: Vec<RecordedStep>,
}

impl Recorded {
    /// Records `steps` transitions of uniform-random behaviour on any
    /// environment through `features` (bound to its observation space),
    /// with episodes cut after `max_steps` steps, from the seed's behaviour
    /// stream. The rewards are the environment's; the three potentials of an
    /// observation are the squares of its first three dimensions normalised
    /// to their bounds (cycling if it has fewer), so that shaped demons
    /// disagree as in the paper's tasks. Fails if the feature map rejects
    /// an observation or the environment an action.
    pub fn from_env(
        env: &mut dyn Environment,
        features: &mut dyn FeatureMap,
        steps: usize,
        max_steps: usize,
        seed: u64,
    ) -> Result<Self, crate::error::HordeError> {
        let space = env.observation_space();
        let (nf, k) = (features.num_features(), features.num_active());
        let na = env.num_actions().max(1);
        let mut brng = run_rng(seed, 0, Stream::Behaviour);
        let mut erng = run_rng(seed, 0, Stream::Environment);
        let mut obs = vec![0.0; space.len()];
        let mut active = Vec::with_capacity((steps + steps / 8 + 8) * k);
        let mut phi = Vec::with_capacity(steps + steps / 8 + 8);
        let mut out = Vec::with_capacity(steps);
        let mut x = vec![0; k];
        let mut push = |obs: &[f64], active: &mut Vec<usize>, phi: &mut Vec<[f64; 3]>| {
            features.active(obs, &mut x)?;
            active.extend_from_slice(&x);
            let mut p = [0.0; 3];
            if !space.is_empty() {
                for (i, v) in p.iter_mut().enumerate() {
                    let d = i % space.len();
                    let u = space.dim(d).normalise(obs[d]);
                    *v = u * u;
                }
            }
            phi.push(p);
            Ok::<usize, crate::error::HordeError>(phi.len() - 1)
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
            phi,
            steps: out,
        })
    }

    /// Records `steps` transitions of uniform-random behaviour with episodes
    /// cut after `max_steps` steps (time-outs, not terminal) and the goal at
    /// `goal` (0.6 is the paper's task), from the seed's behaviour stream.
    pub fn mountain_car(steps: usize, max_steps: usize, goal: f64, seed: u64) -> Self {
        let mut coder = mountain_car_tile_coder();
        let (nf, na_) = (coder.num_features(), coder.num_active());
        let mut rng = run_rng(seed, 0, Stream::Behaviour);
        let mut env = MountainCarDynamics::new();
        env.goal = goal;
        let mut active = Vec::with_capacity((steps + steps / 8 + 8) * na_);
        let mut phi = Vec::with_capacity(steps + steps / 8 + 8);
        let mut out = Vec::with_capacity(steps);
        let mut x = vec![0; na_];
        let mut push = |env: &MountainCarDynamics, active: &mut Vec<usize>, phi: &mut Vec<_>| {
            // Observations stay within the bounds, so this never fails.
            let ok = coder.active(&[env.x, env.v], &mut x).is_ok();
            debug_assert!(ok);
            active.extend_from_slice(&x);
            phi.push(MountainCarDynamics::potentials(env.x, env.v));
            phi.len() - 1
        };
        let mut cur = push(&env, &mut active, &mut phi);
        let mut in_episode = 0;
        while out.len() < steps {
            let a = rng.random_range(0..3usize);
            let terminal = env.step(a);
            let next = push(&env, &mut active, &mut phi);
            in_episode += 1;
            let last = terminal || in_episode >= max_steps;
            out.push(RecordedStep {
                obs: cur,
                next,
                action: a,
                reward: -1.0,
                terminal,
                last,
            });
            if last {
                env.reset();
                in_episode = 0;
                cur = push(&env, &mut active, &mut phi);
            } else {
                cur = next;
            }
        }
        Self {
            num_features: nf,
            num_active: na_,
            num_actions: 3,
            active,
            phi,
            steps: out,
        }
    }

    /// The active features of observation `i`.
    pub fn features(&self, i: usize) -> &[usize] {
        &self.active[i * self.num_active..(i + 1) * self.num_active]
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
/// `(d − 1) mod 3` at a scale spread log-uniformly over `[1, 1000]` (so every
/// demon differs, at any count).
#[derive(Clone, Debug)]
pub struct DemonSet {
    /// Per demon: the potential (`None`: unshaped).
    pub potential: Vec<Option<usize>>,
    /// Per demon: the scale.
    pub scale: Vec<f64>,
}

impl DemonSet {
    /// `n` demons as described above.
    pub fn new(n: usize) -> Self {
        let mut potential = Vec::with_capacity(n);
        let mut scale = Vec::with_capacity(n);
        for d in 0..n {
            if d == 0 {
                potential.push(None);
                scale.push(0.0);
            } else {
                potential.push(Some((d - 1) % 3));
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
        phi: &[f64; 3],
        phi_next: &[f64; 3],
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
/// wrapping around) into `learner`, with `demons`' rewards; returns the
/// index to continue from. `rewards` is scratch of length `demons.len()`.
pub fn replay(
    learner: &mut dyn OffPolicyLearner,
    stream: &Recorded,
    demons: &DemonSet,
    rewards: &mut [f64],
    from: usize,
    steps: usize,
) -> usize {
    let gamma = learner.gamma();
    let n = stream.steps.len();
    let mut i = from;
    for _ in 0..steps {
        let st = stream.steps[i];
        demons.rewards(
            st.reward,
            gamma,
            &stream.phi[st.obs],
            &stream.phi[st.next],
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
/// γ = 0.99, λ = 0.4) and TDC with the same steps, in either layout.
pub fn paper_learner(name: &str, layout: Layout) -> Option<Box<dyn OffPolicyLearner>> {
    paper_learner_with(name, layout, Precision::F64)
}

/// [`paper_learner`] with the given weight precision (`F32` needs
/// `Layout::Batched`).
pub fn paper_learner_with(
    name: &str,
    layout: Layout,
    precision: Precision,
) -> Option<Box<dyn OffPolicyLearner>> {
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

/// Demon-updates per second of `learner` with `num_demons` demons on
/// `stream`: a warm-up of a few thousand steps (so the weights are no longer
/// all tied), then chunks of about 10 ms of steps until `budget` has elapsed
/// (at least three chunks). Returns the rate of the **fastest** chunk: on a
/// shared machine the others are slowed by other work, never sped up.
pub fn learner_throughput(
    learner: &mut dyn OffPolicyLearner,
    stream: &Recorded,
    num_demons: usize,
    budget: Duration,
) -> f64 {
    let demons = DemonSet::new(num_demons);
    learner.init(stream.shape(num_demons));
    learner.start_episode();
    let mut rewards = vec![0.0; num_demons];
    let warm = (2_000_000 / num_demons.max(1)).clamp(200, 5_000);
    let mut at = replay(learner, stream, &demons, &mut rewards, 0, warm);
    // ~10 ms per chunk at ~1e7 demon-updates/s.
    let chunk = (100_000 / num_demons.max(1)).clamp(16, 20_000);
    let start = Instant::now();
    let mut best = 0.0f64;
    let mut chunks = 0;
    while chunks < 3 || start.elapsed() < budget {
        let t0 = Instant::now();
        at = replay(learner, stream, &demons, &mut rewards, at, chunk);
        let secs = t0.elapsed().as_secs_f64().max(1e-9);
        best = best.max(chunk as f64 * num_demons as f64 / secs);
        chunks += 1;
    }
    best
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

/// Tile-coder evaluations per second (the features of one observation) on
/// the paper's Mountain Car coder.
pub fn tile_coder_throughput(budget: Duration) -> f64 {
    let mut coder = mountain_car_tile_coder();
    let mut x = vec![0; coder.num_active()];
    let mut env = MountainCarDynamics::new();
    let mut rng = run_rng(0, 0, Stream::Behaviour);
    let start = Instant::now();
    let mut n = 0u64;
    let mut sink = 0usize;
    loop {
        for _ in 0..4096 {
            if env.step(rng.random_range(0..3usize)) {
                env.reset();
            }
            if coder.active(&[env.x, env.v], &mut x).is_ok() {
                sink = sink.wrapping_add(x[0]);
            }
        }
        n += 4096;
        if start.elapsed() >= budget {
            break;
        }
    }
    std::hint::black_box(sink);
    n as f64 / start.elapsed().as_secs_f64()
}

/// The demon counts of the throughput table.
pub const DEMON_COUNTS: [usize; 6] = [1, 16, 64, 256, 1024, 4096];

/// The Mountain Car feature set's name in [`BenchRecord::features`].
pub const MOUNTAIN_CAR_FEATURES: &str = "mountain_car_10x10x10";

/// The learner table on Mountain Car features: TDC and GQ(λ), both layouts,
/// at every count of [`DEMON_COUNTS`], plus the inline dynamics' and the
/// tile coder's rates and each learner's state bytes per demon. `quick`
/// shortens every measurement (~0.1 s instead of ~0.6 s).
pub fn mountain_car_learner_table(quick: bool) -> Vec<BenchRecord> {
    let budget = Duration::from_millis(if quick { 100 } else { 600 });
    let stream = Recorded::mountain_car(50_000, 2000, 0.6, 2015);
    let mut out = learner_table(&stream, MOUNTAIN_CAR_FEATURES, &DEMON_COUNTS, budget);
    out.push(BenchRecord {
        what: "tile_coder".into(),
        learner: "-".into(),
        features: MOUNTAIN_CAR_FEATURES.into(),
        demons: 0,
        per_second: tile_coder_throughput(budget),
        unit: "observations/s".into(),
    });
    out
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
                let Some(mut learner) = paper_learner_with(name, layout, precision) else {
                    continue;
                };
                let rate = learner_throughput(learner.as_mut(), stream, nd, budget);
                out.push(BenchRecord {
                    what: "learner_update".into(),
                    learner: label.clone(),
                    features: features.into(),
                    demons: nd,
                    per_second: rate,
                    unit: "demon-updates/s".into(),
                });
                if nd == 16 {
                    out.push(BenchRecord {
                        what: "state_bytes".into(),
                        learner: label.clone(),
                        features: features.into(),
                        demons: nd,
                        per_second: learner.state_bytes_per_demon() as f64,
                        unit: "bytes/demon".into(),
                    });
                }
            }
        }
    }
    out
}

/// Formats records as an aligned text table.
pub fn format_table(records: &[BenchRecord]) -> String {
    let mut s = format!(
        "{:<16} {:<22} {:<22} {:>6} {:>14}  {}\n",
        "what", "learner", "features", "demons", "value", "unit"
    );
    for r in records {
        s.push_str(&format!(
            "{:<16} {:<22} {:<22} {:>6} {:>14}  {}\n",
            r.what,
            r.learner,
            r.features,
            r.demons,
            format_value(r.per_second),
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
    use crate::env::{check_action, StepOutcome};
    use crate::error::EnvError;
    use rand::Rng;
    use serde::Deserialize;

    /// A corridor of 4 cells: action 1 right, 0 left; reward -2 per step,
    /// terminal at the right end.
    #[derive(Clone, Debug, Serialize, Deserialize)]
    struct Corridor {
        #[serde(skip)]
        pos: usize,
    }

    #[typetag::serde(name = "bench_test_corridor")]
    impl Environment for Corridor {
        fn observation_space(&self) -> ObservationSpace {
            ObservationSpace::new(vec![Dimension::new("pos", 0.0, 4.0)])
        }
        fn num_actions(&self) -> usize {
            2
        }
        fn reset(&mut self, _rng: &mut dyn Rng, obs: &mut [f64]) {
            self.pos = 0;
            obs[0] = 0.0;
        }
        fn step(
            &mut self,
            action: usize,
            _rng: &mut dyn Rng,
            obs: &mut [f64],
        ) -> Result<StepOutcome, EnvError> {
            check_action(action, 2)?;
            self.pos = if action == 1 {
                self.pos + 1
            } else {
                self.pos.saturating_sub(1)
            };
            obs[0] = self.pos as f64;
            Ok(StepOutcome {
                reward: -2.0,
                terminated: self.pos == 4,
            })
        }
    }

    #[test]
    fn a_stream_recorded_from_any_environment() {
        let mut env = Corridor { pos: 0 };
        let mut coder = TileCoder::new(2, vec![4]);
        let mut diag = Diagnostics::new();
        coder.bind(&env.observation_space(), &mut diag);
        assert!(diag.is_empty());
        let s =
            Recorded::from_env(&mut env, &mut coder, 400, 6, 3).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((s.num_active, s.num_actions, s.steps.len()), (2, 2, 400));
        let mut pos = 0.0f64;
        for (i, st) in s.steps.iter().enumerate() {
            assert_eq!(st.reward, -2.0);
            assert!(st.action < 2);
            assert_eq!(s.features(st.obs).len(), 2);
            // Φ = (pos / 4)² for each of the three potentials (one dimension).
            let p = s.phi[st.next];
            assert!(p.iter().all(|&v| (0.0..=1.0).contains(&v) && v == p[0]));
            let next = 4.0 * p[0].sqrt();
            let expect = if st.action == 1 {
                pos + 1.0
            } else {
                (pos - 1.0).max(0.0)
            };
            assert!((next - expect).abs() < 1e-12, "step {i}");
            assert_eq!(st.terminal, next == 4.0);
            assert!(st.last || !st.terminal);
            pos = if st.last { 0.0 } else { next };
        }
        assert!(
            s.steps.iter().any(|st| st.last && !st.terminal),
            "time-outs"
        );
        // Through a learner, as the bench replays it.
        let mut gq = GqLambda::new(0.1, 0.01, 0.9, 0.5);
        let rate = learner_throughput(&mut gq, &s, 3, Duration::from_millis(5));
        assert!(rate > 0.0);
    }

    #[test]
    fn recorded_stream_is_real_mountain_car() {
        let s = Recorded::mountain_car(3000, 500, 0.6, 1);
        assert_eq!((s.num_features, s.num_active, s.num_actions), (1210, 10, 3));
        assert_eq!(s.steps.len(), 3000);
        assert_eq!(s.steps.iter().filter(|st| st.last).count(), 6);
        for st in &s.steps {
            let x = s.features(st.obs);
            assert!(x.iter().enumerate().all(|(t, &i)| i / 121 == t));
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
    fn demon_set_rewards() {
        let d = DemonSet::new(4);
        let mut r = [0.0; 4];
        d.rewards(-1.0, 0.5, &[0.2, 0.4, 0.6], &[1.0, 1.0, 1.0], false, &mut r);
        assert_eq!(r[0], -1.0);
        assert!((r[1] - (-1.0 + 1.0 * (0.5 - 0.2))).abs() < 1e-12);
        d.rewards(-1.0, 0.5, &[0.2, 0.4, 0.6], &[1.0, 1.0, 1.0], true, &mut r);
        assert!((r[2] - (-1.0 - d.scale[2] * 0.4)).abs() < 1e-12);
        assert!(format_table(&[]).starts_with("what"));
    }
}
