//! An RGB raster with anti-aliased thick polylines, shaded bands, rectangles and bitmap text, saved as PNG.

use super::font;
use super::{PlotError, Result};
use std::io::{BufWriter, Write};
use std::path::Path;

/// An 8-bit RGB colour.
pub type Rgb = [u8; 3];

/// `a` moved towards `b` by `t` in [0, 1], rounded per channel.
pub fn mix(a: Rgb, b: Rgb, t: f64) -> Rgb {
    let ch = |x: u8, y: u8| (f64::from(x) + (f64::from(y) - f64::from(x)) * t).round() as u8;
    [ch(a[0], b[0]), ch(a[1], b[1]), ch(a[2], b[2])]
}

/// A pixel rectangle, `x0..x1` by `y0..y1` (end exclusive).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rect {
    pub x0: i64,
    pub y0: i64,
    pub x1: i64,
    pub y1: i64,
}

impl Rect {
    fn width(&self) -> usize {
        (self.x1 - self.x0).max(0) as usize
    }
    fn height(&self) -> usize {
        (self.y1 - self.y0).max(0) as usize
    }
}

/// An image being drawn.
pub struct Canvas {
    width: usize,
    height: usize,
    rgb: Vec<u8>,
}

impl Canvas {
    /// A `width` by `height` image filled with `background`.
    pub fn new(width: usize, height: usize, background: Rgb) -> Self {
        Self {
            width,
            height,
            rgb: background.repeat(width * height),
        }
    }

    fn index(&self, x: i64, y: i64) -> Option<usize> {
        (x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height)
            .then(|| (y as usize * self.width + x as usize) * 3)
    }

    /// Blends `colour` over the pixel at `(x, y)` with opacity `alpha`; outside the image does nothing.
    pub fn blend(&mut self, x: i64, y: i64, colour: Rgb, alpha: f64) {
        if let Some(i) = self.index(x, y) {
            let old = [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]];
            let new = mix(old, colour, alpha.clamp(0.0, 1.0));
            self.rgb[i..i + 3].copy_from_slice(&new);
        }
    }

    /// Fills `r` with `colour`.
    pub fn fill(&mut self, r: Rect, colour: Rgb) {
        for y in r.y0..r.y1 {
            for x in r.x0..r.x1 {
                self.blend(x, y, colour, 1.0);
            }
        }
    }

    /// Draws `text` with its top-left corner at `(x, y)`.
    pub fn text(&mut self, text: &str, x: i64, y: i64, scale: usize, colour: Rgb) {
        font::for_each_pixel(text, x, y, scale, |px, py| self.blend(px, py, colour, 1.0));
    }

    /// Draws `text` turned a quarter anticlockwise (read bottom to top), its box's top-left at `(x, y)`.
    pub fn text_up(&mut self, text: &str, x: i64, y: i64, scale: usize, colour: Rgb) {
        let len = font::text_width(text, scale) as i64;
        font::for_each_pixel(text, 0, 0, scale, |px, py| {
            self.blend(x + py, y + len - 1 - px, colour, 1.0)
        });
    }

    /// Draws a polyline through `points` (pixel coordinates) `width` pixels thick, anti-aliased,
    /// clipped to `clip`. One point draws a dot.
    pub fn polyline(&mut self, points: &[(f64, f64)], width: f64, colour: Rgb, clip: Rect) {
        let mut cover = vec![0f32; clip.width() * clip.height()];
        let reach = width / 2.0 + 0.5;
        let segments = points.windows(2).map(|w| (w[0], w[1])).chain(
            points
                .first()
                .filter(|_| points.len() == 1)
                .map(|&p| (p, p)),
        );
        for (a, b) in segments {
            let x0 = ((a.0.min(b.0) - reach).floor() as i64).max(clip.x0);
            let x1 = ((a.0.max(b.0) + reach).ceil() as i64).min(clip.x1);
            let y0 = ((a.1.min(b.1) - reach).floor() as i64).max(clip.y0);
            let y1 = ((a.1.max(b.1) + reach).ceil() as i64).min(clip.y1);
            for y in y0..y1 {
                for x in x0..x1 {
                    let d = distance_to_segment((x as f64 + 0.5, y as f64 + 0.5), a, b);
                    let c = (reach - d).clamp(0.0, 1.0) as f32;
                    let k = (y - clip.y0) as usize * clip.width() + (x - clip.x0) as usize;
                    cover[k] = cover[k].max(c);
                }
            }
        }
        self.apply(&cover, clip, colour, 1.0);
    }

    /// Shades the area between `top` and `bottom` (pixel y as functions of pixel x, given at the
    /// ascending x of `columns`, linear in between) with `colour` at opacity `alpha`, clipped to `clip`.
    pub fn band(&mut self, columns: &[(f64, f64, f64)], colour: Rgb, alpha: f64, clip: Rect) {
        let (Some(first), Some(last)) = (columns.first(), columns.last()) else {
            return;
        };
        let mut cover = vec![0f32; clip.width() * clip.height()];
        let x0 = (first.0.floor() as i64).max(clip.x0);
        let x1 = (last.0.ceil() as i64).min(clip.x1);
        for x in x0..x1 {
            let cx = (x as f64 + 0.5).clamp(first.0, last.0);
            let k = columns
                .partition_point(|c| c.0 < cx)
                .clamp(1, columns.len().max(2) - 1);
            let (lo, hi) = if columns.len() == 1 {
                (first, first)
            } else {
                (&columns[k - 1], &columns[k])
            };
            let t = if hi.0 > lo.0 {
                (cx - lo.0) / (hi.0 - lo.0)
            } else {
                0.0
            };
            let a = lo.1 + t * (hi.1 - lo.1);
            let b = lo.2 + t * (hi.2 - lo.2);
            let (top, bottom) = (a.min(b), a.max(b));
            let y0 = (top.floor() as i64).max(clip.y0);
            let y1 = (bottom.ceil() as i64).min(clip.y1);
            for y in y0..y1 {
                let overlap = (bottom.min(y as f64 + 1.0) - top.max(y as f64)).clamp(0.0, 1.0);
                let k = (y - clip.y0) as usize * clip.width() + (x - clip.x0) as usize;
                cover[k] = cover[k].max(overlap as f32);
            }
        }
        self.apply(&cover, clip, colour, alpha);
    }

    fn apply(&mut self, cover: &[f32], clip: Rect, colour: Rgb, alpha: f64) {
        for (k, &c) in cover.iter().enumerate() {
            if c > 0.0 {
                let x = clip.x0 + (k % clip.width()) as i64;
                let y = clip.y0 + (k / clip.width()) as i64;
                self.blend(x, y, colour, alpha * f64::from(c));
            }
        }
    }

    /// Writes the image as an 8-bit RGB PNG, via a temporary file renamed into place so that a
    /// reader never sees half a file.
    pub fn save_png(&self, out: &Path) -> Result<()> {
        let write_err = |e: &dyn std::fmt::Display| PlotError::Write {
            path: out.display().to_string(),
            message: e.to_string(),
        };
        let mut tmp_name = out.file_name().unwrap_or_default().to_os_string();
        tmp_name.push(format!(".{}.tmp", std::process::id()));
        let tmp = out.with_file_name(tmp_name);
        let result = (|| -> std::result::Result<(), Box<dyn std::error::Error>> {
            let mut file = BufWriter::new(std::fs::File::create(&tmp)?);
            let mut encoder = png::Encoder::new(&mut file, self.width as u32, self.height as u32);
            encoder.set_color(png::ColorType::Rgb);
            encoder.set_depth(png::BitDepth::Eight);
            let mut writer = encoder.write_header()?;
            writer.write_image_data(&self.rgb)?;
            writer.finish()?;
            file.flush()?;
            drop(file);
            std::fs::rename(&tmp, out)?;
            Ok(())
        })();
        result.map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            write_err(&e)
        })
    }

    /// The colour at `(x, y)`, for tests.
    #[cfg(test)]
    pub fn pixel(&self, x: i64, y: i64) -> Option<Rgb> {
        self.index(x, y)
            .map(|i| [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]])
    }
}

