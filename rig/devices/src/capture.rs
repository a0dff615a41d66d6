//! Byte captures of a device link, and their replay: [`Tap`] wraps any
//! stream and writes every byte in both directions, with its time, to a
//! capture file; [`ReplayStream`] plays a capture back to a driver, so a
//! run's host logic can be run again without the hardware (`rig replay`),
//! and captures of the link at its worst become driver tests.
//!
//! The format (`docs/capture-format.md`) is JSON lines: a header
//! `{"rig_capture":1,"device":"robot",…}`, then one record per read or write
//! `{"t":0.012345,"d":"h2d","x":"7e0007…"}`: `t` seconds since the capture
//! began (tokio time, so a virtual-time run captures virtual time), `d` the
//! direction (`h2d` host to device, `d2h` device to host), `x` the bytes in
//! hex, as they were read or written (one read's chunk per record).
//!
//! Replay keeps the capture's causality and timing: the device's bytes of a
//! record are handed over once the host has written every byte it wrote
//! before that record, and as long after the host's last write before it as
//! in the capture. What the host writes must be the captured bytes; the
//! first difference fails the link with a message saying where.

use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::io::Write;
use std::path::Path;
use std::pin::Pin;
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll, Waker};
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::time::{Instant, Sleep};

/// The capture format's version.
pub const CAPTURE_VERSION: u32 = 1;

/// Most bytes a capture file may have, so a replay never loads a huge one.
pub const MAX_CAPTURE_BYTES: u64 = 256 << 20;

/// The first line of a capture.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaptureHeader {
    /// Format version, [`CAPTURE_VERSION`].
    pub rig_capture: u32,
    /// Which device's link: `robot`.
    pub device: String,
    /// Where it was captured: a port path, or `emulator`.
    pub port: String,
    /// The line's baud rate.
    pub baud: u32,
    /// The XBee API mode.
    pub api_mode: u8,
    /// The robot's address.
    pub address: u16,
    /// When the capture began, UTC.
    pub started_utc: String,
}

/// Which way bytes went.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Direction {
    /// Host to device.
    #[serde(rename = "h2d")]
    HostToDevice,
    /// Device to host.
    #[serde(rename = "d2h")]
    DeviceToHost,
}

/// One read or write.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRecord {
    t: f64,
    d: Direction,
    x: String,
}

/// One read or write, decoded.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    /// Seconds since the capture began.
    pub t: f64,
    /// Which way.
    pub direction: Direction,
    /// The bytes.
    pub bytes: Vec<u8>,
}

/// A whole capture.
#[derive(Debug, Clone, PartialEq)]
pub struct Capture {
    /// Its header.
    pub header: CaptureHeader,
    /// Its records, in order.
    pub records: Vec<Record>,
}

/// A capture file that cannot be used.
#[derive(Debug, thiserror::Error)]
#[error("capture {file}: {message}")]
pub struct CaptureError {
    /// The file.
    pub file: String,
    /// What is wrong, with its line where known.
    pub message: String,
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn unhex(text: &str) -> Option<Vec<u8>> {
    if !text.len().is_multiple_of(2) {
        return None;
    }
    (0..text.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(text.get(i..i + 2)?, 16).ok())
        .collect()
}

impl Capture {
    /// Read a capture file (regular file, at most [`MAX_CAPTURE_BYTES`]).
    pub fn read(path: &Path) -> Result<Capture, CaptureError> {
        let file = path.display().to_string();
        let fail = |message: String| CaptureError {
            file: file.clone(),
            message,
        };
        let meta = std::fs::metadata(path).map_err(|e| fail(e.to_string().to_lowercase()))?;
        if !meta.is_file() {
            return Err(fail("not a regular file".into()));
        }
        if meta.len() > MAX_CAPTURE_BYTES {
            return Err(fail(format!(
                "{} bytes is over the limit of {MAX_CAPTURE_BYTES}",
                meta.len()
            )));
        }
        let text = std::fs::read_to_string(path).map_err(|e| fail(e.to_string().to_lowercase()))?;
        Capture::parse(&text).map_err(fail)
    }

