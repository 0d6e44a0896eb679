//! CBMC as a real component: locate it, run it with a wall-clock timeout
//! and a memory limit, and parse its `--json-ui` output into per-property
//! results with traces.
//!
//! Nothing here decides a verdict: [`RunOutcome::proved`] is the one place
//! that says "every property was proved", and it is strict (exit 0, status
//! `success`, at least one property, every property `SUCCESS`, the output
//! fully parsed). Everything else is a refutation ([`RunOutcome::failures`])
//! or a reason why nothing can be concluded.

pub mod calls;
pub mod goto;
pub mod preprocessed;

use crate::process::{run_limited, Exit, Finished, Limits};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// Oldest CBMC whose JSON output and checks we rely on.
pub const MIN_VERSION: (u32, u32, u32) = (5, 95, 0);

/// What to do when CBMC is missing, in one sentence.
pub const INSTALL_HINT: &str =
    "provision it without root with `cargo portcheck setup` (CBMC 6.6 into \
~/.local/share/portcheck/cbmc), or point PORTCHECK_CBMC at a cbmc >= 5.95 binary";

/// A located CBMC binary.
#[derive(Debug, Clone, PartialEq)]
pub struct Cbmc {
    pub path: PathBuf,
    pub version: (u32, u32, u32),
    /// Where it was found (`PORTCHECK_CBMC`, `PATH` or the provisioned prefix).
    pub source: String,
}

#[derive(Debug, thiserror::Error)]
pub enum CbmcError {
    #[error("CBMC not found (looked at: {}); {INSTALL_HINT}", tried.join("; "))]
    NotFound { tried: Vec<String> },
    #[error("{path} (from {source_name}) did not run `--version`: {message}; {INSTALL_HINT}")]
    Broken {
        path: PathBuf,
        source_name: String,
        message: String,
    },
    #[error(
        "{path} (from {source_name}) is CBMC {}.{}.{}, portcheck needs >= {}.{}.{}; {INSTALL_HINT}",
        version.0, version.1, version.2, MIN_VERSION.0, MIN_VERSION.1, MIN_VERSION.2
    )]
    TooOld {
        path: PathBuf,
        source_name: String,
        version: (u32, u32, u32),
    },
}

/// Parse the first `X.Y[.Z]` of `cbmc --version` output ("6.6.0 (cbmc-6.6.0)").
pub fn parse_version(text: &str) -> Option<(u32, u32, u32)> {
    let word = text
        .split_whitespace()
        .find(|w| w.chars().next().is_some_and(|c| c.is_ascii_digit()))?;
    let mut it = word.split('.').map(|p| {
        p.chars()
            .take_while(|c| c.is_ascii_digit())
            .collect::<String>()
    });
    let major = it.next()?.parse().ok()?;
    let minor = it.next()?.parse().ok()?;
    let patch = it.next().and_then(|p| p.parse().ok()).unwrap_or(0);
    Some((major, minor, patch))
}

impl Cbmc {
    /// `PORTCHECK_CBMC`, then `PATH`, then the provisioned prefix
    /// `~/.local/share/portcheck/cbmc/bin/cbmc`. The first candidate that
    /// exists decides: a broken or too old binary there is an error (it is
    /// what the user configured), not a reason to silently try the next one.
    pub fn locate() -> Result<Cbmc, CbmcError> {
        let mut tried = Vec::new();
        if let Some(p) = std::env::var_os("PORTCHECK_CBMC").filter(|p| !p.is_empty()) {
            let p = PathBuf::from(p);
            if p.is_file() {
                return Cbmc::probe(&p, "PORTCHECK_CBMC");
            }
            tried.push(format!("PORTCHECK_CBMC={} (no such file)", p.display()));
        } else {
            tried.push("PORTCHECK_CBMC (unset)".into());
        }
        if let Some(path) = std::env::var_os("PATH") {
            for dir in std::env::split_paths(&path) {
                let p = dir.join("cbmc");
                if p.is_file() {
                    return Cbmc::probe(&p, "PATH");
                }
            }
        }
        tried.push("cbmc on PATH (none)".into());
        if let Some(prefix) = portcheck_build::prefix::of(portcheck_build::prefix::Tool::Cbmc) {
            let p = prefix.join("bin/cbmc");
            if p.is_file() {
                return Cbmc::probe(&p, "the provisioned prefix");
            }
            tried.push(format!("{} (no such file)", p.display()));
        }
        Err(CbmcError::NotFound { tried })
    }

