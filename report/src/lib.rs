//! `horde-report`: statistics, figures and the markdown report of horde
//! results folders, set against *Off-Policy Reward Shaping with Ensembles*
//! (Harutyunyan et al. 2015).
//!
//! - [`data`] reads results folders (`curves.csv`, `config.toml`,
//!   `meta.json`) into per-policy, per-run series;
//! - [`stats`]: mean ± sd over runs of the per-run mean (the paper's tables),
//!   Welch's and the paired t-test, confidence intervals (Student-t from
//!   `statrs`);
//! - [`figures`]: learning curves with 95% bands (plotters, SVG and PNG);
//! - [`paper`]: the paper's published numbers and the policy names of its
//!   variants;
//! - [`build_report`]: the markdown report with every claim of the paper as
//!   a row (statement, our numbers, p-value, reproduced or not).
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
//! let report = horde_report::build_report(&sets, std::path::Path::new("results/paper"))?;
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
pub mod data;
pub mod figures;
pub mod paper;
pub mod stats;

mod markdown;

pub use claims::{Claim, Verdict};
pub use markdown::{build_report, Report};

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
