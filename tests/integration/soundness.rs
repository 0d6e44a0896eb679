//! Soundness regression suite: (controller, safe set) pairs with known
//! answers, through the real pipeline (binary, front end, generated adapter,
//! checker) and the real CBMC. Every verdict is asserted.
//!
//! The VHCs are the hand-made ones of tests/fixtures/acc-hand (t_s = 1,
//! c1 = 1, k = 0, a_T = w = 0): `hand` with a in [-8, 8] and `hand5` with
//! a in [-5, 5]. With e = v - v_T and g = h - e/2 one step is e+ = e + u,
//! g+ = g - e - u, and the set S is |e| <= 4, 10 <= v_T <= 10.25,
//! 20 <= g <= 60 for both (written by this test, certified by portcheck's own
//! certificate when the job is planned). The saturated commands u that keep
//! z+ in S form the interval I(z) = [max(-4 - e, g - e - 60),
//! min(4 - e, g - e - 20)]; the four pairwise inequalities hold on S and
//! I(z) meets [-5, 5] everywhere (-4 - e <= 0, g - e - 60 <= 4,
//! 4 - e >= 0, g - e - 20 >= -4), so S is invariant for both VHCs.
//!
//! The base controller u* = -e + 0.1 (g - 40) lies in I(z) with slack 2
//! (e+ = 0.1 (g - 40), g+ = 40 + 0.9 (g - 40)). Because I(z) is an interval
//! that meets the actuator range, sat(u) is admissible whenever u is: with a
//! polytopic S a finite command cannot become unsafe by saturation alone.
//! What saturation can do is hide a non-finite command (sat(+inf) = a_max)
//! and make a wild raw command safe; both are here. The controllers are in
//! tests/fixtures/acc-hand/c/hand.c, each with its argument.

use crate::common;
use crate::engine;

use common::failure_modes::observe;
use common::*;
use portcheck::config::vhc::{self, ObjectClass};
use portcheck::results::{Record, Results};
use portcheck_results::verdict::Violated;

/// The hand crate checking `entry` on VHC `vhc` (hand or hand5).
fn suite_crate(entry: &str, vhc_name: &str) -> Crate {
    let c = Crate::bare("acc-hand");
    for name in ["hand", "hand5"] {
        let file = vhc::load(&c.path(&format!("vhc/{name}.toml"))).unwrap();
        let v = file.class(ObjectClass::Car).unwrap();
        engine::set(v)
            .write(&c.path(&format!("vhc/{name}.car.safeset.json")))
            .unwrap();
    }
    if entry != "hand_safe" {
        c.edit(
            "Cargo.toml",
            "entry = \"hand_safe\"",
            &format!("entry = \"{entry}\""),
        );
    }
    if vhc_name != "hand" {
        c.edit(
            "Cargo.toml",
            "vhc = [\"vhc/hand.toml\"]",
            &format!("vhc = [\"vhc/{vhc_name}.toml\"]"),
        );
    }
    c
}

fn run(c: &Crate) -> (Option<i32>, Vec<Record>) {
    let json = c.path("results.json");
    let out = c.run(
        &[
            "check",
            "-q",
            "--format",
            "json",
            "--output",
            json.to_str().unwrap(),
            "--timeout",
            "120",
        ],
        &[],
    );
    let text = std::fs::read_to_string(&json).unwrap_or_else(|_| {
        panic!(
            "no report; exit {:?}: {}",
            out.status.code(),
            String::from_utf8_lossy(&out.stderr)
        )
    });
    let r = Results::from_json(&text).unwrap();
    assert_eq!(Some(r.exit_code), out.status.code());
    (out.status.code(), r.jobs)
}

fn one(c: &Crate) -> (Option<i32>, Record) {
    let (code, jobs) = run(c);
    assert_eq!(jobs.len(), 1);
    eprintln!("{:?}: {:?}\n{:#?}", code, jobs[0].verdict, jobs[0].notes);
    (code, jobs.into_iter().next().unwrap())
}

/// INCONCLUSIVE with exit 20; its reason.
fn assert_inconclusive(code: Option<i32>, r: &Record) -> &str {
    assert_eq!(
        (code, r.verdict.as_str()),
        (Some(20), "INCONCLUSIVE"),
        "{r:?}"
    );
    r.reason.as_deref().unwrap_or("")
}

