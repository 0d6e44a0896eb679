//! Compile the C controller from the metadata table portcheck checks and
//! generate its Rust bindings from the header, the way a production C
//! controller is wrapped.

use std::path::PathBuf;

fn main() {
    portcheck_build::c_library::compile("acc_gap");
    let bindings = bindgen::Builder::default()
        .header("c/acc.h")
        .clang_args(portcheck_build::libclang::require())
        .allowlist_function("acc_step")
        .allowlist_var("ACC_A_.*")
        .generate()
        .expect("bindgen could not parse c/acc.h");
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    bindings
        .write_to_file(out.join("bindings.rs"))
        .expect("cannot write bindings.rs");
}
