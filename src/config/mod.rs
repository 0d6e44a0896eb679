//! Configuration: the VHC file ([`vhc`]) and the discrete-time model built
//! from it ([`model`]). Everything else reads these; they read nothing of ours.

pub mod model;
pub mod vhc;
