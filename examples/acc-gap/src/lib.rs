//! Safe Rust wrapper of the conventional ACC in `c/acc.c`.

mod ffi {
    #![allow(non_upper_case_globals, dead_code)]
    include!(concat!(env!("OUT_DIR"), "/bindings.rs"));
}

/// Lower end of the command range [m/s^2].
pub const A_MIN: f64 = ffi::ACC_A_MIN;
/// Upper end of the command range [m/s^2].
pub const A_MAX: f64 = ffi::ACC_A_MAX;

/// Commanded acceleration [m/s^2] for ego speed `v_ego` [m/s], lead speed
/// `v_lead` [m/s], gap `gap` [m], set speed `v_set` [m/s] and time gap
/// `t_gap` [s]. Always within [`A_MIN`, `A_MAX`].
pub fn acc_step(v_ego: f64, v_lead: f64, gap: f64, v_set: f64, t_gap: f64) -> f64 {
    // SAFETY: a pure C function of five doubles: no pointers, no state.
    unsafe { ffi::acc_step(v_ego, v_lead, gap, v_set, t_gap) }
}

#[cfg(test)]
mod tests {
    use super::*;

    const V_SET: f64 = 130.0 / 3.6;
    const T_GAP: f64 = 1.8;
    /// Sensor range of the case-study VHCs: beyond it the road looks empty.
    const FAR: f64 = 220.0;

    #[test]
    fn speed_mode_accelerates_toward_set_speed_on_empty_road() {
        let a = acc_step(20.0, 20.0, FAR, V_SET, T_GAP);
        assert!(a > 0.0, "{a}");
        // Closer to the set speed it accelerates less, and holds at the set speed.
        assert!(acc_step(35.0, 35.0, FAR, V_SET, T_GAP) < a);
        assert!(acc_step(V_SET, V_SET, FAR, V_SET, T_GAP).abs() < 1e-12);
        // Above the set speed it slows down.
        assert!(acc_step(V_SET + 3.0, V_SET + 3.0, FAR, V_SET, T_GAP) < 0.0);
    }

    #[test]
    fn closing_fast_on_a_slow_lead_brakes_hard() {
        let a = acc_step(30.0, 10.0, 40.0, V_SET, T_GAP);
        assert_eq!(a, A_MIN);
    }

    #[test]
    fn follows_at_the_desired_gap() {
        // At equal speeds and the desired distance 5 m + t_gap * v: no action.
        let v = 20.0;
        assert!(acc_step(v, v, 5.0 + T_GAP * v, V_SET, T_GAP).abs() < 1e-12);
        // Too close: brake; too far (but within range): catch up.
        assert!(acc_step(v, v, 20.0, V_SET, T_GAP) < 0.0);
        assert!(acc_step(v, v, 60.0, V_SET, T_GAP) > 0.0);
    }

    #[test]
    fn output_always_within_range() {
        let grid =
            |lo: f64, hi: f64, n: usize| (0..=n).map(move |i| lo + (hi - lo) * i as f64 / n as f64);
        for v in grid(0.0, 40.0, 16) {
            for vt in grid(0.0, 40.0, 16) {
                for h in grid(0.0, 250.0, 25) {
                    let a = acc_step(v, vt, h, V_SET, T_GAP);
                    assert!((A_MIN..=A_MAX).contains(&a), "v={v} vt={vt} h={h}: {a}");
                }
            }
        }
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert_eq!(acc_step(bad, 10.0, 50.0, V_SET, T_GAP), A_MIN);
            assert_eq!(acc_step(10.0, 10.0, bad, V_SET, T_GAP), A_MIN);
        }
    }
}
