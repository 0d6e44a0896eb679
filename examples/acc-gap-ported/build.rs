//! Compile the conventional ACC of acc-gap and the vhc1 supervisor from the
//! metadata table portcheck checks.

fn main() {
    portcheck_build::c_library::compile("acc_gap_ported");
}
