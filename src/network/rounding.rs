//! A rigorous bound on how far the generated deployment code's double
//! arithmetic can be from the network evaluated exactly, over a box of states.
//!
//! The network `N` that step 3 verifies is the weight file's layers in exact
//! (real) arithmetic on the input `x_i = q_i + p_i . z`, with `q_i` the
//! double [`crate::network::InputMap::resolve`] computes. The code of
//! `templates/network.c.j2` evaluates every neuron as one dot product
//! `b + w_0 x_0 + w_1 x_1 + ...` in IEEE double, each operation rounded once
//! at most (also when the compiler contracts `a * b + c` into an FMA), then
//! applies ReLU (1-Lipschitz, exact). Per neuron with `n` inputs, the
//! standard error bound of a dot product (Higham, Accuracy and Stability of
//! Numerical Algorithms, 3.1) gives
//! `|computed - exact| <= sum |w_i| e_i + gamma(n + 2) (|b| + sum |w_i| (X_i + e_i)) + (n + 1) eta`
//! with `X_i` a bound on the exact input's magnitude, `e_i` its error,
//! `gamma(k) = k u / (1 - k u)`, `u = 2^-53`, and `eta = 2^-1074` per product
//! for gradual underflow. Every bound below is computed in double and then
//! inflated by a relative `1e-10`, which is more than the rounding of the
//! bound's own sums for the widths allowed here.

use super::Network;
use crate::controller::Params;

const U: f64 = 1.0 / 9007199254740992.0; // 2^-53
const ETA: f64 = 4.9406564584124654e-324; // 2^-1074
/// Widest layer for which the inflation covers the bound's own rounding.
const MAX_WIDTH: usize = 100_000;
/// Magnitudes beyond this could overflow on the way.
const LARGEST: f64 = 1e300;

fn gamma(k: usize) -> f64 {
    let ku = k as f64 * U;
    ku / (1.0 - ku)
}

fn up(x: f64) -> f64 {
    x * (1.0 + 1e-10) + 1e-300
}

/// Largest `|code(z) - N(z)|` over the box `lo <= z <= hi` of states
/// `(v, v_T, h)` at `params`, or why no bound holds (too wide, or values
/// that could overflow: then the code's result may not even be finite).
/// A finite bound also shows that the code returns a finite number there.
pub fn command_error(
    net: &Network,
    params: &Params,
    lo: &[f64],
    hi: &[f64],
) -> Result<f64, String> {
    let map = net.input_map();
    let z: Vec<f64> = lo
        .iter()
        .zip(hi)
        .map(|(a, b)| a.abs().max(b.abs()))
        .collect();
    if z.len() < 3 {
        return Err(format!(
            "the state box has {} coordinates, 3 needed",
            z.len()
        ));
    }
    let (p, q) = map.resolve(params);
    // Input i: the constant c = k5 + k3 v_d + k4 t_hd (equal to q_i unless the
    // compiler contracts it, then within 2 gamma(3) of it), then
    // c + k0 v + k1 v_T + k2 h + k6 a_1 (a_1: 0 on a box without it).
    let mut x = Vec::with_capacity(q.len());
    let mut e = Vec::with_capacity(q.len());
    for i in 0..q.len() {
        let k = map.coefficients(i);
        let constant = k[5].abs() + (k[3] * params.v_d).abs() + (k[4] * params.t_hd).abs();
        let dc = up(2.0 * gamma(3) * constant + 2.0 * ETA);
        let a_1 = z.get(3).copied().unwrap_or(0.0);
        let linear: f64 = (0..3).map(|j| p[i][j].abs() * z[j]).sum::<f64>() + p[i][3].abs() * a_1;
        x.push(up(q[i].abs() + linear));
        e.push(up(dc + gamma(7) * (q[i].abs() + dc + linear) + 5.0 * ETA));
    }
    for (l, layer) in net.layers.iter().enumerate() {
        let n = layer.inputs();
        if n > MAX_WIDTH || layer.outputs() > MAX_WIDTH {
            return Err(format!(
                "layer {l} is wider than {MAX_WIDTH}: no rounding bound is computed for it"
            ));
        }
        let mut nx = Vec::with_capacity(layer.outputs());
        let mut ne = Vec::with_capacity(layer.outputs());
        for (row, b) in layer.weights.iter().zip(&layer.bias) {
            let exact: f64 = b.abs() + row.iter().zip(&x).map(|(w, xi)| w.abs() * xi).sum::<f64>();
            let carried: f64 = row.iter().zip(&e).map(|(w, ei)| w.abs() * ei).sum();
            let computed = exact + carried;
            nx.push(up(exact));
            ne.push(up(carried
                + gamma(n + 2) * up(computed)
                + (n as f64 + 1.0) * ETA));
        }
        if nx.iter().zip(&ne).any(|(a, b)| !(a + b <= LARGEST)) {
            return Err(format!(
                "layer {l}: a neuron's value may exceed {LARGEST:e} on the box of S (possible overflow)"
            ));
        }
        x = nx;
        e = ne;
    }
    match e.as_slice() {
        [eps] => Ok(*eps),
        _ => Err(format!("the network has {} outputs, 1 needed", e.len())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::network::{Activation, Layer};

    fn params() -> Params {
        Params {
            v_d: 30.0,
            t_hd: 1.4,
            class: crate::config::vhc::ObjectClass::Car,
            extra: Default::default(),
        }
    }

    fn net(w: f64) -> Network {
        let layer = |weights: Vec<Vec<f64>>, bias: Vec<f64>, activation| Layer {
            weights,
            bias,
            activation,
        };
        Network::new(
            vec!["v".into(), "v_T".into(), "h".into()],
            None,
            vec![
                layer(vec![vec![w, -w, 0.1]; 4], vec![0.3; 4], Activation::Relu),
                layer(vec![vec![0.5; 4]], vec![-1.0], Activation::Identity),
            ],
        )
    }

    /// The bound is tiny for moderate weights, grows with them, and covers
    /// the difference of two evaluation orders of the same sums (each is
    /// within the bound of the exact value).
    #[test]
    fn bound_is_small_and_grows_with_the_weights() {
        let (lo, hi) = ([0.0, 0.0, 0.0], [40.0, 40.0, 200.0]);
        let small = command_error(&net(1.0), &params(), &lo, &hi).unwrap();
        let large = command_error(&net(1e3), &params(), &lo, &hi).unwrap();
        assert!(small > 0.0 && small < 1e-12, "{small}");
        assert!(large > 100.0 * small, "{small} {large}");
        // At a state, two evaluation orders differ by less than twice the bound.
        let z = [33.3, 17.7, 123.4];
        let a = net(1e3).command(&z, &params());
        let h: f64 = 0.1 * z[2] + (1e3 * z[0] - 1e3 * z[1]) + 0.3;
        let b = -1.0 + 4.0 * 0.5 * h.max(0.0);
        assert!((a - b).abs() <= 2.0 * large, "{a} {b} {large}");
    }

    #[test]
    fn overflowing_values_have_no_bound() {
        let e = command_error(&net(1e299), &params(), &[0.0; 3], &[40.0, 40.0, 200.0]);
        assert!(matches!(e, Err(m) if m.contains("overflow")));
    }
}
