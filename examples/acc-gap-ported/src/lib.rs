//! The conventional ACC of `acc-gap` behind the vhc1 runtime supervisor,
//! one build for every vehicle.

mod ffi {
    extern "C" {
        pub fn acc_ported_step(
            v_ego: f64,
            v_lead: f64,
            gap: f64,
            v_set: f64,
            t_gap: f64,
            prev: f64,
        ) -> f64;
    }
}

/// Supervised command [m/s^2]; `prev` is the command this function returned
/// in the previous cycle.
pub fn acc_ported_step(
    v_ego: f64,
    v_lead: f64,
    gap: f64,
    v_set: f64,
    t_gap: f64,
    prev: f64,
) -> f64 {
    // SAFETY: pure C functions of doubles: no pointers kept, no state.
    unsafe { ffi::acc_ported_step(v_ego, v_lead, gap, v_set, t_gap, prev) }
}
