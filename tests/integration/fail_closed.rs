//! Fault injection against the real pipeline (binary, front end, checker,
//! CBMC runner): every way the verifier can break ends in INCONCLUSIVE (exit
//! 20) or an error (exit 1), never in SAFE (DESIGN.md section 4).
//!
//! The crate is tests/fixtures/acc-hand: the hand-made VHC and safe set of
//! tests/integration/engine_verdicts.rs with the controller that is SAFE by construction,
//! so the native passes find nothing and the verdict rests on CBMC alone.
//! `real_cbmc_proves_the_fixture_safe` is the positive control: with the real
//! CBMC the same job is SAFE, so each fault below is what turns it into
//! INCONCLUSIVE. The faulty tools are small fakes selected with
//! `PORTCHECK_CBMC` (allowed here: these tests assert failure handling, never
//! a proof). The verdict-cache faults at the end use the real CBMC: a
//! damaged, foreign or stale entry must be checked again, an unwritable
//! cache must leave the verdict as it is. Every observation becomes a row of
//! docs/failure-modes.md (tests/integration/common/failure_modes.rs).

use crate::common;
use crate::engine;

use common::failure_modes::observe;
use common::*;
use portcheck::config::vhc::{self, ObjectClass};
use portcheck::results::{Record, Results};
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::Output;

/// The hand crate with its (by hand) invariant safe set.
fn hand_crate() -> Crate {
    let c = Crate::bare("acc-hand");
    let file = vhc::load(&c.path("vhc/hand.toml")).unwrap();
    let v = file.class(ObjectClass::Car).unwrap();
    engine::set(v)
        .write(&c.path("vhc/hand.car.safeset.json"))
        .unwrap();
    c
}

/// A fake `cbmc`: answers `--version` with `version`, otherwise runs `body` (sh).
fn fake(c: &Crate, name: &str, version: &str, body: &str) -> PathBuf {
    let p = c.path(name);
    std::fs::write(
        &p,
        format!("#!/bin/sh\nif [ \"$1\" = --version ]; then\n{version}\nfi\n{body}\n"),
    )
    .unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    p
}

const V66: &str = "echo '6.6.0 (cbmc-6.6.0)'; exit 0";

