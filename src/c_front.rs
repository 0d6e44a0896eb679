//! The C front end of the checker: CBMC reads the translation units that the
//! native compiler builds, and only constructs whose meaning CBMC models.
//!
//! # One preprocessor
//!
//! Every file CBMC reads (the controller's sources, the adapter and each
//! harness) is preprocessed by the native C compiler with the flags of the
//! native replay build ([`crate::replay::compiler`] plus `-ffp-contract=off`,
//! the unit's include directories and defines), keeping GCC's line markers,
//! and handed to CBMC as a `.i` file, which CBMC parses without preprocessing
//! it again. So `#ifdef __CPROVER__`, `__GNUC__`, `__x86_64__` and every
//! other predefined macro take the values of the build that runs, and CBMC
//! gets no `-I`/`-D` (and runs no preprocessor of its own). Line markers keep
//! CBMC's file:line pointing into the original sources.
//!
//! The optimisation level of the shipped build is not known to portcheck
//! (cargo's profile picks it for `build.rs`), and it changes predefined
//! macros (`__OPTIMIZE__`, `__OPTIMIZE_SIZE__`, `__NO_INLINE__`). The
//! project's code is therefore preprocessed at the replay's `-O1` (the text
//! CBMC reads) and again at `-O0` and `-Os`; when the tokens that come from
//! the project's files (not system headers) differ, the job is INCONCLUSIVE
//! naming the first difference: the checked code must not depend on the
//! optimisation level.
//!
//! # What is refused (INCONCLUSIVE, naming the construct, file:line, the fix)
//!
//! * Compiler flags outside [`flag_allowed`] (e.g. `-ffast-math`, `-Ofast`,
//!   `-ffp-contract=fast`, `-mfpmath=387`, `-Wp,...`) in the native
//!   compiler's command (`CC`, `CFLAGS`).
//! * In the project's tokens of the preprocessed text (comments and string
//!   literals never match): a `#pragma` outside [`pragma_allowed`] (`GCC
//!   optimize`, `STDC FP_CONTRACT ON`, `clang fp`, ...); an attribute outside
//!   [`ATTRIBUTES`] (`optimize`, `constructor`, `destructor`, `target`,
//!   `cleanup`, ...); `long double` or another extended floating type, or a
//!   floating literal with an `L` suffix; `asm` labels; a `__builtin_` outside
//!   [`BUILTINS`] (`__builtin_constant_p` depends on the optimiser,
//!   `__builtin_unreachable` is an assumption CBMC would believe);
//!   identifiers beginning with `__CPROVER`, `__VERIFIER_`, `nondet_` or
//!   `portcheck_` (they belong to CBMC and the harness).
//! * Defines whose name is reserved for CBMC or the harness, or a C keyword
//!   (the harness is preprocessed with the same defines): an input error
//!   already in [`crate::metadata`], checked here again per job.
//! * Functions called without a body that are not on
//!   [`crate::c_calls::ALLOWED`] ([`crate::c_calls`]).
//!
//! The harness's own nondeterministic input function gets a per-run
//! suffix that the project cannot know ([`Front::files`]).

use crate::controller::CUnit;
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The harness's nondeterministic double as the templates name it.
pub const HARNESS_NONDET: &str = "nondet_portcheck_double";

/// Identifier prefixes that belong to CBMC or to the harness.
pub const RESERVED_PREFIXES: &[&str] = &["__CPROVER", "__VERIFIER_", "nondet_", "portcheck_"];

/// Functions the harness defines (program end as a failure): a define of
/// one of these names would rename the harness's definition too.
const HARNESS_DEFINED: &[&str] = &["abort", "exit", "_Exit", "quick_exit", "pthread_exit"];

const C_KEYWORDS: &[&str] = &[
    "auto",
    "break",
    "case",
    "char",
    "const",
    "continue",
    "default",
    "do",
    "double",
    "else",
    "enum",
    "extern",
    "float",
    "for",
    "goto",
    "if",
    "inline",
    "int",
    "long",
    "register",
    "restrict",
    "return",
    "short",
    "signed",
    "sizeof",
    "static",
    "struct",
    "switch",
    "typedef",
    "union",
    "unsigned",
    "void",
    "volatile",
    "while",
    "_Bool",
    "_Complex",
    "_Imaginary",
    "_Alignas",
    "_Alignof",
    "_Atomic",
    "_Generic",
    "_Noreturn",
    "_Static_assert",
    "_Thread_local",
    "bool",
    "true",
    "false",
    "typeof",
    "asm",
    "__asm__",
    "__attribute__",
];

