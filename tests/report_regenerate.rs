//! The committed report regenerates, byte for byte, from the committed result
//! CSVs (`results/paper/`): `horde report` over [`folders`] (the command is
//! in docs/reproduction.md; `horde reproduce` writes the same).

use horde_report::data::ResultSet;
use horde_tests::workspace_root;

/// The folders of the committed report: the paper suite, the tuning sweep,
/// then the robustness folders (scale sensitivity, full-scale ablations).
fn folders() -> Vec<&'static str> {
    let mut v = vec!["mountain_car", "cartpole", "mountain_car_tuning"];
    v.extend(horde_report::paper::ROBUSTNESS.iter().map(|r| r.0));
    v
}

#[test]
fn the_committed_report_regenerates_from_the_committed_csvs() {
    let root = workspace_root().join("results/paper");
    let committed = root.join("report.md");
    let Ok(expected) = std::fs::read_to_string(&committed) else {
        eprintln!(
            "{} is not there: nothing to regenerate",
            committed.display()
        );
        return;
    };
    let sets: Vec<ResultSet> = folders()
        .iter()
        .map(|f| root.join(f))
        .filter(|d| d.join("curves.csv").exists() || d.join("curves.csv.gz").exists())
        .map(|d| ResultSet::load(&d).unwrap())
        .collect();
    assert!(
        !sets.is_empty(),
        "results/paper has a report but no results folders"
    );
    let out = std::env::temp_dir().join(format!("horde-report-regen-{}", std::process::id()));
    // the paper's folders are recognised by their names: no option needed
    let report =
        horde_report::build_report(&sets, &out, &horde_report::ReportOptions::default()).unwrap();
    assert_eq!(report.kind, horde_report::ReportKind::Paper);
    assert!(
        report.markdown == expected,
        "results/paper/report.md differs from the report regenerated from results/paper/*/curves.csv; \
         regenerate it with `horde report` (see docs/reproduction.md)"
    );
    // every figure the report links to was drawn, as SVG and PNG
    assert_eq!(report.figures.len(), 8);
    for f in &report.figures {
        assert!(f.exists(), "{}", f.display());
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_report_of_a_small_folder_has_every_section() {
    // a results folder made here, from a run of the heuristic config at a tiny scale
    let dir = std::env::temp_dir().join(format!("horde-report-small-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let path = workspace_root().join("experiments/paper/mountain_car_heuristic.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let reduced = horde_report::reduced_config(&text, 4, 10, 5).unwrap();
    let cfg = horde::config::ExperimentConfig::from_toml_str(&reduced, "small").unwrap();
    let exp = horde::experiment::Experiment::from_config(cfg, "small").unwrap();
    let (mut out, _) = horde::results::ResultsDir::open(&dir, &reduced, &exp, true).unwrap();
    let mut results = Vec::new();
    for r in 0..4 {
        let res = exp.run(r).unwrap();
        out.append(&exp, &res).unwrap();
        results.push(res);
    }
    out.finish(
        &exp,
        &mut results,
        &serde_json::json!({"wall_time_s": 1.5, "threads": 1}),
    )
    .unwrap();
    let sets = vec![ResultSet::load(&dir).unwrap()];
    assert_eq!(sets[0].complete_runs, vec![0, 1, 2, 3]);
    assert_eq!(sets[0].get("d3").unwrap().episodes, vec![5, 10]);
    // a reduced config's name (`..._quick`) is not one of the paper's: ask for its report
    let report = horde_report::paper_report(&sets, &dir).unwrap();
    let md = &report.markdown;
    for needle in [
        "## The paper's claims",
        "| MC-1c |",
        "## Mountain Car: choice of heuristic",
        "-343.7 ± 283.0",
        "## Rank versus majority voting",
        "## Every policy",
        "| E2_majority | 4 |",
        "not run",
    ] {
        assert!(md.contains(needle), "the report lacks `{needle}`:\n{md}");
    }
    assert!(dir.join("figures/mc_heuristic.png").exists());
    assert!(dir.join("figures/mc_heuristic.svg").exists());
    // the same folder gives the same report
    let again = horde_report::paper_report(&sets, &dir).unwrap();
    assert_eq!(&again.markdown, md);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_sensitivity_config_holds_every_combination_the_tuning_sweep_cannot_tell_apart() {
    use horde_report::robustness::{tuned_demon, tuned_ensemble, tuned_sets};
    let root = workspace_root();
    let tuning = ResultSet::load(&root.join("results/paper/mountain_car_tuning")).unwrap();
    let sets = tuned_sets(&tuning);
    assert_eq!(sets.len(), 3);
    // the picks are the scales of the paper configs
    let picks: Vec<f64> = sets.iter().map(|s| s.pick).collect();
    assert_eq!(picks, vec![30.0, 20.0, 50.0]);
    let path = root.join("experiments/paper/mountain_car_sensitivity.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let cfg = horde::config::ExperimentConfig::from_toml_str(&text, "sensitivity").unwrap();
    let exp = horde::experiment::Experiment::from_config(cfg, "sensitivity").unwrap();
    let names: std::collections::BTreeSet<String> =
        exp.policies().iter().map(|p| p.0.clone()).collect();
    let scales = |i: usize| sets[i].scales.iter().map(|s| s.0).collect::<Vec<f64>>();
    let mut expected = std::collections::BTreeSet::new();
    expected.insert("base".to_string());
    for i in 0..3 {
        for c in scales(i) {
            expected.insert(tuned_demon(&sets, i, c));
        }
    }
    for rule in ["rank", "majority"] {
        for a in scales(0) {
            for b in scales(1) {
                expected.insert(tuned_ensemble(&sets, &[a, b], rule));
                for c in scales(2) {
                    expected.insert(tuned_ensemble(&sets, &[a, b, c], rule));
                }
            }
        }
    }
    // exactly the combinations: none missing, none extra
    assert_eq!(names, expected);
    assert_eq!(names.len(), 1 + 12 + 2 * (16 + 64));
}
