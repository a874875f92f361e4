//! `orchestrator run`: the swarm over processes, with its report and latency figures.

use crate::cli::{AgentsPerProcess, ProcessArgs, RunArgs};
use anyhow::{anyhow, bail, Result};
use orchestrator::analysis::latency::PERCENTILES;
use orchestrator::contract::report;
use orchestrator::contract::restart::auto_hang_after;
use orchestrator::processes::remote::RemoteRun;
use orchestrator::processes::supervise::{FailureKind, RestartPolicy};
use orchestrator::runner::limits::{violations, Limits};
use orchestrator::runner::{run_swarm, Pinning, RunOptions, RunOutcome};
use orchestrator::units::{parse_duration_flag, seconds};
use orchestrator::{errln, out, outln};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

/// Exit code of a run stopped by Ctrl-C (128 + SIGINT), after its report was written.
const EXIT_INTERRUPTED: u8 = 130;
/// Longer than an hour to connect is a typo: processes on one host connect in milliseconds.
const MAX_CONNECT_TIMEOUT_S: u64 = 3600;
/// The restart backoff caps at 2 s anyway.
const MAX_BACKOFF_MS: u64 = 2000;

impl ProcessArgs {
    /// `run` and `soak`: a relay only shapes remote agents launched here.
    pub fn check_link_flags(&self) -> Result<()> {
        if self.link_shape.is_some() && !self.launch_remote {
            bail!("--link-shape shapes the link of remote agents started here: it needs --launch-remote (and --remote-agents)");
        }
        Ok(())
    }

    /// The run's options for a scenario ticking every `period_ns`.
    pub fn options(&self, period_ns: u64) -> Result<RunOptions> {
        let connect_timeout = seconds("--connect-timeout-s", self.connect_timeout_s)
            .ok()
            .filter(|d| d.as_secs() <= MAX_CONNECT_TIMEOUT_S)
            .ok_or_else(|| {
                anyhow!(
                    "--connect-timeout-s is {:?}: it must be a positive number of seconds, at most {MAX_CONNECT_TIMEOUT_S}",
                    self.connect_timeout_s
                )
            })?;
        let hang_after = match self.hang_after.as_str() {
            "auto" => auto_hang_after(period_ns, self.safe_stop_after),
            text => parse_duration_flag("--hang-after", text)?,
        };
        if self.restart_backoff_ms > MAX_BACKOFF_MS {
            bail!(
                "--restart-backoff-ms is {}: it must be at most {MAX_BACKOFF_MS} ms",
                self.restart_backoff_ms
            );
        }
        let pinning = if self.no_pin {
            Pinning::None
        } else {
            let default = Pinning::default_plan();
            let Pinning::Cores { physics, agents } = default else {
                unreachable!("the default plan pins")
            };
            Pinning::Cores {
                physics: self.physics_core.unwrap_or(physics),
                agents: self.agent_cores.clone().unwrap_or(agents),
            }
        };
        let live = self.live.options()?;
        if let Some(l) = &live {
            outln!("{}", super::live_line(l, l.address.port()));
        }
        Ok(RunOptions {
            agents_per_process: match self.agents_per_process {
                AgentsPerProcess::Auto => None,
                AgentsPerProcess::Count(n) => Some(n as usize),
            },
            deadline_us: self.deadline_us,
            spin_us: self.spin_us,
            safe_stop_after: self.safe_stop_after,
            connect_timeout,
            restart: RestartPolicy {
                mode: self.restart,
                max_restarts: self.max_restarts,
                restart_window: seconds("--restart-window-s", self.restart_window_s)
                    .map_err(|e| anyhow!("{e}"))?,
                backoff: Duration::from_millis(self.restart_backoff_ms),
                hang_after,
            },
            pinning,
            fifo_priority: self.fifo_priority,
            lock_memory: self.lock_memory,
            record: self.record,
            live,
            remote: self.remote_agents.as_ref().map(|agents| RemoteRun {
                agents: agents.clone(),
                link: self.link.clone(),
                launch_here: self.launch_remote,
                shape: self.link_shape,
                keys: self.link_keys_source(),
            }),
            ..RunOptions::default()
        })
    }
}

pub fn run(args: &RunArgs) -> Result<ExitCode> {
    let (scenario, text) = super::load_with_text(args.scenario.as_deref(), args.process.actuation)?;
    super::require_safety_table(args.limits.require_safe, &scenario)?;
    let limits = super::limits(&args.limits, args.process.require_margin, None)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(format!("{}-run", scenario.name)));
    args.process.check_link_flags()?;
    let mut opts = args.process.options(scenario.period_ns())?;
    opts.mode = args.mode;
    opts.null_controller = args.null_controller;
    opts.agent_binary = args.agent_binary.clone();
    opts.plots = !args.no_plots;
    let outcome = run_swarm(&text, &scenario, &out, &opts)?;
    if !args.quiet {
        out!(
            "{}",
            report::summary_table(&scenario, &outcome.summary, outcome.supervision.wall_time_s)
        );
        out!("{}", runtime_table(&outcome));
        outln!(
            "  wrote {} in {}",
            outcome
                .files
                .iter()
                .filter(|f| !f.starts_with("hgrm/"))
                .cloned()
                .collect::<Vec<_>>()
                .join(", ")
                + ", hgrm/*.hgrm",
            out.display()
        );
    }
    verdict(&limits, &outcome)
}

