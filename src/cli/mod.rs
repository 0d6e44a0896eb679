//! The command line of `cargo portcheck`.
