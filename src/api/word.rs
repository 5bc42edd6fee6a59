//! Byte tests on a 64-bit word at a time (SWAR), shared by the readers and writers that scan
//! request, answer and log text: the structural split, the string escape check, the digit reader.

/// `0x01` in every byte of a word.
pub const ONES: u64 = 0x0101_0101_0101_0101;
/// `0x80` in every byte of a word.
pub const HIGH: u64 = 0x8080_8080_8080_8080;

/// The high bit of each byte of `v` below `n` (at most 0x80); the lowest set bit is exact,
/// and "any" too (borrows run upward; bytes of 0x80 and up are masked out by `!v`).
#[inline]
pub fn bytes_below(v: u64, n: u8) -> u64 {
    v.wrapping_sub(u64::from(n) * ONES) & !v & HIGH
}

/// The high bit of each zero byte of `v`; the lowest set bit is exact (borrows run upward).
#[inline]
pub fn zero_bytes(v: u64) -> u64 {
    bytes_below(v, 1)
}

/// The bytes of `word` that JSON strings escape (a quote, a backslash, a control character),
/// as the high bit of each; the lowest one set is the first such byte (each mask's lowest set
/// bit is exact, so their union's is too).
#[inline]
fn json_escapes(word: [u8; 8]) -> u64 {
    let v = u64::from_le_bytes(word);
    bytes_below(v, 0x20) | zero_bytes(v ^ (u64::from(b'"') * ONES)) | zero_bytes(v ^ (u64::from(b'\\') * ONES))
}

/// The offset of the first byte of `bytes` that a JSON string escapes, eight bytes at a time
/// and the tail one by one, or `None` when there is none.
#[inline]
pub fn first_json_escape(bytes: &[u8]) -> Option<usize> {
    let (words, rest) = bytes.as_chunks::<8>();
    for (i, &word) in words.iter().enumerate() {
        let found = json_escapes(word);
        if found != 0 {
            return Some(i * 8 + (found.trailing_zeros() / 8) as usize);
        }
    }
    let tail = rest.iter().position(|&b| b < 0x20 || b == b'"' || b == b'\\')?;
    Some(words.len() * 8 + tail)
}
