//! CRC-32 (IEEE 802.3, the zlib polynomial) of the write-ahead log's and snapshots' records: `crc32fast`, the same values as the table this module held before (logs written then restore now).

/// The CRC-32 of `bytes` (same value as zlib's `crc32`).
pub fn crc32(bytes: &[u8]) -> u32 {
    crc32fast::hash(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_values() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
        assert_eq!(crc32(b"a"), 0xE8B7_BE43);
        // the byte-at-a-time table the project used before crc32fast
        let table: Vec<u32> = (0..256u32)
            .map(|i| {
                (0..8).fold(i, |c, _| {
                    if c & 1 != 0 {
                        0xEDB8_8320 ^ (c >> 1)
                    } else {
                        c >> 1
                    }
                })
            })
            .collect();
        let old = |bytes: &[u8]| {
            !bytes.iter().fold(!0u32, |c, &b| {
                table[((c ^ u32::from(b)) & 0xff) as usize] ^ (c >> 8)
            })
        };
        let data: Vec<u8> = (0..10_000u32)
            .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
            .collect();
        for n in [0, 1, 7, 64, 1000, 10_000] {
            assert_eq!(crc32(&data[..n]), old(&data[..n]), "{n} bytes");
        }
    }
}
