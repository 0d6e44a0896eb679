//! The allow-list of what a generic Rust entry point may do (docs/metadata.md,
//! "What a generic entry point may use").
//!
//! The branch and bound ([`crate::rust::bnb`]) proves the entry point instantiated
//! with `portcheck_float::Interval` and `Affine`; the vehicle runs the `f64`
//! instantiation. The proof carries over only if the generic code computes
//! with `T` through operations whose enclosure versions hold the `f64`
//! result (the `Float` trait, arithmetic, comparisons: portcheck-float
//! implements each soundly or answers "unsupported") and otherwise does the
//! same thing for every `T`. Code that looks at the type (`size_of`,
//! `type_name`, `TypeId`), at memory (`unsafe`, `transmute`), or keeps state
//! between calls (statics, interior mutability) can make the `f64` build do
//! what no enclosure shows.
//!
//! So before the branch and bound runs, the source of the entry point and
//! of every function of the crate it reaches is read with `syn` and checked
//! against an **allow-list**: each expression, statement, pattern, type,
//! path, method, macro and attribute must be of a kind listed here; anything
//! else (known-bad or merely unknown) refuses the proof, naming the
//! construct, its file:line and the fix. The job is then INCONCLUSIVE (the
//! falsification still runs: a replayed violation is UNSAFE).
//!
//! Name resolution is the crate's own: paths are resolved through the
//! crate's modules (`mod` files, inline modules), its `use` items and the
//! generic parameters in scope, with local variables scoped by block.
//! Method calls are allowed by name (the `Float` trait's, `ToPrimitive`'s,
//! and a few of `Option`, slices and comparison traits); a crate that
//! defines a method of the same name anywhere, or any trait `impl` for a
//! type the reached code names (operators, `Drop`, `Deref` would run crate
//! code), is refused, so an allowed name always resolves to the library
//! method. `use` of anything outside the crate but `portcheck_float`,
//! and `std::{f64, cmp::Ordering}` in a module of reached code
//! is refused (it could bring extension-trait methods into scope).

use proc_macro2::Span;
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fmt;
use std::path::{Path, PathBuf};
use syn::punctuated::Punctuated;
use syn::spanned::Spanned;
use syn::{Expr, Item, Pat, Stmt, Type};

mod exprs;
mod items;
mod resolve;

/// Why a generic entry point is not proved: the first construct outside
/// the allow-list.
#[derive(Debug, Clone, PartialEq)]
pub struct Refusal {
    /// The construct, e.g. "`std::mem::size_of`", "`unsafe` block".
    pub construct: String,
    pub file: PathBuf,
    pub line: usize,
    /// The crate function it is in.
    pub function: String,
    pub fix: String,
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} at {}:{} (in `{}`) is not on the allow-list of what a generic entry point may use \
             (`cargo portcheck docs metadata`, \"What a generic entry point may use\"): the branch and bound proves the \
             Interval and Affine instantiations, and this construct can make the shipped f64 instantiation \
             compute what no enclosure shows, so there is no proof; fix: {}",
            self.construct,
            self.file.display(),
            self.line,
            self.function,
            self.fix
        )
    }
}

