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
use portcheck::goto::{ENGINE_CELLS, ENGINE_GOTO, ENGINE_GOTO_UNSAFE};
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
        reach: portcheck::safeset::union::Reach::Itself,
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

/// A controller of `ctl_goto.c` on the hand-made set.
fn run_goto(entry: &str) -> JobResult {
    run_goto_on(entry, vhc())
}

/// [`run_goto`] on a variant of the hand-made VHC.
fn run_goto_on(entry: &str, v: Vhc) -> JobResult {
    let mut u = unit(entry);
    u.sources.push(common::fixtures().join("ctl_goto.c"));
    u.adapter = format!(
        "#include \"ctl_goto.h\"\ndouble portcheck_command(const double *z) {{ return {entry}(z[0], z[1], z[2]); }}\n"
    );
    run_job(u, &v, set(&v), &opts(Duration::from_secs(120)))
}

fn not_safe(r: &JobResult) {
    assert_ne!(r.verdict, Verdict::Safe, "{:?}", r.notes);
    // The evaluator ran on it (no construct declined).
    assert!(!has(r, "not modelled"), "{:?}", r.notes);
    if let Verdict::Unsafe { counterexample: cx } = &r.verdict {
        assert!(cx.replayed, "{cx:?}");
        let v = vhc();
        assert!(set(&v).contains(&cx.state, 1e-9), "{cx:?}");
    }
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

/// Pointers into local arrays and the caller's frame: the access the
/// pointer designates, at its offset (a wrong offset or a write lost in a
/// copy would give SAFE).
#[test]
fn pointer_offsets_and_out_parameters_are_unsafe_where_they_reach_full_throttle() {
    for entry in ["ctl_offset", "ctl_out"] {
        let r = run_goto(entry);
        // Decided by the evaluator (the cross-check did not send it to the cells).
        assert!(has(&r, ENGINE_GOTO_UNSAFE), "{entry}: {:?}", r.notes);
        let Verdict::Unsafe { counterexample: cx } = &r.verdict else {
            panic!("{entry}: {:?}", r.notes)
        };
        assert!(cx.replayed && cx.command == 8.0, "{entry}: {cx:?}");
    }
}

#[test]
fn gain_table_and_branches_are_safe_from_the_goto_program() {
    for entry in ["ctl_table", "ctl_branches", "ctl_pointer"] {
        let r = run_goto(entry);
        assert_eq!(r.verdict, Verdict::Safe, "{entry}: {:?}", r.notes);
        assert!(has(&r, ENGINE_GOTO), "{entry}: {:?}", r.notes);
    }
}

/// `x - x == x - x` decides finiteness only in `f64`: the evaluator reads
/// one expression minus (or compared with) itself as the one double it is,
/// and an operation on two constants as the `f64` operation; without that,
/// every such test enumerates its failing side (full throttle) and the job
/// goes to the cells.
#[test]
fn finiteness_tests_and_constant_rows_are_safe_from_the_goto_program() {
    let r = run_goto("ctl_finite");
    assert_eq!(r.verdict, Verdict::Safe, "{:?}", r.notes);
    assert!(has(&r, ENGINE_GOTO), "{:?}", r.notes);
}

/// The same test where the value can be infinite (on a sliver of gaps
/// about 1e-8 m wide): `s - s` is NaN there, so it must not be read as 0.
/// The division that overflows is a run-time error the evaluator does not
/// prove away: it says so and the cell engine judges the job.
#[test]
fn an_infinite_value_minus_itself_is_never_safe() {
    let r = run_goto("ctl_inf_sliver");
    assert_ne!(r.verdict, Verdict::Safe, "{:?}", r.notes);
    assert!(has(&r, "may overflow or make a NaN"), "{:?}", r.notes);
}

/// A comparison of a state coordinate with the set's own bound is decided
/// on the box exactly, and a side that no state of S takes is dropped:
/// the band test of the generated supervisors costs nothing. Open at its
/// end, the same band sends the face `v_T = 10` of S to full throttle:
/// UNSAFE there.
#[test]
fn a_band_at_the_sets_own_bound_is_safe_and_open_at_it_is_unsafe() {
    let r = run_goto("ctl_band");
    assert_eq!(r.verdict, Verdict::Safe, "{:?}", r.notes);
    assert!(has(&r, ENGINE_GOTO), "{:?}", r.notes);
    let r = run_goto("ctl_band_open");
    not_safe(&r);
    if let Verdict::Unsafe { counterexample: cx } = &r.verdict {
        assert_eq!((cx.state[1], cx.command), (10.0, 8.0), "{cx:?}");
    }
}

#[test]
fn one_bad_table_entry_is_unsafe() {
    let r = run_goto("ctl_table_bad");
    let Verdict::Unsafe { counterexample: cx } = &r.verdict else {
        panic!("{:?}", r.notes)
    };
    // The bad entry is read for h >= 60 only.
    assert!(cx.state[2] >= 60.0 && cx.replayed, "{cx:?}");
}

#[test]
fn branch_at_one_double_value_is_never_safe() {
    not_safe(&run_goto("ctl_point"));
}

#[test]
fn sliver_of_width_1e_9_is_never_safe() {
    not_safe(&run_goto("ctl_sliver"));
}

#[test]
fn rounding_dependent_comparison_is_unsafe() {
    let r = run_goto("ctl_rounding");
    assert!(!has(&r, "not modelled"), "{:?}", r.notes);
    let Verdict::Unsafe { counterexample: cx } = &r.verdict else {
        panic!("{:?}", r.notes)
    };
    assert_eq!(cx.command, 8.0, "{cx:?}");
}

#[test]
fn unmodelled_constructs_fall_back_to_the_cell_engine() {
    for (entry, what) in [
        (
            "ctl_punned",
            "not modelled: a conversion between pointer types at ctl_goto.c:",
        ),
        (
            "ctl_wide_cast",
            "not modelled: a conversion of a double to an integer",
        ),
    ] {
        let r = run_goto(entry);
        assert!(has(&r, what), "{entry}: {:?}", r.notes);
        assert!(
            has(&r, ENGINE_CELLS) && !has(&r, ENGINE_GOTO),
            "{entry}: {:?}",
            r.notes
        );
        assert!(
            !matches!(r.verdict, Verdict::Unsafe { .. }),
            "{entry}: {:?}",
            r.verdict
        );
    }
}

/// The hand-made VHC with the actuator range [-5, 5].
fn vhc_narrow() -> Vhc {
    Vhc {
        a_min: -5.0,
        a_max: 5.0,
        ..vhc()
    }
}

/// A command whose affine form crosses an actuator limit inside a box is
/// judged through the saturation (monotone: the band cut to the range), so
/// the boxes along the limit's hyperplane are proved instead of split to
/// the minimum size.
#[test]
fn a_command_across_an_actuator_limit_is_safe_where_its_saturation_is() {
    let r = run_goto_on("ctl_saturating", vhc_narrow());
    assert_eq!(r.verdict, Verdict::Safe, "{:?}", r.notes);
    assert!(has(&r, ENGINE_GOTO), "{:?}", r.notes);
}

/// The same judgement where the saturated command is not admissible:
/// UNSAFE at the limit.
#[test]
fn a_command_across_an_actuator_limit_is_unsafe_where_its_saturation_is() {
    let r = run_goto_on("ctl_saturating_bad", vhc_narrow());
    let Verdict::Unsafe { counterexample: cx } = &r.verdict else {
        panic!("{:?}", r.notes)
    };
    // (the command as the controller returns it, before saturation)
    assert!(cx.replayed && cx.command >= 5.0, "{cx:?}");
}

/// A facet shared by 16 regions of a sequential point location is one
/// question per path: the outcome of a comparison of the same computation
/// is reused (value numbers), so a box across the facet takes two paths
/// instead of more than the decisions one path may hold.
#[test]
fn a_facet_shared_by_many_regions_is_decided_once_per_path() {
    let r = run_goto("ctl_shared_facet");
    assert_eq!(r.verdict, Verdict::Safe, "{:?}", r.notes);
    assert!(has(&r, ENGINE_GOTO), "{:?}", r.notes);
}

/// Two computations of one real value in another order are different
/// doubles (at h = 40 exactly): their comparisons are not merged, so the
/// full throttle where they disagree is never proved away.
#[test]
fn reassociated_computations_are_different_values() {
    not_safe(&run_goto("ctl_reassociated"));
}

/// A maximum joined where the region leaves its comparison open is bounded
/// from below by its operands, never from above: each way of writing it is
/// never SAFE where the larger operand leaves `S` on a sliver.
#[test]
fn a_joined_maximum_is_never_safe_where_its_larger_operand_is_not() {
    for entry in [
        "ctl_join_max",
        "ctl_join_max_mirrored",
        "ctl_join_max_select",
        "ctl_join_bump",
    ] {
        not_safe(&run_goto(entry));
    }
}

/// The smaller of a safe law and a constant that is safe where it binds.
#[test]
fn a_joined_minimum_of_safe_commands_is_safe() {
    let r = run_goto("ctl_join_min");
    assert_eq!(r.verdict, Verdict::Safe, "{:?}", r.notes);
    assert!(has(&r, ENGINE_GOTO), "{:?}", r.notes);
}

/// An overflow of doubles on S is not proved by the evaluator, which says
/// so; the cell engine's CBMC run (its float-overflow check) judges it.
#[test]
fn an_overflow_that_the_command_ignores_is_never_safe() {
    let r = run_goto("ctl_overflow");
    assert_ne!(r.verdict, Verdict::Safe, "{:?}", r.notes);
    assert!(has(&r, "may overflow or make a NaN"), "{:?}", r.notes);
    assert!(has(&r, ENGINE_CELLS), "{:?}", r.notes);
}

/// Sequential point location whose regions cover S: the runs that fail a
/// region at different rows are merged, the fallback after the last region
/// keeps what they knew as clauses, and judged in parts it has no state of
/// S: SAFE.
#[test]
fn point_location_whose_regions_cover_the_set_is_safe() {
    let r = run_goto("ctl_locate_covering");
    assert_eq!(r.verdict, Verdict::Safe, "{:?}", r.notes);
    assert!(has(&r, ENGINE_GOTO), "{:?}", r.notes);
}

/// The same point location with a gap 1e-8 m wide between its regions,
/// where the fallback is full throttle: never SAFE.
#[test]
fn point_location_with_a_sliver_outside_its_regions_is_never_safe() {
    not_safe(&run_goto("ctl_locate_gap"));
}

/// Runs of a table loop that differ in a variable read after the loop are
/// not merged: full throttle on a sliver is never proved away.
#[test]
fn runs_that_differ_in_a_live_variable_are_not_merged() {
    not_safe(&run_goto("ctl_merge_live"));
}
