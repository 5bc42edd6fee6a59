//! Request extractors whose rejections are problem documents like every other error, with
//! field paths and plain words instead of serde's (`q[0]: expected a number, got the string
//! "0.5"`), and hints for the usual mistakes.

use axum::body::Bytes;
use axum::extract::{FromRequest, Request};
use axum::http::{header, HeaderMap};
use serde::de::DeserializeOwned;
use std::future::Future;
use std::pin::Pin;
use std::task::{Context, Poll};
use std::time::Duration;

use futures_util::future::{ready, Either};
use futures_util::FutureExt;
use http_body::Body as _;

use super::error::{clip, ApiError};
use super::AppState;

/// How a request's body is read, set by the app as one request extension (one insert per
/// request, not one per rule): the byte limit in force (0: none; JSON's, or a route's own)
/// and how long the body may take to arrive once its headers are in.
#[derive(Debug, Clone, Copy, Default)]
pub struct BodyRules {
    pub limit: usize,
    pub timeout: Option<std::time::Duration>,
}

/// The length a request's `Content-Length` declares, if it is a number.
fn declared_length(headers: &HeaderMap) -> Option<u64> {
    headers
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok())
}

/// What a request type tells its extractor: words for an unknown field (e.g. `q` sent to
/// `/ik`), and the batch field whose entries a large body's structural split may find.
pub trait RequestHints: Sized {
    /// Extra words for an unknown field named `field`.
    fn unknown_field_hint(_field: &str) -> Option<&'static str> {
        None
    }

    /// Extra words for a value of the wrong type at `path`, `found` in the words of JSON
    /// (`an array`; `nothing` for a required field left out): an array inside `q`'s numbers
    /// is a batch sent as a single input.
    fn wrong_type_hint(_path: &str, _found: &str) -> Option<&'static str> {
        None
    }

    /// The top-level array of entries kept as text (`targets`), if the type has one.
    const BATCH_ENTRIES: Option<&'static str> = None;

    /// Where the split's entries of [`Self::BATCH_ENTRIES`] go.
    fn set_batch_entries(&mut self, _entries: crate::api::batch::Entries) {}

    /// The request read without serde, when `body` has the type's commonest shape (a single
    /// request's few fields, by [`crate::api::dto::read`]); `None` for any other body, which
    /// serde then reads. Where it is `Some`, it is what serde reads (the types' tests
    /// compare the two).
    fn read_plain(_body: &[u8]) -> Option<Self> {
        None
    }
}

/// `axum::Json` with problem-document rejections: 400 for syntax or an empty body, 422 for a
/// body that is valid JSON of the wrong shape (naming the field) or carries non-finite
/// numbers (`NaN`, `Infinity` as Python writes them, or out-of-range literals such as
/// `1e400`), 415 for a missing JSON content type, 413 when too large.
#[derive(Debug, Clone, Copy, Default)]
pub struct ApiJson<T>(pub T);

/// The request's media type, lower-cased, without parameters (borrowed from the header when
/// it is lower case already, as clients write it).
pub fn media_type(headers: &HeaderMap) -> Option<std::borrow::Cow<'_, str>> {
    let value = headers.get(header::CONTENT_TYPE)?;
    // What clients send, answered without the general path's splitting and scans.
    if value.as_bytes() == b"application/json" {
        return Some("application/json".into());
    }
    let value = value.to_str().ok()?;
    let media_type = value.split(';').next().unwrap_or("").trim();
    Some(if media_type.bytes().any(|b| b.is_ascii_uppercase()) {
        media_type.to_ascii_lowercase().into()
    } else {
        media_type.into()
    })
}

fn is_json(media_type: &str) -> bool {
    media_type == "application/json" || (media_type.starts_with("application/") && media_type.ends_with("+json"))
}

/// The 415 for a JSON endpoint, naming what was received.
fn not_json(received: Option<&str>) -> ApiError {
    let got = match received {
        None => "no content type".to_string(),
        Some(t) => format!("'{}'", clip(t, 80)),
    };
    let hint = match received {
        Some("application/x-www-form-urlencoded") => {
            " (curl -d sends that unless you add -H 'content-type: application/json')"
        }
        None => " (with curl add -H 'content-type: application/json'; with Python requests use json=…, not data=…)",
        _ => "",
    };
    ApiError::UnsupportedMediaType(format!("this endpoint accepts application/json, got {got}{hint}"))
}

