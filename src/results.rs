//! Results: the evaluation CSV, the summary, and the results folder.
//!
//! A results folder holds
//! - `curves.csv`: one row per evaluation,
//!   `run,episode,policy,return,steps,diverged` (real CSV: any policy name
//!   reads back exactly, see [`parse_curves`]), appended and synced run by
//!   run while the experiment runs, so a finished run is never lost;
//!   rewritten sorted by run when the experiment completes, so the final
//!   file is identical whatever the thread count or interruptions;
//! - `manifest.json`: the config's hash; a folder is resumed only by the
//!   same config (see [`config_hash`]);
//! - `summary.json`: the task's measure (the return, or e.g. Cart-Pole's
//!   steps balanced: [`crate::env::Measure`]) and, per policy, the mean and
//!   standard deviation over runs of the per-run mean of that measure (the
//!   paper's tables), and of the final evaluation, plus the mean learning
//!   curve; deterministic for a seed; present only once the experiment is
//!   finished;
//! - `config.toml`: a verbatim copy of the config that produced it;
//! - `meta.json`: crate version, wall time, threads (not deterministic);
//! - `horde.lock`: the folder's lock ([`FolderLock`]): one writer at a time,
//!   and who it is;
//! - with `[output] weights`, `weights/run_RRRRR/`: the learned weights
//!   ([`crate::weights`]);
//! - with `[output] checkpoint_every`, `checkpoints/run_RRRRR.ckpt` while
//!   run `R` is in flight ([`crate::checkpoint`]);
//! - with `[output] diagnostics = true`, `diagnostics/run_RRRRR.csv`: per
//!   evaluation and demon, the mean `|δ|` of the learning transitions since
//!   the previous evaluation and `‖θ‖` ([`DIAGNOSTICS_HEADER`]), written
//!   (durably, whole) before the run's rows of `curves.csv`;
//! - with `[[predictions]]`, `predictions.csv`: every prediction at every
//!   prediction state at every evaluation,
//!   `run,episode,prediction,state,value` ([`PREDICTIONS_HEADER`]),
//!   appended and synced run by run before the run's rows of `curves.csv`
//!   and rewritten sorted by run at the end, like `curves.csv`.
//!
//! Every file that replaces another is written beside it, synced, renamed
//! over it, and the folder synced: after a crash or a full disk each file is
//! its old version or its new one, and the folder resumes.

use crate::config::ExperimentConfig;
use crate::env::Measure;
use crate::error::{HordeError, Result};
use crate::experiment::{Experiment, PolicyKind, RunResult};
use serde::{Deserialize, Serialize};
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

mod curves;
pub(crate) mod durable;
mod lock;
mod names;
mod predictions;

pub use curves::{
    complete_runs, parse_curves, read_curves, runs_from_rows, write_curve_rows, write_diagnostics,
    write_rows, CurveRow, CURVES_HEADER, DIAGNOSTICS_HEADER,
};
pub use lock::{FolderLock, LockHolder, LOCK_FILE};
pub(crate) use names::{check_policy_names, problem as name_problem};
pub use predictions::{read_predictions, records_per_run, write_predictions, PREDICTIONS_HEADER};

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> HordeError + '_ {
    move |e| HordeError::Io {
        path: path.to_path_buf(),
        source: e,
    }
}

/// Mean and sample standard deviation (n − 1; 0 for a single value).
pub fn mean_std(values: &[f64]) -> (f64, f64) {
    let n = values.len();
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    if n == 1 {
        return (mean, 0.0);
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    (mean, var.sqrt())
}

/// One point of a mean learning curve.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    /// Learning episodes before the evaluation.
    pub episode: usize,
    /// Mean over runs of the measure ([`Summary::measure`]).
    pub mean: f64,
    /// Standard deviation over runs.
    pub std: f64,
}

/// Summary statistics of one policy over runs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PolicySummary {
    /// Policy name.
    pub policy: String,
    /// Demon or ensemble.
    pub kind: PolicyKind,
    /// Runs summarised (those in which the policy did not diverge).
    pub runs: usize,
    /// Runs in which the policy (or a member demon) was marked diverged:
    /// excluded from the statistics, never averaged in.
    pub diverged_runs: usize,
    /// Mean over runs of the per-run mean of the measure (the paper's
    /// tables).
    pub mean: f64,
    /// Standard deviation over runs of the per-run mean of the measure.
    pub std: f64,
    /// Mean over runs of the final evaluation's measure.
    pub final_mean: f64,
    /// Standard deviation over runs of the final evaluation's measure.
    pub final_std: f64,
    /// Mean learning curve.
    pub curve: Vec<CurvePoint>,
}

