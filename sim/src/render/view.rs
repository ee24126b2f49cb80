//! [`View`]: world coordinates (m; x right, y up) to pixel coordinates (x right, y down).

/// A uniform scale and offset that fits a world box into a canvas, centred.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    center: [f64; 2],
    scale_px_per_m: f64,
    size_px: [f64; 2],
}

impl View {
    /// The view that shows the world box `lo..hi` (m) whole, centred in a `width × height`
    /// canvas with no margin: the box's longer side (relative to the canvas) fills it.
    pub fn fit(lo: [f64; 2], hi: [f64; 2], width: usize, height: usize) -> Self {
        let span = [(hi[0] - lo[0]).max(1e-9), (hi[1] - lo[1]).max(1e-9)];
        let (w, h) = (width as f64, height as f64);
        Self {
            center: [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0],
            scale_px_per_m: (w / span[0]).min(h / span[1]),
            size_px: [w, h],
        }
    }

    /// Pixels per metre.
    pub fn scale_px_per_m(&self) -> f64 {
        self.scale_px_per_m
    }

    /// The pixel coordinates of world point `p` (m).
    pub fn px(&self, p: [f64; 2]) -> [f64; 2] {
        [
            self.size_px[0] / 2.0 + (p[0] - self.center[0]) * self.scale_px_per_m,
            self.size_px[1] / 2.0 - (p[1] - self.center[1]) * self.scale_px_per_m,
        ]
    }

    /// The pixel `(column, row)` that world point `p` falls in (it may be off the canvas).
    pub fn pixel_of(&self, p: [f64; 2]) -> (i64, i64) {
        let [x, y] = self.px(p);
        (x.floor() as i64, y.floor() as i64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_box_is_centred_with_y_up() {
        let v = View::fit([-1.0, 0.0], [1.0, 1.0], 200, 100);
        assert_eq!(v.scale_px_per_m(), 100.0);
        assert_eq!(v.px([0.0, 0.5]), [100.0, 50.0]);
        assert_eq!(v.px([-1.0, 1.0]), [0.0, 0.0]);
        assert_eq!(v.pixel_of([0.999, 0.001]), (199, 99));
    }
}
