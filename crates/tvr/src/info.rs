//! `tvr info VOLUME`: dims, voxel type, spacing, the orientation the file
//! declares and the default view it gives, stored min, max and mean, and a
//! histogram, as text or JSON.

use std::path::Path;
use tvr_error::{FileError, Result};

/// Prints what `tvr info` prints of the volume at `path`.
pub fn run(path: &Path, json: bool) -> Result<()> {
    if path.is_dir() {
        return Err(FileError::new(path, "is a directory, not a file"));
    }
    let v = tvr_volume::read_volume(path)?;
    let st = v.stats()?;
    let hist = v.histogram_over(&st, 64)?;
    // The scene of this volume alone: the default view its file gives.
    let scene = tvr_scene::Scene::load(path)?;
    let o = scene.orientation.as_ref();
    let (up, front) = (scene.camera.up, scene.camera.orbit_frame().2);
    let front_name = axis_name(front);
    let why = match o.map(|o| o.space) {
        Some(tvr_volume::Space::World) => ("(world +y)", "(world +z)"),
        Some(_) => ("(superior)", "(anterior)"),
        None => ("(the file declares no orientation)", ""),
    };
    if json {
        let j = serde_json::json!({
            "path": path.display().to_string(),
            "dims": v.dims,
            "voxel_type": v.voxel_type().name(),
            "spacing": v.spacing,
            "extent": v.extent,
            "min": st.min,
            "max": st.max,
            "mean": st.mean,
            "orientation": o.map(|o| o.code()),
            "orientation_space": o.map(|o| o.space.name()),
            "orientation_from": o.map(|o| o.source),
            "oblique_deg": o.map(|o| o.oblique_deg),
            "mirrored": o.is_some_and(|o| o.mirrored),
            "default_up": up.name(),
            "default_front": front_name,
            "histogram": { "bins": hist.len(), "lo": st.min, "hi": st.max, "counts": hist },
        });
        println!(
            "{}",
            serde_json::to_string_pretty(&j).expect("JSON of plain values")
        );
        return Ok(());
    }
    println!("{}", path.display());
    println!("  dims       {} x {} x {}", v.dims[0], v.dims[1], v.dims[2]);
    println!("  voxel type {}", v.voxel_type().name());
    println!(
        "  spacing    {} {} {}",
        v.spacing[0], v.spacing[1], v.spacing[2]
    );
    match o {
        Some(o) => println!("  orientation {}", o.describe()),
        None => println!("  orientation none declared"),
    }
    println!(
        "  default up {} {}, front {front_name} {}",
        up.name(),
        why.0,
        why.1
    );
    println!("  min        {}", st.min);
    println!("  max        {}", st.max);
    println!("  mean       {:.6}", st.mean);
    println!("  histogram  (16 bins over min..max, log scale)");
    let coarse: Vec<u64> = hist.chunks(4).map(|c| c.iter().sum()).collect();
    let top = coarse
        .iter()
        .map(|&c| ((c + 1) as f64).ln())
        .fold(0.0, f64::max);
    let width = st.max - st.min;
    for (b, &c) in coarse.iter().enumerate() {
        let lo = st.min + width * b as f64 / coarse.len() as f64;
        let bar = if top > 0.0 {
            (((c + 1) as f64).ln() / top * 40.0) as usize
        } else {
            0
        };
        println!("  {lo:>12.4} {c:>10} {}", "#".repeat(bar));
    }
    Ok(())
}

/// `+x`, `-y`, … of a unit axis vector.
fn axis_name(v: tvr_scene::DVec3) -> String {
    let a = v.abs().max_position();
    let sign = if v[a] < 0.0 { '-' } else { '+' };
    format!("{sign}{}", ["x", "y", "z"][a])
}
