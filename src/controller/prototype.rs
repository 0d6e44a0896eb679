//! The real C prototype of a controller's entry point, read with bindgen
//! (libclang) from its header, and the binding of the metadata roles to it.
//!
//! bindgen's Rust output is parsed with `syn`; with `c_naming` on, tagged types
//! come out as `struct_x` / `enum_x`, which gives back their C spelling.
//! [`bind`] checks every role of the table against the prototype and fails
//! with one paragraph that says what to change, before anything runs.

use crate::controller::metadata::{Controller, Role, RoleMap, Target};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Scalar kinds the adapter can fill.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scalar {
    Float,
    Double,
    Int,
}

/// A C type as far as the adapter needs it.
#[derive(Debug, Clone, PartialEq)]
pub enum CType {
    /// `spelling` is how C names the type (an alias name where the header uses one).
    Scalar {
        kind: Scalar,
        spelling: String,
    },
    /// Key into [`Prototype::structs`].
    Struct {
        key: String,
        spelling: String,
    },
    Pointer {
        pointee: Box<CType>,
        writable: bool,
    },
    Void,
    /// Anything else (arrays, unions, function pointers), described for errors.
    Other(String),
}

impl CType {
    pub fn describe(&self) -> String {
        match self {
            CType::Scalar { spelling, .. } | CType::Struct { spelling, .. } => spelling.clone(),
            CType::Pointer { pointee, writable } => {
                format!(
                    "{}{} *",
                    if *writable { "" } else { "const " },
                    pointee.describe()
                )
            }
            CType::Void => "void".into(),
            CType::Other(s) => s.clone(),
        }
    }
    fn floating(&self) -> bool {
        matches!(
            self,
            CType::Scalar {
                kind: Scalar::Float | Scalar::Double,
                ..
            }
        )
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    pub name: String,
    pub ty: CType,
}

#[derive(Debug, Clone, PartialEq)]
pub struct StructDef {
    pub spelling: String,
    pub fields: Vec<Field>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Prototype {
    pub name: String,
    pub args: Vec<Field>,
    pub ret: CType,
    pub structs: BTreeMap<String, StructDef>,
}

impl Prototype {
    /// C-like text of the prototype, for messages.
    pub fn signature(&self) -> String {
        let args: Vec<String> = self
            .args
            .iter()
            .map(|a| format!("{} {}", a.ty.describe(), a.name))
            .collect();
        format!("{} {}({})", self.ret.describe(), self.name, args.join(", "))
    }
}

#[derive(Debug, thiserror::Error)]
pub enum PrototypeError {
    #[error("{0}")]
    Header(String),
    #[error("{0}")]
    Mismatch(String),
}

/// Where the header comes from and how to preprocess it.
#[derive(Debug, Clone)]
pub struct HeaderSpec {
    pub header: PathBuf,
    pub include_dirs: Vec<PathBuf>,
    pub defines: Vec<(String, Option<String>)>,
}

impl HeaderSpec {
    pub fn of(c: &Controller) -> HeaderSpec {
        HeaderSpec {
            header: c.header.clone(),
            include_dirs: c.include_dirs.clone(),
            defines: c.defines.clone(),
        }
    }
}

/// Read the prototype of `entry` from the header.
pub fn read(spec: &HeaderSpec, entry: &str) -> Result<Prototype, PrototypeError> {
    // bindgen panics when it cannot load libclang: load it first, and say what to do.
    portcheck_build::libclang::load().map_err(PrototypeError::Header)?;
    let mut b = bindgen::Builder::default()
        .clang_args(portcheck_build::libclang::clang_args())
        .header(spec.header.display().to_string())
        .allowlist_function(format!("^{entry}$"))
        .c_naming(true)
        .layout_tests(false)
        .derive_copy(false)
        .derive_debug(false)
        .generate_comments(false)
        .formatter(bindgen::Formatter::None);
    for d in &spec.include_dirs {
        b = b.clang_arg(format!("-I{}", d.display()));
    }
    for (name, value) in &spec.defines {
        b = b.clang_arg(match value {
            Some(v) => format!("-D{name}={v}"),
            None => format!("-D{name}"),
        });
    }
    let bindings = b.generate().map_err(|e| {
        PrototypeError::Header(format!(
            "cannot parse header {} with libclang: {}; fix the header, its include-dirs or defines in \
             [package.metadata.portcheck] (run `cargo portcheck doctor` if libclang itself is missing)",
            spec.header.display(),
            e.to_string().trim().replace('\n', " ")
        ))
    })?;
    if std::env::var_os("PORTCHECK_DEBUG_BINDGEN").is_some() {
        eprintln!("{}", bindings);
    }
    parse_bindings(&bindings.to_string(), entry).ok_or_else(|| {
        PrototypeError::Header(format!(
            "function `{entry}` is not declared in header {} (after preprocessing with the given include-dirs and \
             defines); declare it there or fix `entry` in [package.metadata.portcheck]",
            spec.header.display()
        ))
    })
}

/// C names that bindgen renamed because they are Rust keywords (`in` -> `in_`).
fn c_name(rust: &str) -> String {
    const KW: &[&str] = &[
        "abstract", "as", "async", "await", "become", "box", "break", "const", "continue", "crate",
        "do", "dyn", "else", "enum", "extern", "false", "final", "fn", "for", "gen", "if", "impl",
        "in", "let", "loop", "macro", "match", "mod", "move", "mut", "override", "priv", "pub",
        "ref", "return", "self", "Self", "static", "struct", "super", "trait", "true", "try",
        "type", "typeof", "unsafe", "unsized", "use", "virtual", "where", "while", "yield",
    ];
    match rust.strip_suffix('_') {
        Some(k) if KW.contains(&k) => k.to_string(),
        _ => rust.to_string(),
    }
}

fn int_spelling(ident: &str) -> Option<&'static str> {
    Some(match ident {
        "c_char" => "char",
        "c_schar" => "signed char",
        "c_uchar" => "unsigned char",
        "c_short" => "short",
        "c_ushort" => "unsigned short",
        "c_int" => "int",
        "c_uint" => "unsigned int",
        "c_long" => "long",
        "c_ulong" => "unsigned long",
        "c_longlong" => "long long",
        "c_ulonglong" => "unsigned long long",
        "i8" => "int8_t",
        "u8" => "uint8_t",
        "i16" => "int16_t",
        "u16" => "uint16_t",
        "i32" => "int32_t",
        "u32" => "uint32_t",
        "i64" => "int64_t",
        "u64" => "uint64_t",
        "usize" => "size_t",
        "isize" => "ptrdiff_t",
        "bool" => "_Bool",
        _ => return None,
    })
}

/// Parse bindgen's output; `None` if `entry` is not in it.
pub fn parse_bindings(rust: &str, entry: &str) -> Option<Prototype> {
    let file = syn::parse_file(rust).ok()?;
    let mut aliases: BTreeMap<String, syn::Type> = BTreeMap::new();
    let mut raw_structs: BTreeMap<String, Vec<(String, syn::Type)>> = BTreeMap::new();
    let mut func = None;
    for item in &file.items {
        match item {
            syn::Item::Type(t) => {
                aliases.insert(t.ident.to_string(), (*t.ty).clone());
            }
            // `pub use self::enum_x as x;`: a typedef name for a tagged type.
            syn::Item::Use(u) => {
                let mut tree = &u.tree;
                while let syn::UseTree::Path(p) = tree {
                    tree = &p.tree;
                }
                if let syn::UseTree::Rename(r) = tree {
                    let target: syn::Type = syn::Type::Path(syn::TypePath {
                        attrs: Vec::new(),
                        qself: None,
                        path: r.ident.clone().into(),
                    });
                    aliases.insert(r.rename.to_string(), target);
                }
            }
            syn::Item::Struct(s) => {
                let fields = match &s.fields {
                    syn::Fields::Named(n) => n
                        .named
                        .iter()
                        .map(|f| {
                            (
                                f.ident
                                    .as_ref()
                                    .map(|i| c_name(&i.to_string()))
                                    .unwrap_or_default(),
                                f.ty.clone(),
                            )
                        })
                        .collect(),
                    _ => Vec::new(),
                };
                raw_structs.insert(s.ident.to_string(), fields);
            }
            syn::Item::ForeignMod(m) => {
                for fi in &m.items {
                    if let syn::ForeignItem::Fn(f) = fi {
                        if f.sig.ident == entry {
                            func = Some(f.sig.clone());
                        }
                    }
                }
            }
            _ => {}
        }
    }
    let sig = func?;
    let cx = Resolver {
        aliases: &aliases,
        structs: &raw_structs,
    };
    let mut structs = BTreeMap::new();
    let mut args = Vec::new();
    for (i, a) in sig.inputs.iter().enumerate() {
        let syn::FnArg::Typed(pt) = a else { continue };
        let name = match &*pt.pat {
            syn::Pat::Ident(p) => c_name(&p.ident.to_string()),
            _ => format!("arg{}", i + 1),
        };
        args.push(Field {
            name,
            ty: cx.resolve(&pt.ty, None, &mut structs, 0),
        });
    }
    if sig.variadic.is_some() {
        args.push(Field {
            name: "...".into(),
            ty: CType::Other("variadic arguments".into()),
        });
    }
    let ret = match &sig.output {
        syn::ReturnType::Default => CType::Void,
        syn::ReturnType::Type(_, t) => cx.resolve(t, None, &mut structs, 0),
    };
    Some(Prototype {
        name: entry.to_string(),
        args,
        ret,
        structs,
    })
}

struct Resolver<'a> {
    aliases: &'a BTreeMap<String, syn::Type>,
    structs: &'a BTreeMap<String, Vec<(String, syn::Type)>>,
}

