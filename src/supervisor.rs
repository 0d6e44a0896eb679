//! Runtime supervisors: a safety filter generated from a safe set.
//!
//! The filter takes the current state `z = [v, v_T, h, a_1..a_k]` (the
//! buffered commands are the ones the filter itself issued) and a proposed
//! command, and returns the proposed command clamped into the admissible
//! interval of [`Admissible::interval`] at `z` for the target `S` shrunk by
//! half its certified margin ([`target_rhs`]): every lead-speed band that
//! contains `v_T`, every lifted row, intersected with `[a_min, a_max]`. The
//! certificate of `S` shows this interval is never empty on `S`. When `z` is
//! outside `S` it returns the strongest braking `a_min`; a proposal that is
//! not a number gives the interval's lower end (the strongest admissible
//! braking).
//!
//! # A union of pieces
//!
//! For a set of several pieces (DESIGN.md section 3.2) each piece has its
//! own rows and lifted rows ([`SupPiece`], `z+` in that piece shrunk by half
//! the certified margin); the filter clamps into the interval of the piece
//! nearest to the proposal and falls back to `a_min` only where no piece
//! admits a command. The union's certificate gives every state of the union
//! a piece with a command, so that happens on `S` only as for one polytope
//! (below). A piece's lifted rows are evaluated at every state of the union,
//! so they are pruned on the ODD box and the band, not on the piece.
//!
//! # What is embedded
//!
//! * The rows of `S` (membership, with a tolerance [`MEMBER_REL`] far above
//!   the rounding of a dot product, so that rounding never sends a state of
//!   `S` to the fallback).
//! * Per band, the lifted rows that can matter on `S`: a lifted upper-bound
//!   row is dropped only when a rigorous LP bound ([`lp::upper_bound`]) shows
//!   that the remaining upper-bound rows imply it on `S` and the band (the
//!   minimum over the kept rows equals the minimum over all rows at every
//!   state of `S`, in real arithmetic); likewise for lower bounds and for
//!   state-only rows, which are dropped when they hold on the whole of
//!   `S` and the band. Outside `S` the filter falls back anyway. A
//!   state-only row holds on `S` with the half margin to spare (certificate);
//!   it is tested with the membership tolerance all the same.
//!
//! # The inward margin
//!
//! Each bound `(rhs - coef.z)/cmd` is moved inward by
//! `margin_rel * (|rhs| + |coef|.zmax + |cmd| a_max) / |cmd|` (zmax the ODD
//! magnitudes). The double evaluation of a bound is off by at most about
//! `(n + 3) * 2^-53` times that magnitude; the checker's row mode tightens each
//! asserted row by `1e-12` of it ([`crate::check`]). The default margin
//! [`DEFAULT_MARGIN_REL`] `= 1e-9` is three orders above the latter and six
//! above the rounding, so a clamped command is inside the exact interval
//! whatever the C compiler does with the rounding (no FMA assumed), and the
//! proof by `cargo portcheck` does not hinge on the last bits. It costs about
//! 1e-5 m/s^2 of authority. `margin_rel = 0` gives the exact interval (the
//! tests hold the generated code against [`Admissible::interval`] with it).
//!
//! Where the exact interval is thinner than the two margins, or empty by
//! less than them, the filter returns the midpoint of its bounds, and
//! `a_min` where it is empty by more. On `S` neither happens: the target
//! keeps half the certified margin (about 2e-6 m/s^2 of command on vhc1),
//! three orders above the inward margin. On a set without a robustness margin
//! both happen, at corners of `S` that the checker's falsifier finds
//! (tests/integration/supervisor_proof.rs keeps such states as tests).

use crate::check::contract::Contract;
use crate::codegen::c_lit::hexf;
use crate::config::model::{Model, VT};
use crate::geometry::admissible::{Admissible, LiftedRow};
use crate::geometry::lp;
use crate::safeset::union::Reach;
use crate::safeset::{Piece, SafeSet};
use minijinja::{context, Environment};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Default relative inward margin of every bound (module docs).
pub const DEFAULT_MARGIN_REL: f64 = 1e-9;
/// Relative tolerance of the membership test `A_i z <= b_i + tol_i`.
pub const MEMBER_REL: f64 = 1e-9;

