//! `rig-analysis`: what a run's numbers mean. Statistics, fits and model
//! predictions over data the campaign stored; below `report`, which renders
//! them, and above `model`, whose predictions it compares with measurement.
//!
//! - [`motor_fit`]: the piecewise-linear torque–speed fit of a dynamometer
//!   sweep (the paper's Fig. 5), with residuals and confidence intervals.
//! - [`sweep`]: a sweep's readings from the run store, averaged per point.

pub mod motor_fit;
pub mod sweep;

pub use motor_fit::{FitError, MotorFit, TorqueSpeedPoint, fit_motor};
