//! The goto program of a C controller as goto-cc compiles it from the
//! sources CBMC checks, read from `goto-instrument --show-goto-functions
//! --json-ui` and `--show-symbol-table --json-ui`, into the small language
//! [`crate::goto::eval`] runs.
//!
//! An allow-list: every instruction kind, expression id and type below is
//! one the evaluator gives CBMC's meaning to; anything else is
//! [`NotModelled`], naming it and its file:line, and the job goes to the
//! cell engine. Floating point is `floatbv` of width 64 only (a `float`
//! would need correct rounding to single precision, not modelled).

use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};

/// The entry every engine calls (the adapter's function).
pub const ENTRY: &str = crate::controller::ADAPTER_FN;

/// Where an instruction comes from.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Loc {
    pub file: String,
    pub line: u32,
}

impl std::fmt::Display for Loc {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let file = std::path::Path::new(&self.file)
            .file_name()
            .map_or(self.file.clone(), |n| n.to_string_lossy().into_owned());
        write!(f, "{file}:{}", self.line)
    }
}

/// A construct the evaluator does not model: the job falls back to the cell engine.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("not modelled: {what} at {at}")]
pub struct NotModelled {
    pub what: String,
    pub at: Loc,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Ty {
    F64,
    Int {
        signed: bool,
        width: u32,
    },
    Bool,
    /// A pointer to an object of the type (see [`crate::goto::eval`] for
    /// the objects a pointer may point into).
    Ptr(Box<Ty>),
    Array(Box<Ty>, usize),
    /// Struct components in order (padding included).
    Struct(Vec<(String, Ty)>),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Arith {
    Add,
    Sub,
    Mul,
    Div,
    Rem,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Cmp {
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
}

/// A library function with a sound enclosure (IEEE 754: exact or correctly rounded).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Library {
    Fabs,
    Fmin,
    Fmax,
    Sqrt,
}

impl Library {
    fn of(name: &str) -> Option<Library> {
        Some(match name {
            "fabs" => Library::Fabs,
            "fmin" => Library::Fmin,
            "fmax" => Library::Fmax,
            "sqrt" => Library::Sqrt,
            _ => return None,
        })
    }
}

#[derive(Debug, Clone, PartialEq)]
pub enum Expr {
    Sym(String),
    Float(f64),
    /// An integer constant of its type (value already in range).
    Int(i128, Ty),
    Bool(bool),
    Arith(Arith, Box<Expr>, Box<Expr>, Ty),
    Neg(Box<Expr>, Ty),
    Cmp(Cmp, Box<Expr>, Box<Expr>),
    Not(Box<Expr>),
    And(Vec<Expr>),
    Or(Vec<Expr>),
    If(Box<Expr>, Box<Expr>, Box<Expr>),
    Cast(Box<Expr>, Ty),
    Index(Box<Expr>, Box<Expr>),
    /// Component by position.
    Member(Box<Expr>, usize),
    Deref(Box<Expr>),
    /// `&lvalue`.
    AddressOf(Box<Expr>),
    Aggregate(Vec<Expr>),
}

#[derive(Debug, Clone, PartialEq)]
pub enum Instr {
    Decl(String, Ty),
    /// The end of a variable's lifetime.
    Dead(String),
    Skip,
    Assign(Expr, Expr),
    /// Jump to instruction index `target` when `guard` holds.
    Goto(Expr, usize),
    Return(Option<Expr>),
    End,
    Call {
        lhs: Option<Expr>,
        callee: Callee,
        args: Vec<Expr>,
    },
}

#[derive(Debug, Clone, PartialEq)]
pub enum Callee {
    Body(String),
    Library(Library),
}

#[derive(Debug, Clone)]
pub struct Function {
    pub params: Vec<String>,
    pub body: Vec<(Instr, Loc)>,
    pub flow: super::flow::Flow,
}

impl Function {
    pub fn new(params: Vec<String>, body: Vec<(Instr, Loc)>) -> Function {
        let flow = super::flow::Flow::of(&body);
        Function { params, body, flow }
    }
}

/// The functions reachable from [`ENTRY`] and the constant objects they read.
#[derive(Debug, Clone)]
pub struct Program {
    pub functions: BTreeMap<String, Function>,
    /// Objects of static lifetime that are `const`, with their initial values.
    pub constants: BTreeMap<String, (Ty, Expr)>,
    /// Writable statics (CBMC checks every value of them): a read declines.
    pub writable: BTreeSet<String>,
}

fn id(v: &Value) -> &str {
    v["id"].as_str().unwrap_or("")
}
fn named<'a>(v: &'a Value, k: &str) -> &'a Value {
    &v["namedSub"][k]
}
fn subs(v: &Value) -> Vec<&Value> {
    v["sub"]
        .as_array()
        .map(|a| a.iter().collect())
        .unwrap_or_default()
}

