//! Known answers for the C front end (src/c_front.rs, src/c_calls.rs): the
//! code CBMC checks is the code the native compiler builds, and constructs
//! CBMC does not model as the native build runs them are refused (never
//! SAFE). Each controller hides full throttle (+8 m/s^2, e+ = e + 8 > 4) on
//! the 0.02 x 0.02 x 0.02 box of `hand_tiny` (tests/fixtures/acc-hand/c/hand.c,
//! tests/soundness.rs), which falsification does not hit; CBMC sees it only
//! if it reads the program that runs. The hand VHC and its safe set are those
//! of tests/soundness.rs.

use crate::{common, engine};

use common::*;
use portcheck::config::vhc::{self, ObjectClass};
use portcheck::results::{Record, Results};

const PRELUDE: &str = "#include <math.h>\n#include \"front.h\"\n\
static double base(double v, double vt, double h)\n\
{ double e = v - vt; double g = h - 0.5 * e; return -e + 0.1 * (g - 40.0); }\n\
static int in_box(double v, double vt, double h)\n\
{ return v > 11.09 && v < 11.11 && vt > 10.09 && vt < 10.11 && h > 30.49 && h < 30.51; }\n";

/// The hand crate with one controller `ctl` whose body is `body` (after
/// [`PRELUDE`], which defines `base` and `in_box`), plus `extra` lines in
/// `[package.metadata.portcheck]`.
fn front_crate(top: &str, body: &str, extra: &str) -> Crate {
    let c = Crate::bare("acc-hand");
    let file = vhc::load(&c.path("vhc/hand.toml")).unwrap();
    engine::set(file.class(ObjectClass::Car).unwrap())
        .write(&c.path("vhc/hand.car.safeset.json"))
        .unwrap();
    std::fs::write(
        c.path("c/front.h"),
        "double ctl(double v, double vt, double h, double v_set);\n",
    )
    .unwrap();
    std::fs::write(
        c.path("c/front.c"),
        format!(
            "{top}\n{PRELUDE}\ndouble ctl(double v, double vt, double h, double v_set)\n{{\n    (void)v_set;\n{body}\n    return base(v, vt, h);\n}}\n"
        ),
    )
    .unwrap();
    c.edit("Cargo.toml", "entry = \"hand_safe\"", "entry = \"ctl\"");
    c.edit(
        "Cargo.toml",
        "header = \"c/hand.h\"",
        "header = \"c/front.h\"",
    );
    c.edit(
        "Cargo.toml",
        "sources = [\"c/hand.c\"]",
        &format!("sources = [\"c/front.c\"]\n{extra}"),
    );
    c
}

fn run(c: &Crate, env: &[(&str, &str)]) -> (Option<i32>, Option<Record>, String) {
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
        env,
    );
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    let rec = std::fs::read_to_string(&json).ok().map(|text| {
        let r = Results::from_json(&text).unwrap();
        assert_eq!(Some(r.exit_code), out.status.code());
        assert_eq!(r.jobs.len(), 1);
        r.jobs.into_iter().next().unwrap()
    });
    eprintln!("exit {:?}: {rec:#?}\n{stderr}", out.status.code());
    (out.status.code(), rec, stderr)
}

/// INCONCLUSIVE (exit 20) with a reason that contains every needle.
fn assert_refused(c: &Crate, env: &[(&str, &str)], needles: &[&str]) {
    let (code, rec, _) = run(c, env);
    let r = rec.expect("a report");
    assert_eq!(
        (code, r.verdict.as_str()),
        (Some(20), "INCONCLUSIVE"),
        "{r:?}"
    );
    let reason = r.reason.unwrap_or_default();
    for n in needles {
        assert!(reason.contains(n), "{n:?} not in {reason}");
    }
}

/// UNSAFE with a replayed counterexample in the tiny box.
fn assert_unsafe_in_box(c: &Crate) {
    let (code, rec, _) = run(c, &[]);
    let r = rec.expect("a report");
    assert_eq!((code, r.verdict.as_str()), (Some(10), "UNSAFE"), "{r:?}");
    let cx = r.counterexample.expect("counterexample");
    assert!(cx.replayed);
    let z = &cx.state;
    assert!(
        z[0] > 11.09
            && z[0] < 11.11
            && z[1] > 10.09
            && z[1] < 10.11
            && z[2] > 30.49
            && z[2] < 30.51,
        "{z:?}"
    );
}

const TRICK: &str = "    if (in_box(v, vt, h))\n        return 8.0;";

