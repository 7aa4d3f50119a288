//! # horde-py
//!
//! The extension module `horde._horde` of the Python package `horde`
//! (`python/horde/`): thin bindings over the Rust crate [`horde`], with every
//! plugin of the workspace linked through `horde-plugins`. Nothing of the
//! core is reimplemented here: a config is parsed and validated by
//! [`horde::config::ExperimentConfig`] and [`Experiment::from_config`], runs
//! are [`Experiment::run_many_with`], results folders are
//! [`ResultsDir`], and the Horde a Python loop drives is [`horde::horde::Horde`].
//!
//! What this crate adds:
//!
//! - [`PythonPotential`]: a [`Potential`] whose `Φ` is a Python callable
//!   (`type = "python"` in a config; the callable is given to `horde.Horde`);
//! - [`GymnasiumEnv`]: `type = "gymnasium"`, the environment section of an
//!   experiment whose environment lives in Python (`horde.gym`): it declares
//!   the observation space and the actions so that the config validates and
//!   the results folder records what ran; its `step` is never called;
//! - the conversions of errors into Python exceptions: configuration
//!   problems become `horde.ConfigError` (a `ValueError`) carrying every
//!   problem with its field path, bad observations or actions a
//!   `ValueError`, and a panic (a bug) a `RuntimeError`, never an abort.

use horde::config::{environment_from_str, ExperimentConfig};
use horde::env::Environment;
use horde::error::{Diagnostics, EnvError, HordeError};
use horde::experiment::{Evaluation, Experiment, PolicyKind, RunResult};
use horde::horde::{Horde as RustHorde, PolicyRef};
use horde::potential::{Potential, PotentialSpec};
use horde::results::{ResultsDir, Summary};
use horde::rng::{mix64, run_rng, run_seed, Pcg64, Stream};
use horde::space::{Dimension, ObservationSpace};
use pyo3::create_exception;
use pyo3::exceptions::{
    PyKeyboardInterrupt, PyMemoryError, PyOSError, PyRuntimeError, PyValueError,
};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::{PyList, PyTuple};
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};
use std::panic::AssertUnwindSafe;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

// Name the plugin facade so that every `type` of the workspace is linked.
use horde_plugins as _;

create_exception!(
    _horde,
    ConfigError,
    PyValueError,
    "An experiment config is invalid. `issues` lists every problem as a (field path, message) pair; `origin` names the config."
);

/// Runs `f`, turning a panic (a bug: every user input is validated first)
/// into a `RuntimeError` rather than letting it unwind into Python.
fn guard<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match std::panic::catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(payload) => {
            let what = payload
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown panic".into());
            Err(PyRuntimeError::new_err(format!(
                "internal error in horde (please report it): {what}"
            )))
        }
    }
}

/// A `horde.ConfigError` with its issues and origin.
fn config_error(
    py: Python<'_>,
    message: String,
    origin: &str,
    issues: Vec<(String, String)>,
) -> PyErr {
    let err = ConfigError::new_err(message);
    let value = err.value(py);
    // Setting attributes on a fresh exception object cannot fail in practice;
    // if it did, the message still says everything.
    let _ = value.setattr("issues", issues);
    let _ = value.setattr("origin", origin);
    err
}

/// The Python exception for a library error.
fn to_py(e: HordeError) -> PyErr {
    Python::attach(|py| match e {
        HordeError::Invalid { origin, issues } => {
            let list = issues
                .iter()
                .map(|i| (i.field.clone(), i.message.clone()))
                .collect();
            let message = HordeError::Invalid {
                origin: origin.clone(),
                issues,
            }
            .to_string();
            config_error(py, message, &origin, list)
        }
        HordeError::Parse {
            source_name,
            message,
        } => {
            // "field `learner.gama`: unknown field ..." → (learner.gama, ...)
            let (field, msg) = match message
                .strip_prefix("field `")
                .and_then(|r| r.split_once("`: "))
            {
                Some((f, m)) => (f.to_string(), m.to_string()),
                None => (String::new(), message.clone()),
            };
            config_error(
                py,
                format!("{source_name}: {message}"),
                &source_name,
                vec![(field, msg)],
            )
        }
        HordeError::Env(e) => PyValueError::new_err(e.to_string()),
        HordeError::Feature(e) => PyValueError::new_err(e.to_string()),
        HordeError::Io { .. } | HordeError::WriteFailed { .. } => PyOSError::new_err(e.to_string()),
        HordeError::Cancelled => PyKeyboardInterrupt::new_err(e.to_string()),
        HordeError::TooMuchMemory { .. } => PyMemoryError::new_err(e.to_string()),
        other => PyRuntimeError::new_err(other.to_string()),
    })
}

// ---------------------------------------------------------------------------
// Python potentials and the gymnasium environment section

/// The last value of a [`PythonPotential`], set by the binding before each
/// step so that the callable runs once per step, outside the learner.
#[derive(Debug, Default)]
struct PotentialCache {
    obs: Vec<f64>,
    value: f64,
}

/// A potential whose `Φ` is a Python callable `f(obs) -> float`.
///
/// The Horde evaluates each potential once per step; for a Python
/// potential the binding calls the callable itself just before the step
/// (so that an exception or a non-finite value is raised before any
/// weight changes) and the Horde reads that value.
#[derive(Clone, Debug)]
pub struct PythonPotential {
    name: String,
    func: Arc<Py<PyAny>>,
    cache: Arc<Mutex<PotentialCache>>,
}

