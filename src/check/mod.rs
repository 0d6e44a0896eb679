//! The proof that one controller keeps one VHC's safe set invariant for one
//! parameter combination: falsification first, then cells.
//!
//! # Code separated from geometry
//!
//! A monolithic harness (the whole step of DESIGN.md section 1 with every
//! row of `S` assumed and asserted, [`harness::step`]) makes CBMC bit-blast
//! hundreds of double multiplications: on a 91-row set it does not finish in
//! 10 minutes. Instead the safe set is covered by *cells*: a box intersected
//! with `S` and one band of lead speeds. For a cell, LPs on the lifted rows of
//! [`Admissible`] give the range of saturated commands `[lo_req, hi_req]`
//! that is admissible at *every* state of the cell
//! (`lo_req = max` over the cell of every lower-bound row,
//! `hi_req = min` over the cell of every upper-bound row, each bounded
//! rigorously with [`crate::geometry::lp::upper_bound`]). CBMC then answers a question about
//! the code only: on the box (with the rows of `S` that cut it as
//! assumptions) the saturated command is finite and within `[lo_req,
//! hi_req]`, with every run-time check on (*range mode*: CBMC only compares
//! the command with two constants).
//!
//! Per cell, in order:
//! 1. LPs: `[lo_req, hi_req]` and the *binding* rows (those some command in
//!    `[a_min, a_max]` violates somewhere in the cell); a cell that a
//!    rigorous bound shows to miss `S` is done.
//! 2. Native pre-screen: the controller runs at the LP maximisers and at
//!    random states of the cell; a real violation there is a counterexample
//!    (confirmed by CBMC on the concrete state), a command outside
//!    `[lo_req, hi_req]` skips range mode.
//! 3. Range mode (CBMC), if `lo_req <= hi_req` and the pre-screen agrees.
//! 4. Otherwise *affine mode* (CBMC): `l` is fitted to the sampled commands
//!    (least squares); LPs give the widest `[lo_d, hi_d]` such that every
//!    saturated command with `sat(a) - l.z` in it is admissible on the whole
//!    cell (each binding row becomes `(coef + cmd l).z + cmd d <= rhs`); CBMC
//!    proves `sat(a) - l.z` in `[lo_d, hi_d]`, the double evaluation
//!    tightened by its rounding bound. Range mode is the case `l = 0`; a
//!    linear controller closes on large cells, at the price of a few float
//!    products in the harness. `l` rounded to powers of two is tried first
//!    (its products are exact and cheap for CBMC), the fitted `l` if that
//!    does not fit.
//! 5. *Row mode* (CBMC), only for cells at the minimum size with at most
//!    [`MAX_LIFTED`] binding rows: the binding lifted rows themselves are
//!    asserted (`z.coef + cmd*sat(a) <= rhs`, the worst `a_T` and `w` of the
//!    band folded in offline), tightened by their rounding bound.
//! 6. Otherwise bisect the widest scaled dimension and recurse.
//!
//! Before step 1 the cell's box is shrunk to rigorous LP bounds of each
//! coordinate over the box intersected with `S`. Range and affine harnesses
//! are first run on the box alone, without the rows of `S` (CBMC then
//! proves the question on a superset of the cell), when the native command
//! at the box's corners and random points already answers it; if CBMC
//! refutes that harness outside `S`, the harness with the rows that cut the
//! box follows.
//!
//! A refuting point that replays natively as a real violation is a
//! counterexample; one that is admissible makes the cell finer. A CBMC
//! timeout splits the cell at most [`MAX_TIMEOUT_SPLITS`] times, then the
//! job is INCONCLUSIVE.
//!
//! What CBMC pays for, measured per harness kind: docs/check-engine.md.
//!
//! Rows of `S` whose lifted command coefficient is zero constrain the next
//! state independently of the controller: they hold for every `z` in `S`
//! because `S` is robust controlled invariant (the safe set's certificate,
//! DESIGN.md section 3), so they are not checked here.
//!
//! # Why the cells cover `S`
//!
//! Every LP here ranges over `S` intersected with the ODD box, which is `S`
//! (DESIGN.md section 3: `S` is a subset of the ODD). The initial box is the
//! ODD box tightened by rigorous LP bounds on each coordinate, so it contains
//! `S`. It is cut at the band borders of the lead speed into one closed box
//! per band; the bands cover `[v_Tmin, v_Tmax]` without gaps. Bisection
//! splits a closed box into two closed halves that share the cut face. So
//! the union of the cells is always the whole of `S`. A cell is *proved*
//! only when (a) a rigorous LP bound shows it contains no point of `S`, or
//! (b) CBMC proved every property of its harness; a harness assumes a
//! superset of the cell (loosened rows, see [`harness`], or the box alone;
//! shrinking a box to rigorous bounds of its intersection with `S` keeps
//! that intersection) and asserts a range
//! that the rigorous LP bounds place inside every state's admissible
//! interval. At a band border both adjacent bands' rows are exact (the lead
//! interval is continuous). Any cell that times out, fails, or reaches the
//! minimum size undecided makes the job INCONCLUSIVE, never SAFE.
//!
//! # Where CBMC's program could differ from the native one
//!
//! The harnesses define `abort`, `exit`, `_Exit`, `quick_exit` and
//! `pthread_exit` as failures (CBMC's own models end the path without a
//! property, so every assertion after such a call would hold); CBMC runs
//! with `--nondet-static` (a proof covers every call, not only the first
//! after start-up); the harness's inputs come from `nondet_portcheck_double`
//! (a project may define its own `nondet_double`); a weak function that the
//! sources define again is refused (CBMC keeps the weak body, the linker the
//! strong one), and so is inline assembly (CBMC skips it); a function
//! without body is a failed `no-body` property. CBMC reads the units as the
//! native compiler preprocessed them, and constructs it does not model as the
//! build runs them (flags, pragmas, attributes, `long double`, reserved
//! names, body-less calls off an allow-list) make the job INCONCLUSIVE before
//! any CBMC run ([`front`], [`crate::cbmc::calls`]). A refuted contract
//! harness at a state where the native controller violates `S` is UNSAFE.
//!
//! Controllers that do not read their previous commands
//! (`CUnit::reads_previous == false`) are split over `(v, v_T, h)` only; the
//! buffered commands keep their full range in every cell (the LPs still
//! range over the full state).

