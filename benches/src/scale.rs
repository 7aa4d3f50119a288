//! The scale tables of `horde bench`: one Horde of 16 to 65 536 Greedy-GQ(λ)
//! demons on one and on two threads, this machine's memory bandwidth, and
//! every learner row as a fraction of its roofline.
//!
//! **Bandwidth** ([`stream_bandwidth`]): a STREAM-like copy (`a = b`,
//! 16 bytes per element) and triad (`a = b + q·c`, 24 bytes per element;
//! write-allocate traffic not counted, as STREAM does) over arrays sized to
//! stay in L2 (256 KiB per thread), in L3 (8 MiB per thread) or in DRAM
//! (512 MiB per thread), each thread on arrays of its own, the fastest of
//! several timed rounds.
//!
//! **Bytes per demon-update** ([`StepShape::bytes_per_update`]), from the
//! batched kernels' passes over the feature-major rows (`s` = 8 bytes in
//! f64, 4 in f32; `k` = 10 active features, `A` = 3 actions): every pass
//! reads or writes one value per demon per row it visits, so per demon
//!
//! - `Q(s,·)` and `Q(s′,·)`: `2·A·k` reads of θ;
//! - `wᵀφ` (`k` reads of w) and `w −= β(wᵀφ)φ` (`k` reads, `k` writes);
//! - GQ(λ)'s trace pass, per row of the history's union `U` (every row
//!   some demon's trace holds, this step's included): e read and written
//!   (decay, accumulation), w read and written, θ read and written — 6;
//!   per repeated entry `R` (a row met again later in the window): w and e
//!   read — 2;
//! - the gradient correction `θ −= c·φ̄′` over the `k` rows of `s′` of each
//!   of the `G` actions greedy for at least one demon: `2·G·k`;
//! - the per-demon scalars (δ, ρ, the greedy policies, cuts, step
//!   coefficients): about 24 values, read or written once each.
//!
//! GQ(λ): `s·(2Ak + 3k + 6U + 2R + 2Gk + 24)`. TDC (no trace; θ += αδφ over
//! the `k` rows of `(s, a)`, then the correction, then w): `s·(2Ak + 5k +
//! 2Gk + 16)`. `U`, `R` and `G` are measured on the benchmark's stream
//! ([`step_shape`]): they grow with the number of demons (more demons,
//! older uncut traces, more greedy actions).
//!
//! **Flops per demon-update**: GQ(λ) `2Ak + 2k + 8U + 2R + Gk + 20`
//! (additions and multiplications: the sums, per union row decay,
//! accumulation, `wᵀe` and the two updates); TDC `2Ak + 6k + 2Gk + 16`.
//! The peak ([`peak_flops`]) is clock × vector lanes × 4 (this core's two
//! FP add and two FP multiply pipes; Rust never fuses a multiply and an add,
//! so an FMA unit counts as one of either), with 32-byte vectors.
//!
//! **The roofline** of a row is `min(bandwidth / bytes, peak / flops)` per
//! second, with the triad bandwidth (on as many threads) of the nearest
//! level that can hold a step's rows: a step's distinct data (about half
//! the bytes above, each value being read and written, × demons) in L2 if
//! it fits in one core's 1 MiB per thread, else L3 (Mountain Car's state
//! moves slowly, so the rows of one step are mostly those of the previous
//! ones). It is an upper bound: beyond the 32 MiB of L3 (65 536 demons)
//! part of the rows comes from DRAM, slower still, and the fraction is
//! then below what a DRAM-only bound would give.

use crate::{mountain_car_stream, replay, BenchRecord, DemonSet, Recorded, MOUNTAIN_CAR_FEATURES};
use horde::config::ExperimentConfig;
use horde::error::HordeError;
use horde::experiment::Experiment;
use horde::learner::{GqLambda, OffPolicyLearner};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Barrier, Mutex};
use std::time::{Duration, Instant};

/// The Horde sizes of the scale table.
pub const SCALE_DEMON_COUNTS: [usize; 8] = [16, 64, 256, 512, 1024, 4096, 16384, 65536];

/// Active features per observation and actions of the benchmark's features.
const K: f64 = 10.0;
const A: f64 = 3.0;

/// A STREAM-like kernel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernel {
    /// `a[i] = b[i]`: 16 bytes per element.
    Copy,
    /// `a[i] = b[i] + q·c[i]`: 24 bytes per element.
    Triad,
}

