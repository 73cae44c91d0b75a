//! Pictures of scenes: a software-rasterised contact sheet (rows = scenes, columns = sampled
//! frames × orthographic views) written as PNG. No GPU, no extra crates.
//!
//! - [`raster`]: the RGB image, anti-aliased lines and discs, PNG encoding.
//! - [`font`]: a built-in 5×7 bitmap font.
//! - [`sheet`]: the contact-sheet layout and drawing.
//! - [`shaded`]: z-buffered shaded meshes and the grasp sheet (object + posed hand, three views).

pub mod font;
pub mod raster;
pub mod shaded;
pub mod sheet;

pub use crate::display::person_color;
pub use raster::{Rect, Rgb, RgbImage, encode_png, write_png};
pub use sheet::{SheetOptions, SheetRow, View, render_contact_sheet, sample_frames};

#[cfg(test)]
mod tests;
