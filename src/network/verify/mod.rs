//! The dedicated verifier for ReLU network controllers (step 3 of the
//! three-step check).
//!
//! Claim proved or refuted: for every `z` in `S` and every admissible
//! `(a_T, w)`, `z+` is in `S` when the command is `sat(N(x(z)))`
//! (DESIGN.md section 1). On each lead-speed band this is exactly
//! `coef.z + cmd * sat(N) <= rhs` for the lifted rows of [`Admissible`].
//!
//! A ReLU network is piecewise affine, so the check is exact: the activation
//! regions that meet `S` ∩ band are enumerated depth first, neuron by
//! neuron (interval bounds and witness points first, LPs only when they do
//! not decide), each region is split by the saturation (`N <= a_min`,
//! between, `N >= a_max`), and each affine piece is checked against each
//! lifted row that involves the command with one LP (maximum of the row's
//! excess). Every pruning and every SAFE decision rests on a rigorous bound
//! ([`lp::upper_bound`]): dual vector plus a certified bounding box.
//!
//! Tolerances, stated: a row counts as kept when its excess is at most
//! `opts.tol` (row units of the safe-set file), for every command within
//! `opts.command_error` of `sat(N)` (the deployment code's rounding). Activation constraints are
//! relaxed by `1e-9` relative (the regions overlap in slivers, they never
//! leave a gap); the affine pieces are composed in f64, whose rounding
//! (relative ~1e-13 for the sizes here) is far below `tol`. `S` must lie in
//! the ODD's lead-speed range (the bands cover exactly that); a bound up to
//! 1e-9 relative beyond it is accepted as rounding of the set's own row.

mod explore;

use crate::config::model::{Model, VT};
use crate::controller::Params;
use crate::geometry::admissible::Admissible;
use crate::geometry::lp::{self, Solution};
use crate::network::{Activation, InputMap, Network};
use crate::safeset::SafeSet;
use explore::{confirm, explore};
use portcheck_results::verdict::{Counterexample, Verdict};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The native deployment code as a function of the state: the command it
/// computes, for replaying a counterexample.
pub type NativeCommand = Arc<dyn Fn(&[f64]) -> Result<f64, String> + Send + Sync>;

#[derive(Clone)]
pub struct NetVerifyOptions {
    /// Largest excess of a lifted row that still counts as kept (row units).
    pub tol: f64,
    /// Largest |deployed command - N| (m/s^2): the deployment code's rounding
    /// ([`crate::network::rounding`]). Every row must then hold within `tol`
    /// for every command that close to `sat(N)`: its excess for `sat(N)` is
    /// checked against `tol - |cmd coefficient| * command_error`.
    pub command_error: f64,
    /// Give up (INCONCLUSIVE) after this long.
    pub timeout: Duration,
    /// Give up (INCONCLUSIVE) after this many activation regions.
    pub max_regions: usize,
    /// Native deployment code, to replay a counterexample.
    pub replay: Option<NativeCommand>,
    /// Keep enumerating after the first counterexample (benchmarks: the
    /// time of a full enumeration); the verdict is the same.
    pub exhaustive: bool,
}

impl Default for NetVerifyOptions {
    fn default() -> Self {
        NetVerifyOptions {
            tol: 1e-6,
            command_error: 0.0,
            timeout: Duration::from_secs(600),
            max_regions: 2_000_000,
            replay: None,
            exhaustive: false,
        }
    }
}

impl std::fmt::Debug for NetVerifyOptions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NetVerifyOptions")
            .field("tol", &self.tol)
            .field("command_error", &self.command_error)
            .field("timeout", &self.timeout)
            .field("max_regions", &self.max_regions)
            .field("replay", &self.replay.is_some())
            .finish()
    }
}

/// What the search did.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct NetVerifyStats {
    pub bands: usize,
    /// Activation regions reached (leaves of the search).
    pub regions: usize,
    /// Affine pieces (region x saturation case) checked.
    pub pieces: usize,
    pub lps: usize,
    /// LPs the dense simplex (`lp::maximize_box`) did not settle, solved by clarabel.
    pub fallback_lps: usize,
    pub seconds: f64,
}

