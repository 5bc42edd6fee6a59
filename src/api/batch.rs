//! The one single-or-batch shape shared by `/fk` and `/ik`: exactly one of a single input
//! (`q`, `target`) and a list (`qs`, `targets`); a batch runs off the async runtime and
//! answers per item.

use std::collections::VecDeque;
use std::convert::Infallible;
use std::future::Future;
use std::ops::Range;
use std::pin::Pin;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::task::{Context, Poll};

use axum::body::{Body, Bytes};
use axum::http::header;
use axum::response::{IntoResponse, Json, Response};
use http_body::{Frame, SizeHint};
use serde::Serialize;

use super::dto::batch::ItemError;
use super::{pools, ApiError, AppState};
use crate::kinematics::PreparedChain;
use crate::store::StoredRobot;

/// A request's single input or its batch.
pub enum OneOrBatch<S, B> {
    One(S),
    Batch(B),
}

/// Exactly one of `one` (field `names.0`) and `batch` (field `names.1`); `shapes` says what
/// a single input looks like, for the message when both are missing.
pub fn one_or_batch<S, B>(
    one: Option<S>,
    batch: Option<B>,
    names: (&'static str, &'static str),
    shapes: &str,
) -> Result<OneOrBatch<S, B>, ApiError> {
    let (single, list) = names;
    match (one, batch) {
        (Some(one), None) => Ok(OneOrBatch::One(one)),
        (None, Some(batch)) => Ok(OneOrBatch::Batch(batch)),
        (Some(_), Some(_)) => Err(ApiError::invalid(
            single,
            format!("give either {single} (one) or {list} (a batch), not both"),
        )),
        (None, None) => Err(ApiError::invalid(
            single,
            format!("give {single} ({shapes}) or {list} (a list of them)"),
        )),
    }
}

/// What a batch answers per item: the item's result, or its own problem.
pub trait BatchItem<T> {
    fn ok(result: T) -> Self;
    fn failed(error: ItemError) -> Self;
    /// The item's JSON (as its `Serialize` writes it), appended to `out`.
    fn write_json(&self, out: &mut Vec<u8>) -> serde_json::Result<()>;
}

/// One answer per batch item: its result or its own problem. Once the request is gone (see
/// [`pools::cancelled`]) the remaining items are not computed: nobody will read them.
pub fn per_item<I, T, O: BatchItem<T>>(
    items: &[I],
    mut answer: impl FnMut(usize, &I) -> Result<T, ApiError>,
) -> Vec<O> {
    let mut out = Vec::with_capacity(items.len());
    for (index, item) in items.iter().enumerate() {
        if pools::cancelled() {
            break;
        }
        out.push(item_answer(index, answer(index, item)));
    }
    out
}

/// Item `index`'s answer: its result, or its problem.
fn item_answer<T, O: BatchItem<T>>(index: usize, result: Result<T, ApiError>) -> O {
    match result {
        Ok(result) => O::ok(result),
        Err(e) => O::failed(ItemError {
            index,
            error: e.problem(),
        }),
    }
}

/// Items per thread below which a batch part is not worth a thread of its own.
const ITEMS_PER_THREAD: usize = 256;

/// Threads for `items` items, at most `width` and each with at least `per_thread` of them
/// (one thread at the least).
pub fn threads_for(width: usize, items: usize, per_thread: usize) -> usize {
    width.min(items.div_ceil(per_thread)).max(1)
}

/// A batch's answers written as JSON, part by part as its threads wrote them (each part its
/// items separated by commas), and whether each answered item succeeded.
pub struct SerializedItems {
    parts: Vec<Bytes>,
    /// Per answered item (every item, unless the request went away), in item order.
    pub succeeded: Vec<bool>,
}

/// Runs of a batch's items that its threads claim one at a time, per thread: small enough
/// that the threads finish within a run's time of each other (items differ in cost: an
/// unreachable IK target is answered in a fraction of a reachable one's time, and with two
/// halves fixed in advance one thread finished 3.1–4.2 ms after the other in a 45 ms batch).
const RUNS_PER_THREAD: usize = 64;

/// Items below which a run is not worth its claim.
const MIN_RUN: usize = 16;

