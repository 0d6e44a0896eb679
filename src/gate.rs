//! The build-time gate: `cargo build` of a controller crate fails when its
//! controller is not proved safe on every VHC of its own
//! `[package.metadata.portcheck]` table (docs/build-gate.md).
//!
//! The crate adds portcheck as a build-dependency and calls it from `build.rs`:
//!
//! ```ignore
//! // build.rs (a build script's `main`)
//! fn main() {
//!     portcheck::gate::main();
//! }
//! ```
//!
//! or, to set options, `Gate::from_env()?.timeout_s(120.0).run()`. The gate
//! plans and runs the same jobs on the same engine as `cargo portcheck check`
//! ([`crate::run::plan::plan`], [`crate::run::session::run`], [`crate::run::engine::Checker`]),
//! prints each verdict once (a `cargo:warning=` line for a job the build
//! passes with, the error for one that fails it), `cargo:rerun-if-changed=`
//! for every input of a verdict, and answers unchanged jobs from the verdict
//! cache. UNSAFE always fails the build; INCONCLUSIVE fails it too unless
//! `allow-inconclusive = true` in `[package.metadata.portcheck.gate]` or
//! `PORTCHECK_GATE_ALLOW_INCONCLUSIVE=1` (it still warns).

use crate::cbmc::Cbmc;
use crate::config::vhc::ObjectClass;
use crate::controller::metadata::{self, Controller, MetadataError};
use crate::results::{Record, Results};
use crate::run::engine::{Checker, EngineError, EngineOptions};
use crate::run::plan::{self, Filter, PlanError, Progress};
use crate::run::session::{self, SessionOptions};
use std::path::{Path, PathBuf};

/// `1`/`true`/`yes` lets INCONCLUSIVE verdicts pass the build (`0`/`false`/`no`: they fail it).
pub const ENV_ALLOW_INCONCLUSIVE: &str = "PORTCHECK_GATE_ALLOW_INCONCLUSIVE";
/// `skip` builds without checking (one warning says so); anything else is an error.
pub const ENV_GATE: &str = "PORTCHECK_GATE";
/// Environment the gate's verdicts depend on: a change re-runs the build script.
const ENV_INPUTS: &[&str] = &[
    ENV_ALLOW_INCONCLUSIVE,
    ENV_GATE,
    "PORTCHECK_CBMC",
    "CC",
    "LIBCLANG_PATH",
];

