//! Reports: the renderings of a run's results document
//! ([`crate::results`]) for a person ([`human`], [`html`], [`explain`]) and
//! for CI ([`junit`], [`sarif`]), with the replayed [`trajectory`] plots of a job's
//! controller ([`replayable`]).

pub mod explain;
pub mod html;
pub mod human;
pub mod junit;
pub mod replayable;
pub mod sarif;
pub mod trajectory;
