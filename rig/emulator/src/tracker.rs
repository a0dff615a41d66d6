//! The emulated tracker: a camera over the twin's floor. It films the body's
//! true pose (`RobotTwin::body_pose`, logged at every firmware tick) at a
//! frame rate, with position and heading noise, stamps each frame on its own
//! clock (which starts at its own zero and runs a latency behind the
//! exposure, as a camera stamps frames on arrival), and marks the frame in
//! which the sync event the protocol creates (the robot's telemetry start) is
//! first seen. What it hands over is a `rig_wire::tracker::Track`, the same
//! thing a lab's video-tracking export becomes.

use crate::robot::BodyPose;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rig_wire::tracker::{Track, TrackFrame};

/// How the emulated camera films.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerConfig {
    /// Frames per second, 100 to 500.
    pub frame_rate_hz: f64,
    /// Standard deviation of each coordinate's error, m.
    pub position_noise_m: f64,
    /// Standard deviation of the heading's error, degrees.
    pub heading_noise_deg: f64,
    /// From a frame's exposure to its time stamp, s.
    pub latency_s: f64,
}

impl Default for TrackerConfig {
    /// A 200 frames/s camera over a 1 m field at 1280 px: 0.8 mm a pixel,
    /// located to ~0.3 mm by a marker's centroid; heading from two markers
    /// 5 cm apart to ~0.5°; 10 ms from exposure to the host.
    fn default() -> Self {
        TrackerConfig {
            frame_rate_hz: 200.0,
            position_noise_m: 0.0003,
            heading_noise_deg: 0.5,
            latency_s: 0.010,
        }
    }
}

impl TrackerConfig {
    /// Whether a camera could be so: a message naming the first value that
    /// is not.
    pub fn validate(&self) -> Result<(), String> {
        if !(100.0..=500.0).contains(&self.frame_rate_hz) {
            return Err(format!(
                "frame_rate_hz {}: give 100 to 500 frames per second",
                self.frame_rate_hz
            ));
        }
        if !(0.0..=0.01).contains(&self.position_noise_m) {
            return Err(format!(
                "position_noise_mm {}: give 0 to 10 mm",
                self.position_noise_m * 1e3
            ));
        }
        if !(0.0..=10.0).contains(&self.heading_noise_deg) {
            return Err(format!(
                "heading_noise_deg {}: give 0 to 10 degrees",
                self.heading_noise_deg
            ));
        }
        if !(0.0..=1.0).contains(&self.latency_s) {
            return Err(format!(
                "latency_ms {}: give 0 to 1000 ms",
                self.latency_s * 1e3
            ));
        }
        Ok(())
    }
}

/// Film `poses` (the twin's log, one per tick, in time order): frames from
/// the first pose on, the one marked that is first exposed at or after
/// `sync_t` (twin clock, s), its noise drawn from `seed`. `None` when the
/// log is too short to film or ends before the sync.
pub fn film(poses: &[BodyPose], sync_t: f64, config: &TrackerConfig, seed: u64) -> Option<Track> {
    let rng = &mut ChaCha8Rng::seed_from_u64(seed ^ 0x5452_4143_4B00);
    let (first, last) = (poses.first()?, poses.last()?);
    let period = 1.0 / config.frame_rate_hz;
    let frames = ((last.t - first.t) / period).floor() as usize + 1;
    let position = Normal::new(0.0, config.position_noise_m).ok()?;
    let heading = Normal::new(0.0, config.heading_noise_deg).ok()?;
    let mut out = Vec::with_capacity(frames);
    let mut sync = None;
    let mut at = 0;
    for k in 0..frames {
        let exposure = first.t + k as f64 * period;
        // The poses either side of the exposure, linearly between them.
        while at + 1 < poses.len() && poses[at + 1].t <= exposure {
            at += 1;
        }
        let a = poses[at];
        let b = poses.get(at + 1).copied().unwrap_or(a);
        let w = if b.t > a.t {
            ((exposure - a.t) / (b.t - a.t)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let lerp = |p: f64, q: f64| p + w * (q - p);
        if sync.is_none() && exposure >= sync_t - 1e-9 {
            sync = Some(k);
        }
        out.push(TrackFrame {
            // The camera's own clock: its first frame at zero, stamped a
            // latency after exposure.
            t: k as f64 * period + config.latency_s,
            x: lerp(a.x, b.x) + position.sample(rng),
            y: lerp(a.y, b.y) + position.sample(rng),
            heading_deg: Some(lerp(a.heading_deg, b.heading_deg) + heading.sample(rng)),
        });
    }
    if out.len() < 3 {
        return None;
    }
    Some(Track {
        frames: out,
        sync: sync?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn straight(ms: u64) -> Vec<BodyPose> {
        (0..ms)
            .map(|i| BodyPose {
                t: i as f64 * 1e-3 + 2.0,
                x: 0.32 * i as f64 * 1e-3,
                y: 0.0,
                heading_deg: 0.0,
            })
            .collect()
    }

    #[test]
    fn a_noiseless_camera_sees_the_pose_at_its_frame_rate_aligned_on_the_sync() {
        let config = TrackerConfig {
            frame_rate_hz: 300.0,
            position_noise_m: 0.0,
            heading_noise_deg: 0.0,
            latency_s: 0.05,
        };
        let track = film(&straight(1000), 2.1, &config, 1).unwrap();
        assert_eq!(track.frames.len(), 300);
        // 2.1 s is 0.1 s after the first pose: frame 30 at 300 frames/s.
        assert_eq!(track.sync, 30);
        let aligned = track.aligned();
        for f in &aligned {
            // Twin time of the frame is 2.1 + aligned t: x = 0.32 (t + 0.1).
            assert!((f.x - 0.32 * (f.t + 0.1)).abs() < 1e-9, "{f:?}");
        }
    }

    #[test]
    fn a_camera_out_of_range_is_named() {
        let mut c = TrackerConfig::default();
        assert_eq!(c.validate(), Ok(()));
        c.frame_rate_hz = 60.0;
        assert!(c.validate().unwrap_err().contains("100 to 500"));
        c = TrackerConfig {
            latency_s: 2.0,
            ..TrackerConfig::default()
        };
        assert!(c.validate().unwrap_err().contains("latency_ms"));
    }

    #[test]
    fn a_log_that_ends_before_the_sync_films_nothing() {
        assert_eq!(
            film(&straight(100), 5.0, &TrackerConfig::default(), 1),
            None
        );
        assert_eq!(film(&[], 0.0, &TrackerConfig::default(), 1), None);
    }
}
