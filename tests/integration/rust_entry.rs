//! Rust entry points: the generated driver, the interval branch and bound,
//! and falsification-only entry points, on controllers whose answer is known
//! by construction (tests/fixtures/rust-ctl/src/lib.rs, the hand-made set of
//! tests/fixtures/engine; argument in tests/integration/engine_verdicts.rs).

use crate::engine as common;

use portcheck::check::JobResult;
use portcheck::config::model::Model;
use portcheck::config::vhc::ObjectClass;
use portcheck::controller::metadata::{self, RustEntry};
use portcheck::controller::Params;
use portcheck::rust::bnb::{self, BnbJob, BnbOptions};
use portcheck::rust::driver::{self, Driver};
use portcheck_results::verdict::{Verdict, Violated};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

fn fixture() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/rust-ctl")
}

/// One driver per entry point, all in one target directory (built once each).
fn driver(function: &str, generic: bool) -> Driver {
    driver_prev(function, generic, 0)
}

fn driver_prev(function: &str, generic: bool, previous: usize) -> Driver {
    static BUILD: Mutex<()> = Mutex::new(());
    let _one_at_a_time = BUILD.lock().unwrap_or_else(|e| e.into_inner());
    let mut c = metadata::read("rust-ctl", &fixture().join("Cargo.toml")).unwrap();
    c.target_dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("rust-entry");
    c.name = format!("rust_ctl_{}", function.rsplit("::").next().unwrap());
    c.rust = Some(RustEntry {
        function: function.into(),
        generic,
        previous,
        line: 1,
    });
    driver::build(&c).unwrap_or_else(|e| panic!("{e}"))
}

fn run(function: &str, generic: bool, opts: BnbOptions) -> JobResult {
    let v = common::vhc();
    run_on(driver(function, generic), &v, common::set(&v), opts)
}

/// On the hand-made set with one cycle of delay (`z = [v, v_T, h, a_1]`).
fn run_delay(function: &str, previous: usize, opts: BnbOptions) -> JobResult {
    let v = common::vhc_delay();
    run_on(
        driver_prev(function, true, previous),
        &v,
        common::set_delay(&v),
        opts,
    )
}

fn run_on(
    driver: Driver,
    v: &portcheck::config::vhc::Vhc,
    set: portcheck::safeset::SafeSet,
    opts: BnbOptions,
) -> JobResult {
    let function = driver.function.clone();
    let job = BnbJob {
        driver,
        model: Model::new(v),
        set,
        reach: portcheck::safeset::union::Reach::Itself,
        params: Params {
            v_d: 30.0,
            t_hd: 1.8,
            class: ObjectClass::Car,
            extra: BTreeMap::new(),
        },
    };
    let r = bnb::check(&job, &opts, &|m| eprintln!("[{function}] {m}"));
    eprintln!("[{function}] {:?}\n[{function}] {:?}", r.verdict, r.notes);
    r
}

fn opts(falsify_samples: usize) -> BnbOptions {
    BnbOptions {
        threads: 2,
        falsify_samples,
        ..BnbOptions::default()
    }
}

fn stat(r: &JobResult, key: &str) -> usize {
    let line = r.notes.iter().find(|n| n.starts_with("stats:")).unwrap();
    line.split_whitespace()
        .find_map(|kv| kv.strip_prefix(&format!("{key}=")))
        .unwrap()
        .parse()
        .unwrap()
}

// ---- previous commands (k = 1) --------------------------------------------

/// `rust_ctl::delay` reads a_1 and acts on the predicted state: SAFE (slack
/// 2, fixture docs), with the boxes split over a_1 as well (it is a
/// coordinate the controller reads), in interval and in affine mode.
#[test]
fn delay_law_reading_a1_is_proved() {
    for affine in [false, true] {
        let r = run_delay(
            "rust_ctl::delay",
            1,
            BnbOptions {
                affine,
                ..opts(200)
            },
        );
        assert_eq!(r.verdict, Verdict::Safe, "affine {affine}: {:?}", r.notes);
        assert!(stat(&r, "cells_proved") + stat(&r, "cells_proved_affine") >= 1);
        if affine {
            assert!(stat(&r, "cells_proved_affine") >= 1, "{:?}", r.notes);
        }
    }
}

