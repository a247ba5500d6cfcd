//! Likelihoods `p(X²ᴰ | y)` of a camera hypothesis `y` (all K poses, normalised gauge) given
//! the 2D evidence of a window of frames. All of them first triangulate every joint under the
//! hypothesis (confidence-weighted DLT, three Cauchy re-weighting passes) and mask hypotheses
//! that put joints behind a camera that sees them. Then (BRIEF §2):
//!
//! - `product` (default of `pt`): `Σⱼ log meanₓ∈cubeⱼ Πₖ (ε + (1−ε) Hₖⱼ(proj(z, yₖ)))`, a small
//!   cube of `n³` points per joint (4³, side 0.02 × body height by default) centred at the
//!   triangulated joint;
//! - `heatmap-points`: `Σⱼ Σₖ log(ε + (1−ε) Hₖⱼ(proj(Xⱼ, yₖ)))`, no cube;
//! - `points` (default of `pt-points`): `−Σⱼ Σₖ cₖⱼ log(1 + ‖proj(Xⱼ, yₖ) − xₖⱼ‖² / s²)`;
//! - `paper`: the paper's term read literally, `x³ᴰ(z) = meanₖ Hₖ(proj(z, yₖ))`,
//!   `fₖ = Σ_z (x³ᴰ Hₖ)² (Hₖ − x³ᴰ)`, `log p = −Σ |fₖ|`. Kept to show its failure: `fₖ = 0`
//!   wherever the cube misses the heatmaps, so hypotheses that miss score best.
//!
//! Only views that detect a joint contribute to its terms (a view that does not see it would add
//! the same constant to every hypothesis). Heatmaps are read through an affine map from
//! undistorted normalised coordinates to heatmap cells, the camera's distortion linearised at
//! the person's box centre: the hot loop then needs one division per point and view.
//!
//! # Pitfalls
//! - Without the cheirality mask, `t → −t` mirrors every camera and ties the truth exactly.
//! - With heatmaps that sum to 1 instead of peaking at 1, the product is ~ε everywhere and the
//!   paper term is ~10⁻⁶ nats: the heatmaps here peak at 1.

use nalgebra::{Isometry3, Matrix3x4, Point3, Vector2};
use serde::{Deserialize, Serialize};

use rayon::prelude::*;

use super::ln::ln4_with;
use super::proposal::Hypothesis;
use crate::geometry::triangulate::{projection_matrix, triangulate_lanes, LaneObservations, LANES};
use crate::geometry::Camera;
use crate::scene::heatmap::{HeatmapOptions, Heatmaps};
use crate::scene::{Frame, JOINT_COUNT};
use smallvec::SmallVec;

/// Which likelihood scores a hypothesis (BRIEF §2 gives the measured reasons). The variants'
/// docs are the CLI's and the app's help.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
pub enum LikelihoodKind {
    /// The explicit volume in product-of-views form on a small cube at each triangulated joint
    Product,
    /// The same heatmaps read only at each triangulated joint's reprojection (no cube)
    HeatmapPoints,
    /// Robust, confidence-weighted reprojection error of the triangulated joints (no heatmaps)
    Points,
    /// The paper's consistency term as written: shown to fail (the truth is not its maximum)
    Paper,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LikelihoodOptions {
    pub kind: LikelihoodKind,
    pub epsilon: f64,
    /// Cube side in points (n of n³). With the small cube below, 3³ to 6³ measured alike on
    /// the bundled demo ("The likelihood's shape" in docs/measured.md); 4³ makes 30 % of 6³'s reads.
    pub cube_points: usize,
    /// Cube side as a fraction of the body height. BRIEF §2 suggests 0.2; on the bundled demo
    /// 0.05 measured far better than 0.2 (per-frame worst-camera median 7.1° against 10.6°),
    /// and with the narrower heatmaps of [`HeatmapOptions`] 0.02 better still (seeds 0–7,
    /// `eval --methods pt --window 1|20`: 13–24 failures of 100 per frame against 20–27 for
    /// 0.05 with 6³ and σ 1.5; over 20 frames every seed ≤ 4.85° against 5 of 8 ≤ 5°): a large
    /// cube averages the product over positions the joint cannot be and blurs the optimum.
    pub cube_fraction: f64,
    /// Cauchy scale of the point likelihood and the robust DLT, pixels.
    pub robust_scale_px: f64,
    pub heatmap: HeatmapOptions,
}

impl Default for LikelihoodOptions {
    fn default() -> Self {
        Self {
            kind: LikelihoodKind::Product,
            epsilon: 0.01,
            cube_points: 4,
            cube_fraction: 0.02,
            robust_scale_px: 10.0,
            heatmap: HeatmapOptions::default(),
        }
    }
}

impl LikelihoodOptions {
    /// The first option outside its range, as `(field, range, value)`; `None` when every one is
    /// in range. The ranges keep the likelihood finite and its working memory bounded (a cube
    /// of 64³ points, heatmaps of 1024² cells).
    pub fn out_of_range(&self) -> Option<(&'static str, &'static str, f64)> {
        // (value, whether in range)
        let positive = |v: f64| (v, v > 0.0 && v.is_finite());
        let count = |v: usize, lo: usize, hi: usize| (v as f64, (lo..=hi).contains(&v));
        let h = &self.heatmap;
        [
            (
                "epsilon",
                "in (0, 1)",
                (self.epsilon, self.epsilon > 0.0 && self.epsilon < 1.0),
            ),
            ("cube_points", "in 1..=64", count(self.cube_points, 1, 64)),
            ("cube_fraction", "> 0", positive(self.cube_fraction)),
            ("robust_scale_px", "> 0", positive(self.robust_scale_px)),
            ("heatmap.size", "in 2..=1024", count(h.size, 2, 1024)),
            ("heatmap.sigma_cells", "> 0", positive(h.sigma_cells)),
            (
                "heatmap.margin",
                "≥ 0",
                (h.margin, h.margin >= 0.0 && h.margin.is_finite()),
            ),
        ]
        .into_iter()
        .find(|(_, _, (_, valid))| !valid)
        .map(|(field, range, (value, _))| (field, range, value))
    }
}

/// A view's heatmaps with the affine map `cell = A · (x, y, 1)` from normalised coordinates.
/// Only each joint's [`MapWindow`] is kept: every read outside it is 0.
#[derive(Clone, Debug)]
pub struct ViewHeatmaps {
    pub cell_from_normalized: [f32; 6],
    /// The maps' size in cells.
    pub width: usize,
    pub height: usize,
    /// Per joint, the part of its map that a bilinear read can find non-zero.
    pub windows: Vec<MapWindow>,
}

/// The part of a joint's map where bilinear reads can be non-zero: the box of its non-zero
/// cells grown by one cell on every side (a read at cell `x` also touches `x + 1`), clipped to
/// the map. Every read outside it is exactly 0, as in the full map, so only the window is kept
/// and read: a rendered joint's is about 15–35 cells wide (1–5 KB instead of the map's 16 KB),
/// so a window of frames stays in cache. A map with no zeros (a network's, say) is its own
/// window.
#[derive(Clone, Debug, PartialEq)]
pub struct MapWindow {
    /// Column and row of the window's first cell in the map.
    pub origin: [usize; 2],
    pub width: usize,
    pub height: usize,
    /// Row-major, `width × height`; empty when the map is 0 everywhere.
    pub values: Vec<f32>,
}

impl MapWindow {
    /// The window of a row-major `width × height` map.
    pub fn of(map: &[f32], width: usize, height: usize) -> Self {
        let (mut lo, mut hi) = ([usize::MAX; 2], [0usize; 2]);
        // `!= 0.0`: a NaN or a negative value is kept in the window, read as the map reads it.
        for (i, _) in map.iter().enumerate().filter(|(_, &v)| v != 0.0) {
            let cell = [i % width, i / width];
            for a in 0..2 {
                lo[a] = lo[a].min(cell[a]);
                hi[a] = hi[a].max(cell[a]);
            }
        }
        if lo[0] == usize::MAX {
            return Self {
                origin: [0, 0],
                width: 0,
                height: 0,
                values: Vec::new(),
            };
        }
        let first = [lo[0].saturating_sub(1), lo[1].saturating_sub(1)];
        let last = [(hi[0] + 1).min(width - 1), (hi[1] + 1).min(height - 1)];
        let (w, h) = (last[0] - first[0] + 1, last[1] - first[1] + 1);
        let values = (first[1]..=last[1])
            .flat_map(|row| &map[row * width + first[0]..=row * width + last[0]])
            .copied()
            .collect();
        Self {
            origin: first,
            width: w,
            height: h,
            values,
        }
    }

