//! Results: the evaluation CSV, the summary, and the results folder.
//!
//! A results folder holds
//! - `curves.csv`: one row per evaluation, `run,episode,policy,return,steps`,
//!   appended and flushed run by run while the experiment runs (a finished
//!   run is never lost), and rewritten sorted by run when it completes, so
//!   the final file is identical whatever the thread count;
//! - `summary.json`: per policy, the mean and standard deviation over runs of
//!   the per-run mean return (the paper's tables), and of the final
//!   evaluation, plus the mean learning curve; deterministic for a seed;
//! - `config.toml`: a verbatim copy of the config that produced it;
//! - `meta.json`: crate version, wall time, threads (not deterministic).

use crate::error::{HordeError, Result};
use crate::experiment::{Experiment, PolicyKind, RunResult};
use serde::{Deserialize, Serialize};
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// The CSV header of `curves.csv`.
pub const CURVES_HEADER: &str = "run,episode,policy,return,steps";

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
    /// Mean return over runs.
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
    /// Runs summarised.
    pub runs: usize,
    /// Mean over runs of the per-run mean return (the paper's tables).
    pub mean: f64,
    /// Standard deviation over runs of the per-run mean return.
    pub std: f64,
    /// Mean over runs of the final evaluation's return.
    pub final_mean: f64,
    /// Standard deviation over runs of the final evaluation's return.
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
    /// One entry per policy (demons, then ensembles).
    pub policies: Vec<PolicySummary>,
}

