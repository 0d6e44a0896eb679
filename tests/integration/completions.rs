//! `cargo portcheck completions zsh|fish`: the scripts complete
//! `cargo portcheck <TAB>` with portcheck's subcommands. Their structure is
//! checked always; where zsh or fish is installed, the script must also
//! parse (`-n`) and the real shell must offer the subcommands (zsh through
//! its completion system in a pseudo-terminal, with the toolchain's own
//! `_cargo` when rustup ships it; fish through `complete -C`). Without the
//! shell only the structure is checked, and the test says so on stderr.

use crate::common::BIN;
use std::path::{Path, PathBuf};
use std::process::Command;

const SUBCOMMANDS: &[&str] = &[
    "check",
    "rcis",
    "doctor",
    "setup",
    "supervisor",
    "report",
    "merge",
    "explain",
    "docs",
    "completions",
];

fn script(shell: &str) -> String {
    let o = Command::new(BIN)
        .args(["portcheck", "completions", shell])
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).unwrap()
}

/// The shell, if it runs here.
fn shell(name: &str) -> Option<PathBuf> {
    let found = Command::new(name)
        .args(["-c", "exit 0"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !found {
        eprintln!(
            "{name} is not installed: only the structure of its completion script is checked"
        );
    }
    found.then(|| PathBuf::from(name))
}

fn lines(o: std::process::Output) -> Vec<String> {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| l.split('\t').next().unwrap_or("").trim().to_string())
        .collect()
}

fn offers_every_subcommand(what: &str, offered: &[String]) {
    for sub in SUBCOMMANDS {
        assert!(
            offered.iter().any(|w| w == sub),
            "{what}: `{sub}` not offered: {offered:?}"
        );
    }
}

/// zsh: `_cargo-portcheck` is the function cargo's own zsh completion calls
/// for `cargo portcheck` (`_call_function ret _cargo-${words[1]}`).
#[test]
fn zsh_completions_complete_cargo_portcheck_subcommands() {
    let text = script("zsh");
    assert!(text.starts_with("#compdef cargo-portcheck\n"), "{text}");
    assert!(
        text.contains("\n_cargo-portcheck() {\n"),
        "no _cargo-portcheck function"
    );
    let commands = text
        .split_once("\n_cargo-portcheck_commands() {\n")
        .map(|(_, rest)| rest.split_once("\n}\n").map_or(rest, |(body, _)| body))
        .expect("no _cargo-portcheck_commands function");
    for sub in SUBCOMMANDS {
        assert!(
            commands.contains(&format!("\n'{sub}:")),
            "`{sub}` missing from the zsh commands"
        );
    }
    let Some(zsh) = shell("zsh") else { return };
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("_cargo-portcheck");
    std::fs::write(&file, &text).unwrap();
    let o = Command::new(&zsh).arg("-n").arg(&file).output().unwrap();
    assert!(
        o.status.success(),
        "zsh -n: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let capture =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/zsh-complete/capture.zsh");
    let complete = |fpath: &[&Path], line: &str| {
        let mut cmd = Command::new("timeout");
        cmd.arg("60")
            .arg(&zsh)
            .arg("-f")
            .arg(&capture)
            .args(fpath)
            .arg("--")
            .arg(line);
        lines(cmd.env("TMPDIR", dir.path()).output().unwrap())
    };
    offers_every_subcommand(
        "cargo-portcheck <TAB>",
        &complete(&[dir.path()], "cargo-portcheck "),
    );
    assert_eq!(
        complete(&[dir.path()], "cargo-portcheck check --sha"),
        ["--shard"]
    );
    // `cargo portcheck` through the toolchain's `_cargo`, where rustup ships it.
    let sysroot = Command::new("rustc")
        .args(["--print", "sysroot"])
        .output()
        .unwrap();
    let site = PathBuf::from(String::from_utf8_lossy(&sysroot.stdout).trim())
        .join("share/zsh/site-functions");
    if !site.join("_cargo").is_file() {
        eprintln!(
            "no _cargo in {}: `cargo portcheck <TAB>` is not run in zsh",
            site.display()
        );
        return;
    }
    let fpath = [dir.path(), site.as_path()];
    offers_every_subcommand(
        "cargo portcheck <TAB>",
        &complete(&fpath, "cargo portcheck "),
    );
    assert_eq!(complete(&fpath, "cargo portcheck check --sha"), ["--shard"]);
}

/// fish: the script completes `cargo-portcheck` and hands `cargo portcheck`
/// to those completions.
#[test]
fn fish_completions_complete_cargo_portcheck_subcommands() {
    let text = script("fish");
    for sub in SUBCOMMANDS {
        assert!(
            text.contains(&format!(
                "complete -c cargo-portcheck -n \"__fish_cargo_portcheck_needs_command\" -f -a \"{sub}\""
            )),
            "`{sub}` missing from the fish script"
        );
    }
    assert!(
        text.contains("complete -c cargo -n \"__fish_seen_subcommand_from portcheck\" -f -a \"(__fish_cargo_portcheck_via_cargo)\""),
        "the fish script does not register for `cargo portcheck`"
    );
    let Some(fish) = shell("fish") else { return };
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("cargo-portcheck.fish");
    std::fs::write(&file, &text).unwrap();
    let o = Command::new(&fish).arg("-n").arg(&file).output().unwrap();
    assert!(
        o.status.success(),
        "fish -n: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let complete = |line: &str| {
        let o = Command::new(&fish)
            .arg("-c")
            .arg(format!("source {}; complete -C '{line}'", file.display()))
            .env("HOME", dir.path())
            .output()
            .unwrap();
        lines(o)
    };
    offers_every_subcommand("cargo portcheck <TAB>", &complete("cargo portcheck "));
    offers_every_subcommand("cargo-portcheck <TAB>", &complete("cargo-portcheck "));
    assert_eq!(complete("cargo portcheck check --sha"), ["--shard"]);
}
