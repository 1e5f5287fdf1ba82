//! Block-buffered line reading over a byte range of a file, and the generic
//! "one record per line" iterator that the line-based formats share.
//!
//! Why by hand: the table reader's hot path must parse ~1M lines in a few tens of
//! milliseconds, so lines are found with `memchr` in a reused 256 KiB buffer and handed
//! out as borrowed slices (no per-line allocation). A byte range (`start..end`) lets
//! [`crate::Recording::chunks`] give each thread its own part of the file.

use crate::error::Problem;
use crate::reader::{Plan, Source};
use crate::{PoseRecord, ReadError, RecordIter};
use pivotcal_core::SkipReason;
use pivotcal_core::{Pose, Reference, Tool, Tracker};
use std::collections::HashMap;
use std::fs::File;
use std::io::{self, Read, Seek, SeekFrom};
use std::path::Path;
use std::sync::Mutex;

/// Size of the read buffer: large enough that the syscall cost disappears, small
/// enough to stay in L2 cache.
pub(crate) const BLOCK: usize = 256 * 1024;

/// Longest line accepted (a pose row or a header field takes well under a kB). A
/// longer one is almost certainly binary data, and refusing it keeps
/// memory bounded whatever the input: a file of one endless line is read no further
/// than this, in a buffer that grows to this size.
pub(crate) const MAX_LINE: usize = 16 * 1024 * 1024;

/// Reads lines from `start..end` of a file. Line terminators (`\n`, `\r\n`) are
/// stripped.
pub(crate) struct LineReader {
    file: File,
    buf: Vec<u8>,
    /// Start of unread data in `buf`.
    head: usize,
    /// End of valid data in `buf`.
    tail: usize,
    /// File offset of `buf[0]`.
    base: u64,
    /// Bytes of the range not yet read into `buf`.
    remaining: u64,
    /// 1-based number of the line most recently returned (0 before the first).
    line_no: usize,
    /// The line most recently returned ended the file without an end of line.
    unterminated: bool,
}

impl LineReader {
    /// A reader of `path[start..end]` whose first line has number `first_line`.
    pub(crate) fn open(
        path: &Path,
        start: u64,
        end: Option<u64>,
        first_line: usize,
    ) -> io::Result<Self> {
        let mut file = File::open(path)?;
        let len = file.metadata()?.len();
        let end = end.unwrap_or(len).min(len);
        file.seek(SeekFrom::Start(start))?;
        Ok(LineReader {
            file,
            buf: vec![0; BLOCK],
            head: 0,
            tail: 0,
            base: start,
            remaining: end.saturating_sub(start),
            line_no: first_line.saturating_sub(1),
            unterminated: false,
        })
    }

    /// The 1-based number of the line last returned by [`Self::next_line`].
    pub(crate) fn line_no(&self) -> usize {
        self.line_no
    }

    /// Whether the line last returned is the file's last and has no end of line (a
    /// recording cut mid-write ends so).
    pub(crate) fn last_line_unterminated(&self) -> bool {
        self.unterminated
    }

    /// File offset of the first byte not yet returned (the start of the next line).
    pub(crate) fn offset(&self) -> u64 {
        self.base + self.head as u64
    }

    /// The next line without its terminator, or `None` at the end of the range.
    pub(crate) fn next_line(&mut self) -> io::Result<Option<&[u8]>> {
        let mut searched = self.head;
        loop {
            if let Some(i) = memchr::memchr(b'\n', &self.buf[searched..self.tail]) {
                let start = self.head;
                let nl = searched + i;
                let at_file_start = self.base + start as u64 == 0;
                self.head = nl + 1;
                self.line_no += 1;
                return Ok(Some(clean_line(&self.buf[start..nl], at_file_start)));
            }
            searched = self.tail;
            if self.remaining == 0 {
                if self.head == self.tail {
                    return Ok(None);
                }
                let start = self.head;
                let at_file_start = self.base + start as u64 == 0;
                self.head = self.tail;
                self.line_no += 1;
                self.unterminated = true;
                return Ok(Some(clean_line(&self.buf[start..self.tail], at_file_start)));
            }
            // Make room: move the partial line to the front, grow if it fills the buffer.
            if self.head > 0 {
                self.buf.copy_within(self.head..self.tail, 0);
                self.base += self.head as u64;
                self.tail -= self.head;
                searched -= self.head;
                self.head = 0;
            }
            if self.tail == self.buf.len() {
                if self.buf.len() >= MAX_LINE {
                    return Err(io::Error::new(
                        io::ErrorKind::InvalidData,
                        format!(
                            "line {} is longer than {} MiB; is this a binary file?",
                            self.line_no + 1,
                            MAX_LINE >> 20
                        ),
                    ));
                }
                let new_len = (self.buf.len() * 2).min(MAX_LINE);
                self.buf.resize(new_len, 0);
            }
            let want = ((self.buf.len() - self.tail) as u64).min(self.remaining) as usize;
            let n = read_some(&mut self.file, &mut self.buf[self.tail..self.tail + want])?;
            if n == 0 {
                // The file shrank under us: treat what we have as the end.
                self.remaining = 0;
            } else {
                self.tail += n;
                self.remaining -= n as u64;
            }
        }
    }
}

