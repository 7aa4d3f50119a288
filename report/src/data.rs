//! Reading results folders (`curves.csv`, `config.toml`, `summary.json`,
//! `meta.json`) into per-policy, per-run series of the task's measure.

use anyhow::{bail, Context, Result};
use horde::env::Measure;
use horde::results::read_curves;
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};

/// Where a folder's [`Measure`] came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeasureSource {
    /// The `measure` of `summary.json` (written by `horde run`).
    Summary,
    /// The environment of `config.toml`, asked with
    /// [`horde::Environment::measure`] (its plugin is linked into this
    /// program): for a folder without a `summary.json` with a measure, e.g.
    /// one still running or written before the field existed.
    Environment,
    /// Neither could tell (no measure in `summary.json`, and the
    /// environment's type is not registered in this program): the return,
    /// the default measure.
    Default,
}

/// What a policy is, as the folder's config declares it.
#[derive(Clone, Debug, PartialEq)]
pub enum PolicyRole {
    /// An unshaped demon: a base learner.
    Base,
    /// A demon shaped with `potential` at `scale`.
    Shaped {
        /// The potential's name in `[potentials]`.
        potential: String,
        /// The shaping's scale `c`.
        scale: f64,
    },
    /// An ensemble.
    Ensemble {
        /// The voting rule's `type` (`rank`, `majority`, …).
        voting: String,
        /// Its member demons, in the config's demon order.
        members: Vec<String>,
    },
    /// A policy of `curves.csv` the config does not declare.
    Unknown,
}

