//! Log lines on standard error, one write each.
//!
//! `eprintln!` formats straight into unbuffered stderr, one write per
//! piece of its format string, so two processes sharing a terminal or a
//! pipe (the workers of one launcher) could interleave their lines
//! ("railopt worker: finished railopt worker: finished …"). A line is
//! formatted first and written whole: a write of at most `PIPE_BUF` bytes
//! to a pipe is atomic, so lines stay whole.

use std::io::Write;

/// Writes `line` (its newline included) to stderr in one `write_all`.
pub fn write_log_line(line: &str) {
    // Nothing sensible is left to do when stderr itself is gone.
    let _ = std::io::stderr().lock().write_all(line.as_bytes());
}

/// `eprintln!` that writes its line whole: see [the module](crate::log).
#[macro_export]
macro_rules! log_line {
    ($($arg:tt)*) => {{
        let mut line = ::std::format!($($arg)*);
        line.push('\n');
        $crate::log::write_log_line(&line);
    }};
}