    /// The bilinear value of the map at cell coordinates `(cx, cy)`; 0 off the grid (the map's
    /// last cells are `(max_x, max_y)`: a read starts left of and above them) and outside the
    /// window.
    #[inline(always)]
    pub fn value(&self, cx: f32, cy: f32, max_x: f32, max_y: f32) -> f32 {
        if !(cx >= 0.0 && cy >= 0.0 && cx < max_x && cy < max_y) {
            return 0.0;
        }
        // In range here: 32-bit conversions are exact, and cheaper than the unsigned 64-bit ones.
        let (x0, y0) = (cx as u32, cy as u32);
        let (fx, fy) = (cx - x0 as f32, cy - y0 as f32);
        self.bilinear(x0 as usize, y0 as usize, fx, fy)
    }

    /// The bilinear value in the map's square at cell `(x0, y0)` (a cell of the map with
    /// `x0 + 1`, `y0 + 1` also in it), fractions `(fx, fy)`: from the window's values, or 0
    /// where the square is outside the window (its four cells are 0 there).
    #[inline(always)]
    fn bilinear(&self, x0: usize, y0: usize, fx: f32, fy: f32) -> f32 {
        let [ox, oy] = self.origin;
        if x0 < ox || y0 < oy || x0 + 1 >= ox + self.width || y0 + 1 >= oy + self.height {
            return 0.0;
        }
        self.interpolate((y0 - oy) * self.width + (x0 - ox), fx, fy)
    }

    /// Bilinear interpolation in the square whose top-left cell is the window's value `k`.
    #[inline(always)]
    fn interpolate(&self, k: usize, fx: f32, fy: f32) -> f32 {
        let (v, w) = (&self.values, self.width);
        let top = v[k] + (v[k + 1] - v[k]) * fx;
        let bottom = v[k + w] + (v[k + w + 1] - v[k + w]) * fx;
        top + (bottom - top) * fy
    }
}

impl ViewHeatmaps {
    pub fn new(maps: Heatmaps, camera: &Camera) -> Self {
        // Linearise pixel_from_normalized at the grid centre.
        let mapping = maps.image_from_heatmap;
        let centre_cell = Vector2::new((maps.width - 1) as f64 / 2.0, (maps.height - 1) as f64 / 2.0);
        let centre_pixel = mapping.pixel_from_cell(centre_cell);
        let n0 = camera.normalized_from_pixel(centre_pixel).unwrap_or_else(|| {
            let k = camera.intrinsics;
            Vector2::new((centre_pixel.x - k.cx) / k.fx, (centre_pixel.y - k.cy) / k.fy)
        });
        let h = 1e-4;
        let p0 = camera.pixel_from_normalized(n0);
        let px = (camera.pixel_from_normalized(n0 + Vector2::new(h, 0.0)) - p0) / h;
        let py = (camera.pixel_from_normalized(n0 + Vector2::new(0.0, h)) - p0) / h;
        // cell = L⁻¹ (p0 + J (n − n0) − offset), L the mapping's linear part.
        let (ax, ay) = (mapping.solve(px), mapping.solve(py));
        let c0 = mapping.solve(p0 - px * n0.x - py * n0.y - mapping.offset);
        let a = [ax.x, ay.x, c0.x, ax.y, ay.y, c0.y];
        let windows = (0..maps.joints)
            .map(|j| MapWindow::of(maps.joint(j), maps.width, maps.height))
            .collect();
        Self {
            cell_from_normalized: a.map(|v| v as f32),
            width: maps.width,
            height: maps.height,
            windows,
        }
    }

    /// Heatmap-cell coordinates of normalised `(x, y)`.
    #[inline(always)]
    fn cell(&self, x: f32, y: f32) -> (f32, f32) {
        let a = &self.cell_from_normalized;
        (a[0] * x + a[1] * y + a[2], a[3] * x + a[4] * y + a[5])
    }

    /// Bilinear value of joint `j` at normalised coordinates `(x, y)`; 0 off the grid.
    #[inline(always)]
    pub fn value(&self, j: usize, x: f32, y: f32) -> f32 {
        let (cx, cy) = self.cell(x, y);
        let (max_x, max_y) = ((self.width - 1) as f32, (self.height - 1) as f32);
        self.windows[j].value(cx, cy, max_x, max_y)
    }
}

/// A view's joints: normalised point and confidence.
pub type ViewObservations = [Option<(Vector2<f64>, f64)>; JOINT_COUNT];

/// One frame's evidence, prepared once per window.
#[derive(Clone, Debug)]
pub struct FrameEvidence {
    /// `observations[k][j]`: normalised point and confidence.
    pub observations: Vec<ViewObservations>,
    pub heatmaps: Vec<Option<ViewHeatmaps>>,
}

#[derive(Clone, Debug)]
pub struct Evidence {
    pub frames: Vec<FrameEvidence>,
    pub cameras: usize,
    /// Cauchy scale in normalised units.
    pub robust_scale: f64,
}

impl Evidence {
    /// Prepares a window; heatmaps are rendered from the keypoints unless `heatmaps` is given
    /// (`heatmaps[f][k]`, from a user's network; borrowed, so a window's maps are copied once,
    /// into the evidence).
    pub fn new(
        frames: &[Frame],
        cameras: &[Camera],
        options: &LikelihoodOptions,
        heatmaps: Option<&[Vec<Option<Heatmaps>>]>,
    ) -> Self {
        let needs_maps = !matches!(options.kind, LikelihoodKind::Points);
        let mean_focal = cameras.iter().map(|c| c.intrinsics.mean_focal()).sum::<f64>() / cameras.len() as f64;
        // Frames in parallel, collected in order: rendering and windowing the maps of 100
        // frames on one thread was about 0.1 s of the demo's whole-clip run.
        let frames = frames
            .par_iter()
            .enumerate()
            .map(|(f, frame)| FrameEvidence {
                observations: frame
                    .views
                    .iter()
                    .map(|v| v.map(|o| o.map(|o| (o.normalized, o.confidence))))
                    .collect(),
                heatmaps: frame
                    .views
                    .iter()
                    .zip(cameras)
                    .enumerate()
                    .map(|(k, (view, camera))| {
                        if !needs_maps {
                            return None;
                        }
                        // A user's heatmaps where given, else rendered from the keypoints.
                        let maps = heatmaps
                            .as_ref()
                            .and_then(|h| h.get(f).and_then(|v| v.get(k)).cloned().flatten())
                            .or_else(|| Heatmaps::render(view, &options.heatmap));
                        maps.map(|m| ViewHeatmaps::new(m, camera))
                    })
                    .collect(),
            })
            .collect();
        Self {
            frames,
            cameras: cameras.len(),
            robust_scale: options.robust_scale_px / mean_focal,
        }
    }
}

/// Robust triangulation of every joint of a frame; `None` where fewer than two views see it.
/// The second value says whether the joint is in front of every camera that sees it.
pub fn triangulate_frame(
    frame: &FrameEvidence,
    poses: &[Isometry3<f64>],
    robust_scale: f64,
) -> [Option<(Point3<f64>, bool)>; JOINT_COUNT] {
    let projections: Projections = poses.iter().map(projection_matrix).collect();
    triangulate_frame_with(frame, &projections, robust_scale)
}

fn triangulate_frame_with(
    frame: &FrameEvidence,
    projections: &[Matrix3x4<f64>],
    robust_scale: f64,
) -> [Option<(Point3<f64>, bool)>; JOINT_COUNT] {
    let mut joints = [None; JOINT_COUNT];
    let mut observations = JointObservations::new();
    for first in (0..JOINT_COUNT).step_by(LANES) {
        let lanes = triangulate_joint_lanes(frame, projections, first, robust_scale, &mut observations);
        for (joint, lane) in joints[first..].iter_mut().zip(lanes) {
            *joint = lane;
        }
    }
    joints
}

/// A hypothesis's projection matrices, on the stack for rigs of up to 8 cameras: the point
/// likelihood needs them for every hypothesis, and these and the scratch below were a fifth of
/// a `pt-points` frame's allocations (DHAT).
type Projections = SmallVec<[Matrix3x4<f64>; 8]>;

/// Scratch of [`triangulate_joint_lanes`]: every view's observations of a lane of joints.
type JointObservations = SmallVec<[LaneObservations; 8]>;

/// Robust triangulation of joints `first .. first + LANES` (those that exist), side by side;
/// `observations` is scratch space. Each joint's result is its one-point triangulation's, bit
/// for bit.
fn triangulate_joint_lanes(
    frame: &FrameEvidence,
    projections: &[Matrix3x4<f64>],
    first: usize,
    robust_scale: f64,
    observations: &mut JointObservations,
) -> [Option<(Point3<f64>, bool)>; LANES] {
    observations.clear();
    observations.extend(
        frame
            .observations
            .iter()
            .map(|view| std::array::from_fn(|l| view.get(first + l).copied().flatten())),
    );
    triangulate_lanes(projections, observations, robust_scale, 3).map(|t| t.map(|t| (t.point, t.min_depth > 0.0)))
}

/// Fraction of triangulated joints that must be in front of their cameras.
const MIN_IN_FRONT: f64 = 0.8;

/// Whether a frame masks the hypothesis: fewer than [`MIN_IN_FRONT`] of its triangulated joints
/// in front of every camera. One rule for both likelihood paths (the point one counts as it
/// goes, to stop early; the heatmap ones triangulate the frame first).
pub(super) fn masked(in_front: usize, triangulated: usize) -> bool {
    triangulated > 0 && (in_front as f64) < MIN_IN_FRONT * triangulated as f64
}

struct ViewF32 {
    r: [[f32; 3]; 3],
    t: [f32; 3],
}

impl ViewF32 {
    fn new(pose: &Isometry3<f64>) -> Self {
        let m = pose.rotation.to_rotation_matrix();
        let m = m.matrix();
        let t = pose.translation.vector;
        Self {
            r: [
                [m[(0, 0)] as f32, m[(0, 1)] as f32, m[(0, 2)] as f32],
                [m[(1, 0)] as f32, m[(1, 1)] as f32, m[(1, 2)] as f32],
                [m[(2, 0)] as f32, m[(2, 1)] as f32, m[(2, 2)] as f32],
            ],
            t: [t.x as f32, t.y as f32, t.z as f32],
        }
    }

