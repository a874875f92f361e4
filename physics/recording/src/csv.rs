//! `timeseries.csv` on disk: written as a run goes (so no run holds its whole series in
//! memory), and read back thinned for the plots.

use std::fs::File;
use std::io::{self, BufRead, Write};
use std::path::{Path, PathBuf};
use swarm_world::timeseries::{parse_row, write_rows, SeriesError, Thinned, TimeSeries};

/// Why a `timeseries.csv` could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadCsvError {
    #[error("cannot read the file")]
    Io(#[from] io::Error),
    #[error(transparent)]
    Series(#[from] SeriesError),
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

/// Reads `timeseries.csv` thinned to `cap(columns)` rows, a line at a time (a run's file may
/// be far larger than memory). A last line cut short is dropped and reported as `true`, as
/// [`TimeSeries::parse_csv`] does.
pub fn read_thinned(
    path: &Path,
    cap: impl Fn(usize) -> usize,
) -> Result<(TimeSeries, bool), ReadCsvError> {
    let file = File::open(path)?;
    let mut lines = io::BufReader::new(file).lines();
    let header = lines.next().ok_or(SeriesError::Empty)??;
    let names: Vec<String> = header.split(',').map(str::to_string).collect();
    let columns = names.len();
    let mut thinned = Thinned::new(names, cap(columns));
    let mut pending: Option<String> = None;
    let mut cut = false;
    let mut number = 1;
    for line in lines {
        let line = line?;
        if let Some(previous) = pending.replace(line) {
            number += 1;
            thinned.push(parse_row(&previous, columns, number)?);
        }
    }
    // The last line may be cut short (a run killed mid-write).
    if let Some(last) = pending {
        match parse_row(&last, columns, number + 1) {
            Ok(row) => thinned.push(row),
            Err(_) => cut = true,
        }
    }
    Ok((thinned.into_series(), cut))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(n: u64) -> impl Iterator<Item = Vec<f64>> {
        (0..n).map(|k| vec![k as f64, 2.0 * k as f64])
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
        let (thin, cut) = read_thinned(&path, |_| 100).unwrap();
        assert!(!cut);
        assert!(thin.rows.len() <= 101);
        assert_eq!(thin.rows.first(), all.first());
        assert_eq!(thin.rows.last(), all.last());
        // Cut mid-line, as a killed run leaves it: "999,1998\n" down to "999".
        std::fs::write(&path, &text[..text.len() - 6]).unwrap();
        let (thin, cut) = read_thinned(&path, |_| 100).unwrap();
        assert!(cut);
        assert_eq!(thin.rows.last(), Some(&all[998]));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
