//! The evaluator: runs a [`Program`] from [`ENTRY`] with the state in any
//! number type `T` that encloses `f64` arithmetic (`f64` itself, or
//! `portcheck_float::Interval` / `Affine`, outward rounded).
//!
//! Why an enclosure of every `f64` run on a box comes out (by induction
//! over the executed instructions, as for the Rust driver):
//! * every `double` operation is the `T` operation (`+ - * /`, negation,
//!   `fabs`, `fmin`, `fmax`, `sqrt`: IEEE 754 exact or correctly rounded,
//!   which `T` encloses); constants are exact (`T::from` of the bits);
//! * a comparison of doubles is `T`'s, which is decided only when it has
//!   one outcome on the whole box, otherwise a decision of the thread's
//!   branch script (`portcheck_float::interval`): the box is split or both
//!   sides are run, never one picked silently;
//! * every double carries a value number ([`Node`]): the operation and the
//!   numbers of its operands, a constant's bits or the input coordinate.
//!   Equal numbers are the same IEEE 754 computation on the same inputs,
//!   so the same double at every state; a comparison of two numbered
//!   doubles that the path has already decided (by the region or by the
//!   script) is answered by that outcome, not decided again. Point location
//!   over regions that share a facet asks one question per facet, not one
//!   per region;
//! * on a [`Region`] run, `if (x > m) m = x;` (one assignment the guard
//!   jumps over, of one compared side to the other) and `x > m ? x : m`
//!   whose comparison is open leave `max(x, m)` (or `min`) of the two
//!   finite doubles: the `f64` run keeps one of them, the larger (ties:
//!   equal values), which `T`'s maximum encloses ([`Node::Max`]). One path
//!   goes on instead of two. A maximum is at least each operand and a
//!   minimum at most each; with the order of the doubles the path decided
//!   (`x <= y` for its states, transitively), a command carries the
//!   enclosures of the doubles it is known to be at least or at most
//!   ([`Path::lower`], [`Path::upper`]): a filter's command, the larger of
//!   its lower rows, is at least every one of them. A comparison of a
//!   maximum with a minimum is decided by its operands pairwise
//!   ([`Run::at_most`]: rigorous bounds of each difference, LPs on the
//!   region while a budget lasts);
//! * a double operation whose enclosure may be an infinity or NaN from
//!   operands that are not (CBMC's float-overflow and NaN checks) makes
//!   the run not modelled: the evaluator proves no such run-time error
//!   away, the cell engine's CBMC run judges it;
//! * on a [`Region`] run each decision of the script is also a fact about
//!   the states that follow the path: `x < y` in `f64` makes the real
//!   difference negative, and the difference lies in the affine form
//!   `l.z + [d_lo, d_hi]`, so those states satisfy `l.z <= -d_lo` (a
//!   non-strict relaxation: it holds wherever the path is taken). The
//!   region's questions include the path's facts; a path whose facts and
//!   box ∩ `S` are proved empty (a rigorous LP certificate) holds no
//!   state and gives no value, and every other path returns its command
//!   with its facts ([`Path`]), to be judged on its own states;
//! * integers are only concrete (`i128` with the C type's width: unsigned
//!   wraps, signed overflow, division by zero and out-of-range conversions
//!   are [`NotModelled`]); a double converted to an integer is concrete on
//!   each path: `trunc(x) >= c` is decided by comparisons of `x` with exact
//!   constants (split or enumerated like any other);
//! * memory is objects: the variables of the live frames (each declaration
//!   one object: a `DECL` run again, or a call, makes a new one), the
//!   adapter's state array `z` (read-only) and constant objects with their
//!   initial values from the symbol table (read-only). A pointer is an
//!   object and a concrete path into it (array indices, struct
//!   components); `p + k` moves its last array index. A read or write
//!   through it resolves the path with every index checked in bounds and
//!   the object alive (its frame live, its declaration the current one):
//!   the C value of the access exactly, or [`NotModelled`]. Conversions
//!   between pointer types, pointer comparisons and integer/pointer
//!   conversions are not modelled; nor are uninitialised reads, writable
//!   statics (CBMC checks every value of them), recursion and more than
//!   [`MAX_STEPS`] instructions.

use super::program::{
    Arith, Callee, Cmp, Expr, Function, Instr, Library, Loc, NotModelled, Program, Ty, ENTRY,
};
use portcheck_float::{Affine, Float, Interval};
use rustc_hash::FxHashMap as HashMap;
use std::cell::{Cell, RefCell};
use std::rc::Rc;

mod merge;
pub use merge::{paths, MAX_RUNS};

/// Instructions one evaluation may execute (loops over constant tables fit; a
/// loop that does not end within it declines).
pub const MAX_STEPS: usize = 1_000_000;

/// A number type that encloses `f64` arithmetic.
pub trait Domain: Float {
    /// Bounds of every value it stands for (NaN: anything).
    fn bounds(&self) -> (f64, f64);
    /// `l.z + [d_lo, d_hi]` containing every value it stands for at each
    /// state `z` (affine arithmetic only).
    fn form(&self) -> Option<(Vec<f64>, f64, f64)> {
        None
    }
    /// `l.z + d` with no rounding (affine arithmetic: a double, or an input
    /// coordinate unchanged).
    fn exact_form(&self) -> Option<(Vec<f64>, f64)> {
        None
    }
    /// Whether comparisons may be left open, so that value numbers pay
    /// for themselves (`f64` decides every comparison).
    fn numbered() -> bool {
        true
    }
}
impl Domain for f64 {
    fn bounds(&self) -> (f64, f64) {
        (*self, *self)
    }
    fn numbered() -> bool {
        false
    }
}
impl Domain for Interval {
    fn bounds(&self) -> (f64, f64) {
        (self.lo(), self.hi())
    }
}
impl Domain for Affine {
    fn bounds(&self) -> (f64, f64) {
        self.range()
    }
    fn form(&self) -> Option<(Vec<f64>, f64, f64)> {
        self.linear()
    }
    fn exact_form(&self) -> Option<(Vec<f64>, f64)> {
        Affine::exact_form(self)
    }
}

/// Rigorous bounds of `l.z + [d_lo, d_hi]` over the states a run stands
/// for (the box of the branch and bound intersected with `S` and with the
/// path's constraints, each `c.z <= e`): `None`, not known. A comparison of
/// doubles that the box leaves open is decided by it when the difference
/// of its sides has one sign on the region: the sign of `x - y` in `f64` is
/// that of the real difference (zero only when `x == y`), and the states
/// outside the region are not asked about. Bounds with `lo > hi` prove the
/// region empty.
pub type Region<'r> = &'r (dyn Fn(&[f64], f64, f64, &[Constraint]) -> Option<(f64, f64)> + Sync);

/// `c.z <= e`: what the states on a path satisfy.
pub type Constraint = (Vec<f64>, f64);

/// One of these conjunctions holds.
pub type Clause = Vec<Vec<Constraint>>;

