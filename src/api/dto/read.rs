//! JSON read directly for what batches send by the ten thousand: a target's 4×4 matrix, a
//! row of joint values. serde reads each number through its state machine (about 480
//! instructions each, 16 a target); these readers take the plain shape only, RFC 8259's
//! number grammar exactly, and give each number its nearest double: by Clinger's exact fast
//! path when its digits and power of ten are exact doubles (joint values of a few decimals),
//! by an integer quotient rounded once when up to 19 digits are divided by a power of ten
//! (shortest round-trip digits, often 17), else by the standard library's correctly rounded
//! parse (Eisel–Lemire). Either way it is
//! the double serde_json's `float_roundtrip` parse gives (the tests compare the two, bit for
//! bit). Anything else (another shape, a number out of range, a comment) is `None`, and
//! serde reads it, with its messages.

/// The 4×4 matrix `[[…],[…],[…],[…]]` that `text` is (JSON whitespace allowed between
/// tokens), or `None` when it is anything else.
pub fn matrix4(text: &str) -> Option<[[f64; 4]; 4]> {
    let mut reader = Reader { text, at: 0 };
    let mut rows = [[0.0; 4]; 4];
    reader.expect(b'[')?;
    for (i, row) in rows.iter_mut().enumerate() {
        if i > 0 {
            reader.expect(b',')?;
        }
        reader.expect(b'[')?;
        for (j, value) in row.iter_mut().enumerate() {
            if j > 0 {
                reader.expect(b',')?;
            }
            *value = reader.number()?;
        }
        reader.expect(b']')?;
    }
    reader.expect(b']')?;
    reader.skip_whitespace();
    (reader.at == text.len()).then_some(rows)
}

/// The array of numbers `[…]` that `text` is (JSON whitespace allowed between tokens; `[]`
/// too), room made for `expected` of them, or `None` when it is anything else.
pub fn numbers(text: &str, expected: usize) -> Option<Vec<f64>> {
    let mut reader = Reader { text, at: 0 };
    let values = reader.numbers(expected)?;
    reader.skip_whitespace();
    (reader.at == text.len()).then_some(values)
}

/// A member's value in a [`flat_object`].
#[derive(Debug, Clone, PartialEq)]
pub enum FlatValue<'a> {
    /// A string with nothing escaped in it (its text as it stands).
    String(&'a str),
    /// An array of numbers.
    Numbers(Vec<f64>),
    /// An object, whose members [`object_in_object`] gives.
    Object,
}

/// The object `{…}` that `text` is, by its members' values in the order of `keys`, when
/// each key is one of `keys` written plainly, at most once, and each value is a string with
/// no escape or an array of numbers; `None` when it is anything else (another key or value,
/// a key twice, an escape anywhere), which serde reads, with its messages. For a single
/// request's commonest shape, `{"robot": "…", "q": […]}`.
pub fn flat_object<'a, const N: usize>(text: &'a str, keys: [&str; N]) -> Option<Members<'a, N>> {
    let mut reader = Reader { text, at: 0 };
    let values = reader.members(keys, &mut |_| None)?;
    reader.skip_whitespace();
    (reader.at == text.len()).then_some(values)
}

/// An object's members by their values in the order of its keys, as [`flat_object`] gives them.
pub type Members<'a, const N: usize> = [Option<FlatValue<'a>>; N];

/// [`flat_object`] with one member's value an object, itself a [`flat_object`] of `inner`
/// keys: the outer members (that one [`FlatValue::Object`]) and the inner ones. For
/// `{"robot": "…", "target": {"position": […], "rpy": […]}}`.
pub fn object_in_object<'a, const N: usize, const M: usize>(
    text: &'a str,
    keys: [&str; N],
    inner: [&str; M],
) -> Option<(Members<'a, N>, Members<'a, M>)> {
    let mut reader = Reader { text, at: 0 };
    let mut nested = None;
    let values = reader.members(keys, &mut |reader| {
        let members = reader.members(inner, &mut |_| None)?;
        nested.replace(members).is_none().then_some(())
    })?;
    reader.skip_whitespace();
    (reader.at == text.len()).then_some((values, nested?))
}

