//! The `horde` binary: exit codes, error messages, output files.

mod common;

use common::{arg, horde, horde_ok, stderr, tmp_dir, write};
use std::path::Path;

/// Three policies, 3 runs of 4 episodes evaluated every 2.
const TINY: &str = include_str!("../../tests/fixtures/configs/tiny.toml");

#[test]
fn run_writes_curves_summary_and_config() {
    let dir = tmp_dir("run");
    let cfg = write(&dir, "tiny.toml", TINY);
    let out = dir.join("out");
    horde_ok(&[
        "run",
        arg(&cfg),
        "--out",
        arg(&out),
        "--threads",
        "2",
        "--quiet",
    ]);
    let curves = std::fs::read_to_string(out.join("curves.csv")).expect("curves.csv");
    let mut lines = curves.lines();
    assert_eq!(
        lines.next(),
        Some("run,episode,policy,return,steps,diverged")
    );
    // 3 runs x 2 evaluations x 3 policies
    assert_eq!(lines.count(), 18);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("summary"))
            .expect("json");
    let policies = summary["policies"].as_array().expect("policies");
    assert_eq!(policies.len(), 3);
    for p in policies {
        assert!(p["mean"].is_number() && p["std"].is_number(), "{p}");
        assert_eq!(p["runs"], 3);
    }
    assert_eq!(
        std::fs::read_to_string(out.join("config.toml")).expect("config copy"),
        TINY
    );
    // A second run into the same folder resumes: nothing is run again, and
    // the meta.json of the run that did the work (its wall time) is kept ...
    let meta = std::fs::read_to_string(out.join("meta.json")).expect("meta");
    let o = horde_ok(&["run", arg(&cfg), "--out", arg(&out)]);
    assert!(stderr(&o).contains("3 run(s) already complete, 0 to do"));
    assert_eq!(
        std::fs::read_to_string(out.join("curves.csv")).expect("curves"),
        curves
    );
    let kept: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("meta.json")).expect("meta"))
            .expect("json");
    assert_eq!(
        kept,
        serde_json::from_str::<serde_json::Value>(&meta).expect("json")
    );
    assert_eq!(kept["runs_resumed"], 0);
    // ... a different config is refused ...
    let other = write(
        &dir,
        "other.toml",
        &TINY.replace("scale = 10.0", "scale = 11.0"),
    );
    let o = horde(&["run", arg(&other), "--out", arg(&out), "--quiet"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("different config"), "{}", stderr(&o));
    // ... and with --force and --runs 1 it starts afresh with the same run 0 rows
    horde_ok(&[
        "run",
        arg(&cfg),
        "--out",
        arg(&out),
        "--runs",
        "1",
        "--threads",
        "1",
        "--force",
        "--quiet",
    ]);
    let again = std::fs::read_to_string(out.join("curves.csv")).expect("curves.csv");
    let run0: Vec<&str> = curves.lines().filter(|l| l.starts_with("0,")).collect();
    let run0_again: Vec<&str> = again.lines().filter(|l| l.starts_with("0,")).collect();
    assert_eq!(again.lines().count(), 1 + run0.len());
    assert_eq!(
        run0, run0_again,
        "run 0 must not depend on the number of runs or threads"
    );
}

#[test]
fn bad_configs_fail_with_a_clear_message_and_no_panic() {
    let dir = tmp_dir("bad");
    let cases: Vec<(String, Vec<&str>)> = vec![
        (
            TINY.replace("\"gq_lambda\"", "\"gq\""),
            vec!["unknown variant", "gq_lambda"],
        ),
        (
            TINY.replace("alpha = 0.1", "alpa = 0.1"),
            vec!["alpa", "alpha"],
        ),
        (
            TINY.replace("gamma = 0.99", "gamma = 1.01"),
            vec!["learner.gamma", "[0, 1]"],
        ),
        (
            TINY.replace("lambda = 0.4", "lambda = 7"),
            vec!["learner.lambda", "[0, 1]"],
        ),
        (
            TINY.replace("beta = 0.0001", "beta = 0"),
            vec!["learner.beta", "> 0"],
        ),
    ];
    for (i, (text, needles)) in cases.iter().enumerate() {
        let cfg = write(&dir, &format!("bad{i}.toml"), text);
        let o = horde(&["check", arg(&cfg)]);
        let err = stderr(&o);
        assert!(!o.status.success(), "case {i} was accepted");
        assert!(!err.contains("panicked"), "case {i} panicked: {err}");
        assert!(
            err.contains(&format!("bad{i}.toml")),
            "case {i} does not name the file: {err}"
        );
        for n in needles {
            assert!(err.contains(n), "case {i}: `{n}` missing from: {err}");
        }
    }
    let o = horde(&["run", arg(&dir.join("missing.toml"))]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("missing.toml"));
}