    #[inline(always)]
    fn apply(&self, p: [f32; 3]) -> [f32; 3] {
        let r = &self.r;
        [
            r[0][0] * p[0] + r[0][1] * p[1] + r[0][2] * p[2] + self.t[0],
            r[1][0] * p[0] + r[1][1] * p[1] + r[1][2] * p[2] + self.t[1],
            r[2][0] * p[0] + r[2][1] * p[1] + r[2][2] * p[2] + self.t[2],
        ]
    }

    #[inline(always)]
    fn rotate(&self, d: [f32; 3]) -> [f32; 3] {
        let r = &self.r;
        [
            r[0][0] * d[0] + r[0][1] * d[1] + r[0][2] * d[2],
            r[1][0] * d[0] + r[1][1] * d[1] + r[1][2] * d[2],
            r[2][0] * d[0] + r[2][1] * d[1] + r[2][2] * d[2],
        ]
    }
}

/// Body height under a hypothesis: the largest distance between two triangulated joints.
fn body_height(joints: &[Option<(Point3<f64>, bool)>; JOINT_COUNT]) -> f64 {
    crate::scene::largest_distance(joints.iter().flatten().filter(|(_, front)| *front).map(|(p, _)| p))
}

/// One view's walk over a joint's cube, in heatmap-cell coordinates: camera coordinates
/// composed with the affine map to cells, `(cx·w, cy·w, w)`, at the cube's corner and per step
/// along each of its axes. Every cube point then costs three additions, one division and a
/// bilinear read.
struct CubeView<'a> {
    base: [f32; 3],
    da: [f32; 3],
    db: [f32; 3],
    dc: [f32; 3],
    /// The map's last cells: a read starts left of and above them.
    max_x: f32,
    max_y: f32,
    /// The joint's [`MapWindow`].
    window: &'a MapWindow,
}

impl CubeView<'_> {
    /// Bilinear heatmap value at homogeneous cell coordinates `p`; 0 behind the camera or off
    /// the grid.
    #[inline(always)]
    fn value(&self, p: [f32; 3]) -> f32 {
        if p[2] <= 1e-6 {
            return 0.0;
        }
        let inv = 1.0 / p[2];
        self.window.value(p[0] * inv, p[1] * inv, self.max_x, self.max_y)
    }

    /// The point at cube indices `(a, b)` with `c = 0`.
    #[inline(always)]
    fn line_start(&self, a: usize, b: usize) -> [f32; 3] {
        let (af, bf) = (a as f32, b as f32);
        std::array::from_fn(|i| self.base[i] + af * self.da[i] + bf * self.db[i])
    }
}

/// The cube views of joint `j`: `n³` points spanning `side` around `centre`.
fn cube_views<'a, 'b>(
    views: impl Iterator<Item = (&'b ViewF32, &'a ViewHeatmaps)>,
    j: usize,
    centre: Point3<f64>,
    side: f64,
    n: usize,
) -> Vec<CubeView<'a>> {
    let half = side / 2.0;
    let step = if n > 1 { side / (n - 1) as f64 } else { 0.0 };
    let corner = [
        (centre.x - half) as f32,
        (centre.y - half) as f32,
        (centre.z - half) as f32,
    ];
    let s = step as f32;
    let to_cells = |m: &[f32; 6], p: [f32; 3]| {
        [
            m[0] * p[0] + m[1] * p[1] + m[2] * p[2],
            m[3] * p[0] + m[4] * p[1] + m[5] * p[2],
            p[2],
        ]
    };
    views
        .map(|(v, maps)| {
            let m = &maps.cell_from_normalized;
            let (w, h) = (maps.width, maps.height);
            CubeView {
                base: to_cells(m, v.apply(corner)),
                da: to_cells(m, v.rotate([s, 0.0, 0.0])),
                db: to_cells(m, v.rotate([0.0, s, 0.0])),
                dc: to_cells(m, v.rotate([0.0, 0.0, s])),
                max_x: (w - 1) as f32,
                max_y: (h - 1) as f32,
                window: &maps.windows[j],
            }
        })
        .collect()
}

/// Calls `visit` with the per-view heatmap values at each of the cube's `n³` points.
fn for_each_cube_point(cube: &[CubeView], n: usize, mut visit: impl FnMut(&[f32])) {
    let mut values = vec![0f32; cube.len()];
    for a in 0..n {
        for b in 0..n {
            let mut points: Vec<[f32; 3]> = cube.iter().map(|v| v.line_start(a, b)).collect();
            for _ in 0..n {
                for ((value, p), v) in values.iter_mut().zip(points.iter_mut()).zip(cube) {
                    *value = v.value(*p);
                    (0..3).for_each(|i| p[i] += v.dc[i]);
                }
                visit(&values);
            }
        }
    }
}

/// Which build of the cube walk and the lane DLT this CPU runs: "AVX2" or "portable" (the
/// results are the same bit for bit; the speed is not).
pub fn hot_loop_build() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        return "AVX2";
    }
    "portable"
}

