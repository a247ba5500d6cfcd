//! Bring-your-own heatmaps: NumPy files with a mapping sidecar, loaded and used by PT.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use triscope::scene::heatmap::{HeatmapOptions, Heatmaps};
use triscope::scene::io::heatmaps::load_heatmaps;
use triscope::scene::synthetic::{generate, SyntheticOptions};

/// A NumPy .npy (version 1.0, little-endian float32, C order) as numpy.save writes it.
fn write_npy(path: &Path, shape: &[usize], values: &[f32]) {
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

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("triscope-heatmaps-{tag}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    dir
}

/// Writes the heatmaps triscope would render for the synthetic scene, as a user would.
fn export(scene: &triscope::scene::Scene, dir: &Path) -> Vec<Vec<Heatmaps>> {
    let mut all = Vec::new();
    for frame in &scene.frames {
        let mut per_view = Vec::new();
        for (k, view) in frame.views.iter().enumerate() {
            let maps = Heatmaps::render(view, &HeatmapOptions::default()).unwrap();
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
                    m.scale, m.offset.x, m.offset.y
                ),
            )
            .unwrap();
            per_view.push(maps);
        }
        all.push(per_view);
    }
    all
}

#[test]
fn exported_heatmaps_load_back_normalised_to_peak_one() {
    let scene = generate(&SyntheticOptions {
        frames: 2,
        ..Default::default()
    })
    .unwrap();
    let dir = temp_dir("load");
    let rendered = export(&scene, &dir);
    let loaded = load_heatmaps(&dir, &scene).unwrap();
    for (f, views) in rendered.iter().enumerate() {
        for (k, r) in views.iter().enumerate() {
            let l = loaded[f][k].as_ref().unwrap();
            assert_eq!((l.width, l.height), (r.width, r.height));
            // (JSON text round trip: equal to 1e-12 px.)
            assert!((l.image_from_heatmap.scale - r.image_from_heatmap.scale).abs() < 1e-12);
            assert!((l.image_from_heatmap.offset - r.image_from_heatmap.offset).norm() < 1e-9);
            for j in 0..17 {
                let max = r.joint(j).iter().copied().fold(0.0f32, f32::max);
                for (a, b) in l.joint(j).iter().zip(r.joint(j)) {
                    assert!((a - b / max).abs() < 1e-6);
                }
            }
        }
    }
}

#[test]
fn pt_runs_on_a_users_heatmaps_and_recovers_noise_free_cameras() {
    let scene = generate(&SyntheticOptions {
        frames: 2,
        ..Default::default()
    })
    .unwrap();
    let dir = temp_dir("pt");
    export(&scene, &dir);
    let out = Command::new(env!("CARGO_BIN_EXE_triscope"))
        .args([
            "eval",
            "--synthetic",
            "h36m",
            "--frames",
            "0:2",
            "--methods",
            "pt",
            "--format",
            "json",
            "--heatmaps",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rot = report["methods"][0]["rot_err_deg"].as_f64().unwrap();
    assert!(rot < 0.1, "{rot}°");
}

#[test]
fn bad_heatmap_files_are_named() {
    let scene = generate(&SyntheticOptions {
        frames: 1,
        ..Default::default()
    })
    .unwrap();
    let dir = temp_dir("bad");
    let folder = dir.join("cam01");
    fs::create_dir_all(&folder).unwrap();
    fs::write(folder.join("mapping.json"), "{\"scale\": 10.0, \"offset\": [0, 0]}").unwrap();
    write_npy(&folder.join("0000.npy"), &[16, 8, 8], &vec![0.5; 16 * 64]);
    let err = load_heatmaps(&dir, &scene).unwrap_err().to_string();
    assert!(err.contains("0000.npy") && err.contains("expected (17, H, W)"), "{err}");
    let mut values = vec![0.5f32; 17 * 64];
    values[5] = f32::NAN;
    write_npy(&folder.join("0000.npy"), &[17, 8, 8], &values);
    let err = load_heatmaps(&dir, &scene).unwrap_err().to_string();
    assert!(err.contains("0000.npy") && err.contains("value 5"), "{err}");
    fs::write(folder.join("0000.npy"), b"not numpy").unwrap();
    assert!(load_heatmaps(&dir, &scene)
        .unwrap_err()
        .to_string()
        .contains("not a NumPy"));
    write_npy(&folder.join("0000.npy"), &[17, 8, 8], &vec![0.5; 17 * 64]);
    fs::write(
        folder.join("mapping.json"),
        "{\"matrix\": [[2, 1, 0], [0, 2, 0], [0, 0, 1]]}",
    )
    .unwrap();
    let err = load_heatmaps(&dir, &scene).unwrap_err().to_string();
    assert!(
        err.contains("mapping.json") && err.contains("scale and offset"),
        "{err}"
    );
    fs::remove_file(folder.join("mapping.json")).unwrap();
    assert!(load_heatmaps(&dir, &scene)
        .unwrap_err()
        .to_string()
        .contains("no mapping"));
}
