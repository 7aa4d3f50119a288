//! `horde bench [--json] [--quick]`: the performance table, measured on
//! this machine by the workloads of `horde-bench`:
//!
//! - demon-updates per second of TDC and Greedy-GQ(λ) — batched f64,
//!   per-demon reference, batched f32 — at 1 to 4096 demons on the paper's
//!   Mountain Car features and 1 to 256 on the Cart-Pole features,
//!   replaying uniform-random behaviour on the real environment plugins;
//! - bytes of learner state per demon;
//! - environment steps per second of every environment plugin, and
//!   tile-coder evaluations per second;
//! - whole-Horde steps of one learner group against several (4 groups × 31
//!   demons against one group of 124, and the same with the learning
//!   diagnostics on), as demon-updates per second;
//! - runs per second of the paper's full Mountain Car suite on every core,
//!   with the projected wall time of its 1000 runs;
//! - the scale table (`horde_bench::scale`; alone with `scale`): STREAM-like
//!   memory bandwidth (copy, triad; L2, L3, DRAM; 1 and every thread), and
//!   one Horde of 16 to `max_demons` GQ(λ) demons in f64 and f32 on 1 and
//!   every thread, each with its fraction of the roofline.
//!
//! The table goes to stdout; with `json` a JSON array of records
//! `{"what", "learner", "features", "demons", "threads", "per_second",
//! "unit"}` (and `"roofline"` for the scale table's Horde rows) instead.
//! `quick` shortens every measurement (for CI smoke runs).

use anyhow::{Context, Result};
use horde_bench::{
    cart_pole_learner_table, environment_table, format_table, group_table,
    mountain_car_learner_table, scale::scale_table, suite,
};
use std::time::Duration;

/// Runs the benchmarks and prints them (see the module documentation).
pub fn run(json: bool, quick: bool, scale: bool, max_demons: usize) -> Result<()> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    if scale {
        eprintln!("horde bench: the scale table ...");
        let records = scale_table(quick, threads, max_demons).context("the scale table")?;
        return print(json, &records);
    }
    eprintln!(
        "horde bench: learner tables ({} per measurement) ...",
        if quick { "~0.1 s" } else { "~0.6 s" }
    );
    let mut records =
        mountain_car_learner_table(quick).context("the Mountain Car learner table")?;
    records.extend(cart_pole_learner_table(quick).context("the Cart-Pole learner table")?);
    let budget = Duration::from_millis(if quick { 100 } else { 1000 });
    records.extend(environment_table(budget).context("the environment table")?);
    eprintln!("horde bench: learner groups ...");
    records.extend(group_table(quick).context("the learner-group table")?);
    eprintln!("horde bench: Mountain Car suite ...");
    records.extend(suite(quick, threads).context("the Mountain Car suite")?);
    eprintln!("horde bench: the scale table ...");
    records.extend(scale_table(quick, threads, max_demons).context("the scale table")?);
    print(json, &records)
}

fn print(json: bool, records: &[horde_bench::BenchRecord]) -> Result<()> {
    if json {
        outln!("{}", serde_json::to_string_pretty(records)?);
    } else {
        outln!("{}", format_table(records));
    }
    Ok(())
}
