//! [`Canvas`]: an RGB pixel buffer and the few shapes the pictures are made of (lines, filled
//! discs and polygons), in pixel coordinates. No anti-aliasing: every pixel is one of the
//! [`super::color`] palette's colours, so a GIF holds a frame exactly.
//!
//! A pixel `(i, j)` covers `[i, i + 1) × [j, j + 1)` (x right, y down from the top-left
//! corner); a shape paints the pixels whose centre `(i + ½, j + ½)` lies inside it, so that
//! the same shape gives the same pixels wherever it is drawn from (Rust or Python).

/// An RGB colour.
pub type Rgb = [u8; 3];

/// Most vertices a filled polygon may have.
pub const MAX_POLYGON_VERTICES: usize = 16;

/// A `width × height` RGB picture, row-major from the top row, 3 bytes per pixel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Canvas {
    width: usize,
    height: usize,
    rgb: Vec<u8>,
}

impl Canvas {
    /// A black canvas of `width × height` pixels.
    ///
    /// # Panics
    /// If either side is 0.
    pub fn new(width: usize, height: usize) -> Self {
        assert!(
            width > 0 && height > 0,
            "a canvas of {width}×{height} pixels"
        );
        Self {
            width,
            height,
            rgb: vec![0; width * height * 3],
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The pixels: `height` rows of `width` RGB triples, top row first.
    pub fn pixels(&self) -> &[u8] {
        &self.rgb
    }

    /// The colour of pixel `(x, y)`.
    ///
    /// # Panics
    /// If the pixel is outside the canvas.
    pub fn pixel(&self, x: usize, y: usize) -> Rgb {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) outside"
        );
        let i = (y * self.width + x) * 3;
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }

    /// Paints every pixel `color`.
    pub fn fill(&mut self, color: Rgb) {
        for px in self.rgb.chunks_exact_mut(3) {
            px.copy_from_slice(&color);
        }
    }

    /// Paints the pixels `x0..x1` of row `y` (clipped to the canvas).
    fn span(&mut self, y: i64, x0: i64, x1: i64, color: Rgb) {
        if y < 0 || y >= self.height as i64 {
            return;
        }
        let (x0, x1) = (x0.max(0), x1.min(self.width as i64));
        if x0 >= x1 {
            return;
        }
        let row = y as usize * self.width;
        for px in self.rgb[(row + x0 as usize) * 3..(row + x1 as usize) * 3].chunks_exact_mut(3) {
            px.copy_from_slice(&color);
        }
    }

    /// The rows whose pixel centres lie in `[lo, hi]`, clipped to the canvas.
    fn rows(&self, lo: f64, hi: f64) -> std::ops::Range<i64> {
        let first = (lo - 0.5).ceil().max(0.0);
        let last = (hi - 0.5).floor().min(self.height as f64 - 1.0);
        if first.is_nan() || last.is_nan() || first > last {
            return 0..0;
        }
        first as i64..last as i64 + 1
    }

    /// Paints the columns whose centres lie in `[x_lo, x_hi]` on row `y`.
    fn span_between(&mut self, y: i64, x_lo: f64, x_hi: f64, color: Rgb) {
        let x0 = (x_lo - 0.5).ceil();
        let x1 = (x_hi - 0.5).floor() + 1.0;
        if x0.is_finite() && x1.is_finite() {
            let clamp = |v: f64| v.clamp(-1.0, self.width as f64 + 1.0) as i64;
            self.span(y, clamp(x0), clamp(x1), color);
        }
    }

    /// A filled disc of `radius` pixels around `center` (at least its centre pixel).
    pub fn disc(&mut self, center: [f64; 2], radius: f64, color: Rgb) {
        let [cx, cy] = center;
        if !(cx.is_finite() && cy.is_finite() && radius.is_finite()) {
            return;
        }
        let r = radius.max(0.5);
        for y in self.rows(cy - r, cy + r) {
            let dy = y as f64 + 0.5 - cy;
            let half = (r * r - dy * dy).max(0.0).sqrt();
            self.span_between(y, cx - half, cx + half, color);
        }
    }

    /// A filled convex polygon (vertices in order, either orientation; at most
    /// [`MAX_POLYGON_VERTICES`]). Non-finite vertices draw nothing.
    ///
    /// # Panics
    /// With more than [`MAX_POLYGON_VERTICES`] vertices (a programmer error).
    pub fn convex_polygon(&mut self, points: &[[f64; 2]], color: Rgb) {
        assert!(
            points.len() <= MAX_POLYGON_VERTICES,
            "a polygon of {} vertices, at most {MAX_POLYGON_VERTICES}",
            points.len()
        );
        if points.len() < 3 || points.iter().flatten().any(|v| !v.is_finite()) {
            return;
        }
        let lo = points.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min);
        let hi = points
            .iter()
            .map(|p| p[1])
            .fold(f64::NEG_INFINITY, f64::max);
        for y in self.rows(lo, hi) {
            let yc = y as f64 + 0.5;
            let (mut x_lo, mut x_hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for (i, a) in points.iter().enumerate() {
                let b = points[(i + 1) % points.len()];
                let (y0, y1) = (a[1].min(b[1]), a[1].max(b[1]));
                if yc < y0 || yc > y1 {
                    continue;
                }
                let x = if b[1] == a[1] {
                    x_lo = x_lo.min(a[0].min(b[0]));
                    a[0].max(b[0])
                } else {
                    a[0] + (yc - a[1]) * (b[0] - a[0]) / (b[1] - a[1])
                };
                x_lo = x_lo.min(x);
                x_hi = x_hi.max(x);
            }
            if x_lo <= x_hi {
                self.span_between(y, x_lo, x_hi, color);
            }
        }
    }