/// Methods callable with `.name(..)`: the `Float` trait (and its
/// supertraits' `Zero`, `One`, `NumCast`, `ToPrimitive`, `PartialOrd`,
/// `PartialEq`, `Clone`), which portcheck-float implements soundly for
/// `Interval` and `Affine` or answers "unsupported"; `Params::cast`; and
/// pure methods of `Option`, slices and their iterators.
const METHODS: &[&str] = &[
    // num_traits::Float
    "nan",
    "infinity",
    "neg_infinity",
    "neg_zero",
    "min_value",
    "min_positive_value",
    "epsilon",
    "max_value",
    "is_nan",
    "is_infinite",
    "is_finite",
    "is_normal",
    "is_subnormal",
    "classify",
    "floor",
    "ceil",
    "round",
    "trunc",
    "fract",
    "abs",
    "signum",
    "is_sign_positive",
    "is_sign_negative",
    "mul_add",
    "recip",
    "powi",
    "powf",
    "sqrt",
    "exp",
    "exp2",
    "ln",
    "log",
    "log2",
    "log10",
    "to_degrees",
    "to_radians",
    "max",
    "min",
    "clamp",
    "abs_sub",
    "cbrt",
    "hypot",
    "sin",
    "cos",
    "tan",
    "asin",
    "acos",
    "atan",
    "atan2",
    "sin_cos",
    "exp_m1",
    "ln_1p",
    "sinh",
    "cosh",
    "tanh",
    "asinh",
    "acosh",
    "atanh",
    "integer_decode",
    "copysign",
    // Zero, One, ToPrimitive
    "is_zero",
    "is_one",
    "to_isize",
    "to_i8",
    "to_i16",
    "to_i32",
    "to_i64",
    "to_i128",
    "to_usize",
    "to_u8",
    "to_u16",
    "to_u32",
    "to_u64",
    "to_u128",
    "to_f32",
    "to_f64",
    // PartialOrd, PartialEq, Clone
    "partial_cmp",
    "lt",
    "le",
    "gt",
    "ge",
    "eq",
    "ne",
    "clone",
    // portcheck_float::Params
    "cast",
    // Option
    "unwrap",
    "expect",
    "unwrap_or",
    "unwrap_or_else",
    "is_some",
    "is_none",
    // slices and their iterators
    "len",
    "is_empty",
    "get",
    "first",
    "last",
    "iter",
    "copied",
    "cloned",
    "enumerate",
    "rev",
    "zip",
];

/// Associated functions callable as `T::name(..)`, `Float::name(..)`,
/// `<T as Float>::name(..)` or `f64::name(..)`: the methods above and the
/// constructors of `Float`, `NumCast`, `Zero`, `One`, `Num`.
const ASSOC: &[&str] = &["from", "zero", "one", "from_str_radix"];

/// Macros whose arguments are checked as expressions (they panic or not;
/// a panic is a violation of the checked build).
const MACROS: &[&str] = &[
    "assert",
    "assert_eq",
    "assert_ne",
    "debug_assert",
    "debug_assert_eq",
    "debug_assert_ne",
    "panic",
    "unreachable",
];

/// Attributes on reached items, statements and expressions.
const ATTRIBUTES: &[&str] = &[
    "no_std", "doc", "inline", "allow", "warn", "deny", "forbid", "expect", "must_use", "rustfmt",
    "clippy",
];

/// Derives of reached crate types (structural: no crate code runs).
const DERIVES: &[&str] = &[
    "Clone",
    "Copy",
    "Debug",
    "PartialEq",
    "Eq",
    "PartialOrd",
    "Ord",
    "Hash",
    "Default",
];

/// Trait bounds of the generic parameters of reached functions.
const BOUNDS: &[&str] = &["Float", "Copy", "Clone", "PartialEq", "PartialOrd", "Sized"];

const PRIMITIVES: &[&str] = &[
    "f32", "f64", "i8", "i16", "i32", "i64", "i128", "isize", "u8", "u16", "u32", "u64", "u128",
    "usize", "bool", "char", "str",
];

/// Paths outside the crate that reached code may name (after `use`
/// resolution). `*` ends: every item below.
const EXTERNAL: &[&str] = &[
    "portcheck_float::Float",
    "portcheck_float::Params",
    "portcheck_float::Class",
    "portcheck_float::Class::Car",
    "portcheck_float::Class::Pedestrian",
    "std::f64::consts::*",
    "core::f64::consts::*",
    "std::f64::*",
    "core::f64::*",
    "f64::consts::*",
    "std::cmp::Ordering",
    "std::cmp::Ordering::*",
    "core::cmp::Ordering",
    "core::cmp::Ordering::*",
    "Option",
    "Some",
    "None",
];