    /// Parse a capture's text.
    pub fn parse(text: &str) -> Result<Capture, String> {
        let mut lines = text.lines().enumerate();
        let (_, first) = lines.next().ok_or("empty: no header line")?;
        let header: CaptureHeader = serde_json::from_str(first)
            .map_err(|e| format!("line 1: not a capture header: {e}"))?;
        if header.rig_capture != CAPTURE_VERSION {
            return Err(format!(
                "line 1: rig_capture = {} is not a version this rig reads (give {CAPTURE_VERSION})",
                header.rig_capture
            ));
        }
        let mut records = Vec::new();
        let mut last_t = 0.0;
        for (i, line) in lines {
            if line.trim().is_empty() {
                continue;
            }
            let raw: RawRecord = serde_json::from_str(line)
                .map_err(|e| format!("line {}: not a record: {e}", i + 1))?;
            if !(raw.t.is_finite() && raw.t >= last_t) {
                return Err(format!(
                    "line {}: t = {} goes back in time (the line before was {last_t})",
                    i + 1,
                    raw.t
                ));
            }
            last_t = raw.t;
            let bytes = unhex(&raw.x)
                .ok_or_else(|| format!("line {}: x is not an even number of hex digits", i + 1))?;
            records.push(Record {
                t: raw.t,
                direction: raw.d,
                bytes,
            });
        }
        Ok(Capture { header, records })
    }

    /// The bytes one way, all of them in order.
    pub fn bytes(&self, direction: Direction) -> Vec<u8> {
        self.records
            .iter()
            .filter(|r| r.direction == direction)
            .flat_map(|r| r.bytes.iter().copied())
            .collect()
    }
}

/// Where a tap writes: a capture file, one flushed line per record, so a
/// crash loses at most the record being written.
#[derive(Clone)]
pub struct CaptureWriter {
    inner: Arc<Mutex<CaptureSink>>,
}

struct CaptureSink {
    out: std::io::BufWriter<std::fs::File>,
    started: Instant,
    failed: Option<String>,
}

impl CaptureWriter {
    /// Create `path` (not overwriting one that exists) and write `header`.
    pub fn create(path: &Path, header: &CaptureHeader) -> std::io::Result<CaptureWriter> {
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(path)?;
        let mut out = std::io::BufWriter::new(file);
        serde_json::to_writer(&mut out, header)?;
        out.write_all(b"\n")?;
        out.flush()?;
        Ok(CaptureWriter {
            inner: Arc::new(Mutex::new(CaptureSink {
                out,
                started: Instant::now(),
                failed: None,
            })),
        })
    }

    /// Record `bytes` going `direction` now.
    pub fn record(&self, direction: Direction, bytes: &[u8]) {
        if bytes.is_empty() {
            return;
        }
        let mut sink = self.inner.lock().expect("capture lock");
        if sink.failed.is_some() {
            return;
        }
        let raw = RawRecord {
            t: sink.started.elapsed().as_secs_f64(),
            d: direction,
            x: hex(bytes),
        };
        let written = serde_json::to_writer(&mut sink.out, &raw)
            .map_err(std::io::Error::from)
            .and_then(|()| sink.out.write_all(b"\n"))
            .and_then(|()| sink.out.flush());
        if let Err(e) = written {
            // A full disk must not stop the robot's link: the capture says
            // where it broke off, and the run goes on.
            sink.failed = Some(e.to_string());
        }
    }

    /// Why the capture stopped early, if it did.
    pub fn failure(&self) -> Option<String> {
        self.inner.lock().expect("capture lock").failed.clone()
    }
}

/// A stream that writes everything through it to a capture.
pub struct Tap<S> {
    inner: S,
    writer: CaptureWriter,
    /// The tap sits on the device's side (an emulator): what it reads came
    /// from the host.
    device_side: bool,
}

impl<S> Tap<S> {
    /// Tap a host's stream to a device.
    pub fn host(inner: S, writer: CaptureWriter) -> Self {
        Tap {
            inner,
            writer,
            device_side: false,
        }
    }

    /// Tap a device's (an emulator's) stream to its host.
    pub fn device(inner: S, writer: CaptureWriter) -> Self {
        Tap {
            inner,
            writer,
            device_side: true,
        }
    }

    fn read_direction(&self) -> Direction {
        if self.device_side {
            Direction::HostToDevice
        } else {
            Direction::DeviceToHost
        }
    }

    fn write_direction(&self) -> Direction {
        if self.device_side {
            Direction::DeviceToHost
        } else {
            Direction::HostToDevice
        }
    }
}

impl<S: AsyncRead + Unpin> AsyncRead for Tap<S> {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<std::io::Result<()>> {
        let before = buf.filled().len();
        let polled = Pin::new(&mut self.inner).poll_read(cx, buf);
        if let Poll::Ready(Ok(())) = polled {
            let direction = self.read_direction();
            self.writer.record(direction, &buf.filled()[before..]);
        }
        polled
    }
}

impl<S: AsyncWrite + Unpin> AsyncWrite for Tap<S> {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<std::io::Result<usize>> {
        let polled = Pin::new(&mut self.inner).poll_write(cx, buf);
        if let Poll::Ready(Ok(n)) = polled {
            let direction = self.write_direction();
            self.writer.record(direction, &buf[..n]);
        }
        polled
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.inner).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.inner).poll_shutdown(cx)
    }
}

