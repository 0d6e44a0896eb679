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
//! `opts.tol` (row units of the safe-set file). Activation constraints are
//! relaxed by `1e-9` relative (the regions overlap in slivers, they never
//! leave a gap); the affine pieces are composed in f64, whose rounding
//! (relative ~1e-13 for the sizes here) is far below `tol`. `S` must lie in
//! the ODD's lead-speed range (the bands cover exactly that); a bound up to
//! 1e-9 relative beyond it is accepted as rounding of the set's own row.

use crate::config::model::{Model, VT};
use crate::controller::Params;
use crate::geometry::admissible::Admissible;
use crate::geometry::lp::{self, Outcome};
use crate::network::{Activation, InputMap, Network};
use crate::safeset::SafeSet;
use portcheck_results::verdict::{Counterexample, Verdict, Violated};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The native deployment code as a function of the state (replay).
pub type Replay = Arc<dyn Fn(&[f64]) -> Result<f64, String> + Send + Sync>;

#[derive(Clone)]
pub struct NetVerifyOptions {
    /// Largest excess of a lifted row that still counts as kept (row units).
    pub tol: f64,
    /// Give up (INCONCLUSIVE) after this long.
    pub timeout: Duration,
    /// Give up (INCONCLUSIVE) after this many activation regions.
    pub max_regions: usize,
    /// Native deployment code, to replay a counterexample.
    pub replay: Option<Replay>,
    /// Keep enumerating after the first counterexample (benchmarks: the
    /// time of a full enumeration); the verdict is the same.
    pub exhaustive: bool,
}

