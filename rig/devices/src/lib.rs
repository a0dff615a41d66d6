//! `rig-devices`: one trait per device kind and one module per backend, each
//! driver generic over any `AsyncRead + AsyncWrite` byte stream. It sits
//! between `campaign` (which drives experiments through these traits) and
//! `wire` (whose codecs the drivers speak). It knows no physics: the
//! emulated robot is reached through the same driver over an in-process pipe
//! or a pseudo-terminal.

pub mod capture;
pub mod dyno;
pub mod imageproc;
pub mod readback;
pub mod robot;
pub mod tracker;
pub mod transport;

pub use dyno::{Dsp6001, Dynamometer, DynoError, DynoLink, DynoReading};
pub use imageproc::{ImageprocRobot, RobotLink};
pub use readback::ReadbackReport;
pub use robot::{ReadbackProgress, Robot, RobotError};
pub use tracker::{FileTracker, Tracker, TrackerError};
pub use transport::{ByteStream, TransportError};
