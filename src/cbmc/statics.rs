//! The statics scan: CBMC's symbol table of the controller's sources,
//! read for the objects of static lifetime that the code may write.

use super::{preprocessed, Cbmc, Input};
use crate::process::{run_limited, Exit, Finished, Limits};
use std::path::{Path, PathBuf};
use std::time::Duration;

impl Cbmc {
    /// The objects of static lifetime defined in `input.files` that are not
    /// `const` (CBMC's symbol table): the state the code may carry from one
    /// call to the next. Objects of CBMC's library and of system headers are
    /// left out.
    pub fn writable_statics(
        &self,
        input: &Input,
        timeout: Duration,
    ) -> Result<Vec<StaticObject>, String> {
        let mut cmd = self.command(input);
        cmd.args(["--show-symbol-table", "--json-ui"]);
        let Finished {
            exit,
            stdout,
            stderr,
            ..
        } = run_limited(cmd, Limits::timeout(timeout))
            .map_err(|e| format!("cannot start {}: {e}", self.path.display()))?;
        if !matches!(exit, Exit::Code(0)) {
            return Err(format!(
                "CBMC could not read the controller's symbol table ({exit}): {}",
                String::from_utf8_lossy(&stderr).trim()
            ));
        }
        let json: serde_json::Value = serde_json::from_slice(&stdout)
            .map_err(|e| format!("CBMC's symbol table is not JSON: {e}"))?;
        let table = json
            .as_array()
            .and_then(|msgs| msgs.iter().find_map(|m| m.get("symbolTable")))
            .and_then(|t| t.as_object())
            .ok_or("CBMC printed no symbol table")?;
        // A natively preprocessed `.i` stands for the project files its line markers name.
        let ours: Vec<PathBuf> = input
            .files
            .iter()
            .flat_map(|f| match f.extension().and_then(|e| e.to_str()) {
                Some("i") => preprocessed::project_files(f),
                _ => vec![f.clone()],
            })
            .filter_map(|f| f.canonicalize().ok())
            .collect();
        let flag =
            |s: &serde_json::Value, k: &str| s.get(k).and_then(|v| v.as_bool()).unwrap_or(false);
        let mut found: Vec<StaticObject> = table
            .values()
            .filter(|s| flag(s, "isStaticLifetime") && flag(s, "isLvalue") && !flag(s, "isType"))
            .filter(|s| !s["type"].is_null() && !is_const(&s["type"]))
            .filter_map(|s| {
                let name = s.get("prettyName").or(s.get("name"))?.as_str()?.to_string();
                if name.starts_with("__CPROVER") {
                    return None;
                }
                let loc = &s["location"]["namedSub"];
                let file = Path::new(loc["working_directory"]["id"].as_str().unwrap_or(""))
                    .join(loc["file"]["id"].as_str()?);
                let file = file.canonicalize().ok().filter(|f| ours.contains(f))?;
                let line = loc["line"]["id"]
                    .as_str()
                    .and_then(|l| l.parse().ok())
                    .unwrap_or(0);
                Some(StaticObject { name, file, line })
            })
            .collect();
        found.sort_by(|a, b| (&a.file, a.line, &a.name).cmp(&(&b.file, b.line, &b.name)));
        Ok(found)
    }
}

/// A `const` object, or an array of `const` elements (C arrays carry the
/// qualifier on their element type).
pub fn is_const(ty: &serde_json::Value) -> bool {
    let mut t = ty;
    while t["id"] == "array" {
        t = &t["sub"][0];
    }
    t["namedSub"]["#constant"]["id"] == "1"
}

/// An object of static lifetime the code may write: state that it carries
/// from one call to the next.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StaticObject {
    /// As CBMC names it: `last`, or `ctl::1::n` for a `static` in `ctl`.
    pub name: String,
    pub file: PathBuf,
    pub line: u32,
}

impl std::fmt::Display for StaticObject {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let file = self.file.file_name().map_or(self.file.as_path(), Path::new);
        write!(f, "`{}` ({}:{})", self.name, file.display(), self.line)
    }
}