/// Output language of a generated supervisor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lang {
    C,
    /// `f64` only, no dependencies.
    Rust,
    /// Generic over `portcheck_float::Float`: ships as `filter::<f64>`,
    /// and `cargo portcheck` proves a controller that calls it by branch
    /// and bound (docs/supervisor.md).
    RustGeneric,
}

/// One bound of the filter: `coef.z + cmd*a <= rhs` (from row `row` of `S`),
/// moved inward by `margin` (in m/s^2).
#[derive(Debug, Clone, PartialEq)]
pub struct Bound {
    pub row: usize,
    pub coef: Vec<f64>,
    pub cmd: f64,
    pub rhs: f64,
    pub margin: f64,
}

impl Bound {
    /// `coef.z - rhs`, summed in the order of [`LiftedRow::excess`].
    fn rest(&self, z: &[f64]) -> f64 {
        self.coef.iter().zip(z).map(|(c, x)| c * x).sum::<f64>() - self.rhs
    }
}

/// The lifted rows kept for one band of lead speeds.
#[derive(Debug, Clone, PartialEq)]
pub struct SupBand {
    pub v_t_lo: f64,
    pub v_t_hi: f64,
    /// `cmd > 0`: the command from above.
    pub upper: Vec<Bound>,
    /// `cmd < 0`: the command from below.
    pub lower: Vec<Bound>,
    /// `cmd = 0`: conditions on the state alone.
    pub state: Vec<Bound>,
    /// Lifted rows of the band before pruning.
    pub lifted_rows: usize,
}

/// One piece of `S` as the filter sees it: its rows (membership) and, per
/// band, the kept lifted rows that keep `z+` in it.
#[derive(Debug, Clone, PartialEq)]
pub struct SupPiece {
    /// Rows of the piece with the membership tolerance added to `b`.
    pub set_rows: Vec<(Vec<f64>, f64)>,
    pub bands: Vec<SupBand>,
}