fn external_allowed(path: &str) -> bool {
    EXTERNAL.iter().any(|a| match a.strip_suffix('*') {
        Some(prefix) => path.starts_with(prefix) && !path[prefix.len()..].contains("::"),
        None => path == *a,
    })
}

/// Check the generic entry point `function` (`crate::mod::f`) of the crate
/// whose library root is `root`.
pub fn check(root: &Path, crate_name: &str, function: &str) -> Result<(), Refusal> {
    let mut c = Crate::load(root, crate_name)?;
    let segs: Vec<String> = function.split("::").map(String::from).collect();
    let (module, name) = segs[1..].split_at(segs.len() - 2);
    let module = module.to_vec();
    let at_root = Refusal {
        construct: format!("the entry point `{function}`"),
        file: root.to_path_buf(),
        line: 1,
        function: function.into(),
        fix: "name a `pub fn` of the crate's library (a module path the checker finds in the crate's `mod` files)"
            .into(),
    };
    match c.lookup(&module, &name[0]) {
        Some(Def::Fn) => {}
        _ => return Err(at_root),
    }
    c.queue.push((module, name[0].clone()));
    while let Some((m, f)) = c.queue.pop() {
        c.check_fn(&m, &f)?;
    }
    c.check_used_types()
}

/// Where the entry point's crate has its library root (`[lib] path`, else `src/lib.rs`).
pub fn library_root(manifest: &Path) -> PathBuf {
    let dir = manifest.parent().unwrap_or(Path::new("."));
    let path = std::fs::read_to_string(manifest)
        .ok()
        .and_then(|t| t.parse::<toml::Table>().ok())
        .and_then(|t| {
            t.get("lib")
                .and_then(|l| l.get("path"))
                .and_then(|p| p.as_str())
                .map(PathBuf::from)
        });
    dir.join(path.unwrap_or_else(|| PathBuf::from("src/lib.rs")))
}

