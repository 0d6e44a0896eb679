//! A sound affine-arithmetic type for `f64` code: the enclosure keeps the
//! dependency of a value on the inputs, which intervals lose.
//!
//! An evaluation on a box starts with [`inputs`]: input `i` is
//! `m_i + δ_i` with `|δ_i| <= ρ_i` (`m` a point of the box, `ρ` a radius
//! that covers it; both thread-local). A value is
//! `c + Σ a_i δ_i + e` with `|e| <= r`: for every state of the box, the
//! value the `f64` run computes there lies in it. Each operation
//!
//! * computes the new `c`, `a` in `f64` and adds a bound on their rounding
//!   (times `ρ_i` for a coefficient) to `r`;
//! * adds the nonlinear remainder (products: `(P_x + r_x)(P_y + r_y)` with
//!   `P = Σ |a_i| ρ_i`; `1/y`, `min`, `max`: a linear relaxation with its
//!   error band, valid for every slope);
//! * adds the rounding of the operation in the `f64` run itself
//!   (`ε |value| + tiny`, bounded over the whole range), except for exact
//!   operations (negation, `min`/`max`, which return an operand).
//!
//! An operation on two points is the `f64` operation itself (its result
//! is the one value the run computes). Every other bound is rounded upward,
//! so by induction the `f64` value at every state of the box lies in the form. Non-finite intermediate results make
//! the value *anything* (NaN included), which propagates, as for
//! [`Interval`].
//!
//! **Comparisons** follow the discipline of [`crate::interval`]: decided
//! only when the range of `x - y` (an affine form: tighter than comparing
//! two ranges) excludes the other outcome; otherwise a decision of the
//! shared thread-local script ([`crate::interval::Mode`]), i.e. the box is
//! split or both sides are run. Operations without a sound enclosure are
//! [`crate::interval::Unsupported`] (the same list as for [`Interval`]);
//! `sqrt`, `floor`, `ceil`, `round`, `trunc`, `signum` go through
//! [`Interval`] (sound, but the result loses its linear part).
//!
//! **Paths kept apart** ([`keep_paths`]): each comparison the script
//! decides also records what its outcome says about the state, a
//! constraint `l.z <= e` (the states that take `x < y` have a real
//! difference `x - y < 0`, which lies in the form of `x - y`, so
//! `l.z <= -d_lo`; the other side `-l.z <= d_hi`), and an open `min` or
//! `max` is decided like a comparison (its value on each side is the
//! operand itself, exactly, instead of a relaxation), except in a running
//! extremum, which stays one value with its operands as bounds
//! ([`order`]). [`end_path`] gives the constraints of the path run (every
//! state of the box that follows the path satisfies them, so the value of
//! the path need only be judged there) and the forms the value is known to
//! be at least or at most there. A decision without a finite form records nothing (a weaker
//! constraint, never a wrong one). A [`Region`] (the caller's rigorous
//! bounds over the box, the path's constraints and what else its states
//! satisfy) decides an open comparison without a branch where the
//! difference of its sides has one sign there, and drops a path whose
//! region is empty.

use crate::interval::{self, next_down, next_up, Interval};
use num_traits::{Float, Num, NumCast, One, ToPrimitive, Zero};
use order::{Extremum, Known};
use std::cell::{Cell, RefCell};
use std::num::FpCategory;
use std::ops::{Add, Div, Mul, Neg, Rem, Sub};

/// Most inputs (noise symbols) of one evaluation: `(v, v_T, h)` and up to
/// nine previous commands.
pub const MAX_SYMBOLS: usize = 12;

const EPS: f64 = f64::EPSILON;
/// Bound on an absolute rounding error below the normal range.
const TINY: f64 = f64::MIN_POSITIVE;

mod order;

/// `c + Σ a_i δ_i + [-r, r]` (`c` NaN: anything; `c` infinite with `a = 0`,
/// `r = 0`: that infinite point).
#[derive(Debug, Clone, Copy)]
pub struct Affine {
    c: f64,
    a: [f64; MAX_SYMBOLS],
    r: f64,
    /// The value's number ([`order`]): copies share it, every operation
    /// makes a new one.
    id: u64,
}

thread_local! {
    static NEXT_ID: Cell<u64> = const { Cell::new(0) };
}

/// A number no value of this thread has had.
fn fresh() -> u64 {
    NEXT_ID.with(|n| {
        n.set(n.get() + 1);
        n.get()
    })
}

struct Symbols {
    n: usize,
    mid: [f64; MAX_SYMBOLS],
    rad: [f64; MAX_SYMBOLS],
    /// The box itself: an input stands for exactly `[lo_i, hi_i]`.
    lo: [f64; MAX_SYMBOLS],
    hi: [f64; MAX_SYMBOLS],
}

thread_local! {
    static SYM: RefCell<Symbols> = const {
        RefCell::new(Symbols {
            n: 0,
            mid: [0.0; MAX_SYMBOLS],
            rad: [0.0; MAX_SYMBOLS],
            lo: [0.0; MAX_SYMBOLS],
            hi: [0.0; MAX_SYMBOLS],
        })
    };
}

/// A path constraint `l.z <= e` over the input coordinates.
pub type Constraint = (Vec<f64>, f64);