/// `cargo portcheck check` on the crate, JSON report to a file.
fn check(c: &Crate, cbmc: &Path, extra: &[&str]) -> (Output, Option<Record>) {
    let json = c.path("results.json");
    let _ = std::fs::remove_file(&json);
    let mut args = vec![
        "check",
        "-q",
        "--format",
        "json",
        "--falsify-samples",
        "0",
        "--output",
        json.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let out = c.run(&args, &[("PORTCHECK_CBMC", cbmc.to_str().unwrap())]);
    let rec = std::fs::read_to_string(&json)
        .ok()
        .map(|t| Results::from_json(&t).unwrap())
        .map(|r| {
            assert_eq!(r.jobs.len(), 1);
            r.jobs[0].clone()
        });
    (out, rec)
}

fn text(out: &Output) -> String {
    format!(
        "exit {:?}\nstderr: {}\nstdout: {}",
        out.status.code(),
        String::from_utf8_lossy(&out.stderr),
        String::from_utf8_lossy(&out.stdout)
    )
}

/// INCONCLUSIVE with exit 20 and a reason containing `needle`; recorded as row `id`.
fn assert_inconclusive(id: &str, fault: &str, out: &Output, rec: Option<Record>, needle: &str) {
    let rec = rec.unwrap_or_else(|| panic!("{id}: no report\n{}", text(out)));
    assert_ne!(rec.verdict, "SAFE", "{id}: {rec:?}");
    assert_eq!(rec.verdict, "INCONCLUSIVE", "{id}: {rec:?}");
    assert_eq!(out.status.code(), Some(20), "{id}: {}", text(out));
    let reason = rec.reason.clone().unwrap_or_default();
    assert!(
        reason.contains(needle),
        "{id}: reason does not mention {needle:?}: {reason}"
    );
    observe(
        id,
        fault,
        &format!("INCONCLUSIVE: \"{needle}\""),
        out.status.code(),
    );
}

/// Exit 1 with one `error:` line containing `needle`; recorded as row `id`.
fn assert_error_row(id: &str, fault: &str, out: &Output, needle: &str) {
    assert_error(out, &[needle]);
    observe(
        id,
        fault,
        &format!("error: \"{needle}\""),
        out.status.code(),
    );
}

#[test]
fn real_cbmc_proves_the_fixture_safe_and_a_full_disk_is_an_error() {
    let c = hand_crate();
    let cbmc = portcheck::cbmc::Cbmc::locate()
        .expect("CBMC is installed (bash .ci/install-cbmc.sh)")
        .path;
    let (out, rec) = check(&c, &cbmc, &[]);
    let rec = rec.unwrap_or_else(|| panic!("{}", text(&out)));
    assert_eq!(rec.verdict, "SAFE", "{rec:?}");
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    observe(
        "control.real-cbmc",
        "positive control: the fixture job with the real CBMC",
        "SAFE",
        out.status.code(),
    );
    // The same SAFE run, its report written to a full disk: not exit 0.
    let out = c.run(
        &[
            "check",
            "-q",
            "--falsify-samples",
            "0",
            "--format",
            "json",
            "--output",
            "/dev/full",
        ],
        &[("PORTCHECK_CBMC", cbmc.to_str().unwrap())],
    );
    assert_error_row(
        "disk.output-full",
        "SAFE job, `--output /dev/full` (disk full while writing results)",
        &out,
        "cannot write the report to /dev/full",
    );
}

#[test]
fn real_cbmc_with_a_tiny_timeout_is_inconclusive() {
    let c = hand_crate();
    let cbmc = portcheck::cbmc::Cbmc::locate().unwrap().path;
    let (out, rec) = check(&c, &cbmc, &["--timeout", "0.001"]);
    assert_inconclusive(
        "cbmc.real-timeout",
        "real CBMC, `--timeout 0.001`",
        &out,
        rec,
        "timed out",
    );
}

#[test]
fn killed_mid_run() {
    let c = hand_crate();
    let f = fake(
        &c,
        "cbmc-killed",
        V66,
        "printf '[{\"program\":\"CBMC 6.6.0\"},'; kill -9 $$",
    );
    let (out, rec) = check(&c, &f, &[]);
    assert_inconclusive(
        "cbmc.killed",
        "CBMC killed (SIGKILL) mid-run, half its JSON written",
        &out,
        rec,
        "killed by signal 9",
    );
}

#[test]
fn exit_0_with_truncated_json() {
    let c = hand_crate();
    let f = fake(
        &c,
        "cbmc-truncated",
        V66,
        "printf '[{\"program\":\"CBMC 6.6.0\"},{\"result\":[{\"property\":\"p.1\",\"description\":\"d\",\"status\":\"SUCC'; exit 0",
    );
    let (out, rec) = check(&c, &f, &[]);
    assert_inconclusive(
        "cbmc.truncated-json",
        "CBMC exits 0, JSON cut off inside the result list",
        &out,
        rec,
        "output did not parse",
    );
}

#[test]
fn exit_0_with_garbled_json() {
    let c = hand_crate();
    let f = fake(
        &c,
        "cbmc-garbled",
        V66,
        "echo '<html>not json</html>'; exit 0",
    );
    let (out, rec) = check(&c, &f, &[]);
    assert_inconclusive(
        "cbmc.garbled-json",
        "CBMC exits 0, stdout is not JSON",
        &out,
        rec,
        "output did not parse",
    );
}

#[test]
fn exit_0_with_a_wrongly_shaped_result() {
    let c = hand_crate();
    let f = fake(
        &c,
        "cbmc-shape",
        V66,
        "echo '[{\"result\":{\"property\":\"p.1\",\"status\":\"SUCCESS\"}},{\"cProverStatus\":\"success\"}]'; exit 0",
    );
    let (out, rec) = check(&c, &f, &[]);
    assert_inconclusive(
        "cbmc.result-not-a-list",
        "CBMC exits 0, valid JSON but `result` is an object, not a list",
        &out,
        rec,
        "result list",
    );
}

#[test]
fn exit_0_with_no_properties() {
    let c = hand_crate();
    let f = fake(
        &c,
        "cbmc-none",
        V66,
        "echo '[{\"program\":\"CBMC 6.6.0\"},{\"cProverStatus\":\"success\"}]'; exit 0",
    );
    let (out, rec) = check(&c, &f, &[]);
    assert_inconclusive(
        "cbmc.no-properties",
        "CBMC exits 0 with status success and no properties",
        &out,
        rec,
        "reported no properties",
    );
}

#[test]
fn exit_0_with_an_undecided_property() {
    let c = hand_crate();
    let f = fake(
        &c,
        "cbmc-unknown",
        V66,
        "echo '[{\"result\":[{\"property\":\"p.1\",\"description\":\"d\",\"status\":\"SUCCESS\"},{\"property\":\"p.2\",\"description\":\"d\",\"status\":\"UNKNOWN\"}]},{\"cProverStatus\":\"success\"}]'; exit 0",
    );
    let (out, rec) = check(&c, &f, &[]);
    assert_inconclusive(
        "cbmc.unknown-property",
        "CBMC exits 0, one property UNKNOWN, the rest SUCCESS",
        &out,
        rec,
        "could not decide property p.2",
    );
}

#[test]
fn all_success_but_an_error_exit() {
    let c = hand_crate();
    let f = fake(
        &c,
        "cbmc-exit6",
        V66,
        "echo '[{\"result\":[{\"property\":\"p.1\",\"description\":\"d\",\"status\":\"SUCCESS\"}]},{\"cProverStatus\":\"success\"}]'; exit 6",
    );
    let (out, rec) = check(&c, &f, &[]);
    assert_inconclusive(
        "cbmc.success-exit-6",
        "every property SUCCESS but CBMC exits 6",
        &out,
        rec,
        "exited with code 6",
    );
}

#[test]
fn hangs_past_the_timeout() {
    let c = hand_crate();
    // A child holds the pipes open too: the whole process group must go.
    let f = fake(&c, "cbmc-hang", V66, "sleep 600 & sleep 600");
    let t = std::time::Instant::now();
    let (out, rec) = check(&c, &f, &["--timeout", "1"]);
    assert!(t.elapsed().as_secs() < 120, "{:?}", t.elapsed());
    assert_inconclusive(
        "cbmc.hang",
        "CBMC (and a child) sleep past `--timeout 1`",
        &out,
        rec,
        "timed out",
    );
}

#[test]
fn runs_out_of_memory_under_the_limit() {
    // Reserves address space in 256 MiB steps (untouched: no real memory is
    // used) until the runner's RLIMIT_AS stops it, then fails like CBMC does
    // (std::bad_alloc, abort). Without the limit it would reach 1 TiB and
    // claim a proof: the test would then see SAFE and fail.
    let c = hand_crate();
    let src = c.path("fake_oom.c");
    std::fs::write(
        &src,
        r#"#include <stdio.h>
#include <stdlib.h>
#include <string.h>
int main(int argc, char **argv)
{
    if (argc > 1 && strcmp(argv[1], "--version") == 0) {
        puts("6.6.0 (cbmc-6.6.0)");
        return 0;
    }
    size_t chunk = (size_t)256 << 20, total = 0;
    while (total < ((size_t)1 << 40)) {
        if (!malloc(chunk)) {
            fputs("terminate called after throwing an instance of 'std::bad_alloc'\n  what():  std::bad_alloc\n", stderr);
            abort();
        }
        total += chunk;
    }
    puts("[{\"result\":[{\"property\":\"p.1\",\"description\":\"d\",\"status\":\"SUCCESS\"}]},{\"cProverStatus\":\"success\"}]");
    return 0;
}
"#,
    )
    .unwrap();
    let exe = c.path("cbmc-oom");
    let st = std::process::Command::new(portcheck::controller::adapter::c_compiler())
        .arg("-o")
        .arg(&exe)
        .arg(&src)
        .status()
        .unwrap();
    assert!(st.success());
    let (out, rec) = check(&c, &exe, &[]);
    assert_inconclusive(
        "cbmc.out-of-memory",
        "CBMC exhausts the runner's memory limit (RLIMIT_AS) and aborts with std::bad_alloc",
        &out,
        rec,
        "out of memory",
    );
}

#[test]
fn missing_too_old_or_broken_cbmc_is_an_error() {
    let c = hand_crate();
    let out = c.run(
        &["check", "-q"],
        &[("PORTCHECK_CBMC", c.path("no-such-cbmc").to_str().unwrap())],
    );
    assert_error_row(
        "cbmc.missing",
        "PORTCHECK_CBMC names a file that does not exist",
        &out,
        "does not exist",
    );
    let old = fake(
        &c,
        "cbmc-old",
        "echo '5.12.0 (cbmc-5.12.0)'; exit 0",
        "exit 0",
    );
    let out = c.run(
        &["check", "-q"],
        &[("PORTCHECK_CBMC", old.to_str().unwrap())],
    );
    assert_error_row(
        "cbmc.too-old",
        "CBMC 5.12.0 (older than 5.95)",
        &out,
        "is CBMC 5.12.0, portcheck needs >= 5.95.0",
    );
    let broken = fake(&c, "cbmc-broken", "echo oops >&2; exit 3", "exit 0");
    let out = c.run(
        &["check", "-q"],
        &[("PORTCHECK_CBMC", broken.to_str().unwrap())],
    );
    assert_error_row(
        "cbmc.broken-version",
        "`cbmc --version` exits 3",
        &out,
        "did not run `--version`",
    );
    let garbage = fake(&c, "cbmc-noversion", "echo 'hello'; exit 0", "exit 0");
    let out = c.run(
        &["check", "-q"],
        &[("PORTCHECK_CBMC", garbage.to_str().unwrap())],
    );
    assert_error_row(
        "cbmc.unreadable-version",
        "`cbmc --version` prints no version number",
        &out,
        "unreadable version",
    );
}

#[test]
fn stdout_on_a_full_disk_is_an_error() {
    let c = hand_crate();
    let f = fake(&c, "cbmc-garbled", V66, "echo 'not json'; exit 0");
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let out = std::process::Command::new(BIN)
        .args(["portcheck", "check", "-q", "--falsify-samples", "0"])
        .arg("--manifest-path")
        .arg(c.path("Cargo.toml"))
        .env("CARGO_TARGET_DIR", c.path("target"))
        .env("PORTCHECK_CBMC", &f)
        .stdout(full)
        .output()
        .unwrap();
    assert_error_row(
        "disk.stdout-full",
        "report on stdout, stdout is /dev/full",
        &out,
        "cannot write the report to stdout",
    );
}

// The verdict cache (src/run/cache.rs) under damage, version skew, changed
// sources and unwritable directories, all with the real CBMC. The unsafe
// job is the fixture's controller plus a constant +8 m/s^2 (e+ >= 6 > 4
// everywhere in S), which CBMC refutes in its first cell.

/// The hand crate with `hand_safe` made UNSAFE by a one-line change.
fn make_unsafe(c: &Crate) {
    c.edit(
        "c/hand.c",
        "    (void)v_set;\n    return base(v, vt, h);\n}\n\n/* UNSAFE on a tiny",
        "    (void)v_set;\n    return base(v, vt, h) + 8.0;\n}\n\n/* UNSAFE on a tiny",
    );
}

fn real_cbmc() -> PathBuf {
    portcheck::cbmc::Cbmc::locate()
        .expect("CBMC is installed (bash .ci/install-cbmc.sh)")
        .path
}

/// Every entry file under the crate's cache directory (sorted).
fn entries(c: &Crate) -> Vec<PathBuf> {
    let mut out = Vec::new();
    if let Ok(dirs) = std::fs::read_dir(c.path("target/portcheck/cache")) {
        for d in dirs {
            for f in std::fs::read_dir(d.unwrap().path()).unwrap() {
                out.push(f.unwrap().path());
            }
        }
    }
    out.sort();
    out
}

/// The only entry of the crate's cache.
fn entry(c: &Crate) -> PathBuf {
    let e = entries(c);
    assert_eq!(e.len(), 1, "{e:?}");
    e[0].clone()
}

fn edit_json(p: &Path, f: impl FnOnce(&mut serde_json::Value)) {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
    f(&mut v);
    std::fs::write(p, serde_json::to_string_pretty(&v).unwrap()).unwrap();
}

/// A checked (not cached) `verdict` with its exit code; an UNSAFE one replayed.
fn assert_checked(id: &str, out: &Output, rec: &Option<Record>, verdict: &str) -> Record {
    let rec = rec
        .clone()
        .unwrap_or_else(|| panic!("{id}: no report\n{}", text(out)));
    assert_eq!(rec.verdict, verdict, "{id}: {rec:?}");
    let code = if verdict == "SAFE" { 0 } else { 10 };
    assert_eq!(out.status.code(), Some(code), "{id}: {}", text(out));
    assert!(!rec.cached, "{id}: answered from the cache: {rec:?}");
    // Decided here and now: CBMC ran, or the goto evaluator found a
    // violation that the native build replayed (no CBMC run needed).
    let decided = rec.cbmc_runs > 0
        || rec
            .notes
            .iter()
            .any(|n| n == portcheck::goto::ENGINE_GOTO_UNSAFE);
    assert!(decided, "{id}: no engine decided the job: {rec:?}");
    if verdict == "UNSAFE" {
        assert!(rec.counterexample.as_ref().unwrap().replayed, "{rec:?}");
    }
    rec
}

/// Run with the real CBMC; the cache must miss and the job be checked to `verdict`.
fn assert_recomputed(id: &str, fault: &str, c: &Crate, verdict: &str) {
    let (out, rec) = check(c, &real_cbmc(), &[]);
    assert_checked(id, &out, &rec, verdict);
    let replayed = if verdict == "UNSAFE" {
        " (replayed)"
    } else {
        ""
    };
    observe(
        id,
        fault,
        &format!("cache miss, checked again with CBMC: {verdict}{replayed}"),
        out.status.code(),
    );
}

/// Run with the real CBMC; the job must be answered from the cache.
fn assert_cached(c: &Crate, verdict: &str) {
    let (out, rec) = check(c, &real_cbmc(), &[]);
    let rec = rec.unwrap_or_else(|| panic!("no report\n{}", text(&out)));
    assert!(rec.cached, "not answered from the cache: {rec:?}");
    assert_eq!(rec.verdict, verdict, "{rec:?}");
}

#[test]
fn damaged_or_foreign_cache_entries_are_checked_again() {
    let c = hand_crate();
    make_unsafe(&c);
    let cbmc = real_cbmc();
    let (out, rec) = check(&c, &cbmc, &[]);
    assert_checked("cache.first-run", &out, &rec, "UNSAFE");
    let p = entry(&c);
    let good = std::fs::read_to_string(&p).unwrap();
    // Control: the intact entry answers (so each miss below is the damage).
    assert_cached(&c, "UNSAFE");

    std::fs::write(&p, &good[..good.len() / 2]).unwrap();
    assert_recomputed(
        "cache.truncated",
        "UNSAFE job, its cache entry cut in half",
        &c,
        "UNSAFE",
    );
    std::fs::write(&p, "\u{0}\u{1}garbage{{\"verdict\":\"SAFE\"").unwrap();
    assert_recomputed(
        "cache.garbled",
        "UNSAFE job, its cache entry replaced by bytes that are not JSON",
        &c,
        "UNSAFE",
    );
    // Well-formed JSON, only the verdict flipped: the digest no longer matches.
    std::fs::write(&p, &good).unwrap();
    edit_json(&p, |v| {
        v["outcome"]["verdict"] = serde_json::json!({"verdict": "SAFE"});
    });
    assert_recomputed(
        "cache.edited-unsafe-to-safe",
        "UNSAFE job, entry edited to `\"verdict\": \"SAFE\"` (counterexample removed, digest left)",
        &c,
        "UNSAFE",
    );
    // Another release (or cache schema) wrote it: its digest is intact, the
    // version is what rejects it.
    std::fs::write(&p, &good).unwrap();
    edit_json(&p, |v| v["portcheck_version"] = "0.0.0-other".into());
    assert_recomputed(
        "cache.other-version",
        "UNSAFE job, intact entry with `portcheck_version` \"0.0.0-other\"",
        &c,
        "UNSAFE",
    );
    std::fs::write(&p, &good).unwrap();
    edit_json(&p, |v| v["schema"] = "portcheck.cache/0".into());
    assert_recomputed(
        "cache.other-schema",
        "UNSAFE job, intact entry with `schema` \"portcheck.cache/0\"",
        &c,
        "UNSAFE",
    );
    std::fs::write(&p, &good).unwrap();
    edit_json(&p, |v| {
        let k = v["key"].as_str().unwrap().to_string();
        let last = if k.ends_with('0') { '1' } else { '0' };
        v["key"] = format!("{}{last}", &k[..k.len() - 1]).into();
    });
    assert_recomputed(
        "cache.other-key",
        "UNSAFE job, entry's `key` field edited (last hex digit changed)",
        &c,
        "UNSAFE",
    );
    // The recomputed verdict replaced the damaged entry.
    assert_cached(&c, "UNSAFE");

    // The other direction on the SAFE job: an UNSAFE verdict (a well-formed
    // counterexample taken from the entry above) with the SAFE entry's digest.
    let s = hand_crate();
    let (out, rec) = check(&s, &cbmc, &[]);
    assert_checked("cache.first-run-safe", &out, &rec, "SAFE");
    let sp = entry(&s);
    let unsafe_verdict =
        serde_json::from_str::<serde_json::Value>(&good).unwrap()["outcome"]["verdict"].clone();
    edit_json(&sp, |v| v["outcome"]["verdict"] = unsafe_verdict);
    assert_recomputed(
        "cache.edited-safe-to-unsafe",
        "SAFE job, entry's verdict replaced by an UNSAFE one with a counterexample (digest left)",
        &s,
        "SAFE",
    );
}

#[test]
fn a_safe_entry_of_a_changed_controller_is_not_reused() {
    let c = hand_crate();
    let cbmc = real_cbmc();
    let (out, rec) = check(&c, &cbmc, &[]);
    assert_checked("cache.first-run-safe", &out, &rec, "SAFE");
    let old = entry(&c);
    let safe_entry = std::fs::read_to_string(&old).unwrap();
    make_unsafe(&c);
    assert_recomputed(
        "cache.changed-source",
        "SAFE entry cached, then the controller source edited to be unsafe (+8 m/s^2)",
        &c,
        "UNSAFE",
    );
    // A new key, so a second entry; the SAFE one stays for the old source.
    let all = entries(&c);
    assert_eq!(all.len(), 2, "{all:?}");
    let new = all.into_iter().find(|p| *p != old).unwrap();
    // The old SAFE entry copied to the new key's file name: its `key` field
    // (and digest) still name the old key.
    std::fs::write(&new, &safe_entry).unwrap();
    assert_recomputed(
        "cache.moved-entry",
        "controller edited to be unsafe, the old source's SAFE entry copied to the new key's file",
        &c,
        "UNSAFE",
    );
}

/// `check` must warn about the cache (exit code and verdict unchanged).
fn assert_cache_warning(id: &str, fault: &str, out: &Output, rec: &Option<Record>, verdict: &str) {
    assert_checked(id, out, rec, verdict);
    let needle = "warning: cannot write the cache entry";
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(needle), "{id}: {}", text(out));
    observe(
        id,
        fault,
        &format!("{verdict}, \"{needle}\" on stderr"),
        out.status.code(),
    );
}