impl Kernel {
    fn bytes_per_element(self) -> usize {
        match self {
            Kernel::Copy => 16,
            Kernel::Triad => 24,
        }
    }

    fn name(self) -> &'static str {
        match self {
            Kernel::Copy => "copy",
            Kernel::Triad => "triad",
        }
    }
}

/// The memory levels [`stream_bandwidth`] is measured at, with the bytes
/// of arrays per thread.
pub const LEVELS: [(&str, usize); 3] = [("L2", 256 << 10), ("L3", 8 << 20), ("DRAM", 512 << 20)];

/// Bytes per second that `kernel` moves over `bytes_per_thread` of f64
/// arrays on each of `threads` threads (each on arrays of its own,
/// allocated and first touched by that thread), summed over the threads:
/// the fastest of timed rounds (at least three, for about `budget`).
pub fn stream_bandwidth(
    kernel: Kernel,
    bytes_per_thread: usize,
    threads: usize,
    budget: Duration,
) -> f64 {
    let threads = threads.max(1);
    let arrays = kernel.bytes_per_element() / 8;
    let n = (bytes_per_thread / (arrays * 8)).max(1024);
    // about 32 MB moved per thread and round
    let passes = ((32usize << 20) / (n * kernel.bytes_per_element())).max(1);
    let barrier = Barrier::new(threads + 1);
    let stop = AtomicBool::new(false);
    // Each thread times its own passes: the round's time is from the
    // first start to the last end (the main thread's own wake-ups, late on
    // a loaded machine, are not in it).
    let spans: Mutex<Vec<(Instant, Instant)>> = Mutex::new(Vec::with_capacity(threads));
    let mut best = 0.0f64;
    std::thread::scope(|sc| {
        for _ in 0..threads {
            let (barrier, stop, spans) = (&barrier, &stop, &spans);
            sc.spawn(move || {
                let mut a = vec![0.0f64; n];
                let b = vec![1.0f64; n];
                let c = vec![2.0f64; n];
                let mut q = 0.5;
                loop {
                    barrier.wait();
                    if stop.load(Ordering::Relaxed) {
                        break;
                    }
                    let t0 = Instant::now();
                    for _ in 0..passes {
                        match kernel {
                            Kernel::Copy => a.copy_from_slice(&b),
                            Kernel::Triad => {
                                for ((x, &y), &z) in a.iter_mut().zip(&b).zip(&c) {
                                    *x = y + q * z;
                                }
                            }
                        }
                        std::hint::black_box(&mut a);
                        q = std::hint::black_box(q);
                    }
                    let t1 = Instant::now();
                    if let Ok(mut v) = spans.lock() {
                        v.push((t0, t1));
                    }
                    barrier.wait();
                }
                q += a[n / 2];
                std::hint::black_box(q);
            });
        }
        let start = Instant::now();
        let mut rounds = 0;
        loop {
            if rounds >= 3 && start.elapsed() >= budget {
                stop.store(true, Ordering::Relaxed);
                barrier.wait();
                break;
            }
            barrier.wait();
            barrier.wait();
            let Ok(mut v) = spans.lock() else { break };
            let first = v.iter().map(|s| s.0).min();
            let last = v.iter().map(|s| s.1).max();
            let complete = v.len() == threads;
            v.clear();
            drop(v);
            if let (Some(first), Some(last), true) = (first, last, complete) {
                let secs = last.duration_since(first).as_secs_f64().max(1e-9);
                let bytes = (threads * passes * n * kernel.bytes_per_element()) as f64;
                // the first round pays the page faults
                if rounds > 0 {
                    best = best.max(bytes / secs);
                }
            }
            rounds += 1;
        }
    });
    best
}

/// The peak floating-point operations per second of one core for
/// `value_bytes`-byte values: the clock (`cpu MHz` of /proc/cpuinfo, else
/// 2.5 GHz) × the lanes of a 32-byte vector × 4 pipes (see the module
/// documentation).
pub fn peak_flops(value_bytes: usize) -> f64 {
    let mhz = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("cpu MHz"))
                .and_then(|l| l.split(':').nth(1))
                .and_then(|v| v.trim().parse::<f64>().ok())
        })
        .unwrap_or(2500.0);
    mhz * 1e6 * (32 / value_bytes.max(1)) as f64 * 4.0
}

