// Numerical code indexes matrices and joints by position on purpose; iterator rewrites hide the math.
#![allow(clippy::needless_range_loop)]

//! forcesweep: the force sensitivity measures of Žlajpah & Nemec for redundant planar arms — an f64 reference
//! path ([`cpu`]), the arm model ([`model`]) and the command-line interface ([`cli`]).

pub mod bench;
pub mod capability;
pub mod cli;
pub mod colour;
pub mod cpu;
pub mod gpu;
pub mod model;
pub mod montecarlo;
pub mod paper;
pub mod render;
pub mod sim;
pub mod spec;
pub mod store;
pub mod sweep;
pub mod util;
pub mod validate;
