//! The `epimech` program's jobs, as library functions so that tests and other codes can
//! call them: a wound run with its outputs, parameter sweeps, and the data loop.

pub mod check;
pub mod checkpoint;
pub mod diagnose;
pub mod digest;
pub mod folder;
pub mod pace;
pub mod resume;
pub mod run;
pub mod sweep;

/// Errors of the program's jobs, for the binary to print.
pub type JobError = Box<dyn std::error::Error + Send + Sync>;