    /// Run `path --version` and check the version.
    pub fn probe(path: &Path, source: &str) -> Result<Cbmc, CbmcError> {
        let broken = |message: String| CbmcError::Broken {
            path: path.to_path_buf(),
            source_name: source.to_string(),
            message,
        };
        let out = Command::new(path)
            .arg("--version")
            .output()
            .map_err(|e| broken(e.to_string()))?;
        if !out.status.success() {
            return Err(broken(format!(
                "{} ({})",
                out.status,
                String::from_utf8_lossy(&out.stderr).trim()
            )));
        }
        let text = String::from_utf8_lossy(&out.stdout);
        let version = parse_version(&text)
            .ok_or_else(|| broken(format!("unreadable version {:?}", text.trim())))?;
        if version < MIN_VERSION {
            return Err(CbmcError::TooOld {
                path: path.to_path_buf(),
                source_name: source.to_string(),
                version,
            });
        }
        Ok(Cbmc {
            path: path.to_path_buf(),
            version,
            source: source.to_string(),
        })
    }

    /// CBMC on the sources of `input` with its include dirs and defines.
    fn command(&self, input: &Input) -> Command {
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
                }
            }
        };
        interpret(finished.exit, &finished.stdout, &finished.stderr, seconds)
    }
}

impl Cbmc {
    /// The objects of static lifetime defined in `input.files` that are not
    /// `const` (CBMC's symbol table): the state the code may carry from one
    /// call to the next. Objects of CBMC's library and of system headers are
    /// left out.
    pub fn writable_statics(
        &self,
        input: &Input,
        timeout: Duration,
    ) -> Result<Vec<StaticObject>, String> {
        let mut cmd = self.command(input);
        cmd.args(["--show-symbol-table", "--json-ui"]);
        let Finished {
            exit,
            stdout,
            stderr,
        } = run_limited(cmd, Limits::timeout(timeout))
            .map_err(|e| format!("cannot start {}: {e}", self.path.display()))?;
        if !matches!(exit, Exit::Code(0)) {
            return Err(format!(
                "CBMC could not read the controller's symbol table ({exit}): {}",
                String::from_utf8_lossy(&stderr).trim()
            ));
        }
        let json: serde_json::Value = serde_json::from_slice(&stdout)
            .map_err(|e| format!("CBMC's symbol table is not JSON: {e}"))?;
        let table = json
            .as_array()
            .and_then(|msgs| msgs.iter().find_map(|m| m.get("symbolTable")))
            .and_then(|t| t.as_object())
            .ok_or("CBMC printed no symbol table")?;
        // A natively preprocessed `.i` stands for the project files its line markers name.
        let ours: Vec<PathBuf> = input
            .files
            .iter()
            .flat_map(|f| match f.extension().and_then(|e| e.to_str()) {
                Some("i") => preprocessed::project_files(f),
                _ => vec![f.clone()],
            })
            .filter_map(|f| f.canonicalize().ok())
            .collect();
        let flag =
            |s: &serde_json::Value, k: &str| s.get(k).and_then(|v| v.as_bool()).unwrap_or(false);
        let mut found: Vec<StaticObject> = table
            .values()
            .filter(|s| flag(s, "isStaticLifetime") && flag(s, "isLvalue") && !flag(s, "isType"))
            .filter(|s| !s["type"].is_null() && !is_const(&s["type"]))
            .filter_map(|s| {
                let name = s.get("prettyName").or(s.get("name"))?.as_str()?.to_string();
                if name.starts_with("__CPROVER") {
                    return None;
                }
                let loc = &s["location"]["namedSub"];
                let file = Path::new(loc["working_directory"]["id"].as_str().unwrap_or(""))
                    .join(loc["file"]["id"].as_str()?);
                let file = file.canonicalize().ok().filter(|f| ours.contains(f))?;
                let line = loc["line"]["id"]
                    .as_str()
                    .and_then(|l| l.parse().ok())
                    .unwrap_or(0);
                Some(StaticObject { name, file, line })
            })
            .collect();
        found.sort_by(|a, b| (&a.file, a.line, &a.name).cmp(&(&b.file, b.line, &b.name)));
        Ok(found)
    }
}

/// A `const` object, or an array of `const` elements (C arrays carry the
/// qualifier on their element type).
fn is_const(ty: &serde_json::Value) -> bool {
    let mut t = ty;
    while t["id"] == "array" {
        t = &t["sub"][0];
    }
    t["namedSub"]["#constant"]["id"] == "1"
}

/// An object of static lifetime the code may write: state that it carries
/// from one call to the next.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StaticObject {
    /// As CBMC names it: `last`, or `ctl::1::n` for a `static` in `ctl`.
    pub name: String,
    pub file: PathBuf,
    pub line: u32,
}

