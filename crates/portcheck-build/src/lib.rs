//! Build-script support for controller crates checked by `cargo portcheck`.
//!
//! * [`c_library`]: the crate's C library compiled from the same
//!   `[package.metadata.portcheck]` table (sources, include dirs, defines)
//!   that portcheck checks, with the same floating-point flags, so the
//!   library that ships is the one that was checked.
//! * [`libclang`]: the libclang that bindgen loads, provisioned without root
//!   into a private prefix ([`prefix`]) and found automatically.

pub mod c_library;
pub mod libclang;
pub mod prefix;
