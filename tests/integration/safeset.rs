//! The committed case-study safe sets: probe states from physical reasoning,
//! the certificate, tampering, and a fresh computation.

use portcheck::config::vhc::{self, ObjectClass, Vhc};
use portcheck::safeset::compute::{self, RcisOptions};
use portcheck::safeset::{self, SafeSet};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).to_path_buf()
}

fn vhc(name: &str, class: ObjectClass) -> Vhc {
    vhc::load(&root().join("vhc").join(format!("{name}.toml")))
        .unwrap()
        .classes[&class]
        .clone()
}

fn set_of(v: &Vhc) -> Option<SafeSet> {
    let path = root()
        .join("vhc")
        .join(safeset::file_name(&v.name, v.class));
    path.exists().then(|| SafeSet::load_for(&path, v).unwrap())
}

fn state(v: &Vhc, x: [f64; 3]) -> Vec<f64> {
    let mut z = x.to_vec();
    z.extend(std::iter::repeat_n(0.0, v.k));
    z
}

/// Following at 20 m/s with a 3 s gap, and crawling behind a crawling lead
/// with 10 m, are safe; closing at 20 m/s on a lead 40 m ahead is not
/// (the ego needs (30^2 - 10^2)/(2*3.8) > 100 m even without delay).
#[test]
fn committed_sets_contain_safe_and_exclude_unsafe_probes() {
    let mut seen = 0;
    for name in ["vhc1", "vhc2", "vhc3"] {
        let v = vhc(name, ObjectClass::Car);
        let Some(set) = set_of(&v) else { continue };
        seen += 1;
        assert!(set.certificate.checked && set.certificate.worst_slack >= 0.0);
        assert!(
            set.contains(&state(&v, [20.0, 20.0, 60.0]), 0.0),
            "{name}: (20, 20, 60)"
        );
        assert!(
            set.contains(&state(&v, [0.5, 0.5, 10.0]), 0.0),
            "{name}: (0.5, 0.5, 10)"
        );
        assert!(
            !set.contains(&state(&v, [30.0, 10.0, 40.0]), 0.0),
            "{name}: (30, 10, 40)"
        );
    }
    assert_eq!(
        seen, 3,
        "the case-study sets of vhc1, vhc2 and vhc3 are committed"
    );
}

#[test]
fn committed_vhc1_and_vhc3_sets_pass_the_independent_certificate() {
    for name in ["vhc1", "vhc3"] {
        let v = vhc(name, ObjectClass::Car);
        let set = set_of(&v).expect("car set committed");
        let cert = compute::verify(&set, &v).unwrap();
        assert!(cert.checked && cert.worst_slack >= 0.0, "{name}");
    }
}

#[test]
fn tampered_sets_are_rejected() {
    let v = vhc("vhc1", ObjectClass::Pedestrian);
    let path = root()
        .join("vhc")
        .join(safeset::file_name(&v.name, v.class));
    let text = std::fs::read_to_string(&path).unwrap();
    let mut set = SafeSet::from_json(&path, &text).unwrap();
    // Loosen one inequality: the hash no longer matches.
    set.b[0] += 1.0;
    let err = SafeSet::from_json(&path, &set.to_json()).unwrap_err();
    assert!(err.to_string().contains("set_hash"), "{err}");
    // Re-hashing by hand does not help: the certificate check fails, because
    // relaxing a facet of a tight invariant set breaks invariance or the ODD.
    set.certificate.set_hash = safeset::set_hash(&set.a, &set.b);
    let relaxed = compute::verify(&set, &v);
    assert!(relaxed.is_err(), "a relaxed set must not certify");
    // A VHC that changed is caught by source_hash.
    let mut other = v.clone();
    other.a_min = -3.5;
    let err = SafeSet::load_for(&path, &other).unwrap_err();
    assert!(err.to_string().contains("source_hash"), "{err}");
}

/// A vhc1 / pedestrian set computed without
/// a robustness margin, so at its corners the best command puts the next state
/// exactly on a facet (LP bounds showed misses of up to 2e-12, scaled). It is
/// invariant at best, never robustly so: the certificate, which asks every
/// state for a command keeping `z+` `margin` inside `S`, must reject it, and
/// name the condition that fails.
#[test]
fn a_set_without_robustness_margin_is_rejected() {
    let v = vhc("vhc1", ObjectClass::Pedestrian);
    let path = root()
        .join("tests/data")
        .join("vhc1.pedestrian.no-margin.safeset.json");
    let mut set = SafeSet::load_for(&path, &v).unwrap();
    // Its ODD rows went through scaling and back: add them verbatim, so that
    // `S ⊆ ODD` holds without an LP and the invariance check is reached.
    let (odd, odd_rhs) = portcheck::config::model::Model::new(&v).odd();
    set.a.extend(odd);
    set.b.extend(odd_rhs);
    set.certificate.set_hash = safeset::set_hash(&set.a, &set.b);
    let err = compute::verify(&set, &v).unwrap_err().to_string();
    assert!(
        err.contains("no admissible command") && err.contains("not invariant"),
        "{err}"
    );
    // The recomputed set of the same VHC passes.
    let fresh = set_of(&v).expect("pedestrian set committed");
    assert!(compute::verify(&fresh, &v).unwrap().worst_slack >= 0.0);
}

#[test]
fn fresh_computation_is_certified_and_deterministic() {
    let v = vhc("vhc1", ObjectClass::Pedestrian);
    let a = compute::compute(&v, &RcisOptions::default()).unwrap();
    let b = compute::compute(&v, &RcisOptions::default()).unwrap();
    assert!(a.certificate.checked);
    assert_eq!((&a.a, &a.b), (&b.a, &b.b), "same inputs, same inequalities");
    // The pedestrian is walking: creeping 10 m behind is safe, 20 m/s at 30 m
    // is not. (Standing still with a_1 = 0 is not in the set either: the
    // disturbance can push v below 0 before a new command acts.)
    assert!(a.contains(&state(&v, [0.5, 1.0, 10.0]), 0.0));
    assert!(!a.contains(&state(&v, [0.0, 1.0, 10.0]), 0.0));
    assert!(!a.contains(&state(&v, [20.0, 1.0, 30.0]), 0.0));
}

#[test]
fn an_impossible_vhc_gives_an_error_not_a_file() {
    // A lead that brakes at 10 m/s^2 while the ego manages 0.5: nothing is safe.
    let mut v = vhc("vhc1", ObjectClass::Pedestrian);
    v.a_min = -0.5;
    v.a_t_min = -10.0;
    v.v_t_max = 30.0;
    let err = compute::compute(
        &v,
        &RcisOptions {
            max_iterations: 200,
        },
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("empty")
            || err.contains("cannot converge")
            || err.contains("did not converge"),
        "{err}"
    );
}