impl PythonPotential {
    /// Calls the callable on `obs_py` (the user's own object), checks the
    /// value and caches it for the observation `obs`.
    fn evaluate(&self, py: Python<'_>, obs_py: &Bound<'_, PyAny>, obs: &[f64]) -> PyResult<f64> {
        let v = self
            .func
            .bind(py)
            .call1((obs_py,))
            .and_then(|r| r.extract::<f64>())
            .map_err(|e| {
                PyValueError::new_err(format!(
                    "potential `{}` raised or did not return a float: {e}",
                    self.name
                ))
            })?;
        if !v.is_finite() {
            return Err(PyValueError::new_err(format!(
                "potential `{}` returned {v} for observation {obs:?}: potentials must be finite",
                self.name
            )));
        }
        let mut c = self.cache.lock().unwrap_or_else(|p| p.into_inner());
        c.obs.clear();
        c.obs.extend_from_slice(obs);
        c.value = v;
        Ok(v)
    }
}

impl Potential for PythonPotential {
    fn value(&self, obs: &[f64]) -> f64 {
        {
            let c = self.cache.lock().unwrap_or_else(|p| p.into_inner());
            if c.obs.as_slice() == obs {
                return c.value;
            }
        }
        // Not pre-evaluated (never the case on the binding's own paths):
        // call it now; a failure gives NaN, which the caller reports.
        Python::attach(|py| {
            let list = PyList::new(py, obs).ok();
            list.and_then(|l| self.func.bind(py).call1((l,)).ok())
                .and_then(|r| r.extract::<f64>().ok())
                .unwrap_or(f64::NAN)
        })
    }
}

/// `[potentials.NAME] type = "python"`: a potential given as a Python
/// callable to `horde.Horde(config, potentials={NAME: f})` (the config
/// names it so that demons can use it and the results folder records it).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PythonPotentialSpec {
    #[serde(skip)]
    handle: Option<PythonPotential>,
}

#[typetag::serde(name = "python")]
impl PotentialSpec for PythonPotentialSpec {
    fn bind(
        &self,
        _space: &ObservationSpace,
        diag: &mut Diagnostics,
    ) -> Option<Box<dyn Potential>> {
        match &self.handle {
            Some(h) => Some(Box::new(h.clone())),
            None => {
                diag.push(
                    "type",
                    "`python` potentials are Python callables: pass potentials={NAME: f} to horde.Horde or horde.gym.run (horde run cannot evaluate them)",
                );
                None
            }
        }
    }
}

/// One dimension of a [`GymnasiumEnv`].
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GymDim {
    /// Name (used by potentials and feature maps).
    pub name: String,
    /// Lower bound (the Box's, or an override).
    pub low: f64,
    /// Upper bound.
    pub high: f64,
}

/// `type = "gymnasium"`: a gymnasium environment driven from Python by
/// `horde.gym`. It declares the observation space (the Box's bounds with
/// the user's overrides) and the number of actions; the environment itself
/// lives in Python, so `horde run` cannot run it.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GymnasiumEnv {
    /// The gymnasium id (or a description of the factory).
    pub id: String,
    /// The observation dimensions.
    pub dims: Vec<GymDim>,
    /// Size of the Discrete action space.
    pub num_actions: usize,
}

#[typetag::serde(name = "gymnasium")]
impl Environment for GymnasiumEnv {
    fn observation_space(&self) -> ObservationSpace {
        ObservationSpace::new(
            self.dims
                .iter()
                .map(|d| Dimension::new(d.name.clone(), d.low, d.high))
                .collect(),
        )
    }

    fn num_actions(&self) -> usize {
        self.num_actions
    }

    fn validate(&self, diag: &mut Diagnostics) {
        if self.dims.is_empty() {
            diag.push(
                "dims",
                "is empty: the observation needs at least one dimension",
            );
        }
        for (i, d) in self.dims.iter().enumerate() {
            if !(d.low.is_finite() && d.high.is_finite() && d.low < d.high) {
                diag.push(
                    &format!("dims[{i}]"),
                    format!(
                        "dimension {i} (`{}`) has bounds [{}, {}]: tile coding needs finite bounds with low < high; give them with bounds={{{i}: (low, high)}} (or by name)",
                        d.name, d.low, d.high
                    ),
                );
            }
        }
        diag.at_least("num_actions", self.num_actions, 1);
    }

    fn reset(&mut self, _rng: &mut dyn Rng, obs: &mut [f64]) {
        obs.fill(0.0);
    }

    fn step(
        &mut self,
        _action: usize,
        _rng: &mut dyn Rng,
        _obs: &mut [f64],
    ) -> Result<horde::StepOutcome, EnvError> {
        Err(EnvError::Other(format!(
            "the gymnasium environment `{}` lives in Python: run this experiment with horde.gym.run",
            self.id
        )))
    }
}

// ---------------------------------------------------------------------------
// Configs

/// Parses `text` (JSON when `json`) into a TOML table.
fn parse_table(text: &str, origin: &str, json: bool) -> Result<toml::Table, HordeError> {
    let parse_err = |message: String| HordeError::Parse {
        source_name: origin.to_string(),
        message,
    };
    if json {
        serde_json::from_str(text).map_err(|e| parse_err(e.to_string()))
    } else {
        toml::from_str(text).map_err(|e| parse_err(e.to_string()))
    }
}

