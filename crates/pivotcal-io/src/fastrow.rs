//! The fused fast path of the table reader: one left-to-right pass over a line that
//! finds the fields and parses the numbers it needs in the same scan.
//!
//! Why: on the 1M-line benchmark, splitting a line into field ranges and then parsing
//! each field cost about twice the parse alone (every byte was visited three times:
//! split, trim, parse). Here each byte is visited once. The fast path only accepts the
//! ordinary case (plain or exponent decimals, no quotes, no empty needed cells); anything
//! else returns `None` and the general path in `table.rs` reads the line, so messages
//! and skip reasons are produced in one place only.
//!
//! Both separators of `table.rs` have the fast path: one byte (`,` `;`, fields trimmed of
//! spaces) and runs of blanks (spaces and tabs, the layout of whitespace tables and of
//! TUM/ORB-SLAM trajectory files). The tests of `table.rs` hold each to the general path
//! bit for bit on random rows.

use crate::lines::{digits, parse_f64};

const SKIP: u8 = 0;
const NUM: u8 = 1;
const TEXT: u8 = 2;

/// Exact powers of ten (all representable as `f64`).
const POW10: [f64; 16] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
];

/// How the fields of a row are separated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Sep {
    /// One byte between fields; spaces around a number are allowed.
    Byte(u8),
    /// Runs of spaces and tabs; blanks before the first field are skipped.
    Blanks,
}

impl Sep {
    /// Whether `c` ends a field.
    #[inline(always)]
    fn ends(self, c: u8) -> bool {
        match self {
            Sep::Byte(d) => c == d,
            Sep::Blanks => c == b' ' || c == b'\t',
        }
    }
}

/// What each column of a row is, for one file.
#[derive(Clone, Debug)]
pub(crate) struct FastRow {
    sep: Sep,
    kinds: Vec<u8>,
}

impl FastRow {
    /// A plan for rows separated by `sep` whose columns `num` hold numbers and `text`
    /// hold text (statuses) to be returned as ranges.
    pub(crate) fn new(sep: Sep, num: &[usize], text: &[usize]) -> FastRow {
        let need = num.iter().chain(text).max().map_or(0, |m| m + 1);
        let mut kinds = vec![SKIP; need];
        for &i in num {
            kinds[i] = NUM;
        }
        for &i in text {
            kinds[i] = TEXT;
        }
        FastRow { sep, kinds }
    }

    /// Parses `line`, writing `values[col]` for number columns and `ranges[col]` for
    /// text columns (both as long as the largest column + 1). `None` means "not the ordinary case":
    /// read the line with the general path.
    #[inline]
    pub(crate) fn parse(
        &self,
        line: &[u8],
        values: &mut [f64],
        ranges: &mut [(usize, usize)],
    ) -> Option<()> {
        // One copy of the scan per kind of separator, so that the test of every byte is
        // a constant one rather than a match on the separator.
        match self.sep {
            Sep::Byte(d) => self.scan(line, values, ranges, Sep::Byte(d)),
            Sep::Blanks => self.scan(line, values, ranges, Sep::Blanks),
        }
    }

    /// [`Self::parse`] with the separator `sep`.
    #[inline(always)]
    fn scan(
        &self,
        line: &[u8],
        values: &mut [f64],
        ranges: &mut [(usize, usize)],
        sep: Sep,
    ) -> Option<()> {
        let n = line.len();
        let mut i = 0;
        if sep == Sep::Blanks {
            i = skip_blanks(line, 0);
        }
        // A comment line is the general path's to ignore (even when its first column is
        // one this file does not use).
        if line.get(skip_blanks(line, i)) == Some(&b'#') {
            return None;
        }
        for (col, &kind) in self.kinds.iter().enumerate() {
            if col > 0 {
                // `i` is at a separator (checked below); step over it.
                if i >= n {
                    return None;
                }
                i += 1;
                if sep == Sep::Blanks {
                    i = skip_blanks(line, i);
                    if i >= n {
                        return None;
                    }
                }
            }
            match kind {
                NUM => {
                    let (v, end) = number(line, i, sep)?;
                    values[col] = v;
                    i = end;
                }
                _ => {
                    let start = i;
                    while i < n && !sep.ends(line[i]) {
                        if line[i] == b'"' {
                            return None;
                        }
                        i += 1;
                    }
                    if kind == TEXT {
                        ranges[col] = (start, i);
                    }
                }
            }
        }
        Some(())
    }
}

/// The index of the first byte at or after `i` that is not a space or a tab.
#[inline(always)]
fn skip_blanks(line: &[u8], mut i: usize) -> usize {
    while i < line.len() && (line[i] == b' ' || line[i] == b'\t') {
        i += 1;
    }
    i
}