/// Bounds of `l.z + [d_lo, d_hi]` over the states of the box (and of what
/// else the caller knows they satisfy, e.g. a safe set) that satisfy the
/// path's constraints: `None`, not known; `lo > hi`, no such state.
pub type Region = Box<dyn Fn(&[f64], f64, f64, &[Constraint]) -> Option<(f64, f64)>>;

/// What is kept of the path under way when paths are kept apart.
struct Kept {
    constraints: Vec<Constraint>,
    region: Option<Region>,
    /// The region of the path was proved empty: no state follows it.
    empty: bool,
    /// Extrema and order of the path's values.
    known: Known,
}

/// A path run with its values kept apart ([`end_path`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Path {
    /// `c.z <= e` at every state of the box that follows the path.
    pub constraints: Vec<Constraint>,
    /// `(l, d)`: on those states the value is at least `l.z + d` (the
    /// operands of maxima, the values it was decided not to be below).
    pub lower: Vec<Constraint>,
    /// `(l, d)`: at most `l.z + d` there.
    pub upper: Vec<Constraint>,
}

thread_local! {
    static PATH: RefCell<Option<Kept>> = const { RefCell::new(None) };
}

/// Keep the decision paths apart in this thread (module docs), deciding
/// open comparisons by `region` where it gives them one sign; `stop_keeping`
/// ends it.
pub fn keep_paths(region: Option<Region>) {
    PATH.with(|p| {
        *p.borrow_mut() = Some(Kept {
            constraints: Vec::new(),
            region,
            empty: false,
            known: Known::default(),
        })
    });
}

pub fn stop_keeping() {
    PATH.with(|p| *p.borrow_mut() = None);
}

fn keeping() -> bool {
    PATH.with(|p| p.borrow().is_some()) && !interval::probing()
}

/// Start a path: no constraints yet.
pub fn begin_path() {
    PATH.with(|p| {
        if let Some(k) = p.borrow_mut().as_mut() {
            k.constraints.clear();
            k.empty = false;
            k.known.clear();
        }
    });
}

/// The constraints recorded on the path run, and the forms its value `v`
/// is known to be at least or at most there ([`order`]); `None` when the
/// region showed that no state follows the path.
pub fn end_path(v: &Affine) -> Option<Path> {
    PATH.with(|p| match p.borrow_mut().as_mut() {
        Some(k) if k.empty => None,
        Some(k) => Some(Path {
            constraints: std::mem::take(&mut k.constraints),
            lower: k.known.bounds(v, true),
            upper: k.known.bounds(v, false),
        }),
        None => Some(Path {
            constraints: vec![],
            lower: vec![],
            upper: vec![],
        }),
    })
}

/// Change the facts of the path under way (when kept).
fn with_known(f: impl FnOnce(&mut Known)) {
    if !keeping() {
        return;
    }
    PATH.with(|p| {
        if let Some(k) = p.borrow_mut().as_mut() {
            f(&mut k.known)
        }
    })
}

/// The path's states take outcome `r` of `x < y` (`strict`) or `x <= y`:
/// its sides are ordered there.
fn learn(x: &Affine, y: &Affine, r: bool) {
    with_known(|k| if r { k.learn(x, y) } else { k.learn(y, x) });
}

/// `x < y` (`strict`) or `x <= y` decided by the path's extrema and order
/// ([`order::Known::decide`]), with up to `lps` region LPs.
fn by_order(x: &Affine, y: &Affine, strict: bool, lps: usize) -> Option<bool> {
    if !keeping() {
        return None;
    }
    PATH.with(|p| {
        let p = p.borrow();
        let k = p.as_ref()?;
        let ask = order::ask(&k.region, &k.constraints);
        k.known.decide(x, y, strict, lps, &ask)
    })
}

/// Which side of `x - y` a decided outcome puts the path's states on.
#[derive(Clone, Copy)]
enum Sign {
    /// `x - y <= 0` (or `< 0`).
    Below,
    /// `x - y >= 0` (or `> 0`).
    Above,
    /// `x == y`.
    Zero,
}

/// The form `l.z + [d_lo, d_hi]` of the real difference `x - y`.
fn difference(x: &Affine, y: &Affine) -> Option<(Vec<f64>, f64, f64)> {
    Affine::combine(1.0, x, -1.0, y, 0.0, 0.0).linear()
}

/// Record the constraint of `sign` on `x - y` for the path (when kept).
fn record(x: &Affine, y: &Affine, sign: Sign) {
    if !keeping() {
        return;
    }
    let Some((l, d_lo, d_hi)) = difference(x, y) else {
        return;
    };
    let neg: Vec<f64> = l.iter().map(|a| -a).collect();
    PATH.with(|p| {
        if let Some(k) = p.borrow_mut().as_mut() {
            match sign {
                Sign::Below => k.constraints.push((l, -d_lo)),
                Sign::Above => k.constraints.push((neg, d_hi)),
                Sign::Zero => k.constraints.extend([(l, -d_lo), (neg, d_hi)]),
            }
        }
    });
}

