//! Pinhole cameras with OpenCV radial-tangential distortion, and projection.
//!
//! A camera maps a point in its own frame `X_c = camera_from_world · X_w` to normalised
//! coordinates `n = (X_c.x / X_c.z, X_c.y / X_c.z)`, then distorts
//! (`k1 k2 p1 p2`, OpenCV's model) and applies `K` to get pixels:
//!
//! ```text
//! r² = x² + y²
//! x_d = x (1 + k1 r² + k2 r⁴) + 2 p1 x y + p2 (r² + 2 x²)
//! y_d = y (1 + k1 r² + k2 r⁴) + p1 (r² + 2 y²) + 2 p2 x y
//! pixel = K · (x_d, y_d, 1)
//! ```
//!
//! Everything the estimators do happens in undistorted normalised coordinates: `K⁻¹` and
//! undistortion are applied once, when a scene is loaded.
//!
//! # Pitfalls
//! - Undistortion has no closed form; it is a fixed-point iteration that converges for the
//!   mild distortion of real lenses. Strong distortion far outside the image can diverge, so
//!   the iteration reports failure instead of returning garbage.
//! - A point with `z ≤ 0` is behind the camera: its "projection" is a valid-looking mirror
//!   image. [`project`] returns `None` for it; callers must not clamp it away.
//! - OpenCV's `rotation` is a Rodrigues vector of `camera_from_world`, not of `world_from_camera`.
//! - Far enough out, a strong lens folds the image back on itself (the distortion's Jacobian
//!   determinant reaches zero), and a point out there gets a pixel back inside the image that
//!   other points also map to. [`Camera::project_to_drawn_pixel`] leaves such points out; what
//!   draws or measures pixels uses it.

use nalgebra::{Isometry3, Matrix3, Point3, Vector2};
use serde::{Deserialize, Serialize};

/// Focal lengths, principal point and skew, in pixels.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub skew: f64,
}

impl Intrinsics {
    pub fn from_matrix(k: &Matrix3<f64>) -> Self {
        Self {
            fx: k[(0, 0)],
            fy: k[(1, 1)],
            cx: k[(0, 2)],
            cy: k[(1, 2)],
            skew: k[(0, 1)],
        }
    }

    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, self.skew, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    /// Mean focal length: converts pixel thresholds to normalised units.
    pub fn mean_focal(&self) -> f64 {
        0.5 * (self.fx + self.fy)
    }
}

/// OpenCV distortion coefficients `k1 k2 p1 p2`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Distortion {
    pub k1: f64,
    pub k2: f64,
    pub p1: f64,
    pub p2: f64,
}

impl Distortion {
    pub fn is_zero(&self) -> bool {
        self.k1 == 0.0 && self.k2 == 0.0 && self.p1 == 0.0 && self.p2 == 0.0
    }

    pub fn distort(&self, n: Vector2<f64>) -> Vector2<f64> {
        let (x, y) = (n.x, n.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + self.k1 * r2 + self.k2 * r2 * r2;
        Vector2::new(
            x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x),
            y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y,
        )
    }

    /// Whether `n` lies on the lens's first sheet: the Jacobian determinant of [`Self::distort`]
    /// stays positive from the image centre out to `n`. Where it first reaches zero the image
    /// folds back (strong barrel distortion, or strong tangential terms): points past there
    /// have pixels that undistort to other points. Radially the determinant is
    /// `(1 + k1 r² + k2 r⁴)(1 + 3 k1 r² + 5 k2 r⁴)`, whose first zero is solved for; with
    /// tangential terms it is also checked at 16 points of the segment.
    pub fn unfolded_at(&self, n: Vector2<f64>) -> bool {
        let r2 = n.norm_squared();
        let radial_limit = first_positive_root(self.k1, self.k2).min(first_positive_root(3.0 * self.k1, 5.0 * self.k2));
        // NaN (a point at infinity) is not on the sheet either.
        if r2.is_nan() || r2 >= radial_limit {
            return false;
        }
        (self.p1 == 0.0 && self.p2 == 0.0) || (1..=16).all(|s| self.jacobian_determinant(n * (s as f64 / 16.0)) > 0.0)
    }

