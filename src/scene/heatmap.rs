//! 2D joint heatmaps rendered from keypoints, on a grid over the person's box in each view.
//!
//! Cell `(col, row)` of a view's grid has its centre at pixel
//! `image_from_heatmap · (col, row) = offset + linear · (col, row)`: an affine map, a plain
//! scale for the grids rendered here, any invertible 2×2 `linear` (anisotropic, sheared,
//! rotated crops) for a user's. Joint `j`'s map is an
//! unnormalised Gaussian with peak 1 at the keypoint and standard deviation
//! `σ = σ₀ / √max(confidence, 0.05)` cells, so that a less confident keypoint spreads wider;
//! a joint not detected in the view has an all-zero map.
//!
//! # Pitfalls
//! - Peak-1 maps (not unit-sum) are what the product likelihood of BRIEF §2 assumes; a map
//!   that sums to 1 makes every product tiny.
//! - Sampling is bilinear between cell centres and zero outside the grid: a projection off the
//!   person's box reads 0, not the edge value.

use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};

use super::{Observation, View, JOINT_COUNT};

/// `pixel = offset + linear · (col, row)`; `linear` is invertible.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PixelMapping {
    pub linear: Matrix2<f64>,
    pub offset: Vector2<f64>,
}

impl PixelMapping {
    /// A uniform scale: `pixel = offset + scale · (col, row)`.
    pub fn scaled(scale: f64, offset: Vector2<f64>) -> Self {
        Self {
            linear: Matrix2::from_diagonal_element(scale),
            offset,
        }
    }

    /// A general affine map; `None` unless `linear` is finite and invertible.
    pub fn affine(linear: Matrix2<f64>, offset: Vector2<f64>) -> Option<Self> {
        let ok = linear.iter().chain(offset.iter()).all(|v| v.is_finite())
            && linear.determinant().abs() > 1e-12 * linear.norm_squared().max(f64::MIN_POSITIVE);
        ok.then_some(Self { linear, offset })
    }

    /// Pixels per cell (the square root of the area scale).
    pub fn scale(&self) -> f64 {
        self.linear.determinant().abs().sqrt()
    }

    pub fn pixel_from_cell(&self, cell: Vector2<f64>) -> Vector2<f64> {
        self.offset + self.linear * cell
    }

    pub fn cell_from_pixel(&self, pixel: Vector2<f64>) -> Vector2<f64> {
        self.solve(pixel - self.offset)
    }

    /// `linear⁻¹ · v`. A diagonal map divides (bit-identical to the scale-only mapping this
    /// generalises); `linear` is invertible by construction (`scaled` with a non-zero scale,
    /// or `affine`).
    pub fn solve(&self, v: Vector2<f64>) -> Vector2<f64> {
        let l = &self.linear;
        if l[(0, 1)] == 0.0 && l[(1, 0)] == 0.0 {
            Vector2::new(v.x / l[(0, 0)], v.y / l[(1, 1)])
        } else {
            l.try_inverse().unwrap_or_else(Matrix2::zeros) * v
        }
    }
}

/// Heatmaps of several frames, `[frame][camera]`; `None` where none is given (a user's
/// network output, `io::heatmaps::load_heatmaps`).
pub type FrameHeatmaps = Vec<Vec<Option<Heatmaps>>>;

/// One view's heatmaps: `values[(j · height + row) · width + col]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Heatmaps {
    pub joints: usize,
    pub width: usize,
    pub height: usize,
    pub values: Vec<f32>,
    pub image_from_heatmap: PixelMapping,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HeatmapOptions {
    /// Grid side in cells (the grid is square).
    pub size: usize,
    /// σ₀, cells, at confidence 1. 1.25 (20–26 px on the bundled demo, about its detections'
    /// errors against the marker calibration) measured better for `pt` there than 1.5 per
    /// frame and over 20 frames at every seed tried, with the smaller likelihood cube
    /// (`LikelihoodOptions::cube_fraction`); narrower still (1.0, 0.75) was better per frame
    /// but over the whole clip lands more often in a second mode of the likelihood (docs/measured.md,
    /// "The likelihood's shape"), and at 0.75 the likelihood rises again where a turned camera's
    /// terms reach the floor.
    pub sigma_cells: f64,
    /// Margin around the keypoints' box, as a fraction of its larger side.
    pub margin: f64,
}

