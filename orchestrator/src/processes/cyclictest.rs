//! `bench --cyclictest`: Debian's `cyclictest` (rt-tests), the reference measurement of a
//! machine's timer latency, run on the run's cores at the run's interval and priority before
//! the benchmark, its figures parsed from its own histogram output and reported beside ours.
//! `--laptop` keeps it from holding `/dev/cpu_dma_latency` at 0 while it runs, a setting our
//! runs do not make: the two then measure the same machine.

pub use crate::contract::cyclictest::{CyclictestCore, CyclictestReport};

use std::process::Command;

/// Latencies above this (us) are counted as overflows, not binned.
const HISTOGRAM_MAX_US: u64 = 100_000;

/// Whether `cyclictest` can be started here.
pub fn available() -> bool {
    Command::new("cyclictest")
        .arg("--help")
        .output()
        .is_ok_and(|o| !o.stdout.is_empty() || !o.stderr.is_empty())
}

/// Runs cyclictest for `duration_s` on `cores`, one thread each, every `interval_us`, at
/// SCHED_FIFO `priority` (SCHED_OTHER without one), and parses its histogram.
/// Why cyclictest gave no figures.
#[derive(Debug, thiserror::Error)]
pub enum CyclictestError {
    #[error("no core to run cyclictest on")]
    NoCore,
    #[error("cannot run `{command}`")]
    Start {
        command: String,
        #[source]
        source: std::io::Error,
    },
    #[error("`{command}` failed ({status}): {stderr}")]
    Failed {
        command: String,
        status: std::process::ExitStatus,
        stderr: String,
    },
    #[error("cannot read the output of `{command}`")]
    Output {
        command: String,
        #[source]
        source: ParseError,
    },
}

/// cyclictest's output is not what `-h` writes.
#[derive(Debug, thiserror::Error)]
pub enum ParseError {
    #[error("{0:?} is no number")]
    Number(String),
    #[error("a histogram line has {counts} counts for {threads} threads: {line:?}")]
    Counts {
        counts: usize,
        threads: usize,
        line: String,
    },
    #[error("no `# Max Latencies` and `# Histogram Overflows` for {0} threads")]
    Summary(usize),
}

pub fn run(
    cores: &[usize],
    interval_us: u64,
    priority: Option<i32>,
    duration_s: u64,
    deadline_us: u64,
) -> Result<CyclictestReport, CyclictestError> {
    if cores.is_empty() {
        return Err(CyclictestError::NoCore);
    }
    let affinity = cores
        .iter()
        .map(usize::to_string)
        .collect::<Vec<_>>()
        .join(",");
    let mut args: Vec<String> = vec![
        "-q".into(),
        "--laptop".into(),
        "-a".into(),
        affinity,
        "-t".into(),
        cores.len().to_string(),
        "-i".into(),
        interval_us.max(1).to_string(),
        "-D".into(),
        format!("{}s", duration_s.max(1)),
        "-h".into(),
        HISTOGRAM_MAX_US.to_string(),
    ];
    match priority {
        Some(p) => args.extend(["-p".into(), p.to_string()]),
        None => args.extend(["--policy=other".into(), "-p".into(), "0".into()]),
    }
    let command = format!("cyclictest {}", args.join(" "));
    let output = Command::new("cyclictest")
        .args(&args)
        .output()
        .map_err(|source| CyclictestError::Start {
            command: command.clone(),
            source,
        })?;
    if !output.status.success() {
        return Err(CyclictestError::Failed {
            command,
            status: output.status,
            stderr: String::from_utf8_lossy(&output.stderr).trim().to_string(),
        });
    }
    let text = String::from_utf8_lossy(&output.stdout);
    let mut report =
        parse(&text, cores, deadline_us).map_err(|source| CyclictestError::Output {
            command: command.clone(),
            source,
        })?;
    report.command = command;
    Ok(report)
}