impl SupPiece {
    /// Piece `p` of a set certified with `cert_margin`: its rows, and its
    /// lifted rows pruned on `context` (a rigorous LP bound shows a dropped
    /// row implied there by the kept ones) or, without one, on the ODD.
    fn new(
        model: &Model,
        p: &Piece,
        context: Option<&Piece>,
        cert_margin: f64,
        margin_rel: f64,
    ) -> SupPiece {
        let n = model.n;
        let v = &model.vhc;
        let zm = zmax(model);
        let amax = v.a_min.abs().max(v.a_max.abs());
        let adm = Admissible::new(model, &p.a, &piece_rhs(model, &p.a, &p.b, cert_margin));
        let set_rows =
            p.a.iter()
                .zip(&p.b)
                .map(|(r, b)| (r.clone(), b + MEMBER_REL * magnitude(r, *b, &zm)))
                .collect();
        // The box of the LPs: the ODD (S is inside it) and the command range.
        let (mut lo, mut hi) = (
            vec![v.v_min, v.v_t_min, v.h_min],
            vec![v.v_max, v.v_t_max, v.h_max],
        );
        lo.extend(std::iter::repeat_n(v.a_min, v.k));
        hi.extend(std::iter::repeat_n(v.a_max, v.k));
        let mut bands = Vec::new();
        for b in &adm.bands {
            let bound = |r: &LiftedRow| Bound {
                row: r.row,
                coef: r.z.clone(),
                cmd: r.cmd,
                rhs: r.rhs,
                // State-only rows: a tolerance in row units (as for membership).
                margin: if r.cmd == 0.0 {
                    MEMBER_REL * magnitude(&r.z, r.rhs, &zm)
                } else {
                    margin_rel * (magnitude(&r.z, r.rhs, &zm) + r.cmd.abs() * amax) / r.cmd.abs()
                },
            };
            let (mut blo, mut bhi) = (lo.clone(), hi.clone());
            blo[VT] = blo[VT].max(b.band.v_t_lo);
            bhi[VT] = bhi[VT].min(b.band.v_t_hi);
            blo.push(v.a_min);
            bhi.push(v.a_max);
            // Context rows over (z, a): the context polytope (or every
            // coordinate's range of the ODD), the band, the command range.
            let (mut ctx, mut ctx_rhs): (Vec<Vec<f64>>, Vec<f64>) = match context {
                Some(c) => (
                    c.a.iter()
                        .map(|r| r.iter().copied().chain([0.0]).collect())
                        .collect(),
                    c.b.clone(),
                ),
                None => (vec![], vec![]),
            };
            let bounded: Vec<usize> = match context {
                Some(_) => vec![VT, n],
                None => (0..=n).collect(),
            };
            for j in bounded {
                let mut e = vec![0.0; n + 1];
                e[j] = 1.0;
                ctx.push(e.clone());
                ctx_rhs.push(bhi[j]);
                e[j] = -1.0;
                ctx.push(e);
                ctx_rhs.push(-blo[j]);
            }
            let ext = |r: &LiftedRow| -> Vec<f64> { r.z.iter().copied().chain([r.cmd]).collect() };
            let prune = |rows: Vec<&LiftedRow>| -> Vec<Bound> {
                let mut keep = vec![true; rows.len()];
                for j in 0..rows.len() {
                    let mut g = ctx.clone();
                    let mut h = ctx_rhs.clone();
                    for (i, r) in rows.iter().enumerate() {
                        if i != j && keep[i] {
                            g.push(ext(r));
                            h.push(r.rhs);
                        }
                    }
                    let c = ext(rows[j]);
                    // Dropped only on a rigorous bound; a failed LP keeps the row.
                    if let lp::Solution::Optimal { dual, .. } = lp::maximize(&c, &g, &h) {
                        if lp::upper_bound(&c, &g, &h, &dual, &blo, &bhi) <= rows[j].rhs {
                            keep[j] = false;
                        }
                    }
                }
                rows.iter()
                    .zip(&keep)
                    .filter(|(_, k)| **k)
                    .map(|(r, _)| bound(r))
                    .collect()
            };
            let pick = |f: fn(f64) -> bool| b.rows.iter().filter(|r| f(r.cmd)).collect::<Vec<_>>();
            bands.push(SupBand {
                v_t_lo: b.band.v_t_lo,
                v_t_hi: b.band.v_t_hi,
                upper: prune(pick(|c| c > 0.0)),
                lower: prune(pick(|c| c < 0.0)),
                // A state-only row is kept unless it holds on all of the context and the band.
                state: prune(pick(|c| c == 0.0)),
                lifted_rows: b.rows.len(),
            });
        }
        SupPiece { set_rows, bands }
    }

    /// `z` satisfies every row of the piece up to the membership tolerance.
    fn inside(&self, z: &[f64]) -> bool {
        // `<=` is false for NaN: a NaN state is outside.
        self.set_rows
            .iter()
            .all(|(r, b)| r.iter().zip(z).map(|(c, x)| c * x).sum::<f64>() <= *b)
    }

    /// The bounds of the exact admissible interval into the piece and those
    /// moved inward by the margins (either may be empty); `None` when a
    /// state-only row fails or no band contains `v_T`.
    fn intervals(&self, z: &[f64], a_min: f64, a_max: f64) -> Option<((f64, f64), (f64, f64))> {
        let (mut lo, mut hi) = (a_min, a_max);
        let (mut lom, mut him) = (a_min, a_max);
        let mut any = false;
        for b in &self.bands {
            if !(z[VT] >= b.v_t_lo && z[VT] <= b.v_t_hi) {
                continue;
            }
            any = true;
            for r in &b.state {
                if r.rest(z) > r.margin {
                    return None;
                }
            }
            for r in &b.upper {
                let t = -r.rest(z) / r.cmd;
                if t < hi {
                    hi = t;
                }
                let t = t - r.margin;
                if t < him {
                    him = t;
                }
            }
            for r in &b.lower {
                let t = -r.rest(z) / r.cmd;
                if t > lo {
                    lo = t;
                }
                let t = t + r.margin;
                if t > lom {
                    lom = t;
                }
            }
        }
        any.then_some(((lo, hi), (lom, him)))
    }

