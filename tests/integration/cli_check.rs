//! End to end through the real engine and the real CBMC: the front end turns a
//! controller crate into jobs, the checker decides them, the report carries
//! the verdict and the exit code follows DESIGN.md section 4.
//!
//! The safe set is the committed certified set of vhc1 (tests/integration/common). The
//! fixture's gap controller accelerates at up to 2.66 m/s^2 (saturated to
//! a_max = 2) when it is far behind a slow lead: at z = [30.8, 0.5, 181, 1.0]
//! (lead braking, a_T = -1) no braking is left in time, so UNSAFE with a
//! natively replayed counterexample is the answer. (A box over the ODD is no
//! longer accepted: it fails the certificate, see tests/integration/bad_input.rs.)
//! The timeout bounds CBMC's confirmation of the concrete state; the verdict
//! stands on the native replay either way.

use crate::common;
use common::*;
use portcheck::results::Results;

#[test]

fn gap_controller_is_unsafe_on_vhc1_with_a_replayed_counterexample() {
    let c = Crate::new("acc-scalar");
    let json = c.path("results.json");
    let out = c.run(
        &[
            "check",
            "-q",
            "--format",
            "json",
            "--output",
            json.to_str().unwrap(),
            "--timeout",
            "10",
        ],
        &[],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(10),
        "stderr: {err}\nstdout: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    let r = Results::from_json(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(r.exit_code, 10);
    assert_eq!(r.jobs.len(), 1);
    let job = &r.jobs[0];
    assert_eq!(
        (
            job.controller.as_str(),
            job.vhc.as_str(),
            job.verdict.as_str()
        ),
        ("acc_scalar", "vhc1", "UNSAFE")
    );
    let cex = job
        .counterexample
        .as_ref()
        .expect("an UNSAFE record carries its counterexample");
    assert!(cex.replayed, "{cex:?}");
    assert_eq!(cex.state.len(), 4);
    assert!(job.reason.as_deref().unwrap().contains("replayed natively"));
    assert!(r
        .cbmc_version
        .as_deref()
        .is_some_and(|v| v.split('.').count() == 3));
}

#[test]

fn human_summary_on_stdout() {
    let c = Crate::new("acc-scalar");
    let out = c.run(&["--color", "never", "--timeout", "10"], &[]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(10),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.starts_with("CONTROLLER"), "{text}");
    assert!(
        text.contains("acc_scalar  vhc1") && text.contains("UNSAFE"),
        "{text}"
    );
    assert!(
        text.contains("1 jobs: 0 SAFE, 1 UNSAFE, 0 INCONCLUSIVE (exit 10)"),
        "{text}"
    );
    assert!(!text.contains('\x1b'));
}
