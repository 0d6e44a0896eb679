//! Branch and bound with interval arithmetic: the proof for Rust entry
//! points generic over the float type ([`crate::rust::driver`]).
//!
//! The safe set is covered by the boxes of [`Geometry::initial_boxes`] (one
//! per band of lead speeds; they cover `S`, see [`crate::check`]). For a box:
//!
//! 1. The LPs of [`Geometry::requirement`] give `[lo_req, hi_req]`: every
//!    saturated command in it keeps `z+` in `S` for every admissible
//!    `(a_T, w)`, at every state of the box intersected with `S` (the worst
//!    lead and disturbance are folded into the lifted rows; the `z` part is
//!    bounded rigorously over box ∩ S). A box that misses `S` is done.
//! 2. The controller runs on the box in interval arithmetic
//!    (`portcheck_float::Interval`, outward rounding): `[c_lo, c_hi]`
//!    encloses the command of the `f64` instantiation at every state of the
//!    box. If it is finite and `sat([c_lo, c_hi])` lies in
//!    `[lo_req, hi_req]`, the box is proved.
//! 3. Otherwise the real `f64` instantiation runs at the LP maximisers, the
//!    box centre and random states of box ∩ S; a violation there (or a
//!    panic, a non-finite command) is UNSAFE with its counterexample, which
//!    is replayed on a fresh driver process before it is reported.
//! 4. Otherwise the box is bisected along its widest scaled coordinate of
//!    `(v, v_T, h)`. A comparison that is ambiguous on the box (the
//!    interval evaluation stopped, `Enclosure::Ambiguous`) also splits it.
//!    After [`AMBIGUOUS_SPLITS`] such splits, and at the minimum size,
//!    ambiguous comparisons are enumerated instead (both sides,
//!    `portcheck_float::interval::Mode::Enumerate`, the union of the paths'
//!    enclosures): a switching surface of the controller then costs boxes
//!    around it only down to that depth, not down to the minimum size in
//!    every direction. An evaluator that keeps the paths apart
//!    ([`Evaluator::paths_apart`]: one affine form per path, judged on the
//!    states that take it) enumerates in its affine runs at once. A box still undecided at the minimum size makes the
//!    job INCONCLUSIVE.
//!
//! **Affine mode** ([`BnbOptions::affine`], on by default): where the
//! interval enclosure does not prove the box, the controller also runs in
//! affine arithmetic (`portcheck_float::Affine`, one noise symbol per
//! state coordinate it reads): every `f64` command on the box lies in
//! `l.z + [d_lo, d_hi]`, so the dependency between state and command is
//! kept. If that band lies inside the actuator range at every state of
//! box ∩ S (rigorous LP bounds on `l.z`; then saturation is the identity
//! there; elsewhere only the interval test applies), LPs
//! give the widest `[lo_d, hi_d]` such that every saturated command `u`
//! with `u - l.z` in it is admissible on the whole box ∩ S (each binding
//! lifted row becomes `(coef + cmd l).z + cmd d <= rhs`, bounded rigorously:
//! [`Geometry::affine_range`], shared with the C checker's affine mode);
//! `[d_lo, d_hi]` inside it proves the box. A linear law then closes on
//! large boxes where intervals, which see `l.z` as a range, need many.
//!
//! Entry points that declare previous commands (`rust.previous = j`,
//! docs/metadata.md) get `a_1..a_j` and are split over them like over
//! `(v, v_T, h)`; the other buffered commands keep their full range in
//! every box, and the LPs range over the full state. State-only rows of
//! `S` hold by its certificate (as in the C checker).

use crate::check::cells::{box_max, CellVerdict, Geometry, Maximisers, Requirement, NO_PIECE};
use crate::check::falsify::Rng;
use crate::check::harness;
use crate::check::replay::{judge, Judgement};
use crate::check::JobResult;
use crate::config::model::Model;
use crate::controller::Params;
use crate::geometry::lp;
use crate::rust::driver::{Driver, Enclosure, Piece, Point};
use crate::rust::evaluator::{Branching, DriverEvaluator, Evaluator, Provable};
use crate::safeset::union::Reach;
use crate::safeset::SafeSet;
use portcheck_float::Interval;
use portcheck_results::render;
use portcheck_results::verdict::{Counterexample, Verdict, Violated};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The reason given for an entry point that only the falsification can run on.
pub const NO_PROOF_BACKEND: &str = "no proof back-end for this entry point";

#[derive(Debug, Clone)]
pub struct BnbOptions {
    pub threads: usize,
    /// A violation larger than this is real (units of the safe-set rows).
    pub tol: f64,
    /// Random states of `S` evaluated before the proof (0: none).
    pub falsify_samples: usize,
    /// Smallest box width, relative to the ODD magnitude of each coordinate.
    pub min_width: f64,
    /// Give up (INCONCLUSIVE) beyond this many boxes.
    pub max_cells: usize,
    /// Per driver request (one controller call or one box).
    pub timeout: Duration,
    /// Try the affine enclosure where the interval one does not prove a box.
    pub affine: bool,
}

impl Default for BnbOptions {
    fn default() -> Self {
        BnbOptions {
            threads: 1,
            tol: 1e-9,
            falsify_samples: 2000,
            min_width: 1e-4,
            max_cells: 200_000,
            timeout: Duration::from_secs(10),
            affine: true,
        }
    }
}

/// The piece of the target, the binding lifted rows of a box into it and
/// their bounds ([`Requirement`]).
type Binding<'b> = (usize, &'b [usize], &'b [f64]);

/// LPs one piece with clauses may spend on its parts ([`BranchAndBound::piece_in_parts`]).
const LPS_PER_PIECE: usize = 4096;

