//! Known answers of the checkers on safe sets that are unions of pieces
//! (DESIGN.md section 3.2), with the real CBMC: each piece is checked with
//! the whole union as where the next state must lie.
//!
//! The plant and set are the hand-made ones of [`super::engine_verdicts`]
//! (`e = v - v_T`, `g = h - e/2`, one step `e+ = e + u`, `v_T+ = v_T`,
//! `g+ = g - e - u`; `S`: `|e| <= 4`, `10 <= v_T <= 10.25`, `20 <= g <= 60`).
//!
//! *Crossing pieces*: `P_a = S ∩ {e <= 1}`, `P_b = S ∩ {e >= -1}`, whose
//! union is `S`. `ctl_safe` gives `e+ = 0.1 (g - 40)` in `[-2, 2]` and
//! `g+ = 40 + 0.9 (g - 40)`: `z+` is in `S`, so in the union, but a state of
//! `P_a` with `g > 50` lands at `e+ > 1`, outside `P_a` (and inside `P_b`).
//! SAFE into the union; UNSAFE into `P_a` alone.
//!
//! *A piece that must not be credited*: `P_low = S ∩ {v_T <= 10.15}` and
//! `P_high = {|e| <= 2} ∩ S ∩ {v_T >= 10.1}`. `ctl_fast_lead_push` is
//! `ctl_safe` plus 1.5 where `v_T >= 10.2`. On `P_low` it is `ctl_safe`
//! (lead speeds below 10.2): `|e+| <= 2`, `z+` in `P_low`. On `P_high` at
//! `v_T >= 10.2` and `g > 45` it gives `e+ = 0.1 (g - 40) + 1.5 > 2`: `z+`
//! misses `P_high` by its `e` row and `P_low` by its lead-speed row (`v_T+ =
//! v_T >= 10.2 > 10.15`), though every command row of `P_low` (`|e+| <= 4`,
//! `g+` in `[20, 60]`) holds there. A checker that credited `P_low` without
//! its state-only rows would prove that piece; the known answer is UNSAFE.

use crate::engine as common;

use common::{set, unit, vhc};
use portcheck::check::cells::{Geometry, Maximisers};
use portcheck::check::{CheckOptions, JobResult};
use portcheck::config::model::Model;
use portcheck::config::vhc::{ObjectClass, Vhc};
use portcheck::safeset::union::Reach;
use portcheck::safeset::{Piece, SafeSet};
use portcheck_results::verdict::{Verdict, Violated};
use std::time::Duration;

fn opts(falsify_samples: usize) -> CheckOptions {
    super::engine_verdicts::opts(Duration::from_secs(60), falsify_samples)
}

/// `S` with the rows `row . z <= rhs` added.
fn piece(s: &SafeSet, rows: &[([f64; 3], f64)]) -> Piece {
    let mut p = Piece {
        a: s.a.clone(),
        b: s.b.clone(),
    };
    for (r, rhs) in rows {
        p.a.push(r.to_vec());
        p.b.push(*rhs);
    }
    p
}

/// `e <= 1` and `-e <= 1`.
const E_AT_MOST_1: ([f64; 3], f64) = ([1.0, -1.0, 0.0], 1.0);
const E_AT_LEAST_MINUS_1: ([f64; 3], f64) = ([-1.0, 1.0, 0.0], 1.0);

fn crossing(s: &SafeSet) -> Vec<Piece> {
    vec![piece(s, &[E_AT_MOST_1]), piece(s, &[E_AT_LEAST_MINUS_1])]
}

pub fn credited(s: &SafeSet) -> Vec<Piece> {
    vec![
        piece(s, &[([0.0, 1.0, 0.0], 10.15)]),
        piece(
            s,
            &[
                ([1.0, -1.0, 0.0], 2.0),
                ([-1.0, 1.0, 0.0], 2.0),
                ([0.0, -1.0, 0.0], -10.1),
            ],
        ),
    ]
}

/// Piece `i` of `pieces` checked with `reach`.
fn run(
    entry: &str,
    v: &Vhc,
    pieces: &[Piece],
    i: usize,
    reach: Reach,
    o: &CheckOptions,
) -> JobResult {
    let set = Reach::piece_as_set(&set(v), &pieces[i]);
    super::engine_verdicts::run_into(unit(entry), v, set, reach, o)
}

