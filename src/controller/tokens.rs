//! Tokens of GCC-preprocessed C (`cc -E` with line markers), each with the
//! file and line it came from and whether that is a system header: what
//! the front end's scans read, so comments and string literals never match.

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

pub(crate) fn lex_line(s: &str, file: &str, line: u32, system: bool, out: &mut Vec<Token>) {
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
            // One character (a byte of ASCII, or all of a multi-byte one).
            let len = s[i..].chars().next().map_or(1, char::len_utf8);
            push(out, &s[i..i + len], Kind::Punct);
            i += len;
        }
    }
}

/// A floating literal of type `long double` (`1.0L`, `1e3l`, `0x1p3L`).
pub(crate) fn long_double_literal(n: &str) -> bool {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_character_of_several_bytes_is_one_token() {
        let mut out = vec![];
        lex_line("-1.7😀%D", "f.c", 1, false, &mut out);
        let texts: Vec<&str> = out.iter().map(|t| t.text.as_str()).collect();
        assert_eq!(texts, ["-", "1.7", "😀", "%", "D"]);
    }
}
