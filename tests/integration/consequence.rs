//! The consequence of an UNSAFE (DESIGN.md section 4.1), end to end through
//! `cargo portcheck check`: on the hand-made VHC (tests/fixtures/acc-hand,
//! lead at constant speed 10..10.25 m/s, no disturbance, t_s = 1 s) one
//! controller that really collides and one that leaves the safe set only
//! where leaving it is harmless.

use crate::common::{check_json, Crate};
use crate::engine;
use portcheck::config::vhc::{self, ObjectClass};
use portcheck::consequence::closed_loop::{End, Hazard};
use portcheck::consequence::Kind;

/// The hand crate with one controller `ctl` (v, v_T, h, v_d) whose body is `body`.
fn hand(body: &str) -> Crate {
    let c = Crate::bare("acc-hand");
    std::fs::write(
        c.path("c/cons.h"),
        "double ctl(double v, double vt, double h, double v_set);\n",
    )
    .unwrap();
    std::fs::write(
        c.path("c/cons.c"),
        format!(
            "double ctl(double v, double vt, double h, double v_set)\n{{\n    double e = v - vt, g = h - 0.5 * e;\n    (void)v_set;\n{body}\n}}\n"
        ),
    )
    .unwrap();
    c.edit("Cargo.toml", "entry = \"hand_safe\"", "entry = \"ctl\"");
    c.edit(
        "Cargo.toml",
        "header = \"c/hand.h\"",
        "header = \"c/cons.h\"",
    );
    c.edit(
        "Cargo.toml",
        "sources = [\"c/hand.c\"]",
        "sources = [\"c/cons.c\"]",
    );
    c
}

fn write_set(c: &Crate) {
    let file = vhc::load(&c.path("vhc/hand.toml")).unwrap();
    engine::set(file.class(ObjectClass::Car).unwrap())
        .write(&c.path("vhc/hand.car.safeset.json"))
        .unwrap();
}

fn human(c: &Crate) -> String {
    let out = c.run(&["check", "-q", "--timeout", "60"], &[]);
    assert_eq!(out.status.code(), Some(10));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn full_throttle_is_a_collision_with_its_time_and_trajectory() {
    // Full throttle everywhere: from any state of S the ego closes on the
    // lead at 8 m/s^2 more each second. The headway (t_hmin) and speed
    // limits are lifted from the ODD so that the collision margin is the
    // hazard reached first (the set stays inside the ODD).
    let c = hand("    (void)g;\n    return 8.0;");
    c.edit("vhc/odd.toml", "t_hmin_s = 0.9", "t_hmin_s = 0.0");
    c.edit("vhc/odd.toml", "v_max_kmh = 129.6", "v_max_kmh = 360.0");
    write_set(&c);
    let r = check_json(&c, &[], &[], 10);
    let job = &r.jobs[0];
    assert_eq!(job.verdict, "UNSAFE");
    let q = job
        .consequence
        .as_ref()
        .expect("an UNSAFE carries a consequence");
    let Kind::Hazard { hazard, t, state } = &q.kind else {
        panic!("{}", q.describe());
    };
    assert_eq!(*hazard, Hazard::CollisionMargin, "{}", q.describe());
    assert!(*t >= 1.0 && *t <= 10.0, "{t}");
    assert!(state[2] < 5.0, "{state:?}");
    let w = q.witness.as_ref().unwrap();
    assert_eq!(w.trajectory.end, End::Hazard { hazard: *hazard });
    assert_eq!(w.trajectory.t.last(), Some(t));
    // Before the hazard every state keeps its margin (the run stops at the first).
    for z in &w.trajectory.z[..w.trajectory.z.len() - 1] {
        assert!(z[2] >= 5.0, "{z:?}");
    }
    // The same in the JSON text and the human line, consequence first.
    let text = std::fs::read_to_string(c.path("results.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["jobs"][0]["consequence"]["kind"], "hazard");
    assert_eq!(v["jobs"][0]["consequence"]["hazard"], "collision-margin");
    let h = human(&c);
    let want = format!("UNSAFE (hazard: collision margin at {t:.1} s)");
    assert!(h.contains(&want), "{want} not in\n{h}");
    assert!(
        h.contains(&format!("collision margin broken at t = {t:.1} s")),
        "{h}"
    );
}

#[test]
fn braking_out_of_a_conservative_set_is_a_set_exit() {
    // Full braking on the small box of hand_tiny: the ego drops 8 m/s below
    // the lead, out of S (|v - v_T| <= 4), and the base controller brings it
    // back behind the lead: the gap only grows, no hazard is reachable.
    let c = hand(
        "    if (v > 11.09 && v < 11.11 && vt > 10.09 && vt < 10.11 && h > 30.49 && h < 30.51)\n        return -8.0;\n    return -e + 0.1 * (g - 40.0);",
    );
    write_set(&c);
    let r = check_json(&c, &[], &[], 10);
    let job = &r.jobs[0];
    let q = job
        .consequence
        .as_ref()
        .expect("an UNSAFE carries a consequence");
    let Kind::SetExit {
        closest_margin_m, ..
    } = &q.kind
    else {
        panic!("{}", q.describe());
    };
    assert!(*closest_margin_m > 0.0);
    assert!(q.searched >= 1 && q.horizon_s == 60.0);
    let w = q.witness.as_ref().unwrap();
    assert_eq!(w.trajectory.end, End::Horizon);
    // It did leave the set.
    assert!(w.trajectory.leaves_at(0.0).is_some());
    let text = std::fs::read_to_string(c.path("results.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["jobs"][0]["consequence"]["kind"], "set-exit");
    let h = human(&c);
    assert!(h.contains("UNSAFE (set exit)"), "{h}");
    assert!(h.contains("no hazard within 60 s"), "{h}");
}
