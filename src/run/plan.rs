//! Orchestration: every (controller x VHC file x class x parameter
//! combination) becomes one job with its safe set, model and generated
//! adapter; jobs run in parallel on an [`Engine`] with a progress line, and
//! come back as report records.
//!
//! Everything that can be wrong with the input is found in [`plan`], before
//! the first check starts (exit 1, DESIGN.md section 4).

use crate::check::contract::Contract;
use crate::config::model::Model;
use crate::config::vhc::{self, ObjectClass, Vhc};
use crate::controller::metadata::Controller;
use crate::controller::{adapter, prototype};
use crate::controller::{CUnit, Params};
use crate::results::Record;
use crate::rust::driver::Driver;
use crate::safeset::union::{Reach, SafeUnion};
use crate::safeset::{self, SafeSet};
use portcheck_results::verdict::Verdict;
use rayon::prelude::*;
use std::io::Write;
use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct PlanError(pub String);

impl PlanError {
    fn from(e: impl std::fmt::Display) -> PlanError {
        PlanError(e.to_string())
    }
}

/// One job, ready for an engine.
#[derive(Debug, Clone)]
pub struct Planned {
    pub controller: String,
    pub package: String,
    pub entry: String,
    pub vhc: Vhc,
    pub vhc_file: PathBuf,
    pub set_path: PathBuf,
    /// `S`, or the first piece of a union (`reach`) with the file's fields.
    pub set: SafeSet,
    pub reach: Reach,
    pub model: Model,
    pub params: Params,
    /// What is proved, and so by which engine.
    pub subject: Subject,
    /// Per-job tolerance and timeout from the table, if given.
    pub tolerance: Option<f64>,
    pub timeout_s: Option<f64>,
    /// Where the engine may write its files (under the workspace's `target/`).
    pub work_dir: PathBuf,
    pub notes: Vec<String>,
}

/// What one job proves: the kind of entry point decides the engine
/// (`run::engine` matches on it once).
#[derive(Debug, Clone)]
pub enum Subject {
    /// A C entry point: its unit with the generated adapter, and the
    /// contract of the generated supervisor the controller wraps for this
    /// (VHC, class), checked fresh, when it wraps one (the job is then
    /// proved through that contract).
    C {
        unit: CUnit,
        supervisor: Option<Contract>,
    },
    /// A Rust entry point: its built driver.
    Rust(Driver),
    /// A crate that declares a network (`[package.metadata.portcheck.network]`):
    /// its manifest, for the three-step network check, and the C unit of
    /// its deployment code.
    Network { manifest: PathBuf, unit: CUnit },
}

impl Subject {
    /// The C unit of a C or network job (a Rust job has none).
    pub fn c_unit(&self) -> Option<&CUnit> {
        match self {
            Subject::C { unit, .. } | Subject::Network { unit, .. } => Some(unit),
            Subject::Rust(_) => None,
        }
    }

    /// The contract of the supervisor a C job is proved through.
    pub fn supervisor(&self) -> Option<&Contract> {
        match self {
            Subject::C { supervisor, .. } => supervisor.as_ref(),
            Subject::Rust(_) | Subject::Network { .. } => None,
        }
    }
}

impl Planned {
    /// Stable identity of the job (`report::job_id`), for shards and merging.
    pub fn id(&self) -> String {
        crate::results::job_id(
            &self.controller,
            &self.vhc.name,
            self.vhc.class,
            &self.params,
        )
    }

    /// The code that computes the job's command natively.
    pub fn code(&self) -> crate::consequence::native::Code<'_> {
        match &self.subject {
            Subject::Rust(d) => crate::consequence::native::Code::Rust(d, &self.params),
            Subject::C { unit, .. } | Subject::Network { unit, .. } => {
                crate::consequence::native::Code::C(unit)
            }
        }
    }

    pub fn label(&self) -> String {
        format!(
            "{} {} {} [{}]",
            self.controller,
            self.vhc.name,
            self.vhc.class,
            self.params.label()
        )
    }
}

