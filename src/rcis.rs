//! rcis
