//! SARIF 2.1.0 of a run (GitHub code scanning and other SARIF viewers).
//!
//! One result per job that is not SAFE. `ruleId` is the verdict kind:
//! `portcheck/unsafe/containment`, `portcheck/unsafe/non-finite-command`,
//! `portcheck/unsafe/runtime-error` (all level `error`) and
//! `portcheck/inconclusive` (level `error` as well: nothing was proved, and
//! the run exits 20). The message names the VHC, class, parameters and the
//! violated constraint; the location is the controller entry point's
//! definition in its C source ([`crate::controller::location`]) or, for a
//! Rust entry point, its `fn` in the crate ([`crate::rust::allow::entry_location`]),
//! relative to the `%SRCROOT%` base (the directory the report is rendered
//! in) when it lies below it. Each rule has a `help` (what to do) and the
//! driver an `informationUri` ([`information_uri`]).

use crate::report::junit::violated;
use crate::results::{describe, Record, Results};
use portcheck_results::verdict::Violated;
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};
use std::path::Path;

pub const VERSION: &str = "2.1.0";
pub const SCHEMA_URI: &str = "https://json.schemastore.org/sarif-2.1.0.json";

#[derive(Debug, Serialize, Deserialize)]
pub struct Log {
    #[serde(rename = "$schema")]
    pub schema: String,
    pub version: String,
    pub runs: Vec<Run>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(rename_all = "camelCase")]
pub struct Run {
    pub tool: Tool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub original_uri_base_ids: Option<Value>,
    pub results: Vec<SarifResult>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub invocations: Option<Vec<Value>>,
}

#[derive(Debug, Serialize, Deserialize)]
pub struct Tool {
    pub driver: Driver,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(rename_all = "camelCase")]
pub struct Driver {
    pub name: String,
    pub version: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub information_uri: Option<String>,
    pub rules: Vec<Rule>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(rename_all = "camelCase")]
pub struct Rule {
    pub id: String,
    pub name: String,
    pub short_description: Text,
    pub full_description: Text,
    /// What to do about a result of this rule (GitHub code scanning shows it).
    pub help: Help,
    pub default_configuration: Value,
}

#[derive(Debug, Serialize, Deserialize)]
pub struct Text {
    pub text: String,
}

#[derive(Debug, Serialize, Deserialize)]
pub struct Help {
    pub text: String,
    pub markdown: String,
}

/// Where a person learns about the tool: the package's `repository` (else
/// `homepage`) of Cargo.toml. `None` (the field left out: SARIF makes it
/// optional) when the package declares neither: an installed binary has no
/// page of its own to point at (its documentation is `cargo portcheck docs`),
/// and a made-up address would be a page that does not exist.
pub fn information_uri() -> Option<String> {
    [
        option_env!("CARGO_PKG_REPOSITORY"),
        option_env!("CARGO_PKG_HOMEPAGE"),
    ]
    .into_iter()
    .flatten()
    .find(|u| !u.is_empty())
    .map(str::to_string)
}

/// The help of every rule: how to see the counterexample and what to change.
const EXPLAIN: &str =
    "Run `cargo portcheck explain JOB` (JOB is the result's `portcheckJob/v1` fingerprint) to see \
     the counterexample replayed natively and its closed-loop consequence.";

/// The help of each rule of [`RULES`], in its order.
const HELP: [&str; 4] = [
    "Change the controller so that its saturated command keeps the next state in the VHC's safe set for \
     every admissible lead acceleration and disturbance at the reported state (for example brake earlier or \
     harder at that gap and speed), or, if the set is too small for the controller, compute a larger one \
     with `cargo portcheck rcis`. Generated runtime filters: `cargo portcheck supervisor`.",
    "Make the command finite at the reported state: guard every division and `sqrt`/`log` argument, and \
     return a finite fallback command.",
    "Fix the run-time error at the reported state (the message names the property: array bounds, overflow, \
     division by zero or an unbounded loop); the native replay with sanitizers shows where it happens.",
    "The reason names the cause and its fix: a timeout needs a larger `--timeout` (or `timeout-s` in \
     [package.metadata.portcheck]); an undecided cell, internal state or an unmodelled function needs the \
     change the reason names. The job is not SAFE until it is proved.",
];