/// A [`LineReader`] over a whole file whose I/O errors are [`ReadError`]s naming the
/// file and line: what the formats read their headers with.
pub(crate) struct FileLines<'a> {
    reader: LineReader,
    file: &'a str,
}

impl<'a> FileLines<'a> {
    /// Lines of `path` from the start; `file` is its name for messages.
    pub(crate) fn open(path: &Path, file: &'a str) -> Result<Self, ReadError> {
        let reader =
            LineReader::open(path, 0, None, 1).map_err(|e| ReadError::read(file, None, &e))?;
        Ok(FileLines { reader, file })
    }

    /// See [`LineReader::next_line`].
    pub(crate) fn next_line(&mut self) -> Result<Option<&[u8]>, ReadError> {
        let (file, no) = (self.file, self.reader.line_no() + 1);
        self.reader
            .next_line()
            .map_err(|e| ReadError::read(file, Some(no), &e))
    }

    /// See [`LineReader::line_no`].
    pub(crate) fn line_no(&self) -> usize {
        self.reader.line_no()
    }

    /// See [`LineReader::offset`].
    pub(crate) fn offset(&self) -> u64 {
        self.reader.offset()
    }
}

fn read_some(file: &mut File, buf: &mut [u8]) -> io::Result<usize> {
    loop {
        match file.read(buf) {
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            other => return other,
        }
    }
}

/// What one line of a line-based format holds.
pub(crate) enum Row {
    /// Not a record: blank line, comment, repeated header.
    Ignore,
    /// A record (usable or skipped).
    Pose {
        time: Option<f64>,
        pose: Result<Pose<Tool, Tracker>, SkipReason>,
        reference: Option<Result<Pose<Reference, Tracker>, SkipReason>>,
    },
    /// Bad input (file and line are added).
    Error(Problem),
}

/// A line without its `\r` (CRLF files) and, for the file's very first line, without a
/// UTF-8 byte-order mark: every line-based format reads through here, so none of them
/// has to remember either.
#[inline]
fn clean_line(mut line: &[u8], at_file_start: bool) -> &[u8] {
    if at_file_start {
        line = line.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(line);
    }
    if let [rest @ .., b'\r'] = line {
        line = rest;
    }
    line
}

/// Turns one line into a [`Row`]. Implemented by each line-based format's layout.
pub(crate) trait RowParser: Send + 'static {
    fn parse(&mut self, line: &[u8]) -> Row;
}

/// One part of a line-based file: byte range and the number of its first line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Span {
    pub start: u64,
    pub end: Option<u64>,
    pub first_line: usize,
}

/// Iterator of records over one [`Span`], one line per record. Stops after the first
/// error (the rest of a file after a parse error is not trusted).
pub(crate) struct LineRecords<P: RowParser> {
    reader: Option<LineReader>,
    parser: P,
    file: String,
    index: usize,
    /// For a span whose first line was not counted: the file, the span's start, and an
    /// offset whose line number is known (the start of the data and its line).
    uncounted: Option<(std::path::PathBuf, u64, u64, usize)>,
}

impl<P: RowParser> LineRecords<P> {
    pub(crate) fn new(
        path: &Path,
        display: &str,
        span: Span,
        parser: P,
    ) -> Result<Self, ReadError> {
        let reader = LineReader::open(path, span.start, span.end, span.first_line)
            .map_err(|e| ReadError::read(display, None, &e))?;
        Ok(LineRecords {
            reader: Some(reader),
            parser,
            file: display.to_string(),
            index: 0,
            uncounted: None,
        })
    }

    /// Marks this reader's span as not counted (`first_line == 0`), with an `origin`
    /// offset whose line number is known, so errors can still name their absolute line.
    pub(crate) fn uncounted(mut self, path: &Path, span_start: u64, origin: (u64, usize)) -> Self {
        self.uncounted = Some((path.to_path_buf(), span_start, origin.0, origin.1));
        self
    }

