//! `predictions.csv`: every prediction demon's prediction at every
//! prediction state at every evaluation (`[[predictions]]`), one CSV record
//! each, `run,episode,prediction,state,value` ([`PREDICTIONS_HEADER`]).
//!
//! Written like `curves.csv`: a finished run's records are appended in one
//! write and synced *before* its rows of `curves.csv`, so a run that counts
//! as done there has all its predictions here; on resume, the records of
//! runs that are not done are dropped (and a last record without its line
//! end, a write cut short, never counts).

use super::curves::{csv_io, is_terminated, RecordWriter};
use crate::error::{HordeError, Result};
use crate::experiment::{Experiment, PredictionRow, RunResult};
use std::collections::BTreeMap;
use std::io::{self, Write};
use std::path::Path;

/// The CSV header of `predictions.csv`.
pub const PREDICTIONS_HEADER: &str = "run,episode,prediction,state,value";

const FIELDS: [&str; 5] = ["run", "episode", "prediction", "state", "value"];

/// Appends the prediction records of `result` to `out` (no header).
pub fn write_predictions(
    out: &mut dyn Write,
    experiment: &Experiment,
    result: &RunResult,
) -> io::Result<()> {
    let names = experiment.predictions();
    let mut w = RecordWriter::new(out);
    for r in &result.predictions {
        w.number(result.run)?;
        w.number(r.episode)?;
        w.csv
            .write_field(&names[r.prediction].name)
            .map_err(csv_io)?;
        w.number(r.state)?;
        w.number(r.value)?;
        w.csv.write_record(None::<&[u8]>).map_err(csv_io)?;
    }
    w.finish()
}

/// The number of records a complete run of `experiment` has.
pub fn records_per_run(experiment: &Experiment) -> usize {
    experiment.config().protocol.evaluation_episodes().len()
        * experiment.predictions().len()
        * (1 + experiment.config().prediction_states.len())
}

/// Reads the `predictions.csv` at `path` into records by run, in file
/// order. A last record without its line end is dropped; any other
/// malformed record, or one naming an unknown prediction, is an error
/// naming its line.
pub fn read_predictions(
    path: &Path,
    experiment: &Experiment,
) -> Result<BTreeMap<usize, Vec<PredictionRow>>> {
    let bytes = std::fs::read(path).map_err(|e| HordeError::Io {
        path: path.to_path_buf(),
        source: e,
    })?;
    let origin = path.display().to_string();
    let bad = |line: u64, what: String| HordeError::Parse {
        source_name: origin.clone(),
        message: format!("line {line}: {what}"),
    };
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(bytes.as_slice());
    let mut record = csv::ByteRecord::new();
    let mut out: BTreeMap<usize, Vec<PredictionRow>> = BTreeMap::new();
    let mut header = false;
    let mut last: Option<(usize, Result<(usize, PredictionRow)>)> = None;
    loop {
        match reader.read_byte_record(&mut record) {
            Ok(true) => {}
            Ok(false) => break,
            Err(e) => return Err(bad(reader.position().line(), e.to_string())),
        }
        let (line, start) = record.position().map_or((0, 0), |p| (p.line(), p.byte()));
        if !header {
            if !record.iter().eq(FIELDS.iter().map(|f| f.as_bytes())) {
                return Err(bad(
                    line,
                    format!("expected the header `{PREDICTIONS_HEADER}`"),
                ));
            }
            header = true;
            continue;
        }
        if let Some((_, row)) = last.take() {
            let (run, row) = row?;
            out.entry(run).or_default().push(row);
        }
        let parsed = parse(&record, experiment).map_err(|what| bad(line, what));
        last = Some((usize::try_from(start).unwrap_or(bytes.len()), parsed));
    }
    if let Some((start, row)) = last {
        if is_terminated(&bytes[start.min(bytes.len())..]) {
            let (run, row) = row?;
            out.entry(run).or_default().push(row);
        }
    }
    Ok(out)
}

fn parse(
    f: &csv::ByteRecord,
    experiment: &Experiment,
) -> std::result::Result<(usize, PredictionRow), String> {
    if f.len() != FIELDS.len() {
        return Err(format!(
            "expected {} fields ({PREDICTIONS_HEADER}), found {}",
            FIELDS.len(),
            f.len()
        ));
    }
    let text = |i: usize| {
        std::str::from_utf8(&f[i])
            .map_err(|_| format!("the {} field is not valid UTF-8", FIELDS[i]))
    };
    let whole = |i: usize| {
        let s = text(i)?;
        s.parse::<usize>()
            .map_err(|_| format!("the {} field `{s}` is not a whole number >= 0", FIELDS[i]))
    };
    let name = text(2)?;
    let prediction = experiment
        .predictions()
        .iter()
        .position(|p| p.name == name)
        .ok_or_else(|| format!("unknown prediction `{}`", name.escape_debug()))?;
    let value = {
        let s = text(4)?;
        s.parse::<f64>()
            .map_err(|_| format!("the value field `{s}` is not a number"))?
    };
    Ok((
        whole(0)?,
        PredictionRow {
            episode: whole(1)?,
            prediction,
            state: whole(3)?,
            value,
        },
    ))
}

/// Gives each run of `runs` its records from the `predictions.csv` of
/// `dir` and returns the runs whose records are complete (the others are
/// not done: their curves rows are dropped and they run again). Without
/// predictions in `experiment`, `runs` as they are.
pub(crate) fn attach(
    dir: &Path,
    experiment: &Experiment,
    runs: Vec<RunResult>,
) -> Result<Vec<RunResult>> {
    if experiment.predictions().is_empty() {
        return Ok(runs);
    }
    let path = dir.join("predictions.csv");
    let mut by_run = if path.exists() {
        read_predictions(&path, experiment)?
    } else {
        BTreeMap::new()
    };
    let want = records_per_run(experiment);
    Ok(runs
        .into_iter()
        .filter_map(|mut r| {
            let rows = by_run.remove(&r.run).unwrap_or_default();
            (rows.len() == want).then(|| {
                r.predictions = rows;
                r
            })
        })
        .collect())
}
