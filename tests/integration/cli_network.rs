//! Network mode through the real binary: a controller crate that declares
//! `[package.metadata.portcheck.network]` is checked by the three steps
//! (integration, CBMC on the deployment code with the reduced network, the
//! exact verifier) and the JSON report carries the combined verdict, the
//! counterexample and a note per step.
//!
//! Known answers by construction (the argument is in tests/integration/network_verify.rs,
//! the set and the networks in tests/integration/network_support): the network equal to
//! the contracting affine law `u = -kappa (v - v_T)` keeps the set (SAFE, exit
//! 0); the expanding law `u = +kappa (v - v_T)` leaves it at `|v - v_T| = D`
//! (UNSAFE, exit 10, replayed by the crate's C); deployment code generated from
//! other weights than the weight file fails step 1 (UNSAFE at the state that
//! shows the difference).

use crate::common;
use crate::network_support;

use common::*;
use network_support::*;
use portcheck::network::Network;
use portcheck::results::Record;

fn crate_with(net: &Network, shipped: &Network) -> Crate {
    let c = Crate {
        dir: tempfile::tempdir().unwrap(),
    };
    write_crate(c.dir.path(), net, shipped);
    c
}

/// The one job's record and the raw JSON record (parsed with serde_json).
fn run(c: &Crate, code: i32) -> (Record, serde_json::Value) {
    let r = check_json(c, &[], &[], code);
    assert_eq!(r.exit_code, code);
    assert_eq!(r.jobs.len(), 1, "{:?}", r.jobs);
    let raw: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(c.path("results.json")).unwrap()).unwrap();
    (r.jobs[0].clone(), raw["jobs"][0].clone())
}

/// The note of the step whose text starts with `prefix`.
fn step<'a>(r: &'a Record, prefix: &str) -> &'a str {
    r.notes
        .iter()
        .find(|n| n.starts_with(prefix))
        .unwrap_or_else(|| panic!("no {prefix:?} note in {:?}", r.notes))
}

#[test]
fn safe_network_is_safe_through_all_three_steps() {
    let net = law(-kappa(), 4);
    let c = crate_with(&net, &net);
    let (r, raw) = run(&c, 0);
    assert_eq!(raw["verdict"], "SAFE", "{raw}");
    assert_eq!(
        (r.controller.as_str(), r.vhc.as_str()),
        ("nn_test", "nntest")
    );
    assert!(raw["counterexample"].is_null(), "{raw}");
    assert!(raw["reason"].is_null(), "{raw}");
    assert!(step(&r, "step 1 (integration): SAFE").contains("representative states"));
    assert!(step(&r, "step 2 (CBMC, reduced network): SAFE").contains("reduced network 3-2-1"));
    step(&r, "step 3 (verifier): SAFE");
}

#[test]
fn unsafe_network_is_unsafe_with_a_replayed_counterexample() {
    let net = law(kappa(), 2);
    let c = crate_with(&net, &net);
    let (r, raw) = run(&c, 10);
    assert_eq!(raw["verdict"], "UNSAFE", "{raw}");
    step(&r, "step 1 (integration): SAFE");
    step(&r, "step 3 (verifier): UNSAFE");
    // The replayed counterexample decides the job: CBMC's step is not run.
    assert!(
        step(&r, "step 2 (CBMC, reduced network): INCONCLUSIVE").contains("not run"),
        "{:?}",
        r.notes
    );
    let cex = r.counterexample.as_ref().expect("UNSAFE carries its state");
    assert!(cex.replayed, "{cex:?}");
    assert_eq!(raw["counterexample"]["replayed"], true);
    let s = set();
    assert!(s.contains(&cex.state, 1e-9), "{:?} not in S", cex.state);
    // Growing |v - v_T|: the counterexample sits on a |delta| = D face and
    // its next state leaves S (independent one-step evaluation).
    let delta = cex.state[0] - cex.state[1];
    assert!((delta.abs() - D).abs() < 1e-3 * D, "{:?}", cex.state);
    let m = portcheck::config::model::Model::new(&vhc());
    let cmd = net.command(&cex.state, &params());
    assert!((cmd - cex.command).abs() < 1e-9, "{cmd} vs {}", cex.command);
    let next = m.step(&cex.state, m.sat(cmd), cex.a_t, cex.w);
    assert!(!s.contains(&next, 1e-9), "z+ = {next:?} is still in S");
}

#[test]
fn deployment_that_disagrees_with_the_weight_file_fails_step_1() {
    let net = law(-kappa(), 4);
    let mut shipped = net.clone();
    shipped.layers[1].bias[0] += 1e-6; // the command differs everywhere
    let c = crate_with(&net, &shipped);
    let (r, raw) = run(&c, 10);
    assert_eq!(raw["verdict"], "UNSAFE", "{raw}");
    step(&r, "step 1 (integration): UNSAFE");
    let cex = r.counterexample.as_ref().expect("UNSAFE carries its state");
    assert!(set().contains(&cex.state, 1e-9), "{:?}", cex.state);
    assert_eq!(
        raw["counterexample"]["violated"]["property"], "integration",
        "{raw}"
    );
    // The difference at the reported state is the shipped bias change.
    let p = params();
    let d = shipped.command(&cex.state, &p) - net.command(&cex.state, &p);
    assert!((d - 1e-6).abs() < 1e-9, "{d}");
}
