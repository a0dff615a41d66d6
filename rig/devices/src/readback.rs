//! Telemetry read-back with verified samples, for the imageproc driver.
//!
//! FLASH_READBACK asks for the first `n` saved samples and the robot sends
//! one packet per sample. A serial line drops and flips bits, and the XBee's
//! 8-bit checksum lets about one damaged frame in 256 through, so a packet is
//! not trusted for being well framed. The rule:
//!
//! - a packet is discarded when its index is outside the request, or when a
//!   field is not finite or outside the range its layout states;
//! - an index is settled by two identical copies (the copy seen most often,
//!   when copies differ; a tie waits for another copy), or by one copy when
//!   nothing on the link was damaged during this read-back (no bad checksum,
//!   false length, broken frame, timed-out frame, byte outside a frame, or
//!   discarded packet);
//! - settled samples must have increasing timestamps; a pair that does not
//!   needs two agreeing copies each;
//! - requests go on, each up to the last unsettled index (a request the
//!   radio reports "no ACK" is sent again, up to the link's tries), until
//!   every index is settled, or three requests in a row bring no copy of an
//!   unsettled index (the robot has nothing more to send), or the request
//!   limit or the time budget is spent: twelve times a full read-back's time
//!   on the line plus 10 s, when the baud rate is known (the budget also
//!   ends a request that is still gathering).

use crate::imageproc::ImageprocRobot;
use crate::robot::{ReadbackProgress, RobotError};
use rig_wire::commands::{self, Command, FlashReadback};
use rig_wire::telemetry::{Layout, Sample};
use rig_wire::xbee::{DecoderStats, Frame, TxOutcome};
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncWrite};
use tokio::time::Instant;

/// How one read-back went.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReadbackReport {
    /// Samples asked for.
    pub requested: u32,
    /// FLASH_READBACK requests sent, resends included.
    pub requests: u32,
    /// Requests the radio reported delivered.
    pub delivered: u32,
    /// Telemetry packets received.
    pub packets: u64,
    /// Packets discarded for an index outside the request.
    pub out_of_range: u64,
    /// Packets discarded for a value that cannot be.
    pub implausible: u64,
    /// Indices that came with differing copies.
    pub conflicting: u32,
    /// Frames the decoder found damaged during the read-back.
    pub damaged_frames: u64,
    /// Bytes it skipped outside any frame meanwhile: on a serial line with
    /// one radio at each end, only a broken frame leaves them.
    pub skipped_bytes: u64,
    /// Whether damage made every sample need two agreeing copies.
    pub confirmed_by_copies: bool,
    /// Bytes received during the read-back.
    pub bytes: u64,
    /// How long it took.
    pub elapsed: Duration,
}

impl ReadbackReport {
    /// The share of a line of `baud` (10 bits a byte) the read-back's
    /// incoming bytes filled.
    pub fn line_fill(&self, baud: u32) -> f64 {
        let seconds = self.elapsed.as_secs_f64();
        if seconds <= 0.0 {
            return 0.0;
        }
        self.bytes as f64 * 10.0 / (f64::from(baud) * seconds)
    }
}

/// Broken frames the decoder saw.
fn damage(s: DecoderStats) -> u64 {
    s.bad_checksum + s.bad_length + s.malformed + s.timed_out
}

/// One distinct copy of a sample's bytes, and how often it came.
#[derive(Debug, Clone)]
struct Copy {
    bytes: Vec<u8>,
    seen: u32,
}

/// Which copy settles an index, if one does.
fn settle(copies: &[Copy], strict: bool, noisy: bool) -> Option<usize> {
    let most = copies.iter().map(|c| c.seen).max()?;
    if most >= 2 {
        let mut best = copies.iter().enumerate().filter(|(_, c)| c.seen == most);
        let (i, _) = best.next()?;
        return best.next().is_none().then_some(i);
    }
    (!noisy && !strict && copies.len() == 1).then_some(0)
}