/// Every item's answer or problem, as [`per_item`] gives them, each written as JSON as soon
/// as it is computed, on up to `width` threads (the batch pool's permits the work holds, see
/// [`pools::Pool::run_wide`]), so that the writing, often the larger cost, is spread too.
/// Each thread claims runs of items in turn (the next run not yet claimed) and writes their
/// answers into a buffer of its own, where each run's bytes stay contiguous: the answer is
/// the runs' bytes in item order, without a copy. `bytes_per_item` sizes the buffers.
pub fn per_item_serialized<I: Sync, T, O: BatchItem<T>>(
    items: &[I],
    width: usize,
    bytes_per_item: usize,
    answer: impl Fn(usize, &I) -> Result<T, ApiError> + Sync,
) -> Result<SerializedItems, ApiError> {
    let threads = threads_for(width, items.len(), ITEMS_PER_THREAD);
    let run = items.len().div_ceil(threads * RUNS_PER_THREAD).max(MIN_RUN);
    let next_run = AtomicUsize::new(0);
    let written = on_threads(threads, |_| {
        let mut bytes = Vec::with_capacity((items.len() / threads + run).saturating_mul(bytes_per_item));
        let mut succeeded = Vec::with_capacity(items.len() / threads + run);
        // Per run this thread answered: its number, and where its bytes end.
        let mut runs = Vec::new();
        'runs: loop {
            let k = next_run.fetch_add(1, Ordering::Relaxed);
            let first = k.saturating_mul(run);
            let Some(part) = items.get(first..items.len().min(first + run)).filter(|p| !p.is_empty()) else {
                break;
            };
            for (offset, item) in part.iter().enumerate() {
                if pools::cancelled() {
                    // Nobody will read the answer; a run left unfinished ends it below.
                    runs.push((k, bytes.len(), offset));
                    break 'runs;
                }
                let result = answer(first + offset, item);
                succeeded.push(result.is_ok());
                if offset > 0 {
                    bytes.push(b',');
                }
                item_answer::<T, O>(first + offset, result).write_json(&mut bytes)?;
            }
            runs.push((k, bytes.len(), part.len()));
        }
        Ok((bytes, succeeded, runs))
    });
    let internal = |e: serde_json::Error| ApiError::Internal(format!("serialising the answer: {e}"));
    // Per thread, its bytes and flags; per run answered, its number, its thread and its
    // ranges in them.
    let mut threads_out = Vec::with_capacity(written.len());
    let mut pieces = Vec::new();
    for (t, thread) in written.into_iter().enumerate() {
        let (bytes, succeeded, runs) = thread.map_err(internal)?;
        let (mut byte, mut item) = (0, 0);
        for (k, end, answered) in runs {
            pieces.push((k, t, byte..end, item..item + answered));
            (byte, item) = (end, item + answered);
        }
        threads_out.push((Bytes::from(bytes), succeeded));
    }
    pieces.sort_unstable_by_key(|(k, ..)| *k);
    let mut out = SerializedItems {
        parts: Vec::with_capacity(pieces.len()),
        succeeded: Vec::with_capacity(items.len()),
    };
    // In item order, up to the first run that is missing or unfinished (a cancelled batch).
    for (expected, (k, t, bytes, answered)) in pieces.into_iter().enumerate() {
        if k != expected {
            break;
        }
        let complete = answered.len() == run.min(items.len() - k * run);
        out.parts.push(threads_out[t].0.slice(bytes));
        out.succeeded.extend_from_slice(&threads_out[t].1[answered]);
        if !complete {
            break;
        }
    }
    Ok(out)
}

/// `work(k)` for each `k` below `threads`, on a thread each (`k = 0` on this one), each with
/// the pool task's cancellation flag; their results in the order of `k`.
fn on_threads<O: Send>(threads: usize, work: impl Fn(usize) -> O + Sync) -> Vec<O> {
    if threads <= 1 {
        return vec![work(0)];
    }
    let cancel = pools::cancel_flag();
    std::thread::scope(|scope| {
        let work = &work;
        let handles: Vec<_> = (1..threads)
            .map(|k| {
                let cancel = cancel.clone();
                scope.spawn(move || pools::with_cancel_flag(cancel, || work(k)))
            })
            .collect();
        let mut out = Vec::with_capacity(threads);
        out.push(work(0));
        for handle in handles {
            match handle.join() {
                Ok(result) => out.push(result),
                Err(panic) => std::panic::resume_unwind(panic),
            }
        }
        out
    })
}