/// `x < y` (`strict`) or `x <= y` as the region of the path decides it:
/// the sign of the `f64` difference is that of the real one, which lies in
/// the form of `x - y`. An empty region marks the path (any answer will do).
fn by_region(x: &Affine, y: &Affine, strict: bool) -> Option<bool> {
    if !keeping() {
        return None;
    }
    let (l, d_lo, d_hi) = difference(x, y)?;
    let bounds = PATH.with(|p| {
        let p = p.borrow();
        let k = p.as_ref()?;
        k.region.as_ref()?(&l, d_lo, d_hi, &k.constraints)
    })?;
    match bounds {
        (lo, hi) if lo > hi => {
            PATH.with(|p| {
                if let Some(k) = p.borrow_mut().as_mut() {
                    k.empty = true;
                }
            });
            Some(false)
        }
        (_, hi) if hi < 0.0 || (!strict && hi <= 0.0) => Some(true),
        (lo, _) if lo > 0.0 || (strict && lo >= 0.0) => Some(false),
        _ => None,
    }
}

/// An open comparison `x < y` (`strict`) or `x <= y`: decided by the
/// region where it can, else by the script (`true`: the path is below,
/// the `x - y <= 0` side), recorded when kept.
fn decide_order(x: &Affine, y: &Affine, strict: bool) -> bool {
    if let Some(d) =
        by_region(x, y, strict).or_else(|| by_order(x, y, strict, order::LPS_PER_ORDER))
    {
        return d;
    }
    scripted(x, y)
}

/// The script's decision of an open `x - y <= 0`, recorded.
fn scripted(x: &Affine, y: &Affine) -> bool {
    let below = interval::decide();
    record(x, y, if below { Sign::Below } else { Sign::Above });
    below
}

fn rad() -> [f64; MAX_SYMBOLS] {
    SYM.with(|s| s.borrow().rad)
}

/// Upward-rounded `x + y` and `x * y` (non-negative operands).
fn up_add(x: f64, y: f64) -> f64 {
    next_up(x + y)
}
fn up_mul(x: f64, y: f64) -> f64 {
    next_up(x * y)
}

/// The affine inputs of a box `[lo, hi]` (at most [`MAX_SYMBOLS`]
/// coordinates); sets the thread's noise symbols for the evaluation.
pub fn inputs(lo: &[f64], hi: &[f64]) -> Vec<Affine> {
    assert!(lo.len() == hi.len() && lo.len() <= MAX_SYMBOLS);
    SYM.with(|s| {
        let mut s = s.borrow_mut();
        s.n = lo.len();
        s.mid = [0.0; MAX_SYMBOLS];
        s.rad = [0.0; MAX_SYMBOLS];
        for i in 0..lo.len() {
            assert!(lo[i] <= hi[i], "empty box");
            let m = (lo[i] + (hi[i] - lo[i]) / 2.0).clamp(lo[i], hi[i]);
            s.mid[i] = m;
            s.rad[i] = next_up((hi[i] - m).max(m - lo[i]));
            s.lo[i] = lo[i];
            s.hi[i] = hi[i];
        }
        (0..lo.len())
            .map(|i| {
                let mut a = [0.0; MAX_SYMBOLS];
                a[i] = 1.0;
                Affine::new(s.mid[i], a, 0.0)
            })
            .collect()
    })
}

impl Affine {
    pub fn point(x: f64) -> Affine {
        if x.is_nan() {
            return Affine::anything();
        }
        Affine::new(x, [0.0; MAX_SYMBOLS], 0.0)
    }
    /// Any value, NaN included.
    pub fn anything() -> Affine {
        Affine::new(f64::NAN, [0.0; MAX_SYMBOLS], f64::NAN)
    }
    fn new(c: f64, a: [f64; MAX_SYMBOLS], r: f64) -> Affine {
        Affine {
            c,
            a,
            r,
            id: fresh(),
        }
    }
    pub fn may_be_nan(&self) -> bool {
        // (r is NaN after 0 * inf with an unbounded input radius)
        self.c.is_nan() || self.r.is_nan()
    }
    fn is_point(&self) -> bool {
        !self.may_be_nan() && self.r == 0.0 && self.a.iter().all(|x| *x == 0.0)
    }
    /// The exact values of a double or of an input coordinate unchanged:
    /// its end points, which the centre-radius form only encloses after
    /// rounding (`z_i >= lo_i` is decided on the box, not left open).
    fn exact_hull(&self) -> Option<(f64, f64)> {
        if self.is_point() {
            return Some((self.c, self.c));
        }
        if self.r != 0.0 || self.may_be_nan() {
            return None;
        }
        let mut ones = self.a.iter().enumerate().filter(|(_, x)| **x != 0.0);
        match (ones.next(), ones.next()) {
            (Some((i, 1.0)), None) => SYM.with(|s| {
                let s = s.borrow();
                (i < s.n && self.c == s.mid[i]).then(|| (s.lo[i], s.hi[i]))
            }),
            _ => None,
        }
    }
    fn is_finite_form(&self) -> bool {
        self.c.is_finite() && self.r.is_finite() && self.a.iter().all(|x| x.is_finite())
    }
    /// `P + r`: the largest distance from `c` (rounded up).
    fn spread(&self) -> f64 {
        let rad = rad();
        let mut p = self.r;
        // A symbol the form does not use adds nothing, even of infinite radius.
        for (a, r) in self.a.iter().zip(&rad).filter(|(a, _)| **a != 0.0) {
            p = up_add(p, up_mul(a.abs(), *r));
        }
        p
    }
    /// The range over the box (NaN end points: anything).
    pub fn range(&self) -> (f64, f64) {
        if self.may_be_nan() {
            return (f64::NAN, f64::NAN);
        }
        if let Some(h) = self.exact_hull() {
            return h;
        }
        let s = self.spread();
        (next_down(self.c - s), next_up(self.c + s))
    }
    pub fn to_interval(&self) -> Interval {
        match self.range() {
            (lo, _) if lo.is_nan() => Interval::anything(),
            (lo, hi) => Interval::new(lo, hi),
        }
    }
    /// The interval as a form without linear part.
    pub fn from_interval(i: Interval) -> Affine {
        if i.may_be_nan() || !i.lo().is_finite() || !i.hi().is_finite() {
            if i.lo() == i.hi() && !i.may_be_nan() {
                return Affine::point(i.lo());
            }
            return Affine::anything();
        }
        let c = (i.lo() + (i.hi() - i.lo()) / 2.0).clamp(i.lo(), i.hi());
        let r = next_up((i.hi() - c).max(c - i.lo()));
        Affine::new(c, [0.0; MAX_SYMBOLS], r)
    }
    /// In the state coordinates: the value lies in `l.z + [d_lo, d_hi]` for
    /// every `z` of the box (`l` has one entry per input). `None`: anything
    /// or not finite.
    pub fn linear(&self) -> Option<(Vec<f64>, f64, f64)> {
        if !self.is_finite_form() {
            return None;
        }
        let (n, mid) = SYM.with(|s| {
            let s = s.borrow();
            (s.n, s.mid)
        });
        if let Some((l, d)) = self.exact_form() {
            return Some((l, d, d));
        }
        // d = c - Σ a_i m_i ± r, with outward rounding.
        let mut d = Interval::point(self.c);
        for (a, m) in self.a.iter().zip(&mid).take(n) {
            d = d - Interval::point(*a) * Interval::point(*m);
        }
        d = d + Interval::new(-self.r, self.r);
        if d.may_be_nan() || !d.lo().is_finite() || !d.hi().is_finite() {
            return None;
        }
        Some((self.a[..n].to_vec(), d.lo(), d.hi()))
    }

