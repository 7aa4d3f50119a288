//! What the paper publishes: its tables (commented out in its LaTeX source,
//! but part of the paper's record) and the names of the policies that
//! stand for its variants in this project's configs.

/// A published `mean ± sd` (over runs of the per-run mean).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Published {
    /// Mean over runs.
    pub mean: f64,
    /// Standard deviation (over runs; over demons for a shaping's "mean" row).
    pub sd: f64,
}

const fn p(mean: f64, sd: f64) -> Option<Published> {
    Some(Published { mean, sd })
}

/// Runs behind the paper's Mountain Car numbers.
pub const MC_RUNS: usize = 1000;
/// Runs behind the paper's Cart-Pole numbers.
pub const CP_RUNS: usize = 100;

/// Mountain Car scale range C₁.
pub const C1: [f64; 5] = [20.0, 40.0, 60.0, 80.0, 100.0];
/// Mountain Car scale range C₂ (and Cart-Pole's C).
pub const C2: [f64; 5] = [1.0, 10.0, 100.0, 1000.0, 10000.0];

/// Mountain Car potentials: (config name, paper name).
pub const MC_SHAPINGS: [(&str, &str); 3] = [
    ("position", "Position Φ₁"),
    ("height", "Height Φ₂"),
    ("speed", "Speed Φ₃"),
];

/// Cart-Pole potentials: (config name, paper name).
pub const CP_SHAPINGS: [(&str, &str); 2] =
    [("angle", "Angle Φ₁"), ("angular_speed", "Angular speed Φ₂")];

/// The paper's Mountain Car base learner (Table "Mountain car").
pub const MC_BASE: Option<Published> = p(-343.7, 283.0);
/// The paper's tuned ensemble E₂.
pub const MC_E2: Option<Published> = p(-190.3, 53.0);
/// The paper's E_C on C₁ and on C₂.
pub const MC_EC: [Option<Published>; 2] = [p(-177.9, 37.9), p(-187.18, 79.0)];

/// The paper's Mountain Car shaping rows: per shaping, per range (C₁, C₂),
/// (mean, best, worst).
pub const MC_SHAPING_ROWS: [[[Option<Published>; 3]; 2]; 3] = [
    [
        [p(-550.4, 231.15), p(-333.3, 223.0), p(-856.3, 279.9)],
        [p(-871.3, 535.3), p(-338.0, 257.4), p(-1432.0, 453.4)],
    ],
    [
        [p(-944.1, 493.9), p(-286.3, 211.2), p(-1521.4, 144.9)],
        [p(-1234.4, 848.4), p(-318.3, 276.7), p(-1997.5, 1.1)],
    ],
    [
        [p(-160.8, 6.5), p(-156.6, 22.0), p(-172.2, 42.3)],
        [p(-265.6, 82.6), p(-160.6, 27.4), p(-365.2, 309.7)],
    ],
];

/// The paper's Cart-Pole base learner.
pub const CP_BASE: Option<Published> = p(159.5, 57.3);
/// The paper's Cart-Pole shaping rows: per shaping, (mean, best, worst, ensemble).
pub const CP_SHAPING_ROWS: [[Option<Published>; 4]; 2] = [
    [
        p(358.7, 176.2),
        p(563.7, 31.5),
        p(162.8, 60.2),
        p(489.4, 134.4),
    ],
    [
        p(233.1, 94.7),
        p(387.4, 147.2),
        p(166.0, 32.1),
        p(238.4, 70.5),
    ],
];
/// The paper's global Cart-Pole ensemble E_C.
pub const CP_EC: Option<Published> = p(429.4, 130.0);

/// The voting rules, as they appear in policy names (`E1_rank`, …).
pub const RULES: [&str; 2] = ["rank", "majority"];

/// Names a policy may carry for ensemble `base` with voting `rule`:
/// `{base}_{rule}`, then (for rank, the rule the paper reports, and the
/// rule of configs that name one ensemble per experiment) the bare names in
/// `rank_aliases`.
pub fn ensemble_names(base: &str, rule: &str, rank_aliases: &[&str]) -> Vec<String> {
    let mut v = vec![format!("{base}_{rule}")];
    if rule == "rank" {
        v.extend(rank_aliases.iter().map(|s| s.to_string()));
    }
    v
}

/// A demon of a scale grid: `{potential}@{scale}` (the config's naming).
pub fn grid_name(potential: &str, scale: f64) -> String {
    format!("{potential}@{scale}")
}

