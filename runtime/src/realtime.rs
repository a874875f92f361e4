//! Real-time setup of a process: CPU pinning, SCHED_FIFO, locked memory, timer slack. Every
//! setting is reported as applied or failed with the reason, never silently dropped.

use serde::{Deserialize, Serialize};

/// What a process is asked to apply.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RealtimeRequest {
    /// Logical core to pin the calling thread to.
    pub core: Option<usize>,
    /// SCHED_FIFO priority (1..=99).
    pub fifo_priority: Option<i32>,
    /// Lock current and future memory (mlockall), so no page fault hits the loop.
    pub lock_memory: bool,
    /// Timer slack of 1 ns: without it Linux adds up to 50 us to every timed sleep.
    pub tight_timer_slack: bool,
}

/// The real-time flags of the `physics` and `agent` processes (set by the orchestrator).
#[derive(clap::Args, Clone, Debug, Default, PartialEq)]
pub struct RealtimeArgs {
    /// Pin the process's loop to this core.
    #[arg(long)]
    pub core: Option<usize>,
    /// SCHED_FIFO priority of the loop.
    #[arg(long)]
    pub fifo_priority: Option<i32>,
    /// Lock all memory (mlockall).
    #[arg(long)]
    pub lock_memory: bool,
}

impl RealtimeArgs {
    /// The request these flags make; the timer slack is always tightened.
    pub fn request(&self) -> RealtimeRequest {
        RealtimeRequest {
            core: self.core,
            fifo_priority: self.fifo_priority,
            lock_memory: self.lock_memory,
            tight_timer_slack: true,
        }
    }
}

/// The outcome of one setting.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SettingOutcome {
    pub setting: String,
    pub requested: String,
    pub applied: bool,
    /// Why it failed, or what was applied.
    pub detail: String,
}

/// The outcome of every requested setting of one process.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RealtimeReport {
    pub process: String,
    pub pid: u32,
    pub settings: Vec<SettingOutcome>,
}

impl RealtimeReport {
    pub fn failures(&self) -> impl Iterator<Item = &SettingOutcome> {
        self.settings.iter().filter(|s| !s.applied)
    }
}

fn last_os_error() -> String {
    std::io::Error::last_os_error().to_string()
}

/// Applies `request` to the calling thread (pinning, priority) and process (memory, slack).
pub fn apply(process: &str, request: &RealtimeRequest) -> RealtimeReport {
    let mut settings = Vec::new();
    if let Some(core) = request.core {
        let cores = core_affinity::get_core_ids().unwrap_or_default();
        let outcome = match cores.iter().find(|c| c.id == core) {
            None => (
                false,
                format!(
                    "core {core} is not available to this process ({} cores)",
                    cores.len()
                ),
            ),
            Some(&id) if core_affinity::set_for_current(id) => (true, "pinned".to_string()),
            Some(_) => (
                false,
                format!("sched_setaffinity failed: {}", last_os_error()),
            ),
        };
        settings.push(SettingOutcome {
            setting: "cpu_pinning".into(),
            requested: format!("core {core}"),
            applied: outcome.0,
            detail: outcome.1,
        });
    }
    if let Some(priority) = request.fifo_priority {
        let param = libc::sched_param {
            sched_priority: priority,
        };
        // SAFETY: plain system call on the calling thread (pid 0) with a valid parameter.
        let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
        settings.push(SettingOutcome {
            setting: "sched_fifo".into(),
            requested: format!("priority {priority}"),
            applied: rc == 0,
            detail: if rc == 0 {
                "SCHED_FIFO set (kernel RT throttling still applies)".into()
            } else {
                format!("sched_setscheduler failed: {}", last_os_error())
            },
        });
    }
    if request.lock_memory {
        // SAFETY: plain system call, no pointers.
        let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        settings.push(SettingOutcome {
            setting: "mlockall".into(),
            requested: "current and future".into(),
            applied: rc == 0,
            detail: if rc == 0 {
                "memory locked".into()
            } else {
                format!("mlockall failed: {}", last_os_error())
            },
        });
    }
    if request.tight_timer_slack {
        // SAFETY: prctl with an integer argument.
        let rc = unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong) };
        settings.push(SettingOutcome {
            setting: "timer_slack".into(),
            requested: "1 ns".into(),
            applied: rc == 0,
            detail: if rc == 0 {
                "timer slack 1 ns".into()
            } else {
                format!("prctl(PR_SET_TIMERSLACK) failed: {}", last_os_error())
            },
        });
    }
    RealtimeReport {
        process: process.to_string(),
        pid: std::process::id(),
        settings,
    }
}

/// Sets the calling thread's nice value (Linux schedules threads, so `who = 0` is this thread
/// alone). Returns whether it was applied; a helper thread that stays at normal priority is no
/// fault, only slower to catch up.
pub fn set_thread_nice(nice: i32) -> bool {
    // SAFETY: setpriority on the calling thread (who = 0), no pointers.
    unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, nice) == 0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reports_every_requested_setting_and_explains_failures() {
        let report = apply(
            "test",
            &RealtimeRequest {
                core: Some(10_000),
                fifo_priority: None,
                lock_memory: false,
                tight_timer_slack: true,
            },
        );
        assert_eq!(report.settings.len(), 2);
        let pin = &report.settings[0];
        assert!(!pin.applied);
        assert!(
            pin.detail.contains("core 10000 is not available"),
            "{}",
            pin.detail
        );
        assert!(report.settings[1].applied, "{:?}", report.settings[1]);
        assert_eq!(report.failures().count(), 1);
    }
}