/// `meanₓ∈cube Πₖ (ε + (1−ε) Hₖⱼ(proj(z, yₖ)))`: the hot loop of `product`. One view at a
/// time over the whole cube, in passes over flat arrays that the compiler vectorises
/// (positions; cells and fractions; the bilinear reads and the product, made for every point,
/// off the grid too, so that no pass branches), instead of one point at a time. On x86-64 CPUs
/// with AVX2 the same code is compiled a second time for eight lanes, with the reads done by
/// hand eight at a time ([`bilinear_reads_avx2`]). The arithmetic of each point is the scalar
/// walk's (positions stepped along c from each line's start, the same products in view order,
/// the same sum order), so results do not depend on how the loops are vectorised.
fn cube_product(cube: &[CubeView], n: usize, eps: f32, scratch: &mut CubeScratch) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked on the line above).
        return unsafe { cube_product_avx2(cube, n, eps, scratch) };
    }
    cube_product_sized::<false>(cube, n, eps, scratch)
}

/// [`cube_product_sized`] compiled for AVX2: eight lanes instead of four, and the reads by
/// [`bilinear_reads_avx2`] (AVX-512 gathers measured slower).
/// No fused multiply-adds (Rust never contracts `a * b + c`), so every value is bit-identical
/// to the portable build's.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn cube_product_avx2(cube: &[CubeView], n: usize, eps: f32, scratch: &mut CubeScratch) -> f64 {
    cube_product_sized::<true>(cube, n, eps, scratch)
}

/// `AVX2`: compiled inside [`cube_product_avx2`], so the hand-written reads may run.
#[inline(always)]
fn cube_product_sized<const AVX2: bool>(cube: &[CubeView], n: usize, eps: f32, scratch: &mut CubeScratch) -> f64 {
    // Cubes of up to 8³ get working arrays of their exact size (the loops know their length).
    match n {
        1 => cube_product_fixed::<1, AVX2>(cube, n, eps, scratch),
        2 => cube_product_fixed::<8, AVX2>(cube, n, eps, scratch),
        3 => cube_product_fixed::<27, AVX2>(cube, n, eps, scratch),
        4 => cube_product_fixed::<64, AVX2>(cube, n, eps, scratch),
        5 => cube_product_fixed::<125, AVX2>(cube, n, eps, scratch),
        6 => cube_product_fixed::<216, AVX2>(cube, n, eps, scratch),
        7 => cube_product_fixed::<343, AVX2>(cube, n, eps, scratch),
        8 => cube_product_fixed::<512, AVX2>(cube, n, eps, scratch),
        _ => {
            let (floats, cells) = scratch.slices(n * n * n);
            cube_product_with::<AVX2>(cube, n, eps, &mut CubeSlices::new(floats, cells))
        }
    }
}

#[inline(always)]
fn cube_product_fixed<const P: usize, const AVX2: bool>(
    cube: &[CubeView],
    n: usize,
    eps: f32,
    scratch: &mut CubeScratch,
) -> f64 {
    let (floats, cells) = scratch.arrays::<P>();
    cube_product_with::<AVX2>(cube, n, eps, &mut CubeSlices::of_arrays(floats, cells))
}

/// Working memory of the cube walk, made once for many cubes: zeroing a cube's arrays cost
/// about 8 % of its walk's instructions. What it holds between cubes does not matter: the walk
/// writes every value before it reads it.
#[derive(Default)]
struct CubeScratch {
    floats: Vec<f32>,
    cells: Vec<u32>,
}

impl CubeScratch {
    /// Seven float arrays and the cells, of `points` each.
    fn slices(&mut self, points: usize) -> (&mut [f32], &mut [u32]) {
        if self.cells.len() < points {
            self.floats.resize(7 * points, 0.0);
            self.cells.resize(points, 0);
        }
        (&mut self.floats[..7 * points], &mut self.cells[..points])
    }

    /// [`Self::slices`] as arrays of `P`.
    #[inline(always)]
    fn arrays<const P: usize>(&mut self) -> ([&mut [f32; P]; 7], &mut [u32; P]) {
        let (mut floats, cells) = self.slices(P);
        let arrays = std::array::from_fn(|_| {
            let (array, rest) = std::mem::take(&mut floats)
                .split_first_chunk_mut::<P>()
                .expect("slices holds seven arrays of P");
            floats = rest;
            array
        });
        let (cells, _) = cells.split_first_chunk_mut::<P>().expect("slices holds P cells");
        (arrays, cells)
    }
}

/// [`cube_products_with`] on the CPU's best build (as [`cube_product`] chooses).
fn cube_products(cube: &[CubeView], n: usize, eps: f32, s: &mut CubeSlices) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked on the line above).
        unsafe { cube_products_avx2(cube, n, eps, s) };
        return;
    }
    cube_products_with::<false>(cube, n, eps, s)
}

/// [`cube_products_with`] compiled for AVX2, as [`cube_product_avx2`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn cube_products_avx2(cube: &[CubeView], n: usize, eps: f32, s: &mut CubeSlices) {
    cube_products_with::<true>(cube, n, eps, s)
}

/// The product form of one joint's cube, one hypothesis at a time: the readout's volumes
/// (`volume::average_volume`), computed by the likelihood's own cube walk, so that the
/// volumes a trace shows are those values. Its working arrays are made once and reused.
pub(super) struct CubeReadout {
    n: usize,
    scratch: CubeScratch,
}

impl CubeReadout {
    /// For cubes of `n³` points.
    pub(super) fn new(n: usize) -> Self {
        Self {
            n,
            scratch: CubeScratch::default(),
        }
    }

    /// `Πₖ (ε + (1−ε) Hₖⱼ(proj(z, yₖ)))` over `views` (each a pose `camera_from_cam0` and its
    /// maps) at the points `z = centre − side/2 + (a, b, c) · side/(n − 1)` of joint `j`'s cube,
    /// point `(a, b, c)` at index `c·n² + a·n + b`.
    pub(super) fn products(
        &mut self,
        views: &[(&Isometry3<f64>, &ViewHeatmaps)],
        j: usize,
        centre: Point3<f64>,
        side: f64,
        eps: f32,
    ) -> &[f32] {
        let poses: Vec<ViewF32> = views.iter().map(|(pose, _)| ViewF32::new(pose)).collect();
        let cube = cube_views(
            poses.iter().zip(views.iter().map(|(_, maps)| *maps)),
            j,
            centre,
            side,
            self.n,
        );
        let (floats, cells) = self.scratch.slices(self.n * self.n * self.n);
        let mut s = CubeSlices::new(floats, cells);
        cube_products(&cube, self.n, eps, &mut s);
        s.product
    }
}

/// Per-point working arrays of [`cube_product`], point `c·n² + a·n + b`.
struct CubeSlices<'s> {
    /// Homogeneous cell coordinates of the points; then, with `w`, the four cells each reads
    /// (the portable reads).
    x: &'s mut [f32],
    y: &'s mut [f32],
    z: &'s mut [f32],
    w: &'s mut [f32],
    fx: &'s mut [f32],
    fy: &'s mut [f32],
    /// Index in the window of the read's top-left cell; `u32::MAX` off the grid, behind the
    /// camera or outside the window.
    cell: &'s mut [u32],
    product: &'s mut [f32],
}

