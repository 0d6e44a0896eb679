//! The human summary table of a run (the default output of `cargo portcheck`).

use crate::results::Results;

impl Results {
    /// The human summary table (and, below it, one paragraph per non-SAFE job).
    pub fn to_human(&self, color: bool) -> String {
        let paint = |label: &str| -> String {
            let code = match label.split(' ').next().unwrap_or("") {
                "SAFE" => "32",
                "UNSAFE" => "31;1",
                _ => "33",
            };
            if color {
                format!("\x1b[{code}m{label}\x1b[0m")
            } else {
                label.to_string()
            }
        };
        let head = [
            "CONTROLLER",
            "VHC",
            "CLASS",
            "PARAMETERS",
            "VERDICT",
            "TIME",
        ];
        let rows: Vec<[String; 6]> = self
            .jobs
            .iter()
            .map(|r| {
                [
                    r.controller.clone(),
                    r.vhc.clone(),
                    r.class.to_string(),
                    r.params.label(),
                    r.verdict_label(),
                    // A verdict answered from the cache says so: no check ran now.
                    match r.cached {
                        true => format!("{:.1} s, cached", r.seconds),
                        false => format!("{:.1} s", r.seconds),
                    },
                ]
            })
            .collect();
        let mut w = head.map(str::len);
        for row in &rows {
            for (i, c) in row.iter().enumerate() {
                w[i] = w[i].max(c.chars().count());
            }
        }
        let mut out = String::new();
        let line = |cells: [&str; 6], verdict: Option<&str>| -> String {
            let mut s = String::new();
            for (i, c) in cells.iter().enumerate() {
                let pad = w[i] - c.chars().count();
                let text = if i == 4 {
                    verdict.map(paint).unwrap_or_else(|| c.to_string())
                } else {
                    c.to_string()
                };
                if i == 5 {
                    s.push_str(&" ".repeat(pad));
                    s.push_str(&text);
                } else {
                    s.push_str(&text);
                    s.push_str(&" ".repeat(pad + 2));
                }
            }
            s.trim_end().to_string() + "\n"
        };
        out.push_str(&line(head, None));
        for row in &rows {
            let cells = [&*row[0], &*row[1], &*row[2], &*row[3], &*row[4], &*row[5]];
            out.push_str(&line(cells, Some(&row[4])));
        }
        for r in self.jobs.iter().filter(|r| r.verdict != "SAFE") {
            out.push_str(&format!(
                "\n{} {} {} {} [{}]: {}\n",
                paint(&r.verdict_label()),
                r.controller,
                r.vhc,
                r.class,
                r.params.label(),
                match &r.consequence {
                    Some(c) => c.describe(),
                    None => r.reason.clone().unwrap_or_else(|| "no reason given".into()),
                }
            ));
            if let (Some(_), Some(reason)) = (&r.consequence, &r.reason) {
                out.push_str(&format!("  counterexample: {reason}\n"));
            }
            if r.counterexample.is_some() {
                out.push_str(&format!("  cargo portcheck explain {}\n", r.id()));
            }
        }
        let s = &self.summary;
        out.push_str(&format!(
            "\n{} jobs: {} SAFE, {} UNSAFE, {} INCONCLUSIVE (exit {})\n",
            s.jobs, s.safe, s.unsafe_, s.inconclusive, self.exit_code
        ));
        out
    }
}

#[cfg(test)]
mod tests {
    use crate::results::tests::{cex, record};
    use crate::results::{Results, SCHEMA};
    use portcheck_results::verdict::Verdict;

    #[test]
    fn json_round_trips_and_exit_code_follows_verdicts() {
        let jobs = vec![
            record(&Verdict::Safe),
            record(&Verdict::Inconclusive {
                reason: "timeout".into(),
            }),
            record(&Verdict::Unsafe {
                counterexample: Box::new(cex()),
            }),
        ];
        let r = Results::new(jobs, Some("6.6.0".into()));
        assert_eq!(r.exit_code, 10);
        assert_eq!(r.summary.unsafe_, 1);
        let back = Results::from_json(&r.to_json()).unwrap();
        assert_eq!(back, r);
        let v: serde_json::Value = serde_json::from_str(&r.to_json()).unwrap();
        assert_eq!(v["schema"], SCHEMA);
        assert_eq!(
            v["jobs"][2]["counterexample"]["violated"]["kind"],
            "containment"
        );
        assert_eq!(v["jobs"][0]["reason"], serde_json::Value::Null);
        let h = r.to_human(false);
        assert!(
            h.contains("braking distance to the lead exceeds the gap by 20.000 m after one step (safe-set row 7)")
                && h.contains("3 jobs: 1 SAFE, 1 UNSAFE, 1 INCONCLUSIVE (exit 10)"),
            "{h}"
        );
        assert!(!h.contains('\x1b'));
        assert!(r.to_human(true).contains("\x1b[31;1mUNSAFE"));
    }
}