/// Whether `body` has a bare `NaN` or `Infinity` token outside strings.
fn has_non_finite_token(body: &[u8]) -> bool {
    let mut in_string = false;
    let mut escaped = false;
    for (i, &b) in body.iter().enumerate() {
        if in_string {
            match (escaped, b) {
                (true, _) => escaped = false,
                (false, b'\\') => escaped = true,
                (false, b'"') => in_string = false,
                _ => {}
            }
        } else if b == b'"' {
            in_string = true;
        } else if body[i..].starts_with(b"NaN") || body[i..].starts_with(b"Infinity") {
            return true;
        }
    }
    false
}

/// serde's message without its position suffix (`… at line 1 column 11`).
fn without_position(message: &str) -> &str {
    match message.rfind(" at line ") {
        Some(i) if message[i..].contains(" column ") => &message[..i],
        _ => message,
    }
}

/// serde's position suffix alone (`line 1 column 7`), for messages that point at the text.
fn without_position_prefix(message: &str) -> &str {
    match message.rfind(" at line ") {
        Some(i) => &message[i + 4..],
        None => message,
    }
}

/// serde's name of what it expected or found, in the words of JSON.
fn json_words(what: &str) -> String {
    let what = what.trim();
    match what {
        "f64" | "f32" | "a number" | "i64" => "a number".into(),
        "u64" | "usize" | "u32" | "u16" | "u8" => "a whole number, 0 or more".into(),
        "a sequence" | "sequence" => "an array".into(),
        "a map" | "map" => "an object".into(),
        "a string" | "a borrowed string" => "a string".into(),
        "a boolean" | "bool" => "true or false".into(),
        "null" | "unit value" => "null".into(),
        _ => {
            if what.starts_with("struct ") {
                return "an object".into();
            }
            if let Some(rest) = what.strip_prefix("string ") {
                return format!("the string {rest}");
            }
            if let Some(n) = what.strip_prefix("an array of length ") {
                return format!("an array of {n} numbers");
            }
            for prefix in ["integer ", "floating point "] {
                if let Some(n) = what.strip_prefix(prefix) {
                    return format!("the number {}", n.trim_matches('`'));
                }
            }
            if let Some(b) = what.strip_prefix("boolean ") {
                return b.trim_matches('`').to_string();
            }
            what.to_string()
        }
    }
}

/// A serde data error in plain words.
fn plain_words(message: &str, hint_for: impl Fn(&str) -> Option<&'static str>) -> String {
    let message = without_position(message);
    if let Some(rest) = message.strip_prefix("invalid type: ") {
        if let Some((found, expected)) = rest.split_once(", expected ") {
            let mut out = format!("expected {}, got {}", json_words(expected), json_words(found));
            if found.trim() == "null" && json_words(expected) == "a number" {
                out.push_str(" (MATLAB's jsonencode writes NaN as null: send finite numbers only)");
            }
            return out;
        }
    }
    if let Some(rest) = message.strip_prefix("invalid value: ") {
        if let Some((found, expected)) = rest.split_once(", expected ") {
            return format!(
                "expected {}, got {}",
                json_words(expected),
                json_words(&found.replace('`', ""))
            );
        }
    }
    if let Some(rest) = message.strip_prefix("invalid length ") {
        if let Some((got, expected)) = rest.split_once(", expected ") {
            return format!("expected {}, got {got} values", json_words(expected));
        }
    }
    if let Some(rest) = message.strip_prefix("unknown field `") {
        if let Some((field, expected)) = rest.split_once('`') {
            let expected = expected.trim_start_matches(", ").replace('`', "");
            let mut out = format!("unknown field \"{}\"; {expected}", clip(field, 60));
            if let Some(hint) = hint_for(field) {
                out.push_str("; ");
                out.push_str(hint);
            }
            return out;
        }
    }
    if let Some(rest) = message.strip_prefix("unknown variant `") {
        if let Some((value, expected)) = rest.split_once('`') {
            let expected = expected.trim_start_matches(", ").replace('`', "\"");
            return format!("unknown value \"{}\"; {expected}", clip(value, 60));
        }
    }
    message.replace('`', "\"")
}

