//! The `[package.metadata.portcheck]` table of a controller crate.
//!
//! Packages are discovered with `cargo metadata` (workspace, `--package`,
//! `--manifest-path`, the `CARGO` the user runs); the table itself is read
//! from the manifest text with `toml` so that every error can name its line.
//! Names that will reach generated C (entry, role targets) are validated as C
//! identifiers here, before anything else sees them.

use crate::config::vhc::{is_identifier, ConfigError, ObjectClass};
use crate::controller::Params;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::ops::Range;
use std::path::{Path, PathBuf};
use toml::Spanned;

/// Default desired speed when the controller has no `v_d` role and the table no `v_d` values [m/s]
/// (DESIGN.md section 2, 130 km/h). It does not enter the check then.
pub const DEFAULT_V_D: f64 = 130.0 / 3.6;
/// Default desired time gap when unused by the controller [s].
pub const DEFAULT_T_HD: f64 = 1.8;

#[derive(Debug, thiserror::Error)]
pub enum MetadataError {
    #[error("`cargo metadata` failed for {manifest}: {message}")]
    Cargo { manifest: String, message: String },
    /// The manifest cannot be read, or its table is wrong (file and line).
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("{0}")]
    Selection(String),
}

/// A role target: a whole argument, or a field of a struct argument.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Target {
    /// `return`: the function's return value (command only).
    Return,
    Arg(String),
    Field(String, String),
}

impl Target {
    fn parse(s: &str) -> Option<Target> {
        if s == "return" {
            return Some(Target::Return);
        }
        match s.split_once('.') {
            None if is_identifier(s) => Some(Target::Arg(s.to_string())),
            Some((a, f)) if is_identifier(a) && is_identifier(f) => {
                Some(Target::Field(a.into(), f.into()))
            }
            _ => None,
        }
    }
}

impl std::fmt::Display for Target {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Target::Return => f.write_str("return"),
            Target::Arg(a) => f.write_str(a),
            Target::Field(a, b) => write!(f, "{a}.{b}"),
        }
    }
}

/// What a role feeds: a state coordinate, a parameter, the class or the output.
#[derive(Debug, Clone, PartialEq)]
pub enum Role {
    /// `z[i]`: 0 = v, 1 = v_T, 2 = h, 2 + j = a_j.
    State(usize),
    VD,
    THd,
    Class,
    /// A further named parameter (`Params::extra`).
    Extra(String),
    Command,
}

impl Role {
    /// The name a person reads: `v`, `a_1`, `v_d`, `class`, `command`, or the parameter's.
    pub fn name(&self) -> String {
        match self {
            Role::State(i) => portcheck_results::render::coordinate(*i),
            Role::VD => "v_d".into(),
            Role::THd => "t_hd".into(),
            Role::Class => "class".into(),
            Role::Extra(n) => n.clone(),
            Role::Command => "command".into(),
        }
    }
}

/// One role of the table: its key, what it feeds, where it goes, and its line.
#[derive(Debug, Clone)]
pub struct RoleMap {
    pub key: String,
    pub role: Role,
    pub target: Target,
    pub line: usize,
}

/// The portcheck table of one package, validated and with absolute paths.
#[derive(Debug, Clone)]
pub struct Controller {
    /// Package name as in Cargo.toml.
    pub package: String,
    /// The package name as a C identifier (for file names and the CUnit).
    pub name: String,
    pub manifest: PathBuf,
    pub dir: PathBuf,
    /// The workspace's target directory: generated files go under `<target>/portcheck/`.
    pub target_dir: PathBuf,
    pub entry: String,
    pub entry_line: usize,
    pub header: PathBuf,
    pub sources: Vec<PathBuf>,
    pub include_dirs: Vec<PathBuf>,
    pub defines: Vec<(String, Option<String>)>,
    /// Generated supervisors (`cargo portcheck supervisor`) among `sources`:
    /// a job whose (VHC, class) has one is checked through its contract.
    pub supervisors: Vec<PathBuf>,
    pub vhc: Vec<PathBuf>,
    pub classes: Vec<ObjectClass>,
    pub timeout_s: Option<f64>,
    pub tolerance: Option<f64>,
    pub roles: Vec<RoleMap>,
    pub class_values: BTreeMap<ObjectClass, i64>,
    /// Values per parameter, SI units, keyed by the parameter's name without unit.
    pub params: BTreeMap<String, Vec<f64>>,
    /// `[package.metadata.portcheck.network]`, owned by the network front end.
    pub network: Option<serde_json::Value>,
    /// `[package.metadata.portcheck.rust]`: a Rust entry point instead of C
    /// (then `entry` is its path, `header` empty and `roles` empty).
    pub rust: Option<RustEntry>,
    /// `[package.metadata.portcheck.gate]`: the build-time gate's policy (docs/build-gate.md).
    pub gate: GatePolicy,
}

