//! The controller as one running native process, asked for one command at a
//! time: the closed loop needs the command of each state before it can make
//! the next one, and one process per search (not per step) keeps a 60 s run
//! at a few milliseconds.
//!
//! A C controller (and a network's C deployment code) runs the replay main
//! of [`Replay`] with its input and output on pipes (it flushes one command
//! per state); a Rust entry point runs its driver ([`Client`]).

use crate::check::replay::Replay;
use crate::controller::{CUnit, Params};
use crate::rust::driver::{Client, Driver, Point};
use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::Duration;

/// Which code computes the command.
#[derive(Debug, Clone, Copy)]
pub enum Code<'a> {
    /// A C unit (a C entry point, or a network's deployment code).
    C(&'a CUnit),
    /// A Rust entry point's built driver with the job's parameters.
    Rust(&'a Driver, &'a Params),
}

/// A running controller.
pub enum Native {
    C(Piped),
    Rust(Box<Client>),
}

/// The C replay program with its states on stdin and commands on stdout.
pub struct Piped {
    child: Child,
    stdin: ChildStdin,
    rx: Receiver<String>,
    timeout: Duration,
    n: usize,
}

impl Native {
    /// Build (C: compile under `dir`) and start the controller; `timeout`
    /// bounds each command.
    pub fn start(code: Code, n: usize, dir: &Path, timeout: Duration) -> Result<Native, String> {
        match code {
            Code::C(unit) => {
                let r = Replay::build(unit, n, dir, false).map_err(|e| e.to_string())?;
                Piped::spawn(&r, timeout).map(Native::C)
            }
            Code::Rust(driver, params) => {
                Client::spawn(driver, params, timeout).map(|c| Native::Rust(Box::new(c)))
            }
        }
    }

    /// The command (before saturation) at `z`; an error when the controller
    /// gives none (a crash, a panic, a hang).
    pub fn command(&mut self, z: &[f64]) -> Result<f64, String> {
        match self {
            Native::C(p) => p.command(z),
            Native::Rust(c) => match c.command(z)? {
                Point::Command(a) => Ok(a),
                Point::Panic(m) => Err(format!("the controller panicked: {m}")),
            },
        }
    }
}

impl Piped {
    fn spawn(r: &Replay, timeout: Duration) -> Result<Piped, String> {
        let mut child = Command::new(&r.exe)
            .arg("/dev/stdin")
            .arg("/dev/stdout")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .map_err(|e| format!("cannot start the replay {}: {e}", r.exe.display()))?;
        let stdin = child.stdin.take().expect("piped");
        let stdout = child.stdout.take().expect("piped");
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        Ok(Piped {
            child,
            stdin,
            rx,
            timeout,
            n: r.n,
        })
    }

    fn command(&mut self, z: &[f64]) -> Result<f64, String> {
        let mut line = String::with_capacity(self.n * 17);
        for x in &z[..self.n] {
            line.push_str(&format!("{:016x} ", x.to_bits()));
        }
        line.push('\n');
        self.stdin
            .write_all(line.as_bytes())
            .and_then(|_| self.stdin.flush())
            .map_err(|e| format!("the controller process died ({e})"))?;
        match self.rx.recv_timeout(self.timeout) {
            Ok(l) => u64::from_str_radix(l.trim(), 16)
                .map(f64::from_bits)
                .map_err(|_| format!("bad replay answer {l:?}")),
            Err(RecvTimeoutError::Timeout) => {
                let _ = self.child.kill();
                Err(format!(
                    "the controller did not return within {} s",
                    self.timeout.as_secs_f64()
                ))
            }
            Err(RecvTimeoutError::Disconnected) => {
                let status = self.child.wait().ok();
                Err(format!(
                    "the controller process died ({})",
                    status.map(|s| s.to_string()).unwrap_or_default()
                ))
            }
        }
    }
}

impl Drop for Piped {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