/// One decision path of a run on a region: its command, and what every
/// state of the region that follows it satisfies besides the region (one
/// constraint per comparison the region left open). The command encloses
/// the `f64` command at those states; elsewhere it says nothing.
pub struct Path<T> {
    pub command: T,
    pub constraints: Vec<Constraint>,
    /// Disjunctions the states of the path also satisfy: in each clause,
    /// one alternative (a conjunction of constraints) holds. Runs that met
    /// in one state keep their common constraints as constraints and the
    /// rest as a clause ([`paths`]); the command is judged on the
    /// constraints alone first, which is weaker and so sound.
    pub clauses: Vec<Clause>,
    /// `(l, d)`: the command is at least `l.z + d` at every state of the
    /// path (the enclosures of the doubles it is known to be at least:
    /// operands of a maximum, the smaller side of a comparison the path
    /// decided, transitively). Its own enclosure is the first.
    pub lower: Vec<Constraint>,
    /// `(l, d)`: the command is at most `l.z + d` there (as [`Self::lower`]).
    pub upper: Vec<Constraint>,
    /// The most iterations a loop ran in the evaluation (jumps back to its
    /// head): CBMC's unwinding bound for the same code on the same states
    /// must exceed it.
    pub iterations: u32,
}

/// LPs one comparison may spend on the order of maxima and minima.
const LPS_PER_ORDER: usize = 256;
/// Operand levels [`Run::at_most`] descends (a maximum over a table of
/// rows is one level per row), and the pairs it may compare.
const MAX_ORDER_DEPTH: usize = 4096;
const MAX_ORDER_PAIRS: usize = 200_000;
/// Enclosures [`Run::bounds`] returns per side.
const MAX_BOUNDS: usize = 4096;

/// `!(x c y)` as a comparison, for doubles that are not NaN.
fn negated(c: Cmp) -> Option<Cmp> {
    match c {
        Cmp::Lt => Some(Cmp::Ge),
        Cmp::Le => Some(Cmp::Gt),
        Cmp::Gt => Some(Cmp::Le),
        Cmp::Ge => Some(Cmp::Lt),
        Cmp::Eq | Cmp::Ne => None,
    }
}

/// `y c' x` for `x c y`.
fn mirrored(c: Cmp) -> Cmp {
    match c {
        Cmp::Lt => Cmp::Gt,
        Cmp::Le => Cmp::Ge,
        Cmp::Gt => Cmp::Lt,
        Cmp::Ge => Cmp::Le,
        c => c,
    }
}

/// Whether taking `e` when `e c m` keeps the larger of `e` and `m`
/// (`None`: an equality says nothing of order).
fn keeps_larger(c: Cmp) -> Option<bool> {
    match c {
        Cmp::Gt | Cmp::Ge => Some(true),
        Cmp::Lt | Cmp::Le => Some(false),
        Cmp::Eq | Cmp::Ne => None,
    }
}

/// What [`Run::at_most`] may still spend on one question.
struct Budget {
    lps: usize,
    pairs: usize,
}

/// One key for `x c y` and its mirror `y c' x` (`x > y` is `y < x`).
fn outcome_key(c: Cmp, x: Vn, y: Vn) -> (Cmp, Vn, Vn) {
    match c {
        Cmp::Gt => (Cmp::Lt, y, x),
        Cmp::Ge => (Cmp::Le, y, x),
        Cmp::Eq | Cmp::Ne => (c, x.min(y), x.max(y)),
        Cmp::Lt | Cmp::Le => (c, x, y),
    }
}

/// `x c y` in the type's own comparison (for enclosures: decided, or a
/// decision of the branch script).
fn compare<X: PartialOrd>(c: Cmp, x: &X, y: &X) -> bool {
    match c {
        Cmp::Lt => x < y,
        Cmp::Le => x <= y,
        Cmp::Gt => x > y,
        Cmp::Ge => x >= y,
        Cmp::Eq => x == y,
        Cmp::Ne => x != y,
    }
}

/// Every value `x` stands for is a finite double.
fn finite<T: Domain>(x: &T) -> bool {
    let (lo, hi) = x.bounds();
    lo.is_finite() && hi.is_finite()
}

/// An object a pointer points into.
#[derive(Debug, Clone, PartialEq)]
enum Obj<'a> {
    /// The adapter's state array (read-only).
    State,
    /// The variable `name` of the frame at `depth`, as declared by the
    /// declaration numbered `decl`.
    Local {
        depth: usize,
        name: &'a str,
        decl: u64,
    },
    /// An object of static lifetime that is `const` (read-only).
    Constant(&'a str),
}

/// A step from an aggregate to one of its elements.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Step {
    Index(i128),
    Member(usize),
}

/// An object and the path to the element within it.
#[derive(Debug, Clone, PartialEq)]
struct Place<'a> {
    obj: Obj<'a>,
    path: Vec<Step>,
}

/// The value number of a double: a constant by its bits, any other
/// double by its interned [`Node`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
enum Vn {
    Const(u64),
    Node(u32),
}

/// How a double was computed: equal nodes (with equal operand numbers) are
/// the same computation, so the same double at every state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Node {
    Input(usize),
    Arith(Arith, Vn, Vn),
    Neg(Vn),
    Library(Library, Vn, Vn),
    /// The larger / smaller of two finite doubles: what `if (x > m) m = x;`
    /// and `x < y ? x : y` leave where the region does not decide them
    /// ([`Run::join`]). Operands in order: `max(x, y)` is `max(y, x)`.
    Max(Vn, Vn),
    Min(Vn, Vn),
}

/// What a run knows of a double besides its own enclosure: the doubles it
/// is at least (lower) or at most (upper).
#[derive(Clone, Copy, PartialEq)]
enum Side {
    Lower,
    Upper,
}

#[derive(Debug, Clone)]
enum Val<'a, T> {
    /// A double and its value number.
    F(T, Vn),
    I(i128),
    B(bool),
    Ptr(Place<'a>),
    Agg(Vec<Val<'a, T>>),
    Undef,
}

/// The variables of a frame, each with the number of its declaration.
type Vars<'a, T> = HashMap<&'a str, (u64, Val<'a, T>)>;

/// A call under way.
#[derive(Clone)]
struct Frame<'a, T> {
    name: &'a str,
    func: &'a Function,
    /// The next instruction; in a caller, the call under way.
    pc: usize,
    vars: Vars<'a, T>,
    /// Where the caller stores the value returned.
    ret_to: Option<&'a Expr>,
    ret: Val<'a, T>,
    /// The loops under way, outermost first: head, latch, iteration.
    loops: Vec<(usize, usize, u32)>,
}

/// What the runs of one evaluation share: value numbers (a node is the
/// same computation on every path, so the same double) and the constant
/// objects.
struct Shared<'a, T> {
    constants: RefCell<HashMap<&'a str, Val<'a, T>>>,
    numbers: RefCell<HashMap<Node, Vn>>,
    nodes: RefCell<Vec<(Node, T)>>,
    /// The most iterations any loop ran (jumps back to its head).
    iterations: Cell<u32>,
}

