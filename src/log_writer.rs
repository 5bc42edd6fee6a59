//! The log's writer: lines gathered in memory and written out in batches by a thread of their
//! own, a few milliseconds apart.
//!
//! A busy server logs a line per request. Written by the thread that answered, each line is a
//! `write(2)` on the request's path; handed to a writer thread through a channel, each line
//! wakes that thread (a futex call, and a context switch on a 2-core machine, for every
//! request). Here a line is appended to a buffer under a lock held for the copy, and the
//! thread is woken only when the buffer stops being empty; it then waits [`GATHER`] for more
//! lines and writes them all at once. Nothing is dropped: a buffer past [`MAX_BYTES`] (the
//! output far behind) makes the loggers wait for the write instead.

use std::io::Write;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::Duration;

/// How long the thread waits, once woken, for more lines before it writes.
pub const GATHER: Duration = Duration::from_millis(2);
/// The most bytes held before loggers wait for the thread.
pub const MAX_BYTES: usize = 8 << 20;

struct Buffer {
    lines: Vec<u8>,
    closed: bool,
}

struct Shared {
    buffer: Mutex<Buffer>,
    /// Signalled when the buffer stops being empty, and when it is closed.
    filled: Condvar,
    /// Signalled when the thread has taken the buffer.
    drained: Condvar,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, Buffer> {
        // A panic while holding the lock leaves bytes, never a broken invariant.
        self.buffer.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// Where the log's lines go (a `MakeWriter` for `tracing_subscriber`); cheap to clone.
#[derive(Clone)]
pub struct BatchedWriter {
    shared: Arc<Shared>,
}

/// Writes what is left and stops the thread when dropped.
pub struct FlushOnDrop {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

/// A writer into `out`, and the guard that flushes it; `out` is written by a thread named
/// `name`.
pub fn batched(out: impl Write + Send + 'static, name: &str) -> std::io::Result<(BatchedWriter, FlushOnDrop)> {
    let shared = Arc::new(Shared {
        buffer: Mutex::new(Buffer {
            lines: Vec::new(),
            closed: false,
        }),
        filled: Condvar::new(),
        drained: Condvar::new(),
    });
    let thread = {
        let shared = shared.clone();
        std::thread::Builder::new()
            .name(name.into())
            .spawn(move || write_batches(&shared, out))?
    };
    Ok((
        BatchedWriter { shared: shared.clone() },
        FlushOnDrop {
            shared,
            thread: Some(thread),
        },
    ))
}

fn write_batches(shared: &Shared, mut out: impl Write) {
    let mut batch = Vec::new();
    loop {
        let mut buffer = shared.lock();
        while buffer.lines.is_empty() && !buffer.closed {
            buffer = shared.filled.wait(buffer).unwrap_or_else(|e| e.into_inner());
        }
        if !buffer.closed {
            // Let the lines of the next few milliseconds join this write.
            drop(buffer);
            std::thread::sleep(GATHER);
            buffer = shared.lock();
        }
        std::mem::swap(&mut batch, &mut buffer.lines);
        let closed = buffer.closed;
        drop(buffer);
        shared.drained.notify_all();
        // A log that cannot be written (a closed stdout) is not the requests' problem.
        let _ = out.write_all(&batch).and_then(|()| out.flush());
        batch.clear();
        if closed {
            return;
        }
    }
}

impl Write for BatchedWriter {
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
        let mut buffer = self.shared.lock();
        while buffer.lines.len() > MAX_BYTES && !buffer.closed {
            buffer = self.shared.drained.wait(buffer).unwrap_or_else(|e| e.into_inner());
        }
        let was_empty = buffer.lines.is_empty();
        buffer.lines.extend_from_slice(bytes);
        drop(buffer);
        if was_empty {
            self.shared.filled.notify_one();
        }
        Ok(bytes.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl<'a> tracing_subscriber::fmt::MakeWriter<'a> for BatchedWriter {
    type Writer = BatchedWriter;

    fn make_writer(&'a self) -> BatchedWriter {
        self.clone()
    }
}

impl Drop for FlushOnDrop {
    fn drop(&mut self) {
        self.shared.lock().closed = true;
        self.shared.filled.notify_one();
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bytes written into memory, and how many writes they came in.
    #[derive(Clone, Default)]
    struct Recorded(Arc<Mutex<(Vec<u8>, usize)>>);

    impl Write for Recorded {
        fn write(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
            let mut r = self.0.lock().unwrap();
            r.0.extend_from_slice(bytes);
            r.1 += 1;
            Ok(bytes.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn every_line_of_every_thread_arrives_whole_in_few_writes_and_the_rest_on_drop() {
        let out = Recorded::default();
        let (writer, guard) = batched(out.clone(), "test-log-writer").unwrap();
        let threads: Vec<_> = (0..4)
            .map(|t| {
                let mut writer = writer.clone();
                std::thread::spawn(move || {
                    for i in 0..5_000 {
                        writer.write_all(format!("thread {t} line {i}\n").as_bytes()).unwrap();
                    }
                })
            })
            .collect();
        for thread in threads {
            thread.join().unwrap();
        }
        drop(guard);
        let (bytes, writes) = out.0.lock().unwrap().clone();
        let text = String::from_utf8(bytes).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 20_000);
        for t in 0..4 {
            // Each thread's lines whole and in its order.
            let own: Vec<&str> = lines
                .iter()
                .copied()
                .filter(|l| l.starts_with(&format!("thread {t} ")))
                .collect();
            let expected: Vec<String> = (0..5_000).map(|i| format!("thread {t} line {i}")).collect();
            assert_eq!(own, expected);
        }
        assert!(writes < 2_000, "{writes} writes for 20,000 lines");
    }

    #[test]
    fn a_line_alone_is_written_soon() {
        let out = Recorded::default();
        let (mut writer, _guard) = batched(out.clone(), "test-log-writer").unwrap();
        writer.write_all(b"one line\n").unwrap();
        let deadline = std::time::Instant::now() + Duration::from_secs(5);
        while out.0.lock().unwrap().0.is_empty() {
            assert!(std::time::Instant::now() < deadline, "not written in 5 s");
            std::thread::sleep(Duration::from_millis(1));
        }
        assert_eq!(out.0.lock().unwrap().0, b"one line\n");
    }
}