impl<'s> CubeSlices<'s> {
    /// [`Self::new`] from arrays of a size the compiler knows.
    #[inline(always)]
    fn of_arrays<const P: usize>(floats: [&'s mut [f32; P]; 7], cell: &'s mut [u32; P]) -> Self {
        let [x, y, z, w, fx, fy, product] = floats;
        product.fill(1.0);
        Self {
            x,
            y,
            z,
            w,
            fx,
            fy,
            cell,
            product,
        }
    }

    /// Seven float arrays cut from `floats` (seven times the length of `cells`), products at 1.
    // Inlined so that the hot loop knows every array's length (a call here costs its
    // vectorisation).
    #[inline(always)]
    fn new(floats: &'s mut [f32], cell: &'s mut [u32]) -> Self {
        let points = cell.len();
        let (x, rest) = floats.split_at_mut(points);
        let (y, rest) = rest.split_at_mut(points);
        let (z, rest) = rest.split_at_mut(points);
        let (w, rest) = rest.split_at_mut(points);
        let (fx, rest) = rest.split_at_mut(points);
        let (fy, product) = rest.split_at_mut(points);
        product.fill(1.0);
        Self {
            x,
            y,
            z,
            w,
            fx,
            fy,
            cell,
            product,
        }
    }
}

#[inline(always)]
fn cube_product_with<const AVX2: bool>(cube: &[CubeView], n: usize, eps: f32, s: &mut CubeSlices) -> f64 {
    cube_products_with::<AVX2>(cube, n, eps, s);
    // The walk's order: lines (a, b), each summed along c.
    let lines = n * n;
    let mut sum = 0f64;
    for line in 0..lines {
        sum += (0..n).map(|c| s.product[c * lines + line] as f64).sum::<f64>();
    }
    sum / (n * n * n) as f64
}

/// `s.product[c·n² + a·n + b] *= Πₖ (ε + (1−ε) Hₖⱼ)` at every point of the cube: the body of
/// [`cube_product`], which the readout's volumes share ([`CubeReadout`]).
#[inline(always)]
fn cube_products_with<const AVX2: bool>(cube: &[CubeView], n: usize, eps: f32, s: &mut CubeSlices) {
    let one_minus = 1.0 - eps;
    let lines = n * n;
    for v in cube {
        // Positions: each line's start at c = 0, then one step of dc per c (the walk's sums).
        for a in 0..n {
            for b in 0..n {
                let p = v.line_start(a, b);
                let i = a * n + b;
                (s.x[i], s.y[i], s.z[i]) = (p[0], p[1], p[2]);
            }
        }
        // Plane c from plane c − 1, as disjoint slices, so that it vectorises whatever the
        // arrays' length (indexed as one array, it did only where the compiler knew the length,
        // `cube_product_fixed`: on 10³ that loop was a third of the walk's instructions).
        let points = s.z.len();
        for (coordinate, step) in [(&mut *s.x, v.dc[0]), (&mut *s.y, v.dc[1]), (&mut *s.z, v.dc[2])] {
            for c in 1..n {
                let (done, rest) = coordinate[..points].split_at_mut(c * lines);
                let previous = &done[(c - 1) * lines..];
                for (next, last) in rest[..lines].iter_mut().zip(previous) {
                    *next = *last + step;
                }
            }
        }
        // Cells and bilinear weights; behind the camera, off the grid or outside the joint's
        // window reads as 0 (as the whole map does there). The window's bounds, in the map's
        // cells: its first cell, and the last cell a read may start at (a read spans two).
        let window = v.window;
        let [ox, oy] = window.origin.map(|o| o as i32);
        let (lo_x, lo_y) = (ox as f32, oy as f32);
        let (hi_x, hi_y) = (
            (ox + window.width as i32 - 1) as f32,
            (oy + window.height as i32 - 1) as f32,
        );
        let width = window.width as i32;
        for i in 0..s.z.len() {
            let z = s.z[i];
            let inv = 1.0 / z;
            let (cx, cy) = (s.x[i] * inv, s.y[i] * inv);
            // The window lies in the map, so inside it is inside the map too.
            let inside = (z > 1e-6) & (cx >= lo_x) & (cy >= lo_y) & (cx < hi_x) & (cy < hi_y);
            // Outside, convert 0 instead (that point's read is discarded): no branch, and every
            // conversion in range.
            let (cx, cy) = if inside { (cx, cy) } else { (0.0, 0.0) };
            // SAFETY: 0 ≤ cx < hi_x and 0 ≤ cy < hi_y, both far below i32::MAX; unlike `as`,
            // the unchecked conversion needs no saturation and vectorises.
            let (x0, y0) = unsafe { (cx.to_int_unchecked::<i32>(), cy.to_int_unchecked::<i32>()) };
            s.fx[i] = cx - x0 as f32;
            s.fy[i] = cy - y0 as f32;
            s.cell[i] = if inside {
                ((y0 - oy) * width + (x0 - ox)) as u32
            } else {
                u32::MAX
            };
        }
        // Inside, the four reads end at most at the window's last cell: the clamp below never
        // moves a read, and keeps the discarded ones in range.
        let width = window.width;
        let Some(last) = window.values.len().checked_sub(width + 2) else {
            // Fewer than two rows (or an empty window): no read can be non-zero.
            s.product.iter_mut().for_each(|p| *p *= eps);
            continue;
        };
        let map = &window.values[..last + width + 2];
        let mut first = 0;
        #[cfg(target_arch = "x86_64")]
        if AVX2 {
            // SAFETY: `AVX2` is set only inside `cube_product_avx2`, which runs only where
            // the CPU has AVX2; `last + width + 1` is an index of `map`.
            first = unsafe { bilinear_reads_avx2(map, width, last, s, eps) };
        }
        // The portable reads (and the last few points of the AVX2 ones), into the arrays the
        // positions no longer need; off the grid (or behind the camera) they are made at
        // `last`, in range, and discarded below: no branch.
        for i in first..s.z.len() {
            let k = (s.cell[i] as usize).min(last);
            (s.x[i], s.y[i], s.z[i], s.w[i]) = (map[k], map[k + 1], map[k + width], map[k + width + 1]);
        }
        for i in first..s.z.len() {
            let (t0, t1, b0, b1) = (s.x[i], s.y[i], s.z[i], s.w[i]);
            let top = t0 + (t1 - t0) * s.fx[i];
            let bottom = b0 + (b1 - b0) * s.fx[i];
            let value = if s.cell[i] == u32::MAX {
                0.0
            } else {
                top + (bottom - top) * s.fy[i]
            };
            s.product[i] *= eps + one_minus * value;
        }
    }
}

/// The bilinear reads and the product update of [`cube_product_with`] for its points in
/// groups of eight: each read's top and bottom pairs loaded as one register (two 8-byte loads
/// instead of the portable path's four scalar loads and their stores; the compiler does not
/// vectorise data-dependent reads, and AVX-512 gathers measured slower), transposed into the
/// four corners' lanes. The same operations in the same order as the scalar loop, so every
/// product is bit-identical to it. Returns the first point it left (fewer than eight remain).
///
/// # Safety
/// The CPU must have AVX2; `last + width + 1` must be an index of `map`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn bilinear_reads_avx2(map: &[f32], width: usize, last: usize, s: &mut CubeSlices, eps: f32) -> usize {
    use std::arch::x86_64::*;
    let groups = s.cell.len() / 8;
    let (eps_v, one_minus_v) = (_mm256_set1_ps(eps), _mm256_set1_ps(1.0 - eps));
    let off_grid = _mm256_set1_epi32(-1);
    // Indices are 32-bit, as the cell pass computes them.
    let last_v = _mm256_set1_epi32(last as i32);
    let (above, below) = (map.as_ptr(), map[width..].as_ptr());
    for g in 0..groups {
        let i = g * 8;
        // SAFETY: `i + 8 ≤ len` for every array of `s` (they share the length of `cell`).
        let cell = unsafe { _mm256_loadu_si256(s.cell.as_ptr().add(i).cast()) };
        // Clamped to `last` as the scalar loop's reads, eight at a time.
        let mut reads = [0u32; 8];
        // SAFETY: `reads` holds eight u32.
        unsafe { _mm256_storeu_si256(reads.as_mut_ptr().cast(), _mm256_min_epu32(cell, last_v)) };
        // [v(k), v(k + 1), v(k + width), v(k + width + 1)] of read l.
        // SAFETY: k ≤ last, so k + width + 1 is an index of `map` (the caller's promise); each
        // load is of two contiguous f32, unaligned.
        let square = |l: usize| unsafe {
            let k = reads[l] as usize;
            let (upper, lower) = (
                above.add(k).cast::<i64>().read_unaligned(),
                below.add(k).cast::<i64>().read_unaligned(),
            );
            _mm_castsi128_ps(_mm_set_epi64x(lower, upper))
        };
        // Points l and l + 4 share a register: [square l | square l + 4].
        let p04 = _mm256_set_m128(square(4), square(0));
        let p15 = _mm256_set_m128(square(5), square(1));
        let p26 = _mm256_set_m128(square(6), square(2));
        let p37 = _mm256_set_m128(square(7), square(3));
        let top01 = _mm256_unpacklo_ps(p04, p15);
        let top23 = _mm256_unpacklo_ps(p26, p37);
        let bottom01 = _mm256_unpackhi_ps(p04, p15);
        let bottom23 = _mm256_unpackhi_ps(p26, p37);
        let t0 = _mm256_shuffle_ps::<0x44>(top01, top23);
        let t1 = _mm256_shuffle_ps::<0xEE>(top01, top23);
        let b0 = _mm256_shuffle_ps::<0x44>(bottom01, bottom23);
        let b1 = _mm256_shuffle_ps::<0xEE>(bottom01, bottom23);
        // SAFETY: `i + 8 ≤ len` for every array of `s` (they share the length of `cell`).
        let (fx, fy, product) = unsafe {
            (
                _mm256_loadu_ps(s.fx.as_ptr().add(i)),
                _mm256_loadu_ps(s.fy.as_ptr().add(i)),
                _mm256_loadu_ps(s.product.as_ptr().add(i)),
            )
        };
        let top = _mm256_add_ps(t0, _mm256_mul_ps(_mm256_sub_ps(t1, t0), fx));
        let bottom = _mm256_add_ps(b0, _mm256_mul_ps(_mm256_sub_ps(b1, b0), fx));
        let value = _mm256_add_ps(top, _mm256_mul_ps(_mm256_sub_ps(bottom, top), fy));
        // Off the grid: +0, as the scalar loop's `0.0`.
        let discarded = _mm256_castsi256_ps(_mm256_cmpeq_epi32(cell, off_grid));
        let value = _mm256_andnot_ps(discarded, value);
        let factor = _mm256_add_ps(eps_v, _mm256_mul_ps(one_minus_v, value));
        // SAFETY: as the loads above.
        unsafe { _mm256_storeu_ps(s.product.as_mut_ptr().add(i), _mm256_mul_ps(product, factor)) };
    }
    groups * 8
}