/// An optional member of a [`flat_object`] that is a string where given: `Some(None)` when
/// absent, `None` when another kind of value.
pub fn optional_string(value: Option<FlatValue<'_>>) -> Option<Option<String>> {
    match value {
        None => Some(None),
        Some(FlatValue::String(s)) => Some(Some(s.to_string())),
        Some(_) => None,
    }
}

struct Reader<'a> {
    text: &'a str,
    at: usize,
}

impl<'a> Reader<'a> {
    /// An array of numbers `[…]`, after any whitespace, room made for `expected` of them.
    fn numbers(&mut self, expected: usize) -> Option<Vec<f64>> {
        let mut values = Vec::with_capacity(expected);
        self.expect(b'[')?;
        self.skip_whitespace();
        if self.text.as_bytes().get(self.at) == Some(&b']') {
            self.at += 1;
            return Some(values);
        }
        loop {
            values.push(self.number()?);
            self.skip_whitespace();
            match self.text.as_bytes().get(self.at)? {
                b',' => self.at += 1,
                b']' => {
                    self.at += 1;
                    return Some(values);
                }
                _ => return None,
            }
        }
    }

    /// The members of the object `{…}` that starts here (after any whitespace), by their
    /// values in the order of `keys`, as [`flat_object`] takes them; a value that is an
    /// object is read by `object`.
    fn members<const N: usize>(
        &mut self,
        keys: [&str; N],
        object: &mut impl FnMut(&mut Self) -> Option<()>,
    ) -> Option<Members<'a, N>> {
        let mut values = [const { None }; N];
        self.expect(b'{')?;
        self.skip_whitespace();
        if self.text.as_bytes().get(self.at) == Some(&b'}') {
            self.at += 1;
            return Some(values);
        }
        loop {
            let key = self.plain_string()?;
            let slot = &mut values[keys.iter().position(|k| *k == key)?];
            if slot.is_some() {
                return None;
            }
            self.expect(b':')?;
            self.skip_whitespace();
            *slot = Some(match self.text.as_bytes().get(self.at)? {
                b'"' => FlatValue::String(self.plain_string()?),
                b'{' => {
                    object(self)?;
                    FlatValue::Object
                }
                _ => FlatValue::Numbers(self.numbers(8)?),
            });
            self.skip_whitespace();
            match self.text.as_bytes().get(self.at)? {
                b',' => self.at += 1,
                b'}' => {
                    self.at += 1;
                    return Some(values);
                }
                _ => return None,
            }
        }
    }

    /// A string `"…"`, after any whitespace, when nothing in it is escaped and it has no
    /// control character (which JSON does not allow raw): its text between the quotes.
    fn plain_string(&mut self) -> Option<&'a str> {
        self.expect(b'"')?;
        let start = self.at;
        let length = self.text.as_bytes()[start..]
            .iter()
            .position(|&b| b == b'"' || b == b'\\' || b < 0x20)?;
        self.at = start + length;
        // The quote itself (not `expect`, which would pass over a raw tab or newline first).
        (self.text.as_bytes().get(self.at) == Some(&b'"')).then(|| self.at += 1)?;
        // Up to a quote, an ASCII byte: a character boundary.
        Some(&self.text[start..start + length])
    }

    fn skip_whitespace(&mut self) {
        let bytes = self.text.as_bytes();
        while matches!(bytes.get(self.at), Some(b' ' | b'\t' | b'\n' | b'\r')) {
            self.at += 1;
        }
    }

    /// `byte`, after any whitespace.
    fn expect(&mut self, byte: u8) -> Option<()> {
        self.skip_whitespace();
        (self.text.as_bytes().get(self.at) == Some(&byte)).then(|| self.at += 1)
    }

    /// A number, after any whitespace: `-?(0|[1-9][0-9]*)(\.[0-9]+)?([eE][+-]?[0-9]+)?`, and
    /// finite (serde_json refuses one beyond the range of a double).
    fn number(&mut self) -> Option<f64> {
        self.skip_whitespace();
        let bytes = self.text.as_bytes();
        let start = self.at;
        let negative = bytes.get(start) == Some(&b'-');
        let mut i = start + usize::from(negative);
        // The digits as one integer, and how many there were (leading zeros counted: an
        // overestimate only sends a number to the slower path).
        let (mut mantissa, mut digits) = (0u64, 0usize);
        let mut take_digits = |i: &mut usize, by_eight: bool| {
            let from = *i;
            // Eight at a time while they last (the decimals of doubles' shortest digits run
            // to 17; integer parts are short, and a word that is not all digits costs a try).
            if by_eight {
                while let Some(value) = bytes[*i..]
                    .first_chunk::<8>()
                    .and_then(|word| eight_digits(u64::from_le_bytes(*word)))
                {
                    mantissa = mantissa.wrapping_mul(100_000_000).wrapping_add(value);
                    *i += 8;
                }
            }
            while let Some(d) = bytes.get(*i).map(|b| b.wrapping_sub(b'0')).filter(|d| *d < 10) {
                mantissa = mantissa.wrapping_mul(10).wrapping_add(u64::from(d));
                *i += 1;
            }
            digits += *i - from;
            *i - from
        };
        match bytes.get(i) {
            Some(b'0') => i += 1,
            Some(b'1'..=b'9') => _ = take_digits(&mut i, false),
            _ => return None,
        }
        let mut exponent = 0i64;
        if bytes.get(i) == Some(&b'.') {
            i += 1;
            let decimals = take_digits(&mut i, true);
            if decimals == 0 {
                return None;
            }
            exponent = -(decimals as i64);
        }
        if matches!(bytes.get(i), Some(b'e' | b'E')) {
            i += 1;
            let sign = match bytes.get(i) {
                Some(b'-') => -1,
                Some(b'+') => 1,
                _ => 0,
            };
            i += usize::from(sign != 0);
            let from = i;
            let mut written = 0i64;
            while let Some(d) = bytes.get(i).map(|b| b.wrapping_sub(b'0')).filter(|d| *d < 10) {
                written = written.saturating_mul(10).saturating_add(i64::from(d));
                i += 1;
            }
            if i == from {
                return None;
            }
            exponent = exponent.saturating_add(if sign < 0 { -written } else { written });
        }
        self.at = i;
        // Clinger's fast path: an integer and a power of ten that are both exact doubles
        // make one correctly rounded product or quotient, the nearest double to the text.
        if digits <= 19 && mantissa <= 1 << 53 && exponent.unsigned_abs() < EXACT_POWERS_OF_TEN.len() as u64 {
            let power = EXACT_POWERS_OF_TEN[exponent.unsigned_abs() as usize];
            let value = if exponent < 0 {
                mantissa as f64 / power
            } else {
                mantissa as f64 * power
            };
            return Some(if negative { -value } else { value });
        }
        // Seventeen significant digits, what shortest round-trip digits often take: more
        // than a double holds, and a quotient exactly rounded in integers.
        if digits <= 19 && mantissa != 0 && exponent < 0 && exponent.unsigned_abs() <= MAX_EXACT_DIVISOR_EXPONENT {
            let value = nearest_quotient(mantissa, exponent.unsigned_abs() as usize);
            return Some(if negative { -value } else { value });
        }
        // Long or extreme numbers: the standard library's parse (Eisel–Lemire). The slice
        // is ASCII, so on character boundaries.
        let value: f64 = self.text[start..i].parse().ok()?;
        value.is_finite().then_some(value)
    }
}

