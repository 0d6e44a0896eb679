//! Safe sets that are unions of polytopes (DESIGN.md section 3.2): the
//! certificate of a union, and the schema-2 file with several pieces.

use super::common::BIN;
use super::physical_sets::{class, physical_copy};
use portcheck::config::model::Model;
use portcheck::config::vhc::{ObjectClass, Vhc};
use portcheck::safeset::certificate::verify_pieces;
use portcheck::safeset::compute::{self, RcisOptions};
use portcheck::safeset::reacquisition::semantics_of_union;
use portcheck::safeset::slabs;
use portcheck::safeset::union::SafeUnion;
use portcheck::safeset::{Piece, SafeSet};

/// The lead-speed split of the tests: `P_low = S ∩ {v_T <= 1.9}` and
/// `P_high = S ∩ {v_T >= 0.9}` (m/s).
const LOW_TOP: f64 = 1.9;
const HIGH_BOTTOM: f64 = 0.9;

/// `piece` with the row `c v_T <= b` added.
fn with_lead_row(piece: &Piece, n: usize, c: f64, b: f64) -> Piece {
    let mut p = piece.clone();
    let mut row = vec![0.0; n];
    row[1] = c;
    p.a.push(row);
    p.b.push(b);
    p
}

/// The certified physical set of vhc1's pedestrian class (lead speeds
/// 0.28-2.78 m/s) and its VHC.
/// vhc1's physical pedestrian set `S` as the certified union of
/// `S ∩ {v_T <= 1.9}` and `S ∩ {v_T >= 0.9}` (the known answer of
/// [`a_union_whose_pieces_alone_are_not_invariant_is_certified`]).
pub fn certified_split() -> (Vhc, SafeUnion) {
    let (v, set) = pedestrian();
    let (low, high) = split(&v, &set);
    let pieces = vec![low, high];
    let mut union = SafeUnion::new(meta(&v, &set, &pieces), pieces);
    union.set.certificate = verify_pieces(&union.pieces, &union.set, &v).unwrap();
    (v, union)
}

fn pedestrian() -> (Vhc, SafeSet) {
    pedestrian_in(&tempfile::tempdir().unwrap())
}

fn pedestrian_in(dir: &tempfile::TempDir) -> (Vhc, SafeSet) {
    physical_copy(dir.path());
    let v = class(dir.path(), "vhc1", ObjectClass::Pedestrian);
    let set = compute::compute(&v, &RcisOptions::default()).unwrap();
    (v, set)
}

pub fn split(v: &Vhc, set: &SafeSet) -> (Piece, Piece) {
    let n = v.state_names().len();
    let whole = Piece {
        a: set.a.clone(),
        b: set.b.clone(),
    };
    (
        with_lead_row(&whole, n, 1.0, LOW_TOP),
        with_lead_row(&whole, n, -1.0, -HIGH_BOTTOM),
    )
}

/// The file's fields for these pieces: the union's semantics (a lead
/// appearing at the sensor's edge is credited up to the speed at which the
/// two halves together hold every lead speed).
pub fn meta(v: &Vhc, set: &SafeSet, pieces: &[Piece]) -> SafeSet {
    let mut m = set.clone();
    m.semantics = semantics_of_union(pieces, v);
    m
}

