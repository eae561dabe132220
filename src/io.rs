//! File output that is never left half written: write a sibling temporary file, then
//! rename; a command's folder of files staged and moved into place when all are written.

use std::io::Write;
use std::path::Path;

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
pub fn write_folder<T>(
    out: &Path,
    write: impl FnOnce(&Path) -> Result<T, String>,
) -> Result<T, String> {
    if out.exists() && !out.is_dir() {
        return Err(format!(
            "{} is a file, not a folder: give a folder for the output (it is created when missing)",
            out.display()
        ));
    }
    let created = !out.exists();
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let staging = out.join(format!(".partial-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&staging);
    std::fs::create_dir_all(&staging)
        .map_err(|e| format!("cannot create {}: {e}", staging.display()))?;
    let abandon = |e: String| {
        let _ = std::fs::remove_dir_all(&staging);
        if created {
            let _ = std::fs::remove_dir(out);
        }
        e
    };
    let value = write(&staging).map_err(abandon)?;
    let entries: Vec<std::path::PathBuf> = std::fs::read_dir(&staging)
        .map_err(|e| abandon(format!("cannot read {}: {e}", staging.display())))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    for from in &entries {
        let to = out.join(from.file_name().unwrap_or_default());
        if to.exists() && to.is_dir() != from.is_dir() {
            return Err(abandon(format!(
                "cannot write {}: a {} of that name is in the way",
                to.display(),
                if to.is_dir() { "folder" } else { "file" }
            )));
        }
    }
    for from in &entries {
        let to = out.join(from.file_name().unwrap_or_default());
        if from.is_dir() && to.exists() {
            std::fs::remove_dir_all(&to)
                .map_err(|e| format!("cannot replace {}: {e}", to.display()))?;
        }
        std::fs::rename(from, &to)
            .map_err(|e| format!("cannot move {} into place: {e}", to.display()))?;
    }
    let _ = std::fs::remove_dir(&staging);
    Ok(value)
}

/// Text read from `bytes` of `source` (a file's path, or `<stdin>`): bytes that are not
/// UTF-8 are an error with their line, column and byte offset.
pub fn utf8_text(source: &str, bytes: Vec<u8>) -> Result<String, String> {
    String::from_utf8(bytes).map_err(|e| {
        let k = e.utf8_error().valid_up_to();
        let bytes = e.as_bytes();
        let valid = std::str::from_utf8(&bytes[..k]).unwrap_or_default();
        let line = valid.matches('\n').count() + 1;
        let column = valid.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        format!(
            "{source}: line {line}, column {column} (byte {k}): byte 0x{:02x} is not UTF-8; narratives are UTF-8 text",
            bytes[k]
        )
    })
}
