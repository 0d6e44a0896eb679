//! CBMC's `--json-ui` output as per-property results with traces (pure:
//! no process here).

use crate::process::Exit;
use serde::Deserialize;

/// How the CBMC process ended.
#[derive(Debug, Clone, PartialEq)]
pub enum RunStatus {
    /// Exited with this code and its JSON parsed.
    Exited {
        code: i32,
        cprover_status: Option<String>,
    },
    Timeout,
    /// Killed because [`super::RunOptions::cancel`] was set: no answer.
    Cancelled,
    OutOfMemory,
    /// Killed by a signal, could not be started, or exited without results.
    Crashed(String),
    /// The JSON on stdout did not parse.
    Garbled(String),
}

#[derive(Debug, Clone, PartialEq)]
pub enum PropertyStatus {
    Success,
    Failure,
    /// `UNKNOWN`, `ERROR`, `NOT CHECKED`, ...
    Other(String),
}

/// One assignment of a counterexample trace.
#[derive(Debug, Clone, PartialEq)]
pub struct Assignment {
    pub lhs: String,
    pub function: Option<String>,
    /// Exact value when it is a float or double (read from `binary`).
    pub float: Option<f64>,
    /// Exact value when it is an integer.
    pub int: Option<i128>,
}

/// Description prefix of every assertion that portcheck's generated
/// harnesses make (`portcheck.row.3: ...`, `portcheck.finite`).
pub const HARNESS_PREFIX: &str = "portcheck.";

/// What a property checks, read from its id and description when CBMC's
/// output is parsed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PropertyKind {
    /// An assertion of portcheck's harness: the claim under proof.
    Harness,
    /// An unwinding assertion (`--unwinding-assertions`): a loop bound was
    /// too small, not a bug that was proved.
    Unwinding,
    /// A check CBMC instruments in the code under proof (bounds, pointer,
    /// overflow, NaN, conversion, ...): a run-time error of the controller.
    RunTime,
}

