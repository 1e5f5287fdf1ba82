//! Entry points of the fuzz targets (`fuzz/`) and of the test that replays their corpora
//! (`tests/fuzz_corpus.rs`): bytes in, every reader run over them, nothing out. Each
//! returns normally for any input; a panic is a bug in a reader.

use crate::{calfile, list_tools, Format, ReadOptions, Recording};
use std::path::Path;

/// Records read from one opened recording at most (fuzz inputs are small; this only
/// bounds a reader that would yield records forever).
const MAX_RECORDS: usize = 100_000;

thread_local! {
    static DIR: tempfile::TempDir = tempfile::tempdir().expect("a temporary directory");
}

/// Runs `f` on a path in this thread's scratch directory.
fn in_scratch<T>(f: impl FnOnce(&Path) -> T) -> T {
    DIR.with(|d| f(d.path()))
}

/// Opens `path` as `format` (detected when `None`), reads every record, in one pass and
/// in three parts, and lists its tools. Where opening asks for a choice, it is made and
/// the file read again: a file of several tools with the first as the tool (alone, and
/// with the second as the reference), a MAT-file of several variables with the first,
/// and a file whose columns need naming with `x,y,z,qw,qx,qy,qz` (`time` first for 8).
fn drain(path: &str, format: Option<Format>) {
    use crate::ReadError as E;
    let opts = ReadOptions {
        format,
        ..ReadOptions::default()
    };
    let _ = list_tools(path, &opts);
    let columns = |numbers: usize| {
        let names = if numbers == 8 {
            "time,x,y,z,qw,qx,qy,qz"
        } else {
            "x,y,z,qw,qx,qy,qz"
        };
        Some(names.split(',').map(str::to_string).collect())
    };
    let retries = match Recording::open(path, &opts) {
        Ok(rec) => {
            read_all(&rec);
            return;
        }
        Err(E::SeveralTools { tools, .. }) => {
            let mut names = tools.into_iter().map(|t| t.name);
            let tool = names.next();
            let second = names.next();
            [None, second]
                .into_iter()
                .map(|reference| ReadOptions {
                    tool: tool.clone(),
                    reference,
                    invert: true,
                    ..opts.clone()
                })
                .collect()
        }
        Err(E::SeveralVariables { variables, .. }) => variables
            .first()
            .map(|v| ReadOptions {
                variable: v.split(" (").next().map(str::to_string),
                ..opts.clone()
            })
            .into_iter()
            .collect(),
        Err(E::NeedColumnNames { numbers, .. }) => vec![ReadOptions {
            columns: columns(numbers),
            ..opts.clone()
        }],
        Err(E::ColumnOrderNeeded { .. }) => vec![ReadOptions {
            columns: columns(7),
            ..opts.clone()
        }],
        Err(_) => Vec::new(),
    };
    for opts in retries {
        if let Ok(rec) = Recording::open(path, &opts) {
            read_all(&rec);
        }
    }
}

fn read_all(rec: &Recording) {
    if let Ok(records) = rec.records() {
        for r in records.take(MAX_RECORDS).flatten() {
            let _ = r.relative();
        }
    }
    if let Ok(parts) = rec.chunks(3) {
        for part in parts {
            for r in part.take(MAX_RECORDS) {
                let _ = r;
            }
        }
    }
}

/// Writes `data` to a file named `name` (its extension matters to detection) and reads
/// it as `format`, or as detected when `None`.
pub fn read_file(data: &[u8], name: &str, format: Option<Format>) {
    in_scratch(|dir| {
        let path = dir.join(name);
        if std::fs::write(&path, data).is_ok() {
            drain(&path.to_string_lossy(), format);
        }
        let _ = std::fs::remove_file(&path);
    })
}

/// The separator between the files of a matrix directory in one fuzz input.
pub const FILE_SEPARATOR: &[u8] = b"\n----\n";

/// Splits `data` at [`FILE_SEPARATOR`] into at most 8 files `000.txt`, `001.txt`, ...
/// of a directory and reads it as a directory of 4x4 matrices.
pub fn read_matrix_dir(data: &[u8]) {
    in_scratch(|dir| {
        let sub = dir.join("matrices");
        let _ = std::fs::remove_dir_all(&sub);
        if std::fs::create_dir(&sub).is_err() {
            return;
        }
        for (i, file) in split_files(data).into_iter().enumerate() {
            if std::fs::write(sub.join(format!("{i:03}.txt")), file).is_err() {
                return;
            }
        }
        drain(&sub.to_string_lossy(), Some(Format::MATRIX_DIR));
        let _ = std::fs::remove_dir_all(&sub);
    })
}

