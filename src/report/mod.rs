//! Reports: the renderings of a run's results document
//! ([`crate::results`]) for a person ([`human`], [`html`], [`explain`]) and
//! for CI ([`junit`], [`sarif`]), with the replayed [`trajectory`] plots.

pub mod explain;
pub mod html;
pub mod human;
pub mod junit;
pub mod sarif;
pub mod trajectory;
