//! Known answers of the goto evaluator engine (`portcheck::goto`): C
//! controllers proved from their goto program by the branch and bound, with
//! the run-time checks by the real CBMC; and controllers where a wrong
//! decomposition would give a wrong SAFE (each UNSAFE with a natively
//! replayed counterexample, or INCONCLUSIVE, never SAFE). The hand-made VHC
//! and sets of `tests/fixtures/engine` (argument in engine_verdicts.rs).

use crate::engine as common;

use common::{set, set_delay, unit, unit_delay, vhc, vhc_delay};
use portcheck::cbmc::Cbmc;
use portcheck::check::{CheckOptions, Job, JobResult};
use portcheck::config::model::Model;
use portcheck::config::vhc::{ObjectClass, Vhc};
use portcheck::controller::{CUnit, Params};
use portcheck::goto::{ENGINE_CELLS, ENGINE_GOTO};
use portcheck::safeset::SafeSet;
use portcheck_results::verdict::Verdict;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Duration;

fn opts(timeout: Duration) -> CheckOptions {
    CheckOptions {
        cbmc: Cbmc::locate().expect("CBMC is installed (bash .ci/install-cbmc.sh)"),
        timeout,
        threads: 2,
        unwind: 8,
        solver: None,
        tol: 1e-9,
        falsify_samples: 300,
        work_dir: PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("goto"),
    }
}

fn run_job(unit: CUnit, v: &Vhc, set: SafeSet, o: &CheckOptions) -> JobResult {
    let entry = unit.name.clone();
    let job = Job {
        unit,
        model: Model::new(v),
        set,
        params: Params {
            v_d: 10.0,
            t_hd: 1.8,
            class: ObjectClass::Car,
            extra: BTreeMap::new(),
        },
        supervisor: None,
    };
    portcheck::goto::check(&job, o, &|m| eprintln!("[{entry}] {m}"))
}

fn has(r: &JobResult, note: &str) -> bool {
    r.notes.iter().any(|n| n.contains(note))
}

#[test]
fn delay_controller_is_safe_from_its_goto_program() {
    let v = vhc_delay();
    let r = run_job(
        unit_delay(),
        &v,
        set_delay(&v),
        &opts(Duration::from_secs(120)),
    );
    assert_eq!(r.verdict, Verdict::Safe, "{:?}", r.notes);
    assert!(has(&r, ENGINE_GOTO), "{:?}", r.notes);
}

#[test]
fn linear_controller_is_safe_from_its_goto_program() {
    let v = vhc();
    let r = run_job(
        unit("ctl_safe"),
        &v,
        set(&v),
        &opts(Duration::from_secs(120)),
    );
    assert_eq!(r.verdict, Verdict::Safe, "{:?}", r.notes);
    assert!(has(&r, ENGINE_GOTO), "{:?}", r.notes);
}