impl Default for NetVerifyOptions {
    fn default() -> Self {
        NetVerifyOptions {
            tol: 1e-6,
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
struct Poly {
    rows: Vec<Vec<f64>>,
    rhs: Vec<f64>,
    /// How much each row is relaxed (`rhs - relax` is the exact split).
    relax: Vec<f64>,
}

impl Poly {
    fn new(rows: Vec<Vec<f64>>, rhs: Vec<f64>) -> Poly {
        let relax = vec![0.0; rhs.len()];
        Poly { rows, rhs, relax }
    }
    /// Add `c.z <= r + slack` (`slack` recorded as relaxation).
    fn with(&self, c: &[f64], r: f64, slack: f64) -> Poly {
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
                "the network verifier timed out after {:?}",
                self.opts.timeout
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
            Outcome::Optimal { x, value, dual } => {
                let ub = lp::upper_bound(&f.c, &p.rows, &p.rhs, &dual, lo, hi);
                let ub = ub + f.d + 4.0 * f64::EPSILON * f.d.abs();
                Max::Bound {
                    ub,
                    value: value + f.d,
                    x,
                }
            }
            Outcome::Infeasible => {
                if self.certify_empty(p, lo, hi) {
                    Max::Empty
                } else {
                    Max::Failed(
                        "the LP solver reported an empty region that could not be certified".into(),
                    )
                }
            }
            Outcome::Unbounded => Max::Failed(
                "an LP over the safe set was unbounded (the set is not bounded?)".into(),
            ),
            Outcome::Failed(m) => Max::Failed(m),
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
            Outcome::Optimal { dual, .. } => {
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
    let (p, q) = map.resolve(params);
    let input: Vec<Aff> = p
        .iter()
        .zip(&q)
        .map(|(row, c)| {
            let mut a = Aff::zero(n);
            a.c[..3].copy_from_slice(row);
            a.d = *c;
            a
        })
        .collect();
    let adm = Admissible::new(model, &set.a, &set.b);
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
fn chebyshev(p: &Poly) -> Option<Vec<f64>> {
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
        Outcome::Optimal { x, .. } if x[n] > 0.0 => Some(x[..n].to_vec()),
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

fn explore(sh: &Shared, band: &Band, mut node: Node) {
    let last = sh.net.layers.len() - 1;
    loop {
        if sh.halted() {
            return;
        }
        if node.layer == last {
            leaf(sh, band, &node.poly, &node.pre[0], &node.witnesses);
            return;
        }
        if node.neuron == node.pre.len() {
            let post = std::mem::take(&mut node.post);
            node.layer += 1;
            node.neuron = 0;
            node.pre = layer_pre(sh.net, node.layer, &post);
            continue;
        }
        if sh.net.layers[node.layer].activation == Activation::Identity {
            // A hidden affine layer: no split, pass it on.
            node.post = std::mem::take(&mut node.pre);
            node.neuron = node.post.len();
            node.pre = node.post.clone();
            continue;
        }
        let y = node.pre[node.neuron].clone();
        let (ylo, yhi) = y.range(&band.lo, &band.hi);
        let delta = y.delta(&band.lo, &band.hi);
        let mut phase = if yhi <= 0.0 {
            Some(false)
        } else if ylo >= 0.0 {
            Some(true)
        } else {
            None
        };
        if phase.is_none() {
            let pos = node.witnesses.iter().any(|w| y.at(w) > delta);
            let neg = node.witnesses.iter().any(|w| y.at(w) < -delta);
            if !(pos && neg) {
                // Try to prove the sign that no witness contradicts.
                let tries: &[bool] = if pos {
                    &[true]
                } else if neg {
                    &[false]
                } else {
                    &[false, true]
                };
                for &active in tries {
                    let f = if active {
                        Aff {
                            c: y.c.iter().map(|x| -x).collect(),
                            d: -y.d,
                        }
                    } else {
                        y.clone()
                    };
                    match sh.maximize(&f, &node.poly, &band.lo, &band.hi) {
                        Max::Empty => return,
                        Max::Bound { ub, x, .. } => {
                            if ub <= 0.0 {
                                phase = Some(active);
                                break;
                            }
                            node.witnesses.push(x);
                        }
                        Max::Failed(m) => {
                            sh.give_up(format!("band {}: {m}", band.index));
                            return;
                        }
                    }
                }
            }
        }
        match phase {
            Some(active) => {
                node.post.push(if active { y } else { Aff::zero(sh.n) });
                node.neuron += 1;
            }
            None => {
                let neg_y = Aff {
                    c: y.c.iter().map(|x| -x).collect(),
                    d: -y.d,
                };
                // active: y >= -delta; inactive: y <= delta (overlap, never a gap)
                let a_poly = node.poly.with(&neg_y.c, y.d, delta);
                let i_poly = node.poly.with(&y.c, -y.d, delta);
                let (wa, wi): (Vec<_>, Vec<_>) =
                    node.witnesses.iter().cloned().partition(|w| y.at(w) >= 0.0);
                let mut a_post = node.post.clone();
                a_post.push(y);
                let mut i_post = std::mem::take(&mut node.post);
                i_post.push(Aff::zero(sh.n));
                let a = Node {
                    poly: a_poly,
                    layer: node.layer,
                    neuron: node.neuron + 1,
                    pre: node.pre.clone(),
                    post: a_post,
                    witnesses: wa,
                };
                let i = Node {
                    poly: i_poly,
                    layer: node.layer,
                    neuron: node.neuron + 1,
                    pre: std::mem::take(&mut node.pre),
                    post: i_post,
                    witnesses: wi,
                };
                rayon::join(|| explore(sh, band, a), || explore(sh, band, i));
                return;
            }
        }
    }
}

/// One activation region with output `out` (affine): check every saturation piece.
fn leaf(sh: &Shared, band: &Band, poly: &Poly, out: &Aff, witnesses: &[Vec<f64>]) {
    let k = sh.regions.fetch_add(1, Ordering::Relaxed) + 1;
    if k > sh.opts.max_regions {
        sh.give_up(format!(
            "more than {} activation regions: raise max_regions",
            sh.opts.max_regions
        ));
        return;
    }
    let (a_min, a_max) = (sh.adm.a_min, sh.adm.a_max);
    let (mut nlo, mut nhi) = out.range(&band.lo, &band.hi);
    let delta = out.delta(&band.lo, &band.hi);
    // Tighten the output range with LPs when it decides which pieces exist.
    if nlo < a_min - delta || nhi > a_max + delta {
        if nhi > a_min - delta {
            let neg = Aff {
                c: out.c.iter().map(|x| -x).collect(),
                d: -out.d,
            };
            match sh.maximize(&neg, poly, &band.lo, &band.hi) {
                Max::Empty => return,
                Max::Bound { ub, .. } => nlo = nlo.max(-ub),
                Max::Failed(m) => return sh.give_up(format!("band {}: {m}", band.index)),
            }
        }
        if nlo < a_max + delta {
            match sh.maximize(out, poly, &band.lo, &band.hi) {
                Max::Empty => return,
                Max::Bound { ub, .. } => nhi = nhi.min(ub),
                Max::Failed(m) => return sh.give_up(format!("band {}: {m}", band.index)),
            }
        }
    }
    let _ = witnesses;
    // (command: None = the network's output, Some(a) = saturated; extra constraint)
    let mut pieces: Vec<(Option<f64>, Poly)> = Vec::new();
    if nlo <= a_min + delta {
        let p = if nhi <= a_min {
            poly.clone()
        } else {
            poly.with(&out.c, a_min - out.d, delta)
        };
        pieces.push((Some(a_min), p));
    }
    if nhi >= a_max - delta {
        let neg: Vec<f64> = out.c.iter().map(|x| -x).collect();
        let p = if nlo >= a_max {
            poly.clone()
        } else {
            poly.with(&neg, out.d - a_max, delta)
        };
        pieces.push((Some(a_max), p));
    }
    if nhi >= a_min - delta && nlo <= a_max + delta {
        let neg: Vec<f64> = out.c.iter().map(|x| -x).collect();
        let mut p = poly.clone();
        if nlo < a_min {
            p = p.with(&neg, out.d - a_min, delta);
        }
        if nhi > a_max {
            p = p.with(&out.c, a_max - out.d, delta);
        }
        pieces.push((None, p));
    }
    for (cmd, p) in pieces {
        sh.pieces.fetch_add(1, Ordering::Relaxed);
        let rows: Vec<usize> = match cmd {
            Some(a) if a == a_min => band.at_min.clone(),
            Some(_) => band.at_max.clone(),
            None => band.either.clone(),
        };
        let make = |k: usize| {
            let row = &band.rows[k];
            match cmd {
                Some(a) => Aff {
                    c: row.z.clone(),
                    d: row.cmd * a - row.rhs,
                },
                None => Aff {
                    c: row
                        .z
                        .iter()
                        .zip(&out.c)
                        .map(|(z, g)| z + row.cmd * g)
                        .collect(),
                    d: row.cmd * out.d - row.rhs,
                },
            }
        };
        // Rows the band's box cannot clear; with many, a certified box of the
        // piece (2n LPs) usually clears most of them.
        let mut cand: Vec<(usize, Aff)> = rows
            .into_iter()
            .map(|k| (k, make(k)))
            .filter(|(_, f)| f.range(&band.lo, &band.hi).1 > sh.opts.tol)
            .collect();
        let (mut lo, mut hi) = (band.lo.clone(), band.hi.clone());
        if cand.len() > 2 * sh.n {
            let mut empty = false;
            for j in 0..sh.n {
                for sign in [1.0, -1.0] {
                    let mut e = Aff::zero(sh.n);
                    e.c[j] = sign;
                    match sh.maximize(&e, &p, &band.lo, &band.hi) {
                        Max::Empty => empty = true,
                        Max::Bound { ub, .. } if sign > 0.0 => hi[j] = hi[j].min(ub),
                        Max::Bound { ub, .. } => lo[j] = lo[j].max(-ub),
                        Max::Failed(_) => {}
                    }
                    if empty {
                        break;
                    }
                }
                if empty {
                    break;
                }
            }
            if empty {
                continue;
            }
            // A piece thinner than rounding: keep the band's box (still valid).
            if (0..sh.n).any(|j| lo[j] > hi[j]) {
                lo = band.lo.clone();
                hi = band.hi.clone();
            }
            cand.retain(|(_, f)| f.range(&lo, &hi).1 > sh.opts.tol);
        }
        for (k, f) in cand {
            if sh.halted() {
                return;
            }
            let row = &band.rows[k];
            match sh.maximize(&f, &p, &lo, &hi) {
                Max::Empty => break,
                Max::Bound { ub, .. } if ub <= sh.opts.tol => {}
                Max::Bound { value, x, ub } => {
                    if value > sh.opts.tol {
                        if confirm(sh, band.index, &band.poly, &x, &band.interior) {
                            // Exhaustive (benchmark) mode: go on as if this row had held.
                            if sh.opts.exhaustive {
                                continue;
                            }
                            return;
                        }
                        if sh.stop.load(Ordering::Relaxed) {
                            return;
                        }
                        // The maximiser lies in a relaxation sliver, where the
                        // piece's formula is not the network: decide on the exact piece.
                        match sh.maximize(&f, &p.exact(), &lo, &hi) {
                            Max::Empty => break,
                            Max::Bound { ub, .. } if ub <= sh.opts.tol => continue,
                            Max::Bound { value, x, ub } => {
                                if value > sh.opts.tol
                                    && confirm(sh, band.index, &band.poly, &x, &band.interior)
                                {
                                    if sh.opts.exhaustive {
                                        continue;
                                    }
                                    return;
                                }
                                if !sh.stop.load(Ordering::Relaxed) {
                                    sh.give_up(format!(
                                        "band {}: row {} is exceeded by {value:.3e} (bound {ub:.3e}) on an affine piece but the maximiser does not replay with the network",
                                        band.index, row.row
                                    ));
                                }
                                return;
                            }
                            Max::Failed(m) => {
                                return sh
                                    .give_up(format!("band {}: row {}: {m}", band.index, row.row))
                            }
                        }
                    }
                    return sh.give_up(format!(
                        "band {}: row {}: LP optimum {value:.3e} <= tol but the rigorous bound {ub:.3e} is not",
                        band.index, row.row
                    ));
                }
                Max::Failed(m) => {
                    return sh.give_up(format!("band {}: row {}: {m}", band.index, row.row))
                }
            }
        }
    }
}

/// Turn an LP maximiser into a counterexample: move it into `S` ∩ band if
/// needed (towards an interior point), evaluate the network in f64, look for
/// the worst violated row, then replay natively. Records it on success.
fn confirm(sh: &Shared, band: usize, bpoly: &Poly, x: &[f64], interior: &[f64]) -> bool {
    let tol = sh.opts.tol;
    for t in [0.0, 1e-12, 1e-10, 1e-8, 1e-6, 1e-4] {
        let z: Vec<f64> = x
            .iter()
            .zip(interior)
            .map(|(a, c)| a + t * (c - a))
            .collect();
        if bpoly.max_violation(&z) > 0.0 {
            continue;
        }
        let cmd = sh.net.eval(&sh.map.apply(&z, sh.params));
        let sat = sh.model.sat(cmd);
        let Some(v) = sh.adm.violation(sh.model, &z, sat, tol) else {
            continue;
        };
        let replayed = match &sh.opts.replay {
            Some(replay) => match replay(&z) {
                Ok(native) => sh
                    .adm
                    .violation(sh.model, &z, sh.model.sat(native), tol)
                    .is_some(),
                Err(_) => false,
            },
            // Without deployment code the f64 evaluation of the network is the replay.
            None => true,
        };
        if !replayed {
            sh.give_up(format!("counterexample at z = {z:?} found with the network but the native deployment code does not reproduce it (tool defect or deployment mismatch)"));
            return false;
        }
        let mut g = sh.found.lock().unwrap();
        if g.is_none() {
            *g = Some((
                Counterexample {
                    state: z,
                    a_t: v.a_t,
                    w: v.w,
                    command: cmd,
                    violated: Violated::Containment {
                        row: v.row,
                        excess: v.excess,
                    },
                    replayed: sh.opts.replay.is_some(),
                },
                band,
            ));
        }
        drop(g);
        sh.cex_found.store(true, Ordering::Relaxed);
        if !sh.opts.exhaustive {
            sh.stop.store(true, Ordering::Relaxed);
        }
        return true;
    }
    false
}

/// What one step of the three-step check found.
#[derive(Debug, Clone)]
pub struct StepOutcome {
    pub verdict: Verdict,
    pub seconds: f64,
    pub note: String,
}

/// The three steps and the combined verdict (SAFE only if all three are).
#[derive(Debug, Clone)]
pub struct ThreeStepReport {
    pub integration: StepOutcome,
    pub code_level: StepOutcome,
    pub verifier: NetVerifyResult,
    pub verdict: Verdict,
}

/// Inputs of the three-step check of one (network crate, VHC, parameters) job.
pub struct ThreeStep<'a> {
    /// The deployed network (from the weight file).
    pub net: &'a Network,
    /// The small network of the same structure for the code-level check.
    pub reduced: Option<&'a Network>,
    /// Directory with the deployment code `<entry>.c`, `<entry>.h` and `nn_weights.h`.
    pub code_dir: &'a std::path::Path,
    pub entry: &'a str,
    pub params: &'a Params,
    pub model: &'a Model,
    pub set: &'a SafeSet,
    /// Largest |deployment code - weight file| allowed in step 1 [m/s^2].
    pub tolerance: f64,
    /// Scratch directory (under `target/`).
    pub work_dir: &'a std::path::Path,
    pub opts: NetVerifyOptions,
}

/// The code-level engine of step 2 (the CBMC checker): verdict for a unit.
pub type CodeCheck<'a> = &'a (dyn Fn(&crate::controller::CUnit) -> Verdict + Sync);

/// Run (1) integration, (2) code-level check of the deployment code with the
/// reduced network through `code_check` (the CBMC engine), (3) the dedicated
/// verifier on the original network, with native replay. Without
/// `code_check` or a reduced network, step 2 is INCONCLUSIVE and so is the job.
pub fn three_step(job: &ThreeStep, code_check: Option<CodeCheck>) -> ThreeStepReport {
    use crate::network::deploy::{self, Native};
    let t0 = Instant::now();
    let err = |reason: String| StepOutcome {
        verdict: Verdict::Inconclusive { reason },
        seconds: t0.elapsed().as_secs_f64(),
        note: String::new(),
    };
    // Step 1: the deployment code as shipped, natively, vs the weight file.
    let native = Native::build(
        job.code_dir,
        job.entry,
        job.code_dir,
        &job.work_dir.join("native"),
    );
    let integration = match &native {
        Err(e) => err(format!("step 1 (integration): {e}")),
        Ok(native) => integration(job, native, t0),
    };
    // Step 2: same code, reduced weights header, through the code checker.
    let t1 = Instant::now();
    let code_level = match (job.reduced, code_check) {
        (None, _) => err("step 2 (code-level) needs a reduced network: set `reduced = \"nn/reduced.json\"` in [package.metadata.portcheck.network]".into()),
        (_, None) => err("step 2 (code-level) was not run: no CBMC engine was given".into()),
        (Some(red), Some(check)) => {
            let dir = job.work_dir.join("reduced");
            // The crate's own code, byte for byte, next to the reduced weights
            // header (a quoted include finds the header beside the .c first).
            let copied = deploy::write(red, job.entry, "reduced network", &dir).map_err(|e| e.to_string()).and_then(|_| {
                for f in [format!("{}.c", job.entry), format!("{}.h", job.entry)] {
                    std::fs::copy(job.code_dir.join(&f), dir.join(&f)).map_err(|e| format!("{}: {e}", job.code_dir.join(&f).display()))?;
                }
                Ok(())
            });
            match copied {
                Err(e) => err(format!("step 2: {e}")),
                Ok(()) => {
                    let unit = code_level_unit(job, &dir);
                    let verdict = check(&unit);
                    StepOutcome { verdict, seconds: t1.elapsed().as_secs_f64(), note: format!("reduced network {}", red.shape()) }
                }
            }
        }
    };
    // Step 3: the dedicated verifier, replaying counterexamples natively.
    let mut opts = job.opts.clone();
    if let Ok(native) = &native {
        let native = native.clone();
        let p = job.params.clone();
        opts.replay = Some(Arc::new(move |z: &[f64]| {
            native
                .eval(&[[z[0], z[1], z[2], p.v_d, p.t_hd]])
                .map(|v| v[0])
                .map_err(|e| e.to_string())
        }));
    }
    let verifier = verify(
        job.net,
        &job.net.input_map(),
        job.params,
        job.model,
        job.set,
        &opts,
    );
    // Combined: any UNSAFE (first in step order), else any INCONCLUSIVE, else SAFE.
    let steps = [&integration.verdict, &code_level.verdict, &verifier.verdict];
    let verdict = steps
        .iter()
        .find(|v| matches!(v, Verdict::Unsafe { .. }))
        .or_else(|| {
            steps
                .iter()
                .find(|v| matches!(v, Verdict::Inconclusive { .. }))
        })
        .map(|v| (*v).clone())
        .unwrap_or(Verdict::Safe);
    ThreeStepReport {
        integration,
        code_level,
        verifier,
        verdict,
    }
}

/// The adapter of DESIGN's engines for the generic deployment code.
fn code_level_unit(job: &ThreeStep, weights_dir: &std::path::Path) -> crate::controller::CUnit {
    use crate::network::deploy::c_double;
    let adapter = format!(
        "/* portcheck adapter for the network deployment code */\n#include \"{e}.h\"\ndouble {f}(const double *z)\n{{\n    return {e}(z[0], z[1], z[2], {vd}, {th});\n}}\n",
        e = job.entry,
        f = crate::controller::ADAPTER_FN,
        vd = c_double(job.params.v_d),
        th = c_double(job.params.t_hd)
    );
    crate::controller::CUnit {
        name: job.entry.to_string(),
        sources: vec![weights_dir.join(format!("{}.c", job.entry))],
        // The copy of the crate's code beside the reduced weights header; the
        // crate's directory after it for any other header the code includes.
        include_dirs: vec![weights_dir.to_path_buf(), job.code_dir.to_path_buf()],
        defines: Vec::new(),
        adapter,
        reads_previous: false,
    }
}

/// Representative states of each band of S: extreme points in the axis and
/// facet-normal directions (vertices, points on every facet), the centre,
/// and convex combinations of extreme points (inside S).
pub fn representative_states(model: &Model, set: &SafeSet, samples: usize) -> Vec<Vec<f64>> {
    let n = set.dim();
    let mut dirs: Vec<Vec<f64>> = Vec::new();
    for j in 0..n {
        for s in [1.0, -1.0] {
            let mut d = vec![0.0; n];
            d[j] = s;
            dirs.push(d);
        }
    }
    dirs.extend(set.a.iter().cloned());
    let mut out = Vec::new();
    let adm = Admissible::new(model, &set.a, &set.b);
    for br in &adm.bands {
        let mut p = Poly::new(set.a.clone(), set.b.clone());
        let mut e = vec![0.0; n];
        e[VT] = 1.0;
        p = p.with(&e, br.band.v_t_hi, 0.0);
        e[VT] = -1.0;
        p = p.with(&e, -br.band.v_t_lo, 0.0);
        let mut ext = Vec::new();
        for d in &dirs {
            if let Outcome::Optimal { x, .. } = lp::maximize(d, &p.rows, &p.rhs) {
                ext.push(x);
            }
        }
        if let Some(c) = chebyshev(&p) {
            ext.push(c);
        }
        if ext.is_empty() {
            continue;
        }
        let mut seed = 0x9e3779b97f4a7c15u64 ^ (out.len() as u64);
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let per_band = samples / adm.bands.len().max(1);
        let mut mixes = Vec::new();
        for _ in 0..per_band {
            let w: Vec<f64> = ext.iter().map(|_| -rnd().ln()).collect();
            let tot: f64 = w.iter().sum();
            let z: Vec<f64> = (0..n)
                .map(|j| ext.iter().zip(&w).map(|(x, wi)| x[j] * wi / tot).sum())
                .collect();
            mixes.push(z);
        }
        out.extend(ext);
        out.extend(mixes);
    }
    out
}

fn integration(
    job: &ThreeStep,
    native: &crate::network::deploy::Native,
    t0: Instant,
) -> StepOutcome {
    let states = representative_states(job.model, job.set, 2000);
    let inputs: Vec<[f64; 5]> = states
        .iter()
        .map(|z| [z[0], z[1], z[2], job.params.v_d, job.params.t_hd])
        .collect();
    let got = match native.eval(&inputs) {
        Ok(g) => g,
        Err(e) => {
            return StepOutcome {
                verdict: Verdict::Inconclusive {
                    reason: format!("step 1 (integration): {e}"),
                },
                seconds: t0.elapsed().as_secs_f64(),
                note: String::new(),
            }
        }
    };
    let mut worst = 0.0f64;
    for (z, c) in states.iter().zip(&got) {
        let want = job.net.command(z, job.params);
        let diff = (c - want).abs();
        if !c.is_finite() || !(diff <= job.tolerance) {
            let violated = if c.is_finite() {
                Violated::RuntimeError {
                    property: "integration".into(),
                    description: format!("the deployment code returns {c:e} but the weight file gives {want:e} (|difference| {diff:e} > tolerance {:e})", job.tolerance),
                }
            } else {
                Violated::NonFiniteCommand
            };
            let cex = Counterexample {
                state: z.clone(),
                a_t: 0.0,
                w: 0.0,
                command: *c,
                violated,
                replayed: true,
            };
            return StepOutcome {
                verdict: Verdict::Unsafe {
                    counterexample: Box::new(cex),
                },
                seconds: t0.elapsed().as_secs_f64(),
                note: String::new(),
            };
        }
        worst = worst.max(diff);
    }
    StepOutcome {
        verdict: Verdict::Safe,
        seconds: t0.elapsed().as_secs_f64(),
        note: format!(
            "{} representative states, largest |difference| {worst:e} m/s^2",
            states.len()
        ),
    }
}

/// A network controller crate, as the three-step check needs it.
#[derive(Debug, Clone)]
pub struct NetworkCrate {
    pub root: std::path::PathBuf,
    pub entry: String,
    /// Directory of `<entry>.c` (and the deployed `nn_weights.h`).
    pub code_dir: std::path::PathBuf,
    pub meta: crate::network::NetworkMeta,
    pub net: Network,
    pub reduced: Option<Network>,
}

impl NetworkCrate {
    /// Read `entry`, `sources` and the `network` sub-table of
    /// `[package.metadata.portcheck]` from `manifest`, load both networks.
    pub fn load(manifest: &std::path::Path) -> Result<NetworkCrate, crate::network::MetaError> {
        use crate::network::{MetaError, NetworkMeta};
        let meta = NetworkMeta::from_manifest(manifest)?;
        let bad = |message: String| MetaError::Invalid {
            manifest: manifest.to_path_buf(),
            message,
        };
        let text = std::fs::read_to_string(manifest).map_err(|e| bad(e.to_string()))?;
        let doc: toml::Value = toml::from_str(&text).map_err(|e| bad(e.to_string()))?;
        let pc = doc
            .get("package")
            .and_then(|p| p.get("metadata"))
            .and_then(|m| m.get("portcheck"));
        let entry = pc
            .and_then(|p| p.get("entry"))
            .and_then(|e| e.as_str())
            .ok_or_else(|| bad("[package.metadata.portcheck] needs `entry = \"<C function>\"` (the generated deployment entry point)".into()))?
            .to_string();
        if !crate::config::vhc::is_identifier(&entry) {
            return Err(bad(format!("entry = {entry:?} is not a C identifier")));
        }
        let root = manifest
            .parent()
            .unwrap_or(std::path::Path::new("."))
            .to_path_buf();
        let want = format!("{entry}.c");
        let source = pc
            .and_then(|p| p.get("sources"))
            .and_then(|s| s.as_array())
            .and_then(|a| {
                a.iter()
                    .filter_map(|s| s.as_str())
                    .find(|s| s.ends_with(&want))
            })
            .ok_or_else(|| {
                bad(format!(
                    "`sources` must list the generated deployment code {want:?}"
                ))
            })?;
        let code_dir = root
            .join(source)
            .parent()
            .map(|p| p.to_path_buf())
            .unwrap_or_else(|| root.clone());
        let net = meta.load(&root)?;
        let reduced = meta.load_reduced(&root).transpose()?;
        Ok(NetworkCrate {
            root,
            entry,
            code_dir,
            meta,
            net,
            reduced,
        })
    }

    /// The three-step job of this crate for one (VHC model, safe set, parameters).
    pub fn job<'a>(
        &'a self,
        model: &'a Model,
        set: &'a SafeSet,
        params: &'a Params,
        work_dir: &'a std::path::Path,
        opts: NetVerifyOptions,
    ) -> ThreeStep<'a> {
        ThreeStep {
            net: &self.net,
            reduced: self.reduced.as_ref(),
            code_dir: &self.code_dir,
            entry: &self.entry,
            params,
            model,
            set,
            tolerance: self.meta.tolerance,
            work_dir,
            opts,
        }
    }
}

/// Step 2 with CBMC: the deployment code (with the reduced network) called
/// through the adapter on every state of a certified box around `S` (a
/// superset), with all of CBMC's run-time checks, unwinding
/// assertions and "the command is finite". Containment is not asserted: the
/// reduced network is not the controller (step 3 proves containment for the
/// original). A refuted property is reported INCONCLUSIVE naming it, since
/// a run-time error found this way is not replayed natively.
pub fn cbmc_code_check(
    cbmc: crate::cbmc::Cbmc,
    set: SafeSet,
    unwind: u32,
    timeout: Duration,
    work_dir: std::path::PathBuf,
) -> impl Fn(&crate::controller::CUnit) -> Verdict + Sync {
    use crate::cbmc::{Input, RunOptions};
    use crate::network::deploy::c_double;
    move |unit: &crate::controller::CUnit| {
        let n = set.dim();
        let mut h = String::from("/* portcheck step 2: run-time checks of the deployment code on S */\n#include <math.h>\n");
        // Ending the program is a failure, and the inputs come from a name no
        // project defines (as in the checker's harnesses).
        h.push_str(&crate::check::harness::program_end());
        h.push_str(&format!("double {}(const double *z);\ndouble nondet_portcheck_double(void);\nint main(void)\n{{\n    double z[{n}];\n", crate::controller::ADAPTER_FN));
        for i in 0..n {
            h.push_str(&format!("    z[{i}] = nondet_portcheck_double();\n"));
        }
        // A box around S (rigorous LP bounds, widened): a superset keeps the
        // check sound, and box assumptions cost CBMC no float arithmetic
        // (measured: the 197 rows of vhc1's set as assumptions did not finish
        // in 10 minutes even for a 3-2-1 network).
        for j in 0..n {
            for sign in [1.0, -1.0] {
                let mut c = vec![0.0; n];
                c[j] = sign;
                let big = (vec![-1e7; n], vec![1e7; n]);
                let bound = match lp::maximize(&c, &set.a, &set.b) {
                    Outcome::Optimal { dual, .. } => {
                        lp::upper_bound(&c, &set.a, &set.b, &dual, &big.0, &big.1)
                    }
                    _ => f64::INFINITY,
                };
                if !(bound < 1e6) {
                    return Verdict::Inconclusive {
                        reason: format!("step 2: no bound on coordinate {j} of the safe set"),
                    };
                }
                let b = bound + 1e-6 * (1.0 + bound.abs());
                let (op, val) = if sign > 0.0 { ("<=", b) } else { (">=", -b) };
                h.push_str(&format!(
                    "    __CPROVER_assume(z[{j}] {op} {});\n",
                    c_double(val)
                ));
            }
        }
        h.push_str(&format!("    double a = {}(z);\n    __CPROVER_assert(!__CPROVER_isnand(a) && !__CPROVER_isinfd(a), \"the command is finite\");\n    return 0;\n}}\n", crate::controller::ADAPTER_FN));
        let dir = work_dir.join(format!("step2-{}", unit.name));
        if let Err(e) = std::fs::create_dir_all(&dir) {
            return Verdict::Inconclusive {
                reason: format!("step 2: {}: {e}", dir.display()),
            };
        }
        let (harness, adapter) = (dir.join("harness.c"), dir.join("adapter.c"));
        if let Err(e) =
            std::fs::write(&harness, h).and_then(|_| std::fs::write(&adapter, &unit.adapter))
        {
            return Verdict::Inconclusive {
                reason: format!("step 2: writing the harness: {e}"),
            };
        }
        let mut files = vec![harness, adapter];
        files.extend(unit.sources.iter().cloned());
        let input = Input {
            files,
            include_dirs: unit.include_dirs.clone(),
            defines: unit.defines.clone(),
            entry: "main".into(),
        };
        let out = cbmc.run(&input, &RunOptions::new(timeout, unwind, None));
        if out.proved() {
            return Verdict::Safe;
        }
        let failed: Vec<String> = out
            .failures()
            .iter()
            .map(|p| format!("{} ({})", p.id, p.description))
            .collect();
        let reason = if failed.is_empty() {
            format!(
                "step 2 (code-level, CBMC): no proof: {:?} {}",
                out.status,
                out.messages.join("; ")
            )
        } else {
            format!("step 2 (code-level, CBMC) refutes {} in the deployment code (not replayed natively)", failed.join(", "))
        };
        Verdict::Inconclusive { reason }
    }
}
