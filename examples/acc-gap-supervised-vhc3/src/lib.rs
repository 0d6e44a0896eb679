//! The conventional ACC of `acc-gap` behind the runtime supervisor that
//! `cargo portcheck supervisor --vhc vhc3 --class car --lang c` generated
//! (`c/sup_vhc3_car.c`); vhc3 applies a command two cycles after it is issued.

mod ffi {
    extern "C" {
        pub fn acc_supervised_k2_step(
            v_ego: f64,
            v_lead: f64,
            gap: f64,
            v_set: f64,
            t_gap: f64,
            prev1: f64,
            prev2: f64,
        ) -> f64;
    }
}

/// Supervised command [m/s^2]; `prev1`, `prev2` are the commands this
/// function returned one and two cycles ago.
pub fn acc_supervised_k2_step(
    v_ego: f64,
    v_lead: f64,
    gap: f64,
    v_set: f64,
    t_gap: f64,
    prev1: f64,
    prev2: f64,
) -> f64 {
    // SAFETY: pure C functions of doubles: no pointers kept, no state.
    unsafe { ffi::acc_supervised_k2_step(v_ego, v_lead, gap, v_set, t_gap, prev1, prev2) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outside_the_set_it_brakes_hardest() {
        // 30 m/s towards a lead at 10 m/s, 40 m ahead: outside every car set
        // (tests/integration/safeset.rs), so the filter falls back to a_min of vhc3.
        let a = acc_supervised_k2_step(30.0, 10.0, 40.0, 130.0 / 3.6, 1.8, 0.0, 0.0);
        assert_eq!(a, -4.0);
    }
}
