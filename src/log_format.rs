//! The JSON log's lines, written directly: the same objects as `tracing_subscriber`'s JSON
//! format with the event's fields flattened and the current span (`.json().flatten_event(true)
//! .with_current_span(true).with_span_list(false)`), at a fraction of the cost.
//!
//! That format sends every line through serde_json into an `io::Write` adaptor over the line's
//! `String`, which checks each piece it is given for UTF-8 (about 35 pieces a line), and
//! formats each `Debug` field into a `String` of its own first. For the access log's line,
//! written once per request, that came to about 25,000 instructions, 40% of a `GET /healthz`.
//! Here each piece is escaped as it is written, straight into the line, and the timestamp is
//! written in one piece ([`UtcMicros`]).
//!
//! One difference, in spans with several fields: their fields are written in the order they
//! were recorded, where `tracing_subscriber` sorts them by name (it reads them back into a
//! map), and a field recorded twice appears twice. The server's one span (`request`) has one
//! field.

use std::cell::RefCell;
use std::fmt::{self, Write};

use tracing::field::{Field, Visit};
use tracing::{Event, Subscriber};
use tracing_log::NormalizeEvent;
use tracing_subscriber::field::RecordFields;
use tracing_subscriber::fmt::format::Writer;
use tracing_subscriber::fmt::time::{FormatTime, SystemTime};
use tracing_subscriber::fmt::{FmtContext, FormatEvent, FormatFields, FormattedFields};
use tracing_subscriber::registry::LookupSpan;

use crate::api::word::first_json_escape;

/// An event as one JSON object on a line: `timestamp`, `level`, the event's fields, `target`,
/// and `span` (the current span's fields and its `name`) when there is one.
#[derive(Debug, Default, Clone, Copy)]
pub struct JsonLine<T = UtcMicros> {
    timer: T,
}

impl<T> JsonLine<T> {
    /// Lines whose `timestamp` is written by `timer`.
    pub fn with_timer(timer: T) -> Self {
        JsonLine { timer }
    }
}

impl<S, T> FormatEvent<S, JsonSpanFields> for JsonLine<T>
where
    S: Subscriber + for<'a> LookupSpan<'a>,
    T: FormatTime,
{
    fn format_event(
        &self,
        ctx: &FmtContext<'_, S, JsonSpanFields>,
        mut writer: Writer<'_>,
        event: &Event<'_>,
    ) -> fmt::Result {
        // The line is put together in a `String` of this thread's (pushes to it inline) and
        // handed to `writer` whole: each call on `writer` is a dynamic one.
        thread_local! {
            static LINE: RefCell<String> = const { RefCell::new(String::new()) };
        }
        LINE.with(|line| match line.try_borrow_mut() {
            Ok(mut line) => {
                line.clear();
                let result = self.line(ctx, &mut line, event).and_then(|()| writer.write_str(&line));
                // A rare long line does not keep its memory on the thread.
                if line.capacity() > 64 << 10 {
                    *line = String::new();
                }
                result
            }
            // The thread is already writing a line: a value whose formatting logs, where the
            // dispatcher lets that event through (`tracing`'s own drops it).
            Err(_) => {
                let mut line = String::new();
                self.line(ctx, &mut line, event)?;
                writer.write_str(&line)
            }
        })
    }
}