/// The `summary.json` of a results folder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Experiment name.
    pub experiment: String,
    /// Experiment seed.
    pub seed: u64,
    /// Runs summarised.
    pub runs: usize,
    /// Learning episodes per run.
    pub episodes: usize,
    /// What the statistics are of: the environment's
    /// [`crate::env::Environment::measure`]. A `summary.json` written before
    /// the field existed holds return statistics and reads as
    /// [`Measure::RETURN`].
    #[serde(default)]
    pub measure: Measure,
    /// One entry per policy (demons, then ensembles).
    pub policies: Vec<PolicySummary>,
}

impl Summary {
    /// Summarises `results` (any order) of `experiment`.
    pub fn new(experiment: &Experiment, results: &[RunResult]) -> Self {
        let mut sorted: Vec<&RunResult> = results.iter().collect();
        sorted.sort_by_key(|r| r.run);
        let cfg = experiment.config();
        let measure = cfg.environment.measure();
        let episodes = cfg.protocol.evaluation_episodes();
        let policies = experiment
            .policies()
            .iter()
            .enumerate()
            .map(|(p, (name, kind))| {
                let mut per_run = Vec::with_capacity(sorted.len());
                let mut finals = Vec::with_capacity(sorted.len());
                let mut by_episode = vec![Vec::with_capacity(sorted.len()); episodes.len()];
                let mut diverged_runs = 0;
                for r in &sorted {
                    let mine = || r.evaluations.iter().filter(|e| e.policy == p);
                    if mine().any(|e| e.diverged) {
                        diverged_runs += 1;
                        continue;
                    }
                    let values: Vec<(usize, f64)> = mine()
                        .map(|e| (e.episode, measure.value(e.ret, e.steps)))
                        .collect();
                    if values.is_empty() {
                        continue;
                    }
                    per_run.push(values.iter().map(|x| x.1).sum::<f64>() / values.len() as f64);
                    finals.push(values[values.len() - 1].1);
                    for (ep, value) in values {
                        if let Some(k) = episodes.iter().position(|&e| e == ep) {
                            by_episode[k].push(value);
                        }
                    }
                }
                let (mean, std) = mean_std(&per_run);
                let (final_mean, final_std) = mean_std(&finals);
                let curve = episodes
                    .iter()
                    .zip(&by_episode)
                    .map(|(&episode, v)| {
                        let (mean, std) = mean_std(v);
                        CurvePoint { episode, mean, std }
                    })
                    .collect();
                PolicySummary {
                    policy: name.clone(),
                    kind: *kind,
                    runs: per_run.len(),
                    diverged_runs,
                    mean,
                    std,
                    final_mean,
                    final_std,
                    curve,
                }
            })
            .collect();
        Summary {
            experiment: cfg.name.clone().unwrap_or_else(|| "experiment".into()),
            seed: cfg.seed,
            runs: sorted.len(),
            episodes: cfg.protocol.episodes,
            measure,
            policies,
        }
    }

    /// The summary of the policy called `name`.
    pub fn policy(&self, name: &str) -> Option<&PolicySummary> {
        self.policies.iter().find(|p| p.policy == name)
    }

    /// Reads a `summary.json`.
    pub fn load(path: &Path) -> Result<Self> {
        let text = crate::config::read_text(path)?;
        serde_json::from_str(&text).map_err(|e| HordeError::Parse {
            source_name: path.display().to_string(),
            message: e.to_string(),
        })
    }
}

/// The hash that identifies a config's results: FNV-1a (64 bit) of the
/// config's canonical JSON with `name`, `description`, `protocol.runs` and
/// `[output]` left out (they do not change any run's result, so a folder
/// can be resumed with more runs, by a renamed copy of the config, or with
/// weights or checkpoints switched on or off).
pub fn config_hash(config: &ExperimentConfig) -> String {
    let mut v = serde_json::to_value(config).unwrap_or(serde_json::Value::Null);
    if let Some(map) = v.as_object_mut() {
        map.remove("name");
        map.remove("description");
        map.remove("output");
        if let Some(p) = map.get_mut("protocol").and_then(|p| p.as_object_mut()) {
            p.remove("runs");
        }
    }
    let text = v.to_string();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// What the folder's manifest records.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Manifest {
    config_hash: String,
    horde_version: String,
}

