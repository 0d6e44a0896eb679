//! Compile the network deployment code from the metadata table portcheck checks.

fn main() {
    portcheck_build::c_library::compile("arch_comp_acc");
}
