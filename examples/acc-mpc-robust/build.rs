//! Compile the generated robust explicit MPC from the metadata table
//! portcheck checks and bind its entry point.

use std::path::PathBuf;

fn main() {
    portcheck_build::c_library::compile("acc_mpc_robust");
    let bindings = bindgen::Builder::default()
        .header("c/acc_mpc_robust.h")
        .clang_args(portcheck_build::libclang::require())
        .allowlist_function("acc_mpc_robust_step")
        .allowlist_var("ACC_MPC_ROBUST_.*")
        .generate()
        .expect("bindgen could not parse c/acc_mpc_robust.h");
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    bindings
        .write_to_file(out.join("bindings.rs"))
        .expect("cannot write bindings.rs");
}
