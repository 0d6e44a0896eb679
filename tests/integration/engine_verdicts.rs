//! Known-answer tests of the checking engine with the real CBMC.
//!
//! The VHC is built so that invariance can be argued by hand: `t_s = 1`,
//! `c1 = 1`, no delay, no lead acceleration and no disturbance
//! (`a_T = w = 0`). With `e = v - v_T` and `g = h - e/2` one step is
//! `e+ = e + u`, `v_T+ = v_T`, `g+ = g - e - u` (from `h+ = h - e - u/2`).
//! The safe set is `|e| <= 4`, `10 <= v_T <= 10.25`, `20 <= g <= 60`
//! (inside the ODD: `v` in [6, 14.25], `h` in [18, 62], `h - 0.9 v > 0`).
//!
//! `ctl_safe`: `u = -e + 0.1 (g - 40)` (|u| <= 6 < a_max = 8, no saturation)
//! gives `e+ = 0.1 (g - 40)` in [-2, 2] and `g+ = 40 + 0.9 (g - 40)` in
//! [22, 58]: every row holds at `z+` with a slack of 2, far above the
//! rounding of the double computation. So SAFE is the known answer.
//! `ctl_accel`: `u = 8` gives `e+ = e + 8 > 4` for every `e > -4`: UNSAFE.
//! The other controllers add a run-time error (out-of-bounds read, NaN, a
//! loop that does not end) on part of the set: never SAFE.

use crate::engine as common;

use common::{set, set_delay, unit, vhc, vhc_delay};
use portcheck::cbmc::Cbmc;
use portcheck::check::{check, CheckOptions, Job, JobResult};
use portcheck::config::model::Model;
use portcheck::config::vhc::ObjectClass;
use portcheck::controller::Params;
use portcheck_results::label::Label;
use portcheck_results::verdict::{Verdict, Violated};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Duration;

pub fn opts(timeout: Duration, falsify_samples: usize) -> CheckOptions {
    CheckOptions {
        cbmc: Cbmc::locate().expect("CBMC is installed (bash .ci/install-cbmc.sh)"),
        timeout,
        threads: 2,
        unwind: 8,
        solver: None,
        tol: 1e-9,
        falsify_samples,
        work_dir: PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("engine"),
    }
}

fn run(entry: &str, o: &CheckOptions) -> JobResult {
    let v = vhc();
    run_job(unit(entry), &v, set(&v), o)
}

fn run_job(
    unit: portcheck::controller::CUnit,
    v: &portcheck::config::vhc::Vhc,
    set: portcheck::safeset::SafeSet,
    o: &CheckOptions,
) -> JobResult {
    run_into(unit, v, set, portcheck::safeset::union::Reach::Itself, o)
}

/// [`run_job`] with `z+` required where `reach` says.
pub fn run_into(
    unit: portcheck::controller::CUnit,
    v: &portcheck::config::vhc::Vhc,
    set: portcheck::safeset::SafeSet,
    reach: portcheck::safeset::union::Reach,
    o: &CheckOptions,
) -> JobResult {
    let entry = unit.name.clone();
    let job = Job {
        unit,
        model: Model::new(v),
        set,
        reach,
        params: Params {
            v_d: 30.0,
            t_hd: 1.8,
            class: ObjectClass::Car,
            extra: BTreeMap::new(),
        },
        supervisor: None,
    };
    let r = check(&job, o, &|m| eprintln!("[{entry}] {m}"));
    eprintln!("[{entry}] {:?}\n[{entry}] notes: {:#?}", r.verdict, r.notes);
    r
}

#[test]
fn safe_by_construction_is_safe() {
    let r = run("ctl_safe", &opts(Duration::from_secs(60), 300));
    assert_eq!(r.verdict, Verdict::Safe, "{:?}", r.notes);
    assert!(r.cbmc_runs >= 1 && r.cells >= 1);
    assert!(r.notes.iter().any(|n| n.starts_with("stats:")));
}

