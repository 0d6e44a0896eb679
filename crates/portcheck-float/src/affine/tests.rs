//! Unit tests of `affine`.

use super::*;
use crate::interval::{begin, end, Ambiguous, Mode};

fn rng(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*seed >> 11) as f64 / (1u64 << 53) as f64
}

/// A program mixing every supported kind of operation.
fn program<T: Float>(x: T, y: T, z: T) -> T {
    let k = |v: f64| T::from(v).unwrap();
    let a = (x - y) * k(0.3) + z / k(3.0);
    let b = a * x - y.max(z) + (x * x - y).min(k(1.5) * z);
    // A divisor whose range holds 0 would be anything (sound, tested below).
    let c = b / (z + k(10.0)) + (x - z).abs();
    (c.mul_add(k(0.7), y) - k(1e-3) * x.powi(3)).clamp(k(-50.0), k(40.0))
}

/// For every sampled point of random boxes, the `f64` result lies in the
/// affine form's `l.z + [d_lo, d_hi]` and in its range.
#[test]
fn encloses_f64_results_at_every_point() {
    let mut seed = 11u64;
    for _ in 0..400 {
        let mut lo = [0.0; 3];
        let mut hi = [0.0; 3];
        for i in 0..3 {
            let (a, b) = (rng(&mut seed) * 8.0 - 4.0, rng(&mut seed) * 8.0 - 4.0);
            let w = if rng(&mut seed) < 0.2 { 1e-9 } else { 1.0 };
            lo[i] = a.min(b) * w;
            hi[i] = a.max(b) * w;
        }
        let z = inputs(&lo, &hi);
        begin(Mode::Enumerate, vec![]);
        let f = program(z[0], z[1], z[2]);
        let (r_lo, r_hi) = f.range();
        let (l, d_lo, d_hi) = f.linear().expect("finite");
        for _ in 0..50 {
            let p: Vec<f64> = (0..3)
                .map(|i| (lo[i] + (hi[i] - lo[i]) * rng(&mut seed)).clamp(lo[i], hi[i]))
                .collect();
            let v = program(p[0], p[1], p[2]);
            assert!(
                r_lo <= v && v <= r_hi,
                "{v} not in [{r_lo}, {r_hi}] at {p:?}"
            );
            // l.z + d, evaluated with intervals so that the test itself is exact.
            let mut s = Interval::new(d_lo, d_hi);
            for i in 0..3 {
                s = s + Interval::point(l[i]) * Interval::point(p[i]);
            }
            assert!(s.lo() <= v && v <= s.hi(), "{v} not in {s:?} at {p:?}");
        }
    }
}

/// Known answer: the join of two paths holds both values. With slopes
/// of opposite sign near `f64::MAX` the difference of the forms
/// overflows; a join that drops it (NaN ignored by `min`/`max`) returns
/// the first path's band, which misses the second's value.
#[test]
fn join_holds_both_paths_even_when_their_difference_overflows() {
    let z = inputs(&[0.0], &[1.0]);
    let s = z[0] * Affine::point(1.5e308);
    let o = z[0] * Affine::point(-1.5e308);
    assert!(s.is_finite_form() && o.is_finite_form());
    let j = s.join(o);
    let (lo, hi) = j.range();
    // o at x = 1 is -1.5e308, s at x = 1 is 1.5e308.
    assert!(
        j.may_be_nan() || (lo <= -1.5e308 && hi >= 1.5e308),
        "[{lo:e}, {hi:e}]"
    );
    // The ordinary case keeps the first path's slope.
    let a = z[0] * Affine::point(2.0);
    let b = z[0] * Affine::point(2.0) + Affine::point(1.0);
    let (l, d_lo, d_hi) = a.join(b).linear().unwrap();
    assert!(l == vec![2.0] && d_lo <= 0.0 && d_hi >= 1.0 && d_hi < 1.0 + 1e-9);
}