/// A module: its items and the file they are in.
struct Module {
    file: PathBuf,
    items: Vec<Item>,
    /// The `mod` item's outer attributes and the module's inner ones.
    attrs: Vec<syn::Attribute>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Def {
    Fn,
    Const,
    Static,
    Struct,
    Enum,
    Mod,
    Other(&'static str),
}

/// What a path names.
#[derive(Debug, Clone, PartialEq)]
enum Res {
    Local,
    Generic,
    Primitive,
    Crate(Vec<String>, String, Def),
    /// A variant of a crate enum.
    Variant(Vec<String>, String),
    External(String),
}

struct Crate {
    name: String,
    modules: BTreeMap<Vec<String>, Module>,
    /// Methods (and trait items) the crate defines, with where.
    crate_methods: HashMap<String, (PathBuf, usize)>,
    /// `impl Trait for X`: last segment of `X`, where.
    trait_impls: Vec<(String, PathBuf, usize)>,
    macro_rules: BTreeSet<String>,
    queue: Vec<(Vec<String>, String)>,
    done: BTreeSet<(Vec<String>, String)>,
    used_types: BTreeSet<(Vec<String>, String)>,
    checked_modules: BTreeSet<Vec<String>>,
}

fn line(s: Span) -> usize {
    s.start().line
}

fn path_string(p: &syn::Path) -> String {
    p.segments
        .iter()
        .map(|s| s.ident.to_string())
        .collect::<Vec<_>>()
        .join("::")
}

fn attr_name(a: &syn::Attribute) -> String {
    a.path()
        .segments
        .first()
        .map(|s| s.ident.to_string())
        .unwrap_or_default()
}

fn is_cfg_test(attrs: &[syn::Attribute]) -> bool {
    attrs.iter().any(|a| {
        a.path().is_ident("cfg")
            && a.parse_args::<syn::Ident>()
                .map(|i| i == "test")
                .unwrap_or(false)
    })
}

fn item_name(i: &Item) -> Option<(String, Def)> {
    Some(match i {
        Item::Fn(f) => (f.sig.ident.to_string(), Def::Fn),
        Item::Const(c) => (c.ident.to_string(), Def::Const),
        Item::Static(s) => (s.ident.to_string(), Def::Static),
        Item::Struct(s) => (s.ident.to_string(), Def::Struct),
        Item::Enum(e) => (e.ident.to_string(), Def::Enum),
        Item::Mod(m) => (m.ident.to_string(), Def::Mod),
        Item::Union(u) => (u.ident.to_string(), Def::Other("union")),
        Item::Trait(t) => (t.ident.to_string(), Def::Other("trait")),
        Item::TraitAlias(t) => (t.ident.to_string(), Def::Other("trait alias")),
        Item::Type(t) => (t.ident.to_string(), Def::Other("type alias")),
        Item::Macro(m) => (m.ident.as_ref()?.to_string(), Def::Other("macro")),
        _ => return None,
    })
}

/// `use` items of a module flattened: (name, full path, glob, line).
fn uses(items: &[Item]) -> Vec<(String, Vec<String>, bool, usize)> {
    fn walk(
        t: &syn::UseTree,
        prefix: &mut Vec<String>,
        out: &mut Vec<(String, Vec<String>, bool, usize)>,
    ) {
        match t {
            syn::UseTree::Path(p) => {
                prefix.push(p.ident.to_string());
                walk(&p.tree, prefix, out);
                prefix.pop();
            }
            syn::UseTree::Name(n) => {
                let mut full = prefix.clone();
                let name = n.ident.to_string();
                if name == "self" {
                    let last = full.last().cloned().unwrap_or_default();
                    out.push((last, full, false, line(n.ident.span())));
                } else {
                    full.push(name.clone());
                    out.push((name, full, false, line(n.ident.span())));
                }
            }
            syn::UseTree::Rename(r) => {
                let mut full = prefix.clone();
                full.push(r.ident.to_string());
                out.push((r.rename.to_string(), full, false, line(r.ident.span())));
            }
            syn::UseTree::Glob(g) => {
                out.push((
                    String::new(),
                    prefix.clone(),
                    true,
                    line(g.star_token.span()),
                ));
            }
            syn::UseTree::Group(g) => {
                for t in &g.items {
                    walk(t, prefix, out);
                }
            }
        }
    }
    let mut out = Vec::new();
    for i in items {
        if let Item::Use(u) = i {
            if is_cfg_test(&u.attrs) {
                continue;
            }
            walk(&u.tree, &mut Vec::new(), &mut out);
        }
    }
    out
}

fn refusal_io(file: &Path, e: impl fmt::Display) -> Refusal {
    Refusal {
        construct: format!("the source file ({e})"),
        file: file.to_path_buf(),
        line: 1,
        function: String::new(),
        fix: "the checker reads the crate's source to check it; make it readable Rust".into(),
    }
}

/// Scopes of local variables (innermost last).
#[derive(Default, Clone)]
struct Scope {
    locals: Vec<Vec<String>>,
    generics: Vec<String>,
}

impl Scope {
    fn bind(&mut self, name: String) {
        self.locals.last_mut().expect("a scope").push(name);
    }
    fn is_local(&self, name: &str) -> bool {
        self.locals.iter().any(|s| s.iter().any(|n| n == name))
    }
}

/// The context of one reached function.
struct Ctx<'a> {
    module: &'a [String],
    file: &'a Path,
    function: String,
}

fn short(s: &str) -> String {
    if s.chars().count() > 60 {
        format!("{}...", s.chars().take(60).collect::<String>())
    } else {
        s.to_string()
    }
}

fn external_fix(e: &str) -> &'static str {
    let introspection = [
        "size_of",
        "size_of_val",
        "align_of",
        "align_of_val",
        "type_name",
        "TypeId",
        "Any",
        "transmute",
        "discriminant",
        "needs_drop",
    ];
    if introspection.iter().any(|k| e.contains(k)) {
        "do not look at the type or its memory: the proof runs the code with portcheck's enclosure types, the \
         vehicle with f64; compute only with the `Float` operations"
    } else if e.contains("env")
        || e.contains("io")
        || e.contains("fs")
        || e.contains("time")
        || e.contains("print")
    {
        "a controller step reads only its inputs: pass what it needs as an input (no I/O, environment or clock)"
    } else if e.contains("Cell")
        || e.contains("atomic")
        || e.contains("sync")
        || e.contains("thread")
    {
        "no interior mutability or shared state: pass the state in as an input"
    } else {
        "call only the crate's functions and the `Float` operations; this path is outside the allow-list"
    }
}

