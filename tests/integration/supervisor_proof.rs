//! The generated supervisor around the conventional ACC (examples/acc-gap-supervised)
//! on vhc1 / car, where the ACC alone is UNSAFE.
//!
//! Fast (default run): natively, the falsifier finds acc-gap's violation and
//! none of the supervised ACC on 20 000 states of S.
//!
//! Slow (ignored): the real CBMC on the whole closed-loop step at concrete
//! states (every admissible a_T and w symbolic, every row of S asserted at
//! z+, all run-time checks), and the full proof.
//!
//! The full proof by `check::check`, measured on this
//! machine (2 shared cores, CBMC 6.6, MiniSat): INCONCLUSIVE after 143 s,
//! 98 cells, 2 CBMC runs (1 affine-mode, 1 row-mode cell) with 257 s of
//! CBMC time, the row-mode cell ending with "CBMC ran out of memory". The
//! supervised command follows the minimum of ~50 lifted rows per band, which
//! range and affine modes cannot enclose on a cell, and each harness carries
//! the whole supervisor (197 membership rows and 356 lifted rows as straight
//! double arithmetic). See docs/supervisor.md.

use portcheck::cbmc::{Cbmc, Input, RunOptions};
use portcheck::check::harness::{self, Meta, StepState};
use portcheck::check::replay::Replay;
use portcheck::geometry::target::Target;
use portcheck::run::plan::Planned;
use std::path::PathBuf;
use std::time::Duration;

fn plan(example: &str) -> Planned {
    plan_on(example, "vhc1")
}

fn plan_on(example: &str, vhc: &str) -> Planned {
    let manifest = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("examples")
        .join(example)
        .join("Cargo.toml");
    let mut p = crate::common::plan_of(
        manifest,
        &[vhc],
        Some(portcheck::config::vhc::ObjectClass::Car),
    );
    p.remove(0)
}

/// CBMC on the closed-loop step at `z`: Some(true) proved, Some(false) refuted.
fn concrete(p: &Planned, z: &[f64], dir: &std::path::Path, tag: &str) -> Option<bool> {
    let meta = Meta {
        unit: p.subject.c_unit().unwrap().name.clone(),
        vhc: p.vhc.name.clone(),
        class: p.vhc.class.to_string(),
    };
    let text = harness::step(&meta, &p.model, &p.set.a, &p.set.b, &StepState::Concrete(z));
    let h = dir.join(format!("{tag}-step.c"));
    std::fs::write(&h, text).unwrap();
    let a = dir.join(format!("{tag}-adapter.c"));
    std::fs::write(&a, &p.subject.c_unit().unwrap().adapter).unwrap();
    let mut files = vec![h, a];
    files.extend(p.subject.c_unit().unwrap().sources.iter().cloned());
    let cbmc = Cbmc::locate().expect("CBMC is installed (bash .ci/install-cbmc.sh)");
    let out = cbmc.run(
        &Input {
            files,
            include_dirs: p.subject.c_unit().unwrap().include_dirs.clone(),
            defines: p.subject.c_unit().unwrap().defines.clone(),
            entry: harness::ENTRY.into(),
        },
        &RunOptions::new(Duration::from_secs(300), 64, None),
    );
    eprintln!("{tag}: {:?} in {:.1} s", out.status, out.seconds);
    if out.proved() {
        Some(true)
    } else if !out.failures().is_empty() {
        Some(false)
    } else {
        None
    }
}

fn worst_state(p: &Planned, count: usize) -> Option<Vec<f64>> {
    let dir = tempfile::tempdir().unwrap();
    let replay = Replay::build(p.subject.c_unit().unwrap(), p.model.n, dir.path(), false).unwrap();
    let adm = Target::itself(&p.model, &p.set.a, &p.set.b);
    let states = portcheck::check::falsify::samples(&p.model, &p.set.a, &p.set.b, count, 0x5eed);
    let found = portcheck::check::falsify::search(
        &p.model,
        &adm,
        &replay,
        &states,
        1e-9,
        Duration::from_secs(120),
    )
    .unwrap();
    found.map(|f| match f {
        portcheck::check::falsify::Finding::Violation { state, .. } => state,
        other => panic!("{other:?}"),
    })
}

