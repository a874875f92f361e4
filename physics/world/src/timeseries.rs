//! The time series (`timeseries.csv`): its columns and rows and their CSV text; a stream that
//! writes rows to the file as a run goes, so that no run holds its whole series in memory; and
//! a thinned copy, a bounded number of rows evenly spread over the run, for the plots.

use std::fs::File;
use std::io::{self, BufRead, Write};
use std::path::{Path, PathBuf};

/// The time series: `t, formation_error_mean, bearing_error_mean, log10_det_bff, lambda_min_bff`, then
/// `x_<id>, y_<id>` per agent and `mode_<id>` per follower (0 bearing, 1 rigidity).
#[derive(Clone, Debug, Default)]
pub struct TimeSeries {
    pub columns: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl TimeSeries {
    pub fn column(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// Reads `timeseries.csv` text back. A last line cut short (a process killed mid-write, a
    /// full disk) is dropped and reported as `true`; a bad line elsewhere is an error naming it.
    pub fn parse_csv(text: &str) -> Result<(TimeSeries, bool), String> {
        let mut lines = text.lines();
        let columns: Vec<String> = lines
            .next()
            .ok_or("the file is empty")?
            .split(',')
            .map(str::to_string)
            .collect();
        let lines: Vec<&str> = lines.collect();
        let mut rows = Vec::with_capacity(lines.len());
        let mut cut = false;
        for (k, line) in lines.iter().enumerate() {
            let row: Result<Vec<f64>, _> = line.split(',').map(str::parse::<f64>).collect();
            match row {
                Ok(row) if row.len() == columns.len() => rows.push(row),
                _ if k + 1 == lines.len() => cut = true,
                Ok(row) => {
                    return Err(format!(
                        "line {} has {} values for {} columns",
                        k + 2,
                        row.len(),
                        columns.len()
                    ))
                }
                Err(e) => return Err(format!("line {}: {e}", k + 2)),
            }
        }
        Ok((TimeSeries { columns, rows }, cut))
    }
}

/// Writes time-series rows as CSV lines, each value in the shortest text that reads back to the
/// same `f64` (the header is the columns joined by commas: [`CsvStream::create`]).
pub fn write_rows(w: &mut impl Write, rows: &[Vec<f64>]) -> io::Result<()> {
    for row in rows {
        for (k, v) in row.iter().enumerate() {
            if k > 0 {
                w.write_all(b",")?;
            }
            write!(w, "{v}")?;
        }
        w.write_all(b"\n")?;
    }
    Ok(())
}

/// Why the streamed `timeseries.csv` is incomplete.
#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    #[error("cannot create {}", path.display())]
    Create {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    /// The file stops short of the run's end.
    #[error("cannot write {}: the file stops short", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
}

/// `timeseries.csv` written as the run goes: the header at once, then whole rows in chunks.
pub struct CsvStream {
    file: Option<File>,
    error: Option<CsvError>,
    path: PathBuf,
    /// Reused for each chunk of rows.
    chunk: Vec<u8>,
}

impl CsvStream {
    pub fn create(path: PathBuf, columns: &[String]) -> CsvStream {
        let mut s = CsvStream {
            file: None,
            error: None,
            path,
            chunk: Vec::new(),
        };
        match File::create(&s.path) {
            Ok(f) => {
                s.file = Some(f);
                let mut text = columns.join(",").into_bytes();
                text.push(b'\n');
                s.write(&text);
            }
            Err(source) => {
                s.error = Some(CsvError::Create {
                    path: s.path.clone(),
                    source,
                })
            }
        }
        s
    }

    /// Writes whole rows with one `write_all` on an unbuffered file, so a process killed
    /// between chunks leaves only whole rows behind. The first failure is kept; once the file
    /// has a gap, nothing more is written.
    fn write(&mut self, bytes: &[u8]) {
        let Some(f) = self.file.as_mut() else {
            return;
        };
        if let Err(source) = f.write_all(bytes) {
            self.error.get_or_insert(CsvError::Write {
                path: self.path.clone(),
                source,
            });
            self.file = None;
        }
    }

    pub fn append(&mut self, rows: &[Vec<f64>]) {
        let mut chunk = std::mem::take(&mut self.chunk);
        chunk.clear();
        // Writing into memory cannot fail.
        let _ = write_rows(&mut chunk, rows);
        self.write(&chunk);
        self.chunk = chunk;
    }

    /// The first failure, if any.
    pub fn close(self) -> Option<CsvError> {
        self.error
    }
}

/// Rows most plots need of a run: at most `cap`, evenly spread (every `stride`-th row; when
/// full, every other kept row goes and the stride doubles), and always the last one.
#[derive(Clone, Debug)]
pub struct Thinned {
    columns: Vec<String>,
    rows: Vec<Vec<f64>>,
    /// The last row pushed, when it was not kept.
    last: Option<Vec<f64>>,
    stride: u64,
    seen: u64,
    cap: usize,
}

/// Rows kept for the plots: far more than a figure's width in pixels, and at most about
/// [`PLOT_BYTES`] of them (a row of a 10 000-agent swarm is 240 KB), but never fewer than
/// [`MIN_PLOT_ROWS`].
pub const PLOT_ROWS: usize = 20_000;
pub const MIN_PLOT_ROWS: usize = 500;
pub const PLOT_BYTES: usize = 64 << 20;

/// How many rows of `columns` values the plots keep.
pub fn plot_rows(columns: usize) -> usize {
    (PLOT_BYTES / (8 * columns.max(1))).clamp(MIN_PLOT_ROWS, PLOT_ROWS)
}

impl Thinned {
    pub fn new(columns: Vec<String>, cap: usize) -> Thinned {
        Thinned {
            columns,
            rows: Vec::new(),
            last: None,
            stride: 1,
            seen: 0,
            cap: cap.max(2),
        }
    }

    pub fn push(&mut self, row: Vec<f64>) {
        let mut keep = self.seen.is_multiple_of(self.stride);
        if keep && self.rows.len() == self.cap {
            // Keep rows 0, 2, 4, ... of those kept: every (2 * stride)-th of the run.
            let mut k = 0;
            self.rows.retain(|_| {
                k += 1;
                k % 2 == 1
            });
            self.stride *= 2;
            keep = self.seen.is_multiple_of(self.stride);
        }
        self.seen += 1;
        if keep {
            self.rows.push(row);
            self.last = None;
        } else {
            self.last = Some(row);
        }
    }

    /// The kept rows, the run's last row included.
    pub fn into_series(mut self) -> TimeSeries {
        self.rows.extend(self.last);
        TimeSeries {
            columns: self.columns,
            rows: self.rows,
        }
    }

    /// Reads `timeseries.csv` thinned to `cap(columns)` rows, a line at a time (a run's file may
    /// be far larger than memory). A last line cut short is dropped and reported as `true`, as
    /// [`TimeSeries::parse_csv`] does.
    pub fn read_csv(
        path: &Path,
        cap: impl Fn(usize) -> usize,
    ) -> Result<(TimeSeries, bool), String> {
        let file = File::open(path).map_err(|e| format!("cannot open: {e}"))?;
        let mut lines = io::BufReader::new(file).lines();
        let header = lines
            .next()
            .ok_or("the file is empty")?
            .map_err(|e| e.to_string())?;
        let columns: Vec<String> = header.split(',').map(str::to_string).collect();
        let rows = cap(columns.len());
        let mut thinned = Thinned::new(columns, rows);
        let mut pending: Option<String> = None;
        let mut cut = false;
        let mut number = 1;
        for line in lines {
            let line = line.map_err(|e| e.to_string())?;
            if let Some(previous) = pending.replace(line) {
                number += 1;
                thinned.push(parse_row(&previous, thinned.columns.len(), number)?);
            }
        }
        // The last line may be cut short (a run killed mid-write).
        if let Some(last) = pending {
            match parse_row(&last, thinned.columns.len(), number + 1) {
                Ok(row) => thinned.push(row),
                Err(_) => cut = true,
            }
        }
        Ok((thinned.into_series(), cut))
    }
}

fn parse_row(line: &str, columns: usize, number: usize) -> Result<Vec<f64>, String> {
    let row: Vec<f64> = line
        .split(',')
        .map(str::parse::<f64>)
        .collect::<Result<_, _>>()
        .map_err(|e| format!("line {number}: {e}"))?;
    if row.len() != columns {
        return Err(format!(
            "line {number} has {} values for {columns} columns",
            row.len()
        ));
    }
    Ok(row)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(n: u64) -> impl Iterator<Item = Vec<f64>> {
        (0..n).map(|k| vec![k as f64, 2.0 * k as f64])
    }

    #[test]
    fn the_plots_keep_every_row_of_a_small_swarm_and_a_bounded_size_of_a_large_one() {
        assert_eq!(plot_rows(5 + 16 + 6), PLOT_ROWS);
        let wide = 5 + 2 * 1024 + 1022;
        assert!(plot_rows(wide) * wide * 8 <= PLOT_BYTES);
        assert_eq!(plot_rows(5 + 2 * 10_000 + 9_998), MIN_PLOT_ROWS);
    }

    #[test]
    fn thinning_keeps_evenly_spread_rows_and_the_last() {
        let mut t = Thinned::new(vec!["t".into(), "x".into()], 8);
        rows(5).for_each(|r| t.push(r));
        let few = t.clone().into_series();
        assert_eq!(few.rows.len(), 5, "under the cap, every row");
        rows(100).skip(5).for_each(|r| t.push(r));
        let s = t.into_series();
        let ts: Vec<f64> = s.rows.iter().map(|r| r[0]).collect();
        // 100 rows into 8: every 16th (0, 16, ..., 96), then the last.
        assert_eq!(ts, vec![0.0, 16.0, 32.0, 48.0, 64.0, 80.0, 96.0, 99.0]);
    }

    #[test]
    fn a_streamed_file_reads_back_whole_or_thinned() {
        let dir = std::env::temp_dir().join(format!("timeseries-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("timeseries.csv");
        let columns = vec!["t".to_string(), "x".to_string()];
        let mut stream = CsvStream::create(path.clone(), &columns);
        let all: Vec<Vec<f64>> = rows(1000).collect();
        stream.append(&all[..400]);
        stream.append(&all[400..]);
        assert!(stream.close().is_none());
        let text = std::fs::read_to_string(&path).unwrap();
        let (whole, cut) = TimeSeries::parse_csv(&text).unwrap();
        assert!(!cut);
        assert_eq!(whole.rows, all);
        let (thin, cut) = Thinned::read_csv(&path, |_| 100).unwrap();
        assert!(!cut);
        assert!(thin.rows.len() <= 101);
        assert_eq!(thin.rows.first(), all.first());
        assert_eq!(thin.rows.last(), all.last());
        // Cut mid-line, as a killed run leaves it: "999,1998\n" down to "999".
        std::fs::write(&path, &text[..text.len() - 6]).unwrap();
        let (thin, cut) = Thinned::read_csv(&path, |_| 100).unwrap();
        assert!(cut);
        assert_eq!(thin.rows.last(), Some(&all[998]));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