/// What an engine says about one job.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Outcome {
    pub verdict: Verdict,
    pub seconds: f64,
    pub cbmc_runs: usize,
    pub cells: usize,
    pub notes: Vec<String>,
    /// What an UNSAFE leads to ([`crate::consequence`]); searched after the verdict.
    #[serde(default)]
    pub consequence: Option<crate::consequence::Consequence>,
}

/// A checking engine (the CBMC-based checker in production).
pub trait Engine: Sync {
    /// Version of the underlying tool, for the report.
    fn version(&self) -> String;
    fn run(&self, job: &Planned, progress: &(dyn Fn(&str) + Sync)) -> Outcome;
}

/// Which jobs to build.
#[derive(Debug, Clone, Default)]
pub struct Filter {
    /// Only these VHC names (all if empty).
    pub vhc: Vec<String>,
    pub class: Option<ObjectClass>,
}

/// Build every job of the controllers, checking all inputs first.
pub fn plan(controllers: &[Controller], filter: &Filter) -> Result<Vec<Planned>, PlanError> {
    let mut jobs = Vec::new();
    for c in controllers {
        let work = c.target_dir.join("portcheck").join(&c.name);
        // A Rust entry point has no prototype: its driver is built instead.
        let (binding, rust) = match &c.rust {
            Some(_) => (
                None,
                Some(crate::rust::driver::build(c).map_err(PlanError::from)?),
            ),
            None => (Some(prototype::load(c).map_err(PlanError::from)?), None),
        };
        let mut first = true;
        let mut notes = Vec::new();
        if let Some(binding) = binding.as_ref().filter(|b| !b.zeroed.is_empty()) {
            notes.push(format!(
                "not mapped, zero-initialised outputs: {}",
                binding.zeroed.join(", ")
            ));
        }
        for vhc_path in &c.vhc {
            let file = vhc::load(vhc_path).map_err(PlanError::from)?;
            if !filter.vhc.is_empty() && !filter.vhc.contains(&file.name) {
                continue;
            }
            for &class in &c.classes {
                if filter.class.is_some_and(|f| f != class) {
                    continue;
                }
                let Some(v) = file.class(class) else {
                    return Err(PlanError(format!(
                        "{}: VHC {} defines no `{class}` class, but {} lists it under `classes`; add a [class.{class}] \
                         table to the VHC file or remove the class from the controller's table",
                        vhc_path.display(),
                        file.name,
                        c.manifest.display()
                    )));
                };
                let set_path = safeset::beside(vhc_path, &v.name, v.class);
                if !set_path.exists() {
                    return Err(PlanError(format!(
                        "no safe set for ({}, {class}): {} does not exist; compute it with `cargo portcheck rcis {}`",
                        v.name,
                        set_path.display(),
                        vhc_path.display()
                    )));
                }
                let union = SafeUnion::load(&set_path).map_err(PlanError::from)?;
                union.set.matches(&set_path, v).map_err(PlanError::from)?;
                // The hash only shows the file is as certified, not that it is invariant.
                crate::safeset::certificate::verify_union_cached(&union, v, &c.target_dir.join("portcheck/certified"))
                    .map_err(|e| {
                        PlanError(format!(
                            "{}: not a safe set of ({}, {class}), it is not checked against: {e}; recompute it with \
                             `cargo portcheck rcis {}`",
                            set_path.display(),
                            v.name,
                            vhc_path.display()
                        ))
                    })?;
                if let Some(r) = c.rust.as_ref().filter(|r| r.previous > v.k) {
                    return Err(PlanError(format!(
                        "{}: the Rust entry point reads its previous commands a_1..a_{} (`rust.previous = {}`), but VHC {} \
                         has a delay of {} cycle(s), so its state holds only {}; lower `previous` or check it against a VHC \
                         with a longer delay",
                        c.at(r.line),
                        r.previous,
                        r.previous,
                        v.name,
                        v.k,
                        if v.k == 0 { "no previous commands".to_string() } else { format!("a_1..a_{}", v.k) }
                    )));
                }
                let reach = union.reach();
                let set = union.set;
                let model = Model::new(v);
                let supervisor = match &binding {
                    Some(_) => crate::supervisor::contract_for(
                        &model,
                        (&set, &reach),
                        &set_path,
                        &c.supervisors,
                    )
                    .map_err(|e| PlanError(e.to_string()))?,
                    None => None,
                };
                for params in c.combinations(class) {
                    // The job's own model: its checks see the sensor range
                    // as an exit only where that is benign for its set speed.
                    let (sensor_range, why) = set.sensor_range_for(params.v_d);
                    let mut model = model.clone();
                    model.vhc.sensor_range = sensor_range;
                    let mut notes = notes.clone();
                    notes.extend(why);
                    // The supervisor keeps S under the set's own boundaries: its
                    // contract proves nothing about a job that sees an exit of
                    // the set as a hazard; then the code is checked as it is.
                    let supervisor = match &supervisor {
                        Some(_) if sensor_range != v.sensor_range => {
                            notes.push(
                                "the supervisor's contract does not apply: it keeps the safe set with the \
                                 sensor range as an exit, and this job sees it as a hazard"
                                    .into(),
                            );
                            None
                        }
                        other => other.clone(),
                    };
                    let subject = match (&binding, &rust) {
                        (Some(binding), _) => {
                            let mut unit = adapter::generate(c, binding, &params, v.k, &v.name)
                                .map_err(PlanError::from)?;
                            // Per-vehicle code (a supervisor per VHC) selects itself on this macro,
                            // which the crate's build defines too (portcheck-build, `PORTCHECK_VHC`;
                            // docs/metadata.md); names are C identifiers (vhc::is_identifier).
                            unit.defines
                                .push((portcheck_build::c_library::vhc_macro(&v.name), None));
                            if first {
                                // The sources must agree with the header the adapter was generated from.
                                adapter::preflight(&unit, &c.header, &work)
                                    .map_err(PlanError::from)?;
                                first = false;
                            }
                            match &c.network {
                                Some(_) => Subject::Network {
                                    manifest: c.manifest.clone(),
                                    unit,
                                },
                                None => Subject::C { unit, supervisor },
                            }
                        }
                        (None, Some(driver)) => Subject::Rust(driver.clone()),
                        (None, None) => unreachable!("a controller is a C or a Rust entry point"),
                    };
                    jobs.push(Planned {
                        controller: c.name.clone(),
                        package: c.package.clone(),
                        entry: c.entry.clone(),
                        vhc: v.clone(),
                        vhc_file: vhc_path.clone(),
                        set_path: set_path.clone(),
                        set: set.clone(),
                        reach: reach.clone(),
                        model: model.clone(),
                        params,
                        subject,
                        tolerance: c.tolerance,
                        timeout_s: c.timeout_s,
                        work_dir: work.join(format!("{}-{}-{}", v.name, class, jobs.len())),
                        notes: notes.clone(),
                    });
                }
            }
        }
    }
    if jobs.is_empty() {
        return Err(PlanError(
            "no job to run: the --vhc/--class filters exclude every VHC and class of the selected controllers".into(),
        ));
    }
    Ok(jobs)
}