impl Manifest {
    /// Reads the `manifest.json` of `dir`: a missing, unreadable or
    /// malformed manifest is an error that says so.
    fn load(dir: &Path) -> Result<Self> {
        let path = dir.join("manifest.json");
        let bytes = std::fs::read(&path).map_err(|e| {
            HordeError::Results(format!(
                "{}: cannot read it ({e}), so the results in {} cannot be checked against this \
                 config: choose another output folder, or overwrite it",
                path.display(),
                dir.display()
            ))
        })?;
        serde_json::from_slice(&bytes).map_err(|e| {
            HordeError::Results(format!(
                "{}: not a horde manifest ({e}; it should hold the config's hash), so the results \
                 in {} cannot be checked against this config: choose another output folder, or \
                 overwrite it",
                path.display(),
                dir.display()
            ))
        })
    }
}

/// A results folder being written. It holds the folder's lock
/// ([`FolderLock`]) from [`open`](Self::open) until it is dropped (or
/// [`finish`](Self::finish)ed): a second writer is refused at once.
#[derive(Debug)]
pub struct ResultsDir {
    dir: PathBuf,
    curves: File,
    /// Length of `curves.csv` after the last complete run.
    curves_len: u64,
    /// With `[[predictions]]`: `predictions.csv` and its length after the
    /// last complete run.
    predictions: Option<(File, u64)>,
    _lock: FolderLock,
}

/// Creates `dir` (and its parents) if needed, syncing the parent of a new
/// folder so that the folder itself survives a crash.
pub(crate) fn create_folder(dir: &Path) -> Result<()> {
    if dir.is_dir() {
        return Ok(());
    }
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => durable::sync_dir(p),
        _ => Ok(()),
    }
}

impl ResultsDir {
    /// Opens `dir` for `experiment`, whose config file's text is
    /// `config_text` (stored verbatim as `config.toml`), taking the folder's
    /// lock: if another process is writing the folder, this fails at once
    /// with [`HordeError::FolderInUse`], naming that process.
    ///
    /// - `fresh`: any previous results in `dir` are replaced;
    /// - otherwise an existing folder is **resumed**: the runs already
    ///   complete in its `curves.csv` are returned (and must not be run
    ///   again), a partly written run is dropped, and a folder written
    ///   by a different config (see [`config_hash`]) is refused, as is a
    ///   `curves.csv` that is not this experiment's (see [`runs_from_rows`]).
    ///
    /// A `summary.json` and `meta.json` left from before are removed: they
    /// exist only once the folder is finished. A folder whose curves are
    /// stored gzipped (`curves.csv.gz` and no `curves.csv`) is refused
    /// unless `fresh`.
    pub fn open(
        dir: &Path,
        config_text: &str,
        experiment: &Experiment,
        fresh: bool,
    ) -> Result<(Self, Vec<RunResult>)> {
        create_folder(dir)?;
        let lock = FolderLock::acquire(dir)?;
        Self::open_locked(lock, dir, config_text, experiment, fresh)
    }

