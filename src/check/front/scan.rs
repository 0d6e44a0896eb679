//! The refusal scans over the project's tokens: pragmas, attributes,
//! `long double`, builtins and reserved names that CBMC does not model as
//! the native build runs them (the allow-lists are here).

use crate::controller::reserved::RESERVED_PREFIXES;
use crate::controller::tokens::{long_double_literal, Kind, Token};
use std::path::Path;

/// `#pragma` lines the project may use: diagnostics, packing (CBMC models
/// it), visibility, `weak` (a weak definition defined again is refused by
/// [`crate::replay::hazards`]), contraction and FP environment access off.
pub fn pragma_allowed(text: &str) -> bool {
    let words: Vec<&str> = text
        .split(|c: char| c.is_whitespace() || c == '(' || c == ')' || c == ',')
        .filter(|w| !w.is_empty())
        .collect();
    match words.as_slice() {
        ["GCC" | "clang", "diagnostic", ..] => true,
        ["GCC", "visibility", ..] => true,
        ["GCC", "system_header"] => false,
        ["pack", ..] | ["weak", ..] | ["once"] => true,
        ["STDC", "FP_CONTRACT", "OFF"] => true,
        ["STDC", "FENV_ACCESS", "OFF"] => true,
        ["STDC", "FP_CONTRACT" | "FENV_ACCESS", "DEFAULT"] => true,
        _ => false,
    }
}

/// Attributes whose meaning CBMC models or that do not change what the
/// code computes (names without the `__` around them).
pub const ATTRIBUTES: &[&str] = &[
    "aligned",
    "always_inline",
    "artificial",
    "cold",
    "const",
    "deprecated",
    "fallthrough",
    "format",
    "format_arg",
    "gnu_inline",
    "hot",
    "leaf",
    "malloc",
    "maybe_unused",
    "mode",
    "no_instrument_function",
    "noinline",
    "nodiscard",
    "nonnull",
    "noreturn",
    "nothrow",
    "packed",
    "pure",
    "returns_nonnull",
    "sentinel",
    "unused",
    "used",
    "visibility",
    "warn_unused_result",
    "warning",
    "error",
    "weak",
    "access",
    "may_alias",
    "transparent_union",
    "vector_size",
];

/// `__builtin_`s the project's code may use: CBMC implements each as the
/// compiler does (classification, constants, `offsetof`, branch hints).
pub const BUILTINS: &[&str] = &[
    "__builtin_expect",
    "__builtin_offsetof",
    "__builtin_isnan",
    "__builtin_isinf",
    "__builtin_isinf_sign",
    "__builtin_isfinite",
    "__builtin_isnormal",
    "__builtin_signbit",
    "__builtin_signbitf",
    "__builtin_fpclassify",
    "__builtin_isgreater",
    "__builtin_isgreaterequal",
    "__builtin_isless",
    "__builtin_islessequal",
    "__builtin_islessgreater",
    "__builtin_isunordered",
    "__builtin_huge_val",
    "__builtin_huge_valf",
    "__builtin_inf",
    "__builtin_inff",
    "__builtin_nan",
    "__builtin_nanf",
    "__builtin_fabs",
    "__builtin_fabsf",
    "__builtin_copysign",
    "__builtin_types_compatible_p",
    "__builtin_va_list",
    "__builtin_va_start",
    "__builtin_va_end",
    "__builtin_va_arg",
    "__builtin_va_copy",
    "__builtin_trap",
];

/// One refused construct.
#[derive(Debug, Clone, PartialEq)]
pub struct Finding {
    pub what: String,
    pub file: String,
    pub line: u32,
    pub fix: String,
}

impl std::fmt::Display for Finding {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let file = Path::new(&self.file)
            .file_name()
            .map_or(self.file.as_str(), |n| n.to_str().unwrap_or(""));
        write!(f, "{} ({file}:{}): {}", self.what, self.line, self.fix)
    }
}