/// Parses the number starting at `line[i]` and ending at the next separator (or the end
/// of the line), returning it and the index of that separator.
#[inline(always)]
fn number(line: &[u8], mut i: usize, sep: Sep) -> Option<(f64, usize)> {
    let n = line.len();
    let field_start = i;
    while i < n && line[i] == b' ' {
        i += 1;
    }
    let neg = i < n && line[i] == b'-';
    if i < n && (line[i] == b'-' || line[i] == b'+') {
        i += 1;
    }
    let mut m: u64 = 0;
    let int_start = i;
    i = digits(line, i, &mut m);
    let mut digits_n = i - int_start;
    let mut frac = 0;
    if i < n && line[i] == b'.' {
        i += 1;
        let frac_start = i;
        i = digits(line, i, &mut m);
        frac = i - frac_start;
        digits_n += frac;
    }
    let mut j = i;
    if let Sep::Byte(_) = sep {
        while j < n && line[j] == b' ' {
            j += 1;
        }
    }
    if (j == n || sep.ends(line[j])) && digits_n > 0 && digits_n <= 15 {
        // Clinger's fast path: mantissa and power of ten are exact, one rounding.
        // `m < 10^15 < 2^53`: the signed conversion is exact and is one instruction
        // (the unsigned one is several on x86-64).
        let v = (m as i64) as f64 / POW10[frac & 15];
        return Some((if neg { -v } else { v }, j));
    }
    // Exponent, long mantissa, or junk: find the field end and use the general parser,
    // which also rejects what is not a number.
    let end = match sep {
        Sep::Byte(d) => j + memchr::memchr(d, &line[j..]).unwrap_or(n - j),
        Sep::Blanks => j + line[j..].iter().position(|&c| sep.ends(c)).unwrap_or(n - j),
    };
    let field = &line[field_start..end];
    if memchr::memchr(b'"', field).is_some() {
        return None;
    }
    parse_f64(field).map(|v| (v, end))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tests::random_decimals;

    #[test]
    fn columns_numbers_and_text() {
        let plan = FastRow::new(Sep::Byte(b','), &[0, 2, 3], &[4]);
        let mut v = [0.0; 5];
        let mut r = [(0, 0); 5];
        let line = b"1.5,skip me, -2 ,1.149e-001,OK,extra,cols";
        assert!(plan.parse(line, &mut v, &mut r).is_some());
        assert_eq!((v[0], v[2], v[3]), (1.5, -2.0, 0.1149));
        assert_eq!(&line[r[4].0..r[4].1], b"OK");
        // SWAR path (8+ digits) agrees with the scalar one and with std.
        for text in [
            "12345678.87654321",
            "0.1250488525",
            "-443.078156",
            "123456789012345",
            "1234567890123456",
            "7.5",
            "98765.4321",
            "0.000000001",
            "1234567.1",
        ] {
            let line = format!("{text},x,{text},0,OK");
            assert!(plan.parse(line.as_bytes(), &mut v, &mut r).is_some());
            let want = text.parse::<f64>().unwrap().to_bits();
            assert_eq!((v[0].to_bits(), v[2].to_bits()), (want, want), "{text}");
        }
        // Not the ordinary case: general path.
        for bad in [
            &b"1.5,x,,2,OK"[..],
            b"1.5,x,2",
            b"1.5,x,\"2\",3,OK",
            b"1.5,x,abc,3,OK",
            b"1.5,x,1.2.3,3,OK",
        ] {
            assert!(
                plan.parse(bad, &mut v, &mut r).is_none(),
                "{}",
                String::from_utf8_lossy(bad)
            );
        }
    }

    /// A number that ends at a comma, at a blank or at the end of the line, after a
    /// `+` or `-` sign or none, beside a longer one, gives the bits of `f64::from_str`
    /// through the fused path.
    #[test]
    fn numbers_at_every_end_match_std() {
        let comma = FastRow::new(Sep::Byte(b','), &[0, 1, 2], &[]);
        let blanks = FastRow::new(Sep::Blanks, &[0, 1, 2], &[]);
        let mut v = [0.0; 3];
        let mut r = [(0, 0); 3];
        for (k, text) in random_decimals(100_000, 17).enumerate() {
            let text = if k % 3 == 1 && !text.starts_with('-') {
                format!("+{text}")
            } else {
                text
            };
            let want = text.parse::<f64>().unwrap().to_bits();
            let long = "1234567890.12345";
            for (plan, line) in [
                (&comma, format!("{text},{text},{text}")),
                (&comma, format!("{text},{long},{text}")),
                (&blanks, format!("{text}\t{text}  {text}")),
                (&blanks, format!(" {text} {long} {text} ")),
            ] {
                assert!(
                    plan.parse(line.as_bytes(), &mut v, &mut r).is_some(),
                    "{line}"
                );
                assert_eq!((v[0].to_bits(), v[2].to_bits()), (want, want), "{line}");
            }
        }
    }

    /// Random decimals through the fused path, bit-identical to `f64::from_str`.
    #[test]
    fn random_decimals_match_std() {
        let plan = FastRow::new(Sep::Byte(b','), &[0, 1], &[]);
        let mut v = [0.0; 2];
        let mut r = [(0, 0); 2];
        for text in random_decimals(100_000, 17) {
            let line = format!("{text}, {text} ");
            assert!(
                plan.parse(line.as_bytes(), &mut v, &mut r).is_some(),
                "{line}"
            );
            let want = text.parse::<f64>().unwrap().to_bits();
            assert_eq!((v[0].to_bits(), v[1].to_bits()), (want, want), "{line}");
        }
    }
}
