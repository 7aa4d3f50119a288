//! The Horde: many demons learning from one stream of experience.
//!
//! Per step, everything that does not depend on the demon is computed once:
//! the features of `s'`, each potential's `Φ(s')`, the behaviour
//! probability. Only the reward differs per demon:
//! `r_d = r + c_d·(γ_d Φ_d(s') − Φ_d(s))` (with `Φ(terminal) = 0` by
//! default), `γ_d` the discount of the demon's own learner.
//!
//! The demons are partitioned among one or more **learner runtimes**
//! (learner groups: every demon of a group shares its learner's type and
//! hyper-parameters, and the group's runtime updates all of them in one
//! call, in its own layout). Groups never interact: a demon's weights are
//! those it would have in a Horde of its own learner alone. An ensemble reads
//! its members' action values group by group, in one
//! [`OffPolicyLearner::q_members`] pass per group.
//!
//! **Threads.** A Horde built for several threads
//! ([`Horde::with_learners_threads`]) splits every group whose spec allows it
//! ([`LearnerSpec::splits_demons`]) into one chunk of consecutive demons per
//! thread ([`chunk_sizes`]), each its own runtime, and updates the chunks in
//! parallel within each step (the features, potentials and behaviour
//! probability are computed once, before): chunk `j` of every group on
//! thread `j`, the calling thread doing chunk 0 and persistent worker
//! threads the others. A worker waits for the next step spinning (a step
//! hand-over then costs well under a microsecond) and parks after
//! [`SPIN_BEFORE_PARK`] without one (during evaluations), so an idle
//! Horde does not hold a core. Since each demon's arithmetic is its own, every demon's weights,
//! action values and curves are the same bits on any number of threads; the
//! per-demon API and the checkpointed state (one per group, the chunks'
//! concatenated) do not depend on it either.

use crate::error::FeatureError;
use crate::features::FeatureMap;
use crate::gvf::{Cumulant, LearnedPotential, PredictionDemon, TargetPolicy};
use crate::learner::{LearnerShape, LearnerSpec, OffPolicyLearner, Transition};
use crate::potential::{shaping as shaping_of, Potential, TerminalPotential};
use crate::voting::{argmax_random_ties, VotingRule};
use rand::Rng;
use std::ops::{Deref, DerefMut, Range};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

/// How long a Horde's worker thread spins waiting for the next step
/// before it parks (see the module documentation).
pub const SPIN_BEFORE_PARK: Duration = Duration::from_micros(500);

/// A chunk of a split learner group holds a whole multiple of this many
/// demons (but the last): 16 f64 or f32 columns are whole 64-byte vectors,
/// so splitting adds no padding columns but in the last chunk.
pub const CHUNK_DEMONS: usize = 16;

/// The sizes of the consecutive chunks a learner group of `n` demons is
/// split into on `threads` threads: at most `threads` chunks, as even as
/// whole multiples of [`CHUNK_DEMONS`] allow (the last takes the rest), at
/// least one; `[n]` on one thread or for at most `CHUNK_DEMONS` demons.
pub fn chunk_sizes(n: usize, threads: usize) -> Vec<usize> {
    let units = n.div_ceil(CHUNK_DEMONS).max(1);
    let t = threads.clamp(1, units);
    if t == 1 {
        return vec![n];
    }
    let (q, r) = (units / t, units % t);
    let mut out = Vec::with_capacity(t);
    let mut left = n;
    for i in 0..t {
        let size = ((q + usize::from(i < r)) * CHUNK_DEMONS).min(left);
        if size > 0 {
            out.push(size);
        }
        left -= size;
    }
    out
}

/// One demon: which potential shapes its reward (none for the base
/// learner), at what scale, and which learner learns it.
#[derive(Clone, Debug, PartialEq)]
pub struct Demon {
    /// Unique name.
    pub name: String,
    /// Index into the Horde's potentials, or `None` for the unshaped learner.
    pub potential: Option<usize>,
    /// The scale `c`.
    pub scale: f64,
    /// Index of its learner (group) among the Horde's learner specs.
    pub learner: usize,
}

/// An ensemble: a voting rule over a subset of the demons.
#[derive(Clone, Debug)]
pub struct Ensemble {
    /// Unique name.
    pub name: String,
    /// Indices of the member demons.
    pub members: Vec<usize>,
    /// How the members' action values become one action.
    pub rule: Box<dyn VotingRule>,
}

/// A policy that can be evaluated: a demon's greedy policy or an ensemble.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PolicyRef {
    /// The greedy policy of demon `i` (ties broken at random).
    Demon(usize),
    /// The vote of ensemble `i`.
    Ensemble(usize),
}

/// A learner runtime and its demons' rewards of the last transition.
#[derive(Debug)]
struct Chunk {
    learner: Box<dyn OffPolicyLearner>,
    /// Per demon (column): its shaped reward of the last transition.
    rewards: Vec<f64>,
}

impl Chunk {
    /// Shapes every column's reward of the transition `t` (`t.rewards` is
    /// ignored), then updates the runtime.
    fn step(&mut self, gamma: f64, shaping: &[(Option<usize>, f64)], input: &StepInput) {
        for (r, &(potential, scale)) in self.rewards.iter_mut().zip(shaping) {
            *r = match potential {
                None => input.reward,
                Some(i) => {
                    input.reward
                        + scale
                            * shaping_of(
                                gamma,
                                input.phi[i],
                                input.phi_next[i],
                                input.terminated,
                                input.terminal_potential,
                            )
                }
            };
        }
        self.learner.update(&Transition {
            active: &input.x,
            action: input.action,
            behaviour_prob: input.behaviour_prob,
            rewards: &self.rewards,
            next_active: &input.x_next,
            terminal: input.terminated,
        });
    }
}

/// Where a block's runtime lives: with the Horde (updated on the calling
/// thread), or shared with the worker thread that updates it.
#[derive(Debug)]
enum Slot {
    Local(Chunk),
    Shared(Arc<Mutex<Chunk>>),
}

/// A read of a block's [`Chunk`] (a worker holds a shared one only while
/// it updates it, and the Horde waits for that, so this never blocks).
enum ChunkRef<'a> {
    Local(&'a Chunk),
    Shared(MutexGuard<'a, Chunk>),
}

impl Deref for ChunkRef<'_> {
    type Target = Chunk;
    fn deref(&self) -> &Chunk {
        match self {
            ChunkRef::Local(c) => c,
            ChunkRef::Shared(g) => g,
        }
    }
}

/// A write of a block's [`Chunk`].
enum ChunkMut<'a> {
    Local(&'a mut Chunk),
    Shared(MutexGuard<'a, Chunk>),
}

impl Deref for ChunkMut<'_> {
    type Target = Chunk;
    fn deref(&self) -> &Chunk {
        match self {
            ChunkMut::Local(c) => c,
            ChunkMut::Shared(g) => g,
        }
    }
}

impl DerefMut for ChunkMut<'_> {
    fn deref_mut(&mut self) -> &mut Chunk {
        match self {
            ChunkMut::Local(c) => c,
            ChunkMut::Shared(g) => g,
        }
    }
}

/// One learner runtime and the demons it learns: a learner group, or one
/// chunk of a split group.
#[derive(Debug)]
struct Block {
    slot: Slot,
    /// The discount of its learner (shaping uses it too).
    gamma: f64,
    /// The global indices of its demons, in column order.
    demons: Vec<usize>,
    /// Per demon (column): its potential and scale.
    shaping: Vec<(Option<usize>, f64)>,
}