/// The value of the eight ASCII digits of `word` (the first in its lowest byte), or `None`
/// when a byte is not a digit: the digits are combined in pairs, then the four pairs in two
/// multiplications, where a loop takes eight.
fn eight_digits(word: u64) -> Option<u64> {
    use crate::api::word::{HIGH, ONES};
    let digits = word.wrapping_sub(u64::from(b'0') * ONES);
    // A byte below '0' borrows into its high bit, one above '9' carries into it.
    if (word.wrapping_add(0x46 * ONES) | digits) & HIGH != 0 {
        return None;
    }
    // Each 16-bit lane's low byte becomes its pair's value, 10 × first + second (0 to 99).
    let pairs = digits.wrapping_mul(10).wrapping_add(digits >> 8);
    // Pairs p0 and p2 (lanes 0 and 2), and p1 and p3, each taken by one multiplication whose
    // top 32 bits sum them scaled: p0 × 10⁶ + p2 × 10², and p1 × 10⁴ + p3.
    const LANES: u64 = 0x0000_00FF_0000_00FF;
    let first = (pairs & LANES).wrapping_mul(100 + (1_000_000 << 32));
    let second = ((pairs >> 16) & LANES).wrapping_mul(1 + (10_000 << 32));
    Some(u64::from(((first.wrapping_add(second)) >> 32) as u32))
}