/// What the run's exit code says: faults and limits first, then Ctrl-C.
fn verdict(limits: &Limits, outcome: &RunOutcome) -> Result<ExitCode> {
    super::margin_warning(&outcome.report);
    let failures = violations(limits, outcome, None);
    if let [only] = failures.as_slice() {
        bail!("{only}");
    }
    if !failures.is_empty() {
        for f in &failures {
            errln!("FAILED: {f}");
        }
        bail!("the run failed {} check(s)", failures.len());
    }
    if outcome.supervision.interrupted {
        errln!(
            "stopped by request after {} ticks; the report covers them",
            outcome.result.counts.ticks
        );
        return Ok(ExitCode::from(EXIT_INTERRUPTED));
    }
    Ok(ExitCode::SUCCESS)
}

/// The headline (misses caused by the runtime), the split, and the share of ticks with a miss
/// beside the floor's share of late wake-ups.
fn misses_lines(o: &RunOutcome) -> Option<String> {
    let rt = o.report.runtime.as_ref()?;
    let ticks = rt.ticks;
    let m = &rt.misses;
    let agent_ticks = ticks.saturating_mul(rt.agents.len() as u64);
    // Without physics's counts (it was killed before writing them) there is no share to give.
    let of = match agent_ticks {
        0 => "of agent-ticks physics did not live to count".to_string(),
        n => format!(
            "of {n} agent-ticks ({:.4} %)",
            100.0 * m.runtime as f64 / n as f64
        ),
    };
    let mut s = format!(
        "  misses caused by the runtime: {} {of}; all {} misses: {} (misses.csv)",
        m.runtime,
        m.total,
        m.brief()
    );
    let with_misses = rt.loop_counts.ticks_with_misses;
    let share = 100.0 * with_misses as f64 / ticks.max(1) as f64;
    s += &format!("\n  ticks with a miss: {with_misses} ({share:.5} %)");
    if let Some(f) = orchestrator::analysis::latency::floor_report(&o.result, &o.latency) {
        if f.late_periods == 0 {
            s += ", where the floor had no period with a late wake-up";
        } else {
            s += &format!(
                ", {:.2}x the floor's {:.5} % of periods with a late wake-up",
                share / (100.0 * f.late_period_fraction),
                100.0 * f.late_period_fraction
            );
        }
    }
    Some(s)
}

/// The run's timing figures for the terminal.
pub fn runtime_table(o: &RunOutcome) -> String {
    let mut s = String::new();
    counts_lines(&mut s, o);
    latency_lines(&mut s, o);
    if let Some(lines) = misses_lines(o) {
        let _ = writeln!(s, "{lines}");
    }
    restart_line(&mut s, o);
    fault_lines(&mut s, o);
    link_and_margin_lines(&mut s, o);
    s
}

/// Ticks, misses and every rejected command by reason.
fn counts_lines(s: &mut String, o: &RunOutcome) {
    let r = &o.result;
    let _ = writeln!(
        s,
        "  runtime: {} ticks in {:.2} s, {} deadline misses, {} late, {} rejected, {} overruns, {} frames not recorded",
        r.counts.ticks,
        r.loop_wall_time_s,
        o.deadline_misses(),
        r.agents.iter().map(|a| a.late_discarded).sum::<u64>(),
        r.agents.iter().map(|a| a.rejected).sum::<u64>(),
        r.counts.overruns,
        r.counts.frames_dropped,
    );
    let usage = o.report.runtime.as_ref().and_then(|rt| rt.physics_usage);
    if let Some(u) = usage {
        let _ = writeln!(
            s,
            "  physics: started in {:.2} s, {:.0} % of a core over the loop, peak memory {:.0} MiB",
            u.startup_s, u.loop_cpu_pct_of_one_core, u.peak_rss_mib
        );
    }
    let lost = (
        r.counts.latency_stamps_dropped,
        r.counts.miss_records_dropped,
    );
    if lost != (0, 0) {
        let _ = writeln!(
            s,
            "  not recorded: {} control-loop timestamps (the histograms have the rest), {} miss records (counted, not in misses.csv)",
            lost.0, lost.1
        );
    }
    let rejected = o
        .report
        .runtime
        .as_ref()
        .map(|rt| rt.rejections)
        .unwrap_or_default();
    let _ = writeln!(
        s,
        "  rejected commands: {} not finite, {} out of bounds, {} wrong agent, {} wrong format, {} duplicate, {} future tick; {} stale",
        rejected.not_finite,
        rejected.out_of_bounds,
        rejected.wrong_agent,
        rejected.wrong_format,
        rejected.duplicate,
        rejected.future_tick,
        rejected.stale,
    );
}

