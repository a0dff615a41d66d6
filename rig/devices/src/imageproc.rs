//! The imageproc robot driver: the `Robot` trait over XBee API frames on any
//! byte stream (a serial port to the lab's radio, a pseudo-terminal, or an
//! in-process pipe to the firmware twin).
//!
//! Commands the firmware echoes are confirmed by their echo; commands it does
//! not answer are confirmed by the radio's TX status. Either way a command is
//! sent again after a timeout or a failed status, a bounded number of times,
//! and an error names the command and the robot's address. Read-back collects
//! samples by index and asks again for what is missing: every sample, or an
//! error listing the missing indices.

use crate::robot::{ReadbackProgress, Robot, RobotError};
use rig_wire::commands::{
    Command, EraseSectors, MoveKind, MoveSegment, PidGains, SetMoveQueue, SetPidGains,
    SetSteeringGains, SetTailGains, SetTailQueue, SetThrustClosedLoop, SoftwareReset,
    StartTelemetry, TailSegment, WhoAmI,
};
use rig_wire::payload::Payload;
use rig_wire::telemetry::{Layout, Sample};
use rig_wire::xbee::{ApiMode, DecoderStats, Frame, FrameDecoder, TxOutcome};
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};
use tokio::time::Instant;

/// How to reach one robot, and how patient to be with it.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotLink {
    /// The robot's 16-bit radio address.
    pub address: u16,
    /// The radios' API mode.
    pub api_mode: ApiMode,
    /// How long to wait for a confirmation before sending again.
    pub reply_timeout: Duration,
    /// How long to wait for ERASE_SECTORS, which is slow.
    pub erase_timeout: Duration,
    /// Tries per command, the first included.
    pub tries: u32,
    /// Read-back requests at most, the first included.
    pub readback_passes: u32,
    /// A frame whose bytes stop coming for this long is given up (its
    /// length was false); the decoder then scans on from its next byte.
    pub frame_gap: Duration,
    /// The serial line's baud rate, when there is one: read-back's time
    /// budget scales with it.
    pub line_baud: Option<u32>,
    /// The firmware's telemetry layout.
    pub layout: Layout,
    /// Leg set point counts per hertz of leg frequency.
    pub thrust_counts_per_hz: f64,
}

impl RobotLink {
    /// Defaults for a robot at `address` speaking `layout`: API mode 1,
    /// 300 ms replies, 4 tries, 20 s erase, 64 read-back requests, a 50 ms
    /// gap inside a frame (a frame of 115 bytes takes 20 ms at 57600 baud),
    /// 100 counts per Hz.
    pub fn new(address: u16, layout: Layout) -> Self {
        RobotLink {
            address,
            api_mode: ApiMode::Unescaped,
            reply_timeout: Duration::from_millis(300),
            erase_timeout: Duration::from_secs(20),
            tries: 4,
            readback_passes: 64,
            frame_gap: Duration::from_millis(50),
            line_baud: None,
            layout,
            thrust_counts_per_hz: 100.0,
        }
    }
}

/// What a frame means to a command waiting for its confirmation.
enum Verdict<T> {
    /// Confirmed.
    Done(T),
    /// Refused: send again at once.
    Retry(String),
    /// Unrelated.
    Ignore,
}

/// An imageproc robot on a byte stream.
pub struct ImageprocRobot<S> {
    stream: S,
    pub(crate) link: RobotLink,
    pub(crate) decoder: FrameDecoder,
    frame_id: u8,
    pub(crate) last_readback: Option<crate::readback::ReadbackReport>,
    pub(crate) bytes_in: u64,
    resends: u64,
}

impl<S: AsyncRead + AsyncWrite + Unpin + Send> ImageprocRobot<S> {
    /// A driver for the robot `link` describes, over `stream`.
    pub fn new(stream: S, link: RobotLink) -> Self {
        ImageprocRobot {
            stream,
            decoder: FrameDecoder::new(link.api_mode),
            link,
            frame_id: 0,
            last_readback: None,
            bytes_in: 0,
            resends: 0,
        }
    }

    /// What the frame decoder has counted (bad checksums and so on).
    pub fn decoder_stats(&self) -> DecoderStats {
        self.decoder.stats()
    }

    /// How the last read-back went: requests, copies, damage seen, bytes
    /// and time.
    pub fn last_readback(&self) -> Option<&crate::readback::ReadbackReport> {
        self.last_readback.as_ref()
    }

    /// Commands sent again so far (a try after the first), over the
    /// driver's life: each one moved what follows it later.
    pub fn resends(&self) -> u64 {
        self.resends
    }

    /// The link settings.
    pub fn link(&self) -> &RobotLink {
        &self.link
    }

    fn link_error(&self, source: std::io::Error) -> RobotError {
        RobotError::Link {
            address: self.link.address,
            source,
        }
    }

