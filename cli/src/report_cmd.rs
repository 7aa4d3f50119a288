//! `horde report` and `horde reproduce`: the report of results folders (the
//! paper's for its experiments), and the paper's whole suite run then
//! reported.

use anyhow::{bail, Context, Result};
use horde_report::data::ResultSet;
use horde_report::plot::PlotOptions;
use horde_report::{ReportKind, ReportOptions};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// One experiment of the paper's suite: results subfolder, config file in
/// the configs folder, and the reduced scale of `--quick` (runs, episodes,
/// evaluate every).
struct Job {
    folder: &'static str,
    config: &'static str,
    quick: (usize, usize, usize),
}

/// The suite `horde reproduce` runs, in this order (the Mountain Car suite
/// holds both Mountain Car experiments of the paper in one Horde).
const SUITE: [Job; 3] = [
    Job {
        folder: "mountain_car",
        config: "mountain_car.toml",
        quick: (40, 100, 5),
    },
    Job {
        folder: "cartpole",
        config: "cartpole.toml",
        quick: (10, 200, 20),
    },
    Job {
        folder: "mountain_car_tuning",
        config: "mountain_car_tuning.toml",
        quick: (20, 100, 5),
    },
];

/// The arguments of `horde report`.
#[derive(Debug, clap::Args)]
pub struct ReportArgs {
    /// Results folders: any experiment's (a policy table, comparisons and
    /// learning curves), or the paper's (Mountain Car, Cart-Pole, tuning
    /// sweep: its claims and tables).
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// The markdown file (default `report.md`); figures go to `figures/`
    /// beside it.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Pairs to compare, comma-separated `A:B` with policy names or `*`
    /// patterns (`FOLDER/POLICY` for one folder's), e.g. `E1:base,height@*:base`.
    /// Default: every policy against the base learner and each ensemble
    /// against its best member; `defaults` in the list keeps those and adds
    /// the others (`defaults,E1:E2`).
    #[arg(long, value_delimiter = ',', num_args = 1..)]
    pub compare: Vec<String>,
    /// Write the paper's report even if the folders' names are not those of
    /// the paper's experiments.
    #[arg(long, conflicts_with = "generic")]
    pub paper: bool,
    /// Write the generic report even for the paper's experiments.
    #[arg(long)]
    pub generic: bool,
    /// The learning-curve figure's policies (as `horde plot --policies`).
    #[arg(long, value_delimiter = ',', num_args = 1..)]
    pub policies: Vec<String>,
    /// The figure's best K policies and the base learner (as `horde plot --best`).
    #[arg(long, value_name = "K", conflicts_with = "policies")]
    pub best: Option<usize>,
    /// The figure's zoom panel (as `horde plot --zoom`).
    #[arg(long, default_value_t = horde_report::figures::DEFAULT_ZOOM)]
    pub zoom: f64,
}

/// `horde report DIR… [--out FILE] [--compare A:B,…] [--paper | --generic]`.
pub fn run(args: ReportArgs) -> Result<()> {
    let kind = if args.paper {
        Some(ReportKind::Paper)
    } else if args.generic {
        Some(ReportKind::Generic)
    } else {
        None
    };
    let opts = ReportOptions {
        kind,
        compare: args.compare,
        plot: PlotOptions {
            policies: args.policies,
            best: args.best,
            zoom: crate::plot_cmd::zoom_option(args.zoom)?,
            title: None,
        },
    };
    report(&args.dirs, args.out, &opts)
}

/// Reads the results folders, writes the markdown report to `out` (default
/// `report.md`) and its figures to `figures/` beside it, and prints the
/// claims' verdicts (paper) or the comparisons (generic).
pub fn report(dirs: &[PathBuf], out: Option<PathBuf>, opts: &ReportOptions) -> Result<()> {
    if dirs.is_empty() {
        bail!("horde report needs at least one results folder");
    }
    let out = out.unwrap_or_else(|| PathBuf::from("report.md"));
    let sets = crate::plot_cmd::load_sets(dirs)?;
    let out_dir = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&out_dir)
        .with_context(|| format!("cannot create {}", out_dir.display()))?;
    let report = horde_report::build_report(&sets, &out_dir, opts)?;
    std::fs::write(&out, &report.markdown)
        .with_context(|| format!("cannot write {}", out.display()))?;
    for n in &report.notes {
        eprintln!("note: {n}");
    }
    for c in &report.claims {
        let p =
            c.p.map(horde_report::claims::fmt_p)
                .unwrap_or_else(|| "–".into());
        outln!(
            "{:<6} {:<14} p = {:<9} {}",
            c.id,
            format!("{:?}", c.verdict),
            p,
            c.statement
        );
    }
    if report.kind == ReportKind::Generic {
        for c in &report.comparisons {
            outln!(
                "{:<28} {:<28} Holm p = {:<9} {}",
                c.a,
                format!("vs {}", c.b),
                horde_report::claims::fmt_p(c.holm_p),
                c.verdict()
            );
        }
    }
    outln!(
        "{} written to {} ({} figure files in {})",
        match report.kind {
            ReportKind::Paper => "the paper's report",
            ReportKind::Generic => "report",
        },
        out.display(),
        report.figures.len(),
        out_dir.join("figures").display()
    );
    Ok(())
}