#[derive(Clone)]
struct Run<'a, T> {
    prog: &'a Program,
    z: &'a [T],
    steps: usize,
    frames: Vec<Frame<'a, T>>,
    decls: u64,
    shared: Rc<Shared<'a, T>>,
    region: Option<Region<'a>>,
    /// What every state on this path satisfies: one constraint per
    /// comparison the region left open, from the outcome taken ([`Run::taken`]).
    path: RefCell<Vec<Constraint>>,
    /// Disjunctions of constraints of runs merged into this one ([`Path::clauses`]).
    clauses: Vec<Clause>,
    /// Strict facts `c.z < e` of the path, where the sides' forms are exact
    /// (a coordinate against a double): the face `c.z = e`, which the
    /// relaxed constraint admits, takes the other side.
    strict: RefCell<Vec<Constraint>>,
    /// The region with the path's constraints is empty: no state follows
    /// this path, and its value is not part of the enclosure.
    vacuous: Cell<bool>,
    /// Whether comparisons can be remembered: on a region or when the
    /// script enumerates (a split run stops at its first open comparison,
    /// and `f64` leaves none open), so only then are doubles numbered.
    numbered: bool,
    /// `(x, y)`: `x <= y` for the finite doubles of every state on the path
    /// (the comparisons it decided, whoever decided them).
    order: RefCell<Vec<(Vn, Vn)>>,
    ordered: RefCell<rustc_hash::FxHashSet<(Vn, Vn)>>,
    /// The first double operation of the path whose enclosure may be an
    /// infinity or NaN from operands that are not (`None`: none): CBMC's
    /// float-overflow and NaN checks, decided on the enclosures.
    fault: Cell<Option<&'a Loc>>,
    /// Outcomes of the comparisons of numbered doubles this path decided.
    outcomes: RefCell<HashMap<(Cmp, Vn, Vn), bool>>,
    loc: &'a Loc,
}

/// Where a run is before its first instruction.
static NOWHERE: Loc = Loc {
    file: String::new(),
    line: 0,
};

pub type R<X> = Result<X, NotModelled>;

fn undef_of<'a, T>(t: &Ty) -> Val<'a, T> {
    match t {
        Ty::Array(e, n) => Val::Agg((0..*n).map(|_| undef_of(e)).collect()),
        Ty::Struct(c) => Val::Agg(c.iter().map(|(_, t)| undef_of(t)).collect()),
        _ => Val::Undef,
    }
}

fn int_range(signed: bool, width: u32) -> (i128, i128) {
    if signed {
        (-(1i128 << (width - 1)), (1i128 << (width - 1)) - 1)
    } else {
        (0, (1i128 << width) - 1)
    }
}

/// The `f64` command of [`ENTRY`] at `z` (in `T`).
pub fn command<T: Domain>(prog: &Program, z: &[T]) -> R<T> {
    Ok(command_on(prog, z, None)?
        .expect("without a region every path holds its states")
        .command)
}

/// [`command`] for the states of `region` only (comparisons it decides);
/// `None` when no state of the region follows the path the decision
/// script took.
pub fn command_on<'a, T: Domain>(
    prog: &'a Program,
    z: &'a [T],
    region: Option<Region<'a>>,
) -> R<Option<Path<T>>> {
    let numbered = T::numbered()
        && (region.is_some()
            || portcheck_float::interval::mode() == portcheck_float::interval::Mode::Enumerate);
    let mut run = Run::start(prog, z, region, numbered)?;
    let ret = loop {
        if let Some(v) = run.step()? {
            break v;
        }
    };
    run.finish(ret)
}

impl<'a, T: Domain> Run<'a, T> {
    /// A run about to execute [`ENTRY`] on the state array.
    fn start(prog: &'a Program, z: &'a [T], region: Option<Region<'a>>, numbered: bool) -> R<Self> {
        let mut run = Run {
            prog,
            z,
            steps: 0,
            frames: vec![],
            decls: 0,
            shared: Rc::new(Shared {
                constants: RefCell::new(HashMap::default()),
                numbers: RefCell::new(HashMap::default()),
                nodes: RefCell::new(vec![]),
                iterations: Cell::new(0),
            }),
            region,
            path: RefCell::new(vec![]),
            clauses: vec![],
            strict: RefCell::new(vec![]),
            vacuous: Cell::new(false),
            numbered,
            order: RefCell::new(vec![]),
            ordered: RefCell::new(Default::default()),
            outcomes: RefCell::new(HashMap::default()),
            fault: Cell::new(None),
            loc: &NOWHERE,
        };
        let state = Place {
            obj: Obj::State,
            path: vec![Step::Index(0)],
        };
        run.enter(ENTRY, vec![Val::Ptr(state)], None)?;
        Ok(run)
    }

    /// The path of a run that returned `ret`: `None` when no state follows it.
    fn finish(mut self, ret: Val<'a, T>) -> R<Option<Path<T>>> {
        // The last open comparisons are not followed by a region query that
        // would see their constraints: ask whether any state follows the path.
        if !self.vacuous.get() && !self.path.borrow().is_empty() {
            if let Some(region) = self.region {
                let zero = vec![0.0; self.z.len()];
                let path = self.path.borrow();
                if let Some((lo, hi)) = region(&zero, 0.0, 0.0, &path) {
                    if lo > hi {
                        self.vacuous.set(true);
                    }
                }
                // A strict fact `c.z < e` no state of the region meets: the
                // rigorous least `c.z` there is at least `e`.
                for (c, e) in self.strict.borrow().iter() {
                    if matches!(region(c, 0.0, 0.0, &path), Some((lo, _)) if lo >= *e) {
                        self.vacuous.set(true);
                    }
                }
            }
        }
        match ret {
            _ if self.vacuous.get() => Ok(None),
            // A state on this path may overflow or make a NaN: not modelled (the
            // cell engine's CBMC run checks it).
            Val::F(..) if self.fault.get().is_some() => Err(NotModelled {
                what: "an operation on doubles that may overflow or make a NaN on the box (CBMC's \
                       float-overflow and NaN checks)"
                    .into(),
                at: self.fault.get().cloned().unwrap_or_default(),
            }),
            Val::F(command, n) => Ok(Some(Path {
                command,
                constraints: self.path.take(),
                clauses: std::mem::take(&mut self.clauses),
                lower: self.bounds(n, Side::Lower),
                upper: self.bounds(n, Side::Upper),
                iterations: self.shared.iterations.get(),
            })),
            _ => self.no("an entry point that does not return a double"),
        }
    }

    fn no<X>(&self, what: impl Into<String>) -> R<X> {
        Err(NotModelled {
            what: what.into(),
            at: self.loc.clone(),
        })
    }

    fn decl(&mut self) -> u64 {
        self.decls += 1;
        self.decls
    }

    /// Push a frame for a call of `name` (its value goes to `ret_to` in
    /// the caller).
    fn enter(&mut self, name: &'a str, args: Vec<Val<'a, T>>, ret_to: Option<&'a Expr>) -> R<()> {
        let prog = self.prog;
        let Some(f) = prog.functions.get(name) else {
            return self.no(format!("the function `{name}`"));
        };
        if self.frames.iter().any(|fr| fr.name == name) {
            return self.no(format!("recursion (`{name}`)"));
        }
        if f.params.len() != args.len() {
            return self.no(format!("a call of `{name}` with {} arguments", args.len()));
        }
        let mut vars = Vars::default();
        for (p, v) in f.params.iter().zip(args) {
            let d = self.decl();
            vars.insert(p.as_str(), (d, v));
        }
        self.frames.push(Frame {
            name,
            func: f,
            pc: 0,
            vars,
            ret_to,
            ret: Val::Undef,
            loops: vec![],
        });
        let depth = self.frames.len() - 1;
        self.goto(depth, usize::MAX, 0);
        Ok(())
    }