/// The same law with the pending command's sign wrong: UNSAFE at a_1 = 8
/// (fixture docs), also without falsification (the branch and bound's own
/// screen), with a counterexample in S whose a_1 the command depends on.
#[test]
fn delay_law_with_a1_sign_error_is_unsafe() {
    for samples in [0, 200] {
        let r = run_delay("rust_ctl::delay_wrong_sign", 1, opts(samples));
        let Verdict::Unsafe { counterexample: cx } = &r.verdict else {
            panic!("{:?}", r.verdict)
        };
        assert!(cx.replayed && cx.state.len() == 4, "{cx:?}");
        let v = common::vhc_delay();
        assert!(common::set_delay(&v).contains(&cx.state, 1e-9), "{cx:?}");
        // The command is the law's at this state, a_1 included.
        let (e, a1) = (cx.state[0] - cx.state[1], cx.state[3]);
        let g = cx.state[2] - e / 2.0;
        let u = -(e - a1) + 0.1 * (g - e + a1 - 40.0);
        assert!((cx.command - u).abs() < 1e-9, "{cx:?} vs {u}");
        // Violated through a_1: with the sign right the same state is admissible.
        assert!(a1.abs() > 0.5, "{cx:?}");
    }
}

/// A law that ignores the pending command (previous = 0, the k = 0 safe law)
/// is UNSAFE on the delayed plant: at e = -4, a_1 = 8, g = 60, e+' = 10 > 4.
/// a_1 keeps its full range in every box.
#[test]
fn ignoring_the_pending_command_is_unsafe() {
    let r = run_delay("rust_ctl::safe", 0, opts(0));
    assert!(
        matches!(r.verdict, Verdict::Unsafe { .. }),
        "{:?}",
        r.verdict
    );
}

// ---- affine enclosures ------------------------------------------------------

/// `rust_ctl::tight` is SAFE with slack 0.2 (fixture docs). Intervals see
/// `u = -e + 0.19 (g - 40)` as a range over a box, so they need boxes much
/// smaller than the set; the affine form `l.z + d` is exact up to rounding,
/// so a box closes whenever its LPs do. Affine mode must prove it with at
/// least 10 times fewer boxes than the interval mode needs (or than the
/// cap at which the interval mode gives up).
#[test]
fn affine_mode_closes_a_linear_law_with_far_fewer_boxes() {
    let affine = run("rust_ctl::tight", true, opts(0));
    assert_eq!(affine.verdict, Verdict::Safe, "{:?}", affine.notes);
    assert!(stat(&affine, "cells_proved_affine") >= 1);
    let interval = run(
        "rust_ctl::tight",
        true,
        BnbOptions {
            affine: false,
            max_cells: 20_000,
            ..opts(0)
        },
    );
    assert!(
        matches!(
            interval.verdict,
            Verdict::Safe | Verdict::Inconclusive { .. }
        ),
        "{:?}",
        interval.verdict
    );
    assert_eq!(stat(&interval, "cells_proved_affine"), 0);
    assert!(
        stat(&interval, "cells") >= 10 * stat(&affine, "cells"),
        "interval {} boxes, affine {}",
        stat(&interval, "cells"),
        stat(&affine, "cells")
    );
}

/// `rust_ctl::tight_unsafe` (`e+ = 0.21 (g - 40)`: beyond 4 for g > 59.05,
/// below -4 for g < 20.95) stays UNSAFE in affine mode.
#[test]
fn affine_mode_keeps_an_unsafe_linear_law_unsafe() {
    let r = run("rust_ctl::tight_unsafe", true, opts(0));
    let Verdict::Unsafe { counterexample: cx } = &r.verdict else {
        panic!("{:?}", r.verdict)
    };
    assert!(cx.replayed);
    let g = cx.state[2] - (cx.state[0] - cx.state[1]) / 2.0;
    assert!(!(20.9..=59.1).contains(&g), "{cx:?}");
}

#[test]
fn safe_by_construction_is_proved() {
    let r = run("rust_ctl::safe", true, opts(200));
    assert_eq!(r.verdict, Verdict::Safe);
    assert!(stat(&r, "cells_proved") + stat(&r, "cells_proved_affine") >= 1);
    assert_eq!(stat(&r, "ambiguous"), 0);
}

#[test]
fn full_acceleration_is_unsafe_with_a_replayed_counterexample() {
    let r = run("rust_ctl::accel", true, opts(0));
    let Verdict::Unsafe { counterexample: cx } = &r.verdict else {
        panic!("{:?}", r.verdict)
    };
    assert!(cx.replayed);
    assert_eq!(cx.command, 8.0);
    // Row 0 is e <= 4; e+ = e + 8.
    let e = cx.state[0] - cx.state[1];
    assert!(
        matches!(cx.violated, Violated::Containment { row: 0, excess, .. } if (excess - (e + 8.0 - 4.0)).abs() < 1e-9),
        "{cx:?}"
    );
}

