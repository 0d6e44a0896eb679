//! Where portcheck provisions the external tools it needs without root:
//! `$HOME/.local/share/portcheck/<tool>`, or the directory named by the
//! tool's `PORTCHECK_<TOOL>_PREFIX` variable. The install scripts and
//! `cargo portcheck setup` write there; every lookup reads the same rule.

use std::path::PathBuf;

/// An external tool that portcheck provisions into a private prefix.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tool {
    /// CBMC 6.6 with its own loader and libraries.
    Cbmc,
    /// `libclang.so`, which bindgen loads at run time.
    Libclang,
}

impl Tool {
    /// The tool's directory name under the portcheck data directory.
    pub fn name(self) -> &'static str {
        match self {
            Tool::Cbmc => "cbmc",
            Tool::Libclang => "libclang",
        }
    }

    /// The variable that overrides the tool's prefix.
    pub fn prefix_variable(self) -> &'static str {
        match self {
            Tool::Cbmc => "PORTCHECK_CBMC_PREFIX",
            Tool::Libclang => "PORTCHECK_LIBCLANG_PREFIX",
        }
    }
}

/// The prefix of `tool`; `None` when neither the override nor `HOME` is set.
pub fn of(tool: Tool) -> Option<PathBuf> {
    if let Some(p) = std::env::var_os(tool.prefix_variable()).filter(|p| !p.is_empty()) {
        return Some(PathBuf::from(p));
    }
    let home = std::env::var_os("HOME").filter(|h| !h.is_empty())?;
    Some(
        PathBuf::from(home)
            .join(".local/share/portcheck")
            .join(tool.name()),
    )
}
