//! `horde-report`: statistics, figures and markdown reports of horde results
//! folders: of any experiment (learning curves, every policy's statistics,
//! pairwise comparisons; `horde plot`, `horde report`), and for the
//! experiments of *Off-Policy Reward Shaping with Ensembles* (Harutyunyan et
//! al. 2015) the paper's claims and tables beside our numbers. From a results
//! folder to a figure and a test: [`analysis`].
//!
//! - [`data`] reads results folders (`curves.csv` once, `config.toml`,
//!   `summary.json`, `meta.json`) into per-policy, per-run series of the
//!   task's measure, with each policy's role (base, shaped, ensemble);
//! - [`stats`]: mean ± sd over runs of the per-run mean (the paper's tables),
//!   Welch's and the paired t-test, confidence intervals (Student-t from
//!   `statrs`);
//! - [`figures`]: learning curves with 95% bands (plotters, SVG and PNG);
//! - [`plot`]: which policies a learning-curve figure shows (`horde plot`);
//! - [`compare`]: pairwise comparisons (difference and its CI, Welch and
//!   paired p-values, Cohen's d, Holm's adjustment);
//! - [`paper`]: the paper's published numbers, the policy names of its
//!   variants and the names of its experiments;
//! - [`build_report`]: the markdown report: the paper's
//!   ([`paper_report`], every claim of the paper as a row: statement, our
//!   numbers, p-value, reproduced or not) for the paper's experiments, the
//!   generic one ([`generic_report`]: every policy, comparisons, learning
//!   curves) for any other results folders.
//!
//! Building the committed report (a few seconds, and it rewrites
//! `results/paper/report.md`, so it is not run as a doctest):
//!
//! ```no_run
//! let dirs = ["results/paper/mountain_car", "results/paper/cartpole"];
//! let sets: Vec<_> = dirs
//!     .iter()
//!     .map(|d| horde_report::data::ResultSet::load(std::path::Path::new(d)))
//!     .collect::<anyhow::Result<_>>()?;
//! let options = horde_report::ReportOptions::default();
//! let report = horde_report::build_report(&sets, std::path::Path::new("results/paper"), &options)?;
//! assert_eq!(report.kind, horde_report::ReportKind::Paper);
//! std::fs::write("results/paper/report.md", &report.markdown)?;
//! # Ok::<(), anyhow::Error>(())
//! ```
//!
//! The statistics it rests on, on two small samples:
//!
//! ```
//! use horde_report::stats::{mean_sd, welch};
//! let a = [-180.0, -175.0, -190.0, -170.0, -185.0];
//! let b = [-340.0, -310.0, -355.0, -300.0, -330.0];
//! let (mean, _sd) = mean_sd(&a);
//! assert_eq!(mean, -180.0);
//! let t = welch(&a, &b);
//! assert!(t.p < 1e-4, "a clearly beats b: p = {}", t.p);
//! ```

pub mod claims;
pub mod compare;
pub mod data;
pub mod diagnostics;
pub mod figures;
pub mod paper;
pub mod plot;
pub mod robustness;
pub mod stats;

mod generic;
mod paper_report;

/// From a results folder to a figure and a test, with the command line, from
/// Rust and with pandas and matplotlib (`docs/analysis.md`; its Rust block is
/// a doctest of this crate).
#[doc = include_str!("../../docs/analysis.md")]
pub mod analysis {}
mod raster;
mod table;

pub use claims::{Claim, Verdict};
pub use compare::Comparison;
pub use generic::generic_report;
pub use paper_report::paper_report;

use data::ResultSet;
use std::path::{Path, PathBuf};

/// Which report [`build_report`] writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReportKind {
    /// The paper's reproduction report ([`paper_report`]): its claims, its
    /// tables beside our numbers, its figures.
    Paper,
    /// The report of any results folders ([`generic_report`]): the
    /// policies' table, pairwise comparisons, learning curves.
    Generic,
}

/// What [`build_report`] does.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReportOptions {
    /// The report to write; `None`: the paper's when every folder is one of
    /// the paper's experiments ([`paper::is_paper_experiment`]), else the
    /// generic one.
    pub kind: Option<ReportKind>,
    /// Comparisons asked for (`A:B` specs, see [`compare::asked`]). Empty:
    /// the generic report makes the default ones ([`compare::defaults`]) and
    /// the paper's report none; given, the paper's report gets a section of
    /// them at its end. The entry `defaults` keeps the default ones of the
    /// generic report beside the asked ones.
    pub compare: Vec<String>,
    /// The generic report's learning-curve figure (see [`plot`]).
    pub plot: plot::PlotOptions,
}

/// A built report.
#[derive(Debug)]
pub struct Report {
    /// Which report it is.
    pub kind: ReportKind,
    /// The markdown text.
    pub markdown: String,
    /// The paper's claims, tested (empty in a generic report).
    pub claims: Vec<Claim>,
    /// The pairwise comparisons of its comparisons table.
    pub comparisons: Vec<Comparison>,
    /// The figure files written (SVG and PNG of each figure).
    pub figures: Vec<PathBuf>,
    /// Notes for the user (e.g. a folder whose measure could not be found).
    pub notes: Vec<String>,
}

/// The report of `sets` (see [`ReportOptions`]), its figures written to
/// `out_dir/figures` (the markdown refers to them relative to `out_dir`).
pub fn build_report(
    sets: &[ResultSet],
    out_dir: &Path,
    opts: &ReportOptions,
) -> anyhow::Result<Report> {
    let kind = opts.kind.unwrap_or_else(|| {
        if !sets.is_empty() && sets.iter().all(|s| paper::is_paper_experiment(&s.name)) {
            ReportKind::Paper
        } else {
            ReportKind::Generic
        }
    });
    match kind {
        ReportKind::Generic => generic_report(sets, out_dir, opts),
        ReportKind::Paper => {
            let mut report = paper_report(sets, out_dir)?;
            if !opts.compare.is_empty() {
                let pairs: Vec<_> = compare::asked(sets, &opts.compare)?
                    .into_iter()
                    .map(|(a, b)| (a, b, compare::Reason::Asked))
                    .collect();
                report.comparisons = compare::compute(sets, &pairs);
                generic::comparisons_section(
                    &mut report.markdown,
                    sets,
                    &report.comparisons,
                    true,
                )?;
            }
            Ok(report)
        }
    }
}

/// A config text at reduced scale: `protocol.runs`, `protocol.episodes` and
/// `protocol.evaluate_every` replaced, `name` suffixed with `_quick` (for
/// `horde reproduce --quick`). Comments are not kept.
pub fn reduced_config(
    text: &str,
    runs: usize,
    episodes: usize,
    evaluate_every: usize,
) -> anyhow::Result<String> {
    let mut t: toml::Table = text.parse()?;
    if let Some(toml::Value::String(name)) = t.get_mut("name") {
        name.push_str("_quick");
    }
    let p = t
        .get_mut("protocol")
        .and_then(|p| p.as_table_mut())
        .ok_or_else(|| anyhow::anyhow!("the config has no [protocol] table"))?;
    p.insert("runs".into(), toml::Value::Integer(runs as i64));
    p.insert("episodes".into(), toml::Value::Integer(episodes as i64));
    p.insert(
        "evaluate_every".into(),
        toml::Value::Integer(evaluate_every as i64),
    );
    Ok(toml::to_string(&t)?)
}