impl PropertyKind {
    /// The kind of the property `id` with `description`.
    pub fn of(id: &str, description: &str) -> PropertyKind {
        if id.contains(".unwind.") || description.starts_with("unwinding assertion") {
            PropertyKind::Unwinding
        } else if description.starts_with(HARNESS_PREFIX) {
            PropertyKind::Harness
        } else {
            PropertyKind::RunTime
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Property {
    pub id: String,
    pub description: String,
    pub kind: PropertyKind,
    pub status: PropertyStatus,
    pub trace: Vec<Assignment>,
}

impl Property {
    /// The last value assigned to `lhs` in function `function` (exact double).
    pub fn last_double(&self, function: &str, lhs: &str) -> Option<f64> {
        self.trace
            .iter()
            .rev()
            .find(|a| a.lhs == lhs && a.function.as_deref() == Some(function) && a.float.is_some())
            .and_then(|a| a.float)
    }
}

#[derive(Debug, Clone)]
pub struct RunOutcome {
    pub status: RunStatus,
    pub properties: Vec<Property>,
    pub seconds: f64,
    /// Error and warning messages CBMC printed (for reasons).
    pub messages: Vec<String>,
    /// CBMC's peak resident memory in kB, sampled (0: not measured).
    pub peak_rss_kb: u64,
}

impl RunOutcome {
    /// Every property proved: the only outcome that can contribute to SAFE.
    pub fn proved(&self) -> bool {
        matches!(&self.status, RunStatus::Exited { code: 0, cprover_status: Some(s) } if s == "success")
            && !self.properties.is_empty()
            && self
                .properties
                .iter()
                .all(|p| p.status == PropertyStatus::Success)
    }

    /// The refuted properties, when CBMC completed with a refutation.
    pub fn failures(&self) -> Vec<&Property> {
        match &self.status {
            RunStatus::Exited { code: 10, .. } => self
                .properties
                .iter()
                .filter(|p| p.status == PropertyStatus::Failure)
                .collect(),
            _ => vec![],
        }
    }

    /// Why this run neither proved nor refuted (None if it did one of them).
    pub fn problem(&self) -> Option<String> {
        if self.proved() || !self.failures().is_empty() {
            return None;
        }
        let msg = self
            .messages
            .iter()
            .rev()
            .take(3)
            .cloned()
            .collect::<Vec<_>>()
            .join(" | ");
        let with = |s: String| {
            if msg.is_empty() {
                s
            } else {
                format!("{s}: {msg}")
            }
        };
        Some(match &self.status {
            RunStatus::Timeout => format!(
                "CBMC timed out after {:.1} s; give it longer: raise `--timeout` (or `timeout-s` in the portcheck table)",
                self.seconds
            ),
            RunStatus::Cancelled => "CBMC was stopped (the job was already decided)".into(),
            RunStatus::OutOfMemory => "CBMC ran out of memory".into(),
            RunStatus::Crashed(m) => with(format!("CBMC crashed ({m})")),
            RunStatus::Garbled(m) => format!("CBMC output did not parse ({m})"),
            RunStatus::Exited {
                code,
                cprover_status,
            } => {
                if self.properties.is_empty() {
                    with(format!(
                        "CBMC exited with code {code} and reported no properties"
                    ))
                } else if let Some(p) = self.properties.iter().find(|p| {
                    !matches!(p.status, PropertyStatus::Success | PropertyStatus::Failure)
                }) {
                    format!(
                        "CBMC could not decide property {} ({})",
                        p.id, p.description
                    )
                } else {
                    with(format!(
                        "CBMC exited with code {code}, status {}",
                        cprover_status.as_deref().unwrap_or("none")
                    ))
                }
            }
        })
    }
}

#[derive(Deserialize)]
struct RawProperty {
    property: String,
    #[serde(default)]
    description: String,
    status: String,
    #[serde(default)]
    trace: Vec<serde_json::Value>,
}

fn parse_assignment(step: &serde_json::Value) -> Option<Assignment> {
    if step.get("stepType")?.as_str()? != "assignment" {
        return None;
    }
    let lhs = step.get("lhs")?.as_str()?.to_string();
    let function = step
        .get("sourceLocation")
        .and_then(|l| l.get("function"))
        .and_then(|f| f.as_str())
        .map(String::from);
    let value = step.get("value")?;
    let name = value.get("name").and_then(|n| n.as_str()).unwrap_or("");
    let binary = value.get("binary").and_then(|b| b.as_str());
    let (mut float, mut int) = (None, None);
    if let Some(bits) = binary {
        match (name, bits.len()) {
            ("float", 64) => float = u64::from_str_radix(bits, 2).ok().map(f64::from_bits),
            ("float", 32) => {
                float = u32::from_str_radix(bits, 2)
                    .ok()
                    .map(|b| f32::from_bits(b) as f64)
            }
            ("integer", _) => {
                int = value
                    .get("data")
                    .and_then(|d| d.as_str())
                    .and_then(|d| d.parse().ok())
            }
            _ => {}
        }
    }
    Some(Assignment {
        lhs,
        function,
        float,
        int,
    })
}

/// The [`RunOutcome`] of a CBMC process that ended with exit `code` (or was
/// killed by `signal` when `code` is `None`) and printed `stdout`/`stderr`:
/// the output parser on its own, for the fuzz tests (tests/integration/bad_input.rs).
pub fn parse_run(code: Option<i32>, signal: i32, stdout: &[u8], stderr: &[u8]) -> RunOutcome {
    let kind = code.map_or(Exit::Signal(signal), Exit::Code);
    interpret(kind, stdout, stderr, 0.0)
}

/// Turn CBMC's exit and output into a [`RunOutcome`] (pure; unit-tested).
pub(super) fn interpret(kind: Exit, stdout: &[u8], stderr: &[u8], seconds: f64) -> RunOutcome {
    let text = String::from_utf8_lossy(stdout);
    let errtext = String::from_utf8_lossy(stderr);
    let oom_text = |t: &str| {
        t.contains("bad_alloc") || t.contains("Out of memory") || t.contains("out of memory")
    };
    let mut messages: Vec<String> = errtext
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(String::from)
        .collect();
    let done = |status, properties, messages| RunOutcome {
        status,
        properties,
        seconds,
        messages,
        peak_rss_kb: 0,
    };
    if kind == Exit::Timeout {
        return done(RunStatus::Timeout, vec![], messages);
    }
    if kind == Exit::Cancelled {
        return done(RunStatus::Cancelled, vec![], messages);
    }
    let parsed: Result<Vec<serde_json::Value>, _> = serde_json::from_str(&text);
    let items = match parsed {
        Ok(items) => items,
        Err(e) => {
            let status = if oom_text(&text) || oom_text(&errtext) {
                RunStatus::OutOfMemory
            } else if let Exit::Signal(s) = kind {
                RunStatus::Crashed(format!("killed by signal {s}"))
            } else {
                RunStatus::Garbled(format!("{e}; {kind}"))
            };
            return done(status, vec![], messages);
        }
    };
    let mut properties = Vec::new();
    let mut cprover_status = None;
    for item in &items {
        if let Some(t) = item.get("messageText").and_then(|t| t.as_str()) {
            let ty = item
                .get("messageType")
                .and_then(|t| t.as_str())
                .unwrap_or("");
            if ty == "ERROR" || ty == "WARNING" {
                messages.push(t.to_string());
            }
        }
        if let Some(s) = item.get("cProverStatus").and_then(|s| s.as_str()) {
            cprover_status = Some(s.to_string());
        }
        if let Some(res) = item.get("result") {
            let raw: Vec<RawProperty> = match serde_json::from_value(res.clone()) {
                Ok(r) => r,
                Err(e) => {
                    return done(
                        RunStatus::Garbled(format!("result list: {e}")),
                        vec![],
                        messages,
                    )
                }
            };
            for p in raw {
                let status = match p.status.as_str() {
                    "SUCCESS" => PropertyStatus::Success,
                    "FAILURE" => PropertyStatus::Failure,
                    o => PropertyStatus::Other(o.to_string()),
                };
                let trace = p.trace.iter().filter_map(parse_assignment).collect();
                properties.push(Property {
                    kind: PropertyKind::of(&p.property, &p.description),
                    id: p.property,
                    description: p.description,
                    status,
                    trace,
                });
            }
        }
    }
    let status = match kind {
        Exit::Code(code) => {
            if code != 0 && code != 10 && messages.iter().any(|m| oom_text(m)) {
                RunStatus::OutOfMemory
            } else {
                RunStatus::Exited {
                    code,
                    cprover_status,
                }
            }
        }
        Exit::Signal(s) => {
            if oom_text(&errtext) {
                RunStatus::OutOfMemory
            } else {
                RunStatus::Crashed(format!("killed by signal {s}"))
            }
        }
        Exit::Timeout | Exit::Cancelled => unreachable!(),
    };
    done(status, properties, messages)
}

#[cfg(test)]
mod tests {
    use super::*;

    const OK: &str = r#"[{"program":"CBMC 6.6.0"},
      {"result":[{"property":"h.assertion.1","description":"portcheck.upper","status":"SUCCESS"}]},
      {"cProverStatus":"success"}]"#;

    #[test]
    fn only_a_clean_run_is_proved() {
        let ok = interpret(Exit::Code(0), OK.as_bytes(), b"", 0.1);
        assert!(ok.proved() && ok.problem().is_none());
        // Same JSON, wrong exit code / signal / timeout / truncated / empty.
        assert!(!interpret(Exit::Code(6), OK.as_bytes(), b"", 0.1).proved());
        assert!(!interpret(Exit::Signal(9), OK.as_bytes(), b"", 0.1).proved());
        let t = interpret(Exit::Timeout, OK.as_bytes(), b"", 0.1);
        assert!(!t.proved() && t.problem().unwrap().contains("timed out"));
        let g = interpret(Exit::Code(0), &OK.as_bytes()[..OK.len() - 5], b"", 0.1);
        assert!(matches!(g.status, RunStatus::Garbled(_)) && !g.proved());
        let none = interpret(Exit::Code(0), br#"[{"cProverStatus":"success"}]"#, b"", 0.1);
        assert!(!none.proved() && none.problem().unwrap().contains("no properties"));
        let oom = interpret(
            Exit::Code(6),
            b"",
            b"terminate called after throwing std::bad_alloc",
            0.1,
        );
        assert_eq!(oom.status, RunStatus::OutOfMemory);
        let unk = OK.replace("\"SUCCESS\"", "\"UNKNOWN\"");
        assert!(!interpret(Exit::Code(0), unk.as_bytes(), b"", 0.1).proved());
    }

    #[test]
    fn traces_read_exact_doubles() {
        let json = r#"[{"result":[{"property":"p.1","description":"d","status":"FAILURE","trace":[
          {"stepType":"assignment","lhs":"pc_z0","sourceLocation":{"function":"portcheck_harness"},
           "value":{"name":"float","width":64,"data":"0.1","binary":"0011111110111001100110011001100110011001100110011001100110011010"}}]}]},
          {"cProverStatus":"failure"}]"#;
        let r = interpret(Exit::Code(10), json.as_bytes(), b"", 0.1);
        let f = r.failures();
        assert_eq!(f.len(), 1);
        assert_eq!(f[0].last_double("portcheck_harness", "pc_z0"), Some(0.1));
        assert!(r.problem().is_none() && !r.proved());
    }

    #[test]
    fn properties_are_classified_when_parsed() {
        use PropertyKind::*;
        assert_eq!(
            PropertyKind::of("h.assertion.1", "portcheck.row.3: next state"),
            Harness
        );
        assert_eq!(
            PropertyKind::of("f.unwind.0", "unwinding assertion loop 0"),
            Unwinding
        );
        assert_eq!(
            PropertyKind::of("ctl.overflow.1", "arithmetic overflow on signed +"),
            RunTime
        );
        let r = interpret(Exit::Code(0), OK.as_bytes(), b"", 0.1);
        assert_eq!(r.properties[0].kind, Harness);
    }
}