/// Log-likelihood of a hypothesis (`poses[0]` is camera 0 = identity); `−∞` if masked.
pub fn log_likelihood(evidence: &Evidence, poses: &[Isometry3<f64>], options: &LikelihoodOptions) -> f64 {
    log_likelihood_above(evidence, poses, options, f64::NEG_INFINITY)
}

/// [`log_likelihood`], or `−∞` as soon as it is known to be below `floor`. Only the point
/// likelihood stops early: its terms are all ≤ 0, so its running sum only falls, and a search
/// that keeps the best few hypotheses can drop the rest after a few joints. (Heatmap terms
/// are ≤ 0 only for maps that peak at 1, which a user's maps need not do.) The value returned
/// when not stopped is bit-identical to [`log_likelihood`]'s.
pub fn log_likelihood_above(
    evidence: &Evidence,
    poses: &[Isometry3<f64>],
    options: &LikelihoodOptions,
    floor: f64,
) -> f64 {
    match options.kind {
        LikelihoodKind::Points => point_log_likelihood(evidence, poses, floor),
        _ => heatmap_log_likelihood(evidence, poses, options),
    }
}

/// The floor of a joint behind a camera, per view that sees it (the error of a point at 100×
/// the Cauchy scale).
pub(super) fn behind_camera_point_term() -> f64 {
    -(1.0 + 1e4f64).ln()
}

/// `−Σⱼ Σₖ cₖⱼ log(1 + ‖proj(Xⱼ, yₖ) − xₖⱼ‖² / s²)`, joint by joint, stopping below `floor`.
fn point_log_likelihood(evidence: &Evidence, poses: &[Isometry3<f64>], floor: f64) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked on the line above).
        return unsafe { point_log_likelihood_avx2(evidence, poses, floor) };
    }
    point_log_likelihood_with::<false>(evidence, poses, floor)
}

/// [`point_log_likelihood`] compiled for AVX2, so that its logarithms inline there. No fused
/// multiply-adds: the portable build's bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn point_log_likelihood_avx2(evidence: &Evidence, poses: &[Isometry3<f64>], floor: f64) -> f64 {
    point_log_likelihood_with::<true>(evidence, poses, floor)
}

/// [`point_log_likelihood`], its logarithms in AVX2 registers if `AVX2` (only on a CPU that has
/// it).
#[inline(always)]
fn point_log_likelihood_with<const AVX2: bool>(evidence: &Evidence, poses: &[Isometry3<f64>], floor: f64) -> f64 {
    let projections: Projections = poses.iter().map(projection_matrix).collect();
    let s2 = evidence.robust_scale * evidence.robust_scale;
    let mut observations = JointObservations::new();
    let mut lanes = [None; LANES];
    let mut total = 0.0;
    for frame in &evidence.frames {
        let (mut triangulated, mut in_front) = (0usize, 0usize);
        for j in 0..JOINT_COUNT {
            // Joints are triangulated LANES at a time, and scored (and stopped) one by one.
            if j % LANES == 0 {
                lanes = triangulate_joint_lanes(frame, &projections, j, evidence.robust_scale, &mut observations);
            }
            let Some((point, front)) = lanes[j % LANES] else {
                continue;
            };
            triangulated += 1;
            let observing = (0..evidence.cameras).filter_map(|k| frame.observations[k][j].map(|o| (k, o)));
            if !front {
                total += observing.count() as f64 * behind_camera_point_term();
            } else {
                in_front += 1;
                // The views' logarithms four at a time, their terms added in view order.
                let (mut weights, mut arguments, mut pending) = ([0.0; 4], [1.0; 4], 0);
                let mut add_pending = |weights: &[f64; 4], arguments: &mut [f64; 4], pending: usize| {
                    // SAFETY: `AVX2` is true only under `point_log_likelihood_avx2`, on CPUs with AVX2.
                    let logs = unsafe { ln4_with::<AVX2>(*arguments) };
                    for (c, log) in weights.iter().zip(logs).take(pending) {
                        total -= c * log;
                    }
                    *arguments = [1.0; 4];
                };
                for (k, (n, c)) in observing {
                    let p = poses[k] * point;
                    let e2 = if p.z > 0.0 {
                        (Vector2::new(p.x / p.z, p.y / p.z) - n).norm_squared()
                    } else {
                        1e4 * s2
                    };
                    (weights[pending], arguments[pending]) = (c, 1.0 + e2 / s2);
                    pending += 1;
                    if pending == 4 {
                        add_pending(&weights, &mut arguments, pending);
                        pending = 0;
                    }
                }
                if pending > 0 {
                    add_pending(&weights, &mut arguments, pending);
                }
            }
            if total < floor {
                return f64::NEG_INFINITY;
            }
        }
        if masked(in_front, triangulated) {
            return f64::NEG_INFINITY;
        }
    }
    total
}

/// The heatmap likelihoods: every joint of a frame triangulated first (the cube's side follows
/// the body height), then the terms.
fn heatmap_log_likelihood(evidence: &Evidence, poses: &[Isometry3<f64>], options: &LikelihoodOptions) -> f64 {
    heatmap_log_likelihoods(evidence, &[poses], options)[0]
}

/// [`heatmap_log_likelihood`] of several hypotheses, frame by frame: each frame's heatmaps are
/// read by all of them while they are in cache (over a clip of 100 frames the maps do not fit
/// in it, and a hypothesis at a time waited on memory). Each hypothesis adds its terms to its
/// total in the same order as alone, so every value is bit-identical to its own evaluation.
fn heatmap_log_likelihoods(
    evidence: &Evidence,
    hypotheses: &[&[Isometry3<f64>]],
    options: &LikelihoodOptions,
) -> Vec<f64> {
    let views: Vec<(Vec<ViewF32>, Vec<Matrix3x4<f64>>)> = hypotheses
        .iter()
        .map(|poses| {
            (
                poses.iter().map(ViewF32::new).collect(),
                poses.iter().map(projection_matrix).collect(),
            )
        })
        .collect();
    let mut totals = vec![0.0; hypotheses.len()];
    let mut alive = vec![true; hypotheses.len()];
    let mut scratch = CubeScratch::default();
    for frame in &evidence.frames {
        for (h, poses) in hypotheses.iter().enumerate() {
            if alive[h] {
                let (views_f32, projections) = &views[h];
                alive[h] = heatmap_frame_terms(
                    evidence,
                    frame,
                    poses,
                    (views_f32, projections),
                    options,
                    &mut scratch,
                    &mut totals[h],
                );
            }
        }
    }
    totals
        .into_iter()
        .zip(alive)
        .map(|(total, alive)| if alive { total } else { f64::NEG_INFINITY })
        .collect()
}