impl Block {
    fn chunk(&self) -> ChunkRef<'_> {
        match &self.slot {
            Slot::Local(c) => ChunkRef::Local(c),
            Slot::Shared(m) => ChunkRef::Shared(m.lock().unwrap_or_else(PoisonError::into_inner)),
        }
    }

    /// A shared block's chunk through its lock (a local one's is
    /// [`Self::chunk_mut`]).
    fn chunk_mut_shared(&self) -> Option<MutexGuard<'_, Chunk>> {
        match &self.slot {
            Slot::Shared(m) => Some(m.lock().unwrap_or_else(PoisonError::into_inner)),
            Slot::Local(_) => None,
        }
    }

    fn chunk_mut(&mut self) -> ChunkMut<'_> {
        match &mut self.slot {
            Slot::Local(c) => ChunkMut::Local(c),
            Slot::Shared(m) => ChunkMut::Shared(m.lock().unwrap_or_else(PoisonError::into_inner)),
        }
    }
}

/// What every block's update needs of one transition (a copy for the
/// workers).
#[derive(Clone, Debug, Default)]
struct StepInput {
    x: Vec<usize>,
    x_next: Vec<usize>,
    phi: Vec<f64>,
    phi_next: Vec<f64>,
    action: usize,
    behaviour_prob: f64,
    reward: f64,
    terminated: bool,
    terminal_potential: TerminalPotential,
}

impl StepInput {
    /// `self = other` without allocating (the vectors keep their capacity;
    /// a derived `clone_from` would allocate).
    fn copy_from(&mut self, other: &StepInput) {
        self.x.clone_from(&other.x);
        self.x_next.clone_from(&other.x_next);
        self.phi.clone_from(&other.phi);
        self.phi_next.clone_from(&other.phi_next);
        self.action = other.action;
        self.behaviour_prob = other.behaviour_prob;
        self.reward = other.reward;
        self.terminated = other.terminated;
        self.terminal_potential = other.terminal_potential;
    }
}

/// What the Horde and its worker threads share.
#[derive(Debug, Default)]
struct Shared {
    input: Mutex<StepInput>,
    /// Steps posted so far.
    posted: AtomicU64,
    /// Block updates finished so far, summed over the workers.
    done: AtomicU64,
    shutdown: AtomicBool,
}

/// One worker thread: its handle and whether it is parked.
#[derive(Debug)]
struct Worker {
    handle: Option<std::thread::JoinHandle<()>>,
    parked: Arc<AtomicBool>,
}

/// The worker threads of a Horde on several threads.
#[derive(Debug)]
struct Workers {
    shared: Arc<Shared>,
    workers: Vec<Worker>,
}

/// A worker's own blocks: runtime, γ and per-column shaping.
type WorkerBlocks = Vec<(Arc<Mutex<Chunk>>, f64, Vec<(Option<usize>, f64)>)>;

impl Workers {
    /// Starts one worker per entry of `blocks` (those it updates); a
    /// worker that cannot start leaves its blocks `None` in `failed`.
    fn start(blocks: Vec<WorkerBlocks>) -> (Self, Vec<WorkerBlocks>) {
        let shared = Arc::new(Shared::default());
        let mut workers = Vec::new();
        let mut failed = Vec::new();
        for (i, mine) in blocks.into_iter().enumerate() {
            let parked = Arc::new(AtomicBool::new(false));
            let (sh, pk) = (Arc::clone(&shared), Arc::clone(&parked));
            let keep = mine.clone();
            let spawned = std::thread::Builder::new()
                .name(format!("horde-{}", i + 1))
                .spawn(move || worker_loop(&sh, &pk, &mine));
            match spawned {
                Ok(handle) => workers.push(Worker {
                    handle: Some(handle),
                    parked,
                }),
                Err(_) => failed.push(keep),
            }
        }
        (Self { shared, workers }, failed)
    }

    /// Posts a step (its input already written) and wakes parked workers.
    fn post(&self) {
        self.shared.posted.fetch_add(1, Ordering::SeqCst);
        for w in &self.workers {
            if w.parked.load(Ordering::SeqCst) {
                if let Some(h) = &w.handle {
                    h.thread().unpark();
                }
            }
        }
    }

    /// Waits until every worker has finished `blocks` block updates in all.
    fn wait(&self, blocks: u64) {
        let start = Instant::now();
        let mut spins = 0u32;
        while self.shared.done.load(Ordering::Acquire) < blocks {
            spins = spins.wrapping_add(1);
            if spins.is_multiple_of(1024) && start.elapsed() > Duration::from_millis(2) {
                std::thread::yield_now();
            } else {
                std::hint::spin_loop();
            }
        }
    }
}

impl Drop for Workers {
    fn drop(&mut self) {
        self.shared.shutdown.store(true, Ordering::SeqCst);
        for w in &mut self.workers {
            if let Some(h) = w.handle.take() {
                h.thread().unpark();
                let _ = h.join();
            }
        }
    }
}

/// Writes a block's rewards (by column) into the Horde's (by demon).
fn scatter(block_rewards: &[f64], demons: &[usize], rewards: &mut [f64]) {
    for (&r, &d) in block_rewards.iter().zip(demons) {
        rewards[d] = r;
    }
}

/// A worker thread: waits for each posted step (spinning, then parked),
/// updates its blocks, reports them done.
fn worker_loop(shared: &Shared, parked: &AtomicBool, mine: &WorkerBlocks) {
    let mut seen = 0u64;
    loop {
        let start = Instant::now();
        let mut spins = 0u32;
        loop {
            if shared.shutdown.load(Ordering::Acquire) {
                return;
            }
            if shared.posted.load(Ordering::Acquire) > seen {
                break;
            }
            spins = spins.wrapping_add(1);
            if spins.is_multiple_of(256) && start.elapsed() > SPIN_BEFORE_PARK {
                parked.store(true, Ordering::SeqCst);
                if shared.posted.load(Ordering::SeqCst) == seen
                    && !shared.shutdown.load(Ordering::SeqCst)
                {
                    std::thread::park();
                }
                parked.store(false, Ordering::SeqCst);
            } else {
                std::hint::spin_loop();
            }
        }
        seen += 1;
        {
            let input = shared.input.lock().unwrap_or_else(PoisonError::into_inner);
            for (chunk, gamma, shaping) in mine {
                chunk
                    .lock()
                    .unwrap_or_else(PoisonError::into_inner)
                    .step(*gamma, shaping, &input);
            }
        }
        shared.done.fetch_add(mine.len() as u64, Ordering::Release);
    }
}

/// The opt-in learning diagnostics of a Horde (see
/// [`Horde::enable_diagnostics`]): per demon, the sum of `|δ|` and the number
/// of transitions since the last [`Horde::take_diagnostics`], the Q values
/// of the transition in flight, and scratch for the Q reads.
#[derive(Clone, Debug, Default)]
struct TdStats {
    sum_abs: Vec<f64>,
    count: Vec<u64>,
    /// Per demon, `Q(s, a)` and `max_b Q(s′, b)` before the update.
    q_sa: Vec<f64>,
    max_next: Vec<f64>,
    q_s: Vec<f64>,
    q_next: Vec<f64>,
}

impl TdStats {
    /// Reads every demon's `Q(s, a)` and `max_b Q(s′, b)` (0 if `s′` is
    /// terminal) with the weights before the update. Out of line and cold,
    /// like [`Self::add`]: `learn` without diagnostics compiles as before.
    #[cold]
    #[inline(never)]
    fn read(
        &mut self,
        blocks: &[Block],
        x: &[usize],
        x_next: &[usize],
        action: usize,
        terminated: bool,
        na: usize,
    ) {
        for b in blocks {
            let n = b.demons.len() * na;
            let c = b.chunk();
            c.learner.q_all(x, &mut self.q_s[..n]);
            if !terminated {
                c.learner.q_all(x_next, &mut self.q_next[..n]);
            }
            for (col, &d) in b.demons.iter().enumerate() {
                self.q_sa[d] = self.q_s[col * na + action];
                self.max_next[d] = if terminated {
                    0.0
                } else {
                    self.q_next[col * na..(col + 1) * na]
                        .iter()
                        .copied()
                        .fold(f64::NEG_INFINITY, f64::max)
                };
            }
        }
    }