fn segments(p: &syn::Path) -> Vec<String> {
    p.segments.iter().map(|s| s.ident.to_string()).collect()
}

/// `for` over a range with constant ends, a slice or an array.
fn constant_iterable(e: &Expr) -> bool {
    fn constant(e: &Expr) -> bool {
        match e {
            Expr::Lit(_) => true,
            Expr::Path(p) => p
                .path
                .segments
                .last()
                .map(|s| {
                    s.ident
                        .to_string()
                        .chars()
                        .all(|c| c.is_ascii_uppercase() || c == '_' || c.is_ascii_digit())
                })
                .unwrap_or(false),
            Expr::MethodCall(m) => m.method == "len" && m.args.is_empty(),
            Expr::Binary(b) => constant(&b.left) && constant(&b.right),
            Expr::Paren(p) => constant(&p.expr),
            Expr::Unary(u) => constant(&u.expr),
            _ => false,
        }
    }
    fn sequence(e: &Expr) -> bool {
        match e {
            Expr::Path(p) => p.path.segments.len() == 1 && p.qself.is_none(),
            Expr::Reference(r) => sequence(&r.expr),
            // A slice or array field of one (`band.rows`): as long as the value holds.
            Expr::Field(f) => sequence(&f.base),
            Expr::Array(_) => true,
            Expr::Paren(p) => sequence(&p.expr),
            Expr::MethodCall(m) => {
                matches!(
                    m.method.to_string().as_str(),
                    "iter" | "copied" | "cloned" | "enumerate" | "rev"
                ) && m.args.is_empty()
                    && sequence(&m.receiver)
                    || m.method == "zip" && sequence(&m.receiver) && m.args.iter().all(sequence)
            }
            Expr::Range(r) => {
                r.start.as_deref().map(constant).unwrap_or(false)
                    && r.end.as_deref().map(constant).unwrap_or(false)
            }
            _ => false,
        }
    }
    sequence(e)
}

#[derive(Default)]
struct Found {
    fns: Vec<(Vec<String>, String)>,
    consts: Vec<(Vec<String>, String)>,
}

fn item_attrs(i: &Item) -> &[syn::Attribute] {
    match i {
        Item::Fn(f) => &f.attrs,
        Item::Const(c) => &c.attrs,
        Item::Static(s) => &s.attrs,
        Item::Struct(s) => &s.attrs,
        Item::Enum(e) => &e.attrs,
        Item::Mod(m) => &m.attrs,
        Item::Union(u) => &u.attrs,
        Item::Trait(t) => &t.attrs,
        Item::Type(t) => &t.attrs,
        Item::Macro(m) => &m.attrs,
        _ => &[],
    }
}

