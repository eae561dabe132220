//! File output that is never left half written: write a sibling temporary file, then
//! rename; a command's folder of files staged and moved into place when all are written.

use std::io::Write;
use std::path::{Path, PathBuf};

/// A file or folder that could not be read or written, or text that is not UTF-8.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// The operating system refused an operation on `path`.
    #[error("cannot {action} {}: {source}", path.display())]
    Io {
        /// What was being done ("create", "read", "write", "move into place").
        action: &'static str,
        /// The file or folder.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// An output folder was given as a path that names a file.
    #[error("{} is a file, not a folder: give a folder for the output (it is created when missing)", .0.display())]
    NotAFolder(PathBuf),
    /// A file stands where a folder goes, or a folder where a file goes.
    #[error("cannot write {}: a {in_the_way} of that name is in the way", path.display())]
    InTheWay {
        /// The path to be written.
        path: PathBuf,
        /// "file" or "folder".
        in_the_way: &'static str,
    },
    /// Bytes that are not UTF-8 where text was expected.
    #[error(
        "{source_name}: line {line}, column {column} (byte {offset}): byte 0x{byte:02x} is not UTF-8; narratives are UTF-8 text"
    )]
    NotUtf8 {
        /// The file's path, or `<stdin>`.
        source_name: String,
        /// 1-based line of the first bad byte.
        line: usize,
        /// 1-based column (in characters).
        column: usize,
        /// Byte offset from the start.
        offset: usize,
        /// The bad byte.
        byte: u8,
    },
}

impl FileError {
    /// An operating-system error while doing `action` on `path`.
    pub fn io(action: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> FileError {
        let path = path.to_path_buf();
        move |source| FileError::Io {
            action,
            path,
            source,
        }
    }
}

/// Reads a whole file, naming it when that fails.
pub fn read(path: &Path) -> Result<Vec<u8>, FileError> {
    std::fs::read(path).map_err(FileError::io("read", path))
}

/// Writes a whole file atomically, naming it when that fails.
pub fn write(path: &Path, bytes: &[u8]) -> Result<(), FileError> {
    write_atomic(path, bytes).map_err(FileError::io("write", path))
}

/// Writes `bytes` to `path` atomically (temporary file in the same folder, then rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Runs `write` on a staging folder inside `out` and moves what it wrote into `out` only
/// when all of it succeeded, so a failure leaves `out` as it was (no half of a command's
/// files). Entries of the same name in `out` are replaced; one of the other kind (a folder
/// where a file goes) is an error before anything moves.
pub fn write_folder<T, E: From<FileError>>(
    out: &Path,
    write: impl FnOnce(&Path) -> Result<T, E>,
) -> Result<T, E> {
    if out.exists() && !out.is_dir() {
        return Err(FileError::NotAFolder(out.to_path_buf()).into());
    }
    let created = !out.exists();
    std::fs::create_dir_all(out).map_err(FileError::io("create", out))?;
    let staging = out.join(format!(".partial-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&staging);
    std::fs::create_dir_all(&staging).map_err(FileError::io("create", &staging))?;
    let abandon = || {
        let _ = std::fs::remove_dir_all(&staging);
        if created {
            let _ = std::fs::remove_dir(out);
        }
    };
    let value = write(&staging).inspect_err(|_| abandon())?;
    let entries: Vec<PathBuf> = std::fs::read_dir(&staging)
        .map_err(FileError::io("read", &staging))
        .inspect_err(|_| abandon())?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    for from in &entries {
        let to = out.join(from.file_name().unwrap_or_default());
        if to.exists() && to.is_dir() != from.is_dir() {
            abandon();
            let in_the_way = if to.is_dir() { "folder" } else { "file" };
            return Err(FileError::InTheWay {
                path: to,
                in_the_way,
            }
            .into());
        }
    }
    for from in &entries {
        let to = out.join(from.file_name().unwrap_or_default());
        if from.is_dir() && to.exists() {
            std::fs::remove_dir_all(&to).map_err(FileError::io("replace", &to))?;
        }
        std::fs::rename(from, &to).map_err(FileError::io("move into place", &to))?;
    }
    let _ = std::fs::remove_dir(&staging);
    Ok(value)
}

/// Text read from `bytes` of `source` (a file's path, or `<stdin>`): bytes that are not
/// UTF-8 are an error with their line, column and byte offset.
pub fn utf8_text(source: &str, bytes: Vec<u8>) -> Result<String, FileError> {
    String::from_utf8(bytes).map_err(|e| {
        let k = e.utf8_error().valid_up_to();
        let bytes = e.as_bytes();
        let valid = std::str::from_utf8(&bytes[..k]).unwrap_or_default();
        FileError::NotUtf8 {
            source_name: source.to_string(),
            line: valid.matches('\n').count() + 1,
            column: valid.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1,
            offset: k,
            byte: bytes[k],
        }
    })
}