/// `[package.metadata.portcheck.gate]`.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct GatePolicy {
    /// Let `cargo build` pass on INCONCLUSIVE verdicts (they still warn).
    #[serde(default)]
    pub allow_inconclusive: bool,
}

/// A Rust entry point (docs/metadata.md, "Rust entry points").
#[derive(Debug, Clone, PartialEq)]
pub struct RustEntry {
    /// Path from the crate root, the library crate's name first (`acc_gap_rs::control`).
    pub function: String,
    /// `fn<T: portcheck_float::Float>(v: T, v_t: T, h: T, p: &Params<T>) -> T`
    /// (provable); `false`: `fn(f64, f64, f64, &Params<f64>) -> f64` (falsification only).
    pub generic: bool,
    /// `previous = j`: the function reads its previous commands
    /// `a_1..a_j` as a slice argument `prev: &[T]` before `p` (0: no slice).
    pub previous: usize,
    pub line: usize,
}

/// Most previous commands a Rust entry point may read (the affine
/// enclosure has `3 + MAX_PREVIOUS` noise symbols).
pub const MAX_PREVIOUS: usize = portcheck_float::affine::MAX_SYMBOLS - 3;

impl Controller {
    /// Line of a table entry in the manifest, for error messages.
    pub fn at(&self, line: usize) -> String {
        format!("{}:{line}", self.manifest.display())
    }

    pub fn role(&self, role: &Role) -> Option<&RoleMap> {
        self.roles.iter().find(|r| &r.role == role)
    }

    /// Highest `a_j` the controller reads (0 if none).
    pub fn reads_previous(&self) -> usize {
        self.roles
            .iter()
            .filter_map(|r| match r.role {
                Role::State(i) if i >= 3 => Some(i - 2),
                _ => None,
            })
            .max()
            .unwrap_or(0)
    }

    /// Every parameter combination for one class, in a deterministic order.
    pub fn combinations(&self, class: ObjectClass) -> Vec<Params> {
        let mut out = vec![Params {
            v_d: DEFAULT_V_D,
            t_hd: DEFAULT_T_HD,
            class,
            extra: BTreeMap::new(),
        }];
        for (name, values) in &self.params {
            let mut next = Vec::with_capacity(out.len() * values.len());
            for p in &out {
                for &x in values {
                    let mut q = p.clone();
                    match name.as_str() {
                        "v_d" => q.v_d = x,
                        "t_hd" => q.t_hd = x,
                        _ => {
                            q.extra.insert(name.clone(), x);
                        }
                    }
                    next.push(q);
                }
            }
            out = next;
        }
        out
    }
}

