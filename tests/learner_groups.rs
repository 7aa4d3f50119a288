//! Learner groups: several learners in one Horde learn from one stream
//! without interacting, a single `[learner]` is the old experiment exactly,
//! and every mistake in naming learners is an error naming its field.

use horde::config::ExperimentConfig;
use horde::experiment::Experiment;
use horde_tests::learn;

/// The parts every config of this file shares: Mountain Car, the paper's
/// tile coder, the speed potential, 2 runs of 6 episodes.
const COMMON: &str = r#"
seed = 7
[environment]
type = "mountain_car"
[features]
type = "tile_coder"
tilings = 10
tiles = [10, 10]
[potentials.speed]
type = "speed"
[potentials.height]
type = "height"
[protocol]
runs = 2
episodes = 6
evaluate_every = 3
max_steps = 400
"#;

const TDC: &str = "type = \"tdc\"\nalpha = 0.1\nbeta = 0.0001\ngamma = 0.99";
const GQ: &str = "type = \"gq_lambda\"\nalpha = 0.1\nbeta = 0.0001\ngamma = 0.99\nlambda = 0.7";
const GQ_PER_DEMON: &str =
    "type = \"gq_lambda\"\nalpha = 0.1\nbeta = 0.0001\ngamma = 0.9\nlambda = 0.4\nlayout = \"per_demon\"";

fn build(text: &str) -> Result<Experiment, horde::HordeError> {
    Experiment::from_config(
        ExperimentConfig::from_toml_str(text, "groups.toml")?,
        "groups.toml",
    )
}

fn built(text: &str) -> Experiment {
    build(text).unwrap_or_else(|e| panic!("{e}\n{text}"))
}

/// One learner alone, with the base demon and speed@50, height@20.
fn alone(learner: &str) -> Experiment {
    built(&format!(
        "{COMMON}[learner]\n{learner}\n[[demon_grid]]\npotentials = [\"speed\", \"height\"]\nscales = [50.0, 20.0]\nunshaped = true\n"
    ))
}