/// acc-gap's counterexample state is found natively; with the supervisor the
/// falsifier finds nothing on ten times as many states, and the supervised
/// command is admissible at the corner states where a careless filter fails
/// (thin interval, interval empty by rounding, state-only row missed by
/// rounding).
#[test]
fn supervised_acc_passes_native_falsification() {
    let plain = plan("acc-gap");
    let sup = plan("acc-gap-supervised");
    assert!(
        sup.subject.c_unit().unwrap().reads_previous,
        "the supervisor reads its previous command"
    );
    assert!(
        worst_state(&plain, 2000).is_some(),
        "acc-gap is UNSAFE on vhc1 car"
    );
    assert_eq!(
        worst_state(&sup, 20_000),
        None,
        "the falsifier finds nothing natively"
    );
    let dir = tempfile::tempdir().unwrap();
    let replay =
        Replay::build(sup.subject.c_unit().unwrap(), sup.model.n, dir.path(), true).unwrap();
    let adm = Target::itself(&sup.model, &sup.set.a, &sup.set.b);
    // The corner states come from a set without a robustness margin; each is
    // taken to the boundary of the committed S along the segment to an
    // interior state (bisection), which keeps them corners.
    let inner = vec![20.0, 20.0, 60.0, 0.0];
    assert!(sup.set.contains(&inner, 0.0));
    let states: Vec<Vec<f64>> = corner_states()
        .into_iter()
        .map(|z| onto_boundary(&sup.set, &inner, z))
        .collect();
    let b = replay.run(&states, Duration::from_secs(60)).unwrap();
    assert_eq!(
        b.stop,
        portcheck::check::replay::Stop::Done,
        "sanitizers and FP traps"
    );
    for (z, a) in states.iter().zip(&b.commands) {
        let j = portcheck::check::replay::judge(&sup.model, &adm, z, *a, 1e-9);
        assert!(
            !matches!(j, portcheck::check::replay::Judgement::Violated { .. }),
            "z={z:?} a={a}: {j:?}"
        );
    }
}

/// The last state of `S` on the segment from `inner` (in `S`) to `z`.
fn onto_boundary(set: &portcheck::safeset::SafeSet, inner: &[f64], z: Vec<f64>) -> Vec<f64> {
    if set.contains(&z, 0.0) {
        return z;
    }
    let at = |t: f64| -> Vec<f64> { inner.iter().zip(&z).map(|(a, b)| a + t * (b - a)).collect() };
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if set.contains(&at(mid), 0.0) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let y = at(lo);
    assert!(set.contains(&y, 0.0) && !set.contains(&at(hi), 0.0));
    y
}

fn corner_states() -> Vec<Vec<f64>> {
    vec![
        vec![
            5.5555555554988105,
            28.913941919128398,
            5.000000000019376,
            -3.9999999999994187,
        ],
        vec![
            11.862132731873173,
            30.44036804147616,
            88.77333483443218,
            -0.9500260826150575,
        ],
        vec![
            0.6229649454065219,
            0.31197019803743875,
            85.30013321640888,
            -3.273499712665905,
        ],
    ]
}

/// The real CBMC on the whole closed-loop step at concrete states. Measured:
/// CBMC times out after 300 s for the supervised ACC at acc-gap's
/// counterexample (303 s), and for acc-gap alone there (the 197 rows of S at
/// z+ with symbolic a_T and w), so this is not in the default run.
#[test]
#[ignore = "slow: the concrete step harness of vhc1 car takes > 300 s of CBMC per state"]
fn cbmc_step_at_concrete_states() {
    let plain = plan("acc-gap");
    let sup = plan("acc-gap-supervised");
    let cx = worst_state(&plain, 2000).expect("acc-gap is UNSAFE on vhc1 car");
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("supervisor-proof");
    std::fs::create_dir_all(&dir).unwrap();
    let mut states = vec![cx.clone()];
    states.extend(corner_states());
    for (i, z) in states.iter().enumerate() {
        assert_eq!(
            concrete(&sup, z, &dir, &format!("supervised-{i}")),
            Some(true),
            "CBMC proves the supervised step at {z:?}"
        );
    }
    assert_eq!(
        concrete(&plain, &cx, &dir, "plain"),
        Some(false),
        "CBMC refutes acc-gap at {cx:?}"
    );
}

fn check_options(tag: &str) -> portcheck::check::CheckOptions {
    portcheck::check::CheckOptions {
        cbmc: Cbmc::locate().unwrap(),
        timeout: Duration::from_secs(300),
        threads: 2,
        unwind: 64,
        solver: None,
        tol: 1e-9,
        falsify_samples: 2000,
        work_dir: PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(tag),
    }
}

