//! Beyond the paper: a global search for camera hypotheses that uses what every view shows
//! of the person, for when the eight-point estimate of a single frame is too poor to centre
//! the initial proposal on.
//!
//! Each camera sees the person: its centroid at a known image ray `rₖ` and its body axis
//! (feet to head) along a known image direction `eₖ`. In camera 0's frame put the person's
//! centre at `P = r̂₀` (unit depth: the scale is fixed afterwards by `‖t₁‖ = 1`) and its axis
//! `U = cos τ ê₀ + sin τ r̂₀` (tilt `τ`). A camera `k` centred at `Cₖ = P + ρ s(φ, ε)` (azimuth
//! `φ` around the axis, elevation `ε`, distance `ρ`) then has one rotation that puts `P` on
//! its ray `rₖ` and `U` along `eₖ` (TRIAD). So per camera only `(φ, ε, ρ)` and the shared
//! `τ` are searched, each camera against camera 0 alone; the best candidates are then combined
//! by coordinate ascent on the all-view point likelihood.
//!
//! The two-view score is the point likelihood's, `−Σ cᵢ ln(1 + eᵢ²/s²)`, but with each joint
//! triangulated in closed form (the two rays' closest points, and between them the point that
//! balances the views' weighted errors, or either ray's point where the robust cost prefers
//! one view to carry all the error) and in `f32`, eight placements per AVX2 register: about a
//! fifth of the cost of the robust DLT's three reweighted passes. Of the ~9 200 placements a
//! single frame's search then scored, that was the difference between 10 ms and 2 ms; it now
//! scores about half as many ([`SearchOptions::per_camera`]).
//!
//! # Pitfalls
//! - The two-view score ranks placements; it is not the likelihood (whose robust DLT may put a
//!   joint elsewhere): the kept candidates are scored again by [`log_likelihood`].
//! - The image "axis" of a person seen from above or below is short and noisy; views where it
//!   cannot be measured fall back to the image's vertical.
//! - The search returns hypotheses, not a density: they centre the initial mixture's local
//!   components, whose density the importance weights use.

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector2, Vector3};
use rand::Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::likelihood::{log_likelihood, log_likelihood_above, Evidence, LikelihoodKind, LikelihoodOptions};
use super::proposal::Hypothesis;
use crate::scene::{Frame, JOINT_COUNT};

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SearchOptions {
    /// Candidates drawn per camera.
    pub per_camera: usize,
    /// Best candidates kept per camera for the combination.
    pub keep: usize,
    /// Frames of the window used by the search (evenly spaced).
    pub frames: usize,
    /// Distinct hypotheses returned (each is then refined by bundle adjustment).
    #[serde(default = "default_candidates")]
    pub candidates: usize,
}

fn default_candidates() -> usize {
    // One: the alternatives to the best refined start (`ambiguity`) find what the second and
    // third search candidates found and more; with them, one candidate and three fail on 33 and
    // 34 of 400 synthetic frames (`pt-points`, seeds 0–7), and two more bundle adjustments cost
    // their time.
    1
}

impl Default for SearchOptions {
    fn default() -> Self {
        Self {
            // 1 024 rather than 2 048 (the second stage scales with it): since the mirror and
            // resected alternatives of the start, twice the draws change little. On synthetic
            // h36m per frame (5 % outliers, seeds 0–15) `pt-points` failed on 66 of 800 frames
            // against 68, on the demo (seeds 0–7) on 114 of 800 against 110, and the frame
            // took about 1 ms less of its 11.
            per_camera: 1024,
            // 12 kept with one pass of the combination costs what 8 with two did, and on
            // synthetic h36m per frame (5 % outliers) `pt-points` failed on 58 of 400 frames
            // against 74 (seeds 0–7), 51 against 57 (seeds 8–15), 30 against 40 without outliers.
            keep: 12,
            frames: 8,
            candidates: default_candidates(),
        }
    }
}