mod builds;
pub mod cells;
mod confirm;
pub mod contract;
pub mod falsify;
pub mod front;
pub mod harness;
mod prove;
mod refute;
pub mod region;
pub mod replay;

use crate::cbmc::{self, Cbmc, Property, PropertyKind, RunOptions};
use crate::check::cells::{box_max, dot, CellVerdict, Geometry, Requirement, NO_PIECE};
use crate::check::replay::{judge, Judgement, Replay, Stop};
use crate::config::model::{Model, VT};
use crate::controller::{CUnit, Params};
use crate::safeset::union::Reach;
use crate::safeset::SafeSet;
use harness::{Meta, Row, StepState};
use portcheck_results::verdict::{Counterexample, Verdict, Violated};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

#[derive(Debug, Clone)]
pub struct CheckOptions {
    pub cbmc: Cbmc,
    /// Per CBMC run.
    pub timeout: Duration,
    pub threads: usize,
    pub unwind: u32,
    pub solver: Option<String>,
    /// A violation larger than this (in the units of the safe-set rows) is
    /// real; a smaller one is numerically undecided (INCONCLUSIVE).
    pub tol: f64,
    pub falsify_samples: usize,
    /// Generated files go here (under `target/`).
    pub work_dir: PathBuf,
}

/// One (controller, VHC and class, parameter combination).
#[derive(Debug, Clone)]
pub struct Job {
    pub unit: CUnit,
    pub model: Model,
    /// The polytope checked: `S`, or one piece of a union (`reach`).
    pub set: SafeSet,
    pub reach: Reach,
    pub params: Params,
    /// The controller wraps this generated supervisor (checked fresh by
    /// the supervisor module's `contract_for`): proved through its contract.
    pub supervisor: Option<crate::check::contract::Contract>,
}

#[derive(Debug, Clone)]
pub struct JobResult {
    pub verdict: Verdict,
    pub seconds: f64,
    pub cbmc_runs: usize,
    pub cells: usize,
    /// Statistics and remarks for a human (and the benchmark).
    pub notes: Vec<String>,
}