impl PolicyRole {
    /// A short description for tables: `base (unshaped)`,
    /// `shaped: distance × 5`, `ensemble: rank over 3`.
    pub fn describe(&self) -> String {
        match self {
            PolicyRole::Base => "base (unshaped)".into(),
            PolicyRole::Shaped { potential, scale } => format!("shaped: {potential} × {scale}"),
            PolicyRole::Ensemble { voting, members } => {
                format!("ensemble: {voting} over {}", members.len())
            }
            PolicyRole::Unknown => "–".into(),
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

    /// The runs that both `self` and `other` have, in run order (what a
    /// paired test pairs up).
    pub fn common_runs(&self, other: &Series) -> Vec<usize> {
        self.runs
            .keys()
            .filter(|r| other.runs.contains_key(r))
            .copied()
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

/// Reads `dir/curves.csv`, or, when the folder has none, `dir/curves.csv.gz`
/// (how a large committed folder is stored; gzip of the same bytes).
/// Returns the path read and its rows.
fn read_curves_of(dir: &Path) -> Result<(PathBuf, Vec<horde::results::CurveRow>)> {
    let plain = dir.join("curves.csv");
    let gz = dir.join("curves.csv.gz");
    if plain.exists() || !gz.exists() {
        let rows =
            read_curves(&plain).with_context(|| format!("cannot read {}", plain.display()))?;
        return Ok((plain, rows));
    }
    let file = std::fs::File::open(&gz).with_context(|| format!("cannot read {}", gz.display()))?;
    let mut bytes = Vec::new();
    std::io::Read::read_to_end(&mut flate2::read::GzDecoder::new(file), &mut bytes)
        .with_context(|| format!("{} is not a readable gzip file", gz.display()))?;
    let rows = horde::results::parse_curves(&bytes, &gz.display().to_string())
        .with_context(|| format!("cannot read {}", gz.display()))?;
    Ok((gz, rows))
}

/// One policy's rows as read: run → (episode, value, diverged).
type RunRows = BTreeMap<usize, Vec<(usize, f64, bool)>>;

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
    /// What the values are: the task's measure.
    pub measure: Measure,
    /// Where [`ResultSet::measure`] came from.
    pub measure_source: MeasureSource,
    /// Policy names in the order of `curves.csv`.
    pub policies: Vec<String>,
    /// What each policy is, from the config (every policy of `policies`).
    pub roles: BTreeMap<String, PolicyRole>,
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
    /// Reads `dir/curves.csv` (once; `dir/curves.csv.gz` if the folder has
    /// no `curves.csv`) and `dir/config.toml` (and
    /// `dir/summary.json`, `dir/meta.json` if present). Only complete runs
    /// (every evaluation of every policy) are kept, as when a folder is
    /// resumed. The values are the task's measure: see [`MeasureSource`] for
    /// how it is found.
    pub fn load(dir: &Path) -> Result<Self> {
        let config_path = dir.join("config.toml");
        let config_text = std::fs::read_to_string(&config_path)
            .with_context(|| format!("cannot read {}", config_path.display()))?;
        let table: toml::Table = config_text
            .parse()
            .with_context(|| format!("{} is not valid TOML", config_path.display()))?;
        let env_type = type_tag(table.get("environment"))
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
        let (measure, measure_source) = find_measure(dir, &config_text, &config_path);
        let (curves_path, rows) = read_curves_of(dir)?;
        // policy index → run → (episode, value, diverged)
        let mut policies: Vec<String> = Vec::new();
        let mut index: HashMap<String, usize> = HashMap::new();
        let mut raw: Vec<RunRows> = Vec::new();
        let mut episodes: BTreeSet<usize> = BTreeSet::new();
        for row in rows {
            let p = match index.get(row.policy.as_str()) {
                Some(&p) => p,
                None => {
                    policies.push(row.policy.clone());
                    raw.push(BTreeMap::new());
                    index.insert(row.policy, policies.len() - 1);
                    policies.len() - 1
                }
            };
            episodes.insert(row.episode);
            raw[p].entry(row.run).or_default().push((
                row.episode,
                measure.value(row.ret, row.steps),
                row.diverged,
            ));
        }
        if policies.is_empty() {
            bail!("{} holds no evaluations", curves_path.display());
        }
        let episodes: Vec<usize> = episodes.into_iter().collect();
        let all_runs: BTreeSet<usize> = raw.iter().flat_map(|m| m.keys().copied()).collect();
        let complete_runs: Vec<usize> = all_runs
            .into_iter()
            .filter(|r| {
                raw.iter()
                    .all(|m| m.get(r).is_some_and(|v| v.len() == episodes.len()))
            })
            .collect();
        let mut series = BTreeMap::new();
        for (policy, mut by_run) in policies.iter().zip(raw) {
            let mut runs = BTreeMap::new();
            let mut diverged_runs = 0;
            for r in &complete_runs {
                let Some(mut v) = by_run.remove(r) else {
                    continue;
                };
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
                    name: policy.clone(),
                    episodes: episodes.clone(),
                    runs,
                    diverged_runs,
                },
            );
        }
        let roles = roles_of(&table, &policies);
        let meta = std::fs::read_to_string(dir.join("meta.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok());
        Ok(Self {
            dir: dir.to_path_buf(),
            name,
            env_type,
            seed,
            protocol,
            measure,
            measure_source,
            policies,
            roles,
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

    /// What `policy` is ([`PolicyRole::Unknown`] if the folder lacks it).
    pub fn role(&self, policy: &str) -> &PolicyRole {
        self.roles.get(policy).unwrap_or(&PolicyRole::Unknown)
    }

    /// The base learners (unshaped demons), in `curves.csv` order.
    pub fn base_learners(&self) -> Vec<&str> {
        self.policies
            .iter()
            .filter(|p| *self.role(p) == PolicyRole::Base)
            .map(String::as_str)
            .collect()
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

    /// The worker threads recorded in `meta.json`.
    pub fn threads(&self) -> Option<u64> {
        self.meta.as_ref()?.get("threads")?.as_u64()
    }

    /// The folder's name as the report shows it (the last path component).
    pub fn folder_name(&self) -> String {
        self.dir
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_else(|| self.dir.display().to_string())
    }
}

/// The measure of a folder: `summary.json`'s, else the environment's, else
/// the return.
fn find_measure(dir: &Path, config_text: &str, config_path: &Path) -> (Measure, MeasureSource) {
    let from_summary = std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| serde_json::from_value::<Measure>(v.get("measure")?.clone()).ok());
    if let Some(m) = from_summary {
        return (m, MeasureSource::Summary);
    }
    match horde::config::environment_from_str(config_text, &config_path.display().to_string()) {
        Ok(env) => (env.measure(), MeasureSource::Environment),
        Err(_) => (Measure::RETURN, MeasureSource::Default),
    }
}

/// The `type` of a config section (`[environment]`, an ensemble's
/// `voting = { ... }`), if the section is there and names one.
fn type_tag(section: Option<&toml::Value>) -> Option<&str> {
    section.and_then(|s| s.get("type")).and_then(|t| t.as_str())
}

/// The role of every policy, from the config's `[[demons]]`,
/// `[[demon_grid]]` and `[[ensembles]]` (read as plain TOML: no plugin is
/// needed), and for demons the config does not list by name (those of
/// learner groups), from the names in `curves.csv` (see [`role_from_name`]).
/// The role of a demon known only by its generated name: `base/LEARNER` is
/// unshaped, `POTENTIAL@SCALE` or `POTENTIAL@SCALE/LEARNER` is shaped (the
/// names `[[demon_grid]]` generates); anything else is unknown.
fn role_from_name(name: &str) -> PolicyRole {
    let demon = name.split_once('/').map_or(name, |(d, _)| d);
    if demon == "base" && name.contains('/') {
        return PolicyRole::Base;
    }
    match demon.rsplit_once('@') {
        Some((potential, scale)) if !potential.is_empty() => match scale.parse::<f64>() {
            Ok(scale) => PolicyRole::Shaped {
                potential: potential.to_string(),
                scale,
            },
            Err(_) => PolicyRole::Unknown,
        },
        _ => PolicyRole::Unknown,
    }
}

fn roles_of(table: &toml::Table, policies: &[String]) -> BTreeMap<String, PolicyRole> {
    let arr = |k: &str| {
        table
            .get(k)
            .and_then(|v| v.as_array())
            .cloned()
            .unwrap_or_default()
    };
    let number = |v: Option<&toml::Value>| {
        v.and_then(|x| x.as_float().or_else(|| x.as_integer().map(|i| i as f64)))
    };
    // the demons, in the config's order: explicit ones, then the grids
    let mut demons: Vec<(String, PolicyRole)> = Vec::new();
    for d in arr("demons") {
        let Some(name) = d.get("name").and_then(|n| n.as_str()) else {
            continue;
        };
        let role = match d.get("potential").and_then(|p| p.as_str()) {
            Some(p) => PolicyRole::Shaped {
                potential: p.to_string(),
                scale: number(d.get("scale")).unwrap_or(1.0),
            },
            None => PolicyRole::Base,
        };
        demons.push((name.to_string(), role));
    }
    for g in arr("demon_grid") {
        let list = |k: &str| {
            g.get(k)
                .and_then(|v| v.as_array())
                .cloned()
                .unwrap_or_default()
        };
        for p in list("potentials").iter().filter_map(|p| p.as_str()) {
            for c in list("scales").iter().filter_map(|c| number(Some(c))) {
                demons.push((
                    horde::config::DemonGrid::demon_name(p, c),
                    PolicyRole::Shaped {
                        potential: p.to_string(),
                        scale: c,
                    },
                ));
            }
        }
    }
    // Demons that the expansion above does not name: those of learner groups
    // (`speed@50/gq(λ=0.4)`, `base/tdc`: a grid's demons for each learner it
    // names) or of any other generator. Every policy of `curves.csv` that is
    // no ensemble is a demon; its role is read from its name.
    let ensembles = arr("ensembles");
    let is_ensemble = |p: &str| {
        ensembles
            .iter()
            .any(|e| e.get("name").and_then(|n| n.as_str()) == Some(p))
    };
    for p in policies {
        if !is_ensemble(p) && !demons.iter().any(|d| &d.0 == p) {
            demons.push((p.clone(), role_from_name(p)));
        }
    }
    let mut roles: BTreeMap<String, PolicyRole> = BTreeMap::new();
    for e in ensembles {
        let Some(name) = e.get("name").and_then(|n| n.as_str()) else {
            continue;
        };
        let patterns: Vec<&str> = e
            .get("demons")
            .and_then(|d| d.as_array())
            .map(|a| a.iter().filter_map(|p| p.as_str()).collect())
            .unwrap_or_default();
        // members among the demons that are policies of the results (a
        // grid of learner groups names `speed@50/L`, not the `speed@50`
        // its expansion above gives)
        let members = demons
            .iter()
            .map(|d| d.0.clone())
            .filter(|d| policies.is_empty() || policies.contains(d))
            .filter(|d| patterns.iter().any(|p| horde::config::glob_match(p, d)))
            .collect();
        let voting = type_tag(e.get("voting")).unwrap_or("vote").to_string();
        roles.insert(name.to_string(), PolicyRole::Ensemble { voting, members });
    }
    for (name, role) in demons {
        roles.entry(name).or_insert(role);
    }
    policies
        .iter()
        .map(|p| {
            (
                p.clone(),
                roles.get(p).cloned().unwrap_or(PolicyRole::Unknown),
            )
        })
        .collect()
}