    /// Execute one instruction of the innermost call; the value of
    /// [`ENTRY`] when it returns. An instruction changes nothing that the
    /// path does not know until it completes (its next instruction is set
    /// last), so one that unwinds at an open comparison can run again.
    fn step(&mut self) -> R<Option<Val<'a, T>>> {
        let depth = self.frames.len() - 1;
        let (f, pc) = (self.frames[depth].func, self.frames[depth].pc);
        if pc >= f.body.len() {
            return self.leave();
        }
        self.steps += 1;
        let (ins, loc) = &f.body[pc];
        self.loc = loc;
        if self.steps > MAX_STEPS {
            return self.no(format!(
                "more than {MAX_STEPS} executed instructions (a loop that does not end within the bound)"
            ));
        }
        let mut next = pc + 1;
        match ins {
            Instr::Decl(v, t) => {
                let d = self.decl();
                self.top().insert(v.as_str(), (d, undef_of(t)));
            }
            Instr::Dead(v) => {
                self.top().remove(v.as_str());
            }
            Instr::Skip => {}
            Instr::Assign(lhs, rhs) => {
                let v = self.eval(rhs)?;
                self.store(lhs, v)?;
            }
            Instr::Goto(g, t) => {
                if let Some(n) = self.join(g, *t, next, &f.body)? {
                    next = n;
                } else if self.truth(g)? {
                    next = *t;
                }
            }
            Instr::Return(e) => {
                let v = match e {
                    Some(e) => self.eval(e)?,
                    None => Val::Undef,
                };
                self.frames[depth].ret = v;
            }
            Instr::End => return self.leave(),
            Instr::Call { lhs, callee, args } => {
                let vals = args.iter().map(|a| self.eval(a)).collect::<R<Vec<_>>>()?;
                match callee {
                    // The caller stays at the call until the callee returns.
                    Callee::Body(n) => {
                        self.enter(n, vals, lhs.as_ref())?;
                        return Ok(None);
                    }
                    Callee::Library(l) => {
                        let out = self.library(*l, vals)?;
                        if let Some(lhs) = lhs {
                            self.store(lhs, out)?;
                        }
                    }
                }
            }
        }
        self.goto(depth, pc, next);
        Ok(None)
    }

    /// The innermost call returns: its value goes to the caller, which
    /// goes on after the call; `Some` when [`ENTRY`] returns.
    fn leave(&mut self) -> R<Option<Val<'a, T>>> {
        let fr = self.frames.pop().expect("a call has a frame");
        let Some(caller) = self.frames.last() else {
            return Ok(Some(fr.ret));
        };
        let pc = caller.pc;
        self.loc = &caller.func.body[pc].1;
        if let Some(lhs) = fr.ret_to {
            // An unwind in the store (an open comparison in an index) must
            // leave the call as it was, so that the return can run again.
            let ret = fr.ret.clone();
            let stored =
                std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| self.store(lhs, ret)));
            match stored {
                Ok(r) => r?,
                Err(e) => {
                    self.frames.push(fr);
                    std::panic::resume_unwind(e)
                }
            }
        }
        let depth = self.frames.len() - 1;
        self.goto(depth, pc, pc + 1);
        Ok(None)
    }

    /// Move the frame at `depth` from instruction `from` to `to`, keeping
    /// its loops: a jump back to a loop's head starts its next iteration
    /// (and ends the loops inside it); a loop is entered at iteration 0.
    fn goto(&mut self, depth: usize, from: usize, to: usize) {
        let fr = &mut self.frames[depth];
        fr.pc = to;
        if to <= from {
            if let Some(k) = fr.loops.iter().position(|l| l.0 == to) {
                fr.loops.truncate(k + 1);
                fr.loops[k].2 += 1;
                let it = fr.loops[k].2;
                let most = &self.shared.iterations;
                most.set(most.get().max(it));
                return;
            }
        }
        fr.loops.retain(|&(h, l, _)| h <= to && to <= l);
        let mut entered = false;
        for &(h, l) in &fr.func.flow.loops {
            if h <= to && to <= l && !fr.loops.iter().any(|x| x.0 == h) {
                fr.loops.push((h, l, 0));
                entered = true;
            }
        }
        if entered {
            fr.loops.sort_by_key(|l| (l.0, std::cmp::Reverse(l.1)));
        }
    }

    fn top(&mut self) -> &mut Vars<'a, T> {
        &mut self.frames.last_mut().expect("a call has a frame").vars
    }

    fn library(&self, l: Library, args: Vec<Val<'a, T>>) -> R<Val<'a, T>> {
        let f = |i: usize| match args.get(i) {
            Some(Val::F(x, n)) => Ok((*x, *n)),
            _ => self.no(format!("a call of {l:?} without double arguments")),
        };
        let ((x, m), (y, n)) = match l {
            Library::Fabs | Library::Sqrt => (f(0)?, (T::zero(), Vn::Const(0))),
            Library::Fmin | Library::Fmax => (f(0)?, f(1)?),
        };
        let v = match l {
            Library::Fabs => x.abs(),
            Library::Sqrt => x.sqrt(),
            // C's fmin/fmax return the other operand for one NaN, as Rust's min/max.
            Library::Fmin => x.min(y),
            Library::Fmax => x.max(y),
        };
        self.check_float(v, &[x, y]);
        Ok(self.num(Node::Library(l, m, n), v))
    }

    fn truth(&self, e: &'a Expr) -> R<bool> {
        match self.eval(e)? {
            Val::B(b) => Ok(b),
            _ => self.no("a condition that is not boolean"),
        }
    }

    fn index(&self, i: &'a Expr) -> R<i128> {
        match self.eval(i)? {
            Val::I(i) => Ok(i),
            _ => self.no("an index that is not an integer"),
        }
    }

    /// The object an lvalue designates (`None`: not an lvalue, e.g. an
    /// aggregate constant indexed in place).
    fn place(&self, e: &'a Expr) -> R<Option<Place<'a>>> {
        Ok(Some(match e {
            Expr::Sym(s) => {
                let depth = self.frames.len().wrapping_sub(1);
                if let Some((decl, _)) = self.frames.last().and_then(|f| f.vars.get(s.as_str())) {
                    let obj = Obj::Local {
                        depth,
                        name: s.as_str(),
                        decl: *decl,
                    };
                    return Ok(Some(Place { obj, path: vec![] }));
                }
                if self.prog.constants.contains_key(s) {
                    return Ok(Some(Place {
                        obj: Obj::Constant(s.as_str()),
                        path: vec![],
                    }));
                }
                if self.prog.writable.contains(s) {
                    return self.no(format!(
                        "a read of `{s}`, a static the code may write (CBMC checks every value of it)"
                    ));
                }
                return self.no(format!("a read of `{s}`"));
            }
            Expr::Index(a, i) => {
                let Some(mut p) = self.place(a)? else {
                    return Ok(None);
                };
                p.path.push(Step::Index(self.index(i)?));
                p
            }
            Expr::Member(a, k) => {
                let Some(mut p) = self.place(a)? else {
                    return Ok(None);
                };
                p.path.push(Step::Member(*k));
                p
            }
            Expr::Deref(p) => match self.eval(p)? {
                Val::Ptr(p) => p,
                _ => return self.no("a dereference of a value that is not a pointer"),
            },
            _ => return Ok(None),
        }))
    }

    /// The element a path leads to in `v`, every index checked in bounds.
    fn walk<'v>(&self, mut v: &'v Val<'a, T>, path: &[Step]) -> R<&'v Val<'a, T>> {
        for s in path {
            let Val::Agg(items) = v else {
                return self.no("an element of a value that is not an array or struct");
            };
            let k = match *s {
                Step::Index(i) => usize::try_from(i).ok(),
                Step::Member(k) => Some(k),
            };
            v = match k.and_then(|k| items.get(k)) {
                Some(x) => x,
                None => {
                    return self.no(format!(
                        "an access at {s:?} outside the {} elements of its object",
                        items.len()
                    ))
                }
            };
        }
        Ok(v)
    }

    /// The value at a place.
    fn load(&self, p: &Place<'a>) -> R<Val<'a, T>> {
        match &p.obj {
            Obj::State => match p.path.as_slice() {
                [Step::Index(k)] => self.state(*k),
                _ => self.no("an access to the state array other than one element"),
            },
            Obj::Local { depth, name, decl } => {
                match self.frames.get(*depth).and_then(|f| f.vars.get(name)) {
                    Some((d, v)) if d == decl => self.walk(v, &p.path).cloned(),
                    _ => self.no(format!("an access to `{name}` after its lifetime")),
                }
            }
            Obj::Constant(name) => {
                if let Some(v) = self.shared.constants.borrow().get(name) {
                    return self.walk(v, &p.path).cloned();
                }
                let (_, init) = &self.prog.constants[*name];
                let v = self.eval(init)?;
                let out = self.walk(&v, &p.path).cloned();
                self.shared.constants.borrow_mut().insert(name, v);
                out
            }
        }
    }

    fn eval(&self, e: &'a Expr) -> R<Val<'a, T>> {
        Ok(match e {
            Expr::Sym(_) | Expr::Index(..) | Expr::Member(..) | Expr::Deref(_) => {
                let v = match self.place(e)? {
                    Some(p) => self.load(&p)?,
                    None => self.by_value(e)?,
                };
                if let Val::Undef = v {
                    return self.no("a read of a value before it is set");
                }
                v
            }
            Expr::AddressOf(a) => match self.place(a)? {
                Some(p) => Val::Ptr(p),
                None => return self.no("the address of a value that is not an object"),
            },
            Expr::Float(x) => self.constant(*x),
            Expr::Int(i, _) => Val::I(*i),
            Expr::Bool(b) => Val::B(*b),
            Expr::Arith(op, a, b, ty) => {
                let (x, y) = (self.eval(a)?, self.eval(b)?);
                match (x, y, ty) {
                    // `e - e` of one expression is one double minus
                    // itself: +0 when it is finite (`x - x`, the usual
                    // finiteness test), which `T` alone cannot know.
                    (Val::F(x, _), Val::F(..), Ty::F64)
                        if *op == Arith::Sub && a == b && finite(&x) =>
                    {
                        self.constant(0.0)
                    }
                    (Val::F(x, m), Val::F(y, n), Ty::F64) => {
                        let v = match op {
                            Arith::Add => x + y,
                            Arith::Sub => x - y,
                            Arith::Mul => x * y,
                            Arith::Div => x / y,
                            Arith::Rem => return self.no("the remainder of doubles"),
                        };
                        self.check_float(v, &[x, y]);
                        self.num(Node::Arith(*op, m, n), v)
                    }
                    (Val::I(x), Val::I(y), Ty::Int { signed, width }) => {
                        Val::I(self.int_op(*op, x, y, *signed, *width)?)
                    }
                    (Val::Ptr(p), Val::I(k), Ty::Ptr(_)) => match op {
                        Arith::Add => Val::Ptr(self.offset(p, k)?),
                        Arith::Sub => Val::Ptr(self.offset(p, -k)?),
                        _ => return self.no("pointer arithmetic other than + and -"),
                    },
                    _ => return self.no(format!("{op:?} on these operand types")),
                }
            }
            Expr::Neg(a, _) => match self.eval(a)? {
                Val::F(x, n) => self.num(Node::Neg(n), -x),
                Val::I(_) => return self.no("the negation of an integer"),
                _ => return self.no("a negation of this type"),
            },
            Expr::Cmp(c, a, b) => {
                let (x, y) = (self.eval(a)?, self.eval(b)?);
                if let (true, Val::F(v, _)) = (a == b, &x) {
                    // One expression compared with itself: one double, equal
                    // to itself unless NaN (`d == d`, the usual NaN test).
                    if !v.bounds().0.is_nan() {
                        return Ok(Val::B(matches!(c, Cmp::Le | Cmp::Ge | Cmp::Eq)));
                    }
                }
                if let (Val::F(p, m), Val::F(q, n)) = (&x, &y) {
                    let (x, y) = ((*p, *m), (*q, *n));
                    if let Some(r) = self.decided(*c, x, y, LPS_PER_ORDER) {
                        return Ok(Val::B(r));
                    }
                    let before = portcheck_float::interval::decisions();
                    let r = compare(*c, &x.0, &y.0);
                    // Only a decision of the script says something the
                    // box does not: the path's states satisfy its outcome.
                    if portcheck_float::interval::decisions() > before {
                        self.taken(*c, r, x.0, y.0);
                        self.learn(*c, x, y, r);
                    }
                    return Ok(Val::B(r));
                }
                Val::B(match (x, y) {
                    (Val::I(x), Val::I(y)) => compare(*c, &x, &y),
                    (Val::B(x), Val::B(y)) if matches!(c, Cmp::Eq | Cmp::Ne) => {
                        (x == y) == (*c == Cmp::Eq)
                    }
                    _ => return self.no("a comparison of these operand types"),
                })
            }
            Expr::Not(a) => Val::B(!self.truth(a)?),
            Expr::And(v) => {
                for x in v {
                    if !self.truth(x)? {
                        return Ok(Val::B(false));
                    }
                }
                Val::B(true)
            }
            Expr::Or(v) => {
                for x in v {
                    if self.truth(x)? {
                        return Ok(Val::B(true));
                    }
                }
                Val::B(false)
            }
            Expr::If(c, a, b) => {
                if let Some(v) = self.select(c, a, b)? {
                    return Ok(v);
                }
                if self.truth(c)? {
                    self.eval(a)?
                } else {
                    self.eval(b)?
                }
            }
            Expr::Cast(a, ty) => {
                let v = self.eval(a)?;
                self.cast(v, ty)?
            }
            Expr::Aggregate(v) => Val::Agg(v.iter().map(|x| self.eval(x)).collect::<R<Vec<_>>>()?),
        })
    }

    /// The double `v` computed as `node`, with its value number (one
    /// number for every double of a run that remembers no comparison:
    /// nothing asks for it).
    fn num(&self, node: Node, v: T) -> Val<'a, T> {
        if !self.numbered {
            return Val::F(v, Vn::Node(0));
        }
        let mut numbers = self.shared.numbers.borrow_mut();
        let next = Vn::Node(numbers.len() as u32);
        let n = *numbers.entry(node).or_insert(next);
        if n == next {
            self.shared.nodes.borrow_mut().push((node, v));
        }
        Val::F(v, n)
    }

    /// CBMC's float-overflow and NaN checks on one operation, from the
    /// enclosures (which hold every `f64` result at the run's states): an
    /// infinity or NaN from finite operands, or a NaN from operands that are
    /// not NaN, is a fault of the path, and a path with a fault that holds a
    /// state is not modelled (only where enclosures are computed: an `f64`
    /// run is one state, and the cell engine's CBMC run judges it).
    fn check_float(&self, v: T, operands: &[T]) {
        if !T::numbered() || self.fault.get().is_some() {
            return;
        }
        let nan = |x: &T| x.bounds().0.is_nan() || x.bounds().1.is_nan();
        let from_finite = !finite(&v) && operands.iter().all(finite);
        let new_nan = nan(&v) && !operands.iter().any(nan);
        if from_finite || new_nan {
            self.fault.set(Some(self.loc));
        }
    }

    /// The node and value of a numbered double (`None`: a constant).
    fn node(&self, n: Vn) -> Option<(Node, T)> {
        match n {
            Vn::Node(k) => self.shared.nodes.borrow().get(k as usize).copied(),
            Vn::Const(_) => None,
        }
    }

    /// The enclosure of the double numbered `n`.
    fn value(&self, n: Vn) -> Option<T> {
        match n {
            Vn::Const(b) => T::from(f64::from_bits(b)),
            Vn::Node(_) => self.node(n).map(|(_, v)| v),
        }
    }

    /// A double constant, numbered by its bits.
    fn constant(&self, x: f64) -> Val<'a, T> {
        Val::F(T::from(x).expect("a double is a T"), Vn::Const(x.to_bits()))
    }

    /// The path's states take outcome `r` of `x c y`: remembered by value
    /// number, and as an order between finite doubles (`!(x < y)` is
    /// `x >= y` only without NaN).
    fn learn(&self, c: Cmp, x: (T, Vn), y: (T, Vn), r: bool) {
        if !self.numbered {
            return;
        }
        self.outcomes
            .borrow_mut()
            .insert(outcome_key(c, x.1, y.1), r);
        if !(finite(&x.0) && finite(&y.0)) {
            return;
        }
        let (m, n) = (x.1, y.1);
        let edges: &[(Vn, Vn)] = match (c, r) {
            (Cmp::Lt | Cmp::Le, true) | (Cmp::Gt | Cmp::Ge, false) => &[(m, n)],
            (Cmp::Gt | Cmp::Ge, true) | (Cmp::Lt | Cmp::Le, false) => &[(n, m)],
            (Cmp::Eq, true) | (Cmp::Ne, false) => &[(m, n), (n, m)],
            (Cmp::Eq, false) | (Cmp::Ne, true) => &[],
        };
        for e in edges {
            if self.ordered.borrow_mut().insert(*e) {
                self.order.borrow_mut().push(*e);
            }
        }
    }

    /// `x c y` where no script decision is needed: an outcome of the path,
    /// the region's LPs, the enclosures themselves, or an order of the
    /// path's maxima and minima ([`Self::at_most`], with up to `lps` LPs).
    /// The outcome is learnt.
    fn decided(&self, c: Cmp, x: (T, Vn), y: (T, Vn), lps: usize) -> Option<bool> {
        if self.numbered {
            let key = outcome_key(c, x.1, y.1);
            if let Some(r) = self.outcomes.borrow().get(&key).copied() {
                return Some(r);
            }
        }
        let r = self
            .on_region(c, x.0, y.0)
            .or_else(|| portcheck_float::interval::settled(|| compare(c, &x.0, &y.0)))
            .or_else(|| self.by_order(c, x, y, lps))?;
        self.learn(c, x, y, r);
        Some(r)
    }

    /// `x c y` from `x <= y` or `y <= x` ([`Self::at_most`]); only where
    /// either side is a maximum or minimum (elsewhere the region's LP on
    /// the difference already said all it can).
    fn by_order(&self, c: Cmp, x: (T, Vn), y: (T, Vn), lps: usize) -> Option<bool> {
        if self.region.is_none() || !self.numbered {
            return None;
        }
        let joined = |n: Vn| matches!(self.node(n), Some((Node::Max(..) | Node::Min(..), _)));
        if !(joined(x.1) || joined(y.1)) || !(finite(&x.0) && finite(&y.0)) {
            return None;
        }
        let mut budget = Budget {
            lps,
            pairs: MAX_ORDER_PAIRS,
        };
        let le = |a: Vn, b: Vn, budget: &mut Budget| self.at_most(a, b, budget, 0);
        match c {
            Cmp::Le if le(x.1, y.1, &mut budget) => Some(true),
            Cmp::Gt if le(x.1, y.1, &mut budget) => Some(false),
            Cmp::Ge if le(y.1, x.1, &mut budget) => Some(true),
            Cmp::Lt if le(y.1, x.1, &mut budget) => Some(false),
            _ => None,
        }
    }

    /// Whether `a <= b` at every state of the path: `a` a maximum, each of
    /// its operands; `b` a minimum, each of its; `a` a minimum or `b` a
    /// maximum, one operand suffices; otherwise the path's order, or the
    /// enclosure of `a - b` (an LP on the region while `budget` lasts).
    fn at_most(&self, a: Vn, b: Vn, budget: &mut Budget, depth: usize) -> bool {
        if a == b || self.ordered.borrow().contains(&(a, b)) {
            return true;
        }
        if budget.pairs == 0 {
            return false;
        }
        budget.pairs -= 1;
        let (Some(x), Some(y)) = (self.value(a), self.value(b)) else {
            return false;
        };
        let (na, nb) = (self.node(a).map(|n| n.0), self.node(b).map(|n| n.0));
        let leaf = |n: Option<Node>| !matches!(n, Some(Node::Max(..) | Node::Min(..)));
        let diff = x - y;
        if diff.bounds().1 <= 0.0 {
            return true;
        }
        if leaf(na) && leaf(nb) {
            if budget.lps == 0 {
                return false;
            }
            budget.lps -= 1;
            let (Some((l, d_lo, d_hi)), Some(region)) = (diff.form(), self.region) else {
                return false;
            };
            return matches!(region(&l, d_lo, d_hi, &self.path.borrow()), Some((_, hi)) if hi <= 0.0);
        }
        if depth > MAX_ORDER_DEPTH {
            return false;
        }
        let d = depth + 1;
        match (na, nb) {
            (Some(Node::Max(p, q)), _) => {
                self.at_most(p, b, budget, d) && self.at_most(q, b, budget, d)
            }
            (_, Some(Node::Min(p, q))) => {
                self.at_most(a, p, budget, d) && self.at_most(a, q, budget, d)
            }
            (Some(Node::Min(p, q)), _) => {
                self.at_most(p, b, budget, d) || self.at_most(q, b, budget, d)
            }
            (_, Some(Node::Max(p, q))) => {
                self.at_most(a, p, budget, d) || self.at_most(a, q, budget, d)
            }
            _ => false,
        }
    }

    /// `if (x c y) m = e;` (one assignment jumped over by the guard), where
    /// `m` and `e` are the compared expressions: for finite doubles it
    /// leaves `max(m, e)` or `min(m, e)` in `m` (ties: either side, the
    /// same double up to the sign of zero, which no comparison or sum
    /// with a nonzero operand tells apart; enclosures hold both). Where
    /// the outcome is decided the branch is taken as usual; where it is
    /// open on a region the maximum (minimum) is stored and the run goes
    /// on after the assignment, one path instead of two. The next
    /// instruction's index, or `None`: not this shape (run as usual).
    fn join(
        &mut self,
        g: &'a Expr,
        t: usize,
        pc: usize,
        body: &'a [(Instr, Loc)],
    ) -> R<Option<usize>> {
        if self.region.is_none() || !self.numbered || t != pc + 1 {
            return Ok(None);
        }
        let Some((Instr::Assign(m, e), _)) = body.get(pc) else {
            return Ok(None);
        };
        // The assignment runs when the guard is false.
        let (c, a, b) = match g {
            Expr::Not(inner) => match inner.as_ref() {
                Expr::Cmp(c, a, b) => (*c, a, b),
                _ => return Ok(None),
            },
            Expr::Cmp(c, a, b) => match negated(*c) {
                Some(c) => (c, a, b),
                None => return Ok(None),
            },
            _ => return Ok(None),
        };
        // As `e OP m`: the assignment keeps the larger (OP = >) or smaller.
        let op = if (a.as_ref(), b.as_ref()) == (e, m) {
            c
        } else if (a.as_ref(), b.as_ref()) == (m, e) {
            mirrored(c)
        } else {
            return Ok(None);
        };
        let Some(larger) = keeps_larger(op) else {
            return Ok(None);
        };
        let (Val::F(p, i), Val::F(q, j)) = (self.eval(a)?, self.eval(b)?) else {
            return Ok(None);
        };
        // (`c` may be the guard's negation, which is its complement only
        // without NaN.)
        if !(finite(&p) && finite(&q)) {
            return Ok(None);
        }
        if let Some(r) = self.decided(c, (p, i), (q, j), 0) {
            // Guard false (assignment) when the comparison holds.
            return Ok(Some(if r { pc } else { t }));
        }
        let v = self.extremum(larger, (p, i), (q, j));
        self.store(m, v)?;
        Ok(Some(t))
    }

    /// `x c y ? a : b` with `{a, b}` the compared expressions: as
    /// [`Self::join`], the maximum or minimum where the region leaves the
    /// outcome open; `None`: not this shape, or decided (run as usual).
    fn select(&self, cond: &'a Expr, a: &'a Expr, b: &'a Expr) -> R<Option<Val<'a, T>>> {
        if self.region.is_none() || !self.numbered {
            return Ok(None);
        }
        let Expr::Cmp(c, x, y) = cond else {
            return Ok(None);
        };
        // `x c y ? x : y`: the larger for c = >; `x c y ? y : x` the other.
        let larger = match keeps_larger(*c) {
            Some(l) if (x.as_ref(), y.as_ref()) == (a, b) => l,
            Some(l) if (x.as_ref(), y.as_ref()) == (b, a) => !l,
            _ => return Ok(None),
        };
        let (Val::F(p, i), Val::F(q, j)) = (self.eval(x)?, self.eval(y)?) else {
            return Ok(None);
        };
        if self.decided(*c, (p, i), (q, j), 0).is_some() || !(finite(&p) && finite(&q)) {
            return Ok(None);
        }
        Ok(Some(self.extremum(larger, (p, i), (q, j))))
    }

    /// `max(x, y)` or `min(x, y)` of finite doubles, numbered.
    fn extremum(&self, larger: bool, x: (T, Vn), y: (T, Vn)) -> Val<'a, T> {
        let (m, n) = (x.1.min(y.1), x.1.max(y.1));
        if larger {
            self.num(Node::Max(m, n), x.0.max(y.0))
        } else {
            self.num(Node::Min(m, n), x.0.min(y.0))
        }
    }

    /// The enclosures of the doubles the double `n` is known to be at least
    /// (`Lower`) or at most (`Upper`) on this path, its own first, as
    /// `(l, d)`: `n >= l.z + d` (`<=`). Maxima give their operands (lower),
    /// minima theirs (upper), the path's order the other sides.
    fn bounds(&self, n: Vn, side: Side) -> Vec<Constraint> {
        if !self.numbered || self.region.is_none() {
            return vec![];
        }
        let order = self.order.borrow();
        let mut seen = rustc_hash::FxHashSet::default();
        seen.insert(n);
        let mut todo = vec![n];
        let mut out = vec![];
        while let Some(k) = todo.pop() {
            if out.len() >= MAX_BOUNDS {
                break;
            }
            if let Some((l, d_lo, d_hi)) = self.value(k).and_then(|v| v.form()) {
                out.push((l, if side == Side::Lower { d_lo } else { d_hi }));
            }
            let mut next = vec![];
            match (self.node(k).map(|x| x.0), side) {
                (Some(Node::Max(p, q)), Side::Lower) | (Some(Node::Min(p, q)), Side::Upper) => {
                    next.extend([p, q])
                }
                _ => {}
            }
            for &(x, y) in order.iter() {
                match side {
                    Side::Lower if y == k => next.push(x),
                    Side::Upper if x == k => next.push(y),
                    _ => {}
                }
            }
            for x in next {
                if seen.insert(x) {
                    todo.push(x);
                }
            }
        }
        out
    }

    /// `x c y` decided on the [`Region`] where the box leaves it open.
    fn on_region(&self, c: Cmp, x: T, y: T) -> Option<bool> {
        let region = self.region?;
        let diff = x - y;
        let (lo, hi) = diff.bounds();
        if !(lo <= 0.0 && 0.0 <= hi) {
            return None;
        }
        let (l, d_lo, d_hi) = diff.form()?;
        let (lo, hi) = region(&l, d_lo, d_hi, &self.path.borrow())?;
        if lo > hi {
            // No state follows this path: whatever it computes from here
            // on is not asked about.
            self.vacuous.set(true);
            return Some(true);
        }
        let (neg, pos, nonpos, nonneg) = (hi < 0.0, lo > 0.0, hi <= 0.0, lo >= 0.0);
        let decided = |yes: bool, no: bool| {
            if yes {
                Some(true)
            } else if no {
                Some(false)
            } else {
                None
            }
        };
        match c {
            Cmp::Lt => decided(neg, nonneg),
            Cmp::Le => decided(nonpos, pos),
            Cmp::Gt => decided(pos, nonpos),
            Cmp::Ge => decided(nonneg, neg),
            Cmp::Eq => decided(false, neg || pos),
            Cmp::Ne => decided(neg || pos, false),
        }
    }

    /// The states that take outcome `r` of an open comparison `x c y`
    /// satisfy it in `f64`, so their real difference `x - y`, which lies in
    /// `l.z + [d_lo, d_hi]`, has its sign: `x < y` gives `l.z <= -d_lo`,
    /// `x >= y` gives `-l.z <= d_hi`, `x == y` both. A form exists only for
    /// finite values (no NaN, for which every ordered comparison is false);
    /// `x != y` and a false `x == y` constrain nothing convex.
    fn taken(&self, c: Cmp, r: bool, x: T, y: T) {
        if self.region.is_none() {
            return;
        }
        // A coordinate against a double (or another coordinate): the
        // difference `l.z + d` exactly, and a strict outcome kept strict.
        let exact = match (x.exact_form(), y.exact_form()) {
            (Some((lx, dx)), Some((ly, dy))) if dx == 0.0 || dy == 0.0 => {
                let l: Vec<f64> = lx.iter().zip(&ly).map(|(a, b)| a - b).collect();
                Some((l, dx - dy))
            }
            _ => None,
        };
        let Some((l, d_lo, d_hi)) = exact
            .clone()
            .map(|(l, d)| (l, d, d))
            .or_else(|| (x - y).form())
        else {
            return;
        };
        let neg: Vec<f64> = l.iter().map(|a| -a).collect();
        if exact.is_some() {
            let mut strict = self.strict.borrow_mut();
            match (c, r) {
                (Cmp::Lt, true) | (Cmp::Ge, false) => strict.push((l.clone(), -d_lo)),
                (Cmp::Gt, true) | (Cmp::Le, false) => strict.push((neg.clone(), d_hi)),
                _ => {}
            }
        }
        let below = (l.clone(), -d_lo);
        let above = (neg, d_hi);
        let mut path = self.path.borrow_mut();
        match (c, r) {
            (Cmp::Lt | Cmp::Le, true) | (Cmp::Gt | Cmp::Ge, false) => path.push(below),
            (Cmp::Gt | Cmp::Ge, true) | (Cmp::Lt | Cmp::Le, false) => path.push(above),
            (Cmp::Eq, true) | (Cmp::Ne, false) => path.extend([below, above]),
            (Cmp::Eq, false) | (Cmp::Ne, true) => {}
        }
    }

    /// An element of an aggregate that is not an object (indexed in place).
    fn by_value(&self, e: &'a Expr) -> R<Val<'a, T>> {
        let (a, step) = match e {
            Expr::Index(a, i) => (a, Step::Index(self.index(i)?)),
            Expr::Member(a, k) => (a, Step::Member(*k)),
            _ => return self.no("an access to a value that is not an object"),
        };
        let v = self.eval(a)?;
        self.walk(&v, &[step]).cloned()
    }

    /// `p + k`: the last array index moves (`k = 0` for a pointer to a
    /// single object); the result is checked on access.
    fn offset(&self, mut p: Place<'a>, k: i128) -> R<Place<'a>> {
        if k == 0 {
            return Ok(p);
        }
        match p.path.last_mut() {
            Some(Step::Index(i)) => {
                *i += k;
                Ok(p)
            }
            _ => self.no("pointer arithmetic on a pointer to a single object"),
        }
    }

    fn state(&self, k: i128) -> R<Val<'a, T>> {
        match usize::try_from(k).ok().and_then(|k| self.z.get(k)) {
            Some(x) => Ok(self.num(Node::Input(k as usize), *x)),
            None => self.no(format!(
                "a read of z[{k}], outside the {} state coordinates",
                self.z.len()
            )),
        }
    }

    fn int_op(&self, op: Arith, x: i128, y: i128, signed: bool, width: u32) -> R<i128> {
        if matches!(op, Arith::Div | Arith::Rem) && y == 0 {
            return self.no("an integer division by zero");
        }
        let r = match op {
            Arith::Add => x + y,
            Arith::Sub => x - y,
            Arith::Mul => x.checked_mul(y).unwrap_or(i128::MAX),
            // C truncates toward zero, as Rust does.
            Arith::Div => x / y,
            Arith::Rem => x % y,
        };
        let (lo, hi) = int_range(signed, width);
        if signed {
            if r < lo || r > hi {
                return self.no("a signed integer overflow");
            }
            Ok(r)
        } else {
            Ok(r.rem_euclid(hi + 1))
        }
    }

    fn cast(&self, v: Val<'a, T>, ty: &Ty) -> R<Val<'a, T>> {
        const EXACT: i128 = 1 << 53;
        Ok(match (v, ty) {
            (v @ Val::F(..), Ty::F64) => v,
            (Val::I(i), Ty::F64) if (-EXACT..=EXACT).contains(&i) => self.constant(i as f64),
            (Val::B(b), Ty::F64) => self.constant(if b { 1.0 } else { 0.0 }),
            (Val::I(i), Ty::Int { signed, width }) => {
                let (lo, hi) = int_range(*signed, *width);
                if *signed {
                    if i < lo || i > hi {
                        return self.no(
                            "a conversion to a signed integer type that does not hold the value",
                        );
                    }
                    Val::I(i)
                } else {
                    Val::I(i.rem_euclid(hi + 1))
                }
            }
            (Val::B(b), Ty::Int { .. }) => Val::I(b as i128),
            (Val::F(x, _), Ty::Int { signed, width }) => Val::I(self.truncate(x, *signed, *width)?),
            (Val::I(i), Ty::Bool) => Val::B(i != 0),
            (Val::B(b), Ty::Bool) => Val::B(b),
            (Val::F(x, _), Ty::Bool) => Val::B(x != T::zero()),
            (p @ Val::Ptr(_), Ty::Ptr(_)) => p,
            (v @ Val::Agg(_), Ty::Array(..) | Ty::Struct(_)) => v,
            _ => return self.no(format!("a conversion to {ty:?}")),
        })
    }

    /// `(int)x`: C truncates toward zero; undefined (declined) when the
    /// value may not fit. `trunc(x) >= c` is `x >= c` for `c >= 1` and
    /// `x > c - 1` for `c <= 0`: comparisons with exact constants.
    fn truncate(&self, x: T, signed: bool, width: u32) -> R<i128> {
        let (lo, hi) = x.bounds();
        let (tmin, tmax) = int_range(signed, width);
        if !(lo.is_finite() && hi.is_finite())
            || lo.trunc() < tmin as f64
            || hi.trunc() > tmax as f64
        {
            return self.no("a conversion of a double to an integer type that may not hold it");
        }
        let (a, b) = (lo.trunc() as i128, hi.trunc() as i128);
        if b - a > 64 {
            return self.no("a conversion of a double to an integer over more than 64 values");
        }
        let c = |k: i128| T::from(k as f64).expect("exact");
        for k in a + 1..=b {
            let reaches = if k >= 1 { x >= c(k) } else { x > c(k - 1) };
            if !reaches {
                return Ok(k - 1);
            }
        }
        Ok(b)
    }

    fn store(&mut self, lhs: &'a Expr, v: Val<'a, T>) -> R<()> {
        let Some(p) = self.place(lhs)? else {
            return self.no("an assignment to a value that is not an object");
        };
        let (depth, name, decl) = match p.obj {
            Obj::Local { depth, name, decl } => (depth, name, decl),
            Obj::State => return self.no("an assignment to the state array"),
            Obj::Constant(name) => {
                return self.no(format!("an assignment to the constant `{name}`"))
            }
        };
        let loc = self.loc.clone();
        let no = |what: String| {
            Err(NotModelled {
                what,
                at: loc.clone(),
            })
        };
        let mut slot = match self
            .frames
            .get_mut(depth)
            .and_then(|f| f.vars.get_mut(name))
        {
            Some((d, v)) if *d == decl => v,
            _ => return no(format!("an access to `{name}` after its lifetime")),
        };
        for s in &p.path {
            let Val::Agg(items) = slot else {
                return no("an element of a value that is not an array or struct".into());
            };
            let len = items.len();
            let k = match *s {
                Step::Index(i) => usize::try_from(i).ok(),
                Step::Member(k) => Some(k),
            };
            slot = match k.and_then(|k| items.get_mut(k)) {
                Some(x) => x,
                None => {
                    return no(format!(
                        "an access at {s:?} outside the {len} elements of its object"
                    ))
                }
            };
        }
        *slot = v;
        Ok(())
    }
}
