//! The allow-list of what a generic Rust entry point may do (docs/metadata.md,
//! "What a generic entry point may use").
//!
//! The branch and bound ([`crate::bnb`]) proves the entry point instantiated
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
             (docs/metadata.md, \"What a generic entry point may use\"): the branch and bound proves the \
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

impl Crate {
    fn load(root: &Path, crate_name: &str) -> Result<Crate, Refusal> {
        let mut c = Crate {
            name: crate_name.into(),
            modules: BTreeMap::new(),
            crate_methods: HashMap::new(),
            trait_impls: Vec::new(),
            macro_rules: BTreeSet::new(),
            queue: Vec::new(),
            done: BTreeSet::new(),
            used_types: BTreeSet::new(),
            checked_modules: BTreeSet::new(),
        };
        let dir = root.parent().unwrap_or(Path::new(".")).to_path_buf();
        c.load_file(root, Vec::new(), dir, Vec::new())?;
        Ok(c)
    }

    /// A module file; `dir`: where its `mod x;` children live.
    fn load_file(
        &mut self,
        file: &Path,
        path: Vec<String>,
        dir: PathBuf,
        mut attrs: Vec<syn::Attribute>,
    ) -> Result<(), Refusal> {
        let text = std::fs::read_to_string(file).map_err(|e| refusal_io(file, e))?;
        let ast = syn::parse_file(&text).map_err(|e| refusal_io(file, e))?;
        attrs.extend(ast.attrs);
        self.add_items(file, path, dir, ast.items, attrs)
    }

    fn add_items(
        &mut self,
        file: &Path,
        path: Vec<String>,
        dir: PathBuf,
        items: Vec<Item>,
        attrs: Vec<syn::Attribute>,
    ) -> Result<(), Refusal> {
        for i in &items {
            self.note_definitions(file, i);
            let Item::Mod(m) = i else { continue };
            if is_cfg_test(&m.attrs) {
                continue;
            }
            let mut child = path.clone();
            child.push(m.ident.to_string());
            if m.attrs.iter().any(|a| a.path().is_ident("path")) {
                // Resolved lazily: reached code in it is refused at lookup.
                continue;
            }
            let sub = dir.join(m.ident.to_string());
            match &m.content {
                Some((_, inner)) => {
                    self.add_items(file, child, sub, inner.clone(), m.attrs.clone())?
                }
                None => {
                    let a = dir.join(format!("{}.rs", m.ident));
                    let b = sub.join("mod.rs");
                    if a.is_file() {
                        self.load_file(&a, child, sub, m.attrs.clone())?;
                    } else if b.is_file() {
                        self.load_file(&b, child, sub, m.attrs.clone())?;
                    }
                }
            }
        }
        self.modules.insert(
            path,
            Module {
                file: file.to_path_buf(),
                items,
                attrs,
            },
        );
        Ok(())
    }

    fn note_definitions(&mut self, file: &Path, i: &Item) {
        let at = |s: Span| (file.to_path_buf(), line(s));
        match i {
            Item::Impl(imp) => {
                for ii in &imp.items {
                    if let syn::ImplItem::Fn(f) = ii {
                        self.crate_methods
                            .entry(f.sig.ident.to_string())
                            .or_insert_with(|| at(f.sig.ident.span()));
                    }
                }
                if imp.trait_.is_some() {
                    if let Type::Path(tp) = &*imp.self_ty {
                        if let Some(s) = tp.path.segments.last() {
                            self.trait_impls.push((
                                s.ident.to_string(),
                                file.to_path_buf(),
                                line(imp.impl_token.span()),
                            ));
                        }
                    }
                }
            }
            Item::Trait(t) => {
                for ti in &t.items {
                    if let syn::TraitItem::Fn(f) = ti {
                        self.crate_methods
                            .entry(f.sig.ident.to_string())
                            .or_insert_with(|| at(f.sig.ident.span()));
                    }
                }
            }
            Item::Macro(m) => {
                if let Some(id) = &m.ident {
                    self.macro_rules.insert(id.to_string());
                }
            }
            _ => {}
        }
    }

    /// Items named `name` in `module` (outside `#[cfg(test)]`).
    fn items_named<'a>(&'a self, module: &[String], name: &str) -> Vec<&'a Item> {
        self.modules
            .get(module)
            .map(|m| {
                m.items
                    .iter()
                    .filter(|i| {
                        item_name(i).map(|(n, _)| n == name).unwrap_or(false)
                            && !is_cfg_test(item_attrs(i))
                    })
                    .collect()
            })
            .unwrap_or_default()
    }

    fn has_variant(&self, module: &[String], e: &str, v: &str) -> bool {
        self.items_named(module, e)
            .iter()
            .any(|i| matches!(i, Item::Enum(en) if en.variants.iter().any(|x| x.ident == v)))
    }

    fn lookup(&self, module: &[String], name: &str) -> Option<Def> {
        let items = self.items_named(module, name);
        match items.as_slice() {
            [one] => item_name(one).map(|(_, d)| d),
            [] => None,
            _ => Some(Def::Other("item defined more than once (under `cfg`)")),
        }
    }

    /// Resolve a path written in `module` (segments, generic args ignored).
    fn resolve(&self, module: &[String], segs: &[String], scope: &Scope) -> Res {
        if segs.len() == 1 {
            let s = &segs[0];
            if scope.is_local(s) {
                return Res::Local;
            }
            if scope.generics.contains(s) {
                return Res::Generic;
            }
        } else if scope.generics.contains(&segs[0]) {
            return Res::Generic;
        }
        let (mut base, rest): (Vec<String>, &[String]) = match segs[0].as_str() {
            "crate" => (Vec::new(), &segs[1..]),
            s if s == self.name => (Vec::new(), &segs[1..]),
            "self" => (module.to_vec(), &segs[1..]),
            "super" => {
                let mut m = module.to_vec();
                let mut i = 0;
                while segs.get(i).map(|s| s == "super").unwrap_or(false) {
                    m.pop();
                    i += 1;
                }
                (m, &segs[i..])
            }
            _ => return self.resolve_relative(module, segs, 0),
        };
        if rest.is_empty() {
            return Res::Crate(base.clone(), String::new(), Def::Mod);
        }
        // Absolute within the crate: walk modules.
        for (i, s) in rest.iter().enumerate() {
            match self.lookup(&base, s) {
                Some(Def::Mod) if i + 1 < rest.len() => base.push(s.clone()),
                Some(Def::Enum)
                    if i + 2 == rest.len() && self.has_variant(&base, s, &rest[i + 1]) =>
                {
                    return Res::Variant(base, s.clone());
                }
                Some(d) if i + 1 == rest.len() => return Res::Crate(base, s.clone(), d),
                // `W::new`, `E::make`: an associated item of a crate type.
                Some(_) => {
                    return Res::Crate(
                        base,
                        rest[i..].join("::"),
                        Def::Other("function or constant of a crate type's `impl`"),
                    )
                }
                None => {
                    // Perhaps imported into that module.
                    return self.resolve_relative(&base, &rest[i..], 0);
                }
            }
        }
        Res::External(segs.join("::"))
    }

    /// A path whose first segment is looked up in `module`: its items, then
    /// its `use` imports, then the prelude / extern crates.
    fn resolve_relative(&self, module: &[String], segs: &[String], depth: usize) -> Res {
        if depth > 16 {
            return Res::External(segs.join("::"));
        }
        let first = &segs[0];
        if self.lookup(module, first).is_some() {
            let mut abs = vec!["crate".to_string()];
            abs.extend(module.iter().cloned());
            abs.extend(segs.iter().cloned());
            return self.resolve(module, &abs, &Scope::default());
        }
        let u = self
            .modules
            .get(module)
            .map(|m| uses(&m.items))
            .unwrap_or_default();
        for (name, full, glob, _) in &u {
            if !glob && name == first {
                let mut p = full.clone();
                p.extend(segs[1..].iter().cloned());
                return self.resolve_use_path(module, &p, depth);
            }
        }
        for (_, full, glob, _) in &u {
            if *glob {
                let mut p = full.clone();
                p.extend(segs.iter().cloned());
                match self.resolve_use_path(module, &p, depth) {
                    Res::External(e) if !external_allowed(&e) => {}
                    r => return r,
                }
            }
        }
        Res::External(segs.join("::"))
    }

    /// A path as written in a `use` of `module` (2018 edition: crate-relative
    /// only with `crate`/`self`/`super`/the crate's name, or a module of the
    /// crate root in scope).
    fn resolve_use_path(&self, module: &[String], p: &[String], depth: usize) -> Res {
        match p[0].as_str() {
            "crate" | "self" | "super" => self.resolve(module, p, &Scope::default()),
            s if s == self.name => self.resolve(module, p, &Scope::default()),
            _ if self.lookup(module, &p[0]).is_some() => {
                self.resolve_relative(module, p, depth + 1)
            }
            _ => Res::External(p.join("::")),
        }
    }

    fn check_used_types(&self) -> Result<(), Refusal> {
        for (m, t) in &self.used_types {
            if let Some((_, file, l)) = self.trait_impls.iter().find(|(n, _, _)| n == t) {
                let mut full = vec![self.name.clone()];
                full.extend(m.iter().cloned());
                full.push(t.clone());
                return Err(Refusal {
                    construct: format!("a trait `impl` for `{t}`, a type the reached code uses"),
                    file: file.clone(),
                    line: *l,
                    function: full.join("::"),
                    fix: "operators, `Drop`, `Deref` and other trait methods of crate types run crate code the \
                          checker does not see through; use plain functions and derived traits"
                        .into(),
                });
            }
        }
        Ok(())
    }

    fn module_file(&self, m: &[String]) -> PathBuf {
        self.modules
            .get(m)
            .map(|m| m.file.clone())
            .unwrap_or_default()
    }

    /// Every `use` of a module with reached code must stay inside the crate
    /// or the allowed external paths.
    fn check_module_uses(&mut self, m: &[String], function: &str) -> Result<(), Refusal> {
        if !self.checked_modules.insert(m.to_vec()) {
            return Ok(());
        }
        let file = self.module_file(m);
        // The attributes of the module and its ancestors (an attribute
        // macro on a `mod` rewrites everything in it).
        for k in 0..=m.len() {
            let mm = &self.modules[&m[..k]];
            let mctx = Ctx {
                module: &m[..k],
                file: &mm.file,
                function: function.into(),
            };
            self.attrs(&mctx, &mm.attrs)?;
            if let Some(Item::ExternCrate(x)) =
                mm.items.iter().find(|i| matches!(i, Item::ExternCrate(_)))
            {
                return Err(self.refuse(
                    &mctx,
                    format!("`extern crate {}`", x.ident),
                    x.span(),
                    "name dependencies in Cargo.toml (an `extern crate .. as ..` can rename another crate to one the allow-list trusts)",
                ));
            }
        }
        let items = &self.modules[m].items;
        for (_, full, glob, l) in uses(items) {
            let mut shown = full.join("::");
            if glob {
                shown.push_str("::*");
            }
            match self.resolve_use_path(m, &full, 0) {
                Res::External(e) => {
                    let ok = if glob {
                        external_allowed(&format!("{e}::X"))
                    } else {
                        external_allowed(&e)
                    };
                    if !ok {
                        return Err(Refusal {
                            construct: format!("`use {shown}`"),
                            file,
                            line: l,
                            function: function.into(),
                            fix: "in a module with reached code, import only from the crate, `portcheck_float`, \
                                  `std::f64`/`std::cmp::Ordering` (other imports can bring \
                                  methods into scope that the checker does not see through)"
                                .into(),
                        });
                    }
                }
                Res::Crate(_, _, Def::Other(kind)) => {
                    return Err(Refusal {
                        construct: format!("`use {shown}` (a {kind})"),
                        file,
                        line: l,
                        function: function.into(),
                        fix: "reached code may import the crate's functions, constants, structs, enums and modules"
                            .into(),
                    })
                }
                _ => {}
            }
        }
        Ok(())
    }

    fn check_fn(&mut self, m: &[String], name: &str) -> Result<(), Refusal> {
        if !self.done.insert((m.to_vec(), name.to_string())) {
            return Ok(());
        }
        let mut full = vec![self.name.clone()];
        full.extend(m.iter().cloned());
        full.push(name.to_string());
        let function = full.join("::");
        self.check_module_uses(m, &function)?;
        let file = self.module_file(m);
        let f = match self.items_named(m, name).as_slice() {
            [Item::Fn(f)] => syn::ItemFn::clone(f),
            _ => {
                return Err(Refusal {
                    construct: format!("`{function}` (not one function of the crate)"),
                    file,
                    line: 1,
                    function,
                    fix: "call functions defined once in the crate's modules".into(),
                })
            }
        };
        let ctx = Ctx {
            module: m,
            file: &file,
            function,
        };
        let mut found = Found::default();
        let mut scope = Scope::default();
        scope.locals.push(Vec::new());
        self.check_sig(&ctx, &f.attrs, &f.sig, &mut scope, &mut found)?;
        self.block(&ctx, &f.block, &mut scope, &mut found)?;
        self.queue.extend(found.fns);
        for (m, c) in found.consts {
            self.check_const(&m, &c)?;
        }
        Ok(())
    }

    fn check_const(&mut self, m: &[String], name: &str) -> Result<(), Refusal> {
        if !self.done.insert((m.to_vec(), format!("const {name}"))) {
            return Ok(());
        }
        let mut full = vec![self.name.clone()];
        full.extend(m.iter().cloned());
        full.push(name.to_string());
        let file = self.module_file(m);
        let Some(Item::Const(c)) = self.items_named(m, name).first().map(|i| (*i).clone()) else {
            return Ok(());
        };
        let ctx = Ctx {
            module: m,
            file: &file,
            function: full.join("::"),
        };
        self.check_module_uses(m, &ctx.function)?;
        let mut found = Found::default();
        let mut scope = Scope::default();
        scope.locals.push(Vec::new());
        self.attrs(&ctx, &c.attrs)?;
        self.ty(&ctx, &c.ty, &scope, &mut found)?;
        self.expr(&ctx, &c.expr, &mut scope, &mut found)?;
        self.queue.extend(found.fns);
        for (m, c) in found.consts {
            self.check_const(&m, &c)?;
        }
        Ok(())
    }

    fn refuse(&self, ctx: &Ctx, construct: String, span: Span, fix: &str) -> Refusal {
        Refusal {
            construct,
            file: ctx.file.to_path_buf(),
            line: line(span),
            function: ctx.function.clone(),
            fix: fix.into(),
        }
    }

    fn attrs(&self, ctx: &Ctx, attrs: &[syn::Attribute]) -> Result<(), Refusal> {
        for a in attrs {
            let n = attr_name(a);
            if !ATTRIBUTES.contains(&n.as_str()) {
                return Err(self.refuse(
                    ctx,
                    format!("the attribute `#[{}]`", path_string(a.path())),
                    a.span(),
                    "reached code may carry only `doc`, `inline`, lint and `must_use` attributes (`cfg` would \
                     make the checked build differ from the shipped one, other attributes can rewrite the code)",
                ));
            }
        }
        Ok(())
    }

    fn check_sig(
        &mut self,
        ctx: &Ctx,
        attrs: &[syn::Attribute],
        sig: &syn::Signature,
        scope: &mut Scope,
        found: &mut Found,
    ) -> Result<(), Refusal> {
        self.attrs(ctx, attrs)?;
        if let syn::Safety::Unsafe(t) = &sig.safety {
            return Err(self.refuse(
                ctx,
                "an `unsafe fn`".into(),
                t.span(),
                "write the controller without `unsafe`",
            ));
        }
        if let Some(a) = &sig.abi {
            return Err(self.refuse(
                ctx,
                "an `extern` function".into(),
                a.span(),
                "a foreign function is not Rust the enclosure types run; call it from C and check it as a C controller",
            ));
        }
        if let Some(a) = &sig.asyncness {
            return Err(self.refuse(
                ctx,
                "an `async fn`".into(),
                a.span(),
                "the entry point and its helpers are plain functions",
            ));
        }
        if let Some(v) = &sig.variadic {
            return Err(self.refuse(ctx, "a variadic function".into(), v.span(), "no variadics"));
        }
        self.generics(ctx, &sig.generics, scope, found)?;
        for arg in &sig.inputs {
            match arg {
                syn::FnArg::Typed(pt) => {
                    self.attrs(ctx, &pt.attrs)?;
                    self.ty(ctx, &pt.ty, scope, found)?;
                    self.pat(ctx, &pt.pat, scope, found)?;
                }
                syn::FnArg::Receiver(r) => {
                    return Err(self.refuse(
                        ctx,
                        "a method (`self` receiver)".into(),
                        r.span(),
                        "reached code is free functions of the crate",
                    ))
                }
            }
        }
        if let syn::ReturnType::Type(_, t) = &sig.output {
            self.ty(ctx, t, scope, found)?;
        }
        Ok(())
    }

    fn generics(
        &mut self,
        ctx: &Ctx,
        g: &syn::Generics,
        scope: &mut Scope,
        found: &mut Found,
    ) -> Result<(), Refusal> {
        for p in &g.params {
            match p {
                syn::GenericParam::Type(t) => {
                    scope.generics.push(t.ident.to_string());
                }
                syn::GenericParam::Lifetime(_) => {}
                syn::GenericParam::Const(c) => {
                    scope.generics.push(c.ident.to_string());
                }
            }
        }
        for p in &g.params {
            match p {
                syn::GenericParam::Type(t) => {
                    self.attrs(ctx, &t.attrs)?;
                    for b in &t.bounds {
                        self.bound(ctx, b)?;
                    }
                    if let Some(d) = &t.default {
                        self.ty(ctx, &d.1, scope, found)?;
                    }
                }
                syn::GenericParam::Const(c) => self.ty(ctx, &c.ty, scope, found)?,
                syn::GenericParam::Lifetime(_) => {}
            }
        }
        if let Some(w) = &g.where_clause {
            for p in &w.predicates {
                match p {
                    syn::WherePredicate::Type(t) => {
                        self.ty(ctx, &t.bounded_ty, scope, found)?;
                        for b in &t.bounds {
                            self.bound(ctx, b)?;
                        }
                    }
                    syn::WherePredicate::Lifetime(_) => {}
                    other => {
                        return Err(self.refuse(
                            ctx,
                            "a `where` predicate".into(),
                            other.span(),
                            "bound the generic parameters with `Float`",
                        ))
                    }
                }
            }
        }
        Ok(())
    }

    fn bound(&self, ctx: &Ctx, b: &syn::TypeParamBound) -> Result<(), Refusal> {
        match b {
            syn::TypeParamBound::Trait(t) => {
                let p = path_string(&t.path);
                let last = t
                    .path
                    .segments
                    .last()
                    .map(|s| s.ident.to_string())
                    .unwrap_or_default();
                let args_ok = t
                    .path
                    .segments
                    .iter()
                    .all(|s| matches!(s.arguments, syn::PathArguments::None));
                let res = self.resolve_relative(ctx.module, &segments(&t.path), 0);
                let ok = args_ok
                    && BOUNDS.contains(&last.as_str())
                    && match res {
                        Res::External(e) => {
                            external_allowed(&e)
                                || BOUNDS.contains(&e.as_str())
                                || e.ends_with(&last)
                                    && (e.starts_with("std::") || e.starts_with("core::"))
                                    && last != "Float"
                        }
                        _ => false,
                    };
                if !ok {
                    return Err(self.refuse(
                        ctx,
                        format!("the bound `{p}`"),
                        t.span(),
                        "bound generic parameters only by `Float` (and `Copy`, `Clone`, `PartialEq`, `PartialOrd`): \
                         other traits give operations the enclosure types do not model (`Any`, `Debug`, ...)",
                    ));
                }
                Ok(())
            }
            syn::TypeParamBound::Lifetime(_) => Ok(()),
            other => Err(self.refuse(
                ctx,
                "a bound".into(),
                other.span(),
                "bound generic parameters only by `Float`",
            )),
        }
    }

    fn ty(&mut self, ctx: &Ctx, t: &Type, scope: &Scope, found: &mut Found) -> Result<(), Refusal> {
        match t {
            Type::Array(a) => {
                self.ty(ctx, &a.elem, scope, found)?;
                let mut s = scope.clone();
                self.expr(ctx, &a.len, &mut s, found)
            }
            Type::Group(g) => self.ty(ctx, &g.elem, scope, found),
            Type::Paren(p) => self.ty(ctx, &p.elem, scope, found),
            Type::Reference(r) => self.ty(ctx, &r.elem, scope, found),
            Type::Slice(s) => self.ty(ctx, &s.elem, scope, found),
            Type::Tuple(tt) => {
                for e in &tt.elems {
                    self.ty(ctx, e, scope, found)?;
                }
                Ok(())
            }
            Type::Infer(_) | Type::Never(_) => Ok(()),
            Type::Path(p) if p.qself.is_none() => {
                for s in &p.path.segments {
                    self.generic_args(ctx, &s.arguments, scope, found)?;
                }
                let segs = segments(&p.path);
                if segs.len() == 1 && PRIMITIVES.contains(&segs[0].as_str()) {
                    return Ok(());
                }
                match self.resolve(ctx.module, &segs, scope) {
                    Res::Generic => Ok(()),
                    Res::Crate(m, n, Def::Struct | Def::Enum) => {
                        self.use_type(ctx, &m, &n, scope, found)
                    }
                    Res::External(e) if external_allowed(&e) => Ok(()),
                    _ => Err(self.refuse(
                        ctx,
                        format!("the type `{}`", path_string(&p.path)),
                        p.span(),
                        "reached code may use `T`, primitives, `Params`, `Option`, arrays, slices, tuples, \
                         references and the crate's plain structs and enums (no `Cell`, `RefCell`, atomics, \
                         `Box<dyn ..>`, `Any`, ...)",
                    )),
                }
            }
            other => Err(self.refuse(
                ctx,
                format!("the type `{}`", quote::ToTokens::to_token_stream(other)),
                other.span(),
                "no trait objects (`dyn`), `impl Trait`, raw pointers, function pointers or macro types in reached \
                 code",
            )),
        }
    }

    fn use_type(
        &mut self,
        ctx: &Ctx,
        m: &[String],
        n: &str,
        scope: &Scope,
        found: &mut Found,
    ) -> Result<(), Refusal> {
        if !self.used_types.insert((m.to_vec(), n.to_string())) {
            return Ok(());
        }
        let file = self.module_file(m);
        let item = self.items_named(m, n).first().map(|i| (*i).clone());
        let mut full = vec![self.name.clone()];
        full.extend(m.iter().cloned());
        full.push(n.to_string());
        let tctx = Ctx {
            module: m,
            file: &file,
            function: full.join("::"),
        };
        let (attrs, generics, fields): (Vec<syn::Attribute>, syn::Generics, Vec<syn::Field>) =
            match item {
                Some(Item::Struct(s)) => (s.attrs, s.generics, s.fields.into_iter().collect()),
                Some(Item::Enum(e)) => (
                    e.attrs,
                    e.generics,
                    e.variants
                        .into_iter()
                        .flat_map(|v| v.fields.into_iter())
                        .collect(),
                ),
                _ => return Ok(()),
            };
        let _ = ctx;
        for a in &attrs {
            if a.path().is_ident("derive") {
                let list = a
                    .parse_args_with(Punctuated::<syn::Path, syn::Token![,]>::parse_terminated)
                    .map_err(|_| {
                        self.refuse(
                            &tctx,
                            "a `derive`".into(),
                            a.span(),
                            "derive standard traits",
                        )
                    })?;
                for d in list {
                    let last = d
                        .segments
                        .last()
                        .map(|s| s.ident.to_string())
                        .unwrap_or_default();
                    if !DERIVES.contains(&last.as_str()) {
                        return Err(self.refuse(
                            &tctx,
                            format!("`#[derive({})]`", path_string(&d)),
                            d.span(),
                            "reached crate types may derive only Clone, Copy, Debug, PartialEq, Eq, PartialOrd, \
                             Ord, Hash, Default (other derives generate code the checker does not see)",
                        ));
                    }
                }
            } else {
                self.attrs(&tctx, std::slice::from_ref(a))?;
            }
        }
        let mut s = Scope::default();
        s.locals.push(Vec::new());
        let _ = scope;
        let mut f2 = Found::default();
        self.generics(&tctx, &generics, &mut s, &mut f2)?;
        for f in &fields {
            self.attrs(&tctx, &f.attrs)?;
            self.ty(&tctx, &f.ty, &s, &mut f2)?;
        }
        found.fns.extend(f2.fns);
        found.consts.extend(f2.consts);
        Ok(())
    }

    fn generic_args(
        &mut self,
        ctx: &Ctx,
        a: &syn::PathArguments,
        scope: &Scope,
        found: &mut Found,
    ) -> Result<(), Refusal> {
        match a {
            syn::PathArguments::None => Ok(()),
            syn::PathArguments::AngleBracketed(ab) => self.angle_args(ctx, ab, scope, found),
            syn::PathArguments::Parenthesized(p) => Err(self.refuse(
                ctx,
                "a `Fn(..)` type".into(),
                p.span(),
                "no function traits in reached code",
            )),
        }
    }

    fn angle_args(
        &mut self,
        ctx: &Ctx,
        ab: &syn::AngleBracketedGenericArguments,
        scope: &Scope,
        found: &mut Found,
    ) -> Result<(), Refusal> {
        for g in &ab.args {
            match g {
                syn::GenericArgument::Type(t) => self.ty(ctx, t, scope, found)?,
                syn::GenericArgument::Lifetime(_) => {}
                syn::GenericArgument::Const(e) => {
                    let mut s = scope.clone();
                    self.expr(ctx, e, &mut s, found)?
                }
                other => {
                    return Err(self.refuse(
                        ctx,
                        "a generic argument".into(),
                        other.span(),
                        "generic arguments are types",
                    ))
                }
            }
        }
        Ok(())
    }

    fn block(
        &mut self,
        ctx: &Ctx,
        b: &syn::Block,
        scope: &mut Scope,
        found: &mut Found,
    ) -> Result<(), Refusal> {
        scope.locals.push(Vec::new());
        let r = (|| {
            for s in &b.stmts {
                self.stmt(ctx, s, scope, found)?;
            }
            Ok(())
        })();
        scope.locals.pop();
        r
    }

    fn stmt(
        &mut self,
        ctx: &Ctx,
        s: &Stmt,
        scope: &mut Scope,
        found: &mut Found,
    ) -> Result<(), Refusal> {
        match s {
            Stmt::Local(l) => {
                self.attrs(ctx, &l.attrs)?;
                if let Pat::Type(pt) = &l.pat {
                    self.ty(ctx, &pt.ty, scope, found)?;
                }
                if let Some(init) = &l.init {
                    self.expr(ctx, &init.expr, scope, found)?;
                    if let Some((_, d)) = &init.diverge {
                        self.expr(ctx, d, scope, found)?;
                    }
                }
                self.pat(ctx, &l.pat, scope, found)
            }
            Stmt::Expr(e, _) => self.expr(ctx, e, scope, found),
            Stmt::Macro(m) => {
                self.attrs(ctx, &m.attrs)?;
                self.mac(ctx, &m.mac, scope, found)
            }
            Stmt::Item(i) => Err(self.refuse(
                ctx,
                "an item inside a function body".into(),
                i.span(),
                "define functions, constants and imports at module level",
            )),
        }
    }

    fn mac(
        &mut self,
        ctx: &Ctx,
        m: &syn::Macro,
        scope: &mut Scope,
        found: &mut Found,
    ) -> Result<(), Refusal> {
        let name = path_string(&m.path);
        let bare = name
            .strip_prefix("std::")
            .or_else(|| name.strip_prefix("core::"))
            .unwrap_or(&name);
        if !MACROS.contains(&bare) || self.macro_rules.contains(bare) {
            return Err(self.refuse(
                ctx,
                format!("the macro `{name}!`"),
                m.span(),
                "reached code may use only `assert!`, `assert_eq!`, `assert_ne!`, their `debug_` forms, `panic!` and \
                 `unreachable!` (other macros expand to code the checker does not see: `println!` is I/O, `cfg!` \
                 differs between builds, ...)",
            ));
        }
        let args = m
            .parse_body_with(Punctuated::<Expr, syn::Token![,]>::parse_terminated)
            .map_err(|e| {
                self.refuse(
                    ctx,
                    format!("the arguments of `{name}!` ({e})"),
                    m.span(),
                    "write the macro's arguments as expressions",
                )
            })?;
        for a in &args {
            self.expr(ctx, a, scope, found)?;
        }
        Ok(())
    }

    fn pat(
        &mut self,
        ctx: &Ctx,
        p: &Pat,
        scope: &mut Scope,
        found: &mut Found,
    ) -> Result<(), Refusal> {
        match p {
            Pat::Ident(i) => {
                self.attrs(ctx, &i.attrs)?;
                if let Some((_, sub)) = &i.subpat {
                    self.pat(ctx, sub, scope, found)?;
                }
                scope.bind(i.ident.to_string());
                Ok(())
            }
            Pat::Lit(_) | Pat::Rest(_) | Pat::Wild(_) => Ok(()),
            Pat::Range(r) => {
                for e in r.start.iter().chain(r.end.iter()) {
                    self.expr(ctx, e, scope, found)?;
                }
                Ok(())
            }
            Pat::Or(o) => {
                for c in &o.cases {
                    self.pat(ctx, c, scope, found)?;
                }
                Ok(())
            }
            Pat::Paren(pp) => self.pat(ctx, &pp.pat, scope, found),
            Pat::Reference(r) => self.pat(ctx, &r.pat, scope, found),
            Pat::Slice(s) => {
                for e in &s.elems {
                    self.pat(ctx, e, scope, found)?;
                }
                Ok(())
            }
            Pat::Tuple(t) => {
                for e in &t.elems {
                    self.pat(ctx, e, scope, found)?;
                }
                Ok(())
            }
            Pat::Type(t) => {
                self.ty(ctx, &t.ty, scope, found)?;
                self.pat(ctx, &t.pat, scope, found)
            }
            Pat::Path(pp) => self.path_value(
                ctx,
                pp.qself.as_ref(),
                &pp.path,
                pp.span(),
                scope,
                found,
                false,
            ),
            Pat::TupleStruct(ts) => {
                self.path_value(
                    ctx,
                    ts.qself.as_ref(),
                    &ts.path,
                    ts.span(),
                    scope,
                    found,
                    true,
                )?;
                for e in &ts.elems {
                    self.pat(ctx, e, scope, found)?;
                }
                Ok(())
            }
            Pat::Struct(ps) => {
                self.path_value(
                    ctx,
                    ps.qself.as_ref(),
                    &ps.path,
                    ps.span(),
                    scope,
                    found,
                    false,
                )?;
                for f in &ps.fields {
                    self.pat(ctx, &f.pat, scope, found)?;
                }
                Ok(())
            }
            other => Err(self.refuse(
                ctx,
                format!("the pattern `{}`", quote::ToTokens::to_token_stream(other)),
                other.span(),
                "use plain patterns (bindings, literals, tuples, enum variants)",
            )),
        }
    }

    /// A path in value position (`call`: it is called).
    #[allow(clippy::too_many_arguments)]
    fn path_value(
        &mut self,
        ctx: &Ctx,
        qself: Option<&syn::QSelf>,
        path: &syn::Path,
        span: Span,
        scope: &Scope,
        found: &mut Found,
        call: bool,
    ) -> Result<(), Refusal> {
        for s in &path.segments {
            self.generic_args(ctx, &s.arguments, scope, found)?;
        }
        let segs = segments(path);
        let shown = path_string(path);
        let last = segs.last().cloned().unwrap_or_default();
        let assoc_ok = |n: &str| {
            METHODS.contains(&n)
                || ASSOC.contains(&n)
                || n.chars()
                    .all(|c| c.is_ascii_uppercase() || c == '_' || c.is_ascii_digit())
        };
        if let Some(q) = qself {
            // `<T as Float>::name`
            self.ty(ctx, &q.ty, scope, found)?;
            let tr: Vec<String> = segs[..q.position].to_vec();
            let tr_ok = match self.resolve_relative(ctx.module, &tr, 0) {
                Res::External(e) => external_allowed(&e),
                _ => false,
            };
            if tr_ok
                && segs.len() == q.position + 1
                && assoc_ok(&last)
                && !self.crate_methods.contains_key(&last)
            {
                return Ok(());
            }
            return Err(self.refuse(
                ctx,
                format!(
                    "`<{} as {}>::{last}`",
                    quote::ToTokens::to_token_stream(&*q.ty),
                    tr.join("::")
                ),
                span,
                "call only the `Float` trait's functions on `T`",
            ));
        }
        let res = if segs.len() == 1 && PRIMITIVES.contains(&segs[0].as_str()) {
            Res::Primitive
        } else if segs.len() == 2
            && PRIMITIVES.contains(&segs[0].as_str())
            && !scope.generics.contains(&segs[0])
        {
            // `f64::max`, `f64::EPSILON`
            if assoc_ok(&segs[1]) && !self.crate_methods.contains_key(&segs[1]) {
                return Ok(());
            }
            Res::External(shown.clone())
        } else {
            self.resolve(ctx.module, &segs, scope)
        };
        let bad = |this: &Self, what: String, fix: &str| Err(this.refuse(ctx, what, span, fix));
        match res {
            Res::Local => Ok(()),
            Res::Generic => {
                if segs.len() == 1 {
                    // A const generic used as a value.
                    return Ok(());
                }
                if segs.len() == 2 && assoc_ok(&segs[1]) && !self.crate_methods.contains_key(&segs[1]) {
                    Ok(())
                } else {
                    bad(
                        self,
                        format!("`{shown}`"),
                        "call only the `Float` trait's functions on `T` (`T::from`, `T::zero`, `T::one`, ...)",
                    )
                }
            }
            Res::Primitive => Ok(()),
            Res::Crate(m, n, d) => match d {
                Def::Fn => {
                    found.fns.push((m, n));
                    Ok(())
                }
                Def::Const => {
                    found.consts.push((m, n));
                    Ok(())
                }
                Def::Struct => self.use_type(ctx, &m, &n, scope, found),
                Def::Static => bad(
                    self,
                    format!("static `{n}`"),
                    "a static keeps state between calls (or is shared): the shipped controller's n-th call may \
                     differ from every call the proof makes; use a `const`, or pass the state in as an input",
                ),
                Def::Enum | Def::Mod => bad(self, format!("`{shown}`"), "name a value"),
                Def::Other(kind) => bad(
                    self,
                    format!("`{shown}` (a {kind})"),
                    "reached code may call the crate's free functions and read its constants",
                ),
            },
            Res::Variant(m, e) => self.use_type(ctx, &m, &e, scope, found),
            Res::External(e) => {
                let is_value = external_allowed(&e)
                    && (call && matches!(e.as_str(), "Some")
                        || !call && (e.contains("consts::") || e.contains("Ordering::") || e.contains("Class::") || e == "None" || e.starts_with("std::f64::") || e.starts_with("core::f64::")));
                // `Float::max(a, b)`, `portcheck_float::Float::sqrt(x)`.
                let trait_fn = segs.len() >= 2 && {
                    let tr = &segs[..segs.len() - 1];
                    matches!(self.resolve(ctx.module, tr, scope), Res::External(t) if external_allowed(&t) && !t.contains("::Class") && !t.contains("Ordering"))
                        && assoc_ok(&last)
                        && !self.crate_methods.contains_key(&last)
                };
                if is_value || trait_fn {
                    Ok(())
                } else {
                    bad(self, format!("`{e}`"), external_fix(&e))
                }
            }
        }
    }

    fn expr(
        &mut self,
        ctx: &Ctx,
        e: &Expr,
        scope: &mut Scope,
        found: &mut Found,
    ) -> Result<(), Refusal> {
        macro_rules! each {
            ($it:expr) => {{
                for x in $it {
                    self.expr(ctx, x, scope, found)?;
                }
                Ok(())
            }};
        }
        let attrs = expr_attrs(e);
        self.attrs(ctx, attrs)?;
        match e {
            Expr::Array(a) => each!(&a.elems),
            Expr::Assign(a) => each!([&*a.left, &*a.right]),
            Expr::Binary(b) => each!([&*b.left, &*b.right]),
            Expr::Unary(u) => self.expr(ctx, &u.expr, scope, found),
            Expr::Paren(p) => self.expr(ctx, &p.expr, scope, found),
            Expr::Group(g) => self.expr(ctx, &g.expr, scope, found),
            Expr::Lit(_) => Ok(()),
            Expr::Tuple(t) => each!(&t.elems),
            Expr::Index(i) => each!([&*i.expr, &*i.index]),
            Expr::Field(f) => self.expr(ctx, &f.base, scope, found),
            Expr::Reference(r) => self.expr(ctx, &r.expr, scope, found),
            Expr::Repeat(r) => each!([&*r.expr, &*r.len]),
            Expr::Range(r) => each!(r.start.iter().chain(r.end.iter()).map(|b| &**b)),
            Expr::Try(t) => self.expr(ctx, &t.expr, scope, found),
            Expr::Return(r) => each!(r.expr.iter().map(|b| &**b)),
            Expr::Break(b) => each!(b.expr.iter().map(|b| &**b)),
            Expr::Continue(_) => Ok(()),
            Expr::Block(b) => {
                if let Some(l) = &b.label {
                    return Err(self.refuse(ctx, "a labelled block".into(), l.span(), "no labels"));
                }
                self.block(ctx, &b.block, scope, found)
            }
            Expr::If(i) => {
                scope.locals.push(Vec::new());
                let r = (|| {
                    self.expr(ctx, &i.cond, scope, found)?;
                    self.block(ctx, &i.then_branch, scope, found)
                })();
                scope.locals.pop();
                r?;
                match &i.else_branch {
                    Some((_, e)) => self.expr(ctx, e, scope, found),
                    None => Ok(()),
                }
            }
            Expr::Let(l) => {
                self.expr(ctx, &l.expr, scope, found)?;
                self.pat(ctx, &l.pat, scope, found)
            }
            Expr::Match(m) => {
                self.expr(ctx, &m.expr, scope, found)?;
                for arm in &m.arms {
                    self.attrs(ctx, &arm.attrs)?;
                    scope.locals.push(Vec::new());
                    let r = (|| {
                        self.pat(ctx, &arm.pat, scope, found)?;
                        self.expr(ctx, &arm.body, scope, found)
                    })();
                    scope.locals.pop();
                    r?;
                }
                Ok(())
            }
            Expr::ForLoop(f) => {
                if let Some(l) = &f.label {
                    return Err(self.refuse(ctx, "a labelled loop".into(), l.span(), "no labels"));
                }
                if !constant_iterable(&f.expr) {
                    return Err(self.refuse(
                        ctx,
                        format!("the loop over `{}`", quote::ToTokens::to_token_stream(&*f.expr)),
                        f.expr.span(),
                        "loop over a range with constant ends (literals, constants, `.len()`) or over a slice or \
                         array (`for x in prev`, `prev.iter()`)",
                    ));
                }
                self.expr(ctx, &f.expr, scope, found)?;
                scope.locals.push(Vec::new());
                let r = (|| {
                    self.pat(ctx, &f.pat, scope, found)?;
                    self.block(ctx, &f.body, scope, found)
                })();
                scope.locals.pop();
                r
            }
            Expr::Call(c) => {
                match &*c.func {
                    Expr::Path(p) => {
                        self.attrs(ctx, &p.attrs)?;
                        self.path_value(ctx, p.qself.as_ref(), &p.path, p.span(), scope, found, true)?
                    }
                    other => {
                        return Err(self.refuse(
                            ctx,
                            format!("the call of `{}`", quote::ToTokens::to_token_stream(other)),
                            other.span(),
                            "call functions by their path",
                        ))
                    }
                }
                each!(&c.args)
            }
            Expr::MethodCall(m) => {
                self.expr(ctx, &m.receiver, scope, found)?;
                let name = m.method.to_string();
                if !METHODS.contains(&name.as_str()) {
                    return Err(self.refuse(
                        ctx,
                        format!("the method `.{name}()`"),
                        m.method.span(),
                        "call only the `Float` trait's methods on `T` (and `unwrap`, `expect`, `len`, `iter` and the \
                         like of `Option` and slices); the crate's own methods are not followed: make them free \
                         functions",
                    ));
                }
                if let Some((file, l)) = self.crate_methods.get(&name) {
                    return Err(Refusal {
                        construct: format!("the method `.{name}()`, which the crate also defines"),
                        file: file.clone(),
                        line: *l,
                        function: ctx.function.clone(),
                        fix: "rename the crate's method: a call by this name could run it instead of the library's"
                            .into(),
                    });
                }
                if let Some(t) = &m.turbofish {
                    self.angle_args(ctx, t, scope, found)?;
                }
                each!(&m.args)
            }
            Expr::Path(p) => self.path_value(ctx, p.qself.as_ref(), &p.path, p.span(), scope, found, false),
            Expr::Cast(c) => {
                let prim = matches!(&*c.ty, Type::Path(tp) if tp.qself.is_none() && tp.path.segments.len() == 1
                    && PRIMITIVES.contains(&tp.path.segments[0].ident.to_string().as_str()));
                if !prim {
                    return Err(self.refuse(
                        ctx,
                        format!("the cast `as {}`", quote::ToTokens::to_token_stream(&*c.ty)),
                        c.as_token.span(),
                        "`as` only between primitive numbers (a generic `T` cannot be cast; convert it with \
                         `to_f64()` / `T::from`)",
                    ));
                }
                self.expr(ctx, &c.expr, scope, found)
            }
            Expr::Closure(c) => {
                if let Some(a) = &c.asyncness {
                    return Err(self.refuse(ctx, "an async closure".into(), a.span(), "plain closures"));
                }
                scope.locals.push(Vec::new());
                let r = (|| {
                    for p in &c.inputs {
                        self.pat(ctx, p, scope, found)?;
                    }
                    if let syn::ReturnType::Type(_, t) = &c.output {
                        self.ty(ctx, t, scope, found)?;
                    }
                    self.expr(ctx, &c.body, scope, found)
                })();
                scope.locals.pop();
                r
            }
            Expr::Struct(s) => {
                self.path_value(ctx, s.qself.as_ref(), &s.path, s.span(), scope, found, false)
                    .or_else(|r| {
                        // `Params { .. }` is a type, not a value path.
                        let segs = segments(&s.path);
                        match self.resolve(ctx.module, &segs, scope) {
                            Res::External(e) if e == "portcheck_float::Params" => Ok(()),
                            _ => Err(r),
                        }
                    })?;
                for f in &s.fields {
                    self.attrs(ctx, &f.attrs)?;
                    self.expr(ctx, &f.expr, scope, found)?;
                }
                each!(s.rest.iter().map(|b| &**b))
            }
            Expr::Macro(m) => self.mac(ctx, &m.mac, scope, found),
            Expr::Unsafe(u) => Err(self.refuse(
                ctx,
                "an `unsafe` block".into(),
                u.unsafe_token.span(),
                "write the controller without `unsafe` (what unsafe code does to memory, or with the type, is not \
                 modelled by the enclosure types)",
            )),
            Expr::While(w) => Err(self.refuse(
                ctx,
                "a `while` loop".into(),
                w.while_token.span(),
                "loop over a range with constant ends (`for i in 0..N`)",
            )),
            Expr::Loop(l) => Err(self.refuse(
                ctx,
                "a `loop`".into(),
                l.loop_token.span(),
                "loop over a range with constant ends (`for i in 0..N`)",
            )),
            other => Err(self.refuse(
                ctx,
                format!("the expression `{}`", short(&quote::ToTokens::to_token_stream(other).to_string())),
                other.span(),
                "reached code may use arithmetic, comparisons, `let`, `if`, `match`, loops over constants, calls of \
                 the crate's functions and the `Float` operations (docs/metadata.md)",
            )),
        }
    }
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
    c: &crate::metadata::Controller,
    entry: &crate::metadata::RustEntry,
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