/// Smallest cell width, relative to the ODD magnitude of each coordinate.
const MIN_WIDTH: f64 = 1e-4;
/// Row mode asserts at most this many lifted rows (else the cell is split).
const MAX_LIFTED: usize = 12;
/// Random states per cell for the native pre-screen, and tries to find them.
const PRESCREEN_POINTS: usize = 16;
const PRESCREEN_TRIES: usize = 200;
/// A cell on which CBMC times out is split this many times before the job
/// is INCONCLUSIVE.
const MAX_TIMEOUT_SPLITS: u32 = 2;
/// Give up (INCONCLUSIVE) beyond this many cells.
const MAX_CELLS: usize = 20_000;

pub fn check(job: &Job, opts: &CheckOptions, progress: &(dyn Fn(&str) + Sync)) -> JobResult {
    let started = Instant::now();
    let engine = match CellProof::new(job, opts, progress) {
        Ok(e) => e,
        Err(reason) => {
            return JobResult {
                verdict: Verdict::Inconclusive { reason },
                seconds: started.elapsed().as_secs_f64(),
                cbmc_runs: 0,
                cells: 0,
                notes: vec![],
            }
        }
    };
    let verdict = engine.run();
    let mut notes = engine.notes.into_inner().unwrap_or_default();
    let st = &engine.stats;
    let seconds = started.elapsed().as_secs_f64();
    notes.push(format!(
        "stats: seconds={seconds:.2} falsify_states={} falsify_seconds={:.2} cells={} cells_cbmc={} range_runs={} affine_runs={} row_runs={} cells_empty={} cells_split={} \
         cbmc_runs={} cbmc_seconds={:.2} cbmc_peak_rss_mb={:.0} lps={}",
        st.falsify_states.load(Ordering::Relaxed),
        *st.falsify_seconds.lock().unwrap(),
        st.cells.load(Ordering::Relaxed),
        st.cells_cbmc.load(Ordering::Relaxed),
        st.cells_range.load(Ordering::Relaxed),
        st.cells_affine.load(Ordering::Relaxed),
        st.cells_rows.load(Ordering::Relaxed),
        st.cells_empty.load(Ordering::Relaxed),
        st.cells_split.load(Ordering::Relaxed),
        st.cbmc_runs.load(Ordering::Relaxed),
        *st.cbmc_seconds.lock().unwrap(),
        st.cbmc_peak_rss_kb.load(Ordering::Relaxed) as f64 / 1024.0,
        engine.geo.lps.load(Ordering::Relaxed),
    ));
    JobResult {
        verdict,
        seconds,
        cbmc_runs: st.cbmc_runs.load(Ordering::Relaxed),
        cells: st.cells.load(Ordering::Relaxed),
        notes,
    }
}

#[derive(Default)]
struct Stats {
    falsify_states: AtomicUsize,
    falsify_seconds: Mutex<f64>,
    cells: AtomicUsize,
    cells_cbmc: AtomicUsize,
    cells_range: AtomicUsize,
    cells_affine: AtomicUsize,
    cells_rows: AtomicUsize,
    cells_empty: AtomicUsize,
    cells_split: AtomicUsize,
    cbmc_runs: AtomicUsize,
    cbmc_seconds: Mutex<f64>,
    /// The largest peak memory of one CBMC run (kB, sampled).
    cbmc_peak_rss_kb: AtomicU64,
}

/// A box of the state space within one band.
#[derive(Debug, Clone)]
struct CellBox {
    id: String,
    band: usize,
    lo: Vec<f64>,
    hi: Vec<f64>,
    /// CBMC timeouts on the way to this cell (each one split its parent).
    timeouts: u32,
}

