//! Names that belong to CBMC and to portcheck's harnesses: the project's
//! code and its `defines` may not define or use them (the harness is
//! preprocessed with the same defines, so a define could rename its parts).

use super::tokens::{lex_line, Kind};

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
