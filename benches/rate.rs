//! An open-loop load generator on wrk2's model: a fixed rate spread over keep-alive
//! connections, each request due at its scheduled time. When a connection is still waiting
//! for an earlier answer at that time, the request goes as soon as it can and is timed from
//! its scheduled time, so a server stall counts in every request it delays (a closed-loop
//! tool such as wrk counts it once). When the connection was free, the request is timed from
//! when it was sent, so the generator's wake-up adds nothing.
//!
//! The due times are kept by a thread of their own that sleeps to each one (the OS timer's
//! precision, tens of microseconds) and wakes its connection. tokio's timer rounds every
//! sleep up to a whole millisecond, which sent the requests of each millisecond together: a
//! burst of up to `CONNECTIONS` at once, whose queueing was in every latency measured.
//!
//! `cargo bench --bench rate -- URL RATE SECONDS [BODY_FILE]`: GET `URL` (or POST the JSON
//! in `BODY_FILE`) RATE times a second for SECONDS over 16 connections, after one untimed
//! second at that rate. Plain HTTP/1.1 on loopback, answers with `Content-Length`. Prints
//! `timed achieved_rate/s p50_ms p99_ms p999_ms max_ms`; exits 1 if an answer is not 2xx.

use std::time::{Duration, Instant};

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

const CONNECTIONS: usize = 16;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    let (Some(url), Some(rate), Some(seconds)) = (
        args.first().cloned(),
        args.get(1).and_then(|s| s.parse::<f64>().ok()).filter(|r| *r > 0.0),
        args.get(2).and_then(|s| s.parse::<f64>().ok()).filter(|s| *s > 0.0),
    ) else {
        eprintln!("usage: cargo bench --bench rate -- URL RATE SECONDS [BODY_FILE]");
        std::process::exit(2);
    };
    let body = args.get(3).map(|path| {
        std::fs::read(path).unwrap_or_else(|e| {
            eprintln!("cannot read {path}: {e}");
            std::process::exit(2)
        })
    });
    // One thread: the generator takes one core at most, as wrk -t1 does.
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    match runtime.block_on(run(&url, body.as_deref(), rate, seconds)) {
        Ok(line) => println!("{line}"),
        Err(message) => {
            eprintln!("error: {message}");
            std::process::exit(1);
        }
    }
}

/// `http://host:port/path` → (`host:port`, `/path`).
fn split_url(url: &str) -> Result<(String, String), String> {
    let rest = url
        .strip_prefix("http://")
        .ok_or_else(|| format!("{url}: only http:// URLs"))?;
    let (authority, path) = rest.split_at(rest.find('/').unwrap_or(rest.len()));
    Ok((
        authority.to_string(),
        if path.is_empty() { "/".into() } else { path.into() },
    ))
}

async fn run(url: &str, body: Option<&[u8]>, rate: f64, seconds: f64) -> Result<String, String> {
    let (authority, path) = split_url(url)?;
    let mut request = match body {
        Some(b) => format!(
            "POST {path} HTTP/1.1\r\nHost: {authority}\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n",
            b.len()
        )
        .into_bytes(),
        None => format!("GET {path} HTTP/1.1\r\nHost: {authority}\r\n\r\n").into_bytes(),
    };
    request.extend_from_slice(body.unwrap_or_default());
    let per_connection = rate / CONNECTIONS as f64;
    let interval = Duration::from_secs_f64(1.0 / per_connection);
    let warm_up = Duration::from_secs(1);
    let end = warm_up + Duration::from_secs_f64(seconds);
    let start = Instant::now() + Duration::from_millis(50);
    let mut tasks = tokio::task::JoinSet::new();
    let stop = start + end;
    let mut clocks = Vec::with_capacity(CONNECTIONS);
    for c in 0..CONNECTIONS {
        let stream = TcpStream::connect(&authority)
            .await
            .map_err(|e| format!("connect {authority}: {e}"))?;
        stream.set_nodelay(true).map_err(|e| e.to_string())?;
        let request = request.clone();
        let (clock, due) = tokio::sync::watch::channel(0u64);
        clocks.push(clock);
        let schedule = Schedule {
            start,
            connection: c,
            interval,
            timed_from: start + warm_up,
            stop,
        };
        tasks.spawn(connection(stream, request, schedule, due));
    }
    let pacer = std::thread::spawn(move || pace(&clocks, start, interval, stop));
    let mut latencies_us = Vec::new();
    let mut sent = 0usize;
    while let Some(joined) = tasks.join_next().await {
        let (timed, count) = joined.map_err(|e| e.to_string())??;
        latencies_us.extend(timed);
        sent += count;
    }
    pacer.join().map_err(|_| "the pacer thread panicked".to_string())?;
    // Every due request is sent, late if need be: the rate achieved is what was answered
    // over the time it took (below RATE when the server cannot keep up).
    let achieved = sent as f64 / start.elapsed().as_secs_f64();
    if latencies_us.is_empty() {
        return Err("no request was timed".into());
    }
    latencies_us.sort_unstable();
    let at = |p: f64| latencies_us[((latencies_us.len() - 1) as f64 * p).round() as usize] as f64 / 1000.0;
    Ok(format!(
        "{} {:.0} {:.3} {:.3} {:.3} {:.3}",
        latencies_us.len(),
        achieved,
        at(0.5),
        at(0.99),
        at(0.999),
        at(1.0)
    ))
}

