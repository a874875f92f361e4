//! Where a silent process sleeps: the system call it is blocked in, as
//! `/proc/<pid>/syscall` gives it, with the file its first argument names when that is a
//! descriptor. A hung agent process's restart record carries it, so a silence can be told
//! apart after the fact: waiting for its wake-up (`recvfrom` on the event socket), blocked on
//! a full pipe (`write` to `pipe:[...]`), on a lock (`futex`), or not blocked at all
//! (`running`).

/// `recvfrom(fd 7 = socket:[1234])`, `futex`, `running`, or `syscall 999` for a number this
/// table does not name; `None` when the kernel does not say (no such process, no permission).
pub fn blocked_in(pid: u32) -> Option<String> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/syscall")).ok()?;
    let target = |fd: u64| {
        std::fs::read_link(format!("/proc/{pid}/fd/{fd}"))
            .ok()
            .map(|p| p.display().to_string())
    };
    describe(&text, target)
}

/// x86-64 numbers of the calls a serving process waits in; elsewhere only the number is said.
fn name(number: u64) -> Option<(&'static str, bool)> {
    if !cfg!(target_arch = "x86_64") {
        return None;
    }
    // (name, whether the first argument is a file descriptor)
    Some(match number {
        0 => ("read", true),
        1 => ("write", true),
        7 => ("poll", false),
        23 => ("select", false),
        35 => ("nanosleep", false),
        44 => ("sendto", true),
        45 => ("recvfrom", true),
        46 => ("sendmsg", true),
        47 => ("recvmsg", true),
        61 => ("wait4", false),
        202 => ("futex", false),
        230 => ("clock_nanosleep", false),
        232 => ("epoll_wait", true),
        270 => ("pselect6", false),
        271 => ("ppoll", false),
        281 => ("epoll_pwait", true),
        _ => return None,
    })
}

fn describe(text: &str, target: impl Fn(u64) -> Option<String>) -> Option<String> {
    let mut fields = text.split_ascii_whitespace();
    let first = fields.next()?;
    // "running", or "-1 <sp> <pc>" for a task blocked outside a system call.
    let Ok(number) = first.parse::<u64>() else {
        return Some(if first == "-1" {
            "blocked outside a system call".to_string()
        } else {
            first.to_string()
        });
    };
    let Some((call, takes_fd)) = name(number) else {
        return Some(format!("syscall {number}"));
    };
    let fd = fields
        .next()
        .and_then(|a| u64::from_str_radix(a.trim_start_matches("0x"), 16).ok());
    Some(match fd.filter(|_| takes_fd) {
        Some(fd) => match target(fd) {
            Some(file) => format!("{call}(fd {fd} = {file})"),
            None => format!("{call}(fd {fd})"),
        },
        None => call.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_blocked_call_is_named_with_the_file_it_waits_on() {
        let socket = |fd: u64| (fd == 7).then(|| "socket:[1234]".to_string());
        let at = |t: &str| describe(t, socket);
        if cfg!(target_arch = "x86_64") {
            assert_eq!(
                at("45 0x7 0x7ffd 0x1 0x0 0x0 0x0 0x7ffd 0x7f00").as_deref(),
                Some("recvfrom(fd 7 = socket:[1234])")
            );
            assert_eq!(
                at("1 0x2 0x55 0x10 0 0 0 0x1 0x2").as_deref(),
                Some("write(fd 2)")
            );
            assert_eq!(
                at("202 0x7f00 0x80 0x2 0 0 0 0x1 0x2").as_deref(),
                Some("futex")
            );
        }
        assert_eq!(at("999 0x1").as_deref(), Some("syscall 999"));
        assert_eq!(at("running").as_deref(), Some("running"));
        assert_eq!(
            at("-1 0x7ffd 0x7f00").as_deref(),
            Some("blocked outside a system call")
        );
        assert_eq!(at(""), None);
    }

    #[test]
    fn this_process_can_be_read() {
        // The main thread of the test harness, waiting for this test: some call or other.
        assert!(blocked_in(std::process::id()).is_some());
        assert_eq!(blocked_in(u32::MAX), None);
    }
}
