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
//! rigorously with [`crate::lp::upper_bound`]). CBMC then answers a question about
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
//! Measured (CBMC 6.6, MiniSat, 2 cores shared with other work) on the
//! hand-made 3-D 6-row set of `tests/engine_verdicts.rs`, before the
//! powers-of-two `l` and the box-alone harness: range mode alone
//! needed 75 cells / 68 CBMC runs (78 s wall); row mode on the whole set 1
//! run (13-26 s); affine mode 1 run (13-20 s). On one harness: all checks
//! 24 s, without the float-overflow/NaN checks 13 s, no checks 10 s;
//! external CaDiCaL 35 s; `--slice-formula` 21 s; no S-row assumptions 9 s.
//! With both, `ctl_safe` on that set is one affine cell on the box alone
//! (`l = (-1, 1, 1/8)`): 6.1 s median for the whole job against 16.9 s
//! before (`cargo xtask bench check`, similar load), 14.5 s against 47.4 s
//! with `a` in `[-5, 5]`; external CaDiCaL 11.0 s and 24.4 s (before: both
//! INCONCLUSIVE, 60 s timeouts). Table in the README.
//!
//! The 4-D (k = 1) set of the same test (12 rows; the 4 lifted rows that
//! carry the command all bind: `e+'` and `g+'` within their bounds), with
//! `ctl_delay`, which is exactly linear (`a = -1.15 v + 1.15 v_T + 0.1 h -
//! 1.1 a_1 - 4`), is still undecided (machine load 8-13 while measuring;
//! with the powers-of-two `l` too: the box alone is not enough, the
//! command saturates at its corners, and the whole set and both halves time
//! out with the rows assumed):
//! the whole set is one affine cell (the fitted `l` is that gradient, `d`
//! must lie in `[-6, -2]` and is `-4` up to rounding) on which CBMC runs
//! past 120 s; it is split on `a_1` (the widest scaled coordinate) and both
//! halves, then a quarter, time out too: INCONCLUSIVE after 361 s, 5 CBMC
//! runs, 600 s of CBMC. One harness on the whole 4-D set, one run each: the
//! range question alone 3.9 s on the box without rows, 15 s with the 12 row
//! assumptions; affine with the fitted `l` (4 products) 74 s without rows
//! (over 150 s in a second run), over 200 s with them; `l` rounded to 2-bit
//! mantissas over 150 s, to powers of two (with rows) over 200 s; unit
//! coefficients (no products, no rows) 15 s; row mode (the 4 lifted rows
//! asserted) over 200 s; on the affine harness without rows
//! `--refine-arithmetic`, `--slice-formula` and external CaDiCaL each over
//! 150 s. So what CBMC pays for is a relation between two float circuits
//! (the controller's command against `l.z`, or against a lifted row): a
//! range question about the controller alone is cheap even on the whole box,
//! but range mode needs cells about 1 wide in `e' = e + a_1` (the admissible
//! interval moves one to one with `e'`, the command's slack is 2), i.e. some
//! hundreds of cells for this set by the same estimate. CBMC's cost is the
//! bit-precise double arithmetic of controller and harness, so the number of
//! CBMC runs and the arithmetic per run are what to minimise.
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
//! any CBMC run ([`crate::c_front`], [`crate::c_calls`]). A refuted contract
//! harness at a state where the native controller violates `S` is UNSAFE.
//!
//! Controllers that do not read their previous commands
//! (`CUnit::reads_previous == false`) are split over `(v, v_T, h)` only; the
//! buffered commands keep their full range in every cell (the LPs still
//! range over the full state).

