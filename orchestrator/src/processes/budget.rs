//! The restart budget of one agent process, as a rate: at most `burst` failures within any
//! `window` (systemd's StartLimitBurst and StartLimitIntervalSec). A process that fails now and
//! then is restarted for as long as the run lasts; one that fails in a loop spends the burst
//! within the window and is given up.

use std::collections::VecDeque;
use std::time::Duration;

#[derive(Clone, Debug)]
pub struct RestartBudget {
    burst: u32,
    window_ns: u64,
    /// When the failures still inside the window happened (ns), oldest first.
    failures: VecDeque<u64>,
}

impl RestartBudget {
    pub fn new(burst: u32, window: Duration) -> RestartBudget {
        RestartBudget {
            burst,
            window_ns: window.as_nanos().min(u64::MAX as u128) as u64,
            failures: VecDeque::with_capacity(burst as usize + 1),
        }
    }

    /// Counts a failure at `now_ns`; true when a restart is within the budget.
    pub fn allow(&mut self, now_ns: u64) -> bool {
        while self
            .failures
            .front()
            .is_some_and(|&t| now_ns.saturating_sub(t) >= self.window_ns)
        {
            self.failures.pop_front();
        }
        self.failures.push_back(now_ns);
        self.failures.len() <= self.burst as usize
    }

    /// Failures inside the window that ended at the last `allow`.
    pub fn recent(&self) -> usize {
        self.failures.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000_000;

    #[test]
    fn a_process_that_fails_now_and_then_is_restarted_for_ever() {
        let mut b = RestartBudget::new(3, Duration::from_secs(60));
        // One failure every 25 s for ten hours: never more than 3 in a minute.
        for k in 0..1440 {
            assert!(b.allow(k * 25 * S), "failure {k}");
        }
        assert!(b.recent() <= 3);
    }

    #[test]
    fn a_process_that_fails_in_a_loop_is_given_up_once_the_burst_is_spent() {
        let mut b = RestartBudget::new(3, Duration::from_secs(60));
        assert!(b.allow(0));
        assert!(b.allow(S));
        assert!(b.allow(2 * S));
        assert!(!b.allow(3 * S), "four failures in 60 s");
        // The window is sliding: 60 s after the first failure, one more fits.
        let mut b = RestartBudget::new(3, Duration::from_secs(60));
        for t in [0, S, 2 * S] {
            assert!(b.allow(t));
        }
        assert!(b.allow(60 * S));
    }

    #[test]
    fn a_zero_burst_allows_no_restart() {
        assert!(!RestartBudget::new(0, Duration::from_secs(1)).allow(0));
    }
}