/// Reads cyclictest's `-h` output: a line per microsecond (`latency count count ...`, one count
/// per thread), then `# Max Latencies:` and `# Histogram Overflows:` with a value per thread.
pub fn parse(
    text: &str,
    cores: &[usize],
    deadline_us: u64,
) -> Result<CyclictestReport, ParseError> {
    let threads = cores.len();
    let mut bins: Vec<Vec<(u64, u64)>> = vec![Vec::new(); threads];
    let mut max = None;
    let mut overflows = None;
    let numbers = |rest: &str| -> Result<Vec<u64>, ParseError> {
        rest.split_whitespace()
            .map(|v| v.parse::<u64>().map_err(|_| ParseError::Number(v.into())))
            .collect()
    };
    for line in text.lines() {
        if let Some(rest) = line.strip_prefix("# Max Latencies:") {
            max = Some(numbers(rest)?);
        } else if let Some(rest) = line.strip_prefix("# Histogram Overflows:") {
            overflows = Some(numbers(rest)?);
        } else if !line.starts_with('#') && !line.trim().is_empty() {
            let values = numbers(line)?;
            let Some((&latency, counts)) = values.split_first() else {
                continue;
            };
            if counts.len() != threads {
                return Err(ParseError::Counts {
                    counts: counts.len(),
                    threads,
                    line: line.to_string(),
                });
            }
            for (t, &c) in counts.iter().enumerate() {
                if c > 0 {
                    bins[t].push((latency, c));
                }
            }
        }
    }
    let Some((max, overflows)) = max
        .zip(overflows)
        .filter(|(m, o)| m.len() == threads && o.len() == threads)
    else {
        return Err(ParseError::Summary(threads));
    };
    let mut late = 0;
    let mut all = 0;
    let cores: Vec<CyclictestCore> = (0..threads)
        .map(|t| {
            let count: u64 = bins[t].iter().map(|b| b.1).sum();
            let total = count + overflows[t];
            // The value below which a share `q` of all wake-ups lie, overflows counted at the
            // top (above the histogram, reported as the maximum).
            let at = |q: f64| {
                let rank = (q * total as f64).ceil() as u64;
                let mut seen = 0;
                for &(latency, c) in &bins[t] {
                    seen += c;
                    if seen >= rank {
                        return latency;
                    }
                }
                max[t]
            };
            let later = bins[t]
                .iter()
                .filter(|b| b.0 > deadline_us)
                .map(|b| b.1)
                .sum::<u64>()
                + overflows[t];
            late += later;
            all += total;
            CyclictestCore {
                core: cores[t],
                count,
                overflows: overflows[t],
                p50_us: at(0.5),
                p99_us: at(0.99),
                p99_9_us: at(0.999),
                max_us: max[t],
                later_than_deadline: later,
            }
        })
        .collect();
    Ok(CyclictestReport {
        command: String::new(),
        deadline_us,
        cores,
        late_fraction: if all == 0 {
            0.0
        } else {
            late as f64 / all as f64
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shape of `cyclictest -q -h` output with two threads (trimmed).
    const OUTPUT: &str = "# /dev/cpu_dma_latency set to 0us
# Histogram
000040 000050 000010
000041 000040 000080
000600 000009 000000
000700 000000 000009
# Total: 000000099 000000099
# Min Latencies: 00040 00040
# Avg Latencies: 00050 00050
# Max Latencies: 00600 00700
# Histogram Overflows: 00001 00000
# Histogram Overflow at cycle number:
# Thread 0: 00012
# Thread 1:
";

    #[test]
    fn its_histogram_gives_percentiles_and_the_share_later_than_the_deadline() {
        let r = parse(OUTPUT, &[0, 1], 500).unwrap();
        let (a, b) = (&r.cores[0], &r.cores[1]);
        assert_eq!((a.core, a.count, a.overflows), (0, 99, 1));
        assert_eq!((a.p50_us, a.p99_us, a.max_us), (40, 600, 600));
        assert_eq!(
            a.later_than_deadline,
            9 + 1,
            "the 600 us bin and the overflow"
        );
        assert_eq!((b.p50_us, b.p99_us, b.max_us), (41, 700, 700));
        assert_eq!(b.later_than_deadline, 9);
        assert!((r.late_fraction - 19.0 / 199.0).abs() < 1e-12);
    }

    #[test]
    fn output_of_another_shape_is_refused_with_what_is_missing() {
        let e = parse("# Histogram\n000040 000050\n", &[0, 1], 500).unwrap_err();
        assert!(format!("{e:#}").contains("1 counts for 2 threads"), "{e:#}");
        let e = parse("# Histogram\n", &[0], 500).unwrap_err();
        assert!(format!("{e:#}").contains("Max Latencies"), "{e:#}");
    }
}
