//! `rig-wire`: the bytes of rig's links as pure functions, at the bottom of
//! the flow beside `model`. No tokio, no I/O: `devices` wraps these codecs
//! around real streams, and `emulator` speaks them from the robot's side.
//!
//! - [`xbee`]: XBee 802.15.4 API frames (mode 1 and escaped mode 2) and a
//!   streaming decoder that resynchronises after garbage.
//! - [`at`]: AT command frames, local and remote, and their answers.
//! - [`capture`]: the text format of link captures.
//! - [`payload`]: the imageproc payload `[status][type][data]` inside RF data.
//! - [`commands`]: one type per imageproc command, with its encoding, its
//!   decoding and what the robot sends back.
//! - [`telemetry`]: telemetry samples decoded through a layout descriptor.
//! - [`magtrol`]: the dynamometer controller's ASCII command lines.
//! - [`tracker`]: the tracker's CSV file of tracked frames.

pub mod at;
pub mod capture;
pub mod commands;
pub mod magtrol;
pub mod payload;
pub mod segments;
pub mod telemetry;
pub mod tracker;
pub mod xbee;

pub use commands::{Command, HostCommand, Reply};
pub use payload::Payload;
pub use telemetry::{Layout, Sample};
pub use xbee::{ApiMode, Frame, FrameDecoder};
