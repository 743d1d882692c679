//! The `epimech` program's jobs, as library functions so that tests and other codes can
//! call them: a wound run with its outputs, parameter sweeps, and the data loop.

pub mod run;