#[derive(Debug, thiserror::Error)]
pub enum GateError {
    #[error(
        "{0} is not set: the build-time gate runs from a build script (build.rs), where cargo sets it; \
         outside a build use `cargo portcheck check`"
    )]
    NotInBuildScript(&'static str),
    #[error("{var}={value:?}: expected {expected}")]
    Env {
        var: &'static str,
        value: String,
        expected: &'static str,
    },
    #[error(
        "{0}: the gate checks C entry points and networks; a Rust entry point is part of the crate being built \
         and cannot be checked from its own build script: run `cargo portcheck check` (e.g. in CI) instead"
    )]
    RustEntry(PathBuf),
    #[error(transparent)]
    Metadata(#[from] MetadataError),
    #[error(transparent)]
    Plan(#[from] PlanError),
    #[error(transparent)]
    Engine(#[from] EngineError),
    /// Some job is UNSAFE (or INCONCLUSIVE and that is not allowed).
    #[error("{0}")]
    Verdicts(String),
}

/// The gate of one controller crate, set up from a build script's environment.
#[derive(Debug, Clone)]
pub struct Gate {
    package: String,
    manifest: PathBuf,
    target_dir: PathBuf,
    options: EngineOptions,
    jobs: Option<usize>,
    filter: Filter,
    allow_inconclusive: Option<bool>,
    /// `allow_inconclusive` came from the environment.
    env_allow: bool,
    skip: bool,
    /// A CBMC binary given to [`Gate::cbmc`] (else [`crate::run::engine::locate`]).
    cbmc: Option<PathBuf>,
}

/// What the gate found (the build passes iff `passed`).
#[derive(Debug, Clone)]
pub struct GateOutcome {
    pub results: Results,
    pub passed: bool,
    /// INCONCLUSIVE verdicts pass (table, builder or environment).
    pub allow_inconclusive: bool,
    /// Where the results were kept for `cargo portcheck explain --results FILE`.
    pub results_file: PathBuf,
}

fn env(var: &'static str) -> Result<String, GateError> {
    std::env::var(var).map_err(|_| GateError::NotInBuildScript(var))
}

fn flag(var: &'static str) -> Result<Option<bool>, GateError> {
    match std::env::var(var) {
        Err(_) => Ok(None),
        Ok(v) => match v.trim().to_ascii_lowercase().as_str() {
            "" => Ok(None),
            "1" | "true" | "yes" => Ok(Some(true)),
            "0" | "false" | "no" => Ok(Some(false)),
            _ => Err(GateError::Env {
                var,
                value: v,
                expected: "1/true/yes or 0/false/no",
            }),
        },
    }
}

/// `<target>/<profile>` from `OUT_DIR` (`<target>/<profile>/build/<pkg>-<hash>/out`):
/// the gate's files and verdict cache outlive a changed build script there.
/// Any other layout: `OUT_DIR` itself (the cache then starts empty more often).
fn profile_dir(out_dir: &Path) -> PathBuf {
    match out_dir.ancestors().nth(2) {
        Some(build) if build.file_name().is_some_and(|n| n == "build") => build
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_else(|| out_dir.to_path_buf()),
        _ => out_dir.to_path_buf(),
    }
}

/// One `cargo:` line: newlines would end the directive early.
fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

impl Gate {
    /// The gate of the package whose build script is running (`CARGO_PKG_NAME`,
    /// `CARGO_MANIFEST_DIR`, `OUT_DIR`).
    pub fn from_env() -> Result<Gate, GateError> {
        let package = env("CARGO_PKG_NAME")?;
        let dir = PathBuf::from(env("CARGO_MANIFEST_DIR")?);
        let out = PathBuf::from(env("OUT_DIR")?);
        let skip = match std::env::var(ENV_GATE) {
            Err(_) => false,
            Ok(v) if v.is_empty() || v == "on" => false,
            Ok(v) if v == "skip" => true,
            Ok(v) => {
                return Err(GateError::Env {
                    var: ENV_GATE,
                    value: v,
                    expected: "`skip` (build without checking) or unset",
                })
            }
        };
        let allow_inconclusive = flag(ENV_ALLOW_INCONCLUSIVE)?;
        Ok(Gate {
            package,
            manifest: dir.join("Cargo.toml"),
            target_dir: profile_dir(&out),
            options: EngineOptions::default(),
            jobs: None,
            filter: Filter::default(),
            allow_inconclusive,
            env_allow: allow_inconclusive.is_some(),
            skip,
            cbmc: None,
        })
    }

    /// The gate of a given manifest with its files under `target_dir` (tests,
    /// tools); unlike [`Gate::from_env`] it reads no `PORTCHECK_GATE*` variable.
    pub fn new(package: &str, manifest: &Path, target_dir: &Path) -> Gate {
        Gate {
            package: package.into(),
            manifest: manifest.into(),
            target_dir: target_dir.into(),
            options: EngineOptions::default(),
            jobs: None,
            filter: Filter::default(),
            allow_inconclusive: None,
            env_allow: false,
            skip: false,
            cbmc: None,
        }
    }

    /// Per CBMC run (default: the table's `timeout-s`, else 300 s).
    pub fn timeout_s(mut self, seconds: f64) -> Gate {
        self.options.timeout_s = Some(seconds);
        self
    }

    /// All check options at once (as `cargo portcheck check` flags).
    pub fn options(mut self, options: EngineOptions) -> Gate {
        self.options = options;
        self
    }

    /// Check with this CBMC binary instead of the one `PORTCHECK_CBMC`,
    /// `PATH` or the provisioned prefix give (without touching the
    /// process environment, which other threads may read).
    pub fn cbmc(mut self, path: &Path) -> Gate {
        self.cbmc = Some(path.into());
        self
    }

    /// Jobs at once (default: the number of cores).
    pub fn jobs(mut self, n: usize) -> Gate {
        self.jobs = Some(n.max(1));
        self
    }

    /// Only this VHC (repeatable; default: every VHC of the table).
    pub fn vhc(mut self, name: &str) -> Gate {
        self.filter.vhc.push(name.into());
        self
    }

    /// Only this object class.
    pub fn class(mut self, class: ObjectClass) -> Gate {
        self.filter.class = Some(class);
        self
    }

    /// Let INCONCLUSIVE pass (overrides the table; with [`Gate::from_env`] a
    /// set `PORTCHECK_GATE_ALLOW_INCONCLUSIVE` overrides this).
    pub fn allow_inconclusive(mut self, yes: bool) -> Gate {
        if !self.env_allow {
            self.allow_inconclusive = Some(yes);
        }
        self
    }

    /// Check, print the `cargo:` lines, and say whether the build may pass.
    /// `Err` is an input or tool error (the build must fail too); a failing
    /// verdict is `Ok` with `passed == false` (see [`Gate::check`]).
    pub fn run(&self) -> Result<GateOutcome, GateError> {
        println!("cargo:rerun-if-changed={}", self.manifest.display());
        for var in ENV_INPUTS {
            println!("cargo:rerun-if-env-changed={var}");
        }
        let mut c: Controller = metadata::read(&self.package, &self.manifest)?;
        c.target_dir = self.target_dir.clone();
        for p in inputs(&c) {
            println!("cargo:rerun-if-changed={}", p.display());
        }
        if c.rust.is_some() {
            return Err(GateError::RustEntry(self.manifest.clone()));
        }
        let results_file = session::last_results_path(&self.target_dir);
        if self.skip {
            println!(
                "cargo:warning=portcheck: {ENV_GATE}=skip: {} is built WITHOUT checking its controller",
                c.package
            );
            return Ok(GateOutcome {
                results: Results::new(vec![], None),
                passed: true,
                allow_inconclusive: true,
                results_file,
            });
        }
        let planned = plan::plan(std::slice::from_ref(&c), &self.filter)?;
        // Safe sets are found beside their VHC files: watch those too.
        // ... and every header the sources and adapters include, wherever it lives.
        let mut watched: Vec<PathBuf> = Vec::new();
        for j in &planned {
            // A compiler that cannot list them: the sources' directories, whole.
            let included = j.subject.c_unit().map_or_else(Vec::new, |unit| {
                crate::run::cache::included(unit).unwrap_or_else(|| {
                    let dirs = unit.sources.iter().filter_map(|s| s.parent());
                    dirs.map(Path::to_path_buf).collect()
                })
            });
            for p in std::iter::once(j.set_path.clone()).chain(included) {
                if !watched.contains(&p) {
                    println!("cargo:rerun-if-changed={}", p.display());
                    watched.push(p);
                }
            }
        }
        let planned: Vec<(usize, plan::Planned)> = planned.into_iter().enumerate().collect();
        let engine = match &self.cbmc {
            Some(p) => Checker::on(
                Cbmc::probe(p, "Gate::cbmc").map_err(EngineError::from)?,
                &self.options,
            ),
            None => Checker::new(&self.options)?,
        };
        let version = crate::run::plan::Engine::version(&engine);
        let opts = SessionOptions {
            no_cache: false,
            jobs: self.jobs,
            // Each verdict is printed once, below: no progress line per job.
            progress: Progress::Quiet,
        };
        let records = session::run(std::slice::from_ref(&c), &planned, engine, &opts, |s| {
            eprintln!(
                "portcheck gate: {} job(s), {} answered from the cache, {} to check on {}",
                s.jobs, s.cached, s.to_check, s.engine
            );
        });
        let results = Results::new(records, Some(version));
        if let Some(dir) = results_file.parent() {
            let _ = std::fs::create_dir_all(dir);
        }
        if let Err(e) = std::fs::write(&results_file, results.to_json()) {
            println!(
                "cargo:warning=portcheck: cannot keep the results in {}: {e}",
                results_file.display()
            );
        }
        let allow = self.allow_inconclusive.unwrap_or(c.gate.allow_inconclusive);
        // A job that fails the build is printed once, in the error ([`Gate::check`]).
        for r in results.jobs.iter().filter(|r| passes(r, allow)) {
            println!("cargo:warning={}", one_line(&verdict_line(r)));
        }
        let passed = results.jobs.iter().all(|r| passes(r, allow));
        Ok(GateOutcome {
            results,
            passed,
            allow_inconclusive: allow,
            results_file,
        })
    }

    /// [`Gate::run`], and an error naming every failing job when the build must fail.
    pub fn check(&self) -> Result<GateOutcome, GateError> {
        let out = self.run()?;
        if out.passed {
            return Ok(out);
        }
        let allow = out.allow_inconclusive;
        let failing: Vec<String> = out
            .results
            .jobs
            .iter()
            .filter(|r| !passes(r, allow))
            .map(|r| format!("  {}", one_line(&verdict_line(r))))
            .collect();
        let first = out
            .results
            .jobs
            .iter()
            .find(|r| r.verdict != "SAFE")
            .map(Record::id)
            .unwrap_or_default();
        Err(GateError::Verdicts(format!(
            "portcheck build-time gate: the controller of `{}` is not proved safe on {} job(s):\n{}\n\
             Counterexamples: `cargo portcheck explain --results {} {first}`. Fix the controller; INCONCLUSIVE \
             (timeouts, tool failures) passes only with {ENV_ALLOW_INCONCLUSIVE}=1 or `allow-inconclusive = true` \
             in [package.metadata.portcheck.gate] (`cargo portcheck docs build-gate`).",
            self.package,
            failing.len(),
            failing.join("\n"),
            out.results_file.display(),
        )))
    }
}

/// A job the build passes with: SAFE, or INCONCLUSIVE when allowed.
fn passes(r: &Record, allow_inconclusive: bool) -> bool {
    r.verdict == "SAFE" || (allow_inconclusive && r.verdict == "INCONCLUSIVE")
}

/// `portcheck: <job label>: VERDICT [(cached)] [reason]`.
fn verdict_line(r: &Record) -> String {
    let mut s = format!(
        "portcheck: {} {} {} [{}]: {}",
        r.controller,
        r.vhc,
        r.class,
        r.params.label(),
        r.verdict
    );
    if r.cached {
        s.push_str(" (cached)");
    }
    if let Some(reason) = &r.reason {
        s.push_str(": ");
        s.push_str(reason);
    }
    s.push_str(&format!(" [{}]", r.id()));
    s
}

/// Every file a verdict of the crate depends on that cargo should watch:
/// the header, sources and include directories, the VHC files and the ODD
/// files they extend. (The safe sets are added once the jobs are planned.)
fn inputs(c: &Controller) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = Vec::new();
    if !c.header.as_os_str().is_empty() {
        v.push(c.header.clone());
    }
    v.extend(c.sources.iter().cloned());
    // A directory: cargo watches every file below it.
    v.extend(c.include_dirs.iter().cloned());
    for f in &c.vhc {
        v.push(f.clone());
        if let Some(odd) = odd_file(f) {
            v.push(odd);
        }
    }
    v.dedup();
    v
}

/// The `odd = "..."` file a VHC file extends (relative to it), if it names one.
fn odd_file(vhc_file: &Path) -> Option<PathBuf> {
    let text = std::fs::read_to_string(vhc_file).ok()?;
    let t: toml::Table = toml::from_str(&text).ok()?;
    let odd = t.get("odd")?.as_str()?;
    Some(vhc_file.parent().unwrap_or(Path::new(".")).join(odd))
}

/// The whole gate for a `build.rs`: check, and on a failing verdict or an
/// error print what to do and exit with status 1 (cargo then fails the build).
pub fn main() {
    let result = Gate::from_env().and_then(|g| g.check());
    if let Err(e) = result {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profile_dir_of_cargo_layouts() {
        assert_eq!(
            profile_dir(Path::new("/t/target/debug/build/acc-0123/out")),
            Path::new("/t/target/debug")
        );
        assert_eq!(
            profile_dir(Path::new(
                "/t/target/x86_64-unknown-linux-gnu/release/build/a-1/out"
            )),
            Path::new("/t/target/x86_64-unknown-linux-gnu/release")
        );
        assert_eq!(profile_dir(Path::new("/odd/out")), Path::new("/odd/out"));
    }

    #[test]
    fn warnings_stay_on_one_line() {
        assert_eq!(one_line("a\nb  c\r\n"), "a b c");
    }
}
