//! A run: the plan of jobs ([`plan`]), the engine per job ([`engine`]), the
//! parallel session ([`session`]), the verdict cache ([`cache`]) and CI
//! sharding ([`shard`]).

pub mod cache;
pub mod engine;
pub mod pieces;
pub mod plan;
pub mod session;
pub mod shard;
