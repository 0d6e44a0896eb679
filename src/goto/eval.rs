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
//! * integers are only concrete (`i128` with the C type's width: unsigned
//!   wraps, signed overflow, division by zero and out-of-range conversions
//!   are [`NotModelled`]); a double converted to an integer is concrete on
//!   each path: `trunc(x) >= c` is decided by comparisons of `x` with exact
//!   constants (split or enumerated like any other);
//! * memory is the frame's variables, the adapter's state array `z`
//!   (pointer = index into it, checked in bounds) and constant objects with
//!   their initial values from the symbol table; anything else
//!   (uninitialised reads, other pointers, writable statics, which CBMC
//!   checks for every value, recursion, more than [`MAX_STEPS`]
//!   instructions) is [`NotModelled`].

use super::program::{
    Arith, Callee, Cmp, Expr, Instr, Library, Loc, NotModelled, Program, Ty, ENTRY,
};
use portcheck_float::{Affine, Float, Interval};

/// Instructions one evaluation may execute (loops over constant tables fit; a
/// loop that does not end within it declines).
pub const MAX_STEPS: usize = 1_000_000;

/// A number type that encloses `f64` arithmetic.
pub trait Domain: Float {
    /// Bounds of every value it stands for (NaN: anything).
    fn bounds(&self) -> (f64, f64);
}
impl Domain for f64 {
    fn bounds(&self) -> (f64, f64) {
        (*self, *self)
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
}

#[derive(Debug, Clone)]
enum Val<T> {
    F(T),
    I(i128),
    B(bool),
    /// A pointer into the state array: the index of the element.
    State(i128),
    Agg(Vec<Val<T>>),
    Undef,
}

struct Run<'a, T> {
    prog: &'a Program,
    z: &'a [T],
    steps: usize,
    stack: Vec<&'a str>,
    loc: Loc,
}

type R<X> = Result<X, NotModelled>;

fn undef_of<T>(t: &Ty) -> Val<T> {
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
    let mut run = Run {
        prog,
        z,
        steps: 0,
        stack: vec![],
        loc: Loc::default(),
    };
    match run.call(ENTRY, vec![Val::State(0)])? {
        Val::F(x) => Ok(x),
        _ => run.no("an entry point that does not return a double"),
    }
}

impl<'a, T: Domain> Run<'a, T> {
    fn no<X>(&self, what: impl Into<String>) -> R<X> {
        Err(NotModelled {
            what: what.into(),
            at: self.loc.clone(),
        })
    }

    fn call(&mut self, name: &'a str, args: Vec<Val<T>>) -> R<Val<T>> {
        let prog = self.prog;
        let Some(f) = prog.functions.get(name) else {
            return self.no(format!("the function `{name}`"));
        };
        if self.stack.contains(&name) {
            return self.no(format!("recursion (`{name}`)"));
        }
        if f.params.len() != args.len() {
            return self.no(format!("a call of `{name}` with {} arguments", args.len()));
        }
        self.stack.push(name);
        let mut frame: std::collections::HashMap<&'a str, Val<T>> =
            f.params.iter().map(String::as_str).zip(args).collect();
        let mut ret = Val::Undef;
        let mut pc = 0;
        while pc < f.body.len() {
            self.steps += 1;
            let (ins, loc) = &f.body[pc];
            self.loc = loc.clone();
            if self.steps > MAX_STEPS {
                return self.no(format!(
                    "more than {MAX_STEPS} executed instructions (a loop that does not end within the bound)"
                ));
            }
            pc += 1;
            match ins {
                Instr::Decl(v, t) => {
                    frame.insert(v.as_str(), undef_of(t));
                }
                Instr::Skip => {}
                Instr::Assign(lhs, rhs) => {
                    let v = self.eval(&frame, rhs)?;
                    self.store(&mut frame, lhs, v)?;
                }
                Instr::Goto(g, t) => {
                    if self.truth(&frame, g)? {
                        pc = *t;
                    }
                }
                Instr::Return(e) => {
                    ret = match e {
                        Some(e) => self.eval(&frame, e)?,
                        None => Val::Undef,
                    }
                }
                Instr::End => break,
                Instr::Call { lhs, callee, args } => {
                    let vals = args
                        .iter()
                        .map(|a| self.eval(&frame, a))
                        .collect::<R<Vec<_>>>()?;
                    let out = match callee {
                        Callee::Body(n) => {
                            let v = self.call(n, vals)?;
                            self.loc = loc.clone();
                            v
                        }
                        Callee::Library(l) => self.library(*l, vals)?,
                    };
                    if let Some(lhs) = lhs {
                        self.store(&mut frame, lhs, out)?;
                    }
                }
            }
        }
        self.stack.pop();
        Ok(ret)
    }

