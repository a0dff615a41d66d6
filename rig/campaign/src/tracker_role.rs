//! The station's tracker role (`[tracker]` in a station file): where a
//! turn-path trial's path on the floor comes from. `kind = "emulated"` is a
//! camera over the twin (`rig_emulator::tracker`), the default on a station
//! whose robot is emulated; `kind = "files"` reads a lab's video-tracking
//! exports (`rig_devices::FileTracker`, docs/tracker-format.md) from a
//! folder beside the station file. The robot runner asks [`TrackerRole::track`]
//! for each trial's track, aligned on the sync event.

use crate::fixtures::{Checker, FixtureError};
use rig_devices::tracker::{FileTracker, TrackerError, read_track_file};
use rig_emulator::BodyPose;
use rig_emulator::tracker::{TrackerConfig, film};
use rig_wire::tracker::Track;
use serde::Deserialize;
use std::path::{Component, Path, PathBuf};
use toml::Spanned;

/// Where tracks come from.
#[derive(Debug, Clone, PartialEq)]
pub enum TrackerRole {
    /// A camera over the twin's floor.
    Emulated(TrackerConfig),
    /// One export per trial in a folder (`trial-NNNN.csv`, the protocol's
    /// name as a subfolder).
    Files(PathBuf),
}

impl TrackerRole {
    /// What it is, for the journal and messages.
    pub fn describe(&self) -> String {
        match self {
            TrackerRole::Emulated(c) => format!(
                "emulated camera: {} frames/s, {} mm and {}° noise, {} ms latency",
                c.frame_rate_hz,
                c.position_noise_m * 1e3,
                c.heading_noise_deg,
                c.latency_s * 1e3
            ),
            TrackerRole::Files(dir) => format!("tracker files in {}", dir.display()),
        }
    }

    /// Trial `trial` of `protocol`'s track. An emulated camera films the
    /// twin's `poses` from the recording's start `sync_t` (twin clock, s),
    /// with its noise drawn from `seed`; the files backend reads
    /// `DIR/PROTOCOL/trial-NNNN.csv`.
    pub fn track(
        &self,
        protocol: &str,
        trial: usize,
        poses: &[BodyPose],
        sync_t: Option<f64>,
        seed: u64,
    ) -> Result<Track, TrackerError> {
        match self {
            TrackerRole::Emulated(config) => {
                let no = |message: &str| TrackerError::NoTrack {
                    trial,
                    message: message.into(),
                };
                let sync_t = sync_t.ok_or_else(|| no("the robot never started its telemetry"))?;
                film(poses, sync_t, config, seed)
                    .ok_or_else(|| no("the camera saw too little of the trial"))
            }
            TrackerRole::Files(dir) => {
                read_track_file(&FileTracker::new(dir.join(protocol)).path_of(trial))
            }
        }
    }
}

/// The `[tracker]` table.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawTrackerRole {
    kind: Spanned<String>,
    frame_rate_hz: Option<Spanned<f64>>,
    position_noise_mm: Option<Spanned<f64>>,
    heading_noise_deg: Option<Spanned<f64>>,
    latency_ms: Option<Spanned<f64>>,
    dir: Option<Spanned<String>>,
}

/// Validate the `[tracker]` table of the station at `path`.
pub fn tracker_role(
    check: &Checker,
    path: &Path,
    raw: &RawTrackerRole,
) -> Result<TrackerRole, FixtureError> {
    let emulated_only = [
        (
            "frame_rate_hz",
            raw.frame_rate_hz.as_ref().map(Spanned::span),
        ),
        (
            "position_noise_mm",
            raw.position_noise_mm.as_ref().map(Spanned::span),
        ),
        (
            "heading_noise_deg",
            raw.heading_noise_deg.as_ref().map(Spanned::span),
        ),
        ("latency_ms", raw.latency_ms.as_ref().map(Spanned::span)),
    ];
    match raw.kind.get_ref().as_str() {
        "emulated" => {
            if let Some(dir) = &raw.dir {
                return Err(check.invalid(
                    dir.span(),
                    "tracker.dir is for kind = \"files\"; an emulated camera films the twin".into(),
                ));
            }
            let d = TrackerConfig::default();
            let value = |v: &Option<Spanned<f64>>, key: &str, lo: f64, hi: f64, default: f64| {
                v.as_ref()
                    .map_or(Ok(default), |v| check.range(key, v, lo, true, hi))
            };
            Ok(TrackerRole::Emulated(TrackerConfig {
                frame_rate_hz: value(
                    &raw.frame_rate_hz,
                    "tracker.frame_rate_hz",
                    100.0,
                    500.0,
                    d.frame_rate_hz,
                )?,
                position_noise_m: value(
                    &raw.position_noise_mm,
                    "tracker.position_noise_mm",
                    0.0,
                    10.0,
                    d.position_noise_m * 1e3,
                )? * 1e-3,
                heading_noise_deg: value(
                    &raw.heading_noise_deg,
                    "tracker.heading_noise_deg",
                    0.0,
                    10.0,
                    d.heading_noise_deg,
                )?,
                latency_s: value(
                    &raw.latency_ms,
                    "tracker.latency_ms",
                    0.0,
                    1000.0,
                    d.latency_s * 1e3,
                )? * 1e-3,
            }))
        }
        "files" => {
            if let Some((key, Some(span))) = emulated_only.iter().find(|(_, s)| s.is_some()) {
                return Err(check.invalid(
                    span.clone(),
                    format!(
                        "tracker.{key} is for kind = \"emulated\"; files carry their own frames"
                    ),
                ));
            }
            let dir = raw.dir.as_ref().ok_or_else(|| {
                check.invalid(
                    raw.kind.span(),
                    "tracker.dir is missing: give the folder of the exports, relative to the station file".into(),
                )
            })?;
            // Confined to the station's folder: a station submitted to the
            // daemon reaches no other files through its tracker.
            let relative = Path::new(dir.get_ref());
            if relative.as_os_str().is_empty()
                || !relative
                    .components()
                    .all(|c| matches!(c, Component::Normal(_)))
            {
                return Err(check.invalid(
                    dir.span(),
                    format!(
                        "tracker.dir = {:?}: give a folder inside the station file's folder (no absolute path, no ..)",
                        dir.get_ref()
                    ),
                ));
            }
            let base = path.parent().unwrap_or(Path::new("."));
            Ok(TrackerRole::Files(base.join(relative)))
        }
        other => Err(check.invalid(
            raw.kind.span(),
            format!("tracker.kind = \"{other}\" is unknown: give \"emulated\" or \"files\""),
        )),
    }
}
