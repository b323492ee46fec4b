//! The output directories of the commands, written above the engines and the figures (a store may run a
//! sweep to draw a figure, so it sits above `sweep`, `gpu` and `render`).
//!
//! - [`sim`]: the output directories of closed-loop runs (`simulate`, and Figs. 11–13 of `paper`).

pub mod sim;
