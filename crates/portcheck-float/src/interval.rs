//! A sound interval type for `f64` code.
//!
//! Every operation rounds to nearest and then moves each end point one ulp
//! outward, so the result contains the exact real result, and hence also the
//! rounded `f64` result of the same operation on any inputs from the operand
//! intervals (rounding to nearest is monotone and the end points are
//! representable). By induction, the value an `f64` run of straight-line
//! code computes at any point of the input box lies in the interval result.
//!
//! An interval whose end points are NaN means "any value, NaN included"
//! (0 * inf, division by an interval containing 0, ...); it propagates.
//!
//! **Comparisons.** `a < b` on intervals is decided only when it has the
//! same outcome for every pair of points. Otherwise it is *ambiguous*. In
//! [`Mode::Split`] (the default) an ambiguous comparison counts itself and
//! unwinds with the marker [`Ambiguous`]: the evaluation has no result and the
//! branch-and-bound splits the box. In [`Mode::Enumerate`] the evaluator
//! follows a *script* of decisions, one per ambiguous comparison, and the
//! driver runs every script (both sides of every ambiguous comparison): each
//! concrete point follows one of those paths and its value lies in that
//! path's enclosure, so the union over paths encloses the box. No branch is
//! ever picked silently. Three-way comparisons (`partial_cmp`) and
//! conversions to primitives of non-degenerate intervals are not
//! enumerable: they unwind ([`Ambiguous`] / [`Unsupported`]).
//!
//! Transcendental functions and `hypot` are [`Unsupported`] (their `f64`
//! implementations are libm's, not correctly rounded, so no sound enclosure
//! without a libm error bound); `sqrt` and `mul_add` are correctly rounded
//! by IEEE 754 and supported.

use num_traits::{Float, Num, NumCast, One, ToPrimitive, Zero};
use std::cell::RefCell;
use std::num::FpCategory;
use std::ops::{Add, Div, Mul, Neg, Rem, Sub};

/// A closed interval `[lo, hi]` of reals (NaN end points: anything).
#[derive(Debug, Clone, Copy)]
pub struct Interval {
    lo: f64,
    hi: f64,
}

/// Unwind payload: a comparison was ambiguous on the box.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ambiguous;

/// Unwind payload: an operation without a sound interval version.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Unsupported(pub &'static str);

/// How ambiguous comparisons are handled (thread-local, see module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Split,
    Enumerate,
}

/// Most ambiguous comparisons on one path that [`Mode::Enumerate`] follows.
pub const MAX_DECISIONS: usize = 12;

struct Ctx {
    mode: Mode,
    /// Most decisions on one path ([`MAX_DECISIONS`] unless [`begin_limited`]).
    limit: usize,
    script: Vec<bool>,
    pos: usize,
    ambiguous: usize,
    /// The first unwind raised in this evaluation (see [`raised`]).
    raised: Option<Raised>,
    /// Inside [`settled`]: an ambiguous comparison is noted, not decided.
    probing: bool,
    probed: bool,
}

/// An unwind portcheck started during an evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Raised {
    Ambiguous,
    Unsupported(&'static str),
}

thread_local! {
    static CTX: RefCell<Ctx> = const { RefCell::new(Ctx { mode: Mode::Split, limit: MAX_DECISIONS, script: Vec::new(), pos: 0, ambiguous: 0, raised: None, probing: false, probed: false }) };
}

/// Start an evaluation: set the mode and the decision script.
pub fn begin(mode: Mode, script: Vec<bool>) {
    begin_limited(mode, script, MAX_DECISIONS)
}

/// [`begin`] with at most `limit` decisions per path (for runs that keep
/// paths apart, whose number of paths is bounded by other means).
pub fn begin_limited(mode: Mode, script: Vec<bool>, limit: usize) {
    CTX.with(|c| {
        let mut c = c.borrow_mut();
        c.mode = mode;
        c.limit = limit;
        c.script = script;
        c.pos = 0;
        c.ambiguous = 0;
        c.raised = None;
    });
}

/// The mode of the evaluation under way.
pub fn mode() -> Mode {
    CTX.with(|c| c.borrow().mode)
}

