//! `cargo portcheck explain JOB` and `cargo portcheck completions SHELL`
//! with the binary.
//!
//! The explain fixture is tests/fixtures/acc-hand with `hand_full` (always
//! full throttle: e+ = e + 8 > 4 on the whole set, UNSAFE by construction):
//! `check` keeps its results in target/portcheck/last-results.json, `explain`
//! reads them, prints the counterexample and replays it again (exit 10).
//! Once the C source is changed to the safe controller the same
//! counterexample no longer replays: exit 1, never a silent pass.

use crate::common;

use common::*;
use std::path::Path;

fn unsafe_crate() -> Crate {
    hand_crate("hand_full")
}

fn text(o: &std::process::Output) -> String {
    format!(
        "stdout: {}\nstderr: {}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

#[test]
fn explain_prints_and_replays_the_counterexample_of_the_last_run() {
    let c = unsafe_crate();
    let out = c.run(&["check", "-q"], &[]);
    assert_eq!(out.status.code(), Some(10), "{}", text(&out));
    let last = c.path("target/portcheck/last-results.json");
    let results =
        portcheck::results::Results::from_json(&std::fs::read_to_string(&last).unwrap()).unwrap();
    let id = results.jobs[0].id();
    assert!(id.starts_with("acc_hand/hand/car/"), "{id}");
    // The summary names the command for each counterexample.
    let summary = String::from_utf8_lossy(&out.stdout);
    assert!(
        summary.contains(&format!("  cargo portcheck explain {id}\n")),
        "{summary}"
    );

    // By full id, from the default results file.
    let out = c.run(&["explain", &id], &[]);
    let t = text(&out);
    println!("{t}");
    assert_eq!(out.status.code(), Some(10), "{t}");
    for needle in [
        id.as_str(),
        "verdict:    UNSAFE",
        "counterexample: ",
        "replayed again natively: command = 8 (bit-identical to the report)",
        "still a violation",
        // Full throttle on the hand VHC: its consequence first, with its run.
        "consequence: hazard: ",
        "closed loop of the consequence",
        "  ended: ",
    ] {
        assert!(t.contains(needle), "missing {needle:?}: {t}");
    }
    // Full throttle breaks `e+ <= 4` (row 0, no physical quantity: it keeps
    // the row's units) or `g+ >= 20` (row 5, a gap growing with the closing
    // speed: in metres).
    assert!(
        t.contains("counterexample: safe-set row 0 exceeded by")
            || t.contains("counterexample: braking distance to the lead exceeds the gap by"),
        "{t}"
    );
    // The state components are named after the VHC's state.
    assert!(t.contains("  v    = ") && t.contains("  h    = "), "{t}");

    // By a unique part of the id, from an explicit file.
    let copy = c.path("results-copy.json");
    std::fs::copy(&last, &copy).unwrap();
    let out = c.run(
        &["explain", "--results", copy.to_str().unwrap(), "hand/car"],
        &[],
    );
    assert_eq!(out.status.code(), Some(10), "{}", text(&out));

    // An unknown job: an error listing the ids.
    let out = c.run(&["explain", "no/such/job"], &[]);
    assert_error(&out, &["no job `no/such/job`", &id]);

    // The controller fixed (full throttle replaced by the safe law): the old
    // counterexample no longer shows a violation, and explain says so (exit 1).
    c.edit(
        "c/hand.c",
        "(void)v; (void)vt; (void)h; (void)v_set;\n    return 8.0;",
        "(void)v_set;\n    return base(v, vt, h);",
    );
    let out = c.run(&["explain", &id], &[]);
    let line = assert_error(&out, &["does not show a violation", &id]);
    assert!(line.contains("run `cargo portcheck check` again"), "{line}");
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("no longer a violation"),
        "{}",
        text(&out)
    );
}

#[test]
fn explain_without_results_says_what_to_run() {
    let c = unsafe_crate();
    let out = c.run(&["explain", "hand"], &[]);
    assert_error(&out, &["last-results.json", "cargo portcheck check"]);
}

/// The bash script is sourced in a real bash and asked for completions the
/// way bash asks (COMP_WORDS, COMP_CWORD, the function's three arguments).
#[test]
fn bash_completions_complete_subcommands_and_their_flags() {
    let out = std::process::Command::new(BIN)
        .args(["portcheck", "completions", "bash"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    let script = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        script.contains("complete -F _cargo_portcheck") && script.contains(" cargo-portcheck\n"),
        "not a bash completion script for cargo-portcheck: {script}"
    );
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("cargo-portcheck.bash");
    std::fs::write(&file, &script).unwrap();
    let complete = |words: &[&str]| bash_complete(&file, "", "_cargo_portcheck", words);
    let subs = complete(&["cargo-portcheck", ""]);
    for sub in [
        "check",
        "rcis",
        "doctor",
        "supervisor",
        "report",
        "merge",
        "explain",
        "completions",
    ] {
        assert!(
            subs.split_whitespace().any(|w| w == sub),
            "`{sub}` not offered: {subs}"
        );
    }
    assert_eq!(complete(&["cargo-portcheck", "ex"]), "explain");
    assert_eq!(
        complete(&["cargo-portcheck", "explain", "--res"]),
        "--results"
    );
    assert_eq!(complete(&["cargo-portcheck", "check", "--sha"]), "--shard");
    assert!(complete(&["cargo-portcheck", "completions", "z"]).contains("zsh"));
    // Other shells are generated too; an unknown one is a usage error.
    for shell in ["zsh", "fish", "elvish", "powershell"] {
        let o = std::process::Command::new(BIN)
            .args(["portcheck", "completions", shell])
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(0), "{shell}: {}", text(&o));
        assert!(
            String::from_utf8_lossy(&o.stdout).contains("explain"),
            "{shell}"
        );
    }
    // fish: `cargo portcheck` completes as `cargo-portcheck`.
    let fish = std::process::Command::new(BIN)
        .args(["portcheck", "completions", "fish"])
        .output()
        .unwrap();
    assert!(
        String::from_utf8_lossy(&fish.stdout)
            .contains("complete -c cargo -n \"__fish_seen_subcommand_from portcheck\""),
        "{}",
        text(&fish)
    );
    let out = std::process::Command::new(BIN)
        .args(["portcheck", "completions", "tcsh"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
}

/// `cargo portcheck <TAB>`: the bash script wraps cargo's own completion
/// (a stand-in `_cargo` here, as bash-completion's loader would define it):
/// after `cargo portcheck` it completes portcheck's subcommands and flags,
/// anything else is still cargo's.
#[test]
fn bash_completions_work_after_cargo_portcheck() {
    let out = std::process::Command::new(BIN)
        .args(["portcheck", "completions", "bash"])
        .output()
        .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("cargo-portcheck.bash");
    std::fs::write(&file, &out.stdout).unwrap();
    let cargo_own =
        "_completion_loader() { _cargo() { COMPREPLY=(cargo-own); }; complete -F _cargo cargo; }; \
                     complete -p cargo; ";
    let complete =
        |words: &[&str]| bash_complete(&file, cargo_own, "_cargo_portcheck_via_cargo", words);
    let subs = complete(&["cargo", "portcheck", ""]);
    assert!(
        subs.contains("-F _cargo_portcheck_via_cargo cargo\n"),
        "the script registers for `cargo`: {subs}"
    );
    for sub in ["check", "explain", "completions", "doctor"] {
        assert!(
            subs.split_whitespace().any(|w| w == sub),
            "`{sub}` not offered: {subs}"
        );
    }
    assert!(complete(&["cargo", "portcheck", "ex"]).ends_with("\nexplain"));
    assert!(complete(&["cargo", "portcheck", "explain", "--res"]).ends_with("\n--results"));
    assert!(complete(&["cargo", "+stable", "portcheck", "check", "--sha"]).ends_with("\n--shard"));
    // Everything else is cargo's own completion, loaded on first use.
    assert!(complete(&["cargo", "bu"]).ends_with("\ncargo-own"));
}

/// `COMPREPLY` of the completion function `function` of the bash script
/// `file` for the command line `words` (the last one being completed), asked
/// the way bash asks (COMP_WORDS, COMP_CWORD, the function's three
/// arguments), after `setup`; with what `setup` printed before it.
fn bash_complete(file: &Path, setup: &str, function: &str, words: &[&str]) -> String {
    let n = words.len();
    let probe = format!(
        "source {}; {setup}COMP_WORDS=({}); COMP_CWORD={}; {function} {} '{}' '{}'; echo \"${{COMPREPLY[*]}}\"",
        file.display(),
        words.iter().map(|w| format!("'{w}'")).collect::<Vec<_>>().join(" "),
        n - 1,
        words[0],
        words[n - 1],
        words[n - 2],
    );
    let o = std::process::Command::new("bash")
        .args(["--norc", "-c", &probe])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    String::from_utf8_lossy(&o.stdout).trim().to_string()
}