    /// `l.z + d` with no rounding at all, for a double (`l = 0`) and for an
    /// input coordinate unchanged (`l = e_i`, `d = 0`).
    pub fn exact_form(&self) -> Option<(Vec<f64>, f64)> {
        let n = SYM.with(|s| s.borrow().n);
        if self.is_point() && self.c.is_finite() {
            return Some((vec![0.0; n], self.c));
        }
        self.exact_hull()?;
        Some((self.a[..n].to_vec(), 0.0))
    }

    /// `α x + β y + γ + [-extra, extra]` in the reals (no rounding of the
    /// `f64` run added), with the rounding of this computation bounded.
    fn combine(alpha: f64, x: &Affine, beta: f64, y: &Affine, gamma: f64, extra: f64) -> Affine {
        if x.may_be_nan() || y.may_be_nan() || !x.is_finite_form() || !y.is_finite_form() {
            return Affine::anything();
        }
        let rad = rad();
        // Three roundings per quantity, each at most EPS/2 of a partial sum
        // bounded by |αp| + |βq| + |γ|: 4 EPS of that sum is a safe bound.
        let err = |p: f64, q: f64, g: f64| -> f64 {
            let s = up_add(
                up_add(up_mul(alpha.abs(), p.abs()), up_mul(beta.abs(), q.abs())),
                g.abs(),
            );
            up_add(up_mul(4.0 * EPS, s), 3.0 * TINY)
        };
        let c = alpha * x.c + beta * y.c + gamma;
        let mut r = up_add(
            up_add(up_mul(alpha.abs(), x.r), up_mul(beta.abs(), y.r)),
            up_add(extra, err(x.c, y.c, gamma)),
        );
        let mut a = [0.0; MAX_SYMBOLS];
        for i in 0..MAX_SYMBOLS {
            if x.a[i] == 0.0 && y.a[i] == 0.0 {
                continue;
            }
            a[i] = alpha * x.a[i] + beta * y.a[i];
            r = up_add(r, up_mul(err(x.a[i], y.a[i], 0.0), rad[i]));
        }
        let out = Affine::new(c, a, r);
        if out.is_finite_form() {
            out
        } else {
            Affine::anything()
        }
    }

    /// The rounding of one `f64` operation whose exact result is enclosed by `self`.
    fn rounded(self) -> Affine {
        if self.may_be_nan() || self.is_point() && !self.c.is_finite() {
            return self;
        }
        if !self.is_finite_form() {
            return Affine::anything();
        }
        let mag = up_add(self.c.abs(), self.spread());
        Affine::new(
            self.c,
            self.a,
            up_add(self.r, up_add(up_mul(EPS, mag), TINY)),
        )
    }

    /// Exact-real product (the rounding of the `f64` run not added).
    fn mul_real(self, o: Affine) -> Affine {
        if self.is_point() && o.is_point() {
            let (lo, hi) = (self.c * o.c, self.c * o.c);
            if !lo.is_finite() {
                return Affine::point(lo);
            }
            let e = up_add(up_mul(EPS, lo.abs()), TINY);
            return Affine::new(lo.min(hi), [0.0; MAX_SYMBOLS], e);
        }
        if !self.is_finite_form() || !o.is_finite_form() {
            return Affine::from_interval(self.to_interval() * o.to_interval());
        }
        // xy = c_y X + c_x Y - c_x c_y + (L_x + e_x)(L_y + e_y)
        let cc = self.c * o.c;
        let cc_err = up_add(up_mul(EPS, cc.abs()), TINY);
        let rem = up_mul(self.spread(), o.spread());
        Affine::combine(o.c, &self, self.c, &o, -cc, up_add(rem, cc_err))
    }

