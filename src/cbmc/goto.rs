//! `goto-cc` and `goto-instrument`, CBMC's compiler and program tool: the
//! front end links the preprocessed units with them to list the functions
//! the controller calls without a body ([`super::calls`]); the goto
//! evaluator ([`crate::goto`]) reads the linked program's listings.

use std::path::{Path, PathBuf};

/// `goto-cc` and `goto-instrument` of the CBMC installation.
#[derive(Debug, Clone, PartialEq)]
pub struct GotoTools {
    pub goto_cc: PathBuf,
    pub goto_instrument: PathBuf,
}

impl GotoTools {
    /// Next to `cbmc`, else on `PATH`, else in the provisioned prefix.
    pub fn locate(cbmc: &Path) -> Result<GotoTools, String> {
        let find = |name: &str| -> Option<PathBuf> {
            let mut cands = vec![];
            if let Some(d) = cbmc.parent() {
                cands.push(d.join(name));
            }
            if let Some(path) = std::env::var_os("PATH") {
                cands.extend(std::env::split_paths(&path).map(|d| d.join(name)));
            }
            if let Some(prefix) = portcheck_build::prefix::of(portcheck_build::prefix::Tool::Cbmc) {
                cands.push(prefix.join("bin").join(name));
            }
            cands.into_iter().find(|p| p.is_file())
        };
        match (find("goto-cc"), find("goto-instrument")) {
            (Some(goto_cc), Some(goto_instrument)) => Ok(GotoTools {
                goto_cc,
                goto_instrument,
            }),
            _ => Err(format!(
                "goto-cc and goto-instrument (part of CBMC) were not found next to {}, on PATH or in \
                 ~/.local/share/portcheck/cbmc/bin; portcheck needs them to list the functions the controller \
                 calls; {}",
                cbmc.display(),
                crate::cbmc::INSTALL_HINT
            )),
        }
    }
}

/// What `goto-instrument --json-ui` prints of a goto binary.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Listing {
    Functions,
    SymbolTable,
}

impl GotoTools {
    /// The JSON listing of the goto binary `gb`.
    pub fn listing(&self, gb: &Path, what: Listing) -> Result<Vec<u8>, String> {
        let flag = match what {
            Listing::Functions => "--show-goto-functions",
            Listing::SymbolTable => "--show-symbol-table",
        };
        let o = std::process::Command::new(&self.goto_instrument)
            .args([flag, "--json-ui"])
            .arg(gb)
            .output()
            .map_err(|e| format!("cannot run {}: {e}", self.goto_instrument.display()))?;
        if !o.status.success() {
            return Err(format!(
                "goto-instrument {flag} failed on {} ({})",
                gb.display(),
                o.status
            ));
        }
        Ok(o.stdout)
    }
}