impl Summary {
    /// Summarises `results` (any order) of `experiment`.
    pub fn new(experiment: &Experiment, results: &[RunResult]) -> Self {
        let mut sorted: Vec<&RunResult> = results.iter().collect();
        sorted.sort_by_key(|r| r.run);
        let cfg = experiment.config();
        let episodes = cfg.protocol.evaluation_episodes();
        let policies = experiment
            .policies()
            .iter()
            .enumerate()
            .map(|(p, (name, kind))| {
                let mut per_run = Vec::with_capacity(sorted.len());
                let mut finals = Vec::with_capacity(sorted.len());
                let mut by_episode = vec![Vec::with_capacity(sorted.len()); episodes.len()];
                for r in &sorted {
                    let rets: Vec<(usize, f64)> = r
                        .evaluations
                        .iter()
                        .filter(|e| e.policy == p)
                        .map(|e| (e.episode, e.ret))
                        .collect();
                    if rets.is_empty() {
                        continue;
                    }
                    per_run.push(rets.iter().map(|x| x.1).sum::<f64>() / rets.len() as f64);
                    finals.push(rets[rets.len() - 1].1);
                    for (ep, ret) in rets {
                        if let Some(k) = episodes.iter().position(|&e| e == ep) {
                            by_episode[k].push(ret);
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

/// Appends the rows of `result` to `out` in `curves.csv` format.
pub fn write_rows(
    out: &mut dyn Write,
    experiment: &Experiment,
    result: &RunResult,
) -> std::io::Result<()> {
    let names = experiment.policies();
    for e in &result.evaluations {
        writeln!(
            out,
            "{},{},{},{},{}",
            result.run, e.episode, names[e.policy].0, e.ret, e.steps
        )?;
    }
    Ok(())
}

/// A results folder being written.
#[derive(Debug)]
pub struct ResultsDir {
    dir: PathBuf,
    curves: BufWriter<File>,
}

impl ResultsDir {
    /// Creates (or empties) `dir` and writes the config copy; `config_text`
    /// is the config file's text, stored verbatim.
    pub fn create(dir: &Path, config_text: &str) -> Result<Self> {
        std::fs::create_dir_all(dir).map_err(io_err(dir))?;
        let cfg = dir.join("config.toml");
        std::fs::write(&cfg, config_text).map_err(io_err(&cfg))?;
        let path = dir.join("curves.csv");
        let file = OpenOptions::new()
            .create(true)
            .write(true)
            .truncate(true)
            .open(&path)
            .map_err(io_err(&path))?;
        let mut curves = BufWriter::new(file);
        writeln!(curves, "{CURVES_HEADER}")
            .and_then(|_| curves.flush())
            .map_err(io_err(&path))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            curves,
        })
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// Appends one finished run to `curves.csv` and flushes it.
    pub fn append(&mut self, experiment: &Experiment, result: &RunResult) -> Result<()> {
        let path = self.dir.join("curves.csv");
        write_rows(&mut self.curves, experiment, result)
            .and_then(|_| self.curves.flush())
            .and_then(|_| self.curves.get_ref().sync_data())
            .map_err(io_err(&path))
    }

    /// Rewrites `curves.csv` sorted by run, writes `summary.json` and
    /// `meta.json`; returns the summary.
    pub fn finish(
        mut self,
        experiment: &Experiment,
        results: &mut [RunResult],
        meta: &serde_json::Value,
    ) -> Result<Summary> {
        let path = self.dir.join("curves.csv");
        self.curves.flush().map_err(io_err(&path))?;
        results.sort_by_key(|r| r.run);
        let tmp = self.dir.join("curves.csv.tmp");
        {
            let f = File::create(&tmp).map_err(io_err(&tmp))?;
            let mut w = BufWriter::new(f);
            writeln!(w, "{CURVES_HEADER}").map_err(io_err(&tmp))?;
            for r in results.iter() {
                write_rows(&mut w, experiment, r).map_err(io_err(&tmp))?;
            }
            w.flush().map_err(io_err(&tmp))?;
            w.get_ref().sync_all().map_err(io_err(&tmp))?;
        }
        std::fs::rename(&tmp, &path).map_err(io_err(&path))?;
        let summary = Summary::new(experiment, results);
        write_json(&self.dir.join("summary.json"), &summary)?;
        write_json(&self.dir.join("meta.json"), meta)?;
        Ok(summary)
    }
}

/// Writes `value` as pretty JSON to `path` (via a temporary file and rename).
pub fn write_json<T: Serialize + ?Sized>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(value)
        .map_err(|e| HordeError::Results(format!("{}: cannot serialise: {e}", path.display())))?;
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, text + "\n").map_err(io_err(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io_err(path))
}

/// One row of `curves.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct CurveRow {
    /// Run index.
    pub run: usize,
    /// Learning episodes before the evaluation.
    pub episode: usize,
    /// Policy name.
    pub policy: String,
    /// Return of the evaluation episode.
    pub ret: f64,
    /// Steps of the evaluation episode.
    pub steps: usize,
}

/// Reads a `curves.csv` written by [`ResultsDir`].
pub fn read_curves(path: &Path) -> Result<Vec<CurveRow>> {
    let text = crate::config::read_text(path)?;
    let bad = |line: usize, what: &str| HordeError::Parse {
        source_name: path.display().to_string(),
        message: format!("line {line}: {what}"),
    };
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, h)) if h.trim() == CURVES_HEADER => {}
        _ => return Err(bad(1, &format!("expected the header `{CURVES_HEADER}`"))),
    }
    let mut rows = Vec::new();
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 5 {
            return Err(bad(i + 1, "expected 5 comma-separated fields"));
        }
        let num = |s: &str, what: &str| {
            s.parse::<f64>()
                .map_err(|_| bad(i + 1, &format!("`{s}` is not a valid {what}")))
        };
        rows.push(CurveRow {
            run: f[0].parse().map_err(|_| bad(i + 1, "bad run index"))?,
            episode: f[1].parse().map_err(|_| bad(i + 1, "bad episode"))?,
            policy: f[2].to_string(),
            ret: num(f[3], "return")?,
            steps: f[4].parse().map_err(|_| bad(i + 1, "bad steps"))?,
        });
    }
    Ok(rows)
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