    /// `det ∂(x_d, y_d)/∂(x, y)` of [`Self::distort`] at `n`.
    fn jacobian_determinant(&self, n: Vector2<f64>) -> f64 {
        let (x, y) = (n.x, n.y);
        let r2 = x * x + y * y;
        let f = 1.0 + self.k1 * r2 + self.k2 * r2 * r2;
        // 2 · d f / d(r²).
        let df = 2.0 * self.k1 + 4.0 * self.k2 * r2;
        let (p1, p2) = (self.p1, self.p2);
        let off_diagonal = x * y * df + 2.0 * p1 * x + 2.0 * p2 * y;
        let xx = f + x * x * df + 2.0 * p1 * y + 6.0 * p2 * x;
        let yy = f + y * y * df + 6.0 * p1 * y + 2.0 * p2 * x;
        xx * yy - off_diagonal * off_diagonal
    }

    /// Inverts [`Self::distort`] by fixed-point iteration; `None` if it does not converge.
    pub fn undistort(&self, d: Vector2<f64>) -> Option<Vector2<f64>> {
        if self.is_zero() {
            return Some(d);
        }
        let mut n = d;
        for _ in 0..50 {
            let (x, y) = (n.x, n.y);
            let r2 = x * x + y * y;
            let radial = 1.0 + self.k1 * r2 + self.k2 * r2 * r2;
            if radial.abs() < 1e-6 {
                return None;
            }
            let tangential = Vector2::new(
                2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x),
                self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y,
            );
            let next = (d - tangential) / radial;
            let step = (next - n).norm();
            n = next;
            if step < 1e-14 {
                break;
            }
        }
        ((self.distort(n) - d).norm() < 1e-9 && n.iter().all(|v| v.is_finite())).then_some(n)
    }
}

/// The least `s > 0` with `1 + a1 s + a2 s² = 0`; infinite where there is none.
fn first_positive_root(a1: f64, a2: f64) -> f64 {
    if a2 == 0.0 {
        return if a1 < 0.0 { -1.0 / a1 } else { f64::INFINITY };
    }
    let discriminant = a1 * a1 - 4.0 * a2;
    if discriminant < 0.0 {
        return f64::INFINITY;
    }
    let root = discriminant.sqrt();
    [(-a1 - root) / (2.0 * a2), (-a1 + root) / (2.0 * a2)]
        .into_iter()
        .filter(|s| *s > 0.0)
        .fold(f64::INFINITY, f64::min)
}

/// A camera's fixed properties: what calibration gives before any pose is known.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    pub name: String,
    /// Width and height in pixels.
    pub image_size: [f64; 2],
    pub intrinsics: Intrinsics,
    pub distortion: Distortion,
}

impl Camera {
    /// Pixel of an (undistorted) normalised image point.
    pub fn pixel_from_normalized(&self, n: Vector2<f64>) -> Vector2<f64> {
        let d = self.distortion.distort(n);
        let k = &self.intrinsics;
        Vector2::new(k.fx * d.x + k.skew * d.y + k.cx, k.fy * d.y + k.cy)
    }

    /// Whether a pixel lies on the image (edges included).
    pub fn contains_pixel(&self, pixel: Vector2<f64>) -> bool {
        let [width, height] = self.image_size;
        (0.0..=width).contains(&pixel.x) && (0.0..=height).contains(&pixel.y)
    }

    /// Undistorted normalised coordinates of a pixel; `None` where undistortion diverges.
    pub fn normalized_from_pixel(&self, p: Vector2<f64>) -> Option<Vector2<f64>> {
        let k = &self.intrinsics;
        let y = (p.y - k.cy) / k.fy;
        let x = (p.x - k.cx - k.skew * y) / k.fx;
        self.distortion.undistort(Vector2::new(x, y))
    }