/// What one step of a learner touches, per demon, on average over a
/// stretch of the benchmark's stream (see the module documentation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepShape {
    /// `U`: distinct trace rows of the history's union per step (GQ(λ)).
    pub rows: f64,
    /// `R`: repeated history entries per step (GQ(λ)).
    pub repeats: f64,
    /// `G`: actions greedy at `s′` for at least one demon (0 at a terminal
    /// step: no correction).
    pub greedy_actions: f64,
}

impl StepShape {
    /// Bytes a demon-update reads and writes, for `learner` `"gq_lambda"`
    /// or `"tdc"` with `value_bytes`-byte values.
    pub fn bytes_per_update(&self, learner: &str, value_bytes: usize) -> f64 {
        let s = value_bytes as f64;
        let g = self.greedy_actions;
        if learner.starts_with("tdc") {
            s * (2.0 * A * K + 5.0 * K + 2.0 * g * K + 16.0)
        } else {
            s * (2.0 * A * K + 3.0 * K + 6.0 * self.rows + 2.0 * self.repeats + 2.0 * g * K + 24.0)
        }
    }

    /// Floating-point operations of a demon-update.
    pub fn flops_per_update(&self, learner: &str) -> f64 {
        let g = self.greedy_actions;
        if learner.starts_with("tdc") {
            2.0 * A * K + 6.0 * K + 2.0 * g * K + 16.0
        } else {
            2.0 * A * K + 2.0 * K + 8.0 * self.rows + 2.0 * self.repeats + g * K + 20.0
        }
    }
}

/// Measures the [`StepShape`] of the paper's batched Greedy-GQ(λ) (f64) with
/// `num_demons` demons on `stream`: a warm-up, then 200 steps.
pub fn step_shape(stream: &Recorded, num_demons: usize) -> StepShape {
    let spec = GqLambda::new(0.1, 0.0001, 0.99, 0.4);
    let mut l = spec.batched::<f64>(stream.shape(num_demons));
    l.start_episode();
    let demons = DemonSet::new(num_demons, stream.num_potentials);
    let mut rewards = vec![0.0; num_demons];
    let mut q = vec![0.0; num_demons * stream.num_actions];
    let warm = (4_000_000 / num_demons.max(1)).clamp(200, 3000);
    let mut at = replay(&mut l, 0.99, stream, &demons, &mut rewards, 0, warm);
    let (mut rows, mut repeats, mut greedy) = (0usize, 0usize, 0usize);
    let steps = 200;
    for _ in 0..steps {
        let st = stream.steps[at];
        if !st.terminal {
            l.q_all(stream.features(st.next), &mut q);
            let na = stream.num_actions;
            let mut any = vec![false; na];
            for qd in q.chunks_exact(na) {
                let max = qd.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                for (b, &v) in qd.iter().enumerate() {
                    any[b] |= v == max;
                }
            }
            greedy += any.iter().filter(|&&x| x).count();
        }
        at = replay(&mut l, 0.99, stream, &demons, &mut rewards, at, 1);
        let (u, r) = l.history_rows();
        rows += u;
        repeats += r;
    }
    let n = steps as f64;
    StepShape {
        rows: rows as f64 / n,
        repeats: repeats as f64 / n,
        greedy_actions: greedy as f64 / n,
    }
}

/// The experiment config of one Horde of `demons` Greedy-GQ(λ) demons (the
/// paper's hyper-parameters, `precision` `"f64"` or `"f32"`) on Mountain
/// Car: the base learner and the paper's three potentials at `(demons −
/// 1) / 3` scales each, spaced geometrically over the paper's range
/// [1, 10 000] (`demons − 1` must be a multiple of 3, as for every count of
/// [`SCALE_DEMON_COUNTS`]; otherwise the Horde is a little smaller).
pub fn scale_config(demons: usize, precision: &str, episodes: usize) -> String {
    let per = (demons.saturating_sub(1) / 3).max(1);
    format!(
        "name = \"mountain_car_{demons}\"\nseed = 2015\n\n[environment]\ntype = \"mountain_car\"\n\n\
         [features]\ntype = \"tile_coder\"\ntilings = 10\ntiles = [10, 10]\n\n\
         [learner]\ntype = \"gq_lambda\"\nalpha = 0.1\nbeta = 0.0001\ngamma = 0.99\nlambda = 0.4\n\
         precision = \"{precision}\"\n\n[behaviour]\ntype = \"uniform_random\"\n\n\
         [potentials.position]\ntype = \"position\"\n[potentials.height]\ntype = \"height\"\n\
         [potentials.speed]\ntype = \"speed\"\n\n[[demons]]\nname = \"base\"\n\n\
         [[demon_grid]]\npotentials = [\"position\", \"height\", \"speed\"]\n\
         scales = {{ from = 1.0, to = 10000.0, count = {per}, spacing = \"geometric\" }}\n\n\
         [protocol]\nruns = 1\nepisodes = {episodes}\nevaluate_every = {episodes}\nmax_steps = 1000\n"
    )
}