impl Default for HeatmapOptions {
    fn default() -> Self {
        Self {
            size: 64,
            sigma_cells: 1.25,
            margin: 0.25,
        }
    }
}

/// A detection's spot width: `σ₀ / √max(confidence, 0.05)`, so a doubtful detection spreads
/// its evidence wider (and no spot grows past √20 σ₀).
fn spot_sigma(sigma0: f64, confidence: f64) -> f64 {
    sigma0 / confidence.max(0.05).sqrt()
}

/// The spot's value (peak 1) at squared distance `d2` from the detection, in σ's units.
fn spot(d2: f64, sigma: f64) -> f32 {
    let inv = 1.0 / (2.0 * sigma * sigma);
    (-d2 * inv).exp() as f32
}

impl Heatmaps {
    /// The grid [`Self::render`] puts over a view: square, `options.size` cells a side, over
    /// the keypoints' box and its margin. `None` if no joint is detected.
    pub fn rendered_mapping(view: &View, options: &HeatmapOptions) -> Option<PixelMapping> {
        let detected: Vec<_> = view.iter().flatten().collect();
        if detected.is_empty() || options.size < 2 {
            return None;
        }
        let (mut lo, mut hi) = (Vector2::repeat(f64::INFINITY), Vector2::repeat(f64::NEG_INFINITY));
        for o in &detected {
            lo = lo.inf(&o.pixel);
            hi = hi.sup(&o.pixel);
        }
        let side = (hi - lo).max().max(32.0) * (1.0 + 2.0 * options.margin);
        let centre = (lo + hi) / 2.0;
        let scale = side / (options.size - 1) as f64;
        Some(PixelMapping::scaled(scale, centre - Vector2::repeat(side / 2.0)))
    }

    /// Renders a view's keypoints; `None` if no joint is detected.
    pub fn render(view: &View, options: &HeatmapOptions) -> Option<Self> {
        let mapping = Self::rendered_mapping(view, options)?;
        let n = options.size;
        let mut values = vec![0f32; JOINT_COUNT * n * n];
        for (j, obs) in view.iter().enumerate() {
            let Some(obs) = obs else { continue };
            let c = mapping.cell_from_pixel(obs.pixel);
            let sigma = spot_sigma(options.sigma_cells, obs.confidence);
            let reach = (4.0 * sigma).ceil() as i64;
            let (c0, r0) = (c.x.round() as i64, c.y.round() as i64);
            for row in (r0 - reach).max(0)..=(r0 + reach).min(n as i64 - 1) {
                for col in (c0 - reach).max(0)..=(c0 + reach).min(n as i64 - 1) {
                    let d2 = (col as f64 - c.x).powi(2) + (row as f64 - c.y).powi(2);
                    values[(j * n + row as usize) * n + col as usize] = spot(d2, sigma);
                }
            }
        }
        Some(Self {
            joints: JOINT_COUNT,
            width: n,
            height: n,
            values,
            image_from_heatmap: mapping,
        })
    }

    /// Replaces joint `j`'s map by the Gaussian [`Self::render`] draws for `obs` (peak 1 at its
    /// pixel, `σ = σ₀ / √max(confidence, 0.05)`), with σ₀ in pixels so that the spot is round
    /// in the image on any grid (a user's cells may be sheared or not square); all zeros
    /// without an observation.
    pub fn render_joint(&mut self, j: usize, obs: Option<&Observation>, sigma0_px: f64) {
        let (w, h) = (self.width, self.height);
        let mapping = self.image_from_heatmap;
        let map = &mut self.values[j * w * h..(j + 1) * w * h];
        map.fill(0.0);
        let Some(obs) = obs else { return };
        let sigma = spot_sigma(sigma0_px, obs.confidence);
        for row in 0..h {
            for col in 0..w {
                let pixel = mapping.pixel_from_cell(Vector2::new(col as f64, row as f64));
                let d2 = (pixel - obs.pixel).norm_squared();
                if d2 < 16.0 * sigma * sigma {
                    map[row * w + col] = spot(d2, sigma);
                }
            }
        }
    }

