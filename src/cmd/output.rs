//! Standard output of the commands. A reader that closes the pipe early
//! (`rover report runs/latest.mcap | head -1`) ends the printing quietly: the write that meets
//! the closed pipe and every later one print nothing and succeed, and the command finishes as
//! it would have. Any other write error is returned, naming standard output.
//!
//! ```ignore
//! use crate::cmd::output::{self, outln};
//! outln!("{} messages", 12)?;
//! output::print(&report_text)?;
//! ```

use std::fmt;
use std::io::{self, Write};
use std::sync::atomic::{AtomicBool, Ordering};

/// Set once a write met a closed pipe.
static CLOSED: AtomicBool = AtomicBool::new(false);

/// Writes formatted text to standard output and flushes it (see the [module docs](self)).
pub fn write_fmt(args: fmt::Arguments<'_>) -> anyhow::Result<()> {
    if CLOSED.load(Ordering::Relaxed) {
        return Ok(());
    }
    let mut out = io::stdout().lock();
    match out.write_fmt(args).and_then(|()| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == io::ErrorKind::BrokenPipe => {
            CLOSED.store(true, Ordering::Relaxed);
            Ok(())
        }
        Err(e) => Err(anyhow::Error::new(e).context("cannot write to standard output")),
    }
}

/// Writes `text` as it is (no newline added).
pub fn print(text: &str) -> anyhow::Result<()> {
    write_fmt(format_args!("{text}"))
}

/// `println!` through [`write_fmt`]: evaluates to `anyhow::Result<()>`.
macro_rules! outln {
    () => {
        $crate::cmd::output::write_fmt(format_args!("\n"))
    };
    ($($arg:tt)*) => {
        $crate::cmd::output::write_fmt(format_args!("{}\n", format_args!($($arg)*)))
    };
}
pub(crate) use outln;
