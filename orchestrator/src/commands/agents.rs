//! `orchestrator agents --connect <endpoint>`: serve one remote agent process of a run on this
//! host (see `bridge::remote`).

use crate::cli::AgentsArgs;
use anyhow::{anyhow, bail, Result};
use bridge::credentials::read_remote_file;
use bridge::link::LinkSecurity;
use bridge::remote::{serve, RemoteOptions};
use orchestrator::units::seconds;
use orchestrator::{errln, outln};
use std::process::ExitCode;
use swarm_runtime::realtime::{self, RealtimeRequest};
use swarm_runtime::signals;

/// This host's security on the link and the agent process it serves.
fn security(args: &AgentsArgs) -> Result<(LinkSecurity, Option<usize>)> {
    let Some(path) = &args.credentials else {
        return Ok((LinkSecurity::Insecure, args.process));
    };
    let (process, credentials) = read_remote_file(path)?;
    if let Some(p) = args.process.filter(|&p| p != process) {
        bail!(
            "--process {p}: the credentials {} are those of agent process {process}",
            path.display()
        );
    }
    if !args.quiet {
        outln!(
            "link credentials of agent process {process}, authority {}",
            credentials.ca_fingerprint
        );
    }
    let security = LinkSecurity::Tls {
        credentials: Box::new(credentials),
        access: None,
    };
    Ok((security, Some(process)))
}

pub fn run(args: &AgentsArgs) -> Result<ExitCode> {
    let (security, process) = security(args)?;
    let claim_timeout =
        seconds("--claim-timeout-s", args.claim_timeout_s).map_err(|e| anyhow!("{e}"))?;
    let idle_timeout =
        seconds("--idle-timeout-s", args.idle_timeout_s).map_err(|e| anyhow!("{e}"))?;
    signals::install_stop_handler();
    let host_name = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_string())
        .unwrap_or_else(|_| "unknown-host".into());
    let request = RealtimeRequest {
        core: args.core,
        fifo_priority: args.fifo_priority,
        lock_memory: false,
        tight_timer_slack: true,
    };
    let quiet = args.quiet;
    let mut on_ready = |a: &bridge::link::Assignment| {
        let rt = realtime::apply(&format!("remote-agents-{}", a.process), &request);
        if !quiet {
            outln!(
                "serving agent process {} of run {} (agents {:?}) from {}",
                a.process,
                a.run_id,
                a.agents,
                args.connect
            );
            for s in rt.settings.iter().filter(|s| !s.applied) {
                errln!("warning: {} not applied: {}", s.setting, s.detail);
            }
        }
    };
    let summary = serve(RemoteOptions {
        endpoint: &args.connect,
        security: &security,
        process,
        name: format!("{host_name} pid {}", std::process::id()),
        claim_timeout,
        idle_timeout,
        on_ready: &mut on_ready,
        stop: &signals::stop_requested,
    })?;
    if !quiet {
        outln!(
            "agent process {}: {} batches answered, {} skipped, {} malformed, {} sends failed; {}",
            summary.process,
            summary.batches,
            summary.skipped,
            summary.wire_errors,
            summary.put_errors,
            if summary.run_finished {
                "the run finished"
            } else {
                "stopped by request"
            }
        );
    }
    Ok(ExitCode::SUCCESS)
}
