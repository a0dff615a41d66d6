//! Fault knobs for tests and dry runs: lose frames, corrupt bytes, delay
//! replies, reset the robot mid-run. Every fault draws from the seeded RNG
//! it is handed, so a faulty run repeats exactly.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::time::Duration;

/// What to break, and how often.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FaultConfig {
    /// Fraction of frames lost in either direction (0 to 1). A lost request
    /// is reported by the radio as "no ACK"; a lost reply just never arrives.
    pub drop_frames: f64,
    /// Fraction of bytes on the serial line corrupted, in either direction.
    pub corrupt_bytes: f64,
    /// Extra delay before every frame to the host.
    pub reply_delay: Duration,
    /// Robot time (since power-up) at which it resets by itself, once.
    pub reset_after: Option<Duration>,
    /// The robot is off or out of range: the host's radio answers every
    /// request "no ACK", and nothing comes from the robot.
    pub silent: bool,
    /// Fraction of frames, each way, whose length byte gets one bit flipped
    /// (the fault that stalls a decoder that trusts lengths).
    pub flip_length: f64,
}

impl FaultConfig {
    /// Check the fractions are fractions.
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("drop_frames", self.drop_frames),
            ("corrupt_bytes", self.corrupt_bytes),
            ("flip_length", self.flip_length),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(format!(
                    "{name} = {v} is out of range: give a fraction from 0 to 1"
                ));
            }
        }
        Ok(())
    }

    /// Whether this frame is lost.
    pub fn lose_frame(&self, rng: &mut ChaCha8Rng) -> bool {
        self.drop_frames > 0.0 && rng.random::<f64>() < self.drop_frames
    }

    /// Flip one bit of a length byte of the frame starting at each start
    /// byte of `bytes`, for a fraction of them; returns how many.
    pub fn flip_lengths(&self, rng: &mut ChaCha8Rng, bytes: &mut [u8]) -> usize {
        if self.flip_length <= 0.0 {
            return 0;
        }
        let starts: Vec<usize> = (0..bytes.len())
            .filter(|&i| bytes[i] == rig_wire::xbee::START && i + 2 < bytes.len())
            .collect();
        let mut n = 0;
        for i in starts {
            if rng.random::<f64>() < self.flip_length {
                bytes[i + rng.random_range(1..=2)] ^= 1 << rng.random_range(0..8);
                n += 1;
            }
        }
        n
    }

    /// Flip a random bit in a fraction of `bytes`; returns how many.
    pub fn corrupt(&self, rng: &mut ChaCha8Rng, bytes: &mut [u8]) -> usize {
        if self.corrupt_bytes <= 0.0 {
            return 0;
        }
        let mut n = 0;
        for b in bytes.iter_mut() {
            if rng.random::<f64>() < self.corrupt_bytes {
                *b ^= 1 << rng.random_range(0..8);
                n += 1;
            }
        }
        n
    }
}
