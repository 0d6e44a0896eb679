//! Child processes: how a command is shown to users (program and arguments, never its environment).

use std::process::Command;

/// `cmd` as a shell line: the program and its arguments, each quoted when
/// it holds anything but plain path characters. Unlike `{cmd:?}` it never
/// includes environment variables set on the command (a CI runner's tokens).
pub fn display_command(cmd: &Command) -> String {
    std::iter::once(cmd.get_program())
        .chain(cmd.get_args())
        .map(|a| quote(&a.to_string_lossy()))
        .collect::<Vec<_>>()
        .join(" ")
}

fn quote(word: &str) -> String {
    let plain = !word.is_empty()
        && word
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c));
    if plain {
        word.to_string()
    } else {
        format!("'{}'", word.replace('\'', r"'\''"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shows_program_and_arguments_but_no_environment() {
        let mut cmd = Command::new("cc");
        cmd.env_clear()
            .env("AWS_SECRET_ACCESS_KEY", "portcheck-unit-secret")
            .args(["-o", "a b", "it's", ""]);
        let shown = display_command(&cmd);
        assert_eq!(shown, r"cc -o 'a b' 'it'\''s' ''");
        assert!(!format!("{cmd:?}").is_empty());
        assert!(!shown.contains("portcheck-unit-secret"));
    }
}