#[derive(Debug, Clone)]
pub struct NetVerifyResult {
    pub verdict: Verdict,
    pub stats: NetVerifyStats,
    /// For an UNSAFE verdict: the violated lifted row's band.
    pub band: Option<usize>,
}

/// Affine function of the state: `c.z + d`.
#[derive(Debug, Clone)]
struct Aff {
    c: Vec<f64>,
    d: f64,
}

impl Aff {
    fn zero(n: usize) -> Aff {
        Aff {
            c: vec![0.0; n],
            d: 0.0,
        }
    }
    fn at(&self, z: &[f64]) -> f64 {
        self.d + self.c.iter().zip(z).map(|(a, b)| a * b).sum::<f64>()
    }
    /// Rigorous-enough interval over a box (f64 guard on the magnitude).
    fn range(&self, lo: &[f64], hi: &[f64]) -> (f64, f64) {
        let (mut a, mut b, mut mag) = (self.d, self.d, self.d.abs());
        for ((c, l), h) in self.c.iter().zip(lo).zip(hi) {
            let (p, q) = (c * l, c * h);
            a += p.min(q);
            b += p.max(q);
            mag += p.abs().max(q.abs());
        }
        let g = (self.c.len() + 4) as f64 * f64::EPSILON * mag;
        (a - g, b + g)
    }
    /// Slack of the activation split: relative 1e-9 of the magnitude on the box.
    fn delta(&self, lo: &[f64], hi: &[f64]) -> f64 {
        let mag: f64 = self.d.abs()
            + self
                .c
                .iter()
                .zip(lo.iter().zip(hi))
                .map(|(c, (l, h))| (c * l).abs().max((c * h).abs()))
                .sum::<f64>();
        1e-9 * (1.0 + mag)
    }
}

/// `rows z <= rhs` of one search node: the band's polytope plus the split constraints.
#[derive(Debug, Clone)]
pub(crate) struct Poly {
    pub(crate) rows: Vec<Vec<f64>>,
    pub(crate) rhs: Vec<f64>,
    /// How much each row is relaxed (`rhs - relax` is the exact split).
    relax: Vec<f64>,
}

impl Poly {
    pub(crate) fn new(rows: Vec<Vec<f64>>, rhs: Vec<f64>) -> Poly {
        let relax = vec![0.0; rhs.len()];
        Poly { rows, rhs, relax }
    }
    /// Add `c.z <= r + slack` (`slack` recorded as relaxation).
    pub(crate) fn with(&self, c: &[f64], r: f64, slack: f64) -> Poly {
        let mut p = self.clone();
        p.rows.push(c.to_vec());
        p.rhs.push(r + slack);
        p.relax.push(slack);
        p
    }
    /// The same polytope without the relaxation of the splits.
    fn exact(&self) -> Poly {
        Poly {
            rows: self.rows.clone(),
            rhs: self
                .rhs
                .iter()
                .zip(&self.relax)
                .map(|(r, s)| r - s)
                .collect(),
            relax: vec![0.0; self.rhs.len()],
        }
    }
    fn max_violation(&self, z: &[f64]) -> f64 {
        self.rows
            .iter()
            .zip(&self.rhs)
            .map(|(row, r)| row.iter().zip(z).map(|(a, b)| a * b).sum::<f64>() - r)
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

enum Max {
    /// Certified: the polytope is empty.
    Empty,
    /// `ub` is a rigorous upper bound on the maximum; `value, x` the LP's optimum.
    Bound { ub: f64, value: f64, x: Vec<f64> },
    /// The solver failed and no bound could be certified.
    Failed(String),
}

struct Band<'a> {
    index: usize,
    poly: Poly,
    lo: Vec<f64>,
    hi: Vec<f64>,
    /// Lifted rows (indices into `rows`) that the command a_min / a_max /
    /// some command in between can violate somewhere on the band.
    at_min: Vec<usize>,
    at_max: Vec<usize>,
    either: Vec<usize>,
    rows: &'a [crate::geometry::admissible::LiftedRow],
    interior: Vec<f64>,
}

struct Shared<'a> {
    net: &'a Network,
    /// First layer's input as affine functions of z.
    input: Vec<Aff>,
    map: &'a InputMap,
    params: &'a Params,
    model: &'a Model,
    set: &'a SafeSet,
    adm: &'a Admissible,
    opts: &'a NetVerifyOptions,
    n: usize,
    deadline: Instant,
    stop: AtomicBool,
    /// A counterexample was recorded (in exhaustive mode the search goes on).
    cex_found: AtomicBool,
    regions: AtomicUsize,
    pieces: AtomicUsize,
    lps: AtomicUsize,
    /// LPs the simplex could not settle (clarabel fallback).
    slow_lps: AtomicUsize,
    found: Mutex<Option<(Counterexample, usize)>>,
    inconclusive: Mutex<Option<String>>,
}

