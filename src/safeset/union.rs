//! A safe set that is a union of polytopes (DESIGN.md section 3.2,
//! `portcheck.safeset/2` with several `pieces`), read and written whole. Its
//! certificate is [`crate::safeset::certificate::verify_pieces`].
//!
//! [`SafeSet`] stays one polytope, for the consumers that use one; they
//! refuse a union by name ([`crate::safeset::refusal`]).

use crate::safeset::{Piece, Pieces, SafeSet, SafeSetError};
use std::path::Path;

/// A safe set with all its pieces.
#[derive(Debug, Clone, PartialEq)]
pub struct SafeUnion {
    /// Every field of the file; its `a`, `b` are the first piece.
    pub set: SafeSet,
    pub pieces: Vec<Piece>,
}

impl SafeUnion {
    /// The union of `pieces` (at least one) with the other fields of `set`.
    pub fn new(mut set: SafeSet, pieces: Vec<Piece>) -> SafeUnion {
        set.a = pieces[0].a.clone();
        set.b = pieces[0].b.clone();
        SafeUnion { set, pieces }
    }

    pub fn from_json(path: &Path, text: &str) -> Result<SafeUnion, SafeSetError> {
        let (set, pieces) = SafeSet::from_json_pieces(path, text, Pieces::Any)?;
        Ok(SafeUnion { set, pieces })
    }

    pub fn load(path: &Path) -> Result<SafeUnion, SafeSetError> {
        SafeUnion::from_json(path, &super::read(path)?)
    }

    /// Where a checker or a filter must take the next state of the
    /// first piece's fields: itself for one piece, else the union.
    pub fn reach(&self) -> Reach {
        match self.pieces.len() {
            1 => Reach::Itself,
            _ => Reach::Union(self.pieces.clone()),
        }
    }

    /// Whether `z` lies in some piece, up to `tol`.
    pub fn contains(&self, z: &[f64], tol: f64) -> bool {
        self.pieces.iter().any(|p| p.excess(z) <= tol)
    }

    pub fn to_json(&self) -> String {
        self.set.to_json_with(self.pieces.clone())
    }

    /// Write the file (only with its certificate), as [`SafeSet::write`].
    pub fn write(&self, path: &Path) -> Result<(), SafeSetError> {
        crate::safeset::write_certified(path, &self.set.certificate, &self.to_json())
    }
}

/// Where a checker must take the next states of a job's set.
#[derive(Debug, Clone, PartialEq)]
pub enum Reach {
    /// The set is `S`, one polytope, and `z+` must stay in it.
    Itself,
    /// The set is one piece of this union, and `z+` must lie in some piece.
    Union(Vec<Piece>),
}

impl Reach {
    /// How far `z` is outside: the largest excess of a row of `set`
    /// (`set.violation`), or for a union the least over its pieces.
    pub fn excess(&self, set: &SafeSet, z: &[f64]) -> f64 {
        match self {
            Reach::Itself => set.violation(z).1,
            Reach::Union(pieces) => pieces
                .iter()
                .map(|p| p.excess(z))
                .fold(f64::INFINITY, f64::min),
        }
    }

    /// `set` with piece `i` of a union as its polytope.
    pub fn piece_as_set(set: &SafeSet, piece: &Piece) -> SafeSet {
        SafeSet {
            a: piece.a.clone(),
            b: piece.b.clone(),
            ..set.clone()
        }
    }
}