    /// The interval into the piece the filter clamps into: the one with the
    /// margins; where the exact interval is thinner than the margins, or
    /// empty by less than them, the midpoint of its bounds; `None` otherwise.
    fn interval(&self, z: &[f64], a_min: f64, a_max: f64) -> Option<(f64, f64)> {
        let ((lo, hi), (lom, him)) = self.intervals(z, a_min, a_max)?;
        if lom <= him {
            Some((lom, him))
        } else if lo - hi <= (lom - lo) + (hi - him) {
            let mid = lo + (hi - lo) * 0.5;
            Some((mid, mid))
        } else {
            None
        }
    }
}

/// A supervisor for one (VHC, class).
#[derive(Debug, Clone, PartialEq)]
pub struct Supervisor {
    pub vhc: String,
    pub class: String,
    pub n: usize,
    pub a_min: f64,
    pub a_max: f64,
    pub margin_rel: f64,
    /// The filter keeps `z+` in a piece of `S` shrunk by this (scaled
    /// units): half the certified margin.
    pub target_margin: f64,
    /// `S` itself, or the pieces of a union (module docs).
    pub pieces: Vec<SupPiece>,
    /// `set_hash` of the safe set it was made from.
    pub set_hash: String,
    pub source_hash: String,
}

#[derive(Debug, thiserror::Error)]
pub enum SupervisorError {
    #[error("the safe set has {set} coordinates but the model of {vhc} has {model} (delay k): use the safe set of this VHC")]
    Dimension {
        vhc: String,
        set: usize,
        model: usize,
    },
    #[error("`{0}` is not a C identifier: VHC names become function names")]
    Name(String),
    #[error("margin_rel must be finite and >= 0, got {0}")]
    Margin(f64),
    #[error("{file}: {reason}")]
    Io { file: PathBuf, reason: String },
    #[error(
        "{file}: not the supervisor portcheck generates for ({vhc}, {class}) from {set}: {what}. A supervisor is \
         checked through its contract only when it is exactly the generator's output for the certified set; \
         regenerate it with `cargo portcheck supervisor --vhc {vhc} --class {class} --lang c --margin {margin} --out {dir}`"
    )]
    Stale {
        file: PathBuf,
        vhc: String,
        class: String,
        set: String,
        what: String,
        margin: String,
        dir: String,
    },
}

