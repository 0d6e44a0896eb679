//! `--shard I/N` and `cargo portcheck merge` through the real binary: the
//! shards partition the planned jobs whatever order they are planned in,
//! and the merge of all shards (checked with the real CBMC) equals the
//! unsharded run, with one exit status; inconsistent shard sets are errors.

use crate::common;
use common::*;
use std::collections::BTreeSet;

fn list(c: &Crate, extra: &[&str]) -> Vec<String> {
    let mut args = vec!["check", "--list"];
    args.extend_from_slice(extra);
    let out = c.run(&args, &[]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| l.split('\t').next().unwrap().to_string())
        .collect()
}

#[test]
fn shards_partition_the_plan_independently_of_its_order() {
    let c = fleet("[80.0, 100.0, 120.0, 130.0]");
    c.edit("Cargo.toml", "t_hd_s = [1.8]", "t_hd_s = [1.5, 1.8]");
    let all = list(&c, &[]);
    assert_eq!(all.len(), 16);
    let n = 3;
    let shards: Vec<Vec<String>> = (1..=n)
        .map(|i| list(&c, &["--shard", &format!("{i}/{n}")]))
        .collect();
    let mut union: Vec<String> = shards.concat();
    assert_eq!(union.len(), all.len(), "shards overlap: {shards:?}");
    union.sort();
    let mut want = all.clone();
    want.sort();
    assert_eq!(union, want, "the shards do not cover the plan");
    for s in &shards {
        assert!((5..=6).contains(&s.len()), "unbalanced: {shards:?}");
    }
    // Plan the same jobs in another order: every job stays in its shard.
    c.edit(
        "Cargo.toml",
        "vhc = [\"vhc/vhc1.toml\", \"vhc/vhc2.toml\"]",
        "vhc = [\"vhc/vhc2.toml\", \"vhc/vhc1.toml\"]",
    );
    c.edit(
        "Cargo.toml",
        "[80.0, 100.0, 120.0, 130.0]",
        "[130.0, 120.0, 100.0, 80.0]",
    );
    assert_ne!(list(&c, &[]), all, "the edit did not reorder the plan");
    for (i, s) in shards.iter().enumerate() {
        let again: BTreeSet<String> = list(&c, &["--shard", &format!("{}/{n}", i + 1)])
            .into_iter()
            .collect();
        assert_eq!(again, s.iter().cloned().collect::<BTreeSet<_>>());
    }
    // Usage errors.
    for bad in ["0/3", "4/3", "3"] {
        let out = c.run(&["check", "--list", "--shard", bad], &[]);
        assert_eq!(out.status.code(), Some(2), "--shard {bad}");
    }
}

#[test]
fn merged_shards_equal_the_unsharded_run() {
    let c = fleet("[100.0, 130.0]");
    let full = check_json(&c, &["--no-cache"], &[], 10);
    assert_eq!(full.jobs.len(), 4);
    let mut files = Vec::new();
    // 4 jobs on 5 shards: one job each, and one empty shard (exit 0, no jobs).
    let mut sizes = Vec::new();
    for i in 1..=5 {
        let r = check_json(
            &c,
            &["--no-cache", "--shard", &format!("{i}/5")],
            &[],
            if i == 5 { 0 } else { 10 },
        );
        let s = r.shard.expect("a sharded run records its shard");
        assert_eq!((s.index, s.count, s.planned), (i, 5, 4));
        assert!(s.plan.as_ref().is_some_and(|p| p.starts_with("sha256:")));
        sizes.push(r.jobs.len());
        let f = c.path(&format!("shard-{i}.json"));
        std::fs::copy(c.path("results.json"), &f).unwrap();
        files.push(f.to_str().unwrap().to_string());
    }
    let merged = c.path("merged.json");
    assert_eq!(sizes, [1, 1, 1, 1, 0]);
    let mut args = vec![
        "merge",
        "--format",
        "json",
        "--output",
        merged.to_str().unwrap(),
    ];
    args.extend(files.iter().map(String::as_str));
    let out = c.run(&args, &[]);
    assert_eq!(
        out.status.code(),
        Some(10),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let m =
        portcheck::results::Results::from_json(&std::fs::read_to_string(&merged).unwrap()).unwrap();
    let key = |r: &portcheck::results::Results| -> Vec<(String, String, Option<String>)> {
        r.jobs
            .iter()
            .map(|j| (j.id(), j.verdict.clone(), j.reason.clone()))
            .collect()
    };
    assert_eq!(key(&m), key(&full));
    assert_eq!(
        (m.exit_code, m.summary.clone()),
        (full.exit_code, full.summary.clone())
    );
    assert!(m.shard.is_none());

    // A missing shard, a shard given twice: errors naming the problem.
    let out = c.run(&["merge", &files[0], &files[1]], &[]);
    assert_error(&out, &["3/5, 4/5, 5/5", "missing"]);
    let mut twice = files.clone();
    twice.push(files[0].clone());
    let out = c.run(&["merge"], &[]);
    assert_eq!(
        out.status.code(),
        Some(2),
        "merge without files is a usage error"
    );
    let twice: Vec<&str> = twice.iter().map(String::as_str).collect();
    let mut args = vec!["merge"];
    args.extend(twice);
    let out = c.run(&args, &[]);
    assert_error(&out, &["in both"]);
    let out = c.run(&["merge", c.path("Cargo.toml").to_str().unwrap()], &[]);
    assert_error(&out, &["Cargo.toml"]);
}
