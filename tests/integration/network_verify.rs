//! Known-answer tests of the dedicated network verifier (netverify).
//!
//! The test set is built by reasoning, not computed. Lead at constant speed
//! (a_T = 0), no disturbance, no delay, and coordinates
//! `delta = v - v_T`, `sigma = h - T*delta`. One step with command `u` gives
//! `delta+ = delta + c1 ts u` and `sigma+ = sigma - ts delta - c1 ts (ts/2 + T) u`.
//! The affine law `u = -rho delta / (c1 ts)` with `rho = ts / (ts/2 + T)`
//! keeps `sigma` constant and shrinks `delta` by `1 - rho`, so the box
//! `|delta| <= D, |sigma - s0| <= Sm, v_T in [19, 21]` is kept: SAFE. The
//! opposite sign grows `delta`: UNSAFE at `|delta| = D`.

use crate::network_support;

use network_support::*;
use portcheck::config::model::Model;
use portcheck::network::verify::{verify, NetVerifyOptions};
use portcheck::network::Network;
use portcheck_results::verdict::{Verdict, Violated};

fn run(net: &Network) -> portcheck::network::verify::NetVerifyResult {
    let m = Model::new(&vhc());
    verify(
        net,
        &net.input_map(),
        &params(),
        &m,
        &set(),
        &NetVerifyOptions::default(),
    )
}

#[test]
fn safe_affine_law_is_proved_safe() {
    for decoys in [0, 12] {
        let r = run(&law(-kappa(), decoys));
        assert_eq!(r.verdict, Verdict::Safe, "decoys={decoys}: {:?}", r);
        assert!(r.stats.regions >= 2, "{:?}", r.stats);
    }
}

#[test]
fn unsafe_affine_law_is_refuted_with_a_replayed_counterexample() {
    let net = law(kappa(), 5);
    let r = run(&net);
    let Verdict::Unsafe { counterexample: c } = &r.verdict else {
        panic!("expected UNSAFE, got {:?}", r)
    };
    let s = set();
    assert!(
        s.contains(&c.state, 1e-9),
        "counterexample state {:?} is not in S",
        c.state
    );
    let cmd = net.eval(&c.state);
    assert_eq!(cmd, c.command);
    let m = Model::new(&vhc());
    let next = m.step(&c.state, m.sat(cmd), c.a_t, c.w);
    let Violated::Containment { row, excess, .. } = c.violated else {
        panic!()
    };
    assert!(excess > 1e-6);
    assert!(
        !s.contains(&next, 1e-7),
        "the next state {next:?} is inside S"
    );
    let (worst_row, _) = s.violation(&next);
    assert_eq!(worst_row, row);
}

/// Two hidden layers: the safe law plus a narrow L1 "bump" around `c` that
/// adds `height` m/s^2 to the command: unsafe only inside a tiny region.
fn bump(c: [f64; 3], radius: f64, height: f64) -> Network {
    let mut w1 = vec![vec![1.0, -1.0, 0.0], vec![-1.0, 1.0, 0.0]];
    let mut b1 = vec![0.0, 0.0];
    for i in 0..3 {
        for s in [1.0, -1.0] {
            let mut row = vec![0.0; 3];
            row[i] = s / radius;
            w1.push(row);
            b1.push(-s * c[i] / radius);
        }
    }
    // Layer 2: pass the two law neurons through (they are >= 0) and the bump
    // 1 - sum |z_i - c_i| / radius, positive only in the L1 ball.
    let mut w2 = vec![vec![0.0; 8], vec![0.0; 8], vec![0.0; 8]];
    w2[0][0] = 1.0;
    w2[1][1] = 1.0;
    for j in 2..8 {
        w2[2][j] = -1.0;
    }
    let b2 = vec![0.0, 0.0, 1.0];
    let g = -kappa();
    Network::new(
        inputs(),
        None,
        vec![relu(w1, b1), relu(w2, b2), out(vec![g, -g, height], 0.0)],
    )
}

