//! # isotherm
//!
//! The command-line front end of the isotherm toolkit: `generate` runs the simulator on a
//! scenario and writes a sequence; `bench` measures the simulator's throughput.

pub mod bench;
