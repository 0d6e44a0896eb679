//! The case-study network ACC, deployed as generated C (`c/`), callable from Rust.

#[cfg(acc_nn_deployed)]
extern "C" {
    fn acc_nn_command(v: f64, v_t: f64, h: f64, a_1: f64, v_d: f64, t_hd: f64) -> f64;
}

/// The network's (unsaturated) acceleration command [m/s^2].
#[cfg(acc_nn_deployed)]
/// `a_1` is the previous command [m/s^2] (read only by a network with an `a_1` input).
pub fn command(v: f64, v_t: f64, h: f64, a_1: f64, v_d: f64, t_hd: f64) -> f64 {
    // SAFETY: a pure C function of six doubles.
    unsafe { acc_nn_command(v, v_t, h, a_1, v_d, t_hd) }
}

#[cfg(all(test, acc_nn_deployed))]
mod tests {
    #[test]
    fn brakes_when_much_too_close() {
        let a = super::command(30.0, 20.0, 10.0, 0.0, 130.0 / 3.6, 1.8);
        assert!(a.is_finite() && a < 0.0, "{a}");
    }
}
