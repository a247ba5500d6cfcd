//! Bring your own heatmaps: per-view 2D heatmaps from a network, as NumPy `.npy` files, or
//! one `.npz` archive per view.
//!
//! ```text
//! DIR/camNN/FRAME.npy     float32 or float64, shape (17, H, W), Human3.6M joint order
//! DIR/camNN/mapping.json  {"scale": s, "offset": [ox, oy]}   pixel = offset + s · (col, row)
//!                         or {"scale": [sx, sy], "offset": [ox, oy]}
//!                         or {"matrix": [[a, b, ox], [c, d, oy], [0, 0, 1]]} (any invertible affine map)
//! DIR/camNN/FRAME.json    (optional) the same for one frame, overriding mapping.json
//!
//! DIR/camNN.npz           or: one archive per view (numpy.savez or savez_compressed), one
//!                         (17, H, W) array per frame, named by the frame number ("0042")
//! DIR/camNN.json          its mapping, as mapping.json above, or one per array:
//!                         {"frames": {"0042": mapping, ...}, "default": mapping} ("default"
//!                         optional: for arrays not listed)
//! ```
//!
//! `camNN` is matched to a dataset camera by its number (`cam01` ↔ `cam_01`), `FRAME` to a frame
//! by its number (`0042.npy` ↔ frame 42). Each joint's map is divided by its maximum (the
//! likelihoods assume peak-1 heatmaps, BRIEF §2); a missing file leaves that view to heatmaps
//! rendered from its keypoints.
//!
//! # Pitfalls
//! - Networks often crop and resize the person before predicting: the mapping must take heatmap
//!   cells to pixels of the *original* image, undistorted or not exactly as the keypoints are.
//! - The mapping is affine (scale, shear, rotation and offset); a projective one is rejected.

use std::collections::BTreeMap;
use std::path::Path;

use nalgebra::{Matrix2, Vector2};

use super::{number_in, read_text, LoadError};
use crate::scene::heatmap::{Heatmaps, PixelMapping};
use crate::scene::{Scene, JOINT_COUNT};

fn parse_json(path: &Path, text: &str) -> Result<serde_json::Value, LoadError> {
    serde_json::from_str(text).map_err(|e| LoadError::Json {
        path: path.to_path_buf(),
        line: e.line(),
        column: e.column(),
        message: e.to_string(),
    })
}

/// Parses a mapping sidecar.
pub fn parse_mapping(path: &Path, text: &str) -> Result<PixelMapping, LoadError> {
    mapping_from_value(path, "", &parse_json(path, text)?)
}

/// An archive's sidecar: one mapping for every array, or one per array (a network that crops
/// each frame differently) with an optional default for the arrays it does not list.
#[derive(Clone, Debug, PartialEq)]
pub enum ArchiveMapping {
    One(PixelMapping),
    PerArray {
        arrays: BTreeMap<String, PixelMapping>,
        default: Option<PixelMapping>,
    },
}

impl ArchiveMapping {
    /// The mapping of the array `name`, or `None` when the sidecar gives none for it.
    pub fn of(&self, name: &str) -> Option<PixelMapping> {
        match self {
            Self::One(m) => Some(*m),
            Self::PerArray { arrays, default } => arrays.get(name).copied().or(*default),
        }
    }
}

/// Parses an archive's sidecar: a mapping as [`parse_mapping`] reads, or
/// `{"frames": {"0042": mapping, …}, "default": mapping}` ("default" optional).
pub fn parse_archive_mapping(path: &Path, text: &str) -> Result<ArchiveMapping, LoadError> {
    let value = parse_json(path, text)?;
    let Some(frames) = value.get("frames") else {
        return Ok(ArchiveMapping::One(mapping_from_value(path, "", &value)?));
    };
    let frames = frames
        .as_object()
        .ok_or_else(|| LoadError::field(path, "frames", "not an object of mappings keyed by array name"))?;
    let arrays = frames
        .iter()
        .map(|(name, m)| Ok((name.clone(), mapping_from_value(path, &format!("frames.{name}."), m)?)))
        .collect::<Result<BTreeMap<_, _>, LoadError>>()?;
    let default = value
        .get("default")
        .map(|m| mapping_from_value(path, "default.", m))
        .transpose()?;
    Ok(ArchiveMapping::PerArray { arrays, default })
}

