//! Bad input gives one clear error naming the source, the field and what
//! is allowed; never a panic.

use horde::config::ExperimentConfig;
use horde::error::HordeError;
use horde::experiment::Experiment;
// Links every plugin crate (typetag registrations).
use horde_tests as _;

/// Three policies: `base`, `d3` (shaped by the potential `speed`) and `E`.
const GOOD: &str = include_str!("fixtures/configs/tiny.toml");

/// Reads `text` as the config file `origin` and builds its experiment.
fn build(text: &str, origin: &str) -> horde::error::Result<Experiment> {
    ExperimentConfig::from_toml_str(text, origin).and_then(|c| Experiment::from_config(c, origin))
}

/// Checks that `text`, read as the config file `bad.toml`, is refused with
/// an error whose message holds every one of `parts`.
fn assert_error_mentions(text: &str, parts: &[&str]) {
    let msg = match build(text, "bad.toml") {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => e.to_string(),
    };
    for p in parts {
        assert!(msg.contains(p), "error message lacks `{p}`:\n{msg}");
    }
}

#[test]
fn the_good_config_is_accepted() {
    let exp = build(GOOD, "good.toml").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(exp.policies().len(), 3);
}

#[test]
fn unknown_type() {
    assert_error_mentions(
        &GOOD.replace("type = \"gq_lambda\"", "type = \"gq_lamda\""),
        &["bad.toml", "gq_lamda", "gq_lambda", "tdc", "q_lambda"],
    );
}

#[test]
fn misspelt_field() {
    assert_error_mentions(
        &GOOD.replace("alpha = 0.1", "alpah = 0.1"),
        &["bad.toml", "alpah", "alpha"],
    );
    assert_error_mentions(
        &GOOD.replace("seed = 3", "seed = 3\nsed = 2"),
        &["bad.toml", "sed", "seed"],
    );
}

#[test]
fn gamma_and_lambda_out_of_range_are_reported_together() {
    assert_error_mentions(
        &GOOD
            .replace("gamma = 0.99", "gamma = 1.5")
            .replace("lambda = 0.4", "lambda = -0.1"),
        &[
            "bad.toml",
            "learner.gamma",
            "1.5",
            "[0, 1]",
            "learner.lambda",
            "-0.1",
            "2 problems",
        ],
    );
}

#[test]
fn non_positive_step_size() {
    assert_error_mentions(
        &GOOD.replace("alpha = 0.1", "alpha = 0.0"),
        &["bad.toml", "learner.alpha", "> 0"],
    );
    assert_error_mentions(
        &GOOD.replace("beta = 0.0001", "beta = -1.0"),
        &["learner.beta", "> 0"],
    );
}

#[test]
fn dangling_references() {
    assert_error_mentions(
        &GOOD.replace("potential = \"speed\"", "potential = \"sped\""),
        &["demons[1].potential", "sped", "`speed`"],
    );
    assert_error_mentions(
        &GOOD.replace("demons = [\"*\"]", "demons = [\"d9\"]"),
        &["ensembles[0].demons[0]", "d9", "`base`", "`d3`"],
    );
}

#[test]
fn protocol_counts() {
    assert_error_mentions(
        &GOOD
            .replace("episodes = 4", "episodes = 0")
            .replace("runs = 3", "runs = 0"),
        &["protocol.runs", "protocol.episodes", ">= 1"],
    );
}

#[test]
fn wrong_value_type() {
    assert_error_mentions(
        &GOOD.replace("tilings = 4", "tilings = \"four\""),
        &["bad.toml", "features.tilings", "four", "expected usize"],
    );
    assert_error_mentions(
        &GOOD.replace("scale = 10.0", "scale = \"big\""),
        &["bad.toml", "demons[1].scale", "big"],
    );
}

#[test]
fn unknown_enum_value_lists_the_allowed_ones() {
    assert_error_mentions(
        &GOOD.replace("lambda = 0.4", "lambda = 0.4\ntrace_form = \"rho_whole\""),
        &[
            "bad.toml",
            "learner.trace_form",
            "rho_whole",
            "rho_on_old_trace",
            "rho_on_whole_trace",
        ],
    );
    assert_error_mentions(
        &GOOD.replace("lambda = 0.4", "lambda = 0.4\nties = \"last\""),
        &["learner.ties", "last", "uniform", "first"],
    );
}

#[test]
fn f32_needs_the_batched_layout() {
    assert_error_mentions(
        &GOOD.replace(
            "lambda = 0.4",
            "lambda = 0.4\nprecision = \"f32\"\nlayout = \"per_demon\"",
        ),
        &["bad.toml", "learner.precision", "f32", "batched"],
    );
    assert_error_mentions(
        &GOOD.replace("lambda = 0.4", "lambda = 0.4\nprecision = \"f16\""),
        &["learner.precision", "f16", "f64", "f32"],
    );
    // With the batched layout f32 is accepted.
    let text = GOOD.replace("lambda = 0.4", "lambda = 0.4\nprecision = \"f32\"");
    let built = build(&text, "f32.toml");
    assert!(built.is_ok(), "{:?}", built.err().map(|e| e.to_string()));
}

