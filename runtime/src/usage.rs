//! What a process has used of the machine, from the kernel's accounting (`getrusage`).

/// CPU time and peak resident memory.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ResourceUsage {
    /// User and system time of every thread (s).
    pub cpu_s: f64,
    /// Peak resident set size (KiB): of the process itself, or of the largest child waited for.
    pub peak_rss_kib: u64,
}

impl ResourceUsage {
    /// This process, all its threads.
    pub fn of_self() -> ResourceUsage {
        usage(libc::RUSAGE_SELF)
    }

    /// The children this process has waited for, all together (the peak: the largest one's).
    pub fn of_children() -> ResourceUsage {
        usage(libc::RUSAGE_CHILDREN)
    }
}

fn usage(who: libc::c_int) -> ResourceUsage {
    // SAFETY: getrusage fills the struct we pass; a zeroed rusage is a valid value of it.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(who, &mut u) } != 0 {
        return ResourceUsage::default();
    }
    let seconds = |tv: libc::timeval| tv.tv_sec as f64 + tv.tv_usec as f64 * 1e-6;
    ResourceUsage {
        cpu_s: seconds(u.ru_utime) + seconds(u.ru_stime),
        peak_rss_kib: u64::try_from(u.ru_maxrss).unwrap_or(0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn work_and_memory_show_in_the_accounting() {
        let before = ResourceUsage::of_self();
        let mut x = 0u64;
        for i in 0..50_000_000u64 {
            x = x.wrapping_mul(31).wrapping_add(i);
        }
        std::hint::black_box(x);
        let block = vec![1u8; 64 << 20];
        std::hint::black_box(&block);
        let after = ResourceUsage::of_self();
        assert!(after.cpu_s > before.cpu_s, "{before:?} -> {after:?}");
        assert!(after.peak_rss_kib >= 64 << 10, "{after:?}");
    }
}
