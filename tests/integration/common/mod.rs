//! Helpers shared by the CLI tests: fixture crates copied to a temporary
//! directory, with safe-set files consistent with their VHC files.
#![allow(dead_code)]

use portcheck::config::vhc::{self, ObjectClass};
use portcheck::safeset::{self, Certificate, SafeSet, Stats};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub mod failure_modes;

pub const BIN: &str = env!("CARGO_BIN_EXE_cargo-portcheck");

/// A copy of a fixture crate in a temporary directory, with its safe sets.
pub struct Crate {
    pub dir: tempfile::TempDir,
}

impl Crate {
    pub fn new(name: &str) -> Crate {
        let c = Crate::bare(name);
        c.use_case_study_sets();
        c
    }
    /// vhc1 and the ODD of the case study with their committed certified
    /// safe sets (jobs are only planned on sets that pass their certificate).
    pub fn use_case_study_sets(&self) {
        let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("vhc");
        for f in [
            "odd.toml",
            "vhc1.toml",
            "vhc1.car.safeset.json",
            "vhc1.pedestrian.safeset.json",
        ] {
            std::fs::copy(repo.join(f), self.path("vhc").join(f)).unwrap();
        }
    }
    /// A copy of a fixture crate without safe sets.
    pub fn bare(name: &str) -> Crate {
        let src = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fixtures")
            .join(name);
        let dir = tempfile::tempdir().unwrap();
        copy(&src, dir.path());
        Crate { dir }
    }
    pub fn path(&self, rel: &str) -> PathBuf {
        self.dir.path().join(rel)
    }
    pub fn edit(&self, rel: &str, from: &str, to: &str) {
        let p = self.path(rel);
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.contains(from), "{rel} does not contain {from:?}");
        std::fs::write(&p, text.replace(from, to)).unwrap();
    }
    /// Box-shaped sets over the ODD with this `source_hash` (default: consistent
    /// with the VHC file). A box is not invariant: the certificate rejects it.
    pub fn write_safe_sets(&self, source_hash: Option<&str>) {
        self.write_safe_sets_for("vhc/vhc1.toml", source_hash);
    }
    /// The committed sets of `from` (a VHC file of the crate), stamped for the
    /// VHC file `to` (name, source hash, parameters): still certified when
    /// `to` has the same model and ODD, or only a smaller disturbance.
    pub fn restamp_safe_sets(&self, from: &str, to: &str) {
        let (src, dst) = (
            vhc::load(&self.path(from)).unwrap(),
            vhc::load(&self.path(to)).unwrap(),
        );
        for class in ObjectClass::ALL {
            let (s, d) = (src.class(class).unwrap(), dst.class(class).unwrap());
            let dir = self.path("vhc");
            let mut set = SafeSet::load(&dir.join(safeset::file_name(&s.name, class))).unwrap();
            set.vhc = d.name.clone();
            set.source_hash = d.source_hash();
            set.params = d
                .params()
                .into_iter()
                .map(|(k, x)| (k.to_string(), x))
                .collect();
            set.write(&dir.join(safeset::file_name(&d.name, class)))
                .unwrap();
        }
    }
    /// [`Crate::write_safe_sets`] for another VHC file of the crate.
    pub fn write_safe_sets_for(&self, vhc_rel: &str, source_hash: Option<&str>) {
        let file = vhc::load(&self.path(vhc_rel)).unwrap();
        for class in ObjectClass::ALL {
            let v = file.class(class).unwrap();
            let n = 3 + v.k;
            let (lo, hi) = ([v.v_min, v.v_t_min, v.h_min], [v.v_max, v.v_t_max, v.h_max]);
            let mut a = Vec::new();
            let mut b = Vec::new();
            for i in 0..n {
                let (l, h) = if i < 3 {
                    (lo[i], hi[i])
                } else {
                    (v.a_min, v.a_max)
                };
                let mut row = vec![0.0; n];
                row[i] = 1.0;
                a.push(row.clone());
                b.push(h);
                row[i] = -1.0;
                a.push(row);
                b.push(-l);
            }
            let set = SafeSet {
                schema: safeset::SCHEMA.into(),
                vhc: v.name.clone(),
                class,
                lead_model: v.lead_model,
                state: v.state_names(),
                certificate: Certificate {
                    checked: true,
                    margin: 0.0,
                    worst_slack: 0.0,
                    method: "test fixture".into(),
                    set_hash: safeset::set_hash(&a, &b),
                },
                a,
                b,
                params: v
                    .params()
                    .into_iter()
                    .map(|(k, x)| (k.to_string(), x))
                    .collect(),
                source_hash: source_hash
                    .map(str::to_string)
                    .unwrap_or_else(|| v.source_hash()),
                stats: Stats {
                    iterations: 0,
                    seconds: 0.0,
                    inequalities: 2 * n,
                },
                semantics: portcheck::safeset::Semantics::Paper,
            };
            let dir = Path::new(vhc_rel).parent().unwrap();
            set.write(
                &self.path(
                    &dir.join(safeset::file_name(&v.name, class))
                        .to_string_lossy(),
                ),
            )
            .unwrap();
        }
    }
    pub fn run(&self, args: &[&str], env: &[(&str, &str)]) -> Output {
        let mut cmd = Command::new(BIN);
        cmd.arg("portcheck")
            .args(args)
            .arg("--manifest-path")
            .arg(self.path("Cargo.toml"));
        cmd.env("CARGO_TARGET_DIR", self.path("target"));
        for (k, v) in env {
            cmd.env(k, v);
        }
        cmd.output().unwrap()
    }
}