use crate::cbmc::{self, Cbmc, Property, RunOptions};
use crate::cells::{box_max, dot, Geometry, Outcome, Requirement};
use crate::controller::{CUnit, Params};
use crate::harness::{self, Meta, Row, StepState};
use crate::model::{Model, VT};
use crate::replay::{judge, Judgement, Replay, Stop};
use crate::safeset::SafeSet;
use crate::verdict::{Counterexample, Verdict, Violated};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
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
    pub set: SafeSet,
    pub params: Params,
    /// The controller wraps this generated supervisor (checked fresh by
    /// [`crate::supervisor::contract_for`]): proved through its contract.
    pub supervisor: Option<crate::supervisor::Contract>,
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
    let engine = match Engine::new(job, opts, progress) {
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
         cbmc_runs={} cbmc_seconds={:.2} lps={}",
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

struct Engine<'a> {
    job: &'a Job,
    opts: &'a CheckOptions,
    progress: &'a (dyn Fn(&str) + Sync),
    geo: Geometry<'a>,
    dir: PathBuf,
    /// The natively preprocessed files CBMC reads.
    front: crate::c_front::Front,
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
        if crate::vhc::is_identifier(s) {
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

impl<'a> Engine<'a> {
    fn new(
        job: &'a Job,
        opts: &'a CheckOptions,
        progress: &'a (dyn Fn(&str) + Sync),
    ) -> Result<Engine<'a>, String> {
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
        std::fs::create_dir_all(dir.join("cells"))
            .map_err(|e| format!("{}: {e}", dir.display()))?;
        let adapter = dir.join("adapter.c");
        std::fs::write(&adapter, &job.unit.adapter)
            .map_err(|e| format!("{}: {e}", adapter.display()))?;
        let replay = Replay::build(&job.unit, model.n, &dir.join("replay"), false)
            .map_err(|e| e.to_string())?;
        let hz =
            crate::replay::hazards(&job.unit, &dir.join("hazards")).map_err(|e| e.to_string())?;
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
        // CBMC reads the natively preprocessed units, refused constructs end here.
        let goto = crate::c_front::GotoTools::locate(&opts.cbmc.path)?;
        let front = crate::c_front::Front::prepare(&job.unit, &adapter, &dir.join("front"), &goto)?;
        let front_note = format!("c front: {:.3} s before CBMC", front.seconds);
        let geo = Geometry::new(model, set);
        let split_dims = if job.unit.reads_previous {
            (0..model.n).collect()
        } else {
            vec![0, 1, 2]
        };
        let stop = Arc::new(AtomicBool::new(false));
        Ok(Engine {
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
            notes: Mutex::new(vec![front_note]),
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
        if let Some(v) = self.falsify() {
            return v;
        }
        if let Some(c) = &self.job.supervisor {
            return self.contract(c);
        }
        let pool = match rayon::ThreadPoolBuilder::new()
            .num_threads(self.opts.threads.max(1))
            .build()
        {
            Ok(p) => p,
            Err(e) => {
                return Verdict::Inconclusive {
                    reason: format!("cannot start worker threads: {e}"),
                }
            }
        };
        let cells = self.initial_cells();
        (self.progress)(&format!("proof: {} initial cells", cells.len()));
        let outcome = pool.install(|| {
            use rayon::prelude::*;
            cells
                .into_par_iter()
                .map(|c| self.prove(c))
                .reduce(|| Outcome::Proved, Outcome::join)
        });
        outcome.verdict()
    }

    // ---- falsification ----------------------------------------------------

    fn falsify(&self) -> Option<Verdict> {
        if self.opts.falsify_samples == 0 {
            return None;
        }
        let t = Instant::now();
        let set = &self.job.set;
        let states = crate::falsify::samples(
            self.model(),
            &set.a,
            &set.b,
            self.opts.falsify_samples,
            0x5eed,
        );
        self.stats
            .falsify_states
            .store(states.len(), Ordering::Relaxed);
        (self.progress)(&format!("falsify: {} states of S", states.len()));
        // The whole batch may take a while for a slow controller: one timeout per 1000 states.
        let budget = self.opts.timeout * (1 + states.len() as u32 / 1000);
        let found = crate::falsify::search(
            self.model(),
            &self.geo.adm,
            &self.replay,
            &states,
            self.opts.tol,
            budget,
        );
        // Nothing wrong with the plain build: the same states under the
        // sanitizers and FP traps find run-time errors natively in seconds.
        let found = match found {
            Ok(None) => match self.checked_replay() {
                Ok(checked) => crate::falsify::search(
                    self.model(),
                    &self.geo.adm,
                    checked,
                    &states,
                    self.opts.tol,
                    budget * 4,
                ),
                Err(e) => {
                    self.note(format!("falsify: no sanitizing replay ({e})"));
                    Ok(None)
                }
            },
            other => other,
        };
        *self.stats.falsify_seconds.lock().unwrap() = t.elapsed().as_secs_f64();
        let finding = match found {
            Ok(f) => f?,
            Err(e) => {
                return Some(Verdict::Inconclusive {
                    reason: format!("native replay failed: {e}"),
                })
            }
        };
        self.note(format!("falsify: found {finding:?}"));
        Some(match finding {
            crate::falsify::Finding::Violation {
                state,
                command,
                judgement,
            } => match self.confirm_violation(&state, command, judgement) {
                Outcome::Unsafe(cx) => Verdict::Unsafe { counterexample: cx },
                Outcome::Undecided(r) => Verdict::Inconclusive { reason: r },
                Outcome::Proved | Outcome::Stopped => unreachable!("a confirmation never proves"),
            },
            crate::falsify::Finding::Crash { state, message } => {
                match self.confirm_runtime(&state, Some(&message)) {
                    Outcome::Unsafe(cx) => Verdict::Unsafe { counterexample: cx },
                    Outcome::Undecided(r) => Verdict::Inconclusive { reason: r },
                    Outcome::Proved | Outcome::Stopped => unreachable!(),
                }
            }
            crate::falsify::Finding::Hang { state } => match self.confirm_runtime(&state, None) {
                Outcome::Unsafe(cx) => Verdict::Unsafe { counterexample: cx },
                Outcome::Undecided(r) => Verdict::Inconclusive { reason: r },
                Outcome::Proved | Outcome::Stopped => unreachable!(),
            },
        })
    }

    // ---- supervised controllers -------------------------------------------------

    /// The modular proof of a controller that wraps a generated supervisor:
    /// the supervisor's contract holds by construction (it is byte-identical
    /// to the generator's output for this certified set), so it remains to
    /// prove, on a box containing `S`, that the controller returns the
    /// filter's result at the current state, with every run-time check of its
    /// own code on. One CBMC run; any failure is INCONCLUSIVE (the contract
    /// does not apply), and real violations are found by the falsification
    /// that ran before, with the real supervisor compiled in.
    fn contract(&self, c: &crate::supervisor::Contract) -> Verdict {
        let boxes = self.geo.initial_boxes();
        let n = self.model().n;
        let (mut lo, mut hi) = (vec![f64::INFINITY; n], vec![f64::NEG_INFINITY; n]);
        for (_, l, h) in &boxes {
            for j in 0..n {
                lo[j] = lo[j].min(l[j]);
                hi[j] = hi[j].max(h[j]);
            }
        }
        if boxes.is_empty() {
            return Verdict::Inconclusive {
                reason: "the safe set meets no lead-speed band".into(),
            };
        }
        let v = &self.model().vhc;
        let text = harness::contract(
            &self.meta,
            &v.state_names(),
            &lo,
            &hi,
            (v.a_min, v.a_max),
            c,
        );
        let path = self.dir.join("contract.c");
        if let Err(e) = std::fs::write(&path, text) {
            return Verdict::Inconclusive {
                reason: format!("{}: {e}", path.display()),
            };
        }
        (self.progress)(&format!(
            "proof: modular, through the contract of {}",
            c.prefix
        ));
        let out = self.cbmc_with(&path, Some(&c.file));
        if out.proved() {
            return Verdict::Safe;
        }
        if let Some(v) = self.contract_counterexample(&out) {
            return v;
        }
        let why = match out.failures().first() {
            Some(p) => format!("{} ({})", p.description, p.id),
            None => out
                .problem()
                .unwrap_or_else(|| "CBMC neither proved nor refuted".into()),
        };
        Verdict::Inconclusive {
            reason: format!(
                "the modular proof through the supervisor {} does not go through: {why} [{}]; the controller must \
                 call {}_filter once with the current state (its previous commands included) and return its result \
                 unmodified",
                c.prefix,
                path.display(),
                c.prefix
            ),
        }
    }

    /// A refutation of the contract harness at a state of `S` where the
    /// native controller (real supervisor compiled in) violates the safe set
    /// or crashes: a counterexample, confirmed as any other.
    fn contract_counterexample(&self, out: &cbmc::RunOutcome) -> Option<Verdict> {
        let n = self.model().n;
        for p in out.failures() {
            let Some(z) = (0..n)
                .map(|j| p.last_double(harness::ENTRY, &format!("pc_z{j}")))
                .collect::<Option<Vec<f64>>>()
            else {
                continue;
            };
            if !self.in_set(&z) {
                continue;
            }
            let Ok(batch) = self.replay.run(std::slice::from_ref(&z), self.opts.timeout) else {
                continue;
            };
            let outcome = match (batch.commands.first(), batch.stop) {
                (Some(&a), _) => match judge(self.model(), &self.geo.adm, &z, a, self.opts.tol) {
                    j @ Judgement::Violated { .. } => self.confirm_violation(&z, a, j),
                    _ => continue,
                },
                (None, Stop::Crashed { message, .. }) => self.confirm_runtime(&z, Some(&message)),
                (None, _) => continue,
            };
            if let Outcome::Unsafe(counterexample) = outcome {
                return Some(Verdict::Unsafe { counterexample });
            }
        }
        None
    }

    // ---- CBMC -----------------------------------------------------------------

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
            };
            return (out, path);
        }
        (self.cbmc(&path), path)
    }

    fn checked_replay(&self) -> Result<&Replay, String> {
        self.checked
            .get_or_init(|| {
                Replay::build(
                    &self.job.unit,
                    self.model().n,
                    &self.dir.join("replay-checked"),
                    true,
                )
                .map_err(|e| e.to_string())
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

    /// Why a violation seen only after other calls, or only by CBMC with
    /// some value of the internal state, is not a counterexample.
    fn needs_internal_state(&self, state: &str, z: &[f64], seen: &str) -> Outcome {
        Outcome::Undecided(format!(
            "{state}: {seen} at z = {z:?}, but its first call at z (a fresh native replay) does not show it. \
             portcheck checks a controller as a function of the state and its declared previous commands \
             (DESIGN.md section 1), so the proof covers every value of that state and this violation \
             cannot be replayed; make the state an input (roles a_1..a_k) or declare constants `const`"
        ))
    }

    /// A state where the native command violates `S`: confirm it with CBMC
    /// on the concrete state. CBMC proving the concrete step contradicts the
    /// replay: a tool defect, reported as INCONCLUSIVE.
    fn confirm_violation(&self, z: &[f64], command: f64, j: Judgement) -> Outcome {
        let Judgement::Violated { violated, a_t, w } = j else {
            return Outcome::Undecided("internal: confirmation of an admissible command".into());
        };
        // With internal state, a command of a batch replay came after other
        // calls: only the first call at z (a fresh process) is a counterexample.
        if let Some(state) = self.internal_state() {
            let batch = match self.replay.run(&[z.to_vec()], self.opts.timeout) {
                Ok(b) => b,
                Err(e) => return Outcome::Undecided(format!("native replay failed: {e}")),
            };
            let Some(&first) = batch.commands.first() else {
                return match batch.stop {
                    Stop::Crashed { message, .. } => self.confirm_runtime(z, Some(&message)),
                    _ => self.confirm_runtime(z, None),
                };
            };
            return match judge(self.model(), &self.geo.adm, z, first, self.opts.tol) {
                j @ Judgement::Violated { .. } => self.confirm_violation_first(z, first, j),
                _ => self.needs_internal_state(
                    &state,
                    z,
                    &format!("after earlier calls its command {command:e} violates the safe set ({violated:?})"),
                ),
            };
        }
        self.confirm_violation_first(z, command, Judgement::Violated { violated, a_t, w })
    }

    /// [`Self::confirm_violation`] of the command of the controller's first call at `z`.
    fn confirm_violation_first(&self, z: &[f64], command: f64, j: Judgement) -> Outcome {
        let Judgement::Violated { violated, a_t, w } = j else {
            return Outcome::Undecided("internal: confirmation of an admissible command".into());
        };
        let (out, path) = self.concrete(z, a_t, w);
        let cx = |a_t: f64, w: f64, violated: Violated| {
            Outcome::Unsafe(Box::new(Counterexample {
                state: z.to_vec(),
                a_t,
                w,
                command,
                violated,
                replayed: true,
            }))
        };
        if out.proved() {
            return Outcome::Undecided(format!(
                "tool defect: the native replay violates the safe set at z = {z:?} (command {command:e}, {violated:?}) \
                 but CBMC proves the concrete step ({}); please report this",
                path.display()
            ));
        }
        let fails = out.failures();
        // A run-time error at the same state is the root cause: report it when
        // the sanitizing replay reproduces it.
        if let Some(p) = fails
            .iter()
            .find(|p| !p.description.starts_with("portcheck.") && !p.is_unwinding())
        {
            if let Ok(checked) = self.checked_replay() {
                if let Ok(crate::replay::Batch {
                    stop: Stop::Crashed { message, .. },
                    ..
                }) = checked.run(&[z.to_vec()], self.opts.timeout)
                {
                    return Outcome::Unsafe(Box::new(Counterexample {
                        state: z.to_vec(),
                        a_t: p.last_double(harness::ENTRY, "pc_aT").unwrap_or(a_t),
                        w: p.last_double(harness::ENTRY, "pc_w").unwrap_or(w),
                        command,
                        violated: Violated::RuntimeError {
                            property: p.id.clone(),
                            description: format!("{} (native replay: {message})", p.description),
                        },
                        replayed: true,
                    }));
                }
            }
        }
        if fails.is_empty() {
            self.note(format!(
                "CBMC could not confirm the counterexample on the concrete state ({}); it stands on its native replay",
                out.problem().unwrap_or_default()
            ));
            return cx(a_t, w, violated);
        }
        // Prefer CBMC's own witness of the same row (its a_T and w are exact).
        if let Violated::Containment { row, .. } = &violated {
            let id = format!("{}{row}:", harness::ROW);
            if let Some(p) = fails.iter().find(|p| p.description.starts_with(&id)) {
                if let (Some(at), Some(ww)) = (
                    p.last_double(harness::ENTRY, "pc_aT"),
                    p.last_double(harness::ENTRY, "pc_w"),
                ) {
                    let next = self.model().step(z, self.model().sat(command), at, ww);
                    let excess = dot(&self.job.set.a[*row], &next) - self.job.set.b[*row];
                    if excess > self.opts.tol {
                        return cx(at, ww, Violated::Containment { row: *row, excess });
                    }
                }
            }
        }
        cx(a_t, w, violated)
    }

    /// A run-time error: natively (crash/hang message) or by CBMC. Confirm by
    /// the other side.
    fn confirm_runtime(&self, z: &[f64], native: Option<&str>) -> Outcome {
        // The controller does not see a_T or w: any admissible pair will do.
        let (lo, hi) = self.model().lead_interval(z[VT]);
        let v = &self.model().vhc;
        let (out, path) = self.concrete(z, 0.5 * (lo + hi), 0.5 * (v.w_min + v.w_max));
        let fails = out.failures();
        if let Some(p) = fails.iter().find(|p| p.is_unwinding()) {
            return Outcome::Undecided(format!(
                "incomplete unwinding: {} ({}) at z = {z:?} with --unwind {}; the controller's loop does not end \
                 (or needs more iterations: raise the unwind bound){}",
                p.description,
                p.id,
                self.opts.unwind,
                if native.is_none() { "; natively it did not return within the time limit" } else { "" }
            ));
        }
        if let Some(p) = fails
            .iter()
            .find(|p| !p.description.starts_with("portcheck."))
        {
            match native {
                Some(msg) => {
                    return Outcome::Unsafe(Box::new(Counterexample {
                        state: z.to_vec(),
                        a_t: p.last_double(harness::ENTRY, "pc_aT").unwrap_or(0.0),
                        w: p.last_double(harness::ENTRY, "pc_w").unwrap_or(0.0),
                        command: f64::NAN,
                        violated: Violated::RuntimeError {
                            property: p.id.clone(),
                            description: format!("{} (native replay: {msg})", p.description),
                        },
                        replayed: true,
                    }))
                }
                None => {
                    return Outcome::Undecided(format!(
                        "the controller did not return natively at z = {z:?}; CBMC reports {} ({})",
                        p.description, p.id
                    ))
                }
            }
        }
        Outcome::Undecided(match native {
            Some(msg) => format!(
                "the native replay crashed at z = {z:?} ({msg}) but CBMC finds no run-time error there ({}; {}): \
                 tool defect or undefined behaviour CBMC does not model",
                out.problem().unwrap_or_else(|| "all properties proved".into()),
                path.display()
            ),
            None => format!(
                "the controller did not return natively within {:?} at z = {z:?}; CBMC: {}",
                self.opts.timeout,
                out.problem().unwrap_or_else(|| "no loop problem found".into())
            ),
        })
    }

    // ---- cells ----------------------------------------------------------------

    /// The ODD box tightened to `S`, cut at the band borders ([`Geometry::initial_boxes`]).
    fn initial_cells(&self) -> Vec<CellBox> {
        self.geo
            .initial_boxes()
            .into_iter()
            .map(|(band, lo, hi)| CellBox {
                id: format!("b{band}"),
                band,
                lo,
                hi,
                timeouts: 0,
            })
            .collect()
    }

    fn requirement(&self, c: &CellBox) -> Option<Requirement> {
        self.geo.requirement(c.band, &c.lo, &c.hi)
    }

    fn row_margin(&self, row: &crate::admissible::LiftedRow, zmax: &[f64]) -> f64 {
        self.geo.row_margin(row, zmax)
    }

    fn can_split(&self, c: &CellBox) -> Option<usize> {
        let (j, w) = self
            .split_dims
            .iter()
            .map(|&j| (j, (c.hi[j] - c.lo[j]) / self.scale[j]))
            .max_by(|a, b| a.1.total_cmp(&b.1))?;
        (w > MIN_WIDTH).then_some(j)
    }

    fn split_timed_out(&self, mut c: CellBox, why: &str) -> Outcome {
        c.timeouts += 1;
        self.split(c, why)
    }

    fn split(&self, c: CellBox, why: &str) -> Outcome {
        let Some(j) = self.can_split(&c) else {
            return Outcome::Undecided(format!(
                "cell {} (band {}, box {:?} .. {:?}) reached the minimum size undecided: {why}",
                c.id, c.band, c.lo, c.hi
            ));
        };
        if self.stats.cells.load(Ordering::Relaxed) >= MAX_CELLS {
            return Outcome::Undecided(format!("more than {MAX_CELLS} cells needed; last: {why}"));
        }
        self.stats.cells_split.fetch_add(1, Ordering::Relaxed);
        let mid = c.lo[j] + (c.hi[j] - c.lo[j]) / 2.0;
        let mut a = c.clone();
        let mut b = c;
        a.id = format!("{}_{j}l", a.id);
        a.hi[j] = mid;
        b.id = format!("{}_{j}h", b.id);
        b.lo[j] = mid;
        let (x, y) = rayon::join(|| self.prove(a), || self.prove(b));
        x.join(y)
    }

    /// Prove one cell (recursively splitting).
    fn prove(&self, c: CellBox) -> Outcome {
        if self.stop.load(Ordering::Relaxed) {
            return Outcome::Stopped;
        }
        let n_cells = self.stats.cells.fetch_add(1, Ordering::Relaxed) + 1;
        if n_cells % 25 == 0 {
            (self.progress)(&format!(
                "proof: {n_cells} cells, {} CBMC runs",
                self.stats.cbmc_runs.load(Ordering::Relaxed)
            ));
        }
        let out = self.prove_cell(c);
        if !matches!(out, Outcome::Proved | Outcome::Stopped) {
            self.stop.store(true, Ordering::Relaxed);
        }
        out
    }

    fn in_set(&self, z: &[f64]) -> bool {
        self.geo.in_set(z)
    }

    /// States of the cell for the native pre-screen: the LP maximisers and
    /// random points of the box that lie in `S`.
    fn cell_points(&self, c: &CellBox, mut points: Vec<Vec<f64>>) -> Vec<Vec<f64>> {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        c.id.hash(&mut h);
        let mut rng = crate::falsify::Rng::new(h.finish());
        let mut found = 0;
        for _ in 0..PRESCREEN_TRIES {
            let z: Vec<f64> =
                c.lo.iter()
                    .zip(&c.hi)
                    .map(|(l, h)| l + (h - l) * rng.unit())
                    .collect();
            if self.in_set(&z) {
                points.push(z);
                found += 1;
                if found == PRESCREEN_POINTS {
                    break;
                }
            }
        }
        points
    }

    fn prove_cell(&self, mut c: CellBox) -> Outcome {
        (c.lo, c.hi) = self.geo.tighten(&c.lo, &c.hi);
        let Some(Requirement {
            lo: lo_req,
            hi: hi_req,
            binding,
            points,
        }) = self.requirement(&c)
        else {
            self.stats.cells_empty.fetch_add(1, Ordering::Relaxed);
            return Outcome::Proved;
        };
        // Native pre-screen: a real violation is a counterexample; a command
        // outside [lo_req, hi_req] means range mode would be refuted anyway.
        let pts = self.cell_points(&c, points);
        let mut range_ok = lo_req <= hi_req;
        let mut sampled: Vec<(Vec<f64>, f64)> = Vec::new();
        if !pts.is_empty() {
            let batch = match self.replay.run(&pts, self.opts.timeout) {
                Ok(b) => b,
                Err(e) => return Outcome::Undecided(format!("native replay failed: {e}")),
            };
            for (z, &cmd) in pts.iter().zip(&batch.commands) {
                let in_s = self.in_set(z);
                if in_s {
                    if let j @ Judgement::Violated { .. } =
                        judge(self.model(), &self.geo.adm, z, cmd, self.opts.tol)
                    {
                        return self.confirm_violation(z, cmd, j);
                    }
                }
                let u = self.model().sat(cmd);
                if !(u >= lo_req && u <= hi_req) {
                    range_ok = false;
                }
                if u.is_finite() {
                    sampled.push((z.clone(), u));
                }
            }
            match batch.stop {
                Stop::Done => {}
                Stop::Crashed { at, message } if self.in_set(&pts[at]) => {
                    return self.confirm_runtime(&pts[at], Some(&message))
                }
                Stop::Hung { at } if self.in_set(&pts[at]) => {
                    return self.confirm_runtime(&pts[at], None)
                }
                _ => range_ok = false,
            }
        }
        let mut why =
            format!("no single command range fits the cell (lo_req {lo_req:e}, hi_req {hi_req:e})");
        // Affine mode: the controller minus a fitted l.z, within a range the LPs allow.
        if !range_ok && !binding.is_empty() {
            if let Some(fitted) = self.affine_fit(&sampled) {
                // Products by powers of two are exact and cheap for CBMC: try
                // that l first, the fitted one if it does not fit.
                let cheap = powers_of_two(&fitted);
                let mut candidates = vec![cheap];
                if candidates[0] != fitted {
                    candidates.push(fitted);
                }
                let mut found = None;
                for l in candidates {
                    let (lo_d, hi_d) = self.geo.affine_range(c.band, &c.lo, &c.hi, &l, &binding);
                    let fits = lo_d <= hi_d
                        && sampled.iter().all(|(z, u)| {
                            let d = u - dot(&l, z);
                            d >= lo_d && d <= hi_d
                        });
                    found = Some((l, lo_d, hi_d, fits));
                    if fits {
                        break;
                    }
                }
                let (l, lo_d, hi_d, fits) = found.expect("one candidate");
                if fits {
                    self.stats.cells_affine.fetch_add(1, Ordering::Relaxed);
                    match self.run_mode(&c, Some((lo_d, hi_d)), Some(&l), &[]) {
                        CellRun::Proved => return Outcome::Proved,
                        CellRun::Decided(o) => return o,
                        CellRun::Admissible(w) => why = w,
                        CellRun::TimedOut(w) => return self.split_timed_out(c, &w),
                    }
                } else {
                    why = format!("no affine enclosure of the command fits the cell (d in [{lo_d:e}, {hi_d:e}])");
                }
            }
        }
        if range_ok {
            self.stats.cells_range.fetch_add(1, Ordering::Relaxed);
            match self.run_mode(&c, Some((lo_req, hi_req)), None, &[]) {
                CellRun::Proved => return Outcome::Proved,
                CellRun::Decided(o) => return o,
                CellRun::Admissible(w) => why = w,
                CellRun::TimedOut(w) => return self.split_timed_out(c, &w),
            }
        }
        if !binding.is_empty() && binding.len() <= MAX_LIFTED && self.can_split(&c).is_none() {
            self.stats.cells_rows.fetch_add(1, Ordering::Relaxed);
            match self.run_mode(&c, None, None, &binding) {
                CellRun::Proved => return Outcome::Proved,
                CellRun::Decided(o) => return o,
                CellRun::Admissible(w) => why = w,
                CellRun::TimedOut(w) => return self.split_timed_out(c, &w),
            }
        }
        self.split(c, &why)
    }

    /// Least-squares `l` with `sat(a) ~ c0 + l.z` over the samples (in scaled
    /// coordinates); `None` with too few samples. Any `l` is sound: it only
    /// decides how tight the enclosure can be.
    fn affine_fit(&self, sampled: &[(Vec<f64>, f64)]) -> Option<Vec<f64>> {
        let n = self.model().n;
        let dims = &self.split_dims; // coordinates the controller may depend on
        let m = dims.len() + 1;
        if sampled.len() < m + 1 {
            return None;
        }
        let x = nalgebra::DMatrix::from_fn(sampled.len(), m, |i, j| {
            if j == 0 {
                1.0
            } else {
                sampled[i].0[dims[j - 1]] / self.scale[dims[j - 1]]
            }
        });
        let y = nalgebra::DVector::from_iterator(sampled.len(), sampled.iter().map(|(_, u)| *u));
        let coef = x.svd(true, true).solve(&y, 1e-12).ok()?;
        let mut l = vec![0.0; n];
        for (j, &d) in dims.iter().enumerate() {
            l[d] = coef[j + 1] / self.scale[d];
        }
        l.iter().all(|v| v.is_finite()).then_some(l)
    }

    /// Range or affine mode on the box alone first (no rows of `S` assumed:
    /// CBMC proves the question on a superset of the cell, and the row
    /// assumptions cost it several times the controller's own arithmetic)
    /// when the command at the box's corners and random points already
    /// answers it; with the rows that cut the box if that fails or CBMC
    /// refutes it outside `S`.
    fn run_mode(
        &self,
        c: &CellBox,
        range: Option<(f64, f64)>,
        affine: Option<&[f64]>,
        lifted: &[usize],
    ) -> CellRun {
        if let Some(range) = range.filter(|r| self.box_answers(c, *r, affine)) {
            match self.run_cell(c, Some(range), affine, lifted, false) {
                CellRun::Admissible(_) => {}
                other => return other,
            }
        }
        self.run_cell(c, range, affine, lifted, true)
    }

    /// The native command at the corners and random points of the whole box
    /// (in `S` or not) satisfies `lo <= sat(a) - l.z <= hi`.
    fn box_answers(&self, c: &CellBox, (lo, hi): (f64, f64), affine: Option<&[f64]>) -> bool {
        let n = c.lo.len();
        if n > 12 {
            return false;
        }
        let mut pts: Vec<Vec<f64>> = (0..1usize << n)
            .map(|m| {
                (0..n)
                    .map(|j| if m >> j & 1 == 1 { c.hi[j] } else { c.lo[j] })
                    .collect()
            })
            .collect();
        let mut rng = crate::falsify::Rng::new(pts.len() as u64 ^ 0xb0c5);
        for _ in 0..PRESCREEN_POINTS {
            pts.push(
                c.lo.iter()
                    .zip(&c.hi)
                    .map(|(l, h)| l + (h - l) * rng.unit())
                    .collect(),
            );
        }
        let Ok(batch) = self.replay.run(&pts, self.opts.timeout) else {
            return false;
        };
        matches!(batch.stop, Stop::Done)
            && pts.iter().zip(&batch.commands).all(|(z, &a)| {
                let d = self.model().sat(a) - affine.map_or(0.0, |l| dot(l, z));
                // A margin for the rounding the harness's bounds account for.
                let m = 1e-9 * (1.0 + lo.abs().max(hi.abs()));
                d >= lo + m && d <= hi - m
            })
    }

    /// One CBMC run on a cell harness: range mode (`range`) or row mode
    /// (`lifted` band rows); `with_rows`: assume the rows of `S` that cut the box.
    fn run_cell(
        &self,
        c: &CellBox,
        range: Option<(f64, f64)>,
        affine: Option<&[f64]>,
        lifted: &[usize],
        with_rows: bool,
    ) -> CellRun {
        let set = &self.job.set;
        let rows: Vec<Row> = set
            .a
            .iter()
            .zip(&set.b)
            .enumerate()
            .filter(|(_, (r, b))| with_rows && box_max(r, &c.lo, &c.hi) > **b)
            .map(|(i, (r, b))| Row {
                index: i,
                coef: r,
                rhs: *b,
            })
            .collect();
        let zmax: Vec<f64> =
            c.lo.iter()
                .zip(&c.hi)
                .map(|(l, h)| l.abs().max(h.abs()))
                .collect();
        let band_rows = &self.geo.adm.bands[c.band].rows;
        let lifted: Vec<harness::Lifted> = lifted
            .iter()
            .map(|&k| {
                let r = &band_rows[k];
                harness::Lifted {
                    index: r.row,
                    z: &r.z,
                    cmd: r.cmd,
                    rhs: r.rhs,
                    extra_margin: self.row_margin(r, &zmax),
                }
            })
            .collect();
        let names = self.model().vhc.state_names();
        let mode = match (range, affine) {
            (Some(_), Some(_)) => "affine",
            (Some(_), None) => "range",
            _ => "rows",
        };
        let text = harness::cell(
            &self.meta,
            &harness::Cell {
                id: c.id.clone(),
                band: c.band,
                names: &names,
                lo: &c.lo,
                hi: &c.hi,
                rows,
                a_min: self.geo.adm.a_min,
                a_max: self.geo.adm.a_max,
                range,
                affine,
                lifted,
            },
        );
        let rows_tag = if with_rows { "" } else { "-box" };
        let path = self
            .dir
            .join("cells")
            .join(format!("{}-{mode}{rows_tag}.c", c.id));
        if let Err(e) = std::fs::write(&path, text) {
            return CellRun::Decided(Outcome::Undecided(format!("{}: {e}", path.display())));
        }
        self.stats.cells_cbmc.fetch_add(1, Ordering::Relaxed);
        let out = self.cbmc(&path);
        if out.proved() {
            if std::env::var_os("PORTCHECK_KEEP").is_none() {
                let _ = std::fs::remove_file(&path);
            }
            return CellRun::Proved;
        }
        if out.status == cbmc::RunStatus::Cancelled {
            return CellRun::Decided(Outcome::Stopped);
        }
        if out.status == cbmc::RunStatus::Timeout && c.timeouts < MAX_TIMEOUT_SPLITS {
            return CellRun::TimedOut(format!(
                "CBMC timed out after {:.1} s on cell {}",
                out.seconds, c.id
            ));
        }
        let fails = out.failures();
        if fails.is_empty() {
            return CellRun::Decided(Outcome::Undecided(format!(
                "cell {} ({}): {}",
                c.id,
                path.display(),
                out.problem()
                    .unwrap_or_else(|| "CBMC neither proved nor refuted".into())
            )));
        }
        self.refuted(c, &fails, &path)
    }

    /// CBMC refuted a cell harness: find out whether the point is real.
    fn refuted(&self, c: &CellBox, fails: &[&Property], path: &Path) -> CellRun {
        let n = self.model().n;
        if let Some(p) = fails.iter().find(|p| p.is_unwinding()) {
            return CellRun::Decided(Outcome::Undecided(format!(
                "incomplete unwinding: {} ({}) with --unwind {}; the controller's loop does not end within the bound \
                 (raise the unwind bound if it is finite) [cell {}]",
                p.description, p.id, self.opts.unwind, c.id
            )));
        }
        // Prefer a run-time error over a range failure: it is the stronger finding.
        let p = fails
            .iter()
            .find(|p| !p.description.starts_with("portcheck."))
            .or_else(|| fails.first())
            .expect("non-empty");
        let z: Option<Vec<f64>> = (0..n)
            .map(|j| p.last_double(harness::ENTRY, &format!("pc_z{j}")))
            .collect();
        let Some(z) = z else {
            return CellRun::Decided(Outcome::Undecided(format!(
                "CBMC refuted {} in {} without a usable trace",
                p.id,
                path.display()
            )));
        };
        if !self.in_set(&z) {
            // Only the loosened assumptions admitted this point: not a state of S.
            return CellRun::Admissible(format!(
                "CBMC refuted {} at z = {z:?}, just outside S",
                p.description
            ));
        }
        if !p.description.starts_with("portcheck.") {
            let checked = match self.checked_replay() {
                Ok(r) => r,
                Err(e) => {
                    return CellRun::Decided(Outcome::Undecided(format!(
                        "cannot build the checked replay: {e}"
                    )))
                }
            };
            return CellRun::Decided(match checked.run(std::slice::from_ref(&z), self.opts.timeout) {
                Ok(b) => match b.stop {
                    Stop::Crashed { message, .. } => self.confirm_runtime(&z, Some(&message)),
                    Stop::Hung { .. } => self.confirm_runtime(&z, None),
                    Stop::Done => match self.internal_state() {
                        Some(state) => self.needs_internal_state(
                            &state,
                            &z,
                            &format!("CBMC reports {} ({}) with some value of it", p.description, p.id),
                        ),
                        None => Outcome::Undecided(format!(
                            "CBMC reports {} ({}) at z = {z:?}, which the native replay with sanitizers and FP traps \
                             does not reproduce (command {:e}); not reported as UNSAFE",
                            p.description, p.id, b.commands[0]
                        )),
                    },
                },
                Err(e) => Outcome::Undecided(format!("native replay failed: {e}")),
            });
        }
        let batch = match self.replay.run(std::slice::from_ref(&z), self.opts.timeout) {
            Ok(b) => b,
            Err(e) => {
                return CellRun::Decided(Outcome::Undecided(format!("native replay failed: {e}")))
            }
        };
        let Some(&command) = batch.commands.first() else {
            return CellRun::Decided(match batch.stop {
                Stop::Crashed { message, .. } => self.confirm_runtime(&z, Some(&message)),
                _ => self.confirm_runtime(&z, None),
            });
        };
        // CBMC's command at z (from any static state, --nondet-static) and
        // the native one (fresh process) should be the same double.
        let cbmc_a = p
            .last_double(harness::ENTRY, "pc_a")
            .filter(|a| *a != command && !(a.is_nan() && command.is_nan()));
        if let Some(a) = cbmc_a {
            self.note(format!(
                "CBMC's command {a:e} and the native {command:e} differ at z = {z:?}"
            ));
        }
        match judge(self.model(), &self.geo.adm, &z, command, self.opts.tol) {
            j @ Judgement::Violated { .. } => CellRun::Decided(self.confirm_violation(&z, command, j)),
            Judgement::WithinTolerance { row, excess } => CellRun::Decided(Outcome::Undecided(format!(
                "at z = {z:?} the command {command:e} violates row {row} of S by {excess:e}, within the tolerance {:e}: \
                 numerically undecided",
                self.opts.tol
            ))),
            Judgement::Admissible => {
                // CBMC's own command is not admissible at z: every cell that
                // contains z is refuted with it again, splitting cannot help.
                let inadmissible = cbmc_a
                    .filter(|&a| judge(self.model(), &self.geo.adm, &z, a, self.opts.tol) != Judgement::Admissible);
                match (inadmissible, self.internal_state()) {
                    (Some(a), Some(state)) => CellRun::Decided(self.needs_internal_state(
                        &state,
                        &z,
                        &format!("CBMC refutes {} with some value of it (command {a:e})", p.description),
                    )),
                    (Some(a), None) => CellRun::Decided(Outcome::Undecided(format!(
                        "CBMC refuted {} at z = {z:?} with the command {a:e} (not admissible there), natively \
                         {command:e} (admissible): the command is not a function of the state alone (uninitialised \
                         memory, or a library function CBMC models differently), which portcheck cannot prove [{}]",
                        p.description,
                        path.display()
                    ))),
                    (None, _) => CellRun::Admissible(format!(
                        "CBMC refuted {} at z = {z:?} (command {command:e}), which is admissible there",
                        p.description
                    )),
                }
            }
        }
    }
}

/// `l` with every coefficient rounded to the nearest power of two (in
/// log scale; zero stays zero): the harness's `l.z` then has no rounding in
/// its products. Any `l` is sound (see `affine_fit`).
fn powers_of_two(l: &[f64]) -> Vec<f64> {
    l.iter()
        .map(|&x| {
            if x == 0.0 || !x.is_finite() {
                0.0
            } else {
                x.signum() * 2f64.powi(x.abs().log2().round() as i32)
            }
        })
        .collect()
}

/// The result of one CBMC run on a cell.
enum CellRun {
    Proved,
    /// The job is decided (UNSAFE) or cannot be (INCONCLUSIVE).
    Decided(Outcome),
    /// Refuted at a point where the command is admissible: the cell is too coarse.
    Admissible(String),
    /// CBMC ran out of time: smaller cells are easier (fewer rows cut them).
    TimedOut(String),
}
