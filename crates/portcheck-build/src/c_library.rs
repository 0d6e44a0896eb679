//! The crate's C library, compiled from the `[package.metadata.portcheck]`
//! table that portcheck checks: `sources`, `include-dirs` and `defines` are
//! read from the crate's own `Cargo.toml`, so the build that ships and the
//! build that is checked are defined once.
//!
//! A crate that selects code per vehicle does so with the macro
//! `PORTCHECK_VHC_<name>` ([`vhc_macro`]): portcheck defines it in the job
//! of VHC `<name>`, and this build defines it when the variable
//! `PORTCHECK_VHC=<name>` is set. The build for a vehicle is then
//! `PORTCHECK_VHC=<name> cargo build`, the same translation units that were
//! checked for it.
//!
//! ```no_run
//! // build.rs
//! fn main() {
//!     portcheck_build::c_library::compile("acc_gap");
//! }
//! ```

use std::path::{Path, PathBuf};

/// Flags of every native build of controller code, here and in portcheck's
/// replay: no fused multiply-add contraction, so the native doubles are the
/// IEEE doubles CBMC reasons about.
pub const FP_FLAGS: &[&str] = &["-ffp-contract=off"];

/// The variable that names the vehicle a build is for.
pub const VHC_VARIABLE: &str = "PORTCHECK_VHC";

/// The macro a build for VHC `name` defines (without a value).
pub fn vhc_macro(name: &str) -> String {
    format!("PORTCHECK_VHC_{name}")
}

/// The C build of a controller as the metadata table defines it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CBuild {
    /// Source files, relative to the crate root.
    pub sources: Vec<PathBuf>,
    /// Include directories, relative to the crate root.
    pub include_dirs: Vec<PathBuf>,
    /// `-D` macros: name and value (`None`: defined without a value).
    pub defines: Vec<(String, Option<String>)>,
}

/// What is wrong with the table, with the manifest's path.
#[derive(Debug)]
pub struct TableError(pub String);

impl std::fmt::Display for TableError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for TableError {}

impl CBuild {
    /// Read the C build from a manifest's `[package.metadata.portcheck]`.
    pub fn from_manifest(manifest: &Path) -> Result<CBuild, TableError> {
        let err = |m: String| TableError(format!("{}: {m}", manifest.display()));
        let text =
            std::fs::read_to_string(manifest).map_err(|e| err(format!("cannot read: {e}")))?;
        let doc: toml::Table = text.parse().map_err(|e| err(format!("not TOML: {e}")))?;
        let table = doc
            .get("package")
            .and_then(|p| p.get("metadata"))
            .and_then(|m| m.get("portcheck"))
            .and_then(|t| t.as_table())
            .ok_or_else(|| err("no [package.metadata.portcheck] table".into()))?;
        let paths = |key: &str| -> Result<Vec<PathBuf>, TableError> {
            match table.get(key) {
                None => Ok(Vec::new()),
                Some(v) => v
                    .as_array()
                    .ok_or_else(|| err(format!("field `{key}`: expected an array of paths")))?
                    .iter()
                    .map(|s| {
                        s.as_str()
                            .map(PathBuf::from)
                            .ok_or_else(|| err(format!("field `{key}`: {s} is not a string")))
                    })
                    .collect(),
            }
        };
        let mut defines = Vec::new();
        if let Some(d) = table.get("defines") {
            let d = d
                .as_table()
                .ok_or_else(|| err("field `defines`: expected a table".into()))?;
            for (name, value) in d {
                let value = match value {
                    toml::Value::String(s) => Some(s.clone()),
                    toml::Value::Integer(i) => Some(i.to_string()),
                    toml::Value::Boolean(true) => None,
                    toml::Value::Boolean(false) => continue,
                    other => {
                        return Err(err(format!(
                            "field `defines.{name}`: {other} is not a string, integer or boolean"
                        )))
                    }
                };
                defines.push((name.clone(), value));
            }
        }
        Ok(CBuild {
            sources: paths("sources")?,
            include_dirs: paths("include-dirs")?,
            defines,
        })
    }

