//! The `Dynamometer` trait and its Magtrol DSP6001 driver over any byte
//! stream. Only `*IDN?` and `OD` are answered by the controller, so those are
//! the queries, each with a timeout (the reference asks for at least 1 s) and
//! a bounded number of tries. An alarm reading releases the brake before it
//! is reported.

use rig_wire::magtrol::{Direction, DynoCommand, LineSplitter, Reading, TorqueUnit};
use std::future::Future;
use std::time::Duration;
use thiserror::Error;
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};
use tokio::time::Instant;

/// One reading in SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DynoReading {
    /// Shaft speed, rpm.
    pub speed_rpm: f64,
    /// Torque, N·m.
    pub torque: f64,
    /// Direction (never `Alarm`: alarms are errors).
    pub direction: Direction,
}

/// A dynamometer command that failed.
#[derive(Debug, Error)]
pub enum DynoError {
    /// A query got no usable answer.
    #[error(
        "dynamometer: {command} got no answer after {tries} tries of {timeout_ms} ms each ({last})"
    )]
    NoAnswer {
        /// The query, as sent.
        command: &'static str,
        /// Tries made.
        tries: u32,
        /// Timeout of each, ms.
        timeout_ms: u128,
        /// What the last try saw.
        last: String,
    },
    /// The controller flagged an alarm; the brake was released.
    #[error("dynamometer: alarm flagged in reading {line:?}; brake released{}", if *released { "" } else { " (release not acknowledged)" })]
    Alarm {
        /// The reading's line.
        line: String,
        /// Whether the release commands went out.
        released: bool,
    },
    /// The stream failed or closed.
    #[error("dynamometer: link: {0}")]
    Link(#[from] std::io::Error),
    /// An argument out of range.
    #[error("dynamometer: {0}")]
    Invalid(String),
}

/// A dynamometer, as a sweep sees it.
pub trait Dynamometer {
    /// Maker, model and firmware revision.
    fn identify(&mut self) -> impl Future<Output = Result<String, DynoError>> + Send;
    /// Torque readout unit for readings and torque points.
    fn set_torque_unit(
        &mut self,
        unit: TorqueUnit,
    ) -> impl Future<Output = Result<(), DynoError>> + Send;
    /// Closed-loop speed control to `rpm`, brake on.
    fn speed_point(&mut self, rpm: f64) -> impl Future<Output = Result<(), DynoError>> + Send;
    /// Closed-loop torque control to `torque` (N·m), brake on.
    fn torque_point(&mut self, torque: f64) -> impl Future<Output = Result<(), DynoError>> + Send;
    /// Open-loop brake current, percent.
    fn brake_current(&mut self, percent: f64)
    -> impl Future<Output = Result<(), DynoError>> + Send;
    /// Brake off, every closed loop off: the motor runs free.
    fn release(&mut self) -> impl Future<Output = Result<(), DynoError>> + Send;
    /// One reading.
    fn read(&mut self) -> impl Future<Output = Result<DynoReading, DynoError>> + Send;
    /// Back to manual control, brake off.
    fn reset(&mut self) -> impl Future<Output = Result<(), DynoError>> + Send;
}

/// How patient to be with the controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DynoLink {
    /// Wait for an answer this long.
    pub reply_timeout: Duration,
    /// Tries per query, the first included.
    pub tries: u32,
}

impl Default for DynoLink {
    fn default() -> Self {
        DynoLink {
            reply_timeout: Duration::from_secs(1),
            tries: 3,
        }
    }
}

/// A DSP6001-compatible controller on a byte stream.
pub struct Dsp6001<S> {
    stream: S,
    link: DynoLink,
    lines: LineSplitter,
    pending: Vec<String>,
    unit: TorqueUnit,
}

impl<S: AsyncRead + AsyncWrite + Unpin + Send> Dsp6001<S> {
    /// A driver over `stream`; readings are taken to be in oz.in (the
    /// controller's power-up unit) until [`Dynamometer::set_torque_unit`].
    pub fn new(stream: S, link: DynoLink) -> Self {
        Dsp6001 {
            stream,
            link,
            lines: LineSplitter::default(),
            pending: Vec::new(),
            unit: TorqueUnit::OzIn,
        }
    }

    /// The readout unit in use.
    pub fn unit(&self) -> TorqueUnit {
        self.unit
    }

    async fn send(&mut self, command: DynoCommand) -> Result<(), DynoError> {
        self.stream.write_all(command.encode().as_bytes()).await?;
        self.stream.flush().await?;
        Ok(())
    }

