//! Numerical health, crash safety and damaged results folders, through the
//! library.

use horde::config::ExperimentConfig;
use horde::error::HordeError;
use horde::experiment::{Experiment, RunResult};
use horde::results::{ResultsDir, CURVES_HEADER};
use horde_tests::learn;

/// Four policies (`base`, two speed-shaped demons, `E`), learning with [`GQ`].
const BASE: &str = include_str!("fixtures/configs/speed_grid.toml");

const Q_ABSURD: &str = "type = \"q_lambda\"\nalpha = 1e6\ngamma = 0.99\nlambda = 0.4";
const Q_LARGE: &str = "type = \"q_lambda\"\nalpha = 1e3\ngamma = 0.99\nlambda = 0.4";
const GQ: &str = "type = \"gq_lambda\"\nalpha = 0.1\nbeta = 0.0001\ngamma = 0.99\nlambda = 0.4";

/// [`BASE`] with `learner` for its learner and `extra` appended, in runs of
/// 10 episodes of at most 300 steps.
fn experiment(learner: &str, extra: &str) -> Experiment {
    assert!(BASE.contains(GQ), "the fixture's learner is not GQ");
    let text = BASE.replace(GQ, learner) + extra;
    let mut cfg =
        ExperimentConfig::from_toml_str(&text, "health.toml").unwrap_or_else(|e| panic!("{e}"));
    cfg.protocol.episodes = 10;
    cfg.protocol.max_steps = 300;
    Experiment::from_config(cfg, "health.toml").unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn an_absurd_step_size_stops_the_run_naming_run_demon_episode_and_step() {
    let exp = experiment(Q_ABSURD, "");
    match exp.run(1) {
        Err(HordeError::Diverged {
            run,
            demon,
            episode,
            step,
            value,
            ..
        }) => {
            assert_eq!(run, 1);
            assert_eq!(demon, "base", "the first demon to blow up is reported");
            assert_eq!(episode, 1);
            // Q-learning with a per-weight step of 1e5: |θ| passes 1e12 within a few steps
            assert!((1..20).contains(&step), "step {step}");
            assert!(!(value.is_finite() && value.abs() <= 1e12));
            let msg = exp.run(1).unwrap_err().to_string();
            assert!(msg.contains("run 1") && msg.contains("`base`") && msg.contains("episode 1"));
            assert!(msg.contains(&format!("after {step} steps")), "{msg}");
        }
        other => panic!("expected a divergence error, got {other:?}"),
    }
}

/// The largest weight magnitude after the first `steps` learning steps of
/// run `run`, replayed outside the runner.
fn max_weight_after(exp: &Experiment, run: usize, steps: usize) -> f64 {
    let horde = learn(exp, run, 1, steps);
    (0..exp.demons().len())
        .flat_map(|d| horde.weights("theta", d).unwrap_or_default())
        .map(|v| {
            if v.is_finite() {
                v.abs()
            } else {
                f64::INFINITY
            }
        })
        .fold(0.0, f64::max)
}

#[test]
fn the_reported_step_is_exact() {
    for bound in [1e4, 1e6, 1e9] {
        let exp = experiment(Q_LARGE, &format!("[health]\nweight_bound = {bound:e}\n"));
        let Err(HordeError::Diverged { step, episode, .. }) = exp.run(0) else {
            panic!("expected divergence at bound {bound}")
        };
        assert_eq!(episode, 1);
        assert!(
            max_weight_after(&exp, 0, step - 1) <= bound,
            "bound {bound}: already out at step {}",
            step - 1
        );
        assert!(
            max_weight_after(&exp, 0, step) > bound,
            "bound {bound}: not out at step {step}"
        );
    }
}

#[test]
fn mark_mode_flags_the_demon_and_its_ensembles_and_keeps_the_rest() {
    // GQ(λ) with a large α: the learners diverge; `mark` keeps the run going
    let exp = experiment(Q_ABSURD, "[health]\non_divergence = \"mark\"\n");
    let r = exp.run(0).unwrap_or_else(|e| panic!("{e}"));
    assert!(!r.divergences.is_empty());
    let base = exp.policy_index("base").expect("base");
    let ens = exp.policy_index("E").expect("E");
    for e in &r.evaluations {
        if e.policy == base || e.policy == ens {
            assert!(e.diverged, "{e:?}");
        }
    }
    let summary = horde::results::Summary::new(&exp, &[r]);
    let b = summary.policy("base").expect("base");
    assert_eq!((b.runs, b.diverged_runs), (0, 1));
    assert!(b.mean.is_nan(), "a diverged demon must not be averaged in");
}

#[test]
fn a_healthy_learner_is_not_flagged() {
    let exp = experiment(GQ, "");
    let r = exp.run(0).unwrap_or_else(|e| panic!("{e}"));
    assert!(r.divergences.is_empty());
    assert!(r.evaluations.iter().all(|e| !e.diverged));
}

fn finished(exp: &Experiment, runs: &[usize]) -> Vec<RunResult> {
    let mut out = Vec::new();
    exp.run_many(runs, 2, &mut |r| {
        out.push(r);
        Ok(())
    })
    .unwrap_or_else(|e| panic!("{e}"));
    out
}

#[test]
fn a_run_cut_mid_line_is_dropped_on_resume_and_rerun_identically() {
    let exp = experiment(GQ, "");
    let dir = std::env::temp_dir().join(format!("horde-resume-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let meta = serde_json::json!({});

    // uninterrupted
    let full = dir.join("full");
    let (mut d, done) = ResultsDir::open(&full, "cfg", &exp, true).expect("open");
    assert!(done.is_empty());
    let mut all = finished(&exp, &[0, 1, 2]);
    for r in &all {
        d.append(&exp, r).expect("append");
    }
    d.finish(&exp, &mut all, &meta).expect("finish");

    // interrupted: runs 0 and 2 written, run 2 cut in the middle of a line
    let cut = dir.join("cut");
    let (mut d, _) = ResultsDir::open(&cut, "cfg", &exp, true).expect("open");
    let mut first = finished(&exp, &[0, 2]);
    first.sort_by_key(|r| r.run); // run 2 last, so that the cut falls in it
    for r in first {
        d.append(&exp, &r).expect("append");
    }
    drop(d);
    let path = cut.join("curves.csv");
    let text = std::fs::read_to_string(&path).expect("curves");
    std::fs::write(&path, &text[..text.len() - 7]).expect("truncate");

    let (mut d, done) = ResultsDir::open(&cut, "cfg", &exp, false).expect("resume");
    assert_eq!(done.iter().map(|r| r.run).collect::<Vec<_>>(), vec![0]);
    let mut results = done;
    for r in finished(&exp, &[1, 2]) {
        d.append(&exp, &r).expect("append");
        results.push(r);
    }
    d.finish(&exp, &mut results, &meta).expect("finish");
    for file in ["curves.csv", "summary.json"] {
        let a = std::fs::read(full.join(file)).expect("full");
        let b = std::fs::read(cut.join(file)).expect("cut");
        assert!(a == b, "{file} differs after a cut and a resume");
    }
    // a folder stored gzipped is refused, not silently run again
    let gz = dir.join("gz");
    std::fs::create_dir_all(&gz).expect("mkdir");
    std::fs::write(gz.join("curves.csv.gz"), b"not read").expect("write");
    let e = ResultsDir::open(&gz, "cfg", &exp, false)
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(e.contains("curves.csv.gz") && e.contains("gunzip"), "{e}");
    assert!(ResultsDir::open(&gz, "cfg", &exp, true).is_ok());
    // a different config is refused
    let other = experiment(&GQ.replace("0.0001", "0.001"), "");
    let e = ResultsDir::open(&cut, "cfg", &other, false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("different config"), "{e}");
}

/// A fresh temporary folder.
fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("horde-corrupt-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A finished folder of runs 0, 1, 2; returns its `curves.csv` bytes.
fn finished_folder(exp: &Experiment, dir: &std::path::Path) -> Vec<u8> {
    let (mut d, _) = ResultsDir::open(dir, "cfg", exp, true).expect("open");
    let mut all = finished(exp, &[0, 1, 2]);
    for r in &all {
        d.append(exp, r).expect("append");
    }
    d.finish(exp, &mut all, &serde_json::json!({}))
        .expect("finish");
    std::fs::read(dir.join("curves.csv")).expect("curves")
}

/// The run ids that `ResultsDir::open` resumes from `dir`.
fn resumed(exp: &Experiment, dir: &std::path::Path) -> horde::error::Result<Vec<usize>> {
    ResultsDir::open(dir, "cfg", exp, false).map(|(_, done)| done.iter().map(|r| r.run).collect())
}

#[test]
fn a_cut_anywhere_in_curves_drops_exactly_the_cut_run() {
    let exp = experiment(GQ, "");
    let dir = tmp("cut");
    let full = finished_folder(&exp, &dir);
    let reference = finished(&exp, &[0, 1, 2]);
    let header = CURVES_HEADER.len() + 1;
    // byte offset just past each run's last line (the file is sorted by run)
    let text = String::from_utf8(full.clone()).expect("utf-8");
    let mut run_end = [0usize; 3];
    let mut at = 0;
    for line in text.split_inclusive('\n') {
        at += line.len();
        if let Some(r) = line.split(',').next().and_then(|r| r.parse::<usize>().ok()) {
            run_end[r] = at;
        }
    }
    assert_eq!(run_end[2], full.len());
    let line_ends: Vec<usize> = (0..full.len()).filter(|&i| full[i] == b'\n').collect();
    for cut in header..=full.len() {
        std::fs::write(dir.join("curves.csv"), &full[..cut]).expect("cut");
        let expected: Vec<usize> = (0..3).filter(|&r| run_end[r] <= cut).collect();
        // the whole resume (which rewrites the folder, syncing) near line
        // ends, the reader it uses at every other byte
        let done = if line_ends.iter().any(|&e| e.abs_diff(cut) <= 2) {
            ResultsDir::open(&dir, "cfg", &exp, false).map(|(_, done)| done)
        } else {
            horde::results::complete_runs(&dir.join("curves.csv"), &exp)
        }
        .unwrap_or_else(|e| panic!("cut at byte {cut}: {e}"));
        assert_eq!(
            done.iter().map(|r| r.run).collect::<Vec<_>>(),
            expected,
            "cut at byte {cut}"
        );
        for r in &done {
            assert_eq!(r.evaluations, reference[r.run].evaluations, "cut {cut}");
        }
    }
    // a cut inside the header leaves no header: a clear error, nothing changed
    for cut in 0..header - 1 {
        std::fs::write(dir.join("curves.csv"), &full[..cut]).expect("cut");
        let e = resumed(&exp, &dir).expect_err("no header").to_string();
        assert!(e.contains("header"), "cut {cut}: {e}");
        assert_eq!(
            std::fs::read(dir.join("curves.csv")).expect("curves"),
            &full[..cut]
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn reordered_rows_resume_to_the_same_bytes() {
    let exp = experiment(GQ, "");
    let dir = tmp("reorder");
    let full = finished_folder(&exp, &dir);
    let summary = std::fs::read(dir.join("summary.json")).expect("summary");
    let text = String::from_utf8(full.clone()).expect("utf-8");
    let mut lines: Vec<&str> = text.lines().skip(1).collect();
    // a seeded Fisher-Yates shuffle of every data row (runs and rows within runs)
    let mut s = 7u64;
    for i in (1..lines.len()).rev() {
        s = horde::rng::mix64(s);
        lines.swap(i, (s % (i as u64 + 1)) as usize);
    }
    let shuffled = format!("{CURVES_HEADER}\n{}\n", lines.join("\n"));
    assert_ne!(shuffled.as_bytes(), &full[..]);
    std::fs::write(dir.join("curves.csv"), &shuffled).expect("write");
    let (d, mut done) = ResultsDir::open(&dir, "cfg", &exp, false).expect("resume");
    assert_eq!(done.len(), 3);
    d.finish(&exp, &mut done, &serde_json::json!({}))
        .expect("finish");
    assert!(std::fs::read(dir.join("curves.csv")).expect("curves") == full);
    assert!(std::fs::read(dir.join("summary.json")).expect("summary") == summary);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn garbage_in_curves_is_a_clear_error_that_changes_nothing() {
    let exp = experiment(GQ, "");
    let dir = tmp("garbage");
    let full = finished_folder(&exp, &dir);
    let text = String::from_utf8(full.clone()).expect("utf-8");
    let lines: Vec<&str> = text.lines().collect();
    let with_line = |at: usize, line: &[u8]| {
        let mut out = Vec::new();
        for (i, l) in lines.iter().enumerate() {
            if i == at {
                out.extend_from_slice(line);
                out.push(b'\n');
            }
            out.extend_from_slice(l.as_bytes());
            out.push(b'\n');
        }
        out
    };
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "a line of junk",
            with_line(3, b"xx,yy"),
            "line 4: expected 6 fields",
        ),
        (
            "bytes that are not UTF-8",
            with_line(2, b"0,5,\xff\xfe,1,1,0"),
            "line 3: the policy field is not valid UTF-8",
        ),
        (
            "a duplicated row",
            with_line(3, lines[3].as_bytes()),
            "two rows",
        ),
        (
            "a policy of another experiment",
            with_line(1, b"0,5,other,-1,1,0"),
            "policy `other` is not part of this experiment",
        ),
        (
            "an episode off the schedule",
            with_line(1, b"0,7,base,-1,1,0"),
            "not one of this experiment's evaluation episodes (5, 10)",
        ),
        (
            "a bad diverged flag",
            with_line(1, b"0,5,base,-1,1,2"),
            "line 2: the diverged field must be 0 or 1",
        ),
        (
            "a number that is not one",
            with_line(1, b"0,5,base,-1x,1,0"),
            "line 2: the return field `-1x` is not a number",
        ),
        (
            "a negative step count",
            with_line(1, b"0,5,base,-1,-1,0"),
            "line 2: the steps field `-1` is not a whole number",
        ),
        (
            "no header",
            full[CURVES_HEADER.len() + 1..].to_vec(),
            "line 1: expected the header",
        ),
        ("an empty file", Vec::new(), "the file is empty"),
    ];
    for (what, bytes, expected) in cases {
        std::fs::write(dir.join("curves.csv"), &bytes).expect("write");
        let manifest = std::fs::read(dir.join("manifest.json")).expect("manifest");
        let e = resumed(&exp, &dir).expect_err(what).to_string();
        assert!(e.contains(expected), "{what}: {e}");
        assert!(e.contains("curves.csv"), "{what}: {e}");
        assert_eq!(
            std::fs::read(dir.join("curves.csv")).expect("curves"),
            bytes,
            "{what}"
        );
        assert_eq!(
            std::fs::read(dir.join("manifest.json")).expect("manifest"),
            manifest
        );
        assert!(
            dir.join("summary.json").exists(),
            "{what}: the folder was changed"
        );
    }
    // junk after the last line end is a write that was cut: dropped, runs intact
    for junk in [
        &b"\xff\xfe\x00garbage"[..],
        b"1,5,ba",
        b"0,5,\"quoted\nstill open",
        b"\xe2\x9c",
    ] {
        let mut bytes = full.clone();
        bytes.extend_from_slice(junk);
        std::fs::write(dir.join("curves.csv"), &bytes).expect("write");
        assert_eq!(
            resumed(&exp, &dir).expect("resume"),
            vec![0, 1, 2],
            "{junk:?}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_damaged_manifest_is_a_clear_error_that_changes_nothing() {
    let exp = experiment(GQ, "");
    let dir = tmp("manifest");
    let full = finished_folder(&exp, &dir);
    let manifest = std::fs::read(dir.join("manifest.json")).expect("manifest");
    let mut cases: Vec<Vec<u8>> = (0..manifest.len() - 2)
        .step_by(5)
        .map(|n| manifest[..n].to_vec())
        .collect();
    cases.push(b"\xff\xfe not json".to_vec());
    cases.push(b"{}".to_vec());
    cases.push(b"[\"config_hash\"]".to_vec());
    for bytes in cases {
        std::fs::write(dir.join("manifest.json"), &bytes).expect("write");
        let e = resumed(&exp, &dir)
            .expect_err("damaged manifest")
            .to_string();
        assert!(e.contains("manifest.json: not a horde manifest"), "{e}");
        assert!(e.contains("cannot be checked against this config"), "{e}");
        assert_eq!(std::fs::read(dir.join("curves.csv")).expect("curves"), full);
        assert_eq!(std::fs::read(dir.join("manifest.json")).expect("m"), bytes);
    }
    std::fs::remove_file(dir.join("manifest.json")).expect("rm");
    let e = resumed(&exp, &dir).expect_err("no manifest").to_string();
    assert!(e.contains("manifest.json: cannot read it"), "{e}");
    assert_eq!(std::fs::read(dir.join("curves.csv")).expect("curves"), full);
    // the folder is still whole: with its manifest back it resumes every run
    std::fs::write(dir.join("manifest.json"), &manifest).expect("restore");
    assert_eq!(resumed(&exp, &dir).expect("resume"), vec![0, 1, 2]);
    // a folder whose first open was cut short before its manifest (a header,
    // no rows) has nothing to keep: it is simply started
    std::fs::remove_file(dir.join("manifest.json")).expect("rm");
    std::fs::write(dir.join("curves.csv"), format!("{CURVES_HEADER}\n")).expect("header");
    assert_eq!(resumed(&exp, &dir).expect("start"), Vec::<usize>::new());
    assert!(dir.join("manifest.json").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_second_writer_is_refused_while_the_first_holds_the_folder() {
    let exp = experiment(GQ, "");
    let dir = tmp("lock");
    let (first, _) = ResultsDir::open(&dir, "cfg", &exp, true).expect("first");
    for fresh in [false, true] {
        match ResultsDir::open(&dir, "cfg", &exp, fresh) {
            Err(e @ HordeError::FolderInUse { .. }) => {
                let msg = e.to_string();
                assert!(msg.contains("is in use by process"), "{msg}");
                assert!(msg.contains(&std::process::id().to_string()), "{msg}");
            }
            other => panic!("expected FolderInUse, got {other:?}"),
        }
    }
    let merged = horde::results::merge_dirs(
        std::slice::from_ref(&dir),
        &dir.join("merged"),
        &exp,
        "cfg",
        &serde_json::json!({}),
    );
    assert!(
        matches!(merged, Err(HordeError::FolderInUse { .. })),
        "a shard being written must not be merged: {merged:?}"
    );
    drop(first);
    ResultsDir::open(&dir, "cfg", &exp, false).expect("free once the first is done");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `run_many_with` with a flag set after the second finished run:
/// it returns `Cancelled`, hands over only complete runs (identical to
/// those of an uncancelled run) and starts no run after the flag.
#[test]
fn a_cancelled_run_many_keeps_complete_runs_only() {
    use std::sync::atomic::{AtomicBool, Ordering};
    let exp = horde_tests::shipped("mountain_car_quick.toml", 40, 20);
    let full = horde_tests::run_all(&exp, 40, 2);
    let cancel = AtomicBool::new(false);
    let ids: Vec<usize> = (0..40).collect();
    let mut got = Vec::new();
    let r = exp.run_many_with(&ids, 2, None, &cancel, &mut |r| {
        got.push(r);
        if got.len() == 2 {
            cancel.store(true, Ordering::Relaxed);
        }
        Ok(())
    });
    assert!(
        matches!(r, Err(horde::HordeError::Cancelled)),
        "expected Cancelled, got {r:?}"
    );
    // the two runs before the flag, and at most one more per worker: a
    // run that was already in its last episode (or sent) when it was set
    assert!(
        (2..=4).contains(&got.len()),
        "{} runs handed over",
        got.len()
    );
    for r in &got {
        assert_eq!(
            r, &full[r.run],
            "run {} differs from the uncancelled one",
            r.run
        );
    }
    // an unset flag is run_many
    let never = AtomicBool::new(false);
    let mut all = Vec::new();
    exp.run_many_with(&ids, 2, None, &never, &mut |r| {
        all.push(r);
        Ok(())
    })
    .unwrap_or_else(|e| panic!("{e}"));
    all.sort_by_key(|r| r.run);
    assert_eq!(all, full);
}

/// A flag set before the start runs nothing.
#[test]
fn a_run_many_cancelled_before_it_starts_runs_nothing() {
    use std::sync::atomic::AtomicBool;
    let exp = horde_tests::shipped("mountain_car_quick.toml", 4, 5);
    let cancel = AtomicBool::new(true);
    let mut n = 0;
    let r = exp.run_many_with(&[0, 1, 2, 3], 2, None, &cancel, &mut |_| {
        n += 1;
        Ok(())
    });
    assert!(matches!(r, Err(horde::HordeError::Cancelled)));
    assert_eq!(n, 0);
}
