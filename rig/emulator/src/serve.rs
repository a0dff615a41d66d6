//! Runs the firmware twin behind its radio on a byte stream: the control
//! loop ticks every millisecond of tokio time (so a paused runtime runs
//! hours of robot time in seconds, and a real one runs in real time), bytes
//! from the host go through the radio to the twin, and the twin's replies go
//! back, paced to the baud rate when asked.
//!
//! The loop does not wake every millisecond: while neither the twin nor the
//! radio has anything due for the link it sleeps to the next tick that
//! does (or to the host's next bytes) and runs the ticks in between then,
//! the twin's alone ([`SharedTwin`] catches them up for anyone else who
//! looks). What goes on the link, and when, is what a wake-up every
//! millisecond gives ([`ServeOptions::every_tick`], and the test that
//! compares the two).

use crate::faults::FaultConfig;
use crate::radio::{Radio, RadioIdentity};
use crate::robot::RobotTwin;
pub use crate::shared::SharedTwin;
use crate::shared::ticks_due;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rig_wire::xbee::ApiMode;
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};
use tokio::sync::{mpsc, watch};

/// How to serve.
#[derive(Debug, Clone, PartialEq)]
pub struct ServeOptions {
    /// The radios' API mode.
    pub api_mode: ApiMode,
    /// Pace output to this baud rate (10 bits a byte); `None` sends at once.
    pub pace_baud: Option<u32>,
    /// What to break.
    pub faults: FaultConfig,
    /// Seed of the faults' draws; `None` takes it from the twin's seed. A
    /// trial run again gets the same robot with other faults.
    pub fault_seed: Option<u64>,
    /// The serial line's rate, for the host radio's `BD` register (and the
    /// pace, with `pace_baud`).
    pub line_baud: u32,
    /// Who the radios say they are.
    pub identity: RadioIdentity,
    /// Wake every millisecond, not only when something is due on the link:
    /// the same bytes at the same times, slower. For the test that shows
    /// it.
    pub every_tick: bool,
}

impl Default for ServeOptions {
    fn default() -> Self {
        ServeOptions {
            api_mode: ApiMode::Unescaped,
            pace_baud: None,
            faults: FaultConfig::default(),
            fault_seed: None,
            line_baud: 57600,
            identity: RadioIdentity::default(),
            every_tick: false,
        }
    }
}

/// Bytes of read-back frames the twin keeps queued at its radio: the
/// firmware sends the next sample once the radio has taken the last.
const READBACK_BACKLOG: usize = 160;

/// Clients coming and going on a pseudo-terminal, for a serve loop that must
/// not hand one client what was meant for the last.
pub struct ClientEvents {
    /// Whether a client has the PTY open, and how often one has closed it.
    pub open: watch::Receiver<Clients>,
    /// Discards what the PTY still holds for its reader (called once the
    /// serve loop's own queued output is dropped).
    pub discard: Box<dyn Fn() + Send + Sync>,
}

/// What a PTY's client events say.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Clients {
    /// Whether a client has it open (after the last event).
    pub present: bool,
    /// Closes seen so far: each makes what was queued for the reader stale.
    pub closes: u64,
}

/// Resolves when `watch` changes; never without one, or once it can change
/// no more.
async fn changed<T>(watch: &mut Option<watch::Receiver<T>>) {
    let alive = match watch {
        Some(w) => w.changed().await.is_ok(),
        None => false,
    };
    if !alive {
        std::future::pending::<()>().await;
    }
}

/// Drop the line's queued output and what the PTY holds: its client left.
fn drop_stale(
    line_out: &mut mpsc::Receiver<Vec<u8>>,
    discard: &Option<Box<dyn Fn() + Send + Sync>>,
) {
    while line_out.try_recv().is_ok() {}
    if let Some(discard) = discard {
        discard();
    }
}

/// The serve loop's side of the link: the radio, the line's pacing, and
/// how many of the control loop's ticks it has done its part of.
struct LinkClock {
    radio: Radio,
    /// Bytes the line may still send (pacing), when paced.
    credit: f64,
    bytes_per_ms: Option<f64>,
    /// Read-back bytes the firmware keeps queued at its radio.
    in_flight: usize,
    /// The reset fault's time, ms, until it has happened.
    reset_after_ms: Option<u64>,
    /// Ticks whose radio work is done.
    io_ticks: u64,
    /// The twin's clock when the loop started (a twin may have run before
    /// it is served): its clock reads `clock0 + k + 1` in tick `k`.
    clock0: u64,
}