/// What a serde "invalid type" message says was found, in the words of JSON (`an array`).
fn wrong_type_found(message: &str) -> Option<String> {
    let rest = without_position(message).strip_prefix("invalid type: ")?;
    let (found, _) = rest.split_once(", expected ")?;
    Some(json_words(found))
}

/// Whether `path` is inside an element of one of the arrays `fields` (`q[0]`, `target[1][2]`).
pub fn in_element_of(path: &str, fields: &[&str]) -> bool {
    fields
        .iter()
        .any(|field| path.strip_prefix(field).is_some_and(|rest| rest.starts_with('[')))
}

/// Parses a JSON body into `T`, mapping every failure to the problem a client should see.
pub fn parse_json<T: DeserializeOwned + RequestHints>(body: &[u8]) -> Result<T, ApiError> {
    // A UTF-8 byte-order mark (PowerShell writes one) is not JSON, but means no harm.
    let body = body.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(body);
    if body.iter().all(u8::is_ascii_whitespace) {
        return Err(ApiError::EmptyBody(
            "the request body is empty; send a JSON object (with curl: -d '{…}' or --data-binary @file, \
             checking that the file exists)"
                .into(),
        ));
    }
    // serde would read a struct from an array too (field by field), with baffling messages.
    let first = body.iter().find(|b| !b.is_ascii_whitespace()).copied();
    if let Some(kind) = match first {
        Some(b'[') => Some("an array"),
        Some(b'"') => Some("a string"),
        Some(b'0'..=b'9' | b'-') => Some("a number"),
        _ => None,
    } {
        return Err(ApiError::invalid(
            "body",
            format!("expected a JSON object {{\"…\": …}}, got {kind}; the body must be a JSON object"),
        ));
    }
    if let Some(value) = T::read_plain(body) {
        return Ok(value);
    }
    // Parsed without tracking paths (they cost about as much as the parse); a body that
    // fails is parsed again, tracking them, for the message.
    if let Ok(value) = serde_json::from_slice::<T>(body) {
        return Ok(value);
    }
    let mut deserializer = serde_json::Deserializer::from_slice(body);
    let value = serde_path_to_error::deserialize::<_, T>(&mut deserializer).map_err(|e| {
        let path = e.path().to_string();
        json_error(e.inner(), &path, body, T::unknown_field_hint, T::wrong_type_hint)
    })?;
    deserializer
        .end()
        .map_err(|e| json_error(&e, "", body, T::unknown_field_hint, T::wrong_type_hint))?;
    Ok(value)
}

/// A large body parsed into `T`: with its batch entries found by the structural split where
/// it applies (serde then reads the body without them, and each entry later on the batch
/// threads), else by [`parse_json`]. Any failure of the split's way is answered by
/// `parse_json`, so a client sees the same answer either way.
pub fn parse_batch_json<T: DeserializeOwned + RequestHints>(body: Bytes) -> Result<T, ApiError> {
    let Some(field) = T::BATCH_ENTRIES else {
        return parse_json(&body);
    };
    let text = match String::from_utf8(Vec::from(body)) {
        Ok(text) => text,
        Err(e) => return parse_json(e.as_bytes()),
    };
    let Some(split) = crate::api::split::split_array_field(text.as_bytes(), field) else {
        return parse_json(text.as_bytes());
    };
    let mut rest = Vec::with_capacity(text.len() - split.array.len() + 2);
    rest.extend_from_slice(&text.as_bytes()[..split.array.start]);
    rest.extend_from_slice(b"[]");
    rest.extend_from_slice(&text.as_bytes()[split.array.end..]);
    match serde_json::from_slice::<T>(&rest) {
        Ok(mut value) => {
            value.set_batch_entries(crate::api::batch::Entries::in_body(text, split));
            Ok(value)
        }
        Err(_) => parse_json(text.as_bytes()),
    }
}

/// Maps a serde_json error at `path` (empty or `.` for the whole body) to a problem, with
/// the request type's words for an unknown field (`hint_for`) and a value of the wrong type
/// (`type_hint`, see [`RequestHints::wrong_type_hint`]).
pub fn json_error(
    e: &serde_json::Error,
    path: &str,
    body: &[u8],
    hint_for: impl Fn(&str) -> Option<&'static str>,
    type_hint: impl Fn(&str, &str) -> Option<&'static str>,
) -> ApiError {
    json_error_in(e, path, body, (hint_for, type_hint), None)
}