#[test]
fn errors_are_typed() {
    match build(&GOOD.replace("gamma = 0.99", "gamma = 2.0"), "x.toml") {
        Err(HordeError::Invalid { origin, issues }) => {
            assert_eq!(origin, "x.toml");
            assert_eq!(issues.len(), 1);
            assert_eq!(issues[0].field, "learner.gamma");
        }
        other => panic!("expected HordeError::Invalid, got {other:?}"),
    }
}

/// [`GOOD`] with a `[[demon_grid]]` of the potential `speed` whose `scales`
/// is `scales` (a TOML value).
fn with_grid(scales: &str) -> String {
    GOOD.replace(
        "[[ensembles]]",
        &format!("[[demon_grid]]\npotentials = [\"speed\"]\nscales = {scales}\n[[ensembles]]"),
    )
}

#[test]
fn a_generated_scale_range_expands_to_its_list() {
    let range = "{ from = 1.0, to = 10000.0, count = 5, spacing = \"geometric\" }";
    let generated = ExperimentConfig::from_toml_str(&with_grid(range), "grid.toml")
        .unwrap_or_else(|e| panic!("{e}"));
    let scales = &generated.demon_grid[0].scales;
    assert_eq!((scales[0], scales[4]), (1.0, 10000.0), "endpoints exact");
    for (i, &c) in scales.iter().enumerate() {
        let expected = 10f64.powi(i as i32);
        assert!((c - expected).abs() <= 1e-12 * expected, "{i}: {c}");
    }
    // Read, it is the list: it serialises as one, and a config written
    // with that list is the same config.
    let text = generated.to_toml_string().unwrap_or_else(|e| panic!("{e}"));
    let listed =
        ExperimentConfig::from_toml_str(&text, "listed.toml").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(listed.demon_grid[0].scales, *scales);
    // Built: the base, d3 and one demon per scale, then the ensemble.
    let exp = build(&with_grid(range), "grid.toml").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(exp.policies().len(), 3 + 5);

    let linear = "{ from = -1.0, to = 2.0, count = 4, spacing = \"linear\" }";
    let c = ExperimentConfig::from_toml_str(&with_grid(linear), "grid.toml")
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(c.demon_grid[0].scales, vec![-1.0, 0.0, 1.0, 2.0]);
    let one = "{ from = 3.0, to = 7.0, count = 1, spacing = \"geometric\" }";
    let c = ExperimentConfig::from_toml_str(&with_grid(one), "grid.toml")
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(c.demon_grid[0].scales, vec![3.0]);
    // The same as JSON.
    let json = r#"{"from": 1.0, "to": 100.0, "count": 3, "spacing": "geometric"}"#;
    let r: horde::config::ScaleRange = serde_json::from_str(json).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(r.values(), Ok(vec![1.0, 10.0, 100.0]));
}

#[test]
fn a_bad_scale_range_names_the_grid_and_the_key() {
    let range = |from: &str, to: &str, count: &str, spacing: &str| {
        with_grid(&format!(
            "{{ from = {from}, to = {to}, count = {count}, spacing = \"{spacing}\" }}"
        ))
    };
    assert_error_mentions(
        &range("1.0", "10.0", "0", "geometric"),
        &[
            "bad.toml",
            "demon_grid[0].scales",
            "count is 0",
            "1 to 1048576",
        ],
    );
    assert_error_mentions(
        &range("1.0", "10.0", "2000000", "linear"),
        &["demon_grid[0].scales", "count is 2000000", "1 to 1048576"],
    );
    assert_error_mentions(
        &range("0.0", "10.0", "3", "geometric"),
        &[
            "bad.toml",
            "demon_grid[0].scales",
            "from is 0",
            "> 0",
            "linear",
        ],
    );
    assert_error_mentions(
        &range("1.0", "inf", "3", "linear"),
        &["demon_grid[0].scales", "to is inf", "finite"],
    );
    assert_error_mentions(
        &range("1.0", "10.0", "3", "log"),
        &["demon_grid[0].scales", "log", "geometric", "linear"],
    );
    assert_error_mentions(
        &with_grid("{ from = 1.0, to = 10.0, n = 3, spacing = \"linear\" }"),
        &["demon_grid[0].scales", "`n`", "count"],
    );
    assert_error_mentions(
        &with_grid("\"many\""),
        &[
            "demon_grid[0].scales",
            "a list of scales",
            "from",
            "spacing",
        ],
    );
}