    /// Adds every demon's `|δ| = |r_d + γ·max_b Q(s′, b) − Q(s, a)|` of the
    /// transition [`Self::read`] saw, `rewards` its shaped rewards.
    #[cold]
    #[inline(never)]
    fn add(&mut self, blocks: &[Block], rewards: &[f64]) {
        for b in blocks {
            for &d in &b.demons {
                let delta = rewards[d] + b.gamma * self.max_next[d] - self.q_sa[d];
                self.sum_abs[d] += delta.abs();
                self.count[d] += 1;
            }
        }
    }
}

/// What [`Horde::take_diagnostics`] returns for one demon: the mean `|δ|`
/// over the transitions since the previous call and their number.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TdErrorStat {
    /// `Σ|δ| / steps` (NaN when `steps` is 0).
    pub mean_abs: f64,
    /// Transitions counted.
    pub steps: u64,
}

/// Where one ensemble's members live: per block, the members' columns and
/// their positions in the ensemble's member order.
#[derive(Clone, Debug)]
struct EnsembleParts {
    parts: Vec<(usize, Vec<usize>, Vec<usize>)>,
}

/// The demons of one run, their shared features and potentials, and the
/// learners that learn them.
#[derive(Debug)]
pub struct Horde {
    features: Box<dyn FeatureMap>,
    blocks: Vec<Block>,
    /// Per learner group (in spec order, groups without demons left out):
    /// its blocks, consecutive (one unless split over threads).
    groups: Vec<Range<usize>>,
    /// The worker threads that update the shared blocks (none on one
    /// thread), and the number of shared blocks.
    workers: Option<Workers>,
    shared_blocks: u64,
    /// Block updates the workers have been given so far.
    given: u64,
    /// Shared blocks the calling thread updates (their worker did not
    /// start).
    local_shared: Vec<usize>,
    /// The step's input for the workers (kept here between steps).
    input: StepInput,
    /// Per demon: (block, column).
    place: Vec<(usize, usize)>,
    potentials: Vec<Box<dyn Potential>>,
    demons: Vec<Demon>,
    ensembles: Vec<Ensemble>,
    ensemble_parts: Vec<EnsembleParts>,
    num_actions: usize,
    // per-step scratch, allocated once
    x: Vec<usize>,
    x_next: Vec<usize>,
    phi: Vec<f64>,
    phi_next: Vec<f64>,
    /// Every demon's reward of the last transition, in demon order.
    rewards: Vec<f64>,
    x_eval: Vec<usize>,
    q_eval: Vec<f64>,
    q_part: Vec<f64>,
    /// Per-feature parts of the members' Q values, for the ensembles whose
    /// rule reads them (empty when none does).
    q_parts: Vec<f64>,
    prefs: Vec<f64>,
    /// Prediction demons (GVFs); empty unless [`Horde::with_predictions`].
    predictions: Vec<PredictionDemon>,
    /// Learned potentials, in the potential slots after the hand-made ones.
    learned: Vec<LearnedPotential>,
    /// Per prediction demon: `γ(s)` of the current state, `ρ` of the
    /// current transition.
    pred_gamma: Vec<f64>,
    pred_rho: Vec<f64>,
    /// Opt-in learning diagnostics; `None` (the default) costs one branch per
    /// block and step.
    td_stats: Option<Box<TdStats>>,
}

impl Horde {
    /// Assembles a Horde of one learner from built parts (the feature map
    /// and potentials bound to the observation space): `spec` builds one
    /// runtime for every demon (zero weights), and shaping uses its γ.
    /// Every demon's `learner` must be 0.
    pub fn new(
        features: Box<dyn FeatureMap>,
        spec: &dyn LearnerSpec,
        potentials: Vec<Box<dyn Potential>>,
        demons: Vec<Demon>,
        ensembles: Vec<Ensemble>,
        terminal_potential: TerminalPotential,
        num_actions: usize,
    ) -> Self {
        Self::with_learners(
            features,
            &[spec],
            potentials,
            demons,
            ensembles,
            terminal_potential,
            num_actions,
        )
    }

    /// Assembles a Horde of several learners: each spec builds one runtime
    /// for the demons whose `learner` is its index (in demon order), and
    /// each demon is shaped with its own learner's γ. A spec that no demon
    /// uses builds nothing. Every demon's `learner` must index `specs` (an
    /// index beyond is read as the last spec).
    pub fn with_learners(
        features: Box<dyn FeatureMap>,
        specs: &[&dyn LearnerSpec],
        potentials: Vec<Box<dyn Potential>>,
        demons: Vec<Demon>,
        ensembles: Vec<Ensemble>,
        terminal_potential: TerminalPotential,
        num_actions: usize,
    ) -> Self {
        Self::with_learners_threads(
            1,
            features,
            specs,
            potentials,
            demons,
            ensembles,
            terminal_potential,
            num_actions,
        )
    }