impl<T: FormatTime> JsonLine<T> {
    /// Writes `event`'s line into `line`.
    fn line<S>(&self, ctx: &FmtContext<'_, S, JsonSpanFields>, line: &mut String, event: &Event<'_>) -> fmt::Result
    where
        S: Subscriber + for<'a> LookupSpan<'a>,
    {
        // Events from the `log` crate carry their own level and target.
        let normalized = event.normalized_metadata();
        let meta = normalized.as_ref().unwrap_or_else(|| event.metadata());
        line.push_str("{\"timestamp\":\"");
        let at = line.len();
        self.timer.format_time(&mut Writer::new(line))?;
        if first_json_escape(&line.as_bytes()[at..]).is_some() {
            let timestamp = line.split_off(at);
            escaped(line, &timestamp);
        }
        line.push_str("\",\"level\":\"");
        line.push_str(meta.level().as_str());
        line.push('"');
        let mut fields = FieldWriter::new(line, ",\"", false);
        event.record(&mut fields);
        fields.result?;
        line.push_str(",\"target\":");
        string(line, meta.target());
        let span = event
            .parent()
            .and_then(|id| ctx.span(id))
            .or_else(|| ctx.lookup_current());
        if let Some(span) = span {
            line.push_str(",\"span\":{");
            let extensions = span.extensions();
            // Written by `JsonSpanFields`: `{…}`, or `{}` for none.
            if let Some(recorded) = extensions.get::<FormattedFields<JsonSpanFields>>() {
                let inner = recorded
                    .fields
                    .get(1..recorded.fields.len().saturating_sub(1))
                    .unwrap_or("");
                if !inner.is_empty() {
                    line.push_str(inner);
                    line.push(',');
                }
            }
            line.push_str("\"name\":");
            string(line, span.metadata().name());
            line.push('}');
        }
        line.push_str("}\n");
        Ok(())
    }
}

/// The time now as `tracing_subscriber`'s `SystemTime` writes it (RFC 3339 in UTC, to the
/// microsecond: `2026-12-24T13:28:38.821045Z`), in one piece: its formatter writes each of
/// the seven numbers through `fmt`'s padding, about 1,300 instructions a line.
#[derive(Debug, Default, Clone, Copy)]
pub struct UtcMicros;

impl FormatTime for UtcMicros {
    fn format_time(&self, w: &mut Writer<'_>) -> fmt::Result {
        let now = std::time::SystemTime::now();
        match now
            .duration_since(std::time::UNIX_EPOCH)
            .ok()
            .and_then(|since| rfc3339_micros(since.as_secs(), since.subsec_micros()))
        {
            Some(text) => w.write_str(std::str::from_utf8(&text).map_err(|_| fmt::Error)?),
            // A clock before 1970 or after 9999: as the crate writes it.
            None => SystemTime.format_time(w),
        }
    }
}

/// `seconds` after the Unix epoch and `micros` more as `YYYY-MM-DDTHH:MM:SS.ffffffZ`, or
/// `None` past the year 9999.
fn rfc3339_micros(seconds: u64, micros: u32) -> Option<[u8; 27]> {
    let (days, time) = (seconds / 86_400, seconds % 86_400);
    let (year, month, day) = civil_from_days(days);
    if year > 9999 {
        return None;
    }
    let mut text = *b"0000-00-00T00:00:00.000000Z";
    let mut put = |at: usize, value: u64, width: usize| {
        let mut value = value;
        for i in (at..at + width).rev() {
            text[i] = b'0' + (value % 10) as u8;
            value /= 10;
        }
    };
    put(0, year, 4);
    put(5, month, 2);
    put(8, day, 2);
    put(11, time / 3600, 2);
    put(14, time / 60 % 60, 2);
    put(17, time % 60, 2);
    put(20, u64::from(micros), 6);
    Some(text)
}

/// The proleptic Gregorian year, month and day of `days` after 1970-01-01 (Hinnant's
/// `civil_from_days`, with years counted from March so that the leap day comes last).
fn civil_from_days(days: u64) -> (u64, u64, u64) {
    let z = days + 719_468;
    let era = z / 146_097;
    let day_of_era = z % 146_097;
    let year_of_era = (day_of_era - day_of_era / 1460 + day_of_era / 36_524 - day_of_era / 146_096) / 365;
    let day_of_year = day_of_era - (365 * year_of_era + year_of_era / 4 - year_of_era / 100);
    let march_month = (5 * day_of_year + 2) / 153;
    let day = day_of_year - (153 * march_month + 2) / 5 + 1;
    let month = if march_month < 10 {
        march_month + 3
    } else {
        march_month - 9
    };
    let year = year_of_era + era * 400 + u64::from(month <= 2);
    (year, month, day)
}

