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
                + BASH_VIA_CARGO
        }
        clap_complete::Shell::Fish => text + FISH_VIA_CARGO,
        _ => text,
    }
}

/// `cargo portcheck <TAB>` in bash: cargo's own completion hands a
/// subcommand to `cargo-portcheck`'s only with bash-completion 2.12 or
/// later, so this wraps it. Cargo's own completion is loaded on first use
/// (bash-completion's loader, else the toolchain's copy), and still answers
/// everything but `portcheck`.
const BASH_VIA_CARGO: &str = r#"
_cargo_portcheck_via_cargo() {
    local i
    for (( i = 1; i < COMP_CWORD; i++ )); do
        case "${COMP_WORDS[i]}" in
            -* | +*) ;;
            portcheck)
                local COMP_WORDS=("cargo-portcheck" "${COMP_WORDS[@]:i+1}")
                local COMP_CWORD=$(( COMP_CWORD - i ))
                _cargo_portcheck cargo-portcheck "${COMP_WORDS[COMP_CWORD]}" "${COMP_WORDS[COMP_CWORD-1]}"
                return
                ;;
            *) break ;;
        esac
    done
    if ! declare -F _cargo >/dev/null; then
        if declare -F _completion_loader >/dev/null; then
            _completion_loader cargo
        fi
        if ! declare -F _cargo >/dev/null; then
            local f
            f="$(rustc --print sysroot 2>/dev/null)/etc/bash_completion.d/cargo"
            [[ -r "$f" ]] && . "$f"
        fi
        complete -F _cargo_portcheck_via_cargo -o bashdefault -o default cargo
    fi
    if declare -F _cargo >/dev/null; then
        _cargo "$@"
    fi
}
complete -F _cargo_portcheck_via_cargo -o bashdefault -o default cargo
"#;

/// `cargo portcheck <TAB>` in fish: the command line with `cargo portcheck`
/// as `cargo-portcheck`, completed by the completions above.
const FISH_VIA_CARGO: &str = r#"
function __fish_cargo_portcheck_via_cargo
    complete -C (string replace -r '^\s*cargo\s+portcheck' 'cargo-portcheck' -- (commandline -cp))
end
complete -c cargo -n "__fish_seen_subcommand_from portcheck" -f -a "(__fish_cargo_portcheck_via_cargo)"
"#;
