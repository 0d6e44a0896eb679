//! Geometry: linear programs ([`lp`]), polytopes ([`polytope`]), the
//! admissible sets of the model ([`admissible`]), what a safe-set row
//! protects ([`label`]), polytope-in-union ([`union`]) and 2-D slices for
//! plots ([`slice`]).

pub mod admissible;
pub mod label;
pub mod lp;
pub mod polytope;
pub mod slice;
pub mod union;