/// The supervisor among `files` generated for this model's (VHC, class), if
/// any, checked against a fresh generation from `set` (which must be
/// certified). `Err` when a file for this (VHC, class) differs from it.
pub fn contract_for(
    model: &Model,
    (set, reach): (&SafeSet, &Reach),
    set_path: &Path,
    files: &[PathBuf],
) -> Result<Option<Contract>, SupervisorError> {
    let v = &model.vhc;
    let tag = format!(" * VHC {}, object class {}.", v.name, v.class.as_str());
    for file in files {
        let io = |e: std::io::Error, f: &Path| SupervisorError::Io {
            file: f.to_path_buf(),
            reason: e.to_string(),
        };
        let text = std::fs::read_to_string(file).map_err(|e| io(e, file))?;
        if text.lines().nth(1).is_none_or(|l| !l.starts_with(&tag)) {
            continue;
        }
        let dir = file.parent().unwrap_or(Path::new("."));
        let stale = |what: String, margin: &str| SupervisorError::Stale {
            file: file.clone(),
            vhc: v.name.clone(),
            class: v.class.as_str().to_string(),
            set: set_path.display().to_string(),
            what,
            margin: margin.to_string(),
            dir: dir.display().to_string(),
        };
        // The margin it was generated with is in its header comment.
        let margin_text = text
            .split_once("(relative ")
            .and_then(|(_, r)| r.split_once(')'))
            .map(|(m, _)| m.trim().to_string())
            .unwrap_or_default();
        let margin_rel: f64 = margin_text.parse().map_err(|_| {
            stale(
                "its header comment does not state the relative margin".into(),
                &format!("{DEFAULT_MARGIN_REL:e}"),
            )
        })?;
        let sup = Supervisor::reaching(model, set, reach, margin_rel)?;
        for (name, want) in sup.render(Lang::C)? {
            let path = dir.join(&name);
            let have = std::fs::read_to_string(&path).map_err(|e| io(e, &path))?;
            if have != want {
                let line = have
                    .lines()
                    .zip(want.lines())
                    .position(|(a, b)| a != b)
                    .map_or(have.lines().count().min(want.lines().count()), |i| i)
                    + 1;
                return Err(stale(
                    format!("{} differs from it from line {line} on", path.display()),
                    &margin_text,
                ));
            }
        }
        if file.file_name().and_then(|f| f.to_str()) != Some(&format!("{}.c", sup.prefix())) {
            return Err(stale(
                format!("the file must be named {}.c", sup.prefix()),
                &margin_text,
            ));
        }
        return Ok(Some(Contract {
            file: file.clone(),
            prefix: sup.prefix(),
            header: format!("{}.h", sup.prefix()),
        }));
    }
    Ok(None)
}

/// The right-hand sides of the set the filter keeps `z+` in: `S` shrunk by
/// half its certified margin ([`Model::shrunk_rhs`]). The certificate shows
/// that from every state of `S` some command keeps `z+` in `S` shrunk by the
/// whole margin, so this interval is never empty on `S`, and its bounds are
/// a quarter of a micro-unit (scaled) away from those of `S` itself: far
/// above any rounding of the filter's arithmetic.
pub fn target_rhs(model: &Model, set: &SafeSet) -> Vec<f64> {
    piece_rhs(model, &set.a, &set.b, set.certificate.margin)
}

/// [`target_rhs`] of one piece `A z <= b` of a set certified with `margin`.
fn piece_rhs(model: &Model, a: &[Vec<f64>], b: &[f64], margin: f64) -> Vec<f64> {
    model.shrunk_rhs(a, b, 0.5 * margin)
}

/// Magnitude bounds of the coordinates over the ODD.
fn zmax(model: &Model) -> Vec<f64> {
    let v = &model.vhc;
    let mut m = vec![
        v.v_min.abs().max(v.v_max.abs()),
        v.v_t_min.abs().max(v.v_t_max.abs()),
        v.h_min.abs().max(v.h_max.abs()),
    ];
    m.extend(std::iter::repeat_n(v.a_min.abs().max(v.a_max.abs()), v.k));
    m
}

fn magnitude(coef: &[f64], rhs: f64, zmax: &[f64]) -> f64 {
    rhs.abs() + coef.iter().zip(zmax).map(|(c, x)| c.abs() * x).sum::<f64>()
}

impl Supervisor {
    /// The filter into `S`, one polytope.
    pub fn new(
        model: &Model,
        set: &SafeSet,
        margin_rel: f64,
    ) -> Result<Supervisor, SupervisorError> {
        let whole = Piece {
            a: set.a.clone(),
            b: set.b.clone(),
        };
        Supervisor::of_pieces(model, set, std::slice::from_ref(&whole), margin_rel)
    }

    /// The filter of `set` as `reach` says: itself, or the union of which
    /// it is the first piece (the file's fields).
    pub fn reaching(
        model: &Model,
        set: &SafeSet,
        reach: &Reach,
        margin_rel: f64,
    ) -> Result<Supervisor, SupervisorError> {
        match reach {
            Reach::Itself => Supervisor::new(model, set, margin_rel),
            Reach::Union(pieces) => Supervisor::of_pieces(model, set, pieces, margin_rel),
        }
    }