#[test]
fn states_handed_to_another_piece_are_safe_into_the_union() {
    let v = vhc();
    let pieces = crossing(&set(&v));
    for samples in [300, 0] {
        for i in 0..2 {
            let r = run(
                "ctl_safe",
                &v,
                &pieces,
                i,
                Reach::Union(pieces.clone()),
                &opts(samples),
            );
            assert_eq!(
                r.verdict,
                Verdict::Safe,
                "piece {i}, samples {samples}: {:?}",
                r.notes
            );
        }
    }
    // Into P_a alone the same code leaves it (e+ > 1 where g > 50).
    let r = run("ctl_safe", &v, &pieces, 0, Reach::Itself, &opts(300));
    let Verdict::Unsafe { counterexample: cx } = &r.verdict else {
        panic!("{:?}", r.verdict)
    };
    let g = cx.state[2] - 0.5 * (cx.state[0] - cx.state[1]);
    assert!(g > 50.0 - 1e-9, "{cx:?}");
}

#[test]
fn a_piece_is_credited_only_with_its_state_rows() {
    let v = vhc();
    let pieces = credited(&set(&v));
    let union = Reach::Union(pieces.clone());
    // P_low: the push is off there, SAFE.
    let r = run(
        "ctl_fast_lead_push",
        &v,
        &pieces,
        0,
        union.clone(),
        &opts(300),
    );
    assert_eq!(r.verdict, Verdict::Safe, "{:?}", r.notes);
    // P_high: UNSAFE, by falsification and by the cells alone.
    for samples in [300, 0] {
        let r = run(
            "ctl_fast_lead_push",
            &v,
            &pieces,
            1,
            union.clone(),
            &opts(samples),
        );
        let Verdict::Unsafe { counterexample: cx } = &r.verdict else {
            panic!("samples {samples}: {:?}", r.verdict)
        };
        let (e, vt) = (cx.state[0] - cx.state[1], cx.state[1]);
        let g = cx.state[2] - 0.5 * e;
        assert!(vt >= 10.2 && g > 45.0 - 1e-9, "{cx:?}");
        let Violated::Containment { piece, excess, .. } = cx.violated else {
            panic!("{cx:?}")
        };
        // The piece z+ misses least, and by how much (by hand).
        let e_next = 0.1 * (g - 40.0) + 1.5;
        let want = (vt - 10.15).min(e_next - 2.0);
        assert!(
            piece.is_some() && (excess - want).abs() < 1e-6,
            "{cx:?}: want {want}"
        );
    }
}

/// The requirement of a cell of `P_high` where the lead is fast: `P_low`
/// admits the widest commands there on its command rows, but its lead-speed
/// row fails on the whole cell, so the cell is judged into `P_high`.
#[test]
fn a_cell_is_judged_into_a_piece_that_holds_its_successors() {
    let v = vhc();
    let s = set(&v);
    let pieces = credited(&s);
    let model = Model::new(&v);
    let high = Reach::piece_as_set(&s, &pieces[1]);
    let geo = Geometry::reaching(&model, &high, &Reach::Union(pieces.clone()));
    // v in [vt - 2, vt + 2], h with g in [20, 60].
    let (lo, hi) = (vec![8.2, 10.2, 19.0], vec![12.25, 10.25, 61.0]);
    let req = geo.requirement(0, &lo, &hi, Maximisers::Vertex).unwrap();
    assert_eq!(
        req.target,
        Some(1),
        "judged into P_low: [{}, {}]",
        req.lo,
        req.hi
    );
    // Into P_high the command keeps |e+| <= 2: e+ = e + u, so at e = 2 no
    // command above 0 is admissible (and at e = -2 none below 0).
    assert!(
        req.hi <= 1e-9 && req.lo >= -1e-9,
        "[{}, {}]",
        req.lo,
        req.hi
    );
    // Into itself (one polytope) the same geometry credits the same piece alone.
    let own = Geometry::reaching(&model, &high, &Reach::Itself);
    assert_eq!(
        own.requirement(0, &lo, &hi, Maximisers::Vertex)
            .unwrap()
            .target,
        Some(0)
    );
}