    /// Throw away anything already received: a late answer to an earlier
    /// query must not be taken for the answer to the next.
    async fn drain(&mut self) -> Result<(), DynoError> {
        self.pending.clear();
        let mut buf = [0u8; 256];
        while let Ok(read) = tokio::time::timeout(Duration::ZERO, self.stream.read(&mut buf)).await
        {
            match read? {
                0 => break,
                n => {
                    self.lines.feed(&buf[..n]);
                }
            }
        }
        self.lines = LineSplitter::default();
        Ok(())
    }

    /// The next line before `deadline`, or `None`.
    async fn next_line(
        &mut self,
        deadline: Instant,
    ) -> Result<Option<Result<String, String>>, DynoError> {
        let mut buf = [0u8; 256];
        loop {
            if !self.pending.is_empty() {
                return Ok(Some(Ok(self.pending.remove(0))));
            }
            match tokio::time::timeout_at(deadline, self.stream.read(&mut buf)).await {
                Err(_) => return Ok(None),
                Ok(Ok(0)) => {
                    return Err(DynoError::Link(std::io::Error::new(
                        std::io::ErrorKind::UnexpectedEof,
                        "the stream closed",
                    )));
                }
                Ok(Ok(n)) => {
                    for line in self.lines.feed(&buf[..n]) {
                        match line {
                            Ok(l) if l.trim().is_empty() => {}
                            Ok(l) => self.pending.push(l),
                            Err(e) => return Ok(Some(Err(e.to_string()))),
                        }
                    }
                }
                Ok(Err(e)) => return Err(e.into()),
            }
        }
    }

    /// Send a query until `accept` takes an answer, at most `tries` times.
    async fn query<T>(
        &mut self,
        command: DynoCommand,
        name: &'static str,
        mut accept: impl FnMut(&str) -> Result<T, String> + Send,
    ) -> Result<T, DynoError> {
        let mut last = String::from("never sent");
        for _ in 0..self.link.tries {
            self.drain().await?;
            self.send(command).await?;
            let deadline = Instant::now() + self.link.reply_timeout;
            last = format!(
                "no answer within {} ms",
                self.link.reply_timeout.as_millis()
            );
            if let Some(line) = self.next_line(deadline).await? {
                match line.and_then(|l| accept(&l).map_err(|e| format!("answer {l:?}: {e}"))) {
                    Ok(t) => return Ok(t),
                    Err(why) => last = why,
                }
            }
        }
        Err(DynoError::NoAnswer {
            command: name,
            tries: self.link.tries,
            timeout_ms: self.link.reply_timeout.as_millis(),
            last,
        })
    }
}

impl<S: AsyncRead + AsyncWrite + Unpin + Send> Dynamometer for Dsp6001<S> {
    async fn identify(&mut self) -> Result<String, DynoError> {
        self.query(DynoCommand::Identify, "*IDN?", |l| Ok(l.trim().to_string()))
            .await
    }

    async fn set_torque_unit(&mut self, unit: TorqueUnit) -> Result<(), DynoError> {
        self.send(DynoCommand::ReadoutUnit(unit)).await?;
        self.unit = unit;
        Ok(())
    }

    async fn speed_point(&mut self, rpm: f64) -> Result<(), DynoError> {
        if !(rpm.is_finite() && rpm >= 0.0) {
            return Err(DynoError::Invalid(format!(
                "speed point {rpm} rpm: give a speed of 0 rpm or more"
            )));
        }
        self.send(DynoCommand::SpeedPoint(rpm)).await
    }

    async fn torque_point(&mut self, torque: f64) -> Result<(), DynoError> {
        if !(torque.is_finite() && torque >= 0.0) {
            return Err(DynoError::Invalid(format!(
                "torque point {torque} N·m: give a torque of 0 or more"
            )));
        }
        let value = torque / self.unit.newton_metres();
        self.send(DynoCommand::TorquePoint(value)).await
    }

    async fn brake_current(&mut self, percent: f64) -> Result<(), DynoError> {
        if !(0.0..=99.99).contains(&percent) {
            return Err(DynoError::Invalid(format!(
                "brake current {percent} %: give 0 to 99.99"
            )));
        }
        self.send(DynoCommand::BrakeCurrent(percent)).await
    }