/// Time a full read-back of `samples` takes on a line of `baud`.
fn line_time(layout: &Layout, samples: u32, baud: u32) -> Duration {
    // Per packet: start, length, checksum (4), RX header (5), payload
    // header (2), the sample.
    let bytes = f64::from(samples) * (layout.size() + 11) as f64;
    Duration::from_secs_f64(bytes * 10.0 / f64::from(baud))
}

/// Read back `samples` verified samples (the rule is in the module docs).
pub(crate) async fn read_back<S: AsyncRead + AsyncWrite + Unpin + Send>(
    robot: &mut ImageprocRobot<S>,
    samples: u32,
    progress: &mut (dyn FnMut(ReadbackProgress) + Send),
) -> Result<Vec<Sample>, RobotError> {
    let started = Instant::now();
    let bytes_before = robot.bytes_in;
    let damage_before = damage(robot.decoder.stats());
    let skipped_before = robot.decoder.stats().skipped_bytes;
    let layout = robot.link.layout.clone();
    let budget = robot
        .link
        .line_baud
        .map(|baud| line_time(&layout, samples, baud) * 12 + Duration::from_secs(10));
    let n = samples as usize;
    let mut copies: Vec<Vec<Copy>> = vec![Vec::new(); n];
    let mut strict = vec![false; n];
    let mut report = ReadbackReport {
        requested: samples,
        ..ReadbackReport::default()
    };
    let mut fruitless = 0;
    let outcome = loop {
        report.damaged_frames = damage(robot.decoder.stats()) - damage_before;
        report.skipped_bytes = robot.decoder.stats().skipped_bytes - skipped_before;
        let noisy = report.damaged_frames > 0
            || report.skipped_bytes > 0
            || report.implausible > 0
            || report.out_of_range > 0;
        report.confirmed_by_copies = noisy;
        let settled = settle_all(&layout, &copies, &mut strict, noisy);
        let unsettled: Vec<u32> = (0..samples)
            .filter(|&i| settled[i as usize].is_none())
            .collect();
        progress(ReadbackProgress {
            received: samples - unsettled.len() as u32,
            total: samples,
            pass: report.requests,
        });
        let Some(&last) = unsettled.last() else {
            let samples = settled
                .iter()
                .zip(&copies)
                .filter_map(|(s, c)| s.map(|i| &c[i].bytes))
                .map(|b| layout.decode(b).expect("only decoded copies are kept"))
                .collect();
            break Ok(samples);
        };
        let spent = budget.is_some_and(|b| started.elapsed() >= b);
        if report.requests >= robot.link.readback_passes || spent || fruitless >= 3 {
            break Err(RobotError::MissingSamples {
                address: robot.link.address,
                requested: samples,
                missing: unsettled,
                passes: report.requests,
            });
        }
        let wanted: Vec<bool> = settled.iter().map(Option::is_none).collect();
        let until = budget.map(|b| started + b);
        let progressed = request(robot, last + 1, &wanted, &mut copies, &mut report, until).await?;
        fruitless = if progressed { 0 } else { fruitless + 1 };
    };
    report.bytes = robot.bytes_in - bytes_before;
    report.elapsed = started.elapsed();
    report.conflicting = copies.iter().filter(|c| c.len() > 1).count() as u32;
    robot.last_readback = Some(report);
    outcome
}