/// The cell proof of one C job: falsification, the supervisor contract,
/// then cells proved, split or refuted until the safe set is covered.
struct CellProof<'a> {
    job: &'a Job,
    opts: &'a CheckOptions,
    progress: &'a (dyn Fn(&str) + Sync),
    geo: Geometry<'a>,
    dir: PathBuf,
    /// The natively preprocessed files CBMC reads.
    front: front::Front,
    meta: Meta,
    replay: Replay,
    checked: OnceLock<Result<Replay, String>>,
    /// The controller's writable statics, read when a violation needs them.
    internal: OnceLock<Result<Vec<cbmc::StaticObject>, String>>,
    run_opts: RunOptions,
    split_dims: Vec<usize>,
    scale: Vec<f64>,
    /// Set when a cell decided the job; also kills running CBMC processes.
    stop: Arc<AtomicBool>,
    stats: Stats,
    notes: Mutex<Vec<String>>,
}

fn job_dir(work: &Path, job: &Job) -> PathBuf {
    use std::hash::{Hash, Hasher};
    static SEQ: AtomicUsize = AtomicUsize::new(0);
    let mut h = std::collections::hash_map::DefaultHasher::new();
    job.params.v_d.to_bits().hash(&mut h);
    job.params.t_hd.to_bits().hash(&mut h);
    for (k, v) in &job.params.extra {
        k.hash(&mut h);
        v.to_bits().hash(&mut h);
    }
    let name = |s: &str| {
        if crate::config::vhc::is_identifier(s) {
            s.to_string()
        } else {
            "x".into()
        }
    };
    work.join(format!(
        "{}-{}-{}-{:08x}-{}-{}",
        name(&job.unit.name),
        name(&job.model.vhc.name),
        job.model.vhc.class,
        h.finish() as u32,
        std::process::id(),
        SEQ.fetch_add(1, Ordering::Relaxed)
    ))
}

