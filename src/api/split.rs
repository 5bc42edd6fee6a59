//! A structural split of a large batch body: where its array of entries (`targets`) is, and
//! where each entry starts and ends, found without reading a number. serde reads every digit
//! of a 3 MB body on one thread to find the same boundaries; this scan looks only at brackets
//! and quotes, a word at a time, and leaves each entry to be read on the batch threads.
//!
//! The scan validates nothing it does not need: it gives up (`None`) on anything but a plain
//! object whose field is an array of arrays and objects, and the caller then parses the body
//! whole, as before. What it passes over (numbers, the entries' insides, the other fields) is
//! read by serde afterwards, so a body that is not JSON is still refused by serde's parse.

use std::ops::Range;

use super::word::{zero_bytes, ONES};

/// The array of a body's batch field and its entries.
#[derive(Debug, PartialEq, Eq)]
pub struct Split {
    /// The array's bytes, brackets included.
    pub array: Range<usize>,
    /// Each entry's bytes, without the whitespace around it.
    pub entries: Vec<Range<usize>>,
}

/// Whether `b` is one of `[ ] { } "`. Under the mask 0xD9 the four brackets are all 0x59
/// (they differ in bits 1, 2 and 5), which only `Y`, `_`, `y` and DEL share: none of them
/// may stand outside a string in JSON.
#[inline]
fn maybe_structural(b: u8) -> bool {
    b & 0xD9 == 0x59 || b == b'"'
}

/// The index of the first byte from `i` that may be structural (see [`maybe_structural`]).
fn next_structural(b: &[u8], mut i: usize) -> Option<usize> {
    while let Some(word) = b.get(i..i + 8) {
        let w = u64::from_le_bytes(word.try_into().ok()?);
        let m = zero_bytes((w & (0xD9 * ONES)) ^ (0x59 * ONES)) | zero_bytes(w ^ (u64::from(b'"') * ONES));
        if m != 0 {
            return Some(i + (m.trailing_zeros() / 8) as usize);
        }
        i += 8;
    }
    (i..b.len()).find(|&k| maybe_structural(b[k]))
}

fn skip_whitespace(b: &[u8], mut i: usize) -> usize {
    while i < b.len() && matches!(b[i], b' ' | b'\t' | b'\n' | b'\r') {
        i += 1;
    }
    i
}

/// The end (past the closing quote) of the string opening at `i`.
fn string_end(b: &[u8], i: usize) -> Option<usize> {
    let mut k = i + 1;
    loop {
        k += memchr::memchr2(b'"', b'\\', b.get(k..)?)?;
        if b[k] == b'"' {
            return Some(k + 1);
        }
        k += 2;
    }
}

/// The end of the array or object opening at `i` (brackets are counted, not matched: a
/// `[` closed by `}` is left to serde).
fn nested_end(b: &[u8], i: usize) -> Option<usize> {
    let mut depth = 0usize;
    let mut k = i;
    loop {
        k = next_structural(b, k)?;
        match b[k] {
            b'[' | b'{' => {
                depth += 1;
                k += 1;
            }
            b']' | b'}' => {
                depth -= 1;
                k += 1;
                if depth == 0 {
                    return Some(k);
                }
            }
            b'"' => k = string_end(b, k)?,
            _ => return None,
        }
    }
}

/// The end of the value starting at `i` (a scalar ends at the first delimiter).
fn value_end(b: &[u8], i: usize) -> Option<usize> {
    match b.get(i)? {
        b'[' | b'{' => nested_end(b, i),
        b'"' => string_end(b, i),
        _ => {
            let len = b[i..]
                .iter()
                .position(|c| matches!(c, b',' | b']' | b'}' | b' ' | b'\t' | b'\n' | b'\r'))
                .unwrap_or(b.len() - i);
            (len > 0).then_some(i + len)
        }
    }
}

/// The entries of the array opening at `i`, and the array's end.
fn entries(b: &[u8], i: usize) -> Option<(Vec<Range<usize>>, usize)> {
    let mut entries = Vec::new();
    let mut k = skip_whitespace(b, i + 1);
    if b.get(k) == Some(&b']') {
        return Some((entries, k + 1));
    }
    loop {
        if !matches!(b.get(k)?, b'[' | b'{') {
            return None;
        }
        let end = nested_end(b, k)?;
        entries.push(k..end);
        k = skip_whitespace(b, end);
        match b.get(k)? {
            b',' => k = skip_whitespace(b, k + 1),
            b']' => return Some((entries, k + 1)),
            _ => return None,
        }
    }
}

