//! `cargo portcheck supervisor`: a runtime safety filter from a VHC's safe set.

use super::super::args::{Global, SupLang, SupervisorArgs};
use crate::controller::metadata;
use anyhow::{bail, Context, Result};
use portcheck_results::verdict::exit;
use std::path::PathBuf;

pub fn run(g: &Global, a: SupervisorArgs) -> Result<i32> {
    use crate::supervisor::{Lang, Supervisor};
    let file = find_vhc(g, &a.vhc)?;
    let vhc_file = crate::config::vhc::load(&file)?;
    let v = vhc_file.class(a.class).with_context(|| {
        format!(
            "{}: VHC {} has no `{}` class; pass --class with one it defines",
            file.display(),
            vhc_file.name,
            a.class
        )
    })?;
    let set_path = crate::safeset::beside(&file, &v.name, v.class);
    let union = crate::safeset::union::SafeUnion::load(&set_path)
        .and_then(|u| u.set.matches(&set_path, v).map(|()| u))
        .with_context(|| {
            format!(
                "no usable safe set for ({}, {}); compute it with `cargo portcheck rcis {}`",
                v.name,
                v.class,
                file.display()
            )
        })?;
    let model = crate::config::model::Model::new(v);
    let sup = Supervisor::reaching(&model, &union.set, &union.reach(), a.margin)?;
    let lang = match a.lang {
        SupLang::C => Lang::C,
        SupLang::Rust => Lang::Rust,
        SupLang::RustGeneric => Lang::RustGeneric,
    };
    let dir = a
        .out
        .unwrap_or_else(|| PathBuf::from("target/portcheck/supervisor"));
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let (u, l, s) = sup.kept();
    for (name, text) in sup.render(lang)? {
        let p = dir.join(name);
        std::fs::write(&p, text).with_context(|| format!("cannot write {}", p.display()))?;
        if !g.quiet {
            println!("{}", p.display());
        }
    }
    if !g.quiet {
        eprintln!(
            "supervisor for ({}, {}) from {}: {} rows of S in {} piece(s), {u} upper / {l} lower / {s} state-only lifted \
             rows kept of {}",
            v.name,
            v.class,
            set_path.display(),
            union.pieces.iter().map(|p| p.a.len()).sum::<usize>(),
            union.pieces.len(),
            sup.lifted_rows()
        );
    }
    Ok(exit::SAFE)
}

/// A VHC file by path, by name among the selected crates' VHC files, or as `vhc/NAME.toml`.
fn find_vhc(g: &Global, name: &str) -> Result<PathBuf> {
    let p = PathBuf::from(name);
    if p.is_file() {
        return Ok(p);
    }
    if !crate::config::vhc::is_identifier(name) {
        bail!("--vhc {name:?}: no such file, and not a VHC name (a C identifier)");
    }
    let mut tried = Vec::new();
    if let Ok(crates) = metadata::discover(&g.selection()) {
        for c in crates {
            for f in c.vhc {
                if f.file_stem().is_some_and(|s| s == name) {
                    return Ok(f);
                }
                tried.push(f.display().to_string());
            }
        }
    }
    let local = PathBuf::from("vhc").join(format!("{name}.toml"));
    if local.is_file() {
        return Ok(local);
    }
    tried.push(local.display().to_string());
    bail!(
        "no VHC file for `{name}` (looked at: {}); pass the file: --vhc path/to/{name}.toml",
        tried.join(", ")
    )
}
