//! Prediction demons and learned potentials through experiment configs
//! (`[[predictions]]`, `[learned_potentials]`, `prediction_states`,
//! `predictions.csv`): round trips, validation, agreement with Monte Carlo
//! returns of the target policy on- and off-policy (and the bias of the
//! ρ-dropping variant), the dynamic shaping identity, and the durable
//! results file.

use horde::config::ExperimentConfig;
use horde::experiment::{Experiment, RunResult};
use horde::results::{read_predictions, ResultsDir, PREDICTIONS_HEADER};
use horde::rng::{run_rng, Stream};
use rand::RngExt;
// links every plugin (the grid world)
use horde_tests as _;

/// A corridor of five cells, start at the left end, goal (terminal) at the
/// right end, reward −1 per step; actions up, right, down, left (up and
/// down, and left at the left end, stay put). `behaviour` and `target` are
/// TOML values; `extra` is appended.
fn corridor(behaviour: &str, target: &str, episodes: usize, extra: &str) -> String {
    format!(
        r#"
name = "corridor_predictions"
seed = 7
prediction_states = [[0.0, 1.0], [0.0, 2.0], [0.0, 3.0]]

[environment]
type = "gridworld"
rows = 1
cols = 5
start = [0, 0]
goal = [0, 4]

[features]
type = "tabular"

[learner]
type = "tdc"
alpha = 0.1
beta = 0.01
gamma = 0.9

[behaviour]
{behaviour}

[[demons]]
name = "base"

[[predictions]]
name = "cost"
cumulant = "reward"
gamma = 0.7
target = {target}
learner = {{ type = "gtd_lambda", alpha = 0.001, beta = 0.0005, lambda = 0.5 }}

[[predictions]]
name = "steps_to_middle"
cumulant = {{ constant = 1.0 }}
gamma = 0.8
termination = {{ dimension = "col", at_least = 2.0 }}
target = {target}
learner = {{ type = "tdc", alpha = 0.002, beta = 0.001 }}

[[predictions]]
name = "next_col"
cumulant = {{ observation = "col" }}
gamma = 0.5
target = {target}
learner = {{ type = "gtd_lambda", alpha = 0.001, beta = 0.0005, lambda = 0.9 }}

[protocol]
runs = 1
episodes = {episodes}
evaluate_every = {episodes}
max_steps = 1000
{extra}
"#
    )
}

const UNIFORM: &str = "type = \"uniform_random\"";
/// Right and left with 0.4 each, up and down with 0.1: ρ = 2.5 for up and
/// down, 0.625 for right and left under a uniform target.
const SKEWED: &str = "type = \"fixed_distribution\"\nweights = [1.0, 4.0, 1.0, 4.0]";

fn experiment(text: &str) -> Experiment {
    let cfg = ExperimentConfig::from_toml_str(text, "corridor.toml")
        .unwrap_or_else(|e| panic!("parse: {e}"));
    Experiment::from_config(cfg, "corridor.toml").unwrap_or_else(|e| panic!("validate: {e}"))
}

/// Monte Carlo returns of prediction `k` (as configured in [`corridor`])
/// from column `col`, following the action distribution `probs`, through
/// the environment itself.
fn monte_carlo(exp: &Experiment, k: usize, col: usize, probs: [f64; 4], seed: u64) -> f64 {
    let mut env = exp.config().environment.clone();
    let mut rng = run_rng(seed, col as u64, Stream::Evaluation);
    let episodes = 40_000;
    let mut total = 0.0;
    let mut obs = [0.0; 2];
    for _ in 0..episodes {
        // the start cell is (0, 0); walk right to `col` with no cost counted
        env.reset(&mut rng, &mut obs);
        for _ in 0..col {
            let _ = env.step(1, &mut rng, &mut obs);
        }
        let mut discount = 1.0;
        loop {
            let u: f64 = rng.random_range(0.0..1.0);
            let mut a = 0;
            let mut acc = probs[0];
            while u >= acc && a < 3 {
                a += 1;
                acc += probs[a];
            }
            let out = env
                .step(a, &mut rng, &mut obs)
                .unwrap_or_else(|e| panic!("{e}"));
            let (c, gamma, ends) = match k {
                0 => (out.reward, 0.7, false),
                1 => (1.0, 0.8, obs[1] >= 2.0),
                _ => (obs[1], 0.5, false),
            };
            total += discount * c;
            discount *= if out.terminated || ends { 0.0 } else { gamma };
            if discount < 1e-12 {
                break;
            }
        }
    }
    total / episodes as f64
}

