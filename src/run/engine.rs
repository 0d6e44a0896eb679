//! The production engine: the CBMC checker for C entry points, the interval
//! branch and bound (and Kani, when installed) for Rust entry points, the
//! three-step check for networks. `cargo portcheck` and the build-time gate
//! ([`crate::gate`]) both run jobs on it, so they give the same verdicts.

use crate::cbmc::{Cbmc, CbmcError};
use crate::check::{CheckOptions, Job};
use crate::run::cache::RunKey;
use crate::run::pieces::per_piece;
use crate::run::plan::{Engine, Outcome, Planned, Subject};
use crate::safeset::union::Reach;
use crate::safeset::SafeSet;
use std::path::PathBuf;
use std::time::Duration;

#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    #[error(
        "PORTCHECK_CBMC={0} does not exist: point it at a cbmc binary (>= 5.95) or unset it to search PATH; \
         provision CBMC with `cargo portcheck setup`"
    )]
    MissingCbmc(PathBuf),
    #[error(transparent)]
    Cbmc(#[from] CbmcError),
}

/// The check options a user can set (`cargo portcheck check` flags).
#[derive(Debug, Clone, PartialEq)]
pub struct EngineOptions {
    /// Per CBMC run in seconds (overrides the table's `timeout-s`).
    pub timeout_s: Option<f64>,
    pub unwind: u32,
    pub solver: Option<String>,
    pub falsify_samples: usize,
}

impl Default for EngineOptions {
    fn default() -> Self {
        EngineOptions {
            timeout_s: None,
            unwind: DEFAULT_UNWIND,
            solver: None,
            falsify_samples: DEFAULT_FALSIFY_SAMPLES,
        }
    }
}

/// Defaults of `--unwind` and `--falsify-samples`.
pub const DEFAULT_UNWIND: u32 = 64;
pub const DEFAULT_FALSIFY_SAMPLES: usize = 2000;

/// Default per-CBMC-run timeout when neither `--timeout` nor `timeout-s` is given.
pub const DEFAULT_TIMEOUT_S: f64 = 300.0;
/// Default tolerance when the table gives none.
pub const DEFAULT_TOL: f64 = 1e-9;

#[derive(Debug, Clone)]
pub struct Checker {
    cbmc: Cbmc,
    timeout: Option<Duration>,
    /// `timeout` as given, for the cache key.
    timeout_s: Option<f64>,
    threads: usize,
    unwind: u32,
    solver: Option<String>,
    falsify_samples: usize,
}

impl Checker {
    /// CBMC threads per job.
    pub fn with_threads(self, threads: usize) -> Checker {
        Checker { threads, ..self }
    }

    pub fn version_line(&self) -> String {
        format!("cbmc {} ({})", self.version(), self.cbmc.path.display())
    }
}

impl Engine for Checker {
    fn version(&self) -> String {
        let (a, b, c) = self.cbmc.version;
        format!("{a}.{b}.{c}")
    }
    fn run(&self, job: &Planned, progress: &(dyn Fn(&str) + Sync)) -> Outcome {
        let timeout = self
            .timeout
            .or(job.timeout_s.map(Duration::from_secs_f64))
            .unwrap_or(Duration::from_secs_f64(DEFAULT_TIMEOUT_S));
        let opts = CheckOptions {
            cbmc: self.cbmc.clone(),
            timeout,
            threads: self.threads,
            unwind: self.unwind,
            solver: self.solver.clone(),
            tol: job.tolerance.unwrap_or(DEFAULT_TOL),
            falsify_samples: self.falsify_samples,
            work_dir: job.work_dir.clone(),
        };
        let (unit, supervisor) = match &job.subject {
            Subject::Network { .. } if matches!(job.reach, Reach::Union(_)) => {
                return Outcome {
                    consequence: None,
                    verdict: portcheck_results::verdict::Verdict::Inconclusive {
                        reason: crate::safeset::refusal(
                            match &job.reach {
                                Reach::Union(p) => p.len(),
                                Reach::Itself => 1,
                            },
                            "the network verifier",
                        ),
                    },
                    seconds: 0.0,
                    cbmc_runs: 0,
                    cells: 0,
                    notes: vec![],
                }
            }
            Subject::Network { manifest, .. } => return self.run_network(job, manifest, timeout),
            Subject::Rust(driver) => {
                return per_piece(job, opts.tol, progress, |set, reach, progress| {
                    self.run_rust(job, set, reach, driver, timeout, opts.tol, progress)
                })
            }
            Subject::C { unit, supervisor } => (unit, supervisor),
        };
        per_piece(job, opts.tol, progress, |set, reach, progress| {
            let j = Job {
                unit: unit.clone(),
                model: job.model.clone(),
                set: set.clone(),
                reach: reach.clone(),
                params: job.params.clone(),
                supervisor: supervisor.clone(),
            };
            let r = crate::goto::check(&j, &opts, progress);
            Outcome {
                consequence: None,
                verdict: r.verdict,
                seconds: r.seconds,
                cbmc_runs: r.cbmc_runs,
                cells: r.cells,
                notes: r.notes,
            }
        })
    }
}