    fn library(&self, l: Library, args: Vec<Val<T>>) -> R<Val<T>> {
        let f = |i: usize| match args.get(i) {
            Some(Val::F(x)) => Ok(*x),
            _ => self.no(format!("a call of {l:?} without double arguments")),
        };
        Ok(Val::F(match l {
            Library::Fabs => f(0)?.abs(),
            Library::Sqrt => f(0)?.sqrt(),
            // C's fmin/fmax return the other operand for one NaN, as Rust's min/max.
            Library::Fmin => f(0)?.min(f(1)?),
            Library::Fmax => f(0)?.max(f(1)?),
        }))
    }

    fn truth(&self, frame: &Frame<'a, T>, e: &Expr) -> R<bool> {
        match self.eval(frame, e)? {
            Val::B(b) => Ok(b),
            _ => self.no("a condition that is not boolean"),
        }
    }

    fn read(&self, frame: &Frame<'a, T>, name: &str) -> R<Val<T>> {
        if let Some(v) = frame.get(name) {
            return Ok(v.clone());
        }
        if let Some((_, init)) = self.prog.constants.get(name) {
            // Initial values are constant expressions (no frame needed).
            return self.eval(&Frame::new(), init);
        }
        if self.prog.writable.contains(name) {
            return self.no(format!(
                "a read of `{name}`, a static the code may write (CBMC checks every value of it)"
            ));
        }
        self.no(format!("a read of `{name}`"))
    }

    fn eval(&self, frame: &Frame<'a, T>, e: &Expr) -> R<Val<T>> {
        Ok(match e {
            Expr::Sym(s) => match self.read(frame, s)? {
                Val::Undef => return self.no(format!("a read of `{s}` before it is set")),
                v => v,
            },
            Expr::Float(x) => Val::F(T::from(*x).expect("a double is a T")),
            Expr::Int(i, _) => Val::I(*i),
            Expr::Bool(b) => Val::B(*b),
            Expr::Arith(op, a, b, ty) => {
                let (x, y) = (self.eval(frame, a)?, self.eval(frame, b)?);
                match (x, y, ty) {
                    (Val::F(x), Val::F(y), Ty::F64) => Val::F(match op {
                        Arith::Add => x + y,
                        Arith::Sub => x - y,
                        Arith::Mul => x * y,
                        Arith::Div => x / y,
                        Arith::Rem => return self.no("the remainder of doubles"),
                    }),
                    (Val::I(x), Val::I(y), Ty::Int { signed, width }) => {
                        Val::I(self.int_op(*op, x, y, *signed, *width)?)
                    }
                    (Val::State(p), Val::I(k), Ty::Ptr) => match op {
                        Arith::Add => Val::State(p + k),
                        Arith::Sub => Val::State(p - k),
                        _ => return self.no("pointer arithmetic other than + and -"),
                    },
                    _ => return self.no(format!("{op:?} on these operand types")),
                }
            }
            Expr::Neg(a, _) => match self.eval(frame, a)? {
                Val::F(x) => Val::F(-x),
                Val::I(_) => return self.no("the negation of an integer"),
                _ => return self.no("a negation of this type"),
            },
            Expr::Cmp(c, a, b) => {
                let (x, y) = (self.eval(frame, a)?, self.eval(frame, b)?);
                Val::B(match (x, y) {
                    (Val::F(x), Val::F(y)) => match c {
                        Cmp::Lt => x < y,
                        Cmp::Le => x <= y,
                        Cmp::Gt => x > y,
                        Cmp::Ge => x >= y,
                        Cmp::Eq => x == y,
                        Cmp::Ne => x != y,
                    },
                    (Val::I(x), Val::I(y)) => match c {
                        Cmp::Lt => x < y,
                        Cmp::Le => x <= y,
                        Cmp::Gt => x > y,
                        Cmp::Ge => x >= y,
                        Cmp::Eq => x == y,
                        Cmp::Ne => x != y,
                    },
                    (Val::B(x), Val::B(y)) if matches!(c, Cmp::Eq | Cmp::Ne) => {
                        (x == y) == (*c == Cmp::Eq)
                    }
                    _ => return self.no("a comparison of these operand types"),
                })
            }
            Expr::Not(a) => Val::B(!self.truth(frame, a)?),
            Expr::And(v) => {
                for x in v {
                    if !self.truth(frame, x)? {
                        return Ok(Val::B(false));
                    }
                }
                Val::B(true)
            }
            Expr::Or(v) => {
                for x in v {
                    if self.truth(frame, x)? {
                        return Ok(Val::B(true));
                    }
                }
                Val::B(false)
            }
            Expr::If(c, a, b) => {
                if self.truth(frame, c)? {
                    self.eval(frame, a)?
                } else {
                    self.eval(frame, b)?
                }
            }
            Expr::Cast(a, ty) => {
                let v = self.eval(frame, a)?;
                self.cast(v, ty)?
            }
            Expr::Index(a, i) => {
                let Val::I(i) = self.eval(frame, i)? else {
                    return self.no("an index that is not an integer");
                };
                match self.eval(frame, a)? {
                    Val::Agg(mut v) => {
                        if i < 0 || i as usize >= v.len() {
                            return self.no(format!("an array index {i} outside [0, {})", v.len()));
                        }
                        v.swap_remove(i as usize)
                    }
                    Val::State(p) => self.state(p + i)?,
                    _ => return self.no("an index into a non-array"),
                }
            }
            Expr::Member(a, k) => match self.eval(frame, a)? {
                Val::Agg(mut v) if *k < v.len() => v.swap_remove(*k),
                _ => return self.no("a member of a non-struct"),
            },
            Expr::Deref(p) => match self.eval(frame, p)? {
                Val::State(k) => self.state(k)?,
                _ => return self.no("a dereference of a pointer other than the state array"),
            },
            Expr::Aggregate(v) => Val::Agg(
                v.iter()
                    .map(|x| self.eval(frame, x))
                    .collect::<R<Vec<_>>>()?,
            ),
        })
    }