/// The effective TOML text of a config: `text` itself when it is TOML and
/// nothing is added (so a results folder keeps the file verbatim and
/// `horde run` on the same file resumes it), else the table with the
/// `environment` (JSON) put in and a `type = "python"` section for each
/// Python potential, as TOML.
#[pyfunction]
#[pyo3(signature = (text, origin, json, python_potentials=Vec::new(), environment=None))]
fn effective_config(
    text: &str,
    origin: &str,
    json: bool,
    python_potentials: Vec<String>,
    environment: Option<&str>,
) -> PyResult<String> {
    guard(|| {
        if !json && python_potentials.is_empty() && environment.is_none() {
            return Ok(text.to_string());
        }
        let mut table = parse_table(text, origin, json).map_err(to_py)?;
        if let Some(env) = environment {
            let env: toml::Table = serde_json::from_str(env).map_err(|e| {
                PyValueError::new_err(format!("internal: environment section: {e}"))
            })?;
            table.insert("environment".into(), toml::Value::Table(env));
        }
        if !python_potentials.is_empty() {
            let pots = table
                .entry("potentials")
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            let Some(pots) = pots.as_table_mut() else {
                return Err(to_py(HordeError::Parse {
                    source_name: origin.into(),
                    message: "field `potentials`: must be a table of named potentials".into(),
                }));
            };
            for name in &python_potentials {
                match pots.get(name) {
                    None => {
                        let mut t = toml::Table::new();
                        t.insert("type".into(), toml::Value::String("python".into()));
                        pots.insert(name.clone(), toml::Value::Table(t));
                    }
                    Some(v) if v.get("type").and_then(|t| t.as_str()) == Some("python") => {}
                    Some(_) => {
                        return Python::attach(|py| {
                            Err(config_error(
                                py,
                                format!("{origin}: invalid configuration (1 problem):\n  - field `potentials.{name}`: is defined in the config and also given as a Python callable; rename one of them"),
                                origin,
                                vec![(
                                    format!("potentials.{name}"),
                                    "is defined in the config and also given as a Python callable; rename one of them".into(),
                                )],
                            ))
                        })
                    }
                }
            }
        }
        toml::to_string(&table).map_err(|e| {
            to_py(HordeError::Parse {
                source_name: origin.into(),
                message: e.to_string(),
            })
        })
    })
}

/// Parses and validates an effective TOML config, with the Python
/// potentials attached.
/// The dimensions of `space` as Python sees them: (name, low, high).
fn dims_of(space: &ObservationSpace) -> Vec<(String, f64, f64)> {
    space
        .dims()
        .iter()
        .map(|d| (d.name.clone(), d.low, d.high))
        .collect()
}

/// Refuses (with [`HordeError::TooMuchMemory`], a `MemoryError` in
/// Python) an experiment whose planned memory for `hordes` Hordes at once
/// and `runs` results does not fit the memory the system reports available,
/// as `horde run` does, so that no allocation failure aborts the
/// interpreter.
fn check_memory(
    exp: &Experiment,
    hordes: usize,
    runs: usize,
    origin: &str,
) -> Result<(), HordeError> {
    match horde::memory::MemoryLimit::from_system() {
        Some(limit) => exp.memory_plan(hordes, runs, runs).check(&limit, origin),
        None => Ok(()),
    }
}

fn build_experiment(
    text: &str,
    origin: &str,
    potentials: &[PythonPotential],
) -> Result<Experiment, HordeError> {
    let mut cfg = ExperimentConfig::from_toml_str(text, origin)?;
    for p in potentials {
        cfg.potentials.insert(
            p.name.clone(),
            Box::new(PythonPotentialSpec {
                handle: Some(p.clone()),
            }),
        );
    }
    Experiment::from_config(cfg, origin)
}

/// What `horde check` lists: demons (name, potential or None, scale,
/// learner), ensembles (name, voting, members), learners (name, JSON).
type Description = (
    Vec<(String, Option<usize>, f64, String)>,
    Vec<(String, String, Vec<String>)>,
    Vec<(String, String)>,
    usize,
    usize,
);

fn describe(exp: &Experiment) -> Description {
    let demons = exp
        .demons()
        .iter()
        .map(|d| {
            (
                d.name.clone(),
                d.potential,
                d.scale,
                exp.learners()[d.learner].0.clone(),
            )
        })
        .collect();
    let ensembles = exp
        .ensembles()
        .iter()
        .map(|e| {
            (
                e.name.clone(),
                format!("{:?}", e.rule),
                e.members
                    .iter()
                    .map(|&m| exp.demons()[m].name.clone())
                    .collect(),
            )
        })
        .collect();
    let learners = exp
        .learners()
        .iter()
        .map(|(n, s)| (n.clone(), serde_json::to_string(s).unwrap_or_default()))
        .collect();
    (
        demons,
        ensembles,
        learners,
        exp.features().num_features(),
        exp.num_actions(),
    )
}

/// Validates an effective config; returns its description.
#[pyfunction]
#[pyo3(signature = (text, origin, python_potentials=Vec::new()))]
fn check(text: &str, origin: &str, python_potentials: Vec<String>) -> PyResult<Description> {
    guard(|| {
        // Placeholders: validation needs a callable per name, not its values.
        let pots: Vec<PythonPotential> = Python::attach(|py| {
            python_potentials
                .iter()
                .map(|n| PythonPotential {
                    name: n.clone(),
                    func: Arc::new(py.None()),
                    cache: Arc::default(),
                })
                .collect()
        });
        let exp = build_experiment(text, origin, &pots).map_err(to_py)?;
        Ok(describe(&exp))
    })
}

// ---------------------------------------------------------------------------
// Running experiments

/// `curves.csv` as columns: run, episode, policy, return, steps, diverged.
type Columns = (
    Vec<usize>,
    Vec<usize>,
    Vec<String>,
    Vec<f64>,
    Vec<usize>,
    Vec<bool>,
);