/// The answer `head` (a JSON object without the field `field`) with `items` as its array
/// `field`, sent as the parts were written (no copy into one buffer).
pub fn serialized_with<H: Serialize>(head: &H, field: &str, items: SerializedItems) -> Result<Reply<H>, ApiError> {
    let internal = |e: serde_json::Error| ApiError::Internal(format!("serialising the answer: {e}"));
    let mut opening = serde_json::to_vec(head).map_err(internal)?;
    // Reopen the object for one more field.
    if opening.pop() != Some(b'}') {
        return Err(ApiError::Internal("a batch answer's head is not a JSON object".into()));
    }
    if opening.len() > 1 {
        opening.push(b',');
    }
    serde_json::to_writer(&mut opening, field).map_err(internal)?;
    opening.extend_from_slice(b":[");
    let mut chunks = vec![Bytes::from(opening)];
    for part in items.parts.into_iter().filter(|p| !p.is_empty()) {
        if chunks.len() > 1 {
            chunks.push(Bytes::from_static(b","));
        }
        chunks.push(part);
    }
    chunks.push(Bytes::from_static(b"]}"));
    Ok(Reply::Chunks(chunks))
}

/// `answer_part(index of its first item, part)` on `threads` contiguous parts of `items`,
/// each on a thread of its own (this one among them) with the pool task's cancellation
/// flag, joined back in item order.
pub fn in_parts<I: Sync, O: Send>(
    items: &[I],
    threads: usize,
    answer_part: impl Fn(usize, &[I]) -> Vec<O> + Sync,
) -> Vec<O> {
    let size = items.len().div_ceil(threads.max(1)).max(1);
    let parts: Vec<&[I]> = items.chunks(size).collect();
    if parts.len() <= 1 {
        return answer_part(0, items);
    }
    on_threads(parts.len(), |k| answer_part(k * size, parts[k]))
        .into_iter()
        .flatten()
        .collect()
}

/// A JSON answer: a single one serialised on the async runtime, a batch's already
/// serialised on the batch pool (megabytes of numbers take milliseconds to write, which would
/// hold up the threads that answer everyone else).
pub enum Reply<T> {
    Inline(T),
    Serialized(Vec<u8>),
    /// A batch's answer in the parts its threads wrote.
    Chunks(Vec<Bytes>),
}

/// An answer once the handler has found the robot: ready, or work still to wait for (on a
/// pool), boxed. Handlers hand the rest of their work to a plain function that returns
/// this, so that its locals are not part of the handler's future: the router boxes that future
/// for every request, and kept small (under about 1 KiB) it comes from the allocator's
/// per-thread cache rather than its general path (about 900 instructions a request for
/// `POST /fk`, README, Performance).
pub enum Answer<'a, T> {
    Ready(Reply<T>),
    OnPool(Pin<Box<dyn Future<Output = Result<Reply<T>, ApiError>> + Send + 'a>>),
}

/// A request that names a robot and, optionally, the base and tip of its chain.
pub trait NamesChain {
    /// The robot's id (`None`: the course cobot), the base and the tip.
    fn chain_names(&self) -> (Option<&str>, Option<&str>, Option<&str>);
}

/// What a handler needs to do after the lookup: the answer from the robot and its chain.
pub type AnswerAfterLookup<R, T> =
    for<'a> fn(&'a AppState, &StoredRobot, Arc<PreparedChain>, R) -> Result<Answer<'a, T>, ApiError>;

/// A handler's future: the robot and chain `request` names, looked up, then `answer`'s
/// work. Not an `async fn`, which keeps its arguments twice in its future
/// (rust-lang/rust#62958); this future holds the request once, and the lookup's.
#[expect(
    clippy::manual_async_fn,
    reason = "an `async fn` keeps its arguments twice in its future"
)]
pub fn after_lookup<R: NamesChain + Send + Sync, T>(
    state: AppState,
    request: R,
    answer: AnswerAfterLookup<R, T>,
) -> impl Future<Output = Result<Reply<T>, ApiError>> + Send {
    async move {
        let (robot, base, tip) = request.chain_names();
        let (stored, chain) = state.robot_chain(robot, base, tip).await?;
        let on_pool = match answer(&state, &stored, chain, request)? {
            Answer::Ready(reply) => return Ok(reply),
            Answer::OnPool(work) => work,
        };
        on_pool.await
    }
}

/// A body already in memory, in parts, sent one after the other with its exact length.
struct ChunksBody {
    chunks: VecDeque<Bytes>,
    remaining: u64,
}

