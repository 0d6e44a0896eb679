//! The ACC of `examples/acc-gap-rs` ([`acc`]) behind the runtime supervisor that
//! `cargo portcheck supervisor --lang rust-generic` generated from the vhc1
//! car set (`sup_vhc1_car.rs`): the Rust counterpart of
//! `examples/acc-gap-supervised`, written once over the float type.
//! `cargo portcheck` proves it without any contract: the branch and bound
//! runs this very code on boxes of the safe set (docs/check-engine.md).

use portcheck_float::{Float, Params};

pub mod acc;
// Generated: kept as `cargo portcheck supervisor` writes it (a test compares).
#[rustfmt::skip]
pub mod sup_vhc1_car;

/// The command for ego speed `v`, lead speed `v_t`, gap `h` and the
/// command issued in the previous cycle `prev[0]` (`a_1`, still being
/// applied): acc-gap's proposal clamped into the admissible interval.
pub fn control<T: Float>(v: T, v_t: T, h: T, prev: &[T], p: &Params<T>) -> T {
    let proposed = acc::proposal(v, v_t, h, p);
    sup_vhc1_car::filter(&[v, v_t, h, prev[0]], proposed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use portcheck_float::Class;

    /// The filter changes the proposal only where it must: following at the
    /// time gap keeps acc-gap's command, a short gap at speed brakes harder.
    #[test]
    fn filters_only_where_needed() {
        let p = Params {
            v_d: 130.0 / 3.6,
            t_hd: 1.8,
            class: Class::Car,
        };
        let follow = control(30.0, 30.0, 60.0, &[0.0], &p);
        assert_eq!(follow, acc_gap_rs::control(30.0, 30.0, 60.0, &p));
        let close = control(30.0, 10.0, 40.0, &[0.0], &p);
        assert!(close <= acc_gap_rs::control(30.0, 10.0, 40.0, &p) && close < 0.0);
    }

    /// The proposal is acc-gap-rs's command, bit for bit, on a grid over the ODD.
    #[test]
    fn proposal_is_acc_gap_rs() {
        let p = Params {
            v_d: 130.0 / 3.6,
            t_hd: 1.8,
            class: Class::Car,
        };
        for i in 0..=30 {
            for j in 0..=30 {
                for l in 0..=30 {
                    let (v, vt, h) = (
                        0.3 + 1.2 * i as f64,
                        0.3 + 1.2 * j as f64,
                        5.0 + 7.0 * l as f64,
                    );
                    let (a, b) = (
                        acc::proposal(v, vt, h, &p),
                        acc_gap_rs::control(v, vt, h, &p),
                    );
                    assert_eq!(a.to_bits(), b.to_bits(), "v={v} vt={vt} h={h}");
                }
            }
        }
    }
}
