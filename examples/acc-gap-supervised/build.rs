//! Compile the conventional ACC of acc-gap and the generated supervisors
//! from the metadata table portcheck checks.

fn main() {
    portcheck_build::c_library::compile("acc_gap_supervised");
}
