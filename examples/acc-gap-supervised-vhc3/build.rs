//! Compile the conventional ACC of acc-gap and the generated vhc3 supervisor.

fn main() {
    for f in [
        "c/acc_supervised_k2.c",
        "c/acc_supervised_k2.h",
        "c/sup_vhc3_car.c",
        "c/sup_vhc3_car.h",
        "../acc-gap/c/acc.c",
        "../acc-gap/c/acc.h",
    ] {
        println!("cargo:rerun-if-changed={f}");
    }
    cc::Build::new()
        .file("c/acc_supervised_k2.c")
        .file("c/sup_vhc3_car.c")
        .file("../acc-gap/c/acc.c")
        .include("c")
        .include("../acc-gap/c")
        // The doubles portcheck checked: no fused multiply-add.
        .flag_if_supported("-ffp-contract=off")
        .warnings(true)
        .extra_warnings(true)
        .compile("acc_gap_supervised_vhc3");
}
