//! The CI recipes of docs/ci.md and .pre-commit-hooks.yaml are well-formed
//! YAML (a real parser) with the structure GitHub Actions and pre-commit
//! read, and the portcheck commands they run work as written: the shard
//! matrix's `check --shard I/4` lines and the gate job's `merge` lines are
//! taken from the YAML, `${{ matrix.shard }}` substituted, and run on a small
//! fleet: tests/fixtures/acc-hand on its two hand-made VHCs (hand, hand5)
//! with `hand_full` (full throttle, UNSAFE by construction on both, found
//! natively), so 2 of the 4 shards are empty. The merged gate must give the
//! unsharded run's exit status.

use crate::common;
use crate::engine;

use common::*;
use portcheck::config::vhc::{self, ObjectClass};
use std::path::Path;
use std::process::{Command, Output};
use yaml_rust2::{Yaml, YamlLoader};

fn repo(rel: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)).unwrap()
}

/// The fenced ```yaml blocks of a Markdown file, in order.
fn yaml_blocks(md: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur: Option<String> = None;
    for line in md.lines() {
        match &mut cur {
            None if line.trim_start() == "```yaml" => cur = Some(String::new()),
            Some(_) if line.trim_start() == "```" => out.push(cur.take().unwrap()),
            Some(b) => {
                b.push_str(line);
                b.push('\n');
            }
            None => {}
        }
    }
    out
}