    /// [`Self::with_learners`] on `threads` threads: every group whose spec
    /// [splits its demons](LearnerSpec::splits_demons) is built as one
    /// runtime per chunk of [`chunk_sizes`]`(demons, threads)`, chunk `j`
    /// updated by thread `j` in [`Self::learn`] (chunk 0 by the calling
    /// thread, the others by `threads − 1` worker threads the Horde starts
    /// and stops when dropped; see the module documentation). The results
    /// are the same bits as on one thread. A worker that the system cannot
    /// start leaves its chunks to the calling thread.
    #[allow(clippy::too_many_arguments)]
    pub fn with_learners_threads(
        threads: usize,
        features: Box<dyn FeatureMap>,
        specs: &[&dyn LearnerSpec],
        potentials: Vec<Box<dyn Potential>>,
        demons: Vec<Demon>,
        ensembles: Vec<Ensemble>,
        terminal_potential: TerminalPotential,
        num_actions: usize,
    ) -> Self {
        let threads = threads.max(1);
        let last = specs.len().saturating_sub(1);
        let mut place = vec![(0, 0); demons.len()];
        let mut blocks = Vec::new();
        let mut groups = Vec::new();
        // per block, the thread that updates it
        let mut owner = Vec::new();
        let mut for_workers: Vec<WorkerBlocks> = vec![Vec::new(); threads - 1];
        for (k, spec) in specs.iter().enumerate() {
            let ids: Vec<usize> = (0..demons.len())
                .filter(|&d| demons[d].learner.min(last) == k)
                .collect();
            if ids.is_empty() {
                continue;
            }
            let sizes = if spec.splits_demons() {
                chunk_sizes(ids.len(), threads)
            } else {
                vec![ids.len()]
            };
            let first = blocks.len();
            let mut at = 0;
            for (j, size) in sizes.into_iter().enumerate() {
                let chunk = ids[at..at + size].to_vec();
                at += size;
                let shape = LearnerShape {
                    num_features: features.num_features(),
                    num_active: features.num_active(),
                    num_actions,
                    num_demons: chunk.len(),
                };
                for (col, &d) in chunk.iter().enumerate() {
                    place[d] = (blocks.len(), col);
                }
                let shaping: Vec<(Option<usize>, f64)> = chunk
                    .iter()
                    .map(|&d| (demons[d].potential, demons[d].scale))
                    .collect();
                let c = Chunk {
                    learner: spec.build(shape),
                    rewards: vec![0.0; chunk.len()],
                };
                let slot = if j == 0 {
                    Slot::Local(c)
                } else {
                    let m = Arc::new(Mutex::new(c));
                    for_workers[j - 1].push((Arc::clone(&m), spec.gamma(), shaping.clone()));
                    Slot::Shared(m)
                };
                owner.push(j);
                blocks.push(Block {
                    slot,
                    gamma: spec.gamma(),
                    demons: chunk,
                    shaping,
                });
            }
            groups.push(first..blocks.len());
        }
        // Blocks a worker that could not start would update go to the
        // calling thread (through their lock).
        let mut local_shared = Vec::new();
        let live: Vec<WorkerBlocks> = for_workers.into_iter().filter(|w| !w.is_empty()).collect();
        let (workers, shared_blocks) = if live.is_empty() {
            (None, 0)
        } else {
            let (w, failed) = Workers::start(live);
            for f in &failed {
                for (m, _, _) in f {
                    if let Some(b) = blocks
                        .iter()
                        .position(|b| matches!(&b.slot, Slot::Shared(x) if Arc::ptr_eq(x, m)))
                    {
                        local_shared.push(b);
                    }
                }
            }
            let shared = owner.iter().filter(|&&o| o > 0).count() - local_shared.len();
            (Some(w), shared as u64)
        };
        let ensemble_parts = ensembles
            .iter()
            .map(|e| {
                let mut parts: Vec<(usize, Vec<usize>, Vec<usize>)> = Vec::new();
                for (pos, &m) in e.members.iter().enumerate() {
                    let (b, col) = place[m];
                    match parts.iter_mut().find(|p| p.0 == b) {
                        Some(p) => {
                            p.1.push(col);
                            p.2.push(pos);
                        }
                        None => parts.push((b, vec![col], vec![pos])),
                    }
                }
                EnsembleParts { parts }
            })
            .collect();
        let na = features.num_active();
        let max_members = ensembles
            .iter()
            .map(|e| e.members.len())
            .max()
            .unwrap_or(1)
            .max(1);
        let max_parts_members = ensembles
            .iter()
            .filter(|e| e.rule.uses_parts())
            .map(|e| e.members.len())
            .max()
            .unwrap_or(0);
        Self {
            q_parts: vec![0.0; max_parts_members * na * num_actions],
            x: vec![0; na],
            x_next: vec![0; na],
            x_eval: vec![0; na],
            phi: vec![0.0; potentials.len()],
            phi_next: vec![0.0; potentials.len()],
            rewards: vec![0.0; demons.len()],
            q_eval: vec![0.0; max_members * num_actions],
            q_part: vec![0.0; max_members * num_actions],
            prefs: vec![0.0; num_actions],
            predictions: Vec::new(),
            learned: Vec::new(),
            pred_gamma: Vec::new(),
            pred_rho: Vec::new(),
            td_stats: None,
            input: StepInput {
                x: vec![0; na],
                x_next: vec![0; na],
                phi: vec![0.0; potentials.len()],
                phi_next: vec![0.0; potentials.len()],
                behaviour_prob: 1.0,
                terminal_potential,
                ..StepInput::default()
            },
            local_shared,
            features,
            blocks,
            groups,
            workers,
            shared_blocks,
            given: 0,
            place,
            potentials,
            demons,
            ensembles,
            ensemble_parts,
            num_actions,
        }
    }

    /// The demons.
    pub fn demons(&self) -> &[Demon] {
        &self.demons
    }

    /// Adds a layer of prediction demons (GVFs) and learned potentials (see
    /// [`crate::gvf`]). Learned potential `j` fills potential slot
    /// `potentials.len() + j` (after the hand-made potentials): a demon
    /// shaped by it has `potential = Some(potentials.len() + j)`, and a
    /// [`Cumulant::Potential`] may read it. A [`LearnedPotential`] or
    /// [`TargetPolicy::Greedy`] must name an existing prediction, demon or
    /// ensemble. Without this call (or with two empty lists) the step loop
    /// is the plain Horde's: one branch per step.
    pub fn with_predictions(
        mut self,
        predictions: Vec<PredictionDemon>,
        learned: Vec<LearnedPotential>,
    ) -> Self {
        let slots = self.potentials.len() + learned.len();
        self.phi.resize(slots, 0.0);
        self.phi_next.resize(slots, 0.0);
        self.input.phi.resize(slots, 0.0);
        self.input.phi_next.resize(slots, 0.0);
        self.pred_gamma = vec![0.0; predictions.len()];
        self.pred_rho = vec![1.0; predictions.len()];
        self.predictions = predictions;
        self.learned = learned;
        self
    }

    /// The prediction demons.
    pub fn predictions(&self) -> &[PredictionDemon] {
        &self.predictions
    }

    /// Prediction demon `i`'s current prediction at `obs`.
    pub fn prediction(&mut self, i: usize, obs: &[f64]) -> Result<f64, FeatureError> {
        self.features.active(obs, &mut self.x_eval)?;
        Ok(self.predictions[i].learner.value(&self.x_eval))
    }

    /// The value of potential slot `slot` at the state the Horde is in (as
    /// computed on arrival there: see [`crate::gvf`]).
    pub fn current_potential(&self, slot: usize) -> Option<f64> {
        self.phi.get(slot).copied()
    }

    /// Writes the learned potentials' values at `active` into
    /// `out[potentials.len()..]`, with the current weights.
    fn learned_values(&mut self, next: bool) {
        let np = self.potentials.len();
        let na = self.num_actions;
        for (j, src) in self.learned.iter().enumerate() {
            let active = if next { &self.x_next } else { &self.x };
            let v = match *src {
                LearnedPotential::Prediction(i) => self.predictions[i].learner.value(active),
                LearnedPotential::Value(d) => {
                    let (b, col) = self.place[d];
                    let q = &mut self.q_eval[..na];
                    self.blocks[b].chunk().learner.q_values(col, active, q);
                    q.iter().copied().fold(f64::NEG_INFINITY, f64::max)
                }
            };
            if next {
                self.phi_next[np + j] = v;
            } else {
                self.phi[np + j] = v;
            }
        }
    }

    /// `π(action | s)` of a prediction demon's target policy at the current
    /// state `s` (features `x`), with the current weights.
    fn target_probability(
        &mut self,
        target: TargetPolicy,
        action: usize,
        behaviour_prob: f64,
    ) -> f64 {
        let na = self.num_actions;
        match target {
            TargetPolicy::Uniform => 1.0 / na as f64,
            TargetPolicy::Behaviour => behaviour_prob,
            TargetPolicy::Greedy(policy) => {
                match policy {
                    PolicyRef::Demon(d) => {
                        let (b, col) = self.place[d];
                        self.blocks[b]
                            .chunk()
                            .learner
                            .q_values(col, &self.x, &mut self.prefs);
                    }
                    PolicyRef::Ensemble(e) => self.ensemble_prefs(e, true),
                }
                let max = self.prefs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                let ties = self.prefs.iter().filter(|&&p| p == max).count().max(1);
                if self.prefs.get(action) == Some(&max) {
                    1.0 / ties as f64
                } else {
                    0.0
                }
            }
        }
    }

    /// Before the control update of a transition: the learned potentials
    /// at `s'` and each prediction demon's `ρ` at `s`.
    fn layer_before_update(&mut self, action: usize, behaviour_prob: f64) {
        if !self.learned.is_empty() {
            self.learned_values(true);
        }
        for i in 0..self.predictions.len() {
            let target = self.predictions[i].target;
            let pi = self.target_probability(target, action, behaviour_prob);
            self.pred_rho[i] = pi / behaviour_prob;
        }
    }

