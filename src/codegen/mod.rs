//! Code generation shared by the engines: exact C literals ([`c_lit`]).

pub mod c_lit;