struct Ctx<'a> {
    /// Struct tags of the symbol table.
    tags: &'a BTreeMap<String, Value>,
    loc: Loc,
}

impl Ctx<'_> {
    fn no<T>(&self, what: impl Into<String>) -> Result<T, NotModelled> {
        Err(NotModelled {
            what: what.into(),
            at: self.loc.clone(),
        })
    }

    fn ty(&self, t: &Value) -> Result<Ty, NotModelled> {
        let width = || {
            named(t, "width")["id"]
                .as_str()
                .and_then(|w| w.parse::<u32>().ok())
        };
        match id(t) {
            "floatbv" if width() == Some(64) && named(t, "f")["id"] == "52" => Ok(Ty::F64),
            "floatbv" => self.no(format!(
                "the floating type of width {} (only double is modelled)",
                width().unwrap_or(0)
            )),
            "signedbv" | "unsignedbv" | "c_bool" | "c_enum_tag" if width().is_some() => {
                Ok(Ty::Int {
                    signed: id(t) == "signedbv",
                    width: width().unwrap_or(0),
                })
            }
            "bool" => Ok(Ty::Bool),
            "pointer" => match subs(t).first() {
                Some(s) if id(s) != "empty" && id(s) != "code" => {
                    Ok(Ty::Ptr(Box::new(self.ty(s)?)))
                }
                _ => self.no("a pointer to void or to a function"),
            },
            "array" => {
                let elem = self.ty(subs(t).first().copied().unwrap_or(&Value::Null))?;
                let size = named(t, "size");
                let n = (id(size) == "constant")
                    .then(|| named(size, "value")["id"].as_str())
                    .flatten()
                    .and_then(|h| usize::from_str_radix(h, 16).ok());
                match n {
                    Some(n) => Ok(Ty::Array(Box::new(elem), n)),
                    None => self.no("an array without constant size"),
                }
            }
            "struct_tag" => {
                let tag = named(t, "identifier")["id"].as_str().unwrap_or("");
                let Some(s) = self.tags.get(tag) else {
                    return self.no(format!("the type `{tag}`"));
                };
                let comps = &s["namedSub"]["components"];
                let mut out = vec![];
                for c in subs(comps) {
                    let name = named(c, "name")["id"].as_str().unwrap_or("").to_string();
                    out.push((name, self.ty(named(c, "type"))?));
                }
                Ok(Ty::Struct(out))
            }
            other => self.no(format!("the type `{other}`")),
        }
    }

    fn expr(&self, e: &Value) -> Result<Expr, NotModelled> {
        let ty = || self.ty(named(e, "type"));
        let s = subs(e);
        let one = |i: usize| -> Result<Box<Expr>, NotModelled> {
            match s.get(i) {
                Some(x) => Ok(Box::new(self.expr(x)?)),
                None => self.no(format!("`{}` with missing operands", id(e))),
            }
        };
        let all = || {
            s.iter()
                .map(|x| self.expr(x))
                .collect::<Result<Vec<_>, _>>()
        };
        // Binary operators with more than two operands (CBMC's `+` can be n-ary) fold left.
        let fold = |mk: &dyn Fn(Box<Expr>, Box<Expr>) -> Expr| -> Result<Expr, NotModelled> {
            if s.len() < 2 {
                return self.no(format!("`{}` with {} operands", id(e), s.len()));
            }
            let mut acc = self.expr(s[0])?;
            for x in &s[1..] {
                acc = mk(Box::new(acc), Box::new(self.expr(x)?));
            }
            Ok(acc)
        };
        Ok(match id(e) {
            "symbol" => Expr::Sym(
                named(e, "identifier")["id"]
                    .as_str()
                    .unwrap_or("")
                    .to_string(),
            ),
            "constant" => {
                let v = named(e, "value")["id"].as_str().unwrap_or("");
                match ty()? {
                    Ty::F64 => match u64::from_str_radix(v, 16) {
                        Ok(b) => Expr::Float(f64::from_bits(b)),
                        Err(_) => return self.no(format!("the double constant `{v}`")),
                    },
                    Ty::Bool => Expr::Bool(v == "true"),
                    t @ Ty::Int { signed, width } => {
                        let Ok(bits) = u128::from_str_radix(v, 16) else {
                            return self.no(format!("the integer constant `{v}`"));
                        };
                        let val = if signed && width < 128 && bits >> (width - 1) & 1 == 1 {
                            bits as i128 - (1i128 << width)
                        } else {
                            bits as i128
                        };
                        Expr::Int(val, t)
                    }
                    Ty::Ptr(_) => return self.no("a pointer constant"),
                    _ => return self.no("a constant of this type"),
                }
            }
            op @ ("+" | "-" | "*" | "/" | "mod") => {
                let a = match op {
                    "+" => Arith::Add,
                    "-" => Arith::Sub,
                    "*" => Arith::Mul,
                    "/" => Arith::Div,
                    _ => Arith::Rem,
                };
                let t = ty()?;
                fold(&|x, y| Expr::Arith(a, x, y, t.clone()))?
            }
            "unary-" => Expr::Neg(one(0)?, ty()?),
            // goto-cc writes `==` / `!=` of doubles as the IEEE comparisons
            // (NaN unequal to everything, +0 equal to -0): those of `T`.
            op @ ("<"
            | "<="
            | ">"
            | ">="
            | "="
            | "notequal"
            | "ieee_float_equal"
            | "ieee_float_notequal") => {
                let c = match op {
                    "<" => Cmp::Lt,
                    "<=" => Cmp::Le,
                    ">" => Cmp::Gt,
                    ">=" => Cmp::Ge,
                    "=" | "ieee_float_equal" => Cmp::Eq,
                    _ => Cmp::Ne,
                };
                Expr::Cmp(c, one(0)?, one(1)?)
            }
            "not" => Expr::Not(one(0)?),
            "and" => Expr::And(all()?),
            "or" => Expr::Or(all()?),
            "if" => Expr::If(one(0)?, one(1)?, one(2)?),
            "typecast" => {
                let to = ty()?;
                // A pointer converts only to its own type (no punning).
                if let Ty::Ptr(_) = to {
                    let from = s.first().map(|x| self.ty(named(x, "type")));
                    if from != Some(Ok(to.clone())) {
                        return self.no("a conversion between pointer types");
                    }
                }
                Expr::Cast(one(0)?, to)
            }
            // Indexing a pointer is `*(p + i)`: only arrays are indexed in place.
            "index" => match s.first().map(|x| self.ty(named(x, "type"))) {
                Some(Ok(t @ Ty::Ptr(_))) => {
                    Expr::Deref(Box::new(Expr::Arith(Arith::Add, one(0)?, one(1)?, t)))
                }
                _ => Expr::Index(one(0)?, one(1)?),
            },
            "address_of" => Expr::AddressOf(one(0)?),
            "member" => {
                let name = named(e, "component_name")["id"].as_str().unwrap_or("");
                let Some(base) = s.first() else {
                    return self.no("a member access without operand");
                };
                let Ty::Struct(comps) = self.ty(named(base, "type"))? else {
                    return self.no("a member access on a non-struct");
                };
                match comps.iter().position(|(n, _)| n == name) {
                    Some(i) => Expr::Member(one(0)?, i),
                    None => return self.no(format!("the member `{name}`")),
                }
            }
            "dereference" => Expr::Deref(one(0)?),
            "struct" | "array" => {
                ty()?;
                Expr::Aggregate(all()?)
            }
            other => return self.no(format!("the expression `{other}`")),
        })
    }
}