    /// Pixel of a world point, `None` behind the camera or past where the lens folds the image
    /// back ([`Distortion::unfolded_at`]): where a drawing may put it, and what a reprojection
    /// error measures. A strong barrel lens images a point out there at a pixel it also images
    /// a point inside at, so a drawing would show it where it is not.
    pub fn project_to_drawn_pixel(
        &self,
        camera_from_world: &Isometry3<f64>,
        point_world: &Point3<f64>,
    ) -> Option<Vector2<f64>> {
        project(camera_from_world, point_world)
            .filter(|n| self.distortion.unfolded_at(*n))
            .map(|n| self.pixel_from_normalized(n))
    }

    /// Pixel of a world point, `None` behind the camera.
    pub fn project_to_pixel(
        &self,
        camera_from_world: &Isometry3<f64>,
        point_world: &Point3<f64>,
    ) -> Option<Vector2<f64>> {
        project(camera_from_world, point_world).map(|n| self.pixel_from_normalized(n))
    }
}

/// Smallest depth counted as "in front of the camera".
pub const MIN_DEPTH: f64 = 1e-9;

/// Normalised coordinates of a world point, `None` if it is not in front of the camera.
pub fn project(camera_from_world: &Isometry3<f64>, point_world: &Point3<f64>) -> Option<Vector2<f64>> {
    let p = camera_from_world * point_world;
    (p.z > MIN_DEPTH).then(|| Vector2::new(p.x / p.z, p.y / p.z))
}

/// Camera centre in world coordinates.
pub fn camera_center(camera_from_world: &Isometry3<f64>) -> Point3<f64> {
    camera_from_world.inverse() * Point3::origin()
}