#[test]
fn always_accelerate_is_unsafe_natively_and_by_cells() {
    for samples in [300, 0] {
        let r = run("ctl_accel", &opts(Duration::from_secs(60), samples));
        let Verdict::Unsafe { counterexample: cx } = &r.verdict else {
            panic!("samples={samples}: {:?}", r.verdict)
        };
        assert!(cx.replayed);
        assert_eq!(cx.command, 8.0);
        let Violated::Containment {
            row, excess, label, ..
        } = cx.violated
        else {
            panic!("{cx:?}")
        };
        // u = 8 breaks e+ <= 4 (row 0) and g+ >= 20 (row 5); the excess is the
        // row evaluated at z+ from DESIGN's formula with t_s = 1, c1 = 1.
        assert!(row == 0 || row == 5, "{row}");
        // `v - v_T <= 4` bounds no physical quantity; `g >= 20` is
        // `0.5 v - 0.5 v_T - h <= -20`, a gap growing with the closing speed.
        let want = if row == 0 {
            Label::Other
        } else {
            Label::BrakingDistance
        };
        assert_eq!(label, want, "{cx:?}");
        let (v, vt, h) = (cx.state[0], cx.state[1], cx.state[2]);
        let next = [v + 8.0, vt, h - v + vt - 4.0];
        let s = set(&vhc());
        let by_hand: f64 = s.a[row].iter().zip(&next).map(|(a, x)| a * x).sum::<f64>() - s.b[row];
        assert!(
            by_hand > 1.0 && (excess - by_hand).abs() < 1e-9,
            "{excess} vs {by_hand}"
        );
        if samples == 0 {
            // Found in a cell (its native pre-screen or CBMC), confirmed by CBMC on the concrete state.
            assert!(r.cells >= 1 && r.cbmc_runs >= 1, "{:?}", r.notes);
        }
    }
}

#[test]
fn out_of_bounds_read_is_never_safe() {
    let r = run("ctl_oob", &opts(Duration::from_secs(60), 300));
    match &r.verdict {
        Verdict::Unsafe { counterexample: cx } => {
            let Violated::RuntimeError { description, .. } = &cx.violated else {
                panic!("{cx:?}")
            };
            assert!(
                description.contains("gap_table") && description.contains("upper bound"),
                "{description}"
            );
            assert!(
                cx.state[2] >= 50.0 - 1e-9,
                "index 5 needs h >= 50: {:?}",
                cx.state
            );
            assert!(cx.replayed);
        }
        Verdict::Inconclusive { reason } => assert!(reason.contains("gap_table"), "{reason}"),
        Verdict::Safe => panic!("an out-of-bounds read was proved safe"),
    }
}

#[test]
fn nan_command_is_never_safe() {
    let r = run("ctl_nan", &opts(Duration::from_secs(60), 300));
    match &r.verdict {
        Verdict::Unsafe { counterexample: cx } => {
            assert!(cx.state[2] > 55.0, "{cx:?}");
            match &cx.violated {
                Violated::NonFiniteCommand => assert!(cx.command.is_nan()),
                Violated::RuntimeError { description, .. } => {
                    assert!(
                        description.contains("NaN") || description.contains("division"),
                        "{description}"
                    )
                }
                other => panic!("{other:?}"),
            }
        }
        Verdict::Inconclusive { reason } => assert!(reason.contains("NaN"), "{reason}"),
        Verdict::Safe => panic!("a NaN command was proved safe"),
    }
}

#[test]
fn loop_that_does_not_end_is_inconclusive() {
    // Found natively (the replay does not return) and by CBMC's unwinding assertion.
    for samples in [100, 0] {
        let r = run("ctl_loop", &opts(Duration::from_secs(5), samples));
        let Verdict::Inconclusive { reason } = &r.verdict else {
            panic!("samples={samples}: {:?}", r.verdict)
        };
        assert!(reason.contains("unwinding"), "{reason}");
    }
}

#[test]
fn tiny_timeout_is_inconclusive() {
    let r = run("ctl_safe", &opts(Duration::from_millis(1), 0));
    let Verdict::Inconclusive { reason } = &r.verdict else {
        panic!("{:?}", r.verdict)
    };
    assert!(reason.contains("timed out"), "{reason}");
}

// The 4-D known answer `ctl_delay` (SAFE) is not decided by the cell engine
// (docs/check-engine.md); the goto evaluator proves it:
// goto_proofs::delay_controller_is_safe_from_its_goto_program.

#[test]
fn delay_ignored_is_unsafe() {
    let v = vhc_delay();
    let mut u = unit("ctl_safe");
    u.adapter = "#include \"ctl.h\"\ndouble portcheck_command(const double *z) { return ctl_safe(z[0], z[1], z[2]); }\n".into();
    let r = run_job(u, &v, set_delay(&v), &opts(Duration::from_secs(120), 300));
    let Verdict::Unsafe { counterexample: cx } = &r.verdict else {
        panic!("{:?}", r.verdict)
    };
    assert!(cx.replayed && cx.state.len() == 4);
    assert!(set_delay(&v).contains(&cx.state, 0.0), "{cx:?}");
}