    /// After the control update: every prediction demon learns.
    fn learn_predictions(&mut self, reward: f64, next_obs: &[f64], terminated: bool) {
        for (i, p) in self.predictions.iter_mut().enumerate() {
            let c = match p.cumulant {
                Cumulant::Reward => reward,
                Cumulant::Observation(k) => next_obs.get(k).copied().unwrap_or(0.0),
                Cumulant::Potential(k) => self.phi_next.get(k).copied().unwrap_or(0.0),
                Cumulant::Constant(v) => v,
            };
            let gamma_next = if terminated {
                0.0
            } else {
                p.continuation(next_obs)
            };
            let rho = if p.drop_rho { 1.0 } else { self.pred_rho[i] };
            p.learner.update(
                &self.x,
                self.pred_gamma[i],
                rho,
                c,
                &self.x_next,
                gamma_next,
            );
            self.pred_gamma[i] = gamma_next;
        }
    }

    /// The ensembles.
    pub fn ensembles(&self) -> &[Ensemble] {
        &self.ensembles
    }

    /// Calls `f` on every learner runtime with the global indices of its
    /// demons in column order (demon `demons[c]` is the runtime's demon
    /// `c`): one per learner group, or, for a group split over threads, one
    /// per chunk (see [`Self::with_learners_threads`]).
    pub fn for_each_learner(&self, mut f: impl FnMut(&dyn OffPolicyLearner, &[usize])) {
        for b in &self.blocks {
            f(b.chunk().learner.as_ref(), &b.demons);
        }
    }

    /// The number of learner runtimes (see [`Self::for_each_learner`]).
    pub fn num_runtimes(&self) -> usize {
        self.blocks.len()
    }

    /// Number of actions.
    pub fn num_actions(&self) -> usize {
        self.num_actions
    }

    /// The discount γ demon `demon` learns and is shaped with.
    pub fn gamma(&self, demon: usize) -> f64 {
        self.blocks[self.place[demon].0].gamma
    }

    /// Weight vector `name` (see [`OffPolicyLearner::weight_names`]) of
    /// demon `demon`, action-major; `None` if its learner does not expose
    /// it or `demon` is out of range. Not the hot path (it allocates).
    pub fn weights(&self, name: &str, demon: usize) -> Option<Vec<f64>> {
        if demon >= self.demons.len() {
            return None;
        }
        let (b, col) = self.place[demon];
        let c = self.blocks[b].chunk();
        let mut out = vec![0.0; c.learner.shape().num_weights()];
        c.learner.read_weights(name, col, &mut out).then_some(out)
    }

