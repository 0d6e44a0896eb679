//! LP