    /// The filter into the union of `pieces`, with `set`'s other fields.
    fn of_pieces(
        model: &Model,
        set: &SafeSet,
        pieces: &[Piece],
        margin_rel: f64,
    ) -> Result<Supervisor, SupervisorError> {
        if set.dim() != model.n {
            return Err(SupervisorError::Dimension {
                vhc: model.vhc.name.clone(),
                set: set.dim(),
                model: model.n,
            });
        }
        if !crate::config::vhc::is_identifier(&model.vhc.name) {
            return Err(SupervisorError::Name(model.vhc.name.clone()));
        }
        if !(margin_rel.is_finite() && margin_rel >= 0.0) {
            return Err(SupervisorError::Margin(margin_rel));
        }
        let v = &model.vhc;
        let pieces = pieces
            .iter()
            .map(|p| {
                // A polytope prunes on itself; a piece of a union is evaluated
                // at every state of the union, so it prunes on the ODD alone.
                let context = (pieces.len() == 1).then_some(p);
                SupPiece::new(model, p, context, set.certificate.margin, margin_rel)
            })
            .collect();
        Ok(Supervisor {
            vhc: v.name.clone(),
            class: v.class.as_str().to_string(),
            n: model.n,
            a_min: v.a_min,
            a_max: v.a_max,
            margin_rel,
            target_margin: 0.5 * set.certificate.margin,
            pieces,
            set_hash: set.certificate.set_hash.clone(),
            source_hash: set.source_hash.clone(),
        })
    }

    /// The prefix of the generated names, e.g. `sup_vhc1_car`.
    pub fn prefix(&self) -> String {
        format!("sup_{}_{}", self.vhc, self.class)
    }

    /// `z` lies in some piece of `S`, up to the membership tolerance.
    pub fn inside(&self, z: &[f64]) -> bool {
        self.pieces.iter().any(|p| p.inside(z))
    }

    /// The bounds of the exact admissible interval of `S` (one polytope) and
    /// those moved inward by the margins (either may be empty); `None` when
    /// `z` is outside `S`, a state-only row fails or no band contains
    /// `v_T`. The generated code computes exactly this, operation by
    /// operation.
    pub fn intervals(&self, z: &[f64]) -> Option<((f64, f64), (f64, f64))> {
        assert_eq!(z.len(), self.n, "state dimension");
        assert_eq!(self.pieces.len(), 1, "the interval of one polytope");
        if !self.inside(z) {
            return None;
        }
        self.pieces[0].intervals(z, self.a_min, self.a_max)
    }

    /// The interval the filter clamps into for a proposal it admits: the
    /// one of the first piece that admits a command at `z` (for one
    /// polytope, with the margins; where the exact interval is thinner than
    /// the margins, or empty by less than them, the midpoint of its bounds);
    /// `None` outside `S` or where no piece admits a command.
    pub fn interval(&self, z: &[f64]) -> Option<(f64, f64)> {
        assert_eq!(z.len(), self.n, "state dimension");
        if !self.inside(z) {
            return None;
        }
        self.pieces
            .iter()
            .find_map(|p| p.interval(z, self.a_min, self.a_max))
    }

    /// The filtered command: clamped into the interval of the piece whose
    /// interval is nearest to the proposal (the first at equal distance; a
    /// proposal inside one is kept); `a_min` outside `S` or where no piece
    /// admits a command.
    pub fn filter(&self, z: &[f64], proposed: f64) -> f64 {
        assert_eq!(z.len(), self.n, "state dimension");
        if !self.inside(z) {
            return self.a_min;
        }
        let mut best: Option<(f64, f64, f64)> = None;
        for p in &self.pieces {
            let Some((l, u)) = p.interval(z, self.a_min, self.a_max) else {
                continue;
            };
            // The generated code computes the same doubles (NaN: no distance wins).
            let d = if proposed >= l && proposed <= u {
                0.0
            } else if !(proposed >= l) {
                l - proposed
            } else {
                proposed - u
            };
            if best.is_none_or(|(b, _, _)| d < b) {
                best = Some((d, l, u));
            }
        }
        match best {
            None => self.a_min,
            // The generated code writes `!(proposed >= lo)`: the same, NaN included.
            Some((_, lo, _)) if proposed.is_nan() || proposed < lo => lo,
            Some((_, _, hi)) if proposed > hi => hi,
            Some(_) => proposed,
        }
    }