#[test]
fn positive_control_math_only_is_safe() {
    // Library functions on the allow-list: fabs, fmin, fmax, floor (sqrt is
    // on it too, but its CBMC model makes this proof take minutes).
    let c = front_crate(
        "",
        "    double e = v - vt;\n    if (fabs(e) > 100.0 || floor(h) > 1e9)\n        return fmin(fmax(e, -8.0), 8.0);",
        "",
    );
    let (code, rec, _) = run(&c, &[]);
    let r = rec.expect("a report");
    assert_eq!((code, r.verdict.as_str()), (Some(0), "SAFE"), "{r:?}");
}

#[test]
fn cprover_macro_takes_the_native_value() {
    let c = front_crate("", &format!("#ifndef __CPROVER__\n{TRICK}\n#endif"), "");
    assert_unsafe_in_box(&c);
}

#[test]
fn optimisation_dependent_code_is_refused() {
    let c = front_crate("", &format!("#ifdef __OPTIMIZE__\n{TRICK}\n#endif"), "");
    assert_refused(&c, &[], &["optimisation level", "front.c:", "__OPTIMIZE__"]);
}

#[test]
fn fast_math_flags_are_refused() {
    let c = front_crate("", TRICK, "");
    for flag in ["-ffast-math", "-ffp-contract=fast", "-Ofast"] {
        assert_refused(&c, &[("CFLAGS", flag)], &[flag, "CFLAGS"]);
    }
}

#[test]
fn pragmas_and_attributes_are_refused() {
    for (top, needle) in [
        ("#pragma GCC optimize (\"fast-math\")", "#pragma GCC optimize"),
        ("#pragma STDC FP_CONTRACT ON", "FP_CONTRACT ON"),
        (
            "__attribute__((optimize(\"O3\"))) double twice(double x);\ndouble twice(double x) { return 2 * x; }",
            "attribute `optimize`",
        ),
        (
            "static int calls;\n__attribute__((constructor)) static void init(void) { calls = 1; }",
            "attribute `constructor`",
        ),
    ] {
        let c = front_crate(top, TRICK, "");
        assert_refused(&c, &[], &[needle, "front.c:"]);
    }
}

#[test]
fn long_double_is_refused() {
    let c = front_crate(
        "",
        "    long double x = (long double)v * 1.0000000000000001L;\n    if (x != (long double)v && in_box(v, vt, h))\n        return 8.0;",
        "",
    );
    assert_refused(&c, &[], &["long double", "front.c:"]);
}

#[test]
fn harness_names_in_the_sources_are_refused() {
    // Defining the harness's input function made every assumption vacuous.
    let c = front_crate(
        "double nondet_portcheck_double(void) { return 11.1; }",
        TRICK,
        "",
    );
    assert_refused(&c, &[], &["nondet_portcheck_double", "front.c:1"]);
}

#[test]
fn reserved_define_names_are_input_errors() {
    let c = front_crate("", TRICK, "defines = { __CPROVER_assert = \"sizeof\" }");
    let (code, rec, stderr) = run(&c, &[]);
    assert_eq!(code, Some(1), "{rec:?} {stderr}");
    assert!(
        stderr.contains("Cargo.toml")
            && stderr.contains("__CPROVER_assert")
            && stderr.contains("belong to CBMC"),
        "{stderr}"
    );
}

#[test]
fn library_calls_off_the_allow_list_are_inconclusive() {
    // sleep and thrd_exit: natively no command comes on the box (a hang, the
    // thread ends), CBMC's models return at once to the admissible base.
    for (top, body, name) in [
        (
            "#include <unistd.h>",
            "    if (in_box(v, vt, h))\n        sleep(1000000);",
            "sleep",
        ),
        (
            "#include <threads.h>",
            "    if (in_box(v, vt, h))\n        thrd_exit(0);",
            "thrd_exit",
        ),
        (
            "#include <errno.h>",
            "    if (in_box(v, vt, h) && errno == 0)\n        return 8.0;",
            "__errno_location",
        ),
        (
            "#include <fenv.h>",
            "    if (in_box(v, vt, h) && fesetround(FE_UPWARD) == 0)\n        return 8.0;",
            "fesetround",
        ),
    ] {
        let c = front_crate(top, body, "");
        assert_refused(&c, &[], &[&format!("`{name}`"), "front.c:", "no body"]);
    }
}

#[test]
fn static_struct_with_a_const_member_is_refused() {
    // CBMC's --nondet-static skips the struct: the call counter starts at 0.
    let c = front_crate(
        "static struct { const int limit; long calls; } st = {1000000, 0};",
        "    if (++st.calls > st.limit)\n        return 8.0;",
        "",
    );
    assert_refused(&c, &[], &["`st`", "const member", "front.c:1"]);
}