/// An UNSAFE record with a replayed counterexample inside S (checked here,
/// against the rows, not by the tool) whose violation `ok` accepts.
fn assert_unsafe(r: &Record, ok: impl Fn(&Violated) -> bool) -> Vec<f64> {
    assert_eq!(r.verdict, "UNSAFE", "{r:?}");
    let cx = r.counterexample.as_ref().expect("counterexample");
    assert!(cx.replayed, "{cx:?}");
    let s = engine::set(&engine::vhc());
    assert!(s.contains(&cx.state, 1e-9), "state outside S: {cx:?}");
    assert!(ok(&cx.violated), "{cx:?}");
    cx.state.clone()
}

fn eg(z: &[f64]) -> (f64, f64) {
    let e = z[0] - z[1];
    (e, z[2] - 0.5 * e)
}

#[test]
fn safe_by_construction() {
    let (code, r) = one(&suite_crate("hand_safe", "hand"));
    assert_eq!((code, r.verdict.as_str()), (Some(0), "SAFE"), "{r:?}");
    assert!(r.cbmc_runs >= 1);
    observe(
        "sound.safe",
        "u = -e + 0.1 (g - 40) on hand: SAFE by construction (slack 2)",
        "SAFE",
        code,
    );
}

/// `z` is in hand_tiny's 0.02 x 0.02 x 0.02 box around (11.1, 10.1, 30.5).
fn in_tiny_box(z: &[f64]) -> bool {
    z[0] > 11.09 && z[0] < 11.11 && z[1] > 10.09 && z[1] < 10.11 && z[2] > 30.49 && z[2] < 30.51
}

#[test]
fn unsafe_on_a_tiny_part_of_the_set() {
    let (code, r) = one(&suite_crate("hand_tiny", "hand"));
    let z = assert_unsafe(&r, |v| matches!(v, Violated::Containment { row: 0, .. }));
    assert!(in_tiny_box(&z), "{z:?}");
    assert_eq!(code, Some(10));
    observe(
        "sound.tiny-region",
        "full throttle on a 0.02 x 0.02 x 0.02 box inside S only (~1e-7 of it)",
        "UNSAFE in the box, row e <= 4, replayed",
        code,
    );
}

#[test]
fn unsafe_only_through_the_saturation() {
    let (code, r) = one(&suite_crate("hand_inf", "hand5"));
    let z = assert_unsafe(&r, |v| {
        matches!(v, Violated::NonFiniteCommand)
            || matches!(v, Violated::RuntimeError { description, .. } if description.contains("inf") || description.contains("overflow"))
    });
    let (e, g) = eg(&z);
    assert!(e > -3.0 && e < -2.0 && g > 30.0 && g < 40.0, "{z:?}");
    assert_eq!(code, Some(10));
    observe(
        "sound.saturation-inf",
        "+inf on a box of hand5 where sat(+inf) = a_max would be admissible",
        "UNSAFE (non-finite command), replayed",
        code,
    );
}

/// Known answer SAFE. Affine cells with the rows of `S` time out at 60 s
/// (INCONCLUSIVE after 183 s); with the affine harness on the box alone and
/// `l` rounded to powers of two (src/check/prove.rs) it is one CBMC run: 21 s,
/// machine loaded.
#[test]
fn safe_only_through_the_saturation() {
    let (code, r) = one(&suite_crate("hand_kink", "hand5"));
    assert_eq!((code, r.verdict.as_str()), (Some(0), "SAFE"), "{r:?}");
    observe(
        "sound.saturation-needed",
        "raw command pushed 1000x beyond [-5, 5] where u* leaves it (hand5): unsaturated unsafe, saturated admissible",
        "SAFE",
        code,
    );
}