impl LinkClock {
    /// The first tick from `io_ticks` on that may have something for the
    /// link without new bytes from the host: what the twin and the radio
    /// have due, and the reset fault. The twin's clock reads
    /// `clock0 + k + 1` in tick `k`, so a thing due at clock `c` falls in
    /// tick `c − clock0 − 1`.
    fn next_due_tick(&self, twin: &RobotTwin) -> u64 {
        let clock = self.clock0 + self.io_ticks;
        let due = [
            twin.next_due_ms(),
            self.radio.next_due_ms(clock),
            self.reset_after_ms,
        ];
        // Nothing due: an hour on, and again then.
        let tick = due
            .into_iter()
            .flatten()
            .map(|at| at.saturating_sub(self.clock0 + 1))
            .min()
            .unwrap_or(self.io_ticks + 3_600_000);
        tick.max(self.io_ticks)
    }

    /// Do the link's part of every tick before `due` (running the twin's
    /// tick first where nobody has yet): what the radio delivers late, the
    /// reset fault, replies, the read-back, the line. Returns the bytes for
    /// the line.
    fn run_to(&mut self, due: u64, twin: &SharedTwin) -> Vec<u8> {
        let mut bytes = Vec::new();
        let mut served = twin.lock_served();
        while self.io_ticks < due {
            let tick = self.io_ticks + 1;
            served.run_ticks_to(tick);
            self.io_ticks = tick;
            let t = &mut served.twin;
            let now = t.clock_ms();
            for payload in self.radio.poll(now) {
                t.handle(&payload);
            }
            if self.reset_after_ms.is_some_and(|at| now >= at) {
                self.reset_after_ms = None;
                t.power_cycle();
            }
            for reply in t.take_replies() {
                self.radio.to_host(&reply, now);
            }
            while self.radio.backlog() < self.in_flight {
                let Some(packet) = t.next_readback_packet() else {
                    break;
                };
                self.radio.to_host_acknowledged(&packet, now);
            }
            // Commands that waited for the read-back may have answered.
            for reply in t.take_replies() {
                self.radio.to_host(&reply, now);
            }
            if let Some(rate) = self.bytes_per_ms {
                self.credit += rate;
            }
            bytes.extend(self.take_for_line(now));
        }
        bytes
    }

    /// What the line may carry now, within the pace.
    fn take_for_line(&mut self, now: u64) -> Vec<u8> {
        let budget = match self.bytes_per_ms {
            None => usize::MAX,
            Some(_) => self.credit.floor() as usize,
        };
        let bytes = self.radio.take_for_line(budget, now);
        if let Some(rate) = self.bytes_per_ms {
            self.credit -= bytes.len() as f64;
            if self.radio.ready() == 0 {
                // An idle line (frames still in the air leave it idle)
                // saves up no more than a tick's worth.
                self.credit = self.credit.min(rate);
            }
        }
        bytes
    }
}

/// Serve `twin` on `stream` until the host side closes it.
pub async fn serve_robot<S>(
    stream: S,
    twin: SharedTwin,
    options: ServeOptions,
) -> std::io::Result<()>
where
    S: AsyncRead + AsyncWrite + Send + 'static,
{
    serve_robot_to_clients(stream, twin, options, None).await
}