/// The hand-made crate checking `entry`, with its ODD in the physical
/// profile and the sensor range a hazard (its set never comes near a
/// standstill or the sensor range, so the known answers above stand), and
/// `pieces` of its set written as a certified schema-2 union beside its VHC.
fn hand_union_crate(
    entry: &str,
    pieces: fn(&SafeSet) -> Vec<Piece>,
) -> (
    crate::common::Crate,
    Vhc,
    portcheck::safeset::union::SafeUnion,
) {
    use portcheck::safeset::certificate::verify_pieces;
    use portcheck::safeset::reacquisition::semantics_of_union;
    use portcheck::safeset::union::SafeUnion;
    let c = crate::common::hand_crate(entry);
    let odd = c.path("vhc/odd.toml");
    let text = std::fs::read_to_string(&odd).unwrap();
    assert!(text.contains("v_min_kmh = 1.08\n") && text.contains("profile = \"paper\"\n"));
    std::fs::write(
        &odd,
        text.replace("v_min_kmh = 1.08\n", "v_min_kmh = 0.0\n")
            .replace("profile = \"paper\"\n", "profile = \"physical\"\n")
            + "\n[boundaries]\nh_max = \"hazard\"\n",
    )
    .unwrap();
    let v = portcheck::config::vhc::load(&c.path("vhc/hand.toml"))
        .unwrap()
        .classes[&ObjectClass::Car]
        .clone();
    let mut meta = set(&v);
    meta.source_hash = v.source_hash();
    meta.params = v
        .params()
        .into_iter()
        .map(|(k, x)| (k.to_string(), x))
        .collect();
    let pieces = pieces(&meta);
    meta.semantics = semantics_of_union(&pieces, &v);
    meta.certificate = verify_pieces(&pieces, &meta, &v).unwrap();
    let union = SafeUnion::new(meta, pieces);
    union.write(&c.path("vhc/hand.car.safeset.json")).unwrap();
    (c, v, union)
}

/// End to end (`cargo portcheck check`) on [`hand_union_crate`]: `hand_safe`
/// is `ctl_safe`, SAFE piece by piece; `hand_full` (`u = 8`, `e+ = e + 8 >
/// 4`) is UNSAFE, the counterexample naming the piece `z+` misses least.
#[test]
fn a_union_file_is_checked_end_to_end() {
    let (c, _, _) = hand_union_crate("hand_safe", crossing);
    let out = c.run(&["check", "-v", "--timeout", "60"], &[]);
    let text = crate::common::terminal(&out);
    assert_eq!(out.status.code(), Some(0), "{text}");
    assert!(text.contains("piece 1 of 2"), "{text}");

    c.edit(
        "Cargo.toml",
        "entry = \"hand_safe\"",
        "entry = \"hand_full\"",
    );
    let json = c.path("target/results.json");
    let out = c.run(
        &[
            "check",
            "--format",
            "json",
            "--output",
            json.to_str().unwrap(),
        ],
        &[],
    );
    assert_eq!(
        out.status.code(),
        Some(10),
        "{}",
        crate::common::terminal(&out)
    );
    let results = std::fs::read_to_string(&json).unwrap();
    assert!(results.contains("\"piece\""), "{results}");
}