/// The first [`Ambiguous`] / [`Unsupported`] unwind of the evaluation, if
/// any. An evaluation that returns a value although one was raised caught
/// it (`catch_unwind` in the controller, e.g. a fall-back command): that
/// value is not an enclosure of the `f64` run, which took a branch.
pub fn raised() -> Option<Raised> {
    CTX.with(|c| c.borrow().raised)
}

fn raise(r: Raised) {
    CTX.with(|c| {
        let mut c = c.borrow_mut();
        c.raised = c.raised.or(Some(r));
    });
}

/// Comparisons decided by the script so far in this evaluation: code that
/// learns something from a decision (a path constraint) reads it before
/// and after a comparison.
pub fn decisions() -> usize {
    CTX.with(|c| c.borrow().pos)
}

/// `f()` when every comparison in it is decided without the script (the
/// enclosures alone settle it), else `None`. Nothing of the evaluation's
/// script, counts or raised unwinds changes: code can ask whether a
/// comparison is already settled before it chooses how to treat it.
pub fn settled<R>(f: impl FnOnce() -> R) -> Option<R> {
    let outer = CTX.with(|c| {
        let mut c = c.borrow_mut();
        let saved = (c.probing, c.probed, c.ambiguous, c.raised);
        c.probing = true;
        c.probed = false;
        saved
    });
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    let ours = r
        .as_ref()
        .err()
        .is_none_or(|e| e.downcast_ref::<Ambiguous>().is_some());
    let probed = CTX.with(|c| {
        let mut c = c.borrow_mut();
        let probed = c.probed;
        (c.probing, c.probed, c.ambiguous) = (outer.0, outer.1, outer.2);
        // Another unwind (unsupported, a panic) goes on as it would have.
        if ours {
            c.raised = outer.3;
        }
        probed
    });
    match r {
        Ok(r) if !probed => Some(r),
        Ok(_) => None,
        Err(_) if ours => None,
        Err(e) => std::panic::resume_unwind(e),
    }
}

/// After an evaluation: the decisions taken and how many comparisons were ambiguous.
pub fn end() -> (Vec<bool>, usize) {
    CTX.with(|c| {
        let c = c.borrow_mut();
        let script = c.script[..c.pos.min(c.script.len())].to_vec();
        (script, c.ambiguous)
    })
}

/// The next script after `taken` in depth-first order (`false` before
/// `true`), or `None` when every path has been run.
pub fn next_script(mut taken: Vec<bool>) -> Option<Vec<bool>> {
    while let Some(last) = taken.pop() {
        if !last {
            taken.push(true);
            return Some(taken);
        }
    }
    None
}

/// Inside [`settled`]: decisions are probes, not steps of the path.
pub(crate) fn probing() -> bool {
    CTX.with(|c| c.borrow().probing)
}

/// An ambiguous two-way decision (shared with [`crate::affine`]).
pub(crate) fn decide() -> bool {
    let d = CTX.with(|c| {
        let mut c = c.borrow_mut();
        if c.probing {
            c.probed = true;
            return Some(false);
        }
        c.ambiguous += 1;
        match c.mode {
            Mode::Split => None,
            Mode::Enumerate => {
                if c.pos < c.script.len() {
                    let d = c.script[c.pos];
                    c.pos += 1;
                    Some(d)
                } else if c.script.len() < c.limit {
                    c.script.push(false);
                    c.pos += 1;
                    Some(false)
                } else {
                    None
                }
            }
        }
    });
    match d {
        Some(d) => d,
        None => {
            raise(Raised::Ambiguous);
            unwind(Ambiguous)
        }
    }
}

/// A three-way comparison that is not decided: counted, then unwinds.
pub(crate) fn ambiguous_ordering() -> ! {
    if probing() {
        unwind(Ambiguous)
    }
    CTX.with(|c| c.borrow_mut().ambiguous += 1);
    raise(Raised::Ambiguous);
    unwind(Ambiguous)
}

/// Unwind without the panic hook: these are answers of the evaluation, not
/// failures, and must not print a panic message (in-process evaluators
/// such as the goto evaluator have no hook of their own).
fn unwind<P: std::any::Any + Send>(payload: P) -> ! {
    std::panic::resume_unwind(Box::new(payload))
}

