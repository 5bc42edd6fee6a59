//! JSON read directly for what batches send by the ten thousand: a target's 4×4 matrix. serde
//! reads each number through its state machine (about 480 instructions each, 16 a target);
//! this reader takes the matrix's plain shape only, RFC 8259's number grammar exactly, and
//! each number's digits to the standard library's correctly rounded parse (Eisel–Lemire),
//! which gives the same double as serde_json's `float_roundtrip` parse (the tests compare
//! the two). Anything
//! else (another shape, a number out of range, a comment) is `None`, and serde reads it,
//! with its messages.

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

struct Reader<'a> {
    text: &'a str,
    at: usize,
}

impl Reader<'_> {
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
        let bytes = &self.text.as_bytes()[self.at..];
        let digits_from = |mut i: usize| {
            while bytes.get(i).is_some_and(u8::is_ascii_digit) {
                i += 1;
            }
            i
        };
        let mut i = usize::from(bytes.first() == Some(&b'-'));
        i = match bytes.get(i) {
            Some(b'0') => i + 1,
            Some(b'1'..=b'9') => digits_from(i + 1),
            _ => return None,
        };
        if bytes.get(i) == Some(&b'.') {
            let end = digits_from(i + 1);
            if end == i + 1 {
                return None;
            }
            i = end;
        }
        if matches!(bytes.get(i), Some(b'e' | b'E')) {
            let start = i + 1 + usize::from(matches!(bytes.get(i + 1), Some(b'+' | b'-')));
            i = digits_from(start);
            if i == start {
                return None;
            }
        }
        // The slice is ASCII, so on character boundaries.
        let value: f64 = self.text[self.at..self.at + i].parse().ok()?;
        self.at += i;
        value.is_finite().then_some(value)
    }
}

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

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(4096))]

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
}
