//! Results of a run: the versioned JSON document (`portcheck.results/1`,
//! docs/results-schema.md). The run writes it, the reports render it.

use crate::config::vhc::ObjectClass;
pub use crate::controller::location::Location;
use crate::controller::Params;
use portcheck_results::consequence::Consequence;
/// One line on a counterexample (what it violates, where, replayed or not).
pub use portcheck_results::render::counterexample as describe;
use portcheck_results::verdict::{self, Counterexample, Verdict};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

pub const SCHEMA: &str = "portcheck.results/1";

/// One job: (controller, VHC, class, parameter combination).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Record {
    /// Controller name (the package name as a C identifier).
    pub controller: String,
    pub package: String,
    /// C entry point.
    pub entry: String,
    pub vhc: String,
    pub vhc_file: PathBuf,
    pub safe_set: PathBuf,
    pub class: ObjectClass,
    pub params: Params,
    /// `SAFE`, `UNSAFE` or `INCONCLUSIVE`.
    pub verdict: String,
    /// Why it is not SAFE (INCONCLUSIVE reason, or what the counterexample violates); null when SAFE.
    pub reason: Option<String>,
    pub counterexample: Option<Counterexample>,
    pub seconds: f64,
    pub cbmc_runs: usize,
    pub cells: usize,
    pub notes: Vec<String>,
    /// `major.minor.patch` of the CBMC that produced the verdict.
    pub cbmc_version: String,
    /// The verdict came from the cache (`target/portcheck/cache`), not from a check in this run.
    #[serde(default)]
    pub cached: bool,
    /// Where the entry point is defined (for SARIF); null if not found.
    #[serde(default)]
    pub entry_location: Option<Location>,
    /// Position of the job in the planned list before sharding (merge restores this order).
    #[serde(default)]
    pub plan_index: usize,
    /// What an UNSAFE leads to (DESIGN.md section 4.1); null otherwise.
    #[serde(default)]
    pub consequence: Option<Consequence>,
}

/// Stable identity of a job: controller, VHC, class and the parameter
/// values ([`Params::id`]).
pub fn job_id(controller: &str, vhc: &str, class: ObjectClass, params: &Params) -> String {
    format!("{controller}/{vhc}/{class}/{}", params.id())
}

impl Record {
    pub fn id(&self) -> String {
        job_id(&self.controller, &self.vhc, self.class, &self.params)
    }

    /// Fill the verdict fields from an engine verdict.
    pub fn set_verdict(&mut self, v: &Verdict) {
        self.verdict = v.label().to_string();
        (self.reason, self.counterexample) = match v {
            Verdict::Safe => (None, None),
            Verdict::Inconclusive { reason } => (Some(reason.clone()), None),
            Verdict::Unsafe { counterexample } => (
                Some(describe(counterexample)),
                Some((**counterexample).clone()),
            ),
        };
    }

    /// The verdict with the consequence of an UNSAFE first:
    /// `UNSAFE (hazard: collision margin at 7.2 s)`, `UNSAFE (set exit)`.
    pub fn verdict_label(&self) -> String {
        match &self.consequence {
            Some(c) if self.verdict == "UNSAFE" => format!("UNSAFE ({})", c.label()),
            _ => self.verdict.clone(),
        }
    }

    /// The verdict back from the record (for exit codes over merged results).
    pub fn to_verdict(&self) -> Verdict {
        match (self.verdict.as_str(), &self.counterexample) {
            ("SAFE", _) => Verdict::Safe,
            ("UNSAFE", Some(c)) => Verdict::Unsafe {
                counterexample: Box::new(c.clone()),
            },
            _ => Verdict::Inconclusive {
                reason: self.reason.clone().unwrap_or_default(),
            },
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tool {
    pub name: String,
    pub version: String,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub jobs: usize,
    pub safe: usize,
    #[serde(rename = "unsafe")]
    pub unsafe_: usize,
    pub inconclusive: usize,
}

/// The whole JSON document.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Results {
    pub schema: String,
    pub tool: Tool,
    pub cbmc_version: Option<String>,
    /// Exit status of the run (DESIGN.md section 4).
    pub exit_code: i32,
    pub summary: Summary,
    /// Set when the run checked one shard of the planned jobs (`--shard I/N`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<ShardInfo>,
    pub jobs: Vec<Record>,
}

/// Which share of the planned jobs a sharded run checked.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardInfo {
    /// 1-based shard index.
    pub index: usize,
    pub count: usize,
    /// Jobs planned before sharding (the same for every shard of one run).
    pub planned: usize,
    /// `sha256:` of the planned job ids ([`crate::run::shard::plan_digest`]): the
    /// merged jobs must be exactly these. Absent in files of older versions.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plan: Option<String>,
}

impl Results {
    pub fn new(jobs: Vec<Record>, cbmc_version: Option<String>) -> Results {
        let verdicts: Vec<Verdict> = jobs.iter().map(Record::to_verdict).collect();
        let count = |l: &str| jobs.iter().filter(|r| r.verdict == l).count();
        Results {
            schema: SCHEMA.to_string(),
            tool: Tool {
                name: "cargo-portcheck".into(),
                version: env!("CARGO_PKG_VERSION").into(),
            },
            cbmc_version,
            exit_code: verdict::exit_code(&verdicts),
            summary: Summary {
                jobs: jobs.len(),
                safe: count("SAFE"),
                unsafe_: count("UNSAFE"),
                inconclusive: count("INCONCLUSIVE"),
            },
            shard: None,
            jobs,
        }
    }

    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).expect("results serialise");
        s.push('\n');
        s
    }

    pub fn from_json(text: &str) -> Result<Results, String> {
        let r: Results =
            serde_json::from_str(text).map_err(|e| format!("line {}: {e}", e.line()))?;
        if r.schema != SCHEMA {
            return Err(format!("schema is {:?}, expected {SCHEMA:?}", r.schema));
        }
        Ok(r)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use portcheck_results::verdict::Violated;
    use std::collections::BTreeMap;

    pub(crate) fn cex() -> Counterexample {
        Counterexample {
            state: vec![10.0, 5.0, 20.0, 0.0],
            a_t: -1.0,
            w: 0.05,
            command: 2.0,
            violated: Violated::containment(
                7,
                0.25,
                portcheck_results::label::RowMeaning {
                    label: portcheck_results::label::Label::BrakingDistance,
                    per_unit: 0.0125,
                },
            ),
            replayed: true,
        }
    }

    pub(crate) fn record(v: &Verdict) -> Record {
        let mut r = Record {
            controller: "acc".into(),
            package: "acc".into(),
            entry: "acc_step".into(),
            vhc: "vhc1".into(),
            vhc_file: "vhc/vhc1.toml".into(),
            safe_set: "vhc/vhc1.car.safeset.json".into(),
            class: ObjectClass::Car,
            params: Params {
                v_d: 36.0,
                t_hd: 1.8,
                class: ObjectClass::Car,
                extra: BTreeMap::new(),
            },
            verdict: String::new(),
            reason: None,
            counterexample: None,
            seconds: 1.25,
            cbmc_runs: 3,
            cells: 2,
            notes: vec![],
            cbmc_version: "6.6.0".into(),
            cached: false,
            entry_location: None,
            plan_index: 0,
            consequence: None,
        };
        r.set_verdict(v);
        r
    }
}
