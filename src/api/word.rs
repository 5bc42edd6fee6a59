//! Byte tests on a 64-bit word at a time (SWAR), shared by the readers and writers that scan
//! request and answer text: the structural split, the string escape check, the digit reader.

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