/// Latency percentiles of every histogram, and the platform floor beside them.
fn latency_lines(s: &mut String, o: &RunOutcome) {
    let header: String = PERCENTILES.iter().map(|(n, _)| format!("{n:>9}")).collect();
    let _ = writeln!(s, "  {:<16}{header}{:>9}  (us)", "latency", "max");
    for (kind, h) in &o.latency.overall {
        if h.is_empty() {
            continue;
        }
        let cols: String = PERCENTILES
            .iter()
            .map(|(_, p)| format!("{:>9.1}", h.value_at_percentile(*p) as f64 / 1000.0))
            .collect();
        let _ = writeln!(s, "  {kind:<16}{cols}{:>9.1}", h.max() as f64 / 1000.0);
    }
    if let Some(f) = orchestrator::analysis::latency::floor_report(&o.result, &o.latency) {
        let cores: Vec<&str> = f.cores.keys().map(String::as_str).collect();
        let wakeups: u64 = f.cores.values().map(|c| c.count).sum();
        let _ = match f.deadline_ns {
            Some(d) => writeln!(
                s,
                "  platform floor (cores {}, 4x a period, SCHED_FIFO above the run): {} of {wakeups} wake-ups ({:.5} %) later than the {} us deadline",
                cores.join(", "),
                f.late_wakeups,
                100.0 * f.late_fraction,
                d / 1000
            ),
            None => writeln!(
                s,
                "  platform floor (cores {}): {wakeups} wake-ups",
                cores.join(", ")
            ),
        };
    }
}

/// How many agent processes failed, and how fast they rejoined.
fn restart_line(s: &mut String, o: &RunOutcome) {
    let restarts = &o.supervision.restarts;
    if !restarts.is_empty() {
        let hangs = restarts
            .iter()
            .filter(|r| r.kind == FailureKind::Hang)
            .count();
        let mut rejoin: Vec<f64> = restarts.iter().filter_map(|r| r.rejoin_ms()).collect();
        rejoin.sort_by(f64::total_cmp);
        let at = |q: f64| rejoin.get(((rejoin.len() as f64 - 1.0) * q).round() as usize);
        let _ = writeln!(
            s,
            "  restarts: {} ({} crashes, {} hangs), per agent process {:?}; rejoin p50 {} ms, max {} ms",
            restarts.len(),
            restarts.len() - hangs,
            hangs,
            o.supervision.restart_counts,
            at(0.5).map_or("-".into(), |v| format!("{v:.1}")),
            rejoin.last().map_or("-".into(), |v| format!("{v:.1}")),
        );
    }
}

/// The first faults, and real-time settings that could not be applied.
fn fault_lines(s: &mut String, o: &RunOutcome) {
    let r = &o.result;
    for f in r.faults.iter().take(5) {
        let reason = f.reason.map(|r| format!(" ({r:?})")).unwrap_or_default();
        let _ = writeln!(
            s,
            "  fault: agent {} {:?}{reason} at tick {} (t = {:.3} s)",
            f.agent, f.kind, f.tick, f.t
        );
    }
    let failures: Vec<String> = std::iter::once(&r.realtime)
        .flat_map(|rt| {
            rt.failures()
                .map(move |f| format!("{}: {} ({})", rt.process, f.setting, f.detail))
        })
        .collect();
    for f in failures {
        let _ = writeln!(s, "  real-time setting failed: {f}");
    }
}

/// The remote link and the sensing margin latency needs.
fn link_and_margin_lines(s: &mut String, o: &RunOutcome) {
    if let Some(rt) = &o.report.runtime {
        if let Some(remote) = &rt.remote {
            let clocks: Vec<String> = remote
                .processes
                .iter()
                .filter_map(|h| h.gateway.as_ref()?.clock.map(|c| (h.slot.process, c)))
                .map(|(h, c)| {
                    format!(
                        "{h}: {:+.1} +- {:.1} us",
                        c.offset_ns as f64 / 1e3,
                        c.uncertainty_ns as f64 / 1e3
                    )
                })
                .collect();
            let _ = writeln!(
                s,
                "  remote: agents {:?} over {} ({:.1} kB/s on the link); remote clock offset by agent process {}",
                remote.agents,
                remote.remote_connect,
                remote.link_bytes_per_s / 1e3,
                clocks.join(", ")
            );
        }
        if let Some(m) = &rt.margin {
            let _ = writeln!(s, "  {}", m.line());
        }
    }
}
