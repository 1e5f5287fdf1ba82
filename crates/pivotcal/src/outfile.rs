//! Output files written whole or not at all. Every file the command writes (`--out`,
//! `--residuals`, `--report`, `--truth`, a recording) goes first to a temporary file in
//! the same directory, which is renamed over the destination only when the run has
//! succeeded ([`OutFile::commit`]). A run that fails or is refused leaves an existing
//! file as it was, and never leaves half a file under the name asked for.
//!
//! A destination that exists and is not a regular file (`/dev/stdout`, a named pipe)
//! cannot be replaced by a rename: it is written directly. A symbolic link to a file
//! keeps pointing at it: the file it names is replaced.

use crate::error::{write_error, CliResult};
use std::fs::File;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// An output file being written: a temporary file in the destination's directory (or
/// the destination itself when it cannot be replaced by a rename). Dropped without
/// [`OutFile::commit`], the temporary file is removed.
pub struct OutFile {
    path: String,
    inner: Inner,
}

enum Inner {
    Staged {
        temp: tempfile::NamedTempFile,
        destination: PathBuf,
    },
    Direct(File),
    Done,
}

impl OutFile {
    /// Starts writing the file `path` will be.
    pub fn create(path: &str) -> CliResult<OutFile> {
        let err = |e| write_error(path, e);
        let p = Path::new(path);
        // Follows a symbolic link: what matters is what it points at.
        let existing = std::fs::metadata(p).ok();
        if existing.as_ref().is_some_and(|m| !m.is_file()) {
            let file = File::create(p).map_err(err)?;
            return Ok(OutFile {
                path: path.to_string(),
                inner: Inner::Direct(file),
            });
        }
        let destination = match std::fs::symlink_metadata(p) {
            Ok(m) if m.file_type().is_symlink() => std::fs::canonicalize(p).map_err(err)?,
            _ => p.to_path_buf(),
        };
        let dir = match destination.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let name = destination
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let prefix = format!(".{name}.");
        let mut builder = tempfile::Builder::new();
        builder.prefix(&prefix).suffix(".tmp");
        // The mode a new file gets (0666 less the umask), or the replaced file's.
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = existing.map_or(0o666, |m| m.permissions().mode() & 0o7777);
            builder.permissions(std::fs::Permissions::from_mode(mode));
        }
        let temp = builder.tempfile_in(&dir).map_err(err)?;
        Ok(OutFile {
            path: path.to_string(),
            inner: Inner::Staged { temp, destination },
        })
    }

    /// The path as the user gave it.
    pub fn path(&self) -> &str {
        &self.path
    }

    /// The open file written to.
    pub fn file(&mut self) -> &mut File {
        match &mut self.inner {
            Inner::Staged { temp, .. } => temp.as_file_mut(),
            Inner::Direct(f) => f,
            Inner::Done => unreachable!("an output file is not written after commit"),
        }
    }

    /// Puts the file in place (renaming the temporary file over the destination) and
    /// returns it, still open for writing at its end.
    pub fn commit(mut self) -> CliResult<File> {
        match std::mem::replace(&mut self.inner, Inner::Done) {
            Inner::Staged { temp, destination } => {
                // On disk before it takes the name, so that a crash leaves the old file
                // or the new one.
                temp.as_file()
                    .sync_all()
                    .map_err(|e| write_error(&self.path, e))?;
                temp.persist(&destination)
                    .map_err(|e| write_error(&self.path, e.error))
            }
            Inner::Direct(f) => Ok(f),
            Inner::Done => unreachable!("committed once"),
        }
    }
}

impl Write for OutFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.file().write(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.file().flush()
    }
}

/// Writes `bytes` as the whole file `path`, replacing it only once all are written.
pub fn write_whole(path: &str, bytes: &[u8]) -> CliResult<()> {
    let mut f = OutFile::create(path)?;
    f.write_all(bytes).map_err(|e| write_error(path, e))?;
    f.commit().map(drop)
}

/// Writes a report page drawn by `pivotcal_report` to `path`, whole or not at all; a
/// page that could not be drawn is an input error naming the file.
pub fn write_page(path: &str, page: Result<String, pivotcal_report::Error>) -> CliResult<()> {
    let html = page.map_err(|e| {
        crate::error::CliError::input(format!("{path}: cannot draw the report: {e}"))
    })?;
    write_whole(path, html.as_bytes())
}