impl Shared<'_> {
    fn give_up(&self, reason: String) {
        let mut g = self.inconclusive.lock().unwrap();
        if g.is_none() {
            *g = Some(reason);
        }
        self.stop.store(true, Ordering::Relaxed);
    }

    fn halted(&self) -> bool {
        if self.stop.load(Ordering::Relaxed) {
            return true;
        }
        if Instant::now() > self.deadline {
            self.give_up(format!(
                "the network verifier timed out after {}",
                portcheck_results::render::duration(self.opts.timeout)
            ));
            return true;
        }
        false
    }

    /// Rigorous maximum of `f` over `p` (contained in the box `lo..hi`).
    fn maximize(&self, f: &Aff, p: &Poly, lo: &[f64], hi: &[f64]) -> Max {
        self.lps.fetch_add(1, Ordering::Relaxed);
        match lp::maximize_box(&f.c, &p.rows, &p.rhs, lo, hi) {
            lp::Dense::Optimal { x, value, dual } => {
                let ub = lp::upper_bound(&f.c, &p.rows, &p.rhs, &dual, lo, hi);
                return Max::Bound {
                    ub: ub + f.d + 4.0 * f64::EPSILON * f.d.abs(),
                    value: value + f.d,
                    x,
                };
            }
            lp::Dense::Infeasible { ray } => {
                // Farkas: for every x in the box, ray'(rows x) > ray' rhs.
                let zero = vec![0.0; f.c.len()];
                if lp::upper_bound(&zero, &p.rows, &p.rhs, &ray, lo, hi) < 0.0 {
                    return Max::Empty;
                }
            }
            lp::Dense::Stalled => {}
        }
        self.slow_lps.fetch_add(1, Ordering::Relaxed);
        match lp::maximize(&f.c, &p.rows, &p.rhs) {
            Solution::Optimal { x, value, dual } => {
                let ub = lp::upper_bound(&f.c, &p.rows, &p.rhs, &dual, lo, hi);
                let ub = ub + f.d + 4.0 * f64::EPSILON * f.d.abs();
                Max::Bound {
                    ub,
                    value: value + f.d,
                    x,
                }
            }
            Solution::Infeasible => {
                if self.certify_empty(p, lo, hi) {
                    Max::Empty
                } else {
                    Max::Failed(
                        "the LP solver reported an empty region that could not be certified".into(),
                    )
                }
            }
            Solution::Unbounded => Max::Failed(
                "an LP over the safe set was unbounded (the set is not bounded?)".into(),
            ),
            Solution::Failed(m) => Max::Failed(m),
        }
    }

    /// Prove `p` empty: min over (z, s) of s with `rows z - s <= rhs`, z in the box, s in [-1, BIG];
    /// a rigorous bound `max(-s) < 0` means no z satisfies every row.
    fn certify_empty(&self, p: &Poly, lo: &[f64], hi: &[f64]) -> bool {
        self.lps.fetch_add(1, Ordering::Relaxed);
        let n = self.n;
        let big = 1e9;
        let mut rows: Vec<Vec<f64>> = p
            .rows
            .iter()
            .map(|r| {
                let mut r = r.clone();
                r.push(-1.0);
                r
            })
            .collect();
        let mut rhs = p.rhs.clone();
        for j in 0..n {
            let mut r = vec![0.0; n + 1];
            r[j] = 1.0;
            rows.push(r.clone());
            rhs.push(hi[j]);
            r[j] = -1.0;
            rows.push(r);
            rhs.push(-lo[j]);
        }
        let mut r = vec![0.0; n + 1];
        r[n] = -1.0;
        rows.push(r.clone());
        rhs.push(1.0);
        r[n] = 1.0;
        rows.push(r);
        rhs.push(big);
        let mut c = vec![0.0; n + 1];
        c[n] = -1.0;
        let mut blo = lo.to_vec();
        blo.push(-1.0);
        let mut bhi = hi.to_vec();
        bhi.push(big);
        match lp::maximize(&c, &rows, &rhs) {
            Solution::Optimal { dual, .. } => {
                lp::upper_bound(&c, &rows, &rhs, &dual, &blo, &bhi) < 0.0
            }
            _ => false,
        }
    }
}