/// tests/fixtures/acc-hand checking `entry` (a controller of its c/hand.c),
/// with the hand-made safe set of its VHC written beside it.
pub fn hand_crate(entry: &str) -> Crate {
    let c = Crate::bare("acc-hand");
    let file = vhc::load(&c.path("vhc/hand.toml")).unwrap();
    crate::engine::set(file.class(ObjectClass::Car).unwrap())
        .write(&c.path("vhc/hand.car.safeset.json"))
        .unwrap();
    c.edit(
        "Cargo.toml",
        "entry = \"hand_safe\"",
        &format!("entry = \"{entry}\""),
    );
    c
}

/// The text of an output: stdout, then stderr.
pub fn terminal(out: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// Every output a person reads of `check` on `c` (with `env`), each run
/// exiting with `code`: the terminal output of `check -v --no-cache` (first),
/// `last-results.json`, each `--format` report and its terminal output, and
/// the HTML report. Each as (what it is, its text).
pub fn every_output(c: &Crate, env: &[(&str, &str)], code: i32) -> Vec<(String, String)> {
    let mut texts = Vec::new();
    let out = c.run(&["check", "-v", "--no-cache", "--timeout", "60"], env);
    let first = terminal(&out);
    assert_eq!(out.status.code(), Some(code), "{first}");
    texts.push(("the terminal output of `check -v`".to_string(), first));
    let last = c.path("target/portcheck/last-results.json");
    texts.push((
        "last-results.json".into(),
        std::fs::read_to_string(&last).expect("check keeps its last results"),
    ));
    for format in ["human", "json", "junit", "sarif"] {
        let file = c.path(&format!("report.{format}"));
        let out = c.run(
            &[
                "check",
                "--format",
                format,
                "--output",
                file.to_str().unwrap(),
            ],
            env,
        );
        assert_eq!(out.status.code(), Some(code), "{}", terminal(&out));
        texts.push((
            format!("the terminal output of --format {format}"),
            terminal(&out),
        ));
        texts.push((
            format!("the {format} report"),
            std::fs::read_to_string(&file).unwrap(),
        ));
    }
    let html = c.path("report.html");
    let out = c.run(
        &[
            "report",
            last.to_str().unwrap(),
            "--output",
            html.to_str().unwrap(),
        ],
        env,
    );
    assert_eq!(out.status.code(), Some(0), "{}", terminal(&out));
    texts.push(("the terminal output of `report`".into(), terminal(&out)));
    texts.push((
        "the HTML report".into(),
        std::fs::read_to_string(&html).unwrap(),
    ));
    texts
}

pub fn copy(from: &Path, to: &Path) {
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let t = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            if e.file_name() == "target" {
                continue;
            }
            std::fs::create_dir_all(&t).unwrap();
            copy(&e.path(), &t);
        } else {
            std::fs::copy(e.path(), t).unwrap();
        }
    }
}

