//! Colour: the colormaps and the per-pixel colour rule of a heatmap. A leaf of the crate (it depends on nothing
//! else in it), shared by the GPU heatmap kernel and the CPU renderer so that neither depends on the other.

pub mod colormap;
pub mod heat;

/// An sRGB colour.
pub type Rgb = [u8; 3];
