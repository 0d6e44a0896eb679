//! Kani (CBMC for Rust), when `cargo kani` is on PATH: the closed-loop step
//! as a proof harness in the generated driver crate
//! (templates/kani_harness.rs.j2), run and parsed into a verdict.
//!
//! Kani proves the harness over every `f64` state of (loosened) S and every
//! admissible `(a_T, w)`, with Kani's own checks (overflow, bounds, NaN,
//! unwinding assertions) on. A successful run is SAFE. A failed one is not
//! reported as UNSAFE here: Kani's trace is not replayed, so the caller keeps
//! its own verdict (a counterexample of the branch and bound or of the
//! falsification is replayed natively) and otherwise reports INCONCLUSIVE.

use crate::check::cells::odd_box;
use crate::config::model::Model;
use crate::config::vhc::{LeadModel, ObjectClass};
use crate::controller::Params;
use crate::process::{run_limited, Exit, Limits};
use crate::safeset::SafeSet;
use minijinja::{context, Environment};
use portcheck_results::verdict::Verdict;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

/// Name of the harness function.
pub const HARNESS: &str = "portcheck_step";
/// File of the harness in the driver crate (`#[cfg(kani)] mod portcheck_kani;`).
pub const FILE: &str = "src/portcheck_kani.rs";
/// Relative bound on the rounding of a row evaluated in `f64` (see
/// [`crate::check::cells::ROW_REL`]; the next state adds at most `n + 3` products).
const REL: f64 = 1e-12;