/// A span's fields as a JSON object, `{"key":value,…}`, kept for [`JsonLine`] to copy into
/// the lines logged inside the span.
#[derive(Debug, Default, Clone, Copy)]
pub struct JsonSpanFields;

impl<'writer> FormatFields<'writer> for JsonSpanFields {
    fn format_fields<R: RecordFields>(&self, mut writer: Writer<'writer>, fields: R) -> fmt::Result {
        // Room for a request's id without growing.
        let mut object = String::with_capacity(48);
        object.push('{');
        let mut visitor = FieldWriter::new(&mut object, "\"", true);
        fields.record(&mut visitor);
        visitor.result?;
        object.push('}');
        writer.write_str(&object)
    }

    fn add_fields(
        &self,
        current: &'writer mut FormattedFields<Self>,
        fields: &tracing::span::Record<'_>,
    ) -> fmt::Result {
        if current.fields.len() < 2 {
            current.fields.clear();
            return self.format_fields(current.as_writer(), fields);
        }
        // Reopen the object: drop its `}`, and add the new fields after the old.
        current.fields.pop();
        let separator = if current.fields.len() > 1 { ",\"" } else { "\"" };
        let mut visitor = FieldWriter::new(&mut current.fields, separator, true);
        fields.record(&mut visitor);
        let result = visitor.result;
        current.fields.push('}');
        result
    }
}

/// Writes each field it visits as `,"name":value` (the first one's separator, with the
/// name's opening quote, as given).
///
/// As `tracing_subscriber` does, an event's fields are all written under their own names;
/// a span's skip `log.*` (the metadata of `log` records) and lose a leading `r#`, and its
/// bytes are an array of numbers rather than hex.
struct FieldWriter<'a> {
    out: &'a mut String,
    separator: &'static str,
    span: bool,
    /// A `Debug` value's error, after which nothing more is written.
    result: fmt::Result,
}

impl<'a> FieldWriter<'a> {
    /// Fields written into `out`, the first after `separator`; a span's when `span`.
    fn new(out: &'a mut String, separator: &'static str, span: bool) -> Self {
        FieldWriter {
            out,
            separator,
            span,
            result: Ok(()),
        }
    }

    /// Writes the separator and `"name":`, or returns `false` when the field is skipped.
    fn key(&mut self, field: &Field) -> bool {
        let mut name = field.name();
        if self.span {
            if name.starts_with("log.") {
                return false;
            }
            name = name.strip_prefix("r#").unwrap_or(name);
        }
        if self.result.is_err() {
            return false;
        }
        self.out.push_str(self.separator);
        escaped(self.out, name);
        self.out.push_str("\":");
        self.separator = ",\"";
        true
    }
}

impl Visit for FieldWriter<'_> {
    fn record_str(&mut self, field: &Field, value: &str) {
        if self.key(field) {
            string(self.out, value);
        }
    }

    fn record_debug(&mut self, field: &Field, value: &dyn fmt::Debug) {
        if self.key(field) {
            self.out.push('"');
            self.result = write!(Escaping(self.out), "{value:?}");
            self.out.push('"');
        }
    }

    fn record_u64(&mut self, field: &Field, value: u64) {
        if self.key(field) {
            self.out.push_str(itoa::Buffer::new().format(value));
        }
    }

    fn record_i64(&mut self, field: &Field, value: i64) {
        if self.key(field) {
            self.out.push_str(itoa::Buffer::new().format(value));
        }
    }

    fn record_bool(&mut self, field: &Field, value: bool) {
        if self.key(field) {
            self.out.push_str(if value { "true" } else { "false" });
        }
    }

    fn record_f64(&mut self, field: &Field, value: f64) {
        if self.key(field) {
            // serde_json's number (shortest round trip), `null` when not finite.
            match serde_json::to_string(&value) {
                Ok(text) => self.out.push_str(&text),
                Err(_) => self.result = Err(fmt::Error),
            }
        }
    }

    fn record_bytes(&mut self, field: &Field, value: &[u8]) {
        if !self.span {
            // An event's bytes are written as `tracing` formats them by default.
            return self.record_debug(field, &HexBytes(value));
        }
        if self.key(field) {
            self.out.push('[');
            for (i, byte) in value.iter().enumerate() {
                if i > 0 {
                    self.out.push(',');
                }
                self.out.push_str(itoa::Buffer::new().format(*byte));
            }
            self.out.push(']');
        }
    }
}

