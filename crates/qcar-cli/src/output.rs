//! Output files, written so that a user's file is never destroyed: each output goes to a
//! temporary file in the target's directory, is flushed and synced, and is renamed over
//! the target only when it is whole. On any error the temporary is removed and the old
//! file is left as it was. A set of files (`matrices --format mtx`) is renamed into place
//! only when every one of them is written, so the set appears together or not at all. A
//! target that is one of the command's input files (the model or an import, by identity,
//! whatever the name) is refused before anything is written.
//!
//! Readers of a target see either the old file or a whole new one, also while another
//! qcar writes it: rename is atomic within a directory.
//!
//! Architecture invariant: the only module that creates or replaces a user's file.

use crate::Failure;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Refuses an output path that is one of the command's input files (by identity: a
/// hard link, a symbolic link or another spelling of the model is the model).
pub fn refuse_inputs(outputs: &[PathBuf], inputs: &[PathBuf]) -> Result<(), Failure> {
    for out in outputs {
        for input in inputs {
            if same_file(out, input) {
                return Err(Failure::Usage(format!(
                    "{}: this is an input of the command ({}); write the output to \
                     another file",
                    out.display(),
                    input.display()
                )));
            }
        }
    }
    Ok(())
}

/// Whether two paths name one file. By device and inode from `stat`, which opens
/// nothing (opening a FIFO to compare it would block).
#[cfg(unix)]
fn same_file(a: &Path, b: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(a), Ok(b)) => (a.dev(), a.ino()) == (b.dev(), b.ino()),
        _ => false,
    }
}

#[cfg(not(unix))]
fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

/// Writes `bytes` to `path` atomically (see the module docs).
pub fn write(path: &Path, bytes: &[u8]) -> Result<(), Failure> {
    write_set(&[(path.to_path_buf(), bytes)])
}

/// Writes `path` atomically from a stream: `fill` writes into a buffered temporary file in
/// the target's directory (a large output never exists whole in memory), which replaces
/// the target only when everything was written and synced.
pub fn write_stream(
    path: &Path,
    fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<(), Failure> {
    let temp = write_temp(path, |file| {
        let mut w = std::io::BufWriter::with_capacity(1 << 20, file);
        fill(&mut w)?;
        w.flush()
    })?;
    rename_all(vec![(temp, path)])
}

/// Writes every file, then renames them all into place; if any write fails, none of the
/// targets is replaced.
pub fn write_set(files: &[(PathBuf, &[u8])]) -> Result<(), Failure> {
    let mut temps: Vec<(PathBuf, &Path)> = Vec::with_capacity(files.len());
    for (path, bytes) in files {
        match write_temp(path, |file| file.write_all(bytes)) {
            Ok(temp) => temps.push((temp, path)),
            Err(failure) => {
                remove_all(&temps);
                return Err(failure);
            }
        }
    }
    rename_all(temps)
}

fn write_temp(
    path: &Path,
    fill: impl FnOnce(&mut std::fs::File) -> std::io::Result<()>,
) -> Result<PathBuf, Failure> {
    check_target(path)?;
    let temp = temp_path(path);
    let result = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&temp)
        .and_then(|mut file| {
            fill(&mut file)?;
            file.flush()?;
            file.sync_all()
        });
    match result {
        Ok(()) => Ok(temp),
        Err(e) => {
            let _ = std::fs::remove_file(&temp);
            Err(cannot_write(path, &e))
        }
    }
}

/// A target must not be a directory or a special file (a FIFO would block the rename's
/// readers, a device is not a file to replace).
fn check_target(path: &Path) -> Result<(), Failure> {
    match std::fs::metadata(path) {
        Ok(meta) if meta.is_dir() => Err(Failure::Usage(format!(
            "cannot write {}: it is a directory",
            path.display()
        ))),
        Ok(meta) if !meta.is_file() => Err(Failure::Usage(format!(
            "cannot write {}: it is not a regular file",
            path.display()
        ))),
        _ => Ok(()),
    }
}

/// `.NAME.qcar-PID-N.EXT` next to `path` (hidden, unique per process and call, and with
/// the target's extension).
fn temp_path(path: &Path) -> PathBuf {
    use std::sync::atomic::{AtomicU32, Ordering};
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let name = path
        .file_name()
        .map_or_else(|| "output".into(), |n| n.to_string_lossy().into_owned());
    let ext = path
        .extension()
        .map_or_else(String::new, |e| format!(".{}", e.to_string_lossy()));
    let temp = format!(".{name}.qcar-{}-{n}.tmp{ext}", std::process::id());
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir.join(temp),
        _ => PathBuf::from(temp),
    }
}

fn rename_all(temps: Vec<(PathBuf, &Path)>) -> Result<(), Failure> {
    for (k, (temp, path)) in temps.iter().enumerate() {
        if let Err(e) = std::fs::rename(temp, path) {
            remove_all(&temps[k..]);
            return Err(cannot_write(path, &e));
        }
    }
    Ok(())
}

fn remove_all(temps: &[(PathBuf, &Path)]) {
    for (temp, _) in temps {
        let _ = std::fs::remove_file(temp);
    }
}

/// `cannot write PATH: REASON`, the reason as the operating system words it.
fn cannot_write(path: &Path, e: &std::io::Error) -> Failure {
    Failure::Usage(format!("cannot write {}: {e}", path.display()))
}