    fn open_locked(
        lock: FolderLock,
        dir: &Path,
        config_text: &str,
        experiment: &Experiment,
        fresh: bool,
    ) -> Result<(Self, Vec<RunResult>)> {
        let hash = config_hash(experiment.config());
        let curves_path = dir.join("curves.csv");
        if !fresh && !curves_path.exists() && dir.join("curves.csv.gz").exists() {
            // a committed folder stored gzipped (the report reads it): resuming
            // would not see its runs and would silently run them all again
            return Err(HordeError::Results(format!(
                "{} stores its curves gzipped (curves.csv.gz), which a run cannot resume: \
                 gunzip it to resume the folder, or overwrite it to start afresh",
                dir.display()
            )));
        }
        let mut done = Vec::new();
        if !fresh && curves_path.exists() {
            let m = match Manifest::load(dir) {
                Ok(m) => Some(m),
                // An open cut short (a full disk, a crash) before the manifest
                // was written leaves a curves.csv without rows: nothing to keep.
                Err(_) if read_curves(&curves_path).is_ok_and(|rows| rows.is_empty()) => None,
                Err(e) => return Err(e),
            };
            if let Some(m) = m.filter(|m| m.config_hash != hash) {
                return Err(HordeError::Results(format!(
                    "{} holds results of a different config (hash {}; this config has {hash}): \
                     refusing to mix them; choose another output folder, or overwrite it",
                    dir.display(),
                    m.config_hash
                )));
            }
            done = complete_runs(&curves_path, experiment)?;
            // a run done in curves.csv without all its predictions runs again
            done = predictions::attach(dir, experiment, done)?;
        }
        if fresh {
            // a fresh start keeps no saved weights or checkpoints of before
            for sub in ["weights", "checkpoints"] {
                let p = dir.join(sub);
                match std::fs::remove_dir_all(&p) {
                    Ok(()) => {}
                    Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                    Err(e) => return Err(io_err(&p)(e)),
                }
            }
        } else {
            // a run complete in curves.csv needs its checkpoint no more
            for r in &done {
                crate::checkpoint::remove(dir, r.run)?;
            }
        }
        // Order matters when a write fails half way: the old summary goes
        // first, and the manifest (which lets a config resume the folder)
        // is written last, after curves.csv holds this config's rows only.
        for stale in ["summary.json", "meta.json"] {
            let p = dir.join(stale);
            match std::fs::remove_file(&p) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(io_err(&p)(e)),
            }
        }
        // (Re)write curves.csv with exactly the complete runs.
        durable::replace_with(&curves_path, |w| {
            writeln!(w, "{CURVES_HEADER}")?;
            for r in &done {
                write_rows(w, experiment, r)?;
            }
            Ok(())
        })?;
        let predictions_path = dir.join("predictions.csv");
        if !experiment.predictions().is_empty() {
            durable::replace_with(&predictions_path, |w| {
                writeln!(w, "{PREDICTIONS_HEADER}")?;
                for r in &done {
                    write_predictions(w, experiment, r)?;
                }
                Ok(())
            })?;
        }
        durable::replace(&dir.join("config.toml"), config_text.as_bytes())?;
        write_json(
            &dir.join("manifest.json"),
            &Manifest {
                config_hash: hash,
                horde_version: env!("CARGO_PKG_VERSION").to_string(),
            },
        )?;
        let curves = OpenOptions::new()
            .append(true)
            .open(&curves_path)
            .map_err(io_err(&curves_path))?;
        let curves_len = curves.metadata().map_err(io_err(&curves_path))?.len();
        let predictions = if experiment.predictions().is_empty() {
            None
        } else {
            let f = OpenOptions::new()
                .append(true)
                .open(&predictions_path)
                .map_err(io_err(&predictions_path))?;
            let len = f.metadata().map_err(io_err(&predictions_path))?.len();
            Some((f, len))
        };
        Ok((
            Self {
                dir: dir.to_path_buf(),
                curves,
                curves_len,
                predictions,
                _lock: lock,
            },
            done,
        ))
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// Appends one finished run to `curves.csv` in a single write, then
    /// syncs it to disk: after a crash a run is either complete or dropped on
    /// resume, never half counted. If the write fails (a full disk, say),
    /// the part written is cut off again where possible, and the error
    /// ([`HordeError::WriteFailed`]) says that the folder resumes.
    pub fn append(&mut self, experiment: &Experiment, result: &RunResult) -> Result<()> {
        if !result.diagnostics.is_empty() {
            // whole and durable before the run counts as done in curves.csv;
            // a run cut before that is run again and its file replaced
            let dir = self.dir.join("diagnostics");
            std::fs::create_dir_all(&dir).map_err(io_err(&dir))?;
            let path = dir.join(format!("run_{:05}.csv", result.run));
            durable::replace_with(&path, |w| write_diagnostics(w, experiment, result))?;
        }
        if let Some((file, len)) = self.predictions.as_mut() {
            // whole and synced before the run counts as done in curves.csv
            let mut buf = Vec::with_capacity(48 * result.predictions.len());
            write_predictions(&mut buf, experiment, result).map_err(io_err(&self.dir))?;
            match file.write_all(&buf).and_then(|_| file.sync_data()) {
                Ok(()) => *len += buf.len() as u64,
                Err(e) => {
                    // best effort: records of a run not done are dropped on resume
                    let _ = file.set_len(*len).and_then(|_| file.sync_data());
                    return Err(HordeError::WriteFailed {
                        path: self.dir.join("predictions.csv"),
                        what: format!("appending run {}", result.run),
                        source: e,
                    });
                }
            }
        }
        let mut buf = Vec::with_capacity(64 * result.evaluations.len());
        write_rows(&mut buf, experiment, result).map_err(io_err(&self.dir))?;
        match self
            .curves
            .write_all(&buf)
            .and_then(|_| self.curves.sync_data())
        {
            Ok(()) => {
                self.curves_len += buf.len() as u64;
                Ok(())
            }
            Err(e) => {
                // best effort: a partial run would be dropped on resume anyway
                let _ = self
                    .curves
                    .set_len(self.curves_len)
                    .and_then(|_| self.curves.sync_data());
                Err(HordeError::WriteFailed {
                    path: self.dir.join("curves.csv"),
                    what: format!("appending run {}", result.run),
                    source: e,
                })
            }
        }
    }

