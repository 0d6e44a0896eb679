//! No output shows the environment: secret-looking variables set for a run
//! appear in none of the terminal output, `last-results.json`, the JSON,
//! JUnit and SARIF reports and the HTML report, neither for a normal UNSAFE
//! run nor for one whose native replay fails to compile (its reason shows
//! the compiler command).

use crate::common;
use common::*;
use std::path::Path;

const SECRETS: [(&str, &str); 2] = [
    ("AWS_SECRET_ACCESS_KEY", "portcheck-test-secret-aws-5d1e09"),
    ("GITHUB_TOKEN", "portcheck-test-secret-gh-8b27c4"),
];

fn assert_clean(what: &str, text: &str) {
    for (name, value) in SECRETS {
        assert!(
            !text.contains(value),
            "{what} shows the value of {name}:\n{text}"
        );
    }
}

fn terminal(out: &std::process::Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// Every output of `check` (and of `report`) for `c` with the secrets (and
/// `env`) set; returns the terminal output of the first, uncached run.
fn check_every_output(c: &Crate, env: &[(&str, &str)], code: i32) -> String {
    let mut all: Vec<(&str, &str)> = SECRETS.to_vec();
    all.extend_from_slice(env);
    let out = c.run(&["check", "-v", "--no-cache", "--timeout", "60"], &all);
    let first = terminal(&out);
    assert_eq!(out.status.code(), Some(code), "{first}");
    assert_clean("the terminal output of `check -v`", &first);
    let last = c.path("target/portcheck/last-results.json");
    assert_clean(
        "last-results.json",
        &std::fs::read_to_string(&last).expect("check keeps its last results"),
    );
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
            &all,
        );
        assert_eq!(out.status.code(), Some(code), "{}", terminal(&out));
        assert_clean(
            &format!("the terminal output of --format {format}"),
            &terminal(&out),
        );
        assert_clean(
            &format!("the {format} report"),
            &std::fs::read_to_string(&file).unwrap(),
        );
    }
    let html = c.path("report.html");
    let out = c.run(
        &[
            "report",
            last.to_str().unwrap(),
            "--output",
            html.to_str().unwrap(),
        ],
        &all,
    );
    assert_eq!(out.status.code(), Some(0), "{}", terminal(&out));
    assert_clean("the terminal output of `report`", &terminal(&out));
    assert_clean("the HTML report", &std::fs::read_to_string(&html).unwrap());
    first
}

#[test]
fn an_unsafe_run_shows_no_secret() {
    let c = Crate::new("acc-scalar");
    check_every_output(&c, &[], 10);
}

/// A C compiler that refuses the native replay only: the verdict names the
/// compiler command, which must not carry the environment the `cc` crate
/// copies onto it.
fn compiler_refusing_the_replay(dir: &Path) -> std::path::PathBuf {
    let cc = dir.join("cc-refusing-replay");
    std::fs::write(
        &cc,
        "#!/bin/sh\nfor a in \"$@\"; do case \"$a\" in *replay_main.c) \
         echo 'cc: error: the test compiler refuses the replay' >&2; exit 1;; esac; done\nexec cc \"$@\"\n",
    )
    .unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&cc, std::fs::Permissions::from_mode(0o755)).unwrap();
    cc
}

#[test]
fn a_replay_that_fails_to_compile_shows_the_command_but_no_secret() {
    let c = Crate::new("acc-scalar");
    let d = tempfile::tempdir().unwrap();
    let cc = compiler_refusing_the_replay(d.path());
    let first = check_every_output(&c, &[("CC", cc.to_str().unwrap())], 20);
    assert!(
        first.contains("the test compiler refuses the replay") && first.contains("replay_main.c"),
        "the reason shows the compiler's message and command:\n{first}"
    );
}
