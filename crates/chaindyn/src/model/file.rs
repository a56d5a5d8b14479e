//! Reading a text file with a size limit, refusing anything but a regular file.

use crate::model::{FileKind, ReadFailure};
use std::fs::File;
use std::io::Read;
use std::path::Path;

/// Why [`read_text_file`] refused or failed; its message names the file.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("cannot read {what} '{path}': {reason}")]
pub struct ReadError {
    /// What the file was meant to be ("URDF file", "scenario file", …).
    pub what: String,
    /// The path as given (control characters escaped).
    pub path: String,
    /// What went wrong.
    pub reason: ReadFailure,
}

/// The kind of a file type that is not a regular file (a directory, a device, a FIFO, a socket,
/// …), or `None` for a regular file. [`read_text_file`] refuses such files by it; the CLI names
/// the output paths it refuses with [`FileKind::noun`].
pub fn special_kind(t: std::fs::FileType) -> Option<FileKind> {
    if t.is_file() {
        return None;
    }
    if t.is_dir() {
        return Some(FileKind::Directory);
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_char_device() {
            return Some(FileKind::CharDevice);
        }
        if t.is_block_device() {
            return Some(FileKind::BlockDevice);
        }
        if t.is_fifo() {
            return Some(FileKind::Fifo);
        }
        if t.is_socket() {
            return Some(FileKind::Socket);
        }
    }
    Some(FileKind::Other)
}

/// Read the UTF-8 text of the regular file at `path`, at most `limit` bytes.
///
/// Directories, devices, FIFOs and sockets are refused by name from the file's metadata
/// before it is opened (opening a FIFO would block, reading `/dev/zero` would never end), and
/// the opened handle's type is checked again. At most `limit + 1` bytes are read, so a file
/// that grows while it is read cannot exhaust memory. `what` names the file in the error
/// ("URDF file", "scenario file").
pub fn read_text_file(path: impl AsRef<Path>, what: &str, limit: u64) -> Result<String, ReadError> {
    let path = path.as_ref();
    let fail = |reason: ReadFailure| ReadError { what: super::printable(what), path: super::printable(&path.display().to_string()), reason };
    let meta = std::fs::metadata(path).map_err(|e| fail(ReadFailure::io(&e)))?;
    if let Some(kind) = special_kind(meta.file_type()) {
        return Err(fail(ReadFailure::NotRegular { kind }));
    }
    let file = File::open(path).map_err(|e| fail(ReadFailure::io(&e)))?;
    let meta = file.metadata().map_err(|e| fail(ReadFailure::io(&e)))?;
    if let Some(kind) = special_kind(meta.file_type()) {
        return Err(fail(ReadFailure::NotRegular { kind }));
    }
    let too_large = || fail(ReadFailure::TooLarge { limit });
    if meta.len() > limit {
        return Err(too_large());
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(limit.saturating_add(1)).read_to_end(&mut bytes).map_err(|e| fail(ReadFailure::io(&e)))?;
    if bytes.len() as u64 > limit {
        return Err(too_large());
    }
    String::from_utf8(bytes).map_err(|e| fail(ReadFailure::NotUtf8 { offset: e.utf8_error().valid_up_to() }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn special_files_are_refused_by_name() {
        let e = read_text_file("/", "URDF file", 1 << 20).unwrap_err();
        assert!(e.to_string().contains("directory") && e.to_string().contains("'/'"), "{e}");
        #[cfg(unix)]
        {
            let e = read_text_file("/dev/zero", "URDF file", 1 << 20).unwrap_err();
            assert_eq!(e.reason, ReadFailure::NotRegular { kind: FileKind::CharDevice }, "{e}");
            assert!(e.to_string().contains("character device"), "{e}");
        }
        let e = read_text_file("/nonexistent/x.urdf", "URDF file", 10).unwrap_err();
        assert_eq!(e.path, "/nonexistent/x.urdf");
    }

    #[test]
    fn the_limit_is_inclusive_and_text_must_be_utf8() {
        let dir = std::env::temp_dir().join(format!("chaindyn-read-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("ten.txt");
        std::fs::write(&p, "0123456789").unwrap();
        assert_eq!(read_text_file(&p, "file", 10).unwrap(), "0123456789");
        let e = read_text_file(&p, "file", 9).unwrap_err();
        assert_eq!(e.reason, ReadFailure::TooLarge { limit: 9 });
        assert!(e.to_string().contains("larger than the limit of 9 bytes"), "{e}");
        std::fs::write(&p, [0x66, 0xff, 0x66]).unwrap();
        let e = read_text_file(&p, "file", 10).unwrap_err();
        assert_eq!(e.reason, ReadFailure::NotUtf8 { offset: 1 });
        assert!(e.to_string().contains("not UTF-8"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