    /// Whether a source or a header in an include directory names a
    /// `PORTCHECK_VHC_` macro.
    fn selects_per_vehicle(&self, root: &Path) -> bool {
        let headers = self.include_dirs.iter().flat_map(|d| {
            std::fs::read_dir(root.join(d))
                .into_iter()
                .flatten()
                .flatten()
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "h"))
        });
        let sources = self.sources.iter().map(|s| root.join(s));
        sources
            .chain(headers)
            .any(|p| std::fs::read_to_string(p).is_ok_and(|t| t.contains("PORTCHECK_VHC_")))
    }

    /// A `cc::Build` with exactly this build's sources, include dirs,
    /// defines and [`FP_FLAGS`], paths taken relative to `root`.
    pub fn cc(&self, root: &Path) -> cc::Build {
        let mut b = cc::Build::new();
        for s in &self.sources {
            b.file(root.join(s));
        }
        for d in &self.include_dirs {
            b.include(root.join(d));
        }
        for (name, value) in &self.defines {
            b.define(name, value.as_deref());
        }
        for f in FP_FLAGS {
            b.flag(f);
        }
        b
    }
}

/// In a build script: compile the C library `name` of the crate being built
/// from its metadata table, and tell cargo to rerun when a source, the
/// manifest or anything in an include directory changes. Panics with the
/// manifest's path and the fix when the table cannot be read (a build
/// script reports errors by panicking).
pub fn compile(name: &str) {
    let root = PathBuf::from(
        std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"),
    );
    let manifest = root.join("Cargo.toml");
    let mut build = CBuild::from_manifest(&manifest).unwrap_or_else(|e| panic!("{e}"));
    println!("cargo:rerun-if-changed={}", manifest.display());
    println!("cargo:rerun-if-env-changed={VHC_VARIABLE}");
    match std::env::var(VHC_VARIABLE) {
        Ok(name) if !name.is_empty() => build.defines.push((vhc_macro(&name), None)),
        _ if build.selects_per_vehicle(&root) => println!(
            "cargo:warning=the C sources select code per vehicle (PORTCHECK_VHC_<name>) but {VHC_VARIABLE} is not \
             set: this build defines no vehicle; build a vehicle's variant with {VHC_VARIABLE}=<name> cargo build"
        ),
        _ => {}
    }
    for s in &build.sources {
        println!("cargo:rerun-if-changed={}", root.join(s).display());
    }
    for d in &build.include_dirs {
        println!("cargo:rerun-if-changed={}", root.join(d).display());
    }
    build
        .cc(&root)
        .warnings(true)
        .extra_warnings(true)
        .compile(name);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_gives_sources_include_dirs_and_defines() {
        let d = std::env::temp_dir().join(format!("portcheck-build-table-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let m = d.join("Cargo.toml");
        std::fs::write(
            &m,
            r#"[package]
name = "x"
[package.metadata.portcheck]
sources = ["c/a.c", "c/b.c"]
include-dirs = ["c"]
vhc = ["v.toml"]
[package.metadata.portcheck.defines]
GAIN = "0.5"
N = 3
ON = true
OFF = false
"#,
        )
        .unwrap();
        let b = CBuild::from_manifest(&m).unwrap();
        assert_eq!(
            b.sources,
            vec![PathBuf::from("c/a.c"), PathBuf::from("c/b.c")]
        );
        assert_eq!(b.include_dirs, vec![PathBuf::from("c")]);
        assert_eq!(
            b.defines,
            vec![
                ("GAIN".to_string(), Some("0.5".to_string())),
                ("N".to_string(), Some("3".to_string())),
                ("ON".to_string(), None),
            ]
        );
        std::fs::write(&m, "[package]\nname = \"x\"\n").unwrap();
        assert!(CBuild::from_manifest(&m)
            .unwrap_err()
            .0
            .contains("no [package.metadata.portcheck]"));
        std::fs::remove_dir_all(&d).unwrap();
    }
}