impl std::fmt::Display for StaticObject {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let file = self.file.file_name().map_or(self.file.as_path(), Path::new);
        write!(f, "`{}` ({}:{})", self.name, file.display(), self.line)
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

/// How the CBMC process ended.
#[derive(Debug, Clone, PartialEq)]
pub enum RunStatus {
    /// Exited with this code and its JSON parsed.
    Exited {
        code: i32,
        cprover_status: Option<String>,
    },
    Timeout,
    /// Killed because [`RunOptions::cancel`] was set: no answer.
    Cancelled,
    OutOfMemory,
    /// Killed by a signal, could not be started, or exited without results.
    Crashed(String),
    /// The JSON on stdout did not parse.
    Garbled(String),
}

#[derive(Debug, Clone, PartialEq)]
pub enum PropertyStatus {
    Success,
    Failure,
    /// `UNKNOWN`, `ERROR`, `NOT CHECKED`, ...
    Other(String),
}

/// One assignment of a counterexample trace.
#[derive(Debug, Clone, PartialEq)]
pub struct Assignment {
    pub lhs: String,
    pub function: Option<String>,
    /// Exact value when it is a float or double (read from `binary`).
    pub float: Option<f64>,
    /// Exact value when it is an integer.
    pub int: Option<i128>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Property {
    pub id: String,
    pub description: String,
    pub status: PropertyStatus,
    pub trace: Vec<Assignment>,
}

impl Property {
    /// The last value assigned to `lhs` in function `function` (exact double).
    pub fn last_double(&self, function: &str, lhs: &str) -> Option<f64> {
        self.trace
            .iter()
            .rev()
            .find(|a| a.lhs == lhs && a.function.as_deref() == Some(function) && a.float.is_some())
            .and_then(|a| a.float)
    }

    /// An unwinding assertion (`--unwinding-assertions`) failed: the loop
    /// bound is too small, not a bug that was proved.
    pub fn is_unwinding(&self) -> bool {
        self.id.contains(".unwind.") || self.description.starts_with("unwinding assertion")
    }
}

#[derive(Debug, Clone)]
pub struct RunOutcome {
    pub status: RunStatus,
    pub properties: Vec<Property>,
    pub seconds: f64,
    /// Error and warning messages CBMC printed (for reasons).
    pub messages: Vec<String>,
}

impl RunOutcome {
    /// Every property proved: the only outcome that can contribute to SAFE.
    pub fn proved(&self) -> bool {
        matches!(&self.status, RunStatus::Exited { code: 0, cprover_status: Some(s) } if s == "success")
            && !self.properties.is_empty()
            && self
                .properties
                .iter()
                .all(|p| p.status == PropertyStatus::Success)
    }

    /// The refuted properties, when CBMC completed with a refutation.
    pub fn failures(&self) -> Vec<&Property> {
        match &self.status {
            RunStatus::Exited { code: 10, .. } => self
                .properties
                .iter()
                .filter(|p| p.status == PropertyStatus::Failure)
                .collect(),
            _ => vec![],
        }
    }

