//! Safe Rust wrapper of the robust explicit MPC generated into `c/acc_mpc_robust.c`.

mod ffi {
    #![allow(non_upper_case_globals, dead_code)]
    include!(concat!(env!("OUT_DIR"), "/bindings.rs"));
}

/// Lower end of the command range [m/s^2].
pub const A_MIN: f64 = ffi::ACC_MPC_ROBUST_A_MIN;
/// Upper end of the command range [m/s^2].
pub const A_MAX: f64 = ffi::ACC_MPC_ROBUST_A_MAX;
/// Command outside the set the law is defined on (full braking) [m/s^2].
pub const FALLBACK: f64 = ffi::ACC_MPC_ROBUST_FALLBACK;

/// Commanded acceleration [m/s^2] for ego speed `v` [m/s], lead speed `v_t`
/// [m/s], gap `h` [m] and the previous command `a_1` [m/s^2].
pub fn acc_mpc_robust_step(v: f64, v_t: f64, h: f64, a_1: f64) -> f64 {
    // SAFETY: a pure C function of four doubles: no pointers, no state.
    unsafe { ffi::acc_mpc_robust_step(v, v_t, h, a_1) }
}

#[cfg(test)]
mod tests {
    use super::*;

    const V_D: f64 = 130.0 / 3.6;

    #[test]
    fn empty_road_accelerates_toward_set_speed() {
        let a = acc_mpc_robust_step(20.0, 20.0, 219.0, 0.0);
        assert!(a > 0.0, "{a}");
        assert!(acc_mpc_robust_step(V_D, V_D, 219.0, 0.0).abs() < 1e-3);
    }

    #[test]
    fn outside_domain_or_not_finite_brakes_fully() {
        assert_eq!(acc_mpc_robust_step(30.0, 30.0, 10.0, 0.0), FALLBACK);
        assert_eq!(acc_mpc_robust_step(f64::NAN, 30.0, 100.0, 0.0), FALLBACK);
        assert_eq!(
            acc_mpc_robust_step(20.0, 30.0, f64::INFINITY, 0.0),
            FALLBACK
        );
    }

    #[test]
    fn output_always_within_range() {
        let grid =
            |lo: f64, hi: f64, n: usize| (0..=n).map(move |i| lo + (hi - lo) * i as f64 / n as f64);
        for v in grid(0.0, 40.0, 10) {
            for vt in grid(0.0, 40.0, 10) {
                for h in grid(0.0, 250.0, 20) {
                    for a1 in grid(-5.0, 3.0, 4) {
                        let a = acc_mpc_robust_step(v, vt, h, a1);
                        assert!(
                            (A_MIN..=A_MAX).contains(&a),
                            "v={v} vt={vt} h={h} a1={a1}: {a}"
                        );
                    }
                }
            }
        }
    }
}