    /// Exact-real `1/self` (min-range linearisation; anything if the range holds 0).
    fn recip_real(self) -> Affine {
        let (lo, hi) = self.range();
        if lo.is_nan() || !(lo > 0.0 || hi < 0.0) {
            return Affine::anything();
        }
        if self.is_point() {
            let q = 1.0 / self.c;
            return Affine::new(q, [0.0; MAX_SYMBOLS], up_add(up_mul(EPS, q.abs()), TINY));
        }
        if hi < 0.0 {
            return -(-self).recip_real();
        }
        if !hi.is_finite() {
            return Affine::from_interval(Interval::one() / self.to_interval());
        }
        // 1/t = α t + g(t), g convex on t > 0: g >= 2 sqrt(-α) (AM-GM) and
        // g <= max(g(lo), g(hi)); valid for the α actually used.
        let alpha = -1.0 / (hi * hi);
        if alpha >= 0.0 || !alpha.is_finite() {
            return Affine::from_interval(Interval::one() / self.to_interval());
        }
        let g = |t: f64| {
            (Interval::one() / Interval::point(t) - Interval::point(alpha) * Interval::point(t))
                .hi()
        };
        let g_hi = g(lo).max(g(hi));
        let g_lo = next_down(next_down((-alpha).sqrt()) * 2.0);
        if g_lo.is_nan() || g_lo > g_hi || !g_hi.is_finite() {
            return Affine::from_interval(Interval::one() / self.to_interval());
        }
        let gc = (g_lo + (g_hi - g_lo) / 2.0).clamp(g_lo, g_hi);
        let gr = next_up((g_hi - gc).max(gc - g_lo));
        Affine::combine(alpha, &self, 0.0, &Affine::zero(), gc, gr)
    }

    /// Range of `self - o` in the reals.
    fn diff_range(&self, o: &Affine) -> (f64, f64) {
        if self.is_point() && o.is_point() {
            let d = Interval::point(self.c) - Interval::point(o.c);
            return (d.lo(), d.hi());
        }
        let (a, b) = (self.range(), o.range());
        if !(self.is_finite_form() && o.is_finite_form()) {
            // Infinite points: compare the ranges.
            if a.0.is_nan() || b.0.is_nan() {
                return (f64::NAN, f64::NAN);
            }
            return (
                (Interval::point(a.0) - Interval::point(b.1)).lo(),
                (Interval::point(a.1) - Interval::point(b.0)).hi(),
            );
        }
        Affine::combine(1.0, self, -1.0, o, 0.0, 0.0).range()
    }

    fn lt2(&self, o: &Affine) -> bool {
        // Two doubles: the f64 comparison itself (their difference, outward
        // rounded, would leave `0 < 0` open).
        if self.is_point() && o.is_point() {
            return self.c < o.c;
        }
        if let (Some(x), Some(y)) = (self.exact_hull(), o.exact_hull()) {
            if x.1 < y.0 {
                return true;
            }
            if x.0 >= y.1 {
                return false;
            }
        }
        let (l, u) = self.diff_range(o);
        if l.is_nan() {
            decide_order(self, o, true)
        } else if u < 0.0 {
            true
        } else if l >= 0.0 {
            false
        } else {
            decide_order(self, o, true)
        }
    }
    fn le2(&self, o: &Affine) -> bool {
        if self.is_point() && o.is_point() {
            return self.c <= o.c;
        }
        if let (Some(x), Some(y)) = (self.exact_hull(), o.exact_hull()) {
            if x.1 <= y.0 {
                return true;
            }
            if x.0 > y.1 {
                return false;
            }
        }
        let (l, u) = self.diff_range(o);
        if l.is_nan() {
            decide_order(self, o, false)
        } else if u <= 0.0 {
            true
        } else if l > 0.0 {
            false
        } else {
            decide_order(self, o, false)
        }
    }

    /// Join with another path's value: the linear part of `self`, a band
    /// covering both.
    pub fn join(self, o: Affine) -> Affine {
        if self.may_be_nan() || o.may_be_nan() || !self.is_finite_form() || !o.is_finite_form() {
            return Affine::anything();
        }
        // o = self.L + (o - self.L): the second part's range.
        let lin = Affine::new(0.0, self.a, 0.0);
        let (ol, oh) = Affine::combine(1.0, &o, -1.0, &lin, 0.0, 0.0).range();
        // No bound (the difference overflows): f64::min/max would drop the NaN.
        if ol.is_nan() || oh.is_nan() {
            return Affine::anything();
        }
        let (sl, sh) = (next_down(self.c - self.r), next_up(self.c + self.r));
        let (lo, hi) = (ol.min(sl), oh.max(sh));
        let band = Affine::from_interval(Interval::new(lo, hi));
        Affine::new(band.c, self.a, band.r)
    }