/// The array that the top-level object `body` has as `field`, and its entries; `None` unless
/// `body` is an object with `field` once (its keys written without escapes) whose value is an
/// array of arrays and objects.
pub fn split_array_field(body: &[u8], field: &str) -> Option<Split> {
    let mut k = skip_whitespace(body, 0);
    if body.get(k) != Some(&b'{') {
        return None;
    }
    k = skip_whitespace(body, k + 1);
    let mut found = None;
    if body.get(k) == Some(&b'}') {
        return None;
    }
    loop {
        if body.get(k) != Some(&b'"') {
            return None;
        }
        let key_end = string_end(body, k)?;
        let key = &body[k + 1..key_end - 1];
        if key.contains(&b'\\') {
            return None;
        }
        k = skip_whitespace(body, key_end);
        if body.get(k) != Some(&b':') {
            return None;
        }
        k = skip_whitespace(body, k + 1);
        if key == field.as_bytes() {
            if found.is_some() || body.get(k) != Some(&b'[') {
                return None;
            }
            let (entries, end) = entries(body, k)?;
            found = Some(Split { array: k..end, entries });
            k = end;
        } else {
            k = value_end(body, k)?;
        }
        k = skip_whitespace(body, k);
        match body.get(k)? {
            b',' => k = skip_whitespace(body, k + 1),
            b'}' => break,
            _ => return None,
        }
    }
    (skip_whitespace(body, k + 1) == body.len()).then_some(())?;
    found
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;
    use serde_json::{json, Value};

    use super::*;

    fn texts<'a>(body: &'a str, split: &Split) -> Vec<&'a str> {
        split.entries.iter().map(|r| &body[r.clone()]).collect()
    }

    #[test]
    fn entries_are_found_around_strings_nesting_and_whitespace() {
        let body = r#" { "robot": "a]\"}[{", "targets" : [ [[1,2],[3,4]] ,{"position":[1,2,3],"k":"]}"} ,
            [ ] ], "details": false, "n": -1.5e3, "x": null } "#;
        let split = split_array_field(body.as_bytes(), "targets").unwrap();
        assert_eq!(
            texts(body, &split),
            ["[[1,2],[3,4]]", r#"{"position":[1,2,3],"k":"]}"}"#, "[ ]"]
        );
        assert!(body[split.array.clone()].starts_with("[ [[1,2]") && body[split.array].ends_with("] ]"));
        let empty = r#"{"targets":[]}"#;
        assert!(split_array_field(empty.as_bytes(), "targets")
            .unwrap()
            .entries
            .is_empty());
    }

    #[test]
    fn anything_else_is_left_to_serde() {
        for body in [
            "",
            "[]",
            "{}",
            r#"{"target": [[1]]}"#,
            r#"{"targets": 5}"#,
            r#"{"targets": [5]}"#,
            r#"{"targets": [[1], "a"]}"#,
            r#"{"targets": [[1]], "targets": [[2]]}"#,
            r#"{"targ\u0065ts": [[1]]}"#,
            r#"{"targets": [[1]]"#,
            r#"{"targets": [[1]} "#,
            r#"{"targets": [[1]]} x"#,
            r#"{"targets": [[1]] "a": 1}"#,
            r#"{"targets": [[1] [2]]}"#,
            r#"{"targets": [["unterminated]]}"#,
            r#"{"a": , "targets": [[1]]}"#,
            "\u{feff}{\"targets\": [[1]]}",
            r#"{"targets": [[Y]]}"#,
        ] {
            assert_eq!(split_array_field(body.as_bytes(), "targets"), None, "{body}");
        }
    }

    /// Any JSON value: scalars, arrays and objects, with strings full of brackets, quotes
    /// and escapes.
    fn a_value() -> impl Strategy<Value = Value> {
        let leaf = prop_oneof![
            Just(Value::Null),
            any::<bool>().prop_map(Value::from),
            any::<f64>()
                .prop_filter("finite", |v| v.is_finite())
                .prop_map(Value::from),
            any::<i64>().prop_map(Value::from),
            "[\\[\\]{}\"\\\\a-z ,:é\u{1}]{0,8}".prop_map(Value::from),
        ];
        leaf.prop_recursive(4, 32, 6, |inner| {
            prop_oneof![
                prop::collection::vec(inner.clone(), 0..6).prop_map(Value::from),
                prop::collection::btree_map("[\\[\\]{}\"a-z]{0,5}", inner, 0..5)
                    .prop_map(|m| Value::Object(m.into_iter().collect())),
            ]
        })
    }

    fn an_entry() -> impl Strategy<Value = Value> {
        a_value().prop_map(|v| match v {
            Value::Array(_) | Value::Object(_) => v,
            scalar => json!([scalar]),
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2_000))]

        /// On any object with an array of arrays and objects, written compactly or pretty,
        /// the entries are serde's, and the body without them is serde's object without them.
        #[test]
        fn the_split_is_serdes(
            entries in prop::collection::vec(an_entry(), 0..6),
            // Keys written with escapes are left to serde; any other goes.
            others in prop::collection::btree_map("[a-z\\[\\]{}:, é]{1,6}", a_value(), 0..4),
            pretty in any::<bool>(),
        ) {
            let mut object: serde_json::Map<String, Value> = others.into_iter().filter(|(k, _)| k != "targets").collect();
            object.insert("targets".into(), Value::from(entries.clone()));
            let object = Value::Object(object);
            let body = if pretty { serde_json::to_string_pretty(&object) } else { serde_json::to_string(&object) }.unwrap();
            let split = split_array_field(body.as_bytes(), "targets").expect("a plain object");
            // Compared with serde's reading of the body, which the split must agree with
            // (not with `object`, whose floats went through a text and back).
            let mut expected: Value = serde_json::from_str(&body).unwrap();
            let found: Vec<Value> = texts(&body, &split).iter().map(|t| serde_json::from_str(t).unwrap()).collect();
            prop_assert_eq!(&Value::from(found), &expected["targets"]);
            prop_assert_eq!(split.entries.len(), entries.len());
            let rest = format!("{}[]{}", &body[..split.array.start], &body[split.array.end..]);
            expected["targets"] = json!([]);
            prop_assert_eq!(serde_json::from_str::<Value>(&rest).unwrap(), expected);
        }

        /// On any bytes, the scan ends without a panic, and what it finds lies in the body.
        #[test]
        fn any_bytes_are_scanned_safely(body in prop::collection::vec(prop::sample::select(b"{}[]\",:\\ ab1targets".to_vec()), 0..64)) {
            if let Some(split) = split_array_field(&body, "targets") {
                prop_assert!(split.array.end <= body.len());
                for entry in split.entries {
                    prop_assert!(split.array.start < entry.start && entry.end < split.array.end);
                }
            }
        }
    }
}