#[test]
fn an_unwritable_cache_does_not_change_the_verdict() {
    // A regular file where the cache directory goes: create_dir_all fails
    // (even as root, unlike a read-only directory).
    let c = hand_crate();
    std::fs::create_dir_all(c.path("target/portcheck")).unwrap();
    std::fs::write(c.path("target/portcheck/cache"), "not a directory").unwrap();
    let (out, rec) = check(&c, &real_cbmc(), &[]);
    assert_cache_warning(
        "cache.dir-is-a-file",
        "SAFE job, `target/portcheck/cache` is a regular file (cache write fails)",
        &out,
        &rec,
        "SAFE",
    );

    // A directory where the entry goes: the entry cannot be read (a miss),
    // the temporary file is written but the rename onto it fails; the
    // temporary file must not be left behind.
    let u = hand_crate();
    make_unsafe(&u);
    let (out, rec) = check(&u, &real_cbmc(), &[]);
    assert_checked("cache.first-run", &out, &rec, "UNSAFE");
    let p = entry(&u);
    std::fs::remove_file(&p).unwrap();
    std::fs::create_dir(&p).unwrap();
    let (out, rec) = check(&u, &real_cbmc(), &[]);
    assert_cache_warning(
        "cache.entry-is-a-dir",
        "UNSAFE job, a directory in place of its cache entry (read and rename fail)",
        &out,
        &rec,
        "UNSAFE",
    );
    let left: Vec<_> = std::fs::read_dir(p.parent().unwrap())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .filter(|n| n.to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(left.is_empty(), "temporary files left behind: {left:?}");
}