impl Checker {
    /// A Rust entry point: the interval branch and bound (generic entry
    /// points) after falsification; Kani, when installed, for what the
    /// branch and bound leaves undecided.
    #[allow(clippy::too_many_arguments)]
    fn run_rust(
        &self,
        job: &Planned,
        set: &SafeSet,
        reach: &Reach,
        driver: &crate::rust::driver::Driver,
        timeout: Duration,
        tol: f64,
        progress: &(dyn Fn(&str) + Sync),
    ) -> Outcome {
        use crate::rust::bnb::{self, BnbJob, BnbOptions};
        use portcheck_results::verdict::Verdict;
        let t0 = std::time::Instant::now();
        let opts = BnbOptions {
            threads: self.threads,
            tol,
            falsify_samples: self.falsify_samples,
            // One controller call or one box: seconds at most, unless it hangs.
            timeout: timeout.min(Duration::from_secs(10)),
            ..BnbOptions::default()
        };
        let bj = BnbJob {
            driver: driver.clone(),
            model: job.model.clone(),
            set: set.clone(),
            reach: reach.clone(),
            params: job.params.clone(),
        };
        let r = bnb::check(&bj, &opts, progress);
        let mut notes = r.notes;
        let mut verdict = r.verdict;
        if matches!(verdict, Verdict::Inconclusive { .. })
            && driver.refused.is_none()
            && crate::rust::kani::available()
        {
            progress("kani: running the closed-loop harness");
            let text = crate::rust::kani::harness(
                &driver.function,
                &job.model,
                set,
                &job.params,
                self.unwind,
            );
            let k = crate::rust::kani::run(&driver.dir, &text, timeout);
            notes.push(format!("kani: {}", k.label()));
            if k == Verdict::Safe {
                verdict = k;
            } else if let (Verdict::Inconclusive { reason }, Verdict::Inconclusive { reason: kr }) =
                (&verdict, &k)
            {
                verdict = Verdict::Inconclusive {
                    reason: format!("{reason}; {kr}"),
                };
            }
        }
        Outcome {
            consequence: None,
            verdict,
            seconds: t0.elapsed().as_secs_f64(),
            cbmc_runs: 0,
            cells: r.cells,
            notes,
        }
    }

    /// The three-step network check (integration, CBMC on the deployment
    /// code with the reduced network, the exact verifier): SAFE only if all three are.
    fn run_network(&self, job: &Planned, manifest: &std::path::Path, timeout: Duration) -> Outcome {
        use crate::network::three_step::{cbmc_code_check, three_step, NetworkCrate};
        use crate::network::verify::NetVerifyOptions;
        let t0 = std::time::Instant::now();
        let net = match NetworkCrate::load(manifest) {
            Ok(n) => n,
            Err(e) => {
                return Outcome {
                    consequence: None,
                    verdict: portcheck_results::verdict::Verdict::Inconclusive {
                        reason: format!("network table: {e}"),
                    },
                    seconds: t0.elapsed().as_secs_f64(),
                    cbmc_runs: 0,
                    cells: 0,
                    notes: vec![],
                }
            }
        };
        let engine = cbmc_code_check(
            self.cbmc.clone(),
            job.set.clone(),
            self.unwind,
            timeout,
            job.work_dir.join("cbmc"),
        );
        let opts = NetVerifyOptions {
            timeout,
            ..NetVerifyOptions::default()
        };
        let r = three_step(
            &net.job(&job.model, &job.set, &job.params, &job.work_dir, opts),
            Some(&engine),
        );
        let step = |name: &str, s: &crate::network::three_step::StepOutcome| {
            format!(
                "{name}: {} in {:.2} s {}",
                s.verdict.label(),
                s.seconds,
                s.note
            )
        };
        Outcome {
            consequence: None,
            verdict: r.verdict,
            seconds: t0.elapsed().as_secs_f64(),
            cbmc_runs: 1,
            cells: 0,
            notes: vec![
                step("step 1 (integration)", &r.integration),
                step("step 2 (CBMC, reduced network)", &r.code_level),
                format!(
                    "step 3 (verifier): {} in {:.2} s",
                    r.verifier.verdict.label(),
                    r.verifier.stats.seconds
                ),
            ],
        }
    }
}

impl Checker {
    /// The checker on the CBMC [`locate`] finds, one CBMC thread per job.
    pub fn new(opts: &EngineOptions) -> Result<Checker, EngineError> {
        Ok(Checker::on(locate()?, opts))
    }

    /// The checker on a given CBMC (not the one [`locate`] finds).
    pub fn on(cbmc: Cbmc, opts: &EngineOptions) -> Checker {
        Checker {
            cbmc,
            timeout: opts.timeout_s.map(Duration::from_secs_f64),
            timeout_s: opts.timeout_s,
            threads: 1,
            unwind: opts.unwind,
            solver: opts.solver.clone(),
            falsify_samples: opts.falsify_samples,
        }
    }

    /// What every job of a run on this checker shares in its cache key.
    pub fn run_key(&self) -> RunKey {
        RunKey {
            cbmc_version: self.version(),
            cc_version: crate::run::cache::cc_version(),
            timeout_s: self.timeout_s,
            unwind: self.unwind,
            solver: self.solver.clone(),
            falsify_samples: self.falsify_samples,
        }
    }
}

/// CBMC as [`Cbmc::locate`] finds it; an explicitly set PORTCHECK_CBMC that
/// does not exist is an error, not a reason to look elsewhere.
pub fn locate() -> Result<Cbmc, EngineError> {
    if let Some(p) = std::env::var_os("PORTCHECK_CBMC").filter(|p| !p.is_empty()) {
        let p = PathBuf::from(p);
        if !p.is_file() {
            return Err(EngineError::MissingCbmc(p));
        }
    }
    Ok(Cbmc::locate()?)
}

/// `cargo portcheck doctor`'s CBMC line: usable?, and what was found.
pub fn doctor_cbmc() -> (bool, String) {
    match locate() {
        Ok(c) => {
            let (x, y, z) = c.version;
            (
                true,
                format!(
                    "ok: {} (CBMC {x}.{y}.{z}, found via {})",
                    c.path.display(),
                    c.source
                ),
            )
        }
        Err(e) => (false, format!("NOT usable: {e}")),
    }
}
