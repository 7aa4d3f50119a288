//! `horde report` and `horde reproduce`: the paper's report from results
//! folders, and the whole suite run then reported.

use anyhow::{bail, Context, Result};
use horde_report::data::ResultSet;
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

/// `horde report DIR… [--out FILE]`: reads the results folders, writes the
/// markdown report to `out` (default `report.md`) and its figures to
/// `figures/` beside it, and prints the claims' verdicts.
pub fn report(dirs: &[PathBuf], out: Option<PathBuf>) -> Result<()> {
    if dirs.is_empty() {
        bail!("horde report needs at least one results folder");
    }
    let out = out.unwrap_or_else(|| PathBuf::from("report.md"));
    let sets = dirs
        .iter()
        .map(|d| {
            ResultSet::load(d)
                .with_context(|| format!("reading the results folder {}", d.display()))
        })
        .collect::<Result<Vec<_>>>()?;
    let out_dir = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&out_dir)
        .with_context(|| format!("cannot create {}", out_dir.display()))?;
    let report = horde_report::build_report(&sets, &out_dir)?;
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
    outln!(
        "report written to {} ({} figure files in {})",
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
    threads: Option<usize>,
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
    for job in &SUITE {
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
            // Resuming a finished folder would run nothing but rewrite its meta.json
            // (and the wall time the report quotes): leave it as it is.
            eprintln!("   already complete: every run of this config is in its curves.csv");
            dirs.push(folder);
            continue;
        }
        let start = Instant::now();
        super::cmd_run(
            &path,
            None,
            Some(folder.clone()),
            threads,
            false,
            false,
            None,
        )?;
        eprintln!("   {:.0} s", start.elapsed().as_secs_f64());
        dirs.push(folder);
    }
    report(&dirs, Some(out.join("report.md")))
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