#[derive(Debug, Serialize, Deserialize)]
#[serde(rename_all = "camelCase")]
pub struct SarifResult {
    pub rule_id: String,
    pub rule_index: usize,
    pub level: String,
    pub message: Text,
    pub locations: Vec<Value>,
    pub partial_fingerprints: Value,
    pub properties: Value,
}

const RULES: [(&str, &str, &str, &str); 4] = [
    (
        "portcheck/unsafe/containment",
        "ClosedLoopLeavesSafeSet",
        "The controller's command lets the next state leave the safe set",
        "For some state of the VHC's safe set and some admissible lead acceleration and disturbance, the \
         saturated command drives the closed loop out of the safe set. The counterexample \
         was replayed natively.",
    ),
    (
        "portcheck/unsafe/non-finite-command",
        "NonFiniteCommand",
        "The controller returns NaN or an infinite command",
        "For some state of the safe set the controller's command is NaN or infinite.",
    ),
    (
        "portcheck/unsafe/runtime-error",
        "RuntimeError",
        "The controller code has a run-time error",
        "For some state of the safe set the controller code has a run-time error (out-of-bounds access, overflow, \
         division by zero, unbounded loop) found by CBMC.",
    ),
    (
        "portcheck/inconclusive",
        "NotProved",
        "Safe portability is not proved",
        "The check ended without a proof or a counterexample (timeout, out of memory, solver failure, incomplete \
         unwinding). The job is not SAFE.",
    ),
];

fn rule_index(r: &Record) -> usize {
    match (
        r.verdict.as_str(),
        r.counterexample.as_ref().map(|c| &c.violated),
    ) {
        ("UNSAFE", Some(Violated::Containment { .. })) => 0,
        ("UNSAFE", Some(Violated::NonFiniteCommand)) => 1,
        ("UNSAFE", _) => 2,
        _ => 3,
    }
}

/// `file` as a URI: relative to `root` (with base `%SRCROOT%`) when below it, else absolute.
fn artifact(file: &Path, root: &Path) -> Value {
    match file.strip_prefix(root) {
        Ok(rel) => json!({
            "uri": rel.components().map(|c| c.as_os_str().to_string_lossy()).collect::<Vec<_>>().join("/"),
            "uriBaseId": "%SRCROOT%"
        }),
        Err(_) => json!({ "uri": format!("file://{}", file.display()) }),
    }
}

