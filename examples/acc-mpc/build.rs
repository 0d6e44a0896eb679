//! Compile the generated explicit MPC and bind its entry point.

use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-changed=c/acc_mpc.h");
    println!("cargo:rerun-if-changed=c/acc_mpc.c");
    cc::Build::new()
        .file("c/acc_mpc.c")
        .include("c")
        .warnings(true)
        .extra_warnings(true)
        .compile("acc_mpc");
    let bindings = bindgen::Builder::default()
        .header("c/acc_mpc.h")
        .allowlist_function("acc_mpc_step")
        .allowlist_var("ACC_MPC_.*")
        .generate()
        .expect("bindgen could not parse c/acc_mpc.h");
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    bindings
        .write_to_file(out.join("bindings.rs"))
        .expect("cannot write bindings.rs");
}
