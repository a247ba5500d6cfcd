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
//! `τ` are searched, each camera against camera 0 alone (two-view robust reprojection
//! likelihood); the best candidates are then combined by coordinate ascent on the all-view
//! likelihood.
//!
//! # Pitfalls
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
use crate::scene::Frame;

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SearchOptions {
    /// Candidates drawn per camera.
    pub per_camera: usize,
    /// Best candidates kept per camera for the combination.
    pub keep: usize,
    /// Frames of the window used by the search (evenly spaced).
    pub frames: usize,
}

impl Default for SearchOptions {
    fn default() -> Self {
        Self {
            per_camera: 2048,
            keep: 8,
            frames: 8,
        }
    }
}

/// Draws scored between two updates of the search's floor.
const SEARCH_CHUNK: usize = 128;

/// Image centroid ray and body-axis direction (both in the camera's frame) of a view.
fn person_in_view(frames: &[&Frame], k: usize) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let (mut sum, mut n) = (Vector2::zeros(), 0.0);
    let (mut upper, mut nu, mut lower, mut nl) = (Vector2::zeros(), 0.0, Vector2::zeros(), 0.0);
    for f in frames {
        for (j, o) in f.views[k].iter().enumerate() {
            let Some(o) = o else { continue };
            sum += o.normalized;
            n += 1.0;
            // Head, neck/nose and shoulders above; knees and ankles below.
            if matches!(j, 8 | 9 | 10 | 11 | 14) {
                upper += o.normalized;
                nu += 1.0;
            }
            if matches!(j, 2 | 3 | 5 | 6) {
                lower += o.normalized;
                nl += 1.0;
            }
        }
    }
    if n == 0.0 {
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
fn triad(v: &Vector3<f64>, w: &Vector3<f64>, r: &Vector3<f64>, e: &Vector3<f64>) -> UnitQuaternion<f64> {
    let w = (w - v * w.dot(v)).normalize();
    let e = (e - r * e.dot(r)).normalize();
    let world = Matrix3::from_columns(&[*v, w, v.cross(&w)]);
    let camera = Matrix3::from_columns(&[*r, e, r.cross(&e)]);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(camera * world.transpose()))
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

/// Camera pose (camera_from_cam0) from its placement around the person.
fn place(
    g: &Geometry,
    view: &(Vector3<f64>, Vector3<f64>),
    azimuth: f64,
    elevation: f64,
    distance: f64,
) -> Isometry3<f64> {
    let to_cam0 = -g.person.coords.normalize();
    let h1 = (to_cam0 - g.axis * to_cam0.dot(&g.axis)).normalize();
    let h2 = g.axis.cross(&h1);
    let s = (h1 * azimuth.cos() + h2 * azimuth.sin()) * elevation.cos() + g.axis * elevation.sin();
    let centre = g.person + s * distance;
    let v = (g.person - centre).normalize();
    let rotation = triad(&v, &g.axis, &view.0, &view.1);
    Isometry3::from_parts(Translation3::from(-(rotation * centre.coords)), rotation)
}

/// Returns up to `count` distinct hypotheses (normalised gauge), best first; empty when a view
/// shows no person.
pub fn person_search(
    frames: &[Frame],
    cameras: &[crate::geometry::Camera],
    options: &SearchOptions,
    count: usize,
    rng: &mut impl Rng,
) -> Vec<Hypothesis> {
    let k_count = cameras.len();
    let step = (frames.len() as f64 / options.frames.max(1) as f64).max(1.0);
    let chosen: Vec<&Frame> = (0..frames.len().min(options.frames.max(1)))
        .map(|i| &frames[((i as f64 * step) as usize).min(frames.len() - 1)])
        .collect();
    let Some(views) = (0..k_count)
        .map(|k| person_in_view(&chosen, k))
        .collect::<Option<Vec<_>>>()
    else {
        return Vec::new();
    };
    let owned: Vec<Frame> = chosen.iter().map(|f| (*f).clone()).collect();
    let likelihood = LikelihoodOptions {
        kind: LikelihoodKind::Points,
        ..Default::default()
    };
    let pair_evidence: Vec<Evidence> = (1..k_count)
        .map(|k| {
            // Only views 0 and k: the others' observations removed.
            let pair: Vec<Frame> = owned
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
            Evidence::new(&pair, cameras, &likelihood, None)
        })
        .collect();
    let full = Evidence::new(&owned, cameras, &likelihood, None);
    // Per camera: (tilt, azimuth, elevation, distance) candidates, drawn sequentially.
    let mut kept: Vec<Vec<(f64, f64, Isometry3<f64>)>> = Vec::new();
    // (tilt, azimuth, elevation, distance)
    type Placement = (f64, f64, f64, f64);
    for k in 1..k_count {
        let draws: Vec<Placement> = (0..options.per_camera)
            .map(|_| {
                (
                    rng.random_range(-0.7..0.7),
                    rng.random_range(0.0..std::f64::consts::TAU),
                    rng.random_range(-0.7..0.7),
                    rng.random_range(0.4f64.ln()..2.5f64.ln()).exp(),
                )
            })
            .collect();
        // Scores every draw and keeps the best `keep`, in chunks of fixed size: the `keep`-th
        // best score so far is a floor below which a draw cannot be kept, so its likelihood may
        // stop early. The chunks do not depend on the thread count, nor does the result, which
        // equals scoring every draw in full.
        let keep_best = |best: &mut Vec<(f64, Placement, Isometry3<f64>)>, draws: &[Placement]| {
            for chunk in draws.chunks(SEARCH_CHUNK) {
                let floor = match options.keep {
                    keep if keep > 0 && best.len() >= keep => best[keep - 1].0,
                    _ => f64::NEG_INFINITY,
                };
                let scored: Vec<(f64, Placement, Isometry3<f64>)> = chunk
                    .par_iter()
                    .map(|&(tilt, azimuth, elevation, distance)| {
                        let g = geometry(&views[0].0, &views[0].1, tilt);
                        let pose = place(&g, &views[k], azimuth, elevation, distance);
                        // The pair evidence holds views 0 and k only: the other poses do not matter.
                        let mut y = vec![Isometry3::identity(); k_count];
                        y[k] = pose;
                        (
                            log_likelihood_above(&pair_evidence[k - 1], &y, &likelihood, floor),
                            (tilt, azimuth, elevation, distance),
                            pose,
                        )
                    })
                    .collect();
                best.extend(scored.into_iter().filter(|s| s.0.total_cmp(&floor).is_ge()));
                best.sort_by(|a, b| b.0.total_cmp(&a.0));
                best.truncate(options.keep);
            }
        };
        let mut scored = Vec::new();
        keep_best(&mut scored, &draws);
        // Second stage: a finer search around each survivor.
        let fine: Vec<Placement> = scored
            .iter()
            .flat_map(|(_, p, _)| {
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
        keep_best(&mut scored, &fine);
        kept.push(scored.into_iter().map(|(l, p, pose)| (l, p.0, pose)).collect());
    }
    if kept.iter().any(|c| c.is_empty()) {
        return Vec::new();
    }
    // Coordinate ascent over the kept candidates, from each of camera 1's candidates.
    let mut results: Vec<(f64, Hypothesis)> = Vec::new();
    let assemble = |pick: &[usize]| -> Hypothesis {
        let mut y = vec![Isometry3::identity()];
        for (c, &i) in pick.iter().enumerate() {
            y.push(kept[c][i].2);
        }
        let scale = y[1].translation.vector.norm();
        for p in y.iter_mut() {
            p.translation.vector /= scale;
        }
        y
    };
    for start in 0..kept[0].len() {
        let mut pick = vec![0; k_count - 1];
        pick[0] = start;
        let mut best = log_likelihood(&full, &assemble(&pick), &likelihood);
        for _ in 0..2 {
            for c in 1..k_count - 1 {
                for i in 0..kept[c].len() {
                    let mut trial = pick.clone();
                    trial[c] = i;
                    // Only a better trial is taken: one below `best` may stop early.
                    let l = log_likelihood_above(&full, &assemble(&trial), &likelihood, best);
                    if l > best {
                        best = l;
                        pick = trial;
                    }
                }
            }
        }
        if best.is_finite() {
            results.push((best, assemble(&pick)));
        }
    }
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
        if out.len() >= count {
            break;
        }
    }
    out
}