    /// The absolute number of a line this reader numbered `local`: for an uncounted
    /// span, counts the newlines between the known origin and the span's start (only
    /// ever on the error path).
    fn absolute_line(&self, local: usize) -> usize {
        let Some((path, span_start, origin, origin_line)) = &self.uncounted else {
            return local;
        };
        match count_newlines(path, *origin, *span_start) {
            Ok(n) => origin_line + n + local - 1,
            Err(_) => local,
        }
    }
}

/// Newlines in `path[from..to]`.
fn count_newlines(path: &Path, from: u64, to: u64) -> io::Result<usize> {
    let mut file = File::open(path)?;
    file.seek(SeekFrom::Start(from))?;
    let mut block = vec![0u8; 1 << 20];
    let mut left = to.saturating_sub(from);
    let mut count = 0;
    while left > 0 {
        let want = (block.len() as u64).min(left) as usize;
        let got = read_some(&mut file, &mut block[..want])?;
        if got == 0 {
            break;
        }
        count += block[..got].iter().filter(|&&b| b == b'\n').count();
        left -= got as u64;
    }
    Ok(count)
}

impl<P: RowParser> Iterator for LineRecords<P> {
    type Item = Result<PoseRecord, ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        let reader = self.reader.as_mut()?;
        loop {
            let line = match reader.next_line() {
                Ok(Some(line)) => line,
                Ok(None) => {
                    self.reader = None;
                    return None;
                }
                Err(e) => {
                    let local = reader.line_no() + 1;
                    self.reader = None;
                    let line = self.absolute_line(local);
                    return Some(Err(ReadError::read(&self.file, Some(line), &e)));
                }
            };
            match self.parser.parse(line) {
                Row::Ignore => continue,
                Row::Pose {
                    time,
                    pose,
                    reference,
                } => {
                    let index = self.index;
                    self.index += 1;
                    return Some(Ok(PoseRecord {
                        index,
                        line: reader.line_no(),
                        time,
                        pose,
                        reference,
                    }));
                }
                Row::Error(problem) => {
                    let local = reader.line_no();
                    let cut = reader.last_line_unterminated();
                    self.reader = None;
                    let line = self.absolute_line(local);
                    if cut {
                        // The file's last line, without its end of line: the recorder
                        // stopped mid-write. Left out, and said so by the caller.
                        let index = self.index;
                        self.index += 1;
                        return Some(Ok(PoseRecord {
                            index,
                            line: local,
                            time: None,
                            pose: Err(SkipReason::CutShort { line }),
                            reference: None,
                        }));
                    }
                    return Some(Err(problem.at(&self.file, line)));
                }
            }
        }
    }
}

/// The plan of a format with one record per line: the data's span and the layout that
/// parses a line. Splits at line boundaries for [`Plan::chunks`]; each part gets its own
/// copy of the parser, whose `parse` is called directly (no dynamic dispatch per line).
pub(crate) struct LinePlan<P> {
    span: Span,
    parser: P,
    /// Split points already computed, by part count (two passes ask twice).
    spans: Mutex<HashMap<usize, Vec<Span>>>,
}

impl<P: RowParser + Clone + Sync> LinePlan<P> {
    /// The plan reading `span` with `parser`.
    pub(crate) fn boxed(span: Span, parser: P) -> Box<dyn Plan> {
        Box::new(LinePlan {
            span,
            parser,
            spans: Mutex::new(HashMap::new()),
        })
    }

    /// The records of one part; a part whose first line was not counted
    /// (`first_line == 0`) finds the line numbers of its errors from the data's start.
    fn part(&self, src: Source<'_>, span: Span) -> Result<RecordIter, ReadError> {
        let it = LineRecords::new(src.path, src.file, span, self.parser.clone())?;
        Ok(if span.first_line == 0 {
            let origin = (self.span.start, self.span.first_line);
            Box::new(it.uncounted(src.path, span.start, origin))
        } else {
            Box::new(it)
        })
    }
}

impl<P: RowParser + Clone + Sync> Plan for LinePlan<P> {
    fn records(&self, src: Source<'_>) -> Result<RecordIter, ReadError> {
        self.part(src, self.span)
    }