pub(crate) fn unsupported(op: &'static str) -> ! {
    raise(Raised::Unsupported(op));
    unwind(Unsupported(op))
}

/// Next representable value toward +inf (NaN and +inf unchanged).
pub fn next_up(x: f64) -> f64 {
    if x.is_nan() || x == f64::INFINITY {
        return x;
    }
    if x == 0.0 {
        return f64::from_bits(1);
    }
    let b = x.to_bits();
    f64::from_bits(if x > 0.0 { b + 1 } else { b - 1 })
}

/// Next representable value toward -inf.
pub fn next_down(x: f64) -> f64 {
    -next_up(-x)
}

impl Interval {
    /// `[lo, hi]`; panics unless `lo <= hi` (use NaN end points for "anything").
    pub fn new(lo: f64, hi: f64) -> Interval {
        assert!(lo <= hi, "interval [{lo}, {hi}] is empty");
        Interval { lo, hi }
    }
    pub fn point(x: f64) -> Interval {
        Interval { lo: x, hi: x }
    }
    /// Any value, NaN included.
    pub fn anything() -> Interval {
        Interval {
            lo: f64::NAN,
            hi: f64::NAN,
        }
    }
    pub fn lo(&self) -> f64 {
        self.lo
    }
    pub fn hi(&self) -> f64 {
        self.hi
    }
    /// May the value be NaN?
    pub fn may_be_nan(&self) -> bool {
        self.lo.is_nan() || self.hi.is_nan()
    }
    fn is_point(&self) -> bool {
        !self.may_be_nan() && self.lo == self.hi
    }
    /// Outward-rounded `[lo, hi]` from round-to-nearest end points.
    fn outward(lo: f64, hi: f64) -> Interval {
        if lo.is_nan() || hi.is_nan() {
            return Interval::anything();
        }
        Interval {
            lo: next_down(lo),
            hi: next_up(hi),
        }
    }
    fn hull(values: [f64; 4]) -> Interval {
        if values.iter().any(|v| v.is_nan()) {
            return Interval::anything();
        }
        let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Interval::outward(lo, hi)
    }
    /// Monotone non-decreasing `f` applied to the end points (exact `f`).
    fn monotone(self, f: impl Fn(f64) -> f64) -> Interval {
        if self.may_be_nan() {
            return self;
        }
        Interval {
            lo: f(self.lo),
            hi: f(self.hi),
        }
    }
    /// The decided truth of "every x < every y" / "no x < y", else a decision.
    fn lt2(self, o: Interval) -> bool {
        if self.may_be_nan() || o.may_be_nan() {
            return decide();
        }
        if self.hi < o.lo {
            true
        } else if self.lo >= o.hi {
            false
        } else {
            decide()
        }
    }
    fn le2(self, o: Interval) -> bool {
        if self.may_be_nan() || o.may_be_nan() {
            return decide();
        }
        if self.hi <= o.lo {
            true
        } else if self.lo > o.hi {
            false
        } else {
            decide()
        }
    }
    /// A property of the value that is decided on the whole interval, or a decision.
    fn all_or_none(self, f: impl Fn(f64) -> bool) -> bool {
        if self.may_be_nan() {
            return decide();
        }
        let (a, b) = (f(self.lo), f(self.hi));
        if a == b {
            a
        } else {
            decide()
        }
    }
}

impl PartialEq for Interval {
    fn eq(&self, o: &Interval) -> bool {
        if self.is_point() && o.is_point() {
            return self.lo == o.lo;
        }
        if !self.may_be_nan() && !o.may_be_nan() && (self.hi < o.lo || o.hi < self.lo) {
            return false;
        }
        decide()
    }
}