#[test]
fn groups_do_not_interact_each_demon_learns_what_it_learns_alone() {
    // Three learners of different types, γ and layouts, in one Horde; the
    // grids' demons per learner, and an ensemble across learners.
    let three = built(&format!(
        "{COMMON}
[[learners]]
name = \"tdc\"
{TDC}
[[learners]]
name = \"gq\"
{GQ}
[[learners]]
name = \"ref\"
{GQ_PER_DEMON}
[[demon_grid]]
potentials = [\"speed\", \"height\"]
scales = [50.0, 20.0]
learners = [\"*\"]
unshaped = true
[[ensembles]]
name = \"mixed\"
demons = [\"speed@50/*\", \"base/tdc\"]
voting = {{ type = \"rank\" }}
"
    ));
    assert_eq!(three.learners().len(), 3);
    assert_eq!(three.demons().len(), 15);
    for (name, spec) in [("tdc", TDC), ("gq", GQ), ("ref", GQ_PER_DEMON)] {
        let one = alone(spec);
        for run in [0, 1] {
            let a = learn(&three, run, 6, usize::MAX);
            let b = learn(&one, run, 6, usize::MAX);
            for (j, d) in one.demons().iter().enumerate() {
                let i = three
                    .demons()
                    .iter()
                    .position(|x| x.name == format!("{}/{name}", d.name))
                    .unwrap_or_else(|| panic!("{}/{name}", d.name));
                assert_eq!(
                    three.demons()[i].learner,
                    three
                        .learners()
                        .iter()
                        .position(|l| l.0 == name)
                        .unwrap_or(99)
                );
                let (ta, tb) = (a.weights("theta", i), b.weights("theta", j));
                let (wa, wb) = (a.weights("w", i), b.weights("w", j));
                assert!(ta.as_ref().is_some_and(|t| t.iter().any(|&x| x != 0.0)));
                let bits = |v: Option<Vec<f64>>| {
                    v.map(|v| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
                };
                assert_eq!(bits(ta), bits(tb), "run {run}: θ of {}/{name}", d.name);
                assert_eq!(bits(wa), bits(wb), "run {run}: w of {}/{name}", d.name);
                // and each demon is shaped with its own learner's γ
                assert_eq!(a.gamma(i), b.gamma(j));
            }
        }
    }
    // The whole experiment runs, the mixed ensemble included.
    let results = horde_tests::run_all(&three, 2, 2);
    assert_eq!(results.len(), 2);
    assert!(three.policy_index("mixed").is_some());
}

#[test]
fn a_learner_grid_crosses_the_demon_grid_with_readable_names() {
    let exp = built(&format!(
        "{COMMON}
[[learner_grid]]
type = [\"tdc\", \"gq_lambda\"]
alpha = 0.1
beta = 0.0001
gamma = 0.99
lambda = [0.0, 0.4]
[[demon_grid]]
potentials = [\"speed\"]
scales = [50.0]
learners = [\"gq(*\"]
[[ensembles]]
name = \"speed_gq\"
demons = [\"speed@50/*\"]
voting = {{ type = \"rank\" }}
"
    ));
    let learners: Vec<&str> = exp.learners().iter().map(|l| l.0.as_str()).collect();
    assert_eq!(learners, ["tdc", "gq(λ=0)", "gq(λ=0.4)"]);
    let demons: Vec<&str> = exp.demons().iter().map(|d| d.name.as_str()).collect();
    assert_eq!(demons, ["speed@50/gq(λ=0)", "speed@50/gq(λ=0.4)"]);
    assert_eq!(exp.ensembles()[0].members, [0, 1]);
}

#[test]
fn one_learner_is_the_old_experiment_bit_for_bit() {
    // A single [learner] and the same learner as the one named group give
    // the same weights; the single form also serialises as it always did
    // (no `learners` key), so results folders of old configs resume.
    let single = alone(GQ);
    let named = built(&format!(
        "{COMMON}[[learners]]\nname = \"only\"\n{GQ}\n[[demon_grid]]\npotentials = [\"speed\", \"height\"]\nscales = [50.0, 20.0]\nunshaped = true\n"
    ));
    let names: Vec<&str> = named.demons().iter().map(|d| d.name.as_str()).collect();
    assert_eq!(
        names,
        ["base", "speed@50", "speed@20", "height@50", "height@20"]
    );
    let (a, b) = (
        learn(&single, 1, 6, usize::MAX),
        learn(&named, 1, 6, usize::MAX),
    );
    for d in 0..5 {
        assert_eq!(a.weights("theta", d), b.weights("theta", d));
    }
    let text = single.config().to_toml_string().unwrap_or_default();
    assert!(
        text.contains("[learner]") && !text.contains("learners"),
        "{text}"
    );
}

#[test]
fn naming_mistakes_are_errors_that_name_the_field() {
    let two =
        format!("{COMMON}[[learners]]\nname = \"a\"\n{TDC}\n[[learners]]\nname = \"b\"\n{GQ}\n");
    for (extra, field, want) in [
        (
            "[[demons]]\nname = \"x\"",
            "demons[0].learner",
            "missing: the experiment has several learners",
        ),
        (
            "[[demons]]\nname = \"x\"\nlearner = \"c\"",
            "demons[0].learner",
            "unknown learner `c` (learners: `a`, `b`)",
        ),
        (
            "[[demon_grid]]\npotentials = [\"speed\"]\nscales = [1.0]",
            "demon_grid[0].learners",
            "missing",
        ),
        (
            "[[demon_grid]]\npotentials = [\"speed\"]\nscales = [1.0]\nlearners = [\"z*\"]",
            "demon_grid[0].learners[0]",
            "`z*` names no learner",
        ),
        (
            &format!(
                "[[learners]]\nname = \"a\"\n{TDC}\n[[demons]]\nname = \"x\"\nlearner = \"a\""
            ),
            "learners[2].name",
            "used twice",
        ),
        (
            &format!("[learner]\n{TDC}\n[[demons]]\nname = \"x\"\nlearner = \"a\""),
            "learner",
            "together with [[learners]]",
        ),
    ] {
        let err = build(&format!("{two}{extra}\n"))
            .map(|_| ())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains(&format!("field `{field}`")) && err.contains(want),
            "{extra}:\n{err}"
        );
    }
    let single = format!("{COMMON}[learner]\n{TDC}\n[[demons]]\nname = \"x\"\nlearner = \"a\"\n");
    let err = build(&single).map(|_| ()).unwrap_err().to_string();
    assert!(
        err.contains("field `demons[0].learner`") && err.contains("single [learner]"),
        "{err}"
    );
    let none = format!("{COMMON}[[demons]]\nname = \"x\"\n");
    let err = build(&none).map(|_| ()).unwrap_err().to_string();
    assert!(
        err.contains("field `learner`") && err.contains("missing"),
        "{err}"
    );
    // A bad hyper-parameter of a named learner names the learner's section.
    let bad = format!(
        "{COMMON}[[learners]]\nname = \"a\"\n{}\n[[demons]]\nname = \"x\"\nlearner = \"a\"\n",
        TDC.replace("gamma = 0.99", "gamma = 1.5")
    );
    let err = build(&bad).map(|_| ()).unwrap_err().to_string();
    assert!(err.contains("field `learners[0].gamma`"), "{err}");
    // A misspelt field of a named learner is a parse error naming it.
    let typo = format!("{COMMON}[[learners]]\nname = \"a\"\n{TDC}\nlamda = 0.3\n[[demons]]\nname = \"x\"\nlearner = \"a\"\n");
    let err = build(&typo).map(|_| ()).unwrap_err().to_string();
    assert!(err.contains("lamda"), "{err}");
}

/// Groups large enough to split (40 and 35 demons: 3 and 3 chunks on 3
/// threads), with an ensemble across them, checkpointed every episode.
fn splittable(out: Option<&str>) -> String {
    let scales: Vec<String> = (1..=19).map(|i| format!("{}.0", 3 * i)).collect();
    let scales = scales.join(", ");
    let checkpoint = out.map_or(String::new(), |_| "[output]\ncheckpoint_every = 1\n".into());
    format!(
        "{COMMON}
[[learners]]
name = \"gq\"
{GQ}
[[learners]]
name = \"tdc\"
{TDC}
[[demon_grid]]
potentials = [\"speed\", \"height\"]
scales = [{scales}]
learners = [\"gq\"]
unshaped = true
[[demon_grid]]
potentials = [\"speed\", \"height\"]
scales = [{scales}]
learners = [\"tdc\"]
[[ensembles]]
name = \"mixed\"
demons = [\"speed@9/gq\", \"height@30/tdc\", \"base/gq\"]
voting = {{ type = \"rank\" }}
{checkpoint}"
    )
}

#[test]
fn runs_give_the_same_curves_on_any_number_of_horde_threads() {
    use horde::experiment::{HordeThreads, Parallelism};
    let exp = built(&splittable(None));
    assert_eq!(exp.demons().len(), 77);
    let curves = |threads: usize| {
        (0..2)
            .map(|run| {
                let r = exp
                    .run_threads(run, None, None, threads)
                    .unwrap_or_else(|e| panic!("{e}"));
                r.evaluations
                    .iter()
                    .map(|e| (e.episode, e.policy, e.ret.to_bits(), e.steps))
                    .collect::<Vec<_>>()
            })
            .collect::<Vec<_>>()
    };
    let one = curves(1);
    assert_eq!(one, curves(2), "2 Horde threads");
    assert_eq!(one, curves(3), "3 Horde threads");
    // the thread budget: runs in flight x Horde threads <= threads
    let mut e = exp;
    assert_eq!(
        e.parallelism(2, 10),
        Parallelism {
            runs: 2,
            horde_threads: 1
        }
    );
    // 77 demons are below the auto threshold: one thread for one run too
    assert_eq!(e.parallelism(2, 1).horde_threads, 1);
    e.set_horde_threads(HordeThreads::Fixed(2));
    assert_eq!(
        e.parallelism(2, 10),
        Parallelism {
            runs: 1,
            horde_threads: 2
        }
    );
    e.set_horde_threads(HordeThreads::Fixed(8));
    assert_eq!(
        e.parallelism(3, 10),
        Parallelism {
            runs: 1,
            horde_threads: 3
        }
    );
    assert!("0".parse::<HordeThreads>().is_err());
    assert!("two".parse::<HordeThreads>().is_err());
    assert_eq!("auto".parse::<HordeThreads>(), Ok(HordeThreads::Auto));
}

#[test]
fn a_run_checkpointed_on_two_threads_resumes_on_one() {
    let dir = std::env::temp_dir().join(format!("horde-threads-ckpt-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    let text = splittable(Some("ckpt"));
    let exp = built(&text);
    let plain = exp.run_threads(0, None, None, 1).expect("run");
    // on 2 threads, checkpointed after every episode but the last (the
    // last checkpoint, after episode 5, stays: only `horde run` removes it)
    let full = exp.run_threads(0, Some(&dir), None, 2).expect("run");
    assert_eq!(full.evaluations, plain.evaluations);
    // resumed on 1 thread from the 2-thread state: episode 6 again
    let ckpt = horde::checkpoint::path(&dir, 0);
    assert!(ckpt.exists(), "{}", ckpt.display());
    let resumed = exp.run_threads(0, Some(&dir), None, 1).expect("resume");
    assert_eq!(resumed.evaluations, plain.evaluations);
    let _ = std::fs::remove_dir_all(&dir);
}