fn is_void_of_symbol(e: &Value) -> bool {
    id(e) == "typecast"
        && id(named(e, "type")) == "empty"
        && matches!(subs(e).as_slice(), [x] if id(x) == "symbol")
}

/// The instruction's source location (`sourceLocation` of the JSON).
fn loc_of(ins: &Value) -> Loc {
    let l = &ins["sourceLocation"];
    Loc {
        file: l["file"].as_str().unwrap_or("?").to_string(),
        line: l["line"].as_str().and_then(|x| x.parse().ok()).unwrap_or(0),
    }
}

/// `N: ...` label and `GOTO N` target of an instruction's text.
fn label_and_target(text: &str) -> (Option<u64>, Option<u64>) {
    let line = text.lines().nth(1).unwrap_or("").trim();
    let label = line
        .split_once(": ")
        .and_then(|(l, _)| l.parse::<u64>().ok());
    let target = line
        .rsplit_once("GOTO ")
        .and_then(|(_, t)| t.trim().parse::<u64>().ok());
    (label, target)
}

/// Build the program of [`ENTRY`] from the two JSON listings.
pub fn parse(functions_json: &[u8], symbols_json: &[u8]) -> Result<Program, NotModelled> {
    let bad = |what: String| NotModelled {
        what,
        at: Loc::default(),
    };
    let fj: Value = serde_json::from_slice(functions_json)
        .map_err(|e| bad(format!("goto-instrument's function listing ({e})")))?;
    let sj: Value = serde_json::from_slice(symbols_json)
        .map_err(|e| bad(format!("goto-instrument's symbol table ({e})")))?;
    let table = sj
        .as_array()
        .and_then(|m| m.iter().find_map(|x| x.get("symbolTable")))
        .and_then(|t| t.as_object())
        .ok_or_else(|| bad("an empty symbol table".into()))?;
    let tags: BTreeMap<String, Value> = table
        .iter()
        .filter(|(_, s)| s["isType"].as_bool() == Some(true) && s["type"]["id"] == "struct")
        .map(|(k, s)| (k.clone(), s["type"].clone()))
        .collect();
    let listed: BTreeMap<&str, &Value> = fj
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|m| m.get("functions").and_then(|f| f.as_array()))
        .flatten()
        .filter(|f| f["isBodyAvailable"].as_bool() == Some(true))
        .filter_map(|f| Some((f["name"].as_str()?, f)))
        .collect();
    let mut prog = Program {
        functions: BTreeMap::new(),
        constants: BTreeMap::new(),
        writable: BTreeSet::new(),
    };
    let mut todo = vec![ENTRY.to_string()];
    while let Some(name) = todo.pop() {
        if prog.functions.contains_key(&name) {
            continue;
        }
        let Some(f) = listed.get(name.as_str()) else {
            return Err(bad(format!("the function `{name}` (no body)")));
        };
        let mut ctx = Ctx {
            tags: &tags,
            loc: Loc::default(),
        };
        let params: Vec<String> = subs(&table[&name]["type"]["namedSub"]["parameters"])
            .iter()
            .map(|p| {
                named(p, "#identifier")["id"]
                    .as_str()
                    .unwrap_or("")
                    .to_string()
            })
            .collect();
        let raw = f["instructions"].as_array().cloned().unwrap_or_default();
        let mut labels = BTreeMap::new();
        for (i, ins) in raw.iter().enumerate() {
            if let (Some(l), _) = label_and_target(ins["instruction"].as_str().unwrap_or("")) {
                labels.insert(l, i);
            }
        }
        let mut body = vec![];
        for ins in &raw {
            ctx.loc = loc_of(ins);
            let ops: Vec<&Value> = ins["operands"]
                .as_array()
                .map(|a| a.iter().collect())
                .unwrap_or_default();
            let op = |i: usize| ops.get(i).copied().unwrap_or(&Value::Null);
            let kind = ins["instructionId"].as_str().unwrap_or("");
            let instr = match kind {
                "DECL" => Instr::Decl(
                    named(op(0), "identifier")["id"]
                        .as_str()
                        .unwrap_or("")
                        .to_string(),
                    ctx.ty(named(op(0), "type"))?,
                ),
                "DEAD" => Instr::Dead(
                    named(op(0), "identifier")["id"]
                        .as_str()
                        .unwrap_or("")
                        .to_string(),
                ),
                "SKIP" | "LOCATION" => Instr::Skip,
                // `(void)x;`: an expression statement that only names a variable.
                "OTHER" if is_void_of_symbol(op(0)) => Instr::Skip,
                "OTHER" => {
                    let text = ins["instruction"].as_str().unwrap_or("");
                    let what = text.lines().nth(1).unwrap_or("").trim();
                    return ctx.no(format!("the instruction `{what}`"));
                }
                "ASSIGN" => Instr::Assign(ctx.expr(op(0))?, ctx.expr(op(1))?),
                "GOTO" => {
                    let text = ins["instruction"].as_str().unwrap_or("");
                    let target = label_and_target(text)
                        .1
                        .and_then(|t| labels.get(&t).copied());
                    match target {
                        Some(t) => Instr::Goto(ctx.expr(&ins["guard"])?, t),
                        None => return ctx.no("a jump without one target"),
                    }
                }
                "SET_RETURN_VALUE" => Instr::Return(Some(ctx.expr(op(0))?)),
                "END_FUNCTION" => Instr::End,
                "FUNCTION_CALL" => {
                    let lhs = match id(op(0)) {
                        "nil" | "" => None,
                        _ => Some(ctx.expr(op(0))?),
                    };
                    let callee_name = named(op(1), "identifier")["id"]
                        .as_str()
                        .unwrap_or("")
                        .to_string();
                    if id(op(1)) != "symbol" {
                        return ctx.no("a call through a function pointer");
                    }
                    let callee = if listed.contains_key(callee_name.as_str()) {
                        todo.push(callee_name.clone());
                        Callee::Body(callee_name)
                    } else if let Some(l) = Library::of(&callee_name) {
                        Callee::Library(l)
                    } else {
                        return ctx.no(format!("a call of `{callee_name}`"));
                    };
                    let args = subs(op(2))
                        .iter()
                        .map(|a| ctx.expr(a))
                        .collect::<Result<Vec<_>, _>>()?;
                    Instr::Call { lhs, callee, args }
                }
                other => return ctx.no(format!("the instruction {other}")),
            };
            body.push((instr, ctx.loc.clone()));
        }
        prog.functions.insert(name, Function::new(params, body));
    }
    // The objects of static lifetime the functions name.
    let mut named_syms = BTreeSet::new();
    for f in prog.functions.values() {
        for (i, _) in &f.body {
            symbols_of_instr(i, &mut named_syms);
        }
    }
    for s in named_syms {
        let Some(sym) = table.get(&s) else { continue };
        if sym["isStaticLifetime"].as_bool() != Some(true) {
            continue;
        }
        let ctx = Ctx {
            tags: &tags,
            loc: Loc {
                file: sym["location"]["namedSub"]["file"]["id"]
                    .as_str()
                    .unwrap_or("?")
                    .to_string(),
                line: sym["location"]["namedSub"]["line"]["id"]
                    .as_str()
                    .and_then(|l| l.parse().ok())
                    .unwrap_or(0),
            },
        };
        if crate::cbmc::statics::is_const(&sym["type"]) {
            let ty = ctx.ty(&sym["type"])?;
            let value = ctx.expr(&sym["value"])?;
            prog.constants.insert(s, (ty, value));
        } else {
            prog.writable.insert(s);
        }
    }
    Ok(prog)
}