    async fn release(&mut self) -> Result<(), DynoError> {
        for c in [
            DynoCommand::SpeedOff,
            DynoCommand::TorqueOff,
            DynoCommand::BrakeOff,
        ] {
            self.send(c).await?;
        }
        Ok(())
    }

    async fn read(&mut self) -> Result<DynoReading, DynoError> {
        let unit = self.unit;
        let (line, reading) = self
            .query(DynoCommand::OutputData, "OD", |l| {
                Reading::parse(l)
                    .map(|r| (l.to_string(), r))
                    .map_err(|e| e.to_string())
            })
            .await?;
        if reading.direction == Direction::Alarm {
            let released = self.release().await.is_ok();
            return Err(DynoError::Alarm { line, released });
        }
        Ok(DynoReading {
            speed_rpm: reading.speed_rpm,
            torque: reading.torque * unit.newton_metres(),
            direction: reading.direction,
        })
    }

    async fn reset(&mut self) -> Result<(), DynoError> {
        self.send(DynoCommand::Reset).await
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::{Arc, Mutex};
    use tokio::io::DuplexStream;

    /// A scripted controller: `answer` maps each received line to a reply.
    fn scripted(
        mut answer: impl FnMut(&str) -> Option<String> + Send + 'static,
    ) -> (Dsp6001<DuplexStream>, Arc<Mutex<Vec<String>>>) {
        let (host, mut dyno) = tokio::io::duplex(4096);
        let log = Arc::new(Mutex::new(Vec::new()));
        let seen = log.clone();
        tokio::spawn(async move {
            let mut lines = LineSplitter::default();
            let mut buf = [0u8; 256];
            while let Ok(n) = dyno.read(&mut buf).await {
                if n == 0 {
                    return;
                }
                for line in lines.feed(&buf[..n]).into_iter().flatten() {
                    seen.lock().unwrap().push(line.clone());
                    if let Some(reply) = answer(&line) {
                        let _ = dyno.write_all(reply.as_bytes()).await;
                    }
                }
            }
        });
        (Dsp6001::new(host, DynoLink::default()), log)
    }

    #[tokio::test(start_paused = true)]
    async fn readings_convert_from_the_readout_unit() {
        let (mut d, log) = scripted(|l| (l == "OD").then(|| "S 1500T.7500R\r\n".into()));
        d.set_torque_unit(TorqueUnit::NMm).await.unwrap();
        let r = d.read().await.unwrap();
        assert_eq!(r.speed_rpm, 1500.0);
        assert!((r.torque - 0.75e-3).abs() < 1e-12);
        d.torque_point(0.5e-3).await.unwrap();
        tokio::time::sleep(Duration::from_millis(10)).await;
        assert_eq!(*log.lock().unwrap(), vec!["UR6", "OD", "Q0.5"]);
    }

    #[tokio::test(start_paused = true)]
    async fn an_alarm_releases_the_brake_then_fails() {
        let (mut d, log) = scripted(|l| (l == "OD").then(|| "S    0T0.000A\r\n".into()));
        let e = d.read().await.unwrap_err();
        assert!(matches!(e, DynoError::Alarm { released: true, .. }), "{e}");
        tokio::time::sleep(Duration::from_millis(10)).await;
        assert_eq!(*log.lock().unwrap(), vec!["OD", "N", "Q", "I"]);
        assert!(e.to_string().contains("brake released"));
    }

    #[tokio::test(start_paused = true)]
    async fn a_silent_controller_times_out_naming_the_command() {
        let (mut d, _) = scripted(|_| None);
        let start = Instant::now();
        let e = d.read().await.unwrap_err().to_string();
        assert_eq!(start.elapsed(), Duration::from_secs(3));
        assert_eq!(
            e,
            "dynamometer: OD got no answer after 3 tries of 1000 ms each (no answer within 1000 ms)"
        );
    }

    #[tokio::test(start_paused = true)]
    async fn a_garbled_answer_is_asked_again() {
        let mut first = true;
        let (mut d, _) = scripted(move |l| {
            (l == "OD").then(|| {
                let reply = if first {
                    "S 15#0T 0.75R\r\n"
                } else {
                    "S 1500T 0.75R\r\n"
                };
                first = false;
                reply.to_string()
            })
        });
        assert_eq!(d.read().await.unwrap().speed_rpm, 1500.0);
        let (mut d, _) = scripted(|l| (l == "*IDN?").then(|| "rig,DSP6001 twin,1.0\r\n".into()));
        assert_eq!(d.identify().await.unwrap(), "rig,DSP6001 twin,1.0");
    }
}
