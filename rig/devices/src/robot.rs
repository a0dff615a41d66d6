//! The `Robot` trait: what an experiment can ask of a legged robot, whatever
//! carries the bytes. The imageproc driver implements it for the lab's robots
//! and for the firmware twin alike.

use rig_wire::commands::{MoveSegment, PidGains, SetPidGains, SetSteeringGains, TailSegment};
use rig_wire::telemetry::Sample;
use std::future::Future;
use std::time::Duration;
use thiserror::Error;

/// How far a telemetry read-back has got.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReadbackProgress {
    /// Distinct samples received so far.
    pub received: u32,
    /// Samples asked for.
    pub total: u32,
    /// Which request this is (1 for the first, more when re-requesting).
    pub pass: u32,
}

/// A robot command that failed.
#[derive(Debug, Error)]
pub enum RobotError {
    /// No confirmation arrived within the timeout, after every resend.
    #[error(
        "robot 0x{address:04X}: {command} not confirmed after {tries} tries of {timeout_ms} ms each ({last})"
    )]
    NotConfirmed {
        /// The robot's 16-bit address.
        address: u16,
        /// The command's name.
        command: &'static str,
        /// Tries made.
        tries: u32,
        /// Timeout of each try, ms.
        timeout_ms: u128,
        /// What the last try saw.
        last: String,
    },
    /// A read-back ended with samples still missing.
    #[error("robot 0x{address:04X}: FLASH_READBACK of {requested} samples still misses {} after {passes} requests: indices {}", missing.len(), list_indices(missing))]
    MissingSamples {
        /// The robot's address.
        address: u16,
        /// Samples asked for.
        requested: u32,
        /// Indices never received.
        missing: Vec<u32>,
        /// Requests made.
        passes: u32,
    },
    /// A command could not be encoded (too long for a packet).
    #[error("robot 0x{address:04X}: {message}")]
    Encode {
        /// The robot's address.
        address: u16,
        /// What was wrong.
        message: String,
    },
    /// The byte stream failed or closed.
    #[error("robot 0x{address:04X}: link: {source}")]
    Link {
        /// The robot's address.
        address: u16,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// An argument out of range.
    #[error("robot 0x{address:04X}: {message}")]
    Invalid {
        /// The robot's address.
        address: u16,
        /// What is wrong and what would be valid.
        message: String,
    },
}

/// Indices as a compact list: runs as `a-b`, at most 20 items shown.
pub fn list_indices(indices: &[u32]) -> String {
    let mut runs: Vec<String> = Vec::new();
    let mut i = 0;
    while i < indices.len() {
        let start = indices[i];
        let mut end = start;
        while i + 1 < indices.len() && indices[i + 1] == end + 1 {
            i += 1;
            end = indices[i];
        }
        runs.push(if start == end {
            start.to_string()
        } else {
            format!("{start}-{end}")
        });
        i += 1;
    }
    if runs.len() > 20 {
        let more = runs.len() - 20;
        runs.truncate(20);
        runs.push(format!("and {more} more runs"));
    }
    runs.join(", ")
}

/// A legged robot with a tail, as an experiment sees it.
pub trait Robot {
    /// The robot's address on its link, for messages.
    fn address(&self) -> u16;
    /// The firmware's version string.
    fn who_am_i(&mut self) -> impl Future<Output = Result<String, RobotError>> + Send;
    /// Software reset; returns once the robot has acknowledged it.
    fn reset(&mut self) -> impl Future<Output = Result<(), RobotError>> + Send;
    /// Gains of the two leg motors' speed loops.
    fn set_pid_gains(
        &mut self,
        gains: SetPidGains,
    ) -> impl Future<Output = Result<(), RobotError>> + Send;
    /// Gains and mode of the legged steering loop.
    fn set_steering_gains(
        &mut self,
        gains: SetSteeringGains,
    ) -> impl Future<Output = Result<(), RobotError>> + Send;
    /// Gains of the tail position loop.
    fn set_tail_gains(
        &mut self,
        gains: PidGains,
    ) -> impl Future<Output = Result<(), RobotError>> + Send;
    /// Run the legs closed-loop at `leg_hz` for `duration`, saving
    /// `telemetry_samples` samples meanwhile (0: none).
    fn set_thrust_closed_loop(
        &mut self,
        leg_hz: f64,
        duration: Duration,
        telemetry_samples: u16,
    ) -> impl Future<Output = Result<(), RobotError>> + Send;
    /// Replace the leg motion queue with `segments`. The driver puts a flush
    /// in the first packet, so a resent copy of it does not queue them twice;
    /// a queue longer than one packet (3 segments after the flush) is sent in
    /// several, and a resent later packet is queued again.
    fn set_move_queue(
        &mut self,
        segments: &[MoveSegment],
    ) -> impl Future<Output = Result<(), RobotError>> + Send;
    /// Replace the tail queue with `segments`, with the same flush first and
    /// the same care for longer queues (5 segments fit after the flush).
    fn set_tail_queue(
        &mut self,
        segments: &[TailSegment],
    ) -> impl Future<Output = Result<(), RobotError>> + Send;
    /// Erase flash room for `samples` samples; returns when the robot is done.
    fn erase(&mut self, samples: u32) -> impl Future<Output = Result<(), RobotError>> + Send;
    /// Start saving `samples` telemetry samples now.
    fn start_telemetry(
        &mut self,
        samples: u32,
    ) -> impl Future<Output = Result<(), RobotError>> + Send;
    /// Read back the first `samples` saved samples, in index order: every one
    /// of them, or an error listing the ones that never came.
    fn read_back(
        &mut self,
        samples: u32,
        progress: &mut (dyn FnMut(ReadbackProgress) + Send),
    ) -> impl Future<Output = Result<Vec<Sample>, RobotError>> + Send;
    /// Stop everything: zero leg thrust, flush the move queue, tail idle.
    fn stop(&mut self) -> impl Future<Output = Result<(), RobotError>> + Send;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn indices_are_listed_as_runs() {
        assert_eq!(list_indices(&[1, 2, 3, 7, 9, 10]), "1-3, 7, 9-10");
        assert_eq!(list_indices(&[]), "");
        let many: Vec<u32> = (0..100).map(|i| i * 2).collect();
        assert!(list_indices(&many).ends_with("and 80 more runs"));
    }
}