impl http_body::Body for ChunksBody {
    type Data = Bytes;
    type Error = Infallible;

    fn poll_frame(self: Pin<&mut Self>, _: &mut Context<'_>) -> Poll<Option<Result<Frame<Bytes>, Infallible>>> {
        let this = self.get_mut();
        Poll::Ready(this.chunks.pop_front().map(|chunk| {
            this.remaining -= chunk.len() as u64;
            Ok(Frame::data(chunk))
        }))
    }

    fn is_end_stream(&self) -> bool {
        self.chunks.is_empty()
    }

    fn size_hint(&self) -> SizeHint {
        SizeHint::with_exact(self.remaining)
    }
}

impl<T> Reply<T> {
    /// An answer written by one of the direct JSON writers (`dto::write`), into a buffer of
    /// `capacity` bytes to start with (a single answer's size: growing it copies).
    pub fn written(
        capacity: usize,
        write: impl FnOnce(&mut Vec<u8>) -> serde_json::Result<()>,
    ) -> Result<Self, ApiError> {
        let mut out = Vec::with_capacity(capacity);
        write(&mut out).map_err(|e| ApiError::Internal(format!("serialising the answer: {e}")))?;
        Ok(Reply::Serialized(out))
    }
}

impl<T: Serialize> IntoResponse for Reply<T> {
    fn into_response(self) -> Response {
        match self {
            Reply::Inline(value) => Json(value).into_response(),
            Reply::Serialized(bytes) => ([(header::CONTENT_TYPE, "application/json")], bytes).into_response(),
            Reply::Chunks(chunks) => {
                let remaining = chunks.iter().map(|c| c.len() as u64).sum();
                let body = Body::new(ChunksBody {
                    chunks: chunks.into(),
                    remaining,
                });
                ([(header::CONTENT_TYPE, "application/json")], body).into_response()
            }
        }
    }
}

/// The answer `value`, serialised on the batch pool when it answers a batch.
pub async fn reply<T: Serialize + Send + 'static>(
    state: &AppState,
    value: T,
    batch: bool,
) -> Result<Reply<T>, ApiError> {
    if !batch {
        return Ok(Reply::Inline(value));
    }
    state.pools.batches.run(move || serialized(&value)).await?
}

/// `value` written as JSON now (on a pool thread, for an answer of megabytes).
pub fn serialized<T: Serialize, R>(value: &T) -> Result<Reply<R>, ApiError> {
    serde_json::to_vec(value)
        .map(Reply::Serialized)
        .map_err(|e| ApiError::Internal(format!("serialising the answer: {e}")))
}

/// Refuses a batch longer than the configured limit.
pub fn check_batch_len(state: &AppState, field: &'static str, len: usize) -> Result<(), ApiError> {
    let max = state.limits.max_batch;
    if len > max {
        return Err(ApiError::invalid(
            field,
            format!("at most {max} entries per request, got {len}"),
        ));
    }
    Ok(())
}

/// Refuses a request whose answer would exceed `max` bytes (the configured response size),
/// before any work is done.
pub fn check_response_bytes(max: usize, field: &'static str, estimate: usize, what: &str) -> Result<(), ApiError> {
    if estimate > max {
        return Err(ApiError::ResponseTooLarge {
            field,
            detail: format!(
                "{what} would answer about {} KiB, over the limit of {} KiB per response; split the request",
                estimate.div_ceil(1 << 10),
                max >> 10
            ),
        });
    }
    Ok(())
}

/// Item `i` of the batch `list` (`samples`, `submissions`), kept as raw text, read into `T`:
/// a problem names the path at fault (`samples[3].qd[2]`), `shape` says what an item looks
/// like when it is not an object, and `hint` adds words for an unknown field.
pub fn read_item<T: serde::de::DeserializeOwned>(
    list: &str,
    i: usize,
    raw: &serde_json::value::RawValue,
    shape: &str,
    hint: impl Fn(&str) -> Option<&'static str>,
) -> Result<T, ApiError> {
    // serde would read a struct from an array too, field by field, with baffling messages.
    if !raw.get().trim_start().starts_with('{') {
        return Err(ApiError::invalid(format!("{list}[{i}]"), shape));
    }
    read_entry(list, i, raw.get(), hint)
}

