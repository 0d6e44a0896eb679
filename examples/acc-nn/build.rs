//! Compile the generated network deployment code from the metadata table
//! portcheck checks, once it exists.

use std::path::Path;

fn main() {
    println!("cargo:rerun-if-changed=c");
    println!("cargo::rustc-check-cfg=cfg(acc_nn_deployed)");
    // The C is generated from nn/weights.json (PORTCHECK_BLESS=1 cargo test
    // --test network_deploy); before the network is trained there is none.
    if Path::new("c/acc_nn_command.c").exists() && Path::new("c/nn_weights.h").exists() {
        portcheck_build::c_library::compile("acc_nn");
        println!("cargo:rustc-cfg=acc_nn_deployed");
    }
}
