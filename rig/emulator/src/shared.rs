//! [`SharedTwin`]: the firmware twin behind a mutex, as `serve` runs it and
//! its owner (the campaign's operator hands, the tracker) looks at it.
//!
//! `serve` does not wake every millisecond while nothing is due on the link:
//! it lets the twin's control loop fall behind the clock and runs the ticks
//! it owes when it next wakes. Whoever else locks the twin in between gets
//! it caught up first, so every look at it (a pose, the slope progress) and
//! every change to it (the robot lifted off the floor) happens at the same
//! tick as it would with a wake-up every millisecond.

use crate::robot::RobotTwin;
use std::ops::{Deref, DerefMut};
use std::sync::{Arc, LockResult, Mutex, MutexGuard, PoisonError};
use tokio::time::Instant;

/// The twin and how far its control loop has run on the serve loop's clock.
pub(crate) struct Served {
    pub(crate) twin: RobotTwin,
    /// The serve loop's start: tick `k` of its control loop is due at
    /// `epoch + k ms`. `None` until a serve loop runs it.
    pub(crate) epoch: Option<Instant>,
    /// Control-loop ticks run since the epoch.
    pub(crate) ticks: u64,
}

/// Ticks due by `now` on a clock started at `epoch`: every tick whose
/// millisecond has begun, this one's included.
pub(crate) fn ticks_due(epoch: Instant, now: Instant) -> u64 {
    let ms = now.saturating_duration_since(epoch).as_secs_f64() * 1e3;
    // Virtual time moves in whole milliseconds; the margin keeps a float's
    // rounding from losing one.
    (ms + 1e-6).floor() as u64 + 1
}

impl Served {
    /// Run the control-loop ticks owed up to `due` (the twin alone: the
    /// serve loop sleeps only through ticks with nothing for the link).
    pub(crate) fn run_ticks_to(&mut self, due: u64) {
        while self.ticks < due {
            self.twin.tick();
            self.ticks += 1;
        }
    }

    fn catch_up(&mut self) {
        if let Some(epoch) = self.epoch {
            self.run_ticks_to(ticks_due(epoch, Instant::now()));
        }
    }
}

/// A shared twin: `serve_robot` runs it; its owner may look at it (and move
/// the robot about) at any time, and sees it as of the present tick.
#[derive(Clone)]
pub struct SharedTwin(Arc<Mutex<Served>>);

/// The twin, locked.
pub struct TwinGuard<'a>(MutexGuard<'a, Served>);

impl Deref for TwinGuard<'_> {
    type Target = RobotTwin;
    fn deref(&self) -> &RobotTwin {
        &self.0.twin
    }
}

impl DerefMut for TwinGuard<'_> {
    fn deref_mut(&mut self) -> &mut RobotTwin {
        &mut self.0.twin
    }
}

impl SharedTwin {
    /// Share `twin`.
    pub fn new(twin: RobotTwin) -> Self {
        SharedTwin(Arc::new(Mutex::new(Served {
            twin,
            epoch: None,
            ticks: 0,
        })))
    }

    /// Lock the twin, its control loop caught up to the present.
    pub fn lock(&self) -> LockResult<TwinGuard<'_>> {
        match self.0.lock() {
            Ok(mut served) => {
                served.catch_up();
                Ok(TwinGuard(served))
            }
            Err(poisoned) => Err(PoisonError::new(TwinGuard(poisoned.into_inner()))),
        }
    }

    /// The serve loop's own lock: no catching up, it runs the ticks itself.
    pub(crate) fn lock_served(&self) -> MutexGuard<'_, Served> {
        self.0.lock().unwrap_or_else(PoisonError::into_inner)
    }
}