impl Resolver<'_> {
    /// `alias`: the outermost typedef name seen, which is how C spells the type.
    fn resolve(
        &self,
        ty: &syn::Type,
        alias: Option<&str>,
        out: &mut BTreeMap<String, StructDef>,
        depth: usize,
    ) -> CType {
        if depth > 32 {
            return CType::Other("deeply nested type".into());
        }
        match ty {
            syn::Type::Ptr(p) => CType::Pointer {
                pointee: Box::new(self.resolve(&p.elem, None, out, depth + 1)),
                writable: matches!(p.mutability, syn::PointerMutability::Mut(_)),
            },
            syn::Type::Tuple(t) if t.elems.is_empty() => CType::Void,
            syn::Type::Paren(p) => self.resolve(&p.elem, alias, out, depth + 1),
            syn::Type::Path(p) => {
                let Some(seg) = p.path.segments.last() else {
                    return CType::Other("unnamed type".into());
                };
                let id = seg.ident.to_string();
                let spell = |canon: &str| {
                    alias
                        .map(str::to_string)
                        .unwrap_or_else(|| canon.to_string())
                };
                match id.as_str() {
                    "f32" | "c_float" => {
                        return CType::Scalar {
                            kind: Scalar::Float,
                            spelling: spell("float"),
                        }
                    }
                    "f64" | "c_double" => {
                        return CType::Scalar {
                            kind: Scalar::Double,
                            spelling: spell("double"),
                        }
                    }
                    "c_void" => return CType::Void,
                    _ => {}
                }
                if let Some(s) = int_spelling(&id) {
                    return CType::Scalar {
                        kind: Scalar::Int,
                        spelling: spell(s),
                    };
                }
                if let Some(fields) = self.structs.get(&id) {
                    let spelling = alias
                        .map(str::to_string)
                        .unwrap_or_else(|| tag_spelling(&id));
                    if !out.contains_key(&id) {
                        // Insert first so that self-referential structs terminate.
                        out.insert(
                            id.clone(),
                            StructDef {
                                spelling: spelling.clone(),
                                fields: Vec::new(),
                            },
                        );
                        let fs = fields
                            .iter()
                            .map(|(n, t)| Field {
                                name: n.clone(),
                                ty: self.resolve(t, None, out, depth + 1),
                            })
                            .collect();
                        out.get_mut(&id).unwrap().fields = fs;
                    }
                    return CType::Struct { key: id, spelling };
                }
                if let Some(t) = self.aliases.get(&id) {
                    // `enum_x` / `struct_x` keep their tag spelling; typedef names are used as such.
                    let name = alias
                        .map(str::to_string)
                        .unwrap_or_else(|| tag_spelling(&id));
                    return self.resolve(t, Some(&name), out, depth + 1);
                }
                CType::Other(alias.map(str::to_string).unwrap_or(id))
            }
            syn::Type::Array(_) => CType::Other(
                alias
                    .map(|a| a.to_string())
                    .unwrap_or_else(|| "an array".into()),
            ),
            _ => CType::Other(
                alias
                    .map(|a| a.to_string())
                    .unwrap_or_else(|| "an unsupported type".into()),
            ),
        }
    }
}