/// Known answer. `S` is certified: from every state of `S` some command
/// keeps `z+` margin-inside `S` whatever the lead does. In one cycle the
/// lead's speed changes by `t_s a_T` in `[-0.2, +0.1]` m/s. `P_low` alone
/// is not invariant: at `v_T = 1.9` a lead accelerating at `a_Tmax` leaves
/// it whatever the ego does. `P_high` alone is not invariant: at
/// `v_T = 0.9` a braking lead leaves it. Their union is `S` and invariant,
/// and provably so piece by piece: a state of `P_low` with `v_T <= 1.8`
/// keeps every successor's `v_T <= 1.9` (in `P_low`), one with
/// `v_T > 1.8` keeps every successor's `v_T >= 1.6 >= 0.9` (in `P_high`), and `S`'s
/// command keeps `z+` margin-inside `S`; so the certificate must take the
/// cover over both pieces, and pass.
#[test]
fn a_union_whose_pieces_alone_are_not_invariant_is_certified() {
    let dir = tempfile::tempdir().unwrap();
    let (v, set) = pedestrian_in(&dir);
    let (low, high) = split(&v, &set);
    for (name, p) in [("P_low", &low), ("P_high", &high)] {
        let one = std::slice::from_ref(p);
        let err = verify_pieces(one, &meta(&v, &set, one), &v)
            .expect_err(name)
            .to_string();
        assert!(err.contains("not invariant"), "{name}: {err}");
    }
    let pieces = vec![low, high];
    let m = meta(&v, &set, &pieces);
    let cert = verify_pieces(&pieces, &m, &v).unwrap();
    assert!(cert.checked && cert.worst_slack >= 0.0, "{cert:?}");
    assert!(cert.method.contains("polytope-in-union"), "{}", cert.method);

    // Schema 2 round trip of the two pieces, certificate and all.
    let mut union = SafeUnion::new(m, pieces);
    union.set.certificate = cert;
    let path = dir.path().join("vhc1.pedestrian.safeset.json");
    union.write(&path).unwrap();
    // `--verify` certifies the file beside its VHC.
    let out = std::process::Command::new(BIN)
        .args(["portcheck", "rcis", "--verify"])
        .arg(&path)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("in 2 pieces"), "{stdout}");
    let back = SafeUnion::load(&path).unwrap();
    assert!(
        back == union,
        "the union read back differs from the one written"
    );
    assert_eq!(back.to_json(), std::fs::read_to_string(&path).unwrap());
    verify_pieces(&back.pieces, &back.set, &v).unwrap();
    // A consumer of one polytope refuses it by name.
    let err = SafeSet::load(&path).unwrap_err().to_string();
    assert!(err.contains("union of 2 polytopes"), "{err}");
    // An edited piece no longer matches the certified hash.
    let text = std::fs::read_to_string(&path).unwrap();
    let mut j: serde_json::Value = serde_json::from_str(&text).unwrap();
    j["pieces"][1]["b"][0] = serde_json::json!(j["pieces"][1]["b"][0].as_f64().unwrap() + 1.0);
    let err = SafeUnion::from_json(&path, &j.to_string())
        .unwrap_err()
        .to_string();
    assert!(err.contains("set_hash"), "{err}");
}

/// Known answer. `P_high` enlarged to the ODD's slice `v_T >= 0.9` (every
/// row of `S` dropped) holds `z = (30, 1.0, 40, 0)`: the ego at 30 m/s needs
/// more than 110 m to stop at `a_min = -4` m/s^2 (`c1 = 0.95`), the
/// pedestrian ahead at 1 m/s gains at most a few metres, so from a gap of
/// 40 m every admissible command ends in `h < h_min` for a braking lead. No
/// invariant set contains `z`: the certificate must fail.
#[test]
fn a_union_with_an_enlarged_piece_is_not_certified() {
    let (v, set) = pedestrian();
    let (low, _) = split(&v, &set);
    let n = v.state_names().len();
    let (odd_a, odd_b) = Model::new(&v).odd();
    let enlarged = with_lead_row(&Piece { a: odd_a, b: odd_b }, n, -1.0, -HIGH_BOTTOM);
    let z = [30.0, 1.0, 40.0, 0.0];
    assert!(enlarged.excess(&z) <= 0.0 && low.excess(&z) > 0.0);
    let pieces = vec![low, enlarged];
    let err = verify_pieces(&pieces, &meta(&v, &set, &pieces), &v)
        .unwrap_err()
        .to_string();
    assert!(err.contains("not invariant"), "{err}");
}

/// The lead's lowest speed of the slab tests, km/h: a lead that nearly stops.
const CRAWL_KMH: f64 = 0.1;

/// [`physical_copy`] with the lead's floor lowered to [`CRAWL_KMH`] and no
/// shape row (slabs need none).
fn crawl_copy(dir: &std::path::Path) {
    physical_copy(dir);
    let path = dir.join("odd.toml");
    let odd = std::fs::read_to_string(&path).unwrap();
    assert!(odd.contains("v_T_min_kmh = 1.0\n") && odd.contains("safe_set_t_rel_s = 1.0\n"));
    let odd = odd
        .replace(
            "v_T_min_kmh = 1.0\n",
            &format!("v_T_min_kmh = {CRAWL_KMH}\n"),
        )
        .replace("safe_set_t_rel_s = 1.0\n", "");
    std::fs::write(path, odd).unwrap();
}

/// `z` with `k` buffered commands 0.
fn at(x: [f64; 3], k: usize) -> Vec<f64> {
    let mut z = x.to_vec();
    z.extend(std::iter::repeat_n(0.0, k));
    z
}

