//! `rig-emulator`: devices that speak exactly the bytes the real ones do, so
//! a dry run, a CI test and a lab's own scripts can all point at them. It
//! stands on `model` (the physics) and `wire` (the codecs); `devices` never
//! needs it, and `campaign` joins the two through a pipe or a PTY.
//!
//! - [`robot`]: the imageproc firmware twin of TAYLRoACH on the tail–body
//!   model: queues, control loops, sensors, flash telemetry.
//! - [`radio`]: the XBee module in front of it, with fault injection;
//!   [`registers`]: the AT registers it answers.
//! - [`dyno`]: the dynamometer twin: the tail motor on a hysteresis brake
//!   behind a DSP6001-style controller.
//! - [`tracker`]: a camera over the twin's floor: the body's pose filmed at a
//!   frame rate with noise and latency, marked at the sync event.
//! - [`serve`]: the loop that runs both on a byte stream at 1 kHz, in real
//!   or virtual (paused tokio) time, pacing output to the baud rate, and
//!   waking only when something is due on the link.

pub mod dyno;
pub mod faults;
pub mod radio;
pub mod registers;
pub mod robot;
pub mod serve;
mod shared;
pub mod tracker;

pub use dyno::{DynoFaults, DynoTwin, DynoTwinConfig, serve_dyno};
pub use faults::FaultConfig;
pub use radio::{Radio, RadioIdentity};
pub use robot::{BodyPose, Environment, GroundModel, RobotTwin, TwinConfig};
pub use serve::{
    ClientEvents, Clients, ServeOptions, SharedTwin, serve_robot, serve_robot_to_clients,
};