    /// Why this run neither proved nor refuted (None if it did one of them).
    pub fn problem(&self) -> Option<String> {
        if self.proved() || !self.failures().is_empty() {
            return None;
        }
        let msg = self
            .messages
            .iter()
            .rev()
            .take(3)
            .cloned()
            .collect::<Vec<_>>()
            .join(" | ");
        let with = |s: String| {
            if msg.is_empty() {
                s
            } else {
                format!("{s}: {msg}")
            }
        };
        Some(match &self.status {
            RunStatus::Timeout => format!("CBMC timed out after {:.1} s", self.seconds),
            RunStatus::Cancelled => "CBMC was stopped (the job was already decided)".into(),
            RunStatus::OutOfMemory => "CBMC ran out of memory".into(),
            RunStatus::Crashed(m) => with(format!("CBMC crashed ({m})")),
            RunStatus::Garbled(m) => format!("CBMC output did not parse ({m})"),
            RunStatus::Exited {
                code,
                cprover_status,
            } => {
                if self.properties.is_empty() {
                    with(format!(
                        "CBMC exited with code {code} and reported no properties"
                    ))
                } else if let Some(p) = self.properties.iter().find(|p| {
                    !matches!(p.status, PropertyStatus::Success | PropertyStatus::Failure)
                }) {
                    format!(
                        "CBMC could not decide property {} ({})",
                        p.id, p.description
                    )
                } else {
                    with(format!(
                        "CBMC exited with code {code}, status {cprover_status:?}"
                    ))
                }
            }
        })
    }
}

#[derive(Deserialize)]
struct RawProperty {
    property: String,
    #[serde(default)]
    description: String,
    status: String,
    #[serde(default)]
    trace: Vec<serde_json::Value>,
}

fn parse_assignment(step: &serde_json::Value) -> Option<Assignment> {
    if step.get("stepType")?.as_str()? != "assignment" {
        return None;
    }
    let lhs = step.get("lhs")?.as_str()?.to_string();
    let function = step
        .get("sourceLocation")
        .and_then(|l| l.get("function"))
        .and_then(|f| f.as_str())
        .map(String::from);
    let value = step.get("value")?;
    let name = value.get("name").and_then(|n| n.as_str()).unwrap_or("");
    let binary = value.get("binary").and_then(|b| b.as_str());
    let (mut float, mut int) = (None, None);
    if let Some(bits) = binary {
        match (name, bits.len()) {
            ("float", 64) => float = u64::from_str_radix(bits, 2).ok().map(f64::from_bits),
            ("float", 32) => {
                float = u32::from_str_radix(bits, 2)
                    .ok()
                    .map(|b| f32::from_bits(b) as f64)
            }
            ("integer", _) => {
                int = value
                    .get("data")
                    .and_then(|d| d.as_str())
                    .and_then(|d| d.parse().ok())
            }
            _ => {}
        }
    }
    Some(Assignment {
        lhs,
        function,
        float,
        int,
    })
}

/// The [`RunOutcome`] of a CBMC process that ended with exit `code` (or was
/// killed by `signal` when `code` is `None`) and printed `stdout`/`stderr`:
/// the output parser on its own, for the fuzz tests (tests/integration/bad_input.rs).
pub fn parse_run(code: Option<i32>, signal: i32, stdout: &[u8], stderr: &[u8]) -> RunOutcome {
    let kind = code.map_or(Exit::Signal(signal), Exit::Code);
    interpret(kind, stdout, stderr, 0.0)
}

/// Turn CBMC's exit and output into a [`RunOutcome`] (pure; unit-tested).
fn interpret(kind: Exit, stdout: &[u8], stderr: &[u8], seconds: f64) -> RunOutcome {
    let text = String::from_utf8_lossy(stdout);
    let errtext = String::from_utf8_lossy(stderr);
    let oom_text = |t: &str| {
        t.contains("bad_alloc") || t.contains("Out of memory") || t.contains("out of memory")
    };
    let mut messages: Vec<String> = errtext
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(String::from)
        .collect();
    let done = |status, properties, messages| RunOutcome {
        status,
        properties,
        seconds,
        messages,
    };
    if kind == Exit::Timeout {
        return done(RunStatus::Timeout, vec![], messages);
    }
    if kind == Exit::Cancelled {
        return done(RunStatus::Cancelled, vec![], messages);
    }
    let parsed: Result<Vec<serde_json::Value>, _> = serde_json::from_str(&text);
    let items = match parsed {
        Ok(items) => items,
        Err(e) => {
            let status = if oom_text(&text) || oom_text(&errtext) {
                RunStatus::OutOfMemory
            } else if let Exit::Signal(s) = kind {
                RunStatus::Crashed(format!("killed by signal {s}"))
            } else {
                RunStatus::Garbled(format!("{e}; {kind}"))
            };
            return done(status, vec![], messages);
        }
    };
    let mut properties = Vec::new();
    let mut cprover_status = None;
    for item in &items {
        if let Some(t) = item.get("messageText").and_then(|t| t.as_str()) {
            let ty = item
                .get("messageType")
                .and_then(|t| t.as_str())
                .unwrap_or("");
            if ty == "ERROR" || ty == "WARNING" {
                messages.push(t.to_string());
            }
        }
        if let Some(s) = item.get("cProverStatus").and_then(|s| s.as_str()) {
            cprover_status = Some(s.to_string());
        }
        if let Some(res) = item.get("result") {
            let raw: Vec<RawProperty> = match serde_json::from_value(res.clone()) {
                Ok(r) => r,
                Err(e) => {
                    return done(
                        RunStatus::Garbled(format!("result list: {e}")),
                        vec![],
                        messages,
                    )
                }
            };
            for p in raw {
                let status = match p.status.as_str() {
                    "SUCCESS" => PropertyStatus::Success,
                    "FAILURE" => PropertyStatus::Failure,
                    o => PropertyStatus::Other(o.to_string()),
                };
                let trace = p.trace.iter().filter_map(parse_assignment).collect();
                properties.push(Property {
                    id: p.property,
                    description: p.description,
                    status,
                    trace,
                });
            }
        }
    }
    let status = match kind {
        Exit::Code(code) => {
            if code != 0 && code != 10 && messages.iter().any(|m| oom_text(m)) {
                RunStatus::OutOfMemory
            } else {
                RunStatus::Exited {
                    code,
                    cprover_status,
                }
            }
        }
        Exit::Signal(s) => {
            if oom_text(&errtext) {
                RunStatus::OutOfMemory
            } else {
                RunStatus::Crashed(format!("killed by signal {s}"))
            }
        }
        Exit::Timeout | Exit::Cancelled => unreachable!(),
    };
    done(status, properties, messages)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn versions() {
        assert_eq!(parse_version("6.6.0 (cbmc-6.6.0)\n"), Some((6, 6, 0)));
        assert_eq!(parse_version("5.95.1"), Some((5, 95, 1)));
        assert_eq!(parse_version("5.12"), Some((5, 12, 0)));
        assert_eq!(parse_version("garbage"), None);
        assert!((5, 12, 0) < MIN_VERSION && (6, 6, 0) >= MIN_VERSION);
    }

    #[test]
    fn probe_reports_missing_old_and_broken_binaries() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let e = Cbmc::probe(&dir.path().join("nope"), "PORTCHECK_CBMC")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("nope") && e.contains("cargo portcheck setup"),
            "{e}"
        );
        let old = dir.path().join("cbmc");
        std::fs::write(&old, "#!/bin/sh\necho '5.12.0 (cbmc-5.12.0)'\n").unwrap();
        std::fs::set_permissions(&old, std::fs::Permissions::from_mode(0o755)).unwrap();
        let e = Cbmc::probe(&old, "PATH").unwrap_err().to_string();
        assert!(
            e.contains("5.12.0") && e.contains(">= 5.95.0") && e.contains("cargo portcheck setup"),
            "{e}"
        );
        let e = CbmcError::NotFound {
            tried: vec!["PORTCHECK_CBMC (unset)".into()],
        }
        .to_string();
        assert!(
            e.contains("not found") && e.contains("PORTCHECK_CBMC"),
            "{e}"
        );
    }