impl<'a> CellProof<'a> {
    fn new(
        job: &'a Job,
        opts: &'a CheckOptions,
        progress: &'a (dyn Fn(&str) + Sync),
    ) -> Result<CellProof<'a>, String> {
        let model = &job.model;
        let set = &job.set;
        if set.dim() != model.n {
            return Err(format!(
                "the safe set has {} coordinates, the model of {} has {} (delay k = {})",
                set.dim(),
                model.vhc.name,
                model.n,
                model.vhc.k
            ));
        }
        if set.vhc != model.vhc.name
            || set.class != model.vhc.class
            || set.lead_model != model.vhc.lead_model
        {
            return Err(format!(
                "the safe set is for ({}, {}, {}), the job for ({}, {}, {})",
                set.vhc,
                set.class,
                set.lead_model.as_str(),
                model.vhc.name,
                model.vhc.class,
                model.vhc.lead_model.as_str()
            ));
        }
        if !set.certificate.checked {
            return Err("the safe set has no checked certificate".into());
        }
        let dir = job_dir(&opts.work_dir, job);
        let (front, replay) = prepare(job, opts, &dir)?;
        let geo = Geometry::reaching(model, set, &job.reach);
        let split_dims = if job.unit.reads_previous {
            (0..model.n).collect()
        } else {
            vec![0, 1, 2]
        };
        let stop = Arc::new(AtomicBool::new(false));
        Ok(CellProof {
            job,
            opts,
            progress,
            geo,
            meta: Meta {
                unit: job.unit.name.clone(),
                vhc: model.vhc.name.clone(),
                class: model.vhc.class.to_string(),
            },
            dir,
            front,
            replay,
            checked: OnceLock::new(),
            internal: OnceLock::new(),
            run_opts: RunOptions {
                cancel: Some(stop.clone()),
                ..RunOptions::new(opts.timeout, opts.unwind, opts.solver.clone())
            },
            split_dims,
            scale: model.scale(),
            stop,
            stats: Stats::default(),
            notes: Mutex::new(vec![]),
        })
    }

    fn note(&self, s: String) {
        (self.progress)(&s);
        self.notes.lock().unwrap().push(s);
    }

    fn model(&self) -> &Model {
        &self.job.model
    }

    fn run(&self) -> Verdict {
        let falsified = self.falsify();
        // The front end's refusals come before any verdict, as if found first.
        if let Err(reason) = self.front.linked() {
            return Verdict::Inconclusive { reason };
        }
        self.notes.lock().unwrap().push(self.front.note());
        if let Some(v) = falsified {
            return v;
        }
        if let Some(c) = &self.job.supervisor {
            return self.contract(c);
        }
        let pool = match crate::check::cells::worker_pool(self.opts.threads) {
            Ok(p) => p,
            Err(verdict) => return verdict,
        };
        let cells = self.initial_cells();
        (self.progress)(&format!("proof: {} initial cells", cells.len()));
        let outcome = pool.install(|| {
            use rayon::prelude::*;
            cells
                .into_par_iter()
                .map(|c| self.prove(c))
                .reduce(|| CellVerdict::Proved, CellVerdict::join)
        });
        outcome.verdict()
    }

    // ---- falsification ----------------------------------------------------

    fn cbmc(&self, harness_file: &Path) -> cbmc::RunOutcome {
        self.cbmc_with(harness_file, None)
    }

    /// CBMC on the harness, the adapter and the controller's sources except
    /// `without` (a supervisor that the harness defines as its contract).
    fn cbmc_with(&self, harness_file: &Path, without: Option<&Path>) -> cbmc::RunOutcome {
        let files = match self.front.files(harness_file, without) {
            Ok(f) => f,
            Err(e) => {
                return cbmc::RunOutcome {
                    status: cbmc::RunStatus::Crashed(e),
                    properties: vec![],
                    seconds: 0.0,
                    messages: vec![],
                    peak_rss_kb: 0,
                }
            }
        };
        // Preprocessed natively: no include dirs or defines for CBMC.
        let input = cbmc::Input {
            files,
            include_dirs: vec![],
            defines: vec![],
            entry: harness::ENTRY.into(),
        };
        let out = self.opts.cbmc.run(&input, &self.run_opts);
        self.stats.cbmc_runs.fetch_add(1, Ordering::Relaxed);
        *self.stats.cbmc_seconds.lock().unwrap() += out.seconds;
        self.stats
            .cbmc_peak_rss_kb
            .fetch_max(out.peak_rss_kb, Ordering::Relaxed);
        out
    }

    /// CBMC on the full step at a concrete state, lead acceleration and
    /// disturbance: it evaluates the code bit-precisely, nothing to search.
    fn concrete(&self, z: &[f64], a_t: f64, w: f64) -> (cbmc::RunOutcome, PathBuf) {
        static SEQ: AtomicUsize = AtomicUsize::new(0);
        let set = &self.job.set;
        let text = harness::step(
            &self.meta,
            self.model(),
            &set.a,
            &set.b,
            &StepState::Witness { z, a_t, w },
        );
        let path = self.dir.join(format!(
            "concrete-{}.c",
            SEQ.fetch_add(1, Ordering::Relaxed)
        ));
        if let Err(e) = std::fs::write(&path, text) {
            let out = cbmc::RunOutcome {
                status: cbmc::RunStatus::Crashed(format!("{}: {e}", path.display())),
                properties: vec![],
                seconds: 0.0,
                messages: vec![],
                peak_rss_kb: 0,
            };
            return (out, path);
        }
        (self.cbmc(&path), path)
    }

    fn checked_replay(&self) -> Result<&Replay, String> {
        self.checked
            .get_or_init(|| {
                let shared = self.opts.work_dir.parent().unwrap_or(&self.opts.work_dir);
                builds::replay(
                    &self.job.unit,
                    self.model().n,
                    shared,
                    &self.dir.join("replay-checked"),
                    true,
                )
            })
            .as_ref()
            .map_err(|e| e.clone())
    }

    /// The controller's internal state (writable statics of its sources),
    /// as a phrase for a reason, or `None` if it has none. CBMC proves every
    /// cell for every value of it (`--nondet-static`); a counterexample must
    /// hold on the controller's first call, the one state the native replay
    /// can reproduce.
    fn internal_state(&self) -> Option<String> {
        let found = self.internal.get_or_init(|| {
            let input = cbmc::Input {
                files: self.front.sources(),
                include_dirs: vec![],
                defines: vec![],
                entry: String::new(),
            };
            self.opts.cbmc.writable_statics(&input, self.opts.timeout)
        });
        match found {
            Ok(v) if v.is_empty() => None,
            Ok(v) => Some(format!(
                "the controller keeps internal state in {} (static or global, not const)",
                v.iter()
                    .map(|s| s.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            )),
            Err(e) => Some(format!(
                "the controller's internal state could not be read ({e})"
            )),
        }
    }
}