fn columns(exp: &Experiment, results: &[RunResult]) -> Columns {
    let n: usize = results.iter().map(|r| r.evaluations.len()).sum();
    let mut c: Columns = (
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    );
    let names = exp.policies();
    for r in results {
        for e in &r.evaluations {
            c.0.push(r.run);
            c.1.push(e.episode);
            c.2.push(names[e.policy].0.clone());
            c.3.push(e.ret);
            c.4.push(e.steps);
            c.5.push(e.diverged);
        }
    }
    c
}

fn summary_json(summary: &Summary) -> PyResult<String> {
    serde_json::to_string(summary)
        .map_err(|e| PyRuntimeError::new_err(format!("internal: summary: {e}")))
}

/// What a worker thread hands back: every result (resumed ones included),
/// the open folder, learning steps and wall time.
type Worked = (Vec<RunResult>, Option<ResultsDir>, u64, f64);

/// Runs an experiment (effective TOML text) in Rust on `threads` worker
/// threads with the GIL released; the calling thread checks for signals
/// (Ctrl-C) every 50 ms and reports progress to `progress(done, total)`.
/// Returns (summary JSON, curve columns, results folder or None).
#[pyfunction]
#[pyo3(signature = (text, origin, runs=None, threads=None, out=None, force=false, progress=None, source=None))]
#[allow(clippy::too_many_arguments)]
fn run(
    py: Python<'_>,
    text: &str,
    origin: &str,
    runs: Option<usize>,
    threads: Option<usize>,
    out: Option<PathBuf>,
    force: bool,
    progress: Option<Py<PyAny>>,
    source: Option<String>,
) -> PyResult<(String, Columns, Option<String>)> {
    guard(|| {
        let exp = build_experiment(text, origin, &[]).map_err(to_py)?;
        let n_runs = runs.unwrap_or(exp.config().protocol.runs);
        if n_runs == 0 {
            return Err(PyValueError::new_err("runs=0: at least one run is needed"));
        }
        let threads =
            threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
        if threads == 0 {
            return Err(PyValueError::new_err(
                "threads=0: at least one thread is needed",
            ));
        }
        check_memory(&exp, threads.min(n_runs), n_runs, origin).map_err(to_py)?;
        if exp.config().output.diagnostics && out.is_none() {
            return Err(PyValueError::new_err(
                "[output] diagnostics = true writes diagnostics/ into the results folder: give out=",
            ));
        }
        let (dir, done) = match &out {
            Some(path) => {
                let (d, done) = ResultsDir::open(path, text, &exp, force).map_err(|e| {
                    let msg = format!("cannot use the results folder {}: {e}", path.display());
                    match e {
                        HordeError::Io { .. } | HordeError::WriteFailed { .. } => {
                            PyOSError::new_err(msg)
                        }
                        _ => PyRuntimeError::new_err(msg),
                    }
                })?;
                (Some(d), done)
            }
            None => (None, Vec::new()),
        };
        let finished: std::collections::BTreeSet<usize> = done.iter().map(|r| r.run).collect();
        let resumed = finished.len();
        let run_ids: Vec<usize> = (0..n_runs).filter(|r| !finished.contains(r)).collect();
        let cancel = AtomicBool::new(false);
        let count = AtomicUsize::new(resumed);
        let exp_ref = &exp;
        let outcome = std::thread::scope(|s| -> PyResult<Worked> {
            let worker = s.spawn(|| -> Result<Worked, HordeError> {
                let start = Instant::now();
                let mut results = done;
                let mut dir = dir;
                let mut steps = 0u64;
                exp_ref.run_many_with(&run_ids, threads, out.as_deref(), &cancel, &mut |r| {
                    if let Some(d) = dir.as_mut() {
                        d.append(exp_ref, &r)?;
                    }
                    steps += r.learning_steps;
                    results.push(r);
                    count.fetch_add(1, Ordering::Relaxed);
                    Ok(())
                })?;
                Ok((results, dir, steps, start.elapsed().as_secs_f64()))
            });
            let mut pending: Option<PyErr> = None;
            let mut reported = usize::MAX;
            loop {
                let now = count.load(Ordering::Relaxed);
                if now != reported && pending.is_none() {
                    reported = now;
                    if let Some(cb) = &progress {
                        if let Err(e) = cb.bind(py).call1((now, n_runs)) {
                            cancel.store(true, Ordering::Relaxed);
                            pending = Some(e);
                        }
                    }
                }
                if worker.is_finished() {
                    break;
                }
                py.detach(|| std::thread::sleep(Duration::from_millis(50)));
                if pending.is_none() {
                    if let Err(e) = py.check_signals() {
                        cancel.store(true, Ordering::Relaxed);
                        pending = Some(e);
                    }
                }
            }
            let joined = worker.join();
            if let Some(e) = pending {
                // Ctrl-C (or a failing progress callback): the runs appended
                // so far stay in the folder, which resumes from them.
                return Err(e);
            }
            match joined {
                Ok(r) => r.map_err(to_py),
                Err(_) => Err(PyRuntimeError::new_err(
                    "internal error in horde: a worker thread panicked (please report it)",
                )),
            }
        })?;
        let (mut results, dir, steps, wall) = outcome;
        results.sort_by_key(|r| r.run);
        let summary = match dir {
            Some(d) => {
                let demon_updates = steps as f64 * exp.demons().len() as f64;
                let meta = serde_json::json!({
                    "horde_version": env!("CARGO_PKG_VERSION"),
                    "config": source.clone().unwrap_or_else(|| origin.to_string()),
                    "runs": n_runs,
                    "runs_resumed": resumed,
                    "threads": threads,
                    "wall_time_s": wall,
                    "learning_steps": steps,
                    "demon_updates": demon_updates,
                    "demon_updates_per_s": demon_updates / wall.max(1e-9),
                    "via": "python",
                });
                d.finish(&exp, &mut results, &meta).map_err(to_py)?
            }
            None => Summary::new(&exp, &results),
        };
        Ok((
            summary_json(&summary)?,
            columns(&exp, &results),
            out.map(|p| p.display().to_string()),
        ))
    })
}

