//! Reading results folders (`curves.csv`, `config.toml`, `meta.json`) into
//! per-policy, per-run evaluation series.

use anyhow::{bail, Context, Result};
use horde::results::read_curves;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What a folder's numbers measure.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Metric {
    /// The evaluation episode's (unshaped) return: Mountain Car.
    Return,
    /// The evaluation episode's steps: Cart-Pole, whose paper measure is how
    /// long the pole stays up.
    Steps,
}

impl Metric {
    /// A short axis label.
    pub fn label(self) -> &'static str {
        match self {
            Metric::Return => "return",
            Metric::Steps => "steps balanced",
        }
    }
}

/// One policy's evaluations: for every run in which it did not diverge, one
/// value per evaluation episode (in the folder's episode order).
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Policy name (or a description, for an average of policies).
    pub name: String,
    /// The evaluation episodes.
    pub episodes: Vec<usize>,
    /// run → values, one per evaluation episode.
    pub runs: BTreeMap<usize, Vec<f64>>,
    /// Runs excluded because the policy (or a member) diverged.
    pub diverged_runs: usize,
}

impl Series {
    /// The per-run mean of the evaluations (the paper's table statistic),
    /// in run order.
    pub fn per_run_means(&self) -> Vec<f64> {
        self.runs
            .values()
            .map(|v| v.iter().sum::<f64>() / v.len().max(1) as f64)
            .collect()
    }

    /// The per-run mean restricted to runs in `runs`, in `runs` order.
    pub fn per_run_means_of(&self, runs: &[usize]) -> Vec<f64> {
        runs.iter()
            .filter_map(|r| self.runs.get(r))
            .map(|v| v.iter().sum::<f64>() / v.len().max(1) as f64)
            .collect()
    }

    /// The values at evaluation index `k` (e.g. the last for the final
    /// evaluation), in run order.
    pub fn at(&self, k: usize) -> Vec<f64> {
        self.runs
            .values()
            .filter_map(|v| v.get(k).copied())
            .collect()
    }

    /// Per run, the mean of the evaluations with index in `k0..k1` (a window
    /// of the curve).
    pub fn window_means(&self, k0: usize, k1: usize) -> Vec<f64> {
        self.runs
            .values()
            .map(|v| {
                let w = &v[k0.min(v.len())..k1.min(v.len())];
                w.iter().sum::<f64>() / w.len().max(1) as f64
            })
            .collect()
    }

    /// Number of runs.
    pub fn n(&self) -> usize {
        self.runs.len()
    }

    /// The run-by-run average of `members` (per episode): for the runs present
    /// in every member, the mean over members of their values at each
    /// evaluation. This is the paper's "mean performance of a shaping across a
    /// scale range" curve; no single demon has it.
    pub fn average(name: &str, members: &[&Series]) -> Option<Series> {
        let first = members.first()?;
        let mut runs = BTreeMap::new();
        'run: for (r, v0) in &first.runs {
            let mut acc = vec![0.0; v0.len()];
            for m in members {
                let Some(v) = m.runs.get(r) else {
                    continue 'run;
                };
                if v.len() != acc.len() {
                    continue 'run;
                }
                for (a, x) in acc.iter_mut().zip(v) {
                    *a += x;
                }
            }
            acc.iter_mut().for_each(|a| *a /= members.len() as f64);
            runs.insert(*r, acc);
        }
        Some(Series {
            name: name.to_string(),
            episodes: first.episodes.clone(),
            runs,
            diverged_runs: members.iter().map(|m| m.diverged_runs).max().unwrap_or(0),
        })
    }
}

/// policy → run → (episode, value, diverged), as read.
type RawRows = BTreeMap<String, BTreeMap<usize, Vec<(usize, f64, bool)>>>;

/// A results folder, read.
#[derive(Clone, Debug)]
pub struct ResultSet {
    /// The folder.
    pub dir: PathBuf,
    /// The config's `name` (else the folder's name).
    pub name: String,
    /// The config's `[environment] type`.
    pub env_type: String,
    /// The config's seed.
    pub seed: Option<i64>,
    /// `protocol.episodes`, `protocol.evaluate_every`, `protocol.runs`.
    pub protocol: (i64, i64, i64),
    /// What the values are.
    pub metric: Metric,
    /// Policy names in the order of `curves.csv`.
    pub policies: Vec<String>,
    /// The policies' series.
    pub series: BTreeMap<String, Series>,
    /// Runs present with every evaluation of every policy.
    pub complete_runs: Vec<usize>,
    /// `meta.json`, if present.
    pub meta: Option<serde_json::Value>,
    /// The config text (`config.toml`).
    pub config_text: String,
}

