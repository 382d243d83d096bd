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

/// `x` with `decimals` digits after the point, a value that rounds to zero printed as `0.000…`
/// (never `-0.000`): a reader sees a sign only where there is one.
pub fn fixed(x: f64, decimals: usize) -> String {
    let text = format!("{x:.decimals$}");
    match text.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_owned(),
        _ => text,
    }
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

#[cfg(test)]
mod tests {
    use super::fixed;

    #[test]
    fn a_value_that_rounds_to_zero_has_no_sign() {
        assert_eq!(fixed(-0.00001, 4), "0.0000");
        assert_eq!(fixed(-0.0, 2), "0.00");
        assert_eq!(fixed(-0.00006, 4), "-0.0001");
        assert_eq!(fixed(1.23456, 2), "1.23");
        assert_eq!(fixed(f64::NAN, 2), "NaN");
        assert_eq!(fixed(f64::NEG_INFINITY, 1), "-inf");
    }
}
