//! Byte captures of a device link, and their replay: [`Tap`] wraps any
//! stream and writes every byte in both directions, with its time, to a
//! capture file; [`ReplayStream`] plays a capture back to a driver, so a
//! run's host logic can be run again without the hardware (`rig replay`),
//! and captures of the link at its worst become driver tests.
//!
//! The format (`docs/capture-format.md`, codec in `rig_wire::capture`) is
//! JSON lines: a header, then one record per read or write with its time
//! (tokio time, so a virtual-time run captures virtual time), direction and
//! bytes, as they were read or written (one read's chunk per record).
//!
//! Replay keeps the capture's causality and timing: the device's bytes of a
//! record are handed over once the host has written every byte it wrote
//! before that record, and as long after the host's last write before it as
//! in the capture. What the host writes must be the captured bytes; the
//! first difference fails the link with a message saying where.

use std::collections::VecDeque;
use std::io::Write;
use std::path::Path;
use std::pin::Pin;
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll, Waker};
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::time::{Instant, Sleep};

pub use rig_wire::capture::{CAPTURE_VERSION, Capture, CaptureHeader, Direction, Record, hex};

/// Most bytes a capture file may have, so a replay never loads a huge one.
pub const MAX_CAPTURE_BYTES: u64 = 256 << 20;

/// A capture file that cannot be used.
#[derive(Debug, thiserror::Error)]
#[error("capture {file}: {message}")]
pub struct CaptureError {
    /// The file.
    pub file: String,
    /// What is wrong, with its line where known.
    pub message: String,
}

/// Read a capture file (regular file, at most [`MAX_CAPTURE_BYTES`]).
pub fn read_capture(path: &Path) -> Result<Capture, CaptureError> {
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
        out.write_all(Capture::header_line(header).as_bytes())?;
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
        let line = Capture::record_line(sink.started.elapsed().as_secs_f64(), direction, bytes);
        let written = sink
            .out
            .write_all(line.as_bytes())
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