impl PartialOrd for Interval {
    fn partial_cmp(&self, o: &Interval) -> Option<std::cmp::Ordering> {
        use std::cmp::Ordering::*;
        if !self.may_be_nan() && !o.may_be_nan() {
            if self.hi < o.lo {
                return Some(Less);
            }
            if self.lo > o.hi {
                return Some(Greater);
            }
            if self.is_point() && o.is_point() {
                return Some(Equal);
            }
        }
        ambiguous_ordering()
    }
    fn lt(&self, o: &Interval) -> bool {
        self.lt2(*o)
    }
    fn le(&self, o: &Interval) -> bool {
        self.le2(*o)
    }
    fn gt(&self, o: &Interval) -> bool {
        o.lt2(*self)
    }
    fn ge(&self, o: &Interval) -> bool {
        o.le2(*self)
    }
}

// The end-point formulas pair `lo` with `lo` (add) or `lo` with `hi`
// (sub): `inf + -inf`, `inf - inf` and `0 * inf` at other pairs of points
// give NaN in the `f64` run that the end points do not show.
impl Add for Interval {
    type Output = Interval;
    fn add(self, o: Interval) -> Interval {
        let inf = f64::INFINITY;
        if (self.hi == inf && o.lo == -inf) || (self.lo == -inf && o.hi == inf) {
            return Interval::anything();
        }
        Interval::outward(self.lo + o.lo, self.hi + o.hi)
    }
}
impl Sub for Interval {
    type Output = Interval;
    fn sub(self, o: Interval) -> Interval {
        let inf = f64::INFINITY;
        if (self.hi == inf && o.hi == inf) || (self.lo == -inf && o.lo == -inf) {
            return Interval::anything();
        }
        Interval::outward(self.lo - o.hi, self.hi - o.lo)
    }
}
impl Mul for Interval {
    type Output = Interval;
    fn mul(self, o: Interval) -> Interval {
        let zero_inf = |x: Interval, y: Interval| {
            x.lo <= 0.0 && x.hi >= 0.0 && (y.lo.is_infinite() || y.hi.is_infinite())
        };
        if zero_inf(self, o) || zero_inf(o, self) {
            return Interval::anything();
        }
        // Zero times a finite value is exactly zero (in f64 and in the reals).
        let zero = |x: Interval, y: Interval| x.is_point() && x.lo == 0.0 && !y.may_be_nan();
        if zero(self, o) || zero(o, self) {
            return Interval::point(0.0);
        }
        Interval::hull([
            self.lo * o.lo,
            self.lo * o.hi,
            self.hi * o.lo,
            self.hi * o.hi,
        ])
    }
}
impl Div for Interval {
    type Output = Interval;
    fn div(self, o: Interval) -> Interval {
        if o.may_be_nan() || (o.lo <= 0.0 && o.hi >= 0.0) {
            return Interval::anything();
        }
        Interval::hull([
            self.lo / o.lo,
            self.lo / o.hi,
            self.hi / o.lo,
            self.hi / o.hi,
        ])
    }
}
impl Rem for Interval {
    type Output = Interval;
    fn rem(self, _: Interval) -> Interval {
        unsupported("% (remainder)")
    }
}
impl Neg for Interval {
    type Output = Interval;
    fn neg(self) -> Interval {
        Interval {
            lo: -self.hi,
            hi: -self.lo,
        }
    }
}

impl Zero for Interval {
    fn zero() -> Interval {
        Interval::point(0.0)
    }
    fn is_zero(&self) -> bool {
        *self == Interval::zero()
    }
}
impl One for Interval {
    fn one() -> Interval {
        Interval::point(1.0)
    }
}
impl Num for Interval {
    type FromStrRadixErr = num_traits::ParseFloatError;
    fn from_str_radix(s: &str, radix: u32) -> Result<Interval, Self::FromStrRadixErr> {
        // Parsing rounds to nearest: widen so the real number is enclosed.
        let x = <f64 as Num>::from_str_radix(s, radix)?;
        Ok(Interval::outward(x, x))
    }
}
impl ToPrimitive for Interval {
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
    /// Only a degenerate interval has one `f64` value; anything else would
    /// leave the enclosure.
    fn to_f64(&self) -> Option<f64> {
        if self.is_point() {
            Some(self.lo)
        } else {
            unsupported("conversion of a non-degenerate interval to a primitive")
        }
    }
    fn to_f32(&self) -> Option<f32> {
        unsupported("conversion to f32")
    }
}
impl NumCast for Interval {
    fn from<N: ToPrimitive>(n: N) -> Option<Interval> {
        n.to_f64().map(Interval::point)
    }
}

