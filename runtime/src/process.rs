//! The flags every process of a run takes, defined once: the `physics` and `agent` binaries
//! flatten [`ProcessArgs`] into their own command lines, and the orchestrator renders the same
//! struct with [`ProcessArgs::to_args`], so the three can never disagree on a flag.

use crate::ipc::{process_count, RunShape};
use crate::realtime::RealtimeArgs;
use std::ffi::OsString;
use std::path::PathBuf;
use std::time::Duration;

/// Flags shared by the `physics` and `agent` processes.
#[derive(clap::Args, Clone, Debug, PartialEq)]
pub struct ProcessArgs {
    /// Validated scenario TOML.
    #[arg(long)]
    pub scenario: PathBuf,
    /// Per-run identifier: the prefix of every service of the run.
    #[arg(long)]
    pub run_id: String,
    /// Folder for the run's status files (status, markers, per-process reports).
    #[arg(long)]
    pub status_dir: PathBuf,
    /// Agent controllers hosted by one agent process.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    pub agents_per_process: u32,
    /// How long to wait for the other side's ports, in milliseconds.
    #[arg(long, default_value_t = 20_000)]
    pub connect_timeout_ms: u64,
    #[command(flatten)]
    pub realtime: RealtimeArgs,
}

impl ProcessArgs {
    pub fn agents_per_process(&self) -> usize {
        self.agents_per_process as usize
    }

    /// The run's shape for a swarm of `agents`.
    pub fn shape(&self, agents: usize) -> RunShape {
        RunShape {
            agents,
            processes: process_count(agents, self.agents_per_process()),
        }
    }

    pub fn connect_timeout(&self) -> Duration {
        Duration::from_millis(self.connect_timeout_ms)
    }

    /// The command-line flags that parse back into `self`.
    pub fn to_args(&self) -> Vec<OsString> {
        let mut args: Vec<OsString> = vec![
            "--scenario".into(),
            self.scenario.clone().into(),
            "--run-id".into(),
            self.run_id.clone().into(),
            "--status-dir".into(),
            self.status_dir.clone().into(),
            "--agents-per-process".into(),
            self.agents_per_process.to_string().into(),
            "--connect-timeout-ms".into(),
            self.connect_timeout_ms.to_string().into(),
        ];
        let rt = &self.realtime;
        if let Some(core) = rt.core {
            args.extend(["--core".into(), core.to_string().into()]);
        }
        if let Some(priority) = rt.fifo_priority {
            args.extend(["--fifo-priority".into(), priority.to_string().into()]);
        }
        if rt.lock_memory {
            args.push("--lock-memory".into());
        }
        args
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser, Debug)]
    struct Probe {
        #[command(flatten)]
        process: ProcessArgs,
    }

    #[test]
    fn rendered_flags_parse_back_to_the_same_arguments() {
        let args = ProcessArgs {
            scenario: "/tmp/s.toml".into(),
            run_id: "run1x2".into(),
            status_dir: "/tmp/out/.run".into(),
            agents_per_process: 3,
            connect_timeout_ms: 1500,
            realtime: RealtimeArgs {
                core: Some(1),
                fifo_priority: Some(50),
                lock_memory: true,
            },
        };
        let parsed = Probe::parse_from(std::iter::once(OsString::from("p")).chain(args.to_args()));
        assert_eq!(parsed.process, args);
        assert_eq!(args.shape(8).processes, 3);
        let zero = Probe::try_parse_from([
            "p",
            "--scenario",
            "s",
            "--run-id",
            "r",
            "--status-dir",
            "d",
            "--agents-per-process",
            "0",
        ]);
        assert!(zero.is_err(), "a process processes at least one agent");
    }
}
