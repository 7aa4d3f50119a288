//! Typed errors and the configuration diagnostics collector.
//!
//! Library code never panics on something a user controls: configuration
//! problems are collected in a [`Diagnostics`] (so that *all* problems of a
//! config are reported together, like a compiler does) and turned into a
//! [`HordeError::Invalid`]; run-time problems (an action out of range, a NaN
//! observation) are [`EnvError`] / [`FeatureError`].

use std::fmt;
use std::path::PathBuf;

/// One problem found in a configuration: the field path and what is wrong
/// with it, including the allowed values.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ConfigIssue {
    /// Dotted path of the offending field, e.g. `learner.gamma`.
    pub field: String,
    /// What is wrong and what would be accepted.
    pub message: String,
}

impl fmt::Display for ConfigIssue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "field `{}`: {}", self.field, self.message)
    }
}

/// Collects configuration problems under a field-path prefix.
///
/// Implementations of the framework traits receive a `Diagnostics` already
/// scoped to their own section (e.g. `learner`), so they name fields relative
/// to themselves: `diag.in_range("gamma", self.gamma, 0.0, 1.0)` reports
/// `learner.gamma`.
#[derive(Debug, Default)]
pub struct Diagnostics {
    prefix: Vec<String>,
    issues: Vec<ConfigIssue>,
}

impl Diagnostics {
    /// An empty collector at the root of the config.
    pub fn new() -> Self {
        Self::default()
    }

    /// Runs `f` with `section` appended to the field path.
    pub fn scoped<R>(&mut self, section: &str, f: impl FnOnce(&mut Self) -> R) -> R {
        self.prefix.push(section.to_string());
        let r = f(self);
        self.prefix.pop();
        r
    }

    fn path(&self, field: &str) -> String {
        let mut p: Vec<&str> = self.prefix.iter().map(String::as_str).collect();
        if !field.is_empty() {
            p.push(field);
        }
        // `a.[3]` reads badly: glue index segments to their parent.
        p.join(".").replace(".[", "[")
    }

    /// Records a problem with `field` (relative to the current scope).
    pub fn push(&mut self, field: &str, message: impl Into<String>) {
        let field = self.path(field);
        self.issues.push(ConfigIssue {
            field,
            message: message.into(),
        });
    }

    /// Checks `low <= value <= high` (and finiteness).
    pub fn in_range(&mut self, field: &str, value: f64, low: f64, high: f64) {
        if !(value.is_finite() && value >= low && value <= high) {
            self.push(
                field,
                format!("{value} is outside the allowed range [{low}, {high}]"),
            );
        }
    }

    /// Checks `value > 0` (and finiteness).
    pub fn positive(&mut self, field: &str, value: f64) {
        if !(value.is_finite() && value > 0.0) {
            self.push(
                field,
                format!("{value} is not allowed: must be a finite number > 0"),
            );
        }
    }

    /// Checks that `value` is finite.
    pub fn finite(&mut self, field: &str, value: f64) {
        if !value.is_finite() {
            self.push(field, format!("{value} is not allowed: must be finite"));
        }
    }

    /// Checks `value >= min` for a count.
    pub fn at_least(&mut self, field: &str, value: usize, min: usize) {
        if value < min {
            self.push(field, format!("{value} is not allowed: must be >= {min}"));
        }
    }

    /// Problems collected so far.
    pub fn issues(&self) -> &[ConfigIssue] {
        &self.issues
    }

    /// True when nothing was reported.
    pub fn is_empty(&self) -> bool {
        self.issues.is_empty()
    }

    /// `Ok(())` when empty, otherwise an [`HordeError::Invalid`] naming `source`.
    pub fn into_result(self, source: &str) -> Result<(), HordeError> {
        if self.issues.is_empty() {
            Ok(())
        } else {
            Err(HordeError::Invalid {
                origin: source.to_string(),
                issues: self.issues,
            })
        }
    }
}

/// Formats a list of issues one per line (used by [`HordeError::Invalid`]).
fn list_issues(issues: &[ConfigIssue]) -> String {
    issues
        .iter()
        .map(|i| format!("  - {i}"))
        .collect::<Vec<_>>()
        .join("\n")
}

/// An error of the environment during a step.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum EnvError {
    /// The action index is not one of the environment's actions.
    #[error("action {action} is out of range: this environment has actions 0..{num_actions} (0 to {})", num_actions.saturating_sub(1))]
    ActionOutOfRange {
        /// The offending action.
        action: usize,
        /// How many actions the environment has.
        num_actions: usize,
    },
    /// Any other environment-specific failure.
    #[error("environment error: {0}")]
    Other(String),
}

/// An error of a feature map on one observation.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum FeatureError {
    /// The observation has a NaN (or otherwise non-finite) component.
    #[error("observation component {dim} (`{name}`) is {value}: feature maps need finite inputs")]
    NonFinite {
        /// Dimension index.
        dim: usize,
        /// Dimension name.
        name: String,
        /// The value found.
        value: f64,
    },
    /// The observation lies outside the bounds and the map was configured to reject it.
    #[error("observation component {dim} (`{name}`) = {value} is outside [{low}, {high}] and `out_of_bounds = \"error\"`")]
    OutOfBounds {
        /// Dimension index.
        dim: usize,
        /// Dimension name.
        name: String,
        /// The value found.
        value: f64,
        /// Lower bound.
        low: f64,
        /// Upper bound.
        high: f64,
    },
    /// The observation has the wrong number of components.
    #[error("observation has {got} components, the feature map expects {expected}")]
    WrongLength {
        /// Components received.
        got: usize,
        /// Components expected.
        expected: usize,
    },
}