/// The filter `cargo portcheck supervisor` generates into the union of
/// [`hand_union_crate`], behind a controller that always proposes full
/// throttle: the filter keeps `z+` in
/// the union by construction (tests/integration/supervisor.rs), and the
/// controller returns its result, so the job is SAFE through the
/// supervisor's contract, piece by piece. The contract applies because the
/// generated file is byte-identical to what the generator makes of the
/// certified union.
#[test]
fn a_controller_behind_the_filter_into_a_union_is_safe_through_its_contract() {
    let (c, _, _) = hand_union_crate("hand_guarded", crossing);
    let out = std::process::Command::new(crate::common::BIN)
        .args([
            "portcheck",
            "supervisor",
            "--class",
            "car",
            "--lang",
            "c",
            "--vhc",
        ])
        .arg(c.path("vhc/hand.toml"))
        .arg("--out")
        .arg(c.path("c"))
        .output()
        .unwrap();
    let text = crate::common::terminal(&out);
    assert!(
        out.status.success() && text.contains("in 2 piece(s)"),
        "{text}"
    );
    std::fs::write(
        c.path("c/guard.c"),
        "#include \"hand.h\"\n#include \"sup_hand_car.h\"\n\
         double hand_guarded(double v, double vt, double h, double v_set)\n{\n\
             double z[SUP_HAND_CAR_N];\n    (void)v_set;\n    z[0] = v;\n    z[1] = vt;\n    z[2] = h;\n\
             return sup_hand_car_filter(z, 8.0);\n}\n",
    )
    .unwrap();
    c.edit(
        "c/hand.h",
        "#endif",
        "double hand_guarded(double v, double vt, double h, double v_set);\n#endif",
    );
    c.edit(
        "Cargo.toml",
        "sources = [\"c/hand.c\"]",
        "sources = [\"c/hand.c\", \"c/guard.c\", \"c/sup_hand_car.c\"]\nsupervisors = [\"c/sup_hand_car.c\"]",
    );
    let out = c.run(&["check", "-v", "--timeout", "60"], &[]);
    let text = crate::common::terminal(&out);
    assert_eq!(out.status.code(), Some(0), "{text}");
    assert!(
        text.contains("piece 1 of 2: proof: modular, through the contract of sup_hand_car")
            && !text.contains("does not apply"),
        "{text}"
    );
}

/// [`hand_union_crate`] with the pieces of [`credited`] and
/// `hand_fast_lead_push` (`ctl_fast_lead_push`): UNSAFE in piece 1 only.
/// The native screen of the pieces puts piece 1 first, so the job is UNSAFE
/// without a proof of piece 0.
#[test]
fn the_piece_the_controller_leaves_natively_is_checked_first() {
    let (c, _, _) = hand_union_crate("hand_fast_lead_push", credited);
    let out = c.run(&["check", "-v", "--timeout", "60"], &[]);
    let text = crate::common::terminal(&out);
    assert_eq!(out.status.code(), Some(10), "{text}");
    assert!(
        text.contains("piece 1 of 2") && !text.contains("piece 0 of 2"),
        "{text}"
    );
}

/// A box on which no piece holds the successors of every state: the whole
/// hand-made `S` checked into the union of `S ∩ {v_T <= 10.15}` and
/// `S ∩ {v_T >= 10.1}` (the same set, so every state has a piece), and an
/// initial box spanning lead speeds 10 to 10.25 m/s, where each piece's
/// lead-speed row fails somewhere. `ctl_accel` (`u = 8`, `e+ = e + 8 > 4`)
/// is UNSAFE; with falsification off, the box must be split, never proved:
/// the goto evaluator's branch and bound and the cells alike.
#[test]
fn a_box_no_piece_holds_is_never_proved() {
    let v = vhc();
    let s = set(&v);
    let pieces = vec![
        piece(&s, &[([0.0, 1.0, 0.0], 10.15)]),
        piece(&s, &[([0.0, -1.0, 0.0], -10.1)]),
    ];
    let o = opts(0);
    let job = portcheck::check::Job {
        unit: unit("ctl_accel"),
        model: Model::new(&v),
        set: s.clone(),
        reach: Reach::Union(pieces.clone()),
        params: portcheck::controller::Params {
            v_d: 30.0,
            t_hd: 1.8,
            class: ObjectClass::Car,
            extra: Default::default(),
        },
        supervisor: None,
    };
    let r = portcheck::goto::check(&job, &o, &|m| eprintln!("[accel] {m}"));
    assert!(
        matches!(r.verdict, Verdict::Unsafe { .. }),
        "{:?}\n{:#?}",
        r.verdict,
        r.notes
    );
    let r = run(
        "ctl_accel",
        &v,
        &[s.a.iter().zip(&s.b).fold(
            Piece {
                a: vec![],
                b: vec![],
            },
            |mut p, (a, b)| {
                p.a.push(a.clone());
                p.b.push(*b);
                p
            },
        )],
        0,
        Reach::Union(pieces),
        &o,
    );
    assert!(
        matches!(r.verdict, Verdict::Unsafe { .. }),
        "{:?}",
        r.verdict
    );
}
