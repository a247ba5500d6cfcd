//! Epipolar lines between two posed cameras, for looking at a calibration: where in camera b a
//! detection of camera a can be seen, and how far b's detection of the same joint is from there.
//!
//! A pixel of camera a, undistorted to normalised `n_a`, back-projects to the ray
//! `X(s) = C_a + s·d`, `s > 0` (`C_a` a's centre, `d` the direction `(n_a, 1)` in the world). In
//! camera b's frame `P(s) = c + s·u` with `c = b_from_world · C_a` and `u` = `d` rotated into b,
//! and its normalised image
//!
//! ```text
//! n(s) = (c_x + s·u_x, c_y + s·u_y) / (c_z + s·u_z)
//! ```
//!
//! runs along the line `l = E n_a` (`E = [t]ₓ R` of `b_from_a`), from the epipole (`s = 0`,
//! where a's centre is in front of b) towards the vanishing point `u_xy / u_z` (`s → ∞`, where
//! `u_z > 0`). Camera b sees only the points of the ray in front of it (`c_z + s·u_z > 0`); the
//! depth keeps its sign there, so `n(s)` is monotone along `l` and what b can see is one segment
//! (or half-line) of `l`, not all of it.
//!
//! # Pitfalls
//! - `E` of `b_from_a` maps a's points to lines in b (`n_bᵀ E n_a = 0`); `Eᵀ` maps b's to a's.
//!   Computing the relative pose as `a_from_b` instead gives lines that miss every detection.
//! - The line is straight in undistorted coordinates only; drawn over the image it is a curve,
//!   so it is sampled along the straight segment and every sample distorted. Strong barrel
//!   distortion folds the image back beyond some radius, so samples out there are left out.
//! - A line drawn whole shows detections "on" it that only a point behind camera a or b could
//!   explain (a mirrored calibration does this). The distance here is to the part in front of
//!   both cameras, so it is larger than the textbook point-to-line distance where the nearest
//!   point of the line is behind one of them.

use nalgebra::{Isometry3, Vector2, Vector3};

use super::camera::{camera_center, Camera};

/// Depth below which a point counts as not in front of camera b, as a fraction of the distance
/// between the centres: the ends of the visible segment stay finite.
const MIN_DEPTH_FRACTION: f64 = 1e-6;
/// How far along the ray a half-line that never leaves b's front is cut, in the same units.
const FAR_FRACTION: f64 = 1e6;
/// The drawn curve covers b's image and this fraction of its larger side beyond every edge
/// (a view framed on the person may show that much outside a narrow image).
const MARGIN_FRACTION: f64 = 0.5;

/// What camera b can see of a ray of camera a: the segment of the epipolar line between `near`
/// (the ray's start, the epipole where a's centre is in front of b) and `far`, in b's
/// undistorted normalised coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpipolarSegment {
    pub near: Vector2<f64>,
    pub far: Vector2<f64>,
}

/// The visible part of the epipolar line in camera b of the normalised point `n_a` of camera
/// a; `None` where b sees no point of the ray (all of it behind b).
pub fn epipolar_segment(
    a_from_world: &Isometry3<f64>,
    n_a: Vector2<f64>,
    b_from_world: &Isometry3<f64>,
) -> Option<EpipolarSegment> {
    let centre = camera_center(a_from_world);
    let direction_world = a_from_world.rotation.inverse() * Vector3::new(n_a.x, n_a.y, 1.0);
    let c = (b_from_world * centre).coords;
    let u = b_from_world.rotation * direction_world;
    let baseline = c.norm().max(f64::MIN_POSITIVE);
    let min_depth = MIN_DEPTH_FRACTION * baseline;
    let at = |s: f64| Vector2::new(c.x + s * u.x, c.y + s * u.y) / (c.z + s * u.z);
    // The interval of s ≥ 0 with depth c_z + s·u_z ≥ min_depth.
    let s_near = if c.z >= min_depth {
        0.0
    } else if u.z > 0.0 {
        (min_depth - c.z) / u.z
    } else {
        return None;
    };
    let far = if u.z > 0.0 {
        Vector2::new(u.x, u.y) / u.z
    } else {
        let s_far = FAR_FRACTION * baseline / u.norm();
        let s_far = if u.z < 0.0 {
            s_far.min((min_depth - c.z) / u.z)
        } else {
            s_far
        };
        at(s_far.max(s_near))
    };
    Some(EpipolarSegment { near: at(s_near), far })
}

