//! `cargo portcheck doctor`: the state of every tool portcheck uses, with the fix.

use anyhow::{Context, Result};
use portcheck_results::verdict::exit;
use std::path::PathBuf;

pub fn run() -> Result<i32> {
    let mut ok = true;
    let (cbmc_ok, line) = crate::run::engine::doctor_cbmc();
    ok &= cbmc_ok;
    println!("cbmc:     {line}");
    let dir = tempfile_dir()?;
    match crate::controller::prototype::libclang_works(&dir) {
        Ok(()) => println!(
            "libclang: ok (bindgen reads C headers; from {})",
            portcheck_build::libclang::source().describe()
        ),
        Err(e) => {
            ok = false;
            println!("libclang: NOT usable: {e}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    let cc = crate::controller::adapter::c_compiler();
    match std::process::Command::new(&cc).arg("--version").output() {
        Ok(o) if o.status.success() => {
            let first = String::from_utf8_lossy(&o.stdout)
                .lines()
                .next()
                .unwrap_or("")
                .to_string();
            println!("cc:       ok: {} ({first})", cc.to_string_lossy());
        }
        _ => {
            ok = false;
            println!(
                "cc:       NOT found: {:?}; install a C compiler (`apt-get install gcc`) or set CC",
                cc
            );
        }
    }
    // Optional: Rust entry points are proved by the interval branch and bound without it.
    println!(
        "kani:     {}",
        if crate::rust::kani::available() {
            "found (`cargo kani`): Rust jobs the branch and bound leaves undecided also go to Kani"
        } else {
            "not found (optional): Rust entry points use the interval branch and bound only"
        }
    );
    println!(
        "{}",
        if ok {
            "everything portcheck needs is in place"
        } else {
            "some tools are missing: see above"
        }
    );
    Ok(if ok { exit::SAFE } else { exit::ERROR })
}

fn tempfile_dir() -> Result<PathBuf> {
    let d = std::env::temp_dir().join(format!("portcheck-doctor-{}", std::process::id()));
    std::fs::create_dir_all(&d).with_context(|| format!("cannot create {}", d.display()))?;
    Ok(d)
}