    /// `max` (`Extremum::Max`) or `min` of the two `f64` values: one of
    /// them, no rounding (where they are equal, either). With paths kept
    /// apart, where the box leaves it open:
    /// * decided by the region or the path's order: the operand;
    /// * an operand the result of such an extremum already (a running
    ///   maximum over rows, `m = m.max(t)`): the relaxation, a new value
    ///   known to be at least (at most) each operand ([`order`]): one path
    ///   instead of one per operand that can be the largest;
    /// * otherwise a decision of the script, each side the operand exactly.
    ///
    /// A decided operand is ordered against the other one, so it keeps the
    /// other as a bound.
    fn extremum(self, o: Affine, kind: Extremum) -> Affine {
        if self.may_be_nan() || o.may_be_nan() {
            return Affine::anything();
        }
        let larger = kind == Extremum::Max;
        let (l, u) = self.diff_range(&o);
        if l.is_nan() {
            return Affine::anything();
        }
        if l >= 0.0 || u <= 0.0 {
            return self.pick(o, kind, l >= 0.0);
        }
        if !(self.is_finite_form() && o.is_finite_form()) {
            let (x, y) = (self.to_interval(), o.to_interval());
            return Affine::from_interval(if larger { x.max(y) } else { x.min(y) });
        }
        if !keeping() {
            return self.relaxed(o, kind, (l, u));
        }
        let running = PATH.with(|p| {
            p.borrow()
                .as_ref()
                .is_some_and(|k| k.known.is(kind, &self) || k.known.is(kind, &o))
        });
        // (No LPs on the order: an extremum over a table asks once per row.)
        let below = by_order(&o, &self, false, 0)
            .or_else(|| by_order(&self, &o, false, 0).map(|_| false))
            .or_else(|| {
                if running {
                    None
                } else {
                    by_region(&o, &self, false)
                }
            });
        if let Some(b) = below {
            return self.pick(o, kind, b);
        }
        if running {
            let v = self.relaxed(o, kind, (l, u));
            with_known(|k| k.extremum(kind, &self, &o, &v));
            return v;
        }
        let b = scripted(&o, &self);
        self.pick(o, kind, b)
    }

    /// The operand that `max` (`min`) returns where `o <= self` (`below`)
    /// or `o > self` on the path's states; the order is remembered.
    fn pick(self, o: Affine, kind: Extremum, below: bool) -> Affine {
        learn(&o, &self, below);
        let v = if below == (kind == Extremum::Max) {
            self
        } else {
            o
        };
        with_known(|k| k.result(kind, &v));
        v
    }

    /// An enclosure of `max` (`min`) of two finite forms on the whole box
    /// where it is open (`x - y` in `[l, u]`, `l < 0 < u`): `max = y +
    /// relu(d)` for `d = x - y`, and `relu(d) - λ d` lies in `[0, max(-λ l,
    /// (1 - λ) u)]` for any `λ` in `[0, 1]`; `min(x, y) = -max(-x, -y)`.
    fn relaxed(self, o: Affine, kind: Extremum, (l, u): (f64, f64)) -> Affine {
        if kind == Extremum::Min {
            return -((-self).relaxed(-o, Extremum::Max, (-u, -l)));
        }
        let lambda = (u / (u - l)).clamp(0.0, 1.0);
        let mu = up_mul(lambda, -l).max(up_mul(next_up(1.0 - lambda), u));
        let d = Affine::combine(1.0, &self, -1.0, &o, 0.0, 0.0);
        let half = next_up(mu / 2.0);
        Affine::combine(1.0, &o, lambda, &d, half, half)
    }
}

impl PartialEq for Affine {
    fn eq(&self, o: &Affine) -> bool {
        if self.is_point() && o.is_point() {
            return self.c == o.c;
        }
        let (l, u) = self.diff_range(o);
        if !l.is_nan() && (l > 0.0 || u < 0.0) {
            return false;
        }
        let equal = interval::decide();
        if equal {
            record(self, o, Sign::Zero);
        }
        equal
    }
}

impl PartialOrd for Affine {
    fn partial_cmp(&self, o: &Affine) -> Option<std::cmp::Ordering> {
        use std::cmp::Ordering::*;
        if self.is_point() && o.is_point() {
            return self
                .c
                .partial_cmp(&o.c)
                .or_else(|| interval::ambiguous_ordering());
        }
        let (l, u) = self.diff_range(o);
        if !l.is_nan() {
            if u < 0.0 {
                return Some(Less);
            }
            if l > 0.0 {
                return Some(Greater);
            }
        }
        interval::ambiguous_ordering()
    }
    // Each outcome orders the two values on the path's states ([`order`]).
    fn lt(&self, o: &Affine) -> bool {
        let r = self.lt2(o);
        learn(self, o, r);
        r
    }
    fn le(&self, o: &Affine) -> bool {
        let r = self.le2(o);
        learn(self, o, r);
        r
    }
    fn gt(&self, o: &Affine) -> bool {
        o.lt(self)
    }
    fn ge(&self, o: &Affine) -> bool {
        o.le(self)
    }
}