/// `cargo kani` runs here.
pub fn available() -> bool {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    Command::new(cargo)
        .args(["kani", "--version"])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

fn bits(x: f64) -> String {
    format!("0x{:016x}", x.to_bits())
}

/// The harness text for one job.
pub fn harness(function: &str, model: &Model, set: &SafeSet, p: &Params, unwind: u32) -> String {
    let v = &model.vhc;
    let n = model.n;
    let (lo, hi) = odd_box(model);
    let zmax: Vec<f64> = lo
        .iter()
        .zip(&hi)
        .map(|(a, b)| a.abs().max(b.abs()))
        .collect();
    let amax = v.a_min.abs().max(v.a_max.abs());
    let atmax = v.a_t_min.abs().max(v.a_t_max.abs());
    let wmax = v.w_min.abs().max(v.w_max.abs());
    let nextmax: Vec<f64> = (0..n)
        .map(|i| {
            (0..n).map(|j| model.a[(i, j)].abs() * zmax[j]).sum::<f64>()
                + model.b[i].abs() * amax
                + model.bf[i].abs() * atmax
                + model.e[i].abs() * wmax
        })
        .collect();
    let rows: Vec<minijinja::Value> = set
        .a
        .iter()
        .zip(&set.b)
        .map(|(r, b)| {
            let mag = |m: &[f64]| b.abs() + r.iter().zip(m).map(|(c, x)| c.abs() * x).sum::<f64>();
            context! {
                coef => r.iter().map(|c| bits(*c)).collect::<Vec<_>>(),
                rhs_loose => bits(b + REL * mag(&zmax)),
                rhs_tight => bits(b - REL * mag(&nextmax)),
            }
        })
        .collect();
    let next: Vec<minijinja::Value> = (0..n)
        .map(|i| {
            context! {
                a => (0..n).map(|j| bits(model.a[(i, j)])).collect::<Vec<_>>(),
                b => bits(model.b[i]),
                bf => bits(model.bf[i]),
                e => bits(model.e[i]),
            }
        })
        .collect();
    let mut state = vec!["v".to_string(), "v_t".into(), "h".into()];
    state.extend((1..=v.k).map(|j| format!("a_{j}")));
    let mut env = Environment::new();
    env.set_undefined_behavior(minijinja::UndefinedBehavior::Strict);
    env.add_template("kani", include_str!("../../templates/kani_harness.rs.j2"))
        .expect("kani template parses");
    env.get_template("kani")
        .and_then(|t| {
            t.render(context! {
                function => function,
                vhc => &v.name,
                class => v.class.to_string(),
                class_variant => match p.class { ObjectClass::Car => "Car", ObjectClass::Pedestrian => "Pedestrian" },
                unwind => unwind,
                state => state,
                odd_lo => lo.iter().map(|x| bits(*x)).collect::<Vec<_>>(),
                odd_hi => hi.iter().map(|x| bits(*x)).collect::<Vec<_>>(),
                rows => rows,
                next => next,
                v_d => bits(p.v_d),
                t_hd => bits(p.t_hd),
                a_min => bits(v.a_min),
                a_max => bits(v.a_max),
                a_t_min => bits(v.a_t_min),
                a_t_max => bits(v.a_t_max),
                speed_limited => v.lead_model == LeadModel::SpeedLimited,
                t_s => bits(v.t_s),
                v_t_min => bits(v.v_t_min),
                v_t_max => bits(v.v_t_max),
                w_min => bits(v.w_min),
                w_max => bits(v.w_max),
            })
        })
        .unwrap_or_else(|e| panic!("kani template: {e:#}"))
}

/// What Kani's output says.
#[derive(Debug, Clone, PartialEq)]
pub enum KaniResult {
    Successful,
    Failed(Vec<String>),
    Unknown(String),
}

/// Parse `cargo kani` output (its summary lines).
pub fn parse(stdout: &str) -> KaniResult {
    if stdout.contains("VERIFICATION:- SUCCESSFUL") && !stdout.contains("VERIFICATION:- FAILED") {
        return KaniResult::Successful;
    }
    if stdout.contains("VERIFICATION:- FAILED") {
        let failed = stdout
            .lines()
            .filter(|l| l.contains("FAILURE") || l.contains("Failed Checks:"))
            .map(|l| l.trim().to_string())
            .collect();
        return KaniResult::Failed(failed);
    }
    let tail: Vec<&str> = stdout.lines().rev().take(5).collect();
    KaniResult::Unknown(tail.into_iter().rev().collect::<Vec<_>>().join(" | "))
}

/// Write the harness into the driver crate at `driver_dir` and run Kani on it.
pub fn run(driver_dir: &Path, harness_text: &str, timeout: Duration) -> Verdict {
    let file = driver_dir.join(FILE);
    if let Err(e) = std::fs::write(&file, harness_text) {
        return Verdict::Inconclusive {
            reason: format!("{}: {e}", file.display()),
        };
    }
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.args(["kani", "--harness", HARNESS])
        .current_dir(driver_dir);
    let finished = match run_limited(cmd, Limits::timeout(timeout)) {
        Ok(f) => f,
        Err(e) => {
            return Verdict::Inconclusive {
                reason: format!("cannot run cargo kani: {e}"),
            }
        }
    };
    if finished.exit == Exit::Timeout {
        return Verdict::Inconclusive {
            reason: format!("Kani timed out after {:.0} s", timeout.as_secs_f64()),
        };
    }
    let text = String::from_utf8_lossy(&finished.stdout);
    match parse(&text) {
        KaniResult::Successful => Verdict::Safe,
        KaniResult::Failed(f) => Verdict::Inconclusive {
            reason: format!(
                "Kani refutes the step ({}) but no counterexample replayed natively",
                f.join("; ")
            ),
        },
        KaniResult::Unknown(t) => Verdict::Inconclusive {
            reason: format!("Kani gave no verdict: {t}"),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    #[test]
    fn harness_is_the_closed_loop_step_with_the_rows_of_s() {
        let vhc = crate::config::vhc::test_vhc(1);
        let model = Model::new(&vhc);
        let (a, b) = model.odd();
        let set = SafeSet {
            schema: crate::safeset::SCHEMA.into(),
            vhc: vhc.name.clone(),
            class: vhc.class,
            lead_model: vhc.lead_model,
            state: vhc.state_names(),
            certificate: crate::safeset::Certificate {
                checked: true,
                margin: 0.0,
                worst_slack: 0.0,
                method: String::new(),
                set_hash: crate::safeset::set_hash(&a, &b),
            },
            a: a.clone(),
            b: b.clone(),
            params: BTreeMap::new(),
            source_hash: vhc.source_hash(),
            stats: crate::safeset::Stats {
                iterations: 0,
                seconds: 0.0,
                inequalities: a.len(),
            },
            semantics: crate::safeset::Semantics::Paper,
        };
        let p = Params {
            v_d: 30.0,
            t_hd: 1.8,
            class: ObjectClass::Car,
            extra: BTreeMap::new(),
        };
        let text = harness("acc_demo::control", &model, &set, &p, 4);
        syn::parse_file(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
        assert!(text.contains("#[kani::proof]") && text.contains("#[kani::unwind(4)]"));
        assert!(text.contains(&format!("fn {HARNESS}()")));
        assert!(text.contains("super::f64_entry(&z, &p)"));
        // One assumption and one assertion per row of S, numbers exact.
        assert_eq!(text.matches("portcheck.row.").count(), a.len());
        assert_eq!(text.matches("kani::assume(x(").count(), a.len());
        assert!(text.contains(&bits(30.0)) && text.contains(&bits(model.vhc.a_min)));
        // k = 1: the buffered command is a state, the lead speed-limited.
        assert!(text.contains("let a_1: f64 = kani::any();"));
        assert!(text.contains("speed-limited"));
        // Loosened assumption, tightened assertion: never the bare rhs.
        for r in &b {
            assert!(!text.contains(&format!("] <= x({})", bits(*r))), "{r}");
        }
    }

    #[test]
    fn parses_kani_summaries() {
        assert_eq!(
            parse("Checking harness portcheck_step...\nVERIFICATION:- SUCCESSFUL\n"),
            KaniResult::Successful
        );
        assert!(matches!(
            parse("Check 3: portcheck.row.2 - Status: FAILURE\nVERIFICATION:- FAILED\n"),
            KaniResult::Failed(f) if f.len() == 1
        ));
        assert!(matches!(parse("error: no harness"), KaniResult::Unknown(_)));
    }
}
