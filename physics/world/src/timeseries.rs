//! The time series (`timeseries.csv`): its columns and rows and their CSV text, and a thinned
//! copy, a bounded number of rows evenly spread over the run, for the plots. The files
//! themselves are written and read by `swarm-recording` (`csv.rs`).

use std::collections::HashMap;
use std::io::{self, Write};

/// Why CSV text is not a time series.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SeriesError {
    #[error("the file is empty")]
    Empty,
    #[error("line {line} has {values} values for {columns} columns")]
    Length {
        line: usize,
        values: usize,
        columns: usize,
    },
    #[error("line {line}: {source}")]
    Number {
        line: usize,
        #[source]
        source: std::num::ParseFloatError,
    },
}

/// The time series: `t, formation_error_mean, bearing_error_mean, log10_det_bff, lambda_min_bff`, then
/// `x_<id>, y_<id>` per agent and `mode_<id>` per follower (0 bearing, 1 rigidity).
#[derive(Clone, Debug, Default)]
pub struct TimeSeries {
    pub columns: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

/// A time series' columns by name, for lookups by the thousand (a column per agent).
pub struct ColumnIndex<'a> {
    by_name: HashMap<&'a str, usize>,
}

impl ColumnIndex<'_> {
    /// The index of the column `name`.
    pub fn get(&self, name: &str) -> Option<usize> {
        self.by_name.get(name).copied()
    }
}

impl TimeSeries {
    /// The index of the column `name`: a search of every column, so a caller that looks up a
    /// column per agent builds [`TimeSeries::index`] once instead.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// Every column's index by name (the first, where a name repeats, as [`TimeSeries::column`]
    /// finds it).
    pub fn index(&self) -> ColumnIndex<'_> {
        let mut by_name = HashMap::with_capacity(self.columns.len());
        for (k, name) in self.columns.iter().enumerate() {
            by_name.entry(name.as_str()).or_insert(k);
        }
        ColumnIndex { by_name }
    }

    /// Reads `timeseries.csv` text back. A last line cut short (a process killed mid-write, a
    /// full disk) is dropped and reported as `true`; a bad line elsewhere is an error naming it.
    pub fn parse_csv(text: &str) -> Result<(TimeSeries, bool), SeriesError> {
        let mut lines = text.lines();
        let columns: Vec<String> = lines
            .next()
            .ok_or(SeriesError::Empty)?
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
                    return Err(SeriesError::Length {
                        line: k + 2,
                        values: row.len(),
                        columns: columns.len(),
                    })
                }
                Err(source) => {
                    return Err(SeriesError::Number {
                        line: k + 2,
                        source,
                    })
                }
            }
        }
        Ok((TimeSeries { columns, rows }, cut))
    }
}

/// Writes time-series rows as CSV lines, each value in the shortest text that reads back to the
/// same `f64` (the header is the columns joined by commas).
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
}

/// One CSV line of `columns` values; `number` names it in the error.
pub fn parse_row(line: &str, columns: usize, number: usize) -> Result<Vec<f64>, SeriesError> {
    let row: Vec<f64> = line
        .split(',')
        .map(str::parse::<f64>)
        .collect::<Result<_, _>>()
        .map_err(|source| SeriesError::Number {
            line: number,
            source,
        })?;
    if row.len() != columns {
        return Err(SeriesError::Length {
            line: number,
            values: row.len(),
            columns,
        });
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
    fn the_index_finds_what_the_search_finds() {
        let names = ["t", "x_1", "y_1", "x_2", "y_1", "mode_2"];
        let series = TimeSeries {
            columns: names.iter().map(|n| n.to_string()).collect(),
            rows: Vec::new(),
        };
        let index = series.index();
        for name in names.iter().chain(&["z_1", "", "x_"]) {
            assert_eq!(index.get(name), series.column(name), "{name:?}");
        }
        assert_eq!(index.get("y_1"), Some(2));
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
}