/// A mapping from its JSON; error fields are named with `prefix` (`frames.0042.`).
fn mapping_from_value(path: &Path, prefix: &str, value: &serde_json::Value) -> Result<PixelMapping, LoadError> {
    let named = |field: &str| format!("{prefix}{field}");
    let number = |v: &serde_json::Value, field: &str| {
        v.as_f64()
            .filter(|x| x.is_finite())
            .ok_or_else(|| LoadError::field(path, named(field), "not a finite number"))
    };
    if let Some(m) = value.get("matrix") {
        let rows = m
            .as_array()
            .filter(|r| r.len() == 3)
            .ok_or_else(|| LoadError::field(path, named("matrix"), "not a 3×3 array"))?;
        let mut a = [[0.0; 3]; 3];
        for (i, row) in rows.iter().enumerate() {
            let row = row
                .as_array()
                .filter(|r| r.len() == 3)
                .ok_or_else(|| LoadError::field(path, named("matrix"), "not a 3×3 array"))?;
            for (j, v) in row.iter().enumerate() {
                a[i][j] = number(v, "matrix")?;
            }
        }
        if a[2] != [0.0, 0.0, 1.0] {
            return Err(LoadError::field(
                path,
                named("matrix"),
                "its last row must be [0, 0, 1]: only affine mappings are supported, not projective ones",
            ));
        }
        let linear = Matrix2::new(a[0][0], a[0][1], a[1][0], a[1][1]);
        return PixelMapping::affine(linear, Vector2::new(a[0][2], a[1][2]))
            .ok_or_else(|| LoadError::field(path, named("matrix"), "its 2×2 part is not invertible"));
    }
    let scale_value = value
        .get("scale")
        .ok_or_else(|| LoadError::field(path, named("scale"), "missing (or give \"matrix\")"))?;
    // One scale for both axes, or [sx, sy] for a crop resized to another aspect ratio.
    let (sx, sy) = match scale_value.as_array() {
        Some(pair) if pair.len() == 2 => (number(&pair[0], "scale")?, number(&pair[1], "scale")?),
        Some(_) => return Err(LoadError::field(path, named("scale"), "not a number or [sx, sy]")),
        None => {
            let s = number(scale_value, "scale")?;
            (s, s)
        }
    };
    if sx <= 0.0 || sy <= 0.0 {
        return Err(LoadError::field(path, named("scale"), "must be positive"));
    }
    let offset = value
        .get("offset")
        .and_then(|o| o.as_array())
        .filter(|o| o.len() == 2)
        .ok_or_else(|| LoadError::field(path, named("offset"), "missing or not [ox, oy]"))?;
    let offset = Vector2::new(number(&offset[0], "offset")?, number(&offset[1], "offset")?);
    PixelMapping::affine(Matrix2::new(sx, 0.0, 0.0, sy), offset)
        .ok_or_else(|| LoadError::field(path, named("scale"), "must be positive and finite"))
}

/// Reads one `(17, H, W)` heatmap file and normalises every joint's map to peak 1.
pub fn read_heatmap_file(path: &Path, mapping: PixelMapping) -> Result<Heatmaps, LoadError> {
    let bytes = std::fs::read(path).map_err(|source| LoadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    heatmap_from_npy(path, &bytes, mapping)
}

/// The arrays of an `.npz` archive: (name, `.npy` bytes), in archive order.
pub fn read_npz(path: &Path) -> Result<Vec<(String, Vec<u8>)>, LoadError> {
    use std::io::Read;
    let file = std::fs::File::open(path).map_err(|source| LoadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let not_npz = |e: zip::result::ZipError| LoadError::invalid(path, format!("not a NumPy .npz archive: {e}"));
    let mut archive = zip::ZipArchive::new(std::io::BufReader::new(file)).map_err(not_npz)?;
    let mut arrays = Vec::new();
    for i in 0..archive.len() {
        let mut entry = archive.by_index(i).map_err(not_npz)?;
        let Some(name) = npyz::npz::array_name_from_file_name(entry.name()).map(str::to_string) else {
            continue;
        };
        // Declared sizes are untrusted: read what is there, up to a bound.
        let mut bytes = Vec::new();
        (&mut entry)
            .take(1 << 31)
            .read_to_end(&mut bytes)
            .map_err(|e| LoadError::invalid(path, format!("array {name:?}: {e}")))?;
        arrays.push((name, bytes));
    }
    Ok(arrays)
}

/// Parses one `.npy` image of a view's heatmaps; `path` names it in errors.
pub fn heatmap_from_npy(path: &Path, bytes: &[u8], mapping: PixelMapping) -> Result<Heatmaps, LoadError> {
    fn npy<'a>(path: &Path, bytes: &'a [u8]) -> Result<npyz::NpyFile<&'a [u8]>, LoadError> {
        npyz::NpyFile::new(bytes).map_err(|e| LoadError::invalid(path, format!("not a NumPy .npy file: {e}")))
    }
    let file = npy(path, bytes)?;
    let shape: Vec<u64> = file.shape().to_vec();
    if file.order() != npyz::Order::C {
        return Err(LoadError::invalid(
            path,
            "Fortran-order arrays are not supported; save with numpy.ascontiguousarray",
        ));
    }
    let [joints, height, width] = shape[..] else {
        return Err(LoadError::field(
            path,
            "shape",
            format!("{shape:?}, expected (17, H, W)"),
        ));
    };
    if joints as usize != JOINT_COUNT || height < 2 || width < 2 {
        return Err(LoadError::field(
            path,
            "shape",
            format!("{shape:?}, expected (17, H, W) with H, W ≥ 2"),
        ));
    }
    let mut values: Vec<f32> = match file.into_vec::<f32>() {
        Ok(v) => v,
        Err(_) => npy(path, bytes)?
            .into_vec::<f64>()
            .map_err(|e| LoadError::invalid(path, format!("data must be float32 or float64: {e}")))?
            .into_iter()
            .map(|v| v as f32)
            .collect(),
    };
    if let Some(i) = values.iter().position(|v| !v.is_finite() || *v < 0.0) {
        return Err(LoadError::field(
            path,
            format!("value {i}"),
            format!("{} is not a finite, non-negative heatmap value", values[i]),
        ));
    }
    let (w, h) = (width as usize, height as usize);
    for map in values.chunks_mut(w * h) {
        let max = map.iter().copied().fold(0.0f32, f32::max);
        if max > 0.0 {
            map.iter_mut().for_each(|v| *v /= max);
        }
    }
    Ok(Heatmaps {
        joints: JOINT_COUNT,
        width: w,
        height: h,
        values,
        image_from_heatmap: mapping,
    })
}

