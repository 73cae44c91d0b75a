//! A minimal software rasteriser: an RGB8 image, anti-aliased thick lines (capsules), filled
//! circles and rectangles, all clipped to a rectangle, and PNG output.

use std::path::Path;

use crate::io::{DataError, write_atomic};

/// An 8-bit RGB image, rows top to bottom, `3 * width * height` bytes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RgbImage {
    width: u32,
    height: u32,
    pixels: Vec<u8>,
}

/// A colour, sRGB 0–255.
pub type Rgb = [u8; 3];

/// An integer pixel rectangle `[x0, x1) × [y0, y1)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rect {
    /// Left edge (inclusive).
    pub x0: i64,
    /// Top edge (inclusive).
    pub y0: i64,
    /// Right edge (exclusive).
    pub x1: i64,
    /// Bottom edge (exclusive).
    pub y1: i64,
}

impl Rect {
    /// The rectangle at `(x, y)` of size `w × h`.
    pub fn new(x: i64, y: i64, w: i64, h: i64) -> Rect {
        Rect {
            x0: x,
            y0: y,
            x1: x + w,
            y1: y + h,
        }
    }

    /// The overlap of two rectangles (possibly empty).
    pub fn intersect(self, o: Rect) -> Rect {
        Rect {
            x0: self.x0.max(o.x0),
            y0: self.y0.max(o.y0),
            x1: self.x1.min(o.x1),
            y1: self.y1.min(o.y1),
        }
    }
}

impl RgbImage {
    /// A `width × height` image filled with `background` (each side at least 1 pixel).
    pub fn new(width: u32, height: u32, background: Rgb) -> RgbImage {
        let (width, height) = (width.max(1), height.max(1));
        let n = width as usize * height as usize;
        let mut pixels = Vec::with_capacity(3 * n);
        for _ in 0..n {
            pixels.extend_from_slice(&background);
        }
        RgbImage {
            width,
            height,
            pixels,
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The raw bytes, `RGBRGB…`, rows top to bottom.
    pub fn as_raw(&self) -> &[u8] {
        &self.pixels
    }

    /// The pixel at `(x, y)`, `None` outside the image.
    pub fn get(&self, x: u32, y: u32) -> Option<Rgb> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let i = 3 * (y as usize * self.width as usize + x as usize);
        Some([self.pixels[i], self.pixels[i + 1], self.pixels[i + 2]])
    }

    /// The whole image as a rectangle.
    pub fn bounds(&self) -> Rect {
        Rect::new(0, 0, self.width as i64, self.height as i64)
    }

    /// Blend `color` over the pixel at `(x, y)` with opacity `alpha` (0–1); no-op outside.
    pub fn blend(&mut self, x: i64, y: i64, color: Rgb, alpha: f32) {
        if x < 0
            || y < 0
            || x >= self.width as i64
            || y >= self.height as i64
            || alpha.is_nan()
            || alpha <= 0.0
        {
            return;
        }
        let a = alpha.min(1.0);
        let i = 3 * (y as usize * self.width as usize + x as usize);
        for (px, &c) in self.pixels[i..i + 3].iter_mut().zip(&color) {
            let new = c as f32 * a + *px as f32 * (1.0 - a);
            *px = (new + 0.5).clamp(0.0, 255.0) as u8;
        }
    }

    /// Fill `rect` (clipped to the image) with `color`.
    pub fn fill_rect(&mut self, rect: Rect, color: Rgb) {
        let r = rect.intersect(self.bounds());
        for y in r.y0..r.y1 {
            for x in r.x0..r.x1 {
                self.blend(x, y, color, 1.0);
            }
        }
    }

    /// A 1-pixel outline of `rect`.
    pub fn stroke_rect(&mut self, rect: Rect, color: Rgb) {
        let w = rect.x1 - rect.x0;
        let h = rect.y1 - rect.y0;
        if w <= 0 || h <= 0 {
            return;
        }
        self.fill_rect(Rect::new(rect.x0, rect.y0, w, 1), color);
        self.fill_rect(Rect::new(rect.x0, rect.y1 - 1, w, 1), color);
        self.fill_rect(Rect::new(rect.x0, rect.y0, 1, h), color);
        self.fill_rect(Rect::new(rect.x1 - 1, rect.y0, 1, h), color);
    }

    /// An anti-aliased segment from `a` to `b` with round caps, `radius` pixels around its axis
    /// (half the line width), clipped to `clip`. Coordinates are continuous: pixel `(x, y)`
    /// covers `[x, x+1) × [y, y+1)`. Non-finite input draws nothing.
    pub fn line(
        &mut self,
        a: [f32; 2],
        b: [f32; 2],
        radius: f32,
        color: Rgb,
        alpha: f32,
        clip: Rect,
    ) {
        if !(a.iter().chain(&b).all(|v| v.is_finite()) && radius.is_finite() && radius > 0.0) {
            return;
        }
        let reach = radius + 1.0;
        let r = Rect {
            x0: (a[0].min(b[0]) - reach).floor().max(-1.0e9) as i64,
            y0: (a[1].min(b[1]) - reach).floor().max(-1.0e9) as i64,
            x1: (a[0].max(b[0]) + reach).ceil().min(1.0e9) as i64 + 1,
            y1: (a[1].max(b[1]) + reach).ceil().min(1.0e9) as i64 + 1,
        }
        .intersect(clip)
        .intersect(self.bounds());
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len2 = dx * dx + dy * dy;
        for y in r.y0..r.y1 {
            for x in r.x0..r.x1 {
                let (px, py) = (x as f32 + 0.5 - a[0], y as f32 + 0.5 - a[1]);
                let s = if len2 > 0.0 {
                    ((px * dx + py * dy) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let (ex, ey) = (px - s * dx, py - s * dy);
                let d = (ex * ex + ey * ey).sqrt();
                let cover = (radius + 0.5 - d).clamp(0.0, 1.0);
                self.blend(x, y, color, cover * alpha);
            }
        }
    }

    /// An anti-aliased filled disc of `radius` pixels at `c`, clipped to `clip`.
    pub fn disc(&mut self, c: [f32; 2], radius: f32, color: Rgb, alpha: f32, clip: Rect) {
        self.line(c, c, radius, color, alpha, clip);
    }
}

/// Encode `image` as an 8-bit RGB PNG (deterministic: fixed filter and compression).
pub fn encode_png(image: &RgbImage) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, image.width, image.height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Balanced);
        let mut w = enc.write_header().map_err(|e| e.to_string())?;
        w.write_image_data(&image.pixels)
            .map_err(|e| e.to_string())?;
        w.finish().map_err(|e| e.to_string())?;
    }
    Ok(out)
}