/// The unsafe side of the branch is 0.06 % of S: without the falsification's
/// sampling the branch and bound splits the ambiguous boxes until one lies in it.
#[test]
fn thin_unsafe_sliver_is_found_by_branch_and_bound() {
    let r = run("rust_ctl::sliver", true, opts(0));
    let Verdict::Unsafe { counterexample: cx } = &r.verdict else {
        panic!("{:?}", r.verdict)
    };
    assert!((cx.state[0] - cx.state[1] - 1.0).abs() < 0.0025, "{cx:?}");
    assert!(stat(&r, "ambiguous") >= 1 && stat(&r, "cells_split") >= 1);
}

/// `v < 10.1` straddles the initial box: the interval run never picks a
/// side (ambiguous), the affine run keeps both sides apart, each judged on
/// the states its constraint allows.
#[test]
fn ambiguous_comparison_runs_both_sides() {
    let r = run("rust_ctl::ambiguous", true, opts(0));
    assert_eq!(r.verdict, Verdict::Safe);
    assert!(stat(&r, "ambiguous") >= 1, "{:?}", r.notes);
    assert!(stat(&r, "enumerated_paths") >= 2, "{:?}", r.notes);
}

#[test]
fn f64_only_entry_is_never_safe() {
    let r = run("rust_ctl::plain", false, opts(200));
    match &r.verdict {
        Verdict::Inconclusive { reason } => {
            assert!(reason.contains(bnb::NO_PROOF_BACKEND), "{reason}")
        }
        v => panic!("{v:?}"),
    }
    let r = run("rust_ctl::plain_accel", false, opts(200));
    assert!(
        matches!(r.verdict, Verdict::Unsafe { .. }),
        "{:?}",
        r.verdict
    );
}

/// `rust_ctl::type_dependent`: the interval and affine instantiations
/// compute the safe law (they would prove every box), the f64 one is unsafe
/// on a sliver the sampling misses. The enclosures at the sampled states do
/// not hold the f64 command: INCONCLUSIVE (it was SAFE), naming the cause.
#[test]
fn an_entry_point_whose_f64_instantiation_differs_is_never_safe() {
    let r = run("rust_ctl::type_dependent", true, opts(200));
    match &r.verdict {
        Verdict::Inconclusive { reason } => assert!(
            reason.contains("does not enclose its f64 command")
                && reason.contains("type_dependent"),
            "{reason}"
        ),
        Verdict::Unsafe { counterexample } => {
            // Also a correct answer (the sliver), but not the one this test is about.
            panic!("the sampling hit the sliver: {counterexample:?}")
        }
        v => panic!("{v:?}"),
    }
}

#[test]
fn a_panic_in_s_is_a_runtime_error() {
    let r = run("rust_ctl::panics", true, opts(500));
    let Verdict::Unsafe { counterexample: cx } = &r.verdict else {
        panic!("{:?}", r.verdict)
    };
    assert!(
        matches!(&cx.violated, Violated::RuntimeError { description, .. } if description.contains("index out of bounds")),
        "{cx:?}"
    );
    assert!(cx.state[0] - cx.state[1] > 3.0);
}

// ---- through `cargo portcheck` ---------------------------------------------

fn portcheck(args: &[&str]) -> std::process::Output {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    std::process::Command::new(env!("CARGO_BIN_EXE_cargo-portcheck"))
        .arg("portcheck")
        .args(args)
        .arg("--manifest-path")
        .arg(root.join("examples/acc-gap-rs/Cargo.toml"))
        .output()
        .unwrap()
}