    /// A segment `a → b` of `width` pixels with square ends (a filled rectangle); a thin one
    /// (`width ≤ 1`) is a one-pixel line: the pixels of its points, at most a pixel apart.
    pub fn line(&mut self, a: [f64; 2], b: [f64; 2], width: f64, color: Rgb) {
        if width <= 1.0 {
            self.thin_line(a, b, color);
            return;
        }
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len = (dx * dx + dy * dy).sqrt();
        if len.is_nan() || len <= 1e-9 {
            self.disc(a, width / 2.0, color);
            return;
        }
        let (nx, ny) = (-dy / len * width / 2.0, dx / len * width / 2.0);
        self.convex_polygon(
            &[
                [a[0] + nx, a[1] + ny],
                [b[0] + nx, b[1] + ny],
                [b[0] - nx, b[1] - ny],
                [a[0] - nx, a[1] - ny],
            ],
            color,
        );
    }

    /// A capsule: the segment `a → b` with round ends, `radius` pixels about it.
    pub fn capsule(&mut self, a: [f64; 2], b: [f64; 2], radius: f64, color: Rgb) {
        self.line(a, b, 2.0 * radius, color);
        self.disc(a, radius, color);
        self.disc(b, radius, color);
    }

    /// The pixels of points at most one pixel apart along `a → b`, its ends included.
    fn thin_line(&mut self, a: [f64; 2], b: [f64; 2], color: Rgb) {
        if a.iter().chain(&b).any(|v| !v.is_finite()) {
            return;
        }
        let limit = 4.0 * (self.width + self.height) as f64;
        let (ax, ay) = (a[0].clamp(-limit, limit), a[1].clamp(-limit, limit));
        let (bx, by) = (b[0].clamp(-limit, limit), b[1].clamp(-limit, limit));
        // Steps of at most one pixel along the longer axis: no gaps.
        let n = (bx - ax).abs().max((by - ay).abs()).ceil() as i64;
        for k in 0..=n {
            let t = if n == 0 { 0.0 } else { k as f64 / n as f64 };
            let x = (ax + (bx - ax) * t).floor() as i64;
            let y = (ay + (by - ay) * t).floor() as i64;
            self.span(y, x, x + 1, color);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RED: Rgb = [255, 0, 0];

    fn count(c: &Canvas, color: Rgb) -> usize {
        c.pixels().chunks_exact(3).filter(|p| *p == color).count()
    }

    #[test]
    fn a_disc_paints_the_pixels_whose_centres_lie_within_its_radius() {
        let mut c = Canvas::new(40, 40);
        c.disc([20.0, 20.0], 10.0, RED);
        let inside = (0..40)
            .flat_map(|y| (0..40).map(move |x| (x, y)))
            .filter(|&(x, y)| {
                let (dx, dy) = (x as f64 + 0.5 - 20.0, y as f64 + 0.5 - 20.0);
                dx * dx + dy * dy <= 100.0
            })
            .count();
        assert_eq!(count(&c, RED), inside);
        assert_eq!(c.pixel(20, 20), RED);
        assert_eq!(c.pixel(0, 0), [0, 0, 0]);
    }

    #[test]
    fn an_axis_aligned_rectangle_paints_its_pixels_exactly() {
        let mut c = Canvas::new(20, 20);
        c.convex_polygon(&[[2.0, 3.0], [12.0, 3.0], [12.0, 8.0], [2.0, 8.0]], RED);
        assert_eq!(count(&c, RED), 10 * 5);
        assert_eq!(c.pixel(2, 3), RED);
        assert_eq!(c.pixel(11, 7), RED);
        assert_eq!(c.pixel(12, 7), [0, 0, 0]);
    }

    #[test]
    fn shapes_outside_the_canvas_are_clipped_and_non_finite_ones_skipped() {
        let mut c = Canvas::new(10, 10);
        c.disc([-100.0, 5.0], 3.0, RED);
        c.line([-1e9, -1e9], [1e9, 1e9], 1.0, RED);
        c.line([f64::NAN, 0.0], [5.0, 5.0], 3.0, RED);
        c.convex_polygon(&[[0.0, 0.0], [f64::INFINITY, 0.0], [0.0, 5.0]], RED);
        c.capsule([5.0, -50.0], [5.0, 50.0], 2.0, RED);
        assert!(count(&c, RED) > 0);
    }

    #[test]
    fn a_thin_line_joins_its_end_pixels() {
        let mut c = Canvas::new(10, 10);
        c.line([0.5, 0.5], [9.5, 4.5], 1.0, RED);
        assert_eq!(c.pixel(0, 0), RED);
        assert_eq!(c.pixel(9, 4), RED);
        assert_eq!(count(&c, RED), 10);
    }
}