/// Known answers, vhc1 pedestrian (lead speeds 0.03-2.78 m/s, h_max 80 m),
/// three slabs. The iteration converges and its union is certified through
/// the cover of neighbouring pieces (each slab alone is left by the lead at
/// its edges), round-trips through schema 2 and certifies again from the
/// file. A stopped ego 6 m behind a walking pedestrian (0.5 m/s) is safe:
/// braking keeps it stopped while the gap grows. An ego at 30 m/s 40 m
/// behind a pedestrian that stops is not: it needs more than 110 m to stop
/// at `c1 a_min = -3.8 m/s^2`.
#[test]
fn slabs_of_a_crawling_pedestrian_converge_and_certify() {
    let dir = tempfile::tempdir().unwrap();
    crawl_copy(dir.path());
    let v = class(dir.path(), "vhc1", ObjectClass::Pedestrian);
    assert!((v.v_t_min - CRAWL_KMH / 3.6).abs() < 1e-12 && v.t_rel.is_none());
    let union = slabs::compute(&v, 3, &RcisOptions::default(), &mut |_| {}).unwrap();
    assert_eq!(union.pieces.len(), 3);
    let cert = &union.set.certificate;
    assert!(cert.checked && cert.worst_slack >= 0.0, "{cert:?}");
    assert!(cert.method.contains("polytope-in-union"), "{}", cert.method);
    let path = dir.path().join("vhc1.pedestrian.safeset.json");
    union.write(&path).unwrap();
    let back = SafeUnion::load(&path).unwrap();
    assert!(
        back == union,
        "the union read back differs from the one written"
    );
    verify_pieces(&back.pieces, &back.set, &v).unwrap();
    assert!(union.contains(&at([0.0, 0.5, 6.0], v.k), 0.0));
    assert!(!union.contains(&at([30.0, 0.1, 40.0], v.k), 0.0));
}

/// Known answers, vhc1..vhc3 car (lead speeds 0.03-36.1 m/s), eight slabs:
/// each union converges and certifies, and holds the probes of the
/// physical sets ([`super::physical_sets`]): a stopped ego behind a lead
/// driving off at 20 m/s at 6 m and 50 m, and v = 10, v_T = 30 at 100 m
/// (vhc1, vhc2) or 40 m (vhc3). An ego at 30 m/s 100 m behind a lead that
/// stops is in none: its braking distance at `c1 a_min` (at most
/// 0.95 * 4 m/s^2) is more than 118 m, beyond the 95 m to `h_min`
/// plus the crawling lead's few centimetres.
#[test]
fn slabs_of_a_stopping_car_hold_the_probes() {
    let dir = tempfile::tempdir().unwrap();
    crawl_copy(dir.path());
    for (name, h_fast) in [("vhc1", 100.0), ("vhc2", 100.0), ("vhc3", 40.0)] {
        let v = class(dir.path(), name, ObjectClass::Car);
        let union = slabs::compute(&v, 8, &RcisOptions::default(), &mut |_| {}).unwrap();
        assert!(union.set.certificate.checked, "{name}");
        assert_eq!(union.pieces.len(), 8, "{name}");
        for x in [[0.0, 20.0, 6.0], [0.0, 20.0, 50.0], [10.0, 30.0, h_fast]] {
            assert!(union.contains(&at(x, v.k), 0.0), "{name} {x:?}");
        }
        assert!(!union.contains(&at([30.0, 0.1, 100.0], v.k), 0.0), "{name}");
    }
}

/// More slabs than a pedestrian's lead speeds (0.03-2.78 m/s) have cycles
/// of speed change (0.4 m/s on vhc1): the slabs are clipped to the range
/// and a slab too narrow for one cycle is an error that says to use fewer
/// slabs, not a crash.
#[test]
fn too_many_slabs_are_an_error_naming_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    crawl_copy(dir.path());
    let v = class(dir.path(), "vhc1", ObjectClass::Pedestrian);
    for s in slabs::slabs(&v, 64).unwrap() {
        assert!(s.lo >= v.v_t_min && s.hi <= v.v_t_max, "{s:?}");
    }
    let err = slabs::compute(&v, 64, &RcisOptions::default(), &mut |_| {}).unwrap_err();
    assert!(err.to_string().contains("use fewer slabs"), "{err}");
}