    const OK: &str = r#"[{"program":"CBMC 6.6.0"},
      {"result":[{"property":"h.assertion.1","description":"portcheck.upper","status":"SUCCESS"}]},
      {"cProverStatus":"success"}]"#;

    #[test]
    fn only_a_clean_run_is_proved() {
        let ok = interpret(Exit::Code(0), OK.as_bytes(), b"", 0.1);
        assert!(ok.proved() && ok.problem().is_none());
        // Same JSON, wrong exit code / signal / timeout / truncated / empty.
        assert!(!interpret(Exit::Code(6), OK.as_bytes(), b"", 0.1).proved());
        assert!(!interpret(Exit::Signal(9), OK.as_bytes(), b"", 0.1).proved());
        let t = interpret(Exit::Timeout, OK.as_bytes(), b"", 0.1);
        assert!(!t.proved() && t.problem().unwrap().contains("timed out"));
        let g = interpret(Exit::Code(0), &OK.as_bytes()[..OK.len() - 5], b"", 0.1);
        assert!(matches!(g.status, RunStatus::Garbled(_)) && !g.proved());
        let none = interpret(Exit::Code(0), br#"[{"cProverStatus":"success"}]"#, b"", 0.1);
        assert!(!none.proved() && none.problem().unwrap().contains("no properties"));
        let oom = interpret(
            Exit::Code(6),
            b"",
            b"terminate called after throwing std::bad_alloc",
            0.1,
        );
        assert_eq!(oom.status, RunStatus::OutOfMemory);
        let unk = OK.replace("\"SUCCESS\"", "\"UNKNOWN\"");
        assert!(!interpret(Exit::Code(0), unk.as_bytes(), b"", 0.1).proved());
    }

    #[test]
    fn traces_read_exact_doubles() {
        let json = r#"[{"result":[{"property":"p.1","description":"d","status":"FAILURE","trace":[
          {"stepType":"assignment","lhs":"pc_z0","sourceLocation":{"function":"portcheck_harness"},
           "value":{"name":"float","width":64,"data":"0.1","binary":"0011111110111001100110011001100110011001100110011001100110011010"}}]}]},
          {"cProverStatus":"failure"}]"#;
        let r = interpret(Exit::Code(10), json.as_bytes(), b"", 0.1);
        let f = r.failures();
        assert_eq!(f.len(), 1);
        assert_eq!(f[0].last_double("portcheck_harness", "pc_z0"), Some(0.1));
        assert!(r.problem().is_none() && !r.proved());
    }
}
