//! Rust identifiers: the reserved words that cannot be a path segment of an
//! entry point (read by the metadata front end and the driver generator).

const KEYWORDS: &[&str] = &[
    "as", "async", "await", "break", "const", "continue", "crate", "dyn", "else", "enum", "extern",
    "false", "fn", "for", "if", "impl", "in", "let", "loop", "match", "mod", "move", "mut", "pub",
    "ref", "return", "self", "Self", "static", "struct", "super", "trait", "true", "type",
    "unsafe", "use", "where", "while", "abstract", "become", "box", "do", "final", "gen", "macro",
    "override", "priv", "try", "typeof", "unsized", "virtual", "yield",
];

/// A reserved word of Rust (cannot be a path segment of the entry point).
pub fn is_keyword(s: &str) -> bool {
    KEYWORDS.contains(&s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keywords_are_not_path_segments() {
        assert!(is_keyword("fn") && is_keyword("self") && !is_keyword("control"));
    }
}