/// Why a define name may not be used (None: it may). Used by the metadata
/// reader (an input error naming Cargo.toml and the line) and per job.
pub fn reserved_define(name: &str) -> Option<String> {
    if let Some(p) = RESERVED_PREFIXES.iter().find(|p| name.starts_with(**p)) {
        return Some(format!(
            "names beginning with `{p}` belong to CBMC or portcheck's harness, which is preprocessed with the \
             same defines; rename the macro"
        ));
    }
    if HARNESS_DEFINED.contains(&name) {
        return Some(format!(
            "`{name}` is defined by portcheck's harness (ending the program is a failure there); a macro of \
             that name would rename it; rename the macro"
        ));
    }
    if C_KEYWORDS.contains(&name) {
        return Some(format!(
            "`{name}` is a C keyword; redefining it changes the harness too; remove the define"
        ));
    }
    None
}

/// The first identifier of `text` (a define's value) that begins with a
/// reserved prefix.
pub fn reserved_in(text: &str) -> Option<String> {
    let mut toks = Vec::new();
    lex_line(text, "", 0, false, &mut toks);
    toks.into_iter()
        .find(|t| t.kind == Kind::Ident && RESERVED_PREFIXES.iter().any(|p| t.text.starts_with(p)))
        .map(|t| t.text)
}

/// The project files (not system headers) named in the line markers of a
/// preprocessed file: where CBMC's symbols of that file come from.
pub fn project_files(i_file: &Path) -> Vec<PathBuf> {
    let Ok(text) = std::fs::read_to_string(i_file) else {
        return vec![];
    };
    let mut files: Vec<PathBuf> = Vec::new();
    for l in text.lines().filter(|l| l.starts_with("# ")) {
        let mut it = l.splitn(3, ' ');
        let (_, Some(n), Some(rest)) = (it.next(), it.next(), it.next()) else {
            continue;
        };
        if n.parse::<u32>().is_err() {
            continue;
        }
        let Some(q) = rest.strip_prefix('"') else {
            continue;
        };
        let Some(end) = q.rfind('"') else { continue };
        let flags: Vec<&str> = q[end + 1..].split_whitespace().collect();
        let f = &q[..end];
        if f.starts_with('<') || flags.contains(&"3") {
            continue;
        }
        let p = PathBuf::from(f);
        if !files.contains(&p) {
            files.push(p);
        }
    }
    files
}

/// Compiler flags (of `CC`/`CFLAGS` as the native replay's compiler carries
/// them) whose meaning CBMC models. An allow-list: anything else is refused.
pub fn flag_allowed(flag: &str) -> bool {
    const EXACT: &[&str] = &[
        "-O0",
        "-O1",
        "-O2",
        "-O3",
        "-Os",
        "-Og",
        "-O",
        "-g",
        "-w",
        "-pipe",
        "-m64",
        // The baseline x86-64 ISA (SSE2 doubles, no FMA instructions); cc adds it.
        "-march=x86-64",
        "-fPIC",
        "-fpic",
        "-fPIE",
        "-fpie",
        "-fno-PIE",
        "-fno-pie",
        "-ffunction-sections",
        "-fdata-sections",
        "-fstrict-aliasing",
        "-fno-strict-aliasing",
        "-fno-omit-frame-pointer",
        "-fomit-frame-pointer",
        "-fno-common",
        "-fwrapv",
        "-fno-builtin",
        "-ffp-contract=off",
        "-fno-fast-math",
        "-fexcess-precision=standard",
        "-fstack-protector",
        "-fstack-protector-strong",
        "-fstack-protector-all",
        "-fno-stack-protector",
        "-fsigned-char",
        "-pedantic",
        "-fdiagnostics-color=always",
        "-fdiagnostics-color=never",
    ];
    if EXACT.contains(&flag) {
        return true;
    }
    let prefixed = |p: &str| flag.starts_with(p) && flag.len() > p.len();
    // -W<warning> but not -Wa, / -Wl, / -Wp, (options passed to other tools).
    (prefixed("-W") && !["-Wa,", "-Wl,", "-Wp,"].iter().any(|p| flag.starts_with(p)))
        || prefixed("-I")
        || prefixed("-D")
        || prefixed("-U")
        || prefixed("-std=")
        || prefixed("-g")
        || prefixed("-mtune=")
        || prefixed("--target=")
        || prefixed("-fdebug-prefix-map=")
        || prefixed("-ffile-prefix-map=")
}

