//! File output that is never left half written and never takes what it did not write:
//! a file goes to a sibling temporary file, then is renamed; a command's folder of
//! files is staged inside the output folder and swapped in with renames only, rolled
//! back when a rename fails. A folder that holds anything the run did not write is
//! refused unless the user asked (`--force`), and then only files of the same name are
//! replaced: nothing else in it is deleted or touched.

use std::io::Write;
use std::path::{Path, PathBuf};

/// The prefix of a command's staging folder inside its output folder; the process id
/// follows, so a later run can tell a dead run's leftovers from a live one's.
pub const STAGING_PREFIX: &str = ".partial-";

/// A command's scratch folder inside its staging folder (files it needs while it runs,
/// such as models it exports to read back): removed with the staging, never moved into
/// the output.
pub const SCRATCH: &str = ".scratch";

/// Where a replaced file waits inside the staging folder until the swap is done.
const REPLACED: &str = ".replaced";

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
    /// The output folder holds entries this run did not write, and `--force` was not given.
    #[error(
        "{flag} {}: the folder holds {count} entr{} this run did not write ({}): give a new or empty folder, or add --force to write into it (files of the same name are then replaced; nothing else is touched)",
        path.display(), if *count == 1 { "y" } else { "ies" }, shown.join(", ")
    )]
    NotEmpty {
        /// The flag that named it (`--out`, `DIR`).
        flag: &'static str,
        /// The folder.
        path: PathBuf,
        /// How many entries it holds.
        count: usize,
        /// The first few of their names.
        shown: Vec<String>,
    },
    /// A file to be written exists already, and `--force` was not given.
    #[error(
        "{flag} {}: the file exists: give a new name, or add --force to replace it",
        path.display()
    )]
    Exists {
        /// The flag that named it.
        flag: &'static str,
        /// The file.
        path: PathBuf,
    },
    /// An input of the command lies inside its output folder.
    #[error(
        "{input_flag} {} lies inside the output folder {}: a command never writes where it reads; give an output folder outside the inputs",
        input.display(), out.display()
    )]
    InputUnderOutput {
        /// The input's flag (`--rgb`, `DATASET`).
        input_flag: &'static str,
        /// The input.
        input: PathBuf,
        /// The output folder.
        out: PathBuf,
    },
    /// Another live process is writing into the same folder.
    #[error(
        "{}: another naivphys run (process {pid}) is writing into this folder: wait for it, or give another folder",
        path.display()
    )]
    Busy {
        /// The folder.
        path: PathBuf,
        /// The other process.
        pid: u32,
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

/// What a command was told about its output: the flag that named it, whether it may
/// write into a folder (or over a file) holding what it did not write, and the inputs
/// it reads, none of which may lie inside the output.
#[derive(Clone, Debug, Default)]
pub struct OutputPolicy {
    /// The flag that named the output, for messages (`--out`).
    pub flag: &'static str,
    /// `--force`: write into a non-empty folder, replacing files of the same name.
    pub force: bool,
    /// The command's inputs, each with its flag.
    pub inputs: Vec<(&'static str, PathBuf)>,
}

impl OutputPolicy {
    /// The policy for `--out`, with `force` and no inputs yet.
    pub fn out(force: bool) -> OutputPolicy {
        OutputPolicy {
            flag: "--out",
            force,
            inputs: Vec::new(),
        }
    }

    /// The same policy with the output named by `flag`.
    pub fn named(mut self, flag: &'static str) -> OutputPolicy {
        self.flag = flag;
        self
    }

    /// The same policy with one more input.
    pub fn input(mut self, flag: &'static str, path: &Path) -> OutputPolicy {
        self.inputs.push((flag, path.to_path_buf()));
        self
    }

    /// Refuses an output that contains one of the inputs.
    pub fn check_inputs(&self, out: &Path) -> Result<(), FileError> {
        let out_abs = absolute(out);
        for (flag, input) in &self.inputs {
            let inp = absolute(input);
            if inp.starts_with(&out_abs) {
                return Err(FileError::InputUnderOutput {
                    input_flag: flag,
                    input: input.clone(),
                    out: out.to_path_buf(),
                });
            }
        }
        Ok(())
    }
}

/// `path` made absolute with symbolic links resolved as far as it exists (the rest,
/// which does not exist yet, appended as written, `.` and `..` folded).
fn absolute(path: &Path) -> PathBuf {
    let joined = std::env::current_dir()
        .map(|d| d.join(path))
        .unwrap_or_else(|_| path.to_path_buf());
    let mut existing = joined.as_path();
    let mut rest = Vec::new();
    loop {
        if let Ok(c) = existing.canonicalize() {
            let mut out = c;
            for part in rest.iter().rev() {
                match part {
                    std::path::Component::ParentDir => {
                        out.pop();
                    }
                    std::path::Component::CurDir => {}
                    other => out.push(other.as_os_str()),
                }
            }
            return out;
        }
        match (existing.parent(), existing.components().next_back()) {
            (Some(p), Some(last)) => {
                rest.push(last);
                existing = p;
            }
            _ => return joined,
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

/// Writes one output file a command was asked for: refused when it exists and the
/// policy has no `force`, or when it would replace one of the inputs; written whole.
pub fn write_new(path: &Path, bytes: &[u8], policy: &OutputPolicy) -> Result<(), FileError> {
    if path.is_dir() {
        return Err(FileError::InTheWay {
            path: path.to_path_buf(),
            in_the_way: "folder",
        });
    }
    let target = absolute(path);
    for (flag, input) in &policy.inputs {
        if absolute(input) == target {
            return Err(FileError::InputUnderOutput {
                input_flag: flag,
                input: input.clone(),
                out: path.to_path_buf(),
            });
        }
    }
    if path.exists() && !policy.force {
        return Err(FileError::Exists {
            flag: policy.flag,
            path: path.to_path_buf(),
        });
    }
    write(path, bytes)
}

/// Writes `bytes` to `path` atomically (temporary file in the same folder, then rename).
/// Temporary files of the same name left by dead processes are removed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    let prefix = format!(".{name}.tmp");
    let tmp = dir.join(format!("{prefix}{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    remove_dead_leftovers(dir, &prefix);
    result
}

/// Whether process `pid` is alive (Linux's `/proc`; elsewhere every process counts as
/// alive, so that nothing of a live run is ever removed).
fn process_alive(pid: u32) -> bool {
    if !Path::new("/proc/self").exists() {
        return true;
    }
    Path::new("/proc").join(pid.to_string()).exists()
}

/// The process id in a leftover's name `PREFIX<pid>[-<n>]`.
fn leftover_pid(name: &str, prefix: &str) -> Option<u32> {
    let rest = name.strip_prefix(prefix)?;
    rest.split('-').next()?.parse().ok()
}

/// Removes the entries of `dir` named `prefix<pid>...` whose process is dead: what a
/// kill, an abort or running out of memory left behind.
fn remove_dead_leftovers(dir: &Path, prefix: &str) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        match leftover_pid(&name, prefix) {
            Some(pid) if pid != std::process::id() && !process_alive(pid) => {
                let p = e.path();
                let _ = if p.is_dir() {
                    std::fs::remove_dir_all(&p)
                } else {
                    std::fs::remove_file(&p)
                };
            }
            _ => {}
        }
    }
}

/// The staging folder: removed on every way out (error, panic) unless committed.
struct Staging {
    dir: PathBuf,
    out: PathBuf,
    out_created: bool,
    committed: bool,
}

impl Drop for Staging {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
        if self.out_created && !self.committed {
            let _ = std::fs::remove_dir(&self.out);
        }
    }
}

/// Runs `write` on a staging folder inside `out` and swaps what it wrote into `out` only
/// when all of it succeeded, so a failure leaves `out` as it was. `out` must be missing
/// or empty, unless `policy.force`: then files of the same name are replaced and folders
/// of the same name merged into, and everything else in `out` stays. Staging folders
/// of dead runs are removed first; inputs inside `out` are refused.
pub fn write_folder<T, E: From<FileError>>(
    out: &Path,
    policy: &OutputPolicy,
    write: impl FnOnce(&Path) -> Result<T, E>,
) -> Result<T, E> {
    write_folder_with(out, policy, write, &|from, to| std::fs::rename(from, to))
}

fn write_folder_with<T, E: From<FileError>>(
    out: &Path,
    policy: &OutputPolicy,
    write: impl FnOnce(&Path) -> Result<T, E>,
    rename: &dyn Fn(&Path, &Path) -> std::io::Result<()>,
) -> Result<T, E> {
    if out.exists() && !out.is_dir() {
        return Err(FileError::NotAFolder(out.to_path_buf()).into());
    }
    policy.check_inputs(out)?;
    let created = !out.exists();
    std::fs::create_dir_all(out).map_err(FileError::io("create", out))?;
    remove_dead_leftovers(out, STAGING_PREFIX);
    if let Err(e) = check_writable(out, policy) {
        if created {
            let _ = std::fs::remove_dir(out);
        }
        return Err(e.into());
    }
    let mut staging = Staging {
        dir: out.join(format!("{STAGING_PREFIX}{}", std::process::id())),
        out: out.to_path_buf(),
        out_created: created,
        committed: false,
    };
    std::fs::create_dir_all(&staging.dir).map_err(FileError::io("create", &staging.dir))?;
    let value = write(&staging.dir)?;
    swap_in(&staging.dir, out, rename)?;
    staging.committed = true;
    Ok(value)
}

/// Refuses a folder that another live run is writing into, or (without `force`) one
/// that holds anything.
fn check_writable(out: &Path, policy: &OutputPolicy) -> Result<(), FileError> {
    let mut names = Vec::new();
    for e in std::fs::read_dir(out)
        .map_err(FileError::io("read", out))?
        .flatten()
    {
        let name = e.file_name().to_string_lossy().into_owned();
        if let Some(pid) = leftover_pid(&name, STAGING_PREFIX) {
            return Err(FileError::Busy {
                path: out.to_path_buf(),
                pid,
            });
        }
        names.push(name);
    }
    if names.is_empty() || policy.force {
        return Ok(());
    }
    names.sort();
    Err(FileError::NotEmpty {
        flag: policy.flag,
        path: out.to_path_buf(),
        count: names.len(),
        shown: names.into_iter().take(4).collect(),
    })
}

/// One rename done while swapping in, so that it can be undone.
enum Done {
    /// A staged entry moved to its place.
    Moved { from: PathBuf, to: PathBuf },
    /// An existing file moved aside (into the staging folder) to be replaced.
    Aside { from: PathBuf, to: PathBuf },
}

/// Moves the staged entries into `out` (merging into folders of the same name, files of
/// the same name moved aside first); on any failure every rename done is undone in
/// reverse, so `out` is as it was.
fn swap_in(
    staging: &Path,
    out: &Path,
    rename: &dyn Fn(&Path, &Path) -> std::io::Result<()>,
) -> Result<(), FileError> {
    let aside = staging.join(REPLACED);
    let mut plan = Vec::new();
    plan_moves(staging, out, &aside, &mut plan)?;
    let mut done: Vec<Done> = Vec::new();
    let result = (|| {
        for (from, to, replaces) in &plan {
            if let Some(backup) = replaces {
                if let Some(p) = backup.parent() {
                    std::fs::create_dir_all(p).map_err(FileError::io("create", p))?;
                }
                rename(to, backup).map_err(FileError::io("move aside", to))?;
                done.push(Done::Aside {
                    from: to.clone(),
                    to: backup.clone(),
                });
            }
            rename(from, to).map_err(FileError::io("move into place", to))?;
            done.push(Done::Moved {
                from: from.clone(),
                to: to.clone(),
            });
        }
        Ok(())
    })();
    if result.is_err() {
        for d in done.iter().rev() {
            let _ = match d {
                Done::Moved { from, to } => std::fs::rename(to, from),
                Done::Aside { from, to } => std::fs::rename(to, from),
            };
        }
    }
    result
}

/// The renames that put `staged`'s entries into `out`: (from, to, where the file it
/// replaces goes aside). A folder that exists in both is merged into; a file where a
/// folder goes (or the reverse) is an error before anything moves.
fn plan_moves(
    staged: &Path,
    out: &Path,
    aside: &Path,
    plan: &mut Vec<(PathBuf, PathBuf, Option<PathBuf>)>,
) -> Result<(), FileError> {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(staged)
        .map_err(FileError::io("read", staged))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            !matches!(
                p.file_name().and_then(|n| n.to_str()),
                Some(REPLACED | SCRATCH)
            )
        })
        .collect();
    entries.sort();
    for from in entries {
        let name = from.file_name().unwrap_or_default().to_owned();
        let to = out.join(&name);
        let (from_dir, to_meta) = (from.is_dir(), std::fs::symlink_metadata(&to).ok());
        match to_meta {
            None => plan.push((from, to, None)),
            Some(m) if m.is_dir() && from_dir => plan_moves(&from, &to, &aside.join(&name), plan)?,
            Some(m) if !m.is_dir() && !from_dir => plan.push((from, to, Some(aside.join(name)))),
            Some(m) => {
                return Err(FileError::InTheWay {
                    path: to,
                    in_the_way: if m.is_dir() { "folder" } else { "file" },
                });
            }
        }
    }
    Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("naivphys-io-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn write_two(dir: &Path) -> Result<(), FileError> {
        write(&dir.join("a.txt"), b"new a")?;
        write(&dir.join("models/obj_000001.ply"), b"new model")
    }

    #[test]
    fn a_folder_holding_other_files_is_refused_without_force_and_kept_with_it() {
        let d = scratch("force");
        let out = d.join("out");
        write(&out.join("models/my_model.ply"), b"mine").unwrap();
        write(&out.join("a.txt"), b"old a").unwrap();
        let e = write_folder(&out, &OutputPolicy::out(false), write_two).unwrap_err();
        assert!(matches!(e, FileError::NotEmpty { count: 2, .. }), "{e}");
        assert!(e.to_string().contains("--force"), "{e}");
        assert_eq!(std::fs::read(out.join("a.txt")).unwrap(), b"old a");
        write_folder(&out, &OutputPolicy::out(true), write_two).unwrap();
        // Forced: the same names replaced, everything else left alone.
        assert_eq!(std::fs::read(out.join("a.txt")).unwrap(), b"new a");
        assert_eq!(
            std::fs::read(out.join("models/my_model.ply")).unwrap(),
            b"mine"
        );
        assert_eq!(
            std::fs::read(out.join("models/obj_000001.ply")).unwrap(),
            b"new model"
        );
        let left: Vec<_> = std::fs::read_dir(&out).unwrap().flatten().collect();
        assert_eq!(left.len(), 2, "no staging folder left: {left:?}");
    }

    #[test]
    fn a_rename_that_fails_halfway_rolls_every_rename_back() {
        let d = scratch("rollback");
        let out = d.join("out");
        write(&out.join("a.txt"), b"old a").unwrap();
        write(&out.join("models/obj_000001.ply"), b"old model").unwrap();
        for fail_at in 0..4 {
            let calls = std::cell::Cell::new(0);
            let rename = |a: &Path, b: &Path| {
                calls.set(calls.get() + 1);
                if calls.get() > fail_at {
                    Err(std::io::Error::other("injected"))
                } else {
                    std::fs::rename(a, b)
                }
            };
            let e =
                write_folder_with(&out, &OutputPolicy::out(true), write_two, &rename).unwrap_err();
            assert!(e.to_string().contains("injected"), "{e}");
            assert_eq!(std::fs::read(out.join("a.txt")).unwrap(), b"old a");
            assert_eq!(
                std::fs::read(out.join("models/obj_000001.ply")).unwrap(),
                b"old model"
            );
            let names: Vec<_> = std::fs::read_dir(&out)
                .unwrap()
                .flatten()
                .map(|e| e.file_name())
                .collect();
            assert_eq!(names.len(), 2, "failing at rename {fail_at}: {names:?}");
        }
    }

    #[test]
    fn a_failed_or_panicking_write_leaves_no_staging_and_no_new_folder() {
        let d = scratch("abandon");
        let out = d.join("new");
        let e = write_folder(&out, &OutputPolicy::out(false), |s| {
            write(&s.join("a.txt"), b"x")?;
            Err::<(), _>(FileError::NotAFolder(s.to_path_buf()))
        });
        assert!(e.is_err());
        assert!(!out.exists());
        let r = std::panic::catch_unwind(|| {
            let _ = write_folder::<(), FileError>(&out, &OutputPolicy::out(false), |s| {
                write(&s.join("a.txt"), b"x")?;
                panic!("mid-way")
            });
        });
        assert!(r.is_err());
        assert!(!out.exists());
    }

    #[test]
    fn staging_of_dead_runs_is_removed_and_of_live_ones_refused() {
        let d = scratch("stale");
        let out = d.join("out");
        // No process has an id this large on Linux (pid_max is at most 2^22).
        let dead = out.join(format!("{STAGING_PREFIX}4294967290"));
        write(&dead.join("half.png"), b"x").unwrap();
        write_folder(&out, &OutputPolicy::out(false), write_two).unwrap();
        assert!(!dead.exists());
        assert!(out.join("a.txt").exists());
        let live = scratch("live").join("out");
        write(&live.join(format!("{STAGING_PREFIX}1/x")), b"x").unwrap();
        let e = write_folder(&live, &OutputPolicy::out(true), write_two).unwrap_err();
        assert!(matches!(e, FileError::Busy { pid: 1, .. }), "{e}");
    }

    #[test]
    fn inputs_inside_the_output_are_refused() {
        let d = scratch("inputs");
        write(&d.join("data/rgb.png"), b"x").unwrap();
        let policy = OutputPolicy::out(true).input("--rgb", &d.join("data/./rgb.png"));
        let e = write_folder(&d.join("data"), &policy, write_two).unwrap_err();
        assert!(matches!(e, FileError::InputUnderOutput { .. }), "{e}");
        let e = write_folder(&d.join("data/sub/.."), &policy, write_two).unwrap_err();
        assert!(matches!(e, FileError::InputUnderOutput { .. }), "{e}");
        write_folder(&d.join("data/out"), &policy, write_two).unwrap();
        let e = write_new(&d.join("data/rgb.png"), b"y", &policy).unwrap_err();
        assert!(matches!(e, FileError::InputUnderOutput { .. }), "{e}");
        let e = write_new(&d.join("data/out/a.txt"), b"y", &OutputPolicy::out(false));
        assert!(matches!(e, Err(FileError::Exists { .. })));
    }
}
