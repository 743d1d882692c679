//! The `epimech` program's jobs, as library functions so that tests and other codes can
//! call them: a wound run with its outputs, parameter sweeps, and the data loop.

pub mod check;
pub mod checkpoint;
pub mod diagnose;
pub mod folder;
pub mod pace;
pub mod picture_shots;
pub mod resume;
pub mod run;
mod run_pictures;
pub mod sweep;

/// Errors of the program's jobs, for the binary to print.
pub type JobError = Box<dyn std::error::Error + Send + Sync>;