/// When request `k` of connection `c` is due: every `interval` from `start`, the
/// connections staggered across one interval.
fn due_time(start: Instant, interval: Duration, c: usize, k: u64) -> Instant {
    start + interval.mul_f64(k as f64 + c as f64 / CONNECTIONS as f64)
}

/// One connection's due times ([`due_time`]) until `stop`, those from `timed_from` on timed.
struct Schedule {
    start: Instant,
    connection: usize,
    interval: Duration,
    timed_from: Instant,
    stop: Instant,
}

/// Keeps every connection's due times: sleeps to each in turn ([`due_time`]) and tells that
/// connection `k + 1` of its requests are due. Late (the OS woke it late), it catches up
/// without sleeping.
fn pace(clocks: &[tokio::sync::watch::Sender<u64>], start: Instant, interval: Duration, stop: Instant) {
    for slot in 0u64.. {
        let (k, c) = (slot / CONNECTIONS as u64, (slot % CONNECTIONS as u64) as usize);
        let due = due_time(start, interval, c, k);
        if due >= stop {
            // Wake every connection for good: each stops at its own last due time.
            for clock in clocks {
                clock.send_replace(u64::MAX);
            }
            return;
        }
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        clocks[c].send_replace(k + 1);
    }
}

/// One connection's requests, on `schedule`, each sent once `due` (kept by [`pace`]) says
/// it is due. Returns their latencies (µs) and the count sent.
async fn connection(
    mut stream: TcpStream,
    request: Vec<u8>,
    schedule: Schedule,
    mut due_count: tokio::sync::watch::Receiver<u64>,
) -> Result<(Vec<u32>, usize), String> {
    let Schedule {
        start,
        connection,
        interval,
        timed_from,
        stop,
    } = schedule;
    let mut latencies = Vec::new();
    let mut buffer = Vec::with_capacity(16 * 1024);
    let mut due = due_time(start, interval, connection, 0);
    let mut sent = 0u64;
    while due < stop {
        // Free before the request was due: wait for it and time from the send. Still busy:
        // send now and time from when it was due.
        let from = if Instant::now() < due {
            due_count
                .wait_for(|&count| count > sent)
                .await
                .map_err(|_| "the pacer stopped".to_string())?;
            Instant::now()
        } else {
            due
        };
        stream.write_all(&request).await.map_err(|e| format!("write: {e}"))?;
        read_response(&mut stream, &mut buffer).await?;
        if due >= timed_from {
            latencies.push(from.elapsed().as_micros().min(u32::MAX as u128) as u32);
        }
        sent += 1;
        due = due_time(start, interval, connection, sent);
    }
    Ok((latencies, sent as usize))
}

/// Reads one response with a `Content-Length` body; a status other than 2xx is an error.
async fn read_response(stream: &mut TcpStream, buffer: &mut Vec<u8>) -> Result<(), String> {
    buffer.clear();
    let mut chunk = [0u8; 16 * 1024];
    let header_end = loop {
        if let Some(i) = buffer.windows(4).position(|w| w == b"\r\n\r\n") {
            break i + 4;
        }
        let n = stream.read(&mut chunk).await.map_err(|e| format!("read: {e}"))?;
        if n == 0 {
            return Err("the server closed the connection".into());
        }
        buffer.extend_from_slice(&chunk[..n]);
    };
    let head = String::from_utf8_lossy(&buffer[..header_end]).to_ascii_lowercase();
    let status = head.split_whitespace().nth(1).unwrap_or("");
    if !status.starts_with('2') {
        return Err(format!("status {status}"));
    }
    let length: usize = head
        .lines()
        .find_map(|l| l.strip_prefix("content-length:"))
        .and_then(|v| v.trim().parse().ok())
        .ok_or("an answer without Content-Length")?;
    while buffer.len() < header_end + length {
        let n = stream.read(&mut chunk).await.map_err(|e| format!("read: {e}"))?;
        if n == 0 {
            return Err("the server closed the connection mid-answer".into());
        }
        buffer.extend_from_slice(&chunk[..n]);
    }
    if buffer.len() > header_end + length {
        return Err("more bytes than one answer (pipelining is not expected)".into());
    }
    Ok(())
}
