//! The Pose2Sim folder layout:
//!
//! ```text
//! DIR/pose/camNN_json/*.json     OpenPose detections, one file per frame
//! DIR/calibration/*.toml         Pose2Sim calibration (intrinsics required; extrinsics, when
//!                                given for every camera, are the ground truth)
//! ```
//!
//! and, read the same way from there on, a FreeMoCap recording ([`super::freemocap`]:
//! one array of every camera's 2D keypoints and the recording's calibration;
//! [`load_dataset_with`] tells the two apart).
//!
//! Frames are matched across cameras by the number in the file name (the last run of digits).
//! Within a camera folder the frames' file names follow one pattern (`cam01.0042.json`): the one
//! that most files holding a person follow (then most files). Files that do not (the demo's
//! empty `del_000000_0.json`) are skipped with one warning per folder, and unequal frame counts
//! are a warning too: a frame a camera lacks is an empty view there.
//!
//! **Choosing the subject.** A file may list several people: the subject, spurious detections
//! near the edge, a passer-by, or the subject split in two. Per camera, the subject is seeded
//! in the frame where one person scores highest on `box height × summed confidence` (large and
//! complete: the person the camera was set up for), then tracked forwards and backwards in
//! time: every detection whose keypoints lie close to the previous frame's subject (median
//! distance under 15% of its height over ≥ 3 shared keypoints) is a part of the subject, and
//! each keypoint is taken from the part that puts it nearest to where it was. That keeps a
//! split subject whole and never jumps to a background person because it is more confident.
//!
//! **Keypoint layouts.** Each camera folder is read in its own layout (25 keypoints: BODY_25
//! or BODY_25B, decided once for all of them; 26, 68, 136: HALPE_26, _68, _136; 17: COCO-17;
//! 133: COCO-133; 33: BlazePose). Where a layout with a head top (BODY_25B, the HALPE layouts)
//! sits beside one without (COCO, BODY_25, BlazePose), the head joint is the ears' mean in
//! every camera, since a head top is a different point and a joint must be one point to
//! triangulate.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::Vector2;

use super::calibration::{read_calibration, CalibratedCamera};
use super::freemocap;
use super::openpose::{read_people, Person};
use super::{number_in, LoadError};
use crate::geometry::metrics::median;
use crate::geometry::Gauge;
use crate::scene::skeleton::{map_keypoints, LayoutVotes, SourceLayout, JOINT_COUNT};
use crate::scene::{Frame, Observation, Reference3d, Scene, View};

fn digits_runs(stem: &str) -> (String, Option<i64>) {
    let pattern: String = stem.chars().map(|c| if c.is_ascii_digit() { '#' } else { c }).collect();
    let last = stem
        .rsplit(|c: char| !c.is_ascii_digit())
        .find(|s| !s.is_empty())
        .and_then(|s| s.parse().ok());
    (pattern, last)
}