/// Reads `curves.csv` of a results folder (the Rust reader: the same
/// checks as `horde report`).
#[pyfunction]
fn read_curves(path: PathBuf) -> PyResult<Columns> {
    guard(|| {
        let rows = horde::results::read_curves(&path).map_err(to_py)?;
        let mut c: Columns = Default::default();
        for r in rows {
            c.0.push(r.run);
            c.1.push(r.episode);
            c.2.push(r.policy);
            c.3.push(r.ret);
            c.4.push(r.steps);
            c.5.push(r.diverged);
        }
        Ok(c)
    })
}

/// The evaluation evaluation stream of policy `name` in run `run`, keyed by
/// its name as the Rust runner's are (an FNV-1a hash of the name mixed
/// into the run's evaluation seed).
fn policy_rng(seed: u64, run: usize, name: &str) -> Pcg64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in name.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    Pcg64::seed_from_u64(mix64(run_seed(seed, run as u64, Stream::Evaluation) ^ h))
}

// ---------------------------------------------------------------------------
// A Horde driven from Python

/// A Horde of one run of an experiment, driven step by step from Python
/// (the Python class `horde.Horde` wraps it).
#[pyclass(module = "horde._horde", name = "Horde", subclass)]
#[derive(Debug)]
pub struct PyHorde {
    exp: Experiment,
    horde: RustHorde,
    python_potentials: Vec<PythonPotential>,
    run: usize,
    behaviour_rng: Pcg64,
    eval_rngs: Vec<Pcg64>,
    dim: usize,
    num_actions: usize,
    in_episode: bool,
    obs: Vec<f64>,
    q: Vec<f64>,
    results: Option<ResultsDir>,
    finished: Vec<RunResult>,
}

