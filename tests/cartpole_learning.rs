//! Learning on the shipped quick Cart-Pole config (analytic physics), from
//! the library: the angle-shaped demons and their ensemble E1 balance the
//! pole longer than the unshaped base learner.
//!
//! The measure is the paper's: steps balanced per evaluation episode (the
//! `steps` column; at most `max_steps = 1000`). The claim is statistical:
//! each run's mean over its evaluations, compared across runs, the
//! difference exceeding three standard errors (seeded, so reproducible, and
//! it could fail). Reduced to 12 runs × 40 episodes to keep the test quick.

use horde::config::ExperimentConfig;
use horde::experiment::{Experiment, RunResult};
use horde::results::mean_std;
use horde_tests::workspace_root;

fn quick(runs: usize, episodes: usize) -> Experiment {
    let path = workspace_root().join("experiments/cartpole_quick.toml");
    let mut cfg = ExperimentConfig::load(&path).unwrap_or_else(|e| panic!("{e}"));
    cfg.protocol.runs = runs;
    cfg.protocol.episodes = episodes;
    cfg.build("cartpole_quick.toml")
        .unwrap_or_else(|e| panic!("{e}"))
}

fn per_run_mean_steps(exp: &Experiment, results: &[RunResult], policy: &str) -> Vec<f64> {
    let p = exp.policy_index(policy).expect("policy exists");
    results
        .iter()
        .map(|r| {
            let v: Vec<f64> = r
                .evaluations
                .iter()
                .filter(|e| e.policy == p)
                .map(|e| e.steps as f64)
                .collect();
            v.iter().sum::<f64>() / v.len() as f64
        })
        .collect()
}

#[test]
fn angle_shaped_demons_balance_longer_than_the_base_learner() {
    let runs = 12;
    let exp = quick(runs, 40);
    let ids: Vec<usize> = (0..runs).collect();
    let mut results = Vec::new();
    exp.run_many(&ids, 2, &mut |r| {
        results.push(r);
        Ok(())
    })
    .unwrap_or_else(|e| panic!("{e}"));
    results.sort_by_key(|r| r.run);
    let base = per_run_mean_steps(&exp, &results, "base");
    let (mb, sb) = mean_std(&base);
    eprintln!("base: {mb:.1} ± {sb:.1} steps");
    for name in [
        "angle@1",
        "angle@10",
        "angle@100",
        "angle@1000",
        "angle@10000",
        "E1",
    ] {
        let v = per_run_mean_steps(&exp, &results, name);
        let (m, s) = mean_std(&v);
        let se = (s * s / v.len() as f64 + sb * sb / base.len() as f64).sqrt();
        eprintln!(
            "{name}: {m:.1} ± {s:.1} steps (difference {:.1}, se {se:.1})",
            m - mb
        );
        assert!(
            m - mb > 3.0 * se,
            "{name} does not beat base: {m:.1} vs {mb:.1} steps, standard error {se:.1}"
        );
    }
}