impl Add for Affine {
    type Output = Affine;
    fn add(self, o: Affine) -> Affine {
        if self.is_point() && o.is_point() {
            return Affine::point(self.c + o.c);
        }
        Affine::combine(1.0, &self, 1.0, &o, 0.0, 0.0).rounded()
    }
}
impl Sub for Affine {
    type Output = Affine;
    fn sub(self, o: Affine) -> Affine {
        if self.is_point() && o.is_point() {
            return Affine::point(self.c - o.c);
        }
        Affine::combine(1.0, &self, -1.0, &o, 0.0, 0.0).rounded()
    }
}
impl Mul for Affine {
    type Output = Affine;
    fn mul(self, o: Affine) -> Affine {
        if self.is_point() && o.is_point() {
            return Affine::point(self.c * o.c);
        }
        // Zero times a finite value is a zero in f64 (its sign only matters
        // to a division, which a range holding 0 makes anything).
        let finite = |x: &Affine| x.range().0.is_finite() && x.range().1.is_finite();
        if (o.is_point() && o.c == 0.0 && finite(&self))
            || (self.is_point() && self.c == 0.0 && finite(&o))
        {
            return Affine::zero();
        }
        // By a point: no remainder.
        if o.is_point() && o.c.is_finite() {
            return Affine::combine(o.c, &self, 0.0, &Affine::zero(), 0.0, 0.0).rounded();
        }
        if self.is_point() && self.c.is_finite() {
            return Affine::combine(self.c, &o, 0.0, &Affine::zero(), 0.0, 0.0).rounded();
        }
        self.mul_real(o).rounded()
    }
}
impl Div for Affine {
    type Output = Affine;
    fn div(self, o: Affine) -> Affine {
        if self.is_point() && o.is_point() {
            return Affine::point(self.c / o.c);
        }
        let (lo, hi) = o.range();
        if lo.is_nan() || !(lo > 0.0 || hi < 0.0) {
            return Affine::anything();
        }
        if o.is_point() {
            // x / p: each part divided, the rounding bounded relative to the quotient.
            let q = 1.0 / o.c;
            let rel = up_add(up_mul(4.0 * EPS, q.abs()), TINY);
            let base = Affine::combine(q, &self, 0.0, &Affine::zero(), 0.0, 0.0);
            let extra = up_mul(rel, self.spread().max(self.c.abs()) * 2.0);
            return Affine::new(base.c, base.a, up_add(base.r, extra))
                .rounded()
                .check();
        }
        self.mul_real(o.recip_real()).rounded()
    }
}
impl Affine {
    fn check(self) -> Affine {
        if self.is_finite_form() || self.may_be_nan() {
            self
        } else {
            Affine::anything()
        }
    }
}
impl Rem for Affine {
    type Output = Affine;
    fn rem(self, _: Affine) -> Affine {
        interval::unsupported("% (remainder)")
    }
}
impl Neg for Affine {
    type Output = Affine;
    fn neg(self) -> Affine {
        let mut a = self.a;
        for x in a.iter_mut() {
            *x = -*x;
        }
        Affine::new(-self.c, a, self.r)
    }
}

impl Zero for Affine {
    fn zero() -> Affine {
        Affine::point(0.0)
    }
    fn is_zero(&self) -> bool {
        *self == Affine::zero()
    }
}
impl One for Affine {
    fn one() -> Affine {
        Affine::point(1.0)
    }
}
impl Num for Affine {
    type FromStrRadixErr = num_traits::ParseFloatError;
    fn from_str_radix(s: &str, radix: u32) -> Result<Affine, Self::FromStrRadixErr> {
        Interval::from_str_radix(s, radix).map(Affine::from_interval)
    }
}
impl ToPrimitive for Affine {
    fn to_i64(&self) -> Option<i64> {
        self.to_f64().and_then(|x| x.to_i64())
    }
    fn to_u64(&self) -> Option<u64> {
        self.to_f64().and_then(|x| x.to_u64())
    }
    // The defaults go through i64/u64 (None beyond 2^64); f64's do not.
    fn to_i128(&self) -> Option<i128> {
        self.to_f64().and_then(|x| x.to_i128())
    }
    fn to_u128(&self) -> Option<u128> {
        self.to_f64().and_then(|x| x.to_u128())
    }
    fn to_f64(&self) -> Option<f64> {
        if self.is_point() {
            Some(self.c)
        } else {
            interval::unsupported("conversion of a non-degenerate enclosure to a primitive")
        }
    }
    fn to_f32(&self) -> Option<f32> {
        interval::unsupported("conversion to f32")
    }
}
impl NumCast for Affine {
    fn from<N: ToPrimitive>(n: N) -> Option<Affine> {
        n.to_f64().map(Affine::point)
    }
}

/// Through [`Interval`]: sound, without a linear part.
fn via(x: Affine, f: impl Fn(Interval) -> Interval) -> Affine {
    Affine::from_interval(f(x.to_interval()))
}

