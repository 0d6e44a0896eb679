//! Fault injection against the real pipeline (binary, front end, checker,
//! CBMC runner): every way the verifier can break ends in INCONCLUSIVE (exit
//! 20) or an error (exit 1), never in SAFE (DESIGN.md section 4).
//!
//! The crate is tests/fixtures/acc-hand: the hand-made VHC and safe set of
//! tests/engine_verdicts.rs with the controller that is SAFE by construction,
//! so the native passes find nothing and the verdict rests on CBMC alone.
//! `real_cbmc_proves_the_fixture_safe` is the positive control: with the real
//! CBMC the same job is SAFE, so each fault below is what turns it into
//! INCONCLUSIVE. The faulty tools are small fakes selected with
//! `PORTCHECK_CBMC` (allowed here: these tests assert failure handling, never
//! a proof). Every observation becomes a row of docs/failure-modes.md
//! (tests/common/failure_modes.rs).

mod common;
#[path = "fixtures/engine/common.rs"]
mod engine;

use common::failure_modes::observe;
use common::*;
use portcheck::report::{Record, Results};
use portcheck::vhc::{self, ObjectClass};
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
    let st = std::process::Command::new(portcheck::adapter::c_compiler())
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
