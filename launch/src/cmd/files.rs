//! File helpers shared by the subcommands: atomic writes and numbers read
//! from CSV fields with the file position in the error.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;

/// Writes `contents` to `path` through a temporary file in the same directory
/// and a rename, so readers never see a half-written file.
pub fn write_atomically(path: &Path, contents: &[u8]) -> anyhow::Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let file_name = path
        .file_name()
        .with_context(|| format!("{} is not a file path", path.display()))?;
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        file_name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| -> std::io::Result<()> {
        let mut file = std::fs::File::create(&tmp)?;
        file.write_all(contents)?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        // Best effort: do not leave the temporary file behind.
        let _ = std::fs::remove_file(&tmp);
    }
    result.with_context(|| format!("cannot write {}", path.display()))
}

/// Parses a CSV field as a number; the error names the file, its line and
/// the column, as a user looking at the file would.
pub fn number(path: &Path, line: usize, column: &str, field: &str) -> anyhow::Result<f64> {
    field.parse::<f64>().with_context(|| {
        format!(
            "{}: line {line}, column `{column}`: not a number: '{field}'",
            path.display()
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_replaces_the_file_and_leaves_no_temporary() {
        let dir = std::env::temp_dir().join(format!("railopt-files-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{e}"));
        let path = dir.join("model.json");
        write_atomically(&path, b"first").unwrap_or_else(|e| panic!("{e}"));
        write_atomically(&path, b"second").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(std::fs::read(&path).unwrap_or_default(), b"second");
        let entries = std::fs::read_dir(&dir).map(Iterator::count).unwrap_or(0);
        assert_eq!(entries, 1);
        std::fs::remove_dir_all(&dir).unwrap_or_else(|e| panic!("{e}"));
    }

    #[test]
    fn numbers_name_their_place_in_the_file() {
        let error = number(Path::new("in.csv"), 7, "kpz", "12x")
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert_eq!(error, "in.csv: line 7, column `kpz`: not a number: '12x'");
        assert_eq!(number(Path::new("in.csv"), 2, "w", "2.5").ok(), Some(2.5));
    }
}
