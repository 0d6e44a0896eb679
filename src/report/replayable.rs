//! A job's controller as the reports run it again: what the plan of the
//! job provides (model, safe set, code, work directory), without the plan
//! itself, so reports stay below the run stage.

use crate::config::model::Model;
use crate::config::vhc::Vhc;
use crate::consequence::native::Code;
use crate::controller::{CUnit, Params};
use crate::safeset::union::Reach;
use crate::safeset::SafeSet;
use std::path::Path;

/// One planned job, borrowed for a replay or a closed-loop run.
#[derive(Clone, Copy)]
pub struct Replayable<'a> {
    pub controller: &'a str,
    pub vhc: &'a Vhc,
    pub params: &'a Params,
    pub model: &'a Model,
    /// `S`, or the first piece of a union (`reach`).
    pub set: &'a SafeSet,
    pub reach: &'a Reach,
    pub code: Code<'a>,
    /// Where the replay builds go.
    pub work_dir: &'a Path,
}

impl Replayable<'_> {
    /// The C unit of the job, if its code is C.
    pub fn c_unit(&self) -> Option<&CUnit> {
        match self.code {
            Code::C(unit) => Some(unit),
            Code::Rust(..) => None,
        }
    }
}