/// The largest `k` that [`nearest_quotient`] divides by 10^k for: 10²² < 2⁷⁴ keeps its
/// shifted dividend within 128 bits.
const MAX_EXACT_DIVISOR_EXPONENT: u64 = 22;

/// 10⁰ to 10²² as integers.
const INTEGER_POWERS_OF_TEN: [u128; 23] = {
    let mut powers = [1u128; 23];
    let mut k = 1;
    while k < powers.len() {
        powers[k] = powers[k - 1] * 10;
        k += 1;
    }
    powers
};

/// The double nearest `mantissa / 10^k` (ties to even), for a `mantissa` of 1 to 2⁶⁴ − 1 and
/// `k` of 1 to 22: the quotient is taken in integers with at least 54 bits (53 and a
/// rounding bit), its remainder saying whether a half-way case is exact, so no step rounds
/// but the last. The standard library's parse gets the same double by Eisel–Lemire after
/// reading the digits again, in about three times the instructions.
fn nearest_quotient(mantissa: u64, k: usize) -> f64 {
    let divisor = INTEGER_POWERS_OF_TEN[k];
    let mantissa_bits = 64 - mantissa.leading_zeros();
    let divisor_bits = 128 - divisor.leading_zeros();
    // mantissa ≥ 2^(mantissa_bits − 1) and divisor < 2^divisor_bits, so the quotient of the
    // shifted mantissa is at least 2^53; the shifted mantissa takes at most
    // max(mantissa_bits, 54 + divisor_bits) ≤ 128 bits.
    let shift = (54 + divisor_bits).saturating_sub(mantissa_bits);
    let dividend = u128::from(mantissa) << shift;
    let quotient = dividend / divisor;
    let exact = dividend == quotient * divisor;
    let dropped_bits = (128 - quotient.leading_zeros()) - 53;
    let mut significand = (quotient >> dropped_bits) as u64;
    let dropped = quotient & ((1 << dropped_bits) - 1);
    let half = 1u128 << (dropped_bits - 1);
    if dropped > half || (dropped == half && (!exact || significand & 1 == 1)) {
        significand += 1;
    }
    // At most 2^53, a double; scaled by a power of two, which is exact for the normal
    // numbers these are (at least 2^53 / 10^22).
    let scale = f64::from_bits(((1023 + i64::from(dropped_bits) - i64::from(shift)) as u64) << 52);
    significand as f64 * scale
}