/// How much to print on stderr while jobs run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    Quiet,
    /// A line per finished job (non-TTY) or one live line (TTY).
    Normal {
        tty: bool,
    },
    /// Every engine message on its own line.
    Verbose,
}

struct Live {
    done: usize,
    total: usize,
    /// The live line's latest step and when its job started: a terminal's
    /// line is redrawn every second with the job's elapsed time.
    step: Option<(String, Instant)>,
}

/// How often the live line's elapsed time is redrawn.
const TICK: std::time::Duration = std::time::Duration::from_secs(1);

/// Run jobs in parallel (`parallel` at a time) and collect their records in job order.
pub fn run(
    jobs: &[Planned],
    engine: &dyn Engine,
    parallel: usize,
    progress: Progress,
) -> Vec<Record> {
    let live = Mutex::new(Live {
        done: 0,
        total: jobs.len(),
        step: None,
    });
    // A step of a running job (`Some(start)`) shows its elapsed time.
    let print = |step: &str, started: Option<Instant>, finished: bool| {
        let mut l = live.lock().unwrap_or_else(|e| e.into_inner());
        if finished {
            l.done += 1;
        }
        l.step = started.map(|t| (step.to_string(), t));
        let line = match started {
            Some(t) => format!("{step}, {:.0} s", t.elapsed().as_secs_f64()),
            None => step.to_string(),
        };
        let head = format!("[{}/{}]", l.done, l.total);
        let mut err = std::io::stderr().lock();
        match progress {
            Progress::Quiet => {}
            Progress::Verbose => {
                let _ = writeln!(err, "{head} {line}");
            }
            Progress::Normal { tty: false } => {
                if finished {
                    let _ = writeln!(err, "{head} {line}");
                }
            }
            Progress::Normal { tty: true } => {
                let mut text = format!("{head} {line}");
                text = text
                    .chars()
                    .take(terminal_width().saturating_sub(1))
                    .collect();
                let _ = write!(err, "\r\x1b[2K{text}");
                if finished && l.done == l.total {
                    let _ = writeln!(err);
                }
                let _ = err.flush();
            }
        }
    };
    let version = engine.version();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(parallel.max(1))
        .build()
        .expect("thread pool");
    let running = std::sync::atomic::AtomicBool::new(true);
    let redraw = || {
        while running.load(std::sync::atomic::Ordering::Relaxed) {
            std::thread::park_timeout(TICK);
            let step = live.lock().unwrap_or_else(|e| e.into_inner()).step.clone();
            if let Some((step, t)) = step {
                if running.load(std::sync::atomic::Ordering::Relaxed) {
                    print(&step, Some(t), false);
                }
            }
        }
    };
    std::thread::scope(|scope| {
        let ticker =
            matches!(progress, Progress::Normal { tty: true }).then(|| scope.spawn(redraw));
        let records = pool.install(|| {
            jobs.par_iter()
                .map(|job| {
                    let label = job.label();
                    let start = Instant::now();
                    print(&format!("{label}: started"), Some(start), false);
                    let on_progress = |m: &str| print(&format!("{label}: {m}"), Some(start), false);
                    // A crashing engine must not take the other jobs down, nor pass for SAFE.
                    let out = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        engine.run(job, &on_progress)
                    }))
                    .unwrap_or_else(|panic| {
                        let msg = panic
                            .downcast_ref::<String>()
                            .cloned()
                            .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                            .unwrap_or_else(|| "unknown panic".into());
                        Outcome {
                            verdict: Verdict::Inconclusive {
                                reason: format!(
                                    "the checking engine crashed (a portcheck defect): {msg}"
                                ),
                            },
                            seconds: start.elapsed().as_secs_f64(),
                            cbmc_runs: 0,
                            cells: 0,
                            notes: Vec::new(),
                            consequence: None,
                        }
                    });
                    let out = with_consequence(job, out);
                    let seconds = if out.seconds > 0.0 {
                        out.seconds
                    } else {
                        start.elapsed().as_secs_f64()
                    };
                    print(
                        &format!("{label}: {} ({seconds:.1} s)", out.verdict.label()),
                        None,
                        true,
                    );
                    record(job, out, seconds, &version)
                })
                .collect()
        });
        running.store(false, std::sync::atomic::Ordering::Relaxed);
        if let Some(t) = ticker {
            t.thread().unpark();
            let _ = t.join();
        }
        records
    })
}

