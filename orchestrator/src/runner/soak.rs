//! `orchestrator soak`: a long real-time run watched as it goes. Every status period it reads
//! physics's live status and every process's resident memory and open files, prints a status
//! line, and keeps the samples; at the end it checks the pass/fail limits.

pub use crate::contract::soak::{
    Limits, ProcessSample, ProcessTrend, Sample, SharedMemoryFiles, SoakReport, SOAK_SCHEMA_VERSION,
};

use crate::errln;
use crate::processes::supervise::RunView;
use physics::telemetry::LiveStatus;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;
use swarm_runtime::files::{read_json, write_json, FileError};

/// Resident set size in KiB, from `/proc/<pid>/status`.
pub fn rss_kib(pid: u32) -> Option<u64> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    text.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
}

/// Open file descriptors of `pid`: the fewest of three counts 2 ms apart, so that a file a
/// process holds open for a moment (physics rewrites its liveness and status files every few
/// milliseconds, atomically) does not read as one more that stays open.
pub fn open_files(pid: u32) -> usize {
    let count = || std::fs::read_dir(format!("/proc/{pid}/fd")).map_or(0, |d| d.count());
    let mut fewest = count();
    for _ in 0..2 {
        std::thread::sleep(std::time::Duration::from_millis(2));
        fewest = fewest.min(count());
    }
    fewest
}

/// The iceoryx2 files in `/dev/shm` and under `/tmp/iceoryx2`.
pub fn shared_memory_files() -> Vec<String> {
    let mut files: Vec<String> = std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.flatten()
                .map(|e| format!("/dev/shm/{}", e.file_name().to_string_lossy()))
                .filter(|n| n.contains("iox2_"))
                .collect()
        })
        .unwrap_or_default();
    let mut stack = vec![PathBuf::from("/tmp/iceoryx2")];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
            if e.path().is_dir() {
                stack.push(e.path());
            } else {
                files.push(e.path().display().to_string());
            }
        }
    }
    files.sort();
    files
}

/// Watches a run; call [`SoakMonitor::observe`] from the run's monitor hook.
pub struct SoakMonitor {
    every: Duration,
    next: Duration,
    status_path: PathBuf,
    pub samples: Vec<Sample>,
    quiet: bool,
}

impl SoakMonitor {
    pub fn new(out: &Path, every: Duration, quiet: bool) -> Self {
        SoakMonitor {
            every,
            next: every,
            status_path: out.join(".run").join("status.json"),
            samples: Vec::new(),
            quiet,
        }
    }

    pub fn observe(&mut self, view: &RunView) {
        if !view.running || view.elapsed < self.next {
            return;
        }
        self.next += self.every;
        let status: Option<LiveStatus> = std::fs::read_to_string(&self.status_path)
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok());
        let mut processes = vec![sample_process("physics".into(), view.physics_pid)];
        for &(h, pid) in view.agent_pids {
            processes.push(sample_process(format!("agents-{h}"), pid));
        }
        let sample = Sample {
            t_s: view.elapsed.as_secs_f64(),
            status,
            processes,
            restarts: view.restarts.len(),
            last_rejoin_ms: view.restarts.iter().rev().find_map(|r| r.rejoin_ms()),
            misses: view.misses.cloned(),
        };
        if !self.quiet {
            errln!("{}", status_line(&sample));
        }
        self.samples.push(sample);
    }
}

fn sample_process(process: String, pid: u32) -> ProcessSample {
    ProcessSample {
        process,
        pid,
        rss_kib: rss_kib(pid).unwrap_or(0),
        open_files: open_files(pid),
    }
}