/// The Rust case-study controller is UNSAFE on vhc1 like the C version
/// (README), with a counterexample replayed on the f64 instantiation.
#[test]
fn case_study_rust_controller_is_unsafe_on_vhc1_like_c() {
    let json = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("acc-gap-rs-vhc1.json");
    let out = portcheck(&[
        "check",
        "-q",
        "--vhc",
        "vhc1",
        "--format",
        "json",
        "--output",
        json.to_str().unwrap(),
    ]);
    assert_eq!(
        out.status.code(),
        Some(10),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r =
        portcheck::results::Results::from_json(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let job = &r.jobs[0];
    assert_eq!(
        (
            job.controller.as_str(),
            job.entry.as_str(),
            job.verdict.as_str()
        ),
        ("acc_gap_rs", "acc_gap_rs::control", "UNSAFE")
    );
    let cx = job.counterexample.as_ref().unwrap();
    assert!(cx.replayed && cx.state.len() == 4, "{cx:?}");
    // SARIF and JUnit point at the entry point's `fn` in the crate.
    let lib = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/acc-gap-rs/src/lib.rs");
    let at = job
        .entry_location
        .as_ref()
        .expect("the Rust entry point is located");
    assert_eq!(at.file, lib);
    let line = std::fs::read_to_string(&lib)
        .unwrap()
        .lines()
        .nth(at.line - 1)
        .unwrap()
        .to_string();
    assert!(line.contains("fn control"), "line {}: {line}", at.line);
    let sarif: serde_json::Value = serde_json::from_str(&portcheck::report::sarif::render(
        &r,
        Path::new(env!("CARGO_MANIFEST_DIR")),
    ))
    .unwrap();
    let pl = &sarif["runs"][0]["results"][0]["locations"][0]["physicalLocation"];
    assert_eq!(
        pl["artifactLocation"]["uri"],
        "examples/acc-gap-rs/src/lib.rs"
    );
    assert_eq!(pl["region"]["startLine"], at.line);
    // The command is the controller's: recompute it.
    let p = portcheck_float::Params {
        v_d: job.params.v_d,
        t_hd: job.params.t_hd,
        class: portcheck_float::Class::Car,
    };
    assert_eq!(
        acc_gap_rs::control(cx.state[0], cx.state[1], cx.state[2], &p).to_bits(),
        cx.command.to_bits()
    );
}

/// A VHC without a safe set is an input error before any verdict, as for C
/// (a copy of acc-gap-rs checked against a copy of vhc3.toml alone).
#[test]
fn missing_safe_set_is_an_input_error() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let d = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(d.path().join("src")).unwrap();
    std::fs::create_dir_all(d.path().join("vhc")).unwrap();
    std::fs::copy(
        root.join("examples/acc-gap-rs/src/lib.rs"),
        d.path().join("src/lib.rs"),
    )
    .unwrap();
    std::fs::copy(root.join("vhc/vhc3.toml"), d.path().join("vhc/vhc3.toml")).unwrap();
    std::fs::copy(root.join("vhc/odd.toml"), d.path().join("vhc/odd.toml")).unwrap();
    // Pinned versions: no registry index needed.
    std::fs::copy(root.join("Cargo.lock"), d.path().join("Cargo.lock")).unwrap();
    let support = toml::Value::String(root.join("crates/portcheck-float").display().to_string());
    std::fs::write(
        d.path().join("Cargo.toml"),
        format!(
            "[package]\nname = \"acc-gap-rs\"\nversion = \"0.1.0\"\nedition = \"2021\"\n[workspace]\n\
             [dependencies]\nportcheck-float = {{ path = {support} }}\n\
             [package.metadata.portcheck]\nvhc = [\"vhc/vhc3.toml\"]\n\
             [package.metadata.portcheck.rust]\nfunction = \"acc_gap_rs::control\"\n"
        ),
    )
    .unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_cargo-portcheck"))
        .args(["portcheck", "check", "-q", "--manifest-path"])
        .arg(d.path().join("Cargo.toml"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("no safe set for (vhc3, car)") && err.contains("cargo portcheck rcis"),
        "{err}"
    );
}

/// A controller that does not return is INCONCLUSIVE (the driver is killed), never SAFE.
#[test]
fn a_hang_is_inconclusive() {
    let r = run(
        "rust_ctl::hangs",
        true,
        BnbOptions {
            timeout: std::time::Duration::from_millis(500),
            ..opts(500)
        },
    );
    match &r.verdict {
        Verdict::Inconclusive { reason } => assert!(reason.contains("did not return"), "{reason}"),
        v => panic!("{v:?}"),
    }
}

/// `rust.previous` through `cargo portcheck` on the committed vhc1 (delay 1):
/// `previous = 2` is an input error naming the VHC's delay; `previous = 1`
/// passes a_1 to the entry point. The law is acc-gap-rs's, except that it
/// returns NaN (a violation) when `a_1 >= 0`, which S allows: UNSAFE either
/// way, and the reported command is the law's at the reported state *with
/// its a_1* (recomputed here).
#[test]
fn previous_commands_through_cargo_portcheck() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let d = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(d.path().join("src")).unwrap();
    std::fs::create_dir_all(d.path().join("vhc")).unwrap();
    let law = "use portcheck_float::{Float, Params};\n\
        pub fn control<T: Float>(v: T, v_t: T, h: T, prev: &[T], p: &Params<T>) -> T {\n\
            assert_eq!(prev.len(), 1);\n\
            if prev[0] >= T::zero() { return T::nan(); }\n\
            let k = |x: f64| T::from(x).unwrap();\n\
            (k(0.4) * (p.v_d - v)).min(k(0.23) * (h - (k(5.0) + p.t_hd * v)) + k(0.6) * (v_t - v)).max(k(-3.5)).min(k(2.0))\n\
        }\n";
    std::fs::write(d.path().join("src/lib.rs"), law).unwrap();
    for f in [
        "vhc1.toml",
        "odd.toml",
        "vhc1.car.safeset.json",
        "vhc1.pedestrian.safeset.json",
    ] {
        std::fs::copy(root.join("vhc").join(f), d.path().join("vhc").join(f)).unwrap();
    }
    std::fs::copy(root.join("Cargo.lock"), d.path().join("Cargo.lock")).unwrap();
    let support = toml::Value::String(root.join("crates/portcheck-float").display().to_string());
    let manifest = |previous: usize| {
        std::fs::write(
            d.path().join("Cargo.toml"),
            format!(
                "[package]\nname = \"acc-prev\"\nversion = \"0.1.0\"\nedition = \"2021\"\n[workspace]\n\
                 [dependencies]\nportcheck-float = {{ path = {support} }}\n\
                 [package.metadata.portcheck]\nvhc = [\"vhc/vhc1.toml\"]\n\
                 [package.metadata.portcheck.rust]\nfunction = \"acc_prev::control\"\nprevious = {previous}\n\
                 [package.metadata.portcheck.params]\nv_d_kmh = [130.0]\nt_hd_s = [1.8]\n"
            ),
        )
        .unwrap();
    };
    let json = d.path().join("out.json");
    let check = || {
        std::process::Command::new(env!("CARGO_BIN_EXE_cargo-portcheck"))
            .args(["portcheck", "check", "-q", "--format", "json", "--output"])
            .arg(&json)
            .arg("--manifest-path")
            .arg(d.path().join("Cargo.toml"))
            .output()
            .unwrap()
    };
    manifest(2);
    let out = check();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("a_1..a_2") && err.contains("vhc1") && err.contains("delay of 1"),
        "{err}"
    );
    manifest(1);
    let out = check();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(10), "{err}");
    let r =
        portcheck::results::Results::from_json(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let cx = r.jobs[0].counterexample.as_ref().unwrap();
    assert!(cx.replayed && cx.state.len() == 4, "{cx:?}");
    let (v, vt, h, a1) = (cx.state[0], cx.state[1], cx.state[2], cx.state[3]);
    let p = (r.jobs[0].params.v_d, r.jobs[0].params.t_hd);
    let expect = if a1 >= 0.0 {
        f64::NAN
    } else {
        (0.4 * (p.0 - v))
            .min(0.23 * (h - (5.0 + p.1 * v)) + 0.6 * (vt - v))
            .max(-3.5)
            .min(2.0)
    };
    assert!(
        expect.to_bits() == cx.command.to_bits() || (expect.is_nan() && cx.command.is_nan()),
        "{cx:?}: the law gives {expect}"
    );
}

/// The Rust ACC behind the generated generic supervisor
/// (examples/acc-gap-supervised-rs), checked as code with no contract: the
/// filter is safe by construction on vhc1's car set, so the branch and
/// bound must prove it. Its running extrema over 341 lifted rows are one
/// value each (portcheck_float::affine's order), so a box runs a few paths,
/// not one per row that can bind.
#[test]
fn the_supervised_rust_port_is_proved_without_a_contract() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let mut c = metadata::read(
        "acc-gap-supervised-rs",
        &root.join("examples/acc-gap-supervised-rs/Cargo.toml"),
    )
    .unwrap();
    c.target_dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("rust-entry-supervised");
    let d = driver::build(&c).unwrap_or_else(|e| panic!("{e}"));
    let f = portcheck::config::vhc::load(&root.join("vhc/vhc1.toml")).unwrap();
    let v = f.class(ObjectClass::Car).unwrap().clone();
    let set = portcheck::safeset::SafeSet::load(&root.join("vhc/vhc1.car.safeset.json")).unwrap();
    let r = run_on(d, &v, set, opts(200));
    assert_eq!(r.verdict, Verdict::Safe, "{:?}", r.notes);
}
