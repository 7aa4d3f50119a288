//! `curves.csv`: one CSV record per evaluation, written and read with the
//! [`csv`] crate, so that any policy name (commas, quotes, line breaks,
//! any Unicode) reads back exactly as it was written.
//!
//! A field is quoted only when it must be (it holds a comma, a double quote
//! or a line end; a quote inside is doubled, RFC 4180): plain names and
//! numbers are written bare, so the file of a config with plain names is
//! the simple `run,episode,policy,return,steps,diverged` text it always
//! was. Numbers are Rust's shortest round-trip decimal (`{}`).
//!
//! A record counts only once its line end is written: when the file does
//! not end with a complete record (a write cut by a crash or a full disk),
//! that last record is dropped, never read as a shorter number.

use crate::error::{HordeError, Result};
use crate::experiment::{Evaluation, Experiment, RunResult};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::{self, Write};
use std::path::Path;

/// The CSV header of `curves.csv`.
pub const CURVES_HEADER: &str = "run,episode,policy,return,steps,diverged";

const FIELDS: [&str; 6] = ["run", "episode", "policy", "return", "steps", "diverged"];

/// One row of `curves.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct CurveRow {
    /// Run index.
    pub run: usize,
    /// Learning episodes before the evaluation.
    pub episode: usize,
    /// Policy name.
    pub policy: String,
    /// Return of the evaluation episode.
    pub ret: f64,
    /// Steps of the evaluation episode.
    pub steps: usize,
    /// The policy was (or contained) a demon marked diverged.
    pub diverged: bool,
}

/// A CSV writer of `curves.csv` records over `out`.
pub(super) struct RecordWriter<W: Write> {
    pub(super) csv: csv::Writer<W>,
    num: String,
}

impl<W: Write> RecordWriter<W> {
    pub(super) fn new(out: W) -> Self {
        Self {
            csv: csv::WriterBuilder::new()
                .quote_style(csv::QuoteStyle::Necessary)
                .terminator(csv::Terminator::Any(b'\n'))
                .from_writer(out),
            num: String::new(),
        }
    }

    pub(super) fn number(&mut self, value: impl std::fmt::Display) -> io::Result<()> {
        self.num.clear();
        // writing to a String cannot fail
        let _ = write!(self.num, "{value}");
        self.csv.write_field(&self.num).map_err(csv_io)
    }

    fn record(
        &mut self,
        run: usize,
        episode: usize,
        policy: &str,
        ret: f64,
        steps: usize,
        diverged: bool,
    ) -> io::Result<()> {
        self.number(run)?;
        self.number(episode)?;
        self.csv.write_field(policy).map_err(csv_io)?;
        self.number(ret)?;
        self.number(steps)?;
        self.csv
            .write_field(if diverged { "1" } else { "0" })
            .map_err(csv_io)?;
        self.csv.write_record(None::<&[u8]>).map_err(csv_io)
    }

    pub(super) fn finish(mut self) -> io::Result<()> {
        self.csv.flush()
    }
}

/// The I/O error inside a `csv` error (its kind kept, e.g. a full disk).
pub(super) fn csv_io(e: csv::Error) -> io::Error {
    match e.into_kind() {
        csv::ErrorKind::Io(e) => e,
        other => io::Error::other(format!("{other:?}")),
    }
}

/// Appends the rows of `result` to `out` in `curves.csv` format.
pub fn write_rows(
    out: &mut dyn Write,
    experiment: &Experiment,
    result: &RunResult,
) -> io::Result<()> {
    let names = experiment.policies();
    let mut w = RecordWriter::new(out);
    for e in &result.evaluations {
        w.record(
            result.run,
            e.episode,
            &names[e.policy].0,
            e.ret,
            e.steps,
            e.diverged,
        )?;
    }
    w.finish()
}

/// The header of a run's `diagnostics/run_RRRRR.csv` (`[output]
/// diagnostics`): the run, the evaluation's episode, the demon, the mean
/// `|δ|` of its learning transitions since the previous evaluation (empty
/// when there were none), their number, and `‖θ‖`.
pub const DIAGNOSTICS_HEADER: &str = "run,episode,demon,mean_abs_td_error,td_steps,theta_norm";

/// Writes run `result`'s diagnostics, with [`DIAGNOSTICS_HEADER`].
pub fn write_diagnostics(
    out: &mut dyn Write,
    experiment: &Experiment,
    result: &RunResult,
) -> io::Result<()> {
    writeln!(out, "{DIAGNOSTICS_HEADER}")?;
    let demons = experiment.demons();
    let mut w = RecordWriter::new(out);
    for r in &result.diagnostics {
        w.number(result.run)?;
        w.number(r.episode)?;
        w.csv.write_field(&demons[r.demon].name).map_err(csv_io)?;
        match r.mean_abs_td_error {
            Some(v) => w.number(v)?,
            None => w.csv.write_field("").map_err(csv_io)?,
        }
        w.number(r.td_steps)?;
        w.number(r.theta_norm)?;
        w.csv.write_record(None::<&[u8]>).map_err(csv_io)?;
    }
    w.finish()
}