/// Settle every index; a settled pair whose timestamps do not increase is
/// made strict (two agreeing copies each) and settled again.
fn settle_all(
    layout: &Layout,
    copies: &[Vec<Copy>],
    strict: &mut [bool],
    noisy: bool,
) -> Vec<Option<usize>> {
    loop {
        let settled: Vec<Option<usize>> = copies
            .iter()
            .zip(strict.iter())
            .map(|(c, &s)| settle(c, s, noisy))
            .collect();
        let time = |i: usize| {
            settled[i].map(|k| {
                let s = layout.decode(&copies[i][k].bytes).expect("decoded before");
                s.values[layout.time_field]
            })
        };
        let mut changed = false;
        for i in 1..copies.len() {
            if let (Some(a), Some(b)) = (time(i - 1), time(i))
                && b <= a
            {
                for j in [i - 1, i] {
                    let agreed = settled[j].is_some_and(|k| copies[j][k].seen >= 2);
                    if !agreed && !strict[j] {
                        strict[j] = true;
                        changed = true;
                    }
                }
            }
        }
        if !changed {
            return settled;
        }
    }
}

/// One FLASH_READBACK of the first `count` samples: sent again (up to the
/// link's tries) while the radio reports it undelivered, then packets
/// gathered until the last one asked for comes, the robot goes quiet, or
/// `until` (the read-back's budget) passes. A packet of an index past this
/// request but within the read-back (from an earlier, longer request) is a
/// copy like any other. Returns whether any copy of a `wanted` index came.
async fn request<S: AsyncRead + AsyncWrite + Unpin + Send>(
    robot: &mut ImageprocRobot<S>,
    count: u32,
    wanted: &[bool],
    copies: &mut [Vec<Copy>],
    report: &mut ReadbackReport,
    until: Option<Instant>,
) -> Result<bool, RobotError> {
    let payload = FlashReadback(count).payload();
    let mut id = robot.send(&payload).await?;
    report.requests += 1;
    let mut resends = 1;
    let mut progressed = false;
    let layout = robot.link.layout.clone();
    loop {
        let quiet = Instant::now() + robot.link.reply_timeout;
        let deadline = until.map_or(quiet, |u| quiet.min(u));
        let Some(frame) = robot.next_frame(deadline).await? else {
            return Ok(progressed);
        };
        if let Frame::TxStatus { frame_id, outcome } = frame {
            if frame_id != id {
                continue;
            }
            if outcome == TxOutcome::Success {
                report.delivered += 1;
            } else if resends < robot.link.tries {
                id = robot.send(&payload).await?;
                report.requests += 1;
                resends += 1;
            }
            continue;
        }
        let Some(p) = robot.payload_from_robot(&frame) else {
            continue;
        };
        if p.command != commands::TELEMETRY_PACKET {
            continue;
        }
        let Ok(sample) = layout.decode(&p.data) else {
            report.implausible += 1;
            continue;
        };
        report.packets += 1;
        let index = layout.index_of(&sample);
        if index as usize >= copies.len() {
            report.out_of_range += 1;
            continue;
        }
        if layout.implausible(&sample).is_some() {
            report.implausible += 1;
            continue;
        }
        let slot = &mut copies[index as usize];
        match slot.iter_mut().find(|c| c.bytes == p.data) {
            Some(c) => c.seen += 1,
            None => slot.push(Copy {
                bytes: p.data,
                seen: 1,
            }),
        }
        progressed |= wanted[index as usize];
        if index + 1 == count {
            return Ok(progressed);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn copy(b: u8, seen: u32) -> Copy {
        Copy {
            bytes: vec![b],
            seen,
        }
    }

    #[test]
    fn one_copy_settles_only_on_a_clean_link() {
        assert_eq!(settle(&[copy(1, 1)], false, false), Some(0));
        assert_eq!(settle(&[copy(1, 1)], false, true), None);
        assert_eq!(settle(&[copy(1, 1)], true, false), None);
        assert_eq!(settle(&[], false, false), None);
    }

    #[test]
    fn differing_copies_settle_on_the_one_seen_most() {
        assert_eq!(settle(&[copy(1, 1), copy(2, 1)], false, false), None);
        assert_eq!(settle(&[copy(1, 1), copy(2, 2)], false, true), Some(1));
        assert_eq!(
            settle(&[copy(1, 2), copy(2, 2)], false, true),
            None,
            "a tie waits for another copy"
        );
    }
}