impl PyHorde {
    /// Reads `obj` (any sequence of numbers, e.g. a numpy array) into
    /// `self.obs`, checking its length and finiteness.
    fn read_obs(&mut self, obj: &Bound<'_, PyAny>, what: &str) -> PyResult<()> {
        self.obs.clear();
        // A numpy array iterates as numpy scalars (~0.7 µs each to make and
        // read); its `tolist()` gives Python floats at a fraction of that.
        let listed;
        let obj = if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
            obj
        } else {
            match obj.getattr(intern!(obj.py(), "tolist")) {
                Ok(f) => {
                    listed = f.call0()?;
                    &listed
                }
                Err(_) => obj,
            }
        };
        let iter = obj.try_iter().map_err(|_| {
            PyValueError::new_err(format!(
                "{what} must be a sequence of {} numbers (e.g. a numpy array), got {}",
                self.dim,
                type_name(obj)
            ))
        })?;
        for (i, item) in iter.enumerate() {
            let v = item?
                .extract::<f64>()
                .map_err(|_| PyValueError::new_err(format!("{what}[{i}] is not a number")))?;
            if !v.is_finite() {
                let name = &self
                    .exp
                    .observation_space()
                    .dims()
                    .get(i)
                    .map(|d| d.name.clone());
                return Err(PyValueError::new_err(format!(
                    "{what}[{i}] (`{}`) is {v}: observations must be finite",
                    name.as_deref().unwrap_or("?")
                )));
            }
            self.obs.push(v);
        }
        if self.obs.len() != self.dim {
            return Err(PyValueError::new_err(format!(
                "{what} has {} components; this Horde's observation space has {} ({})",
                self.obs.len(),
                self.dim,
                self.exp.observation_space().names()
            )));
        }
        Ok(())
    }

    /// Evaluates every Python potential on the observation just read.
    fn eval_potentials(&self, py: Python<'_>, obj: &Bound<'_, PyAny>) -> PyResult<()> {
        for p in &self.python_potentials {
            p.evaluate(py, obj, &self.obs)?;
        }
        Ok(())
    }

    fn policy(&self, name: &str) -> PyResult<(PolicyRef, usize)> {
        let Some(i) = self.exp.policy_index(name) else {
            return Err(PyValueError::new_err(format!(
                "unknown policy `{name}`: this Horde's policies are {}",
                self.exp
                    .policies()
                    .iter()
                    .map(|(n, _)| format!("`{n}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        };
        let r = match self.exp.policies()[i].1 {
            PolicyKind::Demon => PolicyRef::Demon(i),
            PolicyKind::Ensemble => PolicyRef::Ensemble(i - self.exp.demons().len()),
        };
        Ok((r, i))
    }

    fn demon_index(&self, demon: &Bound<'_, PyAny>) -> PyResult<usize> {
        let n = self.exp.demons().len();
        if let Ok(i) = demon.extract::<usize>() {
            if i < n {
                return Ok(i);
            }
            return Err(PyValueError::new_err(format!(
                "demon index {i} is out of range: this Horde has demons 0..{n}"
            )));
        }
        let name: String = demon
            .extract()
            .map_err(|_| PyValueError::new_err("demon must be a demon's name or index"))?;
        self.exp
            .demons()
            .iter()
            .position(|d| d.name == name)
            .ok_or_else(|| {
                PyValueError::new_err(format!(
                    "unknown demon `{name}`: this Horde's demons are {}",
                    self.exp
                        .demons()
                        .iter()
                        .map(|d| format!("`{}`", d.name))
                        .collect::<Vec<_>>()
                        .join(", ")
                ))
            })
    }

    fn reset_run(&mut self, run: usize) {
        let seed = self.exp.config().seed;
        self.horde = self.exp.new_horde();
        self.run = run;
        self.behaviour_rng = run_rng(seed, run as u64, Stream::Behaviour);
        self.eval_rngs = self
            .exp
            .policies()
            .iter()
            .map(|(n, _)| policy_rng(seed, run, n))
            .collect();
        self.in_episode = false;
    }
}

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into())
}

#[pymethods]
impl PyHorde {
    /// `Horde(text, origin, potentials, run=0)`: the effective TOML text
    /// (see `effective_config`), and the Python potentials by name.
    #[new]
    #[pyo3(signature = (text, origin, potentials=Vec::new(), run=0))]
    fn new(
        text: &str,
        origin: &str,
        potentials: Vec<(String, Py<PyAny>)>,
        run: usize,
    ) -> PyResult<Self> {
        guard(|| {
            let mut pots = Vec::with_capacity(potentials.len());
            for (name, func) in potentials {
                let callable = Python::attach(|py| func.bind(py).is_callable());
                if !callable {
                    return Err(PyValueError::new_err(format!(
                        "potentials[{name:?}] is not callable: give a function obs -> float"
                    )));
                }
                pots.push(PythonPotential {
                    name,
                    func: Arc::new(func),
                    cache: Arc::default(),
                });
            }
            let exp = build_experiment(text, origin, &pots).map_err(to_py)?;
            check_memory(&exp, 1, 1, origin).map_err(to_py)?;
            let dim = exp.observation_space().len();
            let num_actions = exp.num_actions();
            let horde = exp.new_horde();
            let mut h = Self {
                horde,
                python_potentials: pots,
                run,
                behaviour_rng: run_rng(0, 0, Stream::Behaviour),
                eval_rngs: Vec::new(),
                dim,
                num_actions,
                in_episode: false,
                obs: Vec::with_capacity(dim),
                q: vec![0.0; exp.demons().len() * num_actions],
                results: None,
                finished: Vec::new(),
                exp,
            };
            h.reset_run(run);
            Ok(h)
        })
    }

    /// Starts a learning episode at observation `obs` (clears traces).
    fn begin_episode(&mut self, py: Python<'_>, obs: &Bound<'_, PyAny>) -> PyResult<()> {
        guard(|| {
            self.read_obs(obs, "obs")?;
            self.eval_potentials(py, obs)?;
            self.horde
                .begin_episode(&self.obs)
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
            self.in_episode = true;
            Ok(())
        })
    }

    /// Learns from the transition of the current episode.
    #[pyo3(signature = (action, behaviour_prob, reward, next_obs, terminated))]
    fn learn(
        &mut self,
        py: Python<'_>,
        action: &Bound<'_, PyAny>,
        behaviour_prob: f64,
        reward: f64,
        next_obs: &Bound<'_, PyAny>,
        terminated: bool,
    ) -> PyResult<()> {
        guard(|| {
            if !self.in_episode {
                return Err(PyValueError::new_err(
                    "learn() before begin_episode(obs): start each episode with begin_episode",
                ));
            }
            let a = self.action(action)?;
            if !(behaviour_prob.is_finite() && behaviour_prob > 0.0 && behaviour_prob <= 1.0) {
                return Err(PyValueError::new_err(format!(
                    "behaviour_prob = {behaviour_prob}: the behaviour policy's probability of the action must be in (0, 1]"
                )));
            }
            if !reward.is_finite() {
                return Err(PyValueError::new_err(format!(
                    "reward = {reward}: rewards must be finite"
                )));
            }
            self.read_obs(next_obs, "next_obs")?;
            self.eval_potentials(py, next_obs)?;
            self.horde
                .learn(a, behaviour_prob, reward, &self.obs, terminated)
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
            if terminated {
                self.in_episode = false;
            }
            Ok(())
        })
    }

    /// The action `policy` (a demon's or an ensemble's name) takes at
    /// `obs`; ties are broken with the policy's own evaluation stream.
    fn act(&mut self, obs: &Bound<'_, PyAny>, policy: &str) -> PyResult<usize> {
        guard(|| {
            let (p, i) = self.policy(policy)?;
            self.read_obs(obs, "obs")?;
            self.horde
                .act(p, &self.obs, &mut self.eval_rngs[i])
                .map_err(|e| PyValueError::new_err(e.to_string()))
        })
    }

    /// An action of the config's behaviour policy at `obs` and its
    /// probability, from the run's behaviour stream.
    fn behaviour(&mut self, obs: &Bound<'_, PyAny>) -> PyResult<(usize, f64)> {
        guard(|| {
            self.read_obs(obs, "obs")?;
            Ok(self.exp.config().behaviour.act(
                &self.obs,
                self.num_actions,
                &mut self.behaviour_rng,
            ))
        })
    }

    /// Every demon's `Q(obs, ·)`, demons × actions, row-major (flat).
    fn q_flat(&mut self, obs: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
        guard(|| {
            self.read_obs(obs, "obs")?;
            self.horde
                .q_all(&self.obs, &mut self.q)
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
            Ok(self.q.clone())
        })
    }

    /// Weight vector `name` of `demon` (name or index), action-major, flat.
    #[pyo3(signature = (demon, name="theta"))]
    fn weights_flat(&self, demon: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<f64>> {
        guard(|| {
            let d = self.demon_index(demon)?;
            self.horde.weights(name, d).ok_or_else(|| {
                PyValueError::new_err(format!(
                    "demon `{}`'s learner has no weight vector `{name}` (it has: {})",
                    self.exp.demons()[d].name,
                    self.horde.weight_names(d).join(", ")
                ))
            })
        })
    }

    /// The names of `demon`'s weight vectors.
    fn weight_names(&self, demon: &Bound<'_, PyAny>) -> PyResult<Vec<String>> {
        let d = self.demon_index(demon)?;
        Ok(self
            .horde
            .weight_names(d)
            .iter()
            .map(|s| s.to_string())
            .collect())
    }

    /// Starts run `run` afresh: zero weights, the run's random streams.
    fn reset(&mut self, run: usize) {
        self.reset_run(run);
    }

    /// Raises `RuntimeError` naming the first demon whose weights are
    /// non-finite or beyond `health.weight_bound`.
    fn check_health(&self) -> PyResult<()> {
        let skip = vec![false; self.exp.demons().len()];
        match self
            .horde
            .find_unhealthy(self.exp.config().health.weight_bound, &skip)
        {
            None => Ok(()),
            Some((d, v)) => Err(PyRuntimeError::new_err(format!(
                "run {}: demon `{}` diverged: a weight is {v:e}, beyond health.weight_bound = {:e}; lower the step sizes or the shaping scale",
                self.run,
                self.exp.demons()[d].name,
                self.exp.config().health.weight_bound
            ))),
        }
    }

    /// Every policy: (name, "demon" | "ensemble").
    #[getter]
    fn policies(&self) -> Vec<(String, &'static str)> {
        self.exp
            .policies()
            .iter()
            .map(|(n, k)| {
                (
                    n.clone(),
                    match k {
                        PolicyKind::Demon => "demon",
                        PolicyKind::Ensemble => "ensemble",
                    },
                )
            })
            .collect()
    }

    /// The demons' names.
    #[getter]
    fn demons(&self) -> Vec<String> {
        self.exp.demons().iter().map(|d| d.name.clone()).collect()
    }

    /// The ensembles' names.
    #[getter]
    fn ensembles(&self) -> Vec<String> {
        self.exp
            .ensembles()
            .iter()
            .map(|e| e.name.clone())
            .collect()
    }

    /// The observation dimensions: (name, low, high).
    #[getter]
    fn observation_dims(&self) -> Vec<(String, f64, f64)> {
        dims_of(self.exp.observation_space())
    }

    /// Number of actions.
    #[getter]
    fn num_actions(&self) -> usize {
        self.num_actions
    }

    /// Number of state features.
    #[getter]
    fn num_features(&self) -> usize {
        self.exp.features().num_features()
    }

    /// The current run index.
    #[getter]
    fn run(&self) -> usize {
        self.run
    }

    /// The experiment's seed.
    #[getter]
    fn seed(&self) -> u64 {
        self.exp.config().seed
    }

    /// (runs, episodes, evaluate_every, max_steps, evaluation episodes).
    #[getter]
    fn protocol(&self) -> (usize, usize, usize, usize, Vec<usize>) {
        let p = &self.exp.config().protocol;
        (
            p.runs,
            p.episodes,
            p.evaluate_every,
            p.max_steps,
            p.evaluation_episodes(),
        )
    }

    /// Whether the config asks for learning diagnostics (`[output]
    /// diagnostics = true`), which only `horde.run` and `horde run` record.
    #[getter]
    fn diagnostics_requested(&self) -> bool {
        self.exp.config().output.diagnostics
    }

    /// A seed for run `run`'s stream `stream` ("environment" or
    /// "evaluation"): what `horde.gym` seeds gymnasium's resets with.
    fn stream_seed(&self, run: usize, stream: &str) -> PyResult<u64> {
        let s = match stream {
            "environment" => Stream::Environment,
            "evaluation" => Stream::Evaluation,
            "behaviour" => Stream::Behaviour,
            other => {
                return Err(PyValueError::new_err(format!(
                    "unknown stream `{other}` (allowed: environment, evaluation, behaviour)"
                )))
            }
        };
        Ok(run_seed(self.exp.config().seed, run as u64, s))
    }

    /// Opens (or resumes) a results folder for this experiment; returns the
    /// runs already complete in it.
    #[pyo3(signature = (out, text, force=false))]
    fn open_results(&mut self, out: PathBuf, text: &str, force: bool) -> PyResult<Vec<usize>> {
        guard(|| {
            if !self.exp.predictions().is_empty() {
                return Err(PyValueError::new_err(
                    "[[predictions]] are learned by horde.run and `horde run` only: the gymnasium runner does not learn them; remove the predictions or use horde.run",
                ));
            }
            let (d, done) = ResultsDir::open(&out, text, &self.exp, force).map_err(|e| {
                PyRuntimeError::new_err(format!(
                    "cannot use the results folder {}: {e}",
                    out.display()
                ))
            })?;
            let ids = done.iter().map(|r| r.run).collect();
            self.results = Some(d);
            self.finished = done;
            Ok(ids)
        })
    }

    /// Records a finished run: its evaluations as (episode, policy name,
    /// return, steps) and its learning steps (appended to the results
    /// folder, if one is open).
    fn record_run(
        &mut self,
        run: usize,
        evaluations: Vec<(usize, String, f64, usize)>,
        learning_steps: u64,
    ) -> PyResult<()> {
        guard(|| {
            let mut evals = Vec::with_capacity(evaluations.len());
            for (episode, name, ret, steps) in evaluations {
                let (_, policy) = self.policy(&name)?;
                evals.push(Evaluation {
                    episode,
                    policy,
                    ret,
                    steps,
                    diverged: false,
                });
            }
            let r = RunResult {
                run,
                evaluations: evals,
                learning_steps,
                divergences: Vec::new(),
                diagnostics: Vec::new(),
                predictions: Vec::new(),
            };
            if let Some(d) = self.results.as_mut() {
                d.append(&self.exp, &r).map_err(to_py)?;
            }
            self.finished.push(r);
            Ok(())
        })
    }

    /// The summary (JSON) and curve columns of the recorded runs; writes
    /// `summary.json`, `meta.json` and the sorted `curves.csv` of the open
    /// folder (then closed) when there is one.
    #[pyo3(signature = (meta_json="{}"))]
    fn finish_results(&mut self, meta_json: &str) -> PyResult<(String, Columns, Option<String>)> {
        guard(|| {
            let meta: serde_json::Value = serde_json::from_str(meta_json)
                .map_err(|e| PyValueError::new_err(format!("meta is not JSON: {e}")))?;
            let mut results = std::mem::take(&mut self.finished);
            results.sort_by_key(|r| r.run);
            let (summary, path) = match self.results.take() {
                Some(d) => {
                    let path = d.path().display().to_string();
                    (
                        d.finish(&self.exp, &mut results, &meta).map_err(to_py)?,
                        Some(path),
                    )
                }
                None => (Summary::new(&self.exp, &results), None),
            };
            Ok((summary_json(&summary)?, columns(&self.exp, &results), path))
        })
    }
}

// ---------------------------------------------------------------------------
// horde's Rust environments, for gymnasium

/// One of horde's Rust environments, stepped from Python (the gymnasium
/// class `horde.envs.HordeEnv` wraps it).
#[pyclass(module = "horde._horde", name = "RustEnv")]
#[derive(Debug)]
pub struct RustEnv {
    env: Box<dyn Environment>,
    rng: Pcg64,
    obs: Vec<f64>,
    started: bool,
}

#[pymethods]
impl RustEnv {
    /// `RustEnv(text, origin)`: an environment section as TOML
    /// (`type = "mountain_car"`, ...), validated.
    #[new]
    fn new(text: &str, origin: &str) -> PyResult<Self> {
        guard(|| {
            let env = environment_from_str(text, origin).map_err(to_py)?;
            let mut diag = Diagnostics::new();
            diag.scoped("environment", |d| env.validate(d));
            diag.into_result(origin).map_err(to_py)?;
            let n = env.observation_space().len();
            Ok(Self {
                env,
                rng: run_rng(0, 0, Stream::Environment),
                obs: vec![0.0; n],
                started: false,
            })
        })
    }

    /// Starts an episode; `seed` (re)seeds the environment's stream as
    /// `horde rollout --seed` does. Returns the observation.
    #[pyo3(signature = (seed=None))]
    fn reset(&mut self, seed: Option<u64>) -> Vec<f64> {
        if let Some(s) = seed {
            self.rng = run_rng(s, 0, Stream::Environment);
        }
        self.env.reset(&mut self.rng, &mut self.obs);
        self.started = true;
        self.obs.clone()
    }

    /// Applies `action`: (observation, reward, terminated).
    fn step(&mut self, action: &Bound<'_, PyAny>) -> PyResult<(Vec<f64>, f64, bool)> {
        guard(|| {
            if !self.started {
                return Err(PyValueError::new_err(
                    "step() before reset(): call reset first",
                ));
            }
            let n = self.env.num_actions();
            let a = parse_action(action, n)?;
            let out = self
                .env
                .step(a, &mut self.rng, &mut self.obs)
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
            Ok((self.obs.clone(), out.reward, out.terminated))
        })
    }

    /// The observation dimensions: (name, low, high).
    #[getter]
    fn observation_dims(&self) -> Vec<(String, f64, f64)> {
        dims_of(&self.env.observation_space())
    }

    /// Number of actions.
    #[getter]
    fn num_actions(&self) -> usize {
        self.env.num_actions()
    }

    /// The actions' names.
    #[getter]
    fn action_names(&self) -> Vec<String> {
        self.env.action_names()
    }
}

/// An action index in `0..n` from a Python int (or numpy integer).
fn parse_action(action: &Bound<'_, PyAny>, n: usize) -> PyResult<usize> {
    let a: i64 = action.extract().map_err(|_| {
        PyValueError::new_err(format!(
            "action must be an integer in 0..{n} (0 to {}), got {}",
            n.saturating_sub(1),
            type_name(action)
        ))
    })?;
    if a < 0 || a as u64 >= n as u64 {
        return Err(PyValueError::new_err(format!(
            "action {a} is out of range: the actions are 0..{n} (0 to {})",
            n.saturating_sub(1)
        )));
    }
    Ok(a as usize)
}

impl PyHorde {
    fn action(&self, action: &Bound<'_, PyAny>) -> PyResult<usize> {
        parse_action(action, self.num_actions)
    }
}

/// The module `horde._horde`.
#[pymodule]
fn _horde(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("ConfigError", m.py().get_type::<ConfigError>())?;
    m.add_class::<PyHorde>()?;
    m.add_class::<RustEnv>()?;
    m.add_function(wrap_pyfunction!(effective_config, m)?)?;
    m.add_function(wrap_pyfunction!(check, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(read_curves, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