fn expr_attrs(e: &Expr) -> &[syn::Attribute] {
    match e {
        Expr::Array(x) => &x.attrs,
        Expr::Assign(x) => &x.attrs,
        Expr::Binary(x) => &x.attrs,
        Expr::Block(x) => &x.attrs,
        Expr::Call(x) => &x.attrs,
        Expr::Cast(x) => &x.attrs,
        Expr::Closure(x) => &x.attrs,
        Expr::Field(x) => &x.attrs,
        Expr::ForLoop(x) => &x.attrs,
        Expr::If(x) => &x.attrs,
        Expr::Index(x) => &x.attrs,
        Expr::Let(x) => &x.attrs,
        Expr::Lit(x) => &x.attrs,
        Expr::Match(x) => &x.attrs,
        Expr::MethodCall(x) => &x.attrs,
        Expr::Paren(x) => &x.attrs,
        Expr::Path(x) => &x.attrs,
        Expr::Range(x) => &x.attrs,
        Expr::Reference(x) => &x.attrs,
        Expr::Return(x) => &x.attrs,
        Expr::Struct(x) => &x.attrs,
        Expr::Tuple(x) => &x.attrs,
        Expr::Unary(x) => &x.attrs,
        _ => &[],
    }
}

/// The allow-list check of a controller's Rust entry point, as the reason
/// its proof is refused (`None`: within the allow-list, or not generic).
pub fn check_entry(
    c: &crate::controller::metadata::Controller,
    entry: &crate::controller::metadata::RustEntry,
) -> Option<String> {
    if !entry.generic {
        return None;
    }
    let crate_name = entry.function.split("::").next().unwrap_or_default();
    let root = library_root(&c.manifest);
    check_manifest(&c.manifest)
        .and_then(|()| check(&root, crate_name, &entry.function))
        .err()
        .map(|r| r.to_string())
}

/// Where a controller's Rust entry point is defined (its name in its `fn`
/// item), for SARIF and JUnit; `None` if the checker does not find it.
pub fn entry_location(
    c: &crate::controller::metadata::Controller,
    entry: &crate::controller::metadata::RustEntry,
) -> Option<crate::controller::location::Location> {
    let segs: Vec<String> = entry.function.split("::").map(String::from).collect();
    let (name, module) = segs.split_last()?;
    let crate_name = module.first()?;
    let c = Crate::load(&library_root(&c.manifest), crate_name).ok()?;
    match c.items_named(&module[1..], name).as_slice() {
        [Item::Fn(f)] => {
            let at = f.sig.ident.span().start();
            Some(crate::controller::location::Location {
                file: c.module_file(&module[1..]),
                line: at.line,
                column: at.column + 1,
            })
        }
        _ => None,
    }
}

/// Dependency names the allow-list trusts (`portcheck_float`, `std`,
/// `core`, `alloc`) must not be another package under that name.
pub fn check_manifest(manifest: &Path) -> Result<(), Refusal> {
    let text = std::fs::read_to_string(manifest).map_err(|e| refusal_io(manifest, e))?;
    let t: toml::Table = text.parse().map_err(|e| refusal_io(manifest, e))?;
    let mut tables: Vec<&toml::Table> = Vec::new();
    if let Some(d) = t.get("dependencies").and_then(|d| d.as_table()) {
        tables.push(d);
    }
    if let Some(targets) = t.get("target").and_then(|d| d.as_table()) {
        for v in targets.values() {
            if let Some(d) = v.get("dependencies").and_then(|d| d.as_table()) {
                tables.push(d);
            }
        }
    }
    for d in tables {
        for (key, v) in d {
            let name = key.replace('-', "_");
            let package = v
                .get("package")
                .and_then(|p| p.as_str())
                .map(|p| p.replace('-', "_"))
                .unwrap_or_else(|| name.clone());
            let trusted = ["portcheck_float", "std", "core", "alloc"];
            if trusted.contains(&name.as_str()) && package != "portcheck_float"
                || name == "portcheck_float" && package != name
            {
                let line = text
                    .lines()
                    .position(|l| l.trim_start().starts_with(key.as_str()))
                    .map_or(1, |i| i + 1);
                return Err(Refusal {
                    construct: format!("the dependency `{key}` (package `{package}`)"),
                    file: manifest.to_path_buf(),
                    line,
                    function: String::new(),
                    fix: "depend on `portcheck-float` under its own name and do not name a dependency `std`, `core` or `alloc`".into(),
                });
            }
        }
    }
    Ok(())
}