/// [`json_error`] for an error in the batch entry `item` (`targets[3]`), parsed from its own
/// text `text`: a position in the message is the entry's, and says so.
pub fn item_json_error(
    e: &serde_json::Error,
    path: &str,
    (item, text): (&str, &str),
    hint_for: impl Fn(&str) -> Option<&'static str>,
) -> ApiError {
    json_error_in(
        e,
        path,
        text.as_bytes(),
        (hint_for, |_: &str, _: &str| None),
        Some(item),
    )
}

fn json_error_in(
    e: &serde_json::Error,
    path: &str,
    body: &[u8],
    (hint_for, type_hint): (
        impl Fn(&str) -> Option<&'static str>,
        impl Fn(&str, &str) -> Option<&'static str>,
    ),
    item: Option<&str>,
) -> ApiError {
    let message = e.to_string();
    // Where serde stopped (`line 1 column 7`, in a batch entry `… of targets[3]`).
    let position = || {
        let position = clip(without_position_prefix(&message), 100);
        match item {
            Some(item) => format!("{position} of {}", clip(item, 60)),
            None => position,
        }
    };
    // Text in another encoding (Latin-1 from a Windows tool): not a field's fault.
    if message.starts_with("invalid unicode code point") && std::str::from_utf8(body).is_err() {
        let position = position();
        return ApiError::MalformedJson(format!(
            "the body is not UTF-8 ({position}): JSON text must be UTF-8; re-encode it (Latin-1's é is the byte \
             0xE9, UTF-8's the bytes 0xC3 0xA9)"
        ));
    }
    // serde_json reports some type mismatches (null for an enum) as syntax errors; if the
    // body is valid JSON, the fault is the field's.
    let valid_json = || serde_json::from_slice::<serde::de::IgnoredAny>(body).is_ok();
    let non_finite = message.contains("number out of range") || has_non_finite_token(body);
    if e.is_data() || (!non_finite && !body.is_empty() && e.is_syntax() && valid_json()) {
        let top = path.is_empty() || path == ".";
        // A missing field is named by its own path, not its object's (`kind`, `target.rpy`).
        let missing = without_position(&message)
            .strip_prefix("missing field `")
            .and_then(|rest| rest.strip_suffix('`'));
        let named;
        let field = match (missing, top) {
            (Some(name), true) => name,
            (Some(name), false) => {
                named = format!("{path}.{name}");
                &named
            }
            (None, true) => "body",
            (None, false) => path,
        };
        let mut reason = if missing.is_some() {
            let mut reason = "this field is required".to_string();
            if let Some(hint) = type_hint(field, "nothing") {
                reason.push_str("; ");
                reason.push_str(hint);
            }
            reason
        } else {
            plain_words(&message, hint_for)
        };
        if field == "body" && message.starts_with("invalid type") {
            reason.push_str("; the body must be a JSON object");
        }
        if let Some(hint) = wrong_type_found(&message).and_then(|found| type_hint(field, &found)) {
            reason.push_str("; ");
            reason.push_str(hint);
        }
        if !e.is_data() {
            // serde_json reports these as syntax errors at the value's position.
            reason = if message.starts_with("trailing characters") {
                "too many values in this array (see the schema at /openapi.json)".into()
            } else if message.starts_with("recursion limit exceeded") {
                "nested too deeply: JSON is read to 127 levels of arrays and objects".into()
            } else if message.contains("surrogate") || message.contains("hex escape") {
                // JSON's grammar allows `\ud800` alone; it is half of a pair, no character.
                "a string with a \\u escape from \\ud800 to \\udfff without its other half, which is no character: \
                 send the character itself, or both halves of its pair (\\ud83d\\ude00)"
                    .into()
            } else {
                "a value of the wrong type here (see the schema at /openapi.json)".into()
            };
        }
        ApiError::invalid(clip(field, 120), clip(&reason, 400))
    } else if non_finite {
        // A number beyond f64 is refused where it stands, so its path is exact; a NaN token
        // stops the parse wherever it is.
        let known = message.contains("number out of range") && !path.is_empty() && path != ".";
        let position = position();
        ApiError::NonFiniteNumber {
            field: known.then(|| clip(path, 120)),
            detail: format!(
                "NaN, Infinity and numbers beyond ±1.8e308 are not JSON numbers; send finite numbers ({position})"
            ),
        }
    } else {
        ApiError::MalformedJson(clip(&message, 300))
    }
}

