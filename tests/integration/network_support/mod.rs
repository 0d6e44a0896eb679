//! Shared by the network tests: the safe set built by reasoning (see
//! tests/integration/network_verify.rs for the argument) and small networks on it.
#![allow(dead_code)]

use portcheck::config::vhc::{LeadModel, ObjectClass, Vhc};
use portcheck::controller::Params;
use portcheck::network::{Activation, Layer, Network};
use portcheck::safeset::{self, Certificate, SafeSet, Stats};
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
        profile: portcheck::config::vhc::Profile::Paper,
        sensor_range: portcheck::config::vhc::Boundary::Hazard,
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
        semantics: portcheck::safeset::Semantics::Paper,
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

/// `vhc()` as VHC and ODD files (km/h in the file, SI inside; 68.4 km/h is
/// 19.000000000000004 m/s in f64, see `write_crate`).
pub const VHC_TOML: &str = "name = \"nntest\"\nodd = \"odd.toml\"\nc1 = 0.95\nc2 = 0.1\n\
t_cycle_s = 0.2\ndelay_steps = 0\na_min_mps2 = -4.0\na_max_mps2 = 2.0\n\
w_min_mps2 = 0.0\nw_max_mps2 = 0.0\nh_max_m = 220.0\n";
pub const ODD_TOML: &str = "v_min_kmh = 3.6\nv_max_kmh = 129.6\nv_T_min_kmh = 68.4\n\
v_T_max_kmh = 75.6\nh_min_m = 5.0\nt_hmin_s = 0.9\na_T_min_mps2 = 0.0\na_T_max_mps2 = 0.0\n\
lead_model = \"speed-limited\"\nprofile = \"paper\"\n";

/// A controller crate in `dir` that declares `net` in
/// `[package.metadata.portcheck.network]` (weights `nn/weights.json`,
/// reduced network `nn/reduced.json` of width 2) with deployment code
/// `c/nn_cmd.c` generated from `shipped` (normally `net` itself), checked
/// on `vhc()` with `set()` (`vhc/nntest.car.safeset.json`) at `params()`.
pub fn write_crate(dir: &std::path::Path, net: &Network, shipped: &Network) {
    use portcheck::network::deploy;
    let mkdir = |d: &str| std::fs::create_dir_all(dir.join(d)).unwrap();
    for d in ["c", "nn", "vhc"] {
        mkdir(d);
    }
    std::fs::write(
        dir.join("Cargo.toml"),
        "[package]\nname = \"nn-test\"\nversion = \"0.1.0\"\nedition = \"2021\"\npublish = false\n\
[lib]\npath = \"lib.rs\"\n[workspace]\n\n\
[package.metadata.portcheck]\nentry = \"nn_cmd\"\nheader = \"c/nn_cmd.h\"\n\
sources = [\"c/nn_cmd.c\"]\ninclude-dirs = [\"c\"]\nvhc = [\"vhc/nntest.toml\"]\nclasses = [\"car\"]\n\n\
[package.metadata.portcheck.roles]\nv = \"v\"\nv_T = \"v_T\"\nh = \"h\"\nv_d = \"v_d\"\nt_hd = \"t_hd\"\n\
a1_none = \"a_1\"\ncommand = \"return\"\n\n[package.metadata.portcheck.params]\nv_d_kmh = [108.0]\nt_hd_s = [1.4]\n\
# No delay, no previous command: the entry point's a_1 is 0.\na1_none = [0.0]\n\n\
[package.metadata.portcheck.network]\nweights = \"nn/weights.json\"\nformat = \"portcheck\"\n\
reduced = \"nn/reduced.json\"\ntolerance = 1e-9\n",
    )
    .unwrap();
    std::fs::write(dir.join("lib.rs"), "").unwrap();
    deploy::write(shipped, "nn_cmd", "nn/weights.json", &dir.join("c")).unwrap();
    std::fs::write(dir.join("nn/weights.json"), net.to_json()).unwrap();
    std::fs::write(dir.join("nn/reduced.json"), net.reduced(2).to_json()).unwrap();
    std::fs::write(dir.join("vhc/nntest.toml"), VHC_TOML).unwrap();
    std::fs::write(dir.join("vhc/odd.toml"), ODD_TOML).unwrap();
    let file = portcheck::config::vhc::load(&dir.join("vhc/nntest.toml")).unwrap();
    let v = file.class(ObjectClass::Car).unwrap();
    // The files describe `vhc()` (up to the km/h conversion).
    let w = vhc();
    for (a, b) in [
        (v.t_s, w.t_s),
        (v.c1, w.c1),
        (v.a_min, w.a_min),
        (v.a_max, w.a_max),
        (v.v_min, w.v_min),
        (v.v_max, w.v_max),
        (v.h_min, w.h_min),
        (v.h_max, w.h_max),
        (v.a_t_min, w.a_t_min),
        (v.a_t_max, w.a_t_max),
        (v.w_min, w.w_min),
        (v.w_max, w.w_max),
    ] {
        assert!((a - b).abs() <= 1e-12 * (1.0 + b.abs()), "{v:?}");
    }
    assert_eq!((v.k, v.lead_model), (w.k, w.lead_model));
    assert!((v.v_t_min - w.v_t_min).abs() < 1e-12 && (v.v_t_max - w.v_t_max).abs() < 1e-12);
    let mut s = set();
    // The lead-speed rows are the ODD's as parsed: S in the ODD exactly, and
    // rows the speed-limited lead keeps by definition (the certificate).
    s.b[0] = v.v_t_max;
    s.b[1] = -v.v_t_min;
    s.certificate.set_hash = safeset::set_hash(&s.a, &s.b);
    s.source_hash = v.source_hash();
    s.params = v
        .params()
        .into_iter()
        .map(|(k, x)| (k.to_string(), x))
        .collect();
    s.write(
        &dir.join("vhc")
            .join(safeset::file_name(&v.name, ObjectClass::Car)),
    )
    .unwrap();
}
