//! Preprocessed translation units (`.i`): the files CBMC reads, each with
//! GCC line markers that name the project files its text came from.

use std::path::{Path, PathBuf};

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
