//! `cargo portcheck setup`: provision the external tools without root into
//! their private prefixes ([`portcheck_build::prefix`]): CBMC 6.6 from
//! Debian 13's packages (run through its own loader) and libclang from the
//! PyPI `libclang` wheel. The scripts are the repository's `.ci/install-*.sh`,
//! embedded, so an installed binary provisions exactly what CI uses.

use portcheck_build::prefix::{self, Tool};
use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Stdio};

/// Why a tool could not be provisioned.
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    #[error("cannot provision {tool}: neither {variable} nor HOME is set; set {variable} to a writable directory")]
    NoPrefix {
        tool: &'static str,
        variable: &'static str,
    },
    #[error("cannot provision {tool}: `bash` did not start ({message}); install bash or run the script by hand")]
    NoShell { tool: &'static str, message: String },
    #[error(
        "provisioning {tool} into {prefix} failed (exit {code}); the lines above say why; \
         a read-only or full HOME: set {variable} to a writable directory"
    )]
    Failed {
        tool: &'static str,
        prefix: PathBuf,
        variable: &'static str,
        code: i32,
    },
}

fn script(tool: Tool) -> &'static str {
    match tool {
        Tool::Cbmc => include_str!("../.ci/install-cbmc.sh"),
        Tool::Libclang => include_str!("../.ci/install-libclang.sh"),
    }
}

/// Provision `tool` into its prefix (nothing to do when it is there); the
/// script's progress goes to standard error. Returns the prefix.
pub fn provision(tool: Tool) -> Result<PathBuf, SetupError> {
    let name = tool.name();
    let variable = tool.prefix_variable();
    let prefix = prefix::of(tool).ok_or(SetupError::NoPrefix {
        tool: name,
        variable,
    })?;
    let mut child = Command::new("bash")
        .arg("-s")
        .arg("--")
        .arg(&prefix)
        .stdin(Stdio::piped())
        .stdout(Stdio::inherit())
        .stderr(Stdio::inherit())
        .spawn()
        .map_err(|e| SetupError::NoShell {
            tool: name,
            message: e.to_string(),
        })?;
    let fed = child
        .stdin
        .take()
        .expect("stdin is piped")
        .write_all(script(tool).as_bytes());
    let status = child.wait().map_err(|e| SetupError::NoShell {
        tool: name,
        message: e.to_string(),
    })?;
    match (fed, status.success()) {
        (Ok(()), true) => Ok(prefix),
        _ => Err(SetupError::Failed {
            tool: name,
            prefix,
            variable,
            code: status.code().unwrap_or(-1),
        }),
    }
}