#[derive(Deserialize)]
struct Manifest {
    package: Option<ManifestPackage>,
}
#[derive(Deserialize)]
struct ManifestPackage {
    metadata: Option<ManifestMetadata>,
}
#[derive(Deserialize)]
struct ManifestMetadata {
    portcheck: Option<Spanned<RawTable>>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum DefineValue {
    Str(String),
    Int(i64),
    Bool(bool),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct RawRust {
    function: Spanned<String>,
    #[serde(default = "yes")]
    generic: bool,
    #[serde(default)]
    previous: Option<Spanned<i64>>,
}

fn yes() -> bool {
    true
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct RawTable {
    entry: Option<Spanned<String>>,
    header: Option<Spanned<String>>,
    #[serde(default)]
    sources: Vec<Spanned<String>>,
    #[serde(default)]
    include_dirs: Vec<Spanned<String>>,
    #[serde(default)]
    defines: BTreeMap<String, Spanned<DefineValue>>,
    #[serde(default)]
    supervisors: Vec<Spanned<String>>,
    vhc: Spanned<Vec<Spanned<String>>>,
    #[serde(default)]
    classes: Option<Vec<Spanned<String>>>,
    timeout_s: Option<Spanned<f64>>,
    tolerance: Option<Spanned<f64>>,
    roles: Option<Spanned<BTreeMap<String, Spanned<String>>>>,
    rust: Option<Spanned<RawRust>>,
    #[serde(default)]
    class_values: BTreeMap<String, Spanned<i64>>,
    #[serde(default)]
    params: BTreeMap<String, Spanned<Vec<f64>>>,
    network: Option<toml::Value>,
    #[serde(default)]
    gate: GatePolicy,
}

/// Which packages to check.
#[derive(Debug, Default, Clone)]
pub struct Selection {
    pub manifest_path: Option<PathBuf>,
    pub packages: Vec<String>,
    /// Every workspace member with a portcheck table, even from a package root.
    pub workspace: bool,
    /// Where builds and portcheck's files go (`--target-dir`); else cargo's target directory.
    pub target_dir: Option<PathBuf>,
}

/// Find the controller packages of a workspace and read their tables.
pub fn discover(sel: &Selection) -> Result<Vec<Controller>, MetadataError> {
    let mut cmd = cargo_metadata::MetadataCommand::new();
    cmd.no_deps();
    if let Some(cargo) = std::env::var_os("CARGO") {
        cmd.cargo_path(cargo);
    }
    if let Some(m) = &sel.manifest_path {
        cmd.manifest_path(m);
    }
    let manifest = sel
        .manifest_path
        .as_ref()
        .map(|p| p.display().to_string())
        .unwrap_or_else(|| "the current directory".into());
    let meta = cmd.exec().map_err(|e| MetadataError::Cargo {
        manifest,
        message: match e {
            cargo_metadata::Error::CargoMetadata { stderr } => stderr.trim().replace('\n', " "),
            other => other.to_string(),
        },
    })?;
    let members = meta.workspace_packages();
    let chosen: Vec<&cargo_metadata::Package> = if !sel.packages.is_empty() {
        let mut v = Vec::new();
        for name in &sel.packages {
            match members.iter().find(|p| p.name.as_str() == name) {
                Some(p) => v.push(*p),
                None => {
                    let names: Vec<&str> = members.iter().map(|p| p.name.as_str()).collect();
                    return Err(MetadataError::Selection(format!(
                        "package `{name}` is not a member of the workspace at {}; members are: {}",
                        meta.workspace_root,
                        names.join(", ")
                    )));
                }
            }
        }
        v
    } else if let (Some(current), false) = (current_package(sel, &members), sel.workspace) {
        // Like cargo: in a member's directory (or with its manifest), that member.
        vec![current]
    } else {
        let v: Vec<_> = members
            .iter()
            .copied()
            .filter(|p| p.metadata.get("portcheck").is_some())
            .collect();
        if v.is_empty() {
            return Err(MetadataError::Selection(format!(
                "no member of the workspace at {} has a [package.metadata.portcheck] table; add one to the \
                 controller crate's Cargo.toml (see `cargo portcheck docs metadata`) or select a package with --manifest-path",
                meta.workspace_root
            )));
        }
        v
    };
    let target = match &sel.target_dir {
        // Relative to the current directory, as cargo reads it.
        Some(dir) => std::path::absolute(dir).unwrap_or_else(|_| dir.clone()),
        None => meta.target_directory.as_std_path().to_path_buf(),
    };
    chosen
        .into_iter()
        .map(|p| {
            let mut c = read(p.name.as_str(), p.manifest_path.as_std_path())?;
            c.target_dir = target.clone();
            Ok(c)
        })
        .collect()
}

/// The member whose manifest is the one cargo would use here: `--manifest-path`,
/// else the nearest `Cargo.toml` above the current directory.
fn current_package<'a>(
    sel: &Selection,
    members: &[&'a cargo_metadata::Package],
) -> Option<&'a cargo_metadata::Package> {
    let manifest = match &sel.manifest_path {
        Some(m) => m.clone(),
        None => {
            let cwd = std::env::current_dir().ok()?;
            cwd.ancestors()
                .map(|d| d.join("Cargo.toml"))
                .find(|m| m.is_file())?
        }
    };
    let manifest = manifest.canonicalize().ok()?;
    members.iter().copied().find(|p| {
        p.manifest_path
            .as_std_path()
            .canonicalize()
            .is_ok_and(|m| m == manifest)
    })
}

/// Byte offset to line number.
fn line_of(text: &str, span: Range<usize>) -> usize {
    text[..span.start.min(text.len())].matches('\n').count() + 1
}

/// Read and validate the portcheck table of one manifest.
pub fn read(package: &str, manifest: &Path) -> Result<Controller, MetadataError> {
    let text = std::fs::read_to_string(manifest).map_err(|source| ConfigError::Io {
        path: manifest.to_path_buf(),
        source,
    })?;
    parse(package, manifest, &text)
}

pub fn parse(package: &str, manifest: &Path, text: &str) -> Result<Controller, MetadataError> {
    let err = |span: Range<usize>, message: String| {
        MetadataError::from(ConfigError::Invalid {
            path: manifest.to_path_buf(),
            line: line_of(text, span),
            message,
        })
    };
    let raw: Manifest = toml::from_str(text).map_err(|e| {
        err(
            e.span().unwrap_or(0..0),
            format!(
                "in [package.metadata.portcheck]: {}; see `cargo portcheck docs metadata` for the table format",
                e.message().trim()
            ),
        )
    })?;
    let Some(table) = raw
        .package
        .and_then(|p| p.metadata)
        .and_then(|m| m.portcheck)
    else {
        return Err(ConfigError::Invalid {
            path: manifest.to_path_buf(),
            line: 1,
            message: format!(
                "package `{package}` has no [package.metadata.portcheck] table, so there is nothing to check; add one \
                 naming the C entry point, its header and sources, the role of each argument and the VHC files \
                 (see `cargo portcheck docs metadata`), or select the controller crate with --manifest-path/--package"
            ),
        }
.into());
    };
    let table_span = table.span();
    let t = table.into_inner();
    let dir = manifest.parent().unwrap_or(Path::new(".")).to_path_buf();
    let dir = dir.canonicalize().unwrap_or(dir);

    let rust = match &t.rust {
        Some(r) => Some(RustEntry {
            line: line_of(text, r.get_ref().function.span()),
            ..rust_entry(package, r.get_ref(), &t, &err)?
        }),
        None => None,
    };
    let (entry, entry_span) = match (&t.entry, &rust) {
        (_, Some(r)) => (r.function.clone(), t.rust.as_ref().map(|r| r.span()).unwrap_or(0..0)),
        (Some(e), None) => (e.get_ref().clone(), e.span()),
        (None, None) => {
            return Err(err(
                table_span,
                "missing field `entry`: name the C function to check, or give a Rust entry point under \
                 [package.metadata.portcheck.rust] (see `cargo portcheck docs metadata`)"
                    .into(),
            ))
        }
    };
    if rust.is_none() && !is_identifier(&entry) {
        return Err(err(
            entry_span.clone(),
            format!("field `entry`: {entry:?} is not a C identifier; name the C function to check"),
        ));
    }
    let empty_roles = Spanned::new(table_span.clone(), BTreeMap::new());
    let t_roles = match (&t.roles, &rust) {
        (Some(r), _) => r,
        (None, Some(_)) => &empty_roles,
        (None, None) => return Err(err(
            table_span.clone(),
            "missing table [package.metadata.portcheck.roles]: map v, v_T, h and command to the C \
                 function's arguments (see `cargo portcheck docs metadata`)"
                .into(),
        )),
    };
    let path_field = |field: &str,
                      s: &Spanned<String>,
                      must_exist: bool|
     -> Result<PathBuf, MetadataError> {
        let p = dir.join(s.get_ref());
        if must_exist && !p.exists() {
            return Err(err(
                s.span(),
                format!("field `{field}`: {} does not exist (paths are relative to the crate directory {})", p.display(), dir.display()),
            ));
        }
        // Paths go into `#include` lines and compiler arguments: keep them plain.
        if p.to_str()
            .is_none_or(|q| q.chars().any(|c| c == '"' || c == '\\' || c.is_control()))
        {
            return Err(err(s.span(), format!("field `{field}`: {:?} contains a quote, backslash or control character; rename it", s.get_ref())));
        }
        Ok(p.canonicalize().unwrap_or(p))
    };
    let header = match (&t.header, &rust) {
        (Some(h), None) => path_field("header", h, true)?,
        (None, Some(_)) => PathBuf::new(),
        (None, None) => {
            return Err(err(
                table_span.clone(),
                "missing field `header`: name the C header that declares the entry point".into(),
            ))
        }
        (Some(_), Some(_)) => unreachable!("rejected by rust_entry"),
    };
    let sources = t
        .sources
        .iter()
        .map(|s| path_field("sources", s, true))
        .collect::<Result<Vec<_>, _>>()?;
    let include_dirs = t
        .include_dirs
        .iter()
        .map(|s| path_field("include-dirs", s, true))
        .collect::<Result<Vec<_>, _>>()?;
    let mut supervisors = Vec::new();
    for s in &t.supervisors {
        let p = path_field("supervisors", s, true)?;
        if !sources.contains(&p) {
            return Err(err(
                s.span(),
                format!(
                    "field `supervisors`: {:?} is not among `sources`; a supervisor the controller calls is compiled \
                     with it: add it to `sources` too",
                    s.get_ref()
                ),
            ));
        }
        supervisors.push(p);
    }
    let vhc = t
        .vhc
        .get_ref()
        .iter()
        .map(|s| path_field("vhc", s, true))
        .collect::<Result<Vec<_>, _>>()?;
    if vhc.is_empty() {
        return Err(err(
            t.vhc.span(),
            "field `vhc`: the list is empty; name at least one VHC file".into(),
        ));
    }
    let mut defines = Vec::new();
    for (name, value) in &t.defines {
        if !is_identifier(name) {
            return Err(err(
                value.span(),
                format!("field `defines`: {name:?} is not a C identifier"),
            ));
        }
        if let Some(why) = super::reserved::reserved_define(name) {
            return Err(err(value.span(), format!("field `defines.{name}`: {why}")));
        }
        if let DefineValue::Str(s) = value.get_ref() {
            if let Some(id) = super::reserved::reserved_in(s) {
                return Err(err(
                    value.span(),
                    format!(
                        "field `defines.{name}`: the value uses `{id}`, a name that belongs to CBMC or \
                         portcheck's harness; remove it"
                    ),
                ));
            }
        }
        let v = match value.get_ref() {
            DefineValue::Str(s) => {
                if s.chars().any(|c| c.is_control()) {
                    return Err(err(
                        value.span(),
                        format!("field `defines.{name}`: the value contains a control character"),
                    ));
                }
                Some(s.clone())
            }
            DefineValue::Int(i) => Some(i.to_string()),
            DefineValue::Bool(true) => None,
            DefineValue::Bool(false) => continue,
        };
        defines.push((name.clone(), v));
    }
    let classes = match &t.classes {
        None => vec![ObjectClass::Car],
        Some(list) => {
            let mut v = Vec::new();
            for c in list {
                let class = ObjectClass::parse(c.get_ref()).ok_or_else(|| {
                    err(c.span(), format!("field `classes`: unknown object class {:?}; expected \"car\" or \"pedestrian\"", c.get_ref()))
                })?;
                if !v.contains(&class) {
                    v.push(class);
                }
            }
            if v.is_empty() {
                return Err(err(
                    t_roles.span(),
                    "field `classes`: the list is empty; omit it for [\"car\"]".into(),
                ));
            }
            v
        }
    };
    let positive = |field: &str, v: &Option<Spanned<f64>>| -> Result<Option<f64>, MetadataError> {
        match v {
            Some(s) if !(s.get_ref().is_finite() && *s.get_ref() > 0.0) => Err(err(
                s.span(),
                format!(
                    "field `{field}`: must be a positive number, got {}",
                    s.get_ref()
                ),
            )),
            Some(s) => Ok(Some(*s.get_ref())),
            None => Ok(None),
        }
    };
    let timeout_s = positive("timeout-s", &t.timeout_s)?;
    let tolerance = match &t.tolerance {
        Some(s) if !(s.get_ref().is_finite() && *s.get_ref() >= 0.0) => {
            return Err(err(
                s.span(),
                format!(
                    "field `tolerance`: must be a number >= 0, got {}",
                    s.get_ref()
                ),
            ))
        }
        other => other.as_ref().map(|s| *s.get_ref()),
    };

    // Parameters: unit in the key name, converted to SI.
    let mut params: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for (key, values) in &t.params {
        let (name, scale) = param_name(key);
        if !is_identifier(name) {
            return Err(err(
                values.span(),
                format!("field `params.{key}`: {name:?} is not an identifier"),
            ));
        }
        if values.get_ref().is_empty() || values.get_ref().iter().any(|x| !x.is_finite()) {
            return Err(err(
                values.span(),
                format!("field `params.{key}`: give a non-empty list of finite numbers"),
            ));
        }
        if params
            .insert(
                name.to_string(),
                values.get_ref().iter().map(|x| x * scale).collect(),
            )
            .is_some()
        {
            return Err(err(values.span(), format!("field `params.{key}`: parameter `{name}` is given twice (with different units)")));
        }
    }

    let mut roles = Vec::new();
    if rust.is_some() {
        // The signature is fixed: nothing to map.
    } else {
        for (key, value) in t_roles.get_ref() {
            let line = line_of(text, value.span());
            let role = match key.as_str() {
            "v" => Role::State(0),
            "v_T" => Role::State(1),
            "h" => Role::State(2),
            "v_d" => Role::VD,
            "t_hd" => Role::THd,
            "class" => Role::Class,
            "command" => Role::Command,
            k if k.strip_prefix("a_").and_then(|j| j.parse::<usize>().ok()).is_some_and(|j| j >= 1) => {
                Role::State(2 + k[2..].parse::<usize>().unwrap())
            }
            k if params.contains_key(k) => Role::Extra(k.to_string()),
            k => {
                return Err(err(
                    value.span(),
                    format!(
                        "field `roles.{k}`: unknown role; roles are v, v_T, h, v_d, t_hd, class, command, a_1..a_k, \
                         or the name of a parameter from [package.metadata.portcheck.params]"
                    ),
                ))
            }
        };
            let target = Target::parse(value.get_ref()).ok_or_else(|| {
            err(
                value.span(),
                format!(
                    "field `roles.{key}`: {:?} is not an argument name or `argument.field` made of C identifiers{}",
                    value.get_ref(),
                    if role == Role::Command { " (or `return`)" } else { "" }
                ),
            )
        })?;
            if target == Target::Return && role != Role::Command {
                return Err(err(
                    value.span(),
                    format!("field `roles.{key}`: only `command` can be `return`"),
                ));
            }
            roles.push(RoleMap {
                key: key.clone(),
                role,
                target,
                line,
            });
        }
    }
    for (key, required) in [
        ("v", Role::State(0)),
        ("v_T", Role::State(1)),
        ("h", Role::State(2)),
        ("command", Role::Command),
    ] {
        if rust.is_none() && !roles.iter().any(|r| r.role == required) {
            return Err(err(
                t_roles.span(),
                format!("[package.metadata.portcheck.roles] has no `{key}`: map it to the argument (or `argument.field`) that carries it"),
            ));
        }
    }
    // A parameter the controller takes must have values.
    for (r, name) in [(Role::VD, "v_d"), (Role::THd, "t_hd")] {
        if let Some(m) = roles.iter().find(|m| m.role == r) {
            if !params.contains_key(name) {
                return Err(ConfigError::Invalid {
                    path: manifest.to_path_buf(),
                    line: m.line,
                    message: format!(
                        "role `{name}` is mapped to `{}` but [package.metadata.portcheck.params] gives no values for it; \
                         add e.g. `{}`",
                        m.target,
                        if name == "v_d" { "v_d_kmh = [130.0]" } else { "t_hd_s = [1.8]" }
                    ),
                }
.into());
            }
        }
    }
    for (name, values) in &params {
        let known = matches!(name.as_str(), "v_d" | "t_hd");
        if !known && rust.is_some() {
            return Err(err(
                t.params.get(name).map(|s| s.span()).unwrap_or(0..0),
                format!(
                    "parameter `{name}`: a Rust entry point receives only v_d, t_hd and the class \
                     (portcheck_float::Params); remove it or read it from a constant in the crate"
                ),
            ));
        }
        if !known && !roles.iter().any(|r| r.role == Role::Extra(name.clone())) {
            return Err(err(
                t.params.get(name).or_else(|| t.params.values().next()).map(|s| s.span()).unwrap_or(0..0),
                format!("parameter `{name}` ({} values) is fed to no argument: add `{name} = \"argument\"` under roles, or remove it", values.len()),
            ));
        }
    }
    let mut class_values = BTreeMap::from([(ObjectClass::Car, 0), (ObjectClass::Pedestrian, 1)]);
    for (key, v) in &t.class_values {
        let class = ObjectClass::parse(key).ok_or_else(|| {
            err(
                v.span(),
                format!(
                    "field `class-values.{key}`: unknown object class; expected car or pedestrian"
                ),
            )
        })?;
        class_values.insert(class, *v.get_ref());
    }
    let name: String = package
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    let name = if name.starts_with(|c: char| c.is_ascii_digit()) {
        format!("c_{name}")
    } else {
        name
    };
    let name: String = name.chars().take(64).collect();
    Ok(Controller {
        package: package.to_string(),
        name,
        manifest: manifest.to_path_buf(),
        target_dir: dir.join("target"),
        dir,
        entry,
        entry_line: line_of(text, entry_span),
        header,
        sources,
        include_dirs,
        defines,
        supervisors,
        vhc,
        classes,
        timeout_s,
        tolerance,
        roles,
        class_values,
        params,
        network: t
            .network
            .map(|v| serde_json::to_value(v).expect("TOML values are JSON values")),
        rust,
        gate: t.gate.clone(),
    })
}

/// Validate `[package.metadata.portcheck.rust]`: a path of Rust identifiers
/// starting with the library crate's name, and no C fields beside it.
fn rust_entry(
    package: &str,
    r: &RawRust,
    t: &RawTable,
    err: &dyn Fn(Range<usize>, String) -> MetadataError,
) -> Result<RustEntry, MetadataError> {
    let f = r.function.get_ref();
    let segments: Vec<&str> = f.split("::").collect();
    let lib = package.replace('-', "_");
    let ok = segments.len() >= 2
        && segments
            .iter()
            .all(|s| is_identifier(s) && !crate::controller::ident::is_keyword(s));
    if !ok || segments[0] != lib {
        return Err(err(
            r.function.span(),
            format!(
                "field `rust.function`: {f:?} is not a path to a function of this crate; write it as \
                 \"{lib}::function\" (or \"{lib}::module::function\"), Rust identifiers separated by `::`"
            ),
        ));
    }
    let c_fields: [(&str, bool); 7] = [
        ("entry", t.entry.is_some()),
        ("header", t.header.is_some()),
        ("sources", !t.sources.is_empty()),
        ("include-dirs", !t.include_dirs.is_empty()),
        ("defines", !t.defines.is_empty()),
        ("roles", t.roles.is_some()),
        ("supervisors", !t.supervisors.is_empty()),
    ];
    if let Some((field, _)) = c_fields.iter().find(|(_, given)| *given) {
        return Err(err(
            r.function.span(),
            format!(
                "field `{field}` belongs to a C entry point, but this table also has [package.metadata.portcheck.rust]; \
                 a Rust entry point has a fixed signature (`cargo portcheck docs metadata`): remove `{field}` or the rust table"
            ),
        ));
    }
    if t.network.is_some() {
        return Err(err(
            r.function.span(),
            "a crate has either a network table or a Rust entry point, not both".into(),
        ));
    }
    let previous = match &r.previous {
        None => 0,
        Some(p) => {
            let j = *p.get_ref();
            if !(0..=MAX_PREVIOUS as i64).contains(&j) {
                return Err(err(
                    p.span(),
                    format!(
                        "field `rust.previous`: {j} is not a number of previous commands; give 1..={MAX_PREVIOUS} \
                         (the function then takes `prev: &[T]` with a_1..a_j before `p`), or remove the field"
                    ),
                ));
            }
            j as usize
        }
    };
    Ok(RustEntry {
        function: f.clone(),
        generic: r.generic,
        previous,
        line: 0,
    })
}

/// Split a parameter key into its name and the factor to SI (`v_d_kmh` -> (`v_d`, 1/3.6)).
pub fn param_name(key: &str) -> (&str, f64) {
    for (suffix, scale) in [
        ("_kmh", 1.0 / 3.6),
        ("_mps2", 1.0),
        ("_mps", 1.0),
        ("_s", 1.0),
        ("_m", 1.0),
    ] {
        if let Some(name) = key.strip_suffix(suffix) {
            if !name.is_empty() {
                return (name, scale);
            }
        }
    }
    (key, 1.0)
}

#[cfg(test)]
mod tests;