/// Distance from `p` to the segment `a`–`b`.
fn distance_to_segment(p: Vector2<f64>, a: Vector2<f64>, b: Vector2<f64>) -> f64 {
    let ab = b - a;
    let length2 = ab.norm_squared();
    let t = if length2 > 0.0 {
        ((p - a).dot(&ab) / length2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).norm()
}

/// `K · (n, 1)`: a normalised point in undistorted pixels (distortion left out).
fn undistorted_pixel(camera: &Camera, n: Vector2<f64>) -> Vector2<f64> {
    let k = &camera.intrinsics;
    Vector2::new(k.fx * n.x + k.skew * n.y + k.cx, k.fy * n.y + k.cy)
}

/// Distance, in b's undistorted pixels, from b's detection `pixel_b` to the part of the
/// epipolar line of a's detection `pixel_a` that lies in front of both cameras; `None` where a
/// pixel does not undistort or b sees none of the ray.
pub fn epipolar_distance_px(
    a: &Camera,
    a_from_world: &Isometry3<f64>,
    pixel_a: Vector2<f64>,
    b: &Camera,
    b_from_world: &Isometry3<f64>,
    pixel_b: Vector2<f64>,
) -> Option<f64> {
    let n_a = a.normalized_from_pixel(pixel_a)?;
    epipolar_distance_of_normalized_px(a_from_world, n_a, b, b_from_world, b.normalized_from_pixel(pixel_b)?)
}

/// [`epipolar_distance_px`] of detections already undistorted to normalised coordinates (a
/// scene's `Observation::normalized`).
pub fn epipolar_distance_of_normalized_px(
    a_from_world: &Isometry3<f64>,
    n_a: Vector2<f64>,
    b: &Camera,
    b_from_world: &Isometry3<f64>,
    n_b: Vector2<f64>,
) -> Option<f64> {
    let segment = epipolar_segment(a_from_world, n_a, b_from_world)?;
    Some(distance_to_segment(
        undistorted_pixel(b, n_b),
        undistorted_pixel(b, segment.near),
        undistorted_pixel(b, segment.far),
    ))
}

/// Liang–Barsky: the part of `a`–`b` inside the box `lo`–`hi`, as fractions along it.
fn clip_to_box(a: Vector2<f64>, b: Vector2<f64>, lo: Vector2<f64>, hi: Vector2<f64>) -> Option<(f64, f64)> {
    let d = b - a;
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for axis in 0..2 {
        for (p, q) in [(-d[axis], a[axis] - lo[axis]), (d[axis], hi[axis] - a[axis])] {
            if p == 0.0 {
                if q < 0.0 {
                    return None;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
            }
        }
    }
    (t0 <= t1).then_some((t0, t1))
}

/// The epipolar curve in camera b of a's detection `pixel_a`, as up to `points` pixels of b (with
/// its distortion), nearest to the ray's start first: the visible segment cut to b's image and a
/// margin around it, and to where b's lens does not fold the image back. Empty where none of it
/// crosses there.
pub fn epipolar_curve(
    a: &Camera,
    a_from_world: &Isometry3<f64>,
    pixel_a: Vector2<f64>,
    b: &Camera,
    b_from_world: &Isometry3<f64>,
    points: usize,
) -> Vec<Vector2<f64>> {
    let Some(segment) = a
        .normalized_from_pixel(pixel_a)
        .and_then(|n_a| epipolar_segment(a_from_world, n_a, b_from_world))
    else {
        return Vec::new();
    };
    // b's image and its margin in normalised coordinates (the margin keeps the distortion's
    // polynomial where it is meant to hold).
    let k = &b.intrinsics;
    let [w, h] = b.image_size;
    let margin = MARGIN_FRACTION * w.max(h);
    let y_lo = (-margin - k.cy) / k.fy;
    let y_hi = (h + margin - k.cy) / k.fy;
    let x_at = |px: f64, y: f64| (px - k.cx - k.skew * y) / k.fx;
    let (x_lo, x_hi) = (
        x_at(-margin, y_lo).min(x_at(-margin, y_hi)),
        x_at(w + margin, y_lo).max(x_at(w + margin, y_hi)),
    );
    let Some((t0, t1)) = clip_to_box(
        segment.near,
        segment.far,
        Vector2::new(x_lo, y_lo),
        Vector2::new(x_hi, y_hi),
    ) else {
        return Vec::new();
    };
    let points = points.max(2);
    // Where the lens folds back the samples are left out. A radial lens folds outside a disc,
    // which the line meets in one piece, so what is kept is one curve; strong tangential terms
    // could leave gaps in it.
    (0..points)
        .map(|i| {
            let t = t0 + (t1 - t0) * i as f64 / (points - 1) as f64;
            segment.near + (segment.far - segment.near) * t
        })
        .filter(|n| b.distortion.unfolded_at(*n))
        .map(|n| b.pixel_from_normalized(n))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::camera::{look_at, Distortion, Intrinsics};
    use crate::geometry::essential::essential_from_pose;
    use nalgebra::Point3;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn camera(name: &str, distortion: Distortion) -> Camera {
        Camera {
            name: name.into(),
            image_size: [1280.0, 960.0],
            intrinsics: Intrinsics {
                fx: 1100.0,
                fy: 1090.0,
                cx: 650.0,
                cy: 470.0,
                skew: 0.0,
            },
            distortion,
        }
    }

    /// Two cameras 70° apart looking at a person-sized box 3 m away, with mild distortion.
    fn two_cameras() -> (Camera, Isometry3<f64>, Camera, Isometry3<f64>) {
        let target = Point3::new(0.0, 0.0, 3.0);
        let down = -Vector3::y();
        let lens = Distortion {
            k1: -0.08,
            k2: 0.02,
            p1: 0.001,
            p2: -0.0005,
        };
        (
            camera("a", lens),
            look_at(Point3::origin(), target, down),
            camera("b", lens),
            look_at(Point3::new(2.9, 0.3, 0.9), target, down),
        )
    }

    fn random_point(rng: &mut ChaCha8Rng) -> Point3<f64> {
        Point3::new(
            rng.random_range(-0.5..0.5),
            rng.random_range(-0.9..0.9),
            3.0 + rng.random_range(-0.4..0.4),
        )
    }

    fn distance_to_polyline(p: Vector2<f64>, curve: &[Vector2<f64>]) -> f64 {
        curve
            .windows(2)
            .map(|w| distance_to_segment(p, w[0], w[1]))
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn a_point_seen_by_both_cameras_lies_on_its_epipolar_line_and_curve() {
        let (a, a_from_world, b, b_from_world) = two_cameras();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..50 {
            let x = random_point(&mut rng);
            let pixel_a = a.project_to_pixel(&a_from_world, &x).expect("in front of a");
            let pixel_b = b.project_to_pixel(&b_from_world, &x).expect("in front of b");
            let d = epipolar_distance_px(&a, &a_from_world, pixel_a, &b, &b_from_world, pixel_b)
                .expect("both pixels undistort");
            assert!(d < 1e-6, "{d}");
            // The drawn curve, distortion and all, passes through b's pixel.
            let curve = epipolar_curve(&a, &a_from_world, pixel_a, &b, &b_from_world, 64);
            assert_eq!(curve.len(), 64);
            let off = distance_to_polyline(pixel_b, &curve);
            assert!(off < 0.05, "{off} px");
        }
    }

    #[test]
    fn the_segment_lies_on_e_times_n_a_of_b_from_a() {
        let (a, a_from_world, _, b_from_world) = two_cameras();
        let n_a = a.normalized_from_pixel(Vector2::new(700.0, 300.0)).expect("undistorts");
        let segment = epipolar_segment(&a_from_world, n_a, &b_from_world).expect("visible");
        let e = essential_from_pose(&(b_from_world * a_from_world.inverse()));
        let line = e * Vector3::new(n_a.x, n_a.y, 1.0);
        let scale = line.xy().norm();
        for end in [segment.near, segment.far] {
            let on = Vector3::new(end.x, end.y, 1.0).dot(&line) / scale;
            assert!(on.abs() < 1e-9, "{on}");
        }
        // The other direction (Eᵀ, or E of a_from_b) is another line.
        let wrong = e.transpose() * Vector3::new(n_a.x, n_a.y, 1.0);
        let off = Vector3::new(segment.far.x, segment.far.y, 1.0).dot(&wrong) / wrong.xy().norm();
        assert!(off.abs() > 1e-3, "{off}");
        // a's centre is in front of b here, so the segment starts at the epipole.
        let epipole = crate::geometry::project(&b_from_world, &crate::geometry::camera_center(&a_from_world))
            .expect("in front of b");
        assert!((segment.near - epipole).norm() < 1e-12);
    }

    #[test]
    fn a_point_behind_camera_a_is_off_the_visible_part_of_the_line() {
        // b looks across a's centre: points on a's ray behind a are in front of b.
        let (a, a_from_world, b, _) = two_cameras();
        let target = Point3::new(0.0, 0.0, 3.0);
        let b_from_world = look_at(Point3::new(0.3, 0.2, 6.5), target, -Vector3::y());
        let x = Point3::new(0.2, -0.3, 2.5);
        let pixel_a = a.project_to_pixel(&a_from_world, &x).expect("in front of a");
        let pixel_b = b.project_to_pixel(&b_from_world, &x).expect("in front of b");
        let on = epipolar_distance_px(&a, &a_from_world, pixel_a, &b, &b_from_world, pixel_b).expect("visible");
        assert!(on < 1e-6, "{on}");
        // The mirror of x through a's centre projects onto the same line, behind a.
        let mirror = Point3::from(-x.coords * 0.8);
        let pixel_mirror = b.project_to_pixel(&b_from_world, &mirror).expect("in front of b");
        let n_a = a.normalized_from_pixel(pixel_a).expect("undistorts");
        let e = essential_from_pose(&(b_from_world * a_from_world.inverse()));
        let line = e * Vector3::new(n_a.x, n_a.y, 1.0);
        let n_m = b.normalized_from_pixel(pixel_mirror).expect("undistorts");
        let textbook = Vector3::new(n_m.x, n_m.y, 1.0).dot(&line).abs() / line.xy().norm();
        assert!(textbook < 1e-9, "on the full line: {textbook}");
        let visible =
            epipolar_distance_px(&a, &a_from_world, pixel_a, &b, &b_from_world, pixel_mirror).expect("visible");
        assert!(visible > 20.0, "{visible} px from the part in front of both cameras");
    }

    /// Mean distance of b's detections from their lines when b is turned by `angle` about its
    /// own `axis`.
    fn mean_distance_turned(axis: Vector3<f64>, angle: f64) -> f64 {
        let (a, a_from_world, b, b_from_world) = two_cameras();
        // About b's centre: the turn applies after b_from_world, to translation and rotation.
        let turned = Isometry3::rotation(axis * angle) * b_from_world;
        assert!((camera_center(&turned) - camera_center(&b_from_world)).norm() < 1e-12);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let distances: Vec<f64> = (0..30)
            .map(|_| {
                let x = random_point(&mut rng);
                let pixel_a = a.project_to_pixel(&a_from_world, &x).expect("in front of a");
                let pixel_b = b.project_to_pixel(&b_from_world, &x).expect("in front of b");
                epipolar_distance_px(&a, &a_from_world, pixel_a, &b, &turned, pixel_b).expect("visible")
            })
            .collect();
        distances.iter().sum::<f64>() / distances.len() as f64
    }

    #[test]
    fn a_turned_camera_puts_the_detections_off_their_lines_across_them_only() {
        // 2° moves b's image by about 38 px. The cameras stand side by side, so their lines run
        // across the image: a turn about b's x axis moves the detections off them, one about
        // its y axis mostly along them, where no epipolar distance can see it.
        let across = mean_distance_turned(Vector3::x(), 2f64.to_radians());
        let along = mean_distance_turned(Vector3::y(), 2f64.to_radians());
        assert!(across > 25.0, "{across}");
        assert!(along < across / 5.0, "{along} against {across}");
        assert!(along > 0.1, "{along}");
    }

    #[test]
    fn a_strong_lens_curve_is_drawn_only_where_the_lens_does_not_fold_back() {
        // Barrel distortion this strong folds the image back on itself beyond a radius of
        // 1/√(−3 k1) ≈ 0.98 (normalised): there a point's pixel lies nearer the centre than a
        // point inside, so a curve drawn out there would cross the image where it cannot be.
        let (_, a_from_world, _, b_from_world) = two_cameras();
        let lens = Distortion {
            k1: -0.35,
            k2: 0.0,
            p1: 0.0,
            p2: 0.0,
        };
        let (a, b) = (camera("a", lens), camera("b", lens));
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for _ in 0..20 {
            let x = random_point(&mut rng);
            let pixel_a = a.project_to_pixel(&a_from_world, &x).expect("in front of a");
            let n_a = a.normalized_from_pixel(pixel_a).expect("undistorts");
            let segment = epipolar_segment(&a_from_world, n_a, &b_from_world).expect("visible");
            let direction = (segment.far - segment.near).normalize();
            let curve = epipolar_curve(&a, &a_from_world, pixel_a, &b, &b_from_world, 200);
            assert!(curve.len() > 10, "{}", curve.len());
            let fold = 1.0 / (-3.0 * lens.k1).sqrt();
            let k = &b.intrinsics;
            for p in &curve {
                // The pixel's one preimage inside the fold: the lens is radial here, so it lies
                // along the pixel's direction at the radius r ≤ fold with r (1 + k1 r²) = |d|
                // (bisection: the map grows on [0, fold]). A sample drawn from past the fold
                // has another preimage, off the line.
                let d = Vector2::new((p.x - k.cx) / k.fx, (p.y - k.cy) / k.fy);
                let (mut lo, mut hi) = (0.0, fold);
                for _ in 0..100 {
                    let r = 0.5 * (lo + hi);
                    if r * (1.0 + lens.k1 * r * r) < d.norm() {
                        lo = r;
                    } else {
                        hi = r;
                    }
                }
                let n = d * (lo / d.norm());
                let v = n - segment.near;
                let off = (v - direction * v.dot(&direction)).norm();
                assert!(off < 1e-6, "{off} at {p:?}");
            }
            let pixel_b = b.project_to_pixel(&b_from_world, &x).expect("in front of b");
            let d = epipolar_distance_px(&a, &a_from_world, pixel_a, &b, &b_from_world, pixel_b).expect("visible");
            assert!(d < 1e-6, "{d}");
        }
    }

    #[test]
    fn a_ray_wholly_behind_b_has_no_segment_and_no_curve() {
        let (a, a_from_world, b, _) = two_cameras();
        // b behind a, facing away from the scene.
        let b_from_world = look_at(Point3::new(0.0, 0.0, -1.0), Point3::new(0.0, 0.0, -4.0), -Vector3::y());
        let pixel_a = Vector2::new(640.0, 480.0);
        let n_a = a.normalized_from_pixel(pixel_a).expect("undistorts");
        assert_eq!(epipolar_segment(&a_from_world, n_a, &b_from_world), None);
        assert!(epipolar_curve(&a, &a_from_world, pixel_a, &b, &b_from_world, 16).is_empty());
        assert_eq!(
            epipolar_distance_px(&a, &a_from_world, pixel_a, &b, &b_from_world, pixel_a),
            None
        );
    }
}
