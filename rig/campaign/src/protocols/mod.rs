//! Experiment protocols: each plans its steps and runs them through the
//! device traits only, handing every measurement to the run store as it is
//! taken.

pub mod dyno_sweep;