/// Entry `i` of the batch `list`, kept as its text `raw`, read into `T` (of any JSON shape):
/// a problem names the path at fault (`targets[3].position[2]`, `targets[1][0]`).
pub fn read_entry<T: serde::de::DeserializeOwned>(
    list: &str,
    i: usize,
    raw: &str,
    hint: impl Fn(&str) -> Option<&'static str>,
) -> Result<T, ApiError> {
    // As in `parse_json`: paths are tracked only to explain a failure.
    if let Ok(item) = serde_json::from_str::<T>(raw) {
        return Ok(item);
    }
    let mut deserializer = serde_json::Deserializer::from_str(raw);
    serde_path_to_error::deserialize(&mut deserializer).map_err(|e| {
        let path = e.path().to_string();
        let path = match path.as_str() {
            "" | "." => String::new(),
            p if p.starts_with('[') => p.to_string(),
            p => format!(".{p}"),
        };
        super::extract::item_json_error(
            e.inner(),
            &format!("{list}[{i}]{path}"),
            (&format!("{list}[{i}]"), raw),
            hint,
        )
    })
}

/// A batch's entries as sent, each its own JSON text, read on the batch threads with
/// [`read_entry`]: from serde's reading of the body, or the body itself with the entries'
/// places, when the structural split ([`super::split`]) found them in a large body.
#[derive(Debug, Clone, Default)]
pub struct Entries {
    text: String,
    spans: Vec<Range<usize>>,
    /// Whether `text` is the request body whole (the split's), not yet known to be JSON.
    whole_body: bool,
}

impl Entries {
    /// The entries `texts`, one after the other.
    pub fn from_texts<'a>(texts: impl IntoIterator<Item = &'a str>) -> Entries {
        let mut entries = Entries::default();
        for text in texts {
            let start = entries.text.len();
            entries.text.push_str(text);
            entries.spans.push(start..entries.text.len());
        }
        entries
    }

    /// The entries that the split found in `body`.
    pub fn in_body(body: String, split: super::split::Split) -> Entries {
        Entries {
            text: body,
            spans: split.entries,
            whole_body: true,
        }
    }

    /// How many entries there are.
    pub fn len(&self) -> usize {
        self.spans.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.spans.is_empty()
    }

    /// Each entry's place, for [`Entries::text`] (to share the entries among threads).
    pub fn spans(&self) -> &[Range<usize>] {
        &self.spans
    }

    /// The text at `span`, one of [`Entries::spans`].
    pub fn text(&self, span: &Range<usize>) -> &str {
        // The split's places are at brackets, so on character boundaries.
        self.text.get(span.clone()).unwrap_or_default()
    }

    /// Each entry's text, in order.
    pub fn iter(&self) -> impl Iterator<Item = &str> {
        self.spans.iter().map(|span| self.text(span))
    }

    /// The request body whole, when the entries are in it: it may not be JSON (the split
    /// reads only brackets and quotes), so an entry that cannot be read sends its request
    /// back to serde's reading of the body, for the answer a body without the split gets.
    pub fn body(&self) -> Option<&str> {
        self.whole_body.then_some(self.text.as_str())
    }
}

impl<'de> serde::Deserialize<'de> for Entries {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let raw = Vec::<Box<serde_json::value::RawValue>>::deserialize(deserializer)?;
        Ok(Entries::from_texts(raw.iter().map(|r| r.get())))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn body(reply: Reply<serde_json::Value>) -> String {
        let Reply::Chunks(chunks) = reply else {
            panic!("not in parts")
        };
        String::from_utf8(chunks.concat()).unwrap()
    }

    /// A test item: its number, or the index of an item that failed.
    struct Numbered(Result<usize, usize>);

    impl BatchItem<usize> for Numbered {
        fn ok(result: usize) -> Self {
            Numbered(Ok(result))
        }
        fn failed(error: ItemError) -> Self {
            Numbered(Err(error.index))
        }
        fn write_json(&self, out: &mut Vec<u8>) -> serde_json::Result<()> {
            match self.0 {
                Ok(v) => out.extend_from_slice(v.to_string().as_bytes()),
                Err(i) => out.extend_from_slice(format!("\"failed {i}\"").as_bytes()),
            }
            Ok(())
        }
    }

    /// Item `i` answers `10 i`, or fails when `i % 7 == 3`; the expected answer and flags.
    fn numbered(i: usize) -> Result<usize, ApiError> {
        if i % 7 == 3 {
            Err(ApiError::invalid("items", "a seventh of them fail"))
        } else {
            Ok(10 * i)
        }
    }