    /// Send `payload` to the robot in a TX request; returns its frame id.
    pub(crate) async fn send(&mut self, payload: &Payload) -> Result<u8, RobotError> {
        self.frame_id = self.frame_id.wrapping_add(1).max(1);
        let frame = Frame::TxRequest16 {
            frame_id: self.frame_id,
            destination: self.link.address,
            options: 0,
            data: payload.encode(),
        };
        let bytes = frame
            .encode(self.link.api_mode)
            .map_err(|e| RobotError::Encode {
                address: self.link.address,
                message: e.to_string(),
            })?;
        self.stream
            .write_all(&bytes)
            .await
            .map_err(|e| self.link_error(e))?;
        self.stream.flush().await.map_err(|e| self.link_error(e))?;
        Ok(self.frame_id)
    }

    /// The next frame to arrive before `deadline`, or `None` at the deadline.
    /// A partial frame whose bytes stop for [`RobotLink::frame_gap`] is
    /// given up, so one false length byte never stalls the link.
    pub(crate) async fn next_frame(
        &mut self,
        deadline: Instant,
    ) -> Result<Option<Frame>, RobotError> {
        let mut buf = [0u8; 512];
        let mut quiet_since_expiry = false;
        loop {
            if let Some(frame) = self.decoder.next_frame() {
                return Ok(Some(frame));
            }
            let partial = self.decoder.pending() > 0;
            // The line has been quiet since the last expiry: a frame that
            // starts inside the one given up has had its gap too.
            if partial && quiet_since_expiry {
                self.decoder.expire();
                continue;
            }
            let wait = if partial {
                deadline.min(Instant::now() + self.link.frame_gap)
            } else {
                deadline
            };
            match tokio::time::timeout_at(wait, self.stream.read(&mut buf)).await {
                Err(_) if partial && wait < deadline => {
                    self.decoder.expire();
                    quiet_since_expiry = true;
                }
                Err(_) => return Ok(None),
                Ok(Ok(0)) => {
                    return Err(self.link_error(std::io::Error::new(
                        std::io::ErrorKind::UnexpectedEof,
                        "the stream closed",
                    )));
                }
                Ok(Ok(n)) => {
                    quiet_since_expiry = false;
                    self.bytes_in += n as u64;
                    self.decoder.feed(&buf[..n]);
                }
                Ok(Err(e)) => return Err(self.link_error(e)),
            }
        }
    }

    /// The imageproc payload of an RX packet from this robot.
    pub(crate) fn payload_from_robot(&self, frame: &Frame) -> Option<Payload> {
        match frame {
            Frame::RxPacket16 { source, data, .. } if *source == self.link.address => {
                Payload::decode(data).ok()
            }
            _ => None,
        }
    }

    /// Send `payload` until `judge` confirms a reply, at most `tries` times.
    async fn transact<T>(
        &mut self,
        command: &'static str,
        payload: Payload,
        timeout: Duration,
        mut judge: impl FnMut(&Self, &Frame, u8) -> Verdict<T> + Send,
    ) -> Result<T, RobotError> {
        let mut last = String::from("never sent");
        for try_ in 0..self.link.tries {
            if try_ > 0 {
                self.resends += 1;
            }
            let id = self.send(&payload).await?;
            let deadline = Instant::now() + timeout;
            last = format!("no reply within {} ms", timeout.as_millis());
            while let Some(frame) = self.next_frame(deadline).await? {
                match judge(self, &frame, id) {
                    Verdict::Done(t) => return Ok(t),
                    Verdict::Retry(why) => {
                        last = why;
                        break;
                    }
                    Verdict::Ignore => {}
                }
            }
        }
        Err(RobotError::NotConfirmed {
            address: self.link.address,
            command,
            tries: self.link.tries,
            timeout_ms: timeout.as_millis(),
            last,
        })
    }

    /// A command the firmware echoes: confirmed when the same data comes back.
    async fn echoed<C: Command>(
        &mut self,
        command: &C,
        timeout: Duration,
    ) -> Result<(), RobotError> {
        let payload = command.payload();
        let sent = payload.data.clone();
        self.transact(C::NAME, payload, timeout, move |me, frame, _| {
            match me.payload_from_robot(frame) {
                Some(p) if p.command == C::ID && p.data == sent => Verdict::Done(()),
                _ => Verdict::Ignore,
            }
        })
        .await
    }

    /// A command answered with text under its own id.
    async fn text<C: Command>(&mut self, command: &C) -> Result<String, RobotError> {
        let timeout = self.link.reply_timeout;
        self.transact(C::NAME, command.payload(), timeout, |me, frame, _| match me
            .payload_from_robot(frame)
        {
            Some(p) if p.command == C::ID => Verdict::Done(
                String::from_utf8_lossy(&p.data)
                    .trim_end_matches('\0')
                    .to_string(),
            ),
            _ => Verdict::Ignore,
        })
        .await
    }