fn list_dir(path: &Path) -> Result<Vec<PathBuf>, LoadError> {
    let entries = std::fs::read_dir(path).map_err(|source| LoadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut out: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
    out.sort();
    Ok(out)
}

/// One file's keypoint layout and people, as `read_people` returns them.
type PeopleFile = Result<(SourceLayout, Vec<Person>), LoadError>;

/// The detections of one camera folder, by frame number.
struct CameraDetections {
    folder: PathBuf,
    layout: SourceLayout,
    frames: BTreeMap<i64, Vec<Person>>,
}

fn read_camera_folder(folder: &Path, warnings: &mut Vec<String>) -> Result<CameraDetections, LoadError> {
    let files: Vec<PathBuf> = list_dir(folder)?
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    if files.is_empty() {
        return Err(LoadError::invalid(folder, "empty camera folder: no .json files"));
    }
    let stems: Vec<(PathBuf, String, Option<i64>)> = files
        .iter()
        .map(|p| {
            let stem = p
                .file_stem()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_default();
            let (pattern, number) = digits_runs(&stem);
            (p.clone(), pattern, number)
        })
        .collect();
    // Each file read once. A file that does not parse holds no one for the choice of the
    // pattern, and is an error only if its pattern is chosen.
    let parsed: Vec<PeopleFile> = stems.iter().map(|(path, _, _)| read_people(path)).collect();
    // The frames' pattern: among names that end in a number, the one most files with a person
    // follow, then the one most files follow (strays such as the demo's `del_000000_0.json`
    // are empty, and may outnumber the frames).
    let mut patterns: BTreeMap<&str, (usize, usize)> = BTreeMap::new();
    for ((_, pattern, number), read) in stems.iter().zip(&parsed) {
        if number.is_some() {
            let seen = read.as_ref().is_ok_and(|(_, people)| !people.is_empty());
            let count = patterns.entry(pattern).or_default();
            *count = (count.0 + usize::from(seen), count.1 + 1);
        }
    }
    let dominant = patterns
        .iter()
        .max_by_key(|(_, &n)| n)
        .map(|(p, _)| p.to_string())
        .unwrap_or_default();
    let mut frames = BTreeMap::new();
    let mut layout = None;
    let mut skipped = Vec::new();
    for ((path, pattern, number), read) in stems.into_iter().zip(parsed) {
        let Some(number) = number.filter(|_| pattern == dominant) else {
            let name = path
                .file_name()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_default();
            skipped.push(format!("`{name}`"));
            continue;
        };
        let (file_layout, people) = read?;
        if !people.is_empty() {
            if layout.is_some_and(|l| l != file_layout) {
                return Err(LoadError::invalid(
                    &path,
                    "keypoint layout differs from the folder's other files",
                ));
            }
            layout = Some(file_layout);
        }
        if frames.insert(number, people).is_some() {
            warnings.push(format!(
                "{}: frame {number} appears twice; the later file wins",
                folder.display()
            ));
        }
    }
    // One line per folder, however many strays it holds, naming the first few.
    if !skipped.is_empty() {
        const NAMED: usize = 5;
        let files = if skipped.len() == 1 { "file" } else { "files" };
        let mut names = skipped[..skipped.len().min(NAMED)].join(", ");
        if skipped.len() > NAMED {
            names += &format!(" and {} more", skipped.len() - NAMED);
        }
        warnings.push(format!(
            "{}: skipped {} {files} whose names do not follow the folder's pattern `{}.json`: {names}",
            folder.display(),
            skipped.len(),
            dominant.replace('#', "N"),
        ));
    }
    Ok(CameraDetections {
        folder: folder.to_path_buf(),
        layout: layout.unwrap_or(SourceLayout::Body25b),
        frames,
    })
}

type Keypoints = Vec<[f64; 3]>;

/// Marks as undetected (confidence 0) every keypoint more than one image size outside the
/// image: no detector puts one there, and a single such value would pull the subject's box,
/// the tracking and every triangulation with it. One warning per camera names the frames.
fn leave_out_keypoints_off_the_image(d: &mut CameraDetections, size: [f64; 2], warnings: &mut Vec<String>) {
    let [w, h] = size;
    let mut frames = Vec::new();
    let mut count = 0;
    for (number, people) in d.frames.iter_mut() {
        let before = count;
        for k in people.iter_mut().flat_map(|p| p.keypoints.iter_mut()) {
            if k[2] > 0.0 && !((-w..=2.0 * w).contains(&k[0]) && (-h..=2.0 * h).contains(&k[1])) {
                k[2] = 0.0;
                count += 1;
            }
        }
        if count > before {
            frames.push(*number);
        }
    }
    if count > 0 {
        let shown: Vec<String> = frames.iter().take(5).map(|n| n.to_string()).collect();
        warnings.push(format!(
            "{}: {count} keypoint(s) more than one image size outside the {w}×{h} image left out (frame {}{})",
            d.folder.display(),
            shown.join(", "),
            if frames.len() > 5 { ", …" } else { "" }
        ));
    }
}

/// Detectors put keypoints in the image, or a little past its edge. Where many lie
/// beyond it, the calibration's `size` is not this camera's (width and height swapped, or
/// another resolution), or the detections were scaled for another image: a warning says so.
fn check_keypoints_fit_the_image(d: &CameraDetections, size: [f64; 2], calibration: &Path, warnings: &mut Vec<String>) {
    // A tenth of the image past an edge (MediaPipe's landmarks may lie a little outside), and
    // a tenth of the keypoints.
    const SLACK: f64 = 0.1;
    const SHARE: f64 = 0.1;
    let [w, h] = size;
    let (mut outside, mut detected) = (0usize, 0usize);
    for k in d.frames.values().flatten().flat_map(|p| p.detected()) {
        detected += 1;
        let fits = (-SLACK * w..=(1.0 + SLACK) * w).contains(&k[0]) && (-SLACK * h..=(1.0 + SLACK) * h).contains(&k[1]);
        outside += usize::from(!fits);
    }
    if detected > 0 && outside as f64 > SHARE * detected as f64 {
        warnings.push(format!(
            "{}: {outside} of its {detected} keypoints lie outside the {w}×{h} image that {} gives it (`size` is [width, height]): a wrong size, or detections scaled for another image",
            d.folder.display(),
            calibration.display()
        ));
    }
}

/// A lens's principal point lies near its image's centre; one a quarter of the image or more
/// away from it says that `size` is likely not the camera's (most often [height, width]).
fn check_principal_point(cal: &CalibratedCamera, calibration: &Path, warnings: &mut Vec<String>) {
    let [w, h] = cal.camera.image_size;
    let (cx, cy) = (cal.camera.intrinsics.cx, cal.camera.intrinsics.cy);
    if (cx - w / 2.0).abs() > 0.25 * w || (cy - h / 2.0).abs() > 0.25 * h {
        warnings.push(format!(
            "{}: field `{}.size`: the principal point ({cx:.0}, {cy:.0}) lies far from the centre of the {w}×{h} image; `size` is [width, height]",
            calibration.display(),
            cal.section
        ));
    }
}

fn keypoint_box_height(k: &Keypoints) -> f64 {
    Person { keypoints: k.clone() }.box_height()
}

/// Assembles the subject in one frame from the detections that lie near `previous`.
fn track(people: &[Person], previous: &Keypoints) -> Option<Keypoints> {
    let scale = keypoint_box_height(previous).max(50.0);
    let parts: Vec<&Person> = people
        .iter()
        .filter(|p| {
            let d: Vec<f64> = p
                .keypoints
                .iter()
                .zip(previous)
                .filter(|(a, b)| a[2] > 0.0 && b[2] > 0.0)
                .map(|(a, b)| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt())
                .collect();
            d.len() >= 3 && median(&d) < 0.15 * scale
        })
        .collect();
    if parts.is_empty() {
        return None;
    }
    let mut out = vec![[0.0; 3]; previous.len()];
    for (j, slot) in out.iter_mut().enumerate() {
        let candidates = parts.iter().filter_map(|p| p.keypoints.get(j)).filter(|k| k[2] > 0.0);
        let best = if previous[j][2] > 0.0 {
            let prev = previous[j];
            candidates.min_by(|a, b| {
                let da = (a[0] - prev[0]).powi(2) + (a[1] - prev[1]).powi(2);
                let db = (b[0] - prev[0]).powi(2) + (b[1] - prev[1]).powi(2);
                da.total_cmp(&db)
            })
        } else {
            candidates.max_by(|a, b| a[2].total_cmp(&b[2]))
        };
        if let Some(k) = best {
            *slot = *k;
        }
    }
    Some(out)
}

/// The subject's keypoints per frame of one camera (see the module docs).
pub fn choose_subject(frames: &[(i64, &[Person])], warnings: &mut Vec<String>, camera: &str) -> Vec<Option<Keypoints>> {
    let score = |p: &Person| p.box_height() * p.confidence_sum();
    let seed = frames
        .iter()
        .enumerate()
        .flat_map(|(f, (_, people))| people.iter().map(move |p| (f, p)))
        .max_by(|a, b| score(a.1).total_cmp(&score(b.1)));
    let mut out: Vec<Option<Keypoints>> = vec![None; frames.len()];
    let Some((seed_frame, seed_person)) = seed else {
        return out;
    };
    let seed_score = score(seed_person);
    out[seed_frame] = Some(seed_person.keypoints.clone());
    let mut run = |order: Vec<usize>, out: &mut Vec<Option<Keypoints>>| {
        let mut previous = seed_person.keypoints.clone();
        for f in order {
            let (number, people) = frames[f];
            let found = track(people, &previous).or_else(|| {
                // Lost: re-acquire only a person as prominent as the seed.
                let best = people.iter().max_by(|a, b| score(a).total_cmp(&score(b)))?;
                (score(best) >= 0.5 * seed_score).then(|| {
                    warnings.push(format!(
                        "{camera}: frame {number}: subject lost and re-acquired by size"
                    ));
                    best.keypoints.clone()
                })
            });
            if let Some(k) = &found {
                previous = k.clone();
            } else if !people.is_empty() {
                warnings.push(format!(
                    "{camera}: frame {number}: no detection matches the subject; view left empty"
                ));
            }
            out[f] = found;
        }
    };
    run((seed_frame + 1..frames.len()).collect(), &mut out);
    run((0..seed_frame).rev().collect(), &mut out);
    out
}

/// Loads a Pose2Sim-style dataset folder, telling BODY_25 from BODY_25B by the detections.
pub fn load_pose2sim(dir: &Path) -> Result<Scene, LoadError> {
    load_pose2sim_with(dir, None)
}

/// The layout of 25-keypoint folders: `forced`, or what the subjects' detections say
/// ([`LayoutVotes`]; BODY_25B, Pose2Sim's, when they do not decide), with a warning where
/// the choice is not the plain one.
fn decide_25_keypoint_layout(
    dir: &Path,
    subjects: &[Vec<Option<Keypoints>>],
    detections: &[CameraDetections],
    forced: Option<SourceLayout>,
    warnings: &mut Vec<String>,
) -> SourceLayout {
    let mut votes = LayoutVotes::default();
    for (d, frames) in detections.iter().zip(subjects) {
        if d.layout.keypoint_count() == 25 {
            for k in frames.iter().flatten() {
                votes.add(k);
            }
        }
    }
    let tally = format!(
        "{} detections for BODY_25, {} for BODY_25B, by where the ankles lie",
        votes.body25, votes.body25b
    );
    match (forced, votes.decided()) {
        (Some(forced), Some(seen)) if seen != forced => {
            warnings.push(format!(
                "{}: keypoints read as {}, as asked, though they look like {} ({tally})",
                dir.display(),
                forced.describe(),
                seen.describe()
            ));
            forced
        }
        (Some(forced), _) => forced,
        (None, Some(SourceLayout::Body25)) => {
            warnings.push(format!(
                "{}: 25 keypoints read as OpenPose BODY_25 ({tally}); `--keypoints body25b` reads them otherwise",
                dir.display()
            ));
            SourceLayout::Body25
        }
        (None, Some(seen)) => seen,
        (None, None) => {
            warnings.push(format!(
                "{}: could not tell OpenPose BODY_25 from BODY_25B ({tally}); read as BODY_25B, Pose2Sim's; `--keypoints body25` reads them otherwise",
                dir.display()
            ));
            SourceLayout::Body25b
        }
    }
}

/// [`load_pose2sim`] with the keypoints' layout given (`None`: decided from the detections).
pub fn load_pose2sim_with(dir: &Path, keypoints: Option<SourceLayout>) -> Result<Scene, LoadError> {
    if !dir.is_dir() {
        return Err(LoadError::invalid(
            dir,
            "not a folder (expected a Pose2Sim dataset with pose/ and calibration/, or a FreeMoCap recording)",
        ));
    }
    let pose_dir = dir.join("pose");
    if !pose_dir.is_dir() {
        return Err(LoadError::invalid(
            dir,
            "no pose/ folder (expected pose/camNN_json/*.json, or a FreeMoCap recording's output_data/raw_data/*_2dData_numCams_numFrames_numTrackedPoints_pixelXY.npy)",
        ));
    }
    let camera_folders: Vec<PathBuf> = list_dir(&pose_dir)?.into_iter().filter(|p| p.is_dir()).collect();
    match camera_folders.len() {
        0 => return Err(LoadError::invalid(&pose_dir, "no camera folders (expected camNN_json)")),
        1 => {
            return Err(LoadError::invalid(
                &pose_dir,
                "only one camera folder: at least 2 cameras are needed",
            ))
        }
        _ => {}
    }
    let mut warnings = Vec::new();
    let detections = camera_folders
        .iter()
        .map(|f| read_camera_folder(f, &mut warnings))
        .collect::<Result<Vec<_>, _>>()?;

    let calibration_dir = dir.join("calibration");
    let calibration_path = if calibration_dir.is_dir() {
        list_dir(&calibration_dir)?
            .into_iter()
            .find(|p| p.extension().is_some_and(|e| e == "toml"))
    } else {
        None
    };
    let calibration_path = calibration_path
        .ok_or_else(|| LoadError::invalid(dir, "no calibration/*.toml: camera intrinsics are required"))?;
    // Pose2Sim calibrations are in metres.
    let calibration = read_calibration(&calibration_path)?;
    assemble(
        dir,
        detections,
        (&calibration_path, calibration),
        keypoints,
        1000.0,
        warnings,
    )
}

/// Loads a dataset folder, whichever of the layouts it is in: a Pose2Sim project (`pose/`,
/// `calibration/`; [`load_pose2sim_with`]) or a FreeMoCap recording ([`super::freemocap`]).
pub fn load_dataset_with(dir: &Path, keypoints: Option<SourceLayout>) -> Result<Scene, LoadError> {
    match freemocap::find_2d_data(dir) {
        Some(data) if !dir.join("pose").is_dir() => load_freemocap(dir, &data, keypoints),
        _ => load_pose2sim_with(dir, keypoints),
    }
}

/// Loads a FreeMoCap recording whose 2D data is `data` (module docs of [`super::freemocap`]).
fn load_freemocap(dir: &Path, data: &Path, keypoints: Option<SourceLayout>) -> Result<Scene, LoadError> {
    let read = freemocap::read_2d_data(data)?;
    let calibration_path = freemocap::find_calibration(dir).ok_or_else(|| {
        LoadError::invalid(
            dir,
            "no *calibration*.toml (or calibration/*.toml) beside the FreeMoCap data: camera intrinsics are required",
        )
    })?;
    // The array's cameras are named as the calibration numbers its sections, to be matched
    // by number: from 0 as FreeMoCap's (`cam_0`), or from 1 as Pose2Sim's (`cam_01`).
    let calibration = read_calibration(&calibration_path)?;
    let first = calibration
        .iter()
        .filter_map(|c| number_in(&c.section))
        .min()
        .filter(|&n| n == 1)
        .unwrap_or(0);
    let detections: Vec<CameraDetections> = read
        .cameras
        .into_iter()
        .enumerate()
        .map(|(c, frames)| CameraDetections {
            folder: data.join(format!("cam_{}", c as i64 + first)),
            layout: read.layout,
            frames: frames
                .into_iter()
                .enumerate()
                .map(|(f, k)| {
                    (
                        f as i64,
                        k.map(|keypoints| vec![Person { keypoints }]).unwrap_or_default(),
                    )
                })
                .collect(),
        })
        .collect();
    // FreeMoCap calibrations are in millimetres.
    assemble(
        dir,
        detections,
        (&calibration_path, calibration),
        keypoints,
        1.0,
        Vec::new(),
    )
}

/// The scene of a dataset's detections (one per camera, in the calibration's order or matched
/// by number) and its calibration (the file and its cameras as read), whose translations are
/// `mm_per_unit` millimetres a unit.
fn assemble(
    dir: &Path,
    mut detections: Vec<CameraDetections>,
    (calibration_path, calibration): (&Path, Vec<CalibratedCamera>),
    keypoints: Option<SourceLayout>,
    mm_per_unit: f64,
    mut warnings: Vec<String>,
) -> Result<Scene, LoadError> {
    let calibrated = match_calibration(calibration_path, &calibration, &detections, &mut warnings)?;
    for (d, cal) in detections.iter_mut().zip(&calibrated) {
        leave_out_keypoints_off_the_image(d, cal.camera.image_size, &mut warnings);
        check_keypoints_fit_the_image(d, cal.camera.image_size, calibration_path, &mut warnings);
        check_principal_point(cal, calibration_path, &mut warnings);
    }

    // Frames: the union of all cameras' frame numbers.
    let numbers: std::collections::BTreeSet<i64> = detections.iter().flat_map(|d| d.frames.keys().copied()).collect();
    for d in &detections {
        if d.frames.len() != numbers.len() {
            warnings.push(format!(
                "{}: {} frames of {}; missing frames are empty views",
                d.folder.display(),
                d.frames.len(),
                numbers.len()
            ));
        }
    }
    if let Some(asked) = keypoints {
        // A forced layout reads the folders of its keypoint count (a dataset may mix models).
        if !detections
            .iter()
            .any(|d| d.layout.keypoint_count() == asked.keypoint_count())
        {
            // At least two camera folders were found above.
            let d = &detections[0];
            return Err(LoadError::invalid(
                &d.folder,
                format!(
                    "its files hold {} keypoints per person; {} has {}",
                    d.layout.keypoint_count(),
                    asked.describe(),
                    asked.keypoint_count()
                ),
            ));
        }
    }
    let numbers: Vec<i64> = numbers.into_iter().collect();
    let empty: Vec<Person> = Vec::new();
    let subjects: Vec<Vec<Option<Keypoints>>> = detections
        .iter()
        .map(|d| {
            let frames: Vec<(i64, &[Person])> = numbers
                .iter()
                .map(|n| (*n, d.frames.get(n).map_or(empty.as_slice(), |v| v.as_slice())))
                .collect();
            let name = d
                .folder
                .file_name()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_default();
            choose_subject(&frames, &mut warnings, &name)
        })
        .collect();
    if detections.iter().any(|d| d.layout.keypoint_count() == 25) {
        let forced = keypoints.filter(|l| l.keypoint_count() == 25);
        let layout = decide_25_keypoint_layout(dir, &subjects, &detections, forced, &mut warnings);
        for d in detections.iter_mut().filter(|d| d.layout.keypoint_count() == 25) {
            d.layout = layout;
        }
    }
    let scene_layout = one_head_for_all_cameras(dir, &detections, &mut warnings);
    let mut per_camera_views: Vec<Vec<View>> = Vec::with_capacity(detections.len());
    for ((d, cal), subject) in detections.iter().zip(&calibrated).zip(subjects) {
        // BODY_25B's and the HALPE layouts' first 17 keypoints are COCO-17's: read so, the head
        // is the ears' mean.
        let read_as = match scene_layout {
            Some(l) if l.head_is_ears() && !d.layout.head_is_ears() => SourceLayout::Coco17,
            _ => d.layout,
        };
        let views = subject
            .into_iter()
            .map(|k| match k {
                Some(k) => {
                    let mapped = map_keypoints(read_as, &k);
                    std::array::from_fn(|j| {
                        mapped[j].and_then(|m| Observation::from_pixel(&cal.camera, Vector2::new(m[0], m[1]), m[2]))
                    })
                }
                None => [None; JOINT_COUNT],
            })
            .collect();
        per_camera_views.push(views);
    }
    let given: Option<Vec<_>> = calibrated.iter().map(|c| c.camera_from_world).collect();
    if given.is_none() && calibrated.iter().any(|c| c.camera_from_world.is_some()) {
        warnings.push(format!(
            "{}: extrinsics are given for only some cameras; there is no ground truth",
            calibration_path.display()
        ));
    }
    let frames: Vec<Frame> = match &given {
        Some(poses) => {
            // The reference joints are triangulated in the evaluation gauge and mapped back, so
            // that `calibrated` reproduces them exactly (DLT's algebraic error depends on the
            // frame).
            let gauge = Gauge::from_poses(poses)
                .map_err(|e| LoadError::invalid(calibration_path, format!("ground-truth cameras: {e}")))?;
            let gauge_poses: Vec<_> = poses.iter().map(|p| gauge.normalize_pose(p)).collect();
            numbers
                .iter()
                .enumerate()
                .map(|(f, &number)| {
                    let views: Vec<View> = per_camera_views.iter().map(|v| v[f]).collect();
                    // Triangulated in the gauge, mapped back to the world.
                    let joints_world = crate::scene::triangulate_views(&views, &gauge_poses)
                        .map(|p| p.map(|p| gauge.denormalize_point(&p)));
                    Frame {
                        number,
                        views,
                        joints_world: Some(joints_world),
                    }
                })
                .collect()
        }
        None => numbers
            .iter()
            .enumerate()
            .map(|(f, &number)| Frame {
                number,
                views: per_camera_views.iter().map(|v| v[f]).collect(),
                joints_world: None,
            })
            .collect(),
    };
    let shared: usize = frames.iter().map(|f| Scene::shared_joints(f, 0, 1)).sum();
    if shared < 8 {
        let seen = if shared == 1 { "joint is" } else { "joints are" };
        return Err(LoadError::invalid(
            dir,
            format!(
                "only {shared} {seen} seen by both of the first two cameras over the whole clip; at least 8 are needed"
            ),
        ));
    }
    Ok(Scene {
        name: dir
            .file_name()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_else(|| dir.display().to_string()),
        cameras: calibrated.iter().map(|c| c.camera.clone()).collect(),
        reference: if given.is_some() {
            Reference3d::TriangulatedWithCalibration
        } else {
            Reference3d::None
        },
        camera_from_world: given,
        frames,
        mm_per_unit,
        warnings,
        keypoints: scene_layout,
        camera_keypoints: detections.iter().map(|d| d.layout).collect(),
        calibration_sections: calibrated.iter().map(|c| c.section.clone()).collect(),
    })
}

/// The layout the scene's joints mean: the cameras', or where they mix a head top (BODY_25B)
/// with the ears' mean (BODY_25, COCO-17), the first ears layout, since a joint must be one
/// point in every camera for it to triangulate (the head top folders are then read with the
/// ears for a head). A mix of layouts is said in a warning.
fn one_head_for_all_cameras(
    dir: &Path,
    detections: &[CameraDetections],
    warnings: &mut Vec<String>,
) -> Option<SourceLayout> {
    let first = detections.first()?.layout;
    if detections.iter().all(|d| d.layout == first) {
        return Some(first);
    }
    let folder = |d: &CameraDetections| {
        d.folder
            .file_name()
            .map_or_else(|| d.folder.display().to_string(), |n| n.to_string_lossy().to_string())
    };
    let listed = detections
        .iter()
        .map(|d| format!("{} {}", folder(d), d.layout.describe()))
        .collect::<Vec<_>>()
        .join(", ");
    let ears = detections.iter().map(|d| d.layout).find(|l| l.head_is_ears());
    let head_top = detections.iter().any(|d| !d.layout.head_is_ears());
    let (layout, head) = match ears {
        Some(ears) if head_top => (
            ears,
            ", the head as the ears' mean in all (a head top is not in the others)",
        ),
        _ => (first, ""),
    };
    warnings.push(format!(
        "{}: the cameras' keypoints come in different layouts ({listed}); each is read in its own{head}",
        dir.display()
    ));
    Some(layout)
}

fn match_calibration(
    path: &Path,
    calibration: &[CalibratedCamera],
    detections: &[CameraDetections],
    warnings: &mut Vec<String>,
) -> Result<Vec<CalibratedCamera>, LoadError> {
    let folder_names: Vec<String> = detections
        .iter()
        .map(|d| {
            d.folder
                .file_name()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_default()
        })
        .collect();
    let folder_numbers: Vec<Option<i64>> = folder_names.iter().map(|n| number_in(n)).collect();
    let cal_numbers: Vec<Option<i64>> = calibration
        .iter()
        .map(|c| number_in(&c.section).or_else(|| number_in(&c.camera.name)))
        .collect();
    let unique = |v: &[Option<i64>]| {
        v.iter().all(|n| n.is_some()) && v.iter().collect::<std::collections::BTreeSet<_>>().len() == v.len()
    };
    let mut out = Vec::with_capacity(detections.len());
    if unique(&folder_numbers) && unique(&cal_numbers) {
        for (name, number) in folder_names.iter().zip(&folder_numbers) {
            let i = cal_numbers.iter().position(|n| n == number).ok_or_else(|| {
                LoadError::field(
                    path,
                    format!("cam_{:02}", number.unwrap_or(0)),
                    format!("missing: camera folder `{name}` has no calibration"),
                )
            })?;
            out.push(calibration[i].clone());
        }
    } else {
        if calibration.len() < detections.len() {
            return Err(LoadError::invalid(
                path,
                format!(
                    "{} cameras calibrated for {} camera folders",
                    calibration.len(),
                    detections.len()
                ),
            ));
        }
        out.extend(calibration.iter().take(detections.len()).cloned());
    }
    if calibration.len() > detections.len() {
        warnings.push(format!(
            "{}: {} cameras calibrated, {} have detections; the others are ignored",
            path.display(),
            calibration.len(),
            detections.len()
        ));
    }
    Ok(out)
}