/// Loads a heatmap folder for `scene`: `[frame][camera]`, `None` where no file is given.
pub fn load_heatmaps(dir: &Path, scene: &Scene) -> Result<Vec<Vec<Option<Heatmaps>>>, LoadError> {
    if !dir.is_dir() {
        return Err(LoadError::invalid(
            dir,
            "not a folder of per-camera heatmaps (camNN/FRAME.npy or camNN.npz)",
        ));
    }
    let camera_numbers: Vec<Option<i64>> = scene.cameras.iter().map(|c| number_in(&c.name)).collect();
    let frame_index: BTreeMap<i64, usize> = scene.frames.iter().enumerate().map(|(i, f)| (f.number, i)).collect();
    let mut out: Vec<Vec<Option<Heatmaps>>> = vec![vec![None; scene.cameras.len()]; scene.frames.len()];
    let entries = std::fs::read_dir(dir).map_err(|source| LoadError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut found = 0;
    let entries: Vec<std::path::PathBuf> = entries.filter_map(|e| e.ok()).map(|e| e.path()).collect();
    for archive in entries
        .iter()
        .filter(|p| p.is_file() && p.extension().is_some_and(|e| e == "npz"))
    {
        let stem = archive
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        let Some(k) = number_in(&stem).and_then(|n| camera_numbers.iter().position(|c| *c == Some(n))) else {
            return Err(LoadError::invalid(
                archive,
                "matches no camera of the dataset by number",
            ));
        };
        if dir.join(&stem).is_dir() {
            return Err(LoadError::invalid(
                archive,
                format!("camera {stem} has both this archive and a folder; keep one"),
            ));
        }
        let sidecar = archive.with_extension("json");
        if !sidecar.is_file() {
            return Err(LoadError::invalid(
                archive,
                format!("no mapping: give {stem}.json beside it"),
            ));
        }
        let mappings = parse_archive_mapping(&sidecar, &read_text(&sidecar)?)?;
        for (name, bytes) in read_npz(archive)? {
            let label = std::path::PathBuf::from(format!("{}:{name}", archive.display()));
            let Some(f) = name.parse::<i64>().ok().and_then(|n| frame_index.get(&n).copied()) else {
                return Err(LoadError::invalid(
                    &label,
                    "the array's name is not the number of a frame of the dataset",
                ));
            };
            let mapping = mappings.of(&name).ok_or_else(|| {
                LoadError::field(
                    &sidecar,
                    format!("frames.{name}"),
                    "missing: the archive has this array, and the sidecar neither maps it nor gives a \"default\"",
                )
            })?;
            out[f][k] = Some(heatmap_from_npy(&label, &bytes, mapping)?);
            found += 1;
        }
    }
    for entry in entries.into_iter().filter(|p| p.is_dir()) {
        let name = entry
            .file_name()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        let Some(k) = number_in(&name).and_then(|n| camera_numbers.iter().position(|c| *c == Some(n))) else {
            return Err(LoadError::invalid(&entry, "matches no camera of the dataset by number"));
        };
        let default_mapping = match entry.join("mapping.json") {
            p if p.is_file() => Some(parse_mapping(&p, &read_text(&p)?)?),
            _ => None,
        };
        let files = std::fs::read_dir(&entry).map_err(|source| LoadError::Io {
            path: entry.clone(),
            source,
        })?;
        for file in files
            .filter_map(|e| e.ok())
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|e| e == "npy"))
        {
            let stem = file
                .file_stem()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_default();
            let Some(f) = stem.parse::<i64>().ok().and_then(|n| frame_index.get(&n).copied()) else {
                return Err(LoadError::invalid(
                    &file,
                    "its name is not the number of a frame of the dataset",
                ));
            };
            let sidecar = file.with_extension("json");
            let mapping = if sidecar.is_file() {
                parse_mapping(&sidecar, &read_text(&sidecar)?)?
            } else {
                default_mapping.ok_or_else(|| {
                    LoadError::invalid(
                        &file,
                        "no mapping: give FRAME.json beside it or mapping.json in its folder",
                    )
                })?
            };
            out[f][k] = Some(read_heatmap_file(&file, mapping)?);
            found += 1;
        }
    }
    if found == 0 {
        return Err(LoadError::invalid(dir, "no camNN/FRAME.npy or camNN.npz heatmap files"));
    }
    Ok(out)
}
