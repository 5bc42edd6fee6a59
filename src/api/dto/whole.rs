//! Whole numbers as JSON writes them: `3`, and `3.0` too (JavaScript, MATLAB and JSON Schema
//! itself call an integral float an integer), within the field's range; `deserialize_with`
//! helpers for the integer fields of requests.

use std::fmt;

use serde::de::{self, Deserializer, Unexpected, Visitor};

/// 2^64: the first float beyond `u64`.
const TWO_POW_64: f64 = 18_446_744_073_709_551_616.0;

/// Reads a whole number `>= 0`; `expecting` says which (with its range, for the message).
struct WholeVisitor {
    expecting: &'static str,
    nullable: bool,
}

impl<'de> Visitor<'de> for WholeVisitor {
    type Value = Option<u64>;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str(self.expecting)
    }

    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Option<u64>, E> {
        Ok(Some(v))
    }

    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Option<u64>, E> {
        u64::try_from(v)
            .map(Some)
            .map_err(|_| E::invalid_value(Unexpected::Signed(v), &self))
    }

    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Option<u64>, E> {
        if v.fract() == 0.0 && (0.0..TWO_POW_64).contains(&v) {
            // Exact: an integral float below 2^64 is a u64.
            Ok(Some(v as u64))
        } else {
            Err(E::invalid_value(Unexpected::Float(v), &self))
        }
    }

    fn visit_unit<E: de::Error>(self) -> Result<Option<u64>, E> {
        if self.nullable {
            Ok(None)
        } else {
            Err(E::invalid_type(Unexpected::Unit, &self))
        }
    }
}

fn read<'de, D: Deserializer<'de>>(d: D, expecting: &'static str, nullable: bool) -> Result<Option<u64>, D::Error> {
    d.deserialize_any(WholeVisitor { expecting, nullable })
}

fn fit<E: de::Error>(v: u64, expecting: &'static str) -> Result<usize, E> {
    usize::try_from(v).map_err(|_| E::custom(format!("{v} is too large: expected {expecting}")))
}

/// `count` of `POST /exercises`.
pub fn count<'de, D: Deserializer<'de>>(d: D) -> Result<usize, D::Error> {
    const EXPECTING: &str = "a whole number from 1 to 1000";
    fit(read(d, EXPECTING, false)?.expect("not nullable"), EXPECTING)
}

macro_rules! optional_whole_fields {
    ($($(#[$doc:meta])* $name:ident: $expecting:literal;)*) => {$(
        $(#[$doc])*
        pub fn $name<'de, D: Deserializer<'de>>(d: D) -> Result<Option<usize>, D::Error> {
            read(d, $expecting, true)?.map(|v| fit(v, $expecting)).transpose()
        }
    )*};
}

optional_whole_fields! {
    /// `max_solutions` of `POST /ik`; `null` is no value.
    max_solutions_opt: "a whole number from 1 to 64";
    /// `numeric.max_iterations` of `POST /ik`; `null` is no value.
    max_iterations_opt: "a whole number from 1 to 1000";
    /// `numeric.attempts` of `POST /ik`; `null` is no value.
    attempts_opt: "a whole number from 1 to 256";
}

/// `numeric.time_budget_ms` of `POST /ik` (ms); `null` is no value.
pub fn milliseconds_opt<'de, D: Deserializer<'de>>(d: D) -> Result<Option<u64>, D::Error> {
    read(d, "a whole number of milliseconds, 1 or more", true)
}

/// `seed` of `POST /exercises`: any `u64`.
pub fn seed<'de, D: Deserializer<'de>>(d: D) -> Result<u64, D::Error> {
    Ok(read(d, "a whole number from 0 to 18446744073709551615", false)?.expect("not nullable"))
}

/// The schema of `seed`: every `u64` (no `int64` format, which would stop at 2^63 − 1).
pub fn seed_schema() -> utoipa::openapi::RefOr<utoipa::openapi::schema::Schema> {
    super::json_schema(serde_json::json!({
        "type": "integer",
        "description": "The seed: the same seed, robot, chain, kind and categories give the same set.",
        "minimum": 0,
        "maximum": u64::MAX
    }))
}

#[cfg(test)]
mod tests {
    use serde::Deserialize;

    #[derive(Debug, Deserialize)]
    struct Fields {
        #[serde(deserialize_with = "super::count")]
        count: usize,
        #[serde(default, deserialize_with = "super::attempts_opt")]
        attempts: Option<usize>,
        #[serde(default, deserialize_with = "super::seed")]
        seed: u64,
    }

    fn read(text: &str) -> Result<Fields, String> {
        serde_json::from_str(text).map_err(|e| e.to_string())
    }

    #[test]
    fn integral_floats_are_whole_numbers() {
        let f = read(r#"{"count": 3.0, "attempts": 64.0, "seed": 1e19}"#).unwrap();
        assert_eq!((f.count, f.attempts, f.seed), (3, Some(64), 10_000_000_000_000_000_000));
        let f = read(r#"{"count": 3, "attempts": null, "seed": 18446744073709551615}"#).unwrap();
        assert_eq!((f.count, f.attempts, f.seed), (3, None, u64::MAX));
        for bad in [
            r#"{"count": 3.5}"#,
            r#"{"count": -1}"#,
            r#"{"count": null}"#,
            r#"{"count": "3"}"#,
            r#"{"count": 1, "seed": 18446744073709551616}"#,
            r#"{"count": 1, "seed": -0.5}"#,
        ] {
            let e = read(bad).unwrap_err();
            assert!(e.contains("expected a whole number"), "{bad}: {e}");
        }
        assert!(read(r#"{"count": -1}"#).unwrap_err().contains("from 1 to 1000"));
    }
}
