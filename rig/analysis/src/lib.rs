//! `rig-analysis`: what a run's numbers mean. Statistics, fits and model
//! predictions over data the campaign stored; below `report`, which renders
//! them, and above `model`, whose predictions it compares with measurement.
//!
//! - [`calibrate`]: `rig calibrate`, fitting a robot file's declared unknowns
//!   to measured means by least squares on the twin.
//! - [`motor_fit`]: the piecewise-linear torque–speed fit of a dynamometer
//!   sweep (the paper's Fig. 5), with residuals and confidence intervals.
//! - [`sweep`]: a sweep's readings from the run store, averaged per point.
//! - [`lag`]: the tail motor's lag from a free-fall flick's yaw rate.
//! - [`path`]: what a path on the floor measures around a turn (time,
//!   radius, speeds, heading error), from tracked poses.
//! - [`predict`]: the model's predictions for a run and its section III figures.
//! - [`results`]: a run's results.csv summarised per condition.
//! - [`stats`]: descriptive statistics, t-tests, confidence intervals, Holm.
//! - [`trials`]: what a trial's telemetry measures (yaw rate over the
//!   actuation, heading error, tail step response): the campaign's evaluator.

pub mod calibrate;
pub mod lag;
pub mod motor_fit;
pub mod path;
pub mod predict;
pub mod results;
pub mod stats;
pub mod sweep;
pub mod trials;

pub use motor_fit::{FitError, MotorFit, TorqueSpeedPoint, fit_motor};
