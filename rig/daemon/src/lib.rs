//! `rig-daemon`: campaigns queued behind a local HTTP+JSON API, above the
//! campaign runner and the report. It holds no device code: each job runs
//! through `rig_campaign::run_campaign` on its own thread (in virtual time on
//! an emulated station), one campaign per device at a time, and everything
//! about the queue lives in the runs directory so a restart finds it as it
//! was.
//!
//! - [`jobs`]: jobs, their persistence, device locks and the scheduler.
//! - [`api`]: the HTTP routes, authentication, limits and JSON errors.
//! - [`listen`]: the socket: header and idle deadlines, a connection cap.
//! - [`live`]: what the web console shows of a running job (trial figures,
//!   results per condition) and the desk its operator prompts go to.
//! - [`console`]: the web console itself, embedded in the binary.

pub mod api;
pub mod console;
pub mod jobs;
pub mod listen;
pub mod live;

pub use api::{DaemonConfig, serve};