    /// Number of kept bounds (upper, lower, state-only) over all pieces and bands.
    pub fn kept(&self) -> (usize, usize, usize) {
        self.pieces
            .iter()
            .flat_map(|p| &p.bands)
            .fold((0, 0, 0), |(u, l, s), b| {
                (u + b.upper.len(), l + b.lower.len(), s + b.state.len())
            })
    }

    /// Lifted rows before pruning, over all pieces and bands.
    pub fn lifted_rows(&self) -> usize {
        self.pieces
            .iter()
            .flat_map(|p| &p.bands)
            .map(|b| b.lifted_rows)
            .sum()
    }

    /// The generated files `(file name, text)`: C gives `<prefix>.h` and
    /// `<prefix>.c`, Rust gives `<prefix>.rs`. The generic Rust filter keeps
    /// one polytope: a union is generated in C and `f64` Rust.
    pub fn render(&self, lang: Lang) -> Result<Vec<(String, String)>, SupervisorError> {
        let p = self.prefix();
        let ctx = self.context(lang);
        match lang {
            Lang::C => Ok(vec![
                (format!("{p}.h"), render("supervisor.h.j2", &ctx)),
                (format!("{p}.c"), render("supervisor.c.j2", &ctx)),
            ]),
            Lang::Rust | Lang::RustGeneric => {
                Ok(vec![(format!("{p}.rs"), render("supervisor.rs.j2", &ctx))])
            }
        }
    }

    fn context(&self, lang: Lang) -> minijinja::Value {
        let lit = |x: f64| match lang {
            Lang::C => hexf(x),
            Lang::Rust | Lang::RustGeneric => rust_lit(x),
        };
        // C: straight-line code (CBMC unrolls no loops); zero terms skipped.
        let expr = |coef: &[f64]| -> String {
            let terms: Vec<String> = coef
                .iter()
                .enumerate()
                .filter(|(_, c)| **c != 0.0)
                .map(|(j, c)| format!("{} * z[{j}]", lit(*c)))
                .collect();
            if terms.is_empty() {
                lit(0.0)
            } else {
                terms.join(" + ")
            }
        };
        let bound = |b: &Bound| BoundCtx {
            row: b.row,
            expr: expr(&b.coef),
            coef: b.coef.iter().map(|c| lit(*c)).collect(),
            cmd: lit(b.cmd),
            rhs: lit(b.rhs),
            margin: lit(b.margin),
            margin_dec: format!("{:.3e}", b.margin),
        };
        let pieces: Vec<PieceCtx> = self
            .pieces
            .iter()
            .enumerate()
            .map(|(index, p)| PieceCtx {
                index,
                set_rows: p
                    .set_rows
                    .iter()
                    .enumerate()
                    .map(|(i, (r, b))| BoundCtx {
                        row: i,
                        expr: expr(r),
                        coef: r.iter().map(|c| lit(*c)).collect(),
                        cmd: lit(0.0),
                        rhs: lit(*b),
                        margin: lit(0.0),
                        margin_dec: String::new(),
                    })
                    .collect(),
                bands: p
                    .bands
                    .iter()
                    .enumerate()
                    .map(|(i, b)| BandCtx {
                        index: i,
                        lo: lit(b.v_t_lo),
                        hi: lit(b.v_t_hi),
                        lo_dec: format!("{:.6}", b.v_t_lo),
                        hi_dec: format!("{:.6}", b.v_t_hi),
                        upper: b.upper.iter().map(bound).collect(),
                        lower: b.lower.iter().map(bound).collect(),
                        state: b.state.iter().map(bound).collect(),
                        lifted_rows: b.lifted_rows,
                    })
                    .collect(),
            })
            .collect();
        let (u, l, s) = self.kept();
        context! {
            prefix => self.prefix(),
            upper_prefix => self.prefix().to_uppercase(),
            vhc => &self.vhc,
            class => &self.class,
            n => self.n,
            k => self.n - 3,
            a_min => lit(self.a_min),
            a_max => lit(self.a_max),
            a_min_dec => format!("{}", self.a_min),
            a_max_dec => format!("{}", self.a_max),
            margin_rel => format!("{:e}", self.margin_rel),
            target_margin => format!("{:e}", self.target_margin),
            member_rel => format!("{MEMBER_REL:e}"),
            // One polytope: its rows and bands; a union: every piece.
            set_rows => minijinja::Value::from(minijinja::value::Serde(&pieces[0].set_rows)),
            bands => minijinja::Value::from(minijinja::value::Serde(&pieces[0].bands)),
            pieces => minijinja::Value::from(minijinja::value::Serde(&pieces)),
            kept_upper => u,
            kept_lower => l,
            kept_state => s,
            set_hash => &self.set_hash,
            source_hash => &self.source_hash,
            version => env!("CARGO_PKG_VERSION"),
            generic => lang == Lang::RustGeneric,
            // The float type of the Rust code and its generic parameter.
            t => if lang == Lang::RustGeneric { "T" } else { "f64" },
            g => if lang == Lang::RustGeneric { "<T: Float>" } else { "" },
            lang_flag => match lang {
                Lang::C => "c",
                Lang::Rust => "rust",
                Lang::RustGeneric => "rust-generic",
            },
        }
    }
}

