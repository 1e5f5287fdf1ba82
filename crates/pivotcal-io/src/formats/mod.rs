//! The format registry: the one place that names every reader (each in its own file of
//! this directory), with its `mod` line, its constant and its line in [`READERS`].
//! Detection, parsing a format's name and every list of formats (the CLI's `--format`,
//! Python's `FORMATS`, messages) read the list. How to add a format is in
//! [`crate::reader`].

use crate::format::Format;
use crate::reader::{Confidence, PoseFormat, Probe, Source};
use crate::ReadError;
use std::fs::File;
use std::io::{self, Read};
use std::path::Path;
use std::str::FromStr;

mod jsonl;
mod mat;
mod matrix_dir;
mod motive;
mod ndi;
mod plus;
mod ros;
mod table;

/// The registry: one constant per format, and their list.
impl Format {
    /// Delimited text table with a header (or headerless 12/16-number matrix rows).
    pub const TABLE: Format = Format(&table::Table);

    /// A directory of text files, one 4x4 matrix each (scikit-surgery, NifTK).
    pub const MATRIX_DIR: Format = Format(&matrix_dir::MatrixDir);

    /// PLUS / IGSIO sequence metafile (`.mha`, `.igs.mha`, `.seq.mha`, `.mhd`, `.igs.nrrd`).
    pub const PLUS: Format = Format(&plus::Plus);

    /// NDI Combined API / NDI Track CSV export.
    pub const NDI: Format = Format(&ndi::Ndi);

    /// OptiTrack Motive CSV export.
    pub const MOTIVE: Format = Format(&motive::Motive);

    /// ROS `rostopic echo -p` CSV of `PoseStamped` or `TransformStamped`.
    pub const ROS: Format = Format(&ros::Ros);

    /// JSON Lines, one pose object per line.
    pub const JSONL: Format = Format(&jsonl::Jsonl);

    /// MATLAB MAT-file (level 5: v5, v6, v7), a variable of poses.
    pub const MAT: Format = Format(&mat::Mat);

    /// Every format, in the order `--help` lists them; detection asks them in this order
    /// too, so that where two recognise a file as surely, the first wins.
    pub const ALL: &'static [Format] = &ALL;
}

/// Every reader with its handle, in the order `--help` lists the formats. Detection asks
/// them in this order too, so that where two recognise a file as surely, the first wins.
const READERS: [(Format, &dyn PoseFormat); 8] = [
    (Format::TABLE, &table::Table),
    (Format::MATRIX_DIR, &matrix_dir::MatrixDir),
    (Format::PLUS, &plus::Plus),
    (Format::NDI, &ndi::Ndi),
    (Format::MOTIVE, &motive::Motive),
    (Format::ROS, &ros::Ros),
    (Format::JSONL, &jsonl::Jsonl),
    (Format::MAT, &mat::Mat),
];

/// The handles of [`READERS`], in their order.
const ALL: [Format; READERS.len()] = {
    let mut all = [Format::TABLE; READERS.len()];
    let mut i = 0;
    while i < READERS.len() {
        all[i] = READERS[i].0;
        i += 1;
    }
    all
};

/// The reader of a format.
pub(crate) fn reader(format: Format) -> &'static dyn PoseFormat {
    READERS
        .into_iter()
        .find_map(|(f, r)| (f == format).then_some(r))
        .expect("every format is a registered reader's")
}

/// The formats, in the registry's order, for which `what` holds.
pub(crate) fn reading(what: impl Fn(Format) -> bool) -> Vec<Format> {
    Format::ALL.iter().copied().filter(|&f| what(f)).collect()
}

/// A name that is no format's name or alias.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown format \"{given}\"; expected one of: {}", Format::ALL.iter().map(|f| f.name()).collect::<Vec<_>>().join(", "))]
#[non_exhaustive]
pub struct UnknownFormat {
    /// The name given, trimmed and lower-cased.
    pub given: String,
}

impl FromStr for Format {
    type Err = UnknownFormat;

