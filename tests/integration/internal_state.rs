//! Controllers that keep state between calls (static or global variables
//! that are not `const`), with the real CBMC.
//!
//! DESIGN.md section 1 checks a controller as a function of the state and
//! its declared previous commands. A proof from the initial values of its
//! statics would cover its first call only, so CBMC starts them from any
//! value (`--nondet-static`): SAFE then holds whatever they hold. A
//! violation is a counterexample only on the controller's first call at the
//! state (what a fresh native replay reproduces). Every controller of
//! `ctl_state.c` is `ctl_safe` (SAFE by construction, tests/integration/engine_verdicts.rs)
//! on its first call, except `ctl_state_accel` (always +8: UNSAFE).

use crate::engine as common;

use common::{fixtures, set, vhc};
use portcheck::cbmc::{Cbmc, Input};
use portcheck::check::{check, CheckOptions, Job, JobResult};
use portcheck::config::model::Model;
use portcheck::config::vhc::ObjectClass;
use portcheck::controller::{CUnit, Params};
use portcheck_results::verdict::{Verdict, Violated};
use std::path::PathBuf;
use std::time::Duration;

fn cbmc() -> Cbmc {
    Cbmc::locate().expect("CBMC is installed (bash .ci/install-cbmc.sh)")
}

fn unit(entry: &str) -> CUnit {
    CUnit {
        name: entry.into(),
        sources: vec![fixtures().join("ctl_state.c"), fixtures().join("ctl.c")],
        include_dirs: vec![fixtures()],
        defines: vec![],
        adapter: format!(
            "double {entry}(double v, double vt, double h);\n\
             double portcheck_command(const double *z) {{ return {entry}(z[0], z[1], z[2]); }}\n"
        ),
        reads_previous: false,
    }
}

fn run(entry: &str, falsify_samples: usize) -> JobResult {
    let v = vhc();
    let job = Job {
        unit: unit(entry),
        model: Model::new(&v),
        set: set(&v),
        reach: portcheck::safeset::union::Reach::Itself,
        params: Params {
            v_d: 30.0,
            t_hd: 1.8,
            class: ObjectClass::Car,
            extra: Default::default(),
        },
        supervisor: None,
    };
    let opts = CheckOptions {
        cbmc: cbmc(),
        timeout: Duration::from_secs(120),
        threads: 2,
        unwind: 8,
        solver: None,
        tol: 1e-9,
        falsify_samples,
        work_dir: PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("internal-state"),
    };
    let r = check(&job, &opts, &|m| eprintln!("[{entry}] {m}"));
    eprintln!("[{entry}] {:?}\n[{entry}] notes: {:#?}", r.verdict, r.notes);
    r
}

fn reason(r: &JobResult) -> &str {
    match &r.verdict {
        Verdict::Inconclusive { reason } => reason,
        other => panic!("expected INCONCLUSIVE, got {other:?}"),
    }
}

#[test]
fn the_symbol_table_names_writable_statics_and_not_constants() {
    let input = Input {
        files: vec![fixtures().join("ctl_state.c"), fixtures().join("ctl.c")],
        include_dirs: vec![fixtures()],
        defines: vec![],
        entry: String::new(),
    };
    let found = cbmc()
        .writable_statics(&input, Duration::from_secs(60))
        .unwrap();
    let names: Vec<(&str, u32)> = found.iter().map(|s| (s.name.as_str(), s.line)).collect();
    // A function's `static` is named after its function; `gains` is const.
    assert_eq!(
        names,
        [
            ("calls_counted", 6),
            ("ctl_state_later::1::calls", 17),
            ("last_command", 24),
            ("gain", 35),
            ("ctl_state_rare::1::calls", 53),
        ],
        "{found:?}"
    );
    assert!(found.iter().all(|s| s.file.ends_with("ctl_state.c")));
    assert_eq!(found[0].to_string(), "`calls_counted` (ctl_state.c:6)");
}

/// The state never reaches the command: proved for every value of it.
#[test]
fn state_that_does_not_reach_the_command_is_safe() {
    let r = run("ctl_state_counter", 0);
    assert_eq!(r.verdict, Verdict::Safe, "{:?}", r.notes);
}

/// Safe on every first call, unsafe on every later one: the native batch
/// sees it, no single fresh call does.
#[test]
fn safe_only_on_its_first_call_is_never_safe() {
    // Without falsification the cell's native pre-screen (a batch) finds it;
    // with it, the falsification's batch does. Neither is the first call.
    for samples in [0, 300] {
        let r = run("ctl_state_later", samples);
        let why = reason(&r);
        assert!(
            why.contains("`ctl_state_later::1::calls` (ctl_state.c:17)")
                && why.contains("after earlier calls")
                && why.contains("its first call at z (a fresh native replay) does not show it")
                && why.contains("make the state an input"),
            "samples={samples}: {why}"
        );
    }
}

/// Unsafe from the millionth call on, which no native batch reaches: from
/// the initial `calls = 0` CBMC proves this SAFE (without `--nondet-static`).
#[test]
fn unsafe_after_a_million_calls_is_never_safe() {
    let why = reason(&run("ctl_state_rare", 300)).to_string();
    assert!(
        why.contains("`ctl_state_rare::1::calls` (ctl_state.c:")
            && why.contains("CBMC refutes")
            && why.contains("with some value of it"),
        "{why}"
    );
}

/// A violation on the first call is a counterexample, replayed natively.
#[test]
fn state_and_a_violation_on_the_first_call_is_unsafe() {
    for samples in [300, 0] {
        let r = run("ctl_state_accel", samples);
        let Verdict::Unsafe { counterexample: cx } = &r.verdict else {
            panic!("samples={samples}: {:?}", r.verdict)
        };
        assert!(cx.replayed && cx.command == 8.0, "{cx:?}");
        assert!(
            matches!(cx.violated, Violated::Containment { .. }),
            "{cx:?}"
        );
    }
}

/// A calibration global that is never written still counts as state unless
/// it is `const`; the error says so. The same gain in a const table is SAFE.
#[test]
fn a_gain_that_is_not_const_is_state_and_a_const_table_is_not() {
    let why = reason(&run("ctl_state_gain", 0)).to_string();
    assert!(
        why.contains("`gain` (ctl_state.c:35)")
            && why.contains("with some value of it")
            && why.contains("`const`"),
        "{why}"
    );
    assert_eq!(run("ctl_state_table", 0).verdict, Verdict::Safe);
}
