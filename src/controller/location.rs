//! Where a C function is defined: the source location SARIF results point at.
//!
//! A small lexical scan (comments, string and character literals skipped):
//! the first `name (...) {` in the sources is the definition; failing that,
//! the first `name (...);` in the header is its declaration.

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A 1-based line and column in a file.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Location {
    pub file: PathBuf,
    pub line: usize,
    pub column: usize,
}

/// The definition of `name` in `sources`, else its declaration in `header`.
pub fn entry(sources: &[PathBuf], header: &Path, name: &str) -> Option<Location> {
    let find = |files: &[&Path], want_body: bool| {
        files.iter().find_map(|f| {
            let text = std::fs::read_to_string(f).ok()?;
            let (line, column) = find_function(&text, name, want_body)?;
            Some(Location {
                file: f.to_path_buf(),
                line,
                column,
            })
        })
    };
    let srcs: Vec<&Path> = sources.iter().map(PathBuf::as_path).collect();
    find(&srcs, true).or_else(|| find(&[header], false))
}

/// Replace comments and literals by spaces (newlines kept, so offsets and lines stay).
fn blank(text: &str) -> Vec<u8> {
    let b = text.as_bytes();
    let mut out = b.to_vec();
    let mut i = 0;
    while i < b.len() {
        let end = match (b[i], b.get(i + 1)) {
            (b'/', Some(b'/')) => (i..b.len()).find(|&j| b[j] == b'\n').unwrap_or(b.len()),
            (b'/', Some(b'*')) => b[i + 2..]
                .windows(2)
                .position(|w| w == b"*/")
                .map_or(b.len(), |p| i + 2 + p + 2),
            (q @ (b'"' | b'\''), _) => {
                let mut j = i + 1;
                while j < b.len() && b[j] != q && b[j] != b'\n' {
                    j += if b[j] == b'\\' { 2 } else { 1 };
                }
                (j + 1).min(b.len())
            }
            _ => {
                i += 1;
                continue;
            }
        };
        for c in &mut out[i..end] {
            if *c != b'\n' {
                *c = b' ';
            }
        }
        i = end.max(i + 1);
    }
    out
}

/// 1-based (line, column) of `name(` followed, after the parameter list, by
/// `{` (`want_body`) or `;`.
fn find_function(text: &str, name: &str, want_body: bool) -> Option<(usize, usize)> {
    let b = blank(text);
    let ident = |c: u8| c.is_ascii_alphanumeric() || c == b'_';
    let n = name.as_bytes();
    let mut i = 0;
    while i + n.len() <= b.len() {
        let hit = &b[i..i + n.len()] == n
            && (i == 0 || !ident(b[i - 1]))
            && b.get(i + n.len()).is_none_or(|&c| !ident(c));
        if hit {
            let mut j = i + n.len();
            while j < b.len() && b[j].is_ascii_whitespace() {
                j += 1;
            }
            if b.get(j) == Some(&b'(') {
                let mut depth = 0usize;
                while j < b.len() {
                    match b[j] {
                        b'(' => depth += 1,
                        b')' => {
                            depth -= 1;
                            if depth == 0 {
                                break;
                            }
                        }
                        _ => {}
                    }
                    j += 1;
                }
                j += 1;
                while j < b.len() && b[j].is_ascii_whitespace() {
                    j += 1;
                }
                let want = if want_body { b'{' } else { b';' };
                if b.get(j) == Some(&want) {
                    let line = 1 + b[..i].iter().filter(|&&c| c == b'\n').count();
                    let col = i - b[..i]
                        .iter()
                        .rposition(|&c| c == b'\n')
                        .map_or(0, |p| p + 1);
                    return Some((line, col + 1));
                }
            }
        }
        i += 1;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn definition_not_call_comment_or_declaration() {
        let c = "/* acc_step(x) { in a comment */\n\
                 double acc_step(double v);\n\
                 static const char *s = \"acc_step() {\";\n\
                 double other(void) { return acc_step(1.0); }\n\
                 double\n  acc_step (double v,\n  double w)\n{\n  return v; }\n";
        assert_eq!(find_function(c, "acc_step", true), Some((6, 3)));
        assert_eq!(find_function(c, "acc_step", false), Some((2, 8)));
        assert_eq!(find_function(c, "acc", true), None);
        assert_eq!(
            find_function("int my_acc_step(void) {}", "acc_step", true),
            None
        );
    }
}
