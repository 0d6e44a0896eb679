//! The supervised ACC's C code without its supervisor contract
//! (`examples/acc-gap-supervised` and `-vhc3` with the `supervisors`
//! metadata key deleted, in a temporary copy): the plan sees an ordinary
//! controller, and the goto evaluator proves it SAFE from its own goto
//! program (the generated filter is straight-line code over local arrays
//! and pointers to locals), with the run-time checks by the real CBMC.

use portcheck::cbmc::Cbmc;
use portcheck::check::CheckOptions;
use portcheck::controller::metadata::{self, Selection};
use portcheck::goto::ENGINE_GOTO;
use portcheck::run::plan::{self, Filter};
use portcheck_results::verdict::Verdict;
use std::path::{Path, PathBuf};
use std::time::Duration;

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &to.join(e.file_name()));
        } else {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

/// A copy of `examples/<example>` (with `examples/acc-gap/c` and `vhc/`
/// beside it, as the metadata names them) whose manifest has no
/// `supervisors` key; the manifest path of the copy.
fn without_contract(example: &str, root: &Path) -> PathBuf {
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let dst = root.join("examples").join(example);
    copy_dir(&repo.join("examples").join(example), &dst);
    copy_dir(
        &repo.join("examples/acc-gap/c"),
        &root.join("examples/acc-gap/c"),
    );
    copy_dir(&repo.join("vhc"), &root.join("vhc"));
    let manifest = dst.join("Cargo.toml");
    let text = std::fs::read_to_string(&manifest).unwrap();
    assert!(
        text.contains("\nsupervisors = ["),
        "{example}: the key to delete"
    );
    let build = toml::Value::String(repo.join("crates/portcheck-build").display().to_string());
    let text: String = text
        .lines()
        .filter(|l| !l.starts_with("supervisors = ") && !l.starts_with("license.workspace"))
        .map(|l| match l {
            "edition.workspace = true" => "edition = \"2021\"".to_string(),
            l if l.starts_with("portcheck-build = ") => {
                format!("portcheck-build = {{ path = {build} }}")
            }
            l => l.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(&manifest, format!("{text}\n[workspace]\n")).unwrap();
    manifest
}

fn options(tag: &str) -> CheckOptions {
    CheckOptions {
        cbmc: Cbmc::locate().expect("CBMC is installed (bash .ci/install-cbmc.sh)"),
        timeout: Duration::from_secs(300),
        threads: 2,
        unwind: 64,
        solver: None,
        tol: 1e-9,
        falsify_samples: 2000,
        work_dir: PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(tag),
    }
}

/// The job of the copy on `vhc` (car), checked by the engine of C jobs.
fn check(example: &str, vhc: &str) -> portcheck::check::JobResult {
    let root = tempfile::tempdir().unwrap();
    let manifest = without_contract(example, root.path());
    let c = metadata::discover(&Selection {
        manifest_path: Some(manifest),
        packages: vec![],
        workspace: false,
        target_dir: None,
    })
    .unwrap();
    let p = plan::plan(
        &c,
        &Filter {
            vhc: vec![vhc.into()],
            class: Some(portcheck::config::vhc::ObjectClass::Car),
        },
    )
    .unwrap()
    .remove(0);
    assert!(p.subject.supervisor().is_none(), "{example}: no contract");
    let job = portcheck::check::Job {
        unit: p.subject.c_unit().unwrap().clone(),
        model: p.model.clone(),
        set: p.set.clone(),
        params: p.params.clone(),
        supervisor: None,
    };
    let r = portcheck::goto::check(&job, &options(&format!("goto-sup-{vhc}")), &|m| {
        eprintln!("[{vhc}] {m}")
    });
    eprintln!(
        "{example} on {vhc}: {} in {:.1} s",
        r.verdict.label(),
        r.seconds
    );
    r
}

fn assert_safe(example: &str, vhc: &str) {
    let r = check(example, vhc);
    assert_eq!(r.verdict, Verdict::Safe, "{vhc}: {:?}", r.notes);
    assert!(
        r.notes.iter().any(|n| n.contains(ENGINE_GOTO)),
        "{vhc}: {:?}",
        r.notes
    );
}

#[test]
fn supervised_code_without_contract_is_safe_on_vhc1() {
    assert_safe("acc-gap-supervised", "vhc1");
}

#[test]
fn supervised_code_without_contract_is_safe_on_vhc2() {
    assert_safe("acc-gap-supervised", "vhc2");
}

#[test]
fn supervised_code_without_contract_is_safe_on_vhc3() {
    assert_safe("acc-gap-supervised-vhc3", "vhc3");
}
