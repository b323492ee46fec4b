//! Pictures: heatmaps of sweep fields (rendered off-screen on the GPU through [`crate::gpu::heatmap`], or by
//! the CPU twin in [`heatmap`]), arm drawings, polar plots and line charts, composed on a [`canvas::Canvas`]
//! and written as PNG.

// drawing calls take positions, sizes and colours one by one, as plotting libraries do
#![allow(clippy::too_many_arguments)]

pub mod canvas;
pub mod capability;
/// The colormaps live in the [`crate::colour`] leaf; re-exported here for the drawing code.
pub use crate::colour::colormap;
pub mod figures;
pub mod heatmap;
pub mod manifold;
pub mod mcfig;
pub mod plots;
pub mod simfig;
