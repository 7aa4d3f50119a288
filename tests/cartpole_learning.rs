//! Learning on the shipped quick Cart-Pole config (analytic physics), from
//! the library: the angle-shaped demons and their ensemble E1 balance the
//! pole longer than the unshaped base learner.
//!
//! The measure is the paper's: steps balanced per evaluation episode (the
//! `steps` column; at most `max_steps = 1000`). The claim is statistical:
//! each run's mean over its evaluations, compared across runs, the
//! difference exceeding three standard errors (seeded, so reproducible, and
//! it could fail). Reduced to 12 runs × 40 episodes to keep the test quick.

use horde::experiment::Evaluation;
use horde::results::mean_std;
use horde_tests::{per_run_means, run_all, shipped};

#[test]
fn angle_shaped_demons_balance_longer_than_the_base_learner() {
    let runs = 12;
    let exp = shipped("cartpole_quick.toml", runs, 40);
    let results = run_all(&exp, runs, 2);
    let steps = |e: &Evaluation| e.steps as f64;
    let base = per_run_means(&exp, &results, "base", steps);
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
        let v = per_run_means(&exp, &results, name, steps);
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