    fn chunks(&self, src: Source<'_>, n: usize) -> Result<Vec<RecordIter>, ReadError> {
        let spans = {
            let mut cache = self.spans.lock().unwrap_or_else(|p| p.into_inner());
            match cache.get(&n) {
                Some(s) => s.clone(),
                None => {
                    let s = split_spans(src.path, self.span.start, self.span.first_line, n)
                        .map_err(|e| ReadError::read(src.file, None, &e))?;
                    cache.insert(n, s.clone());
                    s
                }
            }
        };
        spans.into_iter().map(|s| self.part(src, s)).collect()
    }
}

/// Splits `start..` of a file into up to `n` spans at line boundaries. The first span
/// keeps `first_line`; the others have `first_line == 0`, "not counted".
pub(crate) fn split_spans(
    path: &Path,
    start: u64,
    first_line: usize,
    n: usize,
) -> io::Result<Vec<Span>> {
    let len = std::fs::metadata(path)?.len();
    let whole = vec![Span {
        start,
        end: None,
        first_line,
    }];
    // Below this size splitting costs more than it gains.
    const MIN_PART: u64 = 64 * 1024;
    if n <= 1 || len <= start || (len - start) < 2 * MIN_PART {
        return Ok(whole);
    }
    let n = n.min(((len - start) / MIN_PART) as usize).max(1);
    let mut file = File::open(path)?;
    let mut cuts = Vec::with_capacity(n + 1);
    cuts.push(start);
    let mut block = vec![0u8; 1 << 20];
    for k in 1..n {
        let target = start + (len - start) * k as u64 / n as u64;
        let prev = *cuts.last().unwrap_or(&start);
        if target <= prev {
            continue;
        }
        // The cut is just after the first newline at or after `target - 1`, so a line
        // that ends exactly at `target` stays whole in the earlier part.
        let mut pos = target - 1;
        file.seek(SeekFrom::Start(pos))?;
        let cut = loop {
            let got = read_some(&mut file, &mut block)?;
            if got == 0 {
                break None;
            }
            if let Some(i) = memchr::memchr(b'\n', &block[..got]) {
                break Some(pos + i as u64 + 1);
            }
            pos += got as u64;
        };
        match cut {
            Some(c) if c < len && c > prev => cuts.push(c),
            _ => break,
        }
    }
    // Line numbers of the later parts are left unknown (0): counting the newlines before
    // each cut is a serial read of most of the file, a tenth of a 1M-line run. Records
    // of those parts number their lines from the part's start, and an error finds its
    // absolute line by counting then (see `LineRecords::absolute_line`).
    let mut spans = Vec::with_capacity(cuts.len());
    for (i, &cut) in cuts.iter().enumerate() {
        spans.push(Span {
            start: cut,
            end: cuts.get(i + 1).copied(),
            first_line: if i == 0 { first_line } else { 0 },
        });
    }
    Ok(spans)
}

/// Removes ASCII spaces and tabs at both ends.
#[inline]
pub(crate) fn trim(mut s: &[u8]) -> &[u8] {
    while let [b' ' | b'\t', rest @ ..] = s {
        s = rest;
    }
    while let [rest @ .., b' ' | b'\t'] = s {
        s = rest;
    }
    s
}

/// Parses a decimal number (`1.149e-001`, `-3`, `+2.5`, `nan`) from ASCII bytes,
/// allowing surrounding spaces and double quotes.
#[inline]
pub(crate) fn parse_f64(s: &[u8]) -> Option<f64> {
    let mut s = trim(s);
    if let [b'"', inner @ .., b'"'] = s {
        s = trim(inner);
    }
    if s.is_empty() {
        return None;
    }
    if let Some(v) = parse_plain_decimal(s) {
        return Some(v);
    }
    // fast-float2 parses bytes directly (no UTF-8 check) and is the hot spot of
    // reading a table; it accepts the same syntax as `f64::from_str`.
    fast_float2::parse::<f64, _>(s).ok()
}

/// Exact powers of ten up to 1e22 (all representable in an f64).
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// Clinger's fast path for the common `[-+]ddd.ddd` with at most 15 digits: the digits
/// form an exact integer below 2^53 and `10^k` is exact for `k <= 22`, so one IEEE
/// division gives the correctly rounded value, the same bits as `str::parse`. Anything
/// else (exponents, long mantissas) returns `None` and takes the general parser.
#[inline]
fn parse_plain_decimal(s: &[u8]) -> Option<f64> {
    let (neg, d) = match s.first()? {
        b'-' => (true, &s[1..]),
        b'+' => (false, &s[1..]),
        _ => (false, s),
    };
    let n = d.len();
    let mut mantissa: u64 = 0;
    let int_digits = digits(d, 0, &mut mantissa);
    let mut i = int_digits;
    let mut frac = 0;
    if i < n && d[i] == b'.' {
        let start = i + 1;
        i = digits(d, start, &mut mantissa);
        frac = i - start;
    }
    // More than 15 digits may have wrapped and may not be exact: general parser.
    if i != n || int_digits + frac == 0 || int_digits + frac > 15 {
        return None;
    }
    let v = mantissa as f64 / POW10[frac];
    Some(if neg { -v } else { v })
}