#[test]
fn rollout_prints_the_trajectory() {
    let dir = tmp_dir("rollout");
    let cfg = write(&dir, "env.toml", "type = \"mountain_car\"\n");
    let o = horde_ok(&["rollout", "--env", arg(&cfg), "--actions", "2,2,0,1"]);
    let text = String::from_utf8_lossy(&o.stdout);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[0],
        "step,action,reward,terminated,truncated,position,velocity"
    );
    assert_eq!(lines[1], "0,,,false,false,-0.5,0");
    assert_eq!(lines.len(), 6);
    assert!(lines[1..]
        .iter()
        .skip(1)
        .all(|l| l.split(',').nth(2) == Some("-1")));
    // v1 = 0.001 - 0.0025 cos(-1.5)
    let v1: f64 = lines[2].split(',').nth(6).unwrap().parse().unwrap();
    assert!((v1 - (0.001 - 0.0025 * (-1.5f64).cos())).abs() < 1e-15);
    // an experiment config works too, and its step limit truncates
    let exp = write(&dir, "exp.toml", TINY);
    let o = horde_ok(&[
        "rollout",
        "--env",
        arg(&exp),
        "--actions",
        "1,1,1",
        "--max-steps",
        "2",
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(text.lines().count(), 4);
    assert!(text.lines().nth(2).unwrap().contains(",false,false,"));
    assert!(text.lines().nth(3).unwrap().contains(",false,true,"));
}

#[test]
fn rollout_rejects_an_action_out_of_range() {
    let dir = tmp_dir("rollout-bad");
    let cfg = write(&dir, "env.toml", "type = \"mountain_car\"\n");
    let o = horde(&["rollout", "--env", arg(&cfg), "--actions", "0,3"]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains("entry 2 is 3") && err.contains("0, 1, 2"),
        "{err}"
    );
    assert!(!err.contains("panicked"));
}

#[test]
fn shards_merge_to_the_single_machine_result_bit_for_bit() {
    let dir = tmp_dir("shards");
    let cfg = write(&dir, "tiny.toml", &TINY.replace("runs = 3", "runs = 7"));
    let single = dir.join("single");
    horde_ok(&["run", arg(&cfg), "--out", arg(&single), "--quiet"]);
    for split in [2usize, 3] {
        let mut shard_dirs = Vec::new();
        for k in 1..=split {
            let d = dir.join(format!("shard-{k}-of-{split}"));
            let shard = format!("{k}/{split}");
            horde_ok(&[
                "run",
                arg(&cfg),
                "--out",
                arg(&d),
                "--shard",
                &shard,
                "--threads",
                "1",
                "--quiet",
            ]);
            shard_dirs.push(arg(&d).to_string());
        }
        let merged = dir.join(format!("merged-{split}"));
        let mut args = vec!["merge", "--out", arg(&merged)];
        args.extend(shard_dirs.iter().map(String::as_str));
        let o = horde_ok(&args);
        assert!(String::from_utf8_lossy(&o.stdout).contains("merged 7 runs"));
        for file in ["curves.csv", "summary.json"] {
            let a = std::fs::read(single.join(file)).expect("single");
            let b = std::fs::read(merged.join(file)).expect("merged");
            assert!(a == b, "{file} differs after a {split}-way split and merge");
        }
    }
    // bad shard specs are clear errors
    for bad in ["0/3", "4/3", "x", "1/0"] {
        let o = horde(&["run", arg(&cfg), "--shard", bad, "--quiet"]);
        assert!(!o.status.success());
        assert!(stderr(&o).contains("expected K/N"), "{bad}");
    }
    // a merge of different experiments is refused
    let other = write(&dir, "other.toml", &TINY.replace("seed = 3", "seed = 4"));
    let od = dir.join("other");
    horde_ok(&["run", arg(&other), "--out", arg(&od), "--quiet"]);
    let o = horde(&[
        "merge",
        "--out",
        arg(&dir.join("bad-merge")),
        arg(&single),
        arg(&od),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("different config"));
}

#[test]
fn names_with_commas_and_quotes_run_resume_and_merge() {
    // the two names of the issue: a potential "dist,ance" (its grid demon is
    // "dist,ance@10") and an ensemble "rank,x"; plus a quote
    let dir = tmp_dir("names");
    let text = TINY
        .replace("[potentials.speed]", "[potentials.\"dist,ance\"]")
        .replace(
            "[[demons]]\nname = \"d3\"\npotential = \"speed\"\nscale = 10.0\n",
            "[[demon_grid]]\npotentials = [\"dist,ance\"]\nscales = [10.0]\n",
        )
        .replace("name = \"E\"", "name = \"rank,x\"")
        .replace("name = \"base\"", "name = 'say \"base\"'");
    assert!(text.contains("dist,ance") && text.contains("demon_grid"));
    let cfg = write(&dir, "names.toml", &text);
    let check = horde(&["check", cfg.to_str().unwrap()]);
    assert!(
        check.status.success(),
        "{}",
        String::from_utf8_lossy(&check.stderr)
    );
    let out = dir.join("out");
    let run = |runs: &str, out: &Path| {
        horde(&[
            "run",
            cfg.to_str().unwrap(),
            "--runs",
            runs,
            "--out",
            out.to_str().unwrap(),
            "--threads",
            "2",
        ])
    };
    let o = run("2", &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let curves = std::fs::read_to_string(out.join("curves.csv")).expect("curves");
    assert!(curves.contains("\n0,2,\"say \"\"base\"\"\","), "{curves}");
    assert!(curves.contains("\n0,2,\"dist,ance@10\","), "{curves}");
    assert!(curves.contains("\n0,2,\"rank,x\","), "{curves}");
    // the next run resumes the folder instead of refusing it
    let o = run("3", &out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("2 run(s) already complete, 1 to do"), "{err}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("summary"))
            .expect("json");
    let names: Vec<&str> = summary["policies"]
        .as_array()
        .expect("policies")
        .iter()
        .map(|p| p["policy"].as_str().expect("name"))
        .collect();
    assert_eq!(names, ["say \"base\"", "dist,ance@10", "rank,x"]);
    // and the same runs made in one go are byte-identical
    let once = dir.join("once");
    assert!(run("3", &once).status.success());
    for file in ["curves.csv", "summary.json"] {
        assert_eq!(
            std::fs::read(out.join(file)).expect("resumed"),
            std::fs::read(once.join(file)).expect("once"),
            "{file}"
        );
    }
    let merged = dir.join("merged");
    let o = horde(&[
        "merge",
        "--out",
        merged.to_str().unwrap(),
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read(merged.join("curves.csv")).expect("merged"),
        std::fs::read(once.join("curves.csv")).expect("once")
    );
}

#[test]
fn names_that_would_garble_output_are_refused_at_check() {
    let dir = tmp_dir("badnames");
    for (from, to, field) in [
        ("name = \"E\"", "name = \"E\\nF\"", "ensembles[0].name"),
        ("name = \"d3\"", "name = \"d\\t3\"", "demons[1].name"),
        ("name = \"base\"", "name = \"\"", "demons[0].name"),
        ("name = \"d3\"", "name = \"d*\"", "demons[1].name"),
    ] {
        let cfg = write(&dir, "bad.toml", &TINY.replace(from, to));
        let o = horde(&["check", cfg.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{to}: {err}");
        assert!(err.contains(&format!("field `{field}`")), "{to}: {err}");
        assert!(err.contains("is not allowed"), "{to}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn set_overrides_any_field_typed_and_validated_and_the_folder_keeps_them() {
    let dir = tmp_dir("set");
    let cfg = write(&dir, "tiny.toml", TINY);
    let out = dir.join("out");
    let run = |sets: &[&str]| {
        let mut args = vec!["run", arg(&cfg), "--out", arg(&out), "--quiet"];
        for s in sets {
            args.extend(["--set", s]);
        }
        horde(&args)
    };
    // Overrides apply, in order, to any path: a learner field, the
    // protocol, an indexed demon.
    let o = run(&[
        "learner.alpha=0.05",
        "protocol.runs=2",
        "demons[1].scale=20",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let kept = std::fs::read_to_string(out.join("config.toml")).expect("config copy");
    assert!(kept.contains("--set learner.alpha=0.05"), "{kept}");
    assert!(
        kept.contains("alpha = 0.05") && kept.contains("scale = 20"),
        "{kept}"
    );
    let curves = std::fs::read_to_string(out.join("curves.csv")).expect("curves");
    let runs: std::collections::BTreeSet<&str> = curves
        .lines()
        .skip(1)
        .filter_map(|l| l.split(',').next())
        .collect();
    assert_eq!(runs.len(), 2, "protocol.runs=2 applied");
    // The same overrides resume the folder; different ones are another
    // config (another hash), refused like a different file.
    let same = run(&[
        "learner.alpha=0.05",
        "protocol.runs=2",
        "demons[1].scale=20",
    ]);
    assert!(same.status.success(), "{}", stderr(&same));
    let other = run(&[
        "learner.alpha=0.07",
        "protocol.runs=2",
        "demons[1].scale=20",
    ]);
    assert!(!other.status.success());
    assert!(
        stderr(&other).contains("different config"),
        "{}",
        stderr(&other)
    );
    // The override's result equals the file written out with it.
    let edited = write(
        &dir,
        "edited.toml",
        &TINY
            .replace("alpha = 0.1", "alpha = 0.05")
            .replace("runs = 3", "runs = 2")
            .replace("scale = 10.0", "scale = 20.0"),
    );
    let out2 = dir.join("out2");
    horde_ok(&["run", arg(&edited), "--out", arg(&out2), "--quiet"]);
    assert_eq!(
        std::fs::read(out.join("curves.csv")).ok(),
        std::fs::read(out2.join("curves.csv")).ok()
    );
    // Mistakes name the path: unknown field, wrong type, out of range,
    // index beyond the list, not PATH=VALUE.
    for (set, want) in [
        ("learner.alpah=0.1", "learner.alpah"),
        ("protocol.runs=many", "protocol.runs"),
        (
            "learner.gamma=2",
            "field `learner.gamma`: 2 is outside the allowed range [0, 1]",
        ),
        ("demons[5].scale=1", "`demons` has 2 entries"),
        ("learner.alpha", "expected PATH=VALUE"),
    ] {
        let o = horde(&["check", arg(&cfg), "--set", set]);
        assert_eq!(o.status.code(), Some(1), "{set}");
        assert!(stderr(&o).contains(want), "{set}: {}", stderr(&o));
        assert!(!stderr(&o).contains("panicked"), "{set}");
    }
}

#[test]
fn horde_threads_change_nothing_but_the_speed_and_bad_values_are_named() {
    // 40 demons (base + 3 potentials x 13 scales): split in 3 chunks on 3
    // threads; the curves are the same bytes as on one
    let dir = tmp_dir("horde_threads");
    let scales: Vec<String> = (1..=13).map(|i| format!("{}.0", 5 * i)).collect();
    let text = format!(
        "seed = 3\n[environment]\ntype = \"mountain_car\"\n[features]\ntype = \"tile_coder\"\n\
         tilings = 10\ntiles = [10, 10]\n[learner]\ntype = \"gq_lambda\"\nalpha = 0.1\n\
         beta = 0.0001\ngamma = 0.99\nlambda = 0.4\n[behaviour]\ntype = \"uniform_random\"\n\
         [potentials.position]\ntype = \"position\"\n[potentials.height]\ntype = \"height\"\n\
         [potentials.speed]\ntype = \"speed\"\n[[demons]]\nname = \"base\"\n[[demon_grid]]\n\
         potentials = [\"position\", \"height\", \"speed\"]\nscales = [{}]\n\
         [[ensembles]]\nname = \"E\"\ndemons = [\"position@5\", \"height@65\", \"speed@30\"]\n\
         voting = {{ type = \"rank\" }}\n\
         [protocol]\nruns = 2\nepisodes = 4\nevaluate_every = 2\nmax_steps = 300\n",
        scales.join(", ")
    );
    let cfg = write(&dir, "forty.toml", &text);
    let mut curves = Vec::new();
    for h in ["1", "3", "auto"] {
        let out = dir.join(format!("out-{h}"));
        horde_ok(&[
            "run",
            arg(&cfg),
            "--out",
            arg(&out),
            "--threads",
            "3",
            "--horde-threads",
            h,
            "--quiet",
        ]);
        curves.push(std::fs::read(out.join("curves.csv")).expect("curves.csv"));
        let meta: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("meta.json")).expect("meta"))
                .expect("json");
        // runs in flight x Horde threads <= --threads
        let (runs, threads) = (&meta["runs_in_flight"], &meta["horde_threads"]);
        let product = runs.as_u64().unwrap_or(99) * threads.as_u64().unwrap_or(99);
        assert!(product <= 3, "{meta}");
        if h == "3" {
            assert_eq!(threads, 3);
        }
    }
    assert!(curves[0] == curves[1] && curves[0] == curves[2]);
    for bad in ["0", "two", "1.5"] {
        let o = horde(&["run", arg(&cfg), "--horde-threads", bad]);
        assert!(!o.status.success());
        let e = stderr(&o);
        assert!(
            e.contains("--horde-threads") && e.contains("allowed values are `auto`"),
            "{e}"
        );
    }
}

#[test]
fn check_lists_prediction_demons_and_learned_potentials() {
    let cfg = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../experiments/beyond/mountain_car_learned.toml");
    let o = horde_ok(&["check", arg(&cfg)]);
    let out = String::from_utf8_lossy(&o.stdout);
    for needle in [
        "predict  return_behaviour",
        "predict  return_greedy",
        "learned  v_behaviour",
        "learned  v_base",
        "\"value\":\"base\"",
        "predictions recorded at the run's start state and",
    ] {
        assert!(
            out.contains(needle),
            "`horde check` lacks `{needle}`:\n{out}"
        );
    }
}
