//! Where a checked controller must take the next state: the lifted rows
//! ([`Admissible`]) of a safe set that is one polytope, or of every piece of
//! a union (DESIGN.md section 3.2).
//!
//! # One polytope
//! `z+` must stay in `S` itself. Lifted rows whose command coefficient is
//! zero hold at every state of `S` whatever the command, because `S` is
//! robust controlled invariant (its certificate): the checkers skip them.
//!
//! # A union
//! The checkers cover one piece `P_i` at a time, and `z+` must lie in some
//! piece. A box of states is proved into one piece `P_j` chosen for the
//! whole box: every lifted row of `P_j` holds for the commands proved,
//! the state-only rows included (the union's certificate says that every
//! state reaches some piece, not which one). Robust into `P_j` implies
//! robust into the union, so this is sound. It is not complete: a command
//! whose successors straddle two pieces for different `(a_T, w)` is proved
//! into neither, and such a state stays undecided, never safe.
//!
//! A counterexample of a union needs one `(a_T, w)` whose `z+` lies in no
//! piece: the judge tries the four corners of the band's `(a_T, w)` box,
//! with every piece lifted for that corner ([`Disturbance::Corner`]). The
//! reported row is that of the piece `z+` misses least.

use crate::config::model::{Model, VT};
use crate::geometry::admissible::{Admissible, BandRows, Disturbance, LiftedRow, Violation};
use crate::safeset::union::Reach;
use crate::safeset::{Piece, SafeSet};

/// Whether the target is the checked polytope itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// One polytope: `S` is invariant, its state-only rows need no check.
    Itself,
    /// A union: every row of the chosen piece is checked.
    Union,
}

/// The lifted rows of every piece of a safe set.
#[derive(Debug, Clone)]
pub struct Target {
    pub kind: Kind,
    pieces: Vec<Admissible>,
    /// Per piece, its rows lifted for each of [`Disturbance::CORNERS`]
    /// (unions only: a polytope's worst case is its counterexample).
    corners: Vec<Vec<Admissible>>,
    pub a_min: f64,
    pub a_max: f64,
}

/// What a saturated command at a state does with respect to the target.
#[derive(Debug, Clone, PartialEq)]
pub enum Landing {
    /// `z+` lies in one piece for every `(a_T, w)`.
    Inside,
    /// Some piece is missed by no more than the tolerance.
    WithinTolerance { row: usize, excess: f64 },
    /// Every piece is missed for some `(a_T, w)`, but no corner of the
    /// `(a_T, w)` box puts `z+` outside all of them (unions only).
    AcrossPieces { excess: f64 },
    /// `z+` lies outside the target for the violation's `(a_T, w)`; for a
    /// union, outside every piece, `piece` the one it misses least.
    Outside {
        violation: Violation,
        piece: Option<usize>,
    },
}

impl Target {
    /// The polytope `A z <= b` as its own target.
    pub fn itself(model: &Model, a: &[Vec<f64>], b: &[f64]) -> Target {
        let adm = Admissible::new(model, a, b);
        Target {
            kind: Kind::Itself,
            a_min: adm.a_min,
            a_max: adm.a_max,
            pieces: vec![adm],
            corners: vec![],
        }
    }

    /// Where `reach` says the next state of `set` must lie.
    pub fn reaching(model: &Model, set: &SafeSet, reach: &Reach) -> Target {
        match reach {
            Reach::Itself => Target::itself(model, &set.a, &set.b),
            Reach::Union(pieces) => Target::union(model, pieces),
        }
    }

    /// The union of `pieces` (at least two).
    pub fn union(model: &Model, pieces: &[Piece]) -> Target {
        let lifted: Vec<Admissible> = pieces
            .iter()
            .map(|p| Admissible::new(model, &p.a, &p.b))
            .collect();
        let corners = pieces
            .iter()
            .map(|p| {
                Disturbance::CORNERS
                    .iter()
                    .map(|&d| Admissible::for_disturbance(model, &p.a, &p.b, d))
                    .collect()
            })
            .collect();
        Target {
            kind: Kind::Union,
            a_min: lifted[0].a_min,
            a_max: lifted[0].a_max,
            pieces: lifted,
            corners,
        }
    }

    /// The number of pieces (1 for a polytope).
    pub fn len(&self) -> usize {
        self.pieces.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pieces.is_empty()
    }

    /// Whether state-only lifted rows must be checked.
    pub fn checks_state_rows(&self) -> bool {
        self.kind == Kind::Union
    }

    /// The lead-speed bands of the model (the same for every piece), with
    /// the lifted rows of the first piece.
    pub fn bands(&self) -> &[BandRows] {
        &self.pieces[0].bands
    }

    /// The lifted rows of piece `piece` on band `band`.
    pub fn rows(&self, piece: usize, band: usize) -> &[LiftedRow] {
        &self.pieces[piece].bands[band].rows
    }

    /// The bands whose lead speeds contain `v_t`.
    pub fn bands_at(&self, v_t: f64) -> impl Iterator<Item = usize> + '_ {
        self.pieces[0].bands_at(v_t)
    }

    /// Where the saturated command `a` takes `z`, violations above `tol` real.
    pub fn landing(&self, model: &Model, z: &[f64], a: f64, tol: f64) -> Landing {
        if self.kind == Kind::Itself {
            let adm = &self.pieces[0];
            return match adm.violation(model, z, a, tol) {
                Some(violation) => Landing::Outside {
                    violation,
                    piece: None,
                },
                None => match adm.violation(model, z, a, 0.0) {
                    Some(v) => Landing::WithinTolerance {
                        row: v.row,
                        excess: v.excess,
                    },
                    None => Landing::Inside,
                },
            };
        }
        let worst: Vec<Option<Violation>> = self
            .pieces
            .iter()
            .map(|p| p.violation(model, z, a, 0.0))
            .collect();
        if worst.iter().any(Option::is_none) {
            return Landing::Inside;
        }
        if self.bands_at(z[VT]).next().is_none() {
            // A lead speed outside the ODD: every piece reports it alike.
            let violation = worst
                .into_iter()
                .flatten()
                .next()
                .expect("a union has pieces");
            return Landing::Outside {
                violation,
                piece: None,
            };
        }
        // One corner on one band at which every piece is violated.
        for b in self.bands_at(z[VT]) {
            for c in 0..Disturbance::CORNERS.len() {
                let misses: Option<Vec<Violation>> = self
                    .corners
                    .iter()
                    .map(|piece| piece[c].violation_in(b, z, a, tol))
                    .collect();
                if let Some(misses) = misses {
                    let (piece, violation) = misses
                        .into_iter()
                        .enumerate()
                        .min_by(|x, y| x.1.excess.total_cmp(&y.1.excess))
                        .expect("a union has pieces");
                    return Landing::Outside {
                        violation,
                        piece: Some(piece),
                    };
                }
            }
        }
        let least = worst
            .into_iter()
            .flatten()
            .min_by(|x, y| x.excess.total_cmp(&y.excess))
            .expect("a union has pieces");
        if least.excess <= tol {
            Landing::WithinTolerance {
                row: least.row,
                excess: least.excess,
            }
        } else {
            Landing::AcrossPieces {
                excess: least.excess,
            }
        }
    }
}