fn tag_spelling(id: &str) -> String {
    for tag in ["struct", "enum", "union"] {
        if let Some(rest) = id.strip_prefix(tag).and_then(|r| r.strip_prefix('_')) {
            if !rest.is_empty() {
                return format!("{tag} {rest}");
            }
        }
    }
    id.to_string()
}

/// Where a role's value goes.
#[derive(Debug, Clone, PartialEq)]
pub struct Slot {
    pub role: Role,
    /// Argument index and optional field name.
    pub arg: usize,
    pub field: Option<String>,
    pub kind: Scalar,
}

/// How the adapter calls the entry point.
#[derive(Debug, Clone, PartialEq)]
pub enum ArgPlan {
    /// Passed by value; the role is given by the slot.
    Scalar(Slot),
    /// A local of this C type, its address passed (`&local`); filled by slots.
    PointerTo { spelling: String, slots: Vec<Slot> },
    /// A struct local passed by value.
    StructValue { spelling: String, slots: Vec<Slot> },
}

#[derive(Debug, Clone, PartialEq)]
pub enum CommandPlan {
    Return(Scalar),
    /// The command is read from argument `arg` (a pointer), optionally its field.
    Out {
        arg: usize,
        field: Option<String>,
        kind: Scalar,
    },
}

/// The roles of a table bound to a prototype: everything the adapter needs.
#[derive(Debug, Clone, PartialEq)]
pub struct Binding {
    pub header: PathBuf,
    pub entry: String,
    pub signature: String,
    pub args: Vec<ArgPlan>,
    pub command: CommandPlan,
    /// Fields left zero-initialised (of writable structs), for the report.
    pub zeroed: Vec<String>,
}