/// `camera_from_world` of a camera at `center` looking at `target`, with world `up` pointing
/// up in the image (OpenCV axes: x right, y down, z forward).
pub fn look_at(center: Point3<f64>, target: Point3<f64>, up: nalgebra::Vector3<f64>) -> Isometry3<f64> {
    let z = (target - center).normalize();
    let x = z.cross(&up).normalize();
    let y = z.cross(&x);
    let rotation = Matrix3::from_rows(&[x.transpose(), y.transpose(), z.transpose()]);
    let rotation =
        nalgebra::UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(rotation));
    let translation = -(rotation * center.coords);
    Isometry3::from_parts(translation.into(), rotation)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn camera() -> Camera {
        Camera {
            name: "c".into(),
            image_size: [1000.0, 1000.0],
            intrinsics: Intrinsics {
                fx: 1150.0,
                fy: 1148.0,
                cx: 501.0,
                cy: 498.0,
                skew: 0.0,
            },
            distortion: Distortion {
                k1: -0.2,
                k2: 0.05,
                p1: 0.001,
                p2: -0.0005,
            },
        }
    }

    #[test]
    fn undistortion_inverts_distortion() {
        let cam = camera();
        for &(x, y) in &[(0.0, 0.0), (0.3, -0.2), (-0.4, 0.4), (0.1, 0.35)] {
            let n = Vector2::new(x, y);
            let pixel = cam.pixel_from_normalized(n);
            let back = cam.normalized_from_pixel(pixel).expect("mild distortion converges");
            assert!((back - n).norm() < 1e-10, "{n:?} -> {back:?}");
        }
    }

    #[test]
    fn look_at_puts_target_on_the_optical_axis_in_front() {
        let pose = look_at(Point3::new(4.0, 1.0, 1.5), Point3::new(0.0, 0.0, 1.0), Vector3::z());
        let target = pose * Point3::new(0.0, 0.0, 1.0);
        assert!(target.x.abs() < 1e-12 && target.y.abs() < 1e-12 && target.z > 0.0);
        // World up appears as image up (negative y).
        let above = pose * Point3::new(0.0, 0.0, 2.0);
        assert!(above.y < 0.0);
        assert!((camera_center(&pose) - Point3::new(4.0, 1.0, 1.5)).norm() < 1e-12);
    }

    #[test]
    fn a_drawn_pixel_stops_where_the_lens_folds_back() {
        // r (1 − 0.2 r² + 0.05 r⁴) stops growing where 1 − 0.6 r² + 0.25 r⁴ = 0: it never does
        // for this lens, so every projection is drawn; with k1 = −0.35 and no k2 it stops at
        // r = 1/√1.05 ≈ 0.976.
        let mild = camera();
        let pose = Isometry3::identity();
        let far_out = Point3::new(1.5, 0.0, 1.0);
        assert_eq!(
            mild.project_to_drawn_pixel(&pose, &far_out),
            mild.project_to_pixel(&pose, &far_out)
        );
        let strong = Camera {
            distortion: Distortion {
                k1: -0.35,
                k2: 0.0,
                p1: 0.0,
                p2: 0.0,
            },
            ..camera()
        };
        // Far out, past where both radial factors are negative again, it stays folded.
        for (x, drawn) in [(0.5, true), (0.97, true), (0.99, false), (1.5, false), (1e6, false)] {
            let p = Point3::new(x, 0.0, 1.0);
            assert_eq!(strong.project_to_drawn_pixel(&pose, &p).is_some(), drawn, "x = {x}");
            assert!(strong.project_to_pixel(&pose, &p).is_some());
        }
        // Past the fold the pixel lies back inside: nearer the centre than the fold's.
        let at_fold = strong.project_to_pixel(&pose, &Point3::new(0.976, 0.0, 1.0)).unwrap();
        let past = strong.project_to_pixel(&pose, &Point3::new(1.3, 0.0, 1.0)).unwrap();
        assert!(past.x < at_fold.x, "{past:?} against {at_fold:?}");
    }

    #[test]
    fn strong_tangential_distortion_folds_the_image_too() {
        // With p1 = 0.5 alone, ∂(x_d, y_d)/∂(x, y) at (0, y) is diag(1 + y, 1 + 3 y): its
        // determinant changes sign at y = −1/3, and back at y = −1, where the image is folded
        // twice, not unfolded.
        let lens = Distortion {
            p1: 0.5,
            ..Default::default()
        };
        for (y, unfolded) in [(0.3, true), (-0.2, true), (-0.5, false), (-0.9, false), (-1.5, false)] {
            assert_eq!(lens.unfolded_at(Vector2::new(0.0, y)), unfolded, "y = {y}");
        }
        // The determinant against finite differences of `distort`, at a general point.
        let lens = Distortion {
            k1: -0.2,
            k2: 0.05,
            p1: 0.03,
            p2: -0.02,
        };
        let n = Vector2::new(0.4, -0.3);
        let numeric_determinant = |lens: &Distortion| {
            let h = 1e-6;
            let dx = (lens.distort(n + Vector2::new(h, 0.0)) - lens.distort(n - Vector2::new(h, 0.0))) / (2.0 * h);
            let dy = (lens.distort(n + Vector2::new(0.0, h)) - lens.distort(n - Vector2::new(0.0, h))) / (2.0 * h);
            dx.x * dy.y - dx.y * dy.x
        };
        let numeric = numeric_determinant(&lens);
        assert!((numeric - lens.jacobian_determinant(n)).abs() < 1e-8, "{numeric}");
        assert!(lens.unfolded_at(n));
        let turned = Distortion { p1: 2.0, ..lens };
        let numeric = numeric_determinant(&turned);
        assert!((numeric - turned.jacobian_determinant(n)).abs() < 1e-8, "{numeric}");
        assert!(numeric < 0.0 && !turned.unfolded_at(n));
    }

    #[test]
    fn points_behind_do_not_project() {
        let pose = Isometry3::identity();
        assert!(project(&pose, &Point3::new(0.0, 0.0, -1.0)).is_none());
        assert!(project(&pose, &Point3::new(0.2, 0.1, 2.0)).is_some());
    }
}