/// Image centroid ray and body-axis direction (both in the camera's frame) of every view.
///
/// Weighted means of the joints, all of them and the upper and lower body's, with one weight
/// per joint shared by every view: the square of the product of its confidences in all views
/// (zero where a view misses it). Shared weights keep each view's centroid (nearly) the
/// projection of one 3D point, which the placement assumes; a joint doubtful in any view (an
/// outlier) then counts little in all of them. On synthetic `h36m` with 5 % outliers (8
/// placements kept per camera, as then) the per-frame failures of `pt-points` fell from 119 to
/// 74 (seeds 0–7) and from 103 to 57 (seeds 8–15) against plain means of each view's joints;
/// with the product unsquared 80 and 73. `None` when a view shows no joint.
fn people_in_views(frames: &[&Frame], views: usize) -> Option<Vec<(Vector3<f64>, Vector3<f64>)>> {
    let weights: Vec<[f64; JOINT_COUNT]> = frames
        .iter()
        .map(|f| {
            std::array::from_fn(|j| {
                let product: f64 = f.views.iter().map(|v| v[j].map_or(0.0, |o| o.confidence)).product();
                product * product
            })
        })
        .collect();
    (0..views)
        .map(|k| {
            centroid_and_axis(frames, k, |f, j| weights[f][j])
                // No joint seen by every view: each view's own joints, equally weighted.
                .or_else(|| centroid_and_axis(frames, k, |_, _| 1.0))
        })
        .collect()
}

/// One view's centroid ray and axis with joint weights `weight(frame index, joint)`; `None`
/// when they sum to 0.
fn centroid_and_axis(
    frames: &[&Frame],
    k: usize,
    weight: impl Fn(usize, usize) -> f64,
) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let (mut sum, mut n) = (Vector2::zeros(), 0.0);
    let (mut upper, mut nu, mut lower, mut nl) = (Vector2::zeros(), 0.0, Vector2::zeros(), 0.0);
    for (i, f) in frames.iter().enumerate() {
        for (j, o) in f.views[k].iter().enumerate() {
            let Some(o) = o else { continue };
            let w = weight(i, j);
            sum += o.normalized * w;
            n += w;
            // Head, neck/nose and shoulders above; knees and ankles below.
            if matches!(j, 8 | 9 | 10 | 11 | 14) {
                upper += o.normalized * w;
                nu += w;
            }
            if matches!(j, 2 | 3 | 5 | 6) {
                lower += o.normalized * w;
                nl += w;
            }
        }
    }
    if n <= 0.0 {
        return None;
    }
    let c = sum / n;
    let ray = Vector3::new(c.x, c.y, 1.0).normalize();
    let axis2 = if nu > 0.0 && nl > 0.0 && (upper / nu - lower / nl).norm() > 1e-3 {
        (upper / nu - lower / nl).normalize()
    } else {
        Vector2::new(0.0, -1.0)
    };
    let a = Vector3::new(axis2.x, axis2.y, 0.0);
    let e = (a - ray * a.dot(&ray)).normalize();
    Some((ray, e))
}

/// The rotation taking world directions `(v, w)` to camera directions `(r, e)` (TRIAD;
/// `w ⊥ v` and `e ⊥ r` after orthogonalisation).
fn triad(v: &Vector3<f64>, w: &Vector3<f64>, r: &Vector3<f64>, e: &Vector3<f64>) -> Rotation3<f64> {
    let w = (w - v * w.dot(v)).normalize();
    let e = (e - r * e.dot(r)).normalize();
    let world = Matrix3::from_columns(&[*v, w, v.cross(&w)]);
    let camera = Matrix3::from_columns(&[*r, e, r.cross(&e)]);
    Rotation3::from_matrix_unchecked(camera * world.transpose())
}

#[derive(Clone, Copy)]
struct Geometry {
    person: Point3<f64>,
    axis: Vector3<f64>,
}

fn geometry(ray0: &Vector3<f64>, e0: &Vector3<f64>, tilt: f64) -> Geometry {
    Geometry {
        person: Point3::from(*ray0),
        axis: (e0 * tilt.cos() + ray0 * tilt.sin()).normalize(),
    }
}

/// Camera pose (camera_from_cam0) from its placement around the person: the rotation and
/// the translation `t = −R·C`.
fn place(
    g: &Geometry,
    view: &(Vector3<f64>, Vector3<f64>),
    azimuth: f64,
    elevation: f64,
    distance: f64,
) -> (Rotation3<f64>, Vector3<f64>) {
    let to_cam0 = -g.person.coords.normalize();
    let h1 = (to_cam0 - g.axis * to_cam0.dot(&g.axis)).normalize();
    let h2 = g.axis.cross(&h1);
    let s = (h1 * azimuth.cos() + h2 * azimuth.sin()) * elevation.cos() + g.axis * elevation.sin();
    // The camera looks along −s (a unit vector) at the person, whatever its distance.
    let centre = g.person + s * distance;
    let rotation = triad(&-s, &g.axis, &view.0, &view.1);
    (rotation, -(rotation * centre.coords))
}