/// `tracing`'s default formatting of a bytes field: `[00 ff …]`.
struct HexBytes<'a>(&'a [u8]);

impl fmt::Debug for HexBytes<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_char('[')?;
        for (i, byte) in self.0.iter().enumerate() {
            let separator = if i > 0 { " " } else { "" };
            write!(f, "{separator}{byte:02x}")?;
        }
        f.write_char(']')
    }
}

/// `s` as a JSON string, escaped as serde_json escapes it.
fn string(out: &mut String, s: &str) {
    out.push('"');
    escaped(out, s);
    out.push('"');
}

/// Appends `s` with a quote, a backslash and the control characters escaped as serde_json
/// escapes them (`\n`, `\t`, …, else `\u00XX`); runs without one are copied whole.
fn escaped(out: &mut String, mut s: &str) {
    while let Some(at) = first_json_escape(s.as_bytes()) {
        // The bytes before `at` end a character: the escaped ones are ASCII.
        out.push_str(&s[..at]);
        let byte = s.as_bytes()[at];
        match byte {
            b'"' => out.push_str("\\\""),
            b'\\' => out.push_str("\\\\"),
            b'\n' => out.push_str("\\n"),
            b'\t' => out.push_str("\\t"),
            b'\r' => out.push_str("\\r"),
            0x08 => out.push_str("\\b"),
            0x0c => out.push_str("\\f"),
            _ => {
                const HEX: &[u8; 16] = b"0123456789abcdef";
                out.push_str("\\u00");
                out.push(char::from(HEX[usize::from(byte >> 4)]));
                out.push(char::from(HEX[usize::from(byte & 0xf)]));
            }
        }
        s = &s[at + 1..];
    }
    out.push_str(s);
}

/// A writer that escapes what it is given, for formatting a value straight into a line.
struct Escaping<'a>(&'a mut String);

impl Write for Escaping<'_> {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        escaped(self.0, s);
        Ok(())
    }
}

/// A log written into memory, for tests of what is logged.
#[cfg(test)]
#[derive(Clone, Default)]
pub(crate) struct Captured(std::sync::Arc<std::sync::Mutex<Vec<u8>>>);

