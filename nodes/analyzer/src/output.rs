//! Writing output files so that a reader never sees half a file: every
//! file of a study's output folder (the report, models, histories) goes
//! through [`write_atomically`].

use std::io::Write as _;
use std::path::{Path, PathBuf};

use railopt_report::ReportFile;

/// Writes `contents` to `path` through a temporary file in the same
/// directory and a rename. On failure the temporary file is removed.
pub fn write_atomically(path: &Path, contents: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let file_name = path.file_name().ok_or_else(|| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("{} is not a file path", path.display()),
        )
    })?;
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
    result
}

/// Writes every report file into `dir` (created if missing), each atomically.
pub fn write_report(dir: &Path, files: &[ReportFile]) -> Result<(), String> {
    {
        // Other nodes of this process may be creating listeners (tests).
        let _steady = railopt_messages::umask::hold();
        std::fs::create_dir_all(dir).map_err(|e| format!("creating `{}`: {e}", dir.display()))?;
    }
    for file in files {
        let path = dir.join(&file.name);
        write_atomically(&path, &file.contents)
            .map_err(|e| format!("writing `{}`: {e}", path.display()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_replaces_the_file_and_leaves_no_temporary() {
        let dir = std::env::temp_dir().join(format!("railopt-output-test-{}", std::process::id()));
        let files = |text: &str| {
            vec![ReportFile {
                name: "report.md".to_owned(),
                contents: text.as_bytes().to_vec(),
            }]
        };
        write_report(&dir, &files("first")).expect("writes");
        write_report(&dir, &files("second")).expect("rewrites");
        assert_eq!(
            std::fs::read(dir.join("report.md")).expect("reads"),
            b"second"
        );
        let entries = std::fs::read_dir(&dir).map(Iterator::count).expect("lists");
        assert_eq!(entries, 1, "no temporary file is left");
        assert!(write_atomically(&dir.join("missing").join("x"), b"x").is_err());
        assert_eq!(
            std::fs::read_dir(&dir).map(Iterator::count).expect("lists"),
            1
        );
        std::fs::remove_dir_all(&dir).expect("cleans up");
    }
}