fn symbols_of_instr(i: &Instr, out: &mut BTreeSet<String>) {
    match i {
        Instr::Assign(a, b) => {
            symbols_of(a, out);
            symbols_of(b, out);
        }
        Instr::Goto(g, _) => symbols_of(g, out),
        Instr::Return(Some(e)) => symbols_of(e, out),
        Instr::Call { lhs, args, .. } => {
            lhs.iter().chain(args).for_each(|e| symbols_of(e, out));
        }
        _ => {}
    }
}

pub(super) fn symbols_of(e: &Expr, out: &mut BTreeSet<String>) {
    match e {
        Expr::Sym(s) => {
            out.insert(s.clone());
        }
        Expr::Float(_) | Expr::Int(..) | Expr::Bool(_) => {}
        Expr::Arith(_, a, b, _) | Expr::Cmp(_, a, b) | Expr::Index(a, b) => {
            symbols_of(a, out);
            symbols_of(b, out);
        }
        Expr::Neg(a, _)
        | Expr::Not(a)
        | Expr::Cast(a, _)
        | Expr::Member(a, _)
        | Expr::Deref(a)
        | Expr::AddressOf(a) => symbols_of(a, out),
        Expr::If(a, b, c) => {
            symbols_of(a, out);
            symbols_of(b, out);
            symbols_of(c, out);
        }
        Expr::And(v) | Expr::Or(v) | Expr::Aggregate(v) => {
            v.iter().for_each(|e| symbols_of(e, out))
        }
    }
}