/// (tilt, azimuth, elevation, distance)
type Placement = (f64, f64, f64, f64);

fn pose_of(views: &[(Vector3<f64>, Vector3<f64>)], k: usize, p: &Placement) -> Isometry3<f64> {
    let g = geometry(&views[0].0, &views[0].1, p.0);
    let (rotation, translation) = place(&g, &views[k], p.1, p.2, p.3);
    Isometry3::from_parts(
        Translation3::from(translation),
        UnitQuaternion::from_rotation_matrix(&rotation),
    )
}

/// Placements scored side by side, one per `f32` lane.
const LANES: usize = 8;

/// What views 0 and `k` both saw of the search's frames.
struct PairObservations {
    /// `[x₀, y₀, xₖ, yₖ, c₀, cₖ]` (normalised points, confidences) of each joint seen in both
    /// views, frame after frame.
    joints: Vec<[f32; 6]>,
    /// End of each frame's joints in `joints`.
    frame_ends: Vec<usize>,
}

impl PairObservations {
    fn new(frames: &[&Frame], k: usize) -> Self {
        let mut joints = Vec::new();
        let mut frame_ends = Vec::new();
        for f in frames {
            for (a, b) in f.views[0].iter().zip(&f.views[k]) {
                if let (Some(a), Some(b)) = (a, b) {
                    joints.push(
                        [
                            a.normalized.x,
                            a.normalized.y,
                            b.normalized.x,
                            b.normalized.y,
                            a.confidence,
                            b.confidence,
                        ]
                        .map(|v| v as f32),
                    );
                }
            }
            frame_ends.push(joints.len());
        }
        Self { joints, frame_ends }
    }
}

/// `ln x` for `x ≥ 1` (finite): exponent and mantissa, `ln m = 2 atanh((m−1)/(m+1))` to the
/// 7th power (error < 2·10⁻⁵), branch-free so that eight lanes compute it at once (libm's `ln`
/// is a call per value).
#[inline(always)]
fn ln_at_least_one(x: f32) -> f32 {
    let bits = x.to_bits();
    let exponent = ((bits >> 23) as i32 - 127) as f32;
    let m = f32::from_bits((bits & 0x007f_ffff) | 0x3f80_0000);
    let u = (m - 1.0) / (m + 1.0);
    let u2 = u * u;
    exponent * std::f32::consts::LN_2 + 2.0 * u * (1.0 + u2 * (1.0 / 3.0 + u2 * (0.2 + u2 * (1.0 / 7.0))))
}

/// Two-view scores of `LANES` placements of one camera (`rotation[i][lane]` row-major,
/// `translation[i][lane]`; camera_from_cam0).
fn pair_scores(
    pair: &PairObservations,
    rotation: &[[f32; LANES]; 9],
    translation: &[[f32; LANES]; 3],
    s2: f32,
) -> [f64; LANES] {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked on the line above).
        return unsafe { pair_scores_avx2(pair, rotation, translation, s2) };
    }
    pair_scores_lanes(pair, rotation, translation, s2)
}

/// [`pair_scores_lanes`] compiled for AVX2; no fused multiply-adds (Rust never contracts
/// `a * b + c`), so the scores are the portable build's bit for bit.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn pair_scores_avx2(
    pair: &PairObservations,
    rotation: &[[f32; LANES]; 9],
    translation: &[[f32; LANES]; 3],
    s2: f32,
) -> [f64; LANES] {
    pair_scores_lanes(pair, rotation, translation, s2)
}

