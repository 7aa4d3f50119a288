//! # horde-cli
//!
//! The `horde` command line as a library: [`main`] parses the process's
//! arguments and runs a subcommand, so a binary of your own that links your
//! plugin crates gets every subcommand with your types registered:
//!
//! ```no_run
//! use std::process::ExitCode;
//!
//! fn main() -> ExitCode {
//!     // use my_plugin as _;   // name your plugin crate so it is linked
//!     horde_cli::main()
//! }
//! ```
//!
//! (`examples/plugin-template` in the workspace is such a crate, built and
//! run by the tests.) The `horde` binary of this package is exactly that,
//! with no plugin of its own: every plugin crate of the workspace is linked
//! here, through `horde-plugins`.
//!
//! | command | what it does |
//! |---|---|
//! | `horde run CONFIG [--runs N] [--out DIR] [--threads N] [--horde-threads N] [--shard K/N] [--force] [--quiet] [--max-memory SIZE]` | runs an experiment, writing and resuming `DIR/{curves.csv, summary.json, config.toml, manifest.json, meta.json}` (and `weights/`, `checkpoints/` as `[output]` asks) |
//! | `horde merge --out DIR SHARD...` | combines the folders of `--shard` runs into one |
//! | `horde check CONFIG [--threads N] [--horde-threads N] [--max-memory SIZE]` | validates a config, lists its demons and ensembles, prints its planned memory |
//! | `horde rollout --env CONFIG --actions 0,2,1,... [--seed N] [--max-steps N]` | replays an action sequence and prints the trajectory as CSV |
//! | `horde rollout --from DIR --run I --policy NAME [--episode E] [--seed S]` | runs a saved policy for one evaluation episode and prints its trajectory |
//! | `horde evaluate DIR --run I --policy NAME [--episodes N] [--episode E] [--seed S]` | evaluates a saved policy (`[output] weights`) |
//! | `horde bench [--json] [--quick] [--scale] [--max-demons N]` | learner, environment and suite throughput, memory bandwidth, one Horde on 1 and 2 threads with its roofline (`horde-bench`) |
//! | `horde plot DIR... [--policies P,...] [--out FILE]` | learning curves (mean and 95% band over runs) as SVG and PNG; `--diagnostics` the learning diagnostics of one folder |
//! | `horde report DIR... [--out FILE] [--compare A:B,...]` | the report of results folders: every policy, comparisons, figures (the paper's claims for its experiments) |
//! | `horde reproduce [--out DIR] [--quick]` | the paper's whole suite, then its report |
//!
//! Errors are reported on stderr with their context (`error: ...`, the file,
//! the field and what is allowed) and exit code 1.