/// Special values: forms on boxes (tiny to huge) combined with each
/// other and with special constants (signed zeros, huge, infinite); at
/// the end points and the centre of the box, the `f64` result lies in
/// the form's range, or it is NaN and the form may be NaN.
#[test]
fn encloses_f64_results_on_special_values() {
    let inf = f64::INFINITY;
    let consts = [
        -inf,
        -f64::MAX,
        -1e300,
        -1.0,
        -0.0,
        0.0,
        5e-324,
        1.0,
        1e300,
        f64::MAX,
        inf,
    ];
    let boxes = [
        (-1.0, 1.0),
        (0.0, 0.0),
        (1e300, 1e308),
        (-f64::MAX, f64::MAX),
        (5e-324, 1e-300),
        (-3.0, -2.0),
    ];
    let holds = |f: Affine, v: f64, what: &str| {
        let (lo, hi) = f.range();
        if v.is_nan() {
            assert!(f.may_be_nan(), "{what}: NaN not in {f:?}");
        } else {
            assert!(
                f.may_be_nan() || (lo <= v && v <= hi),
                "{what}: {v:e} not in [{lo:e}, {hi:e}]"
            );
        }
    };
    for &(l0, h0) in &boxes {
        for &(l1, h1) in &boxes {
            let z = inputs(&[l0, l1], &[h0, h1]);
            let pts = [
                (l0, l1),
                (h0, h1),
                (l0, h1),
                (h0, l1),
                // (halves first: `h - l` overflows on the widest box)
                (l0 / 2.0 + h0 / 2.0, l1 / 2.0 + h1 / 2.0),
            ];
            for &(px, py) in &pts {
                let (x, y) = (z[0], z[1]);
                let w = format!("x = {px:e} in [{l0:e}, {h0:e}], y = {py:e} in [{l1:e}, {h1:e}]");
                holds(x + y, px + py, &format!("add {w}"));
                holds(x - y, px - py, &format!("sub {w}"));
                holds(x * y, px * py, &format!("mul {w}"));
                holds(x / y, px / py, &format!("div {w}"));
                holds(x.max(y), px.max(py), &format!("max {w}"));
                holds(x.min(y), px.min(py), &format!("min {w}"));
                holds(x.abs(), px.abs(), &format!("abs {w}"));
                holds(x.sqrt(), px.sqrt(), &format!("sqrt {w}"));
                holds(x.mul_add(y, x), px.mul_add(py, px), &format!("mul_add {w}"));
                holds(x.powi(2), px.powi(2), &format!("powi {w}"));
                holds(x.recip(), px.recip(), &format!("recip {w}"));
                for &c in &consts {
                    let k = Affine::point(c);
                    let w = format!("{w}, c = {c:e}");
                    holds(x + k, px + c, &format!("add {w}"));
                    holds(x - k, px - c, &format!("sub {w}"));
                    holds(k - x, c - px, &format!("rsub {w}"));
                    holds(x * k, px * c, &format!("mul {w}"));
                    holds(x / k, px / c, &format!("div {w}"));
                    holds(k / x, c / px, &format!("rdiv {w}"));
                    holds(x.max(k), px.max(c), &format!("max {w}"));
                    holds(x.min(k), px.min(c), &format!("min {w}"));
                    holds(x.mul_add(k, y), px.mul_add(c, py), &format!("mul_add {w}"));
                    holds((x * y) + k, (px * py) + c, &format!("mul add {w}"));
                }
            }
        }
    }
}

/// A linear expression keeps its exact slopes (interval arithmetic would
/// lose `x - x`); the band stays at rounding size.
#[test]
fn keeps_the_dependency_on_the_state() {
    let z = inputs(&[0.0, 10.0], &[4.0, 20.0]);
    let f = (z[0] - z[1] * Affine::point(0.5)) + z[1] * Affine::point(0.5) - z[0];
    let (lo, hi) = f.range();
    assert!(lo <= 0.0 && hi >= 0.0 && hi - lo < 1e-12, "[{lo}, {hi}]");
    let g = z[0] * Affine::point(2.0) - z[1];
    let (l, d_lo, d_hi) = g.linear().unwrap();
    assert_eq!(l, vec![2.0, -1.0]);
    assert!(d_lo <= 0.0 && d_hi >= 0.0 && d_hi - d_lo < 1e-12);
    let iv = Interval::new(0.0, 4.0) - Interval::new(0.0, 4.0);
    assert!(iv.hi() - iv.lo() >= 8.0);
}

/// Comparisons decide on the range of the difference and never pick a side.
#[test]
fn ambiguous_comparisons_never_pick_a_side() {
    let z = inputs(&[1.0, 1.0], &[3.0, 3.0]);
    begin(Mode::Split, vec![]);
    // x + 1 > x on the whole box although the ranges [2, 4] and [1, 3] overlap.
    assert!(z[0] + Affine::one() > z[0]);
    assert!(!(z[0] < Affine::point(0.5)));
    let r = std::panic::catch_unwind(|| z[0] < z[1]);
    assert!(r.unwrap_err().downcast_ref::<Ambiguous>().is_some());
    assert_eq!(end().1, 1);
    let r = std::panic::catch_unwind(|| z[0].partial_cmp(&Affine::point(2.0)));
    assert!(r.unwrap_err().downcast_ref::<Ambiguous>().is_some());
    let r = std::panic::catch_unwind(|| z[0].exp());
    assert_eq!(
        r.unwrap_err()
            .downcast_ref::<crate::interval::Unsupported>(),
        Some(&crate::interval::Unsupported("exp"))
    );
    // Division by a form whose range holds 0: anything.
    let z = inputs(&[-1.0], &[1.0]);
    assert!((Affine::one() / z[0]).may_be_nan());
}

/// Two doubles, and an input at its own box edge, compare as the `f64`
/// values they stand for: `0 - 0 > 0` is false and `v_T >= v_Tmin` true on
/// a box starting at `v_Tmin`, although the centre-radius form, rounded
/// outward, reaches a little below the box.
#[test]
fn doubles_and_inputs_at_their_box_edges_compare_exactly() {
    let vt_min = 1.0 / 3.6;
    let z = inputs(&[vt_min, 0.0], &[0.2809027777777778, 4.0]);
    begin(Mode::Split, vec![]);
    let zero = Affine::point(0.0);
    assert!(!(zero - zero > zero));
    assert!(zero - zero <= zero);
    assert!(z[0] >= Affine::point(vt_min));
    assert!(!(z[0] < Affine::point(vt_min)));
    assert!(z[1] <= Affine::point(4.0));
    assert_eq!(z[0].range().0, vt_min);
    assert_eq!(end().1, 0, "no comparison was left to the script");
    // One double inside the box the comparison is open.
    let inside = f64::from_bits(vt_min.to_bits() + 1);
    let r = std::panic::catch_unwind(|| z[0] >= Affine::point(inside));
    assert!(r.unwrap_err().downcast_ref::<Ambiguous>().is_some());
}