    /// A format by its name or an alias, in any case.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let s = s.trim().to_ascii_lowercase();
        Format::ALL
            .iter()
            .copied()
            .find(|f| f.name() == s || f.aliases().contains(&s.as_str()))
            .ok_or(UnknownFormat { given: s })
    }
}

/// Bytes looked at: enough for the first line of every supported format.
const SNIFF: usize = 16 * 1024;

/// The format of `src` (a directory when `is_dir`), recognised by the registered
/// formats from its name as the caller gave it and its first line.
pub(crate) fn detect(src: Source<'_>, is_dir: bool) -> Result<Format, ReadError> {
    let head = if is_dir {
        Vec::new()
    } else {
        sniff(src.path).map_err(|e| ReadError::read(src.file, None, &e))?
    };
    let probe = Probe {
        name: src.file.to_ascii_lowercase(),
        is_dir,
        first_line: first_line(&head),
    };
    recognise(&probe).ok_or_else(|| ReadError::header(src.file, None, "no format recognises it"))
}

/// The surest of the formats that recognise the probe; the first listed among equals.
fn recognise(probe: &Probe<'_>) -> Option<Format> {
    let mut best: Option<(Confidence, Format)> = None;
    for (f, r) in READERS {
        if f.reads_directory() != probe.is_dir {
            continue;
        }
        if let Some(c) = r.detect(probe) {
            if best.is_none_or(|(b, _)| c > b) {
                best = Some((c, f));
            }
        }
    }
    best.map(|(_, f)| f)
}

/// The first bytes of a file.
fn sniff(path: &Path) -> io::Result<Vec<u8>> {
    let mut head = vec![0u8; SNIFF];
    let mut file = File::open(path)?;
    let mut got = 0;
    while got < SNIFF {
        let n = file.read(&mut head[got..])?;
        if n == 0 {
            break;
        }
        got += n;
    }
    head.truncate(got);
    Ok(head)
}