impl ResultSet {
    /// Reads `dir/curves.csv` and `dir/config.toml` (and `dir/meta.json` if
    /// present). Only complete runs (every evaluation of every policy) are
    /// kept, as when a folder is resumed.
    pub fn load(dir: &Path) -> Result<Self> {
        let config_path = dir.join("config.toml");
        let config_text = std::fs::read_to_string(&config_path)
            .with_context(|| format!("cannot read {}", config_path.display()))?;
        let table: toml::Table = config_text
            .parse()
            .with_context(|| format!("{} is not valid TOML", config_path.display()))?;
        let env_type = table
            .get("environment")
            .and_then(|e| e.get("type"))
            .and_then(|t| t.as_str())
            .unwrap_or("unknown")
            .to_string();
        let name = table
            .get("name")
            .and_then(|n| n.as_str())
            .map(str::to_string)
            .unwrap_or_else(|| {
                dir.file_name()
                    .map(|f| f.to_string_lossy().into_owned())
                    .unwrap_or_else(|| "results".into())
            });
        let seed = table.get("seed").and_then(|s| s.as_integer());
        let proto = |k: &str| {
            table
                .get("protocol")
                .and_then(|p| p.get(k))
                .and_then(|v| v.as_integer())
                .unwrap_or(0)
        };
        let protocol = (proto("episodes"), proto("evaluate_every"), proto("runs"));
        let metric = if env_type == "cart_pole" {
            Metric::Steps
        } else {
            Metric::Return
        };
        let curves_path = dir.join("curves.csv");
        let rows = read_curves(&curves_path)
            .with_context(|| format!("cannot read {}", curves_path.display()))?;
        let mut policies: Vec<String> = Vec::new();
        let mut episodes: Vec<usize> = Vec::new();
        // policy → run → (episode, value, diverged)
        let mut raw: RawRows = BTreeMap::new();
        for row in rows {
            if !raw.contains_key(&row.policy) {
                policies.push(row.policy.clone());
            }
            if !episodes.contains(&row.episode) {
                episodes.push(row.episode);
            }
            let value = match metric {
                Metric::Return => row.ret,
                Metric::Steps => row.steps as f64,
            };
            raw.entry(row.policy)
                .or_default()
                .entry(row.run)
                .or_default()
                .push((row.episode, value, row.diverged));
        }
        if policies.is_empty() {
            bail!("{} holds no evaluations", curves_path.display());
        }
        episodes.sort_unstable();
        let all_runs: std::collections::BTreeSet<usize> =
            raw.values().flat_map(|m| m.keys().copied()).collect();
        let complete_runs: Vec<usize> = all_runs
            .into_iter()
            .filter(|r| {
                raw.values()
                    .all(|m| m.get(r).is_some_and(|v| v.len() == episodes.len()))
            })
            .collect();
        let mut series = BTreeMap::new();
        for (policy, by_run) in raw {
            let mut runs = BTreeMap::new();
            let mut diverged_runs = 0;
            for r in &complete_runs {
                let mut v = by_run[r].clone();
                if v.iter().any(|x| x.2) {
                    diverged_runs += 1;
                    continue;
                }
                v.sort_by_key(|x| x.0);
                runs.insert(*r, v.into_iter().map(|x| x.1).collect());
            }
            series.insert(
                policy.clone(),
                Series {
                    name: policy,
                    episodes: episodes.clone(),
                    runs,
                    diverged_runs,
                },
            );
        }
        let meta = std::fs::read_to_string(dir.join("meta.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok());
        Ok(Self {
            dir: dir.to_path_buf(),
            name,
            env_type,
            seed,
            protocol,
            metric,
            policies,
            series,
            complete_runs,
            meta,
            config_text,
        })
    }

    /// The series of `policy`, if the folder has it.
    pub fn get(&self, policy: &str) -> Option<&Series> {
        self.series.get(policy)
    }

    /// Whether this folder is a tuning sweep (its name says `sweep` or
    /// `tuning`).
    pub fn is_tuning(&self) -> bool {
        self.name.contains("sweep") || self.name.contains("tuning")
    }

    /// The wall time recorded in `meta.json`, in seconds.
    pub fn wall_time_s(&self) -> Option<f64> {
        self.meta.as_ref()?.get("wall_time_s")?.as_f64()
    }
}