/// Adds one frame's heatmap terms to `total`; `false` if the frame masks the hypothesis.
fn heatmap_frame_terms(
    evidence: &Evidence,
    frame: &FrameEvidence,
    poses: &[Isometry3<f64>],
    (views_f32, projections): (&[ViewF32], &[Matrix3x4<f64>]),
    options: &LikelihoodOptions,
    scratch: &mut CubeScratch,
    total: &mut f64,
) -> bool {
    let eps = options.epsilon as f32;
    let log_eps = options.epsilon.ln();
    let joints = triangulate_frame_with(frame, projections, evidence.robust_scale);
    let triangulated = joints.iter().flatten().count();
    let in_front = joints.iter().flatten().filter(|(_, f)| *f).count();
    if triangulated == 0 {
        return true;
    }
    if masked(in_front, triangulated) {
        return false;
    }
    let height = match options.kind {
        LikelihoodKind::Product | LikelihoodKind::Paper => body_height(&joints),
        _ => 0.0,
    };
    for (j, joint) in joints.iter().enumerate() {
        let Some((point, front)) = joint else { continue };
        let observing = (0..evidence.cameras).filter(|&k| frame.observations[k][j].is_some());
        if !front {
            // A joint behind a camera: the floor in every view that sees it.
            if options.kind != LikelihoodKind::Paper {
                *total += observing.count() as f64 * log_eps;
            }
            continue;
        }
        if options.kind == LikelihoodKind::HeatmapPoints {
            for k in observing {
                let Some(maps) = &frame.heatmaps[k] else { continue };
                let p = poses[k] * point;
                let v = if p.z > 0.0 {
                    maps.value(j, (p.x / p.z) as f32, (p.y / p.z) as f32)
                } else {
                    0.0
                };
                *total += (eps + (1.0 - eps) * v).ln() as f64;
            }
        } else {
            let side = options.cube_fraction * height.max(1e-6);
            let n = options.cube_points.max(1);
            let cube = cube_views(
                observing.filter_map(|k| frame.heatmaps[k].as_ref().map(|m| (&views_f32[k], m))),
                j,
                *point,
                side,
                n,
            );
            if cube.is_empty() {
                continue;
            }
            if options.kind == LikelihoodKind::Product {
                *total += cube_product(&cube, n, eps, scratch).max(1e-300).ln();
            } else {
                let mut f = vec![0f64; cube.len()];
                for_each_cube_point(&cube, n, |values| {
                    let x3d = values.iter().sum::<f32>() / values.len() as f32;
                    for (fk, &v) in f.iter_mut().zip(values) {
                        *fk += ((x3d * v).powi(2) * (v - x3d)) as f64;
                    }
                });
                *total -= f.iter().map(|v| v.abs()).sum::<f64>();
            }
        }
    }
    true
}

/// Hypotheses scored together by [`log_likelihoods`]: enough to reuse a frame's maps, few
/// enough to spread over the threads. Fixed, so the result does not depend on the thread count.
pub const LIKELIHOOD_BATCH: usize = 16;

/// [`log_likelihood`] of every hypothesis, in parallel, in order; each value bit-identical to
/// its own evaluation.
pub fn log_likelihoods(evidence: &Evidence, hypotheses: &[Hypothesis], options: &LikelihoodOptions) -> Vec<f64> {
    let scored: Vec<Vec<f64>> = hypotheses
        .par_chunks(LIKELIHOOD_BATCH)
        .map(|chunk| log_likelihoods_together(evidence, chunk, options))
        .collect();
    scored.concat()
}