    /// Rewrites `curves.csv` sorted by run, writes `summary.json` and
    /// `meta.json` (each durably: written beside, synced, renamed, the folder
    /// synced); returns the summary. Releases the folder's lock.
    pub fn finish(
        self,
        experiment: &Experiment,
        results: &mut [RunResult],
        meta: &serde_json::Value,
    ) -> Result<Summary> {
        let path = self.dir.join("curves.csv");
        // close the appended file before replacing it; the lock stays held
        drop(self.curves);
        let has_predictions = self.predictions.is_some();
        drop(self.predictions);
        results.sort_by_key(|r| r.run);
        if has_predictions {
            durable::replace_with(&self.dir.join("predictions.csv"), |w| {
                writeln!(w, "{PREDICTIONS_HEADER}")?;
                for r in results.iter() {
                    write_predictions(w, experiment, r)?;
                }
                Ok(())
            })?;
        }
        durable::replace_with(&path, |w| {
            writeln!(w, "{CURVES_HEADER}")?;
            for r in results.iter() {
                write_rows(w, experiment, r)?;
            }
            Ok(())
        })?;
        let summary = Summary::new(experiment, results);
        write_json(&self.dir.join("summary.json"), &summary)?;
        write_json(&self.dir.join("meta.json"), meta)?;
        Ok(summary)
    }
}

/// Merges the result folders `dirs` (shards of one experiment, e.g. from
/// `horde run --shard K/N` on several machines) into `out`.
///
/// Every folder must carry the same config hash; a run present in several
/// folders must have identical rows. `experiment` is built from the first
/// folder's `config.toml` (whose text is copied to `out`). The merged
/// `curves.csv` and `summary.json` are byte-identical to those of one run of
/// the same runs on one machine. Returns the summary and the merged run ids.
///
/// `out` is locked for the whole merge, and a shard that a process is still
/// writing is refused ([`HordeError::FolderInUse`]).
pub fn merge_dirs(
    dirs: &[PathBuf],
    out: &Path,
    experiment: &Experiment,
    config_text: &str,
    meta: &serde_json::Value,
) -> Result<(Summary, Vec<usize>)> {
    create_folder(out)?;
    let lock = FolderLock::acquire(out)?;
    let out_real = std::fs::canonicalize(out).ok();
    let hash = config_hash(experiment.config());
    let mut runs: std::collections::BTreeMap<usize, RunResult> = Default::default();
    for dir in dirs {
        // `out` may be one of the shards: its lock is ours
        if out_real.is_none() || std::fs::canonicalize(dir).ok() != out_real {
            FolderLock::ensure_unlocked(dir)?;
        }
        let m = Manifest::load(dir)?;
        if m.config_hash != hash {
            return Err(HordeError::Results(format!(
                "{} holds results of a different config (hash {}, expected {hash}): shards of different experiments cannot be merged",
                dir.display(),
                m.config_hash
            )));
        }
        let complete = complete_runs(&dir.join("curves.csv"), experiment)?;
        for r in predictions::attach(dir, experiment, complete)? {
            match runs.get(&r.run) {
                Some(prev) if prev.evaluations != r.evaluations || prev.predictions != r.predictions => {
                    return Err(HordeError::Results(format!(
                        "run {} appears in two folders with different results (the second is {}): refusing to merge",
                        r.run,
                        dir.display()
                    )))
                }
                Some(_) => {}
                None => {
                    runs.insert(r.run, r);
                }
            }
        }
    }
    let ids: Vec<usize> = runs.keys().copied().collect();
    let mut results: Vec<RunResult> = runs.into_values().collect();
    let (dir, _) = ResultsDir::open_locked(lock, out, config_text, experiment, true)?;
    let summary = dir.finish(experiment, &mut results, meta)?;
    Ok((summary, ids))
}

/// Writes `value` as pretty JSON to `path`, durably (written beside it,
/// synced, renamed over it, the folder synced).
pub fn write_json<T: Serialize + ?Sized>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(value)
        .map_err(|e| HordeError::Results(format!("{}: cannot serialise: {e}", path.display())))?;
    durable::replace(path, (text + "\n").as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_std_matches_hand_computation() {
        let (m, s) = mean_std(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
        assert_eq!(m, 5.0);
        assert!((s - (32.0f64 / 7.0).sqrt()).abs() < 1e-12);
        assert_eq!(mean_std(&[3.0]), (3.0, 0.0));
        assert!(mean_std(&[]).0.is_nan());
    }
}