/// A controller unit preprocessed natively and found to use only what CBMC
/// models: the files CBMC reads.
#[derive(Debug, Clone)]
pub struct Front {
    /// The preprocessor command: compiler, its flags, include dirs, defines.
    pp: Vec<OsString>,
    dir: PathBuf,
    adapter: PathBuf,
    /// (original source, its preprocessed `.i`)
    sources: Vec<(PathBuf, PathBuf)>,
    /// Per-run suffix of the harness-owned symbols.
    suffix: String,
    /// Seconds spent in [`Front::prepare`] (for the job's notes).
    pub seconds: f64,
}

/// One token of preprocessed C with where it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Token {
    pub text: String,
    pub file: String,
    pub line: u32,
    /// From a system header (line-marker flag 3) or `<built-in>`.
    pub system: bool,
    pub kind: Kind,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Ident,
    Number,
    Literal,
    Punct,
    /// A whole `#pragma ...` line (text without `#pragma`).
    Pragma,
}

/// Tokens of GCC-preprocessed text (`cc -E` with line markers).
pub fn tokens(text: &str) -> Vec<Token> {
    let mut out = Vec::new();
    let mut file = String::new();
    let mut line: u32 = 1;
    let mut system = false;
    let mut stack: Vec<bool> = Vec::new();
    for raw in text.split('\n') {
        let t = raw.trim_start();
        if let Some(rest) = t.strip_prefix('#') {
            let rest = rest.trim_start();
            if let Some(p) = rest.strip_prefix("pragma") {
                out.push(Token {
                    text: p.trim().to_string(),
                    file: file.clone(),
                    line,
                    system,
                    kind: Kind::Pragma,
                });
                line += 1;
                continue;
            }
            // `# 12 "file" 1 3` (GCC) or `#line 12 "file"`.
            let rest = rest.strip_prefix("line").unwrap_or(rest).trim_start();
            let mut it = rest.splitn(2, ' ');
            if let Some(n) = it.next().and_then(|n| n.parse::<u32>().ok()) {
                let tail = it.next().unwrap_or("");
                if let Some(q) = tail.strip_prefix('"') {
                    if let Some(end) = q.rfind('"') {
                        file = q[..end].to_string();
                        let flags: Vec<&str> = q[end + 1..].split_whitespace().collect();
                        if flags.contains(&"1") {
                            stack.push(system);
                        } else if flags.contains(&"2") {
                            stack.pop();
                        }
                        system = flags.contains(&"3") || file.starts_with('<');
                    }
                }
                line = n;
                continue;
            }
            // `#ident` and the like: no tokens.
            line += 1;
            continue;
        }
        lex_line(raw, &file, line, system, &mut out);
        line += 1;
    }
    out
}

fn lex_line(s: &str, file: &str, line: u32, system: bool, out: &mut Vec<Token>) {
    let b = s.as_bytes();
    let mut i = 0;
    let push = |out: &mut Vec<Token>, text: &str, kind: Kind| {
        out.push(Token {
            text: text.to_string(),
            file: file.to_string(),
            line,
            system,
            kind,
        })
    };
    while i < b.len() {
        let c = b[i];
        if c.is_ascii_whitespace() {
            i += 1;
        } else if c == b'"' || c == b'\'' {
            let start = i;
            i += 1;
            while i < b.len() && b[i] != c {
                if b[i] == b'\\' {
                    i += 1;
                }
                i += 1;
            }
            i = (i + 1).min(b.len());
            push(out, &s[start..i], Kind::Literal);
        } else if c.is_ascii_alphabetic() || c == b'_' || c == b'$' {
            let start = i;
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_' || b[i] == b'$') {
                i += 1;
            }
            // L"..", u8'..': the prefix belongs to the literal.
            if i < b.len()
                && (b[i] == b'"' || b[i] == b'\'')
                && matches!(&s[start..i], "L" | "u" | "U" | "u8")
            {
                continue;
            }
            push(out, &s[start..i], Kind::Ident);
        } else if c.is_ascii_digit() || (c == b'.' && i + 1 < b.len() && b[i + 1].is_ascii_digit())
        {
            // pp-number
            let start = i;
            i += 1;
            while i < b.len() {
                let d = b[i];
                if (d == b'+' || d == b'-') && matches!(b[i - 1], b'e' | b'E' | b'p' | b'P') {
                    i += 1;
                } else if d.is_ascii_alphanumeric() || d == b'.' || d == b'_' || d == b'\'' {
                    i += 1;
                } else {
                    break;
                }
            }
            push(out, &s[start..i], Kind::Number);
        } else {
            push(out, &s[i..i + 1], Kind::Punct);
            i += 1;
        }
    }
}