/// The bytes as text for a message, shortened.
pub(crate) fn show(s: &[u8]) -> String {
    let text = String::from_utf8_lossy(s);
    let text = text.trim();
    if text.chars().count() > 40 {
        let short: String = text.chars().take(37).collect();
        format!("{short}...")
    } else {
        text.to_string()
    }
}

/// Accumulates the run of ASCII digits at `line[i..]` into `m` (wrapping past 19 digits,
/// which the caller rejects) and returns the index after it. Eight digits at a time where
/// possible (one 64-bit load, a digit test, three multiplies), since tracker output is
/// mostly long fractions.
#[inline(always)]
pub(crate) fn digits(line: &[u8], mut i: usize, m: &mut u64) -> usize {
    let n = line.len();
    while i + 8 <= n {
        let mut chunk = [0u8; 8];
        chunk.copy_from_slice(&line[i..i + 8]);
        let x = u64::from_le_bytes(chunk);
        let low = x.wrapping_sub(0x3030_3030_3030_3030);
        // A set high nibble marks a byte that is not a digit (borrowed below '0', or
        // above '9' so that adding 6 carries). Bytes after the first such byte may be
        // garbled by the borrow, but they are not used.
        let bad = ((low | low.wrapping_add(0x0606_0606_0606_0606)) & 0xF0F0_F0F0_F0F0_F0F0)
            | (x & 0x8080_8080_8080_8080);
        if bad == 0 {
            *m = m.wrapping_mul(100_000_000).wrapping_add(combine8(low));
            i += 8;
            continue;
        }
        // The first byte is the lowest (little endian): count the leading digits and
        // shift them to the top, so the lower (more significant) places read as zeros.
        let k = (bad.trailing_zeros() / 8) as usize;
        if k > 0 {
            *m = m
                .wrapping_mul(POW10_U64[k])
                .wrapping_add(combine8(low << (8 * (8 - k))));
        }
        return i + k;
    }
    while i < n {
        let v = line[i].wrapping_sub(b'0');
        if v > 9 {
            break;
        }
        *m = m.wrapping_mul(10).wrapping_add(u64::from(v));
        i += 1;
    }
    i
}

/// Eight digit values (one per byte, first digit in the lowest byte) to their number.
#[inline(always)]
fn combine8(mut v: u64) -> u64 {
    v = (v.wrapping_mul(10) + (v >> 8)) & 0x00FF_00FF_00FF_00FF;
    v = (v.wrapping_mul(100) + (v >> 16)) & 0x0000_FFFF_0000_FFFF;
    (v.wrapping_mul(10000) + (v >> 32)) & 0xFFFF_FFFF
}