fn distance_to_segment(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (qx, qy) = (a.0 + t * dx, a.1 + t * dy);
    ((p.0 - qx).powi(2) + (p.1 - qy).powi(2)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    const WHITE: Rgb = [255, 255, 255];
    const ALL: Rect = Rect {
        x0: 0,
        y0: 0,
        x1: 40,
        y1: 40,
    };

    #[test]
    fn a_thick_line_has_solid_pixels_on_its_centre_and_none_far_away() {
        let mut c = Canvas::new(40, 40, WHITE);
        c.polyline(&[(5.0, 20.5), (35.0, 20.5)], 3.0, [200, 0, 0], ALL);
        assert_eq!(c.pixel(20, 20), Some([200, 0, 0]));
        assert_eq!(c.pixel(20, 10), Some(WHITE));
        // clipped
        let mut c = Canvas::new(40, 40, WHITE);
        let clip = Rect {
            x0: 0,
            y0: 0,
            x1: 10,
            y1: 40,
        };
        c.polyline(&[(5.0, 20.5), (35.0, 20.5)], 3.0, [200, 0, 0], clip);
        assert_eq!(c.pixel(20, 20), Some(WHITE));
        assert_eq!(c.pixel(7, 20), Some([200, 0, 0]));
    }

    #[test]
    fn a_band_blends_its_colour() {
        let mut c = Canvas::new(40, 40, WHITE);
        c.band(
            &[(0.0, 10.0, 30.0), (40.0, 10.0, 30.0)],
            [0, 0, 255],
            0.5,
            ALL,
        );
        assert_eq!(c.pixel(20, 20), Some(mix(WHITE, [0, 0, 255], 0.5)));
        assert_eq!(c.pixel(20, 5), Some(WHITE));
        assert_eq!(c.pixel(20, 35), Some(WHITE));
    }

    #[test]
    fn upright_text_is_the_transpose_of_flat_text() {
        let mut flat = Canvas::new(40, 40, WHITE);
        let mut up = Canvas::new(40, 40, WHITE);
        flat.text("L", 0, 0, 1, [0, 0, 0]);
        up.text_up("L", 0, 0, 1, [0, 0, 0]);
        // 'L' has ink along its left column and bottom row.
        assert_eq!(flat.pixel(0, 0), Some([0, 0, 0]));
        assert_eq!(flat.pixel(4, 6), Some([0, 0, 0]));
        assert_eq!(up.pixel(0, 4), Some([0, 0, 0]));
        assert_eq!(up.pixel(6, 0), Some([0, 0, 0]));
        assert_eq!(up.pixel(0, 0), Some(WHITE));
    }
}
