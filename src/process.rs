//! The one way portcheck runs an external program it does not trust to end:
//! CBMC, the native replay, Kani and the Rust driver.
//!
//! Every such program starts in a process group of its own, optionally
//! under an address-space limit (`RLIMIT_AS`), and is stopped by killing
//! the whole group, so a solver or a `rustc` that it started goes with it
//! and cannot hold a core or a pipe after the deadline. Commands are
//! shown to users by [`display_command`]: program and arguments, never the
//! environment.

use std::io::Read;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// How long a program may run and how much memory it may take.
#[derive(Debug, Clone, Copy)]
pub struct Limits<'a> {
    /// Wall-clock time from the start; the group is killed after it.
    pub timeout: Duration,
    /// Address-space limit of the program (`RLIMIT_AS`); `None` = unlimited.
    pub memory_bytes: Option<u64>,
    /// Set by another thread when the answer is no longer needed: the
    /// group is killed and the run ends as [`Exit::Cancelled`].
    pub cancel: Option<&'a AtomicBool>,
}

impl Limits<'_> {
    /// Only a wall-clock timeout.
    pub fn timeout(timeout: Duration) -> Limits<'static> {
        Limits {
            timeout,
            memory_bytes: None,
            cancel: None,
        }
    }
}

/// How a limited run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    /// The program exited with this code.
    Code(i32),
    /// The program was killed by this signal (not by us).
    Signal(i32),
    /// We killed the group at the deadline.
    Timeout,
    /// We killed the group because the answer was no longer needed.
    Cancelled,
}

impl std::fmt::Display for Exit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Exit::Code(c) => write!(f, "exit status {c}"),
            Exit::Signal(s) => write!(f, "killed by signal {s}"),
            Exit::Timeout => f.write_str("stopped at its time limit"),
            Exit::Cancelled => f.write_str("stopped, no longer needed"),
        }
    }
}

/// A program that ran under [`Limits`], with everything it printed.
#[derive(Debug, Clone)]
pub struct Finished {
    pub exit: Exit,
    pub stdout: Vec<u8>,
    pub stderr: Vec<u8>,
    /// The leader's peak resident memory in kB as last sampled while it ran
    /// (`VmHWM`, read at each poll: a lower bound, 0 for a run shorter than
    /// one poll).
    pub peak_rss_kb: u64,
}

/// A child in a process group of its own; dropping it kills the group.
pub struct Group {
    child: Child,
}

impl Group {
    /// Start `cmd` as the leader of a new process group under `memory_bytes`
    /// (`RLIMIT_AS`). Stdio is whatever `cmd` says.
    pub fn spawn(cmd: &mut Command, memory_bytes: Option<u64>) -> std::io::Result<Group> {
        cmd.process_group(0);
        if let Some(bytes) = memory_bytes {
            // SAFETY: only async-signal-safe calls between fork and exec.
            unsafe {
                cmd.pre_exec(move || {
                    let lim = libc::rlimit {
                        rlim_cur: bytes as libc::rlim_t,
                        rlim_max: bytes as libc::rlim_t,
                    };
                    if libc::setrlimit(libc::RLIMIT_AS, &lim) != 0 {
                        return Err(std::io::Error::last_os_error());
                    }
                    Ok(())
                });
            }
        }
        Ok(Group {
            child: cmd.spawn()?,
        })
    }

    /// The leader, for its pipes.
    pub fn child(&mut self) -> &mut Child {
        &mut self.child
    }

    /// Kill every process of the group (the leader and what it started).
    pub fn kill(&mut self) {
        // SAFETY: signalling the process group that our own child leads.
        unsafe {
            libc::kill(-(self.child.id() as i32), libc::SIGKILL);
        }
    }
}

impl Drop for Group {
    fn drop(&mut self) {
        self.kill();
        let _ = self.child.wait();
    }
}

