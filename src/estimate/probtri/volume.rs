//! The explicit 3D heatmap read out at the end: for each joint, a cube in camera 0's frame
//! (the same under every hypothesis, camera 0 being the world) centred at the joint
//! triangulated with the output cameras, side 0.15 × body height, `n³` points. Each
//! hypothesis contributes `Πₖ (ε + (1−ε) Hₖⱼ(proj(z, yₖ)))`, the product form of the
//! likelihood; the volume is the weighted average over hypotheses, read by soft-argmax.
//!
//! # Pitfalls
//! - Soft-argmax is the centroid of the values above the cube's minimum, so a cube that does
//!   not contain the peak answers with a point inside the cube, biased towards the peak's side
//!   and never beyond it: the cube is centred on the triangulated joint for that reason.
//! - A point behind a camera, or outside the window that holds its heatmap's mass, reads 0
//!   there, so that view multiplies it by `ε` alone: where a view cannot see part of the cube,
//!   the other views shape it.
//! - The volume lives in camera 0's frame and the normalised gauge (`‖t₁‖ = 1`); its side is
//!   a fraction of the body height in the same units, so it follows the gauge's scale.

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

use super::likelihood::{Evidence, LikelihoodOptions};
use super::proposal::Hypothesis;
use super::sampler::soft_argmax;
use crate::scene::{Skeleton3, JOINT_COUNT};
use crate::trace::JointVolume;

/// Weighted-average volumes of frame `f`; returns the soft-argmax joints and, if `record`,
/// the volumes.
pub fn average_volume(
    evidence: &Evidence,
    f: usize,
    centres: &Skeleton3,
    hypotheses: &[(&Hypothesis, f64)],
    options: &LikelihoodOptions,
    n: usize,
    record: bool,
) -> (Skeleton3, Vec<JointVolume>) {
    let frame = &evidence.frames[f];
    // Fine enough to resolve the heatmaps back-projected peak (a few cm), wide enough to hold
    // the joint's posterior spread; an odd point count puts the centre on the grid.
    let side = 0.15 * crate::scene::largest_distance(centres.iter().flatten()).max(1e-6);
    let eps = options.epsilon as f32;
    let step = if n > 1 { side / (n - 1) as f64 } else { 0.0 };
    // Joints in parallel (each alone, collected in order: the same values whatever the threads).
    let per_joint: Vec<Option<(Point3<f64>, Option<JointVolume>)>> = (0..JOINT_COUNT)
        .into_par_iter()
        .map(|j| {
            let centre = centres[j]?;
            let corner = centre - Vector3::repeat(side / 2.0);
            let points = n * n * n;
            let mut values = vec![0f32; points];
            // The views that see joint `j` with heatmaps: the same for every hypothesis.
            let views: Vec<_> = (0..evidence.cameras)
                .filter(|&k| frame.observations[k][j].is_some())
                .filter_map(|k| frame.heatmaps[k].as_ref().map(|m| (k, m)))
                .collect();
            // With no view, no hypothesis adds to the volume (it stays flat).
            let scored = if views.is_empty() { &[][..] } else { hypotheses };
            // The cube's points, in the order of `values`.
            let cube: Vec<Point3<f64>> = (0..points)
                .map(|i| {
                    let (a, b, c) = (i / (n * n), (i / n) % n, i % n);
                    corner + Vector3::new(a as f64, b as f64, c as f64) * step
                })
                .collect();
            // One view at a time over the whole cube, in two passes (projections, then
            // branch-free reads); every value is computed as a point-by-point walk computes it,
            // in its order.
            let (mut product, mut xs, mut ys) = (vec![1f32; points], vec![0f32; points], vec![0f32; points]);
            let mut front = vec![false; points];
            for (y, w) in scored {
                product.fill(1.0);
                for &(k, maps) in &views {
                    for (i, z) in cube.iter().enumerate() {
                        let p = y[k] * z;
                        front[i] = p.z > 0.0;
                        (xs[i], ys[i]) = ((p.x / p.z) as f32, (p.y / p.z) as f32);
                    }
                    maps.multiply_values(j, &xs, &ys, &front, &mut product, eps);
                }
                let w = *w as f32;
                for (value, p) in values.iter_mut().zip(&product) {
                    *value += w * p;
                }
            }
            let argmax = soft_argmax(&corner, side, n, &values);
            let volume = record.then_some(JointVolume {
                joint: j,
                corner,
                side,
                n,
                values,
                soft_argmax: argmax,
            });
            Some((argmax, volume))
        })
        .collect();
    let mut joints: Skeleton3 = [None; JOINT_COUNT];
    let mut volumes = Vec::new();
    for (j, found) in per_joint.into_iter().enumerate() {
        if let Some((argmax, volume)) = found {
            joints[j] = Some(argmax);
            volumes.extend(volume);
        }
    }
    (joints, volumes)
}
