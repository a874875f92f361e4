//! `timeseries.csv`: one row per recorded tick, columns as in [`physics::TimeSeries`].

use physics::TimeSeries;
use std::io::{self, BufWriter, Write};
use std::path::Path;

pub fn write_csv(series: &TimeSeries, path: &Path) -> io::Result<()> {
    let mut w = BufWriter::new(std::fs::File::create(path)?);
    writeln!(w, "{}", series.columns.join(","))?;
    for row in &series.rows {
        for (k, v) in row.iter().enumerate() {
            if k > 0 {
                w.write_all(b",")?;
            }
            // Shortest text that reads back to the same f64.
            write!(w, "{v}")?;
        }
        w.write_all(b"\n")?;
    }
    w.flush()
}
