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

/// A supervisor keeps its physical set with the sensor range as an exit,
/// so its contract proves nothing for a job that sees h_max as a hazard
/// (its speeds reach above the re-acquisition speed): vhc1's physical set,
/// its generated supervisor (the contract matches it) and the supervised
/// ACC at 130 km/h; the job checks the code as it is, and says why.
#[test]
fn the_supervisor_contract_is_not_applied_where_the_job_sees_an_exit_as_a_hazard() {
    use portcheck::config::model::Model;
    use portcheck::supervisor::contract_for;
    let dir = tempfile::tempdir().unwrap();
    let vhc_dir = dir.path().join("vhc");
    std::fs::create_dir(&vhc_dir).unwrap();
    physical_copy(&vhc_dir);
    let v = class(&vhc_dir, "vhc1", ObjectClass::Car);
    let set = compute::compute(&v, &RcisOptions::default()).unwrap();
    let set_path = vhc_dir.join(safeset::file_name("vhc1", ObjectClass::Car));
    set.write(&set_path).unwrap();
    let Semantics::Physical {
        sensor_range: Boundary::Exit,
        reacquisition: Reacquisition::UpTo(v_reacq),
    } = set.semantics
    else {
        panic!(
            "not a physical set with h_max as an exit: {:?}",
            set.semantics
        );
    };
    let v_d = 130.0 / 3.6;
    assert!(
        v.v_max.max(v_d) > v_reacq,
        "re-acquisition covers every speed: {v_reacq}"
    );
    let model = Model::new(&v);
    let manifest = supervised_crate(&dir.path().join("crate"), &model, &set, 130.0);
    // The contract itself matches: only the job's boundaries can turn it away.
    let sup = dir.path().join("crate/c/sup_vhc1_car.c");
    assert!(contract_for(
        &model,
        (&set, &portcheck::safeset::union::Reach::Itself),
        &set_path,
        std::slice::from_ref(&sup)
    )
    .unwrap()
    .is_some());
    let jobs = crate::common::plan_of(manifest, &[], None);
    assert_eq!(jobs.len(), 1);
    let job = &jobs[0];
    assert_eq!(job.model.vhc.sensor_range, Boundary::Hazard);
    assert!(
        job.subject.supervisor().is_none(),
        "the contract was applied to a job that sees h_max as a hazard"
    );
    assert!(
        job.notes
            .iter()
            .any(|n| n.contains("the supervisor's contract does not apply")),
        "{:?}",
        job.notes
    );
}

/// A crate in `dir` (its manifest returned): the supervised ACC of
/// examples/acc-gap-supervised on vhc1's car class (`../vhc/vhc1.toml`),
/// with the supervisor generated for `set` and the set speed `v_d_kmh`.
pub fn supervised_crate(
    dir: &Path,
    model: &portcheck::config::model::Model,
    set: &SafeSet,
    v_d_kmh: f64,
) -> PathBuf {
    use portcheck::supervisor::{Lang, Supervisor, DEFAULT_MARGIN_REL};
    let c = dir.join("c");
    std::fs::create_dir_all(&c).unwrap();
    for f in [
        "acc-gap-supervised/c/acc_supervised.c",
        "acc-gap-supervised/c/acc_supervised.h",
        "acc-gap/c/acc.c",
        "acc-gap/c/acc.h",
    ] {
        let from = root().join("examples").join(f);
        std::fs::copy(&from, c.join(from.file_name().unwrap())).unwrap();
    }
    for (name, text) in Supervisor::new(model, set, DEFAULT_MARGIN_REL)
        .unwrap()
        .render(Lang::C)
        .unwrap()
    {
        std::fs::write(c.join(name), text).unwrap();
    }
    std::fs::create_dir_all(dir.join("src")).unwrap();
    std::fs::write(dir.join("src/lib.rs"), "").unwrap();
    let manifest = dir.join("Cargo.toml");
    std::fs::write(
        &manifest,
        format!(
            "[package]\nname = \"guarded\"\nversion = \"0.1.0\"\nedition = \"2021\"\n\n\
             [package.metadata.portcheck]\nentry = \"acc_supervised_step\"\nheader = \"c/acc_supervised.h\"\n\
             sources = [\"c/acc_supervised.c\", \"c/sup_vhc1_car.c\", \"c/acc.c\"]\ninclude-dirs = [\"c\"]\n\
             supervisors = [\"c/sup_vhc1_car.c\"]\nvhc = [\"../vhc/vhc1.toml\"]\nclasses = [\"car\"]\n\n\
             [package.metadata.portcheck.roles]\nv = \"v_ego\"\nv_T = \"v_lead\"\nh = \"gap\"\nv_d = \"v_set\"\n\
             t_hd = \"t_gap\"\na_1 = \"prev\"\ncommand = \"return\"\n\n\
             [package.metadata.portcheck.params]\nv_d_kmh = [{v_d_kmh:?}]\nt_hd_s = [1.8]\n"
        ),
    )
    .unwrap();
    manifest
}