impl<T> FromRequest<AppState> for ApiJson<T>
where
    T: DeserializeOwned + RequestHints + Send + 'static,
{
    type Rejection = ApiError;

    // These extractors are not `async fn`s, whose futures keep their arguments (the request)
    // twice (rust-lang/rust#62958), and what they rarely wait for is boxed: their futures are
    // part of each handler's, which the router boxes for every request (see `batch::Answer`).
    fn from_request(req: Request, state: &AppState) -> impl Future<Output = Result<Self, Self::Rejection>> + Send {
        // `Content-Length` read once, for the pool's room and the body's limit.
        let declared = declared_length(req.headers());
        let room = batch_room_for(state, req.headers(), declared);
        let read = json_body(req, declared);
        match room {
            Err(e) => Either::Left(ready(Err(e))),
            Ok(()) => Either::Right(read.then(move |read| match read {
                Err(e) => Either::Left(ready(Err(e))),
                Ok(JsonBody(body)) if body.len() <= INLINE_PARSE_BYTES => {
                    Either::Left(ready(parse_json(&body).map(ApiJson)))
                }
                // A batch's body takes milliseconds to read: on the batch pool, not on the
                // threads that answer everyone else.
                Ok(JsonBody(body)) => Either::Right(Box::pin(async move {
                    state
                        .pools
                        .batches
                        .run(move || parse_batch_json(body))
                        .await?
                        .map(ApiJson)
                })),
            })),
        }
    }
}

/// Refuses at once, before its body is read, a large body (a batch: over
/// [`INLINE_PARSE_BYTES`], or of unknown length) when the batch pool has no room: the client
/// hears `busy` without sending megabytes first, and bodies held while waiting for the pool
/// stay bounded by its queue.
pub fn batch_room(state: &AppState, headers: &HeaderMap) -> Result<(), ApiError> {
    batch_room_for(state, headers, declared_length(headers))
}

/// [`batch_room`], with the length `headers` declare already read.
fn batch_room_for(state: &AppState, headers: &HeaderMap, declared: Option<u64>) -> Result<(), ApiError> {
    let large = match declared {
        Some(length) => length > INLINE_PARSE_BYTES as u64,
        None => headers.contains_key(header::TRANSFER_ENCODING),
    };
    if large && !state.pools.batches.has_room() {
        return Err(ApiError::Busy {
            pool: state.pools.batches.kind().name(),
        });
    }
    Ok(())
}

/// Request bodies up to this size are parsed on the async runtime; larger ones on the batch
/// pool.
pub const INLINE_PARSE_BYTES: usize = 64 * 1024;

/// A JSON body not yet parsed (for a handler that parses a large one off the async runtime
/// with [`parse_json`]): the media type and size checked, as [`ApiJson`] does.
#[derive(Debug, Clone)]
pub struct JsonBody(pub Bytes);

impl<S: Send + Sync> FromRequest<S> for JsonBody {
    type Rejection = ApiError;

    fn from_request(req: Request, _state: &S) -> impl Future<Output = Result<Self, Self::Rejection>> + Send {
        let declared = declared_length(req.headers());
        json_body(req, declared)
    }
}

/// [`JsonBody`] of `req`, whose declared length is `declared`.
fn json_body(req: Request, declared: Option<u64>) -> impl Future<Output = Result<JsonBody, ApiError>> + Send {
    let received = media_type(req.headers());
    if !received.as_deref().is_some_and(is_json) {
        return Either::Left(ready(Err(not_json(received.as_deref()))));
    }
    Either::Right(read_body(req, declared).map(|read| read.map(|RawBody(body)| JsonBody(body))))
}

/// The raw body, with problem-document rejections.
#[derive(Debug, Clone)]
pub struct RawBody(pub Bytes);

impl<S: Send + Sync> FromRequest<S> for RawBody {
    type Rejection = ApiError;

