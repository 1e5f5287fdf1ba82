//! Format detection from the file name and the first bytes.
//!
//! Content wins over extension where both speak (a `.csv` can be NDI, Motive, ROS or a
//! plain table); the extension decides only for the PLUS metafile family and JSON Lines,
//! whose content is also recognised.

use crate::Format;
use std::fs::File;
use std::io::{self, Read};
use std::path::Path;

/// Bytes looked at: enough for the first line of every supported format.
const SNIFF: usize = 16 * 1024;

/// The format of a file. `name` is the path as given (for the extension; `-` has none).
pub(crate) fn detect(path: &Path, name: &str) -> io::Result<Format> {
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
    Ok(from_content(&head).unwrap_or_else(|| from_extension(name).unwrap_or(Format::Table)))
}

fn from_extension(name: &str) -> Option<Format> {
    let lower = name.to_ascii_lowercase();
    if [".mha", ".mhd", ".nrrd", ".igs.mha", ".seq.mha", ".igs.nrrd"]
        .iter()
        .any(|e| lower.ends_with(e))
    {
        Some(Format::PlusMetafile)
    } else if lower.ends_with(".jsonl") || lower.ends_with(".ndjson") {
        Some(Format::JsonLines)
    } else {
        None
    }
}

/// Recognises a format from the start of the file, if it is distinctive.
pub(crate) fn from_content(head: &[u8]) -> Option<Format> {
    let head = head.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(head);
    // First non-blank line.
    let mut first: &[u8] = &[];
    for line in head.split(|&b| b == b'\n') {
        let t = crate::lines::trim(line.strip_suffix(b"\r").unwrap_or(line));
        if !t.is_empty() {
            first = t;
            break;
        }
    }
    let starts = |p: &[u8]| first.len() >= p.len() && first[..p.len()].eq_ignore_ascii_case(p);
    let contains = |p: &[u8]| memchr::memmem::find(first, p).is_some();
    if starts(b"ObjectType")
        || starts(b"NDims")
        || starts(b"NRRD")
        || (starts(b"Seq_Frame") && contains(b"="))
    {
        return Some(Format::PlusMetafile);
    }
    if starts(b"#Tools")
        || (starts(b"Tools,") && contains(b"Q0"))
        || (contains(b"ToolInfo") && contains(b"PortHandle"))
    {
        return Some(Format::NdiCsv);
    }
    if starts(b"Format Version") {
        return Some(Format::MotiveCsv);
    }
    if starts(b"%time") || contains(b"field.header.") {
        return Some(Format::RosCsv);
    }
    if first.first() == Some(&b'{') {
        return Some(Format::JsonLines);
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_lines_of_each_format() {
        assert_eq!(
            from_content(b"ObjectType = Image\nNDims = 3\n"),
            Some(Format::PlusMetafile)
        );
        assert_eq!(
            from_content(b"NRRD0004\n# Complete NRRD file format specification at:\n"),
            Some(Format::PlusMetafile)
        );
        assert_eq!(
            from_content(b"#Tools,ToolInfo,Frame#,PortHandle,Face#,TransformStatus,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error\n"),
            Some(Format::NdiCsv)
        );
        assert_eq!(
            from_content(b"\xEF\xBB\xBFFormat Version,1.23,Take Name,t1\n"),
            Some(Format::MotiveCsv)
        );
        assert_eq!(
            from_content(b"%time,field.header.seq,field.header.stamp,field.header.frame_id,field.pose.position.x\n"),
            Some(Format::RosCsv)
        );
        assert_eq!(
            from_content(b"\n{\"t\": [1,2,3], \"q\": [1,0,0,0]}\n"),
            Some(Format::JsonLines)
        );
        assert_eq!(from_content(b"time,x,y,z,qw,qx,qy,qz\n"), None);
        assert_eq!(from_content(b"# x y z\n1 2 3\n"), None);
        assert_eq!(from_extension("rec.igs.nrrd"), Some(Format::PlusMetafile));
        assert_eq!(from_extension("-"), None);
    }
}