/// Whole-Horde demon-updates per second of [`scale_config`]`(demons,
/// precision)` on `threads` Horde threads: [`horde::horde::Horde::learn`]
/// on a recorded uniform-random Mountain Car trajectory, the fastest of
/// chunks of about 10–50 ms over `budget`.
pub fn horde_threads_throughput(
    demons: usize,
    precision: &str,
    threads: usize,
    budget: Duration,
) -> Result<f64, HordeError> {
    let text = scale_config(demons, precision, 1);
    let config = ExperimentConfig::from_toml_str(&text, "scale")?;
    let exp = Experiment::from_config(config, "scale")?;
    let total = exp.demons().len();
    let mut h = exp.new_horde_threads(threads);
    let (start_obs, steps) = crate::mountain_car_trajectory(20_000, 1000)?;
    {
        h.begin_episode(&start_obs)?;
        let mut at = 0;
        let mut run = |h: &mut horde::horde::Horde, n: usize| -> Result<(), HordeError> {
            for _ in 0..n {
                let (a, r, next, terminal, last) = steps[at];
                h.learn(a, 1.0 / 3.0, r, &next, terminal)?;
                if last {
                    h.begin_episode(&start_obs)?;
                }
                at = (at + 1) % steps.len();
            }
            Ok(())
        };
        run(&mut h, (3_000_000 / total.max(1)).clamp(100, 3000))?;
        let chunk = (400_000 / total.max(1)).clamp(16, 20_000);
        let start = Instant::now();
        let (mut best, mut chunks) = (0.0f64, 0);
        while chunks < 3 || start.elapsed() < budget {
            let t0 = Instant::now();
            run(&mut h, chunk)?;
            best = best.max((chunk * total) as f64 / t0.elapsed().as_secs_f64().max(1e-9));
            chunks += 1;
        }
        Ok(best)
    }
}

/// The bandwidths of [`LEVELS`] × {copy, triad} × {1, `threads`} threads,
/// as `bandwidth` records (bytes/s; `features` names the level).
pub fn bandwidth_table(threads: usize, budget: Duration) -> Vec<BenchRecord> {
    let mut out = Vec::new();
    let mut counts = vec![1];
    if threads > 1 {
        counts.push(threads);
    }
    for (level, bytes) in LEVELS {
        for kernel in [Kernel::Copy, Kernel::Triad] {
            for &t in &counts {
                out.push(BenchRecord {
                    what: "bandwidth".into(),
                    learner: kernel.name().into(),
                    features: level.into(),
                    demons: 0,
                    per_second: stream_bandwidth(kernel, bytes, t, budget),
                    unit: "bytes/s".into(),
                    threads: t,
                    roofline: None,
                });
            }
        }
    }
    out
}

/// The bound of a learner row (see the module documentation), from the
/// `bandwidth` triad records `bw`: demon-updates per second.
pub fn roofline_bound(
    bw: &[BenchRecord],
    shape: &StepShape,
    learner: &str,
    value_bytes: usize,
    demons: usize,
    threads: usize,
) -> f64 {
    let bytes = shape.bytes_per_update(learner, value_bytes);
    let working = bytes / 2.0 * demons as f64;
    let level = if working / threads.max(1) as f64 <= 1024.0 * 1024.0 {
        "L2"
    } else {
        "L3"
    };
    let bandwidth = bw
        .iter()
        .filter(|r| r.what == "bandwidth" && r.learner == "triad" && r.features == level)
        .filter(|r| r.threads == threads)
        .map(|r| r.per_second)
        .fold(0.0f64, f64::max);
    let memory = bandwidth / bytes;
    let arithmetic = peak_flops(value_bytes) * threads as f64 / shape.flops_per_update(learner);
    memory.min(arithmetic)
}