/// 10⁰ to 10²², every power of ten a double holds exactly.
const EXACT_POWERS_OF_TEN: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20,
    1e21, 1e22,
];

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;
    use crate::api::dto::input::Target;

    /// What serde reads `text` as, when a matrix.
    fn by_serde(text: &str) -> Option<[[f64; 4]; 4]> {
        match serde_json::from_str::<Target>(text) {
            Ok(Target::Matrix(rows)) => Some(rows),
            _ => None,
        }
    }

    fn bits(rows: &[[f64; 4]; 4]) -> Vec<u64> {
        rows.iter().flatten().map(|v| v.to_bits()).collect()
    }

    /// What serde reads `text` as, when an array of numbers (as `qs` reads each row).
    fn row_by_serde(text: &str) -> Option<Vec<u64>> {
        serde_json::from_str::<Vec<f64>>(text)
            .ok()
            .map(|row| row.iter().map(|v| v.to_bits()).collect())
    }

    fn row_bits(row: Option<Vec<f64>>) -> Option<Vec<u64>> {
        row.map(|row| row.iter().map(|v| v.to_bits()).collect())
    }

    /// A number as a client might write it: serde's shortest digits, Python's `repr`-like
    /// exponents, integers, many digits, signed zeros, near the range's ends.
    fn a_number_text() -> impl Strategy<Value = String> {
        prop_oneof![
            any::<f64>()
                .prop_filter("finite", |v| v.is_finite())
                .prop_map(|v| serde_json::to_string(&v).unwrap()),
            (-1.0f64..1.0).prop_map(|v| format!("{v:e}")),
            (-1.0f64..1.0).prop_map(|v| format!("{v:.25}")),
            (-1.0f64..1.0).prop_map(|v| format!("{:E}", v * 1e-300)),
            any::<i64>().prop_map(|v| v.to_string()),
            any::<u64>().prop_map(|v| format!("{v}{v}")),
            // Shortest digits of joint-sized numbers, and numbers with a few decimals.
            (-4.0f64..4.0).prop_map(|v| serde_json::to_string(&v).unwrap()),
            ((-4.0f64..4.0), 0usize..16).prop_map(|(v, places)| format!("{v:.places$}")),
            (0u64..1 << 54, 0usize..24).prop_map(|(m, places)| format!("{}.{:0>places$}", m / 1000, m % 1000)),
            // Up to 19 digits with up to 22 decimals: the integer quotient's domain and its ends.
            (any::<u64>(), 1usize..=22).prop_map(|(m, k)| with_decimals(m, k)),
            ((1u64 << 53)..(1 << 54), 15usize..=17).prop_map(|(m, k)| with_decimals(m, k)),
            // Around the fast path's ends: 2^53 and the powers of ten a double holds exactly.
            ((1u64 << 53) - 4..(1 << 53) + 4, -25i32..25).prop_map(|(m, e)| format!("{m}e{e}")),
            (0u64..1 << 20, -25i32..25).prop_map(|(m, e)| format!("{m}e{e}")),
            Just("-0".to_string()),
            Just("0.0".to_string()),
            Just("-0.0e-5".to_string()),
            Just("1e308".to_string()),
            Just("1.7976931348623157e308".to_string()),
            Just("5e-324".to_string()),
            Just("2.4703282292062327e-324".to_string()),
            Just("1e-400".to_string()),
            Just("123456789012345678901234567890e-20".to_string()),
        ]
    }

    /// `m / 10^k` written with `k` decimals (`0.` and zeros before digits that are fewer).
    fn with_decimals(m: u64, k: usize) -> String {
        let digits = format!("{m:0>width$}", width = k + 1);
        let (whole, decimals) = digits.split_at(digits.len() - k);
        format!("{whole}.{decimals}")
    }

    /// The standard library's parse of `m / 10^k`, which is correctly rounded.
    fn parsed_quotient(m: u64, k: usize) -> u64 {
        format!("{m}e-{k}").parse::<f64>().unwrap().to_bits()
    }

    #[test]
    fn quotients_are_rounded_as_the_standard_parse_rounds_them() {
        // Exact half-way cases: m / 10^k = t / 2^k with 5^k dividing m, and t of 54 to 64
        // bits whose bits past the 53rd are exactly one half, or just off it.
        let mut half_way = 0;
        for k in 1..=22u32 {
            let five = 5u64.pow(k);
            for bits in 54..=64u32 {
                let dropped = bits - 53;
                let half = 1u64 << (dropped - 1);
                for pattern in [0x5555_5555_5555_5555u64, 0xAAAA_AAAA_AAAA_AAAA, 0, u64::MAX] {
                    // 53 bits (the first set), an odd or even last one, then the dropped bits.
                    let top = (1u64 << 52) | (pattern & ((1u64 << 52) - 1));
                    for tail in [half, half - 1, half + 1, 0, (1u64 << dropped) - 1] {
                        let Some(m) = (top << dropped | tail).checked_mul(five) else {
                            continue;
                        };
                        assert_eq!(
                            nearest_quotient(m, k as usize).to_bits(),
                            parsed_quotient(m, k as usize),
                            "{m}e-{k}"
                        );
                        half_way += usize::from(tail == half);
                    }
                }
            }
        }
        // 5^k × 2^53 stays below 2^64 up to k = 4 only: that many powers, each with its
        // lengths and patterns.
        assert!(half_way >= 64, "only {half_way} half-way cases were checked");
        for k in 1..=22 {
            for m in [
                1,
                9,
                10,
                (1 << 53) + 1,
                12_345_678_901_234_567,
                u64::MAX,
                u64::MAX - 1,
                1 << 63,
            ] {
                assert_eq!(nearest_quotient(m, k).to_bits(), parsed_quotient(m, k), "{m}e-{k}");
            }
        }
    }

    fn whitespace() -> impl Strategy<Value = String> {
        prop::collection::vec(prop_oneof![Just(' '), Just('\t'), Just('\n'), Just('\r')], 0..3)
            .prop_map(|v| v.into_iter().collect())
    }

    fn a_matrix_text() -> impl Strategy<Value = String> {
        (
            prop::collection::vec((a_number_text(), whitespace(), whitespace()), 16),
            whitespace(),
        )
            .prop_map(|(numbers, outer)| {
                let rows: Vec<String> = numbers
                    .chunks(4)
                    .map(|row| {
                        let cells: Vec<String> = row.iter().map(|(n, a, b)| format!("{a}{n}{b}")).collect();
                        format!("[{}]", cells.join(","))
                    })
                    .collect();
                format!("{outer}[{}]{outer}", rows.join(", "))
            })
    }

    fn a_row_text() -> impl Strategy<Value = String> {
        (
            prop::collection::vec((a_number_text(), whitespace(), whitespace()), 0..10),
            whitespace(),
            whitespace(),
        )
            .prop_map(|(numbers, outer, inner)| {
                let cells: Vec<String> = numbers.iter().map(|(n, a, b)| format!("{a}{n}{b}")).collect();
                format!("{outer}[{inner}{}]{outer}", cells.join(","))
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(4096))]

        #[test]
        fn any_quotient_is_the_nearest_double(m in 1u64.., k in 1usize..=22) {
            prop_assert_eq!(nearest_quotient(m, k).to_bits(), parsed_quotient(m, k), "{}e-{}", m, k);
        }

        #[test]
        fn a_matrix_reads_as_serde_reads_it(text in a_matrix_text()) {
            let serde = by_serde(&text);
            let ours = matrix4(&text);
            match serde {
                // Every number serde takes, this reader takes too, to the same bits.
                Some(rows) => prop_assert_eq!(ours.map(|m| bits(&m)), Some(bits(&rows)), "{}", text),
                // Out of range (1e400): serde refuses, so must this reader.
                None => prop_assert!(ours.is_none(), "{}", text),
            }
        }

        #[test]
        fn a_broken_matrix_is_left_to_serde(text in a_matrix_text(), cut in any::<prop::sample::Index>(), with in any::<u8>()) {
            // One byte replaced: either serde reads the same matrix, or this reader gives up.
            let mut bytes = text.into_bytes();
            let i = cut.index(bytes.len());
            bytes[i] = with % 128;
            let text = String::from_utf8(bytes).unwrap();
            if let Some(ours) = matrix4(&text) {
                prop_assert_eq!(by_serde(&text).map(|m| bits(&m)), Some(bits(&ours)), "{}", text);
            }
        }

        #[test]
        fn a_row_reads_as_serde_reads_it(text in a_row_text()) {
            let serde = row_by_serde(&text);
            let ours = row_bits(numbers(&text, 6));
            match serde {
                Some(row) => prop_assert_eq!(ours, Some(row), "{}", text),
                None => prop_assert!(ours.is_none(), "{}", text),
            }
        }

        #[test]
        fn a_broken_row_is_left_to_serde(text in a_row_text(), cut in any::<prop::sample::Index>(), with in any::<u8>()) {
            let mut bytes = text.into_bytes();
            let i = cut.index(bytes.len());
            bytes[i] = with % 128;
            let text = String::from_utf8(bytes).unwrap();
            if let Some(ours) = numbers(&text, 0) {
                prop_assert_eq!(row_by_serde(&text), row_bits(Some(ours)), "{}", text);
            }
        }
    }

    #[test]
    fn only_the_plain_matrix_shape_is_taken() {
        let row = "[1,0,0,0]";
        let four = format!("[{row},{row},{row},{row}]");
        assert!(matrix4(&four).is_some());
        for text in [
            format!("[{row},{row},{row}]"),
            format!("[{row},{row},{row},{row},{row}]"),
            format!("[{row},{row},{row},[1,0,0]]"),
            format!("[{row},{row},{row},[1,0,0,0,0]]"),
            format!("[{row},{row},{row},{row}]x"),
            format!("[{row},{row},{row},{row},]"),
            "[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1.]]".into(),
            "[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,.5]]".into(),
            "[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,01]]".into(),
            "[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,+1]]".into(),
            "[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1e]]".into(),
            "[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,inf]]".into(),
            "[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,NaN]]".into(),
            "[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1e400]]".into(),
            "[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,\"1\"]]".into(),
            "[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,null]]".into(),
            "{\"position\":[1,2,3]}".into(),
            String::new(),
        ] {
            assert_eq!(matrix4(&text), None, "{text}");
        }
    }

    #[test]
    fn eight_digits_are_read_as_a_loop_reads_them() {
        let by_loop = |text: &[u8; 8]| {
            text.iter()
                .try_fold(0u64, |v, &b| b.is_ascii_digit().then(|| v * 10 + u64::from(b - b'0')))
        };
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        for i in 0..200_000u64 {
            // Digits throughout, then one byte anything (every value at every place).
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let mut text = [0u8; 8];
            for (k, b) in text.iter_mut().enumerate() {
                *b = b'0' + ((state >> (k * 5)) % 10) as u8;
            }
            if i % 2 == 1 {
                text[(i / 2 % 8) as usize] = (i / 16 % 256) as u8;
            }
            assert_eq!(eight_digits(u64::from_le_bytes(text)), by_loop(&text), "{text:?}");
        }
        assert_eq!(eight_digits(u64::from_le_bytes(*b"12345678")), Some(12_345_678));
        assert_eq!(eight_digits(u64::from_le_bytes(*b"99999999")), Some(99_999_999));
    }

    #[test]
    fn only_a_plain_array_of_numbers_is_a_row() {
        assert_eq!(numbers(" [ ] ", 6), Some(vec![]));
        assert_eq!(numbers("[1, -0.5e1 ,2]", 6), Some(vec![1.0, -5.0, 2.0]));
        for text in [
            "",
            "[",
            "]",
            "[1",
            "[1,]",
            "[,1]",
            "[1,,2]",
            "[1 2]",
            "[1]]",
            "[[1]]",
            "[1]x",
            "[1.]",
            "[.5]",
            "[01]",
            "[+1]",
            "[1e]",
            "[inf]",
            "[NaN]",
            "[1e400]",
            "[\"1\"]",
            "[null]",
            "[true]",
            "1",
            "{\"q\":[1]}",
        ] {
            assert_eq!(numbers(text, 6), None, "{text}");
        }
    }
}
