//! The conventional constant-time-gap ACC of `examples/acc-gap/c/acc.c`
//! (speed mode, gap mode, the more cautious governs, clamped to the comfort
//! range), written once, generic over the float type: production uses
//! `control::<f64>`; `cargo portcheck` proves it with
//! `control::<portcheck_float::Interval>` (docs/metadata.md, "Rust entry points").
//!
//! The operations are those of the C version in the same order, so the
//! `f64` commands are bit-identical (tested against the C crate). `min` and
//! `max` replace C's `?:` and `if` clamping: equal for finite values, which
//! the first line guarantees, and free of comparisons for the interval
//! instantiation (no splits at the mode switch).

use portcheck_float::{Float, Params};

/// Speed mode: first-order approach to the set speed [1/s].
pub const K_SPEED: f64 = 0.4;
/// Gap mode: spacing-error gain [1/s^2].
pub const K_GAP: f64 = 0.23;
/// Gap mode: relative-speed gain [1/s].
pub const K_REL: f64 = 0.6;
/// Standstill distance added to the time gap [m].
pub const D_STANDSTILL: f64 = 5.0;
/// Comfort/actuator range of the commanded acceleration [m/s^2].
pub const A_MIN: f64 = -3.5;
pub const A_MAX: f64 = 2.0;

fn k<T: Float>(x: f64) -> T {
    T::from(x).expect("an f64 constant")
}

/// Commanded acceleration [m/s^2] for ego speed `v_ego` [m/s], lead speed
/// `v_lead` [m/s] and gap `gap` [m], with set speed `p.v_d` and time gap
/// `p.t_hd`. Always within [`A_MIN`, `A_MAX`]; a non-finite input brakes.
pub fn control<T: Float>(v_ego: T, v_lead: T, gap: T, p: &Params<T>) -> T {
    if !(v_ego.is_finite()
        && v_lead.is_finite()
        && gap.is_finite()
        && p.v_d.is_finite()
        && p.t_hd.is_finite())
    {
        return k(A_MIN);
    }
    let a_speed = k::<T>(K_SPEED) * (p.v_d - v_ego);
    let a_gap = k::<T>(K_GAP) * (gap - (k::<T>(D_STANDSTILL) + p.t_hd * v_ego))
        + k::<T>(K_REL) * (v_lead - v_ego);
    a_speed.min(a_gap).max(k(A_MIN)).min(k(A_MAX))
}

#[cfg(test)]
mod tests {
    use super::*;
    use portcheck_float::Class;

    /// Bit-identical to the C controller on a grid over the ODD.
    #[test]
    fn agrees_with_the_c_version() {
        let p = Params {
            v_d: 130.0 / 3.6,
            t_hd: 1.8,
            class: Class::Car,
        };
        let mut n = 0;
        for i in 0..=40 {
            for j in 0..=40 {
                for l in 0..=40 {
                    let v = 0.3 + 36.0 * i as f64 / 40.0;
                    let vt = 0.3 + 36.0 * j as f64 / 40.0;
                    let h = 5.0 + 215.0 * l as f64 / 40.0;
                    let c = acc_gap::acc_step(v, vt, h, p.v_d, p.t_hd);
                    let r = control(v, vt, h, &p);
                    assert_eq!(
                        c.to_bits(),
                        r.to_bits(),
                        "v={v} vt={vt} h={h}: C {c} Rust {r}"
                    );
                    n += 1;
                }
            }
        }
        assert_eq!(n, 41 * 41 * 41);
        assert_eq!(control(f64::NAN, 1.0, 1.0, &p), A_MIN);
    }
}
