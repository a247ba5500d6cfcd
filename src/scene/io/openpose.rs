//! OpenPose JSON: `{"people": [{"pose_keypoints_2d": [x, y, c, x, y, c, …]}, …]}`, one file
//! per camera and frame. Missing keypoints are written as `0, 0, 0`.

use std::path::Path;

use serde::Deserialize;

use super::{read_text, LoadError};
use crate::scene::skeleton::SourceLayout;

#[derive(Deserialize)]
struct RawFile {
    people: Option<Vec<RawPerson>>,
}

#[derive(Deserialize)]
struct RawPerson {
    pose_keypoints_2d: Option<Vec<f64>>,
}

/// One detected person: `(x, y, confidence)` per source keypoint.
#[derive(Clone, Debug, PartialEq)]
pub struct Person {
    pub keypoints: Vec<[f64; 3]>,
}

impl Person {
    pub fn detected(&self) -> impl Iterator<Item = &[f64; 3]> {
        self.keypoints.iter().filter(|k| k[2] > 0.0)
    }

    /// Height of the detected keypoints' bounding box, pixels.
    pub fn box_height(&self) -> f64 {
        let (lo, hi) = self.detected().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), k| {
            (lo.min(k[1]), hi.max(k[1]))
        });
        if hi >= lo {
            hi - lo
        } else {
            0.0
        }
    }

    pub fn confidence_sum(&self) -> f64 {
        self.detected().map(|k| k[2]).sum()
    }
}

/// Parses the text of one OpenPose file.
pub fn parse_people(path: &Path, text: &str) -> Result<(SourceLayout, Vec<Person>), LoadError> {
    let raw: RawFile = serde_json::from_str(text).map_err(|e| {
        if text.contains("NaN") || text.contains("Infinity") {
            LoadError::NonFinite {
                path: path.to_path_buf(),
            }
        } else {
            LoadError::Json {
                path: path.to_path_buf(),
                line: e.line(),
                column: e.column(),
                message: e.to_string(),
            }
        }
    })?;
    let people = raw.people.ok_or_else(|| {
        LoadError::field(
            path,
            "people",
            "missing; an OpenPose file lists its detections under \"people\"",
        )
    })?;
    let mut layout = None;
    let mut out = Vec::with_capacity(people.len());
    for (i, person) in people.into_iter().enumerate() {
        let field = format!("people[{i}].pose_keypoints_2d");
        let values = person
            .pose_keypoints_2d
            .ok_or_else(|| LoadError::field(path, &field, "missing"))?;
        if values.len() % 3 != 0 {
            return Err(LoadError::field(
                path,
                &field,
                format!("{} numbers, not a multiple of 3 (x, y, confidence)", values.len()),
            ));
        }
        let this_layout = SourceLayout::from_keypoint_count(values.len() / 3).ok_or_else(|| {
            LoadError::field(
                path,
                &field,
                format!(
                    "{} keypoints; expected 25 (OpenPose BODY_25B or BODY_25), 26, 68 or 136 (HALPE_26, HALPE_68, HALPE_136), 17 (COCO-17), 133 (COCO-133) or 33 (BlazePose)",
                    values.len() / 3
                ),
            )
        })?;
        if layout.is_some_and(|l| l != this_layout) {
            return Err(LoadError::field(
                path,
                &field,
                "people in one file have different keypoint counts",
            ));
        }
        layout = Some(this_layout);
        let mut keypoints = Vec::with_capacity(values.len() / 3);
        for (k, v) in values.chunks_exact(3).enumerate() {
            if !v.iter().all(|x| x.is_finite()) {
                return Err(LoadError::field(path, format!("{field}[{k}]"), "non-finite value"));
            }
            if v[2] < 0.0 {
                return Err(LoadError::field(
                    path,
                    format!("{field}[{k}]"),
                    format!("negative confidence {}", v[2]),
                ));
            }
            keypoints.push([v[0], v[1], v[2].min(1.0)]);
        }
        out.push(Person { keypoints });
    }
    Ok((layout.unwrap_or(SourceLayout::Body25b), out))
}

/// Reads one OpenPose file.
pub fn read_people(path: &Path) -> Result<(SourceLayout, Vec<Person>), LoadError> {
    parse_people(path, &read_text(path)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_people_and_rejects_bad_values() {
        let p = Path::new("x.json");
        let body = (0..25)
            .map(|i| format!("{i}.0, 2.0, 0.5"))
            .collect::<Vec<_>>()
            .join(",");
        let (layout, people) =
            parse_people(p, &format!("{{\"people\": [{{\"pose_keypoints_2d\": [{body}]}}]}}")).unwrap();
        assert_eq!(layout, SourceLayout::Body25b);
        assert_eq!(people[0].keypoints[3], [3.0, 2.0, 0.5]);
        let err = parse_people(p, "{\"people\": [{\"pose_keypoints_2d\": [1, 2]}]}").unwrap_err();
        assert!(
            err.to_string().contains("x.json") && err.to_string().contains("multiple of 3"),
            "{err}"
        );
        let err = parse_people(p, "{\"people\": [{\"pose_keypoints_2d\": [NaN, 2, 1]}]}").unwrap_err();
        assert!(matches!(err, LoadError::NonFinite { .. }));
        let err = parse_people(p, "{\"people\": [").unwrap_err();
        assert!(matches!(err, LoadError::Json { .. }), "{err}");
        let neg = (0..17).map(|_| "1.0, 2.0, -0.5").collect::<Vec<_>>().join(",");
        let err = parse_people(p, &format!("{{\"people\": [{{\"pose_keypoints_2d\": [{neg}]}}]}}")).unwrap_err();
        assert!(err.to_string().contains("negative confidence"), "{err}");
    }
}
