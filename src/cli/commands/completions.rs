//! `cargo portcheck completions`: a shell completion script.

use super::super::args::Cli;

/// The completion script of `shell` for the command `cargo-portcheck`.
pub fn script(shell: clap_complete::Shell) -> String {
    use clap::CommandFactory;
    const BIN: &str = "cargo-portcheck";
    // clap_complete's bash script names its cases after the bin name and
    // mangles a `-` in it inconsistently (subcommands never complete): build
    // it for a name without one and register it for the real command.
    let name = match shell {
        clap_complete::Shell::Bash => "cargo_portcheck",
        _ => BIN,
    };
    let mut cmd = Cli::command().bin_name(name);
    let mut out = Vec::new();
    clap_complete::generate(shell, &mut cmd, name, &mut out);
    let text = String::from_utf8_lossy(&out).into_owned();
    match shell {
        clap_complete::Shell::Bash => {
            text.lines()
                .map(|l| match l.strip_suffix(" cargo_portcheck") {
                    Some(head) if l.trim_start().starts_with("complete ") => {
                        format!("{head} {BIN}")
                    }
                    _ => l.to_string(),
                })
                .collect::<Vec<_>>()
                .join("\n")
                + "\n"
        }
        _ => text,
    }
}