/// For each joint seen in both views: a closed-form two-view triangulation (the point between
/// the rays' closest points that balances the views' weighted reprojection errors, or either
/// ray's own point where the robust cost prefers one view to carry all the error), in front of
/// both cameras or not; the score is the point likelihood's, `−Σ cₖ ln(1 + eₖ²/s²)` over the
/// two views, with its penalty for a joint behind a camera and its mask for a frame with too
/// few joints in front. The point is not the robust DLT's, nor is `f32` arithmetic the
/// likelihood's, which is why this only ranks placements: the kept ones are scored again in
/// full.
#[inline(always)]
fn pair_scores_lanes(pair: &PairObservations, r: &[[f32; LANES]; 9], t: &[[f32; LANES]; 3], s2: f32) -> [f64; LANES] {
    let behind = 2.0 * super::likelihood::behind_camera_point_term() as f32;
    let inv_s2 = 1.0 / s2;
    let mut total = [0.0f64; LANES];
    let mut masked = [false; LANES];
    let mut first = 0;
    for &end in &pair.frame_ends {
        let mut score = [0.0f32; LANES];
        let mut in_front = [0u32; LANES];
        for &[x0, y0, xk, yk, c0, ck] in &pair.joints[first..end] {
            for l in 0..LANES {
                // a = R·(x₀, y₀, 1): ray 0 in camera k's frame; v = (xₖ, yₖ, 1): ray k.
                let ax = r[0][l] * x0 + r[1][l] * y0 + r[2][l];
                let ay = r[3][l] * x0 + r[4][l] * y0 + r[5][l];
                let az = r[6][l] * x0 + r[7][l] * y0 + r[8][l];
                let (tx, ty, tz) = (t[0][l], t[1][l], t[2][l]);
                let aa = ax * ax + ay * ay + az * az;
                let av = ax * xk + ay * yk + az;
                let vv = xk * xk + yk * yk + 1.0;
                let at = ax * tx + ay * ty + az * tz;
                let vt = xk * tx + yk * ty + tz;
                // min ‖λ₀a + t − λₖv‖²; det ≥ 0, near 0 for parallel rays.
                let det = aa * vv - av * av;
                let inv_det = 1.0 / det;
                let l0 = (av * vt - at * vv) * inv_det;
                let lk = (aa * vt - av * at) * inv_det;
                // The rays' closest points, λ₀a + t and λₖv in camera k's frame, and the point
                // between them that balances the two views' confidence-weighted reprojection
                // errors to first order (an offset of δ from ray i costs cᵢ(δ/λᵢ)²).
                let w = ck * l0 * l0 / (c0 * lk * lk + ck * l0 * l0);
                let (qx, qy, qz) = (l0 * ax + tx, l0 * ay + ty, l0 * az + tz);
                let mx = qx + w * (lk * xk - qx);
                let my = qy + w * (lk * yk - qy);
                let mz = qz + w * (lk - qz);
                let (dx, dy, dz) = (mx - tx, my - ty, mz - tz);
                let px = r[0][l] * dx + r[3][l] * dy + r[6][l] * dz;
                let py = r[1][l] * dx + r[4][l] * dy + r[7][l] * dz;
                let pz = r[2][l] * dx + r[5][l] * dy + r[8][l] * dz;
                let front = det > 1e-9 * aa * vv && l0 > 0.0 && lk > 0.0 && pz > 0.0 && mz > 0.0;
                let squared = |x: f32, y: f32, z: f32, ox: f32, oy: f32| {
                    let inv_z = 1.0 / z;
                    let (ex, ey) = (x * inv_z - ox, y * inv_z - oy);
                    (ex * ex + ey * ey) * inv_s2
                };
                let e0 = squared(px, py, pz, x0, y0);
                let ek = squared(mx, my, mz, xk, yk);
                // (`min` also maps a NaN of a lane behind a camera to a number.)
                let balanced = -(c0 * ln_at_least_one(1.0 + e0.min(1e12)) + ck * ln_at_least_one(1.0 + ek.min(1e12)));
                // The robust cost is concave far out, so for a joint the views disagree on
                // (an outlier) it is lower with all the error in one view: as the robust DLT
                // does, take the point on either ray where that scores better.
                let on_ray0 = squared(qx, qy, qz, xk, yk);
                let (rx, ry, rz) = (lk * xk - tx, lk * yk - ty, lk - tz);
                let (ux, uy, uz) = (
                    r[0][l] * rx + r[3][l] * ry + r[6][l] * rz,
                    r[1][l] * rx + r[4][l] * ry + r[7][l] * rz,
                    r[2][l] * rx + r[5][l] * ry + r[8][l] * rz,
                );
                let on_rayk = squared(ux, uy, uz, x0, y0);
                let on_ray0 = if qz > 0.0 {
                    -ck * ln_at_least_one(1.0 + on_ray0.min(1e12))
                } else {
                    behind
                };
                let on_rayk = if uz > 0.0 {
                    -c0 * ln_at_least_one(1.0 + on_rayk.min(1e12))
                } else {
                    behind
                };
                let term = balanced.max(on_ray0).max(on_rayk);
                score[l] += if front { term } else { behind };
                in_front[l] += front as u32;
            }
        }
        let triangulated = end - first;
        for l in 0..LANES {
            total[l] += score[l] as f64;
            masked[l] |= super::likelihood::masked(in_front[l] as usize, triangulated);
        }
        first = end;
    }
    std::array::from_fn(|l| if masked[l] { f64::NEG_INFINITY } else { total[l] })
}