/// The SARIF log of `results`; paths below `root` become `%SRCROOT%`-relative.
pub fn render(results: &Results, root: &Path) -> String {
    let rules = RULES
        .iter()
        .zip(HELP)
        .map(|((id, name, short, full), help)| Rule {
            help: Help {
                text: format!("{help} {EXPLAIN}"),
                markdown: format!("{help}\n\n{EXPLAIN}"),
            },
            id: id.to_string(),
            name: name.to_string(),
            short_description: Text {
                text: short.to_string(),
            },
            full_description: Text {
                text: full.to_string(),
            },
            default_configuration: json!({ "level": "error" }),
        })
        .collect();
    let out: Vec<SarifResult> = results
        .jobs
        .iter()
        .filter(|r| r.verdict != "SAFE")
        .map(|r| {
            let i = rule_index(r);
            let what = match &r.counterexample {
                Some(c) if r.verdict == "UNSAFE" => match &r.consequence {
                    Some(q) => format!(
                        "{}: {}. {}. {}",
                        r.verdict_label(),
                        q.describe(),
                        violated(r),
                        describe(c)
                    ),
                    None => format!("UNSAFE: {}. {}", violated(r), describe(c)),
                },
                _ => format!(
                    "INCONCLUSIVE: {}",
                    r.reason.as_deref().unwrap_or("no reason given")
                ),
            };
            let message = format!(
                "{} on {} ({}, {}): {what}",
                r.controller,
                r.vhc,
                r.class,
                r.params.label()
            );
            let logical = json!([{ "name": r.entry, "kind": "function" }]);
            let location = match &r.entry_location {
                Some(l) => json!({
                    "physicalLocation": {
                        "artifactLocation": artifact(&l.file, root),
                        "region": { "startLine": l.line, "startColumn": l.column }
                    },
                    "logicalLocations": logical
                }),
                None => json!({ "logicalLocations": logical }),
            };
            SarifResult {
                rule_id: RULES[i].0.to_string(),
                rule_index: i,
                level: "error".into(),
                message: Text { text: message },
                locations: vec![location],
                partial_fingerprints: json!({ "portcheckJob/v1": r.id() }),
                properties: json!({
                    "controller": r.controller,
                    "vhc": r.vhc,
                    "class": r.class,
                    "params": r.params,
                    "verdict": r.verdict,
                    "reason": r.reason,
                    "counterexample": r.counterexample,
                    "consequence": r.consequence.as_ref().map(|c| {
                        // Without its trajectory: the results JSON has it.
                        let mut v = json!(c.kind);
                        v["label"] = json!(c.label());
                        v["horizon_s"] = json!(c.horizon_s);
                        v
                    }),
                    "safeSet": r.safe_set,
                    "cached": r.cached,
                }),
            }
        })
        .collect();
    let root_uri = format!(
        "file://{}/",
        root.display().to_string().trim_end_matches('/')
    );
    let log = Log {
        schema: SCHEMA_URI.into(),
        version: VERSION.into(),
        runs: vec![Run {
            tool: Tool {
                driver: Driver {
                    name: "cargo-portcheck".into(),
                    version: results.tool.version.clone(),
                    information_uri: information_uri(),
                    rules,
                },
            },
            original_uri_base_ids: Some(json!({ "%SRCROOT%": { "uri": root_uri } })),
            results: out,
            invocations: Some(vec![json!({
                "executionSuccessful": true,
                "exitCode": results.exit_code,
            })]),
        }],
    };
    let mut s = serde_json::to_string_pretty(&log).expect("SARIF serialises");
    s.push('\n');
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::results::tests::{cex, record};
    use portcheck_results::verdict::Verdict;

    #[test]
    fn one_result_per_non_safe_job_with_rule_and_location() {
        let mut u = record(&Verdict::Unsafe {
            counterexample: Box::new(cex()),
        });
        u.entry_location = Some(crate::controller::location::Location {
            file: "/ws/ctrl/c/acc.c".into(),
            line: 4,
            column: 8,
        });
        let jobs = vec![
            record(&Verdict::Safe),
            u,
            record(&Verdict::Inconclusive {
                reason: "CBMC timeout after 60 s".into(),
            }),
        ];
        let text = render(&Results::new(jobs, Some("6.6.0".into())), Path::new("/ws"));
        let v: Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["version"], "2.1.0");
        let res = v["runs"][0]["results"].as_array().unwrap();
        assert_eq!(res.len(), 2);
        assert_eq!(res[0]["ruleId"], "portcheck/unsafe/containment");
        assert_eq!(res[0]["level"], "error");
        assert!(res[0]["message"]["text"]
            .as_str()
            .unwrap()
            .contains("braking distance to the lead exceeds the gap by 20.000 m after one step (safe-set row 7)"));
        let pl = &res[0]["locations"][0]["physicalLocation"];
        assert_eq!(pl["artifactLocation"]["uri"], "ctrl/c/acc.c");
        assert_eq!(pl["artifactLocation"]["uriBaseId"], "%SRCROOT%");
        assert_eq!(pl["region"]["startLine"], 4);
        assert_eq!(res[1]["ruleId"], "portcheck/inconclusive");
        assert!(res[1]["message"]["text"]
            .as_str()
            .unwrap()
            .contains("timeout"));
        let rules = v["runs"][0]["tool"]["driver"]["rules"].as_array().unwrap();
        for r in res {
            let i = r["ruleIndex"].as_u64().unwrap() as usize;
            assert_eq!(rules[i]["id"], r["ruleId"]);
        }
        // GitHub code scanning: the tool's page (when the package declares
        // one) and a help per rule.
        let driver = &v["runs"][0]["tool"]["driver"];
        assert_eq!(
            driver["informationUri"].as_str().map(str::to_string),
            information_uri()
        );
        if information_uri().is_none() {
            assert!(driver.get("informationUri").is_none(), "{driver}");
        }
        for r in rules {
            for k in ["text", "markdown"] {
                let h = r["help"][k].as_str().unwrap();
                assert!(h.contains("cargo portcheck explain"), "{}: {h}", r["id"]);
            }
        }
        assert!(rules[3]["help"]["text"]
            .as_str()
            .unwrap()
            .contains("--timeout"));
        assert_eq!(v["runs"][0]["invocations"][0]["exitCode"], 10);
        // And back through the typed model.
        let log: Log = serde_json::from_str(&text).unwrap();
        assert_eq!(log.runs[0].results.len(), 2);
    }
}