#[cfg(test)]
impl std::io::Write for Captured {
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(bytes);
        Ok(bytes.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[cfg(test)]
impl Captured {
    /// What has been written so far.
    pub(crate) fn text(&self) -> String {
        String::from_utf8(self.0.lock().unwrap().clone()).unwrap()
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;
    use tracing::subscriber::with_default;

    use super::*;

    struct FixedTime;

    impl FormatTime for FixedTime {
        fn format_time(&self, w: &mut Writer<'_>) -> fmt::Result {
            w.write_str("2026-12-24T13:28:38.821045Z")
        }
    }

    /// What `log` writes through `tracing_subscriber`'s JSON format, and through ours.
    fn both(log: impl Fn()) -> (String, String) {
        let reference = Captured::default();
        let writer = reference.clone();
        let subscriber = tracing_subscriber::fmt()
            .json()
            .flatten_event(true)
            .with_current_span(true)
            .with_span_list(false)
            .with_timer(FixedTime)
            .with_max_level(tracing::Level::TRACE)
            .with_writer(move || writer.clone())
            .finish();
        with_default(subscriber, &log);
        let ours = Captured::default();
        let writer = ours.clone();
        let subscriber = tracing_subscriber::fmt()
            .fmt_fields(JsonSpanFields)
            .event_format(JsonLine::with_timer(FixedTime))
            .with_max_level(tracing::Level::TRACE)
            .with_writer(move || writer.clone())
            .finish();
        with_default(subscriber, &log);
        (reference.text(), ours.text())
    }

    #[derive(Debug)]
    #[allow(dead_code)] // Read by its `Debug`.
    struct Shape {
        name: &'static str,
        sizes: [u8; 2],
    }

    #[test]
    fn lines_are_those_of_tracing_subscribers_json_format() {
        let error = std::io::Error::other("disk \"full\"\n");
        let (reference, ours) = both(|| {
            tracing::info!("answered");
            tracing::info!(
                target: "urdfkin::access",
                method = %"GET",
                path = "/robots/a\"b\\c\u{1}\u{1f}\u{7f}é😀\n\t\r\u{8}\u{c}",
                status = 200u64,
                latency_us = 52u64,
                delta = -7i64,
                minimum = i64::MIN,
                maximum = u64::MAX,
                ok = true,
                ratio = 1.5f64,
                huge = 1e300f64,
                nothing = f64::NAN,
                wide = 1u128 << 100,
                shape = ?Shape { name: "a\"b", sizes: [1, 2] },
                quoted = ?"a\"b",
                error = &error as &(dyn std::error::Error + 'static),
                bytes = &b"\x00\xffab"[..],
                r#type = "raw",
                "answered {} of {}", 3, "4\"",
            );
            tracing::warn!(robot = "cobot", "over the budget");
            tracing::error!("cannot start");
            tracing::debug!(x = 1u64);
            tracing::trace!("");
            let request = tracing::info_span!("request", request_id = %"lb-2");
            request.in_scope(|| {
                tracing::error!(panic = "boom", "handler panicked");
                let inner = tracing::info_span!("inner", a = 1u64, b = "two\"", r#c = true);
                inner.in_scope(|| tracing::info!("inside both"));
            });
            tracing::info!(parent: &request, "with an explicit parent");
            let empty = tracing::info_span!("empty");
            empty.in_scope(|| tracing::info!("in a span without fields"));
            let bytes = tracing::info_span!("bytes", data = &b"ab"[..]);
            bytes.in_scope(|| tracing::info!("in a span with bytes"));
            let later = tracing::info_span!("later", a = 1u64, b = tracing::field::Empty);
            later.record("b", "recorded later");
            later.in_scope(|| tracing::info!("after a record"));
            let unset = tracing::info_span!("unset", a = tracing::field::Empty);
            unset.record("a", 5u64);
            unset.in_scope(|| tracing::info!("after the only record"));
        });
        assert_eq!(reference.lines().count(), 13, "{reference}");
        for (r, o) in reference.lines().zip(ours.lines()) {
            assert_eq!(o, r);
        }
        assert_eq!(ours, reference);
    }

    /// A value that logs while it is formatted.
    struct Logs;

    impl fmt::Debug for Logs {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            tracing::info!(inner = "yes", "while formatting");
            f.write_str("logged")
        }
    }

    #[test]
    fn a_value_that_logs_while_formatted_is_written_as_before() {
        // (`tracing` drops the inner event: its dispatcher is busy with the outer one.)
        let (reference, ours) = both(|| tracing::warn!(value = ?Logs, "outer"));
        assert!(ours.contains(r#""value":"logged""#), "{ours}");
        assert_eq!(ours, reference);
    }

    #[test]
    fn log_records_keep_their_level_and_target() {
        let (reference, ours) = both(|| {
            let pools = 3;
            tracing_log::format_trace(
                &log::Record::builder()
                    .args(format_args!("pool {pools} exhausted"))
                    .level(log::Level::Warn)
                    .target("r2d2")
                    .module_path_static(Some("r2d2::pool"))
                    .file_static(Some("src/pool.rs"))
                    .line(Some(42))
                    .build(),
            )
            .unwrap();
        });
        assert!(
            ours.contains("\"target\":\"r2d2\"") && ours.contains("\"level\":\"WARN\""),
            "{ours}"
        );
        assert_eq!(ours, reference);
    }

    #[test]
    fn a_spans_fields_are_in_the_order_recorded() {
        let (reference, ours) = both(|| {
            let span = tracing::info_span!("request", z = 1u64, a = 2u64);
            span.in_scope(|| tracing::info!("x"));
        });
        assert!(
            reference.contains(r#""span":{"a":2,"z":1,"name":"request"}"#),
            "{reference}"
        );
        assert!(ours.contains(r#""span":{"z":1,"a":2,"name":"request"}"#), "{ours}");
    }

    /// Year, month and day of `days` after 1970-01-01, counted a day at a time.
    fn civil_by_counting(mut days: u64) -> (u64, u64, u64) {
        let leap = |y: u64| (y.is_multiple_of(4) && !y.is_multiple_of(100)) || y.is_multiple_of(400);
        let mut year = 1970;
        loop {
            let length = if leap(year) { 366 } else { 365 };
            if days < length {
                break;
            }
            days -= length;
            year += 1;
        }
        let lengths = [
            31,
            if leap(year) { 29 } else { 28 },
            31,
            30,
            31,
            30,
            31,
            31,
            30,
            31,
            30,
            31,
        ];
        let mut month = 0;
        while days >= lengths[month] {
            days -= lengths[month];
            month += 1;
        }
        (year, month as u64 + 1, days + 1)
    }

    #[test]
    fn dates_are_those_counted_a_day_at_a_time() {
        // Every day from 1970 to 2500: leap years, centuries and 2000 among them.
        let mut counted = (1970, 1, 1);
        for days in 0..(530 * 366) {
            if days > 0 {
                let (y, m, d) = counted;
                let next = civil_by_counting(days);
                assert!(next > (y, m, d), "{days}");
                counted = next;
            }
            assert_eq!(civil_from_days(days), counted, "{days} days");
        }
        let text = |s, us| String::from_utf8(rfc3339_micros(s, us).unwrap().to_vec()).unwrap();
        assert_eq!(text(0, 0), "1970-01-01T00:00:00.000000Z");
        assert_eq!(text(951_782_400 + 86_399, 999_999), "2000-02-29T23:59:59.999999Z");
        assert_eq!(text(1_798_118_918, 821_045), "2026-12-24T13:28:38.821045Z");
        assert_eq!(text(253_402_300_799, 7), "9999-12-31T23:59:59.000007Z");
        assert_eq!(rfc3339_micros(253_402_300_800, 0), None, "the year 10000");
    }

    #[test]
    fn the_time_now_is_written_as_tracing_subscriber_writes_it() {
        // The two clocks are read a moment apart: compared to the second, retried when a
        // second turns between them.
        for _ in 0..5 {
            let (mut ours, mut reference) = (String::new(), String::new());
            UtcMicros.format_time(&mut Writer::new(&mut ours)).unwrap();
            SystemTime.format_time(&mut Writer::new(&mut reference)).unwrap();
            assert_eq!(ours.len(), reference.len(), "{ours} {reference}");
            if ours[..19] == reference[..19] {
                assert!(ours[19..].starts_with('.') && ours.ends_with('Z'), "{ours}");
                return;
            }
        }
        panic!("the seconds never agreed");
    }

    proptest! {
        #[test]
        fn strings_are_those_of_serde_json(text in any::<String>(), ascii in "[\\x00-\\x7f]{0,40}") {
            for s in [text.as_str(), ascii.as_str()] {
                let mut ours = String::new();
                string(&mut ours, s);
                prop_assert_eq!(ours, serde_json::to_string(s).unwrap());
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]

        #[test]
        fn any_text_is_escaped_as_serde_json_escapes_it(text in any::<String>(), id in "[\\x00-\\x7f]{0,12}") {
            let (reference, ours) = both(|| {
                let span = tracing::info_span!("request", request_id = %id);
                span.in_scope(|| {
                    tracing::info!(path = text.as_str(), shown = %text, debugged = ?text, "{text}");
                });
            });
            prop_assert_eq!(ours, reference);
        }
    }
}
