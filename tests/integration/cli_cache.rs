//! The verdict cache through the real binary and the real CBMC: a second run
//! answers every job from `target/portcheck/cache` without calling CBMC; a
//! changed safe set or VHC file re-checks exactly its jobs; a corrupted entry
//! is recomputed, never trusted; `--no-cache` checks everything again.
//! Network jobs too: a second run answers from the cache without CBMC or
//! the three steps; a changed weight file or reduced weight file re-runs.

use crate::common;
use crate::engine as hand;
use crate::network_support;
use common::*;
use portcheck::results::{Record, Results};
use portcheck::safeset::SafeSet;
use std::os::unix::fs::PermissionsExt;

/// A CBMC that logs every call but `--version` before running the real one.
fn counting_cbmc(c: &Crate) -> (String, std::path::PathBuf) {
    let real = portcheck::cbmc::Cbmc::locate()
        .expect("CBMC installed")
        .path;
    let log = c.path("cbmc-calls.log");
    let script = c.path("cbmc-counting");
    std::fs::write(
        &script,
        format!(
            "#!/bin/sh\ncase \"$1\" in --version) ;; *) echo call >> '{}' ;; esac\nexec '{}' \"$@\"\n",
            log.display(),
            real.display()
        ),
    )
    .unwrap();
    std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o755)).unwrap();
    (script.to_str().unwrap().to_string(), log)
}

fn calls(log: &std::path::Path) -> usize {
    std::fs::read_to_string(log)
        .map(|s| s.lines().count())
        .unwrap_or(0)
}

/// (job id, verdict, counterexample) of every job, in order.
fn verdicts(r: &Results) -> Vec<(String, String, Option<String>)> {
    r.jobs
        .iter()
        .map(|j| {
            (
                j.id(),
                j.verdict.clone(),
                j.counterexample
                    .as_ref()
                    .map(|c| serde_json::to_string(c).unwrap()),
            )
        })
        .collect()
}

fn cached(r: &Results) -> Vec<(String, bool)> {
    r.jobs.iter().map(|j| (j.vhc.clone(), j.cached)).collect()
}

#[test]
fn second_run_from_cache_and_changes_invalidate_exactly_their_jobs() {
    let c = fleet("[100.0, 130.0]");
    let (cbmc, log) = counting_cbmc(&c);
    let env = [("PORTCHECK_CBMC", cbmc.as_str())];

    let first = check_json(&c, &[], &env, 10);
    assert_eq!(first.jobs.len(), 4);
    assert!(first
        .jobs
        .iter()
        .all(|j| j.verdict == "UNSAFE" && !j.cached));
    let entries = std::fs::read_dir(c.path("target/portcheck/cache"))
        .unwrap()
        .count();
    assert!(entries >= 1, "no cache entry written");

    // Nothing changed: every verdict from the cache, identical, no CBMC call.
    let before = calls(&log);
    let second = check_json(&c, &[], &env, 10);
    assert_eq!(calls(&log), before, "the cached run called CBMC");
    assert!(
        second.jobs.iter().all(|j| j.cached),
        "{:?}",
        cached(&second)
    );
    assert_eq!(verdicts(&second), verdicts(&first));
    let strip = |r: &Record| {
        let mut r = r.clone();
        r.cached = false;
        r
    };
    assert_eq!(
        second.jobs.iter().map(strip).collect::<Vec<_>>(),
        first.jobs,
        "a cached record differs from the checked one beyond the marker"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(c.path("results.json")).unwrap()).unwrap();
    assert_eq!(json["jobs"][0]["cached"], true);

    // Another safe-set file of vhc2 (same VHC; still certified, so only its
    // statistics differ): only vhc2's jobs are checked again.
    let p = c.path("vhc/vhc2.car.safeset.json");
    let mut set = SafeSet::load(&p).unwrap();
    set.stats.seconds += 1.0;
    set.write(&p).unwrap();
    // Checked again, not answered from the cache (the goto evaluator finds
    // these violations natively, so a re-check need not call CBMC).
    let third = check_json(&c, &[], &env, 10);
    assert_eq!(
        cached(&third),
        [
            ("vhc1".into(), true),
            ("vhc1".into(), true),
            ("vhc2".into(), false),
            ("vhc2".into(), false)
        ]
    );

    // A changed VHC file (and its re-written sets): only vhc1's jobs.
    // A smaller disturbance keeps the committed sets invariant (re-stamped).
    c.edit("vhc/vhc1.toml", "w_max_mps2 = 0.05", "w_max_mps2 = 0.04");
    c.restamp_safe_sets("vhc/vhc1.toml", "vhc/vhc1.toml");
    let fourth = check_json(&c, &[], &env, 10);
    assert_eq!(
        cached(&fourth),
        [
            ("vhc1".into(), false),
            ("vhc1".into(), false),
            ("vhc2".into(), true),
            ("vhc2".into(), true)
        ]
    );

    // Corrupt every entry: all recomputed (and verdicts as before), none trusted.
    let mut corrupted = 0;
    for d in std::fs::read_dir(c.path("target/portcheck/cache")).unwrap() {
        for f in std::fs::read_dir(d.unwrap().path()).unwrap() {
            let f = f.unwrap().path();
            let text = std::fs::read_to_string(&f).unwrap();
            std::fs::write(&f, text.replace("UNSAFE", "SAFE")).unwrap();
            corrupted += 1;
        }
    }
    assert!(corrupted >= 4);
    let fifth = check_json(&c, &[], &env, 10);
    assert!(fifth
        .jobs
        .iter()
        .all(|j| !j.cached && j.verdict == "UNSAFE"));

    // --no-cache: everything checked again.
    let sixth = check_json(&c, &["--no-cache"], &env, 10);
    assert!(sixth.jobs.iter().all(|j| !j.cached));
    assert_eq!(verdicts(&sixth), verdicts(&fifth));
}

