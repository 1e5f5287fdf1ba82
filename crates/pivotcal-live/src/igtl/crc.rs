//! CRC-64 of OpenIGTLink message bodies.
//!
//! OpenIGTLink (`igtl_util.c`, `crc64`) uses the ECMA-182 polynomial
//! `0x42F0E1EBA9EA3693`, initial value 0, MSB-first (not reflected), no final xor. The
//! check value of `"123456789"` is `0x6C40DF5F0B497347`. A byte-wise table keeps the
//! check well under a microsecond for a 48-byte TRANSFORM body.

/// The ECMA-182 generator polynomial, without its x^64 term.
pub const POLYNOMIAL: u64 = 0x42F0_E1EB_A9EA_3693;

const fn make_table() -> [u64; 256] {
    let mut table = [0u64; 256];
    let mut i = 0;
    while i < 256 {
        let mut crc = (i as u64) << 56;
        let mut bit = 0;
        while bit < 8 {
            crc = if crc & (1 << 63) != 0 {
                (crc << 1) ^ POLYNOMIAL
            } else {
                crc << 1
            };
            bit += 1;
        }
        table[i] = crc;
        i += 1;
    }
    table
}

static TABLE: [u64; 256] = make_table();

/// Continues a CRC-64 over more bytes (start with `crc = 0`).
#[inline]
pub fn crc64_update(mut crc: u64, data: &[u8]) -> u64 {
    for &b in data {
        let idx = ((crc >> 56) as u8 ^ b) as usize;
        crc = TABLE[idx] ^ (crc << 8);
    }
    crc
}

/// CRC-64 (ECMA-182, as OpenIGTLink computes it) of `data`.
#[inline]
pub fn crc64(data: &[u8]) -> u64 {
    crc64_update(0, data)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bit-at-a-time reference, written straight from the polynomial definition.
    fn crc64_bitwise(data: &[u8]) -> u64 {
        let mut crc = 0u64;
        for &b in data {
            crc ^= (b as u64) << 56;
            for _ in 0..8 {
                crc = if crc & (1 << 63) != 0 {
                    (crc << 1) ^ POLYNOMIAL
                } else {
                    crc << 1
                };
            }
        }
        crc
    }

    #[test]
    fn check_value_of_the_standard_string() {
        assert_eq!(crc64(b"123456789"), 0x6C40_DF5F_0B49_7347);
    }

    #[test]
    fn empty_body_has_zero_crc() {
        assert_eq!(crc64(b""), 0);
    }

    #[test]
    fn table_matches_bitwise_definition() {
        let data: Vec<u8> = (0..1000u32)
            .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
            .collect();
        assert_eq!(crc64(&data), crc64_bitwise(&data));
        let (a, b) = data.split_at(337);
        assert_eq!(crc64_update(crc64(a), b), crc64(&data));
    }
}
