//! The explicit 3D heatmap read out at the end: for each joint, a cube in camera 0's frame
//! (the same under every hypothesis, camera 0 being the world) centred at the joint
//! triangulated with the output cameras, side 0.15 × body height, `n³` points. Each
//! hypothesis contributes `Πₖ (ε + (1−ε) Hₖⱼ(proj(z, yₖ)))`, the product form of the
//! likelihood; the volume is the weighted average over hypotheses, read by soft-argmax. Each
//! hypothesis's values come from the likelihood's own cube walk (`likelihood::CubeReadout`), so
//! the volumes a trace records are what the product likelihood reads.
//!
//! # Pitfalls
//! - Soft-argmax is the centroid of the values above the cube's minimum, so a cube that does
//!   not contain the peak answers with a point inside the cube, biased towards the peak's side
//!   and never beyond it: the cube is centred on the triangulated joint for that reason.
//! - A point behind a camera, or outside the window that holds its heatmap's mass, reads 0
//!   there, so that view multiplies it by `ε` alone: where a view cannot see part of the cube,
//!   the other views shape it.
//! - The walk steps its points in `f32` from the cube's corner: a value agrees with one
//!   projected in `f64` to about 10⁻⁵ of a heatmap cell, not bit for bit.
//! - The volume lives in camera 0's frame and the normalised gauge (`‖t₁‖ = 1`); its side is
//!   a fraction of the body height in the same units, so it follows the gauge's scale.

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

use super::likelihood::{CubeReadout, Evidence, LikelihoodOptions};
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
    // Joints in parallel (each alone, collected in order: the same values whatever the threads).
    let per_joint: Vec<Option<(Point3<f64>, Option<JointVolume>)>> = (0..JOINT_COUNT)
        .into_par_iter()
        // One set of working arrays per thread: every value in them is written before it is
        // read, so which joints share one does not change a bit.
        .map_init(
            || CubeReadout::new(n),
            |readout, j| {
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
                for (y, w) in scored {
                    let posed: Vec<_> = views.iter().map(|&(k, maps)| (&y[k], maps)).collect();
                    let product = readout.products(&posed, j, centre, side, eps);
                    let w = *w as f32;
                    // `values` is ordered (a, b, c), the walk's products (c, a, b).
                    for (line, values) in values.chunks_exact_mut(n).enumerate() {
                        for (c, value) in values.iter_mut().enumerate() {
                            *value += w * product[c * n * n + line];
                        }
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
            },
        )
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::align::normalize_poses;
    use crate::scene::synthetic::{generate, SyntheticOptions};

    #[test]
    fn each_volume_value_is_the_weighted_product_at_its_own_point() {
        let scene = generate(&SyntheticOptions {
            frames: 1,
            seed: 4,
            ..Default::default()
        })
        .expect("the default synthetic scene is valid");
        let (truth, _) = normalize_poses(scene.camera_from_world.as_ref().expect("synthetic scenes have cameras"))
            .expect("the synthetic rig has a baseline");
        let options = LikelihoodOptions::default();
        let evidence = Evidence::new(&scene.frames, &scene.cameras, &options, None);
        let frame = &evidence.frames[0];
        // Centres a few centimetres off the joints, so that each volume's peak is off its centre
        // and a transposed axis would move it; two hypotheses: the truth and camera 2 moved.
        let mut centres: Skeleton3 = [None; JOINT_COUNT];
        for (j, joint) in super::super::likelihood::triangulate_frame(frame, &truth, evidence.robust_scale)
            .iter()
            .enumerate()
        {
            centres[j] = joint.map(|(p, _)| p + Vector3::new(0.02, -0.01, 0.015));
        }
        let mut moved = truth.clone();
        moved[2].translation.vector.x += 0.01;
        let hypotheses = [(&truth, 0.7), (&moved, 0.3)];
        let n = 7;
        let (joints, volumes) = average_volume(&evidence, 0, &centres, &hypotheses, &options, n, true);
        assert_eq!(volumes.len(), centres.iter().flatten().count());
        let eps = options.epsilon as f32;
        for volume in &volumes {
            let j = volume.joint;
            let step = volume.side / (n - 1) as f64;
            let mut highest = (0f32, 0);
            for (i, &value) in volume.values.iter().enumerate() {
                let (a, b, c) = (i / (n * n), (i / n) % n, i % n);
                let z = volume.corner + Vector3::new(a as f64, b as f64, c as f64) * step;
                let mut expected = 0f32;
                for (y, w) in &hypotheses {
                    let mut product = 1f32;
                    for k in (0..evidence.cameras).filter(|&k| frame.observations[k][j].is_some()) {
                        let Some(maps) = &frame.heatmaps[k] else { continue };
                        let p = y[k] * z;
                        let v = if p.z > 0.0 {
                            maps.value(j, (p.x / p.z) as f32, (p.y / p.z) as f32)
                        } else {
                            0.0
                        };
                        product *= eps + (1.0 - eps) * v;
                    }
                    expected += *w as f32 * product;
                }
                assert!(
                    (value - expected).abs() < 1e-4,
                    "joint {j}, point ({a}, {b}, {c}): {value} against {expected}"
                );
                if value > highest.0 {
                    highest = (value, i);
                }
            }
            // The peak is off the cube's centre point, and the soft-argmax is drawn towards it.
            assert_ne!(highest.1, (n * n * n) / 2, "joint {j}");
            let centre = centres[j].expect("a volume has a centre");
            assert!(
                (joints[j].expect("a volume has a readout") - centre).norm() > 1e-3,
                "joint {j}"
            );
        }
    }
}