/// The job's directory under the work directory (unique per run).
pub fn new_job_dir(opts: &CheckOptions, job: &Job) -> PathBuf {
    job_dir(&opts.work_dir, job)
}

/// The checked program of a job: the native replay build and the front end
/// (the preprocessed files CBMC reads and their goto binary) in `dir`; `Err`
/// is the reason the job is INCONCLUSIVE (a construct CBMC would not check as
/// the build runs it). The front end's link goes on after this returns
/// ([`front::Front::linked`]); its refusals end the job before any CBMC run.
pub fn prepare(
    job: &Job,
    opts: &CheckOptions,
    dir: &Path,
) -> Result<(front::Front, Replay), String> {
    prepare_for(job, opts, dir, false)
}

/// [`prepare`]; with `listings`, the front end also reads the goto
/// evaluator's listings beside its facts ([`front::Front::prepare_for`]).
pub fn prepare_for(
    job: &Job,
    opts: &CheckOptions,
    dir: &Path,
    listings: bool,
) -> Result<(front::Front, Replay), String> {
    let model = &job.model;
    std::fs::create_dir_all(dir.join("cells")).map_err(|e| format!("{}: {e}", dir.display()))?;
    // One directory for every job of the controller (its work directory
    // is the parent of the jobs'): a unit compiles once.
    let shared = opts.work_dir.parent().unwrap_or(&opts.work_dir);
    let adapter = shared_adapter(&shared.join("adapters"), &job.unit.adapter)?;
    let goto = front::GotoTools::locate(&opts.cbmc.path)?;
    // CBMC reads the natively preprocessed units (refused constructs end
    // here), prepared beside the native builds; their errors come first.
    let (front, replay, hz) = std::thread::scope(|s| {
        let front = s.spawn(|| {
            front::Front::prepare_for(
                &job.unit,
                &adapter,
                &dir.join("front"),
                &shared.join("goto-objects"),
                &goto,
                listings,
            )
        });
        let replay = builds::replay(&job.unit, model.n, shared, &dir.join("replay"), false);
        let hz = builds::hazards(&job.unit, shared, &dir.join("hazards"));
        let t = Instant::now();
        let front = front
            .join()
            .unwrap_or_else(|_| Err("the C front end crashed; run again".into()))
            .map(|mut f| {
                f.waited_prepare = t.elapsed().as_secs_f64();
                f
            });
        (front, replay, hz)
    });
    let (replay, hz) = (replay?, hz?);
    if !hz.weak.is_empty() {
        return Err(format!(
            "{} defined weak and again among the sources: the linker takes the strong definition, CBMC the \
             weak one, so CBMC would check another program than the one that runs; give each function one \
             definition in the sources portcheck checks",
            hz.weak.join(", ")
        ));
    }
    if let Some(f) = hz.inline_asm.first() {
        return Err(format!(
            "{} contains inline assembly, which CBMC does not execute (an asm statement's outputs keep their \
             old values), so CBMC would check another program than the one that runs; write it in C",
            f.display()
        ));
    }
    Ok((front?, replay))
}

/// The result of one CBMC run on a cell.
enum CellRun {
    Proved,
    /// The job is decided (UNSAFE) or cannot be (INCONCLUSIVE).
    Decided(CellVerdict),
    /// Refuted at a point where the command is admissible: the cell is too coarse.
    Admissible(String),
    /// CBMC ran out of time: smaller cells are easier (fewer rows cut them).
    TimedOut(String),
}

/// The adapter's text written once under `dir`, named by its SHA-256: the
/// preprocessed adapter (whose line markers name this path) is then the same
/// bytes for every job with this adapter, so their goto objects and front-end
/// facts are shared ([`crate::cbmc::calls::facts`]).
fn shared_adapter(dir: &Path, text: &str) -> Result<PathBuf, String> {
    use sha2::{Digest, Sha256};
    let name: String = Sha256::digest(text.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    let path = dir.join(format!("{name}.c"));
    if std::fs::read_to_string(&path).is_ok_and(|t| t == text) {
        return Ok(path);
    }
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    crate::atomic_file::write(&path, text.as_bytes())
        .map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(path)
}