fn parse(text: &str) -> Yaml {
    let mut docs = YamlLoader::load_from_str(text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_eq!(docs.len(), 1, "one YAML document");
    docs.remove(0)
}

/// `cargo portcheck ...` lines of a `run:` script, with `${{ matrix.shard }}` = `shard`.
fn portcheck_lines(script: &str, shard: &str) -> Vec<String> {
    script
        .lines()
        .map(str::trim)
        .filter(|l| l.starts_with("cargo portcheck "))
        .map(|l| l.replace("${{ matrix.shard }}", shard))
        .collect()
}

/// Run one documented command line in `dir`: `cargo portcheck` is the
/// binary, a `shard-*.json` glob is expanded like sh does, `|| true` dropped.
fn run_line(dir: &Path, line: &str) -> Output {
    let line = line.trim_end_matches("|| true").trim();
    let words: Vec<&str> = line.split_whitespace().collect();
    assert_eq!(&words[..2], ["cargo", "portcheck"], "{line}");
    let mut args: Vec<String> = Vec::new();
    for w in &words[2..] {
        assert!(
            !w.contains('$') && !w.contains('\''),
            "unsubstituted or quoted word {w:?} in {line}"
        );
        if w.contains('*') {
            let (pre, post) = w.split_once('*').unwrap();
            let mut hits: Vec<String> = std::fs::read_dir(dir)
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
                .filter(|n| n.starts_with(pre) && n.ends_with(post))
                .collect();
            hits.sort();
            assert!(!hits.is_empty(), "{w} matches nothing in {}", dir.display());
            args.extend(hits);
        } else {
            args.push(w.to_string());
        }
    }
    Command::new(BIN)
        .arg("portcheck")
        .args(&args)
        .current_dir(dir)
        .env("CARGO_TARGET_DIR", dir.join("target"))
        .output()
        .unwrap()
}

/// Two jobs, each UNSAFE (see the module docs).
fn fleet() -> Crate {
    let c = Crate::bare("acc-hand");
    for name in ["hand", "hand5"] {
        let file = vhc::load(&c.path(&format!("vhc/{name}.toml"))).unwrap();
        engine::set(file.class(ObjectClass::Car).unwrap())
            .write(&c.path(&format!("vhc/{name}.car.safeset.json")))
            .unwrap();
    }
    c.edit(
        "Cargo.toml",
        "entry = \"hand_safe\"",
        "entry = \"hand_full\"",
    );
    c.edit(
        "Cargo.toml",
        "vhc = [\"vhc/hand.toml\"]",
        "vhc = [\"vhc/hand.toml\", \"vhc/hand5.toml\"]",
    );
    c
}

fn text(o: &Output) -> String {
    format!(
        "stdout: {}\nstderr: {}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn step<'a>(steps: &'a Yaml, name_prefix: &str) -> &'a Yaml {
    steps
        .as_vec()
        .unwrap()
        .iter()
        .find(|s| {
            s["name"]
                .as_str()
                .is_some_and(|n| n.starts_with(name_prefix))
        })
        .unwrap_or_else(|| panic!("no step named {name_prefix}..."))
}

#[test]
fn github_workflow_parses_and_its_shard_and_merge_commands_work() {
    let blocks = yaml_blocks(&repo("docs/ci.md"));
    assert!(
        blocks.len() >= 2,
        "docs/ci.md has the workflow and the pre-commit config"
    );
    let wf = parse(&blocks[0]);
    assert_eq!(wf["name"].as_str(), Some("portcheck"));
    assert!(!wf["on"].is_badvalue(), "workflow has triggers");
    let check = &wf["jobs"]["check"];
    let gate = &wf["jobs"]["gate"];
    assert_eq!(gate["needs"].as_str(), Some("check"));
    let shards: Vec<i64> = check["strategy"]["matrix"]["shard"]
        .as_vec()
        .unwrap()
        .iter()
        .map(|s| s.as_i64().unwrap())
        .collect();
    assert_eq!(shards, [1, 2, 3, 4]);
    // Every step is an action or a script.
    for job in [check, gate] {
        for s in job["steps"].as_vec().unwrap() {
            assert!(
                s["uses"].as_str().is_some() || s["run"].as_str().is_some(),
                "{s:?}"
            );
        }
    }
    // Runnable as written: portcheck is installed from its source in the
    // checkout (a submodule), no URL to fill in.
    assert!(!repo("docs/ci.md").contains("example.invalid"));
    for job in [check, gate] {
        let steps = job["steps"].as_vec().unwrap();
        let checkout = steps
            .iter()
            .find(|s| {
                s["uses"]
                    .as_str()
                    .is_some_and(|u| u.starts_with("actions/checkout@"))
            })
            .expect("the job checks out the repository");
        assert_eq!(checkout["with"]["submodules"].as_bool(), Some(true));
        let scripts: Vec<&str> = steps.iter().filter_map(|s| s["run"].as_str()).collect();
        let installs: Vec<&str> = scripts
            .iter()
            .flat_map(|s| s.lines())
            .map(str::trim)
            .filter(|l| l.starts_with("cargo install"))
            .collect();
        assert_eq!(
            installs,
            ["cargo install --locked --path portcheck"],
            "{scripts:?}"
        );
        for s in scripts {
            assert!(!s.contains("://"), "a URL to fill in: {s}");
        }
    }
    let check_script = step(&check["steps"], "Check shard")["run"]
        .as_str()
        .unwrap();
    assert!(
        check_script.contains("/4 "),
        "the matrix has 4 shards: {check_script}"
    );

    // A fleet of 2 jobs (two shards empty); the unsharded run is the reference.
    let c = fleet();
    let dir = c.dir.path();
    let whole = run_line(dir, "cargo portcheck check -q");
    assert_eq!(whole.status.code(), Some(10), "{}", text(&whole));

    // The matrix: each shard's command as written, with the step's own exit check.
    for s in &shards {
        let lines = portcheck_lines(check_script, &s.to_string());
        assert_eq!(lines.len(), 1, "{check_script}");
        let out = run_line(dir, &lines[0]);
        let code = out.status.code().unwrap();
        assert!([0, 10, 20].contains(&code), "shard {s}: {}", text(&out));
        assert!(
            dir.join(format!("shard-{s}.json")).is_file(),
            "shard {s} wrote no JSON"
        );
    }

    // The gate job: the report lines, then the gate itself.
    let reports = step(&gate["steps"], "Reports")["run"].as_str().unwrap();
    for line in portcheck_lines(reports, "") {
        let out = run_line(dir, &line);
        assert!(out.status.code().is_some(), "{line}: {}", text(&out));
    }
    let sarif: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("portcheck.sarif")).unwrap())
            .unwrap();
    assert_eq!(sarif["version"], "2.1.0");
    assert_eq!(sarif["runs"][0]["results"].as_array().unwrap().len(), 2);
    let junit = std::fs::read_to_string(dir.join("portcheck.xml")).unwrap();
    roxmltree::Document::parse(&junit).unwrap();
    let gate_line = step(&gate["steps"], "Gate")["run"].as_str().unwrap();
    let lines = portcheck_lines(gate_line, "");
    assert_eq!(lines.len(), 1, "{gate_line}");
    let merged = run_line(dir, &lines[0]);
    assert_eq!(
        merged.status.code(),
        whole.status.code(),
        "merged gate vs unsharded run: {}",
        text(&merged)
    );

    // A missing shard (a check job that uploaded nothing) fails the gate.
    std::fs::remove_file(dir.join("shard-3.json")).unwrap();
    let out = run_line(dir, &lines[0]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
}

#[test]
fn pre_commit_hook_parses_and_its_entry_runs_the_check() {
    let hooks = parse(&repo(".pre-commit-hooks.yaml"));
    let hooks = hooks.as_vec().expect("a list of hooks");
    assert_eq!(hooks.len(), 1);
    let h = &hooks[0];
    for key in ["id", "name", "entry", "language"] {
        assert!(h[key].as_str().is_some(), "hook has no {key}");
    }
    assert_eq!(h["language"].as_str(), Some("rust"));
    assert_eq!(h["pass_filenames"].as_bool(), Some(false));
    let id = h["id"].as_str().unwrap();
    // docs/ci.md's .pre-commit-config.yaml uses this hook.
    let blocks = yaml_blocks(&repo("docs/ci.md"));
    let config = blocks
        .iter()
        .map(|b| parse(b))
        .find(|y| !y["repos"].is_badvalue())
        .expect("a .pre-commit-config.yaml block in docs/ci.md");
    // A local hook (no URL to fill in) that runs what the published hook runs.
    assert_eq!(config["repos"][0]["repo"].as_str(), Some("local"));
    let local = &config["repos"][0]["hooks"][0];
    assert_eq!(local["id"].as_str(), Some(id));
    assert_eq!(local["language"].as_str(), Some("system"));
    assert_eq!(local["entry"].as_str(), h["entry"].as_str());
    assert_eq!(local["files"].as_str(), h["files"].as_str());
    assert_eq!(local["pass_filenames"].as_bool(), Some(false));

    // `entry` runs as written (pre-commit runs it from the repository root):
    // the check's exit status blocks the commit.
    let entry: Vec<&str> = local["entry"]
        .as_str()
        .unwrap()
        .split_whitespace()
        .collect();
    assert_eq!(entry[0], "cargo-portcheck");
    let c = fleet();
    let out = Command::new(BIN)
        .args(&entry[1..])
        .current_dir(c.dir.path())
        .env("CARGO_TARGET_DIR", c.path("target"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(10), "{}", text(&out));
}