    fn state(&self, k: i128) -> R<Val<T>> {
        match usize::try_from(k).ok().and_then(|k| self.z.get(k)) {
            Some(x) => Ok(Val::F(*x)),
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

    fn cast(&self, v: Val<T>, ty: &Ty) -> R<Val<T>> {
        const EXACT: i128 = 1 << 53;
        Ok(match (v, ty) {
            (Val::F(x), Ty::F64) => Val::F(x),
            (Val::I(i), Ty::F64) if (-EXACT..=EXACT).contains(&i) => {
                Val::F(T::from(i as f64).expect("exact"))
            }
            (Val::B(b), Ty::F64) => Val::F(if b { T::one() } else { T::zero() }),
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
            (Val::F(x), Ty::Int { signed, width }) => Val::I(self.truncate(x, *signed, *width)?),
            (Val::I(i), Ty::Bool) => Val::B(i != 0),
            (Val::B(b), Ty::Bool) => Val::B(b),
            (Val::F(x), Ty::Bool) => Val::B(x != T::zero()),
            (Val::State(k), Ty::Ptr) => Val::State(k),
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

    fn store(&self, frame: &mut Frame<'a, T>, lhs: &'a Expr, v: Val<T>) -> R<()> {
        // The path from a frame variable to the stored element.
        let mut path = vec![];
        let mut e = lhs;
        let root = loop {
            match e {
                Expr::Sym(s) => break s.as_str(),
                Expr::Index(a, i) => {
                    let Val::I(i) = self.eval(frame, i)? else {
                        return self.no("an index that is not an integer");
                    };
                    path.push(i);
                    e = a;
                }
                Expr::Member(a, k) => {
                    path.push(*k as i128);
                    e = a;
                }
                _ => return self.no("an assignment through a pointer"),
            }
        };
        let Some(mut slot) = frame.get_mut(root) else {
            return self.no(format!(
                "an assignment to `{root}`, which is not a local variable"
            ));
        };
        for i in path.iter().rev() {
            let Val::Agg(v) = slot else {
                return self.no("an element of a non-aggregate");
            };
            let len = v.len();
            slot = match usize::try_from(*i).ok().and_then(|i| v.get_mut(i)) {
                Some(x) => x,
                None => return self.no(format!("an array index {i} outside [0, {len})")),
            };
        }
        *slot = v;
        Ok(())
    }
}

type Frame<'a, T> = std::collections::HashMap<&'a str, Val<T>>;