/// Prove or refute the closed-loop containment for `net` on `set`.
///
/// `map` takes the physical state to the network inputs (usually
/// `net.input_map()`); `params` fixes `v_d` and `t_hd` in it.
pub fn verify(
    net: &Network,
    map: &InputMap,
    params: &Params,
    model: &Model,
    set: &SafeSet,
    opts: &NetVerifyOptions,
) -> NetVerifyResult {
    let start = Instant::now();
    let n = model.n;
    let mut stats = NetVerifyStats::default();
    let done = |verdict: Verdict, mut stats: NetVerifyStats, band| {
        stats.seconds = start.elapsed().as_secs_f64();
        NetVerifyResult {
            verdict,
            stats,
            band,
        }
    };
    if set.dim() != n {
        return done(
            Verdict::Inconclusive {
                reason: format!(
                    "the safe set has {} coordinates but the model of {} has {n}",
                    set.dim(),
                    model.vhc.name
                ),
            },
            stats,
            None,
        );
    }
    if map.0.len() != net.inputs.len()
        || net.layers.first().is_none_or(|l| l.inputs() != map.0.len())
    {
        return done(
            Verdict::Inconclusive {
                reason: "the input map does not match the network's inputs".into(),
            },
            stats,
            None,
        );
    }
    if map.reads_a1() && n < 4 {
        return done(
            Verdict::Inconclusive {
                reason: format!(
                    "the network reads the previous command a_1, but {} has no delay (no a_1 in its state); ship it only to VHCs with a delay",
                    model.vhc.name
                ),
            },
            stats,
            None,
        );
    }
    let (p, q) = map.resolve(params);
    let input: Vec<Aff> = p
        .iter()
        .zip(&q)
        .map(|(row, c)| {
            let mut a = Aff::zero(n);
            a.c[..3].copy_from_slice(&row[..3]);
            if n > 3 {
                a.c[3] = row[3];
            }
            a.d = *c;
            a
        })
        .collect();
    let adm = Admissible::new(model, &set.a, &set.b);
    // The excess is affine in the command with slope `cmd` and sat is
    // 1-Lipschitz: a command within `command_error` of sat(N) adds at most
    // |cmd| * command_error to a row's excess.
    let slope = adm
        .bands
        .iter()
        .flat_map(|b| b.rows.iter().map(|r| r.cmd.abs()))
        .fold(0.0f64, f64::max);
    let absorbed = opts.command_error * slope * (1.0 + 1e-12);
    if !(absorbed == 0.0 || absorbed < opts.tol) {
        return done(
            Verdict::Inconclusive {
                reason: format!(
                    "the deployment code's rounding bound {:e} m/s^2 moves a row by up to {absorbed:e}, not below tol = {:e}",
                    opts.command_error, opts.tol
                ),
            },
            stats,
            None,
        );
    }
    let opts = &NetVerifyOptions {
        tol: opts.tol - absorbed,
        ..opts.clone()
    };
    let shared = Shared {
        net,
        input,
        map,
        params,
        model,
        set,
        adm: &adm,
        opts,
        n,
        deadline: start + opts.timeout,
        stop: AtomicBool::new(false),
        cex_found: AtomicBool::new(false),
        regions: AtomicUsize::new(0),
        pieces: AtomicUsize::new(0),
        lps: AtomicUsize::new(0),
        slow_lps: AtomicUsize::new(0),
        found: Mutex::new(None),
        inconclusive: Mutex::new(None),
    };
    // The bands cover [v_Tmin, v_Tmax] only: S must not reach beyond it.
    {
        let all = Poly::new(set.a.clone(), set.b.clone());
        let v = &model.vhc;
        let ok = match certified_box(&shared, &all) {
            Ok(Some((lo, hi))) => {
                hi[VT] <= v.v_t_max + 1e-9 * (1.0 + v.v_t_max.abs())
                    && lo[VT] >= v.v_t_min - 1e-9 * (1.0 + v.v_t_min.abs())
            }
            Ok(None) => true,
            Err(_) => false,
        };
        if !ok {
            shared.give_up(format!(
                "the safe set reaches lead speeds outside [v_Tmin, v_Tmax] = [{}, {}] of {}: it is not inside the ODD",
                v.v_t_min, v.v_t_max, v.name
            ));
        }
    }
    for b in 0..adm.bands.len() {
        if shared.halted() {
            break;
        }
        stats.bands += 1;
        match prepare_band(&shared, b) {
            Ok(Some(band)) => {
                let root = Node {
                    poly: band.poly.clone(),
                    layer: 0,
                    neuron: 0,
                    pre: layer_pre(net, 0, &shared.input),
                    post: Vec::new(),
                    witnesses: vec![band.interior.clone()],
                };
                explore(&shared, &band, root);
            }
            Ok(None) => {}
            Err(reason) => shared.give_up(reason),
        }
    }
    stats.regions = shared.regions.load(Ordering::Relaxed);
    stats.pieces = shared.pieces.load(Ordering::Relaxed);
    stats.lps = shared.lps.load(Ordering::Relaxed);
    stats.fallback_lps = shared.slow_lps.load(Ordering::Relaxed);
    if let Some((cex, band)) = shared.found.lock().unwrap().take() {
        return done(
            Verdict::Unsafe {
                counterexample: Box::new(cex),
            },
            stats,
            Some(band),
        );
    }
    if let Some(reason) = shared.inconclusive.lock().unwrap().take() {
        return done(Verdict::Inconclusive { reason }, stats, None);
    }
    done(Verdict::Safe, stats, None)
}