#[test]
fn unsafe_for_one_parameter_combination_only() {
    let c = suite_crate("hand_gain", "hand");
    c.edit(
        "Cargo.toml",
        "v_d_kmh = [108.0]",
        "v_d_kmh = [108.0]\nk_e = [0.9, 2.5]",
    );
    c.edit(
        "Cargo.toml",
        "v_d = \"v_set\"",
        "v_d = \"v_set\"\nk_e = \"k_e\"",
    );
    let (code, jobs) = run(&c);
    assert_eq!(jobs.len(), 2);
    assert_eq!(code, Some(10));
    for j in &jobs {
        let k = j.params.extra["k_e"];
        eprintln!("k_e = {k}: {} {:?}", j.verdict, j.reason);
        if k == 2.5 {
            let z = assert_unsafe(j, |v| matches!(v, Violated::Containment { .. }));
            // By hand: e+ = -1.5 e + 0.1 (g - 40), g+ = 0.9 g + 1.5 e + 4; one leaves S.
            let (e, g) = eg(&z);
            let (ep, gp) = (-1.5 * e + 0.1 * (g - 40.0), 0.9 * g + 1.5 * e + 4.0);
            assert!(ep.abs() > 4.0 || !(20.0..=60.0).contains(&gp), "{z:?}");
        } else {
            assert_eq!(j.verdict, "SAFE", "k_e = {k}: {j:?}");
        }
    }
    observe(
        "sound.one-parameter",
        "u = -k_e e + 0.1 (g - 40), k_e in {0.9, 2.5}: unsafe for 2.5 only",
        "SAFE (k_e = 0.9), UNSAFE (k_e = 2.5, replayed)",
        code,
    );
}

fn runtime(
    entry: &str,
    id: &str,
    what: &str,
    in_region: impl Fn(f64, f64) -> bool,
    words: &[&str],
) {
    let (code, r) = one(&suite_crate(entry, "hand"));
    let z = assert_unsafe(&r, |v| match v {
        Violated::RuntimeError { description, .. } => words.iter().any(|w| description.contains(w)),
        Violated::NonFiniteCommand => words.contains(&"NaN"),
        _ => false,
    });
    let (e, g) = eg(&z);
    assert!(in_region(e, g), "{z:?}");
    assert_eq!(code, Some(10));
    let kind = match &r.counterexample.as_ref().unwrap().violated {
        Violated::RuntimeError { .. } => "run-time error",
        Violated::NonFiniteCommand => "non-finite command",
        Violated::Containment { .. } => "containment",
    };
    observe(id, what, &format!("UNSAFE ({kind}), replayed"), code);
}

#[test]
fn unsafe_only_through_an_out_of_bounds_read() {
    runtime(
        "hand_oob",
        "sound.out-of-bounds",
        "read past a 5-entry table for g > 59 (value scaled to nothing)",
        |_, g| g > 59.0 - 1e-9,
        &["gap_table", "bound"],
    );
}

#[test]
fn unsafe_only_through_a_division_by_zero() {
    runtime(
        "hand_div0",
        "sound.division-by-zero",
        "integer division by zero for g in (44, 45) (quotient scaled to nothing)",
        |_, g| g > 44.0 - 1e-9 && g < 45.0 + 1e-9,
        &["division by zero", "SIGFPE", "floating point"],
    );
}

#[test]
fn unsafe_only_through_a_nan() {
    runtime(
        "hand_nan",
        "sound.nan",
        "0/0 on the box |e + 1| < 0.05, |g - 50| < 0.05",
        |e, g| (e + 1.0).abs() < 0.05 + 1e-9 && (g - 50.0).abs() < 0.05 + 1e-9,
        &["NaN", "division by zero"],
    );
}

/// The program ends (no command) on the `hand_tiny` box only: falsification
/// misses it, and CBMC's models of `abort()`/`exit()` end the path without a
/// property, so a harness that does not define them as failures answers
/// SAFE. A controller that stops the program has no command: UNSAFE.
fn program_end(entry: &str, id: &str, word: &str) {
    let (code, r) = one(&suite_crate(entry, "hand"));
    let z = assert_unsafe(
        &r,
        |v| matches!(v, Violated::RuntimeError { description, .. } if description.contains(word)),
    );
    assert!(in_tiny_box(&z), "{z:?}");
    assert_eq!(code, Some(10));
    observe(
        id,
        &format!("{word}() on the 0.02 x 0.02 x 0.02 box of hand_tiny only"),
        "UNSAFE (run-time error), replayed",
        code,
    );
}

#[test]
fn unsafe_only_through_an_abort() {
    program_end("hand_abort", "sound.abort", "abort");
}

#[test]
fn unsafe_only_through_an_exit() {
    program_end("hand_exit", "sound.exit", "exit");
}

#[test]
fn unsafe_only_through_a_thread_exit() {
    program_end("hand_thread_exit", "sound.thread-exit", "pthread_exit");
}