    fn from_request(req: Request, _state: &S) -> impl Future<Output = Result<Self, Self::Rejection>> + Send {
        let declared = declared_length(req.headers());
        read_body(req, declared)
    }
}

/// The body of `req`, whose declared length is `declared`.
fn read_body(req: Request, declared: Option<u64>) -> ReadBody {
    let BodyRules { limit, timeout } = req.extensions().get::<BodyRules>().copied().unwrap_or_default();
    // A declared length over the limit is refused before a byte is read (a client that
    // announces more than it sends would otherwise hold the request until the timeout).
    let refused = (limit > 0 && declared.is_some_and(|n| n > limit as u64)).then_some(ApiError::BodyTooLarge { limit });
    ReadBody {
        refused,
        limit,
        timeout,
        timer: None,
        body: req.into_body(),
        first: None,
        more: Vec::new(),
        received: 0,
    }
}

/// A body read to its end within the body limit and the body timeout: a small body usually
/// came in with the headers and is read at the first poll, without a timer (a timer's start
/// and stop take the runtime's timer wheel, per request); the timer starts when the body is
/// not there. A body of one frame (hyper's usual, for a body that came in with its headers)
/// is kept as it came, without a copy or a list of its frames.
struct ReadBody {
    // Refused before a byte is read.
    refused: Option<ApiError>,
    limit: usize,
    timeout: Option<Duration>,
    timer: Option<Pin<Box<tokio::time::Sleep>>>,
    body: axum::body::Body,
    // The first frame's data, while it is the only one.
    first: Option<Bytes>,
    // Every frame's data, once there is a second.
    more: Vec<u8>,
    received: usize,
}

impl Future for ReadBody {
    type Output = Result<RawBody, ApiError>;

    fn poll(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Self::Output> {
        let this = self.get_mut();
        if let Some(refused) = this.refused.take() {
            return Poll::Ready(Err(refused));
        }
        loop {
            match Pin::new(&mut this.body).poll_frame(cx) {
                Poll::Ready(Some(Ok(frame))) => {
                    // Trailers say nothing of the body.
                    let Ok(data) = frame.into_data() else { continue };
                    this.received = this.received.saturating_add(data.len());
                    if this.limit > 0 && this.received > this.limit {
                        return Poll::Ready(Err(ApiError::BodyTooLarge { limit: this.limit }));
                    }
                    match this.first.take() {
                        None if this.more.is_empty() => this.first = Some(data),
                        first => {
                            if let Some(first) = first {
                                this.more.extend_from_slice(&first);
                            }
                            this.more.extend_from_slice(&data);
                        }
                    }
                }
                Poll::Ready(Some(Err(e))) => {
                    return Poll::Ready(Err(ApiError::BadBody(clip(
                        &format!("Failed to buffer the request body: {e}"),
                        300,
                    ))))
                }
                Poll::Ready(None) => {
                    let body = match this.first.take() {
                        Some(first) => first,
                        None => Bytes::from(std::mem::take(&mut this.more)),
                    };
                    return Poll::Ready(Ok(RawBody(body)));
                }
                Poll::Pending => break,
            }
        }
        // A client that stops sending mid-body is its own fault: 408, not the 503 of work
        // that took too long.
        let Some(timeout) = this.timeout else {
            return Poll::Pending;
        };
        let timer = this.timer.get_or_insert_with(|| Box::pin(tokio::time::sleep(timeout)));
        match timer.as_mut().poll(cx) {
            Poll::Ready(()) => Poll::Ready(Err(ApiError::BodyTimeout(timeout.as_secs()))),
            Poll::Pending => Poll::Pending,
        }
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(20_000))]