const POW10_U64: [u64; 9] = [
    1,
    10,
    100,
    1_000,
    10_000,
    100_000,
    1_000_000,
    10_000_000,
    100_000_000,
];

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn lines_of(content: &[u8], start: u64, end: Option<u64>) -> Vec<(usize, Vec<u8>)> {
        let mut f = tempfile::NamedTempFile::new().unwrap();
        f.write_all(content).unwrap();
        let mut r = LineReader::open(f.path(), start, end, 1).unwrap();
        let mut out = vec![];
        while let Some(l) = r.next_line().unwrap() {
            let l = l.to_vec();
            out.push((r.line_no(), l));
        }
        out
    }

    #[test]
    fn crlf_and_missing_final_newline() {
        let got = lines_of(b"a,b\r\n\r\nc\n d", 0, None);
        assert_eq!(
            got,
            vec![
                (1, b"a,b".to_vec()),
                (2, b"".to_vec()),
                (3, b"c".to_vec()),
                (4, b" d".to_vec())
            ]
        );
    }

    #[test]
    fn lines_longer_than_the_block_are_whole() {
        let long = vec![b'x'; BLOCK * 3 + 17];
        let mut content = long.clone();
        content.extend_from_slice(b"\nshort\n");
        let got = lines_of(&content, 0, None);
        assert_eq!(got.len(), 2);
        assert_eq!(got[0].1, long);
        assert_eq!(got[1].1, b"short");
    }

    /// The longest line read is 16 MiB: a 3 MiB line (far past the 256 KiB block)
    /// reads whole, and a line of 17 MiB is refused with the line's number and the
    /// limit in MiB.
    #[test]
    fn lines_up_to_16_mib_read_and_a_longer_one_is_refused() {
        let long = vec![b'x'; 3 << 20];
        let mut content = b"short\n".to_vec();
        content.extend_from_slice(&long);
        content.push(b'\n');
        let got = lines_of(&content, 0, None);
        assert_eq!(got.len(), 2);
        assert_eq!(got[1].1.len(), 3 << 20);

        let mut content = b"short\n".to_vec();
        content.resize(content.len() + (17 << 20), b'x');
        content.push(b'\n');
        let mut f = tempfile::NamedTempFile::new().unwrap();
        f.write_all(&content).unwrap();
        let mut r = LineReader::open(f.path(), 0, None, 1).unwrap();
        assert_eq!(
            r.next_line().unwrap().map(<[u8]>::to_vec),
            Some(b"short".to_vec())
        );
        let e = r.next_line().unwrap_err();
        assert_eq!(
            e.to_string(),
            "line 2 is longer than 16 MiB; is this a binary file?"
        );
    }

    #[test]
    fn spans_cover_the_file_exactly_and_later_ones_are_uncounted() {
        let mut content = Vec::new();
        for i in 0..50_000 {
            content.extend_from_slice(format!("{i},{}\n", i * 7).as_bytes());
        }
        let mut f = tempfile::NamedTempFile::new().unwrap();
        f.write_all(&content).unwrap();
        let spans = split_spans(f.path(), 0, 1, 3).unwrap();
        assert_eq!(spans.len(), 3);
        let mut all = vec![];
        for (k, s) in spans.iter().enumerate() {
            assert_eq!(s.first_line, if k == 0 { 1 } else { 0 });
            let mut r = LineReader::open(f.path(), s.start, s.end, s.first_line).unwrap();
            // Later spans count from their own start, and the newlines before the span
            // make up the difference.
            let before = count_newlines(f.path(), 0, s.start).unwrap();
            assert_eq!(before, all.len());
            while let Some(l) = r.next_line().unwrap() {
                let text = String::from_utf8(l.to_vec()).unwrap();
                let i: usize = text.split(',').next().unwrap().parse().unwrap();
                // Line k holds number k-1.
                assert_eq!(r.line_no() + if k == 0 { 0 } else { before }, i + 1);
                all.push(i);
            }
        }
        assert_eq!(all, (0..50_000).collect::<Vec<_>>());
    }

    #[test]
    fn numbers_as_real_files_write_them() {
        assert_eq!(parse_f64(b"1.149e-001"), Some(0.1149));
        assert_eq!(parse_f64(b" \"-2.5\" "), Some(-2.5));
        assert_eq!(parse_f64(b"+3"), Some(3.0));
        assert_eq!(parse_f64(b""), None);
        assert_eq!(parse_f64(b"1,5"), None);
        assert_eq!(parse_f64(b"abc"), None);
    }
}

#[cfg(test)]
mod fast_path_tests {
    use super::parse_f64;
    use crate::tests::random_decimals;

    /// The fast path gives exactly the bits of the standard parser (the reader must
    /// reproduce published results from the same digits), and the syntax at the edges.
    #[test]
    fn decimals_match_std_bit_for_bit() {
        for s in random_decimals(200_000, 18) {
            let want: f64 = s.parse().unwrap();
            assert_eq!(
                parse_f64(s.as_bytes()).map(f64::to_bits),
                Some(want.to_bits()),
                "{s}"
            );
        }
        for s in [
            "0",
            "-0",
            "1.",
            ".5",
            "-.5",
            "+2.5",
            "1.149e-001",
            "123456789012345678",
            "12345678.123456789012",
            "0.1000000000000000055511151231257827",
        ] {
            let want: f64 = s.parse().unwrap();
            assert_eq!(
                parse_f64(s.as_bytes()).map(f64::to_bits),
                Some(want.to_bits()),
                "{s}"
            );
        }
        assert_eq!(parse_f64(b"nan").map(f64::is_nan), Some(true));
        for bad in [&b"."[..], b"1.2.3", b"-", b""] {
            assert_eq!(parse_f64(bad), None);
        }
    }
}