/// `println!` that ignores a closed stdout (e.g. `horde check … | head`)
/// instead of panicking on the broken pipe.
macro_rules! outln {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

mod bench;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use horde::config::{load_environment, ExperimentConfig, Override};
use horde::experiment::{Experiment, HordeThreads, RunResult};
use horde::memory::{format_bytes, MemoryLimit};
use horde::results::ResultsDir;
use horde::rng::{run_rng, Stream};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

// Name the plugin facade: typetag registrations of an unnamed crate are not
// linked, and its types would vanish from configs ("unknown variant").
use horde_plugins as _;

mod plot_cmd;
mod report_cmd;
mod saved;

#[derive(Debug, Parser)]
#[command(
    name = "horde",
    version,
    about = "Off-policy reward shaping with ensembles: a Horde of demons"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run an experiment config and write its results folder.
    Run {
        /// The experiment config (TOML, or JSON with a .json extension).
        config: PathBuf,
        /// Number of runs (overrides `protocol.runs`; runs 0..N are the
        /// same runs whatever N is).
        #[arg(long)]
        runs: Option<usize>,
        /// Results folder (default: `results/NAME`, NAME the config's name).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Threads in all (runs and Horde threads; default: the number of
        /// cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Threads each Horde updates its demons on: `auto` (default: the
        /// threads left over after one per run in flight, one per 256 demons
        /// at most, so a small Horde stays on one) or a number. Runs in
        /// flight x Horde threads <= --threads. Results do not change.
        #[arg(long, value_name = "auto|N", value_parser = parse_horde_threads)]
        horde_threads: Option<HordeThreads>,
        /// Start afresh, replacing any results in the folder (by default an
        /// existing folder of the same config is resumed: finished runs are
        /// kept and not run again).
        #[arg(long)]
        force: bool,
        /// No progress bar or summary table.
        #[arg(long, short)]
        quiet: bool,
        /// Run only shard K of N (1 <= K <= N): the runs i with i % N == K - 1.
        /// Combine the shard folders with `horde merge`.
        #[arg(long, value_name = "K/N")]
        shard: Option<String>,
        /// Override a field of the config: `--set learner.alpha=0.05`,
        /// `--set protocol.runs=10`, `--set demons[2].scale=30` (repeatable,
        /// applied in order; typed and validated like the file). The
        /// results folder's config copy and hash include them.
        #[arg(long = "set", value_name = "PATH=VALUE")]
        sets: Vec<String>,
        /// Refuse the experiment if its planned memory exceeds this size
        /// (`4GiB`, `512MB`, `1.5G`, bytes); default: the memory the system
        /// reports available.
        #[arg(long, value_name = "SIZE")]
        max_memory: Option<String>,
    },
    /// Merge result folders (shards of one experiment) into one.
    Merge {
        /// The merged results folder (replaced if it exists).
        #[arg(long)]
        out: PathBuf,
        /// The shard folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
    },
    /// Replay an action sequence, or run a saved policy (`--from`), and
    /// print the trajectory as CSV.
    Rollout {
        /// An experiment config (its `[environment]` is used) or an
        /// environment-only config (top-level `type = ...`).
        #[arg(long, required_unless_present = "from", conflicts_with = "from")]
        env: Option<PathBuf>,
        /// Comma-separated action indices, e.g. 0,2,1.
        #[arg(long, value_delimiter = ',', num_args = 1.., required_unless_present = "from", conflicts_with = "from")]
        actions: Vec<usize>,
        /// A results folder with saved weights (`[output] weights`): runs
        /// the saved policy `--policy` of run `--run` for one evaluation
        /// episode, from the evaluation stream the run used there (or from
        /// `--seed`'s), as `horde evaluate` does.
        #[arg(long, requires_all = ["run", "policy"])]
        from: Option<PathBuf>,
        /// With --from: the run whose weights are used.
        #[arg(long)]
        run: Option<usize>,
        /// With --from: the policy (a demon or an ensemble name).
        #[arg(long)]
        policy: Option<String>,
        /// With --from: the weights saved after this learning episode
        /// (default: the last saved).
        #[arg(long)]
        episode: Option<usize>,
        /// Seed of the environment's random stream (that of run 0 of an
        /// experiment with this seed); with --from, the experiment seed of
        /// a fresh evaluation stream instead of the run's own.
        #[arg(long)]
        seed: Option<u64>,
        /// Step limit (reported as truncation); default: the experiment's
        /// `protocol.max_steps` if the file has one, else none.
        #[arg(long)]
        max_steps: Option<usize>,
    },
    /// Benchmarks: learner throughput, environment rates, the Mountain Car suite.
    Bench {
        /// Print JSON records instead of the table.
        #[arg(long)]
        json: bool,
        /// About 0.1 s per measurement (a smoke test of the harness).
        #[arg(long)]
        quick: bool,
        /// Only the scale table: memory bandwidth, one Horde of 16 to
        /// 65 536 demons on 1 and 2 threads, roofline fractions.
        #[arg(long)]
        scale: bool,
        /// Largest Horde of the scale table (65 536 f64 demons hold ~6 GB).
        #[arg(long, default_value_t = 65536)]
        max_demons: usize,
    },
    /// Validate a config, list its demons and ensembles and print its
    /// planned memory.
    Check {
        /// The experiment config.
        config: PathBuf,
        /// Override a field of the config, as for `horde run`.
        #[arg(long = "set", value_name = "PATH=VALUE")]
        sets: Vec<String>,
        /// Threads the memory plan assumes (default: the number of
        /// cores, as `horde run`).
        #[arg(long)]
        threads: Option<usize>,
        /// Threads each Horde updates its demons on: `auto` (default: the
        /// threads left over after one per run in flight, one per 256 demons
        /// at most, so a small Horde stays on one) or a number. Runs in
        /// flight x Horde threads <= --threads. Results do not change.
        #[arg(long, value_name = "auto|N", value_parser = parse_horde_threads)]
        horde_threads: Option<HordeThreads>,
        /// Check the plan against this size instead of the available memory.
        #[arg(long, value_name = "SIZE")]
        max_memory: Option<String>,
    },
    /// Evaluate a saved policy (`[output] weights`) of a results folder.
    Evaluate {
        /// The results folder (its `config.toml` rebuilds the experiment).
        dir: PathBuf,
        /// The run whose weights are used.
        #[arg(long)]
        run: usize,
        /// The policy: a demon's greedy policy or an ensemble, by name.
        #[arg(long)]
        policy: String,
        /// Evaluation episodes (one after the other from the stream).
        #[arg(long, default_value_t = 1)]
        episodes: usize,
        /// The weights saved after this learning episode (default: the last
        /// saved).
        #[arg(long)]
        episode: Option<usize>,
        /// Use a fresh evaluation stream of this experiment seed (that of
        /// the policy in run `--run` of an experiment seeded so) instead of
        /// the run's own stream at the saved episode, which reproduces the
        /// evaluation `curves.csv` recorded there.
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Write the report of results folders: every policy, comparisons,
    /// learning curves (the paper's claims and tables for its experiments).
    Report(report_cmd::ReportArgs),
    /// Plot learning curves (mean and 95% band over runs) of results
    /// folders, as SVG and PNG.
    Plot(plot_cmd::PlotArgs),
    /// Run the paper's whole suite (resumable), then write its report.
    Reproduce {
        /// Results folder of the suite (default `results/paper`, or
        /// `results/paper-quick` with --quick).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Reduced scale (a few runs and episodes), for testing.
        #[arg(long)]
        quick: bool,
        /// Folder of the suite's configs.
        #[arg(long, default_value = "experiments/paper")]
        configs: PathBuf,
        /// Threads in all (default: the number of cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Also run the robustness experiments (the scale sensitivity and
        /// the ablations of `horde_report::paper::ROBUSTNESS`) and report
        /// them. Without it the report still includes every one of them
        /// already in the results folder.
        #[arg(long)]
        robustness: bool,
        /// Threads each Horde updates its demons on: `auto` (default: the
        /// threads left over after one per run in flight, one per 256 demons
        /// at most, so a small Horde stays on one) or a number. Runs in
        /// flight x Horde threads <= --threads. Results do not change.
        #[arg(long, value_name = "auto|N", value_parser = parse_horde_threads)]
        horde_threads: Option<HordeThreads>,
    },
}

/// Runs the `horde` command line on the process's arguments and returns
/// its exit code (success, or failure after printing the error with its
/// context on stderr). Types registered by every crate linked into the
/// calling binary are available to configs.
pub fn main() -> ExitCode {
    run(std::env::args_os())
}

/// [`main`] on explicit arguments (the first is the program name), e.g.
/// `horde_cli::run(["horde", "check", "experiment.toml"])`.
pub fn run<I, T>(args: I) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(e) => {
            // --help and --version print and succeed; usage errors fail.
            let _ = e.print();
            return if e.use_stderr() {
                ExitCode::from(2)
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    let result = match cli.command {
        Command::Run {
            config,
            runs,
            out,
            threads,
            horde_threads,
            force,
            quiet,
            shard,
            sets,
            max_memory,
        } => cmd_run(&RunOptions {
            path: config,
            runs,
            out,
            threads,
            horde_threads,
            force,
            quiet,
            shard,
            sets,
            max_memory,
        }),
        Command::Merge { out, dirs } => cmd_merge(&out, &dirs),
        Command::Rollout {
            env,
            actions,
            from,
            run,
            policy,
            episode,
            seed,
            max_steps,
        } => match (from, env, run, policy) {
            (Some(dir), _, Some(run), Some(policy)) => saved::rollout(
                &dir,
                &saved::Pick {
                    run,
                    policy,
                    episode,
                    seed,
                },
                max_steps,
            ),
            (_, Some(env), _, _) => cmd_rollout(&env, &actions, seed.unwrap_or(0), max_steps),
            _ => Err(anyhow::anyhow!(
                "rollout needs --env CONFIG --actions A,B,... or --from DIR --run I --policy NAME"
            )),
        },
        Command::Check {
            config,
            sets,
            threads,
            horde_threads,
            max_memory,
        } => cmd_check(
            &config,
            &sets,
            (threads, horde_threads),
            max_memory.as_deref(),
        ),
        Command::Evaluate {
            dir,
            run,
            policy,
            episodes,
            episode,
            seed,
        } => saved::evaluate(
            &dir,
            &saved::Pick {
                run,
                policy,
                episode,
                seed,
            },
            episodes,
        ),
        Command::Bench {
            json,
            quick,
            scale,
            max_demons,
        } => bench::run(json, quick, scale, max_demons),
        Command::Report(args) => report_cmd::run(args),
        Command::Plot(args) => plot_cmd::run(args),
        Command::Reproduce {
            out,
            quick,
            configs,
            threads,
            robustness,
            horde_threads,
        } => report_cmd::reproduce(out, quick, &configs, (threads, horde_threads), robustness),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Loads and validates a config with its `--set` overrides; returns the
/// experiment and its effective text (see
/// [`ExperimentConfig::from_str_with_overrides`]).
fn load(path: &Path, sets: &[String]) -> Result<(Experiment, String)> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read the config file {}", path.display()))?;
    let origin = path.display().to_string();
    let overrides = sets
        .iter()
        .map(|s| Override::parse(s))
        .collect::<horde::error::Result<Vec<_>>>()?;
    let json = path.extension().is_some_and(|e| e == "json");
    let (cfg, effective) =
        ExperimentConfig::from_str_with_overrides(&text, &origin, json, &overrides)?;
    Ok((Experiment::from_config(cfg, &origin)?, effective))
}

/// The memory limit: `--max-memory`, else what the system reports
/// available (`None`: unknown, nothing is refused).
fn memory_limit(flag: Option<&str>) -> Result<Option<MemoryLimit>> {
    Ok(match flag {
        Some(v) => Some(MemoryLimit::from_flag(v)?),
        None => MemoryLimit::from_system(),
    })
}

/// Parses `--horde-threads` (`auto` or a number >= 1).
fn parse_horde_threads(s: &str) -> std::result::Result<HordeThreads, String> {
    s.parse::<HordeThreads>().map_err(|e| e.to_string())
}

fn default_threads(threads: Option<usize>) -> usize {
    threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1)
}

fn cmd_check(
    path: &Path,
    sets: &[String],
    (threads, horde_threads): (Option<usize>, Option<HordeThreads>),
    max_memory: Option<&str>,
) -> Result<()> {
    let (mut exp, _) = load(path, sets)?;
    exp.set_horde_threads(horde_threads.unwrap_or_default());
    let cfg = exp.config();
    let limit = memory_limit(max_memory)?;
    let threads = default_threads(threads);
    let runs = cfg.protocol.runs;
    let plan = exp.memory_plan(threads, runs, runs);
    let fits = limit
        .as_ref()
        .map(|l| plan.check(l, &path.display().to_string()));
    if let Some(Err(e)) = fits {
        return Err(e.into());
    }
    outln!("{}: ok", path.display());
    outln!(
        "  memory: about {} on {threads} thread(s): {}{}",
        format_bytes(plan.total),
        plan.breakdown(),
        match &limit {
            Some(l) => format!("; {} allows {}", l.source, format_bytes(l.bytes)),
            None => String::new(),
        }
    );
    outln!(
        "  {} demons, {} ensembles, {} state features x {} actions, {} runs x {} episodes",
        exp.demons().len(),
        exp.ensembles().len(),
        exp.features().num_features(),
        cfg.environment.num_actions(),
        cfg.protocol.runs,
        cfg.protocol.episodes
    );
    let several = exp.learners().len() > 1;
    for (name, spec) in exp.learners() {
        let json = serde_json::to_string(spec).unwrap_or_default();
        outln!("  learner  {name:<16} {json}");
    }
    for d in exp.demons() {
        let of = if several {
            format!(" (learner {})", exp.learners()[d.learner].0)
        } else {
            String::new()
        };
        match d.potential {
            Some(_) => outln!("  demon    {:<16} shaped, scale {}{of}", d.name, d.scale),
            None => outln!("  demon    {:<16} unshaped{of}", d.name),
        }
    }
    for e in exp.ensembles() {
        let names: Vec<&str> = e
            .members
            .iter()
            .map(|&m| exp.demons()[m].name.as_str())
            .collect();
        outln!(
            "  ensemble {:<16} {:?} over [{}]",
            e.name,
            e.rule,
            names.join(", ")
        );
    }
    let cfg = exp.config();
    for p in &cfg.predictions {
        let json = serde_json::to_string(p).unwrap_or_default();
        outln!("  predict  {:<16} {json}", p.name);
    }
    for (name, l) in &cfg.learned_potentials {
        let json = serde_json::to_string(l).unwrap_or_default();
        outln!("  learned  {name:<16} {json}");
    }
    if !cfg.predictions.is_empty() {
        outln!(
            "  predictions recorded at the run's start state and {} more state(s)",
            cfg.prediction_states.len()
        );
    }
    Ok(())
}

/// The options of `horde run`.
#[derive(Debug, Default)]
struct RunOptions {
    path: PathBuf,
    runs: Option<usize>,
    out: Option<PathBuf>,
    threads: Option<usize>,
    horde_threads: Option<HordeThreads>,
    force: bool,
    quiet: bool,
    shard: Option<String>,
    sets: Vec<String>,
    max_memory: Option<String>,
}

fn cmd_run(opts: &RunOptions) -> Result<()> {
    let RunOptions {
        path,
        runs,
        threads,
        force,
        quiet,
        ..
    } = opts;
    let (path, runs, threads, force, quiet) = (path.as_path(), *runs, *threads, *force, *quiet);
    let shard = opts.shard.as_deref().map(parse_shard).transpose()?;
    let (mut exp, text) = load(path, &opts.sets)?;
    exp.set_horde_threads(opts.horde_threads.unwrap_or_default());
    let n_runs = runs.unwrap_or(exp.config().protocol.runs);
    if n_runs == 0 {
        bail!("--runs 0: at least one run is needed");
    }
    let out = opts.out.clone().unwrap_or_else(|| {
        let stem = exp
            .config()
            .name
            .clone()
            .or_else(|| path.file_stem().map(|s| s.to_string_lossy().into_owned()))
            .unwrap_or_else(|| "experiment".into());
        PathBuf::from("results").join(stem)
    });
    let threads = default_threads(threads);
    // Memory is planned before anything large is allocated.
    let in_shard_count = (0..n_runs)
        .filter(|r| shard.is_none_or(|(k, n)| r % n == k - 1))
        .count();
    if let Some(limit) = memory_limit(opts.max_memory.as_deref())? {
        exp.memory_plan(threads, in_shard_count, n_runs)
            .check(&limit, &path.display().to_string())?;
    }
    // the meta.json of the run that filled the folder, kept if there is
    // nothing left to run (its wall time is the run's, not a resume's)
    let previous_meta: Option<serde_json::Value> = if force {
        None
    } else {
        std::fs::read_to_string(out.join("meta.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
    };
    let (mut dir, done) = ResultsDir::open(&out, &text, &exp, force)
        .with_context(|| format!("cannot use the results folder {}", out.display()))?;
    let finished: std::collections::BTreeSet<usize> = done.iter().map(|r| r.run).collect();
    let in_shard = |r: &usize| shard.is_none_or(|(k, n)| r % n == k - 1);
    let run_ids: Vec<usize> = (0..n_runs)
        .filter(in_shard)
        .filter(|r| !finished.contains(r))
        .collect();
    if !finished.is_empty() && !quiet {
        eprintln!(
            "resuming {}: {} run(s) already complete, {} to do",
            out.display(),
            finished.len(),
            run_ids.len()
        );
    }
    if exp.config().output.checkpoint_every.is_some() && !quiet {
        let from: Vec<usize> = run_ids
            .iter()
            .copied()
            .filter(|&r| horde::checkpoint::path(&out, r).exists())
            .collect();
        if !from.is_empty() {
            eprintln!(
                "{} run(s) continue from their checkpoints: {:?}",
                from.len(),
                &from[..from.len().min(10)]
            );
        }
    }
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::new(n_runs as u64);
        b.set_style(
            ProgressStyle::with_template(
                "{spinner} [{elapsed_precise} < {eta_precise}] {bar:40} {pos}/{len} runs {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b
    };
    bar.set_position(finished.len().min(n_runs) as u64);
    let par = exp.parallelism(threads, run_ids.len());
    let start = Instant::now();
    let mut results: Vec<RunResult> = done;
    let mut steps = 0u64;
    let out_dir = out.clone();
    let never = std::sync::atomic::AtomicBool::new(false);
    exp.run_many_with(&run_ids, threads, Some(&out_dir), &never, &mut |r| {
        dir.append(&exp, &r)?;
        // the run is in curves.csv: its checkpoint is of no more use
        horde::checkpoint::remove(&out_dir, r.run)?;
        steps += r.learning_steps;
        for d in &r.divergences {
            bar.suspend(|| {
                eprintln!(
                    "warning: run {}: demon `{}` diverged in episode {} (step {}; weight {}): marked, excluded from its statistics",
                    r.run,
                    exp.demons()[d.demon].name,
                    d.episode,
                    d.step,
                    d.value
                )
            });
        }
        results.push(r);
        bar.inc(1);
        Ok(())
    })
    .with_context(|| format!("running {}", path.display()))?;
    bar.finish_and_clear();
    let wall = start.elapsed().as_secs_f64();
    let demon_updates = steps as f64 * exp.demons().len() as f64;
    let meta = serde_json::json!({
        "horde_version": env!("CARGO_PKG_VERSION"),
        "config": path.display().to_string(),
        "runs": n_runs,
        "runs_resumed": finished.len(),
        "threads": threads,
        "runs_in_flight": par.runs,
        "horde_threads": par.horde_threads,
        "wall_time_s": wall,
        "learning_steps": steps,
        "demon_updates": demon_updates,
        "demon_updates_per_s": demon_updates / wall.max(1e-9),
    });
    let meta = match previous_meta {
        Some(previous) if run_ids.is_empty() && finished.len() >= n_runs => previous,
        _ => meta,
    };
    let summary = dir.finish(&exp, &mut results, &meta)?;
    if !quiet {
        outln!(
            "{} runs in {:.1} s on {} threads{} ({:.2e} demon-updates/s); results in {}",
            run_ids.len(),
            wall,
            threads,
            if par.horde_threads > 1 {
                format!(
                    " ({} run(s) at once x {} Horde threads)",
                    par.runs, par.horde_threads
                )
            } else {
                String::new()
            },
            demon_updates / wall.max(1e-9),
            out.display()
        );
        let label = &summary.measure.label;
        let (mean_head, final_head) = (format!("mean {label} ± sd"), format!("final {label} ± sd"));
        let w = 22
            .max(mean_head.chars().count())
            .max(final_head.chars().count());
        outln!(
            "{:<18} {:>9} {mean_head:>w$} {final_head:>w$}",
            "policy",
            "kind"
        );
        for p in &summary.policies {
            outln!(
                "{:<18} {:>9} {:>m$.1} ± {:<7.1} {:>m$.1} ± {:<7.1}{}",
                p.policy,
                format!("{:?}", p.kind).to_lowercase(),
                p.mean,
                p.std,
                p.final_mean,
                p.final_std,
                if p.diverged_runs > 0 {
                    format!("  ({} diverged run(s) excluded)", p.diverged_runs)
                } else {
                    String::new()
                },
                m = w - 9
            );
        }
    }
    Ok(())
}

/// Parses `K/N` with 1 <= K <= N.
fn parse_shard(s: &str) -> Result<(usize, usize)> {
    let parsed = s.split_once('/').and_then(|(k, n)| {
        Some((
            k.trim().parse::<usize>().ok()?,
            n.trim().parse::<usize>().ok()?,
        ))
    });
    match parsed {
        Some((k, n)) if n >= 1 && (1..=n).contains(&k) => Ok((k, n)),
        _ => bail!("--shard {s}: expected K/N with whole numbers 1 <= K <= N, e.g. --shard 2/8"),
    }
}

fn cmd_merge(out: &Path, dirs: &[PathBuf]) -> Result<()> {
    let first = dirs
        .first()
        .context("horde merge needs at least one results folder")?;
    let (exp, text) = load(&first.join("config.toml"), &[])?;
    let meta = serde_json::json!({
        "horde_version": env!("CARGO_PKG_VERSION"),
        "merged_from": dirs.iter().map(|d| d.display().to_string()).collect::<Vec<_>>(),
    });
    let (summary, ids) = horde::results::merge_dirs(dirs, out, &exp, &text, &meta)
        .with_context(|| format!("merging into {}", out.display()))?;
    let expected = exp.config().protocol.runs;
    let missing: Vec<usize> = (0..expected).filter(|r| !ids.contains(r)).collect();
    outln!(
        "merged {} runs from {} folders into {}",
        ids.len(),
        dirs.len(),
        out.display()
    );
    if !missing.is_empty() {
        eprintln!(
            "warning: {} of the config's {expected} runs are missing (first: {:?}); the summary covers the {} present",
            missing.len(),
            &missing[..missing.len().min(10)],
            summary.runs
        );
    }
    Ok(())
}

fn cmd_rollout(path: &Path, actions: &[usize], seed: u64, max_steps: Option<usize>) -> Result<()> {
    let mut env = load_environment(path)?;
    let max_steps = match max_steps {
        Some(m) => Some(m),
        None => std::fs::read_to_string(path)
            .ok()
            .and_then(|t| t.parse::<horde::config::TomlTable>().ok())
            .and_then(|t| t.get("protocol")?.get("max_steps")?.as_integer())
            .map(|m| m.max(0) as usize),
    };
    let space = env.observation_space();
    let n = env.num_actions();
    for (i, &a) in actions.iter().enumerate() {
        if a >= n {
            bail!(
                "--actions: entry {} is {a}, but {} has actions 0..={} (allowed: {})",
                i + 1,
                path.display(),
                n.saturating_sub(1),
                (0..n).map(|x| x.to_string()).collect::<Vec<_>>().join(", ")
            );
        }
    }
    let mut rng = run_rng(seed, 0, Stream::Environment);
    let mut obs = vec![0.0; space.len()];
    env.reset(&mut rng, &mut obs);
    let mut out = RolloutCsv::new(&space);
    out.start(&obs);
    for (t, &a) in actions.iter().enumerate() {
        let step = t + 1;
        let o = env.step(a, &mut rng, &mut obs)?;
        let truncated = !o.terminated && max_steps.is_some_and(|m| step >= m);
        out.step(step, a, o.reward, o.terminated, truncated, &obs);
        if o.terminated || truncated {
            if step < actions.len() {
                eprintln!(
                    "note: the episode {} at step {step}; the remaining {} action(s) were not applied",
                    if o.terminated { "terminated" } else { "was truncated" },
                    actions.len() - step
                );
            }
            break;
        }
    }
    out.print();
    Ok(())
}

/// The trajectory CSV both forms of `horde rollout` print: a header naming
/// the observation's dimensions, the start row, one row per step.
pub(crate) struct RolloutCsv(String);

impl RolloutCsv {
    pub(crate) fn new(space: &horde::space::ObservationSpace) -> Self {
        let names: Vec<&str> = space.dims().iter().map(|d| d.name.as_str()).collect();
        Self(format!(
            "step,action,reward,terminated,truncated,{}\n",
            names.join(",")
        ))
    }

    fn push_obs(&mut self, obs: &[f64]) {
        use std::fmt::Write as _;
        for (i, v) in obs.iter().enumerate() {
            let sep = if i == 0 { "" } else { "," };
            // writing to a String cannot fail
            let _ = write!(self.0, "{sep}{v}");
        }
        self.0.push('\n');
    }

    /// The start row (no action, reward or end yet).
    pub(crate) fn start(&mut self, obs: &[f64]) {
        self.0.push_str("0,,,false,false,");
        self.push_obs(obs);
    }

    /// The row of step `step` (1-based), its observation after the action.
    pub(crate) fn step(
        &mut self,
        step: usize,
        action: usize,
        reward: f64,
        terminated: bool,
        truncated: bool,
        obs: &[f64],
    ) {
        use std::fmt::Write as _;
        let _ = write!(self.0, "{step},{action},{reward},{terminated},{truncated},");
        self.push_obs(obs);
    }

    /// Writes it all to stdout at once.
    pub(crate) fn print(self) {
        use std::io::Write as _;
        let _ = std::io::stdout().write_all(self.0.as_bytes());
    }
}