/// The report record of one job from its engine outcome.
pub fn record(job: &Planned, out: Outcome, seconds: f64, cbmc_version: &str) -> Record {
    let mut notes = job.notes.clone();
    notes.extend(out.notes);
    let mut r = Record {
        controller: job.controller.clone(),
        package: job.package.clone(),
        entry: job.entry.clone(),
        vhc: job.vhc.name.clone(),
        vhc_file: job.vhc_file.clone(),
        safe_set: job.set_path.clone(),
        class: job.vhc.class,
        params: job.params.clone(),
        verdict: String::new(),
        reason: None,
        counterexample: None,
        seconds,
        cbmc_runs: out.cbmc_runs,
        cells: out.cells,
        notes,
        cbmc_version: cbmc_version.to_string(),
        cached: false,
        entry_location: None,
        plan_index: 0,
        consequence: out.consequence,
    };
    r.set_verdict(&out.verdict);
    r
}

/// `out` with the consequence of its UNSAFE searched natively on the job's
/// controller (the C unit, a network's deployment code, or the Rust driver).
fn with_consequence(job: &Planned, mut out: Outcome) -> Outcome {
    if let (Verdict::Unsafe { counterexample }, None) = (&out.verdict, &out.consequence) {
        out.consequence = Some(crate::consequence::search(
            &job.model,
            (&job.set, &job.reach),
            job.code(),
            counterexample,
            &job.work_dir.join("consequence"),
            &crate::consequence::Options::default(),
        ));
    }
    out
}