/// [`log_likelihoods`] of at most [`LIKELIHOOD_BATCH`] hypotheses, on this thread. Each value
/// is that of [`log_likelihoods`], whose chunks are these (from the first hypothesis on).
pub fn log_likelihoods_together(evidence: &Evidence, chunk: &[Hypothesis], options: &LikelihoodOptions) -> Vec<f64> {
    match options.kind {
        LikelihoodKind::Points => chunk.iter().map(|y| log_likelihood(evidence, y, options)).collect(),
        _ => {
            let poses: Vec<&[Isometry3<f64>]> = chunk.iter().map(|y| y.as_slice()).collect();
            heatmap_log_likelihoods(evidence, &poses, options)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Bilinear value of a whole row-major map at homogeneous cell coordinates `p` (what the
    /// windows must reproduce); 0 behind the camera or off the grid.
    fn full_map_value(map: &[f32], width: usize, view: &CubeView, p: [f32; 3]) -> f32 {
        if p[2] <= 1e-6 {
            return 0.0;
        }
        let inv = 1.0 / p[2];
        let (cx, cy) = (p[0] * inv, p[1] * inv);
        if !(cx >= 0.0 && cy >= 0.0 && cx < view.max_x && cy < view.max_y) {
            return 0.0;
        }
        let (x0, y0) = (cx as u32, cy as u32);
        let (fx, fy) = (cx - x0 as f32, cy - y0 as f32);
        let i = y0 as usize * width + x0 as usize;
        let (t0, t1, b0, b1) = (map[i], map[i + 1], map[i + width], map[i + width + 1]);
        let top = t0 + (t1 - t0) * fx;
        let bottom = b0 + (b1 - b0) * fx;
        top + (bottom - top) * fy
    }

    /// The product by the plain point-by-point walk over the whole maps: each point's views
    /// multiplied in view order, lines `(a, b)` summed along `c`. Also checks that the walk
    /// through the windows reads the same value at every point.
    fn reference_product(cube: &[CubeView], maps: &[&[f32]], width: usize, n: usize, eps: f32) -> f64 {
        let mut products = Vec::new();
        for a in 0..n {
            for b in 0..n {
                let mut points: Vec<[f32; 3]> = cube.iter().map(|v| v.line_start(a, b)).collect();
                for _ in 0..n {
                    let mut product = 1f32;
                    for ((p, v), map) in points.iter_mut().zip(cube).zip(maps) {
                        let value = full_map_value(map, width, v, *p);
                        assert_eq!(value.to_bits(), v.value(*p).to_bits(), "the window reads {value}");
                        product *= eps + (1.0 - eps) * value;
                        (0..3).for_each(|i| p[i] += v.dc[i]);
                    }
                    products.push(product);
                }
            }
        }
        let sum: f64 = products
            .chunks(n)
            .map(|line| line.iter().map(|&v| v as f64).sum::<f64>())
            .sum();
        sum / (n * n * n) as f64
    }

    #[test]
    fn the_vectorised_cube_walk_equals_the_point_by_point_walk() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (width, height) = (16, 12);
        let maps: Vec<Vec<f32>> = (0..3)
            .map(|_| (0..width * height).map(|_| rng.random::<f32>()).collect())
            .collect();
        // Three views (corner, steps along a, b and c, in homogeneous cells): one inside the
        // grid, one running off its right edge, one whose cube crosses the camera plane and
        // whose points behind it would project back onto the grid.
        let steps = [
            (
                [40.0, 30.0, 5.0],
                [0.9, 0.1, 0.0],
                [0.05, 0.8, 0.01],
                [0.3, -0.2, 0.003],
            ),
            ([60.0, 50.0, 5.0], [2.5, 0.0, 0.02], [0.0, 1.1, 0.0], [0.31, 0.7, -0.01]),
            (
                [-0.01, -0.008, 0.004],
                [0.0005, 0.0, 0.0],
                [0.0, 0.0005, 0.0],
                [-0.001, -0.001, -0.002],
            ),
        ];
        // The same views over sparse maps: a blob whose window the cube's reads cross (and,
        // for the third view, no non-zero cell at all).
        let sparse: Vec<Vec<f32>> = (0..3)
            .map(|v| {
                (0..width * height)
                    .map(|i| {
                        let (x, y) = ((i % width) as f32, (i / width) as f32);
                        // Non-zero at cells (9, 6) and (9, 7) only: the first view's cube
                        // starts at cell (8, 6) and reaches past the window at n = 9.
                        let d2 = (x - 9.0).powi(2) + (y - 6.5).powi(2);
                        if v < 2 && d2 < 0.64 {
                            1.0 - d2 + 0.1 * rng.random::<f32>()
                        } else {
                            0.0
                        }
                    })
                    .collect()
            })
            .collect();
        let full_windows: Vec<MapWindow> = maps.iter().map(|m| MapWindow::of(m, width, height)).collect();
        let sparse_windows: Vec<MapWindow> = sparse.iter().map(|m| MapWindow::of(m, width, height)).collect();
        assert!(full_windows.iter().all(|w| w.values.len() == width * height));
        assert_eq!(sparse_windows[0].origin, [8, 5]);
        assert_eq!((sparse_windows[0].width, sparse_windows[0].height), (3, 4));
        assert!(sparse_windows[2].values.is_empty());
        let cases = [(&maps, &full_windows, "dense"), (&sparse, &sparse_windows, "sparse")];
        let mut scratch = CubeScratch::default();
        for (n, (maps, windows, kind)) in [3, 5, 6, 7, 9].into_iter().flat_map(|n| cases.map(|c| (n, c))) {
            let cube: Vec<CubeView> = steps
                .iter()
                .zip(maps.iter())
                .zip(windows.iter())
                .map(|((&(base, da, db, dc), _), window)| CubeView {
                    base,
                    da,
                    db,
                    dc,
                    max_x: (width - 1) as f32,
                    max_y: (height - 1) as f32,
                    window,
                })
                .collect();
            let mut zeros = 0;
            for_each_cube_point(&cube, n, |values| zeros += values.iter().filter(|&&v| v == 0.0).count());
            assert!(
                zeros > 0,
                "some reads fall off the grid or behind the camera at n = {n}"
            );
            if kind == "sparse" {
                // Some reads inside the window find the blob, some the zeros of its border.
                let (mut blob, mut border) = (0, 0);
                for_each_cube_point(
                    &cube[..1],
                    n,
                    |values| {
                        if values[0] > 0.0 {
                            blob += 1
                        } else {
                            border += 1
                        }
                    },
                );
                assert!(
                    blob > 0 && border > 0,
                    "n = {n}: {blob} reads on the blob, {border} off it"
                );
            }
            let full: Vec<&[f32]> = maps.iter().map(|m| m.as_slice()).collect();
            let plain = reference_product(&cube, &full, width, n, 0.01);
            // One scratch for every case, so each cube starts on what the last one left.
            let portable = cube_product_sized::<false>(&cube, n, 0.01, &mut scratch);
            assert_eq!(
                portable.to_bits(),
                plain.to_bits(),
                "{kind} maps, n = {n}: {portable} against {plain}"
            );
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU has AVX2 (checked on the line above).
                let avx2 = unsafe { cube_product_avx2(&cube, n, 0.01, &mut scratch) };
                assert_eq!(
                    avx2.to_bits(),
                    plain.to_bits(),
                    "AVX2, {kind} maps, n = {n}: {avx2} against {plain}"
                );
            }
        }
        // A map of one row has no cell to interpolate in: every read is 0, none out of bounds.
        let row = vec![1.0f32; width];
        let row_window = MapWindow::of(&row, width, 1);
        let flat = CubeView {
            base: [1.0, 0.0, 1.0],
            da: [0.5, 0.0, 0.0],
            db: [0.0, 0.0, 0.0],
            dc: [0.0, 0.0, 0.0],
            max_x: (width - 1) as f32,
            max_y: 0.0,
            window: &row_window,
        };
        let flat = [flat];
        let (fast, plain) = (
            cube_product(&flat, 3, 0.01, &mut CubeScratch::default()),
            reference_product(&flat, &[&row], width, 3, 0.01),
        );
        assert_eq!(fast.to_bits(), plain.to_bits());
        assert!((fast - 0.01).abs() < 1e-9, "{fast}");
    }

    #[test]
    fn the_readout_volume_is_the_likelihood_cube_walk_point_by_point() {
        use crate::geometry::look_at;
        use nalgebra::Vector3;
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (width, height) = (16, 12);
        let dense: Vec<f32> = (0..width * height).map(|_| rng.random::<f32>()).collect();
        // A blob around cell (8, 6): its window is a few cells, which the cube's reads cross.
        let blob: Vec<f32> = (0..width * height)
            .map(|i| {
                let (x, y) = ((i % width) as f32, (i / width) as f32);
                let d2 = (x - 8.0).powi(2) + (y - 6.0).powi(2);
                if d2 < 2.5 {
                    1.0 - 0.3 * d2 + 0.1 * rng.random::<f32>()
                } else {
                    0.0
                }
            })
            .collect();
        let maps = ViewHeatmaps {
            // cell = 20·x + 8, 18·y + 6 (plus a little shear).
            cell_from_normalized: [20.0, 0.3, 8.0, -0.2, 18.0, 6.0],
            width,
            height,
            windows: vec![
                MapWindow::of(&dense, width, height),
                MapWindow::of(&blob, width, height),
            ],
        };
        let centre = Point3::new(0.05, -0.02, 0.1);
        // Three views: one that sees the whole cube on the grid, one that sees it run off the
        // grid's right edge, one turned about its axis.
        let poses = [
            look_at(Point3::new(0.0, -0.3, -3.0), centre, -Vector3::y()),
            look_at(
                Point3::new(-2.0, 0.1, -2.5),
                centre + Vector3::new(1.3, 0.0, 0.0),
                -Vector3::y(),
            ),
            look_at(Point3::new(1.0, 0.5, -3.2), centre, Vector3::x()),
        ];
        let (side, eps) = (0.8, 0.01f32);
        for (n, j) in [(5, 0), (7, 1), (13, 0), (13, 1)] {
            let views: Vec<(&Isometry3<f64>, &ViewHeatmaps)> = poses.iter().map(|p| (p, &maps)).collect();
            let mut readout = CubeReadout::new(n);
            let products = readout.products(&views, j, centre, side, eps).to_vec();
            // The likelihood's own cube of the same views: its mean is the products' mean.
            let f32_views: Vec<ViewF32> = poses.iter().map(ViewF32::new).collect();
            let cube = cube_views(f32_views.iter().zip(std::iter::repeat(&maps)), j, centre, side, n);
            let lines = n * n;
            let mut sum = 0f64;
            for line in 0..lines {
                sum += (0..n).map(|c| products[c * lines + line] as f64).sum::<f64>();
            }
            let mean = sum / (n * n * n) as f64;
            let likelihood = cube_product(&cube, n, eps, &mut CubeScratch::default());
            assert_eq!(
                mean.to_bits(),
                likelihood.to_bits(),
                "n = {n}: {mean} against {likelihood}"
            );
            // Each point against its own projection in f64 (the walk steps in f32: close, not
            // equal), which also checks that point (a, b, c) is at c·n² + a·n + b.
            let step = side / (n - 1) as f64;
            let corner = centre - Vector3::repeat(side / 2.0);
            let (mut off, mut top) = (0, 0f32);
            for a in 0..n {
                for b in 0..n {
                    for c in 0..n {
                        let z = corner + Vector3::new(a as f64, b as f64, c as f64) * step;
                        let mut expected = 1f32;
                        for pose in &poses {
                            let p = pose * z;
                            let v = maps.value(j, (p.x / p.z) as f32, (p.y / p.z) as f32);
                            off += usize::from(v == 0.0);
                            top = top.max(v);
                            expected *= eps + (1.0 - eps) * v;
                        }
                        let got = products[c * lines + a * n + b];
                        assert!(
                            (got - expected).abs() < 1e-4,
                            "n = {n}, joint {j}, point ({a}, {b}, {c}): {got} against {expected}"
                        );
                    }
                }
            }
            // The cube reaches off the grid (or off the blob), and some reads are high.
            assert!(
                off > 0 && top > 0.5,
                "n = {n}, joint {j}: {off} reads of 0, highest {top}"
            );
        }
    }
}