/// The refused constructs among the project's tokens (not system headers;
/// tokens of `skip_file`, the generated adapter, are not the project's).
pub fn scan(toks: &[Token], skip_file: Option<&str>) -> Vec<Finding> {
    let mut found = Vec::new();
    let ours = |t: &Token| !t.system && Some(t.file.as_str()) != skip_file;
    let at = |t: &Token, what: String, fix: &str| Finding {
        what,
        file: t.file.clone(),
        line: t.line,
        fix: fix.to_string(),
    };
    for (i, t) in toks.iter().enumerate() {
        if !ours(t) {
            continue;
        }
        match t.kind {
            Kind::Pragma if !pragma_allowed(&t.text) => found.push(at(
                t,
                format!("`#pragma {}`", t.text),
                "CBMC does not model what this pragma changes (optimisation, FP contraction or \
                 reassociation); remove it (the allowed pragmas are GCC/clang diagnostic, pack, weak, \
                 visibility, STDC FP_CONTRACT OFF, STDC FENV_ACCESS OFF)",
            )),
            Kind::Number if long_double_literal(&t.text) => found.push(at(
                t,
                format!("the long double literal `{}`", t.text),
                "long double arithmetic is x87 extended precision natively, which CBMC does not \
                 model as the compiler does; use double",
            )),
            Kind::Ident => {
                let s = t.text.as_str();
                if let Some(p) = RESERVED_PREFIXES.iter().find(|p| s.starts_with(**p)) {
                    found.push(at(
                        t,
                        format!("the identifier `{s}`"),
                        &format!(
                            "identifiers beginning with `{p}` belong to CBMC or portcheck's harness (a project \
                             definition would change what the harness assumes); rename it"
                        ),
                    ));
                } else if matches!(
                    s,
                    "__float128"
                        | "_Float128"
                        | "_Float64x"
                        | "_Float128x"
                        | "__float80"
                        | "__ibm128"
                        | "_Float16"
                        | "__fp16"
                        | "__bf16"
                ) || (s == "double"
                    && (neighbour(toks, i, -1) == Some("long") || neighbour(toks, i, 1) == Some("long")))
                {
                    // `long double` and `double long` are one type: found at its `double`.
                    found.push(at(
                        t,
                        format!(
                            "the type `{}`",
                            if s == "double" { "long double" } else { s }
                        ),
                        "extended or half floating types are computed differently natively (x87, \
                         software) and by CBMC; use double or float",
                    ));
                } else if matches!(s, "asm" | "__asm" | "__asm__") {
                    found.push(at(
                        t,
                        format!("`{s}`"),
                        "CBMC does not execute assembly and ignores asm labels (symbol renaming); write it in C",
                    ));
                } else if s.starts_with("__builtin_") && !BUILTINS.contains(&s) {
                    found.push(at(
                        t,
                        format!("the builtin `{s}`"),
                        "this compiler builtin is not one whose CBMC model is the compiler's (some depend on \
                         the optimiser, some are assumptions CBMC would believe); write it in C",
                    ));
                } else if matches!(s, "__attribute__" | "__attribute") {
                    for (name, line) in attribute_names(toks, i + 1) {
                        let norm = name.trim_start_matches("__").trim_end_matches("__");
                        if !ATTRIBUTES.contains(&norm) {
                            found.push(Finding {
                                what: format!("the attribute `{name}`"),
                                file: t.file.clone(),
                                line,
                                fix: "CBMC ignores what this attribute changes (optimisation, target, code run \
                                      before or after main, cleanups); remove it"
                                    .into(),
                            });
                        }
                    }
                }
            }
            Kind::Punct if t.text == "[" && neighbour(toks, i, 1).is_some_and(|n| n == "[") => {
                // C23 attributes [[gnu::name(...), name]]
                let mut j = i + 2;
                let mut depth = 0i32;
                let mut expect_name = true;
                while j < toks.len() {
                    let u = &toks[j];
                    match u.text.as_str() {
                        "(" => depth += 1,
                        ")" => depth -= 1,
                        "]" if depth == 0 => break,
                        "," if depth == 0 => expect_name = true,
                        ":" => {}
                        _ if depth == 0 && u.kind == Kind::Ident && expect_name => {
                            let scoped = toks.get(j + 1).is_some_and(|n| n.text == ":")
                                && toks.get(j + 2).is_some_and(|n| n.text == ":");
                            if !scoped {
                                let norm = u.text.trim_start_matches("__").trim_end_matches("__");
                                if !ATTRIBUTES.contains(&norm) {
                                    found.push(at(
                                        u,
                                        format!("the attribute `[[{}]]`", u.text),
                                        "CBMC ignores what this attribute changes; remove it",
                                    ));
                                }
                                expect_name = false;
                            }
                        }
                        _ => {}
                    }
                    j += 1;
                }
            }
            _ => {}
        }
    }
    found
}

/// The text of the token `d` places from `i` (skipping qualifiers).
fn neighbour(toks: &[Token], i: usize, d: isize) -> Option<&str> {
    let mut j = i as isize + d;
    while j >= 0 && (j as usize) < toks.len() {
        let s = toks[j as usize].text.as_str();
        if !matches!(
            s,
            "const"
                | "volatile"
                | "static"
                | "register"
                | "extern"
                | "_Thread_local"
                | "__restrict"
        ) {
            return Some(s);
        }
        j += d;
    }
    None
}

/// Names (and lines) of the attributes in `((a, b(x), c))` starting at `i`.
fn attribute_names(toks: &[Token], i: usize) -> Vec<(String, u32)> {
    let mut names = Vec::new();
    if toks.get(i).map(|t| t.text.as_str()) != Some("(") {
        return names;
    }
    let mut depth = 0;
    let mut expect = false;
    for t in &toks[i..] {
        match t.text.as_str() {
            "(" => {
                depth += 1;
                if depth == 2 {
                    expect = true;
                }
            }
            ")" => {
                depth -= 1;
                if depth == 0 {
                    break;
                }
            }
            "," if depth == 2 => expect = true,
            _ if depth == 2 && expect && t.kind == Kind::Ident => {
                names.push((t.text.clone(), t.line));
                expect = false;
            }
            _ => {}
        }
    }
    names
}