/// Pre-activations of layer `l` given its inputs as affine functions.
fn layer_pre(net: &Network, l: usize, input: &[Aff]) -> Vec<Aff> {
    let layer = &net.layers[l];
    let n = input.first().map_or(0, |a| a.c.len());
    layer
        .weights
        .iter()
        .zip(&layer.bias)
        .map(|(row, b)| {
            let mut a = Aff {
                c: vec![0.0; n],
                d: *b,
            };
            for (w, x) in row.iter().zip(input) {
                if *w != 0.0 {
                    a.d += w * x.d;
                    for (ac, xc) in a.c.iter_mut().zip(&x.c) {
                        *ac += w * xc;
                    }
                }
            }
            a
        })
        .collect()
}

/// The band's polytope, its certified box, the rows a command can violate.
fn prepare_band<'a>(sh: &Shared<'a>, b: usize) -> Result<Option<Band<'a>>, String> {
    let n = sh.n;
    let br = &sh.adm.bands[b];
    let mut poly = Poly::new(sh.set.a.clone(), sh.set.b.clone());
    let mut e = vec![0.0; n];
    e[VT] = 1.0;
    poly = poly.with(&e, br.band.v_t_hi, 0.0);
    e[VT] = -1.0;
    poly = poly.with(&e, -br.band.v_t_lo, 0.0);
    let (lo, hi) = match certified_box(sh, &poly) {
        Ok(Some(b)) => b,
        Ok(None) => return Ok(None),
        Err(m) => return Err(format!("bounding box of band {b}: {m}")),
    };
    // Rows each saturated end can violate (the excess is affine in the
    // command, so a row the two ends keep is kept by every command), and
    // rows no command affects. This does not rely on S being invariant.
    let mut at_min = Vec::new();
    let mut at_max = Vec::new();
    for (k, row) in br.rows.iter().enumerate() {
        let ends: &[f64] = if row.cmd == 0.0 {
            &[0.0]
        } else {
            &[sh.adm.a_min, sh.adm.a_max]
        };
        for &a in ends {
            let f = Aff {
                c: row.z.clone(),
                d: row.cmd * a - row.rhs,
            };
            match sh.maximize(&f, &poly, &lo, &hi) {
                Max::Empty => return Ok(None),
                Max::Bound { ub, .. } if ub <= sh.opts.tol => {}
                Max::Bound { value, x, .. } => {
                    if row.cmd != 0.0 {
                        if a == sh.adm.a_min {
                            at_min.push(k)
                        } else {
                            at_max.push(k)
                        }
                    } else if value > sh.opts.tol {
                        // No command can keep this row: the set is not invariant here.
                        if !confirm(sh, b, &poly, &x, &interior_guess(&lo, &hi)) {
                            sh.give_up(format!("row {} of the safe set cannot be kept by any command on band {b}, and the state found does not replay", row.row));
                        }
                        if !sh.opts.exhaustive {
                            return Ok(None);
                        }
                    } else {
                        sh.give_up(format!("state-only row {} on band {b}: LP value {value:.3e} is below tol but its rigorous bound is not", row.row));
                    }
                }
                Max::Failed(m) => return Err(format!("band {b}, row {}: {m}", row.row)),
            }
        }
    }
    let mut either: Vec<usize> = at_min.iter().chain(&at_max).copied().collect();
    either.sort_unstable();
    either.dedup();
    // A point well inside (Chebyshev-like: maximise the least slack).
    let interior = chebyshev(&poly).unwrap_or_else(|| interior_guess(&lo, &hi));
    Ok(Some(Band {
        index: b,
        poly,
        lo,
        hi,
        at_min,
        at_max,
        either,
        rows: &br.rows,
        interior,
    }))
}