fn terminal_width() -> usize {
    std::env::var("COLUMNS")
        .ok()
        .and_then(|c| c.parse().ok())
        .filter(|&w: &usize| w >= 20)
        .unwrap_or(100)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::vhc::ObjectClass;
    use std::collections::BTreeMap;

    struct Panics;
    impl Engine for Panics {
        fn version(&self) -> String {
            "0.0.0".into()
        }
        fn run(&self, job: &Planned, _: &(dyn Fn(&str) + Sync)) -> Outcome {
            if job.params.v_d > 1.0 {
                panic!("boom");
            }
            Outcome {
                verdict: Verdict::Safe,
                seconds: 0.5,
                cbmc_runs: 1,
                cells: 1,
                notes: vec![],
                consequence: None,
            }
        }
    }

    fn job(v_d: f64) -> Planned {
        let file = crate::config::vhc::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("vhc/vhc1.toml"),
        )
        .unwrap();
        let v = file.class(ObjectClass::Car).unwrap().clone();
        let n = 3 + v.k;
        let a: Vec<Vec<f64>> = (0..n)
            .map(|i| (0..n).map(|j| if i == j { 1.0 } else { 0.0 }).collect())
            .collect();
        let b = vec![1.0; n];
        Planned {
            controller: "c".into(),
            package: "c".into(),
            entry: "f".into(),
            model: Model::new(&v),
            set: SafeSet {
                schema: safeset::SCHEMA.into(),
                vhc: v.name.clone(),
                class: v.class,
                lead_model: v.lead_model,
                state: v.state_names(),
                certificate: safeset::Certificate {
                    checked: true,
                    margin: 0.0,
                    worst_slack: 0.0,
                    method: String::new(),
                    set_hash: safeset::set_hash(&a, &b),
                },
                a,
                b,
                params: BTreeMap::new(),
                source_hash: v.source_hash(),
                stats: safeset::Stats {
                    iterations: 0,
                    seconds: 0.0,
                    inequalities: n,
                },
                semantics: crate::safeset::Semantics::Paper,
            },
            reach: Reach::Itself,
            vhc_file: "vhc1.toml".into(),
            set_path: "vhc1.car.safeset.json".into(),
            vhc: v,
            params: Params {
                v_d,
                t_hd: 1.8,
                class: ObjectClass::Car,
                extra: BTreeMap::new(),
            },
            subject: Subject::C {
                unit: CUnit {
                    name: "c".into(),
                    sources: vec![],
                    include_dirs: vec![],
                    defines: vec![],
                    adapter: String::new(),
                    reads_previous: false,
                },
                supervisor: None,
            },
            tolerance: None,
            timeout_s: None,
            work_dir: "target/x".into(),
            notes: vec![],
        }
    }

    #[test]
    fn a_crashing_engine_gives_inconclusive_not_safe_and_keeps_order() {
        let jobs = vec![job(0.5), job(30.0), job(0.7)];
        let records = run(&jobs, &Panics, 2, Progress::Quiet);
        let labels: Vec<&str> = records.iter().map(|r| r.verdict.as_str()).collect();
        assert_eq!(labels, ["SAFE", "INCONCLUSIVE", "SAFE"]);
        assert!(records[1].reason.as_deref().unwrap().contains("crashed"));
        assert_eq!(records[0].params.v_d, 0.5);
        let verdicts: Vec<Verdict> = records.iter().map(Record::to_verdict).collect();
        assert_eq!(portcheck_results::verdict::exit_code(&verdicts), 20);
    }
}