/// The first line of `head` that is not blank, trimmed, without a byte-order mark.
fn first_line(head: &[u8]) -> &[u8] {
    let head = head.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(head);
    head.split(|&b| b == b'\n')
        .map(|line| crate::lines::trim(line.strip_suffix(b"\r").unwrap_or(line)))
        .find(|t| !t.is_empty())
        .unwrap_or(&[])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn from_content(head: &[u8]) -> Format {
        let probe = Probe {
            name: "-".into(),
            is_dir: false,
            first_line: first_line(head),
        };
        recognise(&probe).unwrap()
    }

    fn from_name(name: &str) -> Format {
        let probe = Probe {
            name: name.into(),
            is_dir: false,
            first_line: b"1 2 3",
        };
        recognise(&probe).unwrap()
    }

    #[test]
    fn first_lines_of_each_format() {
        assert_eq!(
            from_content(b"ObjectType = Image\nNDims = 3\n"),
            Format::PLUS
        );
        assert_eq!(
            from_content(b"NRRD0004\n# Complete NRRD file format specification at:\n"),
            Format::PLUS
        );
        assert_eq!(
            from_content(b"#Tools,ToolInfo,Frame#,PortHandle,Face#,TransformStatus,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error\n"),
            Format::NDI
        );
        assert_eq!(
            from_content(b"\xEF\xBB\xBFFormat Version,1.23,Take Name,t1\n"),
            Format::MOTIVE
        );
        assert_eq!(
            from_content(b"%time,field.header.seq,field.header.stamp,field.header.frame_id,field.pose.position.x\n"),
            Format::ROS
        );
        assert_eq!(
            from_content(b"\n{\"t\": [1,2,3], \"q\": [1,0,0,0]}\n"),
            Format::JSONL
        );
        assert_eq!(from_content(b"time,x,y,z,qw,qx,qy,qz\n"), Format::TABLE);
        assert_eq!(from_content(b"# x y z\n1 2 3\n"), Format::TABLE);
        assert_eq!(
            from_content(b"MATLAB 5.0 MAT-file, Platform: posix, Created on: Mon Jan  1 00:00:00 2024\x00\x00"),
            Format::MAT
        );
        assert_eq!(from_name("poses.mat"), Format::MAT);
        assert_eq!(from_name("rec.igs.nrrd"), Format::PLUS);
        assert_eq!(from_name("poses.ndjson"), Format::JSONL);
        assert_eq!(from_name("-"), Format::TABLE);
        let dir = Probe {
            name: "poses/".into(),
            is_dir: true,
            first_line: b"",
        };
        assert_eq!(recognise(&dir), Some(Format::MATRIX_DIR));
    }

    #[test]
    fn names_and_aliases_parse_in_any_case() {
        for &f in Format::ALL {
            assert_eq!(f.to_string().parse::<Format>().unwrap(), f);
            for a in f.aliases() {
                assert_eq!(a.to_ascii_uppercase().parse::<Format>().unwrap(), f);
            }
        }
        assert_eq!("PLUS".parse::<Format>().unwrap(), Format::PLUS);
        let e = "xls".parse::<Format>().unwrap_err();
        assert_eq!(e.given, "xls");
        let shown = e.to_string();
        assert!(
            shown.contains("matrix-dir") && shown.contains("jsonl"),
            "{shown}"
        );
    }

    /// Every format's name is one lower-case word (letters, digits, `-`), as `--format`
    /// takes it; the list of names in the error is the registry's, in its order. The
    /// documentation's table of formats is checked against the registry by the
    /// `registries` test of the `pivotcal` crate.
    #[test]
    fn names_are_command_line_words() {
        for &f in Format::ALL {
            let name = f.name();
            assert!(
                !name.is_empty()
                    && name
                        .bytes()
                        .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-'),
                "{name:?}"
            );
            assert!(!f.description().is_empty(), "{name} has no description");
        }
        let listed: Vec<&str> = Format::ALL.iter().map(|f| f.name()).collect();
        assert_eq!(
            "xls".parse::<Format>().unwrap_err().to_string(),
            format!(
                "unknown format \"xls\"; expected one of: {}",
                listed.join(", ")
            )
        );
        assert_eq!("table".parse::<Format>().unwrap(), Format::TABLE);
    }

    /// Two formats are equal only when they are the same entry of the registry, so that
    /// comparing a detected format with the one expected (as the tests above do) tells
    /// the formats apart.
    #[test]
    fn a_format_equals_itself_and_no_other() {
        for (i, a) in Format::ALL.iter().enumerate() {
            for (j, b) in Format::ALL.iter().enumerate() {
                assert_eq!(a == b, i == j, "{a} == {b}");
            }
        }
    }

    /// The other names `--format` accepts, each selecting its format: the extensions and
    /// vendor words users type for them (`csv`, `mha`, `ndjson`, `optitrack`, ...).
    #[test]
    fn each_alias_selects_its_format() {
        for &f in Format::ALL {
            for a in f.aliases() {
                assert_eq!(a.parse::<Format>().unwrap(), f, "{a}");
            }
        }
        for (alias, format) in [
            ("csv", Format::TABLE),
            ("tsv", Format::TABLE),
            ("mha", Format::PLUS),
            ("nrrd", Format::PLUS),
            ("optitrack", Format::MOTIVE),
            ("rostopic", Format::ROS),
            ("ndjson", Format::JSONL),
            ("matlab", Format::MAT),
        ] {
            assert_eq!(alias.parse::<Format>().unwrap(), format, "{alias}");
        }
    }

    /// Each handle of the registry is its own reader's: the names agree pair by pair.
    #[test]
    fn each_handle_is_its_readers() {
        for (f, r) in READERS {
            assert_eq!(f.name(), r.name());
            assert_eq!(f.reads_directory(), r.reads_directory(), "{f}");
        }
    }

    /// Names and aliases are unique across the registry.
    #[test]
    fn no_name_is_taken_twice() {
        let mut all: Vec<&str> = Format::ALL
            .iter()
            .flat_map(|f| std::iter::once(f.name()).chain(f.aliases().iter().copied()))
            .collect();
        let n = all.len();
        all.sort_unstable();
        all.dedup();
        assert_eq!(all.len(), n);
    }
}
