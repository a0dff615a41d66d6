//! `rig-campaign`: what a lab writes in TOML becomes validated domain types
//! here, and campaigns are planned, executed through the device traits, and
//! stored. It sits between the command line (and the daemon) above and the
//! devices, emulators and model below.

pub mod fixtures;
pub mod limits;
pub mod location;
pub mod operator;
mod parallel;
pub mod plan;
pub mod protocols;
pub mod record;
pub mod results;
pub mod resume;
mod robot_run;
pub mod runner;
pub mod simulate;
pub mod station;
pub mod store;
pub mod sweep_run;
pub mod tracker_role;
pub mod trials;

pub use fixtures::{FixtureError, load_motor, load_robot};
pub use parallel::default_jobs;
pub use plan::{Campaign, load_campaign};
pub use resume::{RecordedRun, load_run};
pub use runner::{Observer, RunError, RunOptions, RunOutcome, run_campaign};
pub use station::{Station, load_station};