/// Write `image` to `path` as a PNG, atomically.
pub fn write_png(path: &Path, image: &RgbImage) -> Result<(), DataError> {
    let bytes = encode_png(image).map_err(|m| DataError::invalid(path, "image", None, m))?;
    write_atomic(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_are_clipped_and_antialiased() {
        let mut img = RgbImage::new(20, 10, [255, 255, 255]);
        let clip = Rect::new(0, 0, 10, 10);
        img.line([2.0, 5.0], [18.0, 5.0], 1.5, [0, 0, 0], 1.0, clip);
        // Centre of the line is solid, the clipped half untouched.
        assert_eq!(img.get(5, 5), Some([0, 0, 0]));
        assert_eq!(img.get(15, 5), Some([255, 255, 255]));
        // The edge is partially covered.
        let edge = img.get(5, 6).expect("pixel");
        assert!(
            edge[0] > 0 && edge[0] < 255 || edge == [0, 0, 0],
            "{edge:?}"
        );
        assert_eq!(img.get(5, 1), Some([255, 255, 255]));
        // Non-finite and huge coordinates are harmless.
        img.line([f32::NAN, 0.0], [1.0, 1.0], 2.0, [0, 0, 0], 1.0, clip);
        img.line([-1e30, 0.0], [1e30, 3.0], 2.0, [9, 9, 9], 1.0, img.bounds());
        img.disc([1e20, 1e20], 3.0, [0, 0, 0], 1.0, clip);
    }

    #[test]
    fn png_round_trips() {
        let mut img = RgbImage::new(7, 5, [10, 20, 30]);
        img.disc([3.0, 2.5], 2.0, [200, 100, 0], 1.0, img.bounds());
        let bytes = encode_png(&img).expect("encode");
        let mut dec = png::Decoder::new(std::io::Cursor::new(&bytes))
            .read_info()
            .expect("header");
        let mut buf = vec![0; dec.output_buffer_size().expect("size")];
        let info = dec.next_frame(&mut buf).expect("frame");
        assert_eq!((info.width, info.height), (7, 5));
        assert_eq!(info.color_type, png::ColorType::Rgb);
        assert_eq!(&buf[..info.buffer_size()], img.as_raw());
    }

    #[test]
    fn write_png_is_atomic_and_names_the_file_on_error() {
        let dir = tempfile::tempdir().expect("dir");
        let img = RgbImage::new(3, 3, [0, 0, 0]);
        let path = dir.path().join("a.png");
        write_png(&path, &img).expect("write");
        assert_eq!(
            std::fs::read(&path).expect("read"),
            encode_png(&img).expect("encode")
        );
        let missing = dir.path().join("no").join("b.png");
        let err = write_png(&missing, &img).expect_err("missing folder");
        assert!(err.to_string().contains("b.png"), "{err}");
    }
}
