//! Unit tests of `interval`.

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
/// the enclosure must not be a value.
#[test]
fn clamp_panics_where_the_f64_one_does() {
    let x = Interval::new(1.0, 2.0);
    begin(Mode::Split, vec![]);
    let r = std::panic::catch_unwind(|| x.clamp(Interval::point(3.0), Interval::point(0.0)));
    let e = r.unwrap_err();
    assert!(e.downcast_ref::<Ambiguous>().is_none() && e.downcast_ref::<Unsupported>().is_none());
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

#[test]
fn settled_answers_only_what_the_enclosures_decide_and_leaves_the_script_alone() {
    let (a, b) = (Interval::new(0.0, 1.0), Interval::new(2.0, 3.0));
    begin(Mode::Enumerate, vec![true]);
    assert_eq!(settled(|| a < b), Some(true));
    // Overlapping: open, and no decision of the script is taken or counted.
    assert_eq!(settled(|| a < Interval::new(0.5, 2.0)), None);
    assert_eq!(decisions(), 0);
    assert_eq!(raised(), None);
    // The script's first decision is still there for the run itself.
    assert!(a < Interval::new(0.5, 2.0));
    assert_eq!(decisions(), 1);
    let (_, ambiguous) = end();
    assert_eq!(ambiguous, 1);
}