/// A Rust literal that parses back to exactly `x`.
fn rust_lit(x: f64) -> String {
    assert!(x.is_finite(), "only finite numbers go into a supervisor");
    // `{:?}` is the shortest representation that round-trips.
    let s = format!("{x:?}");
    if s.contains(['.', 'e', 'E']) {
        s
    } else {
        format!("{s}.0")
    }
}

#[derive(Serialize)]
struct BoundCtx {
    row: usize,
    expr: String,
    coef: Vec<String>,
    cmd: String,
    rhs: String,
    margin: String,
    margin_dec: String,
}

#[derive(Serialize)]
struct PieceCtx {
    index: usize,
    set_rows: Vec<BoundCtx>,
    bands: Vec<BandCtx>,
}

#[derive(Serialize)]
struct BandCtx {
    index: usize,
    lo: String,
    hi: String,
    lo_dec: String,
    hi_dec: String,
    upper: Vec<BoundCtx>,
    lower: Vec<BoundCtx>,
    state: Vec<BoundCtx>,
    lifted_rows: usize,
}

fn env() -> &'static Environment<'static> {
    static ENV: OnceLock<Environment<'static>> = OnceLock::new();
    ENV.get_or_init(|| {
        let mut env = Environment::new();
        env.set_undefined_behavior(minijinja::UndefinedBehavior::Strict);
        for (name, text) in [
            (
                "supervisor.c.j2",
                include_str!("../templates/supervisor.c.j2"),
            ),
            (
                "supervisor.h.j2",
                include_str!("../templates/supervisor.h.j2"),
            ),
            (
                "supervisor.rs.j2",
                include_str!("../templates/supervisor.rs.j2"),
            ),
        ] {
            env.add_template(name, text)
                .expect("supervisor template parses");
        }
        env
    })
}

fn render(name: &str, ctx: &minijinja::Value) -> String {
    // Fixed templates and a context built here: a failure is a bug.
    env()
        .get_template(name)
        .and_then(|t| t.render(ctx))
        .unwrap_or_else(|e| panic!("template {name}: {e:#}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rust_literals_round_trip() {
        for x in [
            0.0,
            -0.0,
            1.0,
            -4.0,
            0.1,
            1e-300,
            123456.789,
            f64::MAX,
            5e-324,
        ] {
            let s = rust_lit(x);
            assert_eq!(s.parse::<f64>().unwrap().to_bits(), x.to_bits(), "{s}");
        }
    }
}