/// Forms of a command judged by LP per lifted row ([`BranchAndBound::bounded_piece`]),
/// the closest by their box bounds.
const LP_FORMS_PER_ROW: usize = 2;

/// A box on which a comparison is ambiguous is split this many times
/// (along its widest coordinate) before both sides are run on it.
const AMBIGUOUS_SPLITS: u32 = 6;
/// Falsification states per cross-check of the enclosures ([`BranchAndBound::cross_check`]).
const CROSS_CHECK_EVERY: usize = 4;

/// Falsification states judged in parallel before the next are looked at:
/// a counterexample early in the order stops the job after its chunk.
const FALSIFY_CHUNK: usize = 64;
/// Random states per undecided box for the `f64` screen.
const SCREEN_POINTS: usize = 4;
const SCREEN_TRIES: usize = 40;

/// One (Rust controller, VHC and class, parameter combination).
#[derive(Debug, Clone)]
pub struct BnbJob {
    pub driver: Driver,
    pub model: Model,
    /// The polytope checked: `S`, or one piece of a union (`reach`).
    pub set: SafeSet,
    pub reach: Reach,
    pub params: Params,
}

#[derive(Default)]
struct Stats {
    cells: AtomicUsize,
    empty: AtomicUsize,
    proved: AtomicUsize,
    split: AtomicUsize,
    ambiguous: AtomicUsize,
    enumerated: AtomicUsize,
    evaluations: AtomicUsize,
    enclosures: AtomicUsize,
    affine_calls: AtomicUsize,
    proved_affine: AtomicUsize,
    /// Scaled volume of the initial boxes, and of the boxes proved or
    /// empty without a split (for progress).
    volume: Mutex<f64>,
    settled: Mutex<f64>,
}

/// The branch and bound of one job over boxes of the safe set.
struct BranchAndBound<'a> {
    eval: &'a dyn Evaluator,
    model: &'a Model,
    set: &'a SafeSet,
    opts: &'a BnbOptions,
    geo: Geometry<'a>,
    scale: Vec<f64>,
    /// Coordinates the controller reads: `(v, v_T, h)` and its previous commands.
    split_dims: Vec<usize>,
    stop: AtomicBool,
    stats: Stats,
    progress: &'a (dyn Fn(&str) + Sync),
}

/// Check one job: falsification, then (generic entry points) the proof.
pub fn check(job: &BnbJob, opts: &BnbOptions, progress: &(dyn Fn(&str) + Sync)) -> JobResult {
    let geo = Geometry::new(&job.model, &job.set);
    let eval = DriverEvaluator::new(&job.driver, &job.params, opts.timeout, geo);
    prove(&eval, &job.model, &job.set, &job.reach, opts, progress)
}

/// The branch and bound of any [`Evaluator`] on `set` into what `reach`
/// says (falsification, then the proof where the evaluator is
/// [`Provable::Yes`]).
pub fn prove(
    eval: &dyn Evaluator,
    model: &Model,
    set: &SafeSet,
    reach: &Reach,
    opts: &BnbOptions,
    progress: &(dyn Fn(&str) + Sync),
) -> JobResult {
    let t0 = Instant::now();
    let result = |verdict: Verdict, e: Option<&BranchAndBound>| {
        let mut notes = Vec::new();
        let (cells, lps) = match e {
            Some(e) => {
                let s = &e.stats;
                let l = |a: &AtomicUsize| a.load(Ordering::Relaxed);
                notes.push(format!(
                    "stats: seconds={:.2} cells={} cells_empty={} cells_proved={} cells_proved_affine={} cells_split={} \
                     ambiguous={} enumerated_paths={} f64_calls={} interval_calls={} affine_calls={} lps={}",
                    t0.elapsed().as_secs_f64(),
                    l(&s.cells),
                    l(&s.empty),
                    l(&s.proved),
                    l(&s.proved_affine),
                    l(&s.split),
                    l(&s.ambiguous),
                    l(&s.enumerated),
                    l(&s.evaluations),
                    l(&s.enclosures),
                    l(&s.affine_calls),
                    l(&e.geo.lps)
                ));
                (l(&s.cells), l(&e.geo.lps))
            }
            None => (0, 0),
        };
        let _ = lps;
        JobResult {
            verdict,
            seconds: t0.elapsed().as_secs_f64(),
            cbmc_runs: 0,
            cells,
            notes,
        }
    };
    if let Err(reason) = validate(eval, model, set) {
        return result(Verdict::Inconclusive { reason }, None);
    }
    let e = BranchAndBound {
        eval,
        model,
        set,
        opts,
        geo: Geometry::reaching(model, set, reach),
        scale: model.scale(),
        split_dims: (0..3 + eval.previous()).collect(),
        stop: AtomicBool::new(false),
        stats: Stats::default(),
        progress,
    };
    let verdict = e.run();
    result(verdict, Some(&e))
}

fn validate(eval: &dyn Evaluator, m: &Model, s: &SafeSet) -> Result<(), String> {
    if s.dim() != m.n {
        return Err(format!(
            "the safe set has {} coordinates, the model of {} has {} (delay k = {})",
            s.dim(),
            m.vhc.name,
            m.n,
            m.vhc.k
        ));
    }
    if s.vhc != m.vhc.name || s.class != m.vhc.class || s.lead_model != m.vhc.lead_model {
        return Err(format!(
            "the safe set is for ({}, {}), the job for ({}, {})",
            s.vhc, s.class, m.vhc.name, m.vhc.class
        ));
    }
    if !s.certificate.checked {
        return Err("the safe set has no checked certificate".into());
    }
    if eval.previous() > m.vhc.k {
        return Err(format!(
            "`{}` reads a_1..a_{}, but {} has a delay of {} cycle(s)",
            eval.function(),
            eval.previous(),
            m.vhc.name,
            m.vhc.k
        ));
    }
    Ok(())
}