/// A floating literal of type `long double` (`1.0L`, `1e3l`, `0x1p3L`).
fn long_double_literal(n: &str) -> bool {
    let lower = n.to_ascii_lowercase();
    if !lower.ends_with('l') || lower.ends_with("ll") {
        return false;
    }
    let body = &lower[..lower.len() - 1];
    if body.starts_with("0x") {
        body.contains('p')
    } else {
        body.contains('.') || body.contains('e')
    }
}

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
                    && neighbour(toks, i, -1).is_some_and(|p| p == "long")
                    || s == "long" && neighbour(toks, i, 1).is_some_and(|n| n == "double"))
                {
                    if s != "long" {
                        found.push(at(
                            t,
                            format!(
                                "the type `{}`",
                                if s == "double" { "long double" } else { s }
                            ),
                            "extended or half floating types are computed differently natively (x87, \
                             software) and by CBMC; use double or float",
                        ));
                    }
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

fn define_arg(name: &str, value: &Option<String>) -> String {
    match value {
        Some(v) => format!("-D{name}={v}"),
        None => format!("-D{name}"),
    }
}

impl Front {
    /// Check the native compiler's flags and the defines, preprocess the
    /// adapter (`adapter_c`) and the sources of `unit` under `dir`, and scan
    /// them ([`scan`], the optimisation level, [`crate::c_calls`]). `Err` is
    /// the reason the job is INCONCLUSIVE.
    pub fn prepare(
        unit: &CUnit,
        adapter_c: &Path,
        dir: &Path,
        goto: &GotoTools,
    ) -> Result<Front, String> {
        let started = std::time::Instant::now();
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let cc = crate::replay::compiler().map_err(|e| e.to_string())?;
        let bad: Vec<String> = cc
            .args()
            .iter()
            .filter_map(|a| a.to_str().map(String::from).or(Some("<not UTF-8>".into())))
            .filter(|a| !flag_allowed(a))
            .collect();
        if !bad.is_empty() {
            return Err(format!(
                "the native C compiler ({}) runs with {}, whose semantics CBMC does not model (fast-math, FMA \
                 contraction, x87 or target options change the doubles the controller computes); remove them \
                 from CC/CFLAGS (portcheck allows -I, -D, -U, -std=, -O0..3/-Os/-Og, -W<warning>, -g, \
                 -f(no-)strict-aliasing, -fPIC and section/debug/stack-protector options)",
                cc.path().display(),
                bad.iter()
                    .map(|b| format!("`{b}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
        for (name, _) in &unit.defines {
            if let Some(why) = reserved_define(name) {
                return Err(format!("the define `{name}`: {why}"));
            }
        }
        let mut pp: Vec<OsString> = vec![cc.path().as_os_str().to_owned()];
        pp.extend(cc.args().iter().cloned());
        pp.push("-ffp-contract=off".into());
        for d in &unit.include_dirs {
            pp.push("-I".into());
            pp.push(d.as_os_str().to_owned());
        }
        for (name, value) in &unit.defines {
            pp.push(define_arg(name, value).into());
        }
        let suffix = {
            use std::hash::{BuildHasher, Hasher};
            let s = std::collections::hash_map::RandomState::new();
            let mut h = s.build_hasher();
            h.write_u128(
                std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(0, |d| d.as_nanos()),
            );
            h.write_u32(std::process::id());
            format!("{:016x}", h.finish())
        };
        let mut front = Front {
            pp,
            dir: dir.to_path_buf(),
            adapter: dir.join("adapter.i"),
            sources: vec![],
            suffix,
            seconds: 0.0,
        };
        let mut findings = Vec::new();
        let mut all = vec![(adapter_c.to_path_buf(), front.adapter.clone())];
        for (i, src) in unit.sources.iter().enumerate() {
            let stem = src
                .file_stem()
                .and_then(|s| s.to_str())
                .filter(|s| crate::vhc::is_identifier(s))
                .unwrap_or("src");
            let out = dir.join(format!("{i}-{stem}.i"));
            front.sources.push((src.clone(), out.clone()));
            all.push((src.clone(), out));
        }
        let adapter_name = adapter_c.to_string_lossy().into_owned();
        for (src, out) in &all {
            let text = front.preprocess(src, out, &[])?;
            let toks = tokens(&text);
            findings.extend(scan(&toks, Some(adapter_name.as_str())));
            for level in ["-O0", "-Os"] {
                let other = front.preprocess(src, &out.with_extension(&level[1..]), &[level])?;
                if let Some(f) = first_difference(&toks, &tokens(&other), level) {
                    findings.push(f);
                }
                let _ = std::fs::remove_file(out.with_extension(&level[1..]));
            }
        }
        findings.dedup();
        if !findings.is_empty() {
            return Err(refusal(&findings));
        }
        let files: Vec<PathBuf> = all.iter().map(|(_, o)| o.clone()).collect();
        let gb = dir.join("unit.gb");
        let calls = crate::c_calls::body_less(goto, &files, &gb);
        let statics = calls
            .is_ok()
            .then(|| crate::c_calls::const_member_statics(goto, &gb));
        let _ = std::fs::remove_file(&gb);
        let calls = calls?;
        if let Some(statics) = statics {
            let statics = statics?;
            if !statics.is_empty() {
                let f: Vec<Finding> = statics
                    .iter()
                    .map(|s| Finding {
                        what: format!("the static `{}`, a struct with a const member", s.name),
                        file: s.file.clone(),
                        line: s.line,
                        fix: "CBMC's --nondet-static leaves an object with a const member at its initial \
                              value, so its other members would be checked on the first call only; make the \
                              whole object const or move the const members out"
                            .into(),
                    })
                    .collect();
                return Err(refusal(&f));
            }
        }
        let refused: Vec<Finding> = calls
            .iter()
            .filter(|c| !crate::c_calls::allowed(&c.name))
            .map(|c| Finding {
                what: format!("a call of `{}`, which has no body in the sources", c.name),
                file: c.file.clone(),
                line: c.line,
                fix: crate::c_calls::fix(&c.name),
            })
            .collect();
        if !refused.is_empty() {
            return Err(refusal(&refused));
        }
        front.seconds = started.elapsed().as_secs_f64();
        Ok(front)
    }

    /// `cc -E` of `src` into `out` with the unit's flags (and `extra` last).
    fn preprocess(&self, src: &Path, out: &Path, extra: &[&str]) -> Result<String, String> {
        let mut cmd = Command::new(&self.pp[0]);
        cmd.args(&self.pp[1..])
            .args(extra)
            .arg("-E")
            .arg("-o")
            .arg(out)
            .arg(src);
        let o = cmd
            .output()
            .map_err(|e| format!("cannot run the C preprocessor {:?}: {e}", self.pp[0]))?;
        if !o.status.success() {
            return Err(format!(
                "the native C preprocessor failed on {} ({cmd:?}):\n{}",
                src.display(),
                String::from_utf8_lossy(&o.stderr).trim()
            ));
        }
        std::fs::read_to_string(out).map_err(|e| format!("{}: {e}", out.display()))
    }

    /// The preprocessed sources (the text CBMC reads), in the unit's order.
    pub fn sources(&self) -> Vec<PathBuf> {
        self.sources.iter().map(|(_, i)| i.clone()).collect()
    }

    /// The files of one CBMC run: `harness` preprocessed natively (its
    /// harness-owned symbols renamed with the per-run suffix), the adapter
    /// and the sources except `without` (an original source path).
    pub fn files(&self, harness: &Path, without: Option<&Path>) -> Result<Vec<PathBuf>, String> {
        let out = harness.with_extension("i");
        let text = self.preprocess(harness, &out, &[])?;
        let renamed = rename_ident(
            &text,
            HARNESS_NONDET,
            &format!("{HARNESS_NONDET}_{}", self.suffix),
        );
        std::fs::write(&out, renamed).map_err(|e| format!("{}: {e}", out.display()))?;
        let mut files = vec![out, self.adapter.clone()];
        files.extend(
            self.sources
                .iter()
                .filter(|(s, _)| Some(s.as_path()) != without)
                .map(|(_, i)| i.clone()),
        );
        Ok(files)
    }

    /// The directory of the preprocessed files.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

/// Replace the identifier `from` by `to` outside literals (a token-level edit).
fn rename_ident(text: &str, from: &str, to: &str) -> String {
    let mut out = String::with_capacity(text.len() + 64);
    let b = text.as_bytes();
    let mut i = 0;
    let mut quote: Option<u8> = None;
    while i < b.len() {
        let c = b[i];
        if let Some(q) = quote {
            out.push(c as char);
            if c == b'\\' && i + 1 < b.len() {
                out.push(b[i + 1] as char);
                i += 2;
                continue;
            }
            if c == q || c == b'\n' {
                quote = None;
            }
            i += 1;
            continue;
        }
        if c == b'"' || c == b'\'' {
            quote = Some(c);
            out.push(c as char);
            i += 1;
            continue;
        }
        if c.is_ascii_alphabetic() || c == b'_' {
            let start = i;
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
                i += 1;
            }
            let w = &text[start..i];
            out.push_str(if w == from { to } else { w });
            continue;
        }
        // Multi-byte UTF-8 is copied byte-wise through the char boundary.
        let ch = text[i..].chars().next().unwrap_or(' ');
        out.push(ch);
        i += ch.len_utf8().max(1);
    }
    out
}

/// The first project token where two preprocessings differ.
fn first_difference(reference: &[Token], other: &[Token], level: &str) -> Option<Finding> {
    let ours = |t: &&Token| !t.system;
    let a: Vec<&Token> = reference.iter().filter(ours).collect();
    let b: Vec<&Token> = other.iter().filter(ours).collect();
    let at = a
        .iter()
        .zip(&b)
        .position(|(x, y)| x.text != y.text || x.file != y.file)
        .or((a.len() != b.len()).then_some(a.len().min(b.len())))?;
    let t = a.get(at).or(b.get(at)).or(a.last())?;
    Some(Finding {
        what: format!(
            "code that depends on the optimisation level (the preprocessed text differs at {level} from the \
             checked -O1, here at `{}`)",
            t.text
        ),
        file: t.file.clone(),
        line: t.line,
        fix: "the shipped build's -O is not known to portcheck: do not test __OPTIMIZE__, \
              __OPTIMIZE_SIZE__ or __NO_INLINE__ in the controller's code"
            .into(),
    })
}

fn refusal(findings: &[Finding]) -> String {
    let shown: Vec<String> = findings.iter().take(5).map(|f| f.to_string()).collect();
    let more = if findings.len() > 5 {
        format!(" (and {} more)", findings.len() - 5)
    } else {
        String::new()
    };
    format!(
        "the controller uses what CBMC does not model as the native build runs it, so CBMC would check \
         another program than the one that ships: {}{more}",
        shown.join("; ")
    )
}

/// `goto-cc` and `goto-instrument` of the CBMC installation.
#[derive(Debug, Clone, PartialEq)]
pub struct GotoTools {
    pub goto_cc: PathBuf,
    pub goto_instrument: PathBuf,
}

impl GotoTools {
    /// Next to `cbmc`, else on `PATH`, else in the provisioned prefix.
    pub fn locate(cbmc: &Path) -> Result<GotoTools, String> {
        let find = |name: &str| -> Option<PathBuf> {
            let mut cands = vec![];
            if let Some(d) = cbmc.parent() {
                cands.push(d.join(name));
            }
            if let Some(path) = std::env::var_os("PATH") {
                cands.extend(std::env::split_paths(&path).map(|d| d.join(name)));
            }
            if let Some(home) = std::env::var_os("HOME") {
                cands.push(
                    PathBuf::from(home)
                        .join(".local/share/portcheck/cbmc/bin")
                        .join(name),
                );
            }
            cands.into_iter().find(|p| p.is_file())
        };
        match (find("goto-cc"), find("goto-instrument")) {
            (Some(goto_cc), Some(goto_instrument)) => Ok(GotoTools {
                goto_cc,
                goto_instrument,
            }),
            _ => Err(format!(
                "goto-cc and goto-instrument (part of CBMC) were not found next to {}, on PATH or in \
                 ~/.local/share/portcheck/cbmc/bin; portcheck needs them to list the functions the controller \
                 calls; {}",
                cbmc.display(),
                crate::cbmc::INSTALL_HINT
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scan_text(s: &str) -> Vec<Finding> {
        let text = format!("# 1 \"ctl.c\"\n{s}\n");
        scan(&tokens(&text), None)
    }

    #[test]
    fn tokens_not_substrings() {
        assert!(
            scan_text("const char *s = \"long double __CPROVER_x #pragma GCC optimize\";")
                .is_empty()
        );
        assert_eq!(scan_text("long double x;").len(), 1);
        assert_eq!(scan_text("double long x;").len(), 1);
        assert_eq!(scan_text("double y = 1.0L * 2;").len(), 1);
        assert!(scan_text("long n = 1L; double d = 1.0; float f = 2.0f;").is_empty());
        assert_eq!(scan_text("#pragma GCC optimize (\"O3\")").len(), 1);
        assert!(scan_text("#pragma GCC diagnostic push").is_empty());
        assert_eq!(scan_text("#pragma STDC FP_CONTRACT ON").len(), 1);
        assert!(scan_text("#pragma STDC FP_CONTRACT OFF").is_empty());
        assert_eq!(scan_text("#pragma clang fp contract(fast)").len(), 1);
        assert_eq!(
            scan_text("__attribute__((constructor)) static void init(void) {}").len(),
            1
        );
        assert_eq!(
            scan_text("__attribute__((__optimize__(\"fast-math\"), unused)) double f(double);")
                .len(),
            1
        );
        assert!(scan_text("__attribute__ ((__nothrow__ , __leaf__)) double g(double);").is_empty());
        assert_eq!(scan_text("[[gnu::destructor]] void fini(void);").len(), 1);
        assert!(scan_text("[[maybe_unused]] static int a[2]; int b = a[a[0]];").is_empty());
        assert_eq!(
            scan_text("double nondet_portcheck_double(void) { return 0; }").len(),
            1
        );
        assert_eq!(scan_text("int k = __builtin_constant_p(3);").len(), 1);
        assert!(scan_text("int k = __builtin_isnan(x) + __builtin_expect(y, 0);").is_empty());
        // System headers are not the project's.
        let sys = "# 1 \"/usr/include/math.h\" 1 3 4\nlong double sqrtl(long double);\n# 2 \"ctl.c\" 2\nint x;\n";
        assert!(scan(&tokens(sys), None).is_empty());
    }

    #[test]
    fn flags_are_an_allow_list() {
        for ok in [
            "-O1",
            "-O3",
            "-Os",
            "-Wall",
            "-ffunction-sections",
            "-fPIC",
            "-m64",
            "-Iinc",
            "-DX=1",
            "-std=c11",
            "-gdwarf-4",
        ] {
            assert!(flag_allowed(ok), "{ok}");
        }
        for bad in [
            "-ffast-math",
            "-Ofast",
            "-ffp-contract=fast",
            "-funsafe-math-optimizations",
            "-ffinite-math-only",
            "-fno-signed-zeros",
            "-freciprocal-math",
            "-fassociative-math",
            "-mfpmath=387",
            "-Wp,-DX",
            "-march=native",
            "-funsigned-char",
        ] {
            assert!(!flag_allowed(bad), "{bad}");
        }
    }

    #[test]
    fn reserved_defines() {
        assert!(reserved_define("__CPROVER_assert").is_some());
        assert!(reserved_define("nondet_portcheck_double").is_some());
        assert!(reserved_define("abort").is_some());
        assert!(reserved_define("double").is_some());
        assert!(reserved_define("ACC_FAST").is_none());
        assert!(reserved_define("PORTCHECK_VHC_vhc1").is_none());
    }

    #[test]
    fn renames_identifiers_only() {
        let t = "double nondet_portcheck_double(void);\nx = nondet_portcheck_double(); s = \"nondet_portcheck_double\"; nondet_portcheck_double_x;";
        let r = rename_ident(t, HARNESS_NONDET, "nondet_portcheck_double_ab");
        assert_eq!(r.matches("nondet_portcheck_double_ab(").count(), 2);
        assert!(
            r.contains("\"nondet_portcheck_double\"") && r.contains("nondet_portcheck_double_x;")
        );
    }
}
