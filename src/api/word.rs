//! Byte tests on a 64-bit word at a time (SWAR), shared by the readers and writers that scan
//! request and answer text: the structural split, the string escape check, the digit reader.

/// `0x01` in every byte of a word.
pub const ONES: u64 = 0x0101_0101_0101_0101;
/// `0x80` in every byte of a word.
pub const HIGH: u64 = 0x8080_8080_8080_8080;

/// The high bit of each zero byte of `v`; the lowest set bit is exact (borrows run upward).
#[inline]
pub fn zero_bytes(v: u64) -> u64 {
    v.wrapping_sub(ONES) & !v & HIGH
}