#[test]
fn narrow_bump_is_found_where_random_sampling_misses_it() {
    // Centre inside S with delta = 0.8 D: the law gives delta+ = 0.8 (1 - rho) D,
    // the bump's +2.5 m/s^2 pushes delta+ above D near the centre.
    let (vt, delta, sigma) = (20.0, 0.8 * D, S0);
    let c = [vt + delta, vt, sigma + T * delta];
    let net = bump(c, 0.01, 2.5);
    let m = Model::new(&vhc());
    let s = set();
    assert!(s.contains(&c, 0.0));
    let adm = portcheck::geometry::admissible::Admissible::new(&m, &s.a, &s.b);
    assert!(
        adm.violation(&m, &c, m.sat(net.eval(&c)), 1e-6).is_some(),
        "the bump centre must be unsafe by construction"
    );

    // 10^5 uniform samples of S (rejection from its box) see no violation.
    let mut seed = 0x5eedu64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut tried = 0;
    let mut hits = 0;
    while tried < 100_000 {
        let z = [18.0 + 4.0 * rnd(), 19.0 + 2.0 * rnd(), 24.0 + 12.0 * rnd()];
        if !s.contains(&z, 0.0) {
            continue;
        }
        tried += 1;
        if adm.violation(&m, &z, m.sat(net.eval(&z)), 1e-6).is_some() {
            hits += 1;
        }
    }
    assert_eq!(hits, 0, "random sampling was expected to miss the bump");

    let r = verify(
        &net,
        &net.input_map(),
        &params(),
        &m,
        &s,
        &NetVerifyOptions::default(),
    );
    let Verdict::Unsafe {
        counterexample: cex,
    } = &r.verdict
    else {
        panic!("expected UNSAFE, got {:?}", r)
    };
    let dist: f64 = cex.state.iter().zip(&c).map(|(a, b)| (a - b).abs()).sum();
    assert!(
        dist <= 0.01 + 1e-9,
        "the counterexample {:?} lies outside the bump around {c:?}",
        cex.state
    );
    // The same network without the bump is safe.
    let r0 = verify(
        &bump(c, 0.01, 0.0),
        &net.input_map(),
        &params(),
        &m,
        &s,
        &NetVerifyOptions::default(),
    );
    assert_eq!(r0.verdict, Verdict::Safe, "{r0:?}");
}

#[test]
fn saturation_is_part_of_the_check() {
    // u = -100 (v - v_T) saturates at a_min = -4 for delta > 0.04. At
    // delta = D: sigma+ = sigma - ts D - c1 ts (ts/2 + T)(-4) = sigma + 0.636,
    // which leaves S at its sigma = s0 + Sm face: UNSAFE, with the unsaturated
    // command reported and the saturated one applied.
    let r = run(&law(-100.0, 0));
    let Verdict::Unsafe { counterexample: c } = &r.verdict else {
        panic!("expected UNSAFE, got {r:?}")
    };
    let Violated::Containment { row, excess, .. } = c.violated else {
        panic!()
    };
    // The law also leaves S through the opposite face (row 5) where its
    // command nears a_max; which region the parallel search reports first
    // depends on thread timing, so either is a correct answer.
    match row {
        4 => assert!(c.command < -3.9, "saturated at a_min: {c:?}"),
        5 => assert!(c.command > 1.9, "near a_max: {c:?}"),
        _ => panic!("unexpected face: {c:?}"),
    }
    assert!(excess > 0.1, "{c:?}");
}

#[test]
fn hidden_identity_layer_is_passed_through() {
    use portcheck::network::{Activation, Layer};
    // law(-kappa) with an affine hidden layer between the ReLUs and the output.
    let mut net = law(-kappa(), 3);
    let out = net.layers.pop().unwrap();
    let width = out.inputs();
    let eye: Vec<Vec<f64>> = (0..width)
        .map(|i| (0..width).map(|j| if i == j { 2.0 } else { 0.0 }).collect())
        .collect();
    net.layers.push(Layer {
        weights: eye,
        bias: vec![0.0; width],
        activation: Activation::Identity,
    });
    let half: Vec<Vec<f64>> = out
        .weights
        .iter()
        .map(|r| r.iter().map(|w| w / 2.0).collect())
        .collect();
    net.layers.push(Layer {
        weights: half,
        bias: out.bias.clone(),
        activation: Activation::Identity,
    });
    assert_eq!(run(&net).verdict, Verdict::Safe);
    let mut bad = net.clone();
    for w in bad.layers.last_mut().unwrap().weights[0].iter_mut() {
        *w = -*w;
    }
    assert!(matches!(run(&bad).verdict, Verdict::Unsafe { .. }));
}

