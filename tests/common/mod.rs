//! Helpers shared by the integration tests: heatmap folders as a user writes them.
// Each test crate uses some of these.
#![allow(dead_code)]

use std::fs;
use std::path::Path;

use triscope::scene::heatmap::{HeatmapOptions, Heatmaps};

/// A NumPy .npy (version 1.0, little-endian float32, C order) as numpy.save writes it.
pub fn write_npy(path: &Path, shape: &[usize], values: &[f32]) {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let mut header = format!(
        "{{'descr': '<f4', 'fortran_order': False, 'shape': ({},), }}",
        dims.join(", ")
    );
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
    bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
    bytes.extend_from_slice(header.as_bytes());
    for v in values {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    fs::write(path, bytes).unwrap();
}

/// Writes the heatmaps triscope would render for the scene, as a user would.
pub fn export(scene: &triscope::scene::Scene, dir: &Path) -> Vec<Vec<Heatmaps>> {
    export_with(scene, dir, &HeatmapOptions::default())
}

/// [`export`] with heatmaps rendered by `options` (another shape than the app's own).
pub fn export_with(scene: &triscope::scene::Scene, dir: &Path, options: &HeatmapOptions) -> Vec<Vec<Heatmaps>> {
    let mut all = Vec::new();
    for frame in &scene.frames {
        let mut per_view = Vec::new();
        for (k, view) in frame.views.iter().enumerate() {
            let maps = Heatmaps::render(view, options).unwrap();
            let folder = dir.join(format!("cam{:02}", k + 1));
            fs::create_dir_all(&folder).unwrap();
            write_npy(
                &folder.join(format!("{:04}.npy", frame.number)),
                &[17, maps.height, maps.width],
                &maps.values,
            );
            let m = maps.image_from_heatmap;
            fs::write(
                folder.join(format!("{:04}.json", frame.number)),
                format!(
                    "{{\"scale\": {}, \"offset\": [{}, {}]}}",
                    m.scale(),
                    m.offset.x,
                    m.offset.y
                ),
            )
            .unwrap();
            per_view.push(maps);
        }
        all.push(per_view);
    }
    all
}