        /// A number in a request is the f64 nearest its digits, as Rust's own parse reads it:
        /// an answer's shortest digits sent back (a grader's submission, a seed) are the
        /// same f64. serde_json's default reading is 1 ulp off for about one full-precision
        /// angle in nine.
        #[test]
        fn numbers_are_read_correctly_rounded(
            bits in any::<u64>(),
            angle in -std::f64::consts::PI..std::f64::consts::PI,
            digits in "-?(0|[1-9][0-9]{0,2})\\.[0-9]{1,25}(e-?[0-9]{1,3})?",
        ) {
            let any = f64::from_bits(bits);
            for v in [any, angle] {
                if v.is_finite() {
                    let body = format!(r#"{{"q": [{}]}}"#, serde_json::to_string(&v).unwrap());
                    let request: crate::api::dto::fk::FkRequest = parse_json(body.as_bytes()).unwrap();
                    prop_assert_eq!(request.q.unwrap().0[0].to_bits(), v.to_bits(), "{}", body);
                }
            }
            let nearest: f64 = digits.parse().unwrap();
            if nearest.is_finite() {
                let body = format!(r#"{{"q": [{digits}]}}"#);
                let request: crate::api::dto::fk::FkRequest = parse_json(body.as_bytes()).unwrap();
                prop_assert_eq!(request.q.unwrap().0[0].to_bits(), nearest.to_bits(), "{}", body);
            }
        }
    }

    #[test]
    fn a_batch_body_is_split_where_it_can_be_and_read_whole_where_not() {
        use crate::api::dto::ik::IkRequest;
        let body =
            r#"{"targets": [[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]] , {"position": [1, 2, 3]}], "details": false}"#;
        let request: IkRequest = parse_batch_json(Bytes::from(body)).unwrap();
        assert!(!request.details);
        let targets = request.targets.unwrap();
        assert!(targets.body().is_some(), "the split's");
        assert_eq!(
            targets.iter().collect::<Vec<_>>(),
            [
                "[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]",
                r#"{"position": [1, 2, 3]}"#
            ]
        );
        // A key with an escape: serde's reading, with the same entries.
        let escaped: IkRequest =
            parse_batch_json(Bytes::from(body.replace("\"details\"", r#""d\u0065tails""#))).unwrap();
        assert!(!escaped.details);
        let again = escaped.targets.unwrap();
        assert!(again.body().is_none(), "serde's");
        assert_eq!(again.iter().collect::<Vec<_>>(), targets.iter().collect::<Vec<_>>());
        // Not JSON after the targets: serde's answer.
        let broken = body.replace("false}", "false,}");
        assert!(matches!(
            parse_batch_json::<IkRequest>(Bytes::from(broken)),
            Err(ApiError::MalformedJson(_))
        ));
    }

    #[test]
    fn a_lone_surrogate_is_named_as_such_in_its_field() {
        for text in [r"\ud800", r"a\udc00", r"\ud800\u0041"] {
            let body = format!(r#"{{"robot": "{text}", "q": [0, 0, 0, 0, 0, 0]}}"#);
            match parse_json::<crate::api::dto::fk::FkRequest>(body.as_bytes()) {
                Err(ApiError::InvalidRequest { field, message }) => {
                    assert_eq!(field, "robot");
                    assert!(message.contains("without its other half"), "{message}");
                }
                other => panic!("{body}: {other:?}"),
            }
        }
        // A pair is one character.
        let body = r#"{"robot": "\ud83d\ude00", "q": [0, 0, 0, 0, 0, 0]}"#;
        let request: crate::api::dto::fk::FkRequest = parse_json(body.as_bytes()).unwrap();
        assert_eq!(request.robot.as_deref(), Some("😀"));
    }

    #[test]
    fn serde_messages_become_plain_words() {
        let none = |_: &str| None;
        assert_eq!(
            plain_words("invalid type: string \"0.5\", expected f64 at line 1 column 11", none),
            "expected a number, got the string \"0.5\""
        );
        assert!(plain_words("invalid type: null, expected f64", none).contains("MATLAB"));
        // No Rust type names leak.
        assert_eq!(
            plain_words("invalid value: integer `-1`, expected usize", none),
            "expected a whole number, 0 or more, got the number -1"
        );
        assert_eq!(
            plain_words("invalid type: string \"abc\", expected struct WeightsDto", none),
            "expected an object, got the string \"abc\""
        );
        assert_eq!(
            plain_words("invalid type: map, expected a sequence", none),
            "expected an array, got an object"
        );
        assert_eq!(
            plain_words("invalid length 3, expected an array of length 4", none),
            "expected an array of 4 numbers, got 3 values"
        );
        assert_eq!(
            plain_words("unknown field `qq`, expected one of `robot`, `q`", |_| Some("hint")),
            "unknown field \"qq\"; expected one of robot, q; hint"
        );
    }
}
