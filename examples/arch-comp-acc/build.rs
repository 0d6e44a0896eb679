fn main() {
    println!("cargo:rerun-if-changed=c");
    cc::Build::new()
        .file("c/arch_comp_acc_command.c")
        .include("c")
        .flag_if_supported("-ffp-contract=off")
        .compile("arch_comp_acc");
}
