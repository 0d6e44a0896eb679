//! Shared by the network tests: the safe set built by reasoning (see
//! tests/network_verify.rs for the argument) and small networks on it.
#![allow(dead_code)]

use portcheck::controller::Params;
use portcheck::network::{Activation, Layer, Network};
use portcheck::safeset::{self, Certificate, SafeSet, Stats};
use portcheck::vhc::{LeadModel, ObjectClass, Vhc};
use std::collections::BTreeMap;

pub const TS: f64 = 0.2;
pub const C1: f64 = 0.95;
pub const T: f64 = 1.0;
pub const D: f64 = 1.0;
pub const S0: f64 = 30.0;
pub const SM: f64 = 5.0;

pub fn vhc() -> Vhc {
    Vhc {
        name: "nntest".into(),
        class: ObjectClass::Car,
        lead_model: LeadModel::SpeedLimited,
        t_s: TS,
        k: 0,
        c1: C1,
        c2: 0.1,
        a_min: -4.0,
        a_max: 2.0,
        w_min: 0.0,
        w_max: 0.0,
        a_t_min: 0.0,
        a_t_max: 0.0,
        v_min: 1.0,
        v_max: 36.0,
        v_t_min: 19.0,
        v_t_max: 21.0,
        h_min: 5.0,
        h_max: 220.0,
        t_hmin: 0.9,
        t_rel: None,
    }
}

pub fn set() -> SafeSet {
    // rows over z = (v, v_T, h)
    let a = vec![
        vec![0.0, 1.0, 0.0],
        vec![0.0, -1.0, 0.0],
        vec![1.0, -1.0, 0.0], // delta <= D
        vec![-1.0, 1.0, 0.0], // -delta <= D
        vec![-T, T, 1.0],     // sigma <= s0 + Sm
        vec![T, -T, -1.0],    // -sigma <= -(s0 - Sm)
    ];
    let b = vec![21.0, -19.0, D, D, S0 + SM, -(S0 - SM)];
    SafeSet {
        schema: safeset::SCHEMA.into(),
        vhc: "nntest".into(),
        class: ObjectClass::Car,
        lead_model: LeadModel::SpeedLimited,
        state: vec!["v".into(), "v_T".into(), "h".into()],
        certificate: Certificate {
            checked: true,
            margin: 0.0,
            worst_slack: 0.0,
            method: "by construction".into(),
            set_hash: safeset::set_hash(&a, &b),
        },
        a,
        b,
        params: BTreeMap::new(),
        source_hash: String::new(),
        stats: Stats {
            iterations: 0,
            seconds: 0.0,
            inequalities: 6,
        },
    }
}

pub fn params() -> Params {
    Params {
        v_d: 30.0,
        t_hd: 1.4,
        class: ObjectClass::Car,
        extra: BTreeMap::new(),
    }
}

pub fn kappa() -> f64 {
    let rho = TS / (TS / 2.0 + T);
    rho / (C1 * TS)
}

pub fn relu(weights: Vec<Vec<f64>>, bias: Vec<f64>) -> Layer {
    Layer {
        weights,
        bias,
        activation: Activation::Relu,
    }
}
pub fn out(weights: Vec<f64>, bias: f64) -> Layer {
    Layer {
        weights: vec![weights],
        bias: vec![bias],
        activation: Activation::Identity,
    }
}
pub fn inputs() -> Vec<String> {
    vec!["v".into(), "v_T".into(), "h".into()]
}

/// `u = g * (v - v_T)` written with ReLUs, plus `decoys` neurons on h and v
/// with zero output weight (they only cut the state space into regions).
pub fn law(g: f64, decoys: usize) -> Network {
    let mut w = vec![vec![1.0, -1.0, 0.0], vec![-1.0, 1.0, 0.0]];
    let mut b = vec![0.0, 0.0];
    let mut o = vec![g, -g];
    for i in 0..decoys {
        let t = i as f64 / decoys.max(1) as f64;
        w.push(vec![0.3 * (i % 3) as f64, 0.2, 1.0]);
        b.push(-(24.0 + 12.0 * t) - 0.3 * (i % 3) as f64 * 20.0 - 4.0);
        o.push(0.0);
    }
    Network::new(inputs(), None, vec![relu(w, b), out(o, 0.0)])
}