/// A box that provably contains `poly`: LP bounds within a BIG box (valid
/// because they stay below BIG: by convexity the polytope cannot leave the
/// found box without crossing the region in between), then tightened once
/// with that box. `None`: certified empty.
fn certified_box(sh: &Shared, poly: &Poly) -> Result<Option<(Vec<f64>, Vec<f64>)>, String> {
    const BIG: f64 = 1e7;
    let n = sh.n;
    let (mut lo, mut hi) = (vec![-BIG; n], vec![BIG; n]);
    for pass in 0..2 {
        let (blo, bhi) = (lo.clone(), hi.clone());
        for j in 0..n {
            for sign in [1.0, -1.0] {
                let mut f = Aff::zero(n);
                f.c[j] = sign;
                match sh.maximize(&f, poly, &blo, &bhi) {
                    Max::Empty => return Ok(None),
                    Max::Bound { ub, .. } if pass == 1 || ub < BIG / 10.0 => {
                        if sign > 0.0 {
                            hi[j] = hi[j].min(ub)
                        } else {
                            lo[j] = lo[j].max(-ub)
                        }
                    }
                    Max::Bound { ub, .. } => {
                        return Err(format!(
                            "the safe set is not bounded in coordinate {j} (bound {ub})"
                        ))
                    }
                    Max::Failed(m) => return Err(m),
                }
            }
        }
        if (0..n).any(|j| lo[j] > hi[j]) {
            return Ok(None);
        }
    }
    Ok(Some((lo, hi)))
}

fn interior_guess(lo: &[f64], hi: &[f64]) -> Vec<f64> {
    lo.iter().zip(hi).map(|(a, b)| 0.5 * (a + b)).collect()
}

/// Centre of the largest ball in `p` (rows normalised), if the LP solves.
pub(crate) fn chebyshev(p: &Poly) -> Option<Vec<f64>> {
    let n = p.rows.first()?.len();
    let rows: Vec<Vec<f64>> = p
        .rows
        .iter()
        .map(|r| {
            let norm = r.iter().map(|x| x * x).sum::<f64>().sqrt();
            let mut r = r.clone();
            r.push(norm);
            r
        })
        .collect();
    let mut c = vec![0.0; n + 1];
    c[n] = 1.0;
    match lp::maximize(&c, &rows, &p.rhs) {
        Solution::Optimal { x, .. } if x[n] > 0.0 => Some(x[..n].to_vec()),
        _ => None,
    }
}

struct Node {
    poly: Poly,
    layer: usize,
    neuron: usize,
    /// Pre-activations of the current layer (affine on this node).
    pre: Vec<Aff>,
    /// Outputs of the decided neurons of the current layer.
    post: Vec<Aff>,
    /// Points (approximately) in the node's polytope.
    witnesses: Vec<Vec<f64>>,
}
