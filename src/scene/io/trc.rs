//! TRC motion files (OpenSim's marker format, as Pose2Sim writes them): a tab-separated
//! header of five lines (the fourth names the markers, each over three X/Y/Z columns), then
//! one row per frame: frame number, time, and X Y Z per marker.

use std::path::Path;

use nalgebra::Point3;

use super::{read_text, LoadError};

#[derive(Clone, Debug)]
pub struct Trc {
    pub marker_names: Vec<String>,
    /// Metres per file unit (1 for `m`, 0.001 for `mm`).
    pub metres_per_unit: f64,
    pub frame_rate: f64,
    /// Per row: the frame number and each marker's position (file units, file axes);
    /// `None` where the file leaves it blank.
    pub frames: Vec<(i64, Vec<Option<Point3<f64>>>)>,
}

impl Trc {
    pub fn marker_index(&self, name: &str) -> Option<usize> {
        self.marker_names.iter().position(|m| m == name)
    }
}

pub fn parse_trc(path: &Path, text: &str) -> Result<Trc, LoadError> {
    let lines: Vec<&str> = text.lines().collect();
    if lines.len() < 6 {
        return Err(LoadError::invalid(
            path,
            "too short for a TRC file (5 header lines and data)",
        ));
    }
    let keys: Vec<&str> = lines[1].split('\t').map(str::trim).collect();
    let values: Vec<&str> = lines[2].split('\t').map(str::trim).collect();
    let get = |k: &str| keys.iter().position(|x| *x == k).and_then(|i| values.get(i).copied());
    let units = get("Units").unwrap_or("m");
    let metres_per_unit = match units {
        "m" => 1.0,
        "mm" => 0.001,
        other => {
            return Err(LoadError::field(
                path,
                "Units",
                format!("unknown unit {other:?} (expected m or mm)"),
            ))
        }
    };
    let frame_rate = get("DataRate").and_then(|v| v.parse::<f64>().ok()).unwrap_or(60.0);
    let marker_names: Vec<String> = lines[3]
        .split('\t')
        .skip(2)
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(String::from)
        .collect();
    if marker_names.is_empty() {
        return Err(LoadError::invalid(path, "line 4 names no markers"));
    }
    let mut frames = Vec::new();
    for (row, line) in lines.iter().enumerate().skip(5) {
        if line.trim().is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split('\t').collect();
        let frame = cells[0].trim().parse::<i64>().map_err(|_| {
            LoadError::field(
                path,
                format!("line {} frame number", row + 1),
                format!("{:?} is not an integer", cells[0]),
            )
        })?;
        let mut markers = Vec::with_capacity(marker_names.len());
        for (m, name) in marker_names.iter().enumerate() {
            let cell = |c: usize| cells.get(2 + 3 * m + c).map(|s| s.trim()).unwrap_or("");
            if cell(0).is_empty() {
                markers.push(None);
                continue;
            }
            let mut xyz = [0.0; 3];
            for (c, v) in xyz.iter_mut().enumerate() {
                *v = cell(c).parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| {
                    LoadError::field(
                        path,
                        format!("line {} marker {name}", row + 1),
                        format!("{:?} is not a finite number", cell(c)),
                    )
                })?;
            }
            markers.push(Some(Point3::new(xyz[0], xyz[1], xyz[2])));
        }
        frames.push((frame, markers));
    }
    Ok(Trc {
        marker_names,
        metres_per_unit,
        frame_rate,
        frames,
    })
}

pub fn read_trc(path: &Path) -> Result<Trc, LoadError> {
    parse_trc(path, &read_text(path)?)
}