/// The job of the supervised ACC with its glue file replaced by `glue`
/// (the supervisor, matched and checked fresh by the plan, stays).
fn job_with_glue(
    sup: &Planned,
    glue: Option<&str>,
    dir: &std::path::Path,
) -> portcheck::check::Job {
    let mut unit = sup.subject.c_unit().unwrap().clone();
    if let Some(text) = glue {
        let path = dir.join("acc_supervised.c");
        std::fs::write(&path, text).unwrap();
        for f in &mut unit.sources {
            if f.ends_with("acc_supervised.c") {
                *f = path.clone();
            }
        }
        unit.include_dirs
            .push(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/acc-gap-supervised/c"));
    }
    portcheck::check::Job {
        unit,
        model: sup.model.clone(),
        set: sup.set.clone(),
        reach: portcheck::safeset::union::Reach::Itself,
        params: sup.params.clone(),
        supervisor: sup.subject.supervisor().cloned(),
    }
}

fn assert_safe(vhc: &str, r: &portcheck::check::JobResult) {
    eprintln!(
        "{vhc}: {:?} in {:.1} s; {:?}",
        r.verdict, r.seconds, r.notes
    );
    assert_eq!(
        r.verdict,
        portcheck_results::verdict::Verdict::Safe,
        "{vhc}: {:?}",
        r.notes
    );
}

/// The supervised crates and the VHC of each supervisor.
const SUPERVISED: [(&str, &str); 3] = [
    ("acc-gap-supervised", "vhc1"),
    ("acc-gap-supervised", "vhc2"),
    ("acc-gap-supervised-vhc3", "vhc3"),
];

const GLUE: &str = include_str!("../../examples/acc-gap-supervised/c/acc_supervised.c");

/// The full proof by `cargo portcheck`'s engine on the three case-study
/// VHCs: each supervisor is matched to its (VHC, car) and regenerated byte for
/// byte by the plan (the vhc1/vhc2 crate selects its supervisor through
/// PORTCHECK_VHC_<name>), so the modular harness needs CBMC only for the glue
/// and the legacy ACC: SAFE, where the ACC alone is UNSAFE on each.
#[test]
fn supervised_acc_is_safe_on_vhc1_vhc2_vhc3() {
    for (example, vhc) in SUPERVISED {
        let sup = plan_on(example, vhc);
        let contract = sup
            .subject
            .supervisor()
            .cloned()
            .expect("the plan matched the supervisor");
        assert!(contract.file.ends_with(format!("sup_{vhc}_car.c")));
        let dir = tempfile::tempdir().unwrap();
        let r = portcheck::check::check(
            &job_with_glue(&sup, None, dir.path()),
            &check_options(&format!("sup-safe-{vhc}")),
            &|m| eprintln!("[{vhc}] {m}"),
        );
        assert_safe(vhc, &r);
        assert_eq!(r.cbmc_runs, 1, "{vhc}: one modular CBMC run");
    }
}

/// Glue that breaks the contract is never SAFE: it nudges the filtered
/// command (a real violation where the filter returns the edge of the
/// interval; the falsifier may find it first), or hands the filter a wrong
/// previous command (not necessarily a violation at any one state, but the
/// contract no longer applies: INCONCLUSIVE naming the property).
#[test]
fn glue_that_breaks_the_contract_is_not_safe() {
    let sup = plan("acc-gap-supervised");
    for (tag, from, to, property) in [
        (
            "nudged",
            "return SUP_FILTER(z, proposed);",
            "return SUP_FILTER(z, proposed) + 0x1p-30;",
            "portcheck.contract.output",
        ),
        (
            "stale-prev",
            "z[3] = prev;",
            "z[3] = 0.0;",
            "portcheck.contract.state.3",
        ),
    ] {
        assert!(GLUE.contains(from));
        let dir = tempfile::tempdir().unwrap();
        let job = job_with_glue(&sup, Some(&GLUE.replace(from, to)), dir.path());
        let mut opts = check_options(&format!("sup-{tag}"));
        // CBMC decides it; the native search would answer the nudge first.
        opts.falsify_samples = 0;
        let r = portcheck::check::check(&job, &opts, &|m| eprintln!("[{tag}] {m}"));
        match &r.verdict {
            portcheck_results::verdict::Verdict::Inconclusive { reason } => {
                assert!(reason.contains(property), "{tag}: {reason}")
            }
            other => panic!("{tag}: {other:?}"),
        }
    }
}

/// Glue that bypasses the filter on a small box of S around a state where
/// the legacy ACC's full throttle leaves S (acc-gap's own counterexample on
/// vhc1: row 152 exceeded by 2e-2 after one step): CBMC refutes the
/// contract there, and the refutation replays natively as a violation, so
/// the job is UNSAFE with a replayed counterexample, not INCONCLUSIVE.
#[test]
fn a_contract_refutation_that_replays_as_a_violation_is_unsafe() {
    let sup = plan("acc-gap-supervised");
    let from = "return SUP_FILTER(z, proposed);";
    let to = "if (v_ego > 30.78 && v_ego < 30.785 && v_lead > 0.486 && v_lead < 0.49 && gap > 180.96 \
              && gap < 180.975 && prev > 0.995 && prev < 1.0)\n        return 2.0;\n    return SUP_FILTER(z, proposed);";
    assert!(GLUE.contains(from));
    let dir = tempfile::tempdir().unwrap();
    let job = job_with_glue(&sup, Some(&GLUE.replace(from, to)), dir.path());
    let mut opts = check_options("sup-bypass");
    // CBMC finds it; native sampling would not hit the box.
    opts.falsify_samples = 0;
    let r = portcheck::check::check(&job, &opts, &|m| eprintln!("[bypass] {m}"));
    match &r.verdict {
        portcheck_results::verdict::Verdict::Unsafe { counterexample } => {
            assert!(counterexample.replayed);
            assert_eq!(counterexample.command, 2.0);
            let z = &counterexample.state;
            assert!(
                z[0] > 30.78 && z[0] < 30.785 && z[2] > 180.96 && z[2] < 180.975,
                "{z:?}"
            );
        }
        other => panic!("{other:?}"),
    }
}

/// A supervisor file that is not the generator's output for the certified
/// set (one constant edited) is an error of the plan, naming the file, the
/// first differing line and the command that regenerates it.
#[test]
fn edited_supervisor_is_rejected_by_the_plan() {
    let sup = plan("acc-gap-supervised");
    let src = sup.subject.supervisor().unwrap().file.clone();
    let dir = tempfile::tempdir().unwrap();
    for f in ["sup_vhc1_car.c", "sup_vhc1_car.h"] {
        std::fs::copy(src.with_file_name(f), dir.path().join(f)).unwrap();
    }
    let copy = dir.path().join("sup_vhc1_car.c");
    let text = std::fs::read_to_string(&copy).unwrap();
    let edited = text.replacen("0x1p+1", "0x1.0000000000001p+1", 1);
    assert_ne!(text, edited);
    std::fs::write(&copy, edited).unwrap();
    let err = portcheck::supervisor::contract_for(
        &sup.model,
        (&sup.set, &sup.reach),
        &sup.set_path,
        &[copy.clone()],
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("sup_vhc1_car.c")
            && err.contains("differs from it from line")
            && err.contains("cargo portcheck supervisor --vhc vhc1 --class car"),
        "{err}"
    );
    // The original passes, and a supervisor for another VHC is not matched.
    assert!(portcheck::supervisor::contract_for(
        &sup.model,
        (&sup.set, &sup.reach),
        &sup.set_path,
        &[src.clone()]
    )
    .unwrap()
    .is_some());
    let other = plan("acc-gap");
    assert!(other.subject.supervisor().is_none());
}

/// The same supervised code without its contract (no `supervisors` key:
/// the plan matches no supervisor) is proved from its goto program: the
/// filter's maxima and minima over its rows are joined, each carrying the
/// rows it was taken over, and the branch and bound judges every lifted row
/// by them; CBMC proves the remaining run-time checks on S.
#[test]
fn supervised_code_without_its_contract_is_safe_from_its_goto_program() {
    for (example, vhc) in SUPERVISED {
        let sup = plan_on(example, vhc);
        let dir = tempfile::tempdir().unwrap();
        let job = portcheck::check::Job {
            supervisor: None,
            ..job_with_glue(&sup, None, dir.path())
        };
        let r = portcheck::goto::check(&job, &check_options(&format!("sup-goto-{vhc}")), &|m| {
            eprintln!("[{vhc}] {m}")
        });
        assert_safe(vhc, &r);
        assert!(
            r.notes.iter().any(|n| n == portcheck::goto::ENGINE_GOTO),
            "{vhc}: {:?}",
            r.notes
        );
    }
}
