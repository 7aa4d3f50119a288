//! `horde bench [--json] [--quick]`: the performance table.
//!
//! Measures, on this machine:
//!
//! - demon-updates per second of TDC and Greedy-GQ(λ) — batched f64,
//!   per-demon reference, batched f32 — at 1, 16, 64, 256, 1024 and 4096
//!   demons on the paper's Mountain Car features (10 tilings of 10×10, 3
//!   actions), replaying uniform-random behaviour on real Mountain Car
//!   dynamics ([`horde::bench::mountain_car_learner_table`]), and at 1 to 256
//!   demons on the Cart-Pole features (10 tilings of 10⁴, 2 actions) on the
//!   analytic Cart-Pole ([`CART_POLE_DEMON_COUNTS`]);
//! - bytes of learner state per demon;
//! - environment steps per second of the Mountain Car plugin (and of every
//!   other environment plugin given in [`ENVIRONMENTS`] that this binary
//!   links), and tile-coder evaluations per second;
//! - runs per second of the paper's full Mountain Car suite
//!   (`experiments/paper/mountain_car_suite.toml`, 31 demons and 4
//!   ensembles in one Horde, evaluation every 5 episodes) on every core,
//!   with the projected wall time of its 1000 runs.
//!
//! The table goes to stdout; with `json` a JSON array of records
//! `{"what", "learner", "features", "demons", "per_second", "unit"}`
//! instead. `quick` shortens every measurement (for CI smoke runs).

use anyhow::{Context, Result};
use horde::bench::{
    env_throughput, format_table, learner_table, mountain_car_learner_table, BenchRecord, Recorded,
};
use horde::config::{environment_from_str, ExperimentConfig};
use horde::features::{FeatureMap, TileCoder};
use std::time::{Duration, Instant};

/// The paper's full Mountain Car suite (embedded, so `horde bench` works
/// from any directory).
const MOUNTAIN_CAR_SUITE: &str = include_str!("../../experiments/paper/mountain_car_suite.toml");

/// Environment configs whose step rate is measured, by record name. An
/// entry whose `type` is not linked into this binary is skipped with a note
/// on stderr.
pub const ENVIRONMENTS: [(&str, &str); 3] = [
    ("mountain_car", "type = \"mountain_car\""),
    ("cart_pole/analytic", "type = \"cart_pole\""),
    (
        "cart_pole/rapier",
        "type = \"cart_pole\"\n[physics]\ntype = \"rapier\"",
    ),
];

/// Runs the benchmarks and prints them (see the module documentation).
pub fn run(json: bool, quick: bool) -> Result<()> {
    let mut records = Vec::new();
    eprintln!(
        "horde bench: learner table ({} per measurement) ...",
        if quick { "~0.1 s" } else { "~0.6 s" }
    );
    records.extend(mountain_car_learner_table(quick));
    match cart_pole_learner_table(quick) {
        Ok(r) => records.extend(r),
        Err(e) => eprintln!("horde bench: skipping the Cart-Pole learner rows: {e:#}"),
    }
    let budget = Duration::from_millis(if quick { 100 } else { 1000 });
    for (name, text) in ENVIRONMENTS {
        match environment_from_str(text, name) {
            Ok(mut env) => records.push(BenchRecord {
                what: "env_step".into(),
                learner: "-".into(),
                features: name.into(),
                demons: 0,
                per_second: env_throughput(env.as_mut(), 2000, budget),
                unit: "steps/s".into(),
            }),
            Err(e) => eprintln!("horde bench: skipping environment `{name}`: {e}"),
        }
    }
    eprintln!("horde bench: Mountain Car suite ...");
    records.extend(suite(quick)?);
    if json {
        outln!("{}", serde_json::to_string_pretty(&records)?);
    } else {
        outln!("{}", format_table(&records));
    }
    Ok(())
}

/// The paper's Cart-Pole features: 10 tilings of 10 intervals per dimension
/// over the four observation dimensions, 2 actions.
pub const CART_POLE_FEATURES: &str = "cart_pole_10x10^4x10";

/// Demon counts of the Cart-Pole rows: its 2 × 146 410 state-action
/// features take 7.6 MB of θ, w and e per batched GQ(λ) demon (f64), so 1024
/// demons would need 7.8 GB; the rows stop at 256.
pub const CART_POLE_DEMON_COUNTS: [usize; 4] = [1, 16, 64, 256];

/// Learner rows on the Cart-Pole features, replaying uniform-random
/// behaviour on the analytic Cart-Pole (its own rewards; potentials from
/// the normalised observation, see [`Recorded::from_env`]).
fn cart_pole_learner_table(quick: bool) -> Result<Vec<BenchRecord>> {
    let mut env = environment_from_str("type = \"cart_pole\"", "cart_pole")
        .context("the Cart-Pole environment")?;
    let mut coder = TileCoder::new(10, vec![10, 10, 10, 10]);
    let mut diag = horde::error::Diagnostics::new();
    coder.bind(&env.observation_space(), &mut diag);
    if !diag.is_empty() {
        anyhow::bail!("binding the Cart-Pole tile coder: {diag:?}");
    }
    let stream = Recorded::from_env(env.as_mut(), &mut coder, 50_000, 1000, 2015)
        .context("recording a Cart-Pole stream")?;
    let budget = Duration::from_millis(if quick { 100 } else { 600 });
    Ok(learner_table(
        &stream,
        CART_POLE_FEATURES,
        &CART_POLE_DEMON_COUNTS,
        budget,
    ))
}

/// Times a slice of the paper's Mountain Car suite on every core and
/// projects its 1000 runs.
fn suite(quick: bool) -> Result<Vec<BenchRecord>> {
    let config = ExperimentConfig::from_toml_str(MOUNTAIN_CAR_SUITE, "mountain_car_suite.toml")
        .context("the embedded Mountain Car suite config")?;
    let total_runs = config.protocol.runs;
    let experiment = config
        .build("mountain_car_suite.toml")
        .context("building the Mountain Car suite")?;
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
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
    let features = "mountain_car_10x10x10".to_string();
    Ok(vec![
        BenchRecord {
            what: "suite_runs".into(),
            learner: "gq_lambda".into(),
            features: features.clone(),
            demons,
            per_second: n as f64 / secs,
            unit: "runs/s".into(),
        },
        BenchRecord {
            what: "suite_demon_updates".into(),
            learner: "gq_lambda".into(),
            features: features.clone(),
            demons,
            per_second: steps as f64 * demons as f64 / secs,
            unit: "demon-updates/s (incl. evaluation)".into(),
        },
        BenchRecord {
            what: "suite_projected".into(),
            learner: "gq_lambda".into(),
            features,
            demons,
            per_second: secs / n as f64 * total_runs as f64,
            unit: format!("seconds for {total_runs} runs on {threads} threads"),
        },
    ])
}
