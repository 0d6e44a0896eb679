//! The physical profile's safe sets of the case study (DESIGN.md sections
//! 1.1, 2, 3.2): computed from copies of `vhc/` with the ODD's profile set
//! to physical, certified, written as schema 2, and holding the physically
//! safe states that the paper profile's committed sets exclude.

use portcheck::config::vhc::{self, Boundary, ObjectClass, Profile, Vhc};
use portcheck::safeset::compute::{self, RcisOptions};
use portcheck::safeset::{self, Reacquisition, SafeSet, Semantics};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).to_path_buf()
}

/// `vhc/` copied into `dir` with the physical profile (the lead's floor of
/// 1 km/h kept, vhc3's own 1.8 km/h floor removed).
pub fn physical_copy(dir: &Path) {
    for name in ["vhc1", "vhc2", "vhc3"] {
        let text = std::fs::read_to_string(root().join(format!("vhc/{name}.toml"))).unwrap();
        let text = text.replace("v_T_min_kmh = 1.8\n", "");
        std::fs::write(dir.join(format!("{name}.toml")), text).unwrap();
    }
    let odd = std::fs::read_to_string(root().join("vhc/odd.toml")).unwrap();
    assert!(odd.contains("profile = \"paper\"\n"));
    std::fs::write(
        dir.join("odd.toml"),
        odd.replace("profile = \"paper\"\n", ""),
    )
    .unwrap();
}

pub fn class(dir: &Path, name: &str, c: ObjectClass) -> Vhc {
    vhc::load(&dir.join(format!("{name}.toml")))
        .unwrap()
        .classes[&c]
        .clone()
}

fn committed(name: &str) -> SafeSet {
    let v = vhc::load(&root().join(format!("vhc/{name}.toml")))
        .unwrap()
        .classes[&ObjectClass::Car]
        .clone();
    SafeSet::load_for(
        &root()
            .join("vhc")
            .join(safeset::file_name(name, ObjectClass::Car)),
        &v,
    )
    .unwrap()
}

fn excess(set: &SafeSet, z: &[f64]) -> f64 {
    set.violation(z).1
}

/// Each set converges, certifies, round-trips through schema 2 and holds
/// the probes (buffered commands 0): a stopped ego behind a lead
/// driving off at 20 m/s at 6 m and 50 m, and v = 10, v_T = 30 at 100 m
/// (vhc1, vhc2) or 40 m (vhc3). The paper profile's committed sets exclude
/// some of them.
#[test]
fn physical_sets_hold_the_probes_the_paper_sets_exclude() {
    let dir = tempfile::tempdir().unwrap();
    physical_copy(dir.path());
    let mut paper_excluded = 0;
    for (name, h_fast) in [("vhc1", 100.0), ("vhc2", 100.0), ("vhc3", 40.0)] {
        let v = class(dir.path(), name, ObjectClass::Car);
        assert_eq!(
            (v.profile, v.sensor_range),
            (Profile::Physical, Boundary::Exit)
        );
        let set = compute::compute(&v, &RcisOptions::default()).unwrap();
        assert!(set.certificate.checked);
        assert_eq!(set.schema, safeset::SCHEMA_2);
        let path = dir.path().join(safeset::file_name(name, ObjectClass::Car));
        set.write(&path).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(
            text.contains("\"profile\": \"physical\"") && text.contains("\"pieces\""),
            "{name}"
        );
        let back = SafeSet::load_for(&path, &v).unwrap();
        assert_eq!(back, set);
        let Semantics::Physical {
            reacquisition: Reacquisition::UpTo(v_reacq),
            ..
        } = set.semantics
        else {
            panic!("{name}: no re-acquisition speed");
        };
        assert!(v_reacq > 10.0 && v_reacq <= v.v_max, "{name}: {v_reacq}");
        let paper = committed(name);
        let k = v.k;
        for x in [[0.0, 20.0, 6.0], [0.0, 20.0, 50.0], [10.0, 30.0, h_fast]] {
            let mut z = x.to_vec();
            z.extend(std::iter::repeat_n(0.0, k));
            assert!(
                excess(&set, &z) <= 0.0,
                "{name} {z:?}: {}",
                excess(&set, &z)
            );
            if excess(&paper, &z) > 0.0 {
                paper_excluded += 1;
            }
        }
    }
    assert!(
        paper_excluded >= 3,
        "the paper sets exclude only {paper_excluded} probes"
    );
}

/// A schema-2 file of more than one piece is refused by name, not read as
/// its first piece; an exit other than h_max is refused.
#[test]
fn a_union_of_pieces_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    physical_copy(dir.path());
    let v = class(dir.path(), "vhc1", ObjectClass::Pedestrian);
    let set = compute::compute(&v, &RcisOptions::default()).unwrap();
    let mut j: serde_json::Value = serde_json::from_str(&set.to_json()).unwrap();
    let piece = j["pieces"][0].clone();
    j["pieces"] = serde_json::json!([piece.clone(), piece]);
    let path = dir.path().join("two.json");
    let err = SafeSet::from_json(&path, &j.to_string())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("union of 2 polytopes") && err.contains("two.json"),
        "{err}"
    );
    let mut j: serde_json::Value = serde_json::from_str(&set.to_json()).unwrap();
    j["exits"] = serde_json::json!(["h_min"]);
    let err = SafeSet::from_json(&path, &j.to_string())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("h_min") && err.contains("only boundary"),
        "{err}"
    );
}

/// The exit is benign for a job only when the re-acquisition speed covers
/// every speed of the set; otherwise the job checks h_max as a hazard, and
/// says why.
#[test]
fn the_sensor_range_is_a_hazard_where_reacquisition_falls_short() {
    let dir = tempfile::tempdir().unwrap();
    physical_copy(dir.path());
    let v = class(dir.path(), "vhc3", ObjectClass::Car);
    let set = compute::compute(&v, &RcisOptions::default()).unwrap();
    let (b, why) = set.sensor_range_for(36.1);
    assert_eq!(b, Boundary::Hazard);
    let why = why.unwrap();
    assert!(
        why.starts_with("vhc3 car: a lead appearing at 200 m cannot be avoided above"),
        "{why}"
    );
    assert!(why.contains("set speed 36.1 m/s"), "{why}");
    // The paper profile has no exit at all.
    assert_eq!(
        committed("vhc3").sensor_range_for(10.0),
        (Boundary::Hazard, None)
    );
}