/// The config names of the paper's experiments: the configs of
/// `experiments/paper/` (the suite `horde reproduce` runs, its parts, its
/// ablations) and the committed seed-2016 tuning rerun
/// (`results/paper/ablations/tuning_seed2016`).
pub const EXPERIMENTS: [&str; 31] = [
    "mountain_car",
    "mountain_car_sensitivity",
    "ablation_offsets_asymmetric",
    "ablation_beta_per_weight",
    "ablation_cartpole_force_5",
    "ablation_cartpole_force_20",
    "ablation_cartpole_tau_0_01",
    "ablation_cartpole_tau_0_04",
    "ablation_cartpole_start_noise",
    "ablation_cartpole_failure_10",
    "ablation_cartpole_failure_100",
    "ablation_cartpole_semi_implicit",
    "ablation_cartpole_velocity_tiles_1_5",
    "ablation_cartpole_velocity_tiles_6",
    "mountain_car_heuristic",
    "mountain_car_scale",
    "mountain_car_suite",
    "mountain_car_f32",
    "mountain_car_tuning",
    "mountain_car_tuning_seed2016",
    "cartpole",
    "cartpole_rapier",
    "ablation_cartpole_terminal_potential_evaluate",
    "ablation_cartpole_trace_form",
    "ablation_cartpole_unclamped",
    "ablation_mountain_car_unclamped",
    "ablation_speed_min_max",
    "ablation_step_sizes_per_weight",
    "ablation_terminal_potential_evaluate",
    "ablation_ties_first",
    "ablation_trace_form",
];

/// The config name of the scale-sensitivity experiment
/// (`experiments/paper/mountain_car_sensitivity.toml`): the tuned demons at
/// every scale the tuning sweep cannot tell from its pick.
pub const SENSITIVITY: &str = "mountain_car_sensitivity";

/// The robustness experiments of the paper report (issue 17): (results
/// subfolder, config file of `experiments/paper/`), in the order
/// `horde reproduce --robustness` runs them. Given with the suite's
/// folders, they add "What decides each verdict" to the report.
pub const ROBUSTNESS: [(&str, &str); 17] = [
    ("mountain_car_sensitivity", "mountain_car_sensitivity.toml"),
    (
        "ablations/offsets_asymmetric",
        "ablation_offsets_asymmetric.toml",
    ),
    ("ablations/beta_per_weight", "ablation_beta_per_weight.toml"),
    (
        "ablations/cartpole_terminal_potential_evaluate",
        "ablation_cartpole_terminal_potential_evaluate.toml",
    ),
    (
        "ablations/cartpole_trace_form",
        "ablation_cartpole_trace_form.toml",
    ),
    (
        "ablations/cartpole_unclamped",
        "ablation_cartpole_unclamped.toml",
    ),
    ("cartpole_rapier", "cartpole_rapier.toml"),
    (
        "ablations/cartpole_force_5",
        "ablation_cartpole_force_5.toml",
    ),
    (
        "ablations/cartpole_force_20",
        "ablation_cartpole_force_20.toml",
    ),
    (
        "ablations/cartpole_tau_0_01",
        "ablation_cartpole_tau_0_01.toml",
    ),
    (
        "ablations/cartpole_tau_0_04",
        "ablation_cartpole_tau_0_04.toml",
    ),
    (
        "ablations/cartpole_start_noise",
        "ablation_cartpole_start_noise.toml",
    ),
    (
        "ablations/cartpole_failure_10",
        "ablation_cartpole_failure_10.toml",
    ),
    (
        "ablations/cartpole_failure_100",
        "ablation_cartpole_failure_100.toml",
    ),
    (
        "ablations/cartpole_semi_implicit",
        "ablation_cartpole_semi_implicit.toml",
    ),
    (
        "ablations/cartpole_velocity_tiles_1_5",
        "ablation_cartpole_velocity_tiles_1_5.toml",
    ),
    (
        "ablations/cartpole_velocity_tiles_6",
        "ablation_cartpole_velocity_tiles_6.toml",
    ),
];

/// Whether the config called `name` is an ablation of one of the paper's
/// experiments (`ablation_*`, and the rapier2d Cart-Pole backend): given
/// with the experiment's own folder, the report tests its claims on it and
/// shows which verdicts it flips.
pub fn is_ablation(name: &str) -> bool {
    name.starts_with("ablation_") || name == "cartpole_rapier"
}

/// Whether a results folder whose config is called `name` is one of the
/// paper's experiments ([`EXPERIMENTS`]): `horde report` then writes the
/// paper's report. (`horde reproduce --quick` names its reduced configs
/// `NAME_quick` and asks for the paper's report itself; a user's own
/// experiment, e.g. `experiments/cartpole_quick.toml`, is not the paper's.)
pub fn is_paper_experiment(name: &str) -> bool {
    EXPERIMENTS.contains(&name)
}