/// The scale table: [`bandwidth_table`]; then per count of
/// [`SCALE_DEMON_COUNTS`] the measured [`StepShape`] (`step_shape` records:
/// `U`, `R`, `G` and the modelled bytes per update in f64), and
/// `horde_threads` records of one Horde of GQ(λ) demons in f64 and f32 on
/// 1 and `threads` threads, each with its roofline fraction. `max_demons`
/// stops the counts early (65 536 f64 demons hold 6 GB).
pub fn scale_table(
    quick: bool,
    threads: usize,
    max_demons: usize,
) -> Result<Vec<BenchRecord>, HordeError> {
    let budget = Duration::from_millis(if quick { 100 } else { 600 });
    let mut out = bandwidth_table(threads, Duration::from_millis(if quick { 50 } else { 300 }));
    let bw = out.clone();
    let stream = mountain_car_stream(50_000, 2000)?;
    let mut counts = vec![1];
    if threads > 1 {
        counts.push(threads);
    }
    for &n in SCALE_DEMON_COUNTS.iter().filter(|&&n| n <= max_demons) {
        let shape = step_shape(&stream, n);
        let rec = |what: &str, v: f64, unit: &str| BenchRecord {
            what: what.into(),
            learner: "gq_lambda".into(),
            features: MOUNTAIN_CAR_FEATURES.into(),
            demons: n,
            per_second: v,
            unit: unit.into(),
            threads: 1,
            roofline: None,
        };
        out.push(rec(
            "step_shape",
            shape.rows,
            "union trace rows per step (U)",
        ));
        out.push(rec(
            "step_shape",
            shape.repeats,
            "repeated entries per step (R)",
        ));
        out.push(rec(
            "step_shape",
            shape.greedy_actions,
            "greedy actions at s' (G)",
        ));
        out.push(rec(
            "step_shape",
            shape.bytes_per_update("gq_lambda", 8),
            "bytes per demon-update (f64 model)",
        ));
        for (precision, label, bytes) in [("f64", "gq_lambda", 8), ("f32", "gq_lambda/f32", 4)] {
            for &t in &counts {
                let rate = horde_threads_throughput(n, precision, t, budget)?;
                let bound = roofline_bound(&bw, &shape, label, bytes, n, t);
                out.push(BenchRecord {
                    what: "horde_threads".into(),
                    learner: label.into(),
                    features: MOUNTAIN_CAR_FEATURES.into(),
                    demons: n,
                    per_second: rate,
                    unit: "demon-updates/s".into(),
                    threads: t,
                    roofline: Some(rate / bound),
                });
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scale_configs_have_the_asked_demons() {
        for n in [16, 64, 1024] {
            let text = scale_config(n, "f32", 2);
            let config = ExperimentConfig::from_toml_str(&text, "scale");
            let exp = config.and_then(|c| Experiment::from_config(c, "scale"));
            assert_eq!(exp.map(|e| e.demons().len()).ok(), Some(n), "{text}");
        }
    }

    #[test]
    fn the_shipped_65536_demon_config_is_the_benchmarks_horde() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../experiments/scale/mountain_car_65536.toml"
        );
        let shipped = ExperimentConfig::load(std::path::Path::new(path));
        let generated = ExperimentConfig::from_toml_str(&scale_config(65536, "f32", 3), "scale");
        let (Ok(shipped), Ok(generated)) = (shipped, generated) else {
            panic!("both configs must parse");
        };
        let grid = &shipped.demon_grid[0];
        assert_eq!(grid.scales.len() * grid.potentials.len() + 1, 65536);
        // The same experiment, field for field.
        let text = |c: &ExperimentConfig| c.to_toml_string().unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(text(&shipped), text(&generated));
    }

    #[test]
    fn the_byte_model_counts_the_trace() {
        let s = StepShape {
            rows: 20.0,
            repeats: 5.0,
            greedy_actions: 2.0,
        };
        // 60 + 30 + 120 + 10 + 40 + 24 values of 8 bytes
        assert_eq!(s.bytes_per_update("gq_lambda", 8), 8.0 * 284.0);
        assert_eq!(s.bytes_per_update("gq_lambda/f32", 4), 4.0 * 284.0);
        assert!(s.bytes_per_update("tdc", 8) < s.bytes_per_update("gq_lambda", 8));
    }
}