impl BranchAndBound<'_> {
    fn commands(&self, zs: &[Vec<f64>]) -> Vec<Result<Point, String>> {
        self.stats
            .evaluations
            .fetch_add(zs.len(), Ordering::Relaxed);
        self.eval.commands(zs)
    }

    fn run(&self) -> Verdict {
        let pool = match crate::check::cells::worker_pool(self.opts.threads) {
            Ok(p) => p,
            Err(verdict) => return verdict,
        };
        if let Some(v) = pool.install(|| self.falsify()) {
            return v;
        }
        match self.eval.provable() {
            Provable::Yes => {}
            Provable::NotGeneric => {
                return Verdict::Inconclusive {
                    reason: format!(
                        "{NO_PROOF_BACKEND} (`{}` is not generic over the float type; falsification on {} states of \
                         S found no counterexample)",
                        self.eval.function(),
                        self.opts.falsify_samples
                    ),
                }
            }
            Provable::Refused(reason) => return Verdict::Inconclusive { reason },
        }
        let boxes = self.geo.initial_boxes();
        *self.stats.volume.lock().expect("not poisoned") =
            boxes.iter().map(|(_, lo, hi)| self.volume(lo, hi)).sum();
        (self.progress)(&format!("branch and bound: {} initial boxes", boxes.len()));
        let out = pool.install(|| {
            use rayon::prelude::*;
            boxes
                .into_par_iter()
                .map(|(band, lo, hi)| self.prove(band, lo, hi, 0))
                .reduce(|| CellVerdict::Proved, CellVerdict::join)
        });
        out.verdict()
    }

    fn falsify(&self) -> Option<Verdict> {
        if self.opts.falsify_samples == 0 {
            return None;
        }
        let set = self.set;
        let states = crate::check::falsify::samples(
            self.model,
            &set.a,
            &set.b,
            self.opts.falsify_samples,
            0x5eed,
        );
        (self.progress)(&format!("falsify: {} states of S", states.len()));
        let points = self.commands(&states);
        // The states are judged in parallel, a chunk at a time: the first
        // state in order that decides the job decides it, as one at a time.
        let judged = |i: usize| {
            // The enclosures are checked against the f64 command at one
            // state in CROSS_CHECK_EVERY (a screen for code that computes
            // differently per float type, or a defect): three runs per
            // state where the falsification needs one.
            match self.screen(&states[i], points[i].clone()) {
                (CellVerdict::Proved, Some(cmd)) if i % CROSS_CHECK_EVERY == 0 => {
                    self.cross_check(&states[i], cmd)
                }
                (CellVerdict::Proved, _) => CellVerdict::Proved,
                (out, _) => out,
            }
        };
        for start in (0..states.len()).step_by(FALSIFY_CHUNK) {
            use rayon::prelude::*;
            let end = (start + FALSIFY_CHUNK).min(states.len());
            let outs: Vec<CellVerdict> = (start..end).into_par_iter().map(judged).collect();
            for out in outs {
                match out {
                    CellVerdict::Proved | CellVerdict::Stopped => {}
                    CellVerdict::Unsafe(cx) => return Some(Verdict::Unsafe { counterexample: cx }),
                    CellVerdict::Undecided(reason) => {
                        return Some(Verdict::Inconclusive { reason })
                    }
                }
            }
        }
        None
    }

    /// The proof is about the interval and affine instantiations of the
    /// entry point; it says something about the shipped `f64` one only if
    /// they enclose its command. At a state `z` (a degenerate box) they
    /// must: otherwise the entry point computes differently per float type
    /// (code that depends on `T` beyond `Float`) or `portcheck_float` has a
    /// defect. Either way no proof: INCONCLUSIVE.
    fn cross_check(&self, z: &[f64], cmd: f64) -> CellVerdict {
        if self.eval.provable() == Provable::NotGeneric {
            return CellVerdict::Proved;
        }
        for affine in [false, true] {
            let e = if affine {
                self.eval.affine(z, z, Branching::One)
            } else {
                self.eval.enclosure(z, z, false)
            };
            let band = match e {
                Ok(Enclosure::Within { lo, hi, .. }) if lo <= hi => Interval::new(lo, hi),
                Ok(Enclosure::Linear { l, d_lo, d_hi, .. }) if d_lo <= d_hi => {
                    at(&l, d_lo, d_hi, z)
                }
                // At a state, the paths whose constraints hold there.
                Ok(Enclosure::Pieces(p)) => {
                    let holds = |c: &[(Vec<f64>, f64)]| {
                        c.iter().all(|(a, e)| {
                            let s = a.iter().zip(z).fold(Interval::point(0.0), |s, (a, x)| {
                                s + Interval::point(*a) * Interval::point(*x)
                            });
                            s.lo() <= *e
                        })
                    };
                    let mut band: Option<Interval> = None;
                    for q in p
                        .iter()
                        .filter(|q| q.d_lo <= q.d_hi && holds(&q.constraints))
                    {
                        let b = at(&q.l, q.d_lo, q.d_hi, z);
                        band = Some(match band {
                            None => b,
                            Some(x) => Interval::new(x.lo().min(b.lo()), x.hi().max(b.hi())),
                        });
                    }
                    // Every state follows some path: none holding it is a defect.
                    let Some(b) = band else {
                        return CellVerdict::Undecided(format!(
                            "at {}: no decision path of the affine run of `{}` holds this state; \
                             this is a defect of portcheck, please report it",
                            render::state(z),
                            self.eval.function()
                        ));
                    };
                    b
                }
                // No enclosure at this state (anything, ambiguous, unsupported, ...):
                // nothing to compare; the proof meets it on its boxes.
                Ok(_) => continue,
                Err(e) => return CellVerdict::Undecided(format!("at {}: {e}", render::state(z))),
            };
            if !band.may_be_nan() && !(band.lo() <= cmd && cmd <= band.hi()) {
                return CellVerdict::Undecided(self.disagreement(z, cmd, band, affine));
            }
        }
        CellVerdict::Proved
    }

    fn disagreement(&self, z: &[f64], cmd: f64, band: Interval, affine: bool) -> String {
        format!(
            "the {} instantiation of `{}` does not enclose its f64 command {cmd:e} at {} (enclosure \
             {:e}..{:e}): a proof would not be about the f64 controller. The entry point must compute the same \
             for every float type (no code that depends on T beyond the Float trait); otherwise this is a defect of \
             portcheck_float, please report it",
            if affine { "affine" } else { "interval" },
            self.eval.function(),
            render::state(z),
            band.lo(),
            band.hi()
        )
    }

    /// The `f64` command `point` at a state `z` of `S`: `Proved` means
    /// admissible (or within the tolerance) at this state only; with the
    /// command. A violation is confirmed on a fresh replay.
    fn screen(&self, z: &[f64], point: Result<Point, String>) -> (CellVerdict, Option<f64>) {
        let point = match point {
            Ok(p) => p,
            Err(e) => {
                return (
                    CellVerdict::Undecided(format!("at {}: {e}", render::state(z))),
                    None,
                )
            }
        };
        let out = match point {
            Point::Command(cmd) => {
                return match judge(self.model, &self.geo.target, z, cmd, self.opts.tol) {
                    Judgement::Violated { violated, a_t, w } => {
                        (self.confirm(z, cmd, violated, a_t, w), Some(cmd))
                    }
                    _ => (CellVerdict::Proved, Some(cmd)),
                }
            }
            Point::Panic(msg) => self.confirm(
                z,
                f64::NAN,
                Violated::RuntimeError {
                    property: "rust.panic".into(),
                    description: msg,
                },
                0.0,
                0.0,
            ),
        };
        (out, None)
    }

    /// Replay a violation on a fresh driver process: the same answer, or a tool defect.
    fn confirm(&self, z: &[f64], cmd: f64, violated: Violated, a_t: f64, w: f64) -> CellVerdict {
        let again = self.eval.replay(z);
        let same = match (&again, &violated) {
            (Ok(Point::Panic(_)), Violated::RuntimeError { .. }) => true,
            (Ok(Point::Command(c)), _) => c.to_bits() == cmd.to_bits(),
            _ => false,
        };
        if !same {
            return CellVerdict::Undecided(format!(
                "tool defect: the controller's answer at {} did not replay (command {cmd:e}, {}; then {}); \
                 please report this",
                render::state(z),
                render::violated(&violated),
                match &again {
                    Ok(Point::Command(c)) => format!("command {c:e}"),
                    Ok(Point::Panic(m)) => format!("a panic: {m}"),
                    Err(e) => e.clone(),
                }
            ));
        }
        CellVerdict::Unsafe(Box::new(Counterexample {
            state: z.to_vec(),
            a_t,
            w,
            command: cmd,
            violated,
            replayed: true,
        }))
    }

    /// `ambiguous`: splits of ancestors forced by an ambiguous comparison.
    fn prove(&self, band: usize, lo: Vec<f64>, hi: Vec<f64>, ambiguous: u32) -> CellVerdict {
        if self.stop.load(Ordering::Relaxed) {
            return CellVerdict::Stopped;
        }
        let n = self.stats.cells.fetch_add(1, Ordering::Relaxed) + 1;
        if n % 1000 == 0 {
            let settled = *self.stats.settled.lock().expect("not poisoned");
            let whole = *self.stats.volume.lock().expect("not poisoned");
            (self.progress)(&format!(
                "branch and bound: {n} boxes, {:.2} % of the volume settled",
                100.0 * settled / whole
            ));
        }
        let volume = self.volume(&lo, &hi);
        let mut split = false;
        let out = self.prove_box(band, lo, hi, ambiguous, &mut split);
        match out {
            CellVerdict::Proved if !split => {
                *self.stats.settled.lock().expect("not poisoned") += volume
            }
            CellVerdict::Proved | CellVerdict::Stopped => {}
            _ => self.stop.store(true, Ordering::Relaxed),
        }
        out
    }

    /// The box's volume in scaled units.
    fn volume(&self, lo: &[f64], hi: &[f64]) -> f64 {
        lo.iter()
            .zip(hi)
            .zip(&self.scale)
            .map(|((l, h), s)| (h - l) / s)
            .product()
    }

    fn widest(&self, lo: &[f64], hi: &[f64]) -> Option<usize> {
        let (j, w) = self
            .split_dims
            .iter()
            .map(|&j| (j, (hi[j] - lo[j]) / self.scale[j]))
            .max_by(|a, b| a.1.total_cmp(&b.1))?;
        (w > self.opts.min_width).then_some(j)
    }

    /// One box: proved, refuted or undecided on its own, or split into two
    /// (`split` set).
    fn prove_box(
        &self,
        band: usize,
        lo: Vec<f64>,
        hi: Vec<f64>,
        ambiguous: u32,
        split: &mut bool,
    ) -> CellVerdict {
        let Some(Requirement {
            lo: lo_req,
            hi: hi_req,
            target,
            binding,
            bounds,
            points,
        }) = self.geo.requirement(band, &lo, &hi, Maximisers::Vertex)
        else {
            self.stats.empty.fetch_add(1, Ordering::Relaxed);
            return CellVerdict::Proved;
        };
        let Some(target) = target else {
            return self.screen_or_split(
                band,
                (lo, hi),
                points,
                None,
                NO_PIECE.into(),
                ambiguous,
                split,
            );
        };
        let split_dim = self.widest(&lo, &hi);
        self.stats.enclosures.fetch_add(1, Ordering::Relaxed);
        let enumerate = split_dim.is_none() || ambiguous >= AMBIGUOUS_SPLITS;
        let mut child_ambiguous = ambiguous;
        let enclosure = match self.eval.enclosure(&lo, &hi, enumerate) {
            Ok(e) => e,
            Err(e) => {
                return CellVerdict::Undecided(format!(
                    "interval evaluation on {}: {e}",
                    render::state_box(&lo, &hi)
                ))
            }
        };
        let (a_min, a_max) = (self.geo.target.a_min, self.geo.target.a_max);
        // The interval enclosure on the box, to check the f64 screen against.
        let mut within = None;
        let mut why = match enclosure {
            Enclosure::Within { lo: c_lo, hi: c_hi, paths } => {
                within = Some((c_lo, c_hi));
                if paths > 1 {
                    self.stats.enumerated.fetch_add(paths, Ordering::Relaxed);
                }
                // Saturation is monotone; a non-finite command is a violation.
                let (s_lo, s_hi) = (c_lo.clamp(a_min, a_max), c_hi.clamp(a_min, a_max));
                if c_lo.is_finite() && c_hi.is_finite() && s_lo >= lo_req && s_hi <= hi_req {
                    self.stats.proved.fetch_add(1, Ordering::Relaxed);
                    return CellVerdict::Proved;
                }
                format!(
                    "the command enclosure [{c_lo:e}, {c_hi:e}] (saturated [{s_lo:e}, {s_hi:e}]) is not inside the \
                     admissible range [{lo_req:e}, {hi_req:e}]"
                )
            }
            Enclosure::Ambiguous(k) => {
                self.stats.ambiguous.fetch_add(k.max(1), Ordering::Relaxed);
                child_ambiguous += 1;
                "a comparison of the controller is ambiguous on the box".to_string()
            }
            Enclosure::Unsupported(op) => {
                return CellVerdict::Undecided(format!(
                    "the controller uses {op}, which has no sound interval version in portcheck_float::Interval; \
                     the proof cannot run (rewrite it with arithmetic, min/max/abs/sqrt and comparisons)"
                ))
            }
            Enclosure::Panic(m) => format!("the interval evaluation panicked: {m}"),
            Enclosure::NotGeneric => {
                return CellVerdict::Undecided(NO_PROOF_BACKEND.into());
            }
            Enclosure::Linear { .. } | Enclosure::Pieces(_) => {
                return CellVerdict::Undecided(
                    "tool defect: the driver answered an interval request with an affine form".into(),
                )
            }
        };
        if self.opts.affine {
            // Paths kept apart lose nothing to enumeration; their budget
            // grows only where the box is split no further.
            let paths = match (split_dim, self.eval.paths_apart(), enumerate) {
                (None, _, _) | (Some(_), false, true) => Branching::Exhaustive,
                (Some(_), true, _) => Branching::All,
                (Some(_), false, false) => Branching::One,
            };
            match self.affine(band, &lo, &hi, (target, &binding, &bounds), paths) {
                Ok(()) => {
                    self.stats.proved_affine.fetch_add(1, Ordering::Relaxed);
                    return CellVerdict::Proved;
                }
                Err(w) => why = format!("{why}; affine: {w}"),
            }
        }
        self.screen_or_split(band, (lo, hi), points, within, why, child_ambiguous, split)
    }

    /// The end of [`Self::prove_box`] when the box is not proved on its own:
    /// the `f64` screen at states of the box (a counterexample, or an
    /// instantiation outside the enclosure `within`), then the split, or
    /// undecided at the minimum size (`why`).
    #[allow(clippy::too_many_arguments)]
    fn screen_or_split(
        &self,
        band: usize,
        (lo, hi): (Vec<f64>, Vec<f64>),
        points: Vec<Vec<f64>>,
        within: Option<(f64, f64)>,
        why: String,
        child_ambiguous: u32,
        split: &mut bool,
    ) -> CellVerdict {
        let split_dim = self.widest(&lo, &hi);
        // The real f64 instantiation on states of the box.
        let points = self.box_points(&lo, &hi, points);
        for (z, point) in points.iter().zip(self.commands(&points)) {
            // (an LP maximiser may lie a rounding error outside the box)
            let in_box = (0..z.len()).all(|j| lo[j] <= z[j] && z[j] <= hi[j]);
            match self.screen(z, point) {
                (CellVerdict::Proved, Some(cmd)) => match within {
                    Some((c_lo, c_hi))
                        if in_box && c_lo <= c_hi && !(c_lo <= cmd && cmd <= c_hi) =>
                    {
                        let band = Interval::new(c_lo, c_hi);
                        return CellVerdict::Undecided(self.disagreement(z, cmd, band, false));
                    }
                    _ => {}
                },
                (CellVerdict::Proved, None) => {}
                (other, _) => return other,
            }
        }
        let Some(j) = split_dim else {
            return CellVerdict::Undecided(format!(
                "box (band {band}) {} reached the minimum size undecided: {why}",
                render::state_box(&lo, &hi)
            ));
        };
        if self.stats.cells.load(Ordering::Relaxed) >= self.opts.max_cells {
            return CellVerdict::Undecided(format!(
                "more than {} boxes needed; last: {why}",
                self.opts.max_cells
            ));
        }
        self.stats.split.fetch_add(1, Ordering::Relaxed);
        *split = true;
        let mid = lo[j] + (hi[j] - lo[j]) / 2.0;
        let (mut hi_a, mut lo_b) = (hi.clone(), lo.clone());
        hi_a[j] = mid;
        lo_b[j] = mid;
        let (x, y) = rayon::join(
            || self.prove(band, lo, hi_a, child_ambiguous),
            || self.prove(band, lo_b, hi, child_ambiguous),
        );
        x.join(y)
    }

    /// Affine mode (module docs): `Ok` when the box is proved; a run with
    /// several decision paths is proved path by path.
    fn affine(
        &self,
        band: usize,
        lo: &[f64],
        hi: &[f64],
        binding: Binding,
        paths: Branching,
    ) -> Result<(), String> {
        self.stats.affine_calls.fetch_add(1, Ordering::Relaxed);
        let e = self
            .eval
            .affine(lo, hi, paths)
            .map_err(|e| format!("evaluation failed: {e}"))?;
        let pieces = match e {
            Enclosure::Linear { l, d_lo, d_hi, .. } => vec![Piece {
                l,
                d_lo,
                d_hi,
                constraints: vec![],
                lower: vec![],
                upper: vec![],
                clauses: vec![],
            }],
            // Constraints over the coordinates the evaluator reads, as rows of the state.
            Enclosure::Pieces(mut p) => {
                if p.len() > 1 {
                    self.stats.enumerated.fetch_add(p.len(), Ordering::Relaxed);
                }
                for q in p.iter_mut() {
                    let alternatives = q.clauses.iter_mut().flatten();
                    for c in q.constraints.iter_mut().chain(alternatives.flatten()) {
                        c.0.resize(self.model.n, 0.0);
                    }
                }
                p
            }
            Enclosure::Ambiguous(_) => return Err("a comparison is ambiguous".into()),
            Enclosure::Unsupported(op) => return Err(format!("{op} has no sound affine version")),
            Enclosure::Panic(m) => return Err(format!("the affine evaluation panicked: {m}")),
            Enclosure::NotGeneric => return Err(NO_PROOF_BACKEND.into()),
            Enclosure::Within { .. } => {
                return Err(
                    "tool defect: the driver answered an affine request with an interval".into(),
                )
            }
        };
        // Pieces with clauses first: they are the ones judged in parts, and
        // where one fails the box splits, so the LPs that proved the others
        // on it would be spent for nothing (on the explicit MPC, 45 % of all).
        let mut order: Vec<&Piece> = pieces.iter().collect();
        order.sort_by_key(|p| std::cmp::Reverse(p.clauses.len()));
        for p in order {
            self.judged_piece(band, lo, hi, binding, p).or_else(|e| {
                if p.clauses.is_empty() {
                    return Err(e);
                }
                let mut budget = LPS_PER_PIECE;
                self.piece_in_parts(band, lo, hi, binding, p, &mut budget)
                    .map_err(|w| format!("{e}; in parts: {w}"))
            })?;
        }
        Ok(())
    }

    /// A piece judged by its affine band, else by the bounds it carries.
    fn judged_piece(
        &self,
        band: usize,
        lo: &[f64],
        hi: &[f64],
        binding: Binding,
        p: &Piece,
    ) -> Result<(), String> {
        self.affine_piece(band, lo, hi, (binding.0, binding.1), p)
            .or_else(|e| {
                if p.lower.is_empty() && p.upper.is_empty() {
                    return Err(e);
                }
                self.bounded_piece(band, lo, hi, binding, p)
                    .map_err(|b| format!("{e}; bounds: {b}"))
            })
    }

    /// A piece that its constraints alone do not prove, judged in parts:
    /// each of its states satisfies one alternative of each clause, so the
    /// piece holds when, for every alternative of one clause, the piece
    /// with that alternative added (and the other clauses) holds. What a
    /// clause keeps out is taken to be the states that fail the last
    /// constraint of every alternative (for point location: the region it
    /// failed). The part splits on a clause that keeps out a state of the
    /// part (that removes something); without one, clauses that keep out
    /// nothing of the part are dropped (which only weakens what is known)
    /// and it splits on the one left with the fewest alternatives. An
    /// alternative with no state of box ∩ S and the part's constraints (a
    /// rigorous LP) is dropped, and a part that satisfies every clause left
    /// is judged. At most `budget` LPs: where they run out, the box is
    /// split.
    fn piece_in_parts(
        &self,
        band: usize,
        lo: &[f64],
        hi: &[f64],
        binding: Binding,
        p: &Piece,
        budget: &mut usize,
    ) -> Result<(), String> {
        let zero = vec![0.0; self.model.n];
        let spend = |budget: &mut usize| {
            if *budget == 0 {
                return Err(format!("more than {LPS_PER_PIECE} LPs"));
            }
            *budget -= 1;
            Ok(())
        };
        let holds = |c: &[(Vec<f64>, f64)]| {
            self.geo.max_over_cell_with(&zero, lo, hi, c) != f64::NEG_INFINITY
        };
        // A state of the part (the midpoint of two vertices, not
        // rigorous: it only chooses the clause): the clause whose kept-out
        // states contain it removes something from the part.
        let (rows, rhs) = self.geo.cell_rows_with(lo, hi, &p.constraints);
        let vertex =
            |sign: f64| match lp::maximize_box(&vec![sign; self.model.n], &rows, &rhs, lo, hi) {
                lp::Dense::Optimal { x, .. } => Some(x),
                _ => None,
            };
        spend(budget)?;
        spend(budget)?;
        let witness = vertex(1.0).zip(vertex(-1.0)).map(|(a, b)| {
            a.iter()
                .zip(&b)
                .map(|(x, y)| 0.5 * (x + y))
                .collect::<Vec<f64>>()
        });
        let kept_out = |clause: &[Vec<(Vec<f64>, f64)>]| -> Vec<(Vec<f64>, f64)> {
            clause
                .iter()
                .filter_map(|alt| alt.last())
                .map(|(l, e)| (l.iter().map(|x| -x).collect::<Vec<f64>>(), -e))
                .collect()
        };
        let contains = |w: &[f64], cs: &[(Vec<f64>, f64)]| {
            cs.iter()
                .all(|(l, e)| l.iter().zip(w).map(|(a, b)| a * b).sum::<f64>() <= *e)
        };
        let by_witness = witness
            .as_ref()
            .and_then(|w| p.clauses.iter().position(|c| contains(w, &kept_out(c))));
        let mut clauses: Vec<&Vec<Vec<(Vec<f64>, f64)>>> = vec![];
        let k = match by_witness {
            Some(k) => {
                clauses.extend(p.clauses.iter());
                k
            }
            None => {
                for clause in &p.clauses {
                    let mut c = p.constraints.clone();
                    c.extend(kept_out(clause));
                    spend(budget)?;
                    if holds(&c) {
                        clauses.push(clause);
                    }
                }
                // The clause with the fewest alternatives: the fewest parts.
                let Some(k) = (0..clauses.len()).min_by_key(|&k| clauses[k].len()) else {
                    let part = Piece {
                        clauses: vec![],
                        ..p.clone()
                    };
                    return self.judged_piece(band, lo, hi, binding, &part);
                };
                k
            }
        };
        let first = clauses.swap_remove(k);
        let rest = clauses;
        for alt in first.iter() {
            let mut c = p.constraints.clone();
            c.extend(alt.iter().cloned());
            spend(budget)?;
            if !holds(&c) {
                continue;
            }
            let part = Piece {
                constraints: c,
                clauses: rest.iter().map(|c| (*c).clone()).collect(),
                ..p.clone()
            };
            self.piece_in_parts(band, lo, hi, binding, &part, budget)?;
        }
        Ok(())
    }

    /// A piece whose command the evaluator also bounds by other forms
    /// ([`Piece::lower`], [`Piece::upper`]: a filter's maximum over its
    /// lower rows is at least each of them): `Ok` when every binding row
    /// holds by one form on the piece's states of box ∩ S. A row that
    /// limits the command from below (`cmd < 0`) needs a lower form `u >=
    /// l.z + d` with `d` at least its [`Geometry::row_limit`], and the
    /// upper actuator limit admissible for it on the box (its bound of the
    /// requirement): a command beyond `a_max` saturates to `a_max`, any
    /// other saturates to at least itself, so to at least the form. Rows
    /// from above alike with `a_min`. The band of the piece is one form of
    /// each side.
    fn bounded_piece(
        &self,
        band: usize,
        lo: &[f64],
        hi: &[f64],
        (target, binding, bounds): Binding,
        p: &Piece,
    ) -> Result<(), String> {
        let n = self.model.n;
        let full = |l: &[f64], d: f64| {
            let mut v = vec![0.0; n];
            v[..l.len()].copy_from_slice(l);
            (v, d)
        };
        let forms = |own: f64, more: &[(Vec<f64>, f64)]| -> Vec<(Vec<f64>, f64)> {
            std::iter::once(full(&p.l, own))
                .chain(more.iter().map(|(l, d)| full(l, *d)))
                .filter(|(l, d)| d.is_finite() && l.iter().all(|x| x.is_finite()))
                .collect()
        };
        let (lower, upper) = (forms(p.d_lo, &p.lower), forms(p.d_hi, &p.upper));
        let (a_min, a_max) = (self.geo.target.a_min, self.geo.target.a_max);
        let zmax = crate::check::cells::abs_max(lo, hi);
        let mut cell: Option<(Vec<Vec<f64>>, Vec<f64>)> = None;
        let mut u_box: Option<(f64, f64)> = None;
        for (&k, &bound) in binding.iter().zip(bounds) {
            let row = &self.geo.target.rows(target, band)[k];
            let above = row.cmd > 0.0;
            let (forms, far) = if above {
                (&upper, a_min)
            } else {
                (&lower, a_max)
            };
            // The far limit itself must satisfy the row (saturation).
            if (above && bound < far) || (!above && bound > far) {
                return Err(format!(
                    "lifted row {k} admits no command at the actuator limit {far:e} somewhere on the box"
                ));
            }
            // The excess of each form over its limit: box bounds first,
            // then the LP for the closest few.
            let excess = |limit: f64, d: f64| if above { d - limit } else { limit - d };
            let mut tried: Vec<(f64, usize)> = Vec::with_capacity(forms.len());
            let mut held = false;
            for (i, (l, d)) in forms.iter().enumerate() {
                let e = excess(self.geo.row_limit(row, lo, hi, l, &zmax, None), *d);
                if e <= 0.0 {
                    held = true;
                    break;
                }
                tried.push((e, i));
            }
            if held {
                continue;
            }
            tried.sort_by(|a, b| a.0.total_cmp(&b.0));
            let (rows, rhs) =
                cell.get_or_insert_with(|| self.geo.cell_rows_with(lo, hi, &p.constraints));
            let mut least = f64::INFINITY;
            for &(_, i) in tried.iter().take(LP_FORMS_PER_ROW) {
                let (l, d) = &forms[i];
                let e = excess(
                    self.geo.row_limit(row, lo, hi, l, &zmax, Some((rows, rhs))),
                    *d,
                );
                least = least.min(e);
                if e <= 0.0 {
                    held = true;
                    break;
                }
            }
            // Several forms together (a row the code dropped as implied).
            if !held {
                let u_box = *u_box.get_or_insert_with(|| {
                    let (l, _) = full(&p.l, 0.0);
                    let neg: Vec<f64> = l.iter().map(|x| -x).collect();
                    (
                        harness::next_down(p.d_lo - box_max(&neg, lo, hi)),
                        harness::next_up(p.d_hi + box_max(&l, lo, hi)),
                    )
                });
                held = self
                    .geo
                    .row_holds_within(row, lo, hi, (rows, rhs), &lower, &upper, u_box);
            }
            if !held {
                return Err(format!(
                    "lifted row {k} (from {}) holds by none of the {} {} bounds of the command (closest by {least:e}), \
                     nor by all together",
                    if above { "above" } else { "below" },
                    forms.len(),
                    if above { "upper" } else { "lower" },
                ));
            }
        }
        Ok(())
    }

    /// One affine form on the states of box ∩ S that satisfy its
    /// constraints (all of them for [`Enclosure::Linear`]): `Ok` when every
    /// command it stands for is admissible there.
    fn affine_piece(
        &self,
        band: usize,
        lo: &[f64],
        hi: &[f64],
        (target, binding): (usize, &[usize]),
        p: &Piece,
    ) -> Result<(), String> {
        let (d_lo, d_hi, extra) = (p.d_lo, p.d_hi, &p.constraints);
        if !(d_lo.is_finite() && d_hi.is_finite()) || p.l.iter().any(|x| !x.is_finite()) {
            return Err("no finite affine enclosure".into());
        }
        let n = self.model.n;
        let mut l = vec![0.0; n];
        l[..p.l.len()].copy_from_slice(&p.l);
        // Saturation is the identity only if the band is in the actuator range
        // at every state of box ∩ S (rigorous LP bounds on l.z there).
        let neg: Vec<f64> = l.iter().map(|x| -x).collect();
        let (up, down) = (
            self.geo.max_over_cell_with(&l, lo, hi, extra),
            self.geo.max_over_cell_with(&neg, lo, hi, extra),
        );
        if up == f64::NEG_INFINITY || down == f64::NEG_INFINITY {
            return Ok(()); // no state follows this path (proved empty)
        }
        // (Adding an exact 0 needs no rounding: a constant command keeps its value.)
        let c_hi = if up == 0.0 {
            d_hi
        } else {
            harness::next_up(d_hi + up)
        };
        let c_lo = if down == 0.0 {
            d_lo
        } else {
            harness::next_down(d_lo - down)
        };
        let (a_min, a_max) = (self.geo.target.a_min, self.geo.target.a_max);
        // A band wholly at or beyond one limit saturates to that limit itself.
        let (l, d_lo, d_hi) = if c_hi <= a_min {
            (vec![0.0; n], a_min, a_min)
        } else if c_lo >= a_max {
            (vec![0.0; n], a_max, a_max)
        } else if c_lo >= a_min && c_hi <= a_max {
            (l, d_lo, d_hi)
        } else if c_lo <= c_hi {
            // Across a limit: saturation is monotone, so every saturated
            // command lies in the band cut to the actuator range (a
            // constant band, loose only where the form reaches far past it).
            (vec![0.0; n], c_lo.max(a_min), c_hi.min(a_max))
        } else {
            return Err(format!(
                "the band [{c_lo:e}, {c_hi:e}] is not inside the actuator range [{a_min:e}, {a_max:e}]"
            ));
        };
        let (lo_d, hi_d) = self
            .geo
            .affine_range(target, band, lo, hi, &l, binding, extra);
        if d_lo >= lo_d && d_hi <= hi_d {
            Ok(())
        } else {
            Err(format!(
                "command - l.z in [{d_lo:e}, {d_hi:e}], admissible [{lo_d:e}, {hi_d:e}]"
            ))
        }
    }

    /// States of box ∩ S for the `f64` screen: LP maximisers, centre, random.
    fn box_points(&self, lo: &[f64], hi: &[f64], mut points: Vec<Vec<f64>>) -> Vec<Vec<f64>> {
        let centre: Vec<f64> = lo.iter().zip(hi).map(|(l, h)| l + (h - l) / 2.0).collect();
        // LP maximisers may lie a rounding error outside S: pull them toward the centre.
        let mut points: Vec<Vec<f64>> = points
            .drain(..)
            .filter_map(|x| {
                [0.0, 1e-9, 1e-6, 1e-3].iter().find_map(|t| {
                    let z: Vec<f64> = x
                        .iter()
                        .zip(&centre)
                        .map(|(a, c)| a + t * (c - a))
                        .collect();
                    self.geo.in_set(&z).then_some(z)
                })
            })
            .collect();
        if self.geo.in_set(&centre) {
            points.push(centre);
        }
        let seed = lo.iter().fold(0x9e37_79b9_7f4a_7c15u64, |h, x| {
            (h ^ x.to_bits()).wrapping_mul(0x100_0000_01b3)
        });
        let mut rng = Rng::new(seed);
        let mut found = 0;
        for _ in 0..SCREEN_TRIES {
            let z: Vec<f64> = lo
                .iter()
                .zip(hi)
                .map(|(l, h)| l + (h - l) * rng.unit())
                .collect();
            if self.geo.in_set(&z) {
                points.push(z);
                found += 1;
                if found == SCREEN_POINTS {
                    break;
                }
            }
        }
        points
    }
}

/// `l.z + [d_lo, d_hi]` at the state `z`, outward rounded.
fn at(l: &[f64], d_lo: f64, d_hi: f64, z: &[f64]) -> Interval {
    let mut s = Interval::new(d_lo, d_hi);
    for (a, x) in l.iter().zip(z) {
        s = s + Interval::point(*a) * Interval::point(*x);
    }
    s
}
