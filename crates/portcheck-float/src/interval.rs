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
    script: Vec<bool>,
    pos: usize,
    ambiguous: usize,
    /// The first unwind raised in this evaluation (see [`raised`]).
    raised: Option<Raised>,
}

/// An unwind portcheck started during an evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Raised {
    Ambiguous,
    Unsupported(&'static str),
}

thread_local! {
    static CTX: RefCell<Ctx> = const { RefCell::new(Ctx { mode: Mode::Split, script: Vec::new(), pos: 0, ambiguous: 0, raised: None }) };
}

/// Start an evaluation: set the mode and the decision script.
pub fn begin(mode: Mode, script: Vec<bool>) {
    CTX.with(|c| {
        let mut c = c.borrow_mut();
        c.mode = mode;
        c.script = script;
        c.pos = 0;
        c.ambiguous = 0;
        c.raised = None;
    });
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

/// An ambiguous two-way decision (shared with [`crate::affine`]).
pub(crate) fn decide() -> bool {
    let d = CTX.with(|c| {
        let mut c = c.borrow_mut();
        c.ambiguous += 1;
        match c.mode {
            Mode::Split => None,
            Mode::Enumerate => {
                if c.pos < c.script.len() {
                    let d = c.script[c.pos];
                    c.pos += 1;
                    Some(d)
                } else if c.script.len() < MAX_DECISIONS {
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
            std::panic::panic_any(Ambiguous)
        }
    }
}

/// A three-way comparison that is not decided: counted, then unwinds.
pub(crate) fn ambiguous_ordering() -> ! {
    CTX.with(|c| c.borrow_mut().ambiguous += 1);
    raise(Raised::Ambiguous);
    std::panic::panic_any(Ambiguous)
}

pub(crate) fn unsupported(op: &'static str) -> ! {
    raise(Raised::Unsupported(op));
    std::panic::panic_any(Unsupported(op))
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
mod tests {
    use super::*;

    fn contains(i: Interval, x: f64) -> bool {
        i.lo <= x && x <= i.hi
    }

    /// The interval result encloses the f64 result at sampled points of the boxes.
    #[test]
    fn encloses_f64_results() {
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 20.0 - 10.0
        };
        for _ in 0..2000 {
            let (a, b, c, d) = (rnd(), rnd(), rnd(), rnd());
            let x = Interval::new(a.min(b), a.max(b));
            let y = Interval::new(c.min(d), c.max(d));
            for t in [0.0, 0.3, 1.0] {
                let px = (x.lo + (x.hi - x.lo) * t).clamp(x.lo, x.hi);
                let py = (y.hi - (y.hi - y.lo) * t).clamp(y.lo, y.hi);
                assert!(contains(x + y, px + py));
                assert!(contains(x - y, px - py));
                assert!(contains(x * y, px * py));
                if !(y.lo <= 0.0 && y.hi >= 0.0) {
                    assert!(contains(x / y, px / py));
                }
                assert!(contains(x.min(y), px.min(py)));
                assert!(contains(x.abs().sqrt(), px.abs().sqrt()));
                assert!(contains(x.powi(2), px.powi(2)));
            }
        }
    }

    /// Split mode: `Some(answer)` if decided, `None` if it unwound as ambiguous.
    fn decided<R>(f: impl FnOnce() -> R + std::panic::UnwindSafe) -> Option<R> {
        begin(Mode::Split, vec![]);
        match std::panic::catch_unwind(f) {
            Ok(r) => Some(r),
            Err(e) => {
                assert!(e.downcast_ref::<Ambiguous>().is_some());
                None
            }
        }
    }

    /// Known answers: `[-inf, inf]` holds finite values, `[-1, 1]` and
    /// `[tiny, inf]` hold both normal and non-normal ones; end points alone
    /// do not decide (they did: `is_finite` was false on `[-inf, inf]`).
    #[test]
    fn classification_is_decided_on_the_whole_interval() {
        let inf = f64::INFINITY;
        let huge = Interval::new(-1e200, 1e200);
        let wide = huge * huge; // overflows to [-inf, inf]; 0 is a finite value in it
        assert!(wide.lo() == -inf && wide.hi() == inf);
        assert_eq!(decided(|| wide.is_finite()), None);
        assert_eq!(decided(|| wide.is_infinite()), None);
        assert_eq!(decided(|| Interval::new(-inf, 1.0).is_finite()), None);
        assert_eq!(decided(|| Interval::new(-3.0, 1.0).is_finite()), Some(true));
        assert_eq!(
            decided(|| Interval::new(-3.0, 1.0).is_infinite()),
            Some(false)
        );
        assert_eq!(decided(|| Interval::point(inf).is_finite()), Some(false));
        assert_eq!(decided(|| Interval::point(-inf).is_infinite()), Some(true));
        assert_eq!(decided(|| Interval::anything().is_finite()), None);
        // is_normal
        assert_eq!(decided(|| Interval::new(-1.0, 1.0).is_normal()), None);
        assert_eq!(decided(|| Interval::new(5e-324, inf).is_normal()), None);
        assert_eq!(decided(|| Interval::new(1.0, 2.0).is_normal()), Some(true));
        assert_eq!(
            decided(|| Interval::new(-2.0, -1.0).is_normal()),
            Some(true)
        );
        assert_eq!(
            decided(|| Interval::new(-1e-310, 1e-310).is_normal()),
            Some(false)
        );
        assert_eq!(decided(|| Interval::point(inf).is_normal()), Some(false));
        assert_eq!(decided(|| Interval::new(1.0, inf).is_normal()), None);
    }

    /// Known answer: `f64::clamp(x, 3, 0)` panics (the controller crashes);
    /// the enclosure used to be a value.
    #[test]
    fn clamp_panics_where_the_f64_one_does() {
        let x = Interval::new(1.0, 2.0);
        begin(Mode::Split, vec![]);
        let r = std::panic::catch_unwind(|| x.clamp(Interval::point(3.0), Interval::point(0.0)));
        let e = r.unwrap_err();
        assert!(
            e.downcast_ref::<Ambiguous>().is_none() && e.downcast_ref::<Unsupported>().is_none()
        );
        // Bounds that may cross: ambiguous.
        assert_eq!(
            decided(|| x.clamp(Interval::new(0.0, 3.0), Interval::point(2.0)).lo()),
            None
        );
        let c = x.clamp(Interval::point(1.5), Interval::point(1.8));
        assert!(c.lo() == 1.5 && c.hi() == 1.8);
        let a = crate::affine::inputs(&[1.0], &[2.0]);
        let r = std::panic::catch_unwind(|| {
            a[0].clamp(crate::Affine::point(3.0), crate::Affine::point(0.0))
        });
        assert!(r.unwrap_err().downcast_ref::<Ambiguous>().is_none());
    }

    /// `hypot` is libm's (no error bound): no enclosure, for both types.
    #[test]
    fn libm_functions_are_unsupported() {
        let x = Interval::new(1.0, 2.0);
        let r = std::panic::catch_unwind(|| x.hypot(x));
        assert_eq!(
            r.unwrap_err().downcast_ref::<Unsupported>(),
            Some(&Unsupported("hypot"))
        );
        let a = crate::affine::inputs(&[1.0], &[2.0]);
        let r = std::panic::catch_unwind(|| a[0].hypot(a[0]));
        assert_eq!(
            r.unwrap_err().downcast_ref::<Unsupported>(),
            Some(&Unsupported("hypot"))
        );
    }

    /// Special values: every pair of intervals with end points among
    /// signed zeros, tiny, normal, huge and infinite values; at every point
    /// of a small sample of each (end points, zeros, 1), the `f64` result
    /// lies in the interval result, or it is NaN and the interval may be NaN.
    #[test]
    fn encloses_f64_results_on_special_values() {
        let inf = f64::INFINITY;
        // Known answers: NaN at interior pairs of points (was [-inf, inf], "never NaN").
        assert!((Interval::new(0.0, inf) + Interval::new(-inf, 0.0)).may_be_nan()); // inf + -inf
        assert!((Interval::new(0.0, inf) - Interval::new(1.0, inf)).may_be_nan()); // inf - inf
        assert!((Interval::new(-1.0, 1.0) * Interval::new(1.0, inf)).may_be_nan()); // 0 * inf
        assert_eq!(
            decided(|| (Interval::new(-1.0, 1.0) * Interval::new(1.0, inf)).is_nan()),
            None
        );
        let vals = [
            -inf,
            -f64::MAX,
            -1e300,
            -3.0,
            -1.0,
            -5e-324,
            -0.0,
            0.0,
            5e-324,
            0.5,
            1.0,
            7.0,
            1e300,
            f64::MAX,
            inf,
        ];
        let mut boxes = vec![];
        for &a in &vals {
            for &b in &vals {
                if a <= b {
                    boxes.push(Interval::new(a, b));
                }
            }
        }
        let points = |i: Interval| {
            let mut p = vec![i.lo, i.hi];
            for x in [-0.0, 0.0, 1.0, -1.0] {
                if i.lo <= x && x <= i.hi {
                    p.push(x);
                }
            }
            p
        };
        let holds = |i: Interval, v: f64, what: &str| {
            if v.is_nan() {
                assert!(i.may_be_nan(), "{what}: NaN not in {i:?}");
            } else {
                assert!(
                    i.may_be_nan() || (i.lo <= v && v <= i.hi),
                    "{what}: {v:e} not in {i:?}"
                );
            }
        };
        for &x in &boxes {
            for px in points(x) {
                holds(x.abs(), px.abs(), "abs");
                holds(x.sqrt(), px.sqrt(), "sqrt");
                holds(x.floor(), px.floor(), "floor");
                holds(x.round(), px.round(), "round");
                holds(x.signum(), px.signum(), "signum");
                holds(Float::recip(x), px.recip(), "recip");
                holds(-x, -px, "neg");
                for n in [2, 3, -1, -2] {
                    holds(x.powi(n), px.powi(n), "powi");
                }
                for &y in &boxes {
                    for py in points(y) {
                        let w = format!("({px:e}, {py:e}) in {x:?}, {y:?}");
                        holds(x + y, px + py, &format!("add {w}"));
                        holds(x - y, px - py, &format!("sub {w}"));
                        holds(x * y, px * py, &format!("mul {w}"));
                        holds(x / y, px / py, &format!("div {w}"));
                        holds(x.max(y), px.max(py), &format!("max {w}"));
                        holds(x.min(y), px.min(py), &format!("min {w}"));
                        holds(x.mul_add(y, y), px.mul_add(py, py), &format!("mul_add {w}"));
                        holds(
                            x.abs_sub(y),
                            Float::abs_sub(px, py),
                            &format!("abs_sub {w}"),
                        );
                    }
                }
            }
        }
    }

    /// Known answer: a point converts to every primitive as its `f64` does
    /// (`to_i128` of 1e20 was None through the i64 default, Some in f64).
    #[test]
    fn point_conversions_match_f64() {
        for x in [1e20, -1e20, 3.7, -0.5, 1e40, -1.0] {
            let (i, a) = (Interval::point(x), crate::Affine::point(x));
            assert_eq!(i.to_i128(), x.to_i128(), "{x}");
            assert_eq!(i.to_u128(), x.to_u128(), "{x}");
            assert_eq!(a.to_i128(), x.to_i128(), "{x}");
            assert_eq!(a.to_u128(), x.to_u128(), "{x}");
            assert_eq!(i.to_i64(), x.to_i64());
            assert_eq!(i.to_u32(), x.to_u32());
            assert_eq!(i.to_i8(), x.to_i8());
            assert_eq!(a.to_usize(), x.to_usize());
        }
    }

    /// powi at random points of random intervals, exponents -40..=40: the
    /// `f64` result (binary powering) lies in the enclosure.
    #[test]
    fn powi_encloses_f64_powi() {
        let mut seed = 5u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..20000 {
            let (a, b) = (rnd() * 4.0 - 2.0, rnd() * 4.0 - 2.0);
            let x = if rnd() < 0.3 {
                Interval::point(a)
            } else {
                Interval::new(a.min(b), a.max(b))
            };
            let t = rnd();
            let p = (x.lo + (x.hi - x.lo) * t).clamp(x.lo, x.hi);
            let n = (rnd() * 81.0) as i32 - 40;
            let v = std::hint::black_box(p).powi(std::hint::black_box(n));
            let e = x.powi(n);
            let a = crate::affine::inputs(&[x.lo], &[x.hi])[0].powi(n);
            let (alo, ahi) = a.range();
            assert!(
                e.may_be_nan() || (e.lo <= v && v <= e.hi),
                "{p:e}^{n} = {v:e} not in {e:?}"
            );
            assert!(
                a.may_be_nan() || (alo <= v && v <= ahi),
                "{p:e}^{n} = {v:e} not in [{alo:e}, {ahi:e}]"
            );
        }
        // Even powers of an interval holding 0 stay >= 0 (up to the outward ulp).
        let e = Interval::new(-1.0, 2.0).powi(4);
        assert!(e.lo() > -1e-300 && e.hi() >= 16.0);
    }

    #[test]
    fn rounding_is_outward() {
        let third = Interval::one() / Interval::point(3.0);
        assert!(third.lo < 1.0 / 3.0 && third.hi > 1.0 / 3.0);
        assert!((Interval::point(0.0) / Interval::new(-1.0, 1.0)).may_be_nan());
    }

    #[test]
    fn ambiguous_comparisons_never_pick_a_side() {
        let x = Interval::new(1.0, 3.0);
        begin(Mode::Split, vec![]);
        assert!(x < Interval::point(4.0));
        assert!(!(x < Interval::point(0.5)));
        let r = std::panic::catch_unwind(|| x < Interval::point(2.0));
        let payload = r.unwrap_err();
        assert!(payload.downcast_ref::<Ambiguous>().is_some());
        assert_eq!(end().1, 1);
        // Enumerate: both sides, in depth-first order.
        let mut seen = vec![];
        let mut script = Some(vec![]);
        while let Some(s) = script {
            begin(Mode::Enumerate, s);
            let a = x < Interval::point(2.0);
            let b = x > Interval::point(2.5);
            seen.push((a, b));
            script = next_script(end().0);
        }
        assert_eq!(
            seen,
            [(false, false), (false, true), (true, false), (true, true)]
        );
    }
}