    pub fn joint(&self, j: usize) -> &[f32] {
        &self.values[j * self.width * self.height..(j + 1) * self.width * self.height]
    }

    /// Bilinear sample of joint `j`'s map at a pixel; 0 outside the grid.
    pub fn sample(&self, j: usize, pixel: Vector2<f64>) -> f32 {
        let c = self.image_from_heatmap.cell_from_pixel(pixel);
        let (w, h) = (self.width as f64, self.height as f64);
        if !(c.x >= 0.0 && c.y >= 0.0 && c.x <= w - 1.0 && c.y <= h - 1.0) {
            return 0.0;
        }
        let (x0, y0) = (
            (c.x.floor() as usize).min(self.width - 2),
            (c.y.floor() as usize).min(self.height - 2),
        );
        let (fx, fy) = ((c.x - x0 as f64) as f32, (c.y - y0 as f64) as f32);
        let map = self.joint(j);
        let at = |x: usize, y: usize| map[y * self.width + x];
        let top = at(x0, y0) * (1.0 - fx) + at(x0 + 1, y0) * fx;
        let bottom = at(x0, y0 + 1) * (1.0 - fx) + at(x0 + 1, y0 + 1) * fx;
        top * (1.0 - fy) + bottom * fy
    }

    /// Grid cell of joint `j`'s maximum and its value.
    pub fn argmax(&self, j: usize) -> (usize, usize, f32) {
        let map = self.joint(j);
        let (i, v) = map.iter().enumerate().fold(
            (0, f32::NEG_INFINITY),
            |(bi, bv), (i, &v)| {
                if v > bv {
                    (i, v)
                } else {
                    (bi, bv)
                }
            },
        );
        (i % self.width, i / self.width, v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Observation;

    #[test]
    fn peak_sits_at_the_keypoint_and_width_follows_confidence() {
        let mut view: View = [None; JOINT_COUNT];
        let pixel = Vector2::new(400.0, 300.0);
        view[0] = Some(Observation {
            pixel,
            normalized: Vector2::zeros(),
            confidence: 1.0,
        });
        view[1] = Some(Observation {
            pixel,
            normalized: Vector2::zeros(),
            confidence: 0.2,
        });
        view[2] = Some(Observation {
            pixel: Vector2::new(500.0, 600.0),
            normalized: Vector2::zeros(),
            confidence: 1.0,
        });
        // A σ given here, not the default's: the bound below is computed from it.
        let options = HeatmapOptions {
            sigma_cells: 1.5,
            ..Default::default()
        };
        let maps = Heatmaps::render(&view, &options).unwrap();
        // Bilinear between cell centres: at most half a cell off in x and y, σ = 1.5 cells,
        // so no less than exp(-0.5 / (2 · 1.5²)) ≈ 0.895.
        let peak = maps.sample(0, pixel);
        assert!(
            peak > 0.89,
            "peak {peak} at {:?}",
            maps.image_from_heatmap.cell_from_pixel(pixel)
        );
        let off = pixel + Vector2::new(3.0 * maps.image_from_heatmap.scale(), 0.0);
        assert!(
            maps.sample(1, off) > 2.0 * maps.sample(0, off),
            "low confidence spreads wider"
        );
        assert_eq!(maps.sample(3, pixel), 0.0);
        assert_eq!(maps.sample(0, Vector2::new(-1e4, 0.0)), 0.0);
        let (col, row, v) = maps.argmax(2);
        let centre = maps
            .image_from_heatmap
            .pixel_from_cell(Vector2::new(col as f64, row as f64));
        assert!((centre - Vector2::new(500.0, 600.0)).norm() <= maps.image_from_heatmap.scale() && v > 0.5);
    }
}
