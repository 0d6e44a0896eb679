//! Geometry: linear programs ([`lp`]), polytopes ([`polytope`]), the
//! admissible sets of the model ([`admissible`]), what a safe-set row
//! protects ([`label`]), polytope-in-union ([`union`]), where a checked
//! command must take the state ([`target`]) and 2-D slices for plots
//! ([`slice`]).

pub mod admissible;
pub mod label;
pub mod lp;
pub mod polytope;
pub mod slice;
pub mod target;
pub mod union;