/// Each prediction's final value at columns 0 (the start state), 1, 2, 3.
fn final_predictions(r: &RunResult, k: usize) -> Vec<f64> {
    let last = r.predictions.iter().map(|p| p.episode).max().unwrap_or(0);
    let mut v: Vec<(usize, f64)> = r
        .predictions
        .iter()
        .filter(|p| p.episode == last && p.prediction == k)
        .map(|p| (p.state, p.value))
        .collect();
    v.sort_by_key(|&(s, _)| s);
    v.into_iter().map(|(_, x)| x).collect()
}

fn max_error(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Tolerance against Monte Carlo: MC standard errors are below 0.01
/// (40 000 returns per state); the constant steps (α = 0.001, 0.002)
/// leave the tabular estimates a noise of a few hundredths.
const TOL: f64 = 0.1;

#[test]
fn config_predictions_match_monte_carlo_on_and_off_policy_and_dropping_rho_is_biased() {
    let uniform = [0.25; 4];
    let skewed = [0.1, 0.4, 0.1, 0.4];
    let on = experiment(&corridor(UNIFORM, "\"uniform\"", 50_000, ""));
    let truth: Vec<Vec<f64>> = (0..3)
        .map(|k| {
            (0..4)
                .map(|c| monte_carlo(&on, k, c, uniform, 11))
                .collect()
        })
        .collect();
    let behaviour_truth: Vec<Vec<f64>> = (0..3)
        .map(|k| (0..4).map(|c| monte_carlo(&on, k, c, skewed, 12)).collect())
        .collect();
    let on = on.run(0).unwrap_or_else(|e| panic!("{e}"));
    let off_exp = experiment(&corridor(SKEWED, "\"uniform\"", 50_000, ""));
    let off = off_exp.run(0).unwrap_or_else(|e| panic!("{e}"));
    let mut dropped_exp = experiment(&corridor(SKEWED, "\"uniform\"", 50_000, ""));
    dropped_exp.drop_importance_ratios();
    let dropped = dropped_exp.run(0).unwrap_or_else(|e| panic!("{e}"));
    // The behaviour's own values, learned on-policy (target = behaviour).
    let beh = experiment(&corridor(SKEWED, "\"behaviour\"", 50_000, ""))
        .run(0)
        .unwrap_or_else(|e| panic!("{e}"));
    for k in 0..3 {
        let (v_on, v_off, v_drop, v_beh) = (
            final_predictions(&on, k),
            final_predictions(&off, k),
            final_predictions(&dropped, k),
            final_predictions(&beh, k),
        );
        let mc = &truth[k];
        eprintln!(
            "prediction {k}: MC {mc:?}\n  on {v_on:?}\n  off {v_off:?}\n  dropped {v_drop:?}\n  behaviour MC {:?} learned {v_beh:?}",
            behaviour_truth[k]
        );
        assert!(
            max_error(&v_on, mc) < TOL,
            "{k} on-policy: {v_on:?} vs {mc:?}"
        );
        assert!(
            max_error(&v_off, mc) < TOL,
            "{k} off-policy: {v_off:?} vs {mc:?}"
        );
        assert!(
            max_error(&v_beh, &behaviour_truth[k]) < TOL,
            "{k} target = behaviour: {v_beh:?} vs {:?}",
            behaviour_truth[k]
        );
        // Without ρ the learner predicts the behaviour's values instead.
        assert!(
            max_error(&v_drop, mc) > 2.0 * TOL,
            "{k} without ρ: {v_drop:?} should miss {mc:?}"
        );
        assert!(
            max_error(&v_drop, &behaviour_truth[k]) < TOL,
            "{k} without ρ: {v_drop:?} vs the behaviour's {:?}",
            behaviour_truth[k]
        );
    }
}

/// A config with every kind of cumulant, target, termination, learner and
/// learned potential.
fn everything() -> String {
    corridor(
        SKEWED,
        "{ greedy = \"E\" }",
        4,
        r#"
[potentials.distance]
type = "gridworld_distance"
goal = [0, 4]

[learned_potentials.v_cost]
prediction = "cost"
[learned_potentials.v_base]
value = "base"

[[predictions]]
name = "distance_ahead"
cumulant = { potential = "distance" }
gamma = 0.5
target = "behaviour"
learner = { type = "gtd_lambda", alpha = 0.1, beta = 0.0, lambda = 0.0, step_sizes = "per_weight" }

[[predictions]]
name = "learned_ahead"
cumulant = { potential = "v_base" }
gamma = 0.0
target = { greedy = "shaped" }
learner = { type = "tdc", alpha = 0.1, beta = 0.01 }

[[demons]]
name = "shaped"
potential = "v_cost"
scale = 2.0

[[demons]]
name = "by_value"
potential = "v_base"

[[demons]]
name = "by_distance"
potential = "distance"

[[ensembles]]
name = "E"
demons = ["shaped", "by_*"]
voting = { type = "majority" }
"#,
    )
}

#[test]
fn predictions_and_learned_potentials_round_trip_through_toml_and_json() {
    let text = everything();
    let cfg =
        ExperimentConfig::from_toml_str(&text, "everything.toml").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(cfg.predictions.len(), 5);
    assert_eq!(cfg.learned_potentials.len(), 2);
    assert_eq!(cfg.prediction_states.len(), 3);
    let json = |c: &ExperimentConfig| serde_json::to_value(c).unwrap_or_default();
    let toml_text = cfg.to_toml_string().unwrap_or_else(|e| panic!("{e}"));
    let back = ExperimentConfig::from_toml_str(&toml_text, "back.toml")
        .unwrap_or_else(|e| panic!("{e}\n{toml_text}"));
    assert_eq!(json(&back), json(&cfg));
    assert_eq!(back.predictions, cfg.predictions);
    assert_eq!(back.learned_potentials, cfg.learned_potentials);
    let json_text = serde_json::to_string(&cfg).unwrap_or_default();
    let back = ExperimentConfig::from_json_str(&json_text, "back.json")
        .unwrap_or_else(|e| panic!("{e}\n{json_text}"));
    assert_eq!(json(&back), json(&cfg));
    assert_eq!(back.predictions, cfg.predictions);
    // And it validates and runs, recording 5 predictions × 4 states × 2
    // evaluations (episode 4 of 4 with evaluate_every = 4: one).
    let exp = Experiment::from_config(back, "back.json").unwrap_or_else(|e| panic!("{e}"));
    let r = exp.run(0).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(r.predictions.len(), 5 * 4);
    assert!(r.predictions.iter().all(|p| p.value.is_finite()));
    // A config without the new sections serialises without them.
    let plain = ExperimentConfig::from_toml_str(
        &std::fs::read_to_string(
            horde_tests::workspace_root().join("experiments/cartpole_quick.toml"),
        )
        .unwrap_or_default(),
        "cartpole_quick.toml",
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let s = plain.to_toml_string().unwrap_or_default();
    assert!(
        !s.contains("predictions") && !s.contains("learned_potentials"),
        "{s}"
    );
}

/// The error text of validating `text`.
fn error_of(text: &str) -> String {
    match ExperimentConfig::from_toml_str(text, "bad.toml") {
        Err(e) => e.to_string(),
        Ok(cfg) => match Experiment::from_config(cfg, "bad.toml") {
            Err(e) => e.to_string(),
            Ok(_) => String::from("<accepted>"),
        },
    }
}

#[test]
fn mistakes_in_predictions_are_errors_naming_the_field_and_the_allowed_values() {
    let good = everything();
    let cases: &[(&str, &str, &[&str])] = &[
        (
            "cumulant = { observation = \"col\" }",
            "cumulant = { observation = \"colour\" }",
            &[
                "predictions[2].cumulant.observation",
                "unknown observation dimension `colour`",
                "`row`, `col`",
            ],
        ),
        (
            "termination = { dimension = \"col\", at_least = 2.0 }",
            "termination = { dimension = \"x\", at_least = 2.0 }",
            &["predictions[1].termination.dimension", "`x`"],
        ),
        (
            "target = { greedy = \"shaped\" }",
            "target = { greedy = \"nobody\" }",
            &[
                "predictions[4].target.greedy",
                "`nobody` names no demon or ensemble",
                "`base`",
                "`E`",
            ],
        ),
        (
            "cumulant = { potential = \"distance\" }",
            "cumulant = { potential = \"nothing\" }",
            &[
                "predictions[3].cumulant.potential",
                "unknown potential `nothing`",
                "`distance`",
                "`v_base`",
            ],
        ),
        (
            "prediction = \"cost\"",
            "prediction = \"costs\"",
            &[
                "learned_potentials.v_cost.prediction",
                "unknown prediction `costs`",
                "`cost`",
            ],
        ),
        (
            "value = \"base\"",
            "value = \"E\"",
            &["learned_potentials.v_base.value", "`E` names no demon"],
        ),
        (
            "gamma = 0.7",
            "gamma = 1.5",
            &["predictions[0].gamma", "[0, 1]"],
        ),
        (
            "alpha = 0.001, beta = 0.0005, lambda = 0.5",
            "alpha = 0.0, beta = -1.0, lambda = 2.0",
            &[
                "predictions[0].learner.alpha",
                "predictions[0].learner.beta",
                "predictions[0].learner.lambda",
            ],
        ),
        (
            "name = \"next_col\"",
            "name = \"cost\"",
            &["predictions[2].name", "used twice"],
        ),
        (
            "prediction_states = [[0.0, 1.0], [0.0, 2.0], [0.0, 3.0]]",
            "prediction_states = [[0.0, 1.0], [0.0], [0.0, 3.0]]",
            &["prediction_states[1]", "has 1 values", "2 (`row`, `col`)"],
        ),
        (
            "[potentials.distance]",
            "[output]\ncheckpoint_every = 2\n[potentials.distance]",
            &["output.checkpoint_every", "not with [[predictions]]"],
        ),
        (
            "[learned_potentials.v_base]",
            "[learned_potentials.distance]\nvalue = \"base\"\n[learned_potentials.v_base]",
            &["learned_potentials.distance", "names must be unique"],
        ),
        (
            "target = \"behaviour\"",
            "target = \"greedyy\"",
            &[
                "predictions[3].target",
                "unknown variant `greedyy`",
                "`uniform`, `behaviour`, `greedy`",
            ],
        ),
        (
            "target = \"behaviour\"",
            "target = \"greedy\"",
            &["predictions[3].target.greedy", "expected newtype variant"],
        ),
        (
            "type = \"tdc\", alpha = 0.1, beta = 0.01 }",
            "type = \"tdc\", alpha = 0.1, beta = 0.01, lambda = 0.5 }",
            &["unknown field `lambda`", "alpha", "beta"],
        ),
        (
            "type = \"gtd_lambda\", alpha = 0.001",
            "type = \"gtd\", alpha = 0.001",
            &["unknown variant `gtd`", "gtd_lambda", "tdc"],
        ),
    ];
    assert_eq!(error_of(&good), "<accepted>");
    for (from, to, wants) in cases {
        assert!(good.contains(from), "{from}");
        let bad = good.replacen(from, to, 1);
        let err = error_of(&bad);
        for want in *wants {
            assert!(err.contains(want), "{to}: `{want}` not in\n{err}");
        }
    }
}

#[test]
fn predictions_csv_is_written_run_by_run_and_an_interrupted_folder_loses_nothing() {
    let text =
        corridor(SKEWED, "\"uniform\"", 6, "").replace("evaluate_every = 6", "evaluate_every = 2");
    let exp = experiment(&text);
    let runs: Vec<RunResult> = (0..3)
        .map(|r| exp.run(r).unwrap_or_else(|e| panic!("{e}")))
        .collect();
    // 3 evaluations × 3 predictions × 4 states per run
    assert!(runs.iter().all(|r| r.predictions.len() == 3 * 3 * 4));
    let meta = serde_json::json!({});
    let root = std::env::temp_dir().join(format!("horde-predictions-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    // Uninterrupted, runs handed over out of order.
    let whole = root.join("whole");
    let (mut d, done) =
        ResultsDir::open(&whole, &text, &exp, true).unwrap_or_else(|e| panic!("{e}"));
    assert!(done.is_empty());
    for k in [2, 0, 1] {
        d.append(&exp, &runs[k]).unwrap_or_else(|e| panic!("{e}"));
    }
    let mut all = runs.clone();
    d.finish(&exp, &mut all, &meta)
        .unwrap_or_else(|e| panic!("{e}"));
    let file = std::fs::read_to_string(whole.join("predictions.csv")).unwrap_or_default();
    let mut lines = file.lines();
    assert_eq!(lines.next(), Some(PREDICTIONS_HEADER));
    assert_eq!(lines.count(), 3 * 36);
    let read =
        read_predictions(&whole.join("predictions.csv"), &exp).unwrap_or_else(|e| panic!("{e}"));
    for r in &runs {
        assert_eq!(read.get(&r.run), Some(&r.predictions), "run {}", r.run);
    }
    assert!(file.contains("\n1,2,steps_to_middle,3,"), "{file}");
    // Interrupted: run 1 is done, run 0's predictions are half written (a
    // crash after its predictions but before its curves rows), then the
    // folder is resumed.
    let cut = root.join("cut");
    let (mut d, _) = ResultsDir::open(&cut, &text, &exp, true).unwrap_or_else(|e| panic!("{e}"));
    d.append(&exp, &runs[1]).unwrap_or_else(|e| panic!("{e}"));
    drop(d);
    {
        use std::io::Write;
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(cut.join("predictions.csv"))
            .unwrap_or_else(|e| panic!("{e}"));
        let _ = f.write_all(b"0,2,cost,0,-1.5\n0,2,cost,1,-0.");
    }
    let (mut d, done) =
        ResultsDir::open(&cut, &text, &exp, false).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(done.iter().map(|r| r.run).collect::<Vec<_>>(), [1]);
    assert_eq!(done[0].predictions, runs[1].predictions);
    d.append(&exp, &runs[0]).unwrap_or_else(|e| panic!("{e}"));
    d.append(&exp, &runs[2]).unwrap_or_else(|e| panic!("{e}"));
    let mut all = vec![done[0].clone(), runs[0].clone(), runs[2].clone()];
    d.finish(&exp, &mut all, &meta)
        .unwrap_or_else(|e| panic!("{e}"));
    for f in ["predictions.csv", "curves.csv", "summary.json"] {
        assert_eq!(
            std::fs::read(cut.join(f)).unwrap_or_default(),
            std::fs::read(whole.join(f)).unwrap_or_default(),
            "{f}"
        );
    }
    // A run done in curves.csv whose predictions are missing runs again.
    let lost = root.join("lost");
    let (mut d, _) = ResultsDir::open(&lost, &text, &exp, true).unwrap_or_else(|e| panic!("{e}"));
    d.append(&exp, &runs[0]).unwrap_or_else(|e| panic!("{e}"));
    drop(d);
    let _ = std::fs::write(
        lost.join("predictions.csv"),
        format!("{PREDICTIONS_HEADER}\n"),
    );
    let (_d, done) = ResultsDir::open(&lost, &text, &exp, false).unwrap_or_else(|e| panic!("{e}"));
    assert!(done.is_empty());
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn shaping_with_a_learned_potential_telescopes_over_recorded_episodes() {
    // A demon shaped by the prediction of a GVF that learns fast (α = 0.5
    // on one active feature), so Φ changes at nearly every step, and one
    // by the control demon's own value estimate.
    let text = corridor(
        UNIFORM,
        "\"behaviour\"",
        3,
        r#"
[learned_potentials.v_cost]
prediction = "cost"
[learned_potentials.v_base]
value = "base"
[[demons]]
name = "shaped"
potential = "v_cost"
scale = 3.0
[[demons]]
name = "by_value"
potential = "v_base"
scale = 1.0
"#,
    )
    .replace(
        "alpha = 0.001, beta = 0.0005, lambda = 0.5",
        "alpha = 0.5, beta = 0.1, lambda = 0.5",
    );
    let exp = experiment(&text);
    let gamma = 0.9; // the control learner's
    let mut horde = exp.new_horde();
    let mut env = exp.config().environment.clone();
    let mut rng = run_rng(3, 0, Stream::Behaviour);
    let (mut obs, mut next) = ([0.0; 2], [0.0; 2]);
    let mut changed = 0;
    let mut q = [0.0; 4];
    for episode in 0..20 {
        env.reset(&mut rng, &mut obs);
        assert!(horde.begin_episode(&obs).is_ok());
        // slots: no hand-made potential is used, so v_base is 0, v_cost 1
        let phi0 =
            [horde.current_potential(0), horde.current_potential(1)].map(|p| p.unwrap_or(f64::NAN));
        let mut last = phi0;
        let mut sum = [0.0; 2];
        let mut discount = 1.0;
        let mut terminal = false;
        for _ in 0..15 {
            let a = rng.random_range(0..4usize);
            let out = env
                .step(a, &mut rng, &mut next)
                .unwrap_or_else(|e| panic!("{e}"));
            // Φ_{t+1}(s_{t+1}) with the weights before this transition's update
            let arrive_cost = horde.prediction(0, &next).unwrap_or(f64::NAN);
            assert!(horde.q_values(0, &next, &mut q).is_ok());
            let arrive_value = q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let before = horde.prediction(0, &obs).unwrap_or(f64::NAN);
            assert!(horde
                .learn(a, 0.25, out.reward, &next, out.terminated)
                .is_ok());
            changed += usize::from(horde.prediction(0, &obs).unwrap_or(f64::NAN) != before);
            let rewards = horde.last_rewards().to_vec();
            let f = [
                (rewards[2] - out.reward) / 1.0,
                (rewards[1] - out.reward) / 3.0,
            ];
            let now = if out.terminated {
                [0.0, 0.0]
            } else {
                [arrive_value, arrive_cost]
            };
            if !out.terminated {
                assert_eq!(horde.current_potential(0), Some(arrive_value));
                assert_eq!(horde.current_potential(1), Some(arrive_cost));
            }
            for k in 0..2 {
                assert!(
                    (f[k] - (gamma * now[k] - last[k])).abs() < 1e-9,
                    "F = {f:?}"
                );
                sum[k] += discount * f[k];
            }
            discount *= gamma;
            last = now;
            obs = next;
            if out.terminated {
                terminal = true;
                break;
            }
        }
        // Σ γ^t F_t = γ^T Φ_T(s_T) − Φ_0(s_0) (Φ_T = 0 at a terminal state)
        for k in 0..2 {
            let end = if terminal { 0.0 } else { discount * last[k] };
            assert!(
                (sum[k] - (end - phi0[k])).abs() < 1e-9,
                "episode {episode}, potential {k}: {} vs {}",
                sum[k],
                end - phi0[k]
            );
        }
    }
    assert!(changed > 50, "{changed}");
}

#[test]
fn a_diverging_prediction_demon_ends_the_run_with_an_error_in_either_health_mode() {
    // "cost" with a step size far too large for its features: its weights
    // grow without bound; no policy can be marked for it, so both modes
    // refuse to record its predictions
    for mode in ["mark", "stop"] {
        let text = corridor(
            SKEWED,
            "\"uniform\"",
            200,
            &format!("[health]\non_divergence = \"{mode}\"\nweight_bound = 1e6"),
        )
        .replacen(
            "alpha = 0.001, beta = 0.0005, lambda = 0.5",
            "alpha = 40.0, beta = 0.0005, lambda = 0.5",
            1,
        );
        let exp = experiment(&text);
        let err = exp.run(0).expect_err("the prediction diverges").to_string();
        assert!(
            err.contains("prediction demon `cost` diverged"),
            "{mode}: {err}"
        );
        assert!(err.contains("health.weight_bound"), "{mode}: {err}");
    }
    // the same config with the configured step sizes runs
    let fine = corridor(SKEWED, "\"uniform\"", 200, "[health]\nweight_bound = 1e6");
    assert!(experiment(&fine).run(0).is_ok());
}
