//! The law of `examples/acc-gap-rs` (constant time gap, the more cautious of
//! speed and gap mode, clamped to the comfort range). It lives in this
//! crate because a proof reads the source of every function the entry
//! point reaches, and only the crate's own (docs/metadata.md, "What a
//! generic entry point may use"); the tests hold it to `acc_gap_rs` bit for bit.

use portcheck_float::{Float, Params};

fn k<T: Float>(x: f64) -> T {
    T::from(x).expect("an f64 constant")
}

/// acc-gap's proposal for `(v, v_t, h)` with set speed `p.v_d` and time gap `p.t_hd`.
pub fn proposal<T: Float>(v: T, v_t: T, h: T, p: &Params<T>) -> T {
    if !(v.is_finite()
        && v_t.is_finite()
        && h.is_finite()
        && p.v_d.is_finite()
        && p.t_hd.is_finite())
    {
        return k(-3.5);
    }
    let a_speed = k::<T>(0.4) * (p.v_d - v);
    let a_gap = k::<T>(0.23) * (h - (k::<T>(5.0) + p.t_hd * v)) + k::<T>(0.6) * (v_t - v);
    a_speed.min(a_gap).max(k(-3.5)).min(k(2.0))
}