/// A device's bytes waiting for their turn.
struct Pending {
    bytes: Vec<u8>,
    /// Host bytes that must be written first.
    after_host_bytes: usize,
    /// Seconds after the host's last write before it (or after the start).
    delay_s: f64,
}

/// A capture played back as the device's side of the link.
pub struct ReplayStream {
    host_expected: Vec<u8>,
    host_written: usize,
    /// When the host wrote its byte number `k` (the end of each write).
    written_at: Vec<(usize, Instant)>,
    device: VecDeque<Pending>,
    started: Instant,
    sleep: Option<Pin<Box<Sleep>>>,
    waiting_reader: Option<Waker>,
    partial: Vec<u8>,
}

impl ReplayStream {
    /// Play `capture` back. Its clock starts now.
    pub fn new(capture: &Capture) -> Self {
        let mut host_bytes = 0;
        let mut last_host_t = 0.0;
        let mut device = VecDeque::new();
        for r in &capture.records {
            match r.direction {
                Direction::HostToDevice => {
                    host_bytes += r.bytes.len();
                    last_host_t = r.t;
                }
                Direction::DeviceToHost => device.push_back(Pending {
                    bytes: r.bytes.clone(),
                    after_host_bytes: host_bytes,
                    delay_s: (r.t - last_host_t).max(0.0),
                }),
            }
        }
        ReplayStream {
            host_expected: capture.bytes(Direction::HostToDevice),
            host_written: 0,
            written_at: Vec::new(),
            device,
            started: Instant::now(),
            sleep: None,
            waiting_reader: None,
            partial: Vec::new(),
        }
    }

    /// Host bytes the capture still expects.
    pub fn host_bytes_left(&self) -> usize {
        self.host_expected.len() - self.host_written
    }

    /// When the host finished writing its first `count` bytes.
    fn anchor(&self, count: usize) -> Instant {
        if count == 0 {
            return self.started;
        }
        let i = self.written_at.partition_point(|(k, _)| *k < count);
        self.written_at.get(i).map_or(self.started, |(_, at)| *at)
    }
}

impl AsyncRead for ReplayStream {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<std::io::Result<()>> {
        let me = &mut *self;
        if me.partial.is_empty() {
            let Some(next) = me.device.front() else {
                // Everything the device said has been said: a quiet line.
                me.waiting_reader = Some(cx.waker().clone());
                return Poll::Pending;
            };
            if me.host_written < next.after_host_bytes {
                me.waiting_reader = Some(cx.waker().clone());
                return Poll::Pending;
            }
            let due =
                me.anchor(next.after_host_bytes) + std::time::Duration::from_secs_f64(next.delay_s);
            if Instant::now() < due {
                let sleep = me
                    .sleep
                    .get_or_insert_with(|| Box::pin(tokio::time::sleep_until(due)));
                if sleep.deadline() != due {
                    sleep.as_mut().reset(due);
                }
                if sleep.as_mut().poll(cx).is_pending() {
                    return Poll::Pending;
                }
            }
            me.sleep = None;
            me.partial = me.device.pop_front().expect("checked").bytes;
        }
        let n = me.partial.len().min(buf.remaining());
        buf.put_slice(&me.partial[..n]);
        me.partial.drain(..n);
        Poll::Ready(Ok(()))
    }
}

impl AsyncWrite for ReplayStream {
    fn poll_write(
        mut self: Pin<&mut Self>,
        _cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<std::io::Result<usize>> {
        let me = &mut *self;
        let at = me.host_written;
        let expected = &me.host_expected[at.min(me.host_expected.len())..];
        let agree = expected.iter().zip(buf).take_while(|(a, b)| a == b).count();
        if agree < buf.len() {
            let message = if agree == expected.len() {
                format!(
                    "replay: the host sent more than the capture holds (from host byte {}: {})",
                    at + agree,
                    hex(&buf[agree..buf.len().min(agree + 16)])
                )
            } else {
                format!(
                    "replay diverged at host byte {}: the capture has {}, the host sent {}",
                    at + agree,
                    hex(&expected[agree..expected.len().min(agree + 16)]),
                    hex(&buf[agree..buf.len().min(agree + 16)])
                )
            };
            return Poll::Ready(Err(std::io::Error::other(message)));
        }
        me.host_written += buf.len();
        me.written_at.push((me.host_written, Instant::now()));
        if let Some(w) = me.waiting_reader.take() {
            w.wake();
        }
        Poll::Ready(Ok(buf.len()))
    }

    fn poll_flush(self: Pin<&mut Self>, _cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Poll::Ready(Ok(()))
    }

    fn poll_shutdown(self: Pin<&mut Self>, _cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Poll::Ready(Ok(()))
    }
}