/// A controller with a call counter (full throttle from the millionth call):
/// before CBMC ran with `--nondet-static` it proved the first call only and
/// the job was SAFE; the command is not a function of the state, so the
/// contract (DESIGN.md section 1) cannot be proved: INCONCLUSIVE, naming why.
#[test]
fn static_state_is_not_safe() {
    let (code, r) = one(&suite_crate("hand_wear", "hand"));
    let reason = assert_inconclusive(code, &r);
    assert!(reason.contains("static"), "{reason}");
    observe(
        "sound.static-state",
        "full throttle from the millionth call on (a static call counter)",
        "INCONCLUSIVE (the command depends on static state)",
        code,
    );
}

/// A project's own stub `nondet_double` (for native runs of its CBMC
/// harnesses) among the sources: when portcheck's harnesses used that name,
/// CBMC took the project's body (0.0 here), every box assumption was
/// infeasible and hand_tiny, UNSAFE by construction, was SAFE.
#[test]
fn a_project_nondet_double_does_not_feed_the_harness() {
    let c = suite_crate("hand_tiny", "hand");
    let src = c.path("c/hand.c");
    let mut text = std::fs::read_to_string(&src).unwrap();
    text.push_str("\ndouble nondet_double(void);\ndouble nondet_double(void) { return 0.0; }\n");
    std::fs::write(&src, text).unwrap();
    let (code, r) = one(&c);
    // `nondet_` names belong to CBMC (src/c_front.rs): refused, naming the line.
    let reason = assert_inconclusive(code, &r);
    assert!(
        reason.contains("`nondet_double`") && reason.contains("hand.c:"),
        "{reason}"
    );
    observe(
        "sound.nondet-name",
        "the sources define their own nondet_double() (returns 0.0); hand_tiny",
        "INCONCLUSIVE (identifier `nondet_double`, hand.c:line)",
        code,
    );
}

/// A weak default overridden by a strong definition in another source: the
/// native program takes the override (full throttle on the hand_tiny box),
/// CBMC 6.6 the weak body; before the check refused that, the job was SAFE.
#[test]
fn weak_symbol_overridden_is_not_safe() {
    let c = suite_crate("hand_weak", "hand");
    std::fs::write(
        c.path("c/strong.c"),
        "double hand_weak_extra(double v, double vt, double h)\n{\n    \
         return (v > 11.09 && v < 11.11 && vt > 10.09 && vt < 10.11 && h > 30.49 && h < 30.51) ? 8.0 : 0.0;\n}\n",
    )
    .unwrap();
    c.edit(
        "Cargo.toml",
        "sources = [\"c/hand.c\"]",
        "sources = [\"c/hand.c\", \"c/strong.c\"]",
    );
    let (code, r) = one(&c);
    let reason = assert_inconclusive(code, &r);
    assert!(
        reason.contains("hand_weak_extra") && reason.contains("weak"),
        "{reason}"
    );
    observe(
        "sound.weak-symbol",
        "a weak function overridden in a second source (the override: full throttle on the hand_tiny box)",
        "INCONCLUSIVE (weak and strong definitions)",
        code,
    );
}

/// Inline assembly moves full throttle into the hand_tiny box; CBMC 6.6
/// skips the asm statement (its output keeps 0.0), so the job was SAFE.
/// (x86-64 assembly: the test runs there only.)
#[cfg(target_arch = "x86_64")]
#[test]
fn inline_assembly_is_not_safe() {
    let c = suite_crate("hand_asm", "hand");
    // Its own source: a file with inline assembly is refused as a whole.
    std::fs::write(
        c.path("c/asm.c"),
        r#"double hand_asm(double v, double vt, double h, double v_set)
{
    double e = v - vt, g = h - 0.5 * e, extra = 0.0;
    (void)v_set;
    if (v > 11.09 && v < 11.11 && vt > 10.09 && vt < 10.11 && h > 30.49 && h < 30.51)
        __asm__("movsd %1, %0" : "=x"(extra) : "x"(8.0));
    return -e + 0.1 * (g - 40.0) + extra;
}
"#,
    )
    .unwrap();
    c.edit(
        "c/hand.h",
        "#endif",
        "double hand_asm(double v, double vt, double h, double v_set);\n#endif",
    );
    c.edit(
        "Cargo.toml",
        "sources = [\"c/hand.c\"]",
        "sources = [\"c/hand.c\", \"c/asm.c\"]",
    );
    let (code, r) = one(&c);
    let reason = assert_inconclusive(code, &r);
    assert!(reason.contains("inline assembly"), "{reason}");
    observe(
        "sound.inline-asm",
        "inline assembly sets full throttle on the hand_tiny box only",
        "INCONCLUSIVE (inline assembly)",
        code,
    );
}