fn lcg(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*seed >> 11) as f64 / (1u64 << 53) as f64
}

/// Independent of the verifier: one step with the model and the set file's
/// own rows, worst case over a grid of (a_T, w) end points.
fn independently_unsafe(m: &Model, s: &portcheck::safeset::SafeSet, z: &[f64], cmd: f64) -> bool {
    let (lo, hi) = m.lead_interval(z[1]);
    [lo, hi].iter().any(|&at| {
        [m.vhc.w_min, m.vhc.w_max]
            .iter()
            .any(|&w| s.violation(&m.step(z, m.sat(cmd), at, w)).1 > 1e-6)
    })
}

/// Random perturbations of the safe law: whatever the verdict, it must agree
/// with an independent evaluation (SAFE: no sampled violation; UNSAFE: the
/// counterexample really leaves S). Mixed verdicts are expected.
#[test]
fn verdicts_agree_with_independent_evaluation_on_random_networks() {
    let m = Model::new(&vhc());
    let s = set();
    let mut seed = 42u64;
    let (mut safe, mut unsafe_) = (0, 0);
    for trial in 0..24 {
        let mut net = law(-kappa(), 0);
        // extra neurons on (v - v_T, h - T(v - v_T)) with small output weights
        let eps = if trial % 3 == 0 {
            0.0
        } else {
            0.05 * lcg(&mut seed)
        };
        for _ in 0..6 {
            let (a, b) = (2.0 * lcg(&mut seed) - 1.0, 2.0 * lcg(&mut seed) - 1.0);
            net.layers[0].weights.push(vec![a - b * T, -a + b * T, b]);
            net.layers[0]
                .bias
                .push(-(b * S0) + 2.0 * (lcg(&mut seed) - 0.5));
            net.layers[1].weights[0].push(eps * (2.0 * lcg(&mut seed) - 1.0));
        }
        let r = run(&net);
        match &r.verdict {
            Verdict::Safe => {
                safe += 1;
                let mut n = 0;
                while n < 3000 {
                    let z = [
                        18.0 + 4.0 * lcg(&mut seed),
                        19.0 + 2.0 * lcg(&mut seed),
                        24.0 + 12.0 * lcg(&mut seed),
                    ];
                    if !s.contains(&z, 0.0) {
                        continue;
                    }
                    n += 1;
                    assert!(
                        !independently_unsafe(&m, &s, &z, net.eval(&z)),
                        "trial {trial}: SAFE but {z:?} leaves S"
                    );
                }
            }
            Verdict::Unsafe { counterexample: c } => {
                unsafe_ += 1;
                assert!(s.contains(&c.state, 1e-9), "trial {trial}: {c:?}");
                assert!(
                    independently_unsafe(&m, &s, &c.state, net.eval(&c.state)),
                    "trial {trial}: {c:?} does not leave S"
                );
            }
            v => panic!("trial {trial}: {v:?}"),
        }
    }
    assert!(safe >= 8 && unsafe_ >= 1, "safe {safe}, unsafe {unsafe_}");
}

#[test]
fn set_beyond_the_lead_speed_range_is_inconclusive() {
    let mut s = set();
    s.b[0] = 21.5; // v_T <= 21.5 but the ODD ends at 21: no band covers that part
    let net = law(-kappa(), 0);
    let r = verify(
        &net,
        &net.input_map(),
        &params(),
        &Model::new(&vhc()),
        &s,
        &NetVerifyOptions::default(),
    );
    assert!(
        matches!(&r.verdict, Verdict::Inconclusive { reason } if reason.contains("lead speeds outside")),
        "{r:?}"
    );
}
