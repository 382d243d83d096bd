//! Opening the files a run reads (launch files, terrain files, traces): only regular files, and
//! no larger than a limit, so a FIFO, a device (`/dev/zero`) or a directory is refused at once
//! with a message instead of blocking or filling memory.

use std::fs::File;
use std::io::{self, Read};
use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
use std::path::Path;

/// The largest launch, campaign or terrain description read (bytes).
pub const MAX_TEXT_BYTES: u64 = 16 << 20;

/// Opens `path` for reading if it is a regular file of at most `max_bytes`. It is opened
/// non-blocking (a FIFO's open would wait for a writer), then checked on the open descriptor,
/// so what is checked is what is read.
pub fn open_regular(path: &Path, max_bytes: u64) -> io::Result<File> {
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)?;
    let meta = file.metadata()?;
    let kind = meta.file_type();
    if !kind.is_file() {
        let what = if kind.is_dir() {
            "a directory"
        } else if kind.is_fifo() {
            "a FIFO"
        } else if kind.is_char_device() {
            "a character device"
        } else if kind.is_block_device() {
            "a block device"
        } else if kind.is_socket() {
            "a socket"
        } else {
            "not a regular file"
        };
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("it is {what}, not a regular file"),
        ));
    }
    if meta.len() > max_bytes {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!(
                "it is {} bytes, over the limit of {max_bytes} bytes",
                meta.len()
            ),
        ));
    }
    Ok(file)
}

/// The text of a regular file of at most `max_bytes` (see [`open_regular`]); a file that grows
/// past the limit while it is read is refused too.
pub fn read_text(path: &Path, max_bytes: u64) -> io::Result<String> {
    let file = open_regular(path, max_bytes)?;
    let mut text = String::new();
    file.take(max_bytes + 1).read_to_string(&mut text)?;
    if text.len() as u64 > max_bytes {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("it grew over the limit of {max_bytes} bytes while it was read"),
        ));
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn refusal(path: &Path) -> String {
        read_text(path, MAX_TEXT_BYTES).unwrap_err().to_string()
    }

    #[test]
    fn a_device_a_directory_and_a_fifo_are_refused_without_blocking() {
        assert_eq!(
            refusal(Path::new("/dev/zero")),
            "it is a character device, not a regular file"
        );
        assert_eq!(
            refusal(Path::new("/")),
            "it is a directory, not a regular file"
        );
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("fifo");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: `c` is a valid NUL-terminated path for the whole call.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        assert_eq!(refusal(&fifo), "it is a FIFO, not a regular file");
        let big = dir.path().join("big");
        std::fs::write(&big, vec![b'#'; 100]).unwrap();
        assert_eq!(
            read_text(&big, 99).unwrap_err().to_string(),
            "it is 100 bytes, over the limit of 99 bytes"
        );
        assert_eq!(read_text(&big, 100).unwrap().len(), 100);
    }
}
