//! One proof run: the command line (sources, checks, unwinding, solver)
//! and the limits it runs under.

use super::parse::{interpret, RunOutcome, RunStatus};
use super::Cbmc;
use crate::process::{run_limited, Limits};
use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

impl Cbmc {
    /// CBMC on the sources of `input` with its include dirs and defines.
    pub(super) fn command(&self, input: &Input) -> Command {
        let mut cmd = Command::new(&self.path);
        cmd.args(&input.files);
        for d in &input.include_dirs {
            cmd.arg("-I").arg(d);
        }
        for (name, value) in &input.defines {
            cmd.arg("-D").arg(match value {
                Some(v) => format!("{name}={v}"),
                None => name.clone(),
            });
        }
        cmd
    }

    /// Run CBMC on `files` (harness first), entry point `entry`.
    pub fn run(&self, input: &Input, opts: &RunOptions) -> RunOutcome {
        let mut cmd = self.command(input);
        cmd.args(["--function", &input.entry, "--json-ui"]);
        cmd.args(opts.check_flags());
        if opts.nondet_static {
            cmd.arg("--nondet-static");
        }
        cmd.args([
            "--unwind",
            &opts.unwind.to_string(),
            "--unwinding-assertions",
        ]);
        if let Some(s) = &opts.solver {
            cmd.args(solver_flags(s));
        }
        let started = Instant::now();
        let limits = Limits {
            timeout: opts.timeout,
            memory_bytes: opts.memory_bytes,
            cancel: opts.cancel.as_deref(),
        };
        let res = run_limited(cmd, limits);
        let seconds = started.elapsed().as_secs_f64();
        let finished = match res {
            Ok(r) => r,
            Err(e) => {
                return RunOutcome {
                    status: RunStatus::Crashed(format!(
                        "cannot start {}: {e}",
                        self.path.display()
                    )),
                    properties: vec![],
                    seconds,
                    messages: vec![],
                    peak_rss_kb: 0,
                }
            }
        };
        RunOutcome {
            peak_rss_kb: finished.peak_rss_kb,
            ..interpret(finished.exit, &finished.stdout, &finished.stderr, seconds)
        }
    }
}

/// Map a solver name to CBMC flags: SMT back-ends by their flag, the
/// built-in MiniSat by `--sat-solver`, anything else as an external SAT
/// solver binary (e.g. `cadical`, `kissat`).
pub fn solver_flags(name: &str) -> Vec<String> {
    match name {
        "z3" | "cvc4" | "cvc5" | "bitwuzla" | "boolector" | "yices" | "mathsat" => {
            vec![format!("--{name}")]
        }
        "minisat" | "minisat2" => vec!["--sat-solver".into(), "minisat2".into()],
        other => vec!["--external-sat-solver".into(), other.into()],
    }
}

/// Source files and flags of one CBMC run.
#[derive(Debug, Clone, Default)]
pub struct Input {
    pub files: Vec<PathBuf>,
    pub include_dirs: Vec<PathBuf>,
    pub defines: Vec<(String, Option<String>)>,
    pub entry: String,
}

/// Which run-time checks CBMC instruments.
#[derive(Debug, Clone, PartialEq)]
pub struct Checks {
    pub bounds: bool,
    pub pointer: bool,
    pub div_by_zero: bool,
    pub signed_overflow: bool,
    /// Off by default: unsigned wrap-around is defined C (hashes, counters).
    pub unsigned_overflow: bool,
    pub float_overflow: bool,
    pub nan: bool,
    /// Out-of-range conversions (float to int is undefined behaviour in C).
    pub conversion: bool,
}

impl Default for Checks {
    fn default() -> Self {
        Checks {
            bounds: true,
            pointer: true,
            div_by_zero: true,
            signed_overflow: true,
            unsigned_overflow: false,
            float_overflow: true,
            nan: true,
            conversion: true,
        }
    }
}

#[derive(Debug, Clone)]
pub struct RunOptions {
    pub timeout: Duration,
    /// Address-space limit of the CBMC process (`RLIMIT_AS`); `None` = unlimited.
    pub memory_bytes: Option<u64>,
    pub unwind: u32,
    pub solver: Option<String>,
    pub checks: Checks,
    /// `--nondet-static`: every non-const variable of static lifetime starts
    /// with any value, so a proof covers every call of a long-running
    /// program, not only the first one after start-up (a controller that
    /// keeps state between calls is then refuted, not proved). CBMC's own
    /// variables (the rounding mode) keep their values; a harness sets its
    /// own before use.
    pub nondet_static: bool,
    /// Set by another thread when the answer is no longer needed (another
    /// cell already decided the job): the run is killed and reports
    /// [`RunStatus::Cancelled`], so a counterexample is not held back by a
    /// long run elsewhere.
    pub cancel: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
}

impl RunOptions {
    pub fn new(timeout: Duration, unwind: u32, solver: Option<String>) -> RunOptions {
        RunOptions {
            timeout,
            memory_bytes: Some(default_memory_limit()),
            unwind,
            solver,
            checks: Checks::default(),
            nondet_static: true,
            cancel: None,
        }
    }

    fn check_flags(&self) -> Vec<&'static str> {
        let c = &self.checks;
        let mut f = Vec::new();
        for (on, flag) in [
            (c.bounds, "--bounds-check"),
            (c.pointer, "--pointer-check"),
            (c.div_by_zero, "--div-by-zero-check"),
            (c.signed_overflow, "--signed-overflow-check"),
            (c.unsigned_overflow, "--unsigned-overflow-check"),
            (c.float_overflow, "--float-overflow-check"),
            (c.nan, "--nan-check"),
            (c.conversion, "--conversion-check"),
        ] {
            if on {
                f.push(flag);
            }
        }
        f
    }
}

/// Half the physical memory divided by the cores (CBMC runs in parallel),
/// at least 1 GiB; 4 GiB when it cannot be read.
pub fn default_memory_limit() -> u64 {
    let gib = 1u64 << 30;
    let total = std::fs::read_to_string("/proc/meminfo").ok().and_then(|t| {
        t.lines()
            .find(|l| l.starts_with("MemTotal:"))
            .and_then(|l| {
                l.split_whitespace()
                    .nth(1)
                    .and_then(|k| k.parse::<u64>().ok())
            })
            .map(|kb| kb * 1024)
    });
    let cores = std::thread::available_parallelism()
        .map(|n| n.get() as u64)
        .unwrap_or(1);
    total.map(|t| (t / 2 / cores).max(gib)).unwrap_or(4 * gib)
}