/// `horde reproduce [--out DIR] [--quick]`: runs every experiment of the
/// paper's suite with `horde run`'s own code (resumable: a folder's complete
/// runs are kept and not run again), then writes `DIR/report.md`.
pub fn reproduce(
    out: Option<PathBuf>,
    quick: bool,
    configs: &Path,
    (threads, horde_threads): (Option<usize>, Option<horde::experiment::HordeThreads>),
    robustness: bool,
) -> Result<()> {
    let out = out.unwrap_or_else(|| {
        PathBuf::from(if quick {
            "results/paper-quick"
        } else {
            "results/paper"
        })
    });
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let mut dirs = Vec::new();
    let extra: Vec<Job> = if robustness {
        horde_report::paper::ROBUSTNESS
            .iter()
            .map(|&(folder, config)| Job {
                folder,
                config,
                quick: if config.contains("cartpole") {
                    (10, 200, 20)
                } else {
                    (40, 100, 5)
                },
            })
            .collect()
    } else {
        Vec::new()
    };
    for job in SUITE.iter().chain(&extra) {
        let source = configs.join(job.config);
        let path = if quick {
            let text = std::fs::read_to_string(&source)
                .with_context(|| format!("cannot read the config file {}", source.display()))?;
            let (runs, episodes, every) = job.quick;
            let reduced = horde_report::reduced_config(&text, runs, episodes, every)
                .with_context(|| format!("reducing {}", source.display()))?;
            let dir = out.join("configs");
            std::fs::create_dir_all(&dir)?;
            let path = dir.join(job.config);
            std::fs::write(&path, reduced)?;
            path
        } else {
            source
        };
        let folder = out.join(job.folder);
        eprintln!("== {} -> {}", path.display(), folder.display());
        if is_complete(&path, &folder) {
            // Nothing to run: leave the folder as it is (a run would also refuse a
            // folder stored as curves.csv.gz, which the report reads).
            eprintln!("   already complete: every run of this config is in its curves");
            dirs.push(folder);
            continue;
        }
        let start = Instant::now();
        super::cmd_run(&super::RunOptions {
            path: path.clone(),
            out: Some(folder.clone()),
            threads,
            horde_threads,
            ..Default::default()
        })?;
        eprintln!("   {:.0} s", start.elapsed().as_secs_f64());
        dirs.push(folder);
    }
    // the robustness folders already in `out` (from an earlier
    // --robustness, or committed) belong to the report too
    if !robustness {
        for (folder, _) in horde_report::paper::ROBUSTNESS {
            let dir = out.join(folder);
            if dir.join("curves.csv").exists() || dir.join("curves.csv.gz").exists() {
                dirs.push(dir);
            }
        }
    }
    let opts = ReportOptions {
        kind: Some(ReportKind::Paper),
        ..ReportOptions::default()
    };
    report(&dirs, Some(out.join("report.md")), &opts)
}

/// Whether `folder` already holds every run of the config at `path`: the
/// same config text, a summary, and all `protocol.runs` runs complete.
fn is_complete(path: &Path, folder: &Path) -> bool {
    let (Ok(text), Ok(stored)) = (
        std::fs::read_to_string(path),
        std::fs::read_to_string(folder.join("config.toml")),
    ) else {
        return false;
    };
    if text != stored || !folder.join("summary.json").exists() {
        return false;
    }
    match ResultSet::load(folder) {
        Ok(set) => set.complete_runs.len() as i64 >= set.protocol.2 && set.protocol.2 > 0,
        Err(_) => false,
    }
}
