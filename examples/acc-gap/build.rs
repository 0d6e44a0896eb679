//! Compile the C controller and generate its Rust bindings from the header,
//! the way a production C controller is wrapped.

use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-changed=c/acc.h");
    println!("cargo:rerun-if-changed=c/acc.c");
    cc::Build::new()
        .file("c/acc.c")
        .include("c")
        .warnings(true)
        .extra_warnings(true)
        .compile("acc_gap");
    let bindings = bindgen::Builder::default()
        .header("c/acc.h")
        .allowlist_function("acc_step")
        .allowlist_var("ACC_A_.*")
        .generate()
        .expect("bindgen could not parse c/acc.h");
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    bindings
        .write_to_file(out.join("bindings.rs"))
        .expect("cannot write bindings.rs");
}