#[test]
fn network_jobs_answer_from_the_cache_until_a_weight_file_changes() {
    use network_support::*;
    let c = Crate {
        dir: tempfile::tempdir().unwrap(),
    };
    let net = law(-kappa(), 4);
    write_crate(c.dir.path(), &net, &net);
    let (cbmc, log) = counting_cbmc(&c);
    let env = [("PORTCHECK_CBMC", cbmc.as_str())];
    // The engine's scratch directory of the job (steps 1 and 2 write there).
    let work = c.path("target/portcheck/nn_test/nntest-car-0");

    let first = check_json(&c, &[], &env, 0);
    assert_eq!(first.jobs.len(), 1);
    assert!(first.jobs[0].verdict == "SAFE" && !first.jobs[0].cached);
    assert!(calls(&log) >= 1, "step 2 did not call CBMC");
    assert!(work.exists());

    // Nothing changed: from the cache, no CBMC call, no step run at all.
    std::fs::remove_dir_all(&work).unwrap();
    let before = calls(&log);
    let second = check_json(&c, &[], &env, 0);
    assert_eq!(calls(&log), before, "the cached run called CBMC");
    assert!(second.jobs[0].cached, "{:?}", second.jobs[0]);
    assert!(!work.exists(), "the cached run ran the three-step check");
    let mut strip = second.jobs[0].clone();
    strip.cached = false;
    assert_eq!(strip, first.jobs[0], "the cached record differs");
    assert!(strip
        .notes
        .iter()
        .any(|n| n.starts_with("step 3 (verifier): SAFE")));

    // Another reduced weight file (step 2's input): checked again.
    std::fs::write(c.path("nn/reduced.json"), net.reduced(1).to_json()).unwrap();
    let third = check_json(&c, &[], &env, 0);
    assert!(!third.jobs[0].cached && third.jobs[0].verdict == "SAFE");
    assert!(calls(&log) > before, "step 2 was not run again");

    // Another weight file (the deployment code unchanged): checked again,
    // and now step 1 finds the deployment code disagrees with it.
    let mut changed = net.clone();
    changed.layers[1].bias[0] += 1e-6;
    std::fs::write(c.path("nn/weights.json"), changed.to_json()).unwrap();
    let fourth = check_json(&c, &[], &env, 10);
    let j = &fourth.jobs[0];
    assert!(!j.cached && j.verdict == "UNSAFE", "{j:?}");
    assert!(j.counterexample.as_ref().is_some_and(|x| x.replayed));
    // ... and that replayed UNSAFE is kept like any other.
    let fifth = check_json(&c, &[], &env, 10);
    assert!(fifth.jobs[0].cached, "{:?}", fifth.jobs[0]);
    assert_eq!(verdicts(&fifth), verdicts(&fourth));

    // A changed deployment file: checked again.
    let h = c.path("c/nn_weights.h");
    let text = std::fs::read_to_string(&h).unwrap();
    std::fs::write(&h, format!("{text}\n/* edited */\n")).unwrap();
    let sixth = check_json(&c, &[], &env, 10);
    assert!(!sixth.jobs[0].cached);
}