/// `LANES` poses (rotation, translation) side by side: `rotation[i][lane]` row-major.
#[allow(clippy::type_complexity)]
fn lanes_of(mut pose: impl FnMut(usize) -> (Rotation3<f64>, Vector3<f64>)) -> ([[f32; LANES]; 9], [[f32; LANES]; 3]) {
    let mut rotation = [[0.0f32; LANES]; 9];
    let mut translation = [[0.0f32; LANES]; 3];
    for l in 0..LANES {
        let (r, t) = pose(l);
        for (i, row) in rotation.iter_mut().enumerate() {
            row[l] = r.matrix()[(i / 3, i % 3)] as f32;
        }
        for (row, v) in translation.iter_mut().zip(t.iter()) {
            row[l] = *v as f32;
        }
    }
    (rotation, translation)
}

/// Scores of `placements` of camera `k`, in their order: `LANES` at a time, in parallel (a
/// placement's score does not depend on its neighbours, nor on the thread count).
fn score_placements(
    views: &[(Vector3<f64>, Vector3<f64>)],
    k: usize,
    pair: &PairObservations,
    s2: f32,
    placements: &[Placement],
) -> Vec<f64> {
    placements
        .par_chunks(LANES)
        .flat_map_iter(|chunk| {
            // A short last chunk repeats its first placement in the spare lanes.
            let (rotation, translation) = lanes_of(|l| {
                let p = chunk.get(l).unwrap_or(&chunk[0]);
                let g = geometry(&views[0].0, &views[0].1, p.0);
                place(&g, &views[k], p.1, p.2, p.3)
            });
            let scores = pair_scores(pair, &rotation, &translation, s2);
            scores.into_iter().take(chunk.len())
        })
        .collect()
}