/// The library's error type.
#[derive(Debug, thiserror::Error)]
pub enum HordeError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A config file could not be parsed (syntax, unknown `type`, misspelt field).
    #[error("{source_name}: {message}")]
    Parse {
        /// File name (or `<string>`).
        source_name: String,
        /// The parser's message, with line and column.
        message: String,
    },
    /// A config parsed but has invalid values; every problem is listed.
    #[error("{origin}: invalid configuration ({} problem{}):\n{}", issues.len(), if issues.len() == 1 { "" } else { "s" }, list_issues(issues))]
    Invalid {
        /// File name (or `<string>`).
        origin: String,
        /// Every problem found.
        issues: Vec<ConfigIssue>,
    },
    /// The environment failed during a step.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// A feature map rejected an observation.
    #[error(transparent)]
    Feature(#[from] FeatureError),
    /// A results folder is inconsistent with the run being asked for.
    #[error("{0}")]
    Results(String),
    /// Another process holds the results folder's lock (it is writing the
    /// folder); two writers would corrupt it.
    #[error("{dir} is in use by {holder}: one process at a time may write a results folder; wait for it to finish (or stop it), or use another results folder")]
    FolderInUse {
        /// The results folder.
        dir: PathBuf,
        /// Who holds the lock: process id, host, command line, start time.
        holder: String,
    },
    /// A results file could not be written (a full disk, say); the folder
    /// keeps every run completed before, and resumes once the cause is fixed.
    #[error("{path}: {what} failed: {source}; the results folder keeps every run completed before this error and resumes from them once the cause is fixed (e.g. free disk space, then run the same command again)")]
    WriteFailed {
        /// The file (or folder) being written.
        path: PathBuf,
        /// What was being done.
        what: String,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The experiment's planned memory (see
    /// [`crate::memory::MemoryPlan`]) exceeds what may be used: refused
    /// before anything large is allocated.
    #[error("{origin}: this experiment needs about {} but {limit_source} allows {}: {breakdown}; use fewer demons or features, fewer --threads, or a higher --max-memory", crate::memory::format_bytes(*needed), crate::memory::format_bytes(*limit))]
    TooMuchMemory {
        /// The config (file name).
        origin: String,
        /// Bytes the plan needs.
        needed: u64,
        /// Bytes allowed.
        limit: u64,
        /// Where the limit comes from (`--max-memory 4GiB`, `/proc/meminfo MemAvailable`).
        limit_source: String,
        /// The plan's terms.
        breakdown: String,
    },
    /// The run was cancelled (Ctrl-C, a caller's flag) before it finished:
    /// see [`crate::experiment::Experiment::run_many_with`].
    #[error("cancelled: the runs completed before were kept, the runs in flight were abandoned")]
    Cancelled,
    /// A demon's weights became non-finite or exceeded `health.weight_bound`
    /// and `health.on_divergence = "stop"`.
    #[error("run {run}: demon `{demon}` diverged in learning episode {episode} (after {step} steps of that episode, {total_steps} in the run): a weight is {value:e}, beyond health.weight_bound = {bound:e}; lower the step sizes or the shaping scale, or set health.on_divergence = \"mark\" to record the demon as diverged and continue")]
    Diverged {
        /// Run index.
        run: usize,
        /// Demon name.
        demon: String,
        /// Learning episode (1-based) in which it was detected.
        episode: usize,
        /// Steps of that episode completed when it was detected.
        step: usize,
        /// Learning steps of the run so far.
        total_steps: u64,
        /// The offending weight.
        value: f64,
        /// The configured bound.
        bound: f64,
    },
    /// A prediction demon's weights became non-finite or exceeded
    /// `health.weight_bound`. A prediction has no policy to mark as
    /// diverged, so this ends the run whatever `health.on_divergence` says
    /// (its `predictions.csv` rows would be silently wrong).
    #[error("run {run}: prediction demon `{prediction}` diverged in learning episode {episode} (after {step} steps of that episode): a weight is {value:e}, beyond health.weight_bound = {bound:e}; lower its learner's step sizes (alpha, beta) or lambda")]
    PredictionDiverged {
        /// Run index.
        run: usize,
        /// Prediction demon name.
        prediction: String,
        /// Learning episode (1-based) in which it was detected.
        episode: usize,
        /// Steps of that episode completed when it was detected.
        step: usize,
        /// The offending weight.
        value: f64,
        /// The configured bound.
        bound: f64,
    },
}

impl HordeError {
    /// Whether this is [`HordeError::TooMuchMemory`].
    pub fn is_memory(&self) -> bool {
        matches!(self, HordeError::TooMuchMemory { .. })
    }
}

/// Shorthand for `Result<T, HordeError>`.
pub type Result<T, E = HordeError> = std::result::Result<T, E>;