/// A header the source includes from its own directory (no `include-dirs`),
/// which includes another one: editing the inner header must check the job
/// again, never answer the old SAFE from the cache. `hand_safe` with the gain
/// `-e` is SAFE, with `-2.5 e` UNSAFE (tests/fixtures/acc-hand/c/hand.c).
#[test]
fn an_edited_header_included_from_a_source_is_checked_again() {
    let c = Crate::bare("acc-hand");
    let file = portcheck::config::vhc::load(&c.path("vhc/hand.toml")).unwrap();
    hand::set(
        file.class(portcheck::config::vhc::ObjectClass::Car)
            .unwrap(),
    )
    .write(&c.path("vhc/hand.car.safeset.json"))
    .unwrap();
    c.edit("Cargo.toml", "include-dirs = [\"c\"]\n", "");
    std::fs::create_dir_all(c.path("c/tune")).unwrap();
    std::fs::write(c.path("c/gain.h"), "#include \"tune/k.h\"\n").unwrap();
    std::fs::write(c.path("c/tune/k.h"), "#define HAND_KE 1.0\n").unwrap();
    c.edit(
        "c/hand.c",
        "#include \"hand.h\"\n",
        "#include \"hand.h\"\n#include \"gain.h\"\n",
    );
    c.edit(
        "c/hand.c",
        "return -e + 0.1 * (g - 40.0);",
        "return -HAND_KE * e + 0.1 * (g - 40.0);",
    );
    let first = check_json(&c, &[], &[], 0);
    assert!(first.jobs.iter().all(|j| j.verdict == "SAFE" && !j.cached));
    let second = check_json(&c, &[], &[], 0);
    assert!(
        second.jobs.iter().all(|j| j.cached),
        "{:?}",
        cached(&second)
    );

    std::fs::write(c.path("c/tune/k.h"), "#define HAND_KE 2.5\n").unwrap();
    let third = check_json(&c, &[], &[], 10);
    let j = &third.jobs[0];
    assert!(!j.cached && j.verdict == "UNSAFE", "stale verdict: {j:?}");
}

/// An input edited while its job is being checked (here by the CBMC wrapper
/// itself, on every call): the verdict is not stored under the key of the
/// inputs as they were when the run started, so restoring them does not
/// answer from the cache a verdict that was computed on other contents.
#[test]
fn a_header_edited_during_the_check_does_not_cache_its_verdict() {
    let c = Crate::bare("acc-hand");
    let file = portcheck::config::vhc::load(&c.path("vhc/hand.toml")).unwrap();
    hand::set(
        file.class(portcheck::config::vhc::ObjectClass::Car)
            .unwrap(),
    )
    .write(&c.path("vhc/hand.car.safeset.json"))
    .unwrap();
    let header = c.path("c/hand.h");
    let original = std::fs::read_to_string(&header).unwrap();
    let real = portcheck::cbmc::Cbmc::locate()
        .expect("CBMC installed")
        .path;
    let script = c.path("cbmc-editing");
    std::fs::write(
        &script,
        format!(
            "#!/bin/sh\ncase \"$1\" in --version) ;; *) echo '/* edited */' >> '{}' ;; esac\nexec '{}' \"$@\"\n",
            header.display(),
            real.display()
        ),
    )
    .unwrap();
    std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o755)).unwrap();
    let env = [("PORTCHECK_CBMC", script.to_str().unwrap())];
    let first = check_json(&c, &[], &env, 0);
    assert!(first.jobs.iter().all(|j| j.verdict == "SAFE" && !j.cached));
    assert_ne!(std::fs::read_to_string(&header).unwrap(), original);
    std::fs::write(&header, &original).unwrap();
    let second = check_json(&c, &[], &[], 0);
    assert!(
        second.jobs.iter().all(|j| !j.cached),
        "a verdict of edited inputs answered: {:?}",
        cached(&second)
    );
}
