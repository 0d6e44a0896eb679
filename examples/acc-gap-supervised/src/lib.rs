//! The conventional ACC of `acc-gap` behind the runtime supervisor that
//! `cargo portcheck supervisor --vhc vhc1 --class car --lang c` generated
//! (`c/sup_vhc1_car.c`).

mod ffi {
    extern "C" {
        pub fn acc_supervised_step(
            v_ego: f64,
            v_lead: f64,
            gap: f64,
            v_set: f64,
            t_gap: f64,
            prev: f64,
        ) -> f64;
    }
}

/// Command range of vhc1 [m/s^2].
pub const A_MIN: f64 = -4.0;
pub const A_MAX: f64 = 2.0;

/// Supervised command [m/s^2]; `prev` is the command this function returned
/// in the previous cycle.
pub fn acc_supervised_step(
    v_ego: f64,
    v_lead: f64,
    gap: f64,
    v_set: f64,
    t_gap: f64,
    prev: f64,
) -> f64 {
    // SAFETY: pure C functions of doubles: no pointers kept, no state.
    unsafe { ffi::acc_supervised_step(v_ego, v_lead, gap, v_set, t_gap, prev) }
}

#[cfg(test)]
mod tests {
    use super::*;

    const V_SET: f64 = 130.0 / 3.6;

    #[test]
    fn passes_a_safe_proposal_through() {
        // Following at the desired gap: the ACC's own command is admissible.
        let v = 20.0;
        let a = acc_supervised_step(v, v, 5.0 + 1.8 * v, V_SET, 1.8, 0.0);
        assert!(a.abs() < 1e-9, "{a}");
    }

    #[test]
    fn brakes_where_the_acc_would_accelerate_unsafely() {
        // The counterexample of acc-gap on vhc1 (README): fast ego far behind an
        // almost stopped lead; the ACC still commands +2 m/s^2.
        let (v, vt, h, prev) = (30.8, 0.5, 181.0, 1.0);
        let a = acc_supervised_step(v, vt, h, V_SET, 1.8, prev);
        assert!(a < 2.0, "{a}");
        assert!((A_MIN..=A_MAX).contains(&a));
    }

    #[test]
    fn strongest_braking_outside_the_set() {
        assert_eq!(acc_supervised_step(30.0, 1.0, 6.0, V_SET, 1.8, 0.0), A_MIN);
        assert_eq!(
            acc_supervised_step(f64::NAN, 1.0, 60.0, V_SET, 1.8, 0.0),
            A_MIN
        );
    }
}