    /// A command the firmware does not answer: confirmed by the radio's TX
    /// status for its frame.
    async fn delivered<C: Command>(&mut self, command: &C) -> Result<(), RobotError> {
        let timeout = self.link.reply_timeout;
        self.transact(
            C::NAME,
            command.payload(),
            timeout,
            |_, frame, id| match frame {
                Frame::TxStatus { frame_id, outcome } if *frame_id == id => match outcome {
                    TxOutcome::Success => Verdict::Done(()),
                    other => Verdict::Retry(format!("radio reported {}", other.describe())),
                },
                _ => Verdict::Ignore,
            },
        )
        .await
    }
}

impl<S: AsyncRead + AsyncWrite + Unpin + Send> Robot for ImageprocRobot<S> {
    fn address(&self) -> u16 {
        self.link.address
    }

    async fn who_am_i(&mut self) -> Result<String, RobotError> {
        self.text(&WhoAmI).await
    }

    async fn reset(&mut self) -> Result<(), RobotError> {
        self.text(&SoftwareReset).await.map(|_| ())
    }

    async fn set_pid_gains(&mut self, gains: SetPidGains) -> Result<(), RobotError> {
        self.echoed(&gains, self.link.reply_timeout).await
    }

    async fn set_steering_gains(&mut self, gains: SetSteeringGains) -> Result<(), RobotError> {
        self.echoed(&gains, self.link.reply_timeout).await
    }

    async fn set_tail_gains(&mut self, gains: PidGains) -> Result<(), RobotError> {
        self.echoed(&SetTailGains(gains), self.link.reply_timeout)
            .await
    }

    async fn set_thrust_closed_loop(
        &mut self,
        leg_hz: f64,
        duration: Duration,
        telemetry_samples: u16,
    ) -> Result<(), RobotError> {
        let counts = (leg_hz * self.link.thrust_counts_per_hz).round();
        let ms = duration.as_millis();
        if !(0.0..=f64::from(i16::MAX)).contains(&counts) || ms > u128::from(u16::MAX) {
            return Err(RobotError::Invalid {
                address: self.link.address,
                message: format!(
                    "SET_THRUST_CLOSED_LOOP: {leg_hz} Hz for {ms} ms is out of range: give 0 to {:.0} Hz for at most 65535 ms",
                    f64::from(i16::MAX) / self.link.thrust_counts_per_hz
                ),
            });
        }
        let counts = counts as i16;
        let command = SetThrustClosedLoop {
            left: counts,
            left_ms: ms as u16,
            right: counts,
            right_ms: ms as u16,
            telemetry_samples,
        };
        self.delivered(&command).await
    }

    async fn set_move_queue(&mut self, segments: &[MoveSegment]) -> Result<(), RobotError> {
        // A flush first, in the same packet: a copy applied twice (its TX
        // status lost, so sent again) then queues the segments once.
        let mut all = vec![flush_segment()];
        all.extend_from_slice(segments);
        for chunk in all.chunks(SetMoveQueue::MAX_PER_PACKET) {
            self.delivered(&SetMoveQueue(chunk.to_vec())).await?;
        }
        Ok(())
    }

    async fn set_tail_queue(&mut self, segments: &[TailSegment]) -> Result<(), RobotError> {
        // An idle segment of no duration first: the tail queue's flush (as
        // in `stop`), so a resent copy does not queue the segments twice.
        let mut all = vec![TailSegment::idle(0)];
        all.extend_from_slice(segments);
        for chunk in all.chunks(SetTailQueue::MAX_PER_PACKET) {
            self.delivered(&SetTailQueue(chunk.to_vec())).await?;
        }
        Ok(())
    }

    async fn erase(&mut self, samples: u32) -> Result<(), RobotError> {
        self.echoed(&EraseSectors(samples), self.link.erase_timeout)
            .await
    }

    async fn start_telemetry(&mut self, samples: u32) -> Result<(), RobotError> {
        self.delivered(&StartTelemetry(samples)).await
    }

    async fn read_back(
        &mut self,
        samples: u32,
        progress: &mut (dyn FnMut(ReadbackProgress) + Send),
    ) -> Result<Vec<Sample>, RobotError> {
        crate::readback::read_back(self, samples, progress).await
    }

    async fn stop(&mut self) -> Result<(), RobotError> {
        // Leg thrust to zero first: the legs are what runs the robot away.
        let zero = SetThrustClosedLoop {
            left: 0,
            left_ms: 0,
            right: 0,
            right_ms: 0,
            telemetry_samples: 0,
        };
        let thrust = self.delivered(&zero).await;
        let legs = self.delivered(&SetMoveQueue(vec![flush_segment()])).await;
        // An idle segment of no duration: the tail queue's flush.
        let idle = TailSegment::idle(0);
        let tail = self.delivered(&SetTailQueue(vec![idle])).await;
        thrust.and(legs).and(tail)
    }
}

/// The move queue's flush: clears what is queued and running.
fn flush_segment() -> MoveSegment {
    MoveSegment {
        input_left: 0,
        input_right: 0,
        duration_ms: 0,
        kind: MoveKind::QueueFlush,
        params: [0; 3],
        steering_type: 0,
        steering_rate: 0,
    }
}

#[cfg(test)]
#[path = "imageproc_tests.rs"]
mod tests;