/// Returns up to `options.candidates` distinct hypotheses (normalised gauge), best first; empty
/// when a view shows no person.
pub fn person_search(
    frames: &[Frame],
    cameras: &[crate::geometry::Camera],
    options: &SearchOptions,
    rng: &mut impl Rng,
) -> Vec<Hypothesis> {
    let k_count = cameras.len();
    let step = (frames.len() as f64 / options.frames.max(1) as f64).max(1.0);
    let chosen: Vec<&Frame> = (0..frames.len().min(options.frames.max(1)))
        .map(|i| &frames[((i as f64 * step) as usize).min(frames.len() - 1)])
        .collect();
    let Some(views) = people_in_views(&chosen, k_count) else {
        return Vec::new();
    };
    let owned: Vec<Frame> = chosen.iter().map(|f| (*f).clone()).collect();
    let likelihood = LikelihoodOptions {
        kind: LikelihoodKind::Points,
        ..Default::default()
    };
    let full = Evidence::new(&owned, cameras, &likelihood, None);
    let s2 = (full.robust_scale * full.robust_scale) as f32;
    // Per camera: the kept candidates' poses, best first.
    let mut kept: Vec<Vec<Isometry3<f64>>> = Vec::new();
    for k in 1..k_count {
        let pair = PairObservations::new(&chosen, k);
        let coarse: Vec<Placement> = (0..options.per_camera)
            .map(|_| {
                (
                    rng.random_range(-0.7..0.7),
                    rng.random_range(0.0..std::f64::consts::TAU),
                    rng.random_range(-0.7..0.7),
                    rng.random_range(0.4f64.ln()..2.5f64.ln()).exp(),
                )
            })
            .collect();
        // The best `keep` of `scored` and `draws` together, best first, ties in order (scores
        // computed alone: the same whatever the thread count).
        let keep_best = |scored: Vec<(f64, Placement)>, draws: Vec<Placement>| -> Vec<(f64, Placement)> {
            let scores = score_placements(&views, k, &pair, s2, &draws);
            let all: Vec<(f64, Placement)> = scored
                .into_iter()
                .chain(scores.into_iter().zip(draws).filter(|(l, _)| l.is_finite()))
                .collect();
            // The best `keep` selected, then sorted.
            let mut order: Vec<usize> = (0..all.len()).collect();
            let by_score = |a: &usize, b: &usize| all[*b].0.total_cmp(&all[*a].0).then(a.cmp(b));
            if options.keep > 0 && order.len() > options.keep {
                order.select_nth_unstable_by(options.keep - 1, by_score);
            }
            order.truncate(options.keep);
            order.sort_by(by_score);
            order.into_iter().map(|i| all[i]).collect()
        };
        let scored = keep_best(Vec::new(), coarse);
        // Second stage: a finer search around each survivor.
        let fine: Vec<Placement> = scored
            .iter()
            .flat_map(|(_, p)| {
                (0..options.per_camera / (2 * options.keep.max(1)))
                    .map(|_| {
                        (
                            p.0 + rng.random_range(-0.1..0.1),
                            p.1 + rng.random_range(-0.15..0.15),
                            p.2 + rng.random_range(-0.1..0.1),
                            p.3 * rng.random_range(-0.15f64..0.15).exp(),
                        )
                    })
                    .collect::<Vec<_>>()
            })
            .collect();
        let scored = keep_best(scored, fine);
        kept.push(scored.iter().map(|(_, p)| pose_of(&views, k, p)).collect());
    }
    if kept.iter().any(|c| c.is_empty()) {
        return Vec::new();
    }
    // Coordinate ascent over the kept candidates, one pass over cameras 2… from each of camera
    // 1's candidates (the starts in parallel, collected in order): a second pass changed little
    // beside keeping more candidates per camera (`SearchOptions::keep`).
    // Into `y`, reused: a start scores some two dozen trials.
    let assemble_into = |pick: &[usize], y: &mut Hypothesis| {
        y.clear();
        y.push(Isometry3::identity());
        y.extend(pick.iter().enumerate().map(|(c, &i)| kept[c][i]));
        let scale = y[1].translation.vector.norm();
        for p in y.iter_mut() {
            p.translation.vector /= scale;
        }
    };
    let mut results: Vec<(f64, Hypothesis)> = (0..kept[0].len())
        .into_par_iter()
        .filter_map(|start| {
            let mut pick = vec![0; k_count - 1];
            pick[0] = start;
            let mut poses = Vec::with_capacity(k_count);
            assemble_into(&pick, &mut poses);
            let mut best = log_likelihood(&full, &poses, &likelihood);
            for c in 1..k_count - 1 {
                for i in 0..kept[c].len() {
                    let current = pick[c];
                    if i == current {
                        // The current pick: its likelihood is `best` (it could not be taken).
                        continue;
                    }
                    // Tried in place, and put back unless it is taken.
                    pick[c] = i;
                    assemble_into(&pick, &mut poses);
                    // Only a better trial is taken: one below `best` may stop early.
                    let l = log_likelihood_above(&full, &poses, &likelihood, best);
                    if l > best {
                        best = l;
                    } else {
                        pick[c] = current;
                    }
                }
            }
            assemble_into(&pick, &mut poses);
            best.is_finite().then_some((best, poses))
        })
        .collect();
    results.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut out: Vec<Hypothesis> = Vec::new();
    for (_, y) in results {
        let distinct = out.iter().all(|o| {
            o.iter()
                .zip(&y)
                .skip(1)
                .any(|(a, b)| a.rotation.angle_to(&b.rotation) > 0.05)
        });
        if distinct {
            out.push(y);
        }
        if out.len() >= options.candidates {
            break;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::align::normalize_poses;
    use crate::scene::synthetic::{generate, SyntheticOptions};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// A synthetic h36m scene with 4 px of noise and the given fraction of outliers.
    fn noisy_scene(frames: usize, seed: u64, outliers: f64) -> crate::scene::Scene {
        generate(&SyntheticOptions {
            seed,
            ..SyntheticOptions::noisy(frames, 4.0, outliers)
        })
        .expect("the test scene's parameters are valid")
    }

    /// The largest angle (°) between a view's centroid ray and the direction from its camera to
    /// the point closest to all the rays: how far the views' centroids are from being
    /// projections of one 3D point.
    fn ray_inconsistency_deg(rays: &[Vector3<f64>], camera_from_cam0: &[Isometry3<f64>]) -> f64 {
        let (mut a, mut b) = (Matrix3::zeros(), Vector3::zeros());
        let lines: Vec<(Point3<f64>, Vector3<f64>)> = rays
            .iter()
            .zip(camera_from_cam0)
            .map(|(r, pose)| {
                let inverse = pose.inverse();
                (inverse * Point3::origin(), inverse.rotation * r)
            })
            .collect();
        for (c, d) in &lines {
            let p = Matrix3::identity() - d * d.transpose();
            a += p;
            b += p * c.coords;
        }
        let x = a.try_inverse().expect("the rays are not parallel") * b;
        lines
            .iter()
            .map(|(c, d)| d.angle(&(x - c.coords)).to_degrees())
            .fold(0.0, f64::max)
    }

    #[test]
    fn an_outlier_in_one_view_keeps_the_views_centroids_on_one_point() {
        let mut scene = noisy_scene(1, 4, 0.0);
        let world = scene.camera_from_world.clone().expect("synthetic scenes have cameras");
        let (poses, _) = normalize_poses(&world).expect("the rig has a baseline");
        let inconsistency = |scene: &crate::scene::Scene, plain: bool| {
            let frames = [&scene.frames[0]];
            let rays: Vec<Vector3<f64>> = if plain {
                (0..4)
                    .map(|k| {
                        centroid_and_axis(&frames, k, |_, _| 1.0)
                            .expect("every view sees the person")
                            .0
                    })
                    .collect()
            } else {
                people_in_views(&frames, 4)
                    .expect("every view sees the person")
                    .into_iter()
                    .map(|(ray, _)| ray)
                    .collect()
            };
            ray_inconsistency_deg(&rays, &poses)
        };
        let (clean_shared, clean_plain) = (inconsistency(&scene, false), inconsistency(&scene, true));
        // The head of view 2, 200 px off with a low confidence: an OpenPose-like outlier.
        let focal = scene.cameras[2].intrinsics.mean_focal();
        let head = scene.frames[0].views[2][10].as_mut().expect("the head is seen");
        head.normalized.x += 200.0 / focal;
        head.confidence = 0.2;
        let (shared, plain) = (inconsistency(&scene, false), inconsistency(&scene, true));
        assert!(
            shared < clean_shared + 0.02,
            "shared weights: {shared:.3}° with the outlier, {clean_shared:.3}° without"
        );
        assert!(
            plain > clean_plain + 0.1,
            "plain means: {plain:.3}° with the outlier, {clean_plain:.3}° without"
        );
    }

    #[test]
    fn the_lane_logarithm_is_within_its_stated_error() {
        let mut worst: f64 = 0.0;
        for i in 0..200_000 {
            // 1 … 10¹², dense near 1 where the robust terms live.
            let x = (1.0f64 + 1e-6 * i as f64) * 10f64.powf(12.0 * (i % 97) as f64 / 96.0);
            let x = x as f32;
            let error = (ln_at_least_one(x) as f64 - (x as f64).ln()).abs();
            worst = worst.max(error - 1e-7 * (x as f64).ln());
        }
        assert!(worst < 2e-5, "{worst}");
    }

    /// Scores of `poses` of camera `k` by the search's two-view score and by the point
    /// likelihood of views 0 and k alone.
    fn both_scores(
        frames: &[Frame],
        cameras: &[crate::geometry::Camera],
        k: usize,
        poses: &[Isometry3<f64>],
    ) -> Vec<(f64, f64)> {
        let likelihood = LikelihoodOptions {
            kind: LikelihoodKind::Points,
            ..Default::default()
        };
        let pair_frames: Vec<Frame> = frames
            .iter()
            .map(|f| {
                let mut f = f.clone();
                for (i, v) in f.views.iter_mut().enumerate() {
                    if i != 0 && i != k {
                        *v = [None; crate::scene::JOINT_COUNT];
                    }
                }
                f
            })
            .collect();
        let evidence = Evidence::new(&pair_frames, cameras, &likelihood, None);
        let s2 = (evidence.robust_scale * evidence.robust_scale) as f32;
        let chosen: Vec<&Frame> = frames.iter().collect();
        let pair = PairObservations::new(&chosen, k);
        poses
            .chunks(LANES)
            .flat_map(|chunk| {
                let (rotation, translation) = lanes_of(|l| {
                    let p = chunk.get(l).unwrap_or(&chunk[0]);
                    (p.rotation.to_rotation_matrix(), p.translation.vector)
                });
                let fast = pair_scores(&pair, &rotation, &translation, s2);
                chunk
                    .iter()
                    .zip(fast)
                    .map(|(p, fast)| {
                        let mut y = vec![Isometry3::identity(); cameras.len()];
                        y[k] = *p;
                        (fast, log_likelihood(&evidence, &y, &likelihood))
                    })
                    .collect::<Vec<_>>()
            })
            .collect()
    }

    #[test]
    fn the_avx2_build_of_the_two_view_score_equals_the_portable_one() {
        let scene = noisy_scene(3, 5, 0.1);
        let chosen: Vec<&Frame> = scene.frames.iter().collect();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for k in 1..scene.cameras.len() {
            let pair = PairObservations::new(&chosen, k);
            for _ in 0..50 {
                // Any rotation and translation, behind the cameras too.
                let (rotation, translation) = lanes_of(|_| {
                    let axis = Vector3::new(rng.random(), rng.random(), rng.random()) - Vector3::repeat(0.5);
                    let t = (Vector3::new(rng.random(), rng.random(), rng.random()) - Vector3::repeat(0.5)) * 4.0;
                    (Rotation3::from_scaled_axis(axis * 6.0), t)
                });
                let dispatched = pair_scores(&pair, &rotation, &translation, 1e-4);
                let portable = pair_scores_lanes(&pair, &rotation, &translation, 1e-4);
                for (a, b) in dispatched.iter().zip(&portable) {
                    assert_eq!(a.to_bits(), b.to_bits(), "camera {k}: {a} against {b}");
                }
            }
        }
    }

    fn ranks(values: &[f64]) -> Vec<f64> {
        let mut order: Vec<usize> = (0..values.len()).collect();
        order.sort_by(|a, b| values[*a].total_cmp(&values[*b]));
        let mut r = vec![0.0; values.len()];
        for (rank, i) in order.into_iter().enumerate() {
            r[i] = rank as f64;
        }
        r
    }

    #[test]
    fn the_two_view_score_ranks_poses_as_the_point_likelihood_does() {
        let scene = noisy_scene(2, 3, 0.05);
        let (truth, _) = normalize_poses(scene.camera_from_world.as_ref().unwrap()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for (k, true_pose) in truth.iter().enumerate().skip(1) {
            // Poses from the truth out to ~20°, and depth-reversed ones (t → −t) among them.
            let poses: Vec<Isometry3<f64>> = (0..400)
                .map(|i| {
                    let spread = 0.35 * rng.random::<f64>();
                    let axis = Vector3::new(rng.random(), rng.random(), rng.random()) - Vector3::repeat(0.5);
                    let rotation = UnitQuaternion::from_scaled_axis(axis.normalize() * spread) * true_pose.rotation;
                    let shift =
                        (Vector3::new(rng.random(), rng.random(), rng.random()) - Vector3::repeat(0.5)) * spread;
                    let mut t = true_pose.translation.vector + shift;
                    if i % 10 == 0 {
                        t = -t;
                    }
                    Isometry3::from_parts(Translation3::from(t), rotation)
                })
                .collect();
            let scores = both_scores(&scene.frames, &scene.cameras, k, &poses);
            // Both mask the same poses (behind a camera).
            let disagree = scores.iter().filter(|(f, e)| f.is_finite() != e.is_finite()).count();
            assert!(disagree <= 4, "camera {k}: {disagree} of 400 masked by one score only");
            let finite: Vec<(f64, f64)> = scores
                .iter()
                .copied()
                .filter(|(f, e)| f.is_finite() && e.is_finite())
                .collect();
            assert!(finite.len() > 300, "camera {k}: {} finite", finite.len());
            let (fast, exact): (Vec<f64>, Vec<f64>) = finite.iter().copied().unzip();
            let (rf, re) = (ranks(&fast), ranks(&exact));
            let n = rf.len() as f64;
            let d2: f64 = rf.iter().zip(&re).map(|(a, b)| (a - b) * (a - b)).sum();
            let spearman = 1.0 - 6.0 * d2 / (n * (n * n - 1.0));
            assert!(spearman > 0.95, "camera {k}: rank correlation {spearman}");
            // The search keeps the best few: the pose the two-view score ranks first is among
            // the point likelihood's best.
            let best_fast = (0..rf.len()).max_by(|a, b| rf[*a].total_cmp(&rf[*b])).expect("poses");
            let place_exact = n - 1.0 - re[best_fast];
            assert!(
                place_exact < 8.0,
                "camera {k}: the two-view score's best is the likelihood's {place_exact}th"
            );
            eprintln!("camera {k}: rank correlation {spearman:.4}, {disagree} masked by one only, {} finite, best {place_exact}", finite.len());
        }
    }
}