impl Binding {
    /// Every input slot, with its argument.
    pub fn slots(&self) -> impl Iterator<Item = &Slot> {
        self.args.iter().flat_map(|a| match a {
            ArgPlan::Scalar(s) => std::slice::from_ref(s),
            ArgPlan::PointerTo { slots, .. } | ArgPlan::StructValue { slots, .. } => {
                slots.as_slice()
            }
        })
    }
}

/// Check the table's roles against the prototype and plan the call.
pub fn bind(c: &Controller, proto: &Prototype) -> Result<Binding, PrototypeError> {
    let sig = proto.signature();
    if proto.name.starts_with("portcheck_") {
        return Err(PrototypeError::Mismatch(format!(
            "{}: entry `{}` uses the prefix `portcheck_` that the generated adapter reserves; rename the C function \
             or wrap it in one with another name",
            c.at(c.entry_line),
            proto.name
        )));
    }
    let header = c.header.display().to_string();
    let fail = |m: &RoleMap, what: String| {
        PrototypeError::Mismatch(format!(
            "{}: role `{}` = \"{}\": {what}; the prototype in {header} is `{sig}`; fix [package.metadata.portcheck.roles]",
            c.at(m.line),
            m.key,
            m.target
        ))
    };
    let arg_index = |m: &RoleMap, name: &str| -> Result<usize, PrototypeError> {
        proto
            .args
            .iter()
            .position(|a| a.name == name)
            .ok_or_else(|| {
                let names: Vec<&str> = proto.args.iter().map(|a| a.name.as_str()).collect();
                fail(
                    m,
                    format!(
                        "`{}` has no argument `{name}` (its arguments are: {})",
                        proto.name,
                        names.join(", ")
                    ),
                )
            })
    };
    if let Some(a) = proto.args.iter().find(|a| a.name == "...") {
        return Err(PrototypeError::Mismatch(format!(
            "`{sig}` takes {}: portcheck cannot call it; give it a fixed prototype",
            a.ty.describe()
        )));
    }
    // The struct behind argument `i` (by value or pointer), and whether it is writable.
    let struct_of = |i: usize| -> Option<(&StructDef, bool, bool)> {
        match &proto.args[i].ty {
            CType::Struct { key, .. } => Some((&proto.structs[key], false, false)),
            CType::Pointer { pointee, writable } => match &**pointee {
                CType::Struct { key, .. } => Some((&proto.structs[key], *writable, true)),
                _ => None,
            },
            _ => None,
        }
    };
    let scalar = |t: &CType| match t {
        CType::Scalar { kind, .. } => Some(*kind),
        _ => None,
    };
    let check_kind = |m: &RoleMap, kind: Scalar, desc: &str| -> Result<(), PrototypeError> {
        let ok = match m.role {
            Role::Class => kind == Scalar::Int,
            Role::Extra(_) => true,
            _ => kind != Scalar::Int,
        };
        if ok {
            return Ok(());
        }
        Err(fail(
            m,
            if m.role == Role::Class {
                format!("it is of type `{desc}`, but the class role needs an integer type")
            } else {
                format!(
                    "it is of type `{desc}`, which is not a floating type: physical quantities and the command must be \
                     `float` or `double` (map the role to a floating argument or field, or change the C type)"
                )
            },
        ))
    };

    let mut plans: Vec<Option<ArgPlan>> = vec![None; proto.args.len()];
    let mut command = None;
    let mut zeroed = Vec::new();
    for m in &c.roles {
        if m.role == Role::Command {
            command = Some(match &m.target {
                Target::Return => {
                    let kind = scalar(&proto.ret).filter(|_| proto.ret.floating()).ok_or_else(|| {
                        fail(
                            m,
                            format!(
                                "the return type is `{}`, not float or double; map `command` to the output argument instead",
                                proto.ret.describe()
                            ),
                        )
                    })?;
                    CommandPlan::Return(kind)
                }
                Target::Arg(a) => {
                    let i = arg_index(m, a)?;
                    match &proto.args[i].ty {
                        CType::Pointer { pointee, writable: true } if pointee.floating() => {
                            CommandPlan::Out { arg: i, field: None, kind: scalar(pointee).unwrap() }
                        }
                        t => {
                            return Err(fail(
                                m,
                                format!(
                                    "argument `{a}` is `{}`, not a writable pointer to float or double, so the command \
                                     cannot be read from it (use `return`, a `double *`/`float *` argument, or `arg.field`)",
                                    t.describe()
                                ),
                            ))
                        }
                    }
                }
                Target::Field(a, f) => {
                    let i = arg_index(m, a)?;
                    let Some((def, writable, is_ptr)) = struct_of(i) else {
                        return Err(fail(
                            m,
                            format!(
                                "argument `{a}` is `{}`, not a struct",
                                proto.args[i].ty.describe()
                            ),
                        ));
                    };
                    if !writable {
                        return Err(fail(
                            m,
                            format!(
                                "argument `{a}` is `{}`, which the function cannot write{}; the command must come back \
                                 through a non-const pointer",
                                proto.args[i].ty.describe(),
                                if is_ptr { " (pointer to const)" } else { " (passed by value)" }
                            ),
                        ));
                    }
                    let fd =
                        def.fields.iter().find(|x| &x.name == f).ok_or_else(|| {
                            fail(m, format!("`{}` has no field `{f}`", def.spelling))
                        })?;
                    let kind = scalar(&fd.ty)
                        .ok_or_else(|| fail(m, format!("field `{f}` is `{}`", fd.ty.describe())))?;
                    check_kind(m, kind, &fd.ty.describe())?;
                    CommandPlan::Out {
                        arg: i,
                        field: Some(f.clone()),
                        kind,
                    }
                }
            });
            continue;
        }
        let (i, field, ty) = match &m.target {
            Target::Return => unreachable!("metadata allows `return` for command only"),
            Target::Arg(a) => {
                let i = arg_index(m, a)?;
                (i, None, proto.args[i].ty.clone())
            }
            Target::Field(a, f) => {
                let i = arg_index(m, a)?;
                let Some((def, _, _)) = struct_of(i) else {
                    return Err(fail(
                        m,
                        format!(
                            "argument `{a}` is `{}`, not a struct",
                            proto.args[i].ty.describe()
                        ),
                    ));
                };
                let fd = def.fields.iter().find(|x| &x.name == f).ok_or_else(|| {
                    let names: Vec<&str> = def.fields.iter().map(|x| x.name.as_str()).collect();
                    fail(
                        m,
                        format!(
                            "`{}` has no field `{f}` (its fields are: {})",
                            def.spelling,
                            names.join(", ")
                        ),
                    )
                })?;
                (i, Some(f.clone()), fd.ty.clone())
            }
        };
        // Inputs by pointer-to-scalar are filled through a local.
        let (kind, desc, via_ptr) = match (&ty, &field) {
            (CType::Scalar { kind, spelling }, _) => (*kind, spelling.clone(), false),
            (CType::Pointer { pointee, .. }, None) if scalar(pointee).is_some() => {
                (scalar(pointee).unwrap(), pointee.describe(), true)
            }
            (t, _) => {
                return Err(fail(
                    m,
                    format!(
                        "it is of type `{}`; a role needs a scalar (float, double or integer)",
                        t.describe()
                    ),
                ))
            }
        };
        check_kind(m, kind, &desc)?;
        let slot = Slot {
            role: m.role.clone(),
            arg: i,
            field: field.clone(),
            kind,
        };
        let plan = &mut plans[i];
        match (plan.as_mut(), &field) {
            (None, None) if !via_ptr => *plan = Some(ArgPlan::Scalar(slot)),
            (None, None) => {
                *plan = Some(ArgPlan::PointerTo {
                    spelling: desc,
                    slots: vec![slot],
                })
            }
            (None, Some(_)) => {
                let (def, _, is_ptr) = struct_of(i).unwrap();
                let spelling = def.spelling.clone();
                *plan = Some(if is_ptr {
                    ArgPlan::PointerTo {
                        spelling,
                        slots: vec![slot],
                    }
                } else {
                    ArgPlan::StructValue {
                        spelling,
                        slots: vec![slot],
                    }
                });
            }
            (
                Some(ArgPlan::PointerTo { slots, .. } | ArgPlan::StructValue { slots, .. }),
                Some(_),
            ) => {
                if let Some(other) = slots.iter().find(|s| s.field == field) {
                    return Err(fail(
                        m,
                        format!("that field already carries role `{}`", other.role.name()),
                    ));
                }
                slots.push(slot)
            }
            _ => {
                return Err(fail(
                    m,
                    format!(
                        "argument `{}` already carries another role",
                        proto.args[i].name
                    ),
                ))
            }
        }
    }
    let Some(command) = command else {
        return Err(PrototypeError::Mismatch(format!(
            "{}: no `command` role; map it to `return`, an output pointer or `out.field`",
            c.manifest.display()
        )));
    };
    // Outputs that carry no input roles still need their local.
    if let CommandPlan::Out { arg, field, .. } = &command {
        if plans[*arg].is_none() {
            let spelling = match (&proto.args[*arg].ty, field) {
                (CType::Pointer { pointee, .. }, _) => pointee.describe(),
                (t, _) => t.describe(),
            };
            plans[*arg] = Some(ArgPlan::PointerTo {
                spelling,
                slots: Vec::new(),
            });
        }
    }
    // Every argument needs a value; fields of inputs too (a zero would be an unchecked assumption).
    let mut args = Vec::new();
    for (i, plan) in plans.into_iter().enumerate() {
        let a = &proto.args[i];
        let Some(plan) = plan else {
            // A writable struct pointer nobody maps is an output the check ignores.
            if let Some((def, true, true)) = struct_of(i) {
                zeroed.extend(def.fields.iter().map(|f| format!("{}.{}", a.name, f.name)));
                args.push(ArgPlan::PointerTo {
                    spelling: def.spelling.clone(),
                    slots: Vec::new(),
                });
                continue;
            }
            if let CType::Pointer {
                pointee,
                writable: true,
            } = &a.ty
            {
                if scalar(pointee).is_some() {
                    zeroed.push(a.name.clone());
                    args.push(ArgPlan::PointerTo {
                        spelling: pointee.describe(),
                        slots: Vec::new(),
                    });
                    continue;
                }
            }
            return Err(PrototypeError::Mismatch(format!(
                "{}: argument `{}` ({}) of `{sig}` has no role, so portcheck cannot give it a value; map it (or each of \
                 its fields) under [package.metadata.portcheck.roles], or fix a constant for it under params with a role \
                 of the same name",
                c.manifest.display(),
                a.name,
                a.ty.describe()
            )));
        };
        if let Some((def, writable, _)) = struct_of(i) {
            let filled: Vec<&str> = match &plan {
                ArgPlan::PointerTo { slots, .. } | ArgPlan::StructValue { slots, .. } => {
                    slots.iter().filter_map(|s| s.field.as_deref()).collect()
                }
                ArgPlan::Scalar(_) => Vec::new(),
            };
            for f in &def.fields {
                let is_cmd = matches!(&command, CommandPlan::Out { arg, field: Some(cf), .. } if *arg == i && cf == &f.name);
                if filled.contains(&f.name.as_str()) || is_cmd {
                    continue;
                }
                if !writable {
                    return Err(PrototypeError::Mismatch(format!(
                        "{}: field `{}.{}` ({}) of the input struct `{}` has no role, so its value would be an unchecked \
                         assumption; map it under [package.metadata.portcheck.roles] (a constant: add a parameter under \
                         params and map the parameter's name to `{}.{}`)",
                        c.manifest.display(),
                        a.name,
                        f.name,
                        f.ty.describe(),
                        def.spelling,
                        a.name,
                        f.name
                    )));
                }
                zeroed.push(format!("{}.{}", a.name, f.name));
            }
        }
        args.push(plan);
    }
    Ok(Binding {
        header: c.header.clone(),
        entry: proto.name.clone(),
        signature: sig,
        args,
        command,
        zeroed,
    })
}

/// Read and bind in one step.
pub fn load(c: &Controller) -> Result<Binding, PrototypeError> {
    let proto = read(&HeaderSpec::of(c), &c.entry)?;
    bind(c, &proto)
}

/// Whether libclang can be loaded and parse a trivial header (for `doctor`).
pub fn libclang_works(dir: &Path) -> Result<(), String> {
    let h = dir.join("portcheck_doctor.h");
    std::fs::write(&h, "float portcheck_probe(const double *x);\n").map_err(|e| e.to_string())?;
    let spec = HeaderSpec {
        header: h,
        include_dirs: Vec::new(),
        defines: Vec::new(),
    };
    let p = read(&spec, "portcheck_probe").map_err(|e| e.to_string())?;
    if p.signature() == "float portcheck_probe(const double * x)" {
        Ok(())
    } else {
        Err(format!("unexpected prototype {}", p.signature()))
    }
}

#[cfg(test)]
mod tests;