impl Float for Affine {
    fn nan() -> Affine {
        Affine::anything()
    }
    fn infinity() -> Affine {
        Affine::point(f64::INFINITY)
    }
    fn neg_infinity() -> Affine {
        Affine::point(f64::NEG_INFINITY)
    }
    fn neg_zero() -> Affine {
        Affine::point(-0.0)
    }
    fn min_value() -> Affine {
        Affine::point(f64::MIN)
    }
    fn min_positive_value() -> Affine {
        Affine::point(f64::MIN_POSITIVE)
    }
    fn epsilon() -> Affine {
        Affine::point(f64::EPSILON)
    }
    fn max_value() -> Affine {
        Affine::point(f64::MAX)
    }
    fn is_nan(self) -> bool {
        if self.may_be_nan() {
            interval::decide()
        } else {
            false
        }
    }
    fn is_infinite(self) -> bool {
        self.to_interval().is_infinite()
    }
    fn is_finite(self) -> bool {
        self.to_interval().is_finite()
    }
    fn is_normal(self) -> bool {
        self.to_interval().is_normal()
    }
    fn classify(self) -> FpCategory {
        interval::unsupported("classify")
    }
    fn floor(self) -> Affine {
        via(self, Interval::floor)
    }
    fn ceil(self) -> Affine {
        via(self, Interval::ceil)
    }
    fn round(self) -> Affine {
        via(self, Interval::round)
    }
    fn trunc(self) -> Affine {
        via(self, Interval::trunc)
    }
    fn fract(self) -> Affine {
        interval::unsupported("fract")
    }
    fn abs(self) -> Affine {
        self.extremum(-self, Extremum::Max)
    }
    fn signum(self) -> Affine {
        via(self, Interval::signum)
    }
    fn is_sign_positive(self) -> bool {
        self.to_interval().is_sign_positive()
    }
    fn is_sign_negative(self) -> bool {
        !self.is_sign_positive()
    }
    /// `f64::mul_add` rounds once; product then sum (two roundings) encloses it.
    fn mul_add(self, a: Affine, b: Affine) -> Affine {
        self * a + b
    }
    fn recip(self) -> Affine {
        Affine::one() / self
    }
    /// The products of `f64::powi` (binary powering, see [`Interval`]'s).
    fn powi(self, n: i32) -> Affine {
        if n == 0 {
            return Affine::one();
        }
        let (mut b, mut a, mut r) = (n.unsigned_abs(), self, None::<Affine>);
        loop {
            if b & 1 == 1 {
                r = Some(match r {
                    None => a,
                    Some(r) => r * a,
                });
            }
            b >>= 1;
            if b == 0 {
                break;
            }
            a = a * a;
        }
        let r = r.expect("n != 0 has a set bit");
        if n < 0 {
            r.recip()
        } else {
            r
        }
    }
    fn powf(self, _: Affine) -> Affine {
        interval::unsupported("powf")
    }
    fn sqrt(self) -> Affine {
        via(self, Interval::sqrt)
    }
    fn exp(self) -> Affine {
        interval::unsupported("exp")
    }
    fn exp2(self) -> Affine {
        interval::unsupported("exp2")
    }
    fn ln(self) -> Affine {
        interval::unsupported("ln")
    }
    fn log(self, _: Affine) -> Affine {
        interval::unsupported("log")
    }
    fn log2(self) -> Affine {
        interval::unsupported("log2")
    }
    fn log10(self) -> Affine {
        interval::unsupported("log10")
    }
    fn max(self, o: Affine) -> Affine {
        self.extremum(o, Extremum::Max)
    }
    fn min(self, o: Affine) -> Affine {
        self.extremum(o, Extremum::Min)
    }
    /// Monotone in `self`: no comparison needed (the default would compare).
    /// `f64::clamp` panics unless `lo <= hi`: so does this, where it may
    /// (decided, else split / both sides).
    fn clamp(self, lo: Affine, hi: Affine) -> Affine {
        assert!(lo <= hi, "min > max, or either was NaN (f64::clamp panics)");
        self.max(lo).min(hi)
    }
    fn abs_sub(self, o: Affine) -> Affine {
        (self - o).max(Affine::zero())
    }
    fn cbrt(self) -> Affine {
        interval::unsupported("cbrt")
    }
    /// `f64::hypot` is the C library's, without a documented error bound:
    /// `sqrt(x*x + y*y)` encloses the exact value, not necessarily libm's.
    fn hypot(self, _: Affine) -> Affine {
        interval::unsupported("hypot")
    }
    fn sin(self) -> Affine {
        interval::unsupported("sin")
    }
    fn cos(self) -> Affine {
        interval::unsupported("cos")
    }
    fn tan(self) -> Affine {
        interval::unsupported("tan")
    }
    fn asin(self) -> Affine {
        interval::unsupported("asin")
    }
    fn acos(self) -> Affine {
        interval::unsupported("acos")
    }
    fn atan(self) -> Affine {
        interval::unsupported("atan")
    }
    fn atan2(self, _: Affine) -> Affine {
        interval::unsupported("atan2")
    }
    fn sin_cos(self) -> (Affine, Affine) {
        interval::unsupported("sin_cos")
    }
    fn exp_m1(self) -> Affine {
        interval::unsupported("exp_m1")
    }
    fn ln_1p(self) -> Affine {
        interval::unsupported("ln_1p")
    }
    fn sinh(self) -> Affine {
        interval::unsupported("sinh")
    }
    fn cosh(self) -> Affine {
        interval::unsupported("cosh")
    }
    fn tanh(self) -> Affine {
        interval::unsupported("tanh")
    }
    fn asinh(self) -> Affine {
        interval::unsupported("asinh")
    }
    fn acosh(self) -> Affine {
        interval::unsupported("acosh")
    }
    fn atanh(self) -> Affine {
        interval::unsupported("atanh")
    }
    fn integer_decode(self) -> (u64, i16, i8) {
        interval::unsupported("integer_decode")
    }
    fn to_degrees(self) -> Affine {
        interval::unsupported("to_degrees")
    }
    fn to_radians(self) -> Affine {
        interval::unsupported("to_radians")
    }
}

#[cfg(test)]
mod tests;