/// [`serve_robot`] on a PTY whose clients come and go: when the last one
/// closes it, whatever was on its way to it (in the radio, in the line's
/// queue, in the PTY) is dropped, and so is output while no client has it
/// open, as a real radio's output to a closed port is lost. Bytes from the
/// host prove a client is there, whatever the events say so far.
pub async fn serve_robot_to_clients<S>(
    stream: S,
    twin: SharedTwin,
    options: ServeOptions,
    clients: Option<ClientEvents>,
) -> std::io::Result<()>
where
    S: AsyncRead + AsyncWrite + Send + 'static,
{
    let (mut open, discard) = match clients {
        Some(c) => (Some(c.open), Some(c.discard)),
        None => (None, None),
    };
    let mut writer_open = open.clone();
    // Without client events, the stream's far end is always there.
    let mut present = open.is_none();
    let mut closes = 0;
    let (address, seed) = {
        let t = twin.lock().expect("twin lock");
        (t.config().address, t.config().seed)
    };
    let rng = ChaCha8Rng::seed_from_u64(options.fault_seed.unwrap_or(seed) ^ 0x5241_4449_4F00);
    let radio = Radio::new(options.api_mode, address, options.faults, rng)
        .with_identity(&options.identity)
        .with_baud(options.line_baud);
    // The firmware hands the radio the next read-back packet while fewer
    // than READBACK_BACKLOG bytes wait to go out; frames still in the air
    // (a delay) do not hold it back, so a delay adds latency only.
    let delay_ms = options.faults.reply_delay.as_millis() as usize;
    let in_flight = match options.pace_baud {
        None => READBACK_BACKLOG * (1 + delay_ms),
        Some(baud) => READBACK_BACKLOG + baud as usize / 10_000 * delay_ms,
    };
    let (mut reader, mut writer) = tokio::io::split(stream);
    let (line, mut line_out) = mpsc::channel::<Vec<u8>>(256);
    let write_task = tokio::spawn(async move {
        let mut flushed = 0;
        let mut stale = move |open: &Option<watch::Receiver<Clients>>| {
            let closes = open.as_ref().map_or(0, |o| o.borrow().closes);
            let stale = closes != flushed;
            flushed = closes;
            stale
        };
        loop {
            let bytes = tokio::select! {
                biased;
                () = changed(&mut writer_open) => {
                    if stale(&writer_open) {
                        drop_stale(&mut line_out, &discard);
                    }
                    continue;
                }
                bytes = line_out.recv() => bytes,
            };
            let Some(bytes) = bytes else { break };
            // A write blocked on a PTY nobody reads gives way when its
            // client has closed it: what it holds is stale. Another client
            // event leaves it to finish.
            let mut at = 0;
            let mut failed = false;
            while at < bytes.len() {
                tokio::select! {
                    biased;
                    () = changed(&mut writer_open) => {
                        if stale(&writer_open) {
                            drop_stale(&mut line_out, &discard);
                            break;
                        }
                    }
                    w = writer.write(&bytes[at..]) => match w {
                        Ok(n) if n > 0 => at += n,
                        _ => {
                            failed = true;
                            break;
                        }
                    },
                }
            }
            if failed || writer.flush().await.is_err() {
                break;
            }
        }
    });
    let bytes_per_ms = options.pace_baud.map(|b| f64::from(b) / 10.0 / 1000.0);
    let mut link = LinkClock {
        radio,
        credit: 0.0,
        bytes_per_ms,
        in_flight,
        reset_after_ms: options.faults.reset_after.map(|at| at.as_millis() as u64),
        io_ticks: 0,
        clock0: 0,
    };
    let epoch = tokio::time::Instant::now();
    {
        let mut served = twin.lock_served();
        served.epoch = Some(epoch);
        served.ticks = 0;
        link.clock0 = served.twin.clock_ms();
    }
    let mut buf = vec![0u8; 4096];
    let result = loop {
        // The next tick that may have something for the link; the ticks
        // before it are the twin's alone and run when anything next wakes.
        let next = if options.every_tick {
            link.io_ticks
        } else {
            link.next_due_tick(&twin.lock_served().twin)
        };
        let wake = epoch + Duration::from_millis(next);
        // Biased, not random: in virtual time the same run must be the
        // same bytes in the same order, every time.
        let bytes = tokio::select! {
            biased;
            read = reader.read(&mut buf) => match read {
                Ok(0) => break Ok(()),
                Ok(n) => {
                    present = true;
                    // The firmware's loop up to this millisecond first, this
                    // millisecond's tick included; then the command.
                    let due = ticks_due(epoch, tokio::time::Instant::now());
                    let mut bytes = link.run_to(due, &twin);
                    let mut served = twin.lock_served();
                    let t = &mut served.twin;
                    let now = t.clock_ms();
                    for payload in link.radio.from_host(&buf[..n], now) {
                        t.handle(&payload);
                    }
                    for reply in t.take_replies() {
                        link.radio.to_host(&reply, now);
                    }
                    bytes.extend(link.take_for_line(now));
                    bytes
                }
                Err(e) => break Err(e),
            },
            () = changed(&mut open) => {
                let now = open.as_ref().map(|o| *o.borrow()).unwrap_or_default();
                present = now.present;
                if now.closes != closes {
                    closes = now.closes;
                    link.radio.client_left();
                }
                let clock = twin.lock_served().twin.clock_ms();
                link.take_for_line(clock)
            }
            () = tokio::time::sleep_until(wake) => {
                link.run_to(ticks_due(epoch, tokio::time::Instant::now()), &twin)
            }
        };
        // A host that stops reading overflows the line, as a UART would;
        // with no client, the bytes are lost.
        if present && !bytes.is_empty() && line.try_send(bytes).is_err() && line.is_closed() {
            break Ok(());
        }
    };
    // Nobody runs the twin's loop any more: a look at it no longer ticks.
    twin.lock_served().epoch = None;
    drop(line);
    let _ = write_task.await;
    result
}