/// Writes `rows` to `out` in `curves.csv` format (the header not included).
pub fn write_curve_rows<'a>(
    out: &mut dyn Write,
    rows: impl IntoIterator<Item = &'a CurveRow>,
) -> io::Result<()> {
    let mut w = RecordWriter::new(out);
    for r in rows {
        w.record(r.run, r.episode, &r.policy, r.ret, r.steps, r.diverged)?;
    }
    w.finish()
}

/// Reads a `curves.csv` written by [`ResultsDir`](super::ResultsDir).
///
/// A last record without its line end (a write cut by a crash or a full
/// disk) is dropped; any other malformed record is an error naming its
/// line.
pub fn read_curves(path: &Path) -> Result<Vec<CurveRow>> {
    let bytes = std::fs::read(path).map_err(|e| HordeError::Io {
        path: path.to_path_buf(),
        source: e,
    })?;
    parse_curves(&bytes, &path.display().to_string())
}

/// Whether the record that occupies `tail` (the end of the file) was
/// written completely: it ends with a line end that is not inside a quoted
/// field (an even number of quotes; every quote of a quoted field is one of
/// a pair).
pub(super) fn is_terminated(tail: &[u8]) -> bool {
    matches!(tail.last(), Some(b'\n' | b'\r'))
        && tail.iter().filter(|&&b| b == b'"').count() % 2 == 0
}

/// Parses the bytes of a `curves.csv`; `origin` names the source in errors.
/// See [`read_curves`].
pub fn parse_curves(bytes: &[u8], origin: &str) -> Result<Vec<CurveRow>> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(bytes);
    let mut record = csv::ByteRecord::new();
    let mut rows = Vec::new();
    let mut header = false;
    // The last record read, parsed: it is kept (or its error returned) once
    // another record follows it, or at the end if its line end was written.
    let mut last: Option<(usize, Result<CurveRow>)> = None;
    loop {
        match reader.read_byte_record(&mut record) {
            Ok(true) => {}
            Ok(false) => break,
            // reading from memory: only a malformed-input error is possible
            Err(e) => return Err(bad(origin, reader.position().line(), e.to_string())),
        }
        let (line, start) = record.position().map_or((0, 0), |p| (p.line(), p.byte()));
        if !header {
            if !record.iter().eq(FIELDS.iter().map(|f| f.as_bytes())) {
                let raw = record.as_slice();
                return Err(bad(
                    origin,
                    line,
                    format!(
                        "expected the header `{CURVES_HEADER}`, found `{}`",
                        String::from_utf8_lossy(&raw[..raw.len().min(200)])
                    ),
                ));
            }
            header = true;
            continue;
        }
        if let Some((_, row)) = last.take() {
            rows.push(row?);
        }
        let start = usize::try_from(start).unwrap_or(bytes.len());
        last = Some((start, parse_row(&record, line, origin)));
    }
    if !header {
        return Err(bad(
            origin,
            1,
            format!("the file is empty: expected the header `{CURVES_HEADER}`"),
        ));
    }
    if let Some((start, row)) = last {
        if is_terminated(&bytes[start.min(bytes.len())..]) {
            rows.push(row?);
        }
    }
    Ok(rows)
}

fn bad(origin: &str, line: u64, what: String) -> HordeError {
    HordeError::Parse {
        source_name: origin.to_string(),
        message: format!("line {line}: {what}"),
    }
}

/// One data record of `curves.csv` (at `line`) as a row.
fn parse_row(f: &csv::ByteRecord, line: u64, origin: &str) -> Result<CurveRow> {
    let bad = |what: String| bad(origin, line, what);
    if f.len() != FIELDS.len() {
        return Err(bad(format!(
            "expected {} fields ({CURVES_HEADER}), found {}",
            FIELDS.len(),
            f.len()
        )));
    }
    let text = |i: usize| {
        std::str::from_utf8(&f[i])
            .map_err(|_| bad(format!("the {} field is not valid UTF-8", FIELDS[i])))
    };
    let whole = |i: usize| {
        let s = text(i)?;
        s.parse::<usize>().map_err(|_| {
            bad(format!(
                "the {} field `{s}` is not a whole number >= 0",
                FIELDS[i]
            ))
        })
    };
    let ret = {
        let s = text(3)?;
        s.parse::<f64>()
            .map_err(|_| bad(format!("the return field `{s}` is not a number")))?
    };
    Ok(CurveRow {
        run: whole(0)?,
        episode: whole(1)?,
        policy: text(2)?.to_string(),
        ret,
        steps: whole(4)?,
        diverged: match &f[5] {
            b"0" => false,
            b"1" => true,
            other => {
                return Err(bad(format!(
                    "the diverged field must be 0 or 1, found `{}`",
                    String::from_utf8_lossy(other)
                )))
            }
        },
    })
}

