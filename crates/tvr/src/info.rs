//! `tvr info VOLUME`: dims, voxel type, spacing, stored min, max and mean,
//! and a histogram, as text or JSON.

use std::path::Path;
use tvr_error::{FileError, Result};

/// Prints what `tvr info` prints of the volume at `path`.
pub fn run(path: &Path, json: bool) -> Result<()> {
    if path.is_dir() {
        return Err(FileError::new(path, "is a directory, not a file"));
    }
    let v = tvr_volume::read_volume(path)?;
    let st = v.stats()?;
    let hist = v.histogram(64)?;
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