    /// The names of the weight vectors of demon `demon`'s learner.
    pub fn weight_names(&self, demon: usize) -> &'static [&'static str] {
        match self.place.get(demon) {
            Some(&(b, _)) => self.blocks[b].chunk().learner.weight_names(),
            None => &[],
        }
    }

    /// Overwrites weight vector `name` of demon `demon` (see
    /// [`OffPolicyLearner::write_weights`]); false if refused.
    pub fn write_weights(&mut self, name: &str, demon: usize, values: &[f64]) -> bool {
        match self.place.get(demon) {
            Some(&(b, col)) => self.blocks[b]
                .chunk_mut()
                .learner
                .write_weights(name, col, values),
            None => false,
        }
    }

    /// The number of learner groups (specs with at least one demon): the
    /// states of [`Self::save_learner_states`].
    pub fn num_learner_groups(&self) -> usize {
        self.groups.len()
    }

    /// Every learner group's state ([`OffPolicyLearner::save_state`]), in
    /// spec order; a split group's chunks' states concatenated array by
    /// array, so that the states do not depend on the thread count. `None`
    /// if a runtime does not save its state.
    pub fn save_learner_states(&self) -> Option<Vec<crate::learner::LearnerState>> {
        self.groups
            .iter()
            .map(|r| {
                let mut merged: Option<crate::learner::LearnerState> = None;
                for b in &self.blocks[r.clone()] {
                    let s = b.chunk().learner.save_state()?;
                    match merged.as_mut() {
                        None => merged = Some(s),
                        Some(m) => {
                            if m.arrays.len() != s.arrays.len() {
                                return None;
                            }
                            for (into, (_, v)) in m.arrays.iter_mut().zip(s.arrays) {
                                into.1.extend_from_slice(&v);
                            }
                        }
                    }
                }
                merged
            })
            .collect()
    }

    /// Restores the state of learner group `k` (in the order of
    /// [`Self::save_learner_states`]) from a state it saved (on any number
    /// of threads); an error says what does not fit.
    pub fn load_learner_state(
        &mut self,
        k: usize,
        state: &crate::learner::LearnerState,
    ) -> Result<(), String> {
        let Some(r) = self.groups.get(k).cloned() else {
            return Err(format!("there is no learner {k}"));
        };
        if r.len() == 1 {
            return self.blocks[r.start].chunk_mut().learner.load_state(state);
        }
        let total: usize = self.blocks[r.clone()].iter().map(|b| b.demons.len()).sum();
        let mut at = 0;
        for b in &mut self.blocks[r] {
            let n = b.demons.len();
            let mut part = crate::learner::LearnerState::default();
            for (name, values) in &state.arrays {
                if values.len() % total != 0 {
                    return Err(format!(
                        "array `{name}` of {} values is not one vector per demon of {total} demons",
                        values.len()
                    ));
                }
                let per = values.len() / total;
                part.arrays
                    .push((name.clone(), values[at * per..(at + n) * per].to_vec()));
            }
            b.chunk_mut().learner.load_state(&part)?;
            at += n;
        }
        Ok(())
    }

    /// The first demon in index order that is not `skip`ped (one entry per
    /// demon) and whose primary weights hold a non-finite value or one of
    /// magnitude above `bound`, with that value (see
    /// [`OffPolicyLearner::find_unhealthy`]).
    pub fn find_unhealthy(&self, bound: f64, skip: &[bool]) -> Option<(usize, f64)> {
        let mut found: Option<(usize, f64)> = None;
        for b in &self.blocks {
            let local: Vec<bool> = b
                .demons
                .iter()
                .map(|&d| skip.get(d).copied().unwrap_or(false))
                .collect();
            let found_here = b.chunk().learner.find_unhealthy(bound, &local);
            if let Some((col, v)) = found_here {
                let d = b.demons[col];
                if found.is_none_or(|(f, _)| d < f) {
                    found = Some((d, v));
                }
            }
        }
        found
    }

    /// First prediction demon with a non-finite weight (θ or w) or one
    /// beyond `bound` in magnitude: `(prediction, offending value)`.
    pub fn find_unhealthy_prediction(&self, bound: f64) -> Option<(usize, f64)> {
        self.predictions.iter().enumerate().find_map(|(i, p)| {
            p.learner
                .theta()
                .iter()
                .chain(p.learner.w())
                .find(|v| !v.is_finite() || v.abs() > bound)
                .map(|&v| (i, v))
        })
    }

    /// Starts a learning episode at observation `obs` (clears traces).
    pub fn begin_episode(&mut self, obs: &[f64]) -> Result<(), FeatureError> {
        self.features.active(obs, &mut self.x)?;
        for (p, slot) in self.potentials.iter().zip(self.phi.iter_mut()) {
            *slot = p.value(obs);
        }
        for b in &mut self.blocks {
            b.chunk_mut().learner.start_episode();
        }
        if !self.predictions.is_empty() || !self.learned.is_empty() {
            self.learned_values(false);
            for (p, g) in self.predictions.iter_mut().zip(&mut self.pred_gamma) {
                p.learner.start_episode();
                *g = p.continuation(obs);
            }
        }
        Ok(())
    }

    /// Learns from the transition `(s, action, reward, s')`, where `s` is the
    /// observation of the previous call (or of `begin_episode`).
    /// `terminated` means `s'` is terminal; a time-out is not termination.
    pub fn learn(
        &mut self,
        action: usize,
        behaviour_prob: f64,
        reward: f64,
        next_obs: &[f64],
        terminated: bool,
    ) -> Result<(), FeatureError> {
        self.features.active(next_obs, &mut self.x_next)?;
        for (p, slot) in self.potentials.iter().zip(self.phi_next.iter_mut()) {
            *slot = p.value(next_obs);
        }
        let layer = !self.predictions.is_empty() || !self.learned.is_empty();
        if layer {
            self.layer_before_update(action, behaviour_prob);
        }
        if let Some(st) = self.td_stats.as_deref_mut() {
            st.read(
                &self.blocks,
                &self.x,
                &self.x_next,
                action,
                terminated,
                self.num_actions,
            );
        }
        let input = &mut self.input;
        // (no allocation: the lengths are those of the build, or of
        // `with_predictions`, which sizes these too)
        input.x.clone_from(&self.x);
        input.x_next.clone_from(&self.x_next);
        input.phi.clone_from(&self.phi);
        input.phi_next.clone_from(&self.phi_next);
        input.action = action;
        input.behaviour_prob = behaviour_prob;
        input.reward = reward;
        input.terminated = terminated;
        let rewards = &mut self.rewards;
        match &self.workers {
            None => {
                for b in &mut self.blocks {
                    if let Slot::Local(c) = &mut b.slot {
                        c.step(b.gamma, &b.shaping, input);
                        scatter(&c.rewards, &b.demons, rewards);
                    }
                }
            }
            Some(w) => {
                // The workers' copy of the input, then their go; the
                // calling thread meanwhile updates its own blocks.
                w.shared
                    .input
                    .lock()
                    .unwrap_or_else(PoisonError::into_inner)
                    .copy_from(input);
                w.post();
                self.given += self.shared_blocks;
                for b in &mut self.blocks {
                    if let Slot::Local(c) = &mut b.slot {
                        c.step(b.gamma, &b.shaping, input);
                        scatter(&c.rewards, &b.demons, rewards);
                    }
                }
                for &i in &self.local_shared {
                    let b = &self.blocks[i];
                    if let Some(mut c) = b.chunk_mut_shared() {
                        c.step(b.gamma, &b.shaping, input);
                    }
                }
                w.wait(self.given);
                for b in &self.blocks {
                    if let Slot::Shared(m) = &b.slot {
                        let c = m.lock().unwrap_or_else(PoisonError::into_inner);
                        scatter(&c.rewards, &b.demons, rewards);
                    }
                }
            }
        }
        if let Some(st) = self.td_stats.as_deref_mut() {
            st.add(&self.blocks, &self.rewards);
        }
        if layer {
            self.learn_predictions(reward, next_obs, terminated);
        }
        std::mem::swap(&mut self.x, &mut self.x_next);
        std::mem::swap(&mut self.phi, &mut self.phi_next);
        Ok(())
    }

    /// Turns on the learning diagnostics: from now on every
    /// [`learn`](Self::learn) also records, per demon, the one-step TD error
    /// of the greedy target under the demon's weights *before* the update,
    /// `δ = r_d + γ·max_b Q_d(s′, b)·(1 − terminal) − Q_d(s, a)` (Greedy-GQ's
    /// and TDC's `δ`: `θᵀφ̄′` is `max_b Q(s′, b)` whatever the tie rule), at
    /// the cost of two Q reads per demon and step. Results do not change.
    pub fn enable_diagnostics(&mut self) {
        let largest = self
            .blocks
            .iter()
            .map(|b| b.demons.len())
            .max()
            .unwrap_or(0);
        self.td_stats = Some(Box::new(TdStats {
            sum_abs: vec![0.0; self.demons.len()],
            count: vec![0; self.demons.len()],
            q_sa: vec![0.0; self.demons.len()],
            max_next: vec![0.0; self.demons.len()],
            q_s: vec![0.0; largest * self.num_actions],
            q_next: vec![0.0; largest * self.num_actions],
        }));
    }

    /// Per demon, the mean `|δ|` since the previous call (or since
    /// [`enable_diagnostics`](Self::enable_diagnostics)), and restarts the
    /// sums; `None` when the diagnostics are off.
    pub fn take_diagnostics(&mut self) -> Option<Vec<TdErrorStat>> {
        let st = self.td_stats.as_deref_mut()?;
        let out = st
            .sum_abs
            .iter()
            .zip(&st.count)
            .map(|(&s, &n)| TdErrorStat {
                mean_abs: if n == 0 { f64::NAN } else { s / n as f64 },
                steps: n,
            })
            .collect();
        st.sum_abs.fill(0.0);
        st.count.fill(0);
        Some(out)
    }

    /// The Euclidean norm of demon `demon`'s primary weight vector (the first
    /// of [`OffPolicyLearner::weight_names`], `θ` for the built-in learners),
    /// read through `scratch`; NaN if its learner exposes none.
    pub fn primary_weight_norm(&self, demon: usize, scratch: &mut Vec<f64>) -> f64 {
        let Some(&(b, col)) = self.place.get(demon) else {
            return f64::NAN;
        };
        let c = self.blocks[b].chunk();
        let l = c.learner.as_ref();
        let Some(name) = l.weight_names().first() else {
            return f64::NAN;
        };
        scratch.resize(l.shape().num_weights(), 0.0);
        if !l.read_weights(name, col, scratch) {
            return f64::NAN;
        }
        scratch.iter().map(|w| w * w).sum::<f64>().sqrt()
    }

    /// The rewards every demon received on the last transition.
    pub fn last_rewards(&self) -> &[f64] {
        &self.rewards
    }

    /// Writes demon `demon`'s `Q(obs, ·)` into `out`.
    pub fn q_values(
        &mut self,
        demon: usize,
        obs: &[f64],
        out: &mut [f64],
    ) -> Result<(), FeatureError> {
        self.features.active(obs, &mut self.x_eval)?;
        let (b, col) = self.place[demon];
        self.blocks[b]
            .chunk()
            .learner
            .q_values(col, &self.x_eval, out);
        Ok(())
    }

    /// Writes every demon's `Q(obs, ·)` into `out` (demons × actions,
    /// row-major), one pass of each learner.
    pub fn q_all(&mut self, obs: &[f64], out: &mut [f64]) -> Result<(), FeatureError> {
        self.features.active(obs, &mut self.x_eval)?;
        let na = self.num_actions;
        if let [b] = self.blocks.as_slice() {
            b.chunk().learner.q_all(&self.x_eval, out);
            return Ok(());
        }
        for b in &self.blocks {
            let need = b.demons.len() * na;
            if self.q_part.len() < need {
                self.q_part.resize(need, 0.0);
            }
            let part = &mut self.q_part[..need];
            b.chunk().learner.q_all(&self.x_eval, part);
            for (c, &d) in b.demons.iter().enumerate() {
                out[d * na..(d + 1) * na].copy_from_slice(&part[c * na..(c + 1) * na]);
            }
        }
        Ok(())
    }

    /// Ensemble `e`'s summed preferences into `prefs`, at the evaluation
    /// features `x_eval` or (`at_state`) the learning state's `x`.
    fn ensemble_prefs(&mut self, e: usize, at_state: bool) {
        let na = self.num_actions;
        let active = if at_state { &self.x } else { &self.x_eval };
        let ens = &self.ensembles[e];
        let q = &mut self.q_eval[..ens.members.len() * na];
        // One pass over the active rows per learner for all its
        // members (a batched learner reads each row once), in the
        // ensemble's member order.
        match self.ensemble_parts[e].parts.as_slice() {
            [(b, cols, _)] => self.blocks[*b].chunk().learner.q_members(cols, active, q),
            parts => {
                for (b, cols, pos) in parts {
                    let part = &mut self.q_part[..cols.len() * na];
                    self.blocks[*b]
                        .chunk()
                        .learner
                        .q_members(cols, active, part);
                    for (k, &p) in pos.iter().enumerate() {
                        q[p * na..(p + 1) * na].copy_from_slice(&part[k * na..(k + 1) * na]);
                    }
                }
            }
        }
        self.prefs.iter_mut().for_each(|p| *p = 0.0);
        if ens.rule.uses_parts() {
            // Off the learning path: only an ensemble whose rule measures
            // confidence reads every active feature's part.
            let nk = active.len();
            let stride = nk * na;
            let parts = &mut self.q_parts[..ens.members.len() * stride];
            for (pos, &m) in ens.members.iter().enumerate() {
                let (b, col) = self.place[m];
                self.blocks[b].chunk().learner.q_parts(
                    col,
                    active,
                    &mut parts[pos * stride..(pos + 1) * stride],
                );
            }
            ens.rule
                .preferences_parts(q, parts, nk, na, &mut self.prefs);
        } else {
            ens.rule.preferences(q, na, &mut self.prefs);
        }
    }

    /// The action `policy` takes at `obs` (ties broken at random with `rng`).
    pub fn act(
        &mut self,
        policy: PolicyRef,
        obs: &[f64],
        rng: &mut dyn Rng,
    ) -> Result<usize, FeatureError> {
        self.features.active(obs, &mut self.x_eval)?;
        let na = self.num_actions;
        match policy {
            PolicyRef::Demon(d) => {
                let q = &mut self.q_eval[..na];
                let (b, col) = self.place[d];
                self.blocks[b]
                    .chunk()
                    .learner
                    .q_values(col, &self.x_eval, q);
                Ok(argmax_random_ties(q, rng))
            }
            PolicyRef::Ensemble(e) => {
                self.ensemble_prefs(e, false);
                Ok(argmax_random_ties(&self.prefs, rng))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learner::{GqLambda, GreedyTies, Layout, Tdc};
    use crate::rng::{run_rng, Stream};
    use crate::test_stream::{mountain_car_tile_coder, MountainCarDynamics};
    use crate::voting::{Majority, Rank};
    use rand::RngExt;

    /// One of the paper's Mountain Car potentials in closed form (test only).
    #[derive(Clone, Debug)]
    struct TestPotential {
        k: usize,
    }

    impl Potential for TestPotential {
        fn value(&self, obs: &[f64]) -> f64 {
            MountainCarDynamics::potentials(obs[0], obs[1])[self.k]
        }
    }

    /// A small experiment through the Horde: 40 learning episodes of
    /// uniform-random behaviour on Mountain Car (cut at 1000 steps), and
    /// every 5 episodes an evaluation of each demon's greedy policy and of
    /// both ensembles. Returns every evaluation `(policy, steps, hash of its
    /// actions)` and the final weights.
    /// The learning protocol of the Horde tests on Mountain Car.
    struct TestProtocol {
        /// Seed of the behaviour and evaluation streams (run 0).
        seed: u64,
        /// A nearer goal than the task's (more terminal steps), if any.
        goal: Option<f64>,
        episodes: usize,
        /// Steps per learning episode (a cut is a time-out).
        max_steps: usize,
        /// An evaluation every `every` episodes.
        every: usize,
        eval_steps: usize,
    }

    /// Learns uniform-random episodes with `horde` and evaluates every demon
    /// (`nd`) and both ensembles greedily every `p.every` episodes: every
    /// evaluation `(policy, steps, action hash)`, and the number of terminal
    /// learning steps.
    fn learn_and_evaluate(
        horde: &mut Horde,
        nd: usize,
        p: &TestProtocol,
    ) -> (Vec<(usize, usize, u64)>, usize) {
        let mut beh = run_rng(p.seed, 0, Stream::Behaviour);
        let mut eval = run_rng(p.seed, 0, Stream::Evaluation);
        let task = || {
            let mut e = MountainCarDynamics::new();
            if let Some(g) = p.goal {
                e.goal = g;
            }
            e
        };
        let mut env = task();
        let mut evaluations = Vec::new();
        let mut terminals = 0;
        for episode in 1..=p.episodes {
            env.reset();
            assert!(horde.begin_episode(&[env.x, env.v]).is_ok());
            for _ in 0..p.max_steps {
                let a = beh.random_range(0..3usize);
                let done = env.step(a);
                terminals += usize::from(done);
                assert!(horde
                    .learn(a, 1.0 / 3.0, -1.0, &[env.x, env.v], done)
                    .is_ok());
                if done {
                    break;
                }
            }
            if episode % p.every == 0 {
                let policies = (0..nd)
                    .map(PolicyRef::Demon)
                    .chain((0..2).map(PolicyRef::Ensemble));
                for (k, policy) in policies.enumerate() {
                    let mut e = task();
                    let mut hash = 0u64;
                    let mut steps = 0;
                    while steps < p.eval_steps {
                        let a = horde.act(policy, &[e.x, e.v], &mut eval);
                        let a = a.unwrap_or(usize::MAX);
                        hash = hash.wrapping_mul(31).wrapping_add(a as u64 + 1);
                        steps += 1;
                        if e.step(a.min(2)) {
                            break;
                        }
                    }
                    evaluations.push((k, steps, hash));
                }
            }
        }
        (evaluations, terminals)
    }

    /// Every evaluation `(policy, steps, action hash)` and every demon's θ.
    type Outcome = (Vec<(usize, usize, u64)>, Vec<Vec<f64>>);

    fn run(learner: Box<dyn LearnerSpec>) -> Outcome {
        let potentials: Vec<Box<dyn Potential>> = (0..3)
            .map(|k| Box::new(TestPotential { k }) as Box<dyn Potential>)
            .collect();
        let mut demons = vec![Demon {
            name: "base".into(),
            potential: None,
            scale: 0.0,
            learner: 0,
        }];
        for k in 0..3 {
            for c in [10.0, 50.0, 300.0] {
                demons.push(Demon {
                    name: format!("{k}@{c}"),
                    potential: Some(k),
                    scale: c,
                    learner: 0,
                });
            }
        }
        let ensembles = vec![
            Ensemble {
                name: "rank".into(),
                members: vec![2, 5, 8],
                rule: Box::new(Rank {}),
            },
            Ensemble {
                name: "majority".into(),
                members: (0..demons.len()).collect(),
                rule: Box::new(Majority {}),
            },
        ];
        let nd = demons.len();
        let mut horde = Horde::new(
            Box::new(mountain_car_tile_coder()),
            learner.as_ref(),
            potentials,
            demons,
            ensembles,
            TerminalPotential::Zero,
            3,
        );
        let (evaluations, _) = learn_and_evaluate(
            &mut horde,
            nd,
            &TestProtocol {
                seed: 5,
                goal: None,
                episodes: 40,
                max_steps: 1000,
                every: 5,
                eval_steps: 1000,
            },
        );
        let theta = (0..nd)
            .map(|d| horde.weights("theta", d).unwrap_or_default())
            .collect();
        (evaluations, theta)
    }

    #[test]
    fn both_layouts_give_identical_runs_through_the_horde() {
        for ties in [GreedyTies::Uniform, GreedyTies::First] {
            let gq = |layout| {
                Box::new(
                    GqLambda::new(0.1, 0.0001, 0.99, 0.4)
                        .with_ties(ties)
                        .with_layout(layout),
                ) as Box<dyn LearnerSpec>
            };
            let tdc = |layout| {
                Box::new(
                    Tdc::new(0.1, 0.0001, 0.99)
                        .with_ties(ties)
                        .with_layout(layout),
                ) as Box<dyn LearnerSpec>
            };
            for make in [&gq as &dyn Fn(Layout) -> Box<dyn LearnerSpec>, &tdc] {
                let (ev_fast, th_fast) = run(make(Layout::Batched));
                let (ev_ref, th_ref) = run(make(Layout::PerDemon));
                assert_eq!(ev_fast, ev_ref, "evaluations differ ({ties:?})");
                for (a, b) in th_fast.iter().zip(&th_ref) {
                    let same = a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
                    assert!(same, "weights differ ({ties:?})");
                }
                // The runs learned something: some evaluation reached the goal.
                assert!(ev_fast.iter().any(|&(_, steps, _)| steps < 1000));
            }
        }
    }

    #[test]
    fn chunk_sizes_cover_the_demons_in_whole_vectors() {
        assert_eq!(chunk_sizes(31, 1), vec![31]);
        assert_eq!(chunk_sizes(16, 2), vec![16]);
        assert_eq!(chunk_sizes(31, 2), vec![16, 15]);
        assert_eq!(chunk_sizes(1024, 2), vec![512, 512]);
        assert_eq!(chunk_sizes(100, 3), vec![48, 32, 20]);
        assert_eq!(chunk_sizes(0, 2), vec![0]);
        for n in 1..200 {
            for t in 1..6 {
                let c = chunk_sizes(n, t);
                assert_eq!(c.iter().sum::<usize>(), n);
                assert!(c.len() <= t && c.iter().all(|&k| k > 0));
                assert!(c[..c.len() - 1].iter().all(|k| k % CHUNK_DEMONS == 0));
            }
        }
    }

    /// Everything a threaded run must reproduce: every evaluation
    /// `(policy, steps, action hash)`, every demon's θ and w bits, every
    /// demon's reward of the last step, and the saved group states.
    type Threaded = (Vec<(usize, usize, u64)>, Vec<Vec<u64>>, Vec<u64>, Vec<u64>);

    /// Three learner groups (GQ(λ) λ = 0.4 uniform ties, 40 demons; TDC, 35
    /// demons; GQ(λ) λ = 0.9 first ties in the per-demon layout, 20 demons)
    /// on Mountain Car with a near goal (terminal steps), learning episodes
    /// cut at 400 steps (traces cut by non-greedy actions and by time-outs),
    /// evaluations of demons and ensembles across groups every 4 episodes,
    /// on `threads` Horde threads.
    fn threaded_run(threads: usize) -> Threaded {
        let specs: Vec<Box<dyn LearnerSpec>> = vec![
            Box::new(GqLambda::new(0.1, 0.0001, 0.99, 0.4).with_ties(GreedyTies::Uniform)),
            Box::new(Tdc::new(0.1, 0.0001, 0.99)),
            Box::new(
                GqLambda::new(0.05, 0.001, 0.99, 0.9)
                    .with_ties(GreedyTies::First)
                    .with_layout(Layout::PerDemon),
            ),
        ];
        let potentials: Vec<Box<dyn Potential>> = (0..3)
            .map(|k| Box::new(TestPotential { k }) as Box<dyn Potential>)
            .collect();
        let mut demons = Vec::new();
        for (g, n) in [(0usize, 40usize), (1, 35), (2, 20)] {
            for i in 0..n {
                demons.push(Demon {
                    name: format!("g{g}/{i}"),
                    potential: (i % 4 != 0).then_some(i % 3),
                    scale: 1.0 + 7.0 * i as f64,
                    learner: g,
                });
            }
        }
        // interleave the groups in demon order
        demons.sort_by_key(|d| {
            let i: usize = d.name[3..].parse().unwrap_or(0);
            (i, d.learner)
        });
        let nd = demons.len();
        let ensembles = vec![
            Ensemble {
                name: "rank".into(),
                members: vec![90, 3, 47, 60, 1, 88],
                rule: Box::new(Rank {}),
            },
            Ensemble {
                name: "majority".into(),
                members: (0..nd).collect(),
                rule: Box::new(Majority {}),
            },
        ];
        let refs: Vec<&dyn LearnerSpec> = specs.iter().map(|s| s.as_ref()).collect();
        let mut horde = Horde::with_learners_threads(
            threads,
            Box::new(mountain_car_tile_coder()),
            &refs,
            potentials,
            demons,
            ensembles,
            TerminalPotential::Zero,
            3,
        );
        // one runtime per chunk: 3, 3, 2 chunks on 3 threads
        let expect = match threads {
            1 => 3,
            2 => 6,
            _ => 8,
        };
        assert_eq!(horde.num_runtimes(), expect);
        assert_eq!(horde.num_learner_groups(), 3);
        let (evaluations, terminals) = learn_and_evaluate(
            &mut horde,
            nd,
            &TestProtocol {
                seed: 7,
                goal: Some(-0.3),
                episodes: 24,
                max_steps: 400,
                every: 4,
                eval_steps: 300,
            },
        );
        assert!(terminals > 5, "terminal steps: {terminals}");
        let bits = |v: Vec<f64>| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let weights = (0..nd)
            .flat_map(|d| {
                ["theta", "w"]
                    .into_iter()
                    .map(move |n| (d, n))
                    .collect::<Vec<_>>()
            })
            .map(|(d, n)| bits(horde.weights(n, d).unwrap_or_default()))
            .collect();
        let rewards = bits(horde.last_rewards().to_vec());
        let states = horde.save_learner_states().expect("built-in learners save");
        assert_eq!(states.len(), 3);
        let state_bits = states
            .into_iter()
            .flat_map(|s| s.arrays.into_iter().flat_map(|(_, v)| bits(v)))
            .collect();
        (evaluations, weights, rewards, state_bits)
    }

    #[test]
    fn a_horde_gives_the_same_bits_on_any_number_of_threads() {
        let one = threaded_run(1);
        assert!(one.1.iter().any(|w| w.iter().any(|&b| b != 0)));
        for threads in [2, 3] {
            let many = threaded_run(threads);
            assert_eq!(one.0, many.0, "evaluations differ on {threads} threads");
            assert!(one.1 == many.1, "weights differ on {threads} threads");
            assert!(one.2 == many.2, "rewards differ on {threads} threads");
            assert!(one.3 == many.3, "saved states differ on {threads} threads");
        }
    }

    #[test]
    fn a_saved_state_loads_on_another_number_of_threads() {
        // state saved by a 1-thread Horde after learning, loaded into a
        // 3-thread one: every demon's weights come back
        let build = |threads: usize| {
            let spec = GqLambda::new(0.1, 0.0001, 0.99, 0.4);
            let demons = (0..50)
                .map(|i| Demon {
                    name: format!("d{i}"),
                    potential: Some(i % 3),
                    scale: i as f64,
                    learner: 0,
                })
                .collect();
            let potentials: Vec<Box<dyn Potential>> = (0..3)
                .map(|k| Box::new(TestPotential { k }) as Box<dyn Potential>)
                .collect();
            Horde::with_learners_threads(
                threads,
                Box::new(mountain_car_tile_coder()),
                &[&spec as &dyn LearnerSpec],
                potentials,
                demons,
                Vec::new(),
                TerminalPotential::Zero,
                3,
            )
        };
        let mut a = build(1);
        let mut env = MountainCarDynamics::new();
        let mut beh = run_rng(3, 0, Stream::Behaviour);
        assert!(a.begin_episode(&[env.x, env.v]).is_ok());
        for _ in 0..500 {
            let act = beh.random_range(0..3usize);
            let done = env.step(act);
            assert!(a.learn(act, 1.0 / 3.0, -1.0, &[env.x, env.v], done).is_ok());
        }
        let saved = a.save_learner_states().expect("saves");
        let mut b = build(3);
        assert_eq!(b.num_runtimes(), 3);
        assert!(b.load_learner_state(0, &saved[0]).is_ok());
        for d in 0..50 {
            assert_eq!(a.weights("theta", d), b.weights("theta", d));
            assert_eq!(a.weights("w", d), b.weights("w", d));
        }
        assert_eq!(b.save_learner_states(), Some(saved));
    }
}
