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

/// Every output of `check` for `c` with the secrets (and `env`) set, none
/// showing a secret; returns the terminal output of the first, uncached run.
fn check_every_output(c: &Crate, env: &[(&str, &str)], code: i32) -> String {
    let mut all: Vec<(&str, &str)> = SECRETS.to_vec();
    all.extend_from_slice(env);
    let outputs = every_output(c, &all, code);
    for (what, text) in &outputs {
        assert_clean(what, text);
    }
    outputs[0].1.clone()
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