impl Float for Interval {
    fn nan() -> Interval {
        Interval::anything()
    }
    fn infinity() -> Interval {
        Interval::point(f64::INFINITY)
    }
    fn neg_infinity() -> Interval {
        Interval::point(f64::NEG_INFINITY)
    }
    fn neg_zero() -> Interval {
        Interval::point(-0.0)
    }
    fn min_value() -> Interval {
        Interval::point(f64::MIN)
    }
    fn min_positive_value() -> Interval {
        Interval::point(f64::MIN_POSITIVE)
    }
    fn epsilon() -> Interval {
        Interval::point(f64::EPSILON)
    }
    fn max_value() -> Interval {
        Interval::point(f64::MAX)
    }
    fn is_nan(self) -> bool {
        if self.may_be_nan() {
            decide()
        } else {
            false
        }
    }
    /// The end points alone do not decide these: `[-inf, inf]` holds finite
    /// values, `[-1, 1]` holds 0 (not normal). Decided only when the whole
    /// interval lies in one class.
    fn is_infinite(self) -> bool {
        !self.is_finite()
    }
    fn is_finite(self) -> bool {
        if self.may_be_nan() {
            return decide();
        }
        if self.lo.is_finite() && self.hi.is_finite() {
            true
        } else if self.lo == self.hi {
            false // a single infinity
        } else {
            decide()
        }
    }
    fn is_normal(self) -> bool {
        if self.may_be_nan() {
            return decide();
        }
        let (m, big) = (f64::MIN_POSITIVE, f64::MAX);
        if (m <= self.lo && self.hi <= big) || (-big <= self.lo && self.hi <= -m) {
            true
        } else if (-m < self.lo && self.hi < m) || (self.lo == self.hi && self.lo.is_infinite()) {
            false
        } else {
            decide()
        }
    }
    fn classify(self) -> FpCategory {
        unsupported("classify")
    }
    fn floor(self) -> Interval {
        self.monotone(f64::floor)
    }
    fn ceil(self) -> Interval {
        self.monotone(f64::ceil)
    }
    fn round(self) -> Interval {
        self.monotone(f64::round)
    }
    fn trunc(self) -> Interval {
        self.monotone(f64::trunc)
    }
    fn fract(self) -> Interval {
        unsupported("fract")
    }
    fn abs(self) -> Interval {
        if self.may_be_nan() || self.lo >= 0.0 {
            self
        } else if self.hi <= 0.0 {
            -self
        } else {
            Interval {
                lo: 0.0,
                hi: (-self.lo).max(self.hi),
            }
        }
    }
    /// A zero in the interval may be +0 or -0 in the `f64` run (the sign of
    /// `min(0.0, -0.0)` is unspecified): sign questions about it are open.
    fn signum(self) -> Interval {
        if self.may_be_nan() {
            return self;
        }
        if self.lo <= 0.0 && self.hi >= 0.0 {
            return Interval::new(-1.0, 1.0);
        }
        Interval::point(self.lo.signum())
    }
    fn is_sign_positive(self) -> bool {
        if !self.may_be_nan() && self.lo <= 0.0 && self.hi >= 0.0 {
            return decide();
        }
        self.all_or_none(f64::is_sign_positive)
    }
    fn is_sign_negative(self) -> bool {
        !self.is_sign_positive()
    }
    /// `f64::mul_add` rounds once; the outward product then sum encloses it.
    fn mul_add(self, a: Interval, b: Interval) -> Interval {
        self * a + b
    }
    fn recip(self) -> Interval {
        Interval::one() / self
    }
    /// `f64::powi` is `llvm.powi`: binary powering (compiler-rt's
    /// `__powidf2`, and LLVM's expansion for a constant `n`: `r *= a` for
    /// each set bit, `a *= a` in between), then `1 / r` for `n < 0`. The
    /// same products, each enclosed, enclose that `f64` result by induction
    /// (a different order of roundings would not, in principle).
    fn powi(self, n: i32) -> Interval {
        if n == 0 {
            return Interval::one();
        }
        // x * x = |x| * |x| exactly, and the square of an interval is >= 0.
        let sqr = |a: Interval| a.abs() * a.abs();
        let (mut b, mut a, mut r) = (n.unsigned_abs(), self, None::<Interval>);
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
            a = sqr(a);
        }
        let r = r.expect("n != 0 has a set bit");
        if n < 0 {
            r.recip()
        } else {
            r
        }
    }
    fn powf(self, _: Interval) -> Interval {
        unsupported("powf")
    }
    fn sqrt(self) -> Interval {
        if self.may_be_nan() || self.lo < 0.0 {
            return Interval::anything();
        }
        Interval {
            lo: next_down(self.lo.sqrt()).max(0.0),
            hi: next_up(self.hi.sqrt()),
        }
    }
    fn exp(self) -> Interval {
        unsupported("exp")
    }
    fn exp2(self) -> Interval {
        unsupported("exp2")
    }
    fn ln(self) -> Interval {
        unsupported("ln")
    }
    fn log(self, _: Interval) -> Interval {
        unsupported("log")
    }
    fn log2(self) -> Interval {
        unsupported("log2")
    }
    fn log10(self) -> Interval {
        unsupported("log10")
    }
    fn max(self, o: Interval) -> Interval {
        if self.may_be_nan() || o.may_be_nan() {
            return Interval::anything();
        }
        Interval {
            lo: self.lo.max(o.lo),
            hi: self.hi.max(o.hi),
        }
    }
    fn min(self, o: Interval) -> Interval {
        if self.may_be_nan() || o.may_be_nan() {
            return Interval::anything();
        }
        Interval {
            lo: self.lo.min(o.lo),
            hi: self.hi.min(o.hi),
        }
    }
    /// Monotone in `self`: no comparison needed (the default would compare).
    /// `f64::clamp` panics unless `lo <= hi`: so does this, where it may
    /// (decided, else split / both sides).
    fn clamp(self, lo: Interval, hi: Interval) -> Interval {
        assert!(lo <= hi, "min > max, or either was NaN (f64::clamp panics)");
        self.max(lo).min(hi)
    }
    fn abs_sub(self, o: Interval) -> Interval {
        (self - o).max(Interval::zero())
    }
    fn cbrt(self) -> Interval {
        unsupported("cbrt")
    }
    /// `f64::hypot` is the C library's, without a documented error bound:
    /// `sqrt(x*x + y*y)` encloses the exact value, not necessarily libm's.
    fn hypot(self, _: Interval) -> Interval {
        unsupported("hypot")
    }
    fn sin(self) -> Interval {
        unsupported("sin")
    }
    fn cos(self) -> Interval {
        unsupported("cos")
    }
    fn tan(self) -> Interval {
        unsupported("tan")
    }
    fn asin(self) -> Interval {
        unsupported("asin")
    }
    fn acos(self) -> Interval {
        unsupported("acos")
    }
    fn atan(self) -> Interval {
        unsupported("atan")
    }
    fn atan2(self, _: Interval) -> Interval {
        unsupported("atan2")
    }
    fn sin_cos(self) -> (Interval, Interval) {
        unsupported("sin_cos")
    }
    fn exp_m1(self) -> Interval {
        unsupported("exp_m1")
    }
    fn ln_1p(self) -> Interval {
        unsupported("ln_1p")
    }
    fn sinh(self) -> Interval {
        unsupported("sinh")
    }
    fn cosh(self) -> Interval {
        unsupported("cosh")
    }
    fn tanh(self) -> Interval {
        unsupported("tanh")
    }
    fn asinh(self) -> Interval {
        unsupported("asinh")
    }
    fn acosh(self) -> Interval {
        unsupported("acosh")
    }
    fn atanh(self) -> Interval {
        unsupported("atanh")
    }
    fn integer_decode(self) -> (u64, i16, i8) {
        unsupported("integer_decode")
    }
    fn to_degrees(self) -> Interval {
        unsupported("to_degrees")
    }
    fn to_radians(self) -> Interval {
        unsupported("to_radians")
    }
}

#[cfg(test)]
mod tests;