/// Run `cmd` to its end under `limits`, stdin closed, stdout and stderr
/// captured; kill the whole group at the deadline or on cancellation.
pub fn run_limited(mut cmd: Command, limits: Limits<'_>) -> std::io::Result<Finished> {
    cmd.stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let mut group = Group::spawn(&mut cmd, limits.memory_bytes)?;
    let drain = |pipe: Option<Box<dyn Read + Send>>| {
        std::thread::spawn(move || {
            let mut v = Vec::new();
            if let Some(mut p) = pipe {
                let _ = p.read_to_end(&mut v);
            }
            v
        })
    };
    let t_out = drain(group.child.stdout.take().map(|p| Box::new(p) as _));
    let t_err = drain(group.child.stderr.take().map(|p| Box::new(p) as _));
    let deadline = Instant::now() + limits.timeout;
    let (mut timed_out, mut cancelled) = (false, false);
    let mut peak_rss_kb = 0;
    let status = loop {
        if let Some(s) = group.child.try_wait()? {
            break s;
        }
        peak_rss_kb = peak_rss_kb.max(high_water_kb(group.child.id()));
        cancelled = limits.cancel.is_some_and(|c| c.load(Ordering::Relaxed));
        if cancelled || Instant::now() >= deadline {
            timed_out = !cancelled;
            group.kill();
            break group.child.wait()?;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    // The group may still hold the pipes open (a solver child); make sure it is gone.
    group.kill();
    let stdout = t_out.join().unwrap_or_default();
    let stderr = t_err.join().unwrap_or_default();
    let exit = if cancelled {
        Exit::Cancelled
    } else if timed_out {
        Exit::Timeout
    } else if let Some(code) = status.code() {
        Exit::Code(code)
    } else {
        Exit::Signal(status.signal().unwrap_or(0))
    };
    Ok(Finished {
        exit,
        stdout,
        stderr,
        peak_rss_kb,
    })
}

/// `VmHWM` of a live process in kB (0 when it cannot be read).
fn high_water_kb(pid: u32) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("VmHWM:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        })
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shows_program_and_arguments_but_no_environment() {
        let mut cmd = Command::new("cc");
        cmd.env_clear()
            .env("AWS_SECRET_ACCESS_KEY", "portcheck-unit-secret")
            .args(["-o", "a b", "it's", ""]);
        let shown = display_command(&cmd);
        assert_eq!(shown, r"cc -o 'a b' 'it'\''s' ''");
        assert!(!format!("{cmd:?}").is_empty());
        assert!(!shown.contains("portcheck-unit-secret"));
    }

    /// dd's 64 MiB block buffer is resident while it copies (well over one
    /// poll), so the sampled peak holds it.
    #[test]
    fn the_peak_memory_of_a_run_is_sampled() {
        let mut cmd = Command::new("dd");
        cmd.args(["if=/dev/zero", "of=/dev/null", "bs=64M", "count=40"]);
        let f = run_limited(cmd, Limits::timeout(Duration::from_secs(60))).unwrap();
        assert_eq!(f.exit, Exit::Code(0));
        assert!(f.peak_rss_kb >= 60_000, "{} kB", f.peak_rss_kb);
    }

    #[test]
    fn exit_codes_and_output_are_kept() {
        let mut cmd = Command::new("sh");
        cmd.args(["-c", "echo out; echo err >&2; exit 3"]);
        let f = run_limited(cmd, Limits::timeout(Duration::from_secs(10))).unwrap();
        assert_eq!(f.exit, Exit::Code(3));
        assert_eq!(f.stdout, b"out\n");
        assert_eq!(f.stderr, b"err\n");
    }

    #[test]
    fn the_deadline_kills_the_whole_group() {
        // The grandchild holds stdout open; only a group kill lets the run end.
        let mut cmd = Command::new("sh");
        cmd.args(["-c", "sleep 30 & sleep 30; wait"]);
        let t0 = Instant::now();
        let f = run_limited(cmd, Limits::timeout(Duration::from_millis(200))).unwrap();
        assert_eq!(f.exit, Exit::Timeout);
        assert!(t0.elapsed() < Duration::from_secs(10), "{:?}", t0.elapsed());
    }

    #[test]
    fn cancellation_stops_the_run() {
        let cancel = AtomicBool::new(true);
        let mut cmd = Command::new("sleep");
        cmd.arg("30");
        let limits = Limits {
            cancel: Some(&cancel),
            ..Limits::timeout(Duration::from_secs(30))
        };
        assert_eq!(run_limited(cmd, limits).unwrap().exit, Exit::Cancelled);
    }

    #[test]
    fn the_memory_limit_applies() {
        // The limit is the child's `ulimit -v` (in KiB).
        let mut cmd = Command::new("sh");
        cmd.args(["-c", "ulimit -v"]);
        let limits = Limits {
            memory_bytes: Some(64 << 20),
            ..Limits::timeout(Duration::from_secs(10))
        };
        let f = run_limited(cmd, limits).unwrap();
        assert_eq!(String::from_utf8_lossy(&f.stdout).trim(), "65536");
    }
}

/// `cmd` as a shell line: the program and its arguments, each quoted when
/// it holds anything but plain path characters. Unlike `{cmd:?}` it never
/// includes environment variables set on the command (a CI runner's tokens).
pub fn display_command(cmd: &Command) -> String {
    std::iter::once(cmd.get_program())
        .chain(cmd.get_args())
        .map(|a| quote(&a.to_string_lossy()))
        .collect::<Vec<_>>()
        .join(" ")
}

fn quote(word: &str) -> String {
    let plain = !word.is_empty()
        && word
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c));
    if plain {
        word.to_string()
    } else {
        format!("'{}'", word.replace('\'', r"'\''"))
    }
}