    fn expected(n: usize) -> (serde_json::Value, Vec<bool>) {
        let items = (0..n).map(|i| match numbered(i) {
            Ok(v) => serde_json::json!(v),
            Err(_) => serde_json::json!(format!("failed {i}")),
        });
        (
            serde_json::json!({ "results": items.collect::<Vec<_>>() }),
            (0..n).map(|i| i % 7 != 3).collect(),
        )
    }

    fn answered(items: SerializedItems) -> (serde_json::Value, Vec<bool>) {
        let succeeded = items.succeeded.clone();
        let json = serde_json::from_str(&body(
            serialized_with(&serde_json::json!({}), "results", items).unwrap(),
        ));
        (json.unwrap(), succeeded)
    }

    /// Every item once, in item order, with its flag, whatever the threads and the runs they
    /// claim (items costing from nothing to much more: every 16th sleeps).
    #[test]
    fn items_are_answered_once_each_in_order_on_any_number_of_threads() {
        for n in [0, 1, 15, 16, 17, 255, 256, 257, 1000, 4097] {
            let items: Vec<usize> = (0..n).collect();
            for width in 1..=4 {
                let serialized = per_item_serialized::<_, _, Numbered>(&items, width, 4, |i, &item| {
                    assert_eq!(i, item);
                    if i % 16 == 0 {
                        std::thread::sleep(std::time::Duration::from_micros(50));
                    }
                    numbered(i)
                })
                .unwrap();
                assert_eq!(answered(serialized), expected(n), "{n} items on {width} threads");
            }
        }
    }

    /// Parts that together are the items, in order, each told where it starts, whatever the
    /// number of threads (more than the items too).
    #[test]
    fn parts_cover_the_items_in_order_and_know_where_they_start() {
        for n in [0, 1, 2, 7, 64, 1000] {
            let items: Vec<usize> = (0..n).collect();
            for threads in 0..=5 {
                let answered = in_parts(&items, threads, |first, part| {
                    assert_eq!(
                        part.first().map_or(first, |&i| i),
                        first,
                        "{n} items, {threads} threads"
                    );
                    part.iter().map(|&i| 2 * i).collect()
                });
                assert_eq!(
                    answered,
                    (0..n).map(|i| 2 * i).collect::<Vec<_>>(),
                    "{n} items, {threads} threads"
                );
            }
        }
    }

    /// A batch whose request went away mid-way answers a prefix of its items, each with its
    /// flag (the items after it are not computed).
    #[test]
    fn a_cancelled_batch_answers_a_prefix_of_its_items() {
        let n = 4000;
        let items: Vec<usize> = (0..n).collect();
        let flag = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let serialized = pools::with_cancel_flag(Some(flag.clone()), || {
            per_item_serialized::<_, _, Numbered>(&items, 2, 4, |i, _| {
                if i == 1234 {
                    flag.store(true, Ordering::Relaxed);
                }
                numbered(i)
            })
            .unwrap()
        });
        let (json, succeeded) = answered(serialized);
        let results = json["results"].as_array().unwrap();
        assert!(
            results.len() <= 1235 && results.len() == succeeded.len(),
            "{}",
            results.len()
        );
        let (all, flags) = expected(n);
        assert_eq!(results[..], all["results"].as_array().unwrap()[..results.len()]);
        assert_eq!(succeeded, flags[..results.len()]);
    }

    #[test]
    fn parts_are_joined_into_one_array_of_the_head_object() {
        let items = SerializedItems {
            parts: ["1,2", "", "3", ""].map(Bytes::from).into(),
            succeeded: vec![true; 3],
        };
        let head = serde_json::json!({"robot": "cobot"});
        assert_eq!(
            body(serialized_with(&head, "poses", items).unwrap()),
            r#"{"robot":"cobot","poses":[1,2,3]}"#
        );
        let none = SerializedItems {
            parts: vec![Bytes::new(), Bytes::new()],
            succeeded: Vec::new(),
        };
        assert_eq!(
            body(serialized_with(&serde_json::json!({}), "results", none).unwrap()),
            r#"{"results":[]}"#
        );
        assert!(serialized_with(
            &serde_json::json!([1]),
            "results",
            SerializedItems {
                parts: Vec::new(),
                succeeded: Vec::new()
            }
        )
        .is_err());
    }
}