/// The files of a matrix-directory fuzz input: `data` split at [`FILE_SEPARATOR`] into
/// at most 8, the last holding the rest (separators included).
fn split_files(data: &[u8]) -> Vec<&[u8]> {
    let mut files = Vec::new();
    let mut rest = data;
    for i in 0..8 {
        match find(rest, FILE_SEPARATOR) {
            Some(at) if i < 7 => {
                files.push(&rest[..at]);
                rest = &rest[at + FILE_SEPARATOR.len()..];
            }
            _ => {
                files.push(rest);
                break;
            }
        }
    }
    files
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

/// Writes `data` to `cal.EXT` and reads it back as a stored calibration (`extension`:
/// `json`, `xml`, `txt` or `tfm`).
pub fn read_calibration(data: &[u8], extension: &str) {
    in_scratch(|dir| {
        let path = dir.join(format!("cal.{extension}"));
        if std::fs::write(&path, data).is_ok() {
            let _ = calfile::read_calibration(&path.to_string_lossy());
        }
        let _ = std::fs::remove_file(&path);
    })
}

/// A target's entry point: one input, read to its end.
pub type Entry = fn(&[u8]);

/// The fuzz targets of the readers: each target's name, and how it reads one input.
pub const TARGETS: &[(&str, Entry)] = &[
    ("table", |d| read_file(d, "rec.csv", Some(Format::TABLE))),
    ("detect", |d| read_file(d, "rec.txt", None)),
    ("plus_mha", |d| {
        read_file(d, "rec.igs.mha", Some(Format::PLUS))
    }),
    ("plus_nrrd", |d| {
        read_file(d, "rec.igs.nrrd", Some(Format::PLUS))
    }),
    ("ndi", |d| read_file(d, "rec.csv", Some(Format::NDI))),
    ("motive", |d| read_file(d, "rec.csv", Some(Format::MOTIVE))),
    ("ros", |d| read_file(d, "rec.csv", Some(Format::ROS))),
    ("jsonl", |d| read_file(d, "rec.jsonl", Some(Format::JSONL))),
    ("mat", |d| read_file(d, "rec.mat", Some(Format::MAT))),
    ("matrix_dir", read_matrix_dir),
    ("calfile_json", |d| read_calibration(d, "json")),
    ("calfile_xml", |d| read_calibration(d, "xml")),
    ("calfile_txt", |d| read_calibration(d, "txt")),
    ("calfile_tfm", |d| read_calibration(d, "tfm")),
];

/// The entry point of the fuzz target named `name` (one of [`TARGETS`]).
pub fn target(name: &str) -> Option<Entry> {
    TARGETS.iter().find(|(n, _)| *n == name).map(|(_, f)| *f)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fuzz target (`fuzz/fuzz_targets/NAME.rs` calls `target("NAME")`) is found by
    /// its name; a name that is no target finds none, rather than another target.
    #[test]
    fn targets_are_found_by_their_names_only() {
        for name in ["table", "plus_nrrd", "mat", "calfile_tfm"] {
            assert!(target(name).is_some(), "{name}");
        }
        assert!(target("no_such_target").is_none());
        assert!(target("").is_none());
    }

    /// A matrix-directory input is split at each separator, into eight files at most: a
    /// ninth part stays in the eighth file, separator and all; no separator, one file.
    #[test]
    fn matrix_dir_inputs_split_into_at_most_eight_files() {
        assert_eq!(split_files(b"1 0\n----\n2 0\n"), [&b"1 0"[..], b"2 0\n"]);
        assert_eq!(split_files(b"no separator"), [&b"no separator"[..]]);
        let nine = b"a\n----\nb\n----\nc\n----\nd\n----\ne\n----\nf\n----\ng\n----\nh\n----\ni";
        assert_eq!(
            split_files(nine),
            [&b"a"[..], b"b", b"c", b"d", b"e", b"f", b"g", b"h\n----\ni"]
        );
    }
}