/// The runs of `experiment` that are complete in the `curves.csv` at
/// `path` (every scheduled evaluation of every policy present), as results.
/// See [`runs_from_rows`].
pub fn complete_runs(path: &Path, experiment: &Experiment) -> Result<Vec<RunResult>> {
    runs_from_rows(read_curves(path)?, experiment, &path.display().to_string())
}

/// The complete runs of `experiment` among `rows` (every scheduled
/// evaluation of every policy present exactly once), sorted by run, each
/// run's evaluations in the order the experiment produces them (by
/// episode, then policy), whatever the order of the rows.
///
/// The rows of a partly written run are ignored (it is run again); a row
/// naming a policy or an evaluation episode that this experiment does not
/// have, or a second row for the same run, episode and policy, is an error:
/// the file does not hold this experiment's results.
pub fn runs_from_rows(
    rows: Vec<CurveRow>,
    experiment: &Experiment,
    origin: &str,
) -> Result<Vec<RunResult>> {
    let schedule = experiment.config().protocol.evaluation_episodes();
    let policies = experiment.policies().len();
    let per_run = schedule.len() * policies;
    let mut by_run: BTreeMap<usize, Vec<Evaluation>> = BTreeMap::new();
    for row in rows {
        let policy = experiment.policy_index(&row.policy).ok_or_else(|| {
            HordeError::Results(format!(
                "{origin}: policy `{}` is not part of this experiment",
                row.policy.escape_debug()
            ))
        })?;
        if schedule.binary_search(&row.episode).is_err() {
            return Err(HordeError::Results(format!(
                "{origin}: run {} has an evaluation after episode {}, which is not one of this \
                 experiment's evaluation episodes ({})",
                row.run,
                row.episode,
                describe_schedule(&schedule)
            )));
        }
        by_run.entry(row.run).or_default().push(Evaluation {
            episode: row.episode,
            policy,
            ret: row.ret,
            steps: row.steps,
            diverged: row.diverged,
        });
    }
    let mut out = Vec::with_capacity(by_run.len());
    for (run, mut evaluations) in by_run {
        evaluations.sort_by_key(|e| (e.episode, e.policy));
        if let Some(w) = evaluations
            .windows(2)
            .find(|w| (w[0].episode, w[0].policy) == (w[1].episode, w[1].policy))
        {
            return Err(HordeError::Results(format!(
                "{origin}: run {run} has two rows for policy `{}` after episode {}: the file is \
                 corrupt (two writers, or concatenated files?)",
                experiment.policies()[w[0].policy].0.escape_debug(),
                w[0].episode
            )));
        }
        if evaluations.len() == per_run {
            out.push(RunResult {
                run,
                evaluations,
                learning_steps: 0,
                divergences: Vec::new(),
                // in diagnostics/, not curves.csv
                diagnostics: Vec::new(),
                // in predictions.csv (see `predictions::attach`)
                predictions: Vec::new(),
            });
        }
    }
    Ok(out)
}

fn describe_schedule(schedule: &[usize]) -> String {
    match schedule {
        [] => "none".into(),
        [a] => format!("{a}"),
        [a, b] => format!("{a}, {b}"),
        [a, b, .., z] => format!("{a}, {b}, ..., {z}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn policies(text: &str) -> Vec<String> {
        parse_curves(text.as_bytes(), "t.csv")
            .unwrap_or_else(|e| panic!("{e}"))
            .into_iter()
            .map(|r| r.policy)
            .collect()
    }

    #[test]
    fn a_record_counts_once_its_line_end_is_written() {
        let h = CURVES_HEADER;
        assert_eq!(policies(h), Vec::<String>::new());
        assert_eq!(policies(&format!("{h}\n0,5,a,-1,1,0\n0,5,b,-1,1,0")), ["a"]);
        // cut after a line end that is inside a quoted name
        assert_eq!(policies(&format!("{h}\n0,5,a,-1,1,0\n0,5,\"x\ny")), ["a"]);
        assert_eq!(policies(&format!("{h}\n0,5,a,-1,1,0\n0,5,\"x\n")), ["a"]);
        // a quoted name with a line end, complete
        assert_eq!(policies(&format!("{h}\n0,5,\"x\ny\",-1,1,0\n")), ["x\ny"]);
        // Windows line ends and blank lines
        assert_eq!(
            policies(&format!(
                "{h}\r\n0,5,a,-1,1,0\r\n\r\n0,5,\"b,\"\"c\",-1,1,0\r\n"
            )),
            ["a", "b,\"c"]
        );
        // a bad record is an error unless it is the cut last one
        assert!(parse_curves(format!("{h}\n0,5,a\n0,5,b,-1,1,0\n").as_bytes(), "t").is_err());
        assert_eq!(policies(&format!("{h}\n0,5,b,-1,1,0\n0,5,a")), ["b"]);
    }
}