/// `t 10 s | ticks 10000 | misses 3 (runtime 1, platform 2, controller 0) | tick p99 412 us max 2.1 ms | rss physics 9.8 MiB, agents 3.9-4.1 MiB | log10 det B_ff -1.18 (min -1.20)`
pub fn status_line(s: &Sample) -> String {
    let physics = s.processes.iter().find(|p| p.process == "physics");
    let agents: Vec<u64> = s
        .processes
        .iter()
        .filter(|p| p.process != "physics")
        .map(|p| p.rss_kib)
        .collect();
    let mib = |k: u64| k as f64 / 1024.0;
    let rss = format!(
        "rss physics {:.1} MiB, agents {:.1}-{:.1} MiB",
        mib(physics.map_or(0, |p| p.rss_kib)),
        mib(agents.iter().copied().min().unwrap_or(0)),
        mib(agents.iter().copied().max().unwrap_or(0))
    );
    let restarts = match (s.restarts, s.last_rejoin_ms) {
        (0, _) => String::new(),
        (n, Some(ms)) => format!(" | restarts {n}, last rejoin {ms:.1} ms"),
        (n, None) => format!(" | restarts {n}, rejoining"),
    };
    match &s.status {
        Some(st) => format!(
            "t {:>6.0} s | ticks {} | misses {}{} | tick p99 {:.0} us, max {:.2} ms | {rss} | log10 det B_ff {:.2} (min {:.2}){restarts}{}",
            s.t_s,
            st.ticks,
            st.deadline_misses,
            s.misses
                .as_ref()
                .map_or(String::new(), |m| format!(" ({})", m.brief())),
            st.tick_latency_p99_ns as f64 / 1e3,
            st.tick_latency_max_ns as f64 / 1e6,
            st.log10_det_bff,
            st.min_log10_det_bff,
            if st.rigidity_lost { " RIGIDITY LOST" } else { "" }
        ),
        None => format!(
            "t {:>6.0} s | no status from physics yet | {rss}{restarts}",
            s.t_s
        ),
    }
}

/// Memory growth is measured from the first sample (after start-up) to the last.
pub fn trends(samples: &[Sample]) -> Vec<ProcessTrend> {
    let mut by: BTreeMap<String, Vec<&ProcessSample>> = BTreeMap::new();
    for s in samples {
        for p in &s.processes {
            by.entry(p.process.clone()).or_default().push(p);
        }
    }
    by.into_iter()
        .map(|(process, ps)| {
            let first = ps[0];
            let last = ps[ps.len() - 1];
            ProcessTrend {
                process,
                first_rss_kib: first.rss_kib,
                last_rss_kib: last.rss_kib,
                max_rss_kib: ps.iter().map(|p| p.rss_kib).max().unwrap_or(0),
                rss_growth_pct: if first.rss_kib > 0 {
                    100.0 * (last.rss_kib as f64 - first.rss_kib as f64) / first.rss_kib as f64
                } else {
                    0.0
                },
                first_open_files: first.open_files,
                last_open_files: last.open_files,
            }
        })
        .collect()
}

impl SoakReport {
    pub fn write(&self, path: &Path) -> Result<(), FileError> {
        write_json(path, "soak report", self)
    }

    pub fn read(path: &Path) -> Result<SoakReport, FileError> {
        read_json(path, "soak report")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_status_line_splits_the_misses_when_they_are_explained() {
        let split = crate::analysis::misses::MissSplit {
            total: 3,
            runtime: 1,
            platform: 2,
            ..Default::default()
        };
        let sample = Sample {
            t_s: 10.0,
            status: Some(LiveStatus {
                deadline_misses: 3,
                ..LiveStatus::default()
            }),
            processes: Vec::new(),
            restarts: 0,
            last_rejoin_ms: None,
            misses: Some(split),
        };
        let line = status_line(&sample);
        assert!(
            line.contains("misses 3 (runtime 1, platform 2, controller 0)"),
            "{line}"
        );
    }

    #[test]
    fn growth_is_from_the_first_sample_to_the_last() {
        let sample = |t: f64, kib: u64, files: usize| Sample {
            t_s: t,
            status: None,
            processes: vec![ProcessSample {
                process: "physics".into(),
                pid: 1,
                rss_kib: kib,
                open_files: files,
            }],
            restarts: 0,
            last_rejoin_ms: None,
            misses: None,
        };
        let t = trends(&[
            sample(10.0, 1000, 9),
            sample(20.0, 1300, 9),
            sample(30.0, 1100, 10),
        ]);
        assert_eq!(t.len(), 1);
        assert!((t[0].rss_growth_pct - 10.0).abs() < 1e-9);
        assert_eq!(t[0].max_rss_kib, 1300);
        assert_eq!((t[0].first_open_files, t[0].last_open_files), (9, 10));
    }
}
