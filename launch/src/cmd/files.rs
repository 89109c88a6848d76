//! File helpers shared by the subcommands: atomic writes and numbers read
//! from CSV fields with the file position in the error.

use std::path::Path;

use anyhow::Context;

/// Writes `contents` to `path` atomically (see
/// [`railopt_analyzer::output::write_atomically`], the one writer every
/// output file goes through), with the path in the error.
pub fn write_atomically(path: &Path, contents: &[u8]) -> anyhow::Result<()> {
    railopt_analyzer::output::write_atomically(path, contents)
        .with_context(|| format!("cannot write {}", path.display()))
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
    fn numbers_name_their_place_in_the_file() {
        let error = number(Path::new("in.csv"), 7, "kpz", "12x")
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert_eq!(error, "in.csv: line 7, column `kpz`: not a number: '12x'");
        assert_eq!(number(Path::new("in.csv"), 2, "w", "2.5").ok(), Some(2.5));
    }
}