/// Exit code 1 and a single-paragraph error containing every `needle`.
pub fn assert_error(out: &Output, needles: &[&str]) -> String {
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(
        out.status.code(),
        Some(1),
        "stderr: {err}\nstdout: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    let line = err
        .lines()
        .find(|l| l.starts_with("error: "))
        .unwrap_or_else(|| panic!("no `error:` line in {err}"));
    assert!(!line.contains("\n\n"));
    for n in needles {
        assert!(line.contains(n), "error does not mention {n:?}: {line}");
    }
    line.to_string()
}

/// A virtual workspace with two controller members and one plain crate.
pub fn workspace() -> tempfile::TempDir {
    let root = tempfile::tempdir().unwrap();
    for (member, fixture) in [("ctrl-a", "acc-scalar"), ("ctrl-b", "acc-struct")] {
        let c = Crate::new(fixture);
        let dst = root.path().join(member);
        std::fs::create_dir_all(&dst).unwrap();
        copy(c.dir.path(), &dst);
        let m = dst.join("Cargo.toml");
        let text = std::fs::read_to_string(&m).unwrap();
        std::fs::write(
            &m,
            text.replace("[workspace]\n", "").replace(
                &format!("name = \"{fixture}\""),
                &format!("name = \"{member}\""),
            ),
        )
        .unwrap();
    }
    let plain = root.path().join("plain");
    std::fs::create_dir_all(&plain).unwrap();
    std::fs::write(plain.join("Cargo.toml"), "[package]\nname = \"plain\"\nversion = \"0.1.0\"\nedition = \"2021\"\n[lib]\npath = \"lib.rs\"\n").unwrap();
    std::fs::write(plain.join("lib.rs"), "").unwrap();
    std::fs::write(
        root.path().join("Cargo.toml"),
        "[workspace]\nmembers = [\"ctrl-a\", \"ctrl-b\", \"plain\"]\nresolver = \"2\"\n",
    )
    .unwrap();
    root
}

pub fn list(dir: &Path, args: &[&str]) -> (Option<i32>, String, String) {
    let out = Command::new(BIN)
        .arg("portcheck")
        .arg("check")
        .arg("--list")
        .args(args)
        .arg("--manifest-path")
        .arg(dir.join("Cargo.toml"))
        .env("CARGO_TARGET_DIR", dir.join("target"))
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

/// A copy of `acc-scalar` with a second VHC (`vhc2`, a copy of vhc1 with
/// another name) and the desired speeds `v_d_kmh`: 2 x len(v_d_kmh) jobs,
/// each UNSAFE on the box sets (see tests/integration/cli_check.rs), found fast.
pub fn fleet(v_d_kmh: &str) -> Crate {
    let c = Crate::new("acc-scalar");
    let v1 = std::fs::read_to_string(c.path("vhc/vhc1.toml")).unwrap();
    std::fs::write(
        c.path("vhc/vhc2.toml"),
        v1.replace("name = \"vhc1\"", "name = \"vhc2\""),
    )
    .unwrap();
    c.restamp_safe_sets("vhc/vhc1.toml", "vhc/vhc2.toml");
    c.edit(
        "Cargo.toml",
        "vhc = [\"vhc/vhc1.toml\"]",
        "vhc = [\"vhc/vhc1.toml\", \"vhc/vhc2.toml\"]",
    );
    c.edit(
        "Cargo.toml",
        "v_d_kmh = [130.0]",
        &format!("v_d_kmh = {v_d_kmh}"),
    );
    c
}

/// Run `check --format json` and parse the results (exit status checked).
pub fn check_json(
    c: &Crate,
    extra: &[&str],
    env: &[(&str, &str)],
    code: i32,
) -> portcheck::results::Results {
    let json = c.path("results.json");
    let _ = std::fs::remove_file(&json);
    let mut args = vec![
        "check",
        "-q",
        "--format",
        "json",
        "--output",
        json.to_str().unwrap(),
        "--timeout",
        "60",
    ];
    args.extend_from_slice(extra);
    let out = c.run(&args, env);
    assert_eq!(
        out.status.code(),
        Some(code),
        "{args:?}\nstderr: {}\nstdout: {}",
        String::from_utf8_lossy(&out.stderr),
        String::from_utf8_lossy(&out.stdout)
    );
    portcheck::results::Results::from_json(&std::fs::read_to_string(&json).unwrap()).unwrap()
}

/// The planned jobs of the crate at `manifest` (its own package), on the
/// VHCs named in `vhc` (all if empty) and `class` (all if `None`).
pub fn plan_of(
    manifest: PathBuf,
    vhc: &[&str],
    class: Option<ObjectClass>,
) -> Vec<portcheck::run::plan::Planned> {
    use portcheck::controller::metadata::{self, Selection};
    let controllers = metadata::discover(&Selection {
        manifest_path: Some(manifest),
        packages: vec![],
        workspace: false,
        target_dir: None,
    })
    .unwrap();
    portcheck::run::plan::plan(
        &controllers,
        &portcheck::run::plan::Filter {
            vhc: vhc.iter().map(|v| v.to_string()).collect(),
            class,
        },
    )
    .unwrap()
}
